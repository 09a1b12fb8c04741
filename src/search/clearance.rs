//! Obstacle clearance between the samples. The NLP keeps every obstacle clear at ten points a
//! period; between them the motion can cut a chord into an inflated obstacle (millimetres with
//! long periods). The winner is re-solved from itself with the clearance raised by what its
//! accurately integrated motion lacks, until that motion keeps clear to [`MARGIN_TOLERANCE`].
use super::budget::Pace;
use super::{solve_one, warm_from};
use crate::plan::{self, Plan};
use crate::problem::Problem;
use crate::solver::Settings;
use crate::solver::ipm::NEIGHBOUR_MU_INIT;
use std::time::Instant;

/// How far the accurately integrated motion may enter an inflated obstacle: 1e-6 m.
pub const MARGIN_TOLERANCE: f64 = 1e-6;

/// Most re-solves with a raised clearance: each closes most of the shortfall (the chords move
/// little once the plan hugs the obstacle), so a fourth is rarely needed.
pub const CLEARANCE_ROUNDS: usize = 4;

/// Each round raises the clearance by the shortfall times this, so that a plan pressed against
/// the raised clearance keeps the real one.
const SHORTFALL_FACTOR: f64 = 1.25;

/// How a plan was solved: with the clearance raised by `by` (m) beyond its problem's, at the pace
/// and from the start of its search.
pub(super) struct Raised<'a> {
    pub pace: &'a Pace,
    pub started: Instant,
    pub by: f64,
}

/// `plan` (with its fidelity and margin computed, solved with the clearance raised by
/// `raised.by`) or, when its motion enters an inflated obstacle
/// by more than [`MARGIN_TOLERANCE`] between samples, the plan of the problem with the clearance
/// raised until it does not, as far as the rounds and the deadline allow.
pub(super) fn keep_clear(
    problem: &Problem,
    settings: &Settings,
    raised: Raised,
    mut plan: Plan,
) -> Plan {
    let Raised { pace, started, by } = raised;
    let mut raised = by;
    for _ in 0..CLEARANCE_ROUNDS {
        let short = match plan.obstacle_margin {
            Some(m) if m < -MARGIN_TOLERANCE && plan::converged(problem, plan.status) => -m,
            _ => break,
        };
        raised += short * SHORTFALL_FACTOR + MARGIN_TOLERANCE;
        let mut spec = problem.spec().clone();
        spec.clearance += raised;
        let Ok(tight) = Problem::new(spec) else { break };
        let Some(s) = pace.remaining(settings, started) else {
            break;
        };
        if tight.is_blocked() {
            break;
        }
        let warm = warm_from(&tight, &plan, NEIGHBOUR_MU_INIT);
        let Some(p) = pace.measure(|| solve_one(&tight, s, Some(&warm)).ok()) else {
            break;
        };
        if !plan::converged(&tight, p.status) {
            break;
        }
        let mut next = plan::with_fidelity(problem, plan::re_evaluated(problem, &p));
        next.solver.iterations += plan.solver.iterations;
        next.solver.starts = plan.solver.starts.clone();
        next.solver.starts.total_iterations += p.solver.iterations;
        plan = next;
    }
    plan
}
