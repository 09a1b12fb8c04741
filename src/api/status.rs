//! A solve's status as the contract names it: the core's [`solver::Status`], turned into its
//! string here at the edge.
use crate::problem::Reach;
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
    /// The goal cannot be reached, with the evidence `reason` names: the start or every goal
    /// position the tolerance allows inside an obstacle inflated by the clearance
    /// (`start_blocked`, `goal_blocked`); the goal farther than the proven reach bound
    /// (`unreachable`); or a converged closest approach that misses it (`out_of_reach`), a local
    /// certificate. A solve that fails otherwise answers `numerical_error`, `iteration_limit` or
    /// `time_limit`.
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
    /// Every goal position the tolerance allows lies inside an inflated obstacle, or inside a
    /// moving one from a time on (it stays where its path ends) before which the reach bound
    /// (as for `unreachable`) or the least duration shows no plan can arrive.
    GoalBlocked,
    /// The goal is farther than any plan can cover in `steps` × `sampling_period.max` under the
    /// bounds: proven before solving, from the bound on how fast the wheels' speeds can change.
    /// Not given with `discretization.method` `taylor2`, whose step admits no such bound.
    Unreachable,
    /// Every start failed, and the solver then converged to a closest approach (the motion that
    /// ends as near the goal's pose at rest as it can, locally) that misses the goal by more than
    /// the tolerances allow: no plan near those found reaches it. The plan returned is that
    /// closest approach.
    OutOfReach,
}

impl Reason {
    /// One sentence on what happened and what to change, with the figures of `reach` (how far
    /// the goal is and what the robot can cover) and `miss` (how far the plan ends from the goal's
    /// pose, m and rad, and from rest, m/s and rad/s) where the reason has them.
    pub fn explain(self, reach: Option<&Reach>, miss: [f64; 4]) -> String {
        let Some(r) = reach else {
            return self.message().to_string();
        };
        let horizon = format!(
            "in {} × {} s with torques in [{}, {}] N m",
            r.steps, r.period_max, r.torque.0, r.torque.1
        );
        let change = "raise steps or sampling_period.max, or widen the torque bounds";
        let [distance, heading, speed, turn] = miss.map(figure);
        match self {
            Reason::Unreachable => format!(
                "The goal is {} m away, but no plan covers more than {} m {horizon}: {change}.",
                figure(r.distance),
                figure(r.bound.unwrap_or(f64::NAN)),
            ),
            Reason::OutOfReach => format!(
                "No plan near those found reaches the goal: the closest ends {distance} m and \
                 {heading} rad from its pose, at {speed} m/s and {turn} rad/s, {horizon}, where \
                 driving straight at full torque and braking covers about {} m of the {} m: \
                 raise steps or sampling_period.max, widen the torque bounds, or move the goal.",
                figure(r.straight),
                figure(r.distance),
            ),
            Reason::NumericalError if r.distance > r.straight => format!(
                "The solver made no progress from any start, and the goal may be out of reach: \
                 it is {} m away, while driving straight at full torque and braking covers \
                 about {} m {horizon}: {change}.",
                figure(r.distance),
                figure(r.straight),
            ),
            _ => self.message().to_string(),
        }
    }

    /// One sentence on what happened and what to change, without the case's figures.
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
                 the clearance, or inside a moving one from a time before which no plan can \
                 arrive: move the goal, or lower the clearance or that obstacle's radius."
            }
            Reason::Unreachable => {
                "The goal is farther than any plan can cover in steps × sampling_period.max: \
                 raise steps or sampling_period.max, or widen the torque bounds."
            }
            Reason::OutOfReach => {
                "No plan near those found reaches the goal: raise steps or \
                 sampling_period.max, widen the torque bounds, or move the goal."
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
            R::Unreachable => Self::Unreachable,
            R::OutOfReach => Self::OutOfReach,
        }
    }
}

/// A figure as a message shows it: four significant digits.
fn figure(v: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        return format!("{v}");
    }
    let magnitude = v.abs().log10().floor();
    if (-2.0..6.0).contains(&magnitude) {
        let decimals = (3.0 - magnitude).max(0.0) as usize;
        format!("{v:.decimals$}")
    } else {
        format!("{v:.3e}")
    }
}
