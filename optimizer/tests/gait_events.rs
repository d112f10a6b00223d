//! Gait events of the LAAS OLI trial (`marche_02.trc`) detected from the heel and toe markers, against the
//! events confirmed by the force plates (`../shared/reference/README.md`): every one within 10 ms.
//!
//! Needs the shared reference data: `../../shared` from this crate, or `$GAITOPT_SHARED`. Skipped (loudly) when
//! the folder is absent.

use std::path::PathBuf;

use gait_optimizer::gait::events::{EventKind, EventParams, Side, detect_trc_events};
use gait_optimizer::model::motion::MarkerTable;

fn shared_reference() -> Option<PathBuf> {
    let base = match std::env::var_os("GAITOPT_SHARED") {
        Some(p) => PathBuf::from(p),
        None => PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared"),
    };
    let r = base.join("reference");
    if r.is_dir() {
        Some(r)
    } else {
        eprintln!(
            "\n*** SKIPPED: shared reference data not found at {} (set GAITOPT_SHARED) ***\n",
            r.display()
        );
        None
    }
}

/// Force-plate confirmed events of marche_02 (../shared/reference/README.md).
const FORCE_PLATE: [(Side, EventKind, &[f64]); 8] = [
    (Side::Right, EventKind::HeelStrike, &[0.285, 1.295]),
    (Side::Right, EventKind::FootFlat, &[0.325, 1.340]),
    (Side::Right, EventKind::HeelOff, &[0.625]),
    (Side::Right, EventKind::ToeOff, &[0.885]),
    (Side::Left, EventKind::HeelStrike, &[0.790]),
    (Side::Left, EventKind::FootFlat, &[0.845]),
    (Side::Left, EventKind::HeelOff, &[0.125, 1.145]),
    (Side::Left, EventKind::ToeOff, &[0.385, 1.400]),
];

#[test]
fn oli_events_match_force_plates() {
    let Some(r) = shared_reference() else { return };
    let path = r.join("laas_OLI_walk/marche_02.trc");
    let trc = MarkerTable::load(&path).expect("trc");
    let ev = detect_trc_events(&trc, &EventParams::default(), "marche_02.trc").expect("events");
    eprintln!(
        "\n{:<6} {:<12} {:>10} {:>10} {:>8}",
        "side", "event", "force pl.", "detected", "Δ (ms)"
    );
    let mut worst = 0.0f64;
    for (side, kind, refs) in FORCE_PLATE {
        let got = ev.times(side, kind);
        for &r in refs {
            let best = got
                .iter()
                .copied()
                .min_by(|a, b| (a - r).abs().total_cmp(&(b - r).abs()))
                .unwrap_or_else(|| panic!("no {} {} detected", side.name(), kind.name()));
            let d = best - r;
            eprintln!(
                "{:<6} {:<12} {:>10.3} {:>10.4} {:>+8.1}",
                side.name(),
                kind.name(),
                r,
                best,
                d * 1e3
            );
            worst = worst.max(d.abs());
            assert!(
                d.abs() <= 0.010,
                "{} {} at {r}: detected {best}",
                side.name(),
                kind.name()
            );
        }
    }
    eprintln!("worst {:.1} ms\n", worst * 1e3);
    // Nothing spurious: per side, events alternate HS, FF, HO, TO in time.
    for side in Side::BOTH {
        let seq: Vec<EventKind> = ev
            .events
            .iter()
            .filter(|e| e.side == side)
            .map(|e| e.kind)
            .collect();
        for w in seq.windows(2) {
            let i = EventKind::ALL.iter().position(|k| *k == w[0]).unwrap();
            assert_eq!(
                w[1],
                EventKind::ALL[(i + 1) % 4],
                "{} sequence {seq:?}",
                side.name()
            );
        }
    }
}
