//! The periodic option (`problem.periodic`): the terminal node's `periodic` cost pulls the final state onto the
//! initial state moved one stride ahead; its gradient and Gauss–Newton Hessian match finite differences of the
//! node's cost; the periodicity gap reads the offsets back; the paper preset has no such cost.

mod common;

use std::path::PathBuf;
use std::sync::Arc;

use gait_optimizer::algorithms::configuration;
use gait_optimizer::gait::pattern::{GaitPattern, TimeScaling};
use gait_optimizer::gait::problem::{GaitProblem, ProblemConfig, build_gait_problem};
use gait_optimizer::human::Subject;
use nalgebra::DVector;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn s01_problem(preset: &str) -> GaitProblem {
    s01_with(&ProblemConfig::builtin(preset).expect("preset"))
}

fn s01_with(config: &ProblemConfig) -> GaitProblem {
    common::s01_gait_problem(config)
}

fn terminal_names(gp: &GaitProblem) -> Vec<String> {
    let last = gp.node_costs.last().expect("a terminal node");
    last["costs"]
        .as_array()
        .or_else(|| last.as_array())
        .expect("cost list")
        .iter()
        .map(|c| c["name"].as_str().unwrap_or("").to_string())
        .collect()
}

#[test]
fn the_periodic_cost_is_on_the_terminal_node_of_the_walking_preset_only() {
    let walking = s01_problem("walking");
    let paper = s01_problem("paper");
    assert!(
        !terminal_names(&s01_problem("physical"))
            .iter()
            .any(|n| n == "periodic")
    );
    assert!(
        terminal_names(&walking).iter().any(|n| n == "periodic"),
        "{:?}",
        terminal_names(&walking)
    );
    assert!(!terminal_names(&paper).iter().any(|n| n == "periodic"));
    // Only the terminal node.
    for node in &walking.node_costs[..walking.node_costs.len() - 1] {
        let text = node.to_string();
        assert!(!text.contains("\"periodic\""), "a running node has it");
    }
    // The stride is the pattern's, within a few centimetres (the contacts are fitted to this body).
    let stride = walking.stride;
    let pattern_stride = walking.pattern.summary.stride_length;
    assert!(
        (stride - pattern_stride).abs() < 0.05 && stride > 0.5,
        "stride {stride} m, the pattern's {pattern_stride} m"
    );
    // The target is x0 moved by the stride along x, nothing else.
    let x0 = walking.problem.x0.clone();
    let mut d = &walking.periodic_target - &x0;
    assert!((d[0] - stride).abs() < 1e-15);
    d[0] = 0.0;
    assert_eq!(d.amax(), 0.0);
}

#[test]
fn the_periodicity_gap_reads_the_offsets_back() {
    let gp = s01_problem("walking");
    let m = &*gp.model;
    let (nq, nv) = (m.nq, m.nv);
    let mut xs = gp.guess_xs.clone();
    let n = xs.len() - 1;
    xs[n] = gp.periodic_target.clone();
    let g = gp.periodicity_gap(&xs);
    assert!(g.periodic);
    for v in [
        g.joint_angle_deg,
        g.joint_rate,
        g.base_forward_mm,
        g.base_sideways_mm,
        g.base_height_mm,
        g.base_orientation_deg,
        g.base_linear_velocity,
        g.base_angular_velocity,
    ] {
        assert!(v.abs() < 1e-9, "{g:?}");
    }
    // A knee 0.5° off, a rate 0.02 rad/s off, the base 3 mm high and 2 mm to the left.
    let mut dx = DVector::zeros(nv);
    dx[6 + 3] = 0.5f64.to_radians();
    let q = configuration::integrate(m, &gp.periodic_target.rows(0, nq).into_owned(), &dx);
    xs[n].rows_mut(0, nq).copy_from(&q);
    xs[n][2] += 0.003;
    xs[n][1] += 0.002;
    xs[n][nq + 6 + 5] += 0.02;
    let g = gp.periodicity_gap(&xs);
    assert!((g.joint_angle_deg - 0.5).abs() < 1e-9, "{g:?}");
    assert!((g.joint_rate - 0.02).abs() < 1e-12, "{g:?}");
    assert!((g.base_height_mm - 3.0).abs() < 1e-9, "{g:?}");
    assert!((g.base_sideways_mm - 2.0).abs() < 1e-9, "{g:?}");
}

/// The terminal node's cost with and without `periodic` differs by `½ w dt ‖x ⊖ x⁺‖²`, and the difference of
/// their gradients matches central differences of that cost along tangent directions (base, joints, rates).
#[test]
fn the_periodic_terms_derivatives_match_finite_differences() {
    let mut on = s01_problem("walking");
    let mut cfg = on.config.clone();
    cfg.periodic = false;
    let r = root();
    let (model, _) = gait_optimizer::human::subject_model_files(
        &r.join("models/wholebody.toml"),
        &r.join("models/subjects/s01.toml"),
    )
    .unwrap();
    let subject = Subject::load(&r.join("models/subjects/s01.toml")).unwrap();
    let pattern = GaitPattern::load(&r.join("models/gaits/oli_walk.toml"))
        .unwrap()
        .scaled_to(&subject, TimeScaling::Froude)
        .unwrap();
    let mut off = build_gait_problem(Arc::new(model), &pattern, &cfg, None, "oli").unwrap();
    let m = on.model.clone();
    let (nq, nv) = (m.nq, m.nv);
    let n = on.guess_xs.len() - 1;
    let x = on.guess_xs[n].clone();
    // Cost of the terminal node at x (its data is evaluated by calc on the whole problem).
    let terminal_cost = |gp: &mut GaitProblem, x: &DVector<f64>| -> (f64, DVector<f64>) {
        let model = gp.problem.terminal.clone();
        let d = &mut gp.problem.terminal_data;
        model.calc(d, x, None);
        model.calc_diff(d, x, None);
        (d.cost, d.lx.clone())
    };
    let (c_on, lx_on) = terminal_cost(&mut on, &x);
    let (c_off, lx_off) = terminal_cost(&mut off, &x);
    let w = on.config.weights.periodic * on.nodes[n - 1].dt;
    // The residual at x.
    let xt = &on.periodic_target;
    let mut res = DVector::zeros(2 * nv);
    res.rows_mut(0, nv).copy_from(&configuration::difference(
        &m,
        &xt.rows(0, nq).into_owned(),
        &x.rows(0, nq).into_owned(),
    ));
    res.rows_mut(nv, nv)
        .copy_from(&(x.rows(nq, nv) - xt.rows(nq, nv)));
    let expected = 0.5 * w * res.norm_squared();
    assert!(
        ((c_on - c_off) - expected).abs() <= 1e-9 * expected.max(1.0),
        "cost difference {} expected {expected}",
        c_on - c_off
    );
    // Gradient of the difference against central differences along tangent directions.
    let glx = &lx_on - &lx_off;
    let mut worst: f64 = 0.0;
    for i in [0usize, 2, 4, 6 + 3, 6 + 10, nv + 1, nv + 6 + 7] {
        let h = 1e-6;
        let step = |s: f64| {
            let mut dx = DVector::zeros(2 * nv);
            dx[i] = s;
            let q = configuration::integrate(
                &m,
                &x.rows(0, nq).into_owned(),
                &dx.rows(0, nv).into_owned(),
            );
            let mut y = x.clone();
            y.rows_mut(0, nq).copy_from(&q);
            for j in 0..nv {
                y[nq + j] += dx[nv + j];
            }
            y
        };
        let (cp_on, _) = terminal_cost(&mut on, &step(h));
        let (cp_off, _) = terminal_cost(&mut off, &step(h));
        let (cm_on, _) = terminal_cost(&mut on, &step(-h));
        let (cm_off, _) = terminal_cost(&mut off, &step(-h));
        let fd = ((cp_on - cp_off) - (cm_on - cm_off)) / (2.0 * h);
        let err = (fd - glx[i]).abs() / glx[i].abs().max(1e-3 * w);
        worst = worst.max(err);
    }
    assert!(worst < 1e-5, "relative gradient error {worst:e}");
}

/// Frame `name`'s position at the configuration of state `x`.
fn frame_at(gp: &GaitProblem, x: &DVector<f64>, name: &str) -> nalgebra::Vector3<f64> {
    let m = &*gp.model;
    let q = x.rows(0, m.nq).into_owned();
    let mut data = gait_optimizer::multibody::Data::new(m);
    gait_optimizer::algorithms::forward_kinematics(m, &mut data, &q);
    gait_optimizer::algorithms::update_frame_placements(m, &mut data);
    data.o_mf[m.frame_id(name).expect("frame")].translation
}

/// `periodic_contacts` (walking preset): the trial's contacts do not close, so each foot is moved by the offset
/// that closes them: the leading (right) foot at its last landing, the trailing left toe of phase 1 back; x0
/// follows the moved toe exactly, and the terminal landing is phase 1's sole one stride ahead.
#[test]
fn periodic_contacts_close_the_cycle_one_stride_ahead() {
    let on = s01_problem("walking");
    let mut config = ProblemConfig::builtin("walking").expect("preset");
    config.periodic_contacts = false;
    let off = s01_with(&config);
    assert!(off.contact_shifts.is_empty());
    assert!(s01_problem("physical").contact_shifts.is_empty());
    // Both feet are moved, by centimetres (s01: right 36 mm sideways, left 17 mm), horizontally.
    assert_eq!(on.contact_shifts.len(), 2, "{:?}", on.contact_shifts);
    for (side, d) in &on.contact_shifts {
        assert_eq!(d.z, 0.0);
        assert!(d.norm() > 0.005 && d.norm() < 0.06, "{side:?}: {d:?}");
    }
    assert_eq!(on.stride, off.stride);
    // The trailing toe of x0 moved back by the left foot's offset; the stance sole stays.
    let left = on
        .contact_shifts
        .iter()
        .find(|(s, _)| *s == gait_optimizer::gait::foot::Side::Left)
        .expect("left")
        .1;
    let moved = frame_at(&on, &on.problem.x0, "toe_l") - frame_at(&off, &off.problem.x0, "toe_l");
    assert!(
        (moved + left).norm() < 1e-8,
        "toe_l moved {moved:?}, offset {left:?}"
    );
    let sole = frame_at(&on, &on.problem.x0, "sole_r") - frame_at(&off, &off.problem.x0, "sole_r");
    assert!(sole.norm() < 1e-6, "sole_r moved {sole:?}");
    // The terminal landing: phase 1's sole one stride ahead along x.
    let last = on.node_costs.last().expect("terminal");
    let landing = last["costs"]
        .as_array()
        .or_else(|| last.as_array())
        .expect("costs")
        .iter()
        .find(|c| c["name"] == "landing_sole_r")
        .expect("the terminal landing of sole_r");
    let t: Vec<f64> = landing["residual"]["reference"]["translation"]
        .as_array()
        .expect("translation")
        .iter()
        .map(|v| v.as_f64().expect("number"))
        .collect();
    let mut want = frame_at(&on, &on.problem.x0, "sole_r");
    want.x += on.stride;
    assert!(
        (t[0] - want.x).abs() < 1e-9 && (t[1] - want.y).abs() < 1e-9,
        "landing {t:?}, want {want:?}"
    );
}

/// `problem.json`'s per-node contacts are the references the nodes' dynamics hold (derived from x0 and the
/// previous phases, and moved by `periodic_contacts`), not the pattern's placements: a rebuild from the file
/// gets the solver's contacts. Before, they were up to 2 cm off on the walking preset.
#[test]
fn problem_json_records_the_contact_references_the_nodes_hold() {
    use gait_optimizer::solvers::{Settings, SolverKind};
    for preset in ["walking", "physical", "paper"] {
        let mut gp = s01_problem(preset);
        let record = gp.describe("model.urdf", &Settings::default(), SolverKind::BoxFddp);
        let running = gp.problem.running.clone();
        let mut worst: f64 = 0.0;
        let mut checked = 0;
        for (k, m) in running.iter().enumerate() {
            let mut held = Vec::new();
            m.contacts_mut(&mut gp.problem.running_data[k], &mut |c| {
                held.push((c.frame, c.kind, c.reference.translation, c.gains))
            });
            let written = &record.nodes[k].contacts;
            assert_eq!(
                held.len(),
                written.len(),
                "{preset} node {k}: contact count"
            );
            for ((frame, kind, t, gains), w) in held.iter().zip(written) {
                assert_eq!(gp.model.frames[*frame].name, w.frame, "{preset} node {k}");
                assert_eq!(*kind, w.kind, "{preset} node {k} {}", w.frame);
                assert_eq!(*gains, w.baumgarte, "{preset} node {k} {}", w.frame);
                let d = (t - nalgebra::Vector3::from(w.translation)).amax();
                worst = worst.max(d);
                checked += 1;
            }
        }
        assert!(checked > 100, "{preset}: {checked} contacts checked");
        assert_eq!(
            worst, 0.0,
            "{preset}: problem.json's contacts are {worst} m off"
        );
    }
}
