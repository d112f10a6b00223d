//! Inverse optimal control of the cost weights (`gait fit`): the fit file, the loss against a human trial and
//! the outer search ([`cmaes`]). The inner solve (Box-FDDP of the gait problem) is driven by the command line
//! (`src/cli/fit.rs`); this module holds what does not need a solver, so that it can be tested alone.
//!
//! The loss reuses the report's comparison ([`crate::analysis::analyze_group`]): the mean simulated curve of
//! each Table I coordinate against the trial's mean curve, made offset-free (`√(RMSE² − bias²)`: a constant
//! offset is the model's marker placement, not the gait), averaged over the rows the trial has; optionally the
//! mean |ROM error| of the same rows.

pub mod cmaes;

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::analysis::GroupAnalysis;
use crate::analysis::reference::Side;
use crate::gait::problem::ProblemConfig;

/// A fit file that cannot be read or does not make a fit; names the file, the field and the value.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum FitError {
    /// The file is not TOML of the fit's form.
    #[error("{file}: {message}")]
    Parse {
        /// The fit file.
        file: String,
        /// What is wrong.
        message: String,
    },
    /// A field's value is out of its domain.
    #[error("{file}: {field} = {value}: {reason}")]
    Invalid {
        /// The fit file.
        file: String,
        /// The field.
        field: String,
        /// Its value.
        value: String,
        /// The accepted range.
        reason: String,
    },
}

/// The factors of the loss terms (0: off) and the declared penalties.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LossFactors {
    /// × the mean offset-free RMSE (degrees) of the Table I curves against the trial.
    pub curves: f64,
    /// × the mean |ROM error| (degrees) of the same rows.
    #[serde(default)]
    pub rom: f64,
    /// × the RMSE (body weights) of the right foot's vertical GRF against OLI's force plate 1 ([`OLI_GRF`]:
    /// from right heel strike until the left foot lands on the plate, about half the cycle).
    #[serde(default)]
    pub grf: f64,
    /// × the fraction of the fit's subjects whose plan the MuJoCo closed loop does not replay feasibly
    /// (`gait validate`'s verdict; 0: no replay, which saves about a second per subject and evaluation).
    #[serde(default)]
    pub infeasible: f64,
    /// λ of the prior (ridge) term `λ Σᵢ (ln wᵢ − ln w0ᵢ)²` over the free weights, w0 the base preset's (0:
    /// off). It keeps the fit near a preset known to work on every body unless the data pay for the move.
    #[serde(default)]
    pub prior: f64,
    /// Added to the loss of an evaluation whose solve did not converge (its curves are still counted).
    pub not_converged: f64,
    /// The whole loss of an evaluation that gives no curves at all (the problem cannot be built, the solve
    /// fails numerically, no gait events): must exceed any loss of a real gait.
    pub failed: f64,
}

/// A fit file (`models/fits/*.toml`): who, from which preset, which weights are free within which bounds, the
/// loss, the seed and the budget.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FitFile {
    /// A plain name: the fitted preset's name.
    pub name: String,
    /// Subjects: built-in ids (`s01` … `s09`) or subject files (relative to the fit file's folder).
    pub subjects: Vec<String>,
    /// The base preset: a built-in name or a preset file (relative to the fit file's folder).
    pub preset: String,
    /// The trial of the loss (a dataset label of the reference: `OLI`).
    pub trial: String,
    /// A second trial reported beside it, never in the loss (out of sample: `subject01`).
    #[serde(default)]
    pub holdout: Option<String>,
    /// A cross-validation fold: `"right"` or `"left"` puts only that side's Table I rows in the curve and ROM
    /// terms and reports the other side's as the validation (absent: all rows, no validation).
    #[serde(default)]
    pub fold: Option<String>,
    /// Seed of the search.
    pub seed: u64,
    /// Evaluations of the search (the start included; the sensitivity and the check come on top).
    pub budget: usize,
    /// Population of a generation.
    pub population: usize,
    /// Initial step of the search in natural-log units of the weights.
    pub sigma: f64,
    /// Iteration limit of each inner solve.
    pub max_iter: usize,
    /// Step (natural-log units) of the central differences of the sensitivity (0: no sensitivity).
    pub sensitivity_step: f64,
    /// The free weights: name → `[lower, upper]` bounds (the weight's units, both > 0; the search runs on
    /// their logarithms, from the preset's value).
    pub free: BTreeMap<String, [f64; 2]>,
    /// The loss.
    pub loss: LossFactors,
}

impl FitFile {
    /// Parses and checks a fit file's text against the base configuration `base` (`file` labels errors).
    pub fn from_toml_str(text: &str, file: &str) -> Result<FitFile, FitError> {
        // The message names the offending line (`fold = 3`), which names the field and its value.
        let f: FitFile = toml::from_str(text).map_err(|e| {
            let line = e.span().map(|s| {
                let start = text[..s.start].rfind('\n').map_or(0, |i| i + 1);
                let end = text[s.start..]
                    .find('\n')
                    .map_or(text.len(), |i| s.start + i);
                (text[..start].lines().count() + 1, text[start..end].trim())
            });
            FitError::Parse {
                file: file.into(),
                message: match line {
                    Some((n, l)) if !l.is_empty() => format!("line {n}: `{l}`: {}", e.message()),
                    _ => e.message().to_string(),
                },
            }
        })?;
        f.check(file)?;
        Ok(f)
    }

    /// Refuses a field out of its domain (file, field, value).
    pub fn check(&self, file: &str) -> Result<(), FitError> {
        let bad = |field: &str, value: String, reason: &str| FitError::Invalid {
            file: file.into(),
            field: field.into(),
            value,
            reason: reason.into(),
        };
        if let Err(e) = crate::outputs::check_plain_name(&self.name, file, "name") {
            return Err(bad("name", format!("{:?}", self.name), e.reason));
        }
        if self.subjects.is_empty() {
            return Err(bad("subjects", "[]".into(), "names at least one subject"));
        }
        if !(1..=10_000).contains(&self.budget) {
            return Err(bad(
                "budget",
                self.budget.to_string(),
                "must be in [1, 10000]",
            ));
        }
        if !(2..=256).contains(&self.population) {
            return Err(bad(
                "population",
                self.population.to_string(),
                "must be in [2, 256]",
            ));
        }
        if !(self.sigma > 0.0 && self.sigma <= 5.0) {
            return Err(bad("sigma", self.sigma.to_string(), "must be in (0, 5]"));
        }
        if !(1..=100_000).contains(&self.max_iter) {
            return Err(bad(
                "max_iter",
                self.max_iter.to_string(),
                "must be in [1, 100000]",
            ));
        }
        if !(self.sensitivity_step >= 0.0 && self.sensitivity_step <= 2.0) {
            return Err(bad(
                "sensitivity_step",
                self.sensitivity_step.to_string(),
                "must be in [0, 2]",
            ));
        }
        if self.free.is_empty() || self.free.len() > 20 {
            return Err(bad(
                "free",
                format!("{} weights", self.free.len()),
                "frees 1 to 20 weights",
            ));
        }
        for (name, [lo, hi]) in &self.free {
            if !(lo.is_finite() && hi.is_finite() && *lo > 0.0 && lo < hi) {
                return Err(bad(
                    &format!("free.{name}"),
                    format!("[{lo}, {hi}]"),
                    "bounds must be finite, 0 < lower < upper",
                ));
            }
        }
        if let Some(fold) = &self.fold
            && Side::parse(fold).is_none()
        {
            return Err(bad(
                "fold",
                format!("{fold:?}"),
                "must be \"right\" or \"left\"",
            ));
        }
        let l = &self.loss;
        for (n, v) in [
            ("loss.curves", l.curves),
            ("loss.rom", l.rom),
            ("loss.grf", l.grf),
            ("loss.prior", l.prior),
            ("loss.infeasible", l.infeasible),
            ("loss.not_converged", l.not_converged),
            ("loss.failed", l.failed),
        ] {
            if !(v >= 0.0 && v.is_finite()) {
                return Err(bad(n, v.to_string(), "must be finite and ≥ 0"));
            }
        }
        if l.curves + l.rom + l.grf == 0.0 {
            return Err(bad(
                "loss",
                "curves = 0, rom = 0, grf = 0".into(),
                "needs a term with a positive factor",
            ));
        }
        Ok(())
    }

    /// The free weights' names, in order (the coordinates of the search).
    pub fn names(&self) -> Vec<String> {
        self.free.keys().cloned().collect()
    }

    /// The start of the search: the base configuration's free weights, in log; refused naming the field when
    /// a preset value is outside its bounds (a zero weight has no logarithm: a fit cannot start from off).
    pub fn start(&self, base: &ProblemConfig, file: &str) -> Result<Vec<f64>, FitError> {
        let w = weight_map(base);
        let mut x = Vec::new();
        for (name, [lo, hi]) in &self.free {
            let Some(v) = w.get(name) else {
                return Err(FitError::Invalid {
                    file: file.into(),
                    field: format!("free.{name}"),
                    value: "(weight)".into(),
                    reason: format!(
                        "not a cost weight (weights: {})",
                        w.keys().cloned().collect::<Vec<_>>().join(", ")
                    ),
                });
            };
            if !(*v >= *lo && *v <= *hi) {
                return Err(FitError::Invalid {
                    file: file.into(),
                    field: format!("free.{name}"),
                    value: format!("[{lo}, {hi}]"),
                    reason: format!(
                        "the preset's value {v} is outside the bounds (the search starts there)"
                    ),
                });
            }
            x.push(v.ln());
        }
        Ok(x)
    }

    /// The side whose rows are in the loss, and the validation side (`None`: no fold).
    pub fn fold_sides(&self) -> Option<(Side, Side)> {
        let train = Side::parse(self.fold.as_deref()?)?;
        let other = match train {
            Side::Right => Side::Left,
            Side::Left => Side::Right,
        };
        Some((train, other))
    }

    /// The prior term `λ Σᵢ (clip(x)ᵢ − x0ᵢ)²` (`x0`: [`FitFile::start`]); exactly 0 when `loss.prior` is 0.
    pub fn prior_term(&self, x: &[f64], x0: &[f64]) -> f64 {
        if self.loss.prior == 0.0 {
            return 0.0;
        }
        let d2: f64 = self
            .clip(x)
            .iter()
            .zip(x0)
            .map(|(a, b)| (a - b) * (a - b))
            .sum();
        self.loss.prior * d2
    }

    /// A point of the search clipped into the log bounds.
    pub fn clip(&self, x: &[f64]) -> Vec<f64> {
        x.iter()
            .zip(self.free.values())
            .map(|(v, [lo, hi])| v.clamp(lo.ln(), hi.ln()))
            .collect()
    }

    /// The squared distance of a point from its clipped copy (the search's penalty outside the box).
    pub fn bound_violation(&self, x: &[f64]) -> f64 {
        x.iter()
            .zip(self.clip(x))
            .map(|(a, b)| (a - b) * (a - b))
            .sum()
    }

    /// `base` with the free weights set to `exp(x)` (x clipped), renamed `self.name`.
    pub fn configured(&self, base: &ProblemConfig, x: &[f64]) -> Result<ProblemConfig, FitError> {
        let mut weights = toml::Table::new();
        for (name, v) in self.free.keys().zip(self.clip(x)) {
            weights.insert(name.clone(), toml::Value::Float(v.exp()));
        }
        let mut table = toml::Table::new();
        table.insert("weights".into(), toml::Value::Table(weights));
        let mut c = base
            .overlaid(&table, &self.name)
            .map_err(|e| FitError::Parse {
                file: self.name.clone(),
                message: e.to_string(),
            })?;
        c.preset = self.name.clone();
        c.max_iter = self.max_iter;
        Ok(c)
    }
}

/// Every weight of a configuration by name.
pub fn weight_map(c: &ProblemConfig) -> BTreeMap<String, f64> {
    let v = serde_json::to_value(&c.weights).unwrap_or_default();
    v.as_object()
        .into_iter()
        .flatten()
        .map(|(k, v)| (k.clone(), v.as_f64().unwrap_or(f64::NAN)))
        .collect()
}

/// One Table I row's agreement with a trial.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RowTerm {
    /// The coordinate (`hip_flexion_r` …).
    pub coordinate: String,
    /// RMSE of the mean curve (degrees).
    pub rmse: f64,
    /// Offset-free RMSE `√(RMSE² − bias²)` (degrees).
    pub rmse_offset_free: f64,
    /// Pearson r.
    pub pearson: f64,
    /// Simulated mean ROM − the trial's mean ROM (degrees).
    pub rom_error: f64,
}

/// The agreement of a group analysis with one trial, over the Table I rows the trial has.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrialAgreement {
    /// The trial's label.
    pub trial: String,
    /// Per row.
    pub rows: Vec<RowTerm>,
    /// Mean offset-free RMSE (degrees).
    pub curves: f64,
    /// Mean plain RMSE (degrees), as the report's table.
    pub curves_plain: f64,
    /// Mean |ROM error| (degrees).
    pub rom: f64,
    /// Smallest Pearson r of the rows.
    pub min_pearson: f64,
}

impl TrialAgreement {
    /// The agreement of `rows` with trial `trial`, their means; `None` without rows.
    fn from_rows(trial: &str, rows: Vec<RowTerm>) -> Option<TrialAgreement> {
        if rows.is_empty() {
            return None;
        }
        let n = rows.len() as f64;
        Some(TrialAgreement {
            trial: trial.into(),
            curves: rows.iter().map(|r| r.rmse_offset_free).sum::<f64>() / n,
            curves_plain: rows.iter().map(|r| r.rmse).sum::<f64>() / n,
            rom: rows.iter().map(|r| r.rom_error.abs()).sum::<f64>() / n,
            min_pearson: rows.iter().map(|r| r.pearson).fold(f64::INFINITY, f64::min),
            rows,
        })
    }
}

/// The agreement of `analysis` with the trial labelled `trial`; `None` when the trial has no curve row.
pub fn trial_agreement(analysis: &GroupAnalysis, trial: &str) -> Option<TrialAgreement> {
    let mut rows = Vec::new();
    for row in &analysis.table_i {
        let Some(d) = row.vs_datasets.iter().find(|d| d.dataset == trial) else {
            continue;
        };
        let Some(c) = d.curve else { continue };
        rows.push(RowTerm {
            coordinate: row.joint.coordinate_of(row.side),
            rmse: c.rmse,
            rmse_offset_free: (c.rmse * c.rmse - c.bias * c.bias).max(0.0).sqrt(),
            pearson: c.pearson,
            rom_error: row.simulated.mean - d.reference.mean,
        });
    }
    TrialAgreement::from_rows(trial, rows)
}

/// The agreement restricted to one side's rows (coordinate suffix `_r` / `_l`), its means recomputed; `None`
/// when the trial has no row of that side.
pub fn side_agreement(a: &TrialAgreement, side: Side) -> Option<TrialAgreement> {
    let suffix = format!("_{}", side.code());
    let rows: Vec<RowTerm> = a
        .rows
        .iter()
        .filter(|r| r.coordinate.ends_with(&suffix))
        .cloned()
        .collect();
    TrialAgreement::from_rows(&a.trial, rows)
}

/// The curve part of the loss (`curves × mean offset-free RMSE + rom × mean |ROM error|`) of an agreement: the
/// figure a fold's validation side is judged by.
pub fn curve_loss(factors: &LossFactors, a: &TrialAgreement) -> f64 {
    factors.curves * a.curves + factors.rom * a.rom
}

/// OLI's right-foot vertical GRF on force plate 1 (`models/reference/oli_grf.csv`, made by
/// `tools/oli_plates.py` from `marche_02.c3d`): percent of the right cycle and body weights.
pub const OLI_GRF: &str = include_str!("../../../models/reference/oli_grf.csv");

/// The points `(percent, BW)` of a GRF table in the form of [`OLI_GRF`] (`file` labels errors).
pub fn parse_grf_table(text: &str, file: &str) -> Result<Vec<(usize, f64)>, FitError> {
    let mut rows = Vec::new();
    for (i, line) in text.lines().enumerate() {
        if line.starts_with('#') || line.starts_with("percent") || line.trim().is_empty() {
            continue;
        }
        let bad = || FitError::Parse {
            file: file.into(),
            message: format!("line {}: not `percent,bw`: {line:?}", i + 1),
        };
        let (p, v) = line.split_once(',').ok_or_else(bad)?;
        let p: usize = p.trim().parse().map_err(|_| bad())?;
        let v: f64 = v.trim().parse().map_err(|_| bad())?;
        if p > 100 || !v.is_finite() {
            return Err(bad());
        }
        rows.push((p, v));
    }
    if rows.is_empty() {
        return Err(FitError::Parse {
            file: file.into(),
            message: "no GRF point".into(),
        });
    }
    Ok(rows)
}

/// RMSE (BW) of a 101-point curve (percent of the cycle) against the table's points.
pub fn grf_rmse(curve: &[f64], table: &[(usize, f64)]) -> Option<f64> {
    let mut ss = 0.0;
    for (p, v) in table {
        let d = curve.get(*p)? - v;
        ss += d * d;
    }
    let r = (ss / table.len() as f64).sqrt();
    r.is_finite().then_some(r)
}

/// The loss of an agreement with the fit's trial and the GRF RMSE (BW; `None`: not computed, which counts only
/// with a zero factor), the declared penalty added when not converged.
pub fn loss(factors: &LossFactors, a: &TrialAgreement, grf: Option<f64>, converged: bool) -> f64 {
    let mut l = factors.curves * a.curves + factors.rom * a.rom;
    if factors.grf > 0.0 {
        l += factors.grf * grf.unwrap_or(f64::NAN);
    }
    if !converged {
        l += factors.not_converged;
    }
    l
}

/// Central differences of the loss in the log weights: `(L(x + h eᵢ) − L(x − h eᵢ)) / 2h`.
pub fn central_differences(minus: &[f64], plus: &[f64], h: f64) -> Vec<f64> {
    minus
        .iter()
        .zip(plus)
        .map(|(m, p)| (p - m) / (2.0 * h))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    const FIT: &str = r#"
name = "t"
subjects = ["s01"]
preset = "physical"
trial = "OLI"
holdout = "subject01"
seed = 1
budget = 20
population = 6
sigma = 0.5
max_iter = 100
sensitivity_step = 0.1
[free]
com = [1e3, 1e5]
posture = [0.1, 10.0]
[loss]
curves = 1.0
rom = 0.1
not_converged = 5.0
failed = 100.0
"#;

    #[test]
    fn a_fit_file_parses_and_sets_its_weights_in_log_space() {
        let f = FitFile::from_toml_str(FIT, "t.toml").unwrap();
        let base = ProblemConfig::builtin("physical").unwrap();
        let x = f.start(&base, "t.toml").unwrap();
        assert_eq!(f.names(), ["com", "posture"]);
        assert!((x[0] - 17e3f64.ln()).abs() < 1e-12 && x[1].abs() < 1e-12);
        // Outside the box: clipped, with the squared distance as the penalty.
        let c = f.configured(&base, &[20.0, 0.0]).unwrap();
        assert!((c.weights.com - 1e5).abs() < 1e-6);
        assert_eq!((c.preset.as_str(), c.max_iter), ("t", 100));
        assert!((f.bound_violation(&[1e5f64.ln() + 2.0, 0.0]) - 4.0).abs() < 1e-9);
        assert_eq!(c.weights.swing, base.weights.swing);
    }

    #[test]
    fn bad_fit_files_are_refused_naming_the_field_and_value() {
        let base = ProblemConfig::builtin("physical").unwrap();
        for (from, to, needle) in [
            ("budget = 20", "budget = 0", "budget = 0"),
            ("population = 6", "population = 1", "population = 1"),
            ("sigma = 0.5", "sigma = -1", "sigma"),
            ("com = [1e3, 1e5]", "com = [0.0, 1e5]", "free.com"),
            ("com = [1e3, 1e5]", "com = [1e5, 1e3]", "free.com"),
            ("curves = 1.0", "curves = nan", "loss.curves"),
            ("name = \"t\"", "name = \"a/b\"", "name"),
            ("seed = 1", "seed = 1\nspeed = 2", "speed"),
            ("subjects = [\"s01\"]", "subjects = []", "subjects"),
        ] {
            let text = FIT.replacen(from, to, 1);
            let e = FitFile::from_toml_str(&text, "t.toml")
                .unwrap_err()
                .to_string();
            assert!(e.contains("t.toml") && e.contains(needle), "{from} → {e}");
        }
        let text = FIT.replacen("com = [1e3, 1e5]", "slip = [1e3, 1e5]", 1);
        let f = FitFile::from_toml_str(&text, "t.toml").unwrap();
        let e = f.start(&base, "t.toml").unwrap_err().to_string();
        assert!(
            e.contains("free.slip") && e.contains("not a cost weight"),
            "{e}"
        );
        let text = FIT.replacen("com = [1e3, 1e5]", "com = [1e3, 1e4]", 1);
        let f = FitFile::from_toml_str(&text, "t.toml").unwrap();
        let e = f.start(&base, "t.toml").unwrap_err().to_string();
        assert!(e.contains("free.com") && e.contains("17000"), "{e}");
    }

    #[test]
    fn the_oli_plate_table_has_the_double_hump_and_the_rmse_reads_it() {
        let t = parse_grf_table(OLI_GRF, "oli_grf.csv").unwrap();
        assert_eq!(t.first().map(|r| r.0), Some(0));
        assert!(t.len() >= 45 && t.len() <= 55, "{}", t.len());
        let peak = |r: std::ops::Range<usize>| {
            t.iter()
                .filter(|(p, _)| r.contains(p))
                .map(|r| r.1)
                .fold(f64::NEG_INFINITY, f64::max)
        };
        let valley = t
            .iter()
            .filter(|(p, _)| (18..35).contains(p))
            .map(|r| r.1)
            .fold(f64::INFINITY, f64::min);
        // The issue's figures of plate 1: 1.07 BW, a 0.76 BW valley, 1.11 BW.
        assert!(
            (peak(0..25) - 1.07).abs() < 0.05 && (peak(25..60) - 1.11).abs() < 0.03,
            "{t:?}"
        );
        assert!((valley - 0.76).abs() < 0.03);
        let mut curve = vec![0.0; 101];
        for (p, v) in &t {
            curve[*p] = v + 0.2;
        }
        assert!((grf_rmse(&curve, &t).unwrap() - 0.2).abs() < 1e-9);
        assert!(grf_rmse(&curve[..10], &t).is_none());
        assert!(parse_grf_table("percent,bw\n101,1.0\n", "x.csv").is_err());
    }

    #[test]
    fn the_loss_adds_the_declared_penalty_and_differences_are_central() {
        let a = TrialAgreement {
            trial: "OLI".into(),
            rows: Vec::new(),
            curves: 4.0,
            curves_plain: 5.0,
            rom: 2.0,
            min_pearson: 0.5,
        };
        let f = FitFile::from_toml_str(FIT, "t.toml").unwrap();
        assert!((loss(&f.loss, &a, None, true) - 4.2).abs() < 1e-12);
        assert!((loss(&f.loss, &a, None, false) - 9.2).abs() < 1e-12);
        let g = FitFile::from_toml_str(
            &FIT.replacen("rom = 0.1", "rom = 0.1\ngrf = 10.0", 1),
            "t.toml",
        )
        .unwrap();
        assert!((loss(&g.loss, &a, Some(0.3), true) - 7.2).abs() < 1e-12);
        assert!(loss(&g.loss, &a, None, true).is_nan());
        assert_eq!(
            central_differences(&[1.0, 2.0], &[3.0, 2.0], 0.5),
            [2.0, 0.0]
        );
    }

    #[test]
    fn the_prior_is_a_ridge_on_the_clipped_log_weights_and_exactly_off_at_zero() {
        let base = ProblemConfig::builtin("physical").unwrap();
        let f = FitFile::from_toml_str(FIT, "t.toml").unwrap();
        let x0 = f.start(&base, "t.toml").unwrap();
        assert_eq!(f.loss.prior, 0.0);
        assert_eq!(f.prior_term(&[x0[0] + 3.0, x0[1] - 1.0], &x0), 0.0);
        let g = FitFile::from_toml_str(
            &FIT.replacen("rom = 0.1", "rom = 0.1\nprior = 0.5", 1),
            "t.toml",
        )
        .unwrap();
        // 0.5 × (1² + 2²), inside the bounds.
        assert!((g.prior_term(&[x0[0] + 1.0, x0[1] + 2.0], &x0) - 2.5).abs() < 1e-12);
        // Outside the box the distance is taken from the clipped point (the bound penalty is separate).
        let far = g.prior_term(&[1e5f64.ln() + 4.0, -3.0], &x0);
        let at_bounds = 0.5 * ((1e5f64 / 17e3).ln().powi(2) + 0.1f64.ln().powi(2));
        assert!((far - at_bounds).abs() < 1e-12, "{far} vs {at_bounds}");
    }

    #[test]
    fn cma_es_with_the_prior_finds_the_ridge_minimizer_of_a_toy() {
        // Data term (x − a)² with a one ln unit from the start on each coordinate: with λ the minimizer is
        // x0 + (a − x0) / (1 + λ), shrunk towards the base preset; λ = 0 gives a itself.
        let base = ProblemConfig::builtin("physical").unwrap();
        for lambda in [0.0, 1.0, 3.0] {
            let text = FIT.replacen("rom = 0.1", &format!("rom = 0.1\nprior = {lambda}"), 1);
            let g = FitFile::from_toml_str(&text, "t.toml").unwrap();
            let x0 = g.start(&base, "t.toml").unwrap();
            let a = [x0[0] + 1.0, x0[1] - 1.0];
            let f = |x: &[f64]| {
                let d: f64 = x.iter().zip(&a).map(|(x, a)| (x - a) * (x - a)).sum();
                d + g.prior_term(x, &x0) + 10.0 * g.bound_violation(x)
            };
            let (x, _, _) = cmaes::minimize(f, &x0, 0.5, 6, 7, 3000, 1e-14).unwrap();
            for i in 0..2 {
                let want = x0[i] + (a[i] - x0[i]) / (1.0 + lambda);
                assert!((x[i] - want).abs() < 1e-4, "λ {lambda}: {x:?} vs {want}");
            }
        }
    }

    #[test]
    fn a_fold_scores_one_side_and_validates_on_the_other() {
        let row = |c: &str, of: f64, rom: f64| RowTerm {
            coordinate: c.into(),
            rmse: of + 1.0,
            rmse_offset_free: of,
            pearson: of / 10.0,
            rom_error: rom,
        };
        let a = TrialAgreement {
            trial: "OLI".into(),
            rows: vec![
                row("hip_flexion_r", 1.0, -2.0),
                row("knee_angle_r", 3.0, 4.0),
                row("hip_flexion_l", 5.0, 1.0),
                row("subtalar_angle_l", 7.0, -3.0),
                row("knee_angle_l", 6.0, 2.0),
            ],
            curves: 0.0,
            curves_plain: 0.0,
            rom: 0.0,
            min_pearson: 0.0,
        };
        let r = side_agreement(&a, Side::Right).unwrap();
        let l = side_agreement(&a, Side::Left).unwrap();
        assert_eq!(r.rows.len(), 2);
        assert_eq!(l.rows.len(), 3);
        assert!((r.curves - 2.0).abs() < 1e-12 && (r.rom - 3.0).abs() < 1e-12);
        assert!((l.curves - 6.0).abs() < 1e-12 && (l.rom - 2.0).abs() < 1e-12);
        assert!((l.curves_plain - 7.0).abs() < 1e-12 && (l.min_pearson - 0.5).abs() < 1e-12);
        let f = FitFile::from_toml_str(
            &FIT.replacen("seed = 1", "seed = 1\nfold = \"left\"", 1),
            "t.toml",
        )
        .unwrap();
        assert_eq!(f.fold_sides(), Some((Side::Left, Side::Right)));
        assert!((curve_loss(&f.loss, &r) - 2.3).abs() < 1e-12);
        assert_eq!(
            FitFile::from_toml_str(FIT, "t.toml").unwrap().fold_sides(),
            None
        );
        for (to, needle) in [
            ("fold = \"up\"", "fold = \"up\""),
            ("fold = 3", "`fold = 3`"),
        ] {
            let text = FIT.replacen("seed = 1", &format!("seed = 1\n{to}"), 1);
            let e = FitFile::from_toml_str(&text, "t.toml")
                .unwrap_err()
                .to_string();
            assert!(e.contains("t.toml") && e.contains(needle), "{e}");
        }
        let text = FIT.replacen("rom = 0.1", "rom = 0.1\nprior = -1.0", 1);
        let e = FitFile::from_toml_str(&text, "t.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("loss.prior = -1"), "{e}");
    }

    #[test]
    fn the_fit_files_written_before_the_prior_and_folds_have_both_off() {
        for (name, text) in [
            (
                "oli_s01.toml",
                include_str!("../../../models/fits/oli_s01.toml"),
            ),
            (
                "oli_s01_grf.toml",
                include_str!("../../../models/fits/oli_s01_grf.toml"),
            ),
            (
                "oli_3s_feasible.toml",
                include_str!("../../../models/fits/oli_3s_feasible.toml"),
            ),
        ] {
            let f = FitFile::from_toml_str(text, name).unwrap();
            assert_eq!((f.loss.prior, f.fold.as_deref()), (0.0, None), "{name}");
        }
    }
}
