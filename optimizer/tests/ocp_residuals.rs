//! The optimal-control layer's residuals, activations and cost sums against central finite differences of their
//! own values (configurations perturbed through `integrate`), and the finite-difference action model against
//! action models with known derivatives.

mod common;

use common::{random_model, rng};
use gait_optimizer::algorithms::configuration::{self, Argument};
use gait_optimizer::algorithms::contact::{
    ContactData, ContactKind, RigidContact, contact_dynamics, contact_dynamics_derivatives,
};
use gait_optimizer::algorithms::kinematics_derivatives::forward_kinematics_derivatives;
use gait_optimizer::algorithms::{
    ReferenceFrame, center_of_mass, com_jacobian, forward_kinematics, forward_kinematics_vel,
    frame_velocity, update_frame_placements,
};
use gait_optimizer::human::{ModelDescription, Subject, UrdfOptions, scaling, write_urdf};
use gait_optimizer::multibody::{Data, Model};
use gait_optimizer::numdiff::{NumDiff, worst_relative_error};
use gait_optimizer::ocp::contact_fwd::{DifferentialContactFwdDynamics, NamedContact};
use gait_optimizer::ocp::costs::residuals::{
    MotionPart, ResidualComPosition, ResidualContactForce, ResidualContactFrictionCone,
    ResidualControl, ResidualFramePlacement, ResidualFrameTranslation, ResidualFrameVelocity,
    ResidualState,
};
use gait_optimizer::ocp::costs::{Activation, CostSum, CostSumData, Residual, Shared};
use gait_optimizer::ocp::integrated::IntegratedActionModel;
use gait_optimizer::ocp::numdiff::ActionModelNumDiff;
use gait_optimizer::ocp::{ActionData, ActionModel, State};
use gait_optimizer::spatial::{Motion, exp6};
use nalgebra::{DMatrix, DVector, Vector3};
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use std::any::Any;
use std::path::Path;
use std::sync::{Arc, OnceLock};

const TOL: f64 = 1e-6;

/// Counts the heap allocations of the calling thread.
#[path = "common/alloc_count.rs"]
mod alloc_count;

#[global_allocator]
static ALLOCATOR: alloc_count::Counting = alloc_count::Counting;

/// The default subject (models/subjects/s01.toml scaled from models/wholebody.toml), built as the benches do.
fn subject() -> Arc<Model> {
    static MODEL: OnceLock<Arc<Model>> = OnceLock::new();
    MODEL
        .get_or_init(|| {
            let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
            let desc = ModelDescription::load(&root.join("models/wholebody.toml"))
                .expect("models/wholebody.toml");
            let subject = Subject::load(&root.join("models/subjects/s01.toml"))
                .expect("models/subjects/s01.toml");
            let scaled = scaling::scale(&desc, &subject).expect("scaling");
            let urdf = write_urdf(&scaled, &UrdfOptions::default()).expect("urdf");
            Arc::new(Model::from_urdf_str(&urdf, "s01.urdf").expect("model"))
        })
        .clone()
}

fn check(name: &str, a: &DMatrix<f64>, n: &DMatrix<f64>, tol: f64) -> f64 {
    let (e, r, c) = worst_relative_error(a, n);
    assert!(
        e < tol,
        "{name}: relative error {e:.3e} at ({r}, {c}): analytic {} vs numeric {}",
        a[(r, c)],
        n[(r, c)]
    );
    e
}

fn join(q: &DVector<f64>, v: &DVector<f64>) -> DVector<f64> {
    let mut x = DVector::zeros(q.len() + v.len());
    x.rows_mut(0, q.len()).copy_from(q);
    x.rows_mut(q.len(), v.len()).copy_from(v);
    x
}

fn split(model: &Model, x: &DVector<f64>) -> (DVector<f64>, DVector<f64>) {
    (
        x.rows(0, model.nq).into_owned(),
        x.rows(model.nq, model.nv).into_owned(),
    )
}

fn hstack(a: &DMatrix<f64>, b: &DMatrix<f64>) -> DMatrix<f64> {
    let mut m = DMatrix::zeros(a.nrows(), a.ncols() + b.ncols());
    m.columns_mut(0, a.ncols()).copy_from(a);
    m.columns_mut(a.ncols(), b.ncols()).copy_from(b);
    m
}

/// What ran before the residuals: the kinematics alone, or contact dynamics with `τ = [0; u]`.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Mode {
    Kinematics,
    Contact,
}

/// One node's multibody context: the data the dynamics leave for the residuals.
struct Node {
    model: Arc<Model>,
    contacts: Vec<RigidContact>,
    data: Data,
    cd: ContactData,
    offset: usize,
    tau: DVector<f64>,
}

impl Node {
    fn new(model: Arc<Model>, contacts: Vec<RigidContact>) -> Node {
        let data = Data::new(&model);
        let cd = ContactData::new(&model, &contacts);
        let offset = model.nv - model.nu();
        let tau = DVector::zeros(model.nv);
        Node {
            model,
            contacts,
            data,
            cd,
            offset,
            tau,
        }
    }

    /// The dynamics of `calc` (`diff = false`) or of `calc_diff` (`diff = true`) at `(x, u)`.
    fn run(&mut self, mode: Mode, x: &DVector<f64>, u: &DVector<f64>, diff: bool) {
        let m = &*self.model;
        let (q, v) = split(m, x);
        match mode {
            Mode::Kinematics => {
                if diff {
                    forward_kinematics_derivatives(
                        m,
                        &mut self.data,
                        &q,
                        &v,
                        &DVector::zeros(m.nv),
                    );
                } else {
                    forward_kinematics_vel(m, &mut self.data, &q, &v);
                    update_frame_placements(m, &mut self.data);
                }
            }
            Mode::Contact => {
                self.tau.fill(0.0);
                self.tau.rows_mut(self.offset, u.len()).copy_from(u);
                contact_dynamics(
                    m,
                    &mut self.data,
                    &mut self.cd,
                    &self.contacts,
                    &q,
                    &v,
                    &self.tau,
                    0.0,
                )
                .expect("contact dynamics");
                if diff {
                    contact_dynamics_derivatives(
                        m,
                        &mut self.data,
                        &mut self.cd,
                        &self.contacts,
                        &q,
                        &v,
                    );
                }
            }
        }
    }

    fn shared(&self) -> Shared<'_> {
        Shared {
            model: Some(&self.model),
            data: Some(&self.data),
            contacts: &self.contacts,
            contact_data: Some(&self.cd),
            actuation_offset: self.offset,
        }
    }

    fn value(
        &mut self,
        mode: Mode,
        res: &dyn Residual,
        ws: &mut dyn Any,
        x: &DVector<f64>,
        u: &DVector<f64>,
    ) -> DVector<f64> {
        self.run(mode, x, u, false);
        let mut r = DVector::zeros(res.nr());
        res.calc(&mut r, ws, x, Some(u), &self.shared());
        r
    }
}

/// Central differences with Richardson extrapolation, `(4·D(h/2) − D(h))/3` at `h = 1e-5`: the truncation error
/// is O(h⁴), which the contact forces need near singular postures (straight knees make `λ(q)` steep and curved:
/// plain central differences at `ε^(1/3)` are then off by a few 1e-7 while the analytic derivative is exact).
fn richardson(mut jac: impl FnMut(&NumDiff) -> DMatrix<f64>) -> DMatrix<f64> {
    let h = 1e-5;
    let coarse = jac(&NumDiff {
        step: h,
        central: true,
    });
    let fine = jac(&NumDiff {
        step: h / 2.0,
        central: true,
    });
    (fine * 4.0 - coarse) / 3.0
}

/// `Rx`, `Ru` of `res` at `(x, u)` against central differences of its own `calc`; returns the worst error.
fn check_residual(
    name: &str,
    node: &mut Node,
    mode: Mode,
    res: &dyn Residual,
    x: &DVector<f64>,
    u: &DVector<f64>,
) -> f64 {
    let model = node.model.clone();
    let (nv, nu, nr) = (model.nv, u.len(), res.nr());
    let mut ws = res.create_workspace(2 * nv, nu);
    // Analytic, as a cost sum calls it: calc then calc_diff at the same point, Jacobians zeroed first.
    node.run(mode, x, u, true);
    let mut r = DVector::zeros(nr);
    res.calc(&mut r, ws.as_mut(), x, Some(u), &node.shared());
    let mut rx = DMatrix::zeros(nr, 2 * nv);
    let mut ru = DMatrix::zeros(nr, nu);
    res.calc_diff(&mut rx, &mut ru, ws.as_mut(), x, Some(u), &node.shared());
    // The value after the derivative pass's dynamics is the value after calc's.
    let r0 = node.value(mode, res, ws.as_mut(), x, u);
    assert!(
        (&r - &r0).amax() <= 1e-12 * r0.amax().max(1.0),
        "{name}: calc differs between the calc and calc_diff contexts"
    );
    let (q, v) = split(&model, x);
    let nq_ = richardson(|nd| {
        nd.jacobian_q(&model, &q, |qq| {
            node.value(mode, res, ws.as_mut(), &join(qq, &v), u)
        })
    });
    let nv_ = richardson(|nd| {
        nd.jacobian(&v, |vv| {
            node.value(mode, res, ws.as_mut(), &join(&q, vv), u)
        })
    });
    let nx = hstack(&nq_, &nv_);
    let mut worst = check(&format!("{name} Rx"), &rx, &nx, TOL);
    if mode == Mode::Contact {
        let nuu = richardson(|nd| nd.jacobian(u, |uu| node.value(mode, res, ws.as_mut(), x, uu)));
        worst = worst.max(check(&format!("{name} Ru"), &ru, &nuu, TOL));
        if !res.depends_on_u() {
            assert!(
                nuu.amax() < 1e-9 * r0.amax().max(1.0) && ru.amax() == 0.0,
                "{name}: depends on u but says it does not"
            );
        }
    }
    worst
}

fn random_x(model: &Model, r: &mut ChaCha8Rng) -> DVector<f64> {
    let q = configuration::random(model, r);
    let v = DVector::from_fn(model.nv, |_, _| r.gen_range(-1.0..1.0));
    join(&q, &v)
}

/// Contacts of `frames` held near their current placement at `q` (small offsets so the Baumgarte terms act).
fn contacts_at(
    model: &Model,
    q: &DVector<f64>,
    frames: &[(&str, ContactKind)],
    r: &mut ChaCha8Rng,
) -> Vec<RigidContact> {
    let mut d = Data::new(model);
    forward_kinematics(model, &mut d, q);
    update_frame_placements(model, &mut d);
    frames
        .iter()
        .map(|&(name, kind)| {
            let frame = model.frame_id(name).expect("contact frame");
            let mut s = || r.gen_range(-0.02..0.02);
            let off = Motion::new(Vector3::new(s(), s(), s()), Vector3::new(s(), s(), s()));
            RigidContact {
                kind,
                frame,
                reference: d.o_mf[frame].compose(&exp6(&off)),
                gains: [100.0, 20.0],
            }
        })
        .collect()
}

/// Every kinematic residual of `model` on the frames `frames`, with references near the values at `x`.
fn kinematic_residuals(
    model: &Arc<Model>,
    frames: &[usize],
    x: &DVector<f64>,
    r: &mut ChaCha8Rng,
) -> Vec<(String, Box<dyn Residual>)> {
    let (q, v) = split(model, x);
    let mut d = Data::new(model);
    forward_kinematics_vel(model, &mut d, &q, &v);
    update_frame_placements(model, &mut d);
    let mut s = || r.gen_range(-0.3..0.3);
    let mut out: Vec<(String, Box<dyn Residual>)> = vec![(
        "com".into(),
        Box::new(ResidualComPosition::new(
            model.clone(),
            center_of_mass(model, &mut Data::new(model), &q) + Vector3::new(s(), s(), s()),
        )),
    )];
    for &f in frames {
        let name = &model.frames[f].name;
        out.push((
            format!("translation {name}"),
            Box::new(ResidualFrameTranslation::new(
                model.clone(),
                f,
                d.o_mf[f].translation + Vector3::new(s(), s(), s()),
            )),
        ));
        out.push((
            format!("translation {name} offset"),
            Box::new(
                ResidualFrameTranslation::new(
                    model.clone(),
                    f,
                    d.o_mf[f].translation + Vector3::new(s(), s(), s()),
                )
                .with_offset(Vector3::new(s(), s(), s())),
            ),
        ));
        let off = Motion::new(Vector3::new(s(), s(), s()), Vector3::new(s(), s(), s()));
        out.push((
            format!("placement {name}"),
            Box::new(ResidualFramePlacement::new(
                model.clone(),
                f,
                d.o_mf[f].compose(&exp6(&off)),
            )),
        ));
        for rf in [ReferenceFrame::Local, ReferenceFrame::LocalWorldAligned] {
            for part in [MotionPart::Linear, MotionPart::Angular, MotionPart::Full] {
                let reference =
                    Motion::new(Vector3::new(s(), s(), s()), Vector3::new(s(), s(), s()));
                out.push((
                    format!("velocity {name} {rf:?} {part:?}"),
                    Box::new(ResidualFrameVelocity::new(
                        model.clone(),
                        f,
                        reference,
                        rf,
                        part,
                    )),
                ));
            }
        }
    }
    out
}

#[test]
fn com_residual_matches_the_centroidal_algorithms() {
    for model in [subject(), Arc::new(random_model(12, 51))] {
        let mut r = rng(52);
        let mut node = Node::new(model.clone(), vec![]);
        for _ in 0..3 {
            let x = random_x(&model, &mut r);
            let (q, _) = split(&model, &x);
            let res = ResidualComPosition::new(model.clone(), Vector3::new(0.1, -0.2, 0.3));
            let mut ws = res.create_workspace(2 * model.nv, model.nu());
            let val = node.value(Mode::Kinematics, &res, ws.as_mut(), &x, &DVector::zeros(0));
            let mut d = Data::new(&model);
            let c = com_jacobian(&model, &mut d, &q);
            assert!((c - center_of_mass(&model, &mut Data::new(&model), &q)).norm() < 1e-12);
            let expect = c - res.reference;
            assert!((Vector3::new(val[0], val[1], val[2]) - expect).norm() < 1e-12);
            node.run(Mode::Kinematics, &x, &DVector::zeros(0), true);
            let mut rx = DMatrix::zeros(3, 2 * model.nv);
            let mut ru = DMatrix::zeros(3, 0);
            res.calc(
                &mut DVector::zeros(3),
                ws.as_mut(),
                &x,
                None,
                &node.shared(),
            );
            res.calc_diff(&mut rx, &mut ru, ws.as_mut(), &x, None, &node.shared());
            let jcom = DMatrix::from_column_slice(3, model.nv, d.jcom.as_slice());
            check(
                "Rx vs com_jacobian",
                &rx.columns(0, model.nv).into_owned(),
                &jcom,
                1e-12,
            );
            assert_eq!(rx.columns(model.nv, model.nv).amax(), 0.0);
        }
    }
}

#[test]
fn kinematic_residuals_match_finite_differences() {
    let mut worst = std::collections::BTreeMap::<String, f64>::new();
    let random = Arc::new(random_model(14, 53));
    let subj = subject();
    let tips: Vec<usize> = ["tip_3", "tip_9", "tip_14"]
        .iter()
        .map(|n| random.frame_id(n).unwrap())
        .collect();
    let body: Vec<usize> = ["sole_r", "toe_l", "root_joint"]
        .iter()
        .map(|n| subj.frame_id(n).unwrap())
        .chain([subj.frames.len() / 2, subj.frames.len() - 1])
        .collect();
    let fixed = Arc::new(
        Model::from_urdf_str_fixed_base(&common::random_tree_urdf(9, 61), "fixed.urdf")
            .expect("fixed-base tree"),
    );
    assert_eq!(fixed.nq, fixed.nv);
    let fixed_tips: Vec<usize> = ["tip_2", "tip_9"]
        .iter()
        .map(|n| fixed.frame_id(n).unwrap())
        .collect();
    for (model, frames) in [(random, tips), (subj, body), (fixed, fixed_tips)] {
        let mut r = rng(54);
        let mut node = Node::new(model.clone(), vec![]);
        for _ in 0..3 {
            let x = random_x(&model, &mut r);
            for (name, res) in kinematic_residuals(&model, &frames, &x, &mut r) {
                let e = check_residual(
                    &format!("{} {name}", model.name),
                    &mut node,
                    Mode::Kinematics,
                    res.as_ref(),
                    &x,
                    &DVector::zeros(0),
                );
                let kind = name.split(' ').next().unwrap().to_string();
                let w = worst.entry(kind).or_insert(0.0);
                *w = w.max(e);
            }
        }
    }
    eprintln!("worst relative errors (kinematics context): {worst:?}");
}

fn contact_specs() -> Vec<Vec<(&'static str, ContactKind)>> {
    vec![
        vec![
            ("sole_r", ContactKind::Placement6D),
            ("sole_l", ContactKind::Placement6D),
        ],
        vec![
            ("sole_r", ContactKind::Placement6D),
            ("heel_l", ContactKind::Point3D),
        ],
        // Two points on two feet (two on one rigid foot would be redundant).
        vec![
            ("heel_r", ContactKind::Point3D),
            ("toe_l", ContactKind::Point3D),
        ],
    ]
}

#[test]
fn contact_residuals_match_finite_differences() {
    let model = subject();
    let mut r = rng(55);
    let mut worst = std::collections::BTreeMap::<String, f64>::new();
    let mut record = |kind: &str, e: f64| {
        let w = worst.entry(kind.to_string()).or_insert(0.0);
        *w = w.max(e);
    };
    let frames: Vec<usize> = ["sole_r", "torso"]
        .iter()
        .filter_map(|n| model.frame_id(n))
        .collect();
    assert!(frames.len() >= 2, "body frames of the subject");
    for spec in contact_specs() {
        for it in 0..3 {
            let x = random_x(&model, &mut r);
            let (q, _) = split(&model, &x);
            let contacts = contacts_at(&model, &q, &spec, &mut r);
            let u = DVector::from_fn(model.nu(), |_, _| r.gen_range(-20.0..20.0));
            let mut node = Node::new(model.clone(), contacts.clone());
            node.run(Mode::Contact, &x, &u, false);
            let lambda = node.cd.lambda.clone();
            for (k, c) in contacts.iter().enumerate() {
                let dim = c.kind.dim();
                let off = node.cd.offsets[k];
                let reference =
                    DVector::from_fn(dim, |i, _| lambda[off + i] + 10.0 * (i as f64 - 2.0));
                let res = ResidualContactForce::new(k, reference.clone());
                let e = check_residual("force", &mut node, Mode::Contact, &res, &x, &u);
                record("contact_force", e);
                // The value is λ_k − ref.
                let mut ws = res.create_workspace(2 * model.nv, model.nu());
                let val = node.value(Mode::Contact, &res, ws.as_mut(), &x, &u);
                let lk = lambda.rows(off, dim).into_owned();
                assert!((val - (lk - &reference)).amax() < 1e-9 * lambda.amax());
                for (facets, inner) in [(4, true), (6, false), (8, true)] {
                    let res = ResidualContactFrictionCone::new(k, 0.7, facets, inner);
                    let e = check_residual("cone", &mut node, Mode::Contact, &res, &x, &u);
                    record("friction_cone", e);
                }
                if c.kind == ContactKind::Point3D {
                    let res = ResidualContactFrictionCone::new(k, 0.7, 8, true).world_aligned();
                    let e = check_residual("cone (world)", &mut node, Mode::Contact, &res, &x, &u);
                    record("friction_cone_world", e);
                }
                if c.kind == ContactKind::Placement6D {
                    let res = ResidualContactFrictionCone::with_cop(k, 0.7, 4, true, 0.1, 0.05);
                    let e = check_residual("cone+cop", &mut node, Mode::Contact, &res, &x, &u);
                    record("friction_cone_cop", e);
                }
            }
            // The kinematic residuals read the same data after contact dynamics (and do not depend on u); the
            // kinematics test covers them in depth, once per contact set is enough here.
            if it > 0 {
                continue;
            }
            for (name, res) in kinematic_residuals(&model, &frames, &x, &mut r) {
                let e = check_residual(&name, &mut node, Mode::Contact, res.as_ref(), &x, &u);
                record(&format!("{} (contact)", name.split(' ').next().unwrap()), e);
            }
        }
    }
    eprintln!("worst relative errors (contact context): {worst:?}");
}

#[test]
fn friction_cone_rows_are_the_linearized_cone() {
    let mu: f64 = 0.5;
    for (facets, inner) in [(4, true), (4, false), (6, true), (16, true)] {
        let cone = ResidualContactFrictionCone::new(0, mu, facets, inner);
        let a = cone.matrix();
        assert_eq!(a.shape(), (facets + 1, 3));
        let mu_eff = if inner {
            mu * (std::f64::consts::PI / facets as f64).cos()
        } else {
            mu
        };
        let inside = |f: &Vector3<f64>| (a * f).iter().all(|&x| x >= -1e-12);
        // The polygon (at f_n = 1) has the inscribed circle of radius μ' and its vertices at μ'/cos(π/n), between
        // the facet directions: the inner approximation puts them on the true cone, the outer one outside it.
        let half = std::f64::consts::PI / facets as f64;
        let vertex_radius = mu_eff / half.cos();
        if inner {
            assert!((vertex_radius - mu).abs() < 1e-14);
        } else {
            assert!(vertex_radius > mu);
        }
        for i in 0..facets {
            let th = (2 * i + 1) as f64 * half;
            let vtx = Vector3::new(vertex_radius * th.cos(), vertex_radius * th.sin(), 1.0);
            let rows = a * vtx;
            assert!(rows.iter().all(|&x| x >= -1e-12), "vertex inside");
            assert!(
                rows.rows(0, facets).min().abs() < 1e-12,
                "vertex on the boundary"
            );
        }
        for k in 0..64 {
            let th = k as f64 * 0.1;
            let (c, s) = (th.cos(), th.sin());
            assert!(inside(&Vector3::new(
                mu_eff * 0.999 * c,
                mu_eff * 0.999 * s,
                1.0
            )));
            assert!(!inside(&Vector3::new(
                vertex_radius * 1.001 * c,
                vertex_radius * 1.001 * s,
                1.0
            )));
            // Scaling by f_n: a cone.
            assert!(inside(&Vector3::new(
                mu_eff * 0.999 * c * 50.0,
                mu_eff * 0.999 * s * 50.0,
                50.0
            )));
        }
        assert!(!inside(&Vector3::new(0.0, 0.0, -1.0)), "unilateral row");
        assert!(inside(&Vector3::new(0.0, 0.0, 1.0)));
    }
    // CoP rows of a 6D contact: a vertical force at p = (px, py) carries the moment n = p × f.
    let cone = ResidualContactFrictionCone::with_cop(0, mu, 4, true, 0.1, 0.05);
    let a = cone.matrix();
    for (px, py, ok) in [
        (0.0, 0.0, true),
        (0.09, 0.04, true),
        (-0.09, -0.04, true),
        (0.11, 0.0, false),
        (0.0, -0.06, false),
    ] {
        let f = Vector3::new(0.0, 0.0, 100.0);
        let n = Vector3::new(px, py, 0.0).cross(&f);
        let w = DVector::from_column_slice(&[f.x, f.y, f.z, n.x, n.y, n.z]);
        let inside = (a * w).iter().all(|&x| x >= -1e-12);
        assert_eq!(inside, ok, "CoP ({px}, {py})");
    }
    // The same box as a polygon gives the same rows; a foot-shaped trapezoid (narrow heel at x = −0.1) keeps
    // the CoP inside its outline, not inside its bounding box.
    let square = ResidualContactFrictionCone::with_cop_polygon(
        0,
        mu,
        4,
        true,
        &[[-0.1, -0.05], [0.1, -0.05], [0.1, 0.05], [-0.1, 0.05]],
    );
    let b = square.matrix();
    for r in 0..a.nrows() {
        assert!(
            (0..b.nrows()).any(|k| (a.row(r) - b.row(k)).amax() < 1e-15),
            "box row {r} missing from the polygon's rows"
        );
    }
    let foot = ResidualContactFrictionCone::with_cop_polygon(
        0,
        mu,
        4,
        true,
        &[[-0.1, -0.02], [0.1, -0.04], [0.1, 0.04], [-0.1, 0.02]],
    );
    let a = foot.matrix();
    for (px, py, ok) in [
        (0.0, 0.0, true),
        (0.09, 0.038, true),
        (-0.09, 0.019, true),
        (-0.09, 0.025, false),
        (-0.09, -0.025, false),
        (0.0, -0.031, false),
        (0.0, 0.029, true),
        (-0.11, 0.0, false),
    ] {
        let f = Vector3::new(0.0, 0.0, 100.0);
        let n = Vector3::new(px, py, 0.0).cross(&f);
        let w = DVector::from_column_slice(&[f.x, f.y, f.z, n.x, n.y, n.z]);
        let inside = (a * w).iter().all(|&x| x >= -1e-12);
        assert_eq!(inside, ok, "foot CoP ({px}, {py})");
    }
}

#[test]
fn activations_match_finite_differences() {
    let nd = NumDiff::default();
    let mut r = rng(56);
    let n = 7;
    for _ in 0..5 {
        let res = DVector::from_fn(n, |_, _| r.gen_range(-2.0..2.0));
        let w = DVector::from_fn(n, |_, _| r.gen_range(0.1..3.0));
        let lb = DVector::from_fn(n, |i, _| if i == 3 { f64::NEG_INFINITY } else { -0.5 });
        let ub = DVector::from_fn(n, |i, _| if i == 5 { f64::INFINITY } else { 0.7 });
        for act in [
            Activation::Quadratic,
            Activation::WeightedQuadratic(w.clone()),
            Activation::QuadraticBarrier {
                lb: lb.clone(),
                ub: ub.clone(),
            },
            Activation::lower_barrier(DVector::zeros(n)),
            Activation::SmoothBarrier {
                lb: lb.clone(),
                ub: ub.clone(),
                delta: 0.3,
            },
            Activation::smooth_lower_barrier(DVector::zeros(n), 0.05),
        ] {
            let (mut a_r, mut a_rr) = (DVector::zeros(n), DVector::zeros(n));
            act.derivatives(&res, &mut a_r, &mut a_rr);
            let g = nd.jacobian(&res, |rr| DVector::from_element(1, act.value(rr)));
            check(
                &format!("{act:?} gradient"),
                &DMatrix::from_row_slice(1, n, a_r.as_slice()),
                &g,
                1e-8,
            );
            let h = nd.jacobian(&res, |rr| {
                let (mut g, mut hh) = (DVector::zeros(n), DVector::zeros(n));
                act.derivatives(rr, &mut g, &mut hh);
                g
            });
            check(
                &format!("{act:?} Hessian"),
                &DMatrix::from_diagonal(&a_rr),
                &h,
                1e-8,
            );
        }
        // The values, written out.
        let q = Activation::Quadratic.value(&res);
        assert!((q - 0.5 * res.norm_squared()).abs() < 1e-14);
        let wq = Activation::WeightedQuadratic(w.clone()).value(&res);
        assert!((wq - 0.5 * res.component_mul(&res).dot(&w)).abs() < 1e-12);
    }
    // Barriers: zero (value, gradient, Hessian) inside the bounds, quadratic outside.
    let lb = DVector::from_column_slice(&[-1.0, 0.0, f64::NEG_INFINITY]);
    let ub = DVector::from_column_slice(&[1.0, f64::INFINITY, 2.0]);
    let act = Activation::QuadraticBarrier { lb, ub };
    let (mut a_r, mut a_rr) = (DVector::zeros(3), DVector::zeros(3));
    for inside in [[0.0, 0.0, 0.0], [-0.99, 1e6, -1e6], [0.99, 3.0, 1.99]] {
        let r = DVector::from_column_slice(&inside);
        assert_eq!(act.value(&r), 0.0);
        act.derivatives(&r, &mut a_r, &mut a_rr);
        assert_eq!(a_r.amax(), 0.0);
        assert_eq!(a_rr.amax(), 0.0);
    }
    let r = DVector::from_column_slice(&[1.5, -0.25, 2.5]);
    assert!((act.value(&r) - 0.5 * (0.25 + 0.0625 + 0.25)).abs() < 1e-14);
    act.derivatives(&r, &mut a_r, &mut a_rr);
    assert_eq!(a_r.as_slice(), &[0.5, -0.25, 0.5]);
    assert_eq!(a_rr.as_slice(), &[1.0, 1.0, 1.0]);
    let lower = Activation::lower_barrier(DVector::zeros(2));
    assert_eq!(lower.value(&DVector::from_column_slice(&[3.0, 1e9])), 0.0);
    assert!((lower.value(&DVector::from_column_slice(&[-2.0, 1.0])) - 2.0).abs() < 1e-14);
    // The smooth barrier: the quadratic one far from the bounds (in units of δ), ½(δ ln 2)² on a bound,
    // no overflow far away, and a Hessian that never jumps.
    let delta = 0.01;
    let smooth = Activation::SmoothBarrier {
        lb: DVector::from_column_slice(&[-1.0]),
        ub: DVector::from_column_slice(&[1.0]),
        delta,
    };
    let one = |x: f64| DVector::from_column_slice(&[x]);
    let hard = Activation::QuadraticBarrier {
        lb: one(-1.0),
        ub: one(1.0),
    };
    for x in [-3.0, -1.5, 0.0, 0.5, 1.5, 4.0, 1e100, -1e100] {
        let (s, h) = (smooth.value(&one(x)), hard.value(&one(x)));
        assert!(s.is_finite(), "value at {x}");
        if x.abs() < 1e50 {
            assert!(
                (s - h).abs() < 1e-12 * (1.0 + h),
                "{x}: smooth {s} vs quadratic {h}"
            );
        }
    }
    let on_bound = 0.5 * (delta * 2f64.ln()).powi(2);
    assert!((smooth.value(&one(1.0)) - on_bound).abs() < 1e-15);
    let (mut g, mut h) = (DVector::zeros(1), DVector::zeros(1));
    let mut last = 0.0;
    for i in 0..=400 {
        let x = 1.0 + (i as f64 - 200.0) * 0.05 * delta;
        smooth.derivatives(&one(x), &mut g, &mut h);
        assert!(h[0] >= 0.0 && h[0] <= 1.5, "Hessian {} at {x}", h[0]);
        if i > 0 {
            assert!(
                (h[0] - last).abs() < 0.06,
                "Hessian jumps at {x}: {last} → {}",
                h[0]
            );
        }
        last = h[0];
    }
}

/// A cost sum over every residual kind, on the node's contacts.
fn full_cost(model: &Arc<Model>, x: &DVector<f64>, contacts: &[RigidContact]) -> CostSum {
    let (q, v) = split(model, x);
    let mut d = Data::new(model);
    forward_kinematics_vel(model, &mut d, &q, &v);
    update_frame_placements(model, &mut d);
    let foot = model.frame_id("sole_r").unwrap();
    let mut sum = CostSum::new();
    sum.add(
        "state",
        Box::new(ResidualState {
            state: State::multibody(model.clone()),
            reference: State::multibody(model.clone()).zero(),
        }),
        Activation::WeightedQuadratic(DVector::from_fn(2 * model.nv, |i, _| 1.0 + i as f64 * 0.1)),
        0.3,
    )
    .add(
        "control",
        Box::new(ResidualControl {
            reference: DVector::from_element(model.nu(), 1.0),
        }),
        Activation::Quadratic,
        1e-3,
    )
    .add(
        "com",
        Box::new(ResidualComPosition::new(
            model.clone(),
            center_of_mass(model, &mut Data::new(model), &q) + Vector3::new(0.1, 0.0, -0.05),
        )),
        Activation::Quadratic,
        10.0,
    )
    .add(
        "placement",
        Box::new(ResidualFramePlacement::new(
            model.clone(),
            foot,
            d.o_mf[foot].compose(&exp6(&Motion::new(
                Vector3::new(0.1, 0.05, 0.0),
                Vector3::new(0.2, 0.0, -0.1),
            ))),
        )),
        Activation::WeightedQuadratic(DVector::from_column_slice(&[1.0, 2.0, 3.0, 0.1, 0.2, 0.3])),
        5.0,
    )
    .add(
        "velocity",
        Box::new(ResidualFrameVelocity::new(
            model.clone(),
            foot,
            Motion::zero(),
            ReferenceFrame::LocalWorldAligned,
            MotionPart::Full,
        )),
        Activation::QuadraticBarrier {
            lb: DVector::from_element(6, -0.2),
            ub: DVector::from_element(6, 0.2),
        },
        2.0,
    );
    for (k, c) in contacts.iter().enumerate() {
        sum.add(
            format!("force_{k}"),
            Box::new(ResidualContactForce::zero(k, c.kind)),
            Activation::Quadratic,
            1e-4,
        )
        .add(
            format!("cone_{k}"),
            // A small μ so that some facets are violated and the barrier is active.
            Box::new(ResidualContactFrictionCone::new(k, 0.05, 4, true)),
            Activation::lower_barrier(DVector::zeros(5)),
            1e-2,
        );
    }
    sum
}

/// The cost sum evaluated at `(x, u)` through the node's dynamics.
fn eval_cost(
    node: &mut Node,
    sum: &CostSum,
    d: &mut CostSumData,
    x: &DVector<f64>,
    u: Option<&DVector<f64>>,
    diff: bool,
) -> f64 {
    let zero = DVector::zeros(node.model.nu());
    node.run(Mode::Contact, x, u.unwrap_or(&zero), diff);
    let s = node.shared();
    let c = sum.calc(d, x, u, &s);
    if diff {
        sum.calc_diff(d, x, u, &s);
    }
    c
}

#[test]
fn cost_sum_is_the_weighted_gauss_newton_sum() {
    let model = subject();
    let (nv, nu) = (model.nv, model.nu());
    let mut r = rng(57);
    let nd = NumDiff::default();
    for spec in contact_specs() {
        let x = random_x(&model, &mut r);
        let (q, v) = split(&model, &x);
        let contacts = contacts_at(&model, &q, &spec, &mut r);
        let u = DVector::from_fn(nu, |_, _| r.gen_range(-20.0..20.0));
        let mut node = Node::new(model.clone(), contacts.clone());
        let mut sum = full_cost(&model, &x, &contacts);
        let mut d = sum.create_data(2 * nv, nu);
        let total = eval_cost(&mut node, &sum, &mut d, &x, Some(&u), true);

        // Independently: Σ w a(r), Σ w Rxᵀ a_r, Σ w Rxᵀ diag(a_rr) Rx, ...
        let (mut c, mut lx, mut lu) = (0.0, DVector::zeros(2 * nv), DVector::zeros(nu));
        let (mut lxx, mut lxu, mut luu) = (
            DMatrix::zeros(2 * nv, 2 * nv),
            DMatrix::zeros(2 * nv, nu),
            DMatrix::zeros(nu, nu),
        );
        let mut barrier_active = false;
        for item in &sum.items {
            let res = &item.residual;
            let mut ws = res.create_workspace(2 * nv, nu);
            let nr = res.nr();
            let mut rv = DVector::zeros(nr);
            let (mut rx, mut ru) = (DMatrix::zeros(nr, 2 * nv), DMatrix::zeros(nr, nu));
            res.calc(&mut rv, ws.as_mut(), &x, Some(&u), &node.shared());
            res.calc_diff(&mut rx, &mut ru, ws.as_mut(), &x, Some(&u), &node.shared());
            let (mut a_r, mut a_rr) = (DVector::zeros(nr), DVector::zeros(nr));
            item.activation.derivatives(&rv, &mut a_r, &mut a_rr);
            if item.name.starts_with("cone") && a_rr.amax() > 0.0 {
                barrier_active = true;
            }
            let w = item.weight;
            c += w * item.activation.value(&rv);
            lx += w * rx.transpose() * &a_r;
            lu += w * ru.transpose() * &a_r;
            let arx = DMatrix::from_diagonal(&a_rr) * &rx;
            let aru = DMatrix::from_diagonal(&a_rr) * &ru;
            lxx += w * rx.transpose() * &arx;
            lxu += w * rx.transpose() * &aru;
            luu += w * ru.transpose() * &aru;
        }
        assert!(barrier_active, "the test should exercise an active barrier");
        assert!((total - c).abs() <= 1e-12 * c.abs().max(1.0));
        assert!((d.cost - c).abs() <= 1e-12 * c.abs().max(1.0));
        let m = |v: &DVector<f64>| DMatrix::from_column_slice(v.len(), 1, v.as_slice());
        check("Lx", &m(&d.lx), &m(&lx), 1e-12);
        check("Lu", &m(&d.lu), &m(&lu), 1e-12);
        check("Lxx", &d.lxx, &lxx, 1e-12);
        check("Lxu", &d.lxu, &lxu, 1e-12);
        check("Luu", &d.luu, &luu, 1e-12);
        assert!((&d.lxx - d.lxx.transpose()).amax() <= 1e-12 * d.lxx.amax());

        // Lx, Lu against differences of the total cost.
        let mut d2 = sum.create_data(2 * nv, nu);
        let gq = nd.jacobian_q(&model, &q, |qq| {
            DVector::from_element(
                1,
                eval_cost(&mut node, &sum, &mut d2, &join(qq, &v), Some(&u), false),
            )
        });
        let gv = nd.jacobian(&v, |vv| {
            DVector::from_element(
                1,
                eval_cost(&mut node, &sum, &mut d2, &join(&q, vv), Some(&u), false),
            )
        });
        let gu = nd.jacobian(&u, |uu| {
            DVector::from_element(1, eval_cost(&mut node, &sum, &mut d2, &x, Some(uu), false))
        });
        check("Lx vs FD", &m(&d.lx).transpose(), &hstack(&gq, &gv), TOL);
        check("Lu vs FD", &m(&d.lu).transpose(), &gu, TOL);

        // Items switched off contribute nothing.
        let placement_cost = d.items[3].cost;
        assert!(placement_cost > 0.0);
        assert!(sum.set_active("placement", false));
        assert!(!sum.set_active("no such item", false));
        let mut d3 = sum.create_data(2 * nv, nu);
        let off = eval_cost(&mut node, &sum, &mut d3, &x, Some(&u), true);
        assert!((off - (total - placement_cost)).abs() <= 1e-10 * total.abs());
        assert_eq!(d3.items[3].cost, 0.0);
        let item = &sum.items[3];
        let id = &d.items[3];
        let lx_p = item.weight * id.rx.transpose() * &id.a_r;
        let lxx_p = item.weight * id.rx.transpose() * DMatrix::from_diagonal(&id.a_rr) * &id.rx;
        check(
            "Lx without placement",
            &m(&d3.lx),
            &m(&(&d.lx - lx_p)),
            1e-12,
        );
        check("Lxx without placement", &d3.lxx, &(&d.lxx - lxx_p), 1e-12);
        sum.set_active("placement", true);

        // Terminal evaluation: the items that depend on u are skipped.
        let mut dt = sum.create_data(2 * nv, nu);
        let term = eval_cost(&mut node, &sum, &mut dt, &x, None, true);
        let expect: f64 = sum
            .items
            .iter()
            .zip(&dt.items)
            .filter(|(i, _)| !i.residual.depends_on_u())
            .map(|(_, id)| id.cost)
            .sum();
        assert!((term - expect).abs() <= 1e-12 * term.abs().max(1.0));
        for (i, id) in sum.items.iter().zip(&dt.items) {
            if i.residual.depends_on_u() {
                assert_eq!(id.cost, 0.0, "{} counted at a terminal node", i.name);
            }
        }
        assert_eq!(dt.lu.amax(), 0.0);
        assert_eq!(dt.luu.amax(), 0.0);
        assert_eq!(dt.lxu.amax(), 0.0);
    }
}

// ---------------------------------------------------------------------------------------------------------------
// The finite-difference action model.

/// A nonlinear model on R⁴ × R² with known first and full second derivatives:
/// `f = A x + B u + 0.1 (sin x₀, x₁ u₀, 0, 0)`,
/// `l = ½(x − x_r)ᵀQ(x − x_r) + ½uᵀRu + x₀u₁ + cos x₂` (terminal: without the u terms).
struct Toy {
    state: State,
    a: DMatrix<f64>,
    b: DMatrix<f64>,
    q: DMatrix<f64>,
    r: DMatrix<f64>,
    xr: DVector<f64>,
}

impl Toy {
    fn new(rg: &mut ChaCha8Rng) -> Toy {
        let mut rnd = |n, m| DMatrix::from_fn(n, m, |_, _| rg.gen_range(-1.0..1.0));
        let lq = rnd(4, 4);
        let lr = rnd(2, 2);
        Toy {
            state: State::Euclidean { nx: 4 },
            a: rnd(4, 4),
            b: rnd(4, 2),
            q: &lq * lq.transpose() + DMatrix::identity(4, 4),
            r: &lr * lr.transpose() + DMatrix::identity(2, 2),
            xr: DVector::from_column_slice(&[0.1, -0.2, 0.3, 0.4]),
        }
    }
}

impl ActionModel for Toy {
    fn state(&self) -> &State {
        &self.state
    }
    fn nu(&self) -> usize {
        2
    }
    fn create_data(&self) -> ActionData {
        ActionData::new(4, 4, 2, Box::new(()))
    }
    fn calc(&self, d: &mut ActionData, x: &DVector<f64>, u: Option<&DVector<f64>>) {
        let e = x - &self.xr;
        d.cost = 0.5 * e.dot(&(&self.q * &e)) + x[2].cos();
        match u {
            Some(u) => {
                d.xnext = &self.a * x + &self.b * u;
                d.xnext[0] += 0.1 * x[0].sin();
                d.xnext[1] += 0.1 * x[1] * u[0];
                d.cost += 0.5 * u.dot(&(&self.r * u)) + x[0] * u[1];
            }
            None => d.xnext.copy_from(x),
        }
    }
    fn calc_diff(&self, d: &mut ActionData, x: &DVector<f64>, u: Option<&DVector<f64>>) {
        let e = x - &self.xr;
        d.lx = &self.q * e;
        d.lx[2] -= x[2].sin();
        d.lxx.copy_from(&self.q);
        d.lxx[(2, 2)] -= x[2].cos();
        match u {
            Some(u) => {
                d.fx.copy_from(&self.a);
                d.fx[(0, 0)] += 0.1 * x[0].cos();
                d.fx[(1, 1)] += 0.1 * u[0];
                d.fu.copy_from(&self.b);
                d.fu[(1, 0)] += 0.1 * x[1];
                d.lx[0] += u[1];
                d.lu = &self.r * u;
                d.lu[1] += x[0];
                d.luu.copy_from(&self.r);
                d.lxu.fill(0.0);
                d.lxu[(0, 1)] = 1.0;
            }
            None => {
                d.fx.fill_with_identity();
                d.fu.fill(0.0);
                d.lu.fill(0.0);
                d.lxu.fill(0.0);
                d.luu.fill(0.0);
            }
        }
    }
}

/// A double integrator on a multibody state, `q⁺ = q ⊕ dt·v`, `v⁺ = v + dt·u` (u: all nv accelerations), with a
/// cost sum of multibody residuals read from the node's kinematics.
struct Integrator {
    model: Arc<Model>,
    state: State,
    dt: f64,
    costs: CostSum,
}

struct IntegratorWs {
    data: Data,
    costs: CostSumData,
    jq: DMatrix<f64>,
    jv: DMatrix<f64>,
}

impl Integrator {
    fn shared<'a>(model: &'a Model, data: &'a Data) -> Shared<'a> {
        Shared {
            model: Some(model),
            data: Some(data),
            contacts: &[],
            contact_data: None,
            actuation_offset: 0,
        }
    }
}

impl ActionModel for Integrator {
    fn state(&self) -> &State {
        &self.state
    }
    fn nu(&self) -> usize {
        self.model.nv
    }
    fn create_data(&self) -> ActionData {
        let (nx, nv) = (self.state.nx(), self.model.nv);
        ActionData::new(
            nx,
            2 * nv,
            nv,
            Box::new(IntegratorWs {
                data: Data::new(&self.model),
                costs: self.costs.create_data(2 * nv, nv),
                jq: DMatrix::zeros(nv, nv),
                jv: DMatrix::zeros(nv, nv),
            }),
        )
    }
    fn calc(&self, d: &mut ActionData, x: &DVector<f64>, u: Option<&DVector<f64>>) {
        let m = &*self.model;
        let (q, v) = split(m, x);
        let ws = d.ws::<IntegratorWs>();
        forward_kinematics_vel(m, &mut ws.data, &q, &v);
        update_frame_placements(m, &mut ws.data);
        let cost = self
            .costs
            .calc(&mut ws.costs, x, u, &Self::shared(m, &ws.data));
        d.cost = cost;
        match u {
            Some(u) => {
                let qn = configuration::integrate(m, &q, &(&v * self.dt));
                d.xnext = join(&qn, &(&v + u * self.dt));
            }
            None => d.xnext.copy_from(x),
        }
    }
    fn calc_diff(&self, d: &mut ActionData, x: &DVector<f64>, u: Option<&DVector<f64>>) {
        let m = &*self.model;
        let nv = m.nv;
        let (q, v) = split(m, x);
        let ActionData {
            workspace,
            fx,
            fu,
            lx,
            lu,
            lxx,
            lxu,
            luu,
            ..
        } = d;
        let ws = workspace.downcast_mut::<IntegratorWs>().unwrap();
        forward_kinematics_derivatives(m, &mut ws.data, &q, &v, &DVector::zeros(nv));
        self.costs
            .calc_diff(&mut ws.costs, x, u, &Self::shared(m, &ws.data));
        lx.copy_from(&ws.costs.lx);
        lxx.copy_from(&ws.costs.lxx);
        fx.fill(0.0);
        fu.fill(0.0);
        match u {
            Some(_) => {
                let dv = &v * self.dt;
                configuration::jintegrate(m, &q, &dv, Argument::First, &mut ws.jq);
                configuration::jintegrate(m, &q, &dv, Argument::Second, &mut ws.jv);
                fx.view_mut((0, 0), (nv, nv)).copy_from(&ws.jq);
                fx.view_mut((0, nv), (nv, nv))
                    .copy_from(&(&ws.jv * self.dt));
                fx.view_mut((nv, nv), (nv, nv)).fill_with_identity();
                fu.view_mut((nv, 0), (nv, nv))
                    .copy_from(&(DMatrix::identity(nv, nv) * self.dt));
                lu.copy_from(&ws.costs.lu);
                lxu.copy_from(&ws.costs.lxu);
                luu.copy_from(&ws.costs.luu);
            }
            None => {
                fx.fill_with_identity();
                lu.fill(0.0);
                lxu.fill(0.0);
                luu.fill(0.0);
            }
        }
    }
}

/// Compares an analytic action model's data with the finite-difference one. At a terminal evaluation only the
/// cost terms are compared: the analytic models need not fill `Fx`, `Fu` there (Crocoddyl's convention, and the
/// integrated model's), while the differences return `Fx = I`, `Fu = 0`.
fn compare_action(
    name: &str,
    a: &ActionData,
    n: &ActionData,
    terminal: bool,
    hessians: bool,
    tol: f64,
) -> f64 {
    let m = |v: &DVector<f64>| DMatrix::from_column_slice(v.len(), 1, v.as_slice());
    let mut worst = 0.0f64;
    let mut c = |what: &str, x: &DMatrix<f64>, y: &DMatrix<f64>| {
        worst = worst.max(check(&format!("{name} {what}"), x, y, tol));
    };
    c("Lx", &m(&a.lx), &m(&n.lx));
    if hessians {
        c("Lxx", &a.lxx, &n.lxx);
    }
    if !terminal {
        c("Fx", &a.fx, &n.fx);
        c("Fu", &a.fu, &n.fu);
        c("Lu", &m(&a.lu), &m(&n.lu));
        if hessians {
            c("Lxu", &a.lxu, &n.lxu);
            c("Luu", &a.luu, &n.luu);
        }
    } else {
        let ndx = n.fx.nrows();
        let e = (&n.fx - DMatrix::identity(ndx, ndx)).amax();
        assert!(
            e < 1e-8,
            "{name}: terminal Fx by differences is I ({e:.1e})"
        );
        assert_eq!(n.lu.amax(), 0.0);
    }
    assert!((a.cost - n.cost).abs() <= 1e-14 * a.cost.abs().max(1.0));
    assert!((&a.xnext - &n.xnext).amax() == 0.0);
    worst
}

#[test]
fn numdiff_action_model_matches_known_derivatives() {
    let mut r = rng(58);
    let toy: Arc<dyn ActionModel> = Arc::new(Toy::new(&mut r));
    let nd = ActionModelNumDiff::new(toy.clone());
    let (mut da, mut dn) = (toy.create_data(), nd.create_data());
    let mut worst = 0.0f64;
    for _ in 0..5 {
        let x = DVector::from_fn(4, |_, _| r.gen_range(-2.0..2.0));
        let u = DVector::from_fn(2, |_, _| r.gen_range(-3.0..3.0));
        for uu in [Some(&u), None] {
            toy.calc(&mut da, &x, uu);
            toy.calc_diff(&mut da, &x, uu);
            nd.calc(&mut dn, &x, uu);
            assert_eq!(dn.cost, da.cost);
            nd.calc_diff(&mut dn, &x, uu);
            worst = worst.max(compare_action("toy", &da, &dn, uu.is_none(), true, TOL));
        }
    }
    eprintln!("ActionModelNumDiff vs the toy model (incl. full Hessians): {worst:.2e}");
}

#[test]
fn numdiff_action_model_on_a_multibody_state() {
    let model = Arc::new(random_model(10, 59));
    let mut r = rng(60);
    let nv = model.nv;
    let tip = model.frame_id("tip_7").unwrap();
    let vel_frame = model.frame_id("tip_10").unwrap();
    let state = State::multibody(model.clone());
    let mut worst = (0.0f64, 0.0f64);
    for _ in 0..3 {
        // References at x0: every residual vanishes there, so the Gauss–Newton Hessian is the true one.
        let x0 = random_x(&model, &mut r);
        let (q0, v0) = split(&model, &x0);
        let mut d = Data::new(&model);
        forward_kinematics_vel(&model, &mut d, &q0, &v0);
        update_frame_placements(&model, &mut d);
        let mut costs = CostSum::new();
        costs
            .add(
                "state",
                Box::new(ResidualState {
                    state: state.clone(),
                    reference: x0.clone(),
                }),
                Activation::Quadratic,
                0.5,
            )
            .add(
                "control",
                Box::new(ResidualControl {
                    reference: DVector::zeros(nv),
                }),
                Activation::Quadratic,
                0.1,
            )
            .add(
                "com",
                Box::new(ResidualComPosition::new(
                    model.clone(),
                    center_of_mass(&model, &mut Data::new(&model), &q0),
                )),
                Activation::Quadratic,
                3.0,
            )
            .add(
                "placement",
                Box::new(ResidualFramePlacement::new(model.clone(), tip, d.o_mf[tip])),
                Activation::WeightedQuadratic(DVector::from_column_slice(&[
                    1.0, 2.0, 3.0, 0.5, 0.6, 0.7,
                ])),
                2.0,
            )
            .add(
                "translation",
                Box::new(ResidualFrameTranslation::new(
                    model.clone(),
                    vel_frame,
                    d.o_mf[vel_frame].translation,
                )),
                Activation::Quadratic,
                1.5,
            )
            .add(
                "velocity",
                Box::new(ResidualFrameVelocity::new(
                    model.clone(),
                    vel_frame,
                    frame_velocity(&model, &d, vel_frame, ReferenceFrame::Local),
                    ReferenceFrame::Local,
                    MotionPart::Full,
                )),
                Activation::Quadratic,
                0.7,
            );
        let integ: Arc<dyn ActionModel> = Arc::new(Integrator {
            model: model.clone(),
            state: state.clone(),
            dt: 0.05,
            costs,
        });
        let nd = ActionModelNumDiff::new(integ.clone());
        let (mut da, mut dn) = (integ.create_data(), nd.create_data());
        let u0 = DVector::zeros(nv);
        // At x0 (u = 0): derivatives and Hessians.
        for uu in [Some(&u0), None] {
            integ.calc(&mut da, &x0, uu);
            integ.calc_diff(&mut da, &x0, uu);
            nd.calc(&mut dn, &x0, uu);
            nd.calc_diff(&mut dn, &x0, uu);
            worst.1 = worst.1.max(compare_action(
                "integrator at x0",
                &da,
                &dn,
                uu.is_none(),
                true,
                TOL,
            ));
        }
        // Away from x0: first derivatives (the Hessians are no longer Gauss–Newton), Hessian symmetry.
        let x1 = random_x(&model, &mut r);
        let u1 = DVector::from_fn(nv, |_, _| r.gen_range(-1.0..1.0));
        for uu in [Some(&u1), None] {
            integ.calc(&mut da, &x1, uu);
            integ.calc_diff(&mut da, &x1, uu);
            nd.calc(&mut dn, &x1, uu);
            nd.calc_diff(&mut dn, &x1, uu);
            worst.0 = worst.0.max(compare_action(
                "integrator",
                &da,
                &dn,
                uu.is_none(),
                false,
                TOL,
            ));
            assert_eq!(dn.lxx, dn.lxx.transpose());
            if uu.is_some() {
                // Only the control residual sees u: Luu = w·I exactly, Lxu = 0.
                check("Luu", &dn.luu, &(DMatrix::identity(nv, nv) * 0.1), 1e-6);
                assert!(dn.lxu.amax() < 1e-6, "Lxu {}", dn.lxu.amax());
            }
        }
    }
    eprintln!(
        "ActionModelNumDiff vs the multibody integrator: first derivatives {:.2e}, Hessians at the reference {:.2e}",
        worst.0, worst.1
    );
}

#[test]
fn residuals_do_not_allocate() {
    let model = subject();
    let mut r = rng(62);
    let frames: Vec<usize> = ["sole_r", "toe_l", "root_joint"]
        .iter()
        .map(|n| model.frame_id(n).unwrap())
        .collect();
    for spec in contact_specs() {
        let x = random_x(&model, &mut r);
        let (q, _) = split(&model, &x);
        let contacts = contacts_at(&model, &q, &spec, &mut r);
        let u = DVector::from_fn(model.nu(), |_, _| r.gen_range(-20.0..20.0));
        let mut node = Node::new(model.clone(), contacts.clone());
        node.run(Mode::Contact, &x, &u, true);
        let mut all = kinematic_residuals(&model, &frames, &x, &mut r);
        for (k, c) in contacts.iter().enumerate() {
            all.push((
                "force".into(),
                Box::new(ResidualContactForce::zero(k, c.kind)),
            ));
            all.push((
                "cone".into(),
                Box::new(ResidualContactFrictionCone::new(k, 0.7, 4, true)),
            ));
            // World-aligned: its workspace holds the frame's Jacobian, sized when it is created.
            all.push((
                "cone world-aligned".into(),
                Box::new(ResidualContactFrictionCone::new(k, 0.7, 4, true).world_aligned()),
            ));
            if c.kind == ContactKind::Placement6D {
                all.push((
                    "cone+cop".into(),
                    Box::new(ResidualContactFrictionCone::with_cop(
                        k, 0.7, 4, true, 0.1, 0.05,
                    )),
                ));
            }
        }
        let s = node.shared();
        for (name, res) in &all {
            let mut ws = res.create_workspace(2 * model.nv, model.nu());
            let nr = res.nr();
            let mut rv = DVector::zeros(nr);
            let mut rx = DMatrix::zeros(nr, 2 * model.nv);
            let mut ru = DMatrix::zeros(nr, model.nu());
            let before = alloc_count::count();
            for _ in 0..2 {
                res.calc(&mut rv, ws.as_mut(), &x, Some(&u), &s);
                res.calc_diff(&mut rx, &mut ru, ws.as_mut(), &x, Some(&u), &s);
            }
            assert_eq!(alloc_count::count(), before, "{name} allocates");
        }
    }
}

#[test]
fn cost_sum_does_not_allocate() {
    let model = subject();
    let mut r = rng(64);
    for spec in contact_specs() {
        let x = random_x(&model, &mut r);
        let (q, _) = split(&model, &x);
        let contacts = contacts_at(&model, &q, &spec, &mut r);
        let u = DVector::from_fn(model.nu(), |_, _| r.gen_range(-20.0..20.0));
        let mut node = Node::new(model.clone(), contacts.clone());
        node.run(Mode::Contact, &x, &u, true);
        let s = node.shared();
        let sum = full_cost(&model, &x, &contacts);
        let mut d = sum.create_data(2 * model.nv, model.nu());
        for uu in [Some(&u), None] {
            let before = alloc_count::count();
            sum.calc(&mut d, &x, uu, &s);
            sum.calc_diff(&mut d, &x, uu, &s);
            let n = alloc_count::count() - before;
            assert_eq!(
                n,
                0,
                "the cost sum allocates ({n} allocations, u: {})",
                uu.is_some()
            );
        }
    }
}

#[test]
fn numdiff_checks_the_integrated_contact_model_with_every_residual() {
    let model = subject();
    let mut r = rng(63);
    let nv = model.nv;
    let mut worst = 0.0f64;
    for spec in contact_specs() {
        // A posture near the neutral one (a standing-like configuration, away from singular stretched limbs).
        let q0 = configuration::neutral(&model);
        let dq = DVector::from_fn(nv, |_, _| r.gen_range(-0.3..0.3));
        let q = configuration::integrate(&model, &q0, &dq);
        let v = DVector::from_fn(nv, |_, _| r.gen_range(-0.5..0.5));
        let x = join(&q, &v);
        let contacts = contacts_at(&model, &q, &spec, &mut r);
        let named = contacts
            .iter()
            .map(|c| NamedContact {
                name: model.frames[c.frame].name.clone(),
                contact: c.clone(),
            })
            .collect();
        let diff = DifferentialContactFwdDynamics::new(
            model.clone(),
            named,
            full_cost(&model, &x, &contacts),
        );
        let integ: Arc<dyn ActionModel> = Arc::new(IntegratedActionModel::euler(diff, 0.01));
        let nd = ActionModelNumDiff::first_order(integ.clone());
        let (mut da, mut dn) = (integ.create_data(), nd.create_data());
        let u = DVector::from_fn(model.nu(), |_, _| r.gen_range(-20.0..20.0));
        for uu in [Some(&u), None] {
            integ.calc(&mut da, &x, uu);
            assert!(da.cost.is_finite());
            integ.calc_diff(&mut da, &x, uu);
            nd.calc(&mut dn, &x, uu);
            nd.calc_diff(&mut dn, &x, uu);
            worst = worst.max(compare_action(
                "integrated contact model",
                &da,
                &dn,
                uu.is_none(),
                false,
                TOL,
            ));
        }
    }
    eprintln!(
        "ActionModelNumDiff vs the integrated contact model (first derivatives): {worst:.2e}"
    );
}

/// The SLIP force and knee-at-impact residuals (docs/slip.md) against finite differences, on every contact set,
/// with both legs compressed, one stretched (no spring force), and both stretched.
#[test]
fn slip_and_knee_impact_residuals_match_finite_differences() {
    use gait_optimizer::ocp::costs::residuals::{ResidualKneeImpact, ResidualSlipForce, SlipLeg};
    let model = subject();
    let mut r = rng(77);
    let joints = gait_optimizer::gait::model_joint_names(&model);
    let j = joints
        .iter()
        .position(|n| *n == "knee_angle_r")
        .expect("knee_angle_r");
    let mut worst: f64 = 0.0;
    for spec in contact_specs() {
        for _ in 0..2 {
            let x = random_x(&model, &mut r);
            let (q, _) = split(&model, &x);
            let contacts = contacts_at(&model, &q, &spec, &mut r);
            let u = DVector::from_fn(model.nu(), |_, _| r.gen_range(-20.0..20.0));
            let mut node = Node::new(model.clone(), contacts.clone());
            node.run(Mode::Contact, &x, &u, false);
            let com = center_of_mass(&model, &mut Data::new(&model), &q);
            // One leg per contact, its anchor a few centimetres off the contact's reference point.
            let legs: Vec<SlipLeg> = contacts
                .iter()
                .enumerate()
                .map(|(k, c)| {
                    let p = c.reference.translation;
                    SlipLeg {
                        contacts: vec![k],
                        anchor: [p.x + 0.03, p.y - 0.02, p.z - 0.01],
                    }
                })
                .collect();
            let lengths: Vec<f64> = legs
                .iter()
                .map(|l| (com - Vector3::from(l.anchor)).norm())
                .collect();
            let (lo, hi) = lengths
                .iter()
                .fold((f64::INFINITY, 0.0f64), |(a, b), l| (a.min(*l), b.max(*l)));
            for (case, l0) in [
                ("both compressed", 1.2 * hi),
                ("one stretched", 0.5 * (lo + hi)),
                ("stretched", 0.8 * lo),
            ] {
                if case == "one stretched" && (hi - lo) < 1e-3 {
                    continue;
                }
                let res = ResidualSlipForce::new(model.clone(), legs.clone(), 2e4, l0);
                let e = check_residual(
                    &format!("slip ({case})"),
                    &mut node,
                    Mode::Contact,
                    &res,
                    &x,
                    &u,
                );
                worst = worst.max(e);
                // The value: total world force minus the springs', in body weights.
                let mut ws = res.create_workspace(2 * model.nv, model.nu());
                let val = node.value(Mode::Contact, &res, ws.as_mut(), &x, &u);
                let f = res.spring_force(&com);
                if case == "stretched" {
                    assert_eq!(f, Vector3::zeros());
                } else {
                    assert!(f.norm() > 1.0, "{case}: the springs push ({f:?})");
                }
                assert!(val.iter().all(|v| v.is_finite()));
            }
            for k in 0..contacts.len() {
                let res =
                    ResidualKneeImpact::new(model.clone(), (7 + j, 6 + j), vec![k], -0.1, -0.25);
                let e = check_residual("knee_impact", &mut node, Mode::Contact, &res, &x, &u);
                worst = worst.max(e);
            }
        }
    }
    eprintln!("worst relative error (slip, knee impact): {worst:.2e}");
}

/// The vertical-force residual of the loading ramp and force cap (docs/kinetics.md) against finite differences,
/// on every contact set, for each contact alone and for all of them (a foot's set); its value is the contacts'
/// world vertical force in body weights.
#[test]
fn vertical_force_residual_matches_finite_differences() {
    use gait_optimizer::ocp::costs::residuals::ResidualVerticalForce;
    let model = subject();
    let mut r = rng(78);
    let mass: f64 = model.inertias.iter().map(|i| i.mass).sum();
    let mut worst: f64 = 0.0;
    for spec in contact_specs() {
        for _ in 0..2 {
            let x = random_x(&model, &mut r);
            let (q, _) = split(&model, &x);
            let contacts = contacts_at(&model, &q, &spec, &mut r);
            let u = DVector::from_fn(model.nu(), |_, _| r.gen_range(-20.0..20.0));
            let mut node = Node::new(model.clone(), contacts.clone());
            node.run(Mode::Contact, &x, &u, false);
            let mut sets: Vec<Vec<usize>> = (0..contacts.len()).map(|k| vec![k]).collect();
            sets.push((0..contacts.len()).collect());
            let mut total = 0.0;
            for set in sets {
                let res = ResidualVerticalForce::new(model.clone(), set.clone());
                let e = check_residual("vertical_force", &mut node, Mode::Contact, &res, &x, &u);
                worst = worst.max(e);
                let mut ws = res.create_workspace(2 * model.nv, model.nu());
                let val = node.value(Mode::Contact, &res, ws.as_mut(), &x, &u);
                assert!(val[0].is_finite());
                assert!(
                    (res.body_weight - mass * gait_optimizer::gait::slip::GRAVITY).abs() < 1e-9
                );
                if set.len() == 1 {
                    total += val[0];
                } else {
                    // The set's force is the sum of its contacts'.
                    assert!(
                        (val[0] - total).abs() < 1e-9 * (1.0 + total.abs()),
                        "{val} vs {total}"
                    );
                }
            }
        }
    }
    eprintln!("worst relative error (vertical force): {worst:.2e}");
}
