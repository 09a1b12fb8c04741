//! The problem's derivatives against central differences, the split evaluation against the
//! whole one, and validation.
use super::*;
use crate::model::{Discretization, RobotParams};
use crate::solver::ocp::{HessZ, Ocp, StageEval, TerminalEval, VecU, VecX, VecZ};

fn lcg(seed: &mut u64) -> f64 {
    *seed = seed
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    ((*seed >> 11) as f64) / ((1u64 << 53) as f64)
}

fn problems() -> Vec<Problem> {
    let mut out = Vec::new();
    for ke in [KineticEnergy::Body, KineticEnergy::Wheels] {
        for (a, b) in [(20.0, 20.0), (3.0, 0.0), (0.0, 7.0)] {
            let spec = ProblemSpec {
                energy_weight: a,
                time_weight: b,
                kinetic_energy: ke,
                robot: RobotParams {
                    mass_offset: 0.4,
                    body_inertia: 9.0,
                    ..Default::default()
                },
                ..Default::default()
            };
            out.push(Problem::new(spec).unwrap());
        }
    }
    // Each discretization, with and without obstacles.
    for (disc, obstacles) in [
        (Discretization::Rk4 { substeps: 3 }, 0),
        (Discretization::Taylor2, 2),
        (Discretization::Rk4 { substeps: 4 }, 1),
        (Discretization::Taylor2, 0),
        (Discretization::Exact, 2),
    ] {
        let spec = ProblemSpec {
            discretization: disc,
            obstacles: [
                Obstacle {
                    x: 0.5,
                    y: -0.3,
                    radius: 0.8,
                },
                Obstacle {
                    x: -1.0,
                    y: 2.0,
                    radius: 0.4,
                },
            ][..obstacles]
                .to_vec(),
            clearance: 0.1,
            ..Default::default()
        };
        out.push(Problem::new(spec).unwrap());
    }
    out
}

/// The stage the derivative tests evaluate: its checkpoints include the sample itself.
const K: usize = 1;

/// A random stage point; one in four has wheel speeds and a period that turn the robot by up to
/// 35 rad within the period.
fn random_point(seed: &mut u64) -> (VecX, VecU) {
    let fast = lcg(seed) < 0.25;
    let mut x = VecX::from_fn(|_, _| 6.0 * lcg(seed) - 3.0);
    let mut u = VecU::from_fn(|_, _| 4.0 * lcg(seed) - 2.0);
    u[2] = 0.05 + 1.9 * lcg(seed);
    if fast {
        x[3] *= 10.0;
        x[4] = -x[3];
        u[2] *= 3.0;
    }
    (x, u)
}

fn split(z: &VecZ) -> (VecX, VecU) {
    (
        z.fixed_rows::<5>(0).into_owned(),
        z.fixed_rows::<3>(5).into_owned(),
    )
}

fn join(x: &VecX, u: &VecU) -> VecZ {
    let mut z = VecZ::zeros();
    z.fixed_rows_mut::<5>(0).copy_from(x);
    z.fixed_rows_mut::<3>(5).copy_from(u);
    z
}

fn close(a: f64, b: f64, what: &str) {
    let err = (a - b).abs() / (1.0 + a.abs().max(b.abs()));
    assert!(
        err <= 1e-6,
        "{what}: analytic {a}, finite difference {b} (rel err {err:e})"
    );
}

/// Bits of everything a stage evaluation holds, for exact comparisons.
fn eval_bits(e: &StageEval) -> Vec<u64> {
    let mut v: Vec<u64> = e.f.iter().chain(e.jf.iter()).map(|x| x.to_bits()).collect();
    v.extend(e.grad.iter().chain(&e.g).chain(&e.aux).map(|x| x.to_bits()));
    v.extend(e.jg.iter().flat_map(|r| r.iter()).map(|x| x.to_bits()));
    v.push(e.cost.to_bits());
    v
}

#[test]
fn values_then_derivatives_give_the_whole_evaluation_bit_for_bit() {
    let mut seed = 5;
    let mut split_seen = false;
    for p in problems() {
        for _ in 0..20 {
            let (x, u) = random_point(&mut seed);
            let m = p.stage_constraint_count(K);
            let mut whole = StageEval::new(m);
            p.eval_stage(K, &x, &u, &mut whole);
            // Start from another point's evaluation, as a reused trial buffer does.
            let (x2, u2) = random_point(&mut seed);
            let mut parts = StageEval::new(m);
            p.eval_stage(K, &x2, &u2, &mut parts);
            let complete = p.eval_stage_values(K, &x, &u, &mut parts);
            assert_eq!(complete, p.beyond_taylor2());
            assert_eq!(parts.f, whole.f);
            assert_eq!(parts.cost.to_bits(), whole.cost.to_bits());
            assert_eq!(parts.g, whole.g);
            if !complete {
                split_seen = true;
                assert_ne!(
                    eval_bits(&parts),
                    eval_bits(&whole),
                    "derivatives left stale"
                );
                p.eval_stage_derivatives(K, &x, &u, &mut parts);
            }
            assert_eq!(eval_bits(&parts), eval_bits(&whole));
        }
    }
    assert!(split_seen);
}

/// ∂f, ∇ℓ and ∂g of `p` at stage K against central differences of step `h` at 50 random points.
fn check_first_derivatives(p: &impl Ocp, h: f64, seed: &mut u64) {
    for _ in 0..50 {
        let (x, u) = random_point(seed);
        let z = join(&x, &u);
        let m = p.stage_constraint_count(K);
        let mut e = StageEval::new(m);
        p.eval_stage(K, &x, &u, &mut e);
        for j in 0..8 {
            let mut zp = z;
            let mut zm = z;
            zp[j] += h;
            zm[j] -= h;
            let (xp, up) = split(&zp);
            let (xm, um) = split(&zm);
            let mut ep = StageEval::new(m);
            let mut em = StageEval::new(m);
            p.eval_stage(K, &xp, &up, &mut ep);
            p.eval_stage(K, &xm, &um, &mut em);
            for i in 0..5 {
                close(
                    e.jf[(i, j)],
                    (ep.f[i] - em.f[i]) / (2.0 * h),
                    &format!("df{i}/dz{j}"),
                );
            }
            close(
                e.grad[j],
                (ep.cost - em.cost) / (2.0 * h),
                &format!("dl/dz{j}"),
            );
            for i in 0..m {
                close(
                    e.jg[i][j],
                    (ep.g[i] - em.g[i]) / (2.0 * h),
                    &format!("dg{i}/dz{j}"),
                );
            }
        }
    }
}

#[test]
fn first_derivatives_match_central_differences() {
    let mut seed = 11;
    for p in problems() {
        check_first_derivatives(&p, 1e-6, &mut seed);
        for _ in 0..50 {
            let (x, u) = random_point(&mut seed);
            let mut e = StageEval::new(p.stage_constraint_count(K));
            p.eval_stage(K, &x, &u, &mut e);
            // The dynamics agree with the model's full step.
            let full = p.robot().advance(
                &[x[0], x[1], x[2], 0.0, 0.0, x[3], x[4]],
                [u[0], u[1]],
                u[2],
                p.spec().discretization,
            );
            for (i, fi) in [0, 1, 2, 5, 6].into_iter().enumerate() {
                close(e.f[i], full[fi], "f vs model");
            }
        }
    }
}

/// The stage Hessian of `p`'s Lagrangian against central differences of step `h` of its
/// gradient.
fn check_hessian(p: &impl Ocp, h: f64, seed: &mut u64) {
    for _ in 0..50 {
        let (x, u) = random_point(seed);
        let lambda = VecX::from_fn(|_, _| 2.0 * lcg(seed) - 1.0);
        let m = p.stage_constraint_count(K);
        let y: Vec<f64> = (0..m).map(|_| 2.0 * lcg(seed) - 1.0).collect();
        let sigma = 0.5 + lcg(seed);
        let mut hess = HessZ::zeros();
        let mut at = StageEval::new(m);
        p.eval_stage(K, &x, &u, &mut at);
        p.stage_hessian(K, &x, &u, &at, sigma, &lambda, &y, &mut hess);
        let grad = |z: &VecZ| {
            let (x, u) = split(z);
            let mut e = StageEval::new(m);
            p.eval_stage(K, &x, &u, &mut e);
            let mut g = e.grad * sigma + e.jf.transpose() * lambda;
            for (row, yi) in e.jg.iter().zip(&y) {
                g += row * *yi;
            }
            g
        };
        let z = join(&x, &u);
        for j in 0..8 {
            let mut zp = z;
            let mut zm = z;
            zp[j] += h;
            zm[j] -= h;
            let col = (grad(&zp) - grad(&zm)) / (2.0 * h);
            for i in 0..8 {
                close(hess[(i, j)], col[i], &format!("H[{i},{j}]"));
            }
        }
    }
}

#[test]
fn hessian_matches_central_differences_of_gradient() {
    let mut seed = 5;
    for p in problems() {
        check_hessian(&p, 1e-5, &mut seed);
    }
}

/// Problems of robots far from the preset, which the solver sees scaled.
fn small_and_heavy() -> Vec<Problem> {
    let small = RobotParams {
        wheel_radius: 0.033,
        half_width: 0.08,
        mass_offset: 0.01,
        body_mass: 1.2,
        wheel_mass: 0.06,
        body_inertia: 0.004,
        wheel_inertia: 3e-5,
        motor_inertia: 1.5e-5,
    };
    let heavy = RobotParams {
        wheel_radius: 0.3,
        half_width: 0.5,
        mass_offset: 0.1,
        body_mass: 400.0,
        wheel_mass: 20.0,
        body_inertia: 60.0,
        wheel_inertia: 0.9,
        motor_inertia: 0.45,
    };
    [(small, 0.1), (heavy, 40.0)]
        .into_iter()
        .flat_map(|(robot, torque)| {
            [Discretization::Exact, Discretization::Taylor2].map(|discretization| {
                let spec = ProblemSpec {
                    robot,
                    torque: Interval {
                        min: -torque,
                        max: torque,
                    },
                    discretization,
                    ..Default::default()
                };
                Problem::new(spec).unwrap()
            })
        })
        .collect()
}

#[test]
fn scaled_problems_match_central_differences_and_split_evaluations() {
    let mut seed = 17;
    assert!(problems()[0].scaling().is_none());
    for p in small_and_heavy() {
        let s = p.scaling().expect("a robot unlike the preset is scaled");
        let scaled = crate::solver::scaling::Scaled::new(&p, s);
        // The scaled costs are large: a longer step keeps rounding below the tolerance.
        check_first_derivatives(&scaled, 1e-5, &mut seed);
        check_hessian(&scaled, 1e-4, &mut seed);
        for _ in 0..20 {
            let (x, u) = random_point(&mut seed);
            let m = scaled.stage_constraint_count(K);
            let (mut whole, mut parts) = (StageEval::new(m), StageEval::new(m));
            scaled.eval_stage(K, &x, &u, &mut whole);
            if !scaled.eval_stage_values(K, &x, &u, &mut parts) {
                scaled.eval_stage_derivatives(K, &x, &u, &mut parts);
            }
            assert_eq!(eval_bits(&whole), eval_bits(&parts));
        }
    }
}

#[test]
fn terminal_jacobian_matches_values() {
    let p = &problems()[0];
    let mut e = TerminalEval {
        g: vec![0.0; 2],
        jg: vec![VecX::zeros(); 2],
    };
    let x = VecX::new(1.0, 2.0, 3.0, 0.4, -0.2);
    p.eval_terminal(&x, &mut e);
    let [v, w] = p.robot().body_velocity(0.4, -0.2);
    assert_eq!(e.g, vec![v, w]);
    assert!((e.jg[0].dot(&x) - v).abs() < 1e-15 && (e.jg[1].dot(&x) - w).abs() < 1e-15);
}

#[test]
fn validation_names_every_bad_field() {
    let spec = ProblemSpec {
        steps: 0,
        sampling_period: Interval { min: 3.0, max: 2.0 },
        tol_position: 0.0,
        energy_weight: f64::NAN,
        robot: RobotParams {
            body_mass: -1.0,
            ..Default::default()
        },
        ..Default::default()
    };
    let err = Problem::new(spec).unwrap_err();
    let fields: Vec<Field> = err.errors.iter().map(|e| e.field).collect();
    for f in [
        Field::Steps,
        Field::Interval(IntervalField::SamplingPeriod, End::Min),
        Field::TolPosition,
        Field::EnergyWeight,
        Field::Robot(crate::model::RobotField::BodyMass),
    ] {
        assert!(fields.contains(&f), "{f} missing from {fields:?}");
    }
}
