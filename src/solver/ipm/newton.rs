//! The Newton step: the Lagrangian's stage Hessians, the condensed KKT system the Riccati
//! recursion solves, its right-hand sides (plain and second-order-correction), the
//! back-substitution of slacks and multipliers, and the least-squares multiplier estimate.
use super::super::ocp::{NU, NX, Ocp, VecX, VecZ};
use super::super::wide::wide_twin;
use super::constants::LSQ_DELTA;
use super::workspace::{NS, Workspace, blocks, constraint_value, control, state, xi};
use nalgebra::SMatrix;

impl Workspace {
    /// The Lagrangian's stage Hessians at the current point, written into the Newton system's
    /// stage matrices (which [`Workspace::build_matrices`] completes).
    pub(super) fn hessians<P: Ocp>(&mut self, problem: &P) {
        let n = self.n;
        for k in 0..n {
            if self.watch.stop_at(k) {
                return;
            }
            let (a, b) = (self.goff[k], self.goff[k + 1]);
            problem.stage_hessian(
                k,
                &state(&self.cur.w, &self.x0, k),
                &control(&self.cur.w, k),
                &self.cur.evals[k],
                1.0,
                &self.lam[k],
                &self.y[a..b],
                &mut self.kkt[k].H,
            );
        }
        let (a, b) = (self.goff[n], self.goff[n + 1]);
        problem.terminal_hessian(
            &state(&self.cur.w, &self.x0, n),
            &self.y[a..b],
            &mut self.hess_N,
        );
    }

    /// The Newton system at the current point: matrices and right-hand sides.
    pub(super) fn build_kkt(&mut self, mu: f64) {
        self.build_matrices();
        self.build_rhs(mu);
    }

    wide_twin! {
        /// The Newton system's matrices: barrier and constraint terms condensed into the stage
        /// Hessians from [`Workspace::hessians`] (Σ_w on the diagonal, Jgᵀ Σ_s Jg), and the dynamics
        /// Jacobians. Call after [`Workspace::hessians`], once per Hessian. A second-order
        /// correction keeps them and changes only the right-hand sides ([`Workspace::build_rhs`]).
        pub(super) fn build_matrices / build_matrices_avx2 / build_matrices_impl (&mut self) {
            let n = self.n;
            let nw = self.cur.w.len();
            let (zl, zu) = (&self.zl[..nw], &self.zu[..nw]);
            let (iwl, iwu) = (&self.iwl[..nw], &self.iwu[..nw]);
            let sigma_w = &mut self.sigma_w[..nw];
            for &i in &self.bounded {
                sigma_w[i] = zl[i].mul_add(iwl[i], zu[i] * iwu[i]);
            }
            let m = self.cur.s.len();
            let (vl, vu, isl, isu) = (&self.vl[..m], &self.vu[..m], &self.isl[..m], &self.isu[..m]);
            let sigma_s = &mut self.sigma_s[..m];
            for j in 0..m {
                sigma_s[j] = vl[j].mul_add(isl[j], vu[j] * isu[j]);
            }
            let sw = blocks(&self.sigma_w);
            for k in 0..n {
                let e = &self.cur.evals[k];
                let st = &mut self.kkt[k];
                let off = self.goff[k];
                for (j, row) in e.jg.iter().enumerate() {
                    add_outer(&mut st.H, row.as_slice(), self.sigma_s[off + j]);
                }
                for (i, v) in sw[k][..NU].iter().enumerate() {
                    st.H[(NX + i, NX + i)] += v;
                }
                if k > 0 {
                    for i in 0..NX {
                        st.H[(i, i)] += sw[k - 1][NU + i];
                    }
                }
                st.set_jacobian(&e.jf);
            }
            self.H_N = self.hess_N;
            let off = self.goff[n];
            for (j, row) in self.cur.term.jg.iter().enumerate() {
                add_outer(&mut self.H_N, row.as_slice(), self.sigma_s[off + j]);
            }
            for i in 0..NX {
                self.H_N[(i, i)] += sw[n - 1][NU + i];
            }
        }
    }

    wide_twin! {
        /// The Newton system's right-hand sides from the residuals `defect` and `rg`
        /// ([`Workspace::fill_rhs`] or [`Workspace::soc_rhs`]); Σ_s from [`Workspace::build_matrices`].
        pub(super) fn build_rhs / build_rhs_avx2 / build_rhs_impl (&mut self, mu: f64) {
            let n = self.n;
            let nw = self.cur.w.len();
            let (iwl, iwu) = (&self.iwl[..nw], &self.iwu[..nw]);
            let bgrad_w = &mut self.bgrad_w[..nw];
            for &i in &self.bounded {
                bgrad_w[i] = mu * (iwu[i] - iwl[i]);
            }
            let m = self.cur.s.len();
            let (sigma_s, rg) = (&self.sigma_s[..m], &self.step.rg[..m]);
            let (isl, isu) = (&self.isl[..m], &self.isu[..m]);
            let t = &mut self.t[..m];
            for j in 0..m {
                let bg = mu * (isu[j] - isl[j]);
                t[j] = sigma_s[j].mul_add(rg[j], bg);
            }
            let bw = blocks(&self.bgrad_w);
            for k in 0..n {
                let e = &self.cur.evals[k];
                let st = &mut self.kkt[k];
                st.q = e.grad;
                let off = self.goff[k];
                for (j, row) in e.jg.iter().enumerate() {
                    add_scaled(st.q.as_mut_slice(), row.as_slice(), self.t[off + j]);
                }
                for (q, v) in st.q.as_mut_slice()[NX..NX + NU].iter_mut().zip(&bw[k][..NU]) {
                    *q += v;
                }
                if k > 0 {
                    for i in 0..NX {
                        st.q[i] += bw[k - 1][NU + i];
                    }
                }
                st.c = self.step.defect[k];
            }
            self.q_N = VecX::zeros();
            let off = self.goff[n];
            for (j, row) in self.cur.term.jg.iter().enumerate() {
                add_scaled(self.q_N.as_mut_slice(), row.as_slice(), self.t[off + j]);
            }
            for i in 0..NX {
                self.q_N[i] += bw[n - 1][NU + i];
            }
        }
    }

    wide_twin! {
        /// Residual right-hand sides of the Newton system at the current point: dynamics defects and
        /// g − s.
        pub(super) fn fill_rhs / fill_rhs_avx2 / fill_rhs_impl (&mut self) {
            let n = self.n;
            let w = blocks(&self.cur.w);
            for ((d, e), wk) in self.step.defect[..n].iter_mut().zip(&self.cur.evals[..n]).zip(w) {
                for i in 0..NX {
                    d[i] = e.f[i] - wk[NU + i];
                }
            }
            let m = self.cur.s.len();
            let (rg, sv) = (&mut self.step.rg[..m], &self.cur.s[..m]);
            for k in 0..=n {
                let (a, b) = (self.goff[k], self.goff[k + 1]);
                let g = if k == n { &self.cur.term.g } else { &self.cur.evals[k].g };
                for ((r, s), g) in rg[a..b].iter_mut().zip(&sv[a..b]).zip(g) {
                    *r = g - s;
                }
            }
        }
    }

    /// Second-order correction right-hand sides α·r(current) + r(trial).
    pub(super) fn soc_rhs(&mut self, alpha: f64) {
        let n = self.n;
        for k in 0..n {
            for i in 0..NX {
                let t = self.trial.evals[k].f[i] - self.trial.w[xi(k + 1) + i];
                self.step.defect[k][i] = alpha * self.step.defect[k][i] + t;
            }
        }
        for k in 0..=n {
            for j in self.goff[k]..self.goff[k + 1] {
                let t = constraint_value(&self.trial.evals, &self.trial.term, &self.goff, k, j)
                    - self.trial.s[j];
                self.step.rg[j] = alpha * self.step.rg[j] + t;
            }
        }
    }

    wide_twin! {
        /// Flattens the QP step and back-substitutes slacks and multipliers.
        pub(super) fn expand_step / expand_step_avx2 / expand_step_impl (&mut self, mu: f64) {
            let n = self.n;
            for ((dw, du), dx) in self
                .step
                .dw
                .chunks_exact_mut(NS)
                .zip(&self.step.du)
                .zip(&self.step.dx[1..])
            {
                dw[..NU].copy_from_slice(du.as_slice());
                dw[NU..].copy_from_slice(dx.as_slice());
            }
            // The constraint rows' linearised change J Δz, stage by stage, into ds.
            for k in 0..=n {
                let (a, b) = (self.goff[k], self.goff[k + 1]);
                if a == b {
                    continue;
                }
                let mut dz = VecZ::zeros();
                dz.fixed_rows_mut::<NX>(0).copy_from(&self.step.dx[k]);
                if k < n {
                    dz.fixed_rows_mut::<NU>(NX).copy_from(&self.step.du[k]);
                }
                for (i, ds) in self.step.ds[a..b].iter_mut().enumerate() {
                    *ds = if k == n {
                        self.cur.term.jg[i].dot(&self.step.dx[n])
                    } else {
                        self.cur.evals[k].jg[i].dot(&dz)
                    };
                }
            }
            // Slacks and their multipliers, row by row (the slices have one length, so the
            // indexing below is checked once).
            let m = self.step.ds.len();
            let (rg, y, gl, gu) = (&self.step.rg[..m], &self.y[..m], &self.gl[..m], &self.gu[..m]);
            let (vl, vu, isl, isu) = (&self.vl[..m], &self.vu[..m], &self.isl[..m], &self.isu[..m]);
            let sigma_s = &self.sigma_s[..m];
            let (ds_all, dvl_all) = (&mut self.step.ds[..m], &mut self.step.dvl[..m]);
            let (dvu_all, dy_all) = (&mut self.step.dvu[..m], &mut self.step.dy[..m]);
            for j in 0..m {
                let ds = ds_all[j] + rg[j];
                ds_all[j] = ds;
                let (il, iu) = (isl[j], isu[j]);
                let mut rs = -y[j];
                dvl_all[j] = 0.0;
                dvu_all[j] = 0.0;
                if gl[j].is_finite() {
                    rs -= mu * il;
                    dvl_all[j] = (-vl[j] * il).mul_add(ds, mu.mul_add(il, -vl[j]));
                }
                if gu[j].is_finite() {
                    rs += mu * iu;
                    dvu_all[j] = (vu[j] * iu).mul_add(ds, mu.mul_add(iu, -vu[j]));
                }
                dy_all[j] = sigma_s[j].mul_add(ds, rs);
            }
            let nw = self.step.dw.len();
            let (dw, wl, wu) = (&self.step.dw[..nw], &self.wl[..nw], &self.wu[..nw]);
            let (zl, zu) = (&self.zl[..nw], &self.zu[..nw]);
            let (iwl, iwu) = (&self.iwl[..nw], &self.iwu[..nw]);
            let (dzl, dzu) = (&mut self.step.dzl[..nw], &mut self.step.dzu[..nw]);
            for &i in &self.bounded {
                let d = dw[i];
                dzl[i] = 0.0;
                dzu[i] = 0.0;
                if wl[i].is_finite() {
                    let ig = iwl[i];
                    dzl[i] = (-zl[i] * ig).mul_add(d, mu.mul_add(ig, -zl[i]));
                }
                if wu[i].is_finite() {
                    let ig = iwu[i];
                    dzu[i] = (zu[i] * ig).mul_add(d, mu.mul_add(ig, -zu[i]));
                }
            }
        }
    }

    /// Least-squares estimates of the dynamics and constraint multipliers at the starting point:
    /// the Newton system with a large δ on the Hessian (weighted as in inertia correction) gives
    /// a negligible primal step and multipliers λ that minimise ‖∇f + Jᵀλ‖ (Δw = −(∇f + Jᵀλ)/δ with J Δw ≈ 0). Starting
    /// from λ = 0 instead, the first step of a warm start would be driven by a large dual
    /// infeasibility and leave the solution. A cold start keeps the estimate only while it is
    /// moderate ([`LSQ_INIT_MAX`]). Leaves the multipliers as they were when the system cannot
    /// be factored, or its solution is not finite or has a multiplier above `largest` in
    /// magnitude.
    pub(super) fn estimate_multipliers<P: Ocp>(&mut self, problem: &P, mu: f64, largest: f64) {
        self.hessians(problem);
        if self.watch.tripped() {
            return;
        }
        self.fill_rhs();
        self.build_kkt(mu);
        if self
            .riccati
            .factor(&self.kkt, &self.H_N, LSQ_DELTA, &self.reg_weights)
            .is_err()
        {
            return;
        }
        self.riccati.solve(
            &self.kkt,
            &self.q_N,
            &mut self.step.dx,
            &mut self.step.du,
            &mut self.step.lam_qp,
        );
        self.expand_step(mu);
        let finite = self
            .step
            .lam_qp
            .iter()
            .all(|l| l.iter().all(|v| v.is_finite()))
            && self.step.dy.iter().all(|v| v.is_finite());
        let peak = self
            .step
            .lam_qp
            .iter()
            .map(|l| l.amax())
            .fold(0.0, f64::max);
        let peak =
            (self.y.iter().zip(&self.step.dy)).fold(peak, |m, (y, dy)| m.max((y + dy).abs()));
        if finite && peak <= largest {
            self.lam.copy_from_slice(&self.step.lam_qp);
            for (y, dy) in self.y.iter_mut().zip(&self.step.dy) {
                *y += dy;
            }
        }
    }
}

/// H += (r rᵀ) σ for a symmetric square `h` of side `r.len()`, skipping the columns where `r` is
/// zero (the constraint rows are sparse). Within a column the update is dense: adding the exact
/// zeros costs fewer instructions than testing for them and changes no value (bar the sign of a
/// zero).
pub(super) fn add_outer<const D: usize>(h: &mut SMatrix<f64, D, D>, r: &[f64], sigma: f64) {
    let r: &[f64; D] = r[..D].try_into().expect("row of length D");
    for (col, &ra) in h.as_mut_slice().chunks_exact_mut(D).zip(r) {
        if ra == 0.0 {
            continue;
        }
        let f = ra * sigma;
        for (c, &rb) in col.iter_mut().zip(r) {
            *c = rb.mul_add(f, *c);
        }
    }
}

/// y += r t (dense: the zeros of `r` add exact zeros).
pub(super) fn add_scaled(y: &mut [f64], r: &[f64], t: f64) {
    for (yi, &ri) in y.iter_mut().zip(r) {
        *yi = ri.mul_add(t, *yi);
    }
}

impl Workspace {
    /// Solves the factored Newton system for the step and back-substitutes the rest.
    pub(super) fn newton_step(&mut self, mu: f64) {
        let s = &mut self.step;
        self.riccati
            .solve(&self.kkt, &self.q_N, &mut s.dx, &mut s.du, &mut s.lam_qp);
        self.expand_step(mu);
    }

    /// Keeps the Newton step and its residuals ([`Workspace::restore_step`] brings them back).
    pub(super) fn save_step(&mut self) {
        self.saved.copy_from(&self.step);
    }

    /// Brings back what [`Workspace::save_step`] kept (the right-hand sides in the stage data
    /// stay those of the last solve; the next iteration rebuilds them).
    pub(super) fn restore_step(&mut self) {
        self.step.copy_from(&self.saved);
    }
}
