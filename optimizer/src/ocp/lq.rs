//! A linear-quadratic action model: `x⁺ = A x + B u + c`, `l = ½xᵀQx + ½uᵀRu + xᵀNu + qᵀx + rᵀu`, used to check
//! the solvers against the closed-form Riccati solution.

use super::action::{ActionData, ActionModel};
use super::state::State;
use nalgebra::{DMatrix, DVector};

/// A (possibly time-varying, one per node) linear-quadratic model.
#[derive(Clone, Debug)]
pub struct ActionModelLq {
    state: State,
    /// Dynamics matrix.
    pub a: DMatrix<f64>,
    /// Control matrix.
    pub b: DMatrix<f64>,
    /// Drift.
    pub c: DVector<f64>,
    /// State cost Hessian.
    pub q: DMatrix<f64>,
    /// Control cost Hessian.
    pub r: DMatrix<f64>,
    /// Cross term.
    pub n: DMatrix<f64>,
    /// State cost gradient.
    pub qv: DVector<f64>,
    /// Control cost gradient.
    pub rv: DVector<f64>,
    bounds: Option<(DVector<f64>, DVector<f64>)>,
}

impl ActionModelLq {
    /// A model from its matrices (Q, R symmetric).
    pub fn new(
        a: DMatrix<f64>,
        b: DMatrix<f64>,
        c: DVector<f64>,
        q: DMatrix<f64>,
        r: DMatrix<f64>,
        n: DMatrix<f64>,
        qv: DVector<f64>,
        rv: DVector<f64>,
    ) -> Self {
        let nx = a.nrows();
        ActionModelLq {
            state: State::Euclidean { nx },
            a,
            b,
            c,
            q,
            r,
            n,
            qv,
            rv,
            bounds: None,
        }
    }

    /// A random well-posed model (Q, R positive definite), deterministic for a seed.
    pub fn random<Rn: rand::Rng>(nx: usize, nu: usize, rng: &mut Rn) -> Self {
        let mut m = |r, c, s: f64| DMatrix::from_fn(r, c, |_, _| rng.gen_range(-s..s));
        let a = DMatrix::identity(nx, nx) + m(nx, nx, 0.3);
        let b = m(nx, nu, 1.0);
        let c = m(nx, 1, 0.1).column(0).into_owned();
        let lq = m(nx, nx, 1.0);
        let q = &lq * lq.transpose() * 0.1 + DMatrix::identity(nx, nx);
        let lr = m(nu, nu, 1.0);
        let r = &lr * lr.transpose() * 0.1 + DMatrix::identity(nu, nu) * 0.5;
        let n = m(nx, nu, 0.05);
        let qv = m(nx, 1, 1.0).column(0).into_owned();
        let rv = m(nu, 1, 1.0).column(0).into_owned();
        ActionModelLq::new(a, b, c, q, r, n, qv, rv)
    }

    /// Adds control bounds (for Box-FDDP).
    pub fn with_bounds(mut self, lb: DVector<f64>, ub: DVector<f64>) -> Self {
        self.bounds = Some((lb, ub));
        self
    }
}

impl ActionModel for ActionModelLq {
    fn state(&self) -> &State {
        &self.state
    }

    fn nu(&self) -> usize {
        self.b.ncols()
    }

    fn create_data(&self) -> ActionData {
        let nx = self.a.nrows();
        ActionData::new(nx, nx, self.nu(), Box::new(DVector::<f64>::zeros(nx)))
    }

    fn calc(&self, d: &mut ActionData, x: &DVector<f64>, u: Option<&DVector<f64>>) {
        let ws = d.workspace.downcast_mut::<DVector<f64>>().expect("LQ data");
        ws.gemv(1.0, &self.q, x, 0.0);
        let mut cost = 0.5 * x.dot(ws) + self.qv.dot(x);
        match u {
            Some(u) => {
                d.xnext.copy_from(&self.c);
                d.xnext.gemv(1.0, &self.a, x, 1.0);
                d.xnext.gemv(1.0, &self.b, u, 1.0);
                ws.gemv(1.0, &self.n, u, 0.0);
                cost += x.dot(ws) + self.rv.dot(u);
                let mut ru = 0.0;
                for i in 0..u.len() {
                    for j in 0..u.len() {
                        ru += u[i] * self.r[(i, j)] * u[j];
                    }
                }
                cost += 0.5 * ru;
            }
            None => d.xnext.copy_from(x),
        }
        d.cost = cost;
    }

    fn calc_diff(&self, d: &mut ActionData, x: &DVector<f64>, u: Option<&DVector<f64>>) {
        d.lx.copy_from(&self.qv);
        d.lx.gemv(1.0, &self.q, x, 1.0);
        d.lxx.copy_from(&self.q);
        if let Some(u) = u {
            d.fx.copy_from(&self.a);
            d.fu.copy_from(&self.b);
            d.lx.gemv(1.0, &self.n, u, 1.0);
            d.lu.copy_from(&self.rv);
            d.lu.gemv(1.0, &self.r, u, 1.0);
            d.lu.gemv_tr(1.0, &self.n, x, 1.0);
            d.luu.copy_from(&self.r);
            d.lxu.copy_from(&self.n);
        }
    }

    fn control_bounds(&self) -> Option<(&DVector<f64>, &DVector<f64>)> {
        self.bounds.as_ref().map(|(l, u)| (l, u))
    }
}
