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
//! Constraints (eq. 20–24): g1/g2 T_min ≤ T_s(k) ≤ T_max; g3/g4 τ_min ≤ τ(k) ≤ τ_max (g4 with its
//! sign corrected), evaluated at the state at the start of step k; g5–g7 |x(N) − x_F| ≤ ε,
//! |y(N) − y_F| ≤ ε, |φ(N) − φ_F| ≤ ε_φ; g8 |v(N)| ≤ ε_v and |ω(N)| ≤ ε_v. Optional bounds on the
//! wheel accelerations u and wheel speeds ν are the paper's "further constraints".
//!
//! The wheel angles θ_R, θ_L enter neither cost nor constraints, so the optimisation model carries
//! the reduced state (x, y, φ, v_R, v_L) and the controls (u_R, u_L, T_s); the wheel angles are
//! recovered when the plan is re-simulated with the full f_D (see [`crate::plan`]).
#![allow(non_snake_case)]

mod closest;
mod exact;
mod field;
mod moving;
#[cfg(test)]
mod moving_tests;
mod ocp;
mod reach;
mod spec;
mod stage;
mod steps;
#[cfg(test)]
mod tests;
mod validate;

pub use closest::Closest;
pub use field::{
    End, Field, FieldError, IntervalField, MovingField, ObstacleField, PoseField, Wheel,
};
pub use moving::Timed;
pub use reach::Reach;
pub use spec::*;
pub use validate::ProblemError;

use crate::model::{Robot, RobotParams};
use crate::solver::ocp::{VecU, VecX};
use crate::solver::scaling::Scaling;

/// A validated problem, ready for the solver. Built only through [`Problem::new`].
#[derive(Debug, Clone)]
pub struct Problem {
    spec: ProblemSpec,
    robot: Robot,
    /// The weights the solver uses, (α, β) / max(α, β) (both 0 when both are): the objective is
    /// z(N) scaled by 1/max(α, β), so a pure-time or pure-energy problem is the same NLP, bit for
    /// bit, whatever the size of its weight.
    weights: (f64, f64),
    /// The units the solver sees this problem in ([`Problem::scaling`]).
    scaling: Option<Scaling>,
    /// The moving obstacles on the plan's own clock, which starts at 0 at the start time.
    moving: Vec<MovingObstacle>,
    /// The greatest speed of any moving obstacle (m/s).
    fastest: f64,
    /// Per moving obstacle, what its rows look up ([`Track`]).
    tracks: Vec<Track>,
}

/// A moving obstacle as its constraint rows look it up: where a lookup starts, each segment's
/// velocity and the squared inflated radius, computed once.
#[derive(Debug, Clone)]
pub(crate) struct Track {
    /// The path's first time (s).
    pub(crate) first: f64,
    /// Its points per second, were they evenly spaced.
    pub(crate) rate: f64,
    /// Entry i: the velocity from point i − 1 to point i (entry 0 unused).
    pub(crate) velocity: Vec<[f64; 2]>,
    /// (radius + clearance)².
    pub(crate) r2: f64,
}

/// The larger magnitude of a torque interval's ends.
fn torque_bound(torque: Interval) -> f64 {
    torque.max.abs().max(torque.min.abs())
}

/// The time unit of `robot` under `torque` bounds, relative to the preset's under unit ones:
/// the time it takes to cover its half-width from rest at full torque, held within
/// [`SCALE_RANGE`] (1 where it is not a finite number).
pub fn time_unit(robot: &Robot, torque: Interval) -> f64 {
    let crossing = |robot: &Robot, torque: f64| {
        let m = robot.M;
        let a = torque * robot.r() / (m[(0, 0)] + m[(0, 1)]);
        (robot.b() / a).sqrt()
    };
    let preset = Robot::new(RobotParams::default());
    let t = crossing(robot, torque_bound(torque)) / crossing(&preset, 1.0);
    if t.is_finite() {
        t.clamp(SCALE_RANGE.0, SCALE_RANGE.1)
    } else {
        1.0
    }
}

/// [`Problem::scaling`] of a validated spec and its robot.
fn units(spec: &ProblemSpec, robot: &Robot) -> Option<Scaling> {
    let preset = Robot::new(RobotParams::default());
    let torque = torque_bound(spec.torque);
    // Units far beyond those of real robots are held at these bounds, where the cost's
    // factor T⁻³ stays within 1e±3.
    let held = |v: f64| v.clamp(SCALE_RANGE.0, SCALE_RANGE.1);
    let length = held(robot.b() / preset.b());
    let time = time_unit(robot, spec.torque);
    let speed = held(length / time * preset.r() / robot.r());
    let torque_unit = torque.clamp(SCALE_RANGE.0.powi(3), SCALE_RANGE.1.powi(3));
    if !(length.is_finite() && time.is_finite() && speed.is_finite() && torque > 0.0)
        || (length == 1.0 && time == 1.0 && speed == 1.0 && torque == 1.0)
    {
        return None;
    }
    Some(Scaling {
        x: VecX::new(length, length, 1.0, speed, speed),
        u: VecU::new(speed / time, speed / time, time),
        lead_rows: 2,
        lead_factor: 1.0 / torque_unit,
        cost: time.powi(-3),
    })
}

/// The least and largest units of length, time and wheel speed the solver is given relative to
/// the preset's (the torque unit's range is their cube); most robots of 1 to 500 kg lie inside.
pub const SCALE_RANGE: (f64, f64) = (0.1, 10.0);

impl Problem {
    /// Validates a specification (every field, all errors at once) and builds the problem.
    pub fn new(spec: ProblemSpec) -> Result<Self, ProblemError> {
        validate::validate(&spec)?;
        let robot = Robot::new(spec.robot);
        let peak = spec.energy_weight.max(spec.time_weight);
        let weights = if peak > 0.0 {
            (spec.energy_weight / peak, spec.time_weight / peak)
        } else {
            (0.0, 0.0)
        };
        let scaling = units(&spec, &robot);
        let moving: Vec<MovingObstacle> = spec
            .moving_obstacles
            .iter()
            .map(|o| o.delayed(-spec.start_time))
            .collect();
        let fastest = moving
            .iter()
            .flat_map(|o| o.path.windows(2))
            .map(|w| (w[1].x - w[0].x).hypot(w[1].y - w[0].y) / (w[1].t - w[0].t))
            .fold(0.0, f64::max);
        let tracks = moving
            .iter()
            .map(|o| {
                let (first, rate) = match (o.path.first(), o.path.last()) {
                    (Some(a), Some(b)) if b.t > a.t => {
                        (a.t, (o.path.len() - 1) as f64 / (b.t - a.t))
                    }
                    _ => (0.0, 0.0),
                };
                let velocity = std::iter::once([0.0; 2])
                    .chain(
                        o.path
                            .windows(2)
                            .map(|w| MovingObstacle::velocity(w[0], w[1])),
                    )
                    .collect();
                let r2 = (o.radius + spec.clearance).powi(2);
                Track {
                    first,
                    rate,
                    velocity,
                    r2,
                }
            })
            .collect();
        Ok(Self {
            spec,
            robot,
            weights,
            scaling,
            moving,
            fastest,
            tracks,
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

    /// Whether energy is weighed and time not: a pure-energy problem.
    pub fn weighs_energy_only(&self) -> bool {
        self.spec.time_weight == 0.0 && self.spec.energy_weight > 0.0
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
        let moving = self.moving.iter().any(|o| {
            let (c, _) = o.at(0.0);
            (s.start.x - c[0]).hypot(s.start.y - c[1]) < o.radius + s.clearance
        });
        moving
            || self.goal_taken()
            || s.obstacles.iter().any(|o| {
                let r = self.inflated_radius(o);
                (s.start.x - o.x).hypot(s.start.y - o.y) < r
                    || (s.goal.x - o.x).hypot(s.goal.y - o.y) + s.tol_position * 2f64.sqrt() < r
            })
    }

    /// How the solver sees this problem, relative to the preset robot under unit torque bounds:
    /// positions in units of the half-width b, times in units of T, the time to cover b from rest
    /// at full torque, wheel speeds and accelerations to match, torque rows in units of the torque
    /// bound and the cost in units of T³ (see docs/tuning.md); `None` where every unit is 1.
    pub fn scaling(&self) -> Option<Scaling> {
        self.scaling
    }

    /// Factor by which the solver's objective differs from z(N): 1/max(α, β) (1 when both are 0).
    pub fn objective_scale(&self) -> f64 {
        let peak = self.spec.energy_weight.max(self.spec.time_weight);
        if peak > 0.0 { 1.0 / peak } else { 1.0 }
    }
}
