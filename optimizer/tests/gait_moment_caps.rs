//! `[[moment_caps]]` (docs/kinetics.md section 10): the `kinetic_norms` preset is `kinetic_knee` with three caps,
//! each cap tightens the Box-FDDP bounds of its joint on both sides over its window of that side's cycle and
//! nowhere else, the solve respects them, and bad caps are refused by name.

use std::path::PathBuf;
use std::sync::Arc;

use gait_optimizer::gait::limits::parse_torque_limits;
use gait_optimizer::gait::model_joint_names;
use gait_optimizer::gait::pattern::{GaitPattern, TimeScaling};
use gait_optimizer::gait::problem::{GaitProblem, ProblemConfig, build_gait_problem};
use gait_optimizer::human::{Subject, subject_model_files};
use gait_optimizer::solvers::{Solver, Status};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// s01's problem for `config` with the torque limits of `models/torque_limits.toml`, as `gait optimize` builds
/// it; the subject's mass beside it.
fn s01(config: &ProblemConfig) -> Result<(GaitProblem, f64), String> {
    s01_limits(config, true)
}

/// [`s01`], with or without the torque limits.
fn s01_limits(config: &ProblemConfig, with_limits: bool) -> Result<(GaitProblem, f64), String> {
    let r = root();
    let subject_file = r.join("models/subjects/s01.toml");
    let (model, _) = subject_model_files(&r.join("models/wholebody.toml"), &subject_file).unwrap();
    let subject = Subject::load(&subject_file).unwrap();
    let pattern = GaitPattern::load(&r.join("models/gaits/oli_walk.toml"))
        .unwrap()
        .scaled_to(&subject, TimeScaling::Froude)
        .unwrap();
    let text = std::fs::read_to_string(r.join("models/torque_limits.toml")).unwrap();
    let limits = parse_torque_limits(
        &text,
        "torque_limits.toml",
        &model_joint_names(&model),
        subject.mass,
    )
    .unwrap();
    let limits = with_limits.then_some(limits);
    let gp = build_gait_problem(Arc::new(model), &pattern, config, limits, "oli_walk.toml")
        .map_err(|e| e.to_string())?;
    Ok((gp, subject.mass))
}

fn bounds(gp: &GaitProblem, k: usize) -> (Vec<f64>, Vec<f64>) {
    let (lo, hi) = gp.problem.running[k]
        .control_bounds()
        .expect("a bounded node");
    (lo.iter().copied().collect(), hi.iter().copied().collect())
}

#[test]
fn kinetic_norms_is_kinetic_knee_with_three_moment_caps() {
    let knee = ProblemConfig::builtin("kinetic_knee").unwrap();
    let norms = ProblemConfig::builtin("kinetic_norms").unwrap();
    assert_eq!(norms.preset, "kinetic_norms");
    let mut same = norms.clone();
    same.preset = knee.preset.clone();
    same.moment_caps.clear();
    assert_eq!(
        same, knee,
        "kinetic_norms differs from kinetic_knee beyond its caps"
    );
    type Cap<'a> = (&'a str, [f64; 2], Option<f64>, Option<f64>);
    let caps: Vec<Cap> = norms
        .moment_caps
        .iter()
        .map(|c| (c.joint.as_str(), c.window_percent, c.min, c.max))
        .collect();
    assert_eq!(
        caps,
        [
            ("hip_flexion", [35.0, 65.0], None, Some(0.74)),
            ("hip_flexion", [0.0, 25.0], Some(-0.85), None),
            ("ankle_angle", [0.0, 12.0], None, Some(0.215)),
        ]
    );
    let file = root().join("models/presets/kinetic_norms.toml");
    assert_eq!(
        ProblemConfig::preset(file.to_str().unwrap()).unwrap(),
        norms
    );
    for (name, _) in gait_optimizer::gait::problem::PRESETS {
        if name != "kinetic_norms" {
            assert!(
                ProblemConfig::builtin(name).unwrap().moment_caps.is_empty(),
                "{name}"
            );
        }
    }
    // Not written when there are none: every other preset's problem.json keeps its bytes.
    let json = serde_json::to_value(&knee).unwrap();
    assert!(json.get("moment_caps").is_none());
}

/// Each side's heel strike in the problem's nodes: the first running node where a contact frame of that
/// side's foot appears (the pattern starts with the right foot down, so neither is at node 0).
fn heel_strike(gp: &GaitProblem, suffix: &str) -> f64 {
    let n = gp.problem.running.len();
    let down: Vec<bool> = gp.nodes[..n]
        .iter()
        .map(|nd| nd.contacts.iter().any(|(f, _)| f.ends_with(suffix)))
        .collect();
    let k = (1..n)
        .find(|&k| down[k] && !down[k - 1])
        .expect("a heel strike");
    gp.nodes[k].time
}

#[test]
fn each_cap_bounds_its_joint_over_its_window_of_each_sides_cycle_only() {
    let knee = ProblemConfig::builtin("kinetic_knee").unwrap();
    let norms = ProblemConfig::builtin("kinetic_norms").unwrap();
    let (gk, _) = s01(&knee).unwrap();
    let (gn, mass) = s01(&norms).unwrap();
    // The caps scale by the model's mass, which is the subject's (the torque limits' and the report's).
    assert!((gn.model.total_mass() - mass).abs() < 1e-9 * mass);
    let n = gn.problem.running.len();
    assert_eq!(n, gk.problem.running.len());
    let joints = model_joint_names(&gn.model);
    let period = gn.nodes[n].time - gn.nodes[0].time;
    let mut capped = vec![0usize; 6];
    for k in 0..n {
        let (klo, khi) = bounds(&gk, k);
        let (lo, hi) = bounds(&gn, k);
        let (mut elo, mut ehi) = (klo.clone(), khi.clone());
        for (ci, c) in norms.moment_caps.iter().enumerate() {
            for (si, suffix) in ["_r", "_l"].iter().enumerate() {
                let j = joints
                    .iter()
                    .position(|x| *x == format!("{}{suffix}", c.joint))
                    .unwrap();
                let t = gn.nodes[k].time - heel_strike(&gn, suffix);
                let pct = 100.0 * (t - period * (t / period).floor()) / period;
                if pct >= c.window_percent[0] && pct <= c.window_percent[1] {
                    capped[2 * ci + si] += 1;
                    if let Some(v) = c.min {
                        elo[j] = elo[j].max(v * mass);
                    }
                    if let Some(v) = c.max {
                        ehi[j] = ehi[j].min(v * mass);
                    }
                }
            }
        }
        assert_eq!((&lo, &hi), (&elo, &ehi), "node {k}");
        assert!(
            klo.iter().zip(&khi).all(|(a, b)| *a == -*b),
            "kinetic_knee: ± limits"
        );
    }
    // About the window's share of the cycle's 107 nodes: 31 % (hip flexor), 25 %, 12 %.
    assert!(
        capped.iter().all(|&c| c >= 10),
        "capped nodes per cap and side: {capped:?}"
    );
    assert!(capped[0] >= 30 && capped[4] <= 15, "{capped:?}");
}

#[test]
fn the_solve_respects_the_caps_and_they_bind() {
    let knee = ProblemConfig::builtin("kinetic_knee").unwrap();
    let norms = ProblemConfig::builtin("kinetic_norms").unwrap();
    let solve = |c: &ProblemConfig| {
        let (mut gp, _) = s01(c).unwrap();
        let mut solver = Solver::new(&gp.problem, c.solver);
        solver.settings = c.settings();
        solver.set_candidate(Some(&gp.guess_xs), Some(&gp.guess_us), false);
        let r = solver.solve(&mut gp.problem, &mut []);
        assert_eq!(r.status, Status::Converged, "{}", c.preset);
        (gp, solver.us.clone())
    };
    let (gn, un) = solve(&norms);
    let (gk, uk) = solve(&knee);
    let (mut at_cap, mut above_without) = (0, 0);
    for (k, u) in un.iter().enumerate() {
        let (lo, hi) = bounds(&gn, k);
        let (klo, khi) = bounds(&gk, k);
        for j in 0..u.len() {
            assert!(
                u[j] >= lo[j] - 1e-9 && u[j] <= hi[j] + 1e-9,
                "node {k} joint {j}"
            );
            if hi[j] < khi[j] || lo[j] > klo[j] {
                if (u[j] - hi[j]).abs() < 1e-6 || (u[j] - lo[j]).abs() < 1e-6 {
                    at_cap += 1;
                }
                if uk[k][j] > hi[j] + 1e-3 || uk[k][j] < lo[j] - 1e-3 {
                    above_without += 1;
                }
            }
        }
    }
    // The caps change the plan: without them the torque passes a cap on some nodes, with them it sits on it.
    assert!(above_without > 0 && at_cap > 0, "{above_without} {at_cap}");
}

#[test]
fn bad_caps_are_refused_naming_the_field() {
    let knee = ProblemConfig::builtin("kinetic_knee").unwrap();
    let layer = |t: &str| knee.overlaid(&toml::from_str(t).unwrap(), "g.toml");
    for (table, needle) in [
        (
            "[[moment_caps]]\njoint = \"hip_flexion\"\nwindow_percent = [50.0, 40.0]\nmax = 1.0\n",
            "problem.moment_caps[0].window_percent",
        ),
        (
            "[[moment_caps]]\njoint = \"hip_flexion\"\nwindow_percent = [0.0, 140.0]\nmax = 1.0\n",
            "problem.moment_caps[0].window_percent",
        ),
        (
            "[[moment_caps]]\njoint = \"hip_flexion\"\nwindow_percent = [0.0, 10.0]\n",
            "problem.moment_caps[0].max",
        ),
        (
            "[[moment_caps]]\njoint = \"hip_flexion\"\nwindow_percent = [0.0, 10.0]\nmin = 1.0\nmax = 0.5\n",
            "problem.moment_caps[0].min",
        ),
        (
            "[[moment_caps]]\njoint = \"hip_flexion\"\nwindow_percent = [0.0, 10.0]\nmax = nan\n",
            "problem.moment_caps[0].max",
        ),
        (
            "solver = \"fddp\"\n[[moment_caps]]\njoint = \"hip_flexion\"\nwindow_percent = [0.0, 10.0]\nmax = 1.0\n",
            "problem.moment_caps[0].joint",
        ),
        (
            "[[moment_caps]]\njoint = \"hip_flexion\"\nwindow_percent = [0.0, 10.0]\nmax = 1.0\nside = \"r\"\n",
            "side",
        ),
    ] {
        let e = layer(table).expect_err(table).to_string();
        assert!(e.contains(needle) && e.contains("g.toml"), "{table}: {e}");
    }
    // A gait file may set caps ([problem] table): they are a setting even though no built-in preset but one has any.
    let c =
        layer("[[moment_caps]]\njoint = \"knee_angle\"\nwindow_percent = [0.0, 10.0]\nmax = 0.5\n")
            .unwrap();
    assert_eq!(c.moment_caps.len(), 1);
    // Caps the model cannot hold are refused when the problem is built, naming the entry.
    let mut bad = knee.clone();
    bad.moment_caps = c.moment_caps.clone();
    bad.moment_caps[0].joint = "elbow".into();
    let e = s01(&bad).map(|_| ()).expect_err("no such joint");
    assert!(
        e.contains("problem.moment_caps[0].joint") && e.contains("elbow_r"),
        "{e}"
    );
    bad.moment_caps[0].joint = "knee_angle".into();
    bad.moment_caps[0].min = Some(9.0);
    bad.moment_caps[0].max = None;
    let e = s01(&bad).map(|_| ()).expect_err("above the torque limit");
    assert!(
        e.contains("problem.moment_caps[0]") && e.contains("no torque"),
        "{e}"
    );
    // Without torque limits there is nothing to tighten.
    let norms = ProblemConfig::builtin("kinetic_norms").unwrap();
    let e = s01_limits(&norms, false)
        .map(|_| ())
        .expect_err("no torque limits");
    assert!(
        e.contains("problem.moment_caps") && e.contains("torque limits"),
        "{e}"
    );
}
