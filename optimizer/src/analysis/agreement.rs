//! Agreement of a (mean) simulated curve with a reference curve of the same knots, per joint: RMSE, Pearson
//! correlation and the mean difference (bias).

use serde::{Deserialize, Serialize};

use super::{AnalysisError, check_finite, check_len, check_same_len};

/// Agreement of a simulated curve with a reference curve.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CurveAgreement {
    /// Root-mean-square difference (the curves' unit).
    pub rmse: f64,
    /// Pearson correlation coefficient r.
    pub pearson: f64,
    /// Mean of `simulated − reference` (the offset part of the RMSE).
    pub bias: f64,
}

/// Root-mean-square difference of two curves of the same, non-zero length.
pub fn rmse(simulated: &[f64], reference: &[f64]) -> Result<f64, AnalysisError> {
    check(simulated, reference, 1)?;
    let ss: f64 = simulated
        .iter()
        .zip(reference)
        .map(|(a, b)| (a - b) * (a - b))
        .sum();
    Ok((ss / simulated.len() as f64).sqrt())
}

/// Pearson correlation r of two curves of the same length (≥ 2); a constant curve has no correlation and gives
/// [`AnalysisError::ZeroVariance`]. The result is clamped to [−1, 1] against rounding.
pub fn pearson(simulated: &[f64], reference: &[f64]) -> Result<f64, AnalysisError> {
    check(simulated, reference, 2)?;
    let n = simulated.len() as f64;
    let ma = simulated.iter().sum::<f64>() / n;
    let mb = reference.iter().sum::<f64>() / n;
    let (mut sab, mut saa, mut sbb) = (0.0, 0.0, 0.0);
    for (a, b) in simulated.iter().zip(reference) {
        let (da, db) = (a - ma, b - mb);
        sab += da * db;
        saa += da * da;
        sbb += db * db;
    }
    if saa == 0.0 || sbb == 0.0 {
        return Err(AnalysisError::ZeroVariance {
            what: "Pearson correlation",
        });
    }
    Ok((sab / (saa.sqrt() * sbb.sqrt())).clamp(-1.0, 1.0))
}

/// RMSE, Pearson r and bias of a simulated curve against a reference curve (same length ≥ 2, finite).
pub fn curve_agreement(
    simulated: &[f64],
    reference: &[f64],
) -> Result<CurveAgreement, AnalysisError> {
    check(simulated, reference, 2)?;
    let bias = simulated
        .iter()
        .zip(reference)
        .map(|(a, b)| a - b)
        .sum::<f64>()
        / simulated.len() as f64;
    Ok(CurveAgreement {
        rmse: rmse(simulated, reference)?,
        pearson: pearson(simulated, reference)?,
        bias,
    })
}

fn check(a: &[f64], b: &[f64], needed: usize) -> Result<(), AnalysisError> {
    check_same_len("curve agreement", a, b)?;
    check_len("curve agreement", a, needed)?;
    check_finite("curve agreement (simulated)", a)?;
    check_finite("curve agreement (reference)", b)
}
