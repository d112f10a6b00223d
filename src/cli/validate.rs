//! `gait validate OUT_DIR`: replays the optimized gait of an output directory (`model.urdf`, `trajectory.csv`,
//! `gains.bin`) in MuJoCo 2.2 — open loop, closed loop with the gains, joint PD, and the attribution runs — and
//! writes `OUT_DIR/feasibility.json` and `OUT_DIR/replay_closed_loop.csv` (crate `gait-validate`).

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;
use gait_mjcf::{MujocoConfig, config::DEFAULT_CONFIG_NAME};
use gait_validate::config::DEFAULT_VALIDATION_NAME;
use gait_validate::{Plan, ValidationConfig, validate};

use super::fsio::OutputSet;
use gait_optimizer::outputs::{OPTIMIZE_MANIFEST, VALIDATE_MANIFEST};

/// `gait validate`.
#[derive(Debug, Args)]
pub struct ValidateArgs {
    /// The output directory of `gait optimize` (model.urdf, trajectory.csv, gains.bin).
    pub out_dir: PathBuf,
    /// Replay settings and verdict thresholds (TOML, see models/validation.toml); default: models/validation.toml
    /// as compiled in.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// MuJoCo settings (TOML, see models/mujoco.toml); default: models/mujoco.toml as compiled in.
    #[arg(long)]
    pub mujoco: Option<PathBuf>,
    /// Report a not-feasible verdict but exit 0 (without it, such a verdict exits with code 4).
    #[arg(long)]
    pub allow_infeasible: bool,
}

fn fmt_opt(x: Option<f64>) -> String {
    x.map_or_else(|| "-".into(), |x| format!("{x:.2}"))
}

/// The replay settings and the MuJoCo settings: the files given, else the built-in defaults.
pub fn load_configs(
    config: Option<&PathBuf>,
    mujoco: Option<&PathBuf>,
) -> Result<(ValidationConfig, MujocoConfig)> {
    let vcfg = match config {
        Some(p) => ValidationConfig::load(p)?,
        None => ValidationConfig::default(),
    };
    let mcfg = match mujoco {
        Some(p) => MujocoConfig::load(p)?,
        None => MujocoConfig::default(),
    };
    // MuJoCo silently raises a contact time constant below 2 × timestep (the stiff run would equal a softer
    // one); models/mujoco.toml's solref already refuses it, the stiff run's time constant likewise.
    let tc = vcfg.attribution.stiff_time_constant;
    if tc < 2.0 * mcfg.timestep {
        return Err(super::exit::bad_input(format!(
            "{}: attribution.stiff_time_constant = {tc} s is below 2 × timestep = {} s of {} (MuJoCo would \
             silently raise it)",
            config.map_or_else(
                || DEFAULT_VALIDATION_NAME.to_string(),
                |p| p.display().to_string()
            ),
            2.0 * mcfg.timestep,
            mujoco.map_or_else(
                || DEFAULT_CONFIG_NAME.to_string(),
                |p| p.display().to_string()
            ),
        )));
    }
    Ok((vcfg, mcfg))
}

/// Runs `gait validate`.
pub fn run(a: ValidateArgs) -> Result<()> {
    let (vcfg, mcfg) = load_configs(a.config.as_ref(), a.mujoco.as_ref())?;
    let names = (
        a.config.as_ref().map_or_else(
            || DEFAULT_VALIDATION_NAME.to_string(),
            |p| p.display().to_string(),
        ),
        a.mujoco.as_ref().map_or_else(
            || DEFAULT_CONFIG_NAME.to_string(),
            |p| p.display().to_string(),
        ),
    );
    let plan = Plan::load(&a.out_dir)?;
    // The files read are whole; they must also be one complete set of `gait optimize`, for the body in it.
    gait_optimizer::outputs::check_plan_set(&a.out_dir)?;
    let v = validate(&plan, &vcfg, &mcfg, (&names.0, &names.1)).with_context(|| {
        format!(
            "{}: replay with the settings of {} and {}",
            a.out_dir.display(),
            names.0,
            names.1
        )
    })?;
    // Everything is computed: the time series and the report are written as one set, its manifest last, made
    // from the plan's set as it is now.
    let csv = a.out_dir.join("replay_closed_loop.csv");
    let json = a.out_dir.join("feasibility.json");
    let manifest = a.out_dir.join(OPTIMIZE_MANIFEST);
    let plan_sha = std::fs::read(&manifest)
        .map(|b| gait_optimizer::outputs::sha256_hex(&b))
        .with_context(|| format!("{}: cannot read", manifest.display()))?;
    let mut set = OutputSet::new(&a.out_dir, VALIDATE_MANIFEST, "gait validate");
    set.add(
        "replay_closed_loop.csv",
        v.closed_loop_csv.clone().into_bytes(),
    );
    set.add("feasibility.json", v.json().into_bytes());
    set.made_from(OPTIMIZE_MANIFEST, plan_sha);
    set.commit()
        .with_context(|| format!("{}: feasibility.json not written", a.out_dir.display()))?;
    let r = &v.report;
    let pc = &r.plan_check;
    println!(
        "plan check: {} (height error ≤ {:.1} mm, flat-foot tilt ≤ {} deg, friction ratio ≤ {} (μ {}), min f_z {} N)",
        if pc.ok { "ok" } else { "FAILED" },
        pc.max_height_error_mm,
        fmt_opt(pc.max_tilt_deg),
        fmt_opt(pc.max_friction_ratio),
        pc.mu,
        fmt_opt(pc.min_fz_n)
    );
    for s in pc.violations.iter().take(5) {
        println!("  {s}");
    }
    let cc = &r.cop_check;
    println!(
        "CoP check: {} (flat-foot centre of pressure vs the MuJoCo foot, smallest margin: {})",
        if cc.ok { "ok" } else { "FAILED" },
        cc.contacts
            .iter()
            .map(|c| format!("{} {}", c.frame, fmt_opt(c.min_margin_mm)))
            .collect::<Vec<_>>()
            .join(", ")
    );
    for s in cc.violations.iter().take(3) {
        println!("  {s}");
    }
    println!(
        "{:<28} {:>5} {:>7} {:>8} {:>8} {:>8} {:>9} {:>8} {:>8} {:>8} {:>7} {:>6}",
        "mode",
        "fell",
        "at (s)",
        "CoM rms",
        "CoM max",
        "≤5cm (s)",
        "joint rms",
        "swing",
        "landing",
        "slip",
        "pen mm",
        "sat %"
    );
    for (name, m) in &r.modes {
        println!(
            "{:<28} {:>5} {:>7} {:>8.2} {:>8.2} {:>8.3} {:>9.2} {:>8} {:>8} {:>8.2} {:>7.2} {:>6.1}",
            name,
            if m.fell { "yes" } else { "no" },
            m.fall_time
                .map_or_else(|| "-".into(), |t| format!("{t:.3}")),
            m.com_rms_cm,
            m.com_max_cm,
            m.time_within_5cm,
            m.joint_rms_deg,
            fmt_opt(m.swing_foot_rms_cm),
            fmt_opt(m.landing_max_cm),
            m.stance_slip_cm,
            m.max_penetration_mm,
            100.0 * m.saturation_fraction
        );
    }
    println!(
        "(cm and deg; swing: swing-foot RMS, '-' when no foot swings; landing: largest heel or toe error where a \
         foot lands, '-' when none is reached)"
    );
    println!("attribution: {}", r.attribution.reading);
    println!(
        "mj_step {:.1} µs at dt = {} s ({:.0}× real time)",
        r.mj_step_us, r.settings.timestep, r.realtime_factor
    );
    println!(
        "verdict: {}{}",
        r.verdict,
        if r.verdict_reasons.is_empty() {
            String::new()
        } else {
            format!(" ({})", r.verdict_reasons.join("; "))
        }
    );
    eprintln!("wrote {} and {}", json.display(), csv.display());
    if r.verdict != gait_optimizer::outputs::Verdict::Feasible && !a.allow_infeasible {
        return Err(super::exit::failure(
            super::exit::Code::NotFeasible,
            format!(
                "{}: verdict {} (exit code {}; --allow-infeasible reports it and exits 0)",
                a.out_dir.display(),
                r.verdict,
                super::exit::Code::NotFeasible.value()
            ),
        ));
    }
    Ok(())
}
