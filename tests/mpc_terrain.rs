//! The MPC told the floor (`gait walk --mpc --mpc-terrain`, docs/notes/terrain.md) on s01's periodic plan
//! (`walking` preset). Without MuJoCo: on a floor step's patch the window's contact references are at the
//! patch's height and elsewhere the plan's (horizontally the same as without the option), the swing and
//! landing costs of the foot that lands on it see it, a tick allocates nothing, and told a flat floor the
//! controller is the one without the option, bit for bit. In MuJoCo: a +1 cm step under the right foot that
//! the MPC without the floor falls on within 3 cycles is walked over with it. No timing is asserted.

mod common;

use common::{
    assert_clean_failure, chained, gait, mpc_walk, repo, walking_s01_copy, walking_s01_once,
};
use gait_optimizer::gait::foot::Side;
use gait_optimizer::ocp::{ActionData, ActionModel};
use gait_validate::mpc::terrain::{EDGE_CLEARANCE_M, OnFloor};
use gait_validate::mpc::{MixedWindow, Mpc, MpcSettings};
use gait_validate::walk::{FloorMap, FloorStep, chain, step_patch};
use gait_validate::{Plan, ValidationConfig};
use gaitopt::cli::mpc::mpc_plan;
use nalgebra::DVector;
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

const STEP_M: f64 = 0.01;

#[test]
fn the_window_sees_a_told_step_where_it_is_and_nothing_else() {
    let out = s01();
    let plan = Plan::load(&out).unwrap();
    let mp = mpc_plan(&out, &plan).unwrap();
    let n = mp.nodes();
    // The patch of a +1 cm step under the right foot where it lands in cycle 2, as `gait walk` makes it.
    let (chained_plan, _) = chain(&plan, 3).unwrap();
    let active = ValidationConfig::default().plan_check.active_force_n;
    let step = FloorStep {
        foot: Side::Right,
        cycle: 2,
        height_m: STEP_M,
    };
    let patch = step_patch(&chained_plan, n, &step, 0.0, active).unwrap();
    let floor = FloorMap {
        base_m: 0.0,
        patches: vec![(patch.x, patch.y, STEP_M)],
    };
    let right: Vec<usize> = ["heel_r", "toe_r", "sole_r"]
        .iter()
        .map(|f| plan.model.frame_id(f).unwrap())
        .collect();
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
            terrain: true,
            ..off.clone()
        };
        let mut a = Mpc::new(&mp, &off, 100).unwrap();
        let mut b = Mpc::new(&mp, &on, 100).unwrap();
        let mut flat = Mpc::new(&mp, &on, 100).unwrap();
        b.tell_floor(&floor);
        let caps = b.capacities();
        let (mut raised, mut kept, mut lifted_swing, mut lifted_landing) = (0, 0, 0, 0);
        let (mut allocs, mut refs_a, mut refs_b) = (0, Vec::new(), Vec::new());
        let mut u = DVector::zeros(plan.traj.tau[0].len());
        let mut d = vec![0.0; u.len()];
        // Ticks from mid-swing of the right foot in cycle 2 to its stance on the patch in cycle 3, off the
        // plan by a little (so that the solves do something).
        let ticks = (2 * n - 45)..(2 * n + 15);
        let first = ticks.start;
        let mut us = [Vec::new(), Vec::new()];
        for k in ticks {
            let mut x = chained(&plan, &mp, k);
            x[2] += 0.002;
            x[7 + 3] += 0.01;
            let t = (k / n) as f64 * mp.period() + mp.times[k % n];
            a.control_at(k, t, true, &x, &mut u, &mut d);
            us[0].push(u.clone());
            flat.control_at(k, t, true, &x, &mut u, &mut d);
            us[1].push(u.clone());
            let before = alloc_count::count();
            b.control_at(k, t, true, &x, &mut u, &mut d);
            if k > first {
                allocs += alloc_count::count() - before;
            }
            let cycle_x = (k / n) as f64 * mp.stride;
            for i in 0..b.horizon_nodes() {
                a.contact_references(i, &mut refs_a);
                b.contact_references(i, &mut refs_b);
                assert_eq!(refs_a.len(), refs_b.len());
                for (&(fa, ra), &(fb, rb)) in refs_a.iter().zip(&refs_b) {
                    assert_eq!(fa, fb);
                    assert_eq!(
                        (ra.x, ra.y),
                        (rb.x, rb.y),
                        "tick {k}, node {i}: moved sideways"
                    );
                    let h = floor.height(ra.x + cycle_x, ra.y);
                    assert_eq!(rb.z, ra.z + h, "tick {k}, node {i}, frame {fa}");
                    if h != 0.0 {
                        assert!(right.contains(&fa), "a left-foot contact on the patch");
                        raised += 1;
                    } else {
                        kept += 1;
                    }
                }
                for (name, frame, lift) in b.floor_lifts(i) {
                    // The step, and for a clearance barrier near its edge 5 mm more (or 5 mm on the floor).
                    let edge = EDGE_CLEARANCE_M;
                    assert!(
                        [0.0, STEP_M, STEP_M + edge, edge].contains(&lift),
                        "{name}: lift {lift}"
                    );
                    if lift != 0.0 {
                        assert!(
                            right.contains(&frame),
                            "{name}: a left-foot item on the patch"
                        );
                        lifted_swing += usize::from(name.starts_with("swing_"));
                        lifted_landing += usize::from(name.starts_with("landing_"));
                    }
                }
            }
        }
        eprintln!(
            "window {window:?}: {raised} contact references on the patch, {kept} elsewhere; lifted swing \
             targets {lifted_swing}, landing costs {lifted_landing}; {allocs} allocations in the ticks"
        );
        assert!(raised > 0 && kept > 0, "raised {raised}, kept {kept}");
        assert!(lifted_swing > 0 && lifted_landing > 0);
        assert_eq!(allocs, 0, "a tick allocated");
        assert_eq!(b.capacities(), caps, "buffers grew");
        // Told no floor, the option changes nothing.
        assert_eq!(
            a.stats().ticks,
            flat.stats().ticks,
            "flat floor: other ticks"
        );
        assert_eq!(us[0], us[1], "flat floor: other controls");
        // Told the step, the solutions differ (the window saw it).
        assert_ne!(a.stats().ticks, b.stats().ticks);
    }
}

/// A whole floor moved up is a vertical translation of the walk: told it, the controller moves its frame by
/// the offset, so from the state moved up with the floor it gives the flat-floor controller's controls (to
/// rounding), and its window sees a step's patch at its height above the moved floor.
#[test]
fn told_a_floor_offset_the_controller_moves_its_frame_with_it() {
    let out = s01();
    let plan = Plan::load(&out).unwrap();
    let mp = mpc_plan(&out, &plan).unwrap();
    let n = mp.nodes();
    let off = MpcSettings::default();
    let on = MpcSettings {
        terrain: true,
        ..off.clone()
    };
    let mut flat = Mpc::new(&mp, &off, 100).unwrap();
    let mut told = Mpc::new(&mp, &on, 100).unwrap();
    let lift = 0.005;
    told.tell_floor(&FloorMap {
        base_m: lift,
        patches: vec![([1.0, 1.2], [-0.1, 0.1], lift + STEP_M)],
    });
    assert_eq!(told.floor_offset(), lift);
    assert_eq!(told.floor().base_m, 0.0);
    assert!((told.floor().patches[0].2 - STEP_M).abs() < 1e-15);
    let mut u = [
        DVector::zeros(plan.traj.tau[0].len()),
        DVector::zeros(plan.traj.tau[0].len()),
    ];
    let mut d = vec![0.0; u[0].len()];
    let mut worst = 0.0f64;
    for k in n..(n + 40) {
        let mut x = chained(&plan, &mp, k);
        x[2] += 0.002;
        x[7 + 3] += 0.01;
        let t = (k / n) as f64 * mp.period() + mp.times[k % n];
        flat.control_at(k, t, true, &x, &mut u[0], &mut d);
        x[2] += lift;
        told.control_at(k, t, true, &x, &mut u[1], &mut d);
        let scale = u[0].amax().max(1.0);
        worst = worst.max((&u[0] - &u[1]).amax() / scale);
    }
    eprintln!("worst control difference over 40 ticks: {worst:.2e} of the largest torque");
    assert!(worst < 1e-6, "{worst}");
    // From the state not moved up with the floor, the told controller is off the flat one.
    let x = chained(&plan, &mp, n + 40);
    let t = mp.period() + mp.times[40];
    flat.control_at(n + 40, t, true, &x, &mut u[0], &mut d);
    told.control_at(n + 40, t, true, &x, &mut u[1], &mut d);
    assert!((&u[0] - &u[1]).amax() > 1e-3 * u[0].amax());
}

/// The cost an [`OnFloor`] node adds on a raised floor, and its gradient, against central differences on the
/// state manifold: at every node of the cycle with a floor item, the whole floor 1 cm up (so every item is
/// raised), at the plan's state moved off it a little.
#[test]
fn the_floor_cost_gradient_matches_finite_differences() {
    let out = s01();
    let plan = Plan::load(&out).unwrap();
    let mp = mpc_plan(&out, &plan).unwrap();
    let floor = FloorMap {
        base_m: STEP_M,
        patches: Vec::new(),
    };
    let state = &mp.state;
    let ndx = state.ndx();
    let (mut checked, mut worst) = (0, 0.0f64);
    for j in (0..mp.nodes()).step_by(7) {
        if mp.floor_items[j].is_empty() {
            continue;
        }
        let dt = mp.times[j + 1] - mp.times[j];
        let on = OnFloor::new(
            mp.models[j].clone(),
            mp.model.clone(),
            mp.floor_items[j].clone(),
            dt,
            0,
        );
        let mut d_on = on.create_data();
        let mut d_off = mp.models[j].create_data();
        assert!(on.set_lifts(&mut d_on, &floor, 0.0, mp.stride));
        let mut x = mp.xs[j].clone();
        x[2] += 0.003;
        x[7 + 4] -= 0.02;
        let u = &mp.us[j];
        let added = |x: &DVector<f64>, d_on: &mut ActionData, d_off: &mut ActionData| {
            on.calc(d_on, x, Some(u));
            mp.models[j].calc(d_off, x, Some(u));
            d_on.cost - d_off.cost
        };
        let _ = added(&x, &mut d_on, &mut d_off);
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
        // No velocity dependence.
        assert!(g.rows(ndx / 2, ndx / 2).amax() <= 1e-9 * scale);
        checked += 1;
    }
    eprintln!("{checked} nodes: worst gradient error {worst:.2e} of the largest entry");
    assert!(checked > 5, "{checked} nodes with floor items");
    assert!(worst < 1e-4, "the floor cost's gradient is off: {worst:e}");
}

/// `gait walk` of s01 for 3 cycles under the MPC with a +1 cm step under the right foot (cycle 2): the
/// `walk_mpc.json`.
fn walk_up(out: &std::path::Path, terrain: bool) -> serde_json::Value {
    let mut extra = vec!["--step-height", "0.01"];
    if terrain {
        extra.push("--mpc-terrain");
    }
    mpc_walk(out, &extra)
}

#[test]
fn told_the_floor_the_mpc_walks_over_a_step_up_it_falls_on_without() {
    let (_dir, own) = walking_s01_copy();
    let with = walk_up(&own, true);
    assert_eq!(
        with["fell"], false,
        "with the floor: fell at {}",
        with["fall_time"]
    );
    assert_eq!(with["completed_cycles"], 3);
    let without = walk_up(&own, false);
    assert_eq!(
        without["fell"], true,
        "without the floor the MPC no longer falls on the step: the test no longer discriminates"
    );
    // The option needs --mpc.
    let o = gait(
        &[
            "walk",
            own.to_str().unwrap(),
            "--cycles",
            "1",
            "--mpc-terrain",
        ],
        &repo(),
    );
    assert_clean_failure(&o, &["--mpc-terrain", "--mpc"]);
}
