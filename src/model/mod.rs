//! The differential-drive robot (paper §II).
//!
//! State **x** = (x, y, φ, θ_R, θ_L, v_R, v_L) (eq. 2): position, heading, wheel angles and wheel
//! angular velocities ν = (v_R, v_L). With the feedback linearisation τ = M u + V(ν) ν (eq. 14) the
//! wheel accelerations u = (u_R, u_L) are the inputs and the dynamics are ẋ = [S ν; u] (eq. 3).
//! The discrete model f_D (eq. 7) is the 2nd-order Taylor expansion (eq. 5–6) of that flow over one
//! sampling period T_s, written by the paper as x(k+1) = A(x, T_s) x + B(x, T_s) u.
//!
//! M and V, with the paper's sign slips corrected: m = m_c + 2 m_w, I = m_c d² + 2 m_w b² + I_c + 2 I_m,
//! M = [[r²(mb²+I)/(4b²) + I_w, r²(mb²−I)/(4b²)], [r²(mb²−I)/(4b²), r²(mb²+I)/(4b²) + I_w]],
//! V = [[0, c φ̇], [−c φ̇, 0]] with c = r² m_c d / (2b) and φ̇ = r (v_R − v_L) / (2b).
#![allow(non_snake_case)]

use crate::jet::Scalar;
use nalgebra::{Matrix2, SMatrix, Vector2};

mod checks;
mod exact;
pub use checks::{CHECKS_PER_PERIOD, Check};
pub use exact::{Accuracy, Stretch, Weighted};

/// How one sampling period of the dynamics is discretized, in the NLP and in its re-simulation.
/// The heading and wheel speeds are exact under constant u with each (they are polynomials in
/// time); the methods differ in the position.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Discretization {
    /// The exact step: the position's integral by Gauss–Legendre quadrature to rounding error
    /// ([`Robot::swept`]). The default.
    #[default]
    Exact,
    /// The paper's 2nd-order Taylor step f_D (eq. 7).
    Taylor2,
    /// The classical Runge-Kutta method on ẋ = f(x) + g u with this many equal substeps per
    /// period (1 to [`MAX_SUBSTEPS`]).
    Rk4 {
        /// Substeps per sampling period.
        substeps: usize,
    },
}

/// Nodes on [0, 1] and weights of 3-point Gauss–Legendre quadrature (exact to degree 5).
const GAUSS_LEGENDRE_3: [(f64, f64); 3] = [
    (0.5 - 0.5 * 0.774_596_669_241_483_4, 5.0 / 18.0),
    (0.5, 8.0 / 18.0),
    (0.5 + 0.5 * 0.774_596_669_241_483_4, 5.0 / 18.0),
];

/// Most RK4 substeps per period.
pub const MAX_SUBSTEPS: usize = 32;
/// Default RK4 substeps per period.
pub const DEFAULT_SUBSTEPS: usize = 4;

/// Full robot state (x, y, φ, θ_R, θ_L, v_R, v_L) of eq. (2).
pub type State = [f64; 7];

/// A parameter of [`RobotParams`], as validation names it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RobotField {
    /// r.
    WheelRadius,
    /// b.
    HalfWidth,
    /// d.
    MassOffset,
    /// m_c.
    BodyMass,
    /// m_w.
    WheelMass,
    /// I_c.
    BodyInertia,
    /// I_w.
    WheelInertia,
    /// I_m.
    MotorInertia,
}

/// Physical parameters of the robot. The default is the preset of Fukao, Nakagawa and Adachi
/// (IEEE T-RA 2000), which reproduces the paper's Table I.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobotParams {
    /// Wheel radius r (m). Default 0.15.
    pub wheel_radius: f64,
    /// Half of the axle width b (m): distance from the robot's centre to each wheel. Default 0.75.
    pub half_width: f64,
    /// Offset d of the body's centre of mass ahead of the axle (m). Default 0.3.
    pub mass_offset: f64,
    /// Body mass m_c (kg). Default 30.
    pub body_mass: f64,
    /// Mass of one wheel m_w (kg). Default 1.
    pub wheel_mass: f64,
    /// Body moment of inertia I_c about the vertical axis (kg m²). Default 15.625.
    pub body_inertia: f64,
    /// Wheel moment of inertia I_w about its axle (kg m²). Default 0.005.
    pub wheel_inertia: f64,
    /// Motor-and-wheel inertia I_m about a diameter (kg m²). Default 0.0025.
    pub motor_inertia: f64,
}

impl Default for RobotParams {
    fn default() -> Self {
        Self {
            wheel_radius: 0.15,
            half_width: 0.75,
            mass_offset: 0.3,
            body_mass: 30.0,
            wheel_mass: 1.0,
            body_inertia: 15.625,
            wheel_inertia: 0.005,
            motor_inertia: 0.0025,
        }
    }
}

/// A robot whose derived quantities (M, the Coriolis gain) have been computed once.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Robot {
    /// The parameters this robot was built from.
    pub params: RobotParams,
    /// Inertia matrix M of eq. (2), symmetric positive definite.
    pub M: Matrix2<f64>,
    /// Coriolis coefficient c = r² m_c d / (2b) of V.
    pub c: f64,
}

impl Robot {
    /// Derives M and c from the parameters. The parameters must be physically valid (see
    /// [`RobotParams::problems`]); the problem layer checks that before building a robot.
    pub fn new(params: RobotParams) -> Self {
        let RobotParams {
            wheel_radius: r,
            half_width: b,
            mass_offset: d,
            body_mass: mc,
            wheel_mass: mw,
            body_inertia: ic,
            wheel_inertia: iw,
            motor_inertia: im,
        } = params;
        let m = mc + 2.0 * mw;
        let i = mc * d * d + 2.0 * mw * b * b + ic + 2.0 * im;
        let k = r * r / (4.0 * b * b);
        let diag = k * (m * b * b + i) + iw;
        let off = k * (m * b * b - i);
        Self {
            params,
            M: Matrix2::new(diag, off, off, diag),
            c: r * r * mc * d / (2.0 * b),
        }
    }

    /// Wheel radius r.
    #[inline]
    pub fn r(&self) -> f64 {
        self.params.wheel_radius
    }

    /// Half axle width b.
    #[inline]
    pub fn b(&self) -> f64 {
        self.params.half_width
    }

    /// Coriolis matrix V(ν) = [[0, c φ̇], [−c φ̇, 0]].
    pub fn V(&self, v_r: f64, v_l: f64) -> Matrix2<f64> {
        let w = self.c * self.heading_rate(v_r, v_l);
        Matrix2::new(0.0, w, -w, 0.0)
    }

    /// φ̇ = r (v_R − v_L) / (2b).
    #[inline]
    pub fn heading_rate(&self, v_r: f64, v_l: f64) -> f64 {
        self.r() * (v_r - v_l) / (2.0 * self.b())
    }

    /// Wheel torques τ = M u + V(ν) ν (eq. 14).
    pub fn torque(&self, v_r: f64, v_l: f64, u_r: f64, u_l: f64) -> [f64; 2] {
        let t = self.M * Vector2::new(u_r, u_l) + self.V(v_r, v_l) * Vector2::new(v_r, v_l);
        [t.x, t.y]
    }

    /// Body velocities (v, ω) = Ω⁻¹ ν (eq. 17–18): v = r (v_R + v_L)/2, ω = r (v_R − v_L)/(2b).
    #[inline]
    pub fn body_velocity(&self, v_r: f64, v_l: f64) -> [f64; 2] {
        [self.r() * (v_r + v_l) / 2.0, self.heading_rate(v_r, v_l)]
    }

    /// Continuous dynamics ẋ = f(x) + g u of eq. (3).
    pub fn flow(&self, x: &State, u: [f64; 2]) -> State {
        let (r, b) = (self.r(), self.b());
        let (s, c) = x[2].sin_cos();
        let sum = x[5] + x[6];
        [
            r / 2.0 * sum * c,
            r / 2.0 * sum * s,
            r / (2.0 * b) * (x[5] - x[6]),
            x[5],
            x[6],
            u[0],
            u[1],
        ]
    }

    /// The continuous dynamics of eq. (3) integrated over `duration` under constant `u` by the
    /// classical Runge-Kutta method with `substeps` equal substeps (accurate to O(h⁴)).
    pub fn integrate(&self, x: &State, u: [f64; 2], duration: f64, substeps: usize) -> State {
        let n = substeps.max(1);
        let h = duration / n as f64;
        let mut x = *x;
        let axpy =
            |x: &State, k: &State, a: f64| -> State { std::array::from_fn(|i| x[i] + a * k[i]) };
        for _ in 0..n {
            let k1 = self.flow(&x, u);
            let k2 = self.flow(&axpy(&x, &k1, h / 2.0), u);
            let k3 = self.flow(&axpy(&x, &k2, h / 2.0), u);
            let k4 = self.flow(&axpy(&x, &k3, h), u);
            x = std::array::from_fn(|i| {
                x[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
            });
        }
        x
    }

    /// The continuous dynamics of eq. (3) integrated over `duration` under constant `u`, exact
    /// but for the position. Under constant wheel accelerations the wheel speeds are linear in
    /// time and the heading and wheel angles quadratic, so those are evaluated in closed form;
    /// only the position's ∫ v cos φ dt and ∫ v sin φ dt are integrated numerically, by
    /// `panels` equal panels of 3-point Gauss–Legendre quadrature (error O(h⁶) per unit time).
    pub fn integrate_exact(&self, x: &State, u: [f64; 2], duration: f64, panels: usize) -> State {
        let (r, b) = (self.r(), self.b());
        let (vr, vl) = (x[5], x[6]);
        let (sum, diff) = (vr + vl, vr - vl);
        let (usum, udiff) = (u[0] + u[1], u[0] - u[1]);
        let speed = |t: f64| r / 2.0 * (sum + usum * t);
        let heading = |t: f64| x[2] + r / (2.0 * b) * (diff * t + udiff * t * t / 2.0);
        let n = panels.max(1);
        let h = duration / n as f64;
        let (mut px, mut py) = (x[0], x[1]);
        for i in 0..n {
            let t0 = i as f64 * h;
            for (node, weight) in GAUSS_LEGENDRE_3 {
                let t = t0 + node * h;
                let (s, c) = heading(t).sin_cos();
                let v = weight * h * speed(t);
                px += v * c;
                py += v * s;
            }
        }
        let mut end = self.evolve(x, u, duration);
        end[0] = px;
        end[1] = py;
        end
    }

    /// The state `t` after `x` under constant `u`, exact in closed form but for the position,
    /// which is left as it is: the heading and wheel angles are quadratic in time, the speeds
    /// linear.
    pub fn evolve(&self, x: &State, u: [f64; 2], t: f64) -> State {
        let (r, b) = (self.r(), self.b());
        let (vr, vl) = (x[5], x[6]);
        let turn = r / (2.0 * b) * ((vr - vl) * t + (u[0] - u[1]) * t * t / 2.0);
        [
            x[0],
            x[1],
            x[2] + turn,
            x[3] + vr * t + u[0] * t * t / 2.0,
            x[4] + vl * t + u[1] * t * t / 2.0,
            vr + u[0] * t,
            vl + u[1] * t,
        ]
    }

    /// The discrete model f_D(x, u, T_s) of eq. (7): the 2nd-order Taylor step, written out.
    pub fn step(&self, x: &State, u: [f64; 2], ts: f64) -> State {
        let (r, b) = (self.r(), self.b());
        let (s, c) = x[2].sin_cos();
        let (vr, vl) = (x[5], x[6]);
        // Along-heading and lateral displacement in the robot's frame at the start of the step.
        let along = r / 2.0 * ts * (vr + vl) + r / 4.0 * ts * ts * (u[0] + u[1]);
        let lateral = r * r / (8.0 * b) * ts * ts * (vr + vl) * (vr - vl);
        [
            x[0] + along * c - lateral * s,
            x[1] + along * s + lateral * c,
            x[2] + r / (2.0 * b) * ts * (vr - vl) + r / (4.0 * b) * ts * ts * (u[0] - u[1]),
            x[3] + ts * vr + ts * ts / 2.0 * u[0],
            x[4] + ts * vl + ts * ts / 2.0 * u[1],
            vr + ts * u[0],
            vl + ts * u[1],
        ]
    }

    /// One step of `disc` from `x` under `u` for `ts`: [`Robot::step`] for Taylor2; otherwise
    /// the position of the exact step or of RK4 and the exact heading, wheel angles and speeds.
    pub fn advance(&self, x: &State, u: [f64; 2], ts: f64, disc: Discretization) -> State {
        let mut next = self.step(x, u, ts);
        let d = match disc {
            Discretization::Taylor2 => return next,
            Discretization::Exact => {
                let q = [x[5], x[6], u[0], u[1], ts];
                let a = self.swept_value(&q);
                let (s, c) = x[2].sin_cos();
                [a[0] * c - a[1] * s, a[0] * s + a[1] * c]
            }
            Discretization::Rk4 { .. } => {
                self.offsets(disc, x[2], x[5], x[6], u[0], u[1], ts, &mut [])
            }
        };
        next[0] = x[0] + d[0];
        next[1] = x[1] + d[1];
        next
    }

    /// The change of position over `tau` from heading φ and wheel speeds (v_R, v_L) under constant
    /// (u_R, u_L), by the 2nd-order Taylor formula of f_D.
    #[allow(clippy::too_many_arguments)]
    pub fn taylor2_offset<S: Scalar>(&self, phi: S, vr: S, vl: S, ur: S, ul: S, tau: S) -> [S; 2] {
        let (r, b) = (self.r(), self.b());
        let (s, c) = phi.sin_cos();
        let t2 = tau * tau;
        let along = (tau * (vr + vl)).scale(r / 2.0) + (t2 * (ur + ul)).scale(r / 4.0);
        let lateral = (t2 * (vr + vl) * (vr - vl)).scale(r * r / (8.0 * b));
        [along * c - lateral * s, along * s + lateral * c]
    }

    /// One RK4 substep of length `h` of the reduced state (x, y, φ, v_R, v_L).
    fn rk4_substep<S: Scalar>(&self, z: [S; 5], ur: S, ul: S, h: S) -> [S; 5] {
        let (r, b) = (self.r(), self.b());
        let flow = |z: &[S; 5]| -> [S; 5] {
            let (s, c) = z[2].sin_cos();
            let v = (z[3] + z[4]).scale(r / 2.0);
            [v * c, v * s, (z[3] - z[4]).scale(r / (2.0 * b)), ur, ul]
        };
        let axpy =
            |z: &[S; 5], k: &[S; 5], a: S| -> [S; 5] { std::array::from_fn(|i| z[i] + a * k[i]) };
        let half = h.scale(0.5);
        let k1 = flow(&z);
        let k2 = flow(&axpy(&z, &k1, half));
        let k3 = flow(&axpy(&z, &k2, half));
        let k4 = flow(&axpy(&z, &k3, h));
        let sixth = h.scale(1.0 / 6.0);
        std::array::from_fn(|i| z[i] + sixth * (k1[i] + (k2[i] + k3[i]).scale(2.0) + k4[i]))
    }

    /// The change of position over one period `ts` by `disc`, from heading φ and wheel speeds
    /// (v_R, v_L) under constant (u_R, u_L). When `checks` is not empty it also receives the
    /// change of position at the fractions j/m of the period, j = 0..m with m = `checks.len()`:
    /// for Taylor2 and the exact step, that step of that length; for RK4 one RK4 step from the
    /// last substep boundary before it (shorter than a substep).
    #[allow(clippy::too_many_arguments)]
    pub fn offsets<S: Scalar>(
        &self,
        disc: Discretization,
        phi: S,
        vr: S,
        vl: S,
        ur: S,
        ul: S,
        ts: S,
        checks: &mut [[S; 2]],
    ) -> [S; 2] {
        let m = checks.len();
        match disc {
            Discretization::Exact => {
                let (s, c) = phi.sin_cos();
                let turned = |tau: S| {
                    let a = self.swept(vr, vl, ur, ul, tau, Accuracy::Value);
                    [a[0] * c - a[1] * s, a[0] * s + a[1] * c]
                };
                for (j, check) in checks.iter_mut().enumerate() {
                    *check = if j == 0 {
                        [S::cst(0.0), S::cst(0.0)]
                    } else {
                        turned(ts.scale(j as f64 / m as f64))
                    };
                }
                turned(ts)
            }
            Discretization::Taylor2 => {
                for (j, c) in checks.iter_mut().enumerate() {
                    *c = if j == 0 {
                        [S::cst(0.0), S::cst(0.0)]
                    } else {
                        self.taylor2_offset(phi, vr, vl, ur, ul, ts.scale(j as f64 / m as f64))
                    };
                }
                self.taylor2_offset(phi, vr, vl, ur, ul, ts)
            }
            Discretization::Rk4 { substeps } => {
                let n = substeps.max(1);
                let h = ts.scale(1.0 / n as f64);
                let mut z = [S::cst(0.0), S::cst(0.0), phi, vr, vl];
                let mut j = 0;
                for i in 0..n {
                    // Checkpoints j/m in [i/n, (i+1)/n).
                    while j < m && j * n < (i + 1) * m {
                        let frac = j as f64 / m as f64 - i as f64 / n as f64;
                        checks[j] = if frac == 0.0 {
                            [z[0], z[1]]
                        } else {
                            let d = self.rk4_substep(z, ur, ul, ts.scale(frac));
                            [d[0], d[1]]
                        };
                        j += 1;
                    }
                    z = self.rk4_substep(z, ur, ul, h);
                }
                [z[0], z[1]]
            }
        }
    }

    /// The paper's A(x, T_s) of eq. (7), literally.
    pub fn paper_A(&self, x: &State, ts: f64) -> SMatrix<f64, 7, 7> {
        let (r, b) = (self.r(), self.b());
        let (s, c) = x[2].sin_cos();
        let sum = x[5] + x[6];
        let q = ts * ts * r * r / (8.0 * b) * sum;
        let mut a = SMatrix::<f64, 7, 7>::identity();
        let abar = [
            [ts * r / 2.0 * c - q * s, ts * r / 2.0 * c + q * s],
            [ts * r / 2.0 * s + q * c, ts * r / 2.0 * s - q * c],
            [ts * r / (2.0 * b), -ts * r / (2.0 * b)],
            [ts, 0.0],
            [0.0, ts],
        ];
        for (i, row) in abar.iter().enumerate() {
            a[(i, 5)] = row[0];
            a[(i, 6)] = row[1];
        }
        a
    }

    /// The paper's B(x, T_s) of eq. (7), literally.
    pub fn paper_B(&self, x: &State, ts: f64) -> SMatrix<f64, 7, 2> {
        let (r, b) = (self.r(), self.b());
        let (s, c) = x[2].sin_cos();
        let t2 = ts * ts;
        SMatrix::<f64, 7, 2>::from_row_slice(&[
            t2 * r / 4.0 * c,
            t2 * r / 4.0 * c,
            t2 * r / 4.0 * s,
            t2 * r / 4.0 * s,
            t2 * r / (4.0 * b),
            -t2 * r / (4.0 * b),
            t2 / 2.0,
            0.0,
            0.0,
            t2 / 2.0,
            ts,
            0.0,
            0.0,
            ts,
        ])
    }
}

impl RobotParams {
    /// What makes this parameter set physically invalid, as (field, message) pairs; empty when valid.
    pub fn problems(&self) -> Vec<(RobotField, String)> {
        use RobotField as F;
        let mut out = Vec::new();
        let fields: [(RobotField, f64, bool); 8] = [
            (F::WheelRadius, self.wheel_radius, true),
            (F::HalfWidth, self.half_width, true),
            (F::MassOffset, self.mass_offset, false),
            (F::BodyMass, self.body_mass, true),
            (F::WheelMass, self.wheel_mass, false),
            (F::BodyInertia, self.body_inertia, false),
            (F::WheelInertia, self.wheel_inertia, false),
            (F::MotorInertia, self.motor_inertia, false),
        ];
        for (name, value, strictly_positive) in fields {
            if !value.is_finite() {
                out.push((name, "must be a finite number".to_string()));
            } else if strictly_positive && value <= 0.0 {
                out.push((name, "must be greater than 0".to_string()));
            } else if !strictly_positive && name != F::MassOffset && value < 0.0 {
                out.push((name, "must not be negative".to_string()));
            } else if value.abs() > 1e6 {
                out.push((name, "must be at most 1e6 in magnitude".to_string()));
            }
        }
        if out.is_empty() {
            let robot = Robot::new(*self);
            let m = robot.M;
            // M = [[p, q], [q, p]] is positive definite iff p > |q|; well conditioned enough to invert.
            // Written so that NaN entries fail the test too.
            let definite = m[(0, 0)] - m[(0, 1)].abs() > 1e-9 * m[(0, 0)].abs().max(1e-300);
            if !definite {
                out.push((
                    F::BodyInertia,
                    "the inertia matrix M is not positive definite (give the body some inertia)"
                        .to_string(),
                ));
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lcg(seed: &mut u64) -> f64 {
        *seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((*seed >> 11) as f64) / ((1u64 << 53) as f64)
    }

    #[test]
    fn step_equals_paper_A_x_plus_B_u() {
        let robot = Robot::new(RobotParams::default());
        let mut seed = 7;
        for _ in 0..200 {
            let mut x = [0.0; 7];
            for xi in x.iter_mut() {
                *xi = 20.0 * lcg(&mut seed) - 10.0;
            }
            let u = [4.0 * lcg(&mut seed) - 2.0, 4.0 * lcg(&mut seed) - 2.0];
            let ts = 2.0 * lcg(&mut seed);
            let xv = SMatrix::<f64, 7, 1>::from_row_slice(&x);
            let uv = SMatrix::<f64, 2, 1>::from_row_slice(&u);
            let paper = robot.paper_A(&x, ts) * xv + robot.paper_B(&x, ts) * uv;
            let ours = robot.step(&x, u, ts);
            for i in 0..7 {
                assert!(
                    (paper[i] - ours[i]).abs() <= 1e-12 * (1.0 + paper[i].abs()),
                    "entry {i}: paper {} ours {}",
                    paper[i],
                    ours[i]
                );
            }
        }
    }

    #[test]
    fn step_is_second_order_taylor_of_flow() {
        // f_D = x + T f + T²/2 (∂f/∂x) f: check against a finite-difference D^[2] (eq. 6).
        let robot = Robot::new(RobotParams::default());
        let x = [1.0, -2.0, 0.7, 0.3, -0.1, 1.3, 0.4];
        let u = [0.5, -0.8];
        let ts = 0.37;
        let f = robot.flow(&x, u);
        let h = 1e-6;
        let mut xp = x;
        let mut xm = x;
        for i in 0..7 {
            xp[i] += h * f[i];
            xm[i] -= h * f[i];
        }
        let (fp, fm) = (robot.flow(&xp, u), robot.flow(&xm, u));
        let step = robot.step(&x, u, ts);
        for i in 0..7 {
            let d2 = (fp[i] - fm[i]) / (2.0 * h);
            let taylor = x[i] + ts * f[i] + ts * ts / 2.0 * d2;
            assert!((taylor - step[i]).abs() < 1e-8, "row {i}");
        }
    }

    #[test]
    fn rk4_discretization_is_the_classical_method_on_the_flow() {
        let robot = Robot::new(RobotParams::default());
        let x = [1.0, -2.0, 0.7, 0.3, -0.1, 1.3, 0.4];
        let (u, ts) = ([0.5, -0.8], 1.7);
        for n in [1, 3, 4, 10] {
            let disc = Discretization::Rk4 { substeps: n };
            let ours = robot.advance(&x, u, ts, disc);
            let classic = robot.integrate(&x, u, ts, n);
            for i in 0..7 {
                assert!((ours[i] - classic[i]).abs() < 1e-12, "n = {n}, entry {i}");
            }
            // Checkpoints: the motion at fractions j/10 of the period, each within one RK4 step
            // of length below a substep from the last substep boundary.
            let mut checks = [[0.0; 2]; 10];
            robot.offsets(disc, x[2], x[5], x[6], u[0], u[1], ts, &mut checks);
            for (j, c) in checks.iter().enumerate() {
                let exact = robot.integrate(&x, u, ts * j as f64 / 10.0, 64);
                let err = (x[0] + c[0] - exact[0]).hypot(x[1] + c[1] - exact[1]);
                assert!(err < 1e-3 / (n * n) as f64, "n = {n}, j = {j}: {err}");
            }
        }
    }

    #[test]
    fn exact_integration_agrees_with_fine_rk4() {
        let robot = Robot::new(RobotParams::default());
        let x = [1.0, -2.0, 0.7, 0.3, -0.1, 1.3, 0.4];
        for (u, ts) in [([0.5, -0.8], 1.7), ([-2.0, 3.0], 2.0), ([0.0, 0.0], 0.3)] {
            let fine = robot.integrate(&x, u, ts, 4000);
            // The quadrature's error falls as panels⁻⁶ (h⁶ per unit time).
            for (panels, tol) in [(1, 1e-3), (2, 1e-5), (10, 1e-9)] {
                let ours = robot.integrate_exact(&x, u, ts, panels);
                for i in 0..7 {
                    assert!(
                        (ours[i] - fine[i]).abs() < tol,
                        "{panels} panels, entry {i}: {} against {}",
                        ours[i],
                        fine[i]
                    );
                }
                // Everything but the position is closed-form.
                for i in 2..7 {
                    assert!((ours[i] - fine[i]).abs() < 1e-12, "entry {i}");
                }
            }
        }
    }

    #[test]
    fn preset_inertia_matrix() {
        let robot = Robot::new(RobotParams::default());
        assert!((robot.M[(0, 0)] - 0.379_55).abs() < 1e-5);
        assert!((robot.M[(0, 1)] + 0.014_55).abs() < 1e-4);
        assert!(RobotParams::default().problems().is_empty());
        let bad = RobotParams {
            wheel_radius: -1.0,
            ..Default::default()
        };
        assert_eq!(bad.problems()[0].0, RobotField::WheelRadius);
    }
}
