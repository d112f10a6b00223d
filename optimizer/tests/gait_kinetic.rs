//! The loading ramp and force cap (docs/kinetics.md): the `kinetic` preset differs from `physical` only in their
//! fields, its soft cycle closure and its passive written gains, the other presets keep them off, their items sit
//! on the nodes the docs name with the bounds the docs give, and bad values are refused by name.

mod common;

use std::path::PathBuf;

use gait_optimizer::gait::problem::{GaitProblem, ProblemConfig};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// The fields (dotted paths) where two configurations differ, `preset` aside.
fn differences(a: &ProblemConfig, b: &ProblemConfig) -> Vec<String> {
    let (a, b) = (
        serde_json::to_value(a).unwrap(),
        serde_json::to_value(b).unwrap(),
    );
    let mut out = Vec::new();
    for (k, v) in a.as_object().unwrap() {
        if k == "weights" {
            for (w, x) in v.as_object().unwrap() {
                if b["weights"][w] != *x {
                    out.push(format!("weights.{w}"));
                }
            }
        } else if k != "preset" && b[k] != *v {
            out.push(k.clone());
        }
    }
    // A field written only when set (`passive_joint_gains`) is absent from one side.
    for k in b.as_object().unwrap().keys() {
        if a.get(k).is_none() {
            out.push(k.clone());
        }
    }
    out.sort();
    out
}

/// Each node's items of one name prefix: `(node, name, upper bound)`.
fn items(gp: &GaitProblem, prefix: &str) -> Vec<(usize, String, f64)> {
    let mut out = Vec::new();
    for (k, costs) in gp.node_costs.iter().enumerate() {
        for c in costs.as_array().expect("cost list") {
            let name = c["name"].as_str().unwrap_or("");
            if name.starts_with(prefix) {
                let ub = c["activation"]["upper"][0]
                    .as_f64()
                    .expect("an upper bound");
                out.push((k, name.to_string(), ub));
            }
        }
    }
    out
}

#[test]
fn the_kinetic_preset_differs_from_physical_only_in_its_named_fields() {
    let physical = ProblemConfig::builtin("physical").unwrap();
    let kinetic = ProblemConfig::builtin("kinetic").unwrap();
    assert_eq!(kinetic.preset, "kinetic");
    assert_eq!(
        differences(&physical, &kinetic),
        [
            "force_cap_bw",
            "loading_ramp_time",
            "passive_joint_gains",
            "periodic",
            "periodic_contacts",
            "periodic_velocity_scale",
            "weights.force_cap",
            "weights.loading_ramp",
            "weights.periodic"
        ]
    );
    assert!(kinetic.weights.loading_ramp > 0.0 && kinetic.weights.force_cap > 0.0);
    let file = root().join("models/presets/kinetic.toml");
    assert_eq!(
        ProblemConfig::preset(file.to_str().unwrap()).unwrap(),
        kinetic
    );
    for name in [
        "paper",
        "physical",
        "walking",
        "slip",
        "stiff_knee",
        "slip_knee",
    ] {
        let c = ProblemConfig::builtin(name).unwrap();
        assert_eq!(
            (c.weights.loading_ramp, c.weights.force_cap),
            (0.0, 0.0),
            "{name}"
        );
        assert!(!c.passive_joint_gains, "{name} writes the gains as solved");
    }
    assert!(kinetic.passive_joint_gains);
}

#[test]
fn kinetic_knee_is_kinetic_with_the_knee_at_impact_cost() {
    let kinetic = ProblemConfig::builtin("kinetic").unwrap();
    let knee = ProblemConfig::builtin("kinetic_knee").unwrap();
    assert_eq!(knee.preset, "kinetic_knee");
    assert_eq!(
        differences(&kinetic, &knee),
        ["knee_impact_gain_deg_per_bw", "weights.knee_impact"]
    );
    assert_eq!(
        (knee.knee_impact_gain_deg_per_bw, knee.weights.knee_impact),
        (-11.5, 2e4)
    );
    let file = root().join("models/presets/kinetic_knee.toml");
    assert_eq!(ProblemConfig::preset(file.to_str().unwrap()).unwrap(), knee);
    // The cost is on the plan: a knee-impact item on each loading response's nodes, none on `kinetic`.
    let with = common::s01_gait_problem(&knee);
    let without = common::s01_gait_problem(&kinetic);
    let count = |gp: &GaitProblem| {
        gp.node_costs
            .iter()
            .filter(|c| {
                c.as_array()
                    .unwrap()
                    .iter()
                    .any(|i| i["name"].as_str().unwrap_or("").starts_with("knee_impact"))
            })
            .count()
    };
    assert!(count(&with) > 0);
    assert_eq!(count(&without), 0);
}

#[test]
fn the_ramp_and_cap_items_are_where_the_docs_put_them() {
    let physical = common::s01_gait_problem(&ProblemConfig::builtin("physical").unwrap());
    assert!(items(&physical, "loading_ramp").is_empty());
    assert!(items(&physical, "force_cap").is_empty());

    let config = ProblemConfig::builtin("kinetic").unwrap();
    let gp = common::s01_gait_problem(&config);
    let n = gp.nodes.len();
    let (time, cap, f0) = (
        config.loading_ramp_time,
        config.force_cap_bw,
        config.loading_ramp_start_bw,
    );
    // The cap: one item per foot with a contact, on every running node, at `force_cap_bw`.
    let caps = items(&gp, "force_cap");
    for k in 0..n {
        let node = &gp.nodes[k];
        for side in ["r", "l"] {
            let foot = node.contacts.iter().any(|(f, _)| f.ends_with(side));
            let here: Vec<_> = caps
                .iter()
                .filter(|(j, name, _)| *j == k && *name == format!("force_cap_{side}"))
                .collect();
            assert_eq!(
                here.len(),
                usize::from(foot && k + 1 < n),
                "node {k} {side}"
            );
            assert!(here.iter().all(|(_, _, ub)| *ub == cap));
        }
    }
    // The ramp: on the nodes whose interval's middle is less than `loading_ramp_time` after the start of a
    // `landing_toes` phase of that foot (its heel strike), bound = f0 + (1 − f0) · elapsed / time.
    let cycle: f64 = gp.pattern.phases.iter().map(|p| p.duration).sum();
    let ramps = items(&gp, "loading_ramp");
    let mut expected = Vec::new();
    for side in ["r", "l"] {
        let strikes: Vec<f64> = gp
            .pattern
            .phases
            .iter()
            .enumerate()
            .filter(|(_, ph)| ph.kind.name() == "landing_toes" && ph.swing.suffix() == side)
            .map(|(p, _)| gp.nodes.iter().find(|nd| nd.phase == p).unwrap().time)
            .collect();
        assert_eq!(strikes.len(), 1, "one heel strike of {side} per cycle");
        for k in 0..n - 1 {
            let t = gp.nodes[k].time + 0.5 * gp.nodes[k].dt;
            let tau = if t >= strikes[0] {
                t - strikes[0]
            } else {
                t - strikes[0] + cycle
            };
            if tau < time {
                expected.push((
                    k,
                    format!("loading_ramp_{side}"),
                    f0 + (1.0 - f0) * tau / time,
                ));
            }
        }
    }
    expected.sort_by(|a, b| a.0.cmp(&b.0).then(a.1.cmp(&b.1)));
    let mut got = ramps.clone();
    got.sort_by(|a, b| a.0.cmp(&b.0).then(a.1.cmp(&b.1)));
    assert_eq!(got.len(), expected.len(), "{got:?} vs {expected:?}");
    // Six or seven nodes per heel strike at 60 ms and dt ≤ 10 ms.
    assert!((12..=14).contains(&got.len()), "{got:?}");
    for (g, e) in got.iter().zip(&expected) {
        assert_eq!((g.0, &g.1), (e.0, &e.1));
        assert!((g.2 - e.2).abs() < 1e-12, "{g:?} vs {e:?}");
        assert!(g.2 > 0.0 && g.2 < 1.0, "{g:?}");
    }
    // The bound rises within each heel strike's run of nodes.
    for w in got.windows(2) {
        if w[0].1 == w[1].1 && w[1].0 == w[0].0 + 1 {
            assert!(w[1].2 > w[0].2, "{w:?}");
        }
    }
}

/// The terminal node's `periodic` item: its activation and weight.
fn periodic_item(gp: &GaitProblem) -> (serde_json::Value, f64) {
    let last = gp.node_costs.last().expect("nodes");
    let c = last
        .as_array()
        .expect("cost list")
        .iter()
        .find(|c| c["name"] == "periodic")
        .expect("a periodic item on the terminal node");
    (
        c["activation"].clone(),
        c["weight"].as_f64().expect("weight"),
    )
}

#[test]
fn the_kinetic_closure_weighs_the_velocity_rows_less() {
    let kinetic = ProblemConfig::builtin("kinetic").unwrap();
    let (act, w) = periodic_item(&common::s01_gait_problem(&kinetic));
    // The item's weight is the preset's times the terminal node's time step (`terminal_dt`).
    assert!(w > 0.0 && w < kinetic.weights.periodic, "{w}");
    assert_eq!(act["kind"], "weighted_quadratic", "{act}");
    let weights: Vec<f64> = act["weights"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    // ndx = 2 nv: the tangent of the configuration (nv rows), then the velocity (nv rows).
    let nv = weights.len() / 2;
    assert_eq!(weights.len(), 2 * nv);
    assert!(weights[..nv].iter().all(|&x| x == 1.0), "{weights:?}");
    assert!(
        weights[nv..]
            .iter()
            .all(|&x| x == kinetic.periodic_velocity_scale),
        "{weights:?}"
    );
    assert!(kinetic.periodic_velocity_scale < 1.0);
    // At scale 1 (`walking`) the item stays the plain quadratic, as before the option existed.
    let walking = ProblemConfig::builtin("walking").unwrap();
    assert_eq!(walking.periodic_velocity_scale, 1.0);
    let (act, _) = periodic_item(&common::s01_gait_problem(&walking));
    assert_eq!(act["kind"], "quadratic", "{act}");
    // Bad scales are refused by name.
    for v in ["-1.0", "nan", "1e7"] {
        let t: toml::Table = toml::from_str(&format!("periodic_velocity_scale = {v}\n")).unwrap();
        let e = kinetic.overlaid(&t, "g.toml").unwrap_err().to_string();
        assert!(
            e.contains("g.toml") && e.contains("problem.periodic_velocity_scale"),
            "{v}: {e}"
        );
    }
}

#[test]
fn bad_ramp_and_cap_values_are_refused_by_name() {
    let physical = ProblemConfig::builtin("physical").unwrap();
    for (table, needle) in [
        ("loading_ramp_time = -0.01\n", "problem.loading_ramp_time"),
        ("loading_ramp_time = nan\n", "problem.loading_ramp_time"),
        ("loading_ramp_time = 1.0\n", "problem.loading_ramp_time"),
        (
            "[weights]\nloading_ramp = 1.0\n",
            "problem.loading_ramp_time",
        ),
        ("force_cap_bw = -1.0\n", "problem.force_cap_bw"),
        ("force_cap_bw = inf\n", "problem.force_cap_bw"),
        ("[weights]\nforce_cap = 1.0\n", "problem.force_cap_bw"),
        ("force_smoothing_bw = -0.1\n", "problem.force_smoothing_bw"),
        (
            "loading_ramp_start_bw = 1.0\n",
            "problem.loading_ramp_start_bw",
        ),
        (
            "loading_ramp_start_bw = -0.1\n",
            "problem.loading_ramp_start_bw",
        ),
        ("force_smoothing_bw = nan\n", "problem.force_smoothing_bw"),
        ("[weights]\nforce_cap = -1.0\n", "problem.weights.force_cap"),
    ] {
        let t: toml::Table = toml::from_str(table).unwrap();
        let e = physical.overlaid(&t, "g.toml").unwrap_err().to_string();
        assert!(e.contains("g.toml") && e.contains(needle), "{table}: {e}");
    }
    // Both set: accepted.
    let t: toml::Table =
        toml::from_str("loading_ramp_time = 0.05\nforce_cap_bw = 1.3\n[weights]\nloading_ramp = 1.0\nforce_cap = 1.0\n")
            .unwrap();
    assert!(physical.overlaid(&t, "g.toml").is_ok());
}
