//! The hot loops allocate nothing: node evaluation and derivatives (contact dynamics, costs, Euler and RK4
//! integration) and the Riccati sweep, counted by a global allocator after a warm-up call.

mod common;

use gait_optimizer::ocp::standing::standing_problem;
use gait_optimizer::solvers::{Solver, SolverKind};
use nalgebra::{DVector, Vector3};
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};

struct Counting;
static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
}

#[global_allocator]
static ALLOCATOR: Counting = Counting;

/// The counter is global: the tests of this file take turns, so that one's allocations are not counted in
/// another's window.
static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn count(f: impl FnOnce()) -> usize {
    let before = ALLOCATIONS.load(Ordering::Relaxed);
    f();
    ALLOCATIONS.load(Ordering::Relaxed) - before
}

#[test]
fn calc_calc_diff_and_the_riccati_sweep_do_not_allocate() {
    let _turn = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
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

/// The `kinetic` gait problem's node evaluation and derivatives allocate nothing either: the loading ramp's and
/// force cap's vertical-force residuals among the gait costs (docs/kinetics.md).
#[test]
fn the_kinetic_gait_problem_calc_and_calc_diff_do_not_allocate() {
    let _turn = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let config = gait_optimizer::gait::problem::ProblemConfig::builtin("kinetic").unwrap();
    let gp = common::s01_gait_problem(&config);
    let (xs, us) = (gp.guess_xs.clone(), gp.guess_us.clone());
    let mut p = gp.problem;
    // Warm-up (workspaces sized on first use).
    p.calc(&xs, &us);
    p.calc_diff(&xs, &us);
    assert_eq!(
        count(|| {
            p.calc(&xs, &us);
        }),
        0,
        "calc allocates"
    );
    assert_eq!(count(|| p.calc_diff(&xs, &us)), 0, "calc_diff allocates");
}
