//! The costs of a node: one function per term of the module docs, listed in [`TERMS`] in the order their items
//! are added to the node's [`CostSum`] (the order fixes the summation and `problem.json`).
//!
//! A new cost is one function `fn(&NodeContext) -> Vec<CostItem>` and one line in [`TERMS`] (with its weight
//! in [`Weights`](super::Weights) and the preset files when it needs one).

use std::sync::Arc;

use nalgebra::{DVector, Vector3};

use super::ProblemConfig;
use super::contacts::{POINTS, derive_reference, point_in_contact, sole_polygon};
use super::layout::Layout;
use super::targets::{Peaks, PhaseTargets, knots, shaped_rate};
use super::{GaitProblemError, invalid};
use crate::algorithms::ReferenceFrame;
use crate::algorithms::configuration::difference;
use crate::algorithms::contact::ContactKind;
use crate::gait::foot::{FootFrame, FootPart, Side};
use crate::gait::pattern::{GaitPattern, Phase, PhaseKind};
use crate::multibody::Model;
use crate::ocp::State;
use crate::ocp::contact_fwd::NamedContact;
use crate::ocp::costs::residuals::{
    MotionPart, ResidualComPosition, ResidualContactForce, ResidualContactFrictionCone,
    ResidualControl, ResidualFramePlacement, ResidualFrameTranslation, ResidualFrameVelocity,
    ResidualKneeImpact, ResidualSlipForce, ResidualState, ResidualVerticalForce, SlipLeg,
};
use crate::ocp::costs::{Activation, CostItem, CostSum, Residual};
use crate::spatial::Motion;

/// One cost term: its name (as in the module docs) and the function that gives a node's items of it.
pub struct CostTerm {
    /// The term's name.
    pub name: &'static str,
    /// The items the term adds to a node (none where it does not apply).
    pub items: fn(&NodeContext) -> Vec<CostItem>,
}

/// Every cost term, in the order its items enter each node's cost sum.
pub const TERMS: &[CostTerm] = &[
    CostTerm {
        name: "com",
        items: com,
    },
    CostTerm {
        name: "swing",
        items: swing,
    },
    CostTerm {
        name: "ground",
        items: ground,
    },
    CostTerm {
        name: "foot_edges",
        items: foot_edges,
    },
    CostTerm {
        name: "toe_velocity",
        items: toe_velocity,
    },
    CostTerm {
        name: "landing",
        items: landing,
    },
    CostTerm {
        name: "drift",
        items: drift,
    },
    CostTerm {
        name: "pivot",
        items: pivot,
    },
    CostTerm {
        name: "posture",
        items: posture,
    },
    CostTerm {
        name: "joint_limits",
        items: joint_limits,
    },
    CostTerm {
        name: "torque",
        items: torque,
    },
    CostTerm {
        name: "contact_forces",
        items: contact_forces,
    },
    CostTerm {
        name: "periodic",
        items: periodic,
    },
    CostTerm {
        name: "slip",
        items: slip,
    },
    CostTerm {
        name: "knee_impact",
        items: knee_impact,
    },
    CostTerm {
        name: "loading_ramp",
        items: loading_ramp,
    },
    CostTerm {
        name: "force_cap",
        items: force_cap,
    },
];

/// What every node's costs share: the model, the configuration, the targets and the fixed references.
pub struct CostInputs<'a> {
    /// The model.
    pub model: &'a Arc<Model>,
    /// The configuration.
    pub config: &'a ProblemConfig,
    /// The pattern (scaled to the subject).
    pub pattern: &'a GaitPattern,
    /// The node layout.
    pub layout: &'a Layout,
    /// The targets of each phase.
    pub targets: &'a [PhaseTargets],
    /// Each phase's joint peaks (`joint_peaks`).
    pub peaks: &'a [Option<Peaks>],
    /// The pattern's contacts of phase 1 (before their references are derived).
    pub first_contacts: &'a [NamedContact],
    /// The contacts of each phase with their references.
    pub phase_contacts: &'a [Vec<NamedContact>],
    /// The frames of [`POINTS`].
    pub point_frames: Vec<usize>,
    /// The multibody state.
    pub state: State,
    /// The posture residual's weights per tangent row.
    pub posture_weights: DVector<f64>,
    /// The joint-limit barrier: its reference state and bounds on `x ⊖ x_ref`.
    pub limits: LimitBounds,
    /// The initial state moved one stride ahead: the terminal state's reference under `periodic`.
    pub periodic_target: DVector<f64>,
    /// The SLIP fitted to the pattern (with `slip_force` on).
    pub slip: Option<crate::gait::slip::SlipFit>,
    /// The cycle's stride (m, along x).
    pub stride: f64,
}

/// The joint-limit barrier's reference state and its lower and upper bounds on `x ⊖ x_ref`.
pub type LimitBounds = (DVector<f64>, DVector<f64>, DVector<f64>);

/// One node as its cost terms see it.
pub struct NodeContext<'a> {
    /// The shared inputs.
    pub inputs: &'a CostInputs<'a>,
    /// The node index.
    pub k: usize,
    /// Its phase (0-based).
    pub phase: usize,
    /// Its fraction of the phase, `s ∈ [0, 1)` (1 at the terminal node).
    pub s: f64,
    /// Whether it is the terminal node.
    pub terminal: bool,
    /// Whether it is the last node of a half cycle (the terminal node included).
    pub last_of_half: bool,
    /// The active contacts `(frame, kind)`.
    pub contacts: &'a [(String, ContactKind)],
    /// The contacts this node creates, with their references (the terminal node: the next cycle's).
    pub created: Vec<NamedContact>,
}

impl<'a> NodeContext<'a> {
    /// Node `k` of the layout.
    pub fn new(inputs: &'a CostInputs<'a>, k: usize) -> Self {
        let layout = inputs.layout;
        let node = &layout.nodes[k];
        let p = node.phase;
        let terminal = k == layout.horizon();
        let (start, n) = layout.phase_nodes[p];
        let half_cycle_end = inputs.pattern.phases[p].kind == PhaseKind::LandingToes;
        let pc = inputs.phase_contacts;
        let created: Vec<NamedContact> = if terminal && inputs.config.periodic_contacts {
            // A closed cycle ends on its own first contacts one stride ahead (`periodic_contacts`).
            super::contacts::next_cycle_contacts(&pc[0], inputs.stride)
                .into_iter()
                .filter(|c| !pc[p].iter().any(|o| o.name == c.name))
                .collect()
        } else if terminal {
            // The end of the cycle is the next cycle's first foot flat.
            inputs
                .first_contacts
                .iter()
                .filter(|c| !pc[p].iter().any(|o| o.name == c.name))
                .map(|c| derive_reference(inputs.model, &pc[p], c))
                .collect()
        } else if k == start && p > 0 {
            pc[p]
                .iter()
                .filter(|c| !pc[p - 1].iter().any(|o| o.name == c.name))
                .cloned()
                .collect()
        } else {
            Vec::new()
        };
        NodeContext {
            inputs,
            k,
            phase: p,
            s: layout.fraction(k),
            terminal,
            last_of_half: terminal || (half_cycle_end && k == start + n - 1),
            contacts: &node.contacts,
            created,
        }
    }

    fn model(&self) -> Arc<Model> {
        self.inputs.model.clone()
    }

    fn m(&self) -> &Model {
        self.inputs.model
    }

    fn config(&self) -> &ProblemConfig {
        self.inputs.config
    }

    fn ph(&self) -> &Phase {
        &self.inputs.pattern.phases[self.phase]
    }

    fn targets(&self) -> &PhaseTargets {
        &self.inputs.targets[self.phase]
    }

    fn frame(&self, name: &str) -> usize {
        self.m().frame_id(name).expect("checked")
    }

    /// Whether a foot point of this node's contacts stands alone on its foot (no sole, not its partner
    /// point); a frame that is no foot point counts as alone.
    fn point_alone(&self, frame: &str) -> bool {
        let Some(foot) = FootFrame::parse(frame) else {
            return true;
        };
        let on = |f: FootFrame| self.contacts.iter().any(|(g, _)| *g == f.name());
        !on(foot.with(FootPart::Sole)) && !foot.partner().is_some_and(on)
    }
}

/// The node's cost sum: every term's items in [`TERMS`] order; the terminal node's weights × the last
/// interval's time step under `terminal_dt`.
pub fn node_costs(c: &NodeContext) -> CostSum {
    let mut sum = CostSum::new();
    for term in TERMS {
        sum.items.extend((term.items)(c));
    }
    if c.terminal && c.config().terminal_dt {
        let dt = c.inputs.layout.nodes[c.k - 1].dt;
        for item in &mut sum.items {
            item.weight *= dt;
        }
    }
    sum
}

fn item(
    name: impl Into<String>,
    residual: Box<dyn Residual>,
    activation: Activation,
    weight: f64,
) -> CostItem {
    CostItem {
        name: name.into(),
        weight,
        active: true,
        residual,
        activation,
    }
}

/// A barrier `z ≥ floor` on a point's height.
fn above(floor: f64, delta: f64) -> Activation {
    let lb = DVector::from_vec(vec![f64::NEG_INFINITY, f64::NEG_INFINITY, floor]);
    Activation::barrier(lb, DVector::from_element(3, f64::INFINITY), delta)
}

/// `com`: the CoM towards the phase's targets, interpolated through its knots.
fn com(c: &NodeContext) -> Vec<CostItem> {
    let tg = c.targets();
    let target = knots(
        &tg.com.0,
        tg.com_mid.as_ref(),
        &tg.com.1,
        tg.mid.as_ref().map(|m| m.0),
        c.s,
    );
    let r = ResidualComPosition::new(c.model(), target);
    vec![item(
        "com",
        Box::new(r),
        Activation::Quadratic,
        c.config().weights.com,
    )]
}

/// `swing_heel`, `swing_toe`: the swing foot's points not in contact towards their interpolated targets.
fn swing(c: &NodeContext) -> Vec<CostItem> {
    let tg = c.targets();
    let fmid = tg.mid.as_ref().map(|m| m.0);
    tg.points
        .iter()
        .map(|(i, a, mid, b)| {
            let name = if POINTS[*i].starts_with("heel") {
                "swing_heel"
            } else {
                "swing_toe"
            };
            let r = ResidualFrameTranslation::new(
                c.model(),
                c.inputs.point_frames[*i],
                knots(a, mid.as_ref(), b, fmid, c.s),
            );
            item(
                name,
                Box::new(r),
                Activation::Quadratic,
                c.config().weights.swing,
            )
        })
        .collect()
}

/// `ground_<point>`: every heel and toe point not in contact stays above the floor; the swing toe keeps
/// `clearance` above it through the flexing phase (ramped in over its first quarter, from toe off).
fn ground(c: &NodeContext) -> Vec<CostItem> {
    let (ph, config) = (c.ph(), c.config());
    let mut out = Vec::new();
    for (i, name) in POINTS.iter().enumerate() {
        if point_in_contact(name, c.contacts) {
            continue;
        }
        let floor = if ph.kind == PhaseKind::Flexing
            && name.starts_with("toe")
            && name.ends_with(ph.swing.suffix())
        {
            config.clearance * (4.0 * c.s).min(1.0)
        } else {
            0.0
        };
        let r =
            ResidualFrameTranslation::new(c.model(), c.inputs.point_frames[i], Vector3::zeros());
        out.push(item(
            format!("ground_{name}"),
            Box::new(r),
            above(floor, config.ground_smoothing),
            config.weights.ground,
        ));
    }
    out
}

/// `ground_<frame>_medial`, `ground_<frame>_lateral` (`foot_edges`): a foot on one point contact does not roll,
/// both edges of that point stay above the floor.
fn foot_edges(c: &NodeContext) -> Vec<CostItem> {
    let config = c.config();
    let mut out = Vec::new();
    if !config.foot_edges {
        return out;
    }
    for (frame, kind) in c.contacts {
        if *kind != ContactKind::Point3D || !c.point_alone(frame) {
            continue;
        }
        // This point's half-width (heel, metatarsal heads).
        let hw = if frame.starts_with("toe") {
            config.sole_half_width[1]
        } else {
            config.sole_half_width[0]
        };
        let f = c.frame(frame);
        // Frame y points to the left: medial is −y on the left foot, +y on the right.
        let left = FootFrame::parse(frame).is_some_and(|f| f.side == Side::Left);
        let medial = if left { -hw } else { hw };
        for (edge, y) in [("medial", medial), ("lateral", -medial)] {
            let r = ResidualFrameTranslation::new(c.model(), f, Vector3::zeros())
                .with_offset(Vector3::new(0.0, y, 0.0));
            out.push(item(
                format!("ground_{frame}_{edge}"),
                Box::new(r),
                above(0.0, config.ground_smoothing),
                config.weights.ground,
            ));
        }
    }
    out
}

/// `toe_velocity`: the swing toe at rest at the last node of each half cycle.
fn toe_velocity(c: &NodeContext) -> Vec<CostItem> {
    if !c.last_of_half {
        return Vec::new();
    }
    let toe = c.frame(&format!("toe_{}", c.ph().swing.suffix()));
    let r = ResidualFrameVelocity::new(
        c.model(),
        toe,
        Motion::zero(),
        ReferenceFrame::LocalWorldAligned,
        MotionPart::Linear,
    );
    vec![item(
        "toe_velocity",
        Box::new(r),
        Activation::Quadratic,
        c.config().weights.toe_velocity,
    )]
}

/// The residual of a contact frame's placement towards its reference (6D: the placement, 3D: the point).
fn on_reference(c: &NodeContext, nc: &NamedContact) -> Box<dyn Residual> {
    let f = nc.contact.frame;
    match nc.contact.kind {
        ContactKind::Placement6D => Box::new(ResidualFramePlacement::new(
            c.model(),
            f,
            nc.contact.reference,
        )),
        ContactKind::Point3D => Box::new(ResidualFrameTranslation::new(
            c.model(),
            f,
            nc.contact.reference.translation,
        )),
    }
}

/// `landing_<frame>`, `landing_velocity_<frame>`: a contact created at this node starts on its placement and
/// at rest (there is no impulse).
fn landing(c: &NodeContext) -> Vec<CostItem> {
    let (wp, wv) = c.config().landing_weights();
    let mut out = Vec::new();
    for nc in &c.created {
        let (part, rf) = match nc.contact.kind {
            ContactKind::Placement6D => (MotionPart::Full, ReferenceFrame::Local),
            ContactKind::Point3D => (MotionPart::Linear, ReferenceFrame::LocalWorldAligned),
        };
        out.push(item(
            format!("landing_{}", nc.name),
            on_reference(c, nc),
            Activation::Quadratic,
            wp,
        ));
        let v = ResidualFrameVelocity::new(c.model(), nc.contact.frame, Motion::zero(), rf, part);
        out.push(item(
            format!("landing_velocity_{}", nc.name),
            Box::new(v),
            Activation::Quadratic,
            wv,
        ));
    }
    out
}

/// `drift_<frame>`: every active contact (heel and toe points; soles with `drift_on_soles`) stays on its
/// reference between the discrete steps, where the Baumgarte terms act on accelerations only.
fn drift(c: &NodeContext) -> Vec<CostItem> {
    let config = c.config();
    if config.weights.contact_drift <= 0.0 {
        return Vec::new();
    }
    c.inputs.phase_contacts[c.phase]
        .iter()
        .filter(|nc| config.drift_on_soles || nc.contact.kind != ContactKind::Placement6D)
        .map(|nc| {
            item(
                format!("drift_{}", nc.name),
                on_reference(c, nc),
                Activation::Quadratic,
                config.weights.contact_drift,
            )
        })
        .collect()
}

/// `pivot_<frame>`: a foot on a single point contact does not spin about the vertical.
fn pivot(c: &NodeContext) -> Vec<CostItem> {
    c.contacts
        .iter()
        .filter(|(frame, kind)| *kind == ContactKind::Point3D && c.point_alone(frame))
        .map(|(frame, _)| {
            let r = ResidualFrameVelocity::new(
                c.model(),
                c.frame(frame),
                Motion::zero(),
                ReferenceFrame::LocalWorldAligned,
                MotionPart::Angular,
            );
            item(
                format!("pivot_{frame}"),
                Box::new(r),
                Activation::WeightedQuadratic(DVector::from_vec(vec![0.0, 0.0, 1.0])),
                c.config().weights.pivot,
            )
        })
        .collect()
}

/// `posture`: the state towards the next knot posture and the knot-to-knot rate (see the module docs).
fn posture(c: &NodeContext) -> Vec<CostItem> {
    let config = c.config();
    let w = &config.weights;
    let r = ResidualState {
        state: c.inputs.state.clone(),
        reference: posture_reference(c),
    };
    let weight = if c.last_of_half {
        w.posture_end
    } else {
        config.weights.posture
    };
    let a = Activation::WeightedQuadratic(c.inputs.posture_weights.clone());
    vec![item("posture", Box::new(r), a, weight)]
}

/// The posture reference `(q, v)` of a node: the next knot's posture (the mid-phase one in the first part of
/// the phase) and, with `posture_rates`, the knot-to-knot rate (zero at the last node of each half cycle); with
/// `joint_peaks` each joint's own segment through its peak.
fn posture_reference(c: &NodeContext) -> DVector<f64> {
    let (m, config, tg, s) = (c.m(), c.config(), c.targets(), c.s);
    let duration = c.ph().duration;
    let rates = config.posture_rates && !c.last_of_half;
    let mut xref = DVector::zeros(m.nq + m.nv);
    // The knot-to-knot segment the node is in: its index among the phase's segments, its knots, where it
    // starts and how long it is (fractions of the phase).
    let (segment, previous, posture, from, span) = match &tg.mid {
        Some((f, q)) if s < *f => (0, &tg.posture_start, q, 0.0, *f),
        Some((f, q)) => (1, q, &tg.posture, *f, 1.0 - *f),
        None => (0, &tg.posture_start, &tg.posture, 0.0, 1.0),
    };
    xref.rows_mut(0, m.nq).copy_from(posture);
    // The last node of each half cycle keeps its zero-rate reference (with its tenfold weight, rates towards
    // the next segment's cut s01's left hip and knee ROM by 5 and 8 degrees).
    if rates {
        let mean = difference(m, previous, posture) / (span * duration);
        let rate = match &tg.rates {
            Some(knots) => {
                let (a, b) = (&knots[segment], &knots[segment + 1]);
                let u = (s - from) / span;
                mean.zip_zip_map(a, b, |m, a, b| shaped_rate(m, a, b, u))
            }
            None => mean,
        };
        xref.rows_mut(m.nq, m.nv).copy_from(&rate);
    }
    if let Some(pk) = &c.inputs.peaks[c.phase] {
        for j in 0..m.nu() {
            let (qi, vi, f) = (7 + j, 6 + j, pk.at[j]);
            let (a, b, from, span) = if s < f {
                (tg.posture_start[qi], pk.q[j], 0.0, f)
            } else {
                (pk.q[j], tg.posture[qi], f, 1.0 - f)
            };
            xref[qi] = b;
            if rates {
                let mean = (b - a) / (span * duration);
                xref[m.nq + vi] = match &tg.rates {
                    Some(knots) => {
                        let (va, vb) = if s < f {
                            (knots[0][vi], pk.v[j])
                        } else {
                            (pk.v[j], knots[knots.len() - 1][vi])
                        };
                        shaped_rate(mean, va, vb, (s - from) / span)
                    }
                    None => mean,
                };
            }
        }
    }
    xref
}

/// `joint_limits`: joint angles inside the model's (or `joint_range_deg`'s) limits, rates within
/// `velocity_limit`.
fn joint_limits(c: &NodeContext) -> Vec<CostItem> {
    let (x_ref, lb, ub) = &c.inputs.limits;
    let config = c.config();
    let r = ResidualState {
        state: c.inputs.state.clone(),
        reference: x_ref.clone(),
    };
    let a = Activation::barrier(lb.clone(), ub.clone(), config.limit_smoothing);
    vec![item(
        "joint_limits",
        Box::new(r),
        a,
        config.weights.joint_limits,
    )]
}

/// `torque`: `‖u‖²` (running nodes).
fn torque(c: &NodeContext) -> Vec<CostItem> {
    if c.terminal {
        return Vec::new();
    }
    let r = ResidualControl {
        reference: DVector::zeros(c.m().nu()),
    };
    vec![item(
        "torque",
        Box::new(r),
        Activation::Quadratic,
        c.config().weights.torque,
    )]
}

/// `friction_<frame>` (`friction_cone`) and `force_<frame>` (`force_regularization`), running nodes, per
/// contact in turn: the friction cone (and a sole's CoP outline) as a barrier, and `‖λ‖²`.
fn contact_forces(c: &NodeContext) -> Vec<CostItem> {
    let config = c.config();
    let mut out = Vec::new();
    if c.terminal || !(config.friction_cone || config.force_regularization) {
        return out;
    }
    for (ci, (frame, kind)) in c.contacts.iter().enumerate() {
        let cone = match kind {
            ContactKind::Point3D => {
                ResidualContactFrictionCone::new(ci, config.mu, config.cone_facets, true)
                    .world_aligned()
            }
            ContactKind::Placement6D => {
                let cone = ResidualContactFrictionCone::with_cop_polygon(
                    ci,
                    config.mu,
                    config.cone_facets,
                    true,
                    &sole_polygon(c.m(), frame, config),
                );
                if config.torsion > 0.0 {
                    cone.with_torsion(config.torsion)
                } else {
                    cone
                }
            }
        };
        let nr = cone.matrix().nrows();
        if config.friction_cone {
            out.push(item(
                format!("friction_{frame}"),
                Box::new(cone),
                Activation::smooth_lower_barrier(DVector::zeros(nr), config.friction_smoothing),
                config.weights.friction,
            ));
        }
        if !config.force_regularization {
            continue;
        }
        out.push(item(
            format!("force_{frame}"),
            Box::new(ResidualContactForce::zero(ci, *kind)),
            Activation::Quadratic,
            config.weights.contact_force,
        ));
    }
    out
}

/// `periodic` (terminal node, `periodic` on): `x_N ⊖ x_0⁺`, the terminal state against the initial state moved
/// one stride ahead, every row (base position and orientation, joints, all velocities).
fn periodic(c: &NodeContext) -> Vec<CostItem> {
    let config = c.config();
    if !(c.terminal && config.periodic) {
        return Vec::new();
    }
    let r = ResidualState {
        state: c.inputs.state.clone(),
        reference: c.inputs.periodic_target.clone(),
    };
    let scale = config.periodic_velocity_scale;
    let activation = if scale == 1.0 {
        Activation::Quadratic
    } else {
        let nv = c.m().nv;
        let mut w = DVector::from_element(2 * nv, 1.0);
        w.rows_mut(nv, nv).fill(scale);
        Activation::WeightedQuadratic(w)
    };
    vec![item(
        "periodic",
        Box::new(r),
        activation,
        config.weights.periodic,
    )]
}

/// The indices in a phase's contact list of the contacts of one foot.
fn foot_contacts(contacts: &[NamedContact], side: Side) -> Vec<usize> {
    contacts
        .iter()
        .enumerate()
        .filter(|(_, nc)| FootFrame::parse(&nc.name).is_some_and(|f| f.side == side))
        .map(|(i, _)| i)
        .collect()
}

/// `slip` (running nodes, `slip_force` > 0): the phase's total contact force against the SLIP's stance legs,
/// one per foot in contact, each from the mean of its foot's contact references (docs/slip.md).
fn slip(c: &NodeContext) -> Vec<CostItem> {
    let w = c.config().weights.slip_force;
    let Some(fit) = c.inputs.slip.as_ref() else {
        return Vec::new();
    };
    if c.terminal || w <= 0.0 {
        return Vec::new();
    }
    let contacts = &c.inputs.phase_contacts[c.phase];
    let legs: Vec<SlipLeg> = [Side::Right, Side::Left]
        .into_iter()
        .filter_map(|side| {
            let idx = foot_contacts(contacts, side);
            if idx.is_empty() {
                return None;
            }
            let p = idx
                .iter()
                .map(|&i| contacts[i].contact.reference.translation)
                .sum::<Vector3<f64>>()
                / idx.len() as f64;
            Some(SlipLeg {
                contacts: idx,
                anchor: [p.x, p.y, p.z],
            })
        })
        .collect();
    let r = ResidualSlipForce::new(c.model(), legs, fit.stiffness, fit.rest_length);
    vec![item("slip", Box::new(r), Activation::Quadratic, w)]
}

/// `knee_impact_<side>` (running nodes, `knee_impact` > 0): from a foot's heel strike (the start of the phase
/// where its heel lands) to the opposite toe-off (the end of the next phase, where it is the flat support), its
/// knee angle against the pattern's knee angle at that heel strike (the landing phase's end target) plus
/// `knee_impact_gain_deg_per_bw` × the foot's vertical contact force in body weights (docs/slip.md).
fn knee_impact(c: &NodeContext) -> Vec<CostItem> {
    let config = c.config();
    let w = config.weights.knee_impact;
    if c.terminal || w <= 0.0 {
        return Vec::new();
    }
    let phases = &c.inputs.pattern.phases;
    let n = phases.len();
    let ph = c.ph();
    // The loading foot and the phase whose end is its heel strike.
    let (side, strike) = match ph.kind {
        PhaseKind::LandingToes => (ph.swing, (c.phase + n - 1) % n),
        PhaseKind::SwingingHeel => (ph.support, (c.phase + n - 2) % n),
        _ => return Vec::new(),
    };
    if phases[strike].kind != PhaseKind::LandingHeel || phases[strike].swing != side {
        return Vec::new();
    }
    let joint = format!("knee_angle_{}", side.suffix());
    let joints = crate::gait::model_joint_names(c.m());
    let Some(j) = joints.iter().position(|n| *n == joint) else {
        return Vec::new();
    };
    let contacts = foot_contacts(&c.inputs.phase_contacts[c.phase], side);
    let theta = c.inputs.targets[strike].posture[7 + j];
    let r = ResidualKneeImpact::new(
        c.model(),
        (7 + j, 6 + j),
        contacts,
        theta,
        config.knee_impact_gain_deg_per_bw.to_radians(),
    );
    vec![item(
        format!("knee_impact_{}", side.suffix()),
        Box::new(r),
        Activation::Quadratic,
        w,
    )]
}

/// An upper barrier `r ≤ ub` (body weights) on a one-row force residual, smoothed over `force_smoothing_bw`.
fn below(c: &NodeContext, ub: f64) -> Activation {
    Activation::barrier(
        DVector::from_element(1, f64::NEG_INFINITY),
        DVector::from_element(1, ub),
        c.config().force_smoothing_bw,
    )
}

/// The time (s) since `side`'s foot touched down at node `k`, from the start of the latest `landing_toes`
/// phase where that foot's heel lands (the cycle's last one, a cycle earlier, before the first), at the middle
/// of the node's interval (the force acts over it). `None` if the pattern has no heel strike of that foot.
pub(super) fn time_since_touchdown(
    pattern: &GaitPattern,
    layout: &Layout,
    k: usize,
    side: Side,
) -> Option<f64> {
    let node = &layout.nodes[k];
    let t = node.time + 0.5 * node.dt;
    let cycle: f64 = pattern.phases.iter().map(|p| p.duration).sum();
    let strikes: Vec<f64> = pattern
        .phases
        .iter()
        .enumerate()
        .filter(|(_, ph)| ph.kind == PhaseKind::LandingToes && ph.swing == side)
        .map(|(p, _)| layout.nodes[layout.phase_nodes[p].0].time)
        .collect();
    let last = *strikes.last()?;
    let before = strikes.iter().rev().find(|&&ts| ts <= t).copied();
    Some(t - before.unwrap_or(last - cycle))
}

/// `loading_ramp_<side>` (running nodes, `loading_ramp` > 0): for `loading_ramp_time` after a foot's heel
/// strike, an upper barrier on that foot's vertical force (all its contacts, body weights) that rises linearly
/// from `loading_ramp_start_bw` to one body weight: people load the landing foot over tens of milliseconds, the
/// plan's rigid heel takes the whole load at its first node (docs/kinetics.md).
fn loading_ramp(c: &NodeContext) -> Vec<CostItem> {
    let config = c.config();
    let (w, time) = (config.weights.loading_ramp, config.loading_ramp_time);
    let f0 = config.loading_ramp_start_bw;
    if c.terminal || w <= 0.0 || time <= 0.0 {
        return Vec::new();
    }
    let mut out = Vec::new();
    for side in [Side::Right, Side::Left] {
        let Some(tau) = time_since_touchdown(c.inputs.pattern, c.inputs.layout, c.k, side) else {
            continue;
        };
        let contacts = foot_contacts(&c.inputs.phase_contacts[c.phase], side);
        if tau >= time || contacts.is_empty() {
            continue;
        }
        let r = ResidualVerticalForce::new(c.model(), contacts);
        out.push(item(
            format!("loading_ramp_{}", side.suffix()),
            Box::new(r),
            below(c, f0 + (1.0 - f0) * tau / time),
            w,
        ));
    }
    out
}

/// `force_cap_<side>` (running nodes, `force_cap` > 0): an upper barrier at `force_cap_bw` body weights on each
/// foot's vertical force (all its contacts): people's single-foot force peaks near 1.1–1.2 BW at this speed
/// (docs/kinetics.md).
fn force_cap(c: &NodeContext) -> Vec<CostItem> {
    let config = c.config();
    let w = config.weights.force_cap;
    if c.terminal || w <= 0.0 || config.force_cap_bw <= 0.0 {
        return Vec::new();
    }
    let mut out = Vec::new();
    for side in [Side::Right, Side::Left] {
        let contacts = foot_contacts(&c.inputs.phase_contacts[c.phase], side);
        if contacts.is_empty() {
            continue;
        }
        let r = ResidualVerticalForce::new(c.model(), contacts);
        out.push(item(
            format!("force_cap_{}", side.suffix()),
            Box::new(r),
            below(c, config.force_cap_bw),
            w,
        ));
    }
    out
}

/// The posture residual's weights per tangent row: base translation 0, the trunk (pelvis orientation and
/// lumbar joints) × `posture_trunk`, the rates × `posture_velocity`, the base's linear rates ×
/// `posture_base_velocity`.
pub fn posture_weights(m: &Model, joints: &[&str], config: &ProblemConfig) -> DVector<f64> {
    let w = &config.weights;
    let ndx = 2 * m.nv;
    let mut posture_w = DVector::from_element(ndx, 1.0);
    for i in 0..3 {
        posture_w[i] = 0.0;
    }
    let trunk: Vec<usize> = (3..6)
        .chain(
            joints
                .iter()
                .enumerate()
                .filter(|(_, n)| n.starts_with("lumbar_"))
                .map(|(j, _)| 6 + j),
        )
        .collect();
    for &i in &trunk {
        posture_w[i] = w.posture_trunk;
        posture_w[m.nv + i] = w.posture_trunk;
    }
    for i in 0..m.nv {
        posture_w[m.nv + i] *= w.posture_velocity;
    }
    for i in 0..3 {
        posture_w[m.nv + i] *= w.posture_base_velocity;
    }
    posture_w
}

/// The joint-limit barrier: its reference state (the base at the origin, zero joints) and the bounds on
/// `x ⊖ x_ref` (the model's joint ranges, narrowed by `joint_range_deg`; rates within `velocity_limit`).
pub fn joint_limit_bounds(
    m: &Model,
    joints: &[&str],
    config: &ProblemConfig,
    file: &str,
) -> Result<LimitBounds, GaitProblemError> {
    let ndx = 2 * m.nv;
    let mut x_lim_ref = DVector::zeros(m.nq + m.nv);
    x_lim_ref[6] = 1.0;
    let mut lb = DVector::from_element(ndx, f64::NEG_INFINITY);
    let mut ub = DVector::from_element(ndx, f64::INFINITY);
    let ranges = &config.joint_range_deg;
    for (name, [a, b]) in ranges {
        let field = format!("problem.joint_range_deg.{name}");
        let value = format!("{:?}", [a, b]);
        if !joints.contains(&name.as_str()) {
            return Err(invalid(file, field, value, "not a joint of the model"));
        }
        if !(a.is_finite() && b.is_finite() && a < b) {
            return Err(invalid(
                file,
                field,
                value,
                "must be finite [lower, upper] degrees with lower < upper",
            ));
        }
    }
    for j in 0..m.nu() {
        let (lo, hi) = (m.lower_position_limit[7 + j], m.upper_position_limit[7 + j]);
        if lo.is_finite() && hi.is_finite() && lo < hi {
            lb[6 + j] = lo;
            ub[6 + j] = hi;
            if let Some([a, b]) = ranges.get(joints[j]) {
                lb[6 + j] = a.to_radians().clamp(lo, hi);
                ub[6 + j] = b.to_radians().clamp(lo, hi);
            }
        }
        lb[m.nv + 6 + j] = -config.velocity_limit;
        ub[m.nv + 6 + j] = config.velocity_limit;
    }
    Ok((x_lim_ref, lb, ub))
}
