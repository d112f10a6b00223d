//! Time integration of a differential model into a discrete action model (Crocoddyl's
//! `IntegratedActionModelEuler`): semi-implicit (symplectic) Euler, `v⁺ = v + a·dt`, `q⁺ = q ⊕ v⁺·dt`, with the
//! running cost `l·dt`.

use super::action::{ActionData, ActionModel};
use super::contact_fwd::{DifferentialContactFwdDynamics, DifferentialData};
use super::state::State;
use crate::algorithms::configuration::{Argument, jintegrate_view};
use nalgebra::{DMatrix, DVector};

/// The integration scheme (a closed set).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Scheme {
    /// Semi-implicit (symplectic) Euler.
    Euler,
}

/// A differential model integrated over one time step.
pub struct IntegratedActionModel {
    /// The continuous-time model.
    pub diff: DifferentialContactFwdDynamics,
    /// Time step (s).
    pub dt: f64,
    /// Scheme.
    pub scheme: Scheme,
}

struct Workspace {
    d: DifferentialData,
    dx: DVector<f64>,
    jq_first: DMatrix<f64>,
    jq_second: DMatrix<f64>,
    tmp: DMatrix<f64>,
}

impl IntegratedActionModel {
    /// Euler integration of `diff` with step `dt`.
    pub fn euler(diff: DifferentialContactFwdDynamics, dt: f64) -> Self {
        IntegratedActionModel {
            diff,
            dt,
            scheme: Scheme::Euler,
        }
    }

    /// The differential data of a node's action data (to read accelerations, contact forces, kinematics).
    pub fn differential_data(data: &mut ActionData) -> &mut DifferentialData {
        &mut data.ws::<Workspace>().d
    }
}

impl ActionModel for IntegratedActionModel {
    fn state(&self) -> &State {
        &self.diff.state
    }

    fn nu(&self) -> usize {
        self.diff.nu()
    }

    fn create_data(&self) -> ActionData {
        let nv = self.diff.model.nv;
        let ws = Workspace {
            d: self.diff.create_data(),
            dx: DVector::zeros(2 * nv),
            jq_first: DMatrix::zeros(nv, nv),
            jq_second: DMatrix::zeros(nv, nv),
            tmp: DMatrix::zeros(nv, nv.max(self.nu())),
        };
        ActionData::new(self.diff.state.nx(), 2 * nv, self.nu(), Box::new(ws))
    }

    fn calc(&self, data: &mut ActionData, x: &DVector<f64>, u: Option<&DVector<f64>>) {
        let nv = self.diff.model.nv;
        let nq = self.diff.model.nq;
        let dt = self.dt;
        let ws = data
            .workspace
            .downcast_mut::<Workspace>()
            .expect("integrated action data");
        self.diff.calc(&mut ws.d, x, u);
        if u.is_none() {
            data.xnext.copy_from(x);
            data.cost = ws.d.cost;
            return;
        }
        for k in 0..nv {
            let a = ws.d.a[k];
            ws.dx[k] = (x[nq + k] + a * dt) * dt;
            ws.dx[nv + k] = a * dt;
        }
        self.diff.state.integrate(x, &ws.dx, &mut data.xnext);
        data.cost = ws.d.cost * dt;
    }

    fn calc_diff(&self, data: &mut ActionData, x: &DVector<f64>, u: Option<&DVector<f64>>) {
        let m = &*self.diff.model;
        let (nq, nv) = (m.nq, m.nv);
        let dt = self.dt;
        let ws = data
            .workspace
            .downcast_mut::<Workspace>()
            .expect("integrated action data");
        self.diff.calc_diff(&mut ws.d, x, u);
        let c = &ws.d.costs;
        if u.is_none() {
            data.lx.copy_from(&c.lx);
            data.lxx.copy_from(&c.lxx);
            return;
        }
        let q = &x.as_slice()[..nq];
        let dxq = &ws.dx.as_slice()[..nv];
        jintegrate_view(m, q, dxq, Argument::First, &mut ws.jq_first.as_view_mut());
        jintegrate_view(m, q, dxq, Argument::Second, &mut ws.jq_second.as_view_mut());
        let (fa, fu_a) = (&ws.d.fx, &ws.d.fu);
        let dt2 = dt * dt;
        // Rows of q⁺: Aq + Bq·∂a/∂q·dt², Bq·(I + ∂a/∂v·dt)·dt.
        {
            let mut b = data.fx.view_mut((0, 0), (nv, nv));
            b.copy_from(&ws.jq_first);
            b.gemm(dt2, &ws.jq_second, &fa.columns(0, nv), 1.0);
        }
        {
            let mut b = data.fx.view_mut((0, nv), (nv, nv));
            b.copy_from(&ws.jq_second);
            b *= dt;
            b.gemm(dt2, &ws.jq_second, &fa.columns(nv, nv), 1.0);
        }
        // Rows of v⁺: ∂a/∂q·dt, I + ∂a/∂v·dt.
        for j in 0..2 * nv {
            for i in 0..nv {
                data.fx[(nv + i, j)] = fa[(i, j)] * dt + if j == nv + i { 1.0 } else { 0.0 };
            }
        }
        let nu = self.nu();
        data.fu
            .view_mut((0, 0), (nv, nu))
            .gemm(dt2, &ws.jq_second, fu_a, 0.0);
        for j in 0..nu {
            for i in 0..nv {
                data.fu[(nv + i, j)] = fu_a[(i, j)] * dt;
            }
        }
        data.lx.copy_from(&c.lx);
        data.lx *= dt;
        data.lu.copy_from(&c.lu);
        data.lu *= dt;
        data.lxx.copy_from(&c.lxx);
        data.lxx *= dt;
        data.lxu.copy_from(&c.lxu);
        data.lxu *= dt;
        data.luu.copy_from(&c.luu);
        data.luu *= dt;
        let _ = &ws.tmp;
    }

    fn control_bounds(&self) -> Option<(&DVector<f64>, &DVector<f64>)> {
        self.diff.bounds.as_ref().map(|(l, u)| (l, u))
    }

    fn quasi_static(&self, data: &mut ActionData, x: &DVector<f64>, u: &mut DVector<f64>) {
        let ws = data
            .workspace
            .downcast_mut::<Workspace>()
            .expect("integrated action data");
        u.copy_from(&self.diff.quasi_static(&mut ws.d, x));
    }
}
