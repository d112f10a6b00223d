//! The optimized plan of an output directory (`model.urdf`, `trajectory.csv`, `gains.bin`), checked against the
//! model, its kinematics at the nodes, and the plan-vs-floor check done before any replay.

use crate::config::PlanCheckConfig;
use crate::error::ValidateError;
use gait_optimizer::algorithms::configuration;
use gait_optimizer::algorithms::contact::ContactKind;
use gait_optimizer::algorithms::{forward_kinematics, update_frame_placements};
use gait_optimizer::gait::trajectory::{FOOT_POINTS, Gains, Trajectory};
use gait_optimizer::multibody::{Data, JointKind, Model};
pub use gait_optimizer::outputs::{CheckCounts, ContactCheck, PlanCheck};
use nalgebra::{DVector, Matrix3, Vector3};
use std::path::Path;

/// File names inside an output directory.
pub const MODEL_FILE: &str = "model.urdf";
/// The trajectory file.
pub const TRAJECTORY_FILE: &str = "trajectory.csv";
/// The gains file.
pub const GAINS_FILE: &str = "gains.bin";

/// A plan with its model, consistent with each other (checked by [`Plan::new`]).
#[derive(Clone, Debug)]
pub struct Plan {
    /// The subject's model.
    pub model: Model,
    /// The trajectory (quaternions normalized).
    pub traj: Trajectory,
    /// The gains, one per running node.
    pub gains: Gains,
    /// Per node, per contact frame of the trajectory: the frame's placement at `q_k` (world), from the model.
    pub frames: Vec<Vec<(Vector3<f64>, Matrix3<f64>)>>,
    /// Model frame index of each contact frame of the trajectory.
    pub frame_ids: Vec<usize>,
}

/// The joint names of a model in `q` order after the free flyer (the trajectory's joint columns).
pub fn joint_names(model: &Model) -> Vec<String> {
    let mut j: Vec<(usize, String)> = (1..model.njoints)
        .filter(|&j| matches!(model.kinds[j], JointKind::Revolute { .. }))
        .map(|j| (model.idx_q[j], model.names[j].clone()))
        .collect();
    j.sort();
    j.into_iter().map(|(_, n)| n).collect()
}

fn plan_err(file: &Path, message: impl Into<String>) -> ValidateError {
    ValidateError::Plan {
        file: file.display().to_string(),
        message: message.into(),
    }
}

impl Plan {
    /// Reads `model.urdf`, `trajectory.csv` and `gains.bin` of `dir` and checks them against each other.
    pub fn load(dir: &Path) -> Result<Plan, ValidateError> {
        if !dir.is_dir() {
            return Err(ValidateError::Io {
                file: dir.display().to_string(),
                source: std::io::Error::new(std::io::ErrorKind::NotFound, "no such directory"),
            });
        }
        let urdf = dir.join(MODEL_FILE);
        let tpath = dir.join(TRAJECTORY_FILE);
        let gpath = dir.join(GAINS_FILE);
        for p in [&urdf, &tpath, &gpath] {
            if !p.is_file() {
                return Err(ValidateError::Io {
                    file: p.display().to_string(),
                    source: std::io::Error::new(std::io::ErrorKind::NotFound, "no such file"),
                });
            }
        }
        let model = Model::from_urdf_file(&urdf)?;
        let text = std::fs::read_to_string(&tpath).map_err(|source| ValidateError::Io {
            file: tpath.display().to_string(),
            source,
        })?;
        let traj = Trajectory::from_csv_str(&text, &tpath.display().to_string())?;
        let bytes = std::fs::read(&gpath).map_err(|source| ValidateError::Io {
            file: gpath.display().to_string(),
            source,
        })?;
        let gains = Gains::from_bytes(&bytes, &gpath.display().to_string())?;
        Plan::new(model, traj, gains, &tpath, &gpath, &urdf)
    }

    /// Checks a plan's parts against each other (the paths only name the sources in errors) and computes the
    /// contact frames' placements at the nodes.
    pub fn new(
        model: Model,
        mut traj: Trajectory,
        gains: Gains,
        traj_file: &Path,
        gains_file: &Path,
        model_file: &Path,
    ) -> Result<Plan, ValidateError> {
        if !model.has_free_flyer() {
            return Err(plan_err(model_file, "the model has no free-flyer root"));
        }
        let names = joint_names(&model);
        if traj.joint_names != names {
            let at = names
                .iter()
                .zip(&traj.joint_names)
                .position(|(a, b)| a != b)
                .unwrap_or(names.len().min(traj.joint_names.len()));
            return Err(plan_err(
                traj_file,
                format!(
                    "{} joint columns, {} has {} joints; first difference at joint {}: trajectory '{}', model '{}'",
                    traj.joint_names.len(),
                    model_file.display(),
                    names.len(),
                    at + 1,
                    traj.joint_names.get(at).map_or("none", String::as_str),
                    names.get(at).map_or("none", String::as_str)
                ),
            ));
        }
        traj.check(&traj_file.display().to_string())?;
        let n = traj.len();
        if n < 2 {
            return Err(plan_err(
                traj_file,
                format!("{n} node(s): at least one running node and the terminal one are needed"),
            ));
        }
        for k in 0..n {
            if !traj.time[k].is_finite()
                || traj.q[k]
                    .iter()
                    .chain(traj.v[k].iter())
                    .chain(traj.tau[k].iter())
                    .any(|x| !x.is_finite())
            {
                return Err(plan_err(
                    traj_file,
                    format!("row {}: non-finite values", k + 1),
                ));
            }
            if k > 0 && !(traj.time[k] > traj.time[k - 1]) {
                return Err(plan_err(
                    traj_file,
                    format!(
                        "row {}: time {} does not increase (previous {})",
                        k + 1,
                        traj.time[k],
                        traj.time[k - 1]
                    ),
                ));
            }
            let qn = traj.q[k].rows(3, 4).norm();
            if !(qn > 0.5 && qn < 1.5) {
                return Err(plan_err(
                    traj_file,
                    format!("row {}: base quaternion of norm {qn}", k + 1),
                ));
            }
            configuration::normalize(&model, &mut traj.q[k]);
        }
        let (nu, ndx) = (model.nu(), 2 * model.nv);
        if gains.k.len() != n - 1 {
            return Err(plan_err(
                gains_file,
                format!(
                    "{} gain matrices, {} has {} running nodes",
                    gains.k.len(),
                    traj_file.display(),
                    n - 1
                ),
            ));
        }
        if let Some((i, g)) = gains
            .k
            .iter()
            .enumerate()
            .find(|(_, g)| g.shape() != (nu, ndx))
        {
            return Err(plan_err(
                gains_file,
                format!(
                    "gain matrix {i} is {} x {}, the model needs nu x ndx = {nu} x {ndx}",
                    g.nrows(),
                    g.ncols()
                ),
            ));
        }
        if gains.k.iter().any(|g| g.iter().any(|x| !x.is_finite())) {
            return Err(plan_err(gains_file, "non-finite gains"));
        }
        let mut frame_ids = Vec::new();
        for (name, _) in &traj.contact_frames {
            frame_ids.push(model.frame_id(name).ok_or_else(|| {
                plan_err(
                    traj_file,
                    format!(
                        "contact frame '{name}' is not a frame of {}",
                        model_file.display()
                    ),
                )
            })?);
        }
        for p in FOOT_POINTS {
            if model.frame_id(p).is_none() {
                return Err(plan_err(
                    model_file,
                    format!("the model has no frame '{p}' (a foot point of the trajectory)"),
                ));
            }
        }
        let mut data = Data::new(&model);
        let frames = traj
            .q
            .iter()
            .map(|q| {
                forward_kinematics(&model, &mut data, q);
                update_frame_placements(&model, &mut data);
                frame_ids
                    .iter()
                    .map(|&f| (data.o_mf[f].translation, data.o_mf[f].rotation))
                    .collect()
            })
            .collect();
        Ok(Plan {
            model,
            traj,
            gains,
            frames,
            frame_ids,
        })
    }

    /// Number of running nodes.
    pub fn nodes(&self) -> usize {
        self.traj.len() - 1
    }

    /// Whether contact frame `c` is active at node `k` (a force column above `threshold`).
    pub fn active(&self, k: usize, c: usize, threshold: f64) -> bool {
        self.traj.forces[k][c].iter().any(|f| f.abs() > threshold)
    }

    /// The total planned contact force (world) and moment about the world origin at node `k`.
    pub fn total_wrench(&self, k: usize) -> (Vector3<f64>, Vector3<f64>) {
        let mut f = Vector3::zeros();
        let mut m = Vector3::zeros();
        for (c, w) in self.traj.forces[k].iter().enumerate() {
            let fc = Vector3::new(w[0], w[1], w[2]);
            let tc = Vector3::new(w[3], w[4], w[5]);
            let p = self.frames[k][c].0;
            f += fc;
            m += p.cross(&fc) + tc;
        }
        (f, m)
    }

    /// The plan's state at time `t` within node `k`'s interval: node `k`'s state, or (if `interpolate`) the
    /// state interpolated on the manifold towards node `k + 1`.
    pub fn reference(&self, k: usize, t: f64, interpolate: bool) -> (DVector<f64>, DVector<f64>) {
        let tr = &self.traj;
        if !interpolate || k + 1 >= tr.len() {
            return (tr.q[k].clone(), tr.v[k].clone());
        }
        let s = ((t - tr.time[k]) / (tr.time[k + 1] - tr.time[k])).clamp(0.0, 1.0);
        let dq = configuration::difference(&self.model, &tr.q[k], &tr.q[k + 1]) * s;
        let q = configuration::integrate(&self.model, &tr.q[k], &dq);
        let v = &tr.v[k] + (&tr.v[k + 1] - &tr.v[k]) * s;
        (q, v)
    }
}

/// Which foot a frame or point belongs to, from its name's `_r`/`_l` suffix (the optimizer's one parse).
pub use gait_optimizer::gait::foot::side_of_name as side_of;

fn max_opt(a: Option<f64>, b: f64) -> Option<f64> {
    Some(a.map_or(b, |a| a.max(b)))
}

fn min_opt(a: Option<f64>, b: f64) -> Option<f64> {
    Some(a.map_or(b, |a| a.min(b)))
}

/// Checks the plan against the floor: active contact points at the floor height, flat feet flat, forces in
/// the friction cone and unilateral. Running nodes only (the terminal row repeats the last forces).
pub fn plan_check(plan: &Plan, floor_height: f64, cfg: &PlanCheckConfig) -> PlanCheck {
    let tr = &plan.traj;
    let tol_h = cfg.floor_tolerance_mm * 1e-3;
    let mut out = PlanCheck {
        ok: true,
        floor_height,
        mu: cfg.mu,
        floor_tolerance_mm: cfg.floor_tolerance_mm,
        flat_tolerance_deg: cfg.flat_tolerance_deg,
        max_height_error_mm: 0.0,
        max_tilt_deg: None,
        max_friction_ratio: None,
        min_fz_n: None,
        contacts: Vec::new(),
        violations: Vec::new(),
    };
    let note = |v: &mut Vec<String>, s: String| {
        if v.len() < 20 {
            v.push(s);
        }
    };
    for (c, (name, kind)) in tr.contact_frames.iter().enumerate() {
        let six = *kind == ContactKind::Placement6D;
        let mut cc = ContactCheck {
            frame: name.clone(),
            kind: if six {
                ContactKind::Placement6D
            } else {
                ContactKind::Point3D
            },
            active_nodes: 0,
            max_height_error_mm: 0.0,
            max_foot_point_height_error_mm: None,
            max_tilt_deg: None,
            max_friction_ratio: None,
            min_fz_n: None,
            violations: CheckCounts::default(),
        };
        let foot_points: Vec<usize> = FOOT_POINTS
            .iter()
            .enumerate()
            .filter(|(_, p)| side_of(p).is_some() && side_of(p) == side_of(name))
            .map(|(i, _)| i)
            .collect();
        for k in 0..plan.nodes() {
            if !plan.active(k, c, cfg.active_force_n) {
                continue;
            }
            cc.active_nodes += 1;
            let t = tr.time[k];
            let (p, r) = plan.frames[k][c];
            let eh = (p.z - floor_height).abs();
            cc.max_height_error_mm = cc.max_height_error_mm.max(eh * 1e3);
            if eh > tol_h {
                cc.violations.height += 1;
                note(
                    &mut out.violations,
                    format!(
                        "t = {t:.3} s: {name} at {:.1} mm from the floor",
                        (p.z - floor_height) * 1e3
                    ),
                );
            }
            if six {
                let tilt = r.column(2).z.clamp(-1.0, 1.0).acos().to_degrees();
                cc.max_tilt_deg = max_opt(cc.max_tilt_deg, tilt);
                if tilt > cfg.flat_tolerance_deg {
                    cc.violations.tilt += 1;
                    note(
                        &mut out.violations,
                        format!("t = {t:.3} s: flat foot {name} tilted {tilt:.1} deg"),
                    );
                }
                for &i in &foot_points {
                    let z = tr.feet[k][i].z - floor_height;
                    cc.max_foot_point_height_error_mm =
                        max_opt(cc.max_foot_point_height_error_mm, z.abs() * 1e3);
                    if z.abs() > tol_h {
                        cc.violations.height += 1;
                        note(
                            &mut out.violations,
                            format!(
                                "t = {t:.3} s: {} of flat foot {name} at {:.1} mm from the floor",
                                FOOT_POINTS[i],
                                z * 1e3
                            ),
                        );
                    }
                }
            }
            let w = tr.forces[k][c];
            let (ft, fz) = ((w[0] * w[0] + w[1] * w[1]).sqrt(), w[2]);
            cc.min_fz_n = min_opt(cc.min_fz_n, fz);
            if fz < -cfg.unilateral_tolerance_n {
                cc.violations.unilateral += 1;
                note(
                    &mut out.violations,
                    format!("t = {t:.3} s: {name} pulls the floor (f_z = {fz:.2} N)"),
                );
            }
            if fz > 0.0 {
                cc.max_friction_ratio = max_opt(cc.max_friction_ratio, ft / fz);
            }
            if ft > cfg.mu * fz.max(0.0) + cfg.unilateral_tolerance_n {
                cc.violations.cone += 1;
                note(
                    &mut out.violations,
                    format!(
                        "t = {t:.3} s: {name} outside the friction cone (|f_t| / f_z = {:.2} > {})",
                        if fz > 0.0 { ft / fz } else { f64::INFINITY },
                        cfg.mu
                    ),
                );
            }
        }
        let v = &cc.violations;
        if v.height + v.tilt + v.cone + v.unilateral > 0 {
            out.ok = false;
        }
        out.max_height_error_mm = out.max_height_error_mm.max(cc.max_height_error_mm);
        if let Some(x) = cc.max_foot_point_height_error_mm {
            out.max_height_error_mm = out.max_height_error_mm.max(x);
        }
        if let Some(x) = cc.max_tilt_deg {
            out.max_tilt_deg = max_opt(out.max_tilt_deg, x);
        }
        if let Some(x) = cc.max_friction_ratio {
            out.max_friction_ratio = max_opt(out.max_friction_ratio, x);
        }
        if let Some(x) = cc.min_fz_n {
            out.min_fz_n = min_opt(out.min_fz_n, x);
        }
        out.contacts.push(cc);
    }
    out
}
