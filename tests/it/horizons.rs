//! Long horizons are solved coarse first and refined: a finer grid starts where a coarser one
//! ended, so it ends no worse (the default shortest period leaves it room), and one start's
//! iterations stay those of a short horizon, and its default solve costs at most ten times that of
//! a horizon a tenth as long. Up to a few hundred steps a direct solve does.
use crate::common::example;
use wheelopt::api::solve::SolveRequest;
use wheelopt::search;

fn solve(steps: u64, starts: Option<u64>) -> wheelopt::plan::Plan {
    let mut req = example("example1-time-energy.json");
    req["steps"] = steps.into();
    if let Some(n) = starts {
        req["solver"] = serde_json::json!({"starts": n});
    }
    let req: SolveRequest = serde_json::from_value(req).unwrap();
    let job = req.to_job(std::time::Duration::from_secs(60)).unwrap();
    search::solve(&job.problem, &job.settings, &job.strategy).unwrap()
}

#[test]
fn finer_horizons_end_no_worse_than_coarser_ones() {
    let base = solve(40, None);
    assert_eq!(base.status, wheelopt::solver::Status::Optimal);
    let mut coarser = base.objective;
    for n in [80, 200, 500, 1000, 2000] {
        let p = solve(n, None);
        assert_eq!(p.status, wheelopt::solver::Status::Optimal, "N = {n}");
        let name = p.solver.starts.provenance.to_string();
        let refined = name.starts_with("refined-from-250-steps");
        assert_eq!(
            refined,
            n as usize > search::REFINE_ABOVE,
            "N = {n}: {name}"
        );
        println!(
            "N = {n}: z = {:.4} against {coarser:.4} coarser",
            p.objective
        );
        // A rise of at most 0.01%.
        assert!(
            p.objective <= coarser * (1.0 + 1e-4),
            "N = {n}: {}",
            p.objective
        );
        coarser = p.objective;
    }
}

#[test]
fn one_start_at_2000_steps_takes_at_most_twice_the_iterations_of_one_at_40() {
    let (short, long) = (solve(40, Some(1)), solve(2000, Some(1)));
    println!(
        "one start: {} iterations at N = 40, {} at N = 2000",
        short.solver.iterations, long.solver.iterations
    );
    assert_eq!(long.status, wheelopt::solver::Status::Optimal);
    assert!(long.solver.iterations <= 2 * short.solver.iterations);
}

#[test]
fn the_default_shortest_period_shrinks_past_1000_steps_and_never_exceeds_the_longest() {
    let bounds = |steps: u64, period: serde_json::Value| {
        let mut req = example("example1-time-energy.json");
        req["steps"] = steps.into();
        req["sampling_period"] = period;
        let req: SolveRequest = serde_json::from_value(req).unwrap();
        let p = match req.to_job(std::time::Duration::from_secs(60)) {
            Ok(job) => job.problem,
            Err(e) => panic!("{steps}, {:?}: {e:?}", req.sampling_period),
        };
        let i = p.spec().sampling_period;
        (i.min, i.max)
    };
    let none = serde_json::json!({});
    assert_eq!(bounds(40, none.clone()), (0.01, 2.0));
    assert_eq!(bounds(1000, none.clone()), (0.01, 2.0));
    assert_eq!(bounds(2000, none.clone()), (0.005, 2.0));
    assert_eq!(bounds(1250, none), (0.008, 2.0));
    // A given shortest period is kept; a longest one below the default fixes the periods.
    assert_eq!(bounds(2000, serde_json::json!({"min": 0.01})), (0.01, 2.0));
    assert_eq!(
        bounds(40, serde_json::json!({"max": 0.004})),
        (0.004, 0.004)
    );
}

#[test]
fn the_default_at_2000_steps_takes_at_most_ten_times_the_default_at_200() {
    // Side by side, the fastest of three runs each, so that a busy machine slows both alike.
    let (mut short, mut long) = (f64::INFINITY, f64::INFINITY);
    for _ in 0..3 {
        let (s, l) = (solve(200, None), solve(2000, None));
        assert_eq!(l.status, wheelopt::solver::Status::Optimal);
        short = short.min(s.solver.solve_time.as_secs_f64());
        long = long.min(l.solver.solve_time.as_secs_f64());
    }
    println!("default: {short:.4} s at N = 200, {long:.4} s at N = 2000");
    assert!(long <= 10.0 * short, "{long} s against {short} s");
}
