//! The MPC fed back with the plan's gains with every joint's own stiffness and damping floored at zero (the
//! default of `gait walk --mpc` since 2026-12-25; `--mpc-signed-gains` keeps the gains as solved,
//! docs/notes/session-24.md, session-25.md). A guard on s02's periodic plan (`walking` preset): a 20 N·s
//! backward push at left mid-stance that the MPC with the signed gains falls on is survived by the default. No
//! timing is asserted.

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
fn with_the_floored_gains_the_mpc_survives_a_push_it_falls_on_with_the_signed_gains() {
    let tmp = tempfile::tempdir().unwrap();
    let own = tmp.path().join("s02");
    optimize_walking("s02", &own);

    let passive = pushed(&own, &[]);
    assert_eq!(
        passive["fell"], false,
        "the default (floored gains): fell at {}",
        passive["fall_time"]
    );
    assert_eq!(passive["completed_cycles"], 3);
    let mpc = read_json(&own.join("mpc.json"));
    assert_eq!(mpc["settings"]["passive_gains"], true);

    let signed = pushed(&own, &["--mpc-signed-gains"]);
    assert_eq!(
        signed["fell"], true,
        "the signed gains no longer fall on the push: the test no longer discriminates"
    );
    let mpc = read_json(&own.join("mpc.json"));
    assert_eq!(mpc["settings"]["passive_gains"], false);

    // The window's own gains are not the plan's: nothing is floored, and the record says so.
    let o = gait(
        &[
            "walk",
            own.to_str().unwrap(),
            "--cycles",
            "1",
            "--mpc",
            "--mpc-window-gains",
            "--allow-fall",
        ],
        &repo(),
    );
    assert_eq!(o.status.code(), Some(0));
    let mpc = read_json(&own.join("mpc.json"));
    assert_eq!(mpc["settings"]["passive_gains"], false);
    assert_eq!(mpc["settings"]["window_gains"], true);

    // Refused without the MPC, and beside the window's own gains, naming the flag.
    let dir = own.to_str().unwrap();
    assert_clean_failure(
        &gait(&["walk", dir, "--mpc-signed-gains"], &repo()),
        &["--mpc-signed-gains", "needs --mpc"],
    );
    assert_clean_failure(
        &gait(
            &[
                "walk",
                dir,
                "--mpc",
                "--mpc-signed-gains",
                "--mpc-window-gains",
            ],
            &repo(),
        ),
        &["--mpc-signed-gains", "--mpc-window-gains"],
    );
}
