//! Sweeps: one solve per (scenario, energy weight, time weight), in parallel across the cores,
//! reported in that nesting order whatever order they finish in.
use crate::plan::{self, Plan};
use crate::problem::Problem;
use crate::solver::Settings;
use rayon::prelude::*;

/// One point to solve.
#[derive(Debug, Clone)]
pub struct SweepTask {
    /// Scenario index.
    pub scenario: usize,
    /// α.
    pub energy_weight: f64,
    /// β.
    pub time_weight: f64,
    /// The validated problem.
    pub problem: Problem,
}

/// Solves every task on rayon's pool; `on_point(index, task, plan)` is called as each finishes
/// (from worker threads) and may return `false` to stop the remaining points. Returns the plans in
/// task order (`None` for points skipped after a stop).
pub fn run<F>(tasks: &[SweepTask], settings: &Settings, on_point: F) -> Vec<Option<Plan>>
where
    F: Fn(usize, &SweepTask, &Plan) -> bool + Sync,
{
    let stop = std::sync::atomic::AtomicBool::new(false);
    tasks
        .par_iter()
        .enumerate()
        .map(|(i, task)| {
            if stop.load(std::sync::atomic::Ordering::Relaxed) || settings.cancelled() {
                return None;
            }
            let plan = plan::solve(&task.problem, settings.clone(), None).ok()?;
            if !on_point(i, task, &plan) {
                stop.store(true, std::sync::atomic::Ordering::Relaxed);
            }
            Some(plan)
        })
        .collect()
}
