//! Riccati recursion for the equality-constrained QP of one Newton step (the condensed KKT system).
//!
//! ```text
//! min  Σ_k ½ z_kᵀ H_k z_k + q_kᵀ z_k  +  ½ Δx_Nᵀ H_N Δx_N + q_Nᵀ Δx_N,     z_k = (Δx_k, Δu_k)
//! s.t. Δx_{k+1} = A_k Δx_k + B_k Δu_k + c_k,   Δx_0 = 0
//! ```
//!
//! Backward: P_N = H_N; R̄ = R + BᵀPB, S̄ = S + BᵀPA, K = −R̄⁻¹S̄, P ← Q + AᵀPA + S̄ᵀK. The step is a
//! descent direction of the (barrier) merit function exactly when every R̄_k is positive definite,
//! which is the inertia test of the full KKT matrix; a failed Cholesky factorisation reports the
//! stage so the caller can regularise. The factorisation is kept so that further right-hand sides
//! (second-order corrections) cost only the vector recursion. Multipliers of the dynamics come out
//! as λ_k = P_{k+1} Δx_{k+1} + p_{k+1}.
#![allow(non_snake_case)]

use super::ocp::{HessZ, NU, NX, VecU, VecX, VecZ};
use nalgebra::{Cholesky, Const, SMatrix};

type MatX = SMatrix<f64, NX, NX>;
type MatUX = SMatrix<f64, NU, NX>;
type MatXU = SMatrix<f64, NX, NU>;

/// One stage's data for the recursion.
#[derive(Debug, Clone)]
pub struct KktStage {
    /// Hessian over (Δx_k, Δu_k), barrier and constraint terms included.
    pub H: HessZ,
    /// Gradient over (Δx_k, Δu_k).
    pub q: VecZ,
    /// ∂f/∂x.
    pub A: MatX,
    /// ∂f/∂u.
    pub B: MatXU,
    /// Defect f_k(x_k, u_k) − x_{k+1}.
    pub c: VecX,
}

impl KktStage {
    /// Zeroed stage data.
    pub fn zeros() -> Self {
        Self {
            H: HessZ::zeros(),
            q: VecZ::zeros(),
            A: MatX::zeros(),
            B: MatXU::zeros(),
            c: VecX::zeros(),
        }
    }
}

/// Workspace of the recursion for a horizon N, allocated once.
#[derive(Debug, Clone)]
pub struct Riccati {
    P: Vec<MatX>,
    p: Vec<VecX>,
    S_bar: Vec<MatUX>,
    K: Vec<MatUX>,
    kk: Vec<VecU>,
    chol: Vec<Option<Cholesky<f64, Const<NU>>>>,
}

impl Riccati {
    /// Workspace for horizon `n`.
    pub fn new(n: usize) -> Self {
        Self {
            P: vec![MatX::zeros(); n + 1],
            p: vec![VecX::zeros(); n + 1],
            S_bar: vec![MatUX::zeros(); n],
            K: vec![MatUX::zeros(); n],
            kk: vec![VecU::zeros(); n],
            chol: vec![None; n],
        }
    }

    /// Factorises with `delta` added to every primal diagonal entry. `Err(k)` when R̄_k is not
    /// positive definite.
    pub fn factor(&mut self, stages: &[KktStage], H_N: &MatX, delta: f64) -> Result<(), usize> {
        let n = stages.len();
        self.P[n] = H_N + MatX::identity() * delta;
        for k in (0..n).rev() {
            let st = &stages[k];
            let P = &self.P[k + 1];
            let PB = P * st.B;
            let R = st.H.fixed_view::<NU, NU>(NX, NX)
                + st.B.transpose() * PB
                + SMatrix::<f64, NU, NU>::identity() * delta;
            let S_bar = st.H.fixed_view::<NU, NX>(NX, 0) + PB.transpose() * st.A;
            let chol = Cholesky::new(R).ok_or(k)?;
            let K = -chol.solve(&S_bar);
            if k > 0 {
                let mut Pk = st.H.fixed_view::<NX, NX>(0, 0)
                    + st.A.transpose() * P * st.A
                    + S_bar.transpose() * K;
                Pk += MatX::identity() * delta;
                self.P[k] = (Pk + Pk.transpose()) * 0.5;
            }
            self.S_bar[k] = S_bar;
            self.K[k] = K;
            self.chol[k] = Some(chol);
        }
        Ok(())
    }

    /// Solves with the last factorisation for the gradients and defects in `stages` (only `q`, `c`
    /// are read; `q_N` is the terminal gradient). Writes Δx (N+1, Δx_0 = 0), Δu (N) and λ (N).
    pub fn solve(
        &mut self,
        stages: &[KktStage],
        q_N: &VecX,
        dx: &mut [VecX],
        du: &mut [VecU],
        lambda: &mut [VecX],
    ) {
        let n = stages.len();
        self.p[n] = *q_N;
        for k in (0..n).rev() {
            let st = &stages[k];
            let h = self.P[k + 1] * st.c + self.p[k + 1];
            let ru = st.q.fixed_rows::<NU>(NX) + st.B.transpose() * h;
            let chol = self.chol[k]
                .as_ref()
                .expect("solve called after a successful factor");
            self.kk[k] = -chol.solve(&ru);
            if k > 0 {
                self.p[k] = st.q.fixed_rows::<NX>(0)
                    + st.A.transpose() * h
                    + self.S_bar[k].transpose() * self.kk[k];
            }
        }
        dx[0] = VecX::zeros();
        for k in 0..n {
            let st = &stages[k];
            du[k] = self.K[k] * dx[k] + self.kk[k];
            dx[k + 1] = st.A * dx[k] + st.B * du[k] + st.c;
            lambda[k] = self.P[k + 1] * dx[k + 1] + self.p[k + 1];
        }
    }
}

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

    /// The recursion's step solves the full KKT system of the QP, assembled densely.
    #[test]
    fn matches_dense_kkt_solve() {
        let mut seed = 3;
        let n = 4;
        let mut stages = Vec::new();
        for _ in 0..n {
            let mut st = KktStage::zeros();
            let G = HessZ::from_fn(|_, _| lcg(&mut seed));
            st.H = G * G.transpose() + HessZ::identity() * 0.5;
            st.q = VecZ::from_fn(|_, _| lcg(&mut seed));
            st.A = MatX::from_fn(|_, _| lcg(&mut seed)) + MatX::identity();
            st.B = MatXU::from_fn(|_, _| lcg(&mut seed));
            st.c = VecX::from_fn(|_, _| lcg(&mut seed));
            stages.push(st);
        }
        let G = MatX::from_fn(|_, _| lcg(&mut seed));
        let H_N = G * G.transpose() + MatX::identity();
        let q_N = VecX::from_fn(|_, _| lcg(&mut seed));
        let mut r = Riccati::new(n);
        r.factor(&stages, &H_N, 0.0).unwrap();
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
            rhs[xi(n) + a] -= q_N[a];
        }
        // Constraint rows: A dx_k + B du_k − dx_{k+1} = −c_k; the Lagrangian term is λᵀ(A dx + B du + c − dx').
        for k in 0..n {
            let st = &stages[k];
            for i in 0..NX {
                let row = nv + k * NX + i;
                for j in 0..NX {
                    if k > 0 {
                        K[(row, xi(k) + j)] = st.A[(i, j)];
                        K[(xi(k) + j, row)] = st.A[(i, j)];
                    }
                }
                for j in 0..NU {
                    K[(row, ui(k) + j)] = st.B[(i, j)];
                    K[(ui(k) + j, row)] = st.B[(i, j)];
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

    #[test]
    fn reports_indefinite_stage() {
        let n = 3;
        let mut stages: Vec<_> = (0..n).map(|_| KktStage::zeros()).collect();
        for st in stages.iter_mut() {
            st.A = MatX::identity();
            st.H = HessZ::identity();
        }
        stages[1].H[(NX, NX)] = -5.0;
        let mut r = Riccati::new(n);
        assert_eq!(r.factor(&stages, &MatX::identity(), 0.0), Err(1));
        assert!(r.factor(&stages, &MatX::identity(), 10.0).is_ok());
    }
}
