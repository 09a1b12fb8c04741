//! Beyond the paper: replanning from a moving start, heading wrap, the model's fidelity and the
//! RK4 discretization, and obstacles.
use std::time::Duration;
use wheelopt::api::solve::SolveRequest;
use wheelopt::plan::Plan;
use wheelopt::search;
use wheelopt::solver::Status;

fn job(req: serde_json::Value) -> wheelopt::api::solve::SolveJob {
    let req: SolveRequest = serde_json::from_value(req).unwrap();
    req.to_job(Duration::from_secs(60)).unwrap()
}

fn solve(req: serde_json::Value) -> (wheelopt::api::solve::SolveJob, Plan) {
    let j = job(req);
    let p = search::solve(&j.problem, &j.settings, &j.strategy).unwrap();
    (j, p)
}

#[test]
fn a_replan_from_a_moving_start_continues_the_previous_plan() {
    let (_, first) = solve(example1());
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
        "goal": example1()["goal"],
        "steps": n,
    }));
    assert_eq!(again.status, Status::Optimal);
    // It starts where and as fast as the previous plan was at sample k.
    let a = again.trajectory[0].state;
    for i in [0, 1, 2, 5, 6] {
        assert_eq!(a[i], s[i], "state component {i}");
    }
    // The rest of the previous plan is a plan of the new problem; the replan is at least as good.
    let tail = wheelopt::simulate::evaluate(&again_job.problem, &first.u[k..], &first.ts[k..]);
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
    let (_, p) = solve(taylor(example1()));
    let f = p.fidelity;
    println!(
        "Example 1 fidelity: position {:.4e} m, heading {:.4e} rad",
        f.position_error, f.heading_error
    );
    assert!(f.position_error.is_finite() && f.position_error > 0.0);
    assert!(f.heading_error.is_finite());
    // A plan of short steps is more faithful than one of long steps (Taylor error grows with T_s).
    let mut fine = taylor(example1());
    fine["steps"] = 400.into();
    fine["sampling_period"] = serde_json::json!({"min": 0.01, "max": 0.2});
    fine["solver"] = serde_json::json!({"starts": 1});
    let (_, fine) = solve(fine);
    assert!(fine.fidelity.position_error < f.position_error);
}

/// Example 1 with the default weights, from examples/.
fn example1() -> serde_json::Value {
    crate::common::example("example1-time-energy.json")
}

/// `req` on the paper's Taylor model.
fn taylor(mut req: serde_json::Value) -> serde_json::Value {
    req["discretization"] = serde_json::json!({"method": "taylor2"});
    req
}

#[test]
fn rk4_planning_cuts_the_fidelity_error_tenfold() {
    let (_, taylor) = solve(taylor(example1()));
    let mut req = example1();
    req["discretization"] = serde_json::json!({"method": "rk4", "substeps": 4});
    let (_, rk4) = solve(req);
    println!(
        "Example 1 position error: taylor2 {:.4e} m, rk4/4 {:.4e} m; z {:.3} vs {:.3}",
        taylor.fidelity.position_error,
        rk4.fidelity.position_error,
        taylor.objective,
        rk4.objective
    );
    assert_eq!(rk4.status, Status::Optimal);
    assert!(rk4.fidelity.position_error * 10.0 <= taylor.fidelity.position_error);
    assert!(rk4.solver.constraint_violation <= 1e-8);
    // The trajectory reported is the RK4 model's: its last sample meets the goal.
    let last = rk4.trajectory.last().unwrap().state;
    assert!((last[0] + 7.0).abs() <= 1e-3 + 1e-9 && (last[1] + 1.0).abs() <= 1e-3 + 1e-9);
}

/// A straight run from (0, 0) to (10, 0) with an obstacle across the straight line.
fn blocked_run(method: &str) -> serde_json::Value {
    serde_json::json!({
        "start": {"x": 0, "y": 0, "heading": 0},
        "goal": {"x": 10, "y": 0, "heading": 0},
        "obstacles": [{"x": 5, "y": 0.2, "radius": 1.0}],
        "clearance": 0.3,
        "discretization": {"method": method},
    })
}

/// The smallest margin over the obstacle (distance less radius and clearance) of the plan's
/// motion between its samples as the planning model defines it, at ten points per period: the
/// model's own intermediate positions (`Robot::offsets`, which for RK4 runs the substeps up to
/// each point rather than a fresh RK4 over the part-period), from each re-simulated sample.
fn fine_margin(j: &wheelopt::api::solve::SolveJob, p: &Plan) -> f64 {
    let spec = j.problem.spec();
    let robot = j.problem.robot();
    let mut worst = f64::INFINITY;
    for (k, (uk, &tk)) in p.u.iter().zip(&p.ts).enumerate() {
        let x = p.trajectory[k].state;
        let mut checks = [[0.0; 2]; 10];
        let end = robot.offsets(
            spec.discretization,
            x[2],
            x[5],
            x[6],
            uk[0],
            uk[1],
            tk,
            &mut checks,
        );
        for d in checks.iter().skip(1).chain(std::iter::once(&end)) {
            worst = worst.min(j.problem.obstacle_margin(x[0] + d[0], x[1] + d[1]));
        }
    }
    worst
}

#[test]
fn an_obstacle_on_the_straight_line_is_passed_with_its_clearance() {
    for method in ["taylor2", "rk4"] {
        let (j, p) = solve(blocked_run(method));
        let fine = fine_margin(&j, &p);
        let accurate = p.obstacle_margin.unwrap();
        println!(
            "{method}: {:?}, z = {:.3}, t_f = {:.3} s, winner {}, margin at the model's 10 points per period \
             {fine:.3e} m, on the accurate motion {accurate:.3e} m",
            p.status, p.objective, p.t_f, p.solver.starts.provenance
        );
        assert_eq!(p.status, Status::Optimal, "{method}");
        assert!(p.solver.constraint_violation <= 1e-8, "{method}");
        // Every sample and the motion between samples stay out of the inflated circle.
        assert!(fine >= -1e-9, "{method}: margin {fine}");
        // The plan goes around: some sample is off the straight line by more than the radius.
        let widest = p
            .trajectory
            .iter()
            .map(|s| s.state[1].abs())
            .fold(0.0, f64::max);
        assert!(widest > 1.0, "{method}: widest {widest}");
        if method == "rk4" {
            // With RK4 the accurately integrated motion keeps the clearance too.
            assert!(accurate >= -1e-6, "accurate margin {accurate}");
        }
    }
}

#[test]
fn an_unreachable_goal_is_reported_infeasible() {
    // The goal inside the inflated obstacle, and the start inside it.
    let mut inside_goal = blocked_run("taylor2");
    inside_goal["obstacles"] = serde_json::json!([{"x": 10.5, "y": 0, "radius": 0.5}]);
    let mut inside_start = blocked_run("taylor2");
    inside_start["obstacles"] = serde_json::json!([{"x": 0.1, "y": 0.1, "radius": 0.2}]);
    for req in [inside_goal, inside_start] {
        let (_, p) = solve(req);
        assert_eq!(p.status, Status::Infeasible);
        assert!(p.obstacle_margin.unwrap() < 0.0);
    }
}

#[test]
fn obstacle_and_discretization_fields_are_validated() {
    let mut req = blocked_run("rk4");
    req["obstacles"][0]["radius"] = serde_json::json!(0);
    req["clearance"] = serde_json::json!(-1);
    req["discretization"]["substeps"] = serde_json::json!(0);
    let req: SolveRequest = serde_json::from_value(req).unwrap();
    let err = req.to_job(Duration::from_secs(60)).unwrap_err();
    let fields: Vec<&str> = err.0.iter().map(|e| e.field.as_str()).collect();
    for f in [
        "obstacles[0].radius",
        "clearance",
        "discretization.substeps",
    ] {
        assert!(fields.contains(&f), "{f} missing from {fields:?}");
    }
    // The range of substeps holds whatever the method.
    let mut req = blocked_run("taylor2");
    req["discretization"]["substeps"] = serde_json::json!(0);
    let req: SolveRequest = serde_json::from_value(req).unwrap();
    let err = req.to_job(Duration::from_secs(60)).unwrap_err();
    assert_eq!(err.0[0].field, "discretization.substeps");
    let mut req = blocked_run("taylor2");
    req["discretization"]["method"] = serde_json::json!("euler");
    assert!(serde_json::from_value::<SolveRequest>(req).is_err());
}

#[test]
fn detour_guesses_pass_the_obstacle_on_either_side() {
    use wheelopt::guess::{DETOURS, detours_apply, guess_from};
    let j = job(blocked_run("taylor2"));
    assert!(detours_apply(&j.problem));
    // Where each guess crosses x = 5 (the obstacle's centre), its side and clearance.
    let crossing = |recipe| {
        let g = guess_from(&j.problem, recipe);
        let k = g.x.iter().position(|x| x[0] >= 5.0).unwrap();
        g.x[k][1]
    };
    let (left, right) = (crossing(&DETOURS[0]), crossing(&DETOURS[1]));
    println!("detour guesses cross x = 5 at y = {left:.3} and {right:.3}");
    // The inflated obstacle spans y ∈ [0.2 − 1.3, 0.2 + 1.3].
    assert!(left > 1.5 && right < -1.1, "left {left}, right {right}");
    // The multi-start runs them first: a single start is the left detour.
    let mut one = blocked_run("taylor2");
    one["solver"] = serde_json::json!({"starts": 1});
    let (_, p) = solve(one);
    assert_eq!(p.solver.starts.provenance.to_string(), "detour-left");
    assert_eq!(p.status, Status::Optimal);
    // Without an obstacle near the way they do not apply.
    let mut clear = blocked_run("taylor2");
    clear["obstacles"] = serde_json::json!([{"x": 5, "y": 8, "radius": 1}]);
    assert!(!detours_apply(&job(clear).problem));
}

#[test]
fn fixed_sampling_periods_solve_like_free_ones() {
    for (period, steps) in [(0.5, 40), (0.8, 40), (0.02, 1200)] {
        let mut req = example1();
        req["steps"] = steps.into();
        req["sampling_period"] = serde_json::json!({"min": period, "max": period});
        let (j, p) = solve(req);
        assert_eq!(p.status, Status::Optimal, "T_s = {period} s, N = {steps}");
        assert!(p.solver.constraint_violation <= 1e-8);
        let tol = 1e-9 * period;
        assert!(
            p.ts.iter().all(|t| (t - period).abs() <= tol),
            "T_s = {period} s: periods {:?}",
            &p.ts[..3]
        );
        assert_eq!(j.problem.spec().steps, steps);
    }
}

#[test]
fn fixed_periods_too_short_for_the_goal_are_answered_out_of_reach() {
    // 40 × 0.3 s is less than the least time this motion takes.
    let mut req = example1();
    req["sampling_period"] = serde_json::json!({"min": 0.3, "max": 0.3});
    let resp = crate::golden::wheelopt(&["solve", "-"], &req.to_string());
    assert_eq!(resp["status"], "infeasible", "{resp}");
    assert_eq!(resp["reason"], "out_of_reach");
    // The evidence: a motion within the torque bounds that misses the goal's pose.
    let miss = resp["terminal_error"]["x"]
        .as_f64()
        .unwrap()
        .hypot(resp["terminal_error"]["y"].as_f64().unwrap());
    assert!(miss > 1e-3, "{miss}");
    assert!(resp["torque"].as_array().unwrap().iter().all(|t| {
        t.as_array()
            .unwrap()
            .iter()
            .all(|v| v.as_f64().unwrap().abs() <= 1.0 + 1e-8)
    }));
    let message = resp["message"].as_str().unwrap();
    assert!(message.contains("40 × 0.3 s"), "{message}");
}

#[test]
fn a_goal_beyond_reach_says_how_far_and_what_to_change() {
    let far = |x: f64| {
        serde_json::json!({"start": {"x": 0, "y": 0, "heading": 0},
                           "goal": {"x": x, "y": 0, "heading": 0}})
    };
    // 10 km: beyond the proven bound, answered before any solve.
    let resp = crate::golden::wheelopt(&["solve", "-"], &far(1e4).to_string());
    assert_eq!(resp["status"], "infeasible");
    assert_eq!(resp["reason"], "unreachable");
    assert_eq!(resp["solver"]["starts"]["ran"], 0);
    let message = resp["message"].as_str().unwrap();
    assert!(
        message.contains("10000 m away") && message.contains("40 × 2 s"),
        "{message}"
    );
    // 1 km: within the bound, so solved; every start fails and the closest approach shows the
    // goal out of reach, with the straight-line estimate of what can be covered.
    let resp = crate::golden::wheelopt(&["solve", "-"], &far(1e3).to_string());
    assert_eq!(resp["status"], "infeasible", "{resp}");
    assert_eq!(resp["reason"], "out_of_reach");
    assert!(resp["solver"]["starts"].get("winner_name").is_none());
    let message = resp["message"].as_str().unwrap();
    assert!(
        message.contains("of the 1000 m") && message.contains("sampling_period.max"),
        "{message}"
    );
}

#[test]
fn a_warm_start_at_rest_converges_as_a_cold_start_does() {
    let mut req = example1();
    let n = req["steps"].as_u64().unwrap_or(40) as usize;
    req["solver"] = serde_json::json!({
        "starts": 1,
        "initial_guess": {"u": vec![[0.0, 0.0]; n], "ts": vec![0.5; n]},
    });
    let (_, p) = solve(req);
    assert_eq!(p.status, Status::Optimal);
    assert_eq!(p.solver.starts.provenance.to_string(), "warm");
}

#[test]
fn feasible_is_claimed_only_for_a_plan_whose_re_simulation_meets_the_constraints() {
    // Stopped after 20 iterations at a loose tolerance: the solver's iterate is within its
    // tolerance, the re-simulated plan is 3.8 mm off in y (the position tolerance is 1 mm).
    let req = serde_json::json!({
        "start": {"x": 7, "y": 1, "heading": std::f64::consts::FRAC_PI_2},
        "goal": {"x": -7, "y": 5, "heading": 1},
        "steps": 40,
        "solver": {"max_iterations": 20, "starts": 1, "tolerance": 0.001},
        "discretization": {"method": "rk4", "substeps": 4},
    });
    let (_, p) = solve(req);
    assert!(p.solver.constraint_violation > 1e-3);
    assert_eq!(p.status, Status::IterationLimit);
}

#[test]
fn a_plan_that_meets_every_constraint_is_never_called_infeasible() {
    let req = serde_json::json!({
        "start": {"x": 0, "y": 0, "heading": 0},
        "goal": {"x": 1e6, "y": 0, "heading": 0},
        "sampling_period": {"min": 0.01, "max": 1e4},
        "torque": {"min": -1e6, "max": 1e6},
    });
    let (_, p) = solve(req);
    assert!(p.solver.constraint_violation <= 1e-8);
    assert!(
        matches!(p.status, Status::Optimal | Status::Feasible),
        "{:?}",
        p.status
    );
}

#[test]
fn no_start_is_named_the_winner_when_none_converged() {
    let mut req = example1();
    req["solver"] = serde_json::json!({"max_iterations": 2, "starts": 2});
    let resp = crate::golden::wheelopt(&["solve", "-"], &req.to_string());
    let starts = &resp["solver"]["starts"];
    assert_eq!(starts["converged"], 0, "{resp}");
    assert!(starts.get("winner_name").is_none(), "{starts}");
    let resp = crate::golden::wheelopt(&["solve", "-"], &example1().to_string());
    assert!(resp["solver"]["starts"]["winner_name"].is_string());
}

#[test]
fn every_answer_but_an_optimal_one_says_why_and_what_to_change() {
    let mut cut = example1();
    cut["solver"] = serde_json::json!({"max_iterations": 2, "starts": 1});
    let mut idle = example1();
    idle["weights"] = serde_json::json!({"energy": 0, "time": 0});
    let mut blocked = example1();
    blocked["obstacles"] = serde_json::json!([{"x": 7, "y": 1, "radius": 0.5}]);
    for (req, status, reason, hint) in [
        (
            cut,
            "iteration_limit",
            "iteration_limit",
            "solver.max_iterations",
        ),
        (idle, "feasible", "nothing_to_optimise", "weights"),
        (blocked, "infeasible", "start_blocked", "clearance"),
    ] {
        let resp = crate::golden::wheelopt(&["solve", "-"], &req.to_string());
        assert_eq!(resp["status"], status, "{}", resp["message"]);
        assert_eq!(resp["reason"], reason);
        assert!(
            resp["message"].as_str().unwrap().contains(hint),
            "{}",
            resp["message"]
        );
    }
    let resp = crate::golden::wheelopt(&["solve", "-"], &example1().to_string());
    assert_eq!(resp["status"], "optimal");
    assert!(resp.get("reason").is_none() && resp.get("message").is_none());
}

#[test]
fn sweep_points_say_why_they_are_not_optimal() {
    let req = crate::common::example("example3-sweep.json");
    let resp = crate::golden::wheelopt(&["sweep", "-"], &req.to_string());
    let points = resp["points"].as_array().expect("points");
    for p in points {
        if p["status"] == "optimal" {
            assert!(p.get("reason").is_none(), "{p}");
        } else {
            assert!(p["reason"].is_string(), "{p}");
        }
    }
    assert!(
        points
            .iter()
            .any(|p| p["reason"] == "nothing_to_optimise" && p["energy_weight"] == 0.0)
    );
}
