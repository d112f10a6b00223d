//! Golden test of the rigid-body dynamics and their derivatives against Pinocchio 4.1.
//!
//! Every `tests/data/*_golden.json` (made by `tools/pinocchio_golden.py`, see `tools/README.md`) names a URDF
//! (path relative to the JSON) and holds Pinocchio's results at a set of random states. The Rust model built from
//! the same URDF must have the same joints, frames, dimensions and mass, and every recorded quantity must agree to
//! `|a − b|∞ ≤ 1e-9 · max(1, |b|∞)` per quantity, every derivative (RNEA, ABA, configuration space, frame
//! velocities and accelerations, contact and impulse dynamics) to `1e-8 · max(1, |b|∞)`. Each committed model
//! has its own test (the default subject's states are split over several files to keep each under 4 MB), so
//! that a failure names the model and the states it concerns. The worst error of each quantity is printed
//! (`cargo test -p gait-optimizer --test golden -- --nocapture`).

use gait_optimizer::algorithms::configuration::{Argument, jdifference, jintegrate};
use gait_optimizer::algorithms::contact::{
    ContactData, ContactKind, RigidContact, contact_dynamics, contact_dynamics_derivatives,
    impulse_dynamics, impulse_dynamics_derivatives,
};
use gait_optimizer::algorithms::derivatives::{aba_derivatives, rnea_derivatives};
use gait_optimizer::algorithms::kinematics_derivatives::{
    forward_kinematics_derivatives, frame_acceleration_derivatives, frame_velocity_derivatives,
};
use gait_optimizer::algorithms::{
    ReferenceFrame, aba, center_of_mass, center_of_mass_velocity, com_jacobian,
    compute_joint_jacobians, crba, forward_kinematics_acc, frame_acceleration,
    frame_classical_acceleration, frame_jacobian, frame_velocity, generalized_gravity,
    nonlinear_effects, rnea, update_frame_placements,
};
use gait_optimizer::multibody::{Data, Model};
use gait_optimizer::spatial::{Force, Motion, SE3};
use nalgebra::{DMatrix, DVector, Dim, Matrix, Matrix3, Matrix6xX, RawStorage, Vector3};
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Relative tolerance of the comparisons of the dynamics and kinematics.
const RTOL: f64 = 1e-9;
/// Relative tolerance of the comparisons of derivatives.
const DRTOL: f64 = 1e-8;

#[derive(Deserialize)]
struct Golden {
    format: u32,
    pinocchio_version: String,
    urdf: String,
    model: ModelSummary,
    frames: Vec<String>,
    /// Frames whose velocity and acceleration derivatives are recorded (format 2).
    #[serde(default)]
    derivative_frames: Vec<String>,
    gains: [f64; 2],
    contact_sets: Vec<ContactSet>,
    states: Vec<State>,
}

#[derive(Deserialize)]
struct ModelSummary {
    nq: usize,
    nv: usize,
    njoints: usize,
    joint_names: Vec<String>,
    frame_names: Vec<String>,
    total_mass: f64,
    gravity: Vec<f64>,
}

#[derive(Deserialize)]
struct ContactSet {
    name: String,
    contacts: Vec<ContactSpec>,
}

#[derive(Deserialize)]
struct ContactSpec {
    frame: String,
    kind: ContactKind,
}

#[derive(Deserialize, Clone)]
struct Placement {
    rotation: Vec<f64>,
    translation: Vec<f64>,
}

impl Placement {
    fn to_se3(&self) -> SE3 {
        assert_eq!(
            (self.rotation.len(), self.translation.len()),
            (9, 3),
            "malformed placement"
        );
        SE3::new(
            Matrix3::from_row_slice(&self.rotation),
            Vector3::from_row_slice(&self.translation),
        )
    }
}

#[derive(Deserialize)]
struct FrameRecord {
    placement: Placement,
    jacobian_local: Vec<f64>,
    jacobian_local_world_aligned: Vec<f64>,
    velocity_local: Vec<f64>,
    acceleration_local: Vec<f64>,
    classical_acceleration_local: Vec<f64>,
}

#[derive(Deserialize)]
struct ImpulseRecord {
    restitution: f64,
    v_plus: Vec<f64>,
    impulse: Vec<f64>,
}

#[derive(Deserialize)]
struct ContactRecord {
    delassus_condition: f64,
    references: Vec<Placement>,
    gamma: Vec<f64>,
    ddq: Vec<f64>,
    lambda: Vec<f64>,
    impulses: Vec<ImpulseRecord>,
}

/// A matrix of the golden file: `{"rows", "cols"}` and either `"data"` (row-major numbers) or `"f64le"` (the
/// row-major float64 values, little-endian, base64), decoded on load.
#[derive(Deserialize, Clone)]
#[serde(try_from = "RawMat")]
struct Mat {
    rows: usize,
    cols: usize,
    /// Row-major values.
    values: Vec<f64>,
}

#[derive(Deserialize)]
struct RawMat {
    rows: usize,
    cols: usize,
    #[serde(default)]
    data: Option<Vec<f64>>,
    #[serde(default)]
    f64le: Option<String>,
}

impl TryFrom<RawMat> for Mat {
    type Error = String;

    fn try_from(raw: RawMat) -> Result<Mat, String> {
        let values = match (raw.data, raw.f64le) {
            (Some(d), None) => d,
            (None, Some(b)) => {
                let bytes = base64_decode(&b)?;
                if bytes.len() % 8 != 0 {
                    return Err(format!(
                        "f64le: {} bytes is not a whole number of f64",
                        bytes.len()
                    ));
                }
                bytes
                    .chunks_exact(8)
                    .map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes")))
                    .collect()
            }
            _ => return Err("a matrix needs exactly one of \"data\" and \"f64le\"".into()),
        };
        if values.len() != raw.rows * raw.cols {
            return Err(format!(
                "a {}×{} matrix with {} values",
                raw.rows,
                raw.cols,
                values.len()
            ));
        }
        Ok(Mat {
            rows: raw.rows,
            cols: raw.cols,
            values,
        })
    }
}

/// Standard base64 (RFC 4648, with padding) to bytes.
fn base64_decode(text: &str) -> Result<Vec<u8>, String> {
    use base64::Engine;
    base64::engine::general_purpose::STANDARD
        .decode(text)
        .map_err(|e| format!("base64: {e}"))
}

#[derive(Deserialize)]
struct RneaDerivatives {
    dtau_dq: Mat,
    dtau_dv: Mat,
    /// One force per joint (njoints × 6, `[linear; angular]`, joint frames; joint 0 unused).
    fext: Vec<f64>,
    tau_fext: Vec<f64>,
    dtau_dq_fext: Mat,
}

#[derive(Deserialize)]
struct AbaDerivatives {
    ddq_dq: Mat,
    ddq_dv: Mat,
    minv: Mat,
}

#[derive(Deserialize)]
struct ConfigurationDerivatives {
    /// The tangent vector of `integrate(q, dv)`.
    dv: Vec<f64>,
    /// The second configuration of `difference(q, q1)`.
    q1: Vec<f64>,
    integrate_dq: Mat,
    integrate_dv: Mat,
    difference_dq0: Mat,
    difference_dq1: Mat,
}

#[derive(Deserialize)]
struct FrameDerivatives {
    velocity_local_dq: Mat,
    velocity_local_dv: Mat,
    velocity_lwa_dq: Mat,
    velocity_lwa_dv: Mat,
    acceleration_local_dq: Mat,
    acceleration_local_dv: Mat,
}

#[derive(Deserialize)]
struct ImpulseDerivatives {
    restitution: f64,
    dv_dq: Mat,
    dv_dv: Mat,
    dl_dq: Mat,
    dl_dv: Mat,
}

#[derive(Deserialize)]
struct ContactDerivatives {
    da_dq: Mat,
    da_dv: Mat,
    da_dtau: Mat,
    dl_dq: Mat,
    dl_dv: Mat,
    dl_dtau: Mat,
    impulses: Vec<ImpulseDerivatives>,
}

#[derive(Deserialize)]
struct Derivatives {
    rnea: RneaDerivatives,
    aba: AbaDerivatives,
    configuration: ConfigurationDerivatives,
    frames: BTreeMap<String, FrameDerivatives>,
    contacts: BTreeMap<String, ContactDerivatives>,
}

#[derive(Deserialize)]
struct State {
    /// Index of the state in the generator's seeded sequence (format 2; else its position in the file).
    #[serde(default)]
    index: Option<usize>,
    q: Vec<f64>,
    v: Vec<f64>,
    a: Vec<f64>,
    tau: Vec<f64>,
    frames: BTreeMap<String, FrameRecord>,
    com: Vec<f64>,
    vcom: Vec<f64>,
    jcom: Vec<f64>,
    rnea: Vec<f64>,
    mass_matrix: Vec<f64>,
    nle: Vec<f64>,
    gravity: Vec<f64>,
    aba: Vec<f64>,
    contacts: BTreeMap<String, ContactRecord>,
    /// Derivatives (format 2, on some states only).
    #[serde(default)]
    derivatives: Option<Derivatives>,
}

/// The worst error seen for one quantity.
#[derive(Clone, Default)]
struct Worst {
    /// `|a − b|∞ / max(1, |b|∞)`.
    rel: f64,
    /// `|a − b|∞` at that point.
    abs: f64,
    /// Where it was seen (state and item).
    at: String,
    /// Number of comparisons.
    count: usize,
    /// Relative tolerance of the quantity.
    tol: f64,
}

/// Comparison results of one golden file.
#[derive(Default)]
struct Report {
    worst: BTreeMap<String, Worst>,
    failures: Vec<String>,
}

impl Report {
    /// Compares `got` (Rust) with `want` (Pinocchio) as one quantity `name`, at `at`, to [`RTOL`].
    fn check(&mut self, name: &str, at: &str, got: &[f64], want: &[f64]) {
        self.check_tol(name, at, got, want, RTOL);
    }

    /// Compares a Rust matrix with a golden one (shape, then values) to [`DRTOL`].
    fn check_mat<R: Dim, C: Dim, S: RawStorage<f64, R, C>>(
        &mut self,
        name: &str,
        at: &str,
        got: &Matrix<f64, R, C, S>,
        want: &Mat,
    ) {
        if (got.nrows(), got.ncols()) != (want.rows, want.cols) {
            self.failures.push(format!(
                "{name} at {at}: {}×{} in Rust, {}×{} in the golden file",
                got.nrows(),
                got.ncols(),
                want.rows,
                want.cols
            ));
            return;
        }
        self.check_tol(name, at, &row_major(got), &want.values, DRTOL);
    }

    /// Compares `got` (Rust) with `want` (Pinocchio) as one quantity `name`, at `at`, to `rtol`.
    fn check_tol(&mut self, name: &str, at: &str, got: &[f64], want: &[f64], rtol: f64) {
        if got.len() != want.len() {
            self.failures.push(format!(
                "{name} at {at}: length {} in Rust, {} in the golden file",
                got.len(),
                want.len()
            ));
            return;
        }
        let mut err: f64 = 0.0;
        let mut worst_k = 0;
        for (k, (a, b)) in got.iter().zip(want).enumerate() {
            // A NaN anywhere must fail: it counts as an infinite error.
            let e = (a - b).abs();
            let e = if e.is_nan() { f64::INFINITY } else { e };
            if e > err {
                err = e;
                worst_k = k;
            }
        }
        let scale = want.iter().fold(1.0f64, |m, b| m.max(b.abs()));
        let rel = err / scale;
        let w = self.worst.entry(name.to_string()).or_default();
        w.count += 1;
        if rel >= w.rel {
            *w = Worst {
                rel,
                abs: err,
                at: at.to_string(),
                count: w.count,
                tol: rtol,
            };
        }
        if rel > rtol {
            self.failures.push(format!(
                "{name} at {at}: |Δ|∞ = {err:.3e} (relative {rel:.3e} > {rtol:e}); worst entry [{worst_k}]: Rust {:.17e}, Pinocchio {:.17e}; max(1, |golden|∞) = {scale:.6e}",
                got.get(worst_k).copied().unwrap_or(f64::NAN),
                want.get(worst_k).copied().unwrap_or(f64::NAN),
            ));
        }
    }

    fn print(&self, title: &str) {
        println!("{title}");
        println!(
            "  {:<52} {:>6} {:>7} {:>11} {:>11}  worst at",
            "quantity", "checks", "tol", "rel. err", "abs. err"
        );
        for (name, w) in &self.worst {
            let flag = if w.rel > w.tol { "  FAIL" } else { "" };
            println!(
                "  {name:<52} {:>6} {:>7.0e} {:>11.3e} {:>11.3e}  {}{flag}",
                w.count, w.tol, w.rel, w.abs, w.at
            );
        }
    }
}

fn row_major<R: Dim, C: Dim, S: RawStorage<f64, R, C>>(m: &Matrix<f64, R, C, S>) -> Vec<f64> {
    let mut out = Vec::with_capacity(m.nrows() * m.ncols());
    for r in 0..m.nrows() {
        for c in 0..m.ncols() {
            out.push(m[(r, c)]);
        }
    }
    out
}

fn row_major_6(j: &Matrix6xX<f64>) -> Vec<f64> {
    row_major(j)
}

fn placement_vec(m: &SE3) -> Vec<f64> {
    let mut out = Vec::with_capacity(12);
    for r in 0..3 {
        for c in 0..3 {
            out.push(m.rotation[(r, c)]);
        }
    }
    out.extend(m.translation.iter());
    out
}

fn motion_vec(m: &Motion) -> Vec<f64> {
    m.to_vector().iter().copied().collect()
}

fn dvec(x: &[f64]) -> DVector<f64> {
    DVector::from_row_slice(x)
}

/// The `*_golden.json` files of `dir`, sorted.
fn golden_files_in(dir: &Path) -> Vec<PathBuf> {
    let mut out: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.expect("directory entry").path())
        .filter(|p| {
            p.file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| n.ends_with("_golden.json"))
        })
        .collect();
    out.sort();
    out
}

/// The golden files of `tests/data`, then those of the directory named by `GAIT_GOLDEN_EXTRA_DIR` if set (to try
/// a new model before committing its golden file).
fn golden_files() -> Vec<PathBuf> {
    let mut out = golden_files_in(&data_dir());
    if let Some(extra) = std::env::var_os("GAIT_GOLDEN_EXTRA_DIR") {
        out.extend(golden_files_in(Path::new(&extra)));
    }
    out
}

fn load(path: &Path) -> (Golden, Model) {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let golden: Golden =
        serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert!(
        matches!(golden.format, 1 | 2),
        "{}: unknown golden format {}",
        path.display(),
        golden.format
    );
    let urdf = path
        .parent()
        .expect("a file has a parent")
        .join(&golden.urdf);
    let model = Model::from_urdf_file(&urdf).unwrap_or_else(|e| panic!("{e}"));
    (golden, model)
}

/// Checks the model summary: names and order of joints and frames, dimensions, mass and gravity.
fn check_model(golden: &Golden, model: &Model, report: &mut Report) {
    let s = &golden.model;
    let frame_names: Vec<&str> = model.frames.iter().map(|f| f.name.as_str()).collect();
    if model.names != s.joint_names {
        report.failures.push(format!(
            "joint names differ:\n  Rust      {:?}\n  Pinocchio {:?}",
            model.names, s.joint_names
        ));
    }
    if frame_names != s.frame_names {
        report.failures.push(format!(
            "frame names differ:\n  Rust      {frame_names:?}\n  Pinocchio {:?}",
            s.frame_names
        ));
    }
    if (model.nq, model.nv, model.njoints) != (s.nq, s.nv, s.njoints) {
        report.failures.push(format!(
            "(nq, nv, njoints) = {:?} in Rust, {:?} in Pinocchio",
            (model.nq, model.nv, model.njoints),
            (s.nq, s.nv, s.njoints)
        ));
    }
    report.check(
        "model.total_mass",
        "model",
        &[model.total_mass()],
        &[s.total_mass],
    );
    report.check(
        "model.gravity",
        "model",
        &motion_vec(&model.gravity),
        &s.gravity,
    );
}

/// Compares every quantity of one state.
fn check_state(golden: &Golden, model: &Model, data: &mut Data, k: usize, report: &mut Report) {
    let st = &golden.states[k];
    let (q, v, a, tau) = (dvec(&st.q), dvec(&st.v), dvec(&st.a), dvec(&st.tau));
    let nv = model.nv;
    let k = st.index.unwrap_or(k);
    let at = format!("state {k}");

    // Frames.
    compute_joint_jacobians(model, data, &q);
    forward_kinematics_acc(model, data, &q, &v, &a);
    update_frame_placements(model, data);
    let mut jac = Matrix6xX::zeros(nv);
    for name in &golden.frames {
        let fr = &st.frames[name];
        let Some(fid) = model.frame_id(name) else {
            report
                .failures
                .push(format!("the Rust model has no frame {name}"));
            continue;
        };
        let at = format!("state {k}, {name}");
        report.check(
            "frame.placement",
            &at,
            &placement_vec(&data.o_mf[fid]),
            &placement_vec(&fr.placement.to_se3()),
        );
        frame_jacobian(model, data, fid, ReferenceFrame::Local, &mut jac);
        report.check(
            "frame.jacobian_local",
            &at,
            &row_major_6(&jac),
            &fr.jacobian_local,
        );
        frame_jacobian(
            model,
            data,
            fid,
            ReferenceFrame::LocalWorldAligned,
            &mut jac,
        );
        report.check(
            "frame.jacobian_local_world_aligned",
            &at,
            &row_major_6(&jac),
            &fr.jacobian_local_world_aligned,
        );
        let vel = frame_velocity(model, data, fid, ReferenceFrame::Local);
        report.check(
            "frame.velocity_local",
            &at,
            &motion_vec(&vel),
            &fr.velocity_local,
        );
        let acc = frame_acceleration(model, data, fid, ReferenceFrame::Local);
        report.check(
            "frame.acceleration_local",
            &at,
            &motion_vec(&acc),
            &fr.acceleration_local,
        );
        let cacc = frame_classical_acceleration(model, data, fid, ReferenceFrame::Local);
        report.check(
            "frame.classical_acceleration_local",
            &at,
            &motion_vec(&cacc),
            &fr.classical_acceleration_local,
        );
    }

    // Centre of mass.
    let com = center_of_mass(model, data, &q);
    report.check("com", &at, com.as_slice(), &st.com);
    let (com2, vcom) = center_of_mass_velocity(model, data, &q, &v);
    report.check(
        "com (from center_of_mass_velocity)",
        &at,
        com2.as_slice(),
        &st.com,
    );
    report.check("vcom", &at, vcom.as_slice(), &st.vcom);
    let com3 = com_jacobian(model, data, &q);
    report.check("com (from com_jacobian)", &at, com3.as_slice(), &st.com);
    let mut jcom = Vec::with_capacity(3 * nv);
    for r in 0..3 {
        for c in 0..nv {
            jcom.push(data.jcom[(r, c)]);
        }
    }
    report.check("jcom", &at, &jcom, &st.jcom);

    // Dynamics.
    report.check(
        "rnea",
        &at,
        rnea(model, data, &q, &v, &a).as_slice(),
        &st.rnea,
    );
    let m = crba(model, data, &q);
    let mut mr = Vec::with_capacity(nv * nv);
    for r in 0..nv {
        for c in 0..nv {
            mr.push(m[(r, c)]);
        }
    }
    report.check("mass_matrix", &at, &mr, &st.mass_matrix);
    report.check(
        "nle",
        &at,
        nonlinear_effects(model, data, &q, &v).as_slice(),
        &st.nle,
    );
    report.check(
        "gravity",
        &at,
        generalized_gravity(model, data, &q).as_slice(),
        &st.gravity,
    );
    report.check(
        "aba",
        &at,
        aba(model, data, &q, &v, &tau).as_slice(),
        &st.aba,
    );
    if let Some(d) = &st.derivatives {
        check_derivatives(golden, model, data, st, d, &at, report);
    }

    // Contact and impulse dynamics.
    for set in &golden.contact_sets {
        let rec = &st.contacts[&set.name];
        let derivs = st.derivatives.as_ref().map(|d| &d.contacts[&set.name]);
        let mut contacts = Vec::new();
        for (c, r) in set.contacts.iter().zip(&rec.references) {
            let Some(fid) = model.frame_id(&c.frame) else {
                report.failures.push(format!(
                    "contact set {}: the Rust model has no frame {}",
                    set.name, c.frame
                ));
                return;
            };
            contacts.push(RigidContact {
                kind: c.kind,
                frame: fid,
                reference: r.to_se3(),
                gains: golden.gains,
            });
        }
        assert_eq!(
            contacts.len(),
            rec.references.len(),
            "{}: one reference per contact",
            set.name
        );
        let mut cd = ContactData::new(model, &contacts);
        let at = format!(
            "state {k}, {} (cond(J M⁻¹ Jᵀ) {:.1e})",
            set.name, rec.delassus_condition
        );
        match contact_dynamics(model, data, &mut cd, &contacts, &q, &v, &tau, 0.0) {
            Ok(()) => {
                report.check(
                    &format!("contact[{}].gamma", set.name),
                    &at,
                    cd.gamma.as_slice(),
                    &rec.gamma,
                );
                report.check(
                    &format!("contact[{}].ddq", set.name),
                    &at,
                    data.ddq.as_slice(),
                    &rec.ddq,
                );
                report.check(
                    &format!("contact[{}].lambda", set.name),
                    &at,
                    cd.lambda.as_slice(),
                    &rec.lambda,
                );
                if let Some(d) = derivs {
                    contact_dynamics_derivatives(model, data, &mut cd, &contacts, &q, &v);
                    let name = |x: &str| format!("contact[{}].{x}", set.name);
                    report.check_mat(&name("da_dq"), &at, &cd.da_dq, &d.da_dq);
                    report.check_mat(&name("da_dv"), &at, &cd.da_dv, &d.da_dv);
                    report.check_mat(&name("da_dtau"), &at, &cd.da_dtau, &d.da_dtau);
                    report.check_mat(&name("dl_dq"), &at, &cd.dl_dq, &d.dl_dq);
                    report.check_mat(&name("dl_dv"), &at, &cd.dl_dv, &d.dl_dv);
                    report.check_mat(&name("dl_dtau"), &at, &cd.dl_dtau, &d.dl_dtau);
                }
            }
            Err(e) => report
                .failures
                .push(format!("contact_dynamics at {at}: {e}")),
        }
        if let Some(d) = derivs {
            assert_eq!(
                d.impulses.len(),
                rec.impulses.len(),
                "{}: one impulse derivative record per impulse",
                set.name
            );
        }
        for (i, imp) in rec.impulses.iter().enumerate() {
            let e = imp.restitution;
            let at = format!("{at}, e = {e}");
            match impulse_dynamics(model, data, &mut cd, &contacts, &q, &v, e, 0.0) {
                Ok(()) => {
                    report.check(
                        &format!("impulse[{}].v_plus", set.name),
                        &at,
                        cd.v_plus.as_slice(),
                        &imp.v_plus,
                    );
                    report.check(
                        &format!("impulse[{}].impulse", set.name),
                        &at,
                        cd.lambda.as_slice(),
                        &imp.impulse,
                    );
                    if let Some(d) = derivs.map(|d| &d.impulses[i]) {
                        assert_eq!(d.restitution, e, "{}: impulse derivative order", set.name);
                        impulse_dynamics_derivatives(model, data, &mut cd, &contacts, &q, &v, e);
                        let name = |x: &str| format!("impulse[{}].{x}", set.name);
                        report.check_mat(&name("dv_dq"), &at, &cd.da_dq, &d.dv_dq);
                        report.check_mat(&name("dv_dv"), &at, &cd.da_dv, &d.dv_dv);
                        report.check_mat(&name("dl_dq"), &at, &cd.dl_dq, &d.dl_dq);
                        report.check_mat(&name("dl_dv"), &at, &cd.dl_dv, &d.dl_dv);
                    }
                }
                Err(err) => report
                    .failures
                    .push(format!("impulse_dynamics at {at}: {err}")),
            }
        }
    }
}

/// Compares the RNEA, ABA, configuration-space and frame derivatives of one state (the contact and impulse ones
/// are compared with the contact dynamics).
fn check_derivatives(
    golden: &Golden,
    model: &Model,
    data: &mut Data,
    st: &State,
    d: &Derivatives,
    at: &str,
    report: &mut Report,
) {
    let (q, v, a, tau) = (dvec(&st.q), dvec(&st.v), dvec(&st.a), dvec(&st.tau));
    let nv = model.nv;

    // RNEA derivatives, then with the external forces.
    rnea_derivatives(model, data, &q, &v, &a, None);
    report.check_mat(
        "rnea_derivatives.dtau_dq",
        at,
        &data.dtau_dq,
        &d.rnea.dtau_dq,
    );
    report.check_mat(
        "rnea_derivatives.dtau_dv",
        at,
        &data.dtau_dv,
        &d.rnea.dtau_dv,
    );
    report.check_tol(
        "rnea_derivatives.m",
        at,
        &row_major(&data.m),
        &st.mass_matrix,
        DRTOL,
    );
    let fx = &d.rnea.fext;
    assert_eq!(fx.len(), 6 * model.njoints, "fext: one force per joint");
    let fext: Vec<Force> = (0..model.njoints)
        .map(|j| Force {
            linear: Vector3::new(fx[6 * j], fx[6 * j + 1], fx[6 * j + 2]),
            angular: Vector3::new(fx[6 * j + 3], fx[6 * j + 4], fx[6 * j + 5]),
        })
        .collect();
    rnea_derivatives(model, data, &q, &v, &a, Some(&fext));
    report.check_tol(
        "rnea_derivatives.tau (fext)",
        at,
        data.tau.as_slice(),
        &d.rnea.tau_fext,
        DRTOL,
    );
    report.check_mat(
        "rnea_derivatives.dtau_dq (fext)",
        at,
        &data.dtau_dq,
        &d.rnea.dtau_dq_fext,
    );
    // External forces in joint frames do not depend on v: the golden ∂τ/∂v is the one without them.
    report.check_mat(
        "rnea_derivatives.dtau_dv (fext)",
        at,
        &data.dtau_dv,
        &d.rnea.dtau_dv,
    );

    // ABA derivatives.
    if aba_derivatives(model, data, &q, &v, &tau) {
        report.check_mat("aba_derivatives.ddq_dq", at, &data.ddq_dq, &d.aba.ddq_dq);
        report.check_mat("aba_derivatives.ddq_dv", at, &data.ddq_dv, &d.aba.ddq_dv);
        report.check_mat("aba_derivatives.minv", at, &data.minv, &d.aba.minv);
    } else {
        report.failures.push(format!(
            "aba_derivatives at {at}: M is not positive definite"
        ));
    }

    // Configuration space.
    let c = &d.configuration;
    let (dv, q1) = (dvec(&c.dv), dvec(&c.q1));
    let mut j = DMatrix::zeros(nv, nv);
    jintegrate(model, &q, &dv, Argument::First, &mut j);
    report.check_mat("jintegrate (q)", at, &j, &c.integrate_dq);
    jintegrate(model, &q, &dv, Argument::Second, &mut j);
    report.check_mat("jintegrate (v)", at, &j, &c.integrate_dv);
    jdifference(model, &q, &q1, Argument::First, &mut j);
    report.check_mat("jdifference (q0)", at, &j, &c.difference_dq0);
    jdifference(model, &q, &q1, Argument::Second, &mut j);
    report.check_mat("jdifference (q1)", at, &j, &c.difference_dq1);

    // Frame velocity and acceleration derivatives.
    forward_kinematics_derivatives(model, data, &q, &v, &a);
    let (mut d1, mut d2, mut d3) = (
        Matrix6xX::zeros(nv),
        Matrix6xX::zeros(nv),
        Matrix6xX::zeros(nv),
    );
    for name in &golden.derivative_frames {
        let Some(fid) = model.frame_id(name) else {
            report
                .failures
                .push(format!("the Rust model has no frame {name}"));
            continue;
        };
        let Some(fd) = d.frames.get(name) else {
            report
                .failures
                .push(format!("{at}: no derivative record for frame {name}"));
            continue;
        };
        let at = format!("{at}, {name}");
        frame_velocity_derivatives(model, data, fid, ReferenceFrame::Local, &mut d1, &mut d2);
        report.check_mat(
            "frame_velocity_derivatives.local.dq",
            &at,
            &d1,
            &fd.velocity_local_dq,
        );
        report.check_mat(
            "frame_velocity_derivatives.local.dv",
            &at,
            &d2,
            &fd.velocity_local_dv,
        );
        frame_velocity_derivatives(
            model,
            data,
            fid,
            ReferenceFrame::LocalWorldAligned,
            &mut d1,
            &mut d2,
        );
        report.check_mat(
            "frame_velocity_derivatives.lwa.dq",
            &at,
            &d1,
            &fd.velocity_lwa_dq,
        );
        report.check_mat(
            "frame_velocity_derivatives.lwa.dv",
            &at,
            &d2,
            &fd.velocity_lwa_dv,
        );
        frame_acceleration_derivatives(model, data, fid, &mut d1, &mut d2, &mut d3);
        report.check_mat(
            "frame_acceleration_derivatives.dv_dq",
            &at,
            &d1,
            &fd.velocity_local_dq,
        );
        report.check_mat(
            "frame_acceleration_derivatives.da_dq",
            &at,
            &d2,
            &fd.acceleration_local_dq,
        );
        report.check_mat(
            "frame_acceleration_derivatives.da_dv",
            &at,
            &d3,
            &fd.acceleration_local_dv,
        );
    }
}

/// The states a set of golden files held.
#[derive(Default)]
struct Coverage {
    /// Indices of the states in the generator's sequence.
    states: Vec<usize>,
    /// Indices of those with derivatives.
    with_derivatives: Vec<usize>,
}

/// Loads one golden file and compares everything in it.
fn run(path: &Path, coverage: &mut Coverage) -> (Report, String) {
    let (golden, model) = load(path);
    let mut report = Report::default();
    let file = path
        .file_name()
        .and_then(|n| n.to_str())
        .unwrap_or("?")
        .to_string();
    let title = format!(
        "{file} (Pinocchio {}, nq {}, nv {}, {} states, {} with derivatives)",
        golden.pinocchio_version,
        golden.model.nq,
        golden.model.nv,
        golden.states.len(),
        golden
            .states
            .iter()
            .filter(|s| s.derivatives.is_some())
            .count()
    );
    check_model(&golden, &model, &mut report);
    if !report.failures.is_empty() {
        // Indices would not line up: stop at the structural mismatch.
        return (report, title);
    }
    let mut data = Data::new(&model);
    for k in 0..golden.states.len() {
        check_state(&golden, &model, &mut data, k, &mut report);
        let st = &golden.states[k];
        let index = st.index.unwrap_or(k);
        coverage.states.push(index);
        if st.derivatives.is_some() {
            coverage.with_derivatives.push(index);
        }
    }
    (report, title)
}

impl Report {
    /// Adds another file's results: the worst error per quantity over both, the failures prefixed by `file`.
    fn merge(&mut self, other: Report, file: &str) {
        for (name, w) in other.worst {
            let e = self.worst.entry(name).or_default();
            let count = e.count + w.count;
            if w.rel >= e.rel {
                *e = w;
            }
            e.count = count;
        }
        self.failures
            .extend(other.failures.into_iter().map(|f| format!("{file}: {f}")));
    }
}

fn data_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests")
        .join("data")
}

/// The golden files of the default subject s01 near the origin: its states are split over
/// `s01_part<N>_golden.json` files to keep each file under 4 MB.
fn s01_parts() -> Vec<PathBuf> {
    golden_files_in(&data_dir())
        .into_iter()
        .filter(|p| is_s01_part(p))
        .collect()
}

fn is_s01_part(p: &Path) -> bool {
    p.file_name()
        .and_then(|n| n.to_str())
        .is_some_and(|n| n.starts_with("s01_part") && n.ends_with("_golden.json"))
}

/// Whether a golden file of `tests/data` has a test of its own below.
fn is_named(p: &Path) -> bool {
    let name = p.file_name().and_then(|f| f.to_str()).unwrap_or("");
    p.parent() == Some(data_dir().as_path())
        && (is_s01_part(p) || ["toy_humanoid_golden.json", "s01_far_golden.json"].contains(&name))
}

/// Checks the given golden files, prints the worst error per quantity over all of them and panics with every
/// failed comparison; returns the states they held.
fn assert_matches(title: &str, files: &[PathBuf]) -> Coverage {
    let mut coverage = Coverage::default();
    let mut all = Report::default();
    let mut titles = Vec::new();
    for path in files {
        let (report, t) = run(path, &mut coverage);
        let file = path
            .file_name()
            .and_then(|n| n.to_str())
            .unwrap_or("?")
            .to_string();
        all.merge(report, &file);
        titles.push(t);
    }
    if files.is_empty() {
        return coverage;
    }
    all.print(&format!(
        "{title}: worst error per quantity over\n  {}",
        titles.join("\n  ")
    ));
    let failures = &all.failures;
    if !failures.is_empty() {
        let shown = failures.len().min(40);
        panic!(
            "{} comparison(s) with Pinocchio failed (first {shown} shown):\n{}",
            failures.len(),
            failures[..shown].join("\n")
        );
    }
    coverage
}

/// The hand-written toy humanoid (`toy_humanoid.urdf`).
#[test]
fn toy_humanoid_matches_pinocchio() {
    let c = assert_matches(
        "toy humanoid",
        &[data_dir().join("toy_humanoid_golden.json")],
    );
    assert!(
        c.with_derivatives.len() >= 20,
        "toy: {} states with derivatives",
        c.with_derivatives.len()
    );
}

/// The default subject s01 (`s01.urdf`, generated by `gait model build`), base within 1 m of the world origin:
/// at least 20 states, all with derivatives, over the `s01_part*` files.
#[test]
fn s01_matches_pinocchio() {
    let files = s01_parts();
    assert!(!files.is_empty(), "no s01_part*_golden.json in tests/data");
    let mut c = assert_matches("s01", &files);
    c.states.sort_unstable();
    let n = c.states.len();
    assert!(n >= 20, "s01: only {n} golden states");
    assert!(
        c.states.windows(2).all(|w| w[0] != w[1]),
        "s01: a state is in two part files: {:?}",
        c.states
    );
    assert_eq!(
        c.with_derivatives.len(),
        n,
        "s01: every state must carry derivatives"
    );
}

/// The same joint states of s01 with the base up to 10 m from the world origin in each axis, as after a few
/// strides of walking: Pinocchio's results do not depend on where the model stands.
#[test]
fn s01_far_from_origin_matches_pinocchio() {
    let c = assert_matches(
        "s01 far from the origin",
        &[data_dir().join("s01_far_golden.json")],
    );
    assert!(!c.with_derivatives.is_empty(), "s01_far: no derivatives");
}

/// Any other golden file in `tests/data`, and those in `GAIT_GOLDEN_EXTRA_DIR`.
#[test]
fn other_golden_files_match_pinocchio() {
    let files: Vec<PathBuf> = golden_files()
        .into_iter()
        .filter(|p| !is_named(p))
        .collect();
    assert_matches("other golden files", &files);
}

/// The comparison itself must be able to fail: a golden value moved by more than the tolerance is reported.
#[test]
fn a_perturbed_golden_value_is_caught() {
    let (mut golden, model) = load(&data_dir().join("toy_humanoid_golden.json"));
    let mut data = Data::new(&model);
    let st = &mut golden.states[0];
    let m01 = &mut st.mass_matrix[1];
    *m01 += 1e-7 * m01.abs().max(1.0);
    let lambda = &mut st
        .contacts
        .values_mut()
        .next()
        .expect("a contact set")
        .lambda;
    let scale = lambda.iter().fold(1.0f64, |m, x| m.max(x.abs()));
    lambda[0] += 1e-7 * scale;
    // Derivatives are compared to 1e-8: a move of 1e-7 relative must be caught too.
    let d = st.derivatives.as_mut().expect("derivatives at state 0");
    for m in [
        &mut d.rnea.dtau_dq,
        &mut d.contacts.values_mut().next().expect("a contact set").da_dq,
    ] {
        let scale = m.values.iter().fold(1.0f64, |s, x| s.max(x.abs()));
        m.values[m.cols + 1] += 1e-7 * scale;
    }
    let mut perturbed = Report::default();
    check_state(&golden, &model, &mut data, 0, &mut perturbed);
    let new = &perturbed.failures;
    assert!(
        perturbed
            .failures
            .iter()
            .any(|f| f.starts_with("mass_matrix at state 0")),
        "{new:?}"
    );
    assert!(
        perturbed
            .failures
            .iter()
            .any(|f| f.contains("].lambda at state 0")),
        "{new:?}"
    );
    for q in ["rnea_derivatives.dtau_dq at state 0", "].da_dq at state 0"] {
        assert!(
            perturbed.failures.iter().any(|f| f.contains(q)),
            "{q}: {new:?}"
        );
    }
}

/// The base64 matrix encoding decodes to the float64 values the generator wrote (numpy's `'<f8'` bytes).
#[test]
fn base64_matrices_decode() {
    // [[1.0, -2.5], [0.1, 0.0]], row-major little-endian float64, as `base64.b64encode` gives it.
    let raw: Mat = serde_json::from_str(
        r#"{"rows": 2, "cols": 2, "f64le": "AAAAAAAA8D8AAAAAAAAEwJqZmZmZmbk/AAAAAAAAAAA="}"#,
    )
    .expect("decodes");
    assert_eq!(raw.values, vec![1.0, -2.5, 0.1, 0.0]);
    let text: Mat =
        serde_json::from_str(r#"{"rows": 1, "cols": 2, "data": [3.0, 4.0]}"#).expect("decodes");
    assert_eq!((text.rows, text.cols, text.values), (1, 2, vec![3.0, 4.0]));
    assert!(serde_json::from_str::<Mat>(r#"{"rows": 2, "cols": 2, "data": [3.0]}"#).is_err());
    assert!(serde_json::from_str::<Mat>(r#"{"rows": 1, "cols": 1, "f64le": "AAAA"}"#).is_err());
    assert!(base64_decode("AAA*").is_err());
    // Padding: 1 and 2 bytes.
    assert_eq!(base64_decode("/w==").unwrap(), vec![255]);
    assert_eq!(base64_decode("AAE=").unwrap(), vec![0, 1]);
}
