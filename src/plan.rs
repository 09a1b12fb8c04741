//! The plan a request gets: its re-simulated figures ([`crate::simulate`]), its status and the
//! report of the solve behind it, with where its start came from.
use crate::guess::default_guess;
use crate::problem::{Problem, Reach};
use crate::simulate::{Evaluation, Fidelity, Sample, TerminalError, evaluate, fidelity};
use crate::solver::Status;
use std::fmt;
use std::time::Duration;

/// Where a start began: the first part of its provenance.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum Origin {
    /// The default guess of a single solve.
    #[default]
    Default,
    /// A guess passed in by the caller of a single solve.
    Given,
    /// The request's warm start (`solver.initial_guess`).
    Warm,
    /// A guess of the family, by its recipe's name.
    Recipe(&'static str),
    /// The weight homotopy with the energy weight scaled by this factor.
    Homotopy(f64),
    /// A sweep's continuation from the plan of the grid point with these weights (α, β).
    Continuation(f64, f64),
    /// The plan of the problem on a coarse horizon of this many steps, each split into equal
    /// steps ([`crate::search`]'s refinement of long horizons).
    Refined(usize),
}

/// Which start a plan came from, and the polishing factors that improved it since.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Provenance {
    /// Where the start began.
    pub origin: Origin,
    /// Energy-weight factors of the polishing steps that improved the plan, in order.
    pub polished: Vec<f64>,
}

impl From<Origin> for Provenance {
    fn from(origin: Origin) -> Self {
        Self {
            origin,
            polished: Vec::new(),
        }
    }
}

/// The name the JSON contract reports, e.g. `homotopy-energy-x4+polish-x0.5`.
impl fmt::Display for Provenance {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.origin {
            Origin::Default => write!(f, "hermite")?,
            Origin::Given => write!(f, "given")?,
            Origin::Warm => write!(f, "warm")?,
            Origin::Recipe(name) => write!(f, "{name}")?,
            Origin::Homotopy(factor) => write!(f, "homotopy-energy-x{factor}")?,
            Origin::Continuation(a, b) => write!(f, "continuation-from-energy-{a}-time-{b}")?,
            Origin::Refined(n) => write!(f, "refined-from-{n}-steps")?,
        }
        for factor in &self.polished {
            write!(f, "+polish-x{factor}")?;
        }
        Ok(())
    }
}

/// Which starts of a multi-start solve ran and which won (see [`crate::search`]).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct StartsReport {
    /// Starts run.
    pub ran: usize,
    /// Starts that ended `optimal` (or `feasible` when there is nothing to optimise).
    pub converged: usize,
    /// Index of the winner among the starts run (0 = the first).
    pub winner: usize,
    /// Where the winning start came from.
    pub provenance: Provenance,
    /// Interior-point iterations over all starts.
    pub total_iterations: usize,
}

/// How the solver got there.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct SolverReport {
    /// Iterations of the interior-point method.
    pub iterations: usize,
    /// Wall time of the solve.
    pub solve_time: Duration,
    /// Largest violation of any constraint by the re-simulated plan (absolute).
    pub constraint_violation: f64,
    /// KKT residual at the returned point (∞-norm), in the solver's units (see
    /// [`crate::problem::Problem::scaling`]).
    pub kkt_residual: f64,
    /// The starts behind this plan.
    pub starts: StartsReport,
}

/// Why a plan is not optimal: what stopped its solve, or what rules the problem out.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Reason {
    /// The solve reached its iteration limit first.
    IterationLimit,
    /// The solve reached its time limit first, or was cancelled.
    TimeLimit,
    /// The solver could not make progress (no acceptable step, or non-finite values).
    NumericalError,
    /// Both weights are 0: every plan that meets the constraints is as good as another.
    NothingToOptimise,
    /// The start lies inside an obstacle inflated by the clearance.
    StartBlocked,
    /// Every goal position the tolerance allows lies inside an inflated obstacle.
    GoalBlocked,
    /// The goal is farther than any plan can cover in N · T_max ([`Reach::bound`]).
    Unreachable,
    /// The solver converged to a closest approach that misses the goal by more than the
    /// tolerances allow ([`crate::problem::Closest`]): no plan near it reaches the goal.
    OutOfReach,
}

/// A motion plan with its evaluation.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    /// How the solve ended.
    pub status: Status,
    /// t_f = Σ T_s(k) (eq. 28).
    pub t_f: f64,
    /// E_optimal of eq. (27).
    pub e_optimal: f64,
    /// z(N) of eq. (25).
    pub objective: f64,
    /// The part of z(N) the energy weight multiplies: z(N) = α · effort + β · t_f.
    pub effort: f64,
    /// Wheel accelerations (u_R, u_L) per step (rad/s²).
    pub u: Vec<[f64; 2]>,
    /// Sampling periods T_s(k) (s).
    pub ts: Vec<f64>,
    /// Torques (τ_R, τ_L) per step, at the state at the start of the step (N m).
    pub torque: Vec<[f64; 2]>,
    /// N+1 samples: x(0) and the state after each step.
    pub trajectory: Vec<Sample>,
    /// Final errors.
    pub terminal_error: TerminalError,
    /// The goal heading this plan ends at (φ_F + 2πk when the heading wraps).
    pub goal_heading: f64,
    /// The discrete model's accuracy over this plan.
    pub fidelity: Fidelity,
    /// With obstacles, the smallest margin of the accurately integrated motion (see
    /// [`fidelity`]), m: negative when it enters an inflated obstacle.
    pub obstacle_margin: Option<f64>,
    /// Solver report.
    pub solver: SolverReport,
    /// Why the plan is not optimal (`None` when it is).
    pub reason: Option<Reason>,
    /// How far the goal is against what the robot can cover, for a plan that does not reach it
    /// (`None` otherwise).
    pub reach: Option<Reach>,
}

/// `plan` with its [`Fidelity`] computed (an RK4 integration of the whole plan).
pub fn with_fidelity(problem: &Problem, mut plan: Plan) -> Plan {
    if let (Some(first), Some(last)) = (plan.trajectory.first(), plan.trajectory.last()) {
        (plan.fidelity, plan.obstacle_margin) =
            fidelity(problem, &first.state, &plan.u, &plan.ts, &last.state);
    }
    plan
}

/// Whether a solve that ended with `status` counts as converged for `problem`.
pub fn converged(problem: &Problem, status: Status) -> bool {
    status == Status::Optimal || (status == Status::Feasible && !problem.has_objective())
}

/// The plan of given controls and periods, re-simulated (fidelity included), with `status` and no
/// solver report.
pub fn from_controls(problem: &Problem, u: &[[f64; 2]], ts: &[f64], status: Status) -> Plan {
    let plan = assemble(problem, u.to_vec(), ts.to_vec(), status, |ev| {
        SolverReport {
            constraint_violation: ev.constraint_violation,
            ..SolverReport::default()
        }
    });
    with_fidelity(problem, plan)
}

/// The plan of given controls and periods, re-simulated, with `status` and no solver report;
/// its fidelity is left for [`with_fidelity`].
pub fn simulated(problem: &Problem, u: Vec<[f64; 2]>, ts: Vec<f64>, status: Status) -> Plan {
    assemble(problem, u, ts, status, |ev| SolverReport {
        constraint_violation: ev.constraint_violation,
        ..SolverReport::default()
    })
}

/// The plan of the default initial guess's controls, re-simulated, with `status`: the answer for
/// a problem that is not solved (not reached before a deadline, or plainly infeasible).
pub fn of_default_guess(problem: &Problem, status: Status) -> Plan {
    let g = default_guess(problem);
    let u: Vec<[f64; 2]> = g.u.iter().map(|c| [c[0], c[1]]).collect();
    let ts: Vec<f64> = g.u.iter().map(|c| c[2]).collect();
    let mut p = from_controls(problem, &u, &ts, status);
    p.reason = (status == Status::TimeLimit).then_some(Reason::TimeLimit);
    p
}

/// `plan` (of a problem differing from `problem` at most in its weights) as a plan of `problem`:
/// the same controls, status, solver report and fidelity, with the objective of these weights,
/// α · effort + β · t_f (no re-simulation: a sweep answers many points so).
pub fn reweighted(problem: &Problem, plan: &Plan) -> Plan {
    let spec = problem.spec();
    let mut p = plan.clone();
    p.objective = spec.energy_weight * plan.effort + spec.time_weight * plan.t_f;
    p
}

/// `plan` (of a problem differing from `problem` in its constraints, say a larger clearance)
/// re-simulated as a plan of `problem`: the same controls, status and solver report, with the
/// violation of `problem`'s constraints (fidelity left for [`with_fidelity`]).
pub fn re_evaluated(problem: &Problem, plan: &Plan) -> Plan {
    let mut p = assemble(
        problem,
        plan.u.clone(),
        plan.ts.clone(),
        plan.status,
        |_| plan.solver.clone(),
    );
    p.reason = plan.reason;
    p.reach = plan.reach;
    p
}

/// The plan of `u`, `ts` re-simulated, with `status` and the solver report `report` makes from
/// the evaluation (fidelity left for [`with_fidelity`]).
fn assemble(
    problem: &Problem,
    u: Vec<[f64; 2]>,
    ts: Vec<f64>,
    status: Status,
    report: impl FnOnce(&Evaluation) -> SolverReport,
) -> Plan {
    let ev = evaluate(problem, &u, &ts);
    let solver = report(&ev);
    Plan {
        status,
        t_f: ev.t_f,
        e_optimal: ev.e_optimal,
        objective: ev.objective,
        effort: ev.effort,
        u,
        ts,
        torque: ev.torque,
        trajectory: ev.trajectory,
        terminal_error: ev.terminal_error,
        fidelity: ev.fidelity,
        obstacle_margin: None,
        goal_heading: problem.spec().goal.heading,
        solver,
        reason: None,
        reach: None,
    }
}

/// Turns a solver result into a plan, re-simulating its controls.
pub fn finish(problem: &Problem, sol: crate::solver::Solution) -> Plan {
    let u: Vec<[f64; 2]> = sol.u.iter().map(|c| [c[0], c[1]]).collect();
    let ts: Vec<f64> = sol.u.iter().map(|c| c[2]).collect();
    let mut status = sol.status;
    if status == Status::Optimal && !problem.has_objective() {
        status = Status::Feasible;
    }
    assemble(problem, u, ts, status, |ev| SolverReport {
        iterations: sol.iterations,
        solve_time: sol.solve_time,
        constraint_violation: ev.constraint_violation,
        kkt_residual: sol.kkt_residual,
        starts: StartsReport::default(),
    })
}
