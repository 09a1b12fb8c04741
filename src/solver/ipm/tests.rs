//! The solver's own tests: bit-identical builds and pooled workspaces, deadlines within an
//! iteration, the pool's budget, and the barrier's helpers.
use super::Solver;
use super::barrier::{barrier_value, rebalanced};
use super::pool::{NO_POOL, POOL, POOL_MAX_BYTES, pooled_bytes};
use crate::problem::{Problem, ProblemSpec, example1};
use crate::solver::Settings;
use crate::solver::ocp::{NX, Ocp, StageEval, TerminalEval, VecU, VecX};
use nalgebra::SMatrix;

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
    NO_POOL.with(|p| p.set(true));
    let fresh = solve(&example1);
    NO_POOL.with(|p| p.set(false));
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
    assert!(POOL.with(|p| !p.borrow().is_empty()));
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
        out: &mut crate::solver::ocp::HessZ,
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
    POOL.with(|p| p.borrow_mut().clear());
    // N = 2000: about 10 MB, kept, and the next solve of that size takes it.
    let bytes = footprint_after(&largest);
    assert!((8 << 20..POOL_MAX_BYTES).contains(&bytes), "{bytes}");
    let kept = pooled_bytes;
    assert_eq!(kept(), bytes);
    let problem = Problem::new(largest.clone()).unwrap();
    let solver = Solver::new(&problem, Settings::default()).unwrap();
    assert_eq!(kept(), 0, "the solve took the kept workspace");
    assert_eq!(solver.ws.footprint(), bytes, "and reallocated nothing");
    drop(solver);
    // Two obstacles at N = 2000, the most constraint rows the limits accept: about 22 MB, kept;
    // a second one is not, the two being over the budget.
    let bytes = footprint_after(&with_obstacles);
    assert!(bytes <= POOL_MAX_BYTES, "{bytes}");
    assert!(bytes > 16 << 20 && 2 * bytes > POOL_MAX_BYTES, "{bytes}");
    assert_eq!(kept(), bytes);
    let problem = Problem::new(with_obstacles.clone()).unwrap();
    let (a, b) = (
        Solver::new(&problem, Settings::default()).unwrap(),
        Solver::new(&problem, Settings::default()).unwrap(),
    );
    drop((a, b));
    assert_eq!(kept(), bytes);
    POOL.with(|p| p.borrow_mut().clear());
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
        ((l - 1e-10) / 1e-10).abs() < 1e-9 && ((u - (50.0 - 1e-7 + 1e-10)) / 50.0).abs() < 1e-12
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
