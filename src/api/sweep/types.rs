//! The body and answer of POST /sweep: a weight grid over one or more scenarios, its points and
//! summary.
use super::super::solve::{Goal, SolveRequest, SolveResponse, Start, Status};
use super::super::status::Reason;
use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

/// A start and goal pair for a sweep.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Start pose.
    #[serde(deserialize_with = "crate::api::object::object")]
    pub start: Start,
    /// Goal pose.
    #[serde(deserialize_with = "crate::api::object::object")]
    pub goal: Goal,
}

/// A sweep over a weight grid (POST /sweep).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct SweepRequest {
    /// The base problem; its weights are replaced by the grid.
    #[serde(deserialize_with = "crate::api::object::object")]
    pub problem: SolveRequest,
    /// Values of α.
    #[schema(min_items = 1, max_items = 2500)]
    pub energy_weights: Vec<f64>,
    /// Values of β.
    #[schema(min_items = 1, max_items = 2500)]
    pub time_weights: Vec<f64>,
    /// Start/goal pairs; default the problem's own.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[schema(min_items = 1, max_items = 100)]
    #[serde(deserialize_with = "crate::api::object::objects_opt")]
    pub scenarios: Option<Vec<Scenario>>,
    /// Include each point's full SolveResponse. Default false.
    #[serde(default)]
    pub include_solutions: bool,
    /// How each point is continued from its grid neighbours' plans. `rounds` (the default of a
    /// JSON answer): from all four neighbours, in rounds until nothing improves; a scenario's
    /// points are known together. `forward` (the default with NDJSON): once, from the
    /// neighbours one α or β index lower, in waves of equal α index + β index; each wave's lines
    /// are sent as soon as it is solved. `rounds` can be better where the grid has several
    /// local optima.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub continuation: Option<ContinuationMode>,
}

/// How a sweep continues its points from their grid neighbours' plans.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "lowercase")]
pub enum ContinuationMode {
    /// From all four neighbours, in rounds until nothing improves.
    Rounds,
    /// Once, from the neighbours one index lower, wave by wave.
    Forward,
}

impl From<ContinuationMode> for crate::sweep::Continuation {
    fn from(m: ContinuationMode) -> Self {
        match m {
            ContinuationMode::Rounds => Self::Rounds,
            ContinuationMode::Forward => Self::Forward,
        }
    }
}

/// One point of a sweep.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct SweepPoint {
    /// Scenario index.
    pub scenario: u64,
    /// α at this point.
    pub energy_weight: f64,
    /// β at this point.
    pub time_weight: f64,
    /// How the solve ended.
    pub status: Status,
    /// Why the point's plan is not optimal (the solution's `message` says what to change); left
    /// out when it is.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reason: Option<Reason>,
    /// t_f (s); null for a point the sweep's budget did not reach, which has no plan.
    pub t_f: Option<f64>,
    /// E_optimal (J); null for a point not reached.
    pub e_optimal: Option<f64>,
    /// z(N); null for a point not reached.
    pub objective: Option<f64>,
    /// Solve time (ms).
    pub solve_time_ms: f64,
    /// The full solution, when requested.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub solution: Option<SolveResponse>,
}

/// Counts of points by status.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize, ToSchema)]
pub struct StatusCounts {
    /// Points with status optimal.
    pub optimal: u64,
    /// feasible.
    pub feasible: u64,
    /// infeasible.
    pub infeasible: u64,
    /// iteration_limit.
    pub iteration_limit: u64,
    /// time_limit.
    pub time_limit: u64,
    /// numerical_error.
    pub numerical_error: u64,
    /// cancelled: not solved because the server began shutting down.
    pub cancelled: u64,
}

impl StatusCounts {
    /// Counts one more point of status `s`.
    pub fn add(&mut self, s: Status) {
        match s {
            Status::Optimal => self.optimal += 1,
            Status::Feasible => self.feasible += 1,
            Status::Infeasible => self.infeasible += 1,
            Status::IterationLimit => self.iteration_limit += 1,
            Status::TimeLimit => self.time_limit += 1,
            Status::NumericalError => self.numerical_error += 1,
            Status::Cancelled => self.cancelled += 1,
        }
    }
}

/// Summary of a sweep.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct SweepSummary {
    /// Number of points.
    pub points: u64,
    /// Counts by status.
    pub statuses: StatusCounts,
    /// Whether every point was worked on: `false` when shutdown cut the sweep short, its points
    /// not solved then answered `cancelled`.
    pub complete: bool,
    /// Wall time of the sweep (ms).
    pub wall_time_ms: f64,
}

/// All points of a sweep, in (scenario, energy weight, time weight) order, and a summary.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct SweepResponse {
    /// Points in nesting order.
    pub points: Vec<SweepPoint>,
    /// Summary.
    pub summary: SweepSummary,
}

/// The summary line that ends an NDJSON sweep stream.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct SweepSummaryLine {
    /// The summary.
    pub summary: SweepSummary,
}
