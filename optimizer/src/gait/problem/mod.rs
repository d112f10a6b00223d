//! The paper's gait optimal-control problem (Boukheddimi et al. 2020, Sec. III and eq. 4–5) built from a gait
//! pattern scaled to a subject. Its options and weights are a [`ProblemConfig`], read from a preset file
//! (`models/presets/`); the measurements behind each value are in `docs/experiments.md`.
//!
//! # Nodes
//! Phase `p` of duration `T_p` gets `n_p = ⌈T_p / dt_max⌉` nodes of `dt_p = T_p / n_p`; semi-implicit Euler.
//! The terminal node is the state at the end of phase 8; with `terminal_dt` its costs are weighed like a
//! running node's (× the last interval's time step).
//!
//! # Contacts
//! Each phase's contacts (3D heel/toe points, 6D soles) are rigid (KKT), stabilized by Baumgarte gains towards
//! the placement the pattern gives them when they are created: on the floor, flat soles. There is no impulse at
//! heel strike: the landing foot is brought to rest by its costs, and a rigid impulse would only add a
//! discontinuity the soft-contact MuJoCo replay does not have. With `friction_cone` the contacts are
//! unilateral: the forces stay in a friction cone and a flat foot's CoP inside its outline.
//!
//! # Costs of a node at time `t` in phase `p` (fraction `s = (t − t_p) / T_p` of the phase)
//! Each term is one function of `costs.rs`, listed in its table `TERMS` in this order ([`cost_terms`]):
//! - `com`: CoM towards `c_p(s)`, the phase-end targets interpolated from the phase start through the
//!   mid-phase knot (a constant phase-end target drags the CoM ahead of the feet);
//! - `swing_heel`, `swing_toe`: the swing foot's points not in contact towards their targets, interpolated
//!   the same way;
//! - `ground_<point>`: a barrier `z ≥ 0` on every heel and toe point not in contact; the swing toe keeps
//!   `clearance` in the flexing phase, where the targets alone let it skim the floor;
//! - `ground_<frame>_medial`, `_lateral` (`foot_edges`): on a foot standing on its heel or toe point alone,
//!   that point's edges stay above the floor, so the foot pivots without rolling over;
//! - `toe_velocity`: the swing toe at rest at the last node of each half cycle, so that the foot lands at rest;
//! - `landing_<frame>`, `landing_velocity_<frame>`: at the node that creates a contact (and at the terminal
//!   node, for the next cycle's foot flat), the frame on its contact reference and at rest: without an
//!   impulse, the Baumgarte terms alone would drag a landing foot through the floor;
//! - `drift_<frame>` (weight `contact_drift`): every active heel and toe contact on its reference, which the
//!   Baumgarte terms hold at the acceleration level only;
//! - `pivot_<frame>`: a foot on one point contact does not spin about the vertical;
//! - `posture`: `x ⊖ (q_ref, v_ref)`, the next knot posture (mid-phase, then phase end; with `joint_peaks`
//!   each joint's own peak) with its rate reference (`posture_rates`, shaped by `pattern_rates`), base
//!   translation excluded and the trunk weighed more; tenfold (`posture_end`) at the last node of each half
//!   cycle. The rates are part of the residual: a posture cost on `q` alone leaves the light distal segments
//!   free to swing;
//! - `joint_limits`: a barrier keeping the joint angles in the model's limits (narrowed by `joint_range_deg`)
//!   and the rates within `velocity_limit`;
//! - `torque`: `‖u‖²`;
//! - `friction_<frame>` (`friction_cone`), `force_<frame>` (`force_regularization`): the friction cone (μ,
//!   inscribed linearized facets, unilateral row; about the world vertical for points) and for soles the CoP
//!   inside the foot's trapezoid outline; `‖λ‖²` shares the load between contacts instead of letting one pull.
//! - `periodic` (`periodic`, terminal node): `x_N ⊖ x_0⁺`, the final state towards the initial state moved one
//!   stride ahead along x (the next cycle's first contacts ahead of phase 1's), orientation, joints and every
//!   velocity equal, so that the cycle chains into steady walking without a jump.
//!
//! # Smoothed barriers
//! The optimum rides some of its inequalities (a trailing toe's force held at zero, a swing point at its
//! clearance, a joint at its limit). On a quadratic barrier's kink the Gauss–Newton model switches on and off
//! between iterations and FDDP crawls, so the barriers are smoothed (`SmoothBarrier`, a softplus over a width
//! δ): identical to the paper's quadratic barriers a few δ away from the bound.
//!
//! Torque limits (from `models/torque_limits.toml`, scaled by body mass) are the control bounds of Box-FDDP.
//!
//! # Initial state
//! The pattern's initial state, its base shifted onto phase 1's contacts, then its configuration moved (least
//! change, damped Gauss–Newton) so that phase 1's contacts hold exactly, its velocity through an inelastic
//! impulse on them: the pattern's posture played on another body is not quite on its contacts. Phase 1's
//! contact references are those frames put on the floor; later contacts take over from the previous ones (a
//! toe from its flat sole, a sole from its heel), so a foot's references stay consistent with its geometry.
//!
//! The initial state is fixed, also under `periodic`: FDDP's shooting problem has a fixed `x0`, and the
//! trial's own state keeps the periodic cycle anchored to the motion the plan is compared with (Table I, ROM).
//!
//! # Initial guess
//! From the pattern alone: the knot postures interpolated on the manifold, each node's base shifted so that its
//! phase's contact points sit on their placements on average; velocities by finite differences; quasi-static
//! torques.

mod config;
mod contacts;
mod costs;
mod describe;
mod guess;
mod layout;
mod solution;
mod targets;

use std::sync::Arc;

use nalgebra::DVector;
use thiserror::Error;

pub use config::{ComFromPosture, DEFAULT_PRESET, MomentCap, PRESETS, ProblemConfig, Weights};
pub use guess::GuessStates;
pub use layout::NodeInfo;
pub use targets::{JointShift, KNOT_FIT_LISTED_DEG, Knot, KnotFit};

use super::pattern::{GaitPattern, PatternError, PhaseKind};
use crate::multibody::{Data, Model};
use crate::ocp::contact_fwd::{DifferentialContactFwdDynamics, NamedContact};
use crate::ocp::integrated::IntegratedActionModel;
use crate::ocp::{ActionModel, ShootingProblem, State};
use contacts::{
    POINTS, contact_references, derive_reference, fit_base, make_consistent, named_contact,
    rescale_positions,
};
use costs::{CostInputs, NodeContext};
use layout::Layout;
use targets::{Reorder, TargetInputs, invalid};

/// The names of the cost terms, in the order their items enter each node's cost sum.
pub fn cost_terms() -> Vec<&'static str> {
    costs::TERMS.iter().map(|t| t.name).collect()
}

/// Errors while building the problem.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum GaitProblemError {
    /// The pattern is invalid.
    #[error(transparent)]
    Pattern(#[from] PatternError),
    /// A configuration (preset) file cannot be read or does not make a configuration.
    #[error("{file}: {message}")]
    Config {
        /// The file (or the built-in preset's name).
        file: String,
        /// What is wrong, naming the field.
        message: String,
    },
    /// A value of the pattern or configuration cannot make a problem.
    #[error("{file}: {field} = {value}: {reason}")]
    Invalid {
        /// The file.
        file: String,
        /// The field.
        field: String,
        /// Its value.
        value: String,
        /// Why.
        reason: String,
    },
}

/// The built problem with its guess and what is needed to describe and export it.
pub struct GaitProblem {
    /// The model.
    pub model: Arc<Model>,
    /// The pattern (as scaled for the subject; with `periodic_contacts`, as closed).
    pub pattern: GaitPattern,
    /// The configuration used.
    pub config: ProblemConfig,
    /// The shooting problem.
    pub problem: ShootingProblem,
    /// One per node, terminal included.
    pub nodes: Vec<NodeInfo>,
    /// Initial guess of the states (N + 1).
    pub guess_xs: Vec<DVector<f64>>,
    /// Initial guess of the controls (N).
    pub guess_us: Vec<DVector<f64>>,
    /// Torque limits (upper; the lower is its negative), one per joint.
    pub torque_limits: Option<DVector<f64>>,
    /// Each node's cost items as written to `problem.json` (name, weight, activation, residual).
    pub node_costs: Vec<serde_json::Value>,
    /// How far the contact fit moved each knot posture of the pattern (x0 always; the mid and phase-end
    /// knots when the targets are made consistent).
    pub knot_fits: Vec<KnotFit>,
    /// The cycle's stride (m, along x): the next cycle's first contacts ahead of phase 1's.
    pub stride: f64,
    /// The initial state moved one stride ahead along x: the terminal reference of `periodic`.
    pub periodic_target: DVector<f64>,
    /// The SLIP fitted to the pattern, with `slip_force` on (recorded in `problem.json`).
    pub slip: Option<super::slip::SlipFit>,
    /// How far `periodic_contacts` moved each foot's last stance (horizontal offset, m); empty
    /// without it.
    pub contact_shifts: Vec<(crate::gait::foot::Side, nalgebra::Vector3<f64>)>,
    /// Each phase's contacts with the references its nodes' dynamics hold (derived from the pattern's
    /// placements and x0, and closed by `periodic_contacts`): what `problem.json` records.
    pub phase_contacts: Vec<Vec<NamedContact>>,
}

/// The subject's pattern: the pattern's positions scaled by the subject model's leg length over the source
/// trial's (`scale_by_leg_length`), the pattern itself otherwise.
fn pattern_for_model(
    m: &Model,
    pattern: &GaitPattern,
    config: &ProblemConfig,
    file: &str,
) -> Option<GaitPattern> {
    // The scaled model's legs are not in the source model's proportion to stature, and a CoM target scaled by
    // stature alone makes it crouch.
    let leg_ratio = match super::extract::leg_figures(m, file) {
        Ok((leg, _)) if config.scale_by_leg_length && leg > 0.0 => leg / pattern.meta.leg_length,
        _ => 1.0,
    };
    ((leg_ratio - 1.0).abs() > 1e-12).then(|| rescale_positions(pattern, leg_ratio))
}

/// Checks that the model has the pattern's joints and frames and the feet's contact frames, and that the torque
/// limits fit it; returns the pattern's joint index of each model joint.
fn check_model(
    m: &Model,
    pattern: &GaitPattern,
    torque_limits: Option<&DVector<f64>>,
    file: &str,
) -> Result<Vec<usize>, GaitProblemError> {
    let joints: Vec<&str> = super::model_joint_names(m);
    let frames: Vec<&str> = m.frames.iter().map(|f| f.name.as_str()).collect();
    pattern.check_names(&joints, &frames, file)?;
    for p in POINTS.iter().chain(["sole_r", "sole_l"].iter()) {
        if m.frame_id(p).is_none() {
            return Err(invalid(
                file,
                "model".into(),
                m.name.clone(),
                &format!("has no contact frame '{p}'"),
            ));
        }
    }
    let perm = pattern.joint_permutation(&joints, file)?;
    if let Some(t) = torque_limits
        && (t.len() != m.nu() || t.iter().any(|x| !(*x > 0.0)))
    {
        return Err(invalid(
            file,
            "torque_limits".into(),
            format!("{} values", t.len()),
            "need one positive limit per joint",
        ));
    }
    Ok(perm)
}

/// Builds the problem for `model` from `pattern` (already scaled to the subject). `file` labels errors.
pub fn build_gait_problem(
    model: Arc<Model>,
    pattern: &GaitPattern,
    config: &ProblemConfig,
    torque_limits: Option<DVector<f64>>,
    file: &str,
) -> Result<GaitProblem, GaitProblemError> {
    config.check(file)?;
    pattern.validate(file)?;
    let m = &*model;
    let scaled = pattern_for_model(m, pattern, config, file);
    let pattern = scaled.as_ref().unwrap_or(pattern);
    let perm = check_model(m, pattern, torque_limits.as_ref(), file)?;
    let to = Reorder { m, perm: &perm };
    let layout = Layout::new(pattern, config.dt_max);

    // Contact references: the pattern's placements; x0: the pattern's initial state, the base fitted to phase
    // 1's contacts.
    let mut data = Data::new(m);
    let pattern_contacts = named_contacts(m, pattern, config.baumgarte);
    let mut q0 = to.q(&pattern.initial.q);
    fit_base(m, &mut data, &mut q0, &pattern_contacts[0]);
    let mut phase_contacts = contact_references(m, &mut data, &q0, &pattern_contacts);
    // The stride: how far the next cycle's first contacts (derived from the last phase's, as the terminal
    // node's landing costs place them) lie ahead of phase 1's along x.
    let stride = cycle_stride(m, &pattern_contacts[0], &phase_contacts);
    // `periodic_contacts`: the cycle's contacts closed one stride ahead: the leading foot's last landing moved
    // (and the body over the final double support), the trailing toe of phase 1 moved back (x0 follows it).
    let contact_shifts = if config.periodic_contacts {
        contacts::cycle_closure(m, &phase_contacts, stride)
    } else {
        Vec::new()
    };
    let closed;
    let (pattern, pattern_contacts) = if contact_shifts.is_empty() {
        (pattern, pattern_contacts)
    } else {
        closed = contacts::closed_pattern(pattern, &phase_contacts, &contact_shifts);
        let pc = named_contacts(m, &closed, config.baumgarte);
        phase_contacts = contact_references(m, &mut data, &q0, &pc);
        contacts::close_cycle(&mut phase_contacts, &contact_shifts);
        (&closed, pc)
    };
    // The pattern's posture, played on another body, leaves its stance sole a few degrees off flat: make x0
    // satisfy phase 1's contacts exactly (least change of q), and its velocity too: it goes through a perfectly
    // inelastic impulse on those contacts (left moving, the Baumgarte damping alone lets the flat foot roll 5°
    // and its toe sink 1 cm).
    let mut v0 = to.v(&pattern.initial.v);
    let q0_pattern = q0.clone();
    make_consistent(m, &mut data, &mut q0, &mut v0, &phase_contacts[0], true);
    let mut knot_fits = vec![KnotFit::new(
        m,
        (1, &pattern.phases[0].name),
        Knot::Start,
        &q0_pattern,
        &q0,
    )];
    let knots = targets::knot_postures(
        (m, &mut data),
        pattern,
        config,
        &phase_contacts,
        (&to, &q0),
        &mut knot_fits,
    );
    let peaks = targets::joint_peaks(pattern, config, &perm, file)?;
    for (i, q) in knots.boundary.iter().enumerate() {
        if q.iter().any(|x| !x.is_finite()) {
            return Err(invalid(
                file,
                format!("phases[{}].target.q", i.saturating_sub(1)),
                "NaN".into(),
                "is not finite",
            ));
        }
    }
    let inputs = TargetInputs {
        pattern,
        config,
        phase_contacts: &phase_contacts,
        knots: &knots,
        to: &to,
        file,
    };
    let targets = targets::phase_targets((m, &mut data), &inputs, &q0)?;

    let mut periodic_target = state_of(m, &q0, &v0);
    periodic_target[0] += stride;
    let joints = super::model_joint_names(m);
    let slip = fit_slip(m, pattern, config, &targets, &phase_contacts, stride, file)?;
    let inputs = CostInputs {
        model: &model,
        config,
        pattern,
        layout: &layout,
        targets: &targets,
        peaks: &peaks,
        first_contacts: &pattern_contacts[0],
        phase_contacts: &phase_contacts,
        point_frames: POINTS
            .iter()
            .map(|p| m.frame_id(p).expect("checked"))
            .collect(),
        state: State::multibody(model.clone()),
        posture_weights: costs::posture_weights(m, &joints, config),
        limits: costs::joint_limit_bounds(m, &joints, config, file)?,
        periodic_target: periodic_target.clone(),
        slip,
        stride,
    };
    let bounds = node_bounds(m, &layout, config, torque_limits.as_ref(), file)?;
    let (node_costs, running, terminal) = node_models(&inputs, &bounds);
    let x0 = state_of(m, &q0, &v0);
    if x0.iter().any(|x| !x.is_finite()) {
        return Err(invalid(
            file,
            "initial".into(),
            "NaN".into(),
            "the initial state is not finite",
        ));
    }
    let mut problem = ShootingProblem::new(x0, running, terminal);
    let guess_xs =
        guess::guess_states((m, &mut data), &layout, &knots, &phase_contacts, (&q0, &v0));
    let guess_us = guess::guess_controls(&mut problem, &guess_xs, torque_limits.as_ref());
    knot_fits.sort_by_key(|f| (f.phase, f.knot));
    Ok(GaitProblem {
        model,
        pattern: pattern.clone(),
        config: config.clone(),
        problem,
        nodes: layout.nodes,
        guess_xs,
        guess_us,
        torque_limits,
        node_costs,
        knot_fits,
        stride,
        periodic_target,
        slip,
        contact_shifts,
        phase_contacts,
    })
}

/// Each phase's contacts of `pattern` as contact models (frame, kind, reference placement, Baumgarte gains).
fn named_contacts(m: &Model, pattern: &GaitPattern, baumgarte: [f64; 2]) -> Vec<Vec<NamedContact>> {
    pattern
        .phases
        .iter()
        .map(|ph| {
            ph.contacts
                .iter()
                .map(|c| named_contact(m, c, baumgarte))
                .collect()
        })
        .collect()
}

/// A node's control bounds (lower, upper).
type ControlBounds = (DVector<f64>, DVector<f64>);

/// The time of each side's heel strike in the layout's contact schedule (right, left): the first node where a
/// frame of the side's foot (`_r` / `_l`) is in contact after a node where none is, cyclically over the running
/// nodes (the report's cycles start there too). `None` for a foot that never lands.
fn heel_strikes(layout: &Layout) -> [Option<f64>; 2] {
    let running = &layout.nodes[..layout.horizon()];
    let n = running.len();
    ["_r", "_l"].map(|suffix| {
        let down = |k: usize| running[k].contacts.iter().any(|(f, _)| f.ends_with(suffix));
        (0..n)
            .find(|&k| down(k) && !down((k + n - 1) % n))
            .map(|k| running[k].time)
    })
}

/// Each node's control bounds: the torque limits (±), tightened by the moment caps over their windows of each
/// side's cycle (`config.moment_caps`; the percent of a node at time `t` is `(t − t_hs) mod T` over the cycle's
/// duration `T`, from the side's heel strike `t_hs`). `None` without torque limits.
fn node_bounds(
    m: &Model,
    layout: &Layout,
    config: &ProblemConfig,
    torque_limits: Option<&DVector<f64>>,
    file: &str,
) -> Result<Vec<Option<ControlBounds>>, GaitProblemError> {
    let nodes = layout.nodes.len();
    let Some(t) = torque_limits else {
        if config.moment_caps.is_empty() {
            return Ok(vec![None; nodes]);
        }
        return Err(invalid(
            file,
            "problem.moment_caps".into(),
            format!("{} caps", config.moment_caps.len()),
            "a moment cap bounds the torque limits, and this problem has none",
        ));
    };
    let mut bounds = vec![(-t.clone(), t.clone()); nodes];
    let joints = super::model_joint_names(m);
    let mass = m.total_mass();
    let period = layout.nodes[layout.horizon()].time - layout.nodes[0].time;
    let strikes = heel_strikes(layout);
    for (i, c) in config.moment_caps.iter().enumerate() {
        for (side, suffix) in ["_r", "_l"].iter().enumerate() {
            let name = format!("{}{suffix}", c.joint);
            let Some(j) = joints.iter().position(|n| *n == name) else {
                return Err(invalid(
                    file,
                    format!("problem.moment_caps[{i}].joint"),
                    format!("{:?}", c.joint),
                    &format!("the model has no joint '{name}'"),
                ));
            };
            let Some(t_hs) = strikes[side] else {
                return Err(invalid(
                    file,
                    format!("problem.moment_caps[{i}]"),
                    format!("{:?}", c.joint),
                    &format!(
                        "the pattern's foot '{suffix}' never lands: a cycle window has no start"
                    ),
                ));
            };
            let [a, b] = c.window_percent;
            for (node, (lo, hi)) in layout.nodes.iter().zip(bounds.iter_mut()) {
                let pct = 100.0 * (node.time - t_hs).rem_euclid(period) / period;
                if pct < a || pct > b {
                    continue;
                }
                if let Some(v) = c.min {
                    lo[j] = lo[j].max(v * mass);
                }
                if let Some(v) = c.max {
                    hi[j] = hi[j].min(v * mass);
                }
                if lo[j] > hi[j] {
                    return Err(invalid(
                        file,
                        format!("problem.moment_caps[{i}]"),
                        format!("{:?}", c.joint),
                        &format!(
                            "leaves '{name}' no torque at {pct:.1} % of its cycle: [{:.1}, {:.1}] N·m",
                            lo[j], hi[j]
                        ),
                    ));
                }
            }
        }
    }
    Ok(bounds.into_iter().map(Some).collect())
}

/// The running and terminal action models, with each node's costs built once: described for problem.json,
/// then handed to its action model.
#[allow(clippy::type_complexity)]
fn node_models(
    inputs: &CostInputs,
    bounds: &[Option<ControlBounds>],
) -> (
    Vec<serde_json::Value>,
    Vec<Arc<dyn ActionModel>>,
    Arc<IntegratedActionModel>,
) {
    let layout = inputs.layout;
    let horizon = layout.horizon();
    let mut node_costs = Vec::with_capacity(horizon + 1);
    let mut models: Vec<IntegratedActionModel> = (0..=horizon)
        .map(|k| {
            let costs = costs::node_costs(&NodeContext::new(inputs, k));
            node_costs.push(describe::describe_costs(&costs));
            let contacts = inputs.phase_contacts[layout.nodes[k].phase].clone();
            let mut diff =
                DifferentialContactFwdDynamics::new(inputs.model.clone(), contacts, costs);
            diff.bounds = bounds[k].clone();
            let dt = layout.nodes[if k == horizon { k - 1 } else { k }].dt;
            IntegratedActionModel::euler(diff, dt)
        })
        .collect();
    let terminal = Arc::new(models.pop().expect("a terminal node"));
    let running = models
        .into_iter()
        .map(|a| Arc::new(a) as Arc<dyn ActionModel>)
        .collect();
    (node_costs, running, terminal)
}

/// The SLIP of the `slip_force` cost (None when it is off), fitted to the pattern: the subject's mass, the mean
/// stance-leg length of the single-support (flexing) phases at their mid knot, half the stride, half the
/// cycle's duration (docs/slip.md).
fn fit_slip(
    m: &Model,
    pattern: &GaitPattern,
    config: &ProblemConfig,
    targets: &[targets::PhaseTargets],
    phase_contacts: &[Vec<NamedContact>],
    stride: f64,
    file: &str,
) -> Result<Option<super::slip::SlipFit>, GaitProblemError> {
    if config.weights.slip_force <= 0.0 {
        return Ok(None);
    }
    // The stance leg's length at mid single support: the CoM target at each flexing phase's mid knot from the
    // mean of the support foot's contact references (the cost's leg anchor).
    let heights: Vec<f64> = pattern
        .phases
        .iter()
        .zip(targets)
        .zip(phase_contacts)
        .filter(|((ph, _), pc)| ph.kind == PhaseKind::Flexing && !pc.is_empty())
        .map(|((_, tg), pc)| {
            let anchor = pc
                .iter()
                .map(|c| c.contact.reference.translation)
                .sum::<nalgebra::Vector3<f64>>()
                / pc.len() as f64;
            (tg.com_mid.unwrap_or((tg.com.0 + tg.com.1) / 2.0) - anchor).norm()
        })
        .collect();
    let apex_height = if heights.is_empty() {
        f64::NAN
    } else {
        heights.iter().sum::<f64>() / heights.len() as f64
    };
    let target = super::slip::SlipTarget {
        mass: m.inertias.iter().map(|i| i.mass).sum(),
        apex_height,
        step_length: stride / 2.0,
        step_time: pattern.phases.iter().map(|p| p.duration).sum::<f64>() / 2.0,
    };
    super::slip::fit(&target).map(Some).map_err(|e| {
        invalid(
            file,
            "problem.weights.slip_force".into(),
            config.weights.slip_force.to_string(),
            &format!("the SLIP cannot be fitted to the pattern: {e}"),
        )
    })
}

/// The state `[q; v]`.
fn state_of(m: &Model, q: &DVector<f64>, v: &DVector<f64>) -> DVector<f64> {
    let mut x = DVector::zeros(m.nq + m.nv);
    x.rows_mut(0, m.nq).copy_from(q);
    x.rows_mut(m.nq, m.nv).copy_from(v);
    x
}

/// The stride of a cycle (m, along x): the mean forward offset of the next cycle's first contacts (each derived
/// from the last phase's contacts, as the terminal node's landing costs place them) from phase 1's own.
fn cycle_stride(m: &Model, first: &[NamedContact], phase_contacts: &[Vec<NamedContact>]) -> f64 {
    let last = &phase_contacts[phase_contacts.len() - 1];
    let offsets: Vec<f64> = first
        .iter()
        .zip(&phase_contacts[0])
        .filter(|(c, _)| !last.iter().any(|o| o.name == c.name))
        .map(|(c, start)| {
            derive_reference(m, last, c).contact.reference.translation.x
                - start.contact.reference.translation.x
        })
        .collect();
    if offsets.is_empty() {
        0.0
    } else {
        offsets.iter().sum::<f64>() / offsets.len() as f64
    }
}

impl GaitProblem {
    /// How far the final state `xs[N]` is from the initial state moved one stride ahead
    /// ([`GaitProblem::periodic_target`]): `summary.json`'s periodicity gap, whether `periodic` is on or not.
    pub fn periodicity_gap(&self, xs: &[DVector<f64>]) -> crate::outputs::PeriodicityGap {
        let m = &*self.model;
        let (nq, nv) = (m.nq, m.nv);
        let xn = &xs[xs.len() - 1];
        let target = &self.periodic_target;
        let qn = xn.rows(0, nq).into_owned();
        let qt = target.rows(0, nq).into_owned();
        let dq = crate::algorithms::configuration::difference(m, &qt, &qn);
        let dv = xn.rows(nq, nv) - target.rows(nq, nv);
        let amax = |v: nalgebra::DVectorView<f64>| v.iter().fold(0.0f64, |a, x| a.max(x.abs()));
        crate::outputs::PeriodicityGap {
            periodic: self.config.periodic,
            stride_m: self.stride,
            joint_angle_deg: amax(dq.rows(6, nv - 6)).to_degrees(),
            joint_rate: amax(dv.rows(6, nv - 6)),
            base_forward_mm: 1e3 * (qn[0] - qt[0]),
            base_sideways_mm: 1e3 * (qn[1] - qt[1]),
            base_height_mm: 1e3 * (qn[2] - qt[2]),
            base_orientation_deg: dq.rows(3, 3).norm().to_degrees(),
            base_linear_velocity: dv.rows(0, 3).norm(),
            base_angular_velocity: dv.rows(3, 3).norm(),
        }
    }
}
