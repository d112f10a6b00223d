//! Contact-constrained forward dynamics (the KKT system of the paper's eq. 3, with Baumgarte stabilization) and
//! impulse dynamics, for any set of 3D point and 6D placement contacts. Following Pinocchio and Crocoddyl, contact
//! Jacobians, accelerations and forces are expressed in each contact frame (LOCAL), and the KKT system is solved
//! through the tree factorization of M and the Cholesky factor of the contact-space (Delassus) matrix `J M⁻¹ Jᵀ`.

use super::factorization::{cholesky_in_place, cholesky_solve_in_place, factorize, solve_in_place};
use super::{ReferenceFrame, crba, frame_jacobian, frame_velocity};
use crate::multibody::{Data, Model};
use crate::spatial::{Motion, SE3, log6};
use nalgebra::{DMatrix, DVector};

/// Kinds of rigid contact (a closed set).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum ContactKind {
    /// The frame origin is fixed in the world: 3 constraints, a force.
    #[serde(rename = "3d")]
    Point3D,
    /// The whole frame is fixed: 6 constraints, a wrench.
    #[serde(rename = "6d")]
    Placement6D,
}

impl ContactKind {
    /// Number of constraint rows.
    pub fn dim(&self) -> usize {
        match self {
            ContactKind::Point3D => 3,
            ContactKind::Placement6D => 6,
        }
    }
}

/// One rigid contact: a model frame held at a reference placement, stabilized by Baumgarte gains.
#[derive(Clone, Debug, PartialEq)]
pub struct RigidContact {
    /// Kind of contact.
    pub kind: ContactKind,
    /// Model frame in contact.
    pub frame: usize,
    /// Placement the frame is held at (world); for a 3D contact only its translation counts.
    pub reference: SE3,
    /// Baumgarte gains `[Kp, Kd]`: the constraint is `J a + J̇ v + Kp·e + Kd·ė = 0`.
    pub gains: [f64; 2],
}

/// Why a contact problem could not be solved.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum DynamicsError {
    /// The mass matrix is not positive definite (a massless subtree, or a bad model).
    #[error("the joint-space inertia matrix is not positive definite")]
    MassMatrixNotPositiveDefinite,
    /// The contact constraints are redundant (e.g. two 3D points on one rigid foot) and no damping was given.
    #[error("the contact-space matrix J·M⁻¹·Jᵀ is singular: redundant contact constraints")]
    SingularContacts,
}

/// Preallocated workspace and results of contact dynamics for one contact set.
#[derive(Clone, Debug)]
pub struct ContactData {
    /// Total constraint dimension.
    pub nc: usize,
    /// Stacked contact Jacobians (nc × nv), each block in its contact frame.
    pub jc: DMatrix<f64>,
    /// Desired constraint acceleration drift `γ = J̇v + Kp·e + Kd·ė` (nc).
    pub gamma: DVector<f64>,
    /// Contact forces (nc), each in its contact frame: the force the environment applies on the body.
    pub lambda: DVector<f64>,
    /// Unconstrained acceleration `M⁻¹(τ − b)` (nv).
    pub a_free: DVector<f64>,
    /// `M⁻¹ Jᵀ` (nv × nc).
    pub minv_jt: DMatrix<f64>,
    /// Cholesky factor of `J M⁻¹ Jᵀ + εI` (nc × nc, lower triangle).
    pub delassus: DMatrix<f64>,
    /// Post-impact velocity (impulse dynamics).
    pub v_plus: DVector<f64>,
    /// Offset of each contact's rows.
    pub offsets: Vec<usize>,
    jframe: nalgebra::Matrix6xX<f64>,
}

impl ContactData {
    /// Workspace for `contacts` on `model`.
    pub fn new(model: &Model, contacts: &[RigidContact]) -> ContactData {
        let mut offsets = Vec::with_capacity(contacts.len());
        let mut nc = 0;
        for c in contacts {
            offsets.push(nc);
            nc += c.kind.dim();
        }
        let nv = model.nv;
        ContactData {
            nc,
            jc: DMatrix::zeros(nc, nv),
            gamma: DVector::zeros(nc),
            lambda: DVector::zeros(nc),
            a_free: DVector::zeros(nv),
            minv_jt: DMatrix::zeros(nv, nc),
            delassus: DMatrix::zeros(nc, nc),
            v_plus: DVector::zeros(nv),
            offsets,
            jframe: nalgebra::Matrix6xX::zeros(nv),
        }
    }
}

/// Fills the contact Jacobians (needs `data.j` and `data.o_mi`, e.g. from [`crba`]).
fn fill_jacobians(model: &Model, data: &Data, cd: &mut ContactData, contacts: &[RigidContact]) {
    for (k, c) in contacts.iter().enumerate() {
        frame_jacobian(model, data, c.frame, ReferenceFrame::Local, &mut cd.jframe);
        let off = cd.offsets[k];
        for r in 0..c.kind.dim() {
            for col in 0..model.nv {
                cd.jc[(off + r, col)] = cd.jframe[(r, col)];
            }
        }
    }
}

/// `M⁻¹Jᵀ`, the Delassus matrix and its Cholesky factor (needs the factorization of M in `data.ltdl`).
fn factor_contact_space(
    model: &Model,
    data: &Data,
    cd: &mut ContactData,
    damping: f64,
) -> Result<(), DynamicsError> {
    let nc = cd.nc;
    for r in 0..nc {
        for col in 0..model.nv {
            cd.minv_jt[(col, r)] = cd.jc[(r, col)];
        }
        solve_in_place(model, &data.ltdl, cd.minv_jt.column_mut(r));
    }
    for i in 0..nc {
        for j in 0..=i {
            let mut s = 0.0;
            for col in 0..model.nv {
                s += cd.jc[(i, col)] * cd.minv_jt[(col, j)];
            }
            cd.delassus[(i, j)] = s;
            cd.delassus[(j, i)] = s;
        }
        cd.delassus[(i, i)] += damping;
    }
    if !cholesky_in_place(&mut cd.delassus, nc) {
        return Err(DynamicsError::SingularContacts);
    }
    Ok(())
}

/// Contact forward dynamics. `tau` is the generalized force (nv; zero on an unactuated free-flyer), `damping` an
/// optional regularization ε of `J M⁻¹ Jᵀ` (0 for the exact KKT solution). Results: `data.ddq`, `cd.lambda`;
/// also `data.m`, `data.nle`, `data.ltdl`, `cd.jc`, `cd.gamma`, and the kinematics of `(q, v, a = 0)`.
pub fn contact_dynamics(
    model: &Model,
    data: &mut Data,
    cd: &mut ContactData,
    contacts: &[RigidContact],
    q: &DVector<f64>,
    v: &DVector<f64>,
    tau: &DVector<f64>,
    damping: f64,
) -> Result<(), DynamicsError> {
    super::nonlinear_effects(model, data, q, v);
    // Accelerations at a = 0 without the gravity offset: the velocity-product terms J̇v.
    let g = model.gravity;
    for i in 1..model.njoints {
        let gl = data.o_mi[i].rotation.transpose() * g.linear;
        data.a[i] = data.a_gf[i] + Motion::new(gl, nalgebra::Vector3::zeros());
    }
    crba(model, data, q);
    if !factorize(model, data) {
        return Err(DynamicsError::MassMatrixNotPositiveDefinite);
    }
    super::update_frame_placements(model, data);
    fill_jacobians(model, data, cd, contacts);
    for (k, c) in contacts.iter().enumerate() {
        let off = cd.offsets[k];
        let vf = frame_velocity(model, data, c.frame, ReferenceFrame::Local);
        let [kp, kd] = c.gains;
        let o_mf = data.o_mf[c.frame];
        match c.kind {
            ContactKind::Placement6D => {
                let af = super::frame_acceleration(model, data, c.frame, ReferenceFrame::Local);
                let err = log6(&c.reference.inv_compose(&o_mf));
                let gam = af.to_vector() + err.to_vector() * kp + vf.to_vector() * kd;
                for r in 0..6 {
                    cd.gamma[off + r] = gam[r];
                }
            }
            ContactKind::Point3D => {
                let af = super::frame_classical_acceleration(
                    model,
                    data,
                    c.frame,
                    ReferenceFrame::Local,
                );
                let err = o_mf.rotation.transpose() * (o_mf.translation - c.reference.translation);
                let gam = af.linear + err * kp + vf.linear * kd;
                for r in 0..3 {
                    cd.gamma[off + r] = gam[r];
                }
            }
        }
    }
    cd.a_free.copy_from(tau);
    cd.a_free -= &data.nle;
    solve_in_place(model, &data.ltdl, cd.a_free.column_mut(0));
    factor_contact_space(model, data, cd, damping)?;
    // λ = −(J M⁻¹ Jᵀ)⁻¹ (γ + J a_free)
    let nc = cd.nc;
    for r in 0..nc {
        let mut s = cd.gamma[r];
        for col in 0..model.nv {
            s += cd.jc[(r, col)] * cd.a_free[col];
        }
        cd.lambda[r] = -s;
    }
    cholesky_solve_in_place(&cd.delassus, nc, cd.lambda.as_mut_slice());
    data.ddq.copy_from(&cd.a_free);
    for r in 0..nc {
        let l = cd.lambda[r];
        for col in 0..model.nv {
            data.ddq[col] += cd.minv_jt[(col, r)] * l;
        }
    }
    Ok(())
}

/// Impulse dynamics: the velocity `v⁺` right after the contacts are created with restitution `e` (0: plastic),
/// solving `[M Jᵀ; J 0][v⁺; −Λ] = [M v⁻; −e J v⁻]`. Results: `cd.v_plus`, `cd.lambda` (the impulses, contact
/// frames).
pub fn impulse_dynamics(
    model: &Model,
    data: &mut Data,
    cd: &mut ContactData,
    contacts: &[RigidContact],
    q: &DVector<f64>,
    v_minus: &DVector<f64>,
    restitution: f64,
    damping: f64,
) -> Result<(), DynamicsError> {
    crba(model, data, q);
    if !factorize(model, data) {
        return Err(DynamicsError::MassMatrixNotPositiveDefinite);
    }
    super::update_frame_placements(model, data);
    fill_jacobians(model, data, cd, contacts);
    factor_contact_space(model, data, cd, damping)?;
    let nc = cd.nc;
    for r in 0..nc {
        let mut s = 0.0;
        for col in 0..model.nv {
            s += cd.jc[(r, col)] * v_minus[col];
        }
        cd.lambda[r] = -(1.0 + restitution) * s;
    }
    cholesky_solve_in_place(&cd.delassus, nc, cd.lambda.as_mut_slice());
    cd.v_plus.copy_from(v_minus);
    for r in 0..nc {
        let l = cd.lambda[r];
        for col in 0..model.nv {
            cd.v_plus[col] += cd.minv_jt[(col, r)] * l;
        }
    }
    Ok(())
}
