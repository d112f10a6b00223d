//! The MPC's mixed window (`gait walk --mpc [--mpc-coarse C] [--mpc-fine S]`, the default) on s01's periodic
//! plan: started on the plan it reproduces the plan's controls at its head (the coarse nodes carry the drift that makes the plan
//! their trajectory and are tilted by their own cost gradient, so the plan stays a stationary point of the
//! window), a tick allocates nothing, serial and two threads give the same bits, and a short walk in MuJoCo
//! does not fall. Bad flags are refused with exit 2.

mod common;

use common::{assert_clean_failure, chained, gait, optimize_s01, read_json, repo, stderr, stdout};
use gait_validate::Plan;
use gait_validate::mpc::{MixedWindow, Mpc, MpcPlan, MpcSettings};
use gaitopt::cli::mpc::mpc_plan;
use nalgebra::DVector;

/// Counts the heap allocations of the calling thread.
#[path = "../optimizer/tests/common/alloc_count.rs"]
mod alloc_count;

#[global_allocator]
static ALLOC: alloc_count::Counting = alloc_count::Counting;

fn mixed(coarse: usize, plain: bool) -> MpcSettings {
    MpcSettings {
        mixed: Some(MixedWindow {
            fine_s: 0.06,
            coarse,
            plain,
        }),
        ..MpcSettings::default()
    }
}

/// Ticks an MPC with settings `s` fed the chained plan's states (plus `offset` on the base's x velocity) at
/// chained nodes `ticks`: the worst error of the applied controls and of the window's first four controls
/// against the plan's (N·m), the allocations of the ticks after the first, the largest warm-start gap after
/// the first tick, and every tick's solution (controls, bits).
fn run(
    plan: &Plan,
    mp: &MpcPlan,
    s: &MpcSettings,
    ticks: std::ops::Range<usize>,
    offset: f64,
) -> (f64, usize, f64, Vec<Vec<f64>>) {
    let n = mp.nodes();
    let mut mpc = Mpc::new(mp, s, 4 * n).unwrap();
    let caps = mpc.capacities();
    let tau = &plan.traj.tau;
    let (mut worst, mut allocs, mut sols) = (0.0f64, 0, Vec::new());
    let mut u = DVector::zeros(tau[0].len());
    let mut damping = vec![0.0; u.len()];
    let first = ticks.start;
    let mut x = chained(plan, mp, first);
    for k in ticks {
        x.copy_from(&chained(plan, mp, k));
        let nq = x.len() - mp.state.ndx() / 2;
        x[nq] += offset;
        let t = (k / n) as f64 * mp.period() + mp.times[k % n];
        let before = alloc_count::count();
        mpc.control_at(k, t, true, &x, &mut u, &mut damping);
        if k > first {
            allocs += alloc_count::count() - before;
        }
        worst = worst.max((&u - &tau[k % n]).amax());
        let (_, us, start) = mpc.solution();
        assert_eq!(start, k % n);
        for (i, ui) in us.iter().take(4).enumerate() {
            worst = worst.max((ui - &tau[(k + i) % n]).amax());
        }
        sols.push(us.iter().flat_map(|ui| ui.iter().copied()).collect());
    }
    assert_eq!(mpc.capacities(), caps, "buffers grew");
    let gap = mpc.stats().ticks[1..]
        .iter()
        .map(|r| r.gaps_start)
        .fold(0.0, f64::max);
    (worst, allocs, gap, sols)
}

#[test]
fn mixed_window_on_the_plan_reproduces_it_allocates_nothing_and_is_deterministic() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("s01");
    optimize_s01(&out, "walking");
    let plan = Plan::load(&out).unwrap();
    let mp = mpc_plan(&out, &plan).unwrap();
    let n = mp.nodes();
    let fine = Mpc::new(&mp, &MpcSettings::default(), 1)
        .unwrap()
        .horizon_nodes();
    let tau_scale = plan.traj.tau.iter().map(|u| u.amax()).fold(0.0, f64::max);
    // The full problem's next Newton step bounds how far any window may move the plan's controls (×3, as
    // tests/mpc_controller.rs does for the window of the plan's nodes).
    let tol = 3.0 * mp.newton_step + 1e-9 * tau_scale;
    for c in [2, 3] {
        let s = mixed(c, false);
        let h = Mpc::new(&mp, &s, 1).unwrap().horizon_nodes();
        assert!(
            h < fine && h >= 6 + (fine - 6) / c,
            "c = {c}: {h} nodes for a window of {fine} plan nodes"
        );
        // Windows inside the first cycle (they end before its end: the chained plan is no trajectory there).
        let last = n - (6 + c - 1 + c * (h - 6)) - 1;
        let (worst, allocs, gap, _) = run(&plan, &mp, &s, 3..last, 0.0);
        eprintln!(
            "c = {c}, {h} nodes: worst control error {worst:.2e} N·m on the plan (tolerance {tol:.2e}), warm-start \
             gaps up to {gap:.2e}, {allocs} allocations in {} ticks",
            last - 4
        );
        assert!(
            worst < tol,
            "c = {c}: the mixed window leaves the plan: {worst:.2e} N·m"
        );
        assert_eq!(allocs, 0, "c = {c}: allocations in ticks");
    }
    // Without the drift the plan is not a trajectory of the coarse nodes: the window moves off it (the test
    // can tell the two apart).
    let (worst_plain, ..) = run(&plan, &mp, &mixed(2, true), 3..40, 0.0);
    eprintln!("plain coarse nodes (no drift): worst control error {worst_plain:.2e} N·m");
    assert!(
        worst_plain > tol,
        "without drift the window still reproduces the plan ({worst_plain:.2e})"
    );
    // Off the plan, across the cycle's end (the change of cycle frame): serial and two threads, same bits.
    let s1 = mixed(2, false);
    let s2 = MpcSettings {
        threads: 2,
        ..s1.clone()
    };
    let range = n - 30..n + 20;
    let (_, _, _, a) = run(&plan, &mp, &s1, range.clone(), 0.05);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap();
    let (_, _, _, b) = pool.install(|| run(&plan, &mp, &s2, range.clone(), 0.05));
    assert!(a == b, "serial and two threads differ");
    let (_, _, _, c) = run(&plan, &mp, &s1, range, 0.05);
    assert!(a == c, "two serial runs differ");
}

#[test]
fn s01_walks_two_cycles_under_the_default_mixed_window_and_bad_flags_are_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("s01");
    optimize_s01(&out, "walking");
    let dir = out.to_str().unwrap();
    for (args, needles) in [
        (
            vec!["--mpc-coarse", "1", "--mpc-fine", "0.06"],
            vec!["--mpc-fine", "--mpc-coarse"],
        ),
        (
            vec!["--mpc-coarse", "1", "--mpc-coarse-plain"],
            vec!["--mpc-coarse-plain", "--mpc-coarse"],
        ),
        (vec!["--mpc-coarse", "11"], vec!["mpc-coarse", "11"]),
        (
            vec!["--mpc-coarse", "2", "--mpc-fine", "0.02"],
            vec!["mpc-fine", "0.02"],
        ),
        (
            vec!["--mpc-coarse", "2", "--mpc-fine", "0.6"],
            vec!["mpc-fine", "0.6"],
        ),
    ] {
        let mut a = vec!["walk", dir, "--cycles", "1", "--mpc"];
        a.extend_from_slice(&args);
        let o = gait(&a, &repo());
        assert_clean_failure(&o, &needles);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
    }
    // The default window is the mixed one (two plan nodes per coarse node, a 0.2 s head).
    let o = gait(&["walk", dir, "--cycles", "2", "--mpc"], &repo());
    assert_eq!(
        o.status.code(),
        Some(0),
        "gait walk --mpc:\n{}\n{}",
        stdout(&o),
        stderr(&o)
    );
    let w = read_json(&out.join("walk_mpc.json"));
    assert_eq!(w["fell"], false, "fell at {}", w["fall_time"]);
    assert_eq!(w["completed_cycles"], 2);
    let m = read_json(&out.join("mpc.json"));
    assert_eq!(m["settings"]["mixed"]["coarse"], 2);
    assert_eq!(m["settings"]["mixed"]["fine_s"], 0.2);
    assert_eq!(m["failed_ticks"], 0);
    let mixed_nodes = m["horizon_nodes"].as_u64().unwrap();
    // `--mpc-coarse 1`: every node of the window the plan's, more nodes over the same horizon.
    let o = gait(
        &["walk", dir, "--cycles", "1", "--mpc", "--mpc-coarse", "1"],
        &repo(),
    );
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let m = read_json(&out.join("mpc.json"));
    assert!(m["settings"].get("mixed").is_none(), "{}", m["settings"]);
    let plan_nodes = m["horizon_nodes"].as_u64().unwrap();
    assert!(
        mixed_nodes < 40 && plan_nodes > mixed_nodes + 10,
        "mixed {mixed_nodes}, plan's nodes {plan_nodes}"
    );
}
