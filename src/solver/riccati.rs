//! Riccati recursion for the equality-constrained QP of one Newton step (the condensed KKT system).
//!
//! ```text
//! min  Σ_k ½ z_kᵀ H_k z_k + q_kᵀ z_k  +  ½ Δx_Nᵀ H_N Δx_N + q_Nᵀ Δx_N,     z_k = (Δx_k, Δu_k)
//! s.t. Δx_{k+1} = G_k z_k + c_k,   G_k = [A_k B_k],   Δx_0 = 0
//! ```
//!
//! Backward, with P_N = H_N: W = H + GᵀPG = [[Q̄, S̄ᵀ], [S̄, R̄]], R̄ = LDLᵀ, K = −R̄⁻¹S̄ and
//! P ← Q̄ + S̄ᵀK (its upper triangle, mirrored). The step is a descent direction of the (barrier)
//! merit function exactly when every R̄_k is positive definite, which is the inertia test of the
//! full KKT matrix; a pivot of D that is not positive reports the stage so the caller can
//! regularise. The factorisation is kept so that further right-hand sides (second-order
//! corrections) cost only the vector recursion. Multipliers of the dynamics come out as
//! λ_k = P_{k+1} Δx_{k+1} + p_{k+1}.
//!
//! The stage matrices are tiny (5 states, 3 controls), so the kernels are written out on plain
//! arrays with constant bounds: the compiler unrolls them and computes only the upper triangles
//! of the symmetric products.
#![allow(non_snake_case)]
// Index loops with constant bounds are how these kernels are written (and unrolled).
#![allow(clippy::needless_range_loop)]

use super::ocp::{HessZ, JacF, NU, NX, NZ, VecU, VecX, VecZ};
use super::refill;
use super::wide::wide_twin;
use nalgebra::SMatrix;

type MatX = SMatrix<f64, NX, NX>;
/// A symmetric NX×NX matrix, row by row (both triangles stored).
type Sym = [[f64; NX]; NX];
/// NU×NX, row by row.
type UX = [[f64; NX]; NU];

/// One stage's data for the recursion.
#[derive(Debug, Clone)]
pub struct KktStage {
    /// Hessian over (Δx_k, Δu_k), barrier and constraint terms included.
    pub H: HessZ,
    /// Gradient over (Δx_k, Δu_k).
    pub q: VecZ,
    /// ∂f/∂z = [A B], row by row.
    pub G: [[f64; NZ]; NX],
    /// Defect f_k(x_k, u_k) − x_{k+1}.
    pub c: VecX,
}

impl KktStage {
    /// Zeroed stage data.
    pub fn zeros() -> Self {
        Self {
            H: HessZ::zeros(),
            q: VecZ::zeros(),
            G: [[0.0; NZ]; NX],
            c: VecX::zeros(),
        }
    }
}

impl KktStage {
    /// Sets G from the dynamics Jacobian ∂f/∂z.
    #[inline]
    pub fn set_jacobian(&mut self, jf: &JacF) {
        let cols = jf.as_slice();
        for j in 0..NZ {
            for i in 0..NX {
                self.G[i][j] = cols[j * NX + i];
            }
        }
    }
}

/// R̄ = L D Lᵀ for a symmetric positive definite 3×3 R̄: L unit lower triangular (`l` =
/// L₁₀, L₂₀, L₂₁) and the reciprocals of D's diagonal (`inv`).
///
/// R̄ is positive definite exactly when the pivots of D are positive, the same test as a Cholesky
/// factorisation's. Without its square roots, the chain of dependent operations through one stage
/// of the recursion is shorter (three divisions instead of three square roots and three
/// divisions), and the recursion is bound by that latency rather than by its operation count.
/// A closed-form inverse (cofactors) would be shorter still but misjudges definiteness when
/// R̄'s entries differ in scale by many orders, as the barrier terms make them.
#[derive(Debug, Clone, Copy, Default)]
struct Ldl3 {
    l: [f64; 3],
    inv: [f64; NU],
}

impl Ldl3 {
    /// Factorises the symmetric `r`; `None` unless it is positive definite (and finite).
    #[inline(always)]
    fn new(r: &[[f64; NU]; NU]) -> Option<Self> {
        let ok = |d: f64| d > 0.0 && d.is_finite();
        let d0 = r[0][0];
        if !ok(d0) {
            return None;
        }
        let i0 = 1.0 / d0;
        let (l10, l20) = (r[1][0] * i0, r[2][0] * i0);
        let d1 = (-l10).mul_add(r[1][0], r[1][1]);
        if !ok(d1) {
            return None;
        }
        let i1 = 1.0 / d1;
        let t21 = (-l20).mul_add(r[1][0], r[2][1]);
        let l21 = t21 * i1;
        let d2 = (-l21).mul_add(t21, (-l20).mul_add(r[2][0], r[2][2]));
        if !ok(d2) {
            return None;
        }
        Some(Ldl3 {
            l: [l10, l20, l21],
            inv: [i0, i1, 1.0 / d2],
        })
    }

    /// R̄⁻¹ b.
    #[inline(always)]
    fn apply(&self, b: &[f64; NU]) -> [f64; NU] {
        let [l10, l20, l21] = self.l;
        let y1 = (-l10).mul_add(b[0], b[1]);
        let y2 = (-l21).mul_add(y1, (-l20).mul_add(b[0], b[2]));
        let x2 = y2 * self.inv[2];
        let x1 = (-l21).mul_add(x2, y1 * self.inv[1]);
        let x0 = (-l20).mul_add(x2, (-l10).mul_add(x1, b[0] * self.inv[0]));
        [x0, x1, x2]
    }
}

/// Workspace of the recursion for a horizon N, allocated once.
#[derive(Debug, Clone, Default)]
pub struct Riccati {
    P: Vec<Sym>,
    p: Vec<[f64; NX]>,
    /// Feedback K = −R̄⁻¹S̄ per stage.
    K: Vec<UX>,
    kk: Vec<[f64; NU]>,
    /// R̄ = L D Lᵀ per stage.
    ldl: Vec<Ldl3>,
    /// Whether the last factorisation succeeded (and `solve` may use it).
    ready: bool,
}

impl Riccati {
    /// Workspace for horizon `n`.
    pub fn new(n: usize) -> Self {
        let mut r = Self::default();
        r.reset(n);
        r
    }

    /// Heap bytes held (the buffers' capacities).
    pub fn footprint(&self) -> usize {
        fn b<T>(v: &Vec<T>) -> usize {
            v.capacity() * std::mem::size_of::<T>()
        }
        b(&self.P) + b(&self.p) + b(&self.K) + b(&self.kk) + b(&self.ldl)
    }

    /// Makes this the same as [`Riccati::new`]`(n)`, keeping the allocations.
    pub fn reset(&mut self, n: usize) {
        refill(&mut self.P, n + 1, [[0.0; NX]; NX]);
        refill(&mut self.p, n + 1, [0.0; NX]);
        refill(&mut self.K, n, [[0.0; NX]; NU]);
        refill(&mut self.kk, n, [0.0; NU]);
        refill(&mut self.ldl, n, Ldl3::default());
        self.ready = false;
    }

    wide_twin! {
        /// Factorises with `delta · weights[i]` added to the diagonal entry of every stage's
        /// variable i of z = (x, u) (`weights[..NX]` for x_N too). `Err(k)` when R̄_k is not
        /// positive definite.
        pub fn factor / factor_avx2 / factor_impl (
            &mut self,
            stages: &[KktStage],
            H_N: &MatX,
            delta: f64,
            weights: &Weights,
        ) -> Result<(), usize> {
            self.ready = false;
            let n = stages.len();
            let reg: Row = std::array::from_fn(|i| delta * weights[i]);
            let mut P: Sym = [[0.0; NX]; NX];
            for i in 0..NX {
                for j in 0..NX {
                    P[i][j] = 0.5 * (H_N[(i, j)] + H_N[(j, i)]);
                }
                P[i][i] += reg[i];
            }
            self.P[n] = P;
            for k in (0..n).rev() {
                let st = &stages[k];
                let G = &st.G;
                let h = st.H.as_slice(); // symmetric: row i is h[i * NZ..(i + 1) * NZ]
                // M = P G, row by row (rows of G are the vectors).
                let mut M = [[0.0; NZ]; NX];
                for i in 0..NX {
                    for j in 0..NZ {
                        M[i][j] = G[0][j] * P[i][0];
                    }
                    for l in 1..NX {
                        axpy(&mut M[i], P[i][l], &G[l]);
                    }
                }
                // W = H + Gᵀ M, row by row; only its upper triangle is read.
                let mut W = [[0.0; NZ]; NZ];
                for i in 0..NZ {
                    W[i].copy_from_slice(&h[i * NZ..(i + 1) * NZ]);
                    for l in 0..NX {
                        axpy(&mut W[i], G[l][i], &M[l]);
                    }
                    W[i][i] += reg[i];
                }
                let mut R = [[0.0; NU]; NU];
                for a in 0..NU {
                    for b in 0..NU {
                        R[a][b] = W[NX + a.min(b)][NX + a.max(b)];
                    }
                }
                let ldl = Ldl3::new(&R).ok_or(k)?;
                self.ldl[k] = ldl;
                if k == 0 {
                    break;
                }
                // K = −R̄⁻¹ S̄, column by column (S̄[a][c] = W[c][NX + a]).
                let mut K: UX = [[0.0; NX]; NU];
                for c in 0..NX {
                    let x = ldl.apply(&[W[c][NX], W[c][NX + 1], W[c][NX + 2]]);
                    for a in 0..NU {
                        K[a][c] = -x[a];
                    }
                }
                // P_k = Q̄ + S̄ᵀK (= Q̄ − S̄ᵀR̄⁻¹S̄), upper triangle mirrored.
                for i in 0..NX {
                    for j in i..NX {
                        let mut s = W[i][j];
                        for a in 0..NU {
                            s = W[i][NX + a].mul_add(K[a][j], s);
                        }
                        P[i][j] = s;
                        P[j][i] = s;
                    }
                }
                self.P[k] = P;
                self.K[k] = K;
            }
            self.ready = true;
            Ok(())
        }
    }

    wide_twin! {
        /// Solves with the last factorisation for the gradients and defects in `stages` (only `q`, `c`
        /// are read; `q_N` is the terminal gradient). Writes Δx (N+1, Δx_0 = 0), Δu (N) and λ (N).
        pub fn solve / solve_avx2 / solve_impl (
            &mut self,
            stages: &[KktStage],
            q_N: &VecX,
            dx: &mut [VecX],
            du: &mut [VecU],
            lambda: &mut [VecX],
        ) {
            assert!(self.ready, "solve called after a successful factor");
            let n = stages.len();
            let mut p = [0.0; NX];
            p.copy_from_slice(q_N.as_slice());
            self.p[n] = p;
            for k in (0..n).rev() {
                let st = &stages[k];
                let G = &st.G;
                let P = &self.P[k + 1];
                // h = P c + p.
                let mut hv = [0.0; NX];
                for i in 0..NX {
                    let mut s = p[i];
                    for l in 0..NX {
                        s = P[i][l].mul_add(st.c[l], s);
                    }
                    hv[i] = s;
                }
                // r = q + Gᵀ h: its control part r_u, its state part for p_k.
                let mut r: Row = [0.0; NZ];
                r.copy_from_slice(st.q.as_slice());
                for l in 0..NX {
                    axpy(&mut r, hv[l], &G[l]);
                }
                let ru = [r[NX], r[NX + 1], r[NX + 2]];
                let x = self.ldl[k].apply(&ru);
                self.kk[k] = [-x[0], -x[1], -x[2]];
                if k > 0 {
                    // p_k = q_x + Aᵀ h + S̄ᵀ kk = q_x + Aᵀ h + Kᵀ r_u.
                    let K = &self.K[k];
                    for i in 0..NX {
                        let mut s = r[i];
                        for a in 0..NU {
                            s = K[a][i].mul_add(ru[a], s);
                        }
                        p[i] = s;
                    }
                    self.p[k] = p;
                }
            }
            dx[0] = VecX::zeros();
            let mut z: Row = [0.0; NZ];
            for k in 0..n {
                let st = &stages[k];
                let K = &self.K[k];
                let kk = &self.kk[k];
                for a in 0..NU {
                    let mut s = kk[a];
                    for i in 0..NX {
                        s = K[a][i].mul_add(z[i], s);
                    }
                    z[NX + a] = s;
                }
                let mut xn = [0.0; NX];
                for i in 0..NX {
                    let mut s = st.c[i];
                    for j in 0..NZ {
                        s = st.G[i][j].mul_add(z[j], s);
                    }
                    xn[i] = s;
                }
                let P = &self.P[k + 1];
                let pk = &self.p[k + 1];
                let mut lam = [0.0; NX];
                for i in 0..NX {
                    let mut s = pk[i];
                    for l in 0..NX {
                        s = P[i][l].mul_add(xn[l], s);
                    }
                    lam[i] = s;
                }
                du[k] = VecU::new(z[NX], z[NX + 1], z[NX + 2]);
                dx[k + 1] = VecX::from_column_slice(&xn);
                lambda[k] = VecX::from_column_slice(&lam);
                z[..NX].copy_from_slice(&xn);
            }
        }
    }
}

/// A row over the stage variables z = (x, u).
type Row = [f64; NZ];

/// Relative weights of the regularisation δ over the stage variables z = (x, u).
pub type Weights = [f64; NZ];

/// δ on every variable alike.
pub const UNIFORM: Weights = [1.0; NZ];

#[inline(always)]
fn axpy(y: &mut Row, a: f64, x: &Row) {
    for j in 0..NZ {
        y[j] = a.mul_add(x[j], y[j]);
    }
}

five_states_only! {
#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::DMatrix;

    fn lcg(seed: &mut u64) -> f64 {
        *seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((*seed >> 11) as f64) / ((1u64 << 53) as f64) - 0.5
    }

    /// `n` random stages: positive definite Hessians, dynamics Jacobians [I + A, B] with random
    /// A and B, random gradients and defects.
    fn random_stages(seed: &mut u64, n: usize) -> Vec<KktStage> {
        (0..n)
            .map(|_| {
                let mut st = KktStage::zeros();
                let G = HessZ::from_fn(|_, _| lcg(seed));
                st.H = G * G.transpose() + HessZ::identity() * 0.5;
                st.q = VecZ::from_fn(|_, _| lcg(seed));
                st.set_jacobian(&JacF::from_fn(|i, j| {
                    lcg(seed) + if i == j { 1.0 } else { 0.0 }
                }));
                st.c = VecX::from_fn(|_, _| lcg(seed));
                st
            })
            .collect()
    }

    /// The recursion's step solves the full KKT system of the QP, assembled densely, without
    /// and with a weighted regularisation δ.
    #[test]
    fn matches_dense_kkt_solve() {
        let weighted: Weights = [0.01, 0.02, 0.03, 0.04, 0.05, 0.5, 0.7, 2.0];
        for (delta, weights) in [(0.0, UNIFORM), (0.3, weighted)] {
            dense_check(delta, weights);
        }
    }

    fn dense_check(delta: f64, weights: Weights) {
        let mut seed = 3;
        let n = 4;
        let stages = random_stages(&mut seed, n);
        let G = MatX::from_fn(|_, _| lcg(&mut seed));
        let H_N = G * G.transpose() + MatX::identity();
        let q_N = VecX::from_fn(|_, _| lcg(&mut seed));
        let mut r = Riccati::new(n);
        r.factor(&stages, &H_N, delta, &weights).unwrap();
        let mut dx = vec![VecX::zeros(); n + 1];
        let mut du = vec![VecU::zeros(); n];
        let mut lam = vec![VecX::zeros(); n];
        r.solve(&stages, &q_N, &mut dx, &mut du, &mut lam);

        // Dense: variables [u_0, x_1, u_1, x_2, ..., u_{n-1}, x_n], then multipliers.
        let nv = n * (NX + NU);
        let dim = nv + n * NX;
        let mut K = DMatrix::<f64>::zeros(dim, dim);
        let mut rhs = nalgebra::DVector::<f64>::zeros(dim);
        let ui = |k: usize| k * 8;
        let xi = |k: usize| (k - 1) * 8 + 3; // k >= 1
        for k in 0..n {
            let st = &stages[k];
            for a in 0..8 {
                for b in 0..8 {
                    let ia = if a < NX {
                        if k == 0 { continue } else { xi(k) + a }
                    } else {
                        ui(k) + a - NX
                    };
                    let ib = if b < NX {
                        if k == 0 { continue } else { xi(k) + b }
                    } else {
                        ui(k) + b - NX
                    };
                    K[(ia, ib)] += st.H[(a, b)];
                }
                if a >= NX || k > 0 {
                    let ia = if a < NX { xi(k) + a } else { ui(k) + a - NX };
                    K[(ia, ia)] += delta * weights[a];
                }
                let ia = if a < NX {
                    if k == 0 { continue } else { xi(k) + a }
                } else {
                    ui(k) + a - NX
                };
                rhs[ia] -= st.q[a];
            }
        }
        for a in 0..NX {
            for b in 0..NX {
                K[(xi(n) + a, xi(n) + b)] += H_N[(a, b)];
            }
            K[(xi(n) + a, xi(n) + a)] += delta * weights[a];
            rhs[xi(n) + a] -= q_N[a];
        }
        // Constraint rows: A dx_k + B du_k − dx_{k+1} = −c_k; the Lagrangian term is λᵀ(A dx + B du + c − dx').
        for k in 0..n {
            let st = &stages[k];
            for i in 0..NX {
                let row = nv + k * NX + i;
                for j in 0..NX {
                    if k > 0 {
                        K[(row, xi(k) + j)] = st.G[i][j];
                        K[(xi(k) + j, row)] = st.G[i][j];
                    }
                }
                for j in 0..NU {
                    K[(row, ui(k) + j)] = st.G[i][NX + j];
                    K[(ui(k) + j, row)] = st.G[i][NX + j];
                }
                K[(row, xi(k + 1) + i)] = -1.0;
                K[(xi(k + 1) + i, row)] = -1.0;
                rhs[row] = -st.c[i];
            }
        }
        let sol = K.lu().solve(&rhs).unwrap();
        for k in 0..n {
            for j in 0..NU {
                assert!((sol[ui(k) + j] - du[k][j]).abs() < 1e-9);
            }
            for j in 0..NX {
                assert!((sol[xi(k + 1) + j] - dx[k + 1][j]).abs() < 1e-9);
                assert!((sol[nv + k * NX + j] - lam[k][j]).abs() < 1e-9, "lambda");
            }
        }
    }

    /// The AVX2 build of the kernels gives the portable build's results bit for bit.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn wide_kernels_match_the_portable_ones() {
        if !crate::solver::wide::available() {
            return;
        }
        let mut seed = 11;
        let n = 6;
        let stages = random_stages(&mut seed, n);
        let H_N = MatX::identity();
        let q_N = VecX::from_fn(|_, _| lcg(&mut seed));
        let weights: Weights = std::array::from_fn(|i| 0.01 + i as f64);
        let run = |wide_build: bool| {
            let mut r = Riccati::new(n);
            let (mut dx, mut du, mut lam) = (
                vec![VecX::zeros(); n + 1],
                vec![VecU::zeros(); n],
                vec![VecX::zeros(); n],
            );
            if wide_build {
                unsafe { r.factor_avx2(&stages, &H_N, 1e-3, &weights).unwrap() };
                unsafe { r.solve_avx2(&stages, &q_N, &mut dx, &mut du, &mut lam) };
            } else {
                r.factor_impl(&stages, &H_N, 1e-3, &weights).unwrap();
                r.solve_impl(&stages, &q_N, &mut dx, &mut du, &mut lam);
            }
            (dx, du, lam)
        };
        let (a, b) = (run(false), run(true));
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        for k in 0..n {
            assert_eq!(bits(a.1[k].as_slice()), bits(b.1[k].as_slice()));
            assert_eq!(bits(a.0[k + 1].as_slice()), bits(b.0[k + 1].as_slice()));
            assert_eq!(bits(a.2[k].as_slice()), bits(b.2[k].as_slice()));
        }
    }

    #[test]
    fn reports_indefinite_stage() {
        let n = 3;
        let mut stages: Vec<_> = (0..n).map(|_| KktStage::zeros()).collect();
        for st in stages.iter_mut() {
            st.set_jacobian(&JacF::from_fn(|i, j| if i == j { 1.0 } else { 0.0 }));
            st.H = HessZ::identity();
        }
        stages[1].H[(NX, NX)] = -5.0;
        let mut r = Riccati::new(n);
        assert_eq!(r.factor(&stages, &MatX::identity(), 0.0, &UNIFORM), Err(1));
        assert!(r.factor(&stages, &MatX::identity(), 10.0, &UNIFORM).is_ok());
        // δ on the states alone cannot repair a control's negative curvature here.
        let states_only: Weights = std::array::from_fn(|i| if i < NX { 1.0 } else { 0.0 });
        assert_eq!(
            r.factor(&stages, &MatX::identity(), 10.0, &states_only),
            Err(1)
        );
    }

    /// The 3×3 factorisation accepts positive definite matrices whose entries differ in scale by
    /// many orders (as the barrier terms on T_s make them against the wheel accelerations'),
    /// solves with them to a relative accuracy near the condition number times the rounding unit,
    /// and rejects indefinite ones however slightly.
    #[test]
    fn ldl3_accepts_badly_scaled_positive_definite_and_rejects_indefinite() {
        type M3 = SMatrix<f64, 3, 3>;
        let mut seed = 5;
        for scale in [[1.0, 1.0, 1.0], [1e-6, 1e-6, 1e8], [1e8, 1e-4, 1e-6]] {
            for _ in 0..50 {
                let a = M3::from_fn(|_, _| lcg(&mut seed));
                let d = M3::from_diagonal(&nalgebra::Vector3::from(scale).map(f64::sqrt));
                let r = d * (a * a.transpose() + M3::identity() * 0.1) * d;
                let rows: [[f64; 3]; 3] =
                    std::array::from_fn(|i| std::array::from_fn(|j| r[(i, j)]));
                let ldl = Ldl3::new(&rows).expect("positive definite");
                let b = [lcg(&mut seed), lcg(&mut seed), lcg(&mut seed)];
                let x = ldl.apply(&b);
                let exact = r.cholesky().unwrap().solve(&nalgebra::Vector3::from(b));
                let eig = r.symmetric_eigenvalues();
                let cond = eig.max() / eig.min();
                for i in 0..3 {
                    assert!((x[i] - exact[i]).abs() <= 1e-12 * cond * exact.abs().max());
                }
                // Shifted to a negative eigenvalue of 1e-10 times the largest, it is indefinite.
                let shifted = r - M3::identity() * (eig.min() + 1e-10 * eig.max());
                let rows: [[f64; 3]; 3] =
                    std::array::from_fn(|i| std::array::from_fn(|j| shifted[(i, j)]));
                assert!(
                    Ldl3::new(&rows).is_none(),
                    "indefinite accepted at scale {scale:?}"
                );
            }
        }
    }
}
}
