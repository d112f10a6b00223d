//! `gait robustness OUT_DIR`: the steady-walking sweep and the push bisections of an output directory's plan
//! (crate `gait-validate`, module `robustness`); writes `OUT_DIR/robustness.json` and prints the tables.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Result;
use clap::Args;
use gait_validate::Plan;
use gait_validate::robustness::{DIRECTIONS, SweepSettings, robustness, robustness_with};
use gait_validate::walk::{DEPARTURE_DEG, PushPhase};

use super::fsio::write_atomic;
use super::validate::load_configs;

/// `gait robustness`.
#[derive(Debug, Args)]
pub struct RobustnessArgs {
    /// The output directory of `gait optimize` (model.urdf, trajectory.csv, gains.bin).
    pub out_dir: PathBuf,
    /// Cycles of each sweep case.
    #[arg(long, default_value_t = 10)]
    pub cycles: usize,
    /// Cycles of each push walk.
    #[arg(long, default_value_t = 4)]
    pub push_cycles: usize,
    /// The cycle pushed (1-based).
    #[arg(long, default_value_t = 2)]
    pub push_cycle: usize,
    /// Upper end of the push bisection (N·s).
    #[arg(long, default_value_t = 40.0)]
    pub push_max: f64,
    /// Bisection steps.
    #[arg(long, default_value_t = 6)]
    pub steps: usize,
    /// Seed of the torque-noise case.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Run the cases one after another (the report is the same bytes as a parallel run).
    #[arg(long)]
    pub serial: bool,
    /// Bisect the pushes at these phases only (comma-separated: mid_stance_r, mid_stance_l,
    /// double_support_r, double_support_l); default all four.
    #[arg(long, value_delimiter = ',')]
    pub phases: Vec<String>,
    /// Only the push bisection, no sweep case.
    #[arg(long)]
    pub pushes_only: bool,
    /// Replay settings (TOML, see models/validation.toml); default: as compiled in.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// MuJoCo settings (TOML, see models/mujoco.toml); default: as compiled in.
    #[arg(long)]
    pub mujoco: Option<PathBuf>,
    /// Every walk under the receding-horizon MPC (`--mpc`): writes robustness_mpc.json.
    #[command(flatten)]
    pub mpc: super::mpc::MpcArgs,
}

/// Runs `gait robustness`.
pub fn run(a: RobustnessArgs) -> Result<()> {
    let bad =
        |flag: &str, v: String, why: &str| super::exit::bad_input(format!("{flag} {v}: {why}"));
    if a.cycles == 0 || a.cycles > 1000 {
        return Err(bad("--cycles", a.cycles.to_string(), "must be in 1..=1000"));
    }
    if a.push_cycle == 0 || a.push_cycle > a.push_cycles {
        return Err(bad(
            "--push-cycle",
            a.push_cycle.to_string(),
            "must be in 1..=--push-cycles",
        ));
    }
    if !(a.push_max > 0.0 && a.push_max.is_finite()) {
        return Err(bad(
            "--push-max",
            a.push_max.to_string(),
            "must be positive",
        ));
    }
    if a.steps > 20 {
        return Err(bad("--steps", a.steps.to_string(), "at most 20"));
    }
    let mut phases = Vec::new();
    for name in &a.phases {
        let p = gait_validate::walk::PushPhase::parse(name).ok_or_else(|| {
            bad(
                "--phases",
                name.clone(),
                "not a phase (mid_stance_r, mid_stance_l, double_support_r, double_support_l)",
            )
        })?;
        if !phases.contains(&p) {
            phases.push(p);
        }
    }
    a.mpc.check_used()?;
    let (vcfg, mcfg) = load_configs(a.config.as_ref(), a.mujoco.as_ref())?;
    let plan = Plan::load(&a.out_dir)?;
    let s = SweepSettings {
        phases,
        pushes_only: a.pushes_only,
        cycles: a.cycles,
        push_cycles: a.push_cycles,
        push_cycle: a.push_cycle,
        push_max_ns: a.push_max,
        bisection_steps: a.steps,
        seed: a.seed,
    };
    let t = Instant::now();
    let (r, path) = if a.mpc.mpc {
        let ms = a.mpc.settings()?;
        let mp = super::mpc::mpc_plan(&a.out_dir, &plan)?;
        let most = a.cycles.max(a.push_cycles);
        let make = || {
            super::mpc::controller(&mp, &ms, most)
                .map(|c| c.0)
                .map_err(|e| gait_validate::ValidateError::Plan {
                    file: "mpc".into(),
                    message: format!("{e:#}"),
                })
        };
        let mut r = robustness_with(&plan, &vcfg, &mcfg, &s, !a.serial, &make)?;
        r.mpc = Some(ms.clone());
        (r, a.out_dir.join("robustness_mpc.json"))
    } else {
        (
            robustness(&plan, &vcfg, &mcfg, &s, !a.serial)?,
            a.out_dir.join("robustness.json"),
        )
    };
    let elapsed = t.elapsed().as_secs_f64();
    write_atomic(&path, (serde_json::to_string_pretty(&r)? + "\n").as_bytes())?;
    println!(
        "{:<24} {:>8} {:>7} {:>8} {:>8} {:>7}  first joint off the plan by {DEPARTURE_DEG}°",
        "case", "survived", "cycles", "CoM rms", "landing", "slip"
    );
    for c in &r.sweep {
        println!(
            "{:<24} {:>8} {:>7} {:>8.2} {:>8} {:>7.2}  {}",
            c.name,
            if c.survived {
                "yes".to_string()
            } else {
                format!("fell {:.2}", c.fall_time.unwrap_or(f64::NAN))
            },
            c.completed_cycles,
            c.worst_com_rms_cm,
            c.landing_max_cm
                .map_or_else(|| "-".into(), |x| format!("{x:.2}")),
            c.stance_slip_cm,
            c.departure
                .as_ref()
                .map_or_else(|| "-".into(), |d| d.to_string())
        );
    }
    println!(
        "largest push survived (N·s, 0.1 s on the pelvis, cycle {}):",
        s.push_cycle
    );
    print!("{:<18}", "phase");
    for (d, _) in DIRECTIONS {
        print!(" {d:>9}");
    }
    println!();
    for p in PushPhase::ALL {
        print!("{:<18}", p.name());
        for (d, _) in DIRECTIONS {
            let x = r
                .pushes
                .iter()
                .find(|t| t.phase == p && t.direction == d)
                .map(|t| t.label(""))
                .unwrap_or_default();
            print!(" {x:>9}");
        }
        println!();
    }
    if let Some(m) = &r.mpc {
        eprintln!("MPC: {m}");
    }
    eprintln!(
        "{} walks in {elapsed:.1} s ({}); wrote {}",
        r.cases_run,
        if a.serial { "serial" } else { "parallel" },
        path.display()
    );
    Ok(())
}
