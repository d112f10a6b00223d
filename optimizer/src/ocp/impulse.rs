//! The impulse action model of contact creation (Crocoddyl's `ActionModelImpulseFwdDynamics`): at a heel strike
//! the velocity jumps to `v⁺` that stops the new contacts (restitution e), the configuration is unchanged, and the
//! node has no control.

use super::action::{ActionData, ActionModel};
use super::contact_fwd::NamedContact;
use super::costs::{CostSum, CostSumData, Shared};
use super::state::State;
use crate::algorithms::contact::{
    ContactData, RigidContact, impulse_dynamics, impulse_dynamics_derivatives,
};
use crate::algorithms::kinematics_derivatives::forward_kinematics_derivatives;
use crate::algorithms::{forward_kinematics_vel, update_frame_placements};
use crate::multibody::{Data, Model};
use nalgebra::DVector;
use std::sync::Arc;

/// Impulse dynamics of a contact set, with costs on the state and the impulses.
pub struct ActionModelImpulse {
    /// The multibody state.
    pub state: State,
    /// The model.
    pub model: Arc<Model>,
    /// Contacts created by the impulse.
    pub contacts: Vec<NamedContact>,
    rigid: Vec<RigidContact>,
    /// Costs of the node (residuals depending on u see an empty control; contact-force residuals read the
    /// impulses).
    pub costs: CostSum,
    /// Restitution coefficient (0: plastic impact).
    pub restitution: f64,
    /// Regularization of `J M⁻¹ Jᵀ`.
    pub damping: f64,
}

struct Workspace {
    pin: Data,
    contact: ContactData,
    costs: CostSumData,
    q: DVector<f64>,
    v: DVector<f64>,
    empty: DVector<f64>,
    zero: DVector<f64>,
    ok: bool,
}

impl ActionModelImpulse {
    /// An impulse creating `contacts`.
    pub fn new(model: Arc<Model>, contacts: Vec<NamedContact>, costs: CostSum) -> Self {
        let rigid = contacts.iter().map(|c| c.contact.clone()).collect();
        ActionModelImpulse {
            state: State::multibody(model.clone()),
            model,
            contacts,
            rigid,
            costs,
            restitution: 0.0,
            damping: 0.0,
        }
    }
}

impl ActionModel for ActionModelImpulse {
    fn state(&self) -> &State {
        &self.state
    }

    fn nu(&self) -> usize {
        0
    }

    fn create_data(&self) -> ActionData {
        let nv = self.model.nv;
        let ws = Workspace {
            pin: Data::new(&self.model),
            contact: ContactData::new(&self.model, &self.rigid),
            costs: self.costs.create_data(2 * nv, 0),
            q: DVector::zeros(self.model.nq),
            v: DVector::zeros(nv),
            empty: DVector::zeros(0),
            zero: DVector::zeros(nv),
            ok: true,
        };
        ActionData::new(self.state.nx(), 2 * nv, 0, Box::new(ws))
    }

    fn calc(&self, data: &mut ActionData, x: &DVector<f64>, u: Option<&DVector<f64>>) {
        let m = &*self.model;
        let (nq, nv) = (m.nq, m.nv);
        let ws = data
            .workspace
            .downcast_mut::<Workspace>()
            .expect("impulse action data");
        ws.q.copy_from(&x.rows(0, nq));
        ws.v.copy_from(&x.rows(nq, nv));
        let terminal = u.is_none();
        if terminal {
            forward_kinematics_vel(m, &mut ws.pin, &ws.q, &ws.v);
            update_frame_placements(m, &mut ws.pin);
            data.xnext.copy_from(x);
            ws.ok = true;
        } else {
            ws.ok = impulse_dynamics(
                m,
                &mut ws.pin,
                &mut ws.contact,
                &self.rigid,
                &ws.q,
                &ws.v,
                self.restitution,
                self.damping,
            )
            .is_ok();
            data.xnext.rows_mut(0, nq).copy_from(&ws.q);
            data.xnext.rows_mut(nq, nv).copy_from(&ws.contact.v_plus);
            // The costs see the kinematics at (q, v).
            forward_kinematics_vel(m, &mut ws.pin, &ws.q, &ws.v);
            update_frame_placements(m, &mut ws.pin);
        }
        let shared = Shared {
            model: Some(m),
            data: Some(&ws.pin),
            contacts: &self.rigid,
            contact_data: if terminal { None } else { Some(&ws.contact) },
            actuation_offset: nv,
        };
        let uu = if terminal { None } else { Some(&ws.empty) };
        data.cost = if ws.ok {
            self.costs.calc(&mut ws.costs, x, uu, &shared)
        } else {
            f64::NAN
        };
    }

    fn calc_diff(&self, data: &mut ActionData, x: &DVector<f64>, u: Option<&DVector<f64>>) {
        let m = &*self.model;
        let nv = m.nv;
        let ws = data
            .workspace
            .downcast_mut::<Workspace>()
            .expect("impulse action data");
        let terminal = u.is_none();
        data.fx.fill_with_identity();
        if !terminal && ws.ok {
            // The factorizations of the impulse solved in `calc` are still in place (same q).
            impulse_dynamics_derivatives(
                m,
                &mut ws.pin,
                &mut ws.contact,
                &self.rigid,
                &ws.q,
                &ws.v,
                self.restitution,
            );
            data.fx
                .view_mut((nv, 0), (nv, nv))
                .copy_from(&ws.contact.da_dq);
            data.fx
                .view_mut((nv, nv), (nv, nv))
                .copy_from(&ws.contact.da_dv);
            ws.contact.dl_dtau.fill(0.0);
        }
        let z = &ws.empty;
        forward_kinematics_derivatives(m, &mut ws.pin, &ws.q, &ws.v, &ws.zero);
        let shared = Shared {
            model: Some(m),
            data: Some(&ws.pin),
            contacts: &self.rigid,
            contact_data: if terminal { None } else { Some(&ws.contact) },
            actuation_offset: nv,
        };
        let uu = if terminal { None } else { Some(z) };
        self.costs.calc_diff(&mut ws.costs, x, uu, &shared);
        data.lx.copy_from(&ws.costs.lx);
        data.lxx.copy_from(&ws.costs.lxx);
    }
}
