//! Forward kinematics: joint and frame placements, velocities and accelerations.

use super::ReferenceFrame;
use crate::multibody::{Data, JointKind, Model, joint_transform};
use crate::spatial::Motion;
use nalgebra::{DVector, Vector3};

#[inline]
pub(crate) fn joint_motion(kind: &JointKind, v: &[f64]) -> Motion {
    match kind {
        JointKind::FreeFlyer => Motion::new(
            Vector3::new(v[0], v[1], v[2]),
            Vector3::new(v[3], v[4], v[5]),
        ),
        JointKind::Revolute { axis } => Motion::new(Vector3::zeros(), axis * v[0]),
    }
}

/// Joint placements `liMi` and `oMi` at configuration `q`.
pub fn forward_kinematics(model: &Model, data: &mut Data, q: &DVector<f64>) {
    for i in 1..model.njoints {
        let qi = &q.as_slice()[model.idx_q[i]..model.idx_q[i] + model.kinds[i].nq()];
        data.li_mi[i] = model.placements[i].compose(&joint_transform(&model.kinds[i], qi));
        let p = model.parents[i];
        data.o_mi[i] = if p == 0 {
            data.li_mi[i]
        } else {
            data.o_mi[p].compose(&data.li_mi[i])
        };
    }
}

/// Placements and joint spatial velocities (local frames).
pub fn forward_kinematics_vel(model: &Model, data: &mut Data, q: &DVector<f64>, v: &DVector<f64>) {
    forward_kinematics(model, data, q);
    data.v[0] = Motion::zero();
    for i in 1..model.njoints {
        let vi = &v.as_slice()[model.idx_v[i]..model.idx_v[i] + model.kinds[i].nv()];
        let vj = joint_motion(&model.kinds[i], vi);
        let p = model.parents[i];
        data.v[i] = data.li_mi[i].act_inv_motion(&data.v[p]) + vj;
    }
}

/// Placements, velocities and spatial accelerations (local frames, gravity not included).
pub fn forward_kinematics_acc(
    model: &Model,
    data: &mut Data,
    q: &DVector<f64>,
    v: &DVector<f64>,
    a: &DVector<f64>,
) {
    forward_kinematics(model, data, q);
    data.v[0] = Motion::zero();
    data.a[0] = Motion::zero();
    for i in 1..model.njoints {
        let r = model.idx_v[i]..model.idx_v[i] + model.kinds[i].nv();
        let vj = joint_motion(&model.kinds[i], &v.as_slice()[r.clone()]);
        let aj = joint_motion(&model.kinds[i], &a.as_slice()[r]);
        let p = model.parents[i];
        data.v[i] = data.li_mi[i].act_inv_motion(&data.v[p]) + vj;
        // The joints here have constant motion subspaces in their own frame, so c_J = 0.
        data.a[i] = data.li_mi[i].act_inv_motion(&data.a[p]) + aj + data.v[i].cross(&vj);
    }
}

/// Frame placements `oMf` from the joint placements of the last kinematics call.
pub fn update_frame_placements(model: &Model, data: &mut Data) {
    for (k, f) in model.frames.iter().enumerate() {
        data.o_mf[k] = if f.parent == 0 {
            f.placement
        } else {
            data.o_mi[f.parent].compose(&f.placement)
        };
    }
}

fn express(model: &Model, data: &Data, frame: usize, local: Motion, rf: ReferenceFrame) -> Motion {
    match rf {
        ReferenceFrame::Local => local,
        ReferenceFrame::LocalWorldAligned => {
            let f = &model.frames[frame];
            let r = data.o_mi[f.parent].rotation * f.placement.rotation;
            Motion::new(r * local.linear, r * local.angular)
        }
        ReferenceFrame::World => {
            let f = &model.frames[frame];
            data.o_mi[f.parent].compose(&f.placement).act_motion(&local)
        }
    }
}

/// Spatial velocity of a frame (needs [`forward_kinematics_vel`] or later).
pub fn frame_velocity(model: &Model, data: &Data, frame: usize, rf: ReferenceFrame) -> Motion {
    let f = &model.frames[frame];
    let local = f.placement.act_inv_motion(&data.v[f.parent]);
    express(model, data, frame, local, rf)
}

/// Spatial acceleration of a frame (needs [`forward_kinematics_acc`]).
pub fn frame_acceleration(model: &Model, data: &Data, frame: usize, rf: ReferenceFrame) -> Motion {
    let f = &model.frames[frame];
    let local = f.placement.act_inv_motion(&data.a[f.parent]);
    express(model, data, frame, local, rf)
}

/// Classical acceleration of a frame: the linear part is the acceleration of the frame origin (`a + ω × v`); the
/// angular part is the angular acceleration. Needs [`forward_kinematics_acc`].
pub fn frame_classical_acceleration(
    model: &Model,
    data: &Data,
    frame: usize,
    rf: ReferenceFrame,
) -> Motion {
    let f = &model.frames[frame];
    let v = f.placement.act_inv_motion(&data.v[f.parent]);
    let mut a = f.placement.act_inv_motion(&data.a[f.parent]);
    a.linear += v.angular.cross(&v.linear);
    express(model, data, frame, a, rf)
}
