//! Derivatives of frame velocities and accelerations with respect to `(q, v, a)` (tangent space of q).
//!
//! With the world-frame derivation of the RNEA derivatives (see [`derivatives`](super::derivatives)): for a frame
//! on joint i, a coordinate k of an ancestor-or-self joint J (world column `s`, parent p) and `X = oMf`,
//! `∂v_f/∂q_k = X⁻¹(−s×v_p)`, `∂v_f/∂q̇_k = X⁻¹s`, `∂a_f/∂q_k = X⁻¹(−s×a_p − (s×v_p)×(v_i − v_p))`,
//! `∂a_f/∂q̇_k = X⁻¹(s×v_i + (v_p + v_J)×s)` and `∂a_f/∂q̈_k = X⁻¹s`, with true (gravity-free) accelerations.

use super::ReferenceFrame;
use super::jacobians::{centered, fill_joint_jacobians, get_col, set_col};
use crate::multibody::{Data, Model};
use crate::spatial::{Motion, skew};
use nalgebra::{DVector, Matrix3, Matrix6xX};

/// Kinematics for the derivative queries: placements, local and world velocities and accelerations (world ones
/// in `data.ov` / `data.oa_gf`, the latter with the gravity offset as the RNEA derivatives leave it), and `data.j`.
pub fn forward_kinematics_derivatives(
    model: &Model,
    data: &mut Data,
    q: &DVector<f64>,
    v: &DVector<f64>,
    a: &DVector<f64>,
) {
    super::forward_kinematics_acc(model, data, q, v, a);
    super::update_frame_placements(model, data);
    fill_joint_jacobians(model, data);
    data.ov[0] = Motion::zero();
    data.oa_gf[0] = model.gravity.scale(-1.0);
    let g = model.gravity.scale(-1.0);
    for i in 1..model.njoints {
        let o = centered(data, i);
        data.ov[i] = o.act_motion(&data.v[i]);
        data.oa_gf[i] = o.act_motion(&data.a[i]) + g;
    }
}

/// `∂v_f/∂q` and `∂v_f/∂v` of a frame's spatial velocity in `rf` (Local or LocalWorldAligned; `World` is not
/// provided and yields NaN), from the state of the last [`forward_kinematics_derivatives`] (or
/// [`rnea_derivatives`](super::derivatives::rnea_derivatives)).
pub fn frame_velocity_derivatives(
    model: &Model,
    data: &Data,
    frame: usize,
    rf: ReferenceFrame,
    dv_dq: &mut Matrix6xX<f64>,
    dv_dv: &mut Matrix6xX<f64>,
) {
    crate::linalg::set_zero(dv_dq);
    crate::linalg::set_zero(dv_dv);
    let f = &model.frames[frame];
    let x = centered(data, f.parent).compose(&f.placement);
    for &jj in &model.supports[f.parent] {
        let vp = data.ov[model.parents[jj]];
        let iv = model.idx_v[jj];
        for k in iv..iv + model.kinds[jj].nv() {
            let s = get_col(&data.j, k);
            set_col(dv_dq, k, &x.act_inv_motion(&s.cross(&vp).scale(-1.0)));
            set_col(dv_dv, k, &x.act_inv_motion(&s));
        }
    }
    if rf == ReferenceFrame::LocalWorldAligned {
        // v_lwa = R v_local for both parts: ∂(R x)/∂q = R(∂x/∂q − [x]ₓ J_ang), with J_ang = ∂ω_local/∂v.
        let vl = f.placement.act_inv_motion(&data.v[f.parent]);
        to_world_aligned(&x.rotation, &vl, dv_dq, dv_dv);
    } else if rf == ReferenceFrame::World {
        // Not provided (no cost needs it): NaN makes any use visible instead of silently wrong.
        dv_dq.fill(f64::NAN);
        dv_dv.fill(f64::NAN);
    }
}

fn to_world_aligned(
    r: &Matrix3<f64>,
    vl: &Motion,
    dq: &mut Matrix6xX<f64>,
    dv: &mut Matrix6xX<f64>,
) {
    let sl = skew(&vl.linear);
    let sa = skew(&vl.angular);
    for c in 0..dq.ncols() {
        let jang = dv.fixed_view::<3, 1>(3, c).into_owned();
        let lin = dq.fixed_view::<3, 1>(0, c) - sl * jang;
        let ang = dq.fixed_view::<3, 1>(3, c) - sa * jang;
        dq.fixed_view_mut::<3, 1>(0, c).copy_from(&(r * lin));
        dq.fixed_view_mut::<3, 1>(3, c).copy_from(&(r * ang));
        let l2 = r * dv.fixed_view::<3, 1>(0, c);
        let a2 = r * jang;
        dv.fixed_view_mut::<3, 1>(0, c).copy_from(&l2);
        dv.fixed_view_mut::<3, 1>(3, c).copy_from(&a2);
    }
}

/// `∂v_f/∂q`, `∂a_f/∂q`, `∂a_f/∂v` of a frame's LOCAL spatial velocity and acceleration (`∂v_f/∂v = ∂a_f/∂a` is
/// the LOCAL frame Jacobian), from the state of the last [`forward_kinematics_derivatives`] or RNEA derivatives.
pub fn frame_acceleration_derivatives(
    model: &Model,
    data: &Data,
    frame: usize,
    dv_dq: &mut Matrix6xX<f64>,
    da_dq: &mut Matrix6xX<f64>,
    da_dv: &mut Matrix6xX<f64>,
) {
    crate::linalg::set_zero(dv_dq);
    crate::linalg::set_zero(da_dq);
    crate::linalg::set_zero(da_dv);
    let f = &model.frames[frame];
    let i = f.parent;
    let x = centered(data, i).compose(&f.placement);
    let g = model.gravity;
    let vi = data.ov[i];
    for &jj in &model.supports[i] {
        let p = model.parents[jj];
        let vp = data.ov[p];
        let ap = data.oa_gf[p] + g; // true acceleration of the parent
        let vj = data.ov[jj];
        let iv = model.idx_v[jj];
        for k in iv..iv + model.kinds[jj].nv() {
            let s = get_col(&data.j, k);
            let u = s.cross(&vp);
            set_col(dv_dq, k, &x.act_inv_motion(&u.scale(-1.0)));
            let daq = (s.cross(&ap) + u.cross(&(vi - vp))).scale(-1.0);
            set_col(da_dq, k, &x.act_inv_motion(&daq));
            let dav = s.cross(&vi) + (vp + vj).cross(&s);
            set_col(da_dv, k, &x.act_inv_motion(&dav));
        }
    }
}
