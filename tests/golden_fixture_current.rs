//! The Pinocchio golden values are only meaningful for the model the pipeline builds today: the committed
//! `optimizer/tests/data/s01.urdf` must be byte-identical to what `gait model build` writes for s01. When the
//! model or the scaling changes on purpose, regenerate the fixture and its golden files (tools/README.md).

use std::process::Command;

#[test]
fn golden_s01_fixture_is_the_current_s01_model() {
    let root = env!("CARGO_MANIFEST_DIR");
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("s01.urdf");
    let status = Command::new(env!("CARGO_BIN_EXE_gait"))
        .current_dir(root)
        .args([
            "model",
            "build",
            "--subject",
            "models/subjects/s01.toml",
            "--out",
        ])
        .arg(&out)
        .output()
        .unwrap();
    assert!(
        status.status.success(),
        "{}",
        String::from_utf8_lossy(&status.stderr)
    );
    let built = std::fs::read(&out).unwrap();
    let fixture = std::fs::read(format!("{root}/optimizer/tests/data/s01.urdf")).unwrap();
    assert!(
        built == fixture,
        "optimizer/tests/data/s01.urdf is stale: regenerate it and the s01 golden files (tools/README.md)"
    );
}
