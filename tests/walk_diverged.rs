//! A walk whose MuJoCo state blows up ends there: the replay takes a pelvis faster than
//! [`DIVERGED_PELVIS_SPEED`] as a diverged state (a fall, unstable), so the walk's distance and figures are
//! read from before it. Before, MuJoCo integrated such a state for a step before it warned and the walk reported
//! the blown-up body's position (s04 pushed under the MPC: "walked −13.24 m", 2026-12-24).

mod common;

use common::walking_s01_once;
use gait_mjcf::MujocoConfig;
use gait_validate::ValidationConfig;
use gait_validate::plan::Plan;
use gait_validate::replay::DIVERGED_PELVIS_SPEED;
use gait_validate::walk::{Disturbance, Push, walk};

#[test]
fn a_body_thrown_faster_than_any_walker_ends_the_walk_at_once() {
    let out = walking_s01_once();
    let plan = Plan::load(&out).unwrap();
    let start = 0.3;
    // 3000 N·s over 0.1 s on a 70 kg body: about 40 m/s by the push's end.
    let dist = Disturbance {
        push: vec![Push {
            impulse_ns: 3000.0,
            direction_deg: 0.0,
            time: Some(start),
            phase: None,
            cycle: 1,
        }],
        ..Disturbance::default()
    };
    let w = walk(
        &plan,
        2,
        &ValidationConfig::default(),
        &MujocoConfig::default(),
        &dist,
    )
    .unwrap();
    let r = &w.record;
    assert!(
        r.fell && r.unstable,
        "fell {}, unstable {}",
        r.fell,
        r.unstable
    );
    let t = r.fall_time.unwrap();
    assert!(t > start && t < start + 0.1, "fall at {t} s");
    assert!(
        w.report.distance_m.abs() < 1.5,
        "walked {} m",
        w.report.distance_m
    );
    // No sample of the walk holds a pelvis as fast as the diverged one.
    for pair in r.samples.windows(2) {
        let v = (pair[1].q[0] - pair[0].q[0]) / (pair[1].t - pair[0].t);
        assert!(
            v.abs() < DIVERGED_PELVIS_SPEED,
            "pelvis at {v} m/s by t = {}",
            pair[1].t
        );
    }
}
