//! The method's constants, each with the reason for its value. IPOPT's names are given where the
//! constant is IPOPT's; docs/tuning.md records how the others were chosen.

/// Fraction of the distance to a bound that a cold start's point keeps (IPOPT's bound_push).
pub(super) const BOUND_PUSH: f64 = 1e-2;
/// Largest bound multiplier μ/gap of a warm start, so that a point at its bound stays usable.
pub(super) const WARM_Z_MAX: f64 = 1e6;
/// Barrier parameter of a cold start: below IPOPT's 0.1, since the default guesses are close.
pub(super) const MU_INIT: f64 = 0.01;
/// Initial barrier parameter for restarting from a solution of the same problem.
pub const WARM_MU_INIT: f64 = 1e-8;
/// Initial barrier parameter for starting from a solution of a neighbouring problem.
pub const NEIGHBOUR_MU_INIT: f64 = 1e-4;
/// Barrier decrease μ ← max(tol/10, min(κ_μ μ, μ^θ_μ)) (IPOPT's κ_μ and θ_μ).
pub(super) const KAPPA_MU: f64 = 0.2;
/// See [`KAPPA_MU`].
pub(super) const THETA_MU: f64 = 1.5;
/// A cold start's barrier problem counts as solved below κ_ε μ; 1 (IPOPT: 10) keeps μ from
/// collapsing before the iterate is near a solution.
pub(super) const KAPPA_EPS: f64 = 1.0;
/// κ_ε of a warm start (IPOPT's 10): it begins near a solution, where caution costs iterations.
pub(super) const KAPPA_EPS_WARM: f64 = 10.0;
/// Scaling threshold of the optimality error (IPOPT's s_max).
pub(super) const S_MAX: f64 = 100.0;
/// Bound multipliers stay at most a factor κ_Σ above μ/gap (IPOPT's κ_Σ).
pub(super) const KAPPA_SIGMA: f64 = 1e10;
/// ... and at most κ_Σ,low below it, so that every bound keeps some barrier curvature in the
/// Newton step instead of cutting it short later.
pub(super) const KAPPA_SIGMA_LOW: f64 = 1e3;
/// Armijo constant of the filter line search (IPOPT's η_φ).
pub(super) const ETA: f64 = 1e-4;
/// Required reduction of the constraint violation (IPOPT's γ_θ).
pub(super) const GAMMA_THETA: f64 = 1e-5;
/// Required reduction of the barrier merit (IPOPT's γ_φ).
pub(super) const GAMMA_PHI: f64 = 1e-8;
/// Switching-condition constants (IPOPT's δ, s_θ, s_φ).
pub(super) const DELTA_SW: f64 = 1.0;
/// See [`DELTA_SW`].
pub(super) const S_THETA: f64 = 1.1;
/// See [`DELTA_SW`].
pub(super) const S_PHI: f64 = 2.3;
/// Filter margins relative to the starting violation: θ above θ_max is never accepted, and
/// below θ_min the switching condition applies (IPOPT's defaults).
pub(super) const THETA_MAX_FACTOR: f64 = 1e4;
/// See [`THETA_MAX_FACTOR`].
pub(super) const THETA_MIN_FACTOR: f64 = 1e-4;
/// Smallest step tried by the line search.
pub(super) const ALPHA_MIN: f64 = 1e-12;
/// Consecutive line searches without an acceptable point after which the solve gives up.
pub(super) const MAX_FAILED_SEARCHES: usize = 10;
/// δ of the least-squares multiplier estimate: large enough that the primal step is negligible.
pub(super) const LSQ_DELTA: f64 = 1e3;
/// A cold start keeps the least-squares multipliers only when none exceeds this (IPOPT's
/// constr_mult_init_max, whose default is 1e3).
pub(super) const LSQ_INIT_MAX: f64 = 30.0;
/// Above this last δ the factorisation without regularisation is not tried first.
pub(super) const DELTA_SKIP_ZERO: f64 = 1e-6;
/// First δ when the last iteration needed none (IPOPT's δ_w^0).
pub(super) const DELTA_FIRST: f64 = 1e-4;
/// Smallest δ kept when decaying the last one by a third.
pub(super) const DELTA_MIN: f64 = 1e-20;
/// Beyond this δ the Hessian is taken as impossible to correct.
pub(super) const DELTA_MAX: f64 = 1e40;
/// Growth of δ between failed factorisations, from a first δ and from a decayed last one:
/// gentler than IPOPT's 100× and 8×, so the step keeps more of the Hessian's curvature.
pub(super) const DELTA_GROWTH_FIRST: f64 = 4.0;
/// See [`DELTA_GROWTH_FIRST`].
pub(super) const DELTA_GROWTH: f64 = 2.0;
/// A step cut below α_p / 2^SHORT_STEP_CUTS was too long for the problem's nonlinearity: the
/// next inertia correction starts from a larger δ, as shrinking a trust region would.
pub(super) const SHORT_STEP_CUTS: i32 = 3;
/// The next δ after a short step: at least this factor times the last...
pub(super) const SHORT_STEP_DELTA_GROWTH: f64 = 2.0;
/// ... and at least this.
pub(super) const SHORT_STEP_DELTA_MIN: f64 = 1e-4;
/// A converged iterate with primal residual below this fraction of the tolerance is accepted
/// without re-simulating its controls; above it, the re-simulated plan must meet the tolerance.
pub(super) const RESIMULATION_FREE: f64 = 0.01;

/// The narrowest band, relative to its bounds' size (at least 1), that a variable bounded on both
/// sides is given: a fixed sampling period (min = max) would otherwise start with no gap to
/// either bound and end the solve at its first iteration.
pub const MIN_BOUND_BAND: f64 = 1e-10;
