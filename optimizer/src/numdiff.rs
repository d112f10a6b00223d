//! Finite differences on the configuration manifold, for checking analytical derivatives anywhere in the
//! library and its tests: perturb through `integrate`, compare in the tangent space.

use crate::algorithms::configuration::integrate;
use crate::multibody::Model;
use nalgebra::{DMatrix, DVector};

/// How to difference.
#[derive(Clone, Copy, Debug)]
pub struct NumDiff {
    /// Step relative to `max(1, |x|)`.
    pub step: f64,
    /// Central (second-order) instead of forward differences.
    pub central: bool,
}

impl Default for NumDiff {
    /// Central differences with `h = ε^(1/3)`, which balances truncation and rounding (errors ~1e-10 relative).
    fn default() -> Self {
        Self {
            step: f64::EPSILON.cbrt(),
            central: true,
        }
    }
}

impl NumDiff {
    /// Forward differences with `h = sqrt(2ε)·max(1, |x|)`; expect agreement to about `h^(1/3)`.
    pub fn forward() -> Self {
        Self {
            step: (2.0 * f64::EPSILON).sqrt(),
            central: false,
        }
    }

    /// The tolerance these settings can honour on well-scaled functions.
    pub fn tolerance(&self) -> f64 {
        if self.central {
            self.step * self.step * 1e3
        } else {
            self.step.cbrt()
        }
    }

    /// Jacobian of `f: Rⁿ → Rᵐ` at `x`.
    pub fn jacobian(
        &self,
        x: &DVector<f64>,
        mut f: impl FnMut(&DVector<f64>) -> DVector<f64>,
    ) -> DMatrix<f64> {
        let f0 = f(x);
        let mut out = DMatrix::zeros(f0.len(), x.len());
        let mut xp = x.clone();
        for k in 0..x.len() {
            let h = self.step * x[k].abs().max(1.0);
            xp[k] = x[k] + h;
            let fp = f(&xp);
            let col = if self.central {
                xp[k] = x[k] - h;
                (fp - f(&xp)) / (2.0 * h)
            } else {
                (fp - &f0) / h
            };
            xp[k] = x[k];
            out.set_column(k, &col);
        }
        out
    }

    /// Jacobian of `f` with respect to a configuration `q` of `model`, in the tangent space: column k is the
    /// derivative of `f(q ⊕ h·e_k)` at h = 0.
    pub fn jacobian_q(
        &self,
        model: &Model,
        q: &DVector<f64>,
        mut f: impl FnMut(&DVector<f64>) -> DVector<f64>,
    ) -> DMatrix<f64> {
        let f0 = f(q);
        let mut out = DMatrix::zeros(f0.len(), model.nv);
        let mut dv = DVector::zeros(model.nv);
        for k in 0..model.nv {
            let h = self.step;
            dv[k] = h;
            let fp = f(&integrate(model, q, &dv));
            let col = if self.central {
                dv[k] = -h;
                (fp - f(&integrate(model, q, &dv))) / (2.0 * h)
            } else {
                (fp - &f0) / h
            };
            dv[k] = 0.0;
            out.set_column(k, &col);
        }
        out
    }
}

/// The worst entry-wise disagreement of two matrices, relative to `max(1, |b|∞)`, with its position.
pub fn worst_relative_error(a: &DMatrix<f64>, b: &DMatrix<f64>) -> (f64, usize, usize) {
    assert_eq!(a.shape(), b.shape(), "shapes differ");
    let scale = b.amax().max(1.0);
    let mut worst = (0.0, 0, 0);
    for c in 0..a.ncols() {
        for r in 0..a.nrows() {
            let e = (a[(r, c)] - b[(r, c)]).abs() / scale;
            if e > worst.0 || e.is_nan() {
                worst = (e, r, c);
            }
        }
    }
    worst
}
