//! A primal-dual interior-point method for stage-structured NLPs ([`ocp::Ocp`]).
//!
//! The method follows IPOPT (Wächter & Biegler 2006) in its barrier formulation, its monotone
//! barrier update and its optimality measure, and FATROP/HPIPM in solving each Newton system with a
//! Riccati recursion ([`riccati`]) in O(N) rather than with a sparse factorisation. Globalisation is
//! IPOPT's filter line search with fraction-to-the-boundary rules and a second-order correction;
//! inertia is corrected by adding δ (times the problem's per-variable
//! [`ocp::Ocp::regularization_weights`]) to the Hessian's diagonal until every reduced stage
//! Hessian is positive definite. The line search's trial points get their values alone
//! ([`ocp::Ocp::eval_stage_values`]); only the accepted one gets its derivatives. Hot loops have
//! AVX2 + FMA twins chosen at run time (`solver/wide.rs`).
//!
//! Not converging is a [`Status`], never an error: every exit returns the best iterate found.

/// Items only this build of the solver has, not its six-state copy in [`timed`]: the tests,
/// which pose five-state problems.
macro_rules! five_states_only {
    ($($item:item)*) => { $($item)* };
}

/// States per stage: (x, y, φ, v_R, v_L).
const STATES: usize = 5;

pub mod ipm;
pub mod ocp;
pub mod riccati;
pub mod scaling;
// The six-state copy compiles these files a second time, on purpose.
#[allow(clippy::duplicate_mod)]
pub mod timed;
pub(crate) mod wide;

use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::time::{Duration, Instant};

pub use ipm::{Guess, Solution, Solver};

/// `v` as `len` copies of `value`, reusing its allocation (grown if too small): how the
/// workspaces are reset for the next solve.
pub(crate) fn refill<T: Clone>(v: &mut Vec<T>, len: usize, value: T) {
    v.clear();
    v.resize(len, value);
}

/// Solver settings. Every field has a documented default; [`Settings::problems`] lists the ones
/// out of range.
#[derive(Debug, Clone)]
pub struct Settings {
    /// Iteration limit. Default 1000; at most [`Settings::MAX_ITERATIONS`].
    pub max_iterations: usize,
    /// Tolerance on the scaled KKT error (IPOPT's `tol`) and on the constraint violation. Default 1e-9.
    pub tolerance: f64,
    /// Wall-clock limit of one solve. Default 10 s.
    pub time_limit: Duration,
    /// An absolute deadline shared by several solves (a sweep's budget): a solve stops at
    /// whichever of it and `time_limit` comes first. Default none.
    pub deadline: Option<Instant>,
    /// Cancellation flags: when any is set by another thread, the solve stops at the next stage
    /// of its iteration (as at the time limit) with [`Status::TimeLimit`] (or `feasible` if its
    /// best iterate is). Default none.
    pub cancel: Vec<Arc<AtomicBool>>,
}

impl Default for Settings {
    fn default() -> Self {
        Self {
            max_iterations: 1000,
            tolerance: 1e-9,
            time_limit: Duration::from_secs(10),
            deadline: None,
            cancel: Vec::new(),
        }
    }
}

impl Settings {
    /// Largest accepted iteration limit.
    pub const MAX_ITERATIONS: usize = 100_000;

    /// The time limit of a solve that begins at `start`: `time_limit`, cut short by `deadline`.
    pub fn limit_from(&self, start: Instant) -> Duration {
        match self.deadline {
            Some(d) => self.time_limit.min(d.saturating_duration_since(start)),
            None => self.time_limit,
        }
    }

    /// Whether any cancellation flag is set.
    pub fn cancelled(&self) -> bool {
        self.cancel
            .iter()
            .any(|c| c.load(std::sync::atomic::Ordering::Relaxed))
    }

    /// Problems with these settings, as (field, message) pairs.
    pub fn problems(&self) -> Vec<(SettingsField, String)> {
        let mut out = Vec::new();
        if self.max_iterations == 0 || self.max_iterations > Self::MAX_ITERATIONS {
            out.push((
                SettingsField::MaxIterations,
                format!("must be between 1 and {}", Self::MAX_ITERATIONS),
            ));
        }
        if !(self.tolerance.is_finite() && (1e-14..=1e-2).contains(&self.tolerance)) {
            out.push((
                SettingsField::Tolerance,
                "must be between 1e-14 and 1e-2".to_string(),
            ));
        }
        if self.time_limit.is_zero() {
            out.push((
                SettingsField::TimeLimit,
                "must be greater than 0".to_string(),
            ));
        }
        out
    }
}

/// A field of [`Settings`], as [`Settings::problems`] names it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SettingsField {
    /// [`Settings::max_iterations`].
    MaxIterations,
    /// [`Settings::tolerance`].
    Tolerance,
    /// [`Settings::time_limit`].
    TimeLimit,
}

/// How a solve ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Status {
    /// The KKT conditions hold to the tolerance.
    Optimal,
    /// The constraints hold but optimality is not proven (a limit was hit, or nothing is optimised).
    Feasible,
    /// The iterates converged to a point that violates the constraints: locally infeasible.
    Infeasible,
    /// The iteration limit was reached before a feasible point.
    IterationLimit,
    /// The time limit was reached (or the solve was cancelled) before a feasible point.
    TimeLimit,
    /// The method broke down (non-finite values, failed line search away from feasibility).
    NumericalError,
}
