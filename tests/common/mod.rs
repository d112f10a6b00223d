//! Helpers shared by the end-to-end tests of the `gait` binary.

#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The one helper that finds `../shared` (shared with the optimizer's tests).
#[path = "../../optimizer/tests/common/shared.rs"]
pub mod shared;
#[allow(unused_imports)]
pub use shared::shared_path;

/// A JSON file, parsed; panics naming the file when it cannot be read or parsed.
pub fn read_json(p: &Path) -> serde_json::Value {
    serde_json::from_str(
        &std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display())),
    )
    .unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// Runs `gait` with `args` in `cwd`.
pub fn gait(args: &[&str], cwd: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_gait"))
        .args(args)
        .current_dir(cwd)
        .output()
        .expect("run gait")
}

/// The repository root.
pub fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The captured standard error.
pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// The captured standard output.
pub fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// Fails with the message unless `o` failed cleanly: non-zero exit, an `error:` line containing every `needle`,
/// no panic.
pub fn assert_clean_failure(o: &Output, needles: &[&str]) {
    let e = stderr(o);
    assert!(
        !o.status.success(),
        "expected failure, got success; stderr: {e}"
    );
    assert!(!e.contains("panicked"), "panic: {e}");
    assert!(e.contains("error:"), "no error line: {e}");
    for n in needles {
        assert!(e.contains(n), "stderr lacks '{n}': {e}");
    }
}

/// Writes the manifest `manifest` (e.g. `outputs.json`) of the files `names` of `dir` as they are now, as
/// `gait optimize`/`gait validate` write it last: the directory becomes a complete output set.
pub fn seal(dir: &Path, manifest: &str, names: &[&str]) {
    let files: Vec<(String, Vec<u8>)> = names
        .iter()
        .map(|n| {
            (
                n.to_string(),
                std::fs::read(dir.join(n)).expect("a file to seal"),
            )
        })
        .collect();
    let mut m = gait_optimizer::outputs::Manifest::of("test", &files);
    if manifest == gait_optimizer::outputs::VALIDATE_MANIFEST
        && let Ok(b) = std::fs::read(dir.join(gait_optimizer::outputs::OPTIMIZE_MANIFEST))
    {
        m.made_from = Some((
            gait_optimizer::outputs::OPTIMIZE_MANIFEST.to_string(),
            gait_optimizer::outputs::sha256_hex(&b),
        ));
    }
    std::fs::write(dir.join(manifest), m.to_json()).unwrap();
}

/// `gait optimize` of the default subject (models/subjects/s01.toml) with `preset` into `out`, quietly; panics
/// with gait's stderr unless it converges.
pub fn optimize_s01(out: &Path, preset: &str) {
    let o = optimize_s01_with(out, preset, &[]);
    assert!(o.status.success(), "s01 must converge: {}", stderr(&o));
}

/// `gait optimize` of `models/subjects/<id>.toml` with the `walking` preset into `out`, quietly; it must
/// converge.
pub fn optimize_walking(id: &str, out: &Path) {
    let subject = format!("models/subjects/{id}.toml");
    let o = gait(
        &[
            "optimize",
            "--subject",
            &subject,
            "--preset",
            "walking",
            "--out",
            out.to_str().unwrap(),
            "-q",
        ],
        &repo(),
    );
    assert!(o.status.success(), "{id} must converge: {}", stderr(&o));
}

/// s01's `walking` plan, optimized once per test binary (the tests of one file share it); its directory.
pub fn walking_s01_once() -> PathBuf {
    static DIR: std::sync::OnceLock<(tempfile::TempDir, PathBuf)> = std::sync::OnceLock::new();
    DIR.get_or_init(|| {
        let tmp = tempfile::tempdir().unwrap();
        let out = tmp.path().join("s01");
        optimize_s01(&out, "walking");
        (tmp, out)
    })
    .1
    .clone()
}

/// A copy of the directory `from` at `to` (files only).
pub fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        if e.path().is_file() {
            std::fs::copy(e.path(), to.join(e.file_name())).unwrap();
        }
    }
}

/// A test's own copy of [`walking_s01_once`]'s plan (walks write into their plan's directory): the temporary
/// directory that holds it, and the copy.
pub fn walking_s01_copy() -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let own = dir.path().join("s01");
    copy_dir(&walking_s01_once(), &own);
    (dir, own)
}

/// `gait walk OUT --cycles 3 --mpc EXTRA --allow-fall`, which must exit 0: its `walk_mpc.json`.
pub fn mpc_walk(out: &Path, extra: &[&str]) -> serde_json::Value {
    let mut args = vec![
        "walk",
        out.to_str().unwrap(),
        "--cycles",
        "3",
        "--mpc",
        "--allow-fall",
    ];
    args.extend_from_slice(extra);
    let o = gait(&args, &repo());
    assert_eq!(o.status.code(), Some(0), "{}", stdout(&o));
    read_json(&out.join("walk_mpc.json"))
}

/// `gait optimize` of the default subject with `preset` into `out`, quietly, with the further options `extra`.
pub fn optimize_s01_with(out: &Path, preset: &str, extra: &[&str]) -> Output {
    let mut args = vec![
        "optimize",
        "--subject",
        "models/subjects/s01.toml",
        "--preset",
        preset,
        "--out",
        out.to_str().unwrap(),
        "-q",
    ];
    args.extend_from_slice(extra);
    gait(&args, &repo())
}

/// Fails with gait's stderr unless `o` succeeded.
pub fn assert_success(o: &Output) {
    assert!(o.status.success(), "{}", stderr(o));
}

/// The files `gait optimize` writes for one subject (besides its manifest and the OpenSim files).
pub const OPTIMIZE_OUTPUTS: [&str; 8] = [
    "model.urdf",
    "trajectory.csv",
    "guess.csv",
    "joint_angles.mot",
    "problem.json",
    "solver.csv",
    "gains.bin",
    "summary.json",
];

/// The names of the entries of `dir`, sorted (to see that a failed command left no file behind).
pub fn dir_names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

/// The chained plan's state at node `k` (node `k mod N` of cycle `k / N`, moved `k / N` strides ahead), as the
/// MPC tests feed it to the controller.
pub fn chained(
    plan: &gait_validate::Plan,
    mp: &gait_validate::mpc::MpcPlan,
    k: usize,
) -> nalgebra::DVector<f64> {
    let n = mp.nodes();
    let (q, v) = (&plan.traj.q[k % n], &plan.traj.v[k % n]);
    let mut x = nalgebra::DVector::zeros(q.len() + v.len());
    x.rows_mut(0, q.len()).copy_from(q);
    x.rows_mut(q.len(), v.len()).copy_from(v);
    x[0] += (k / n) as f64 * mp.stride;
    x
}
