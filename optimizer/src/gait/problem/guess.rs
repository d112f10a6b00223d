//! The initial guess, from the pattern alone: the knot postures interpolated on the manifold, each node's
//! base shifted onto its phase's contacts, velocities by finite differences, quasi-static torques.

use nalgebra::DVector;

use super::contacts::fit_base;
use super::layout::Layout;
use super::targets::KnotPostures;
use crate::algorithms::configuration::{difference, integrate};
use crate::multibody::{Data, Model};
use crate::ocp::ShootingProblem;
use crate::ocp::contact_fwd::NamedContact;

/// The guessed states (N + 1), starting at `(q0, v0)`.
pub(super) fn guess_states(
    (m, data): (&Model, &mut Data),
    layout: &Layout,
    knots: &KnotPostures,
    phase_contacts: &[Vec<NamedContact>],
    (q0, v0): (&DVector<f64>, &DVector<f64>),
) -> Vec<DVector<f64>> {
    let (nodes, horizon) = (&layout.nodes, layout.horizon());
    let mut qs: Vec<DVector<f64>> = Vec::with_capacity(horizon + 1);
    for (k, node) in nodes.iter().enumerate() {
        let p = node.phase;
        let s = layout.fraction(k);
        let (a, b) = (&knots.boundary[p], &knots.boundary[p + 1]);
        let mut q = match &knots.mid[p] {
            Some((f, mq)) if s < *f => integrate(m, a, &(difference(m, a, mq) * (s / f))),
            Some((f, mq)) => integrate(m, mq, &(difference(m, mq, b) * ((s - f) / (1.0 - f)))),
            None => integrate(m, a, &(difference(m, a, b) * s)),
        };
        if k > 0 {
            fit_base(m, data, &mut q, &phase_contacts[p]);
        } else {
            q.copy_from(q0);
        }
        qs.push(q);
    }
    let mut guess_xs = Vec::with_capacity(horizon + 1);
    for k in 0..=horizon {
        let v = if k == 0 {
            v0.clone()
        } else if k < horizon {
            difference(m, &qs[k], &qs[k + 1]) / nodes[k].dt
        } else {
            difference(m, &qs[k - 1], &qs[k]) / nodes[k - 1].dt
        };
        let mut x = DVector::zeros(m.nq + m.nv);
        x.rows_mut(0, m.nq).copy_from(&qs[k]);
        x.rows_mut(m.nq, m.nv).copy_from(&v);
        guess_xs.push(x);
    }
    guess_xs
}

/// The quasi-static torques of the guessed states, clipped to the torque limits.
pub(super) fn guess_controls(
    problem: &mut ShootingProblem,
    xs: &[DVector<f64>],
    torque_limits: Option<&DVector<f64>>,
) -> Vec<DVector<f64>> {
    let mut us = problem.quasi_static(xs);
    if let Some(t) = torque_limits {
        for u in &mut us {
            for i in 0..u.len() {
                u[i] = u[i].clamp(-t[i], t[i]);
            }
        }
    }
    us
}

/// A guess's states and controls.
pub type GuessStates = (Vec<DVector<f64>>, Vec<DVector<f64>>);

impl super::GaitProblem {
    /// The states and controls of a previous solution `t` (read from `file`) as this problem's guess, checked
    /// as `gait validate` checks a plan: the joint columns by name and in the model's order, one row per node
    /// at the node's time and phase, every value finite, unit base quaternions. A guess of another subject,
    /// pattern, time step or model is refused naming `file`, before any solve.
    pub fn guess_from(
        &self,
        t: &crate::gait::trajectory::Trajectory,
        file: &str,
    ) -> Result<GuessStates, super::GaitProblemError> {
        let err = |field: &str, value: String, reason: String| super::GaitProblemError::Invalid {
            file: file.to_string(),
            field: field.to_string(),
            value,
            reason,
        };
        t.check(file).map_err(|e| super::GaitProblemError::Config {
            file: file.to_string(),
            message: match e {
                crate::gait::trajectory::TrajectoryError::Format { what, .. } => what,
            },
        })?;
        let m = &*self.model;
        let names = crate::gait::model_joint_names(m);
        if t.joint_names.len() != names.len()
            || t.joint_names.iter().zip(&names).any(|(a, b)| a != b)
        {
            let at = names
                .iter()
                .zip(&t.joint_names)
                .position(|(a, b)| a != b)
                .unwrap_or(names.len().min(t.joint_names.len()));
            return Err(err(
                "joint columns",
                format!(
                    "{} joints, column {}: '{}'",
                    t.joint_names.len(),
                    at + 1,
                    t.joint_names.get(at).map_or("none", String::as_str)
                ),
                format!(
                    "the model has {} joints in q order, joint {} is '{}' (another model, or columns swapped?)",
                    names.len(),
                    at + 1,
                    names.get(at).copied().unwrap_or("none")
                ),
            ));
        }
        let n = self.nodes.len();
        if t.len() != n {
            return Err(err(
                "rows",
                t.len().to_string(),
                format!("the problem has {n} nodes (another subject, pattern or time step?)"),
            ));
        }
        for (k, node) in self.nodes.iter().enumerate() {
            let row = k + 1;
            if !((t.time[k] - node.time).abs() <= 1e-9 * (1.0 + node.time.abs())) {
                return Err(err(
                    &format!("row {row}: time"),
                    t.time[k].to_string(),
                    format!(
                        "node {k} of the problem is at {} s (another subject, pattern or time step?)",
                        node.time
                    ),
                ));
            }
            if t.phase[k] != node.phase + 1 {
                return Err(err(
                    &format!("row {row}: phase"),
                    t.phase[k].to_string(),
                    format!("node {k} of the problem is in phase {}", node.phase + 1),
                ));
            }
            let columns = [("q", &t.q[k]), ("v", &t.v[k]), ("tau", &t.tau[k])];
            for (what, x) in columns {
                if let Some(i) = x.iter().position(|x| !x.is_finite()) {
                    return Err(err(
                        &format!("row {row}: {what}[{i}]"),
                        x[i].to_string(),
                        "must be finite".into(),
                    ));
                }
            }
            let qn = t.q[k].rows(3, 4).norm();
            if !((qn - 1.0).abs() < 1e-6) {
                return Err(err(
                    &format!("row {row}: base quaternion"),
                    format!("norm {qn}"),
                    "must be a unit quaternion".into(),
                ));
            }
        }
        let xs = (0..n)
            .map(|k| {
                let mut x = DVector::zeros(m.nq + m.nv);
                x.rows_mut(0, m.nq).copy_from(&t.q[k]);
                x.rows_mut(m.nq, m.nv).copy_from(&t.v[k]);
                x
            })
            .collect();
        let us = (0..n - 1).map(|k| t.tau[k].clone()).collect();
        Ok((xs, us))
    }
}
