//! Validation of a [`ProblemSpec`]: every field checked, every error reported at once, each
//! naming its field.
use super::spec::{
    Interval, MAX_HEADING, MAX_MAGNITUDE, MAX_OBSTACLE_STEPS, MAX_OBSTACLES, MAX_STEPS, ProblemSpec,
};
use crate::model::{Discretization, MAX_SUBSTEPS};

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

/// Checks every field of `spec`, reporting every invalid one.
pub(super) fn validate(spec: &ProblemSpec) -> Result<(), ProblemError> {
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
    c.finish()
}
