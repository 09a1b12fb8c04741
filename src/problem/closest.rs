//! The closest approach: the problem with its terminal constraints made a cost, for telling a goal
//! out of reach from a solver that failed.
//!
//! [`Closest`] keeps the dynamics and every bound and path constraint of the problem but drops the
//! goal's pose bounds and rest rows, and minimises instead the penalty
//! ½ ρ (Δx² + Δy² + b² Δφ² + T_max² (v² + b² ω²)) of the final state, plus the problem's own cost
//! scaled far down to keep the Newton systems regular. A point where this converges with a
//! penalty above what any final state within the tolerances has is a local certificate: no plan
//! near it meets the terminal constraints.
use super::Problem;
use crate::solver::ocp::{HessZ, NX, Ocp, StageEval, TerminalEval, VecU, VecX};
use nalgebra::SMatrix;

/// The problem's own cost is weighed by this in the closest approach.
const OWN_COST: f64 = 1e-6;

/// The closest-approach problem of a [`Problem`] (see the module header).
pub struct Closest<'a> {
    problem: &'a Problem,
    /// ρ times the penalty's weights per reduced state (x, y, φ, v_R, v_L).
    weights: VecX,
    /// The goal state: the goal's pose at rest.
    target: VecX,
}

impl<'a> Closest<'a> {
    /// The closest approach of `problem`, its penalty normalised by the start's distance to the
    /// goal (or the half-width, when that is larger) squared.
    pub fn new(problem: &'a Problem) -> Self {
        let s = problem.spec();
        let (r, b) = (problem.robot().r(), problem.robot().b());
        let scale = (s.goal.x - s.start.x).hypot(s.goal.y - s.start.y).max(b);
        let rho = 1.0 / (scale * scale);
        let speed = s.sampling_period.max.powi(2) * r * r / 2.0;
        Self {
            problem,
            weights: VecX::new(1.0, 1.0, b * b, speed, speed) * rho,
            target: VecX::new(s.goal.x, s.goal.y, s.goal.heading, 0.0, 0.0),
        }
    }

    /// The penalty at the final reduced state `x`.
    pub fn penalty(&self, x: &VecX) -> f64 {
        let e = x - self.target;
        0.5 * e.component_mul(&e).dot(&self.weights)
    }

    /// The largest penalty of a final state that meets every terminal tolerance.
    pub fn tolerated(&self) -> f64 {
        let s = self.problem.spec();
        let b = self.problem.robot().b();
        // |v|, |ω| ≤ ε_v bound T_max² (v² + b² ω²) by T_max² ε_v² (1 + b²).
        let speed = s.sampling_period.max.powi(2);
        0.5 * self.weights[0]
            * (2.0 * s.tol_position.powi(2)
                + b * b * s.tol_heading.powi(2)
                + speed * s.tol_velocity.powi(2) * (1.0 + b * b))
    }

    fn last(&self, k: usize) -> bool {
        k + 1 == self.problem.horizon()
    }

    /// Scales the own cost and, at the last stage, adds the penalty of f (and its gradient when
    /// `gradient`).
    fn add_penalty(&self, k: usize, out: &mut StageEval, gradient: bool) {
        out.cost *= OWN_COST;
        if gradient {
            out.grad *= OWN_COST;
        }
        if self.last(k) {
            out.cost += self.penalty(&out.f);
        }
        if gradient {
            self.add_penalty_gradient(k, out);
        }
    }

    /// At the last stage, adds the penalty's gradient J_fᵀ Q (f − target) to `out.grad`.
    fn add_penalty_gradient(&self, k: usize, out: &mut StageEval) {
        if self.last(k) {
            let qe = (out.f - self.target).component_mul(&self.weights);
            out.grad += out.jf.transpose() * qe;
        }
    }
}

impl Ocp for Closest<'_> {
    fn horizon(&self) -> usize {
        self.problem.horizon()
    }

    fn initial_state(&self) -> VecX {
        self.problem.initial_state()
    }

    fn control_bounds(&self, k: usize) -> (VecU, VecU) {
        self.problem.control_bounds(k)
    }

    fn state_bounds(&self, k: usize) -> (VecX, VecX) {
        let (mut lo, mut hi) = self.problem.state_bounds(k);
        if k == self.horizon() {
            for i in 0..3 {
                lo[i] = f64::NEG_INFINITY;
                hi[i] = f64::INFINITY;
            }
        }
        (lo, hi)
    }

    fn regularization_weights(&self) -> (VecX, VecU) {
        self.problem.regularization_weights()
    }

    fn stage_constraint_count(&self, k: usize) -> usize {
        self.problem.stage_constraint_count(k)
    }

    fn terminal_constraint_count(&self) -> usize {
        self.problem.terminal_constraint_count()
    }

    fn constraint_bounds(&self, k: usize, lo: &mut [f64], hi: &mut [f64]) {
        self.problem.constraint_bounds(k, lo, hi);
        if k == self.horizon() {
            // The rest rows become part of the penalty.
            lo[..2].fill(f64::NEG_INFINITY);
            hi[..2].fill(f64::INFINITY);
        }
    }

    fn eval_stage(&self, k: usize, x: &VecX, u: &VecU, out: &mut StageEval) {
        self.problem.eval_stage(k, x, u, out);
        self.add_penalty(k, out, true);
    }

    fn eval_stage_values(&self, k: usize, x: &VecX, u: &VecU, out: &mut StageEval) -> bool {
        let full = self.problem.eval_stage_values(k, x, u, out);
        self.add_penalty(k, out, full);
        full
    }

    fn eval_stage_derivatives(&self, k: usize, x: &VecX, u: &VecU, out: &mut StageEval) {
        let cost = out.cost;
        self.problem.eval_stage_derivatives(k, x, u, out);
        out.cost = cost;
        out.grad *= OWN_COST;
        self.add_penalty_gradient(k, out);
    }

    fn eval_terminal(&self, x: &VecX, out: &mut TerminalEval) {
        self.problem.eval_terminal(x, out)
    }

    fn stage_hessian(
        &self,
        k: usize,
        x: &VecX,
        u: &VecU,
        eval: &StageEval,
        sigma: f64,
        lambda: &VecX,
        y: &[f64],
        out: &mut HessZ,
    ) {
        if !self.last(k) {
            return self
                .problem
                .stage_hessian(k, x, u, eval, sigma * OWN_COST, lambda, y, out);
        }
        // σ P(f) adds σ Q (f − target) to the dynamics' multiplier and σ J_fᵀ Q J_f.
        let qe = (eval.f - self.target).component_mul(&self.weights);
        let lam = lambda + qe * sigma;
        self.problem
            .stage_hessian(k, x, u, eval, sigma * OWN_COST, &lam, y, out);
        let qj = SMatrix::<f64, NX, NX>::from_diagonal(&self.weights) * eval.jf;
        *out += eval.jf.transpose() * qj * sigma;
    }

    fn terminal_hessian(&self, x: &VecX, y: &[f64], out: &mut SMatrix<f64, NX, NX>) {
        self.problem.terminal_hessian(x, y, out)
    }
}
