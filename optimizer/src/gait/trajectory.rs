//! The optimized gait as data: [`Trajectory`] (written as `trajectory.csv`) and [`Gains`] (the feedback gains
//! of the final backward pass, written as `gains.bin`). These two files are the contract between
//! `gait optimize` and its consumers (`gait validate`, `gait report`, other tools).
//!
//! # `trajectory.csv`
//!
//! One header line, then one row per shooting node `k = 0 … N` (row `N` is the terminal state). Columns, in
//! this order:
//!
//! | columns | meaning |
//! |---|---|
//! | `time` | node time (s), `t_0 = 0` |
//! | `phase` | contact phase of the node, 1–8 (the terminal row carries the last phase) |
//! | `base_x base_y base_z base_qx base_qy base_qz base_qw`, then one column per joint (URDF name) | `q` in Pinocchio's order and convention (m, unit quaternion x-first, rad) |
//! | `v_base_vx v_base_vy v_base_vz v_base_wx v_base_wy v_base_wz`, then `v_<joint>` | `v`: the pelvis's linear and angular velocity in the pelvis frame (m/s, rad/s), the joint rates (rad/s) |
//! | `tau_<joint>` | joint torques (N·m) applied over `[t_k, t_{k+1})`; the terminal row repeats row `N−1` |
//! | `f_<frame>_fx/fy/fz` (and `_tx/_ty/_tz` for 6D contacts) | each contact frame's force (N) and moment (N·m) on the body, at the frame's origin, in world-aligned axes; 0 when the contact is inactive; the terminal row repeats row `N−1` |
//! | `com_x com_y com_z` | whole-body centre of mass (m, world) |
//! | `heel_r_x … toe_l_z` | the heel and toe contact points of both feet (m, world), order `heel_r toe_r heel_l toe_l` |
//!
//! Floats are written with Rust's shortest round-trip formatting: reading a file gives back the exact `f64`s.
//!
//! # `gains.bin`
//!
//! Little-endian. Bytes 0–7: the magic `GAITGAIN`; then four `u32`: format version (1), the number of running
//! nodes `N`, `nu`, `ndx`; then `N` matrices `K_k` (`nu × ndx`, `f64`, row-major). Rows follow the `tau_`
//! columns, columns the tangent of the state `[δq (6 base: linear, angular in the pelvis frame, then joints), δv]`.
//! The feedback law is Crocoddyl's: `u = u*_k − K_k (x ⊖ x*_k)` with `x ⊖ x*_k = (difference(q*_k, q), v − v*_k)`.

use nalgebra::{DMatrix, DVector, Vector3};
use thiserror::Error;

use crate::algorithms::contact::ContactKind;

/// The four foot points written to every row, in order.
pub const FOOT_POINTS: [&str; 4] = ["heel_r", "toe_r", "heel_l", "toe_l"];

/// Errors while reading or writing a trajectory or gains file.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum TrajectoryError {
    /// The file does not follow the format.
    #[error("{file}: {what}")]
    Format {
        /// The file.
        file: String,
        /// What is wrong (line, column, value).
        what: String,
    },
}

fn format_err(file: &str, what: impl Into<String>) -> TrajectoryError {
    TrajectoryError::Format {
        file: file.into(),
        what: what.into(),
    }
}

/// An optimized gait cycle at the shooting nodes (see the module docs for the file format).
#[derive(Clone, Debug, PartialEq)]
pub struct Trajectory {
    /// The actuated joints, in `q` order after the free flyer.
    pub joint_names: Vec<String>,
    /// Every frame that is in contact at some node, with its kind, in column order.
    pub contact_frames: Vec<(String, ContactKind)>,
    /// Node times (s), `N + 1`.
    pub time: Vec<f64>,
    /// Contact phase of each node (1-based).
    pub phase: Vec<usize>,
    /// Configurations (nq = 7 + joints).
    pub q: Vec<DVector<f64>>,
    /// Velocities (nv = 6 + joints).
    pub v: Vec<DVector<f64>>,
    /// Joint torques (one per joint).
    pub tau: Vec<DVector<f64>>,
    /// Per node, per contact frame: `[fx fy fz tx ty tz]` at the frame, world-aligned axes (3D: moments 0).
    pub forces: Vec<Vec<[f64; 6]>>,
    /// Centre of mass (m).
    pub com: Vec<Vector3<f64>>,
    /// Foot points [`FOOT_POINTS`] (m).
    pub feet: Vec<[Vector3<f64>; 4]>,
}

fn kind_name(k: ContactKind) -> &'static str {
    match k {
        ContactKind::Point3D => "3d",
        ContactKind::Placement6D => "6d",
    }
}

impl Trajectory {
    /// Number of rows (nodes, terminal included).
    pub fn len(&self) -> usize {
        self.time.len()
    }

    /// Whether there are no rows.
    pub fn is_empty(&self) -> bool {
        self.time.is_empty()
    }

    /// Index of a joint by name.
    pub fn joint(&self, name: &str) -> Option<usize> {
        self.joint_names.iter().position(|n| n == name)
    }

    /// Index of a contact frame by name.
    pub fn contact(&self, name: &str) -> Option<usize> {
        self.contact_frames.iter().position(|(n, _)| n == name)
    }

    /// The column names, in order.
    pub fn header(&self) -> Vec<String> {
        let mut h: Vec<String> = vec!["time".into(), "phase".into()];
        for c in ["x", "y", "z", "qx", "qy", "qz", "qw"] {
            h.push(format!("base_{c}"));
        }
        h.extend(self.joint_names.iter().cloned());
        for c in ["vx", "vy", "vz", "wx", "wy", "wz"] {
            h.push(format!("v_base_{c}"));
        }
        h.extend(self.joint_names.iter().map(|n| format!("v_{n}")));
        h.extend(self.joint_names.iter().map(|n| format!("tau_{n}")));
        for (f, k) in &self.contact_frames {
            let comps: &[&str] = match k {
                ContactKind::Point3D => &["fx", "fy", "fz"],
                ContactKind::Placement6D => &["fx", "fy", "fz", "tx", "ty", "tz"],
            };
            h.extend(comps.iter().map(|c| format!("f_{f}_{c}")));
        }
        h.extend(["com_x", "com_y", "com_z"].map(String::from));
        for p in FOOT_POINTS {
            h.extend(["x", "y", "z"].map(|c| format!("{p}_{c}")));
        }
        h
    }

    /// Checks that every per-node vector has the dimension of the header.
    pub fn check(&self, file: &str) -> Result<(), TrajectoryError> {
        let n = self.len();
        let nj = self.joint_names.len();
        let lens = [
            ("phase", self.phase.len()),
            ("q", self.q.len()),
            ("v", self.v.len()),
            ("tau", self.tau.len()),
            ("forces", self.forces.len()),
            ("com", self.com.len()),
            ("feet", self.feet.len()),
        ];
        for (what, l) in lens {
            if l != n {
                return Err(format_err(
                    file,
                    format!("{what} has {l} rows, time has {n}"),
                ));
            }
        }
        for k in 0..n {
            if self.q[k].len() != 7 + nj || self.v[k].len() != 6 + nj || self.tau[k].len() != nj {
                return Err(format_err(
                    file,
                    format!("row {k}: q, v or tau of the wrong size"),
                ));
            }
            if self.forces[k].len() != self.contact_frames.len() {
                return Err(format_err(
                    file,
                    format!("row {k}: wrong number of contact forces"),
                ));
            }
        }
        Ok(())
    }

    /// The CSV text (see the module docs).
    pub fn to_csv_string(&self) -> Result<String, TrajectoryError> {
        self.check("trajectory")?;
        let mut out = self.header().join(",");
        out.push('\n');
        let mut row: Vec<String> = Vec::new();
        for k in 0..self.len() {
            row.clear();
            row.push(self.time[k].to_string());
            row.push(self.phase[k].to_string());
            row.extend(self.q[k].iter().map(f64::to_string));
            row.extend(self.v[k].iter().map(f64::to_string));
            row.extend(self.tau[k].iter().map(f64::to_string));
            for (c, (_, kind)) in self.contact_frames.iter().enumerate() {
                let f = &self.forces[k][c];
                row.extend(f[..kind.dim()].iter().map(f64::to_string));
            }
            row.extend(self.com[k].iter().map(f64::to_string));
            for p in &self.feet[k] {
                row.extend(p.iter().map(f64::to_string));
            }
            out.push_str(&row.join(","));
            out.push('\n');
        }
        Ok(out)
    }

    /// Parses `trajectory.csv` text; `file` names the source in errors. The joints and contact frames are
    /// recovered from the header.
    pub fn from_csv_str(text: &str, file: &str) -> Result<Trajectory, TrajectoryError> {
        let mut reader = csv::ReaderBuilder::new()
            .has_headers(false)
            .flexible(true)
            .from_reader(text.as_bytes());
        // Records with their 1-based line numbers; lines of whitespace only are skipped like empty ones.
        let mut records = reader.records().filter_map(|r| match r {
            Ok(rec) if rec.iter().all(|f| f.trim().is_empty()) => None,
            Ok(rec) => {
                let line = rec.position().map_or(0, |p| p.line());
                Some(Ok((line, rec)))
            }
            Err(e) => Some(Err(format_err(file, e.to_string()))),
        });
        let (_, header) = records
            .next()
            .ok_or_else(|| format_err(file, "empty file (no header)"))??;
        let cols: Vec<&str> = header.iter().map(str::trim).collect();
        let mut t = Trajectory::empty_from_header(&cols, file)?;
        let nj = t.joint_names.len();
        let mut vals: Vec<f64> = Vec::with_capacity(cols.len());
        for rec in records {
            let (line, rec) = rec?;
            vals.clear();
            for (j, s) in rec.iter().enumerate() {
                let x = s.trim().parse::<f64>().map_err(|_| {
                    format_err(
                        file,
                        format!(
                            "line {line}, column '{}': not a number: '{s}'",
                            cols.get(j).unwrap_or(&"?"),
                        ),
                    )
                })?;
                vals.push(x);
            }
            if vals.len() != cols.len() {
                return Err(format_err(
                    file,
                    format!(
                        "line {line}: {} values, the header has {}",
                        vals.len(),
                        cols.len()
                    ),
                ));
            }
            let ph = vals[1];
            if !(ph >= 1.0) || ph.fract() != 0.0 {
                return Err(format_err(
                    file,
                    format!("line {line}, column 'phase': {ph} is not a phase number"),
                ));
            }
            let mut at = 2;
            let mut take = |n: usize| {
                let s = DVector::from_column_slice(&vals[at..at + n]);
                at += n;
                s
            };
            t.time.push(vals[0]);
            t.phase.push(ph as usize);
            t.q.push(take(7 + nj));
            t.v.push(take(6 + nj));
            t.tau.push(take(nj));
            let mut f = Vec::with_capacity(t.contact_frames.len());
            for (_, kind) in &t.contact_frames {
                let s = take(kind.dim());
                let mut w = [0.0; 6];
                w[..kind.dim()].copy_from_slice(s.as_slice());
                f.push(w);
            }
            t.forces.push(f);
            let com = take(3);
            t.com.push(Vector3::new(com[0], com[1], com[2]));
            let mut feet = [Vector3::zeros(); 4];
            for p in &mut feet {
                let s = take(3);
                *p = Vector3::new(s[0], s[1], s[2]);
            }
            t.feet.push(feet);
        }
        if t.is_empty() {
            return Err(format_err(file, "no rows after the header"));
        }
        Ok(t)
    }

    /// An empty trajectory with the joints and contact frames of a `trajectory.csv` header, which must be exactly
    /// the header such a trajectory writes.
    fn empty_from_header(cols: &[&str], file: &str) -> Result<Trajectory, TrajectoryError> {
        let base = [
            "base_x", "base_y", "base_z", "base_qx", "base_qy", "base_qz", "base_qw",
        ];
        if cols.len() < 9 || cols[0] != "time" || cols[1] != "phase" || cols[2..9] != base {
            return Err(format_err(
                file,
                "line 1: the header must start with time,phase,base_x,…,base_qw",
            ));
        }
        let joints: Vec<String> = cols[9..]
            .iter()
            .take_while(|c| **c != "v_base_vx")
            .map(|c| c.to_string())
            .collect();
        let nj = joints.len();
        let mut contact_frames: Vec<(String, ContactKind)> = Vec::new();
        let fstart = 9 + nj + 6 + 2 * nj;
        let mut c = fstart;
        while c < cols.len() && cols[c].starts_with("f_") {
            let name = cols[c]
                .strip_prefix("f_")
                .and_then(|s| s.strip_suffix("_fx"))
                .ok_or_else(|| {
                    format_err(
                        file,
                        format!(
                            "line 1, column {}: expected f_<frame>_fx, found '{}'",
                            c + 1,
                            cols[c]
                        ),
                    )
                })?
                .to_string();
            let six = cols.get(c + 3) == Some(&format!("f_{name}_tx").as_str());
            let kind = if six {
                ContactKind::Placement6D
            } else {
                ContactKind::Point3D
            };
            c += kind.dim();
            contact_frames.push((name, kind));
        }
        let t = Trajectory {
            joint_names: joints,
            contact_frames,
            time: vec![],
            phase: vec![],
            q: vec![],
            v: vec![],
            tau: vec![],
            forces: vec![],
            com: vec![],
            feet: vec![],
        };
        let expected = t.header();
        if expected.len() != cols.len() || expected.iter().zip(cols).any(|(a, b)| a != b) {
            let at = expected
                .iter()
                .zip(cols)
                .position(|(a, b)| a != b)
                .unwrap_or(expected.len().min(cols.len()));
            return Err(format_err(
                file,
                format!(
                    "line 1, column {}: expected '{}', found '{}'",
                    at + 1,
                    expected
                        .get(at)
                        .map(String::as_str)
                        .unwrap_or("end of line"),
                    cols.get(at).copied().unwrap_or("end of line")
                ),
            ));
        }
        Ok(t)
    }

    /// The kinds of the contact frames as file names (`3d`/`6d`), for messages.
    pub fn contact_kinds(&self) -> Vec<(&str, &'static str)> {
        self.contact_frames
            .iter()
            .map(|(n, k)| (n.as_str(), kind_name(*k)))
            .collect()
    }
}

/// The feedback gains of the final backward pass, one `nu × ndx` matrix per running node (module docs).
#[derive(Clone, Debug, PartialEq)]
pub struct Gains {
    /// `K_k`.
    pub k: Vec<DMatrix<f64>>,
}

const GAINS_MAGIC: &[u8; 8] = b"GAITGAIN";
const GAINS_VERSION: u32 = 1;

impl Gains {
    /// The bytes of `gains.bin`.
    pub fn to_bytes(&self) -> Vec<u8> {
        let (nu, ndx) = self.k.first().map_or((0, 0), |m| m.shape());
        let mut b = Vec::with_capacity(24 + self.k.len() * nu * ndx * 8);
        b.extend_from_slice(GAINS_MAGIC);
        for v in [GAINS_VERSION, self.k.len() as u32, nu as u32, ndx as u32] {
            b.extend_from_slice(&v.to_le_bytes());
        }
        for m in &self.k {
            for i in 0..nu {
                for j in 0..ndx {
                    b.extend_from_slice(&m[(i, j)].to_le_bytes());
                }
            }
        }
        b
    }

    /// Parses `gains.bin` bytes; `file` names the source in errors.
    pub fn from_bytes(b: &[u8], file: &str) -> Result<Gains, TrajectoryError> {
        if b.len() < 24 || &b[..8] != GAINS_MAGIC {
            return Err(format_err(
                file,
                "not a gains file (missing the GAITGAIN magic)",
            ));
        }
        let u = |i: usize| {
            u32::from_le_bytes([b[8 + 4 * i], b[9 + 4 * i], b[10 + 4 * i], b[11 + 4 * i]]) as usize
        };
        let (version, n, nu, ndx) = (u(0), u(1), u(2), u(3));
        if version != GAINS_VERSION as usize {
            return Err(format_err(
                file,
                format!("format version {version}, expected {GAINS_VERSION}"),
            ));
        }
        // Sizes come from the file: a product that overflows cannot match any real length.
        let need = n
            .checked_mul(nu)
            .and_then(|x| x.checked_mul(ndx))
            .and_then(|x| x.checked_mul(8))
            .and_then(|x| x.checked_add(24));
        if need != Some(b.len()) {
            let need = need.map_or_else(|| "more than usize::MAX".to_string(), |x| x.to_string());
            return Err(format_err(
                file,
                format!(
                    "{} bytes, expected {need} for {n} nodes of {nu} x {ndx}",
                    b.len()
                ),
            ));
        }
        let mut at = 24;
        let mut k = Vec::with_capacity(n);
        for _ in 0..n {
            let mut m = DMatrix::zeros(nu, ndx);
            for i in 0..nu {
                for j in 0..ndx {
                    m[(i, j)] = f64::from_le_bytes(b[at..at + 8].try_into().expect("8 bytes"));
                    at += 8;
                }
            }
            k.push(m);
        }
        Ok(Gains { k })
    }

    /// Floors every joint's own stiffness and damping at zero: in each `K_k` (torque row `j`, the joint of
    /// free-flyer dof `6 + j`), the entries on that joint's angle and rate errors. On the plan's rigid contacts
    /// a stance joint's own error cannot occur alone, so the backward pass leaves these terms free to be
    /// anti-restoring; a compliant contact (MuJoCo's) lets the joint move alone, and a negative own damping
    /// then rolls the stance foot over (docs/kinetics.md, "The gains' own terms"). Every other entry is kept.
    pub fn make_passive(&mut self) {
        for m in &mut self.k {
            make_passive(m);
        }
    }
}

/// [`Gains::make_passive`] on one node's `nu × ndx` gain matrix (a free flyer's six velocity dofs first).
pub fn make_passive(m: &mut DMatrix<f64>) {
    let (nu, ndx) = m.shape();
    let nv = ndx / 2;
    for j in 0..nu {
        for col in [6 + j, nv + 6 + j] {
            if 6 + j < nv && m[(j, col)] < 0.0 {
                m[(j, col)] = 0.0;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> Trajectory {
        let joints = vec!["hip_r".to_string(), "knee_r".to_string()];
        let n = 3;
        Trajectory {
            joint_names: joints,
            contact_frames: vec![
                ("sole_r".into(), ContactKind::Placement6D),
                ("toe_l".into(), ContactKind::Point3D),
            ],
            time: (0..n).map(|k| k as f64 * 0.01).collect(),
            phase: vec![1, 1, 2],
            q: (0..n)
                .map(|k| DVector::from_fn(9, |i, _| (i as f64 + 0.1) / (k as f64 + 3.0)))
                .collect(),
            v: (0..n)
                .map(|k| DVector::from_element(8, 1.0 / (k as f64 + 7.0)))
                .collect(),
            tau: (0..n)
                .map(|k| DVector::from_element(2, -(k as f64) / 3.0))
                .collect(),
            forces: (0..n)
                .map(|k| {
                    vec![
                        [1.0 / 3.0, 2.0, 3.0 + k as f64, 0.1, 0.2, 0.3],
                        [4.0, 5.0, 6.0, 0.0, 0.0, 0.0],
                    ]
                })
                .collect(),
            com: (0..n)
                .map(|k| Vector3::new(0.1 * k as f64, 0.0, 0.9))
                .collect(),
            feet: (0..n)
                .map(|k| [Vector3::new(k as f64, 1e-17, std::f64::consts::PI); 4])
                .collect(),
        }
    }

    #[test]
    fn csv_round_trips_exactly() {
        let t = sample();
        let s = t.to_csv_string().unwrap();
        assert!(s.starts_with("time,phase,base_x,"));
        assert!(s.contains("f_sole_r_tz,f_toe_l_fx,f_toe_l_fy,f_toe_l_fz,com_x"));
        let back = Trajectory::from_csv_str(&s, "t.csv").unwrap();
        assert_eq!(back, t);
    }

    #[test]
    fn csv_errors_name_line_and_column() {
        let s = sample().to_csv_string().unwrap();
        let bad = s.replacen("0.01,1,", "0.01,one,", 1);
        let e = Trajectory::from_csv_str(&bad, "t.csv")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("t.csv") && e.contains("line 3") && e.contains("phase"),
            "{e}"
        );
        let e = Trajectory::from_csv_str("", "t.csv")
            .unwrap_err()
            .to_string();
        assert!(e.contains("empty"), "{e}");
        let short: String = s
            .lines()
            .take(2)
            .map(|l| format!("{l}\n"))
            .collect::<String>()
            .replace(",3.141592653589793\n", "\n");
        let e = Trajectory::from_csv_str(&short, "t.csv")
            .unwrap_err()
            .to_string();
        assert!(e.contains("line 2") && e.contains("values"), "{e}");
    }

    #[test]
    fn gains_round_trip_and_reject_bad_bytes() {
        let g = Gains {
            k: (0..3)
                .map(|k| DMatrix::from_fn(2, 5, |i, j| (i * 10 + j + k) as f64 / 7.0))
                .collect(),
        };
        let b = g.to_bytes();
        assert_eq!(b.len(), 24 + 3 * 2 * 5 * 8);
        // Row-major: the second f64 is K_0[0][1].
        assert_eq!(f64::from_le_bytes(b[32..40].try_into().unwrap()), 1.0 / 7.0);
        assert_eq!(Gains::from_bytes(&b, "g").unwrap(), g);
        assert!(
            Gains::from_bytes(&b[..b.len() - 1], "g")
                .unwrap_err()
                .to_string()
                .contains("bytes")
        );
        assert!(Gains::from_bytes(b"nonsense-nonsense-nonsense", "g").is_err());
    }

    /// Only a joint's own angle and rate entries that are negative change (to zero): two joints on a free
    /// flyer (nv = 8, ndx = 16), every entry negative or positive by a pattern.
    #[test]
    fn make_passive_floors_only_the_joints_own_negative_terms() {
        let sign = |i: usize, j: usize, k: usize| {
            if (i + j + k).is_multiple_of(2) {
                -1.0
            } else {
                1.0
            }
        };
        let value = |i: usize, j: usize, k: usize| sign(i, j, k) * (1.0 + (i * 16 + j) as f64);
        let before = Gains {
            k: (0..2)
                .map(|k| DMatrix::from_fn(2, 16, |i, j| value(i, j, k)))
                .collect(),
        };
        let mut after = before.clone();
        after.make_passive();
        let mut floored = 0;
        for (k, (b, a)) in before.k.iter().zip(&after.k).enumerate() {
            for i in 0..2 {
                for j in 0..16 {
                    let own = j == 6 + i || j == 8 + 6 + i;
                    if own && b[(i, j)] < 0.0 {
                        assert_eq!(a[(i, j)], 0.0, "K_{k}[{i}][{j}]");
                        floored += 1;
                    } else {
                        assert_eq!(a[(i, j)], b[(i, j)], "K_{k}[{i}][{j}]");
                    }
                }
            }
        }
        // The four own entries are negative at node 0 and positive at node 1.
        assert_eq!(floored, 4);
    }
}
