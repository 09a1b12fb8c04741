//! Second-order forward-mode automatic differentiation over the six variables a step's motion
//! depends on, (φ, v_R, v_L, u_R, u_L, T_s): a [`Jet`] carries a value with its gradient and
//! Hessian. The RK4 discretization and the obstacle checkpoints are written once, generic over
//! [`Scalar`], and evaluated on `f64` (re-simulation) or on jets (the NLP's exact derivatives).
use std::ops::{Add, Mul, Sub};

/// Number of variables a jet differentiates by.
pub const NV: usize = 6;

/// The arithmetic the generic motion code needs.
pub trait Scalar: Copy + Add<Output = Self> + Sub<Output = Self> + Mul<Output = Self> {
    /// A constant.
    fn cst(v: f64) -> Self;
    /// Multiplication by a constant.
    fn scale(self, k: f64) -> Self;
    /// (sin, cos).
    fn sin_cos(self) -> (Self, Self);
    /// The value.
    fn value(self) -> f64;
}

impl Scalar for f64 {
    #[inline]
    fn cst(v: f64) -> Self {
        v
    }
    #[inline]
    fn scale(self, k: f64) -> Self {
        self * k
    }
    #[inline]
    fn sin_cos(self) -> (Self, Self) {
        f64::sin_cos(self)
    }
    #[inline]
    fn value(self) -> f64 {
        self
    }
}

/// A value with its gradient and (symmetric) Hessian over the [`NV`] variables. Only the upper
/// triangle of `h` is kept; read it through [`Jet::hess`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Jet {
    /// Value.
    pub v: f64,
    /// Gradient.
    pub g: [f64; NV],
    /// Hessian.
    pub h: [[f64; NV]; NV],
}

impl Jet {
    /// Variable `i` at value `v`.
    pub fn var(v: f64, i: usize) -> Self {
        let mut j = Self::cst(v);
        j.g[i] = 1.0;
        j
    }

    /// The Hessian entry (i, k).
    #[inline]
    pub fn hess(&self, i: usize, k: usize) -> f64 {
        if i <= k { self.h[i][k] } else { self.h[k][i] }
    }

    /// f(self) from f(v), f'(v), f''(v).
    #[inline]
    fn chain(self, f: f64, d1: f64, d2: f64) -> Self {
        let mut out = Self::cst(f);
        for i in 0..NV {
            out.g[i] = d1 * self.g[i];
            for k in i..NV {
                out.h[i][k] = d1 * self.h[i][k] + d2 * self.g[i] * self.g[k];
            }
        }
        out
    }
}

impl Add for Jet {
    type Output = Jet;
    #[inline]
    fn add(mut self, o: Jet) -> Jet {
        self.v += o.v;
        for i in 0..NV {
            self.g[i] += o.g[i];
            for k in i..NV {
                self.h[i][k] += o.h[i][k];
            }
        }
        self
    }
}

impl Sub for Jet {
    type Output = Jet;
    #[inline]
    fn sub(mut self, o: Jet) -> Jet {
        self.v -= o.v;
        for i in 0..NV {
            self.g[i] -= o.g[i];
            for k in i..NV {
                self.h[i][k] -= o.h[i][k];
            }
        }
        self
    }
}

impl Mul for Jet {
    type Output = Jet;
    #[inline]
    fn mul(self, o: Jet) -> Jet {
        let mut out = Self::cst(self.v * o.v);
        for i in 0..NV {
            out.g[i] = self.g[i] * o.v + self.v * o.g[i];
            for k in i..NV {
                out.h[i][k] = self.h[i][k] * o.v
                    + self.v * o.h[i][k]
                    + self.g[i] * o.g[k]
                    + self.g[k] * o.g[i];
            }
        }
        out
    }
}

impl Scalar for Jet {
    #[inline]
    fn cst(v: f64) -> Self {
        Self {
            v,
            g: [0.0; NV],
            h: [[0.0; NV]; NV],
        }
    }
    #[inline]
    fn scale(mut self, k: f64) -> Self {
        self.v *= k;
        for i in 0..NV {
            self.g[i] *= k;
            for c in i..NV {
                self.h[i][c] *= k;
            }
        }
        self
    }
    #[inline]
    fn sin_cos(self) -> (Self, Self) {
        let (s, c) = self.v.sin_cos();
        (self.chain(s, c, -s), self.chain(c, -s, -c))
    }
    #[inline]
    fn value(self) -> f64 {
        self.v
    }
}

/// A value with its gradient over the [`NV`] variables (first order only: the cheaper jet for
/// values and Jacobians).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Dual {
    /// Value.
    pub v: f64,
    /// Gradient.
    pub g: [f64; NV],
}

impl Dual {
    /// Variable `i` at value `v`.
    pub fn var(v: f64, i: usize) -> Self {
        let mut d = Self::cst(v);
        d.g[i] = 1.0;
        d
    }
}

impl Add for Dual {
    type Output = Dual;
    #[inline]
    fn add(mut self, o: Dual) -> Dual {
        self.v += o.v;
        for i in 0..NV {
            self.g[i] += o.g[i];
        }
        self
    }
}

impl Sub for Dual {
    type Output = Dual;
    #[inline]
    fn sub(mut self, o: Dual) -> Dual {
        self.v -= o.v;
        for i in 0..NV {
            self.g[i] -= o.g[i];
        }
        self
    }
}

impl Mul for Dual {
    type Output = Dual;
    #[inline]
    fn mul(self, o: Dual) -> Dual {
        let mut out = Self::cst(self.v * o.v);
        for i in 0..NV {
            out.g[i] = self.g[i] * o.v + self.v * o.g[i];
        }
        out
    }
}

impl Scalar for Dual {
    #[inline]
    fn cst(v: f64) -> Self {
        Self { v, g: [0.0; NV] }
    }
    #[inline]
    fn scale(mut self, k: f64) -> Self {
        self.v *= k;
        for i in 0..NV {
            self.g[i] *= k;
        }
        self
    }
    #[inline]
    fn sin_cos(self) -> (Self, Self) {
        let (s, c) = self.v.sin_cos();
        let mut sn = Self::cst(s);
        let mut cs = Self::cst(c);
        for i in 0..NV {
            sn.g[i] = c * self.g[i];
            cs.g[i] = -s * self.g[i];
        }
        (sn, cs)
    }
    #[inline]
    fn value(self) -> f64 {
        self.v
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn f<S: Scalar>(x: S, y: S) -> S {
        let (s, c) = (x * y).sin_cos();
        s * x + c.scale(3.0) - y * y * x
    }

    #[test]
    fn derivatives_match_finite_differences() {
        let (x0, y0) = (0.7, -1.3);
        let j = f(Jet::var(x0, 0), Jet::var(y0, 1));
        assert!((j.v - f(x0, y0)).abs() < 1e-15);
        let h = 1e-5;
        let fx = |x: f64, y: f64| (f(x + h, y) - f(x - h, y)) / (2.0 * h);
        let fy = |x: f64, y: f64| (f(x, y + h) - f(x, y - h)) / (2.0 * h);
        assert!((j.g[0] - fx(x0, y0)).abs() < 1e-8);
        assert!((j.g[1] - fy(x0, y0)).abs() < 1e-8);
        let fxx = (fx(x0 + h, y0) - fx(x0 - h, y0)) / (2.0 * h);
        let fxy = (fx(x0, y0 + h) - fx(x0, y0 - h)) / (2.0 * h);
        let fyy = (fy(x0, y0 + h) - fy(x0, y0 - h)) / (2.0 * h);
        assert!(
            (j.hess(0, 0) - fxx).abs() < 1e-5,
            "{} {}",
            j.hess(0, 0),
            fxx
        );
        assert!((j.hess(0, 1) - fxy).abs() < 1e-5 && (j.hess(1, 0) - fxy).abs() < 1e-5);
        assert!((j.hess(1, 1) - fyy).abs() < 1e-5);
        let d = f(Dual::var(x0, 0), Dual::var(y0, 1));
        assert_eq!((d.v, d.g), (j.v, j.g));
    }
}
