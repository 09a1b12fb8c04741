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
//! those of the OCP; [`Riccati`] solves it. The step Δs = JgΔw + (g − s) and the multiplier steps
//! follow by back-substitution.
#![allow(non_snake_case)]

use super::ocp::{NU, NX, NZ, Ocp, StageEval, TerminalEval, VecU, VecX, VecZ};
use super::riccati::{KktStage, Riccati, UNIFORM, Weights};
use super::wide::wide_twin;
use super::{Settings, Status, refill};
use nalgebra::SMatrix;
use std::time::{Duration, Instant};

type MatX = SMatrix<f64, NX, NX>;

/// Stage variables per step in the flat layout [u_0, x_1, u_1, x_2, …, u_{N−1}, x_N].
const NS: usize = NX + NU;

/// Fraction of the distance to a bound that initial points keep (IPOPT's bound_push/bound_frac).
const BOUND_PUSH: f64 = 1e-2;
/// Barrier parameter at the start of a cold solve (IPOPT's default is 0.1). With 0.01 and
/// κ_ε = 1 below (measured with IPOPT's δ growth, before [`DELTA_GROWTH`]), the paper's seven
/// cases take 544 iterations from their default guesses instead of 668, the default multi-start
/// 3408 instead of 3794 over all seven, and the multi-start is
/// within 0.1% of CasADi's best on 29 of 30 unseen scenarios instead of 28
/// (`bench/casadi_unseen.py`).
const MU_INIT: f64 = 0.01;
/// Initial barrier parameter for restarting from a solution of the same problem.
pub const WARM_MU_INIT: f64 = 1e-8;
/// Initial barrier parameter for starting from a solution of a neighbouring problem.
pub const NEIGHBOUR_MU_INIT: f64 = 1e-4;
/// Barrier update: μ ← max(tol/10, min(κ_μ μ, μ^θ_μ)) once the barrier problem is solved to κ_ε μ.
const KAPPA_MU: f64 = 0.2;
const THETA_MU: f64 = 1.5;
/// κ_ε (IPOPT's default is 10): a barrier problem counts as solved only when its error is below
/// μ itself, which keeps μ from collapsing to its floor before the iterate is near a solution.
const KAPPA_EPS: f64 = 1.0;
/// κ_ε of a warm start (a given barrier parameter): IPOPT's 10. Such a start begins near a
/// solution of this problem or a neighbouring one, where the cold start's caution costs
/// iterations instead (a polishing leg of Example 1 reached an error of 1.5e-4 at μ = 1e-4 in
/// its 11th iteration, then wandered for 38 more before μ fell). The default multi-start over
/// 2 × 200 scenarios of `bench/iterations.py`'s generator (seeds 23, 51; its homotopy and
/// polishing legs start warm) took 112820 iterations instead of 114643 with κ_ε = 1 (3: 113898;
/// 30: 111811; 100: 111118), 368 objectives the same, 18 lower, 14 higher (by at most 0.027%);
/// the paper's seven cases 1654 instead of 1722 with the same objectives.
const KAPPA_EPS_WARM: f64 = 10.0;
/// Scaling threshold of the optimality error (IPOPT's s_max).
const S_MAX: f64 = 100.0;
/// Multipliers are kept at most a factor κ_Σ above μ/slack (IPOPT's κ_Σ)...
const KAPPA_SIGMA: f64 = 1e10;
/// ... and at most a factor κ_Σ,low below it. IPOPT uses κ_Σ on both sides; a multiplier far
/// below μ/slack leaves its bound out of the Newton step's barrier curvature, and the step then
/// runs into that bound and is cut to α ≈ 1e-3–1e-6 for several iterations (seen on Example 1
/// pure time at a sampling period's lower bound, z·slack ≈ 1e-9 at μ = 1e-3). With 1e3, one
/// start takes 93 iterations there instead of 105; `bench/iterations.py` (200 scenarios, one
/// start): 10730 → 10606 at seed 11, 12463 → 11815 at 23, 12136 → 11717 at 37, 11353 → 10906 at
/// 51, all optimal. 1e2 cut more (74 on Example 1 pure time) but left default multi-starts of
/// random scenarios up to 14% above the 1e10 ones; 1e3 stays within 0.35% either way per
/// scenario, the totals over 3 × 150 scenarios within 0.004%.
const KAPPA_SIGMA_LOW: f64 = 1e3;
/// Filter line search constants (IPOPT's defaults).
const ETA: f64 = 1e-4;
const GAMMA_THETA: f64 = 1e-5;
const GAMMA_PHI: f64 = 1e-8;
const DELTA_SW: f64 = 1.0;
const S_THETA: f64 = 1.1;
const S_PHI: f64 = 2.3;
/// δ of the least-squares multiplier estimate ([`Workspace::estimate_multipliers`]).
const LSQ_DELTA: f64 = 1e3;
/// A cold start keeps the least-squares multiplier estimate only when no multiplier exceeds this
/// in magnitude, and otherwise starts from zero multipliers (IPOPT's constr_mult_init_max, whose
/// default is 1e3). Over 200 one-start scenarios at each of the seeds 11 / 23 / 37 / 51
/// (`bench/iterations.py`'s generator), zero multipliers took 44234 iterations in all; the
/// estimate with the bound 1e1 / 2e1 / 3e1 / 5e1 / 1e2 / 1e3 took 44122 / 44223 / 44188 / 44351 /
/// 44704 / 45942, each with all 800 optimal and a lower objective sum on three or four of the
/// four seeds. Among the bounds that keep the iterations within 0.3% of zero multipliers', 3e1
/// and 5e1 also keep the estimate on Example 2 case 1 (39 iterations instead of 77); the paper's
/// seven cases take 312 iterations with one start instead of 363.
const LSQ_INIT_MAX: f64 = 30.0;
/// Above this last regularisation δ the factorisation at δ = 0 is not tried first.
const DELTA_SKIP_ZERO: f64 = 1e-6;
/// Growth of δ between failed factorisations: from a first δ of 1e-4 when the last iteration
/// needed none, otherwise from a third of the last δ. IPOPT grows it 100× and 8× (κ̄_w⁺, κ_w⁺);
/// growing it 4× and 2× lands within a factor 2 of the smallest δ that works, so the step
/// keeps more of the Hessian's curvature. On 200 random scenarios (`bench/iterations.py`, seed
/// 11, one start each, uniform δ) that takes 15013 iterations instead of 19687 and ends optimal on
/// all 200 instead of 199; over the paper's seven cases, 387 instead of 544.
const DELTA_GROWTH_FIRST: f64 = 4.0;
const DELTA_GROWTH: f64 = 2.0;
/// A step the line search cut below α_p / 2^SHORT_STEP_CUTS (the fraction-to-the-boundary step)
/// was too long for the problem's nonlinearity, typically along a nearly flat direction of a
/// barely convex Hessian (δ = 0): the next iteration's inertia correction then starts from at
/// least max(SHORT_STEP_DELTA_GROWTH δ, SHORT_STEP_DELTA_MIN), which shortens the step and turns
/// it towards descent, as shrinking a trust region would, instead of crawling at α ≈ 2⁻⁸–2⁻¹¹
/// with θ growing like α² (one start of Example 3's pure-energy point did for more than 60
/// iterations, 176 in all; 52 with this rule and [`KAPPA_SIGMA_LOW`]). The δ then decays by a
/// third per iteration as before. Measured with `bench/iterations.py` (one start per scenario,
/// 200 scenarios each): 11582 → 10730 iterations at seed 11, 13273 → 12463 at seed 23,
/// 12155 → 12136 at seed 37, 11285 → 11353 at seed 51, all optimal; Example 3 one start 61 → 48.
const SHORT_STEP_CUTS: i32 = 3;
const SHORT_STEP_DELTA_GROWTH: f64 = 2.0;
const SHORT_STEP_DELTA_MIN: f64 = 1e-4;
/// Smallest step tried by the line search.
const ALPHA_MIN: f64 = 1e-12;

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
#[error("invalid solver settings: {}", .0.iter().map(|(f, m)| format!("{f}: {m}")).collect::<Vec<_>>().join("; "))]
pub struct SettingsError(pub Vec<(&'static str, String)>);

#[derive(Default)]
struct Workspace {
    n: usize,
    x0: VecX,
    w: Vec<f64>,
    wl: Vec<f64>,
    wu: Vec<f64>,
    /// Indices of the variables with a finite bound on either side, ascending; the bound loops
    /// run over these only (z_L, z_U, Σ_w and the multiplier steps stay 0 elsewhere).
    bounded: Vec<usize>,
    /// Barrier gradient over w at the current point (0 where unbounded).
    bgrad_w: Vec<f64>,
    /// 1/(w − w_L) and 1/(w_U − w) at the current point (0 for an infinite side), kept by
    /// [`Workspace::inverse_gaps`]: one division per side and iteration instead of one in every
    /// barrier term, Σ and multiplier step.
    iwl: Vec<f64>,
    iwu: Vec<f64>,
    /// The same for the slacks, 1/(s − g_L) and 1/(g_U − s).
    isl: Vec<f64>,
    isu: Vec<f64>,
    /// Barrier terms −μ Σ ln(gap) at the current point with the μ they were computed for.
    barrier_cache: Option<(f64, f64)>,
    /// The same for the last trial point.
    trial_barrier: Option<(f64, f64)>,
    /// θ (ℓ1 constraint violation) at the current point, once known.
    theta_cache: Option<f64>,
    /// The same for the last trial point, measured by [`Workspace::trial_measures`].
    trial_theta: Option<f64>,
    zl: Vec<f64>,
    zu: Vec<f64>,
    dw: Vec<f64>,
    dzl: Vec<f64>,
    dzu: Vec<f64>,
    w_trial: Vec<f64>,
    sigma_w: Vec<f64>,
    rw: Vec<f64>,
    // General constraints, flat over stages 0..=N.
    goff: Vec<usize>,
    s: Vec<f64>,
    gl: Vec<f64>,
    gu: Vec<f64>,
    y: Vec<f64>,
    vl: Vec<f64>,
    vu: Vec<f64>,
    ds: Vec<f64>,
    dy: Vec<f64>,
    dvl: Vec<f64>,
    dvu: Vec<f64>,
    s_trial: Vec<f64>,
    sigma_s: Vec<f64>,
    t: Vec<f64>,
    rg: Vec<f64>,
    defect: Vec<VecX>,
    best_s: Vec<f64>,
    // Dynamics multipliers and their new values from the QP.
    lam: Vec<VecX>,
    lam_qp: Vec<VecX>,
    evals: Vec<StageEval>,
    term: TerminalEval,
    evals_trial: Vec<StageEval>,
    term_trial: TerminalEval,
    // Whether `evals_trial` holds values only (`Ocp::eval_stage_values`), and `evals` after
    // `accept` until `complete_derivatives`.
    trial_partial: bool,
    evals_partial: bool,
    hess_N: MatX,
    kkt: Vec<KktStage>,
    H_N: MatX,
    q_N: VecX,
    riccati: Riccati,
    /// The problem's weights of the inertia-correction δ over z = (x, u).
    reg_weights: Weights,
    dx: Vec<VecX>,
    du: Vec<VecU>,
    best_w: Vec<f64>,
    best_lam: Vec<VecX>,
    /// The plain Newton step, kept while a second-order correction is tried.
    saved: SavedStep,
}

/// A Newton step and the residuals it was computed from ([`Workspace::save_step`]).
#[derive(Default)]
struct SavedStep {
    dw: Vec<f64>,
    ds: Vec<f64>,
    dy: Vec<f64>,
    dzl: Vec<f64>,
    dzu: Vec<f64>,
    dvl: Vec<f64>,
    dvu: Vec<f64>,
    lam_qp: Vec<VecX>,
    dx: Vec<VecX>,
    du: Vec<VecU>,
    defect: Vec<VecX>,
    rg: Vec<f64>,
}

#[inline]
fn ui(k: usize) -> usize {
    k * NS
}

#[inline]
fn xi(k: usize) -> usize {
    (k - 1) * NS + NU
}

/// `v` as stage blocks [u_k, x_{k+1}] (a trailing part shorter than a block left out).
#[inline(always)]
fn blocks(v: &[f64]) -> &[[f64; NS]] {
    v.as_chunks::<NS>().0
}

/// [`blocks`], mutable.
#[inline(always)]
fn blocks_mut(v: &mut [f64]) -> &mut [[f64; NS]] {
    v.as_chunks_mut::<NS>().0
}

fn state(w: &[f64], x0: &VecX, k: usize) -> VecX {
    if k == 0 {
        *x0
    } else {
        VecX::from_column_slice(&w[xi(k)..xi(k) + NX])
    }
}

fn control(w: &[f64], k: usize) -> VecU {
    VecU::from_column_slice(&w[ui(k)..ui(k) + NU])
}

/// Moves `v` inside [lo, hi] by IPOPT's push rule with the given push.
fn push_inside_by(v: f64, lo: f64, hi: f64, push: f64) -> f64 {
    let width = hi - lo;
    let mut v = v;
    if lo.is_finite() {
        let p = (push * lo.abs().max(1.0)).min(if hi.is_finite() {
            push * width
        } else {
            f64::INFINITY
        });
        v = v.max(lo + p);
    }
    if hi.is_finite() {
        let p = (push * hi.abs().max(1.0)).min(if lo.is_finite() {
            push * width
        } else {
            f64::INFINITY
        });
        v = v.min(hi - p);
    }
    if lo.is_finite() && hi.is_finite() && !(v > lo && v < hi) {
        v = 0.5 * (lo + hi);
    }
    v
}

/// The multipliers `(z_l, z_u)` of a quantity bounded on both sides, at `gaps` from its bounds,
/// both lowered by the same amount until one reaches its central value μ/gap (neither goes
/// below it; they are left as they are when either already lies at or below it, or a bound is
/// infinite). Their difference, all that the dual residual sees, is kept.
///
/// At the last barrier decrease the solver applies this to every pair. On a range narrower than
/// the tolerance (the terminal body velocities within ±1e-9) both multipliers of a pair sit near
/// μ/gap ≈ 10² after the barrier problem before (μ ≈ 1.8e-7), where the last one needs ≈ 0.1:
/// the Newton step's drop of both by that ratio is cut by the fraction to the boundary, and the
/// cut shortens every multiplier's step. `bench/iterations.py`'s generator, 4 × 200 scenarios
/// (seeds 11, 23, 37, 51), one start: 44188 → 43126 iterations together with
/// [`RESIMULATION_FREE`]'s check (43047 without it), every objective the same to 1e-7; the
/// paper's seven cases 312 → 300. Applied at every barrier decrease it took 42872, but raised
/// 265 of the 800 objectives (by up to 0.27%) and lowered 174.
fn rebalanced(gaps: (f64, f64), z: (f64, f64), mu: f64) -> (f64, f64) {
    let (below, above) = gaps;
    if !(below.is_finite() && above.is_finite()) {
        return z;
    }
    let d = (z.0 - mu / below).min(z.1 - mu / above);
    if d > 0.0 { (z.0 - d, z.1 - d) } else { z }
}

/// A converged iterate whose primal residual is below this fraction of the tolerance is
/// accepted without [`Workspace::resimulated_violation`]'s check. Such defects can still add
/// up over the horizon: over the 800 one-start census scenarios the plans' largest re-simulated
/// violation is 1.06e-9, 6% over the tolerance 1e-9 (one scenario of 80 steps, its final
/// position re-simulated 1.06e-9 beyond the goal's ±1e-3; 1.21e-9 before the check).
const RESIMULATION_FREE: f64 = 0.01;

/// Workspaces of finished solves, kept per thread for the next solve there (a multi-start's
/// starts and polishing legs, a sweep's points, a server's requests on its blocking threads): a
/// solve then allocates nothing, and touches no fresh memory. A reused workspace is reset to
/// exactly what a new one holds, so results do not depend on it.
const POOL_SIZE: usize = 4;
/// The most memory a thread's pool keeps (by [`Workspace::footprint`]). A workspace takes about
/// 5 kB per step and 0.31 kB per constraint (each obstacle is checked 10 times a step): Example 1
/// takes 0.2 MB at N = 40 and 10.0 MB at the largest N, 2000, which is kept; with two obstacles
/// at N = 2000 it takes 22.2 MB, which is not. Keeping the memory matters at large N: a fresh
/// workspace of N = 2000 costs some 2500 page faults, 7–14 ms on 2026-12-16's slow VM (`perf`),
/// more than the rest of a time-limited solve's setup.
const POOL_MAX_BYTES: usize = 16 << 20;

thread_local! {
    static POOL: std::cell::RefCell<Vec<Workspace>> = const { std::cell::RefCell::new(Vec::new()) };
}

#[cfg(test)]
thread_local! {
    static NO_POOL: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

/// The largest workspace from this thread's pool (or a new, empty one): its buffers hold any
/// smaller problem without reallocating.
fn pooled() -> Workspace {
    #[cfg(test)]
    if NO_POOL.with(|p| p.get()) {
        return Workspace::default();
    }
    POOL.with(|p| {
        let mut p = p.borrow_mut();
        let largest = (0..p.len()).max_by_key(|&i| p[i].footprint())?;
        Some(p.swap_remove(largest))
    })
    .unwrap_or_default()
}

/// Leaves a workspace sized for `problem` in this thread's pool (when it fits
/// [`POOL_MAX_BYTES`]), its memory touched, so that the thread's next solves up to that size
/// fault in no fresh pages.
pub fn prewarm<P: Ocp>(problem: &P) {
    drop(Solver::new(problem, Settings::default()));
}

/// Bytes kept in this thread's pool.
pub fn pooled_bytes() -> usize {
    POOL.with(|p| kept_bytes(&p.borrow()))
}

fn kept_bytes(pool: &[Workspace]) -> usize {
    pool.iter().map(Workspace::footprint).sum()
}

impl<P: Ocp> Drop for Solver<'_, P> {
    fn drop(&mut self) {
        let ws = std::mem::take(&mut self.ws);
        // During thread teardown the pool may be gone already: the workspace is then freed.
        let _ = POOL.try_with(|p| {
            let mut p = p.borrow_mut();
            if p.len() < POOL_SIZE && kept_bytes(&p) + ws.footprint() <= POOL_MAX_BYTES {
                p.push(ws);
            }
        });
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
        let mut ws = pooled();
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
        let problem = self.problem;
        let settings = &self.settings;
        let time_limit = settings.limit_from(start);
        let tol = settings.tolerance;
        let ws = &mut self.ws;
        let n = ws.n;
        let nw = n * NS;

        // Starting point, pushed strictly inside the bounds.
        for k in 0..n {
            let u = guess
                .u
                .get(k)
                .or(guess.u.last())
                .copied()
                .unwrap_or_else(VecU::zeros);
            let x = guess
                .x
                .get(k + 1)
                .or(guess.x.last())
                .copied()
                .unwrap_or(ws.x0);
            ws.w[ui(k)..ui(k) + NU].copy_from_slice(u.as_slice());
            ws.w[xi(k + 1)..xi(k + 1) + NX].copy_from_slice(x.as_slice());
        }
        let warm = guess.mu_init.filter(|m| m.is_finite() && *m > 0.0);
        let (mu_init, push) = match warm {
            Some(m) => (m.min(MU_INIT), (m / 10.0).min(BOUND_PUSH)),
            None => (MU_INIT, BOUND_PUSH),
        };
        // Bound multipliers: 1 on a cold start (IPOPT), μ/gap on a warm one.
        let z_init = |gap: f64| {
            if !gap.is_finite() {
                0.0
            } else if warm.is_some() {
                (mu_init / gap).min(1e6)
            } else {
                1.0
            }
        };
        for i in 0..nw {
            let v = if ws.w[i].is_finite() { ws.w[i] } else { 0.0 };
            ws.w[i] = push_inside_by(v, ws.wl[i], ws.wu[i], push);
            ws.zl[i] = z_init(ws.w[i] - ws.wl[i]);
            ws.zu[i] = z_init(ws.wu[i] - ws.w[i]);
        }
        evaluate(problem, &ws.w, &ws.x0, &mut ws.evals, &mut ws.term);
        ws.evals_partial = false;
        for k in 0..=n {
            for j in ws.goff[k]..ws.goff[k + 1] {
                let g = constraint_value(&ws.evals, &ws.term, &ws.goff, k, j);
                let g = if g.is_finite() { g } else { 0.0 };
                ws.s[j] = push_inside_by(g, ws.gl[j], ws.gu[j], push);
                ws.vl[j] = z_init(ws.s[j] - ws.gl[j]);
                ws.vu[j] = z_init(ws.gu[j] - ws.s[j]);
            }
        }
        ws.y.fill(0.0);
        ws.barrier_cache = None;
        ws.theta_cache = None;
        for l in ws.lam.iter_mut() {
            *l = VecX::zeros();
        }

        ws.inverse_gaps();
        let largest = if warm.is_some() {
            f64::INFINITY
        } else {
            LSQ_INIT_MAX
        };
        ws.estimate_multipliers(problem, mu_init, largest);
        let mut mu = mu_init;
        let kappa_eps = if warm.is_some() {
            KAPPA_EPS_WARM
        } else {
            KAPPA_EPS
        };
        let mut filter: Vec<(f64, f64)> = Vec::with_capacity(64);
        let mut filter_mu = mu;
        let theta_init = ws.theta_current();
        let mut delta_last = 0.0_f64;
        // The least δ the next factorisation starts from (after a short step), 0 for none.
        let mut delta_floor = 0.0_f64;
        let mut iterations = 0;
        let mut status = None;
        let mut best = Best::default();
        let mut failed_searches = 0;
        let trace = std::env::var_os("WHEELOPT_TRACE").is_some();
        // Checked between the stages of an iteration as well as before it (after the Newton
        // matrices are built, before each factorisation, after the last, before a second-order
        // correction and before each trial point): an iteration of a long horizon takes
        // milliseconds, and one begun just before the deadline is abandoned at its next stage
        // rather than finished past it (the point stays that of the last accepted step).
        let past_deadline = || start.elapsed() >= time_limit || settings.cancelled();

        loop {
            // Residuals at the current point.
            let metrics = ws.residuals(mu);
            let feas_ok = metrics.primal <= tol;
            best.offer(&metrics, ws);
            if !metrics.all_finite() {
                status = Some(Status::NumericalError);
                break;
            }
            if metrics.error() <= tol
                && feas_ok
                && (metrics.primal <= RESIMULATION_FREE * tol
                    || ws.resimulated_violation(problem) <= tol)
            {
                status = Some(Status::Optimal);
                break;
            }
            if iterations >= settings.max_iterations {
                break;
            }
            // Stop at the limit, or earlier when the next iteration, at the average pace so far,
            // would end past it: the answer then comes within the limit rather than one
            // iteration after it.
            let cancelled = settings.cancelled();
            let elapsed = start.elapsed();
            let pace = if iterations > 0 {
                elapsed / iterations as u32
            } else {
                Duration::ZERO
            };
            if cancelled || elapsed + pace >= time_limit {
                status = Some(Status::TimeLimit);
                break;
            }
            // Barrier update (possibly several times).
            let mu_min = tol / 10.0;
            let mut at_mu = metrics;
            let mu_before = mu;
            while mu > mu_min && at_mu.error() <= kappa_eps * mu {
                let next = mu_min.max((KAPPA_MU * mu).min(mu.powf(THETA_MU)));
                if next >= mu {
                    break;
                }
                mu = next;
                at_mu.compl = ws.complementarity(mu);
            }
            if mu == mu_min && mu < mu_before {
                // The last barrier decrease: see `rebalanced`.
                ws.rebalance_pairs(mu);
            }

            // Newton system.
            ws.hessians(problem);
            ws.fill_rhs();
            ws.build_kkt(mu);
            if past_deadline() {
                status = Some(Status::TimeLimit);
                break;
            }
            let mut delta = 0.0;
            // After a regularised step the next Hessian is usually indefinite too: start from the
            // last δ/3 instead of paying for a failed factorisation at δ = 0.
            let try_zero = delta_last <= DELTA_SKIP_ZERO && delta_floor == 0.0;
            let mut factored =
                try_zero && ws.riccati.factor(&ws.kkt, &ws.H_N, 0.0, &UNIFORM).is_ok();
            if !factored {
                let after_short_step = delta_floor > 0.0;
                delta = if after_short_step {
                    (delta_last / 3.0).max(delta_floor)
                } else if delta_last == 0.0 {
                    1e-4
                } else {
                    (delta_last / 3.0).max(1e-20)
                };
                // The floor counts as a regularised step for the growth.
                let growth = if delta_last == 0.0 && !after_short_step {
                    DELTA_GROWTH_FIRST
                } else {
                    DELTA_GROWTH
                };
                delta_floor = 0.0;
                loop {
                    if past_deadline() {
                        break;
                    }
                    if ws
                        .riccati
                        .factor(&ws.kkt, &ws.H_N, delta, &ws.reg_weights)
                        .is_ok()
                    {
                        factored = true;
                        break;
                    }
                    delta *= growth;
                    if delta > 1e40 {
                        break;
                    }
                }
                delta_last = delta;
            }
            if past_deadline() {
                status = Some(Status::TimeLimit);
                break;
            }
            if !factored {
                status = Some(Status::NumericalError);
                break;
            }
            ws.riccati
                .solve(&ws.kkt, &ws.q_N, &mut ws.dx, &mut ws.du, &mut ws.lam_qp);
            ws.expand_step(mu);

            // Step sizes.
            let tau = (1.0 - mu).max(0.99);
            let alpha_p = ws.max_primal_step(tau);

            // Filter line search (IPOPT's, without its restoration phase).
            let theta = ws.theta_current();
            let (phi, dphi) = ws.barrier_merit(mu);
            if mu != filter_mu {
                filter.clear();
                filter_mu = mu;
            }
            let theta_max = 1e4 * theta_init.max(1.0);
            let theta_min = 1e-4 * theta_init.max(1.0);
            let switching = |alpha: f64| {
                dphi < 0.0 && alpha * (-dphi).powf(S_PHI) > DELTA_SW * theta.powf(S_THETA)
            };
            let acceptable =
                |filter: &[(f64, f64)], alpha: f64, th: f64, ph: f64| -> Option<bool> {
                    if !(th.is_finite() && ph.is_finite()) || th > theta_max {
                        return None;
                    }
                    if filter.iter().any(|&(ft, fp)| th >= ft && ph >= fp) {
                        return None;
                    }
                    if switching(alpha) && theta <= theta_min {
                        (ph <= phi + ETA * alpha * dphi).then_some(true)
                    } else {
                        (th <= (1.0 - GAMMA_THETA) * theta || ph <= phi - GAMMA_PHI * theta)
                            .then_some(false)
                    }
                };
            let mut alpha = alpha_p;
            let mut accepted = None;
            let mut first = true;
            let mut best_theta = (f64::INFINITY, alpha_p);
            let mut out_of_time = false;
            while alpha >= ALPHA_MIN {
                if past_deadline() {
                    // The deadline passed during the step's computation or the search: stop at
                    // the current point.
                    out_of_time = true;
                    break;
                }
                ws.trial(problem, alpha);
                let (th, ph) = ws.trial_measures(mu);
                if th < best_theta.0 {
                    best_theta = (th, alpha);
                }
                if let Some(f_type) = acceptable(&filter, alpha, th, ph) {
                    accepted = Some(f_type);
                    break;
                }
                if first && th >= theta && th.is_finite() && !past_deadline() {
                    // Second-order correction of the constraint residuals, same factorisation.
                    ws.save_step();
                    ws.soc_rhs(alpha);
                    ws.build_rhs(mu);
                    ws.riccati
                        .solve(&ws.kkt, &ws.q_N, &mut ws.dx, &mut ws.du, &mut ws.lam_qp);
                    ws.expand_step(mu);
                    let a_soc = ws.max_primal_step(tau);
                    ws.trial(problem, a_soc);
                    let (th_s, ph_s) = ws.trial_measures(mu);
                    if let Some(f_type) = acceptable(&filter, alpha, th_s, ph_s) {
                        accepted = Some(f_type);
                        alpha = a_soc;
                        break;
                    }
                    // Back to the plain Newton step (the same numbers as solving for it again).
                    ws.restore_step();
                }
                first = false;
                alpha *= 0.5;
            }
            if out_of_time {
                status = Some(Status::TimeLimit);
                break;
            }
            let alpha_d = ws.max_dual_step(tau);
            match accepted {
                Some(f_type) => {
                    failed_searches = 0;
                    if !f_type {
                        filter.push(((1.0 - GAMMA_THETA) * theta, phi - GAMMA_PHI * theta));
                    }
                }
                None => {
                    // No acceptable step: forget the filter and take the step that reduced the
                    // infeasibility most; repeated failure ends the solve.
                    failed_searches += 1;
                    filter.clear();
                    alpha = best_theta.1;
                    ws.trial(problem, alpha);
                    if failed_searches >= 10 {
                        ws.accept(alpha, alpha_d, mu);
                        ws.complete_derivatives(problem);
                        iterations += 1;
                        let metrics = ws.residuals(0.0);
                        best.offer(&metrics, ws);
                        status = Some(if metrics.primal > tol.sqrt() {
                            Status::Infeasible
                        } else {
                            Status::NumericalError
                        });
                        break;
                    }
                }
            }
            ws.accept(alpha, alpha_d, mu);
            ws.complete_derivatives(problem);
            iterations += 1;
            if alpha < alpha_p * 0.5_f64.powi(SHORT_STEP_CUTS) {
                delta_floor = (SHORT_STEP_DELTA_GROWTH * delta).max(SHORT_STEP_DELTA_MIN);
            }
            if trace {
                eprintln!(
                    "{iterations:4} mu={mu:.2e} err={:.2e} dual={:.2e} prim={:.2e} compl={:.2e} theta={theta:.2e} a={alpha:.2e} ap={alpha_p:.2e} ad={alpha_d:.2e} delta={delta:.1e} filt={} f={:.6}",
                    metrics.error(),
                    metrics.dual,
                    metrics.primal,
                    metrics.compl,
                    filter.len(),
                    metrics.objective
                );
            }
        }

        // Best iterate: the last one when optimal, otherwise the best seen.
        let limit_status = status.unwrap_or(Status::IterationLimit);
        let final_metrics = ws.residuals(0.0);
        let (status, metrics) = if limit_status == Status::Optimal {
            (Status::Optimal, final_metrics)
        } else {
            let metrics = if best.metrics.is_some_and(|b| b.better_than(&final_metrics)) {
                ws.w.copy_from_slice(&ws.best_w);
                ws.s.copy_from_slice(&ws.best_s);
                ws.lam.copy_from_slice(&ws.best_lam);
                evaluate(problem, &ws.w, &ws.x0, &mut ws.evals, &mut ws.term);
                ws.evals_partial = false;
                ws.barrier_cache = None;
                ws.theta_cache = None;
                ws.residuals(0.0)
            } else {
                final_metrics
            };
            let st = match limit_status {
                Status::IterationLimit | Status::TimeLimit if metrics.primal <= tol => {
                    Status::Feasible
                }
                other => other,
            };
            (st, metrics)
        };
        Solution {
            status,
            iterations,
            x: (0..=n).map(|k| state(&ws.w, &ws.x0, k)).collect(),
            u: (0..n).map(|k| control(&ws.w, k)).collect(),
            lambda: ws.lam.clone(),
            objective: ws.evals.iter().map(|e| e.cost).sum(),
            constraint_violation: metrics.primal,
            kkt_residual: metrics.dual.max(metrics.compl),
            solve_time: start.elapsed(),
        }
    }
}

/// Residual norms at one point.
#[derive(Debug, Clone, Copy)]
struct Metrics {
    dual: f64,
    primal: f64,
    compl: f64,
    sd: f64,
    sc: f64,
    objective: f64,
}

impl Metrics {
    fn error(&self) -> f64 {
        (self.dual / self.sd)
            .max(self.primal)
            .max(self.compl / self.sc)
    }

    fn all_finite(&self) -> bool {
        self.dual.is_finite()
            && self.primal.is_finite()
            && self.compl.is_finite()
            && self.objective.is_finite()
    }

    /// Lexicographic: feasible before infeasible, then lower objective, else lower violation.
    fn better_than(&self, other: &Metrics) -> bool {
        let tol = 1e-8;
        match (self.primal <= tol, other.primal <= tol) {
            (true, false) => true,
            (false, true) => false,
            (true, true) => self.objective < other.objective,
            (false, false) => self.primal < other.primal,
        }
    }
}

#[derive(Default)]
struct Best {
    metrics: Option<Metrics>,
}

impl Best {
    fn offer(&mut self, m: &Metrics, ws: &mut Workspace) {
        if !m.all_finite() {
            return;
        }
        if self.metrics.as_ref().is_none_or(|b| m.better_than(b)) {
            self.metrics = Some(*m);
            ws.best_w.copy_from_slice(&ws.w);
            ws.best_s.copy_from_slice(&ws.s);
            ws.best_lam.copy_from_slice(&ws.lam);
        }
    }
}

fn evaluate<P: Ocp>(
    problem: &P,
    w: &[f64],
    x0: &VecX,
    evals: &mut [StageEval],
    term: &mut TerminalEval,
) {
    let n = evals.len();
    for (k, e) in evals.iter_mut().enumerate() {
        problem.eval_stage(k, &state(w, x0, k), &control(w, k), e);
    }
    problem.eval_terminal(&state(w, x0, n), term);
}

fn constraint_value(
    evals: &[StageEval],
    term: &TerminalEval,
    goff: &[usize],
    k: usize,
    j: usize,
) -> f64 {
    let n = evals.len();
    let i = j - goff[k];
    if k == n { term.g[i] } else { evals[k].g[i] }
}

impl Workspace {
    /// Heap bytes this workspace holds (its buffers' capacities), for the pool's budget.
    fn footprint(&self) -> usize {
        fn b<T>(v: &Vec<T>) -> usize {
            v.capacity() * std::mem::size_of::<T>()
        }
        let f64s = [
            &self.w,
            &self.wl,
            &self.wu,
            &self.bgrad_w,
            &self.iwl,
            &self.iwu,
            &self.isl,
            &self.isu,
            &self.zl,
            &self.zu,
            &self.dw,
            &self.dzl,
            &self.dzu,
            &self.w_trial,
            &self.sigma_w,
            &self.rw,
            &self.s,
            &self.gl,
            &self.gu,
            &self.y,
            &self.vl,
            &self.vu,
            &self.ds,
            &self.dy,
            &self.dvl,
            &self.dvu,
            &self.s_trial,
            &self.sigma_s,
            &self.t,
            &self.rg,
            &self.best_s,
            &self.best_w,
            &self.saved.dw,
            &self.saved.ds,
            &self.saved.dy,
            &self.saved.dzl,
            &self.saved.dzu,
            &self.saved.dvl,
            &self.saved.dvu,
            &self.saved.rg,
        ];
        let states = [
            &self.defect,
            &self.lam,
            &self.lam_qp,
            &self.best_lam,
            &self.dx,
            &self.saved.lam_qp,
            &self.saved.dx,
            &self.saved.defect,
        ];
        let rows: usize = self
            .evals
            .iter()
            .chain(&self.evals_trial)
            .map(|e| b(&e.g) + b(&e.jg))
            .sum();
        f64s.iter().map(|v| b(v)).sum::<usize>()
            + states.iter().map(|v| b(v)).sum::<usize>()
            + b(&self.bounded)
            + b(&self.goff)
            + b(&self.du)
            + b(&self.saved.du)
            + b(&self.evals)
            + b(&self.evals_trial)
            + rows
            + b(&self.kkt)
            + self.riccati.footprint()
    }

    /// Sizes and fills the workspace for `problem` exactly as a new allocation would hold it
    /// (bounds, layout and zeros), keeping the buffers it has.
    fn prepare<P: Ocp>(&mut self, problem: &P) {
        let n = problem.horizon();
        let nw = n * NS;
        self.n = n;
        self.x0 = problem.initial_state();
        self.goff.clear();
        let mut m = 0;
        for k in 0..n {
            self.goff.push(m);
            m += problem.stage_constraint_count(k);
        }
        self.goff.push(m);
        let mt = problem.terminal_constraint_count();
        m += mt;
        self.goff.push(m);
        refill(&mut self.gl, m, 0.0);
        refill(&mut self.gu, m, 0.0);
        for k in 0..=n {
            let (a, b) = (self.goff[k], self.goff[k + 1]);
            problem.constraint_bounds(k, &mut self.gl[a..b], &mut self.gu[a..b]);
        }
        refill(&mut self.wl, nw, f64::NEG_INFINITY);
        refill(&mut self.wu, nw, f64::INFINITY);
        for k in 0..n {
            let (lo, hi) = problem.control_bounds(k);
            self.wl[ui(k)..ui(k) + NU].copy_from_slice(lo.as_slice());
            self.wu[ui(k)..ui(k) + NU].copy_from_slice(hi.as_slice());
            let (lo, hi) = problem.state_bounds(k + 1);
            self.wl[xi(k + 1)..xi(k + 1) + NX].copy_from_slice(lo.as_slice());
            self.wu[xi(k + 1)..xi(k + 1) + NX].copy_from_slice(hi.as_slice());
        }
        self.bounded.clear();
        let (wl, wu) = (&self.wl, &self.wu);
        self.bounded
            .extend((0..nw).filter(|&i| wl[i].is_finite() || wu[i].is_finite()));
        for evals in [&mut self.evals, &mut self.evals_trial] {
            evals.truncate(n);
            evals.resize_with(n, || StageEval::new(0));
            for (k, e) in evals.iter_mut().enumerate() {
                e.reset(problem.stage_constraint_count(k));
            }
        }
        self.term.reset(mt);
        self.term_trial.reset(mt);
        self.trial_partial = false;
        self.evals_partial = false;
        for v in [
            &mut self.w,
            &mut self.bgrad_w,
            &mut self.iwl,
            &mut self.iwu,
            &mut self.zl,
            &mut self.zu,
            &mut self.dw,
            &mut self.dzl,
            &mut self.dzu,
            &mut self.w_trial,
            &mut self.sigma_w,
            &mut self.rw,
            &mut self.best_w,
            &mut self.saved.dw,
            &mut self.saved.dzl,
            &mut self.saved.dzu,
        ] {
            refill(v, nw, 0.0);
        }
        for v in [
            &mut self.s,
            &mut self.y,
            &mut self.vl,
            &mut self.vu,
            &mut self.ds,
            &mut self.dy,
            &mut self.dvl,
            &mut self.dvu,
            &mut self.s_trial,
            &mut self.sigma_s,
            &mut self.t,
            &mut self.rg,
            &mut self.isl,
            &mut self.isu,
            &mut self.best_s,
            &mut self.saved.ds,
            &mut self.saved.dy,
            &mut self.saved.dvl,
            &mut self.saved.dvu,
            &mut self.saved.rg,
        ] {
            refill(v, m, 0.0);
        }
        for v in [
            &mut self.defect,
            &mut self.lam,
            &mut self.lam_qp,
            &mut self.best_lam,
            &mut self.saved.lam_qp,
            &mut self.saved.defect,
        ] {
            refill(v, n, VecX::zeros());
        }
        for v in [&mut self.dx, &mut self.saved.dx] {
            refill(v, n + 1, VecX::zeros());
        }
        for v in [&mut self.du, &mut self.saved.du] {
            refill(v, n, VecU::zeros());
        }
        self.barrier_cache = None;
        self.trial_barrier = None;
        self.theta_cache = None;
        self.trial_theta = None;
        self.hess_N = MatX::zeros();
        refill(&mut self.kkt, n, KktStage::zeros());
        self.H_N = MatX::zeros();
        self.q_N = VecX::zeros();
        self.riccati.reset(n);
        self.reg_weights = {
            let (wx, wu) = problem.regularization_weights();
            std::array::from_fn(|i| if i < NX { wx[i] } else { wu[i - NX] })
        };
    }

    wide_twin! {
        /// Dual infeasibility, constraint violation and complementarity at μ (unscaled ∞-norms) with
        /// IPOPT's scaling factors.
        fn residuals / residuals_avx2 / residuals_impl (&mut self, mu: f64) -> Metrics {
            let n = self.n;
            let nw = n * NS;
            let m = self.s.len();
            // Stage blocks [u_k, x_{k+1}] and slices of one length: the indexing is checked once
            // per stage or row.
            let (y, s) = (&self.y[..m], &self.s[..m]);
            // Each entry of rw is first written, not added to (no fill with zeros first): a
            // block's u part and x part by its own stage, then the x part gains the next stage's
            // (or the terminal constraints') terms.
            let rw = blocks_mut(&mut self.rw[..nw]);
            let w = blocks(&self.w[..nw]);
            let mut primal = 0.0_f64;
            for k in 0..n {
                let e = &self.evals[k];
                let lam = &self.lam[k];
                let off = self.goff[k];
                let mut gz = e.grad + e.jf.transpose() * lam;
                for (j, row) in e.jg.iter().enumerate() {
                    add_scaled(gz.as_mut_slice(), row.as_slice(), y[off + j]);
                    primal = up(primal, (e.g[j] - s[off + j]).abs());
                }
                for i in 0..NU {
                    rw[k][i] = gz[NX + i];
                }
                if k > 0 {
                    for i in 0..NX {
                        rw[k - 1][NU + i] += gz[i];
                    }
                }
                let (blk, wb) = (&mut rw[k], &w[k]);
                for i in 0..NX {
                    blk[NU + i] = -lam[i];
                    primal = up(primal, (e.f[i] - wb[NU + i]).abs());
                }
            }
            let off = self.goff[n];
            for (j, row) in self.term.jg.iter().enumerate() {
                for i in 0..NX {
                    rw[n - 1][NU + i] += row[i] * y[off + j];
                }
                primal = up(primal, (self.term.g[j] - s[off + j]).abs());
            }
            let mut dual = 0.0_f64;
            let mut compl = 0.0_f64;
            let mut sum_z = 0.0;
            let mut count_z = 0usize;
            let (zl, zu) = (&self.zl[..nw], &self.zu[..nw]);
            for ((r, l), u) in self.rw[..nw].iter().zip(zl).zip(zu) {
                dual = up(dual, (r - l + u).abs());
            }
            let (w, wl, wu) = (&self.w[..nw], &self.wl[..nw], &self.wu[..nw]);
            for &i in &self.bounded {
                if wl[i].is_finite() {
                    compl = up(compl, ((w[i] - wl[i]) * zl[i] - mu).abs());
                    sum_z += zl[i];
                    count_z += 1;
                }
                if wu[i].is_finite() {
                    compl = up(compl, ((wu[i] - w[i]) * zu[i] - mu).abs());
                    sum_z += zu[i];
                    count_z += 1;
                }
            }
            let mut sum_y = 0.0;
            let (gl, gu, vl, vu) = (&self.gl[..m], &self.gu[..m], &self.vl[..m], &self.vu[..m]);
            for j in 0..m {
                dual = up(dual, (-y[j] - vl[j] + vu[j]).abs());
                sum_y += y[j].abs();
                if gl[j].is_finite() {
                    compl = up(compl, ((s[j] - gl[j]) * vl[j] - mu).abs());
                    sum_z += vl[j];
                    count_z += 1;
                }
                if gu[j].is_finite() {
                    compl = up(compl, ((gu[j] - s[j]) * vu[j] - mu).abs());
                    sum_z += vu[j];
                    count_z += 1;
                }
            }
            let sum_lam: f64 = self.lam.iter().map(|l| l.abs().sum()).sum();
            let n_mult = (n * NX + self.s.len() + count_z).max(1) as f64;
            let sd = (S_MAX.max((sum_lam + sum_y + sum_z) / n_mult)) / S_MAX;
            let sc = (S_MAX.max(sum_z / (count_z.max(1) as f64))) / S_MAX;
            Metrics {
                dual,
                primal,
                compl,
                sd,
                sc,
                objective: self.evals.iter().map(|e| e.cost).sum(),
            }
        }
    }

    /// The largest violation of any bound or constraint by the states re-simulated from x_0 with
    /// the iterate's controls (x_{k+1} = f_k(x_k, u_k)), as a plan reports it. The line search's
    /// trial evaluations serve as scratch.
    fn resimulated_violation<P: Ocp>(&mut self, problem: &P) -> f64 {
        let n = self.n;
        let mut x = self.x0;
        let mut worst = 0.0_f64;
        let over = |v: f64, lo: f64, hi: f64| up(up(lo - v, v - hi), 0.0);
        for k in 0..n {
            if k > 0 {
                for (i, v) in x.iter().enumerate() {
                    let j = xi(k) + i;
                    worst = up(worst, over(*v, self.wl[j], self.wu[j]));
                }
            }
            let e = &mut self.evals_trial[k];
            problem.eval_stage_values(k, &x, &control(&self.w, k), e);
            for (j, g) in (self.goff[k]..self.goff[k + 1]).zip(&e.g) {
                worst = up(worst, over(*g, self.gl[j], self.gu[j]));
            }
            x = e.f;
        }
        for (i, v) in x.iter().enumerate() {
            let j = xi(n) + i;
            worst = up(worst, over(*v, self.wl[j], self.wu[j]));
        }
        problem.eval_terminal(&x, &mut self.term_trial);
        for (j, g) in (self.goff[n]..self.goff[n + 1]).zip(&self.term_trial.g) {
            worst = up(worst, over(*g, self.gl[j], self.gu[j]));
        }
        self.trial_barrier = None;
        self.trial_theta = None;
        if x.iter().all(|v| v.is_finite()) {
            worst
        } else {
            f64::INFINITY
        }
    }

    /// [`rebalanced`] applied to every variable and slack bounded on both sides.
    fn rebalance_pairs(&mut self, mu: f64) {
        for &i in &self.bounded {
            let gaps = (self.w[i] - self.wl[i], self.wu[i] - self.w[i]);
            (self.zl[i], self.zu[i]) = rebalanced(gaps, (self.zl[i], self.zu[i]), mu);
        }
        for j in 0..self.s.len() {
            let gaps = (self.s[j] - self.gl[j], self.gu[j] - self.s[j]);
            (self.vl[j], self.vu[j]) = rebalanced(gaps, (self.vl[j], self.vu[j]), mu);
        }
    }

    /// Complementarity error ‖(w − w_L) z_L − μ, …‖∞ at another μ (the other residuals do not
    /// depend on μ).
    fn complementarity(&self, mu: f64) -> f64 {
        let mut compl = 0.0_f64;
        let mut side = |gap: f64, z: f64| {
            if gap.is_finite() {
                compl = up(compl, (gap * z - mu).abs());
            }
        };
        for &i in &self.bounded {
            side(self.w[i] - self.wl[i], self.zl[i]);
            side(self.wu[i] - self.w[i], self.zu[i]);
        }
        for j in 0..self.s.len() {
            side(self.s[j] - self.gl[j], self.vl[j]);
            side(self.gu[j] - self.s[j], self.vu[j]);
        }
        compl
    }

    /// The Lagrangian's stage Hessians at the current point, written into the Newton system's
    /// stage matrices (which [`Workspace::build_matrices`] completes).
    fn hessians<P: Ocp>(&mut self, problem: &P) {
        let n = self.n;
        for k in 0..n {
            let (a, b) = (self.goff[k], self.goff[k + 1]);
            problem.stage_hessian(
                k,
                &state(&self.w, &self.x0, k),
                &control(&self.w, k),
                &self.evals[k],
                1.0,
                &self.lam[k],
                &self.y[a..b],
                &mut self.kkt[k].H,
            );
        }
        let (a, b) = (self.goff[n], self.goff[n + 1]);
        problem.terminal_hessian(
            &state(&self.w, &self.x0, n),
            &self.y[a..b],
            &mut self.hess_N,
        );
    }

    /// The Newton system at the current point: matrices and right-hand sides.
    fn build_kkt(&mut self, mu: f64) {
        self.build_matrices();
        self.build_rhs(mu);
    }

    wide_twin! {
        /// The Newton system's matrices: barrier and constraint terms condensed into the stage
        /// Hessians from [`Workspace::hessians`] (Σ_w on the diagonal, Jgᵀ Σ_s Jg), and the dynamics
        /// Jacobians. Call after [`Workspace::hessians`], once per Hessian. A second-order
        /// correction keeps them and changes only the right-hand sides ([`Workspace::build_rhs`]).
        fn build_matrices / build_matrices_avx2 / build_matrices_impl (&mut self) {
            let n = self.n;
            let nw = self.w.len();
            let (zl, zu) = (&self.zl[..nw], &self.zu[..nw]);
            let (iwl, iwu) = (&self.iwl[..nw], &self.iwu[..nw]);
            let sigma_w = &mut self.sigma_w[..nw];
            for &i in &self.bounded {
                sigma_w[i] = zl[i].mul_add(iwl[i], zu[i] * iwu[i]);
            }
            let m = self.s.len();
            let (vl, vu, isl, isu) = (&self.vl[..m], &self.vu[..m], &self.isl[..m], &self.isu[..m]);
            let sigma_s = &mut self.sigma_s[..m];
            for j in 0..m {
                sigma_s[j] = vl[j].mul_add(isl[j], vu[j] * isu[j]);
            }
            let sw = blocks(&self.sigma_w);
            for k in 0..n {
                let e = &self.evals[k];
                let st = &mut self.kkt[k];
                let off = self.goff[k];
                for (j, row) in e.jg.iter().enumerate() {
                    add_outer(&mut st.H, row.as_slice(), self.sigma_s[off + j]);
                }
                for (i, v) in sw[k][..NU].iter().enumerate() {
                    st.H[(NX + i, NX + i)] += v;
                }
                if k > 0 {
                    for i in 0..NX {
                        st.H[(i, i)] += sw[k - 1][NU + i];
                    }
                }
                st.set_jacobian(&e.jf);
            }
            self.H_N = self.hess_N;
            let off = self.goff[n];
            for (j, row) in self.term.jg.iter().enumerate() {
                add_outer(&mut self.H_N, row.as_slice(), self.sigma_s[off + j]);
            }
            for i in 0..NX {
                self.H_N[(i, i)] += sw[n - 1][NU + i];
            }
        }
    }

    wide_twin! {
        /// The Newton system's right-hand sides from the residuals `defect` and `rg`
        /// ([`Workspace::fill_rhs`] or [`Workspace::soc_rhs`]); Σ_s from [`Workspace::build_matrices`].
        fn build_rhs / build_rhs_avx2 / build_rhs_impl (&mut self, mu: f64) {
            let n = self.n;
            let nw = self.w.len();
            let (iwl, iwu) = (&self.iwl[..nw], &self.iwu[..nw]);
            let bgrad_w = &mut self.bgrad_w[..nw];
            for &i in &self.bounded {
                bgrad_w[i] = mu * (iwu[i] - iwl[i]);
            }
            let m = self.s.len();
            let (sigma_s, rg) = (&self.sigma_s[..m], &self.rg[..m]);
            let (isl, isu) = (&self.isl[..m], &self.isu[..m]);
            let t = &mut self.t[..m];
            for j in 0..m {
                let bg = mu * (isu[j] - isl[j]);
                t[j] = sigma_s[j].mul_add(rg[j], bg);
            }
            let bw = blocks(&self.bgrad_w);
            for k in 0..n {
                let e = &self.evals[k];
                let st = &mut self.kkt[k];
                st.q = e.grad;
                let off = self.goff[k];
                for (j, row) in e.jg.iter().enumerate() {
                    add_scaled(st.q.as_mut_slice(), row.as_slice(), self.t[off + j]);
                }
                for (q, v) in st.q.as_mut_slice()[NX..NX + NU].iter_mut().zip(&bw[k][..NU]) {
                    *q += v;
                }
                if k > 0 {
                    for i in 0..NX {
                        st.q[i] += bw[k - 1][NU + i];
                    }
                }
                st.c = self.defect[k];
            }
            self.q_N = VecX::zeros();
            let off = self.goff[n];
            for (j, row) in self.term.jg.iter().enumerate() {
                add_scaled(self.q_N.as_mut_slice(), row.as_slice(), self.t[off + j]);
            }
            for i in 0..NX {
                self.q_N[i] += bw[n - 1][NU + i];
            }
        }
    }

    /// Least-squares estimates of the dynamics and constraint multipliers at the starting point:
    /// the Newton system with a large δ on the Hessian (weighted as in inertia correction: the
    /// paper's cases' default multi-start then takes 2114 iterations instead of 2363 with δI)
    /// gives a negligible primal step and
    /// multipliers λ that minimise ‖∇f + Jᵀλ‖ (Δw = −(∇f + Jᵀλ)/δ with J Δw ≈ 0). Starting
    /// from λ = 0 instead, the first step of a warm start would be driven by a large dual
    /// infeasibility and leave the solution. A cold start keeps the estimate only while it is
    /// moderate ([`LSQ_INIT_MAX`]). Leaves the multipliers as they were when the system cannot
    /// be factored, or its solution is not finite or has a multiplier above `largest` in
    /// magnitude.
    fn estimate_multipliers<P: Ocp>(&mut self, problem: &P, mu: f64, largest: f64) {
        self.hessians(problem);
        self.fill_rhs();
        self.build_kkt(mu);
        if self
            .riccati
            .factor(&self.kkt, &self.H_N, LSQ_DELTA, &self.reg_weights)
            .is_err()
        {
            return;
        }
        self.riccati.solve(
            &self.kkt,
            &self.q_N,
            &mut self.dx,
            &mut self.du,
            &mut self.lam_qp,
        );
        self.expand_step(mu);
        let finite = self.lam_qp.iter().all(|l| l.iter().all(|v| v.is_finite()))
            && self.dy.iter().all(|v| v.is_finite());
        let peak = self.lam_qp.iter().map(|l| l.amax()).fold(0.0, f64::max);
        let peak = (self.y.iter().zip(&self.dy)).fold(peak, |m, (y, dy)| m.max((y + dy).abs()));
        if finite && peak <= largest {
            self.lam.copy_from_slice(&self.lam_qp);
            for (y, dy) in self.y.iter_mut().zip(&self.dy) {
                *y += dy;
            }
        }
    }

    wide_twin! {
        /// Flattens the QP step and back-substitutes slacks and multipliers.
        fn expand_step / expand_step_avx2 / expand_step_impl (&mut self, mu: f64) {
            let n = self.n;
            for ((dw, du), dx) in self
                .dw
                .chunks_exact_mut(NS)
                .zip(&self.du)
                .zip(&self.dx[1..])
            {
                dw[..NU].copy_from_slice(du.as_slice());
                dw[NU..].copy_from_slice(dx.as_slice());
            }
            // The constraint rows' linearised change J Δz, stage by stage, into ds.
            for k in 0..=n {
                let (a, b) = (self.goff[k], self.goff[k + 1]);
                if a == b {
                    continue;
                }
                let mut dz = VecZ::zeros();
                dz.fixed_rows_mut::<NX>(0).copy_from(&self.dx[k]);
                if k < n {
                    dz.fixed_rows_mut::<NU>(NX).copy_from(&self.du[k]);
                }
                for (i, ds) in self.ds[a..b].iter_mut().enumerate() {
                    *ds = if k == n {
                        self.term.jg[i].dot(&self.dx[n])
                    } else {
                        self.evals[k].jg[i].dot(&dz)
                    };
                }
            }
            // Slacks and their multipliers, row by row (the slices have one length, so the
            // indexing below is checked once).
            let m = self.ds.len();
            let (rg, y, gl, gu) = (&self.rg[..m], &self.y[..m], &self.gl[..m], &self.gu[..m]);
            let (vl, vu, isl, isu) = (&self.vl[..m], &self.vu[..m], &self.isl[..m], &self.isu[..m]);
            let sigma_s = &self.sigma_s[..m];
            let (ds_all, dvl_all) = (&mut self.ds[..m], &mut self.dvl[..m]);
            let (dvu_all, dy_all) = (&mut self.dvu[..m], &mut self.dy[..m]);
            for j in 0..m {
                let ds = ds_all[j] + rg[j];
                ds_all[j] = ds;
                let (il, iu) = (isl[j], isu[j]);
                let mut rs = -y[j];
                dvl_all[j] = 0.0;
                dvu_all[j] = 0.0;
                if gl[j].is_finite() {
                    rs -= mu * il;
                    dvl_all[j] = (-vl[j] * il).mul_add(ds, mu.mul_add(il, -vl[j]));
                }
                if gu[j].is_finite() {
                    rs += mu * iu;
                    dvu_all[j] = (vu[j] * iu).mul_add(ds, mu.mul_add(iu, -vu[j]));
                }
                dy_all[j] = sigma_s[j].mul_add(ds, rs);
            }
            let nw = self.dw.len();
            let (dw, wl, wu) = (&self.dw[..nw], &self.wl[..nw], &self.wu[..nw]);
            let (zl, zu) = (&self.zl[..nw], &self.zu[..nw]);
            let (iwl, iwu) = (&self.iwl[..nw], &self.iwu[..nw]);
            let (dzl, dzu) = (&mut self.dzl[..nw], &mut self.dzu[..nw]);
            for &i in &self.bounded {
                let d = dw[i];
                dzl[i] = 0.0;
                dzu[i] = 0.0;
                if wl[i].is_finite() {
                    let ig = iwl[i];
                    dzl[i] = (-zl[i] * ig).mul_add(d, mu.mul_add(ig, -zl[i]));
                }
                if wu[i].is_finite() {
                    let ig = iwu[i];
                    dzu[i] = (zu[i] * ig).mul_add(d, mu.mul_add(ig, -zu[i]));
                }
            }
        }
    }

    fn max_primal_step(&self, tau: f64) -> f64 {
        let mut a = 1.0_f64;
        let nw = self.w.len();
        let (w, wl, wu, dw) = (
            &self.w[..nw],
            &self.wl[..nw],
            &self.wu[..nw],
            &self.dw[..nw],
        );
        for &i in &self.bounded {
            let d = dw[i];
            if d < 0.0 && wl[i].is_finite() {
                a = down(a, -tau * (w[i] - wl[i]) / d);
            }
            if d > 0.0 && wu[i].is_finite() {
                a = down(a, tau * (wu[i] - w[i]) / d);
            }
        }
        let m = self.s.len();
        let (sv, gl, gu, ds) = (&self.s[..m], &self.gl[..m], &self.gu[..m], &self.ds[..m]);
        for j in 0..m {
            let d = ds[j];
            if d < 0.0 && gl[j].is_finite() {
                a = down(a, -tau * (sv[j] - gl[j]) / d);
            }
            if d > 0.0 && gu[j].is_finite() {
                a = down(a, tau * (gu[j] - sv[j]) / d);
            }
        }
        a
    }

    fn max_dual_step(&self, tau: f64) -> f64 {
        let mut a = 1.0_f64;
        let mut limit = |v: f64, d: f64| {
            if d < 0.0 && v > 0.0 {
                a = down(a, -tau * v / d);
            }
        };
        let nw = self.w.len();
        let (zl, zu, dzl, dzu) = (
            &self.zl[..nw],
            &self.zu[..nw],
            &self.dzl[..nw],
            &self.dzu[..nw],
        );
        for &i in &self.bounded {
            limit(zl[i], dzl[i]);
            limit(zu[i], dzu[i]);
        }
        let m = self.s.len();
        let (vl, vu, dvl, dvu) = (&self.vl[..m], &self.vu[..m], &self.dvl[..m], &self.dvu[..m]);
        for j in 0..m {
            limit(vl[j], dvl[j]);
            limit(vu[j], dvu[j]);
        }
        a
    }

    /// ℓ1 norm of the constraint residuals at the current point (that of the accepted trial
    /// point when it was measured).
    fn theta_current(&mut self) -> f64 {
        *self
            .theta_cache
            .get_or_insert_with(|| theta(&self.w, &self.s, &self.evals, &self.term, &self.goff))
    }

    wide_twin! {
        /// Barrier merit φ_μ (without penalty) and its directional derivative along the step.
        fn barrier_merit / barrier_merit_avx2 / barrier_merit_impl (&mut self, mu: f64) -> (f64, f64) {
            let mut phi: f64 = self.evals.iter().map(|e| e.cost).sum();
            let mut dphi = 0.0;
            let dwb = blocks(&self.dw);
            for k in 0..self.n {
                let g = &self.evals[k].grad;
                for i in 0..NU {
                    dphi += g[NX + i] * dwb[k][i];
                }
                if k > 0 {
                    for i in 0..NX {
                        dphi += g[i] * dwb[k - 1][NU + i];
                    }
                }
            }
            let barrier = match self.barrier_cache {
                Some((m, b)) if m == mu => b,
                _ => {
                    barrier_value(
                        &self.w,
                        &self.wl,
                        &self.wu,
                        self.bounded.iter().copied(),
                        mu,
                    ) + barrier_value(&self.s, &self.gl, &self.gu, 0..self.s.len(), mu)
                }
            };
            self.barrier_cache = Some((mu, barrier));
            phi += barrier;
            let nw = self.w.len();
            let (iwl, iwu, dw) = (&self.iwl[..nw], &self.iwu[..nw], &self.dw[..nw]);
            for &i in &self.bounded {
                dphi = (mu * (iwu[i] - iwl[i])).mul_add(dw[i], dphi);
            }
            for ((iu, il), d) in self.isu.iter().zip(&self.isl).zip(&self.ds) {
                dphi = (mu * (iu - il)).mul_add(*d, dphi);
            }
            (phi, dphi)
        }
    }

    fn trial<P: Ocp>(&mut self, problem: &P, alpha: f64) {
        self.trial_barrier = None;
        self.trial_theta = None;
        for ((t, w), d) in self.w_trial.iter_mut().zip(&self.w).zip(&self.dw) {
            *t = w + alpha * d;
        }
        for ((t, s), d) in self.s_trial.iter_mut().zip(&self.s).zip(&self.ds) {
            *t = s + alpha * d;
        }
        // Values only: many trial points are rejected (a third on the paper's cases), and an
        // accepted one gets its derivatives in `complete_derivatives`.
        let mut partial = false;
        for (k, e) in self.evals_trial.iter_mut().enumerate() {
            let (x, u) = (state(&self.w_trial, &self.x0, k), control(&self.w_trial, k));
            partial |= !problem.eval_stage_values(k, &x, &u, e);
        }
        self.trial_partial = partial;
        problem.eval_terminal(
            &state(&self.w_trial, &self.x0, self.n),
            &mut self.term_trial,
        );
    }

    /// The first derivatives at the point `accept` moved to, where its trial evaluation left them
    /// out.
    fn complete_derivatives<P: Ocp>(&mut self, problem: &P) {
        if !std::mem::take(&mut self.evals_partial) {
            return;
        }
        for (k, e) in self.evals.iter_mut().enumerate() {
            let (x, u) = (state(&self.w, &self.x0, k), control(&self.w, k));
            problem.eval_stage_derivatives(k, &x, &u, e);
        }
    }

    wide_twin! {
        /// (θ, φ_μ) at the trial point; its barrier terms are kept for [`Workspace::accept`].
        fn trial_measures / trial_measures_avx2 / trial_measures_impl (&mut self, mu: f64) -> (f64, f64) {
            let f: f64 = self.evals_trial.iter().map(|e| e.cost).sum();
            let bounded = self.bounded.iter().copied();
            let barrier = barrier_value(&self.w_trial, &self.wl, &self.wu, bounded, mu)
                + barrier_value(&self.s_trial, &self.gl, &self.gu, 0..self.s.len(), mu);
            self.trial_barrier = Some((mu, barrier));
            let phi = f + barrier;
            let th = theta(
                &self.w_trial,
                &self.s_trial,
                &self.evals_trial,
                &self.term_trial,
                &self.goff,
            );
            self.trial_theta = Some(th);
            (th, phi)
        }
    }

    wide_twin! {
        /// Residual right-hand sides of the Newton system at the current point: dynamics defects and
        /// g − s.
        fn fill_rhs / fill_rhs_avx2 / fill_rhs_impl (&mut self) {
            let n = self.n;
            let w = blocks(&self.w);
            for ((d, e), wk) in self.defect[..n].iter_mut().zip(&self.evals[..n]).zip(w) {
                for i in 0..NX {
                    d[i] = e.f[i] - wk[NU + i];
                }
            }
            let m = self.s.len();
            let (rg, sv) = (&mut self.rg[..m], &self.s[..m]);
            for k in 0..=n {
                let (a, b) = (self.goff[k], self.goff[k + 1]);
                let g = if k == n { &self.term.g } else { &self.evals[k].g };
                for ((r, s), g) in rg[a..b].iter_mut().zip(&sv[a..b]).zip(g) {
                    *r = g - s;
                }
            }
        }
    }

    /// Keeps the Newton step and its residuals ([`Workspace::restore_step`] brings them back).
    fn save_step(&mut self) {
        let k = &mut self.saved;
        k.dw.copy_from_slice(&self.dw);
        k.ds.copy_from_slice(&self.ds);
        k.dy.copy_from_slice(&self.dy);
        k.dzl.copy_from_slice(&self.dzl);
        k.dzu.copy_from_slice(&self.dzu);
        k.dvl.copy_from_slice(&self.dvl);
        k.dvu.copy_from_slice(&self.dvu);
        k.lam_qp.copy_from_slice(&self.lam_qp);
        k.dx.copy_from_slice(&self.dx);
        k.du.copy_from_slice(&self.du);
        k.defect.copy_from_slice(&self.defect);
        k.rg.copy_from_slice(&self.rg);
    }

    /// Brings back what [`Workspace::save_step`] kept (the right-hand sides in the stage data
    /// stay those of the last solve; the next iteration rebuilds them).
    fn restore_step(&mut self) {
        let k = &self.saved;
        self.dw.copy_from_slice(&k.dw);
        self.ds.copy_from_slice(&k.ds);
        self.dy.copy_from_slice(&k.dy);
        self.dzl.copy_from_slice(&k.dzl);
        self.dzu.copy_from_slice(&k.dzu);
        self.dvl.copy_from_slice(&k.dvl);
        self.dvu.copy_from_slice(&k.dvu);
        self.lam_qp.copy_from_slice(&k.lam_qp);
        self.dx.copy_from_slice(&k.dx);
        self.du.copy_from_slice(&k.du);
        self.defect.copy_from_slice(&k.defect);
        self.rg.copy_from_slice(&k.rg);
    }

    /// Second-order correction right-hand sides α·r(current) + r(trial).
    fn soc_rhs(&mut self, alpha: f64) {
        let n = self.n;
        for k in 0..n {
            for i in 0..NX {
                let t = self.evals_trial[k].f[i] - self.w_trial[xi(k + 1) + i];
                self.defect[k][i] = alpha * self.defect[k][i] + t;
            }
        }
        for k in 0..=n {
            for j in self.goff[k]..self.goff[k + 1] {
                let t = constraint_value(&self.evals_trial, &self.term_trial, &self.goff, k, j)
                    - self.s_trial[j];
                self.rg[j] = alpha * self.rg[j] + t;
            }
        }
    }

    wide_twin! {
        /// Refreshes the reciprocal gaps (`iwl`, `iwu`, `isl`, `isu`) at the current point.
        fn inverse_gaps / inverse_gaps_avx2 / inverse_gaps_impl (&mut self) {
            let inv = |side: f64, gap: f64| if side.is_finite() { 1.0 / gap } else { 0.0 };
            let nw = self.w.len();
            let (w, wl, wu) = (&self.w[..nw], &self.wl[..nw], &self.wu[..nw]);
            let (iwl, iwu) = (&mut self.iwl[..nw], &mut self.iwu[..nw]);
            for &i in &self.bounded {
                iwl[i] = inv(wl[i], w[i] - wl[i]);
                iwu[i] = inv(wu[i], wu[i] - w[i]);
            }
            let m = self.s.len();
            let (sv, gl, gu) = (&self.s[..m], &self.gl[..m], &self.gu[..m]);
            let (isl, isu) = (&mut self.isl[..m], &mut self.isu[..m]);
            for j in 0..m {
                isl[j] = inv(gl[j], sv[j] - gl[j]);
                isu[j] = inv(gu[j], gu[j] - sv[j]);
            }
        }
    }

    wide_twin! {
        /// Moves to the trial point and updates the multipliers.
        fn accept / accept_avx2 / accept_impl (&mut self, alpha: f64, alpha_d: f64, mu: f64) {
            self.barrier_cache = self.trial_barrier.take();
            self.theta_cache = self.trial_theta.take();
            std::mem::swap(&mut self.w, &mut self.w_trial);
            std::mem::swap(&mut self.s, &mut self.s_trial);
            std::mem::swap(&mut self.evals, &mut self.evals_trial);
            std::mem::swap(&mut self.term, &mut self.term_trial);
            std::mem::swap(&mut self.evals_partial, &mut self.trial_partial);
            for k in 0..self.n {
                let step = (self.lam_qp[k] - self.lam[k]) * alpha;
                self.lam[k] += step;
            }
            for (y, dy) in self.y.iter_mut().zip(&self.dy) {
                *y += alpha * dy;
            }
            self.inverse_gaps_impl();
            // Multipliers within [μ/(κ_Σ,low·gap), κ_Σ·μ/gap], from the reciprocal gaps.
            let (mu_lo, mu_hi) = (mu / KAPPA_SIGMA_LOW, KAPPA_SIGMA * mu);
            let clamp = |z: f64, inv_gap: f64| down(mu_hi * inv_gap, up(mu_lo * inv_gap, z));
            let nw = self.w.len();
            let (wl, wu) = (&self.wl[..nw], &self.wu[..nw]);
            let (iwl, iwu) = (&self.iwl[..nw], &self.iwu[..nw]);
            let (dzl, dzu) = (&self.dzl[..nw], &self.dzu[..nw]);
            let (zl, zu) = (&mut self.zl[..nw], &mut self.zu[..nw]);
            for &i in &self.bounded {
                if wl[i].is_finite() {
                    zl[i] = clamp(alpha_d.mul_add(dzl[i], zl[i]), iwl[i]);
                }
                if wu[i].is_finite() {
                    zu[i] = clamp(alpha_d.mul_add(dzu[i], zu[i]), iwu[i]);
                }
            }
            let m = self.s.len();
            let (gl, gu, isl, isu) = (&self.gl[..m], &self.gu[..m], &self.isl[..m], &self.isu[..m]);
            let (dvl, dvu) = (&self.dvl[..m], &self.dvu[..m]);
            let (vl, vu) = (&mut self.vl[..m], &mut self.vu[..m]);
            for j in 0..m {
                if gl[j].is_finite() {
                    vl[j] = clamp(alpha_d.mul_add(dvl[j], vl[j]), isl[j]);
                }
                if gu[j].is_finite() {
                    vu[j] = clamp(alpha_d.mul_add(dvu[j], vu[j]), isu[j]);
                }
            }
        }
    }
}

/// The larger of `m` and `x`, `m` when `x` is NaN: `m.max(x)` for an `m` that is not NaN, as in
/// the running maxima here, which start at 0 or a finite bound. One `maxsd`, where `f64::max`
/// (which also passes over a NaN `m`) costs a compare and a blend more on the loop's chain of
/// dependent operations; the values are the same.
#[inline(always)]
fn up(m: f64, x: f64) -> f64 {
    if x > m { x } else { m }
}

/// The smaller of `m` and `x`, `m` when `x` is NaN ([`up`]'s mirror).
#[inline(always)]
fn down(m: f64, x: f64) -> f64 {
    if x < m { x } else { m }
}

/// H += (r rᵀ) σ for a symmetric square `h` of side `r.len()`, skipping the columns where `r` is
/// zero (the constraint rows are sparse). Within a column the update is dense: adding the exact
/// zeros costs fewer instructions than testing for them and changes no value (bar the sign of a
/// zero).
fn add_outer<const D: usize>(h: &mut SMatrix<f64, D, D>, r: &[f64], sigma: f64) {
    let r: &[f64; D] = r[..D].try_into().expect("row of length D");
    for (col, &ra) in h.as_mut_slice().chunks_exact_mut(D).zip(r) {
        if ra == 0.0 {
            continue;
        }
        let f = ra * sigma;
        for (c, &rb) in col.iter_mut().zip(r) {
            *c = rb.mul_add(f, *c);
        }
    }
}

/// y += r t (dense: the zeros of `r` add exact zeros).
fn add_scaled(y: &mut [f64], r: &[f64], t: f64) {
    for (yi, &ri) in y.iter_mut().zip(r) {
        *yi = ri.mul_add(t, *yi);
    }
}

/// −μ Σ ln(gap) over the components `idx` (the bounded variables, or every slack), computed as
/// −μ ln Π gap: the running product is folded into a logarithm only when it leaves
/// [1e-150, 1e150], and gaps outside [1e-100, 1e100] take their own, so it neither underflows nor
/// overflows, with a fraction of the logarithms. A gap that is not positive makes the value
/// non-finite (+∞ for 0, NaN below), as its own logarithm would.
fn barrier_value(
    v: &[f64],
    lo: &[f64],
    hi: &[f64],
    idx: impl IntoIterator<Item = usize>,
    mu: f64,
) -> f64 {
    #[inline(always)]
    fn take(gap: f64, prod: &mut f64, logs: &mut f64) -> Option<f64> {
        // The common case first: a gap of moderate size joins the product.
        if (1e-100..=1e100).contains(&gap) {
            *prod *= gap;
            if !(1e-150..=1e150).contains(prod) {
                *logs += prod.ln();
                *prod = 1.0;
            }
            return None;
        }
        match gap.partial_cmp(&0.0) {
            Some(std::cmp::Ordering::Greater) => {
                *logs += gap.ln();
                None
            }
            Some(std::cmp::Ordering::Equal) => Some(f64::INFINITY),
            _ => Some(f64::NAN),
        }
    }
    let (mut logs, mut prod) = (0.0, 1.0);
    let len = v.len();
    let (lo, hi) = (&lo[..len], &hi[..len]);
    for i in idx {
        if lo[i].is_finite()
            && let Some(bad) = take(v[i] - lo[i], &mut prod, &mut logs)
        {
            return bad;
        }
        if hi[i].is_finite()
            && let Some(bad) = take(hi[i] - v[i], &mut prod, &mut logs)
        {
            return bad;
        }
    }
    -mu * (logs + prod.ln())
}

fn theta(w: &[f64], s: &[f64], evals: &[StageEval], term: &TerminalEval, goff: &[usize]) -> f64 {
    let n = evals.len();
    let mut t = 0.0;
    let wb = blocks(w);
    for (k, e) in evals.iter().enumerate() {
        for i in 0..NX {
            t += (e.f[i] - wb[k][NU + i]).abs();
        }
        for (j, g) in e.g.iter().enumerate() {
            t += (g - s[goff[k] + j]).abs();
        }
    }
    for (j, g) in term.g.iter().enumerate() {
        t += (g - s[goff[n] + j]).abs();
    }
    t
}

const _: () = assert!(NZ == NX + NU);

#[cfg(test)]
mod tests {
    use super::{
        NX, Ocp, SMatrix, Solver, StageEval, TerminalEval, VecU, VecX, barrier_value, rebalanced,
    };
    use crate::problem::{Problem, ProblemSpec, example1};
    use crate::solver::Settings;

    /// The AVX2 builds of the iteration's loops give the portable builds' solve bit for bit.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn wide_solve_matches_the_portable_one() {
        if !crate::solver::wide::available() {
            return;
        }
        for (energy, time) in [(20.0, 20.0), (0.0, 20.0)] {
            let spec = ProblemSpec {
                energy_weight: energy,
                time_weight: time,
                ..example1()
            };
            let problem = Problem::new(spec).unwrap();
            let guess = crate::guess::default_guess(&problem);
            let run = |portable: bool| {
                crate::solver::wide::force_portable(portable);
                let mut solver = Solver::new(&problem, Settings::default()).unwrap();
                let sol = solver.solve(&guess);
                crate::solver::wide::force_portable(false);
                sol
            };
            let (wide, portable) = (run(false), run(true));
            assert_eq!(wide.status, crate::solver::Status::Optimal);
            assert_eq!(wide.iterations, portable.iterations);
            assert!(wide.iterations > 10, "{} iterations", wide.iterations);
            assert_eq!(wide.objective.to_bits(), portable.objective.to_bits());
            assert_eq!(wide.u, portable.u);
            assert_eq!(wide.x, portable.x);
            assert_eq!(wide.lambda, portable.lambda);
        }
    }

    /// A workspace reused from the thread's pool, after solves of other horizons and constraint
    /// counts, gives the same solve bit for bit as a new one.
    #[test]
    fn a_pooled_workspace_solves_like_a_new_one() {
        let example1 = example1();
        let longer = ProblemSpec {
            steps: 55,
            obstacles: vec![crate::problem::Obstacle {
                x: 0.0,
                y: 0.0,
                radius: 1.0,
            }],
            ..example1.clone()
        };
        let shorter = ProblemSpec {
            steps: 20,
            time_weight: 0.0,
            ..example1.clone()
        };
        let solve = |spec: &ProblemSpec| {
            let problem = Problem::new(spec.clone()).unwrap();
            let guess = crate::guess::default_guess(&problem);
            Solver::new(&problem, Settings::default())
                .unwrap()
                .solve(&guess)
        };
        super::NO_POOL.with(|p| p.set(true));
        let fresh = solve(&example1);
        super::NO_POOL.with(|p| p.set(false));
        // Each solve of Example 1 takes the workspace the solve before it left in the pool: a
        // longer horizon with obstacle constraints, a shorter one, then Example 1's own.
        for prior in [&longer, &shorter, &example1] {
            let _ = solve(prior);
            let again = solve(&example1);
            assert_eq!(again.status, fresh.status);
            assert_eq!(again.iterations, fresh.iterations);
            assert_eq!(again.objective.to_bits(), fresh.objective.to_bits());
            assert_eq!(again.u, fresh.u);
            assert_eq!(again.x, fresh.x);
            assert_eq!(again.lambda, fresh.lambda);
        }
        assert!(super::POOL.with(|p| !p.borrow().is_empty()));
    }

    /// Example 1 as an [`Ocp`] that raises a cancellation flag (as a deadline passing does) in
    /// the `at`-th Hessian evaluation: in the middle of an iteration, after its barrier update
    /// and before its factorisation and line search.
    struct CancelledMidway {
        problem: Problem,
        hessians: std::cell::Cell<usize>,
        at: usize,
        flag: std::sync::Arc<std::sync::atomic::AtomicBool>,
    }

    impl Ocp for CancelledMidway {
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
            self.problem.state_bounds(k)
        }
        fn stage_constraint_count(&self, k: usize) -> usize {
            self.problem.stage_constraint_count(k)
        }
        fn terminal_constraint_count(&self) -> usize {
            self.problem.terminal_constraint_count()
        }
        fn constraint_bounds(&self, k: usize, lo: &mut [f64], hi: &mut [f64]) {
            self.problem.constraint_bounds(k, lo, hi)
        }
        fn regularization_weights(&self) -> (VecX, VecU) {
            self.problem.regularization_weights()
        }
        fn eval_stage(&self, k: usize, x: &VecX, u: &VecU, out: &mut StageEval) {
            self.problem.eval_stage(k, x, u, out)
        }
        fn eval_stage_values(&self, k: usize, x: &VecX, u: &VecU, out: &mut StageEval) -> bool {
            self.problem.eval_stage_values(k, x, u, out)
        }
        fn eval_stage_derivatives(&self, k: usize, x: &VecX, u: &VecU, out: &mut StageEval) {
            self.problem.eval_stage_derivatives(k, x, u, out)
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
            out: &mut super::super::ocp::HessZ,
        ) {
            self.hessians.set(self.hessians.get() + 1);
            if self.hessians.get() == self.at {
                self.flag.store(true, std::sync::atomic::Ordering::Relaxed);
            }
            self.problem
                .stage_hessian(k, x, u, eval, sigma, lambda, y, out)
        }
        fn terminal_hessian(&self, x: &VecX, y: &[f64], out: &mut SMatrix<f64, NX, NX>) {
            self.problem.terminal_hessian(x, y, out)
        }
    }

    #[test]
    fn an_iteration_during_which_the_deadline_passes_is_abandoned_at_its_next_stage() {
        let problem = Problem::new(example1()).unwrap();
        let n = problem.horizon();
        let guess = crate::guess::default_guess(&problem);
        let uncancelled = Solver::new(&problem, Settings::default())
            .unwrap()
            .solve(&guess);
        assert!(uncancelled.iterations > 10);
        // Raised during the Hessians of iteration `i` (0-based): that iteration takes no step.
        // The starting point's multiplier estimate evaluates them once before iteration 0.
        for i in [0, 3] {
            let flag = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
            let ocp = CancelledMidway {
                problem: problem.clone(),
                hessians: std::cell::Cell::new(0),
                at: (i + 1) * n + 1,
                flag: flag.clone(),
            };
            let settings = Settings {
                cancel: vec![flag],
                ..Settings::default()
            };
            let sol = Solver::new(&ocp, settings).unwrap().solve(&guess);
            assert_eq!(sol.iterations, i, "raised in iteration {i}");
            assert_eq!(sol.status, crate::solver::Status::TimeLimit);
            assert!(sol.objective.is_finite());
        }
    }

    #[test]
    fn the_pool_keeps_the_largest_horizon_and_not_past_its_memory_budget() {
        use crate::problem::{MAX_STEPS, Obstacle, Problem, ProblemSpec};
        let largest = ProblemSpec {
            steps: MAX_STEPS,
            ..ProblemSpec::default()
        };
        let with_obstacles = ProblemSpec {
            obstacles: vec![
                Obstacle {
                    x: 3.0,
                    y: 3.0,
                    radius: 0.5,
                },
                Obstacle {
                    x: 5.0,
                    y: 1.0,
                    radius: 0.5,
                },
            ],
            ..largest.clone()
        };
        let footprint_after = |spec: &ProblemSpec| {
            let problem = Problem::new(spec.clone()).unwrap();
            let solver = Solver::new(&problem, Settings::default()).unwrap();
            let bytes = solver.ws.footprint();
            drop(solver);
            bytes
        };
        super::POOL.with(|p| p.borrow_mut().clear());
        // N = 2000: about 10 MB, kept, and the next solve of that size takes it.
        let bytes = footprint_after(&largest);
        assert!((8 << 20..super::POOL_MAX_BYTES).contains(&bytes), "{bytes}");
        let kept = super::pooled_bytes;
        assert_eq!(kept(), bytes);
        let problem = Problem::new(largest.clone()).unwrap();
        let solver = Solver::new(&problem, Settings::default()).unwrap();
        assert_eq!(kept(), 0, "the solve took the kept workspace");
        assert_eq!(solver.ws.footprint(), bytes, "and reallocated nothing");
        drop(solver);
        // Two obstacles at N = 2000: over the budget, so the pool gives its workspace (the
        // largest) and takes back none.
        let bytes = footprint_after(&with_obstacles);
        assert!(bytes > super::POOL_MAX_BYTES, "{bytes}");
        assert_eq!(kept(), 0);
        super::POOL.with(|p| p.borrow_mut().clear());
    }

    /// −μ Σ ln(gap), one logarithm per gap.
    fn direct(v: &[f64], lo: &[f64], hi: &[f64], mu: f64) -> f64 {
        let mut b = 0.0;
        for i in 0..v.len() {
            if lo[i].is_finite() {
                b -= mu * (v[i] - lo[i]).ln();
            }
            if hi[i].is_finite() {
                b -= mu * (hi[i] - v[i]).ln();
            }
        }
        b
    }

    #[test]
    fn rebalancing_keeps_a_pairs_difference_and_lowers_both_to_the_nearer_central_value() {
        let mu = 1e-10;
        // A ±1e-9 range, the point 0.4e-9 off centre, both multipliers from μ = 1.8e-7.
        let gaps = (1.4e-9, 0.6e-9);
        let z = (1.8e-7 / 1.4e-9 + 3.0, 1.8e-7 / 0.6e-9);
        let (l, u) = rebalanced(gaps, z, mu);
        assert!(
            ((l - u) - (z.0 - z.1)).abs() <= 1e-12 * z.0,
            "difference kept"
        );
        assert!(l >= mu / gaps.0 * (1.0 - 1e-12) && u >= mu / gaps.1 * (1.0 - 1e-12));
        // The side whose multiplier lies nearer its central value reaches it (dropping by over
        // 99%); the other drops by as much.
        assert!(((l * gaps.0 - mu) / mu).abs() < 1e-6, "{l}");
        assert!(l < 0.01 * z.0 && (u - (z.1 - (z.0 - l))).abs() <= 1e-12 * z.1);
        // An active side keeps its multiplier's excess over the inactive side's.
        let (l, u) = rebalanced((1.0, 1e-9), (1e-7, 50.0), 1e-10);
        assert!(
            ((l - 1e-10) / 1e-10).abs() < 1e-9
                && ((u - (50.0 - 1e-7 + 1e-10)) / 50.0).abs() < 1e-12
        );
        // Nothing to lower: one side at or below its central value, or a bound infinite.
        assert_eq!(rebalanced((1.0, 1.0), (1e-11, 7.0), 1e-10), (1e-11, 7.0));
        assert_eq!(rebalanced((1.0, 1.0), (1e-10, 7.0), 1e-10), (1e-10, 7.0));
        assert_eq!(
            rebalanced((f64::INFINITY, 1.0), (0.0, 7.0), 1e-10),
            (0.0, 7.0)
        );
        assert_eq!(
            rebalanced((1.0, f64::INFINITY), (7.0, 0.0), 1e-10),
            (7.0, 0.0)
        );
    }

    #[test]
    fn barrier_value_matches_the_sum_of_logarithms() {
        // Gaps from 1e-120 to 1e120, one- and two-sided, enough of them to fold the product
        // many times over.
        let n = 400;
        let mut v = vec![0.0; n];
        let mut lo = vec![f64::NEG_INFINITY; n];
        let mut hi = vec![f64::INFINITY; n];
        for i in 0..n {
            let e = ((i * 37) % 241) as f64 - 120.0;
            let gap = 10f64.powf(e) * (1.0 + 0.3 * (i as f64).sin());
            match i % 3 {
                0 => lo[i] = -gap,
                1 => hi[i] = gap,
                _ => {
                    lo[i] = -gap;
                    hi[i] = 0.5 * gap;
                }
            }
        }
        let mu = 0.37;
        let want = direct(&v, &lo, &hi, mu);
        let got = barrier_value(&v, &lo, &hi, 0..n, mu);
        assert!((got - want).abs() <= 1e-12 * want.abs(), "{got} vs {want}");
        // A subset of the indices, in the order given.
        let some = [3, 7, 200, 399];
        let mut sub = 0.0;
        for &i in &some {
            sub += direct(&v[i..=i], &lo[i..=i], &hi[i..=i], mu);
        }
        let got = barrier_value(&v, &lo, &hi, some, mu);
        assert!((got - sub).abs() <= 1e-12 * sub.abs(), "{got} vs {sub}");
        // On a bound: +∞; past it: NaN.
        v[5] = hi[5];
        assert_eq!(barrier_value(&v, &lo, &hi, 0..n, mu), f64::INFINITY);
        v[5] = 2.0 * hi[5];
        assert!(barrier_value(&v, &lo, &hi, 0..n, mu).is_nan());
    }
}
