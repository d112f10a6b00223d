//! The MPC's warm start started at the measured state (`gait walk --mpc --mpc-measured-start`,
//! docs/notes/session-21.md): by default each tick's warm start keeps the shifted solution's first state and the
//! measured error is node 0's gap; after a strong push the one iteration from there stalls. A guard on s01's
//! periodic plan (`walking` preset): a 35 N·s backward push at left mid-stance that the MPC falls on is
//! survived with the measured start. Both walks keep the plan's gains as solved (`--mpc-signed-gains`, the
//! default until 2026-12-25, with which the option was chosen): with the floored gains of today's default the
//! measured start survives fewer of the 72 target pushes (61 against 69) and no push was found that it alone
//! saves (docs/notes/session-25.md). No timing is asserted.

mod common;

use common::{assert_clean_failure, gait, mpc_walk, read_json, repo, walking_s01_copy};
use std::path::Path;

/// `gait walk` of the copy `own` of s01's plan, 3 cycles under the MPC with the push in cycle 0 and the
/// further flags `extra`; its `walk_mpc.json` and `mpc.json`.
fn walk_pushed(own: &Path, extra: &[&str]) -> (serde_json::Value, serde_json::Value) {
    let mut args = vec![
        "--mpc-signed-gains",
        "--push-ns",
        "35",
        "--push-dir-deg",
        "180",
        "--push-phase",
        "mid_stance_l",
    ];
    args.extend_from_slice(extra);
    (mpc_walk(own, &args), read_json(&own.join("mpc.json")))
}

#[test]
fn started_at_the_measured_state_the_mpc_survives_a_push_it_falls_on_otherwise() {
    let (_dir, own) = walking_s01_copy();
    let (measured, mpc) = walk_pushed(&own, &["--mpc-measured-start"]);
    assert_eq!(
        measured["fell"], false,
        "measured start: fell at {}",
        measured["fall_time"]
    );
    assert_eq!(measured["completed_cycles"], 3);
    assert_eq!(
        mpc["settings"]["measured_start"], true,
        "{}",
        mpc["settings"]
    );
    let (default, mpc) = walk_pushed(&own, &[]);
    assert_eq!(
        default["fell"], true,
        "without the option the MPC no longer falls on the push: the test no longer discriminates"
    );
    assert!(
        mpc["settings"].get("measured_start").is_none(),
        "{}",
        mpc["settings"]
    );
    // The option needs --mpc.
    let o = gait(
        &[
            "walk",
            own.to_str().unwrap(),
            "--cycles",
            "1",
            "--mpc-measured-start",
        ],
        &repo(),
    );
    assert_clean_failure(&o, &["--mpc-measured-start", "--mpc"]);
}
