//! Identities the rigid-body algorithms must satisfy at random states of random trees: ABA inverts RNEA, CRBA and
//! NLE rebuild RNEA, M is symmetric positive definite, Jacobians are the derivatives of the kinematics, the
//! contact accelerations satisfy their constraints, impulses stop the contact points, energy and momentum are
//! conserved, and `integrate`/`difference` invert each other.

mod common;

use common::{random_model, random_state, rel_err, rng};
use gait_optimizer::algorithms::configuration::{difference, integrate, normalize};
use gait_optimizer::algorithms::contact::{
    ContactData, ContactKind, DynamicsError, RigidContact, contact_dynamics, impulse_dynamics,
};
use gait_optimizer::algorithms::factorization::{factorize, solve_in_place};
use gait_optimizer::algorithms::*;
use gait_optimizer::multibody::{Data, Model};
use gait_optimizer::spatial::{Motion, SE3, exp6};
use nalgebra::{DMatrix, DVector, Matrix6xX, Vector3};
use rand::Rng;

fn models() -> Vec<Model> {
    vec![random_model(5, 1), random_model(17, 2), random_model(36, 3)]
}

#[test]
fn aba_inverts_rnea_and_crba_rebuilds_it() {
    for model in models() {
        let mut d = Data::new(&model);
        let mut r = rng(11);
        for _ in 0..20 {
            let (q, v, a, _) = random_state(&model, &mut r);
            let tau = rnea(&model, &mut d, &q, &v, &a).clone();
            let a2 = aba(&model, &mut d, &q, &v, &tau).clone();
            assert!(
                rel_err(a2.as_slice(), a.as_slice()) < 1e-10,
                "ABA(RNEA(a)) != a"
            );
            let m = crba(&model, &mut d, &q).clone();
            let b = nonlinear_effects(&model, &mut d, &q, &v).clone();
            let tau2 = &m * &a + &b;
            assert!(
                rel_err(tau2.as_slice(), tau.as_slice()) < 1e-10,
                "M a + b != RNEA"
            );
            let g = generalized_gravity(&model, &mut d, &q).clone();
            let b0 = nonlinear_effects(&model, &mut d, &q, &DVector::zeros(model.nv)).clone();
            assert!(rel_err(g.as_slice(), b0.as_slice()) < 1e-12);
            // Symmetric positive definite.
            assert!((&m - m.transpose()).amax() < 1e-12);
            let eig = m.clone().symmetric_eigen().eigenvalues;
            assert!(eig.min() > 0.0, "M not positive definite: {}", eig.min());
            // The tree factorization solves M x = b.
            assert!(factorize(&model, &mut d));
            let mut x = tau.clone();
            solve_in_place(&model, &d.ltdl, x.column_mut(0));
            assert!(rel_err((&m * &x).as_slice(), tau.as_slice()) < 1e-10);
        }
    }
}

/// Frame Jacobians are the derivative of frame placements along `integrate`; CoM Jacobian likewise.
#[test]
fn jacobians_match_finite_differences() {
    for model in models() {
        let mut d = Data::new(&model);
        let mut r = rng(12);
        let mut jf = Matrix6xX::zeros(model.nv);
        for _ in 0..5 {
            let (q, v, _, _) = random_state(&model, &mut r);
            compute_joint_jacobians(&model, &mut d, &q);
            update_frame_placements(&model, &mut d);
            let h = 1e-6;
            let qp = integrate(&model, &q, &(&v * h));
            let qm = integrate(&model, &q, &(&v * -h));
            let mut dp = Data::new(&model);
            let mut dm = Data::new(&model);
            forward_kinematics(&model, &mut dp, &qp);
            update_frame_placements(&model, &mut dp);
            forward_kinematics(&model, &mut dm, &qm);
            update_frame_placements(&model, &mut dm);
            for fid in 0..model.frames.len() {
                frame_jacobian(&model, &d, fid, ReferenceFrame::Local, &mut jf);
                let jv = &jf * &v;
                // Local twist by central differences: log6(M⁻·M⁺)/(2h) in the frame at q.
                let m0 = d.o_mf[fid];
                let fd = gait_optimizer::spatial::log6(&dm.o_mf[fid].inv_compose(&dp.o_mf[fid]))
                    .to_vector()
                    / (2.0 * h);
                let _ = m0;
                assert!(
                    rel_err(jv.as_slice(), fd.as_slice()) < 1e-6,
                    "frame {} LOCAL",
                    model.frames[fid].name
                );
                frame_jacobian(&model, &d, fid, ReferenceFrame::LocalWorldAligned, &mut jf);
                let jv = &jf * &v;
                let dp_ = (dp.o_mf[fid].translation - dm.o_mf[fid].translation) / (2.0 * h);
                assert!(rel_err(&jv.as_slice()[0..3], dp_.as_slice()) < 1e-6);
                // The frame velocity from the kinematics equals J v.
                forward_kinematics_vel(&model, &mut d, &q, &v);
                let fv =
                    frame_velocity(&model, &d, fid, ReferenceFrame::LocalWorldAligned).to_vector();
                assert!(rel_err(fv.as_slice(), jv.as_slice()) < 1e-10);
            }
            let c = com_jacobian(&model, &mut d, &q);
            let jc = &d.jcom * &v;
            let cp = center_of_mass(&model, &mut dp, &qp);
            let cm = center_of_mass(&model, &mut dm, &qm);
            assert!(rel_err(jc.as_slice(), ((cp - cm) / (2.0 * h)).as_slice()) < 1e-6);
            let (c2, vc) = center_of_mass_velocity(&model, &mut d, &q, &v);
            assert!((c - c2).amax() < 1e-14);
            assert!(rel_err(vc.as_slice(), jc.as_slice()) < 1e-10);
        }
    }
}

/// Classical acceleration of a frame is the second derivative of its position along a trajectory.
#[test]
fn frame_accelerations_match_finite_differences() {
    let model = random_model(12, 4);
    let mut r = rng(13);
    let mut d = Data::new(&model);
    for _ in 0..5 {
        let (q, v, a, _) = random_state(&model, &mut r);
        forward_kinematics_acc(&model, &mut d, &q, &v, &a);
        update_frame_placements(&model, &mut d);
        // Trajectory q(t) with q̇(0) = v and q̈(0) = a in the tangent space: q(t) = q ⊕ (v t + a t²/2)
        // (exact to second order because the base tangent is expressed at q).
        let h = 1e-4;
        let pos = |t: f64| {
            let mut dd = Data::new(&model);
            let qt = integrate(&model, &q, &(&v * t + &a * (0.5 * t * t)));
            forward_kinematics(&model, &mut dd, &qt);
            update_frame_placements(&model, &mut dd);
            dd.o_mf.clone()
        };
        let (pp, p0, pm) = (pos(h), pos(0.0), pos(-h));
        for fid in 0..model.frames.len() {
            let acc =
                frame_classical_acceleration(&model, &d, fid, ReferenceFrame::LocalWorldAligned)
                    .linear;
            let fd =
                (pp[fid].translation - p0[fid].translation * 2.0 + pm[fid].translation) / (h * h);
            assert!(
                rel_err(acc.as_slice(), fd.as_slice()) < 2e-5,
                "frame {}",
                model.frames[fid].name
            );
        }
    }
}

/// Free fall with τ = 0: total energy is conserved (RK4, small steps); without gravity so are linear and angular
/// momentum.
#[test]
fn energy_and_momentum_are_conserved() {
    let mut model = random_model(10, 5);
    let mut d = Data::new(&model);
    let mut r = rng(14);
    let (q0, v0, _, _) = random_state(&model, &mut r);
    let tau = DVector::zeros(model.nv);
    let energy = |m: &Model, d: &mut Data, q: &DVector<f64>, v: &DVector<f64>| {
        let mm = crba(m, d, q).clone();
        let c = center_of_mass(m, d, q);
        0.5 * v.dot(&(&mm * v)) - m.total_mass() * m.gravity.linear.dot(&c)
    };
    let momentum = |m: &Model, d: &mut Data, q: &DVector<f64>, v: &DVector<f64>| {
        forward_kinematics_vel(m, d, q, v);
        let mut h = gait_optimizer::spatial::Force::zero();
        for i in 1..m.njoints {
            h += d.o_mi[i].act_force(&m.inertias[i].apply(&d.v[i]));
        }
        h.to_vector()
    };
    let step = |m: &Model, d: &mut Data, q: &DVector<f64>, v: &DVector<f64>, dt: f64| {
        // RK4 on the manifold with all stages' tangents expressed at q.
        let f = |d: &mut Data, dq: &DVector<f64>, v: &DVector<f64>| {
            let qq = integrate(m, q, dq);
            aba(m, d, &qq, v, &tau).clone()
        };
        let z = DVector::zeros(m.nv);
        let k1v = f(d, &z, v);
        let k1q = v.clone();
        let v2 = v + &k1v * (dt / 2.0);
        let k2v = f(d, &(&k1q * (dt / 2.0)), &v2);
        let k2q = v2.clone();
        let v3 = v + &k2v * (dt / 2.0);
        let k3v = f(d, &(&k2q * (dt / 2.0)), &v3);
        let k3q = v3.clone();
        let v4 = v + &k3v * dt;
        let k4v = f(d, &(&k3q * dt), &v4);
        let k4q = v4;
        let dq = (k1q + k2q * 2.0 + k3q * 2.0 + k4q) * (dt / 6.0);
        let vn = v + (k1v + k2v * 2.0 + k3v * 2.0 + k4v) * (dt / 6.0);
        let mut qn = integrate(m, q, &dq);
        normalize(m, &mut qn);
        (qn, vn)
    };
    let e0 = energy(&model, &mut d, &q0, &v0);
    let (mut q, mut v) = (q0.clone(), v0.clone());
    for _ in 0..400 {
        (q, v) = step(&model, &mut d, &q, &v, 5e-4);
    }
    let e1 = energy(&model, &mut d, &q, &v);
    assert!(
        (e1 - e0).abs() < 1e-7 * e0.abs().max(1.0),
        "energy drift {} -> {}",
        e0,
        e1
    );
    model.gravity = Motion::zero();
    let h0 = momentum(&model, &mut d, &q0, &v0);
    let (mut q, mut v) = (q0.clone(), v0.clone());
    for _ in 0..400 {
        (q, v) = step(&model, &mut d, &q, &v, 5e-4);
    }
    let h1 = momentum(&model, &mut d, &q, &v);
    assert!(
        rel_err(h1.as_slice(), h0.as_slice()) < 1e-8,
        "momentum {h0} -> {h1}"
    );
}

#[test]
fn integrate_and_difference_invert_each_other() {
    for model in models() {
        let mut r = rng(15);
        for _ in 0..50 {
            let (q, v, _, _) = random_state(&model, &mut r);
            let (p, _, _, _) = random_state(&model, &mut r);
            let d = difference(&model, &q, &p);
            let p2 = integrate(&model, &q, &d);
            // Compare the base as a rotation (q and −q are the same), the rest entry-wise.
            let dd = difference(&model, &p, &p2);
            assert!(dd.amax() < 1e-9, "integrate(q, p ⊖ q) != p");
            let back = difference(&model, &q, &integrate(&model, &q, &v));
            assert!(rel_err(back.as_slice(), v.as_slice()) < 1e-9);
        }
    }
}

fn random_contacts(
    model: &Model,
    r: &mut impl Rng,
    d: &Data,
    spec: &[(usize, ContactKind)],
) -> Vec<RigidContact> {
    spec.iter()
        .map(|&(frame, kind)| {
            let off = Motion::new(
                Vector3::new(
                    r.gen_range(-0.01..0.01),
                    r.gen_range(-0.01..0.01),
                    r.gen_range(-0.01..0.01),
                ),
                Vector3::new(
                    r.gen_range(-0.02..0.02),
                    r.gen_range(-0.02..0.02),
                    r.gen_range(-0.02..0.02),
                ),
            );
            let reference: SE3 = d.o_mf[frame].compose(&exp6(&off));
            let _ = model;
            RigidContact {
                kind,
                frame,
                reference,
                gains: [100.0, 20.0],
            }
        })
        .collect()
}

/// The KKT solution satisfies the dynamics and `J a + γ = 0`; impulses give `J v⁺ = −e J v⁻`.
#[test]
fn contact_dynamics_satisfies_constraints() {
    let model = random_model(20, 6);
    let frame = |n: &str| model.frame_id(n).unwrap();
    let sets = [
        vec![
            (frame("tip_19"), ContactKind::Placement6D),
            (frame("tip_20"), ContactKind::Placement6D),
        ],
        vec![
            (frame("tip_18"), ContactKind::Point3D),
            (frame("tip_20"), ContactKind::Point3D),
        ],
        vec![
            (frame("tip_18"), ContactKind::Placement6D),
            (frame("tip_20"), ContactKind::Point3D),
        ],
        vec![(frame("tip_17"), ContactKind::Point3D)],
    ];
    let mut d = Data::new(&model);
    let mut r = rng(16);
    for spec in &sets {
        for _ in 0..10 {
            let (q, v, _, tau) = random_state(&model, &mut r);
            forward_kinematics(&model, &mut d, &q);
            update_frame_placements(&model, &mut d);
            let contacts = random_contacts(&model, &mut r, &d, spec);
            let mut cd = ContactData::new(&model, &contacts);
            contact_dynamics(&model, &mut d, &mut cd, &contacts, &q, &v, &tau, 0.0).unwrap();
            let a = d.ddq.clone();
            let resid = &cd.jc * &a + &cd.gamma;
            assert!(
                resid.amax() < 1e-8 * (1.0 + cd.gamma.amax()),
                "J a + γ = {}",
                resid.amax()
            );
            // M a + b = τ + Jᵀ λ
            let m = crba(&model, &mut d, &q).clone();
            let b = nonlinear_effects(&model, &mut d, &q, &v).clone();
            let lhs = &m * &a + &b;
            let rhs = &tau + cd.jc.transpose() * &cd.lambda;
            assert!(rel_err(lhs.as_slice(), rhs.as_slice()) < 1e-9);
            // The Baumgarte drift is J̇v + Kp e + Kd ė: check J̇v against the kinematics at a = 0.
            let z = DVector::zeros(model.nv);
            forward_kinematics_acc(&model, &mut d, &q, &v, &z);
            update_frame_placements(&model, &mut d);
            for (k, c) in contacts.iter().enumerate() {
                let off = cd.offsets[k];
                let vf = frame_velocity(&model, &d, c.frame, ReferenceFrame::Local);
                if c.kind == ContactKind::Point3D {
                    let acc =
                        frame_classical_acceleration(&model, &d, c.frame, ReferenceFrame::Local)
                            .linear;
                    let e = d.o_mf[c.frame].rotation.transpose()
                        * (d.o_mf[c.frame].translation - c.reference.translation);
                    let expect = acc + e * 100.0 + vf.linear * 20.0;
                    assert!(rel_err(&cd.gamma.as_slice()[off..off + 3], expect.as_slice()) < 1e-12);
                }
            }
            for e in [0.0, 0.4] {
                impulse_dynamics(&model, &mut d, &mut cd, &contacts, &q, &v, e, 0.0).unwrap();
                let jvp = &cd.jc * &cd.v_plus;
                let jvm = &cd.jc * &v;
                assert!(rel_err(jvp.as_slice(), (&jvm * -e).as_slice()) < 1e-9);
                let mv = &m * (&cd.v_plus - &v);
                let jl = cd.jc.transpose() * &cd.lambda;
                assert!(rel_err(mv.as_slice(), jl.as_slice()) < 1e-9);
            }
        }
    }
}

/// Two 3D points on one rigid body are redundant: an error without damping, a solution with it.
#[test]
fn redundant_contacts_are_reported() {
    let model = random_model(8, 7);
    let mut d = Data::new(&model);
    let mut r = rng(17);
    let (q, v, _, tau) = random_state(&model, &mut r);
    forward_kinematics(&model, &mut d, &q);
    update_frame_placements(&model, &mut d);
    // tip_8 and l8 are on one body: 3 + 3 + 6 rows on one body are rank-deficient.
    let spec = [
        (model.frame_id("tip_8").unwrap(), ContactKind::Placement6D),
        (model.frame_id("l8").unwrap(), ContactKind::Point3D),
    ];
    let contacts = random_contacts(&model, &mut r, &d, &spec);
    let mut cd = ContactData::new(&model, &contacts);
    let e = contact_dynamics(&model, &mut d, &mut cd, &contacts, &q, &v, &tau, 0.0);
    assert_eq!(e, Err(DynamicsError::SingularContacts));
    contact_dynamics(&model, &mut d, &mut cd, &contacts, &q, &v, &tau, 1e-8).unwrap();
    assert!(d.ddq.iter().all(|x| x.is_finite()));
    let _ = DMatrix::<f64>::zeros(1, 1);
}
