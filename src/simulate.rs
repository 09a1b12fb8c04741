//! Re-simulation of a plan: the discrete model f_D (eq. 7, or RK4) run from x(0) under the
//! controls, with torques (eq. 14), E_optimal (eq. 27), t_f (eq. 28), z(N) (eq. 25), terminal
//! errors and the constraint violation; and the fidelity check, which drives the continuous
//! dynamics under the same piecewise-constant inputs.
//!
//! Everything reported is computed from `u` and `ts` alone, so the numbers describe the plan a
//! robot would execute, not the solver's multiple-shooting iterate.
use crate::model::{Discretization, Robot, State};
use crate::problem::{CHECKS_PER_STEP, Interval, KineticEnergy, Problem};

/// One sample of the trajectory: time stamp and full state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    /// Time (s), on the clock of the problem's start time.
    pub t: f64,
    /// (x, y, φ, θ_R, θ_L, v_R, v_L).
    pub state: State,
}

/// Final-state errors x(N) − x_F, y(N) − y_F, φ(N) − φ_F and final body velocities v(N), ω(N).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TerminalError {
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

/// How far the continuous dynamics (eq. 3, integrated accurately under the same piecewise-constant
/// inputs) end from the plan's final pose, which the discrete model f_D predicts, and how far
/// their torques leave the bounds between the step starts where the plan checks them.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Fidelity {
    /// Distance between the two final positions (m).
    pub position_error: f64,
    /// |φ_continuous(t_f) − φ_plan(N)| (rad).
    pub heading_error: f64,
    /// The most either wheel's torque exceeds its bounds at any instant of the motion (N m, 0
    /// when it never does).
    pub torque_excess: f64,
}

/// The most the torques of a period of `t` from wheel speeds `v` under accelerations `u` exceed
/// `bounds`: τ = M u + V(ν) ν is quadratic in ν and ν linear in time, so each torque is a
/// parabola in time, largest at an end of the period or at its vertex.
pub fn torque_excess(robot: &Robot, v: [f64; 2], u: [f64; 2], t: f64, bounds: Interval) -> f64 {
    let at = |s: f64| robot.torque(v[0] + u[0] * s, v[1] + u[1] * s, u[0], u[1]);
    let (a, m, b) = (at(0.0), at(0.5 * t), at(t));
    let over = |x: f64| (x - bounds.max).max(bounds.min - x).max(0.0);
    let mut most = 0.0_f64;
    for i in 0..2 {
        most = most.max(over(a[i])).max(over(b[i]));
        // τ(s) = c2 s² + c1 s + a from the three samples; the vertex where it lies inside.
        let c2 = 2.0 * (a[i] - 2.0 * m[i] + b[i]) / (t * t);
        let c1 = (b[i] - a[i]) / t - c2 * t;
        if c2 != 0.0 {
            let s = -c1 / (2.0 * c2);
            if s > 0.0 && s < t {
                most = most.max(over(at(s)[i]));
            }
        }
    }
    most
}

/// Gauss–Legendre panels per part of a period (see [`FIDELITY_PART_TURN`]) in the fidelity
/// check's integration ([`crate::model::Robot::integrate_exact`]) with the Taylor and exact
/// models, at least: 1, and more where a part would otherwise turn by more than
/// [`FIDELITY_PART_TURN`]. Only the position is integrated numerically, with an error of
/// O((φ' h)⁶) of its length. With the RK4 model of n substeps, ⌈n/8⌉ (at most 4).
pub const FIDELITY_PANELS: usize = 1;

/// The most a part of a period (or a panel of one) may turn the heading (rad) in the fidelity
/// check: 0.002. A Gauss–Legendre panel's error is O((φ' h)⁶) of its
/// length, so the integration stays at roundoff (within 1e-12 m over Example 1's default guess
/// at N = 40, 400 and 2000 of a reference ten times finer; unit test) while periods that turn
/// the robot little, as the short ones of a long horizon do, take as few as one part.
pub const FIDELITY_PART_TURN: f64 = 0.002;

/// Parts, 1 to [`CHECKS_PER_STEP`], in which the fidelity check integrates a period of `t` from
/// `x` under `u`: enough that none turns the heading by more than [`FIDELITY_PART_TURN`], at most
/// ten. With obstacles, always ten: the margin is sampled at the end of each part.
fn fidelity_parts(problem: &Problem, x: &State, u: [f64; 2], t: f64) -> usize {
    if problem.has_obstacles() {
        return CHECKS_PER_STEP;
    }
    let parts = (period_turn(problem, x, u, t) / FIDELITY_PART_TURN).ceil();
    if parts.is_finite() && parts < CHECKS_PER_STEP as f64 {
        (parts as usize).max(1)
    } else {
        CHECKS_PER_STEP
    }
}

/// A bound on the turn of a period of `t` from `x` under `u`: φ' is linear in time (the wheel
/// speeds are), so its largest size is at an end of the period.
fn period_turn(problem: &Problem, x: &State, u: [f64; 2], t: f64) -> f64 {
    let robot = problem.robot();
    let rate_at = |t: f64| robot.heading_rate(x[5] + u[0] * t, x[6] + u[1] * t).abs();
    rate_at(0.0).max(rate_at(t)) * t
}

/// The largest distance the fidelity check lets the robot move between two samples of its
/// obstacle margin: 0.5 mm, so that the margin between samples is within 3e-8 m / ρ of theirs for
/// an inflated obstacle of radius ρ (the sagitta of a chord).
pub const MARGIN_STEP: f64 = 5e-4;

/// Most margin samples in one part of a period.
const MAX_MARGIN_SAMPLES: usize = 10_000;

/// Most margin samples in one plan's check (about 30 ms of work): past them, parts are sampled at
/// their ends only, so that an absurd plan cannot make the check cost seconds.
const MAX_PLAN_MARGIN_SAMPLES: usize = 200_000;

/// The smallest obstacle margin over a part of length `t` from `from` (at time `at` after the
/// start) to `to`: at its end, and where the part comes within its own length of an obstacle's
/// edge, every [`MARGIN_STEP`] of the robot's motion relative to the obstacles, as far as
/// `budget` (samples left for the plan) allows. A part that stays deep inside an inflated
/// obstacle is not sampled between its ends: its margin is negative throughout.
#[allow(clippy::too_many_arguments)]
fn part_margin(
    problem: &Problem,
    from: &State,
    u: [f64; 2],
    at: f64,
    t: f64,
    to: &State,
    budget: &mut usize,
    hints: &mut [usize],
) -> f64 {
    let robot = problem.robot();
    let at_start = problem.margin_from(from[0], from[1], at, hints);
    let at_end = problem.margin_from(to[0], to[1], at + t, hints);
    let speed = |s: &State| robot.body_velocity(s[5], s[6])[0].abs();
    let length = t * (speed(from).max(speed(to)) + problem.fastest_obstacle());
    let near = at_start.min(at_end) <= length && at_start.max(at_end) >= -length;
    let samples = (length / MARGIN_STEP).ceil();
    if !near || samples.is_nan() || samples <= 1.0 || *budget == 0 {
        return at_end;
    }
    let n = if samples < MAX_MARGIN_SAMPLES as f64 {
        samples as usize
    } else {
        MAX_MARGIN_SAMPLES
    }
    .min(*budget);
    *budget -= n;
    let mut worst = at_end;
    let mut x = *from;
    for i in 1..n {
        let mut next = robot.evolve(from, u, t * i as f64 / n as f64);
        let d = robot.integrate_exact(&x, u, t / n as f64, 1);
        (next[0], next[1]) = (d[0], d[1]);
        x = next;
        worst = worst.min(problem.margin_from(x[0], x[1], at + t * i as f64 / n as f64, hints));
    }
    worst
}

/// Most panels per part in the fidelity check: 16, a turn of 0.032 rad per part at full accuracy,
/// so that an absurd plan cannot make the check cost seconds.
const MAX_FIDELITY_PANELS: usize = 16;

/// Panels per part of a period of the accurate integration behind [`Fidelity`].
fn fidelity_panels(problem: &Problem) -> usize {
    match problem.spec().discretization {
        Discretization::Exact | Discretization::Taylor2 => FIDELITY_PANELS,
        Discretization::Rk4 { substeps } => FIDELITY_PANELS.max(substeps.div_ceil(8)),
    }
}

/// The fidelity of controls `u`, `ts` from `x0` against the discrete final state `planned`, and
/// the smallest obstacle margin (distance from the robot's centre to each obstacle's centre less
/// radius and clearance) of that accurately integrated motion, sampled ten times a period and
/// every [`MARGIN_STEP`] near an obstacle (`None` without obstacles).
pub fn fidelity(
    problem: &Problem,
    x0: &State,
    u: &[[f64; 2]],
    ts: &[f64],
    planned: &State,
) -> (Fidelity, Option<f64>) {
    let robot = problem.robot();
    let panels = fidelity_panels(problem);
    let mut x = *x0;
    let mut margin = problem.has_obstacles().then_some(f64::INFINITY);
    let mut budget = MAX_PLAN_MARGIN_SAMPLES;
    let mut hints = problem.margin_hints();
    let mut at = 0.0;
    let mut excess = 0.0_f64;
    let bounds = problem.spec().torque;
    for (uk, &tk) in u.iter().zip(ts) {
        excess = excess.max(torque_excess(robot, [x[5], x[6]], *uk, tk, bounds));
        let parts = fidelity_parts(problem, &x, *uk, tk);
        // Panels enough that none turns by more than FIDELITY_PART_TURN, whatever the parts.
        let turn = period_turn(problem, &x, *uk, tk) / parts as f64;
        let more = (turn / FIDELITY_PART_TURN).ceil();
        let panels = if more.is_finite() && more > panels as f64 {
            (more as usize).min(MAX_FIDELITY_PANELS)
        } else {
            panels
        };
        // Each part from the state the closed form gives at its start: rounding does not build
        // up over the parts of a period.
        let start = x;
        for j in 0..parts {
            let (t0, t1) = (
                tk * j as f64 / parts as f64,
                tk * (j + 1) as f64 / parts as f64,
            );
            let mut from = robot.evolve(&start, *uk, t0);
            (from[0], from[1]) = (x[0], x[1]);
            let end = robot.integrate_exact(&from, *uk, t1 - t0, panels);
            x = robot.evolve(&start, *uk, t1);
            (x[0], x[1]) = (end[0], end[1]);
            if let Some(m) = margin.as_mut() {
                let part = part_margin(
                    problem,
                    &from,
                    *uk,
                    at + t0,
                    t1 - t0,
                    &x,
                    &mut budget,
                    &mut hints,
                );
                *m = m.min(part);
            }
        }
        at += tk;
    }
    let f = Fidelity {
        position_error: (x[0] - planned[0]).hypot(x[1] - planned[1]),
        heading_error: (x[2] - planned[2]).abs(),
        torque_excess: excess,
    };
    let margin = margin.map(|m| if m.is_nan() { f64::NEG_INFINITY } else { m });
    if f.position_error.is_finite() && f.heading_error.is_finite() {
        (f, margin)
    } else {
        (
            Fidelity {
                position_error: f64::INFINITY,
                heading_error: f64::INFINITY,
                ..f
            },
            margin,
        )
    }
}

/// Evaluation of given controls by re-simulation (no solve).
#[derive(Debug, Clone, PartialEq)]
pub struct Evaluation {
    /// t_f (eq. 28).
    pub t_f: f64,
    /// E_optimal (eq. 27).
    pub e_optimal: f64,
    /// z(N) (eq. 25).
    pub objective: f64,
    /// The part of z(N) that the energy weight α multiplies, Σ T_s(k) (τᵀτ + kinetic term):
    /// z(N) = α · effort + β · t_f for any weights.
    pub effort: f64,
    /// Torques per step.
    pub torque: Vec<[f64; 2]>,
    /// Trajectory samples.
    pub trajectory: Vec<Sample>,
    /// Final errors.
    pub terminal_error: TerminalError,
    /// Largest constraint violation (torque, period bounds, optional bounds, terminal tolerances).
    pub constraint_violation: f64,
    /// The discrete model's accuracy over these controls (not computed by [`evaluate`]; see
    /// [`with_fidelity`]).
    pub fidelity: Fidelity,
}

/// The torques at wheel speeds `v` under wheel accelerations `u`, with the two terms of the
/// energy weight's integrand there: τᵀτ and the kinetic-energy term E_KE.
pub fn cost_terms(problem: &Problem, v: [f64; 2], u: [f64; 2]) -> ([f64; 2], f64, f64) {
    let robot = problem.robot();
    let tau = robot.torque(v[0], v[1], u[0], u[1]);
    let ke = match problem.spec().kinetic_energy {
        KineticEnergy::Body => {
            let [s, w] = robot.body_velocity(v[0], v[1]);
            s * s + w * w
        }
        KineticEnergy::Wheels => v[0] * v[0] + v[1] * v[1],
    };
    (tau, tau[0] * tau[0] + tau[1] * tau[1], ke)
}

/// Runs f_D from x(0) under `u`, `ts` and evaluates cost, energy and constraints.
pub fn evaluate(problem: &Problem, u: &[[f64; 2]], ts: &[f64]) -> Evaluation {
    let spec = problem.spec();
    let robot = problem.robot();
    let mut x: State = [
        spec.start.x,
        spec.start.y,
        spec.start.heading,
        0.0,
        0.0,
        spec.start_wheel_speeds[0],
        spec.start_wheel_speeds[1],
    ];
    let mut t = 0.0;
    // Samples are timed on the clock of the problem's start time; t_f counts from the start.
    let clock = spec.start_time;
    let mut trajectory = vec![Sample { t: clock, state: x }];
    let mut torque = Vec::with_capacity(u.len());
    let (alpha, beta) = (spec.energy_weight, spec.time_weight);
    let (mut objective, mut energy, mut effort) = (0.0, 0.0, 0.0);
    let mut viol = 0.0_f64;
    let mut hints = problem.margin_hints();
    let over = |v: f64, lo: f64, hi: f64| (lo - v).max(v - hi).max(0.0);
    for (uk, &tk) in u.iter().zip(ts) {
        let (tau, tt, ke) = cost_terms(problem, [x[5], x[6]], *uk);
        let [v, w] = robot.body_velocity(x[5], x[6]);
        objective += tk * (alpha * (tt + ke) + beta);
        effort += tk * (tt + ke);
        energy += tk * (spec.gain_torque * tt + spec.gain_kinetic * (v * v + w * w));
        for ti in tau {
            viol = viol.max(over(ti, spec.torque.min, spec.torque.max));
        }
        viol = viol.max(over(tk, spec.sampling_period.min, spec.sampling_period.max));
        if let Some(a) = spec.wheel_acceleration {
            viol = viol
                .max(over(uk[0], a.min, a.max))
                .max(over(uk[1], a.min, a.max));
        }
        torque.push(tau);
        if problem.has_obstacles() {
            // The planning model's motion at the checkpoints (the sample itself but at k = 0).
            let mut checks = [[0.0; 2]; CHECKS_PER_STEP];
            robot.offsets(
                spec.discretization,
                x[2],
                x[5],
                x[6],
                uk[0],
                uk[1],
                tk,
                &mut checks,
            );
            let first = usize::from(trajectory.len() == 1);
            for (j, c) in checks.iter().enumerate().skip(first) {
                let when = t + tk * j as f64 / CHECKS_PER_STEP as f64;
                viol = viol.max(-problem.margin_from(x[0] + c[0], x[1] + c[1], when, &mut hints));
            }
        }
        x = robot.advance(&x, *uk, tk, spec.discretization);
        t += tk;
        if let Some(s) = spec.wheel_speed {
            viol = viol
                .max(over(x[5], s.min, s.max))
                .max(over(x[6], s.min, s.max));
        }
        trajectory.push(Sample {
            t: clock + t,
            state: x,
        });
    }
    let [v, w] = robot.body_velocity(x[5], x[6]);
    let terminal_error = TerminalError {
        x: x[0] - spec.goal.x,
        y: x[1] - spec.goal.y,
        heading: x[2] - spec.goal.heading,
        v,
        omega: w,
    };
    if problem.has_obstacles() {
        viol = viol.max(-problem.margin_from(x[0], x[1], t, &mut hints));
    }
    viol = viol
        .max(problem.least_duration() - t)
        .max(terminal_error.x.abs() - spec.tol_position)
        .max(terminal_error.y.abs() - spec.tol_position)
        .max(terminal_error.heading.abs() - spec.tol_heading)
        .max(v.abs() - spec.tol_velocity)
        .max(w.abs() - spec.tol_velocity)
        .max(0.0);
    if !viol.is_finite() || !objective.is_finite() {
        viol = f64::INFINITY;
    }
    Evaluation {
        fidelity: Fidelity::default(),
        t_f: t,
        e_optimal: energy,
        objective,
        effort,
        torque,
        trajectory,
        terminal_error,
        constraint_violation: viol,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::guess::default_guess;
    use crate::problem::{ProblemSpec, example1};

    /// The final pose integrated in ten parts of eight panels per period: a reference far finer
    /// than the fidelity check's.
    fn fine_final_pose(problem: &Problem, x0: &State, u: &[[f64; 2]], ts: &[f64]) -> State {
        let robot = problem.robot();
        let mut x = *x0;
        for (uk, &tk) in u.iter().zip(ts) {
            for _ in 0..CHECKS_PER_STEP {
                x = robot.integrate_exact(&x, *uk, tk / CHECKS_PER_STEP as f64, 8);
            }
        }
        x
    }

    #[test]
    fn the_fidelity_check_integrates_little_turning_periods_in_fewer_parts_as_accurately() {
        for steps in [40, 400, 2000] {
            let problem = Problem::new(ProblemSpec {
                steps,
                ..example1()
            })
            .unwrap();
            let g = default_guess(&problem);
            let u: Vec<[f64; 2]> = g.u.iter().map(|c| [c[0], c[1]]).collect();
            let ts: Vec<f64> = g.u.iter().map(|c| c[2]).collect();
            let ev = evaluate(&problem, &u, &ts);
            let x0 = ev.trajectory[0].state;
            let planned = ev.trajectory[steps].state;
            let (f, _) = fidelity(&problem, &x0, &u, &ts, &planned);
            let x = fine_final_pose(&problem, &x0, &u, &ts);
            let reference = (x[0] - planned[0]).hypot(x[1] - planned[1]);
            assert!(
                (f.position_error - reference).abs() <= 1e-12,
                "N = {steps}: {} against {reference}",
                f.position_error
            );
            // The parts actually used: fewer than ten on most periods of a long horizon.
            let mut xs = x0;
            let mut fewer = 0;
            for (uk, &tk) in u.iter().zip(&ts) {
                fewer += usize::from(fidelity_parts(&problem, &xs, *uk, tk) < CHECKS_PER_STEP);
                xs = problem.robot().integrate_exact(&xs, *uk, tk, 8);
            }
            if steps >= 400 {
                assert!(
                    fewer * 2 > steps,
                    "N = {steps}: {fewer} periods in fewer parts"
                );
            }
        }
    }

    #[test]
    fn with_obstacles_the_fidelity_check_keeps_ten_parts_per_period() {
        let spec: ProblemSpec = ProblemSpec {
            steps: 400,
            obstacles: vec![crate::problem::Obstacle {
                x: 0.0,
                y: 20.0,
                radius: 1.0,
            }],
            ..example1()
        };
        let problem = Problem::new(spec).unwrap();
        let x = [0.0; 7];
        assert_eq!(
            fidelity_parts(&problem, &x, [0.0, 0.0], 0.05),
            CHECKS_PER_STEP
        );
    }

    #[test]
    fn the_torque_excess_of_a_period_is_the_peak_of_a_dense_sampling_past_the_bounds() {
        let problem = Problem::new(example1()).unwrap();
        let robot = problem.robot();
        let bounds = Interval {
            min: -0.3,
            max: 0.4,
        };
        let mut seed = 7u64;
        let mut unit = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut interior = 0;
        for _ in 0..500 {
            let v = [8.0 * unit() - 4.0, 8.0 * unit() - 4.0];
            let u = [6.0 * unit() - 3.0, 6.0 * unit() - 3.0];
            let t = 3.0 * unit() + 1e-3;
            let over = |x: f64| (x - bounds.max).max(bounds.min - x).max(0.0);
            let at = |s: f64| robot.torque(v[0] + u[0] * s, v[1] + u[1] * s, u[0], u[1]);
            let n = 20_000;
            let dense = (0..=n)
                .map(|j| at(t * j as f64 / n as f64))
                .map(|q| over(q[0]).max(over(q[1])))
                .fold(0.0, f64::max);
            let ends = over(at(0.0)[0]).max(over(at(0.0)[1]));
            let ends = ends.max(over(at(t)[0])).max(over(at(t)[1]));
            interior += usize::from(dense > ends + 1e-6);
            let x = torque_excess(robot, v, u, t, bounds);
            assert!(
                x >= dense - 1e-12 && x <= dense + 1e-6,
                "{x} against {dense} ({v:?}, {u:?}, {t})"
            );
        }
        // Peaks inside the periods, where the ends alone would miss them, are met.
        assert!(interior > 10, "{interior}");
    }
}
