//! The receding-horizon controller (`gait walk --mpc`) on s01's periodic plan (today's `walking` preset), without
//! MuJoCo: started on the plan it reproduces the plan (every window's nodes are tilted by their cost gradient
//! at the plan and its terminal cost-to-go has zero gradient, so the plan is a stationary point of every
//! window with zero costates), between ticks it feeds back with the plan's periodic gains, a tick allocates
//! nothing, and the same inputs give the same bits.

mod common;

use common::{chained, optimize_s01};
use gait_validate::Plan;
use gait_validate::mpc::{Feedback, Mpc, MpcPlan, MpcSettings};
use gaitopt::cli::mpc::mpc_plan;
use nalgebra::DVector;

/// Counts the heap allocations of the calling thread.
#[path = "../optimizer/tests/common/alloc_count.rs"]
mod alloc_count;

#[global_allocator]
static ALLOC: alloc_count::Counting = alloc_count::Counting;

/// The plan's state at its node `k` (the cycle's frame).
fn state(plan: &Plan, k: usize) -> DVector<f64> {
    let (q, v) = (&plan.traj.q[k], &plan.traj.v[k]);
    let mut x = DVector::zeros(q.len() + v.len());
    x.rows_mut(0, q.len()).copy_from(q);
    x.rows_mut(q.len(), v.len()).copy_from(v);
    x
}

/// Ticks `ticks` of an MPC with settings `s` fed the chained plan's states: the worst control error, relative
/// to `tau_scale`, of the windows that end inside the first cycle and of those that reach its end or beyond
/// (applied control and the whole window's controls against the chained plan's), and the allocations of
/// the ticks after the first.
fn on_the_plan(
    plan: &Plan,
    mp: &MpcPlan,
    s: &MpcSettings,
    ticks: std::ops::Range<usize>,
    tau_scale: f64,
) -> ([f64; 2], usize, Vec<usize>) {
    let n = mp.nodes();
    let mut mpc = Mpc::new(mp, s, 4 * n).unwrap();
    let h = mpc.horizon_nodes();
    let caps = mpc.capacities();
    let tau = &plan.traj.tau;
    let mut worst = [0.0f64; 2];
    let (mut allocs, mut per_tick) = (0, Vec::with_capacity(4 * n));
    let mut u = DVector::zeros(tau[0].len());
    let mut damping = vec![0.0; u.len()];
    let ticks_start = ticks.start;
    for k in ticks {
        let x = chained(plan, mp, k);
        let t = (k / n) as f64 * mp.period() + mp.times[k % n];
        let before = alloc_count::count();
        mpc.control_at(k, t, true, &x, &mut u, &mut damping);
        // The first tick sizes the window's buffers; every later one allocates nothing (the pool's nodes are
        // evaluated once when the controller is made, so no node's data fill a buffer on first use in a tick).
        if k > ticks_start {
            allocs += alloc_count::count() - before;
            per_tick.push(alloc_count::count() - before);
        }
        let w = &mut worst[usize::from(k + h >= n)];
        *w = w.max((&u - &tau[k % n]).amax() / tau_scale);
        let (_, us, start) = mpc.solution();
        assert_eq!(start, k % n);
        for (i, ui) in us.iter().enumerate() {
            *w = w.max((ui - &tau[(k + i) % n]).amax() / tau_scale);
        }
    }
    assert_eq!(mpc.capacities(), caps, "buffers grew");
    (worst, allocs, per_tick)
}

#[test]
fn mpc_on_the_plan_reproduces_it_allocates_nothing_per_tick_and_is_deterministic() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("s01");
    optimize_s01(&out, "walking");
    let plan = Plan::load(&out).unwrap();
    let mp = mpc_plan(&out, &plan).unwrap();
    let n = mp.nodes();
    let s = MpcSettings::default();
    let h = Mpc::new(&mp, &s, 1).unwrap().horizon_nodes();
    assert!(h >= 40 && h + 40 < n, "H = {h} of {n} nodes");
    let tau_scale = plan.traj.tau.iter().map(|u| u.amax()).fold(0.0, f64::max);
    // Every tick of the first cycle and a few of the second: windows inside the cycle, windows across its end.
    let (worst, allocs, per_tick) = on_the_plan(&plan, &mp, &s, 3..n + 12, tau_scale);
    // Inside the cycle the plan is a stationary point of every window; it is converged to its stopping
    // criterion, not exactly: one more iteration of the full problem would move its controls by up to
    // `newton_step`, and so may a window's.
    let tol = 3.0 * mp.newton_step / tau_scale + 1e-9;
    // Across the cycle's end the chained plan is not a trajectory: the cycle ends `gap` away from the next
    // one's start (the soft periodicity penalty's residual), so no window reproduces it there; its controls
    // may move by what the plan's own periodic gains would do about that gap, `K_0 · gap` (×3 as above).
    let space = mp.state.clone();
    let next = chained(&plan, &mp, n);
    let mut gap = DVector::zeros(space.ndx());
    space.diff(&next, &state(&plan, n), &mut gap);
    let gains_response = (&plan.gains.k[0] * &gap).amax();
    let tol_boundary = 3.0 * gains_response / tau_scale;
    eprintln!(
        "MPC on the plan: worst control error {:.2e} of the largest torque {tau_scale:.1} N·m in windows inside \
         the cycle (tolerance {tol:.2e}: 3x the full problem's next Newton step {:.2e} N·m), {:.2e} in windows \
         reaching its end (tolerance {tol_boundary:.2e}: 3x |K_0 gap| {gains_response:.2e} N·m, gap {:.2e}); \
         {allocs} allocations in {} ticks",
        worst[0],
        mp.newton_step,
        worst[1],
        gap.amax(),
        per_tick.len()
    );
    assert!(
        worst[0] < tol,
        "the MPC leaves the plan inside the cycle: {:.2e} > {tol:.2e}",
        worst[0]
    );
    assert!(
        worst[1] < tol_boundary,
        "the MPC leaves the plan at the cycle's end: {:.2e} > {tol_boundary:.2e}",
        worst[1]
    );
    assert_eq!(allocs, 0, "allocations per tick: {per_tick:?}");

    // Off the plan (a deterministic offset of the state), across the cycle's end: two controllers, same bits.
    // And the same bits when every node is re-evaluated at each tick (the shifted nodes' data are reused by
    // default), through landings and the change of cycle frame.
    let run = |recalc_all: bool| {
        let st = MpcSettings {
            recalc_all,
            ..s.clone()
        };
        let mut m = Mpc::new(&mp, &st, 100).unwrap();
        let mut us = Vec::new();
        for k in (n - 20)..(n + 10) {
            let mut x = state(&plan, k % n);
            x[0] += (k / n) as f64 * mp.stride;
            x[2] += 0.003;
            x[7 + 3] += 0.02;
            let mut u = DVector::zeros(plan.traj.tau[0].len());
            let mut d = vec![0.0; u.len()];
            let t = (k / n) as f64 * mp.period() + mp.times[k % n];
            m.control_at(k, t, true, &x, &mut u, &mut d);
            us.push(u);
        }
        (m.stats().ticks.clone(), us)
    };
    let (a, b, c) = (run(false), run(false), run(true));
    assert_eq!(a.0.len(), 30);
    assert!(a.0.iter().all(|t| t.ok && t.cost.is_finite()), "{:?}", a.0);
    assert_eq!(a, b, "two runs differ");
    assert_eq!(a, c, "reusing the shifted nodes' data changes the result");

    // Between ticks the applied law is `u_i − K*_i (x ⊖ x_i)`: the window's solution `(x_i, u_i)` with the plan's
    // periodic gains `K*` (gains.bin's to 1e-9; recomputed on the rebuilt problem, so not bit for bit), not the window's own Riccati gains, which the stiff barriers
    // make swing off the plan (docs/notes/mpcbody.md); by default with every joint's own stiffness and damping floored
    // at zero (docs/notes/session-25.md). Checked off the plan, where the laws differ.
    let k = 30;
    let mut x = state(&plan, k);
    x[2] += 0.004;
    x[7 + 2] += 0.03;
    let mut x2 = x.clone();
    x2[1] += 0.002;
    x2[7 + 5] -= 0.01;
    x2[mp.state.nx() - 10] += 0.3;
    // Every joint a little off, so that each own term the floor changes acts on the control.
    let (nq, nvx) = (mp.state.nx() - mp.state.ndx() / 2, mp.state.ndx() / 2);
    for j in 0..nvx - 6 {
        x2[7 + j] += 1e-3 * (1 + j % 3) as f64;
        x2[nq + 6 + j] -= 1e-2 * (1 + j % 2) as f64;
    }
    let kmax = plan.gains.k[k].amax();
    let dk = (&mp.gains[k] - &plan.gains.k[k]).amax();
    assert!(
        dk <= 1e-9 * kmax,
        "MpcPlan's periodic gains are not gains.bin's: {dk:e}"
    );
    let mut floored = mp.gains[k].clone();
    gait_optimizer::gait::trajectory::make_passive(&mut floored);
    assert!(
        (&floored - &mp.gains[k]).amax() > 0.0,
        "node {k}: no own term below zero, the floor is not exercised"
    );
    let mut applied = Vec::new();
    // The three laws: the plan's gains floored (the default), as solved, and the window's own.
    assert_eq!(MpcSettings::default().feedback, Feedback::PlanFloored);
    for feedback in [
        Feedback::PlanFloored,
        Feedback::PlanSigned,
        Feedback::Window,
    ] {
        let st = MpcSettings {
            feedback,
            ..MpcSettings::default()
        };
        let mut m = Mpc::new(&mp, &st, 10).unwrap();
        let mut u = DVector::zeros(plan.traj.tau[0].len());
        let mut d = vec![0.0; u.len()];
        let t = plan.traj.time[k];
        m.control_at(k, t, true, &x, &mut u, &mut d);
        // The same time, not a node start: no new tick, the reference is the solution's first state.
        m.control_at(k, t, false, &x2, &mut u, &mut d);
        let (xs, us, _) = m.solution();
        let mut dx = DVector::zeros(mp.state.ndx());
        mp.state.diff(&xs[0], &x2, &mut dx);
        let gains = match feedback {
            Feedback::Window => m.solution_gains()[0].clone(),
            Feedback::PlanFloored => floored.clone(),
            Feedback::PlanSigned => mp.gains[k].clone(),
        };
        let expected = &us[0] - &gains * &dx;
        let e = (&u - &expected).amax();
        assert!(
            e < 1e-9 * expected.amax(),
            "{feedback:?}: the applied control is not u_0 - K dx \
             ({e:e} N·m off)"
        );
        for (j, dj) in d.iter().enumerate() {
            assert_eq!(
                *dj,
                gains[(j, nvx + 6 + j)].max(0.0),
                "damping of joint {j}"
            );
        }
        applied.push(u);
    }
    for (a, b, what) in [(0, 1, "floored and signed"), (1, 2, "plan's and window's")] {
        let diff = (&applied[a] - &applied[b]).amax();
        eprintln!("off the plan: the {what} gains apply controls {diff:.3e} N·m apart");
        assert!(diff > 1e-6, "the {what} gains gave the same control");
    }

    // Off-target landing: the body moved 2 cm forward and 1 cm left at tick k. Every stance of the window
    // that has begun by k is moved by that landing error (x, y; the plan's height), every later one
    // stays at the plan's placement; with `plan_contacts`, all at the plan's.
    let mut x = state(&plan, k);
    x[0] += 0.02;
    x[1] += 0.01;
    for plan_contacts in [false, true] {
        let st = MpcSettings {
            plan_contacts,
            ..MpcSettings::default()
        };
        let mut m = Mpc::new(&mp, &st, 10).unwrap();
        let mut u = DVector::zeros(plan.traj.tau[0].len());
        let mut d = vec![0.0; u.len()];
        m.control_at(k, plan.traj.time[k], true, &x, &mut u, &mut d);
        let (mut held, mut later) = (0, 0);
        let mut refs = Vec::new();
        for i in 0..m.horizon_nodes() {
            m.contact_references(i, &mut refs);
            let planned = m.planned_contacts(i);
            assert_eq!(refs.len(), planned.len());
            for (&(f, r), &(pf, p, back)) in refs.iter().zip(&planned) {
                assert_eq!(f, pf);
                let begun = back.is_none_or(|b| i as i64 - b <= 0);
                if begun && !plan_contacts {
                    // Moved by the landing error (measured minus the plan's frame position).
                    let e = (r.x - p.x - 0.02).abs().max((r.y - p.y - 0.01).abs());
                    assert!(
                        e < 1e-9,
                        "node {i}, frame {f}: not moved by the landing error ({e:e})"
                    );
                    assert_eq!(r.z, p.z, "node {i}, frame {f}: the height moved");
                    held += 1;
                } else {
                    assert_eq!(r, p, "node {i}, frame {f}: not the plan's placement");
                    later += usize::from(!begun);
                }
            }
        }
        eprintln!(
            "plan_contacts {plan_contacts}: {held} references held at the landing, {later} later"
        );
        if !plan_contacts {
            assert!(
                held > 0 && later > 0,
                "{held} held, {later} later: the window has both"
            );
        }
    }

    // A malformed problem.json is refused as bad input (exit 2), naming the file and the field.
    let good: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("problem.json")).unwrap()).unwrap();
    let bad_dir = tmp.path().join("bad");
    std::fs::create_dir_all(&bad_dir).unwrap();
    for (field, edit) in [
        (
            "subject",
            &(|v: &mut serde_json::Value| v["subject"] = 7.into()) as &dyn Fn(&mut _),
        ),
        ("nodes[3].dt", &|v: &mut serde_json::Value| {
            v["nodes"][3]["dt"] = "a".into()
        }),
        ("config", &|v: &mut serde_json::Value| {
            v.as_object_mut().unwrap().remove("config");
        }),
    ] {
        let mut v = good.clone();
        edit(&mut v);
        std::fs::write(bad_dir.join("problem.json"), v.to_string()).unwrap();
        let e = match mpc_plan(&bad_dir, &plan) {
            Ok(_) => panic!("a problem.json with a bad {field} was accepted"),
            Err(e) => e,
        };
        let msg = format!("{e:#}");
        assert!(
            msg.contains("problem.json") && msg.contains(field),
            "{field}: the error does not name the file and the field: {msg}"
        );
        assert_eq!(
            gaitopt::cli::exit::code_of(&e),
            gaitopt::cli::exit::Code::BadInput,
            "{msg}"
        );
    }
}
