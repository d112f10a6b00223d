//! Residuals of the contact forces: the force (or wrench) of one contact, and its linearized friction cone.
//!
//! Both read the node's contact set and [`ContactData`](crate::algorithms::contact::ContactData) through
//! [`Shared`]: `lambda` in `calc`, and `dl_dq`, `dl_dv`, `dl_dtau` in `calc_diff`. The control drives
//! `τ[actuation_offset..]`, so `∂λ/∂u` is the block `dl_dtau[:, offset..]`. Forces are those the environment applies
//! on the body, in the contact frame (Pinocchio's LOCAL convention), the contact normal being the frame's z axis.

use super::super::{ResidualModel, ResidualStructure, Shared};
use crate::algorithms::contact::{ContactData, ContactKind};
use crate::algorithms::{ReferenceFrame, frame_jacobian};
use nalgebra::{DMatrix, DVector, Matrix3, Matrix6xX, Vector3};
use serde::{Serialize, Serializer};

/// The world rotation of contact `k`'s frame at the node's state.
fn mb_rotation(s: &Shared, k: usize) -> Matrix3<f64> {
    let data = s
        .data
        .expect("a world-aligned cone needs the multibody data");
    data.o_mf[s.contacts[k].frame].rotation
}

/// The contact data and the row offset and dimension of contact `k` (a contact residual on a node without that
/// contact is a programming error of the problem's construction).
fn contact_rows<'a>(s: &'a Shared, k: usize, who: &str) -> (&'a ContactData, usize, usize) {
    let cd = s
        .contact_data
        .unwrap_or_else(|| panic!("{who}: the node has no contact data"));
    let c = s.contacts.get(k).unwrap_or_else(|| {
        panic!(
            "{who}: contact {k} is not in the node's contact list ({} contacts)",
            s.contacts.len()
        )
    });
    (cd, cd.offsets[k], c.kind.dim())
}

/// `Rx = A·[∂λ_k/∂q, ∂λ_k/∂v]` and `Ru = A·∂λ_k/∂τ[:, offset..]`, with `A` (nr × m) acting on the first m rows of
/// contact k's force (m ≤ its dimension).
fn chain_force_derivatives(
    a: &DMatrix<f64>,
    cd: &ContactData,
    off: usize,
    offset: usize,
    rx: &mut DMatrix<f64>,
    ru: &mut DMatrix<f64>,
) {
    let nv = cd.dl_dq.ncols();
    let (nr, m) = a.shape();
    for c in 0..nv {
        for r in 0..nr {
            let (mut sq, mut sv) = (0.0, 0.0);
            for j in 0..m {
                let w = a[(r, j)];
                if w != 0.0 {
                    sq += w * cd.dl_dq[(off + j, c)];
                    sv += w * cd.dl_dv[(off + j, c)];
                }
            }
            rx[(r, c)] = sq;
            rx[(r, nv + c)] = sv;
        }
    }
    for c in 0..ru.ncols() {
        for r in 0..nr {
            let mut su = 0.0;
            for j in 0..m {
                let w = a[(r, j)];
                if w != 0.0 {
                    su += w * cd.dl_dtau[(off + j, offset + c)];
                }
            }
            ru[(r, c)] = su;
        }
    }
}

/// `r = λ_k − λ_ref`: the force (3D contact) or wrench `[f; n]` (6D contact) of the node's contact `k`, in its
/// contact frame. `Rx` and `Ru` are the rows of `∂λ/∂(q, v)` and `∂λ/∂τ[:, offset..]`.
pub struct ResidualContactForce {
    /// Index of the contact in the node's contact list.
    pub contact: usize,
    /// Target force (3 rows) or wrench (6 rows); its length must be the contact's dimension.
    pub reference: DVector<f64>,
    /// `∂r/∂λ_k = I`, kept as a matrix for the shared chain rule.
    identity: DMatrix<f64>,
}

impl ResidualContactForce {
    /// A force residual of contact `contact` towards `reference` (length 3 for a point contact, 6 for a
    /// placement contact).
    pub fn new(contact: usize, reference: DVector<f64>) -> Self {
        assert!(
            reference.len() == 3 || reference.len() == 6,
            "a contact force has 3 or 6 components"
        );
        let n = reference.len();
        Self {
            contact,
            reference,
            identity: DMatrix::identity(n, n),
        }
    }

    /// A residual of contact `contact` of `kind` towards zero (plain force regularization).
    pub fn zero(contact: usize, kind: ContactKind) -> Self {
        Self::new(contact, DVector::zeros(kind.dim()))
    }
}

impl ResidualModel for ResidualContactForce {
    type Workspace = ();

    fn nr(&self) -> usize {
        self.reference.len()
    }

    fn depends_on_u(&self) -> bool {
        true
    }

    fn create_workspace(&self) {}

    fn calc(
        &self,
        r: &mut DVector<f64>,
        _ws: &mut (),
        _x: &DVector<f64>,
        _u: Option<&DVector<f64>>,
        s: &Shared,
    ) {
        let (cd, off, dim) = contact_rows(s, self.contact, "ResidualContactForce");
        assert_eq!(
            dim,
            self.reference.len(),
            "ResidualContactForce: contact {} has dimension {dim}",
            self.contact
        );
        for k in 0..dim {
            r[k] = cd.lambda[off + k] - self.reference[k];
        }
    }

    fn calc_diff(
        &self,
        rx: &mut DMatrix<f64>,
        ru: &mut DMatrix<f64>,
        _ws: &mut (),
        _x: &DVector<f64>,
        _u: Option<&DVector<f64>>,
        s: &Shared,
    ) {
        let (cd, off, _) = contact_rows(s, self.contact, "ResidualContactForce");
        chain_force_derivatives(&self.identity, cd, off, s.actuation_offset, rx, ru);
    }
}

impl ResidualStructure for ResidualContactForce {}

impl Serialize for ResidualContactForce {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        #[derive(Serialize)]
        struct D<'a> {
            kind: &'static str,
            contact: usize,
            reference: &'a [f64],
        }
        D {
            kind: "contact_force",
            contact: self.contact,
            reference: self.reference.as_slice(),
        }
        .serialize(s)
    }
}

/// `r = A·λ_k ≥ 0`: the linearized Coulomb cone of contact `k`, for [`Activation::lower_barrier`] at 0.
///
/// With the normal force `f_n = λ_z`, the tangential force `f_t = (λ_x, λ_y)` and facet directions
/// `d_i = (cos 2πi/n, sin 2πi/n)`, the rows are `μ'·f_n − d_i·f_t` for `i < n`, then `f_n` (unilaterality), then,
/// for a 6D sole contact, one row `d f_n + a n_y − b n_x` per edge `a p_x + b p_y ≤ d` of a convex
/// centre-of-pressure polygon in the frame's x–y plane (the CoP is `p = (−n_y/f_n, n_x/f_n)`); a box of
/// half-sizes `(l_x, l_y)` about the frame origin gives the four rows `l_x f_n + n_y`, `l_x f_n − n_y`,
/// `l_y f_n − n_x`, `l_y f_n + n_x`. The inner approximation uses `μ' = μ·cos(π/n)`, so the polygon is inscribed in the true cone; the outer
/// one `μ' = μ`.
///
/// [`Activation::lower_barrier`]: super::super::Activation::lower_barrier
pub struct ResidualContactFrictionCone {
    /// Index of the contact in the node's contact list.
    pub contact: usize,
    /// Friction coefficient μ.
    pub mu: f64,
    /// Number of facets of the polygonal cone.
    pub facets: usize,
    /// Inner (inscribed) approximation.
    pub inner: bool,
    /// Edges `(a, b, d)` of the CoP polygon (`a p_x + b p_y ≤ d`), for a 6D contact.
    pub cop: Option<Vec<[f64; 3]>>,
    /// Torsional friction coefficient γ (m): `|n_z| ≤ γ f_n`, for a 6D contact.
    pub torsion: Option<f64>,
    /// For a 3D contact: the cone about the world's vertical (the force rotated to world-aligned axes) rather
    /// than about the contact frame's z axis, which tilts with the foot as it rolls on its heel or toe.
    pub world_aligned: bool,
    /// The constraint matrix (nr × 3, or nr × 6 with CoP rows).
    a: DMatrix<f64>,
}

/// Workspace of a world-aligned cone: the frame's LOCAL Jacobian and `∂(Rλ)/∂x`.
pub struct ConeWs {
    j: Matrix6xX<f64>,
    df: DMatrix<f64>,
    dfu: DMatrix<f64>,
}

impl ResidualContactFrictionCone {
    /// A force cone of contact `contact` with `facets ≥ 3` facets.
    pub fn new(contact: usize, mu: f64, facets: usize, inner: bool) -> Self {
        Self::build(contact, mu, facets, inner, None)
    }

    /// A force cone plus the CoP box of a 6D (sole) contact: `|CoP_x| ≤ half_x`, `|CoP_y| ≤ half_y`.
    pub fn with_cop(
        contact: usize,
        mu: f64,
        facets: usize,
        inner: bool,
        half_x: f64,
        half_y: f64,
    ) -> Self {
        assert!(
            half_x > 0.0 && half_y > 0.0,
            "the CoP box needs positive half-sizes"
        );
        let edges = vec![
            [1.0, 0.0, half_x],
            [-1.0, 0.0, half_x],
            [0.0, 1.0, half_y],
            [0.0, -1.0, half_y],
        ];
        Self::build(contact, mu, facets, inner, Some(edges))
    }

    /// A force cone plus a convex CoP polygon of a 6D (sole) contact, its vertices counter-clockwise in the
    /// frame's x–y plane (at least 3; the frame origin need not be inside).
    pub fn with_cop_polygon(
        contact: usize,
        mu: f64,
        facets: usize,
        inner: bool,
        vertices: &[[f64; 2]],
    ) -> Self {
        let n = vertices.len();
        assert!(n >= 3, "a CoP polygon needs at least 3 vertices");
        let edges = (0..n)
            .map(|i| {
                let (p, q) = (vertices[i], vertices[(i + 1) % n]);
                let (dx, dy) = (q[0] - p[0], q[1] - p[1]);
                let len = dx.hypot(dy);
                assert!(len > 0.0, "repeated CoP polygon vertex");
                // Outward normal of a counter-clockwise edge.
                let (a, b) = (dy / len, -dx / len);
                [a, b, a * p[0] + b * p[1]]
            })
            .collect::<Vec<_>>();
        for e in &edges {
            for v in vertices {
                assert!(
                    e[0] * v[0] + e[1] * v[1] <= e[2] + 1e-12,
                    "the CoP polygon must be convex and counter-clockwise"
                );
            }
        }
        Self::build(contact, mu, facets, inner, Some(edges))
    }

    fn build(
        contact: usize,
        mu: f64,
        facets: usize,
        inner: bool,
        cop: Option<Vec<[f64; 3]>>,
    ) -> Self {
        assert!(
            facets >= 3,
            "a polygonal friction cone needs at least 3 facets"
        );
        assert!(mu > 0.0, "the friction coefficient must be positive");
        let n = facets;
        let cols = if cop.is_some() { 6 } else { 3 };
        let rows = n + 1 + cop.as_ref().map_or(0, |e| e.len());
        let mu_eff = if inner {
            mu * (std::f64::consts::PI / n as f64).cos()
        } else {
            mu
        };
        let mut a = DMatrix::zeros(rows, cols);
        for i in 0..n {
            let th = 2.0 * std::f64::consts::PI * i as f64 / n as f64;
            a[(i, 0)] = -th.cos();
            a[(i, 1)] = -th.sin();
            a[(i, 2)] = mu_eff;
        }
        a[(n, 2)] = 1.0;
        if let Some(edges) = &cop {
            // a p_x + b p_y ≤ d with p = (−n_y, n_x)/f_n, multiplied by f_n ≥ 0.
            for (k, [ea, eb, ed]) in edges.iter().enumerate() {
                let r = n + 1 + k;
                a[(r, 2)] = *ed;
                a[(r, 3)] = -eb;
                a[(r, 4)] = *ea;
            }
        }
        Self {
            contact,
            mu,
            facets,
            inner,
            cop,
            torsion: None,
            world_aligned: false,
            a,
        }
    }

    /// The same cone about the world's vertical (3D contacts only; see [`Self::world_aligned`]).
    pub fn world_aligned(mut self) -> Self {
        assert!(
            self.cop.is_none(),
            "a world-aligned cone is for 3D contacts"
        );
        self.world_aligned = true;
        self
    }

    /// Adds the torsional-friction rows `γ f_n − n_z ≥ 0` and `γ f_n + n_z ≥ 0` (6D contacts only): a sole
    /// resists a yaw moment only up to friction times a lever of the order of its contact patch.
    pub fn with_torsion(mut self, gamma: f64) -> Self {
        assert!(
            self.a.ncols() == 6,
            "torsional friction is for 6D (sole) contacts"
        );
        assert!(gamma > 0.0, "the torsion coefficient must be positive");
        let r = self.a.nrows();
        self.a = self.a.insert_rows(r, 2, 0.0);
        self.a[(r, 2)] = gamma;
        self.a[(r, 5)] = -1.0;
        self.a[(r + 1, 2)] = gamma;
        self.a[(r + 1, 5)] = 1.0;
        self.torsion = Some(gamma);
        self
    }

    /// The constraint matrix `A` (`r = A·λ_k`).
    pub fn matrix(&self) -> &DMatrix<f64> {
        &self.a
    }
}

impl ResidualModel for ResidualContactFrictionCone {
    type Workspace = ConeWs;

    fn nr(&self) -> usize {
        self.a.nrows()
    }

    fn depends_on_u(&self) -> bool {
        true
    }

    fn calc(
        &self,
        r: &mut DVector<f64>,
        _ws: &mut ConeWs,
        _x: &DVector<f64>,
        _u: Option<&DVector<f64>>,
        s: &Shared,
    ) {
        let (cd, off, dim) = contact_rows(s, self.contact, "ResidualContactFrictionCone");
        assert!(
            self.a.ncols() <= dim,
            "ResidualContactFrictionCone: CoP rows need a 6D contact (contact {} has dimension {dim})",
            self.contact
        );
        let mut f = [0.0; 6];
        f[..self.a.ncols()].copy_from_slice(&cd.lambda.as_slice()[off..off + self.a.ncols()]);
        if self.world_aligned {
            let rot = mb_rotation(s, self.contact);
            let w = rot * Vector3::new(f[0], f[1], f[2]);
            f[..3].copy_from_slice(w.as_slice());
        }
        for i in 0..self.a.nrows() {
            let mut acc = 0.0;
            for j in 0..self.a.ncols() {
                acc += self.a[(i, j)] * f[j];
            }
            r[i] = acc;
        }
    }

    fn create_workspace(&self) -> ConeWs {
        self.create_workspace_sized(0, 0)
    }

    fn create_workspace_sized(&self, ndx: usize, nu: usize) -> ConeWs {
        // Only a world-aligned cone uses it: the Jacobian of its frame and ∂(Rλ)/∂(x, u).
        let (nv, nu) = if self.world_aligned {
            (ndx / 2, nu)
        } else {
            (0, 0)
        };
        ConeWs {
            j: Matrix6xX::zeros(nv),
            df: DMatrix::zeros(3, 2 * nv),
            dfu: DMatrix::zeros(3, nu),
        }
    }

    fn calc_diff(
        &self,
        rx: &mut DMatrix<f64>,
        ru: &mut DMatrix<f64>,
        ws: &mut ConeWs,
        _x: &DVector<f64>,
        _u: Option<&DVector<f64>>,
        s: &Shared,
    ) {
        let (cd, off, _) = contact_rows(s, self.contact, "ResidualContactFrictionCone");
        if !self.world_aligned {
            chain_force_derivatives(&self.a, cd, off, s.actuation_offset, rx, ru);
            return;
        }
        // f_w = R·λ; R(q ⊕ δ) = R·exp([J_ω δ]×), so ∂f_w/∂q = R·(∂λ/∂q − [λ]×·J_ω) with J_ω the LOCAL angular
        // Jacobian of the contact frame; ∂f_w/∂(v, τ) = R·∂λ/∂(v, τ).
        let model = s
            .model
            .expect("a world-aligned cone needs the multibody model");
        let data = s
            .data
            .expect("a world-aligned cone needs the multibody data");
        let nv = model.nv;
        let nu = ru.ncols();
        if ws.j.ncols() != nv || ws.dfu.ncols() != nu {
            // A workspace not sized for this node (`create_workspace`): CostSum sizes its own.
            ws.j = Matrix6xX::zeros(nv);
            ws.df = DMatrix::zeros(3, 2 * nv);
            ws.dfu = DMatrix::zeros(3, nu);
        }
        let frame = s.contacts[self.contact].frame;
        frame_jacobian(model, data, frame, ReferenceFrame::Local, &mut ws.j);
        let rot = data.o_mf[frame].rotation;
        world_force_derivatives(
            cd,
            off,
            &rot,
            &ws.j,
            s.actuation_offset,
            (&mut ws.df, &mut ws.dfu),
            false,
        );
        for r in 0..self.a.nrows() {
            for c in 0..2 * nv {
                rx[(r, c)] = (0..3).map(|i| self.a[(r, i)] * ws.df[(i, c)]).sum();
            }
            for c in 0..nu {
                ru[(r, c)] = (0..3).map(|i| self.a[(r, i)] * ws.dfu[(i, c)]).sum();
            }
        }
    }
}

impl ResidualStructure for ResidualContactFrictionCone {}

impl Serialize for ResidualContactFrictionCone {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        #[derive(Serialize)]
        struct D<'a> {
            kind: &'static str,
            contact: usize,
            mu: f64,
            facets: usize,
            inner: bool,
            cop_edges: &'a Option<Vec<[f64; 3]>>,
            torsion: Option<f64>,
            cop_note: &'static str,
            world_aligned: bool,
        }
        D {
            kind: "contact_friction_cone",
            contact: self.contact,
            mu: self.mu,
            facets: self.facets,
            inner: self.inner,
            cop_edges: &self.cop,
            torsion: self.torsion,
            cop_note: "rows [a, b, d]: a p_x + b p_y <= d in the contact frame, p the centre of pressure",
            world_aligned: self.world_aligned,
        }
        .serialize(s)
    }
}

/// `∂f_w/∂x` (3 × 2nv) and `∂f_w/∂u` (3 × nu) of a 3D contact force expressed in the world, `f_w = R·λ`:
/// `∂f_w/∂q = R·(∂λ/∂q − [λ]×·J_ω)` with `J_ω` the angular rows of the contact frame's LOCAL Jacobian `j`, and
/// `∂f_w/∂(v, τ) = R·∂λ/∂(v, τ)`. Written into `(df, dfu)`, or added to them with `accumulate` (a sum over
/// contacts).
pub(super) fn world_force_derivatives(
    cd: &ContactData,
    off: usize,
    rot: &Matrix3<f64>,
    j: &Matrix6xX<f64>,
    actuation_offset: usize,
    (df, dfu): (&mut DMatrix<f64>, &mut DMatrix<f64>),
    accumulate: bool,
) {
    let nv = j.ncols();
    let put = |m: &mut DMatrix<f64>, r: usize, c: usize, v: f64| {
        if accumulate {
            m[(r, c)] += v;
        } else {
            m[(r, c)] = v;
        }
    };
    let lam = Vector3::new(cd.lambda[off], cd.lambda[off + 1], cd.lambda[off + 2]);
    for c in 0..nv {
        let jw = Vector3::new(j[(3, c)], j[(4, c)], j[(5, c)]);
        let dq = Vector3::new(
            cd.dl_dq[(off, c)],
            cd.dl_dq[(off + 1, c)],
            cd.dl_dq[(off + 2, c)],
        ) + jw.cross(&lam);
        let dv = Vector3::new(
            cd.dl_dv[(off, c)],
            cd.dl_dv[(off + 1, c)],
            cd.dl_dv[(off + 2, c)],
        );
        let (a, b) = (rot * dq, rot * dv);
        for i in 0..3 {
            put(df, i, c, a[i]);
            put(df, i, nv + c, b[i]);
        }
    }
    for c in 0..dfu.ncols() {
        let col = actuation_offset + c;
        let du = rot
            * Vector3::new(
                cd.dl_dtau[(off, col)],
                cd.dl_dtau[(off + 1, col)],
                cd.dl_dtau[(off + 2, col)],
            );
        for i in 0..3 {
            put(dfu, i, c, du[i]);
        }
    }
}
