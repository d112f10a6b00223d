//! `gait walk`: a periodic plan chained over many cycles and replayed in MuJoCo 2.2 with the soft floor and
//! the plan's feedback gains (the closed loop of `gait validate`), under the disturbances of a
//! [`Disturbance`] table; the figures per cycle (`walk.json`) and the simulated state per node (`walk.csv`).
//!
//! **Chaining.** Cycle `c` (0-based) is the plan with its base, CoM, foot points and contact placements moved
//! `c × stride` along x and its times `c × T` later; each cycle's terminal node is dropped for the next cycle's
//! first node, so the chained plan has `cycles × N + 1` nodes, gains and torques repeated. The stride is the
//! plan's own base advance `x_N − x_0`: for a periodic plan it is the cycle's stride to within its gap. The gap
//! is left as a small jump at each cycle's start: spreading it over the cycle moves the stance feet of the reference
//! off their contacts, and that made every subject fall within two cycles (measured, docs/notes/walk.md).
//!
//! **Control.** The per-step control is the replay's control law (`Control::ClosedLoop`: `u = u* − K (x ⊖ x*)`
//! every MuJoCo step from the measured state); disturbances act through a [`StepHook`] that changes the torques
//! (noise, delay) and the pelvis force (pushes) before each step. A replanning controller replaces the law
//! without touching this loop.
//!
//! **Falls** are [`FallConfig::fallen`](crate::config::FallConfig::fallen), the definition `gait validate` uses.

use crate::config::ValidationConfig;
use crate::error::ValidateError;
use crate::metrics::mode_report;
use crate::mujoco::MjData;
use crate::plan::{Plan, side_of};
use crate::replay::{AppliedForces, Control, NodeSample, RunRecord, StepHook, replay_hooked};
use crate::sim::Sim;
use gait_mjcf::MujocoConfig;
use gait_optimizer::gait::foot::Side;
use gait_optimizer::gait::trajectory::Gains;
use nalgebra::DVector;
use rand::Rng;
use rand::SeedableRng;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// How long a push acts (s).
pub const PUSH_DURATION: f64 = 0.1;

/// The body pushed: the model's root (the free flyer's body).
pub const PELVIS: &str = "pelvis";

/// A gait event a push can be timed at, within a cycle of the plan (from its contacts).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PushPhase {
    /// The middle of the right foot's single support.
    MidStanceR,
    /// The middle of the left foot's single support.
    MidStanceL,
    /// The start of the double support that begins with the right foot's landing.
    DoubleSupportR,
    /// The start of the double support that begins with the left foot's landing.
    DoubleSupportL,
}

impl PushPhase {
    /// Every phase, in the order of the survival tables.
    pub const ALL: [PushPhase; 4] = [
        PushPhase::MidStanceR,
        PushPhase::DoubleSupportR,
        PushPhase::MidStanceL,
        PushPhase::DoubleSupportL,
    ];

    /// Its name in files and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            PushPhase::MidStanceR => "mid_stance_r",
            PushPhase::MidStanceL => "mid_stance_l",
            PushPhase::DoubleSupportR => "double_support_r",
            PushPhase::DoubleSupportL => "double_support_l",
        }
    }

    /// The phase of a name, if any.
    pub fn parse(name: &str) -> Option<PushPhase> {
        PushPhase::ALL.into_iter().find(|p| p.name() == name)
    }
}

/// A push on the pelvis: an impulse spread evenly over [`PUSH_DURATION`], horizontal, at a time or a phase.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Push {
    /// The impulse (N·s).
    pub impulse_ns: f64,
    /// Its direction in the walking frame (degrees from forward, counter-clockwise: 90 is to the left).
    pub direction_deg: f64,
    /// The start time (s from the walk's start); or, if absent, `phase` of cycle `cycle`.
    #[serde(default)]
    pub time: Option<f64>,
    /// The gait event it starts at (with `cycle`).
    #[serde(default)]
    pub phase: Option<PushPhase>,
    /// The cycle of `phase` (1-based).
    #[serde(default = "one")]
    pub cycle: usize,
}

fn one() -> usize {
    1
}

/// The disturbances of a walk (`[disturbance]`): each field's default is "none".
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Disturbance {
    /// Pushes on the pelvis.
    #[serde(default)]
    pub push: Vec<Push>,
    /// The whole floor moved up (m; negative: down).
    #[serde(default)]
    pub floor_offset_m: f64,
    /// Sliding friction coefficient of the contacts (default: models/mujoco.toml's).
    #[serde(default)]
    pub friction: Option<f64>,
    /// Contact time constant (s; MuJoCo's `solref[0]`; default: models/mujoco.toml's). Refused below 2 ×
    /// timestep, where MuJoCo would silently raise it.
    #[serde(default)]
    pub time_constant: Option<f64>,
    /// Every segment's mass and inertia × this (the model error against the plan's body).
    #[serde(default = "unit")]
    pub mass_scale: f64,
    /// Torque noise: per node and joint, `σ = torque_noise × |τ*|` of a normal deviate (fraction).
    #[serde(default)]
    pub torque_noise: f64,
    /// The seed of the torque noise.
    #[serde(default)]
    pub seed: u64,
    /// The control acts this many MuJoCo steps late (the gains' velocity part, applied as implicit joint
    /// damping, is not delayed).
    #[serde(default)]
    pub delay_steps: usize,
    /// A step up or down under one foot where it lands in one cycle.
    #[serde(default)]
    pub step: Option<FloorStep>,
    /// Cross slope of the floor (degrees about the walking direction, through the middle line between the
    /// feet; positive lowers the left side).
    #[serde(default)]
    pub tilt_deg: f64,
}

/// A level patch of the floor at another height under one foot's stance: the stance that starts with that
/// foot's landing in cycle `cycle` (right: its heel strike at the end of the cycle; left: mid-cycle).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FloorStep {
    /// The foot that lands on it.
    pub foot: Side,
    /// The cycle of the landing (1-based).
    pub cycle: usize,
    /// The patch's height above the floor (m; negative: a step down).
    pub height_m: f64,
}

/// The floor's heights as a controller that perceives it is told them (`--mpc-terrain`): the height above the
/// plan's floor (m) at each point, the whole floor's offset and the level patches of the floor steps. A tilt
/// is not in it (a controller told the floor's heights alone would stand its soles level on a slope).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FloorMap {
    /// The whole floor above the plan's (m; `floor_offset_m`).
    pub base_m: f64,
    /// Level rectangles (world x and y ranges, m) and their heights above the plan's floor (m); the first
    /// one holding a point gives its height.
    pub patches: Vec<([f64; 2], [f64; 2], f64)>,
}

impl FloorMap {
    /// The height above the plan's floor at world `(x, y)` (m).
    pub fn height(&self, x: f64, y: f64) -> f64 {
        self.patches
            .iter()
            .find(|(px, py, _)| x >= px[0] && x <= px[1] && y >= py[0] && y <= py[1])
            .map_or(self.base_m, |p| p.2)
    }

    /// Whether it is the plan's floor everywhere.
    pub fn is_flat(&self) -> bool {
        self.base_m == 0.0 && self.patches.iter().all(|p| p.2 == 0.0)
    }
}

/// Margin of a step's patch around the stance foot's heel and toe points, forward and backward (m).
const STEP_MARGIN_X: f64 = 0.08;
/// Half width of a step's patch about the stance foot's heel–toe line (m): it covers the foot's medial and
/// lateral spheres and stays clear of the other foot at the pattern's step width.
const STEP_HALF_WIDTH: f64 = 0.065;

fn unit() -> f64 {
    1.0
}

impl Default for Disturbance {
    fn default() -> Self {
        Disturbance {
            push: Vec::new(),
            floor_offset_m: 0.0,
            friction: None,
            time_constant: None,
            mass_scale: 1.0,
            torque_noise: 0.0,
            seed: 0,
            delay_steps: 0,
            step: None,
            tilt_deg: 0.0,
        }
    }
}

fn bad(file: &str, field: &str, value: String, reason: &str) -> ValidateError {
    let (field, value) = if field.is_empty() {
        ("[disturbance]".to_string(), "(table)".to_string())
    } else {
        (format!("disturbance.{field}"), value)
    };
    ValidateError::Setting {
        file: file.into(),
        field,
        value,
        reason: reason.into(),
    }
}

impl Disturbance {
    /// Reads a `[disturbance]` table from a TOML file (the table, or the file's top level if it has none).
    pub fn load(path: &Path) -> Result<Disturbance, ValidateError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| ValidateError::Io {
            file: file.clone(),
            source,
        })?;
        Self::from_toml_str(&text, &file)
    }

    /// [`Disturbance::load`] from the text of `file`.
    pub fn from_toml_str(text: &str, file: &str) -> Result<Disturbance, ValidateError> {
        let table: toml::Table =
            toml::from_str(text).map_err(|e| bad(file, "", String::new(), e.message()))?;
        let inner = match table.get("disturbance") {
            Some(toml::Value::Table(t)) => t.clone(),
            Some(_) => {
                return Err(bad(
                    file,
                    "",
                    String::new(),
                    "[disturbance] must be a table",
                ));
            }
            None => table,
        };
        let d: Disturbance = toml::Value::Table(inner)
            .try_into()
            .map_err(|e: toml::de::Error| bad(file, "", String::new(), e.message()))?;
        Ok(d)
    }

    /// The floor step's cycle and height, and the tilt, refused out of range or together.
    fn check_floor(&self, file: &str) -> Result<(), ValidateError> {
        if let Some(st) = &self.step {
            if st.cycle < 1 {
                return Err(bad(
                    file,
                    "step.cycle",
                    st.cycle.to_string(),
                    "cycles count from 1",
                ));
            }
            if !(st.height_m.abs() <= 0.05 && st.height_m != 0.0) {
                return Err(bad(
                    file,
                    "step.height_m",
                    st.height_m.to_string(),
                    "must be non-zero and within ±0.05 m",
                ));
            }
        }
        if !(self.tilt_deg.abs() <= 5.0) {
            return Err(bad(
                file,
                "tilt_deg",
                self.tilt_deg.to_string(),
                "must be within ±5°",
            ));
        }
        if self.tilt_deg != 0.0 && self.step.is_some() {
            return Err(bad(
                file,
                "tilt_deg",
                self.tilt_deg.to_string(),
                "a tilted floor with a step is not modelled (the step is a level patch): give one of them",
            ));
        }
        Ok(())
    }

    /// Refuses values that make no disturbance, naming `file`, the field and the value; the MuJoCo settings
    /// they make are checked as models/mujoco.toml's are (a time constant below 2 × timestep is refused).
    pub fn check(&self, file: &str, mcfg: &MujocoConfig) -> Result<MujocoConfig, ValidateError> {
        for (i, p) in self.push.iter().enumerate() {
            let f = |n: &str| format!("push[{i}].{n}");
            if !(p.impulse_ns >= 0.0 && p.impulse_ns.is_finite()) {
                return Err(bad(
                    file,
                    &f("impulse_ns"),
                    p.impulse_ns.to_string(),
                    "must be finite and ≥ 0",
                ));
            }
            if !p.direction_deg.is_finite() {
                return Err(bad(
                    file,
                    &f("direction_deg"),
                    p.direction_deg.to_string(),
                    "must be finite",
                ));
            }
            match (p.time, p.phase) {
                (Some(t), None) if t >= 0.0 && t.is_finite() => {}
                (Some(t), None) => {
                    return Err(bad(
                        file,
                        &f("time"),
                        t.to_string(),
                        "must be finite and ≥ 0",
                    ));
                }
                (None, Some(_)) if p.cycle >= 1 => {}
                (None, Some(_)) => {
                    return Err(bad(
                        file,
                        &f("cycle"),
                        p.cycle.to_string(),
                        "cycles count from 1",
                    ));
                }
                _ => {
                    return Err(bad(
                        file,
                        &f("time"),
                        format!("{:?} with phase {:?}", p.time, p.phase.map(PushPhase::name)),
                        "give exactly one of time and phase",
                    ));
                }
            }
        }
        if !(self.floor_offset_m.abs() < 0.1) {
            return Err(bad(
                file,
                "floor_offset_m",
                self.floor_offset_m.to_string(),
                "must be within ±0.1 m",
            ));
        }
        if !(self.mass_scale > 0.5 && self.mass_scale < 2.0) {
            return Err(bad(
                file,
                "mass_scale",
                self.mass_scale.to_string(),
                "must be in (0.5, 2)",
            ));
        }
        if !(self.torque_noise >= 0.0 && self.torque_noise < 1.0) {
            return Err(bad(
                file,
                "torque_noise",
                self.torque_noise.to_string(),
                "must be in [0, 1)",
            ));
        }
        if self.delay_steps > 100 {
            return Err(bad(
                file,
                "delay_steps",
                self.delay_steps.to_string(),
                "at most 100 MuJoCo steps",
            ));
        }
        self.check_floor(file)?;
        let mut m = mcfg.clone();
        m.floor.height += self.floor_offset_m;
        m.floor.tilt_deg += self.tilt_deg;
        if let Some(f) = self.friction {
            if !(f > 0.0 && f.is_finite()) {
                return Err(bad(file, "friction", f.to_string(), "must be positive"));
            }
            m.contact.friction[0] = f;
        }
        if let Some(tc) = self.time_constant {
            if !(tc > 0.0 && tc.is_finite()) {
                return Err(bad(
                    file,
                    "time_constant",
                    tc.to_string(),
                    "must be positive",
                ));
            }
            if tc < 2.0 * m.timestep {
                return Err(bad(
                    file,
                    "time_constant",
                    tc.to_string(),
                    &format!(
                        "below 2 × timestep = {} s: MuJoCo would silently raise it",
                        2.0 * m.timestep
                    ),
                ));
            }
            m.contact.solref[0] = tc;
        }
        m.check(file).map_err(|e| {
            bad(
                file,
                "",
                String::new(),
                &format!("the MuJoCo settings it makes are refused: {e}"),
            )
        })?;
        Ok(m)
    }
}

/// The plan chained `cycles` times (see the module docs), and the stride it was moved by.
pub fn chain(plan: &Plan, cycles: usize) -> Result<(Plan, f64), ValidateError> {
    let tr = &plan.traj;
    let n = plan.nodes();
    let stride = tr.q[n][0] - tr.q[0][0];
    let period = tr.time[n] - tr.time[0];
    let mut out = tr.clone();
    let total = cycles.max(1) * n + 1;
    out.time = Vec::with_capacity(total);
    out.phase = Vec::with_capacity(total);
    out.q = Vec::with_capacity(total);
    out.v = Vec::with_capacity(total);
    out.tau = Vec::with_capacity(total);
    out.forces = Vec::with_capacity(total);
    out.com = Vec::with_capacity(total);
    out.feet = Vec::with_capacity(total);
    let mut gains = Vec::with_capacity(total - 1);
    for c in 0..cycles.max(1) {
        let last = c + 1 == cycles.max(1);
        let dx = c as f64 * stride;
        for k in 0..(if last { n + 1 } else { n }) {
            out.time.push(tr.time[k] + c as f64 * period);
            out.phase.push(tr.phase[k]);
            let mut q = tr.q[k].clone();
            q[0] += dx;
            out.q.push(q);
            out.v.push(tr.v[k].clone());
            out.tau.push(tr.tau[k].clone());
            out.forces.push(tr.forces[k].clone());
            let mut com = tr.com[k];
            com.x += dx;
            out.com.push(com);
            let mut feet = tr.feet[k];
            for p in feet.iter_mut() {
                p.x += dx;
            }
            out.feet.push(feet);
            if k < n {
                gains.push(plan.gains.k[k].clone());
            }
        }
    }
    let p = Path::new("walk");
    let chained = Plan::new(plan.model.clone(), out, Gains { k: gains }, p, p, p)?;
    Ok((chained, stride))
}

/// The start time (s from the cycle's start) of each [`PushPhase`] in one cycle of `plan`, from its contacts
/// (active above `active_force`): mid-stance is the middle of the longest run of nodes where only that foot
/// holds; a double support starts where that foot lands while the other still holds.
pub fn phase_times(plan: &Plan, active_force: f64) -> Vec<(PushPhase, f64)> {
    let tr = &plan.traj;
    let n = plan.nodes();
    let on = |k: usize, side: Side| {
        tr.contact_frames
            .iter()
            .enumerate()
            .any(|(c, (name, _))| side_of(name) == Some(side) && plan.active(k, c, active_force))
    };
    let mut out = Vec::new();
    for (side, other, mid, ds) in [
        (
            Side::Right,
            Side::Left,
            PushPhase::MidStanceR,
            PushPhase::DoubleSupportR,
        ),
        (
            Side::Left,
            Side::Right,
            PushPhase::MidStanceL,
            PushPhase::DoubleSupportL,
        ),
    ] {
        // Longest single-support run.
        let (mut best, mut run_start) = ((0usize, 0usize), None);
        for k in 0..=n {
            let single = k < n && on(k, side) && !on(k, other);
            match (single, run_start) {
                (true, None) => run_start = Some(k),
                (false, Some(s)) => {
                    if k - s > best.1 - best.0 {
                        best = (s, k);
                    }
                    run_start = None;
                }
                _ => {}
            }
        }
        let t_mid = 0.5 * (tr.time[best.0] + tr.time[best.1.min(n)]) - tr.time[0];
        out.push((mid, t_mid));
        let landing = (1..n).find(|&k| on(k, side) && !on(k - 1, side) && on(k, other));
        out.push((ds, landing.map_or(0.0, |k| tr.time[k] - tr.time[0])));
    }
    out.sort_by_key(|(p, _)| PushPhase::ALL.iter().position(|q| q == p));
    out
}

/// The floor patch of `step` on the chained plan: the rectangle around the foot's heel and toe points over the
/// stance that starts with its landing in cycle `step.cycle`, at `floor + step.height_m`. Refused when that
/// cycle has no landing of the foot (beyond the walk).
pub fn step_patch(
    chained: &Plan,
    cycle_nodes: usize,
    step: &FloorStep,
    floor: f64,
    active_force: f64,
) -> Result<gait_mjcf::FloorPatch, ValidateError> {
    let tr = &chained.traj;
    let last = chained.nodes();
    let on = |k: usize| {
        tr.contact_frames.iter().enumerate().any(|(c, (name, _))| {
            side_of(name) == Some(step.foot) && chained.active(k, c, active_force)
        })
    };
    let (a, b) = (
        (step.cycle - 1) * cycle_nodes,
        (step.cycle * cycle_nodes).min(last),
    );
    let landing = (a.max(1)..b)
        .find(|&k| on(k) && !on(k - 1))
        .ok_or_else(|| ValidateError::Setting {
            file: "[disturbance]".into(),
            field: "disturbance.step.cycle".into(),
            value: step.cycle.to_string(),
            reason: format!(
                "the walk has no landing of the {:?} foot in that cycle (it has {} cycles)",
                step.foot,
                last / cycle_nodes.max(1)
            ),
        })?;
    let points = match step.foot {
        Side::Right => [0, 1],
        Side::Left => [2, 3],
    };
    let (mut x, mut y) = ([f64::INFINITY, f64::NEG_INFINITY], (0.0, 0usize));
    for k in (landing..last).take_while(|&k| on(k)) {
        for &i in &points {
            let p = &tr.feet[k][i];
            x = [x[0].min(p.x), x[1].max(p.x)];
            y = (y.0 + p.y, y.1 + 1);
        }
    }
    let yc = y.0 / y.1.max(1) as f64;
    Ok(gait_mjcf::FloorPatch {
        x: [x[0] - STEP_MARGIN_X, x[1] + STEP_MARGIN_X],
        y: [yc - STEP_HALF_WIDTH, yc + STEP_HALF_WIDTH],
        height: floor + step.height_m,
    })
}

/// The disturbances that act step by step: pushes, torque noise and delay.
struct Perturber<'a> {
    plan: &'a Plan,
    /// Pushes: start time (absolute, s) and force (N, world).
    pushes: Vec<(f64, [f64; 2])>,
    /// The pelvis body (MuJoCo id).
    pelvis: usize,
    noise: f64,
    rng: rand_chacha::ChaCha8Rng,
    node_noise: DVector<f64>,
    noise_node: Option<usize>,
    delay: usize,
    /// The last `delay + 1` controls, oldest first at `head`.
    history: Vec<DVector<f64>>,
    head: usize,
    filled: usize,
}

impl StepHook for Perturber<'_> {
    fn before_step(
        &mut self,
        node: usize,
        t: f64,
        u: &mut DVector<f64>,
        data: &mut MjData<'_>,
    ) -> Result<(), ValidateError> {
        // Pushes: a constant force over the push's duration at the pelvis's centre of mass.
        let (mut fx, mut fy) = (0.0, 0.0);
        for (start, f) in &self.pushes {
            if t >= *start - 1e-12 && t < start + PUSH_DURATION - 1e-12 {
                fx += f[0];
                fy += f[1];
            }
        }
        let x = data.xfrc_applied_mut();
        x[6 * self.pelvis] = fx;
        x[6 * self.pelvis + 1] = fy;
        if self.noise > 0.0 {
            if self.noise_node != Some(node) {
                for j in 0..self.node_noise.len() {
                    self.node_noise[j] = normal(&mut self.rng);
                }
                self.noise_node = Some(node);
            }
            let tau = &self.plan.traj.tau[node];
            for j in 0..u.len() {
                u[j] += self.noise * tau[j].abs() * self.node_noise[j];
            }
        }
        if self.delay > 0 {
            let len = self.history.len();
            let slot = (self.head + self.filled) % len;
            self.history[slot].copy_from(u);
            if self.filled < len {
                self.filled += 1;
            }
            if self.filled == len {
                u.copy_from(&self.history[self.head]);
                self.head = (self.head + 1) % len;
                self.filled -= 1;
            } else {
                // Not yet `delay` steps old: the first control.
                u.copy_from(&self.history[self.head]);
            }
        }
        Ok(())
    }
}

/// A standard normal deviate (Box–Muller).
fn normal(rng: &mut rand_chacha::ChaCha8Rng) -> f64 {
    let u1: f64 = rng.r#gen::<f64>().max(1e-300);
    let u2: f64 = rng.r#gen::<f64>();
    (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
}

/// One cycle of a walk.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CycleReport {
    /// The cycle (1-based).
    pub cycle: usize,
    /// Whether the walk reached its end.
    pub completed: bool,
    /// CoM drift against the chained plan, RMS over the cycle's nodes (cm).
    pub com_rms_cm: f64,
    /// CoM drift max (cm).
    pub com_max_cm: f64,
    /// Base position drift RMS (cm).
    pub base_rms_cm: f64,
    /// How far the pelvis went forward over the cycle (m), up to the last sample before a fall in it.
    pub distance_m: f64,
    /// The right heel's mean stance position ahead of the previous cycle's (m); none in the first cycle.
    pub stride_m: Option<f64>,
    /// Sideways distance between the two heels' mean stance positions (m).
    pub step_width_m: Option<f64>,
    /// Largest heel or toe error at the cycle's landings (cm).
    pub landing_max_cm: Option<f64>,
    /// Largest horizontal slip of a contact frame in one of its planned contacts (cm).
    pub stance_slip_cm: f64,
    /// Largest total vertical ground reaction (body weights).
    pub peak_grf_bw: f64,
    /// When the walk fell in this cycle (s).
    pub fall_time: Option<f64>,
}

/// Joint-angle error (degrees) against the chained plan that marks where a walk left its plan.
pub const DEPARTURE_DEG: f64 = 10.0;

/// Joints left out of [`departure`]: the toes. MuJoCo's toe joints bend 10–15° off the plan at every push-off
/// of an undisturbed walk (the contact spheres load them), so they would mark every walk.
pub const DEPARTURE_SKIP: [&str; 2] = ["mtp_angle_l", "mtp_angle_r"];

/// Where a walk left its plan: the first node at which a joint angle is [`DEPARTURE_DEG`] off the chained
/// plan. For a walk that falls, this names the joint, the phase and the feet that gave way first.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Departure {
    /// Time (s from the walk's start).
    pub time_s: f64,
    /// Node of the chained plan.
    pub node: usize,
    /// Cycle (1-based).
    pub cycle: usize,
    /// Node within the cycle.
    pub cycle_node: usize,
    /// The pattern's phase at that node (the `phase` column of `trajectory.csv`).
    pub phase: usize,
    /// The planned support: `right single support`, `left single support`, `double support` or `none`.
    pub support: String,
    /// The joint with the largest error.
    pub joint: String,
    /// Its error (degrees, simulated minus planned).
    pub error_deg: f64,
    /// The next largest errors (joint, degrees), up to three.
    pub others: Vec<(String, f64)>,
    /// Simulated minus planned height of the foot points (cm), in `FOOT_POINTS` order (heel_r, toe_r,
    /// heel_l, toe_l).
    pub feet_dz_cm: [f64; 4],
}

impl std::fmt::Display for Departure {
    /// One line: the joint and its error, the time, the cycle, the phase and the planned support.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} {:+.0}° at {:.2} s (cycle {}, phase {}, {})",
            self.joint, self.error_deg, self.time_s, self.cycle, self.phase, self.support
        )
    }
}

/// The first node of `rec` at which a joint of `plan` (but the [`DEPARTURE_SKIP`] toes) is more than
/// `threshold_deg` off (see [`Departure`]).
pub fn departure(
    plan: &Plan,
    rec: &RunRecord,
    per_cycle: usize,
    active: f64,
    threshold_deg: f64,
) -> Option<Departure> {
    let tr = &plan.traj;
    let nj = tr.joint_names.len();
    let base = tr.q.first().map_or(7, |q| q.len() - nj);
    let joints: Vec<usize> = (0..nj)
        .filter(|&j| !DEPARTURE_SKIP.contains(&tr.joint_names[j].as_str()))
        .collect();
    let error = |k: usize, j: usize| (rec.samples[k].q[base + j] - tr.q[k][base + j]).to_degrees();
    let k = (0..rec.samples.len().min(tr.len()))
        .find(|&k| joints.iter().any(|&j| error(k, j).abs() > threshold_deg))?;
    let s = &rec.samples[k];
    let mut errs: Vec<(usize, f64)> = joints.iter().map(|&j| (j, error(k, j))).collect();
    errs.sort_by(|a, b| b.1.abs().total_cmp(&a.1.abs()).then(a.0.cmp(&b.0)));
    let (j, e) = errs[0];
    let kk = k.min(tr.len().saturating_sub(2));
    let on = |side: Side| {
        tr.contact_frames
            .iter()
            .enumerate()
            .any(|(c, (name, _))| side_of(name) == Some(side) && plan.active(kk, c, active))
    };
    let support = match (on(Side::Right), on(Side::Left)) {
        (true, true) => "double support",
        (true, false) => "right single support",
        (false, true) => "left single support",
        (false, false) => "none",
    };
    let per = per_cycle.max(1);
    Some(Departure {
        time_s: s.t - tr.time[0],
        node: k,
        cycle: k / per + 1,
        cycle_node: k % per,
        phase: tr.phase[k],
        support: support.to_string(),
        joint: tr.joint_names[j].clone(),
        error_deg: e,
        others: errs[1..errs.len().min(4)]
            .iter()
            .map(|&(j, e)| (tr.joint_names[j].clone(), e))
            .collect(),
        feet_dz_cm: std::array::from_fn(|i| 100.0 * (s.feet[i].z - tr.feet[k][i].z)),
    })
}

/// `walk.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct WalkReport {
    /// Cycles asked for.
    pub cycles: usize,
    /// Cycles completed without a fall.
    pub completed_cycles: usize,
    /// Whether it fell ([`FallConfig::fallen`](crate::config::FallConfig::fallen), or MuJoCo's bad state).
    pub fell: bool,
    /// When (s).
    pub fall_time: Option<f64>,
    /// MuJoCo flagged a bad state, or the pelvis moved faster than
    /// [`DIVERGED_PELVIS_SPEED`](crate::replay::DIVERGED_PELVIS_SPEED) (counted as a fall).
    pub unstable: bool,
    /// Simulated time (s).
    pub simulated_time: f64,
    /// How far the pelvis went forward (m), up to the last sample before a fall.
    pub distance_m: f64,
    /// The plan's stride (m) and cycle duration (s).
    pub planned_stride_m: f64,
    /// The plan's cycle duration (s).
    pub cycle_time_s: f64,
    /// Largest per-cycle CoM RMS drift (cm).
    pub worst_com_rms_cm: f64,
    /// The push start times of each phase within a cycle (s from the cycle's start).
    pub phase_times_s: Vec<(String, f64)>,
    /// The disturbances.
    pub disturbance: Disturbance,
    /// Per cycle.
    pub per_cycle: Vec<CycleReport>,
    /// MuJoCo time step (s).
    pub timestep: f64,
    /// Where the walk first left its plan by [`DEPARTURE_DEG`] (none if it never did).
    #[serde(default)]
    pub departure: Option<Departure>,
}

/// A finished walk: the report, the record and the chained plan (for `walk.csv`).
pub struct Walk {
    /// `walk.json`.
    pub report: WalkReport,
    /// The replay.
    pub record: RunRecord,
    /// The chained plan.
    pub plan: Plan,
}

impl Walk {
    /// `walk.csv`: the simulated state per node reached, against the chained plan, and the simulated heel and
    /// toe points (FOOT_POINTS) at the end.
    pub fn csv(&self) -> String {
        let tr = &self.plan.traj;
        let n = self.plan.nodes();
        let per = n / self.report.cycles.max(1);
        let mut out = String::from(
            "time,cycle,node,com_x,com_y,com_z,plan_com_x,plan_com_y,plan_com_z,base_x,base_y,base_z,\
             plan_base_x,plan_base_y,plan_base_z",
        );
        for j in &tr.joint_names {
            out.push_str(&format!(",{j}"));
        }
        for p in gait_optimizer::gait::trajectory::FOOT_POINTS {
            out.push_str(&format!(",{p}_x,{p}_y,{p}_z"));
        }
        out.push('\n');
        for (k, s) in self.record.samples.iter().enumerate() {
            let c = &tr.com[k];
            let q = &tr.q[k];
            out.push_str(&format!(
                "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
                s.t,
                (k / per.max(1)).min(self.report.cycles.saturating_sub(1)) + 1,
                k,
                s.com.x,
                s.com.y,
                s.com.z,
                c.x,
                c.y,
                c.z,
                s.q[0],
                s.q[1],
                s.q[2],
                q[0],
                q[1],
                q[2]
            ));
            for j in 0..tr.joint_names.len() {
                out.push_str(&format!(",{}", s.q[7 + j]));
            }
            for p in &s.feet {
                out.push_str(&format!(",{},{},{}", p.x, p.y, p.z));
            }
            out.push('\n');
        }
        out
    }
}

/// The part of a chained plan and its record over nodes `a..=b` (a sub-plan for [`mode_report`]).
fn slice(plan: &Plan, rec: &RunRecord, a: usize, b: usize) -> (Plan, RunRecord) {
    let tr = &plan.traj;
    let mut t = tr.clone();
    t.time = tr.time[a..=b].to_vec();
    t.phase = tr.phase[a..=b].to_vec();
    t.q = tr.q[a..=b].to_vec();
    t.v = tr.v[a..=b].to_vec();
    t.tau = tr.tau[a..=b].to_vec();
    t.forces = tr.forces[a..=b].to_vec();
    t.com = tr.com[a..=b].to_vec();
    t.feet = tr.feet[a..=b].to_vec();
    let p = Plan {
        model: plan.model.clone(),
        traj: t,
        gains: Gains {
            k: plan.gains.k[a..b].to_vec(),
        },
        frames: plan.frames[a..=b].to_vec(),
        frame_ids: plan.frame_ids.clone(),
    };
    let mut r = rec.clone();
    let ns = rec.samples.len();
    r.samples = rec.samples[a.min(ns)..(b + 1).min(ns)].to_vec();
    r.intervals = rec.intervals[a..b].to_vec();
    r.fell = rec.fell && rec.fall_time.is_some_and(|t| t < tr.time[b] + 1e-9);
    r.fall_time = rec.fall_time.filter(|_| r.fell);
    (p, r)
}

/// How far the pelvis went forward (m), from the first sample to the last one taken before the fall (all of
/// them without a fall): the sample at the fall's instant can hold a diverged state, and a distance read from
/// it is not walked.
fn walked(samples: &[NodeSample], fall_time: Option<f64>) -> f64 {
    let standing = samples
        .iter()
        .rposition(|s| fall_time.is_none_or(|t| s.t < t))
        .unwrap_or(0);
    samples
        .get(standing)
        .map_or(0.0, |s| s.q[0] - samples[0].q[0])
}

/// Each push of `dist` as its start (s, absolute) and its horizontal force (N, world x and y) over
/// [`PUSH_DURATION`]: at its time, or at its phase of its cycle.
fn push_schedule(
    dist: &Disturbance,
    phases: &[(PushPhase, f64)],
    t0: f64,
    period: f64,
) -> Vec<(f64, [f64; 2])> {
    dist.push
        .iter()
        .map(|p| {
            let start = match (p.time, p.phase) {
                (Some(t), _) => t0 + t,
                (None, Some(ph)) => {
                    let at = phases.iter().find(|(q, _)| *q == ph).map_or(0.0, |x| x.1);
                    t0 + (p.cycle - 1) as f64 * period + at
                }
                _ => t0,
            };
            let a = p.direction_deg.to_radians();
            let f = p.impulse_ns / PUSH_DURATION;
            (start, [f * a.cos(), f * a.sin()])
        })
        .collect()
}

/// The MuJoCo settings of a walk: `mcfg_dist` with the tilt's axis on the walkway's middle line (the mean y
/// of the plan's foot points) and the floor step's patch on the chained plan.
fn floor_of(
    plan: &Plan,
    chained: &Plan,
    dist: &Disturbance,
    mcfg_dist: &MujocoConfig,
    active: f64,
) -> Result<MujocoConfig, ValidateError> {
    let mut mcfg = mcfg_dist.clone();
    if mcfg.floor.tilt_deg != 0.0 {
        let ys: Vec<f64> = plan.traj.feet.iter().flatten().map(|p| p.y).collect();
        mcfg.floor.tilt_axis_y = ys.iter().sum::<f64>() / ys.len().max(1) as f64;
    }
    if let Some(st) = &dist.step {
        let patch = step_patch(chained, plan.nodes(), st, mcfg.floor.height, active)?;
        mcfg.floor.patches.push(patch);
        mcfg.check("[disturbance] step").map_err(|e| {
            bad(
                "[disturbance]",
                "step",
                format!("{st:?}"),
                &format!("its floor patch is refused: {e}"),
            )
        })?;
    }
    Ok(mcfg)
}

/// The floor of a walk's MuJoCo settings `mcfg` (floor and step patches, [`floor_of`]) as heights above the
/// plan's floor: `mcfg_dist`'s floor less `dist`'s offset is the plan's.
fn floor_map(dist: &Disturbance, mcfg_dist: &MujocoConfig, mcfg: &MujocoConfig) -> FloorMap {
    let plan_floor = mcfg_dist.floor.height - dist.floor_offset_m;
    FloorMap {
        base_m: mcfg.floor.height - plan_floor,
        patches: mcfg
            .floor
            .patches
            .iter()
            .map(|p| (p.x, p.y, p.height - plan_floor))
            .collect(),
    }
}

/// Walks `plan` for `cycles` cycles under `dist` (already checked into `mcfg_dist`, [`Disturbance::check`]).
pub fn walk(
    plan: &Plan,
    cycles: usize,
    vcfg: &ValidationConfig,
    mcfg_dist: &MujocoConfig,
    dist: &Disturbance,
) -> Result<Walk, ValidateError> {
    walk_with(plan, cycles, vcfg, mcfg_dist, dist, &Control::ClosedLoop)
}

/// [`walk`] with another control law (`Control::Policy`: the receding-horizon MPC of [`crate::mpc`]).
pub fn walk_with(
    plan: &Plan,
    cycles: usize,
    vcfg: &ValidationConfig,
    mcfg_dist: &MujocoConfig,
    dist: &Disturbance,
    control: &Control,
) -> Result<Walk, ValidateError> {
    let cycles = cycles.max(1);
    let n = plan.nodes();
    let (chained, stride) = chain(plan, cycles)?;
    let period = plan.traj.time[n] - plan.traj.time[0];
    let active = vcfg.plan_check.active_force_n;
    let mcfg = floor_of(plan, &chained, dist, mcfg_dist, active)?;
    if let Control::Policy(p) = control {
        let told = floor_map(dist, mcfg_dist, &mcfg);
        p.0.lock()
            .map_err(|_| ValidateError::Plan {
                file: "walk".into(),
                message: "the control law panicked".into(),
            })?
            .tell_floor(&told);
    }
    let mut sim = Sim::new(&chained, &mcfg)?;
    if dist.mass_scale != 1.0 {
        sim.mj.scale_inertias(dist.mass_scale)?;
    }
    let phases = phase_times(plan, active);
    let t0 = chained.traj.time[0];
    let pushes = push_schedule(dist, &phases, t0, period);
    let rec = {
        let nj = chained.traj.joint_names.len();
        let pelvis = sim.mj.id(crate::mujoco::ObjKind::Body, PELVIS)?;
        let mut hook = Perturber {
            plan: &chained,
            pushes,
            pelvis,
            noise: dist.torque_noise,
            rng: rand_chacha::ChaCha8Rng::seed_from_u64(dist.seed),
            node_noise: DVector::zeros(nj),
            noise_node: None,
            delay: dist.delay_steps,
            history: vec![DVector::zeros(nj); dist.delay_steps + 1],
            head: 0,
            filled: 0,
        };
        replay_hooked(
            &chained,
            &sim,
            control,
            vcfg,
            AppliedForces::None,
            &mut hook,
        )?
    };
    let floor = mcfg_dist.floor.height;
    let weight = plan.model.total_mass() * plan.model.gravity.linear.norm();
    let mut per_cycle = Vec::with_capacity(cycles);
    let mut prev_heel: Option<f64> = None;
    let reached = rec.samples.len();
    let tr = &chained.traj;
    for c in 0..cycles {
        let (a, b) = (c * n, (c + 1) * n);
        if a >= reached {
            break;
        }
        let (sp, sr) = slice(&chained, &rec, a, b);
        let r = mode_report(
            &sp,
            &sr,
            floor,
            weight,
            active,
            vcfg.metrics.com_drift_limit_cm,
            vcfg.metrics.cop_min_vertical_bw,
        );
        let distance = walked(&sr.samples, sr.fall_time);
        // Mean stance positions of the heels (FOOT_POINTS: heel_r, toe_r, heel_l, toe_l).
        let stance = |side: Side, point: usize| -> Option<(f64, f64)> {
            let mut acc = (0.0, 0.0, 0usize);
            for (i, s) in sr.samples.iter().enumerate() {
                let k = (a + i).min(tr.len() - 2);
                let on = tr.contact_frames.iter().enumerate().any(|(ci, (name, _))| {
                    side_of(name) == Some(side) && chained.active(k, ci, active)
                });
                if on {
                    acc.0 += s.feet[point].x;
                    acc.1 += s.feet[point].y;
                    acc.2 += 1;
                }
            }
            (acc.2 > 0).then(|| (acc.0 / acc.2 as f64, acc.1 / acc.2 as f64))
        };
        let (hr, hl) = (stance(Side::Right, 0), stance(Side::Left, 2));
        let stride_m = match (hr, prev_heel) {
            (Some(h), Some(p)) => Some(h.0 - p),
            _ => None,
        };
        prev_heel = hr.map(|h| h.0);
        let peak = sr.intervals.iter().map(|i| i.peak_fz).fold(0.0, f64::max) / weight;
        per_cycle.push(CycleReport {
            cycle: c + 1,
            completed: !sr.fell && sr.samples.len() == b - a + 1,
            com_rms_cm: r.com_rms_cm,
            com_max_cm: r.com_max_cm,
            base_rms_cm: r.base_pos_rms_cm,
            distance_m: distance,
            stride_m,
            step_width_m: match (hr, hl) {
                (Some(r), Some(l)) => Some((l.1 - r.1).abs()),
                _ => None,
            },
            landing_max_cm: r.landing_max_cm,
            stance_slip_cm: r.stance_slip_cm,
            peak_grf_bw: peak,
            fall_time: sr.fall_time,
        });
    }
    let completed_cycles = per_cycle.iter().take_while(|c| c.completed).count();
    let distance = walked(&rec.samples, rec.fall_time);
    let report = WalkReport {
        cycles,
        completed_cycles,
        fell: rec.fell,
        fall_time: rec.fall_time,
        unstable: rec.unstable,
        simulated_time: rec.duration,
        distance_m: distance,
        planned_stride_m: stride,
        cycle_time_s: period,
        worst_com_rms_cm: per_cycle.iter().map(|c| c.com_rms_cm).fold(0.0, f64::max),
        phase_times_s: phases
            .iter()
            .map(|(p, t)| (p.name().to_string(), *t))
            .collect(),
        disturbance: dist.clone(),
        per_cycle,
        timestep: rec.timestep,
        departure: departure(&chained, &rec, n, active, DEPARTURE_DEG),
    };
    Ok(Walk {
        report,
        record: rec,
        plan: chained,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(t: f64, x: f64) -> NodeSample {
        let mut q = DVector::zeros(7);
        q[0] = x;
        NodeSample {
            t,
            q,
            com: nalgebra::Vector3::zeros(),
            feet: [nalgebra::Vector3::zeros(); 4],
            contacts: Vec::new(),
        }
    }

    #[test]
    fn the_distance_walked_stops_before_the_fall() {
        let s = [sample(0.0, 0.5), sample(0.01, 0.51), sample(0.02, 234.6)];
        // No fall: to the last sample.
        assert!((walked(&s, None) - 234.1).abs() < 1e-12);
        // A fall at the last sample's instant: its diverged state is not walked.
        assert!((walked(&s, Some(0.02)) - 0.01).abs() < 1e-12);
        // A fall between samples: every sample before it counts.
        assert!((walked(&s, Some(0.025)) - 234.1).abs() < 1e-12);
        // A fall at the start, or no sample: nothing walked.
        assert_eq!(walked(&s, Some(0.0)), 0.0);
        assert_eq!(walked(&[], Some(1.0)), 0.0);
    }

    #[test]
    fn a_disturbance_file_reads_and_bad_values_are_refused_by_name() {
        let d = Disturbance::from_toml_str(
            "[disturbance]\nfriction = 0.5\n[[disturbance.push]]\nimpulse_ns = 10.0\ndirection_deg = 0.0\nphase = \"mid_stance_r\"\n",
            "d.toml",
        )
        .unwrap();
        assert_eq!(d.friction, Some(0.5));
        assert_eq!(d.push[0].phase, Some(PushPhase::MidStanceR));
        assert_eq!(d.push[0].cycle, 1);
        let m = d.check("d.toml", &MujocoConfig::default()).unwrap();
        assert_eq!(m.contact.friction[0], 0.5);
        let d = Disturbance::from_toml_str("tilt_deg = -2.0\n", "d.toml").unwrap();
        assert_eq!(
            d.check("d.toml", &MujocoConfig::default())
                .unwrap()
                .floor
                .tilt_deg,
            -2.0
        );
        let d = Disturbance::from_toml_str(
            "[disturbance.step]\nfoot = \"left\"\ncycle = 3\nheight_m = -0.01\n",
            "d.toml",
        )
        .unwrap();
        assert_eq!(
            d.step,
            Some(FloorStep {
                foot: Side::Left,
                cycle: 3,
                height_m: -0.01
            })
        );
        // A time constant MuJoCo would raise.
        let d = Disturbance {
            time_constant: Some(0.003),
            ..Default::default()
        };
        let e = d
            .check("d.toml", &MujocoConfig::default())
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("d.toml") && e.contains("disturbance.time_constant") && e.contains("0.003"),
            "{e}"
        );
        let d = Disturbance {
            push: vec![Push {
                impulse_ns: 5.0,
                direction_deg: 0.0,
                time: Some(0.2),
                phase: Some(PushPhase::MidStanceL),
                cycle: 1,
            }],
            ..Default::default()
        };
        let e = d
            .check("d.toml", &MujocoConfig::default())
            .unwrap_err()
            .to_string();
        assert!(e.contains("push[0]") && e.contains("exactly one"), "{e}");
        let e = Disturbance::from_toml_str("[disturbance]\nslip = 1\n", "d.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("d.toml") && e.contains("slip"), "{e}");
        for (d, field) in [
            (
                Disturbance {
                    mass_scale: 3.0,
                    ..Default::default()
                },
                "mass_scale",
            ),
            (
                Disturbance {
                    torque_noise: -0.1,
                    ..Default::default()
                },
                "torque_noise",
            ),
            (
                Disturbance {
                    floor_offset_m: 0.5,
                    ..Default::default()
                },
                "floor_offset_m",
            ),
            (
                Disturbance {
                    tilt_deg: 6.0,
                    ..Default::default()
                },
                "disturbance.tilt_deg",
            ),
            (
                Disturbance {
                    step: Some(FloorStep {
                        foot: Side::Left,
                        cycle: 0,
                        height_m: 0.01,
                    }),
                    ..Default::default()
                },
                "disturbance.step.cycle",
            ),
            (
                Disturbance {
                    step: Some(FloorStep {
                        foot: Side::Left,
                        cycle: 2,
                        height_m: 0.2,
                    }),
                    ..Default::default()
                },
                "disturbance.step.height_m",
            ),
            (
                Disturbance {
                    tilt_deg: 1.0,
                    step: Some(FloorStep {
                        foot: Side::Left,
                        cycle: 2,
                        height_m: 0.01,
                    }),
                    ..Default::default()
                },
                "is not modelled",
            ),
        ] {
            let e = d
                .check("d.toml", &MujocoConfig::default())
                .unwrap_err()
                .to_string();
            assert!(e.contains(field), "{e}");
        }
    }

    /// Chaining a plan: `cycles × N + 1` nodes, each cycle's base and contact frames moved one stride, the
    /// gains repeated.
    #[test]
    fn chaining_moves_each_cycle_one_stride() {
        let plan = crate::defect::tests::free_plan(0.01);
        let n = plan.nodes();
        let (c, stride) = chain(&plan, 3).unwrap();
        assert_eq!(c.nodes(), 3 * n);
        assert_eq!(c.gains.k.len(), 3 * n);
        assert!((stride - (plan.traj.q[n][0] - plan.traj.q[0][0])).abs() < 1e-15);
        for cyc in 0..3 {
            for k in 0..n {
                let i = cyc * n + k;
                assert!((c.traj.q[i][0] - plan.traj.q[k][0] - cyc as f64 * stride).abs() < 1e-12);
                assert_eq!(
                    c.traj.q[i].rows(1, plan.traj.q[k].len() - 1),
                    plan.traj.q[k].rows(1, plan.traj.q[k].len() - 1)
                );
                assert_eq!(c.gains.k[i], plan.gains.k[k]);
                for (f, g) in c.frames[i].iter().zip(&plan.frames[k]) {
                    assert!((f.0.x - g.0.x - cyc as f64 * stride).abs() < 1e-9);
                    assert!((f.0.y - g.0.y).abs() < 1e-9 && (f.0.z - g.0.z).abs() < 1e-9);
                }
            }
        }
    }
}
