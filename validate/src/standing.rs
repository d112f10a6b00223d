//! A small plan to validate while `gait optimize` does not exist: the optimizer's standing problem (both soles in
//! 6D contact, the CoM shifted to a target and held; `gait_optimizer::ocp::standing::standing_problem`) solved
//! by FDDP, written in the `trajectory.csv` / `gains.bin` contract. Used by the tests of `gait validate`.
//!
//! The optimizer's `standing_state` is the neutral pose, whose soles are pitched 7.5° toe down (for s01: toes
//! 12.8 mm below and heels 12.8 mm above the sole frames), so its plan fails the plan-vs-floor check and starts
//! with the toes deep in MuJoCo's floor. [`flat_standing_state`] levels the soles first (ankle flexion), and
//! `gait_optimizer::ocp::standing::standing_problem_from` is the same problem from that state.

use gait_optimizer::algorithms::configuration::neutral;
use gait_optimizer::algorithms::contact::ContactKind;
use gait_optimizer::algorithms::{center_of_mass, forward_kinematics, update_frame_placements};
use gait_optimizer::gait::trajectory::{FOOT_POINTS, Gains, Trajectory};
use gait_optimizer::multibody::{Data, Model, ModelError};
use gait_optimizer::ocp::integrated::IntegratedActionModel;
use gait_optimizer::ocp::standing::standing_problem_from;
use gait_optimizer::solvers::{SolveResult, Solver, SolverKind};
use nalgebra::{DVector, Vector3};
use std::sync::Arc;

/// The weight of the sole-wrench regularization of [`standing_plan`] (per N²).
pub const FORCE_WEIGHT: f64 = 1e-2;

pub use gait_optimizer::ocp::standing::STANDING_CONTACTS;

/// The neutral pose with both soles level: each `ankle_angle_<side>` turned (Newton on the pitch of
/// `sole_<side>`'s normal) until the normal has no forward component, then the base lowered or raised so that the
/// soles are at `floor_height`. Zero velocity.
pub fn flat_standing_state(model: &Model, floor_height: f64) -> Result<DVector<f64>, ModelError> {
    let mut q = neutral(model);
    let mut d = Data::new(model);
    let pitch = |q: &DVector<f64>, d: &mut Data, f: usize| {
        forward_kinematics(model, d, q);
        update_frame_placements(model, d);
        d.o_mf[f].rotation.column(2).x
    };
    let mut soles = Vec::new();
    for side in ["r", "l"] {
        let f = model.get_frame_id(&format!("sole_{side}"))?;
        let name = format!("ankle_angle_{side}");
        let j = (1..model.njoints)
            .find(|&j| model.names[j] == name)
            .ok_or_else(|| ModelError::UnknownFrame {
                model: model.name.clone(),
                name: name.clone(),
            })?;
        let iq = model.idx_q[j];
        for _ in 0..20 {
            let p0 = pitch(&q, &mut d, f);
            if p0.abs() < 1e-13 {
                break;
            }
            let h = 1e-6;
            q[iq] += h;
            let p1 = pitch(&q, &mut d, f);
            q[iq] -= h;
            let slope = (p1 - p0) / h;
            if slope.abs() < 1e-9 {
                break;
            }
            q[iq] -= p0 / slope;
        }
        soles.push(f);
    }
    forward_kinematics(model, &mut d, &q);
    update_frame_placements(model, &mut d);
    let zmin = soles
        .iter()
        .map(|&f| d.o_mf[f].translation.z)
        .fold(f64::INFINITY, f64::min);
    q[2] += floor_height - zmin;
    let mut x = DVector::zeros(model.nq + model.nv);
    x.rows_mut(0, model.nq).copy_from(&q);
    Ok(x)
}

/// Solves the standing problem from [`flat_standing_state`] (floor at 0) (`nodes` nodes of `dt`, CoM moved by `com_shift`, at most `max_iter` FDDP
/// iterations from the quasi-static guess) and returns its trajectory (forces: the contact wrenches `λ` of the
/// solution, rotated from the sole frames to world-aligned axes; one phase), the final gains, and the solve.
pub fn standing_plan(
    model: Arc<Model>,
    nodes: usize,
    dt: f64,
    com_shift: Vector3<f64>,
    max_iter: usize,
) -> Result<(Trajectory, Gains, SolveResult), ModelError> {
    let x0 = flat_standing_state(&model, 0.0)?;
    // The soles' wrenches are regularized towards half the body weight straight up: without it the optimum
    // squeezes the floor with large tangential forces (|f_t|/f_z up to 0.86) and rolls the soles (n_x), which
    // MuJoCo's feet (spheres at heel, sole and toe, ± a few cm across the foot) resist only within their width.
    let mut p = standing_problem_from(model.clone(), x0, nodes, dt, com_shift, Some(FORCE_WEIGHT))?;
    let xs: Vec<DVector<f64>> = (0..=nodes).map(|_| p.x0.clone()).collect();
    let us = p.quasi_static(&xs);
    let mut s = Solver::new(&p, SolverKind::Fddp);
    s.set_candidate(Some(&xs), Some(&us), false);
    s.settings.max_iter = max_iter;
    let result = s.solve(&mut p, &mut []);
    // Evaluate the final iterate so that the node data hold its contact forces.
    p.calc(&s.xs, &s.us);
    let (nq, nv) = (model.nq, model.nv);
    let frames: Vec<usize> = STANDING_CONTACTS
        .iter()
        .map(|n| model.get_frame_id(n))
        .collect::<Result<_, _>>()?;
    let feet: Vec<usize> = FOOT_POINTS
        .iter()
        .map(|n| model.get_frame_id(n))
        .collect::<Result<_, _>>()?;
    let mut data = Data::new(&model);
    let mut t = Trajectory {
        joint_names: crate::plan::joint_names(&model),
        contact_frames: STANDING_CONTACTS
            .iter()
            .map(|n| (n.to_string(), ContactKind::Placement6D))
            .collect(),
        time: (0..=nodes).map(|k| k as f64 * dt).collect(),
        phase: vec![1; nodes + 1],
        q: Vec::new(),
        v: Vec::new(),
        tau: Vec::new(),
        forces: Vec::new(),
        com: Vec::new(),
        feet: Vec::new(),
    };
    for k in 0..=nodes {
        let q = s.xs[k].rows(0, nq).into_owned();
        let v = s.xs[k].rows(nq, nv).into_owned();
        let kk = k.min(nodes - 1);
        t.tau.push(s.us[kk].clone());
        let com = center_of_mass(&model, &mut data, &q);
        forward_kinematics(&model, &mut data, &q);
        update_frame_placements(&model, &mut data);
        t.com.push(com);
        let mut fp = [Vector3::zeros(); 4];
        for (i, &f) in feet.iter().enumerate() {
            fp[i] = data.o_mf[f].translation;
        }
        t.feet.push(fp);
        // The forces of node kk, in the world-aligned axes of node kk's frames.
        let q_kk = s.xs[kk].rows(0, nq).into_owned();
        forward_kinematics(&model, &mut data, &q_kk);
        update_frame_placements(&model, &mut data);
        let dd = IntegratedActionModel::differential_data(&mut p.running_data[kk]);
        let mut w = Vec::new();
        for (c, &f) in frames.iter().enumerate() {
            let o = dd.contact.offsets[c];
            let l = &dd.contact.lambda;
            let r = data.o_mf[f].rotation;
            let force = r * Vector3::new(l[o], l[o + 1], l[o + 2]);
            let moment = r * Vector3::new(l[o + 3], l[o + 4], l[o + 5]);
            w.push([force.x, force.y, force.z, moment.x, moment.y, moment.z]);
        }
        t.forces.push(w);
        t.q.push(q);
        t.v.push(v);
    }
    let gains = Gains {
        k: s.gains[..nodes].to_vec(),
    };
    Ok((t, gains, result))
}
