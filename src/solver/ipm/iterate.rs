//! Moving between points: the trial point of a step, accepting it (with the multipliers'
//! update and safeguards), completing its derivatives, and the start and end of a solve.
use super::super::Status;
use super::super::ocp::{NU, NX, Ocp, VecU, VecX};
use super::super::wide::wide_twin;
use super::Guess;
use super::barrier::push_inside_by;
use super::constants::{
    BOUND_PUSH, KAPPA_SIGMA, KAPPA_SIGMA_LOW, LSQ_INIT_MAX, MU_INIT, WARM_Z_MAX,
};
use super::residuals::{Best, Metrics, down, up};
use super::workspace::{NS, Watch, Workspace, constraint_value, control, evaluate, state, ui, xi};

impl Workspace {
    pub(super) fn trial<P: Ocp>(&mut self, problem: &P, alpha: f64) {
        self.trial.barrier = None;
        self.trial.theta = None;
        for ((t, w), d) in self.trial.w.iter_mut().zip(&self.cur.w).zip(&self.step.dw) {
            *t = w + alpha * d;
        }
        for ((t, s), d) in self.trial.s.iter_mut().zip(&self.cur.s).zip(&self.step.ds) {
            *t = s + alpha * d;
        }
        // Values only: many trial points are rejected (a third on the paper's cases), and an
        // accepted one gets its derivatives in `complete_derivatives`.
        let mut partial = false;
        for (k, e) in self.trial.evals.iter_mut().enumerate() {
            if self.watch.stop_at(k) {
                // The trial point is incomplete: the caller sees the watch tripped.
                return;
            }
            let (x, u) = (state(&self.trial.w, &self.x0, k), control(&self.trial.w, k));
            partial |= !problem.eval_stage_values(k, &x, &u, e);
        }
        self.trial.partial = partial;
        problem.eval_terminal(
            &state(&self.trial.w, &self.x0, self.n),
            &mut self.trial.term,
        );
    }

    /// The first derivatives at the point `accept` moved to, where its trial evaluation left them
    /// out.
    pub(super) fn complete_derivatives<P: Ocp>(&mut self, problem: &P) {
        if !std::mem::take(&mut self.cur.partial) {
            return;
        }
        for (k, e) in self.cur.evals.iter_mut().enumerate() {
            if self.watch.stop_at(k) {
                return;
            }
            let (x, u) = (state(&self.cur.w, &self.x0, k), control(&self.cur.w, k));
            problem.eval_stage_derivatives(k, &x, &u, e);
        }
    }

    wide_twin! {
        /// Refreshes the reciprocal gaps (`iwl`, `iwu`, `isl`, `isu`) at the current point.
        pub(super) fn inverse_gaps / inverse_gaps_avx2 / inverse_gaps_impl (&mut self) {
            let inv = |side: f64, gap: f64| if side.is_finite() { 1.0 / gap } else { 0.0 };
            let nw = self.cur.w.len();
            let (w, wl, wu) = (&self.cur.w[..nw], &self.wl[..nw], &self.wu[..nw]);
            let (iwl, iwu) = (&mut self.iwl[..nw], &mut self.iwu[..nw]);
            for &i in &self.bounded {
                iwl[i] = inv(wl[i], w[i] - wl[i]);
                iwu[i] = inv(wu[i], wu[i] - w[i]);
            }
            let m = self.cur.s.len();
            let (sv, gl, gu) = (&self.cur.s[..m], &self.gl[..m], &self.gu[..m]);
            let (isl, isu) = (&mut self.isl[..m], &mut self.isu[..m]);
            for j in 0..m {
                isl[j] = inv(gl[j], sv[j] - gl[j]);
                isu[j] = inv(gu[j], gu[j] - sv[j]);
            }
        }
    }

    wide_twin! {
        /// Moves to the trial point and updates the multipliers.
        pub(super) fn accept / accept_avx2 / accept_impl (&mut self, alpha: f64, alpha_d: f64, mu: f64) {
            // The trial point becomes the current one with its measures; the old current
            // point's buffers serve the next trial.
            std::mem::swap(&mut self.cur, &mut self.trial);
            self.trial.barrier = None;
            self.trial.theta = None;
            for k in 0..self.n {
                let step = (self.step.lam_qp[k] - self.lam[k]) * alpha;
                self.lam[k] += step;
            }
            for (y, dy) in self.y.iter_mut().zip(&self.step.dy) {
                *y += alpha * dy;
            }
            self.inverse_gaps_impl();
            // Multipliers within [μ/(κ_Σ,low·gap), κ_Σ·μ/gap], from the reciprocal gaps.
            let (mu_lo, mu_hi) = (mu / KAPPA_SIGMA_LOW, KAPPA_SIGMA * mu);
            let clamp = |z: f64, inv_gap: f64| down(mu_hi * inv_gap, up(mu_lo * inv_gap, z));
            let nw = self.cur.w.len();
            let (wl, wu) = (&self.wl[..nw], &self.wu[..nw]);
            let (iwl, iwu) = (&self.iwl[..nw], &self.iwu[..nw]);
            let (dzl, dzu) = (&self.step.dzl[..nw], &self.step.dzu[..nw]);
            let (zl, zu) = (&mut self.zl[..nw], &mut self.zu[..nw]);
            for &i in &self.bounded {
                if wl[i].is_finite() {
                    zl[i] = clamp(alpha_d.mul_add(dzl[i], zl[i]), iwl[i]);
                }
                if wu[i].is_finite() {
                    zu[i] = clamp(alpha_d.mul_add(dzu[i], zu[i]), iwu[i]);
                }
            }
            let m = self.cur.s.len();
            let (gl, gu, isl, isu) = (&self.gl[..m], &self.gu[..m], &self.isl[..m], &self.isu[..m]);
            let (dvl, dvu) = (&self.step.dvl[..m], &self.step.dvu[..m]);
            let (vl, vu) = (&mut self.vl[..m], &mut self.vu[..m]);
            for j in 0..m {
                if gl[j].is_finite() {
                    vl[j] = clamp(alpha_d.mul_add(dvl[j], vl[j]), isl[j]);
                }
                if gu[j].is_finite() {
                    vu[j] = clamp(alpha_d.mul_add(dvu[j], vu[j]), isu[j]);
                }
            }
        }
    }
}

impl Workspace {
    /// Sets up the starting point from `guess`: the variables pushed strictly inside their
    /// bounds, slacks at the constraint values, bound multipliers (1 on a cold start, μ/gap on a
    /// warm one) and the least-squares estimate of the others. Returns the initial barrier
    /// parameter and whether the start is warm.
    pub(super) fn start_from<P: Ocp>(&mut self, problem: &P, guess: &Guess) -> (f64, bool) {
        let n = self.n;
        let nw = n * NS;
        for k in 0..n {
            let u = guess
                .u
                .get(k)
                .or(guess.u.last())
                .copied()
                .unwrap_or_else(VecU::zeros);
            let x = guess
                .x
                .get(k + 1)
                .or(guess.x.last())
                .copied()
                .unwrap_or(self.x0);
            self.cur.w[ui(k)..ui(k) + NU].copy_from_slice(u.as_slice());
            self.cur.w[xi(k + 1)..xi(k + 1) + NX].copy_from_slice(x.as_slice());
        }
        let warm = guess.mu_init.filter(|m| m.is_finite() && *m > 0.0);
        let (mu_init, push) = match warm {
            Some(m) => (m.min(MU_INIT), (m / 10.0).min(BOUND_PUSH)),
            None => (MU_INIT, BOUND_PUSH),
        };
        let z_init = |gap: f64| {
            if !gap.is_finite() {
                0.0
            } else if warm.is_some() {
                (mu_init / gap).min(WARM_Z_MAX)
            } else {
                1.0
            }
        };
        for i in 0..nw {
            let v = if self.cur.w[i].is_finite() {
                self.cur.w[i]
            } else {
                0.0
            };
            self.cur.w[i] = push_inside_by(v, self.wl[i], self.wu[i], push);
            self.zl[i] = z_init(self.cur.w[i] - self.wl[i]);
            self.zu[i] = z_init(self.wu[i] - self.cur.w[i]);
        }
        if !evaluate(
            problem,
            &self.cur.w,
            &self.x0,
            &mut self.cur.evals,
            &mut self.cur.term,
            &mut self.watch,
        ) {
            return (MU_INIT, warm.is_some());
        }
        self.cur.partial = false;
        for k in 0..=n {
            for j in self.goff[k]..self.goff[k + 1] {
                let g = constraint_value(&self.cur.evals, &self.cur.term, &self.goff, k, j);
                let g = if g.is_finite() { g } else { 0.0 };
                self.cur.s[j] = push_inside_by(g, self.gl[j], self.gu[j], push);
                self.vl[j] = z_init(self.cur.s[j] - self.gl[j]);
                self.vu[j] = z_init(self.gu[j] - self.cur.s[j]);
            }
        }
        self.y.fill(0.0);
        self.cur.barrier = None;
        self.cur.theta = None;
        for l in self.lam.iter_mut() {
            *l = VecX::zeros();
        }
        self.inverse_gaps();
        let largest = if warm.is_some() {
            f64::INFINITY
        } else {
            LSQ_INIT_MAX
        };
        self.estimate_multipliers(problem, mu_init, largest);
        (mu_init, warm.is_some())
    }

    /// The point a solve returns and its status: the last point when optimal, otherwise the
    /// better of the last and the best seen, `feasible` when a limit stopped a feasible one.
    pub(super) fn finish<P: Ocp>(
        &mut self,
        problem: &P,
        status: Option<Status>,
        best: &Best,
        tol: f64,
    ) -> (Status, Metrics) {
        let limit_status = status.unwrap_or(Status::IterationLimit);
        if self.watch.tripped() {
            // Stopped inside an evaluation: the current point's evaluations are incomplete.
            // Return the best point seen (or the current one) as it is, without evaluating more.
            if let Some(m) = best.metrics {
                self.cur.w.copy_from_slice(&self.best_w);
                self.cur.s.copy_from_slice(&self.best_s);
                self.lam.copy_from_slice(&self.best_lam);
                return (Status::TimeLimit, m);
            }
            return (Status::TimeLimit, Metrics::unknown());
        }
        let final_metrics = self.residuals(0.0);
        if limit_status == Status::Optimal {
            return (Status::Optimal, final_metrics);
        }
        let metrics = if best.metrics.is_some_and(|b| b.better_than(&final_metrics)) {
            self.cur.w.copy_from_slice(&self.best_w);
            self.cur.s.copy_from_slice(&self.best_s);
            self.lam.copy_from_slice(&self.best_lam);
            evaluate(
                problem,
                &self.cur.w,
                &self.x0,
                &mut self.cur.evals,
                &mut self.cur.term,
                &mut Watch::default(),
            );
            self.cur.partial = false;
            self.cur.barrier = None;
            self.cur.theta = None;
            self.residuals(0.0)
        } else {
            final_metrics
        };
        let status = match limit_status {
            Status::IterationLimit | Status::TimeLimit if metrics.primal <= tol => Status::Feasible,
            other => other,
        };
        (status, metrics)
    }

    /// States x_0..x_N of the current point.
    pub(super) fn states(&self) -> Vec<VecX> {
        (0..=self.n)
            .map(|k| state(&self.cur.w, &self.x0, k))
            .collect()
    }

    /// Controls u_0..u_{N−1} of the current point.
    pub(super) fn controls(&self) -> Vec<VecU> {
        (0..self.n).map(|k| control(&self.cur.w, k)).collect()
    }
}
