//! The CI guard of the MuJoCo validation (issue 6): optimizes the default subject, replays it in MuJoCo and
//! fails if any guarded figure got worse than the values committed in `tests/data/mujoco_guard.json` by more
//! than its tolerance. Update that file only on purpose, with a commit message saying why.
//!
//! The closed-loop replay on MuJoCo's soft floor must complete the cycle (no fall) with its CoM and swing-foot
//! drift within the committed limits (below the 1 cm and 2 cm), and so must the rigid-contact replay.

mod common;

use common::{gait, repo, stderr};
use serde_json::Value;

fn read_json(p: &std::path::Path) -> Value {
    serde_json::from_str(
        &std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display())),
    )
    .unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

fn num(v: &Value, path: &[&str]) -> f64 {
    let mut x = v;
    for k in path {
        x = &x[*k];
    }
    x.as_f64()
        .unwrap_or_else(|| panic!("{path:?} is not a number: {x}"))
}

#[test]
fn default_subject_optimizes_and_its_replay_does_not_get_worse() {
    let guard = read_json(&repo().join("tests/data/mujoco_guard.json"));
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("s01");
    let o = gait(
        &[
            "optimize",
            "--subject",
            "models/subjects/s01.toml",
            "--preset",
            "physical",
            "--out",
            out.to_str().unwrap(),
            "-q",
        ],
        &repo(),
    );
    assert!(
        o.status.success(),
        "the default subject must converge: {}",
        stderr(&o)
    );
    let s = read_json(&out.join("summary.json"));
    assert_eq!(s["status"], "converged");
    assert!(num(&s, &["ffeas"]) < 1e-8, "gaps {}", s["ffeas"]);
    assert!(num(&s, &["stop"]) < 1e-9);
    let g = &s["gait"];
    for side in ["left", "right"] {
        let c = num(g, &["min_toe_clearance", side]);
        assert!(c >= 0.01, "{side} toe clearance {c} m < 1 cm");
    }
    assert!(num(g, &["max_torque_per_kg"]) <= 4.0 + 1e-9);
    let iters = num(&s, &["iterations"]);
    let max_iters = num(&guard, &["optimize", "iterations_max"]);
    assert!(iters <= max_iters, "{iters} iterations > {max_iters}");
    let o = gait(&["validate", out.to_str().unwrap()], &repo());
    assert!(o.status.success(), "{}", stderr(&o));
    let f = read_json(&out.join("feasibility.json"));
    let pc = &f["plan_check"];
    let worse = |name: &str, got: f64, limit: f64| {
        assert!(
            got <= limit,
            "{name} = {got} got worse than the committed limit {limit}"
        );
    };
    worse(
        "plan_check.max_height_error_mm",
        num(pc, &["max_height_error_mm"]),
        num(&guard, &["plan_check", "max_height_error_mm"]),
    );
    worse(
        "plan_check.max_tilt_deg",
        num(pc, &["max_tilt_deg"]),
        num(&guard, &["plan_check", "max_tilt_deg"]),
    );
    // The physical preset's forces push and stay inside the cone (the plan check's μ is at most MuJoCo's).
    let min_fz = num(pc, &["min_fz_n"]);
    assert!(
        min_fz >= 0.0,
        "a planned contact pulls on the floor: min f_z {min_fz} N"
    );
    let ratio = num(pc, &["max_friction_ratio"]);
    let mu = num(pc, &["mu"]);
    assert!(
        ratio <= mu,
        "planned force outside the μ = {mu} cone: |f_t|/f_z {ratio}"
    );
    let cl = &f["modes"]["closed_loop"];
    let fell = cl["fell"].as_bool().unwrap();
    let must_not_fall = guard["closed_loop"]["must_not_fall"].as_bool().unwrap();
    if must_not_fall {
        assert!(!fell, "the closed-loop replay fell at {}", cl["fall_time"]);
        worse(
            "closed_loop.com_rms_cm",
            num(cl, &["com_rms_cm"]),
            num(&guard, &["closed_loop", "com_rms_cm"]),
        );
        worse(
            "closed_loop.swing_foot_rms_cm",
            num(cl, &["swing_foot_rms_cm"]),
            num(&guard, &["closed_loop", "swing_foot_rms_cm"]),
        );
        // Each swinging foot lands where the plan puts it (heel and toe at the node its contact starts); both
        // landings of the cycle must be reached.
        let landings = cl["landings"].as_array().unwrap();
        assert_eq!(landings.len(), 2, "landings reached: {landings:?}");
        worse(
            "closed_loop.landing_max_cm",
            num(cl, &["landing_max_cm"]),
            num(&guard, &["closed_loop", "landing_max_cm"]),
        );
        // The stance foot must not slide on the soft floor (the feasibility verdict's own limit is 2 cm).
        worse(
            "closed_loop.stance_slip_cm",
            num(cl, &["stance_slip_cm"]),
            num(&guard, &["closed_loop", "stance_slip_cm"]),
        );
    }
    // In the optimizer's own contact model (the plan's contacts held rigidly in MuJoCo) the gains track the
    // whole cycle: a regression here is in the plan, the gains or the replay, not in the soft floor.
    let rc = &f["modes"]["closed_loop_rigid_contacts"];
    if guard["closed_loop_rigid_contacts"]["must_not_fall"]
        .as_bool()
        .unwrap()
    {
        assert!(
            !rc["fell"].as_bool().unwrap(),
            "the rigid-contact closed loop fell at {}",
            rc["fall_time"]
        );
        worse(
            "closed_loop_rigid_contacts.com_rms_cm",
            num(rc, &["com_rms_cm"]),
            num(&guard, &["closed_loop_rigid_contacts", "com_rms_cm"]),
        );
    }
    let within = num(cl, &["time_within_5cm"]);
    let min_within = num(&guard, &["closed_loop", "time_within_5cm_min"]);
    assert!(
        within >= min_within,
        "closed loop within 5 cm for {within} s < {min_within} s"
    );
}
