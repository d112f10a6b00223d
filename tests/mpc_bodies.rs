//! The MPC walks a body other than s01 undisturbed: s04's periodic plan (today's `walking` preset) for 2 cycles
//! in MuJoCo under `gait walk --mpc` (default settings). With the window's own Riccati gains as the feedback
//! between ticks (`--mpc-window-gains`, the controller before 2026-12-24) s04 fell at 1.16 s, in the second
//! cycle's first double support, where the plan's gains walk it 10/10 (docs/notes/mpcbody.md). No timing is
//! asserted.

mod common;

use common::{gait, optimize_walking, read_json, repo, stderr, stdout};

#[test]
fn s04_walks_two_cycles_under_mpc() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("s04");
    optimize_walking("s04", &out);
    let o = gait(
        &["walk", out.to_str().unwrap(), "--cycles", "2", "--mpc"],
        &repo(),
    );
    assert_eq!(
        o.status.code(),
        Some(0),
        "gait walk --mpc of s04:\n{}\n{}",
        stdout(&o),
        stderr(&o)
    );
    let w = read_json(&out.join("walk_mpc.json"));
    assert_eq!(w["fell"], false, "fell at {}", w["fall_time"]);
    assert_eq!(w["completed_cycles"], 2);
    let m = read_json(&out.join("mpc.json"));
    assert_eq!(m["settings"]["window_gains"], false);
    assert_eq!(m["failed_ticks"], 0, "{}", m["failed_ticks"]);
}
