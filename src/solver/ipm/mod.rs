//! The interior-point iteration (see the module header of [`crate::solver`]).
//!
//! Barrier problem for a fixed μ, with slacks s for the general constraints g(w) − s = 0:
//!
//! ```text
//! min φ_μ(w, s) = f(w) − μ Σ ln(w − w_L) − μ Σ ln(w_U − w) − μ Σ ln(s − g_L) − μ Σ ln(g_U − s)
//! s.t. c(w) = 0 (dynamics),  g(w) − s = 0
//! ```
//!
//! Newton's method on its primal-dual optimality conditions, with bound multipliers z and slack
//! multipliers v eliminated (Σ_w = Z_L/(W−W_L) + Z_U/(W_U−W), Σ_s likewise) and the slacks condensed
//! into the Hessian as JgᵀΣ_sJg, leaves one equality-constrained QP per iteration whose stages are
//! those of the OCP; the Riccati recursion solves it. The step Δs = JgΔw + (g − s) and the
//! multiplier steps follow by back-substitution.
//!
//! One piece per file: [`workspace`] (buffers and layout), [`iterate`] (start, trial, accept),
//! [`residuals`] (optimality measures), [`barrier`] (barrier terms and step limits), [`newton`]
//! (the KKT system), [`inertia`] (δ regularisation), [`filter`] (the line search), [`pool`]
//! (workspace reuse) and [`constants`].
#![allow(non_snake_case)]

mod barrier;
mod constants;
mod filter;
mod inertia;
mod iterate;
mod newton;
mod pool;
mod residuals;
five_states_only! {
    #[cfg(test)]
    mod tests;
}
mod workspace;

pub use constants::{NEIGHBOUR_MU_INIT, WARM_MU_INIT};
pub use pool::{pooled_bytes, prewarm};

use super::ocp::{Ocp, VecU, VecX};
use super::{Settings, Status};
use constants::{KAPPA_EPS, KAPPA_EPS_WARM, MAX_FAILED_SEARCHES, RESIMULATION_FREE};
use filter::{Filter, Search};
use inertia::{Factorization, Inertia};
use residuals::{Best, Metrics};
use std::time::{Duration, Instant};
use workspace::{Watch, Workspace};

/// A starting point: states x_0..x_N (x_0 is replaced by the problem's) and controls u_0..u_{N−1}.
#[derive(Debug, Clone, PartialEq)]
pub struct Guess {
    /// States, N+1 of them.
    pub x: Vec<VecX>,
    /// Controls, N of them.
    pub u: Vec<VecU>,
    /// Initial barrier parameter for a warm start (a previous or a neighbouring solution), e.g.
    /// [`WARM_MU_INIT`]: the point is then pushed only μ/10 off its bounds and the bound
    /// multipliers start at μ/gap. `None` (a cold start): μ = 0.01, IPOPT's push and bound
    /// multipliers 1. Either way the dynamics and constraint multipliers start from their
    /// least-squares estimate, which a cold start keeps only while no multiplier exceeds 30.
    pub mu_init: Option<f64>,
}

/// The result of a solve: the best iterate and how the solve went.
#[derive(Debug, Clone)]
pub struct Solution {
    /// How the solve ended.
    pub status: Status,
    /// Iterations taken.
    pub iterations: usize,
    /// States x_0..x_N of the multiple-shooting iterate.
    pub x: Vec<VecX>,
    /// Controls u_0..u_{N−1}.
    pub u: Vec<VecU>,
    /// Multipliers of the dynamics.
    pub lambda: Vec<VecX>,
    /// Objective as the solver sees it (the problem's, possibly scaled).
    pub objective: f64,
    /// Largest violation of dynamics and constraints (∞-norm).
    pub constraint_violation: f64,
    /// Unscaled KKT error max(dual infeasibility, complementarity) at μ = 0.
    pub kkt_residual: f64,
    /// Wall time of the solve.
    pub solve_time: Duration,
}

/// Interior-point solver bound to one problem, with its workspace allocated once.
pub struct Solver<'a, P: Ocp> {
    problem: &'a P,
    settings: Settings,
    ws: Workspace,
}

/// Bad solver settings.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("invalid solver settings: {}", .0.iter().map(|(f, m)| format!("{f:?}: {m}")).collect::<Vec<_>>().join("; "))]
pub struct SettingsError(pub Vec<(super::SettingsField, String)>);

/// The solve's time limit and cancellation, checked between the stages of an iteration as well
/// as before it: an iteration of a long horizon takes milliseconds, and one begun just before
/// the deadline is abandoned at its next stage rather than finished past it.
struct Clock<'s> {
    start: Instant,
    limit: Duration,
    settings: &'s Settings,
}

impl Clock<'_> {
    /// Whether the limit has passed or the solve was cancelled.
    fn past(&self) -> bool {
        self.start.elapsed() >= self.limit || self.settings.cancelled()
    }

    /// Whether the solve must stop before another iteration: at the limit, or when the next
    /// iteration, at the average pace so far, would end past it.
    fn no_time_for_another(&self, iterations: usize) -> bool {
        let cancelled = self.settings.cancelled();
        let elapsed = self.start.elapsed();
        let pace = if iterations > 0 {
            elapsed / iterations as u32
        } else {
            Duration::ZERO
        };
        cancelled || elapsed + pace >= self.limit
    }
}

impl<'a, P: Ocp> Solver<'a, P> {
    /// Checks the settings and sets up the workspace for `problem` (one from this thread's pool
    /// when there is one).
    pub fn new(problem: &'a P, settings: Settings) -> Result<Self, SettingsError> {
        let issues = settings.problems();
        if !issues.is_empty() {
            return Err(SettingsError(issues));
        }
        let mut ws = pool::pooled();
        ws.prepare(problem);
        Ok(Self {
            problem,
            settings,
            ws,
        })
    }

    /// The settings in use.
    pub fn settings(&self) -> &Settings {
        &self.settings
    }

    /// Solves from `guess` (states N+1, controls N; shorter guesses are padded with their last
    /// entry). Never panics on the problem's account and always returns the best iterate.
    pub fn solve(&mut self, guess: &Guess) -> Solution {
        let start = Instant::now();
        let (problem, settings, ws) = (self.problem, &self.settings, &mut self.ws);
        let clock = Clock {
            start,
            limit: settings.limit_from(start),
            settings,
        };
        let tol = settings.tolerance;
        ws.watch = Watch::new(start + clock.limit, settings.cancel.clone());
        let (mut mu, warm) = ws.start_from(problem, guess);
        let kappa_eps = if warm { KAPPA_EPS_WARM } else { KAPPA_EPS };
        let mut filter = Filter::new(ws.theta_current(), mu);
        let mut inertia = Inertia::default();
        let mut best = Best::default();
        let mut iterations = 0;
        let mut failed_searches = 0;
        let status = loop {
            if ws.watch.tripped() {
                break Some(Status::TimeLimit);
            }
            let metrics = ws.residuals(mu);
            best.offer(&metrics, ws);
            if !metrics.all_finite() {
                break Some(Status::NumericalError);
            }
            if ws.converged(problem, &metrics, tol) {
                break Some(Status::Optimal);
            }
            if iterations >= settings.max_iterations {
                break None;
            }
            if clock.no_time_for_another(iterations) {
                break Some(Status::TimeLimit);
            }
            mu = ws.update_barrier(mu, metrics, kappa_eps, tol);

            // The Newton system, regularised until its inertia is right, and its step.
            ws.hessians(problem);
            if ws.watch.tripped() {
                break Some(Status::TimeLimit);
            }
            ws.fill_rhs();
            ws.build_kkt(mu);
            if clock.past() {
                break Some(Status::TimeLimit);
            }
            let delta = match inertia.factor(ws, || clock.past()) {
                Factorization::Done(delta) => delta,
                Factorization::OutOfTime => break Some(Status::TimeLimit),
                Factorization::Failed => break Some(Status::NumericalError),
            };
            ws.newton_step(mu);
            let tau = (1.0 - mu).max(0.99);
            let alpha_p = ws.max_primal_step(tau);

            // The filter line search; after repeated failure the solve gives up.
            let (alpha, accepted) =
                match filter.search(ws, problem, mu, tau, alpha_p, || clock.past()) {
                    Search::Accepted(alpha) => (alpha, true),
                    Search::Failed(alpha) => (alpha, false),
                    Search::OutOfTime => break Some(Status::TimeLimit),
                };
            failed_searches = if accepted { 0 } else { failed_searches + 1 };
            let alpha_d = ws.max_dual_step(tau);
            ws.accept(alpha, alpha_d, mu);
            ws.complete_derivatives(problem);
            iterations += 1;
            if ws.watch.tripped() {
                break Some(Status::TimeLimit);
            }
            if failed_searches >= MAX_FAILED_SEARCHES {
                let metrics = ws.residuals(0.0);
                best.offer(&metrics, ws);
                break Some(if metrics.primal > tol.sqrt() {
                    Status::Infeasible
                } else {
                    Status::NumericalError
                });
            }
            inertia.after_step(alpha, alpha_p, delta);
            tracing::trace!(
                iterations,
                mu,
                error = metrics.error(),
                dual = metrics.dual,
                primal = metrics.primal,
                compl = metrics.compl,
                alpha,
                alpha_p,
                alpha_d,
                delta,
                filter = filter.len(),
                objective = metrics.objective,
                "interior-point iteration"
            );
        };
        let (status, metrics) = ws.finish(problem, status, &best, tol);
        ws.watch = Watch::default();
        Solution {
            status,
            iterations,
            x: ws.states(),
            u: ws.controls(),
            lambda: ws.lam.clone(),
            objective: ws.cur.evals.iter().map(|e| e.cost).sum(),
            constraint_violation: metrics.primal,
            kkt_residual: metrics.dual.max(metrics.compl),
            solve_time: start.elapsed(),
        }
    }
}

impl Workspace {
    /// Whether the current point solves the problem: its scaled KKT error and its violation
    /// within `tol`, and, unless its violation is negligible, so is that of its controls
    /// re-simulated (the plan a robot executes).
    fn converged<P: Ocp>(&mut self, problem: &P, metrics: &Metrics, tol: f64) -> bool {
        metrics.error() <= tol
            && metrics.primal <= tol
            && (metrics.primal <= RESIMULATION_FREE * tol
                || self.resimulated_violation(problem) <= tol)
    }
}
