//! Hardening (issue 21): hostile ids, guesses checked like plans, the body's identity, honest error paths, and
//! output sets that a kill (SIGKILL at several points, through the test hook `GAITOPT_FAULT_AFTER`) or a
//! concurrent run never leaves half-written without the readers refusing it.

mod common;

use common::{assert_clean_failure, copy_dir, gait, repo, stderr};
use gait_optimizer::outputs::{
    Manifest, OPTIMIZE_MANIFEST, VALIDATE_MANIFEST, check_plan_set, check_validation_set,
};
use std::os::unix::process::ExitStatusExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::OnceLock;

const BAD_INPUT: i32 = 2;
const NOT_CONVERGED: i32 = 3;

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// The command `gait optimize` of s01 for `iters` iterations into `out`, quietly, from the repository root.
fn optimize_command(out: &Path, iters: &str) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_gait"));
    c.args([
        "optimize",
        "--subject",
        "models/subjects/s01.toml",
        "--max-iter",
        iters,
        "-q",
        "--out",
        s(out),
    ])
    .current_dir(repo());
    c
}

/// `gait optimize` of s01 for `iters` iterations into `out`, with the environment `env`.
fn optimize_env(out: &Path, iters: &str, env: &[(&str, &str)]) -> Output {
    let mut c = optimize_command(out, iters);
    for (k, v) in env {
        c.env(k, v);
    }
    c.output().expect("run gait")
}

/// A directory kept for the whole test binary: s01 solved for one iteration (a complete, unconverged set).
fn one_iteration() -> &'static Path {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let out = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("cli_faults/s01");
        let _ = std::fs::remove_dir_all(&out);
        let o = optimize_env(&out, "1", &[]);
        assert_eq!(o.status.code(), Some(NOT_CONVERGED), "{}", stderr(&o));
        check_plan_set(&out).expect("a complete set");
        out
    })
}

fn hidden_files(dir: &Path) -> Vec<String> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with('.'))
        .collect()
}

fn manifest_bytes(dir: &Path, name: &str) -> Option<Vec<u8>> {
    std::fs::read(dir.join(name)).ok()
}

#[test]
fn a_subject_id_that_is_a_path_is_refused_and_nothing_is_written_outside_out() {
    let tmp = tempfile::tempdir().unwrap();
    let hostile = tmp.path().join("hostile.toml");
    std::fs::write(
        &hostile,
        "id = \"../escaped\"\nheight = 1.74\nmass = 71.0\nsex = \"male\"\n",
    )
    .unwrap();
    let out = tmp.path().join("out");
    for subjects in [
        vec![s(&hostile).to_string()],
        vec![
            "models/subjects/s01.toml".to_string(),
            s(&hostile).to_string(),
        ],
    ] {
        let mut args = vec![
            "optimize",
            "--max-iter",
            "1",
            "-q",
            "--out",
            s(&out),
            "--subject",
        ];
        args.extend(subjects.iter().map(String::as_str));
        let o = gait(&args, &repo());
        assert_clean_failure(&o, &["hostile.toml", "'id'", "../escaped", "plain name"]);
        assert_eq!(o.status.code(), Some(BAD_INPUT));
    }
    assert!(!out.exists() && !tmp.path().join("escaped").exists());
    // Two subject files with one id would write one directory twice.
    let twin = tmp.path().join("twin.toml");
    std::fs::write(
        &twin,
        std::fs::read_to_string(repo().join("models/subjects/s01.toml")).unwrap(),
    )
    .unwrap();
    let o = gait(
        &[
            "optimize",
            "--out",
            s(&out),
            "--subject",
            "models/subjects/s01.toml",
            s(&twin),
        ],
        &repo(),
    );
    assert_clean_failure(&o, &["twin.toml", "'s01'", "also the id"]);
    assert!(!out.exists());
}

#[test]
fn a_guess_with_swapped_columns_or_a_nan_torque_is_refused_before_solving_naming_the_file() {
    let base = one_iteration();
    let tmp = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(base.join("trajectory.csv")).unwrap();
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    // Swap the names of two joints in the header, in q, v and tau alike (the values stay where they are): a
    // consistent header the trajectory reader accepts.
    let mut header: Vec<String> = lines[0].split(',').map(String::from).collect();
    for prefix in ["", "v_", "tau_"] {
        let at = |n: &str| {
            header
                .iter()
                .position(|h| *h == format!("{prefix}{n}"))
                .unwrap()
        };
        let (a, b) = (at("hip_flexion_r"), at("hip_adduction_r"));
        header.swap(a, b);
    }
    let swapped = tmp.path().join("swapped");
    std::fs::create_dir_all(&swapped).unwrap();
    let mut l2 = lines.clone();
    l2[0] = header.join(",");
    std::fs::write(swapped.join("trajectory.csv"), l2.join("\n") + "\n").unwrap();
    // A NaN torque at node 29.
    let nan = tmp.path().join("nan");
    std::fs::create_dir_all(&nan).unwrap();
    let col = lines[0]
        .split(',')
        .position(|h| h == "tau_knee_angle_r")
        .unwrap();
    let mut row: Vec<String> = lines[30].split(',').map(String::from).collect();
    row[col] = "NaN".into();
    lines[30] = row.join(",");
    std::fs::write(nan.join("trajectory.csv"), lines.join("\n") + "\n").unwrap();
    for (dir, needles) in [
        (
            &swapped,
            vec!["swapped/trajectory.csv", "joint", "hip_adduction_r"],
        ),
        (&nan, vec!["nan/trajectory.csv", "row 30", "tau", "finite"]),
    ] {
        let out = tmp.path().join("out");
        let t0 = std::time::Instant::now();
        let o = gait(
            &[
                "optimize",
                "--subject",
                "models/subjects/s01.toml",
                "--init",
                s(dir),
                "--out",
                s(&out),
            ],
            &repo(),
        );
        assert_clean_failure(&o, &needles);
        assert!(stderr(&o).contains("initial guess"), "{}", stderr(&o));
        assert_eq!(o.status.code(), Some(BAD_INPUT));
        assert!(!out.exists(), "refused before solving: nothing written");
        eprintln!("refused in {:.1} s", t0.elapsed().as_secs_f64());
    }
}

#[test]
fn out_under_a_regular_file_is_refused_before_solving_with_its_own_cause() {
    let tmp = tempfile::tempdir().unwrap();
    let file = tmp.path().join("file");
    std::fs::write(&file, "x").unwrap();
    let out = file.join("out");
    let o = gait(
        &[
            "optimize",
            "--subject",
            "models/subjects/s01.toml",
            "--out",
            s(&out),
        ],
        &repo(),
    );
    assert_clean_failure(&o, &["file/out", "not a directory"]);
    let e = stderr(&o);
    assert!(
        !e.contains("not converged") && !e.contains("outputs written"),
        "{e}"
    );
    assert_eq!(e.matches("error:").count(), 1, "{e}");
    assert_eq!(o.status.code(), Some(BAD_INPUT));
}

#[test]
fn validate_refuses_another_body_an_incomplete_set_and_a_stiff_time_constant_below_two_steps() {
    let base = one_iteration();
    let tmp = tempfile::tempdir().unwrap();
    // Another body's model.urdf under this plan (the same joints, other bytes).
    let d = tmp.path().join("other_body");
    copy_dir(base, &d);
    let urdf = std::fs::read_to_string(d.join("model.urdf")).unwrap();
    std::fs::write(d.join("model.urdf"), urdf + "<!-- another body -->\n").unwrap();
    let o = gait(&["validate", s(&d), "--allow-infeasible"], &repo());
    assert_clean_failure(
        &o,
        &[
            "other_body/model.urdf",
            "other_body/problem.json",
            "model_sha256",
        ],
    );
    assert_eq!(o.status.code(), Some(BAD_INPUT));
    assert!(!d.join("feasibility.json").exists());
    // A set without its manifest (a run killed before it finished).
    let d = tmp.path().join("no_manifest");
    copy_dir(base, &d);
    std::fs::remove_file(d.join(OPTIMIZE_MANIFEST)).unwrap();
    let o = gait(&["validate", s(&d), "--allow-infeasible"], &repo());
    assert_clean_failure(
        &o,
        &["no_manifest", "incomplete output set", "outputs.json"],
    );
    assert_eq!(o.status.code(), Some(BAD_INPUT));
    // A stiff-contact time constant below 2 × timestep: MuJoCo would raise it silently.
    let v = tmp.path().join("v.toml");
    let text = std::fs::read_to_string(repo().join("models/validation.toml")).unwrap();
    std::fs::write(
        &v,
        text.replace("stiff_time_constant = 0.004", "stiff_time_constant = 0.001"),
    )
    .unwrap();
    let o = gait(&["validate", s(base), "--config", s(&v)], &repo());
    assert_clean_failure(&o, &["v.toml", "stiff_time_constant", "2 × timestep"]);
    assert_eq!(o.status.code(), Some(BAD_INPUT));
}

/// The set's state after a kill: the manifest's bytes if complete.
fn complete(dir: &Path) -> Option<Vec<u8>> {
    check_plan_set(dir).ok()?;
    manifest_bytes(dir, OPTIMIZE_MANIFEST)
}

#[test]
fn a_kill_during_optimize_leaves_the_previous_set_or_a_refused_one_or_the_new_one() {
    let base = one_iteration();
    let before = manifest_bytes(base, OPTIMIZE_MANIFEST).unwrap();
    let tmp = tempfile::tempdir().unwrap();
    // (fault point, what the directory must hold afterwards)
    let cases = [
        ("tmp:trajectory.csv", "previous"),
        ("tmp:model.osim", "previous"),
        ("trajectory.csv", "refused"),
        ("external_loads.xml", "refused"),
        ("outputs.json", "new"),
    ];
    for (i, (point, expect)) in cases.iter().enumerate() {
        let d = tmp.path().join(format!("k{i}"));
        copy_dir(base, &d);
        let o = optimize_env(&d, "2", &[("GAITOPT_FAULT_AFTER", point)]);
        assert_eq!(o.status.signal(), Some(9), "{point}: {}", stderr(&o));
        let now = complete(&d);
        match *expect {
            "previous" => {
                assert_eq!(
                    now.as_deref(),
                    Some(&before[..]),
                    "{point}: the previous set"
                );
                assert!(
                    !hidden_files(&d).is_empty(),
                    "{point}: the killed run's temporaries"
                );
            }
            "new" => {
                let now = now.unwrap_or_else(|| panic!("{point}: a complete set"));
                assert_ne!(now, before, "{point}: the new set");
                let m: Manifest = serde_json::from_slice(&now).unwrap();
                assert_eq!(m.files.len(), 11);
            }
            _ => {
                assert!(now.is_none(), "{point}: the half-renamed set is refused");
                let o = gait(&["validate", s(&d), "--allow-infeasible"], &repo());
                assert_clean_failure(&o, &[&format!("k{i}"), "incomplete output set"]);
                assert_eq!(o.status.code(), Some(BAD_INPUT));
            }
        }
    }
    // A later run removes the killed run's temporaries (its process is gone) and leaves a complete set.
    let d = tmp.path().join("k0");
    let o = optimize_env(&d, "1", &[]);
    assert_eq!(o.status.code(), Some(NOT_CONVERGED), "{}", stderr(&o));
    assert!(hidden_files(&d).is_empty(), "{:?}", hidden_files(&d));
    assert!(complete(&d).is_some());
}

#[test]
fn a_kill_during_validate_leaves_the_previous_replay_or_a_refused_one() {
    let base = one_iteration();
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path().join("v");
    copy_dir(base, &d);
    let o = gait(&["validate", s(&d), "--allow-infeasible"], &repo());
    assert!(o.status.success(), "{}", stderr(&o));
    let before = check_validation_set(&d).expect("a complete replay set");
    for (point, previous) in [
        ("tmp:feasibility.json", true),
        ("replay_closed_loop.csv", false),
    ] {
        let mut c = Command::new(env!("CARGO_BIN_EXE_gait"));
        c.args(["validate", s(&d), "--allow-infeasible"])
            .current_dir(repo())
            .env("GAITOPT_FAULT_AFTER", point);
        let o = c.output().unwrap();
        assert_eq!(o.status.signal(), Some(9), "{point}: {}", stderr(&o));
        match check_validation_set(&d) {
            Ok(m) => assert!(previous && m == before, "{point}: {m:?}"),
            Err(e) => {
                assert!(!previous, "{point}: {e}");
                let msg = e.to_string();
                assert!(msg.contains("validate.outputs.json"), "{msg}");
                let r = gait(
                    &["check", "tests/data/s01_physical.baseline.json", s(&d)],
                    &repo(),
                );
                assert_clean_failure(&r, &["incomplete output set"]);
            }
        }
    }
    // A replay made from a plan that was replaced since is stale.
    let o = optimize_env(&d, "2", &[]);
    assert_eq!(o.status.code(), Some(NOT_CONVERGED), "{}", stderr(&o));
    let o = gait(&["validate", s(&d), "--allow-infeasible"], &repo());
    assert!(o.status.success(), "{}", stderr(&o));
    check_validation_set(&d).unwrap();
    let o = optimize_env(&d, "1", &[]);
    assert_eq!(o.status.code(), Some(NOT_CONVERGED));
    let e = check_validation_set(&d).unwrap_err().to_string();
    assert!(e.contains("stale") && e.contains(VALIDATE_MANIFEST), "{e}");
}

#[test]
fn two_concurrent_optimize_runs_into_one_out_end_with_one_whole_set() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("both");
    let spawn = |iters: &str| {
        optimize_command(&out, iters)
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .spawn()
            .unwrap()
    };
    let (mut a, mut b) = (spawn("1"), spawn("2"));
    assert_eq!(a.wait().unwrap().code(), Some(NOT_CONVERGED));
    assert_eq!(b.wait().unwrap().code(), Some(NOT_CONVERGED));
    let m = check_plan_set(&out).expect("one whole set");
    assert_eq!(m.files.len(), 11);
    assert!(hidden_files(&out).is_empty(), "{:?}", hidden_files(&out));
    let s: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap();
    let iters = s["iterations"].as_u64().unwrap();
    assert!(iters == 1 || iters == 2, "{iters}");
}
