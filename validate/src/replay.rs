//! Replay of a plan in MuJoCo 2.2 at MuJoCo's time step, with a zero-order hold of each node's control over
//! `[t_k, t_{k+1})`: open loop, closed loop with the plan's feedback gains, or a joint PD.
//!
//! **Feedback law** (Crocoddyl's, the contract of `gains.bin`): `u = u*_k − K_k (x ⊖ x*)` with
//! `x ⊖ x* = (difference(q*, q), v − v*)`, `difference(q*, q) = q ⊖ q*` the optimizer's
//! [`configuration::difference`] (the free flyer's part is `log6(M*⁻¹ M)`, in the pelvis frame), and `x` the
//! MuJoCo state converted to Pinocchio's convention by [`StateMap`](crate::convert::StateMap) at every MuJoCo step. The reference `x*` is
//! node `k`'s state or, with `replay.interpolate_reference`, the plan interpolated between nodes `k` and `k+1`
//! ([`Plan::reference`]). Controls are clamped to the actuators' `ctrlrange` before they are logged.
//!
//! **Timing of a step.** Each step is `mj_step1` (kinematics, CoM, contacts at the current state: the node
//! samples are taken here), the control from that state, then `mj_step2` (constraint forces of that state, then
//! the integration): the contact forces read after `mj_step2` are those that act over the step. The Euler and
//! implicit integrators support this split; RK4 does not, so under RK4 a step is `mj_forward` (the samples and
//! the control's state) then a whole `mj_step`; RK4 is refused with contacts enabled (MuJoCo 2.2.2 aborted).
//! With `replay.stepping = "exact"` node `k`'s interval is `⌈dt_k/dt⌉` equal steps (a copy of the model per step
//! size) and node `k` is sampled at `t_k`; with `"grid"`, steps of `dt` and node `k` sampled at step
//! `round((t_k − t_0)/dt)`.

use crate::config::{ForcePoint, NodeStepping, PdConfig, ValidationConfig};
use crate::error::ValidateError;
use crate::mujoco::{MjData, MjModel, MujocoError, ObjKind, WarningCount};
use crate::plan::Plan;
pub use crate::sim::{
    FOOT_LEFT, FOOT_RIGHT, RIGID_PREFIX, RigidPoint, Sim, apply_plan_wrenches, foot_of_frame,
    point_drift,
};
use crate::sys;
use gait_optimizer::algorithms::configuration;
use gait_optimizer::multibody::Model;
use gait_optimizer::outputs::{ControlLaw, ModeSpec};
use nalgebra::{DMatrix, DVector, Vector3};
use std::time::Instant;

/// `x ⊖ x* = (difference(q*, q), v − v*)`: the tangent vector (`2 nv`) of the gains' columns.
pub fn state_error(
    model: &Model,
    q_ref: &DVector<f64>,
    v_ref: &DVector<f64>,
    q: &DVector<f64>,
    v: &DVector<f64>,
) -> DVector<f64> {
    let nv = model.nv;
    let mut dx = DVector::zeros(2 * nv);
    let dq = configuration::difference(model, q_ref, q);
    dx.rows_mut(0, nv).copy_from(&dq);
    dx.rows_mut(nv, nv).copy_from(&(v - v_ref));
    dx
}

/// `u = u* − K dx`.
pub fn feedback(u_ref: &DVector<f64>, k: &DMatrix<f64>, dx: &DVector<f64>) -> DVector<f64> {
    u_ref - k * dx
}

/// How the torques are computed during a replay.
#[derive(Clone, Debug, PartialEq)]
pub enum Control {
    /// `τ = τ*_k`.
    OpenLoop,
    /// `τ = τ*_k − K_k (x ⊖ x*)`.
    ClosedLoop,
    /// `τ = [τ*_k] + kp_j (q* − q) + kd_j (v* − v)` on the joints, gains scaled by the joints' inertias
    /// ([`Control::pd`]).
    Pd {
        /// Stiffness per trajectory joint (N·m/rad).
        kp: Vec<f64>,
        /// Damping per trajectory joint (N·m·s/rad).
        kd: Vec<f64>,
        /// Add `τ*_k`.
        feedforward: bool,
    },
    /// A controller with its own state, called every MuJoCo step (`gait walk --mpc`: receding-horizon FDDP).
    Policy(SharedPolicy),
}

/// A stateful control law the replay calls every MuJoCo step from the measured state.
pub trait Policy: Send {
    /// The control at time `t` (s, absolute) while chained-plan node `k` is held, from `(q, v)` (Pinocchio's
    /// convention), into `u` (per trajectory joint). When the law's own joint velocity gains changed, it writes
    /// them (per trajectory joint, ≥ 0) into `damping` and returns true: the replay then applies them as
    /// implicit joint damping, as it does the plan's gains.
    fn control(
        &mut self,
        k: usize,
        t: f64,
        q: &DVector<f64>,
        v: &DVector<f64>,
        u: &mut DVector<f64>,
        damping: &mut [f64],
    ) -> Result<bool, ValidateError>;

    /// The walk's floor, told before its first step (heights above the plan's floor): a law that perceives
    /// the floor uses it (`gait walk --mpc --mpc-terrain`), others ignore it (the default).
    fn tell_floor(&mut self, floor: &crate::walk::FloorMap) {
        let _ = floor;
    }
}

/// A [`Policy`] shared with the caller (who reads its records after the replay).
#[derive(Clone)]
pub struct SharedPolicy(pub std::sync::Arc<std::sync::Mutex<dyn Policy>>);

impl std::fmt::Debug for SharedPolicy {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("SharedPolicy")
    }
}

impl PartialEq for SharedPolicy {
    fn eq(&self, other: &Self) -> bool {
        std::sync::Arc::ptr_eq(&self.0, &other.0)
    }
}

impl Control {
    /// The control of a law: the PD's gains from `pd` ([`Control::pd`]).
    pub fn for_law(law: ControlLaw, plan: &Plan, pd: &PdConfig) -> Control {
        match law {
            ControlLaw::OpenLoop => Control::OpenLoop,
            ControlLaw::Gains => Control::ClosedLoop,
            ControlLaw::Pd => Control::pd(plan, pd),
        }
    }

    /// The PD baseline of `cfg`: `kp_j = (2πf)² M_jj`, `kd_j = 2ζ(2πf) M_jj` with `M_jj` the diagonal of the
    /// mass matrix at the plan's `q_0`.
    pub fn pd(plan: &Plan, cfg: &PdConfig) -> Control {
        let mut data = gait_optimizer::multibody::Data::new(&plan.model);
        let m = gait_optimizer::algorithms::crba(&plan.model, &mut data, &plan.traj.q[0]).clone();
        let w = 2.0 * std::f64::consts::PI * cfg.frequency_hz;
        let nj = plan.traj.joint_names.len();
        Control::Pd {
            kp: (0..nj).map(|j| w * w * m[(6 + j, 6 + j)]).collect(),
            kd: (0..nj)
                .map(|j| 2.0 * cfg.damping_ratio * w * m[(6 + j, 6 + j)])
                .collect(),
            feedforward: cfg.feedforward,
        }
    }
}

/// Restores the models' dof damping and control clamping changed by a replay's implicit gains, however the
/// replay ends.
struct DampingGuard<'a> {
    models: Vec<&'a MjModel>,
    dofs: Vec<usize>,
    original: Vec<f64>,
    /// Per model, whether MuJoCo clamped `ctrl` before the replay (switched off while `dofs` carry gains).
    clamping: Vec<bool>,
}

impl<'a> DampingGuard<'a> {
    /// Records the damping of `dofs` and, when there are any, switches MuJoCo's `ctrl` clamping off: the
    /// replay clamps the law's torque and adds the implicit damping's compensation `d·v` after it, so that
    /// the joint's net torque (`ctrl − d·v⁺`) is the clamped law's; MuJoCo clamping `ctrl` again would let
    /// the damping act beyond the actuator's range.
    fn new(models: &[&'a MjModel], dofs: &[usize]) -> Result<Self, MujocoError> {
        let original = dofs
            .iter()
            .map(|&d| models[0].dof_damping(d))
            .collect::<Result<_, _>>()?;
        let clamping = models.iter().map(|m| m.ctrl_clamping()).collect();
        if !dofs.is_empty() {
            for m in models {
                // SAFETY: before the replay's first step; the replay is the models' only user (see set_damping).
                unsafe { m.set_ctrl_clamping_shared(false) };
            }
        }
        Ok(Self {
            models: models.to_vec(),
            dofs: dofs.to_vec(),
            original,
            clamping,
        })
    }
}

impl Drop for DampingGuard<'_> {
    fn drop(&mut self) {
        for (m, &clamp) in self.models.iter().zip(&self.clamping) {
            for (&dof, &d) in self.dofs.iter().zip(&self.original) {
                // SAFETY: the replay's data is no longer stepping when the guard drops. The values were read
                // from this model, so the call cannot fail.
                let _ = unsafe { m.set_dof_damping_shared(dof, d) };
            }
            // SAFETY: as above.
            unsafe { m.set_ctrl_clamping_shared(clamp) };
        }
    }
}

/// The simulated state at a node time.
#[derive(Clone, Debug)]
pub struct NodeSample {
    /// Simulation time (s).
    pub t: f64,
    /// Configuration (Pinocchio's convention).
    pub q: DVector<f64>,
    /// Whole-body CoM (m).
    pub com: Vector3<f64>,
    /// The [`FOOT_POINTS`](gait_optimizer::gait::trajectory::FOOT_POINTS) (m).
    pub feet: [Vector3<f64>; 4],
    /// The trajectory's contact frames (m).
    pub contacts: Vec<Vector3<f64>>,
}

/// The simulated ground reaction over one node interval.
#[derive(Clone, Debug, Default)]
pub struct Interval {
    /// `∫ F dt` (N·s, world, on the body).
    pub impulse: Vector3<f64>,
    /// `∫ M dt` about the world origin (N·m·s).
    pub moment_impulse: Vector3<f64>,
    /// `∫ F_z dt` per foot, right then left (N·s): MuJoCo's contact forces on the spheres of each foot (or,
    /// with applied plan forces, the plan's vertical forces of each foot's frames).
    pub fz_impulse_feet: [f64; 2],
    /// Simulated time in the interval (s).
    pub duration: f64,
    /// Largest total vertical force of a step (N).
    pub peak_fz: f64,
}

/// Everything a replay records.
#[derive(Clone, Debug)]
pub struct RunRecord {
    /// Node samples, from node 0 up to the last node reached.
    pub samples: Vec<NodeSample>,
    /// Per running node: the simulated ground reaction (with applied plan forces: the applied wrench).
    pub intervals: Vec<Interval>,
    /// The pelvis fell below the threshold, or the simulation went unstable.
    pub fell: bool,
    /// When (s).
    pub fall_time: Option<f64>,
    /// MuJoCo flagged a bad position, velocity or acceleration (it then resets the state), or the pelvis moved
    /// faster than [`DIVERGED_PELVIS_SPEED`].
    pub unstable: bool,
    /// Steps simulated.
    pub steps: usize,
    /// Simulated time (s): the sum of the steps' lengths (with exact stepping a step is `dt_k / ⌈dt_k/dt⌉`,
    /// not the model's time step).
    pub duration: f64,
    /// Steps where at least one motor was clamped.
    pub saturated_steps: usize,
    /// Per trajectory joint: whether its motor was ever clamped.
    pub saturated: Vec<bool>,
    /// Largest penetration of a contact sphere into the floor (m).
    pub max_penetration: f64,
    /// Largest total vertical force of a step (N).
    pub peak_fz: f64,
    /// MuJoCo's warning counters at the end.
    pub warnings: Vec<WarningCount>,
    /// Wall-clock time in `mj_step1` + `mj_step2` (s).
    pub mujoco_seconds: f64,
    /// Wall-clock time of the whole loop, controls and recording included (s).
    pub loop_seconds: f64,
    /// The time step (s).
    pub timestep: f64,
}

/// The pelvis speed (m/s) above which a replay's state is taken as diverged: no walking, falling or pushed
/// body moves its pelvis this fast, and MuJoCo can integrate a blown-up state for a step before it warns.
pub const DIVERGED_PELVIS_SPEED: f64 = 20.0;

fn bad_state_count(d: &MjData<'_>) -> i32 {
    let w = &d.raw().warning;
    w[sys::mjWARN_BADQPOS as usize].number
        + w[sys::mjWARN_BADQVEL as usize].number
        + w[sys::mjWARN_BADQACC as usize].number
}

/// What acts on the body at its contacts besides MuJoCo's own contacts during a replay.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum AppliedForces {
    /// Nothing: the ground reaction is whatever the model's contacts give.
    None,
    /// The plan's contact wrenches (zero-order hold per node) as external forces, at
    /// `attribution.plan_forces_at`; disable the model's contacts for that
    /// ([`MjModel::set_contacts_enabled`]).
    Plan,
}

impl AppliedForces {
    /// The forces of a replay mode.
    pub fn of(spec: &ModeSpec) -> AppliedForces {
        if spec.plan_forces {
            AppliedForces::Plan
        } else {
            AppliedForces::None
        }
    }
}

/// Replays `plan` in `sim` from the plan's `x0` with `control`, with `forces` applied.
pub fn replay(
    plan: &Plan,
    sim: &Sim,
    control: &Control,
    cfg: &ValidationConfig,
    forces: AppliedForces,
) -> Result<RunRecord, ValidateError> {
    replay_observed(plan, sim, control, cfg, forces, &mut |_| Ok(()))
}

/// One MuJoCo step of a replay, as seen by the observer of [`replay_observed`]: called after the step's
/// `mj_step2`, so `data`'s contacts and constraint forces are those that acted over the step, its state the
/// state after it.
pub struct StepView<'a, 'm> {
    /// Node whose control was held.
    pub node: usize,
    /// Time at the step's start (s).
    pub t: f64,
    /// Step length (s).
    pub h: f64,
    /// The state at the step's start (Pinocchio's convention), the one the control was computed from.
    pub q: &'a DVector<f64>,
    /// Its velocity.
    pub v: &'a DVector<f64>,
    /// The control before clamping to the actuators' ranges (per trajectory joint).
    pub u: &'a DVector<f64>,
    /// MuJoCo's data after the step.
    pub data: &'a MjData<'m>,
}

/// The stepping schedule of a replay: node `k`'s control is held over steps `node_step[k] .. node_step[k+1]`
/// of `h[k]` each (see the module docs for `exact` and `grid`), on a copy of the model per step size.
struct Schedule {
    exact: bool,
    dt: f64,
    t0: f64,
    node_step: Vec<usize>,
    h: Vec<f64>,
    /// One model per distinct step size other than `dt` (copies of the simulation's model).
    models: Vec<MjModel>,
    /// Per node: its model in `models`, `None` for the simulation's own.
    node_model: Vec<Option<usize>>,
}

impl Schedule {
    fn new(plan: &Plan, mj: &MjModel, stepping: NodeStepping) -> Result<Schedule, MujocoError> {
        let tr = &plan.traj;
        let dt = mj.timestep();
        let n = plan.nodes();
        let t0 = tr.time[0];
        let exact = stepping == NodeStepping::Exact;
        let (node_step, h): (Vec<usize>, Vec<f64>) = if exact {
            let mut ns = vec![0usize];
            let mut h = Vec::with_capacity(n);
            for k in 0..n {
                let dtk = tr.time[k + 1] - tr.time[k];
                let m = ((dtk / dt) - 1e-9).ceil().max(1.0) as usize;
                ns.push(ns[k] + m);
                h.push(dtk / m as f64);
            }
            (ns, h)
        } else {
            (
                tr.time
                    .iter()
                    .map(|t| ((t - t0) / dt).round() as usize)
                    .collect(),
                vec![dt; n],
            )
        };
        let mut models: Vec<MjModel> = Vec::new();
        let mut node_model: Vec<Option<usize>> = Vec::with_capacity(n);
        for &hk in &h {
            if (hk - dt).abs() <= 1e-15 * dt {
                node_model.push(None);
            } else if let Some(i) = models
                .iter()
                .position(|m| (m.timestep() - hk).abs() <= 1e-15 * hk)
            {
                node_model.push(Some(i));
            } else {
                models.push(mj.copy_with_timestep(hk)?);
                node_model.push(Some(models.len() - 1));
            }
        }
        Ok(Schedule {
            exact,
            dt,
            t0,
            node_step,
            h,
            models,
            node_model,
        })
    }

    /// The number of steps.
    fn total(&self) -> usize {
        self.node_step[self.h.len()]
    }

    /// The node held at step `s`, from the node `k` held at the step before.
    fn node_at(&self, mut k: usize, s: usize) -> usize {
        while k + 1 < self.h.len() && self.node_step[k + 1] <= s {
            k += 1;
        }
        k
    }

    /// Whether step `s` is the first of node `k`.
    fn starts_node(&self, k: usize, s: usize) -> bool {
        s == 0 || self.node_step[k] == s
    }

    /// The time of step `s` of node `k`, from the plan's start (s).
    fn time(&self, times: &[f64], k: usize, s: usize) -> f64 {
        if self.exact {
            times[k] - self.t0 + (s - self.node_step[k]) as f64 * self.h[k]
        } else {
            s as f64 * self.dt
        }
    }

    /// The model that steps node `k`.
    fn model<'a>(&'a self, mj: &'a MjModel, k: usize) -> &'a MjModel {
        self.node_model[k].map_or(mj, |i| &self.models[i])
    }
}

/// The torques of a replay: the control law's state (the feedback held per node, the implicit damping of the
/// gains) and the clamping to the actuators' ranges.
struct Controller<'a> {
    control: &'a Control,
    /// Diagonal velocity gains as implicit joint damping (closed loop only); restored when the run ends.
    implicit: bool,
    dofs: Vec<usize>,
    restore: DampingGuard<'a>,
    gain_damping: Vec<f64>,
    fed_node: Option<usize>,
    /// The control law's output before clamping (per trajectory joint).
    u: DVector<f64>,
    /// The control applied: the law's, then changed by the replay's [`StepHook`] (before clamping).
    applied: DVector<f64>,
}

impl<'a> Controller<'a> {
    fn new(
        plan: &Plan,
        mj: &MjModel,
        control: &'a Control,
        cfg: &ValidationConfig,
        models: &[&'a MjModel],
    ) -> Result<Controller<'a>, MujocoError> {
        let names = &plan.traj.joint_names;
        let implicit = cfg.replay.implicit_damping
            && matches!(control, Control::ClosedLoop | Control::Policy(_))
            && !mj.integrator_is_rk4();
        let dofs: Vec<usize> = if implicit {
            names
                .iter()
                .map(|name| Ok(mj.joint(mj.id(ObjKind::Joint, name)?)?.2))
                .collect::<Result<_, MujocoError>>()?
        } else {
            Vec::new()
        };
        let restore = DampingGuard::new(models, &dofs)?;
        Ok(Controller {
            control,
            implicit,
            gain_damping: vec![0.0; dofs.len()],
            dofs,
            restore,
            fed_node: None,
            u: DVector::zeros(names.len()),
            applied: DVector::zeros(names.len()),
        })
    }

    /// At the first step of node `k`: the implicit damping of node `k`'s velocity gains on `models`.
    fn start_node(
        &mut self,
        plan: &Plan,
        k: usize,
        models: &[&MjModel],
    ) -> Result<(), MujocoError> {
        if !self.implicit || matches!(self.control, Control::Policy(_)) {
            return Ok(());
        }
        let kk = &plan.gains.k[k];
        for j in 0..self.dofs.len() {
            self.gain_damping[j] = kk[(j, plan.model.nv + 6 + j)].max(0.0);
        }
        self.set_damping(models)
    }

    /// `gain_damping` (plus the models' own damping) into the dofs' damping of `models`.
    fn set_damping(&mut self, models: &[&MjModel]) -> Result<(), MujocoError> {
        if !self.implicit {
            return Ok(());
        }
        for (j, &dof) in self.dofs.iter().enumerate() {
            let total_damping = self.restore.original[j] + self.gain_damping[j];
            for m in models {
                // SAFETY: between steps of the only simulation using these models (see set_rigid_node).
                unsafe { m.set_dof_damping_shared(dof, total_damping)? };
            }
        }
        Ok(())
    }

    /// The control of node `k` at time `t` (absolute) and state `(q, v)`, into `self.u`; a [`Policy`]'s new
    /// velocity gains into the implicit damping of `models` (returns whether they changed).
    fn compute(
        &mut self,
        plan: &Plan,
        cfg: &ValidationConfig,
        (k, t): (usize, f64),
        q: &DVector<f64>,
        v: &DVector<f64>,
        models: &[&MjModel],
    ) -> Result<bool, ValidateError> {
        let mut damping_changed = false;
        let tr = &plan.traj;
        let interpolate = cfg.replay.interpolate_reference;
        match self.control {
            Control::Policy(p) => {
                let changed = {
                    let mut guard = p.0.lock().map_err(|_| ValidateError::Plan {
                        file: "policy".into(),
                        message: "the control policy panicked in an earlier step".into(),
                    })?;
                    guard.control(k, t, q, v, &mut self.u, &mut self.gain_damping)?
                };
                if changed {
                    self.set_damping(models)?;
                    damping_changed = self.implicit;
                }
            }
            Control::OpenLoop => self.u.copy_from(&tr.tau[k]),
            Control::ClosedLoop => {
                let at_nodes = cfg.replay.feedback_at_nodes;
                if !(at_nodes && self.fed_node == Some(k)) {
                    let (qr, vr) = plan.reference(k, t, interpolate && !at_nodes);
                    let dx = state_error(&plan.model, &qr, &vr, q, v);
                    self.u = feedback(&tr.tau[k], &plan.gains.k[k], &dx);
                    self.fed_node = Some(k);
                }
            }
            Control::Pd {
                kp,
                kd,
                feedforward,
            } => {
                let (qr, vr) = plan.reference(k, t, interpolate);
                for j in 0..self.u.len() {
                    let ff = if *feedforward { tr.tau[k][j] } else { 0.0 };
                    self.u[j] =
                        ff + kp[j] * (qr[7 + j] - q[7 + j]) + kd[j] * (vr[6 + j] - v[6 + j]);
                }
            }
        }
        Ok(damping_changed)
    }

    /// Writes the control into MuJoCo's `ctrl`, clamped to the actuators' ranges (with the implicit damping,
    /// plus its compensation `d·v`, which MuJoCo does not clamp: [`DampingGuard::new`]); marks the clamped
    /// joints in `rec` and returns whether any was.
    fn write(&self, d: &mut MjData<'_>, sim: &Sim, v: &DVector<f64>, rec: &mut RunRecord) -> bool {
        let mut any = false;
        let ctrl = d.ctrl_mut();
        for j in 0..self.applied.len() {
            let (lo, hi) = sim.ranges[j];
            let c = self.applied[j].clamp(lo, hi);
            if c != self.applied[j] {
                any = true;
                rec.saturated[j] = true;
            }
            // MuJoCo applies −d·v⁺ implicitly: add d·v now so that the explicit part keeps −d·(v − v*).
            ctrl[sim.actuators[j]] = if self.implicit {
                c + self.gain_damping[j] * v[6 + j]
            } else {
                c
            };
        }
        any
    }
}

/// The bilateral targets of node `k` before step `s`: at every step with the `J̇v` compensation (they follow
/// the state), at the nodes only without it.
fn hold_rigid(
    plan: &Plan,
    sim: &Sim,
    d: &MjData<'_>,
    k: usize,
    node_start: bool,
    models: &[&MjModel],
) -> Result<(), MujocoError> {
    if sim.rigid.is_empty() {
        return Ok(());
    }
    if sim.rigid_drift {
        let q = sim.map.q_from_qpos(d.qpos())?;
        let v = sim.map.v_from_qvel(d.qpos(), d.qvel())?;
        sim.set_rigid_node(plan, k, models, Some((&q, &v)))?;
    } else if node_start {
        sim.set_rigid_node(plan, k, models, None)?;
    }
    Ok(())
}

/// The node sample at the current state (after `step1` or `forward`), at time `t`.
fn node_sample(
    d: &MjData<'_>,
    sim: &Sim,
    q: &DVector<f64>,
    t: f64,
) -> Result<NodeSample, MujocoError> {
    let mut feet = [Vector3::zeros(); 4];
    for (i, &site) in sim.foot_sites.iter().enumerate() {
        feet[i] = d.site_xpos(site)?;
    }
    let contacts = sim
        .contact_sites
        .iter()
        .map(|&(site, _)| d.site_xpos(site))
        .collect::<Result<_, _>>()?;
    Ok(NodeSample {
        t,
        q: q.clone(),
        com: d.subtree_com(0)?,
        feet,
        contacts,
    })
}

/// Adds the ground reaction of one step of length `hk` of node `k` to `rec`: MuJoCo's contact forces on the
/// body (after `step2`) or, with applied plan forces, the plan's vertical forces.
fn record_ground(
    rec: &mut RunRecord,
    plan: &Plan,
    sim: &Sim,
    d: &MjData<'_>,
    k: usize,
    hk: f64,
    forces: AppliedForces,
) {
    let iv = &mut rec.intervals[k];
    let mut fz = 0.0;
    match forces {
        AppliedForces::Plan => {
            fz = plan.traj.forces[k].iter().map(|w| w[2]).sum();
            for (w, foot) in plan.traj.forces[k].iter().zip(&sim.frame_foot) {
                if let Some(f) = foot {
                    iv.fz_impulse_feet[*f] += w[2] * hk;
                }
            }
        }
        AppliedForces::None => {
            for c in d.contacts() {
                let on_body = if sim.is_floor(c.geom2) {
                    -c.force
                } else {
                    c.force
                };
                rec.max_penetration = rec.max_penetration.max(-c.dist);
                iv.impulse += on_body * hk;
                iv.moment_impulse += c.pos.cross(&on_body) * hk;
                fz += on_body.z;
                let body_geom = if sim.is_floor(c.geom2) {
                    c.geom1
                } else {
                    c.geom2
                };
                if let Some(Some(f)) = sim.geom_foot.get(body_geom) {
                    iv.fz_impulse_feet[*f] += on_body.z * hk;
                }
            }
        }
    }
    iv.duration += hk;
    iv.peak_fz = iv.peak_fz.max(fz);
    rec.peak_fz = rec.peak_fz.max(fz);
}

/// An empty record of a replay of `plan` at time step `dt`.
fn new_record(plan: &Plan, dt: f64) -> RunRecord {
    let n = plan.nodes();
    RunRecord {
        samples: Vec::with_capacity(n + 1),
        intervals: vec![Interval::default(); n],
        fell: false,
        fall_time: None,
        unstable: false,
        steps: 0,
        duration: 0.0,
        saturated_steps: 0,
        saturated: vec![false; plan.traj.joint_names.len()],
        max_penetration: 0.0,
        peak_fz: 0.0,
        warnings: Vec::new(),
        mujoco_seconds: 0.0,
        loop_seconds: 0.0,
        timestep: dt,
    }
}

/// [`replay`] with `observe` called after every MuJoCo step (measurement harnesses: contact forces per step,
/// slip, saturation). An error of the observer stops the replay and is returned.
pub fn replay_observed(
    plan: &Plan,
    sim: &Sim,
    control: &Control,
    cfg: &ValidationConfig,
    forces: AppliedForces,
    observe: &mut dyn FnMut(&StepView<'_, '_>) -> Result<(), ValidateError>,
) -> Result<RunRecord, ValidateError> {
    struct Observer<'f>(&'f mut dyn FnMut(&StepView<'_, '_>) -> Result<(), ValidateError>);
    impl StepHook for Observer<'_> {
        fn after_step(&mut self, view: &StepView<'_, '_>) -> Result<(), ValidateError> {
            (self.0)(view)
        }
    }
    replay_hooked(plan, sim, control, cfg, forces, &mut Observer(observe))
}

/// What acts on a replay besides its control law, step by step: disturbances (`gait walk`'s pushes, torque
/// noise, control delay) and observers.
pub trait StepHook {
    /// Before MuJoCo's step at time `t` (s, absolute) of node `node`: may change the control `u` (per
    /// trajectory joint, before clamping to the actuators' ranges) and MuJoCo's applied forces in `data`.
    fn before_step(
        &mut self,
        node: usize,
        t: f64,
        u: &mut DVector<f64>,
        data: &mut MjData<'_>,
    ) -> Result<(), ValidateError> {
        let _ = (node, t, u, data);
        Ok(())
    }
    /// After the step, as [`replay_observed`]'s observer.
    fn after_step(&mut self, view: &StepView<'_, '_>) -> Result<(), ValidateError> {
        let _ = view;
        Ok(())
    }
}

/// [`replay`] with `hook` called before and after every MuJoCo step.
pub fn replay_hooked(
    plan: &Plan,
    sim: &Sim,
    control: &Control,
    cfg: &ValidationConfig,
    forces: AppliedForces,
    hook: &mut dyn StepHook,
) -> Result<RunRecord, ValidateError> {
    let tr = &plan.traj;
    let mj = &sim.mj;
    let n = plan.nodes();
    let t0 = tr.time[0];
    let rk4 = mj.integrator_is_rk4();
    if rk4 && mj.contacts_enabled() {
        return Err(MujocoError::Invalid(
            "RK4 with contacts: MuJoCo 2.2.2's constraint solver aborts the process under RK4 (\"Rank-defficient \
             Hessian in HessianDirect\", seen on the s01 gait); use integrator \"Euler\" or \"implicit\" (RK4 is \
             accepted with the contacts disabled, e.g. for the plan-force runs)"
                .into(),
        )
        .into());
    }
    let schedule = Schedule::new(plan, mj, cfg.replay.stepping)?;
    let total = schedule.total();
    let all_models: Vec<&MjModel> = std::iter::once(mj).chain(schedule.models.iter()).collect();
    let mut ctl = Controller::new(plan, mj, control, cfg, &all_models)?;
    let mut d = MjData::new(mj)?;
    let qpos0 = sim.map.qpos_from_q(&tr.q[0])?;
    let qvel0 = sim.map.qvel_from_v(&tr.q[0], &tr.v[0])?;
    d.set_state(qpos0.as_slice(), qvel0.as_slice())?;
    let mut rec = new_record(plan, schedule.dt);
    let mut k = 0usize;
    let mut next_sample = 0usize;
    let loop_start = Instant::now();
    for s in 0..=total {
        k = schedule.node_at(k, s);
        let hk = schedule.h[k];
        let t = schedule.time(&tr.time, k, s);
        let m_step = schedule.model(mj, k);
        let node_start = schedule.starts_node(k, s);
        hold_rigid(plan, sim, &d, k, node_start, &all_models)?;
        if node_start {
            ctl.start_node(plan, k, &all_models)?;
        }
        let tm = Instant::now();
        // RK4 cannot be split: the state's kinematics and contacts by mj_forward, the whole step by mj_step.
        if rk4 {
            d.forward_with(m_step)?;
        } else {
            d.step1_with(m_step)?;
        }
        rec.mujoco_seconds += tm.elapsed().as_secs_f64();
        if bad_state_count(&d) > 0 {
            rec.unstable = true;
            rec.fell = true;
            rec.fall_time = Some(t0 + t);
            break;
        }
        let q = sim.map.q_from_qpos(d.qpos())?;
        let v = sim.map.v_from_qvel(d.qpos(), d.qvel())?;
        if v.fixed_rows::<3>(0).norm() > DIVERGED_PELVIS_SPEED {
            rec.unstable = true;
            rec.fell = true;
            rec.fall_time = Some(t0 + t);
            break;
        }
        while next_sample <= n && schedule.node_step[next_sample] == s {
            rec.samples.push(node_sample(&d, sim, &q, t0 + t)?);
            next_sample += 1;
        }
        if cfg.fall.fallen(tr.q[0][2], q[2], sim.floor_height) {
            rec.fell = true;
            rec.fall_time = Some(t0 + t);
            break;
        }
        if s == total {
            break;
        }
        // A law that changed its implicit damping after `step1`: `step1` again, so that this step's passive
        // forces (−d·v, computed in `step1`) see the damping that `write` compensates and `step2` integrates.
        if ctl.compute(plan, cfg, (k, t0 + t), &q, &v, &all_models)? && !rk4 {
            d.step1_with(m_step)?;
        }
        ctl.applied.copy_from(&ctl.u);
        hook.before_step(k, t0 + t, &mut ctl.applied, &mut d)?;
        if ctl.write(&mut d, sim, &v, &mut rec) {
            rec.saturated_steps += 1;
        }
        if forces == AppliedForces::Plan {
            let points: Option<Vec<Vector3<f64>>> = (cfg.attribution.plan_forces_at
                == ForcePoint::PlanPoint)
                .then(|| plan.frames[k].iter().map(|(p, _)| *p).collect());
            let (f, m) = apply_plan_wrenches(&mut d, sim, &tr.forces[k], points.as_deref())?;
            let iv = &mut rec.intervals[k];
            iv.impulse += f * hk;
            iv.moment_impulse += m * hk;
        }
        let tm = Instant::now();
        if rk4 {
            d.step_with(m_step)?;
        } else {
            d.step2_with(m_step)?;
        }
        rec.mujoco_seconds += tm.elapsed().as_secs_f64();
        rec.steps += 1;
        rec.duration += hk;
        hook.after_step(&StepView {
            node: k,
            t: t0 + t,
            h: hk,
            q: &q,
            v: &v,
            u: &ctl.applied,
            data: &d,
        })?;
        if bad_state_count(&d) > 0 {
            rec.unstable = true;
            rec.fell = true;
            rec.fall_time = Some(t0 + t + hk);
            break;
        }
        record_ground(&mut rec, plan, sim, &d, k, hk, forces);
    }
    rec.loop_seconds = loop_start.elapsed().as_secs_f64();
    rec.warnings = d.warnings();
    Ok(rec)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::convert::StateMap;
    use gait_mjcf::{MujocoConfig, to_mjcf};
    use gait_optimizer::algorithms::contact::ContactKind;
    use gait_optimizer::multibody::Model;
    use rand::{Rng, SeedableRng};

    fn s01() -> Model {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
        gait_optimizer::human::subject_model_files(
            &root.join("models/wholebody.toml"),
            &root.join("models/subjects/s01.toml"),
        )
        .expect("s01")
        .0
    }

    /// The error is the optimizer's own `x ⊖ x*`: a state made as `x* ⊕ δ` gives back `δ` (the free flyer's
    /// part included, as `difference` is `log6` and `integrate` is `exp6`), also after a round trip through
    /// MuJoCo's convention.
    #[test]
    fn state_error_is_the_optimizers_difference() {
        let model = s01();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let q_ref = configuration::random(&model, &mut rng);
        let v_ref = DVector::from_fn(model.nv, |_, _| rng.gen_range(-1.0..1.0));
        let delta = DVector::from_fn(model.nv, |_, _| rng.gen_range(-0.1..0.1));
        let dv = DVector::from_fn(model.nv, |_, _| rng.gen_range(-0.1..0.1));
        let q = configuration::integrate(&model, &q_ref, &delta);
        let v = &v_ref + &dv;
        let dx = state_error(&model, &q_ref, &v_ref, &q, &v);
        assert!((dx.rows(0, model.nv) - &delta).amax() < 1e-12);
        assert!((dx.rows(model.nv, model.nv) - &dv).amax() < 1e-12);
        // Through MuJoCo's state and back.
        let mj = crate::load_export(&to_mjcf(&model, &MujocoConfig::default()).unwrap().xml)
            .unwrap()
            .0;
        let map = StateMap::new(&model, &mj).unwrap();
        let mut d = MjData::new(&mj).unwrap();
        let qpos = map.qpos_from_q(&q).unwrap();
        let qvel = map.qvel_from_v(&q, &v).unwrap();
        d.set_state(qpos.as_slice(), qvel.as_slice()).unwrap();
        d.forward();
        let q2 = map.q_from_qpos(d.qpos()).unwrap();
        let v2 = map.v_from_qvel(d.qpos(), d.qvel()).unwrap();
        let dx2 = state_error(&model, &q_ref, &v_ref, &q2, &v2);
        assert!((dx2 - dx).amax() < 1e-9);
    }

    /// `stepping = "exact"`: a node of 10 ms at a 3 ms time step is 4 steps of 2.5 ms and its end is sampled at
    /// 10 ms ("grid": 3 steps, sampled at 9 ms); at the plan's own step (one MuJoCo step per node) the open loop
    /// with the plan's wrenches lands on the plan's next state (joints exactly), at the sites or at the plan's
    /// points alike.
    #[test]
    fn exact_stepping_holds_each_node_for_its_duration() {
        let plan = crate::defect::tests::free_plan(0.01);
        let mut cfg = ValidationConfig::default();
        let mcfg = MujocoConfig {
            timestep: 0.003,
            ..Default::default()
        };
        let mut sim = Sim::new(&plan, &mcfg).unwrap();
        sim.mj.set_contacts_enabled(false);
        sim.mj.set_limits_enabled(false);
        cfg.replay.stepping = NodeStepping::Exact;
        let r = replay(&plan, &sim, &Control::OpenLoop, &cfg, AppliedForces::Plan).unwrap();
        assert_eq!(r.steps, 4);
        assert!((r.duration - 0.01).abs() < 1e-12, "{}", r.duration);
        let weight = plan.model.total_mass() * 9.81;
        let report = crate::metrics::mode_report(&plan, &r, 0.0, weight, 1e-6, 5.0, 0.05);
        assert!(
            (report.simulated_time - 0.01).abs() < 1e-12,
            "simulated time {} (4 steps of 2.5 ms, not of the 3 ms time step)",
            report.simulated_time
        );
        assert_eq!(r.samples.len(), 2);
        assert!((r.samples[1].t - 0.01).abs() < 1e-12, "{}", r.samples[1].t);
        assert!((r.intervals[0].duration - 0.01).abs() < 1e-12);
        cfg.replay.stepping = NodeStepping::Grid;
        let r = replay(&plan, &sim, &Control::OpenLoop, &cfg, AppliedForces::Plan).unwrap();
        assert_eq!(r.steps, 3);
        assert!((r.samples[1].t - 0.009).abs() < 1e-12, "{}", r.samples[1].t);
        // One step per node.
        sim.mj.set_timestep(0.01).unwrap();
        cfg.replay.stepping = NodeStepping::Exact;
        let nv = plan.model.nv;
        for at in [ForcePoint::Site, ForcePoint::PlanPoint] {
            cfg.attribution.plan_forces_at = at;
            let r = replay(&plan, &sim, &Control::OpenLoop, &cfg, AppliedForces::Plan).unwrap();
            assert_eq!(r.steps, 1);
            let dq = configuration::difference(&plan.model, &plan.traj.q[1], &r.samples[1].q);
            assert!(dq.rows(6, nv - 6).amax() < 1e-10, "{at:?}: {dq}");
        }
    }

    /// `plan`'s simulation without contacts and joint limits, and the MuJoCo dof of trajectory joint `j`.
    fn free_sim(plan: &Plan, j: usize) -> (Sim, usize) {
        let mut sim = Sim::new(plan, &MujocoConfig::default()).unwrap();
        sim.mj.set_contacts_enabled(false);
        sim.mj.set_limits_enabled(false);
        let name = &plan.traj.joint_names[j];
        let dof = sim
            .mj
            .joint(sim.mj.id(ObjKind::Joint, name).unwrap())
            .unwrap()
            .2;
        (sim, dof)
    }

    /// With `implicit_damping` the diagonal velocity gains act as MuJoCo joint damping during the run (which
    /// MuJoCo integrates implicitly), the law is the explicit one up to the implicit step's `−d·h·a` (0.3 % of
    /// the gain's own effect here), and the model's damping is restored afterwards.
    #[test]
    fn implicit_damping_is_the_same_law_and_is_restored() {
        let mut plan = crate::defect::tests::free_plan(0.01);
        let nv = plan.model.nv;
        let j = 3;
        let d = 1.0;
        plan.gains.k[0].fill(0.0);
        plan.gains.k[0][(j, nv + 6 + j)] = d;
        // A reference that ends the node 10 rad/s faster (the replay starts on the plan's x0): the gain pushes
        // the joint with up to about 10 N·m.
        plan.traj.v[1][6 + j] += 10.0;
        let mut cfg = ValidationConfig::default();
        let (sim, dof) = free_sim(&plan, j);
        let explicit =
            replay(&plan, &sim, &Control::ClosedLoop, &cfg, AppliedForces::None).unwrap();
        let open = replay(&plan, &sim, &Control::OpenLoop, &cfg, AppliedForces::None).unwrap();
        cfg.replay.implicit_damping = true;
        let mut seen = Vec::new();
        let implicit = replay_observed(
            &plan,
            &sim,
            &Control::ClosedLoop,
            &cfg,
            AppliedForces::None,
            &mut |_| {
                seen.push(sim.mj.dof_damping(dof)?);
                Ok(())
            },
        )
        .unwrap();
        assert!(
            !seen.is_empty() && seen.iter().all(|x| (x - d).abs() < 1e-15),
            "{seen:?}"
        );
        assert_eq!(sim.mj.dof_damping(dof).unwrap(), 0.0, "damping restored");
        let diff = |a: &RunRecord, b: &RunRecord| {
            configuration::difference(&plan.model, &a.samples[1].q, &b.samples[1].q).amax()
        };
        let (effect, gap) = (diff(&open, &explicit), diff(&implicit, &explicit));
        assert!(effect > 1e-5, "the gain must act: {effect}");
        assert!(
            gap < 0.02 * effect,
            "implicit vs explicit {gap}, the gain's effect {effect}"
        );
    }

    /// With `implicit_damping` a saturated joint's torque is the actuator's limit, as in the explicit law: the
    /// damping's compensation `d·v` is added to `ctrl` after the law's clamp, and MuJoCo must not clamp the sum
    /// again (else the joint gets `limit − d·v`, a brake beyond the motor's range).
    /// Checked at every step: MuJoCo's actuator force less the compensation is the clamped law, while the sum
    /// is beyond the range; and MuJoCo's clamping is back on after the run.
    #[test]
    fn implicit_damping_keeps_a_saturated_joint_at_its_limit() {
        let mut plan = crate::defect::tests::free_plan(0.01);
        let nv = plan.model.nv;
        let j = 3;
        let (sim, dof) = free_sim(&plan, j);
        let (lo, hi) = sim.ranges[j];
        assert!(lo < 0.0 && hi > 0.0 && hi.is_finite(), "{lo} {hi}");
        // Feedforward far above the limit, so that the law saturates at `hi` all node long, and a velocity gain
        // whose compensation `d·v` at the joint's 10 rad/s is about the limit itself.
        let d = hi / 10.0;
        plan.gains.k[0].fill(0.0);
        plan.gains.k[0][(j, nv + 6 + j)] = d;
        plan.traj.tau[0][j] = 5.0 * hi;
        plan.traj.v[0][6 + j] = 10.0;
        plan.traj.v[1][6 + j] = 10.0;
        let mut cfg = ValidationConfig::default();
        cfg.replay.implicit_damping = true;
        let (mut steps, mut beyond, mut worst) = (0, 0, 0.0f64);
        replay_observed(
            &plan,
            &sim,
            &Control::ClosedLoop,
            &cfg,
            AppliedForces::None,
            &mut |s| {
                let law = s.u[j].clamp(lo, hi);
                let compensation = d * s.v[6 + j];
                if !(lo..=hi).contains(&(law + compensation)) {
                    beyond += 1;
                }
                worst = worst.max((s.data.qfrc_actuator()[dof] - compensation - law).abs());
                steps += 1;
                Ok(())
            },
        )
        .unwrap();
        assert!(
            steps > 0 && beyond > 0,
            "{beyond} of {steps} steps beyond the range: the test no longer discriminates"
        );
        assert!(
            worst < 1e-9 * hi,
            "the joint's torque left the clamped law by {worst} N·m ({beyond} of {steps} steps beyond the range)"
        );
        assert!(sim.mj.ctrl_clamping(), "MuJoCo's clamping restored");
    }

    /// The bilateral constraints of [`Sim::with_rigid_contacts`] hold the active contacts' points on the plan's
    /// placements (MuJoCo's `connect` data layout: anchor in the body, target in the world), and only those: the
    /// same open loop without them lets the sole and the toe move.
    #[test]
    fn rigid_contacts_hold_the_plans_contact_points() {
        let mut plan = crate::defect::tests::free_plan(0.01);
        let nv = plan.model.nv;
        plan.traj.v[0] = DVector::zeros(nv);
        let cfg = ValidationConfig::default();
        let mcfg = MujocoConfig::default();
        let drift = |sim: &Sim| {
            let r = replay(&plan, sim, &Control::OpenLoop, &cfg, AppliedForces::None).unwrap();
            assert_eq!(r.samples.len(), 2, "{:?}", r.fall_time);
            r.samples[1]
                .contacts
                .iter()
                .zip(&plan.frames[0])
                .map(|(p, (p0, _))| (p - p0).norm())
                .fold(0.0f64, f64::max)
        };
        let mut rigid = Sim::with_rigid_contacts(&plan, &mcfg, [100.0, 20.0], 1e-6).unwrap();
        rigid.mj.set_contacts_enabled(false);
        assert_eq!(rigid.rigid.len(), 4, "three points on sole_r, one on toe_l");
        let held = drift(&rigid);
        let mut free = Sim::new(&plan, &mcfg).unwrap();
        free.mj.set_contacts_enabled(false);
        let loose = drift(&free);
        eprintln!("held {held} m, free {loose} m");
        assert!(
            held < 2e-5 && loose > 10.0 * held,
            "held {held} m, free {loose} m"
        );
        // An inactive contact is not held.
        for w in plan.traj.forces.iter_mut() {
            w[1] = [0.0; 6];
        }
        let mut rigid = Sim::with_rigid_contacts(&plan, &mcfg, [100.0, 20.0], 1e-6).unwrap();
        rigid.mj.set_contacts_enabled(false);
        let r = replay(&plan, &rigid, &Control::OpenLoop, &cfg, AppliedForces::None).unwrap();
        let toe = (r.samples[1].contacts[1] - plan.frames[0][1].0).norm();
        let sole = (r.samples[1].contacts[0] - plan.frames[0][0].0).norm();
        assert!(
            sole < 2e-5 && toe > 10.0 * sole,
            "sole {sole} m, toe {toe} m"
        );
    }

    /// MuJoCo's acceleration with the plan's point contact held by [`Sim::with_rigid_contacts`] at a moving state
    /// (free_plan's random velocities, toe_l active) against the optimizer's own contact dynamics (KKT with
    /// Baumgarte `[100, 20]`, `J a + J̇v = −Kp e − Kd ė`): with the `J̇v` compensation of [`Sim::set_rigid_node`]
    /// they agree; MuJoCo's plain `connect` rows (no `J̇v` term) do not.
    #[test]
    fn rigid_contacts_are_the_optimizers_contact_dynamics() {
        use gait_optimizer::algorithms::contact::{ContactData, RigidContact, contact_dynamics};
        use gait_optimizer::spatial::SE3;
        let mut plan = crate::defect::tests::free_plan(0.01);
        for w in plan.traj.forces.iter_mut() {
            w[0] = [0.0; 6];
        }
        let (nv, nu) = (plan.model.nv, plan.model.nu());
        let (q, v) = (plan.traj.q[0].clone(), plan.traj.v[0].clone());
        let (p, r) = plan.frames[0][1];
        let contacts = [RigidContact {
            kind: ContactKind::Point3D,
            frame: plan.frame_ids[1],
            reference: SE3::new(r, p),
            gains: [100.0, 20.0],
        }];
        let mut data = gait_optimizer::multibody::Data::new(&plan.model);
        let mut cd = ContactData::new(&plan.model, &contacts);
        let mut tau = DVector::zeros(nv);
        tau.rows_mut(6, nu).copy_from(&plan.traj.tau[0]);
        contact_dynamics(
            &plan.model,
            &mut data,
            &mut cd,
            &contacts,
            &q,
            &v,
            &tau,
            0.0,
        )
        .unwrap();
        let a_opt = data.ddq.clone();
        let mut sim =
            Sim::with_rigid_contacts(&plan, &MujocoConfig::default(), [100.0, 20.0], 1e-6).unwrap();
        sim.mj.set_contacts_enabled(false);
        sim.mj.set_limits_enabled(false);
        let accel = |sim: &Sim| {
            sim.set_rigid_node(&plan, 0, &[&sim.mj], Some((&q, &v)))
                .unwrap();
            let mut d = MjData::new(&sim.mj).unwrap();
            let qpos = sim.map.qpos_from_q(&q).unwrap();
            let qvel = sim.map.qvel_from_v(&q, &v).unwrap();
            d.set_state(qpos.as_slice(), qvel.as_slice()).unwrap();
            for j in 0..nu {
                d.ctrl_mut()[sim.actuators[j]] = plan.traj.tau[0][j];
            }
            d.forward();
            sim.map.a_from_qacc(d.qpos(), d.qvel(), d.qacc()).unwrap()
        };
        let compensated = (accel(&sim) - &a_opt).amax();
        sim.rigid_drift = false;
        let plain = (accel(&sim) - &a_opt).amax();
        // The rest is MuJoCo's soft impedance (0.9999: 1e-4 of the unconstrained acceleration leaks through;
        // the random torques give light joints accelerations of 1e4 rad/s²).
        let scale = a_opt.amax();
        eprintln!(
            "|a_mj − a_opt|: compensated {compensated:.3e}, plain connect {plain:.3e} (|a| {scale:.3e})"
        );
        assert!(
            compensated < 5e-4 * scale && plain > 10.0 * compensated,
            "compensated {compensated}, plain {plain}, |a| {scale}"
        );
    }

    /// The sign of the law: a joint angle above the reference and a positive stiffness in K give a torque
    /// below the feedforward (restoring); a base displaced forward gives the base column's response, in the
    /// pelvis frame.
    #[test]
    fn feedbackrestores() {
        let model = s01();
        let nv = model.nv;
        let nu = model.nu();
        let q_ref = configuration::neutral(&model);
        let v_ref = DVector::zeros(nv);
        let j = 7; // a joint (v index 6 + 7, u index 7)
        let mut k = DMatrix::zeros(nu, 2 * nv);
        k[(j, 6 + j)] = 100.0; // stiffness
        k[(j, nv + 6 + j)] = 10.0; // damping
        let u_ref = DVector::from_element(nu, 1.0);
        let mut q = q_ref.clone();
        q[7 + j] += 0.1;
        let mut v = v_ref.clone();
        v[6 + j] = 0.5;
        let u = feedback(&u_ref, &k, &state_error(&model, &q_ref, &v_ref, &q, &v));
        assert!(
            (u[j] - (1.0 - 100.0 * 0.1 - 10.0 * 0.5)).abs() < 1e-12,
            "{}",
            u[j]
        );
        assert!(u[j] < u_ref[j]);
        for i in (0..nu).filter(|&i| i != j) {
            assert_eq!(u[i], 1.0);
        }
    }
}
