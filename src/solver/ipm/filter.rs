//! IPOPT's filter line search (without its restoration phase): a trial point is accepted when
//! it reduces the constraint violation θ or the barrier merit φ_μ enough against the current
//! point and is not dominated by a filter entry; a second-order correction of the constraint
//! residuals is tried when the first full step raises θ.
use super::super::ocp::Ocp;
use super::constants::{
    ALPHA_MIN, DELTA_SW, ETA, GAMMA_PHI, GAMMA_THETA, S_PHI, S_THETA, THETA_MAX_FACTOR,
    THETA_MIN_FACTOR,
};
use super::workspace::Workspace;

/// The filter: (θ, φ) pairs that a trial point must not be dominated by, kept for one barrier
/// parameter.
pub(super) struct Filter {
    entries: Vec<(f64, f64)>,
    mu: f64,
    theta_max: f64,
    theta_min: f64,
}

/// How a line search ended.
#[derive(Debug, Clone, Copy)]
pub(super) enum Search {
    /// A step of this length (or its second-order correction) was accepted; the trial point is set.
    Accepted(f64),
    /// No step was acceptable: the trial point is the step of this length that reduced θ most.
    Failed(f64),
    /// The deadline passed during the search: stop at the current point.
    OutOfTime,
}

/// θ, φ_μ and φ_μ's directional derivative at the current point.
struct Reference {
    theta: f64,
    phi: f64,
    dphi: f64,
}

impl Filter {
    /// An empty filter for a solve whose starting point has violation `theta_init`.
    pub(super) fn new(theta_init: f64, mu: f64) -> Self {
        Self {
            entries: Vec::with_capacity(64),
            mu,
            theta_max: THETA_MAX_FACTOR * theta_init.max(1.0),
            theta_min: THETA_MIN_FACTOR * theta_init.max(1.0),
        }
    }

    /// Entries held.
    pub(super) fn len(&self) -> usize {
        self.entries.len()
    }

    /// `Some(true)` for a trial point (θ, φ) accepted by the Armijo condition on φ (an
    /// f-type step, which leaves the filter as it is), `Some(false)` for one accepted by
    /// sufficient reduction of θ or φ, `None` when it is rejected.
    fn acceptable(&self, at: &Reference, alpha: f64, th: f64, ph: f64) -> Option<bool> {
        if !(th.is_finite() && ph.is_finite()) || th > self.theta_max {
            return None;
        }
        if self.entries.iter().any(|&(ft, fp)| th >= ft && ph >= fp) {
            return None;
        }
        let switching =
            at.dphi < 0.0 && alpha * (-at.dphi).powf(S_PHI) > DELTA_SW * at.theta.powf(S_THETA);
        if switching && at.theta <= self.theta_min {
            (ph <= at.phi + ETA * alpha * at.dphi).then_some(true)
        } else {
            (th <= (1.0 - GAMMA_THETA) * at.theta || ph <= at.phi - GAMMA_PHI * at.theta)
                .then_some(false)
        }
    }

    /// Searches along the Newton step from its fraction-to-the-boundary length `alpha_p`,
    /// halving it, and leaves the chosen point as the workspace's trial point.
    pub(super) fn search<P: Ocp>(
        &mut self,
        ws: &mut Workspace,
        problem: &P,
        mu: f64,
        tau: f64,
        alpha_p: f64,
        past_deadline: impl Fn() -> bool,
    ) -> Search {
        let theta = ws.theta_current();
        let (phi, dphi) = ws.barrier_merit(mu);
        let at = Reference { theta, phi, dphi };
        if mu != self.mu {
            self.entries.clear();
            self.mu = mu;
        }
        let mut alpha = alpha_p;
        let mut first = true;
        let mut least_theta = (f64::INFINITY, alpha_p);
        while alpha >= ALPHA_MIN {
            if past_deadline() {
                return Search::OutOfTime;
            }
            ws.trial(problem, alpha);
            if ws.watch.tripped() {
                return Search::OutOfTime;
            }
            let (th, ph) = ws.trial_measures(mu);
            if th < least_theta.0 {
                least_theta = (th, alpha);
            }
            if let Some(f_type) = self.acceptable(&at, alpha, th, ph) {
                return self.accept(&at, f_type, alpha);
            }
            if first && th >= theta && th.is_finite() && !past_deadline() {
                ws.save_step();
                if let Some((f_type, a_soc)) = self.second_order(ws, problem, &at, mu, tau, alpha) {
                    return self.accept(&at, f_type, a_soc);
                }
                ws.restore_step();
            }
            first = false;
            alpha *= 0.5;
        }
        // No acceptable step: forget the filter and take the step that reduced θ most.
        self.entries.clear();
        ws.trial(problem, least_theta.1);
        if ws.watch.tripped() {
            return Search::OutOfTime;
        }
        Search::Failed(least_theta.1)
    }

    /// The second-order correction of the constraint residuals with the same factorisation:
    /// its acceptance and step length, or `None` (the saved plain step is then restored).
    fn second_order<P: Ocp>(
        &self,
        ws: &mut Workspace,
        problem: &P,
        at: &Reference,
        mu: f64,
        tau: f64,
        alpha: f64,
    ) -> Option<(bool, f64)> {
        ws.soc_rhs(alpha);
        ws.build_rhs(mu);
        ws.newton_step(mu);
        let a_soc = ws.max_primal_step(tau);
        ws.trial(problem, a_soc);
        if ws.watch.tripped() {
            return None;
        }
        let (th, ph) = ws.trial_measures(mu);
        self.acceptable(at, alpha, th, ph)
            .map(|f_type| (f_type, a_soc))
    }

    /// Records an accepted step: a step accepted by reducing θ or φ enlarges the filter.
    fn accept(&mut self, at: &Reference, f_type: bool, alpha: f64) -> Search {
        if !f_type {
            self.entries.push((
                (1.0 - GAMMA_THETA) * at.theta,
                at.phi - GAMMA_PHI * at.theta,
            ));
        }
        Search::Accepted(alpha)
    }
}
