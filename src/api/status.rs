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
