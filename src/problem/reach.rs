//! How far the robot can get in the horizon: a proven bound, for answering an out-of-reach goal
//! before solving, and a straight-line estimate, for telling a user what to change.
//!
//! The bound rests on the sum of the wheel speeds s = v_R + v_L (the forward speed is v = r s / 2).
//! Adding the two rows of τ = M u + V ν gives τ_R + τ_L = m_s ṡ − c r δ² / (2b), with
//! m_s = M₁₁ + M₁₂ and δ = v_R − v_L: turning can only speed s up when c ≥ 0 (the centre of mass
//! ahead of the axle) and only slow it down when c ≤ 0. So for c ≥ 0 s falls at most at the rate
//! D = −2 τ_min / m_s, and for c ≤ 0 it rises at most at I = 2 τ_max / m_s (wheel acceleration
//! bounds cap both). Under constant u a period changes s linearly, and the torque is taken at the
//! start of the period, so the rates hold step by step: from the start speed forward in time and
//! from the goal's rest backward, |s(t)| ≤ F(t), a piecewise-linear envelope. Every discretization
//! but the Taylor step moves the robot at most ∫ |v| dt (up to the rule's sampling of v within a
//! period), which bounds the distance covered in N · T_max.
use super::Problem;
use crate::model::Discretization;

/// Intervals of the envelope's integration: its error bound shrinks with their number.
const PIECES: usize = 2048;

/// What the robot can cover against how far the goal is (m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reach {
    /// Straight-line distance from the start to the goal (m).
    pub distance: f64,
    /// The most any plan can cover in N · T_max under the bounds, proven (m); `None` where no
    /// finite bound follows (the Taylor step, or neither rate bounded).
    pub bound: Option<f64>,
    /// Driving straight at full torque and then braking to rest at full torque, the distance
    /// covered in N · T_max (m): an estimate of what a plan can reach, not a bound.
    pub straight: f64,
    /// N.
    pub steps: usize,
    /// T_max (s).
    pub period_max: f64,
    /// The torque bounds (N m).
    pub torque: (f64, f64),
}

impl Reach {
    /// Whether the proven bound puts every goal position within `tol_position` of the goal (in
    /// x and in y) out of reach.
    pub fn rules_out(&self, tol_position: f64) -> bool {
        self.bound
            .is_some_and(|b| b < self.distance - tol_position * 2f64.sqrt())
    }
}

impl Problem {
    /// The reach of this problem's robot in its horizon.
    pub fn reach(&self) -> Reach {
        let s = &self.spec;
        let distance = (s.goal.x - s.start.x).hypot(s.goal.y - s.start.y);
        Reach {
            distance,
            bound: self.reach_bound(),
            straight: self.straight_reach(),
            steps: s.steps,
            period_max: s.sampling_period.max,
            torque: (s.torque.min, s.torque.max),
        }
    }

    /// m_s = M₁₁ + M₁₂: the inertia the sum of the wheel speeds sees.
    fn sum_inertia(&self) -> f64 {
        self.robot.M[(0, 0)] + self.robot.M[(0, 1)]
    }

    /// The rates (rise, fall) at which s = v_R + v_L can change (rad/s²), +∞ where unbounded.
    fn sum_rates(&self) -> (f64, f64) {
        let s = &self.spec;
        let ms = self.sum_inertia();
        let (amin, amax) = s
            .wheel_acceleration
            .map_or((f64::NEG_INFINITY, f64::INFINITY), |a| (a.min, a.max));
        let c = self.robot.c;
        let rise = if c <= 0.0 {
            (2.0 * s.torque.max / ms).min(2.0 * amax)
        } else {
            2.0 * amax
        };
        let fall = if c >= 0.0 {
            (-2.0 * s.torque.min / ms).min(-2.0 * amin)
        } else {
            -2.0 * amin
        };
        (rise, fall)
    }

    /// The proven bound of [`Reach::bound`].
    fn reach_bound(&self) -> Option<f64> {
        self.reach_within(self.spec.steps as f64 * self.spec.sampling_period.max)
    }

    /// The most any plan that ends at rest by time `horizon` can cover (m), proven; `None`
    /// where no finite bound follows. It grows with `horizon`: a later end only loosens it.
    pub fn reach_within(&self, horizon: f64) -> Option<f64> {
        let s = &self.spec;
        let rule_width = match s.discretization {
            Discretization::Taylor2 => return None,
            Discretization::Exact => s.sampling_period.max,
            Discretization::Rk4 { substeps } => s.sampling_period.max / substeps.max(1) as f64,
        };
        let (rise, fall) = self.sum_rates();
        let finite: Vec<f64> = [rise, fall].into_iter().filter(|v| v.is_finite()).collect();
        if finite.is_empty() || rise < 0.0 || fall < 0.0 {
            return None;
        }
        let lipschitz = finite.iter().copied().fold(0.0, f64::max);
        let horizon = horizon.max(0.0);
        let r = self.robot.r();
        let s0 = s.start_wheel_speeds[0] + s.start_wheel_speeds[1];
        let s_end = 2.0 * s.tol_velocity / r;
        let (smin, smax) = s
            .wheel_speed
            .map_or((f64::NEG_INFINITY, f64::INFINITY), |w| {
                (2.0 * w.min, 2.0 * w.max)
            });
        // |s(t)| ≤ F(t) = max(U(t), −L(t), 0).
        // A ramp from v at `rate` over `dt`; an unbounded rate constrains nothing.
        let ramp = |v: f64, rate: f64, dt: f64| {
            if rate.is_finite() {
                v + rate * dt
            } else {
                f64::INFINITY
            }
        };
        let envelope = |t: f64| {
            let up = ramp(s0, rise, t)
                .min(ramp(s_end, fall, horizon - t))
                .min(smax);
            let low = (-ramp(-s0, fall, t))
                .max(-ramp(s_end, rise, horizon - t))
                .max(smin);
            up.max(-low).max(0.0)
        };
        // A Lipschitz function's integral over [a, b] is at most the trapezoid plus L w² / 4,
        // and a rule sampling v within periods of width h adds at most L h / 2 per unit time.
        let w = horizon / PIECES as f64;
        let mut integral = 0.0;
        let mut left = envelope(0.0);
        for i in 1..=PIECES {
            let right = envelope(i as f64 * w);
            integral += w * (left + right) / 2.0 + lipschitz * w * w / 4.0;
            left = right;
        }
        integral += lipschitz * rule_width * horizon / 2.0;
        let bound = r / 2.0 * integral;
        bound.is_finite().then_some(bound)
    }

    /// The estimate of [`Reach::straight`]: the robot's forward speed rises at full torque and then
    /// falls to rest at full braking torque (trapezoidal where the wheel speeds are bounded).
    fn straight_reach(&self) -> f64 {
        let s = &self.spec;
        let ms = self.sum_inertia();
        let horizon = s.steps as f64 * s.sampling_period.max;
        let (amin, amax) = s
            .wheel_acceleration
            .map_or((f64::NEG_INFINITY, f64::INFINITY), |a| (a.min, a.max));
        let up = (2.0 * s.torque.max / ms).min(2.0 * amax);
        let down = (-2.0 * s.torque.min / ms).min(-2.0 * amin);
        // Backwards the roles of the bounds swap; the better direction counts.
        let one_way = |a: f64, d: f64, cap: f64| {
            if a <= 0.0 || d <= 0.0 {
                return 0.0;
            }
            let peak = a * d * horizon / (a + d);
            let sum = if peak <= cap {
                peak * horizon / 2.0
            } else {
                cap * (horizon - cap / a - cap / d) + cap * (cap / a + cap / d) / 2.0
            };
            self.robot.r() / 2.0 * sum
        };
        let (fwd_cap, back_cap) = s.wheel_speed.map_or((f64::INFINITY, f64::INFINITY), |w| {
            (2.0 * w.max.max(0.0), -2.0 * w.min.min(0.0))
        });
        one_way(up, down, fwd_cap).max(one_way(down, up, back_cap))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::problem::ProblemSpec;

    /// The length of the path of `problem`'s default plan, by its samples.
    fn path_length(problem: &Problem) -> Option<f64> {
        let settings = crate::solver::Settings::default();
        let plan =
            crate::search::solve(problem, &settings, &crate::search::Strategy::default()).ok()?;
        (plan.status == crate::solver::Status::Optimal).then(|| {
            plan.trajectory
                .windows(2)
                .map(|w| (w[1].state[0] - w[0].state[0]).hypot(w[1].state[1] - w[0].state[1]))
                .sum()
        })
    }

    #[test]
    fn plans_that_reach_far_goals_stay_within_the_reach_bound() {
        // Pure time, goals straight ahead up to near the straight-line estimate, and one off
        // to the side: the plans drive about as far as the robot can.
        for (x, y, mass_offset) in [(300.0, 0.0, 0.3), (600.0, 0.0, 0.3), (400.0, 200.0, 0.6)] {
            let mut spec = ProblemSpec {
                goal: crate::problem::Pose { x, y, heading: 0.0 },
                start: crate::problem::Pose::default(),
                energy_weight: 0.0,
                ..ProblemSpec::default()
            };
            spec.robot.mass_offset = mass_offset;
            let problem = Problem::new(spec).unwrap();
            let reach = problem.reach();
            let bound = reach.bound.unwrap();
            let length = path_length(&problem).expect("solved");
            println!(
                "path {length:.1} m, bound {bound:.1} m, straight {:.1} m",
                reach.straight
            );
            assert!(
                length <= bound,
                "path {length} m beyond the bound {bound} m"
            );
            // Not vacuous: within a small factor of driving straight.
            assert!(
                bound < 4.0 * reach.straight,
                "{bound} vs {}",
                reach.straight
            );
        }
    }

    #[test]
    fn the_taylor_step_has_no_reach_bound() {
        let spec = ProblemSpec {
            discretization: Discretization::Taylor2,
            ..ProblemSpec::default()
        };
        assert!(Problem::new(spec).unwrap().reach().bound.is_none());
    }
}
