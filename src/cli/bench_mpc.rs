//! `gait bench mpc OUT_DIR`: the tick time of the receding-horizon controller (`gait walk --mpc`) walking an
//! output directory's periodic plan in MuJoCo, for each thread count asked: median, p90, p99 and max of a
//! tick's solve, and the loop's real-time factor (MuJoCo and the control included), with the load average.
//! A measurement, not a test: run it in release, and read the load beside every figure.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Result;
use clap::Args;
use gait_validate::Plan;
use gait_validate::walk::{Disturbance, walk_with};

use super::validate::load_configs;

/// `gait bench mpc`.
#[derive(Debug, Args)]
pub struct MpcBenchArgs {
    /// The output directory of `gait optimize --preset walking` (s01 for the figures).
    pub out_dir: PathBuf,
    /// Cycles walked per thread count.
    #[arg(long, default_value_t = 2)]
    pub cycles: usize,
    /// Thread counts to time.
    #[arg(long, default_value = "1,2", value_delimiter = ',')]
    pub threads: Vec<usize>,
    /// MPC horizon (s).
    #[arg(long, default_value_t = 0.5)]
    pub horizon: f64,
    /// MPC rate (Hz).
    #[arg(long, default_value_t = 100.0)]
    pub rate: f64,
    /// Box-FDDP iterations per tick.
    #[arg(long, default_value_t = 1)]
    pub iters: usize,
    /// The window's head: at least this span (s; default 0.2) of the plan's own nodes (refused with `--coarse 1`).
    #[arg(long, value_name = "S")]
    pub fine: Option<f64>,
    /// Plan nodes per coarse node after the head (2..=10; 1: every node the plan's), as `gait walk --mpc-coarse`.
    #[arg(long, value_name = "C", default_value_t = super::mpc::DEFAULT_COARSE)]
    pub coarse: usize,
    /// Keep the coarse nodes' integration error at the plan (no drift correction).
    #[arg(long)]
    pub coarse_plain: bool,
    /// Move the coming footholds with the CoM's velocity error, as `gait walk --mpc-step`.
    #[arg(long)]
    pub step: bool,
    /// Start each tick's warm start at the measured state, as `gait walk --mpc-measured-start`.
    #[arg(long)]
    pub measured_start: bool,
    /// Keep the plan's gains as solved, as `gait walk --mpc-signed-gains`.
    #[arg(long)]
    pub signed_gains: bool,
}

/// Runs `gait bench mpc`.
pub fn run(a: &MpcBenchArgs) -> Result<()> {
    if a.cycles == 0 || a.cycles > 100 {
        return Err(super::exit::bad_input(format!(
            "--cycles {}: must be in 1..=100",
            a.cycles
        )));
    }
    let (vcfg, mcfg) = load_configs(None, None)?;
    let plan = Plan::load(&a.out_dir)?;
    let mp = super::mpc::mpc_plan(&a.out_dir, &plan)?;
    let dist = Disturbance::default();
    let mcfg = dist.check("bench", &mcfg)?;
    println!(
        "{:>7} {:>6} {:>6} {:>9} {:>9} {:>9} {:>9} {:>9} {:>8} {:>16}",
        "threads",
        "nodes",
        "ticks",
        "median ms",
        "p90 ms",
        "p99 ms",
        "max ms",
        "mean ms",
        "RTF",
        "load 1/5/15"
    );
    let mixed = super::mpc::mixed_window(a.fine, a.coarse, a.coarse_plain, "")?;
    for &threads in &a.threads {
        let args = super::mpc::MpcArgs {
            mpc: true,
            horizon: a.horizon,
            rate: a.rate,
            iters: a.iters,
            latency: false,
            mpc_threads: threads,
            mpc_anchor_feet: false,
            mpc_plan_contacts: false,
            mpc_plan_costate: false,
            mpc_window_gains: false,
            mpc_fine: None,
            mpc_coarse: 1,
            mpc_coarse_plain: false,
            mpc_terrain: false,
            mpc_step: a.step,
            mpc_step_gain: None,
            mpc_step_outward: None,
            mpc_step_inward: None,
            mpc_step_forward: None,
            mpc_measured_start: a.measured_start,
            mpc_signed_gains: a.signed_gains,
        };
        let mut s = args.settings()?;
        s.mixed = mixed;
        s.check("command line")
            .map_err(|e| super::exit::bad_input(format!("--{e}")))?;
        let (control, shared) = super::mpc::controller(&mp, &s, a.cycles)?;
        let start = Instant::now();
        let w = super::mpc::on_threads(threads, || {
            walk_with(&plan, a.cycles, &vcfg, &mcfg, &dist, &control)
        })??;
        let wall = start.elapsed().as_secs_f64();
        let policy = shared
            .lock()
            .map_err(|_| anyhow::anyhow!("the MPC panicked"))?;
        let t = super::mpc::timing(policy.mpc.stats(), w.report.simulated_time, wall, threads);
        println!(
            "{:>7} {:>6} {:>6} {:>9.2} {:>9.2} {:>9.2} {:>9.2} {:>9.2} {:>8.3} {:>16}",
            threads,
            policy.mpc.horizon_nodes(),
            policy.mpc.stats().ticks.len(),
            t.tick_ms[0],
            t.tick_ms[1],
            t.tick_ms[2],
            t.tick_ms[3],
            t.mean_ms,
            t.real_time_factor,
            t.load_text()
        );
        if w.report.fell {
            eprintln!(
                "note: the walk fell at {:.3} s (the figures cover the ticks before)",
                w.report.fall_time.unwrap_or(f64::NAN)
            );
        }
    }
    let window = match mixed {
        None => "the plan's nodes".to_string(),
        Some(m) => format!(
            "mixed: ≥ {} s of the plan's nodes, then {} plan nodes per node{}",
            m.fine_s,
            m.coarse,
            if m.plain { ", no drift" } else { "" }
        ),
    };
    println!(
        "(H = {} s, {} Hz, {} iteration(s) per tick, {} cycle(s), {window}; RTF: simulated over wall time, \
         MuJoCo included)",
        a.horizon, a.rate, a.iters, a.cycles
    );
    Ok(())
}
