//! Diagonal scaling of a stage-structured problem: the solver works on z̃ = z ⊘ s, the leading
//! rows of every stage's constraints multiplied by one factor and the cost by another, so that
//! problems of very different sizes and units present it with numbers of the same order.
use super::ocp::{HessZ, NU, NX, NZ, Ocp, StageEval, TerminalEval, VecU, VecX, VecZ};
use super::{Guess, Solution};
use nalgebra::SMatrix;
use std::cell::RefCell;

/// The typical size of each variable and the factors on rows and cost.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Scaling {
    /// Size of each state: x = s_x ⊙ x̃.
    pub x: VecX,
    /// Size of each control: u = s_u ⊙ ũ.
    pub u: VecU,
    /// How many leading rows of every stage's constraints `lead_factor` multiplies.
    pub lead_rows: usize,
    /// Factor on those rows (their bounds too).
    pub lead_factor: f64,
    /// Factor on the cost.
    pub cost: f64,
}

impl Scaling {
    fn z(&self) -> VecZ {
        let mut z = VecZ::zeros();
        z.fixed_rows_mut::<NX>(0).copy_from(&self.x);
        z.fixed_rows_mut::<NU>(NX).copy_from(&self.u);
        z
    }

    fn row(&self, i: usize) -> f64 {
        if i < self.lead_rows {
            self.lead_factor
        } else {
            1.0
        }
    }

    /// A guess in the scaled variables.
    pub fn guess(&self, g: &Guess) -> Guess {
        Guess {
            x: g.x.iter().map(|x| x.component_div(&self.x)).collect(),
            u: g.u.iter().map(|u| u.component_div(&self.u)).collect(),
            mu_init: g.mu_init,
        }
    }

    /// A solution of the scaled problem in the problem's own variables.
    pub fn unscale(&self, mut sol: Solution) -> Solution {
        for x in &mut sol.x {
            x.component_mul_assign(&self.x);
        }
        for u in &mut sol.u {
            u.component_mul_assign(&self.u);
        }
        for l in &mut sol.lambda {
            l.component_div_assign(&(self.x * self.cost));
        }
        sol.objective /= self.cost;
        sol
    }
}

/// `inner` as the solver sees it under a [`Scaling`].
pub struct Scaled<'a, P: Ocp> {
    inner: &'a P,
    s: Scaling,
    sz: VecZ,
    /// The constraint multipliers in the inner problem's rows, reused across calls.
    rows: RefCell<Vec<f64>>,
}

impl<'a, P: Ocp> Scaled<'a, P> {
    /// `inner` under scaling `s`.
    pub fn new(inner: &'a P, s: Scaling) -> Self {
        Self {
            inner,
            s,
            sz: s.z(),
            rows: RefCell::new(Vec::new()),
        }
    }

    fn point(&self, x: &VecX, u: &VecU) -> (VecX, VecU) {
        (x.component_mul(&self.s.x), u.component_mul(&self.s.u))
    }

    fn values(&self, out: &mut StageEval) {
        out.f.component_div_assign(&self.s.x);
        out.cost *= self.s.cost;
        for (i, g) in out.g.iter_mut().enumerate() {
            *g *= self.s.row(i);
        }
    }

    fn derivatives(&self, out: &mut StageEval) {
        for i in 0..NX {
            for j in 0..NZ {
                out.jf[(i, j)] *= self.sz[j] / self.s.x[i];
            }
        }
        out.grad.component_mul_assign(&(self.sz * self.s.cost));
        for (i, row) in out.jg.iter_mut().enumerate() {
            row.component_mul_assign(&(self.sz * self.s.row(i)));
        }
    }
}

impl<P: Ocp> Ocp for Scaled<'_, P> {
    fn horizon(&self) -> usize {
        self.inner.horizon()
    }

    fn initial_state(&self) -> VecX {
        self.inner.initial_state().component_div(&self.s.x)
    }

    fn control_bounds(&self, k: usize) -> (VecU, VecU) {
        let (lo, hi) = self.inner.control_bounds(k);
        (lo.component_div(&self.s.u), hi.component_div(&self.s.u))
    }

    fn state_bounds(&self, k: usize) -> (VecX, VecX) {
        let (lo, hi) = self.inner.state_bounds(k);
        (lo.component_div(&self.s.x), hi.component_div(&self.s.x))
    }

    fn stage_constraint_count(&self, k: usize) -> usize {
        self.inner.stage_constraint_count(k)
    }

    fn terminal_constraint_count(&self) -> usize {
        self.inner.terminal_constraint_count()
    }

    fn constraint_bounds(&self, k: usize, lo: &mut [f64], hi: &mut [f64]) {
        self.inner.constraint_bounds(k, lo, hi);
        if k < self.inner.horizon() {
            for (i, (l, h)) in lo.iter_mut().zip(hi.iter_mut()).enumerate() {
                *l *= self.s.row(i);
                *h *= self.s.row(i);
            }
        }
    }

    fn regularization_weights(&self) -> (VecX, VecU) {
        self.inner.regularization_weights()
    }

    fn eval_stage(&self, k: usize, x: &VecX, u: &VecU, out: &mut StageEval) {
        let (x, u) = self.point(x, u);
        self.inner.eval_stage(k, &x, &u, out);
        self.values(out);
        self.derivatives(out);
    }

    fn eval_stage_values(&self, k: usize, x: &VecX, u: &VecU, out: &mut StageEval) -> bool {
        let (x, u) = self.point(x, u);
        let whole = self.inner.eval_stage_values(k, &x, &u, out);
        self.values(out);
        if whole {
            self.derivatives(out);
        }
        whole
    }

    fn eval_stage_derivatives(&self, k: usize, x: &VecX, u: &VecU, out: &mut StageEval) {
        let (x, u) = self.point(x, u);
        self.inner.eval_stage_derivatives(k, &x, &u, out);
        self.derivatives(out);
    }

    fn eval_terminal(&self, x: &VecX, out: &mut TerminalEval) {
        self.inner.eval_terminal(&x.component_mul(&self.s.x), out);
        for row in &mut out.jg {
            row.component_mul_assign(&self.s.x);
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
        let (x, u) = self.point(x, u);
        let lambda = lambda.component_div(&self.s.x);
        let mut ys = self.rows.borrow_mut();
        ys.clear();
        ys.extend(y.iter().enumerate().map(|(i, v)| v * self.s.row(i)));
        self.inner
            .stage_hessian(k, &x, &u, eval, sigma * self.s.cost, &lambda, &ys, out);
        for i in 0..NZ {
            for j in 0..NZ {
                out[(i, j)] *= self.sz[i] * self.sz[j];
            }
        }
    }

    fn terminal_hessian(&self, x: &VecX, y: &[f64], out: &mut SMatrix<f64, NX, NX>) {
        self.inner
            .terminal_hessian(&x.component_mul(&self.s.x), y, out);
        for i in 0..NX {
            for j in 0..NX {
                out[(i, j)] *= self.s.x[i] * self.s.x[j];
            }
        }
    }
}
