//! The receding-horizon controller of `gait walk --mpc` and `gait robustness --mpc` (crate `gait-validate`,
//! module `mpc`): the plan's gait problem rebuilt from its output directory (`problem.json`: subject, pattern,
//! configuration, torque limits), checked against the plan, and the controller's files (`mpc.json`, the
//! deterministic figures per tick; `mpc_timing.json`, the wall times).

use std::path::Path;
use std::sync::{Arc, Mutex};

use anyhow::{Context, Result};
use clap::Args;
use gait_optimizer::gait::pattern::TimeScaling;
use gait_optimizer::gait::problem::{GaitProblem, build_gait_problem};
use gait_optimizer::outputs::ProblemRecord;
use gait_validate::Plan;
use gait_validate::mpc::{
    Feedback, MixedWindow, Mpc, MpcPlan, MpcPolicy, MpcSettings, MpcStats, StepAdjust, TickRecord,
    percentiles,
};
use gait_validate::replay::{Control, SharedPolicy};
use nalgebra::DVector;
use serde::Serialize;

use super::fsio::write_atomic;

/// The MPC flags of `gait walk` and `gait robustness`.
#[derive(Debug, Args, Clone)]
pub struct MpcArgs {
    /// Replan with receding-horizon Box-FDDP instead of the plan's gains alone.
    #[arg(long)]
    pub mpc: bool,
    /// MPC horizon (s).
    #[arg(long, default_value_t = 0.5)]
    pub horizon: f64,
    /// MPC control rate (Hz).
    #[arg(long, default_value_t = 100.0)]
    pub rate: f64,
    /// Box-FDDP iterations per MPC tick.
    #[arg(long, default_value_t = 1)]
    pub iters: usize,
    /// Apply each tick's solution one tick late (a controller that needs a tick to solve).
    #[arg(long)]
    pub latency: bool,
    /// Threads of the MPC's node-parallel evaluation.
    #[arg(long, default_value_t = 1)]
    pub mpc_threads: usize,
    /// Move the measured state horizontally onto the plan's stance contacts before each solve.
    #[arg(long)]
    pub mpc_anchor_feet: bool,
    /// Keep the plan's contact references in the MPC window (by default a stance that has landed is held
    /// where its foot was measured at landing).
    #[arg(long)]
    pub mpc_plan_contacts: bool,
    /// Keep the plan's costates in the MPC window (its nodes' own costs, the cost-to-go's gradient at the
    /// window's end): the formulation before the tilted windows, kept for comparison.
    #[arg(long)]
    pub mpc_plan_costate: bool,
    /// Feed back with each MPC window's own Riccati gains between ticks instead of the plan's periodic gains.
    #[arg(long)]
    pub mpc_window_gains: bool,
    /// The MPC window's head: this many seconds (at least; default 0.2) of the plan's own nodes, before the
    /// coarse nodes of `--mpc-coarse` (refused with `--mpc-coarse 1`).
    #[arg(long, value_name = "S")]
    pub mpc_fine: Option<f64>,
    /// Plan nodes per coarse node after the window's head (2..=10; 1: every node of the window the plan's).
    #[arg(long, value_name = "C", default_value_t = DEFAULT_COARSE)]
    pub mpc_coarse: usize,
    /// Keep the coarse nodes' integration error at the plan (no drift correction), for comparison.
    #[arg(long)]
    pub mpc_coarse_plain: bool,
    /// Tell the MPC the walk's floor heights (its offset and a step's patch), as a robot that perceives the
    /// floor would know them: its window's contacts and foot-height costs see them (needs --mpc).
    #[arg(long)]
    pub mpc_terrain: bool,
    /// Move the MPC window's coming footholds with the CoM's velocity error (a capture-point offset,
    /// clamped), as a pushed walker steps (needs --mpc).
    #[arg(long)]
    pub mpc_step: bool,
    /// The foothold adjustment's gain on the capture-point offset (default 1; needs --mpc-step).
    #[arg(long, value_name = "G")]
    pub mpc_step_gain: Option<f64>,
    /// The largest lateral foothold shift away from the other foot, m (default 0.15; needs --mpc-step).
    #[arg(long, value_name = "M")]
    pub mpc_step_outward: Option<f64>,
    /// The largest lateral foothold shift towards the other foot, m (default 0.05; needs --mpc-step).
    #[arg(long, value_name = "M")]
    pub mpc_step_inward: Option<f64>,
    /// The largest foothold shift forward or back, m (default 0.05; 0: sideways only; needs --mpc-step).
    #[arg(long, value_name = "M")]
    pub mpc_step_forward: Option<f64>,
    /// Start each MPC tick's warm start at the measured state instead of the shifted solution's first state
    /// (with --mpc-step: more pushes survived at one iteration per tick; undisturbed tracking less close).
    #[arg(long)]
    pub mpc_measured_start: bool,
    /// Feed back with the plan's gains as solved, the stance joints' anti-restoring own stiffness and damping
    /// included (the MPC's law before 2026-12-25). By default every joint's own terms are floored at zero,
    /// which survives more pushes at the same tick cost (docs/notes/session-25.md).
    #[arg(long)]
    pub mpc_signed_gains: bool,
}

/// The default head of a mixed window (s): twenty of the plan's 10 ms nodes; shorter heads survive fewer
/// sideways pushes (docs/notes/mpcmix.md).
pub const DEFAULT_FINE_S: f64 = 0.2;

/// The default plan nodes per coarse node of the MPC window: as robust as the plan's own nodes on the nine
/// subjects, and real time on one core (docs/notes/mpcmix.md).
pub const DEFAULT_COARSE: usize = 2;

/// The mixed window of `--mpc-fine`, `--mpc-coarse`, `--mpc-coarse-plain` (`None` with `--mpc-coarse 1`: every
/// node the plan's); a fine span or the plain flag without coarse nodes is refused.
pub fn mixed_window(
    fine: Option<f64>,
    coarse: usize,
    plain: bool,
    flag: &str,
) -> Result<Option<MixedWindow>> {
    match coarse {
        1 => {
            if let Some(f) = fine {
                return Err(super::exit::bad_input(format!(
                    "--{flag}fine {f}: needs --{flag}coarse C with C ≥ 2 (plan nodes per coarse node), not 1"
                )));
            }
            if plain {
                return Err(super::exit::bad_input(format!(
                    "--{flag}coarse-plain: needs --{flag}coarse C with C ≥ 2, not 1"
                )));
            }
            Ok(None)
        }
        c => Ok(Some(MixedWindow {
            fine_s: fine.unwrap_or(DEFAULT_FINE_S),
            coarse: c,
            plain,
        })),
    }
}

impl MpcArgs {
    /// Refuses the MPC's flags without `--mpc` (they would be silently ignored).
    pub fn check_used(&self) -> Result<()> {
        if self.mpc_terrain && !self.mpc {
            return Err(super::exit::bad_input(
                "--mpc-terrain: tells the MPC the floor, needs --mpc (the plan's gains alone know no floor)"
                    .to_string(),
            ));
        }
        if self.mpc_step && !self.mpc {
            return Err(super::exit::bad_input(
                "--mpc-step: moves the MPC window's footholds, needs --mpc (the plan's gains alone have none)"
                    .to_string(),
            ));
        }
        if self.mpc_measured_start && !self.mpc {
            return Err(super::exit::bad_input(
                "--mpc-measured-start: sets the MPC's warm start, needs --mpc".to_string(),
            ));
        }
        if self.mpc_signed_gains && !self.mpc {
            return Err(super::exit::bad_input(
                "--mpc-signed-gains: sets the MPC's feedback gains, needs --mpc (the plan's gains alone are \
                 gains.bin, as written)"
                    .to_string(),
            ));
        }
        if self.mpc_signed_gains && self.mpc_window_gains {
            return Err(super::exit::bad_input(
                "--mpc-signed-gains: keeps the plan's gains as solved, not with --mpc-window-gains, which \
                 applies the window's own"
                    .to_string(),
            ));
        }
        for (flag, v) in [
            ("mpc-step-gain", self.mpc_step_gain),
            ("mpc-step-outward", self.mpc_step_outward),
            ("mpc-step-inward", self.mpc_step_inward),
            ("mpc-step-forward", self.mpc_step_forward),
        ] {
            if let Some(v) = v
                && !self.mpc_step
            {
                return Err(super::exit::bad_input(format!(
                    "--{flag} {v}: sets the foothold adjustment, needs --mpc-step"
                )));
            }
        }
        Ok(())
    }

    /// The foothold adjustment of `--mpc-step` and its gain and clamps (`None` without it).
    fn step(&self) -> Option<StepAdjust> {
        let d = StepAdjust::default();
        self.mpc_step.then(|| StepAdjust {
            gain: self.mpc_step_gain.unwrap_or(d.gain),
            outward_m: self.mpc_step_outward.unwrap_or(d.outward_m),
            inward_m: self.mpc_step_inward.unwrap_or(d.inward_m),
            forward_m: self.mpc_step_forward.unwrap_or(d.forward_m),
        })
    }

    /// The feedback law of `--mpc-window-gains` and `--mpc-signed-gains` (refused together by `check`).
    fn feedback(&self) -> Feedback {
        if self.mpc_window_gains {
            Feedback::Window
        } else if self.mpc_signed_gains {
            Feedback::PlanSigned
        } else {
            Feedback::PlanFloored
        }
    }

    /// The settings, checked.
    pub fn settings(&self) -> Result<MpcSettings> {
        let s = MpcSettings {
            horizon_s: self.horizon,
            rate_hz: self.rate,
            iters: self.iters,
            latency: self.latency,
            threads: self.mpc_threads,
            anchor_feet: self.mpc_anchor_feet,
            plan_contacts: self.mpc_plan_contacts,
            recalc_all: false,
            plan_costate: self.mpc_plan_costate,
            feedback: self.feedback(),
            mixed: mixed_window(
                self.mpc_fine,
                self.mpc_coarse,
                self.mpc_coarse_plain,
                "mpc-",
            )?,
            terrain: self.mpc_terrain,
            step: self.step(),
            measured_start: self.mpc_measured_start,
        };
        s.check("command line")
            .map_err(|e| super::exit::bad_input(format!("--{e}")))?;
        Ok(s)
    }
}

/// The plan's problem rebuilt from `dir/problem.json` (read as [`ProblemRecord`]: a malformed file is refused
/// with exit 2, naming the file and the field) and checked against the plan (node count, node steps, initial
/// state; exit 6 on a mismatch), with the plan's states `x_0..x_N`.
pub fn rebuild_problem(dir: &Path, plan: &Plan) -> Result<(GaitProblem, Vec<DVector<f64>>)> {
    let file = dir.join("problem.json");
    let name = file.display().to_string();
    let text = std::fs::read_to_string(&file).with_context(|| format!("{name}: cannot read"))?;
    let rec: ProblemRecord = gait_optimizer::outputs::from_json_str(&text, &name)
        .map_err(|e| super::exit::bad_input(e.to_string()))?;
    let config = rec.config;
    let id = rec.subject;
    let (subject, _) = super::inputs::group()?
        .into_iter()
        .find(|(s, _)| s.id == id)
        .ok_or_else(|| {
            super::exit::bad_input(format!(
                "{name}: subject = {id}: not a built-in subject (s01–s09); --mpc rebuilds the problem of the \
                 built-in subjects only"
            ))
        })?;
    let (pattern, gait_name) = super::inputs::gait_pattern(None)?;
    if rec.pattern != pattern.meta.name {
        return Err(super::exit::bad_input(format!(
            "{name}: pattern = {}: --mpc rebuilds the problem of the built-in gait ({}) only",
            rec.pattern, pattern.meta.name
        )));
    }
    let mut scaled = pattern.scaled_to(&subject, TimeScaling::Froude)?;
    // A plan of `gait optimize --speed`: the pattern scaled to that speed, as the optimizer did.
    if let Some(sp) = &rec.speed {
        scaled = scaled
            .at_speed(sp.target_m_s, "problem.json: speed.target_m_s")?
            .0;
    }
    let model = Arc::new(plan.model.clone());
    let gp = build_gait_problem(
        model,
        &scaled,
        &config,
        rec.torque_limits.map(DVector::from_vec),
        &gait_name,
    )?;
    let tr = &plan.traj;
    let n = gp.problem.horizon();
    let provenance = |what: String| {
        super::exit::failure(
            super::exit::Code::ProvenanceMismatch,
            format!(
                "{}: the problem rebuilt from problem.json {what}",
                dir.display()
            ),
        )
    };
    if n != plan.nodes() {
        return Err(provenance(format!(
            "has {n} nodes, the plan {}",
            plan.nodes()
        )));
    }
    let xs: Vec<DVector<f64>> = (0..=n)
        .map(|k| {
            let mut x = DVector::zeros(tr.q[k].len() + tr.v[k].len());
            x.rows_mut(0, tr.q[k].len()).copy_from(&tr.q[k]);
            x.rows_mut(tr.q[k].len(), tr.v[k].len()).copy_from(&tr.v[k]);
            x
        })
        .collect();
    let x0_err = (&gp.problem.x0 - &xs[0]).amax();
    if x0_err > 1e-6 {
        return Err(provenance(format!(
            "starts {x0_err:.2e} away from the plan's initial state"
        )));
    }
    let dt_err = (0..n)
        .map(|k| (tr.time[k + 1] - tr.time[k] - gp.nodes[k].dt).abs())
        .fold(0.0f64, f64::max);
    if dt_err > 1e-6 {
        return Err(provenance(format!(
            "has node steps {dt_err:.2e} s away from the plan's"
        )));
    }
    Ok((gp, xs))
}

/// The plan's problem rebuilt ([`rebuild_problem`]) and made into what the MPC needs.
pub fn mpc_plan(dir: &Path, plan: &Plan) -> Result<MpcPlan> {
    let (mut gp, xs) = rebuild_problem(dir, plan)?;
    let (tr, n, config) = (&plan.traj, gp.problem.horizon(), gp.config.clone());
    let us: Vec<DVector<f64>> = tr.tau[..n].to_vec();
    let frames: Vec<Vec<usize>> = gp
        .contacts_per_node()
        .iter()
        .take(n)
        .map(|names| names.iter().filter_map(|f| gp.model.frame_id(f)).collect())
        .collect();
    let model = gp.model.clone();
    let mut mp = MpcPlan::new(
        &mut gp.problem,
        &xs,
        &us,
        &tr.time,
        config.solver,
        (model, frames),
    )?;
    mp.set_floor_items(
        &gp.node_costs,
        &dir.join("problem.json").display().to_string(),
    )?;
    Ok(mp)
}

/// A fresh controller for a walk of `cycles` cycles of `mp`, as the replay's control and the handle to read
/// its records from afterwards.
pub fn controller(
    mp: &MpcPlan,
    s: &MpcSettings,
    cycles: usize,
) -> Result<(Control, Arc<Mutex<MpcPolicy>>)> {
    let mpc = Mpc::new(mp, s, cycles * mp.nodes() + 2)?;
    let shared = Arc::new(Mutex::new(MpcPolicy::new(mpc)));
    Ok((Control::Policy(SharedPolicy(shared.clone())), shared))
}

/// `mpc.json`: the deterministic figures of an MPC walk.
#[derive(Serialize)]
pub struct MpcReport<'a> {
    /// The settings.
    pub settings: &'a MpcSettings,
    /// Window length (nodes).
    pub horizon_nodes: usize,
    /// Ticks run.
    pub ticks: usize,
    /// Ticks whose solve failed numerically (the warm start was applied).
    pub failed_ticks: usize,
    /// Iterations per tick: mean and max.
    pub iterations_mean: f64,
    /// Largest.
    pub iterations_max: usize,
    /// Cost of the window's solution: median and max.
    pub cost_median: f64,
    /// Largest.
    pub cost_max: f64,
    /// Largest gap after a tick's iterations: median and max.
    pub gaps_median: f64,
    /// Largest.
    pub gaps_max: f64,
    /// Per tick.
    pub per_tick: &'a [TickRecord],
}

/// `mpc_timing.json`: the wall times of the ticks (not deterministic; apart from `mpc.json`).
#[derive(Serialize)]
pub struct MpcTiming {
    /// Median, p90, p99 and max of a tick's solve (ms).
    pub tick_ms: [f64; 4],
    /// Mean (ms).
    pub mean_ms: f64,
    /// Simulated time over the walk's wall time, MuJoCo and control included.
    pub real_time_factor: f64,
    /// Histogram of the tick times: bin edges (ms) and counts.
    pub histogram_edges_ms: Vec<f64>,
    /// Counts per bin.
    pub histogram_counts: Vec<usize>,
    /// `uptime`'s load average when the walk ended (1, 5, 15 min), if readable.
    pub load_average: Option<[f64; 3]>,
    /// Threads of the node-parallel evaluation.
    pub threads: usize,
}

impl MpcTiming {
    /// The load average as `1/5/15` minutes, `n/a` where it could not be read.
    pub fn load_text(&self) -> String {
        self.load_average.map_or_else(
            || "n/a".into(),
            |l| format!("{:.2}/{:.2}/{:.2}", l[0], l[1], l[2]),
        )
    }
}

/// What `gait walk --mpc` says on standard error: the controller, then its ticks and their times.
pub fn eprint_walk(s: &MpcSettings, mpc: &Mpc, t: &MpcTiming) {
    eprintln!("MPC: {s}");
    eprintln!(
        "MPC: {} ticks, H = {} nodes, {} iteration(s); tick ms median {:.2} p90 {:.2} p99 {:.2} max {:.2}; \
         real-time factor {:.3} (load {})",
        mpc.stats().ticks.len(),
        mpc.horizon_nodes(),
        s.iters,
        t.tick_ms[0],
        t.tick_ms[1],
        t.tick_ms[2],
        t.tick_ms[3],
        t.real_time_factor,
        t.load_text()
    );
}

/// The load average (Linux `/proc/loadavg`).
pub fn load_average() -> Option<[f64; 3]> {
    let t = std::fs::read_to_string("/proc/loadavg").ok()?;
    let v: Vec<f64> = t
        .split_whitespace()
        .take(3)
        .filter_map(|x| x.parse().ok())
        .collect();
    (v.len() == 3).then(|| [v[0], v[1], v[2]])
}

/// The deterministic report of `stats`.
pub fn report<'a>(s: &'a MpcSettings, h: usize, stats: &'a MpcStats) -> MpcReport<'a> {
    let t = &stats.ticks;
    let med = |f: &dyn Fn(&TickRecord) -> f64| percentiles(&t.iter().map(f).collect::<Vec<_>>());
    let c = med(&|r| r.cost);
    let g = med(&|r| r.gaps);
    MpcReport {
        settings: s,
        horizon_nodes: h,
        ticks: t.len(),
        failed_ticks: t.iter().filter(|r| !r.ok).count(),
        iterations_mean: t.iter().map(|r| r.iterations as f64).sum::<f64>() / t.len().max(1) as f64,
        iterations_max: t.iter().map(|r| r.iterations).max().unwrap_or(0),
        cost_median: c[0],
        cost_max: c[3],
        gaps_median: g[0],
        gaps_max: g[3],
        per_tick: t,
    }
}

/// The timing figures of `stats` for a walk of `simulated` s that took `wall` s.
pub fn timing(stats: &MpcStats, simulated: f64, wall: f64, threads: usize) -> MpcTiming {
    let ms: Vec<f64> = stats.seconds.iter().map(|s| 1e3 * s).collect();
    let p = percentiles(&ms);
    let top = (p[3] * 1.05).max(1e-3);
    let bins = 20;
    let edges: Vec<f64> = (0..=bins).map(|i| top * i as f64 / bins as f64).collect();
    let mut counts = vec![0usize; bins];
    for x in &ms {
        counts[((x / top * bins as f64) as usize).min(bins - 1)] += 1;
    }
    MpcTiming {
        tick_ms: p,
        mean_ms: ms.iter().sum::<f64>() / ms.len().max(1) as f64,
        real_time_factor: simulated / wall.max(1e-12),
        histogram_edges_ms: edges,
        histogram_counts: counts,
        load_average: load_average(),
        threads,
    }
}

/// Writes `mpc.json` (or `<prefix>mpc.json`) and `mpc_timing.json` into `dir`.
pub fn write_reports(
    dir: &Path,
    s: &MpcSettings,
    h: usize,
    stats: &MpcStats,
    simulated: f64,
    wall: f64,
) -> Result<MpcTiming> {
    let r = report(s, h, stats);
    write_atomic(
        &dir.join("mpc.json"),
        (serde_json::to_string_pretty(&r)? + "\n").as_bytes(),
    )?;
    let t = timing(stats, simulated, wall, s.threads);
    write_atomic(
        &dir.join("mpc_timing.json"),
        (serde_json::to_string_pretty(&t)? + "\n").as_bytes(),
    )?;
    Ok(t)
}

/// Runs `f` on a rayon pool of `threads` threads (the caller's pool when 1).
pub fn on_threads<T: Send>(threads: usize, f: impl FnOnce() -> T + Send) -> Result<T> {
    if threads <= 1 {
        return Ok(f());
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .context("cannot start the MPC's threads")?;
    Ok(pool.install(f))
}
