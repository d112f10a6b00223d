//! The project's MuJoCo guard, through the product's own mechanism: a fresh s01 physical run (`gait optimize`,
//! `gait validate`) is compared by `gait check` with the committed baseline
//! `tests/data/s01_physical.baseline.json` under the hard limits of `tests/data/s01_physical.limits.toml`
//! (about 1.3x the measured values). Update the baseline only on purpose (`gait baseline`, README "Guarding a
//! gait in CI"), with a commit message saying why.
//!
//! The checks that no data file can switch off are asserted here as well: the solve converges, the verdict is
//! feasible and the closed loop on MuJoCo's soft floor completes the cycle with both landings reached.

mod common;

use common::{gait, read_json, repo, stderr, stdout};

#[test]
fn default_subject_replays_feasibly_and_passes_gait_check_against_the_committed_baseline() {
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
    let o = gait(&["validate", out.to_str().unwrap()], &repo());
    assert_eq!(
        o.status.code(),
        Some(0),
        "gait validate must exit 0 on a feasible plan: {}",
        stderr(&o)
    );
    let s = read_json(&out.join("summary.json"));
    assert_eq!(s["status"], "converged");
    let f = read_json(&out.join("feasibility.json"));
    assert_eq!(
        f["verdict"], "feasible",
        "verdict reasons: {}",
        f["verdict_reasons"]
    );
    let cl = &f["modes"]["closed_loop"];
    assert_eq!(
        cl["fell"], false,
        "the closed loop fell at {}",
        cl["fall_time"]
    );
    assert_eq!(cl["landings"].as_array().map(Vec::len), Some(2));
    assert_eq!(f["modes"]["closed_loop_rigid_contacts"]["fell"], false);
    let o = gait(
        &[
            "check",
            "tests/data/s01_physical.baseline.json",
            out.to_str().unwrap(),
            "--limits",
            "tests/data/s01_physical.limits.toml",
        ],
        &repo(),
    );
    assert_eq!(
        o.status.code(),
        Some(0),
        "gait check against the committed baseline:\n{}\n{}",
        stdout(&o),
        stderr(&o)
    );
    let c = read_json(&out.join("check.json"));
    assert_eq!(c["passed"], true);
    // The guard covers what it says: these metrics are judged (not merely shown), under the committed ceilings.
    let rows = c["metrics"].as_array().unwrap();
    let row = |name: &str| {
        rows.iter()
            .find(|r| r["metric"] == name)
            .unwrap_or_else(|| panic!("{name} is not in check.json"))
    };
    for name in [
        "plan.status",
        "replay.verdict",
        "plan.check.max_height_error_mm",
        "plan.check.max_tilt_deg",
        "replay.closed_loop.fall_time_s",
        "replay.closed_loop.com_rms_cm",
        "replay.closed_loop.swing_foot_rms_cm",
        "replay.closed_loop.landing_max_cm",
        "replay.closed_loop.stance_slip_cm",
        "replay.closed_loop.landings",
        "replay.closed_loop_rigid_contacts.com_rms_cm",
    ] {
        assert_eq!(row(name)["verdict"], "pass", "{name}: {}", row(name));
    }
    assert_eq!(row("replay.closed_loop.com_rms_cm")["limit"], "≤ 0.255012");
    assert_eq!(
        row("replay.closed_loop.stance_slip_cm")["limit"],
        "≤ 0.81235"
    );
}
