//! Two Box-FDDP iterations per MPC tick against one (`gait walk --mpc --iters 2`, docs/notes/lateral.md): after
//! a push one iteration per tick can stall (partial line-search steps, the window's gaps growing) and the stance
//! foot is rolled over; two iterations do not stall. A guard on s01's periodic plan (`walking` preset): a push
//! at left mid-stance that the default MPC falls on is survived with two iterations. No timing is asserted.

mod common;

use common::{mpc_walk, read_json, walking_s01_copy};
use std::path::Path;

/// The push (measured on s01: docs/notes/lateral.md).
const PUSH_NS: &str = "15";
const PUSH_DIR: &str = "270";
const PUSH_PHASE: &str = "mid_stance_l";

/// `gait walk` of the copy `own` of s01's plan, 3 cycles under the MPC with `iters` iterations per tick and the
/// push in cycle 1; its `walk_mpc.json` and `mpc.json`.
fn walk_pushed(own: &Path, iters: &str) -> (serde_json::Value, serde_json::Value) {
    let extra = [
        "--iters",
        iters,
        "--push-ns",
        PUSH_NS,
        "--push-dir-deg",
        PUSH_DIR,
        "--push-phase",
        PUSH_PHASE,
    ];
    (mpc_walk(own, &extra), read_json(&own.join("mpc.json")))
}

#[test]
fn with_two_iterations_per_tick_the_mpc_survives_a_push_it_falls_on_with_one() {
    let (_dir, own) = walking_s01_copy();
    let (two, mpc) = walk_pushed(&own, "2");
    assert_eq!(
        two["fell"], false,
        "two iterations: fell at {}",
        two["fall_time"]
    );
    assert_eq!(two["completed_cycles"], 3);
    assert_eq!(mpc["iterations_max"], 2);
    let (one, mpc) = walk_pushed(&own, "1");
    assert_eq!(
        one["fell"], true,
        "one iteration no longer falls on the push: the test no longer discriminates"
    );
    assert_eq!(mpc["iterations_max"], 1);
}
