//! What a request asks for, before validation: poses, weights, bounds, tolerances, the robot,
//! obstacles and the discretization, with the defaults of the paper's setting, and the limits
//! every problem must keep.
use crate::model::{Discretization, RobotParams};

/// Largest horizon N accepted.
pub const MAX_STEPS: usize = 2000;

/// The least duration a long horizon's shortest periods may force (s): past 1000 steps the
/// default shortest period shrinks below 0.01 s to keep N · T_min at this.
pub const LEAST_HORIZON_DURATION: f64 = 10.0;

/// The default shortest sampling period of a horizon of `steps`: the paper's 0.01 s, or
/// [`LEAST_HORIZON_DURATION`] / `steps` where that is shorter.
pub fn default_least_period(steps: usize) -> f64 {
    ProblemSpec::default()
        .sampling_period
        .min
        .min(LEAST_HORIZON_DURATION / steps.max(1) as f64)
}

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
pub const CHECKS_PER_STEP: usize = crate::model::CHECKS_PER_PERIOD;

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

/// Most moving obstacles in one problem (they count with the fixed ones against
/// [`MAX_OBSTACLE_STEPS`]).
pub const MAX_MOVING_OBSTACLES: usize = 32;

/// Most points of one moving obstacle's path: a plan of [`MAX_STEPS`] has one more sample.
pub const MAX_PATH_POINTS: usize = MAX_STEPS + 1;

/// A point of a moving obstacle's path: where its centre is at time `t`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Waypoint {
    /// Time (s), on the clock of the problem's [`ProblemSpec::start_time`].
    pub t: f64,
    /// Centre x (m).
    pub x: f64,
    /// Centre y (m).
    pub y: f64,
}

/// A circular obstacle whose centre moves along a piecewise-linear path in time: at its first
/// point before the first time, at its last after the last (as a robot that has arrived).
#[derive(Debug, Clone, PartialEq)]
pub struct MovingObstacle {
    /// Radius (m), > 0.
    pub radius: f64,
    /// The path, at strictly increasing times; at least one point.
    pub path: Vec<Waypoint>,
}

impl MovingObstacle {
    /// The same obstacle with every time of its path `dt` later.
    pub fn delayed(&self, dt: f64) -> Self {
        Self {
            radius: self.radius,
            path: self
                .path
                .iter()
                .map(|w| Waypoint { t: w.t + dt, ..*w })
                .collect(),
        }
    }

    /// The centre and its velocity at time `t` (the velocity of the segment `t` lies on; zero
    /// before the first point and after the last).
    pub fn at(&self, t: f64) -> ([f64; 2], [f64; 2]) {
        self.at_from(t, &mut 0)
    }

    /// [`MovingObstacle::at`], searching from `hint` (the index of the first point later than
    /// the time asked before, which it is updated to) outwards in growing steps: times asked in
    /// increasing order find their segment in a step or two, and a jump costs its logarithm.
    #[inline(always)]
    pub fn at_from(&self, t: f64, hint: &mut usize) -> ([f64; 2], [f64; 2]) {
        let p = &self.path;
        if p.is_empty() {
            return ([0.0; 2], [0.0; 2]);
        }
        let i = first_after(p, t, (*hint).min(p.len()));
        *hint = i;
        self.located(i, t, |i| Self::velocity(p[i - 1], p[i]))
    }

    /// The velocity along the segment from `a` to `b`.
    #[inline(always)]
    pub(crate) fn velocity(a: Waypoint, b: Waypoint) -> [f64; 2] {
        [(b.x - a.x) / (b.t - a.t), (b.y - a.y) / (b.t - a.t)]
    }

    /// The centre and velocity at time `t`, `i` the index of the first point later than `t`
    /// (the path not empty) and `velocity(i)` that of the segment ending at point i.
    #[inline(always)]
    pub(crate) fn located(
        &self,
        i: usize,
        t: f64,
        velocity: impl FnOnce(usize) -> [f64; 2],
    ) -> ([f64; 2], [f64; 2]) {
        let p = &self.path;
        if i == 0 || i == p.len() {
            let held = p[i.saturating_sub(1)];
            return ([held.x, held.y], [0.0; 2]);
        }
        let (a, v) = (p[i - 1], velocity(i));
        let dt = t - a.t;
        ([v[0].mul_add(dt, a.x), v[1].mul_add(dt, a.y)], v)
    }
}

/// The index of the first point of `p` later than `t`, searched from `h` outwards in doubling
/// steps, then by bisection within the last step.
#[inline]
pub(crate) fn first_after(p: &[Waypoint], t: f64, h: usize) -> usize {
    let later = |i: usize| p[i].t > t;
    if h < p.len() && !later(h) {
        // Forward: the answer lies in (h, p.len()].
        let (mut lo, mut step) = (h, 1);
        while lo + step < p.len() && !later(lo + step) {
            lo += step;
            step *= 2;
        }
        let hi = (lo + step).min(p.len());
        lo + 1 + p[lo + 1..hi].partition_point(|w| w.t <= t)
    } else {
        // Backward: the answer lies in [0, h].
        let (mut hi, mut step) = (h, 1);
        while hi >= step && later(hi - step) {
            hi -= step;
            step *= 2;
        }
        let lo = hi.saturating_sub(step);
        lo + p[lo..hi].partition_point(|w| w.t <= t)
    }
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

/// Everything that defines one problem, before validation. Defaults are the paper's setting.
#[derive(Debug, Clone, PartialEq)]
pub struct ProblemSpec {
    /// Initial pose x(0).
    pub start: Pose,
    /// Initial wheel speeds (v_R, v_L) in rad/s. Default at rest.
    pub start_wheel_speeds: [f64; 2],
    /// Desired final pose (x_F, y_F, φ_F).
    pub goal: Pose,
    /// Accept any goal heading φ_F + 2πk and return the best (see [`crate::search`]).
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
    /// Robot parameters. Default the preset robot ([`RobotParams::default`]).
    pub robot: RobotParams,
    /// Optional bounds on each wheel acceleration u (rad/s²). Default none.
    pub wheel_acceleration: Option<Interval>,
    /// Optional bounds on each wheel speed ν (rad/s). Default none.
    pub wheel_speed: Option<Interval>,
    /// Circular obstacles to keep clear of, at every sample and between samples (see
    /// [`CHECKS_PER_STEP`]). Default none.
    pub obstacles: Vec<Obstacle>,
    /// Circles moving along paths in time, to keep clear of at every instant of the plan, at
    /// the samples and between them. Default none.
    pub moving_obstacles: Vec<MovingObstacle>,
    /// The time the plan starts at (s), on the clock of the moving obstacles' paths. Default 0.
    pub start_time: f64,
    /// The earliest time the plan may end (s), on the same clock: a fleet's robot arrives only
    /// once no robot planned before it passes its goal again. Default none.
    pub arrive_after: Option<f64>,
    /// The robot's own radius (m), added to every obstacle's. Default 0.
    pub clearance: f64,
    /// How the dynamics are discretized over a period. Default the exact step.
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
            moving_obstacles: Vec::new(),
            start_time: 0.0,
            arrive_after: None,
            clearance: 0.0,
            discretization: Discretization::Exact,
        }
    }
}
