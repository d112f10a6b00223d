//! The problem options that the `physical` preset turns on, read back from `problem.json` (a one-iteration
//! solve writes it): the terminal node weighed like a running node, the edge barriers of a foot standing on
//! one point, the knees' narrower range; and a bad `joint_range_deg` refused before solving.

mod common;

use common::{assert_clean_failure, gait, repo};
use serde_json::Value;
use std::path::Path;

fn problem(preset: &str, out: &Path) -> Value {
    problem_with(preset, out, None)
}

/// `problem.json` of a one-iteration solve, with the gait file `gait_file` when given.
fn problem_with(preset: &str, out: &Path, gait_file: Option<&Path>) -> Value {
    let g = gait_file.map_or_else(
        || "models/gaits/oli_walk.toml".to_string(),
        |p| p.display().to_string(),
    );
    let o = gait(
        &[
            "optimize",
            "--subject",
            "models/subjects/s01.toml",
            "--gait",
            &g,
            "--preset",
            preset,
            "--max-iter",
            "1",
            "-q",
            "--out",
            &out.display().to_string(),
        ],
        &repo(),
    );
    // One iteration does not converge: a reported status, outputs written.
    assert!(!o.status.success());
    serde_json::from_slice(&std::fs::read(out.join("problem.json")).unwrap()).unwrap()
}

/// The committed pattern, read and parsed.
fn oli_pattern() -> (String, gait_optimizer::gait::pattern::GaitPattern) {
    let path = repo().join("models/gaits/oli_walk.toml");
    let text = std::fs::read_to_string(&path).unwrap();
    let pattern = gait_optimizer::gait::pattern::GaitPattern::load(&path).unwrap();
    (text, pattern)
}

/// s01's problem under `preset` from the committed pattern with `lines` as its `[problem]` table (the gait file
/// `dir/name.toml`, the outputs in `dir/name`).
fn problem_with_lines(preset: &str, dir: &Path, name: &str, lines: &str) -> Value {
    let (text, _) = oli_pattern();
    let g = dir.join(format!("{name}.toml"));
    std::fs::write(&g, format!("{text}\n[problem]\n{lines}")).unwrap();
    problem_with(preset, &dir.join(name), Some(&g))
}

/// The problem's joint names (`joint_names` of problem.json), in its order.
fn joint_names(p: &Value) -> Vec<String> {
    p["joint_names"]
        .as_array()
        .unwrap()
        .iter()
        .map(|n| n.as_str().unwrap().to_string())
        .collect()
}

fn cost<'a>(node: &'a Value, name: &str) -> Option<&'a Value> {
    node["costs"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["name"] == name)
}

fn contacts(node: &Value) -> Vec<String> {
    node["contacts"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c["frame"].as_str().unwrap().to_string())
        .collect()
}

#[test]
fn physical_options_are_in_the_problem_and_paper_keeps_its_costs() {
    let tmp = tempfile::tempdir().unwrap();
    for preset in ["physical", "paper"] {
        let p = problem(preset, &tmp.path().join(preset));
        let nodes = p["nodes"].as_array().unwrap();
        let (last, before) = (&nodes[nodes.len() - 1], &nodes[nodes.len() - 2]);
        // The terminal node's weights are a running node's times the last interval's dt (both presets).
        let dt = before["dt"].as_f64().unwrap();
        assert!(dt > 0.0 && dt <= 0.01);
        let w = |n: &Value, c: &str| cost(n, c).unwrap()["weight"].as_f64().unwrap();
        assert!(
            (w(last, "joint_limits") - w(before, "joint_limits") * dt).abs() < 1e-9,
            "{preset}: terminal joint-limit weight {} vs {} × {dt}",
            w(last, "joint_limits"),
            w(before, "joint_limits")
        );
        assert!((w(last, "posture") - 10.0 * dt).abs() < 1e-12);
        // A foot on its toe alone (the right foot in phase 3) gets ground barriers on the toe's medial (+y on
        // the right foot) and lateral edges in `physical` only.
        let toe_only = nodes
            .iter()
            .find(|n| contacts(n) == ["toe_r"])
            .expect("a node on toe_r alone");
        let medial = cost(toe_only, "ground_toe_r_medial");
        let lateral = cost(toe_only, "ground_toe_r_lateral");
        if preset == "physical" {
            let off = |c: Option<&Value>| c.unwrap()["residual"]["offset"][1].as_f64().unwrap();
            assert_eq!(off(medial), 0.04);
            assert_eq!(off(lateral), -0.04);
            assert_eq!(p["config"]["joint_range_deg"]["knee_angle_r"][1], 0.0);
        } else {
            assert!(medial.is_none() && lateral.is_none());
            assert!(
                p["config"]["joint_range_deg"]
                    .as_object()
                    .unwrap()
                    .is_empty()
            );
        }
        // No edge barrier where the foot stands on its sole.
        let flat = nodes
            .iter()
            .find(|n| contacts(n).iter().any(|c| c == "sole_r"))
            .unwrap();
        assert!(cost(flat, "ground_toe_r_medial").is_none());
    }
}

#[test]
fn a_bad_joint_range_is_refused_before_solving() {
    let tmp = tempfile::tempdir().unwrap();
    let (text, _) = oli_pattern();
    for (name, table, needles) in [
        (
            "unknown.toml",
            "[problem.joint_range_deg]\nknee_angle_x = [-120.0, 0.0]\n",
            vec![
                "unknown.toml",
                "joint_range_deg.knee_angle_x",
                "not a joint",
            ],
        ),
        (
            "reversed.toml",
            "[problem.joint_range_deg]\nknee_angle_r = [10.0, -10.0]\n",
            vec![
                "reversed.toml",
                "joint_range_deg.knee_angle_r",
                "lower < upper",
            ],
        ),
    ] {
        let g = tmp.path().join(name);
        std::fs::write(&g, format!("{text}\n{table}")).unwrap();
        let out = tmp.path().join("out");
        let o = gait(
            &[
                "optimize",
                "--subject",
                "models/subjects/s01.toml",
                "--gait",
                &g.display().to_string(),
                "--out",
                &out.display().to_string(),
            ],
            &repo(),
        );
        assert_clean_failure(&o, &needles);
    }
}

/// The posture reference's rate rows: in `physical` (with `pattern_rates = false`) the constant rate from the
/// previous posture knot to the node's own (one time span for every joint, no longer than the phase), zero on
/// the last node of each half cycle; in `paper` zero everywhere (the converged Crocoddyl problem's
/// `x_ref = (q_ref, 0)`).
#[test]
fn physical_posture_rates_follow_the_knots_and_paper_keeps_zero() {
    let tmp = tempfile::tempdir().unwrap();
    for preset in ["physical", "paper"] {
        let p = problem_with_lines(
            preset,
            tmp.path(),
            preset,
            "pattern_rates = false\njoint_peaks = false\n",
        );
        let (nq, nv) = (
            p["nq"].as_u64().unwrap() as usize,
            p["nv"].as_u64().unwrap() as usize,
        );
        let nodes = p["nodes"].as_array().unwrap();
        let posture_end = 10.0;
        let mut previous: Option<Vec<f64>> = None;
        let mut current: Option<Vec<f64>> = None;
        let (mut moving, mut checked) = (0, 0);
        for n in nodes {
            let c = cost(n, "posture").unwrap();
            let x: Vec<f64> = c["residual"]["reference"]
                .as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_f64().unwrap())
                .collect();
            assert_eq!(x.len(), nq + nv);
            let (q, rate) = (x[..nq].to_vec(), &x[nq..]);
            if current.as_ref() != Some(&q) {
                previous = current.replace(q.clone());
            }
            let w = c["weight"].as_f64().unwrap();
            // The terminal node ends the second half cycle.
            let last_of_half = (w - posture_end).abs() < 1e-12 || n["terminal"].as_bool().unwrap();
            if preset == "paper" || last_of_half {
                assert!(
                    rate.iter().all(|r| *r == 0.0),
                    "{preset}: node {} rate {rate:?}",
                    n["index"]
                );
                continue;
            }
            let Some(prev) = &previous else { continue };
            // Revolute joints: q[7 + j] and v[6 + j]; the rate is (q - prev) / T with one T for all of them.
            let phase_time: f64 = nodes
                .iter()
                .filter(|m| m["phase"] == n["phase"] && !m["terminal"].as_bool().unwrap())
                .map(|m| m["dt"].as_f64().unwrap())
                .sum();
            let spans: Vec<f64> = (0..nv - 6)
                .filter(|j| (q[7 + j] - prev[7 + j]).abs() > 1e-3)
                .map(|j| (q[7 + j] - prev[7 + j]) / rate[6 + j])
                .collect();
            assert!(!spans.is_empty());
            moving += 1;
            for t in &spans {
                assert!(
                    (t - spans[0]).abs() < 1e-9 * spans[0].abs(),
                    "node {}: spans {spans:?}",
                    n["index"]
                );
            }
            assert!(
                spans[0] > 0.0 && spans[0] <= phase_time + 1e-12,
                "node {}: span {} phase {phase_time}",
                n["index"],
                spans[0]
            );
            checked += 1;
        }
        if preset == "physical" {
            assert!(
                moving > nodes.len() / 2,
                "{moving} of {} nodes with knot rates",
                nodes.len()
            );
            assert_eq!(moving, checked);
        }
    }
}

/// The knot postures put on their contacts keep the trial's sideways offset between the pelvis and the CoM
/// target (both presets): laying a rolled stance sole flat must not slide the body sideways away from the CoM
/// targets (it did by up to 7 cm when the base was as cheap to move as a joint).
#[test]
fn knot_postures_stay_over_the_trial_com_sideways() {
    use gait_optimizer::gait::pattern::GaitPattern;
    let tmp = tempfile::tempdir().unwrap();
    let pattern = GaitPattern::load(&repo().join("models/gaits/oli_walk.toml")).unwrap();
    for preset in ["physical", "paper"] {
        let p = problem(preset, &tmp.path().join(preset));
        let nq = p["nq"].as_u64().unwrap() as usize;
        let nodes = p["nodes"].as_array().unwrap();
        let reference = |n: &Value, name: &str| -> Vec<f64> {
            cost(n, name).unwrap()["residual"]["reference"]
                .as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_f64().unwrap())
                .collect()
        };
        let mut worst: f64 = 0.0;
        for (k, ph) in pattern.phases.iter().enumerate() {
            // The last running node of phase k (problem.json numbers phases from 1) tracks its end posture.
            let last = nodes
                .iter()
                .rfind(|n| n["phase"] == k + 1 && !n["terminal"].as_bool().unwrap())
                .unwrap();
            let (q, com) = (reference(last, "posture"), reference(last, "com"));
            assert_eq!(q.len(), 2 * nq - 1);
            let planned = q[1] - com[1];
            let trial = ph.target.q[1] - ph.target.com[1];
            worst = worst.max((planned - trial).abs());
        }
        assert!(
            worst < 0.01,
            "{preset}: a knot posture is {:.1} cm sideways off the trial's pelvis-to-CoM offset",
            worst * 100.0
        );
    }
}

/// `pattern_rates` (the physical default): the posture rate reference minus the knot-to-knot rate is, within
/// each knot-to-knot segment, the pattern's knot velocity difference `v_b − v_a` times a coefficient linear in
/// the node's phase fraction that is zero halfway through the segment (so the reference keeps the knot-to-knot
/// mean rate). A pattern without knot velocities is refused before solving, naming the field.
#[test]
fn pattern_rates_shape_the_knot_rate_with_the_knot_velocities() {
    let tmp = tempfile::tempdir().unwrap();
    let (text, pattern) = oli_pattern();
    // Mid-phase knots for every joint (`joint_peaks` off) in both.
    let base = problem_with_lines(
        "physical",
        tmp.path(),
        "base",
        "pattern_rates = false\njoint_peaks = false\n",
    );
    assert_eq!(base["config"]["pattern_rates"], false);
    // The physical default.
    let shaped = problem_with_lines("physical", tmp.path(), "shaped", "joint_peaks = false\n");
    assert_eq!(shaped["config"]["pattern_rates"], true);
    let nq = base["nq"].as_u64().unwrap() as usize;
    let names = joint_names(&base);
    // Pattern joint rates in the problem's joint order.
    let rates = |v: &[f64]| -> Vec<f64> {
        names
            .iter()
            .map(|n| v[6 + pattern.joint_names.iter().position(|m| m == n).unwrap()])
            .collect()
    };
    let rate_rows = |node: &Value| -> Vec<f64> {
        cost(node, "posture").unwrap()["residual"]["reference"]
            .as_array()
            .unwrap()
            .iter()
            .skip(nq + 6)
            .map(|v| v.as_f64().unwrap())
            .collect()
    };
    let (nb, ns) = (
        base["nodes"].as_array().unwrap(),
        shaped["nodes"].as_array().unwrap(),
    );
    assert_eq!(nb.len(), ns.len());
    let mut checked = 0;
    let mut coefficients = Vec::new();
    for (p, ph) in pattern.phases.iter().enumerate() {
        let f = ph.mid.as_ref().unwrap().fraction;
        let idx: Vec<usize> = (0..nb.len())
            .filter(|&k| nb[k]["phase"] == p + 1 && !nb[k]["terminal"].as_bool().unwrap())
            .collect();
        let n = idx.len() as f64;
        let v_start = if p == 0 {
            pattern.initial.v.clone()
        } else {
            pattern.phases[p - 1].target.v.clone().unwrap()
        };
        let v_mid = ph.mid.as_ref().unwrap().v.clone().unwrap();
        let v_end = ph.target.v.clone().unwrap();
        for (i, &k) in idx.iter().enumerate() {
            let d: Vec<f64> = rate_rows(&ns[k])
                .iter()
                .zip(rate_rows(&nb[k]))
                .map(|(a, b)| a - b)
                .collect();
            if cost(&nb[k], "posture").unwrap()["weight"].as_f64().unwrap() == 10.0 {
                assert!(
                    d.iter().all(|x| *x == 0.0),
                    "node {k}: last of a half cycle"
                );
                continue;
            }
            let s = i as f64 / n;
            let (a, b, u) = if s < f {
                (&v_start, &v_mid, s / f)
            } else {
                (&v_mid, &v_end, (s - f) / (1.0 - f))
            };
            let w: Vec<f64> = rates(b).iter().zip(rates(a)).map(|(x, y)| x - y).collect();
            // The same factor for every joint: the pattern's rates × the subject's Froude time factor.
            let (j, _) = w
                .iter()
                .enumerate()
                .max_by(|x, y| x.1.abs().total_cmp(&y.1.abs()))
                .unwrap();
            let c = d[j] / w[j];
            for (dj, wj) in d.iter().zip(&w) {
                assert!(
                    (dj - c * wj).abs() < 1e-6 * w[j].abs(),
                    "node {k}: {dj} vs {c} × {wj}"
                );
            }
            coefficients.push((k, u, c));
            checked += 1;
        }
    }
    // c = k_time (u − 0.5), one k_time (the subject's Froude time factor 1 / k) for every node.
    let &(_, u0, c0) = coefficients
        .iter()
        .max_by(|x, y| (x.1 - 0.5).abs().total_cmp(&(y.1 - 0.5).abs()))
        .unwrap();
    let k_time = c0 / (u0 - 0.5);
    assert!(k_time > 0.8 && k_time < 1.25, "time factor {k_time}");
    for (k, u, c) in coefficients {
        assert!(
            (c - k_time * (u - 0.5)).abs() < 1e-6,
            "node {k}: {c} at u = {u}, time factor {k_time}"
        );
    }
    assert!(checked > nb.len() / 2, "{checked} nodes checked");

    // Knot velocities removed (every `v` line but the initial state's; the peaks too).
    let mut seen = false;
    let stripped: String = without_peaks(&text)
        .lines()
        .filter(|l| {
            let v = l.starts_with("v = [");
            let keep = !v || !seen;
            seen |= v;
            keep
        })
        .map(|l| format!("{l}\n"))
        .collect();
    refused_before_solving(
        tmp.path(),
        &format!("{stripped}\n[problem]\njoint_peaks = false\n"),
        &["phases[0].mid.v", "pattern_rates"],
    );
}

/// The pattern `text`, written to `dir/old.toml`, is refused by a physical solve of s01 before solving: a clean
/// failure naming the file and `needles`, no output directory.
fn refused_before_solving(dir: &Path, text: &str, needles: &[&str]) {
    let old = dir.join("old.toml");
    std::fs::write(&old, text).unwrap();
    let out = dir.join("never");
    let o = gait(
        &[
            "optimize",
            "--subject",
            "models/subjects/s01.toml",
            "--gait",
            &old.display().to_string(),
            "--preset",
            "physical",
            "--out",
            &out.display().to_string(),
        ],
        &repo(),
    );
    let mut all = vec!["old.toml"];
    all.extend_from_slice(needles);
    assert_clean_failure(&o, &all);
    assert!(!out.exists());
}

/// A pattern file without its `[phases.peaks]` tables (each runs to the next blank line).
fn without_peaks(text: &str) -> String {
    let mut out = String::new();
    let mut skip = false;
    for l in text.lines() {
        if l == "[phases.peaks]" {
            skip = true;
        } else if l.is_empty() {
            skip = false;
        }
        if !skip {
            out.push_str(l);
            out.push('\n');
        }
    }
    out
}

/// `joint_peaks` (the physical default): each joint's posture reference in a phase is its peak angle
/// (`phases.peaks.q`, the pattern's figure exactly) up to its own peak instant, then the phase-end angle; with
/// knot rates (`pattern_rates = false`) its rate reference is the segment's difference over the segment's time,
/// the segments being the joint's own. A pattern without peaks is refused before solving, naming the field.
#[test]
fn joint_peaks_give_each_joint_its_own_knot() {
    let tmp = tempfile::tempdir().unwrap();
    let (text, pattern) = oli_pattern();
    let p = problem_with_lines("physical", tmp.path(), "peaks", "pattern_rates = false\n");
    assert_eq!(p["config"]["joint_peaks"], true);
    // The phase-end postures: the last node's reference of each phase with mid-phase knots (a joint's peak
    // can come after a short phase's last node).
    let mid = problem_with_lines("physical", tmp.path(), "mid", "joint_peaks = false\n");
    let nq = p["nq"].as_u64().unwrap() as usize;
    let names = joint_names(&p);
    let nodes = p["nodes"].as_array().unwrap();
    let reference = |n: &Value| -> Vec<f64> {
        cost(n, "posture").unwrap()["residual"]["reference"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect()
    };
    let x0: Vec<f64> = p["x0"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    let mut start = x0[..nq].to_vec();
    let (mut before, mut after) = (0, 0);
    for (k, ph) in pattern.phases.iter().enumerate() {
        let pk = ph.peaks.as_ref().unwrap();
        let idx: Vec<usize> = (0..nodes.len())
            .filter(|&i| nodes[i]["phase"] == k + 1 && !nodes[i]["terminal"].as_bool().unwrap())
            .collect();
        let n = idx.len() as f64;
        let time: f64 = idx.iter().map(|&i| nodes[i]["dt"].as_f64().unwrap()).sum();
        let end = reference(&mid["nodes"][*idx.last().unwrap()])[..nq].to_vec();
        for (i, &node) in idx.iter().enumerate() {
            let x = reference(&nodes[node]);
            let last_of_half = cost(&nodes[node], "posture").unwrap()["weight"] == 10.0;
            let s = i as f64 / n;
            for (j, name) in names.iter().enumerate() {
                let pj = pattern.joint_names.iter().position(|m| m == name).unwrap();
                let (at, peak) = (pk.at[pj], pk.q[pj]);
                let (q, rate) = (x[7 + j], x[nq + 6 + j]);
                let (a, b, span) = if s < at {
                    before += 1;
                    (start[7 + j], peak, at)
                } else {
                    after += 1;
                    (peak, end[7 + j], 1.0 - at)
                };
                assert_eq!(q, b, "node {node} {name}: s {s} at {at}");
                let want = if last_of_half {
                    0.0
                } else {
                    (b - a) / (span * time)
                };
                assert!(
                    (rate - want).abs() < 1e-9 * (1.0 + want.abs()),
                    "node {node} {name}: rate {rate} want {want}"
                );
            }
        }
        start = end;
    }
    assert!(
        before > 500 && after > 500,
        "{before} before, {after} after"
    );

    // A pattern without peaks under the physical default.
    refused_before_solving(
        tmp.path(),
        &without_peaks(&text),
        &["phases[0].peaks", "joint_peaks"],
    );
}

#[test]
fn knot_fit_records_how_far_the_contacts_moved_the_knots() {
    let tmp = tempfile::tempdir().unwrap();
    let (_, pattern) = oli_pattern();
    // Without peak knots, each node's posture reference is its phase's mid or end knot as fitted.
    let p = problem_with_lines("physical", tmp.path(), "mid", "joint_peaks = false\n");
    let nq = p["nq"].as_u64().unwrap() as usize;
    let names = joint_names(&p);
    let nodes = p["nodes"].as_array().unwrap();
    let floats = |v: &Value| -> Vec<f64> {
        v.as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect()
    };
    let reference =
        |k: usize| floats(&cost(&nodes[k], "posture").unwrap()["residual"]["reference"]);
    let in_phase = |ph: u64| -> Vec<usize> {
        (0..nodes.len())
            .filter(|&k| nodes[k]["phase"] == ph && !nodes[k]["terminal"].as_bool().unwrap())
            .collect()
    };
    let fits = p["knot_fit"].as_array().unwrap();
    let mids = pattern.phases.iter().filter(|ph| ph.mid.is_some()).count();
    assert_eq!(fits.len(), 1 + mids + pattern.phases.len());
    let (mut listed, mut largest) = (0, 0.0_f64);
    for f in fits {
        let phase = f["phase"].as_u64().unwrap();
        let ph = &pattern.phases[phase as usize - 1];
        assert_eq!(f["phase_name"], ph.name.as_str());
        let idx = in_phase(phase);
        let (raw, fitted) = match f["knot"].as_str().unwrap() {
            "start" => (pattern.initial.q.clone(), floats(&p["x0"])[..nq].to_vec()),
            "mid" => (ph.mid.as_ref().unwrap().q.clone(), reference(idx[0])),
            "end" => (ph.target.q.clone(), reference(*idx.last().unwrap())),
            k => panic!("knot {k}"),
        };
        assert!(f["base_translation_m"].as_f64().unwrap() < 0.05);
        assert!(f["base_rotation_deg"].as_f64().unwrap() < 5.0);
        let joints = f["joints"].as_array().unwrap();
        let changes: Vec<f64> = joints
            .iter()
            .map(|j| (j["fitted_deg"].as_f64().unwrap() - j["pattern_deg"].as_f64().unwrap()).abs())
            .collect();
        assert!(
            changes.windows(2).all(|w| w[0] >= w[1]),
            "largest first: {changes:?}"
        );
        for (j, name) in names.iter().enumerate() {
            let pj = pattern.joint_names.iter().position(|m| m == name).unwrap();
            let (a, b) = (raw[7 + pj].to_degrees(), fitted[7 + j].to_degrees());
            match joints.iter().find(|e| e["joint"] == name.as_str()) {
                Some(e) => {
                    listed += 1;
                    largest = largest.max((b - a).abs());
                    assert!((e["pattern_deg"].as_f64().unwrap() - a).abs() < 1e-9, "{f}");
                    assert!((e["fitted_deg"].as_f64().unwrap() - b).abs() < 1e-9, "{f}");
                }
                None => assert!(
                    (b - a).abs() < 0.5,
                    "{name} moved {a} -> {b}, not listed: {f}"
                ),
            }
        }
    }
    // The trial's stance feet are not flat on the model's rigid soles: the fit moves some angles by degrees.
    assert!(
        listed > 20 && largest > 5.0,
        "{listed} listed, largest {largest}"
    );
}
