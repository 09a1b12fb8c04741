//! From a [`SolveRequest`] to the numerical core's problem, settings and strategy, validated
//! field by field.
use super::request::*;
use crate::api::error::FieldProblem;
use crate::api::error::ValidationError;
use crate::model::{self, MAX_SUBSTEPS, RobotField, RobotParams};
use crate::problem::{
    self, End, Field, IntervalField, MovingField, ObstacleField, PoseField, ProblemSpec, Wheel,
};
use crate::reference;
use crate::search::{MAX_STARTS, Strategy};
use crate::solver::Settings;
use crate::solver::SettingsField;
use std::time::Duration;

/// A validated solve request: the problem, the solver settings and how to start.
#[derive(Debug, Clone)]
pub struct SolveJob {
    /// The problem.
    pub problem: problem::Problem,
    /// Settings of every start.
    pub settings: Settings,
    /// Starts and warm start.
    pub strategy: Strategy,
    /// The period of the reference the answer holds, if it asks for one (s).
    pub reference_period: Option<f64>,
}

/// The time one reference sample may take, kept from a solve's limit when a reference is asked.
pub const REFERENCE_TIME_PER_SAMPLE: Duration = Duration::from_micros(2);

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
        let problem = problem::Problem::new(self.spec())
            .map_err(|e| errors.extend(e.errors.into_iter().map(FieldProblem::from)))
            .ok();
        self.check_options(time_limit_ceiling, &mut errors);
        let settings = self.settings();
        for (field, message) in settings.problems() {
            // The time limit is checked against the server's ceiling above.
            if field != SettingsField::TimeLimit {
                errors.push(FieldProblem {
                    field: settings_path(field).into(),
                    message,
                });
            }
        }
        match problem {
            Some(problem) if errors.is_empty() => {
                let reference_period = self.output.sample_period;
                let mut settings = settings;
                if let Some(period) = reference_period {
                    // The reference is sampled within the same time limit: its share is kept.
                    let bound = reference::sample_bound(
                        problem.spec().steps,
                        problem.spec().sampling_period.max,
                        period,
                    );
                    let share = REFERENCE_TIME_PER_SAMPLE.mul_f64(bound);
                    settings.time_limit = settings
                        .time_limit
                        .saturating_sub(share)
                        .max(Duration::from_micros(1));
                }
                Ok(SolveJob {
                    strategy: self.strategy(&problem),
                    problem,
                    settings,
                    reference_period,
                })
            }
            _ => Err(ValidationError(errors)),
        }
    }

    /// The core's specification of this request's problem (not yet validated).
    fn spec(&self) -> ProblemSpec {
        let steps = usize::try_from(self.steps).unwrap_or(usize::MAX);
        // A robot faster than the preset gets shorter least periods, in its own time unit.
        let unit = problem::time_unit(
            &crate::model::Robot::new(self.robot.into()),
            self.torque.into(),
        )
        .min(1.0);
        ProblemSpec {
            start: problem::Pose {
                x: self.start.x,
                y: self.start.y,
                heading: self.start.heading,
            },
            start_wheel_speeds: [self.start.v_r, self.start.v_l],
            goal: problem::Pose {
                x: self.goal.x,
                y: self.goal.y,
                heading: self.goal.heading,
            },
            goal_heading_wrap: self.goal.heading_wrap,
            energy_weight: self.weights.energy,
            time_weight: self.weights.time,
            steps,
            sampling_period: self.sampling_period.interval(steps, unit),
            torque: self.torque.into(),
            tol_position: self.tolerances.position,
            tol_heading: self.tolerances.heading,
            tol_velocity: self.tolerances.velocity,
            kinetic_energy: self.kinetic_energy.into(),
            gain_torque: self.energy_gains.torque,
            gain_kinetic: self.energy_gains.kinetic,
            robot: self.robot.into(),
            wheel_acceleration: self.wheel_acceleration.map(Into::into),
            wheel_speed: self.wheel_speed.map(Into::into),
            obstacles: self.obstacles.iter().map(|&o| o.into()).collect(),
            moving_obstacles: self.moving_obstacles.iter().map(Into::into).collect(),
            start_time: self.start.t,
            arrive_after: None,
            clearance: self.clearance,
            discretization: self.discretization.into(),
        }
    }

    /// The solver settings of every start (checked by [`Settings::problems`]).
    fn settings(&self) -> Settings {
        Settings {
            max_iterations: usize::try_from(self.solver.max_iterations).unwrap_or(usize::MAX),
            tolerance: self.solver.tolerance,
            time_limit: Duration::from_millis(self.solver.time_limit_ms.max(1)),
            deadline: None,
            cancel: Vec::new(),
        }
    }

    /// The fields the core does not check: the time limit against the server's ceiling, the
    /// start count, the warm start's shape, and `substeps` whatever the method.
    fn check_options(&self, time_limit_ceiling: Duration, errors: &mut Vec<FieldProblem>) {
        let ceiling_ms = time_limit_ceiling.as_millis();
        if self.solver.time_limit_ms == 0 || u128::from(self.solver.time_limit_ms) > ceiling_ms {
            errors.push(FieldProblem {
                field: "solver.time_limit_ms".into(),
                message: format!("must be between 1 and {ceiling_ms} (the server's ceiling)"),
            });
        }
        if let Some(n) = self.solver.starts
            && !(1..=MAX_STARTS as u64).contains(&n)
        {
            errors.push(FieldProblem {
                field: "solver.starts".into(),
                message: format!("must be between 1 and {MAX_STARTS}"),
            });
        }
        if let Some(g) = &self.solver.initial_guess {
            let steps = usize::try_from(self.steps).unwrap_or(usize::MAX);
            check_initial_guess(g, steps, "solver.initial_guess", errors);
        }
        if let Some(period) = self.output.sample_period {
            let bound = reference::sample_bound(
                usize::try_from(self.steps).unwrap_or(usize::MAX),
                self.sampling_period.max,
                period,
            );
            if !(period.is_finite() && period > 0.0 && period <= 1e4) {
                errors.push(FieldProblem {
                    field: "output.sample_period".into(),
                    message: format!("must be greater than 0 and at most 10000 s, got {period}"),
                });
            } else if bound > reference::MAX_REFERENCE_SAMPLES as f64 {
                errors.push(FieldProblem {
                    field: "output.sample_period".into(),
                    message: format!(
                        "gives up to {bound} reference samples (steps × sampling_period.max / \
                         sample_period + 2), more than {}: raise output.sample_period, or lower \
                         steps or sampling_period.max",
                        reference::MAX_REFERENCE_SAMPLES
                    ),
                });
            }
        }
        // The core checks substeps for rk4; the contract's range holds for either method.
        let substeps = self.discretization.substeps;
        if self.discretization.method != DiscretizationMethod::Rk4
            && !(1..=MAX_SUBSTEPS as u64).contains(&substeps)
        {
            errors.push(FieldProblem {
                field: "discretization.substeps".into(),
                message: format!("must be between 1 and {MAX_SUBSTEPS}, got {substeps}"),
            });
        }
    }

    /// How to start: the requested count and the warm start, if any.
    fn strategy(&self, problem: &problem::Problem) -> Strategy {
        let warm = self.solver.initial_guess.as_ref().map(|g| {
            let states: Option<Vec<[f64; 5]>> = g.trajectory.as_ref().map(|t| {
                t.iter()
                    .map(|s| [s.x, s.y, s.heading, s.v_r, s.v_l])
                    .collect()
            });
            crate::guess::warm(problem, &g.u, &g.ts, states.as_deref())
        });
        Strategy {
            starts: self.solver.starts.map_or(0, |n| n as usize),
            warm,
            polish_rounds: None,
            quick_failure: false,
        }
    }
}

impl From<Bounds> for problem::Interval {
    fn from(b: Bounds) -> Self {
        Self {
            min: b.min,
            max: b.max,
        }
    }
}

impl From<KineticEnergy> for problem::KineticEnergy {
    fn from(k: KineticEnergy) -> Self {
        match k {
            KineticEnergy::Body => Self::Body,
            KineticEnergy::Wheels => Self::Wheels,
        }
    }
}

impl From<Robot> for RobotParams {
    fn from(r: Robot) -> Self {
        Self {
            wheel_radius: r.wheel_radius,
            half_width: r.half_width,
            mass_offset: r.mass_offset,
            body_mass: r.body_mass,
            wheel_mass: r.wheel_mass,
            body_inertia: r.body_inertia,
            wheel_inertia: r.wheel_inertia,
            motor_inertia: r.motor_inertia,
        }
    }
}

impl From<Obstacle> for problem::Obstacle {
    fn from(o: Obstacle) -> Self {
        Self {
            x: o.x,
            y: o.y,
            radius: o.radius,
        }
    }
}

impl From<Discretization> for model::Discretization {
    fn from(d: Discretization) -> Self {
        match d.method {
            DiscretizationMethod::Exact => Self::Exact,
            DiscretizationMethod::Taylor2 => Self::Taylor2,
            DiscretizationMethod::Rk4 => Self::Rk4 {
                substeps: usize::try_from(d.substeps).unwrap_or(usize::MAX),
            },
        }
    }
}

/// Lengths and values of a warm start or a plan to draw; fields are named under `prefix`.
pub fn check_initial_guess(
    g: &InitialGuess,
    steps: usize,
    prefix: &str,
    errors: &mut Vec<FieldProblem>,
) {
    let mut fail = |field: &str, message: String| {
        errors.push(FieldProblem {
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

/// The path in the request JSON of a field of the problem specification.
pub fn json_path(field: Field) -> String {
    let pose = |p: PoseField| match p {
        PoseField::X => "x",
        PoseField::Y => "y",
        PoseField::Heading => "heading",
    };
    let end = |e: End| match e {
        End::Min => "min",
        End::Max => "max",
    };
    match field {
        Field::Start(p) => format!("start.{}", pose(p)),
        Field::StartWheelSpeed(Wheel::Right) => "start.v_r".into(),
        Field::StartWheelSpeed(Wheel::Left) => "start.v_l".into(),
        Field::Goal(p) => format!("goal.{}", pose(p)),
        Field::EnergyWeight => "weights.energy".into(),
        Field::TimeWeight => "weights.time".into(),
        Field::Steps => "steps".into(),
        Field::Interval(i, e) => {
            let name = match i {
                IntervalField::SamplingPeriod => "sampling_period",
                IntervalField::Torque => "torque",
                IntervalField::WheelAcceleration => "wheel_acceleration",
                IntervalField::WheelSpeed => "wheel_speed",
            };
            format!("{name}.{}", end(e))
        }
        Field::TolPosition => "tolerances.position".into(),
        Field::TolHeading => "tolerances.heading".into(),
        Field::TolVelocity => "tolerances.velocity".into(),
        Field::GainTorque => "energy_gains.torque".into(),
        Field::GainKinetic => "energy_gains.kinetic".into(),
        Field::Robot(r) => format!("robot.{}", robot_field(r)),
        Field::Obstacles => "obstacles".into(),
        Field::Obstacle(i, o) => {
            let name = match o {
                ObstacleField::X => "x",
                ObstacleField::Y => "y",
                ObstacleField::Radius => "radius",
            };
            format!("obstacles[{i}].{name}")
        }
        Field::MovingObstacles => "moving_obstacles".into(),
        Field::MovingObstacle(i, f) => match f {
            MovingField::Radius => format!("moving_obstacles[{i}].radius"),
            MovingField::Path => format!("moving_obstacles[{i}].trajectory"),
            MovingField::T(j) => format!("moving_obstacles[{i}].trajectory[{j}].t"),
            MovingField::X(j) => format!("moving_obstacles[{i}].trajectory[{j}].x"),
            MovingField::Y(j) => format!("moving_obstacles[{i}].trajectory[{j}].y"),
        },
        Field::StartTime => "start.t".into(),
        Field::ArriveAfter => "arrive_after".into(),
        Field::Clearance => "clearance".into(),
        Field::Substeps => "discretization.substeps".into(),
    }
}

/// The request's name of a robot parameter.
fn robot_field(r: RobotField) -> &'static str {
    match r {
        RobotField::WheelRadius => "wheel_radius",
        RobotField::HalfWidth => "half_width",
        RobotField::MassOffset => "mass_offset",
        RobotField::BodyMass => "body_mass",
        RobotField::WheelMass => "wheel_mass",
        RobotField::BodyInertia => "body_inertia",
        RobotField::WheelInertia => "wheel_inertia",
        RobotField::MotorInertia => "motor_inertia",
    }
}

/// The path in the request JSON of a solver setting.
pub fn settings_path(field: SettingsField) -> &'static str {
    match field {
        SettingsField::MaxIterations => "solver.max_iterations",
        SettingsField::Tolerance => "solver.tolerance",
        SettingsField::TimeLimit => "solver.time_limit_ms",
    }
}

impl From<problem::FieldError> for FieldProblem {
    fn from(e: problem::FieldError) -> Self {
        Self {
            field: json_path(e.field),
            message: e.message,
        }
    }
}
