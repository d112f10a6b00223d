//! `problem.json`: the problem as data, enough to rebuild it elsewhere (tools/crocoddyl_rebuild.py).

use super::GaitProblem;
use crate::human::pose::quaternion_xyzw;
use crate::ocp::costs::CostSum;
use crate::outputs::{PROBLEM_FORMAT, ProblemContact, ProblemNode, ProblemRecord, ProblemSolver};
use crate::solvers::{Settings, SolverKind};

pub(super) fn describe_costs(c: &CostSum) -> serde_json::Value {
    serde_json::Value::Array(
        c.items
            .iter()
            .map(|it| {
                serde_json::json!({
                    "name": it.name,
                    "weight": it.weight,
                    "activation": serde_json::to_value(&it.activation).expect("an activation serializes"),
                    "residual": it.residual.describe(),
                })
            })
            .collect(),
    )
}

impl GaitProblem {
    /// `problem.json`: everything needed to rebuild this exact problem elsewhere. `model` is the URDF path as the
    /// reader should resolve it (relative to the file).
    pub fn describe(&self, model: &str, settings: &Settings, kind: SolverKind) -> ProblemRecord {
        let m = &*self.model;
        let nodes = self
            .nodes
            .iter()
            .enumerate()
            .map(|(k, n)| ProblemNode {
                index: k,
                time: n.time,
                dt: n.dt,
                terminal: k + 1 == self.nodes.len(),
                phase: n.phase + 1,
                phase_name: self.pattern.phases[n.phase].name.clone(),
                contacts: self.phase_contact_refs(n.phase),
                costs: self.node_costs[k].clone(),
            })
            .collect();
        ProblemRecord {
            format: PROBLEM_FORMAT,
            model: model.to_string(),
            conventions: "Pinocchio: q = [x y z qx qy qz qw, joints in URDF order], v = [v w] of the pelvis in its own frame; \
                contacts: Baumgarte a_c = -Kp e - Kd v_c in the contact frame (LOCAL), e = log6(ref^-1 oMf) for 6D, \
                R^T (p - p_ref) for 3D; integrator: semi-implicit Euler; running costs are multiplied by dt"
                .to_string(),
            nq: m.nq,
            nv: m.nv,
            nu: m.nu(),
            joint_names: crate::gait::model_joint_names(m)
                .into_iter()
                .map(str::to_string)
                .collect(),
            preset: self.config.preset.clone(),
            config: self.config.clone(),
            pattern: self.pattern.meta.name.clone(),
            subject: self.pattern.meta.subject.clone(),
            x0: self.problem.x0.as_slice().to_vec(),
            torque_limits: self.torque_limits.as_ref().map(|t| t.as_slice().to_vec()),
            solver: ProblemSolver {
                kind,
                settings: settings.clone(),
            },
            knot_fit: self.knot_fits.clone(),
            nodes,
            model_sha256: None,
            speed: None,
            slip: self.slip,
        }
    }

    /// Phase `p`'s contacts as its nodes hold them: the solver's references, not the pattern's placements
    /// (those are derived from x0 and the previous phases' contacts, and moved by `periodic_contacts`).
    fn phase_contact_refs(&self, p: usize) -> Vec<ProblemContact> {
        self.phase_contacts[p]
            .iter()
            .map(|c| ProblemContact {
                frame: c.name.clone(),
                kind: c.contact.kind,
                translation: c.contact.reference.translation.into(),
                rotation_xyzw: quaternion_xyzw(&c.contact.reference.rotation),
                baumgarte: c.contact.gains,
            })
            .collect()
    }
}
