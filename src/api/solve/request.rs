//! The body of POST /solve: a problem, every field but `start` and `goal` defaulted, and the
//! solver options. Units are SI (m, rad, s, kg, N m); see the README for the frame.
use super::response::TrajectorySample;
use crate::model::RobotParams;
use crate::problem::{self, Interval, ProblemSpec};
use crate::solver::Settings;
use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

/// A planar pose (m, m, rad).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct Goal {
    /// x (m).
    #[schema(minimum = -1e6, maximum = 1e6)]
    pub x: f64,
    /// y (m).
    #[schema(minimum = -1e6, maximum = 1e6)]
    pub y: f64,
    /// Heading φ (rad) from the x axis. The goal heading is matched literally (no wrapping).
    #[schema(minimum = -1e9, maximum = 1e9)]
    pub heading: f64,
    /// Goals only: accept any final heading φ_F + 2πk and return the best (the shorter turn, as a
    /// rule). Default false: the plan ends at `heading` literally.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub heading_wrap: bool,
}

/// The start pose, optionally with wheel speeds (rad/s); at rest by default.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct Start {
    /// x (m), in the world frame.
    #[schema(minimum = -1e6, maximum = 1e6)]
    pub x: f64,
    /// y (m), in the world frame (90° counter-clockwise from x).
    #[schema(minimum = -1e6, maximum = 1e6)]
    pub y: f64,
    /// Heading φ (rad): 0 faces +x, positive turns counter-clockwise (towards +y).
    #[schema(minimum = -1e9, maximum = 1e9)]
    pub heading: f64,
    /// Right wheel speed v_R (rad/s), positive driving forward. Default 0.
    #[serde(default)]
    #[schema(minimum = -1e6, maximum = 1e6)]
    pub v_r: f64,
    /// Left wheel speed v_L (rad/s). Default 0.
    #[serde(default)]
    #[schema(minimum = -1e6, maximum = 1e6)]
    pub v_l: f64,
    /// The time the plan starts at (s), on the clock of `moving_obstacles`; the answer's
    /// trajectory and reference count from it. Default 0.
    #[serde(default, skip_serializing_if = "is_zero")]
    #[schema(minimum = -1e6, maximum = 1e6)]
    pub t: f64,
}

/// Weights of the cost: `energy` is the paper's α, `time` its β.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields, default)]
pub struct Weights {
    /// α, weight on input and kinetic energy (R = P = α I). Default 20.
    #[schema(minimum = 0, maximum = 1e6)]
    pub energy: f64,
    /// β, weight on time. Default 20.
    #[schema(minimum = 0, maximum = 1e6)]
    pub time: f64,
}

impl Default for Weights {
    fn default() -> Self {
        let spec = ProblemSpec::default();
        Self {
            energy: spec.energy_weight,
            time: spec.time_weight,
        }
    }
}

macro_rules! interval_dto {
    ($name:ident, $doc:literal, $field:ident, $min_doc:literal, $max_doc:literal, $($range:tt)*) => {
        #[doc = $doc]
        #[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, ToSchema)]
        #[serde(deny_unknown_fields, default)]
        pub struct $name {
            #[doc = $min_doc]
            #[schema($($range)*)]
            pub min: f64,
            #[doc = $max_doc]
            #[schema($($range)*)]
            pub max: f64,
        }

        impl Default for $name {
            fn default() -> Self {
                let Interval { min, max } = ProblemSpec::default().$field;
                Self { min, max }
            }
        }

        impl From<$name> for Interval {
            fn from(v: $name) -> Interval {
                Interval {
                    min: v.min,
                    max: v.max,
                }
            }
        }
    };
}

/// Bounds T_min ≤ T_s(k) ≤ T_max (g1, g2).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields, default)]
pub struct SamplingPeriod {
    /// Shortest sampling period T_min (s). Default 0.01 s, or 10 s / `steps` past 1000 steps;
    /// times T for a robot faster than the preset, T the time it takes to cover its half-width
    /// from rest at full torque over the preset's (at least 0.1). Never above `max`. Equal to
    /// `max` fixes every period.
    #[schema(exclusive_minimum = 0, maximum = 1e4)]
    #[serde(skip_serializing_if = "Option::is_none")]
    pub min: Option<f64>,
    /// Longest sampling period T_max (s). Default 2. N · T_max bounds the motion's duration.
    #[schema(exclusive_minimum = 0, maximum = 1e4)]
    pub max: f64,
}

impl Default for SamplingPeriod {
    fn default() -> Self {
        Self {
            min: None,
            max: ProblemSpec::default().sampling_period.max,
        }
    }
}

impl SamplingPeriod {
    /// The bounds of a horizon of `steps`, with the default shortest period times `unit` where
    /// none is given (see [`problem::time_unit`]).
    pub fn interval(&self, steps: usize, unit: f64) -> Interval {
        Interval {
            min: self
                .min
                .unwrap_or_else(|| (problem::default_least_period(steps) * unit).min(self.max)),
            max: self.max,
        }
    }
}

interval_dto!(
    Torque,
    "Bounds τ_min ≤ τ(k) ≤ τ_max on both wheels (g3, g4).",
    torque,
    "Least torque τ_min of each wheel (N m), negative to brake or reverse. Default -1.",
    "Greatest torque τ_max of each wheel (N m). Default 1.",
    minimum = -1e6,
    maximum = 1e6
);

/// Optional bounds on a wheel quantity; both ends are required.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct Bounds {
    /// Lower bound.
    #[schema(minimum = -1e6, maximum = 1e6)]
    pub min: f64,
    /// Upper bound.
    #[schema(minimum = -1e6, maximum = 1e6)]
    pub max: f64,
}

/// Terminal tolerances (g5–g8).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields, default)]
pub struct Tolerances {
    /// ε on |x(N) − x_F| and |y(N) − y_F| (m). Default 1e-3.
    #[schema(exclusive_minimum = 0, maximum = 1e6)]
    pub position: f64,
    /// ε_φ on |φ(N) − φ_F| (rad). Default 1e-7.
    #[schema(exclusive_minimum = 0, maximum = 1e6)]
    pub heading: f64,
    /// ε_v on |v(N)| and |ω(N)|. Default 1e-9.
    #[schema(exclusive_minimum = 0, maximum = 1e6)]
    pub velocity: f64,
}

impl Default for Tolerances {
    fn default() -> Self {
        let spec = ProblemSpec::default();
        Self {
            position: spec.tol_position,
            heading: spec.tol_heading,
            velocity: spec.tol_velocity,
        }
    }
}

/// Which velocities the kinetic-energy cost uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum KineticEnergy {
    /// Body velocities v = (v, ω) (eq. 16). The default.
    #[default]
    Body,
    /// Wheel velocities ν = (v_R, v_L) (eq. 15).
    Wheels,
}

/// Gains of E_optimal (eq. 27).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields, default)]
pub struct EnergyGains {
    /// k_τ. Default 1.
    #[schema(minimum = 0, maximum = 1e6)]
    pub torque: f64,
    /// k_m. Default 1.
    #[schema(minimum = 0, maximum = 1e6)]
    pub kinetic: f64,
}

impl Default for EnergyGains {
    fn default() -> Self {
        let spec = ProblemSpec::default();
        Self {
            torque: spec.gain_torque,
            kinetic: spec.gain_kinetic,
        }
    }
}

/// Robot parameters; each defaults to the preset robot of the paper's examples.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields, default)]
pub struct Robot {
    /// Wheel radius r (m). Default 0.15.
    #[schema(exclusive_minimum = 0, maximum = 1e6)]
    pub wheel_radius: f64,
    /// Half axle width b (m). Default 0.75.
    #[schema(exclusive_minimum = 0, maximum = 1e6)]
    pub half_width: f64,
    /// Centre-of-mass offset d from the axle (m), positive ahead of it along the heading.
    /// Default 0.3.
    #[schema(minimum = -1e6, maximum = 1e6)]
    pub mass_offset: f64,
    /// Body mass m_c (kg). Default 30.
    #[schema(exclusive_minimum = 0, maximum = 1e6)]
    pub body_mass: f64,
    /// Wheel mass m_w (kg). Default 1.
    #[schema(minimum = 0, maximum = 1e6)]
    pub wheel_mass: f64,
    /// Body inertia I_c (kg m²). Default 15.625.
    #[schema(minimum = 0, maximum = 1e6)]
    pub body_inertia: f64,
    /// Wheel inertia I_w (kg m²). Default 0.005.
    #[schema(minimum = 0, maximum = 1e6)]
    pub wheel_inertia: f64,
    /// Motor inertia I_m (kg m²). Default 0.0025.
    #[schema(minimum = 0, maximum = 1e6)]
    pub motor_inertia: f64,
}

impl Default for Robot {
    fn default() -> Self {
        let p = RobotParams::default();
        Self {
            wheel_radius: p.wheel_radius,
            half_width: p.half_width,
            mass_offset: p.mass_offset,
            body_mass: p.body_mass,
            wheel_mass: p.wheel_mass,
            body_inertia: p.body_inertia,
            wheel_inertia: p.wheel_inertia,
            motor_inertia: p.motor_inertia,
        }
    }
}

/// A circular obstacle the motion must keep clear of.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct Obstacle {
    /// Centre x (m).
    #[schema(minimum = -1e6, maximum = 1e6)]
    pub x: f64,
    /// Centre y (m).
    #[schema(minimum = -1e6, maximum = 1e6)]
    pub y: f64,
    /// Radius (m).
    #[schema(exclusive_minimum = 0, maximum = 1e6)]
    pub radius: f64,
}

/// A point of a moving obstacle's path: its centre at time `t`. A sample of an answer's
/// `trajectory` is one (its other fields are accepted and ignored), so another robot's plan can
/// be passed as it came.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct PathPoint {
    /// Time (s), on the clock of `start.t`.
    #[schema(minimum = -1e6, maximum = 1e6)]
    pub t: f64,
    /// Centre x (m).
    #[schema(minimum = -1e6, maximum = 1e6)]
    pub x: f64,
    /// Centre y (m).
    #[schema(minimum = -1e6, maximum = 1e6)]
    pub y: f64,
    /// Ignored (a trajectory sample's heading).
    #[serde(default, skip_serializing)]
    pub heading: Option<f64>,
    /// Ignored (a trajectory sample's right wheel angle).
    #[serde(default, skip_serializing)]
    pub theta_r: Option<f64>,
    /// Ignored (a trajectory sample's left wheel angle).
    #[serde(default, skip_serializing)]
    pub theta_l: Option<f64>,
    /// Ignored (a trajectory sample's right wheel speed).
    #[serde(default, skip_serializing)]
    pub v_r: Option<f64>,
    /// Ignored (a trajectory sample's left wheel speed).
    #[serde(default, skip_serializing)]
    pub v_l: Option<f64>,
}

/// A circle moving along a piecewise-linear path in time: at its first point before the first
/// time, at its last after the last (as a robot that has arrived).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct MovingObstacle {
    /// Radius (m).
    #[schema(exclusive_minimum = 0, maximum = 1e6)]
    pub radius: f64,
    /// The path: 1 to 2001 points at strictly increasing times.
    #[schema(min_items = 1, max_items = 2001)]
    #[serde(deserialize_with = "crate::api::object::objects")]
    pub trajectory: Vec<PathPoint>,
}

impl From<&MovingObstacle> for problem::MovingObstacle {
    fn from(o: &MovingObstacle) -> Self {
        Self {
            radius: o.radius,
            path: o
                .trajectory
                .iter()
                .map(|p| problem::Waypoint {
                    t: p.t,
                    x: p.x,
                    y: p.y,
                })
                .collect(),
        }
    }
}

/// How the dynamics are discretized over one sampling period.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, ToSchema, clap::ValueEnum,
)]
#[serde(rename_all = "snake_case")]
pub enum DiscretizationMethod {
    /// The exact step under the plan's constant wheel accelerations: heading, wheel angles and
    /// speeds in closed form, the position by quadrature to rounding error. The default.
    #[default]
    Exact,
    /// The paper's 2nd-order Taylor step f_D (eq. 7): its plans end centimetres off on the real
    /// motion.
    Taylor2,
    /// The classical Runge-Kutta method on the continuous dynamics, `substeps` per period.
    Rk4,
}

/// The discretization the plan is optimised on (the heading and wheel speeds are exact with
/// each; the position differs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields, default)]
pub struct Discretization {
    /// "exact" (default), "taylor2" or "rk4".
    pub method: DiscretizationMethod,
    /// RK4 substeps per sampling period, 1 to 32. Default 4. Used by rk4 alone (but checked).
    #[schema(minimum = 1, maximum = 32)]
    pub substeps: u64,
}

impl Default for Discretization {
    fn default() -> Self {
        Self {
            method: DiscretizationMethod::Exact,
            substeps: crate::model::DEFAULT_SUBSTEPS as u64,
        }
    }
}

impl Discretization {
    pub(super) fn is_default(&self) -> bool {
        *self == Self::default()
    }
}

fn is_zero(v: &f64) -> bool {
    *v == 0.0
}

/// Solver settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields, default)]
pub struct SolverOptions {
    /// Iteration limit of each start. Default 1000.
    #[schema(minimum = 1, maximum = 100000)]
    pub max_iterations: u64,
    /// Tolerance on the scaled KKT error and constraint violation. Default 1e-9.
    #[schema(minimum = 1e-14, maximum = 1e-2)]
    pub tolerance: f64,
    /// Wall-clock limit of the whole solve, all starts together (ms). Default 10000; the server's
    /// ceiling applies. The iterations stop early enough (2% of the limit, at most 200 ms, plus
    /// 4 µs per step) that the answer, figure included, is normally due within the limit.
    #[schema(minimum = 1, maximum = 60000)]
    pub time_limit_ms: u64,
    /// How many initial guesses of the multi-start family to run in parallel (1 to 16); the best
    /// result is returned. Default 4, or 1 (the initial guess alone) when `initial_guess` is
    /// given; with `initial_guess`, `starts` counts it. In a sweep, per point; default 2 there
    /// (4 at pure-time and pure-energy points), since continuation between grid neighbours
    /// re-solves every point from its neighbours.
    #[serde(skip_serializing_if = "Option::is_none")]
    #[schema(minimum = 1, maximum = 16)]
    pub starts: Option<u64>,
    /// Warm start from a previous plan: its `u` and `ts` (and optionally its `trajectory`). A whole
    /// previous SolveResponse may be passed; its other fields are ignored.
    #[serde(skip_serializing_if = "Option::is_none")]
    #[serde(deserialize_with = "crate::api::object::object_opt")]
    pub initial_guess: Option<InitialGuess>,
}

impl Default for SolverOptions {
    fn default() -> Self {
        let settings = Settings::default();
        Self {
            max_iterations: settings.max_iterations as u64,
            tolerance: settings.tolerance,
            time_limit_ms: settings.time_limit.as_millis() as u64,
            starts: None,
            initial_guess: None,
        }
    }
}

/// A previous plan to start from: N controls and periods, and optionally its N+1 samples.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct InitialGuess {
    /// Wheel accelerations (u_R, u_L) per step, rad/s² (N rows).
    #[serde(deserialize_with = "crate::api::object::pairs")]
    pub u: Vec<[f64; 2]>,
    /// Sampling periods T_s per step, s (N entries).
    pub ts: Vec<f64>,
    /// The plan's trajectory (N+1 samples); when left out the states are re-simulated from `u`
    /// and `ts`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[serde(deserialize_with = "crate::api::object::objects_opt")]
    pub trajectory: Option<Vec<TrajectorySample>>,
}

/// A problem to solve (POST /solve). Every field but `start` and `goal` has a default.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct SolveRequest {
    /// Start pose x(0), optionally moving.
    #[serde(deserialize_with = "crate::api::object::object")]
    pub start: Start,
    /// Goal pose (x_F, y_F, φ_F).
    #[serde(deserialize_with = "crate::api::object::object")]
    pub goal: Goal,
    /// Cost weights.
    #[serde(default)]
    #[serde(deserialize_with = "crate::api::object::object")]
    pub weights: Weights,
    /// N, the number of steps. Default 40, at most 2000.
    #[serde(default = "default_steps")]
    #[schema(minimum = 1, maximum = 2000)]
    pub steps: u64,
    /// Sampling-period bounds.
    #[serde(default)]
    #[serde(deserialize_with = "crate::api::object::object")]
    pub sampling_period: SamplingPeriod,
    /// Torque bounds.
    #[serde(default)]
    #[serde(deserialize_with = "crate::api::object::object")]
    pub torque: Torque,
    /// Terminal tolerances.
    #[serde(default)]
    #[serde(deserialize_with = "crate::api::object::object")]
    pub tolerances: Tolerances,
    /// Kinetic-energy term: "body" (default) or "wheels".
    #[serde(default)]
    pub kinetic_energy: KineticEnergy,
    /// Gains of E_optimal.
    #[serde(default)]
    #[serde(deserialize_with = "crate::api::object::object")]
    pub energy_gains: EnergyGains,
    /// Robot parameters.
    #[serde(default)]
    #[serde(deserialize_with = "crate::api::object::object")]
    pub robot: Robot,
    /// Optional bounds on each wheel acceleration u (rad/s²).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[serde(deserialize_with = "crate::api::object::object_opt")]
    pub wheel_acceleration: Option<Bounds>,
    /// Optional bounds on each wheel speed ν (rad/s).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[serde(deserialize_with = "crate::api::object::object_opt")]
    pub wheel_speed: Option<Bounds>,
    /// Circular obstacles (at most 32, and obstacles × steps at most 4000). The robot's centre
    /// keeps `radius + clearance` from each centre at every sample and at nine points between
    /// consecutive samples. Default none.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    #[schema(max_items = 32)]
    #[serde(deserialize_with = "crate::api::object::objects")]
    pub obstacles: Vec<Obstacle>,
    /// Circles moving along paths in time (at most 32, and (obstacles + moving obstacles) ×
    /// steps at most 4000). The robot's centre keeps `radius + clearance` from each at every
    /// sample and at nine points between consecutive samples, each at its own time. Default
    /// none.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    #[schema(max_items = 32)]
    #[serde(deserialize_with = "crate::api::object::objects")]
    pub moving_obstacles: Vec<MovingObstacle>,
    /// The robot's own radius (m), added to every obstacle's. Default 0.
    #[serde(default, skip_serializing_if = "is_zero")]
    #[schema(minimum = 0, maximum = 1e6)]
    pub clearance: f64,
    /// The discretization of the dynamics the plan is optimised (and re-simulated) on. Default
    /// exact.
    #[serde(default, skip_serializing_if = "Discretization::is_default")]
    #[serde(deserialize_with = "crate::api::object::object")]
    pub discretization: Discretization,
    /// Solver settings.
    #[serde(default)]
    #[serde(deserialize_with = "crate::api::object::object")]
    pub solver: SolverOptions,
    /// What the answer holds beyond the plan.
    #[serde(default, skip_serializing_if = "Output::is_default")]
    #[serde(deserialize_with = "crate::api::object::object")]
    pub output: Output,
}

/// What the answer holds beyond the plan.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields, default)]
pub struct Output {
    /// When set, the answer's `reference` samples the plan every this many seconds from 0 to
    /// t_f, and at t_f: the continuous motion under the plan's constant wheel accelerations, as a
    /// controller follows it without interpolating. At most 50 000 samples (steps ×
    /// sampling_period.max / sample_period + 2). Default: no reference.
    #[serde(skip_serializing_if = "Option::is_none")]
    #[schema(exclusive_minimum = 0, maximum = 1e4)]
    pub sample_period: Option<f64>,
}

impl Output {
    fn is_default(&self) -> bool {
        *self == Self::default()
    }
}

fn default_steps() -> u64 {
    ProblemSpec::default().steps as u64
}
