//! The terrain option of the MPC ([`MpcSettings::terrain`](super::MpcSettings::terrain), `--mpc-terrain`): the
//! controller is *told* the floor's heights ([`FloorMap`]), as a robot that perceives the floor ahead would be,
//! and its window sees them.
//!
//! The gait problem's costs that reference the floor are the items on a foot frame's height: the swing
//! targets, the ground clearance barriers, the landing and drift costs of the contacts. Each is `w a(r)` with
//! `r_z = p_z(q) − z_ref`; on a floor `Δ` higher where the item's point is, it is `w a(r_z − Δ)` instead. An
//! [`OnFloor`] node adds `w (a(r_z − Δ) − a(r_z))` for each such item to the node's cost (scaled by the node's
//! time step, as the running costs are): the window's cost is then the gait problem's on that floor, value and
//! gradient exactly for translation items, and Gauss–Newton Hessian exactly too (the inner node's
//! `w a''(r_z) JᵀJ` and this one's difference add up to `w a''(r_z − Δ) JᵀJ`). For a sole's 6D placement
//! item the height is the log's linear z, taken as `p_z − z_ref` (a level sole). The items are read from the
//! problem's own description of each node (`GaitProblem::node_costs`, the costs of `problem.json`). The
//! contacts' references are raised by the MPC itself (`Mpc::move_contacts`). A node with every `Δ` zero adds
//! nothing and computes nothing: with the floor flat, the window is the one without the option, bit for bit.
//!
//! Where an item's point is: its reference's `(x, y)` for a quadratic item (a swing target, a landing or a
//! stance contact) and the plan's position of the point at the node, the higher floor of the two
//! ([`FloorItem::lift`]); the plan's point alone for a barrier (the clearance is about where the foot is).

use super::{Mpc, MpcPlan};
use crate::error::ValidateError;
use crate::walk::FloorMap;
use gait_optimizer::algorithms::contact::RigidContact;
use gait_optimizer::algorithms::{
    ReferenceFrame, compute_joint_jacobians, forward_kinematics, frame_jacobian,
    update_frame_placements,
};
use gait_optimizer::multibody::{Data, Model};
use gait_optimizer::ocp::costs::Activation;
use gait_optimizer::ocp::{ActionData, ActionModel, State};
use nalgebra::{DVector, Matrix6xX, Vector2, Vector3};
use std::sync::Arc;

/// One cost item of a node on a foot point's height (see the module docs).
#[derive(Clone, Debug, PartialEq)]
pub struct FloorItem {
    /// The item's name in `problem.json` (for diagnostics).
    pub name: String,
    /// Model frame.
    pub frame: usize,
    /// The point in the frame's coordinates.
    pub offset: Vector3<f64>,
    /// The item's weight.
    pub weight: f64,
    /// The activation of the residual's z component alone.
    pub activation: Activation,
    /// The z of the residual's reference (`r_z = p_z − z_ref`).
    pub z_ref: f64,
    /// Where the point is on the plan's floor, in the cycle's frame (x, y): the reference's place and the
    /// plan's point at the node (see [`FloorItem::lift`]).
    pub at: [Vector2<f64>; 2],
    /// Whether the item is a barrier (a clearance above the floor) rather than a target.
    pub barrier: bool,
    /// A target's activations of the residual's x and y components and the reference's (x, y), for the
    /// horizontal shifts of the foothold adjustment ([`MpcSettings::step`](super::MpcSettings::step)); `None`
    /// for a barrier. A sole's 6D placement has its log's linear x, y taken as `p − p_ref` in the world (a
    /// level sole: exact to first order for an isotropic weight about a yawed reference).
    pub xy: Option<([Activation; 2], Vector2<f64>)>,
}

/// How far along the walking direction a barrier's point looks for an edge of the floor (m): the foot's
/// contact spheres and the MPC's few-cm tracking error.
pub const EDGE_REACH_M: f64 = 0.05;

/// The clearance a barrier's point keeps above the higher side of an edge within [`EDGE_REACH_M`] (m).
pub const EDGE_CLEARANCE_M: f64 = 0.005;

impl FloorItem {
    /// The item's `Δ` on `floor` with the cycle's frame `dx` m behind the world: the higher of the floor's
    /// heights at its two places. A swing target lies ahead of the plan's foot: on a step up the target is
    /// raised as soon as either the target or the foot is over the patch (the foot clears the step's edge),
    /// on a step down it is lowered only once both are (a heel pulled down towards a pit's floor before it
    /// is over the pit catches its edge: measured, docs/notes/terrain.md). For a barrier both places are the
    /// plan's point, for a stance contact's items the two coincide.
    ///
    /// A barrier's point keeps clear of the floor within [`EDGE_REACH_M`] ahead and behind it: the higher of
    /// the floor's heights there, and [`EDGE_CLEARANCE_M`] more where they differ (an edge: a swing heel that
    /// rides the clearance barrier over the floor behind a pit catches its edge, measured).
    pub fn lift(&self, floor: &FloorMap, dx: f64) -> f64 {
        let [a, b] = self.at;
        if !self.barrier {
            return floor.height(a.x + dx, a.y).max(floor.height(b.x + dx, b.y));
        }
        let h = |x: f64| floor.height(x + dx, b.y);
        let hs = [h(b.x - EDGE_REACH_M), h(b.x), h(b.x + EDGE_REACH_M)];
        let top = hs[0].max(hs[1]).max(hs[2]);
        if hs.iter().all(|x| *x == hs[1]) {
            top
        } else {
            top + EDGE_CLEARANCE_M
        }
    }
}

/// The floor items of one node from its `problem.json` cost list `costs` (an array of `{name, weight,
/// activation, residual}`), with the plan's configuration `q` at the node: every `frame_translation` and
/// `frame_placement` item (the only residuals on a point's position). `file` labels errors.
pub fn floor_items(
    model: &Model,
    data: &mut Data,
    q: &DVector<f64>,
    costs: &serde_json::Value,
    file: &str,
) -> Result<Vec<FloorItem>, ValidateError> {
    let bad = |m: String| ValidateError::Plan {
        file: file.into(),
        message: m,
    };
    let items = costs
        .as_array()
        .ok_or_else(|| bad("a node's costs are not a list".into()))?;
    forward_kinematics(model, data, q);
    update_frame_placements(model, data);
    let mut out = Vec::new();
    for it in items {
        let name = it["name"].as_str().unwrap_or("?").to_string();
        let r = &it["residual"];
        let kind = r["kind"].as_str().unwrap_or("");
        if kind != "frame_translation" && kind != "frame_placement" {
            continue;
        }
        let field = |f: &str| format!("cost '{name}': {f}");
        let frame_name = r["frame"]
            .as_str()
            .ok_or_else(|| bad(field("no residual.frame")))?;
        let frame = model
            .frame_id(frame_name)
            .ok_or_else(|| bad(field(&format!("frame '{frame_name}' is not the model's"))))?;
        let vec3 = |v: &serde_json::Value, what: &str| -> Result<Vector3<f64>, ValidateError> {
            match v
                .as_array()
                .map(|a| a.iter().map(|x| x.as_f64()).collect::<Vec<_>>())
            {
                Some(a) if a.len() == 3 && a.iter().all(Option::is_some) => Ok(Vector3::new(
                    a[0].unwrap_or(0.0),
                    a[1].unwrap_or(0.0),
                    a[2].unwrap_or(0.0),
                )),
                _ => Err(bad(field(&format!("{what} is not 3 numbers")))),
            }
        };
        let offset = if r["offset"].is_null() {
            Vector3::zeros()
        } else {
            vec3(&r["offset"], "residual.offset")?
        };
        // The reference's translation: a 3-vector, or a placement's translation.
        let reference = if kind == "frame_translation" {
            vec3(&r["reference"], "residual.reference")?
        } else {
            let t = &r["reference"]["translation"];
            if t.is_null() {
                vec3(&r["translation"], "residual.translation")?
            } else {
                vec3(t, "residual.reference.translation")?
            }
        };
        let weight = it["weight"]
            .as_f64()
            .ok_or_else(|| bad(field("no weight")))?;
        let a = &it["activation"];
        let num = |v: &serde_json::Value, inf: f64| v.as_f64().unwrap_or(inf);
        let one = |x: f64| DVector::from_element(1, x);
        let wq = |c: usize| Activation::WeightedQuadratic(one(num(&a["weights"][c], 0.0)));
        let (activation, barrier) = match a["kind"].as_str().unwrap_or("") {
            "quadratic" => (Activation::Quadratic, false),
            "weighted_quadratic" => (wq(2), false),
            k @ ("smooth_barrier" | "quadratic_barrier" | "barrier") => {
                let (lb, ub) = (
                    num(&a["lower"][2], f64::NEG_INFINITY),
                    num(&a["upper"][2], f64::INFINITY),
                );
                let delta = if k == "smooth_barrier" {
                    num(&a["delta"], 0.0)
                } else {
                    0.0
                };
                (Activation::barrier(one(lb), one(ub), delta), true)
            }
            other => {
                return Err(bad(field(&format!(
                    "activation '{other}' is not one the terrain option knows"
                ))));
            }
        };
        let point = data.o_mf[frame].act_point(&offset);
        let at = if barrier { point } else { reference };
        let xy = (!barrier).then(|| {
            let acts = if matches!(activation, Activation::Quadratic) {
                [Activation::Quadratic, Activation::Quadratic]
            } else {
                [wq(0), wq(1)]
            };
            (acts, Vector2::new(reference.x, reference.y))
        });
        out.push(FloorItem {
            name,
            frame,
            offset,
            weight,
            activation,
            z_ref: reference.z,
            at: [Vector2::new(at.x, at.y), Vector2::new(point.x, point.y)],
            barrier,
            xy,
        });
    }
    Ok(out)
}

/// `inner` on a floor told per evaluation through its data ([`OnFloorWs::lifts`]): the node's cost plus, for
/// each of its [`FloorItem`]s, `dt · w (a(r_z − Δ) − a(r_z))` with `Δ` the floor's height at the item's point
/// (see the module docs). Same dynamics, same contacts (their references are the caller's to raise).
pub struct OnFloor {
    inner: Arc<dyn ActionModel>,
    model: Arc<Model>,
    items: Vec<FloorItem>,
    /// The time step the running costs are scaled by.
    dt: f64,
    /// Where the node is: the cycle of its pool node (0 or 1) in the window's frame.
    cycle: usize,
}

/// The workspace of [`OnFloor`]: the inner model's workspace (swapped into the data during a call), each
/// item's `Δ`, and the kinematics of the items' points.
pub struct OnFloorWs {
    inner: Box<dyn std::any::Any + Send + Sync>,
    /// Per item, the floor's height at its point (m; 0: the plan's floor).
    pub lifts: Vec<f64>,
    /// Per item, the horizontal shift of its target (m, world x and y; 0: the plan's; targets only), set by
    /// the foothold adjustment ([`MpcSettings::step`](super::MpcSettings::step)).
    pub shifts: Vec<Vector2<f64>>,
    data: Data,
    q: DVector<f64>,
    j: Matrix6xX<f64>,
    /// One row of the point's world-aligned translation Jacobian.
    row: DVector<f64>,
    r: DVector<f64>,
    a_r: DVector<f64>,
    a_rr: DVector<f64>,
}

impl OnFloor {
    /// `inner` (a node of time step `dt`, pool cycle `cycle`) with `items`.
    pub fn new(
        inner: Arc<dyn ActionModel>,
        model: Arc<Model>,
        items: Vec<FloorItem>,
        dt: f64,
        cycle: usize,
    ) -> OnFloor {
        OnFloor {
            inner,
            model,
            items,
            dt,
            cycle,
        }
    }

    /// The items.
    pub fn items(&self) -> &[FloorItem] {
        &self.items
    }

    /// Sets each item's `Δ` in `data` from `floor` for a window whose frame is `frame_x` m behind the world
    /// (cycle × stride, the pool node's own cycle added with `stride`); returns whether any changed. No
    /// allocation.
    pub fn set_lifts(
        &self,
        data: &mut ActionData,
        floor: &FloorMap,
        frame_x: f64,
        stride: f64,
    ) -> bool {
        let ws = data.ws::<OnFloorWs>();
        let dx = frame_x + self.cycle as f64 * stride;
        let mut changed = false;
        for (it, l) in self.items.iter().zip(ws.lifts.iter_mut()) {
            let h = it.lift(floor, dx);
            if h != *l {
                *l = h;
                changed = true;
            }
        }
        changed
    }

    /// Runs `f` on the inner model with the inner workspace in place; no allocation.
    fn with_inner(&self, data: &mut ActionData, f: impl FnOnce(&dyn ActionModel, &mut ActionData)) {
        let ws = data.ws::<OnFloorWs>();
        let inner_ws = std::mem::replace(&mut ws.inner, Box::new(()));
        let outer_ws = std::mem::replace(&mut data.workspace, inner_ws);
        f(self.inner.as_ref(), data);
        let inner_ws = std::mem::replace(&mut data.workspace, outer_ws);
        data.ws::<OnFloorWs>().inner = inner_ws;
    }

    /// The differences of item `i`'s activation of its component `c` (0, 1: x, y; 2: z) at the point's
    /// coordinate `p` between its reference moved by `d` and its own: `(a(r − d) − a(r), a'(r − d) −
    /// a'(r), a''(r − d) − a''(r))`, `r = p − ref`.
    fn difference(&self, ws: &mut OnFloorWs, i: usize, c: usize, p: f64) -> (f64, f64, f64) {
        let it = &self.items[i];
        let (act, r, d) = match (c, &it.xy) {
            (2, _) => (&it.activation, p - it.z_ref, ws.lifts[i]),
            (_, Some((acts, xy))) => (&acts[c], p - xy[c], ws.shifts[i][c]),
            _ => return (0.0, 0.0, 0.0),
        };
        let mut out = [(0.0, 0.0, 0.0); 2];
        for (o, x) in out.iter_mut().zip([r - d, r]) {
            ws.r[0] = x;
            let v = act.value(&ws.r);
            act.derivatives(&ws.r, &mut ws.a_r, &mut ws.a_rr);
            *o = (v, ws.a_r[0], ws.a_rr[0]);
        }
        (
            out[0].0 - out[1].0,
            out[0].1 - out[1].1,
            out[0].2 - out[1].2,
        )
    }

    /// Whether item `i` moves its component `c` in `ws` (a height, or a target's horizontal shift).
    fn moves(ws: &OnFloorWs, i: usize, c: usize) -> bool {
        if c == 2 {
            ws.lifts[i] != 0.0
        } else {
            ws.shifts[i][c] != 0.0
        }
    }

    /// Whether no item moves at all (the node is its inner one, bit for bit).
    fn idle(ws: &OnFloorWs) -> bool {
        ws.lifts.iter().all(|l| *l == 0.0) && ws.shifts.iter().all(|s| s.x == 0.0 && s.y == 0.0)
    }
}

impl ActionModel for OnFloor {
    fn state(&self) -> &State {
        self.inner.state()
    }

    fn nu(&self) -> usize {
        self.inner.nu()
    }

    fn create_data(&self) -> ActionData {
        let mut d = self.inner.create_data();
        let inner = std::mem::replace(&mut d.workspace, Box::new(()));
        let nq = self.model.nq;
        d.workspace = Box::new(OnFloorWs {
            inner,
            lifts: vec![0.0; self.items.len()],
            shifts: vec![Vector2::zeros(); self.items.len()],
            data: Data::new(&self.model),
            q: DVector::zeros(nq),
            j: Matrix6xX::zeros(self.model.nv),
            row: DVector::zeros(self.model.nv),
            r: DVector::zeros(1),
            a_r: DVector::zeros(1),
            a_rr: DVector::zeros(1),
        });
        d
    }

    fn calc(&self, data: &mut ActionData, x: &DVector<f64>, u: Option<&DVector<f64>>) {
        self.with_inner(data, |m, d| m.calc(d, x, u));
        let ActionData {
            workspace, cost, ..
        } = data;
        let ws = workspace
            .downcast_mut::<OnFloorWs>()
            .expect("action data used with the model that created it");
        if Self::idle(ws) {
            return;
        }
        ws.q.copy_from(&x.rows(0, self.model.nq));
        forward_kinematics(&self.model, &mut ws.data, &ws.q);
        update_frame_placements(&self.model, &mut ws.data);
        let scale = if u.is_some() { self.dt } else { 1.0 };
        let mut extra = 0.0;
        for i in 0..self.items.len() {
            for c in [2, 0, 1] {
                if !Self::moves(ws, i, c) {
                    continue;
                }
                let it = &self.items[i];
                let p = ws.data.o_mf[it.frame].act_point(&it.offset)[c];
                extra += it.weight * self.difference(ws, i, c, p).0;
            }
        }
        *cost += scale * extra;
    }

    fn calc_diff(&self, data: &mut ActionData, x: &DVector<f64>, u: Option<&DVector<f64>>) {
        self.with_inner(data, |m, d| m.calc_diff(d, x, u));
        let ActionData {
            workspace, lx, lxx, ..
        } = data;
        let ws = workspace
            .downcast_mut::<OnFloorWs>()
            .expect("action data used with the model that created it");
        if Self::idle(ws) {
            return;
        }
        let (nq, nv) = (self.model.nq, self.model.nv);
        ws.q.copy_from(&x.rows(0, nq));
        compute_joint_jacobians(&self.model, &mut ws.data, &ws.q);
        update_frame_placements(&self.model, &mut ws.data);
        let scale = if u.is_some() { self.dt } else { 1.0 };
        for i in 0..self.items.len() {
            if ![2, 0, 1].iter().any(|&c| Self::moves(ws, i, c)) {
                continue;
            }
            let (frame, offset, w) = {
                let it = &self.items[i];
                (it.frame, it.offset, it.weight)
            };
            let placement = ws.data.o_mf[frame];
            frame_jacobian(
                &self.model,
                &ws.data,
                frame,
                ReferenceFrame::LocalWorldAligned,
                &mut ws.j,
            );
            let a = placement.rotation * offset;
            for comp in [2, 0, 1] {
                if !Self::moves(ws, i, comp) {
                    continue;
                }
                let p = placement.act_point(&offset)[comp];
                let (_, g, hcc) = self.difference(ws, i, comp, p);
                // The point's velocity row of this component: v_c + (ω × R o)_c.
                for c in 0..nv {
                    let (jx, jy, jz) = (ws.j[(3, c)], ws.j[(4, c)], ws.j[(5, c)]);
                    ws.row[c] = match comp {
                        0 => ws.j[(0, c)] + jy * a.z - jz * a.y,
                        1 => ws.j[(1, c)] + jz * a.x - jx * a.z,
                        _ => ws.j[(2, c)] + jx * a.y - jy * a.x,
                    };
                }
                let (gw, hw) = (scale * w * g, scale * w * hcc);
                for c in 0..nv {
                    let jc = ws.row[c];
                    if jc == 0.0 {
                        continue;
                    }
                    lx[c] += gw * jc;
                    if hw != 0.0 {
                        for r in 0..nv {
                            lxx[(r, c)] += hw * ws.row[r] * jc;
                        }
                    }
                }
            }
        }
    }

    fn control_bounds(&self) -> Option<(&DVector<f64>, &DVector<f64>)> {
        self.inner.control_bounds()
    }

    fn contacts_mut(&self, data: &mut ActionData, f: &mut dyn FnMut(&mut RigidContact)) {
        self.with_inner(data, |m, d| m.contacts_mut(d, f));
    }
}

impl MpcPlan {
    /// Reads each node's costs on a foot point's height from the problem's description of its costs
    /// (`node_costs`, one per node `0..N` or more: `GaitProblem::node_costs`), for [`MpcSettings::terrain`](super::MpcSettings::terrain).
    pub fn set_floor_items(
        &mut self,
        node_costs: &[serde_json::Value],
        file: &str,
    ) -> Result<(), ValidateError> {
        let n = self.nodes();
        if node_costs.len() < n {
            return Err(ValidateError::Plan {
                file: file.into(),
                message: format!(
                    "describes the costs of {} nodes, the plan has {n}",
                    node_costs.len()
                ),
            });
        }
        let mut fk = Data::new(&self.model);
        let nq = self.model.nq;
        self.floor_items = (0..n)
            .map(|j| {
                let q = self.xs[j].rows(0, nq).into_owned();
                floor_items(&self.model, &mut fk, &q, &node_costs[j], file)
            })
            .collect::<Result<_, _>>()?;
        Ok(())
    }
}

/// The pool's nodes on the told floor ([`MpcSettings::terrain`](super::MpcSettings::terrain)): per pool node, the fine node and (in a
/// mixed window) the coarse node starting there, as the window holds them.
pub(super) struct FloorPool {
    pub(super) fine: Vec<Arc<OnFloor>>,
    pub(super) coarse: Vec<Arc<OnFloor>>,
}

impl FloorPool {
    /// The node the window holds at slot `i` (pool node `p`): fine before `coarse_from`, coarse from there.
    pub(super) fn node(&self, i: usize, p: usize, coarse_from: usize) -> &OnFloor {
        if i < coarse_from {
            &self.fine[p]
        } else {
            &self.coarse[p]
        }
    }
}

impl Mpc {
    /// Tells the controller the walk's floor (before its first tick; [`MpcSettings::terrain`](super::MpcSettings::terrain)).
    /// A uniform offset of the whole floor is a vertical translation of the walk, under which the plan's
    /// problem is invariant: the controller moves its frame by it (the measured state is lowered by the
    /// offset), and its window sees the patches' heights above the offset floor.
    pub fn tell_floor(&mut self, floor: &FloorMap) {
        let base = floor.base_m;
        self.floor_offset_m = base;
        self.floor = FloorMap {
            base_m: 0.0,
            patches: floor
                .patches
                .iter()
                .map(|&(x, y, h)| (x, y, h - base))
                .collect(),
        };
    }

    /// The floor the window sees: the told floor less its uniform offset ([`Mpc::floor_offset`]).
    pub fn floor(&self) -> &FloorMap {
        &self.floor
    }

    /// The told floor's uniform offset (m), by which the controller's frame is moved up.
    pub fn floor_offset(&self) -> f64 {
        self.floor_offset_m
    }

    /// With [`MpcSettings::terrain`](super::MpcSettings::terrain), sets each window node's floor heights for a window in cycle `cycle`'s
    /// frame; returns the first node whose heights changed (`h`: none). No allocation.
    pub(super) fn set_floor(&mut self, cycle: usize) -> usize {
        let Some(t) = &self.terrain else {
            return self.h;
        };
        let frame_x = cycle as f64 * self.stride;
        let mut dirty = self.h;
        for i in 0..self.h {
            let m = t.node(i, self.slots[i], self.coarse_from);
            if m.set_lifts(
                &mut self.win.running_data[i],
                &self.floor,
                frame_x,
                self.stride,
            ) {
                dirty = dirty.min(i);
            }
        }
        dirty
    }

    /// The floor items of window node `i` (name, model frame) and the floor's height at each as the last tick
    /// set it (for tests and diagnostics; empty without [`MpcSettings::terrain`](super::MpcSettings::terrain)).
    pub fn floor_lifts(&mut self, i: usize) -> Vec<(String, usize, f64)> {
        let Some(t) = &self.terrain else {
            return Vec::new();
        };
        let m = t.node(i, self.slots[i], self.coarse_from);
        let ws = self.win.running_data[i].ws::<OnFloorWs>();
        m.items()
            .iter()
            .zip(&ws.lifts)
            .map(|(it, l)| (it.name.clone(), it.frame, *l))
            .collect()
    }
}

/// The pool's nodes `pool` (two cycles of `plan`'s nodes, each of `span` plan nodes) as [`OnFloor`] nodes
/// with their floor items ([`MpcPlan::floor_items`](super::MpcPlan::floor_items); refused when the plan has none).
pub(super) fn on_floor(
    plan: &MpcPlan,
    pool: &[Arc<dyn ActionModel>],
    pool_t: &[f64],
    span: usize,
) -> Result<Vec<Arc<OnFloor>>, ValidateError> {
    let n = plan.nodes();
    if plan.floor_items.len() != n {
        return Err(ValidateError::Setting {
            file: "mpc".into(),
            field: "mpc-terrain".into(),
            value: "true".into(),
            reason: format!(
                "the MPC plan has the floor items of {} nodes, not its {n} (MpcPlan::set_floor_items)",
                plan.floor_items.len()
            ),
        });
    }
    Ok(pool
        .iter()
        .enumerate()
        .map(|(p, m)| {
            let dt = pool_t[(p + span).min(pool_t.len() - 1)] - pool_t[p];
            Arc::new(OnFloor::new(
                m.clone(),
                plan.model.clone(),
                plan.floor_items[p % n].clone(),
                dt,
                p / n,
            ))
        })
        .collect())
}
