//! Property tests of the validation and the core: valid requests solve or return a status,
//! invalid ones name their field, extreme but valid ones neither crash nor outlive the time limit.
use proptest::prelude::*;
use std::time::Duration;
use wheelopt::api::solve::SolveRequest;
use wheelopt::search;

const CEILING: Duration = Duration::from_secs(60);

fn request(
    start: (f64, f64, f64),
    goal: (f64, f64, f64),
    weights: (f64, f64),
    steps: u64,
    time_limit_ms: u64,
) -> SolveRequest {
    serde_json::from_value(serde_json::json!({
        "start": {"x": start.0, "y": start.1, "heading": start.2},
        "goal": {"x": goal.0, "y": goal.1, "heading": goal.2},
        "weights": {"energy": weights.0, "time": weights.1},
        "steps": steps,
        "solver": {"time_limit_ms": time_limit_ms, "starts": 1},
    }))
    .unwrap()
}

/// Solves and checks the plan's shape and that the time limit held.
fn solves_within_limit(req: &SolveRequest) -> Result<(), TestCaseError> {
    let job = req
        .to_job(CEILING)
        .map_err(|e| TestCaseError::fail(e.to_string()))?;
    let limit = job.settings.time_limit;
    let plan = search::solve(&job.problem, &job.settings, &job.strategy)
        .map_err(|e| TestCaseError::fail(e.to_string()))?;
    let n = req.steps as usize;
    prop_assert_eq!(plan.u.len(), n);
    prop_assert_eq!(plan.ts.len(), n);
    prop_assert_eq!(plan.trajectory.len(), n + 1);
    // The limit is checked between iterations and line-search trials; one of either is far
    // shorter than a second even at N = 2000.
    prop_assert!(
        plan.solver.solve_time <= limit + Duration::from_secs(1),
        "solve took {:?} for a limit of {:?}",
        plan.solver.solve_time,
        limit
    );
    let resp = wheelopt::api::solve::SolveResponse::from(&plan);
    prop_assert!(serde_json::to_string(&resp).is_ok());
    // Every answer but an optimal one says why, and a feasible or optimal one is true of the
    // re-simulated plan.
    let optimal = plan.status == wheelopt::solver::Status::Optimal;
    prop_assert_eq!(resp.reason.is_none(), optimal);
    prop_assert_eq!(resp.message.is_none(), optimal);
    if matches!(
        plan.status,
        wheelopt::solver::Status::Optimal | wheelopt::solver::Status::Feasible
    ) {
        prop_assert!(plan.solver.constraint_violation <= job.settings.tolerance.max(1e-8));
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 32, ..ProptestConfig::default() })]

    #[test]
    fn any_valid_request_solves_or_returns_a_status(
        sx in -20.0..20.0f64, sy in -20.0..20.0f64, sh in -7.0..7.0f64,
        gx in -20.0..20.0f64, gy in -20.0..20.0f64, gh in -7.0..7.0f64,
        alpha in 0.0..50.0f64, beta in 0.0..50.0f64,
        steps in 1u64..60,
    ) {
        solves_within_limit(&request((sx, sy, sh), (gx, gy, gh), (alpha, beta), steps, 2000))?;
    }

    #[test]
    fn any_valid_request_with_obstacles_solves_or_returns_a_status(
        gx in -10.0..10.0f64, gy in -10.0..10.0f64, gh in -4.0..4.0f64,
        obstacles in proptest::collection::vec((-10.0..10.0f64, -10.0..10.0f64, 0.05..3.0f64), 0..4),
        clearance in 0.0..1.0f64,
        rk4 in proptest::option::of(1u64..6),
        steps in 1u64..40,
    ) {
        let mut req = request((0.0, 0.0, 0.0), (gx, gy, gh), (20.0, 20.0), steps, 2000);
        req.obstacles = obstacles
            .iter()
            .map(|&(x, y, radius)| wheelopt::api::solve::Obstacle { x, y, radius })
            .collect();
        req.clearance = clearance;
        if let Some(n) = rk4 {
            req.discretization.method = wheelopt::api::solve::DiscretizationMethod::Rk4;
            req.discretization.substeps = n;
        }
        solves_within_limit(&req)?;
        // A plan reported optimal clears every obstacle on its own model.
        let job = req.to_job(CEILING).unwrap();
        let plan = search::solve(&job.problem, &job.settings, &job.strategy).unwrap();
        if plan.status == wheelopt::solver::Status::Optimal {
            prop_assert!(plan.solver.constraint_violation <= 1e-6, "{}", plan.solver.constraint_violation);
        }
    }

    #[test]
    fn any_invalid_field_is_rejected_by_name(
        which in 0usize..8,
        bad in prop_oneof![Just(f64::NAN), Just(f64::INFINITY), Just(-1.0), Just(1e7), Just(0.0)],
    ) {
        let mut req = request((0.0, 0.0, 0.0), (3.0, 1.0, 0.5), (10.0, 10.0), 40, 1000);
        let field = match which {
            0 => { req.weights.energy = if (0.0..=1e6).contains(&bad) { -1.0 } else { bad }; "weights.energy" }
            1 => { req.weights.time = if (0.0..=1e6).contains(&bad) { -2.0 } else { bad }; "weights.time" }
            2 => { req.tolerances.position = if bad > 0.0 && bad <= 1e6 { 0.0 } else { bad }; "tolerances.position" }
            3 => { req.solver.tolerance = if (1e-14..=1e-2).contains(&bad) { 1.0 } else { bad }; "solver.tolerance" }
            4 => { req.start.x = if bad.abs() <= 1e6 { 2e6 } else { bad }; "start.x" }
            5 => { req.goal.heading = if bad.abs() <= 1e9 { 2e9 } else { bad }; "goal.heading" }
            6 => { req.robot.wheel_radius = if bad > 0.0 && bad <= 1e6 { 0.0 } else { bad }; "robot.wheel_radius" }
            _ => { req.steps = if bad.is_nan() { 0 } else { 2001 }; "steps" }
        };
        let err = req.to_job(CEILING).expect_err("must be rejected");
        prop_assert!(
            err.0.iter().any(|e| e.field == field),
            "{} not named in {}", field, err
        );
    }
}

#[test]
fn extreme_but_valid_requests_neither_crash_nor_hang() {
    let cases = [
        (
            "tiny distance",
            request((0.0, 0.0, 0.0), (1e-6, 0.0, 0.0), (20.0, 20.0), 40, 3000),
        ),
        (
            "huge distance",
            request((0.0, 0.0, 0.0), (1e5, -1e5, 0.0), (20.0, 20.0), 40, 3000),
        ),
        (
            "coincident start and goal",
            request((2.0, 3.0, 1.0), (2.0, 3.0, 1.0), (20.0, 20.0), 40, 3000),
        ),
        (
            "spin in place",
            request((2.0, 3.0, 0.0), (2.0, 3.0, 3.0), (20.0, 20.0), 40, 3000),
        ),
        (
            "headings of ±1e6 rad",
            request((0.0, 0.0, 1e6), (5.0, 0.0, -1e6), (20.0, 20.0), 40, 3000),
        ),
        (
            "N = 1",
            request((0.0, 0.0, 0.0), (1.0, 0.0, 0.0), (20.0, 20.0), 1, 3000),
        ),
        (
            "N = 2000",
            request(
                (7.0, 1.0, std::f64::consts::FRAC_PI_2),
                (-7.0, -1.0, -std::f64::consts::FRAC_PI_2),
                (20.0, 20.0),
                2000,
                3000,
            ),
        ),
    ];
    for (name, req) in &cases {
        solves_within_limit(req).unwrap_or_else(|e| panic!("{name}: {e}"));
    }
    // A start deep inside a huge obstacle, 517 km from the goal, with a turn of 5e8 rad over
    // N = 1508: answered `infeasible` at once, its margin checked within the plan's sample budget
    // (the check alone used to take 20 s).
    let mut req = request(
        (-516982.0, 0.0, 0.0),
        (0.0, 0.0, 539494571.0),
        (20.0, 20.0),
        1508,
        3000,
    );
    req.obstacles = vec![wheelopt::api::solve::Obstacle {
        x: 0.0,
        y: 0.0,
        radius: 795717.0,
    }];
    solves_within_limit(&req).unwrap();
    // The tightest tolerance, with the default multi-start.
    let mut req = request(
        (7.0, 1.0, std::f64::consts::FRAC_PI_2),
        (-7.0, -1.0, -std::f64::consts::FRAC_PI_2),
        (20.0, 20.0),
        40,
        3000,
    );
    req.solver.tolerance = 1e-14;
    req.solver.starts = None;
    solves_within_limit(&req).unwrap();
}

/// A request schemathesis generated (N = 1562, extreme poses and periods, heading wrap, default
/// weights and starts): its solves hit the iteration limit before the deadline, so the goal
/// headings' polishing ran, and each polishing step's second solve used to get the whole
/// remaining budget again (4.91 s for a 4 s limit without the shared deadline). Every solve of a
/// request now shares one deadline.
#[test]
fn polishing_and_heading_wrap_share_the_time_limit() {
    let req: SolveRequest = serde_json::from_value(serde_json::json!({
        "steps": 1562,
        "start": {"v_l": 1.0416735802441844e-270, "heading": -1.1754943508222875e-38,
                  "y": -2.2250738585072014e-308, "x": 206025.0520717767},
        "sampling_period": {"max": 8931.506289975876, "min": 1.401298464324817e-45},
        "goal": {"y": 144579.5949615098, "heading_wrap": true, "heading": 999999999.0,
                 "x": 5.175372588535312e-53},
        "solver": {"time_limit_ms": 4000},
        "weights": {},
    }))
    .unwrap();
    let job = req.to_job(CEILING).unwrap();
    let limit = job.settings.time_limit;
    let plan = search::solve(&job.problem, &job.settings, &job.strategy).unwrap();
    // Checked between iterations and line-search trials, each a few milliseconds here.
    assert!(
        plan.solver.solve_time <= limit + Duration::from_millis(300),
        "solve took {:?} for a limit of {:?}",
        plan.solver.solve_time,
        limit
    );
}
