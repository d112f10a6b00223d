//! Analytical derivatives of the dynamics against central finite differences on the manifold.

mod common;

use common::{random_model, random_state, rng};
use gait_optimizer::algorithms::derivatives::{aba_derivatives, rnea_derivatives};
use gait_optimizer::algorithms::{
    ReferenceFrame, aba, compute_joint_jacobians, frame_jacobian, rnea,
};
use gait_optimizer::multibody::{Data, Model};
use gait_optimizer::numdiff::{NumDiff, worst_relative_error};
use gait_optimizer::spatial::Force;
use nalgebra::{DMatrix, DVector, Matrix6xX, Vector3};
use rand::Rng;

fn models() -> Vec<Model> {
    vec![random_model(6, 21), random_model(20, 22)]
}

fn check(name: &str, a: &DMatrix<f64>, n: &DMatrix<f64>, tol: f64) {
    let (e, r, c) = worst_relative_error(a, n);
    assert!(
        e < tol,
        "{name}: relative error {e:.3e} at ({r}, {c}): analytic {} vs numeric {}",
        a[(r, c)],
        n[(r, c)]
    );
}

#[test]
fn rnea_derivatives_match_finite_differences() {
    let nd = NumDiff::default();
    for model in models() {
        let mut d = Data::new(&model);
        let mut r = rng(31);
        for it in 0..6 {
            let (q, v, a, _) = random_state(&model, &mut r);
            let fext: Vec<Force> = (0..model.njoints)
                .map(|_| Force {
                    linear: Vector3::new(
                        r.gen_range(-5.0..5.0),
                        r.gen_range(-5.0..5.0),
                        r.gen_range(-5.0..5.0),
                    ),
                    angular: Vector3::new(
                        r.gen_range(-1.0..1.0),
                        r.gen_range(-1.0..1.0),
                        r.gen_range(-1.0..1.0),
                    ),
                })
                .collect();
            let fx = if it % 2 == 1 {
                Some(fext.as_slice())
            } else {
                None
            };
            rnea_derivatives(&model, &mut d, &q, &v, &a, fx);
            let (dq, dv, m, tau) = (
                d.dtau_dq.clone(),
                d.dtau_dv.clone(),
                d.m.clone(),
                d.tau.clone(),
            );
            let mut d2 = Data::new(&model);
            let mut tau_of = |q: &DVector<f64>, v: &DVector<f64>, a: &DVector<f64>| {
                rnea(&model, &mut d2, q, v, a);
                if let Some(fx) = fx {
                    // τ = RNEA − Σ Jᵀ f_ext: use the derivative routine's own τ with f_ext as the reference.
                    let mut d3 = Data::new(&model);
                    rnea_derivatives(&model, &mut d3, q, v, a, Some(fx));
                    return d3.tau.clone();
                }
                d2.tau.clone()
            };
            // The derivative pass's τ is RNEA(q, v, a) − Σ J_iᵀ f_ext,i (joint frames, LOCAL).
            let mut d4 = Data::new(&model);
            let d2 = &mut d4;
            let mut tref = rnea(&model, d2, &q, &v, &a).clone();
            if let Some(fx) = fx {
                compute_joint_jacobians(&model, d2, &q);
                let mut j = Matrix6xX::zeros(model.nv);
                for i in 1..model.njoints {
                    let fid = model
                        .frames
                        .iter()
                        .position(|f| f.name == model.names[i])
                        .unwrap();
                    frame_jacobian(&model, d2, fid, ReferenceFrame::Local, &mut j);
                    tref -= j.transpose() * fx[i].to_vector();
                }
            }
            assert!(
                (&tref - &tau).amax() < 1e-10 * tau.amax().max(1.0),
                "τ of the derivative pass != RNEA − Jᵀf"
            );
            let nq = nd.jacobian_q(&model, &q, |qq| tau_of(qq, &v, &a));
            check("dtau/dq", &dq, &nq, 1e-6);
            let nv_ = nd.jacobian(&v, |vv| tau_of(&q, vv, &a));
            check("dtau/dv", &dv, &nv_, 1e-6);
            let na = nd.jacobian(&a, |aa| tau_of(&q, &v, aa));
            check("dtau/da = M", &m, &na, 1e-6);
        }
    }
}

#[test]
fn aba_derivatives_match_finite_differences() {
    let nd = NumDiff::default();
    for model in models() {
        let mut d = Data::new(&model);
        let mut r = rng(32);
        for _ in 0..6 {
            let (q, v, _, tau) = random_state(&model, &mut r);
            assert!(aba_derivatives(&model, &mut d, &q, &v, &tau));
            let mut d2 = Data::new(&model);
            let mut f = |q: &DVector<f64>, v: &DVector<f64>, t: &DVector<f64>| {
                aba(&model, &mut d2, q, v, t).clone()
            };
            check(
                "da/dq",
                &d.ddq_dq,
                &nd.jacobian_q(&model, &q, |qq| f(qq, &v, &tau)),
                1e-6,
            );
            check(
                "da/dv",
                &d.ddq_dv,
                &nd.jacobian(&v, |vv| f(&q, vv, &tau)),
                1e-6,
            );
            check(
                "da/dtau",
                &d.minv,
                &nd.jacobian(&tau, |tt| f(&q, &v, tt)),
                1e-6,
            );
        }
    }
}

use gait_optimizer::algorithms::configuration::{
    Argument, difference, integrate, jdifference, jintegrate,
};
use gait_optimizer::algorithms::contact::{
    ContactData, ContactKind, RigidContact, contact_dynamics, contact_dynamics_derivatives,
    impulse_dynamics, impulse_dynamics_derivatives,
};
use gait_optimizer::algorithms::kinematics_derivatives::{
    forward_kinematics_derivatives, frame_acceleration_derivatives, frame_velocity_derivatives,
};
use gait_optimizer::algorithms::{
    forward_kinematics, forward_kinematics_acc, frame_acceleration, frame_velocity,
    update_frame_placements,
};
use gait_optimizer::spatial::{Motion, exp6};

#[test]
fn configuration_jacobians_match_finite_differences() {
    let nd = NumDiff::default();
    for model in models() {
        let mut r = rng(33);
        let mut j = DMatrix::zeros(model.nv, model.nv);
        for _ in 0..5 {
            let (q, v, _, _) = random_state(&model, &mut r);
            let (q1, _, _, _) = random_state(&model, &mut r);
            let base = integrate(&model, &q, &v);
            jintegrate(&model, &q, &v, Argument::First, &mut j);
            let n = nd.jacobian_q(&model, &q, |qq| {
                difference(&model, &base, &integrate(&model, qq, &v))
            });
            check("Jintegrate/dq", &j, &n, 1e-6);
            jintegrate(&model, &q, &v, Argument::Second, &mut j);
            let n = nd.jacobian(&v, |vv| {
                difference(&model, &base, &integrate(&model, &q, vv))
            });
            check("Jintegrate/dv", &j, &n, 1e-6);
            let d0 = difference(&model, &q, &q1);
            jdifference(&model, &q, &q1, Argument::First, &mut j);
            let n = nd.jacobian_q(&model, &q, |qq| difference(&model, qq, &q1) - &d0);
            check("Jdifference/dq0", &j, &n, 1e-6);
            jdifference(&model, &q, &q1, Argument::Second, &mut j);
            let n = nd.jacobian_q(&model, &q1, |qq| difference(&model, &q, qq) - &d0);
            check("Jdifference/dq1", &j, &n, 1e-6);
        }
    }
}

#[test]
fn frame_kinematics_derivatives_match_finite_differences() {
    let nd = NumDiff::default();
    let model = random_model(14, 23);
    let mut d = Data::new(&model);
    let mut r = rng(34);
    let nv = model.nv;
    let (mut dvq, mut dvv, mut daq, mut dav) = (
        Matrix6xX::zeros(nv),
        Matrix6xX::zeros(nv),
        Matrix6xX::zeros(nv),
        Matrix6xX::zeros(nv),
    );
    for _ in 0..4 {
        let (q, v, a, _) = random_state(&model, &mut r);
        forward_kinematics_derivatives(&model, &mut d, &q, &v, &a);
        for fid in (0..model.frames.len()).step_by(3) {
            let vel = |q: &DVector<f64>, v: &DVector<f64>, rf| {
                let mut dd = Data::new(&model);
                forward_kinematics_acc(&model, &mut dd, q, v, &a);
                update_frame_placements(&model, &mut dd);
                DVector::from_column_slice(
                    frame_velocity(&model, &dd, fid, rf).to_vector().as_slice(),
                )
            };
            for rf in [ReferenceFrame::Local, ReferenceFrame::LocalWorldAligned] {
                frame_velocity_derivatives(&model, &d, fid, rf, &mut dvq, &mut dvv);
                let n = nd.jacobian_q(&model, &q, |qq| vel(qq, &v, rf));
                check(
                    "dv_frame/dq",
                    &DMatrix::from_column_slice(6, nv, dvq.as_slice()),
                    &n,
                    1e-6,
                );
                let n = nd.jacobian(&v, |vv| vel(&q, vv, rf));
                check(
                    "dv_frame/dv",
                    &DMatrix::from_column_slice(6, nv, dvv.as_slice()),
                    &n,
                    1e-6,
                );
            }
            frame_acceleration_derivatives(&model, &d, fid, &mut dvq, &mut daq, &mut dav);
            let acc = |q: &DVector<f64>, v: &DVector<f64>| {
                let mut dd = Data::new(&model);
                forward_kinematics_acc(&model, &mut dd, q, v, &a);
                DVector::from_column_slice(
                    frame_acceleration(&model, &dd, fid, ReferenceFrame::Local)
                        .to_vector()
                        .as_slice(),
                )
            };
            check(
                "da_frame/dq",
                &DMatrix::from_column_slice(6, nv, daq.as_slice()),
                &nd.jacobian_q(&model, &q, |qq| acc(qq, &v)),
                1e-6,
            );
            check(
                "da_frame/dv",
                &DMatrix::from_column_slice(6, nv, dav.as_slice()),
                &nd.jacobian(&v, |vv| acc(&q, vv)),
                1e-6,
            );
        }
    }
}

fn contact_sets(model: &Model) -> Vec<Vec<(usize, ContactKind)>> {
    let f = |n: &str| model.frame_id(n).unwrap();
    vec![
        vec![
            (f("tip_19"), ContactKind::Placement6D),
            (f("tip_20"), ContactKind::Placement6D),
        ],
        vec![
            (f("tip_18"), ContactKind::Point3D),
            (f("tip_20"), ContactKind::Point3D),
        ],
        vec![
            (f("tip_18"), ContactKind::Placement6D),
            (f("tip_20"), ContactKind::Point3D),
        ],
    ]
}

#[test]
fn contact_and_impulse_derivatives_match_finite_differences() {
    let nd = NumDiff::default();
    let model = random_model(20, 24);
    let mut d = Data::new(&model);
    let mut r = rng(35);
    for spec in contact_sets(&model) {
        for _ in 0..4 {
            let (q, v, _, tau) = random_state(&model, &mut r);
            forward_kinematics(&model, &mut d, &q);
            update_frame_placements(&model, &mut d);
            let contacts: Vec<RigidContact> = spec
                .iter()
                .map(|&(frame, kind)| {
                    let off = Motion::new(
                        Vector3::new(
                            r.gen_range(-0.02..0.02),
                            r.gen_range(-0.02..0.02),
                            r.gen_range(-0.02..0.02),
                        ),
                        Vector3::new(
                            r.gen_range(-0.05..0.05),
                            r.gen_range(-0.05..0.05),
                            r.gen_range(-0.05..0.05),
                        ),
                    );
                    RigidContact {
                        kind,
                        frame,
                        reference: d.o_mf[frame].compose(&exp6(&off)),
                        gains: [100.0, 20.0],
                    }
                })
                .collect();
            let mut cd = ContactData::new(&model, &contacts);
            contact_dynamics(&model, &mut d, &mut cd, &contacts, &q, &v, &tau, 0.0).unwrap();
            contact_dynamics_derivatives(&model, &mut d, &mut cd, &contacts, &q, &v);
            let mut d2 = Data::new(&model);
            let mut cd2 = ContactData::new(&model, &contacts);
            let mut solve = |q: &DVector<f64>, v: &DVector<f64>, t: &DVector<f64>| {
                contact_dynamics(&model, &mut d2, &mut cd2, &contacts, q, v, t, 0.0).unwrap();
                let mut out = DVector::zeros(model.nv + cd2.nc);
                out.rows_mut(0, model.nv).copy_from(&d2.ddq);
                out.rows_mut(model.nv, cd2.nc).copy_from(&cd2.lambda);
                out
            };
            let stack = |a: &DMatrix<f64>, l: &DMatrix<f64>| {
                let mut m = DMatrix::zeros(a.nrows() + l.nrows(), a.ncols());
                m.rows_mut(0, a.nrows()).copy_from(a);
                m.rows_mut(a.nrows(), l.nrows()).copy_from(l);
                m
            };
            check(
                "contact d(a,λ)/dq",
                &stack(&cd.da_dq, &cd.dl_dq),
                &nd.jacobian_q(&model, &q, |qq| solve(qq, &v, &tau)),
                1e-6,
            );
            check(
                "contact d(a,λ)/dv",
                &stack(&cd.da_dv, &cd.dl_dv),
                &nd.jacobian(&v, |vv| solve(&q, vv, &tau)),
                1e-6,
            );
            check(
                "contact d(a,λ)/dτ",
                &stack(&cd.da_dtau, &cd.dl_dtau),
                &nd.jacobian(&tau, |tt| solve(&q, &v, tt)),
                1e-6,
            );
            for e in [0.0, 0.3] {
                impulse_dynamics(&model, &mut d, &mut cd, &contacts, &q, &v, e, 0.0).unwrap();
                impulse_dynamics_derivatives(&model, &mut d, &mut cd, &contacts, &q, &v, e);
                let mut imp = |q: &DVector<f64>, v: &DVector<f64>| {
                    impulse_dynamics(&model, &mut d2, &mut cd2, &contacts, q, v, e, 0.0).unwrap();
                    let mut out = DVector::zeros(model.nv + cd2.nc);
                    out.rows_mut(0, model.nv).copy_from(&cd2.v_plus);
                    out.rows_mut(model.nv, cd2.nc).copy_from(&cd2.lambda);
                    out
                };
                check(
                    "impulse d(v⁺,Λ)/dq",
                    &stack(&cd.da_dq, &cd.dl_dq),
                    &nd.jacobian_q(&model, &q, |qq| imp(qq, &v)),
                    1e-6,
                );
                check(
                    "impulse d(v⁺,Λ)/dv",
                    &stack(&cd.da_dv, &cd.dl_dv),
                    &nd.jacobian(&v, |vv| imp(&q, vv)),
                    1e-6,
                );
            }
        }
    }
}
