//! The one helper that finds the shared reference data (`../shared` beside the repository, or
//! `$GAITOPT_SHARED`) for the tests of every crate (included by `tests/common/mod.rs` too). A test that needs
//! it and does not find it skips loudly; with `GAITOPT_REQUIRE_SHARED=1` (set by `.ci/run`) it fails instead,
//! naming itself and the path.

#![allow(dead_code)]

use std::path::{Path, PathBuf};

/// The repository root: the first ancestor of the crate's directory holding `Cargo.lock`.
fn repository_root() -> PathBuf {
    let here = Path::new(env!("CARGO_MANIFEST_DIR"));
    here.ancestors()
        .find(|d| d.join("Cargo.lock").is_file())
        .unwrap_or(here)
        .to_path_buf()
}

/// The shared data directory: `$GAITOPT_SHARED`, else `../shared` beside the repository root.
pub fn shared_dir() -> PathBuf {
    match std::env::var_os("GAITOPT_SHARED") {
        Some(p) => PathBuf::from(p),
        None => repository_root().join("../shared"),
    }
}

/// Whether a missing `../shared` fails the test (`GAITOPT_REQUIRE_SHARED=1`) instead of skipping it.
pub fn shared_required() -> bool {
    std::env::var_os("GAITOPT_REQUIRE_SHARED").is_some_and(|v| v == "1")
}

/// `rel` under the shared data directory if it exists; else `None` after a loud note that the calling test
/// (libtest names the thread after it) is skipped, or a panic naming the test and the path when
/// [`shared_required`].
pub fn shared_path(rel: &str) -> Option<PathBuf> {
    let thread = std::thread::current();
    let test = thread.name().unwrap_or("a test");
    let p = shared_dir().join(rel);
    if p.exists() {
        return Some(p);
    }
    if shared_required() {
        panic!(
            "{test}: needs the shared data {} (GAITOPT_REQUIRE_SHARED=1; set GAITOPT_SHARED or put ../shared \
             beside the repository)",
            p.display()
        );
    }
    eprintln!(
        "\n*** SKIPPED {test}: {} not found (set GAITOPT_SHARED; GAITOPT_REQUIRE_SHARED=1 makes this a \
         failure) ***\n",
        p.display()
    );
    None
}
