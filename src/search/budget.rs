//! The time budget of a multi-start: the reserve kept for the work after the last iteration,
//! the deadline every start shares, and the pace below which no solve is begun.
use crate::model::Discretization;
use crate::plan::Plan;
use crate::problem::Problem;
use crate::solver::Settings;
use std::sync::atomic::{AtomicU64, Ordering as AtomicOrdering};
use std::time::{Duration, Instant};

/// The share of a time limit kept for the work after the last iteration (re-simulating the
/// starts' plans, the fidelity integration, a figure, the response) for `problem`: 2% of the
/// limit, at most 200 ms, plus per step [`RESERVE_PER_STEP`], [`RESERVE_PER_OBSTACLE_STEP`] per
/// obstacle and, with RK4, [`RESERVE_PER_SUBSTEP`] per substep; at most the whole limit. A 20 ms
/// limit at N = 2000 leaves 11.6 ms of iterations on the Taylor and exact models without
/// obstacles, and none with RK4 of 32 substeps, whose re-simulation alone takes about 12 ms.
pub fn post_solve_reserve(limit: Duration, problem: &Problem) -> Duration {
    let spec = problem.spec();
    let per_step = RESERVE_PER_STEP
        + match spec.discretization {
            Discretization::Rk4 { substeps } => {
                RESERVE_PER_SUBSTEP.saturating_mul(u32::try_from(substeps).unwrap_or(u32::MAX))
            }
            Discretization::Exact | Discretization::Taylor2 => Duration::ZERO,
        };
    let obstacles = u32::try_from(spec.obstacles.len()).unwrap_or(u32::MAX);
    let per_step = per_step + RESERVE_PER_OBSTACLE_STEP.saturating_mul(obstacles);
    let steps = u32::try_from(spec.steps).unwrap_or(u32::MAX);
    ((limit / 50).min(Duration::from_millis(200)) + per_step.saturating_mul(steps)).min(limit)
}

/// Reserve per step for the work after the last iteration on any model: the re-simulation, the
/// fidelity check and the response.
pub const RESERVE_PER_STEP: Duration = Duration::from_micros(4);

/// Further reserve per step and obstacle: the fidelity check samples the motion every half
/// millimetre near an obstacle, and each start's clearance is re-measured.
pub const RESERVE_PER_OBSTACLE_STEP: Duration = Duration::from_micros(2);

/// Further reserve per step and RK4 substep: each substep of the re-simulation takes about
/// 0.18 µs.
pub const RESERVE_PER_SUBSTEP: Duration = Duration::from_nanos(350);

/// Gives every thread of the current rayon pool (the one the starts run on) a workspace for a
/// problem of `steps` steps (at most [`crate::problem::MAX_STEPS`]; 0 for none) with as many
/// obstacles as the limits accept there, as [`crate::solver::ipm::prewarm`] does for one thread:
/// a server calls this once at start-up.
pub fn prewarm(steps: usize) {
    use crate::problem::{MAX_OBSTACLE_STEPS, MAX_OBSTACLES, Obstacle, ProblemSpec};
    let steps = steps.min(crate::problem::MAX_STEPS);
    if steps == 0 {
        return;
    }
    // Far from the default start and goal: only their number of constraint rows matters.
    let obstacles = (0..(MAX_OBSTACLE_STEPS / steps).min(MAX_OBSTACLES))
        .map(|i| Obstacle {
            x: 1e3,
            y: 10.0 * i as f64,
            radius: 1.0,
        })
        .collect();
    let spec = ProblemSpec {
        steps,
        obstacles,
        ..ProblemSpec::default()
    };
    if let Ok(problem) = Problem::new(spec) {
        rayon::broadcast(|_| crate::solver::ipm::prewarm(&problem));
    }
}

/// Settings for a start beginning `elapsed` into the solve: the same deadline for all.
pub(super) fn remaining(settings: &Settings, started: Instant) -> Option<Settings> {
    let left = settings
        .limit_from(started)
        .checked_sub(started.elapsed())?;
    (left > Duration::ZERO).then(|| Settings {
        time_limit: left,
        ..settings.clone()
    })
}

/// The least wall time per iteration (its setup counted as one more) that the solves of one
/// multi-start have taken so far. A solve is not begun with less time left than that: it could
/// not finish an iteration, and its setup would only delay the answer past the deadline.
pub(super) struct Pace(pub(super) AtomicU64);

impl Pace {
    pub(super) fn new() -> Self {
        Self(AtomicU64::new(u64::MAX))
    }

    /// [`remaining`], or `None` when less time is left than one iteration at this pace.
    pub(super) fn remaining(&self, settings: &Settings, started: Instant) -> Option<Settings> {
        let s = remaining(settings, started)?;
        let pace = self.0.load(AtomicOrdering::Relaxed);
        (pace == u64::MAX || s.time_limit.as_nanos() >= u128::from(pace)).then_some(s)
    }

    /// Runs `work` and records its pace from the iterations of the plan it returns.
    pub(super) fn measure(&self, work: impl FnOnce() -> Option<Plan>) -> Option<Plan> {
        let t0 = Instant::now();
        let plan = work();
        if let Some(p) = &plan {
            self.record(t0, p);
        }
        plan
    }

    /// Records the pace of `plan`, begun at `t0`.
    pub(super) fn record(&self, t0: Instant, plan: &Plan) {
        self.0.fetch_min(
            u64::try_from(nanos_per_iteration(t0, plan)).unwrap_or(u64::MAX),
            AtomicOrdering::Relaxed,
        );
    }
}

/// Wall time per iteration of `plan`, a solve begun at `t0`, its setup counted as one more (ns).
fn nanos_per_iteration(t0: Instant, plan: &Plan) -> u128 {
    t0.elapsed().as_nanos() / (plan.solver.iterations as u128 + 1)
}

/// Whether `settings` leave time for one iteration at the pace of `first`, a solve begun at `t0`
/// (its setup counted as an iteration): the second leg of a homotopy or a polishing step is not
/// begun otherwise, since its setup alone would carry the answer past the deadline.
pub(super) fn time_for_an_iteration(settings: &Settings, t0: Instant, first: &Plan) -> bool {
    let pace = nanos_per_iteration(t0, first);
    let left = settings.limit_from(Instant::now());
    !left.is_zero() && left.as_nanos() >= pace
}
