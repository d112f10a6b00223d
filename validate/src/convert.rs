//! Conversion of states, accelerations, generalized forces and the mass matrix between the optimizer
//! (Pinocchio's conventions) and MuJoCo, for a model exported by `gait-mjcf`.
//!
//! Free flyer: Pinocchio `q = [x y z qx qy qz qw]`, `v = [v ω]` with BOTH the linear and angular velocity in the
//! local (pelvis) frame; MuJoCo `qpos = [x y z qw qx qy qz]`, `qvel = [v ω]` with the linear velocity in the
//! WORLD frame and the angular one local. Hinges are matched by name (the exporter keeps the optimizer's order,
//! but nothing here relies on it).
//!
//! With `R` the pelvis orientation, `v_mj = T v_pin` where `T` maps the root's linear block by `R` and is the
//! identity (up to the hinge permutation) elsewhere; `T` is orthogonal. The accelerations differ by the
//! derivative of `T`: `a_mj = T a_pin + c` with `c = [R (ω × v), 0, …]` (ω, v local), since
//! `d/dt (R v) = R (a + ω × v)`. Hence, from `M_mj a_mj + b_mj = τ_mj` and power equality `τ_pin = Tᵀ τ_mj`:
//!
//! - `M_pin = Tᵀ M_mj T`,
//! - `b_pin = Tᵀ (b_mj + M_mj c)` — the `M_mj c` term is the centripetal term of the change of velocity
//!   coordinates; without it the root's bias forces differ by `m (ω × v)` and the rest by the coupling,
//! - `τ_mj = T τ_pin` (as `T⁻ᵀ = T`).

use crate::mujoco::{JointType, MjModel, MujocoError, ObjKind};
use gait_optimizer::multibody::{JointKind, Model};
use gait_optimizer::spatial::quat_to_matrix;
use nalgebra::{DMatrix, DVector, Matrix3, Vector3};

/// Index correspondence between an optimizer model and its MuJoCo export.
#[derive(Clone, Debug)]
pub struct StateMap {
    nq_mj: usize,
    nv_mj: usize,
    nq_pin: usize,
    nv_pin: usize,
    /// Root: (Pinocchio q offset, Pinocchio v offset, MuJoCo qpos address, MuJoCo dof address).
    root: (usize, usize, usize, usize),
    /// Hinges: (Pinocchio q index, Pinocchio v index, MuJoCo qpos address, MuJoCo dof address).
    hinges: Vec<(usize, usize, usize, usize)>,
}

impl StateMap {
    /// Matches the joints of `model` with those of the MuJoCo model by name and type.
    pub fn new(model: &Model, mj: &MjModel) -> Result<StateMap, MujocoError> {
        if mj.nq() != model.nq || mj.nv() != model.nv {
            return Err(MujocoError::Invalid(format!(
                "MuJoCo model has nq {}, nv {}; the optimizer model has nq {}, nv {}",
                mj.nq(),
                mj.nv(),
                model.nq,
                model.nv
            )));
        }
        let mut root = None;
        let mut hinges = Vec::new();
        for j in 1..model.njoints {
            let name = &model.names[j];
            let id = mj.id(ObjKind::Joint, name)?;
            let (t, qa, da) = mj.joint(id)?;
            match (model.kinds[j], t) {
                (JointKind::FreeFlyer, JointType::Free) => {
                    root = Some((model.idx_q[j], model.idx_v[j], qa, da));
                }
                (JointKind::Revolute { .. }, JointType::Hinge) => {
                    hinges.push((model.idx_q[j], model.idx_v[j], qa, da));
                }
                (k, t) => {
                    return Err(MujocoError::Invalid(format!(
                        "joint `{name}` is {k:?} in the optimizer and {t:?} in MuJoCo"
                    )));
                }
            }
        }
        let root = root.ok_or_else(|| {
            MujocoError::Invalid("the optimizer model has no free-flyer root".into())
        })?;
        if hinges.len() + 6 != model.nv || mj.njnt() != hinges.len() + 1 {
            return Err(MujocoError::Invalid(format!(
                "joint count differs: optimizer {} hinges + root, MuJoCo {} joints",
                hinges.len(),
                mj.njnt()
            )));
        }
        Ok(StateMap {
            nq_mj: mj.nq(),
            nv_mj: mj.nv(),
            nq_pin: model.nq,
            nv_pin: model.nv,
            root,
            hinges,
        })
    }

    fn check(&self, what: &str, got: usize, want: usize) -> Result<(), MujocoError> {
        if got == want {
            Ok(())
        } else {
            Err(MujocoError::Invalid(format!(
                "{what} has {got} entries, expected {want}"
            )))
        }
    }

    /// Pelvis orientation of a Pinocchio configuration (normalizing the quaternion).
    pub fn root_rotation(&self, q: &DVector<f64>) -> Matrix3<f64> {
        let o = self.root.0;
        quat_to_matrix(q[o + 3], q[o + 4], q[o + 5], q[o + 6])
    }

    /// MuJoCo `qpos` of a Pinocchio `q`.
    pub fn qpos_from_q(&self, q: &DVector<f64>) -> Result<DVector<f64>, MujocoError> {
        self.check("q", q.len(), self.nq_pin)?;
        let (o, _, a, _) = self.root;
        let mut qpos = DVector::zeros(self.nq_mj);
        for k in 0..3 {
            qpos[a + k] = q[o + k];
        }
        qpos[a + 3] = q[o + 6];
        qpos[a + 4] = q[o + 3];
        qpos[a + 5] = q[o + 4];
        qpos[a + 6] = q[o + 5];
        for &(iq, _, qa, _) in &self.hinges {
            qpos[qa] = q[iq];
        }
        Ok(qpos)
    }

    /// Pinocchio `q` of a MuJoCo `qpos`.
    pub fn q_from_qpos(&self, qpos: &[f64]) -> Result<DVector<f64>, MujocoError> {
        self.check("qpos", qpos.len(), self.nq_mj)?;
        let (o, _, a, _) = self.root;
        let mut q = DVector::zeros(self.nq_pin);
        for k in 0..3 {
            q[o + k] = qpos[a + k];
        }
        q[o + 6] = qpos[a + 3];
        q[o + 3] = qpos[a + 4];
        q[o + 4] = qpos[a + 5];
        q[o + 5] = qpos[a + 6];
        for &(iq, _, qa, _) in &self.hinges {
            q[iq] = qpos[qa];
        }
        Ok(q)
    }

    /// The velocity transform `T` (`v_mj = T v_pin`) at configuration `q` (Pinocchio).
    pub fn velocity_transform(&self, q: &DVector<f64>) -> Result<DMatrix<f64>, MujocoError> {
        self.check("q", q.len(), self.nq_pin)?;
        let r = self.root_rotation(q);
        let (_, ov, _, da) = self.root;
        let mut t = DMatrix::zeros(self.nv_mj, self.nv_pin);
        t.view_mut((da, ov), (3, 3)).copy_from(&r);
        for k in 3..6 {
            t[(da + k, ov + k)] = 1.0;
        }
        for &(_, iv, _, d) in &self.hinges {
            t[(d, iv)] = 1.0;
        }
        Ok(t)
    }

    /// MuJoCo `qvel` of a Pinocchio `(q, v)`.
    pub fn qvel_from_v(
        &self,
        q: &DVector<f64>,
        v: &DVector<f64>,
    ) -> Result<DVector<f64>, MujocoError> {
        self.check("v", v.len(), self.nv_pin)?;
        Ok(self.velocity_transform(q)? * v)
    }

    /// Pinocchio `v` of a MuJoCo `(qpos, qvel)`.
    pub fn v_from_qvel(&self, qpos: &[f64], qvel: &[f64]) -> Result<DVector<f64>, MujocoError> {
        self.check("qvel", qvel.len(), self.nv_mj)?;
        let q = self.q_from_qpos(qpos)?;
        Ok(self.velocity_transform(&q)?.transpose() * DVector::from_column_slice(qvel))
    }

    /// `c = Ṫ v`: MuJoCo's acceleration of a motion with zero Pinocchio acceleration.
    pub fn acceleration_offset(
        &self,
        q: &DVector<f64>,
        v: &DVector<f64>,
    ) -> Result<DVector<f64>, MujocoError> {
        self.check("q", q.len(), self.nq_pin)?;
        self.check("v", v.len(), self.nv_pin)?;
        let r = self.root_rotation(q);
        let (_, ov, _, da) = self.root;
        let lin = Vector3::new(v[ov], v[ov + 1], v[ov + 2]);
        let ang = Vector3::new(v[ov + 3], v[ov + 4], v[ov + 5]);
        let mut c = DVector::zeros(self.nv_mj);
        c.rows_mut(da, 3).copy_from(&(r * ang.cross(&lin)));
        Ok(c)
    }

    /// MuJoCo `qacc` of a Pinocchio `(q, v, a)`: `T a + c`.
    pub fn qacc_from_a(
        &self,
        q: &DVector<f64>,
        v: &DVector<f64>,
        a: &DVector<f64>,
    ) -> Result<DVector<f64>, MujocoError> {
        self.check("a", a.len(), self.nv_pin)?;
        Ok(self.velocity_transform(q)? * a + self.acceleration_offset(q, v)?)
    }

    /// Pinocchio `a` of a MuJoCo `(qpos, qvel, qacc)`: `Tᵀ (qacc − c)`.
    pub fn a_from_qacc(
        &self,
        qpos: &[f64],
        qvel: &[f64],
        qacc: &[f64],
    ) -> Result<DVector<f64>, MujocoError> {
        self.check("qacc", qacc.len(), self.nv_mj)?;
        let q = self.q_from_qpos(qpos)?;
        let v = self.v_from_qvel(qpos, qvel)?;
        let t = self.velocity_transform(&q)?;
        Ok(
            t.transpose()
                * (DVector::from_column_slice(qacc) - self.acceleration_offset(&q, &v)?),
        )
    }

    /// Pinocchio generalized forces of MuJoCo ones: `Tᵀ f`.
    pub fn tau_from_qfrc(
        &self,
        q: &DVector<f64>,
        qfrc: &[f64],
    ) -> Result<DVector<f64>, MujocoError> {
        self.check("qfrc", qfrc.len(), self.nv_mj)?;
        Ok(self.velocity_transform(q)?.transpose() * DVector::from_column_slice(qfrc))
    }

    /// MuJoCo generalized forces of Pinocchio ones: `T τ` (`T` is orthogonal).
    pub fn qfrc_from_tau(
        &self,
        q: &DVector<f64>,
        tau: &DVector<f64>,
    ) -> Result<DVector<f64>, MujocoError> {
        self.check("tau", tau.len(), self.nv_pin)?;
        Ok(self.velocity_transform(q)? * tau)
    }

    /// The optimizer's mass matrix from MuJoCo's: `Tᵀ M T`.
    pub fn mass_matrix_from_mujoco(
        &self,
        q: &DVector<f64>,
        m_mj: &DMatrix<f64>,
    ) -> Result<DMatrix<f64>, MujocoError> {
        self.check("M rows", m_mj.nrows(), self.nv_mj)?;
        self.check("M columns", m_mj.ncols(), self.nv_mj)?;
        let t = self.velocity_transform(q)?;
        Ok(t.transpose() * m_mj * t)
    }

    /// The optimizer's non-linear effects from MuJoCo's bias forces: `Tᵀ (b + M c)`.
    pub fn bias_from_mujoco(
        &self,
        q: &DVector<f64>,
        v: &DVector<f64>,
        m_mj: &DMatrix<f64>,
        b_mj: &[f64],
    ) -> Result<DVector<f64>, MujocoError> {
        self.check("qfrc_bias", b_mj.len(), self.nv_mj)?;
        let c = self.acceleration_offset(q, v)?;
        let t = self.velocity_transform(q)?;
        Ok(t.transpose() * (DVector::from_column_slice(b_mj) + m_mj * c))
    }
}
