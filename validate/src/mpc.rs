//! Receding-horizon FDDP (model predictive control) for `gait walk --mpc`: every tick the gait problem is
//! re-solved over the next H seconds of the chained periodic plan from the state MuJoCo measures, and the
//! solution's first nodes are applied with their gains, `u = u* − K (x ⊖ x*)`, until the next tick.
//!
//! **Pool, no rebuild.** The running models of two consecutive cycles are made once: the plan's cycle and the
//! same nodes moved one stride ahead ([`Shifted`]), each with its own data. The window is one fixed-size
//! [`ShootingProblem`] whose H node slots point into that pool: a tick that moves the window swaps the nodes'
//! data in and out and clones `Arc`s, so nothing is allocated or rebuilt (Crocoddyl's `circularAppend` /
//! `updateNode`). The measured state is expressed in the window's cycle frame (base x minus c × stride), so
//! every window starts in the first cycle and ends in the first or the second.
//!
//! **Tilted nodes, terminal cost.** Each window node is the plan's node with its cost gradient at the plan
//! taken away ([`Tilted`]), and the terminal cost is the plan's quadratic cost-to-go at the window's last node
//! ([`QuadraticValue`]) with zero gradient and the Hessian `V_xx` of the periodic sweep (the endless chain's
//! curvature). So the plan is a stationary point of every window inside the cycle with zero costates, and an MPC
//! started on the plan reproduces its controls. Keeping the plan's own costates instead
//! ([`MpcSettings::plan_costate`]: untilted nodes, the terminal gradient `V_x` of the plan's Riccati sweep)
//! also makes the plan stationary, but on a plan closed by a stiff soft periodicity penalty those costates
//! are large near the cycle's end and the window's Gauss–Newton model no longer has its minimum at the plan:
//! the MPC walks away from it, tick after tick (docs/notes/mpcfix.md).
//!
//! **Ticks** come at the first node start at least `1/rate − dt/2` after the previous tick (ticks on node
//! starts, so a window shift is a whole number of nodes). Each tick: `x0` := measured state, warm start = the
//! previous solution shifted by the nodes elapsed plus the plan's nodes at the end, at most `iters` Box-FDDP
//! iterations. Between ticks the control at each MuJoCo step is `u*_i − K_i (x ⊖ x*_i(t))` with `i` the
//! solution's node at that time, `x*` interpolated between its nodes and `K_i` the plan's periodic gains at
//! that node (the gains of `gait walk` without MPC). The window's own Riccati gains
//! ([`Feedback::Window`]) are computed at the warm start, off the plan, where the stiff barriers of
//! the gait problem (ground clearance, friction cone and centre of pressure, a few mm or N wide) change their
//! curvature by orders of magnitude: measured on s04, rows of them 10³ N·m per unit away from the plan's, and
//! s02 and s04 fell with them undisturbed (docs/notes/mpcbody.md). With `latency`, a tick's solution is
//! applied from the next tick on (a controller that needs one tick to solve).
//!
//! Synchronous and deterministic: the solver runs serially or node-parallel (identical results), and the
//! per-tick wall times are kept apart from the deterministic figures ([`MpcStats::seconds`]).
//!
//! [`Shifted`]: gait_optimizer::ocp::receding::Shifted
//! [`Tilted`]: gait_optimizer::ocp::receding::Tilted

use crate::error::ValidateError;
use crate::replay::Policy;
use gait_optimizer::algorithms::{forward_kinematics, update_frame_placements};
use gait_optimizer::multibody::{Data, Model};
use gait_optimizer::ocp::receding::QuadraticValue;
use gait_optimizer::ocp::{ActionData, ActionModel, ShootingProblem, State};
use gait_optimizer::solvers::{IterationInfo, Settings, Solver, SolverKind, Status};
use nalgebra::{DMatrix, DVector, Vector2, Vector3};
use serde::{Deserialize, Serialize};
use std::sync::Arc;
use std::time::Instant;

mod mixed;
mod pool;
mod settings;
pub mod stepping;
pub mod terrain;
use crate::walk::FloorMap;
use mixed::Mix;
use pool::window_pool;
pub use settings::{Feedback, MixedWindow, MpcSettings};
pub use stepping::StepAdjust;
use stepping::Stepping;
use terrain::{FloorItem, FloorPool};

/// What a receding horizon needs of a periodic plan: its cycle's running models, its solution, its node
/// times and its cost-to-go.
pub struct MpcPlan {
    /// The cycle's running models (N).
    pub models: Vec<Arc<dyn ActionModel>>,
    /// The solution's states (N + 1).
    pub xs: Vec<DVector<f64>>,
    /// The solution's controls (N).
    pub us: Vec<DVector<f64>>,
    /// Node times from the cycle's start (N + 1, s).
    pub times: Vec<f64>,
    /// `V_x` per node `0..N` (the plan's Riccati sweep at its solution; the terminal gradient with
    /// [`MpcSettings::plan_costate`]).
    pub vx: Vec<DVector<f64>>,
    /// `V_xx` per node `0..N` (the periodic sweep).
    pub vxx: Vec<DMatrix<f64>>,
    /// The stride (m): the plan's base advance over the cycle, as `gait walk` chains it.
    pub stride: f64,
    /// The state space.
    pub state: State,
    /// The largest control change of the full problem's next Newton step at the plan (N·m): how far the
    /// plan is from its optimum, the scale an MPC started on the plan may move its controls by.
    pub newton_step: f64,
    /// The model (for the contacts' positions at the measured state).
    pub model: Arc<Model>,
    /// Per node `0..N`: the model frames of its active contacts.
    pub contact_frames: Vec<Vec<usize>>,
    /// Per node `0..N`: the gradient `(l_x, l_u)` of its cost at the plan (the tilt of [`Tilted`]).
    ///
    /// [`Tilted`]: gait_optimizer::ocp::receding::Tilted
    pub cost_gradients: Vec<(DVector<f64>, DVector<f64>)>,
    /// Per node `0..N`: the plan's periodic feedback gains `K` (those of `gains.bin`, `gait walk` without MPC).
    pub gains: Vec<DMatrix<f64>>,
    /// Per node `0..N`: its costs on a foot point's height ([`MpcSettings::terrain`]; empty until
    /// [`MpcPlan::set_floor_items`]).
    pub floor_items: Vec<Vec<FloorItem>>,
}

impl MpcPlan {
    /// From the plan's shooting problem `p` (the problem the plan solved, rebuilt) and its solution: one
    /// Riccati sweep at the solution for `V_x` and the periodic sweep for `V_xx`.
    pub fn new(
        p: &mut ShootingProblem,
        xs: &[DVector<f64>],
        us: &[DVector<f64>],
        times: &[f64],
        kind: SolverKind,
        (model, contact_frames): (Arc<Model>, Vec<Vec<usize>>),
    ) -> Result<MpcPlan, ValidateError> {
        let n = p.horizon();
        let err = |m: String| ValidateError::Plan {
            file: "mpc".into(),
            message: m,
        };
        if xs.len() != n + 1 || us.len() != n || times.len() != n + 1 {
            return Err(err(format!(
                "the solution has {} states, {} controls and {} times for a problem of {n} nodes",
                xs.len(),
                us.len(),
                times.len()
            )));
        }
        let mut solver = Solver::new(p, kind);
        solver.set_candidate(Some(xs), Some(us), true);
        if !solver.compute_direction(p, true) {
            return Err(err("the Riccati sweep at the plan failed".into()));
        }
        let cost_gradients = p
            .running_data
            .iter()
            .map(|d| (d.lx.clone(), d.lu.clone()))
            .collect();
        let periodic = gait_optimizer::solvers::periodic::periodic_gains(p, xs, us, 50, 1e-6)
            .map_err(|e| err(e.to_string()))?;
        let t0 = times[0];
        Ok(MpcPlan {
            models: p.running.clone(),
            xs: xs.to_vec(),
            us: us.to_vec(),
            times: times.iter().map(|t| t - t0).collect(),
            vx: solver.vx[..n].to_vec(),
            vxx: periodic.value_hessians[..n].to_vec(),
            stride: xs[n][0] - xs[0][0],
            state: p.terminal.state().clone(),
            newton_step: solver.k.iter().map(|k| k.amax()).fold(0.0, f64::max),
            model,
            contact_frames,
            cost_gradients,
            gains: periodic.gains[..n].to_vec(),
            floor_items: Vec::new(),
        })
    }

    /// Nodes per cycle.
    pub fn nodes(&self) -> usize {
        self.models.len()
    }

    /// The cycle's duration (s).
    pub fn period(&self) -> f64 {
        self.times[self.nodes()]
    }
}

/// One tick's deterministic figures.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct TickRecord {
    /// Time of the tick (s, from the walk's start).
    pub t: f64,
    /// Box-FDDP iterations run.
    pub iterations: usize,
    /// Cost of the window's solution.
    pub cost: f64,
    /// Largest gap of the solution.
    pub gaps: f64,
    /// Whether the solve ended without a numerical failure.
    pub ok: bool,
    /// Step length of the last iteration's line search (0: every trial step was rejected and the warm start
    /// kept).
    #[serde(default)]
    pub step: f64,
    /// Largest gap of the warm start, before the iterations (the measured state against the warm start's
    /// first state, and the appended plan nodes; 0 when no iteration ran).
    #[serde(default)]
    pub gaps_start: f64,
}

/// The figures of an MPC run: deterministic per tick, and the wall time of each tick's solve apart.
#[derive(Clone, Debug, Default)]
pub struct MpcStats {
    /// Per tick.
    pub ticks: Vec<TickRecord>,
    /// Wall time of each tick's solve (s): not deterministic, kept out of `walk.json`.
    pub seconds: Vec<f64>,
}

/// The applied part of a solution: its first nodes with their gains, from the tick that made it.
struct Applied {
    /// The chained plan's node at that tick (`None` before the first).
    tick_node: Option<usize>,
    /// Window start in the pool.
    start: usize,
    /// The cycle of the window's frame.
    cycle: usize,
    /// The horizontal move of the measured state into the window's frame besides the cycle's stride.
    anchor: Vector2<f64>,
    xs: Vec<DVector<f64>>,
    us: Vec<DVector<f64>>,
    gains: Vec<DMatrix<f64>>,
}

impl Applied {
    fn new(m: usize, nx: usize, nu: usize, ndx: usize) -> Applied {
        Applied {
            tick_node: None,
            start: 0,
            cycle: 0,
            anchor: Vector2::zeros(),
            xs: (0..=m).map(|_| DVector::zeros(nx)).collect(),
            us: (0..m).map(|_| DVector::zeros(nu)).collect(),
            gains: (0..m).map(|_| DMatrix::zeros(nu, ndx)).collect(),
        }
    }
}

/// Nodes of a solution kept for the steps between ticks (two ticks' worth with latency).
const APPLIED_NODES: usize = 4;

/// Zero-sized action data, the placeholder of a pool node lent to the window (allocates nothing).
fn placeholder() -> ActionData {
    ActionData::new(0, 0, 0, Box::new(()))
}

/// The receding-horizon controller (see the module docs).
pub struct Mpc {
    settings: MpcSettings,
    n: usize,
    h: usize,
    period: f64,
    stride: f64,
    state: State,
    pool: Vec<Arc<dyn ActionModel>>,
    pool_data: Vec<ActionData>,
    pool_xs: Vec<DVector<f64>>,
    pool_us: Vec<DVector<f64>>,
    pool_t: Vec<f64>,
    win: ShootingProblem,
    solver: Solver,
    /// Current window: start in the pool and the cycle of its frame (`None` before the first tick).
    window: Option<(usize, usize)>,
    last_tick_t: f64,
    act: Applied,
    pend: Applied,
    x: DVector<f64>,
    xr: DVector<f64>,
    dxr: DVector<f64>,
    dx: DVector<f64>,
    /// The plan's periodic gains per cycle node.
    plan_gains: Vec<DMatrix<f64>>,
    damping_node: Option<(usize, usize)>,
    stats: MpcStats,
    nq: usize,
    model: Arc<Model>,
    fk: Data,
    q: DVector<f64>,
    /// Per pool node: its active contact frames and their mean planned position (x, y).
    pool_contacts: Vec<(Vec<usize>, Vector2<f64>)>,
    /// Per pool node, per rigid contact its data hold (in their order): the frame, the planned reference
    /// (cycle frame) and how many nodes back its stance began ([`ALWAYS`] for a frame in contact at every node).
    pool_refs: Vec<Vec<ContactRef>>,
    /// The measured landings (ring): chained node of the stance's first node, frame, measured (x, y) in the
    /// world.
    landings: Vec<(i64, usize, Vector2<f64>)>,
    landing_next: usize,
    /// Per window state `0..=h`: its pool node (`start + i` in a window of the plan's nodes).
    slots: Vec<usize>,
    /// The window's first coarse node (`h`: none).
    coarse_from: usize,
    /// The coarse nodes of a mixed window ([`MpcSettings::mixed`]).
    mix: Option<Mix>,
    /// With [`MpcSettings::terrain`]: the pool's nodes as [`OnFloor`](terrain::OnFloor) nodes (fine, coarse), the window's
    /// models.
    terrain: Option<FloorPool>,
    /// The floor the window sees (flat until [`Mpc::tell_floor`]): the told floor less its uniform offset.
    floor: FloorMap,
    /// The told floor's uniform offset (m), taken as a vertical move of the controller's frame: the measured
    /// state is lowered by it before each solve and each control, so the window stands on the plan's floor.
    floor_offset_m: f64,
    /// With [`MpcSettings::step`]: the foothold adjustment.
    stepping: Option<Stepping>,
}

/// A pool node's contact: frame, planned reference (cycle frame), nodes back to its stance's first node.
#[derive(Clone, Copy, Debug)]
struct ContactRef {
    frame: usize,
    planned: Vector3<f64>,
    back: i64,
    /// The frame's position on the plan's state at this node (cycle frame).
    plan_pos: Vector3<f64>,
}

/// `ContactRef::back` of a frame in contact at every node of the cycle (one stance for the whole walk).
pub(crate) const ALWAYS: i64 = i64::MAX;

/// Measured landings kept (a window spans at most a cycle, a cycle has a few stances per foot).
const LANDINGS: usize = 32;

impl Mpc {
    /// A controller for walks of at most `max_ticks` ticks (the records' capacity).
    pub fn new(
        plan: &MpcPlan,
        settings: &MpcSettings,
        max_ticks: usize,
    ) -> Result<Mpc, ValidateError> {
        settings.check("mpc")?;
        let n = plan.nodes();
        let mean_dt = plan.period() / n as f64;
        let nodes = ((settings.horizon_s / mean_dt).round() as usize).clamp(1, n);
        let (stride, period) = (plan.stride, plan.period());
        let pool_t: Vec<f64> = (0..=2 * n)
            .map(|j| plan.times[j % n] + (j / n) as f64 * period)
            .collect();
        let (pool, mut terrain) = window_pool(plan, settings, &pool_t)?;
        let pool_data: Vec<ActionData> = pool.iter().map(|m| m.create_data()).collect();
        let shift = |x: &DVector<f64>, c: usize| {
            let mut y = x.clone();
            y[0] += c as f64 * stride;
            y
        };
        let pool_xs: Vec<DVector<f64>> =
            (0..=2 * n).map(|j| shift(&plan.xs[j % n], j / n)).collect();
        let pool_us: Vec<DVector<f64>> = (0..2 * n).map(|j| plan.us[j % n].clone()).collect();
        let values = (0..=2 * n)
            .map(|j| {
                (
                    pool_xs[j].clone(),
                    if settings.plan_costate {
                        plan.vx[j % n].clone()
                    } else {
                        DVector::zeros(plan.vx[j % n].len())
                    },
                    plan.vxx[j % n].clone(),
                )
            })
            .collect();
        let (mix, h) = match &settings.mixed {
            None => (None, nodes),
            Some(mx) => {
                let (mut m, h) =
                    Mix::new(plan, settings, mx, (&pool_xs, &pool_us, &pool_t), nodes)?;
                if let Some(t) = terrain.as_mut() {
                    t.coarse = m.on_floor(plan, (&pool_xs, &pool_us, &pool_t))?;
                }
                (Some(m), h)
            }
        };
        let nu = plan.models[0].nu();
        let terminal: Arc<dyn ActionModel> =
            Arc::new(QuadraticValue::new(plan.state.clone(), nu, values));
        let mut win = ShootingProblem::new(pool_xs[0].clone(), pool[..h].to_vec(), terminal);
        for d in win.running_data.iter_mut() {
            *d = placeholder();
        }
        win.parallel = settings.threads > 1;
        let mut solver = Solver::new(&win, SolverKind::BoxFddp);
        solver.settings = Settings {
            max_iter: settings.iters,
            ..Settings::default()
        };
        let (nx, ndx) = (plan.state.nx(), plan.state.ndx());
        let m = APPLIED_NODES.min(h);
        let nq = nx - ndx / 2;
        let mut fk = Data::new(&plan.model);
        let pool_contacts = (0..=2 * n)
            .map(|j| {
                let frames = plan.contact_frames[j % n].clone();
                let q = pool_xs[j].rows(0, nq).into_owned();
                let mean = frames_mean(&plan.model, &mut fk, &q, &frames);
                (frames, mean)
            })
            .collect();
        let mut pool_data = pool_data;
        // Every pool node evaluated once at the plan, so that the buffers its data fill on first use (the
        // world-aligned friction cone's Jacobians) exist before the first tick: no tick allocates.
        for (j, (m, d)) in pool.iter().zip(pool_data.iter_mut()).enumerate() {
            m.calc(d, &pool_xs[j], Some(&pool_us[j]));
            m.calc_diff(d, &pool_xs[j], Some(&pool_us[j]));
        }
        let pool_refs = contact_refs(&pool, &mut pool_data, n, &plan.model, &mut fk, &pool_xs);
        let stepping = match settings.step {
            None => None,
            Some(s) => {
                let frames: Vec<Vec<usize>> = pool_refs
                    .iter()
                    .map(|v| v.iter().map(|r| r.frame).collect())
                    .collect();
                Some(Stepping::new(plan, s, &frames)?)
            }
        };
        Ok(Mpc {
            settings: settings.clone(),
            n,
            h,
            period,
            stride,
            state: plan.state.clone(),
            pool,
            pool_data,
            pool_xs,
            pool_us,
            pool_t,
            win,
            solver,
            window: None,
            last_tick_t: f64::NEG_INFINITY,
            act: Applied::new(m, nx, nu, ndx),
            pend: Applied::new(m, nx, nu, ndx),
            x: DVector::zeros(nx),
            xr: DVector::zeros(nx),
            dxr: DVector::zeros(ndx),
            dx: DVector::zeros(ndx),
            plan_gains: {
                let mut g = plan.gains.clone();
                if settings.feedback == Feedback::PlanFloored {
                    g.iter_mut()
                        .for_each(gait_optimizer::gait::trajectory::make_passive);
                }
                g
            },
            damping_node: None,
            stats: MpcStats {
                ticks: Vec::with_capacity(max_ticks),
                seconds: Vec::with_capacity(max_ticks),
            },
            nq,
            model: plan.model.clone(),
            fk,
            q: DVector::zeros(nq),
            pool_contacts,
            pool_refs,
            landings: vec![(i64::MIN, usize::MAX, Vector2::zeros()); LANDINGS],
            landing_next: 0,
            slots: (0..=h).collect(),
            coarse_from: h,
            mix,
            terrain,
            floor: FloorMap::default(),
            floor_offset_m: 0.0,
            stepping,
        })
    }

    /// Sets the window's contact references (window at pool start `j` of cycle `cycle`, tick at chained node
    /// `k`, measured world state `x`, anchor offset `anchor`): a stance that began at or before `k` is moved
    /// horizontally by its landing error, measured at the first tick of that stance (now if it was not yet),
    /// a later one stays at the plan's (with [`MpcSettings::plan_contacts`], every one does). Orientations stay
    /// the plan's, and heights too unless the controller was told the floor ([`MpcSettings::terrain`]): then
    /// each reference is raised by the floor's height at its (moved) place. No allocation.
    fn move_contacts(
        &mut self,
        k: usize,
        (cycle, j): (usize, usize),
        x: &DVector<f64>,
        anchor: Vector2<f64>,
    ) -> usize {
        let Mpc {
            win,
            pool_refs,
            slots,
            landings,
            landing_next,
            fk,
            model,
            q,
            n,
            h,
            nq,
            stride,
            settings,
            floor,
            stepping,
            ..
        } = self;
        let horizontal = !settings.plan_contacts;
        let floor = settings.terrain.then_some(&*floor);
        let stepping = stepping.as_ref();
        let (kk, base) = (k as i64, (cycle * *n) as i64);
        let frame_move = Vector2::new(anchor.x - cycle as f64 * *stride, anchor.y);
        let mut fk_done = false;
        let mut dirty = *h;
        for i in 0..*h {
            let p = slots[i];
            let refs = &pool_refs[p];
            let mut idx = 0;
            win.running[i].contacts_mut(&mut win.running_data[i], &mut |c| {
                let r = refs[idx];
                idx += 1;
                let before = c.reference.translation;
                c.reference.translation = r.planned;
                let mut set = |c: &mut gait_optimizer::algorithms::contact::RigidContact| {
                    if let Some(fl) = floor {
                        let t = &mut c.reference.translation;
                        t.z = r.planned.z + fl.height(t.x - frame_move.x, t.y - frame_move.y);
                    }
                    if c.reference.translation != before {
                        dirty = dirty.min(i);
                    }
                };
                let ks = if r.back == ALWAYS {
                    i64::MIN
                } else {
                    base + p as i64 - r.back
                };
                if ks > kk || !horizontal {
                    // A frame not yet loaded: with the foothold adjustment, moved with its foot.
                    if let Some(st) = stepping
                        && let Some(foot) = st.frame_foot[r.frame]
                    {
                        let back = st.ref_back[p][idx - 1];
                        let fs = if back == ALWAYS {
                            i64::MIN
                        } else {
                            base + p as i64 - back
                        };
                        let d = st.shift(foot, fs, kk, 1.0, landings);
                        c.reference.translation.x = r.planned.x + d.x;
                        c.reference.translation.y = r.planned.y + d.y;
                    }
                    set(c);
                    return;
                }
                let found = landings
                    .iter()
                    .find(|l| l.0 == ks && l.1 == r.frame)
                    .map(|l| l.2);
                let delta = match found {
                    Some(w) => w,
                    None => {
                        if !fk_done {
                            q.copy_from(&x.rows(0, *nq));
                            forward_kinematics(model, fk, q);
                            update_frame_placements(model, fk);
                            fk_done = true;
                        }
                        // The landing error: measured minus the plan's position of the frame at the
                        // tick's node (in the stance, so the frame is one of that node's contacts).
                        let t = &fk.o_mf[r.frame].translation;
                        let plan = pool_refs[j]
                            .iter()
                            .find(|o| o.frame == r.frame)
                            .map_or(r.plan_pos, |o| o.plan_pos);
                        let w =
                            Vector2::new(t.x + frame_move.x - plan.x, t.y + frame_move.y - plan.y);
                        landings[*landing_next] = (ks, r.frame, w);
                        *landing_next = (*landing_next + 1) % LANDINGS;
                        w
                    }
                };
                c.reference.translation.x = r.planned.x + delta.x;
                c.reference.translation.y = r.planned.y + delta.y;
                set(c);
            });
        }
        dirty
    }

    /// The horizontal offset that puts the measured state `self.x` (cycle frame) on pool node `j`'s contacts:
    /// the planned mean position of its active contacts minus the measured one.
    fn anchor_offset(&mut self, j: usize) -> Vector2<f64> {
        let (frames, planned) = &self.pool_contacts[j];
        if !self.settings.anchor_feet || frames.is_empty() {
            return Vector2::zeros();
        }
        self.q.copy_from(&self.x.rows(0, self.nq));
        planned - frames_mean(&self.model, &mut self.fk, &self.q, frames)
    }

    /// Window length (nodes).
    pub fn horizon_nodes(&self) -> usize {
        self.h
    }

    /// The settings.
    pub fn settings(&self) -> &MpcSettings {
        &self.settings
    }

    /// The records so far.
    pub fn stats(&self) -> &MpcStats {
        &self.stats
    }

    /// The capacities of the per-tick buffers (records, window, warm start): unchanged by ticks within
    /// `max_ticks` when nothing is allocated per tick.
    pub fn capacities(&self) -> [usize; 5] {
        [
            self.stats.ticks.capacity(),
            self.stats.seconds.capacity(),
            self.win.running.capacity(),
            self.win.running_data.capacity(),
            self.solver.xs.capacity(),
        ]
    }

    /// The current window's solution (states in the window's cycle frame) and its start in the pool.
    pub fn solution(&self) -> (&[DVector<f64>], &[DVector<f64>], usize) {
        (
            &self.solver.xs,
            &self.solver.us,
            self.window.map_or(0, |w| w.0),
        )
    }

    /// The contact references (frame, translation in the window's cycle frame) of window node `i` as the
    /// last tick set them, into `out` (cleared first).
    pub fn contact_references(&mut self, i: usize, out: &mut Vec<(usize, Vector3<f64>)>) {
        out.clear();
        self.win.running[i].contacts_mut(&mut self.win.running_data[i], &mut |c| {
            out.push((c.frame, c.reference.translation))
        });
    }

    /// The planned contact references (frame, translation, cycle frame) of window node `i`, and the
    /// number of nodes back to the first node of each one's stance (`None`: in contact at every node).
    pub fn planned_contacts(&self, i: usize) -> Vec<(usize, Vector3<f64>, Option<i64>)> {
        self.pool_refs[self.slots[i]]
            .iter()
            .map(|r| (r.frame, r.planned, (r.back != ALWAYS).then_some(r.back)))
            .collect()
    }

    /// The current window's feedback gains `K_i` (for diagnostics).
    pub fn solution_gains(&self) -> &[DMatrix<f64>] {
        &self.solver.gains
    }

    /// The plan's controls of the pool (2 cycles).
    pub fn pool_controls(&self) -> &[DVector<f64>] {
        &self.pool_us
    }

    /// Moves the window to pool start `start` (data lent back and out; `Arc` clones only).
    fn lend(&mut self, old: Option<usize>, start: usize) {
        if let Some(o) = old {
            for i in 0..self.h {
                std::mem::swap(&mut self.win.running_data[i], &mut self.pool_data[o + i]);
            }
        }
        for i in 0..self.h {
            std::mem::swap(
                &mut self.win.running_data[i],
                &mut self.pool_data[start + i],
            );
            self.win.running[i] = self.pool[start + i].clone();
        }
        for (i, p) in self.slots.iter_mut().enumerate() {
            *p = start + i;
        }
        QuadraticValue::select(&mut self.win.terminal_data, start + self.h);
    }

    /// The warm start of a window of the plan's nodes (the last solution shifted by the nodes elapsed, the
    /// plan's nodes at the end) and its lending; returns how many leading nodes were shifted from the last
    /// tick (their data hold `calc` at their state and control).
    fn warm_start_fine(
        &mut self,
        old: Option<(usize, usize)>,
        (cycle, j): (usize, usize),
    ) -> usize {
        let mut evaluated = 0;
        match old {
            None => {
                self.lend(None, j);
                for i in 0..=self.h {
                    self.solver.xs[i].copy_from(&self.pool_xs[j + i]);
                }
                for i in 0..self.h {
                    self.solver.us[i].copy_from(&self.pool_us[j + i]);
                }
            }
            Some((s0, c0)) => {
                // Nodes elapsed since the last tick, the window start in the old frame.
                let s_old_frame = j + (cycle - c0) * self.n;
                let m = s_old_frame.saturating_sub(s0).min(self.h);
                let reframe = cycle > c0;
                self.solver.xs.rotate_left(m);
                self.solver.us.rotate_left(m);
                self.solver.k.rotate_left(m);
                self.solver.gains.rotate_left(m);
                if reframe {
                    let dxc = (cycle - c0) as f64 * self.stride;
                    for xi in self.solver.xs.iter_mut() {
                        xi[0] -= dxc;
                    }
                }
                for i in (self.h + 1 - m)..=self.h {
                    self.solver.xs[i].copy_from(&self.pool_xs[j + i]);
                }
                for i in (self.h - m)..self.h {
                    self.solver.us[i].copy_from(&self.pool_us[j + i]);
                }
                if j != s0 || reframe {
                    self.lend(Some(s0), j);
                }
                if !reframe {
                    evaluated = self.h - m;
                }
            }
        }
        evaluated
    }

    /// One tick at chained-plan node `k` (node `k mod N` of cycle `k / N`) from the measured state `x`
    /// (Pinocchio's convention, world frame): moves the window, warm-starts, solves, records. `t` is the
    /// time from the walk's start (s).
    pub fn tick(&mut self, k: usize, t: f64, x: &DVector<f64>) {
        let (cycle, j) = (k / self.n, k % self.n);
        let old = self.window;
        // Window nodes whose data hold `calc` at the warm start: the ones shifted from the last tick.
        let mut evaluated = if self.mix.is_some() {
            let e = self.warm_start_mixed(k, (cycle, j));
            self.lend_mixed(old.is_some());
            e
        } else {
            self.warm_start_fine(old, (cycle, j))
        };
        self.window = Some((j, cycle));
        self.x.copy_from(x);
        self.x[0] -= cycle as f64 * self.stride;
        self.x[2] -= self.floor_offset_m;
        let anchor = self.anchor_offset(j);
        self.x[0] += anchor.x;
        self.x[1] += anchor.y;
        if let Some(st) = self.stepping.as_mut() {
            st.set_offsets(&self.model, x, j);
        }
        if !self.settings.plan_contacts || self.terrain.is_some() {
            evaluated = evaluated.min(self.move_contacts(k, (cycle, j), x, anchor));
        }
        if self.terrain.is_some() {
            evaluated = evaluated.min(self.set_floor(cycle));
        }
        if self.stepping.is_some() {
            evaluated = evaluated.min(self.set_steps(k));
        }
        if self.settings.recalc_all {
            evaluated = 0;
        }
        self.win.x0.copy_from(&self.x);
        self.solver.is_feasible = false;
        if self.settings.measured_start {
            self.start_measured(evaluated);
        }
        let t0 = Instant::now();
        let (mut step, mut gaps_start) = (0.0, 0.0);
        let mut last = |info: &IterationInfo| {
            if info.iter == 0 {
                gaps_start = info.ffeas;
            }
            step = if info.accepted { info.step } else { 0.0 };
            true
        };
        let r = self
            .solver
            .solve_evaluated(&mut self.win, &mut [&mut last], evaluated);
        let secs = t0.elapsed().as_secs_f64();
        let ok = r.status != Status::NumericalFailure;
        if self.stats.ticks.len() < self.stats.ticks.capacity() {
            self.stats.ticks.push(TickRecord {
                t,
                iterations: r.iterations,
                cost: r.cost,
                gaps: r.ffeas,
                ok,
                step,
                gaps_start,
            });
            self.stats.seconds.push(secs);
        }
        // The new solution into the applied buffers, or with latency into the pending ones (the previous
        // tick's solution, pending until now, becomes the applied one).
        let target = if self.settings.latency && self.act.tick_node.is_some() {
            if self.pend.tick_node.is_some() {
                std::mem::swap(&mut self.act, &mut self.pend);
            }
            &mut self.pend
        } else {
            &mut self.act
        };
        let m = target.us.len();
        for i in 0..m {
            target.us[i].copy_from(&self.solver.us[i]);
            if self.settings.feedback == Feedback::Window {
                target.gains[i].copy_from(&self.solver.gains[i]);
            } else {
                target.gains[i].copy_from(&self.plan_gains[(j + i) % self.n]);
            }
        }
        for i in 0..=m {
            target.xs[i].copy_from(&self.solver.xs[i]);
        }
        target.tick_node = Some(k);
        target.start = j;
        target.cycle = cycle;
        target.anchor = anchor;
        self.last_tick_t = t;
    }

    /// [`MpcSettings::measured_start`]: the warm start's first state replaced by the measured one (in
    /// `self.x`), node 0's data evaluated there unless the solve evaluates every node (`evaluated` 0).
    fn start_measured(&mut self, evaluated: usize) {
        self.solver.xs[0].copy_from(&self.x);
        if evaluated > 0 {
            self.win.running[0].calc(
                &mut self.win.running_data[0],
                &self.solver.xs[0],
                Some(&self.solver.us[0]),
            );
        }
    }

    /// Whether a tick is due at the start of chained node `k` at time `t` (s from the walk's start).
    fn due(&self, k: usize, t: f64) -> bool {
        let j = k % self.n;
        let dt = self.pool_t[j + 1] - self.pool_t[j];
        t - self.last_tick_t >= 1.0 / self.settings.rate_hz - 0.5 * dt
    }

    /// The control at time `t` (from the walk's start) of chained node `k` from `x`, into `u`; the joints'
    /// velocity gains into `damping` when they changed (returns whether they did).
    pub fn control_at(
        &mut self,
        k: usize,
        t: f64,
        node_start: bool,
        x: &DVector<f64>,
        u: &mut DVector<f64>,
        damping: &mut [f64],
    ) -> bool {
        if node_start && (self.window.is_none() || self.due(k, t)) {
            self.tick(k, t, x);
        }
        let a = &self.act;
        let Some(kt) = a.tick_node else {
            return false;
        };
        let m = a.us.len();
        let i = k.saturating_sub(kt).min(m - 1);
        // x in the solution's frame; x* interpolated between its nodes i and i+1.
        self.x.copy_from(x);
        self.x[0] += a.anchor.x - a.cycle as f64 * self.stride;
        self.x[1] += a.anchor.y;
        self.x[2] -= self.floor_offset_m;
        let j = a.start + i;
        let tp = t - a.cycle as f64 * self.period;
        let alpha = ((tp - self.pool_t[j]) / (self.pool_t[j + 1] - self.pool_t[j])).clamp(0.0, 1.0);
        self.state.diff(&a.xs[i], &a.xs[i + 1], &mut self.dxr);
        self.dxr *= alpha;
        self.state.integrate(&a.xs[i], &self.dxr, &mut self.xr);
        self.state.diff(&self.xr, &self.x, &mut self.dx);
        u.copy_from(&a.us[i]);
        u.gemv(-1.0, &a.gains[i], &self.dx, 1.0);
        let key = (kt, i);
        if self.damping_node == Some(key) {
            return false;
        }
        self.damping_node = Some(key);
        let nv = self.dx.len() / 2;
        for (jj, d) in damping.iter_mut().enumerate() {
            *d = a.gains[i][(jj, nv + 6 + jj)].max(0.0);
        }
        true
    }

    /// The configuration size (the state is `[q; v]`).
    pub fn nq(&self) -> usize {
        self.nq
    }
}

/// An [`Mpc`] as the replay's [`Policy`]: the measured `(q, v)` assembled into a state each step.
pub struct MpcPolicy {
    /// The controller.
    pub mpc: Mpc,
    x: DVector<f64>,
    last_node: Option<usize>,
    t0: Option<f64>,
}

impl MpcPolicy {
    /// Wraps `mpc`.
    pub fn new(mpc: Mpc) -> MpcPolicy {
        let nx = mpc.state.nx();
        MpcPolicy {
            mpc,
            x: DVector::zeros(nx),
            last_node: None,
            t0: None,
        }
    }
}

impl Policy for MpcPolicy {
    fn control(
        &mut self,
        k: usize,
        t: f64,
        q: &DVector<f64>,
        v: &DVector<f64>,
        u: &mut DVector<f64>,
        damping: &mut [f64],
    ) -> Result<bool, ValidateError> {
        let nq = self.mpc.nq;
        self.x.rows_mut(0, nq).copy_from(q);
        self.x.rows_mut(nq, v.len()).copy_from(v);
        let t0 = *self.t0.get_or_insert(t);
        let node_start = self.last_node != Some(k);
        self.last_node = Some(k);
        Ok(self
            .mpc
            .control_at(k, t - t0, node_start, &self.x, u, damping))
    }

    /// The MPC is told the floor with [`MpcSettings::terrain`] only.
    fn tell_floor(&mut self, floor: &FloorMap) {
        if self.mpc.settings.terrain {
            self.mpc.tell_floor(floor);
        }
    }
}

/// Per pool node, its data's rigid contacts ([`ContactRef`]): frames and planned references read from the
/// data (in the cycle frame: a [`Shifted`] node shows its references moved), stance starts from the plan's
/// `n` nodes (cyclic; a node whose data hold no such frame, e.g. an impulse, ends a stance), and each frame's
/// position on the pool's plan state `xs` (forward kinematics of `model` in `fk`).
fn contact_refs(
    pool: &[Arc<dyn ActionModel>],
    data: &mut [ActionData],
    n: usize,
    model: &Model,
    fk: &mut Data,
    xs: &[DVector<f64>],
) -> Vec<Vec<ContactRef>> {
    let mut refs: Vec<Vec<ContactRef>> = pool
        .iter()
        .zip(data.iter_mut())
        .zip(xs)
        .map(|((m, d), x)| {
            forward_kinematics(model, fk, &x.rows(0, model.nq).into_owned());
            update_frame_placements(model, fk);
            let mut v = Vec::new();
            m.contacts_mut(d, &mut |c| {
                v.push(ContactRef {
                    frame: c.frame,
                    planned: c.reference.translation,
                    back: 0,
                    plan_pos: fk.o_mf[c.frame].translation,
                })
            });
            v
        })
        .collect();
    let has = |refs: &[Vec<ContactRef>], p: usize, f: usize| refs[p].iter().any(|r| r.frame == f);
    for p in 0..pool.len() {
        for c in 0..refs[p].len() {
            let f = refs[p][c].frame;
            let mut back = 0usize;
            while back < n && has(&refs, (p % n + n - 1 - back % n) % n, f) {
                back += 1;
            }
            refs[p][c].back = if back >= n { ALWAYS } else { back as i64 };
        }
    }
    refs
}

/// The mean horizontal position of `frames` at configuration `q` (zero without frames).
fn frames_mean(model: &Model, data: &mut Data, q: &DVector<f64>, frames: &[usize]) -> Vector2<f64> {
    if frames.is_empty() {
        return Vector2::zeros();
    }
    forward_kinematics(model, data, q);
    update_frame_placements(model, data);
    let mut m = Vector2::zeros();
    for &f in frames {
        let p = &data.o_mf[f].translation;
        m += Vector2::new(p.x, p.y);
    }
    m / frames.len() as f64
}

/// Median, p90, p99 and max of `v` (nearest rank), zeros when empty.
pub fn percentiles(v: &[f64]) -> [f64; 4] {
    if v.is_empty() {
        return [0.0; 4];
    }
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    let at = |p: f64| s[((p * s.len() as f64).ceil() as usize).clamp(1, s.len()) - 1];
    [at(0.5), at(0.9), at(0.99), s[s.len() - 1]]
}
