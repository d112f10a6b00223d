//! `passive_joint_gains` (the `kinetic` presets): `gait optimize` writes the feedback gains with every joint's own
//! stiffness and damping floored at zero, and leaves the solve alone. On s02 walking at 1.5 m/s with
//! `kinetic_knee`, the gains as solved give the stance subtalar a negative own damping, and MuJoCo's closed loop
//! rolls the foot over (unstable within the cycle); the floored gains replay feasibly (docs/kinetics.md
//! section 9).

mod common;

use std::path::Path;

use common::{gait, read_json, repo, stderr};
use gait_optimizer::gait::trajectory::Gains;

fn optimize(preset: &str, out: &Path) {
    let subject = repo().join("models/subjects/s02.toml");
    let o = gait(
        &[
            "optimize",
            "--subject",
            subject.to_str().unwrap(),
            "--preset",
            preset,
            "--speed",
            "1.5",
            "--out",
            out.to_str().unwrap(),
        ],
        &repo(),
    );
    assert!(o.status.success(), "optimize: {}", stderr(&o));
}

/// The closed loop's verdict and whether MuJoCo's state went unstable.
fn validate(out: &Path) -> (String, bool) {
    let o = gait(
        &["validate", out.to_str().unwrap(), "--allow-infeasible"],
        &repo(),
    );
    assert!(o.status.success(), "validate: {}", stderr(&o));
    let f = read_json(&out.join("feasibility.json"));
    (
        f["verdict"].as_str().unwrap().to_string(),
        f["modes"]["closed_loop"]["unstable"].as_bool().unwrap(),
    )
}

fn gains(out: &Path) -> Gains {
    let p = out.join("gains.bin");
    Gains::from_bytes(&std::fs::read(&p).unwrap(), &p.display().to_string()).unwrap()
}

/// The number of negative own terms (a joint's torque on its own angle or rate error) over all nodes.
fn negative_own_terms(g: &Gains) -> usize {
    g.k.iter()
        .map(|m| {
            let (nu, ndx) = m.shape();
            let nv = ndx / 2;
            (0..nu)
                .filter(|&j| m[(j, 6 + j)] < 0.0)
                .chain((0..nu).filter(|&j| m[(j, nv + 6 + j)] < 0.0))
                .count()
        })
        .sum()
}

#[test]
fn floored_own_gains_replay_a_faster_kinetic_knee_walk_the_gains_as_solved_do_not() {
    let tmp = tempfile::tempdir().unwrap();
    let passive = tmp.path().join("passive");
    optimize("kinetic_knee", &passive);

    // The same preset with the gains written as solved.
    let text = std::fs::read_to_string(repo().join("models/presets/kinetic_knee.toml")).unwrap();
    assert_eq!(text.matches("passive_joint_gains = true").count(), 1);
    let file = tmp.path().join("as_solved.toml");
    std::fs::write(
        &file,
        text.replace("passive_joint_gains = true", "passive_joint_gains = false"),
    )
    .unwrap();
    let solved = tmp.path().join("solved");
    optimize(file.to_str().unwrap(), &solved);

    // The solve is the same; only the written gains differ, by the floor alone.
    assert_eq!(
        std::fs::read(passive.join("trajectory.csv")).unwrap(),
        std::fs::read(solved.join("trajectory.csv")).unwrap()
    );
    let (g_passive, g_solved) = (gains(&passive), gains(&solved));
    assert!(negative_own_terms(&g_solved) > 0);
    assert_eq!(negative_own_terms(&g_passive), 0);
    let mut floored = g_solved.clone();
    floored.make_passive();
    assert_eq!(floored, g_passive);

    assert_eq!(validate(&passive), ("feasible".to_string(), false));
    let (verdict, unstable) = validate(&solved);
    assert_eq!(verdict, "not_feasible");
    assert!(unstable, "the gains as solved blow MuJoCo's state up");
}
