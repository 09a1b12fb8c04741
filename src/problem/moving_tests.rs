//! The timed problem's derivatives (stage and terminal) against central differences, with fixed
//! and moving obstacles, for every discretization, and its AVX2 builds against the portable ones.
use super::*;
use crate::model::Discretization;
use crate::solver::timed::ocp::{HessZ, NX, NZ, Ocp, StageEval, TerminalEval, VecU, VecX, VecZ};

fn lcg(seed: &mut u64) -> f64 {
    *seed = seed
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    ((*seed >> 11) as f64) / ((1u64 << 53) as f64)
}

fn close(a: f64, b: f64, what: &str) {
    let err = (a - b).abs() / (1.0 + a.abs().max(b.abs()));
    assert!(
        err <= 1e-6,
        "{what}: analytic {a}, difference {b} (rel err {err:e})"
    );
}

fn problems() -> Vec<Problem> {
    let path = |pts: &[(f64, f64, f64)]| {
        pts.iter()
            .map(|&(t, x, y)| Waypoint { t, x, y })
            .collect::<Vec<_>>()
    };
    let moving = vec![
        MovingObstacle {
            radius: 0.7,
            path: path(&[(-1.0, 2.0, -1.0), (1.3, 0.5, 0.4), (9.0, -2.0, 1.0)]),
        },
        MovingObstacle {
            radius: 1.1,
            path: path(&[(0.2, -1.0, 1.5), (20.0, 3.0, -2.0)]),
        },
    ];
    [
        Discretization::Exact,
        Discretization::Taylor2,
        Discretization::Rk4 { substeps: 3 },
    ]
    .into_iter()
    .map(|discretization| {
        let spec = ProblemSpec {
            obstacles: vec![Obstacle {
                x: 0.3,
                y: -0.2,
                radius: 0.9,
            }],
            moving_obstacles: moving.clone(),
            start_time: 0.25,
            clearance: 0.2,
            discretization,
            ..Default::default()
        };
        Problem::new(spec).unwrap()
    })
    .collect()
}

const K: usize = 1;

/// A random stage point near the obstacles, its time on the path's segments.
fn random_point(seed: &mut u64) -> VecZ {
    let mut z = VecZ::from_fn(|_, _| 4.0 * lcg(seed) - 2.0);
    z[5] = 0.5 + 6.0 * lcg(seed);
    z[8] = 0.05 + 1.5 * lcg(seed);
    z
}

fn split(z: &VecZ) -> (VecX, VecU) {
    (
        z.fixed_rows::<NX>(0).into_owned(),
        z.fixed_rows::<3>(NX).into_owned(),
    )
}

/// The stage's values and first derivatives, and its Lagrangian's gradient for (σ, λ, y).
fn eval(p: &Timed, z: &VecZ) -> StageEval {
    let (x, u) = split(z);
    let mut e = StageEval::new(p.stage_constraint_count(K));
    p.eval_stage(K, &x, &u, &mut e);
    e
}

#[test]
fn timed_stage_derivatives_match_central_differences() {
    let mut seed = 17;
    for problem in problems() {
        let p = Timed::new(&problem);
        for _ in 0..40 {
            let z = random_point(&mut seed);
            let e = eval(&p, &z);
            let m = e.g.len();
            let lambda = VecX::from_fn(|_, _| 2.0 * lcg(&mut seed) - 1.0);
            let y: Vec<f64> = (0..m).map(|_| 2.0 * lcg(&mut seed) - 1.0).collect();
            let sigma = 0.5 + lcg(&mut seed);
            let (x, u) = split(&z);
            let mut hess = HessZ::zeros();
            p.stage_hessian(K, &x, &u, &e, sigma, &lambda, &y, &mut hess);
            let grad = |z: &VecZ| {
                let e = eval(&p, z);
                let mut g = e.grad * sigma + e.jf.transpose() * lambda;
                for (row, yi) in e.jg.iter().zip(&y) {
                    g += row * *yi;
                }
                g
            };
            for j in 0..NZ {
                let h = 1e-6;
                let (mut zp, mut zm) = (z, z);
                zp[j] += h;
                zm[j] -= h;
                let (ep, em) = (eval(&p, &zp), eval(&p, &zm));
                for i in 0..NX {
                    let d = (ep.f[i] - em.f[i]) / (2.0 * h);
                    close(e.jf[(i, j)], d, &format!("df{i}/dz{j}"));
                }
                close(e.grad[j], (ep.cost - em.cost) / (2.0 * h), "dl/dz");
                for i in 0..m {
                    let d = (ep.g[i] - em.g[i]) / (2.0 * h);
                    close(e.jg[i][j], d, &format!("dg{i}/dz{j}"));
                }
                let h = 1e-5;
                let (mut zp, mut zm) = (z, z);
                zp[j] += h;
                zm[j] -= h;
                let col = (grad(&zp) - grad(&zm)) / (2.0 * h);
                for i in 0..NZ {
                    close(hess[(i, j)], col[i], &format!("H[{i},{j}]"));
                }
            }
        }
    }
}

/// The AVX2 builds of the timed stage evaluations give the portable builds' values bit for bit.
#[cfg(target_arch = "x86_64")]
#[test]
fn timed_wide_evaluations_match_the_portable_ones_bit_for_bit() {
    if !crate::solver::wide::available() {
        return;
    }
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    let mut seed = 29;
    for problem in problems() {
        let m = Timed::new(&problem).stage_constraint_count(K);
        for _ in 0..20 {
            let (x, u) = split(&random_point(&mut seed));
            let lambda = VecX::from_fn(|_, _| 2.0 * lcg(&mut seed) - 1.0);
            let y: Vec<f64> = (0..m).map(|_| 2.0 * lcg(&mut seed) - 1.0).collect();
            let run = |portable: bool| {
                crate::solver::wide::force_portable(portable);
                // A new problem each time: it caches each stage's layout by point.
                let p = Timed::new(&problem);
                let mut values = StageEval::new(m);
                let whole = p.eval_stage_values(K, &x, &u, &mut values);
                let mut e = StageEval::new(m);
                p.eval_stage(K, &x, &u, &mut e);
                let mut hess = HessZ::zeros();
                p.stage_hessian(K, &x, &u, &e, 0.7, &lambda, &y, &mut hess);
                crate::solver::wide::force_portable(false);
                let rows: Vec<_> = e.jg.iter().map(|r| bits(r.as_slice())).collect();
                let first = (
                    whole,
                    bits(values.f.as_slice()),
                    bits(&values.g),
                    bits(&e.g),
                );
                (
                    first,
                    bits(e.jf.as_slice()),
                    bits(e.grad.as_slice()),
                    rows,
                    bits(hess.as_slice()),
                )
            };
            assert_eq!(run(false), run(true));
        }
    }
}

#[test]
fn timed_terminal_derivatives_match_central_differences() {
    let mut seed = 29;
    for problem in problems() {
        let p = Timed::new(&problem);
        let m = p.terminal_constraint_count();
        let at = |x: &VecX| {
            let mut e = TerminalEval::default();
            e.reset(m);
            p.eval_terminal(x, &mut e);
            e
        };
        for _ in 0..40 {
            let (x, _) = split(&random_point(&mut seed));
            let e = at(&x);
            let y: Vec<f64> = (0..m).map(|_| 2.0 * lcg(&mut seed) - 1.0).collect();
            let mut hess = nalgebra::SMatrix::<f64, NX, NX>::zeros();
            p.terminal_hessian(&x, &y, &mut hess);
            let grad = |x: &VecX| {
                let e = at(x);
                e.jg.iter()
                    .zip(&y)
                    .fold(VecX::zeros(), |g, (row, yi)| g + row * *yi)
            };
            for j in 0..NX {
                let h = 1e-6;
                let (mut xp, mut xm) = (x, x);
                xp[j] += h;
                xm[j] -= h;
                let (ep, em) = (at(&xp), at(&xm));
                for i in 0..m {
                    close(e.jg[i][j], (ep.g[i] - em.g[i]) / (2.0 * h), "dgN/dx");
                }
                let col = (grad(&xp) - grad(&xm)) / (2.0 * h);
                for i in 0..NX {
                    close(hess[(i, j)], col[i], &format!("HN[{i},{j}]"));
                }
            }
        }
    }
}

/// The solver's guess and solution pass through the time state unchanged, with the times the
/// periods give.
#[test]
fn guesses_get_the_times_their_periods_give() {
    let problem = &problems()[0];
    let g = crate::guess::default_guess(problem);
    let timed = Timed::new(problem).guess(&g);
    let mut t = 0.0;
    for (k, x) in timed.x.iter().enumerate() {
        assert_eq!(x[5], t);
        if let Some(u) = g.u.get(k) {
            t += u[2];
        }
        assert_eq!(x.fixed_rows::<5>(0), g.x[k]);
    }
}

#[test]
fn a_path_looked_up_from_any_hint_gives_what_bisection_gives() {
    let path: Vec<Waypoint> = (0..37)
        .map(|i| Waypoint {
            t: 0.25 * i as f64 + 0.01 * (i % 3) as f64,
            x: (i as f64).sin(),
            y: (i as f64).cos(),
        })
        .collect();
    let o = MovingObstacle { radius: 1.0, path };
    let mut seed = 7;
    let mut hint = 0;
    for _ in 0..2000 {
        let t = 10.0 * lcg(&mut seed) - 0.5;
        let want = o.path.partition_point(|w| w.t <= t);
        if lcg(&mut seed) < 0.3 {
            hint = (lcg(&mut seed) * 40.0) as usize;
        }
        let got = o.at_from(t, &mut hint);
        assert_eq!(hint, want, "t = {t}");
        assert_eq!(got, o.at_from(t, &mut want.clone()));
    }
    // Exactly at a point's time the next segment holds.
    let mut h = 30;
    o.at_from(o.path[5].t, &mut h);
    assert_eq!(h, 6);
}
