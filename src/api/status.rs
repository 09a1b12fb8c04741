//! A solve's status as the contract names it: the core's [`solver::Status`], turned into its
//! string here at the edge.
use crate::solver;
use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

/// How a solve ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum Status {
    /// KKT conditions hold to the tolerance.
    Optimal,
    /// Constraints hold; optimality not proven (limit hit, or nothing to optimise).
    Feasible,
    /// No plan can exist: the start, or every goal position the tolerance allows, lies inside an
    /// obstacle inflated by the clearance. Given only with that evidence; a solve that fails to
    /// meet the constraints otherwise answers `numerical_error`, `iteration_limit` or `time_limit`.
    Infeasible,
    /// Iteration limit reached before a feasible point.
    IterationLimit,
    /// Time limit reached (or cancelled) before a feasible point.
    TimeLimit,
    /// Numerical breakdown.
    NumericalError,
    /// A sweep's point not solved because the server began shutting down: nothing was tried,
    /// so there is no plan (a single solve cut short so answers 503 instead).
    Cancelled,
}

impl Status {
    /// The contract's name of the status, as serialized.
    pub fn name(self) -> &'static str {
        match self {
            Status::Optimal => "optimal",
            Status::Feasible => "feasible",
            Status::Infeasible => "infeasible",
            Status::IterationLimit => "iteration_limit",
            Status::TimeLimit => "time_limit",
            Status::NumericalError => "numerical_error",
            Status::Cancelled => "cancelled",
        }
    }
}

impl From<solver::Status> for Status {
    fn from(s: solver::Status) -> Self {
        match s {
            solver::Status::Optimal => Self::Optimal,
            solver::Status::Feasible => Self::Feasible,
            solver::Status::Infeasible => Self::Infeasible,
            solver::Status::IterationLimit => Self::IterationLimit,
            solver::Status::TimeLimit => Self::TimeLimit,
            solver::Status::NumericalError => Self::NumericalError,
        }
    }
}

/// Why a plan is not optimal, for a program to act on; `message` says the same to a person.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum Reason {
    /// The solve reached `solver.max_iterations` first.
    IterationLimit,
    /// The solve reached `solver.time_limit_ms` first, or was cancelled.
    TimeLimit,
    /// The solver could not make progress from any start.
    NumericalError,
    /// Both weights are 0: nothing is optimised.
    NothingToOptimise,
    /// The start lies inside an obstacle inflated by the clearance.
    StartBlocked,
    /// Every goal position the tolerance allows lies inside an inflated obstacle.
    GoalBlocked,
}

impl Reason {
    /// One sentence on what happened and what to change.
    pub fn message(self) -> &'static str {
        match self {
            Reason::IterationLimit => {
                "The solve stopped at solver.max_iterations before converging: raise it, or pass \
                 this plan as solver.initial_guess to go on from it."
            }
            Reason::TimeLimit => {
                "The solve stopped at solver.time_limit_ms (or was cancelled) before converging: \
                 raise the limit, or pass this plan as solver.initial_guess to go on from it."
            }
            Reason::NumericalError => {
                "The solver made no progress from any start: check that the goal can be reached \
                 in steps × sampling_period.max under the torque bounds, or try more \
                 solver.starts or a solver.initial_guess."
            }
            Reason::NothingToOptimise => {
                "Both weights are 0, so any plan that meets the constraints is as good as \
                 another: set weights.energy or weights.time to optimise."
            }
            Reason::StartBlocked => {
                "The start lies inside an obstacle inflated by the clearance: move the start, \
                 or lower the clearance or that obstacle's radius."
            }
            Reason::GoalBlocked => {
                "Every goal position the tolerance allows lies inside an obstacle inflated by \
                 the clearance: move the goal, or lower the clearance or that obstacle's radius."
            }
        }
    }
}

impl From<crate::plan::Reason> for Reason {
    fn from(r: crate::plan::Reason) -> Self {
        use crate::plan::Reason as R;
        match r {
            R::IterationLimit => Self::IterationLimit,
            R::TimeLimit => Self::TimeLimit,
            R::NumericalError => Self::NumericalError,
            R::NothingToOptimise => Self::NothingToOptimise,
            R::StartBlocked => Self::StartBlocked,
            R::GoalBlocked => Self::GoalBlocked,
        }
    }
}
