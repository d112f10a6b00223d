//! `gait walk OUT_DIR --cycles N`: the periodic plan of an output directory chained N times and replayed in
//! MuJoCo 2.2 with the soft floor and the feedback gains, under the disturbances of a `[disturbance]` file and
//! the flags; writes `OUT_DIR/walk.json` and `OUT_DIR/walk.csv` (crate `gait-validate`, module `walk`).

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;
use gait_optimizer::gait::foot::Side;
use gait_validate::Plan;
use gait_validate::walk::{Disturbance, FloorStep, Push, PushPhase, walk, walk_with};

use super::fsio::write_atomic;
use super::validate::load_configs;

/// The disturbance flags shared by `gait walk` (each overrides the `--disturbance` file's field).
#[derive(Debug, Args, Clone, Default)]
pub struct DisturbanceArgs {
    /// A `[disturbance]` table (TOML; see validate/src/walk.rs for its fields).
    #[arg(long)]
    pub disturbance: Option<PathBuf>,
    /// A push on the pelvis (N·s over 0.1 s), added to the file's.
    #[arg(long)]
    pub push_ns: Option<f64>,
    /// The push's direction in the walking frame (degrees; 0 forward, 90 left).
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    pub push_dir_deg: f64,
    /// The push's phase: mid_stance_r, mid_stance_l, double_support_r, double_support_l.
    #[arg(long)]
    pub push_phase: Option<String>,
    /// The push's start time (s from the walk's start), instead of a phase.
    #[arg(long)]
    pub push_time: Option<f64>,
    /// The cycle of `--push-phase` (1-based).
    #[arg(long, default_value_t = 1)]
    pub push_cycle: usize,
    /// The floor moved up (m; negative: down).
    #[arg(long, allow_hyphen_values = true)]
    pub floor_offset: Option<f64>,
    /// Contact friction coefficient.
    #[arg(long)]
    pub friction: Option<f64>,
    /// Contact time constant (s).
    #[arg(long)]
    pub time_constant: Option<f64>,
    /// Segment masses and inertias × this.
    #[arg(long)]
    pub mass_scale: Option<f64>,
    /// Torque noise (fraction of the planned torque).
    #[arg(long)]
    pub torque_noise: Option<f64>,
    /// Seed of the torque noise.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Control delay (MuJoCo steps).
    #[arg(long)]
    pub delay_steps: Option<usize>,
    /// A step under one foot (m above the floor; negative: down), where it lands in `--step-cycle`.
    #[arg(long, allow_hyphen_values = true)]
    pub step_height: Option<f64>,
    /// The foot of `--step-height`: right or left.
    #[arg(long, default_value = "right")]
    pub step_foot: String,
    /// The cycle of `--step-height`'s landing (1-based).
    #[arg(long, default_value_t = 2)]
    pub step_cycle: usize,
    /// Cross slope of the floor (degrees; positive lowers the left side).
    #[arg(long, allow_hyphen_values = true)]
    pub tilt_deg: Option<f64>,
}

impl DisturbanceArgs {
    /// The disturbance: the file's, then the flags over it.
    pub fn disturbance(&self) -> Result<Disturbance> {
        let mut d = match &self.disturbance {
            Some(p) => Disturbance::load(p)?,
            None => Disturbance::default(),
        };
        if let Some(i) = self.push_ns {
            let phase = match (&self.push_phase, self.push_time) {
                (Some(name), _) => Some(PushPhase::parse(name).ok_or_else(|| {
                    super::exit::bad_input(format!(
                        "--push-phase {name}: not a phase (mid_stance_r, mid_stance_l, double_support_r, \
                         double_support_l)"
                    ))
                })?),
                (None, Some(_)) => None,
                (None, None) => Some(PushPhase::MidStanceR),
            };
            d.push.push(Push {
                impulse_ns: i,
                direction_deg: self.push_dir_deg,
                time: if phase.is_some() {
                    None
                } else {
                    self.push_time
                },
                phase,
                cycle: self.push_cycle,
            });
        }
        if let Some(x) = self.floor_offset {
            d.floor_offset_m = x;
        }
        if let Some(x) = self.friction {
            d.friction = Some(x);
        }
        if let Some(x) = self.time_constant {
            d.time_constant = Some(x);
        }
        if let Some(x) = self.mass_scale {
            d.mass_scale = x;
        }
        if let Some(x) = self.torque_noise {
            d.torque_noise = x;
        }
        if let Some(x) = self.seed {
            d.seed = x;
        }
        if let Some(x) = self.delay_steps {
            d.delay_steps = x;
        }
        if let Some(h) = self.step_height {
            let foot = match self.step_foot.as_str() {
                "right" => Side::Right,
                "left" => Side::Left,
                other => {
                    return Err(super::exit::bad_input(format!(
                        "--step-foot {other}: not a foot (right, left)"
                    )));
                }
            };
            d.step = Some(FloorStep {
                foot,
                cycle: self.step_cycle,
                height_m: h,
            });
        }
        if let Some(x) = self.tilt_deg {
            d.tilt_deg = x;
        }
        Ok(d)
    }

    /// The name errors of the disturbance are labelled with.
    pub fn label(&self) -> String {
        self.disturbance.as_ref().map_or_else(
            || "command line".to_string(),
            |p| format!("{} (and the command line)", p.display()),
        )
    }
}

/// `gait walk`.
#[derive(Debug, Args)]
pub struct WalkArgs {
    /// The output directory of `gait optimize` (model.urdf, trajectory.csv, gains.bin).
    pub out_dir: PathBuf,
    /// Gait cycles to walk.
    #[arg(long, default_value_t = 10)]
    pub cycles: usize,
    /// Replay settings (TOML, see models/validation.toml); default: as compiled in.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// MuJoCo settings (TOML, see models/mujoco.toml); default: as compiled in.
    #[arg(long)]
    pub mujoco: Option<PathBuf>,
    /// Exit 0 after a fall (without it, a fall exits with code 4).
    #[arg(long)]
    pub allow_fall: bool,
    /// The disturbances.
    #[command(flatten)]
    pub dist: DisturbanceArgs,
    /// Receding-horizon control (`--mpc`): writes walk_mpc.json, walk_mpc.csv, mpc.json, mpc_timing.json.
    #[command(flatten)]
    pub mpc: super::mpc::MpcArgs,
}

fn opt(x: Option<f64>, scale: f64) -> String {
    x.map_or_else(|| "-".into(), |x| format!("{:.2}", x * scale))
}

/// Runs `gait walk`.
pub fn run(a: WalkArgs) -> Result<()> {
    if a.cycles == 0 || a.cycles > 1000 {
        return Err(super::exit::bad_input(format!(
            "--cycles {}: must be in 1..=1000",
            a.cycles
        )));
    }
    a.mpc.check_used()?;
    let (vcfg, mcfg) = load_configs(a.config.as_ref(), a.mujoco.as_ref())?;
    let dist = a.dist.disturbance()?;
    let mcfg_dist = dist.check(&a.dist.label(), &mcfg)?;
    let plan = Plan::load(&a.out_dir)?;
    let (w, json, csv) = if a.mpc.mpc {
        let s = a.mpc.settings()?;
        let mp = super::mpc::mpc_plan(&a.out_dir, &plan)?;
        let (control, shared) = super::mpc::controller(&mp, &s, a.cycles)?;
        let start = std::time::Instant::now();
        let w = super::mpc::on_threads(s.threads, || {
            walk_with(&plan, a.cycles, &vcfg, &mcfg_dist, &dist, &control)
        })??;
        let wall = start.elapsed().as_secs_f64();
        let policy = shared
            .lock()
            .map_err(|_| anyhow::anyhow!("the MPC panicked"))?;
        let t = super::mpc::write_reports(
            &a.out_dir,
            &s,
            policy.mpc.horizon_nodes(),
            policy.mpc.stats(),
            w.report.simulated_time,
            wall,
        )?;
        super::mpc::eprint_walk(&s, &policy.mpc, &t);
        (
            w,
            a.out_dir.join("walk_mpc.json"),
            a.out_dir.join("walk_mpc.csv"),
        )
    } else {
        (
            walk(&plan, a.cycles, &vcfg, &mcfg_dist, &dist)?,
            a.out_dir.join("walk.json"),
            a.out_dir.join("walk.csv"),
        )
    };
    write_atomic(&csv, w.csv().as_bytes())?;
    let text = serde_json::to_string_pretty(&w.report)? + "\n";
    if let Err(e) = write_atomic(&json, text.as_bytes()) {
        let _ = std::fs::remove_file(&csv);
        return Err(e).context("walk.json not written");
    }
    let r = &w.report;
    println!(
        "{:>5} {:>9} {:>8} {:>8} {:>9} {:>8} {:>9} {:>8} {:>7} {:>6} {:>7}",
        "cycle",
        "done",
        "CoM rms",
        "CoM max",
        "base rms",
        "dist m",
        "stride m",
        "width m",
        "landing",
        "slip",
        "GRF bw"
    );
    for c in &r.per_cycle {
        println!(
            "{:>5} {:>9} {:>8.2} {:>8.2} {:>9.2} {:>8.3} {:>9} {:>8} {:>7} {:>6.2} {:>7.2}",
            c.cycle,
            if c.completed {
                "yes".to_string()
            } else {
                c.fall_time
                    .map_or_else(|| "no".into(), |t| format!("fell {t:.2}"))
            },
            c.com_rms_cm,
            c.com_max_cm,
            c.base_rms_cm,
            c.distance_m,
            opt(c.stride_m, 1.0),
            opt(c.step_width_m, 1.0),
            opt(c.landing_max_cm, 1.0),
            c.stance_slip_cm,
            c.peak_grf_bw
        );
    }
    println!(
        "(cm unless marked; landing: largest heel or toe error at the cycle's landings; slip: largest stance slip)"
    );
    println!(
        "walked {:.2} m in {:.2} s: {} of {} cycles{}",
        r.distance_m,
        r.simulated_time,
        r.completed_cycles,
        r.cycles,
        r.fall_time
            .map_or_else(String::new, |t| format!(", fell at {t:.3} s"))
    );
    if let Some(d) = &r.departure {
        let others: Vec<String> = d
            .others
            .iter()
            .map(|(j, e)| format!("{j} {e:+.1}°"))
            .collect();
        println!(
            "left the plan at {:.3} s (cycle {}, node {}, phase {}, {}): {} {:+.1}° (then {}); foot heights \
             against the plan (heel_r, toe_r, heel_l, toe_l): {:+.1}, {:+.1}, {:+.1}, {:+.1} cm",
            d.time_s,
            d.cycle,
            d.cycle_node,
            d.phase,
            d.support,
            d.joint,
            d.error_deg,
            others.join(", "),
            d.feet_dz_cm[0],
            d.feet_dz_cm[1],
            d.feet_dz_cm[2],
            d.feet_dz_cm[3]
        );
    }
    eprintln!("wrote {} and {}", json.display(), csv.display());
    if r.fell && !a.allow_fall {
        return Err(super::exit::failure(
            super::exit::Code::NotFeasible,
            format!(
                "{}: fell at {:.3} s in cycle {} (exit code {}; --allow-fall reports it and exits 0)",
                a.out_dir.display(),
                r.fall_time.unwrap_or(f64::NAN),
                r.completed_cycles + 1,
                super::exit::Code::NotFeasible.value()
            ),
        ));
    }
    Ok(())
}
