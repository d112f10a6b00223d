//! The files `gait optimize` and `gait validate` write, as types: `summary.json` ([`Summary`]),
//! `feasibility.json` ([`Feasibility`], with the replay modes of [`ReplayMode::ALL`]) and the part of
//! `problem.json` the report reads ([`ProblemFile`]). The writers serialize these types and the readers
//! deserialize the same ones, so a file is read as it was written. MuJoCo-free: the report and other tools read
//! them without the simulator.

use crate::algorithms::contact::ContactKind;
use crate::gait::figures::GaitFigures;
use crate::solvers::Status;
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// A file that could not be read as its type.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum OutputError {
    /// The text is not JSON, or a field is missing or of the wrong type.
    #[error("{file}: {field}: {message}")]
    Field {
        /// The file.
        file: String,
        /// The field's path (`modes.closed_loop.com_rms_cm`, `knot_fit[0].joints[1].fitted_deg`); `.` for the
        /// whole document.
        field: String,
        /// What is wrong.
        message: String,
    },
}

/// Reads `text` (the content of `file`) as a `T`; an error names the file and the field's path.
pub fn from_json_str<T: DeserializeOwned>(text: &str, file: &str) -> Result<T, OutputError> {
    let de = &mut serde_json::Deserializer::from_str(text);
    serde_path_to_error::deserialize(de).map_err(|e| {
        let mut field = e.path().to_string();
        let inner = e.into_inner();
        let mut message = inner.to_string();
        // serde names a missing field in its message, at the path of the object that lacks it.
        if let Some(name) = message
            .strip_prefix("missing field `")
            .and_then(|m| m.split('`').next())
        {
            field = if field == "." {
                name.to_string()
            } else {
                format!("{field}.{name}")
            };
            message = "missing".to_string();
        }
        if inner.is_syntax() || inner.is_eof() {
            message = format!("not valid JSON ({message})");
        }
        OutputError::Field {
            file: file.to_string(),
            field,
            message,
        }
    })
}

/// How a replay's contacts with the floor are simulated.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ContactModel {
    /// MuJoCo's soft contacts as configured (`models/mujoco.toml`).
    Soft,
    /// The same with the stiffer time constant `attribution.stiff_time_constant`.
    Stiff,
    /// The plan's active contacts as bilateral constraints (the optimizer's contact model); MuJoCo's contacts
    /// off.
    Rigid,
    /// No contacts at all (MuJoCo's off): the body only feels what is applied to it.
    None,
}

/// How a replay computes the torques.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ControlLaw {
    /// The plan's torques, `τ = τ*_k`.
    OpenLoop,
    /// The plan's feedback gains, `τ = τ*_k − K_k (x ⊖ x*)`.
    Gains,
    /// A joint PD around the plan (`models/validation.toml`: `[pd]`).
    Pd,
}

/// A replay mode of `gait validate`: one entry of `feasibility.json`'s `modes`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum ReplayMode {
    /// The plan's torques, soft contacts.
    OpenLoop,
    /// The plan's feedback gains, soft contacts: the verdict's mode.
    ClosedLoop,
    /// The closed loop with stiffer contacts.
    StiffContacts,
    /// The closed loop with the plan's contact wrenches applied and no contacts.
    PlanForces,
    /// The closed loop in the optimizer's contact model.
    RigidContacts,
    /// The joint PD baseline.
    Pd,
}

/// What defines a [`ReplayMode`]: its name in `feasibility.json`, its label in the report, and how it runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ModeSpec {
    /// The mode.
    pub mode: ReplayMode,
    /// Its key in `feasibility.json`'s `modes`.
    pub id: &'static str,
    /// Its row label in the report.
    pub label: &'static str,
    /// The contact model.
    pub contact: ContactModel,
    /// The control law.
    pub control: ControlLaw,
    /// The plan's contact wrenches are applied to the body as external forces.
    pub plan_forces: bool,
}

impl ReplayMode {
    /// Every mode, in the order of the report's feasibility table (and of the enum). The one place where a
    /// mode's name, label and make-up are written.
    pub const ALL: [ModeSpec; 6] = [
        ModeSpec {
            mode: ReplayMode::OpenLoop,
            id: "open_loop",
            label: "open loop",
            contact: ContactModel::Soft,
            control: ControlLaw::OpenLoop,
            plan_forces: false,
        },
        ModeSpec {
            mode: ReplayMode::ClosedLoop,
            id: "closed_loop",
            label: "closed loop",
            contact: ContactModel::Soft,
            control: ControlLaw::Gains,
            plan_forces: false,
        },
        ModeSpec {
            mode: ReplayMode::StiffContacts,
            id: "closed_loop_stiff_contacts",
            label: "closed loop, stiff contacts",
            contact: ContactModel::Stiff,
            control: ControlLaw::Gains,
            plan_forces: false,
        },
        ModeSpec {
            mode: ReplayMode::PlanForces,
            id: "closed_loop_plan_forces",
            label: "closed loop, plan forces",
            contact: ContactModel::None,
            control: ControlLaw::Gains,
            plan_forces: true,
        },
        ModeSpec {
            mode: ReplayMode::RigidContacts,
            id: "closed_loop_rigid_contacts",
            label: "closed loop, the optimizer's bilateral contacts",
            contact: ContactModel::Rigid,
            control: ControlLaw::Gains,
            plan_forces: false,
        },
        ModeSpec {
            mode: ReplayMode::Pd,
            id: "pd",
            label: "PD",
            contact: ContactModel::Soft,
            control: ControlLaw::Pd,
            plan_forces: false,
        },
    ];

    /// The mode's entry of [`ReplayMode::ALL`].
    pub fn spec(self) -> &'static ModeSpec {
        &Self::ALL[self as usize]
    }

    /// Its key in `feasibility.json`.
    pub fn id(self) -> &'static str {
        self.spec().id
    }

    /// Its label in the report.
    pub fn label(self) -> &'static str {
        self.spec().label
    }

    /// The mode of a `feasibility.json` key.
    pub fn from_id(id: &str) -> Option<ReplayMode> {
        Self::ALL.iter().find(|s| s.id == id).map(|s| s.mode)
    }
}

impl std::fmt::Display for ReplayMode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.id())
    }
}

/// The verdict of `gait validate`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Verdict {
    /// The closed loop completes the cycle within the thresholds.
    Feasible,
    /// It does not (the reasons are listed).
    NotFeasible,
}

impl Verdict {
    /// Its name in `feasibility.json`.
    pub fn as_str(self) -> &'static str {
        match self {
            Verdict::Feasible => "feasible",
            Verdict::NotFeasible => "not_feasible",
        }
    }
}

impl std::fmt::Display for Verdict {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

// ---------------------------------------------------------------------------------------------------------------
// feasibility.json
// ---------------------------------------------------------------------------------------------------------------

/// Ground reaction forces, planned and simulated.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct GrfReport {
    /// Largest planned total vertical force (body weights).
    pub planned_peak_vertical_bw: f64,
    /// Largest simulated total vertical force of a MuJoCo step (body weights).
    pub simulated_peak_vertical_bw: f64,
    /// The phases of the two impulse lists, in order.
    pub phases: Vec<usize>,
    /// Planned vertical impulse per phase (N·s).
    pub planned_impulse_per_phase: Vec<f64>,
    /// Simulated vertical impulse per phase (N·s), over the part of the phase simulated.
    pub simulated_impulse_per_phase: Vec<f64>,
    /// RMS distance between the planned and simulated centres of pressure, over the nodes where both are defined
    /// (cm).
    pub cop_rms_cm: Option<f64>,
    /// Largest such distance (cm).
    pub cop_max_cm: Option<f64>,
}

/// Where a swinging foot came down, against the plan: at the node where the foot's first contact starts
/// (a planned contact frame of that foot active after a node with none), the distance between the simulated
/// and planned heel and toe points.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LandingReport {
    /// Node of the landing.
    pub node: usize,
    /// Its time in the plan (s).
    pub time: f64,
    /// Phase of that node.
    pub phase: usize,
    /// `right` or `left`.
    pub foot: String,
    /// Heel point error (cm).
    pub heel_cm: f64,
    /// Toe point error (cm).
    pub toe_cm: f64,
}

/// Figures of one phase.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PhaseReport {
    /// Phase number.
    pub phase: usize,
    /// Node samples in the phase that were simulated.
    pub nodes: usize,
    /// CoM drift RMS (cm).
    pub com_rms_cm: f64,
    /// CoM drift max (cm).
    pub com_max_cm: f64,
    /// Base position drift RMS (cm).
    pub base_pos_rms_cm: f64,
    /// Base orientation drift RMS (deg).
    pub base_rot_rms_deg: f64,
    /// Joint angle RMS (deg).
    pub joint_rms_deg: f64,
    /// Swing-foot point error RMS (cm), if a foot swings.
    pub swing_foot_rms_cm: Option<f64>,
    /// Largest stance slip that ended in the phase (cm).
    pub stance_slip_cm: f64,
    /// Planned vertical impulse (N·s).
    pub planned_impulse: f64,
    /// Simulated vertical impulse (N·s).
    pub simulated_impulse: f64,
    /// Planned peak vertical force (body weights).
    pub planned_peak_vertical_bw: f64,
    /// Simulated peak vertical force (body weights).
    pub simulated_peak_vertical_bw: f64,
    /// CoP distance RMS (cm), where defined.
    pub cop_rms_cm: Option<f64>,
}

/// The figures of one replay mode.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ModeReport {
    /// The pelvis fell below the threshold (or the simulation went unstable).
    pub fell: bool,
    /// When (s).
    pub fall_time: Option<f64>,
    /// MuJoCo flagged a bad state.
    pub unstable: bool,
    /// Simulated time (s).
    pub simulated_time: f64,
    /// CoM drift RMS over the nodes simulated (cm).
    pub com_rms_cm: f64,
    /// CoM drift max (cm).
    pub com_max_cm: f64,
    /// Time until the CoM drift first exceeds `metrics.com_drift_limit_cm` (5 cm by default) (s); the simulated
    /// time if it never does.
    pub time_within_5cm: f64,
    /// The limit of `time_within_5cm` (cm).
    pub com_drift_limit_cm: f64,
    /// Base position drift RMS (cm).
    pub base_pos_rms_cm: f64,
    /// Base position drift max (cm).
    pub base_pos_max_cm: f64,
    /// Base orientation drift RMS (deg): the angle of `R*ᵀ R`.
    pub base_rot_rms_deg: f64,
    /// Base orientation drift max (deg).
    pub base_rot_max_deg: f64,
    /// Joint angle RMS over nodes and joints (deg).
    pub joint_rms_deg: f64,
    /// Largest joint angle error (deg).
    pub joint_max_deg: f64,
    /// The joint of that error.
    pub worst_joint: String,
    /// Swing-foot points (heel and toe of a foot not in contact) RMS error (cm); null if no foot swings.
    pub swing_foot_rms_cm: Option<f64>,
    /// Swing-foot max error (cm).
    pub swing_foot_max_cm: Option<f64>,
    /// Foot placement error: the largest heel or toe error over the landings reached (cm); null if none.
    pub landing_max_cm: Option<f64>,
    /// Each landing reached, in order.
    pub landings: Vec<LandingReport>,
    /// Largest horizontal displacement of a contact frame during one of its planned contact intervals (cm).
    pub stance_slip_cm: f64,
    /// Largest penetration of a contact sphere into the floor (mm).
    pub max_penetration_mm: f64,
    /// Fraction of the steps where at least one motor clamps at its torque limit.
    pub saturation_fraction: f64,
    /// Motors that clamped at least once.
    pub saturated_motors: Vec<String>,
    /// Ground reaction forces.
    pub grf: GrfReport,
    /// Per phase.
    pub per_phase: Vec<PhaseReport>,
    /// MuJoCo's warning counters (`d.warning`), by kind.
    pub warnings: BTreeMap<String, i32>,
    /// Steps simulated.
    pub steps: usize,
    /// Wall-clock µs per step in `mj_step1` + `mj_step2`.
    pub mj_step_us: f64,
    /// Wall-clock µs per step of the whole replay loop (controls, conversions and recording included).
    pub loop_step_us: f64,
}

/// The plan-vs-floor check of one contact frame.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ContactCheck {
    /// Contact frame.
    pub frame: String,
    /// `3d` or `6d`.
    pub kind: ContactKind,
    /// Nodes (running) where it is active.
    pub active_nodes: usize,
    /// Largest |height − floor| of the frame origin while active (mm).
    pub max_height_error_mm: f64,
    /// Largest |height − floor| of the heel and toe points of the foot while a 6D contact is active (mm).
    pub max_foot_point_height_error_mm: Option<f64>,
    /// Largest tilt of the sole normal from the vertical while a 6D contact is active (deg).
    pub max_tilt_deg: Option<f64>,
    /// Largest `|f_t| / f_z` while active (∞ written as null when `f_z ≤ 0`).
    pub max_friction_ratio: Option<f64>,
    /// Smallest `f_z` while active (N).
    pub min_fz_n: Option<f64>,
    /// Nodes violating each check: height, tilt, cone, unilateral.
    pub violations: CheckCounts,
}

/// Counts of violating nodes.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct CheckCounts {
    /// Contact point not at the floor.
    pub height: usize,
    /// Flat foot not flat.
    pub tilt: usize,
    /// Force outside the friction cone.
    pub cone: usize,
    /// Pulling force.
    pub unilateral: usize,
}

/// The plan-vs-floor check (`plan_check` of feasibility.json).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PlanCheck {
    /// Every check passed.
    pub ok: bool,
    /// The floor height checked against (m).
    pub floor_height: f64,
    /// The friction coefficient of the cone.
    pub mu: f64,
    /// Tolerances used: height (mm), tilt (deg).
    pub floor_tolerance_mm: f64,
    /// Tilt tolerance (deg).
    pub flat_tolerance_deg: f64,
    /// Worst over the contacts: height error (mm).
    pub max_height_error_mm: f64,
    /// Worst tilt of a flat foot (deg).
    pub max_tilt_deg: Option<f64>,
    /// Worst friction ratio.
    pub max_friction_ratio: Option<f64>,
    /// Smallest vertical force of an active contact (N).
    pub min_fz_n: Option<f64>,
    /// Per contact frame.
    pub contacts: Vec<ContactCheck>,
    /// The first violations, readable (at most 20).
    pub violations: Vec<String>,
}

/// The centre-of-pressure check of one flat-foot contact.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CopContact {
    /// Contact frame.
    pub frame: String,
    /// Running nodes where it is active with a positive normal force.
    pub active_nodes: usize,
    /// Smallest signed distance of the centre of pressure to the support polygon's edge (mm; negative:
    /// outside).
    pub min_margin_mm: Option<f64>,
    /// Node of that smallest margin.
    pub worst_node: Option<usize>,
    /// Nodes with the centre of pressure outside by more than the tolerance.
    pub outside_nodes: usize,
}

/// The centre-of-pressure check (`cop_check` of feasibility.json).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct CopCheck {
    /// No centre of pressure outside its foot by more than the tolerance.
    pub ok: bool,
    /// The tolerance (mm).
    pub tolerance_mm: f64,
    /// Per flat-foot contact.
    pub contacts: Vec<CopContact>,
    /// The first violations, readable (at most 20).
    pub violations: Vec<String>,
}

/// The separation of the closed loop's drift into contact softness and torque error.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Attribution {
    /// Closed loop with the configured soft contacts: CoM RMS (cm).
    pub closed_loop_com_rms_cm: f64,
    /// The same with the contact time constant `stiff_time_constant` (cm).
    pub stiff_contacts_com_rms_cm: f64,
    /// The same with no contacts and the plan's contact wrenches applied: what the torques and the integration
    /// alone leave (cm); null if not run.
    pub plan_forces_com_rms_cm: Option<f64>,
    /// Soft-contact time constant of the closed loop (s).
    pub soft_time_constant: f64,
    /// Time constant of the stiff run (s).
    pub stiff_time_constant: f64,
    /// `closed_loop − plan_forces` CoM RMS (cm, ≥ 0): the part due to the contact model.
    pub contact_share_cm: Option<f64>,
    /// One line of reading.
    pub reading: String,
}

/// The settings a validation ran with.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Settings {
    /// The validation settings' source.
    pub validation: String,
    /// The MuJoCo settings' source.
    pub mujoco: String,
    /// Closed-loop and PD reference interpolated between nodes.
    pub interpolate_reference: bool,
    /// MuJoCo's time step (s).
    pub timestep: f64,
    /// Floor height (m).
    pub floor_height: f64,
    /// Soft-contact solref.
    pub solref: [f64; 2],
    /// Friction of the contacts.
    pub friction: f64,
    /// Verdict thresholds: CoM RMS (cm), swing-foot RMS (cm), landing error (cm), stance slip (cm).
    pub thresholds_cm: [f64; 4],
}

/// The content of `feasibility.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Feasibility {
    /// `feasible` or `not_feasible`.
    pub verdict: Verdict,
    /// Why not (empty when feasible).
    pub verdict_reasons: Vec<String>,
    /// Wall-clock µs per MuJoCo step (mj_step1 + mj_step2) of the closed loop.
    pub mj_step_us: f64,
    /// Simulated time per wall-clock time of MuJoCo in the closed loop.
    pub realtime_factor: f64,
    /// Running nodes of the plan.
    pub nodes: usize,
    /// Duration of the plan (s).
    pub duration: f64,
    /// Mass of the model (kg).
    pub mass_kg: f64,
    /// The plan-vs-floor check.
    pub plan_check: PlanCheck,
    /// The flat-foot centres of pressure against the MuJoCo feet.
    pub cop_check: CopCheck,
    /// The replays.
    pub modes: BTreeMap<String, ModeReport>,
    /// Contact softness vs torque error.
    pub attribution: Attribution,
    /// Settings.
    pub settings: Settings,
}

// ---------------------------------------------------------------------------------------------------------------
// summary.json
// ---------------------------------------------------------------------------------------------------------------

/// `summary.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Subject id.
    pub subject: String,
    /// `paper` or `physical`.
    pub preset: String,
    /// Pattern name.
    pub pattern: String,
    /// Body mass (kg).
    pub mass: f64,
    /// Stature (m).
    pub height: f64,
    /// How the solve ended.
    pub status: Status,
    /// Whether it converged (stop < th_stop on a feasible iterate).
    pub converged: bool,
    /// Iterations.
    pub iterations: usize,
    /// Final cost.
    pub cost: f64,
    /// Final stopping criterion Σ‖Qu‖².
    pub stop: f64,
    /// Final dynamic infeasibility (largest gap).
    pub ffeas: f64,
    /// Whether the final iterate is dynamically feasible.
    pub feasible: bool,
    /// Running nodes.
    pub nodes: usize,
    /// Largest time step (s).
    pub dt: f64,
    /// Solver timings (s).
    pub timings: SummaryTimings,
    /// Gait figures of the solution.
    pub gait: GaitFigures,
    /// How far the cycle's end is from its start moved one stride ahead (absent in older files).
    #[serde(default)]
    pub periodicity: Option<PeriodicityGap>,
}

/// The periodicity gap of a plan: its final state against its initial state moved one stride ahead along x
/// (`gait::problem::GaitProblem::periodicity_gap`). Signed base offsets, largest absolute joint figures.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PeriodicityGap {
    /// Whether the problem asked for a periodic cycle (`problem.periodic`).
    pub periodic: bool,
    /// The stride the initial state is moved by (m).
    pub stride_m: f64,
    /// Largest joint angle gap (deg).
    pub joint_angle_deg: f64,
    /// Largest joint rate gap (rad/s).
    pub joint_rate: f64,
    /// Base position gap along x (mm).
    pub base_forward_mm: f64,
    /// Base position gap along y (mm).
    pub base_sideways_mm: f64,
    /// Base height gap (mm).
    pub base_height_mm: f64,
    /// Base orientation gap (deg, the rotation angle).
    pub base_orientation_deg: f64,
    /// Base linear velocity gap (m/s, norm).
    pub base_linear_velocity: f64,
    /// Base angular velocity gap (rad/s, norm).
    pub base_angular_velocity: f64,
}

/// Timings in `summary.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SummaryTimings {
    /// The whole solve (s).
    pub total: f64,
    /// Per iteration (s).
    pub per_iteration: f64,
    /// Node evaluations (s).
    pub calc: f64,
    /// Node derivatives (s).
    pub calc_diff: f64,
    /// Backward passes (s).
    pub backward: f64,
    /// Forward passes (s).
    pub forward: f64,
    /// Building the problem and its guess (s).
    pub build: f64,
}

// ---------------------------------------------------------------------------------------------------------------
// problem.json (read side)
// ---------------------------------------------------------------------------------------------------------------

/// The part of `problem.json` (written by `gait optimize`) that the report reads; other keys are ignored.
#[derive(Clone, Debug, PartialEq, Deserialize)]
pub struct ProblemFile {
    /// How far the contact fit moved each knot posture of the pattern (absent in older files).
    #[serde(default)]
    pub knot_fit: Option<Vec<KnotFitEntry>>,
}

/// One knot posture's contact fit, as `gait optimize` writes it (`gait::problem::KnotFit`).
#[derive(Clone, Debug, PartialEq, Deserialize)]
pub struct KnotFitEntry {
    /// The phase (1-based).
    pub phase: usize,
    /// Its name in the pattern.
    pub phase_name: String,
    /// `start`, `mid` or `end`.
    pub knot: String,
    /// Change of the base position (m).
    #[serde(default)]
    pub base_translation_m: Option<f64>,
    /// Change of the base orientation (deg).
    #[serde(default)]
    pub base_rotation_deg: Option<f64>,
    /// The joints moved, largest change first.
    pub joints: Vec<KnotJointShift>,
}

/// One joint of a knot posture moved by the contact fit.
#[derive(Clone, Debug, PartialEq, Deserialize)]
pub struct KnotJointShift {
    /// The joint.
    pub joint: String,
    /// Its angle in the pattern (deg).
    pub pattern_deg: f64,
    /// Its angle on the contacts (deg).
    pub fitted_deg: f64,
}
