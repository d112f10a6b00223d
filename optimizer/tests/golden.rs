//! Golden test of the rigid-body dynamics against Pinocchio 4.1.
//!
//! Every `tests/data/*_golden.json` (made by `tools/pinocchio_golden.py`, see `tools/README.md`) names a URDF
//! (path relative to the JSON) and holds Pinocchio's results at a set of random states. The Rust model built from
//! the same URDF must have the same joints, frames, dimensions and mass, and every recorded quantity must agree to
//! `|a − b|∞ ≤ 1e-9 · max(1, |b|∞)` per quantity. Each committed golden file has its own test, so that a failure
//! names the model and the states it concerns. The worst error of each quantity is printed
//! (`cargo test -p gait-optimizer --test golden -- --nocapture`).

use gait_optimizer::algorithms::contact::{
    ContactData, ContactKind, RigidContact, contact_dynamics, impulse_dynamics,
};
use gait_optimizer::algorithms::{
    ReferenceFrame, aba, center_of_mass, center_of_mass_velocity, com_jacobian,
    compute_joint_jacobians, crba, forward_kinematics_acc, frame_acceleration,
    frame_classical_acceleration, frame_jacobian, frame_velocity, generalized_gravity,
    nonlinear_effects, rnea, update_frame_placements,
};
use gait_optimizer::multibody::{Data, Model};
use gait_optimizer::spatial::{Motion, SE3};
use nalgebra::{DVector, Matrix3, Matrix6xX, Vector3};
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Relative tolerance of every comparison.
const RTOL: f64 = 1e-9;

#[derive(Deserialize)]
struct Golden {
    format: u32,
    pinocchio_version: String,
    urdf: String,
    model: ModelSummary,
    frames: Vec<String>,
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

#[derive(Deserialize)]
struct State {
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
}

/// Comparison results of one golden file.
#[derive(Default)]
struct Report {
    worst: BTreeMap<String, Worst>,
    failures: Vec<String>,
}

impl Report {
    /// Compares `got` (Rust) with `want` (Pinocchio) as one quantity `name`, at `at`.
    fn check(&mut self, name: &str, at: &str, got: &[f64], want: &[f64]) {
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
            };
        }
        if rel > RTOL {
            self.failures.push(format!(
                "{name} at {at}: |Δ|∞ = {err:.3e} (relative {rel:.3e} > {RTOL:e}); worst entry [{worst_k}]: Rust {:.17e}, Pinocchio {:.17e}; max(1, |golden|∞) = {scale:.6e}",
                got.get(worst_k).copied().unwrap_or(f64::NAN),
                want.get(worst_k).copied().unwrap_or(f64::NAN),
            ));
        }
    }

    fn print(&self, title: &str) {
        println!("{title}");
        println!(
            "  {:<44} {:>6} {:>11} {:>11}  worst at",
            "quantity", "checks", "rel. err", "abs. err"
        );
        for (name, w) in &self.worst {
            println!(
                "  {name:<44} {:>6} {:>11.3e} {:>11.3e}  {}",
                w.count, w.rel, w.abs, w.at
            );
        }
    }
}

fn row_major_6(j: &Matrix6xX<f64>) -> Vec<f64> {
    let mut out = Vec::with_capacity(6 * j.ncols());
    for r in 0..6 {
        for c in 0..j.ncols() {
            out.push(j[(r, c)]);
        }
    }
    out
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
    assert_eq!(
        golden.format,
        1,
        "{}: unknown golden format",
        path.display()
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

    // Contact and impulse dynamics.
    for set in &golden.contact_sets {
        let rec = &st.contacts[&set.name];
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
            }
            Err(e) => report
                .failures
                .push(format!("contact_dynamics at {at}: {e}")),
        }
        for imp in &rec.impulses {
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
                }
                Err(err) => report
                    .failures
                    .push(format!("impulse_dynamics at {at}: {err}")),
            }
        }
    }
}

/// Loads one golden file and compares everything in it.
fn run(path: &Path) -> Report {
    let (golden, model) = load(path);
    let mut report = Report::default();
    check_model(&golden, &model, &mut report);
    if !report.failures.is_empty() {
        // Indices would not line up: stop at the structural mismatch.
        return report;
    }
    let mut data = Data::new(&model);
    for k in 0..golden.states.len() {
        check_state(&golden, &model, &mut data, k, &mut report);
    }
    report.print(&format!(
        "{} (Pinocchio {}, nq {}, nv {}, {} states): worst error per quantity",
        path.file_name().and_then(|n| n.to_str()).unwrap_or("?"),
        golden.pinocchio_version,
        golden.model.nq,
        golden.model.nv,
        golden.states.len()
    ));
    report
}

/// The golden files that have a test of their own below.
const NAMED: [&str; 3] = [
    "toy_humanoid_golden.json",
    "s01_golden.json",
    "s01_far_golden.json",
];

fn data_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests")
        .join("data")
}

/// Checks the given golden files and panics with every failed comparison.
fn assert_matches(files: &[PathBuf]) {
    let mut failures = Vec::new();
    for path in files {
        let report = run(path);
        let name = path
            .file_name()
            .and_then(|n| n.to_str())
            .unwrap_or("?")
            .to_string();
        failures.extend(report.failures.into_iter().map(|f| format!("{name}: {f}")));
    }
    if !failures.is_empty() {
        let shown = failures.len().min(40);
        panic!(
            "{} comparison(s) with Pinocchio failed (first {shown} shown):\n{}",
            failures.len(),
            failures[..shown].join("\n")
        );
    }
}

/// The hand-written toy humanoid (`toy_humanoid.urdf`).
#[test]
fn toy_humanoid_matches_pinocchio() {
    assert_matches(&[data_dir().join("toy_humanoid_golden.json")]);
}

/// The default subject s01 (`s01.urdf`, generated by `gait model build`), base within 1 m of the world origin.
#[test]
fn s01_matches_pinocchio() {
    assert_matches(&[data_dir().join("s01_golden.json")]);
}

/// The same joint states of s01 with the base up to 10 m from the world origin in each axis, as after a few
/// strides of walking: Pinocchio's results do not depend on where the model stands.
#[test]
fn s01_far_from_origin_matches_pinocchio() {
    assert_matches(&[data_dir().join("s01_far_golden.json")]);
}

/// Any other golden file in `tests/data`, and those in `GAIT_GOLDEN_EXTRA_DIR`.
#[test]
fn other_golden_files_match_pinocchio() {
    let files: Vec<PathBuf> = golden_files()
        .into_iter()
        .filter(|p| {
            p.parent() != Some(data_dir().as_path())
                || !NAMED
                    .iter()
                    .any(|n| p.file_name().and_then(|f| f.to_str()) == Some(n))
        })
        .collect();
    assert_matches(&files);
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
}
