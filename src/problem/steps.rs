//! The stage rows with hand-written derivatives: the position change of the paper's Taylor step
//! f_D (eq. 7) or of the exact step ([`super::exact`]), the heading and wheel-speed rows both
//! share, and the cost and torque rows every discretization shares.
use super::Problem;
use super::spec::KineticEnergy;
use crate::jet::NV;
use crate::model::Discretization;
use crate::solver::ocp::{HessZ, NZ, StageEval, VecU, VecX, VecZ};

impl Problem {
    /// The kinetic-energy term of the Lagrangian, E_KE(ν), with its gradient and (constant) Hessian
    /// over (v_R, v_L).
    pub(super) fn kinetic(&self, vr: f64, vl: f64) -> (f64, [f64; 2], [[f64; 2]; 2]) {
        match self.spec.kinetic_energy {
            KineticEnergy::Wheels => (
                vr * vr + vl * vl,
                [2.0 * vr, 2.0 * vl],
                [[2.0, 0.0], [0.0, 2.0]],
            ),
            KineticEnergy::Body => {
                let (r, b) = (self.robot.r(), self.robot.b());
                let [v, w] = self.robot.body_velocity(vr, vl);
                let (a, d) = (r * r / 2.0, r * r / (2.0 * b * b));
                (
                    v * v + w * w,
                    [r * v + r * w / b, r * v - r * w / b],
                    [[a + d, a - d], [a - d, a + d]],
                )
            }
        }
    }

    /// Torque τ(x, u) with its gradient rows over z (indices 3..7 nonzero).
    pub(super) fn torque_with_grad(&self, x: &VecX, u: &VecU) -> ([f64; 2], [VecZ; 2]) {
        let (vr, vl) = (x[3], x[4]);
        let t = self.robot.torque(vr, vl, u[0], u[1]);
        let cp = self.coriolis_gain();
        let M = self.robot.M;
        let mut g0 = VecZ::zeros();
        let mut g1 = VecZ::zeros();
        g0[3] = cp * vl;
        g0[4] = cp * (vr - 2.0 * vl);
        g0[5] = M[(0, 0)];
        g0[6] = M[(0, 1)];
        g1[3] = -cp * (2.0 * vr - vl);
        g1[4] = cp * vr;
        g1[5] = M[(1, 0)];
        g1[6] = M[(1, 1)];
        (t, [g0, g1])
    }

    /// Displacement along the heading (a1) and across it (a2) over one step of the Taylor or the
    /// exact step, with their gradients over z = (x, y, φ, v_R, v_L, u_R, u_L, T_s), so that the
    /// position rows are p + R(φ) (a1, a2).
    #[inline(always)]
    pub(super) fn displacement(&self, x: &VecX, u: &VecU) -> (f64, f64, VecZ, VecZ) {
        if self.spec.discretization == Discretization::Exact {
            self.exact_displacement(x, u)
        } else {
            self.taylor2_displacement(x, u)
        }
    }

    /// [`Problem::displacement`] without its gradients.
    #[inline(always)]
    pub(super) fn displacement_value(&self, x: &VecX, u: &VecU) -> (f64, f64) {
        if self.spec.discretization == Discretization::Exact {
            let a = self.robot.swept_value(&[x[3], x[4], u[0], u[1], u[2]]);
            (a[0], a[1])
        } else {
            let (a1, a2, _, _) = self.taylor2_displacement(x, u);
            (a1, a2)
        }
    }

    /// [`Problem::displacement`] of the Taylor step:
    /// a1 = r/2 T_s (v_R + v_L) + r/4 T_s² (u_R + u_L), a2 = r²/(8b) T_s² (v_R² − v_L²).
    #[inline(always)]
    fn taylor2_displacement(&self, x: &VecX, u: &VecU) -> (f64, f64, VecZ, VecZ) {
        let (r, b) = (self.robot.r(), self.robot.b());
        let (vr, vl) = (x[3], x[4]);
        let ts = u[2];
        let (sum, usum) = (vr + vl, u[0] + u[1]);
        let k2 = r * r / (8.0 * b);
        let t2 = ts * ts;
        let a1 = r / 2.0 * ts * sum + r / 4.0 * t2 * usum;
        let a2 = k2 * t2 * (vr * vr - vl * vl);
        let mut da1 = VecZ::zeros();
        da1[3] = r / 2.0 * ts;
        da1[4] = r / 2.0 * ts;
        da1[5] = r / 4.0 * t2;
        da1[6] = r / 4.0 * t2;
        da1[7] = r / 2.0 * sum + r / 2.0 * ts * usum;
        let mut da2 = VecZ::zeros();
        da2[3] = 2.0 * k2 * t2 * vr;
        da2[4] = -2.0 * k2 * t2 * vl;
        da2[7] = 2.0 * k2 * ts * (vr * vr - vl * vl);
        (a1, a2, da1, da2)
    }

    /// The Taylor change of position over the fraction `s` of the period (τ = s T_s) from
    /// (x, u), with its gradient over (φ, v_R, v_L, u_R, u_L, T_s).
    pub(super) fn taylor2_check(&self, x: &VecX, u: &VecU, s: f64) -> ([f64; 2], [[f64; NV]; 2]) {
        let part = VecU::new(u[0], u[1], u[2] * s);
        let (a1, a2, da1, da2) = self.displacement(x, &part);
        let da = std::array::from_fn(|i| [da1[3 + i], da2[3 + i]]);
        turned([a1, a2], &da, x[2].sin_cos(), s)
    }

    /// Adds to `h` the Hessian over z of λ_x Δx + λ_y Δy, (Δx, Δy) the Taylor or exact change of
    /// position over the fraction `s` of the period (s = 1: the position rows). With P = λ_x cos φ +
    /// λ_y sin φ and Q = −λ_x sin φ + λ_y cos φ it is that of a1 P + a2 Q.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    pub(super) fn add_taylor2_position_hessian(
        &self,
        x: &VecX,
        u: &VecU,
        (sn, cs): (f64, f64),
        s: f64,
        lx: f64,
        ly: f64,
        h: &mut Upper,
    ) {
        if self.spec.discretization == Discretization::Exact {
            self.add_exact_position_hessian(x, u, (sn, cs), s, lx, ly, h);
            return;
        }
        let (r, b) = (self.robot.r(), self.robot.b());
        let (vr, vl) = (x[3], x[4]);
        let usum = u[0] + u[1];
        let k2 = r * r / (8.0 * b);
        let tau = u[2] * s;
        let t2 = tau * tau;
        let p = lx * cs + ly * sn;
        let q = -lx * sn + ly * cs;
        let (a1, a2, da1, da2) = self.displacement(x, &VecU::new(u[0], u[1], tau));
        h.add(2, 2, -(a1 * p + a2 * q));
        for j in 3..8 {
            let f = if j == 7 { s } else { 1.0 };
            h.add(2, j, (da1[j] * q - da2[j] * p) * f);
        }
        // Second derivatives of a1 (times P) and a2 (times Q) over (v_R, v_L, u_R, u_L, T_s);
        // each T_s derivative brings a factor s.
        h.add(
            7,
            7,
            (p * r / 2.0 * usum + q * 2.0 * k2 * (vr * vr - vl * vl)) * (s * s),
        );
        h.add(7, 3, (p * r / 2.0 + q * 4.0 * k2 * tau * vr) * s);
        h.add(7, 4, (p * r / 2.0 - q * 4.0 * k2 * tau * vl) * s);
        h.add(7, 5, (p * r / 2.0 * tau) * s);
        h.add(7, 6, (p * r / 2.0 * tau) * s);
        h.add(3, 3, q * 2.0 * k2 * t2);
        h.add(4, 4, -q * 2.0 * k2 * t2);
    }

    /// c' = c r / (2b): τ_R = … + c' (v_R − v_L) v_L, τ_L = … − c' (v_R − v_L) v_R.
    pub(super) fn coriolis_gain(&self) -> f64 {
        self.robot.c * self.robot.r() / (2.0 * self.robot.b())
    }
}

/// A symmetric matrix over z accumulated in its upper triangle (row-major), then written out
/// whole ([`Upper::write`]).
pub(super) struct Upper(pub(super) [[f64; NZ]; NZ]);

impl Upper {
    /// Entry (i, j) and its mirror (j, i) += v.
    #[inline(always)]
    pub(super) fn add(&mut self, i: usize, j: usize, v: f64) {
        let (a, b) = if i <= j { (i, j) } else { (j, i) };
        self.0[a][b] += v;
    }

    /// Both triangles into `h`.
    #[inline(always)]
    pub(super) fn write(&self, h: &mut HessZ) {
        let h = h.as_mut_slice();
        for j in 0..NZ {
            for i in 0..NZ {
                h[j * NZ + i] = if i <= j { self.0[i][j] } else { self.0[j][i] };
            }
        }
    }
}

/// The Taylor step's stage evaluation in two parts, values and first derivatives, which the
/// `wide_twin!`s below inline.
impl Problem {
    /// Values of the Taylor step's stage (f, cost, g's torque rows, and sin φ, cos φ into `aux`),
    /// the part of [`Problem::eval_stage_impl`] a line-search trial point needs.
    #[inline(always)]
    pub(super) fn taylor2_values(&self, x: &VecX, u: &VecU, out: &mut StageEval) {
        let (r, b) = (self.robot.r(), self.robot.b());
        let (phi, vr, vl) = (x[2], x[3], x[4]);
        let (ur, ul, ts) = (u[0], u[1], u[2]);
        let (sn, cs) = phi.sin_cos();
        out.aux = [sn, cs];
        let (diff, udiff) = (vr - vl, ur - ul);
        let t2 = ts * ts;
        let (a1, a2) = self.displacement_value(x, u);

        let f = &mut out.f;
        f[0] = x[0] + a1 * cs - a2 * sn;
        f[1] = x[1] + a1 * sn + a2 * cs;
        f[2] = phi + r / (2.0 * b) * ts * diff + r / (4.0 * b) * t2 * udiff;
        f[3] = vr + ts * ur;
        f[4] = vl + ts * ul;

        // Cost ℓ = σ T_s (α (τᵀτ + E_KE) + β).
        let (alpha, beta) = self.weights;
        let (tau, _) = self.torque_with_grad(x, u);
        let (ke, _, _) = self.kinetic(vr, vl);
        let g = alpha * (tau[0] * tau[0] + tau[1] * tau[1] + ke) + beta;
        out.cost = ts * g;
        out.g[0] = tau[0];
        out.g[1] = tau[1];
    }

    /// First derivatives of the Taylor step's stage (∂f/∂z, ∇ℓ, the torque rows of ∂g/∂z) at the
    /// point whose values [`Problem::taylor2_values`] wrote into `out` (its `aux` included).
    #[inline(always)]
    pub(super) fn taylor2_derivatives(&self, x: &VecX, u: &VecU, out: &mut StageEval) {
        let (r, b) = (self.robot.r(), self.robot.b());
        let (vr, vl) = (x[3], x[4]);
        let (ur, ul, ts) = (u[0], u[1], u[2]);
        let [sn, cs] = out.aux;
        let (diff, udiff) = (vr - vl, ur - ul);
        let t2 = ts * ts;
        let (a1, a2, da1, da2) = self.displacement(x, u);

        let jf = &mut out.jf;
        jf.fill(0.0);
        for j in 3..8 {
            jf[(0, j)] = da1[j] * cs - da2[j] * sn;
            jf[(1, j)] = da1[j] * sn + da2[j] * cs;
        }
        jf[(0, 0)] = 1.0;
        jf[(1, 1)] = 1.0;
        jf[(0, 2)] = -a1 * sn - a2 * cs;
        jf[(1, 2)] = a1 * cs - a2 * sn;
        let rb = r / (2.0 * b);
        jf[(2, 2)] = 1.0;
        jf[(2, 3)] = rb * ts;
        jf[(2, 4)] = -rb * ts;
        jf[(2, 5)] = rb / 2.0 * t2;
        jf[(2, 6)] = -rb / 2.0 * t2;
        jf[(2, 7)] = rb * diff + rb * ts * udiff;
        jf[(3, 3)] = 1.0;
        jf[(3, 5)] = ts;
        jf[(3, 7)] = ur;
        jf[(4, 4)] = 1.0;
        jf[(4, 6)] = ts;
        jf[(4, 7)] = ul;

        let (alpha, beta) = self.weights;
        let (tau, dtau) = self.torque_with_grad(x, u);
        let (ke, dke, _) = self.kinetic(vr, vl);
        let g = alpha * (tau[0] * tau[0] + tau[1] * tau[1] + ke) + beta;
        let mut dg = (dtau[0] * (2.0 * alpha * tau[0])) + (dtau[1] * (2.0 * alpha * tau[1]));
        dg[3] += alpha * dke[0];
        dg[4] += alpha * dke[1];
        out.grad = dg * ts;
        out.grad[7] = g;
        out.jg[0] = dtau[0];
        out.jg[1] = dtau[1];
    }

    /// [`Ocp::stage_hessian`] for the Taylor step without obstacles: the position rows and
    /// [`Problem::add_stage_hessian_common`], the same operations in the same order as the
    /// general case.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    pub(super) fn taylor2_stage_hessian(
        &self,
        x: &VecX,
        u: &VecU,
        eval: &StageEval,
        sigma: f64,
        lambda: &VecX,
        y: &[f64],
        out: &mut HessZ,
    ) {
        let h = &mut Upper([[0.0; NZ]; NZ]);
        let trig = (eval.aux[0], eval.aux[1]);
        self.add_taylor2_position_hessian(x, u, trig, 1.0, lambda[0], lambda[1], h);
        self.add_stage_hessian_common(x, u, sigma, lambda, y, h);
        h.write(out);
    }

    /// The stage Hessian's terms that every discretization shares: the heading and wheel-speed
    /// rows of f, the torques' curvature weighted by their multipliers and the cost.
    #[inline(always)]
    pub(super) fn add_stage_hessian_common(
        &self,
        x: &VecX,
        u: &VecU,
        sigma: f64,
        lambda: &VecX,
        y: &[f64],
        h: &mut Upper,
    ) {
        let (r, b) = (self.robot.r(), self.robot.b());
        let (vr, vl) = (x[3], x[4]);
        let (ur, ul, ts) = (u[0], u[1], u[2]);
        let udiff = ur - ul;
        macro_rules! add {
            ($i:expr, $j:expr, $v:expr) => {
                h.add($i, $j, $v)
            };
        }
        // Heading row: φ + rb T_s (v_R − v_L) + rb/2 T_s² (u_R − u_L).
        let rb = r / (2.0 * b);
        let lp = lambda[2];
        add!(7, 7, lp * rb * udiff);
        add!(7, 3, lp * rb);
        add!(7, 4, -lp * rb);
        add!(7, 5, lp * rb * ts);
        add!(7, 6, -lp * rb * ts);
        // Wheel speed rows: v + T_s u.
        add!(7, 5, lambda[3]);
        add!(7, 6, lambda[4]);

        // Torque terms: ∇²τ_R has (v_R,v_L) = c', (v_L,v_L) = −2c'; ∇²τ_L has (v_R,v_R) = −2c', (v_R,v_L) = c'.
        let alpha = self.weights.0;
        let cp = self.coriolis_gain();
        let (tau, dtau) = self.torque_with_grad(x, u);
        let (_, dke, hke) = self.kinetic(vr, vl);
        let s = sigma;
        // Weight on ∇²τ_i: constraint multiplier plus the cost's 2 α τ_i σ T_s.
        let wr = y[0] + s * ts * 2.0 * alpha * tau[0];
        let wl = y[1] + s * ts * 2.0 * alpha * tau[1];
        add!(3, 4, wr * cp + wl * cp);
        add!(4, 4, -2.0 * cp * wr);
        add!(3, 3, -2.0 * cp * wl);
        // Cost: σ T_s (α(τᵀτ + E_KE) + β): Gauss-Newton part 2ασT_s ∇τ∇τᵀ, E_KE's Hessian, and the
        // cross terms with T_s, ∂²/∂T_s∂w = σ ∂g/∂w.
        let c2 = 2.0 * alpha * s * ts;
        for i in 3..7 {
            for j in i..7 {
                h.0[i][j] += c2 * (dtau[0][i] * dtau[0][j] + dtau[1][i] * dtau[1][j]);
            }
        }
        for (i, row) in hke.iter().enumerate() {
            for (j, v) in row.iter().enumerate().skip(i) {
                h.0[3 + i][3 + j] += s * ts * alpha * v;
            }
        }
        let mut dg = (dtau[0] * (2.0 * alpha * tau[0])) + (dtau[1] * (2.0 * alpha * tau[1]));
        dg[3] += alpha * dke[0];
        dg[4] += alpha * dke[1];
        for j in 3..7 {
            add!(7, j, s * dg[j]);
        }
    }

    /// Whether a stage's evaluation has more than the closed-form steps' torque rows: RK4
    /// dynamics or obstacle checkpoints.
    pub(super) fn beyond_taylor2(&self) -> bool {
        matches!(self.spec.discretization, Discretization::Rk4 { .. })
            || !self.spec.obstacles.is_empty()
    }
}

/// A checkpoint's change of position A (in the frame of the heading at the period's start) with
/// its gradient `da` over (v_R, v_L, u_R, u_L, τ), turned by the heading (sin φ, cos φ): the
/// change and its gradient over (φ, v_R, v_L, u_R, u_L, T_s), where ∂/∂T_s = s ∂/∂τ.
pub(super) fn turned(
    a: [f64; 2],
    da: &[[f64; 2]; 5],
    (sn, cs): (f64, f64),
    s: f64,
) -> ([f64; 2], [[f64; NV]; 2]) {
    let mut g = [[0.0; NV]; 2];
    g[0][0] = -a[0] * sn - a[1] * cs;
    g[1][0] = a[0] * cs - a[1] * sn;
    for (i, d) in da.iter().enumerate() {
        let f = if i == 4 { s } else { 1.0 };
        g[0][i + 1] = (d[0] * cs - d[1] * sn) * f;
        g[1][i + 1] = (d[0] * sn + d[1] * cs) * f;
    }
    ([a[0] * cs - a[1] * sn, a[0] * sn + a[1] * cs], g)
}
