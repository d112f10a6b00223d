//! Preallocated workspace of the dynamics algorithms (Pinocchio's `Data`).

use super::Model;
use crate::spatial::{Force, Motion, SE3};
use nalgebra::{DMatrix, DVector, Matrix6, Matrix6xX, Vector3, Vector6};

/// Everything the algorithms compute, sized once for a model. Field names follow Pinocchio (`o_mi` = oMi, ...).
#[derive(Clone, Debug)]
pub struct Data {
    /// Placement of each joint in its parent at the current configuration (`liMi`).
    pub li_mi: Vec<SE3>,
    /// Placement of each joint in the world (`oMi`).
    pub o_mi: Vec<SE3>,
    /// Placement of each frame in the world (`oMf`).
    pub o_mf: Vec<SE3>,
    /// Spatial velocity of each joint, in its own frame.
    pub v: Vec<Motion>,
    /// Spatial acceleration of each joint, in its own frame (gravity not included).
    pub a: Vec<Motion>,
    /// Spatial acceleration including the fictitious gravity acceleration (RNEA, ABA).
    pub a_gf: Vec<Motion>,
    /// Spatial force transmitted by each joint, in its frame.
    pub f: Vec<Force>,
    /// Joint torques (RNEA output).
    pub tau: DVector<f64>,
    /// Joint-space inertia matrix (CRBA output; both triangles filled).
    pub m: DMatrix<f64>,
    /// Non-linear effects `b(q, v)`.
    pub nle: DVector<f64>,
    /// Generalized gravity `g(q)`.
    pub g: DVector<f64>,
    /// Joint accelerations (ABA and contact dynamics output).
    pub ddq: DVector<f64>,
    /// Joint motion-subspace columns in world axes, about the point `origin` (`J`, 6 × nv).
    pub j: Matrix6xX<f64>,
    /// The point about which `j` and the other world-frame spatial quantities of the derivative algorithms are
    /// taken: the root joint's position. Working about it, rather than the world origin, keeps their precision
    /// independent of how far the body has walked (products like `p × ω` would otherwise grow with |p|).
    pub origin: Vector3<f64>,
    /// Composite rigid-body inertias in the world frame (CRBA).
    pub ycrb: Vec<Matrix6<f64>>,
    /// Articulated-body inertias (ABA), joint frames.
    pub ia: Vec<Matrix6<f64>>,
    /// Articulated bias forces (ABA), joint frames.
    pub pa: Vec<Vector6<f64>>,
    /// Velocity-product accelerations (ABA).
    pub c: Vec<Motion>,
    /// ABA's `U = IA·S` of each one-dof joint.
    pub aba_u: Vec<Vector6<f64>>,
    /// ABA's `D⁻¹ = (Sᵀ IA S)⁻¹` of each one-dof joint.
    pub aba_dinv: Vec<f64>,
    /// ABA's `u = τ − Sᵀ pA` of each one-dof joint.
    pub aba_uval: Vec<f64>,
    /// Subtree masses.
    pub mass: Vec<f64>,
    /// Subtree centres of mass (world); `com[0]` is the whole body's.
    pub com: Vec<Vector3<f64>>,
    /// Velocity of the whole-body centre of mass (world).
    pub vcom: Vector3<f64>,
    /// Jacobian of the whole-body centre of mass (3 × nv).
    pub jcom: nalgebra::Matrix3xX<f64>,
    /// Tree factorization of M: unit lower part and diagonal stored in one matrix (`M = Lᵀ D L`).
    pub ltdl: DMatrix<f64>,
    /// Scratch vector of size nv.
    pub tmp_nv: DVector<f64>,
    /// Frame Jacobian scratch (6 × nv).
    pub jframe: Matrix6xX<f64>,
    /// Joint spatial velocities in the world frame (derivative algorithms).
    pub ov: Vec<Motion>,
    /// Joint spatial accelerations in the world frame, gravity offset included (derivative algorithms).
    pub oa_gf: Vec<Motion>,
    /// Subtree sums of `Y·[v×] − [v×*]·Y − [·×* (Y v)]` in the world frame (RNEA derivatives).
    pub oecrb: Vec<Matrix6<f64>>,
    /// Subtree sums of the spatial forces in the world frame (RNEA derivatives).
    pub of: Vec<Force>,
    /// Per velocity coordinate `Ycrb·S` (world), for the RNEA derivatives.
    pub ys: Matrix6xX<f64>,
    /// Per velocity coordinate `Ecrbᵀ·S` (world), for the RNEA derivatives.
    pub es: Matrix6xX<f64>,
    /// `∂τ/∂q` (RNEA derivatives; ∂a/∂q of ABA derivatives goes to `ddq_dq`).
    pub dtau_dq: DMatrix<f64>,
    /// `∂τ/∂v`.
    pub dtau_dv: DMatrix<f64>,
    /// `∂a/∂q` of forward dynamics.
    pub ddq_dq: DMatrix<f64>,
    /// `∂a/∂v` of forward dynamics.
    pub ddq_dv: DMatrix<f64>,
    /// `M⁻¹` (forward dynamics derivatives: `∂a/∂τ`), both triangles.
    pub minv: DMatrix<f64>,
}

impl Data {
    /// Allocates the data of a model.
    pub fn new(model: &Model) -> Data {
        let nj = model.njoints;
        let nv = model.nv;
        Data {
            li_mi: vec![SE3::identity(); nj],
            o_mi: vec![SE3::identity(); nj],
            o_mf: vec![SE3::identity(); model.frames.len()],
            v: vec![Motion::zero(); nj],
            a: vec![Motion::zero(); nj],
            a_gf: vec![Motion::zero(); nj],
            f: vec![Force::zero(); nj],
            tau: DVector::zeros(nv),
            m: DMatrix::zeros(nv, nv),
            nle: DVector::zeros(nv),
            g: DVector::zeros(nv),
            ddq: DVector::zeros(nv),
            j: Matrix6xX::zeros(nv),
            origin: Vector3::zeros(),
            ycrb: vec![Matrix6::zeros(); nj],
            ia: vec![Matrix6::zeros(); nj],
            pa: vec![Vector6::zeros(); nj],
            c: vec![Motion::zero(); nj],
            aba_u: vec![Vector6::zeros(); nj],
            aba_dinv: vec![0.0; nj],
            aba_uval: vec![0.0; nj],
            mass: vec![0.0; nj],
            com: vec![Vector3::zeros(); nj],
            vcom: Vector3::zeros(),
            jcom: nalgebra::Matrix3xX::zeros(nv),
            ltdl: DMatrix::zeros(nv, nv),
            tmp_nv: DVector::zeros(nv),
            jframe: Matrix6xX::zeros(nv),
            ov: vec![Motion::zero(); nj],
            oa_gf: vec![Motion::zero(); nj],
            oecrb: vec![Matrix6::zeros(); nj],
            of: vec![Force::zero(); nj],
            ys: Matrix6xX::zeros(nv),
            es: Matrix6xX::zeros(nv),
            dtau_dq: DMatrix::zeros(nv, nv),
            dtau_dv: DMatrix::zeros(nv, nv),
            ddq_dq: DMatrix::zeros(nv, nv),
            ddq_dv: DMatrix::zeros(nv, nv),
            minv: DMatrix::zeros(nv, nv),
        }
    }
}
