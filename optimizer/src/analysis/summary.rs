//! Scalars of a cycle curve (ROM, peaks and the % cycle at which they occur) and mean ± SD across subjects, of
//! scalars and pointwise of curves. SD is the sample SD (divisor `n − 1`); it is `None` for a single value.

use serde::{Deserialize, Serialize};

use super::{AnalysisError, check_finite, check_len};

/// A peak of a cycle curve: its value and where in the cycle it occurs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Peak {
    /// The value (the curve's unit, degrees for joint angles).
    pub value: f64,
    /// Position in the cycle, % (knot index · 100 / (points − 1)); the first occurrence when the peak repeats.
    pub percent: f64,
}

/// ROM and peaks of one cycle curve.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CurveSummary {
    /// The minimum and where it occurs (for `knee_angle`, negative = flexion, this is peak flexion).
    pub min: Peak,
    /// The maximum and where it occurs.
    pub max: Peak,
    /// Range of motion: `max − min`.
    pub rom: f64,
}

/// Mean ± sample SD of a set of values.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MeanSd {
    /// The arithmetic mean.
    pub mean: f64,
    /// The sample standard deviation (divisor `n − 1`); `None` when `n = 1`.
    pub sd: Option<f64>,
    /// How many values.
    pub n: usize,
}

/// Pointwise mean ± SD of curves of equal length (e.g. 101-point cycles of nine subjects).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CurveBand {
    /// Mean at each knot.
    pub mean: Vec<f64>,
    /// Sample SD at each knot; `None` when only one curve.
    pub sd: Option<Vec<f64>>,
    /// How many curves.
    pub n: usize,
}

/// A group of cycle curves (one per subject) of one joint and side, summarized like the paper's section VI.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GroupSummary {
    /// Pointwise mean ± SD of the curves.
    pub band: CurveBand,
    /// ROM of each curve, mean ± SD.
    pub rom: MeanSd,
    /// Maximum of each curve, mean ± SD.
    pub max_value: MeanSd,
    /// % cycle of each curve's maximum, mean ± SD.
    pub max_percent: MeanSd,
    /// Minimum of each curve, mean ± SD.
    pub min_value: MeanSd,
    /// % cycle of each curve's minimum, mean ± SD.
    pub min_percent: MeanSd,
    /// The summary of each curve, in input order.
    pub curves: Vec<CurveSummary>,
}

/// Range of motion of a curve: `max − min` (at least one finite value).
pub fn range_of_motion(curve: &[f64]) -> Result<f64, AnalysisError> {
    check_len("range of motion", curve, 1)?;
    check_finite("range of motion", curve)?;
    let (lo, hi) = curve
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &v| {
            (lo.min(v), hi.max(v))
        });
    Ok(hi - lo)
}

/// ROM, minimum and maximum of a cycle curve with the % cycle at which they occur (at least 2 finite values;
/// the knots are taken evenly spaced over 0–100 %).
pub fn summarize_curve(curve: &[f64]) -> Result<CurveSummary, AnalysisError> {
    check_len("curve summary", curve, 2)?;
    check_finite("curve summary", curve)?;
    let (mut imin, mut imax) = (0, 0);
    for (i, &v) in curve.iter().enumerate() {
        if v < curve[imin] {
            imin = i;
        }
        if v > curve[imax] {
            imax = i;
        }
    }
    let pct = |i: usize| i as f64 * 100.0 / (curve.len() - 1) as f64;
    Ok(CurveSummary {
        min: Peak {
            value: curve[imin],
            percent: pct(imin),
        },
        max: Peak {
            value: curve[imax],
            percent: pct(imax),
        },
        rom: curve[imax] - curve[imin],
    })
}

/// Mean ± sample SD (`n − 1`) of at least one finite value (two-pass, so that large offsets do not cancel).
pub fn mean_sd(values: &[f64]) -> Result<MeanSd, AnalysisError> {
    check_len("mean and SD", values, 1)?;
    check_finite("mean and SD", values)?;
    let n = values.len();
    let mean = values.iter().sum::<f64>() / n as f64;
    let sd = (n > 1).then(|| {
        let ss: f64 = values.iter().map(|v| (v - mean) * (v - mean)).sum();
        (ss / (n - 1) as f64).sqrt()
    });
    Ok(MeanSd { mean, sd, n })
}

/// Pointwise mean ± sample SD of at least one curve; all curves of the same, non-zero length and finite.
pub fn mean_sd_curves<C: AsRef<[f64]>>(curves: &[C]) -> Result<CurveBand, AnalysisError> {
    let Some(first) = curves.first() else {
        return Err(AnalysisError::TooFewValues {
            what: "mean and SD of curves",
            needed: 1,
            given: 0,
        });
    };
    let len = first.as_ref().len();
    if len == 0 {
        return Err(AnalysisError::TooFewValues {
            what: "mean and SD of curves (curve length)",
            needed: 1,
            given: 0,
        });
    }
    for c in curves {
        let c = c.as_ref();
        if c.len() != len {
            return Err(AnalysisError::LengthMismatch {
                what: "mean and SD of curves",
                left: len,
                right: c.len(),
            });
        }
        check_finite("mean and SD of curves", c)?;
    }
    let n = curves.len();
    let mut column = vec![0.0; n];
    let mut mean = Vec::with_capacity(len);
    let mut sd = Vec::with_capacity(len);
    for k in 0..len {
        for (j, c) in curves.iter().enumerate() {
            column[j] = c.as_ref()[k];
        }
        let m = mean_sd(&column)?;
        mean.push(m.mean);
        sd.push(m.sd.unwrap_or(f64::NAN));
    }
    Ok(CurveBand {
        mean,
        sd: (n > 1).then_some(sd),
        n,
    })
}

/// Summarizes a group of cycle curves (one per subject, same length ≥ 2): pointwise band, and mean ± SD of the
/// ROMs, peak values and peak positions.
pub fn summarize_group<C: AsRef<[f64]>>(curves: &[C]) -> Result<GroupSummary, AnalysisError> {
    let band = mean_sd_curves(curves)?;
    let summaries = curves
        .iter()
        .map(|c| summarize_curve(c.as_ref()))
        .collect::<Result<Vec<_>, _>>()?;
    let stat = |f: fn(&CurveSummary) -> f64| mean_sd(&summaries.iter().map(f).collect::<Vec<_>>());
    Ok(GroupSummary {
        band,
        rom: stat(|s| s.rom)?,
        max_value: stat(|s| s.max.value)?,
        max_percent: stat(|s| s.max.percent)?,
        min_value: stat(|s| s.min.value)?,
        min_percent: stat(|s| s.min.percent)?,
        curves: summaries,
    })
}
