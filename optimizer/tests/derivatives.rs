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
