//! The stage-structured optimal control problem the interior-point solver works on.
//!
//! Multiple shooting: decision variables are the controls u_k (k = 0..N−1) and the states x_k
//! (k = 1..N); x_0 is given. The problem is
//!
//! ```text
//! min  Σ_k ℓ_k(x_k, u_k)
//! s.t. x_{k+1} = f_k(x_k, u_k)                 (dynamics, k = 0..N−1)
//!      lo ≤ (x_k, u_k) ≤ hi                    (simple bounds, kept strictly interior)
//!      glo_k ≤ g_k(x_k, u_k) ≤ ghi_k           (stage constraints, k = 0..N−1)
//!      glo_N ≤ g_N(x_N) ≤ ghi_N                (terminal constraints)
//! ```
//!
//! Stage variables are z = (x, u) with `NX` states and `NU` controls. The solver only ever asks for
//! stage-local values and derivatives, which is what lets it factor the Newton system with a Riccati
//! recursion in O(N).
use nalgebra::{SMatrix, SVector};

/// States per stage in the optimisation model: the including module's `STATES`.
pub const NX: usize = super::STATES;
/// Controls per stage.
pub const NU: usize = 3;
/// Stage variables z = (x, u).
pub const NZ: usize = NX + NU;

/// A state vector.
pub type VecX = SVector<f64, NX>;
/// A control vector.
pub type VecU = SVector<f64, NU>;
/// A stage variable vector z = (x, u).
pub type VecZ = SVector<f64, NZ>;
/// The Jacobian of the dynamics ∂f/∂z.
pub type JacF = SMatrix<f64, NX, NZ>;
/// A stage Hessian over z.
pub type HessZ = SMatrix<f64, NZ, NZ>;

/// First-order information of one stage at a point.
#[derive(Debug, Clone)]
pub struct StageEval {
    /// Next state f_k(x_k, u_k).
    pub f: VecX,
    /// ∂f/∂z.
    pub jf: JacF,
    /// Stage cost ℓ_k.
    pub cost: f64,
    /// ∇ℓ_k over z.
    pub grad: VecZ,
    /// Stage constraint values g_k.
    pub g: Vec<f64>,
    /// Rows of ∂g_k/∂z.
    pub jg: Vec<VecZ>,
    /// Values [`Ocp::eval_stage`] keeps for [`Ocp::stage_hessian`] at the same point, so that
    /// the two need not compute them twice (the robot problem: sin φ and cos φ). The solver
    /// only stores and passes them.
    pub aux: [f64; 2],
}

impl StageEval {
    /// A zeroed evaluation with room for `m` stage constraints.
    pub fn new(m: usize) -> Self {
        let mut e = Self {
            f: VecX::zeros(),
            jf: JacF::zeros(),
            cost: 0.0,
            grad: VecZ::zeros(),
            g: Vec::new(),
            jg: Vec::new(),
            aux: [0.0; 2],
        };
        e.reset(m);
        e
    }

    /// Makes this the same as [`StageEval::new`]`(m)`, keeping the allocations.
    pub fn reset(&mut self, m: usize) {
        self.f = VecX::zeros();
        self.jf = JacF::zeros();
        self.cost = 0.0;
        self.grad = VecZ::zeros();
        super::refill(&mut self.g, m, 0.0);
        super::refill(&mut self.jg, m, VecZ::zeros());
        self.aux = [0.0; 2];
    }
}

/// Terminal constraint values and Jacobian rows (over x_N).
#[derive(Debug, Clone, Default)]
pub struct TerminalEval {
    /// g_N(x_N).
    pub g: Vec<f64>,
    /// Rows of ∂g_N/∂x.
    pub jg: Vec<VecX>,
}

impl TerminalEval {
    /// Zeroed values and rows for `m` terminal constraints, keeping the allocations.
    pub fn reset(&mut self, m: usize) {
        super::refill(&mut self.g, m, 0.0);
        super::refill(&mut self.jg, m, VecX::zeros());
    }
}

/// A stage-structured NLP (see the module header).
pub trait Ocp {
    /// Horizon N (≥ 1).
    fn horizon(&self) -> usize;
    /// The fixed initial state x_0.
    fn initial_state(&self) -> VecX;
    /// Bounds on the controls u_k (±∞ where absent).
    fn control_bounds(&self, k: usize) -> (VecU, VecU);
    /// Bounds on the states x_k, k = 1..N (±∞ where absent).
    fn state_bounds(&self, k: usize) -> (VecX, VecX);
    /// Number of stage constraints g_k (k = 0..N−1).
    fn stage_constraint_count(&self, k: usize) -> usize;
    /// Number of terminal constraints g_N.
    fn terminal_constraint_count(&self) -> usize;
    /// Bounds of g_k (k = 0..N−1) or, for k = N, of g_N.
    fn constraint_bounds(&self, k: usize, lo: &mut [f64], hi: &mut [f64]);
    /// Relative size of the regularisation δ that the solver adds to the Hessian's diagonal
    /// when the Newton step needs inertia correction, per variable of x_k (also x_N) and of u_k.
    /// δ is a proximal term in the variables' own units, so these weights are the problem's
    /// scaling of it. Default: 1 for every variable.
    fn regularization_weights(&self) -> (VecX, VecU) {
        (VecX::repeat(1.0), VecU::repeat(1.0))
    }
    /// Values and first derivatives of stage k.
    fn eval_stage(&self, k: usize, x: &VecX, u: &VecU, out: &mut StageEval);
    /// The values of stage k alone (f_k, ℓ_k, g_k and `aux`), for the line search's trial points,
    /// of which a third are rejected on the paper's cases. Returns whether `out` got the first derivatives too; when it
    /// did not, [`Ocp::eval_stage_derivatives`] completes it if the point is accepted. The two
    /// together must give what [`Ocp::eval_stage`] gives. Default: the whole evaluation.
    fn eval_stage_values(&self, k: usize, x: &VecX, u: &VecU, out: &mut StageEval) -> bool {
        self.eval_stage(k, x, u, out);
        true
    }
    /// The first derivatives of stage k at the point whose values [`Ocp::eval_stage_values`]
    /// wrote into `out` (and returned `false`). Default: the whole evaluation.
    fn eval_stage_derivatives(&self, k: usize, x: &VecX, u: &VecU, out: &mut StageEval) {
        self.eval_stage(k, x, u, out);
    }
    /// Terminal constraint values and Jacobian.
    fn eval_terminal(&self, x: &VecX, out: &mut TerminalEval);
    /// Hessian over z of σ ℓ_k + λᵀ f_k + yᵀ g_k (the stage's part of the Lagrangian), at the
    /// point `eval` was last evaluated at by [`Ocp::eval_stage`].
    #[allow(clippy::too_many_arguments)]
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
    );
    /// Hessian over x_N of yᵀ g_N (zero for linear terminal constraints).
    fn terminal_hessian(&self, x: &VecX, y: &[f64], out: &mut SMatrix<f64, NX, NX>);
}
