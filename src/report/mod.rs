//! `gait report`: reads the per-subject outputs of `gait optimize` and `gait validate`, runs the analysis of
//! `gait_optimizer::analysis::gait_cycles` and renders the paper's evidence — the Table I reproduction, gait
//! figures, MuJoCo feasibility, solver figures and the figures — as `report.md`, a self-contained `report.html`,
//! `report.json` (the numbers) and `figures/*.png|svg`.
//!
//! Everything here is computed in memory; [`Report::files`] hands the bytes to the caller, which writes them
//! (atomically). The output depends only on the input files: no timestamps, maps in sorted order, fixed number
//! formats.
//!
//! Inputs per subject directory (`OUT/s01`, …, any directory holding a `trajectory.csv` or a `summary.json`):
//! `trajectory.csv` and `summary.json` (required), `solver.csv`, `feasibility.json`, `replay_closed_loop.csv`,
//! `problem.json` (its `knot_fit`) and `model.urdf` (optional: what they feed is shown as "n/a" / "not
//! validated" / left out).

pub mod fit;
pub mod html;
pub mod input;
pub mod kinetics;
pub mod markdown;
pub mod plots;
pub mod speed_trends;
pub mod study;
pub mod viewer;
pub mod walk;

pub use input::{KnotShift, SolverLog, SubjectInput, read_subject, subject_dirs};

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use gait_optimizer::analysis::gait_cycles::{MODEL_GRAVITY, RomTest};
use gait_optimizer::analysis::{
    FootEvents, GaitReference, GroupAnalysis, MeanSd, SubjectCycles, analyze_group, force_events,
    mean_sd, schedule_events, subject_cycles,
};
use gait_optimizer::outputs::ReplayMode;
use serde_json::Value;

/// A row of the report's contact-fit table: one joint of one knot posture, over the subjects that list it.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct KnotFitRow {
    /// The joint.
    pub joint: String,
    /// Phase (1-based).
    pub phase: usize,
    /// The phase's name.
    pub phase_name: String,
    /// `start`, `mid` or `end`.
    pub knot: String,
    /// The pattern's angle (deg), mean ± SD over the subjects (its `n`).
    pub pattern_deg: MeanSd,
    /// The fitted angle (deg).
    pub fitted_deg: MeanSd,
    /// Mean fitted − mean pattern (deg).
    pub change_deg: f64,
}

/// The smallest mean joint change of the contact fit the report lists (deg).
pub const KNOT_FIT_SHOWN_DEG: f64 = 2.0;
/// At most this many rows in the contact-fit table.
pub const KNOT_FIT_ROWS: usize = 12;

/// Threshold of a loaded foot in the replay (BW): a heel strike when MuJoCo's vertical force on the foot rises
/// above it.
pub const CONTACT_ON_BW: f64 = 0.05;
/// Threshold of an unloaded foot in the replay (BW): a toe off when the force falls below it (hysteresis).
pub const CONTACT_OFF_BW: f64 = 0.02;

/// The report: inputs, analysis and the rendered files.
#[derive(Debug)]
pub struct Report {
    /// The subjects, sorted by name.
    pub subjects: Vec<SubjectInput>,
    /// Their cycles.
    pub cycles: Vec<SubjectCycles>,
    /// The group analysis.
    pub analysis: GroupAnalysis,
    /// The reference used.
    pub reference: GaitReference,
    /// OLI's right-foot vertical GRF on force plate 1, `(percent, BW)` (`models/reference/oli_grf.csv`).
    pub oli_grf: Vec<(usize, f64)>,
    /// The published joint-moment norms (`models/reference/moment_norms.toml`).
    pub moment_norms: kinetics::MomentNorms,
}

/// A rendered figure.
#[derive(Debug, Clone)]
pub struct Figure {
    /// File stem (`joint_angles`).
    pub name: String,
    /// Caption.
    pub caption: String,
    /// PNG bytes.
    pub png: Vec<u8>,
    /// SVG text.
    pub svg: String,
    /// Pixel size of the PNG.
    pub size: (u32, u32),
}

/// A table of the report: header and rows of already formatted cells.
#[derive(Debug, Clone, PartialEq)]
pub struct Table {
    /// Column titles.
    pub header: Vec<String>,
    /// Rows.
    pub rows: Vec<Vec<String>>,
}

/// A section of the report.
#[derive(Debug, Clone, PartialEq)]
pub struct Section {
    /// Title.
    pub title: String,
    /// Paragraphs before the tables (plain text, may contain `code`).
    pub paragraphs: Vec<String>,
    /// Tables.
    pub tables: Vec<Table>,
    /// Names of figures shown in this section.
    pub figures: Vec<String>,
}

impl Report {
    /// Reads every subject directory of `out` (except `exclude`) and analyses them against the embedded
    /// reference.
    pub fn build(out: &Path, exclude: &Path) -> Result<Report> {
        let dirs = subject_dirs(out, exclude)?;
        let subjects = dirs
            .iter()
            .map(|d| read_subject(d))
            .collect::<Result<Vec<_>>>()?;
        let cycles = subjects
            .iter()
            .map(|s| {
                let file = s.dir.join("trajectory.csv").display().to_string();
                subject_cycles(&s.name, &s.trajectory, s.mass, &file)
                    .with_context(|| format!("{file}: gait cycles"))
            })
            .collect::<Result<Vec<_>>>()?;
        let reference = GaitReference::embedded()?;
        let analysis = analyze_group(&cycles, &reference)?;
        Ok(Report {
            subjects,
            cycles,
            analysis,
            reference,
            oli_grf: kinetics::oli_grf()?,
            moment_norms: kinetics::embedded_norms()?,
        })
    }

    /// The sections of the report (shared by the Markdown and HTML renderers).
    pub fn sections(&self) -> Vec<Section> {
        vec![
            self.intro_section(),
            self.table_i_section(),
            self.trials_section(),
            self.knot_fit_section(),
            self.peaks_section(),
            self.gait_section(),
            self.kinetics_section(),
            self.feasibility_section(),
            self.events_section(),
            self.solver_section(),
        ]
        .into_iter()
        .chain(walk::section(&self.subjects))
        .chain(fit::section(&self.subjects))
        .collect()
    }

    fn intro_section(&self) -> Section {
        let n = self.subjects.len();
        let names: Vec<&str> = self.subjects.iter().map(|s| s.name.as_str()).collect();
        Section {
            title: "Gait report".into(),
            paragraphs: vec![
                format!("{n} subject(s): {}.", names.join(", ")),
                "Simulated gaits from `gait optimize` (one stride per subject, cycles cut at each side's heel \
                 strike of the planned contact schedule and normalized to 101 points), compared with the human \
                 reference the way Boukheddimi et al. (2020) do in their Table I and Fig. 3–12. Angles in degrees, \
                 OpenSim names and signs (knee_angle negative = flexion)."
                    .into(),
                format!("Reference: {}", self.reference.paper_credit),
            ],
            tables: vec![],
            figures: vec!["filmstrip".into()],
        }
    }

    fn table_i_section(&self) -> Section {
        let mut rows = Vec::new();
        for r in &self.analysis.table_i {
            let (t_p, tost) = match &r.vs_paper {
                Some(c) => (p_fmt(c.t_test.p), tost_fmt(c.tost.p, c.tost.equivalent)),
                None => ("n/a".into(), "n/a".into()),
            };
            rows.push(vec![
                r.joint.paper_label().to_string(),
                r.side.code().to_uppercase(),
                mean_sd_fmt(&r.simulated, 1),
                format!("{:.0}", r.paper.simulation_deg),
                format!("{:.0}", r.paper.reference_deg),
                format!("{:+.1}", r.difference_from_paper),
                r.normality.map_or("n/a".into(), |s| p_fmt(s.p)),
                t_p,
                tost,
                trial_rom(r, "OLI"),
                trial_tost(r, "OLI"),
                trial_rom(r, "subject01"),
                trial_tost(r, "subject01"),
                if r.paper.significantly_identical {
                    "‡"
                } else {
                    ""
                }
                .into(),
            ]);
        }
        Section {
            title: "Table I: range of motion, simulation vs human reference".into(),
            paragraphs: vec![
                "ROM (max − min over the normalized cycle) of each subject's simulated cycle, mean ± SD across \
                 subjects, against the paper's Table I. Shapiro–Wilk p on the simulated ROMs (α = 0.05: p ≥ 0.05 \
                 does not reject normality). t-test: one-sample two-sided Student t of the simulated ROMs against \
                 the paper's human reference ROM, a single published value without SD (so no two-sample test is \
                 possible). TOST: two one-sided tests of equivalence within ±5°; \"equivalent\" when p < 0.05. \
                 OLI and subject01: the ROM of the human trials of the reference data (mean ± SD over their \
                 strides) with the TOST against them (one-sample against OLI's single stride, Welch against \
                 subject01's strides; details in the next section; subject01 has no subtalar angle). The last \
                 column repeats the paper's ‡ (its \"significantly identical\" mark)."
                    .into(),
            ],
            tables: vec![Table {
                header: [
                    "Joint", "Side", "Sim ROM (°)", "Paper sim", "Paper ref", "Sim − ref", "Shapiro–Wilk p",
                    "t-test p", "TOST ±5°", "OLI ROM (°)", "TOST vs OLI", "subject01 ROM (°)",
                    "TOST vs subject01", "Paper ‡",
                ]
                .map(String::from)
                .to_vec(),
                rows,
            }],
            figures: vec!["joint_angles".into()],
        }
    }

    fn trials_section(&self) -> Section {
        let mut rows = Vec::new();
        for r in &self.analysis.table_i {
            for d in &r.vs_datasets {
                rows.push(vec![
                    r.joint.coordinate_of(r.side),
                    d.dataset.clone(),
                    format!(
                        "{} ({} stride{})",
                        mean_sd_fmt(&d.reference, 1),
                        d.reference.n,
                        plural(d.reference.n)
                    ),
                    mean_sd_fmt(&r.simulated, 1),
                    d.test.label().into(),
                    d.t_test.map_or("n/a".into(), |t| p_fmt(t.p)),
                    d.tost.map_or("n/a".into(), |t| tost_fmt(t.p, t.equivalent)),
                    d.curve.map_or("n/a".into(), |c| format!("{:.1}", c.rmse)),
                    d.curve
                        .map_or("n/a".into(), |c| format!("{:.2}", c.pearson)),
                ]);
            }
        }
        let one = RomTest::OneSample.label();
        let welch = RomTest::Welch.label();
        Section {
            title: "Against the human trials (OLI, subject01)".into(),
            paragraphs: vec![format!(
                "ROM against each reference trial of `models/reference/gait_reference.toml`. A trial with one \
                 stride per side gives a fixed value: {one}-test and TOST against it. A trial with two or more \
                 strides has an SD: {welch}-test (Welch's two-sample test, since nothing makes the spread of the \
                 simulations equal to that of one person's strides) and Welch TOST; with two strides its df is \
                 small and the test weak, so read the TOST verdict. RMSE and Pearson r compare the mean simulated \
                 curve with the trial's mean curve, point by point over the 101 points. Both start at a heel \
                 strike: the plans' at their own, OLI's at its gait pattern's (the events of the plans' phases, \
                 within 4 ms of the force plates'), subject01's at the Zeni et al. 2008 marker events of the \
                 derived tables (18–30 ms before its treadmill's 20 N onsets)."
            )],
            tables: vec![Table {
                header: [
                    "Angle",
                    "Trial",
                    "Trial ROM (°)",
                    "Sim ROM (°)",
                    "Test",
                    "p",
                    "TOST ±5°",
                    "RMSE (°)",
                    "Pearson r",
                ]
                .map(String::from)
                .to_vec(),
                rows,
            }],
            figures: vec!["pelvis_trunk".into()],
        }
    }

    /// Each subject's moment caps (`problem.json`), in the order of [`cycles`](Self::cycles).
    pub fn subject_caps(&self) -> Vec<&[gait_optimizer::gait::problem::MomentCap]> {
        self.subjects
            .iter()
            .map(|s| s.moment_caps.as_slice())
            .collect()
    }

    /// The contact fit's joint changes per knot and joint (mean over the subjects whose `problem.json` lists
    /// them), those of at least [`KNOT_FIT_SHOWN_DEG`], largest first; and how many subjects have a `knot_fit`.
    pub fn knot_fit_rows(&self) -> (Vec<KnotFitRow>, usize) {
        // (phase, knot rank, joint) -> (phase name, knot, pattern angles, fitted angles).
        type Angles = (String, String, Vec<f64>, Vec<f64>);
        let mut by_knot: BTreeMap<(usize, usize, String), Angles> = BTreeMap::new();
        let with: Vec<&Vec<KnotShift>> = self
            .subjects
            .iter()
            .filter_map(|s| s.knot_fit.as_ref())
            .collect();
        for k in with.iter().flat_map(|f| f.iter()) {
            let rank = ["start", "mid", "end"]
                .iter()
                .position(|r| *r == k.knot)
                .unwrap_or(3);
            let e = by_knot
                .entry((k.phase, rank, k.joint.clone()))
                .or_insert_with(|| (k.phase_name.clone(), k.knot.clone(), Vec::new(), Vec::new()));
            e.2.push(k.pattern_deg);
            e.3.push(k.fitted_deg);
        }
        let mut rows: Vec<KnotFitRow> = by_knot
            .into_iter()
            .map(|((phase, _, joint), (phase_name, knot, pat, fit))| {
                // Each entry holds at least one value, parsed finite.
                let stats = |v: &[f64]| mean_sd(v).expect("one finite value at least");
                let (pattern_deg, fitted_deg) = (stats(&pat), stats(&fit));
                KnotFitRow {
                    joint,
                    phase,
                    phase_name,
                    knot,
                    change_deg: fitted_deg.mean - pattern_deg.mean,
                    pattern_deg,
                    fitted_deg,
                }
            })
            .filter(|r| r.change_deg.abs() >= KNOT_FIT_SHOWN_DEG)
            .collect();
        // Largest change first; the sort is stable, so ties keep the phase order.
        rows.sort_by(|a, b| b.change_deg.abs().total_cmp(&a.change_deg.abs()));
        (rows, with.len())
    }

    fn knot_fit_section(&self) -> Section {
        let (all, subjects) = self.knot_fit_rows();
        let total = all.len();
        let rows: Vec<Vec<String>> = all
            .iter()
            .take(KNOT_FIT_ROWS)
            .map(|r| {
                vec![
                    r.joint.clone(),
                    format!("{} {}, {}", r.phase, r.phase_name, r.knot),
                    format!("{}", r.pattern_deg.n),
                    mean_sd_fmt(&r.pattern_deg, 1),
                    mean_sd_fmt(&r.fitted_deg, 1),
                    format!("{:+.1}", r.change_deg),
                ]
            })
            .collect();
        let paragraph = if subjects == 0 {
            "No subject directory has a `problem.json` with `knot_fit` (written by `gait optimize`).".into()
        } else {
            format!(
                "Before solving, `gait optimize` moves each knot posture of the pattern (the trial's posture at \
                 the start, halfway through and at the end of each phase) by the least change that puts it on \
                 the phase's contacts: the trial's feet, played on the model's rigid feet, are not quite flat on \
                 the floor. Those fitted postures \
                 are the targets the optimizer tracks, so a joint the fit moves cannot reach the trial's angle \
                 there. The joint changes of at least {KNOT_FIT_SHOWN_DEG}° (mean over the {} subject(s) that \
                 list them in `problem.json`: `knot_fit`), largest first; {total} in all{} (all of them \
                 in `report.json`: `knot_fit`).",
                subjects,
                if total > KNOT_FIT_ROWS {
                    format!(", the first {KNOT_FIT_ROWS} shown")
                } else {
                    String::new()
                }
            )
        };
        Section {
            title: "The pattern's postures on the model's feet".into(),
            paragraphs: vec![paragraph],
            tables: if subjects == 0 {
                vec![]
            } else {
                vec![Table {
                    header: [
                        "Angle",
                        "Knot (phase)",
                        "n",
                        "Pattern (°)",
                        "Fitted (°)",
                        "Change (°)",
                    ]
                    .map(String::from)
                    .to_vec(),
                    rows,
                }]
            },
            figures: vec![],
        }
    }

    fn peaks_section(&self) -> Section {
        let rows = self
            .analysis
            .angles
            .iter()
            .map(|(name, g)| {
                vec![
                    name.clone(),
                    mean_sd_fmt(&g.rom, 1),
                    format!(
                        "{} at {} %",
                        mean_sd_fmt(&g.max_value, 1),
                        mean_sd_fmt(&g.max_percent, 0)
                    ),
                    format!(
                        "{} at {} %",
                        mean_sd_fmt(&g.min_value, 1),
                        mean_sd_fmt(&g.min_percent, 0)
                    ),
                ]
            })
            .collect();
        Section {
            title: "ROM and peaks of every angle".into(),
            paragraphs: vec![
                "Per angle, mean ± SD across subjects of the ROM, the maximum and the minimum and where in the \
                 cycle (%, from the heel strike of the angle's side; pelvis and trunk on the right cycle) they \
                 occur."
                    .into(),
            ],
            tables: vec![Table {
                header: ["Angle", "ROM (°)", "Maximum (°)", "Minimum (°)"].map(String::from).to_vec(),
                rows,
            }],
            figures: vec![],
        }
    }

    fn gait_section(&self) -> Section {
        let mut rows = Vec::new();
        let mut cols: BTreeMap<usize, Vec<f64>> = BTreeMap::new();
        for s in &self.subjects {
            let g = &s.summary.gait;
            let vals = [
                Some(s.mass),
                Some(g.speed),
                Some(g.stride_length),
                Some(g.stride_time),
                Some(g.cadence),
                Some(g.stance_percent.right),
                Some(g.stance_percent.left),
                Some(g.double_support_percent),
                g.min_toe_clearance.right.map(|x| x * 1000.0),
                g.min_toe_clearance.left.map(|x| x * 1000.0),
            ];
            let precision = [1, 3, 3, 3, 1, 1, 1, 1, 1, 1];
            let mut row = vec![s.name.clone()];
            for (i, v) in vals.iter().enumerate() {
                row.push(opt_fmt(*v, precision[i]));
                if let Some(v) = v.filter(|v| v.is_finite()) {
                    cols.entry(i).or_default().push(v);
                }
            }
            rows.push(row);
        }
        let precision = [1, 3, 3, 3, 1, 1, 1, 1, 1, 1];
        let mut mean_row = vec!["mean ± SD".to_string()];
        for i in 0..10 {
            mean_row.push(
                cols.get(&i)
                    .and_then(|v| mean_sd(v).ok())
                    .map_or("n/a".into(), |m| mean_sd_fmt(&m, precision[i])),
            );
        }
        rows.push(mean_row);
        for d in &self.reference.datasets {
            let st = &d.spatiotemporal;
            rows.push(vec![
                format!("{} (human)", d.label),
                "".into(),
                opt_fmt(st.speed_mps, 3),
                opt_fmt(st.stride_length_m, 3),
                format!("{:.3}", st.stride_time_s),
                format!("{:.1}", 120.0 / st.stride_time_s),
                format!("{:.1}", st.stance_pct),
                format!("{:.1}", st.stance_pct),
                format!("{:.1}", 2.0 * st.opposite_toe_off_pct),
                "".into(),
                "".into(),
            ]);
        }
        Section {
            title: "Gait figures".into(),
            paragraphs: vec![
                "From each subject's `summary.json` (`gait` block); stride time, cadence, stance and double \
                 support fall back to the contact schedule of the trajectory when absent. Human rows: the \
                 reference trials (OLI's stance from its gait pattern's events, subject01's from the Zeni marker \
                 events, probably 2–4 points high; their double support is estimated as twice the opposite \
                 toe-off)."
                    .into(),
            ],
            tables: vec![Table {
                header: [
                    "Subject", "Mass (kg)", "Speed (m/s)", "Stride (m)", "Stride time (s)", "Cadence (steps/min)",
                    "Stance R (%)", "Stance L (%)", "Double support (%)", "Toe clearance R (mm)",
                    "Toe clearance L (mm)",
                ]
                .map(String::from)
                .to_vec(),
                rows,
            }],
            figures: vec![],
        }
    }

    fn kinetics_section(&self) -> Section {
        let mut rows = Vec::new();
        for side in ["r", "l"] {
            for j in plots::TORQUE_JOINTS {
                let name = format!("{j}_{side}");
                if let Some(p) = self.analysis.peak_torque_per_kg.get(&name) {
                    rows.push(vec![name.clone(), mean_sd_fmt(p, 2)]);
                }
            }
        }
        let maxes: Vec<f64> = self
            .subjects
            .iter()
            .map(|s| s.summary.gait.max_torque_per_kg)
            .collect();
        let grf: Vec<f64> = self
            .cycles
            .iter()
            .map(|c| c.peak_vertical_grf_bw[0].max(c.peak_vertical_grf_bw[1]))
            .collect();
        let mut paragraphs = vec![
            "Joint torques divided by body mass (N·m/kg), peak |τ| over the cycle, mean ± SD across subjects. The \
             paper reports torques mostly within ±1 N·m/kg, peaks ±4 N·m/kg."
                .into(),
        ];
        if let Ok(m) = mean_sd(&maxes) {
            paragraphs.push(format!(
                "Largest torque of any joint (`summary.json`): {} N·m/kg.",
                mean_sd_fmt(&m, 2)
            ));
        }
        if let Ok(m) = mean_sd(&grf) {
            paragraphs.push(format!(
                "Peak planned vertical GRF of one foot: {} body weights (m·g with g = {MODEL_GRAVITY} m/s², the \
                 model's).",
                mean_sd_fmt(&m, 2)
            ));
        }
        let mut tables = vec![Table {
            header: ["Joint", "Peak |τ| (N·m/kg)"].map(String::from).to_vec(),
            rows,
        }];
        let (grf_paragraphs, grf_tables) = self.grf_vs_oli();
        paragraphs.extend(grf_paragraphs);
        tables.extend(grf_tables);
        let (norm_paragraphs, norm_table) = self.moment_norms_table();
        paragraphs.extend(norm_paragraphs);
        tables.push(norm_table);
        Section {
            title: "Kinetics".into(),
            paragraphs,
            tables,
            figures: vec!["torques".into(), "grf".into()],
        }
    }

    fn feasibility_section(&self) -> Section {
        let mut rows = Vec::new();
        let mut reasons = Vec::new();
        for s in &self.subjects {
            let Some(f) = &s.feasibility else {
                let mut row = vec![s.name.clone(), "not validated".into()];
                row.extend(std::iter::repeat_n("n/a".to_string(), 10));
                rows.push(row);
                continue;
            };
            let verdict = f.verdict.as_str().replace('_', " ");
            if !f.verdict_reasons.is_empty() {
                reasons.push(format!("{}: {}.", s.name, f.verdict_reasons.join("; ")));
            }
            reasons.push(format!(
                "{} attribution: {}.",
                s.name, f.attribution.reading
            ));
            for spec in &ReplayMode::ALL {
                let Some(m) = f.modes.get(spec.id) else {
                    continue;
                };
                let fell = match (m.fell, m.fall_time) {
                    (true, Some(t)) => format!(
                        "fell at {t:.3} s{}",
                        if m.unstable { " (unstable)" } else { "" }
                    ),
                    (true, None) => "fell".into(),
                    (false, _) => "upright".into(),
                };
                rows.push(vec![
                    s.name.clone(),
                    verdict.clone(),
                    spec.label.to_string(),
                    fell,
                    if f.duration > 0.0 {
                        format!("{:.0} %", 100.0 * m.simulated_time / f.duration)
                    } else {
                        "n/a".into()
                    },
                    opt_fmt(Some(m.com_rms_cm), 1),
                    opt_fmt(Some(m.base_rot_rms_deg), 1),
                    opt_fmt(m.swing_foot_rms_cm, 1),
                    opt_fmt(m.landing_max_cm, 1),
                    opt_fmt(Some(m.stance_slip_cm), 1),
                    format!(
                        "{} / {}",
                        opt_fmt(Some(m.grf.planned_peak_vertical_bw), 2),
                        opt_fmt(Some(m.grf.simulated_peak_vertical_bw), 2)
                    ),
                    opt_fmt(Some(100.0 * m.saturation_fraction), 0),
                    opt_fmt(Some(f.realtime_factor), 1),
                ]);
            }
        }
        let validated = self
            .subjects
            .iter()
            .filter(|s| s.feasibility.is_some())
            .count();
        let mut paragraphs = vec![format!(
            "`gait validate` replays each plan in MuJoCo 2.2.2 (`feasibility.json`), in five modes: the optimized \
             torques open loop; closed loop with the solver's feedback gains; the same with stiffer contacts; \
             the same with the plan's contact forces applied instead of MuJoCo's contacts; a PD tracker. \
             {validated} of {} subjects validated; a subject without `feasibility.json` is \"not validated\". \
             Per mode: whether the pelvis fell (and when, trajectory time), how much of the stride was simulated, \
             RMS errors against the plan (CoM, base rotation, swing foot), the largest heel or toe error where \
             a swinging foot lands (the node its contact starts), stance-foot slip, peak vertical GRF \
             planned / simulated, the share of steps with a clamped motor, and MuJoCo's real-time factor.",
            self.subjects.len()
        )];
        paragraphs.extend(reasons);
        Section {
            title: "MuJoCo feasibility".into(),
            paragraphs,
            tables: vec![Table {
                header: [
                    "Subject",
                    "Verdict",
                    "Mode",
                    "Fell",
                    "Simulated",
                    "CoM RMS (cm)",
                    "Base rot. RMS (°)",
                    "Swing foot RMS (cm)",
                    "Landing error max (cm)",
                    "Stance slip (cm)",
                    "Peak GRF plan / sim (BW)",
                    "Saturated (%)",
                    "Real-time factor",
                ]
                .map(String::from)
                .to_vec(),
                rows,
            }],
            figures: vec!["grf_replay".into()],
        }
    }

    /// The planned (contact schedule) and MuJoCo (per-foot contact force of the closed-loop replay) events of
    /// a subject, `[right, left]`, over the replay's time span; `None` without per-foot replay data.
    pub fn replay_events(&self, i: usize) -> Option<[(FootEvents, FootEvents); 2]> {
        let s = &self.subjects[i];
        let r = s.replay.as_ref()?;
        let feet = r.feet.as_ref()?;
        let t_end = *r.time.last()?;
        let planned = schedule_events(&s.trajectory);
        let keep =
            |v: &[f64]| -> Vec<f64> { v.iter().copied().filter(|t| *t <= t_end + 1e-9).collect() };
        let side = |k: usize| {
            let p = FootEvents {
                heel_strikes: keep(&planned[k].heel_strikes),
                toe_offs: keep(&planned[k].toe_offs),
            };
            let m = force_events(
                &r.time,
                &feet[k].simulated_bw,
                CONTACT_ON_BW,
                CONTACT_OFF_BW,
            );
            (p, m)
        };
        Some([side(0), side(1)])
    }

    fn events_section(&self) -> Section {
        let mut rows = Vec::new();
        let mut without = Vec::new();
        for (i, s) in self.subjects.iter().enumerate() {
            let Some(ev) = self.replay_events(i) else {
                without.push(s.name.clone());
                continue;
            };
            let t_end = s
                .replay
                .as_ref()
                .and_then(|r| r.time.last().copied())
                .unwrap_or(f64::NAN);
            for (k, side) in ["R", "L"].iter().enumerate() {
                let (p, m) = &ev[k];
                for (kind, pl, mj) in [
                    ("heel strike", &p.heel_strikes, &m.heel_strikes),
                    ("toe off", &p.toe_offs, &m.toe_offs),
                ] {
                    let fmt = |v: &[f64]| {
                        if v.is_empty() {
                            "none".to_string()
                        } else {
                            v.iter()
                                .map(|t| format!("{t:.3}"))
                                .collect::<Vec<_>>()
                                .join(", ")
                        }
                    };
                    // Each planned event against the nearest MuJoCo event of the same kind.
                    let deltas: Vec<String> = pl
                        .iter()
                        .map(|tp| {
                            mj.iter()
                                .map(|tm| tm - tp)
                                .min_by(|a, b| a.abs().total_cmp(&b.abs()))
                                .map_or("none".into(), |d| format!("{:+.0}", d * 1000.0))
                        })
                        .collect();
                    rows.push(vec![
                        s.name.clone(),
                        side.to_string(),
                        kind.to_string(),
                        format!("{t_end:.3}"),
                        fmt(pl),
                        fmt(mj),
                        if deltas.is_empty() {
                            "n/a".into()
                        } else {
                            deltas.join(", ")
                        },
                    ]);
                }
            }
        }
        let mut paragraphs = vec![format!(
            "Heel strike and toe off per foot, planned and in MuJoCo, over the closed-loop replay \
             (`replay_closed_loop.csv`, one row per node reached, so a 10 ms resolution at the plan's time step). \
             Planned: transitions of the plan's contact schedule (a foot is in contact when a force of its \
             frames is non-zero), on the trajectory's time line from its start, not wrapped. MuJoCo: the foot's \
             vertical contact force (`mj_contactForce` summed over the foot's spheres, averaged over each node \
             interval) rising above {CONTACT_ON_BW} BW is a heel strike, falling below {CONTACT_OFF_BW} BW a toe \
             off (interpolated at the crossing). Δ: the nearest MuJoCo event of the same kind minus each planned \
             one (ms). A replay that falls ends early: only the planned events until its end are listed."
        )];
        if !without.is_empty() {
            paragraphs.push(format!(
                "No per-foot MuJoCo forces for {} (no `replay_closed_loop.csv`, or one without the \
                 `grf_z_right_sim` … columns of the current `gait validate`).",
                without.join(", ")
            ));
        }
        Section {
            title: "Gait events: plan vs MuJoCo".into(),
            paragraphs,
            tables: vec![Table {
                header: [
                    "Subject",
                    "Foot",
                    "Event",
                    "Replay ends (s)",
                    "Planned (s)",
                    "MuJoCo (s)",
                    "Δ (ms)",
                ]
                .map(String::from)
                .to_vec(),
                rows,
            }],
            figures: vec![],
        }
    }

    fn solver_section(&self) -> Section {
        let rows = self
            .subjects
            .iter()
            .map(|s| {
                let v = &s.summary;
                vec![
                    s.name.clone(),
                    serde_json::to_value(v.status)
                        .ok()
                        .and_then(|x| x.as_str().map(String::from))
                        .unwrap_or_else(|| "n/a".into()),
                    v.iterations.to_string(),
                    opt_sci(Some(v.cost)),
                    opt_sci(Some(v.stop)),
                    opt_sci(Some(v.ffeas)),
                    if v.feasible { "yes" } else { "no" }.into(),
                    v.nodes.to_string(),
                    opt_fmt(Some(v.timings.total), 1),
                    opt_fmt(Some(v.timings.per_iteration * 1000.0), 1),
                ]
            })
            .collect();
        Section {
            title: "Solver".into(),
            paragraphs: vec![
                "From each subject's `summary.json`; the convergence figure from `solver.csv`."
                    .into(),
            ],
            tables: vec![Table {
                header: [
                    "Subject",
                    "Status",
                    "Iterations",
                    "Cost",
                    "Stop",
                    "Feasibility gap",
                    "Feasible",
                    "Nodes",
                    "Time (s)",
                    "Per iteration (ms)",
                ]
                .map(String::from)
                .to_vec(),
                rows,
            }],
            figures: vec!["convergence".into()],
        }
    }

    /// `report.json`: the group analysis and the contact fit's table (`knot_fit`).
    pub fn json(&self) -> Result<String> {
        let mut v = serde_json::to_value(&self.analysis).context("report.json")?;
        if let Value::Object(map) = &mut v {
            map.insert(
                "knot_fit".into(),
                serde_json::to_value(self.knot_fit_rows().0).context("report.json")?,
            );
            let grf = kinetics::grf_against_oli(
                &self.cycles,
                &self.analysis.vertical_grf_bw[0].mean,
                &self.oli_grf,
            );
            map.insert(
                "grf_vs_oli".into(),
                serde_json::to_value(grf).context("report.json")?,
            );
            map.insert(
                "moment_norms".into(),
                Value::Array(
                    kinetics::norm_rows(&self.moment_norms, &self.cycles, &self.subject_caps())
                        .iter()
                        .map(kinetics::NormRow::json)
                        .collect(),
                ),
            );
        }
        serde_json::to_string_pretty(&v).context("report.json")
    }

    /// Renders every figure.
    pub fn figures(&self) -> Result<Vec<Figure>> {
        let mut figures = plots::all(self)?;
        figures.extend(fit::figures(&self.subjects)?);
        Ok(figures)
    }

    /// All output files, relative to the report folder, with their bytes (sorted by path).
    pub fn files(&self) -> Result<Vec<(PathBuf, Vec<u8>)>> {
        let figures = self.figures()?;
        let sections = self.sections();
        let mut files = vec![
            (
                PathBuf::from("report.md"),
                markdown::render(&sections, &figures).into_bytes(),
            ),
            (
                PathBuf::from("report.html"),
                html::with_viewer(
                    html::render(&sections, &figures),
                    &viewer::section(&self.subjects)?,
                )
                .into_bytes(),
            ),
            (PathBuf::from("report.json"), self.json()?.into_bytes()),
        ];
        for f in figures {
            files.push((PathBuf::from(format!("figures/{}.png", f.name)), f.png));
            files.push((
                PathBuf::from(format!("figures/{}.svg", f.name)),
                f.svg.into_bytes(),
            ));
        }
        files.sort_by(|a, b| a.0.cmp(&b.0));
        Ok(files)
    }

    /// A few lines of Table I for the terminal: per joint and side, the simulated ROM against the paper's
    /// Table I reference column and against the OLI trial's ROM (and subject01's, where the trial has the
    /// joint), with the TOST ±5° verdicts.
    pub fn table_i_summary(&self) -> String {
        let mut s = String::from(
            "Table I (ROM °): simulation mean ± SD vs the paper's human reference (Table I) and the OLI and \
             subject01 trials; TOST ±5° (eq = equivalent, ne = not shown):\n",
        );
        s.push_str(&format!(
            "  {:<20} {:<4} {:>12} | {:>5} {:>6} {:>5} {:>4} | {:>5} {:>6} {:>4} | {:>5} {:>6} {:>4}\n",
            "Joint", "Side", "Sim", "Paper", "Δ", "p(t)", "TOST", "OLI", "Δ", "TOST", "S01", "Δ", "TOST"
        ));
        let eq = |e: bool| if e { "eq" } else { "ne" };
        for r in &self.analysis.table_i {
            let (pt, ptost) = match &r.vs_paper {
                Some(c) => (p_fmt(c.t_test.p).replace("< ", "<"), eq(c.tost.equivalent)),
                None => ("n/a".into(), "n/a"),
            };
            let trial = |label: &str| match r.vs_datasets.iter().find(|d| d.dataset == label) {
                Some(d) => format!(
                    "{:>5.1} {:>+6.1} {:>4}",
                    d.reference.mean,
                    r.simulated.mean - d.reference.mean,
                    d.tost.map_or("n/a", |t| eq(t.equivalent))
                ),
                None => format!("{:>5} {:>6} {:>4}", "n/a", "", ""),
            };
            s.push_str(&format!(
                "  {:<20} {:<4} {:>12} | {:>5.0} {:>+6.1} {:>5} {:>4} | {} | {}\n",
                r.joint.paper_label(),
                r.side.code().to_uppercase(),
                mean_sd_fmt(&r.simulated, 1),
                r.paper.reference_deg,
                r.difference_from_paper,
                pt,
                ptost,
                trial("OLI"),
                trial("subject01"),
            ));
        }
        let count = |f: &dyn Fn(&gait_optimizer::analysis::TableIRow) -> Option<bool>| {
            let v: Vec<bool> = self.analysis.table_i.iter().filter_map(f).collect();
            (v.iter().filter(|b| **b).count(), v.len())
        };
        let (pe, pn) = count(&|r| r.vs_paper.as_ref().map(|c| c.tost.equivalent));
        let trial_count = |label: &'static str| {
            count(&move |r| {
                r.vs_datasets
                    .iter()
                    .find(|d| d.dataset == label)
                    .and_then(|d| d.tost.map(|t| t.equivalent))
            })
        };
        let (oe, on) = trial_count("OLI");
        let (se, sn) = trial_count("subject01");
        s.push_str(&format!(
            "  equivalent within ±5°: {pe}/{pn} vs the paper's reference, {oe}/{on} vs OLI, {se}/{sn} vs subject01\n"
        ));
        s
    }
}

fn trial_rom(r: &gait_optimizer::analysis::TableIRow, label: &str) -> String {
    r.vs_datasets
        .iter()
        .find(|d| d.dataset == label)
        .map_or("n/a".into(), |d| mean_sd_fmt(&d.reference, 1))
}

fn trial_tost(r: &gait_optimizer::analysis::TableIRow, label: &str) -> String {
    r.vs_datasets
        .iter()
        .find(|d| d.dataset == label)
        .and_then(|d| d.tost)
        .map_or("n/a".into(), |t| tost_fmt(t.p, t.equivalent))
}

fn plural(n: usize) -> &'static str {
    if n == 1 { "" } else { "s" }
}

/// `mean ± SD` with `prec` decimals (`mean` alone with one value).
pub fn mean_sd_fmt(m: &MeanSd, prec: usize) -> String {
    match m.sd {
        Some(sd) => format!("{:.prec$} ± {:.prec$}", m.mean, sd),
        None => format!("{:.prec$}", m.mean),
    }
}

/// A p value: 3 decimals, `< 0.001` below.
pub fn p_fmt(p: f64) -> String {
    if !p.is_finite() {
        "n/a".into()
    } else if p < 0.001 {
        "< 0.001".into()
    } else {
        format!("{p:.3}")
    }
}

fn tost_fmt(p: f64, equivalent: bool) -> String {
    format!(
        "{} (p {})",
        if equivalent {
            "equivalent"
        } else {
            "not shown"
        },
        p_fmt(p)
    )
}

fn opt_fmt(v: Option<f64>, prec: usize) -> String {
    match v {
        Some(x) if x.is_finite() => format!("{x:.prec$}"),
        _ => "n/a".into(),
    }
}

fn opt_sci(v: Option<f64>) -> String {
    match v {
        Some(x) if x.is_finite() => format!("{x:.3e}"),
        _ => "n/a".into(),
    }
}
