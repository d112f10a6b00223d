//! The paper's gait optimal-control problem (Boukheddimi et al. 2020, Sec. III and eq. 4–5) built from a gait
//! pattern scaled to a subject.
//!
//! # Nodes
//! Phase `p` of duration `T_p` gets `n_p = ⌈T_p / dt_max⌉` nodes of `dt_p = T_p / n_p` (≤ `dt_max`, 10 ms by
//! default); semi-implicit Euler. The terminal node is the state at the end of phase 8; its costs are
//! weighed like a running node's (× the last interval's time step, `terminal_dt`).
//!
//! # Contacts
//! Each phase's contacts (3D heel/toe points, 6D soles) are rigid (KKT), stabilized by Baumgarte gains
//! `[Kp, Kd]` (default `[100, 20]`, critically damped at 10 rad/s) towards the placement the pattern gives them
//! when they are created: on the floor, flat soles. Velocity damping alone lets a loaded heel sink by centimetres.
//! No impulse at heel strike by default: the landing foot is brought to rest by the toe-velocity cost of the last
//! node of each half cycle, and a rigid impulse would only add a discontinuity the MuJoCo replay does not have
//! either (its contacts are soft).
//!
//! # Costs of a node at time `t` in phase `p` (fraction `s = (t − t_p) / T_p` of the phase)
//! - `com` (17e3): CoM towards `c_p(s) = (1 − s)·c_{p−1} + s·c_p`, the phase-end targets interpolated linearly
//!   from the phase start (a constant phase-end target drags the CoM ahead of the feet);
//! - `swing_heel`, `swing_toe` (1e3): the swing foot's heel and toe points that are not in contact, towards their
//!   phase-end targets interpolated the same way (start: the previous phase's target of the same foot, or the
//!   point's position in the previous phase-end posture);
//! - `ground_<point>` (50e3): a quadratic barrier `z ≥ 0` on every heel and toe point not in contact (both feet);
//!   for the swing toe in the flexing phase `z ≥ clearance` (1.5 cm, `physical` 2 cm, ramped in over the phase's
//!   first quarter):
//!   the phase-end targets alone let the toe skim the floor at mid-swing;
//! - `toe_velocity` (1e5): the swing toe's linear velocity at the last node of each half cycle (phases 4 and 8),
//!   so that the foot lands at rest;
//! - `torque` (1e-3): `‖u‖²`;
//! - `posture` (0.1, `physical` 1; 10 at the last node of each half cycle and the terminal node):
//!   `x ⊖ (q_p, 0)` with the phase-end posture `q_p` (or the mid-phase one before the phase's midpoint), base
//!   translation excluded (`physical`: the base's linear velocity too, `posture_base_velocity`), the
//!   trunk's rows (pelvis orientation, lumbar joints) × `posture_trunk` (10: at 1 the trunk pitches by 20–35°
//!   to balance, where people keep it within about 5°). The velocities are part of the residual: a posture
//!   cost on `q` alone leaves the light distal segments free to swing through their whole range. Their
//!   reference is zero in `paper`; in `physical` (`posture_rates`) it is the constant rate from the previous
//!   knot to the next (`(q_next ⊖ q_prev) / Δt`, from the discrete targets alone; zero at the last node of each
//!   half cycle): a zero rate brakes every joint towards rest, and the physical knees swung through 36–47°
//!   where OLI's go through 59–62° (with the knot rates 55–63° over the nine subjects). In `physical`
//!   (`pattern_rates`) that rate is shaped by the trial's velocities at the knots (`target.v`, `mid.v`), linear
//!   between knots and keeping the knot-to-knot mean: the right ankle's ROM goes from 28° to 32.5°. In
//!   `physical` (`joint_peaks`) each joint's second knot of a phase is its own peak in the trial
//!   (`phases.peaks`) rather than its angle halfway through: peak plantarflexion and peak knee flexion fall at
//!   different instants of a phase; the base orientation keeps the mid-phase knot;
//! - `joint_limits` (1e3): a quadratic barrier keeping the joint angles inside the model's limits (narrowed by
//!   `joint_range_deg`: `physical` stops the knees at full extension, where the model allows 20° beyond) and
//!   the joint rates within `velocity_limit`;
//! - `ground_<frame>_medial`, `ground_<frame>_lateral` (`physical` only, `foot_edges`; weight `ground`): on a
//!   foot standing on its heel or toe point alone, the point's medial and lateral edges (± the sole half-width
//!   along the frame's y axis) stay above the floor, so that the foot pivots on its forefoot or heel without
//!   rolling over (a point contact leaves the roll free, a foot does not);
//! - `landing_<frame>`, `landing_velocity_<frame>` (1e4 each; `physical` 1e6 and 1e3; not in the paper):
//!   at the node that creates a contact
//!   (and at the terminal node for the next cycle's foot flat), the frame's placement towards its contact
//!   reference and its velocity towards zero. Without an impulse model a rigid contact created away from its
//!   reference or while moving is pulled there by the Baumgarte terms alone, which drags a landing foot through
//!   the floor by several centimetres;
//! - `drift_<frame>` (`physical` only, 3e3; not in the paper): every active heel and toe contact point
//!   towards its reference (soles too if `drift_on_soles`). Baumgarte stabilization acts on accelerations; between the discrete steps a foot
//!   turning fast about a point contact (the trailing heel rising off its toe) let that toe sink 30–40 mm
//!   under the floor, which no soft-contact replay can follow;
//! - preset `physical` only: `friction_<frame>` (10): a barrier on the inscribed linearized Coulomb cone
//!   (μ = 0.7, 8 facets, unilateral row; about the world vertical for heel and toe points) and, for the soles,
//!   the centre of pressure inside the foot's outline (a trapezoid through the heel and toe points, 2.5 cm
//!   half-width at the heel and 4 cm at the metatarsal heads, 5 mm margin); `force_<frame>` (1e-6): `‖λ‖²`, which shares the load between
//!   contacts instead of letting one pull on the floor.
//!
//! # Smoothed barriers
//! The optimum rides some of its inequalities (a trailing toe's force held at zero rather than pulling, a
//! swing point at its clearance, a joint at its limit). On the quadratic barrier's kink the Gauss–Newton
//! model switches on and off between iterations and FDDP crawls (s01 physical: stop 5e-2 after 500
//! iterations; paper: 4 of 9 subjects short of 1e-9 after 1000). The barriers are therefore smoothed
//! (`SmoothBarrier`, a softplus over a width δ: friction 1 N, ground 1 mm, joint limits 0.01 rad), identical
//! to the paper's quadratic barriers a few δ away from the bound; the minimizer sits a few δ inside it.
//!
//! Torque limits (from `models/torque_limits.toml`, scaled by body mass) are the control bounds of Box-FDDP.
//!
//! # Initial state
//! The pattern's initial state, its base shifted onto phase 1's contacts, then its configuration moved (least
//! change, damped Gauss–Newton) so that phase 1's contacts hold exactly: the pattern's posture played on another
//! body leaves the stance sole a few degrees off flat. Phase 1's contact references are those frames put on the
//! floor; later contacts take over from the previous ones (a toe from its flat sole, a sole from its heel), so a
//! foot's references stay consistent with its geometry.
//!
//! # Initial guess
//! From the pattern alone: the postures at the phase boundaries (the initial posture, then each phase-end
//! target) interpolated on the manifold, each node's base shifted so that its phase's contact points sit on
//! their placements on average; velocities by finite differences; quasi-static torques.

use std::sync::Arc;

use nalgebra::{DVector, Vector3};
use serde::{Deserialize, Serialize};
use thiserror::Error;

use super::pattern::{GaitPattern, PatternError, PhaseKind};
use super::trajectory::Trajectory;
use crate::algorithms::configuration::{difference, integrate};
use crate::algorithms::contact::{ContactKind, RigidContact};
use crate::algorithms::{
    ReferenceFrame, center_of_mass, forward_kinematics, update_frame_placements,
};
use crate::multibody::{Data, Model};
use crate::ocp::contact_fwd::{DifferentialContactFwdDynamics, NamedContact};
use crate::ocp::costs::residuals::{
    MotionPart, ResidualComPosition, ResidualContactForce, ResidualContactFrictionCone,
    ResidualControl, ResidualFramePlacement, ResidualFrameTranslation, ResidualFrameVelocity,
    ResidualState,
};
use crate::ocp::costs::{Activation, CostSum};
use crate::ocp::integrated::IntegratedActionModel;
use crate::ocp::{ActionModel, ShootingProblem, State};
use crate::solvers::{Settings, SolverKind};
use crate::spatial::{Motion, SE3, quat_to_matrix};

/// Which problem.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Preset {
    /// The paper as written: bilateral rigid contacts, no force costs.
    #[default]
    Paper,
    /// The paper plus unilateral contacts, a friction cone and a small force regularization (its future work).
    Physical,
}

impl Preset {
    /// The name used on the command line and in files.
    pub fn name(self) -> &'static str {
        match self {
            Preset::Paper => "paper",
            Preset::Physical => "physical",
        }
    }
}

/// Cost weights (see the module docs).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Weights {
    /// CoM tracking.
    pub com: f64,
    /// Swing heel and toe tracking.
    pub swing: f64,
    /// Ground barrier on the points not in contact.
    pub ground: f64,
    /// Swing-toe velocity at the last node of each half cycle.
    pub toe_velocity: f64,
    /// Torque regularization.
    pub torque: f64,
    /// Posture (and velocity) towards the phase-end posture. Unset: 0.1 for `paper`; 1 for `physical`, whose
    /// knots are the OLI trial's: at 0.3 the nine plans cut the knots' excursions (knee R 55° where the
    /// knots span 60°) and matched 5 of Table I's 12 OLI rows within 5°, at 1 they match 8 (0.6: 7, 2: 8 but
    /// two replays not feasible), in 19–24 iterations, every MuJoCo replay still feasible.
    pub posture: Option<f64>,
    /// Posture at the last node of each half cycle and the terminal node.
    pub posture_end: f64,
    /// Multiplier of the velocity rows of the posture residual (towards zero joint rates).
    pub posture_velocity: f64,
    /// Multiplier of the posture weights of the base's linear velocity rows (the posture residual's target
    /// velocity is zero, and a walking body's is not). Unset: 1 for `paper` (as the converged Crocoddyl
    /// problem had it); 0 for `physical`, where the 10-fold posture weight at the last node of each half cycle
    /// otherwise asks the walker to stop there: the heel strikes braked the body with 4.5–6.5 body weights.
    pub posture_base_velocity: Option<f64>,
    /// Multiplier of the posture weights of the trunk (pelvis orientation and lumbar joints, angles and rates).
    /// Not in the paper: at 1 the trunk pitches by 20–35° to balance, where people keep it within 5°.
    pub posture_trunk: f64,
    /// Joint position and velocity limits (quadratic barrier).
    pub joint_limits: f64,
    /// Placement and velocity of a contact frame at the node that creates its contact (not in the paper: it
    /// makes the rigid contacts start where their Baumgarte reference is, at rest).
    pub landing: Option<f64>,
    /// Velocity of a contact frame at the node that creates its contact (not in the paper; see
    /// [`ProblemConfig::landing_weights`]). Lighter than the placement (1e2 vs 1e4) landed s01's left heel
    /// higher, 17 mm above the floor instead of 9.
    pub landing_velocity: Option<f64>,
    /// Yaw rate of a foot that stands on its heel or toe alone (a point contact leaves the foot free to spin
    /// about the vertical; a real heel or forefoot does not). Not in the paper.
    pub pivot: f64,
    /// Placement of every active contact frame towards its reference (not in the paper: the Baumgarte terms
    /// act on accelerations, and a fast-turning foot drifts off its contact between the discrete steps).
    /// Unset: 0 for `paper` (at 1e3, 4 of 9 paper solves did not converge in 1000 iterations), 3e3 for
    /// `physical` (1e4 kept 5 of 9 from converging).
    pub contact_drift: Option<f64>,
    /// Friction cone barrier (preset `physical`).
    pub friction: f64,
    /// Contact force regularization (preset `physical`).
    pub contact_force: f64,
}

impl Default for Weights {
    fn default() -> Self {
        Weights {
            com: 17e3,
            swing: 1e3,
            ground: 50e3,
            toe_velocity: 1e5,
            torque: 1e-3,
            posture: None,
            posture_end: 10.0,
            posture_trunk: 10.0,
            posture_velocity: 1.0,
            posture_base_velocity: None,
            joint_limits: 1e3,
            landing: None,
            landing_velocity: None,
            pivot: 10.0,
            contact_drift: None,
            friction: 10.0,
            contact_force: 1e-6,
        }
    }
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
    fn apply(self, trial: Vector3<f64>, model: impl FnOnce() -> Vector3<f64>) -> Vector3<f64> {
        match self {
            ComFromPosture::None => trial,
            ComFromPosture::Height => Vector3::new(trial.x, trial.y, model().z),
            ComFromPosture::All => model(),
        }
    }
}

/// Everything that defines the problem besides the pattern and the model (the `[problem]` table of a gait file,
/// all fields optional).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ProblemConfig {
    /// `paper` or `physical`.
    pub preset: Preset,
    /// Largest time step (s).
    pub dt_max: f64,
    /// Baumgarte gains `[Kp, Kd]` of every contact.
    pub baumgarte: [f64; 2],
    /// Friction coefficient (preset `physical`).
    pub mu: f64,
    /// Facets of the linearized friction cone.
    pub cone_facets: usize,
    /// Half-widths (m) of the sole at the heel point and at the metatarsal heads (toe point): the CoP of a
    /// flat foot (preset `physical`) stays inside this trapezoid. The same figures as the MuJoCo feet's
    /// `[contact.half_width]` in models/mujoco.toml (a test checks it); a ±4 cm box put the CoP outside the
    /// 2.5 cm heel and the replay's stance foot rolled over.
    pub sole_half_width: [f64; 2],
    /// Move each phase-end posture (least change of q) so that the phase's contacts and the ones the next
    /// phase creates sit exactly on their references, and each mid-phase posture onto its phase's contacts,
    /// before the CoM and posture targets are taken from them: the trial's posture on this body left the
    /// landing heel a centimetre above the floor with the stance toe on it. Unset: on for `physical` (with its
    /// landing weights all nine converge in 150–329 iterations instead of 166–966), off for `paper`.
    pub consistent_targets: Option<bool>,
    /// Keep a foot that stands on its heel or toe point alone from rolling: a ground barrier (weight `ground`)
    /// on the point's medial and lateral edges, `sole_half_width` to either side along the frame's y axis.
    /// A point contact leaves the roll free, and the optimizer used it (s01's right foot rolled 12° on its toe,
    /// its medial edge 9 mm under the floor), where a real forefoot, and the replay's three spheres, cannot.
    /// Unset: on for `physical`, off for `paper`.
    pub foot_edges: Option<bool>,
    /// Weigh the terminal node like a running node: its costs × the last interval's time step. A terminal cost
    /// is not multiplied by a time step (Crocoddyl's convention), so the end of the cycle's posture (10, on the
    /// joint rates too), landing and toe-velocity costs weighed about 100 times their first-half-cycle
    /// counterparts: the plan braked into the last heel strike (4.5 body weights in one node), after a
    /// near-ballistic phase 7 on an unloaded trailing toe. With it, the paper's "10 on the last node of each
    /// half cycle" means the same at both ends. Unset: on (both presets; off, the paper preset converged for 7
    /// of 9 subjects in 168–1000 iterations, on for 9 of 9 in 33–45).
    pub terminal_dt: Option<bool>,
    /// Whether the drift cost also holds the flat (6D) soles, not only heel and toe points (off: the soles'
    /// Baumgarte terms keep them within millimetres, and the extra stiffness kept 3 of 9 paper solves from
    /// converging in 500 iterations).
    pub drift_on_soles: bool,
    /// Margin (m) of the CoP inside the sole's outline.
    pub cop_margin: f64,
    /// Margin (m) of the CoP behind the toe line of a flat foot: a CoP on the metatarsal heads leaves the
    /// replayed foot balanced on its toe spheres, where it tips and yaws.
    pub cop_toe_margin: f64,
    /// Torsional friction of a flat foot: `|M_z| ≤ torsion · f_z` (m; 0: none).
    pub torsion: f64,
    /// Width (N) over which the friction-cone barrier's kink is smoothed (0: the plain quadratic barrier).
    /// A force the optimum keeps at zero (a trailing toe that would rather pull) makes the plain barrier
    /// switch on and off between iterations, and FDDP crawls.
    pub friction_smoothing: f64,
    /// Width (m) over which the ground barrier's kink is smoothed (0: the paper's quadratic barrier).
    /// Unset: 1 mm.
    pub ground_smoothing: Option<f64>,
    /// Width (rad, rad/s) over which the joint-limit barrier's kink is smoothed (0: quadratic barrier).
    /// Unset: 0.01.
    pub limit_smoothing: Option<f64>,
    /// Joint velocity limit (rad/s) of the velocity barrier.
    pub velocity_limit: f64,
    /// Narrower ranges (degrees, `[lower, upper]`) than the model's for the joint-limit barrier, by joint
    /// name; each bound is clipped to the model's range. Unset: for `physical` the knees stop at full
    /// extension (`knee_angle_* ≤ 0°`: the LAAS model allows 20° of hyperextension, the OLI trial never goes
    /// past −3°, and before the terminal node was weighed like the others (`terminal_dt`) the optimizer locked
    /// the stance knee at +18°; with the other physical defaults s01's plan is the same either way); none for
    /// `paper`.
    pub joint_range_deg: Option<std::collections::BTreeMap<String, [f64; 2]>>,
    /// Smallest height of the swing toe above the floor in the flexing phase (m; the ground barrier's bound).
    /// Unset: 1.5 cm for `paper`, 2 cm for `physical` (with `pattern_rates` the swing ankle plantarflexes more
    /// after toe off and, at 1.5 cm, the nine plans cleared 1.11–1.28 cm, at 2 cm 1.49–1.68 cm).
    pub clearance: Option<f64>,
    /// Scale the pattern's positions by the subject model's leg length (hip centre above the sole, neutral
    /// pose) instead of its stature.
    pub scale_by_leg_length: bool,
    /// Which coordinates of the CoM targets come from this subject's model in the pattern's posture (its feet
    /// on their placements) rather than from the source trial: `none`, `height` or `all`. The scaled model
    /// carries its mass 2–4 cm higher than the trial's model in the same posture, and the trial's height
    /// makes it walk crouched.
    pub com_from_posture: ComFromPosture,
    /// Use the pattern's mid-phase figures (`phases.mid`) as a second knot of each phase's targets, posture and
    /// guess (not in the paper, which has phase-end targets only).
    pub mid_targets: bool,
    /// The rate reference of the posture residual: the constant rate that takes the posture from the previous
    /// knot (phase start or mid-phase posture) to the next one, their difference over the time between them,
    /// instead of zero (the last node of each half cycle keeps zero). Derived from the discrete targets alone.
    /// A zero reference brakes every joint towards rest: with it the physical plans swung the knees through
    /// 36–47° where OLI's go through 59–62°; with the knot rates 55–63° (nine subjects), and the replays slip
    /// less (stance slip 1.0–1.4 cm instead of 2.2–3.5 for eight of nine). Unset: on for `physical`, off for
    /// `paper` (the converged Crocoddyl problem had `x_ref = (q_ref, 0)`).
    pub posture_rates: Option<bool>,
    /// Take the rate reference of [`ProblemConfig::posture_rates`] from the pattern's knot velocities
    /// (`target.v`, `mid.v`: the source motion's velocity at each knot), linear in time between knots, instead
    /// of the constant knot-to-knot rate, and shifted so that its mean over each knot-to-knot segment is still that
    /// rate (unshifted, the velocities disagree with the knots wherever the trial moves between them, and s01's
    /// left subtalar ROM fell from 15° to 8°). Only with `posture_rates`. Unset: on for `physical` (a pattern
    /// without knot velocities is refused: extract it again or set `pattern_rates = false`). Nine `physical`
    /// subjects, with `clearance` 2 cm: right ankle ROM 28.1 → 32.5° (the paper's reference 34°), hip abduction
    /// 14.5/15.4 → 16.1/15.9°, the other Table I rows within 1°, replays feasible 9/9; with `posture_velocity = 2`
    /// hip abduction R 17.0° but stance slip up to 2.4 cm (s03 not feasible).
    pub pattern_rates: Option<bool>,
    /// Give each joint its own second knot in each phase: its peak (`phases.peaks`, the instant its angle is
    /// farthest from the line between its phase-start and phase-end angles) instead of the mid-phase posture's
    /// angle halfway through the phase; the base orientation keeps the mid-phase knot. The posture reference of a
    /// joint is then the peak angle before the peak instant and the phase-end angle after it, and its rate
    /// reference (`posture_rates`, `pattern_rates`) is taken over those segments. Not in the paper. Unset: on
    /// for `physical` (a pattern without peaks is refused: extract it again or set `joint_peaks = false`), off
    /// for `paper`. Nine `physical` subjects: right ankle ROM 31.2 → 35.0° (OLI 39.7°, the paper's reference
    /// 34°), left knee 60.2 → 61.5°, hip abduction R 18.1 → 19.1°; replays feasible 9/9.
    pub joint_peaks: Option<bool>,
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
    fn default() -> Self {
        ProblemConfig {
            preset: Preset::Paper,
            dt_max: 0.01,
            baumgarte: [100.0, 20.0],
            mu: 0.7,
            cone_facets: 8,
            friction_smoothing: 1.0,
            sole_half_width: [0.025, 0.04],
            cop_margin: 0.005,
            cop_toe_margin: 0.02,
            torsion: 0.01,
            drift_on_soles: false,
            consistent_targets: None,
            foot_edges: None,
            terminal_dt: None,
            ground_smoothing: None,
            limit_smoothing: None,
            velocity_limit: 20.0,
            joint_range_deg: None,
            clearance: None,
            mid_targets: true,
            posture_rates: None,
            pattern_rates: None,
            joint_peaks: None,
            scale_by_leg_length: true,
            com_from_posture: ComFromPosture::Height,
            weights: Weights::default(),
            solver: SolverKind::BoxFddp,
            max_iter: 1000,
            th_stop: 1e-9,
        }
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

    /// The landing placement and velocity weights in effect (unset: 1e4 and 1e4 for `paper`; 1e6 and 1e3 for
    /// `physical`, whose soft-floor replay needs the landing heel on the floor: 1e4 left it 9 mm up, 1e5 8 mm,
    /// 1e6 less than 5 mm; with the physical preset's other defaults 1e6 converges as fast as 1e5).
    pub fn landing_weights(&self) -> (f64, f64) {
        let (p, v) = match self.preset {
            Preset::Paper => (1e4, 1e4),
            Preset::Physical => (1e6, 1e3),
        };
        (
            self.weights.landing.unwrap_or(p),
            self.weights.landing_velocity.unwrap_or(v),
        )
    }

    /// Whether the targets are made consistent with the contacts (unset: `physical` only).
    pub fn targets_consistent(&self) -> bool {
        self.consistent_targets
            .unwrap_or(self.preset == Preset::Physical)
    }

    /// The multiplier of [`Weights::posture_base_velocity`] in effect.
    pub fn posture_base_velocity(&self) -> f64 {
        self.weights
            .posture_base_velocity
            .unwrap_or(match self.preset {
                Preset::Paper => 1.0,
                Preset::Physical => 0.0,
            })
    }

    /// The posture weight in effect ([`Weights::posture`]).
    pub fn posture_weight(&self) -> f64 {
        self.weights.posture.unwrap_or(match self.preset {
            Preset::Paper => 0.1,
            Preset::Physical => 1.0,
        })
    }

    /// The joint ranges of [`ProblemConfig::joint_range_deg`] in effect.
    pub fn joint_ranges(&self) -> std::collections::BTreeMap<String, [f64; 2]> {
        match (&self.joint_range_deg, self.preset) {
            (Some(r), _) => r.clone(),
            (None, Preset::Physical) => ["knee_angle_r", "knee_angle_l"]
                .iter()
                .map(|n| (n.to_string(), [-180.0, 0.0]))
                .collect(),
            (None, Preset::Paper) => Default::default(),
        }
    }

    /// Whether [`ProblemConfig::terminal_dt`] is in effect.
    pub fn terminal_scaled(&self) -> bool {
        self.terminal_dt.unwrap_or(true)
    }

    /// Whether [`ProblemConfig::posture_rates`] is in effect.
    pub fn posture_rates_on(&self) -> bool {
        self.posture_rates
            .unwrap_or(self.preset == Preset::Physical)
    }

    /// Whether [`ProblemConfig::pattern_rates`] is in effect (it shapes the rates of `posture_rates`).
    pub fn pattern_rates_on(&self) -> bool {
        self.pattern_rates
            .unwrap_or(self.preset == Preset::Physical)
            && self.posture_rates_on()
    }

    /// Whether [`ProblemConfig::joint_peaks`] is in effect.
    pub fn joint_peaks_on(&self) -> bool {
        self.joint_peaks.unwrap_or(self.preset == Preset::Physical)
    }

    /// The swing toe's clearance bound in effect ([`ProblemConfig::clearance`]).
    pub fn clearance_bound(&self) -> f64 {
        self.clearance.unwrap_or(match self.preset {
            Preset::Paper => 0.015,
            Preset::Physical => 0.02,
        })
    }

    /// Whether the edge barriers of [`ProblemConfig::foot_edges`] are in effect.
    pub fn foot_edges_on(&self) -> bool {
        self.foot_edges.unwrap_or(self.preset == Preset::Physical)
    }

    /// This configuration with every preset-dependent default written out (what `problem.json` records, so the
    /// file rebuilds the problem without knowing the presets).
    pub fn resolved(&self) -> ProblemConfig {
        let mut c = self.clone();
        let (landing, landing_velocity) = self.landing_weights();
        c.weights.landing = Some(landing);
        c.weights.landing_velocity = Some(landing_velocity);
        c.weights.contact_drift = Some(self.drift_weight());
        c.consistent_targets = Some(self.targets_consistent());
        c.foot_edges = Some(self.foot_edges_on());
        c.posture_rates = Some(self.posture_rates_on());
        c.pattern_rates = Some(self.pattern_rates_on());
        c.joint_peaks = Some(self.joint_peaks_on());
        c.clearance = Some(self.clearance_bound());
        c.terminal_dt = Some(self.terminal_scaled());
        c.weights.posture = Some(self.posture_weight());
        c.weights.posture_base_velocity = Some(self.posture_base_velocity());
        c.joint_range_deg = Some(self.joint_ranges());
        c.ground_smoothing = Some(self.ground_delta());
        c.limit_smoothing = Some(self.limit_delta());
        c
    }

    /// The contact-drift weight in effect.
    pub fn drift_weight(&self) -> f64 {
        self.weights.contact_drift.unwrap_or(match self.preset {
            Preset::Paper => 0.0,
            Preset::Physical => 3e3,
        })
    }

    /// The ground barrier's smoothing width (m) in effect.
    pub fn ground_delta(&self) -> f64 {
        self.ground_smoothing.unwrap_or(1e-3)
    }

    /// The joint-limit barrier's smoothing width in effect.
    pub fn limit_delta(&self) -> f64 {
        self.limit_smoothing.unwrap_or(1e-2)
    }

    fn check(&self, file: &str) -> Result<(), GaitProblemError> {
        let bad = |field: &str, value: String, reason: &str| GaitProblemError::Invalid {
            file: file.into(),
            field: field.into(),
            value,
            reason: reason.into(),
        };
        if !(self.dt_max > 0.0 && self.dt_max <= 0.05) {
            return Err(bad(
                "problem.dt_max",
                self.dt_max.to_string(),
                "must be in (0, 0.05] s",
            ));
        }
        if !(self.baumgarte.iter().all(|g| *g >= 0.0 && g.is_finite())) {
            return Err(bad(
                "problem.baumgarte",
                format!("{:?}", self.baumgarte),
                "gains must be ≥ 0",
            ));
        }
        if !(self.mu > 0.0 && self.mu.is_finite()) {
            return Err(bad("problem.mu", self.mu.to_string(), "must be positive"));
        }
        let [wh, wt] = self.sole_half_width;
        if !(self.cop_margin >= 0.0
            && wh > self.cop_margin
            && wt > self.cop_margin
            && wt < 0.2
            && wh < 0.2)
        {
            return Err(bad(
                "problem.sole_half_width",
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
            ("ground_smoothing", self.ground_delta()),
            ("limit_smoothing", self.limit_delta()),
        ] {
            if !(v >= 0.0 && v.is_finite()) {
                return Err(bad(
                    &format!("problem.{n}"),
                    v.to_string(),
                    "must be finite and ≥ 0",
                ));
            }
        }
        if self.cone_facets < 3 {
            return Err(bad(
                "problem.cone_facets",
                self.cone_facets.to_string(),
                "needs at least 3",
            ));
        }
        if !(self.clearance_bound() >= 0.0 && self.clearance_bound() < 0.2) {
            return Err(bad(
                "problem.clearance",
                self.clearance_bound().to_string(),
                "must be in [0, 0.2) m",
            ));
        }
        if !(self.velocity_limit > 0.0) {
            return Err(bad(
                "problem.velocity_limit",
                self.velocity_limit.to_string(),
                "must be positive",
            ));
        }
        let w = &self.weights;
        for (n, v) in [
            ("com", w.com),
            ("swing", w.swing),
            ("ground", w.ground),
            ("toe_velocity", w.toe_velocity),
            ("torque", w.torque),
            ("posture", self.posture_weight()),
            ("posture_end", w.posture_end),
            ("posture_trunk", w.posture_trunk),
            ("posture_velocity", w.posture_velocity),
            ("posture_base_velocity", self.posture_base_velocity()),
            ("joint_limits", w.joint_limits),
            ("landing", self.landing_weights().0),
            ("landing_velocity", self.landing_weights().1),
            ("pivot", w.pivot),
            ("contact_drift", self.drift_weight()),
            ("friction", w.friction),
            ("contact_force", w.contact_force),
        ] {
            if !(v >= 0.0 && v.is_finite()) {
                return Err(bad(
                    &format!("problem.weights.{n}"),
                    v.to_string(),
                    "must be finite and ≥ 0",
                ));
            }
        }
        Ok(())
    }
}

/// Errors while building the problem.
#[derive(Debug, Error)]
pub enum GaitProblemError {
    /// The pattern is invalid.
    #[error(transparent)]
    Pattern(#[from] PatternError),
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

/// What a node is.
#[derive(Clone, Debug, Serialize)]
pub struct NodeInfo {
    /// Time at the node (s).
    pub time: f64,
    /// Its time step (s; 0 for the terminal node).
    pub dt: f64,
    /// Phase index (0-based).
    pub phase: usize,
    /// Active contacts `(frame, kind)`.
    pub contacts: Vec<(String, ContactKind)>,
}

/// One joint moved by the contact fit of a knot posture.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct JointShift {
    /// The joint (model name).
    pub joint: String,
    /// Its angle in the pattern (deg).
    pub pattern_deg: f64,
    /// Its angle once the posture is on its contacts (deg).
    pub fitted_deg: f64,
}

/// A knot posture of a phase, in time order.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Serialize)]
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

/// How far the contact fit ([`make_consistent`]) moved one of the pattern's knot postures: the trial's
/// posture played on a rigid foot laid flat (or on its points) is not quite on the floor, and the least
/// change that puts it there lands mostly on the ankle, subtalar and hip angles.
#[derive(Clone, Debug, PartialEq, Serialize)]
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
    fn new(
        m: &Model,
        (phase, phase_name): (usize, &str),
        knot: Knot,
        raw: &DVector<f64>,
        fitted: &DVector<f64>,
    ) -> Self {
        let d = difference(m, raw, fitted);
        let names = super::model_joint_names(m);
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

/// The built problem with its guess and what is needed to describe and export it.
pub struct GaitProblem {
    /// The model.
    pub model: Arc<Model>,
    /// The pattern (as scaled for the subject).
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
}

fn describe_activation(a: &Activation) -> serde_json::Value {
    let finite = |v: &DVector<f64>| -> Vec<Option<f64>> {
        v.iter()
            .map(|x| if x.is_finite() { Some(*x) } else { None })
            .collect()
    };
    match a {
        Activation::Quadratic => serde_json::json!({ "kind": "quadratic" }),
        Activation::WeightedQuadratic(w) => {
            serde_json::json!({ "kind": "weighted_quadratic", "weights": w.as_slice() })
        }
        Activation::QuadraticBarrier { lb, ub } => serde_json::json!({
            "kind": "quadratic_barrier",
            "lower": finite(lb),
            "upper": finite(ub),
            "note": "null bounds are infinite",
        }),
        Activation::SmoothBarrier { lb, ub, delta } => serde_json::json!({
            "kind": "smooth_barrier",
            "lower": finite(lb),
            "upper": finite(ub),
            "delta": delta,
            "note": "0.5 * sum((delta * softplus((r - ub) / delta))^2 + (delta * softplus((lb - r) / delta))^2); null bounds are infinite",
        }),
    }
}

fn describe_costs(c: &CostSum) -> serde_json::Value {
    serde_json::Value::Array(
        c.items
            .iter()
            .map(|it| {
                serde_json::json!({
                    "name": it.name,
                    "weight": it.weight,
                    "activation": describe_activation(&it.activation),
                    "residual": it.residual.describe(),
                })
            })
            .collect(),
    )
}

impl GaitProblem {
    /// Names of the active contact frames at each node (N + 1).
    pub fn contacts_per_node(&self) -> Vec<Vec<String>> {
        self.nodes
            .iter()
            .map(|n| n.contacts.iter().map(|(f, _)| f.clone()).collect())
            .collect()
    }

    /// The solution as a [`Trajectory`]: evaluates the problem at `(xs, us)` for the contact forces.
    pub fn trajectory(&mut self, xs: &[DVector<f64>], us: &[DVector<f64>]) -> Trajectory {
        let m = self.model.clone();
        let m = &*m;
        self.problem.calc(xs, us);
        let order = ["sole_r", "sole_l", "heel_r", "toe_r", "heel_l", "toe_l"];
        let mut frames: Vec<(String, ContactKind)> = Vec::new();
        for name in order {
            if let Some(k) = self
                .nodes
                .iter()
                .flat_map(|n| n.contacts.iter())
                .find(|(f, _)| f == name)
                .map(|(_, k)| *k)
            {
                frames.push((name.to_string(), k));
            }
        }
        let extra: Vec<(String, ContactKind)> = self
            .nodes
            .iter()
            .flat_map(|n| n.contacts.iter().cloned())
            .filter(|(f, _)| !order.contains(&f.as_str()))
            .collect();
        for e in extra {
            if !frames.iter().any(|(f, _)| *f == e.0) {
                frames.push(e);
            }
        }
        let horizon = self.nodes.len() - 1;
        let mut data = Data::new(m);
        let point_frames: Vec<usize> = POINTS
            .iter()
            .map(|p| m.frame_id(p).expect("checked"))
            .collect();
        let mut t = Trajectory {
            joint_names: super::model_joint_names(m)
                .iter()
                .map(|s| s.to_string())
                .collect(),
            contact_frames: frames.clone(),
            time: Vec::with_capacity(horizon + 1),
            phase: Vec::with_capacity(horizon + 1),
            q: Vec::with_capacity(horizon + 1),
            v: Vec::with_capacity(horizon + 1),
            tau: Vec::with_capacity(horizon + 1),
            forces: Vec::with_capacity(horizon + 1),
            com: Vec::with_capacity(horizon + 1),
            feet: Vec::with_capacity(horizon + 1),
        };
        for k in 0..=horizon {
            let x = &xs[k];
            let q = x.rows(0, m.nq).into_owned();
            let (pts, com) = fk_points(m, &mut data, &q);
            t.time.push(self.nodes[k].time);
            t.phase.push(self.nodes[k].phase + 1);
            t.q.push(q);
            t.v.push(x.rows(m.nq, m.nv).into_owned());
            t.com.push(com);
            t.feet.push([0, 1, 2, 3].map(|i| pts[point_frames[i]]));
            let kk = k.min(horizon - 1);
            t.tau.push(us[kk].clone());
            let d = IntegratedActionModel::differential_data(&mut self.problem.running_data[kk]);
            let mut f = vec![[0.0; 6]; frames.len()];
            for (ci, (name, kind)) in self.nodes[kk].contacts.iter().enumerate() {
                let col = frames.iter().position(|(n, _)| n == name).expect("listed");
                let off = d.contact.offsets[ci];
                let rot = d.pin.o_mf[m.frame_id(name).expect("checked")].rotation;
                let lin = rot
                    * Vector3::new(
                        d.contact.lambda[off],
                        d.contact.lambda[off + 1],
                        d.contact.lambda[off + 2],
                    );
                f[col][..3].copy_from_slice(lin.as_slice());
                if *kind == ContactKind::Placement6D {
                    let ang = rot
                        * Vector3::new(
                            d.contact.lambda[off + 3],
                            d.contact.lambda[off + 4],
                            d.contact.lambda[off + 5],
                        );
                    f[col][3..].copy_from_slice(ang.as_slice());
                }
            }
            t.forces.push(f);
        }
        t
    }

    /// `problem.json`: everything needed to rebuild this exact problem elsewhere. `model` is the URDF path as the
    /// reader should resolve it (relative to the file).
    pub fn describe(
        &self,
        model: &str,
        settings: &Settings,
        kind: SolverKind,
    ) -> serde_json::Value {
        let m = &*self.model;
        let nodes: Vec<serde_json::Value> = self
            .nodes
            .iter()
            .enumerate()
            .map(|(k, n)| {
                let contacts: Vec<serde_json::Value> = self.phase_contact_refs(n.phase);
                serde_json::json!({
                    "index": k,
                    "time": n.time,
                    "dt": n.dt,
                    "terminal": k + 1 == self.nodes.len(),
                    "phase": n.phase + 1,
                    "phase_name": self.pattern.phases[n.phase].name,
                    "contacts": contacts,
                    "costs": self.node_costs[k],
                })
            })
            .collect();
        serde_json::json!({
            "format": 1,
            "model": model,
            "conventions": "Pinocchio: q = [x y z qx qy qz qw, joints in URDF order], v = [v w] of the pelvis in its own frame; \
                contacts: Baumgarte a_c = -Kp e - Kd v_c in the contact frame (LOCAL), e = log6(ref^-1 oMf) for 6D, \
                R^T (p - p_ref) for 3D; integrator: semi-implicit Euler; running costs are multiplied by dt",
            "nq": m.nq,
            "nv": m.nv,
            "nu": m.nu(),
            "joint_names": super::model_joint_names(m),
            "preset": self.config.preset.name(),
            "config": self.config.resolved(),
            "pattern": self.pattern.meta.name,
            "subject": self.pattern.meta.subject,
            "x0": self.problem.x0.as_slice(),
            "torque_limits": self.torque_limits.as_ref().map(|t| t.as_slice().to_vec()),
            "solver": { "kind": kind, "settings": settings },
            "knot_fit": self.knot_fits,
            "nodes": nodes,
        })
    }

    fn phase_contact_refs(&self, p: usize) -> Vec<serde_json::Value> {
        self.pattern.phases[p]
            .contacts
            .iter()
            .map(|c| {
                serde_json::json!({
                    "frame": c.frame,
                    "kind": c.kind,
                    "translation": c.translation,
                    "rotation_xyzw": c.rotation,
                    "baumgarte": self.config.baumgarte,
                })
            })
            .collect()
    }
}

/// The rate reference of `pattern_rates` at `u ∈ [0, 1)` of a knot-to-knot segment: linear in time from the
/// previous knot's velocity `va` to the next one's `vb`, shifted so that its mean over the segment is still the
/// knot-to-knot rate `mean`.
fn shaped_rate(mean: f64, va: f64, vb: f64, u: f64) -> f64 {
    mean + va * (0.5 - u) + vb * (u - 0.5)
}

/// A tracked foot point of a phase: its index in [`POINTS`], start, optional mid-phase knot and end targets.
type TrackedPoint = (usize, Vector3<f64>, Option<Vector3<f64>>, Vector3<f64>);

/// The contact frames of both feet, in the order of [`super::trajectory::FOOT_POINTS`].
const POINTS: [&str; 4] = ["heel_r", "toe_r", "heel_l", "toe_l"];

fn lerp(a: &Vector3<f64>, b: &Vector3<f64>, s: f64) -> Vector3<f64> {
    a * (1.0 - s) + b * s
}

/// Piecewise-linear in `s ∈ [0, 1]` through `a`, the optional knot `mid` at `f`, and `b`.
fn knots(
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

fn v3(a: &[f64; 3]) -> Vector3<f64> {
    Vector3::new(a[0], a[1], a[2])
}

/// Whether a foot point is held by the phase's contacts (its own 3D contact or its foot's 6D sole).
fn point_in_contact(point: &str, contacts: &[(String, ContactKind)]) -> bool {
    let side = &point[point.len() - 1..];
    contacts
        .iter()
        .any(|(f, _)| f == point || *f == format!("sole_{side}"))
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
    // Positions follow the subject's leg length rather than its stature: the scaled model's legs are not in
    // the source model's proportion to stature, and a CoM target scaled by stature alone makes it crouch.
    let leg_ratio = match super::leg_figures(m, file) {
        Ok((leg, _)) if config.scale_by_leg_length && leg > 0.0 => leg / pattern.meta.leg_length,
        _ => 1.0,
    };
    let scaled;
    let pattern = if (leg_ratio - 1.0).abs() > 1e-12 {
        scaled = rescale_positions(pattern, leg_ratio);
        &scaled
    } else {
        pattern
    };
    let bad = |field: String, value: String, reason: &str| GaitProblemError::Invalid {
        file: file.into(),
        field,
        value,
        reason: reason.into(),
    };
    let joints: Vec<&str> = super::model_joint_names(m);
    let frames: Vec<&str> = m.frames.iter().map(|f| f.name.as_str()).collect();
    pattern.check_names(&joints, &frames, file)?;
    for p in POINTS.iter().chain(["sole_r", "sole_l"].iter()) {
        if m.frame_id(p).is_none() {
            return Err(bad(
                "model".into(),
                m.name.clone(),
                &format!("has no contact frame '{p}'"),
            ));
        }
    }
    let perm = pattern.joint_permutation(&joints, file)?;
    let to_q = |pq: &[f64]| {
        let mut q = DVector::zeros(m.nq);
        q.rows_mut(0, 7).copy_from_slice(&pq[..7]);
        let n = (q.rows(3, 4)).norm();
        for i in 3..7 {
            q[i] /= n;
        }
        for (j, &k) in perm.iter().enumerate() {
            q[7 + j] = pq[7 + k];
        }
        q
    };
    let to_v = |pv: &[f64]| {
        let mut v = DVector::zeros(m.nv);
        v.rows_mut(0, 6).copy_from_slice(&pv[..6]);
        for (j, &k) in perm.iter().enumerate() {
            v[6 + j] = pv[6 + k];
        }
        v
    };
    if let Some(t) = &torque_limits
        && (t.len() != m.nu() || t.iter().any(|x| !(*x > 0.0)))
    {
        return Err(bad(
            "torque_limits".into(),
            format!("{} values", t.len()),
            "need one positive limit per joint",
        ));
    }
    // Phase boundaries and node layout.
    let np = pattern.phases.len();
    let mut nodes: Vec<NodeInfo> = Vec::new();
    let mut t0 = 0.0;
    let mut phase_nodes: Vec<(usize, usize)> = Vec::with_capacity(np);
    for (p, ph) in pattern.phases.iter().enumerate() {
        let n = ((ph.duration / config.dt_max) - 1e-9).ceil().max(1.0) as usize;
        let dt = ph.duration / n as f64;
        let contacts: Vec<(String, ContactKind)> = ph
            .contacts
            .iter()
            .map(|c| (c.frame.clone(), c.kind))
            .collect();
        phase_nodes.push((nodes.len(), n));
        for j in 0..n {
            nodes.push(NodeInfo {
                time: t0 + j as f64 * dt,
                dt,
                phase: p,
                contacts: contacts.clone(),
            });
        }
        t0 += ph.duration;
    }
    let last = pattern.phases.last().expect("validated: eight phases");
    nodes.push(NodeInfo {
        time: t0,
        dt: 0.0,
        phase: np - 1,
        contacts: last
            .contacts
            .iter()
            .map(|c| (c.frame.clone(), c.kind))
            .collect(),
    });
    let horizon = nodes.len() - 1;

    // Contact references: the pattern's placements.
    let contact_of = |ct: &super::pattern::ContactPlacement| -> NamedContact {
        let frame = m.frame_id(&ct.frame).expect("checked names");
        let r = ct.rotation;
        NamedContact {
            name: ct.frame.clone(),
            contact: RigidContact {
                kind: ct.kind,
                frame,
                reference: SE3::new(quat_to_matrix(r[0], r[1], r[2], r[3]), v3(&ct.translation)),
                gains: config.baumgarte,
            },
        }
    };
    let mut data = Data::new(m);
    // x0: the pattern's initial state, the base fitted to phase 1's contacts.
    let pattern_contacts: Vec<Vec<NamedContact>> = pattern
        .phases
        .iter()
        .map(|ph| ph.contacts.iter().map(&contact_of).collect())
        .collect();
    let mut q0 = to_q(&pattern.initial.q);
    fit_base(m, &mut data, &mut q0, &pattern_contacts[0]);
    let phase_contacts = contact_references(m, &mut data, &q0, &pattern_contacts);
    // The pattern's posture, played on another body, leaves its stance sole a few degrees off flat: make x0
    // satisfy phase 1's contacts exactly (least change of q), and its velocity too (contacts at rest).
    let mut v0 = to_v(&pattern.initial.v);
    // The velocity goes through a perfectly inelastic impulse on those contacts (the stance foot at rest): left
    // moving, the Baumgarte damping alone lets the flat foot roll 5° and its toe sink 1 cm.
    let q0_pattern = q0.clone();
    make_consistent(m, &mut data, &mut q0, &mut v0, &phase_contacts[0], true);
    let mut knot_fits = vec![KnotFit::new(
        m,
        (1, &pattern.phases[0].name),
        Knot::Start,
        &q0_pattern,
        &q0,
    )];
    // Phase-boundary postures (index p + 1 = end of phase p), base fitted to the phase's contacts and to those
    // the next phase creates: the landing foot is on the floor at the end of its swing, so the CoM target
    // taken from this posture lets the leg reach it (fitted to the stance contacts alone, the landing heel
    // hung 9 mm above the floor with the knee straight, and the plan landed it in the air).
    let mut boundary_q = vec![q0.clone()];
    for (p, ph) in pattern.phases.iter().enumerate() {
        let mut q = to_q(&ph.target.q);
        let mut fit: Vec<NamedContact> = phase_contacts[p].clone();
        if let Some(next) = phase_contacts.get(p + 1) {
            let created: Vec<NamedContact> = next
                .iter()
                .filter(|c| !fit.iter().any(|o| o.name == c.name))
                .cloned()
                .collect();
            fit.extend(created);
        }
        fit_base(m, &mut data, &mut q, &fit);
        if config.targets_consistent() {
            let raw = q.clone();
            let mut v = DVector::zeros(m.nv);
            make_consistent(m, &mut data, &mut q, &mut v, &fit, false);
            knot_fits.push(KnotFit::new(m, (p + 1, &ph.name), Knot::End, &raw, &q));
        }
        boundary_q.push(q);
    }
    // Mid-phase postures (None: no mid knot for that phase).
    let mut mid_q: Vec<Option<(f64, DVector<f64>)>> = Vec::with_capacity(np);
    for (p, ph) in pattern.phases.iter().enumerate() {
        mid_q.push(match (&ph.mid, config.mid_targets) {
            (Some(mid), true) => {
                let mut q = to_q(&mid.q);
                fit_base(m, &mut data, &mut q, &phase_contacts[p]);
                if config.targets_consistent() {
                    let raw = q.clone();
                    let mut v = DVector::zeros(m.nv);
                    make_consistent(m, &mut data, &mut q, &mut v, &phase_contacts[p], false);
                    knot_fits.push(KnotFit::new(m, (p + 1, &ph.name), Knot::Mid, &raw, &q));
                }
                Some((mid.fraction, q))
            }
            _ => None,
        });
    }
    // Each joint's peak knot per phase (`joint_peaks`), by model joint: where (fraction of the phase), the
    // peak angles and rates. The peaks are not fitted onto the contacts like
    // the postures: angles from different instants are no posture, and fitting them moved s01's stance ankle
    // from 19 to 34 degrees.
    struct Peaks {
        at: Vec<f64>,
        q: Vec<f64>,
        v: Vec<f64>,
    }
    let mut peaks: Vec<Option<Peaks>> = (0..np).map(|_| None).collect();
    if config.joint_peaks_on() {
        for (p, ph) in pattern.phases.iter().enumerate() {
            let pk = ph.peaks.as_ref().ok_or_else(|| {
                bad(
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
    for (i, q) in boundary_q.iter().enumerate() {
        if q.iter().any(|x| !x.is_finite()) {
            return Err(bad(
                format!("phases[{}].target.q", i.saturating_sub(1)),
                "NaN".into(),
                "is not finite",
            ));
        }
    }

    // Targets and their phase-start values.
    let (pts0, com0) = fk_points(m, &mut data, &q0);
    let point_frames: Vec<usize> = POINTS
        .iter()
        .map(|p| m.frame_id(p).expect("checked"))
        .collect();
    let mut com_start = com0;
    let mut point_start: Vec<Vector3<f64>> = point_frames.iter().map(|&f| pts0[f]).collect();
    struct PhaseTargets {
        com: (Vector3<f64>, Vector3<f64>),
        com_mid: Option<Vector3<f64>>,
        points: Vec<TrackedPoint>,
        posture_start: DVector<f64>,
        posture: DVector<f64>,
        mid: Option<(f64, DVector<f64>)>,
        // Velocities of `pattern_rates` at the phase's knots: start, mid-phase (when `mid` is set), end.
        rates: Option<Vec<DVector<f64>>>,
    }
    let pattern_rates = config.pattern_rates_on();
    let mut targets: Vec<PhaseTargets> = Vec::with_capacity(np);
    for (p, ph) in pattern.phases.iter().enumerate() {
        let tg = &ph.target;
        let com_end = config.com_from_posture.apply(v3(&tg.com), || {
            fk_points(m, &mut data, &boundary_q[p + 1]).1
        });
        // Reach check: the CoM target must be within the leg's reach of every contact of the phase.
        for c in &ph.contacts {
            let d = (com_end - v3(&c.translation)).norm();
            if d > pattern.meta.com_reach {
                return Err(bad(
                    format!("phases[{p}].target.com"),
                    format!("{:?}", tg.com),
                    &format!(
                        "is {d:.3} m from the contact {} placement, beyond the leg's reach {:.3} m",
                        c.frame, pattern.meta.com_reach
                    ),
                ));
            }
        }
        let swing = ph.swing.suffix();
        let contacts: Vec<(String, ContactKind)> = ph
            .contacts
            .iter()
            .map(|c| (c.frame.clone(), c.kind))
            .collect();
        let (end_pts, _) = fk_points(m, &mut data, &boundary_q[p + 1]);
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
            let end = match phase_contacts
                .get(p + 1)
                .and_then(|next| contact_point(m, next, name))
            {
                Some(pt) if !point_in_contact(name, &contacts) => pt,
                _ => end,
            };
            let tracked = name.ends_with(swing) && !point_in_contact(name, &contacts);
            let mid = match (&ph.mid, &mid_q[p]) {
                (Some(mt), Some(_)) => Some(if name.starts_with("heel") {
                    v3(&mt.swing_heel)
                } else {
                    v3(&mt.swing_toe)
                }),
                _ => None,
            };
            if tracked {
                points.push((i, point_start[i], mid, end));
            }
            point_start[i] = end;
        }
        targets.push(PhaseTargets {
            com: (com_start, com_end),
            com_mid: match (&ph.mid, &mid_q[p]) {
                (Some(mt), Some((_, mq))) => Some(
                    config
                        .com_from_posture
                        .apply(v3(&mt.com), || fk_points(m, &mut data, mq).1),
                ),
                _ => None,
            },
            points,
            posture_start: boundary_q[p].clone(),
            posture: boundary_q[p + 1].clone(),
            mid: mid_q[p].clone(),
            rates: if pattern_rates {
                let need = |v: Option<&Vec<f64>>, field: String| {
                    v.map(|v| to_v(v))
                        .ok_or_else(|| {
                            bad(
                                field,
                                "absent".into(),
                                "is needed by pattern_rates (extract the pattern again, or set pattern_rates = false in [problem])",
                            )
                        })
                };
                let mut knots = vec![if p == 0 {
                    to_v(&pattern.initial.v)
                } else {
                    need(
                        pattern.phases[p - 1].target.v.as_ref(),
                        format!("phases[{}].target.v", p - 1),
                    )?
                }];
                if let (Some(mt), Some(_)) = (&ph.mid, &mid_q[p]) {
                    knots.push(need(mt.v.as_ref(), format!("phases[{p}].mid.v"))?);
                }
                knots.push(need(tg.v.as_ref(), format!("phases[{p}].target.v"))?);
                Some(knots)
            } else {
                None
            },
        });
        com_start = com_end;
    }

    // Joint limit barrier bounds on x ⊖ x_ref with x_ref = (neutral-like base at the origin, zero joints).
    let state = State::multibody(model.clone());
    let ndx = state.ndx();
    let mut x_lim_ref = DVector::zeros(m.nq + m.nv);
    x_lim_ref[6] = 1.0;
    let mut lb = DVector::from_element(ndx, f64::NEG_INFINITY);
    let mut ub = DVector::from_element(ndx, f64::INFINITY);
    let ranges = config.joint_ranges();
    for (name, [a, b]) in &ranges {
        let field = format!("problem.joint_range_deg.{name}");
        if !joints.contains(&name.as_str()) {
            return Err(GaitProblemError::Invalid {
                file: file.into(),
                field,
                value: format!("{:?}", [a, b]),
                reason: "not a joint of the model".into(),
            });
        }
        if !(a.is_finite() && b.is_finite() && a < b) {
            return Err(GaitProblemError::Invalid {
                file: file.into(),
                field,
                value: format!("{:?}", [a, b]),
                reason: "must be finite [lower, upper] degrees with lower < upper".into(),
            });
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
    let w = &config.weights;
    let mut posture_w = DVector::from_element(ndx, 1.0);
    for i in 0..3 {
        posture_w[i] = 0.0;
    }
    // The trunk: the pelvis orientation and the lumbar joints, positions and rates.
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
        posture_w[m.nv + i] *= config.posture_base_velocity();
    }
    let physical = config.preset == Preset::Physical;
    let half_cycle_end = |p: usize| pattern.phases[p].kind == PhaseKind::LandingToes;

    let costs_for = |k: usize, terminal: bool| -> CostSum {
        let node = &nodes[k];
        let p = node.phase;
        let ph = &pattern.phases[p];
        let tg = &targets[p];
        let (start, n) = phase_nodes[p];
        let s = if terminal {
            1.0
        } else {
            (k - start) as f64 / n as f64
        };
        let last_of_half = terminal || (half_cycle_end(p) && k == start + n - 1);
        let mut c = CostSum::new();
        c.add(
            "com",
            Box::new(ResidualComPosition::new(
                model.clone(),
                knots(
                    &tg.com.0,
                    tg.com_mid.as_ref(),
                    &tg.com.1,
                    tg.mid.as_ref().map(|m| m.0),
                    s,
                ),
            )),
            Activation::Quadratic,
            w.com,
        );
        let fmid = tg.mid.as_ref().map(|m| m.0);
        for (i, a, mid, b) in &tg.points {
            let name = if POINTS[*i].starts_with("heel") {
                "swing_heel"
            } else {
                "swing_toe"
            };
            c.add(
                name,
                Box::new(ResidualFrameTranslation::new(
                    model.clone(),
                    point_frames[*i],
                    knots(a, mid.as_ref(), b, fmid, s),
                )),
                Activation::Quadratic,
                w.swing,
            );
        }
        for (i, name) in POINTS.iter().enumerate() {
            if point_in_contact(name, &node.contacts) {
                continue;
            }
            // The swing toe keeps `clearance` above the floor through the flexing phase (ramped in over its
            // first quarter, from toe off); elsewhere the floor itself is the bound.
            let floor = if ph.kind == PhaseKind::Flexing
                && name.starts_with("toe")
                && name.ends_with(ph.swing.suffix())
            {
                config.clearance_bound() * (4.0 * s).min(1.0)
            } else {
                0.0
            };
            let lb = DVector::from_vec(vec![f64::NEG_INFINITY, f64::NEG_INFINITY, floor]);
            c.add(
                format!("ground_{name}"),
                Box::new(ResidualFrameTranslation::new(
                    model.clone(),
                    point_frames[i],
                    Vector3::zeros(),
                )),
                Activation::barrier(
                    lb,
                    DVector::from_element(3, f64::INFINITY),
                    config.ground_delta(),
                ),
                w.ground,
            );
        }
        // A foot on one point contact does not roll: both edges of that point stay above the floor.
        if config.foot_edges_on() {
            for (frame, kind) in &node.contacts {
                if *kind != ContactKind::Point3D {
                    continue;
                }
                let side = side_of(frame);
                // The other point of the same foot, and this point's half-width (heel, metatarsal heads).
                let (partner, hw) = if frame.starts_with("toe") {
                    ("heel", config.sole_half_width[1])
                } else {
                    ("toe", config.sole_half_width[0])
                };
                let on = |f: String| node.contacts.iter().any(|(g, _)| *g == f);
                if on(format!("sole_{side}")) || on(format!("{partner}_{side}")) {
                    continue;
                }
                let f = m.frame_id(frame).expect("checked");
                // Frame y points to the left: medial is −y on the left foot, +y on the right.
                let medial = if side == "l" { -hw } else { hw };
                for (edge, y) in [("medial", medial), ("lateral", -medial)] {
                    let lb = DVector::from_vec(vec![f64::NEG_INFINITY, f64::NEG_INFINITY, 0.0]);
                    c.add(
                        format!("ground_{frame}_{edge}"),
                        Box::new(
                            ResidualFrameTranslation::new(model.clone(), f, Vector3::zeros())
                                .with_offset(Vector3::new(0.0, y, 0.0)),
                        ),
                        Activation::barrier(
                            lb,
                            DVector::from_element(3, f64::INFINITY),
                            config.ground_delta(),
                        ),
                        w.ground,
                    );
                }
            }
        }
        if last_of_half {
            let toe = m
                .frame_id(&format!("toe_{}", ph.swing.suffix()))
                .expect("checked");
            c.add(
                "toe_velocity",
                Box::new(ResidualFrameVelocity::new(
                    model.clone(),
                    toe,
                    Motion::zero(),
                    ReferenceFrame::LocalWorldAligned,
                    MotionPart::Linear,
                )),
                Activation::Quadratic,
                w.toe_velocity,
            );
        }
        // Landing: a contact created at this node starts on its placement and at rest (there is no impulse).
        let created: Vec<NamedContact> = if terminal {
            // The end of the cycle is the next cycle's first foot flat.
            pattern_contacts[0]
                .iter()
                .filter(|c| !phase_contacts[p].iter().any(|o| o.name == c.name))
                .map(|c| derive_reference(m, &phase_contacts[p], c))
                .collect()
        } else if k == start && p > 0 {
            phase_contacts[p]
                .iter()
                .filter(|c| !phase_contacts[p - 1].iter().any(|o| o.name == c.name))
                .cloned()
                .collect()
        } else {
            Vec::new()
        };
        for nc in created {
            let f = nc.contact.frame;
            let (pos, part, rf): (
                Box<dyn crate::ocp::costs::Residual>,
                MotionPart,
                ReferenceFrame,
            ) = match nc.contact.kind {
                ContactKind::Placement6D => (
                    Box::new(ResidualFramePlacement::new(
                        model.clone(),
                        f,
                        nc.contact.reference,
                    )),
                    MotionPart::Full,
                    ReferenceFrame::Local,
                ),
                ContactKind::Point3D => (
                    Box::new(ResidualFrameTranslation::new(
                        model.clone(),
                        f,
                        nc.contact.reference.translation,
                    )),
                    MotionPart::Linear,
                    ReferenceFrame::LocalWorldAligned,
                ),
            };
            c.add(
                format!("landing_{}", nc.name),
                pos,
                Activation::Quadratic,
                config.landing_weights().0,
            );
            c.add(
                format!("landing_velocity_{}", nc.name),
                Box::new(ResidualFrameVelocity::new(
                    model.clone(),
                    f,
                    Motion::zero(),
                    rf,
                    part,
                )),
                Activation::Quadratic,
                config.landing_weights().1,
            );
        }
        // Drift: every active contact stays on its reference. Baumgarte holds the constraint at the
        // acceleration level only; the discrete steps of a fast-rotating foot (a heel rising off a toe contact)
        // let the point sink by centimetres unless the motion itself avoids it.
        if config.drift_weight() > 0.0 {
            for nc in &phase_contacts[p] {
                if !config.drift_on_soles && nc.contact.kind == ContactKind::Placement6D {
                    continue;
                }
                let f = nc.contact.frame;
                let r: Box<dyn crate::ocp::costs::Residual> = match nc.contact.kind {
                    ContactKind::Placement6D => Box::new(ResidualFramePlacement::new(
                        model.clone(),
                        f,
                        nc.contact.reference,
                    )),
                    ContactKind::Point3D => Box::new(ResidualFrameTranslation::new(
                        model.clone(),
                        f,
                        nc.contact.reference.translation,
                    )),
                };
                c.add(
                    format!("drift_{}", nc.name),
                    r,
                    Activation::Quadratic,
                    config.drift_weight(),
                );
            }
        }
        let mut xref = DVector::zeros(m.nq + m.nv);
        // A foot on a single point contact does not spin about the vertical.
        for (frame, kind) in &node.contacts {
            let side = side_of(frame);
            let has = |f: String| node.contacts.iter().any(|(g, _)| *g == f);
            let partner = if frame.starts_with("toe") {
                "heel"
            } else {
                "toe"
            };
            let alone = !has(format!("sole_{side}")) && !has(format!("{partner}_{side}"));
            if *kind == ContactKind::Point3D && alone {
                let f = m.frame_id(frame).expect("checked");
                c.add(
                    format!("pivot_{frame}"),
                    Box::new(ResidualFrameVelocity::new(
                        model.clone(),
                        f,
                        Motion::zero(),
                        ReferenceFrame::LocalWorldAligned,
                        MotionPart::Angular,
                    )),
                    Activation::WeightedQuadratic(DVector::from_vec(vec![0.0, 0.0, 1.0])),
                    w.pivot,
                );
            }
        }
        // The posture target is the next knot: the mid-phase posture in the first part of the phase.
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
        if config.posture_rates_on() && !last_of_half {
            let mean = difference(m, previous, posture) / (span * ph.duration);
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
        // Each joint's own knot-to-knot segment through its peak (`joint_peaks`).
        if let Some(pk) = &peaks[p] {
            for j in 0..m.nu() {
                let (qi, vi, f) = (7 + j, 6 + j, pk.at[j]);
                let (a, b, from, span) = if s < f {
                    (tg.posture_start[qi], pk.q[j], 0.0, f)
                } else {
                    (pk.q[j], tg.posture[qi], f, 1.0 - f)
                };
                xref[qi] = b;
                if config.posture_rates_on() && !last_of_half {
                    let mean = (b - a) / (span * ph.duration);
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
        c.add(
            "posture",
            Box::new(ResidualState {
                state: state.clone(),
                reference: xref,
            }),
            Activation::WeightedQuadratic(posture_w.clone()),
            if last_of_half {
                w.posture_end
            } else {
                config.posture_weight()
            },
        );
        c.add(
            "joint_limits",
            Box::new(ResidualState {
                state: state.clone(),
                reference: x_lim_ref.clone(),
            }),
            Activation::barrier(lb.clone(), ub.clone(), config.limit_delta()),
            w.joint_limits,
        );
        if !terminal {
            c.add(
                "torque",
                Box::new(ResidualControl {
                    reference: DVector::zeros(m.nu()),
                }),
                Activation::Quadratic,
                w.torque,
            );
            if physical {
                for (ci, (frame, kind)) in node.contacts.iter().enumerate() {
                    let cone = match kind {
                        ContactKind::Point3D => ResidualContactFrictionCone::new(
                            ci,
                            config.mu,
                            config.cone_facets,
                            true,
                        )
                        .world_aligned(),
                        ContactKind::Placement6D => {
                            let cone = ResidualContactFrictionCone::with_cop_polygon(
                                ci,
                                config.mu,
                                config.cone_facets,
                                true,
                                &sole_polygon(m, frame, config),
                            );
                            if config.torsion > 0.0 {
                                cone.with_torsion(config.torsion)
                            } else {
                                cone
                            }
                        }
                    };
                    let nr = cone.matrix().nrows();
                    c.add(
                        format!("friction_{frame}"),
                        Box::new(cone),
                        Activation::smooth_lower_barrier(
                            DVector::zeros(nr),
                            config.friction_smoothing,
                        ),
                        w.friction,
                    );
                    c.add(
                        format!("force_{frame}"),
                        Box::new(ResidualContactForce::zero(ci, *kind)),
                        Activation::Quadratic,
                        w.contact_force,
                    );
                }
            }
        }
        if terminal && config.terminal_scaled() {
            let dt = nodes[k - 1].dt;
            for item in &mut c.items {
                item.weight *= dt;
            }
        }
        c
    };
    let bounds = torque_limits.as_ref().map(|t| (-t.clone(), t.clone()));
    let node_costs: Vec<serde_json::Value> = (0..=horizon)
        .map(|k| describe_costs(&costs_for(k, k == horizon)))
        .collect();
    let make = |k: usize, terminal: bool| {
        let contacts = phase_contacts[nodes[k].phase].clone();
        let mut diff =
            DifferentialContactFwdDynamics::new(model.clone(), contacts, costs_for(k, terminal));
        diff.bounds = bounds.clone();
        IntegratedActionModel::euler(
            diff,
            if terminal {
                nodes[k - 1].dt
            } else {
                nodes[k].dt
            },
        )
    };
    let running: Vec<Arc<dyn ActionModel>> = (0..horizon)
        .map(|k| Arc::new(make(k, false)) as Arc<dyn ActionModel>)
        .collect();
    let terminal = Arc::new(make(horizon, true));
    let mut x0 = DVector::zeros(m.nq + m.nv);
    x0.rows_mut(0, m.nq).copy_from(&q0);
    x0.rows_mut(m.nq, m.nv).copy_from(&v0);
    if x0.iter().any(|x| !x.is_finite()) {
        return Err(bad(
            "initial".into(),
            "NaN".into(),
            "the initial state is not finite",
        ));
    }
    let mut problem = ShootingProblem::new(x0.clone(), running, terminal);

    // Guess: boundary postures interpolated on the manifold, base fitted to the node's contacts.
    let mut qs: Vec<DVector<f64>> = Vec::with_capacity(horizon + 1);
    for (k, node) in nodes.iter().enumerate() {
        let p = node.phase;
        let (start, n) = phase_nodes[p];
        let s = if k == horizon {
            1.0
        } else {
            (k - start) as f64 / n as f64
        };
        let (a, b) = (&boundary_q[p], &boundary_q[p + 1]);
        let mut q = match &mid_q[p] {
            Some((f, mq)) if s < *f => integrate(m, a, &(difference(m, a, mq) * (s / f))),
            Some((f, mq)) => integrate(m, mq, &(difference(m, mq, b) * ((s - f) / (1.0 - f)))),
            None => integrate(m, a, &(difference(m, a, b) * s)),
        };
        if k > 0 {
            fit_base(m, &mut data, &mut q, &phase_contacts[p]);
        } else {
            q.copy_from(&q0);
        }
        qs.push(q);
    }
    let mut guess_xs = Vec::with_capacity(horizon + 1);
    for k in 0..=horizon {
        let v = if k == 0 {
            v0.clone()
        } else if k < horizon {
            difference(m, &qs[k], &qs[k + 1]) / nodes[k].dt
        } else {
            difference(m, &qs[k - 1], &qs[k]) / nodes[k - 1].dt
        };
        let mut x = DVector::zeros(m.nq + m.nv);
        x.rows_mut(0, m.nq).copy_from(&qs[k]);
        x.rows_mut(m.nq, m.nv).copy_from(&v);
        guess_xs.push(x);
    }
    let mut guess_us = problem.quasi_static(&guess_xs);
    if let Some(t) = &torque_limits {
        for u in &mut guess_us {
            for i in 0..u.len() {
                u[i] = u[i].clamp(-t[i], t[i]);
            }
        }
    }
    knot_fits.sort_by_key(|f| (f.phase, f.knot));
    Ok(GaitProblem {
        model,
        pattern: pattern.clone(),
        config: config.clone(),
        problem,
        nodes,
        guess_xs,
        guess_us,
        torque_limits,
        node_costs,
        knot_fits,
    })
}

/// The pattern with every length multiplied by `f`, angles and times unchanged.
fn rescale_positions(p: &GaitPattern, f: f64) -> GaitPattern {
    let mut p = p.clone();
    p.scale_space_time(f, 1.0);
    p
}

/// Placement of frame `b` in frame `a` (two frames of the same body).
fn relative(m: &Model, a: usize, b: usize) -> SE3 {
    m.frames[a].placement.inv_compose(&m.frames[b].placement)
}

/// The placement put on the floor: `z = 0`, and for a 6D contact the rotation reduced to its heading.
fn on_floor(r: &SE3, six: bool) -> SE3 {
    let mut t = r.translation;
    t.z = 0.0;
    let rot = if six {
        let x = r.rotation.column(0);
        let yaw = x.y.atan2(x.x);
        *nalgebra::Rotation3::from_axis_angle(&Vector3::z_axis(), yaw).matrix()
    } else {
        r.rotation
    };
    SE3::new(rot, t)
}

fn side_of(name: &str) -> &str {
    &name[name.len() - 1..]
}

/// The reference of contact `c` when it is created after the contacts `prev`: kept if it already exists;
/// a toe that takes over from its flat sole (heel off) keeps the sole's placement; a sole that takes over from
/// its heel (foot flat) pivots about the heel's placement with the pattern's heading; otherwise the pattern's.
fn derive_reference(m: &Model, prev: &[NamedContact], c: &NamedContact) -> NamedContact {
    if let Some(o) = prev.iter().find(|o| o.name == c.name) {
        return o.clone();
    }
    let side = side_of(&c.name);
    let find = |n: String| prev.iter().find(|o| o.name == n);
    let mut out = c.clone();
    if c.name.starts_with("toe_")
        && let Some(sole) = find(format!("sole_{side}"))
    {
        let r = sole
            .contact
            .reference
            .compose(&relative(m, sole.contact.frame, c.contact.frame));
        out.contact.reference = on_floor(&r, false);
    } else if c.name.starts_with("sole_")
        && let Some(heel) = find(format!("heel_{side}"))
    {
        let rot = on_floor(&c.contact.reference, true).rotation;
        let off = relative(m, heel.contact.frame, c.contact.frame).translation;
        out.contact.reference = on_floor(
            &SE3::new(rot, heel.contact.reference.translation + rot * off),
            true,
        );
    }
    out
}

/// Contact references of every phase: phase 1's from x0 (its frames put on the floor), then each phase's from
/// the previous one ([`derive_reference`]).
fn contact_references(
    m: &Model,
    data: &mut Data,
    q0: &DVector<f64>,
    pattern: &[Vec<NamedContact>],
) -> Vec<Vec<NamedContact>> {
    forward_kinematics(m, data, q0);
    update_frame_placements(m, data);
    let mut out: Vec<Vec<NamedContact>> = Vec::with_capacity(pattern.len());
    let first: Vec<NamedContact> = pattern[0]
        .iter()
        .map(|c| {
            let mut c = c.clone();
            let six = c.contact.kind == ContactKind::Placement6D;
            c.contact.reference = on_floor(&data.o_mf[c.contact.frame], six);
            c
        })
        .collect();
    out.push(first);
    for ph in &pattern[1..] {
        let prev = out.last().expect("one phase at least").clone();
        out.push(ph.iter().map(|c| derive_reference(m, &prev, c)).collect());
    }
    out
}

/// Where `point` (a heel or toe frame) is held by `contacts`, if it is.
fn contact_point(m: &Model, contacts: &[NamedContact], point: &str) -> Option<Vector3<f64>> {
    let pf = m.frame_id(point)?;
    contacts.iter().find_map(|c| {
        if c.name == point {
            Some(c.contact.reference.translation)
        } else if c.name == format!("sole_{}", side_of(point)) {
            Some(
                c.contact
                    .reference
                    .act_point(&relative(m, c.contact.frame, pf).translation),
            )
        } else {
            None
        }
    })
}

/// Stacked contact errors (LOCAL: `log6` for 6D, `Rᵀ(p − p_ref)` for 3D) and Jacobians at `q`.
fn contact_errors(
    m: &Model,
    data: &mut Data,
    q: &DVector<f64>,
    contacts: &[NamedContact],
) -> (DVector<f64>, nalgebra::DMatrix<f64>) {
    let n: usize = contacts.iter().map(|c| c.contact.kind.dim()).sum();
    let mut e = DVector::zeros(n);
    let mut jac = nalgebra::DMatrix::zeros(n, m.nv);
    forward_kinematics(m, data, q);
    update_frame_placements(m, data);
    crate::algorithms::compute_joint_jacobians(m, data, q);
    let mut j6 = nalgebra::Matrix6xX::zeros(m.nv);
    let mut row = 0;
    for c in contacts {
        let f = c.contact.frame;
        let o = data.o_mf[f];
        crate::algorithms::frame_jacobian(m, data, f, ReferenceFrame::Local, &mut j6);
        match c.contact.kind {
            ContactKind::Placement6D => {
                let err = crate::spatial::log6(&c.contact.reference.inv_compose(&o));
                e.rows_mut(row, 6).copy_from(&err.to_vector());
                jac.view_mut((row, 0), (6, m.nv)).copy_from(&j6);
                row += 6;
            }
            ContactKind::Point3D => {
                let err =
                    o.rotation.transpose() * (o.translation - c.contact.reference.translation);
                e.rows_mut(row, 3).copy_from(&err);
                jac.view_mut((row, 0), (3, m.nv)).copy_from(&j6.rows(0, 3));
                row += 3;
            }
        }
    }
    (e, jac)
}

/// The metric of [`make_consistent`]'s least change of q, per tangent coordinate: base translation (per m²)
/// and base rotation (per rad²) against 1 per rad² for every joint. With all three at 1 the cheapest way to
/// lay a stance sole flat that the trial had rolled by 2–3° was to slide and tilt the whole body: the
/// knot postures moved 3–7.5 cm sideways away from the trial's CoM targets (s01; both are tracked), and the
/// plans were torn between them (s08's replay slipped 2.9 cm). Priced this way the stance ankle, subtalar
/// and hip take the correction, the knots keep the trial's sideways pelvis-to-CoM offset to 6 mm, the nine
/// physical solves take 19–23 instead of 29–40 iterations and every replay holds its feet (slip 0.8–1.6 cm).
const CONSISTENCY_METRIC: [f64; 2] = [100.0, 10.0];

/// Moves `q` onto the contacts' references by damped Gauss–Newton (least change of q in the metric
/// [`CONSISTENCY_METRIC`]) and projects `v` onto the contacts' null space (contact points at rest).
fn make_consistent(
    m: &Model,
    data: &mut Data,
    q: &mut DVector<f64>,
    v: &mut DVector<f64>,
    contacts: &[NamedContact],
    project_velocity: bool,
) {
    for _ in 0..20 {
        let (e, j) = contact_errors(m, data, q, contacts);
        if e.amax() < 1e-12 {
            break;
        }
        // min ½ dqᵀW dq subject to J dq = −e: dq = −W⁻¹Jᵀ (J W⁻¹ Jᵀ)⁻¹ e.
        let mut jw = j.clone();
        for c in 0..6 {
            let w = CONSISTENCY_METRIC[c / 3];
            jw.column_mut(c).unscale_mut(w);
        }
        let jjt = &j * jw.transpose() + nalgebra::DMatrix::identity(e.len(), e.len()) * 1e-10;
        let Some(y) = jjt.cholesky().map(|c| c.solve(&e)) else {
            break;
        };
        let dq = -(jw.transpose() * y);
        *q = integrate(m, q, &dq);
    }
    if project_velocity {
        // A perfectly inelastic impulse: the kinetic-energy-nearest velocity with the contacts at rest,
        // v⁺ = v − M⁻¹Jᵀ(JM⁻¹Jᵀ)⁻¹Jv.
        let (_, j) = contact_errors(m, data, q, contacts);
        let mut mm = crate::algorithms::crba(m, data, q).clone();
        mm.fill_lower_triangle_with_upper_triangle();
        if let Some(mc) = mm.cholesky() {
            let minv_jt = mc.solve(&j.transpose());
            let a = &j * &minv_jt + nalgebra::DMatrix::identity(j.nrows(), j.nrows()) * 1e-12;
            if let Some(c) = a.cholesky() {
                let y = c.solve(&(&j * &*v));
                *v -= minv_jt * y;
            }
        }
    }
}

/// Frame positions and CoM at `q`.
fn fk_points(m: &Model, data: &mut Data, q: &DVector<f64>) -> (Vec<Vector3<f64>>, Vector3<f64>) {
    forward_kinematics(m, data, q);
    update_frame_placements(m, data);
    let pts: Vec<Vector3<f64>> = (0..m.frames.len())
        .map(|f| data.o_mf[f].translation)
        .collect();
    let com = center_of_mass(m, data, q);
    (pts, com)
}

/// Shifts the base so that `contacts` sit on their placements on average (translation only).
fn fit_base(m: &Model, data: &mut Data, q: &mut DVector<f64>, contacts: &[NamedContact]) {
    let (pts, _) = fk_points(m, data, q);
    let mut shift = Vector3::zeros();
    for c in contacts {
        shift += c.contact.reference.translation - pts[c.contact.frame];
    }
    shift /= contacts.len().max(1) as f64;
    for i in 0..3 {
        q[i] += shift[i];
    }
}

/// The CoP outline of a sole in its frame, counter-clockwise: a trapezoid through the heel and toe points
/// (which lie on the sole's long axis) with the given half-widths, shrunk by `margin`.
fn sole_polygon(m: &Model, sole: &str, config: &ProblemConfig) -> [[f64; 2]; 4] {
    let (half_width, margin) = (config.sole_half_width, config.cop_margin);
    let side = &sole[sole.len() - 1..];
    let sf = m.frame_id(sole).expect("checked");
    let at = |n: &str| {
        let f = m.frame_id(&format!("{n}_{side}")).expect("checked");
        relative(m, sf, f).translation
    };
    let (h, t) = (at("heel"), at("toe"));
    // The foot's outline: its heel and toe points (on the sole's long axis) widened by the heel's and the
    // metatarsal heads' half-widths, shrunk by the margin all round.
    let (xh, xt) = (h.x + margin, t.x - margin.max(config.cop_toe_margin));
    let (wh, wt) = (half_width[0] - margin, half_width[1] - margin);
    [[xh, -wh], [xt, -wt], [xt, wt], [xh, wh]]
}
