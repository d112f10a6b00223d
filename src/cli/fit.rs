//! `gait fit FIT.toml --out DIR`: inverse optimal control of the cost weights. CMA-ES over the log of the free
//! weights (gait_optimizer::fit); each evaluation builds the gait problem with those weights for every subject
//! of the fit, solves it by the preset's solver (Box-FDDP) warm-started from the best solution of the previous
//! generations, and scores the gait against the trial with the report's own comparison. A generation's
//! evaluations run in parallel and depend only on what the previous generations produced, so the outputs are
//! the same bytes serially (`--serial`) and in parallel.
//!
//! Outputs (one atomic set): `fitted.toml` (a complete preset for `gait optimize --preset FILE`), `fit.csv`
//! (one row per evaluation), `fit.json` (the best, the hand-tuned start, a cold re-solve of the fitted preset,
//! the sensitivity d loss / d ln w, and the curves the report draws).

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

use anyhow::{Context, Result};
use clap::Args;
use gait_optimizer::analysis::{GaitReference, GroupAnalysis, analyze_group, subject_cycles};
use gait_optimizer::fit::cmaes::Cmaes;
use gait_optimizer::fit::{
    FitFile, OLI_GRF, TrialAgreement, central_differences, curve_loss, grf_rmse, loss,
    parse_grf_table, side_agreement, trial_agreement,
};
use gait_optimizer::gait::model_joint_names;
use gait_optimizer::gait::pattern::{GaitPattern, TimeScaling};
use gait_optimizer::gait::problem::{ProblemConfig, build_gait_problem};
use gait_optimizer::human::Subject;
use gait_optimizer::multibody::Model;
use gait_optimizer::solvers::{Solver, Status};
use nalgebra::DVector;
use rayon::prelude::*;
use serde::Serialize;

use super::fsio::OutputSet;

/// The manifest of a fit's output set.
pub const FIT_MANIFEST: &str = "fit.outputs.json";

/// Weight of the squared log-distance outside the bounds added to the fitness that ranks a sample (the sample
/// itself is evaluated clipped into the box): large enough that the search stays inside.
const BOUND_PENALTY: f64 = 10.0;

/// Arguments of `gait fit`.
#[derive(Debug, Args)]
pub struct FitArgs {
    /// The fit file (models/fits/*.toml): subjects, base preset, free weights and bounds, loss, seed, budget.
    pub fit: PathBuf,
    /// Output directory (fitted.toml, fit.csv, fit.json).
    #[arg(long)]
    pub out: PathBuf,
    /// Evaluate a generation one evaluation after another (the same bytes as in parallel).
    #[arg(long)]
    pub serial: bool,
    /// No line per generation.
    #[arg(long, short)]
    pub quiet: bool,
}

/// One subject, made once: model, scaled pattern, torque limits.
struct Prepared {
    subject: Subject,
    model: Arc<Model>,
    scaled: GaitPattern,
    limits: DVector<f64>,
}

/// A solution per subject (states, controls), the warm start of later evaluations.
type Solutions = Vec<(Vec<DVector<f64>>, Vec<DVector<f64>>)>;

/// What one evaluation produced.
#[derive(Clone)]
struct Eval {
    /// The evaluated point (ln weights, clipped).
    x: Vec<f64>,
    converged: bool,
    iterations: usize,
    agreement: Option<TrialAgreement>,
    holdout: Option<TrialAgreement>,
    /// RMSE (BW) of the right foot's vertical GRF against OLI's plate.
    grf: Option<f64>,
    /// Subjects whose plan MuJoCo's closed loop does not replay feasibly (`None`: not replayed).
    infeasible: Option<usize>,
    /// With a fold: the agreement on the loss's side and on the validation side.
    train: Option<TrialAgreement>,
    validation: Option<TrialAgreement>,
    /// The prior term in the loss (0 when off).
    prior: f64,
    loss: f64,
    solutions: Option<Solutions>,
    analysis: Option<GroupAnalysis>,
    /// Why it failed (no curves), for the CSV.
    failure: Option<String>,
}

/// Everything an evaluation needs, shared by the threads.
struct FitContext {
    fit: FitFile,
    base: ProblemConfig,
    subjects: Vec<Prepared>,
    reference: GaitReference,
    gait_name: String,
    /// OLI's plate GRF (percent, BW).
    grf: Vec<(usize, f64)>,
    /// The start of the search (the base preset's ln weights), the prior's centre.
    x0: Vec<f64>,
    /// The replay settings when the loss counts infeasible plans (the attribution runs off: only the verdict's
    /// runs are made).
    mujoco: Option<(gait_validate::ValidationConfig, gait_mjcf::MujocoConfig)>,
}

impl FitContext {
    fn evaluate(&self, x: &[f64], warm: Option<&Solutions>) -> Eval {
        let x = self.fit.clip(x);
        let mut e = Eval {
            x: x.clone(),
            converged: false,
            iterations: 0,
            agreement: None,
            holdout: None,
            grf: None,
            infeasible: None,
            train: None,
            validation: None,
            prior: 0.0,
            loss: self.fit.loss.failed,
            solutions: None,
            analysis: None,
            failure: None,
        };
        match self.solve_all(&x, warm) {
            Ok((converged, iterations, solutions, analysis, infeasible)) => {
                e.converged = converged;
                e.infeasible = infeasible;
                e.iterations = iterations;
                e.agreement = trial_agreement(&analysis, &self.fit.trial);
                e.holdout = self
                    .fit
                    .holdout
                    .as_deref()
                    .and_then(|h| trial_agreement(&analysis, h));
                e.grf = grf_rmse(&analysis.vertical_grf_bw[0].mean, &self.grf);
                let sides = self.fit.fold_sides();
                if let (Some(a), Some((train, other))) = (&e.agreement, sides) {
                    e.train = side_agreement(a, train);
                    e.validation = side_agreement(a, other);
                }
                let scored = match sides {
                    Some(_) => e.train.as_ref(),
                    None => e.agreement.as_ref(),
                };
                match scored {
                    Some(a) => {
                        e.loss = loss(&self.fit.loss, a, e.grf, converged)
                            + self.fit.loss.infeasible * infeasible.unwrap_or(0) as f64
                                / self.subjects.len() as f64;
                        // Exactly 0 with the prior off, so the loss keeps its bits.
                        e.prior = self.fit.prior_term(&x, &self.x0);
                        e.loss += e.prior;
                    }
                    None => e.failure = Some(format!("no curve of trial {}", self.fit.trial)),
                }
                e.solutions = Some(solutions);
                e.analysis = Some(analysis);
            }
            Err(err) => e.failure = Some(format!("{err:#}")),
        }
        e
    }

    fn solve_all(
        &self,
        x: &[f64],
        warm: Option<&Solutions>,
    ) -> Result<(bool, usize, Solutions, GroupAnalysis, Option<usize>)> {
        let config = self.fit.configured(&self.base, x)?;
        let mut converged = true;
        let mut iterations = 0;
        let mut solutions = Vec::new();
        let mut cycles = Vec::new();
        let mut infeasible = self.mujoco.as_ref().map(|_| 0);
        for (k, p) in self.subjects.iter().enumerate() {
            let mut gp = build_gait_problem(
                p.model.clone(),
                &p.scaled,
                &config,
                Some(p.limits.clone()),
                &self.gait_name,
            )?;
            gp.problem.parallel = false;
            let (gx, gu) = match warm.and_then(|w| w.get(k)) {
                Some((xs, us)) => (xs.clone(), us.clone()),
                None => (gp.guess_xs.clone(), gp.guess_us.clone()),
            };
            let mut solver = Solver::new(&gp.problem, config.solver);
            solver.settings = config.settings();
            solver.set_candidate(Some(&gx), Some(&gu), false);
            let r = solver.solve(&mut gp.problem, &mut []);
            converged &= r.status == Status::Converged;
            iterations += r.iterations;
            let (xs, us) = (solver.xs.clone(), solver.us.clone());
            if xs
                .iter()
                .chain(&us)
                .any(|v| v.iter().any(|c| !c.is_finite()))
            {
                anyhow::bail!("{}: the solve gave non-finite values", p.subject.id);
            }
            let traj = gp.trajectory(&xs, &us);
            cycles.push(subject_cycles(
                &p.subject.id,
                &traj,
                p.subject.mass,
                &p.subject.id,
            )?);
            if let (Some(n), Some((vcfg, mcfg))) = (infeasible.as_mut(), &self.mujoco) {
                let mut gains = gait_optimizer::gait::trajectory::Gains {
                    k: solver.gains.clone(),
                };
                // The gains `gait optimize` would write for this configuration (its own terms floored).
                if config.passive_joint_gains {
                    gains.make_passive();
                }
                let label = Path::new(&p.subject.id);
                let plan =
                    gait_validate::Plan::new((*p.model).clone(), traj, gains, label, label, label)?;
                let v = gait_validate::validate(&plan, vcfg, mcfg, ("fit", "fit"))?;
                if v.report.verdict != gait_optimizer::outputs::Verdict::Feasible {
                    *n += 1;
                }
            }
            solutions.push((xs, us));
        }
        let analysis = analyze_group(&cycles, &self.reference)?;
        Ok((converged, iterations, solutions, analysis, infeasible))
    }

    fn map(&self, xs: &[Vec<f64>], warm: Option<&Solutions>, serial: bool) -> Vec<Eval> {
        if serial {
            xs.iter().map(|x| self.evaluate(x, warm)).collect()
        } else {
            xs.par_iter().map(|x| self.evaluate(x, warm)).collect()
        }
    }
}

/// A subject of the fit: a built-in id, else a file relative to the fit file's folder.
fn subject_of(name: &str, dir: &Path) -> Result<Subject> {
    if let Some(b) = gait_optimizer::builtin::SUBJECTS
        .iter()
        .find(|b| Subject::from_toml_str(b.text, b.name).is_ok_and(|s| s.id == name))
    {
        return Ok(Subject::from_toml_str(b.text, b.name)?);
    }
    Ok(Subject::load(&dir.join(name))?)
}

/// Reads and checks the fit file and everything it names; builds the subjects' models.
fn context(args: &FitArgs) -> Result<FitContext> {
    let label = args.fit.display().to_string();
    let text = std::fs::read_to_string(&args.fit)
        .map_err(|e| super::exit::bad_input(format!("{label}: cannot read the fit file: {e}")))?;
    let fit =
        FitFile::from_toml_str(&text, &label).map_err(|e| super::exit::bad_input(e.to_string()))?;
    let dir = args.fit.parent().unwrap_or(Path::new("."));
    let preset = if gait_optimizer::gait::problem::PRESETS
        .iter()
        .any(|(n, _)| *n == fit.preset)
    {
        fit.preset.clone()
    } else {
        dir.join(&fit.preset).display().to_string()
    };
    let (pattern, gait_name) = super::inputs::gait_pattern(None)?;
    let mut base = ProblemConfig::preset(&preset)?;
    if let Some(table) = &pattern.problem {
        base = base.overlaid(table, &gait_name)?;
    }
    let x0 = fit
        .start(&base, &label)
        .map_err(|e| super::exit::bad_input(e.to_string()))?;
    let reference = GaitReference::embedded()?;
    for (field, t) in [
        ("trial", Some(&fit.trial)),
        ("holdout", fit.holdout.as_ref()),
    ] {
        if let Some(t) = t
            && reference.dataset(t).is_none()
        {
            let labels: Vec<&str> = reference
                .datasets
                .iter()
                .map(|d| d.label.as_str())
                .collect();
            return Err(super::exit::bad_input(format!(
                "{label}: {field} = {t:?}: not a trial of the reference (trials: {})",
                labels.join(", ")
            )));
        }
    }
    let mujoco = if fit.loss.infeasible > 0.0 {
        let (mut vcfg, mcfg) = super::validate::load_configs(None, None)?;
        vcfg.attribution.plan_forces = false;
        vcfg.attribution.rigid_contacts = false;
        Some((vcfg, mcfg))
    } else {
        None
    };
    let desc = super::inputs::model_description(None)?;
    let mut subjects = Vec::new();
    for name in &fit.subjects {
        let subject = subject_of(name, dir).with_context(|| {
            format!("{label}: subjects: {name:?} is neither a built-in id nor a subject file")
        })?;
        let (model, _) = gait_optimizer::human::subject_model(&desc, &subject)?;
        let model = Arc::new(model);
        let scaled = pattern.scaled_to(&subject, TimeScaling::Froude)?;
        let joints = model_joint_names(&model);
        let limits = super::inputs::torque_limits(None, &joints, subject.mass)?;
        subjects.push(Prepared {
            subject,
            model,
            scaled,
            limits,
        });
    }
    Ok(FitContext {
        x0,
        fit,
        base,
        subjects,
        reference,
        gait_name,
        grf: parse_grf_table(OLI_GRF, "models/reference/oli_grf.csv")
            .map_err(|e| anyhow::anyhow!("{e}"))?,
        mujoco,
    })
}

/// One row of `fit.csv` (the fold's and the prior's columns only when the fit file has them).
fn csv_row(fit: &FitFile, generation: usize, index: usize, kind: &str, e: &Eval) -> String {
    let mut cells = vec![generation.to_string(), index.to_string(), kind.to_string()];
    cells.extend(e.x.iter().map(|v| format!("{:.6e}", v.exp())));
    let f = |v: Option<f64>| v.map_or(String::new(), |v| format!("{v:.6}"));
    cells.push(format!("{:.6}", e.loss));
    cells.push(f(e.agreement.as_ref().map(|a| a.curves)));
    cells.push(f(e.agreement.as_ref().map(|a| a.rom)));
    cells.push(f(e.agreement.as_ref().map(|a| a.min_pearson)));
    cells.push(f(e.holdout.as_ref().map(|a| a.curves)));
    cells.push(f(e.grf));
    cells.push(e.infeasible.map_or(String::new(), |n| n.to_string()));
    if fit.fold.is_some() {
        cells.push(f(e.train.as_ref().map(|a| a.curves)));
        cells.push(f(e.validation.as_ref().map(|a| a.curves)));
        cells.push(f(e.validation.as_ref().map(|a| curve_loss(&fit.loss, a))));
    }
    if fit.loss.prior > 0.0 {
        cells.push(format!("{:.6}", e.prior));
    }
    cells.push(e.converged.to_string());
    cells.push(e.iterations.to_string());
    cells.push(
        e.failure
            .as_deref()
            .unwrap_or("")
            .replace([',', '\n', '"'], " "),
    );
    cells.join(",")
}

/// The figures of one evaluation in `fit.json`.
#[derive(Serialize)]
struct EvalJson {
    weights: std::collections::BTreeMap<String, f64>,
    loss: f64,
    converged: bool,
    iterations: usize,
    trial: Option<TrialAgreement>,
    holdout: Option<TrialAgreement>,
    grf_rmse_bw: Option<f64>,
    /// Subjects MuJoCo's closed loop does not replay feasibly (absent: not replayed).
    infeasible: Option<usize>,
    /// Peak of the right foot's mean vertical GRF over the cycle (BW).
    grf_peak_bw: Option<f64>,
    /// With a fold: the loss's side and the validation side (absent without a fold).
    #[serde(skip_serializing_if = "Option::is_none")]
    train: Option<TrialAgreement>,
    #[serde(skip_serializing_if = "Option::is_none")]
    validation: Option<TrialAgreement>,
    /// The validation side's curve loss (curves and ROM terms).
    #[serde(skip_serializing_if = "Option::is_none")]
    validation_loss: Option<f64>,
    /// The prior term in the loss (absent when the prior is off).
    #[serde(skip_serializing_if = "Option::is_none")]
    prior: Option<f64>,
}

fn eval_json(fit: &FitFile, names: &[String], e: &Eval) -> EvalJson {
    EvalJson {
        train: e.train.clone(),
        validation: e.validation.clone(),
        validation_loss: e.validation.as_ref().map(|a| curve_loss(&fit.loss, a)),
        prior: (fit.loss.prior > 0.0).then_some(e.prior),
        weights: names
            .iter()
            .cloned()
            .zip(e.x.iter().map(|v| v.exp()))
            .collect(),
        loss: e.loss,
        converged: e.converged,
        iterations: e.iterations,
        trial: e.agreement.clone(),
        holdout: e.holdout.clone(),
        grf_rmse_bw: e.grf,
        infeasible: e.infeasible,
        grf_peak_bw: e.analysis.as_ref().map(|a| {
            a.vertical_grf_bw[0]
                .mean
                .iter()
                .copied()
                .fold(f64::NEG_INFINITY, f64::max)
        }),
    }
}

/// One free weight's sensitivity.
#[derive(Serialize)]
struct SensitivityJson {
    weight: String,
    value: f64,
    /// d loss / d ln w (central differences; one-sided where a bound cuts the step).
    dloss_dlnw: f64,
    loss_minus: f64,
    loss_plus: f64,
    step_ln: f64,
}

/// The mean curves of one evaluation and of the trials, per Table I coordinate (the report draws them).
#[derive(Serialize)]
struct CurvesJson {
    coordinate: String,
    hand_tuned: Vec<f64>,
    fitted: Vec<f64>,
    trial: Vec<f64>,
    holdout: Option<Vec<f64>>,
}

#[derive(Serialize)]
struct FitJson {
    name: String,
    subjects: Vec<String>,
    preset: String,
    trial: String,
    holdout: Option<String>,
    /// The cross-validation fold (absent: none).
    #[serde(skip_serializing_if = "Option::is_none")]
    fold: Option<String>,
    seed: u64,
    budget: usize,
    population: usize,
    evaluations: usize,
    generations: usize,
    free: Vec<String>,
    hand_tuned: EvalJson,
    best: EvalJson,
    best_evaluation: usize,
    /// The fitted preset solved from the pattern's own guess, as `gait optimize --preset fitted.toml` does.
    fresh: EvalJson,
    sensitivity: Vec<SensitivityJson>,
    /// Right-foot vertical GRF (BW) on the right cycle: hand-tuned, fitted (the mean over the subjects).
    grf_right_bw: [Vec<f64>; 2],
    curves: Vec<CurvesJson>,
}

/// The header of `fit.csv`: the evaluation, the free weights, then the loss terms (a fold's train and
/// validation figures and the prior only when the fit file has them, so older fit files give the same bytes).
fn csv_header(fit: &FitFile, names: &[String]) -> String {
    let mut h = vec!["generation".to_string(), "evaluation".into(), "kind".into()];
    h.extend(names.iter().cloned());
    h.extend(
        [
            "loss",
            "curves_deg",
            "rom_deg",
            "min_pearson",
            "holdout_curves_deg",
            "grf_rmse_bw",
            "infeasible",
        ]
        .map(String::from),
    );
    if fit.fold.is_some() {
        h.extend(
            [
                "train_curves_deg",
                "validation_curves_deg",
                "validation_loss",
            ]
            .map(String::from),
        );
    }
    if fit.loss.prior > 0.0 {
        h.push("prior".into());
    }
    h.extend(["converged", "iterations", "failure"].map(String::from));
    h.join(",")
}

/// The sensitivity of the loss to each free weight: central differences in ln w about the best, warm-started
/// from it; each evaluation is a row of `fit.csv`.
fn sensitivity(
    cx: &FitContext,
    names: &[String],
    best: &Eval,
    serial: bool,
    generation: usize,
    evaluations: &mut usize,
    csv: &mut Vec<String>,
) -> Vec<SensitivityJson> {
    let h = cx.fit.sensitivity_step;
    let mut sensitivity = Vec::new();
    if h > 0.0 {
        let mut points = Vec::new();
        for i in 0..names.len() {
            for s in [-1.0, 1.0] {
                let mut x = best.x.clone();
                x[i] += s * h;
                points.push(cx.fit.clip(&x));
            }
        }
        let evals = cx.map(&points, best.solutions.as_ref(), serial);
        for (i, pair) in evals.chunks(2).enumerate() {
            let (m, p) = (&pair[0], &pair[1]);
            csv.push(csv_row(
                &cx.fit,
                generation + 1,
                *evaluations,
                "sensitivity",
                m,
            ));
            csv.push(csv_row(
                &cx.fit,
                generation + 1,
                *evaluations + 1,
                "sensitivity",
                p,
            ));
            *evaluations += 2;
            let step = (p.x[i] - m.x[i]) / 2.0;
            let d = if step > 0.0 {
                central_differences(&[m.loss], &[p.loss], step)[0]
            } else {
                f64::NAN
            };
            sensitivity.push(SensitivityJson {
                weight: names[i].clone(),
                value: best.x[i].exp(),
                dloss_dlnw: d,
                loss_minus: m.loss,
                loss_plus: p.loss,
                step_ln: step,
            });
        }
    }
    sensitivity
}

/// Runs `gait fit`.
pub fn run(args: FitArgs) -> Result<()> {
    let t0 = Instant::now();
    let cx = context(&args)?;
    super::optimize::check_out_dir(&args.out)?;
    let fit = &cx.fit;
    let names = fit.names();
    let x0 = fit.start(&cx.base, &fit.name)?;
    let mut csv = vec![csv_header(fit, &names)];
    // Evaluation 0: the hand-tuned preset from the pattern's guess.
    let start = cx.evaluate(&x0, None);
    csv.push(csv_row(fit, 0, 0, "start", &start));
    if start.solutions.is_none() {
        return Err(super::exit::failure(
            super::exit::Code::NotConverged,
            format!(
                "{}: the base preset gives no gait to start from: {}",
                args.fit.display(),
                start.failure.as_deref().unwrap_or("?")
            ),
        ));
    }
    let mut es = Cmaes::new(&x0, fit.sigma, fit.population, fit.seed)?;
    let mut best_index = 0;
    let mut evaluations = 1;
    let mut generation = 0;
    let mut best: Option<Eval> = None;
    while evaluations + fit.population <= fit.budget {
        generation += 1;
        let xs = es.ask();
        let warm = best.as_ref().unwrap_or(&start).solutions.as_ref();
        let evals = cx.map(&xs, warm, args.serial);
        let mut fitness = Vec::new();
        for (x, e) in xs.iter().zip(evals) {
            csv.push(csv_row(fit, generation, evaluations, "search", &e));
            fitness.push(e.loss + BOUND_PENALTY * fit.bound_violation(x));
            let incumbent = best.as_ref().unwrap_or(&start).loss;
            if e.solutions.is_some() && e.loss < incumbent {
                best_index = evaluations;
                best = Some(e);
            }
            evaluations += 1;
        }
        es.tell(&fitness)?;
        if !args.quiet {
            let b = best.as_ref().unwrap_or(&start);
            eprintln!(
                "generation {generation:>3}: {evaluations:>4} evaluations, best loss {:.4} (start {:.4}), σ {:.3}, {:.0} s",
                b.loss,
                start.loss,
                es.sigma(),
                t0.elapsed().as_secs_f64()
            );
        }
    }
    let best = best.unwrap_or_else(|| start.clone());
    let sensitivity = sensitivity(
        &cx,
        &names,
        &best,
        args.serial,
        generation,
        &mut evaluations,
        &mut csv,
    );
    let fresh = cx.evaluate(&best.x, None);
    csv.push(csv_row(fit, generation + 2, evaluations, "fresh", &fresh));
    let mut fitted = fit.configured(&cx.base, &best.x)?;
    // The fit's iteration limit is for its many warm-started solves; a user's solve keeps the preset's.
    fitted.max_iter = cx.base.max_iter;
    let fitted_text = format!(
        "# Fitted by `gait fit {}` (gaitopt): the base preset {:?} with the free weights {} fitted against the \
         trial {} (fit.json: loss, sensitivity). A complete preset: gait optimize --preset FILE.\n{}",
        args.fit.display(),
        fit.preset,
        names.join(", "),
        fit.trial,
        toml::to_string(&fitted)?
    );
    let curves = curves_json(&cx, &start, &best);
    let grf = |e: &Eval| {
        e.analysis
            .as_ref()
            .map_or(Vec::new(), |a| a.vertical_grf_bw[0].mean.clone())
    };
    let json = FitJson {
        name: fit.name.clone(),
        subjects: cx.subjects.iter().map(|p| p.subject.id.clone()).collect(),
        preset: fit.preset.clone(),
        trial: fit.trial.clone(),
        holdout: fit.holdout.clone(),
        fold: fit.fold.clone(),
        seed: fit.seed,
        budget: fit.budget,
        population: fit.population,
        evaluations,
        generations: generation,
        free: names.clone(),
        hand_tuned: eval_json(fit, &names, &start),
        best: eval_json(fit, &names, &best),
        best_evaluation: best_index,
        fresh: eval_json(fit, &names, &fresh),
        sensitivity,
        grf_right_bw: [grf(&start), grf(&best)],
        curves,
    };
    let mut set = OutputSet::new(&args.out, FIT_MANIFEST, "gait fit");
    set.add("fitted.toml", fitted_text.into_bytes());
    set.add("fit.csv", (csv.join("\n") + "\n").into_bytes());
    set.add("fit.json", serde_json::to_vec_pretty(&json)?);
    set.commit()
        .with_context(|| format!("{}: outputs not written", args.out.display()))?;
    println!(
        "fit {}: {} evaluations in {:.0} s; loss {:.4} → {:.4} (fresh solve of the fitted preset {:.4}); \
         curves vs {} {:.3}° → {:.3}°; weights: {}",
        fit.name,
        evaluations,
        t0.elapsed().as_secs_f64(),
        start.loss,
        best.loss,
        fresh.loss,
        fit.trial,
        start.agreement.as_ref().map_or(f64::NAN, |a| a.curves),
        best.agreement.as_ref().map_or(f64::NAN, |a| a.curves),
        names
            .iter()
            .zip(&best.x)
            .map(|(n, v)| format!("{n} {:.4e}", v.exp()))
            .collect::<Vec<_>>()
            .join(", ")
    );
    Ok(())
}

fn curves_json(cx: &FitContext, start: &Eval, best: &Eval) -> Vec<CurvesJson> {
    let (Some(a0), Some(a1)) = (&start.analysis, &best.analysis) else {
        return Vec::new();
    };
    let mut out = Vec::new();
    for row in &a0.table_i {
        let name = row.joint.coordinate_of(row.side);
        let entry = |label: &str| {
            cx.reference
                .dataset(label)
                .and_then(|d| {
                    d.entries
                        .iter()
                        .find(|e| e.joint == row.joint && e.side == row.side)
                })
                .map(|e| e.curve_mean.clone())
        };
        let (Some(h), Some(f), Some(t)) = (
            a0.angles.get(&name),
            a1.angles.get(&name),
            entry(&cx.fit.trial),
        ) else {
            continue;
        };
        out.push(CurvesJson {
            coordinate: name,
            hand_tuned: h.band.mean.clone(),
            fitted: f.band.mean.clone(),
            trial: t,
            holdout: cx.fit.holdout.as_deref().and_then(entry),
        });
    }
    out
}
