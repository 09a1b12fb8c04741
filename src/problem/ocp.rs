//! The problem as the solver sees it: [`Ocp`] over the reduced state (x, y, φ, v_R, v_L) and the
//! controls (u_R, u_L, T_s), with bounds, constraint rows and their bounds.
use super::Problem;
use crate::solver::ocp::{HessZ, NX, Ocp, StageEval, TerminalEval, VecU, VecX};
use nalgebra::SMatrix;

impl Ocp for Problem {
    fn horizon(&self) -> usize {
        self.spec.steps
    }

    fn initial_state(&self) -> VecX {
        let s = &self.spec;
        VecX::new(
            s.start.x,
            s.start.y,
            s.start.heading,
            s.start_wheel_speeds[0],
            s.start_wheel_speeds[1],
        )
    }

    fn control_bounds(&self, _k: usize) -> (VecU, VecU) {
        let s = &self.spec;
        let (amin, amax) = s
            .wheel_acceleration
            .map_or((f64::NEG_INFINITY, f64::INFINITY), |a| (a.min, a.max));
        (
            VecU::new(amin, amin, s.sampling_period.min),
            VecU::new(amax, amax, s.sampling_period.max),
        )
    }

    fn state_bounds(&self, k: usize) -> (VecX, VecX) {
        let s = &self.spec;
        let inf = f64::INFINITY;
        let (vmin, vmax) = s.wheel_speed.map_or((-inf, inf), |v| (v.min, v.max));
        let mut lo = VecX::new(-inf, -inf, -inf, vmin, vmin);
        let mut hi = VecX::new(inf, inf, inf, vmax, vmax);
        if k == s.steps {
            let g = &s.goal;
            let (e, ep) = (s.tol_position, s.tol_heading);
            lo[0] = g.x - e;
            hi[0] = g.x + e;
            lo[1] = g.y - e;
            hi[1] = g.y + e;
            lo[2] = g.heading - ep;
            hi[2] = g.heading + ep;
        }
        (lo, hi)
    }

    /// δ at full size on T_s and at 1% on the states and wheel accelerations: the negative curvature
    /// inertia correction removes comes mostly from the products of T_s with the wheel speeds and
    /// accelerations in f_D, so damping T_s alone keeps the step nearly exact in the others.
    fn regularization_weights(&self) -> (VecX, VecU) {
        (VecX::repeat(0.01), VecU::new(0.01, 0.01, 1.0))
    }

    fn stage_constraint_count(&self, k: usize) -> usize {
        2 + self.spec.obstacles.len() * self.checks_at(k)
    }

    fn terminal_constraint_count(&self) -> usize {
        2 + self.spec.obstacles.len()
    }

    fn constraint_bounds(&self, k: usize, lo: &mut [f64], hi: &mut [f64]) {
        let s = &self.spec;
        if k == s.steps {
            lo[..2].fill(-s.tol_velocity);
            hi[..2].fill(s.tol_velocity);
        } else {
            lo[..2].fill(s.torque.min);
            hi[..2].fill(s.torque.max);
        }
        // Obstacles: squared distance over squared inflated radius at least 1.
        lo[2..].fill(1.0);
        hi[2..].fill(f64::INFINITY);
    }

    fn eval_stage(&self, k: usize, x: &VecX, u: &VecU, out: &mut StageEval) {
        self.eval_stage_dispatch(k, x, u, out)
    }

    fn eval_stage_values(&self, k: usize, x: &VecX, u: &VecU, out: &mut StageEval) -> bool {
        self.eval_values_dispatch(k, x, u, out)
    }

    fn eval_stage_derivatives(&self, _k: usize, x: &VecX, u: &VecU, out: &mut StageEval) {
        self.eval_derivatives_dispatch(x, u, out)
    }

    fn eval_terminal(&self, x: &VecX, out: &mut TerminalEval) {
        let (r, b) = (self.robot.r(), self.robot.b());
        let [v, w] = self.robot.body_velocity(x[3], x[4]);
        out.g[0] = v;
        out.g[1] = w;
        out.jg[0] = VecX::new(0.0, 0.0, 0.0, r / 2.0, r / 2.0);
        out.jg[1] = VecX::new(0.0, 0.0, 0.0, r / (2.0 * b), -r / (2.0 * b));
        for (i, o) in self.spec.obstacles.iter().enumerate() {
            let r2 = self.inflated_radius(o).powi(2);
            let (dx, dy) = (x[0] - o.x, x[1] - o.y);
            out.g[2 + i] = (dx * dx + dy * dy) / r2;
            out.jg[2 + i] = VecX::new(2.0 * dx / r2, 2.0 * dy / r2, 0.0, 0.0, 0.0);
        }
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
        self.stage_hessian_dispatch(k, x, u, eval, sigma, lambda, y, out)
    }

    fn terminal_hessian(&self, _x: &VecX, y: &[f64], out: &mut SMatrix<f64, NX, NX>) {
        out.fill(0.0);
        for (i, o) in self.spec.obstacles.iter().enumerate() {
            let w = 2.0 * y[2 + i] / self.inflated_radius(o).powi(2);
            out[(0, 0)] += w;
            out[(1, 1)] += w;
        }
    }
}
