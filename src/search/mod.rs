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
//! energy too ([`PURE_TIME_POLISH_FACTORS`]), a pure-energy one through side problems that weigh
//! time too ([`PURE_ENERGY_POLISH_FACTORS`]). Escaping a
//! local optimum through a neighbouring problem this way is what continuation does across a
//! sweep's grid, within one solve.
//!
//! A horizon of more than [`REFINE_ABOVE`] steps is solved coarse first ([`refine`]): the whole
//! multi-start on a horizon of at most [`COARSE_STEPS`], then the real problem from that plan with
//! each coarse step split into equal fine ones.
//!
//! With obstacles, a winner whose motion cuts into an inflated obstacle between the samples the
//! NLP constrains is re-solved with the clearance raised by the shortfall ([`clearance`]).
//!
//! The winner is chosen by a total order that does not depend on which start finishes first:
//! optimal before feasible before anything else, then the lower objective z(N) (or, for plans that
//! are neither, the lower constraint violation), then the lower start index. Every start is itself
//! deterministic, so the same request gives the same plan bit for bit, whatever the thread count
//! or the load — unless the time limit or a cancellation cuts a start short.

mod budget;
mod clearance;
mod family;
mod polish;
mod refine;
#[cfg(test)]
mod tests;
mod verdict;

pub use budget::{post_solve_reserve, prewarm};
pub use clearance::{CLEARANCE_ROUNDS, MARGIN_TOLERANCE};
pub use family::{DEFAULT_STARTS, FAMILY, HOMOTOPY_SIDE_TOLERANCE, MAX_STARTS, Start, Strategy};
pub use polish::{
    POLISH_FACTORS, POLISH_ROUNDS, PURE_ENERGY_POLISH_FACTORS, PURE_TIME_POLISH_FACTORS,
};
pub use refine::{COARSE_STEPS, REFINE_ABOVE};

use crate::guess::{DETOURS, Recipe, default_guess, detours_apply};
use crate::plan::{self, Origin, Plan, Reason, StartsReport};
use crate::problem::{Problem, Timed};
use crate::solver::ipm::SettingsError;
use crate::solver::scaling::Scaled;
use crate::solver::{Guess, Settings, Solver, Status};
use budget::{Pace, remaining};
use family::run_start;
use rayon::prelude::*;
use std::cmp::Ordering;
use std::time::{Duration, Instant};

fn rank(p: &Plan) -> u8 {
    match p.status {
        Status::Optimal => 0,
        Status::Feasible => 1,
        _ => 2,
    }
}

/// The order of [`crate::search`]'s module header: `Less` means `a` is better.
pub fn compare(a: &Plan, b: &Plan) -> Ordering {
    compare_by(a, b, None)
}

/// How a plan's objective is judged where it is not its own: a coarse plan by the objective
/// of the fine motion it stands for.
type Judge<'a> = Option<&'a dyn Fn(&Plan) -> f64>;

/// [`compare`] with the objectives as `judge` gives them.
fn compare_by(a: &Plan, b: &Plan, judge: Judge) -> Ordering {
    rank(a).cmp(&rank(b)).then_with(|| {
        if rank(a) < 2 {
            match judge {
                Some(j) => j(a).total_cmp(&j(b)),
                None => a.objective.total_cmp(&b.objective),
            }
        } else {
            a.solver
                .constraint_violation
                .total_cmp(&b.solver.constraint_violation)
        }
    })
}

/// A plan of another problem (differing in its weights) re-evaluated as a plan of `problem` (same
/// controls), unfinished. Its fidelity is left uncomputed, as for every start: only the winner's
/// is.
fn first_as(problem: &Problem, other: &Plan) -> Plan {
    let mut p = plan::reweighted(problem, other);
    p.status = Status::TimeLimit;
    p.reason = Some(Reason::TimeLimit);
    p
}

/// A guess from `plan` (its controls and re-simulated states) with initial barrier `mu`.
pub fn warm_from(problem: &Problem, plan: &Plan, mu: f64) -> Guess {
    let states: Vec<[f64; 5]> = plan
        .trajectory
        .iter()
        .map(|s| [s.state[0], s.state[1], s.state[2], s.state[5], s.state[6]])
        .collect();
    crate::guess::warm_at(problem, &plan.u, &plan.ts, &states, Some(mu))
}

/// Solves `problem` from one guess, `guess` or the default guess when `None` (see [`solve`]
/// for the multi-start solve).
pub fn solve_one(
    problem: &Problem,
    settings: Settings,
    guess: Option<&Guess>,
) -> Result<Plan, SettingsError> {
    let (tolerance, max_iterations) = (settings.tolerance, settings.max_iterations);
    let default;
    let (guess, origin) = match guess {
        Some(g) => (g, Origin::Given),
        None => {
            default = default_guess(problem);
            (&default, Origin::Default)
        }
    };
    let mut sol = if problem.is_timed() {
        solve_timed(problem, settings, guess)?
    } else {
        match problem.scaling() {
            Some(s) => {
                let scaled = Scaled::new(problem, s);
                s.unscale(Solver::new(&scaled, settings)?.solve(&s.guess(guess)))
            }
            None => Solver::new(problem, settings)?.solve(guess),
        }
    };
    let raw = sol.status;
    if sol.u.iter().any(|c| !c.iter().all(|v| v.is_finite())) {
        // A broken-down solve reports the (finite) starting controls rather than garbage.
        sol.u.clone_from(&guess.u);
        sol.status = Status::NumericalError;
    }
    let mut plan = plan::finish(problem, sol);
    // A claim of `optimal` or `feasible` must hold for the re-simulated plan, not only for the
    // solver's iterate (whose dynamics may still have defects within its tolerance).
    let meets = plan.solver.constraint_violation <= tolerance.max(1e-8);
    if plan.status == Status::Infeasible {
        // The solver's local infeasibility proves nothing about the problem.
        plan.status = Status::NumericalError;
    }
    if meets && plan.status != Status::Optimal {
        // Whatever stopped the solve, a plan that meets every constraint is feasible.
        plan.status = Status::Feasible;
    }
    plan.reason = match plan.status {
        Status::Optimal => None,
        Status::Feasible if !problem.has_objective() => Some(Reason::NothingToOptimise),
        _ => Some(match raw {
            Status::IterationLimit => Reason::IterationLimit,
            Status::TimeLimit => Reason::TimeLimit,
            Status::Feasible if plan.solver.iterations >= max_iterations => Reason::IterationLimit,
            Status::Feasible => Reason::TimeLimit,
            Status::Optimal | Status::Infeasible | Status::NumericalError => Reason::NumericalError,
        }),
    };
    if matches!(plan.status, Status::Optimal | Status::Feasible) && !meets {
        plan.status = if plan.status == Status::Optimal {
            Status::NumericalError
        } else if plan.solver.iterations >= max_iterations {
            Status::IterationLimit
        } else {
            Status::TimeLimit
        };
    }
    plan.solver.starts = StartsReport {
        ran: 1,
        converged: usize::from(plan::converged(problem, plan.status)),
        winner: 0,
        provenance: origin.into(),
        total_iterations: plan.solver.iterations,
    };
    Ok(plan)
}

/// One solve of a problem with moving obstacles, with time as a state ([`Timed`]).
fn solve_timed(
    problem: &Problem,
    settings: Settings,
    guess: &Guess,
) -> Result<crate::solver::Solution, SettingsError> {
    use crate::solver::timed::{Solver, scaling::Scaled};
    let timed = Timed::new(problem);
    let guess = timed.guess(guess);
    let sol = match problem.scaling().map(Timed::scaling) {
        Some(s) => {
            let scaled = Scaled::new(&timed, s);
            let mut solver = Solver::new(&scaled, settings).map_err(|e| SettingsError(e.0))?;
            s.unscale(solver.solve(&s.guess(&guess)))
        }
        None => {
            let mut solver = Solver::new(&timed, settings).map_err(|e| SettingsError(e.0))?;
            solver.solve(&guess)
        }
    };
    Ok(timed.narrow(sol))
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
    let budget = (limit - post_solve_reserve(limit, problem)).max(Duration::from_micros(1));
    let settings = &Settings {
        time_limit: budget,
        deadline: Some(started + budget),
        ..settings.clone()
    };
    if problem.is_blocked() {
        // The start or the goal lies inside an inflated obstacle: no plan can exist.
        let mut p = plan::of_default_guess(problem, Status::Infeasible);
        let start = &problem.spec().start;
        p.reason = Some(if problem.margin_at(start.x, start.y, 0.0) < 0.0 {
            Reason::StartBlocked
        } else {
            Reason::GoalBlocked
        });
        p.solver.solve_time = started.elapsed();
        return Ok(p);
    }
    if let Some(mut p) = verdict::unreachable(problem) {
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

/// [`solve`] for the goal heading as given (the settings checked by [`solve`]). Among moving
/// obstacles the starts keep [`MOVING_ALLOWANCE`] more clearance than asked, so that the motion
/// between checkpoints seldom cuts into one; the plan is then judged by the clearance asked.
fn solve_fixed(
    problem: &Problem,
    settings: &Settings,
    strategy: &Strategy,
) -> Result<Plan, SettingsError> {
    let started = Instant::now();
    let pace = Pace::new();
    let raised = with_allowance(problem);
    let solved = raised.as_ref().unwrap_or(problem);
    let (plan, report, checked) = match refine::solve(solved, settings, strategy, started) {
        // The refined plan is not polished again: its coarse plan was, ranked by the fine
        // objective, and polishing on the fine horizon costs several fine solves.
        Some(refined) => {
            let plan = refined?;
            let report = plan.solver.starts.clone();
            (plan, report, false)
        }
        None => winner(solved, settings, strategy, &pace, started, None)?,
    };
    let (plan, checked, by) = match raised {
        Some(_) => (plan::re_evaluated(problem, &plan), false, MOVING_ALLOWANCE),
        None => (plan, checked, 0.0),
    };
    let clear = clearance::Raised {
        pace: &pace,
        started,
        by,
    };
    let quick = strategy.quick_failure;
    Ok(conclude(
        problem, settings, clear, plan, report, checked, quick,
    ))
}

/// How much more clearance than asked plans among moving obstacles are solved with at first
/// (m): about the depth the motion between checkpoints cuts into an obstacle that moves.
pub const MOVING_ALLOWANCE: f64 = 0.01;

/// `problem` with [`MOVING_ALLOWANCE`] more clearance, when it has moving obstacles and is not
/// blocked so.
fn with_allowance(problem: &Problem) -> Option<Problem> {
    if problem.spec().moving_obstacles.is_empty() {
        return None;
    }
    let mut spec = problem.spec().clone();
    spec.clearance += MOVING_ALLOWANCE;
    Problem::new(spec).ok().filter(|p| !p.is_blocked())
}

/// The best plan of the starts, polished, with their report, and whether its fidelity is known
/// already (the default guess's, when the deadline skipped every start): the multi-start without
/// what [`conclude`] adds.
fn winner(
    problem: &Problem,
    settings: &Settings,
    strategy: &Strategy,
    pace: &Pace,
    started: Instant,
    judge: Judge,
) -> Result<(Plan, StartsReport, bool), SettingsError> {
    let (origins, results) = run_starts(problem, settings, strategy, pace, started)?;
    let mut report = StartsReport::default();
    let mut best: Option<(usize, &Plan)> = None;
    for (i, p) in results.iter().enumerate() {
        let Some(p) = p else { continue };
        report.ran += 1;
        report.total_iterations += p.solver.iterations;
        if plan::converged(problem, p.status) {
            report.converged += 1;
        }
        if best.is_none_or(|(_, b)| compare_by(p, b, judge) == Ordering::Less) {
            best = Some((i, p));
        }
    }
    let checked = best.is_none();
    let (winner, origin, plan) = match best {
        Some((i, p)) => (i, origins.get(i).copied().unwrap_or_default(), p.clone()),
        // Every start was skipped by the deadline: the plan of the default guess, re-simulated,
        // is the answer (a solve begun now could not finish an iteration).
        None => {
            report.ran = 0;
            let plan = plan::of_default_guess(problem, Status::TimeLimit);
            (0, FAMILY[0].origin(), plan)
        }
    };
    report.winner = winner;
    report.provenance = origin.into();
    let mut plan = polish_winner(
        problem,
        settings,
        strategy,
        pace,
        started,
        plan,
        &mut report,
        judge,
    );
    plan.solver.starts = report.clone();
    Ok((plan, report, checked))
}

/// The winner `plan` with its starts' `report`, its fidelity (unless `checked` already), cleared
/// of obstacles between samples, and with what a failed solve answers instead
/// ([`verdict::after_failure`]; with `quick_failure`, the failed plan as it is).
fn conclude(
    problem: &Problem,
    settings: &Settings,
    raised: clearance::Raised,
    mut plan: Plan,
    report: StartsReport,
    checked: bool,
    quick_failure: bool,
) -> Plan {
    plan.solver.starts = report;
    // Fidelity for the winner only (each start's plan skips it; the default guess's has it).
    if !checked {
        plan = plan::with_fidelity(problem, plan);
    }
    let (pace, started) = (raised.pace, raised.started);
    let plan = clearance::keep_clear(problem, settings, raised, plan);
    let mut plan = if quick_failure {
        verdict::as_it_is(problem, plan)
    } else {
        verdict::after_failure(problem, settings, pace, started, plan)
    };
    plan.solver.solve_time = started.elapsed();
    plan
}

/// The starts of `strategy` (the warm start first), each with its origin: in parallel, or one
/// at a time until one converges when there is nothing to optimise. `None` for a start the
/// deadline skipped.
fn run_starts(
    problem: &Problem,
    settings: &Settings,
    strategy: &Strategy,
    pace: &Pace,
    started: Instant,
) -> Result<(Vec<Origin>, Vec<Option<Plan>>), SettingsError> {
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
    let mut origins: Vec<Origin> = Vec::new();
    let mut results: Vec<Option<Plan>> = Vec::new();
    if let Some(w) = &strategy.warm {
        origins.push(Origin::Warm);
        let t0 = Instant::now();
        let p = solve_one(problem, settings.clone(), Some(w))?;
        pace.record(t0, &p);
        results.push(Some(p));
    }
    origins.extend(family.iter().map(Start::origin));
    let run = |start: &Start| {
        let s = pace.remaining(settings, started)?;
        pace.measure(|| run_start(problem, &s, start).ok())
    };
    if problem.has_objective() {
        results.extend(family.par_iter().map(run).collect::<Vec<_>>());
        return Ok((origins, results));
    }
    // Without an objective every converged plan is optimal and the first one wins the tie (all
    // are `feasible` with z = 0): run the starts one at a time and stop there.
    let converged = |p: &Option<Plan>| {
        p.as_ref()
            .is_some_and(|p| plan::converged(problem, p.status))
    };
    let mut done = results.iter().any(converged);
    for start in &family {
        if done {
            break;
        }
        let p = run(start);
        done = converged(&p);
        results.push(p);
    }
    Ok((origins, results))
}

/// Polishes the winner ([`polish`]) for up to the strategy's rounds, while a round improves it.
#[allow(clippy::too_many_arguments)]
fn polish_winner(
    problem: &Problem,
    settings: &Settings,
    strategy: &Strategy,
    pace: &Pace,
    started: Instant,
    mut plan: Plan,
    report: &mut StartsReport,
    judge: Judge,
) -> Plan {
    let factors: &[f64] = if problem.weighs_time_and_energy() {
        &POLISH_FACTORS
    } else if problem.weighs_time_only() {
        &PURE_TIME_POLISH_FACTORS
    } else if problem.weighs_energy_only() {
        &PURE_ENERGY_POLISH_FACTORS
    } else {
        &[]
    };
    if factors.is_empty() || report.ran <= 1 {
        return plan;
    }
    for _ in 0..strategy.polish_rounds.unwrap_or(POLISH_ROUNDS) {
        let tries: Vec<Option<Plan>> = factors
            .par_iter()
            .map(|&f| {
                let s = pace.remaining(settings, started)?;
                pace.measure(|| polish::polish(problem, &s, &plan, f))
            })
            .collect();
        let mut improved = false;
        for (f, p) in factors.iter().zip(tries) {
            let Some(mut p) = p else { continue };
            report.total_iterations += p.solver.iterations;
            let objective = |p: &Plan| judge.map_or(p.objective, |j| j(p));
            let (new, old) = (objective(&p), objective(&plan));
            if compare_by(&p, &plan, judge) == Ordering::Less
                && new < old - 1e-9 * old.abs().max(1.0)
            {
                report.provenance.polished.push(*f);
                p.solver.starts = report.clone();
                plan = p;
                improved = true;
            }
        }
        if !improved {
            break;
        }
    }
    plan
}
