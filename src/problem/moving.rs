//! Moving obstacles: the problem with time as a sixth state, t_{k+1} = t_k + T_s(k) from t_0 = 0
//! at the start time (the obstacles' paths are shifted to that clock), so that each
//! checkpoint's row can place each obstacle where it is at that checkpoint's time while every
//! row stays local to its stage. [`Timed`] is the robot problem as [`crate::solver::timed`]'s
//! solver sees it: the five-state problem's rows, and one row per moving obstacle and checkpoint.
use super::spec::{CHECKS_PER_STEP, first_after};
use super::stage::Checkpoint;
use super::steps::Upper;
use super::{Problem, Waypoint};
use crate::jet::NV;
use crate::solver::ocp::{self as five, Ocp as _};
use crate::solver::timed::ocp::{HessZ, NX, NZ, Ocp, StageEval, TerminalEval, VecU, VecX, VecZ};
use crate::solver::timed::scaling::Scaling;
use crate::solver::timed::{Guess, Solution};
use crate::solver::wide::wide_twin;
use crate::solver::{Guess as FiveGuess, Solution as FiveSolution};
use nalgebra::SMatrix;
use std::cell::{RefCell, RefMut};

/// Where the time state sits in x and z.
const T: usize = 5;

/// The index in z = (x, y, φ, v_R, v_L, t, u_R, u_L, T_s) of index `i` of the five-state
/// problem's z = (x, y, φ, v_R, v_L, u_R, u_L, T_s).
const fn lift(i: usize) -> usize {
    if i < T { i } else { i + 1 }
}

/// The index in z of variable `i` of (φ, v_R, v_L, u_R, u_L, T_s).
const fn var(i: usize) -> usize {
    lift(2 + i)
}

impl Problem {
    /// Whether the problem has obstacles, fixed or moving.
    pub fn has_obstacles(&self) -> bool {
        !(self.spec.obstacles.is_empty() && self.spec.moving_obstacles.is_empty())
    }

    /// Whether the problem is solved with time as a state: it has moving obstacles, or an
    /// earliest end.
    pub fn is_timed(&self) -> bool {
        !self.spec.moving_obstacles.is_empty() || self.spec.arrive_after.is_some()
    }

    /// The least duration of a plan, from [`super::ProblemSpec::arrive_after`] (−∞ without one).
    pub fn least_duration(&self) -> f64 {
        self.spec
            .arrive_after
            .map_or(f64::NEG_INFINITY, |t| t - self.spec.start_time)
    }

    /// The smallest margin of position (x, y) at time `t` after the start (s) over every
    /// obstacle, fixed and moving: distance to the centre less radius and clearance (m).
    pub fn margin_at(&self, x: f64, y: f64, t: f64) -> f64 {
        self.margin_from(x, y, t, &mut self.margin_hints())
    }

    /// Where [`Problem::margin_from`] starts looking up each moving obstacle's path.
    pub fn margin_hints(&self) -> Vec<usize> {
        vec![0; self.moving.len()]
    }

    /// [`Problem::margin_at`] with each moving obstacle's path looked up from `hints` (one per
    /// moving obstacle, see [`super::MovingObstacle::at_from`]): for times asked in increasing order.
    pub fn margin_from(&self, x: f64, y: f64, t: f64, hints: &mut [usize]) -> f64 {
        self.moving
            .iter()
            .zip(hints)
            .map(|(o, h)| {
                let (c, _) = o.at_from(t, h);
                let (dx, dy) = (x - c[0], y - c[1]);
                (dx * dx + dy * dy).sqrt() - o.radius - self.spec.clearance
            })
            .fold(self.obstacle_margin(x, y), f64::min)
    }

    /// Moving obstacle `o`'s centre and velocity at time `t` after the start, looked up from
    /// where evenly spaced times would put it: a plan's path (sampled at a fixed rate) finds
    /// its segment at once, any other path by a short search from there. The same values as
    /// [`super::MovingObstacle::at`], with the segments' velocities computed once.
    #[inline]
    fn moving_at(&self, o: usize, t: f64) -> ([f64; 2], [f64; 2]) {
        let obstacle = &self.moving[o];
        let track = &self.tracks[o];
        // The index of the first point later than t, were the times evenly spaced.
        let hint = (((t - track.first) * track.rate).max(0.0) as usize).saturating_add(1);
        let i = first_after(&obstacle.path, t, hint.min(obstacle.path.len()));
        obstacle.located(i, t, |i| track.velocity[i])
    }

    /// (radius + clearance)² of moving obstacle `o`.
    #[inline]
    fn r2(&self, o: usize) -> f64 {
        self.tracks[o].r2
    }

    /// Whether a moving obstacle covers every goal position the tolerance allows from a time on
    /// (it stays where its path ends) that no plan can arrive before: the plan's least duration,
    /// or one within which the reach bound falls short of the goal.
    pub(super) fn goal_taken(&self) -> bool {
        let s = &self.spec;
        let (gx, gy) = (s.goal.x, s.goal.y);
        let slack = s.tol_position * 2f64.sqrt();
        let earliest = (s.steps as f64 * s.sampling_period.min).max(self.least_duration());
        let needed = (gx - s.start.x).hypot(gy - s.start.y) - slack;
        self.moving.iter().any(|o| {
            let covers = |w: &Waypoint| (w.x - gx).hypot(w.y - gy) + slack < o.radius + s.clearance;
            // From the first of the last waypoints that all cover the goal: the distance to
            // the goal is convex along each segment, so it covers the goal between them too.
            let Some(from) = o
                .path
                .iter()
                .rposition(|w| !covers(w))
                .map_or(o.path.first().map(|_| f64::NEG_INFINITY), |i| {
                    o.path.get(i + 1).map(|w| w.t)
                })
            else {
                return false;
            };
            from <= earliest || self.reach_within(from).is_some_and(|b| b < needed)
        })
    }

    /// The greatest speed of any moving obstacle (m/s): how fast a margin can change by their
    /// motion alone.
    pub fn fastest_obstacle(&self) -> f64 {
        self.fastest
    }
}

/// The five-state problem with time as a sixth state and the moving obstacles' rows.
pub struct Timed<'a> {
    problem: &'a Problem,
    /// The five-state problem's evaluation, reused across calls.
    inner: RefCell<five::StageEval>,
    /// The five-state problem's terminal evaluation, reused across calls.
    terminal: RefCell<five::TerminalEval>,
    /// Each stage's checkpoints and the moving obstacles there, at the point they were last
    /// computed at: the Hessian is asked for at the point the derivatives were.
    checks: RefCell<Vec<Option<Cached>>>,
}

/// A stage's point, its checkpoints there, and where each moving obstacle is at each
/// constrained checkpoint's time, with its velocity (`obstacles[jj * moving + o]`).
struct Cached {
    x: VecX,
    u: VecU,
    checks: [Checkpoint; CHECKS_PER_STEP],
    obstacles: Vec<([f64; 2], [f64; 2])>,
}

impl<'a> Timed<'a> {
    /// `problem` with its moving obstacles.
    pub fn new(problem: &'a Problem) -> Self {
        Self {
            problem,
            inner: RefCell::new(five::StageEval::new(0)),
            terminal: RefCell::new(five::TerminalEval::default()),
            checks: RefCell::new(Vec::new()),
        }
    }

    /// A guess of the five-state problem with the times the periods give.
    pub fn guess(&self, g: &FiveGuess) -> Guess {
        let mut t = 0.0;
        let x =
            g.x.iter()
                .enumerate()
                .map(|(k, x)| {
                    if k > 0 {
                        t += g.u.get(k - 1).map_or(0.0, |u| u[2]);
                    }
                    widen(x, t)
                })
                .collect();
        Guess {
            x,
            u: g.u.clone(),
            mu_init: g.mu_init,
        }
    }

    /// A solution of this problem as one of the five-state problem.
    pub fn narrow(&self, sol: Solution) -> FiveSolution {
        FiveSolution {
            status: sol.status,
            iterations: sol.iterations,
            x: sol.x.iter().map(narrow).collect(),
            u: sol.u,
            lambda: sol.lambda.iter().map(narrow).collect(),
            objective: sol.objective,
            constraint_violation: sol.constraint_violation,
            kkt_residual: sol.kkt_residual,
            solve_time: sol.solve_time,
        }
    }

    /// The five-state problem's scaling with time in the unit of the periods.
    pub fn scaling(s: crate::solver::scaling::Scaling) -> Scaling {
        Scaling {
            x: widen(&s.x, s.u[2]),
            u: s.u,
            lead_rows: s.lead_rows,
            lead_factor: s.lead_factor,
            cost: s.cost,
        }
    }

    fn rows(&self, k: usize) -> usize {
        self.problem.stage_constraint_count(k)
    }

    /// The moving rows' values and gradients at stage k: for checkpoint jj (of those stage k
    /// has) and obstacle o, row `first + o * mk + jj`.
    #[inline(always)]
    fn moving_rows(&self, k: usize, x: &VecX, u: &VecU, out: &mut StageEval) {
        let p = self.problem;
        let base = self.rows(k);
        let (c, first, mk) = self.layout(k, x, u);
        for (jj, j) in (first..CHECKS_PER_STEP).enumerate() {
            let s = j as f64 / CHECKS_PER_STEP as f64;
            let (off, g) = c.checks[j];
            for oi in 0..p.moving.len() {
                let (q, v) = c.obstacles[jj * p.moving.len() + oi];
                let r2 = p.r2(oi);
                let d = [x[0] + off[0] - q[0], x[1] + off[1] - q[1]];
                let row = base + oi * mk + jj;
                out.g[row] = (d[0] * d[0] + d[1] * d[1]) / r2;
                let jg = &mut out.jg[row];
                *jg = VecZ::zeros();
                jg[0] = 2.0 * d[0] / r2;
                jg[1] = 2.0 * d[1] / r2;
                for i in 0..NV {
                    jg[var(i)] = 2.0 * (d[0] * g[0][i] + d[1] * g[1][i]) / r2;
                }
                let dv = 2.0 * (d[0] * v[0] + d[1] * v[1]) / r2;
                jg[T] = -dv;
                jg[var(5)] -= dv * s;
            }
        }
    }

    /// Stage k's checkpoints and obstacles at (x, u) (computed unless cached), the first
    /// checkpoint that is constrained and how many are.
    #[inline(always)]
    fn layout(&self, k: usize, x: &VecX, u: &VecU) -> (RefMut<'_, Cached>, usize, usize) {
        let p = self.problem;
        let mk = p.checks_at(k);
        let first = CHECKS_PER_STEP - mk;
        let mut cache = self.checks.borrow_mut();
        if cache.len() <= k {
            cache.resize_with(k + 1, || None);
        }
        let fresh = cache[k].as_ref().is_none_or(|c| c.x != *x || c.u != *u);
        if fresh {
            let mut obstacles = cache[k].take().map(|c| c.obstacles).unwrap_or_default();
            obstacles.clear();
            for j in first..CHECKS_PER_STEP {
                let at = x[T] + j as f64 / CHECKS_PER_STEP as f64 * u[2];
                obstacles.extend((0..p.moving.len()).map(|o| p.moving_at(o, at)));
            }
            cache[k] = Some(Cached {
                x: *x,
                u: *u,
                checks: p.checkpoints(&narrow(x), u),
                obstacles,
            });
        }
        let c = RefMut::map(cache, |c| c[k].as_mut().expect("stage layout just cached"));
        (c, first, mk)
    }
}

/// (x, y, φ, v_R, v_L) and t.
fn widen(x: &five::VecX, t: f64) -> VecX {
    VecX::new(x[0], x[1], x[2], x[3], x[4], t)
}

/// (x, y, φ, v_R, v_L) of (x, y, φ, v_R, v_L, t).
fn narrow(x: &VecX) -> five::VecX {
    five::VecX::new(x[0], x[1], x[2], x[3], x[4])
}

/// The stage evaluations behind [`Timed`]'s [`Ocp`] methods, as `wide_twin!`s (AVX2 builds
/// where the CPU has it, the same values bit for bit).
impl Timed<'_> {
    wide_twin! {
        fn eval_stage_dispatch / eval_stage_avx2 / eval_stage_impl (
            &self,
            k: usize,
            x: &VecX,
            u: &VecU,
            out: &mut StageEval,
        ) {
            let mut e = self.inner.borrow_mut();
            let m = self.rows(k);
            e.reset(m);
            self.problem.eval_stage(k, &narrow(x), u, &mut e);
            out.f = widen(&e.f, x[T] + u[2]);
            out.jf = SMatrix::zeros();
            for i in 0..T {
                for j in 0..NZ - 1 {
                    out.jf[(i, lift(j))] = e.jf[(i, j)];
                }
            }
            out.jf[(T, T)] = 1.0;
            out.jf[(T, var(5))] = 1.0;
            out.cost = e.cost;
            out.grad = lifted(&e.grad);
            out.g[..m].copy_from_slice(&e.g);
            for (row, g) in out.jg.iter_mut().zip(&e.jg) {
                *row = lifted(g);
            }
            out.aux = e.aux;
            drop(e);
            self.moving_rows(k, x, u, out);
        }
    }

    wide_twin! {
        /// The values alone for the closed-form steps (the line search's trial points), the
        /// whole evaluation for RK4.
        fn eval_values_dispatch / eval_values_avx2 / eval_values_impl (
            &self,
            k: usize,
            x: &VecX,
            u: &VecU,
            out: &mut StageEval,
        ) -> bool {
            let p = self.problem;
            let Some(checks) = p.checkpoint_values(&narrow(x), u) else {
                self.eval_stage_impl(k, x, u, out);
                return true;
            };
            let mut e = self.inner.borrow_mut();
            let m = self.rows(k);
            e.reset(m);
            // Whether or not that computed the derivatives too, only the values are used here.
            let _ = p.eval_stage_values(k, &narrow(x), u, &mut e);
            out.f = widen(&e.f, x[T] + u[2]);
            out.cost = e.cost;
            out.g[..m].copy_from_slice(&e.g);
            out.aux = e.aux;
            drop(e);
            let mk = p.checks_at(k);
            for (jj, j) in (CHECKS_PER_STEP - mk..CHECKS_PER_STEP).enumerate() {
                let s = j as f64 / CHECKS_PER_STEP as f64;
                let c = checks[j];
                let at = x[T] + s * u[2];
                for oi in 0..p.moving.len() {
                    let (q, _) = p.moving_at(oi, at);
                    let d = [x[0] + c[0] - q[0], x[1] + c[1] - q[1]];
                    out.g[m + oi * mk + jj] = (d[0] * d[0] + d[1] * d[1]) / p.r2(oi);
                }
            }
            false
        }
    }

    wide_twin! {
        #[allow(clippy::too_many_arguments)]
        fn stage_hessian_dispatch / stage_hessian_avx2 / stage_hessian_impl (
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
            let p = self.problem;
            let x5 = narrow(x);
            let m = self.rows(k);
            let mut inner = five::HessZ::zeros();
            let mut e = five::StageEval::new(0);
            e.aux = eval.aux;
            p.stage_hessian(k, &x5, u, &e, sigma, &narrow(lambda), &y[..m], &mut inner);
            // The moving rows: per checkpoint, with d = p − q(t + s T_s) and w = 2 y / r²,
            // Σ w (∂d)ᵀ ∂d and the position change's curvature weighted by Σ w d.
            let mut curvature = [[0.0; 2]; CHECKS_PER_STEP];
            let mut gn = [[0.0; NZ]; NZ];
            let (cached, first, mk) = self.layout(k, x, u);
            for (jj, j) in (first..CHECKS_PER_STEP).enumerate() {
                let s = j as f64 / CHECKS_PER_STEP as f64;
                let (c, g) = cached.checks[j];
                // ∂d_x = a_x − v_x b and ∂d_y = a_y − v_y b, with b = ∂(t + s T_s).
                let (mut a, mut b) = ([[0.0; NZ]; 2], [0.0; NZ]);
                for (axis, ax) in a.iter_mut().enumerate() {
                    ax[axis] = 1.0;
                    for i in 0..NV {
                        ax[var(i)] = g[axis][i];
                    }
                }
                b[T] = 1.0;
                b[var(5)] = s;
                // Σ w, Σ w v and Σ w v² per axis (the axes' terms add, without cross terms).
                let (mut w0, mut wv, mut wvv) = (0.0, [0.0; 2], [0.0; 2]);
                for oi in 0..p.moving.len() {
                    let (q, v) = cached.obstacles[jj * p.moving.len() + oi];
                    let w = 2.0 * y[m + oi * mk + jj] / p.r2(oi);
                    let d = [x[0] + c[0] - q[0], x[1] + c[1] - q[1]];
                    w0 += w;
                    for axis in 0..2 {
                        wv[axis] += w * v[axis];
                        wvv[axis] += w * v[axis] * v[axis];
                        curvature[j][axis] += w * d[axis];
                    }
                }
                if w0 == 0.0 && wvv == [0.0; 2] {
                    continue;
                }
                // Per axis, (a b) [[w0, −wv], [−wv, wvv]] (a b)ᵀ = a paᵀ + b pbᵀ.
                for axis in 0..2 {
                    let ax = &a[axis];
                    let mut pa = [0.0; NZ];
                    let mut pb = [0.0; NZ];
                    for q in 0..NZ {
                        pa[q] = w0 * ax[q] - wv[axis] * b[q];
                        pb[q] = wvv[axis] * b[q] - wv[axis] * ax[q];
                    }
                    for r in 0..NZ {
                        let (ar, br) = (ax[r], b[r]);
                        if ar == 0.0 && br == 0.0 {
                            continue;
                        }
                        for q in r..NZ {
                            gn[r][q] += ar * pa[q] + br * pb[q];
                        }
                    }
                }
            }
            drop(cached);
            let mut upper = Upper([[0.0; 8]; 8]);
            p.add_checkpoint_curvature(&x5, u, &curvature, &mut upper);
            let mut bent = five::HessZ::zeros();
            upper.write(&mut bent);
            for i in 0..NZ - 1 {
                for j in 0..NZ - 1 {
                    out[(lift(i), lift(j))] = inner[(i, j)] + bent[(i, j)];
                }
            }
            for i in 0..NZ {
                out[(i, T)] = 0.0;
                out[(T, i)] = 0.0;
            }
            for r in 0..NZ {
                for q in r..NZ {
                    out[(r, q)] += gn[r][q];
                    if q != r {
                        out[(q, r)] += gn[r][q];
                    }
                }
            }
        }
    }
}

impl Ocp for Timed<'_> {
    fn horizon(&self) -> usize {
        self.problem.horizon()
    }

    fn initial_state(&self) -> VecX {
        widen(&self.problem.initial_state(), 0.0)
    }

    fn control_bounds(&self, k: usize) -> (VecU, VecU) {
        self.problem.control_bounds(k)
    }

    fn state_bounds(&self, k: usize) -> (VecX, VecX) {
        let (lo, hi) = self.problem.state_bounds(k);
        let earliest = if k == self.horizon() {
            self.problem.least_duration()
        } else {
            f64::NEG_INFINITY
        };
        (widen(&lo, earliest), widen(&hi, f64::INFINITY))
    }

    fn regularization_weights(&self) -> (VecX, VecU) {
        let (x, u) = self.problem.regularization_weights();
        (widen(&x, x[0]), u)
    }

    fn stage_constraint_count(&self, k: usize) -> usize {
        let moving = self.problem.moving.len();
        self.rows(k) + moving * self.problem.checks_at(k)
    }

    fn terminal_constraint_count(&self) -> usize {
        self.problem.terminal_constraint_count() + self.problem.moving.len()
    }

    fn constraint_bounds(&self, k: usize, lo: &mut [f64], hi: &mut [f64]) {
        let n = if k == self.horizon() {
            self.problem.terminal_constraint_count()
        } else {
            self.rows(k)
        };
        self.problem
            .constraint_bounds(k, &mut lo[..n], &mut hi[..n]);
        // Squared distance over squared inflated radius at least 1, as for fixed obstacles.
        lo[n..].fill(1.0);
        hi[n..].fill(f64::INFINITY);
    }

    fn eval_stage(&self, k: usize, x: &VecX, u: &VecU, out: &mut StageEval) {
        self.eval_stage_dispatch(k, x, u, out);
    }

    fn eval_stage_values(&self, k: usize, x: &VecX, u: &VecU, out: &mut StageEval) -> bool {
        self.eval_values_dispatch(k, x, u, out)
    }

    fn eval_stage_derivatives(&self, k: usize, x: &VecX, u: &VecU, out: &mut StageEval) {
        self.eval_stage(k, x, u, out);
    }

    fn eval_terminal(&self, x: &VecX, out: &mut TerminalEval) {
        let p = self.problem;
        let n = p.terminal_constraint_count();
        let mut inner = self.terminal.borrow_mut();
        inner.reset(n);
        p.eval_terminal(&narrow(x), &mut inner);
        out.g[..n].copy_from_slice(&inner.g);
        for (row, g) in out.jg.iter_mut().zip(&inner.jg) {
            *row = widen(g, 0.0);
        }
        for oi in 0..p.moving.len() {
            let (q, v) = p.moving_at(oi, x[T]);
            let r2 = p.r2(oi);
            let d = [x[0] - q[0], x[1] - q[1]];
            out.g[n + oi] = (d[0] * d[0] + d[1] * d[1]) / r2;
            let dv = 2.0 * (d[0] * v[0] + d[1] * v[1]) / r2;
            out.jg[n + oi] = VecX::new(2.0 * d[0] / r2, 2.0 * d[1] / r2, 0.0, 0.0, 0.0, -dv);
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
        self.stage_hessian_dispatch(k, x, u, eval, sigma, lambda, y, out);
    }

    fn terminal_hessian(&self, x: &VecX, y: &[f64], out: &mut SMatrix<f64, NX, NX>) {
        let p = self.problem;
        let n = p.terminal_constraint_count();
        let mut inner = SMatrix::<f64, 5, 5>::zeros();
        p.terminal_hessian(&narrow(x), &y[..n], &mut inner);
        out.fill(0.0);
        out.fixed_view_mut::<5, 5>(0, 0).copy_from(&inner);
        for oi in 0..p.moving.len() {
            let (_, v) = p.moving_at(oi, x[T]);
            let w = 2.0 * y[n + oi] / p.r2(oi);
            // ∂d = (e_x − v_x e_t, e_y − v_y e_t).
            out[(0, 0)] += w;
            out[(1, 1)] += w;
            out[(0, T)] -= w * v[0];
            out[(T, 0)] -= w * v[0];
            out[(1, T)] -= w * v[1];
            out[(T, 1)] -= w * v[1];
            out[(T, T)] += w * (v[0] * v[0] + v[1] * v[1]);
        }
    }
}

/// A five-state gradient over z in the six-state z (zero on t).
fn lifted(g: &five::VecZ) -> VecZ {
    let mut out = VecZ::zeros();
    for (i, v) in g.iter().enumerate() {
        out[lift(i)] = *v;
    }
    out
}
