//! A plan as a fixed-rate reference for a controller: the continuous motion under the plan's
//! piecewise-constant wheel accelerations, sampled at every multiple of a period from 0 to t_f
//! and at t_f. The heading, wheel angles and speeds are in closed form; the position is
//! integrated from the start of each step by Gauss–Legendre panels that turn the robot by at
//! most [`FIDELITY_PART_TURN`] each, as the fidelity check does.
use crate::model::State;
use crate::plan::Plan;
use crate::problem::Problem;
use crate::simulate::FIDELITY_PART_TURN;

/// Most samples one reference may have.
pub const MAX_REFERENCE_SAMPLES: usize = 50_000;

/// Most Gauss–Legendre panels one reference integrates (about 20 ms of work): past them each gap
/// between samples takes one panel, so that an absurd plan spinning the robot thousands of times
/// cannot make a reference cost seconds. A plausible plan needs a few thousand.
pub const MAX_REFERENCE_PANELS: usize = 1_000_000;

/// One sample of a reference.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReferenceSample {
    /// Time (s), on the clock of the problem's start time.
    pub t: f64,
    /// (x, y, φ, θ_R, θ_L, v_R, v_L) of the continuous motion at `t`.
    pub state: State,
    /// The wheel accelerations (u_R, u_L) in force at `t` (rad/s²): the step's that `t` begins
    /// or lies in; at t_f, the last step's.
    pub u: [f64; 2],
    /// The torques (τ_R, τ_L) = M u + V(ν) ν at `t` (N m).
    pub torque: [f64; 2],
}

impl ReferenceSample {
    /// The sample of `state` at `t` under `u`, with the torques these take there.
    fn at(problem: &Problem, t: f64, state: State, u: [f64; 2]) -> Self {
        Self {
            t,
            state,
            u,
            torque: problem.robot().torque(state[5], state[6], u[0], u[1]),
        }
    }
}

/// The most samples a reference at `period` of a plan of `steps` steps of at most `period_max`
/// each can have: one per multiple of the period up to N · T_max, and t_f.
pub fn sample_bound(steps: usize, period_max: f64, period: f64) -> f64 {
    (steps as f64 * period_max / period).floor() + 2.0
}

/// The reference of `plan` at `period` (see the module header); empty for a plan without steps.
pub fn reference(problem: &Problem, plan: &Plan, period: f64) -> Vec<ReferenceSample> {
    let robot = problem.robot();
    let Some(first) = plan.trajectory.first() else {
        return Vec::new();
    };
    let mut out = Vec::new();
    // Samples are timed on the clock of the problem's start time.
    let clock = problem.spec().start_time;
    let mut budget = MAX_REFERENCE_PANELS;
    let mut x = first.state;
    let mut t0 = 0.0;
    let mut i = 0usize;
    for (&u, &h) in plan.u.iter().zip(&plan.ts) {
        let t1 = t0 + h;
        // From sample to sample within the step: closed form from the step's start for all but
        // the position, which is integrated over each gap between them.
        let start = x;
        let mut from = (0.0, x);
        let mut upto = |dt: f64, from: &mut (f64, State)| {
            let mut s = robot.evolve(&start, u, dt);
            let part = at(problem, &from.1, u, dt - from.0, &mut budget);
            (s[0], s[1]) = (part[0], part[1]);
            *from = (dt, s);
            s
        };
        // One place is kept for t_f.
        while out.len() + 1 < MAX_REFERENCE_SAMPLES {
            let t = i as f64 * period;
            if t >= t1 {
                break;
            }
            let s = upto((t - t0).clamp(0.0, h), &mut from);
            out.push(ReferenceSample::at(problem, clock + t, s, u));
            i += 1;
        }
        x = upto(h, &mut from);
        t0 = t1;
    }
    // t_f itself, unless a multiple of the period fell on it to rounding.
    let last_u = plan.u.last().copied().unwrap_or([0.0; 2]);
    let on_it = out
        .last()
        .is_some_and(|s| (clock + t0 - s.t).abs() <= 1e-12 * (clock + t0).abs().max(1.0));
    if !on_it {
        out.push(ReferenceSample::at(problem, clock + t0, x, last_u));
    }
    out
}

/// The state `dt` after `x` under constant `u` on the continuous motion, by panels that turn
/// the robot by at most [`FIDELITY_PART_TURN`], as far as `budget` (panels left) allows.
fn at(problem: &Problem, x: &State, u: [f64; 2], dt: f64, budget: &mut usize) -> State {
    let robot = problem.robot();
    let rate = |t: f64| robot.heading_rate(x[5] + u[0] * t, x[6] + u[1] * t).abs();
    let turn = rate(0.0).max(rate(dt)) * dt;
    let panels = (turn / FIDELITY_PART_TURN).ceil();
    let panels = if panels.is_finite() && panels >= 1.0 && panels <= *budget as f64 {
        panels as usize
    } else {
        1
    };
    *budget = budget.saturating_sub(panels);
    robot.integrate_exact(x, u, dt, panels)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::problem::{Interval, ProblemSpec, example1};
    use crate::solver::Status;

    #[test]
    fn an_absurd_spin_is_sampled_in_full() {
        let spec = ProblemSpec {
            steps: 2000,
            sampling_period: Interval {
                min: 0.01,
                max: 0.05,
            },
            ..example1()
        };
        let problem = Problem::new(spec).unwrap();
        // Opposite wheel accelerations of 1e4 rad/s²: the robot spins ever faster in place (the
        // panel budget is what keeps this quick).
        let plan = crate::plan::simulated(
            &problem,
            vec![[1e4, -1e4]; 2000],
            vec![0.05; 2000],
            Status::TimeLimit,
        );
        let samples = reference(&problem, &plan, 0.0021);
        assert_eq!(samples.len(), (100.0f64 / 0.0021).ceil() as usize + 1);
        assert!(
            samples
                .iter()
                .all(|s| s.state.iter().all(|v| v.is_finite()))
        );
        // In place: the position stays at the start however the heading turns.
        let last = samples.last().unwrap();
        assert!((last.state[0] - 7.0).hypot(last.state[1] - 1.0) < 1e-6);
        assert!((last.state[2] - plan.trajectory.last().unwrap().state[2]).abs() < 1e-3);
    }
}
