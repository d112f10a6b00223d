//! Activations (a closed set): `a(r)` with gradient and diagonal Hessian.

use nalgebra::DVector;

/// How a residual becomes a scalar cost.
#[derive(Clone, Debug, PartialEq)]
pub enum Activation {
    /// `½‖r‖²`.
    Quadratic,
    /// `½ Σ wᵢ rᵢ²`.
    WeightedQuadratic(DVector<f64>),
    /// `½ Σ (max(rᵢ − ubᵢ, 0)² + min(rᵢ − lbᵢ, 0)²)`: zero inside `[lb, ub]` (bounds may be ±∞).
    QuadraticBarrier {
        /// Lower bounds.
        lb: DVector<f64>,
        /// Upper bounds.
        ub: DVector<f64>,
    },
}

impl Activation {
    /// A one-sided barrier `r ≥ lb`.
    pub fn lower_barrier(lb: DVector<f64>) -> Activation {
        let ub = DVector::from_element(lb.len(), f64::INFINITY);
        Activation::QuadraticBarrier { lb, ub }
    }

    #[inline]
    fn excess(lb: f64, ub: f64, r: f64) -> f64 {
        if r > ub {
            r - ub
        } else if r < lb {
            r - lb
        } else {
            0.0
        }
    }

    /// `a(r)`.
    pub fn value(&self, r: &DVector<f64>) -> f64 {
        match self {
            Activation::Quadratic => 0.5 * r.norm_squared(),
            Activation::WeightedQuadratic(w) => {
                0.5 * r.iter().zip(w.iter()).map(|(x, w)| w * x * x).sum::<f64>()
            }
            Activation::QuadraticBarrier { lb, ub } => {
                0.5 * (0..r.len())
                    .map(|i| Self::excess(lb[i], ub[i], r[i]).powi(2))
                    .sum::<f64>()
            }
        }
    }

    /// Gradient `a_r` and diagonal Hessian `a_rr` at r.
    pub fn derivatives(&self, r: &DVector<f64>, a_r: &mut DVector<f64>, a_rr: &mut DVector<f64>) {
        match self {
            Activation::Quadratic => {
                a_r.copy_from(r);
                a_rr.fill(1.0);
            }
            Activation::WeightedQuadratic(w) => {
                a_r.copy_from(r);
                a_r.component_mul_assign(w);
                a_rr.copy_from(w);
            }
            Activation::QuadraticBarrier { lb, ub } => {
                for i in 0..r.len() {
                    let e = Self::excess(lb[i], ub[i], r[i]);
                    a_r[i] = e;
                    a_rr[i] = if e != 0.0 { 1.0 } else { 0.0 };
                }
            }
        }
    }
}
