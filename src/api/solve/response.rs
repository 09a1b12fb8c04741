//! The answer of POST /solve: the plan (u, T_s, torques, trajectory), its figures and the report
//! of the solve behind it.
use super::super::status::{Reason, Status};
use crate::plan::Plan;
use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

/// One trajectory sample.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct TrajectorySample {
    /// Time (s).
    pub t: f64,
    /// x (m).
    pub x: f64,
    /// y (m).
    pub y: f64,
    /// Heading φ (rad).
    pub heading: f64,
    /// Right wheel angle θ_R (rad).
    pub theta_r: f64,
    /// Left wheel angle θ_L (rad).
    pub theta_l: f64,
    /// Right wheel speed v_R (rad/s).
    pub v_r: f64,
    /// Left wheel speed v_L (rad/s).
    pub v_l: f64,
}

/// One sample of a fixed-rate reference: the continuous motion's state at `t`, the wheel
/// accelerations in force and the torques they take there.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct ReferenceSample {
    /// Time (s): a multiple of `output.sample_period`, or t_f.
    pub t: f64,
    /// x (m).
    pub x: f64,
    /// y (m).
    pub y: f64,
    /// Heading φ (rad).
    pub heading: f64,
    /// Right wheel angle θ_R (rad).
    pub theta_r: f64,
    /// Left wheel angle θ_L (rad).
    pub theta_l: f64,
    /// Right wheel speed v_R (rad/s).
    pub v_r: f64,
    /// Left wheel speed v_L (rad/s).
    pub v_l: f64,
    /// Right wheel acceleration u_R in force (rad/s²); at t_f, the last step's.
    pub u_r: f64,
    /// Left wheel acceleration u_L in force (rad/s²).
    pub u_l: f64,
    /// Right wheel torque τ_R = (M u + V ν)_R at `t` (N m).
    pub tau_r: f64,
    /// Left wheel torque τ_L at `t` (N m).
    pub tau_l: f64,
}

impl TrajectorySample {
    /// The sample of `state` at `t`, non-finite values replaced as [`finite`] does.
    fn of(t: f64, state: &crate::model::State) -> Self {
        let x = state.map(finite);
        Self {
            t: finite(t),
            x: x[0],
            y: x[1],
            heading: x[2],
            theta_r: x[3],
            theta_l: x[4],
            v_r: x[5],
            v_l: x[6],
        }
    }
}

impl From<&crate::reference::ReferenceSample> for ReferenceSample {
    fn from(s: &crate::reference::ReferenceSample) -> Self {
        let TrajectorySample {
            t,
            x,
            y,
            heading,
            theta_r,
            theta_l,
            v_r,
            v_l,
        } = TrajectorySample::of(s.t, &s.state);
        Self {
            t,
            x,
            y,
            heading,
            theta_r,
            theta_l,
            v_r,
            v_l,
            u_r: finite(s.u[0]),
            u_l: finite(s.u[1]),
            tau_r: finite(s.torque[0]),
            tau_l: finite(s.torque[1]),
        }
    }
}

/// Final errors: pose minus goal, and final body velocities.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct TerminalError {
    /// x(N) − x_F (m).
    pub x: f64,
    /// y(N) − y_F (m).
    pub y: f64,
    /// φ(N) − φ_F (rad).
    pub heading: f64,
    /// v(N) (m/s).
    pub v: f64,
    /// ω(N) (rad/s).
    pub omega: f64,
}

/// Which starts of the multi-start solve ran and which won.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct Starts {
    /// Starts run.
    pub ran: u64,
    /// Starts that ended optimal (feasible when there is nothing to optimise).
    pub converged: u64,
    /// Index of the winning start (0 = the first; the warm start comes first when given).
    pub winner: u64,
    /// Name of the winning start: "warm" for `initial_guess`, else the family member's name.
    /// Left out when no start converged (`converged` is 0): no start's plan is then claimed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub winner_name: Option<String>,
    /// Interior-point iterations over all starts.
    pub total_iterations: u64,
}

/// How far the continuous dynamics (eq. 3) under the same piecewise-constant inputs end from the
/// plan's final pose (heading and speeds in closed form, the position by Gauss–Legendre panels),
/// and how far their torques leave the bounds between the step starts where the plan keeps them.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct Fidelity {
    /// Distance between the final positions (m).
    pub position_error: f64,
    /// Difference of the final headings (rad).
    pub heading_error: f64,
    /// The most either wheel's torque leaves its bounds at any instant of the motion (N m; 0
    /// when it never does). The plan bounds the torques at the start of each step only.
    pub torque_excess: f64,
}

/// Solver report.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct SolverReport {
    /// Interior-point iterations of the winning start.
    pub iterations: u64,
    /// Solve time (ms).
    pub solve_time_ms: f64,
    /// Largest constraint violation of the re-simulated plan.
    pub constraint_violation: f64,
    /// KKT residual at the returned point, of the problem as the solver sees it: in units of the
    /// robot's own size and time for a robot other than the preset.
    pub kkt_residual: f64,
    /// The multi-start behind the plan.
    pub starts: Starts,
}

/// The optimal plan (or the best iterate, with its status).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct SolveResponse {
    /// How the solve ended.
    pub status: Status,
    /// Why the plan is not optimal; left out when it is.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reason: Option<Reason>,
    /// The reason in one sentence, with what to change; left out when the plan is optimal.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub message: Option<String>,
    /// Final time t_f = Σ T_s (eq. 28), s.
    pub t_f: f64,
    /// E_optimal (eq. 27), J.
    pub e_optimal: f64,
    /// z(N) (eq. 25).
    pub objective: f64,
    /// Wheel accelerations (u_R, u_L) per step, rad/s² (N rows).
    pub u: Vec<[f64; 2]>,
    /// Sampling periods T_s per step, s (N entries).
    pub ts: Vec<f64>,
    /// Torques (τ_R, τ_L) per step, N m (N rows).
    pub torque: Vec<[f64; 2]>,
    /// x(0) and the state after each step (N+1 samples).
    pub trajectory: Vec<TrajectorySample>,
    /// Final errors.
    pub terminal_error: TerminalError,
    /// The goal heading the plan ends at (φ_F, or φ_F + 2πk with `goal.heading_wrap`), rad.
    pub goal_heading: f64,
    /// The discrete model's accuracy over this plan.
    pub fidelity: Fidelity,
    /// With obstacles: the smallest distance, less radius and clearance, between the robot's
    /// centre and any obstacle's along the accurately integrated motion, sampled ten times per
    /// period and every 0.5 mm near an obstacle (m). Negative when the motion enters an inflated
    /// obstacle.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub obstacle_margin: Option<f64>,
    /// The plan at a fixed rate, when `output.sample_period` asks for it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reference: Option<Vec<ReferenceSample>>,
    /// Solver report.
    pub solver: SolverReport,
}

/// JSON has no NaN or infinity; a broken-down solve reports the largest finite magnitude instead.
fn finite(v: f64) -> f64 {
    if v.is_finite() {
        v
    } else if v.is_nan() {
        f64::MAX
    } else {
        v.signum() * f64::MAX
    }
}

impl From<&Plan> for SolveResponse {
    fn from(p: &Plan) -> Self {
        let reason = p.reason.map(Reason::from);
        Self {
            status: p.status.into(),
            reason,
            message: reason.map(|r| {
                let e = &p.terminal_error;
                let miss = [e.x.hypot(e.y), e.heading.abs(), e.v.abs(), e.omega.abs()];
                r.explain(p.reach.as_ref(), miss)
            }),
            t_f: finite(p.t_f),
            e_optimal: finite(p.e_optimal),
            objective: finite(p.objective),
            u: p.u.iter().map(|r| [finite(r[0]), finite(r[1])]).collect(),
            ts: p.ts.iter().map(|&t| finite(t)).collect(),
            torque: p
                .torque
                .iter()
                .map(|r| [finite(r[0]), finite(r[1])])
                .collect(),
            trajectory: p
                .trajectory
                .iter()
                .map(|s| TrajectorySample::of(s.t, &s.state))
                .collect(),
            terminal_error: TerminalError {
                x: finite(p.terminal_error.x),
                y: finite(p.terminal_error.y),
                heading: finite(p.terminal_error.heading),
                v: finite(p.terminal_error.v),
                omega: finite(p.terminal_error.omega),
            },
            goal_heading: finite(p.goal_heading),
            fidelity: Fidelity {
                position_error: finite(p.fidelity.position_error),
                heading_error: finite(p.fidelity.heading_error),
                torque_excess: finite(p.fidelity.torque_excess),
            },
            obstacle_margin: p.obstacle_margin.map(finite),
            reference: None,
            solver: SolverReport {
                iterations: p.solver.iterations as u64,
                solve_time_ms: p.solver.solve_time.as_secs_f64() * 1e3,
                constraint_violation: finite(p.solver.constraint_violation),
                kkt_residual: finite(p.solver.kkt_residual),
                starts: Starts {
                    ran: p.solver.starts.ran as u64,
                    converged: p.solver.starts.converged as u64,
                    winner: p.solver.starts.winner as u64,
                    winner_name: (p.solver.starts.converged > 0)
                        .then(|| p.solver.starts.provenance.to_string()),
                    total_iterations: p.solver.starts.total_iterations as u64,
                },
            },
        }
    }
}

impl SolveResponse {
    /// The answer for `plan` of `job`, with the reference the job asks for.
    pub fn of_job(job: &super::SolveJob, plan: &Plan) -> Self {
        let mut resp = Self::from(plan);
        if let Some(period) = job.reference_period {
            let samples = crate::reference::reference(&job.problem, plan, period);
            resp.reference = Some(samples.iter().map(ReferenceSample::from).collect());
        }
        resp
    }
}
