//! Articulated-body algorithm: forward dynamics without contacts.

use super::kinematics::joint_motion;
use crate::multibody::{Data, JointKind, Model, joint_transform};
use crate::spatial::Motion;
use nalgebra::{DVector, Matrix6, Vector6};

/// Joint accelerations `a = M⁻¹(τ − b)` into `data.ddq` (also returned). Fills placements, velocities and
/// `data.a_gf` (accelerations including the gravity offset).
pub fn aba<'a>(
    model: &Model,
    data: &'a mut Data,
    q: &DVector<f64>,
    v: &DVector<f64>,
    tau: &DVector<f64>,
) -> &'a DVector<f64> {
    data.v[0] = Motion::zero();
    // Pass 1: kinematics, velocity products, rigid-body inertias and bias forces.
    for i in 1..model.njoints {
        let kind = &model.kinds[i];
        let iq = model.idx_q[i];
        let iv = model.idx_v[i];
        data.li_mi[i] =
            model.placements[i].compose(&joint_transform(kind, &q.as_slice()[iq..iq + kind.nq()]));
        let p = model.parents[i];
        data.o_mi[i] = if p == 0 {
            data.li_mi[i]
        } else {
            data.o_mi[p].compose(&data.li_mi[i])
        };
        let vj = joint_motion(kind, &v.as_slice()[iv..iv + kind.nv()]);
        data.v[i] = data.li_mi[i].act_inv_motion(&data.v[p]) + vj;
        data.c[i] = data.v[i].cross(&vj);
        let inr = &model.inertias[i];
        data.ia[i] = inr.matrix();
        data.pa[i] = data.v[i].cross_force(&inr.apply(&data.v[i])).to_vector();
    }
    // Pass 2: articulated inertias, leaf to root.
    for i in (1..model.njoints).rev() {
        let iv = model.idx_v[i];
        let p = model.parents[i];
        let (ia_a, pa_a) = match &model.kinds[i] {
            JointKind::Revolute { axis } => {
                let ia = &data.ia[i];
                let u = ia.fixed_view::<6, 3>(0, 3) * axis;
                let d = axis.dot(&u.fixed_rows::<3>(3));
                let dinv = 1.0 / d;
                let uval = tau[iv] - axis.dot(&data.pa[i].fixed_rows::<3>(3));
                data.aba_u[i] = u;
                data.aba_dinv[i] = dinv;
                data.aba_uval[i] = uval;
                if p == 0 {
                    continue;
                }
                let ia_a = ia - u * u.transpose() * dinv;
                let pa_a = data.pa[i] + ia_a * data.c[i].to_vector() + u * (dinv * uval);
                (ia_a, pa_a)
            }
            JointKind::FreeFlyer => {
                if p == 0 {
                    continue;
                }
                // S = I: the articulated inertia passed up vanishes and the bias becomes the applied wrench.
                let t = Vector6::from_column_slice(&tau.as_slice()[iv..iv + 6]);
                (Matrix6::zeros(), t)
            }
        };
        let x = data.li_mi[i].inverse_action_matrix();
        let contrib = x.transpose() * ia_a * x;
        data.ia[p] += contrib;
        let f = data.li_mi[i].act_force(&crate::spatial::Force {
            linear: pa_a.fixed_rows::<3>(0).into_owned(),
            angular: pa_a.fixed_rows::<3>(3).into_owned(),
        });
        data.pa[p] += f.to_vector();
    }
    // Pass 3: accelerations, root to leaf.
    data.a_gf[0] = model.gravity.scale(-1.0);
    for i in 1..model.njoints {
        let iv = model.idx_v[i];
        let p = model.parents[i];
        let ap = data.li_mi[i].act_inv_motion(&data.a_gf[p]) + data.c[i];
        match &model.kinds[i] {
            JointKind::Revolute { axis } => {
                let qdd =
                    data.aba_dinv[i] * (data.aba_uval[i] - data.aba_u[i].dot(&ap.to_vector()));
                data.ddq[iv] = qdd;
                data.a_gf[i] = ap + Motion::new(nalgebra::Vector3::zeros(), axis * qdd);
            }
            JointKind::FreeFlyer => {
                let t = Vector6::from_column_slice(&tau.as_slice()[iv..iv + 6]);
                let rhs = t - data.pa[i] - data.ia[i] * ap.to_vector();
                let qdd = data.ia[i]
                    .cholesky()
                    .map(|c| c.solve(&rhs))
                    .unwrap_or_else(|| Vector6::repeat(f64::NAN));
                for k in 0..6 {
                    data.ddq[iv + k] = qdd[k];
                }
                data.a_gf[i] = ap + Motion::from_vector(&qdd);
            }
        }
    }
    &data.ddq
}
