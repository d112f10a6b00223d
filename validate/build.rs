//! Generates the raw bindings to MuJoCo 2.2.2 with bindgen from `<mujoco/mujoco.h>` and links `libmujoco`.
//!
//! Environment overrides (for a MuJoCo outside the default search paths, e.g. a home-built one):
//! - `MUJOCO_INCLUDE_DIR`: the directory that contains `mujoco/mujoco.h` (default: the compiler's default include
//!   path, where Debian's `libmujoco-dev` puts it);
//! - `MUJOCO_LIB_DIR`: the directory that contains `libmujoco.so` (default: the linker's default path).

use std::env;
use std::path::PathBuf;

fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    println!("cargo:rerun-if-changed=wrapper.h");
    println!("cargo:rerun-if-env-changed=MUJOCO_INCLUDE_DIR");
    println!("cargo:rerun-if-env-changed=MUJOCO_LIB_DIR");

    if let Ok(dir) = env::var("MUJOCO_LIB_DIR") {
        println!("cargo:rustc-link-search=native={dir}");
    }
    println!("cargo:rustc-link-lib=dylib=mujoco");

    let mut builder = bindgen::Builder::default()
        .header("wrapper.h")
        .allowlist_function("mj.*")
        .allowlist_type("mj.*")
        .allowlist_var("mj.*")
        .prepend_enum_name(false)
        .layout_tests(true)
        .derive_default(true)
        .parse_callbacks(Box::new(bindgen::CargoCallbacks::new()));
    if let Ok(dir) = env::var("MUJOCO_INCLUDE_DIR") {
        builder = builder.clang_arg(format!("-I{dir}"));
    }
    let bindings = match builder.generate() {
        Ok(b) => b,
        Err(e) => {
            eprintln!(
                "gait-validate: bindgen could not read <mujoco/mujoco.h> ({e}). Install MuJoCo 2.2.2 \
                 (`make deps`: libmujoco-dev libclang-dev) or set MUJOCO_INCLUDE_DIR."
            );
            std::process::exit(1);
        }
    };
    let out = PathBuf::from(env::var("OUT_DIR").expect("cargo sets OUT_DIR")).join("bindings.rs");
    if let Err(e) = bindings.write_to_file(&out) {
        eprintln!("gait-validate: cannot write {}: {e}", out.display());
        std::process::exit(1);
    }
}
