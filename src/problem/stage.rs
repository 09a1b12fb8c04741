//! The stage evaluations the solver calls: the Taylor step alone in the common case, and
//! otherwise the RK4 step's position change and the obstacle rows, differentiated by jets (first
//! and second order) through [`crate::model::Robot::offsets`].
use super::Problem;
use super::spec::CHECKS_PER_STEP;
use super::steps::{Upper, turned};
use crate::jet::{Dual, Jet, NV, Scalar};
use crate::model::Discretization;
use crate::solver::ocp::{HessZ, NZ, StageEval, VecU, VecX};
use crate::solver::wide::wide_twin;

impl Problem {
    /// Obstacle checkpoints of stage k: the sample itself is not one at k = 0 (it is the start).
    pub(super) fn checks_at(&self, k: usize) -> usize {
        CHECKS_PER_STEP - usize::from(k == 0)
    }

    /// The change of position over the step from (x, u), and at the checkpoints j/10 of the
    /// period when `checks` is not empty, by the problem's discretization, as jets or duals
    /// (`var(value, index)` makes variable `index` of (φ, v_R, v_L, u_R, u_L, T_s)).
    pub(super) fn offset_jets<S: Scalar>(
        &self,
        x: &VecX,
        u: &VecU,
        var: impl Fn(f64, usize) -> S,
        checks: &mut [[S; 2]],
    ) -> [S; 2] {
        self.robot.offsets(
            self.spec.discretization,
            var(x[2], 0),
            var(x[3], 1),
            var(x[4], 2),
            var(u[0], 3),
            var(u[1], 4),
            var(u[2], 5),
            checks,
        )
    }
}

/// A checkpoint's change of position from the stage's sample, with its gradient over
/// (φ, v_R, v_L, u_R, u_L, T_s).
pub(super) type Checkpoint = ([f64; 2], [[f64; NV]; 2]);

impl Problem {
    /// The change of position at each checkpoint j/10 of the period (j = 0: the sample itself),
    /// by the problem's discretization.
    #[inline(always)]
    pub(super) fn checkpoints(&self, x: &VecX, u: &VecU) -> [Checkpoint; CHECKS_PER_STEP] {
        let mut out = [([0.0; 2], [[0.0; NV]; 2]); CHECKS_PER_STEP];
        if matches!(self.spec.discretization, Discretization::Rk4 { .. }) {
            let mut duals = [[Dual::cst(0.0); 2]; CHECKS_PER_STEP];
            self.offset_jets(x, u, Dual::var, &mut duals);
            for (o, d) in out.iter_mut().zip(&duals) {
                *o = ([d[0].v, d[1].v], [d[0].g, d[1].g]);
            }
        } else if self.spec.discretization == Discretization::Exact {
            let q = [x[3], x[4], u[0], u[1], u[2]];
            let trig = x[2].sin_cos();
            let checks = self.robot.swept_checks::<true>(&q);
            for (j, (o, (a, da))) in out.iter_mut().skip(1).zip(&checks).enumerate() {
                *o = turned(*a, da, trig, (j + 1) as f64 / CHECKS_PER_STEP as f64);
            }
        } else {
            for (j, o) in out.iter_mut().enumerate().skip(1) {
                *o = self.taylor2_check(x, u, j as f64 / CHECKS_PER_STEP as f64);
            }
        }
        out
    }

    /// The values alone of [`Problem::checkpoints`], the same bit for bit, for the closed-form
    /// steps (`None` for RK4, whose values come with its duals).
    #[inline(always)]
    pub(super) fn checkpoint_values(
        &self,
        x: &VecX,
        u: &VecU,
    ) -> Option<[[f64; 2]; CHECKS_PER_STEP]> {
        if matches!(self.spec.discretization, Discretization::Rk4 { .. }) {
            return None;
        }
        let (sn, cs) = x[2].sin_cos();
        let mut out = [[0.0; 2]; CHECKS_PER_STEP];
        if self.spec.discretization == Discretization::Exact {
            let q = [x[3], x[4], u[0], u[1], u[2]];
            let checks = self.robot.swept_checks::<false>(&q);
            for (o, (a, _)) in out.iter_mut().skip(1).zip(&checks) {
                *o = [a[0] * cs - a[1] * sn, a[0] * sn + a[1] * cs];
            }
            return Some(out);
        }
        for (j, o) in out.iter_mut().enumerate().skip(1) {
            let s = j as f64 / CHECKS_PER_STEP as f64;
            let (a1, a2) = self.displacement_value(x, &VecU::new(u[0], u[1], u[2] * s));
            *o = [a1 * cs - a2 * sn, a1 * sn + a2 * cs];
        }
        Some(out)
    }

    /// Adds to `h` the Hessian over z of Σ_j (l_j · Δp_j), Δp_j the change of position at
    /// checkpoint j, for the weights `l` (one pair per checkpoint).
    #[inline(always)]
    pub(super) fn add_checkpoint_curvature(
        &self,
        x: &VecX,
        u: &VecU,
        l: &[[f64; 2]; CHECKS_PER_STEP],
        h: &mut Upper,
    ) {
        if matches!(self.spec.discretization, Discretization::Rk4 { .. }) {
            let mut jets = [[Jet::cst(0.0); 2]; CHECKS_PER_STEP];
            self.offset_jets(x, u, Jet::var, &mut jets);
            for (j, lj) in jets.iter().zip(l) {
                for i in 0..NV {
                    for c in i..NV {
                        h.0[2 + i][2 + c] += lj[0] * j[0].hess(i, c) + lj[1] * j[1].hess(i, c);
                    }
                }
            }
        } else {
            let trig = x[2].sin_cos();
            for (j, lj) in l.iter().enumerate().skip(1) {
                let s = j as f64 / CHECKS_PER_STEP as f64;
                self.add_taylor2_position_hessian(x, u, trig, s, lj[0], lj[1], h);
            }
        }
    }
}

/// The stage evaluations behind [`Ocp::eval_stage`] and [`Ocp::stage_hessian`], as
/// `wide_twin!`s (AVX2 builds where the CPU has it, the same values bit for bit).
impl Problem {
    wide_twin! {
        /// [`Ocp::eval_stage_values`]: the values alone for the Taylor step without obstacles,
        /// otherwise the whole evaluation.
        pub(super) fn eval_values_dispatch / eval_values_avx2 / eval_values_impl (
            &self,
            k: usize,
            x: &VecX,
            u: &VecU,
            out: &mut StageEval,
        ) -> bool {
            if self.beyond_taylor2() {
                // Called, not inlined: this twin stays small for the common case.
                self.eval_stage_dispatch(k, x, u, out);
                return true;
            }
            self.taylor2_values(x, u, out);
            false
        }
    }

    wide_twin! {
        /// [`Ocp::eval_stage_derivatives`] after values-only [`Problem::eval_values_impl`].
        pub(super) fn eval_derivatives_dispatch / eval_derivatives_avx2 / eval_derivatives_impl (
            &self,
            x: &VecX,
            u: &VecU,
            out: &mut StageEval,
        ) {
            self.taylor2_derivatives(x, u, out);
        }
    }

    wide_twin! {
        pub(super) fn eval_stage_dispatch / eval_stage_avx2 / eval_stage_impl (
            &self,
            k: usize,
            x: &VecX,
            u: &VecU,
            out: &mut StageEval,
        ) {
            self.taylor2_values(x, u, out);
            self.taylor2_derivatives(x, u, out);
            // The same test as the values-only twin's: there the split is taken exactly when
            // nothing below runs.
            if !self.beyond_taylor2() {
                return;
            }
            let f = &mut out.f;
            let jf = &mut out.jf;
            let rk4 = matches!(self.spec.discretization, Discretization::Rk4 { .. });
            let obstacles = !self.spec.obstacles.is_empty();
            // RK4: duals of the position change, at the checkpoints too.
            let mut dual_store;
            let duals: &[[Dual; 2]] = if rk4 {
                dual_store = [[Dual::cst(0.0); 2]; CHECKS_PER_STEP];
                let m = if obstacles { CHECKS_PER_STEP } else { 0 };
                let d = self.offset_jets(x, u, Dual::var, &mut dual_store[..m]);
                for row in 0..2 {
                    f[row] = x[row] + d[row].v;
                    for i in 0..NV {
                        jf[(row, 2 + i)] = d[row].g[i];
                    }
                }
                &dual_store
            } else {
                &[]
            };
            let first = CHECKS_PER_STEP - self.checks_at(k);
            let mk = self.checks_at(k);
            let closed = (!rk4).then(|| self.checkpoints(x, u));
            for (jj, check) in (first..CHECKS_PER_STEP).enumerate() {
                let (c, g) = match &closed {
                    Some(checks) => checks[check],
                    None => {
                        let d = &duals[check];
                        ([d[0].v, d[1].v], [d[0].g, d[1].g])
                    }
                };
                for (oi, o) in self.spec.obstacles.iter().enumerate() {
                    let idx = 2 + oi * mk + jj;
                    let r2 = self.inflated_radius(o).powi(2);
                    let (dx, dy) = (x[0] + c[0] - o.x, x[1] + c[1] - o.y);
                    out.g[idx] = (dx * dx + dy * dy) / r2;
                    let jg = &mut out.jg[idx];
                    jg.fill(0.0);
                    jg[0] = 2.0 * dx / r2;
                    jg[1] = 2.0 * dy / r2;
                    for i in 0..NV {
                        jg[2 + i] = 2.0 * (dx * g[0][i] + dy * g[1][i]) / r2;
                    }
                }
            }
        }
    }

    wide_twin! {
        #[allow(clippy::too_many_arguments)]
        pub(super) fn stage_hessian_dispatch / stage_hessian_avx2 / stage_hessian_impl (
            &self,
            k: usize,
            x: &VecX,
            u: &VecU,
            eval: &StageEval,
            sigma: f64,
            lambda: &VecX,
            y: &[f64],
            out: &mut HessZ,
        ) {
            if !self.beyond_taylor2() {
                // The common case in a function of its own, where every entry of the
                // accumulator is indexed by constants and can live in a register.
                self.taylor2_stage_hessian(x, u, eval, sigma, lambda, y, out);
                return;
            }
            let h = &mut Upper([[0.0; NZ]; NZ]);

            macro_rules! add {
                ($i:expr, $j:expr, $v:expr) => {
                    h.add($i, $j, $v)
                };
            }
            let rk4 = matches!(self.spec.discretization, Discretization::Rk4 { .. });
            let obstacles = !self.spec.obstacles.is_empty();
            // (sin φ, cos φ) for the Taylor terms, kept by eval_stage (RK4's jets carry their own).
            let trig = if rk4 { (0.0, 0.0) } else { (eval.aux[0], eval.aux[1]) };
            // RK4: jets of the position change (and at the checkpoints); λ_x Δx + λ_y Δy.
            // (Only initialised for RK4: zeroing twenty jets per stage would cost more than the rest.)
            let mut jet_store;
            let jets: &[[Jet; 2]] = if rk4 {
                jet_store = [[Jet::cst(0.0); 2]; CHECKS_PER_STEP];
                let m = if obstacles { CHECKS_PER_STEP } else { 0 };
                let d = self.offset_jets(x, u, Jet::var, &mut jet_store[..m]);
                for i in 0..NV {
                    for c in i..NV {
                        h.0[2 + i][2 + c] += lambda[0] * d[0].hess(i, c) + lambda[1] * d[1].hess(i, c);
                    }
                }
                &jet_store
            } else {
                &[]
            };
            if obstacles {
                // Per checkpoint, Σ_o w_o ∇²(|p − o|²) with w_o = 2 y_o / r_o²: the weights' sum W
                // on the Gauss-Newton part and (Σ w_o d_o) on the position change's curvature.
                let first = CHECKS_PER_STEP - self.checks_at(k);
                let mk = self.checks_at(k);
                let closed = (!rk4).then(|| self.checkpoints(x, u));
                for (jj, check) in (first..CHECKS_PER_STEP).enumerate() {
                    let frac = check as f64 / CHECKS_PER_STEP as f64;
                    let (c, g) = match &closed {
                        Some(checks) => checks[check],
                        None => {
                            let j = &jets[check];
                            ([j[0].v, j[1].v], [j[0].g, j[1].g])
                        }
                    };
                    let (mut wsum, mut lx, mut ly) = (0.0, 0.0, 0.0);
                    for (oi, o) in self.spec.obstacles.iter().enumerate() {
                        let w = 2.0 * y[2 + oi * mk + jj] / self.inflated_radius(o).powi(2);
                        wsum += w;
                        lx += w * (x[0] + c[0] - o.x);
                        ly += w * (x[1] + c[1] - o.y);
                    }
                    h.0[0][0] += wsum;
                    h.0[1][1] += wsum;
                    for i in 0..NV {
                        add!(0, 2 + i, wsum * g[0][i]);
                        add!(1, 2 + i, wsum * g[1][i]);
                        for q in i..NV {
                            h.0[2 + i][2 + q] += wsum * (g[0][i] * g[0][q] + g[1][i] * g[1][q]);
                        }
                    }
                    if rk4 {
                        let j = &jets[check];
                        for i in 0..NV {
                            for q in i..NV {
                                h.0[2 + i][2 + q] += lx * j[0].hess(i, q) + ly * j[1].hess(i, q);
                            }
                        }
                    } else if check > 0 {
                        self.add_taylor2_position_hessian(x, u, trig, frac, lx, ly, h);
                    }
                }
            }

            // Dynamics: λ_x f_x + λ_y f_y (the Taylor step's position rows).
            if !rk4 {
                self.add_taylor2_position_hessian(x, u, trig, 1.0, lambda[0], lambda[1], h);
            }
            self.add_stage_hessian_common(x, u, sigma, lambda, y, h);
            h.write(out);
        }
    }
}
