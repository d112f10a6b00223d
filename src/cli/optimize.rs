//! `gait optimize`: the paper's gait problem for one or more subjects, solved by (Box-)FDDP; writes the
//! trajectory, the OpenSim motion, the problem, the solver log, a summary and the feedback gains.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use clap::{Args, ValueEnum};
use gait_optimizer::gait::figures::gait_figures;
use gait_optimizer::gait::model_joint_names;
use gait_optimizer::gait::mot::trajectory_to_mot;
use gait_optimizer::gait::pattern::{GaitPattern, TimeScaling};
use gait_optimizer::gait::problem::{
    DEFAULT_PRESET, GaitProblem, JointShift, KnotFit, ProblemConfig, build_gait_problem,
};
use gait_optimizer::gait::trajectory::Gains;
use gait_optimizer::human::{ModelDescription, Subject};
use gait_optimizer::outputs::{ProblemSpeed, Summary, SummaryTimings};
use gait_optimizer::solvers::observers::{Observer, Recorder, Verbose};
use gait_optimizer::solvers::{SolveResult, Solver, Status};
use rayon::prelude::*;

use super::fsio::OutputSet;
use super::progress::SolveProgress;
use gait_optimizer::outputs::OPTIMIZE_MANIFEST;

/// Time scaling of the pattern to the subject's stature.
#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum TimeArg {
    /// Same Froude number: durations × √(stature ratio).
    Froude,
    /// Durations of the pattern as they are.
    Unchanged,
}

/// Arguments of `gait optimize`.
#[derive(Debug, Args)]
pub struct OptimizeArgs {
    /// Subject file(s) (models/subjects/*.toml).
    #[arg(long, num_args = 1.., required_unless_present_any = ["all", "height"])]
    pub subject: Vec<PathBuf>,
    /// Subject stature (m), instead of a subject file (the id is made of the figures, e.g. `h1.80_m75.0_male`).
    #[arg(long, requires = "mass", conflicts_with_all = ["subject", "all"], allow_negative_numbers = true)]
    pub height: Option<f64>,
    /// Subject mass (kg), with --height.
    #[arg(long, requires = "height", allow_negative_numbers = true)]
    pub mass: Option<f64>,
    /// Subject sex, with --height (default: male).
    #[arg(long, requires = "height", value_parser = ["male", "female"])]
    pub sex: Option<String>,
    /// Solve the nine subjects s01–s09 of models/subjects in parallel (outputs in OUT/<id>).
    #[arg(long, conflicts_with = "subject")]
    pub all: bool,
    /// Gait pattern (phases, targets, `[problem]` settings); default: models/gaits/oli_walk.toml as compiled in.
    #[arg(long)]
    pub gait: Option<PathBuf>,
    /// Problem preset: a built-in name (`physical`: the paper made physical, which MuJoCo replays; `walking`:
    /// `physical` made periodic, for `gait walk`; `paper`: the paper as written; `stiff_knee`, `slip`,
    /// `slip_knee`: the paper's proposed SLIP and knee costs, docs/slip.md; `kinetic`: `physical` with a loading
    /// ramp after each heel strike and a per-foot force cap, docs/kinetics.md; `kinetic_knee`: `kinetic` with the
    /// knee-at-impact cost; `kinetic_norms`: `kinetic_knee` with joint moments capped within published norms)
    /// or a preset file that sets every
    /// field (models/presets/*.toml). The gait file's
    /// `[problem]` table and `--max-iter` override single fields.
    #[arg(long, value_name = "NAME|FILE", default_value = DEFAULT_PRESET)]
    pub preset: String,
    /// Output directory: the subject's own for one subject, else one sub-directory per subject.
    #[arg(long)]
    pub out: PathBuf,
    /// The project's model description; default: models/wholebody.toml as compiled in.
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// Joint torque limits (N·m/kg), the control bounds of Box-FDDP; default: models/torque_limits.toml as
    /// compiled in.
    #[arg(long)]
    pub torque_limits: Option<PathBuf>,
    /// Time scaling of the pattern to the subject.
    #[arg(long, value_enum, default_value = "froude")]
    pub time_scaling: TimeArg,
    /// Walking speed (m/s, within 0.6–2.0): the pattern, scaled to the subject, is then scaled to this speed
    /// (stride length and phase durations from a published speed relation, docs/speed.md); default: the
    /// pattern's own speed.
    #[arg(long, value_name = "M/S", allow_negative_numbers = true)]
    pub speed: Option<f64>,
    /// Iteration limit (default: the gait file's, else 1000).
    #[arg(long)]
    pub max_iter: Option<usize>,
    /// Only the final lines (no iteration log or progress bar).
    #[arg(long, short)]
    pub quiet: bool,
    /// Evaluate the nodes of one solve on several threads (one subject; results are identical).
    #[arg(long)]
    pub parallel_nodes: bool,
    /// Start from a previous solution (its `trajectory.csv`; the same subject, pattern and node layout), e.g.
    /// the `paper` solution for the `physical` preset. With several subjects: `DIR/<id>/trajectory.csv`.
    #[arg(long, value_name = "DIR")]
    pub init: Option<PathBuf>,
    /// Problem settings layered over the gait file's `[problem]` table (the Python API's `**overrides`).
    #[arg(skip)]
    pub overrides: Option<toml::Table>,
    /// An observer of every iteration instead of the log or the bar (the Python API's progress callback).
    #[arg(skip)]
    pub progress: Option<super::api::ProgressHook>,
}

/// What a solve produced, for the final table.
struct Outcome {
    id: String,
    result: SolveResult,
    summary: Summary,
}

/// Runs `gait optimize`.
pub fn run(args: OptimizeArgs) -> Result<()> {
    // Read and check every input before solving anything.
    let subjects = subjects_of(&args)?;
    let desc = super::inputs::model_description(args.model.as_deref())
        .with_context(|| format!("{}: cannot read the model description", model_name(&args)))?;
    let (pattern, gait_name) = super::inputs::gait_pattern(args.gait.as_deref())?;
    // Preset → the gait file's [problem] table → the command line.
    let mut config = ProblemConfig::preset(&args.preset)?;
    if let Some(table) = &pattern.problem {
        config = config.overlaid(table, &gait_name)?;
    }
    if let Some(table) = &args.overrides {
        config = config.overlaid(table, "overrides")?;
    }
    if let Some(n) = args.max_iter {
        config.max_iter = n;
    }
    if let Some(v) = args.speed {
        gait_optimizer::gait::speed::check_speed(v, "command line", "--speed")
            .map_err(|e| super::exit::bad_input(e.to_string()))?;
    }
    let time = match args.time_scaling {
        TimeArg::Froude => TimeScaling::Froude,
        TimeArg::Unchanged => TimeScaling::Unchanged,
    };
    let single = subjects.len() == 1;
    let mut jobs = Vec::new();
    let mut ids: std::collections::BTreeMap<String, String> = Default::default();
    for (subject, label) in subjects {
        // A subject's id is a plain name (Subject's own check): it becomes OUT/<id>.
        if let Some(prev) = ids.insert(subject.id.clone(), label.clone())
            && !single
        {
            return Err(super::exit::bad_input(format!(
                "{label}: id '{}' is also the id of {prev} (both would write {})",
                subject.id,
                args.out.join(&subject.id).display()
            )));
        }
        let out = if single {
            args.out.clone()
        } else {
            args.out.join(&subject.id)
        };
        let (mut gp, urdf, build) = prepare(&desc, &subject, &pattern, &config, time, &args)
            .with_context(|| format!("{label}: cannot build the gait problem"))?;
        if let Some(dir) = &args.init {
            let file = if dir.join("trajectory.csv").exists() {
                dir.join("trajectory.csv")
            } else {
                dir.join(&subject.id).join("trajectory.csv")
            };
            let (xs, us) = initial_guess(&file, &gp).context("refused as the initial guess")?;
            gp.guess_xs = xs;
            gp.guess_us = us;
        }
        jobs.push((subject, out, gp, urdf, build));
    }
    // An output directory that cannot be made is refused before solving, not after.
    for (_, out, ..) in &jobs {
        check_out_dir(out)?;
    }
    let verbose = single && !args.quiet;
    let outcomes: Vec<Result<Outcome>> = if single {
        jobs.into_iter()
            .map(|(s, out, mut gp, urdf, build)| {
                gp.problem.parallel = args.parallel_nodes;
                solve_one(&s, &out, gp, &urdf, build, &args, verbose)
            })
            .collect()
    } else {
        jobs.into_par_iter()
            .map(|(s, out, gp, urdf, build)| solve_one(&s, &out, gp, &urdf, build, &args, false))
            .collect()
    };
    let mut failed = Vec::new();
    let mut errors = 0;
    println!(
        "{:<8} {:<9} {:<16} {:>5} {:>12} {:>10} {:>9} {:>8} {:>7} {:>7} {:>8}",
        "subject",
        "preset",
        "status",
        "iter",
        "cost",
        "stop",
        "gaps",
        "time s",
        "ms/it",
        "speed",
        "clear cm"
    );
    for o in &outcomes {
        match o {
            Ok(o) => {
                let s = &o.summary;
                println!(
                    "{:<8} {:<9} {:<16} {:>5} {:>12.6} {:>10.2e} {:>9.1e} {:>8.2} {:>7.1} {:>7.3} {:>8.2}",
                    o.id,
                    s.preset,
                    format!("{:?}", o.result.status),
                    s.iterations,
                    s.cost,
                    s.stop,
                    s.ffeas,
                    s.timings.total,
                    1e3 * s.timings.per_iteration,
                    s.gait.speed,
                    100.0
                        * [
                            s.gait.min_toe_clearance.left,
                            s.gait.min_toe_clearance.right
                        ]
                        .into_iter()
                        .flatten()
                        .fold(f64::INFINITY, f64::min),
                );
                if !s.converged {
                    failed.push(format!("{} ({:?})", o.id, o.result.status));
                }
            }
            Err(e) => {
                if !single {
                    eprintln!("error: {e:#}");
                }
                errors += 1;
            }
        }
    }
    if errors > 0 {
        let n = outcomes.len();
        if let Some(Err(e)) = outcomes.into_iter().find(|o| o.is_err()).filter(|_| single) {
            return Err(e);
        }
        bail!("{errors} of {n} solves failed (see the errors above)");
    }
    if !failed.is_empty() {
        return Err(super::exit::failure(
            super::exit::Code::NotConverged,
            format!(
                "not converged: {} (outputs written with the last iterate and its status)",
                failed.join(", ")
            ),
        ));
    }
    Ok(())
}

/// The subjects of a run with their labels for messages: the built-in nine (`--all`), one made from
/// `--height`/`--mass`, or the subject files named.
fn subjects_of(args: &OptimizeArgs) -> Result<Vec<(Subject, String)>> {
    Ok(if args.all {
        super::inputs::group()?
    } else if let (Some(h), Some(m)) = (args.height, args.mass) {
        let s = super::inputs::subject_from_figures(h, m, args.sex.as_deref())?;
        vec![(s, "command line".to_string())]
    } else {
        let mut v = Vec::new();
        for p in &args.subject {
            v.push((Subject::load(p)?, p.display().to_string()));
        }
        v
    })
}

/// The label of the model description: its file, else the built-in one's.
fn model_name(args: &OptimizeArgs) -> String {
    args.model
        .as_ref()
        .map_or(gait_optimizer::builtin::MODEL.name.to_string(), |p| {
            p.display().to_string()
        })
}

/// Builds the model, scales the pattern and builds the problem; returns it with the URDF text and the build time.
fn prepare(
    desc: &ModelDescription,
    subject: &Subject,
    pattern: &GaitPattern,
    config: &ProblemConfig,
    time: TimeScaling,
    args: &OptimizeArgs,
) -> Result<(GaitProblem, String, f64)> {
    let t0 = Instant::now();
    let (model, urdf) = gait_optimizer::human::subject_model(desc, subject)?;
    let model = Arc::new(model);
    let mut scaled = pattern.scaled_to(subject, time)?;
    let mut config = config.clone();
    if let Some(v) = args.speed {
        let (at, scaling) = scaled.at_speed(v, "--speed")?;
        scaled = at;
        // The time grid follows the time warp (SpeedScaling::dt_factor); problem.json records the bound used.
        let f = scaling.dt_factor();
        let dt = config.dt_max * f;
        // The least bound a preset may set (ProblemConfig's check): below it the nodes outgrow a solve.
        if dt < 1e-3 {
            return Err(super::exit::bad_input(format!(
                "--speed {v}: dt_max = {} × {f:.4} (the speed's shortest phase time factor, \
                 docs/notes/speeds19.md) = {dt:.6} s is below 0.001 s; use a larger dt_max",
                config.dt_max
            )));
        }
        config.dt_max = dt;
    }
    let joints = model_joint_names(&model);
    let limits =
        super::inputs::torque_limits(args.torque_limits.as_deref(), &joints, subject.mass)?;
    let gait_name = args
        .gait
        .as_ref()
        .map_or(gait_optimizer::builtin::GAIT.name.to_string(), |p| {
            p.display().to_string()
        });
    let gp = build_gait_problem(model.clone(), &scaled, &config, Some(limits), &gait_name)?;
    Ok((gp, urdf, t0.elapsed().as_secs_f64()))
}

/// States and controls of a previous solution, checked against the problem like a plan
/// ([`GaitProblem::guess_from`]: joint names and order, rows, node times and phases, finite values).
fn initial_guess(
    file: &Path,
    gp: &GaitProblem,
) -> Result<gait_optimizer::gait::problem::GuessStates> {
    let name = file.display().to_string();
    let text = std::fs::read_to_string(file)
        .with_context(|| format!("{name}: cannot read the initial guess"))?;
    let t = gait_optimizer::gait::trajectory::Trajectory::from_csv_str(&text, &name)?;
    Ok(gp.guess_from(&t, &name)?)
}

/// Refuses an output directory that cannot be created: an existing non-directory at `out` or at its nearest
/// existing ancestor (`--out` under a regular file).
pub(super) fn check_out_dir(out: &Path) -> Result<()> {
    let mut p = out;
    loop {
        match std::fs::metadata(p) {
            Ok(m) if m.is_dir() => return Ok(()),
            Ok(_) => {
                return Err(super::exit::bad_input(format!(
                    "{}: cannot be the output directory: {} is not a directory",
                    out.display(),
                    p.display()
                )));
            }
            Err(_) => match p.parent() {
                Some(parent) if !parent.as_os_str().is_empty() => p = parent,
                _ => return Ok(()),
            },
        }
    }
}

/// A joint change of the contact fit (deg) that the terminal line counts as large.
const KNOT_FIT_LARGE_DEG: f64 = 5.0;

/// One line on how far the contact fit moved the pattern's knot postures (`problem.json`: `knot_fit`), or
/// `None` when it moved no joint.
fn knot_fit_line(fits: &[KnotFit]) -> Option<String> {
    let change = |j: &JointShift| (j.fitted_deg - j.pattern_deg).abs();
    let (f, j) = fits
        .iter()
        .flat_map(|f| f.joints.iter().map(move |j| (f, j)))
        .max_by(|a, b| change(a.1).total_cmp(&change(b.1)))?;
    let large = fits
        .iter()
        .filter(|f| f.joints.iter().any(|j| change(j) > KNOT_FIT_LARGE_DEG))
        .count();
    Some(format!(
        "contact fit of the pattern's postures: largest change {} {:.1}° → {:.1}° ({} knot of phase {}, {}); \
         {large} of {} knots moved a joint by more than {KNOT_FIT_LARGE_DEG}° (problem.json: knot_fit)",
        j.joint,
        j.pattern_deg,
        j.fitted_deg,
        f.knot.name(),
        f.phase,
        f.phase_name,
        fits.len()
    ))
}

fn solve_one(
    subject: &Subject,
    out: &Path,
    mut gp: GaitProblem,
    urdf: &str,
    build: f64,
    args: &OptimizeArgs,
    verbose: bool,
) -> Result<Outcome> {
    let config = gp.config.clone();
    let mut solver = Solver::new(&gp.problem, config.solver);
    solver.settings = config.settings();
    solver.set_candidate(Some(&gp.guess_xs), Some(&gp.guess_us), false);
    let mut recorder = Recorder {
        iterations: Vec::new(),
    };
    let result = if verbose {
        if let Some(line) = knot_fit_line(&gp.knot_fits) {
            eprintln!("{line}");
        }
        let mut v = Verbose::new(std::io::stderr());
        solver.solve(&mut gp.problem, &mut [&mut recorder, &mut v])
    } else if let Some(hook) = &args.progress {
        let mut hook = hook.clone();
        solver.solve(&mut gp.problem, &mut [&mut recorder, &mut hook])
    } else if args.quiet {
        solver.solve(&mut gp.problem, &mut [&mut recorder])
    } else {
        let bar = SolveProgress::new(&subject.id, config.max_iter);
        let mut bar_obs = bar;
        let r = solver.solve(
            &mut gp.problem,
            &mut [&mut recorder, &mut bar_obs as &mut dyn Observer],
        );
        bar_obs.finish();
        r
    };
    let xs = solver.xs.clone();
    let us = solver.us.clone();
    let traj = gp.trajectory(&xs, &us);
    // The initial guess in the same layout, so the identical problem can be rebuilt and solved elsewhere
    // (tools/crocoddyl_rebuild.py) from the very same start.
    let (gx, gu) = (gp.guess_xs.clone(), gp.guess_us.clone());
    let guess = gp.trajectory(&gx, &gu);
    let contacts = gp.contacts_per_node();
    let figures = gait_figures(&traj, &contacts, subject.mass)?;
    let desc = super::inputs::model_description(args.model.as_deref())?;
    let mot = trajectory_to_mot(
        &traj,
        &desc,
        &format!("{} {} gait (gaitopt)", subject.id, config.preset),
    )?;
    let mut problem_json = gp.describe("model.urdf", &solver.settings, config.solver);
    // The body's identity: `gait validate` refuses a model.urdf of another body under this plan.
    let model_sha256 = gait_optimizer::outputs::sha256_hex(urdf.as_bytes());
    problem_json.model_sha256 = Some(model_sha256.clone());
    problem_json.speed = args.speed.map(|v| speed_record(&gp, v));
    let mut gains = Gains {
        k: solver.gains.clone(),
    };
    // A periodic cycle is walked as an endless chain (`gait walk`): the gains of that chain, not of one cycle
    // that ends (gait_optimizer::solvers::periodic).
    if config.periodic {
        gains.k =
            gait_optimizer::solvers::periodic::periodic_gains(&mut gp.problem, &xs, &us, 50, 1e-6)?
                .gains;
    }
    if config.passive_joint_gains {
        gains.make_passive();
    }
    let t = &result.timings;
    let summary = Summary {
        subject: subject.id.clone(),
        preset: config.preset.clone(),
        pattern: gp.pattern.meta.name.clone(),
        mass: subject.mass,
        height: subject.height,
        status: result.status,
        converged: result.status == Status::Converged,
        iterations: result.iterations,
        cost: result.cost,
        stop: result.stop,
        ffeas: result.ffeas,
        feasible: result.feasible,
        nodes: gp.nodes.len() - 1,
        dt: config.dt_max,
        timings: SummaryTimings {
            total: t.total,
            per_iteration: t.total / result.iterations.max(1) as f64,
            calc: t.calc,
            calc_diff: t.calc_diff,
            backward: t.backward,
            forward: t.forward,
            build,
        },
        gait: figures,
        model_sha256: Some(model_sha256),
        periodicity: Some(gp.periodicity_gap(&xs)),
        target_speed: args.speed,
    };
    let files: Vec<(&str, Vec<u8>)> = vec![
        ("model.urdf", urdf.as_bytes().to_vec()),
        ("trajectory.csv", traj.to_csv_string()?.into_bytes()),
        ("guess.csv", guess.to_csv_string()?.into_bytes()),
        ("joint_angles.mot", mot.into_bytes()),
        ("problem.json", problem_json.to_bytes()?),
        ("solver.csv", recorder.to_csv().into_bytes()),
        ("gains.bin", gains.to_bytes()),
        ("summary.json", serde_json::to_vec_pretty(&summary)?),
    ];
    // The OpenSim round trip (docs/opensim.md): the scaled model and the planned contact forces as external loads.
    let scaled = gait_optimizer::human::scaling::scale(&desc, subject)?;
    let osim = gait_optimizer::gait::osim_export::export(&scaled, &gp.model, &traj, &subject.id)?;
    // Everything is computed: the outputs are written as one set, its manifest (outputs.json) last.
    let mut set = OutputSet::new(out, OPTIMIZE_MANIFEST, "gait optimize");
    for (name, bytes) in files {
        set.add(name, bytes);
    }
    for (name, text) in osim.files() {
        set.add(name, text.as_bytes().to_vec());
    }
    set.commit()
        .with_context(|| format!("{}: outputs not written", out.display()))?;
    Ok(Outcome {
        id: subject.id.clone(),
        result,
        summary,
    })
}

/// `problem.json`'s `speed`: the speed asked for and what the scaling did (the subject's pattern before
/// and after, `gait_optimizer::gait::speed`).
fn speed_record(gp: &GaitProblem, v: f64) -> ProblemSpeed {
    let s = &gp.pattern.summary;
    ProblemSpeed {
        target_m_s: v,
        stride_length_m: s.stride_length,
        stride_time_s: s.stride_time,
        cadence_steps_min: s.cadence,
        double_support_fraction: s.double_support_fraction,
        stride_exponent: gait_optimizer::gait::speed::STRIDE_EXPONENT,
        double_support_slope_per_m_s: gait_optimizer::gait::speed::DOUBLE_SUPPORT_SLOPE,
        relation: "docs/speed.md".to_string(),
    }
}
