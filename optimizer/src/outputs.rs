//! The files `gait optimize` and `gait validate` write, as types: `summary.json` ([`Summary`]),
//! `feasibility.json` ([`Feasibility`], with the replay modes of [`ReplayMode::ALL`]) and the part of
//! `problem.json` the report reads ([`ProblemFile`]; the whole file is [`ProblemRecord`]). The writers serialize these types and the readers
//! deserialize the same ones, so a file is read as it was written. MuJoCo-free: the report and other tools read
//! them without the simulator.

use crate::algorithms::contact::ContactKind;
use crate::gait::figures::GaitFigures;
use crate::solvers::Status;
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

mod problem;
pub use problem::{
    PROBLEM_FORMAT, ProblemContact, ProblemNode, ProblemRecord, ProblemSolver, ProblemSpeed,
};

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

/// Reads a whole text file and returns it with the file's name as error messages give it (the path as
/// displayed); `io` turns that name and the I/O error into the caller's own error. Every `load(path)` of the
/// workspace is this read followed by its `from_toml_str(text, file)` (or the like).
pub fn read_text<E>(
    path: &std::path::Path,
    io: impl FnOnce(String, std::io::Error) -> E,
) -> Result<(String, String), E> {
    let file = path.display().to_string();
    match std::fs::read_to_string(path) {
        Ok(text) => Ok((text, file)),
        Err(source) => Err(io(file, source)),
    }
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
    /// sha256 of the `model.urdf` the plan was made for (absent in older files): `gait validate` refuses a
    /// `model.urdf` of another body.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub model_sha256: Option<String>,
    /// How far the cycle's end is from its start moved one stride ahead (absent in older files).
    #[serde(default)]
    pub periodicity: Option<PeriodicityGap>,
    /// The walking speed the pattern was scaled to (`gait optimize --speed`, m/s); absent at the pattern's
    /// own speed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub target_speed: Option<f64>,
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
    /// sha256 of the plan's `model.urdf` (absent in older files).
    #[serde(default)]
    pub model_sha256: Option<String>,
    /// The part of the configuration the report reads.
    #[serde(default)]
    pub config: ProblemFileConfig,
}

/// The part of `problem.json`'s `config` that the report reads; other keys are ignored.
#[derive(Clone, Debug, Default, PartialEq, Deserialize)]
pub struct ProblemFileConfig {
    /// The moment caps (absent when there are none, and in older files).
    #[serde(default)]
    pub moment_caps: Vec<crate::gait::problem::MomentCap>,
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

// ---------------------------------------------------------------------------------------------------------------
// Ids as file names
// ---------------------------------------------------------------------------------------------------------------

/// An id that is to become a file or directory name and is not a plain name.
#[derive(Debug, thiserror::Error)]
#[error(
    "{file}: {field} = {value:?}: not a plain name ({reason}); an id becomes a file or directory name"
)]
pub struct NameError {
    /// The file (or label) the id comes from.
    pub file: String,
    /// The field.
    pub field: String,
    /// The id as written.
    pub value: String,
    /// What is wrong.
    pub reason: &'static str,
}

/// The longest plain name (bytes).
pub const PLAIN_NAME_MAX: usize = 128;

/// Checks that `value` (field `field` of `file`) can be used as one path component: 1 to
/// [`PLAIN_NAME_MAX`] characters of `[A-Za-z0-9_.-]`, not starting with `.` or `-`, no `..`. Every id that
/// becomes a file or directory name (subject ids, study case ids, preset names) passes through here, so that
/// no id writes outside the directory it is joined to.
pub fn check_plain_name(value: &str, file: &str, field: &str) -> Result<(), NameError> {
    let reason = if value.is_empty() {
        Some("empty")
    } else if value.len() > PLAIN_NAME_MAX {
        Some("longer than 128 bytes")
    } else if value.contains('/') || value.contains('\\') {
        Some("holds a path separator")
    } else if value.contains("..") {
        Some("holds `..`")
    } else if value.starts_with('.') || value.starts_with('-') {
        Some("starts with `.` or `-`")
    } else if !value
        .chars()
        .all(|c| c.is_ascii_alphanumeric() || matches!(c, '_' | '.' | '-'))
    {
        Some("only letters, digits, `_`, `.` and `-` are allowed")
    } else {
        None
    };
    match reason {
        None => Ok(()),
        Some(reason) => Err(NameError {
            file: file.to_string(),
            field: field.to_string(),
            value: value.to_string(),
            reason,
        }),
    }
}

/// Checks a relative path of plain names ([`check_plain_name`] for each `/`-separated component), as the
/// files of a set are named (`figures/a.png`).
pub fn check_plain_path(value: &str, file: &str, field: &str) -> Result<(), NameError> {
    if value.is_empty() {
        return check_plain_name(value, file, field);
    }
    for part in value.split('/') {
        check_plain_name(part, file, field).map_err(|mut e| {
            e.value = value.to_string();
            e
        })?;
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------------------------------
// Output sets: the manifest written last
// ---------------------------------------------------------------------------------------------------------------

/// The manifest of `gait optimize`'s outputs in an output directory.
pub const OPTIMIZE_MANIFEST: &str = "outputs.json";
/// The manifest of `gait validate`'s outputs (`feasibility.json`, `replay_closed_loop.csv`).
pub const VALIDATE_MANIFEST: &str = "validate.outputs.json";
/// The manifest of a report directory.
pub const REPORT_MANIFEST: &str = "report.outputs.json";

/// The sha256 of `bytes`, lower-case hex.
pub fn sha256_hex(bytes: &[u8]) -> String {
    use sha2::{Digest, Sha256};
    Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// One file of a set.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ManifestEntry {
    /// Size (bytes).
    pub bytes: u64,
    /// sha256, lower-case hex.
    pub sha256: String,
}

/// A set of files written together into one directory, as a manifest written last: the set is complete when
/// the manifest is there and every file it lists has its size and hash. Files of the directory that it does not
/// list (logs, another command's set) are not part of it.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Manifest {
    /// The command that wrote the set (`gait optimize`, `gait validate`, `gait report`).
    pub writer: String,
    /// The files by name (plain names, in the manifest's directory).
    pub files: BTreeMap<String, ManifestEntry>,
    /// The manifest of the set this one was made from, with its hash (`gait validate`: the plan's
    /// `outputs.json`), so that a reader sees when that set was replaced since.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub made_from: Option<(String, String)>,
}

/// A set that is not complete, or a manifest that cannot be read.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SetError {
    /// No manifest: the writer did not finish (or the directory predates manifests).
    #[error(
        "{dir}: incomplete output set: no {manifest} (the run that wrote it did not finish; run it again)"
    )]
    NoManifest {
        /// The directory.
        dir: String,
        /// The manifest's name.
        manifest: String,
    },
    /// The manifest lists a file that is missing or differs.
    #[error("{dir}: incomplete output set: {file} {what} ({manifest} lists it; run it again)")]
    Mismatch {
        /// The directory.
        dir: String,
        /// The manifest's name.
        manifest: String,
        /// The file.
        file: String,
        /// How it differs.
        what: String,
    },
    /// The manifest is not a manifest.
    #[error(transparent)]
    Manifest(#[from] OutputError),
    /// A name of the manifest is not a plain name.
    #[error(transparent)]
    Name(#[from] NameError),
    /// The set was made from another set that has been replaced since (`gait validate`'s outputs of an older
    /// plan).
    #[error(
        "{dir}: stale output set: {manifest} was made from another {from} than the one there now (run it again)"
    )]
    Stale {
        /// The directory.
        dir: String,
        /// The manifest.
        manifest: String,
        /// The manifest of the set it was made from.
        from: String,
    },
    /// The plan's `model.urdf` is not the body the plan records.
    #[error(
        "{model}: sha256 {found} is not the body of this plan ({record}: model_sha256 {recorded}); the model of \
         another subject?"
    )]
    OtherBody {
        /// The model file.
        model: String,
        /// Its sha256.
        found: String,
        /// The file that records the plan's body.
        record: String,
        /// The sha256 it records.
        recorded: String,
    },
}

/// Checks that the `model.urdf` of the output directory `dir` is the body its plan was made for: the
/// `model_sha256` recorded in `problem.json` and `summary.json` (where present) equals the file's hash.
pub fn check_plan_identity(dir: &std::path::Path) -> Result<(), SetError> {
    let model = dir.join("model.urdf");
    let Ok(bytes) = std::fs::read(&model) else {
        // A missing model is the plan reader's to report.
        return Ok(());
    };
    let found = sha256_hex(&bytes);
    for record in ["problem.json", "summary.json"] {
        let path = dir.join(record);
        let Ok(text) = std::fs::read_to_string(&path) else {
            continue;
        };
        let Ok(v) = serde_json::from_str::<serde_json::Value>(&text) else {
            continue;
        };
        if let Some(recorded) = v.get("model_sha256").and_then(|x| x.as_str())
            && recorded != found
        {
            return Err(SetError::OtherBody {
                model: model.display().to_string(),
                found,
                record: path.display().to_string(),
                recorded: recorded.to_string(),
            });
        }
    }
    Ok(())
}

/// Checks the plan of output directory `dir`: the body's identity ([`check_plan_identity`]), then that
/// `gait optimize`'s set is complete ([`OPTIMIZE_MANIFEST`]).
pub fn check_plan_set(dir: &std::path::Path) -> Result<Manifest, SetError> {
    check_plan_identity(dir)?;
    Manifest::check_dir(dir, OPTIMIZE_MANIFEST)
}

/// Checks `gait validate`'s set in `dir` ([`VALIDATE_MANIFEST`]): complete, and made from the plan that is
/// there now (the hash of its `outputs.json`).
pub fn check_validation_set(dir: &std::path::Path) -> Result<Manifest, SetError> {
    let m = Manifest::check_dir(dir, VALIDATE_MANIFEST)?;
    if let Some((from, sha)) = &m.made_from {
        let now = std::fs::read(dir.join(from)).map(|b| sha256_hex(&b)).ok();
        if now.as_deref() != Some(sha.as_str()) {
            return Err(SetError::Stale {
                dir: dir.display().to_string(),
                manifest: VALIDATE_MANIFEST.to_string(),
                from: from.clone(),
            });
        }
    }
    Ok(m)
}

impl Manifest {
    /// The manifest of `files` (name, content) written by `writer`.
    pub fn of(writer: &str, files: &[(String, Vec<u8>)]) -> Manifest {
        Manifest {
            writer: writer.to_string(),
            files: files
                .iter()
                .map(|(n, b)| {
                    (
                        n.clone(),
                        ManifestEntry {
                            bytes: b.len() as u64,
                            sha256: sha256_hex(b),
                        },
                    )
                })
                .collect(),
            made_from: None,
        }
    }

    /// The manifest's JSON text.
    pub fn to_json(&self) -> String {
        let mut s = serde_json::to_string_pretty(self).unwrap_or_default();
        s.push('\n');
        s
    }

    /// Reads the manifest `name` of `dir` and checks that every file it lists is there with its size and hash.
    pub fn check_dir(dir: &std::path::Path, name: &str) -> Result<Manifest, SetError> {
        let d = dir.display().to_string();
        let path = dir.join(name);
        let text = match std::fs::read_to_string(&path) {
            Ok(t) => t,
            Err(_) => {
                return Err(SetError::NoManifest {
                    dir: d,
                    manifest: name.to_string(),
                });
            }
        };
        let m: Manifest = from_json_str(&text, &path.display().to_string())?;
        for (file, e) in &m.files {
            check_plain_path(file, &path.display().to_string(), "files")?;
            let mismatch = |what: String| SetError::Mismatch {
                dir: d.clone(),
                manifest: name.to_string(),
                file: file.clone(),
                what,
            };
            let bytes =
                std::fs::read(dir.join(file)).map_err(|e| mismatch(format!("unreadable: {e}")))?;
            if bytes.len() as u64 != e.bytes {
                return Err(mismatch(format!(
                    "has {} bytes, not {}",
                    bytes.len(),
                    e.bytes
                )));
            }
            if sha256_hex(&bytes) != e.sha256 {
                return Err(mismatch("has another sha256".to_string()));
            }
        }
        Ok(m)
    }

    /// Whether the manifest `name` of `dir` marks a complete set.
    pub fn is_complete(dir: &std::path::Path, name: &str) -> bool {
        Self::check_dir(dir, name).is_ok()
    }
}

#[cfg(test)]
mod set_tests {
    use super::*;

    #[test]
    fn plain_names_pass_and_hostile_ids_are_refused_with_the_reason() {
        for ok in ["s01", "S-01", "oli_walk.v2", "a", "physical"] {
            check_plain_name(ok, "f.toml", "id").unwrap();
        }
        for (bad, why) in [
            ("../escaped", "separator"),
            ("..", "`..`"),
            ("a..b", "`..`"),
            ("/abs", "separator"),
            ("a\\b", "separator"),
            ("", "empty"),
            (".hidden", "starts with"),
            ("-rf", "starts with"),
            ("s 01", "only letters"),
            ("s01\n", "only letters"),
            ("é", "only letters"),
        ] {
            let e = check_plain_name(bad, "f.toml", "id")
                .unwrap_err()
                .to_string();
            assert!(
                e.contains("f.toml") && e.contains("id") && e.contains(why),
                "{bad:?}: {e}"
            );
        }
        assert!(check_plain_name(&"a".repeat(129), "f", "id").is_err());
        check_plain_name(&"a".repeat(128), "f", "id").unwrap();
    }

    #[test]
    fn a_set_is_complete_only_with_its_manifest_and_every_file_as_listed() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        let files = vec![
            ("a.csv".to_string(), b"1,2\n".to_vec()),
            ("b.json".to_string(), b"{}".to_vec()),
        ];
        for (n, b) in &files {
            std::fs::write(d.join(n), b).unwrap();
        }
        let e = Manifest::check_dir(d, OPTIMIZE_MANIFEST)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("no outputs.json") && e.contains("incomplete"),
            "{e}"
        );
        let m = Manifest::of("test", &files);
        std::fs::write(d.join(OPTIMIZE_MANIFEST), m.to_json()).unwrap();
        assert_eq!(Manifest::check_dir(d, OPTIMIZE_MANIFEST).unwrap(), m);
        // Same size, other content.
        std::fs::write(d.join("a.csv"), b"1,3\n").unwrap();
        let e = Manifest::check_dir(d, OPTIMIZE_MANIFEST)
            .unwrap_err()
            .to_string();
        assert!(e.contains("a.csv") && e.contains("sha256"), "{e}");
        std::fs::write(d.join("a.csv"), b"1,2,3\n").unwrap();
        let e = Manifest::check_dir(d, OPTIMIZE_MANIFEST)
            .unwrap_err()
            .to_string();
        assert!(e.contains("a.csv") && e.contains("bytes"), "{e}");
        std::fs::remove_file(d.join("a.csv")).unwrap();
        let e = Manifest::check_dir(d, OPTIMIZE_MANIFEST)
            .unwrap_err()
            .to_string();
        assert!(e.contains("a.csv") && e.contains("unreadable"), "{e}");
        // A manifest naming a file outside its directory is refused.
        let mut m2 = m.clone();
        m2.files.insert("../x".into(), m.files["b.json"].clone());
        std::fs::write(d.join(OPTIMIZE_MANIFEST), m2.to_json()).unwrap();
        let e = Manifest::check_dir(d, OPTIMIZE_MANIFEST)
            .unwrap_err()
            .to_string();
        assert!(e.contains("../x"), "{e}");
        assert_eq!(
            sha256_hex(b"abc"),
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
        );
    }
}

#[cfg(test)]
mod read_text_tests {
    use super::read_text;

    #[test]
    fn read_text_names_the_file_in_its_text_and_in_the_callers_error() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.toml");
        std::fs::write(&p, "x = 1\n").unwrap();
        let io = |file: String, e: std::io::Error| format!("{file}: {e}");
        let (text, file) = read_text(&p, io).unwrap();
        assert_eq!(text, "x = 1\n");
        assert_eq!(file, p.display().to_string());
        let missing = dir.path().join("no.toml");
        let e = read_text(&missing, io).unwrap_err();
        assert!(e.starts_with(&missing.display().to_string()), "{e}");
    }
}
