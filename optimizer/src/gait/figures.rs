//! Gait-lab figures of one optimized gait cycle ([`GaitFigures`], [`gait_figures`]).
//!
//! The trajectory is one cycle from right foot flat to right foot flat (nodes `k = 0 … N`). The contact
//! schedule is given per node (`contacts[k]`: the contact frames active at node `k`, i.e. over the interval
//! `[t_k, t_{k+1})`); a frame belongs to a foot by its name: `sole_r`, `heel_r`, `toe_r` (right) and `sole_l`,
//! `heel_l`, `toe_l` (left).
//!
//! Time fractions (stance, double support) are **time-weighted over the running intervals**: interval
//! `[t_k, t_{k+1})`, `k = 0 … N−1`, counts for `t_{k+1} − t_k` with the contacts of node `k` (the terminal
//! node's contacts are not counted: it starts no interval). The figures are deterministic: maps are
//! `BTreeMap`s, every maximum is taken in a fixed order.

use std::collections::BTreeMap;

use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};
use thiserror::Error;

use super::events::Side;
use super::foot::FootFrame;
use super::mot::base_pose_to_opensim;
use super::trajectory::Trajectory;
use crate::human::pose::GRAVITY;
use crate::spatial::quat_to_matrix;

/// Fraction of a swing's airborne nodes left out at each end by [`GaitFigures::min_toe_clearance`].
pub const CLEARANCE_EXCLUDED_FRACTION: f64 = 0.2;

/// A figure for each foot.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Sides<T> {
    /// The left foot.
    pub left: T,
    /// The right foot.
    pub right: T,
}

/// Gait-lab figures of one cycle (SI units unless the name says otherwise).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GaitFigures {
    /// Stride time (s): last node time − first node time.
    pub stride_time: f64,
    /// Walking speed (m/s): forward displacement of the centre of mass between the first and the last node,
    /// divided by `stride_time`. Forward is the direction of the stride (the horizontal displacement of
    /// `heel_r`), or world X when the heel did not move.
    pub speed: f64,
    /// Stride length (m): horizontal (x, y) distance travelled by the `heel_r` point between the first and the
    /// last node (the cycle starts and ends at right foot flat).
    pub stride_length: f64,
    /// Cadence (steps/min): two steps per stride, `120 / stride_time`.
    pub cadence: f64,
    /// Stance (% of the cycle): time with at least one contact of that foot (module docs: time-weighted).
    pub stance_percent: Sides<f64>,
    /// Double support (% of the cycle): time with contacts of both feet.
    pub double_support_percent: f64,
    /// Minimum toe clearance (m): the lowest height (world z, floor at z = 0) of the foot's toe point (`toe_r`,
    /// `toe_l` of the trajectory's foot points) over the middle of its swing. A swing is a run of consecutive
    /// nodes at which the foot has no contact; of its `n` nodes the first and the last
    /// `⌊0.2·n⌋` ([`CLEARANCE_EXCLUDED_FRACTION`]) are left out (toe off and landing); the minimum is over the
    /// remaining nodes of every swing of that foot. `None` when the foot never leaves the floor.
    pub min_toe_clearance: Sides<Option<f64>>,
    /// Peak torque per joint (N·m/kg): `max_k |τ_k| / mass` over every node, by joint name.
    pub peak_torque_per_kg: BTreeMap<String, f64>,
    /// The largest of `peak_torque_per_kg` (N·m/kg); 0 without joints.
    pub max_torque_per_kg: f64,
    /// The joint of `max_torque_per_kg` (the first in joint order on a tie); empty without joints.
    pub max_torque_joint: String,
    /// Range of motion (deg): `max − min` of every joint angle over the nodes, by joint name, plus
    /// `pelvis_tilt`, `pelvis_list` and `pelvis_rotation` from the base orientation (the OpenSim
    /// `ground_pelvis` angles, as written to the `.mot` by `gait::mot`), unwrapped across ±180° before the range
    /// is taken.
    pub rom_deg: BTreeMap<String, f64>,
    /// Peak vertical ground reaction (body weights): `max_k Σ_c f_z / (mass · 9.81)` over every node, summing the
    /// vertical force of every contact frame (both feet in double support).
    pub peak_vertical_grf_bw: f64,
    /// Peak vertical ground reaction of each foot alone (body weights): `max_k Σ f_z / (mass · 9.81)` over
    /// that foot's contact frames, the figure a force plate under one foot reads (published single-foot peaks).
    #[serde(default)]
    pub peak_foot_vertical_grf_bw: Sides<f64>,
}

/// Errors of [`gait_figures`].
#[derive(Debug, Error, PartialEq)]
#[non_exhaustive]
pub enum FiguresError {
    /// The trajectory or the schedule cannot be measured.
    #[error("gait figures: {0}")]
    Input(String),
    /// A node holds an unusable value.
    #[error("gait figures: node {node} (t = {time} s): {what}")]
    Node {
        /// 0-based node index.
        node: usize,
        /// Its time (s).
        time: f64,
        /// What is wrong.
        what: String,
    },
}

/// The foot a contact frame belongs to, from its name (`sole_r`, `heel_l`, …): [`FootFrame::parse`]'s side.
pub fn contact_side(frame: &str) -> Option<Side> {
    FootFrame::parse(frame).map(|f| f.side)
}

fn unwrap_degrees(x: &[f64]) -> Vec<f64> {
    let mut out = Vec::with_capacity(x.len());
    let mut offset = 0.0_f64;
    for (k, &v) in x.iter().enumerate() {
        if k > 0 {
            let d: f64 = v + offset - out[k - 1];
            offset -= 360.0 * (d / 360.0).round();
        }
        out.push(v + offset);
    }
    out
}

fn range(x: impl Iterator<Item = f64>) -> f64 {
    let (lo, hi) = x.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
        (lo.min(v), hi.max(v))
    });
    hi - lo
}

/// Computes [`GaitFigures`] of `traj` with the contact schedule `contacts` (one list of active contact frames
/// per node, `contacts.len() == traj.len()`) for a subject of `mass` kg. See the field docs for the definitions.
///
/// Errors: a malformed trajectory, fewer than two nodes, times that do not increase, a schedule of the wrong
/// length or naming a frame that is not a foot contact, a mass that is not a positive number, a non-finite
/// value, or a base quaternion far from unit norm.
pub fn gait_figures(
    traj: &Trajectory,
    contacts: &[Vec<String>],
    mass: f64,
) -> Result<GaitFigures, FiguresError> {
    check_inputs(traj, contacts, mass)?;
    let n = traj.len();
    let on = foot_contacts(traj, contacts)?;
    let t0 = traj.time[0];
    let stride_time = traj.time[n - 1] - t0;
    let (mut right, mut left, mut double) = (0.0, 0.0, 0.0);
    for k in 0..n - 1 {
        let dt = traj.time[k + 1] - traj.time[k];
        let [r, l] = on[k];
        if r {
            right += dt;
        }
        if l {
            left += dt;
        }
        if r && l {
            double += dt;
        }
    }
    let pct = |x: f64| 100.0 * x / stride_time;

    // Stride and speed.
    let heel = traj.feet[n - 1][0] - traj.feet[0][0];
    let stride = Vector3::new(heel.x, heel.y, 0.0);
    let stride_length = stride.norm();
    let forward = if stride_length > 0.0 {
        stride / stride_length
    } else {
        Vector3::x()
    };
    let speed = (traj.com[n - 1] - traj.com[0]).dot(&forward) / stride_time;

    let clearance = |side: usize, toe: usize| min_toe_clearance(traj, &on, side, toe);
    let (peak_torque_per_kg, max_torque_per_kg, max_torque_joint) = torque_peaks(traj, mass);
    let rom_deg = ranges_of_motion(traj);

    // Vertical ground reaction.
    let weight = mass * -GRAVITY[2];
    let peak_fz = traj
        .forces
        .iter()
        .map(|f| f.iter().map(|w| w[2]).sum::<f64>())
        .fold(f64::NEG_INFINITY, f64::max);
    let foot_peak = |side: Side| {
        let on_foot: Vec<bool> = traj
            .contact_frames
            .iter()
            .map(|(name, _)| contact_side(name) == Some(side))
            .collect();
        let peak = traj
            .forces
            .iter()
            .map(|f| {
                f.iter()
                    .zip(&on_foot)
                    .filter(|(_, on)| **on)
                    .map(|(w, _)| w[2])
                    .sum::<f64>()
            })
            .fold(f64::NEG_INFINITY, f64::max);
        peak / weight
    };

    Ok(GaitFigures {
        stride_time,
        speed,
        stride_length,
        cadence: 120.0 / stride_time,
        stance_percent: Sides {
            left: pct(left),
            right: pct(right),
        },
        double_support_percent: pct(double),
        min_toe_clearance: Sides {
            left: clearance(1, 3),
            right: clearance(0, 1),
        },
        peak_torque_per_kg,
        max_torque_per_kg,
        max_torque_joint,
        rom_deg,
        peak_vertical_grf_bw: peak_fz / weight,
        peak_foot_vertical_grf_bw: Sides {
            left: foot_peak(Side::Left),
            right: foot_peak(Side::Right),
        },
    })
}

/// The trajectory is complete and finite, its times increase and its base quaternions are unit; the schedule has
/// one entry per node and the mass is positive.
fn check_inputs(
    traj: &Trajectory,
    contacts: &[Vec<String>],
    mass: f64,
) -> Result<(), FiguresError> {
    let input = FiguresError::Input;
    traj.check("trajectory").map_err(|e| input(e.to_string()))?;
    let n = traj.len();
    if n < 2 {
        return Err(input(format!("{n} nodes, a cycle needs at least 2")));
    }
    if !(mass.is_finite() && mass > 0.0) {
        return Err(input(format!("mass = {mass} kg must be a positive number")));
    }
    if contacts.len() != n {
        return Err(input(format!(
            "the contact schedule has {} nodes, the trajectory {n}",
            contacts.len()
        )));
    }
    let node_err = |k: usize, what: String| FiguresError::Node {
        node: k,
        time: traj.time[k],
        what,
    };
    for k in 0..n {
        let finite = |what: &str, x: &mut dyn Iterator<Item = f64>| -> Result<(), FiguresError> {
            for v in x {
                if !v.is_finite() {
                    return Err(node_err(k, format!("{what} holds {v}")));
                }
            }
            Ok(())
        };
        finite("time", &mut std::iter::once(traj.time[k]))?;
        finite("q", &mut traj.q[k].iter().copied())?;
        finite("tau", &mut traj.tau[k].iter().copied())?;
        finite("forces", &mut traj.forces[k].iter().flatten().copied())?;
        finite("com", &mut traj.com[k].iter().copied())?;
        finite("feet", &mut traj.feet[k].iter().flatten().copied())?;
        if k > 0 && !(traj.time[k] > traj.time[k - 1]) {
            return Err(node_err(
                k,
                format!(
                    "time {} does not follow {} (times must increase)",
                    traj.time[k],
                    traj.time[k - 1]
                ),
            ));
        }
        let qn = traj.q[k].rows(3, 4).norm();
        if (qn - 1.0).abs() > super::mot::QUATERNION_NORM_TOLERANCE {
            return Err(node_err(k, format!("base quaternion norm {qn}, not 1")));
        }
    }

    Ok(())
}

/// Which foot touches at each node (`[right, left]`), from the contact schedule.
fn foot_contacts(
    traj: &Trajectory,
    contacts: &[Vec<String>],
) -> Result<Vec<[bool; 2]>, FiguresError> {
    let n = traj.len();
    let node_err = |k: usize, what: String| FiguresError::Node {
        node: k,
        time: traj.time[k],
        what,
    };
    let mut on = vec![[false; 2]; n]; // [right, left]
    for (k, frames) in contacts.iter().enumerate() {
        for f in frames {
            match contact_side(f) {
                Some(Side::Right) => on[k][0] = true,
                Some(Side::Left) => on[k][1] = true,
                None => {
                    return Err(node_err(
                        k,
                        format!(
                            "contact frame '{f}' is not a foot contact (sole_/heel_/toe_ r or l)"
                        ),
                    ));
                }
            }
        }
    }

    Ok(on)
}

/// A foot's lowest toe height over the middle of each of its airborne runs (`side`: 0 right, 1 left; `toe`: the
/// index of its toe point in `traj.feet`).
fn min_toe_clearance(traj: &Trajectory, on: &[[bool; 2]], side: usize, toe: usize) -> Option<f64> {
    let n = traj.len();
    let mut best: Option<f64> = None;
    let mut k = 0;
    while k < n {
        if on[k][side] {
            k += 1;
            continue;
        }
        let start = k;
        while k < n && !on[k][side] {
            k += 1;
        }
        let len = k - start;
        let skip = (CLEARANCE_EXCLUDED_FRACTION * len as f64).floor() as usize;
        for i in (start + skip)..(k - skip) {
            let z = traj.feet[i][toe].z;
            best = Some(best.map_or(z, |b: f64| b.min(z)));
        }
    }
    best
}

/// Each joint's peak |τ| per kilogram, and the largest of them with its joint.
fn torque_peaks(traj: &Trajectory, mass: f64) -> (BTreeMap<String, f64>, f64, String) {
    let mut peak_torque_per_kg = BTreeMap::new();
    let mut max_torque_per_kg = 0.0;
    let mut max_torque_joint = String::new();
    for (j, name) in traj.joint_names.iter().enumerate() {
        let peak = traj.tau.iter().map(|t| t[j].abs()).fold(0.0, f64::max) / mass;
        if max_torque_joint.is_empty() || peak > max_torque_per_kg {
            max_torque_per_kg = peak;
            max_torque_joint = name.clone();
        }
        peak_torque_per_kg.insert(name.clone(), peak);
    }

    (peak_torque_per_kg, max_torque_per_kg, max_torque_joint)
}

/// Each joint's range of motion and the pelvis's three angles' (degrees).
fn ranges_of_motion(traj: &Trajectory) -> BTreeMap<String, f64> {
    let mut rom_deg = BTreeMap::new();
    for (j, name) in traj.joint_names.iter().enumerate() {
        rom_deg.insert(
            name.clone(),
            range(traj.q.iter().map(|q| q[7 + j].to_degrees())),
        );
    }
    let pelvis: Vec<[f64; 3]> = traj
        .q
        .iter()
        .map(|q| {
            let r: Matrix3<f64> = quat_to_matrix(q[3], q[4], q[5], q[6]);
            let c = base_pose_to_opensim(&r, &Vector3::new(q[0], q[1], q[2]));
            [c[0].to_degrees(), c[1].to_degrees(), c[2].to_degrees()]
        })
        .collect();
    for (c, name) in ["pelvis_tilt", "pelvis_list", "pelvis_rotation"]
        .iter()
        .enumerate()
    {
        let series: Vec<f64> = pelvis.iter().map(|p| p[c]).collect();
        rom_deg.insert(name.to_string(), range(unwrap_degrees(&series).into_iter()));
    }

    rom_deg
}

#[cfg(test)]
mod tests {
    use nalgebra::DVector;

    use super::*;
    use crate::algorithms::contact::ContactKind;
    use crate::human::pose::{opensim_to_base_pose, quaternion_xyzw};

    const N: usize = 101; // nodes 0 … 100, dt = 0.01 s: stride 1 s.

    /// A synthetic cycle with known answers (see the assertions of `synthetic_cycle_has_known_figures`).
    fn synthetic() -> (Trajectory, Vec<Vec<String>>) {
        let joints = vec!["knee_angle_r".to_string(), "ankle_angle_l".to_string()];
        let time: Vec<f64> = (0..N).map(|k| k as f64 * 0.01).collect();
        let mut q = Vec::new();
        for (k, &t) in time.iter().enumerate() {
            let mut x = DVector::zeros(9);
            // Pelvis tilt 5° + 3° sin, list 0, rotation 170° + 20°·t (crosses 180°: ROM 20° after unwrapping).
            let tilt = (5.0 + 3.0 * (2.0 * std::f64::consts::PI * t).sin()).to_radians();
            let rot = (170.0 + 20.0 * t).to_radians();
            let (r, p) = opensim_to_base_pose(tilt, 0.0, rot, 1.3 * t, 0.9, 0.0);
            let quat = quaternion_xyzw(&r);
            x[0] = p.x;
            x[1] = p.y;
            x[2] = p.z;
            for c in 0..4 {
                x[3 + c] = quat[c];
            }
            // Knee: 30° sin (ROM 60°); ankle: linear from −10° to +15° (ROM 25°).
            x[7] = (30.0 * (2.0 * std::f64::consts::PI * t).sin()).to_radians();
            x[8] = (-10.0 + 25.0 * k as f64 / (N - 1) as f64).to_radians();
            q.push(x);
        }
        let tau: Vec<DVector<f64>> = (0..N)
            .map(|k| DVector::from_vec(vec![if k == 40 { -150.0 } else { 10.0 }, 80.0]))
            .collect();
        // Right foot in contact on nodes 0–59 and 90–100, left on 0–9 and 50–100.
        let contacts: Vec<Vec<String>> = (0..N)
            .map(|k| {
                let mut c = Vec::new();
                if !(60..90).contains(&k) {
                    c.push(if k < 60 { "sole_r" } else { "heel_r" }.to_string());
                }
                if !(10..50).contains(&k) {
                    c.push("toe_l".to_string());
                }
                c
            })
            .collect();
        let forces: Vec<Vec<[f64; 6]>> = (0..N)
            .map(|k| {
                let fz = if k == 25 { 900.0 } else { 700.0 };
                vec![
                    [0.0, 0.0, fz, 0.0, 0.0, 0.0],
                    [0.0, 0.0, 35.0, 0.0, 0.0, 0.0],
                ]
            })
            .collect();
        // heel_r ends 1.2 m ahead along x (stride length); the CoM travels 1.3 m along x (speed 1.3 m/s).
        let feet: Vec<[Vector3<f64>; 4]> = (0..N)
            .map(|k| {
                // Left toe height: a parabola over the left swing (nodes 10–49), 0 elsewhere; at node 12 (inside
                // the excluded first 20 % of the 40 airborne nodes) a dip to −0.05 that must be ignored.
                let s = (k as f64 - 10.0) / 39.0;
                let lz = if (10..50).contains(&k) {
                    if k == 12 {
                        -0.05
                    } else {
                        0.02 + 0.1 * s * (1.0 - s)
                    }
                } else {
                    0.0
                };
                let rz = if (60..90).contains(&k) { 0.03 } else { 0.0 };
                let hx = if k == N - 1 { 1.2 } else { 0.0 };
                [
                    Vector3::new(hx, -0.1, 0.0),
                    Vector3::new(0.2, -0.1, rz),
                    Vector3::new(0.5, 0.1, 0.0),
                    Vector3::new(0.7, 0.1, lz),
                ]
            })
            .collect();
        let com: Vec<Vector3<f64>> = time
            .iter()
            .map(|&t| Vector3::new(1.3 * t, 0.0, 0.9))
            .collect();
        let traj = Trajectory {
            joint_names: joints,
            contact_frames: vec![
                ("sole_r".into(), ContactKind::Placement6D),
                ("toe_l".into(), ContactKind::Point3D),
            ],
            time,
            phase: vec![1; N],
            q,
            v: vec![DVector::zeros(8); N],
            tau,
            forces,
            com,
            feet,
        };
        (traj, contacts)
    }

    #[test]
    fn synthetic_cycle_has_known_figures() {
        let (traj, contacts) = synthetic();
        let f = gait_figures(&traj, &contacts, 75.0).unwrap();
        let close = |a: f64, b: f64, tol: f64| (a - b).abs() < tol;
        assert!(close(f.stride_time, 1.0, 1e-12), "{}", f.stride_time);
        assert!(close(f.cadence, 120.0, 1e-9));
        assert!(close(f.stride_length, 1.2, 1e-12));
        assert!(close(f.speed, 1.3, 1e-12), "{}", f.speed);
        // Right: intervals 0–59 and 90–99 → 70 of 100; left: 0–9 and 50–99 → 60; both: 0–9, 50–59 and
        // 90–99 → 30.
        assert!(
            close(f.stance_percent.right, 70.0, 1e-9),
            "{:?}",
            f.stance_percent
        );
        assert!(
            close(f.stance_percent.left, 60.0, 1e-9),
            "{:?}",
            f.stance_percent
        );
        assert!(close(f.double_support_percent, 30.0, 1e-9));
        // Left swing: nodes 10–49 (40), skip 8 at each end → nodes 18–41; the parabola is lowest at node 18.
        let s = 8.0 / 39.0;
        let left = f.min_toe_clearance.left.unwrap();
        assert!(close(left, 0.02 + 0.1 * s * (1.0 - s), 1e-12), "{left}");
        assert_eq!(f.min_toe_clearance.right, Some(0.03));
        assert!(close(f.peak_torque_per_kg["knee_angle_r"], 2.0, 1e-12));
        assert!(close(
            f.peak_torque_per_kg["ankle_angle_l"],
            80.0 / 75.0,
            1e-12
        ));
        assert_eq!(f.max_torque_joint, "knee_angle_r");
        assert!(close(f.max_torque_per_kg, 2.0, 1e-12));
        // Sampled at 0.01 s, the sines reach their extremes exactly (t = 0.25, 0.75).
        assert!(
            close(f.rom_deg["knee_angle_r"], 60.0, 1e-9),
            "{:?}",
            f.rom_deg
        );
        assert!(close(f.rom_deg["ankle_angle_l"], 25.0, 1e-9));
        assert!(
            close(f.rom_deg["pelvis_tilt"], 6.0, 1e-9),
            "{:?}",
            f.rom_deg
        );
        assert!(
            close(f.rom_deg["pelvis_list"], 0.0, 1e-9),
            "{:?}",
            f.rom_deg
        );
        assert!(
            close(f.rom_deg["pelvis_rotation"], 20.0, 1e-9),
            "{:?}",
            f.rom_deg
        );
        assert_eq!(f.rom_deg.len(), 5);
        assert!(close(f.peak_vertical_grf_bw, 935.0 / (75.0 * 9.81), 1e-12));
        // Each foot alone: the right sole's 900 N at node 25, the left toe's constant 35 N.
        let feet = &f.peak_foot_vertical_grf_bw;
        assert!(close(feet.right, 900.0 / (75.0 * 9.81), 1e-12), "{feet:?}");
        assert!(close(feet.left, 35.0 / (75.0 * 9.81), 1e-12), "{feet:?}");
    }

    #[test]
    fn figures_are_deterministic() {
        let (traj, contacts) = synthetic();
        let a = serde_json::to_string(&gait_figures(&traj, &contacts, 75.0).unwrap()).unwrap();
        let b = serde_json::to_string(&gait_figures(&traj, &contacts, 75.0).unwrap()).unwrap();
        assert_eq!(a, b);
        // Sorted keys: BTreeMap order.
        assert!(a.find("\"ankle_angle_l\"").unwrap() < a.find("\"knee_angle_r\"").unwrap());
        // Reads back (serde_json's default float parsing is not bit-exact: compare the structure).
        let back: GaitFigures = serde_json::from_str(&a).unwrap();
        let f = gait_figures(&traj, &contacts, 75.0).unwrap();
        assert_eq!(back.max_torque_joint, f.max_torque_joint);
        assert!(back.rom_deg.keys().eq(f.rom_deg.keys()));
        assert_eq!(back.min_toe_clearance.right, f.min_toe_clearance.right);
    }

    #[test]
    fn a_foot_that_never_leaves_the_floor_has_no_clearance() {
        let (traj, _) = synthetic();
        let both: Vec<Vec<String>> = vec![vec!["heel_r".into(), "sole_l".into()]; N];
        let f = gait_figures(&traj, &both, 75.0).unwrap();
        assert_eq!(
            f.min_toe_clearance,
            Sides {
                left: None,
                right: None
            }
        );
        assert!((f.double_support_percent - 100.0).abs() < 1e-9);
    }

    #[test]
    fn bad_inputs_are_errors() {
        let (traj, contacts) = synthetic();
        let e = gait_figures(&traj, &contacts[1..], 75.0)
            .unwrap_err()
            .to_string();
        assert!(e.contains("schedule"), "{e}");
        for m in [0.0, -70.0, f64::NAN] {
            let e = gait_figures(&traj, &contacts, m).unwrap_err().to_string();
            assert!(e.contains("mass"), "{e}");
        }
        let mut c = contacts.clone();
        c[3].push("hand_r".into());
        let e = gait_figures(&traj, &c, 75.0).unwrap_err().to_string();
        assert!(e.contains("hand_r") && e.contains("node 3"), "{e}");
        let mut t = traj.clone();
        t.tau[7][1] = f64::NAN;
        let e = gait_figures(&t, &contacts, 75.0).unwrap_err().to_string();
        assert!(e.contains("node 7") && e.contains("tau"), "{e}");
        let mut t = traj.clone();
        t.time[5] = t.time[4];
        let e = gait_figures(&t, &contacts, 75.0).unwrap_err().to_string();
        assert!(e.contains("increase"), "{e}");
        let mut t = traj;
        t.q[2][6] *= 2.0;
        let e = gait_figures(&t, &contacts, 75.0).unwrap_err().to_string();
        assert!(e.contains("quaternion"), "{e}");
    }
}
