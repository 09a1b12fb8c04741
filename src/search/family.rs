//! The multi-start family: guesses built from the request alone and weight homotopies, in
//! order of preference, and how many of them a solve runs.
use super::budget::time_for_an_iteration;
use super::{first_as, solve_one, warm_from};
use crate::guess::{RECIPES, Recipe, guess_from};
use crate::plan::{Origin, Plan};
use crate::problem::Problem;
use crate::solver::ipm::{NEIGHBOUR_MU_INIT, SettingsError};
use crate::solver::{Guess, Settings};
use std::time::Instant;

/// Tolerance of a homotopy start's first solve (the request's, where that is looser): its plan
/// only starts the real problem's solve, which then runs to the request's tolerance, and the
/// homotopy is the longest chain of solves on one thread.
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
    /// Where a plan from this start comes from.
    pub fn origin(&self) -> Origin {
        match self {
            Start::Recipe(r) => Origin::Recipe(r.name),
            Start::Homotopy(f) => Origin::Homotopy(*f),
        }
    }

    pub(super) fn applies(&self, problem: &Problem) -> bool {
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
    /// Whether a solve that breaks down is answered as it is, its reach attached, without the
    /// solves from its closest approach that look for a plan or prove it infeasible
    /// ([`super::verdict::after_failure`]): for a caller with a fallback of its own.
    pub quick_failure: bool,
}

impl Strategy {
    /// `starts` family members (0 = the default), no warm start.
    pub fn starts(starts: usize) -> Self {
        Self {
            starts,
            ..Self::default()
        }
    }

    pub(super) fn family_count(&self) -> usize {
        match (self.starts, &self.warm) {
            (0, None) => DEFAULT_STARTS,
            (0, Some(_)) => 0,
            (n, Some(_)) => n.saturating_sub(1),
            (n, None) => n,
        }
        .min(MAX_STARTS)
    }
}

pub(super) fn run_start(
    problem: &Problem,
    settings: &Settings,
    start: &Start,
) -> Result<Plan, SettingsError> {
    match start {
        Start::Recipe(r) => solve_one(problem, settings.clone(), Some(&guess_from(problem, r))),
        Start::Homotopy(factor) => {
            let mut spec = problem.spec().clone();
            spec.energy_weight *= factor;
            let Ok(side) = Problem::new(spec) else {
                // A scaled weight past the validation ceiling: fall back to the default guess.
                return solve_one(problem, settings.clone(), None);
            };
            let t0 = Instant::now();
            let loose = Settings {
                tolerance: settings.tolerance.max(HOMOTOPY_SIDE_TOLERANCE),
                ..settings.clone()
            };
            let first = solve_one(&side, loose, None)?;
            let mut rest = settings.clone();
            rest.time_limit = rest.time_limit.saturating_sub(t0.elapsed());
            if !time_for_an_iteration(&rest, t0, &first) {
                return Ok(first_as(problem, &first));
            }
            let guess = warm_from(problem, &first, NEIGHBOUR_MU_INIT);
            let mut p = solve_one(problem, rest, Some(&guess))?;
            p.solver.iterations += first.solver.iterations;
            Ok(p)
        }
    }
}
