//! What a solve that reaches no plan answers: a goal proven out of reach is answered before any
//! solve; after every start failed, the closest approach ([`Closest`]) either certifies the goal
//! out of reach near the plans found, or reaches it, and the problem is re-solved from there.
use super::budget::{Pace, remaining};
use super::{solve_one, warm_from};
use crate::guess::default_guess;
use crate::plan::{self, Plan, Reason};
use crate::problem::{Closest, Problem};
use crate::solver::ipm::NEIGHBOUR_MU_INIT;
use crate::solver::{Guess, Settings, Solver, Status};
use std::time::Instant;

/// A closest approach certifies the goal out of reach only with a penalty this many times what
/// the tolerances allow, clear of the solver's own tolerance.
const CERTAIN: f64 = 4.0;

/// The answer for a goal the reach bound puts out of reach, if it does.
pub(super) fn unreachable(problem: &Problem) -> Option<Plan> {
    let reach = problem.reach();
    if !reach.rules_out(problem.spec().tol_position) {
        return None;
    }
    let mut p = plan::of_default_guess(problem, Status::Infeasible);
    p.reason = Some(Reason::Unreachable);
    p.reach = Some(reach);
    Some(p)
}

/// `plan` as [`after_failure`] starts from: a plan that failed numerically gets its reach.
pub(super) fn as_it_is(problem: &Problem, mut plan: Plan) -> Plan {
    if plan.status == Status::NumericalError {
        plan.reach = Some(problem.reach());
    }
    plan
}

/// `plan`, the best of a solve whose every start failed numerically, or what the closest
/// approach shows instead: a plan re-solved from a closest approach that reaches the goal, or
/// the closest approach itself, `infeasible`, when it certifies the goal out of reach.
pub(super) fn after_failure(
    problem: &Problem,
    settings: &Settings,
    pace: &Pace,
    started: Instant,
    mut plan: Plan,
) -> Plan {
    if plan.status != Status::NumericalError {
        return plan;
    }
    plan.reach = Some(problem.reach());
    let closest = Closest::new(problem);
    let guesses = [
        warm_from(problem, &plan, NEIGHBOUR_MU_INIT),
        default_guess(problem),
    ];
    let mut nearest: Option<(f64, Plan)> = None;
    for guess in &guesses {
        let Some(s) = pace.remaining(settings, started) else {
            break;
        };
        let Some((penalty, approach)) = approach(problem, &closest, s, guess) else {
            continue;
        };
        plan.solver.starts.total_iterations += approach.solver.iterations;
        if penalty <= closest.tolerated() {
            // It reaches the goal: the real problem, from there.
            let Some(s) = remaining(settings, started) else {
                break;
            };
            let warm = warm_from(problem, &approach, NEIGHBOUR_MU_INIT);
            if let Ok(p) = solve_one(problem, s, Some(&warm))
                && matches!(p.status, Status::Optimal | Status::Feasible)
            {
                let mut starts = plan.solver.starts.clone();
                starts.total_iterations += p.solver.iterations;
                starts.converged += usize::from(plan::converged(problem, p.status));
                let mut p = plan::with_fidelity(problem, p);
                p.solver.starts = starts;
                p.solver.solve_time = started.elapsed();
                return p;
            }
        } else if nearest.as_ref().is_none_or(|(best, _)| penalty < *best) {
            nearest = Some((penalty, approach));
        }
    }
    match nearest {
        Some((penalty, approach)) if penalty > CERTAIN * closest.tolerated() => {
            let starts = plan.solver.starts.clone();
            let mut p = plan::with_fidelity(problem, approach);
            p.status = Status::Infeasible;
            p.reason = Some(Reason::OutOfReach);
            p.reach = plan.reach;
            p.solver.starts = starts;
            p.solver.solve_time = started.elapsed();
            p
        }
        _ => plan,
    }
}

/// The closest approach from `guess`, re-simulated, with its penalty, when the solve converged.
fn approach(
    problem: &Problem,
    closest: &Closest,
    settings: Settings,
    guess: &Guess,
) -> Option<(f64, Plan)> {
    let mut solver = Solver::new(closest, settings).ok()?;
    let sol = solver.solve(guess);
    if sol.status != Status::Optimal {
        return None;
    }
    let p = plan::finish(problem, sol);
    let s = p.trajectory.last()?.state;
    let penalty = closest.penalty(&[s[0], s[1], s[2], s[5], s[6]].into());
    penalty.is_finite().then_some((penalty, p))
}
