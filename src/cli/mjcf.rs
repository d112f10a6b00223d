//! `gait mjcf MODEL.urdf --out model.xml`: the MuJoCo 2.2 MJCF of a URDF model (crate `gait-mjcf`), loaded in
//! MuJoCo before it is written, optionally verified against the optimizer (`--verify`, crate `gait-validate`).

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;
use gait_mjcf::{MujocoConfig, config::DEFAULT_CONFIG_NAME, to_mjcf};
use gait_optimizer::multibody::Model;
use gait_validate::{check_dynamics, load_export, take_warnings, time_steps};

use super::fsio::write_atomic;

/// Tolerance of `--verify` on the relative mass-matrix and bias-force errors and the CoM/site errors (m).
const VERIFY_TOL: f64 = 1e-9;

/// `gait mjcf`.
#[derive(Debug, Args)]
pub struct MjcfArgs {
    /// The URDF model (as written by `gait model build`).
    pub urdf: PathBuf,
    /// Where to write the MJCF (written atomically, only if MuJoCo 2.2.2 loads it without warnings).
    #[arg(long)]
    pub out: PathBuf,
    /// MuJoCo settings (TOML, see models/mujoco.toml); default: models/mujoco.toml as compiled in.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Also compare MuJoCo's mass matrix, bias forces, CoM and sites with the optimizer's at random states (fail
    /// above 1e-9) and time mj_step from the standing pose.
    #[arg(long)]
    pub verify: bool,
    /// Number of random states of --verify.
    #[arg(long, default_value_t = 20, requires = "verify")]
    pub states: usize,
}

/// Runs `gait mjcf`.
pub fn run(a: MjcfArgs) -> Result<()> {
    let cfg = match &a.config {
        Some(p) => MujocoConfig::load(p)?,
        None => MujocoConfig::default(),
    };
    let model = Model::from_urdf_file(&a.urdf)?;
    let settings = a
        .config
        .as_ref()
        .map_or(DEFAULT_CONFIG_NAME.to_string(), |p| p.display().to_string());
    let export = to_mjcf(&model, &cfg).with_context(|| {
        format!(
            "{}: cannot export with the settings {settings}",
            a.urdf.display()
        )
    })?;
    // Refuse to write what MuJoCo would not load cleanly.
    let (mj, warnings, patched) = load_export(&export.xml)
        .context("internal error: MuJoCo 2.2.2 refuses the written MJCF")?;
    anyhow::ensure!(
        warnings.is_empty(),
        "internal error: MuJoCo 2.2.2 warns about the written MJCF: {}",
        warnings.join("; ")
    );
    if a.verify {
        let r = check_dynamics(&model, &mj, a.states, 1)?;
        eprintln!(
            "verify ({} random states): M rel {:.2e} (abs {:.2e}), bias rel {:.2e} (abs {:.2e} N·m), CoM {:.2e} m, \
             {} sites {:.2e} m / {:.2e} rad, q/v round trip {:.2e}, mass {:.2e} kg; naive bias conversion Tᵀb \
             would be off by {:.2e} rel",
            r.states,
            r.mass_matrix_rel,
            r.mass_matrix_abs,
            r.bias_rel,
            r.bias_abs,
            r.com_abs,
            r.sites,
            r.site_abs,
            r.site_rot_abs,
            r.roundtrip_abs,
            r.mass_abs,
            r.bias_rel_without_offset
        );
        let worst = r
            .mass_matrix_rel
            .max(r.bias_rel)
            .max(r.com_abs)
            .max(r.site_abs)
            .max(r.site_rot_abs);
        anyhow::ensure!(
            worst <= VERIFY_TOL,
            "MuJoCo and the optimizer disagree by {worst:.3e} (> {VERIFY_TOL:e}); nothing written"
        );
        let t = time_steps(&mj, 0.5, 5)?;
        let stages: Vec<String> = t
            .stages
            .iter()
            .filter(|(n, _)| ["position", "velocity", "constraint", "acceleration"].contains(n))
            .map(|(n, us)| format!("{n} {us:.1}"))
            .collect();
        eprintln!(
            "mj_step: {:.1} µs at dt = {} s ({:.0}× real time; {}), {} steps from the standing neutral pose, \
             {:.1} contacts on average, warnings {:?}",
            t.us_per_step,
            t.timestep,
            t.realtime_factor,
            stages.join(", "),
            t.steps,
            t.mean_contacts,
            t.warnings
        );
        let w = take_warnings();
        anyhow::ensure!(
            w.is_empty(),
            "MuJoCo warned while simulating: {}",
            w.join("; ")
        );
    }
    write_atomic(&a.out, export.xml.as_bytes())?;
    eprintln!(
        "wrote {}: {} bodies, {} hinges, {} motors, {:.3} kg, pelvis at {:.4} m in qpos0; settings {}{}",
        a.out.display(),
        export.bodies.len(),
        model.nu(),
        mj.nu(),
        model.total_mass(),
        export.standing_height,
        a.config
            .as_ref()
            .map(|p| p.display().to_string())
            .unwrap_or_else(|| DEFAULT_CONFIG_NAME.to_string()),
        if patched.is_empty() {
            String::new()
        } else {
            format!(
                "; exact inertias written into the compiled model for {} (MuJoCo's compiler refuses them)",
                patched.join(", ")
            )
        }
    );
    Ok(())
}
