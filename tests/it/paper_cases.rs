//! The paper's cases (Examples 1–3) on the paper's model, the Taylor step, from the default guess:
//! status, re-simulated constraints and Table I.
use std::f64::consts::PI;
use wheelopt::model::Discretization;
use wheelopt::plan::Plan;
use wheelopt::problem::{Pose, Problem, ProblemSpec};
use wheelopt::search;
use wheelopt::solver::{Settings, Status};

fn solve(start: (f64, f64, f64), goal: (f64, f64, f64), alpha: f64, beta: f64) -> (Problem, Plan) {
    let spec = ProblemSpec {
        start: Pose {
            x: start.0,
            y: start.1,
            heading: start.2,
        },
        goal: Pose {
            x: goal.0,
            y: goal.1,
            heading: goal.2,
        },
        energy_weight: alpha,
        time_weight: beta,
        discretization: Discretization::Taylor2,
        ..Default::default()
    };
    let problem = Problem::new(spec).unwrap();
    let plan = search::solve_one(&problem, Settings::default(), None).unwrap();
    (problem, plan)
}

/// Re-simulates the plan's u, ts with f_D and checks every constraint to 1e-8 absolute.
fn assert_feasible(problem: &Problem, plan: &Plan, what: &str) {
    let spec = problem.spec();
    let ev = wheelopt::simulate::evaluate(problem, &plan.u, &plan.ts);
    let tol = 1e-8;
    for (k, (&ts, tau)) in plan.ts.iter().zip(&ev.torque).enumerate() {
        assert!(
            ts >= spec.sampling_period.min - tol && ts <= spec.sampling_period.max + tol,
            "{what}: ts[{k}] = {ts}"
        );
        for t in tau {
            assert!(
                *t >= spec.torque.min - tol && *t <= spec.torque.max + tol,
                "{what}: torque[{k}] = {t}"
            );
        }
    }
    let e = ev.terminal_error;
    assert!(
        e.x.abs() <= spec.tol_position + tol,
        "{what}: x error {}",
        e.x
    );
    assert!(
        e.y.abs() <= spec.tol_position + tol,
        "{what}: y error {}",
        e.y
    );
    assert!(
        e.heading.abs() <= spec.tol_heading + tol,
        "{what}: heading error {}",
        e.heading
    );
    assert!(e.v.abs() <= spec.tol_velocity + tol, "{what}: v(N) {}", e.v);
    assert!(
        e.omega.abs() <= spec.tol_velocity + tol,
        "{what}: ω(N) {}",
        e.omega
    );
    assert!(
        ev.constraint_violation <= tol,
        "{what}: violation {}",
        ev.constraint_violation
    );
    assert_eq!(plan.u.len(), spec.steps);
    assert_eq!(plan.trajectory.len(), spec.steps + 1);
}

const EX1: ((f64, f64, f64), (f64, f64, f64)) = ((7.0, 1.0, PI / 2.0), (-7.0, -1.0, -PI / 2.0));

#[test]
fn example1_time_and_energy_matches_table1() {
    let (p, plan) = solve(EX1.0, EX1.1, 20.0, 20.0);
    assert_eq!(plan.status, Status::Optimal);
    assert_feasible(&p, &plan, "example 1 α=β=20");
    assert!((plan.t_f - 23.0).abs() <= 1.5, "t_f = {}", plan.t_f);
    assert!(
        (plan.e_optimal - 16.1).abs() <= 1.0,
        "E = {}",
        plan.e_optimal
    );
    // z(N) = α E_cost + β t_f with k_τ = k_m = 1 and body kinetic energy.
    assert!(
        (plan.objective - (20.0 * plan.e_optimal + 20.0 * plan.t_f)).abs() < 1e-6 * plan.objective
    );
}

#[test]
fn example1_pure_energy_beats_the_papers_local_solution() {
    let (p, plan) = solve(EX1.0, EX1.1, 20.0, 0.0);
    assert_eq!(plan.status, Status::Optimal);
    assert_feasible(&p, &plan, "example 1 α=20 β=0");
    assert!(plan.e_optimal <= 8.53, "E = {}", plan.e_optimal);
}

#[test]
fn example1_pure_time_is_at_least_as_fast_as_the_paper() {
    let (p, plan) = solve(EX1.0, EX1.1, 0.0, 20.0);
    assert_eq!(plan.status, Status::Optimal);
    assert_feasible(&p, &plan, "example 1 α=0 β=20");
    assert!(plan.t_f <= 14.2, "t_f = {}", plan.t_f);
}

#[test]
fn example2_all_configurations() {
    let cases = [
        ((7.0, 7.0, 0.0), (-7.0, -7.0, PI)),
        ((-7.0, 0.0, PI), (7.0, 0.0, 0.0)),
        ((-7.0, 0.0, PI / 4.0), (7.0, 0.0, 3.0 * PI / 4.0)),
    ];
    for (i, (s, g)) in cases.into_iter().enumerate() {
        let (p, plan) = solve(s, g, 10.0, 10.0);
        assert_eq!(plan.status, Status::Optimal, "example 2 case {}", i + 1);
        assert_feasible(&p, &plan, &format!("example 2 case {}", i + 1));
    }
}

#[test]
fn example3_every_weight_pair() {
    let grid = [0.0, 5.0, 10.0, 15.0, 20.0];
    for a in grid {
        for b in grid {
            let (p, plan) = solve((0.0, 8.0, -PI / 2.0), (0.0, -8.0, PI / 2.0), a, b);
            let what = format!("example 3 α={a} β={b}");
            if a == 0.0 && b == 0.0 {
                assert_eq!(plan.status, Status::Feasible, "{what}");
            } else {
                assert_eq!(plan.status, Status::Optimal, "{what}");
            }
            assert_feasible(&p, &plan, &what);
        }
    }
}

#[test]
fn zero_weights_give_a_feasible_plan_not_an_error() {
    let (p, plan) = solve(EX1.0, EX1.1, 0.0, 0.0);
    assert_eq!(plan.status, Status::Feasible);
    assert_feasible(&p, &plan, "α=β=0");
}

#[test]
fn optional_wheel_speed_and_acceleration_bounds_hold() {
    use wheelopt::problem::Interval;
    let spec = ProblemSpec {
        start: Pose {
            x: EX1.0.0,
            y: EX1.0.1,
            heading: EX1.0.2,
        },
        goal: Pose {
            x: EX1.1.0,
            y: EX1.1.1,
            heading: EX1.1.2,
        },
        wheel_speed: Some(Interval {
            min: -4.0,
            max: 4.0,
        }),
        wheel_acceleration: Some(Interval {
            min: -1.0,
            max: 1.0,
        }),
        ..Default::default()
    };
    let problem = Problem::new(spec).unwrap();
    let free = solve(EX1.0, EX1.1, 20.0, 20.0).1;
    // Unbounded, the plan uses faster wheels and harder accelerations than these bounds allow.
    assert!(
        free.trajectory
            .iter()
            .any(|s| s.state[5].abs() > 4.0 || s.state[6].abs() > 4.0)
            || free.u.iter().any(|u| u[0].abs() > 1.0 || u[1].abs() > 1.0)
    );
    let plan = search::solve_one(&problem, Settings::default(), None).unwrap();
    assert_eq!(plan.status, Status::Optimal);
    assert_feasible(&problem, &plan, "bounded wheels");
    for s in &plan.trajectory {
        assert!(s.state[5].abs() <= 4.0 + 1e-8 && s.state[6].abs() <= 4.0 + 1e-8);
    }
    for u in &plan.u {
        assert!(u[0].abs() <= 1.0 + 1e-8 && u[1].abs() <= 1.0 + 1e-8);
    }
    assert!(plan.objective >= free.objective);
}
