//! `gait robustness`: the steady-walking sweep (each disturbance axis of [`Disturbance`] alone, walked for
//! many cycles) and, per direction and phase, the largest push survived, found by bisection. Cases are
//! independent walks: run in parallel (rayon) or serially, the report is the same bytes (no timings in it).

use crate::config::ValidationConfig;
use crate::error::ValidateError;
use crate::plan::Plan;
use crate::replay::Control;
use crate::walk::{Disturbance, FloorStep, Push, PushPhase, WalkReport, walk_with};
use gait_mjcf::MujocoConfig;
use gait_optimizer::gait::foot::Side;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// The sweep's settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SweepSettings {
    /// Cycles of each sweep case.
    pub cycles: usize,
    /// Cycles of each push walk (the push in cycle `push_cycle`).
    pub push_cycles: usize,
    /// The cycle pushed (1-based).
    pub push_cycle: usize,
    /// Upper end of the bisection (N·s).
    pub push_max_ns: f64,
    /// Bisection steps (the bracket shrinks to `push_max_ns / 2^steps`).
    pub bisection_steps: usize,
    /// Seed of the torque-noise case.
    pub seed: u64,
    /// The phases of the push bisection (empty: all four): a reduced run on a slow machine.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub phases: Vec<PushPhase>,
    /// Only the push bisection, no sweep case.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub pushes_only: bool,
}

impl Default for SweepSettings {
    fn default() -> Self {
        SweepSettings {
            cycles: 10,
            push_cycles: 4,
            push_cycle: 2,
            push_max_ns: 40.0,
            bisection_steps: 6,
            seed: 1,
            phases: Vec::new(),
            pushes_only: false,
        }
    }
}

/// The push directions of the bisection: name and angle in the walking frame (degrees).
pub const DIRECTIONS: [(&str, f64); 4] = [
    ("forward", 0.0),
    ("backward", 180.0),
    ("left", 90.0),
    ("right", -90.0),
];

/// The sweep's cases: each axis of the targets alone (a name and its disturbance). The floor step is
/// under the right foot where it lands in cycle 2 (±1 and ±2 cm); the tilt is a cross slope; the masses
/// ×0.9/1.1 and ×0.7/1.3 (the 30 % mass error).
pub fn sweep_cases(seed: u64, cycles: usize) -> Vec<(String, Disturbance)> {
    let d = Disturbance::default;
    let mut out = vec![("nominal".to_string(), d())];
    for x in [0.005, -0.005] {
        out.push((
            format!("floor {:+.0} mm", x * 1e3),
            Disturbance {
                floor_offset_m: x,
                ..d()
            },
        ));
    }
    for h in [0.01, -0.01, 0.02, -0.02] {
        out.push((
            format!("step {:+.0} cm, right foot", h * 1e2),
            Disturbance {
                step: Some(FloorStep {
                    foot: Side::Right,
                    cycle: cycles.clamp(1, 2),
                    height_m: h,
                }),
                ..d()
            },
        ));
    }
    for t in [2.0, -2.0] {
        out.push((format!("tilt {t:+.0}°"), Disturbance { tilt_deg: t, ..d() }));
    }
    out.push((
        "friction 0.5".into(),
        Disturbance {
            friction: Some(0.5),
            ..d()
        },
    ));
    for tc in [0.004, 0.01, 0.02] {
        out.push((
            format!("time constant {:.0} ms", tc * 1e3),
            Disturbance {
                time_constant: Some(tc),
                ..d()
            },
        ));
    }
    for s in [0.9, 1.1, 0.7, 1.3] {
        out.push((
            format!("mass × {s}"),
            Disturbance {
                mass_scale: s,
                ..d()
            },
        ));
    }
    out.push((
        "torque noise 5 %".into(),
        Disturbance {
            torque_noise: 0.05,
            seed,
            ..d()
        },
    ));
    out.push((
        "delay 1 step".into(),
        Disturbance {
            delay_steps: 1,
            ..d()
        },
    ));
    out
}

/// One sweep case's outcome.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CaseResult {
    /// The case.
    pub name: String,
    /// Walked every cycle without a fall.
    pub survived: bool,
    /// Cycles completed.
    pub completed_cycles: usize,
    /// When it fell (s).
    pub fall_time: Option<f64>,
    /// Largest per-cycle CoM RMS drift (cm).
    pub worst_com_rms_cm: f64,
    /// Largest landing error of any cycle (cm).
    pub landing_max_cm: Option<f64>,
    /// Largest stance slip of any cycle (cm).
    pub stance_slip_cm: f64,
    /// The disturbance.
    pub disturbance: Disturbance,
    /// Where the walk first left its plan (the walk's [`Departure`](crate::walk::Departure)).
    #[serde(default)]
    pub departure: Option<crate::walk::Departure>,
}

impl CaseResult {
    fn of(name: &str, d: &Disturbance, w: &WalkReport) -> CaseResult {
        CaseResult {
            name: name.into(),
            survived: !w.fell,
            completed_cycles: w.completed_cycles,
            fall_time: w.fall_time,
            worst_com_rms_cm: w.worst_com_rms_cm,
            landing_max_cm: w
                .per_cycle
                .iter()
                .filter_map(|c| c.landing_max_cm)
                .reduce(f64::max),
            stance_slip_cm: w
                .per_cycle
                .iter()
                .map(|c| c.stance_slip_cm)
                .fold(0.0, f64::max),
            disturbance: d.clone(),
            departure: w.departure.clone(),
        }
    }
}

/// The bisection of one direction and phase.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PushThreshold {
    /// The phase.
    pub phase: PushPhase,
    /// The direction's name.
    pub direction: String,
    /// Its angle (degrees, walking frame).
    pub direction_deg: f64,
    /// The largest push survived (N·s).
    pub survived_ns: f64,
    /// The smallest push that fell (N·s); none if `push_max_ns` was survived.
    pub fell_ns: Option<f64>,
    /// Every push tried, in order: size (N·s) and whether it was survived.
    pub tries: Vec<(f64, bool)>,
}

impl PushThreshold {
    /// The threshold as people read it (N·s, one decimal): `≥x` when the bisection's top push was survived,
    /// `<x` when no push tried was survived (the smallest that fell), else the largest survived. `sep` goes
    /// between the sign and the figure.
    pub fn label(&self, sep: &str) -> String {
        match self.fell_ns {
            None => format!("≥{sep}{:.1}", self.survived_ns),
            Some(fell) if !self.tries.iter().any(|&(_, ok)| ok) => format!("<{sep}{fell:.1}"),
            Some(_) => format!("{:.1}", self.survived_ns),
        }
    }
}

/// `robustness.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RobustnessReport {
    /// The settings.
    pub settings: SweepSettings,
    /// Walks run.
    pub cases_run: usize,
    /// The sweep.
    pub sweep: Vec<CaseResult>,
    /// The push thresholds, by phase then direction.
    pub pushes: Vec<PushThreshold>,
    /// The MPC that walked every case (`gait robustness --mpc`; `None`: the plan's gains alone, or a file
    /// written before the field existed).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mpc: Option<crate::mpc::MpcSettings>,
}

/// Makes each walk's control law (a stateful law, as the MPC, is made afresh for every walk).
pub type ControlFactory<'a> = dyn Fn() -> Result<Control, ValidateError> + Sync + 'a;

fn push_walk(
    control: &ControlFactory<'_>,
    plan: &Plan,
    vcfg: &ValidationConfig,
    mcfg: &MujocoConfig,
    s: &SweepSettings,
    phase: PushPhase,
    deg: f64,
    size: f64,
) -> Result<bool, ValidateError> {
    let d = Disturbance {
        push: vec![Push {
            impulse_ns: size,
            direction_deg: deg,
            time: None,
            phase: Some(phase),
            cycle: s.push_cycle,
        }],
        ..Disturbance::default()
    };
    let m = d.check("robustness", mcfg)?;
    Ok(!walk_with(plan, s.push_cycles, vcfg, &m, &d, &control()?)?
        .report
        .fell)
}

fn bisect(
    control: &ControlFactory<'_>,
    plan: &Plan,
    vcfg: &ValidationConfig,
    mcfg: &MujocoConfig,
    s: &SweepSettings,
    phase: PushPhase,
    (name, deg): (&str, f64),
) -> Result<PushThreshold, ValidateError> {
    let mut tries = Vec::new();
    let (mut lo, mut hi) = (0.0, s.push_max_ns);
    let top = push_walk(control, plan, vcfg, mcfg, s, phase, deg, hi)?;
    tries.push((hi, top));
    let fell_ns = if top {
        lo = hi;
        None
    } else {
        for _ in 0..s.bisection_steps {
            let mid = 0.5 * (lo + hi);
            let ok = push_walk(control, plan, vcfg, mcfg, s, phase, deg, mid)?;
            tries.push((mid, ok));
            if ok {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        Some(hi)
    };
    Ok(PushThreshold {
        phase,
        direction: name.into(),
        direction_deg: deg,
        survived_ns: lo,
        fell_ns,
        tries,
    })
}

/// Runs the sweep and the push bisections of `plan`; `parallel` spreads the cases over rayon's threads.
pub fn robustness(
    plan: &Plan,
    vcfg: &ValidationConfig,
    mcfg: &MujocoConfig,
    s: &SweepSettings,
    parallel: bool,
) -> Result<RobustnessReport, ValidateError> {
    robustness_with(plan, vcfg, mcfg, s, parallel, &|| Ok(Control::ClosedLoop))
}

/// [`robustness`] with each walk's control law made by `control` (`gait robustness --mpc`).
pub fn robustness_with(
    plan: &Plan,
    vcfg: &ValidationConfig,
    mcfg: &MujocoConfig,
    s: &SweepSettings,
    parallel: bool,
    control: &ControlFactory<'_>,
) -> Result<RobustnessReport, ValidateError> {
    let mut cases = sweep_cases(s.seed, s.cycles);
    if s.pushes_only {
        cases.clear();
    }
    let run_case = |(name, d): &(String, Disturbance)| -> Result<CaseResult, ValidateError> {
        let m = d.check(name, mcfg)?;
        let w = walk_with(plan, s.cycles, vcfg, &m, d, &control()?)?;
        Ok(CaseResult::of(name, d, &w.report))
    };
    let jobs: Vec<(PushPhase, (&str, f64))> = PushPhase::ALL
        .iter()
        .filter(|p| s.phases.is_empty() || s.phases.contains(p))
        .flat_map(|&p| DIRECTIONS.iter().map(move |&d| (p, d)))
        .collect();
    let run_push = |&(p, d): &(PushPhase, (&str, f64))| bisect(control, plan, vcfg, mcfg, s, p, d);
    let (sweep, pushes): (Vec<CaseResult>, Vec<PushThreshold>) = if parallel {
        let (a, b) = rayon::join(
            || {
                cases
                    .par_iter()
                    .map(&run_case)
                    .collect::<Result<Vec<_>, _>>()
            },
            || {
                jobs.par_iter()
                    .map(&run_push)
                    .collect::<Result<Vec<_>, _>>()
            },
        );
        (a?, b?)
    } else {
        (
            cases.iter().map(&run_case).collect::<Result<Vec<_>, _>>()?,
            jobs.iter().map(&run_push).collect::<Result<Vec<_>, _>>()?,
        )
    };
    let cases_run = sweep.len() + pushes.iter().map(|p| p.tries.len()).sum::<usize>();
    Ok(RobustnessReport {
        settings: s.clone(),
        cases_run,
        sweep,
        pushes,
        mpc: None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn threshold(survived_ns: f64, fell_ns: Option<f64>, tries: &[(f64, bool)]) -> PushThreshold {
        PushThreshold {
            phase: PushPhase::MidStanceR,
            direction: "left".into(),
            direction_deg: 90.0,
            survived_ns,
            fell_ns,
            tries: tries.to_vec(),
        }
    }

    #[test]
    fn a_threshold_reads_as_a_bound_when_the_bisection_found_no_edge() {
        // The top push survived: a lower bound.
        assert_eq!(threshold(40.0, None, &[(40.0, true)]).label(""), "≥40.0");
        // An edge between a survived and a fallen push: the survived one.
        let t = threshold(
            20.0,
            Some(30.0),
            &[(40.0, false), (20.0, true), (30.0, false)],
        );
        assert_eq!(t.label(" "), "20.0");
        // Nothing survived (one bisection step): an upper bound, not "0.0".
        let t = threshold(0.0, Some(20.0), &[(40.0, false), (20.0, false)]);
        assert_eq!(t.label(""), "<20.0");
        assert_eq!(t.label(" "), "< 20.0");
    }
}
