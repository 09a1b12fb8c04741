//! The fields of a [`super::ProblemSpec`] as types, so that validation names what it rejects
//! without knowing how a request spells it: the API maps each to its path in the request JSON.
use crate::model::RobotField;
use std::fmt;

/// A coordinate of a pose.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PoseField {
    /// x (m).
    X,
    /// y (m).
    Y,
    /// Heading φ (rad).
    Heading,
}

/// A field of an obstacle.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ObstacleField {
    /// Centre x.
    X,
    /// Centre y.
    Y,
    /// Radius.
    Radius,
}

/// A field of a moving obstacle.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MovingField {
    /// Its radius.
    Radius,
    /// Its path as a whole (its length).
    Path,
    /// The time of path point `j`.
    T(usize),
    /// The x of path point `j`.
    X(usize),
    /// The y of path point `j`.
    Y(usize),
}

/// An interval-valued field of the specification.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum IntervalField {
    /// [T_min, T_max].
    SamplingPeriod,
    /// [τ_min, τ_max].
    Torque,
    /// The optional bounds on the wheel accelerations.
    WheelAcceleration,
    /// The optional bounds on the wheel speeds.
    WheelSpeed,
}

/// One end of an interval.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum End {
    /// The lower end.
    Min,
    /// The upper end.
    Max,
}

/// A wheel.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Wheel {
    /// The right wheel.
    Right,
    /// The left wheel.
    Left,
}

/// A field of a problem specification.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Field {
    /// A coordinate of the start pose.
    Start(PoseField),
    /// A start wheel speed.
    StartWheelSpeed(Wheel),
    /// A coordinate of the goal pose.
    Goal(PoseField),
    /// α.
    EnergyWeight,
    /// β.
    TimeWeight,
    /// N.
    Steps,
    /// One end of an interval.
    Interval(IntervalField, End),
    /// ε.
    TolPosition,
    /// ε_φ.
    TolHeading,
    /// ε_v.
    TolVelocity,
    /// k_τ.
    GainTorque,
    /// k_m.
    GainKinetic,
    /// A robot parameter.
    Robot(RobotField),
    /// The obstacle list as a whole (its length).
    Obstacles,
    /// A field of obstacle `i`.
    Obstacle(usize, ObstacleField),
    /// The moving obstacle list as a whole (its length).
    MovingObstacles,
    /// A field of moving obstacle `i`.
    MovingObstacle(usize, MovingField),
    /// The plan's start time.
    StartTime,
    /// The earliest end of the plan.
    ArriveAfter,
    /// The robot's own radius.
    Clearance,
    /// RK4 substeps.
    Substeps,
}

/// One invalid field and why.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FieldError {
    /// The field.
    pub field: Field,
    /// What is wrong with it.
    pub message: String,
}

/// The specification's own names, for messages outside the API.
impl fmt::Display for Field {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Field::Start(p) => write!(f, "start.{p:?}"),
            Field::StartWheelSpeed(w) => write!(f, "start_wheel_speeds.{w:?}"),
            Field::Goal(p) => write!(f, "goal.{p:?}"),
            Field::Interval(i, e) => write!(f, "{i:?}.{e:?}"),
            Field::Robot(r) => write!(f, "robot.{r:?}"),
            Field::Obstacle(i, o) => write!(f, "obstacles[{i}].{o:?}"),
            Field::MovingObstacle(i, o) => write!(f, "moving_obstacles[{i}].{o:?}"),
            other => write!(f, "{other:?}"),
        }
    }
}
