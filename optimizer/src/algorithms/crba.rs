//! Composite rigid-body algorithm: the joint-space inertia matrix.

use super::jacobians::{centered, fill_joint_jacobians, get_col};
use crate::multibody::{Data, Model};
use crate::spatial::Motion;
use nalgebra::{DVector, Vector6};

/// `M(q)` in `data.m` (both triangles). Also fills `data.o_mi` and `data.j`.
pub fn crba<'a>(model: &Model, data: &'a mut Data, q: &DVector<f64>) -> &'a nalgebra::DMatrix<f64> {
    super::forward_kinematics(model, data, q);
    crba_at_placements(model, data)
}

/// [`crba`] at the joint placements already in `data.o_mi` (e.g. from an RNEA at the same q, which computes
/// them exactly as [`forward_kinematics`](super::forward_kinematics) would).
pub(crate) fn crba_at_placements<'a>(
    model: &Model,
    data: &'a mut Data,
) -> &'a nalgebra::DMatrix<f64> {
    fill_joint_jacobians(model, data);
    // Composite inertias in the world frame, accumulated leaf to root.
    for i in 1..model.njoints {
        data.ycrb[i] = model.inertias[i].transformed(&centered(data, i)).matrix();
    }
    for i in (1..model.njoints).rev() {
        let iv = model.idx_v[i];
        let ni = model.kinds[i].nv();
        for c in iv..iv + ni {
            let s = get_col(&data.j, c).to_vector();
            let fcol: Vector6<f64> = data.ycrb[i] * s;
            // Row entries for every supporting dof (the joint's own and its ancestors').
            for &jnt in &model.supports[i] {
                let jv = model.idx_v[jnt];
                for r in jv..jv + model.kinds[jnt].nv() {
                    if r > c {
                        continue;
                    }
                    let sr: Motion = get_col(&data.j, r);
                    let val = sr.to_vector().dot(&fcol);
                    data.m[(r, c)] = val;
                    data.m[(c, r)] = val;
                }
            }
        }
        let p = model.parents[i];
        if p > 0 {
            let y = data.ycrb[i];
            data.ycrb[p] += y;
        }
    }
    &data.m
}
