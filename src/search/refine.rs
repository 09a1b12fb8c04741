//! Long horizons, coarse first: a problem of more than [`REFINE_ABOVE`] steps is first solved
//! (by the whole multi-start, its plans ranked by the objective of the fine motion each stands
//! for) on a coarse horizon of at most [`COARSE_STEPS`] whose periods may be as long as the
//! groups of fine steps they stand for; each coarse step is then split into its group of equal
//! fine steps with the same wheel accelerations, which is the same motion, and the real problem
//! is solved from there. So a finer grid starts where a coarser one ended, and the fine solve,
//! one start from a near point, replaces the fine multi-start.
use super::budget::Pace;
use super::budget::remaining;
use super::{solve_one, warm_from, winner};
use crate::plan::{self, Origin, Plan};
use crate::problem::{Interval, Problem};
use crate::simulate::cost_terms;
use crate::solver::ipm::SettingsError;
use crate::solver::{Settings, Status};
use std::time::Instant;

/// Horizons above this many steps are solved coarse first (below, solving them directly ends
/// lower: Example 1 at N = 500, 788.477 against 788.800 refined).
pub const REFINE_ABOVE: usize = 500;

/// Most steps of the coarse horizon.
pub const COARSE_STEPS: usize = 250;

/// Initial barrier parameter of the fine solve: a split coarse optimum is nearer the fine one
/// than a neighbouring problem's plan is ([`crate::solver::ipm::NEIGHBOUR_MU_INIT`] took twice
/// the iterations).
pub const SPLIT_MU_INIT: f64 = 1e-5;

/// The share of the time budget the coarse solve may take; the fine solve has the rest.
const COARSE_SHARE: f64 = 0.5;

/// The coarse problem of `problem` and the number of fine steps each coarse step stands for, or
/// `None` where the horizon is short or the period bounds leave no coarse problem.
pub(super) fn coarse_of(problem: &Problem) -> Option<(Problem, Vec<usize>)> {
    let spec = problem.spec();
    let n = spec.steps;
    if n <= REFINE_ABOVE {
        return None;
    }
    let coarse = n.div_ceil(n.div_ceil(COARSE_STEPS));
    let (base, extra) = (n / coarse, n % coarse);
    let groups: Vec<usize> = (0..coarse).map(|k| base + usize::from(k < extra)).collect();
    let most = base + usize::from(extra > 0);
    let period = Interval {
        min: spec.sampling_period.min * most as f64,
        max: spec.sampling_period.max * base as f64,
    };
    if period.min >= period.max && extra > 0 {
        return None;
    }
    let mut s = spec.clone();
    s.steps = coarse;
    s.sampling_period = period;
    Problem::new(s).ok().map(|p| (p, groups))
}

/// The controls and periods of a coarse plan split into `groups` of equal fine steps.
fn split(coarse: &Plan, groups: &[usize]) -> (Vec<[f64; 2]>, Vec<f64>) {
    let mut u = Vec::new();
    let mut ts = Vec::new();
    for ((row, &t), &m) in coarse.u.iter().zip(&coarse.ts).zip(groups) {
        for _ in 0..m {
            u.push(*row);
            ts.push(t / m as f64);
        }
    }
    (u, ts)
}

/// The objective of `coarse` split into `groups` of fine steps, as `problem` counts it: the
/// running cost at the start of each fine step (the wheel speeds change at the constant
/// accelerations in between; the cost does not depend on the position).
fn fine_objective(problem: &Problem, coarse: &Plan, groups: &[usize]) -> f64 {
    let spec = problem.spec();
    let (alpha, beta) = (spec.energy_weight, spec.time_weight);
    let mut v = spec.start_wheel_speeds;
    let mut objective = 0.0;
    for ((u, &t), &m) in coarse.u.iter().zip(&coarse.ts).zip(groups) {
        let h = t / m as f64;
        for _ in 0..m {
            let (_, tt, ke) = cost_terms(problem, v, *u);
            objective += h * (alpha * (tt + ke) + beta);
            v = [v[0] + h * u[0], v[1] + h * u[1]];
        }
    }
    objective
}

/// Solves `problem` coarse first (see the module header), or `None` where that does not apply.
pub(super) fn solve(
    problem: &Problem,
    settings: &Settings,
    strategy: &super::Strategy,
    started: Instant,
) -> Option<Result<Plan, SettingsError>> {
    if strategy.warm.is_some() {
        return None;
    }
    let (coarse, groups) = coarse_of(problem)?;
    let left = remaining(settings, started)?;
    let share = left.time_limit.mul_f64(COARSE_SHARE);
    let first = Settings {
        time_limit: share,
        deadline: Some(Instant::now() + share),
        ..left
    };
    // The coarse winner alone: its fidelity, clearance and verdict are the fine plan's business.
    // Coarse plans are ranked by the fine motion they stand for: the coarse objective samples
    // each long period's running cost at its start alone.
    let judge = |p: &Plan| fine_objective(problem, p, &groups);
    let coarse_plan = match winner(
        &coarse,
        &first,
        strategy,
        &Pace::new(),
        Instant::now(),
        Some(&judge),
    ) {
        Ok((p, _, _)) => p,
        Err(e) => return Some(Err(e)),
    };
    let (u, ts) = split(&coarse_plan, &groups);
    let mut from = plan::simulated(problem, u, ts, Status::TimeLimit);
    from.reason = Some(plan::Reason::TimeLimit);
    let mut starts = coarse_plan.solver.starts.clone();
    starts.provenance = Origin::Refined(coarse.spec().steps).into();
    let Some(rest) = remaining(settings, started) else {
        from.solver.starts = starts;
        return Some(Ok(from));
    };
    let guess = warm_from(problem, &from, SPLIT_MU_INIT);
    let mut fine = match solve_one(problem, rest, Some(&guess)) {
        Ok(p) => p,
        Err(e) => return Some(Err(e)),
    };
    starts.ran += 1;
    starts.converged += usize::from(plan::converged(problem, fine.status));
    starts.total_iterations += fine.solver.iterations;
    fine.solver.iterations += coarse_plan.solver.iterations;
    fine.solver.starts = starts;
    Some(Ok(fine))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::problem::{ProblemSpec, example1};

    #[test]
    fn a_coarse_plan_split_into_its_groups_is_the_same_motion() {
        let spec = ProblemSpec {
            steps: 1999,
            ..example1()
        };
        let fine = Problem::new(spec).unwrap();
        let (coarse, groups) = coarse_of(&fine).unwrap();
        assert_eq!(groups.iter().sum::<usize>(), 1999);
        assert!(coarse.spec().steps <= COARSE_STEPS);
        assert_eq!(
            groups.iter().max().unwrap() - groups.iter().min().unwrap(),
            1
        );
        let guess = crate::plan::of_default_guess(&coarse, Status::TimeLimit);
        let (u, ts) = split(&guess, &groups);
        let split = plan::simulated(&fine, u, ts, Status::TimeLimit);
        let (a, b) = (
            guess.trajectory.last().unwrap().state,
            split.trajectory.last().unwrap().state,
        );
        for i in 0..7 {
            assert!(
                (a[i] - b[i]).abs() <= 1e-9 * a[i].abs().max(1.0),
                "{i}: {a:?} vs {b:?}"
            );
        }
        assert!((guess.t_f - split.t_f).abs() <= 1e-9);
        // The objective a coarse plan is judged by is the split plan's.
        let judged = fine_objective(&fine, &guess, &groups);
        assert!(
            (judged - split.objective).abs() <= 1e-9 * split.objective.abs(),
            "{judged} against {}",
            split.objective
        );
        assert!((judged - guess.objective).abs() > 1e-6 * guess.objective.abs());
        // Every split period keeps within the fine problem's bounds.
        let p = fine.spec().sampling_period;
        assert!(
            split
                .ts
                .iter()
                .all(|&t| t >= p.min - 1e-12 && t <= p.max + 1e-12)
        );
    }

    #[test]
    fn short_horizons_and_uneven_fixed_periods_are_solved_as_they_are() {
        let short = Problem::new(ProblemSpec {
            steps: REFINE_ABOVE,
            ..example1()
        })
        .unwrap();
        assert!(coarse_of(&short).is_none());
        let mut spec = ProblemSpec {
            steps: 1999,
            ..example1()
        };
        spec.sampling_period = Interval {
            min: 0.02,
            max: 0.02,
        };
        assert!(coarse_of(&Problem::new(spec).unwrap()).is_none());
    }
}
