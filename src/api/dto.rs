//! The JSON contract (SPEC.md "HTTP/JSON contract (v1)"): request and response types, their
//! defaults, and the conversion to and from the numerical core. One validation serves the command
//! line and the HTTP service.
use crate::model::{Discretization, RobotParams};
use crate::plan::Plan;
use crate::problem::{self, FieldError, Interval, KineticEnergy, Obstacle, Pose, ProblemSpec};
use crate::search::{MAX_STARTS, Strategy};
use crate::solver::{Settings, Status};
use serde::{Deserialize, Serialize};
use std::time::Duration;
use utoipa::ToSchema;

/// A planar pose (m, m, rad).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct PoseDto {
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
pub struct StartDto {
    /// x (m).
    #[schema(minimum = -1e6, maximum = 1e6)]
    pub x: f64,
    /// y (m).
    #[schema(minimum = -1e6, maximum = 1e6)]
    pub y: f64,
    /// Heading φ (rad).
    #[schema(minimum = -1e9, maximum = 1e9)]
    pub heading: f64,
    /// Right wheel speed v_R (rad/s). Default 0.
    #[serde(default)]
    #[schema(minimum = -1e6, maximum = 1e6)]
    pub v_r: f64,
    /// Left wheel speed v_L (rad/s). Default 0.
    #[serde(default)]
    #[schema(minimum = -1e6, maximum = 1e6)]
    pub v_l: f64,
}

/// Weights of the cost: `energy` is the paper's α, `time` its β.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields, default)]
pub struct WeightsDto {
    /// α, weight on input and kinetic energy (R = P = α I). Default 20.
    #[schema(minimum = 0, maximum = 1e6)]
    pub energy: f64,
    /// β, weight on time. Default 20.
    #[schema(minimum = 0, maximum = 1e6)]
    pub time: f64,
}

impl Default for WeightsDto {
    fn default() -> Self {
        Self {
            energy: 20.0,
            time: 20.0,
        }
    }
}

macro_rules! interval_dto {
    ($name:ident, $doc:literal, $min:expr, $max:expr, $unit:literal, $($range:tt)*) => {
        #[doc = $doc]
        #[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, ToSchema)]
        #[serde(deny_unknown_fields, default)]
        pub struct $name {
            #[doc = concat!("Lower bound (", $unit, "). Default ", stringify!($min), ".")]
            #[schema($($range)*)]
            pub min: f64,
            #[doc = concat!("Upper bound (", $unit, "). Default ", stringify!($max), ".")]
            #[schema($($range)*)]
            pub max: f64,
        }

        impl Default for $name {
            fn default() -> Self {
                Self {
                    min: $min,
                    max: $max,
                }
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

interval_dto!(
    SamplingPeriodDto,
    "Bounds T_min ≤ T_s(k) ≤ T_max (g1, g2).",
    0.01,
    2.0,
    "s",
    exclusive_minimum = 0,
    maximum = 1e4
);
interval_dto!(
    TorqueDto,
    "Bounds τ_min ≤ τ(k) ≤ τ_max on both wheels (g3, g4).",
    -1.0,
    1.0,
    "N m",
    minimum = -1e6,
    maximum = 1e6
);

/// Optional bounds on a wheel quantity; both ends are required.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct BoundsDto {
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
pub struct TolerancesDto {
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

impl Default for TolerancesDto {
    fn default() -> Self {
        Self {
            position: 1e-3,
            heading: 1e-7,
            velocity: 1e-9,
        }
    }
}

/// Which velocities the kinetic-energy cost uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum KineticEnergyDto {
    /// Body velocities v = (v, ω) (eq. 16). The default.
    #[default]
    Body,
    /// Wheel velocities ν = (v_R, v_L) (eq. 15).
    Wheels,
}

/// Gains of E_optimal (eq. 27).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields, default)]
pub struct EnergyGainsDto {
    /// k_τ. Default 1.
    #[schema(minimum = 0, maximum = 1e6)]
    pub torque: f64,
    /// k_m. Default 1.
    #[schema(minimum = 0, maximum = 1e6)]
    pub kinetic: f64,
}

impl Default for EnergyGainsDto {
    fn default() -> Self {
        Self {
            torque: 1.0,
            kinetic: 1.0,
        }
    }
}

/// Robot parameters; each defaults to SPEC.md's preset.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields, default)]
pub struct RobotDto {
    /// Wheel radius r (m). Default 0.15.
    #[schema(exclusive_minimum = 0, maximum = 1e6)]
    pub wheel_radius: f64,
    /// Half axle width b (m). Default 0.75.
    #[schema(exclusive_minimum = 0, maximum = 1e6)]
    pub half_width: f64,
    /// Centre-of-mass offset d from the axle (m). Default 0.3.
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

impl Default for RobotDto {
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
pub struct ObstacleDto {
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

/// How the dynamics are discretized over one sampling period.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, ToSchema, clap::ValueEnum,
)]
#[serde(rename_all = "snake_case")]
pub enum DiscretizationMethod {
    /// The paper's 2nd-order Taylor step f_D (eq. 7). The default.
    #[default]
    Taylor2,
    /// The classical Runge-Kutta method on the continuous dynamics, `substeps` per period.
    Rk4,
}

/// The discretization the plan is optimised on (the heading and wheel speeds are exact with
/// either; the position differs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields, default)]
pub struct DiscretizationDto {
    /// "taylor2" (default) or "rk4".
    pub method: DiscretizationMethod,
    /// RK4 substeps per sampling period, 1 to 32. Default 4. Not used by taylor2 (but checked).
    #[schema(minimum = 1, maximum = 32)]
    pub substeps: u64,
}

impl Default for DiscretizationDto {
    fn default() -> Self {
        Self {
            method: DiscretizationMethod::Taylor2,
            substeps: crate::model::DEFAULT_SUBSTEPS as u64,
        }
    }
}

impl DiscretizationDto {
    fn is_default(&self) -> bool {
        *self == Self::default()
    }
}

fn is_zero(v: &f64) -> bool {
    *v == 0.0
}

/// Solver settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields, default)]
pub struct SolverDto {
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
    #[serde(deserialize_with = "super::object::object_opt")]
    pub initial_guess: Option<InitialGuessDto>,
}

impl Default for SolverDto {
    fn default() -> Self {
        Self {
            max_iterations: 1000,
            tolerance: 1e-9,
            time_limit_ms: 10_000,
            starts: None,
            initial_guess: None,
        }
    }
}

/// A previous plan to start from: N controls and periods, and optionally its N+1 samples.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct InitialGuessDto {
    /// Wheel accelerations (u_R, u_L) per step, rad/s² (N rows).
    pub u: Vec<[f64; 2]>,
    /// Sampling periods T_s per step, s (N entries).
    pub ts: Vec<f64>,
    /// The plan's trajectory (N+1 samples); when left out the states are re-simulated from `u`
    /// and `ts`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[serde(deserialize_with = "super::object::objects_opt")]
    pub trajectory: Option<Vec<TrajectorySample>>,
}

/// A validated solve request: the problem, the solver settings and how to start.
#[derive(Debug, Clone)]
pub struct SolveJob {
    /// The problem.
    pub problem: problem::Problem,
    /// Settings of every start.
    pub settings: Settings,
    /// Starts and warm start.
    pub strategy: Strategy,
}

/// A problem to solve (POST /solve). Every field but `start` and `goal` has a default.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct SolveRequest {
    /// Start pose x(0), optionally moving.
    #[serde(deserialize_with = "super::object::object")]
    pub start: StartDto,
    /// Goal pose (x_F, y_F, φ_F).
    #[serde(deserialize_with = "super::object::object")]
    pub goal: PoseDto,
    /// Cost weights.
    #[serde(default)]
    #[serde(deserialize_with = "super::object::object")]
    pub weights: WeightsDto,
    /// N, the number of steps. Default 40, at most 2000.
    #[serde(default = "default_steps")]
    #[schema(minimum = 1, maximum = 2000)]
    pub steps: u64,
    /// Sampling-period bounds.
    #[serde(default)]
    #[serde(deserialize_with = "super::object::object")]
    pub sampling_period: SamplingPeriodDto,
    /// Torque bounds.
    #[serde(default)]
    #[serde(deserialize_with = "super::object::object")]
    pub torque: TorqueDto,
    /// Terminal tolerances.
    #[serde(default)]
    #[serde(deserialize_with = "super::object::object")]
    pub tolerances: TolerancesDto,
    /// Kinetic-energy term: "body" (default) or "wheels".
    #[serde(default)]
    pub kinetic_energy: KineticEnergyDto,
    /// Gains of E_optimal.
    #[serde(default)]
    #[serde(deserialize_with = "super::object::object")]
    pub energy_gains: EnergyGainsDto,
    /// Robot parameters.
    #[serde(default)]
    #[serde(deserialize_with = "super::object::object")]
    pub robot: RobotDto,
    /// Optional bounds on each wheel acceleration u (rad/s²).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[serde(deserialize_with = "super::object::object_opt")]
    pub wheel_acceleration: Option<BoundsDto>,
    /// Optional bounds on each wheel speed ν (rad/s).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[serde(deserialize_with = "super::object::object_opt")]
    pub wheel_speed: Option<BoundsDto>,
    /// Circular obstacles (at most 32, and obstacles × steps at most 4000). The robot's centre
    /// keeps `radius + clearance` from each centre at every sample and at nine points between
    /// consecutive samples. Default none.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    #[schema(max_items = 32)]
    #[serde(deserialize_with = "super::object::objects")]
    pub obstacles: Vec<ObstacleDto>,
    /// The robot's own radius (m), added to every obstacle's. Default 0.
    #[serde(default, skip_serializing_if = "is_zero")]
    #[schema(minimum = 0, maximum = 1e6)]
    pub clearance: f64,
    /// The discretization of the dynamics the plan is optimised (and re-simulated) on. Default
    /// taylor2, the paper's.
    #[serde(default, skip_serializing_if = "DiscretizationDto::is_default")]
    #[serde(deserialize_with = "super::object::object")]
    pub discretization: DiscretizationDto,
    /// Solver settings.
    #[serde(default)]
    #[serde(deserialize_with = "super::object::object")]
    pub solver: SolverDto,
}

fn default_steps() -> u64 {
    40
}

/// Invalid request: every offending field.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{}", .0.iter().map(|e| format!("{}: {}", e.field, e.message)).collect::<Vec<_>>().join("; "))]
pub struct ValidationError(pub Vec<FieldError>);

impl ValidationError {
    /// The same errors with `prefix.` in front of every field.
    pub fn prefixed(self, prefix: &str) -> Self {
        Self(
            self.0
                .into_iter()
                .map(|e| FieldError {
                    field: format!("{prefix}.{}", e.field),
                    ..e
                })
                .collect(),
        )
    }
}

impl SolveRequest {
    /// The problem and solver settings this request describes, validated. `time_limit_ceiling`
    /// caps `solver.time_limit_ms`.
    pub fn to_problem(
        &self,
        time_limit_ceiling: Duration,
    ) -> Result<(problem::Problem, Settings), ValidationError> {
        self.to_job(time_limit_ceiling)
            .map(|j| (j.problem, j.settings))
    }

    /// Everything this request describes, validated: problem, settings and strategy.
    pub fn to_job(&self, time_limit_ceiling: Duration) -> Result<SolveJob, ValidationError> {
        let mut errors = Vec::new();
        let steps = usize::try_from(self.steps).unwrap_or(usize::MAX);
        let spec = ProblemSpec {
            start: Pose {
                x: self.start.x,
                y: self.start.y,
                heading: self.start.heading,
            },
            start_wheel_speeds: [self.start.v_r, self.start.v_l],
            goal: Pose {
                x: self.goal.x,
                y: self.goal.y,
                heading: self.goal.heading,
            },
            goal_heading_wrap: self.goal.heading_wrap,
            energy_weight: self.weights.energy,
            time_weight: self.weights.time,
            steps,
            sampling_period: self.sampling_period.into(),
            torque: self.torque.into(),
            tol_position: self.tolerances.position,
            tol_heading: self.tolerances.heading,
            tol_velocity: self.tolerances.velocity,
            kinetic_energy: match self.kinetic_energy {
                KineticEnergyDto::Body => KineticEnergy::Body,
                KineticEnergyDto::Wheels => KineticEnergy::Wheels,
            },
            gain_torque: self.energy_gains.torque,
            gain_kinetic: self.energy_gains.kinetic,
            robot: RobotParams {
                wheel_radius: self.robot.wheel_radius,
                half_width: self.robot.half_width,
                mass_offset: self.robot.mass_offset,
                body_mass: self.robot.body_mass,
                wheel_mass: self.robot.wheel_mass,
                body_inertia: self.robot.body_inertia,
                wheel_inertia: self.robot.wheel_inertia,
                motor_inertia: self.robot.motor_inertia,
            },
            wheel_acceleration: self.wheel_acceleration.map(|b| Interval {
                min: b.min,
                max: b.max,
            }),
            wheel_speed: self.wheel_speed.map(|b| Interval {
                min: b.min,
                max: b.max,
            }),
            obstacles: self
                .obstacles
                .iter()
                .map(|o| Obstacle {
                    x: o.x,
                    y: o.y,
                    radius: o.radius,
                })
                .collect(),
            clearance: self.clearance,
            discretization: match self.discretization.method {
                DiscretizationMethod::Taylor2 => Discretization::Taylor2,
                DiscretizationMethod::Rk4 => Discretization::Rk4 {
                    substeps: usize::try_from(self.discretization.substeps).unwrap_or(usize::MAX),
                },
            },
        };
        let problem = problem::Problem::new(spec)
            .map_err(|e| errors.extend(e.errors))
            .ok();
        let ceiling_ms = time_limit_ceiling.as_millis();
        if self.solver.time_limit_ms == 0 || u128::from(self.solver.time_limit_ms) > ceiling_ms {
            errors.push(FieldError {
                field: "solver.time_limit_ms".into(),
                message: format!("must be between 1 and {ceiling_ms} (the server's ceiling)"),
            });
        }
        if let Some(n) = self.solver.starts
            && !(1..=MAX_STARTS as u64).contains(&n)
        {
            errors.push(FieldError {
                field: "solver.starts".into(),
                message: format!("must be between 1 and {MAX_STARTS}"),
            });
        }
        if let Some(g) = &self.solver.initial_guess {
            check_initial_guess(g, steps, "solver.initial_guess", &mut errors);
        }
        // The core checks substeps for rk4; the contract's range holds for either method.
        let substeps = self.discretization.substeps;
        if self.discretization.method == DiscretizationMethod::Taylor2
            && !(1..=crate::model::MAX_SUBSTEPS as u64).contains(&substeps)
        {
            errors.push(FieldError {
                field: "discretization.substeps".into(),
                message: format!(
                    "must be between 1 and {}, got {substeps}",
                    crate::model::MAX_SUBSTEPS
                ),
            });
        }
        let settings = Settings {
            max_iterations: usize::try_from(self.solver.max_iterations).unwrap_or(usize::MAX),
            tolerance: self.solver.tolerance,
            time_limit: Duration::from_millis(self.solver.time_limit_ms.max(1)),
            deadline: None,
            cancel: Vec::new(),
        };
        for (field, message) in settings.problems() {
            if field != "solver.time_limit_ms" {
                errors.push(FieldError {
                    field: field.into(),
                    message,
                });
            }
        }
        match problem {
            Some(problem) if errors.is_empty() => {
                let warm = self.solver.initial_guess.as_ref().map(|g| {
                    let states: Option<Vec<[f64; 5]>> = g.trajectory.as_ref().map(|t| {
                        t.iter()
                            .map(|s| [s.x, s.y, s.heading, s.v_r, s.v_l])
                            .collect()
                    });
                    crate::guess::warm(&problem, &g.u, &g.ts, states.as_deref())
                });
                let strategy = Strategy {
                    starts: self.solver.starts.map_or(0, |n| n as usize),
                    warm,
                    polish_rounds: None,
                };
                Ok(SolveJob {
                    problem,
                    settings,
                    strategy,
                })
            }
            _ => Err(ValidationError(errors)),
        }
    }
}

/// Lengths and values of a warm start or a plan to draw; fields are named under `prefix`.
pub(crate) fn check_initial_guess(
    g: &InitialGuessDto,
    steps: usize,
    prefix: &str,
    errors: &mut Vec<FieldError>,
) {
    let mut fail = |field: &str, message: String| {
        errors.push(FieldError {
            field: format!("{prefix}.{field}"),
            message,
        })
    };
    let ok = |v: f64| v.is_finite() && v.abs() <= problem::MAX_MAGNITUDE;
    if g.u.len() != steps {
        fail(
            "u",
            format!("must hold `steps` = {steps} rows, has {}", g.u.len()),
        );
    } else if let Some(i) = g.u.iter().position(|r| !r.iter().all(|&v| ok(v))) {
        fail(
            &format!("u[{i}]"),
            "must be finite numbers within ±1e6".into(),
        );
    }
    if g.ts.len() != steps {
        fail(
            "ts",
            format!("must hold `steps` = {steps} entries, has {}", g.ts.len()),
        );
    } else if let Some(i) = g.ts.iter().position(|&v| !ok(v)) {
        fail(
            &format!("ts[{i}]"),
            "must be a finite number within ±1e6".into(),
        );
    }
    if let Some(t) = &g.trajectory {
        if t.len() != steps + 1 {
            fail(
                "trajectory",
                format!(
                    "must hold `steps` + 1 = {} samples, has {}",
                    steps + 1,
                    t.len()
                ),
            );
        } else if let Some(i) = t
            .iter()
            .position(|s| ![s.x, s.y, s.heading, s.v_r, s.v_l].iter().all(|&v| ok(v)))
        {
            fail(
                &format!("trajectory[{i}]"),
                "x, y, heading, v_r and v_l must be finite numbers within ±1e6".into(),
            );
        }
    }
}

/// How a solve ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum StatusDto {
    /// KKT conditions hold to the tolerance.
    Optimal,
    /// Constraints hold; optimality not proven (limit hit, or nothing to optimise).
    Feasible,
    /// Locally infeasible.
    Infeasible,
    /// Iteration limit reached before a feasible point.
    IterationLimit,
    /// Time limit reached (or cancelled) before a feasible point.
    TimeLimit,
    /// Numerical breakdown.
    NumericalError,
}

impl From<Status> for StatusDto {
    fn from(s: Status) -> Self {
        match s {
            Status::Optimal => Self::Optimal,
            Status::Feasible => Self::Feasible,
            Status::Infeasible => Self::Infeasible,
            Status::IterationLimit => Self::IterationLimit,
            Status::TimeLimit => Self::TimeLimit,
            Status::NumericalError => Self::NumericalError,
        }
    }
}

/// One trajectory sample.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct TrajectorySample {
    /// Time (s).
    pub t: f64,
    /// x (m).
    pub x: f64,
    /// y (m).
    pub y: f64,
    /// Heading φ (rad).
    pub heading: f64,
    /// Right wheel angle θ_R (rad).
    pub theta_r: f64,
    /// Left wheel angle θ_L (rad).
    pub theta_l: f64,
    /// Right wheel speed v_R (rad/s).
    pub v_r: f64,
    /// Left wheel speed v_L (rad/s).
    pub v_l: f64,
}

/// Final errors: pose minus goal, and final body velocities.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct TerminalErrorDto {
    /// x(N) − x_F (m).
    pub x: f64,
    /// y(N) − y_F (m).
    pub y: f64,
    /// φ(N) − φ_F (rad).
    pub heading: f64,
    /// v(N) (m/s).
    pub v: f64,
    /// ω(N) (rad/s).
    pub omega: f64,
}

/// Which starts of the multi-start solve ran and which won.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct StartsDto {
    /// Starts run.
    pub ran: u64,
    /// Starts that ended optimal (feasible when there is nothing to optimise).
    pub converged: u64,
    /// Index of the winning start (0 = the first; the warm start comes first when given).
    pub winner: u64,
    /// Name of the winning start: "warm" for `initial_guess`, else the family member's name.
    pub winner_name: String,
    /// Interior-point iterations over all starts.
    pub total_iterations: u64,
}

/// How far the continuous dynamics (eq. 3, integrated by RK4 with 64 substeps per step under the
/// same piecewise-constant inputs) end from the plan's final pose predicted by the discrete model.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct FidelityDto {
    /// Distance between the final positions (m).
    pub position_error: f64,
    /// Difference of the final headings (rad).
    pub heading_error: f64,
}

/// Solver report.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct SolverReportDto {
    /// Interior-point iterations of the winning start.
    pub iterations: u64,
    /// Solve time (ms).
    pub solve_time_ms: f64,
    /// Largest constraint violation of the re-simulated plan.
    pub constraint_violation: f64,
    /// KKT residual at the returned point.
    pub kkt_residual: f64,
    /// The multi-start behind the plan.
    pub starts: StartsDto,
}

/// The optimal plan (or the best iterate, with its status).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct SolveResponse {
    /// How the solve ended.
    pub status: StatusDto,
    /// Final time t_f = Σ T_s (eq. 28), s.
    pub t_f: f64,
    /// E_optimal (eq. 27), J.
    pub e_optimal: f64,
    /// z(N) (eq. 25).
    pub objective: f64,
    /// Wheel accelerations (u_R, u_L) per step, rad/s² (N rows).
    pub u: Vec<[f64; 2]>,
    /// Sampling periods T_s per step, s (N entries).
    pub ts: Vec<f64>,
    /// Torques (τ_R, τ_L) per step, N m (N rows).
    pub torque: Vec<[f64; 2]>,
    /// x(0) and the state after each step (N+1 samples).
    pub trajectory: Vec<TrajectorySample>,
    /// Final errors.
    pub terminal_error: TerminalErrorDto,
    /// The goal heading the plan ends at (φ_F, or φ_F + 2πk with `goal.heading_wrap`), rad.
    pub goal_heading: f64,
    /// The discrete model's accuracy over this plan.
    pub fidelity: FidelityDto,
    /// With obstacles: the smallest distance, less radius and clearance, between the robot's
    /// centre and any obstacle's along the accurately integrated motion sampled ten times per
    /// period (m). Negative when the motion enters an inflated obstacle.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub obstacle_margin: Option<f64>,
    /// Solver report.
    pub solver: SolverReportDto,
}

/// JSON has no NaN or infinity; a broken-down solve reports the largest finite magnitude instead.
fn finite(v: f64) -> f64 {
    if v.is_finite() {
        v
    } else if v.is_nan() {
        f64::MAX
    } else {
        v.signum() * f64::MAX
    }
}

impl From<&Plan> for SolveResponse {
    fn from(p: &Plan) -> Self {
        Self {
            status: p.status.into(),
            t_f: finite(p.t_f),
            e_optimal: finite(p.e_optimal),
            objective: finite(p.objective),
            u: p.u.iter().map(|r| [finite(r[0]), finite(r[1])]).collect(),
            ts: p.ts.iter().map(|&t| finite(t)).collect(),
            torque: p
                .torque
                .iter()
                .map(|r| [finite(r[0]), finite(r[1])])
                .collect(),
            trajectory: p
                .trajectory
                .iter()
                .map(|s| {
                    let x = s.state.map(finite);
                    TrajectorySample {
                        t: finite(s.t),
                        x: x[0],
                        y: x[1],
                        heading: x[2],
                        theta_r: x[3],
                        theta_l: x[4],
                        v_r: x[5],
                        v_l: x[6],
                    }
                })
                .collect(),
            terminal_error: TerminalErrorDto {
                x: finite(p.terminal_error.x),
                y: finite(p.terminal_error.y),
                heading: finite(p.terminal_error.heading),
                v: finite(p.terminal_error.v),
                omega: finite(p.terminal_error.omega),
            },
            goal_heading: finite(p.goal_heading),
            fidelity: FidelityDto {
                position_error: finite(p.fidelity.position_error),
                heading_error: finite(p.fidelity.heading_error),
            },
            obstacle_margin: p.obstacle_margin.map(finite),
            solver: SolverReportDto {
                iterations: p.solver.iterations as u64,
                solve_time_ms: p.solver.solve_time.as_secs_f64() * 1e3,
                constraint_violation: finite(p.solver.constraint_violation),
                kkt_residual: finite(p.solver.kkt_residual),
                starts: StartsDto {
                    ran: p.solver.starts.ran as u64,
                    converged: p.solver.starts.converged as u64,
                    winner: p.solver.starts.winner as u64,
                    winner_name: p.solver.starts.provenance.to_string(),
                    total_iterations: p.solver.starts.total_iterations as u64,
                },
            },
        }
    }
}

/// A start and goal pair for a sweep.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct ScenarioDto {
    /// Start pose.
    #[serde(deserialize_with = "super::object::object")]
    pub start: StartDto,
    /// Goal pose.
    #[serde(deserialize_with = "super::object::object")]
    pub goal: PoseDto,
}

/// A sweep over a weight grid (POST /sweep).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct SweepRequest {
    /// The base problem; its weights are replaced by the grid.
    #[serde(deserialize_with = "super::object::object")]
    pub problem: SolveRequest,
    /// Values of α.
    #[schema(min_items = 1, max_items = 2500)]
    pub energy_weights: Vec<f64>,
    /// Values of β.
    #[schema(min_items = 1, max_items = 2500)]
    pub time_weights: Vec<f64>,
    /// Start/goal pairs; default the problem's own.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[schema(min_items = 1, max_items = 100)]
    #[serde(deserialize_with = "super::object::objects_opt")]
    pub scenarios: Option<Vec<ScenarioDto>>,
    /// Include each point's full SolveResponse. Default false.
    #[serde(default)]
    pub include_solutions: bool,
}

/// One point of a sweep.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct SweepPoint {
    /// Scenario index.
    pub scenario: u64,
    /// α at this point.
    pub energy_weight: f64,
    /// β at this point.
    pub time_weight: f64,
    /// How the solve ended.
    pub status: StatusDto,
    /// t_f (s).
    pub t_f: f64,
    /// E_optimal (J).
    pub e_optimal: f64,
    /// z(N).
    pub objective: f64,
    /// Solve time (ms).
    pub solve_time_ms: f64,
    /// The full solution, when requested.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub solution: Option<SolveResponse>,
}

/// Counts of points by status.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize, ToSchema)]
pub struct StatusCounts {
    /// Points with status optimal.
    pub optimal: u64,
    /// feasible.
    pub feasible: u64,
    /// infeasible.
    pub infeasible: u64,
    /// iteration_limit.
    pub iteration_limit: u64,
    /// time_limit.
    pub time_limit: u64,
    /// numerical_error.
    pub numerical_error: u64,
}

impl StatusCounts {
    /// Counts one more point of status `s`.
    pub fn add(&mut self, s: StatusDto) {
        match s {
            StatusDto::Optimal => self.optimal += 1,
            StatusDto::Feasible => self.feasible += 1,
            StatusDto::Infeasible => self.infeasible += 1,
            StatusDto::IterationLimit => self.iteration_limit += 1,
            StatusDto::TimeLimit => self.time_limit += 1,
            StatusDto::NumericalError => self.numerical_error += 1,
        }
    }
}

/// Summary of a sweep.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct SweepSummary {
    /// Number of points.
    pub points: u64,
    /// Counts by status.
    pub statuses: StatusCounts,
    /// Wall time of the sweep (ms).
    pub wall_time_ms: f64,
}

/// All points of a sweep, in (scenario, energy weight, time weight) order, and a summary.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct SweepResponse {
    /// Points in nesting order.
    pub points: Vec<SweepPoint>,
    /// Summary.
    pub summary: SweepSummary,
}

/// The summary line that ends an NDJSON sweep stream.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct SweepSummaryLine {
    /// The summary.
    pub summary: SweepSummary,
}

/// A problem and an existing plan of it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct SolvePlotWithPlan {
    /// The problem.
    #[serde(deserialize_with = "super::object::object")]
    pub request: SolveRequest,
    /// The plan to draw: its `u` and `ts` are re-simulated (a whole SolveResponse may be passed).
    #[serde(deserialize_with = "super::object::object")]
    pub plan: InitialGuessDto,
}

/// POST /solve/plot: a SolveRequest to solve and draw, or `{request, plan}` to draw a plan.
#[derive(Debug, Clone, PartialEq, Serialize, ToSchema)]
#[serde(untagged)]
pub enum SolvePlotRequest {
    /// A request and an existing plan of it.
    WithPlan(SolvePlotWithPlan),
    /// A request to solve and draw.
    Request(SolveRequest),
}

/// Which shape a JSON document has, by its keys, with serde's field path in errors.
fn by_keys<'de, D, T>(v: serde_json::Value) -> Result<T, D::Error>
where
    D: serde::Deserializer<'de>,
    T: serde::de::DeserializeOwned,
{
    serde_path_to_error::deserialize(v)
        .map(|o: super::object::Obj<T>| o.0)
        .map_err(|e| {
            let path = e.path().to_string();
            let inner = e.into_inner();
            serde::de::Error::custom(if path == "." {
                inner.to_string()
            } else {
                format!("{path}: {inner}")
            })
        })
}

impl<'de> Deserialize<'de> for SolvePlotRequest {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let v = serde_json::Value::deserialize(d)?;
        if v.get("request").is_some() || v.get("plan").is_some() {
            by_keys::<D, _>(v).map(Self::WithPlan)
        } else {
            by_keys::<D, _>(v).map(Self::Request)
        }
    }
}

/// A saved plan or sweep for `wheelopt plot`: a SolveRequest, `{request, plan}`, a SweepRequest
/// or a SweepResponse, told apart by their keys.
#[derive(Debug, Clone, PartialEq)]
pub enum PlotInput {
    /// A sweep's response (its points carry the weights and results).
    SweepResponse(SweepResponse),
    /// A sweep to run.
    SweepRequest(SweepRequest),
    /// A solve request, with or without a plan.
    Solve(SolvePlotRequest),
}

impl<'de> Deserialize<'de> for PlotInput {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let v = serde_json::Value::deserialize(d)?;
        if v.get("points").is_some() && v.get("summary").is_some() {
            by_keys::<D, _>(v).map(Self::SweepResponse)
        } else if v.get("energy_weights").is_some() || v.get("time_weights").is_some() {
            by_keys::<D, _>(v).map(Self::SweepRequest)
        } else {
            SolvePlotRequest::deserialize(v)
                .map(Self::Solve)
                .map_err(serde::de::Error::custom)
        }
    }
}
