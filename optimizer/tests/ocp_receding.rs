//! The receding-horizon building blocks (`ocp::receding`) against finite differences: `QuadraticValue`'s
//! gradient on the whole-body state (and its Hessian on a vector space, where Gauss–Newton is exact), and
//! `Shifted`: the inner model seen one offset along x, same derivatives; and the per-node contact references
//! (`ActionModel::contacts_mut`): moved in the data, the node is the model built with the moved reference,
//! bitwise, and its derivatives match finite differences; and `Tilted`: the inner node without its cost
//! gradient at a reference point, same dynamics and Hessians, its gradient against finite differences.

mod common;

use gait_optimizer::multibody::Model;
use gait_optimizer::ocp::lq::ActionModelLq;
use gait_optimizer::ocp::numdiff::ActionModelNumDiff;
use gait_optimizer::ocp::receding::{QuadraticValue, Shifted};
use gait_optimizer::ocp::{ActionModel, State};
use nalgebra::{DMatrix, DVector};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::sync::Arc;

fn whole_body() -> Arc<Model> {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let (m, _) = gait_optimizer::human::subject_model_files(
        &root.join("models/wholebody.toml"),
        &root.join("models/subjects/s01.toml"),
    )
    .unwrap();
    Arc::new(m)
}

fn spd(n: usize, r: &mut ChaCha8Rng) -> DMatrix<f64> {
    let a = DMatrix::from_fn(n, n, |_, _| r.gen_range(-1.0..1.0));
    &a * a.transpose() + DMatrix::identity(n, n)
}

fn rel(a: &DVector<f64>, b: &DVector<f64>) -> f64 {
    (a - b).amax() / b.amax().max(1.0)
}

#[test]
fn quadratic_value_matches_finite_differences_and_selects_its_node() {
    let mut r = ChaCha8Rng::seed_from_u64(7);
    // A vector space: cost, gradient and Hessian exact.
    let st = State::Euclidean { nx: 5 };
    let nodes: Vec<_> = (0..3)
        .map(|_| {
            (
                DVector::from_fn(5, |_, _| r.gen_range(-1.0..1.0)),
                DVector::from_fn(5, |_, _| r.gen_range(-1.0..1.0)),
                spd(5, &mut r),
            )
        })
        .collect();
    let m: Arc<dyn ActionModel> = Arc::new(QuadraticValue::new(st, 2, nodes.clone()));
    let nd = ActionModelNumDiff::new(m.clone());
    let (mut da, mut dn) = (m.create_data(), nd.create_data());
    let x = DVector::from_fn(5, |_, _| r.gen_range(-1.0..1.0));
    for node in [0, 2] {
        QuadraticValue::select(&mut da, node);
        m.calc(&mut da, &x, None);
        m.calc_diff(&mut da, &x, None);
        let (xr, vx, vxx) = &nodes[node];
        let d = &x - xr;
        let want = vx.dot(&d) + 0.5 * d.dot(&(vxx * &d));
        assert!((da.cost - want).abs() < 1e-12, "node {node}: cost");
        let lx = vx + vxx * &d;
        assert!(rel(&da.lx, &lx) < 1e-12, "node {node}: lx");
        assert!((&da.lxx - vxx).amax() < 1e-12, "node {node}: lxx");
    }
    // Node 0 by finite differences (a fresh data evaluates node 0).
    QuadraticValue::select(&mut da, 0);
    m.calc(&mut da, &x, None);
    m.calc_diff(&mut da, &x, None);
    nd.calc(&mut dn, &x, None);
    nd.calc_diff(&mut dn, &x, None);
    assert!(rel(&da.lx, &dn.lx) < 1e-6, "lx vs finite differences");
    assert!(
        (&da.lxx - &dn.lxx).amax() / dn.lxx.amax() < 1e-5,
        "lxx vs finite differences"
    );

    // The whole-body state: the gradient through the configuration's difference map.
    let model = whole_body();
    let st = State::multibody(model.clone());
    let ndx = st.ndx();
    let xr = st.random(&mut r);
    let mut x = xr.clone();
    let dx = DVector::from_fn(ndx, |_, _| r.gen_range(-0.2..0.2));
    st.integrate(&xr, &dx, &mut x);
    let vx = DVector::from_fn(ndx, |_, _| r.gen_range(-1.0..1.0));
    let m: Arc<dyn ActionModel> = Arc::new(QuadraticValue::new(
        st,
        model.nv - 6,
        vec![(xr, vx, spd(ndx, &mut r))],
    ));
    let nd = ActionModelNumDiff::first_order(m.clone());
    let (mut da, mut dn) = (m.create_data(), nd.create_data());
    m.calc(&mut da, &x, None);
    m.calc_diff(&mut da, &x, None);
    nd.calc(&mut dn, &x, None);
    nd.calc_diff(&mut dn, &x, None);
    let e = rel(&da.lx, &dn.lx);
    eprintln!("QuadraticValue lx on the whole-body state vs finite differences: {e:.2e}");
    assert!(e < 1e-6, "{e:.2e}");
}

#[test]
fn shifted_is_the_inner_model_one_offset_along_x() {
    let mut r = ChaCha8Rng::seed_from_u64(11);
    let inner: Arc<dyn ActionModel> = Arc::new(ActionModelLq::random(4, 2, &mut r));
    let off = 0.7;
    let s: Arc<dyn ActionModel> = Arc::new(Shifted::new(inner.clone(), off));
    let (mut di, mut ds) = (inner.create_data(), s.create_data());
    let x = DVector::from_fn(4, |_, _| r.gen_range(-1.0..1.0));
    let u = DVector::from_fn(2, |_, _| r.gen_range(-1.0..1.0));
    let mut xm = x.clone();
    xm[0] -= off;
    for uu in [Some(&u), None] {
        inner.calc(&mut di, &xm, uu);
        inner.calc_diff(&mut di, &xm, uu);
        s.calc(&mut ds, &x, uu);
        s.calc_diff(&mut ds, &x, uu);
        assert_eq!(ds.cost, di.cost);
        let mut want = di.xnext.clone();
        want[0] += off;
        assert!((&ds.xnext - &want).amax() < 1e-15);
        assert_eq!(ds.lx, di.lx);
        assert_eq!(ds.lxx, di.lxx);
        if uu.is_some() {
            assert_eq!(ds.fx, di.fx);
            assert_eq!(ds.fu, di.fu);
            assert_eq!(ds.lu, di.lu);
        }
    }
    // And against finite differences of the shifted model itself.
    let nd = ActionModelNumDiff::first_order(s.clone());
    let mut dn = nd.create_data();
    nd.calc(&mut dn, &x, Some(&u));
    nd.calc_diff(&mut dn, &x, Some(&u));
    s.calc(&mut ds, &x, Some(&u));
    s.calc_diff(&mut ds, &x, Some(&u));
    assert!((&ds.fx - &dn.fx).amax() < 1e-6);
    assert!((&ds.fu - &dn.fu).amax() < 1e-6);
    assert!(rel(&ds.lx, &dn.lx) < 1e-6);
}

/// A floating tree with a 6D and a 3D contact at `x`'s kinematics, a state/control cost, integrated by
/// `rk4` or Euler; `moved` is added to both contacts' reference translations.
fn contact_node(
    model: &Arc<Model>,
    x: &DVector<f64>,
    moved: nalgebra::Vector3<f64>,
    rk4: bool,
) -> gait_optimizer::ocp::integrated::IntegratedActionModel {
    use gait_optimizer::algorithms::contact::{ContactKind, RigidContact};
    use gait_optimizer::algorithms::{forward_kinematics, update_frame_placements};
    use gait_optimizer::ocp::contact_fwd::{DifferentialContactFwdDynamics, NamedContact};
    use gait_optimizer::ocp::costs::residuals::{ResidualControl, ResidualState};
    use gait_optimizer::ocp::costs::{Activation, CostSum};
    use gait_optimizer::ocp::integrated::IntegratedActionModel;
    let state = State::multibody(model.clone());
    let mut data = gait_optimizer::multibody::Data::new(model);
    let q = x.rows(0, model.nq).into_owned();
    forward_kinematics(model, &mut data, &q);
    update_frame_placements(model, &mut data);
    let contacts = [
        ("tip_11", ContactKind::Placement6D),
        ("tip_12", ContactKind::Point3D),
    ]
    .iter()
    .map(|&(n, kind)| {
        let frame = model.frame_id(n).unwrap();
        let mut reference = data.o_mf[frame];
        reference.translation += moved;
        NamedContact {
            name: n.into(),
            contact: RigidContact {
                kind,
                frame,
                reference,
                gains: [100.0, 20.0],
            },
        }
    })
    .collect();
    let nu = model.nv - 6;
    let mut costs = CostSum::new();
    costs.add(
        "state",
        Box::new(ResidualState {
            state: state.clone(),
            reference: x.clone(),
        }),
        Activation::Quadratic,
        1.0,
    );
    costs.add(
        "control",
        Box::new(ResidualControl {
            reference: DVector::zeros(nu),
        }),
        Activation::Quadratic,
        1e-2,
    );
    let diff = DifferentialContactFwdDynamics::new(model.clone(), contacts, costs);
    if rk4 {
        IntegratedActionModel::rk4(diff, 0.01)
    } else {
        IntegratedActionModel::euler(diff, 0.01)
    }
}

#[test]
fn contact_references_moved_in_the_data_are_the_model_with_moved_references() {
    let model = Arc::new(common::random_model(12, 41));
    let state = State::multibody(model.clone());
    let mut r = common::rng(5);
    let x = state.random(&mut r);
    let nu = model.nv - 6;
    let u = DVector::from_fn(nu, |_, _| r.gen_range(-1.0..1.0));
    let moved = nalgebra::Vector3::new(0.021, -0.013, 0.0);
    for rk4 in [false, true] {
        let plain: Arc<dyn ActionModel> = Arc::new(contact_node(&model, &x, moved * 0.0, rk4));
        let want: Arc<dyn ActionModel> = Arc::new(contact_node(&model, &x, moved, rk4));
        let (mut dp, mut dw) = (plain.create_data(), want.create_data());
        let mut seen = 0;
        plain.contacts_mut(&mut dp, &mut |c| {
            c.reference.translation += moved;
            seen += 1;
        });
        assert_eq!(seen, 2, "both contacts visited");
        for m in [&plain, &want] {
            let d = if Arc::ptr_eq(m, &plain) {
                &mut dp
            } else {
                &mut dw
            };
            m.calc(d, &x, Some(&u));
            m.calc_diff(d, &x, Some(&u));
        }
        assert_eq!(dp.xnext, dw.xnext, "rk4 {rk4}: xnext");
        assert_eq!(dp.cost, dw.cost);
        assert_eq!(dp.fx, dw.fx);
        assert_eq!(dp.fu, dw.fu);
        assert_eq!(dp.lx, dw.lx);
        // The move changes the node (a test that cannot pass by ignoring the data's references).
        let mut d0 = plain.create_data();
        plain.calc(&mut d0, &x, Some(&u));
        assert!(
            (&d0.xnext - &dp.xnext).amax() > 1e-6,
            "rk4 {rk4}: the move has no effect"
        );
        // The moved node's Fx and Lx against central differences, through the same (moved) data.
        let ndx = state.ndx();
        let (fx, lx, xnext) = (dp.fx.clone(), dp.lx.clone(), dp.xnext.clone());
        let h = 1e-6;
        let (mut xp, mut xm) = (x.clone(), x.clone());
        let (mut ep, mut em, mut dx) = (
            DVector::zeros(ndx),
            DVector::zeros(ndx),
            DVector::zeros(ndx),
        );
        let mut worst = 0.0f64;
        for k in 0..ndx {
            dx.fill(0.0);
            dx[k] = h;
            state.integrate(&x, &dx, &mut xp);
            dx[k] = -h;
            state.integrate(&x, &dx, &mut xm);
            plain.calc(&mut dp, &xp, Some(&u));
            let cp = dp.cost;
            state.diff(&xnext, &dp.xnext, &mut ep);
            plain.calc(&mut dp, &xm, Some(&u));
            let cm = dp.cost;
            state.diff(&xnext, &dp.xnext, &mut em);
            let col = (&ep - &em) / (2.0 * h);
            worst = worst.max((&col - fx.column(k)).amax() / fx.amax().max(1.0));
            worst = worst.max(((cp - cm) / (2.0 * h) - lx[k]).abs() / lx.amax().max(1.0));
        }
        assert!(
            worst < 1e-6,
            "rk4 {rk4}: moved contacts vs central differences: {worst:e}"
        );
        // Through `Shifted`, the references are seen in the shifted frame, and a reference set there is
        // the inner one moved back: the shifted node at x + off with its reference moved by `moved`
        // (shifted frame) is the plain node at x with its reference moved by `moved`.
        let off = 0.9;
        let sh: Arc<dyn ActionModel> = Arc::new(Shifted::new(plain.clone(), off));
        let mut ds = sh.create_data();
        let mut refs = Vec::new();
        plain.contacts_mut(&mut d0, &mut |c| refs.push(c.reference.translation));
        let mut i = 0;
        sh.contacts_mut(&mut ds, &mut |c| {
            let mut w = refs[i];
            w.x += off;
            assert_eq!(
                c.reference.translation, w,
                "contact {i} seen in the shifted frame"
            );
            c.reference.translation += moved;
            i += 1;
        });
        let mut xs = x.clone();
        xs[0] += off;
        sh.calc(&mut ds, &xs, Some(&u));
        plain.calc(&mut dp, &x, Some(&u));
        assert_eq!(ds.cost, dp.cost, "rk4 {rk4}: shifted cost");
        assert!(
            (ds.xnext.rows(1, ds.xnext.len() - 1) - dp.xnext.rows(1, dp.xnext.len() - 1)).amax()
                == 0.0
        );
    }
}

/// `Tilted`: the inner node with its cost gradient at a reference point taken away. At the reference its
/// cost gradient is zero and everything else (dynamics, Hessians) is the inner node's, bitwise; elsewhere its
/// cost is the inner cost minus the linear tilt, and its gradient matches central differences; its contacts are
/// the inner node's (a reference moved through the tilted data moves the inner node's).
#[test]
fn tilted_is_the_inner_node_without_its_gradient_at_the_reference() {
    use gait_optimizer::ocp::receding::Tilted;
    let model = Arc::new(common::random_model(12, 43));
    let state = State::multibody(model.clone());
    let mut r = common::rng(9);
    let x = state.random(&mut r);
    let nu = model.nv - 6;
    let u = DVector::from_fn(nu, |_, _| r.gen_range(-1.0..1.0));
    let ndx = state.ndx();
    for rk4 in [false, true] {
        let inner: Arc<dyn ActionModel> = Arc::new(contact_node(
            &model,
            &x,
            nalgebra::Vector3::new(0.01, 0.0, 0.0),
            rk4,
        ));
        // The tilt's reference: off the state cost's reference, so that both gradients are nonzero.
        let mut xr = x.clone();
        let step0 = DVector::from_fn(ndx, |_, _| r.gen_range(-0.05..0.05));
        state.integrate(&x, &step0, &mut xr);
        let mut di = inner.create_data();
        inner.calc(&mut di, &xr, Some(&u));
        inner.calc_diff(&mut di, &xr, Some(&u));
        assert!(
            di.lx.amax() > 1e-5 && di.lu.amax() > 1e-5,
            "a gradient to take away: {:e}, {:e}",
            di.lx.amax(),
            di.lu.amax()
        );
        let t: Arc<dyn ActionModel> = Arc::new(Tilted::new(
            inner.clone(),
            (xr.clone(), u.clone()),
            (di.lx.clone(), di.lu.clone()),
        ));
        let mut dt = t.create_data();
        t.calc(&mut dt, &xr, Some(&u));
        t.calc_diff(&mut dt, &xr, Some(&u));
        assert_eq!(dt.cost, di.cost, "rk4 {rk4}: no tilt at the reference");
        assert!(
            dt.lx.amax() < 1e-12 * di.lx.amax(),
            "rk4 {rk4}: lx {:e}",
            dt.lx.amax()
        );
        assert_eq!(dt.lu.amax(), 0.0, "rk4 {rk4}: lu");
        assert_eq!(dt.xnext, di.xnext);
        assert_eq!(dt.fx, di.fx);
        assert_eq!(dt.fu, di.fu);
        assert_eq!(dt.lxx, di.lxx);
        assert_eq!(dt.lxu, di.lxu);
        assert_eq!(dt.luu, di.luu);
        // Away from the reference: the inner cost minus the tilt, and the gradient against central differences.
        let mut x2 = xr.clone();
        let step = DVector::from_fn(ndx, |_, _| r.gen_range(-0.05..0.05));
        state.integrate(&xr, &step, &mut x2);
        let u2 = &u + DVector::from_fn(nu, |_, _| r.gen_range(-0.1..0.1));
        inner.calc(&mut di, &x2, Some(&u2));
        let mut d = DVector::zeros(ndx);
        state.diff(&xr, &x2, &mut d);
        let want = di.cost - tilt(&xr, &u, &inner, &d, &u2);
        t.calc(&mut dt, &x2, Some(&u2));
        assert!(
            (dt.cost - want).abs() < 1e-12 * want.abs().max(1.0),
            "rk4 {rk4}: tilted cost {} vs {want}",
            dt.cost
        );
        t.calc_diff(&mut dt, &x2, Some(&u2));
        let (lx, lu) = (dt.lx.clone(), dt.lu.clone());
        let scale = lx.amax().max(lu.amax()).max(1.0);
        let h = 1e-6;
        let (mut xp, mut xm, mut dx) = (x2.clone(), x2.clone(), DVector::zeros(ndx));
        let mut worst = 0.0f64;
        for k in 0..ndx {
            dx.fill(0.0);
            dx[k] = h;
            state.integrate(&x2, &dx, &mut xp);
            dx[k] = -h;
            state.integrate(&x2, &dx, &mut xm);
            t.calc(&mut dt, &xp, Some(&u2));
            let cp = dt.cost;
            t.calc(&mut dt, &xm, Some(&u2));
            worst = worst.max(((cp - dt.cost) / (2.0 * h) - lx[k]).abs() / scale);
        }
        for k in 0..nu {
            let (mut up, mut um) = (u2.clone(), u2.clone());
            up[k] += h;
            um[k] -= h;
            t.calc(&mut dt, &x2, Some(&up));
            let cp = dt.cost;
            t.calc(&mut dt, &x2, Some(&um));
            worst = worst.max(((cp - dt.cost) / (2.0 * h) - lu[k]).abs() / scale);
        }
        assert!(
            worst < 1e-6,
            "rk4 {rk4}: tilted gradient vs central differences: {worst:e}"
        );
        // The contacts are the inner node's: a reference moved through the tilted data moves the node.
        let mut seen = 0;
        t.contacts_mut(&mut dt, &mut |c| {
            c.reference.translation.x += 0.02;
            seen += 1;
        });
        assert_eq!(seen, 2);
        t.calc(&mut dt, &x, Some(&u));
        let moved_inner: Arc<dyn ActionModel> = Arc::new(contact_node(
            &model,
            &x,
            nalgebra::Vector3::new(0.03, 0.0, 0.0),
            rk4,
        ));
        let mut dm = moved_inner.create_data();
        moved_inner.calc(&mut dm, &x, Some(&u));
        assert_eq!(
            dt.xnext, dm.xnext,
            "rk4 {rk4}: moved contacts through the tilted data"
        );
    }
}

/// The tilt `g_xᵀ d + g_uᵀ (u2 − u)` of `Tilted` about `(x, u)` with the inner gradient at that point.
fn tilt(
    x: &DVector<f64>,
    u: &DVector<f64>,
    inner: &Arc<dyn ActionModel>,
    d: &DVector<f64>,
    u2: &DVector<f64>,
) -> f64 {
    let mut di = inner.create_data();
    inner.calc(&mut di, x, Some(u));
    inner.calc_diff(&mut di, x, Some(u));
    di.lx.dot(d) + di.lu.dot(&(u2 - u))
}

/// `ActionModel::retimed`: an Euler node re-timed to `c·dt` is, bit for bit, the node built with that time
/// step (one step's state, cost and every derivative, and the Riccati sweep's step); with a drift its step
/// is `x ⊕ (δ + drift)` and its derivatives match finite differences; RK4 nodes and `Tilted` nodes have
/// no re-timed copy.
#[test]
fn a_retimed_node_is_the_node_built_with_that_time_step() {
    use gait_optimizer::ocp::receding::Tilted;
    let model = Arc::new(common::random_model(12, 47));
    let state = State::multibody(model.clone());
    let mut r = common::rng(13);
    let x = state.random(&mut r);
    let nu = model.nv - 6;
    let u = DVector::from_fn(nu, |_, _| r.gen_range(-1.0..1.0));
    let moved = nalgebra::Vector3::new(0.01, 0.0, 0.0);
    let node = Arc::new(contact_node(&model, &x, moved, false));
    for c in [2usize, 3] {
        let dt = 0.01 * c as f64;
        let coarse = node
            .clone()
            .retimed(dt, None)
            .expect("an Euler node re-times");
        let mut hand = contact_node(&model, &x, moved, false);
        hand.dt = dt;
        let (mut dc, mut dh) = (coarse.create_data(), hand.create_data());
        assert_eq!(dc.semi_implicit.dt, dt, "c = {c}: the data's step");
        coarse.calc(&mut dc, &x, Some(&u));
        coarse.calc_diff(&mut dc, &x, Some(&u));
        hand.calc(&mut dh, &x, Some(&u));
        hand.calc_diff(&mut dh, &x, Some(&u));
        assert_eq!(dc.xnext, dh.xnext, "c = {c}: xnext");
        assert_eq!(dc.cost, dh.cost, "c = {c}: cost");
        assert_eq!(dc.fx, dh.fx, "c = {c}: fx");
        assert_eq!(dc.fu, dh.fu, "c = {c}: fu");
        assert_eq!(dc.lx, dh.lx, "c = {c}: lx");
        assert_eq!(dc.lu, dh.lu, "c = {c}: lu");
        assert_eq!(dc.lxx, dh.lxx, "c = {c}: lxx");
        assert_eq!(dc.lxu, dh.lxu, "c = {c}: lxu");
        assert_eq!(dc.luu, dh.luu, "c = {c}: luu");
        assert!(dc.semi_implicit.valid && dh.semi_implicit.valid);
        assert_eq!(dc.semi_implicit.jq_second, dh.semi_implicit.jq_second);
        // And not the node's own step.
        let mut dn = node.create_data();
        node.calc(&mut dn, &x, Some(&u));
        assert_ne!(dn.xnext, dc.xnext, "c = {c}: the step did not change");

        // With a drift: x ⊕ (δ + drift), derivatives against finite differences.
        let drift = DVector::from_fn(state.ndx(), |_, _| r.gen_range(-0.02..0.02));
        let drifted = node
            .clone()
            .retimed(dt, Some(drift.clone()))
            .expect("an Euler node re-times");
        let mut dd = drifted.create_data();
        drifted.calc(&mut dd, &x, Some(&u));
        let mut delta = DVector::zeros(state.ndx());
        state.diff(&x, &dc.xnext, &mut delta);
        let mut want = x.clone();
        state.integrate(&x, &(&delta + &drift), &mut want);
        let e = (&dd.xnext - &want).amax();
        assert!(e < 1e-12, "c = {c}: drifted step {e:e} off x ⊕ (δ + drift)");
        assert_eq!(dd.cost, dc.cost, "c = {c}: the drift moves no cost");
        drifted.calc_diff(&mut dd, &x, Some(&u));
        let nd = ActionModelNumDiff::new(drifted.clone());
        let mut dn = nd.create_data();
        nd.calc(&mut dn, &x, Some(&u));
        nd.calc_diff(&mut dn, &x, Some(&u));
        let fx = (&dd.fx - &dn.fx).amax() / dn.fx.amax().max(1.0);
        let fu = (&dd.fu - &dn.fu).amax() / dn.fu.amax().max(1.0);
        assert!(
            fx < 1e-5 && fu < 1e-5,
            "c = {c}: drifted Fx {fx:e}, Fu {fu:e} vs finite differences"
        );
        assert!(rel(&dd.lx, &dn.lx) < 1e-5, "c = {c}: drifted lx");
    }
    let rk4: Arc<dyn ActionModel> = Arc::new(contact_node(&model, &x, moved, true));
    assert!(
        rk4.retimed(0.02, None).is_none(),
        "RK4 nodes have no re-timed copy"
    );
    let mut di = node.create_data();
    node.calc(&mut di, &x, Some(&u));
    node.calc_diff(&mut di, &x, Some(&u));
    let tilted: Arc<dyn ActionModel> = Arc::new(Tilted::new(
        node.clone(),
        (x.clone(), u.clone()),
        (di.lx.clone(), di.lu.clone()),
    ));
    assert!(
        tilted.retimed(0.02, None).is_none(),
        "a tilted node is re-timed through its inner node"
    );
}
