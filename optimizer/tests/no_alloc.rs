//! The hot loops allocate nothing: node evaluation and derivatives (contact dynamics, costs, Euler and RK4
//! integration) and the Riccati sweep, counted by a global allocator after a warm-up call; and the gait problems'
//! nodes are sized when they are built, so that even their first evaluation allocates nothing.

mod common;

use gait_optimizer::ocp::standing::standing_problem;
use gait_optimizer::solvers::{Solver, SolverKind};
use nalgebra::{DMatrix, DVector, Vector3};
use std::sync::Arc;

/// Counts the heap allocations of the calling thread (the tests run on parallel threads).
#[path = "common/alloc_count.rs"]
mod alloc_count;

#[global_allocator]
static ALLOCATOR: alloc_count::Counting = alloc_count::Counting;

fn count(f: impl FnOnce()) -> usize {
    let before = alloc_count::count();
    f();
    alloc_count::count() - before
}

#[test]
fn calc_calc_diff_and_the_riccati_sweep_do_not_allocate() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let (model, _) = gait_optimizer::human::subject_model_files(
        &root.join("models/wholebody.toml"),
        &root.join("models/subjects/s01.toml"),
    )
    .unwrap();
    let nodes = 6;
    let mut p =
        standing_problem(Arc::new(model), nodes, 0.01, Vector3::new(0.02, 0.0, 0.0)).unwrap();
    let xs: Vec<DVector<f64>> = (0..=nodes).map(|_| p.x0.clone()).collect();
    let us = p.quasi_static(&xs);
    let mut s = Solver::new(&p, SolverKind::Fddp);
    s.set_candidate(Some(&xs), Some(&us), false);
    // Warm-up (lazy one-time initializations, e.g. CPU feature detection).
    p.calc(&xs, &us);
    p.calc_diff(&xs, &us);
    assert!(s.compute_direction(&mut p, false));
    assert_eq!(
        count(|| {
            p.calc(&xs, &us);
        }),
        0,
        "calc allocates"
    );
    assert_eq!(count(|| p.calc_diff(&xs, &us)), 0, "calc_diff allocates");
    assert_eq!(
        count(|| assert!(s.compute_direction(&mut p, false))),
        0,
        "the backward pass allocates"
    );
}

/// Every node of the walking, physical and kinetic gait problems (friction cones in the world frame, CoP
/// outlines; kinetic's loading ramp and force cap on the feet's vertical force) evaluates and differentiates
/// without allocating from its very first call: the data and the residuals' workspaces are sized when the
/// problem is built. Only the dense kernel's one-time CPU-feature check is warmed up first.
#[test]
fn a_gait_problem_allocates_nothing_from_its_first_evaluation() {
    let mut c = DMatrix::zeros(1, 1);
    gait_optimizer::linalg::gemm(
        &mut c,
        1.0,
        &DMatrix::zeros(1, 1),
        &DMatrix::zeros(1, 1),
        0.0,
    );
    for preset in ["walking", "physical", "kinetic"] {
        let config = gait_optimizer::gait::problem::ProblemConfig::builtin(preset).expect("preset");
        let mut gp = common::s01_gait_problem(&config);
        let (xs, us) = (gp.guess_xs.clone(), gp.guess_us.clone());
        let p = &mut gp.problem;
        assert_eq!(
            count(|| {
                p.calc(&xs, &us);
            }),
            0,
            "{preset}: the first calc allocates"
        );
        assert_eq!(
            count(|| p.calc_diff(&xs, &us)),
            0,
            "{preset}: the first calc_diff allocates"
        );
    }
}
