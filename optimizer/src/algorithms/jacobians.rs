//! Joint and frame Jacobians.

use crate::multibody::{Data, JointKind, Model};
use crate::spatial::{Motion, SE3};
use nalgebra::{DVector, Matrix6xX, Vector3};

/// The frame in which a velocity or a Jacobian is expressed (Pinocchio's `ReferenceFrame`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "SCREAMING_SNAKE_CASE")]
pub enum ReferenceFrame {
    /// The frame itself.
    Local,
    /// Origin at the frame, axes of the world.
    LocalWorldAligned,
    /// The world frame (spatial velocity at the world origin).
    World,
}

/// Fills `data.j` with every joint's motion subspace in the world frame, after computing the placements at `q`.
pub fn compute_joint_jacobians(model: &Model, data: &mut Data, q: &DVector<f64>) {
    super::forward_kinematics(model, data, q);
    fill_joint_jacobians(model, data);
}

/// The placement of joint `i` in world axes about `data.origin` (see [`Data::origin`]).
#[inline]
pub(crate) fn centered(data: &Data, i: usize) -> SE3 {
    let o = &data.o_mi[i];
    SE3::new(o.rotation, o.translation - data.origin)
}

/// `data.j` (about `data.origin`, set here to the root joint's position) from the placements in `data.o_mi`.
pub(crate) fn fill_joint_jacobians(model: &Model, data: &mut Data) {
    data.origin = if model.njoints > 1 {
        data.o_mi[1].translation
    } else {
        Vector3::zeros()
    };
    for i in 1..model.njoints {
        let o = centered(data, i);
        let iv = model.idx_v[i];
        match &model.kinds[i] {
            JointKind::FreeFlyer => {
                for k in 0..6 {
                    let mut e = [0.0; 6];
                    e[k] = 1.0;
                    let m = o.act_motion(&Motion::new(
                        Vector3::new(e[0], e[1], e[2]),
                        Vector3::new(e[3], e[4], e[5]),
                    ));
                    set_col(&mut data.j, iv + k, &m);
                }
            }
            JointKind::Revolute { axis } => {
                let m = o.act_motion(&Motion::new(Vector3::zeros(), *axis));
                set_col(&mut data.j, iv, &m);
            }
        }
    }
}

#[inline]
pub(crate) fn set_col(j: &mut Matrix6xX<f64>, c: usize, m: &Motion) {
    let mut col = j.column_mut(c);
    col[0] = m.linear.x;
    col[1] = m.linear.y;
    col[2] = m.linear.z;
    col[3] = m.angular.x;
    col[4] = m.angular.y;
    col[5] = m.angular.z;
}

#[inline]
pub(crate) fn get_col(j: &Matrix6xX<f64>, c: usize) -> Motion {
    let col = j.column(c);
    Motion::new(
        Vector3::new(col[0], col[1], col[2]),
        Vector3::new(col[3], col[4], col[5]),
    )
}

/// Jacobian of a frame (6 × nv, zero outside the frame's supporting joints), from `data.j` and `data.o_mi` (call
/// [`compute_joint_jacobians`] first). Rows are `[v; ω]` of the frame in `rf`.
pub fn frame_jacobian(
    model: &Model,
    data: &Data,
    frame: usize,
    rf: ReferenceFrame,
    out: &mut Matrix6xX<f64>,
) {
    crate::linalg::set_zero(out);
    let f = &model.frames[frame];
    let o_mf = centered(data, f.parent).compose(&f.placement);
    for &jnt in &model.supports[f.parent] {
        let iv = model.idx_v[jnt];
        for c in iv..iv + model.kinds[jnt].nv() {
            let w = get_col(&data.j, c);
            let m = match rf {
                ReferenceFrame::World => {
                    Motion::new(w.linear + data.origin.cross(&w.angular), w.angular)
                }
                ReferenceFrame::Local => o_mf.act_inv_motion(&w),
                ReferenceFrame::LocalWorldAligned => {
                    Motion::new(w.linear - o_mf.translation.cross(&w.angular), w.angular)
                }
            };
            set_col(out, c, &m);
        }
    }
}
