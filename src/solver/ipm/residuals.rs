//! The optimality measures: dual infeasibility, constraint violation and complementarity with
//! IPOPT's scaling, θ for the filter, the re-simulated violation, and the best point seen.
use super::super::ocp::{NU, NX, Ocp, StageEval, TerminalEval};
use super::super::wide::wide_twin;
use super::constants::S_MAX;
use super::newton::add_scaled;
use super::workspace::{NS, Workspace, blocks, blocks_mut, control, xi};

/// Residual norms at one point.
#[derive(Debug, Clone, Copy)]
pub(super) struct Metrics {
    pub(super) dual: f64,
    pub(super) primal: f64,
    pub(super) compl: f64,
    pub(super) sd: f64,
    pub(super) sc: f64,
    pub(super) objective: f64,
}

impl Metrics {
    /// The measures of a point whose evaluation was cut short: unknown.
    pub(super) fn unknown() -> Self {
        Self {
            dual: f64::INFINITY,
            primal: f64::INFINITY,
            compl: f64::INFINITY,
            sd: 1.0,
            sc: 1.0,
            objective: f64::NAN,
        }
    }

    pub(super) fn error(&self) -> f64 {
        (self.dual / self.sd)
            .max(self.primal)
            .max(self.compl / self.sc)
    }

    pub(super) fn all_finite(&self) -> bool {
        self.dual.is_finite()
            && self.primal.is_finite()
            && self.compl.is_finite()
            && self.objective.is_finite()
    }

    /// Lexicographic: feasible before infeasible, then lower objective, else lower violation.
    pub(super) fn better_than(&self, other: &Metrics) -> bool {
        let tol = 1e-8;
        match (self.primal <= tol, other.primal <= tol) {
            (true, false) => true,
            (false, true) => false,
            (true, true) => self.objective < other.objective,
            (false, false) => self.primal < other.primal,
        }
    }
}

#[derive(Default)]
pub(super) struct Best {
    pub(super) metrics: Option<Metrics>,
}

impl Best {
    pub(super) fn offer(&mut self, m: &Metrics, ws: &mut Workspace) {
        if !m.all_finite() {
            return;
        }
        if self.metrics.as_ref().is_none_or(|b| m.better_than(b)) {
            self.metrics = Some(*m);
            ws.best_w.copy_from_slice(&ws.cur.w);
            ws.best_s.copy_from_slice(&ws.cur.s);
            ws.best_lam.copy_from_slice(&ws.lam);
        }
    }
}

impl Workspace {
    wide_twin! {
        /// Dual infeasibility, constraint violation and complementarity at μ (unscaled ∞-norms) with
        /// IPOPT's scaling factors.
        pub(super) fn residuals / residuals_avx2 / residuals_impl (&mut self, mu: f64) -> Metrics {
            let n = self.n;
            let nw = n * NS;
            let m = self.cur.s.len();
            // Stage blocks [u_k, x_{k+1}] and slices of one length: the indexing is checked once
            // per stage or row.
            let (y, s) = (&self.y[..m], &self.cur.s[..m]);
            // Each entry of rw is first written, not added to (no fill with zeros first): a
            // block's u part and x part by its own stage, then the x part gains the next stage's
            // (or the terminal constraints') terms.
            let rw = blocks_mut(&mut self.rw[..nw]);
            let w = blocks(&self.cur.w[..nw]);
            let mut primal = 0.0_f64;
            for k in 0..n {
                let e = &self.cur.evals[k];
                let lam = &self.lam[k];
                let off = self.goff[k];
                let mut gz = e.grad + e.jf.transpose() * lam;
                for (j, row) in e.jg.iter().enumerate() {
                    add_scaled(gz.as_mut_slice(), row.as_slice(), y[off + j]);
                    primal = up(primal, (e.g[j] - s[off + j]).abs());
                }
                for i in 0..NU {
                    rw[k][i] = gz[NX + i];
                }
                if k > 0 {
                    for i in 0..NX {
                        rw[k - 1][NU + i] += gz[i];
                    }
                }
                let (blk, wb) = (&mut rw[k], &w[k]);
                for i in 0..NX {
                    blk[NU + i] = -lam[i];
                    primal = up(primal, (e.f[i] - wb[NU + i]).abs());
                }
            }
            let off = self.goff[n];
            for (j, row) in self.cur.term.jg.iter().enumerate() {
                for i in 0..NX {
                    rw[n - 1][NU + i] += row[i] * y[off + j];
                }
                primal = up(primal, (self.cur.term.g[j] - s[off + j]).abs());
            }
            let mut dual = 0.0_f64;
            let mut compl = 0.0_f64;
            let mut sum_z = 0.0;
            let mut count_z = 0usize;
            let (zl, zu) = (&self.zl[..nw], &self.zu[..nw]);
            for ((r, l), u) in self.rw[..nw].iter().zip(zl).zip(zu) {
                dual = up(dual, (r - l + u).abs());
            }
            let (w, wl, wu) = (&self.cur.w[..nw], &self.wl[..nw], &self.wu[..nw]);
            for &i in &self.bounded {
                if wl[i].is_finite() {
                    compl = up(compl, ((w[i] - wl[i]) * zl[i] - mu).abs());
                    sum_z += zl[i];
                    count_z += 1;
                }
                if wu[i].is_finite() {
                    compl = up(compl, ((wu[i] - w[i]) * zu[i] - mu).abs());
                    sum_z += zu[i];
                    count_z += 1;
                }
            }
            let mut sum_y = 0.0;
            let (gl, gu, vl, vu) = (&self.gl[..m], &self.gu[..m], &self.vl[..m], &self.vu[..m]);
            for j in 0..m {
                dual = up(dual, (-y[j] - vl[j] + vu[j]).abs());
                sum_y += y[j].abs();
                if gl[j].is_finite() {
                    compl = up(compl, ((s[j] - gl[j]) * vl[j] - mu).abs());
                    sum_z += vl[j];
                    count_z += 1;
                }
                if gu[j].is_finite() {
                    compl = up(compl, ((gu[j] - s[j]) * vu[j] - mu).abs());
                    sum_z += vu[j];
                    count_z += 1;
                }
            }
            let sum_lam: f64 = self.lam.iter().map(|l| l.abs().sum()).sum();
            let n_mult = (n * NX + self.cur.s.len() + count_z).max(1) as f64;
            let sd = (S_MAX.max((sum_lam + sum_y + sum_z) / n_mult)) / S_MAX;
            let sc = (S_MAX.max(sum_z / (count_z.max(1) as f64))) / S_MAX;
            Metrics {
                dual,
                primal,
                compl,
                sd,
                sc,
                objective: self.cur.evals.iter().map(|e| e.cost).sum(),
            }
        }
    }

    /// The largest violation of any bound or constraint by the states re-simulated from x_0 with
    /// the iterate's controls (x_{k+1} = f_k(x_k, u_k)), as a plan reports it. The line search's
    /// trial evaluations serve as scratch.
    pub(super) fn resimulated_violation<P: Ocp>(&mut self, problem: &P) -> f64 {
        let n = self.n;
        let mut x = self.x0;
        let mut worst = 0.0_f64;
        let over = |v: f64, lo: f64, hi: f64| up(up(lo - v, v - hi), 0.0);
        for k in 0..n {
            if self.watch.stop_at(k) {
                return f64::INFINITY;
            }
            if k > 0 {
                for (i, v) in x.iter().enumerate() {
                    let j = xi(k) + i;
                    worst = up(worst, over(*v, self.wl[j], self.wu[j]));
                }
            }
            let e = &mut self.trial.evals[k];
            problem.eval_stage_values(k, &x, &control(&self.cur.w, k), e);
            for (j, g) in (self.goff[k]..self.goff[k + 1]).zip(&e.g) {
                worst = up(worst, over(*g, self.gl[j], self.gu[j]));
            }
            x = e.f;
        }
        for (i, v) in x.iter().enumerate() {
            let j = xi(n) + i;
            worst = up(worst, over(*v, self.wl[j], self.wu[j]));
        }
        problem.eval_terminal(&x, &mut self.trial.term);
        for (j, g) in (self.goff[n]..self.goff[n + 1]).zip(&self.trial.term.g) {
            worst = up(worst, over(*g, self.gl[j], self.gu[j]));
        }
        self.trial.barrier = None;
        self.trial.theta = None;
        if x.iter().all(|v| v.is_finite()) {
            worst
        } else {
            f64::INFINITY
        }
    }

    /// Complementarity error ‖(w − w_L) z_L − μ, …‖∞ at another μ (the other residuals do not
    /// depend on μ).
    pub(super) fn complementarity(&self, mu: f64) -> f64 {
        let mut compl = 0.0_f64;
        let mut side = |gap: f64, z: f64| {
            if gap.is_finite() {
                compl = up(compl, (gap * z - mu).abs());
            }
        };
        for &i in &self.bounded {
            side(self.cur.w[i] - self.wl[i], self.zl[i]);
            side(self.wu[i] - self.cur.w[i], self.zu[i]);
        }
        for j in 0..self.cur.s.len() {
            side(self.cur.s[j] - self.gl[j], self.vl[j]);
            side(self.gu[j] - self.cur.s[j], self.vu[j]);
        }
        compl
    }

    /// ℓ1 norm of the constraint residuals at the current point (that of the accepted trial
    /// point when it was measured).
    pub(super) fn theta_current(&mut self) -> f64 {
        *self.cur.theta.get_or_insert_with(|| {
            theta(
                &self.cur.w,
                &self.cur.s,
                &self.cur.evals,
                &self.cur.term,
                &self.goff,
            )
        })
    }
}

pub(super) fn theta(
    w: &[f64],
    s: &[f64],
    evals: &[StageEval],
    term: &TerminalEval,
    goff: &[usize],
) -> f64 {
    let n = evals.len();
    let mut t = 0.0;
    let wb = blocks(w);
    for (k, e) in evals.iter().enumerate() {
        for i in 0..NX {
            t += (e.f[i] - wb[k][NU + i]).abs();
        }
        for (j, g) in e.g.iter().enumerate() {
            t += (g - s[goff[k] + j]).abs();
        }
    }
    for (j, g) in term.g.iter().enumerate() {
        t += (g - s[goff[n] + j]).abs();
    }
    t
}

/// The larger of `m` and `x`, `m` when `x` is NaN: `m.max(x)` for an `m` that is not NaN, as in
/// the running maxima here, which start at 0 or a finite bound. One `maxsd`, where `f64::max`
/// (which also passes over a NaN `m`) costs a compare and a blend more on the loop's chain of
/// dependent operations; the values are the same.
#[inline(always)]
pub(super) fn up(m: f64, x: f64) -> f64 {
    if x > m { x } else { m }
}

/// The smaller of `m` and `x`, `m` when `x` is NaN ([`up`]'s mirror).
#[inline(always)]
pub(super) fn down(m: f64, x: f64) -> f64 {
    if x < m { x } else { m }
}
