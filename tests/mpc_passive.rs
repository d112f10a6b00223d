//! The MPC fed back with the plan's gains with every joint's own stiffness and damping floored at zero
//! (`gait walk --mpc --mpc-passive-gains`, docs/notes/session-24.md). A guard on s02's periodic plan (`walking`
//! preset): a 20 N·s backward push at left mid-stance that the default MPC falls on is survived with the
//! floored gains. No timing is asserted.

mod common;

use common::{assert_clean_failure, gait, mpc_walk, optimize_walking, read_json, repo};

/// s02 walked 3 cycles under the MPC, pushed 20 N·s backward at left mid-stance of cycle 1.
fn pushed(own: &std::path::Path, extra: &[&str]) -> serde_json::Value {
    let mut args = vec![
        "--push-ns",
        "20",
        "--push-dir-deg",
        "180",
        "--push-phase",
        "mid_stance_l",
        "--push-cycle",
        "1",
    ];
    args.extend_from_slice(extra);
    mpc_walk(own, &args)
}

#[test]
fn with_passive_gains_the_mpc_survives_a_push_it_falls_on_with_the_plans_gains() {
    let tmp = tempfile::tempdir().unwrap();
    let own = tmp.path().join("s02");
    optimize_walking("s02", &own);

    let passive = pushed(&own, &["--mpc-passive-gains"]);
    assert_eq!(
        passive["fell"], false,
        "passive gains: fell at {}",
        passive["fall_time"]
    );
    assert_eq!(passive["completed_cycles"], 3);
    let mpc = read_json(&own.join("mpc.json"));
    assert_eq!(mpc["settings"]["passive_gains"], true);

    let plain = pushed(&own, &[]);
    assert_eq!(
        plain["fell"], true,
        "the plan's gains no longer fall on the push: the test no longer discriminates"
    );
    let mpc = read_json(&own.join("mpc.json"));
    assert!(mpc["settings"].get("passive_gains").is_none());

    // Refused without the MPC, and beside the window's own gains, naming the flag.
    let dir = own.to_str().unwrap();
    assert_clean_failure(
        &gait(&["walk", dir, "--mpc-passive-gains"], &repo()),
        &["--mpc-passive-gains", "needs --mpc"],
    );
    assert_clean_failure(
        &gait(
            &[
                "walk",
                dir,
                "--mpc",
                "--mpc-passive-gains",
                "--mpc-window-gains",
            ],
            &repo(),
        ),
        &["mpc-passive-gains", "mpc-window-gains"],
    );
}
