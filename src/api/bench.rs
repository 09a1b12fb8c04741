//! `wheelopt bench`: median solve time, iterations and objective of the paper's cases.
//!
//! The cases are the request files under `examples/`, compiled in, so the benchmark needs no
//! working directory. Each case is solved `repeat` times and the median wall time of the whole
//! solve (guesses, solves, re-simulation) is reported. With `starts` = 1 that is one
//! single-threaded solve from the default guess; otherwise the multi-start runs its starts in
//! parallel on rayon's pool (0 = the default count).
use super::examples::SOLVE;
use super::solve::{DiscretizationMethod, SolveRequest};
use crate::config::Config;
use crate::search::Strategy;
use std::time::Instant;

/// The paper's cases as (name, request JSON).
pub const PAPER_CASES: [(&str, &str); 7] = [
    ("ex1 a=b=20", SOLVE[0].json),
    ("ex1 a=20 b=0", SOLVE[1].json),
    ("ex1 a=0 b=20", SOLVE[2].json),
    ("ex2 case1", SOLVE[3].json),
    ("ex2 case2", SOLVE[4].json),
    ("ex2 case3", SOLVE[5].json),
    ("ex3 a=b=10", SOLVE[6].json),
];

/// One benchmarked case.
#[derive(Debug, Clone, serde::Serialize)]
pub struct BenchRow {
    /// Case name.
    pub case: String,
    /// Final status.
    pub status: String,
    /// Median wall time of one solve (ms).
    pub median_ms: f64,
    /// Fastest solve (ms).
    pub min_ms: f64,
    /// Interior-point iterations of the winning start.
    pub iterations: usize,
    /// The median wall time over the iterations of every start and polishing leg (µs): with
    /// one start, what an iteration costs, whatever the number of iterations.
    pub us_per_iteration: f64,
    /// Starts run and the winner's name.
    pub starts: usize,
    /// Name of the winning start.
    pub winner: String,
    /// z(N).
    pub objective: f64,
    /// t_f (s).
    pub t_f: f64,
    /// E_optimal (J).
    pub e_optimal: f64,
}

/// Runs every paper case `repeat` times, with `discretization` in place of the files' own.
pub fn run(
    repeat: usize,
    starts: usize,
    discretization: Option<DiscretizationMethod>,
) -> Result<Vec<BenchRow>, String> {
    let repeat = repeat.max(1);
    let ceiling = Config::default().time_limit_ceiling();
    let mut rows = Vec::new();
    for (name, text) in PAPER_CASES {
        let mut req: SolveRequest =
            serde_json::from_str(text).map_err(|e| format!("{name}: {e}"))?;
        if let Some(method) = discretization {
            req.discretization.method = method;
        }
        let (problem, settings) = req
            .to_problem(ceiling)
            .map_err(|e| format!("{name}: {e}"))?;
        let mut times = Vec::with_capacity(repeat);
        let mut last = None;
        for _ in 0..repeat {
            let t0 = Instant::now();
            let p = if starts == 1 {
                crate::search::solve_one(&problem, settings.clone(), None)
            } else {
                crate::search::solve(&problem, &settings, &Strategy::starts(starts))
            }
            .map_err(|e| e.to_string())?;
            times.push(t0.elapsed().as_secs_f64() * 1e3);
            last = Some(p);
        }
        let p = last.ok_or("no run")?;
        times.sort_by(f64::total_cmp);
        let median_ms = times[times.len() / 2];
        rows.push(BenchRow {
            case: (*name).into(),
            status: super::status::Status::from(p.status).name().into(),
            median_ms,
            min_ms: times[0],
            iterations: p.solver.iterations,
            us_per_iteration: median_ms * 1e3 / p.solver.starts.total_iterations.max(1) as f64,
            starts: p.solver.starts.ran,
            winner: p.solver.starts.provenance.to_string(),
            objective: p.objective,
            t_f: p.t_f,
            e_optimal: p.e_optimal,
        });
    }
    Ok(rows)
}

/// The rows as a plain-text table.
pub fn table(rows: &[BenchRow]) -> String {
    let mut out = format!(
        "{:<14} {:<10} {:>10} {:>9} {:>6} {:>7} {:>12} {:>9} {:>9} {:>6}  {}\n",
        "case",
        "status",
        "median_ms",
        "min_ms",
        "iters",
        "us/it",
        "objective",
        "t_f",
        "E",
        "starts",
        "winner"
    );
    for r in rows {
        out += &format!(
            "{:<14} {:<10} {:>10.3} {:>9.3} {:>6} {:>7.2} {:>12.4} {:>9.4} {:>9.4} {:>6}  {}\n",
            r.case,
            r.status,
            r.median_ms,
            r.min_ms,
            r.iterations,
            r.us_per_iteration,
            r.objective,
            r.t_f,
            r.e_optimal,
            r.starts,
            r.winner
        );
    }
    out
}
