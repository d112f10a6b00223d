//! `gait fit`: bad fit files are refused before any solve, naming the file, field and value; a tiny fit (one
//! free weight, one generation of two) writes its outputs, reports as best the lowest loss of its CSV, re-solves
//! the fitted preset cold to nearly the same loss, gives the same bytes serially and in parallel, and its
//! `fitted.toml` is a preset `gait optimize` takes.

mod common;

use common::{assert_clean_failure, gait, read_json, repo};
use std::path::Path;

const TINY: &str = r#"
name = "tiny"
subjects = ["s01"]
preset = "physical"
trial = "OLI"
holdout = "subject01"
seed = 3
budget = 3
population = 2
sigma = 0.5
max_iter = 300
sensitivity_step = 0.2
[free]
posture_trunk = [1.0, 100.0]
[loss]
curves = 1.0
rom = 0.1
not_converged = 2.0
failed = 100.0
"#;

fn fit(file: &Path, out: &Path, extra: &[&str]) -> std::process::Output {
    let (f, o) = (file.display().to_string(), out.display().to_string());
    let mut args = vec!["fit", f.as_str(), "--out", o.as_str(), "-q"];
    args.extend_from_slice(extra);
    gait(&args, &repo())
}

#[test]
fn bad_fit_files_are_refused_before_solving() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    for (i, (from, to, needles)) in [
        ("budget = 3", "budget = 0", &["budget = 0"][..]),
        (
            "seed = 3",
            "seed = 3\nspeed = 1.2",
            &["unknown field", "speed"][..],
        ),
        (
            "posture_trunk = [1.0, 100.0]",
            "posture_trunk = [20.0, 100.0]",
            &["free.posture_trunk", "outside the bounds"][..],
        ),
        (
            "posture_trunk = [1.0, 100.0]",
            "slip = [1.0, 100.0]",
            &["free.slip", "not a cost weight"][..],
        ),
        ("trial = \"OLI\"", "trial = \"BOB\"", &["trial", "BOB"][..]),
        ("[\"s01\"]", "[\"nobody.toml\"]", &["nobody.toml"][..]),
        ("rom = 0.1", "rom = -1.0", &["loss.rom"][..]),
        (
            "rom = 0.1",
            "rom = 0.1\nprior = -0.5",
            &["loss.prior", "-0.5"][..],
        ),
        (
            "seed = 3",
            "seed = 3\nfold = \"up\"",
            &["fold", "\"up\"", "right"][..],
        ),
    ]
    .into_iter()
    .enumerate()
    {
        let file = tmp.path().join(format!("bad{i}.toml"));
        std::fs::write(&file, TINY.replacen(from, to, 1)).unwrap();
        let o = fit(&file, &out, &[]);
        let mut all = vec![format!("bad{i}.toml")];
        all.extend(needles.iter().map(|s| s.to_string()));
        let all: Vec<&str> = all.iter().map(String::as_str).collect();
        assert_clean_failure(&o, &all);
        assert_eq!(o.status.code(), Some(2), "{from} → {to}");
        assert!(!out.exists(), "a refused fit wrote {}", out.display());
    }
}

#[test]
fn a_tiny_fit_reports_its_best_and_is_deterministic() {
    let tmp = tempfile::tempdir().unwrap();
    let file = tmp.path().join("tiny.toml");
    std::fs::write(&file, TINY).unwrap();
    let (a, b) = (tmp.path().join("par"), tmp.path().join("ser"));
    let o = fit(&file, &a, &[]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = fit(&file, &b, &["--serial"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for name in ["fitted.toml", "fit.csv", "fit.json"] {
        assert_eq!(
            std::fs::read(a.join(name)).unwrap(),
            std::fs::read(b.join(name)).unwrap(),
            "{name}: serial and parallel differ"
        );
    }
    let j = read_json(&a.join("fit.json"));
    let csv = std::fs::read_to_string(a.join("fit.csv")).unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    let head: Vec<&str> = lines[0].split(',').collect();
    let col = |n: &str| head.iter().position(|h| *h == n).unwrap();
    let (kind, loss) = (col("kind"), col("loss"));
    // Without a fold or a prior the outputs are those of the fit files written before them (same columns,
    // no new keys), so every existing fit file gives the same bytes.
    assert_eq!(
        lines[0],
        "generation,evaluation,kind,posture_trunk,loss,curves_deg,rom_deg,min_pearson,\
         holdout_curves_deg,grf_rmse_bw,infeasible,converged,iterations,failure"
    );
    for key in ["fold", "prior", "train", "validation", "validation_loss"] {
        assert!(
            j.get(key).is_none() && j["best"].get(key).is_none(),
            "{key}"
        );
    }
    // One row per evaluation: the start, two of the search, two of the sensitivity, the fresh solve.
    assert_eq!(lines.len(), 1 + 6, "{csv}");
    let search: Vec<f64> = lines[1..]
        .iter()
        .map(|l| l.split(',').collect::<Vec<_>>())
        .filter(|c| c[kind] == "start" || c[kind] == "search")
        .map(|c| c[loss].parse().unwrap())
        .collect();
    let min = search.iter().copied().fold(f64::INFINITY, f64::min);
    let best = j["best"]["loss"].as_f64().unwrap();
    assert!(
        (best - min).abs() < 1e-5,
        "best {best} vs the CSV's min {min}"
    );
    assert!(best <= j["hand_tuned"]["loss"].as_f64().unwrap());
    // The fitted preset solved from the pattern's guess gives (nearly) the loss the warm-started search saw.
    let fresh = j["fresh"]["loss"].as_f64().unwrap();
    assert!((fresh - best).abs() < 0.05, "fresh {fresh} vs best {best}");
    let s = &j["sensitivity"][0];
    assert_eq!(s["weight"], "posture_trunk");
    assert!(s["dloss_dlnw"].as_f64().unwrap().is_finite());
    // The fitted preset is a preset: its weight is the best's, and gait optimize takes it.
    let fitted = std::fs::read_to_string(a.join("fitted.toml")).unwrap();
    let w = j["best"]["weights"]["posture_trunk"].as_f64().unwrap();
    let t: toml::Table = toml::from_str(&fitted).unwrap();
    let v = t["weights"]["posture_trunk"].as_float().unwrap();
    assert!((v - w).abs() <= 1e-9 * w, "{v} vs {w}");
    assert_eq!(t["preset"].as_str(), Some("tiny"));
    let opt = tmp.path().join("opt");
    let o = gait(
        &[
            "optimize",
            "--subject",
            "models/subjects/s01.toml",
            "--preset",
            &a.join("fitted.toml").display().to_string(),
            "--out",
            &opt.display().to_string(),
            "--max-iter",
            "1",
            "-q",
        ],
        &repo(),
    );
    assert!(
        opt.join("summary.json").exists(),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert_eq!(read_json(&opt.join("summary.json"))["preset"], "tiny");
}

#[test]
fn a_fold_with_a_prior_scores_one_side_and_adds_the_ridge_term() {
    let tmp = tempfile::tempdir().unwrap();
    let file = tmp.path().join("fold.toml");
    let text = TINY
        .replacen("seed = 3", "seed = 3\nfold = \"right\"", 1)
        .replacen("rom = 0.1", "rom = 0.1\nprior = 0.5", 1)
        .replacen("sensitivity_step = 0.2", "sensitivity_step = 0.0", 1);
    std::fs::write(&file, text).unwrap();
    let out = tmp.path().join("out");
    let o = fit(&file, &out, &[]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let j = read_json(&out.join("fit.json"));
    assert_eq!(j["fold"], "right");
    let csv = std::fs::read_to_string(out.join("fit.csv")).unwrap();
    let head = csv.lines().next().unwrap();
    assert!(
        head.contains(
            ",infeasible,train_curves_deg,validation_curves_deg,validation_loss,prior,converged,"
        ),
        "{head}"
    );
    for k in ["hand_tuned", "best", "fresh"] {
        let e = &j[k];
        let (train, val) = (&e["train"], &e["validation"]);
        let coords = |a: &serde_json::Value| -> Vec<String> {
            a["rows"]
                .as_array()
                .unwrap()
                .iter()
                .map(|r| r["coordinate"].as_str().unwrap().to_string())
                .collect()
        };
        assert!(
            coords(train).iter().all(|c| c.ends_with("_r")) && coords(train).len() == 6,
            "{k}"
        );
        assert!(
            coords(val).iter().all(|c| c.ends_with("_l")) && coords(val).len() == 6,
            "{k}"
        );
        let f = |a: &serde_json::Value, n: &str| a[n].as_f64().unwrap();
        // The loss is the right side's curves and ROM plus 0.5 (ln w − ln 10)² (converged solves, no GRF).
        let w = e["weights"]["posture_trunk"].as_f64().unwrap();
        let prior = 0.5 * (w / 10.0).ln().powi(2);
        assert!(
            (f(e, "prior") - prior).abs() < 1e-9,
            "{k}: {} vs {prior}",
            e["prior"]
        );
        let want = f(train, "curves") + 0.1 * f(train, "rom") + prior;
        assert!(
            (f(e, "loss") - want).abs() < 1e-9,
            "{k}: {} vs {want}",
            e["loss"]
        );
        let vl = f(val, "curves") + 0.1 * f(val, "rom");
        assert!((f(e, "validation_loss") - vl).abs() < 1e-9, "{k}");
    }
    assert_eq!(j["hand_tuned"]["prior"].as_f64(), Some(0.0));
}
