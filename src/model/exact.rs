//! The exact step under constant wheel accelerations. Over a stretch of length τ from wheel speeds
//! (v_R, v_L) under (u_R, u_L) the speed v(t) = r/2 (v_R + v_L + t (u_R + u_L)) is linear and the
//! turn ψ(t) = r/(2b) (t (v_R − v_L) + t²/2 (u_R − u_L)) quadratic, so only the position change
//! A = ∫₀^τ v(t) e^{iψ(t)} dt, in the frame of the heading at the start, needs a quadrature:
//! Gauss–Legendre with as many nodes as the stretch's turn needs, and its first and second
//! derivatives over q = (v_R, v_L, u_R, u_L, τ) as sums at the same nodes.
// The rules' nodes and weights are written to 20 digits, as computed; the compiler rounds them.
#![allow(clippy::excessive_precision)]
use super::Robot;
use crate::jet::Scalar;

/// Gauss–Legendre rules on [0, 1] as (node, weight).
const GL3: [(f64, f64); 3] = [
    (0.112_701_665_379_258_31, 0.277_777_777_777_777_78),
    (0.5, 0.444_444_444_444_444_44),
    (0.887_298_334_620_741_69, 0.277_777_777_777_777_78),
];
const GL4: [(f64, f64); 4] = [
    (0.069_431_844_202_973_712, 0.173_927_422_568_726_93),
    (0.330_009_478_207_571_87, 0.326_072_577_431_273_07),
    (0.669_990_521_792_428_13, 0.326_072_577_431_273_07),
    (0.930_568_155_797_026_29, 0.173_927_422_568_726_93),
];
const GL5: [(f64, f64); 5] = [
    (0.046_910_077_030_668_004, 0.118_463_442_528_094_54),
    (0.230_765_344_947_158_45, 0.239_314_335_249_683_23),
    (0.5, 0.284_444_444_444_444_44),
    (0.769_234_655_052_841_55, 0.239_314_335_249_683_23),
    (0.953_089_922_969_331_996, 0.118_463_442_528_094_54),
];
const GL6: [(f64, f64); 6] = [
    (0.033_765_242_898_423_986, 0.085_662_246_189_585_173),
    (0.169_395_306_766_867_74, 0.180_380_786_524_069_30),
    (0.380_690_406_958_401_55, 0.233_956_967_286_345_52),
    (0.619_309_593_041_598_45, 0.233_956_967_286_345_52),
    (0.830_604_693_233_132_26, 0.180_380_786_524_069_30),
    (0.966_234_757_101_576_01, 0.085_662_246_189_585_173),
];
const GL8: [(f64, f64); 8] = [
    (0.019_855_071_751_231_884, 0.050_614_268_145_188_130),
    (0.101_666_761_293_186_63, 0.111_190_517_226_687_24),
    (0.237_233_795_041_835_51, 0.156_853_322_938_943_64),
    (0.408_282_678_752_175_10, 0.181_341_891_689_180_99),
    (0.591_717_321_247_824_90, 0.181_341_891_689_180_99),
    (0.762_766_204_958_164_49, 0.156_853_322_938_943_64),
    (0.898_333_238_706_813_37, 0.111_190_517_226_687_24),
    (0.980_144_928_248_768_12, 0.050_614_268_145_188_130),
];

/// A quadrature rule on [0, 1] as (node, weight) pairs.
type Rule = &'static [(f64, f64)];

/// How accurately a quadrature integrates a stretch, relative to the stretch's length: the value
/// to 1e-13, its gradient to 1e-11 (far below the solver's tolerances), its Hessian to 1e-8
/// (which only shapes the Newton step).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Accuracy {
    /// 1e-13 of the length.
    Value,
    /// 1e-11 of the length.
    Gradient,
    /// 1e-8 of the length.
    Hessian,
}

/// Each rule with the largest turn bound (rad) at which it meets each [`Accuracy`], with a fifth
/// to spare (measured against 30-digit quadrature over random speeds and turns, docs/tuning.md).
const RULES: [(Rule, [f64; 3]); 5] = [
    (&GL3, [1.0e-3, 5.0e-3, 5.0e-2]),
    (&GL4, [1.6e-2, 5.3e-2, 0.3]),
    (&GL5, [8.5e-2, 0.21, 0.85]),
    (&GL6, [0.26, 0.57, 1.8]),
    (&GL8, [1.1, 2.0, 4.8]),
];

/// Most panels of the 8-node rule for one stretch: 64, enough for a turn of 70 rad (eleven turns
/// of the robot within one period), so that an absurd iterate cannot make one evaluation costly.
pub const MAX_PANELS: usize = 64;

/// Equal panels and the rule per panel for a stretch whose turn bound is `turn` (rad).
#[inline]
pub fn rule_for(turn: f64, accuracy: Accuracy) -> (usize, Rule) {
    let tier = accuracy as usize;
    for (rule, most) in RULES {
        if turn <= most[tier] {
            return (1, rule);
        }
    }
    let most = RULES[RULES.len() - 1].1[tier];
    let panels = (turn / most).ceil();
    let panels = if panels < MAX_PANELS as f64 {
        panels as usize
    } else {
        MAX_PANELS
    };
    (panels, &GL8)
}

/// The variables of a stretch: (v_R, v_L, u_R, u_L, τ).
pub type Stretch = [f64; 5];

impl Robot {
    /// A bound on how far a stretch turns the heading: τ max |ψ'| (ψ' is linear in t, so its
    /// largest size is at an end).
    #[inline]
    pub(super) fn turn_bound(&self, diff: f64, udiff: f64, tau: f64) -> f64 {
        let k = self.r() / (2.0 * self.b());
        tau.abs() * k * diff.abs().max((diff + tau * udiff).abs())
    }

    /// The position change A = (along, across) over the stretch (v_R, v_L, u_R, u_L, τ), in the
    /// frame of the heading at its start, for any [`Scalar`] (the obstacle checks of a
    /// re-simulation; jets of it check the hand-written derivatives).
    #[allow(clippy::too_many_arguments)]
    pub fn swept<S: Scalar>(
        &self,
        vr: S,
        vl: S,
        ur: S,
        ul: S,
        tau: S,
        accuracy: Accuracy,
    ) -> [S; 2] {
        let (c, k) = (self.r() / 2.0, self.r() / (2.0 * self.b()));
        let (sum, diff, usum, udiff) = (vr + vl, vr - vl, ur + ul, ur - ul);
        let turn = self.turn_bound(diff.value(), udiff.value(), tau.value());
        let (panels, rule) = rule_for(turn, accuracy);
        let mut a = [S::cst(0.0), S::cst(0.0)];
        for p in 0..panels {
            for &(node, weight) in rule {
                let sigma = (p as f64 + node) / panels as f64;
                let t = tau.scale(sigma);
                let v = (sum + t * usum).scale(c);
                let psi = (t * (diff + (t * udiff).scale(0.5))).scale(k);
                let (s, co) = psi.sin_cos();
                let wv = (tau * v).scale(weight / panels as f64);
                a[0] = a[0] + wv * co;
                a[1] = a[1] + wv * s;
            }
        }
        a
    }

    /// [`Robot::swept`] in f64 to [`Accuracy::Value`], the position rows' values.
    #[inline(always)]
    pub fn swept_value(&self, q: &Stretch) -> [f64; 2] {
        self.swept_value_to(q, Accuracy::Value)
    }

    /// [`Robot::swept`] in f64 to `accuracy`: to [`Accuracy::Gradient`], the same bit for bit as
    /// the value [`Robot::swept_gradient`] gives.
    #[inline(always)]
    pub fn swept_value_to(&self, q: &Stretch, accuracy: Accuracy) -> [f64; 2] {
        let m = self.moments::<0>(q, accuracy);
        [m.q[0].0 * q[4], m.q[0].1 * q[4]]
    }

    /// [`Robot::swept`] and its gradient over q, both to [`Accuracy::Gradient`].
    #[inline(always)]
    pub fn swept_gradient(&self, q: &Stretch) -> ([f64; 2], [[f64; 5]; 2]) {
        let m = self.moments::<1>(q, Accuracy::Gradient);
        let g = m.gradient(q);
        let mut out = [[0.0; 5]; 2];
        for (j, gj) in unprime(&g).into_iter().enumerate() {
            out[0][j] = gj.0;
            out[1][j] = gj.1;
        }
        ([m.q[0].0 * q[4], m.q[0].1 * q[4]], out)
    }

    /// For a complex weight w, to [`Accuracy::Hessian`]: w A, w ∇A and the upper triangle of
    /// Re(w ∇²A), everything the Hessian of Re(w A) over the stage needs.
    #[inline(always)]
    pub fn swept_weighted(&self, q: &Stretch, w: [f64; 2]) -> Weighted {
        let mut m = self.moments::<2>(q, Accuracy::Hessian);
        let w = C(w[0], w[1]);
        for p in m.p.iter_mut() {
            *p = p.mul(w);
        }
        for v in m.q.iter_mut() {
            *v = v.mul(w);
        }
        let grad = unprime(&m.gradient(q)).map(|g| [g.0, g.1]);
        Weighted {
            value: [m.q[0].0 * q[4], m.q[0].1 * q[4]],
            grad,
            hess: m.curvature(q),
        }
    }

    /// The moments p_m = Σ ω σ^m e^{iψ} and q_m = Σ ω σ^m v e^{iψ} over the nodes of the rule
    /// for `accuracy`, σ a node's fraction of the stretch and ω its weight, as far as the
    /// derivatives of `ORDER` need them: q₀; p₀, p₁, q₀…q₂; p₀…p₃, q₀…q₄.
    #[inline(always)]
    fn moments<const ORDER: u8>(&self, q: &Stretch, accuracy: Accuracy) -> Moments {
        let [vr, vl, ur, ul, tau] = *q;
        let (c, k) = (self.r() / 2.0, self.r() / (2.0 * self.b()));
        let (sum, d, us, e) = (vr + vl, vr - vl, ur + ul, ur - ul);
        let (panels, rule) = rule_for(self.turn_bound(d, e, tau), accuracy);
        let inv = 1.0 / panels as f64;
        let mut m = Moments {
            p: [C::ZERO; 4],
            q: [C::ZERO; 5],
            c,
            k,
        };
        if panels == 1 {
            // One panel: as many lanes as nodes, so that no lane computes an unused sine.
            let stretch = (sum, d, us, e, tau);
            match rule.len() {
                3 => m.one_panel::<ORDER, 3>(rule, stretch),
                4 => m.one_panel::<ORDER, 4>(rule, stretch),
                5 => m.one_panel::<ORDER, 5>(rule, stretch),
                6 => m.one_panel::<ORDER, 6>(rule, stretch),
                _ => m.one_panel::<ORDER, LANES>(rule, stretch),
            }
            return m;
        }
        for p in 0..panels {
            for &(at, weight) in rule {
                let sigma = (p as f64 + at) * inv;
                let t = tau * sigma;
                let v = c * (sum + t * us);
                let psi = k * t * (d + 0.5 * t * e);
                m.add::<ORDER>(sigma, v, psi.sin_cos(), weight * inv);
            }
        }
        m
    }
}

/// The moments of [`Robot::moments`] (possibly times a weight) with the robot's c = r/2 and
/// k = r/(2b). The derivatives of A are sums of them over (S, D, U, E, τ), the sums and
/// differences of the speeds and accelerations: A = τ q₀, ∂A/∂S = c τ p₀, ∂A/∂D = i k τ² q₁, ….
pub(super) struct Moments {
    pub(super) p: [C; 4],
    pub(super) q: [C; 5],
    pub(super) c: f64,
    pub(super) k: f64,
}

impl Moments {
    /// Adds the nodes of a one-panel `rule` of `L` nodes over the stretch (S, D, U, E, τ): the
    /// nodes' turns first, then their sines and cosines side by side in wide registers (the same
    /// polynomials, lane by lane), then the sums in node order.
    #[inline(always)]
    fn one_panel<const ORDER: u8, const L: usize>(
        &mut self,
        rule: Rule,
        (sum, d, us, e, tau): (f64, f64, f64, f64, f64),
    ) {
        let (c, k) = (self.c, self.k);
        let (mut sigma, mut v, mut psi) = ([0.0; L], [0.0; L], [0.0; L]);
        for (j, &(at, _)) in rule.iter().take(L).enumerate() {
            sigma[j] = at;
            let t = tau * sigma[j];
            v[j] = c * (sum + t * us);
            psi[j] = k * t * (d + 0.5 * t * e);
        }
        if psi.iter().all(|x| x.abs() <= SMALL) {
            let (sn, co) = small_sin_cos_lanes(&psi);
            for (j, &(_, weight)) in rule.iter().take(L).enumerate() {
                self.add::<ORDER>(sigma[j], v[j], (sn[j], co[j]), weight);
            }
        } else {
            for (j, &(_, weight)) in rule.iter().take(L).enumerate() {
                self.add::<ORDER>(sigma[j], v[j], small_sin_cos(psi[j]), weight);
            }
        }
    }

    /// Adds a node at fraction `sigma` with speed `v`, (sin ψ, cos ψ) and weight `weight`.
    #[inline(always)]
    fn add<const ORDER: u8>(&mut self, sigma: f64, v: f64, (sn, co): (f64, f64), weight: f64) {
        let (np, nq) = match ORDER {
            0 => (0, 1),
            1 => (2, 3),
            _ => (4, 5),
        };
        let ew = C(co, sn).scale(weight);
        let mut sp = 1.0;
        for j in 0..nq {
            if j < np {
                self.p[j] = self.p[j].add(ew.scale(sp));
            }
            self.q[j] = self.q[j].add(ew.scale(v * sp));
            sp *= sigma;
        }
    }

    /// ∇A over (S, D, U, E, τ).
    #[inline(always)]
    pub(super) fn gradient(&self, q: &Stretch) -> [C; 5] {
        let (p, m, c, k) = (&self.p, &self.q, self.c, self.k);
        let [vr, vl, ur, ul, tau] = *q;
        let (d, us, e) = (vr - vl, ur + ul, ur - ul);
        let t2 = tau * tau;
        [
            p[0].scale(c * tau),
            m[1].scale(k * t2).i(),
            p[1].scale(c * t2),
            m[2].scale(0.5 * k * t2 * tau).i(),
            m[0].add(p[1].scale(c * us * tau))
                .add(m[1].scale(k * d * tau).add(m[2].scale(k * e * t2)).i()),
        ]
    }

    /// The upper triangle of Re ∇²A over q, from the Hessian over (S, D, U, E, τ), whose
    /// (S, S), (S, U) and (U, U) entries are zero.
    #[inline(always)]
    fn curvature(&self, q: &Stretch) -> [[f64; 5]; 5] {
        let (c, k) = (self.c, self.k);
        let re = |z: C| z.0;
        let im = |z: C| z.1;
        let (pr, pi) = (self.p.map(re), self.p.map(im));
        let (qr, qi) = (self.q.map(re), self.q.map(im));
        let [vr, vl, ur, ul, tau] = *q;
        let (d, us, e) = (vr - vl, ur + ul, ur - ul);
        let (t2, ck, k2) = (tau * tau, c * k, k * k);
        let (t3, te) = (t2 * tau, tau * e);
        let t4 = t3 * tau;
        let h01 = -ck * t2 * pi[1];
        let h03 = -0.5 * ck * t3 * pi[2];
        let h04 = c * pr[0] - ck * tau * (d * pi[1] + te * pi[2]);
        let h11 = -k2 * t3 * qr[2];
        let h12 = -ck * t3 * pi[2];
        let h13 = -0.5 * k2 * t4 * qr[3];
        let h14 =
            -k2 * t2 * (d * qr[2] + te * qr[3]) - (ck * us * t2 * pi[2] + 2.0 * k * tau * qi[1]);
        let h23 = -0.5 * ck * t4 * pi[3];
        let h24 = 2.0 * c * tau * pr[1] - ck * t2 * (d * pi[2] + te * pi[3]);
        let h33 = -0.25 * k2 * t4 * tau * qr[4];
        let h34 = -0.5 * k2 * t3 * (d * qr[3] + te * qr[4])
            - (0.5 * ck * us * t3 * pi[3] + 1.5 * k * t2 * qi[2]);
        let h44 = -k2 * tau * (d * d * qr[2] + 2.0 * d * te * qr[3] + te * te * qr[4])
            + 2.0 * c * us * pr[1]
            - (2.0 * ck * us * tau * (d * pi[2] + te * pi[3])
                + k * te * qi[2]
                + 2.0 * k * (d * qi[1] + te * qi[2]));
        // ∂/∂v_R = ∂_S + ∂_D, ∂/∂v_L = ∂_S − ∂_D, ∂/∂u_R = ∂_U + ∂_E, ∂/∂u_L = ∂_U − ∂_E.
        [
            [
                2.0 * h01 + h11,
                -h11,
                h03 + h12 + h13,
                -h03 + h12 - h13,
                h04 + h14,
            ],
            [
                0.0,
                -2.0 * h01 + h11,
                h03 - h12 - h13,
                -h03 - h12 + h13,
                h04 - h14,
            ],
            [0.0, 0.0, 2.0 * h23 + h33, -h33, h24 + h34],
            [0.0, 0.0, 0.0, -2.0 * h23 + h33, h24 - h34],
            [0.0, 0.0, 0.0, 0.0, h44],
        ]
    }
}

/// The output of [`Robot::swept_weighted`] for a weight w.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Weighted {
    /// w A as (Re, Im).
    pub value: [f64; 2],
    /// w ∂A/∂q_j as (Re, Im).
    pub grad: [[f64; 2]; 5],
    /// Re(w ∇²A), upper triangle.
    pub hess: [[f64; 5]; 5],
}

/// A complex number (re, im).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(super) struct C(pub(super) f64, pub(super) f64);

impl C {
    pub(super) const ZERO: C = C(0.0, 0.0);
    #[inline(always)]
    pub(super) fn add(self, o: C) -> C {
        C(self.0 + o.0, self.1 + o.1)
    }
    #[inline(always)]
    pub(super) fn scale(self, k: f64) -> C {
        C(self.0 * k, self.1 * k)
    }
    #[inline(always)]
    fn mul(self, o: C) -> C {
        C(self.0 * o.0 - self.1 * o.1, self.0 * o.1 + self.1 * o.0)
    }
    /// i times self.
    #[inline(always)]
    fn i(self) -> C {
        C(-self.1, self.0)
    }
}

/// A gradient over (S, D, U, E, τ) as one over q.
#[inline(always)]
pub(super) fn unprime(g: &[C; 5]) -> [C; 5] {
    [
        g[0].add(g[1]),
        g[0].add(g[1].scale(-1.0)),
        g[2].add(g[3]),
        g[2].add(g[3].scale(-1.0)),
        g[4],
    ]
}

/// Largest argument of the sine and cosine polynomials ([`small_sin_cos`]).
pub(super) const SMALL: f64 = 1.2;

/// The most nodes of one panel.
const LANES: usize = 8;

/// (sin x, cos x) for |x| ≤ [`SMALL`] by their Taylor polynomials to degree 19 and 18, within
/// 2e-17; larger arguments go to the library.
#[inline(always)]
pub(super) fn small_sin_cos(x: f64) -> (f64, f64) {
    if x.abs() > SMALL {
        return x.sin_cos();
    }
    let ([s], [c]) = small_sin_cos_lanes(&[x]);
    (s, c)
}

/// The polynomials of [`small_sin_cos`] for every lane, all within [`SMALL`]: the same
/// operations lane by lane, so the same values bit for bit, in loops the compiler widens.
#[inline(always)]
pub(super) fn small_sin_cos_lanes<const L: usize>(x: &[f64; L]) -> ([f64; L], [f64; L]) {
    let mut x2 = [0.0; L];
    for j in 0..L {
        x2[j] = x[j] * x[j];
    }
    let mut s = [SIN_TERMS[9]; L];
    let mut c = [COS_TERMS[9]; L];
    for n in (0..9).rev() {
        let (a, b) = (SIN_TERMS[n], COS_TERMS[n]);
        for j in 0..L {
            s[j] = a - x2[j] * s[j];
        }
        for j in 0..L {
            c[j] = b - x2[j] * c[j];
        }
    }
    for j in 0..L {
        s[j] *= x[j];
    }
    (s, c)
}

/// 1/(2n+1)! and 1/(2n)! for n = 0..9: the sine's and cosine's Taylor coefficients in size.
const SIN_TERMS: [f64; 10] = [
    1.0,
    1.0 / 6.0,
    1.0 / 120.0,
    1.0 / 5040.0,
    1.0 / 362_880.0,
    1.0 / 39_916_800.0,
    1.0 / 6_227_020_800.0,
    1.0 / 1_307_674_368_000.0,
    1.0 / 355_687_428_096_000.0,
    1.0 / 121_645_100_408_832_000.0,
];
const COS_TERMS: [f64; 10] = [
    1.0,
    1.0 / 2.0,
    1.0 / 24.0,
    1.0 / 720.0,
    1.0 / 40_320.0,
    1.0 / 3_628_800.0,
    1.0 / 479_001_600.0,
    1.0 / 87_178_291_200.0,
    1.0 / 20_922_789_888_000.0,
    1.0 / 6_402_373_705_728_000.0,
];

#[cfg(test)]
mod tests {
    use super::*;
    use crate::jet::Jet;
    use crate::model::RobotParams;

    fn lcg(seed: &mut u64) -> f64 {
        *seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((*seed >> 11) as f64) / ((1u64 << 53) as f64)
    }

    /// A stretch integrated by 20 000 midpoint-corrected Simpson panels.
    fn reference(robot: &Robot, q: &Stretch) -> [f64; 2] {
        let [vr, vl, ur, ul, tau] = *q;
        let (c, k) = (robot.r() / 2.0, robot.r() / (2.0 * robot.b()));
        let f = |t: f64| {
            let v = c * (vr + vl + t * (ur + ul));
            let psi = k * (t * (vr - vl) + t * t / 2.0 * (ur - ul));
            [v * psi.cos(), v * psi.sin()]
        };
        let n = 20_000;
        let h = tau / n as f64;
        let mut a = [0.0; 2];
        for i in 0..n {
            let t0 = i as f64 * h;
            let (l, m, r) = (f(t0), f(t0 + h / 2.0), f(t0 + h));
            for j in 0..2 {
                a[j] += h / 6.0 * (l[j] + 4.0 * m[j] + r[j]);
            }
        }
        a
    }

    fn random_stretch(seed: &mut u64, scale: f64) -> Stretch {
        let mut q = [0.0; 5];
        for v in q.iter_mut().take(4) {
            *v = scale * (4.0 * lcg(seed) - 2.0);
        }
        q[4] = 0.01 + 9.99 * lcg(seed);
        q
    }

    #[test]
    fn the_quadrature_integrates_any_turn_to_within_1e_12_of_the_length() {
        let robot = Robot::new(RobotParams::default());
        let mut seed = 3;
        for scale in [1e-3, 0.1, 1.0, 5.0] {
            for _ in 0..40 {
                let q = random_stretch(&mut seed, scale);
                let a = robot.swept_value(&q);
                let r = reference(&robot, &q);
                let c = robot.r() / 2.0;
                let length = q[4]
                    * c
                    * (q[0] + q[1])
                        .abs()
                        .max((q[0] + q[1] + q[4] * (q[2] + q[3])).abs());
                let err = (a[0] - r[0]).hypot(a[1] - r[1]);
                assert!(
                    err <= 1e-12 * length.max(1e-3),
                    "{q:?}: {a:?} against {r:?}"
                );
                let g = robot.swept(q[0], q[1], q[2], q[3], q[4], Accuracy::Value);
                assert!((g[0] - a[0]).abs() <= 1e-14 * (1.0 + length));
            }
        }
    }

    #[test]
    fn hand_derivatives_equal_the_jets_of_the_same_quadrature() {
        let robot = Robot::new(RobotParams::default());
        let mut seed = 9;
        for scale in [0.05, 1.0, 4.0] {
            for _ in 0..60 {
                let q = random_stretch(&mut seed, scale);
                let w = [2.0 * lcg(&mut seed) - 1.0, 2.0 * lcg(&mut seed) - 1.0];
                let (a, g) = robot.swept_gradient(&q);
                let weighted = robot.swept_weighted(&q, w);
                let j: [Jet; 5] = std::array::from_fn(|i| Jet::var(q[i], i));
                let jets1 = robot.swept(j[0], j[1], j[2], j[3], j[4], Accuracy::Gradient);
                let jets2 = robot.swept(j[0], j[1], j[2], j[3], j[4], Accuracy::Hessian);
                let tol = |x: f64| 1e-10 * (1.0 + x.abs());
                let close = |x: f64, want: f64, what: &str| {
                    assert!(
                        (x - want).abs() <= tol(want),
                        "{what} at {q:?}: {x} against {want}"
                    )
                };
                // Re and Im of w z for z = (re, im).
                let times_w = |re: f64, im: f64| [w[0] * re - w[1] * im, w[0] * im + w[1] * re];
                for c in 0..2 {
                    close(a[c], jets1[c].v, "value");
                    close(weighted.value[c], times_w(jets2[0].v, jets2[1].v)[c], "w A");
                    for (i, gi) in g[c].iter().enumerate() {
                        close(*gi, jets1[c].g[i], "gradient");
                        let want = times_w(jets2[0].g[i], jets2[1].g[i])[c];
                        close(weighted.grad[i][c], want, "w gradient");
                    }
                }
                for i in 0..5 {
                    for k in i..5 {
                        let want = times_w(jets2[0].hess(i, k), jets2[1].hess(i, k))[0];
                        close(weighted.hess[i][k], want, "Re w hessian");
                    }
                }
            }
        }
    }

    #[test]
    fn the_small_angle_sine_and_cosine_agree_with_the_library() {
        for i in 0..=2400 {
            let x = -1.2 + i as f64 * 1e-3;
            let (s, c) = small_sin_cos(x);
            assert!(
                (s - x.sin()).abs() <= 4e-16 && (c - x.cos()).abs() <= 4e-16,
                "{x}"
            );
        }
    }

    #[test]
    fn the_sines_and_cosines_of_a_panel_equal_those_node_by_node() {
        let mut seed = 7;
        for _ in 0..500 {
            let x: [f64; LANES] = std::array::from_fn(|_| SMALL * (2.0 * lcg(&mut seed) - 1.0));
            let (s, c) = small_sin_cos_lanes(&x);
            for j in 0..LANES {
                let (sj, cj) = small_sin_cos(x[j]);
                assert_eq!(
                    (s[j].to_bits(), c[j].to_bits()),
                    (sj.to_bits(), cj.to_bits())
                );
            }
        }
    }
}
