//! The time-energy optimal control problem of the paper (eq. 11–25), validated.
//!
//! Decision variables per step k = 0..N−1 are u(k) = (u_R, u_L) and T_s(k). The objective is
//! z(N) = Σ_k T_s(k) · 𝓛(k) with the Lagrangian of eq. (12) and R = P = α I (eq. 26):
//!
//! ```text
//! 𝓛 = α (τᵀτ + E_KE) + β,    τ = M u + V(ν) ν  (eq. 14),
//! E_KE = vᵀv with v = (v, ω) = Ω⁻¹ν  (body, eq. 16–18)   or   E_KE = νᵀν  (wheels, eq. 15).
//! ```
//!
//! Constraints (eq. 20–24): g1/g2 T_min ≤ T_s(k) ≤ T_max; g3/g4 τ_min ≤ τ(k) ≤ τ_max (with SPEC's
//! sign fix of g4), evaluated at the state at the start of step k; g5–g7 |x(N) − x_F| ≤ ε,
//! |y(N) − y_F| ≤ ε, |φ(N) − φ_F| ≤ ε_φ; g8 |v(N)| ≤ ε_v and |ω(N)| ≤ ε_v. Optional bounds on the
//! wheel accelerations u and wheel speeds ν are the paper's "further constraints".
//!
//! The wheel angles θ_R, θ_L enter neither cost nor constraints, so the optimisation model carries
//! the reduced state (x, y, φ, v_R, v_L) and the controls (u_R, u_L, T_s); the wheel angles are
//! recovered when the plan is re-simulated with the full f_D (see [`crate::plan`]).
#![allow(non_snake_case)]

use crate::jet::{Dual, Jet, NV, Scalar};
use crate::model::{Discretization, MAX_SUBSTEPS, Robot, RobotParams};
use crate::solver::ocp::{HessZ, NX, NZ, Ocp, StageEval, TerminalEval, VecU, VecX, VecZ};
use crate::solver::wide::wide_twin;
use nalgebra::SMatrix;

/// Largest horizon N accepted.
pub const MAX_STEPS: usize = 2000;
/// Largest magnitude accepted for coordinates (m) and wheel speeds, accelerations and torques.
pub const MAX_MAGNITUDE: f64 = 1e6;
/// Largest magnitude accepted for headings (rad).
pub const MAX_HEADING: f64 = 1e9;
/// Most obstacles in one problem.
pub const MAX_OBSTACLES: usize = 32;
/// Largest obstacles × steps: each obstacle adds [`CHECKS_PER_STEP`] constraints per step.
pub const MAX_OBSTACLE_STEPS: usize = 4000;
/// Points per step at which the motion must clear every obstacle: the sample itself and the
/// positions at fractions 1/10, …, 9/10 of the period (the motion between samples).
pub const CHECKS_PER_STEP: usize = 10;

/// A circular obstacle; the robot's centre must stay `radius + clearance` away from its centre.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Obstacle {
    /// Centre x (m).
    pub x: f64,
    /// Centre y (m).
    pub y: f64,
    /// Radius (m), > 0.
    pub radius: f64,
}

/// A planar pose.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Pose {
    /// x (m).
    pub x: f64,
    /// y (m).
    pub y: f64,
    /// Heading φ (rad), measured from the x axis.
    pub heading: f64,
}

/// Which velocities the kinetic-energy term of the Lagrangian uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum KineticEnergy {
    /// Body velocities v = (v, ω) (eq. 16), the default.
    #[default]
    Body,
    /// Wheel velocities ν = (v_R, v_L) (eq. 15).
    Wheels,
}

/// A closed interval [min, max].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Interval {
    /// Lower end.
    pub min: f64,
    /// Upper end.
    pub max: f64,
}

/// Everything that defines one problem, before validation. Defaults are SPEC.md's.
#[derive(Debug, Clone, PartialEq)]
pub struct ProblemSpec {
    /// Initial pose x(0).
    pub start: Pose,
    /// Initial wheel speeds (v_R, v_L) in rad/s. Default at rest.
    pub start_wheel_speeds: [f64; 2],
    /// Desired final pose (x_F, y_F, φ_F).
    pub goal: Pose,
    /// Accept any goal heading φ_F + 2πk and return the best (see [`crate::multistart`]).
    /// Default false: the final heading is φ_F literally.
    pub goal_heading_wrap: bool,
    /// α: weight on energy (eq. 26). Default 20.
    pub energy_weight: f64,
    /// β: weight on time. Default 20.
    pub time_weight: f64,
    /// N: number of steps. Default 40.
    pub steps: usize,
    /// [T_min, T_max] (s). Default [0.01, 2].
    pub sampling_period: Interval,
    /// [τ_min, τ_max] (N m). Default [−1, 1].
    pub torque: Interval,
    /// ε: terminal position tolerance (m). Default 1e-3.
    pub tol_position: f64,
    /// ε_φ: terminal heading tolerance (rad). Default 1e-7.
    pub tol_heading: f64,
    /// ε_v: terminal body-velocity tolerance (m/s and rad/s). Default 1e-9.
    pub tol_velocity: f64,
    /// Kinetic-energy term of the Lagrangian. Default body velocities.
    pub kinetic_energy: KineticEnergy,
    /// k_τ of eq. (27). Default 1.
    pub gain_torque: f64,
    /// k_m of eq. (27). Default 1.
    pub gain_kinetic: f64,
    /// Robot parameters. Default SPEC.md's preset.
    pub robot: RobotParams,
    /// Optional bounds on each wheel acceleration u (rad/s²). Default none.
    pub wheel_acceleration: Option<Interval>,
    /// Optional bounds on each wheel speed ν (rad/s). Default none.
    pub wheel_speed: Option<Interval>,
    /// Circular obstacles to keep clear of, at every sample and between samples (see
    /// [`CHECKS_PER_STEP`]). Default none.
    pub obstacles: Vec<Obstacle>,
    /// The robot's own radius (m), added to every obstacle's. Default 0.
    pub clearance: f64,
    /// How the dynamics are discretized over a period. Default the paper's Taylor step.
    pub discretization: Discretization,
}

/// The paper's Example 1, (7 m, 1 m, π/2) to (−7 m, −1 m, −π/2) with the default weights: the
/// unit tests' common case.
#[cfg(test)]
pub(crate) fn example1() -> ProblemSpec {
    let half_pi = std::f64::consts::FRAC_PI_2;
    ProblemSpec {
        start: Pose {
            x: 7.0,
            y: 1.0,
            heading: half_pi,
        },
        goal: Pose {
            x: -7.0,
            y: -1.0,
            heading: -half_pi,
        },
        ..ProblemSpec::default()
    }
}

impl Default for ProblemSpec {
    fn default() -> Self {
        Self {
            start: Pose::default(),
            start_wheel_speeds: [0.0, 0.0],
            goal: Pose::default(),
            energy_weight: 20.0,
            time_weight: 20.0,
            steps: 40,
            sampling_period: Interval {
                min: 0.01,
                max: 2.0,
            },
            torque: Interval {
                min: -1.0,
                max: 1.0,
            },
            tol_position: 1e-3,
            tol_heading: 1e-7,
            tol_velocity: 1e-9,
            kinetic_energy: KineticEnergy::Body,
            gain_torque: 1.0,
            gain_kinetic: 1.0,
            robot: RobotParams::default(),
            wheel_acceleration: None,
            wheel_speed: None,
            goal_heading_wrap: false,
            obstacles: Vec::new(),
            clearance: 0.0,
            discretization: Discretization::Taylor2,
        }
    }
}

/// One invalid field: its path in the JSON contract (e.g. `sampling_period.min`) and why.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FieldError {
    /// Dotted path of the field, as named in the request JSON.
    pub field: String,
    /// What is wrong with it.
    pub message: String,
}

/// A specification that cannot be solved as given.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("invalid problem: {}", .errors.iter().map(|e| format!("{}: {}", e.field, e.message)).collect::<Vec<_>>().join("; "))]
pub struct ProblemError {
    /// Every invalid field found.
    pub errors: Vec<FieldError>,
}

/// Collects field errors during validation.
#[derive(Default)]
pub(crate) struct Checker {
    errors: Vec<FieldError>,
}

impl Checker {
    pub(crate) fn fail(&mut self, field: impl Into<String>, message: impl Into<String>) {
        self.errors.push(FieldError {
            field: field.into(),
            message: message.into(),
        });
    }

    /// Finite and within [lo, hi].
    pub(crate) fn range(&mut self, field: &str, v: f64, lo: f64, hi: f64) -> bool {
        if !v.is_finite() {
            self.fail(field, "must be a finite number");
            false
        } else if v < lo || v > hi {
            self.fail(field, format!("must be between {lo:e} and {hi:e}, got {v}"));
            false
        } else {
            true
        }
    }

    /// Finite and > 0, at most `hi`.
    pub(crate) fn positive(&mut self, field: &str, v: f64, hi: f64) -> bool {
        if !v.is_finite() {
            self.fail(field, "must be a finite number");
            false
        } else if v <= 0.0 {
            self.fail(field, format!("must be greater than 0, got {v}"));
            false
        } else if v > hi {
            self.fail(field, format!("must be at most {hi:e}, got {v}"));
            false
        } else {
            true
        }
    }

    pub(crate) fn finish(self) -> Result<(), ProblemError> {
        if self.errors.is_empty() {
            Ok(())
        } else {
            Err(ProblemError {
                errors: self.errors,
            })
        }
    }
}

/// A validated problem, ready for the solver. Built only through [`Problem::new`].
#[derive(Debug, Clone)]
pub struct Problem {
    spec: ProblemSpec,
    robot: Robot,
    /// The weights the solver uses, (α, β) / max(α, β) (both 0 when both are): the objective is
    /// z(N) scaled by 1/max(α, β), so a pure-time or pure-energy problem is the same NLP, bit for
    /// bit, whatever the size of its weight.
    weights: (f64, f64),
}

impl Problem {
    /// Validates a specification (every field, all errors at once) and builds the problem.
    pub fn new(spec: ProblemSpec) -> Result<Self, ProblemError> {
        let mut c = Checker::default();
        let m = MAX_MAGNITUDE;
        for (name, pose) in [("start", &spec.start), ("goal", &spec.goal)] {
            c.range(&format!("{name}.x"), pose.x, -m, m);
            c.range(&format!("{name}.y"), pose.y, -m, m);
            c.range(
                &format!("{name}.heading"),
                pose.heading,
                -MAX_HEADING,
                MAX_HEADING,
            );
        }
        c.range("start.v_r", spec.start_wheel_speeds[0], -m, m);
        c.range("start.v_l", spec.start_wheel_speeds[1], -m, m);
        c.range("weights.energy", spec.energy_weight, 0.0, m);
        c.range("weights.time", spec.time_weight, 0.0, m);
        if spec.steps == 0 || spec.steps > MAX_STEPS {
            c.fail(
                "steps",
                format!("must be between 1 and {MAX_STEPS}, got {}", spec.steps),
            );
        }
        let ts = spec.sampling_period;
        let ok_min = c.positive("sampling_period.min", ts.min, 1e4);
        let ok_max = c.positive("sampling_period.max", ts.max, 1e4);
        if ok_min && ok_max && ts.min > ts.max {
            c.fail(
                "sampling_period.min",
                format!("must not exceed sampling_period.max ({})", ts.max),
            );
        }
        interval(&mut c, "torque", spec.torque, false);
        c.positive("tolerances.position", spec.tol_position, m);
        c.positive("tolerances.heading", spec.tol_heading, m);
        c.positive("tolerances.velocity", spec.tol_velocity, m);
        c.range("energy_gains.torque", spec.gain_torque, 0.0, m);
        c.range("energy_gains.kinetic", spec.gain_kinetic, 0.0, m);
        for (field, message) in spec.robot.problems() {
            c.fail(format!("robot.{field}"), message);
        }
        if let Some(a) = spec.wheel_acceleration {
            interval(&mut c, "wheel_acceleration", a, true);
        }
        if let Some(v) = spec.wheel_speed
            && interval(&mut c, "wheel_speed", v, true)
        {
            for (i, name) in ["start.v_r", "start.v_l"].into_iter().enumerate() {
                let s = spec.start_wheel_speeds[i];
                if s < v.min || s > v.max {
                    c.fail(
                        name,
                        format!("must lie within wheel_speed [{}, {}]", v.min, v.max),
                    );
                }
            }
        }
        if spec.obstacles.len() > MAX_OBSTACLES {
            c.fail(
                "obstacles",
                format!(
                    "at most {MAX_OBSTACLES} obstacles, got {}",
                    spec.obstacles.len()
                ),
            );
        } else if spec.obstacles.len().saturating_mul(spec.steps) > MAX_OBSTACLE_STEPS {
            c.fail(
                "obstacles",
                format!(
                    "obstacles × steps must be at most {MAX_OBSTACLE_STEPS}, got {} × {}",
                    spec.obstacles.len(),
                    spec.steps
                ),
            );
        }
        for (i, o) in spec.obstacles.iter().enumerate().take(MAX_OBSTACLES) {
            c.range(&format!("obstacles[{i}].x"), o.x, -m, m);
            c.range(&format!("obstacles[{i}].y"), o.y, -m, m);
            c.positive(&format!("obstacles[{i}].radius"), o.radius, m);
        }
        c.range("clearance", spec.clearance, 0.0, m);
        if let Discretization::Rk4 { substeps } = spec.discretization
            && !(1..=MAX_SUBSTEPS).contains(&substeps)
        {
            c.fail(
                "discretization.substeps",
                format!("must be between 1 and {MAX_SUBSTEPS}, got {substeps}"),
            );
        }
        c.finish()?;
        let robot = Robot::new(spec.robot);
        let peak = spec.energy_weight.max(spec.time_weight);
        let weights = if peak > 0.0 {
            (spec.energy_weight / peak, spec.time_weight / peak)
        } else {
            (0.0, 0.0)
        };
        Ok(Self {
            spec,
            robot,
            weights,
        })
    }

    /// The specification this problem was built from.
    pub fn spec(&self) -> &ProblemSpec {
        &self.spec
    }

    /// The robot.
    pub fn robot(&self) -> &Robot {
        &self.robot
    }

    /// Whether the objective is identically zero (α = β = 0): any feasible plan is optimal.
    pub fn has_objective(&self) -> bool {
        self.spec.energy_weight > 0.0 || self.spec.time_weight > 0.0
    }

    /// Whether time is weighed and energy not: a pure-time problem.
    pub fn weighs_time_only(&self) -> bool {
        self.spec.energy_weight == 0.0 && self.spec.time_weight > 0.0
    }

    /// Whether both weights are positive. Otherwise the problem is pure time, pure energy or
    /// without an objective, and the weights' size does not change its plan.
    pub fn weighs_time_and_energy(&self) -> bool {
        self.spec.energy_weight > 0.0 && self.spec.time_weight > 0.0
    }

    /// The weights (α, β)/max(α, β) the solver uses: two problems with the same start, goal and
    /// settings and equal solver weights are the same NLP.
    pub fn solver_weights(&self) -> (f64, f64) {
        self.weights
    }

    /// The radius the robot's centre must keep from obstacle `o`'s centre: its radius plus the
    /// clearance.
    pub fn inflated_radius(&self, o: &Obstacle) -> f64 {
        o.radius + self.spec.clearance
    }

    /// The smallest margin of position (x, y) over the obstacles: distance to the centre less
    /// radius and clearance (m); +∞ without obstacles.
    pub fn obstacle_margin(&self, x: f64, y: f64) -> f64 {
        self.spec
            .obstacles
            .iter()
            .map(|o| (x - o.x).hypot(y - o.y) - self.inflated_radius(o))
            .fold(f64::INFINITY, f64::min)
    }

    /// Whether the geometry alone rules out every plan: the start inside an inflated obstacle,
    /// or every final position the tolerance allows inside one.
    pub fn is_blocked(&self) -> bool {
        let s = &self.spec;
        s.obstacles.iter().any(|o| {
            let r = self.inflated_radius(o);
            (s.start.x - o.x).hypot(s.start.y - o.y) < r
                || (s.goal.x - o.x).hypot(s.goal.y - o.y) + s.tol_position * 2f64.sqrt() < r
        })
    }

    /// Obstacle checkpoints of stage k: the sample itself is not one at k = 0 (it is the start).
    fn checks_at(&self, k: usize) -> usize {
        CHECKS_PER_STEP - usize::from(k == 0)
    }

    /// The change of position over the step from (x, u), and at the checkpoints j/10 of the
    /// period when `checks` is not empty, by the problem's discretization, as jets or duals
    /// (`var(value, index)` makes variable `index` of (φ, v_R, v_L, u_R, u_L, T_s)).
    fn offset_jets<S: Scalar>(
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

    /// Factor by which the solver's objective differs from z(N): 1/max(α, β) (1 when both are 0).
    pub fn objective_scale(&self) -> f64 {
        let peak = self.spec.energy_weight.max(self.spec.time_weight);
        if peak > 0.0 { 1.0 / peak } else { 1.0 }
    }

    /// The kinetic-energy term of the Lagrangian, E_KE(ν), with its gradient and (constant) Hessian
    /// over (v_R, v_L).
    fn kinetic(&self, vr: f64, vl: f64) -> (f64, [f64; 2], [[f64; 2]; 2]) {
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
    fn torque_with_grad(&self, x: &VecX, u: &VecU) -> ([f64; 2], [VecZ; 2]) {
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

    /// Displacement along the heading (a1) and across it (a2) over one step, with their
    /// gradients over z = (x, y, φ, v_R, v_L, u_R, u_L, T_s):
    /// a1 = r/2 T_s (v_R + v_L) + r/4 T_s² (u_R + u_L), a2 = r²/(8b) T_s² (v_R² − v_L²), so that
    /// f_D's position rows are p + R(φ) (a1, a2).
    fn displacement(&self, x: &VecX, u: &VecU) -> (f64, f64, VecZ, VecZ) {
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

    /// The Taylor change of position over the fraction `s` of the period (τ = s T_s) from (x, u),
    /// with its gradient over (φ, v_R, v_L, u_R, u_L, T_s).
    fn taylor2_check(&self, x: &VecX, u: &VecU, s: f64) -> ([f64; 2], [[f64; NV]; 2]) {
        let (a1, a2, da1, da2) = self.displacement(x, &VecU::new(u[0], u[1], u[2] * s));
        let (sn, cs) = x[2].sin_cos();
        let mut g = [[0.0; NV]; 2];
        g[0][0] = -a1 * sn - a2 * cs;
        g[1][0] = a1 * cs - a2 * sn;
        for j in 3..8 {
            // ∂/∂T_s = s ∂/∂τ.
            let f = if j == 7 { s } else { 1.0 };
            g[0][j - 2] = (da1[j] * cs - da2[j] * sn) * f;
            g[1][j - 2] = (da1[j] * sn + da2[j] * cs) * f;
        }
        ([a1 * cs - a2 * sn, a1 * sn + a2 * cs], g)
    }

    /// Adds to `h` the Hessian over z of λ_x Δx + λ_y Δy, (Δx, Δy) the Taylor change of position
    /// over the fraction `s` of the period (s = 1: f_D's position rows). With P = λ_x cos φ +
    /// λ_y sin φ and Q = −λ_x sin φ + λ_y cos φ it is that of a1 P + a2 Q.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn add_taylor2_position_hessian(
        &self,
        x: &VecX,
        u: &VecU,
        (sn, cs): (f64, f64),
        s: f64,
        lx: f64,
        ly: f64,
        h: &mut Upper,
    ) {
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
    fn coriolis_gain(&self) -> f64 {
        self.robot.c * self.robot.r() / (2.0 * self.robot.b())
    }
}

/// A symmetric matrix over z accumulated in its upper triangle (row-major), then written out
/// whole ([`Upper::write`]).
struct Upper([[f64; NZ]; NZ]);

impl Upper {
    /// Entry (i, j) and its mirror (j, i) += v.
    #[inline(always)]
    fn add(&mut self, i: usize, j: usize, v: f64) {
        let (a, b) = if i <= j { (i, j) } else { (j, i) };
        self.0[a][b] += v;
    }

    /// Both triangles into `h`.
    #[inline(always)]
    fn write(&self, h: &mut HessZ) {
        let h = h.as_mut_slice();
        for j in 0..NZ {
            for i in 0..NZ {
                h[j * NZ + i] = if i <= j { self.0[i][j] } else { self.0[j][i] };
            }
        }
    }
}

fn interval(c: &mut Checker, name: &str, iv: Interval, must_hold_zero: bool) -> bool {
    let m = MAX_MAGNITUDE;
    let a = c.range(&format!("{name}.min"), iv.min, -m, m);
    let b = c.range(&format!("{name}.max"), iv.max, -m, m);
    if !(a && b) {
        return false;
    }
    if iv.min >= iv.max {
        c.fail(
            format!("{name}.min"),
            format!("must be less than {name}.max ({})", iv.max),
        );
        return false;
    }
    if must_hold_zero && (iv.min > 0.0 || iv.max < 0.0) {
        c.fail(
            format!("{name}.min"),
            "the interval must contain 0 (the robot starts and ends at rest)",
        );
        return false;
    }
    true
}

/// The Taylor step's stage evaluation in two parts, values and first derivatives, which the
/// `wide_twin!`s below inline.
impl Problem {
    /// Values of the Taylor step's stage (f, cost, g's torque rows, and sin φ, cos φ into `aux`),
    /// the part of [`Problem::eval_stage_impl`] a line-search trial point needs.
    #[inline(always)]
    fn taylor2_values(&self, x: &VecX, u: &VecU, out: &mut StageEval) {
        let (r, b) = (self.robot.r(), self.robot.b());
        let (phi, vr, vl) = (x[2], x[3], x[4]);
        let (ur, ul, ts) = (u[0], u[1], u[2]);
        let (sn, cs) = phi.sin_cos();
        out.aux = [sn, cs];
        let (diff, udiff) = (vr - vl, ur - ul);
        let t2 = ts * ts;
        let (a1, a2, _, _) = self.displacement(x, u);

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
    fn taylor2_derivatives(&self, x: &VecX, u: &VecU, out: &mut StageEval) {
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
    fn taylor2_stage_hessian(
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
    fn add_stage_hessian_common(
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

    /// Whether a stage's evaluation has more than the Taylor step's torque rows: RK4 dynamics or
    /// obstacle checkpoints.
    fn beyond_taylor2(&self) -> bool {
        self.spec.discretization != Discretization::Taylor2 || !self.spec.obstacles.is_empty()
    }
}

/// The stage evaluations behind [`Ocp::eval_stage`] and [`Ocp::stage_hessian`], as
/// `wide_twin!`s (AVX2 builds where the CPU has it, the same values bit for bit).
impl Problem {
    wide_twin! {
        /// [`Ocp::eval_stage_values`]: the values alone for the Taylor step without obstacles,
        /// otherwise the whole evaluation.
        fn eval_values_dispatch / eval_values_avx2 / eval_values_impl (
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
        fn eval_derivatives_dispatch / eval_derivatives_avx2 / eval_derivatives_impl (
            &self,
            x: &VecX,
            u: &VecU,
            out: &mut StageEval,
        ) {
            self.taylor2_derivatives(x, u, out);
        }
    }

    wide_twin! {
        fn eval_stage_dispatch / eval_stage_avx2 / eval_stage_impl (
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
            let rk4 = self.spec.discretization != Discretization::Taylor2;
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
            for (jj, check) in (first..CHECKS_PER_STEP).enumerate() {
                let (c, g) = if rk4 {
                    let d = &duals[check];
                    ([d[0].v, d[1].v], [d[0].g, d[1].g])
                } else {
                    self.taylor2_check(x, u, check as f64 / CHECKS_PER_STEP as f64)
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
        fn stage_hessian_dispatch / stage_hessian_avx2 / stage_hessian_impl (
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
            let rk4 = self.spec.discretization != Discretization::Taylor2;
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
                for (jj, check) in (first..CHECKS_PER_STEP).enumerate() {
                    let frac = check as f64 / CHECKS_PER_STEP as f64;
                    let (c, g) = if rk4 {
                        let j = &jets[check];
                        ([j[0].v, j[1].v], [j[0].g, j[1].g])
                    } else {
                        self.taylor2_check(x, u, frac)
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

impl Ocp for Problem {
    fn horizon(&self) -> usize {
        self.spec.steps
    }

    fn initial_state(&self) -> VecX {
        let s = &self.spec;
        VecX::new(
            s.start.x,
            s.start.y,
            s.start.heading,
            s.start_wheel_speeds[0],
            s.start_wheel_speeds[1],
        )
    }

    fn control_bounds(&self, _k: usize) -> (VecU, VecU) {
        let s = &self.spec;
        let (amin, amax) = s
            .wheel_acceleration
            .map_or((f64::NEG_INFINITY, f64::INFINITY), |a| (a.min, a.max));
        (
            VecU::new(amin, amin, s.sampling_period.min),
            VecU::new(amax, amax, s.sampling_period.max),
        )
    }

    fn state_bounds(&self, k: usize) -> (VecX, VecX) {
        let s = &self.spec;
        let inf = f64::INFINITY;
        let (vmin, vmax) = s.wheel_speed.map_or((-inf, inf), |v| (v.min, v.max));
        let mut lo = VecX::new(-inf, -inf, -inf, vmin, vmin);
        let mut hi = VecX::new(inf, inf, inf, vmax, vmax);
        if k == s.steps {
            let g = &s.goal;
            let (e, ep) = (s.tol_position, s.tol_heading);
            lo[0] = g.x - e;
            hi[0] = g.x + e;
            lo[1] = g.y - e;
            hi[1] = g.y + e;
            lo[2] = g.heading - ep;
            hi[2] = g.heading + ep;
        }
        (lo, hi)
    }

    /// δ at full size on T_s and at 1% on the states and wheel accelerations. The negative
    /// curvature that inertia correction has to remove comes mostly from the products of T_s with
    /// the wheel speeds and accelerations in f_D; damping T_s alone (nearly) keeps the Newton step
    /// exact in the other variables. On 200 random scenarios (`bench/iterations.py`, seeds 11 and
    /// 23, one start each) this takes 11582 and 13273 iterations instead of 15013 and 16731 with
    /// uniform weights, and the paper's seven cases' default multi-start 2114 instead of 3026.
    fn regularization_weights(&self) -> (VecX, VecU) {
        (VecX::repeat(0.01), VecU::new(0.01, 0.01, 1.0))
    }

    fn stage_constraint_count(&self, k: usize) -> usize {
        2 + self.spec.obstacles.len() * self.checks_at(k)
    }

    fn terminal_constraint_count(&self) -> usize {
        2 + self.spec.obstacles.len()
    }

    fn constraint_bounds(&self, k: usize, lo: &mut [f64], hi: &mut [f64]) {
        let s = &self.spec;
        if k == s.steps {
            lo[..2].fill(-s.tol_velocity);
            hi[..2].fill(s.tol_velocity);
        } else {
            lo[..2].fill(s.torque.min);
            hi[..2].fill(s.torque.max);
        }
        // Obstacles: squared distance over squared inflated radius at least 1.
        lo[2..].fill(1.0);
        hi[2..].fill(f64::INFINITY);
    }

    fn eval_stage(&self, k: usize, x: &VecX, u: &VecU, out: &mut StageEval) {
        self.eval_stage_dispatch(k, x, u, out)
    }

    fn eval_stage_values(&self, k: usize, x: &VecX, u: &VecU, out: &mut StageEval) -> bool {
        self.eval_values_dispatch(k, x, u, out)
    }

    fn eval_stage_derivatives(&self, _k: usize, x: &VecX, u: &VecU, out: &mut StageEval) {
        self.eval_derivatives_dispatch(x, u, out)
    }

    fn eval_terminal(&self, x: &VecX, out: &mut TerminalEval) {
        let (r, b) = (self.robot.r(), self.robot.b());
        let [v, w] = self.robot.body_velocity(x[3], x[4]);
        out.g[0] = v;
        out.g[1] = w;
        out.jg[0] = VecX::new(0.0, 0.0, 0.0, r / 2.0, r / 2.0);
        out.jg[1] = VecX::new(0.0, 0.0, 0.0, r / (2.0 * b), -r / (2.0 * b));
        for (i, o) in self.spec.obstacles.iter().enumerate() {
            let r2 = self.inflated_radius(o).powi(2);
            let (dx, dy) = (x[0] - o.x, x[1] - o.y);
            out.g[2 + i] = (dx * dx + dy * dy) / r2;
            out.jg[2 + i] = VecX::new(2.0 * dx / r2, 2.0 * dy / r2, 0.0, 0.0, 0.0);
        }
    }

    fn stage_hessian(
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
        self.stage_hessian_dispatch(k, x, u, eval, sigma, lambda, y, out)
    }

    fn terminal_hessian(&self, _x: &VecX, y: &[f64], out: &mut SMatrix<f64, NX, NX>) {
        out.fill(0.0);
        for (i, o) in self.spec.obstacles.iter().enumerate() {
            let w = 2.0 * y[2 + i] / self.inflated_radius(o).powi(2);
            out[(0, 0)] += w;
            out[(1, 1)] += w;
        }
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

    fn problems() -> Vec<Problem> {
        let mut out = Vec::new();
        for ke in [KineticEnergy::Body, KineticEnergy::Wheels] {
            for (a, b) in [(20.0, 20.0), (3.0, 0.0), (0.0, 7.0)] {
                let spec = ProblemSpec {
                    energy_weight: a,
                    time_weight: b,
                    kinetic_energy: ke,
                    robot: RobotParams {
                        mass_offset: 0.4,
                        body_inertia: 9.0,
                        ..Default::default()
                    },
                    ..Default::default()
                };
                out.push(Problem::new(spec).unwrap());
            }
        }
        // The RK4 discretization and obstacles (with either discretization).
        for (disc, obstacles) in [
            (Discretization::Rk4 { substeps: 3 }, 0),
            (Discretization::Taylor2, 2),
            (Discretization::Rk4 { substeps: 4 }, 1),
        ] {
            let spec = ProblemSpec {
                discretization: disc,
                obstacles: [
                    Obstacle {
                        x: 0.5,
                        y: -0.3,
                        radius: 0.8,
                    },
                    Obstacle {
                        x: -1.0,
                        y: 2.0,
                        radius: 0.4,
                    },
                ][..obstacles]
                    .to_vec(),
                clearance: 0.1,
                ..Default::default()
            };
            out.push(Problem::new(spec).unwrap());
        }
        out
    }

    /// The stage the derivative tests evaluate: its checkpoints include the sample itself.
    const K: usize = 1;

    fn random_point(seed: &mut u64) -> (VecX, VecU) {
        let x = VecX::from_fn(|_, _| 6.0 * lcg(seed) - 3.0);
        let mut u = VecU::from_fn(|_, _| 4.0 * lcg(seed) - 2.0);
        u[2] = 0.05 + 1.9 * lcg(seed);
        (x, u)
    }

    fn split(z: &VecZ) -> (VecX, VecU) {
        (
            z.fixed_rows::<5>(0).into_owned(),
            z.fixed_rows::<3>(5).into_owned(),
        )
    }

    fn join(x: &VecX, u: &VecU) -> VecZ {
        let mut z = VecZ::zeros();
        z.fixed_rows_mut::<5>(0).copy_from(x);
        z.fixed_rows_mut::<3>(5).copy_from(u);
        z
    }

    fn close(a: f64, b: f64, what: &str) {
        let err = (a - b).abs() / (1.0 + a.abs().max(b.abs()));
        assert!(
            err <= 1e-6,
            "{what}: analytic {a}, finite difference {b} (rel err {err:e})"
        );
    }

    /// Bits of everything a stage evaluation holds, for exact comparisons.
    fn eval_bits(e: &StageEval) -> Vec<u64> {
        let mut v: Vec<u64> = e.f.iter().chain(e.jf.iter()).map(|x| x.to_bits()).collect();
        v.extend(e.grad.iter().chain(&e.g).chain(&e.aux).map(|x| x.to_bits()));
        v.extend(e.jg.iter().flat_map(|r| r.iter()).map(|x| x.to_bits()));
        v.push(e.cost.to_bits());
        v
    }

    #[test]
    fn values_then_derivatives_give_the_whole_evaluation_bit_for_bit() {
        let mut seed = 5;
        let mut split_seen = false;
        for p in problems() {
            for _ in 0..20 {
                let (x, u) = random_point(&mut seed);
                let m = p.stage_constraint_count(K);
                let mut whole = StageEval::new(m);
                p.eval_stage(K, &x, &u, &mut whole);
                // Start from another point's evaluation, as a reused trial buffer does.
                let (x2, u2) = random_point(&mut seed);
                let mut parts = StageEval::new(m);
                p.eval_stage(K, &x2, &u2, &mut parts);
                let complete = p.eval_stage_values(K, &x, &u, &mut parts);
                assert_eq!(complete, p.beyond_taylor2());
                assert_eq!(parts.f, whole.f);
                assert_eq!(parts.cost.to_bits(), whole.cost.to_bits());
                assert_eq!(parts.g, whole.g);
                if !complete {
                    split_seen = true;
                    assert_ne!(
                        eval_bits(&parts),
                        eval_bits(&whole),
                        "derivatives left stale"
                    );
                    p.eval_stage_derivatives(K, &x, &u, &mut parts);
                }
                assert_eq!(eval_bits(&parts), eval_bits(&whole));
            }
        }
        assert!(split_seen);
    }

    #[test]
    fn first_derivatives_match_central_differences() {
        let mut seed = 11;
        for p in problems() {
            for _ in 0..50 {
                let (x, u) = random_point(&mut seed);
                let z = join(&x, &u);
                let m = p.stage_constraint_count(K);
                let mut e = StageEval::new(m);
                p.eval_stage(K, &x, &u, &mut e);
                let h = 1e-6;
                for j in 0..8 {
                    let mut zp = z;
                    let mut zm = z;
                    zp[j] += h;
                    zm[j] -= h;
                    let (xp, up) = split(&zp);
                    let (xm, um) = split(&zm);
                    let mut ep = StageEval::new(m);
                    let mut em = StageEval::new(m);
                    p.eval_stage(K, &xp, &up, &mut ep);
                    p.eval_stage(K, &xm, &um, &mut em);
                    for i in 0..5 {
                        close(
                            e.jf[(i, j)],
                            (ep.f[i] - em.f[i]) / (2.0 * h),
                            &format!("df{i}/dz{j}"),
                        );
                    }
                    close(
                        e.grad[j],
                        (ep.cost - em.cost) / (2.0 * h),
                        &format!("dl/dz{j}"),
                    );
                    for i in 0..m {
                        close(
                            e.jg[i][j],
                            (ep.g[i] - em.g[i]) / (2.0 * h),
                            &format!("dg{i}/dz{j}"),
                        );
                    }
                }
                // The dynamics agree with the model's full step.
                let full = p.robot().advance(
                    &[x[0], x[1], x[2], 0.0, 0.0, x[3], x[4]],
                    [u[0], u[1]],
                    u[2],
                    p.spec().discretization,
                );
                for (i, fi) in [0, 1, 2, 5, 6].into_iter().enumerate() {
                    close(e.f[i], full[fi], "f vs model");
                }
            }
        }
    }

    #[test]
    fn hessian_matches_central_differences_of_gradient() {
        let mut seed = 5;
        for p in problems() {
            for _ in 0..50 {
                let (x, u) = random_point(&mut seed);
                let lambda = VecX::from_fn(|_, _| 2.0 * lcg(&mut seed) - 1.0);
                let m = p.stage_constraint_count(K);
                let y: Vec<f64> = (0..m).map(|_| 2.0 * lcg(&mut seed) - 1.0).collect();
                let sigma = 0.5 + lcg(&mut seed);
                let mut hess = HessZ::zeros();
                let mut at = StageEval::new(m);
                p.eval_stage(K, &x, &u, &mut at);
                p.stage_hessian(K, &x, &u, &at, sigma, &lambda, &y, &mut hess);
                let grad = |z: &VecZ| {
                    let (x, u) = split(z);
                    let mut e = StageEval::new(m);
                    p.eval_stage(K, &x, &u, &mut e);
                    let mut g = e.grad * sigma + e.jf.transpose() * lambda;
                    for (row, yi) in e.jg.iter().zip(&y) {
                        g += row * *yi;
                    }
                    g
                };
                let z = join(&x, &u);
                let h = 1e-5;
                for j in 0..8 {
                    let mut zp = z;
                    let mut zm = z;
                    zp[j] += h;
                    zm[j] -= h;
                    let col = (grad(&zp) - grad(&zm)) / (2.0 * h);
                    for i in 0..8 {
                        close(hess[(i, j)], col[i], &format!("H[{i},{j}]"));
                    }
                }
            }
        }
    }

    #[test]
    fn terminal_jacobian_matches_values() {
        let p = &problems()[0];
        let mut e = TerminalEval {
            g: vec![0.0; 2],
            jg: vec![VecX::zeros(); 2],
        };
        let x = VecX::new(1.0, 2.0, 3.0, 0.4, -0.2);
        p.eval_terminal(&x, &mut e);
        let [v, w] = p.robot().body_velocity(0.4, -0.2);
        assert_eq!(e.g, vec![v, w]);
        assert!((e.jg[0].dot(&x) - v).abs() < 1e-15 && (e.jg[1].dot(&x) - w).abs() < 1e-15);
    }

    #[test]
    fn validation_names_every_bad_field() {
        let spec = ProblemSpec {
            steps: 0,
            sampling_period: Interval { min: 3.0, max: 2.0 },
            tol_position: 0.0,
            energy_weight: f64::NAN,
            robot: RobotParams {
                body_mass: -1.0,
                ..Default::default()
            },
            ..Default::default()
        };
        let err = Problem::new(spec).unwrap_err();
        let fields: Vec<_> = err.errors.iter().map(|e| e.field.as_str()).collect();
        for f in [
            "steps",
            "sampling_period.min",
            "tolerances.position",
            "weights.energy",
            "robot.body_mass",
        ] {
            assert!(fields.contains(&f), "{f} missing from {fields:?}");
        }
    }
}
