//! Foothold adjustment in the MPC window ([`MpcSettings::step`](super::MpcSettings::step), `--mpc-step`): a
//! walker pushed sideways cannot recover by ankle and hip torques alone, it steps. At each tick the coming
//! footholds of each foot move with the CoM's velocity error against the chained plan, by the capture-point
//! offset `Δ = gain · (v_com − v_com,plan) · √(z_com / g)` (Pratt et al. 2006, Hof 2008), clamped (laterally
//! more outward than inward, so that the feet do not cross).
//!
//! What moves, per foot (a frame's foot is its name's `_l` / `_r` suffix):
//! - **A coming stance of the foot** (its first contact after the tick): every contact reference of its
//!   frames in the window and its stance cost items (landing, drift) by `Δ`, and the swing targets leading
//!   to it by `Δ` times the swing's progress at their node (0 at toe-off, 1 at the landing), so that the
//!   swing bends towards the new foothold rather than jumping to it.
//! - **A stance of the foot that has landed**: its frames not yet in contact and its stance cost items by the
//!   foot's landing error (the first frame's, measured at the stance's first tick, as the MPC without the
//!   option moves the landed frames' references): the whole foot is held where it landed.
//!
//! Horizontal shifts of the cost items are the [`OnFloor`](super::terrain::OnFloor) node's (its
//! `shifts`), the contact references are moved by `Mpc::move_contacts`. On the plan the CoM velocity error
//! and the landing errors are zero, and so is every shift: the window is then the one without the option.

use super::terrain::FloorItem;
use super::{ALWAYS, Mpc, MpcPlan};
use crate::error::ValidateError;
use gait_optimizer::algorithms::center_of_mass_velocity;
use gait_optimizer::multibody::{Data, Model};
use nalgebra::{DVector, Vector2};
use serde::{Deserialize, Serialize};

/// The foothold adjustment's gain and clamps ([`MpcSettings::step`](super::MpcSettings::step)).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct StepAdjust {
    /// Gain on the capture-point offset (1: the linear inverted pendulum's capture point).
    pub gain: f64,
    /// Largest lateral shift away from the other foot (m).
    pub outward_m: f64,
    /// Largest lateral shift towards the other foot (m): keeps the feet from crossing.
    pub inward_m: f64,
    /// Largest shift along the walking direction, either way (m; 0.05 by default: a short step back or ahead
    /// saves a backward push the lateral shifts alone fall on, where 15 cm lost forward pushes; 0: lateral
    /// shifts only, the default before 2026-12-25; docs/notes/stepping.md, session-25.md).
    pub forward_m: f64,
}

impl Default for StepAdjust {
    fn default() -> Self {
        StepAdjust {
            gain: 1.0,
            outward_m: 0.15,
            inward_m: 0.05,
            forward_m: 0.05,
        }
    }
}

impl StepAdjust {
    /// Refuses a gain or clamp that makes no adjustment, naming the field.
    pub fn check(&self, file: &str) -> Result<(), ValidateError> {
        let bad = |field: &str, v: f64, reason: &str| ValidateError::Setting {
            file: file.into(),
            field: field.into(),
            value: v.to_string(),
            reason: reason.into(),
        };
        if !(self.gain > 0.0 && self.gain <= 5.0) {
            return Err(bad("mpc-step-gain", self.gain, "must be in (0, 5]"));
        }
        for (f, v) in [
            ("mpc-step-outward", self.outward_m),
            ("mpc-step-inward", self.inward_m),
            ("mpc-step-forward", self.forward_m),
        ] {
            if !(0.0..=0.5).contains(&v) {
                return Err(bad(f, v, "must be a length in [0, 0.5] m"));
            }
        }
        Ok(())
    }
}

/// Which foot a frame is on (by its name's suffix).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Foot {
    /// `_l`.
    Left = 0,
    /// `_r`.
    Right = 1,
}

/// The foot of frame `f` of `model` (`None`: neither).
pub fn foot_of(model: &Model, f: usize) -> Option<Foot> {
    let name = model.frames.get(f)?.name.as_str();
    if name.ends_with("_l") {
        Some(Foot::Left)
    } else if name.ends_with("_r") {
        Some(Foot::Right)
    } else {
        None
    }
}

/// Where a floor item of a cycle node stands in its foot's stances: its foot, the offset (plan nodes, from
/// the item's node) of the first node of the foot stance it belongs to (≤ 0 in a stance, > 0 for a swing
/// target: the coming landing), and the swing's progress (1 in a stance).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ItemStance {
    /// The item's foot.
    pub foot: Foot,
    /// Plan nodes from the item's node to its foot stance's first node (`i64::MAX`: the foot never lifts).
    pub start: i64,
    /// Swing progress at the node (0..=1).
    pub ramp: f64,
}

/// The foothold adjustment's state in an [`Mpc`]: the plan's contact pattern per foot and CoM, the items'
/// and contacts' stances, and this tick's offsets.
pub(super) struct Stepping {
    pub(super) settings: StepAdjust,
    /// Per model frame, its foot.
    pub(super) frame_foot: Vec<Option<Foot>>,
    /// Per cycle node, per floor item of that node: its stance (`None`: no foot, or a barrier).
    pub(super) items: Vec<Vec<Option<ItemStance>>>,
    /// Per pool node, per contact of its data: nodes back to its foot stance's first node ([`ALWAYS`]).
    pub(super) ref_back: Vec<Vec<i64>>,
    /// Per cycle node: the plan's CoM velocity (x, y) and √(z_com / g).
    plan_com: Vec<(Vector2<f64>, f64)>,
    /// This tick's offsets per foot (x, y; m).
    pub(super) delta: [Vector2<f64>; 2],
    data: Data,
    q: DVector<f64>,
    v: DVector<f64>,
}

/// Per cycle node `0..n` (cyclic), whether foot `foot` is in contact (`contacts`: the node's contact frames).
fn foot_contact(frame_foot: &[Option<Foot>], contacts: &[Vec<usize>], foot: Foot) -> Vec<bool> {
    contacts
        .iter()
        .map(|fs| {
            fs.iter()
                .any(|&f| frame_foot.get(f).copied().flatten() == Some(foot))
        })
        .collect()
}

/// Nodes back from `j` to the first node of the stance `j` is in (`c[j]`), cyclic; [`ALWAYS`] when every
/// node is in contact.
fn back_to_start(c: &[bool], j: usize) -> i64 {
    let n = c.len();
    let mut back = 0;
    while back < n && c[(j + n - 1 - back) % n] {
        back += 1;
    }
    if back >= n { ALWAYS } else { back as i64 }
}

impl Stepping {
    /// The adjustment for `plan`'s pool of two cycles, whose node `p` has the contact frames `pool_frames[p]`
    /// (in its data's order).
    pub(super) fn new(
        plan: &MpcPlan,
        settings: StepAdjust,
        pool_frames: &[Vec<usize>],
    ) -> Result<Stepping, ValidateError> {
        let model = &plan.model;
        let n = plan.nodes();
        if plan.floor_items.len() != n {
            return Err(ValidateError::Setting {
                file: "mpc".into(),
                field: "mpc-step".into(),
                value: "true".into(),
                reason: format!(
                    "the MPC plan has the cost items of {} nodes, not its {n} (MpcPlan::set_floor_items)",
                    plan.floor_items.len()
                ),
            });
        }
        let frame_foot: Vec<Option<Foot>> =
            (0..model.frames.len()).map(|f| foot_of(model, f)).collect();
        let contact = [Foot::Left, Foot::Right]
            .map(|ft| foot_contact(&frame_foot, &plan.contact_frames[..n], ft));
        let items = (0..n)
            .map(|j| {
                plan.floor_items[j]
                    .iter()
                    .map(|it| item_stance(it, &frame_foot, &contact, j))
                    .collect()
            })
            .collect();
        let ref_back = pool_frames
            .iter()
            .enumerate()
            .map(|(p, fs)| {
                fs.iter()
                    .map(|&f| match frame_foot[f] {
                        Some(ft) => back_to_start(&contact[ft as usize], p % n),
                        None => ALWAYS,
                    })
                    .collect()
            })
            .collect();
        let mut data = Data::new(model);
        let nq = model.nq;
        let plan_com = (0..n)
            .map(|j| {
                let q = plan.xs[j].rows(0, nq).into_owned();
                let v = plan.xs[j].rows(nq, model.nv).into_owned();
                let (c, vc) = center_of_mass_velocity(model, &mut data, &q, &v);
                let g = model.gravity.linear.norm();
                (Vector2::new(vc.x, vc.y), (c.z.max(0.0) / g).sqrt())
            })
            .collect();
        Ok(Stepping {
            settings,
            frame_foot,
            items,
            ref_back,
            plan_com,
            delta: [Vector2::zeros(); 2],
            data,
            q: DVector::zeros(nq),
            v: DVector::zeros(model.nv),
        })
    }

    /// Sets this tick's offsets from the measured state `x` at cycle node `j`: the capture-point offset of
    /// the CoM velocity error, clamped per foot. No allocation.
    pub(super) fn set_offsets(&mut self, model: &Model, x: &DVector<f64>, j: usize) {
        let nq = model.nq;
        self.q.copy_from(&x.rows(0, nq));
        self.v.copy_from(&x.rows(nq, model.nv));
        let (_, vc) = center_of_mass_velocity(model, &mut self.data, &self.q, &self.v);
        let (v_plan, tc) = self.plan_com[j];
        let s = &self.settings;
        let d = (Vector2::new(vc.x, vc.y) - v_plan) * (s.gain * tc);
        let dx = d.x.clamp(-s.forward_m, s.forward_m);
        // Left foot: outward is +y; right foot: outward is −y.
        self.delta[Foot::Left as usize] = Vector2::new(dx, d.y.clamp(-s.inward_m, s.outward_m));
        self.delta[Foot::Right as usize] = Vector2::new(dx, d.y.clamp(-s.outward_m, s.inward_m));
    }

    /// The horizontal move of a foot `foot`'s reference or target whose foot stance starts at chained node
    /// `start` (`i64::MIN`: always in contact), at a tick at chained node `k`, with swing progress `ramp`:
    /// the offset for a coming stance, the foot's landing error (from `landings`) for one that has landed.
    pub(super) fn shift(
        &self,
        foot: Foot,
        start: i64,
        k: i64,
        ramp: f64,
        landings: &[(i64, usize, Vector2<f64>)],
    ) -> Vector2<f64> {
        if start > k {
            return self.delta[foot as usize] * ramp;
        }
        if start == i64::MIN {
            return Vector2::zeros();
        }
        landings
            .iter()
            .find(|l| l.0 == start && self.frame_foot.get(l.1).copied().flatten() == Some(foot))
            .map_or(Vector2::zeros(), |l| l.2)
    }
}

/// The stance of floor item `it` at cycle node `j` (see [`ItemStance`]); `contact[foot]`: the foot's
/// contact per cycle node.
fn item_stance(
    it: &FloorItem,
    frame_foot: &[Option<Foot>],
    contact: &[Vec<bool>; 2],
    j: usize,
) -> Option<ItemStance> {
    it.xy.as_ref()?;
    let foot = frame_foot.get(it.frame).copied().flatten()?;
    let c = &contact[foot as usize];
    let n = c.len();
    if c[j] {
        let back = back_to_start(c, j);
        return Some(ItemStance {
            foot,
            start: if back == ALWAYS { ALWAYS } else { -back },
            ramp: 1.0,
        });
    }
    let ahead = (1..=n).find(|a| c[(j + a) % n])?;
    let behind = (1..=n).find(|b| c[(j + n - b % n) % n]).unwrap_or(n);
    Some(ItemStance {
        foot,
        start: ahead as i64,
        ramp: behind as f64 / (behind + ahead) as f64,
    })
}

impl Mpc {
    /// With [`MpcSettings::step`](super::MpcSettings::step): every window target's horizontal shift at a
    /// tick at chained node `k`; returns the first node whose shifts changed (`h`: none). Run after
    /// [`Stepping::set_offsets`] and `move_contacts` (the landings it records). No allocation.
    pub(super) fn set_steps(&mut self, k: usize) -> usize {
        let (Some(st), Some(_)) = (self.stepping.as_ref(), self.terrain.as_ref()) else {
            return self.h;
        };
        let (n, kk) = (self.n, k as i64);
        let base = ((k / n) * n) as i64;
        let mut dirty = self.h;
        for i in 0..self.h {
            let p = self.slots[i];
            let ws = self.win.running_data[i].ws::<super::terrain::OnFloorWs>();
            let stances = &st.items[p % n];
            for (s, out) in stances.iter().zip(ws.shifts.iter_mut()) {
                let d = match s {
                    None => Vector2::zeros(),
                    Some(s) => {
                        let start = if s.start == ALWAYS {
                            i64::MIN
                        } else {
                            base + p as i64 + s.start
                        };
                        st.shift(s.foot, start, kk, s.ramp, &self.landings)
                    }
                };
                if d != *out {
                    *out = d;
                    dirty = dirty.min(i);
                }
            }
        }
        dirty
    }

    /// This tick's foothold offsets per foot (left, right; x, y in m), zero without
    /// [`MpcSettings::step`](super::MpcSettings::step) (for tests and diagnostics).
    pub fn step_offsets(&self) -> [Vector2<f64>; 2] {
        self.stepping
            .as_ref()
            .map_or([Vector2::zeros(); 2], |s| s.delta)
    }

    /// The horizontal shifts of window node `i`'s cost targets as the last tick set them (item name, frame,
    /// shift; empty without [`MpcSettings::step`](super::MpcSettings::step)).
    pub fn step_shifts(&mut self, i: usize) -> Vec<(String, usize, Vector2<f64>)> {
        let Some(t) = &self.terrain else {
            return Vec::new();
        };
        if self.stepping.is_none() {
            return Vec::new();
        }
        let m = t.node(i, self.slots[i], self.coarse_from);
        let ws = self.win.running_data[i].ws::<super::terrain::OnFloorWs>();
        m.items()
            .iter()
            .zip(&ws.shifts)
            .map(|(it, s)| (it.name.clone(), it.frame, *s))
            .collect()
    }
}
