//! The targets of each phase: the knot postures (phase starts and ends, mid-phase) put on their contacts, each
//! joint's peak knot, and the CoM, swing-point and rate targets taken from them.

use nalgebra::{DVector, Vector3};
use serde::{Deserialize, Serialize};

use super::GaitProblemError;
use super::ProblemConfig;
use super::contacts::{
    POINTS, contact_point, fit_base, fk_points, make_consistent, point_in_contact, v3,
};
use crate::algorithms::configuration::difference;
use crate::algorithms::contact::ContactKind;
use crate::gait::pattern::GaitPattern;
use crate::multibody::{Data, Model};
use crate::ocp::contact_fwd::NamedContact;

/// One joint moved by the contact fit of a knot posture.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct JointShift {
    /// The joint (model name).
    pub joint: String,
    /// Its angle in the pattern (deg).
    pub pattern_deg: f64,
    /// Its angle once the posture is on its contacts (deg).
    pub fitted_deg: f64,
}

/// A knot posture of a phase, in time order.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Knot {
    /// The initial state, on phase 1's contacts.
    Start,
    /// The mid-phase knot, on the phase's contacts.
    Mid,
    /// The phase-end target, on the phase's contacts and those the next phase creates.
    End,
}

impl Knot {
    /// The name used in files (`start`, `mid`, `end`).
    pub fn name(self) -> &'static str {
        match self {
            Knot::Start => "start",
            Knot::Mid => "mid",
            Knot::End => "end",
        }
    }
}

/// How far the contact fit (`make_consistent`) moved one of the pattern's knot postures: the trial's
/// posture played on a rigid foot laid flat (or on its points) is not quite on the floor, and the least
/// change that puts it there lands mostly on the ankle, subtalar and hip angles.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct KnotFit {
    /// The phase (1-based).
    pub phase: usize,
    /// Its name in the pattern.
    pub phase_name: String,
    /// Which knot of the phase.
    pub knot: Knot,
    /// Change of the base position (m), after the base was shifted onto the contacts.
    pub base_translation_m: f64,
    /// Change of the base orientation (deg).
    pub base_rotation_deg: f64,
    /// The joints moved by at least [`KNOT_FIT_LISTED_DEG`], largest change first.
    pub joints: Vec<JointShift>,
}

/// The smallest joint change a [`KnotFit`] lists (deg).
pub const KNOT_FIT_LISTED_DEG: f64 = 0.5;

impl KnotFit {
    pub(super) fn new(
        m: &Model,
        (phase, phase_name): (usize, &str),
        knot: Knot,
        raw: &DVector<f64>,
        fitted: &DVector<f64>,
    ) -> Self {
        let d = difference(m, raw, fitted);
        let names = crate::gait::model_joint_names(m);
        let mut joints: Vec<JointShift> = names
            .iter()
            .enumerate()
            .filter(|&(j, _)| d[6 + j].to_degrees().abs() >= KNOT_FIT_LISTED_DEG)
            .map(|(j, n)| JointShift {
                joint: n.to_string(),
                pattern_deg: raw[7 + j].to_degrees(),
                fitted_deg: fitted[7 + j].to_degrees(),
            })
            .collect();
        joints.sort_by(|a, b| {
            let c = |s: &JointShift| (s.fitted_deg - s.pattern_deg).abs();
            c(b).total_cmp(&c(a)).then_with(|| a.joint.cmp(&b.joint))
        });
        KnotFit {
            phase,
            phase_name: phase_name.to_string(),
            knot,
            base_translation_m: d.rows(0, 3).norm(),
            base_rotation_deg: d.rows(3, 3).norm().to_degrees(),
            joints,
        }
    }
}

/// The rate reference of `pattern_rates` at `u ∈ [0, 1)` of a knot-to-knot segment: linear in time from the
/// previous knot's velocity `va` to the next one's `vb`, shifted so that its mean over the segment is still the
/// knot-to-knot rate `mean`.
pub(super) fn shaped_rate(mean: f64, va: f64, vb: f64, u: f64) -> f64 {
    mean + va * (0.5 - u) + vb * (u - 0.5)
}

/// A tracked foot point of a phase: its index in [`POINTS`], start, optional mid-phase knot and end targets.
pub(super) type TrackedPoint = (usize, Vector3<f64>, Option<Vector3<f64>>, Vector3<f64>);

fn lerp(a: &Vector3<f64>, b: &Vector3<f64>, s: f64) -> Vector3<f64> {
    a * (1.0 - s) + b * s
}

/// Piecewise-linear in `s ∈ [0, 1]` through `a`, the optional knot `mid` at `f`, and `b`.
pub(super) fn knots(
    a: &Vector3<f64>,
    mid: Option<&Vector3<f64>>,
    b: &Vector3<f64>,
    f: Option<f64>,
    s: f64,
) -> Vector3<f64> {
    match (mid, f) {
        (Some(m), Some(f)) if s < f => lerp(a, m, s / f),
        (Some(m), Some(f)) => lerp(m, b, (s - f) / (1.0 - f)),
        _ => lerp(a, b, s),
    }
}

/// The error of a value that cannot make a problem.
pub(super) fn invalid(file: &str, field: String, value: String, reason: &str) -> GaitProblemError {
    GaitProblemError::Invalid {
        file: file.into(),
        field,
        value,
        reason: reason.into(),
    }
}

/// The pattern's states in the model's joint order (`perm[j]`: the pattern's index of model joint `j`).
pub(super) struct Reorder<'a> {
    /// The model.
    pub m: &'a Model,
    /// The pattern's joint index of each model joint.
    pub perm: &'a [usize],
}

impl Reorder<'_> {
    /// A configuration (its quaternion normalized).
    pub fn q(&self, pq: &[f64]) -> DVector<f64> {
        let m = self.m;
        let mut q = DVector::zeros(m.nq);
        q.rows_mut(0, 7).copy_from_slice(&pq[..7]);
        let n = (q.rows(3, 4)).norm();
        for i in 3..7 {
            q[i] /= n;
        }
        for (j, &k) in self.perm.iter().enumerate() {
            q[7 + j] = pq[7 + k];
        }
        q
    }

    /// A velocity.
    pub fn v(&self, pv: &[f64]) -> DVector<f64> {
        let mut v = DVector::zeros(self.m.nv);
        v.rows_mut(0, 6).copy_from_slice(&pv[..6]);
        for (j, &k) in self.perm.iter().enumerate() {
            v[6 + j] = pv[6 + k];
        }
        v
    }
}

/// The pattern's knot postures on this body.
pub(super) struct KnotPostures {
    /// The phase-boundary postures: `boundary[0]` the initial one, `boundary[p + 1]` the end of phase `p`.
    pub boundary: Vec<DVector<f64>>,
    /// Each phase's mid-phase posture and its fraction of the phase (`None`: no mid knot).
    pub mid: Vec<Option<(f64, DVector<f64>)>>,
}

/// The phase-end postures, base fitted to the phase's contacts and to those the next phase creates (the landing
/// foot is on the floor at the end of its swing, so the CoM target taken from this posture lets the leg reach
/// it), and the mid-phase postures on their phase's contacts; with `consistent_targets` each is moved onto
/// those contacts exactly and its fit recorded in `fits`.
pub(super) fn knot_postures(
    (m, data): (&Model, &mut Data),
    pattern: &GaitPattern,
    config: &ProblemConfig,
    phase_contacts: &[Vec<NamedContact>],
    (to, q0): (&Reorder, &DVector<f64>),
    fits: &mut Vec<KnotFit>,
) -> KnotPostures {
    let mut boundary = vec![q0.clone()];
    for (p, ph) in pattern.phases.iter().enumerate() {
        let mut q = to.q(&ph.target.q);
        let mut fit: Vec<NamedContact> = phase_contacts[p].clone();
        if let Some(next) = phase_contacts.get(p + 1) {
            let created: Vec<NamedContact> = next
                .iter()
                .filter(|c| !fit.iter().any(|o| o.name == c.name))
                .cloned()
                .collect();
            fit.extend(created);
        }
        fit_base(m, data, &mut q, &fit);
        if config.consistent_targets {
            let raw = q.clone();
            let mut v = DVector::zeros(m.nv);
            make_consistent(m, data, &mut q, &mut v, &fit, false);
            fits.push(KnotFit::new(m, (p + 1, &ph.name), Knot::End, &raw, &q));
        }
        boundary.push(q);
    }
    let mut mid = Vec::with_capacity(pattern.phases.len());
    for (p, ph) in pattern.phases.iter().enumerate() {
        mid.push(match (&ph.mid, config.mid_targets) {
            (Some(mt), true) => {
                let mut q = to.q(&mt.q);
                fit_base(m, data, &mut q, &phase_contacts[p]);
                if config.consistent_targets {
                    let raw = q.clone();
                    let mut v = DVector::zeros(m.nv);
                    make_consistent(m, data, &mut q, &mut v, &phase_contacts[p], false);
                    fits.push(KnotFit::new(m, (p + 1, &ph.name), Knot::Mid, &raw, &q));
                }
                Some((mt.fraction, q))
            }
            _ => None,
        });
    }
    KnotPostures { boundary, mid }
}

/// One phase's peak knot of every joint (`joint_peaks`), in the model's joint order: where (fraction of the
/// phase), the peak angles and rates. The peaks are not fitted onto the contacts like the postures: angles
/// from different instants are no posture, and fitting them moved s01's stance ankle from 19 to 34 degrees.
pub(super) struct Peaks {
    /// Fraction of the phase at each joint's peak.
    pub at: Vec<f64>,
    /// The peak angles (rad).
    pub q: Vec<f64>,
    /// The rates at the peaks (rad/s).
    pub v: Vec<f64>,
}

/// Each phase's [`Peaks`] when `joint_peaks` is on (else `None` for every phase).
pub(super) fn joint_peaks(
    pattern: &GaitPattern,
    config: &ProblemConfig,
    perm: &[usize],
    file: &str,
) -> Result<Vec<Option<Peaks>>, GaitProblemError> {
    let mut peaks: Vec<Option<Peaks>> = (0..pattern.phases.len()).map(|_| None).collect();
    if config.joint_peaks {
        for (p, ph) in pattern.phases.iter().enumerate() {
            let pk = ph.peaks.as_ref().ok_or_else(|| {
                invalid(
                    file,
                    format!("phases[{p}].peaks"),
                    "absent".into(),
                    "is needed by joint_peaks (extract the pattern again, or set joint_peaks = false in [problem])",
                )
            })?;
            let by_model = |x: &[f64]| perm.iter().map(|&k| x[k]).collect();
            peaks[p] = Some(Peaks {
                at: by_model(&pk.at),
                q: by_model(&pk.q),
                v: by_model(&pk.v),
            });
        }
    }
    Ok(peaks)
}

/// The targets of one phase.
pub(super) struct PhaseTargets {
    /// CoM at the phase start and at its end.
    pub com: (Vector3<f64>, Vector3<f64>),
    /// CoM at the mid-phase knot.
    pub com_mid: Option<Vector3<f64>>,
    /// The swing foot's tracked points.
    pub points: Vec<TrackedPoint>,
    /// Posture at the phase start.
    pub posture_start: DVector<f64>,
    /// Posture at the phase end.
    pub posture: DVector<f64>,
    /// The mid-phase knot (fraction, posture).
    pub mid: Option<(f64, DVector<f64>)>,
    /// Velocities of `pattern_rates` at the phase's knots: start, mid-phase (when `mid` is set), end.
    pub rates: Option<Vec<DVector<f64>>>,
}

/// Everything [`phase_targets`] reads besides the model.
pub(super) struct TargetInputs<'a> {
    pub pattern: &'a GaitPattern,
    pub config: &'a ProblemConfig,
    pub phase_contacts: &'a [Vec<NamedContact>],
    pub knots: &'a KnotPostures,
    pub to: &'a Reorder<'a>,
    pub file: &'a str,
}

/// The targets of every phase, each starting where the previous one ended (the CoM and foot points of `q0`
/// for the first phase).
pub(super) fn phase_targets(
    (m, data): (&Model, &mut Data),
    inp: &TargetInputs,
    q0: &DVector<f64>,
) -> Result<Vec<PhaseTargets>, GaitProblemError> {
    let (pattern, config, knots) = (inp.pattern, inp.config, inp.knots);
    let (pts0, com0) = fk_points(m, data, q0);
    let point_frames: Vec<usize> = POINTS
        .iter()
        .map(|p| m.frame_id(p).expect("checked"))
        .collect();
    let mut com_start = com0;
    let mut point_start: Vec<Vector3<f64>> = point_frames.iter().map(|&f| pts0[f]).collect();
    let mut targets = Vec::with_capacity(pattern.phases.len());
    for (p, ph) in pattern.phases.iter().enumerate() {
        let tg = &ph.target;
        let com_end = config
            .com_from_posture
            .apply(v3(&tg.com), || fk_points(m, data, &knots.boundary[p + 1]).1);
        // Reach check: the CoM target must be within the leg's reach of every contact of the phase.
        for c in &ph.contacts {
            let d = (com_end - v3(&c.translation)).norm();
            if d > pattern.meta.com_reach {
                return Err(invalid(
                    inp.file,
                    format!("phases[{p}].target.com"),
                    format!("{:?}", tg.com),
                    &format!(
                        "is {d:.3} m from the contact {} placement, beyond the leg's reach {:.3} m",
                        c.frame, pattern.meta.com_reach
                    ),
                ));
            }
        }
        let points = swing_points(m, data, inp, p, &point_frames, &mut point_start);
        targets.push(PhaseTargets {
            com: (com_start, com_end),
            com_mid: match (&ph.mid, &knots.mid[p]) {
                (Some(mt), Some((_, mq))) => Some(
                    config
                        .com_from_posture
                        .apply(v3(&mt.com), || fk_points(m, data, mq).1),
                ),
                _ => None,
            },
            points,
            posture_start: knots.boundary[p].clone(),
            posture: knots.boundary[p + 1].clone(),
            mid: knots.mid[p].clone(),
            rates: if config.pattern_rates_on() {
                Some(knot_rates(inp, p)?)
            } else {
                None
            },
        });
        com_start = com_end;
    }
    Ok(targets)
}

/// The swing foot's points of phase `p` that are not in contact, from `start` (updated to this phase's ends).
fn swing_points(
    m: &Model,
    data: &mut Data,
    inp: &TargetInputs,
    p: usize,
    point_frames: &[usize],
    start: &mut [Vector3<f64>],
) -> Vec<TrackedPoint> {
    let ph = &inp.pattern.phases[p];
    let tg = &ph.target;
    let swing = ph.swing.suffix();
    let contacts: Vec<(String, ContactKind)> = ph
        .contacts
        .iter()
        .map(|c| (c.frame.clone(), c.kind))
        .collect();
    let (end_pts, _) = fk_points(m, data, &inp.knots.boundary[p + 1]);
    let mut points = Vec::new();
    for (i, name) in POINTS.iter().enumerate() {
        let end = if name.ends_with(swing) {
            if name.starts_with("heel") {
                v3(&tg.swing_heel)
            } else {
                v3(&tg.swing_toe)
            }
        } else {
            end_pts[point_frames[i]]
        };
        // A point that is in contact in the next phase ends this one on its contact point.
        let end = match inp
            .phase_contacts
            .get(p + 1)
            .and_then(|next| contact_point(m, next, name))
        {
            Some(pt) if !point_in_contact(name, &contacts) => pt,
            _ => end,
        };
        let tracked = name.ends_with(swing) && !point_in_contact(name, &contacts);
        let mid = match (&ph.mid, &inp.knots.mid[p]) {
            (Some(mt), Some(_)) => Some(if name.starts_with("heel") {
                v3(&mt.swing_heel)
            } else {
                v3(&mt.swing_toe)
            }),
            _ => None,
        };
        if tracked {
            points.push((i, start[i], mid, end));
        }
        start[i] = end;
    }
    points
}

/// The pattern's velocities at phase `p`'s knots (start, mid-phase when there is a mid knot, end) for
/// `pattern_rates`; refused, naming the field, when the pattern has none.
fn knot_rates(inp: &TargetInputs, p: usize) -> Result<Vec<DVector<f64>>, GaitProblemError> {
    let (pattern, to) = (inp.pattern, inp.to);
    let ph = &pattern.phases[p];
    let need = |v: Option<&Vec<f64>>, field: String| {
        v.map(|v| to.v(v)).ok_or_else(|| {
            invalid(
                inp.file,
                field,
                "absent".into(),
                "is needed by pattern_rates (extract the pattern again, or set pattern_rates = false in [problem])",
            )
        })
    };
    let mut knots = vec![if p == 0 {
        to.v(&pattern.initial.v)
    } else {
        need(
            pattern.phases[p - 1].target.v.as_ref(),
            format!("phases[{}].target.v", p - 1),
        )?
    }];
    if let (Some(mt), Some(_)) = (&ph.mid, &inp.knots.mid[p]) {
        knots.push(need(mt.v.as_ref(), format!("phases[{p}].mid.v"))?);
    }
    knots.push(need(ph.target.v.as_ref(), format!("phases[{p}].target.v"))?);
    Ok(knots)
}
