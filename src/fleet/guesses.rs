//! A robot's guesses among the robots planned before it, and their solves side by side.
use super::closest;
use crate::plan::{self, Plan};
use crate::problem::Problem;
use crate::search::{self, Strategy};
use crate::solver::ipm::NEIGHBOUR_MU_INIT;
use crate::solver::{Guess, Settings};
use rayon::prelude::*;

/// Factors by which a guess may be slowed down: the same path, later at every point.
const STRETCHES: [f64; 7] = [1.0, 1.25, 1.5, 2.0, 2.5, 3.0, 4.0];

/// The least distance of `mine` from the motions of `others` (∞ without any).
fn least_distance(mine: &[[f64; 3]], others: &[&[[f64; 3]]]) -> f64 {
    others
        .iter()
        .map(|o| closest(mine, o).1)
        .fold(f64::INFINITY, f64::min)
}

/// Lateral offsets of the via points of the detour guesses, in separations from the midpoint
/// of the start–goal segment, each to either side.
const DETOURS: [f64; 2] = [1.0, 2.0];

/// The positions of guess `g` of `problem` at its samples, on the plans' clock.
fn guess_motion(problem: &Problem, g: &Guess) -> Vec<[f64; 3]> {
    let mut t = problem.spec().start_time;
    let mut out = Vec::with_capacity(g.x.len());
    for (k, x) in g.x.iter().enumerate() {
        out.push([t, x[0], x[1]]);
        t += g.u.get(k).map_or(0.0, |u| u[2]);
    }
    out
}

/// Guesses for robot `problem` among `others`, in order of preference: `base` (its plan alone,
/// or among fewer of the others), then detours through a via point beside the midpoint of its
/// start–goal segment, each as it is and slowed down by [`STRETCHES`] within the longest period;
/// the first two that keep `separation` from the others at their samples (or, short of two,
/// those that come nearest to it).
pub(super) fn guesses(
    problem: &Problem,
    base: &Plan,
    others: &[&[[f64; 3]]],
    separation: f64,
) -> Vec<Guess> {
    let spec = problem.spec();
    let states: Vec<[f64; 5]> = base
        .trajectory
        .iter()
        .map(|p| [p.state[0], p.state[1], p.state[2], p.state[5], p.state[6]])
        .collect();
    let mut shapes = vec![crate::guess::warm_at(
        problem,
        &base.u,
        &base.ts,
        &states,
        Some(NEIGHBOUR_MU_INIT),
    )];
    let (dx, dy) = (spec.goal.x - spec.start.x, spec.goal.y - spec.start.y);
    let len = dx.hypot(dy);
    if len > 0.0 {
        let mid = [
            (spec.start.x + spec.goal.x) / 2.0,
            (spec.start.y + spec.goal.y) / 2.0,
        ];
        for b in DETOURS {
            for side in [1.0, -1.0] {
                let off = side * b * separation / len;
                let point = [mid[0] - off * dy, mid[1] + off * dx];
                shapes.push(crate::guess::via(problem, point, 0.5));
            }
        }
    }
    let tmax = spec.sampling_period.max;
    let mut scored: Vec<(f64, Guess)> = Vec::new();
    for shape in &shapes {
        let longest = shape.u.iter().map(|u| u[2]).fold(0.0, f64::max);
        for s in STRETCHES {
            if s > 1.0 && s * longest > tmax {
                break;
            }
            let g = crate::guess::stretch(shape, s);
            let d = least_distance(&guess_motion(problem, &g), others);
            let clear = d >= separation;
            scored.push((d, g));
            if clear {
                // A slower copy of a shape that clears is not needed.
                break;
            }
        }
    }
    let clear: Vec<Guess> = scored
        .iter()
        .filter(|(d, _)| *d >= separation)
        .take(2)
        .map(|(_, g)| g.clone())
        .collect();
    if clear.len() == 2 {
        return clear;
    }
    scored.sort_by(|a, b| b.0.total_cmp(&a.0));
    clear
        .into_iter()
        .chain(scored.into_iter().map(|(_, g)| g))
        .take(2)
        .collect()
}

/// Most iterations of each solve from [`guesses`]: a solve that needs more is stalling or
/// still far off; it is continued once when it is the best there is, or when it leads the
/// converged plan by more than [`CONTINUE_GAIN`].
const GUESS_ITERATIONS: usize = 100;

/// Most iterations of a continued solve.
const CONTINUE_ITERATIONS: usize = 300;

/// How much lower than the best converged plan's objective (a fraction of it) an unfinished
/// solve must be to be continued.
const CONTINUE_GAIN: f64 = 0.02;

/// The most constraint violation an unfinished solve may have to be continued.
const CONTINUE_VIOLATION: f64 = 1e-2;

/// The solves of `problem` from each of `guesses`, side by side, each of at most `iterations`
/// ([`GUESS_ITERATIONS`] for the guesses, [`CONTINUE_ITERATIONS`] for a continued solve).
fn solve_each(
    problem: &Problem,
    guesses: Vec<Guess>,
    settings: &Settings,
    iterations: usize,
) -> Vec<Plan> {
    let settings = Settings {
        max_iterations: settings.max_iterations.min(iterations),
        ..settings.clone()
    };
    let plans: Vec<Option<Plan>> = guesses
        .into_par_iter()
        .map(|g| {
            // A guess that breaks down is answered by the next round or the search in space
            // and time, not by solves from its closest approach.
            let quick = Strategy {
                starts: 0,
                warm: Some(g),
                polish_rounds: Some(1),
                quick_failure: true,
            };
            search::solve(problem, &settings, &quick).ok()
        })
        .collect();
    plans.into_iter().flatten().collect()
}

/// The best of `plans` by [`search::compare`] (ties: the first).
fn best_of(plans: impl IntoIterator<Item = Plan>) -> Option<Plan> {
    plans.into_iter().reduce(|best, p| {
        if search::compare(&p, &best).is_lt() {
            p
        } else {
            best
        }
    })
}

/// The best plan of `problem` from `guesses` ([`solve_each`]): the best solve, or, when none
/// converged, the best continued from where it stopped (unless it broke down); an unfinished
/// solve that leads a converged one by [`CONTINUE_GAIN`] is continued too, and wins if it
/// converges lower. A `long` solve (from a way found in space and time, far from the others'
/// plans) has [`CONTINUE_ITERATIONS`] from the start: restarted, it would lose its multipliers.
pub(super) fn solve_from(
    problem: &Problem,
    guesses: Vec<Guess>,
    settings: &Settings,
    long: bool,
) -> Option<Plan> {
    let first = if long {
        CONTINUE_ITERATIONS
    } else {
        GUESS_ITERATIONS
    };
    let mut plans = solve_each(problem, guesses, settings, first);
    let at = (0..plans.len()).reduce(|b, i| {
        if search::compare(&plans[i], &plans[b]).is_lt() {
            i
        } else {
            b
        }
    })?;
    let best = plans.swap_remove(at);
    let converged = |p: &Plan| plan::converged(problem, p.status);
    let go_on = |p: &Plan| {
        solve_each(
            problem,
            vec![search::warm_from(problem, p, NEIGHBOUR_MU_INIT)],
            settings,
            CONTINUE_ITERATIONS,
        )
    };
    if !converged(&best) {
        // A solve that broke down (a failed line search, a local infeasibility) breaks down
        // again when continued from where it stopped.
        if best.status == crate::solver::Status::NumericalError {
            return Some(best);
        }
        return go_on(&best).into_iter().next().or(Some(best));
    }
    let ahead = plans
        .iter()
        .filter(|p| {
            !converged(p)
                && p.solver.constraint_violation <= CONTINUE_VIOLATION
                && p.objective < best.objective - CONTINUE_GAIN * best.objective.abs()
        })
        .min_by(|a, b| a.objective.total_cmp(&b.objective));
    match ahead {
        Some(p) => best_of(std::iter::once(best).chain(go_on(p))),
        None => Some(best),
    }
}
