//! Mass-normalized kinetics, the units of the paper's torque figures: joint torques in N·m/kg and ground
//! reaction forces in body weights (BW).

use super::{AnalysisError, check_finite};

/// Standard gravity, m/s² (the OpenSim models' |g|).
pub const STANDARD_GRAVITY: f64 = 9.80665;

/// A torque (N·m) divided by body mass (kg): N·m/kg. The mass must be finite and > 0.
pub fn torque_per_kg(torque_nm: f64, mass_kg: f64) -> Result<f64, AnalysisError> {
    check_mass(mass_kg)?;
    check_finite("torque", &[torque_nm])?;
    Ok(torque_nm / mass_kg)
}

/// [`torque_per_kg`] of every sample of a torque curve.
pub fn torques_per_kg(torques_nm: &[f64], mass_kg: f64) -> Result<Vec<f64>, AnalysisError> {
    check_mass(mass_kg)?;
    check_finite("torques", torques_nm)?;
    Ok(torques_nm.iter().map(|t| t / mass_kg).collect())
}

/// A force (N) in body weights: `F / (m·g)`; mass and gravity finite and > 0 (usually [`STANDARD_GRAVITY`]).
pub fn force_in_body_weights(
    force_n: f64,
    mass_kg: f64,
    gravity: f64,
) -> Result<f64, AnalysisError> {
    let weight = body_weight(mass_kg, gravity)?;
    check_finite("force", &[force_n])?;
    Ok(force_n / weight)
}

/// [`force_in_body_weights`] of every sample (e.g. the vertical GRF over a cycle).
pub fn forces_in_body_weights(
    forces_n: &[f64],
    mass_kg: f64,
    gravity: f64,
) -> Result<Vec<f64>, AnalysisError> {
    let weight = body_weight(mass_kg, gravity)?;
    check_finite("forces", forces_n)?;
    Ok(forces_n.iter().map(|f| f / weight).collect())
}

fn check_mass(mass_kg: f64) -> Result<(), AnalysisError> {
    if mass_kg > 0.0 && mass_kg.is_finite() {
        Ok(())
    } else {
        Err(AnalysisError::InvalidParameter {
            name: "body mass (kg)",
            value: mass_kg,
        })
    }
}

fn body_weight(mass_kg: f64, gravity: f64) -> Result<f64, AnalysisError> {
    check_mass(mass_kg)?;
    if gravity > 0.0 && gravity.is_finite() {
        Ok(mass_kg * gravity)
    } else {
        Err(AnalysisError::InvalidParameter {
            name: "gravity (m/s^2)",
            value: gravity,
        })
    }
}
