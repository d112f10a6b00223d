//! The solvers on linear-quadratic problems: one Newton step reaches the closed-form optimum (dense KKT), and
//! Box-FDDP's bounded solution satisfies the optimality conditions of the condensed box-constrained QP.

use gait_optimizer::ocp::lq::ActionModelLq;
use gait_optimizer::ocp::{ActionModel, ShootingProblem};
use gait_optimizer::solvers::boxqp::BoxQp;
use gait_optimizer::solvers::observers::Recorder;
use gait_optimizer::solvers::{Solver, SolverKind, Status};
use nalgebra::{DMatrix, DVector};
use rand::SeedableRng;
use std::sync::Arc;

fn lq_problem(
    t: usize,
    nx: usize,
    nu: usize,
    seed: u64,
    bounds: Option<f64>,
) -> (ShootingProblem, Vec<ActionModelLq>) {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let models: Vec<ActionModelLq> = (0..=t)
        .map(|_| {
            let m = ActionModelLq::random(nx, nu, &mut rng);
            match bounds {
                Some(b) => {
                    m.with_bounds(DVector::from_element(nu, -b), DVector::from_element(nu, b))
                }
                None => m,
            }
        })
        .collect();
    let running: Vec<Arc<dyn ActionModel>> = models[..t]
        .iter()
        .map(|m| Arc::new(m.clone()) as Arc<dyn ActionModel>)
        .collect();
    let terminal: Arc<dyn ActionModel> = Arc::new(models[t].clone());
    let x0 = DVector::from_fn(nx, |i, _| (i as f64 * 0.7).sin());
    (ShootingProblem::new(x0, running, terminal), models)
}

/// Condensed form: x = x_free + Φ U, cost ½UᵀHU + gᵀU + const.
fn condensed(p: &ShootingProblem, m: &[ActionModelLq]) -> (DMatrix<f64>, DVector<f64>) {
    let t = p.horizon();
    let nx = p.x0.len();
    let nu = m[0].b.ncols();
    let nz = t * nu;
    // States as affine functions of U: x_k = a_k + P_k U.
    let mut a = vec![p.x0.clone()];
    let mut pm = vec![DMatrix::zeros(nx, nz)];
    for k in 0..t {
        let ak = &m[k].a * &a[k] + &m[k].c;
        let mut pk = &m[k].a * &pm[k];
        pk.view_mut((0, k * nu), (nx, nu)).copy_from(&m[k].b);
        a.push(ak);
        pm.push(pk);
    }
    let mut h = DMatrix::zeros(nz, nz);
    let mut g = DVector::zeros(nz);
    for k in 0..=t {
        let mk = &m[k];
        // ½xᵀQx + qᵀx
        h += pm[k].transpose() * &mk.q * &pm[k];
        g += pm[k].transpose() * (&mk.q * &a[k] + &mk.qv);
        if k < t {
            let mut e = DMatrix::zeros(nu, nz);
            e.view_mut((0, k * nu), (nu, nu)).fill_with_identity();
            h += e.transpose() * &mk.r * &e;
            g += e.transpose() * &mk.rv;
            // xᵀNu
            let cross = pm[k].transpose() * &mk.n * &e;
            h += &cross + cross.transpose();
            g += e.transpose() * mk.n.transpose() * &a[k];
        }
    }
    (h, g)
}

#[test]
fn ddp_and_fddp_reach_the_riccati_solution_in_one_step() {
    for kind in [SolverKind::Ddp, SolverKind::Fddp, SolverKind::BoxFddp] {
        let (mut p, m) = lq_problem(20, 6, 3, 1, None);
        let (h, g) = condensed(&p, &m);
        let u_star = h.clone().lu().solve(&(-&g)).unwrap();
        let mut s = Solver::new(&p, kind);
        // No regularization: the Newton step of an LQ problem is exact.
        s.settings.reg_init = 0.0;
        s.settings.reg_min = 0.0;
        s.settings.max_iter = 1;
        s.set_candidate(None, None, false);
        let r = s.solve(&mut p, &mut []);
        assert_eq!(r.iterations, 1);
        for k in 0..p.horizon() {
            let d = (&s.us[k] - u_star.rows(k * 3, 3)).amax();
            assert!(
                d < 1e-9 * (1.0 + u_star.amax()),
                "{kind:?} node {k}: |Δu| = {d:e}"
            );
        }
        assert!(s.is_feasible);
        // The next iteration sees a zero gradient and stops.
        let mut s2 = Solver::new(&p, kind);
        let r2 = s2.solve(&mut p, &mut []);
        assert_eq!(r2.status, Status::Converged, "{kind:?}");
        assert!(r2.iterations <= 2, "{kind:?}: {} iterations", r2.iterations);
        assert!(r2.ffeas < 1e-12);
    }
}

#[test]
fn fddp_closes_gaps_from_an_infeasible_guess() {
    let (mut p, m) = lq_problem(15, 4, 2, 2, None);
    let (h, g) = condensed(&p, &m);
    let u_star = h.lu().solve(&(-&g)).unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
    let xs: Vec<DVector<f64>> = (0..=15)
        .map(|_| DVector::from_fn(4, |_, _| rand::Rng::gen_range(&mut rng, -1.0..1.0)))
        .collect();
    let mut s = Solver::new(&p, SolverKind::Fddp);
    s.set_candidate(Some(&xs), None, false);
    let mut rec = Recorder::default();
    let r = s.solve(&mut p, &mut [&mut rec]);
    assert_eq!(r.status, Status::Converged);
    assert!(r.ffeas < 1e-12, "gaps {}", r.ffeas);
    assert!(rec.iterations[0].ffeas > 0.1, "the guess was infeasible");
    for k in 0..15 {
        assert!((&s.us[k] - u_star.rows(k * 2, 2)).amax() < 1e-8);
    }
    let csv = rec.to_csv();
    assert_eq!(csv.lines().count(), rec.iterations.len() + 1);
}

fn assert_box_kkt(
    h: &DMatrix<f64>,
    g: &DVector<f64>,
    u: &DVector<f64>,
    lb: f64,
    ub: f64,
    tol: f64,
) {
    let grad = h * u + g;
    let mut active = 0;
    for i in 0..u.len() {
        if u[i] <= lb + 1e-9 {
            assert!(grad[i] >= -tol, "at lower bound with gradient {}", grad[i]);
            active += 1;
        } else if u[i] >= ub - 1e-9 {
            assert!(grad[i] <= tol, "at upper bound with gradient {}", grad[i]);
            active += 1;
        } else {
            assert!(
                grad[i].abs() <= tol,
                "free coordinate {i} with gradient {}",
                grad[i]
            );
        }
        assert!(u[i] >= lb - 1e-12 && u[i] <= ub + 1e-12);
    }
    assert!(
        active > 0,
        "the bounds should be active somewhere for the test to mean anything"
    );
}

#[test]
fn boxqp_satisfies_its_kkt_conditions() {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(4);
    for _ in 0..20 {
        let n = 8;
        let l = DMatrix::from_fn(n, n, |_, _| rand::Rng::gen_range(&mut rng, -1.0..1.0));
        let h = &l * l.transpose() + DMatrix::identity(n, n) * 0.1;
        let q = DVector::from_fn(n, |_, _| rand::Rng::gen_range(&mut rng, -5.0..5.0));
        let mut qp = BoxQp::new(n);
        assert!(qp.solve(
            &h,
            &q,
            &DVector::from_element(n, -1.0),
            &DVector::from_element(n, 1.0),
            &DVector::zeros(n)
        ));
        assert_box_kkt(&h, &q, &qp.x, -1.0, 1.0, 1e-8);
    }
}

#[test]
fn box_fddp_matches_the_condensed_box_qp() {
    let bound = 0.3;
    let (mut p, m) = lq_problem(12, 4, 2, 3, Some(bound));
    let (h, g) = condensed(&p, &m);
    let mut s = Solver::new(&p, SolverKind::BoxFddp);
    s.settings.max_iter = 200;
    let mut rec = Recorder::default();
    let r = s.solve(&mut p, &mut [&mut rec]);
    for i in rec.iterations.iter().take(8) {
        eprintln!(
            "{}",
            gait_optimizer::solvers::observers::Verbose::<std::io::Stderr>::line(i)
        );
    }
    assert_eq!(r.status, Status::Converged, "{r:?}");
    let u = DVector::from_iterator(24, s.us.iter().flat_map(|u| u.iter().copied()));
    assert_box_kkt(&h, &g, &u, -bound, bound, 1e-6);
    // And it agrees with the condensed problem solved directly.
    let mut qp = BoxQp::new(24);
    qp.max_iter = 500;
    assert!(qp.solve(
        &h,
        &g,
        &DVector::from_element(24, -bound),
        &DVector::from_element(24, bound),
        &DVector::zeros(24)
    ));
    assert!(
        (&u - &qp.x).amax() < 1e-6,
        "Box-FDDP vs condensed QP: {}",
        (&u - &qp.x).amax()
    );
}

#[test]
fn serial_and_parallel_evaluation_are_identical() {
    let (mut p, _) = lq_problem(30, 5, 2, 5, None);
    let mut s = Solver::new(&p, SolverKind::Fddp);
    s.solve(&mut p, &mut []);
    let (xs, us) = (s.xs.clone(), s.us.clone());
    p.parallel = false;
    let c1 = p.calc(&xs, &us);
    p.calc_diff(&xs, &us);
    let serial: Vec<_> = p
        .running_data
        .iter()
        .map(|d| (d.fx.clone(), d.lx.clone(), d.lxx.clone()))
        .collect();
    p.parallel = true;
    let c2 = p.calc(&xs, &us);
    p.calc_diff(&xs, &us);
    assert_eq!(c1.to_bits(), c2.to_bits());
    for (d, s) in p.running_data.iter().zip(&serial) {
        assert_eq!(d.fx, s.0);
        assert_eq!(d.lx, s.1);
        assert_eq!(d.lxx, s.2);
    }
}

/// The periodic gains (`solvers::periodic`): one sweep is the solver's own Riccati recursion (the terminal
/// cost's Hessian at the end); swept to the fixed point on a time-invariant problem they are the stationary
/// (infinite-horizon) gains, the same at every node.
#[test]
fn periodic_gains_are_the_riccati_gains_and_reach_the_stationary_ones() {
    use gait_optimizer::solvers::periodic::periodic_gains;
    let (mut p, _) = lq_problem(20, 6, 3, 1, None);
    let mut s = Solver::new(&p, SolverKind::Ddp);
    s.settings.reg_init = 0.0;
    s.settings.reg_min = 0.0;
    s.settings.max_iter = 1;
    s.set_candidate(None, None, false);
    s.solve(&mut p, &mut []);
    let (xs, us) = (s.xs.clone(), s.us.clone());
    let one = periodic_gains(&mut p, &xs, &us, 1, 0.0).unwrap();
    assert_eq!(one.sweeps, 1);
    for (t, (a, b)) in one.gains.iter().zip(&s.gains).enumerate() {
        let d = (a - b).amax();
        assert!(d < 1e-8 * (1.0 + b.amax()), "node {t}: |ΔK| = {d:e}");
    }
    // Time-invariant: every node the same model.
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    let m = ActionModelLq::random(6, 3, &mut rng);
    let running: Vec<Arc<dyn ActionModel>> = (0..15)
        .map(|_| Arc::new(m.clone()) as Arc<dyn ActionModel>)
        .collect();
    let mut p = ShootingProblem::new(DVector::zeros(6), running, Arc::new(m.clone()));
    let xs = vec![DVector::zeros(6); 16];
    let us = vec![DVector::zeros(3); 15];
    let g = periodic_gains(&mut p, &xs, &us, 200, 1e-12).unwrap();
    assert!(
        g.change < 1e-12,
        "not converged: {} after {}",
        g.change,
        g.sweeps
    );
    let spread = g
        .gains
        .iter()
        .map(|k| (k - &g.gains[0]).amax())
        .fold(0.0, f64::max);
    assert!(spread < 1e-8 * (1.0 + g.gains[0].amax()), "{spread:e}");
    // And they differ from the one-sweep gains, whose last nodes see the terminal cost alone.
    let first = periodic_gains(&mut p, &xs, &us, 1, 0.0).unwrap();
    assert!((&first.gains[14] - &g.gains[14]).amax() > 1e-6);
}
