//! The MPC's foothold adjustment (`gait walk --mpc --mpc-step`, docs/notes/stepping.md) on s01's periodic
//! plan (`walking` preset). Without MuJoCo: on the plan every offset and shift is zero and the controller is
//! the one without the option, bit for bit; off it (the base moving sideways) the offset is the clamped
//! capture-point offset of the CoM velocity error, the coming stances' contact references and the swing,
//! landing and drift targets move by it (swing targets by a part), nothing else moves, and a tick allocates
//! nothing. The shifted cost's gradient against finite differences. In MuJoCo: a push the MPC falls on is
//! survived with the option; the flags are refused without `--mpc` / `--mpc-step`. No timing is asserted.

mod common;

use common::{
    assert_clean_failure, chained, gait, mpc_walk, read_json, repo, walking_s01_copy,
    walking_s01_once,
};
use gait_optimizer::algorithms::center_of_mass_velocity;
use gait_optimizer::multibody::Data;
use gait_optimizer::ocp::{ActionData, ActionModel};
use gait_validate::Plan;
use gait_validate::mpc::stepping::{Foot, foot_of};
use gait_validate::mpc::terrain::{OnFloor, OnFloorWs};
use gait_validate::mpc::{MixedWindow, Mpc, MpcSettings, StepAdjust};
use gaitopt::cli::mpc::mpc_plan;
use nalgebra::{DVector, Vector2};
use std::path::PathBuf;

/// Counts the heap allocations of the calling thread.
#[path = "../optimizer/tests/common/alloc_count.rs"]
mod alloc_count;

#[global_allocator]
static ALLOC: alloc_count::Counting = alloc_count::Counting;

/// s01's `walking` plan, optimized once for the tests of this file.
fn s01() -> PathBuf {
    walking_s01_once()
}

/// The base's lateral velocity added off the plan (m/s, in the pelvis frame).
const PUSH_VY: f64 = 0.15;

#[test]
fn the_window_moves_the_coming_footholds_by_the_capture_offset_and_nothing_on_the_plan() {
    let out = s01();
    let plan = Plan::load(&out).unwrap();
    let mp = mpc_plan(&out, &plan).unwrap();
    let n = mp.nodes();
    let model = &mp.model;
    let nq = model.nq;
    let mut fk = Data::new(model);
    let step = StepAdjust::default();
    let mixed = MixedWindow {
        fine_s: 0.2,
        coarse: 2,
        plain: false,
    };
    for window in [None, Some(mixed)] {
        let off = MpcSettings {
            mixed: window,
            ..MpcSettings::default()
        };
        let on = MpcSettings {
            step: Some(step),
            ..off.clone()
        };
        // On the plan: nothing moves, the same controls and ticks.
        let mut a = Mpc::new(&mp, &off, 200).unwrap();
        let mut b = Mpc::new(&mp, &on, 200).unwrap();
        let mut u = DVector::zeros(plan.traj.tau[0].len());
        let mut d = vec![0.0; u.len()];
        let mut us = [Vec::new(), Vec::new()];
        for k in (n - 20)..(n + 40) {
            let x = chained(&plan, &mp, k);
            let t = (k / n) as f64 * mp.period() + mp.times[k % n];
            a.control_at(k, t, true, &x, &mut u, &mut d);
            us[0].push(u.clone());
            b.control_at(k, t, true, &x, &mut u, &mut d);
            us[1].push(u.clone());
            assert_eq!(b.step_offsets(), [Vector2::zeros(); 2], "tick {k}");
            for i in 0..b.horizon_nodes() {
                for (name, _, s) in b.step_shifts(i) {
                    assert_eq!(s, Vector2::zeros(), "tick {k} node {i}: {name}");
                }
            }
        }
        assert_eq!(a.stats().ticks, b.stats().ticks, "on the plan: other ticks");
        assert_eq!(us[0], us[1], "on the plan: other controls");

        // Off the plan: the base moves sideways (left), from the right foot's mid-stance on.
        let mut a = Mpc::new(&mp, &off, 200).unwrap();
        let mut b = Mpc::new(&mp, &on, 200).unwrap();
        let caps = b.capacities();
        let (mut allocs, mut refs_a, mut refs_b) = (0, Vec::new(), Vec::new());
        let (mut moved, mut kept, mut swing, mut stance) = (0, 0, 0, 0);
        let ticks = (n + 5)..(n + 60);
        let first = ticks.start;
        for k in ticks {
            let mut x = chained(&plan, &mp, k);
            x[nq + 1] += PUSH_VY;
            let t = (k / n) as f64 * mp.period() + mp.times[k % n];
            a.control_at(k, t, true, &x, &mut u, &mut d);
            let before = alloc_count::count();
            b.control_at(k, t, true, &x, &mut u, &mut d);
            if k > first {
                allocs += alloc_count::count() - before;
            }
            // The offset, computed here from the CoM velocity error.
            let (q, v) = (
                x.rows(0, nq).into_owned(),
                x.rows(nq, model.nv).into_owned(),
            );
            let (_, vc) = center_of_mass_velocity(model, &mut fk, &q, &v);
            let xp = &mp.xs[k % n];
            let (qp, vp) = (
                xp.rows(0, nq).into_owned(),
                xp.rows(nq, model.nv).into_owned(),
            );
            let (cp, vcp) = center_of_mass_velocity(model, &mut fk, &qp, &vp);
            let tc = (cp.z / model.gravity.linear.norm()).sqrt();
            let raw = (Vector2::new(vc.x, vc.y) - Vector2::new(vcp.x, vcp.y)) * (step.gain * tc);
            assert!(
                raw.y > 0.01,
                "tick {k}: a leftward CoM velocity error ({raw:?})"
            );
            let dx = raw.x.clamp(-step.forward_m, step.forward_m);
            let want = [
                Vector2::new(dx, raw.y.clamp(-step.inward_m, step.outward_m)),
                Vector2::new(dx, raw.y.clamp(-step.outward_m, step.inward_m)),
            ];
            let got = b.step_offsets();
            for f in 0..2 {
                assert!(
                    (got[f] - want[f]).amax() < 1e-12,
                    "tick {k}: {got:?} against {want:?}"
                );
            }
            // Contacts: each reference is the one without the option, or moved by its foot's offset.
            for i in 0..b.horizon_nodes() {
                a.contact_references(i, &mut refs_a);
                b.contact_references(i, &mut refs_b);
                assert_eq!(refs_a.len(), refs_b.len());
                for (&(fa, ra), &(fb, rb)) in refs_a.iter().zip(&refs_b) {
                    assert_eq!(fa, fb);
                    assert_eq!(ra.z, rb.z, "tick {k}, node {i}: moved vertically");
                    let dd = Vector2::new(rb.x - ra.x, rb.y - ra.y);
                    if dd.amax() < 1e-12 {
                        kept += 1;
                        continue;
                    }
                    let foot = foot_of(model, fa).expect("a foot frame") as usize;
                    assert!(
                        (dd - got[foot]).amax() < 1e-9,
                        "tick {k}, node {i}, frame {fa}: moved by {dd:?}, offset {:?}",
                        got[foot]
                    );
                    moved += 1;
                }
                // Targets: swing targets by a part of the offset, stance targets by all of it (or zero).
                for (name, frame, s) in b.step_shifts(i) {
                    // After the foot's landing, by its landing error (tiny here: the feet are the plan's).
                    if s.amax() < 1e-9 {
                        continue;
                    }
                    let o = got[foot_of(model, frame).unwrap() as usize];
                    if name.starts_with("swing_") {
                        let r = s.y / o.y;
                        assert!(
                            r > 0.0 && r <= 1.0 + 1e-12 && (s - o * r).amax() < 1e-12,
                            "tick {k} node {i} {name}: {s:?} of {o:?}"
                        );
                        swing += 1;
                    } else {
                        assert!(
                            (s - o).amax() < 1e-12,
                            "tick {k} node {i} {name}: {s:?} against {o:?}"
                        );
                        stance += 1;
                    }
                }
            }
        }
        eprintln!(
            "window {window:?}: {moved} contact references moved, {kept} kept; {swing} swing and {stance} \
             stance targets shifted; {allocs} allocations in the ticks"
        );
        assert!(moved > 0 && kept > 0, "moved {moved}, kept {kept}");
        assert!(swing > 0 && stance > 0, "swing {swing}, stance {stance}");
        assert_eq!(allocs, 0, "a tick allocated");
        assert_eq!(b.capacities(), caps, "buffers grew");
        assert_ne!(
            a.stats().ticks,
            b.stats().ticks,
            "the option changed nothing"
        );
    }
    assert_eq!(
        foot_of(model, model.frame_id("heel_l").unwrap()),
        Some(Foot::Left)
    );
}

/// The cost an [`OnFloor`] node adds with its targets moved sideways and forward, and its gradient, against
/// central differences on the state manifold, at nodes of the cycle off the plan.
#[test]
fn the_shifted_cost_gradient_matches_finite_differences() {
    let out = s01();
    let plan = Plan::load(&out).unwrap();
    let mp = mpc_plan(&out, &plan).unwrap();
    let state = &mp.state;
    let ndx = state.ndx();
    let (mut checked, mut worst) = (0, 0.0f64);
    for j in (0..mp.nodes()).step_by(5) {
        let items = &mp.floor_items[j];
        if !items.iter().any(|it| it.xy.is_some()) {
            continue;
        }
        let dt = mp.times[j + 1] - mp.times[j];
        let on = OnFloor::new(mp.models[j].clone(), mp.model.clone(), items.clone(), dt, 0);
        let mut d_on = on.create_data();
        let mut d_off = mp.models[j].create_data();
        for (i, (s, it)) in d_on
            .ws::<OnFloorWs>()
            .shifts
            .iter_mut()
            .zip(items)
            .enumerate()
        {
            if it.xy.is_some() {
                *s = Vector2::new(0.03 + 0.01 * i as f64, -0.05);
            }
        }
        let mut x = mp.xs[j].clone();
        x[1] += 0.01;
        x[7 + 4] -= 0.02;
        x[7 + 10] += 0.03;
        let u = &mp.us[j];
        let added = |x: &DVector<f64>, d_on: &mut ActionData, d_off: &mut ActionData| {
            on.calc(d_on, x, Some(u));
            mp.models[j].calc(d_off, x, Some(u));
            d_on.cost - d_off.cost
        };
        let c0 = added(&x, &mut d_on, &mut d_off);
        assert!(c0 != 0.0, "node {j}: the shifts added nothing");
        on.calc_diff(&mut d_on, &x, Some(u));
        mp.models[j].calc_diff(&mut d_off, &x, Some(u));
        let g = &d_on.lx - &d_off.lx;
        let (mut dx, mut xp, mut xm) = (
            DVector::zeros(ndx),
            DVector::zeros(x.len()),
            DVector::zeros(x.len()),
        );
        let eps = 1e-6;
        let scale = g.amax().max(1e-9);
        for i in 0..ndx / 2 {
            dx.fill(0.0);
            dx[i] = eps;
            state.integrate(&x, &dx, &mut xp);
            dx[i] = -eps;
            state.integrate(&x, &dx, &mut xm);
            let fd = (added(&xp, &mut d_on, &mut d_off) - added(&xm, &mut d_on, &mut d_off))
                / (2.0 * eps);
            worst = worst.max((fd - g[i]).abs() / scale);
        }
        assert!(g.rows(ndx / 2, ndx / 2).amax() <= 1e-9 * scale);
        // Quadratic targets: the Gauss–Newton Hessian is the inner node's.
        assert!((&d_on.lxx - &d_off.lxx).amax() <= 1e-9 * d_off.lxx.amax().max(1.0));
        checked += 1;
    }
    eprintln!("{checked} nodes: worst gradient error {worst:.2e} of the largest entry");
    assert!(checked > 5, "{checked} nodes with targets");
    assert!(
        worst < 1e-4,
        "the shifted cost's gradient is off: {worst:e}"
    );
}

/// `gait walk` of s01 for 3 cycles under the MPC with a leftward push at right mid-stance: `walk_mpc.json`.
fn walk_pushed(out: &std::path::Path, step: bool) -> serde_json::Value {
    let mut extra = vec![
        "--push-ns",
        PUSH_NS,
        "--push-dir-deg",
        PUSH_DIR,
        "--push-phase",
        PUSH_PHASE,
    ];
    if step {
        extra.push("--mpc-step");
    }
    mpc_walk(out, &extra)
}

/// The push of the walk test (measured: docs/notes/stepping.md).
const PUSH_NS: &str = "12.5";
const PUSH_DIR: &str = "90";
const PUSH_PHASE: &str = "mid_stance_r";

#[test]
fn with_the_foothold_adjustment_the_mpc_survives_a_push_it_falls_on_without() {
    let (_dir, own) = walking_s01_copy();
    let with = walk_pushed(&own, true);
    assert_eq!(
        with["fell"], false,
        "with the option: fell at {}",
        with["fall_time"]
    );
    assert_eq!(with["completed_cycles"], 3);
    let without = walk_pushed(&own, false);
    assert_eq!(
        without["fell"], true,
        "without the option the MPC no longer falls on the push: the test no longer discriminates"
    );
    let mpc = read_json(&own.join("mpc.json"));
    assert!(mpc["settings"].get("step").is_none(), "off: step recorded");
    // The option needs --mpc, its gain and clamps need --mpc-step.
    let o = gait(
        &["walk", own.to_str().unwrap(), "--cycles", "1", "--mpc-step"],
        &repo(),
    );
    assert_clean_failure(&o, &["--mpc-step", "--mpc"]);
    let o = gait(
        &[
            "walk",
            own.to_str().unwrap(),
            "--cycles",
            "1",
            "--mpc",
            "--mpc-step-gain",
            "0.5",
        ],
        &repo(),
    );
    assert_clean_failure(&o, &["--mpc-step-gain", "--mpc-step"]);
    let o = gait(
        &[
            "robustness",
            own.to_str().unwrap(),
            "--pushes-only",
            "--mpc-step",
        ],
        &repo(),
    );
    assert_clean_failure(&o, &["--mpc-step", "--mpc"]);
    let o = gait(
        &[
            "walk",
            own.to_str().unwrap(),
            "--cycles",
            "1",
            "--mpc",
            "--mpc-step",
            "--mpc-step-gain=-1",
        ],
        &repo(),
    );
    assert_clean_failure(&o, &["mpc-step-gain", "-1"]);
}
