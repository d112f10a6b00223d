//! Centre of mass: position, velocity and Jacobian.

use super::jacobians::{fill_joint_jacobians, get_col};
use crate::multibody::{Data, Model};
use nalgebra::{DVector, Vector3};

fn subtree_coms(model: &Model, data: &mut Data) {
    for i in 0..model.njoints {
        data.mass[i] = model.inertias[i].mass;
        data.com[i] = if i == 0 {
            Vector3::zeros()
        } else {
            data.o_mi[i].act_point(&model.inertias[i].lever) * data.mass[i]
        };
    }
    for i in (1..model.njoints).rev() {
        let p = model.parents[i];
        data.mass[p] += data.mass[i];
        let c = data.com[i];
        data.com[p] += c;
    }
    for i in 0..model.njoints {
        if data.mass[i] > 0.0 {
            data.com[i] /= data.mass[i];
        }
    }
}

/// Whole-body centre of mass at `q` (world frame); subtree CoMs and masses go to `data.com` / `data.mass`.
pub fn center_of_mass(model: &Model, data: &mut Data, q: &DVector<f64>) -> Vector3<f64> {
    super::forward_kinematics(model, data, q);
    subtree_coms(model, data);
    data.com[0]
}

/// Whole-body CoM position and velocity at `(q, v)`; the velocity also goes to `data.vcom`.
pub fn center_of_mass_velocity(
    model: &Model,
    data: &mut Data,
    q: &DVector<f64>,
    v: &DVector<f64>,
) -> (Vector3<f64>, Vector3<f64>) {
    super::forward_kinematics_vel(model, data, q, v);
    subtree_coms(model, data);
    let mut p = Vector3::zeros();
    for i in 1..model.njoints {
        let inr = &model.inertias[i];
        let vi = &data.v[i];
        let vc = vi.linear + vi.angular.cross(&inr.lever);
        p += data.o_mi[i].rotation * vc * inr.mass;
    }
    data.vcom = p / data.mass[0];
    (data.com[0], data.vcom)
}

/// The CoM Jacobian (3 × nv) at `q` into `data.jcom`; returns the CoM. Also fills `data.j`.
pub fn com_jacobian(model: &Model, data: &mut Data, q: &DVector<f64>) -> Vector3<f64> {
    super::forward_kinematics(model, data, q);
    fill_joint_jacobians(model, data);
    subtree_coms(model, data);
    let total = data.mass[0];
    for i in 1..model.njoints {
        let ratio = data.mass[i] / total;
        let c = data.com[i] - data.origin;
        let iv = model.idx_v[i];
        for k in iv..iv + model.kinds[i].nv() {
            let s = get_col(&data.j, k);
            let col = (s.linear + s.angular.cross(&c)) * ratio;
            data.jcom.set_column(k, &col);
        }
    }
    data.com[0]
}
