//! The solver's workspace: every buffer of a solve, sized once per problem by
//! [`Workspace::prepare`] and reused (see [`super::pool`]), and the flat variable layout.
use super::super::ocp::{NU, NX, Ocp, StageEval, TerminalEval, VecU, VecX};
use super::super::refill;
use super::super::riccati::{KktStage, Riccati, Weights};
use super::constants::MIN_BOUND_BAND;
use nalgebra::SMatrix;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

pub(super) type MatX = SMatrix<f64, NX, NX>;

/// Stage variables per step in the flat layout [u_0, x_1, u_1, x_2, …, u_{N−1}, x_N].
pub(super) const NS: usize = NX + NU;

/// A primal point: the variables w and slacks s with the problem's evaluations there, and the
/// measures of it computed so far. The current point and the line search's trial point.
#[derive(Default)]
pub(super) struct Point {
    pub(super) w: Vec<f64>,
    pub(super) s: Vec<f64>,
    pub(super) evals: Vec<StageEval>,
    pub(super) term: TerminalEval,
    /// Whether `evals` hold values only ([`Ocp::eval_stage_values`]), their derivatives pending.
    pub(super) partial: bool,
    /// Barrier terms −μ Σ ln(gap) with the μ they were computed for, once known.
    pub(super) barrier: Option<(f64, f64)>,
    /// θ (ℓ1 constraint violation), once known.
    pub(super) theta: Option<f64>,
    /// Evaluations past the horizon of the last solve, kept with their rows' buffers for a
    /// longer one (a long horizon's coarse solve, then its fine one).
    spare: Vec<StageEval>,
}

/// A Newton step with the residuals it was computed from: the step the line search takes, and
/// the copy kept while a second-order correction is tried.
#[derive(Default)]
pub(super) struct Step {
    pub(super) dw: Vec<f64>,
    pub(super) ds: Vec<f64>,
    pub(super) dy: Vec<f64>,
    pub(super) dzl: Vec<f64>,
    pub(super) dzu: Vec<f64>,
    pub(super) dvl: Vec<f64>,
    pub(super) dvu: Vec<f64>,
    /// The dynamics multipliers the QP gives (not their change).
    pub(super) lam_qp: Vec<VecX>,
    pub(super) dx: Vec<VecX>,
    pub(super) du: Vec<VecU>,
    /// Dynamics defects f(x_k, u_k) − x_{k+1}: right-hand sides of the Newton system.
    pub(super) defect: Vec<VecX>,
    /// Constraint residuals g − s: right-hand sides of the Newton system.
    pub(super) rg: Vec<f64>,
}

impl Step {
    /// Copies `other` into this step's buffers (of the same sizes).
    pub(super) fn copy_from(&mut self, other: &Step) {
        self.dw.copy_from_slice(&other.dw);
        self.ds.copy_from_slice(&other.ds);
        self.dy.copy_from_slice(&other.dy);
        self.dzl.copy_from_slice(&other.dzl);
        self.dzu.copy_from_slice(&other.dzu);
        self.dvl.copy_from_slice(&other.dvl);
        self.dvu.copy_from_slice(&other.dvu);
        self.lam_qp.copy_from_slice(&other.lam_qp);
        self.dx.copy_from_slice(&other.dx);
        self.du.copy_from_slice(&other.du);
        self.defect.copy_from_slice(&other.defect);
        self.rg.copy_from_slice(&other.rg);
    }

    /// Sizes every buffer for `n` steps, `nw` variables and `m` constraint rows, filled with zeros.
    fn reset(&mut self, n: usize, nw: usize, m: usize) {
        for v in [&mut self.dw, &mut self.dzl, &mut self.dzu] {
            refill(v, nw, 0.0);
        }
        for v in [
            &mut self.ds,
            &mut self.dy,
            &mut self.dvl,
            &mut self.dvu,
            &mut self.rg,
        ] {
            refill(v, m, 0.0);
        }
        for v in [&mut self.lam_qp, &mut self.defect] {
            refill(v, n, VecX::zeros());
        }
        refill(&mut self.dx, n + 1, VecX::zeros());
        refill(&mut self.du, n, VecU::zeros());
    }

    fn footprint(&self) -> usize {
        let f64s = [
            &self.dw, &self.ds, &self.dy, &self.dzl, &self.dzu, &self.dvl, &self.dvu, &self.rg,
        ];
        let states = [&self.lam_qp, &self.dx, &self.defect];
        f64s.iter().map(|v| bytes(v)).sum::<usize>()
            + states.iter().map(|v| bytes(v)).sum::<usize>()
            + bytes(&self.du)
    }
}

impl Point {
    /// Sizes the point for `nw` variables and `m` slacks, with evaluations for `problem`.
    fn reset<P: Ocp>(&mut self, problem: &P, nw: usize, m: usize) {
        let n = problem.horizon();
        refill(&mut self.w, nw, 0.0);
        refill(&mut self.s, m, 0.0);
        if self.evals.len() > n {
            self.spare.extend(self.evals.drain(n..));
        }
        while self.evals.len() < n {
            let e = self.spare.pop().unwrap_or_else(|| StageEval::new(0));
            self.evals.push(e);
        }
        for (k, e) in self.evals.iter_mut().enumerate() {
            e.reset(problem.stage_constraint_count(k));
        }
        self.term.reset(problem.terminal_constraint_count());
        self.partial = false;
        self.barrier = None;
        self.theta = None;
    }

    fn footprint(&self) -> usize {
        let rows: usize = (self.evals.iter().chain(&self.spare))
            .map(|e| bytes(&e.g) + bytes(&e.jg))
            .sum();
        bytes(&self.w) + bytes(&self.s) + bytes(&self.evals) + bytes(&self.spare) + rows
    }
}

/// Heap bytes of a vector's buffer.
fn bytes<T>(v: &Vec<T>) -> usize {
    v.capacity() * std::mem::size_of::<T>()
}

/// Everything a solve works on. Bounds, multipliers and the Newton system's data live here; the
/// primal points and steps in their own types.
#[derive(Default)]
pub(super) struct Workspace {
    pub(super) n: usize,
    pub(super) x0: VecX,
    pub(super) wl: Vec<f64>,
    pub(super) wu: Vec<f64>,
    /// Indices of the variables with a finite bound on either side, ascending; the bound loops
    /// run over these only (z_L, z_U, Σ_w and the multiplier steps stay 0 elsewhere).
    pub(super) bounded: Vec<usize>,
    /// Barrier gradient over w at the current point (0 where unbounded).
    pub(super) bgrad_w: Vec<f64>,
    /// 1/(w − w_L) and 1/(w_U − w) at the current point (0 for an infinite side): one division
    /// per side and iteration instead of one in every barrier term, Σ and multiplier step.
    pub(super) iwl: Vec<f64>,
    pub(super) iwu: Vec<f64>,
    /// The same for the slacks, 1/(s − g_L) and 1/(g_U − s).
    pub(super) isl: Vec<f64>,
    pub(super) isu: Vec<f64>,
    pub(super) cur: Point,
    pub(super) trial: Point,
    pub(super) zl: Vec<f64>,
    pub(super) zu: Vec<f64>,
    pub(super) sigma_w: Vec<f64>,
    pub(super) rw: Vec<f64>,
    /// First constraint row of each stage 0..=N, and one past the last.
    pub(super) goff: Vec<usize>,
    pub(super) gl: Vec<f64>,
    pub(super) gu: Vec<f64>,
    pub(super) y: Vec<f64>,
    pub(super) vl: Vec<f64>,
    pub(super) vu: Vec<f64>,
    pub(super) sigma_s: Vec<f64>,
    pub(super) t: Vec<f64>,
    /// Dynamics multipliers.
    pub(super) lam: Vec<VecX>,
    pub(super) step: Step,
    /// The plain Newton step, kept while a second-order correction is tried.
    pub(super) saved: Step,
    pub(super) hess_N: MatX,
    pub(super) kkt: Vec<KktStage>,
    pub(super) H_N: MatX,
    pub(super) q_N: VecX,
    pub(super) riccati: Riccati,
    /// The problem's weights of the inertia-correction δ over z = (x, u).
    pub(super) reg_weights: Weights,
    /// The best point seen ([`super::residuals::Best`]).
    pub(super) best_w: Vec<f64>,
    pub(super) best_s: Vec<f64>,
    pub(super) best_lam: Vec<VecX>,
    /// The deadline of the solve under way, checked inside the stage loops.
    pub(super) watch: Watch,
}

/// Stages evaluated between two looks at the clock: one look costs about as much as a tenth of
/// the cheapest stage, and a stage of RK4 with 32 substeps takes tens of microseconds.
const STAGES_PER_CHECK: usize = 8;

/// The deadline and cancellation flags of the solve under way, looked at inside every stage loop
/// (set-up, derivatives, Hessians, trial points): an evaluation of a long horizon can take more
/// than a short time limit. Once past, it stays tripped and every loop returns at once.
#[derive(Default)]
pub(super) struct Watch {
    until: Option<Instant>,
    cancel: Vec<Arc<AtomicBool>>,
    tripped: bool,
}

impl Watch {
    /// A watch for a solve that must end by `until` or when a flag of `cancel` is set.
    pub(super) fn new(until: Instant, cancel: Vec<Arc<AtomicBool>>) -> Self {
        Self {
            until: Some(until),
            cancel,
            tripped: false,
        }
    }

    /// Whether a stage loop at stage `k` must stop (the clock is read every few stages).
    #[inline]
    pub(super) fn stop_at(&mut self, k: usize) -> bool {
        if !self.tripped && k.is_multiple_of(STAGES_PER_CHECK) {
            self.tripped = self.until.is_some_and(|u| Instant::now() >= u)
                || self.cancel.iter().any(|c| c.load(Ordering::Relaxed));
        }
        self.tripped
    }

    /// Whether a loop stopped early: the point it was evaluating is incomplete.
    pub(super) fn tripped(&self) -> bool {
        self.tripped
    }
}

impl Workspace {
    /// Heap bytes this workspace holds (its buffers' capacities), for the pool's budget.
    pub(super) fn footprint(&self) -> usize {
        let f64s = [
            &self.wl,
            &self.wu,
            &self.bgrad_w,
            &self.iwl,
            &self.iwu,
            &self.isl,
            &self.isu,
            &self.zl,
            &self.zu,
            &self.sigma_w,
            &self.rw,
            &self.gl,
            &self.gu,
            &self.y,
            &self.vl,
            &self.vu,
            &self.sigma_s,
            &self.t,
            &self.best_w,
            &self.best_s,
        ];
        f64s.iter().map(|v| bytes(v)).sum::<usize>()
            + bytes(&self.lam)
            + bytes(&self.best_lam)
            + bytes(&self.bounded)
            + bytes(&self.goff)
            + self.cur.footprint()
            + self.trial.footprint()
            + self.step.footprint()
            + self.saved.footprint()
            + bytes(&self.kkt)
            + self.riccati.footprint()
    }

    /// Sizes and fills the workspace for `problem` exactly as a new allocation would hold it
    /// (bounds, layout and zeros), keeping the buffers it has.
    pub(super) fn prepare<P: Ocp>(&mut self, problem: &P) {
        let n = problem.horizon();
        let nw = n * NS;
        self.n = n;
        self.x0 = problem.initial_state();
        let m = self.constraint_layout(problem);
        self.variable_bounds(problem);
        self.cur.reset(problem, nw, m);
        self.trial.reset(problem, nw, m);
        self.step.reset(n, nw, m);
        self.saved.reset(n, nw, m);
        for v in [
            &mut self.bgrad_w,
            &mut self.iwl,
            &mut self.iwu,
            &mut self.zl,
            &mut self.zu,
            &mut self.sigma_w,
            &mut self.rw,
            &mut self.best_w,
        ] {
            refill(v, nw, 0.0);
        }
        for v in [
            &mut self.y,
            &mut self.vl,
            &mut self.vu,
            &mut self.sigma_s,
            &mut self.t,
            &mut self.isl,
            &mut self.isu,
            &mut self.best_s,
        ] {
            refill(v, m, 0.0);
        }
        for v in [&mut self.lam, &mut self.best_lam] {
            refill(v, n, VecX::zeros());
        }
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

    /// The constraint rows' offsets per stage and their bounds; returns the row count.
    fn constraint_layout<P: Ocp>(&mut self, problem: &P) -> usize {
        let n = problem.horizon();
        self.goff.clear();
        let mut m = 0;
        for k in 0..n {
            self.goff.push(m);
            m += problem.stage_constraint_count(k);
        }
        self.goff.push(m);
        m += problem.terminal_constraint_count();
        self.goff.push(m);
        refill(&mut self.gl, m, 0.0);
        refill(&mut self.gu, m, 0.0);
        for k in 0..=n {
            let (a, b) = (self.goff[k], self.goff[k + 1]);
            problem.constraint_bounds(k, &mut self.gl[a..b], &mut self.gu[a..b]);
        }
        m
    }

    /// The bounds on the variables in the flat layout, and which are bounded.
    fn variable_bounds<P: Ocp>(&mut self, problem: &P) {
        let n = problem.horizon();
        let nw = n * NS;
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
        // A fixed or nearly fixed variable leaves no room for the barrier: its band is widened
        // about its middle to the least the method handles.
        for (lo, hi) in self.wl.iter_mut().zip(self.wu.iter_mut()) {
            let least = MIN_BOUND_BAND * lo.abs().max(hi.abs()).max(1.0);
            if lo.is_finite() && hi.is_finite() && *hi - *lo < least {
                let mid = 0.5 * (*lo + *hi);
                (*lo, *hi) = (mid - 0.5 * least, mid + 0.5 * least);
            }
        }
        self.bounded.clear();
        let (wl, wu) = (&self.wl, &self.wu);
        self.bounded
            .extend((0..nw).filter(|&i| wl[i].is_finite() || wu[i].is_finite()));
    }
}

#[inline]
pub(super) fn ui(k: usize) -> usize {
    k * NS
}

#[inline]
pub(super) fn xi(k: usize) -> usize {
    (k - 1) * NS + NU
}

/// `v` as stage blocks [u_k, x_{k+1}] (a trailing part shorter than a block left out).
#[inline(always)]
pub(super) fn blocks(v: &[f64]) -> &[[f64; NS]] {
    v.as_chunks::<NS>().0
}

/// [`blocks`], mutable.
#[inline(always)]
pub(super) fn blocks_mut(v: &mut [f64]) -> &mut [[f64; NS]] {
    v.as_chunks_mut::<NS>().0
}

pub(super) fn state(w: &[f64], x0: &VecX, k: usize) -> VecX {
    if k == 0 {
        *x0
    } else {
        VecX::from_column_slice(&w[xi(k)..xi(k) + NX])
    }
}

pub(super) fn control(w: &[f64], k: usize) -> VecU {
    VecU::from_column_slice(&w[ui(k)..ui(k) + NU])
}

/// Values and first derivatives of every stage at `w`; `false` when `watch` stopped it part way.
pub(super) fn evaluate<P: Ocp>(
    problem: &P,
    w: &[f64],
    x0: &VecX,
    evals: &mut [StageEval],
    term: &mut TerminalEval,
    watch: &mut Watch,
) -> bool {
    let n = evals.len();
    for (k, e) in evals.iter_mut().enumerate() {
        if watch.stop_at(k) {
            return false;
        }
        problem.eval_stage(k, &state(w, x0, k), &control(w, k), e);
    }
    problem.eval_terminal(&state(w, x0, n), term);
    true
}

pub(super) fn constraint_value(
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
