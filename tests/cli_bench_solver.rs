//! `gait bench solver` runs a small solve and reports its figures (no timing assertions: a measurement).

use std::process::Command;

fn gait() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_gait"));
    c.current_dir(env!("CARGO_MANIFEST_DIR"));
    c
}

#[test]
fn bench_solver_reports_a_converged_solve() {
    let out = gait()
        .args(["bench", "solver", "--nodes", "8", "--json"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["status"], "Converged", "{v}");
    assert!(v["iterations"].as_u64().unwrap() >= 1);
    assert!(v["ffeas"].as_f64().unwrap() < 1e-9);
    for key in [
        "ms_per_iteration",
        "ms_calc_diff_per_iteration",
        "ms_backward_per_iteration",
        "us_backward_per_node",
    ] {
        assert!(v[key].as_f64().unwrap() > 0.0, "{key}");
    }
}

#[test]
fn bench_solver_rejects_an_unknown_solver() {
    let out = gait()
        .args(["bench", "solver", "--nodes", "4", "--solver", "ilqr"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("--solver") && err.contains("ilqr"), "{err}");
}

#[test]
fn bench_solver_with_progress_and_verbose_lines() {
    let out = gait()
        .args(["bench", "solver", "--nodes", "6", "--progress", "--verbose"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("iter") && err.contains("||ffeas||"),
        "verbose header missing: {err}"
    );
    assert!(String::from_utf8_lossy(&out.stdout).contains("backward pass"));
}
