//! Beyond the paper: replanning from a moving start, heading wrap, and the model's fidelity.
use std::time::Duration;
use wheelopt::api::dto::SolveRequest;
use wheelopt::multistart::{self, Strategy};
use wheelopt::plan::{self, Plan};
use wheelopt::solver::Status;

fn job(req: serde_json::Value) -> wheelopt::api::dto::SolveJob {
    let req: SolveRequest = serde_json::from_value(req).unwrap();
    req.to_job(Duration::from_secs(60)).unwrap()
}

fn solve(req: serde_json::Value) -> (wheelopt::api::dto::SolveJob, Plan) {
    let j = job(req);
    let p = multistart::solve(&j.problem, &j.settings, &j.strategy).unwrap();
    (j, p)
}

#[test]
fn a_replan_from_a_moving_start_continues_the_previous_plan() {
    let (_, first) = solve(serde_json::json!({
        "start": {"x": 7, "y": 1, "heading": 1.5707963267948966},
        "goal": {"x": -7, "y": -1, "heading": -1.5707963267948966},
    }));
    assert_eq!(first.status, Status::Optimal);
    let k = 10;
    let s = first.trajectory[k].state;
    assert!(
        s[5].abs() + s[6].abs() > 0.1,
        "the robot is moving at sample {k}"
    );
    let n = first.ts.len() - k;
    let (again_job, again) = solve(serde_json::json!({
        "start": {"x": s[0], "y": s[1], "heading": s[2], "v_r": s[5], "v_l": s[6]},
        "goal": {"x": -7, "y": -1, "heading": -1.5707963267948966},
        "steps": n,
    }));
    assert_eq!(again.status, Status::Optimal);
    // It starts where and as fast as the previous plan was at sample k.
    let a = again.trajectory[0].state;
    for i in [0, 1, 2, 5, 6] {
        assert_eq!(a[i], s[i], "state component {i}");
    }
    // The rest of the previous plan is a plan of the new problem; the replan is at least as good.
    let tail = plan::evaluate(&again_job.problem, &first.u[k..], &first.ts[k..]);
    assert!(
        tail.constraint_violation <= 1e-6,
        "{}",
        tail.constraint_violation
    );
    assert!(
        again.objective <= tail.objective * (1.0 + 1e-6),
        "replan {} vs the previous plan's tail {}",
        again.objective,
        tail.objective
    );
}

#[test]
fn heading_wrap_picks_the_shorter_turn() {
    let goal_heading = 2.0 * std::f64::consts::PI - 0.3;
    let req = |wrap: bool| {
        serde_json::json!({
            "start": {"x": 0, "y": 0, "heading": 0},
            "goal": {"x": 5, "y": 1, "heading": goal_heading, "heading_wrap": wrap},
            "solver": {"starts": 2},
        })
    };
    let (_, literal) = solve(req(false));
    let (_, wrapped) = solve(req(true));
    assert_eq!(literal.status, Status::Optimal);
    assert_eq!(wrapped.status, Status::Optimal);
    assert_eq!(literal.goal_heading, goal_heading);
    assert!(
        (wrapped.goal_heading - (-0.3)).abs() < 1e-12,
        "{}",
        wrapped.goal_heading
    );
    let end = wrapped.trajectory.last().unwrap().state[2];
    assert!((end - (-0.3)).abs() <= 1e-6, "ends at {end}");
    assert!(wrapped.objective < literal.objective);
}

#[test]
fn fidelity_of_example_1_is_reported() {
    let (_, p) = solve(serde_json::json!({
        "start": {"x": 7, "y": 1, "heading": 1.5707963267948966},
        "goal": {"x": -7, "y": -1, "heading": -1.5707963267948966},
    }));
    let f = p.fidelity;
    println!(
        "Example 1 fidelity: position {:.4e} m, heading {:.4e} rad",
        f.position_error, f.heading_error
    );
    assert!(f.position_error.is_finite() && f.position_error > 0.0);
    assert!(f.heading_error.is_finite());
    // A plan of short steps is more faithful than one of long steps (Taylor error grows with T_s).
    let (_, fine) = solve(serde_json::json!({
        "start": {"x": 7, "y": 1, "heading": 1.5707963267948966},
        "goal": {"x": -7, "y": -1, "heading": -1.5707963267948966},
        "steps": 400,
        "sampling_period": {"min": 0.01, "max": 0.2},
        "solver": {"starts": 1},
    }));
    assert!(fine.fidelity.position_error < f.position_error);
}
