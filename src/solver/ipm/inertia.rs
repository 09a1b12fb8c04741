//! Inertia correction: δ (times the problem's per-variable weights) is added to the Hessian's
//! diagonal until every reduced stage Hessian is positive definite, starting from the last δ so
//! that consecutive iterations do not pay for the same failed factorisations.
use super::super::riccati::UNIFORM;
use super::constants::{
    DELTA_FIRST, DELTA_GROWTH, DELTA_GROWTH_FIRST, DELTA_MAX, DELTA_MIN, DELTA_SKIP_ZERO,
    SHORT_STEP_CUTS, SHORT_STEP_DELTA_GROWTH, SHORT_STEP_DELTA_MIN,
};
use super::workspace::Workspace;

/// The regularisation carried from one iteration to the next.
#[derive(Debug, Default)]
pub(super) struct Inertia {
    /// The last δ that was needed (0 for none).
    last: f64,
    /// The least δ the next factorisation starts from (after a short step), 0 for none.
    floor: f64,
}

/// How the factorisation of the Newton system went.
pub(super) enum Factorization {
    /// Factored with this δ.
    Done(f64),
    /// No δ up to [`DELTA_MAX`] made the system positive definite.
    Failed,
    /// The deadline passed.
    OutOfTime,
}

impl Inertia {
    /// Factors the workspace's Newton system with the least δ this rule finds.
    pub(super) fn factor(
        &mut self,
        ws: &mut Workspace,
        past_deadline: impl Fn() -> bool,
    ) -> Factorization {
        let mut delta = 0.0;
        // After a regularised step the next Hessian is usually indefinite too: start from the
        // last δ/3 instead of paying for a failed factorisation at δ = 0.
        let try_zero = self.last <= DELTA_SKIP_ZERO && self.floor == 0.0;
        let mut factored = try_zero && ws.riccati.factor(&ws.kkt, &ws.H_N, 0.0, &UNIFORM).is_ok();
        if !factored {
            let after_short_step = self.floor > 0.0;
            delta = if after_short_step {
                (self.last / 3.0).max(self.floor)
            } else if self.last == 0.0 {
                DELTA_FIRST
            } else {
                (self.last / 3.0).max(DELTA_MIN)
            };
            // The floor counts as a regularised step for the growth.
            let growth = if self.last == 0.0 && !after_short_step {
                DELTA_GROWTH_FIRST
            } else {
                DELTA_GROWTH
            };
            self.floor = 0.0;
            while !past_deadline() {
                if ws
                    .riccati
                    .factor(&ws.kkt, &ws.H_N, delta, &ws.reg_weights)
                    .is_ok()
                {
                    factored = true;
                    break;
                }
                delta *= growth;
                if delta > DELTA_MAX {
                    break;
                }
            }
            self.last = delta;
        }
        if past_deadline() {
            Factorization::OutOfTime
        } else if factored {
            Factorization::Done(delta)
        } else {
            Factorization::Failed
        }
    }

    /// After a step of length `alpha` out of `alpha_p` taken with `delta`: a step the line
    /// search cut short sets a floor under the next δ.
    pub(super) fn after_step(&mut self, alpha: f64, alpha_p: f64, delta: f64) {
        if alpha < alpha_p * 0.5_f64.powi(SHORT_STEP_CUTS) {
            self.floor = (SHORT_STEP_DELTA_GROWTH * delta).max(SHORT_STEP_DELTA_MIN);
        }
    }
}
