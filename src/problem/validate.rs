//! Validation of a [`ProblemSpec`]: every field checked, every error reported at once, each
//! naming its field.
use super::field::{
    End, Field, FieldError, IntervalField, MovingField, ObstacleField, PoseField, Wheel,
};
use super::spec::{
    Interval, MAX_HEADING, MAX_MAGNITUDE, MAX_MOVING_OBSTACLES, MAX_OBSTACLE_STEPS, MAX_OBSTACLES,
    MAX_PATH_POINTS, MAX_STEPS, MovingObstacle, ProblemSpec,
};
use crate::model::{Discretization, MAX_SUBSTEPS};

/// A specification that cannot be solved as given.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("invalid problem: {}", .errors.iter().map(|e| format!("{}: {}", e.field, e.message)).collect::<Vec<_>>().join("; "))]
pub struct ProblemError {
    /// Every invalid field found.
    pub errors: Vec<FieldError>,
}

/// Collects field errors during validation.
#[derive(Default)]
struct Checker {
    errors: Vec<FieldError>,
}

impl Checker {
    fn fail(&mut self, field: Field, message: impl Into<String>) {
        self.errors.push(FieldError {
            field,
            message: message.into(),
        });
    }

    /// Finite and within [lo, hi].
    fn range(&mut self, field: Field, v: f64, lo: f64, hi: f64) -> bool {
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
    fn positive(&mut self, field: Field, v: f64, hi: f64) -> bool {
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

    fn finish(self) -> Result<(), ProblemError> {
        if self.errors.is_empty() {
            Ok(())
        } else {
            Err(ProblemError {
                errors: self.errors,
            })
        }
    }
}

fn interval(c: &mut Checker, name: IntervalField, iv: Interval, must_hold_zero: bool) -> bool {
    let m = MAX_MAGNITUDE;
    let (min, max) = (
        Field::Interval(name, End::Min),
        Field::Interval(name, End::Max),
    );
    let a = c.range(min, iv.min, -m, m);
    let b = c.range(max, iv.max, -m, m);
    if !(a && b) {
        return false;
    }
    if iv.min >= iv.max {
        c.fail(min, format!("must be less than the upper end ({})", iv.max));
        return false;
    }
    if must_hold_zero && (iv.min > 0.0 || iv.max < 0.0) {
        c.fail(
            min,
            "the interval must contain 0 (the robot starts and ends at rest)",
        );
        return false;
    }
    true
}

/// The moving obstacles, their paths and the start time.
fn moving(c: &mut Checker, spec: &ProblemSpec) {
    let m = MAX_MAGNITUDE;
    c.range(Field::StartTime, spec.start_time, -m, m);
    if let Some(t) = spec.arrive_after {
        c.range(Field::ArriveAfter, t, -m, m);
    }
    let count = spec.moving_obstacles.len();
    let all = (spec.obstacles.len() + count).saturating_mul(spec.steps);
    if count > MAX_MOVING_OBSTACLES {
        c.fail(
            Field::MovingObstacles,
            format!("at most {MAX_MOVING_OBSTACLES} moving obstacles, got {count}"),
        );
    } else if count > 0 && all > MAX_OBSTACLE_STEPS {
        c.fail(
            Field::MovingObstacles,
            format!(
                "(obstacles + moving obstacles) × steps must be at most {MAX_OBSTACLE_STEPS}, \
                 got ({} + {count}) × {}",
                spec.obstacles.len(),
                spec.steps
            ),
        );
    }
    for (i, o) in spec
        .moving_obstacles
        .iter()
        .enumerate()
        .take(MAX_MOVING_OBSTACLES)
    {
        path(c, i, o);
    }
}

/// Most errors reported for one moving obstacle's path.
const MAX_PATH_ERRORS: usize = 8;

/// One moving obstacle: its radius, and a path of finite points at strictly increasing times.
fn path(c: &mut Checker, i: usize, o: &MovingObstacle) {
    let m = MAX_MAGNITUDE;
    let field = |f| Field::MovingObstacle(i, f);
    c.positive(field(MovingField::Radius), o.radius, m);
    if o.path.is_empty() || o.path.len() > MAX_PATH_POINTS {
        c.fail(
            field(MovingField::Path),
            format!(
                "must have between 1 and {MAX_PATH_POINTS} points, got {}",
                o.path.len()
            ),
        );
        return;
    }
    let mut last = f64::NEG_INFINITY;
    let before = c.errors.len();
    for (j, w) in o.path.iter().enumerate() {
        if c.errors.len() >= before + MAX_PATH_ERRORS {
            // A path of thousands of bad points is named by its first few.
            break;
        }
        let t_ok = c.range(field(MovingField::T(j)), w.t, -m, m);
        c.range(field(MovingField::X(j)), w.x, -m, m);
        c.range(field(MovingField::Y(j)), w.y, -m, m);
        if t_ok && w.t <= last {
            c.fail(
                field(MovingField::T(j)),
                format!("times must increase along the path: {} follows {last}", w.t),
            );
        }
        if t_ok {
            last = last.max(w.t);
        }
    }
}

/// Checks every field of `spec`, reporting every invalid one.
pub(super) fn validate(spec: &ProblemSpec) -> Result<(), ProblemError> {
    let mut c = Checker::default();
    let m = MAX_MAGNITUDE;
    let start = Field::Start as fn(PoseField) -> Field;
    for (field, pose) in [(start, &spec.start), (Field::Goal, &spec.goal)] {
        c.range(field(PoseField::X), pose.x, -m, m);
        c.range(field(PoseField::Y), pose.y, -m, m);
        c.range(
            field(PoseField::Heading),
            pose.heading,
            -MAX_HEADING,
            MAX_HEADING,
        );
    }
    let wheels = [Wheel::Right, Wheel::Left];
    for (wheel, v) in wheels.into_iter().zip(spec.start_wheel_speeds) {
        c.range(Field::StartWheelSpeed(wheel), v, -m, m);
    }
    c.range(Field::EnergyWeight, spec.energy_weight, 0.0, m);
    c.range(Field::TimeWeight, spec.time_weight, 0.0, m);
    if spec.steps == 0 || spec.steps > MAX_STEPS {
        c.fail(
            Field::Steps,
            format!("must be between 1 and {MAX_STEPS}, got {}", spec.steps),
        );
    }
    let ts = spec.sampling_period;
    let period = |e| Field::Interval(IntervalField::SamplingPeriod, e);
    let ok_min = c.positive(period(End::Min), ts.min, 1e4);
    let ok_max = c.positive(period(End::Max), ts.max, 1e4);
    if ok_min && ok_max && ts.min > ts.max {
        c.fail(
            period(End::Min),
            format!("must not exceed the upper end ({})", ts.max),
        );
    }
    interval(&mut c, IntervalField::Torque, spec.torque, false);
    c.positive(Field::TolPosition, spec.tol_position, m);
    c.positive(Field::TolHeading, spec.tol_heading, m);
    c.positive(Field::TolVelocity, spec.tol_velocity, m);
    c.range(Field::GainTorque, spec.gain_torque, 0.0, m);
    c.range(Field::GainKinetic, spec.gain_kinetic, 0.0, m);
    for (field, message) in spec.robot.problems() {
        c.fail(Field::Robot(field), message);
    }
    if let Some(a) = spec.wheel_acceleration {
        interval(&mut c, IntervalField::WheelAcceleration, a, true);
    }
    if let Some(v) = spec.wheel_speed
        && interval(&mut c, IntervalField::WheelSpeed, v, true)
    {
        for (wheel, s) in wheels.into_iter().zip(spec.start_wheel_speeds) {
            if s < v.min || s > v.max {
                c.fail(
                    Field::StartWheelSpeed(wheel),
                    format!(
                        "must lie within the wheel-speed bounds [{}, {}]",
                        v.min, v.max
                    ),
                );
            }
        }
    }
    if spec.obstacles.len() > MAX_OBSTACLES {
        c.fail(
            Field::Obstacles,
            format!(
                "at most {MAX_OBSTACLES} obstacles, got {}",
                spec.obstacles.len()
            ),
        );
    } else if spec.obstacles.len().saturating_mul(spec.steps) > MAX_OBSTACLE_STEPS {
        c.fail(
            Field::Obstacles,
            format!(
                "obstacles × steps must be at most {MAX_OBSTACLE_STEPS}, got {} × {}",
                spec.obstacles.len(),
                spec.steps
            ),
        );
    }
    moving(&mut c, spec);
    for (i, o) in spec.obstacles.iter().enumerate().take(MAX_OBSTACLES) {
        c.range(Field::Obstacle(i, ObstacleField::X), o.x, -m, m);
        c.range(Field::Obstacle(i, ObstacleField::Y), o.y, -m, m);
        c.positive(Field::Obstacle(i, ObstacleField::Radius), o.radius, m);
    }
    c.range(Field::Clearance, spec.clearance, 0.0, m);
    if let Discretization::Rk4 { substeps } = spec.discretization
        && !(1..=MAX_SUBSTEPS).contains(&substeps)
    {
        c.fail(
            Field::Substeps,
            format!("must be between 1 and {MAX_SUBSTEPS}, got {substeps}"),
        );
    }
    c.finish()
}
