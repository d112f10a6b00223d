//! Scaling a model description to a subject.
//!
//! **First version** (a placeholder for the anthropometric scaling, de Leva 1996 / Dumas 2007, to come):
//! - one uniform length scale `s = H / H_generic` for every length (CoMs, joint locations, markers, contact
//!   frames), where `H` is the subject's stature and `H_generic` the model's own ([`stature`]);
//! - every mass multiplied by `k = M / M0` so that the total is exactly the subject's mass `M`;
//! - every inertia tensor multiplied by `k·s²`.
//!
//! Angles, axes and ranges are unchanged.

use thiserror::Error;

use super::description::{DescriptionError, ModelDescription};
use super::kinematics::neutral_placements;
use super::subject::{Subject, SubjectError};

/// Name of the head-vertex marker used for the top of the head, when present.
pub const HEAD_VERTEX_MARKER: &str = "HV";

/// Errors of the scaling.
#[derive(Debug, Error)]
pub enum ScalingError {
    /// The subject is invalid.
    #[error(transparent)]
    Subject(#[from] SubjectError),
    /// The input or output description is invalid.
    #[error(transparent)]
    Description(#[from] DescriptionError),
    /// The model's stature cannot be determined.
    #[error("cannot determine the model's stature: {0}")]
    Stature(String),
    /// The model has no mass.
    #[error("the model's total mass is {0} kg; cannot scale masses")]
    NoMass(f64),
}

/// The model's stature (m) in the neutral pose (all coordinates 0, root upright): from the lowest contact-frame
/// point of the feet to the top of the head, the top of the head being the head-vertex marker
/// [`HEAD_VERTEX_MARKER`] if present, else the highest marker on a body whose name starts with `head`.
pub fn stature(desc: &ModelDescription) -> Result<f64, ScalingError> {
    let pl = neutral_placements(desc);
    let z_of = |body: &str, p: &[f64; 3]| pl.get(body).map(|x| x.apply(p).z);
    let top = match desc.markers.iter().find(|m| m.name == HEAD_VERTEX_MARKER) {
        Some(m) => z_of(&m.body, &m.position),
        None => desc
            .markers
            .iter()
            .filter(|m| m.body.starts_with("head"))
            .filter_map(|m| z_of(&m.body, &m.position))
            .fold(None, |acc: Option<f64>, z| {
                Some(acc.map_or(z, |a| a.max(z)))
            }),
    }
    .ok_or_else(|| {
        ScalingError::Stature(format!(
            "no '{HEAD_VERTEX_MARKER}' marker and no marker on a head body"
        ))
    })?;
    let bottom = desc
        .contact_frames
        .iter()
        .filter_map(|f| z_of(&f.body, &f.position))
        .fold(None, |acc: Option<f64>, z| {
            Some(acc.map_or(z, |a| a.min(z)))
        })
        .ok_or_else(|| ScalingError::Stature("no contact frames on the feet".into()))?;
    let h = top - bottom;
    if !(h.is_finite() && h > 0.0) {
        return Err(ScalingError::Stature(format!(
            "head top minus foot bottom = {h} m"
        )));
    }
    Ok(h)
}

/// Scales `desc` to `subject` (see the module docs). The result is validated.
pub fn scale(desc: &ModelDescription, subject: &Subject) -> Result<ModelDescription, ScalingError> {
    subject.validate(&format!("subject '{}'", subject.id))?;
    desc.validate(&desc.name)?;
    let h0 = stature(desc)?;
    let m0 = desc.total_mass();
    if !(m0.is_finite() && m0 > 0.0) {
        return Err(ScalingError::NoMass(m0));
    }
    let s = subject.height / h0;
    let k = subject.mass / m0;
    let l = |v: [f64; 3]| [v[0] * s, v[1] * s, v[2] * s];
    let mut out = desc.clone();
    for b in &mut out.bodies {
        b.mass *= k;
        b.com = l(b.com);
        for row in &mut b.inertia {
            for x in row.iter_mut() {
                *x *= k * s * s;
            }
        }
    }
    // Make the total exact despite rounding: put the residual on the heaviest body.
    let total: f64 = out.bodies.iter().map(|b| b.mass).sum();
    if let Some(b) = out
        .bodies
        .iter_mut()
        .max_by(|a, b| a.mass.total_cmp(&b.mass))
    {
        b.mass += subject.mass - total;
    }
    for j in &mut out.joints {
        j.location_in_parent = l(j.location_in_parent);
        j.location_in_child = l(j.location_in_child);
    }
    for m in &mut out.markers {
        m.position = l(m.position);
    }
    for f in &mut out.contact_frames {
        f.position = l(f.position);
    }
    out.credits.push(format!(
        "Scaled by gaitopt (uniform first version) to subject '{}': {} m, {} kg, {:?} (length scale {s}, mass scale {k}).",
        subject.id, subject.height, subject.mass, subject.sex
    ));
    out.validate(&format!("{} scaled to '{}'", desc.name, subject.id))?;
    Ok(out)
}
