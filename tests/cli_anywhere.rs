//! `gait` runs from any directory: a copy of the binary, run in a temporary directory outside the repository,
//! optimizes a subject given by its figures (`--height --mass --sex`) or by a subject file, builds a model and
//! writes a report, all from the inputs compiled into it; the outputs are byte for byte those of the same run
//! from the repository root with every input file named. A file named on the command line overrides the
//! built-in one, and a named file that is missing is an error (never a silent fall-back).

mod common;

use common::{OPTIMIZE_OUTPUTS as OUTPUTS, assert_clean_failure, repo, stderr};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// A copy of the `gait` binary in `dir` (so nothing can find the repository through the binary's path).
fn installed(dir: &Path) -> PathBuf {
    let bin = dir.join("bin");
    std::fs::create_dir_all(&bin).unwrap();
    let exe = bin.join("gait");
    std::fs::copy(env!("CARGO_BIN_EXE_gait"), &exe).unwrap();
    exe
}

/// `gait optimize` of a subject given by its figures (1.8 m, 75 kg), before the options of each call.
const H180: [&str; 5] = ["optimize", "--height", "1.8", "--mass", "75"];

/// Runs the copy. A child that another test thread forked while the copy was being written holds the file
/// open until it execs, and Linux then refuses to run the copy ("Text file busy"): that window lasts
/// microseconds, so the spawn is retried for up to two seconds before the error counts.
fn run(exe: &Path, args: &[&str], cwd: &Path) -> Output {
    let mut tries = 0;
    loop {
        match Command::new(exe).args(args).current_dir(cwd).output() {
            Err(e) if e.kind() == std::io::ErrorKind::ExecutableFileBusy && tries < 100 => {
                tries += 1;
                std::thread::sleep(std::time::Duration::from_millis(20));
            }
            r => return r.expect("run gait"),
        }
    }
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(path).unwrap()).unwrap()
}

#[test]
fn an_installed_gait_runs_outside_the_repository() {
    let tmp = tempfile::tempdir().unwrap();
    let exe = installed(tmp.path());
    let work = tmp.path().join("work");
    std::fs::create_dir_all(&work).unwrap();
    assert!(
        !work.join("models").exists() && !work.starts_with(repo()),
        "the test directory must be outside the repository"
    );

    // A subject given by its figures: two iterations, every output written under its generated id.
    let o = run(
        &exe,
        &[&H180[..], &["--out", "x", "--max-iter", "2", "-q"]].concat(),
        &work,
    );
    let e = stderr(&o);
    assert_eq!(
        o.status.code(),
        Some(3),
        "not converged in 2 iterations: {e}"
    );
    assert!(!e.contains("No such file"), "{e}");
    for f in OUTPUTS {
        assert!(work.join("x").join(f).is_file(), "x/{f} missing: {e}");
    }
    let s = json(&work.join("x/summary.json"));
    assert_eq!(s["subject"], "h1.80_m75.0_male");
    assert_eq!(s["height"], 1.8);
    assert_eq!(s["mass"], 75.0);
    // A female subject gets another model (the anthropometric tables differ) and her own id.
    let o = run(
        &exe,
        &[
            "optimize",
            "--height",
            "1.62",
            "--mass",
            "58.5",
            "--sex",
            "female",
            "--out",
            "f",
            "--max-iter",
            "1",
            "-q",
        ],
        &work,
    );
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    assert_eq!(
        json(&work.join("f/summary.json"))["subject"],
        "h1.62_m58.5_female"
    );
    assert_ne!(
        std::fs::read(work.join("f/model.urdf")).unwrap(),
        std::fs::read(work.join("x/model.urdf")).unwrap()
    );

    // `gait model build --height --mass` and `--osim`, without a model file.
    let o = run(
        &exe,
        &[
            "model", "build", "--height", "1.8", "--mass", "75", "--out", "m.urdf",
        ],
        &work,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        std::fs::read_to_string(work.join("m.urdf"))
            .unwrap()
            .contains("<robot")
    );
    let o = run(
        &exe,
        &[
            "model", "build", "--height", "1.8", "--mass", "75", "--osim", "--out", "m.osim",
        ],
        &work,
    );
    assert!(o.status.success(), "{}", stderr(&o));

    // The report of the figures' subject, with the compiled-in reference data and font.
    // `gait report` reads one directory per subject: put the solve in one.
    std::fs::create_dir_all(work.join("set")).unwrap();
    std::fs::rename(work.join("x"), work.join("set/h1.80_m75.0_male")).unwrap();
    let o = run(&exe, &["report", "set"], &work);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(work.join("set/report/report.html").is_file());
}

/// The built-in inputs are the committed files: a solve of s01 from outside the repository with the defaults
/// writes the same bytes as the same solve in the repository root with every input file named.
#[test]
fn the_builtin_defaults_give_the_bytes_of_the_named_files() {
    let tmp = tempfile::tempdir().unwrap();
    let exe = installed(tmp.path());
    let s01 = repo().join("models/subjects/s01.toml");
    let s01 = s01.to_str().unwrap();
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    let o = run(
        &exe,
        &[
            "optimize",
            "--subject",
            s01,
            "--out",
            "a",
            "--max-iter",
            "2",
            "-q",
        ],
        tmp.path(),
    );
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    let b_arg = b.display().to_string();
    let o = run(
        &exe,
        &[
            "optimize",
            "--subject",
            "models/subjects/s01.toml",
            "--gait",
            "models/gaits/oli_walk.toml",
            "--model",
            "models/wholebody.toml",
            "--torque-limits",
            "models/torque_limits.toml",
            "--out",
            &b_arg,
            "--max-iter",
            "2",
            "-q",
        ],
        &repo(),
    );
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    let mut names: Vec<String> = std::fs::read_dir(&a)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert!(names.len() >= OUTPUTS.len(), "{names:?}");
    for f in &names {
        let f = f.as_str();
        let (x, y) = (
            std::fs::read(a.join(f)).unwrap(),
            std::fs::read(b.join(f)).unwrap(),
        );
        if f == "summary.json" {
            // Timings differ; every other figure is the same.
            let (mut x, mut y) = (json(&a.join(f)), json(&b.join(f)));
            x["timings"] = serde_json::Value::Null;
            y["timings"] = serde_json::Value::Null;
            assert_eq!(x, y, "{f}");
        } else if f == "outputs.json" {
            // The manifest holds summary.json's hash, which its timings change; every other entry is the same.
            let (mut x, mut y) = (json(&a.join(f)), json(&b.join(f)));
            x["files"]["summary.json"]["sha256"] = serde_json::Value::Null;
            y["files"]["summary.json"]["sha256"] = serde_json::Value::Null;
            x["files"]["summary.json"]["bytes"] = serde_json::Value::Null;
            y["files"]["summary.json"]["bytes"] = serde_json::Value::Null;
            assert_eq!(x, y, "{f}");
        } else {
            assert!(
                x == y,
                "{f} differs between the built-in and the named inputs"
            );
        }
    }
}

/// A named input replaces the built-in one: a missing file is an error naming it, a changed file changes the
/// problem; bad figures and conflicting options are refused with exit code 2.
#[test]
fn named_files_override_and_bad_figures_are_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let exe = installed(tmp.path());
    let w = tmp.path();
    for (flag, name) in [
        ("--gait", "my_gait.toml"),
        ("--model", "my_model.toml"),
        ("--torque-limits", "my_limits.toml"),
    ] {
        let o = run(
            &exe,
            &[&H180[..], &[flag, name, "--out", "o", "--max-iter", "1"]].concat(),
            w,
        );
        assert_clean_failure(&o, &[name]);
        assert_eq!(o.status.code(), Some(2), "{flag}: {}", stderr(&o));
    }
    // Limits half the built-in ones: a named file is read (the solve's control bounds change).
    let limits = std::fs::read_to_string(repo().join("models/torque_limits.toml")).unwrap();
    let halved: String = limits
        .lines()
        .map(|l| match l.split_once(" = ") {
            Some((k, v)) if !l.starts_with('#') && v.trim().parse::<f64>().is_ok() => {
                format!("{k} = {}", 0.5 * v.trim().parse::<f64>().unwrap())
            }
            _ => l.to_string(),
        })
        .collect::<Vec<_>>()
        .join("\n");
    assert_ne!(halved, limits);
    std::fs::write(w.join("half.toml"), halved).unwrap();
    let base = [&H180[..], &["--max-iter", "1", "-q"]].concat();
    let o = run(&exe, &[&base[..], &["--out", "d"]].concat(), w);
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    let o = run(
        &exe,
        &[&base[..], &["--out", "h", "--torque-limits", "half.toml"]].concat(),
        w,
    );
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    assert_ne!(
        json(&w.join("d/problem.json"))["torque_limits"],
        serde_json::Value::Null,
        "problem.json lists the torque limits"
    );
    assert_ne!(
        json(&w.join("d/problem.json"))["torque_limits"],
        json(&w.join("h/problem.json"))["torque_limits"]
    );
    // Figures out of range, a sex that is none, and a subject given twice.
    for (args, needle) in [
        (vec!["--height", "-1.8", "--mass", "75"], "height"),
        (vec!["--height", "1.8", "--mass", "nan"], "mass"),
        (
            vec!["--height", "1.8", "--mass", "75", "--sex", "x"],
            "--sex",
        ),
        (vec!["--height", "1.8"], "--mass"),
        (
            vec!["--height", "1.8", "--mass", "75", "--subject", "s.toml"],
            "--subject",
        ),
    ] {
        let o = run(
            &exe,
            &[&["optimize"][..], &args, &["--out", "bad"]].concat(),
            w,
        );
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
        assert!(stderr(&o).contains(needle), "{args:?}: {}", stderr(&o));
        assert!(!w.join("bad").exists());
    }
}
