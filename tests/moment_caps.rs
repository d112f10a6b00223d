//! The `kinetic_norms` preset end to end (docs/kinetics.md section 10): on s01, `gait report`'s joint-moment
//! norms put every sourced peak within the published band with the moment caps, where `kinetic_knee` (the same
//! problem without them) leaves the hip flexor in terminal stance and the ankle dorsiflexor at heel strike
//! outside; the capped plan replays feasibly in MuJoCo; and a bad cap in a preset file is refused by name.

mod common;

use std::path::Path;

use common::{assert_clean_failure, gait, optimize_s01, read_json, repo, stderr};

/// A sourced moment-norm row of `report.json`: coordinate, moment, within, and the cap that holds it if any.
type Row = (String, String, bool, Option<f64>);

/// `gait report DIR`'s moment-norm rows with a published figure, and `report.md`.
fn sourced_rows(dir: &Path) -> (Vec<Row>, String) {
    let o = gait(&["report", dir.to_str().unwrap()], &repo());
    assert!(o.status.success(), "report: {}", stderr(&o));
    let r = read_json(&dir.join("report/report.json"));
    let rows = r["moment_norms"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|n| !n["norm_interval"].is_null())
        .map(|n| {
            (
                n["coordinate"].as_str().unwrap().to_string(),
                n["moment"].as_str().unwrap().to_string(),
                n["within"].as_bool().unwrap(),
                n["moment_cap"]["least"].as_f64(),
            )
        })
        .collect();
    let md = std::fs::read_to_string(dir.join("report/report.md")).unwrap();
    (rows, md)
}

#[test]
fn with_the_moment_caps_every_sourced_peak_is_within_its_norm_and_the_plan_replays() {
    let tmp = tempfile::tempdir().unwrap();
    let (norms, knee) = (tmp.path().join("norms"), tmp.path().join("knee"));
    optimize_s01(&norms.join("s01"), "kinetic_norms");
    optimize_s01(&knee.join("s01"), "kinetic_knee");

    let p = read_json(&norms.join("s01/problem.json"));
    assert_eq!(p["config"]["moment_caps"].as_array().map(Vec::len), Some(3));
    assert!(read_json(&knee.join("s01/problem.json"))["config"]["moment_caps"].is_null());

    let (with, md) = sourced_rows(&norms);
    assert_eq!(with.len(), 12, "{with:?}");
    assert!(with.iter().all(|r| r.2), "outside with the caps: {with:?}");
    // The report says which rows a cap holds, with the cap in the moment's sign: the hip flexor and extensor
    // and the ankle dorsiflexor on both sides; the knee and plantarflexor rows are the costs' own.
    let mut capped: Vec<(&str, &str, f64)> = with
        .iter()
        .filter_map(|r| r.3.map(|c| (r.0.as_str(), r.1.as_str(), c)))
        .collect();
    capped.sort_by(|a, b| a.partial_cmp(b).unwrap());
    assert_eq!(
        capped,
        [
            ("ankle_angle_l", "dorsiflexor", 0.215),
            ("ankle_angle_r", "dorsiflexor", 0.215),
            ("hip_flexion_l", "extensor", 0.85),
            ("hip_flexion_l", "flexor", 0.74),
            ("hip_flexion_r", "extensor", 0.85),
            ("hip_flexion_r", "flexor", 0.74),
        ]
    );
    assert_eq!(
        md.matches("; held by a moment cap at 0.740 N·m/kg (1/1 plans)")
            .count(),
        2
    );
    assert!(md.contains("is a bound of the plans' own problem"));
    let (without, md) = sourced_rows(&knee);
    assert!(without.iter().all(|r| r.3.is_none()));
    assert!(
        !md.contains("moment cap"),
        "a report without caps mentions them"
    );
    let outside: Vec<(&str, &str)> = without
        .iter()
        .filter(|r| !r.2)
        .map(|r| (r.0.as_str(), r.1.as_str()))
        .collect();
    for row in [
        ("hip_flexion_r", "flexor"),
        ("ankle_angle_l", "dorsiflexor"),
    ] {
        assert!(
            outside.contains(&row),
            "{row:?} within without the caps: {without:?}"
        );
    }

    let o = gait(&["validate", norms.join("s01").to_str().unwrap()], &repo());
    assert!(o.status.success(), "validate: {}", stderr(&o));
    let f = read_json(&norms.join("s01/feasibility.json"));
    assert_eq!(f["verdict"], "feasible");
}

#[test]
fn a_bad_moment_cap_in_a_preset_file_is_refused_naming_the_file_and_field() {
    let tmp = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(repo().join("models/presets/kinetic_norms.toml")).unwrap();
    assert_eq!(text.matches("window_percent = [35.0, 65.0]").count(), 1);
    let file = tmp.path().join("bad.toml");
    std::fs::write(
        &file,
        text.replace(
            "window_percent = [35.0, 65.0]",
            "window_percent = [65.0, 35.0]",
        ),
    )
    .unwrap();
    let out = tmp.path().join("s01");
    let subject = repo().join("models/subjects/s01.toml");
    let o = gait(
        &[
            "optimize",
            "--subject",
            subject.to_str().unwrap(),
            "--preset",
            file.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--quiet",
        ],
        &repo(),
    );
    assert_clean_failure(
        &o,
        &[
            "bad.toml",
            "problem.moment_caps[0].window_percent",
            "[65, 35]",
        ],
    );
    assert!(!out.exists(), "a refused preset wrote {}", out.display());
}
