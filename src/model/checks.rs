//! The exact step's position changes at the checkpoints of a stretch, the fractions j/M of it
//! (M = [`CHECKS_PER_PERIOD`]), from one set of nodes: e^{iψ} is interpolated at Gauss–Legendre
//! nodes and the interpolant's moments ∫₀ˢ σ^m P(σ) dσ are sums with weights computed once, so
//! all the checkpoints together cost one quadrature's sines and cosines.
use super::Robot;
use super::exact::{
    Accuracy, C, Moments, SMALL, Stretch, small_sin_cos, small_sin_cos_lanes, unprime,
};
use std::sync::OnceLock;

/// Checkpoints per period, j/M for j = 0..M (j = 0 is the period's start).
pub const CHECKS_PER_PERIOD: usize = 10;

/// The checkpoints inside a period, j = 1..M−1.
const INNER: usize = CHECKS_PER_PERIOD - 1;

/// The node counts of the interpolation (odd counts: an even one gains little on the odd one
/// below it) and the largest turn (rad) at which each meets [`Accuracy::Gradient`] at every
/// checkpoint, with a fifth to spare (measured by the ignored test `calibrate` against a
/// quadrature to [`Accuracy::Value`] per checkpoint); beyond the last, each has its own.
const NODES: [usize; 6] = [5, 7, 9, 11, 13, 15];
const TURNS: [f64; 6] = [3.9e-3, 4.3e-2, 0.21, 0.60, 1.15, 2.28];

/// The most nodes.
const MAX_NODES: usize = 15;

/// Moments of the interpolant kept per checkpoint: σ⁰…σ³ (the gradient's q₀…q₂ come from them).
const MOMENTS: usize = 4;

/// The nodes on [0, 1] of one node count, and per checkpoint j and moment m the weights
/// W[j][m][i] = s^{−(m+1)} ∫₀ˢ σ^m ℓ_i(σ) dσ (s = (j+1)/M, ℓ_i the Lagrange basis): the moment
/// of the checkpoint's own stretch, whose fraction σ' = σ/s.
struct Table {
    nodes: Vec<f64>,
    weights: [[Vec<f64>; MOMENTS]; INNER],
}

/// The Gauss–Legendre nodes and weights of `n` points on [0, 1], by Newton's method on P_n.
fn gauss_legendre(n: usize) -> Vec<(f64, f64)> {
    let mut out = Vec::with_capacity(n);
    for i in 0..n {
        let mut x = (std::f64::consts::PI * (i as f64 + 0.75) / (n as f64 + 0.5)).cos();
        let mut dp = 1.0;
        for _ in 0..100 {
            let (mut p0, mut p1) = (1.0, x);
            for k in 2..=n {
                let p2 = ((2 * k - 1) as f64 * x * p1 - (k - 1) as f64 * p0) / k as f64;
                (p0, p1) = (p1, p2);
            }
            dp = n as f64 * (x * p1 - p0) / (x * x - 1.0);
            let dx = p1 / dp;
            x -= dx;
            if dx.abs() < 1e-16 {
                break;
            }
        }
        out.push((0.5 * (1.0 - x), 1.0 / ((1.0 - x * x) * dp * dp)));
    }
    out.sort_by(|a, b| a.0.total_cmp(&b.0));
    out
}

impl Table {
    fn new(n: usize) -> Self {
        let nodes: Vec<f64> = gauss_legendre(n).into_iter().map(|(x, _)| x).collect();
        // ∫₀ˢ σ^m ℓ_i has degree n − 1 + m: a rule of n/2 + MOMENTS points is exact for it.
        let rule = gauss_legendre(n / 2 + MOMENTS);
        let basis = |i: usize, x: f64| {
            (0..n)
                .filter(|&k| k != i)
                .map(|k| (x - nodes[k]) / (nodes[i] - nodes[k]))
                .product::<f64>()
        };
        let weights = std::array::from_fn(|j| {
            let s = (j + 1) as f64 / CHECKS_PER_PERIOD as f64;
            std::array::from_fn(|m| {
                (0..n)
                    .map(|i| {
                        let integral: f64 = rule
                            .iter()
                            .map(|&(x, w)| s * w * (s * x).powi(m as i32) * basis(i, s * x))
                            .sum();
                        integral / s.powi(m as i32 + 1)
                    })
                    .collect()
            })
        });
        Self { nodes, weights }
    }
}

fn tables() -> &'static [Table] {
    static TABLES: OnceLock<Vec<Table>> = OnceLock::new();
    TABLES.get_or_init(|| NODES.iter().map(|&n| Table::new(n)).collect())
}

/// A checkpoint's position change A (in the frame of the heading at the stretch's start) and,
/// when asked for, its gradient over the stretch's (v_R, v_L, u_R, u_L, τ) as (Re, Im) pairs.
pub type Check = ([f64; 2], [[f64; 2]; 5]);

/// e^{iψ} at the first `L` of `nodes` (fractions of the stretch), ψ = k t (D + t E / 2) at
/// t = τ σ, for `turns` = (τ, k, D, E): the sines and cosines side by side in wide registers
/// where every turn is small, the same values bit for bit as node by node.
#[inline(always)]
fn turned_nodes<const L: usize>(
    nodes: &[f64],
    (tau, k, d, e): (f64, f64, f64, f64),
    exp: &mut [C; MAX_NODES],
) {
    let mut psi = [0.0; L];
    for (p, &sigma) in psi.iter_mut().zip(nodes) {
        let t = tau * sigma;
        *p = k * t * (d + 0.5 * t * e);
    }
    if psi.iter().all(|x| x.abs() <= SMALL) {
        let (sn, co) = small_sin_cos_lanes(&psi);
        for (z, (s, c)) in exp.iter_mut().zip(sn.iter().zip(&co)) {
            *z = C(*c, *s);
        }
    } else {
        for (z, &p) in exp.iter_mut().zip(&psi) {
            let (sn, co) = small_sin_cos(p);
            *z = C(co, sn);
        }
    }
}

impl Robot {
    /// The position change at each checkpoint j/M of the stretch `q`, j = 1..M−1, to
    /// [`Accuracy::Gradient`], with its gradient over the checkpoint's own stretch
    /// (v_R, v_L, u_R, u_L, j/M τ) when `GRADIENT`; the values are the same bit for bit either way.
    #[inline(always)]
    pub fn swept_checks<const GRADIENT: bool>(&self, q: &Stretch) -> [Check; INNER] {
        let turn = self.turn_bound(q[0] - q[1], q[2] - q[3], q[4]);
        match TURNS.iter().position(|&most| turn <= most) {
            Some(at) => self.interpolated::<GRADIENT>(&tables()[at], q),
            None => self.swept_checks_one_by_one::<GRADIENT>(q),
        }
    }

    /// [`Robot::swept_checks`] by the interpolation at the nodes of `table`.
    #[inline(always)]
    fn interpolated<const GRADIENT: bool>(&self, table: &Table, q: &Stretch) -> [Check; INNER] {
        let [vr, vl, ur, ul, tau] = *q;
        let (c, k) = (self.r() / 2.0, self.r() / (2.0 * self.b()));
        let (sum, d, us, e) = (vr + vl, vr - vl, ur + ul, ur - ul);
        let n = table.nodes.len();
        let mut exp = [C::ZERO; MAX_NODES];
        let turns = (tau, k, d, e);
        match n {
            5 => turned_nodes::<5>(&table.nodes, turns, &mut exp),
            7 => turned_nodes::<7>(&table.nodes, turns, &mut exp),
            9 => turned_nodes::<9>(&table.nodes, turns, &mut exp),
            11 => turned_nodes::<11>(&table.nodes, turns, &mut exp),
            13 => turned_nodes::<13>(&table.nodes, turns, &mut exp),
            _ => turned_nodes::<MAX_NODES>(&table.nodes, turns, &mut exp),
        }
        // A plain loop rather than `std::array::from_fn`, whose helper is not inlined into the
        // AVX2 builds of the callers.
        let mut out = [([0.0; 2], [[0.0; 2]; 5]); INNER];
        for (j, check) in out.iter_mut().enumerate() {
            let s = (j + 1) as f64 / CHECKS_PER_PERIOD as f64;
            let part = s * tau;
            let w = &table.weights[j];
            let moments = if GRADIENT { MOMENTS } else { 2 };
            let mut p = [C::ZERO; MOMENTS];
            for (m, pm) in p.iter_mut().enumerate().take(moments) {
                for (z, &wi) in exp[..n].iter().zip(&w[m]) {
                    *pm = pm.add(z.scale(wi));
                }
            }
            // v is linear in σ, so q_m = c (S p_m + τ U p_{m+1}).
            let qm = |m: usize| p[m].scale(c * sum).add(p[m + 1].scale(c * part * us));
            let q0 = qm(0);
            let value = [q0.0 * part, q0.1 * part];
            if !GRADIENT {
                check.0 = value;
                continue;
            }
            let all = Moments {
                p,
                q: [q0, qm(1), qm(2), C::ZERO, C::ZERO],
                c,
                k,
            };
            let g = unprime(&all.gradient(&[vr, vl, ur, ul, part]));
            *check = (value, g.map(|z| [z.0, z.1]));
        }
        out
    }

    /// [`Robot::swept_checks`] by a quadrature per checkpoint, for turns beyond the tables.
    fn swept_checks_one_by_one<const GRADIENT: bool>(&self, q: &Stretch) -> [Check; INNER] {
        std::array::from_fn(|j| {
            let s = (j + 1) as f64 / CHECKS_PER_PERIOD as f64;
            let part = [q[0], q[1], q[2], q[3], q[4] * s];
            if GRADIENT {
                let (a, g) = self.swept_gradient(&part);
                (a, std::array::from_fn(|i| [g[0][i], g[1][i]]))
            } else {
                (
                    self.swept_value_to(&part, Accuracy::Gradient),
                    [[0.0; 2]; 5],
                )
            }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::RobotParams;

    #[test]
    fn the_gauss_legendre_rules_integrate_polynomials_to_their_degree() {
        for n in 1..=MAX_NODES {
            let rule = gauss_legendre(n);
            for deg in 0..2 * n {
                let got: f64 = rule.iter().map(|&(x, w)| w * x.powi(deg as i32)).sum();
                let want = 1.0 / (deg as f64 + 1.0);
                assert!((got - want).abs() < 1e-14, "n {n} degree {deg}: {got}");
            }
        }
    }

    fn lcg(seed: &mut u64) -> f64 {
        *seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((*seed >> 11) as f64) / ((1u64 << 53) as f64)
    }

    /// A random stretch of the preset robot that turns by `turn` (turn_bound).
    fn stretch_turning(robot: &Robot, seed: &mut u64, turn: f64) -> Stretch {
        loop {
            let mut q = [0.0; 5];
            for v in q.iter_mut().take(4) {
                *v = 4.0 * lcg(seed) - 2.0;
            }
            q[4] = 0.01 + 3.0 * lcg(seed);
            let t = robot.turn_bound(q[0] - q[1], q[2] - q[3], q[4]);
            if t > 1e-9 {
                // Speeds and accelerations scaled together scale the turn.
                q.iter_mut().take(4).for_each(|v| *v *= turn / t);
                return q;
            }
        }
    }

    /// Checkpoint j's stretch and its length bound (the larger end speed times τ).
    fn part(robot: &Robot, q: &Stretch, j: usize) -> (Stretch, f64) {
        let s = (j + 1) as f64 / CHECKS_PER_PERIOD as f64;
        let part = [q[0], q[1], q[2], q[3], q[4] * s];
        let c = robot.r() / 2.0;
        let speed = (q[0] + q[1])
            .abs()
            .max((q[0] + q[1] + part[4] * (q[2] + q[3])).abs());
        (part, part[4] * c * speed)
    }

    /// Each node count over the turns it serves (from the bound below it to its own), against a
    /// quadrature to [`Accuracy::Value`] per checkpoint.
    #[test]
    fn every_checkpoint_is_within_1e_11_of_its_length_up_to_each_node_counts_turn() {
        let robot = Robot::new(RobotParams::default());
        let mut seed = 11;
        for (at, &most) in TURNS.iter().enumerate() {
            let least = if at == 0 { 1e-6 } else { TURNS[at - 1] };
            for i in 0..300 {
                let turn = least + (most - least) * (i as f64 / 299.0);
                let q = stretch_turning(&robot, &mut seed, turn);
                let checks = robot.swept_checks::<false>(&q);
                for (j, (a, _)) in checks.iter().enumerate() {
                    let (part, len) = part(&robot, &q, j);
                    let r = robot.swept_value(&part);
                    let err = (a[0] - r[0]).hypot(a[1] - r[1]);
                    assert!(err <= 1e-11 * len.max(1e-6), "{q:?} check {j}: {err}");
                }
            }
        }
    }

    #[test]
    fn checkpoint_gradients_agree_with_each_checkpoints_quadrature() {
        let robot = Robot::new(RobotParams::default());
        let mut seed = 13;
        for i in 0..400 {
            // Turns up to 13 rad, past the last bound, where each checkpoint has its own quadrature.
            let turn = 1e-4 * 1.03f64.powi(i);
            let q = stretch_turning(&robot, &mut seed, turn);
            let with = robot.swept_checks::<true>(&q);
            let without = robot.swept_checks::<false>(&q);
            for (j, ((a, g), (b, _))) in with.iter().zip(&without).enumerate() {
                assert_eq!(a.map(f64::to_bits), b.map(f64::to_bits));
                let (part, len) = part(&robot, &q, j);
                let (_, want) = robot.swept_gradient(&part);
                for (v, gv) in g.iter().enumerate() {
                    for c in 0..2 {
                        let scale = 1.0 + want[c][v].abs() + len;
                        let err = (gv[c] - want[c][v]).abs();
                        assert!(err <= 1e-10 * scale, "{q:?} check {j} d/dq{v}: {err}");
                    }
                }
            }
        }
    }

    /// Prints, per node count, the largest turn (growing by 3%) at which every checkpoint
    /// stays within 1e-11 of its length: the measurement behind [`TURNS`].
    #[test]
    #[ignore]
    fn calibrate() {
        let robot = Robot::new(RobotParams::default());
        let mut seed = 5;
        for table in tables() {
            let mut largest = 0.0;
            for step in 0..=400 {
                let turn = 1e-4 * 1.03f64.powi(step);
                let mut worst: f64 = 0.0;
                for _ in 0..200 {
                    let q = stretch_turning(&robot, &mut seed, turn);
                    let checks = robot.interpolated::<false>(table, &q);
                    for (j, (a, _)) in checks.iter().enumerate() {
                        let (part, len) = part(&robot, &q, j);
                        let r = robot.swept_value(&part);
                        worst = worst.max((a[0] - r[0]).hypot(a[1] - r[1]) / len.max(1e-6));
                    }
                }
                if worst > 1e-11 {
                    break;
                }
                largest = turn;
            }
            println!("{} nodes: largest turn {largest:.3e}", table.nodes.len());
        }
    }
}
