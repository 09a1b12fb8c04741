//! Multi-start: the problem is nonconvex, so one solve runs several diverse initial guesses in
//! parallel (on rayon's pool) and returns the best result.
//!
//! The family ([`FAMILY`]) mixes path shapes (the Hermite curve driven either way and with short or
//! long tangents, the straight segment), timings (slow, moderate and fast rest-to-rest profiles,
//! uniform periods) and weight homotopies (solve with the energy weight scaled, to the looser
//! [`HOMOTOPY_SIDE_TOLERANCE`], then re-solve the real problem from there). A solve with
//! `starts = n` runs the first n members that apply (a homotopy does not apply to a pure-time or
//! pure-energy problem, whose plan the weights' size cannot change), plus the caller's warm start
//! if there is one.
//!
//! With more than one start, the winner is then polished: for each factor of [`POLISH_FACTORS`],
//! the problem with the energy weight scaled by it is solved from the winner and the real problem
//! re-solved from that (both warm); a better result becomes the winner, for up to
//! [`POLISH_ROUNDS`] rounds. A pure-time problem is polished through side problems that weigh
//! energy too ([`PURE_TIME_POLISH_FACTORS`]); a pure-energy one is not polished. Escaping a
//! local optimum through a neighbouring problem this way is what continuation does across a
//! sweep's grid, within one solve.
//!
//! The winner is chosen by a total order that does not depend on which start finishes first:
//! optimal before feasible before anything else, then the lower objective z(N) (or, for plans that
//! are neither, the lower constraint violation), then the lower start index. Every start is itself
//! deterministic, so the same request gives the same plan bit for bit, whatever the thread count
//! or the load — unless the time limit or a cancellation cuts a start short.
use crate::guess::{DETOURS, RECIPES, Recipe, detours_apply, guess_from};
use crate::plan::{self, Plan, StartsReport};
use crate::problem::Problem;
use crate::solver::ipm::{NEIGHBOUR_MU_INIT, SettingsError};
use crate::solver::{Guess, Settings, Status};
use rayon::prelude::*;
use std::cmp::Ordering;
use std::sync::atomic::{AtomicU64, Ordering as AtomicOrdering};
use std::time::{Duration, Instant};

/// Energy-weight factors of the polishing homotopies.
pub const POLISH_FACTORS: [f64; 2] = [0.5, 2.0];
/// Most polishing rounds. One: over 120 random scenarios (seed 11 of `bench/iterations.py`'s
/// generator, default multi-start) a second round lowered 3 objectives, by at most 0.014%, and
/// none of the paper cases', while it took 7% of all iterations (36795 against 34116) and a
/// further two solves on the critical path whenever the first round had improved the plan.
/// Dropping polishing altogether left 25 of those 120 objectives higher, by up to 0.44%.
pub const POLISH_ROUNDS: usize = 1;

/// Polishing factors of a pure-time problem, whose energy weight is 0 and cannot be scaled: each
/// side problem weighs energy so that its energy term is this multiple of the time term at the
/// winner (α/β = factor · t_f/E). Over 2 × 60 random pure-time scenarios
/// (`bench/casadi_unseen.py`'s generator with α = 0, β = 20; seeds 5 and 23; default multi-start),
/// none of the 120 objectives rose; 42 and 39 fell, 11 and 3 by more than 0.1% (up to 0.75%), the
/// means by 0.076% and 0.031%, for 56% more iterations (48363 → 74967). 0.3 / 0.7 gave 11 and 3 by
/// more than 0.1%, means 0.075% / 0.030%; 0.5 / 1 12 and 2, 0.079% / 0.021%; 0.5 alone 9 and 2,
/// 0.065% / 0.016%. Example 1 pure time: 281.017 → 280.883 (CasADi's best start 280.918), its
/// default median 3.77–3.89 → 5.67–6.00 ms (three alternating runs of `wheelopt bench --repeat 31`,
/// 2026-12-17). Pure energy is not polished: the mirror image (β/α = factor · E/t_f, factors 0.3 /
/// 1 or 0.1 / 0.5) lowered 4 of 120 such objectives, by at most 0.013%.
pub const PURE_TIME_POLISH_FACTORS: [f64; 2] = [0.2, 0.7];

/// Tolerance of a homotopy start's first solve (the request's, where that is looser): its plan
/// only starts the real problem's solve, which then runs to the request's tolerance. Over 120
/// random scenarios each at seeds 11 and 23 (default multi-start), 1e-4 took 1.6% and 1.7% fewer
/// iterations than the full tolerance, with objective sums +0.001% and −0.006%. 1e-3 since
/// 2026-12-17: the homotopy start is the longest chain of solves on one thread, and with it the
/// longest chains over the paper's seven cases took 844 iterations instead of 942 (one run
/// each, which thread runs which start varies; Example 1, α = β = 20: 140 → 111; Example 3:
/// 170 → 128). Default medians in four alternating runs of `wheelopt bench --repeat 31`:
/// Example 1, α = β = 20, 5.48–5.86 → 4.88–5.07 ms; Example 2 case 2, 3.74–3.87 → 2.93–3.09 ms;
/// Example 3, 4.29–4.53 → 3.55–3.91 ms. The objectives stayed or fell except on Example 1,
/// α = β = 20 (793.170 instead of 793.065; CasADi's best start 793.823). Over 2 × 200
/// scenarios (seeds 23, 51): 112820 → 112216 iterations, 361 objectives the same, 15 lower, 24
/// higher (2 by more than 0.1%, at most 0.25%), the mean +0.0014%; on the 30 unseen scenarios of
/// `bench/casadi_unseen.py` still within 0.1% of CasADi's best or better on all 30. 1e-2 left 6
/// of the 400 higher by more than 0.1% (up to 0.44%).
pub const HOMOTOPY_SIDE_TOLERANCE: f64 = 1e-3;

/// Default number of starts.
pub const DEFAULT_STARTS: usize = 4;
/// Largest number of starts a request may ask for.
pub const MAX_STARTS: usize = 16;

/// One member of the multi-start family.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Start {
    /// A guess built from the request alone.
    Recipe(&'static Recipe),
    /// Solve with the energy weight multiplied by this factor from the default guess, then the
    /// real problem from that plan.
    Homotopy(f64),
}

impl Start {
    /// Name reported for the winning start.
    pub fn name(&self) -> String {
        match self {
            Start::Recipe(r) => r.name.to_string(),
            Start::Homotopy(f) => format!("homotopy-energy-x{f}"),
        }
    }

    fn applies(&self, problem: &Problem) -> bool {
        match self {
            Start::Recipe(_) => true,
            Start::Homotopy(_) => problem.weighs_time_and_energy(),
        }
    }
}

/// The family in order of preference.
pub const FAMILY: [Start; MAX_STARTS] = [
    Start::Recipe(&RECIPES[0]),
    Start::Recipe(&RECIPES[1]),
    Start::Homotopy(4.0),
    Start::Recipe(&RECIPES[2]),
    Start::Recipe(&RECIPES[3]),
    Start::Recipe(&RECIPES[4]),
    Start::Recipe(&RECIPES[5]),
    Start::Homotopy(0.5),
    Start::Recipe(&RECIPES[6]),
    Start::Recipe(&RECIPES[7]),
    Start::Recipe(&RECIPES[8]),
    Start::Recipe(&RECIPES[9]),
    Start::Homotopy(2.0),
    Start::Recipe(&RECIPES[10]),
    Start::Recipe(&RECIPES[11]),
    Start::Homotopy(0.25),
];

/// How a solve is started.
#[derive(Debug, Clone, Default)]
pub struct Strategy {
    /// Starts from the family; 0 means [`DEFAULT_STARTS`] without a warm start and none besides
    /// the warm start with one. At most [`MAX_STARTS`].
    pub starts: usize,
    /// A previous plan to start from (see [`crate::guess::warm`]); it runs first.
    pub warm: Option<Guess>,
    /// Most polishing rounds of the winner; `None` means [`POLISH_ROUNDS`]. A sweep asks for
    /// [`crate::sweep::SWEEP_POLISH_ROUNDS`], since its continuation re-solves each point from
    /// its neighbours' plans anyway.
    pub polish_rounds: Option<usize>,
}

impl Strategy {
    /// `starts` family members (0 = the default), no warm start.
    pub fn starts(starts: usize) -> Self {
        Self {
            starts,
            ..Self::default()
        }
    }

    fn family_count(&self) -> usize {
        match (self.starts, &self.warm) {
            (0, None) => DEFAULT_STARTS,
            (0, Some(_)) => 0,
            (n, Some(_)) => n.saturating_sub(1),
            (n, None) => n,
        }
        .min(MAX_STARTS)
    }
}

fn rank(p: &Plan) -> u8 {
    match p.status {
        Status::Optimal => 0,
        Status::Feasible => 1,
        _ => 2,
    }
}

/// The order of [`crate::multistart`]'s module header: `Less` means `a` is better.
pub fn compare(a: &Plan, b: &Plan) -> Ordering {
    rank(a).cmp(&rank(b)).then_with(|| {
        if rank(a) < 2 {
            a.objective.total_cmp(&b.objective)
        } else {
            a.solver
                .constraint_violation
                .total_cmp(&b.solver.constraint_violation)
        }
    })
}

/// The share of a time limit kept for the work after the last iteration (finishing the starts,
/// the fidelity integration, a figure, the response) for a horizon of `steps`: 2% of the limit,
/// at most 200 ms, plus 4 µs per step; at most half the limit. A 10 s limit at N = 40 leaves
/// 9.8 s of iterations; a 20 ms one at N = 2000 leaves 11.6 ms.
pub fn post_solve_reserve(limit: Duration, steps: usize) -> Duration {
    let per_step =
        Duration::from_micros(4).saturating_mul(u32::try_from(steps).unwrap_or(u32::MAX));
    ((limit / 50).min(Duration::from_millis(200)) + per_step).min(limit / 2)
}

/// Gives every thread of the current rayon pool (the one the starts run on) a workspace for a
/// problem of `steps` steps (at most [`crate::problem::MAX_STEPS`]; 0 for none), as
/// [`crate::solver::ipm::prewarm`] does for one thread: a server calls this once at start-up.
pub fn prewarm(steps: usize) {
    let steps = steps.min(crate::problem::MAX_STEPS);
    if steps == 0 {
        return;
    }
    let spec = crate::problem::ProblemSpec {
        steps,
        ..crate::problem::ProblemSpec::default()
    };
    if let Ok(problem) = Problem::new(spec) {
        rayon::broadcast(|_| crate::solver::ipm::prewarm(&problem));
    }
}

/// Settings for a start beginning `elapsed` into the solve: the same deadline for all.
fn remaining(settings: &Settings, started: Instant) -> Option<Settings> {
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
struct Pace(AtomicU64);

impl Pace {
    fn new() -> Self {
        Self(AtomicU64::new(u64::MAX))
    }

    /// [`remaining`], or `None` when less time is left than one iteration at this pace.
    fn remaining(&self, settings: &Settings, started: Instant) -> Option<Settings> {
        let s = remaining(settings, started)?;
        let pace = self.0.load(AtomicOrdering::Relaxed);
        (pace == u64::MAX || s.time_limit.as_nanos() >= u128::from(pace)).then_some(s)
    }

    /// Runs `work` and records its pace from the iterations of the plan it returns.
    fn measure(&self, work: impl FnOnce() -> Option<Plan>) -> Option<Plan> {
        let t0 = Instant::now();
        let plan = work();
        if let Some(p) = &plan {
            self.record(t0, p);
        }
        plan
    }

    /// Records the pace of `plan`, begun at `t0`.
    fn record(&self, t0: Instant, plan: &Plan) {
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
fn time_for_an_iteration(settings: &Settings, t0: Instant, first: &Plan) -> bool {
    let pace = nanos_per_iteration(t0, first);
    let left = settings.limit_from(Instant::now());
    !left.is_zero() && left.as_nanos() >= pace
}

fn run_start(problem: &Problem, settings: &Settings, start: &Start) -> Result<Plan, SettingsError> {
    match start {
        Start::Recipe(r) => plan::solve(problem, settings.clone(), Some(&guess_from(problem, r))),
        Start::Homotopy(factor) => {
            let mut spec = problem.spec().clone();
            spec.energy_weight *= factor;
            let Ok(side) = Problem::new(spec) else {
                // A scaled weight past the validation ceiling: fall back to the default guess.
                return plan::solve(problem, settings.clone(), None);
            };
            let t0 = Instant::now();
            let loose = Settings {
                tolerance: settings.tolerance.max(HOMOTOPY_SIDE_TOLERANCE),
                ..settings.clone()
            };
            let first = plan::solve(&side, loose, None)?;
            let mut rest = settings.clone();
            rest.time_limit = rest.time_limit.saturating_sub(t0.elapsed());
            if !time_for_an_iteration(&rest, t0, &first) {
                return Ok(first_as(problem, &first));
            }
            let guess = warm_from(problem, &first, NEIGHBOUR_MU_INIT);
            let mut p = plan::solve(problem, rest, Some(&guess))?;
            p.solver.iterations += first.solver.iterations;
            Ok(p)
        }
    }
}

/// The problem with the energy weight scaled by `factor` (for a pure-time problem, set by
/// `factor` as [`PURE_TIME_POLISH_FACTORS`] says) solved from `from`, then `problem` from that
/// plan; `None` when a step fails or the result is not better than `from`.
fn polish(problem: &Problem, settings: &Settings, from: &Plan, factor: f64) -> Option<Plan> {
    let mut spec = problem.spec().clone();
    if problem.weighs_time_and_energy() {
        spec.energy_weight *= factor;
    } else {
        // Pure time: energy weighed so that it is `factor` times the time term at `from`, in
        // weights normalised to β = 1 (the side problem is then the same whatever the size of
        // the request's β, as the plan is). E = 0 (no motion) leaves nothing to polish.
        let weight = factor * from.t_f / from.e_optimal;
        if !(weight.is_finite() && weight > 0.0) {
            return None;
        }
        spec.energy_weight = weight;
        spec.time_weight = 1.0;
    }
    let side = Problem::new(spec).ok()?;
    let t0 = Instant::now();
    let a = plan::solve(
        &side,
        settings.clone(),
        Some(&warm_from(&side, from, NEIGHBOUR_MU_INIT)),
    )
    .ok()?;
    if !time_for_an_iteration(settings, t0, &a) {
        return None;
    }
    let mut b = plan::solve(
        problem,
        settings.clone(),
        Some(&warm_from(problem, &a, NEIGHBOUR_MU_INIT)),
    )
    .ok()?;
    b.solver.iterations += a.solver.iterations;
    Some(b)
}

/// A plan of another problem (differing in its weights) re-evaluated as a plan of `problem` (same
/// controls), unfinished. Its fidelity is left uncomputed, as for every start: only the winner's
/// is.
fn first_as(problem: &Problem, other: &Plan) -> Plan {
    let mut p = plan::reweighted(problem, other);
    p.status = Status::TimeLimit;
    p
}

/// A guess from `plan` (its controls and re-simulated states) with initial barrier `mu`.
pub fn warm_from(problem: &Problem, plan: &Plan, mu: f64) -> Guess {
    let states: Vec<[f64; 5]> = plan
        .trajectory
        .iter()
        .map(|s| [s.state[0], s.state[1], s.state[2], s.state[5], s.state[6]])
        .collect();
    let mut g = crate::guess::warm(problem, &plan.u, &plan.ts, Some(&states));
    g.mu_init = Some(mu);
    g
}

/// Solves `problem` by `strategy` and returns the best plan; its `solver.starts` says which
/// starts ran and which won. With `goal_heading_wrap`, the goal headings φ_F + 2πk for the three k
/// nearest the start heading are each solved so, and the best plan wins (ties: the smaller turn).
pub fn solve(
    problem: &Problem,
    settings: &Settings,
    strategy: &Strategy,
) -> Result<Plan, SettingsError> {
    // Bad settings fail before any work.
    let issues = settings.problems();
    if !issues.is_empty() {
        return Err(SettingsError(issues));
    }
    // The time limit bounds the answer, not only the iterations: keep a reserve for what follows
    // the last iteration (assembling plans, the fidelity check, a figure, the response).
    // The budget is also made an absolute deadline, which every solve below shares: the starts,
    // both legs of a homotopy or a polishing step, and the goal headings one after another.
    let started = Instant::now();
    let limit = settings.limit_from(started);
    let budget =
        (limit - post_solve_reserve(limit, problem.spec().steps)).max(Duration::from_micros(1));
    let settings = &Settings {
        time_limit: budget,
        deadline: Some(started + budget),
        ..settings.clone()
    };
    if problem.is_blocked() {
        // The start or the goal lies inside an inflated obstacle: no plan can exist.
        let mut p = plan::of_default_guess(problem, Status::Infeasible);
        p.solver.solve_time = started.elapsed();
        return Ok(p);
    }
    if !problem.spec().goal_heading_wrap {
        return solve_fixed(problem, settings, strategy);
    }
    let spec = problem.spec();
    let two_pi = 2.0 * std::f64::consts::PI;
    let k0 = ((spec.start.heading - spec.goal.heading) / two_pi).round();
    let mut best: Option<Plan> = None;
    for dk in [0.0, -1.0, 1.0] {
        let mut s = spec.clone();
        s.goal.heading = spec.goal.heading + (k0 + dk) * two_pi;
        s.goal_heading_wrap = false;
        let Ok(candidate) = Problem::new(s) else {
            continue;
        };
        let Some(left) = remaining(settings, started) else {
            break;
        };
        let p = solve_fixed(&candidate, &left, strategy)?;
        if best
            .as_ref()
            .is_none_or(|b| compare(&p, b) == Ordering::Less)
        {
            best = Some(p);
        }
    }
    match best {
        Some(mut p) => {
            p.solver.solve_time = started.elapsed();
            Ok(p)
        }
        None => solve_fixed(problem, settings, strategy),
    }
}

/// [`solve`] for the goal heading as given (the settings checked by [`solve`]).
fn solve_fixed(
    problem: &Problem,
    settings: &Settings,
    strategy: &Strategy,
) -> Result<Plan, SettingsError> {
    let started = Instant::now();
    // With obstacles across the way, the guesses passing them on either side come first.
    let detours: &[Recipe] = if detours_apply(problem) {
        &DETOURS
    } else {
        &[]
    };
    let family: Vec<Start> = detours
        .iter()
        .map(Start::Recipe)
        .chain(FAMILY.iter().copied())
        .filter(|s| s.applies(problem))
        .take(strategy.family_count())
        .collect();
    let pace = Pace::new();
    let mut names: Vec<String> = Vec::new();
    let mut results: Vec<Option<Plan>> = Vec::new();
    if let Some(w) = &strategy.warm {
        names.push("warm".into());
        let t0 = Instant::now();
        let p = plan::solve(problem, settings.clone(), Some(w))?;
        pace.record(t0, &p);
        results.push(Some(p));
    }
    names.extend(family.iter().map(Start::name));
    let family_results: Vec<Option<Plan>> = if problem.has_objective() {
        family
            .par_iter()
            .map(|start| {
                let s = pace.remaining(settings, started)?;
                pace.measure(|| run_start(problem, &s, start).ok())
            })
            .collect()
    } else {
        // Without an objective every converged plan is optimal and the first one wins the tie
        // (all are `feasible` with z = 0): run the starts one at a time and stop there.
        let mut out = Vec::new();
        let mut done = results
            .iter()
            .flatten()
            .any(|p| plan::converged(problem, p.status));
        for start in &family {
            if done {
                break;
            }
            let p = pace
                .remaining(settings, started)
                .and_then(|s| pace.measure(|| run_start(problem, &s, start).ok()));
            done = p
                .as_ref()
                .is_some_and(|p| plan::converged(problem, p.status));
            out.push(p);
        }
        out
    };
    results.extend(family_results);
    let mut best: Option<(usize, &Plan)> = None;
    let mut report = StartsReport::default();
    for (i, p) in results.iter().enumerate() {
        let Some(p) = p else { continue };
        report.ran += 1;
        report.total_iterations += p.solver.iterations;
        if plan::converged(problem, p.status) {
            report.converged += 1;
        }
        if best.is_none_or(|(_, b)| compare(p, b) == Ordering::Less) {
            best = Some((i, p));
        }
    }
    let (winner, plan) = match best {
        Some((i, p)) => (i, p.clone()),
        // Every start was skipped by the deadline: one default start of a millisecond past it
        // still returns a plan.
        None => {
            let mut s = settings.clone();
            s.time_limit = Duration::from_millis(1);
            s.deadline = None;
            report.ran = 1;
            names.insert(0, FAMILY[0].name());
            (0, plan::solve(problem, s, None)?)
        }
    };
    report.winner = winner;
    report.winner_name = names.get(winner).cloned().unwrap_or_default();
    let mut plan = plan;
    let factors: &[f64] = if problem.weighs_time_and_energy() {
        &POLISH_FACTORS
    } else if problem.weighs_time_only() {
        &PURE_TIME_POLISH_FACTORS
    } else {
        &[]
    };
    if !factors.is_empty() && report.ran > 1 {
        for _ in 0..strategy.polish_rounds.unwrap_or(POLISH_ROUNDS) {
            let tries: Vec<Option<Plan>> = factors
                .par_iter()
                .map(|&f| {
                    let s = pace.remaining(settings, started)?;
                    pace.measure(|| polish(problem, &s, &plan, f))
                })
                .collect();
            let mut improved = false;
            for (f, p) in factors.iter().zip(tries) {
                let Some(mut p) = p else { continue };
                report.total_iterations += p.solver.iterations;
                if compare(&p, &plan) == Ordering::Less
                    && p.objective < plan.objective - 1e-9 * plan.objective.abs().max(1.0)
                {
                    report.winner_name = format!("{}+polish-x{f}", report.winner_name);
                    p.solver.starts = report.clone();
                    plan = p;
                    improved = true;
                }
            }
            if !improved {
                break;
            }
        }
    }
    plan.solver.solve_time = started.elapsed();
    plan.solver.starts = report;
    // Fidelity for the winner only (each start's plan skips it).
    Ok(plan::with_fidelity(problem, plan))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::problem::ProblemSpec;

    #[test]
    fn prewarming_leaves_a_workspace_of_that_horizon_in_every_thread_of_the_pool() {
        use crate::solver::ipm::pooled_bytes;
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(2)
            .build()
            .unwrap();
        let kept = || pool.broadcast(|_| pooled_bytes());
        assert_eq!(kept(), [0, 0]);
        pool.install(|| prewarm(0));
        assert_eq!(kept(), [0, 0]);
        // Past the largest horizon: that of the largest, about 10 MB.
        pool.install(|| prewarm(usize::MAX));
        for bytes in kept() {
            assert!((8 << 20..16 << 20).contains(&bytes), "{bytes}");
        }
        // A smaller solve on such a thread takes the kept workspace and gives it back, its
        // buffers still that large (only the per-stage rows past its horizon are freed).
        let problem = Problem::new(ProblemSpec::default()).unwrap();
        let p = pool.install(|| plan::solve(&problem, Settings::default(), None).unwrap());
        assert_eq!(p.status, Status::Optimal);
        for bytes in kept() {
            assert!(bytes >= 8 << 20, "{bytes}");
        }
    }

    #[test]
    fn a_second_leg_needs_time_for_an_iteration_at_the_first_legs_pace() {
        let problem = Problem::new(ProblemSpec::default()).unwrap();
        let mut first = plan::of_default_guess(&problem, Status::TimeLimit);
        first.solver.iterations = 9;
        let t0 = Instant::now();
        std::thread::sleep(Duration::from_millis(20));
        // At least 2 ms per iteration so far.
        let within = |limit: Duration| Settings {
            time_limit: limit,
            ..Settings::default()
        };
        assert!(!time_for_an_iteration(
            &within(Duration::from_millis(1)),
            t0,
            &first
        ));
        assert!(time_for_an_iteration(
            &within(Duration::from_secs(3600)),
            t0,
            &first
        ));
        // A deadline already passed leaves no time, whatever the limit.
        let passed = Settings {
            deadline: Some(Instant::now()),
            ..within(Duration::from_secs(3600))
        };
        assert!(!time_for_an_iteration(&passed, t0, &first));
    }

    #[test]
    fn no_solve_begins_with_less_time_left_than_an_iteration_at_the_pace_so_far() {
        let within = |limit: Duration| Settings {
            time_limit: limit,
            ..Settings::default()
        };
        let pace = Pace::new();
        let started = Instant::now();
        assert!(
            pace.remaining(&within(Duration::from_millis(1)), started)
                .is_some(),
            "with nothing measured, any time left will do"
        );
        // A plan of 9 iterations that took at least 20 ms: at least 2 ms per iteration.
        let problem = Problem::new(ProblemSpec::default()).unwrap();
        let mut p = plan::of_default_guess(&problem, Status::TimeLimit);
        p.solver.iterations = 9;
        let t0 = Instant::now();
        std::thread::sleep(Duration::from_millis(20));
        pace.record(t0, &p);
        assert!(pace.0.load(AtomicOrdering::Relaxed) >= 2_000_000);
        let started = Instant::now();
        assert!(
            pace.remaining(&within(Duration::from_millis(1)), started)
                .is_none()
        );
        let s = pace.remaining(&within(Duration::from_secs(3600)), started);
        assert!(s.is_some_and(|s| s.time_limit > Duration::from_secs(3599)));
        // A faster solve lowers the pace; a slower one leaves it.
        let before = pace.0.load(AtomicOrdering::Relaxed);
        pace.record(Instant::now(), &p);
        let fast = pace.0.load(AtomicOrdering::Relaxed);
        assert!(fast < before);
        let t0 = Instant::now();
        std::thread::sleep(Duration::from_millis(5));
        pace.record(t0, &p);
        assert_eq!(pace.0.load(AtomicOrdering::Relaxed), fast);
    }
}
