//! The barrier: IPOPT's push of a starting point into the bounds, the barrier terms and merit,
//! the fraction-to-the-boundary step limits, and the multipliers' rebalancing at the last
//! barrier decrease.
use super::super::ocp::{NU, NX};
use super::super::wide::wide_twin;
use super::constants::{KAPPA_MU, THETA_MU};
use super::residuals::{Metrics, down, theta};
use super::workspace::{Workspace, blocks};

/// Moves `v` inside [lo, hi] by IPOPT's push rule with the given push.
pub(super) fn push_inside_by(v: f64, lo: f64, hi: f64, push: f64) -> f64 {
    let width = hi - lo;
    let mut v = v;
    if lo.is_finite() {
        let p = (push * lo.abs().max(1.0)).min(if hi.is_finite() {
            push * width
        } else {
            f64::INFINITY
        });
        v = v.max(lo + p);
    }
    if hi.is_finite() {
        let p = (push * hi.abs().max(1.0)).min(if lo.is_finite() {
            push * width
        } else {
            f64::INFINITY
        });
        v = v.min(hi - p);
    }
    if lo.is_finite() && hi.is_finite() && !(v > lo && v < hi) {
        v = 0.5 * (lo + hi);
    }
    v
}

/// The multipliers `(z_l, z_u)` of a quantity bounded on both sides, at `gaps` from its bounds,
/// both lowered by the same amount until one reaches its central value μ/gap (neither goes
/// below it; they are left as they are when either already lies at or below it, or a bound is
/// infinite). Their difference, all that the dual residual sees, is kept.
///
/// At the last barrier decrease the solver applies this to every pair: on a range narrower than
/// the tolerance (the terminal velocities) both multipliers sit far above the last μ/gap, and
/// the Newton step's drop of both would be cut short by the fraction to the boundary.
pub(super) fn rebalanced(gaps: (f64, f64), z: (f64, f64), mu: f64) -> (f64, f64) {
    let (below, above) = gaps;
    if !(below.is_finite() && above.is_finite()) {
        return z;
    }
    let d = (z.0 - mu / below).min(z.1 - mu / above);
    if d > 0.0 { (z.0 - d, z.1 - d) } else { z }
}

/// −μ Σ ln(gap) over the components `idx` (the bounded variables, or every slack), computed as
/// −μ ln Π gap: the running product is folded into a logarithm only when it leaves
/// [1e-150, 1e150], and gaps outside [1e-100, 1e100] take their own, so it neither underflows nor
/// overflows, with a fraction of the logarithms. A gap that is not positive makes the value
/// non-finite (+∞ for 0, NaN below), as its own logarithm would.
pub(super) fn barrier_value(
    v: &[f64],
    lo: &[f64],
    hi: &[f64],
    idx: impl IntoIterator<Item = usize>,
    mu: f64,
) -> f64 {
    #[inline(always)]
    fn take(gap: f64, prod: &mut f64, logs: &mut f64) -> Option<f64> {
        // The common case first: a gap of moderate size joins the product.
        if (1e-100..=1e100).contains(&gap) {
            *prod *= gap;
            if !(1e-150..=1e150).contains(prod) {
                *logs += prod.ln();
                *prod = 1.0;
            }
            return None;
        }
        match gap.partial_cmp(&0.0) {
            Some(std::cmp::Ordering::Greater) => {
                *logs += gap.ln();
                None
            }
            Some(std::cmp::Ordering::Equal) => Some(f64::INFINITY),
            _ => Some(f64::NAN),
        }
    }
    let (mut logs, mut prod) = (0.0, 1.0);
    let len = v.len();
    let (lo, hi) = (&lo[..len], &hi[..len]);
    for i in idx {
        if lo[i].is_finite()
            && let Some(bad) = take(v[i] - lo[i], &mut prod, &mut logs)
        {
            return bad;
        }
        if hi[i].is_finite()
            && let Some(bad) = take(hi[i] - v[i], &mut prod, &mut logs)
        {
            return bad;
        }
    }
    -mu * (logs + prod.ln())
}

impl Workspace {
    /// [`rebalanced`] applied to every variable and slack bounded on both sides.
    pub(super) fn rebalance_pairs(&mut self, mu: f64) {
        for &i in &self.bounded {
            let gaps = (self.cur.w[i] - self.wl[i], self.wu[i] - self.cur.w[i]);
            (self.zl[i], self.zu[i]) = rebalanced(gaps, (self.zl[i], self.zu[i]), mu);
        }
        for j in 0..self.cur.s.len() {
            let gaps = (self.cur.s[j] - self.gl[j], self.gu[j] - self.cur.s[j]);
            (self.vl[j], self.vu[j]) = rebalanced(gaps, (self.vl[j], self.vu[j]), mu);
        }
    }

    wide_twin! {
        /// Barrier merit φ_μ (without penalty) and its directional derivative along the step.
        pub(super) fn barrier_merit / barrier_merit_avx2 / barrier_merit_impl (&mut self, mu: f64) -> (f64, f64) {
            let mut phi: f64 = self.cur.evals.iter().map(|e| e.cost).sum();
            let mut dphi = 0.0;
            let dwb = blocks(&self.step.dw);
            for k in 0..self.n {
                let g = &self.cur.evals[k].grad;
                for i in 0..NU {
                    dphi += g[NX + i] * dwb[k][i];
                }
                if k > 0 {
                    for i in 0..NX {
                        dphi += g[i] * dwb[k - 1][NU + i];
                    }
                }
            }
            let barrier = match self.cur.barrier {
                Some((m, b)) if m == mu => b,
                _ => {
                    barrier_value(
                        &self.cur.w,
                        &self.wl,
                        &self.wu,
                        self.bounded.iter().copied(),
                        mu,
                    ) + barrier_value(&self.cur.s, &self.gl, &self.gu, 0..self.cur.s.len(), mu)
                }
            };
            self.cur.barrier = Some((mu, barrier));
            phi += barrier;
            let nw = self.cur.w.len();
            let (iwl, iwu, dw) = (&self.iwl[..nw], &self.iwu[..nw], &self.step.dw[..nw]);
            for &i in &self.bounded {
                dphi = (mu * (iwu[i] - iwl[i])).mul_add(dw[i], dphi);
            }
            for ((iu, il), d) in self.isu.iter().zip(&self.isl).zip(&self.step.ds) {
                dphi = (mu * (iu - il)).mul_add(*d, dphi);
            }
            (phi, dphi)
        }
    }

    wide_twin! {
        /// (θ, φ_μ) at the trial point; its barrier terms are kept for [`Workspace::accept`].
        pub(super) fn trial_measures / trial_measures_avx2 / trial_measures_impl (&mut self, mu: f64) -> (f64, f64) {
            let f: f64 = self.trial.evals.iter().map(|e| e.cost).sum();
            let bounded = self.bounded.iter().copied();
            let barrier = barrier_value(&self.trial.w, &self.wl, &self.wu, bounded, mu)
                + barrier_value(&self.trial.s, &self.gl, &self.gu, 0..self.cur.s.len(), mu);
            self.trial.barrier = Some((mu, barrier));
            let phi = f + barrier;
            let th = theta(
                &self.trial.w,
                &self.trial.s,
                &self.trial.evals,
                &self.trial.term,
                &self.goff,
            );
            self.trial.theta = Some(th);
            (th, phi)
        }
    }

    pub(super) fn max_primal_step(&self, tau: f64) -> f64 {
        let mut a = 1.0_f64;
        let nw = self.cur.w.len();
        let (w, wl, wu, dw) = (
            &self.cur.w[..nw],
            &self.wl[..nw],
            &self.wu[..nw],
            &self.step.dw[..nw],
        );
        for &i in &self.bounded {
            let d = dw[i];
            if d < 0.0 && wl[i].is_finite() {
                a = down(a, -tau * (w[i] - wl[i]) / d);
            }
            if d > 0.0 && wu[i].is_finite() {
                a = down(a, tau * (wu[i] - w[i]) / d);
            }
        }
        let m = self.cur.s.len();
        let (sv, gl, gu, ds) = (
            &self.cur.s[..m],
            &self.gl[..m],
            &self.gu[..m],
            &self.step.ds[..m],
        );
        for j in 0..m {
            let d = ds[j];
            if d < 0.0 && gl[j].is_finite() {
                a = down(a, -tau * (sv[j] - gl[j]) / d);
            }
            if d > 0.0 && gu[j].is_finite() {
                a = down(a, tau * (gu[j] - sv[j]) / d);
            }
        }
        a
    }

    pub(super) fn max_dual_step(&self, tau: f64) -> f64 {
        let mut a = 1.0_f64;
        let mut limit = |v: f64, d: f64| {
            if d < 0.0 && v > 0.0 {
                a = down(a, -tau * v / d);
            }
        };
        let nw = self.cur.w.len();
        let (zl, zu, dzl, dzu) = (
            &self.zl[..nw],
            &self.zu[..nw],
            &self.step.dzl[..nw],
            &self.step.dzu[..nw],
        );
        for &i in &self.bounded {
            limit(zl[i], dzl[i]);
            limit(zu[i], dzu[i]);
        }
        let m = self.cur.s.len();
        let (vl, vu, dvl, dvu) = (
            &self.vl[..m],
            &self.vu[..m],
            &self.step.dvl[..m],
            &self.step.dvu[..m],
        );
        for j in 0..m {
            limit(vl[j], dvl[j]);
            limit(vu[j], dvu[j]);
        }
        a
    }
}

impl Workspace {
    /// The barrier parameter for the next step: μ decreased (possibly several times) while the
    /// barrier problem is solved to κ_ε μ, down to tol/10; at the last decrease the two-sided
    /// multipliers are rebalanced ([`rebalanced`]).
    pub(super) fn update_barrier(
        &mut self,
        mu: f64,
        metrics: Metrics,
        kappa_eps: f64,
        tol: f64,
    ) -> f64 {
        let mu_min = tol / 10.0;
        let mut at_mu = metrics;
        let mut mu_next = mu;
        while mu_next > mu_min && at_mu.error() <= kappa_eps * mu_next {
            let next = mu_min.max((KAPPA_MU * mu_next).min(mu_next.powf(THETA_MU)));
            if next >= mu_next {
                break;
            }
            mu_next = next;
            at_mu.compl = self.complementarity(mu_next);
        }
        if mu_next == mu_min && mu_next < mu {
            self.rebalance_pairs(mu_next);
        }
        mu_next
    }
}
