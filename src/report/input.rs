//! The report's inputs: one subject directory's files read and checked (`summary.json`, `feasibility.json` and
//! `problem.json` as the types they are written from; `trajectory.csv`, `solver.csv` and
//! `replay_closed_loop.csv` by column name).

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use gait_optimizer::analysis::gait_cycles::MODEL_GRAVITY;
use gait_optimizer::gait::problem::MomentCap;
use gait_optimizer::gait::trajectory::Trajectory;
use gait_optimizer::outputs::{Feasibility, ProblemFile, Summary, from_json_str};
use serde::de::DeserializeOwned;

/// One subject's inputs, parsed.
#[derive(Debug, Clone)]
pub struct SubjectInput {
    /// Directory name (`s01`).
    pub name: String,
    /// The directory.
    pub dir: PathBuf,
    /// `summary.json`.
    pub summary: Summary,
    /// Body mass (kg) from `summary.json`.
    pub mass: f64,
    /// The optimized trajectory.
    pub trajectory: Trajectory,
    /// `solver.csv`, when present.
    pub solver: Option<SolverLog>,
    /// `feasibility.json`, when present.
    pub feasibility: Option<Feasibility>,
    /// `replay_closed_loop.csv`, when present and readable as time / planned / simulated vertical GRF.
    pub replay: Option<Replay>,
    /// `model.urdf`, when present.
    pub urdf: Option<PathBuf>,
    /// The contact fit's joint changes of the pattern's knot postures (`problem.json`: `knot_fit`), when
    /// present.
    pub knot_fit: Option<Vec<KnotShift>>,
    /// The problem's moment caps (`problem.json`: `config.moment_caps`; empty without them or without the file).
    pub moment_caps: Vec<MomentCap>,
}

/// One joint of one knot posture moved by the contact fit of `gait optimize` (a `knot_fit` entry of
/// `problem.json`).
#[derive(Debug, Clone, PartialEq)]
pub struct KnotShift {
    /// Phase (1-based).
    pub phase: usize,
    /// The phase's name.
    pub phase_name: String,
    /// `start`, `mid` or `end`.
    pub knot: String,
    /// The joint.
    pub joint: String,
    /// Its angle in the pattern (deg).
    pub pattern_deg: f64,
    /// Its angle on the contacts (deg).
    pub fitted_deg: f64,
}

/// The `knot_fit` entries of a `problem.json`, one [`KnotShift`] per joint listed (`None` without the key).
fn knot_shifts(problem: ProblemFile) -> Option<Vec<KnotShift>> {
    let fits = problem.knot_fit?;
    let mut out = Vec::new();
    for f in fits {
        for j in f.joints {
            out.push(KnotShift {
                phase: f.phase,
                phase_name: f.phase_name.clone(),
                knot: f.knot.clone(),
                joint: j.joint,
                pattern_deg: j.pattern_deg,
                fitted_deg: j.fitted_deg,
            });
        }
    }
    Some(out)
}

/// The solver's per-iteration log (`solver.csv`).
#[derive(Debug, Clone, PartialEq)]
pub struct SolverLog {
    /// Iteration numbers.
    pub iter: Vec<f64>,
    /// Cost per iteration.
    pub cost: Vec<f64>,
    /// Stopping criterion per iteration.
    pub stop: Vec<f64>,
}

/// The closed-loop MuJoCo replay (`replay_closed_loop.csv` of `gait validate`): vertical GRF, planned and
/// simulated, in body weights (the file's newtons divided by m·g with the model's gravity).
#[derive(Debug, Clone, PartialEq)]
pub struct Replay {
    /// Time (s), the trajectory's time base, one row per node reached.
    pub time: Vec<f64>,
    /// Planned total vertical GRF (BW), `grf_z_plan`.
    pub planned_bw: Vec<f64>,
    /// Simulated total vertical GRF (BW), `grf_z_sim`.
    pub simulated_bw: Vec<f64>,
    /// Per foot, `[right, left]`: planned (`grf_z_right_plan`, …) and MuJoCo's (`grf_z_right_sim`, …) vertical
    /// GRF (BW); `None` for a file written before `gait validate` recorded the feet.
    pub feet: Option<[ReplayFoot; 2]>,
}

/// One foot's vertical GRF in a replay (BW).
#[derive(Debug, Clone, PartialEq)]
pub struct ReplayFoot {
    /// Planned.
    pub planned_bw: Vec<f64>,
    /// MuJoCo's contact forces on the foot's spheres.
    pub simulated_bw: Vec<f64>,
}

/// The subject directories of `out` (sorted), skipping `exclude` (the report's own folder).
pub fn subject_dirs(out: &Path, exclude: &Path) -> Result<Vec<PathBuf>> {
    let entries = std::fs::read_dir(out)
        .with_context(|| format!("{}: cannot read the directory", out.display()))?;
    let mut dirs = Vec::new();
    for e in entries {
        let e = e.with_context(|| format!("{}: cannot list", out.display()))?;
        let p = e.path();
        if !p.is_dir() || same_path(&p, exclude) {
            continue;
        }
        if p.join("trajectory.csv").is_file() || p.join("summary.json").is_file() {
            dirs.push(p);
        }
    }
    dirs.sort();
    if dirs.is_empty() {
        bail!(
            "{}: no subject directories (a subject directory holds trajectory.csv and summary.json, as written \
             by `gait optimize`)",
            out.display()
        );
    }
    Ok(dirs)
}

fn same_path(a: &Path, b: &Path) -> bool {
    match (a.canonicalize(), b.canonicalize()) {
        (Ok(x), Ok(y)) => x == y,
        _ => a == b,
    }
}

fn read_text(path: &Path) -> Result<String> {
    std::fs::read_to_string(path).with_context(|| format!("{}: cannot read", path.display()))
}

/// Reads a JSON file as the type it was written from; an error names the file and the field.
fn read_json<T: DeserializeOwned>(path: &Path) -> Result<T> {
    let text = read_text(path)?;
    Ok(from_json_str(&text, &path.display().to_string())?)
}

/// Reads one subject directory.
pub fn read_subject(dir: &Path) -> Result<SubjectInput> {
    let name = dir
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| dir.display().to_string());
    let tpath = dir.join("trajectory.csv");
    let spath = dir.join("summary.json");
    if !tpath.is_file() {
        bail!(
            "{}: missing (every subject directory needs it)",
            tpath.display()
        );
    }
    if !spath.is_file() {
        bail!(
            "{}: missing (every subject directory needs it)",
            spath.display()
        );
    }
    let summary: Summary = read_json(&spath)?;
    let mass = summary.mass;
    if !(mass > 0.0 && mass.is_finite()) {
        bail!(
            "{}: mass: {mass} is not a positive number (kg)",
            spath.display()
        );
    }
    let tfile = tpath.display().to_string();
    let trajectory = Trajectory::from_csv_str(&read_text(&tpath)?, &tfile)?;
    trajectory.check(&tfile)?;
    let solver_path = dir.join("solver.csv");
    let solver = if solver_path.is_file() {
        Some(parse_solver_csv(
            &read_text(&solver_path)?,
            &solver_path.display().to_string(),
        )?)
    } else {
        None
    };
    let fpath = dir.join("feasibility.json");
    let feasibility = if fpath.is_file() {
        Some(read_json(&fpath)?)
    } else {
        None
    };
    let rpath = dir.join("replay_closed_loop.csv");
    let replay = if rpath.is_file() {
        Some(parse_replay_csv(
            &read_text(&rpath)?,
            &rpath.display().to_string(),
            mass,
        )?)
    } else {
        None
    };
    let ppath = dir.join("problem.json");
    let (knot_fit, moment_caps) = if ppath.is_file() {
        let mut problem: ProblemFile = read_json(&ppath)?;
        let caps = std::mem::take(&mut problem.config.moment_caps);
        (knot_shifts(problem), caps)
    } else {
        (None, Vec::new())
    };
    let upath = dir.join("model.urdf");
    // The files read are whole; they must also be complete sets: `gait optimize`'s (for the body in it) and,
    // where the subject was validated, `gait validate`'s, made from this plan.
    gait_optimizer::outputs::check_plan_set(dir)?;
    if feasibility.is_some() || replay.is_some() {
        gait_optimizer::outputs::check_validation_set(dir)?;
    }
    Ok(SubjectInput {
        name,
        dir: dir.to_path_buf(),
        summary,
        mass,
        trajectory,
        solver,
        feasibility,
        replay,
        urdf: upath.is_file().then_some(upath),
        knot_fit,
        moment_caps,
    })
}

/// A comma-separated table: header and numeric columns (by name); `file` labels errors. Blank lines and lines
/// starting with `#` are skipped.
fn parse_numeric_csv(text: &str, file: &str) -> Result<(Vec<String>, Vec<Vec<f64>>)> {
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(false)
        .comment(Some(b'#'))
        .trim(csv::Trim::All)
        .flexible(true)
        .from_reader(text.as_bytes());
    let mut records = reader.records().filter(|r| {
        // A line of blanks only is skipped, as an empty one is.
        !matches!(r, Ok(rec) if rec.len() == 1 && rec[0].is_empty())
    });
    let header = records
        .next()
        .with_context(|| format!("{file}: empty file (no header)"))?
        .with_context(|| format!("{file}: unreadable header"))?;
    let cols: Vec<String> = header.iter().map(str::to_string).collect();
    let mut data = vec![Vec::new(); cols.len()];
    for rec in records {
        let rec = rec.with_context(|| format!("{file}: unreadable line"))?;
        let line = rec.position().map_or(0, |p| p.line());
        if rec.len() != cols.len() {
            bail!(
                "{file}: line {line}: {} values, the header has {}",
                rec.len(),
                cols.len()
            );
        }
        for (j, s) in rec.iter().enumerate() {
            // Boolean and text columns (e.g. `accepted`) are read as 1/0/NaN; only the columns used must be numbers.
            let v = match s {
                "true" => 1.0,
                "false" => 0.0,
                _ => s.parse::<f64>().unwrap_or(f64::NAN),
            };
            data[j].push(v);
        }
    }
    Ok((cols, data))
}

fn numeric_column(cols: &[String], data: &[Vec<f64>], name: &str, file: &str) -> Result<Vec<f64>> {
    let j = cols
        .iter()
        .position(|c| c == name)
        .with_context(|| format!("{file}: no column `{name}`"))?;
    if let Some(i) = data[j].iter().position(|v| !v.is_finite()) {
        bail!(
            "{file}: line {}: column `{name}` is not a finite number",
            i + 2
        );
    }
    Ok(data[j].clone())
}

/// Parses `solver.csv` (columns `iter`, `cost`, `stop` are used; others may be anything).
pub fn parse_solver_csv(text: &str, file: &str) -> Result<SolverLog> {
    let (cols, data) = parse_numeric_csv(text, file)?;
    Ok(SolverLog {
        iter: numeric_column(&cols, &data, "iter", file)?,
        cost: numeric_column(&cols, &data, "cost", file)?,
        stop: numeric_column(&cols, &data, "stop", file)?,
    })
}

/// The columns of `replay_closed_loop.csv` read here, as `gait validate` writes them
/// (`gait_validate::metrics::time_series_csv`): time, total vertical GRF simulated and planned (N).
pub const REPLAY_COLUMNS: [&str; 3] = ["time", "grf_z_sim", "grf_z_plan"];
/// The per-foot columns (N), `[right, left] × [sim, plan]`; absent in files of older `gait validate`.
pub const REPLAY_FOOT_COLUMNS: [[&str; 2]; 2] = [
    ["grf_z_right_sim", "grf_z_right_plan"],
    ["grf_z_left_sim", "grf_z_left_plan"],
];

/// Parses `replay_closed_loop.csv` (columns [`REPLAY_COLUMNS`], and [`REPLAY_FOOT_COLUMNS`] when all four are
/// present); forces in newtons, converted to body weights with `mass` and the model's gravity.
pub fn parse_replay_csv(text: &str, file: &str, mass: f64) -> Result<Replay> {
    let (cols, data) = parse_numeric_csv(text, file)?;
    let bw = |name: &str| -> Result<Vec<f64>> {
        Ok(numeric_column(&cols, &data, name, file)?
            .iter()
            .map(|f| f / (mass * MODEL_GRAVITY))
            .collect())
    };
    let has_feet = REPLAY_FOOT_COLUMNS
        .iter()
        .flatten()
        .all(|c| cols.iter().any(|x| x == c));
    let feet = if has_feet {
        let foot = |i: usize| -> Result<ReplayFoot> {
            Ok(ReplayFoot {
                simulated_bw: bw(REPLAY_FOOT_COLUMNS[i][0])?,
                planned_bw: bw(REPLAY_FOOT_COLUMNS[i][1])?,
            })
        };
        Some([foot(0)?, foot(1)?])
    } else {
        None
    };
    Ok(Replay {
        time: numeric_column(&cols, &data, REPLAY_COLUMNS[0], file)?,
        simulated_bw: bw(REPLAY_COLUMNS[1])?,
        planned_bw: bw(REPLAY_COLUMNS[2])?,
        feet,
    })
}
