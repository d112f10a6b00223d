//! The problem's configuration: every option and cost weight of the gait problem, as concrete values.
//!
//! A configuration is layered: a preset file (`models/presets/{paper,physical,walking,…}.toml`, compiled in, or
//! any file that sets every field) → the gait file's `[problem]` table (single fields; `weights` field by field,
//! every other table as a whole) → the command line. [`ProblemConfig::check`] refuses values that cannot make a
//! problem, naming the field. The measurements behind each preset value are in `docs/experiments.md`.

use std::collections::BTreeMap;

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use super::GaitProblemError;
use crate::solvers::{Settings, SolverKind};

/// The presets compiled into the binary: name and file text.
pub const PRESETS: [(&str, &str); 9] = [
    (
        "paper",
        include_str!("../../../../models/presets/paper.toml"),
    ),
    (
        "physical",
        include_str!("../../../../models/presets/physical.toml"),
    ),
    (
        "walking",
        include_str!("../../../../models/presets/walking.toml"),
    ),
    ("slip", include_str!("../../../../models/presets/slip.toml")),
    (
        "stiff_knee",
        include_str!("../../../../models/presets/stiff_knee.toml"),
    ),
    (
        "slip_knee",
        include_str!("../../../../models/presets/slip_knee.toml"),
    ),
    (
        "kinetic",
        include_str!("../../../../models/presets/kinetic.toml"),
    ),
    (
        "kinetic_knee",
        include_str!("../../../../models/presets/kinetic_knee.toml"),
    ),
    (
        "kinetic_norms",
        include_str!("../../../../models/presets/kinetic_norms.toml"),
    ),
];

/// The [`ProblemConfig`] fields not serialized at their default (so that `problem.json` of a preset without them
/// keeps its bytes): a `[problem]` table may still set them.
const OMITTED_AT_DEFAULT: [&str; 2] = ["passive_joint_gains", "moment_caps"];

/// The preset `gait optimize` uses when none is named.
pub const DEFAULT_PRESET: &str = "physical";

/// Cost weights of the terms of the module docs (each × the node's time step).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Weights {
    /// CoM towards its interpolated phase targets.
    pub com: f64,
    /// Swing heel and toe points towards their targets.
    pub swing: f64,
    /// Ground barrier on the points not in contact (and the foot edges).
    pub ground: f64,
    /// Swing-toe velocity at the last node of each half cycle, so that the foot lands at rest.
    pub toe_velocity: f64,
    /// Torque regularization `‖u‖²`.
    pub torque: f64,
    /// Posture (and rate) towards the next knot; how closely the plan follows the trial's joint excursions.
    pub posture: f64,
    /// Posture at the last node of each half cycle and at the terminal node (the paper's tenfold weight).
    pub posture_end: f64,
    /// Multiplier of the velocity rows of the posture residual: a posture cost on `q` alone leaves the light
    /// distal segments free to swing through their whole range.
    pub posture_velocity: f64,
    /// Multiplier of the base's linear velocity rows: their reference is zero, a walking body's velocity is
    /// not, and with the tenfold end weight a nonzero multiplier asks the walker to stop at each half cycle.
    pub posture_base_velocity: f64,
    /// Multiplier of the trunk's rows (pelvis orientation, lumbar joints; angles and rates): without it the
    /// trunk pitches to balance, where people keep it nearly upright. Not in the paper.
    pub posture_trunk: f64,
    /// Joint position and velocity limits (barrier).
    pub joint_limits: f64,
    /// Placement of a contact frame at the node that creates its contact: without an impulse model a rigid
    /// contact created away from its reference is pulled there by the Baumgarte terms alone. Not in the paper.
    pub landing: f64,
    /// Velocity of a contact frame at the node that creates its contact (towards rest). Not in the paper.
    pub landing_velocity: f64,
    /// Yaw rate of a foot that stands on its heel or toe alone (a point contact leaves the spin free; a real
    /// heel or forefoot does not). Not in the paper.
    pub pivot: f64,
    /// Placement of every active contact towards its reference (0: off): the Baumgarte terms act on
    /// accelerations, and a fast-turning foot drifts off its contact between the discrete steps. Not in the
    /// paper.
    pub contact_drift: f64,
    /// Friction-cone (and CoP) barrier, with `friction_cone`.
    pub friction: f64,
    /// Contact force regularization `‖λ‖²`, with `force_regularization`: it shares the load between contacts
    /// instead of letting one pull on the floor.
    pub contact_force: f64,
    /// The terminal state towards the initial state moved one stride ahead, with `periodic` (× the last
    /// interval's time step under `terminal_dt`): large, so that the cycle closes to within the gap targets.
    pub periodic: f64,
    /// The plan's total contact force against the bipedal SLIP's leg springs on the CoM, in body weights
    /// (running nodes; 0, absent from a preset: off). The SLIP's stiffness and rest length are fitted to the
    /// pattern (`gait::slip`, docs/slip.md). Not in the paper: its proposed replacement of the clearance.
    #[serde(default)]
    pub slip_force: f64,
    /// After each heel strike until the opposite toe-off, the knee angle against its heel-strike angle plus
    /// `knee_impact_gain_deg_per_bw` × the foot's vertical force (0, absent from a preset: off; docs/slip.md).
    /// Not in the paper: its proposed knee-extension cost.
    #[serde(default)]
    pub knee_impact: f64,
    /// The loading ramp: for `loading_ramp_time` after each heel strike, the landing foot's vertical force
    /// under an upper barrier rising from 0 to one body weight (0, absent from a preset: off;
    /// docs/kinetics.md). Not in the paper.
    #[serde(default)]
    pub loading_ramp: f64,
    /// Each foot's vertical force under an upper barrier at `force_cap_bw` body weights (0, absent from a
    /// preset: off; docs/kinetics.md). Not in the paper.
    #[serde(default)]
    pub force_cap: f64,
}

/// The default of [`ProblemConfig::force_smoothing_bw`] (body weights).
fn default_force_smoothing_bw() -> f64 {
    0.05
}

fn default_periodic_velocity_scale() -> f64 {
    1.0
}

/// Which coordinates of a CoM target are taken from the subject's model in the target posture.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ComFromPosture {
    /// The source trial's CoM as scaled.
    None,
    /// The height from the model, the horizontal position from the trial.
    Height,
    /// The whole position from the model.
    All,
}

impl ComFromPosture {
    pub(super) fn apply(
        self,
        trial: Vector3<f64>,
        model: impl FnOnce() -> Vector3<f64>,
    ) -> Vector3<f64> {
        match self {
            ComFromPosture::None => trial,
            ComFromPosture::Height => Vector3::new(trial.x, trial.y, model().z),
            ComFromPosture::All => model(),
        }
    }
}

/// A bound on one joint's torque over a window of each side's gait cycle (`[[moment_caps]]`): a Box-FDDP control
/// bound, so that the plan's joint moment stays within a published norm where the costs alone leave it outside
/// (docs/kinetics.md section 10). It holds on the coordinate's `_r` and `_l` joints, each over its own cycle.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MomentCap {
    /// The coordinate without its side (`hip_flexion`).
    pub joint: String,
    /// The window in percent of the side's cycle from its heel strike in the plan's contact schedule
    /// (`0 ≤ a < b ≤ 100`), as the report's moment norms.
    pub window_percent: [f64; 2],
    /// Least torque (N·m per kg of body mass, in the coordinate's sign); none: the torque limit's.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub min: Option<f64>,
    /// Largest torque (N·m/kg, the coordinate's sign); none: the torque limit's.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max: Option<f64>,
}

/// Everything that defines the problem besides the pattern and the model; every field is set (a preset file
/// sets them all, see the module docs).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProblemConfig {
    /// The preset this configuration started from (recorded in `problem.json` and `summary.json`).
    pub preset: String,
    /// Largest time step (s).
    pub dt_max: f64,
    /// Baumgarte gains `[Kp, Kd]` of every contact: velocity damping alone lets a loaded heel sink by
    /// centimetres.
    pub baumgarte: [f64; 2],
    /// Unilateral contacts: a barrier keeps each contact force in its linearized friction cone (and a flat
    /// foot's CoP inside its outline), weight `friction`. Off: the paper's bilateral contacts.
    pub friction_cone: bool,
    /// The contact force regularization cost (weight `contact_force`).
    pub force_regularization: bool,
    /// Friction coefficient of the cone.
    pub mu: f64,
    /// Facets of the linearized friction cone.
    pub cone_facets: usize,
    /// Half-widths (m) of the sole at the heel point and at the metatarsal heads (toe point): the CoP of a
    /// flat foot stays inside this trapezoid, and a foot on one point keeps these edges above the floor. The
    /// same figures as the MuJoCo feet's `[contact.half_width]` in models/mujoco.toml (a test checks it).
    pub sole_half_width: [f64; 2],
    /// Move each knot posture (least change of q) onto its phase's contacts (a phase-end posture also onto
    /// those the next phase creates) before the CoM and posture targets are taken from it: the trial's posture
    /// on another body leaves a landing heel above the floor.
    pub consistent_targets: bool,
    /// Keep a foot that stands on its heel or toe point alone from rolling: a ground barrier (weight `ground`)
    /// on the point's medial and lateral edges, `sole_half_width` to either side along the frame's y axis (a
    /// point contact leaves the roll free; a real forefoot, and the replay's spheres, cannot roll).
    pub foot_edges: bool,
    /// Weigh the terminal node like a running node: its costs × the last interval's time step, so that the
    /// paper's "10 on the last node of each half cycle" means the same at both ends (a terminal cost is not
    /// multiplied by a time step otherwise).
    pub terminal_dt: bool,
    /// Whether the drift cost also holds the flat (6D) soles, not only heel and toe points (the soles'
    /// Baumgarte terms already keep them within millimetres).
    pub drift_on_soles: bool,
    /// Margin (m) of the CoP inside the sole's outline.
    pub cop_margin: f64,
    /// Margin (m) of the CoP behind the toe line of a flat foot: a CoP on the metatarsal heads leaves the
    /// replayed foot balanced on its toe spheres, where it tips and yaws.
    pub cop_toe_margin: f64,
    /// Torsional friction of a flat foot: `|M_z| ≤ torsion · f_z` (m; 0: none).
    pub torsion: f64,
    /// Width (N) over which the friction-cone barrier's kink is smoothed (0: the plain quadratic barrier); a
    /// bound the optimum rides makes the plain barrier switch on and off between iterations, and FDDP crawls.
    pub friction_smoothing: f64,
    /// Width (m) over which the ground barrier's kink is smoothed (0: the paper's quadratic barrier).
    pub ground_smoothing: f64,
    /// Width (rad, rad/s) over which the joint-limit barrier's kink is smoothed (0: quadratic barrier).
    pub limit_smoothing: f64,
    /// Joint velocity limit (rad/s) of the velocity barrier.
    pub velocity_limit: f64,
    /// Narrower ranges (degrees, `[lower, upper]`) than the model's for the joint-limit barrier, by joint
    /// name; each bound is clipped to the model's range (e.g. knees stopped at full extension).
    pub joint_range_deg: BTreeMap<String, [f64; 2]>,
    /// Smallest height (m) of the swing toe above the floor in the flexing phase (ramped in over the phase's
    /// first quarter): the phase-end targets alone let the toe skim the floor at mid-swing.
    pub clearance: f64,
    /// Scale the pattern's positions by the subject model's leg length (hip centre above the sole, neutral
    /// pose) instead of its stature: the scaled model's legs are not in the source's proportion to stature.
    pub scale_by_leg_length: bool,
    /// Which coordinates of the CoM targets come from this subject's model in the pattern's posture (its feet
    /// on their placements) rather than from the source trial: `none`, `height` or `all`. The trial's CoM
    /// height on another body makes it walk crouched.
    pub com_from_posture: ComFromPosture,
    /// Use the pattern's mid-phase figures (`phases.mid`) as a second knot of each phase's targets, posture and
    /// guess (not in the paper, whose phase-end targets alone span less than the trial's joint ranges).
    pub mid_targets: bool,
    /// The posture residual's rate reference is the constant rate from the previous knot to the next (zero
    /// at the last node of each half cycle) instead of zero: a zero reference brakes every joint towards rest.
    pub posture_rates: bool,
    /// Shape the rate reference of `posture_rates` with the pattern's knot velocities (`target.v`, `mid.v`),
    /// linear between knots and keeping the knot-to-knot mean. Needs `posture_rates`; a pattern without knot
    /// velocities is refused, naming the field.
    pub pattern_rates: bool,
    /// Give each joint its own second knot in each phase, its peak (`phases.peaks`), instead of the mid-phase
    /// angle: peak plantarflexion and peak knee flexion fall at different instants; the base orientation keeps
    /// the mid-phase knot. A pattern without peaks is refused, naming the field.
    pub joint_peaks: bool,
    /// Periodic cycle: a terminal cost (weight `periodic`) pulls the final state onto the initial state moved one
    /// stride ahead along x (orientation, joints and every velocity equal), so that cycles chain without a jump.
    /// The initial state stays fixed (the trial's, put on its contacts): FDDP's shooting problem has a fixed
    /// `x0`, and keeping it anchors the cycle to the trial the plan is compared with.
    pub periodic: bool,
    /// The knee-at-impact cost's gain: knee angle (degrees, OpenSim sign, flexion negative) per body weight of
    /// the foot's vertical force; OLI's loading response (heel strike to opposite toe-off, 0–15 % of the cycle,
    /// knee and plate cut at the same heel strike) gives −11.5 °/BW by least squares (r = −0.92,
    /// docs/kinetics.md section 8). Absent from a preset: 0.
    #[serde(default)]
    pub knee_impact_gain_deg_per_bw: f64,
    /// How long (s) the loading ramp (weight `loading_ramp`) takes to reach one body weight after a heel
    /// strike. Absent from a preset: 0 (off).
    #[serde(default)]
    pub loading_ramp_time: f64,
    /// The loading ramp's bound at the heel strike (body weights, in [0, 1)): 0 forbids any load at the strike,
    /// a few tenths follow the heel-strike transient of OLI's plate (0.27 BW 10 ms after the strike). Absent from
    /// a preset: 0.
    #[serde(default)]
    pub loading_ramp_start_bw: f64,
    /// The force cap (weight `force_cap`): the largest vertical force of one foot, in body weights. Absent
    /// from a preset: 0 (off).
    #[serde(default)]
    pub force_cap_bw: f64,
    /// Width (body weights) over which the loading ramp's and the force cap's barriers are smoothed (0: the
    /// plain quadratic barrier). The minimizer sits a few widths below the bound, so the width also lowers the
    /// effective cap; a sharp barrier (0.01 BW) made MuJoCo's closed loop slide the trailing toe by 2–2.6 cm on
    /// five of nine subjects, 0.05 BW none (docs/kinetics.md). Absent from a preset: 0.05.
    #[serde(default = "default_force_smoothing_bw")]
    pub force_smoothing_bw: f64,
    /// The periodic cost's weight on the velocity rows relative to the position rows (1: the same). The
    /// position rows set the cycle's closure; the velocity rows, matched within the cycle's last nodes, make its
    /// last controls spike. Absent from a preset: 1.
    #[serde(default = "default_periodic_velocity_scale")]
    pub periodic_velocity_scale: f64,
    /// The cycle's contacts closed one stride ahead along x (with `periodic`, so that the periodic cost can be
    /// met): the leading foot's last landing and the trailing toe of phase 1 moved (horizontally), and the
    /// terminal landing is phase 1's contacts one stride ahead exactly. The trial's
    /// own placements do not close (s01: the next right foot flat 36 mm to the left, the left toe 17 mm to the
    /// right and 7 mm short), and a periodic cost against contacts that do not close drags the stance feet off
    /// and under their references (docs/notes/robust.md).
    pub periodic_contacts: bool,
    /// Write `gains.bin` with every joint's own stiffness and damping floored at zero
    /// ([`Gains::make_passive`](crate::gait::trajectory::Gains::make_passive)); the solve is unchanged. The
    /// force barriers of `kinetic_knee` leave the stance subtalar with a negative own damping that MuJoCo's
    /// closed loop turns into a rolled foot at other speeds (docs/kinetics.md). Absent from a preset: off
    /// (and not written to `problem.json` when off).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub passive_joint_gains: bool,
    /// Bounds on joint torques over windows of each side's cycle ([`MomentCap`]); absent from a preset: none
    /// (and not written to `problem.json`). They need the torque limits of `box_fddp`.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub moment_caps: Vec<MomentCap>,
    /// Cost weights.
    pub weights: Weights,
    /// Solver: `box_fddp` (torque limits) or `fddp`.
    pub solver: SolverKind,
    /// Iteration limit.
    pub max_iter: usize,
    /// Stopping threshold on `Σ‖Qu‖²`.
    pub th_stop: f64,
}

impl Default for ProblemConfig {
    /// The default preset ([`DEFAULT_PRESET`]).
    fn default() -> Self {
        ProblemConfig::builtin(DEFAULT_PRESET).expect("the built-in presets parse (tested)")
    }
}

/// A configuration file that cannot be read or does not make a configuration.
fn config_error(file: &str, message: impl Into<String>) -> GaitProblemError {
    GaitProblemError::Config {
        file: file.into(),
        message: message.into(),
    }
}

/// The error for `problem.FIELD` of `file` holding `value`, with the reason: what [`ProblemConfig::check`] reports.
fn field_error(file: &str) -> impl Fn(&str, String, &str) -> GaitProblemError + '_ {
    move |field, value, reason| GaitProblemError::Invalid {
        file: file.into(),
        field: format!("problem.{field}"),
        value,
        reason: reason.into(),
    }
}

impl ProblemConfig {
    /// The solver settings of this problem.
    pub fn settings(&self) -> Settings {
        Settings {
            max_iter: self.max_iter,
            th_stop: self.th_stop,
            ..Settings::default()
        }
    }

    /// A built-in preset by name ([`PRESETS`]), checked.
    pub fn builtin(name: &str) -> Result<ProblemConfig, GaitProblemError> {
        let label = format!("preset '{name}' (built in)");
        let (_, text) = PRESETS.iter().find(|(n, _)| *n == name).ok_or_else(|| {
            let names: Vec<&str> = PRESETS.iter().map(|(n, _)| *n).collect();
            config_error(
                &label,
                format!("no such preset (built in: {})", names.join(", ")),
            )
        })?;
        Self::from_preset_text(text, &label)
    }

    /// A preset: a built-in name, else a file that sets every field.
    pub fn preset(name_or_file: &str) -> Result<ProblemConfig, GaitProblemError> {
        if PRESETS.iter().any(|(n, _)| *n == name_or_file) {
            return Self::builtin(name_or_file);
        }
        let text = std::fs::read_to_string(name_or_file).map_err(|e| {
            config_error(
                name_or_file,
                format!("cannot read the preset (not a built-in preset name either): {e}"),
            )
        })?;
        Self::from_preset_text(&text, name_or_file)
    }

    /// A complete configuration from a preset file's text (`file` labels errors), checked.
    pub fn from_preset_text(text: &str, file: &str) -> Result<ProblemConfig, GaitProblemError> {
        let c: ProblemConfig =
            toml::from_str(text).map_err(|e| config_error(file, e.message().to_string()))?;
        c.check(file)?;
        Ok(c)
    }

    /// This configuration with the fields of `table` (a gait file's `[problem]` table) written over it: each
    /// field replaced, `weights` field by field. A field that is not a configuration field, or a value of the
    /// wrong type, is refused naming `problem.<field>` and `file`.
    pub fn overlaid(
        &self,
        table: &toml::Table,
        file: &str,
    ) -> Result<ProblemConfig, GaitProblemError> {
        let toml::Value::Table(mut base) = toml::Value::try_from(self)
            .map_err(|e| config_error(file, format!("cannot layer the configuration: {e}")))?
        else {
            return Err(config_error(file, "cannot layer the configuration"));
        };
        for (key, value) in table {
            let unknown = || config_error(file, format!("problem.{key}: not a problem setting"));
            if key == "preset" {
                return Err(config_error(
                    file,
                    "problem.preset: a preset is chosen on the command line (--preset); [problem] sets single fields",
                ));
            }
            match (base.get_mut(key), value) {
                // A field left out of the serialized configuration at its default is still a setting.
                (None, _) if OMITTED_AT_DEFAULT.contains(&key.as_str()) => {
                    base.insert(key.clone(), value.clone());
                }
                (None, _) => return Err(unknown()),
                (Some(toml::Value::Table(w)), toml::Value::Table(over)) if key == "weights" => {
                    for (k, v) in over {
                        if !w.contains_key(k) {
                            return Err(config_error(
                                file,
                                format!("problem.weights.{k}: not a cost weight"),
                            ));
                        }
                        w.insert(k.clone(), v.clone());
                    }
                }
                (Some(slot), _) => *slot = value.clone(),
            }
        }
        let c: ProblemConfig = serde_path_to_error::deserialize(toml::Value::Table(base)).map_err(
            |e: serde_path_to_error::Error<toml::de::Error>| {
                config_error(
                    file,
                    format!("problem.{}: {}", e.path(), e.inner().message()),
                )
            },
        )?;
        c.check(file)?;
        Ok(c)
    }

    /// The landing placement and velocity weights.
    pub fn landing_weights(&self) -> (f64, f64) {
        (self.weights.landing, self.weights.landing_velocity)
    }

    /// Whether the rate reference is shaped by the pattern's knot velocities (`pattern_rates` under
    /// `posture_rates`).
    pub fn pattern_rates_on(&self) -> bool {
        self.pattern_rates && self.posture_rates
    }

    /// [`check`](Self::check) of the loading ramp's and force cap's fields (docs/kinetics.md).
    fn check_force_terms(&self, file: &str) -> Result<(), GaitProblemError> {
        let bad = field_error(file);
        if !(self.loading_ramp_time >= 0.0 && self.loading_ramp_time <= 0.5) {
            return Err(bad(
                "loading_ramp_time",
                self.loading_ramp_time.to_string(),
                "must be in [0, 0.5] s",
            ));
        }
        if self.weights.loading_ramp > 0.0 && self.loading_ramp_time <= 0.0 {
            return Err(bad(
                "loading_ramp_time",
                self.loading_ramp_time.to_string(),
                "must be positive when weights.loading_ramp is",
            ));
        }
        if !(self.loading_ramp_start_bw >= 0.0 && self.loading_ramp_start_bw < 1.0) {
            return Err(bad(
                "loading_ramp_start_bw",
                self.loading_ramp_start_bw.to_string(),
                "must be in [0, 1) body weights",
            ));
        }
        if !(self.force_smoothing_bw >= 0.0 && self.force_smoothing_bw <= 1.0) {
            return Err(bad(
                "force_smoothing_bw",
                self.force_smoothing_bw.to_string(),
                "must be in [0, 1] body weights",
            ));
        }
        if !(self.force_cap_bw >= 0.0 && self.force_cap_bw <= 10.0) {
            return Err(bad(
                "force_cap_bw",
                self.force_cap_bw.to_string(),
                "must be in [0, 10] body weights",
            ));
        }
        if self.weights.force_cap > 0.0 && self.force_cap_bw <= 0.0 {
            return Err(bad(
                "force_cap_bw",
                self.force_cap_bw.to_string(),
                "must be positive when weights.force_cap is",
            ));
        }
        Ok(())
    }

    /// Refuses a moment cap that bounds nothing, or cannot be met by a bounded solver, naming the entry.
    fn check_moment_caps(&self, file: &str) -> Result<(), GaitProblemError> {
        let bad = field_error(file);
        for (i, c) in self.moment_caps.iter().enumerate() {
            let field = |f: &str| format!("moment_caps[{i}].{f}");
            let [a, b] = c.window_percent;
            if !(a >= 0.0 && a < b && b <= 100.0) {
                return Err(bad(
                    &field("window_percent"),
                    format!("[{a}, {b}]"),
                    "must be [a, b] with 0 ≤ a < b ≤ 100",
                ));
            }
            if c.min.is_none() && c.max.is_none() {
                return Err(bad(
                    &field("max"),
                    "none".into(),
                    "a cap sets min, max or both",
                ));
            }
            for (f, v) in [("min", c.min), ("max", c.max)] {
                if let Some(v) = v
                    && !(v.is_finite() && v.abs() <= 10.0)
                {
                    return Err(bad(
                        &field(f),
                        v.to_string(),
                        "must be within [-10, 10] N·m/kg",
                    ));
                }
            }
            if let (Some(lo), Some(hi)) = (c.min, c.max)
                && lo >= hi
            {
                return Err(bad(
                    &field("min"),
                    lo.to_string(),
                    &format!("must be below max ({hi})"),
                ));
            }
            if self.solver != SolverKind::BoxFddp {
                return Err(bad(
                    &field("joint"),
                    format!("{:?}", c.joint),
                    "a moment cap is a control bound: it needs solver = \"box_fddp\"",
                ));
            }
        }
        Ok(())
    }

    /// Refuses a value that cannot make a problem, naming the field (`problem.<field>`), its value and the
    /// accepted range; `file` labels the error.
    pub fn check(&self, file: &str) -> Result<(), GaitProblemError> {
        let bad = field_error(file);
        // The preset's name is recorded in the outputs and names study cases: a plain name.
        if let Err(e) = crate::outputs::check_plain_name(&self.preset, file, "preset") {
            return Err(bad(
                "preset",
                format!("{:?}", self.preset),
                &format!("not a plain name ({})", e.reason),
            ));
        }
        // The lower bound keeps the node count (duration / dt_max) to what a solve can allocate.
        if !(self.dt_max >= 1e-3 && self.dt_max <= 0.05) {
            return Err(bad(
                "dt_max",
                self.dt_max.to_string(),
                "must be in [0.001, 0.05] s",
            ));
        }
        if !(1..=1_000_000).contains(&self.max_iter) {
            return Err(bad(
                "max_iter",
                self.max_iter.to_string(),
                "must be in [1, 1000000]",
            ));
        }
        for (joint, [lo, hi]) in &self.joint_range_deg {
            if !(lo.is_finite() && hi.is_finite() && lo < hi && *lo >= -360.0 && *hi <= 360.0) {
                return Err(bad(
                    &format!("joint_range_deg.{joint}"),
                    format!("[{lo}, {hi}]"),
                    "must be finite degrees, lower < upper, within [-360, 360]",
                ));
            }
        }
        if !(self.baumgarte.iter().all(|g| *g >= 0.0 && g.is_finite())) {
            return Err(bad(
                "baumgarte",
                format!("{:?}", self.baumgarte),
                "gains must be ≥ 0",
            ));
        }
        if !(self.mu > 0.0 && self.mu.is_finite()) {
            return Err(bad("mu", self.mu.to_string(), "must be positive"));
        }
        let [wh, wt] = self.sole_half_width;
        if !(self.cop_margin >= 0.0
            && wh > self.cop_margin
            && wt > self.cop_margin
            && wt < 0.2
            && wh < 0.2)
        {
            return Err(bad(
                "sole_half_width",
                format!(
                    "{:?} (cop_margin {})",
                    self.sole_half_width, self.cop_margin
                ),
                "half-widths must exceed the CoP margin ≥ 0 and be below 0.2 m",
            ));
        }
        for (n, v) in [
            ("cop_toe_margin", self.cop_toe_margin),
            ("torsion", self.torsion),
            ("friction_smoothing", self.friction_smoothing),
            ("ground_smoothing", self.ground_smoothing),
            ("limit_smoothing", self.limit_smoothing),
        ] {
            if !(v >= 0.0 && v.is_finite()) {
                return Err(bad(n, v.to_string(), "must be finite and ≥ 0"));
            }
        }
        if !(3..=64).contains(&self.cone_facets) {
            return Err(bad(
                "cone_facets",
                self.cone_facets.to_string(),
                "must be in [3, 64]",
            ));
        }
        if !(self.clearance >= 0.0 && self.clearance < 0.2) {
            return Err(bad(
                "clearance",
                self.clearance.to_string(),
                "must be in [0, 0.2) m",
            ));
        }
        if !(self.knee_impact_gain_deg_per_bw.is_finite()
            && self.knee_impact_gain_deg_per_bw.abs() <= 90.0)
        {
            return Err(bad(
                "knee_impact_gain_deg_per_bw",
                self.knee_impact_gain_deg_per_bw.to_string(),
                "must be finite, within [-90, 90] degrees per body weight",
            ));
        }
        self.check_force_terms(file)?;
        self.check_moment_caps(file)?;
        if !(self.periodic_velocity_scale >= 0.0 && self.periodic_velocity_scale <= 1e6) {
            return Err(bad(
                "periodic_velocity_scale",
                self.periodic_velocity_scale.to_string(),
                "must be in [0, 1e6]",
            ));
        }
        if !(self.velocity_limit > 0.0 && self.velocity_limit.is_finite()) {
            return Err(bad(
                "velocity_limit",
                self.velocity_limit.to_string(),
                "must be finite and positive",
            ));
        }
        if !(self.cop_toe_margin < 0.2) {
            return Err(bad(
                "cop_toe_margin",
                self.cop_toe_margin.to_string(),
                "must be below 0.2 m",
            ));
        }
        if !(self.th_stop > 0.0 && self.th_stop.is_finite()) {
            return Err(bad("th_stop", self.th_stop.to_string(), "must be positive"));
        }
        // Every weight, by its name in the file: a new weight is checked without an edit here.
        let weights = serde_json::to_value(&self.weights).unwrap_or_default();
        for (n, v) in weights.as_object().into_iter().flatten() {
            let v = v.as_f64().unwrap_or(f64::NAN);
            if !(v >= 0.0 && v.is_finite()) {
                return Err(bad(
                    &format!("weights.{n}"),
                    v.to_string(),
                    "must be finite and ≥ 0",
                ));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_built_in_presets_parse_check_and_differ_where_documented() {
        let paper = ProblemConfig::builtin("paper").unwrap();
        let physical = ProblemConfig::builtin("physical").unwrap();
        assert_eq!(
            (paper.preset.as_str(), physical.preset.as_str()),
            ("paper", "physical")
        );
        assert!(!paper.friction_cone && physical.friction_cone && physical.force_regularization);
        assert_eq!(
            (paper.weights.posture, physical.weights.posture),
            (0.1, 1.0)
        );
        assert_eq!(physical.joint_range_deg["knee_angle_r"], [-180.0, 0.0]);
        assert!(paper.joint_range_deg.is_empty());
        assert_eq!(ProblemConfig::default(), physical);
    }

    #[test]
    fn a_problem_table_overrides_single_fields_and_weights_one_by_one() {
        let physical = ProblemConfig::builtin("physical").unwrap();
        let t: toml::Table = toml::from_str("clearance = 0.03\n[weights]\ncom = 1.0\n").unwrap();
        let c = physical.overlaid(&t, "g.toml").unwrap();
        assert_eq!((c.clearance, c.weights.com), (0.03, 1.0));
        assert_eq!(c.weights.posture, physical.weights.posture);
        // A table other than `weights` is replaced as a whole.
        let t: toml::Table =
            toml::from_str("[joint_range_deg]\nhip_flexion_r = [-30.0, 100.0]\n").unwrap();
        let c = physical.overlaid(&t, "g.toml").unwrap();
        assert_eq!(c.joint_range_deg.len(), 1);
        // A field the serialized configuration leaves out at its default is still a setting.
        let t: toml::Table = toml::from_str("passive_joint_gains = true\n").unwrap();
        assert!(physical.overlaid(&t, "g.toml").unwrap().passive_joint_gains);
    }

    #[test]
    fn bad_layers_are_refused_naming_the_file_and_field() {
        let physical = ProblemConfig::builtin("physical").unwrap();
        for (table, needle) in [
            ("nonsense = 1\n", "problem.nonsense"),
            ("[weights]\nslip = 1.0\n", "problem.weights.slip"),
            ("preset = \"paper\"\n", "problem.preset"),
            ("clearance = \"high\"\n", "clearance"),
            ("th_stop = nan\n", "problem.th_stop"),
            ("th_stop = inf\n", "problem.th_stop"),
            ("dt_max = 1e-9\n", "problem.dt_max"),
            ("dt_max = nan\n", "problem.dt_max"),
            ("max_iter = 0\n", "problem.max_iter"),
            ("mu = inf\n", "problem.mu"),
            ("velocity_limit = inf\n", "problem.velocity_limit"),
            ("cone_facets = 100000000000\n", "problem.cone_facets"),
            ("clearance = nan\n", "problem.clearance"),
            ("baumgarte = [nan, 1.0]\n", "problem.baumgarte"),
            ("torsion = -inf\n", "problem.torsion"),
            ("[weights]\ncom = nan\n", "problem.weights.com"),
            (
                "[joint_range_deg]\nknee_angle_r = [nan, 0.0]\n",
                "problem.joint_range_deg.knee_angle_r",
            ),
            (
                "[joint_range_deg]\nknee_angle_r = [10.0, 0.0]\n",
                "problem.joint_range_deg.knee_angle_r",
            ),
        ] {
            let t: toml::Table = toml::from_str(table).unwrap();
            let e = physical.overlaid(&t, "g.toml").unwrap_err().to_string();
            assert!(e.contains("g.toml") && e.contains(needle), "{table}: {e}");
        }
        // A preset file must set every field.
        let (_, text) = PRESETS[0];
        let partial: String = text
            .lines()
            .filter(|l| !l.starts_with("mu ="))
            .collect::<Vec<_>>()
            .join("\n");
        let e = ProblemConfig::from_preset_text(&partial, "mine.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("mine.toml") && e.contains("mu"), "{e}");
        // A preset's values are checked.
        let bad = text.replace("com = 17e3", "com = -1.0");
        let e = ProblemConfig::from_preset_text(&bad, "mine.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("problem.weights.com") && e.contains("-1"), "{e}");
        let e = ProblemConfig::preset("no/such/preset.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("no/such/preset.toml"), "{e}");
    }
}
