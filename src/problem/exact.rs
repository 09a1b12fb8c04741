//! The exact step's position change as the NLP sees it: [`crate::model::Robot::swept`] and its
//! hand-written derivatives, mapped onto z = (x, y, φ, v_R, v_L, u_R, u_L, T_s).
use super::Problem;
use super::steps::Upper;
use crate::model::Weighted;
use crate::solver::ocp::{VecU, VecX, VecZ};

impl Problem {
    /// (a1, a2) = A, the exact position change over one step of length u[2] in the frame of the
    /// heading at its start, with its gradients over z (all to the gradient's accuracy).
    #[inline(always)]
    pub(super) fn exact_displacement(&self, x: &VecX, u: &VecU) -> (f64, f64, VecZ, VecZ) {
        let (a, g) = self.robot.swept_gradient(&[x[3], x[4], u[0], u[1], u[2]]);
        let mut da1 = VecZ::zeros();
        let mut da2 = VecZ::zeros();
        for j in 0..5 {
            da1[3 + j] = g[0][j];
            da2[3 + j] = g[1][j];
        }
        (a[0], a[1], da1, da2)
    }

    /// Adds to `h` the Hessian over z of λ_x Δx + λ_y Δy, (Δx, Δy) the exact change of position
    /// over the fraction `s` of the period: with w = (λ_x − i λ_y) e^{iφ} that is Re(w A), whose
    /// φ derivatives bring factors i; each T_s derivative brings a factor s.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    pub(super) fn add_exact_position_hessian(
        &self,
        x: &VecX,
        u: &VecU,
        (sn, cs): (f64, f64),
        s: f64,
        lx: f64,
        ly: f64,
        h: &mut Upper,
    ) {
        let w = [lx * cs + ly * sn, lx * sn - ly * cs];
        let stretch = [x[3], x[4], u[0], u[1], u[2] * s];
        let Weighted { value, grad, hess } = self.robot.swept_weighted(&stretch, w);
        let scale = |j: usize| if j == 4 { s } else { 1.0 };
        h.add(2, 2, -value[0]);
        for (j, (gj, row)) in grad.iter().zip(&hess).enumerate() {
            h.add(2, 3 + j, -gj[1] * scale(j));
            for (i, v) in row.iter().enumerate().skip(j) {
                h.0[3 + j][3 + i] += v * scale(i) * scale(j);
            }
        }
    }
}
