//! Long horizons are solved coarse first and refined: a finer grid starts where a coarser one
//! ended, so it ends no worse while its periods' lower bound leaves room, and one start's
//! iterations stay those of a short horizon. Up to a few hundred steps a direct solve does.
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
fn finer_horizons_start_where_coarser_ones_end() {
    let base = solve(200, None);
    assert_eq!(base.status, wheelopt::solver::Status::Optimal);
    let mut coarser = base.objective;
    for n in [500, 1000] {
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
