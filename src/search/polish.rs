//! Polishing: the winner re-solved through a neighbouring problem (the energy weight scaled, or
//! for a pure-time or pure-energy problem the other weight set to a share of its term), kept
//! when that leads lower.
use super::budget::time_for_an_iteration;
use super::{solve_one, warm_from};
use crate::plan::Plan;
use crate::problem::Problem;
use crate::solver::Settings;
use crate::solver::ipm::NEIGHBOUR_MU_INIT;
use std::time::Instant;

/// Energy-weight factors of the polishing homotopies.
pub const POLISH_FACTORS: [f64; 2] = [0.5, 2.0];

/// Most polishing rounds: a second round rarely improves a plan and lengthens the critical path
/// by two solves.
pub const POLISH_ROUNDS: usize = 1;

/// Polishing factors of a pure-time problem, whose energy weight is 0 and cannot be scaled: each
/// side problem weighs energy so that its energy term is this multiple of the time term at the
/// winner (α/β = factor · t_f/E).
pub const PURE_TIME_POLISH_FACTORS: [f64; 2] = [0.2, 0.7];

/// Polishing factors of a pure-energy problem, the mirror image: each side problem weighs time
/// so that its time term is this multiple of the energy term at the winner (β/α = factor · E/t_f).
pub const PURE_ENERGY_POLISH_FACTORS: [f64; 2] = [1.0, 3.0];

/// The problem with the energy weight scaled by `factor` (for a pure-time or pure-energy
/// problem, the other weight set by `factor` as [`PURE_TIME_POLISH_FACTORS`] and
/// [`PURE_ENERGY_POLISH_FACTORS`] say) solved from `from`, then `problem` from that plan; `None`
/// when a step fails or the result is not better than `from`.
pub(super) fn polish(
    problem: &Problem,
    settings: &Settings,
    from: &Plan,
    factor: f64,
) -> Option<Plan> {
    let mut spec = problem.spec().clone();
    if problem.weighs_time_and_energy() {
        spec.energy_weight *= factor;
    } else if problem.weighs_energy_only() {
        // Pure energy: time weighed so that it is `factor` times the energy term at `from`.
        let weight = factor * from.e_optimal / from.t_f;
        if !(weight.is_finite() && weight > 0.0) {
            return None;
        }
        spec.energy_weight = 1.0;
        spec.time_weight = weight;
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
    let a = solve_one(
        &side,
        settings.clone(),
        Some(&warm_from(&side, from, NEIGHBOUR_MU_INIT)),
    )
    .ok()?;
    if !time_for_an_iteration(settings, t0, &a) {
        return None;
    }
    let mut b = solve_one(
        problem,
        settings.clone(),
        Some(&warm_from(problem, &a, NEIGHBOUR_MU_INIT)),
    )
    .ok()?;
    b.solver.iterations += a.solver.iterations;
    Some(b)
}
