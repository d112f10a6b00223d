//! A fixed 42-DoF benchmark and test problem: the subject standing on both feet (two 6D sole contacts) shifts
//! its centre of mass to a target and holds it. Used by the solver tests, the criterion benches and
//! `gait bench solver`.

use super::contact_fwd::{DifferentialContactFwdDynamics, NamedContact};
use super::costs::residuals::{
    ResidualComPosition, ResidualContactForce, ResidualControl, ResidualState,
};
use super::costs::{Activation, CostSum};
use super::integrated::IntegratedActionModel;
use super::{ActionModel, ShootingProblem, State};
use crate::algorithms::contact::{ContactKind, RigidContact};
use crate::algorithms::{
    center_of_mass, configuration::neutral, forward_kinematics, update_frame_placements,
};
use crate::multibody::{Data, Model, ModelError};
use nalgebra::{DVector, Vector3};
use std::sync::Arc;

/// The standing pose: neutral joints, the base raised so that the lowest sole sits at z = 0.
pub fn standing_state(model: &Model) -> Result<DVector<f64>, ModelError> {
    let mut q = neutral(model);
    let mut d = Data::new(model);
    forward_kinematics(model, &mut d, &q);
    update_frame_placements(model, &mut d);
    let r = model.get_frame_id("sole_r")?;
    let l = model.get_frame_id("sole_l")?;
    let zmin = d.o_mf[r].translation.z.min(d.o_mf[l].translation.z);
    q[2] -= zmin;
    let mut x = DVector::zeros(model.nq + model.nv);
    x.rows_mut(0, model.nq).copy_from(&q);
    Ok(x)
}

/// The problem: `nodes` running nodes of `dt`, both soles in 6D contact at their standing placements (Baumgarte
/// gains [100, 20]), CoM tracking of `x0`'s CoM + `com_shift` (weight 1e4), state regularization towards x0
/// (0.1, 10 at the terminal node), torque regularization (1e-3).
pub fn standing_problem(
    model: Arc<Model>,
    nodes: usize,
    dt: f64,
    com_shift: Vector3<f64>,
) -> Result<ShootingProblem, ModelError> {
    let x0 = standing_state(&model)?;
    standing_problem_from(model, x0, nodes, dt, com_shift, None)
}

/// The contact frames of the standing problem, in its order.
pub const STANDING_CONTACTS: [&str; 2] = ["sole_r", "sole_l"];

/// [`standing_problem`] from a given `x0` (the soles' contact placements are theirs in `x0`). With
/// `force_weight`, each running node also regularizes each sole's wrench (in the sole frame) towards half the
/// body weight straight up, with that weight (per N²).
pub fn standing_problem_from(
    model: Arc<Model>,
    x0: DVector<f64>,
    nodes: usize,
    dt: f64,
    com_shift: Vector3<f64>,
    force_weight: Option<f64>,
) -> Result<ShootingProblem, ModelError> {
    let q0 = x0.rows(0, model.nq).into_owned();
    let mut d = Data::new(&model);
    let com_target = center_of_mass(&model, &mut d, &q0) + com_shift;
    forward_kinematics(&model, &mut d, &q0);
    update_frame_placements(&model, &mut d);
    let contacts: Vec<NamedContact> = STANDING_CONTACTS
        .iter()
        .map(|&n| {
            let frame = model.get_frame_id(n)?;
            Ok(NamedContact {
                name: n.into(),
                contact: RigidContact {
                    kind: ContactKind::Placement6D,
                    frame,
                    reference: d.o_mf[frame],
                    gains: [100.0, 20.0],
                },
            })
        })
        .collect::<Result<_, ModelError>>()?;
    let state = State::multibody(model.clone());
    let nu = model.nu();
    let half_weight = 0.5 * model.total_mass() * model.gravity.linear.norm();
    let costs = |terminal: bool| {
        let mut c = CostSum::new();
        c.add(
            "com",
            Box::new(ResidualComPosition::new(model.clone(), com_target)),
            Activation::Quadratic,
            1e4,
        );
        c.add(
            "posture",
            Box::new(ResidualState {
                state: state.clone(),
                reference: x0.clone(),
            }),
            Activation::Quadratic,
            if terminal { 10.0 } else { 0.1 },
        );
        if !terminal {
            if let Some(w) = force_weight {
                for (i, name) in STANDING_CONTACTS.iter().enumerate() {
                    c.add(
                        format!("force_{name}"),
                        Box::new(ResidualContactForce::new(
                            i,
                            DVector::from_column_slice(&[0.0, 0.0, half_weight, 0.0, 0.0, 0.0]),
                        )),
                        Activation::Quadratic,
                        w,
                    );
                }
            }
            c.add(
                "torque",
                Box::new(ResidualControl {
                    reference: DVector::zeros(nu),
                }),
                Activation::Quadratic,
                1e-3,
            );
        }
        c
    };
    let running: Vec<Arc<dyn ActionModel>> = (0..nodes)
        .map(|_| {
            let diff =
                DifferentialContactFwdDynamics::new(model.clone(), contacts.clone(), costs(false));
            Arc::new(IntegratedActionModel::euler(diff, dt)) as Arc<dyn ActionModel>
        })
        .collect();
    let terminal = Arc::new(IntegratedActionModel::euler(
        DifferentialContactFwdDynamics::new(model.clone(), contacts, costs(true)),
        dt,
    ));
    Ok(ShootingProblem::new(x0, running, terminal))
}
