//! The report's human kinetics references: OLI's measured vertical GRF (force plate 1, right foot;
//! `models/reference/oli_grf.csv`, the same table and RMSE as `gait fit`'s loss) and published adult
//! inverse-dynamics peak joint moments (`models/reference/moment_norms.toml`), each set beside the plans'.
//!
//! Sign convention of the plans: a joint torque is the generalized force on its OpenSim coordinate, the net
//! internal moment of inverse dynamics, positive in the coordinate's positive direction. So positive
//! `hip_flexion` torque is a hip flexor moment, positive `hip_adduction` an adductor moment, positive
//! `knee_angle` an extensor moment (the coordinate is negative in flexion) and positive `ankle_angle` a
//! dorsiflexor moment. The norms are internal (muscle) moments; [`Moment::sign`] maps each to the plan's sign.

use super::{Table, mean_sd_fmt, opt_fmt};
use anyhow::{Result, anyhow, bail};
use gait_optimizer::analysis::{MeanSd, SubjectCycles, mean_sd};
use gait_optimizer::fit::{OLI_GRF, grf_rmse, parse_grf_table};
use gait_optimizer::gait::problem::MomentCap;
use serde::Deserialize;

/// The norms file, embedded (`models/reference/moment_norms.toml`).
pub const MOMENT_NORMS: &str = include_str!("../../models/reference/moment_norms.toml");
/// Its path, for messages.
pub const MOMENT_NORMS_FILE: &str = "models/reference/moment_norms.toml";
/// OLI's GRF table's path, for messages.
pub const OLI_GRF_FILE: &str = "models/reference/oli_grf.csv";

/// The issue's target for the mean right-foot vertical GRF curve's peak (BW).
pub const GRF_PEAK_TARGET_BW: f64 = 1.3;
/// The issue's target for the RMSE of the mean right-foot vertical GRF against OLI's plate (BW).
pub const GRF_RMSE_TARGET_BW: f64 = 0.15;
/// A plan's peak is "within" a norm given as mean ± SD when it lies within mean ± this many SD.
pub const NORM_SD_BAND: f64 = 2.0;

/// The joints a norm can name (coordinate names without side).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum NormJoint {
    /// `hip_flexion`.
    HipFlexion,
    /// `hip_adduction`.
    HipAdduction,
    /// `knee_angle`.
    Knee,
    /// `ankle_angle`.
    Ankle,
}

impl NormJoint {
    /// Every joint, in the table's order.
    pub const ALL: [NormJoint; 4] = [
        NormJoint::HipFlexion,
        NormJoint::HipAdduction,
        NormJoint::Knee,
        NormJoint::Ankle,
    ];

    /// The coordinate name without side.
    pub fn coordinate(self) -> &'static str {
        match self {
            NormJoint::HipFlexion => "hip_flexion",
            NormJoint::HipAdduction => "hip_adduction",
            NormJoint::Knee => "knee_angle",
            NormJoint::Ankle => "ankle_angle",
        }
    }

    fn parse(s: &str) -> Option<NormJoint> {
        NormJoint::ALL.into_iter().find(|j| j.coordinate() == s)
    }
}

/// The direction of an internal joint moment, per joint.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Moment {
    /// Hip flexor.
    HipFlexor,
    /// Hip extensor.
    HipExtensor,
    /// Hip abductor.
    HipAbductor,
    /// Hip adductor.
    HipAdductor,
    /// Knee extensor.
    KneeExtensor,
    /// Knee flexor.
    KneeFlexor,
    /// Ankle plantarflexor.
    Plantarflexor,
    /// Ankle dorsiflexor.
    Dorsiflexor,
}

impl Moment {
    /// The moment named `s` at `joint`, if the joint has it.
    fn parse(joint: NormJoint, s: &str) -> Option<Moment> {
        use Moment::*;
        use NormJoint::*;
        match (joint, s) {
            (HipFlexion, "flexor") => Some(HipFlexor),
            (HipFlexion, "extensor") => Some(HipExtensor),
            (HipAdduction, "abductor") => Some(HipAbductor),
            (HipAdduction, "adductor") => Some(HipAdductor),
            (Knee, "extensor") => Some(KneeExtensor),
            (Knee, "flexor") => Some(KneeFlexor),
            (Ankle, "plantarflexor") => Some(Plantarflexor),
            (Ankle, "dorsiflexor") => Some(Dorsiflexor),
            _ => None,
        }
    }

    /// The name.
    pub fn label(self) -> &'static str {
        match self {
            Moment::HipFlexor | Moment::KneeFlexor => "flexor",
            Moment::HipExtensor | Moment::KneeExtensor => "extensor",
            Moment::HipAbductor => "abductor",
            Moment::HipAdductor => "adductor",
            Moment::Plantarflexor => "plantarflexor",
            Moment::Dorsiflexor => "dorsiflexor",
        }
    }

    /// The sign of this moment in the plan's torque of the joint (module docs): hip flexor, hip adductor, knee
    /// extensor and ankle dorsiflexor are positive.
    pub fn sign(self) -> f64 {
        match self {
            Moment::HipFlexor
            | Moment::HipAdductor
            | Moment::KneeExtensor
            | Moment::Dorsiflexor => 1.0,
            Moment::HipExtensor
            | Moment::HipAbductor
            | Moment::KneeFlexor
            | Moment::Plantarflexor => -1.0,
        }
    }
}

/// A published source of norms.
#[derive(Debug, Clone, PartialEq)]
pub struct NormSource {
    /// Key in the file.
    pub id: String,
    /// Authors.
    pub author: String,
    /// Year.
    pub year: u32,
    /// Title.
    pub title: String,
    /// Journal (or publisher).
    pub journal: String,
    /// The group's walking speed (m/s).
    pub speed_mps: f64,
    /// Who walked (number, age).
    pub population: String,
    /// Licence or access of the figures.
    pub licence: String,
}

/// The norm's value: mean ± SD or a range (N·m/kg, magnitude of the named moment).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum NormValue {
    /// Mean ± SD of the group.
    MeanSd {
        /// Mean.
        mean: f64,
        /// SD.
        sd: f64,
    },
    /// A range.
    Range {
        /// Low end.
        min: f64,
        /// High end.
        max: f64,
    },
}

impl NormValue {
    /// The interval a plan's peak must lie in to be "within": mean ± [`NORM_SD_BAND`] SD, or the range.
    pub fn interval(&self) -> (f64, f64) {
        match *self {
            NormValue::MeanSd { mean, sd } => (mean - NORM_SD_BAND * sd, mean + NORM_SD_BAND * sd),
            NormValue::Range { min, max } => (min, max),
        }
    }

    /// The value as printed.
    pub fn label(&self) -> String {
        match *self {
            NormValue::MeanSd { mean, sd } => format!("{mean:.2} ± {sd:.2}"),
            NormValue::Range { min, max } => format!("{min:.2}–{max:.2}"),
        }
    }
}

/// One published peak moment.
#[derive(Debug, Clone, PartialEq)]
pub struct MomentNorm {
    /// The joint.
    pub joint: NormJoint,
    /// The moment's direction.
    pub moment: Moment,
    /// The gait phase of the peak (words).
    pub phase: String,
    /// Where the plan's peak is searched: percent of the side's cycle, from its heel strike, inclusive.
    pub window_percent: (f64, f64),
    /// The published value, with its source's key and the table or figure it is in; `None` where no figure was
    /// found in a source read (the file's `note` says so).
    pub value: Option<SourcedValue>,
    /// Where the source's peak lies, percent of the cycle (optional; inside the window when given).
    pub peak_percent: Option<f64>,
    /// Why there is no value, or a remark on it.
    pub note: Option<String>,
}

/// A published value and where it is.
#[derive(Debug, Clone, PartialEq)]
pub struct SourcedValue {
    /// The value.
    pub value: NormValue,
    /// The source's key.
    pub source: String,
    /// Table or figure of the source.
    pub location: String,
}

/// The norms file.
#[derive(Debug, Clone, PartialEq)]
pub struct MomentNorms {
    /// The sources, in file order.
    pub sources: Vec<NormSource>,
    /// The norms, in file order.
    pub norms: Vec<MomentNorm>,
}

impl MomentNorms {
    /// The source of a norm's value (present: checked when parsed).
    pub fn source_of(&self, n: &MomentNorm) -> Option<&NormSource> {
        let v = n.value.as_ref()?;
        self.sources.iter().find(|s| s.id == v.source)
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawFile {
    #[serde(default)]
    sources: std::collections::BTreeMap<String, RawSource>,
    #[serde(default)]
    norms: Vec<RawNorm>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSource {
    author: Option<String>,
    year: Option<u32>,
    title: Option<String>,
    journal: Option<String>,
    speed_mps: Option<f64>,
    population: Option<String>,
    licence: Option<String>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawNorm {
    joint: Option<String>,
    moment: Option<String>,
    phase: Option<String>,
    window_percent: Option<Vec<f64>>,
    mean: Option<f64>,
    sd: Option<f64>,
    min: Option<f64>,
    max: Option<f64>,
    source: Option<String>,
    location: Option<String>,
    note: Option<String>,
    peak_percent: Option<f64>,
}

/// Parses a norms file (`file` names it in errors, with the field: `norms[2].sd: …`).
pub fn parse_norms(text: &str, file: &str) -> Result<MomentNorms> {
    let raw: RawFile = toml::from_str(text).map_err(|e| anyhow!("{file}: {e}"))?;
    let text_field = |v: &Option<String>, field: &str| -> Result<String> {
        match v.as_deref().map(str::trim) {
            Some(s) if !s.is_empty() => Ok(s.to_string()),
            Some(_) => bail!("{file}: {field}: empty"),
            None => bail!("{file}: {field}: missing"),
        }
    };
    let positive = |v: Option<f64>, field: &str| -> Result<f64> {
        match v {
            Some(x) if x.is_finite() && x > 0.0 => Ok(x),
            Some(x) => bail!("{file}: {field}: {x} is not a finite number > 0"),
            None => bail!("{file}: {field}: missing"),
        }
    };
    let mut sources = Vec::new();
    for (id, s) in &raw.sources {
        let f = |name: &str| format!("sources.{id}.{name}");
        sources.push(NormSource {
            id: id.clone(),
            author: text_field(&s.author, &f("author"))?,
            year: match s.year {
                Some(y) if (1900..=2100).contains(&y) => y,
                Some(y) => bail!("{file}: {}: {y} is not a year", f("year")),
                None => bail!("{file}: {}: missing", f("year")),
            },
            title: text_field(&s.title, &f("title"))?,
            journal: text_field(&s.journal, &f("journal"))?,
            speed_mps: positive(s.speed_mps, &f("speed_mps"))?,
            population: text_field(&s.population, &f("population"))?,
            licence: text_field(&s.licence, &f("licence"))?,
        });
    }
    let mut norms = Vec::new();
    for (i, n) in raw.norms.iter().enumerate() {
        let f = |name: &str| format!("norms[{i}].{name}");
        let joint_name = text_field(&n.joint, &f("joint"))?;
        let joint = NormJoint::parse(&joint_name).ok_or_else(|| {
            anyhow!(
                "{file}: {}: {joint_name:?} is not one of {}",
                f("joint"),
                NormJoint::ALL.map(|j| j.coordinate()).join(", ")
            )
        })?;
        let moment_name = text_field(&n.moment, &f("moment"))?;
        let moment = Moment::parse(joint, &moment_name).ok_or_else(|| {
            anyhow!(
                "{file}: {}: {moment_name:?} is not a moment of {}",
                f("moment"),
                joint.coordinate()
            )
        })?;
        let window = match n.window_percent.as_deref() {
            Some(&[lo, hi])
                if lo.is_finite() && hi.is_finite() && 0.0 <= lo && lo < hi && hi <= 100.0 =>
            {
                (lo, hi)
            }
            Some(w) => bail!(
                "{file}: {}: {w:?} is not [low, high] with 0 <= low < high <= 100",
                f("window_percent")
            ),
            None => bail!("{file}: {}: missing", f("window_percent")),
        };
        let value = match (n.mean, n.sd, n.min, n.max) {
            (None, None, None, None) => None,
            (Some(_), Some(_), None, None) => Some(NormValue::MeanSd {
                mean: positive(n.mean, &f("mean"))?,
                sd: positive(n.sd, &f("sd"))?,
            }),
            (None, None, Some(_), Some(_)) => {
                let (min, max) = (positive(n.min, &f("min"))?, positive(n.max, &f("max"))?);
                if min >= max {
                    bail!("{file}: {}: {min} is not below max {max}", f("min"));
                }
                Some(NormValue::Range { min, max })
            }
            _ => bail!(
                "{file}: {}: give either mean and sd or min and max (N·m/kg), not both, not one alone",
                f("mean")
            ),
        };
        let value = match value {
            Some(value) => {
                let source = text_field(&n.source, &f("source"))?;
                if !sources.iter().any(|s| s.id == source) {
                    bail!(
                        "{file}: {}: {source:?} is not a key of [sources]",
                        f("source")
                    );
                }
                Some(SourcedValue {
                    value,
                    source,
                    location: text_field(&n.location, &f("location"))?,
                })
            }
            None => {
                if n.source.is_some() || n.location.is_some() {
                    bail!(
                        "{file}: {}: a source without a value (mean and sd, or min and max)",
                        f("source")
                    );
                }
                if n.note.is_none() {
                    bail!(
                        "{file}: {}: missing: an entry without a value says why in its note",
                        f("note")
                    );
                }
                None
            }
        };
        let peak_percent = match n.peak_percent {
            None => None,
            Some(_) if value.is_none() => bail!(
                "{file}: {}: a peak without a value (mean and sd, or min and max)",
                f("peak_percent")
            ),
            Some(p) if p.is_finite() && p >= window.0 && p <= window.1 => Some(p),
            Some(p) => bail!(
                "{file}: {}: {p} % is outside the window [{}, {}]: the plan's peak would be sought where the \
                 source's is not",
                f("peak_percent"),
                window.0,
                window.1
            ),
        };
        norms.push(MomentNorm {
            joint,
            moment,
            phase: text_field(&n.phase, &f("phase"))?,
            window_percent: window,
            peak_percent,
            value,
            note: match &n.note {
                Some(_) => Some(text_field(&n.note, &f("note"))?),
                None => None,
            },
        });
    }
    Ok(MomentNorms { sources, norms })
}

/// The embedded norms ([`MOMENT_NORMS`]).
pub fn embedded_norms() -> Result<MomentNorms> {
    parse_norms(MOMENT_NORMS, MOMENT_NORMS_FILE)
}

/// OLI's plate-1 points `(percent, BW)` ([`OLI_GRF`]).
pub fn oli_grf() -> Result<Vec<(usize, f64)>> {
    parse_grf_table(OLI_GRF, OLI_GRF_FILE).map_err(|e| anyhow!("{e}"))
}

/// The largest value of `sign × curve` over the points of a 101-point (0 … 100 %) curve within the window.
pub fn peak_in_window(curve: &[f64], sign: f64, window: (f64, f64)) -> Option<f64> {
    let n = curve.len();
    if n < 2 {
        return None;
    }
    (0..n)
        .filter(|&k| {
            let p = k as f64 * 100.0 / (n - 1) as f64;
            p >= window.0 - 1e-9 && p <= window.1 + 1e-9
        })
        .map(|k| sign * curve[k])
        .filter(|v| v.is_finite())
        .reduce(f64::max)
}

/// The double hump of a vertical GRF curve over the percents of OLI's table: the first peak (the largest value
/// in the first half of the covered percents), the second (the largest in the second half) and the valley
/// between them (the least value between the two peaks), each `(percent, BW)`.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct DoubleHump {
    /// The first peak.
    pub first: (usize, f64),
    /// The valley.
    pub valley: (usize, f64),
    /// The second peak.
    pub second: (usize, f64),
}

/// [`DoubleHump`] of `value(percent)` over `percents` (sorted, at least three).
pub fn double_hump(percents: &[usize], value: impl Fn(usize) -> Option<f64>) -> Option<DoubleHump> {
    if percents.len() < 3 {
        return None;
    }
    let pts: Vec<(usize, f64)> = percents
        .iter()
        .map(|p| value(*p).map(|v| (*p, v)))
        .collect::<Option<Vec<_>>>()?;
    let mid = (pts.first()?.0 + pts.last()?.0) / 2;
    let best = |it: &mut dyn Iterator<Item = &(usize, f64)>, max: bool| -> Option<(usize, f64)> {
        it.fold(None, |acc: Option<(usize, f64)>, &(p, v)| match acc {
            Some((_, a)) if (max && a >= v) || (!max && a <= v) => acc,
            _ => Some((p, v)),
        })
    };
    let first = best(&mut pts.iter().filter(|(p, _)| *p <= mid), true)?;
    let second = best(&mut pts.iter().filter(|(p, _)| *p > mid), true)?;
    let valley = best(
        &mut pts.iter().filter(|(p, _)| *p >= first.0 && *p <= second.0),
        false,
    )?;
    Some(DoubleHump {
        first,
        valley,
        second,
    })
}

/// One subject's right-foot GRF against OLI: name, RMSE (BW), double hump.
pub type SubjectGrf = (String, Option<f64>, Option<DoubleHump>);

/// The right foot's vertical GRF of the plans against OLI's plate 1.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct GrfAgainstOli {
    /// Per subject: (name, RMSE (BW) over the table's percents, double hump).
    pub subjects: Vec<SubjectGrf>,
    /// The RMSE of the mean curve (the fit's loss term and the issue's target).
    pub mean_curve_rmse: Option<f64>,
    /// The mean curve's double hump.
    pub mean_curve_hump: Option<DoubleHump>,
    /// The mean curve's peak over the whole cycle (BW).
    pub mean_curve_peak: Option<f64>,
    /// OLI's double hump.
    pub oli_hump: Option<DoubleHump>,
    /// The table's covered percents (first, last).
    pub covered: (usize, usize),
}

/// Compares each subject's and the mean right-foot curve with OLI's `table`.
pub fn grf_against_oli(
    cycles: &[SubjectCycles],
    mean_right: &[f64],
    table: &[(usize, f64)],
) -> GrfAgainstOli {
    let percents: Vec<usize> = table.iter().map(|(p, _)| *p).collect();
    let hump_of = |c: &[f64]| double_hump(&percents, |p| c.get(p).copied());
    GrfAgainstOli {
        subjects: cycles
            .iter()
            .map(|c| {
                let r = &c.vertical_grf_bw[0];
                (c.subject.clone(), grf_rmse(r, table), hump_of(r))
            })
            .collect(),
        mean_curve_rmse: grf_rmse(mean_right, table),
        mean_curve_hump: hump_of(mean_right),
        mean_curve_peak: mean_right
            .iter()
            .copied()
            .filter(|v| v.is_finite())
            .reduce(f64::max),
        oli_hump: double_hump(&percents, |p| {
            table.iter().find(|(q, _)| *q == p).map(|(_, v)| *v)
        }),
        covered: (
            percents.first().copied().unwrap_or(0),
            percents.last().copied().unwrap_or(0),
        ),
    }
}

/// A row of the moment-norms table: one norm on one side.
#[derive(Debug, Clone, PartialEq)]
pub struct NormRow {
    /// The norm.
    pub norm: MomentNorm,
    /// `r` or `l`.
    pub side: &'static str,
    /// The plans' peak of the named moment in the window (N·m/kg), mean ± SD over the subjects.
    pub plans: Option<MeanSd>,
    /// How many subjects' peaks lie within the norm's interval (`None` without a published value).
    pub subjects_within: Option<usize>,
    /// Whether the plans' mean lies within the norm's interval (`None` without a published value or plans).
    pub within: Option<bool>,
    /// The moment cap that bounds this moment in this window in the plans' problems (`[[moment_caps]]`): the
    /// least and largest cap over the plans that have one (N·m/kg, in the moment's sign) and how many do.
    pub capped: Option<(f64, f64, usize)>,
}

/// The bound a plan's moment caps put on a norm's moment (N·m/kg, in the moment's sign): the tightest cap on the
/// same coordinate, in the moment's direction (`max` for a positive moment, `min` for a negative one), whose
/// window overlaps the norm's. `None` when no cap does.
pub fn cap_on(norm: &MomentNorm, caps: &[MomentCap]) -> Option<f64> {
    let (a, b) = norm.window_percent;
    caps.iter()
        .filter(|c| c.joint == norm.joint.coordinate())
        .filter(|c| c.window_percent[0] <= b && c.window_percent[1] >= a)
        .filter_map(|c| {
            if norm.moment.sign() > 0.0 {
                c.max
            } else {
                c.min.map(|v| -v)
            }
        })
        .reduce(f64::min)
}

/// The table rows: every norm, right then left side, against each subject's torque curve of that side, each
/// marked with the moment caps of the plans' problems (`caps[i]`: subject `i`'s, in the order of `cycles`;
/// empty: no caps).
pub fn norm_rows(
    norms: &MomentNorms,
    cycles: &[SubjectCycles],
    caps: &[&[MomentCap]],
) -> Vec<NormRow> {
    let mut rows = Vec::new();
    for side in ["r", "l"] {
        for n in &norms.norms {
            let name = format!("{}_{side}", n.joint.coordinate());
            let peaks: Vec<f64> = cycles
                .iter()
                .filter_map(|c| c.torques_per_kg.get(&name))
                .filter_map(|curve| peak_in_window(curve, n.moment.sign(), n.window_percent))
                .collect();
            let plans = mean_sd(&peaks).ok();
            let interval = n.value.as_ref().map(|v| v.value.interval());
            rows.push(NormRow {
                norm: n.clone(),
                side,
                subjects_within: interval
                    .map(|(lo, hi)| peaks.iter().filter(|p| **p >= lo && **p <= hi).count()),
                within: interval
                    .zip(plans.as_ref())
                    .map(|((lo, hi), m)| m.mean >= lo && m.mean <= hi),
                plans,
                capped: {
                    let v: Vec<f64> = caps.iter().filter_map(|c| cap_on(n, c)).collect();
                    let largest = v.iter().copied().reduce(f64::max);
                    v.iter()
                        .copied()
                        .reduce(f64::min)
                        .zip(largest)
                        .map(|(lo, hi)| (lo, hi, v.len()))
                },
            });
        }
    }
    rows
}

impl NormRow {
    /// The row for `report.json`.
    pub fn json(&self) -> serde_json::Value {
        let n = &self.norm;
        let mut v = serde_json::json!({
            "coordinate": format!("{}_{}", n.joint.coordinate(), self.side),
            "moment": n.moment.label(),
            "plan_sign": n.moment.sign(),
            "phase": n.phase,
            "window_percent": [n.window_percent.0, n.window_percent.1],
            "plans_peak": self.plans,
            "norm": n.value.as_ref().map(|v| v.value.label()),
            "norm_interval": n.value.as_ref().map(|v| {
                let (a, b) = v.value.interval();
                [a, b]
            }),
            "source": n.value.as_ref().map(|v| v.source.clone()),
            "location": n.value.as_ref().map(|v| v.location.clone()),
            "source_peak_percent": n.peak_percent,
            "note": n.note,
            "within": self.within,
            "plans_within": self.subjects_within,
        });
        // Written only for a capped row, so that a report without caps keeps its bytes.
        if let (Some((lo, hi, k)), Some(map)) = (self.capped, v.as_object_mut()) {
            map.insert(
                "moment_cap".into(),
                serde_json::json!({ "least": lo, "largest": hi, "plans": k }),
            );
        }
        v
    }

    /// The cap's words for the Verdict cell: `None` for a row no cap bounds.
    pub fn cap_text(&self) -> Option<String> {
        self.capped.map(|(lo, hi, k)| {
            let n = self.plans.as_ref().map_or(k, |m| m.n);
            let at = if (hi - lo).abs() < 5e-3 {
                format!("{lo:.3}")
            } else {
                format!("{lo:.3}–{hi:.3}")
            };
            format!("held by a moment cap at {at} N·m/kg ({k}/{n} plans)")
        })
    }
}

impl super::Report {
    /// The right foot's vertical GRF against OLI's force plate 1: per subject, over the subjects, the mean curve
    /// and OLI; and the issue's two targets.
    pub(super) fn grf_vs_oli(&self) -> (Vec<String>, Vec<Table>) {
        let g = grf_against_oli(
            &self.cycles,
            &self.analysis.vertical_grf_bw[0].mean,
            &self.oli_grf,
        );
        let (p0, p1) = g.covered;
        let hump_cells = |h: &Option<DoubleHump>| -> Vec<String> {
            match h {
                Some(h) => [h.first, h.valley, h.second]
                    .iter()
                    .map(|(p, v)| format!("{v:.2} at {p} %"))
                    .collect(),
                None => vec!["n/a".into(); 3],
            }
        };
        let mut rows = Vec::new();
        for (name, rmse, hump) in &g.subjects {
            let mut row = vec![name.clone(), opt_fmt(*rmse, 3)];
            row.extend(hump_cells(hump));
            rows.push(row);
        }
        let stat = |f: &dyn Fn(&SubjectGrf) -> Option<f64>| {
            let v: Vec<f64> = g.subjects.iter().filter_map(f).collect();
            mean_sd(&v).map_or("n/a".into(), |m| mean_sd_fmt(&m, 2))
        };
        rows.push(vec![
            "mean ± SD of the plans".into(),
            {
                let v: Vec<f64> = g.subjects.iter().filter_map(|s| s.1).collect();
                mean_sd(&v).map_or("n/a".into(), |m| mean_sd_fmt(&m, 3))
            },
            stat(&|s| s.2.map(|h| h.first.1)),
            stat(&|s| s.2.map(|h| h.valley.1)),
            stat(&|s| s.2.map(|h| h.second.1)),
        ]);
        let mut mean_row = vec!["mean curve".to_string(), opt_fmt(g.mean_curve_rmse, 3)];
        mean_row.extend(hump_cells(&g.mean_curve_hump));
        rows.push(mean_row);
        let mut oli_row = vec!["OLI, plate 1".to_string(), "".into()];
        oli_row.extend(hump_cells(&g.oli_hump));
        rows.push(oli_row);
        let verdict = |v: Option<f64>, target: f64| match v {
            Some(x) if x <= target => "met",
            Some(_) => "missed",
            None => "n/a",
        };
        let targets = Table {
            header: ["Target (issue 20, kinetics)", "Plans", "Goal", "Verdict"]
                .map(String::from)
                .to_vec(),
            rows: vec![
                vec![
                    "Peak of the mean right-foot vertical GRF (BW, whole cycle)".into(),
                    opt_fmt(g.mean_curve_peak, 2),
                    format!("≤ {}", GRF_PEAK_TARGET_BW),
                    verdict(g.mean_curve_peak, GRF_PEAK_TARGET_BW).into(),
                ],
                vec![
                    format!(
                        "RMSE of the mean right-foot vertical GRF vs OLI's plate 1 (BW, {p0}–{p1} %)"
                    ),
                    opt_fmt(g.mean_curve_rmse, 3),
                    format!("≤ {}", GRF_RMSE_TARGET_BW),
                    verdict(g.mean_curve_rmse, GRF_RMSE_TARGET_BW).into(),
                ],
            ],
        };
        let paragraphs = vec![format!(
            "Right foot against OLI's force plate 1 (`models/reference/oli_grf.csv`, from `marche_02.c3d` by \
             `tools/oli_plates.py`): the plate carries OLI's right foot alone from its heel strike until the left \
             foot reaches it, {p0}–{p1} % of the right cycle. RMSE over those percents, the definition of `gait \
             fit`'s GRF loss (`gait_optimizer::fit::grf_rmse`): per plan, mean ± SD of the plans, and of the mean \
             curve (the fit's term and the issue's target). The double hump over the same percents: the first \
             peak is the largest value in the first half of the covered percents, the second the largest in the \
             second half, the valley the least between them (so a plan's heel-strike spike at 0 % is its first \
             peak). The issue quotes OLI's 1.07 / 0.76 / 1.11 BW; the 1 %-sampled table gives the values in its \
             row."
        )];
        (
            paragraphs,
            vec![
                Table {
                    header: [
                        "Plan",
                        "RMSE vs OLI (BW)",
                        "First peak (BW)",
                        "Valley (BW)",
                        "Second peak (BW)",
                    ]
                    .map(String::from)
                    .to_vec(),
                    rows,
                },
                targets,
            ],
        )
    }

    /// Each published peak moment against the plans' peak of the same moment in the same window.
    pub(super) fn moment_norms_table(&self) -> (Vec<String>, Table) {
        let norms = &self.moment_norms;
        let marked = norm_rows(norms, &self.cycles, &self.subject_caps());
        let any_capped = marked.iter().any(|r| r.capped.is_some());
        let rows: Vec<Vec<String>> = marked
            .iter()
            .map(|r| {
                let n = &r.norm;
                let (lo, hi) = n.window_percent;
                let source = n.value.as_ref().and_then(|v| {
                    norms.source_of(n).map(|s| {
                        let mut cell = format!(
                            "{} ({}), {}, {}; {} m/s; {}; {}",
                            s.author,
                            s.year,
                            s.journal,
                            v.location,
                            s.speed_mps,
                            s.population,
                            s.licence
                        );
                        if let Some(note) = &n.note {
                            cell.push_str(&format!(" ({note})"));
                        }
                        cell
                    })
                });
                vec![
                    format!("{}_{}", n.joint.coordinate(), r.side),
                    format!(
                        "{} ({}τ)",
                        n.moment.label(),
                        if n.moment.sign() > 0.0 { "+" } else { "−" }
                    ),
                    format!("{} ({lo:.0}–{hi:.0} %)", n.phase),
                    r.plans.as_ref().map_or("n/a".into(), |m| {
                        format!("{} (n = {})", mean_sd_fmt(m, 2), m.n)
                    }),
                    n.value.as_ref().map_or("no published figure".into(), |v| {
                        match n.peak_percent {
                            Some(p) => format!("{} (source's peak at {p:.1} %)", v.value.label()),
                            None => v.value.label(),
                        }
                    }),
                    source.unwrap_or_else(|| n.note.clone().unwrap_or_default()),
                    {
                        let verdict = match (r.within, r.subjects_within, r.plans.as_ref()) {
                            (Some(w), Some(k), Some(m)) => format!(
                                "{} ({k}/{} plans within)",
                                if w { "within" } else { "outside" },
                                m.n
                            ),
                            _ => "no verdict: no published figure".into(),
                        };
                        match r.cap_text() {
                            Some(c) => format!("{verdict}; {c}"),
                            None => verdict,
                        }
                    },
                ]
            })
            .collect();
        let with_value = norms.norms.iter().filter(|n| n.value.is_some()).count();
        let mut paragraphs = vec![format!(
            "Joint moments against published adult inverse-dynamics norms (`models/reference/moment_norms.toml`). \
             The plans' torque is the generalized force on each OpenSim coordinate, the net internal moment, \
             positive in the coordinate's direction: hip flexor = +hip_flexion, knee extensor = +knee_angle (the \
             knee angle is negative in flexion), ankle plantarflexor = −ankle_angle, hip abductor = \
             −hip_adduction. Each row takes, per plan, the largest value of the named moment (the torque times the \
             sign in the Moment column) within the window of the side's cycle (percent from its heel strike; 0 % \
             is the heel strike itself), N·m/kg, then mean ± SD over the plans. \"Within\": the plans' mean lies \
             within the norm's mean ± {} SD, or its range.",
            NORM_SD_BAND
        )];
        if with_value > 0 {
            paragraphs.push(format!(
                "{with_value} of the {} peaks carry a figure; the Source column gives its source, where in it the \
                 figure is and how it was derived, and the others say why they have none. A figure read off a mean \
                 curve is the peak of the group's mean curve in the window, with the SD between subjects at that \
                 point: it is at most the mean of the subjects' own peaks, and where the source pools several \
                 walking speeds (its Source cell says so) it is the curve of a mean over those speeds.",
                norms.norms.len()
            ));
        }
        if any_capped {
            paragraphs.push(
                "A Verdict that says \"held by a moment cap\" is a bound of the plans' own problem (the preset's \
                 `[[moment_caps]]`: a Box-FDDP bound on that torque over a window of each side's cycle, \
                 docs/kinetics.md section 10): the peak there is at most the cap by construction, not an outcome \
                 of the costs."
                    .into(),
            );
        }
        if with_value == 0 {
            paragraphs.push(
                "No row has a published figure yet: none was found in a source that could be read (the file's \
                 header and docs/notes/norms.md say what was searched). The plans' peaks are listed so that a \
                 sourced norm can be set beside them; no verdict is given without one."
                    .into(),
            );
        }
        (
            paragraphs,
            Table {
                header: [
                    "Joint",
                    "Moment (plan sign)",
                    "Phase (window)",
                    "Plans' peak (N·m/kg)",
                    "Norm (N·m/kg)",
                    "Source",
                    "Verdict",
                ]
                .map(String::from)
                .to_vec(),
                rows,
            },
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const GOOD: &str = r#"
[sources.a]
author = "A. Author"
year = 2000
title = "A title"
journal = "A journal"
speed_mps = 1.3
population = "10 adults"
licence = "figures quoted"

[[norms]]
joint = "knee_angle"
moment = "extensor"
phase = "loading response"
window_percent = [0, 20]
mean = 0.8
sd = 0.2
source = "a"
location = "Table 2"

[[norms]]
joint = "ankle_angle"
moment = "plantarflexor"
phase = "push-off"
window_percent = [30, 60]
min = 1.2
max = 1.6
source = "a"
location = "Fig. 3"

[[norms]]
joint = "hip_adduction"
moment = "abductor"
phase = "single support"
window_percent = [10, 50]
note = "no figure found"
"#;

    #[test]
    fn the_embedded_norms_parse_and_every_value_has_a_source() {
        let n = embedded_norms().unwrap();
        // The peaks the issue names: sagittal hip (both), knee extensor, ankle plantarflexor, hip abductor.
        for (joint, moment) in [
            (NormJoint::HipFlexion, Moment::HipExtensor),
            (NormJoint::HipFlexion, Moment::HipFlexor),
            (NormJoint::Knee, Moment::KneeExtensor),
            (NormJoint::Ankle, Moment::Plantarflexor),
            (NormJoint::HipAdduction, Moment::HipAbductor),
        ] {
            assert!(
                n.norms
                    .iter()
                    .any(|x| x.joint == joint && x.moment == moment),
                "{joint:?} {moment:?}"
            );
        }
        for norm in &n.norms {
            match &norm.value {
                Some(v) => {
                    let s = n.source_of(norm).expect("source");
                    assert!(!s.author.is_empty() && !s.title.is_empty() && !s.journal.is_empty());
                    assert!(
                        !s.population.is_empty() && !s.licence.is_empty(),
                        "{}",
                        s.id
                    );
                    assert!(s.speed_mps > 0.5 && s.speed_mps < 2.0, "{}", s.id);
                    assert!(!v.location.is_empty());
                }
                None => assert!(norm.note.as_ref().is_some_and(|t| !t.is_empty())),
            }
        }
    }

    #[test]
    fn every_value_of_the_embedded_file_is_located_derived_and_peaks_in_its_window() {
        let n = embedded_norms().unwrap();
        let valued: Vec<&MomentNorm> = n.norms.iter().filter(|x| x.value.is_some()).collect();
        // The six sagittal peaks carry a figure (2026-12-24); the two hip abductor peaks say why they have none.
        assert_eq!(valued.len(), 6);
        for (joint, moment) in [
            (NormJoint::HipFlexion, Moment::HipExtensor),
            (NormJoint::HipFlexion, Moment::HipFlexor),
            (NormJoint::Knee, Moment::KneeExtensor),
            (NormJoint::Knee, Moment::KneeFlexor),
            (NormJoint::Ankle, Moment::Dorsiflexor),
            (NormJoint::Ankle, Moment::Plantarflexor),
        ] {
            assert!(
                valued
                    .iter()
                    .any(|x| x.joint == joint && x.moment == moment),
                "{joint:?} {moment:?} has no figure"
            );
        }
        for x in valued {
            let v = x.value.as_ref().unwrap();
            let what = format!("{:?} {:?}", x.joint, x.moment);
            // A location a reader can find, a derivation (the note), and where the source's peak is: in the
            // window in which the plan's peak is sought.
            assert!(v.location.len() > 10, "{what}: {}", v.location);
            assert!(
                x.note.as_ref().is_some_and(|t| t.len() > 10),
                "{what}: no derivation note"
            );
            let p = x.peak_percent.expect(&what);
            assert!(
                p >= x.window_percent.0 && p <= x.window_percent.1,
                "{what}: {p}"
            );
            let s = n.source_of(x).unwrap();
            assert!(
                s.licence.contains("CC BY") || s.licence.contains("quoted"),
                "{what}"
            );
            // A magnitude of N·m/kg a walking adult produces, with a spread below it.
            if let NormValue::MeanSd { mean, sd } = v.value {
                assert!(
                    mean > 0.0 && mean < 3.0 && sd < mean,
                    "{what}: {mean} ± {sd}"
                );
            }
        }
    }

    #[test]
    fn a_good_file_parses() {
        let n = parse_norms(GOOD, "x.toml").unwrap();
        assert_eq!(n.norms.len(), 3);
        assert_eq!(n.norms[0].moment, Moment::KneeExtensor);
        assert_eq!(n.norms[0].moment.sign(), 1.0);
        assert_eq!(n.norms[2].moment.sign(), -1.0);
        // The hip's extensor is the knee's opposite in the plan's sign.
        assert_eq!(
            Moment::parse(NormJoint::HipFlexion, "extensor")
                .unwrap()
                .sign(),
            -1.0
        );
        assert_eq!(
            Moment::parse(NormJoint::HipFlexion, "flexor")
                .unwrap()
                .sign(),
            1.0
        );
        assert_eq!(Moment::parse(NormJoint::Ankle, "flexor"), None);
        let interval = |i: usize| n.norms[i].value.as_ref().unwrap().value.interval();
        assert_eq!(interval(0), (0.8 - 0.4, 0.8 + 0.4));
        assert_eq!(n.norms[1].moment.sign(), -1.0);
        assert_eq!(interval(1), (1.2, 1.6));
        assert_eq!(n.source_of(&n.norms[1]).unwrap().year, 2000);
        assert!(n.norms[2].value.is_none() && n.source_of(&n.norms[2]).is_none());
    }

    #[test]
    fn bad_files_name_the_file_and_the_field() {
        let cases = [
            (GOOD.replacen("sd = 0.2\n", "", 1), "norms[0].mean"),
            (
                GOOD.replacen("author = \"A. Author\"\n", "", 1),
                "sources.a.author",
            ),
            (
                GOOD.replacen("speed_mps = 1.3", "speed_mps = -1", 1),
                "sources.a.speed_mps",
            ),
            (
                GOOD.replacen("source = \"a\"", "source = \"b\"", 1),
                "norms[0].source",
            ),
            (
                GOOD.replacen("\"extensor\"", "\"abductor\"", 1),
                "norms[0].moment",
            ),
            (
                GOOD.replacen("\"knee_angle\"", "\"elbow\"", 1),
                "norms[0].joint",
            ),
            (
                GOOD.replacen("[0, 20]", "[20, 0]", 1),
                "norms[0].window_percent",
            ),
            (GOOD.replacen("min = 1.2", "min = 1.7", 1), "norms[1].min"),
            (
                GOOD.replacen("location = \"Fig. 3\"", "location = \"\"", 1),
                "norms[1].location",
            ),
            (
                GOOD.replacen("mean = 0.8", "mean = 0.8\nmin = 0.1", 1),
                "norms[0].mean",
            ),
            (
                GOOD.replacen("year = 2000", "year = 2000\ndoi = 1", 1),
                "doi",
            ),
            (
                GOOD.replacen("note = \"no figure found\"\n", "", 1),
                "norms[2].note",
            ),
            (
                GOOD.replacen(
                    "note = \"no figure found\"",
                    "source = \"a\"\nnote = \"x\"",
                    1,
                ),
                "norms[2].source",
            ),
            (
                GOOD.replacen("sd = 0.2\n", "sd = 0.2\npeak_percent = 30\n", 1),
                "norms[0].peak_percent",
            ),
            (
                GOOD.replacen(
                    "note = \"no figure found\"",
                    "peak_percent = 20\nnote = \"x\"",
                    1,
                ),
                "norms[2].peak_percent",
            ),
        ];
        for (text, field) in cases {
            let e = parse_norms(&text, "models/reference/x.toml")
                .unwrap_err()
                .to_string();
            assert!(
                e.contains("models/reference/x.toml") && e.contains(field),
                "{field}: {e}"
            );
        }
    }

    #[test]
    fn the_rmse_is_the_fits_and_agrees_with_a_hand_computation() {
        // A synthetic curve: OLI's table plus 0.1 BW on the even percents and −0.2 on the odd ones.
        let table = oli_grf().unwrap();
        let mut curve = vec![0.0; 101];
        let mut ss = 0.0;
        for (p, v) in &table {
            let d = if p % 2 == 0 { 0.1 } else { -0.2 };
            curve[*p] = v + d;
            ss += d * d;
        }
        let hand = (ss / table.len() as f64).sqrt();
        let r = grf_rmse(&curve, &table).unwrap();
        assert!((r - hand).abs() < 1e-12, "{r} vs {hand}");
        // 25 even and 25 odd percents in 0 … 49: sqrt((25·0.01 + 25·0.04)/50).
        assert_eq!(table.len(), 50);
        assert!((hand - (0.025_f64).sqrt()).abs() < 1e-12);
    }

    #[test]
    fn olis_double_hump_and_a_plans_peaks() {
        let table = oli_grf().unwrap();
        let percents: Vec<usize> = table.iter().map(|(p, _)| *p).collect();
        let h = double_hump(&percents, |p| {
            table.iter().find(|(q, _)| *q == p).map(|x| x.1)
        })
        .unwrap();
        // OLI's plate: 1.09 BW at 13 %, 0.75 at 26 %, 1.11 at 44 % (oli_grf.csv).
        assert_eq!((h.first.0, h.valley.0, h.second.0), (13, 26, 44));
        assert!((h.first.1 - 1.0912).abs() < 1e-9 && (h.second.1 - 1.1106).abs() < 1e-9);
        assert!((h.valley.1 - 0.7536).abs() < 1e-9);

        // A knee torque with a 2 N·m/kg extensor spike at 0 % and a −0.5 flexor dip at 50 %.
        let mut knee = vec![0.1; 101];
        knee[0] = 2.0;
        knee[50] = -0.5;
        assert_eq!(peak_in_window(&knee, 1.0, (0.0, 20.0)), Some(2.0));
        assert_eq!(peak_in_window(&knee, 1.0, (1.0, 20.0)), Some(0.1));
        assert_eq!(peak_in_window(&knee, -1.0, (40.0, 60.0)), Some(0.5));
        assert_eq!(peak_in_window(&knee, 1.0, (99.5, 99.9)), None);
    }

    /// A synthetic plan whose right knee torque is `knee_r` and right GRF `grf_r`; every other curve zero.
    fn plan(name: &str, knee_r: Vec<f64>, grf_r: Vec<f64>) -> SubjectCycles {
        use gait_optimizer::analysis::gait_cycles::SideEvents;
        use gait_optimizer::analysis::{CycleEvents, Side};
        let side = |side| SideEvents {
            side,
            heel_strike: 0.0,
            toe_off: Some(0.6),
            stance_percent: 60.0,
        };
        let mut torques = std::collections::BTreeMap::new();
        torques.insert("knee_angle_r".to_string(), knee_r);
        torques.insert("knee_angle_l".to_string(), vec![0.0; 101]);
        SubjectCycles {
            subject: name.into(),
            mass: 70.0,
            events: CycleEvents {
                period: 1.0,
                right: side(Side::Right),
                left: side(Side::Left),
                double_support_percent: 20.0,
            },
            angles: Default::default(),
            angle_summaries: Default::default(),
            torques_per_kg: torques,
            vertical_grf_bw: [grf_r, vec![0.0; 101]],
            peak_vertical_grf_bw: [0.0, 0.0],
        }
    }

    #[test]
    fn rows_take_each_plans_peak_in_the_window_with_the_norms_sign() {
        let norms = parse_norms(GOOD, "x.toml").unwrap();
        // Knee extensor peaks 0.6 and 1.4 N·m/kg in 0–20 %: mean 1.0, inside 0.8 ± 2·0.2; the first plan's 0.6
        // is inside too (0.4–1.2), the second's 1.4 is not.
        let mut a = vec![0.0; 101];
        a[5] = 0.6;
        a[50] = 3.0; // outside the window: not counted
        let mut b = vec![0.0; 101];
        b[0] = 1.4;
        let cycles = [plan("a", a, vec![0.0; 101]), plan("b", b, vec![0.0; 101])];
        let rows = norm_rows(&norms, &cycles, &[]);
        assert_eq!(rows.len(), 2 * norms.norms.len());
        let r = &rows[0];
        assert_eq!((r.side, r.norm.joint), ("r", NormJoint::Knee));
        let m = r.plans.as_ref().unwrap();
        assert!((m.mean - 1.0).abs() < 1e-12 && m.n == 2);
        assert_eq!((r.within, r.subjects_within), (Some(true), Some(1)));
        // No hip_adduction torque in these plans and no value: no peak, no verdict.
        let hip = rows
            .iter()
            .find(|r| r.norm.joint == NormJoint::HipAdduction)
            .unwrap();
        assert_eq!(
            (hip.plans.as_ref(), hip.within, hip.subjects_within),
            (None, None, None)
        );
    }

    #[test]
    fn the_verdict_is_within_only_inside_the_interval_in_the_norms_sign() {
        // The knee extensor norm 0.8 ± 0.2 (within: 0.4 … 1.2, inclusive) and the ankle plantarflexor range
        // 1.2 … 1.6, whose plan sign is negative.
        let norms = parse_norms(GOOD, "x.toml").unwrap();
        let knee = |peak: f64| {
            let mut k = vec![0.0; 101];
            k[10] = peak;
            k
        };
        let with_ankle = |mut c: SubjectCycles, ankle_peak: f64| {
            let mut a = vec![0.0; 101];
            a[45] = -ankle_peak; // a plantarflexor moment is a negative ankle_angle torque
            a[5] = 3.0; // a dorsiflexor spike outside the window: not a plantarflexor peak
            c.torques_per_kg.insert("ankle_angle_r".into(), a);
            c
        };
        let case = |knee_peaks: &[f64], ankle_peaks: &[f64]| {
            let cycles: Vec<SubjectCycles> = knee_peaks
                .iter()
                .zip(ankle_peaks)
                .enumerate()
                .map(|(i, (k, a))| with_ankle(plan(&format!("s{i}"), knee(*k), vec![0.0; 101]), *a))
                .collect();
            let rows = norm_rows(&norms, &cycles, &[]);
            let knee_row = rows
                .iter()
                .find(|r| r.side == "r" && r.norm.joint == NormJoint::Knee);
            let ankle_row = rows
                .iter()
                .find(|r| r.side == "r" && r.norm.joint == NormJoint::Ankle);
            let v = |r: Option<&NormRow>| {
                let r = r.unwrap();
                (
                    r.within,
                    r.subjects_within,
                    r.plans.as_ref().map(|m| m.mean),
                )
            };
            (v(knee_row), v(ankle_row))
        };
        // Both plans far above the knee band (2.2, like the physical plans at heel strike): outside, 0 within.
        let (k, a) = case(&[2.1, 2.3], &[1.3, 1.5]);
        assert_eq!((k.0, k.1), (Some(false), Some(0)));
        assert!((k.2.unwrap() - 2.2).abs() < 1e-12);
        // The ankle's peaks are read in the plantarflexor's sign: 1.3 and 1.5, mean 1.4, both in 1.2 … 1.6.
        assert_eq!((a.0, a.1), (Some(true), Some(2)));
        assert!((a.2.unwrap() - 1.4).abs() < 1e-12);
        // Below the band (0.1, 0.3): outside. Near the knee band's edges (0.41, 1.19) and on the ankle range's
        // (1.2, 1.6, inclusive): within, both counted.
        assert_eq!(case(&[0.1, 0.3], &[1.3, 1.3]).0.0, Some(false));
        let edge = case(&[0.41, 1.19], &[1.2, 1.6]);
        assert_eq!((edge.0.0, edge.0.1), (Some(true), Some(2)));
        assert_eq!((edge.1.0, edge.1.1), (Some(true), Some(2)));
        // A mean inside with one plan outside: the verdict is the mean's, the count says one of two.
        let mixed = case(&[0.5, 1.3], &[1.0, 1.7]);
        assert_eq!((mixed.0.0, mixed.0.1), (Some(true), Some(1)));
        assert_eq!((mixed.1.0, mixed.1.1), (Some(true), Some(0)));
    }

    #[test]
    fn the_grf_comparison_uses_the_fits_rmse_per_plan_and_on_the_mean_curve() {
        let table = oli_grf().unwrap();
        // One plan exactly OLI's curve, one 0.2 BW above it: RMSE 0 and 0.2; the mean curve 0.1 above: 0.1.
        let mut exact = vec![0.0; 101];
        for (p, v) in &table {
            exact[*p] = *v;
        }
        let high: Vec<f64> = exact.iter().map(|v| v + 0.2).collect();
        let mean: Vec<f64> = exact.iter().map(|v| v + 0.1).collect();
        let cycles = [
            plan("a", vec![0.0; 101], exact),
            plan("b", vec![0.0; 101], high),
        ];
        let g = grf_against_oli(&cycles, &mean, &table);
        assert!(g.subjects[0].1.unwrap().abs() < 1e-12);
        assert!((g.subjects[1].1.unwrap() - 0.2).abs() < 1e-12);
        assert!((g.mean_curve_rmse.unwrap() - 0.1).abs() < 1e-12);
        assert_eq!(g.subjects[0].2, g.oli_hump);
        assert!((g.mean_curve_peak.unwrap() - (1.1106 + 0.1)).abs() < 1e-9);
        assert_eq!(g.covered, (0, 49));
    }
}
