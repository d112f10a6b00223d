//! Residuals that tie the contact forces to the walker's body: the bipedal SLIP's spring force on the CoM
//! ([`ResidualSlipForce`]), the knee's flexion under the impact's vertical force ([`ResidualKneeImpact`]) and a
//! foot's vertical force in body weights ([`ResidualVerticalForce`], the loading ramp and force cap).
//!
//! All three read the world-aligned total force of a set of the node's contacts, `F = Σ R_k λ_k[0..3]` (`R_k` the
//! contact frame's rotation, `λ_k` its force in the frame, LOCAL), and its derivatives
//! `∂F/∂q = Σ R_k (∂λ_k/∂q − [λ_k]× J_ω,k)`, `∂F/∂(v, τ) = Σ R_k ∂λ_k/∂(v, τ)` (as the world-aligned friction
//! cone). Docs and measurements: `docs/slip.md`, `docs/kinetics.md`.

use std::sync::Arc;

use super::super::{ResidualModel, ResidualStructure, Shared};
use super::ResidualComPosition;
use super::multibody::ComWs;
use crate::algorithms::{ReferenceFrame, frame_jacobian};
use crate::multibody::{Data, Model};
use nalgebra::{DMatrix, DVector, Matrix3, Matrix6xX, Vector3};
use serde::Serialize;

/// The world rotation of frame `frame` from the joint placements.
fn frame_rotation(model: &Model, data: &Data, frame: usize) -> Matrix3<f64> {
    let f = &model.frames[frame];
    if f.parent == 0 {
        f.placement.rotation
    } else {
        data.o_mi[f.parent].rotation * f.placement.rotation
    }
}

fn parts<'a>(
    s: &'a Shared,
    who: &str,
) -> (
    &'a Model,
    &'a Data,
    &'a crate::algorithms::contact::ContactData,
) {
    let model = s
        .model
        .unwrap_or_else(|| panic!("{who} needs the multibody model"));
    let data = s
        .data
        .unwrap_or_else(|| panic!("{who} needs the multibody data"));
    let cd = s
        .contact_data
        .unwrap_or_else(|| panic!("{who}: the node has no contact data"));
    (model, data, cd)
}

/// `Σ R_k λ_k[0..3]` over the node's contacts `idx` (world axes, N).
fn world_force(s: &Shared, idx: &[usize], who: &str) -> Vector3<f64> {
    let (model, data, cd) = parts(s, who);
    let mut f = Vector3::zeros();
    for &k in idx {
        let c = s
            .contacts
            .get(k)
            .unwrap_or_else(|| panic!("{who}: contact {k} is not in the node's contact list"));
        let off = cd.offsets[k];
        let lam = Vector3::new(cd.lambda[off], cd.lambda[off + 1], cd.lambda[off + 2]);
        f += frame_rotation(model, data, c.frame) * lam;
    }
    f
}

/// Scratch of the world-force derivatives: a frame Jacobian and `∂F/∂x` (3 × 2nv), `∂F/∂u` (3 × nu).
pub struct ForceWs {
    j: Matrix6xX<f64>,
    df: DMatrix<f64>,
    dfu: DMatrix<f64>,
}

impl ForceWs {
    fn new(model: &Model) -> Self {
        ForceWs {
            j: Matrix6xX::zeros(model.nv),
            df: DMatrix::zeros(3, 2 * model.nv),
            dfu: DMatrix::zeros(3, model.nu()),
        }
    }
}

/// `∂F/∂x` and `∂F/∂u` of [`world_force`] into `ws.df`, `ws.dfu`.
fn world_force_diff(s: &Shared, idx: &[usize], ws: &mut ForceWs, who: &str) {
    let (model, data, cd) = parts(s, who);
    ws.df.fill(0.0);
    ws.dfu.fill(0.0);
    for &k in idx {
        let frame = s.contacts[k].frame;
        let off = cd.offsets[k];
        frame_jacobian(model, data, frame, ReferenceFrame::Local, &mut ws.j);
        let rot = frame_rotation(model, data, frame);
        super::contact::world_force_derivatives(
            cd,
            off,
            &rot,
            &ws.j,
            s.actuation_offset,
            (&mut ws.df, &mut ws.dfu),
            true,
        );
    }
}

/// One stance leg of the SLIP: the node's contacts of its foot and the fixed point its spring starts from.
#[derive(Clone, Debug, Serialize)]
pub struct SlipLeg {
    /// Indices of the foot's contacts in the node's contact list.
    pub contacts: Vec<usize>,
    /// The leg's foot point (world, m).
    pub anchor: [f64; 3],
}

/// `r = (Σ_k R_k λ_k − Σ_i k·max(L0 − ‖d_i‖, 0)·d_i/‖d_i‖) / (m g)`, `d_i = c(q) − p_i`: the plan's total
/// contact force (which sets `m c̈ + m g`) against the force of the bipedal SLIP's stance legs on the CoM (Geyer
/// et al. 2006), in body weights. A stretched leg (`‖d‖ ≥ L0`) pushes nothing, as the SLIP's.
#[derive(Serialize)]
pub struct ResidualSlipForce {
    /// `slip_force` (in `problem.json`).
    pub kind: &'static str,
    /// The model (sizes the workspace).
    #[serde(skip)]
    pub model: Arc<Model>,
    /// The stance legs (one or two).
    pub legs: Vec<SlipLeg>,
    /// Leg stiffness (N/m).
    pub stiffness: f64,
    /// Leg rest length (m).
    pub rest_length: f64,
    /// Body weight `m g` (N) that scales the residual.
    pub body_weight: f64,
    #[serde(skip)]
    all: Vec<usize>,
    #[serde(skip)]
    com: ResidualComPosition,
}

impl ResidualSlipForce {
    /// The SLIP residual of `model` with `legs`, stiffness `k` (N/m) and rest length `l0` (m), scaled by the
    /// model's weight.
    pub fn new(model: Arc<Model>, legs: Vec<SlipLeg>, k: f64, l0: f64) -> Self {
        let mass: f64 = model.inertias.iter().map(|i| i.mass).sum();
        let all = legs
            .iter()
            .flat_map(|l| l.contacts.iter().copied())
            .collect();
        let com = ResidualComPosition::new(model.clone(), Vector3::zeros());
        ResidualSlipForce {
            kind: "slip_force",
            model,
            legs,
            stiffness: k,
            rest_length: l0,
            body_weight: mass * crate::gait::slip::GRAVITY,
            all,
            com,
        }
    }

    /// The legs' spring force on a CoM at `c` (N).
    pub fn spring_force(&self, c: &Vector3<f64>) -> Vector3<f64> {
        let mut f = Vector3::zeros();
        for leg in &self.legs {
            let d = c - Vector3::from(leg.anchor);
            let l = d.norm();
            if l < self.rest_length && l > 0.0 {
                f += d * (self.stiffness * (self.rest_length - l) / l);
            }
        }
        f
    }
}

/// Workspace of the SLIP residual: the CoM's, its value and Jacobian, and the force scratch.
pub struct SlipWs {
    com: ComWs,
    c: DVector<f64>,
    jc: DMatrix<f64>,
    jcu: DMatrix<f64>,
    force: ForceWs,
}

impl ResidualModel for ResidualSlipForce {
    type Workspace = SlipWs;

    fn nr(&self) -> usize {
        3
    }

    fn depends_on_u(&self) -> bool {
        true
    }

    fn create_workspace(&self) -> SlipWs {
        let m = &*self.model;
        SlipWs {
            com: self.com.create_workspace(),
            c: DVector::zeros(3),
            jc: DMatrix::zeros(3, 2 * m.nv),
            jcu: DMatrix::zeros(3, 0),
            force: ForceWs::new(m),
        }
    }

    fn calc(
        &self,
        r: &mut DVector<f64>,
        ws: &mut SlipWs,
        x: &DVector<f64>,
        u: Option<&DVector<f64>>,
        s: &Shared,
    ) {
        self.com.calc(&mut ws.c, &mut ws.com, x, u, s);
        let c = Vector3::new(ws.c[0], ws.c[1], ws.c[2]);
        let f = world_force(s, &self.all, "ResidualSlipForce") - self.spring_force(&c);
        for i in 0..3 {
            r[i] = f[i] / self.body_weight;
        }
    }

    fn calc_diff(
        &self,
        rx: &mut DMatrix<f64>,
        ru: &mut DMatrix<f64>,
        ws: &mut SlipWs,
        x: &DVector<f64>,
        u: Option<&DVector<f64>>,
        s: &Shared,
    ) {
        self.com.calc(&mut ws.c, &mut ws.com, x, u, s);
        ws.jc.fill(0.0);
        self.com
            .calc_diff(&mut ws.jc, &mut ws.jcu, &mut ws.com, x, u, s);
        world_force_diff(s, &self.all, &mut ws.force, "ResidualSlipForce");
        let c = Vector3::new(ws.c[0], ws.c[1], ws.c[2]);
        // ∂F_i/∂c = k [(L0/L − 1) I − L0/L³ d dᵀ] for a compressed leg.
        let mut dfc = Matrix3::zeros();
        for leg in &self.legs {
            let d = c - Vector3::from(leg.anchor);
            let l = d.norm();
            if l < self.rest_length && l > 0.0 {
                let (k, l0) = (self.stiffness, self.rest_length);
                dfc += Matrix3::identity() * (k * (l0 / l - 1.0))
                    - d * d.transpose() * (k * l0 / (l * l * l));
            }
        }
        let nx = rx.ncols();
        let w = 1.0 / self.body_weight;
        for col in 0..nx {
            let jc = Vector3::new(ws.jc[(0, col)], ws.jc[(1, col)], ws.jc[(2, col)]);
            let sc = dfc * jc;
            for i in 0..3 {
                rx[(i, col)] = (ws.force.df[(i, col)] - sc[i]) * w;
            }
        }
        for col in 0..ru.ncols() {
            for i in 0..3 {
                ru[(i, col)] = ws.force.dfu[(i, col)] * w;
            }
        }
    }
}

impl ResidualStructure for ResidualSlipForce {}

/// `r = q_knee − θ_hs − κ·F_z / (m g)`: after a heel strike, the knee's angle (OpenSim sign, flexion
/// negative) follows its heel-strike angle plus a gain times the foot's vertical force in body weights, the
/// loading response's shock absorption (people flex the knee as the impact force rises).
#[derive(Serialize)]
pub struct ResidualKneeImpact {
    /// `knee_impact` (in `problem.json`).
    pub kind: &'static str,
    /// The model (sizes the workspace).
    #[serde(skip)]
    pub model: Arc<Model>,
    /// Index of the knee angle in `q`.
    pub q_index: usize,
    /// Index of the knee rate in `v` (and the tangent's configuration rows).
    pub v_index: usize,
    /// Indices of the foot's contacts in the node's contact list.
    pub contacts: Vec<usize>,
    /// The knee angle at heel strike (rad).
    pub heel_strike_angle: f64,
    /// Knee angle per body weight of vertical force (rad).
    pub gain: f64,
    /// Body weight `m g` (N).
    pub body_weight: f64,
}

impl ResidualKneeImpact {
    /// The knee-at-impact residual of the knee at `q_index`/`v_index` with the foot's `contacts`.
    pub fn new(
        model: Arc<Model>,
        (q_index, v_index): (usize, usize),
        contacts: Vec<usize>,
        heel_strike_angle: f64,
        gain: f64,
    ) -> Self {
        let mass: f64 = model.inertias.iter().map(|i| i.mass).sum();
        ResidualKneeImpact {
            kind: "knee_impact",
            model,
            q_index,
            v_index,
            contacts,
            heel_strike_angle,
            gain,
            body_weight: mass * crate::gait::slip::GRAVITY,
        }
    }
}

impl ResidualModel for ResidualKneeImpact {
    type Workspace = ForceWs;

    fn nr(&self) -> usize {
        1
    }

    fn depends_on_u(&self) -> bool {
        true
    }

    fn create_workspace(&self) -> ForceWs {
        ForceWs::new(&self.model)
    }

    fn calc(
        &self,
        r: &mut DVector<f64>,
        _ws: &mut ForceWs,
        x: &DVector<f64>,
        _u: Option<&DVector<f64>>,
        s: &Shared,
    ) {
        let fz = world_force(s, &self.contacts, "ResidualKneeImpact").z;
        r[0] = x[self.q_index] - self.heel_strike_angle - self.gain * fz / self.body_weight;
    }

    fn calc_diff(
        &self,
        rx: &mut DMatrix<f64>,
        ru: &mut DMatrix<f64>,
        ws: &mut ForceWs,
        _x: &DVector<f64>,
        _u: Option<&DVector<f64>>,
        s: &Shared,
    ) {
        world_force_diff(s, &self.contacts, ws, "ResidualKneeImpact");
        let w = -self.gain / self.body_weight;
        for col in 0..rx.ncols() {
            rx[(0, col)] = w * ws.df[(2, col)];
        }
        rx[(0, self.v_index)] += 1.0;
        for col in 0..ru.ncols() {
            ru[(0, col)] = w * ws.dfu[(2, col)];
        }
    }
}

impl ResidualStructure for ResidualKneeImpact {}

/// `r = F_z / (m g)`: the vertical world force of a set of the node's contacts (one foot's), in body weights.
/// Under an upper barrier it caps a foot's load: the loading ramp after a heel strike and the per-foot cap
/// (docs/kinetics.md).
#[derive(Serialize)]
pub struct ResidualVerticalForce {
    /// `vertical_force` (in `problem.json`).
    pub kind: &'static str,
    /// The model (sizes the workspace).
    #[serde(skip)]
    pub model: Arc<Model>,
    /// Indices of the contacts in the node's contact list.
    pub contacts: Vec<usize>,
    /// Body weight `m g` (N).
    pub body_weight: f64,
}

impl ResidualVerticalForce {
    /// The vertical force of `contacts` of `model`, in its body weights.
    pub fn new(model: Arc<Model>, contacts: Vec<usize>) -> Self {
        let mass: f64 = model.inertias.iter().map(|i| i.mass).sum();
        ResidualVerticalForce {
            kind: "vertical_force",
            model,
            contacts,
            body_weight: mass * crate::gait::slip::GRAVITY,
        }
    }
}

impl ResidualModel for ResidualVerticalForce {
    type Workspace = ForceWs;

    fn nr(&self) -> usize {
        1
    }

    fn depends_on_u(&self) -> bool {
        true
    }

    fn create_workspace(&self) -> ForceWs {
        ForceWs::new(&self.model)
    }

    fn calc(
        &self,
        r: &mut DVector<f64>,
        _ws: &mut ForceWs,
        _x: &DVector<f64>,
        _u: Option<&DVector<f64>>,
        s: &Shared,
    ) {
        r[0] = world_force(s, &self.contacts, "ResidualVerticalForce").z / self.body_weight;
    }

    fn calc_diff(
        &self,
        rx: &mut DMatrix<f64>,
        ru: &mut DMatrix<f64>,
        ws: &mut ForceWs,
        _x: &DVector<f64>,
        _u: Option<&DVector<f64>>,
        s: &Shared,
    ) {
        world_force_diff(s, &self.contacts, ws, "ResidualVerticalForce");
        let w = 1.0 / self.body_weight;
        for col in 0..rx.ncols() {
            rx[(0, col)] = w * ws.df[(2, col)];
        }
        for col in 0..ru.ncols() {
            ru[(0, col)] = w * ws.dfu[(2, col)];
        }
    }
}

impl ResidualStructure for ResidualVerticalForce {}
