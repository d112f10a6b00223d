//! The report's MPC section (issue 22: "the report shows the tick-time histogram and the survival map with and
//! without MPC side by side"): s01's walking plan walked one cycle with the gains and with the MPC, and one
//! phase of pushes (20 N·s, one halving, in cycle 1 of 2) bisected with each, then `gait report`. The MPC table's row is the walks' figures and
//! names the controller `mpc.json` records; the histogram's ticks add up to the walk's; the survival map
//! puts the two bisections' labels side by side and names the MPC that `robustness_mpc.json` now records
//! (the same bytes from a serial and a parallel run).

mod common;

use common::{gait, read_json, repo, stderr, walking_s01_copy};
use gait_validate::robustness::RobustnessReport;

/// `gait ARGS`, which must exit 0: its standard error.
fn run(args: &[&str]) -> String {
    let o = gait(args, &repo());
    assert_eq!(
        o.status.code(),
        Some(0),
        "gait {}: {}",
        args.join(" "),
        stderr(&o)
    );
    stderr(&o)
}

/// The cells of a Markdown table row.
fn cells(row: &str) -> Vec<String> {
    row.trim()
        .trim_matches('|')
        .split('|')
        .map(|c| c.trim().to_string())
        .collect()
}

/// The rows of the table of `md` whose header row is `header`.
fn table_rows<'a>(md: &'a str, header: &str) -> Vec<&'a str> {
    let mut lines = md.lines().skip_while(|l| *l != header);
    assert!(lines.next().is_some(), "no table headed {header}");
    lines.skip(1).take_while(|l| l.starts_with('|')).collect()
}

#[test]
fn the_report_shows_the_mpc_walk_with_its_controller_its_tick_histogram_and_both_survival_maps() {
    let (dir, out) = walking_s01_copy();
    let o = out.to_str().unwrap();
    run(&["walk", o, "--cycles", "1"]);
    let said = run(&["walk", o, "--cycles", "1", "--mpc", "--mpc-step"]);
    let controller = "H 0.5 s, 100 Hz, 1 iteration, floored plan gains, mixed 0.2 s + 2, step";
    assert!(
        said.lines().any(|l| l == format!("MPC: {controller}")),
        "gait walk --mpc does not name its controller: {said}"
    );
    let small = [
        "--pushes-only",
        "--phases",
        "mid_stance_l",
        "--cycles",
        "1",
        "--push-cycles",
        "2",
        "--push-cycle",
        "1",
        "--steps",
        "1",
        "--push-max",
        "20",
    ];
    run(&[&["robustness", o][..], &small].concat());
    let mpc_robustness = [
        &["robustness", o][..],
        &small,
        &["--mpc", "--mpc-signed-gains"],
    ]
    .concat();
    run(&[&mpc_robustness[..], &["--serial"]].concat());
    let serial = std::fs::read(out.join("robustness_mpc.json")).unwrap();
    let said = run(&mpc_robustness);
    assert!(
        said.lines()
            .any(|l| l == "MPC: H 0.5 s, 100 Hz, 1 iteration, signed plan gains, mixed 0.2 s + 2"),
        "gait robustness --mpc does not name its controller: {said}"
    );
    assert!(
        serial == std::fs::read(out.join("robustness_mpc.json")).unwrap(),
        "robustness_mpc.json: the serial and parallel runs differ"
    );
    let report = dir.path().join("report");
    run(&[
        "report",
        dir.path().to_str().unwrap(),
        "--out",
        report.to_str().unwrap(),
    ]);
    let md = std::fs::read_to_string(report.join("report.md")).unwrap();

    // The walks' row: cycles and CoM drift of each, the controller, the tick times.
    let walked = |f: &str| {
        let w = read_json(&out.join(f));
        format!(
            "{}/{} ({:.2} cm)",
            w["completed_cycles"],
            w["cycles"],
            w["worst_com_rms_cm"].as_f64().unwrap()
        )
    };
    let rows = table_rows(
        &md,
        "| Subject | Gains: cycles (CoM) | MPC: cycles (CoM) | Controller (`mpc.json`) | Tick median | p90 | p99 \
         | max | Real-time factor |",
    );
    assert_eq!(rows.len(), 1, "{rows:?}");
    let r = cells(rows[0]);
    let timing = read_json(&out.join("mpc_timing.json"));
    let ms = |i: usize| format!("{:.1}", timing["tick_ms"][i].as_f64().unwrap());
    assert_eq!(
        r,
        [
            "s01".to_string(),
            walked("walk.json"),
            walked("walk_mpc.json"),
            controller.into(),
            ms(0),
            ms(1),
            ms(2),
            ms(3),
            format!("{:.3}", timing["real_time_factor"].as_f64().unwrap()),
        ]
    );

    // The histogram: every tick of the walk in one bin.
    let ticks: u64 = table_rows(&md, "| From (ms) | To (ms) | Ticks |")
        .iter()
        .map(|l| cells(l)[2].parse::<u64>().unwrap())
        .sum();
    let mpc = read_json(&out.join("mpc.json"));
    assert_eq!(Some(ticks), mpc["ticks"].as_u64(), "histogram ticks");
    assert!(ticks > 50, "{ticks} ticks in one cycle");

    // The survival map: gains / MPC per direction at the phase pushed, the other phases not run.
    let read = |f: &str| -> RobustnessReport {
        serde_json::from_slice(&std::fs::read(out.join(f)).unwrap()).unwrap()
    };
    let (g, m) = (read("robustness.json"), read("robustness_mpc.json"));
    assert!(g.mpc.is_none(), "the gains' file names an MPC");
    let law = m
        .mpc
        .as_ref()
        .expect("robustness_mpc.json: no MPC settings");
    assert_eq!(
        law.to_string(),
        "H 0.5 s, 100 Hz, 1 iteration, signed plan gains, mixed 0.2 s + 2"
    );
    assert!(
        md.contains(&format!(
            "s01: largest push survived, gains alone / with MPC (N·s; `robustness.json` / \
             `robustness_mpc.json`), and the sweep with MPC ({law})."
        )),
        "the survival map does not name its MPC"
    );
    let label = |r: &RobustnessReport, d: &str| {
        r.pushes
            .iter()
            .find(|t| t.phase.name() == "mid_stance_l" && t.direction == d)
            .unwrap()
            .label(" ")
    };
    let side_by_side: Vec<&str> = md
        .lines()
        .filter(|l| l.starts_with("| mid_stance_l |") && l.contains(" / "))
        .collect();
    assert_eq!(side_by_side.len(), 1, "{side_by_side:?}");
    let r = cells(side_by_side[0]);
    for (i, d) in ["forward", "backward", "left", "right"].iter().enumerate() {
        assert_eq!(
            r[i + 1],
            format!("{} / {}", label(&g, d), label(&m, d)),
            "{d}"
        );
    }
    // The two sides are told apart: 20 N·s forward at left mid-stance is survived with the MPC, not the
    // gains (measured: the gains fall at 10 in every direction, the MPC survives 20 but to the right).
    assert_eq!(label(&m, "forward"), "≥ 20.0");
    assert_eq!(label(&g, "forward"), "< 10.0");
    assert!(
        md.contains("s01 (MPC): robustness sweep (`robustness_mpc.json`, "),
        "the MPC's own tables do not name their file"
    );
    assert!(
        md.contains("walks; each case 1 cycle) and the largest push"),
        "the sweep's cycle count is not told in the singular for one cycle"
    );
    assert!(
        md.lines()
            .any(|l| l.starts_with("| mid_stance_r |") && l.contains("n/a / n/a")),
        "the phase not pushed is not n/a on both sides"
    );
}
