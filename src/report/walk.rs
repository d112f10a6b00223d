//! The report's steady-walking section: each subject's periodicity gap (`summary.json`), its many-cycle walk
//! (`walk.json` of `gait walk`: CoM drift per cycle) and its robustness (`robustness.json` of
//! `gait robustness`: the sweep table and the survival map of the pushes). Left out when no subject has any.

use gait_validate::mpc::MpcSettings;
use gait_validate::robustness::{DIRECTIONS, RobustnessReport};
use gait_validate::walk::{PushPhase, WalkReport};

use super::{Section, SubjectInput, Table};

fn read<T: serde::de::DeserializeOwned>(s: &SubjectInput, name: &str) -> Option<T> {
    let text = std::fs::read_to_string(s.dir.join(name)).ok()?;
    serde_json::from_str(&text).ok()
}

fn f(x: f64, p: usize) -> String {
    format!("{x:.p$}")
}

fn o(x: Option<f64>, p: usize) -> String {
    x.map_or_else(|| "n/a".into(), |x| f(x, p))
}

/// The section, if any subject has a periodicity gap, a `walk.json` or a `robustness.json`.
pub fn section(subjects: &[SubjectInput]) -> Option<Section> {
    let mut tables = Vec::new();
    let mut paragraphs = Vec::new();
    let gaps: Vec<Vec<String>> = subjects
        .iter()
        .filter_map(|s| {
            let g = s.summary.periodicity.as_ref()?;
            Some(vec![
                s.name.clone(),
                if g.periodic { "yes" } else { "no" }.into(),
                f(g.stride_m, 3),
                f(g.joint_angle_deg, 3),
                f(g.joint_rate, 4),
                f(g.base_height_mm, 2),
                f(g.base_sideways_mm, 2),
                f(g.base_orientation_deg, 3),
            ])
        })
        .collect();
    if !gaps.is_empty() {
        paragraphs.push(
            "Periodicity gap (`summary.json`): the cycle's final state against its initial state moved one \
             stride ahead; targets: joint angles ≤ 0.1°, rates ≤ 0.01 rad/s, base height ≤ 1 mm."
                .into(),
        );
        tables.push(Table {
            header: [
                "Subject",
                "Periodic",
                "Stride (m)",
                "Joint angle (deg)",
                "Joint rate (rad/s)",
                "Base height (mm)",
                "Base sideways (mm)",
                "Base orientation (deg)",
            ]
            .map(String::from)
            .to_vec(),
            rows: gaps,
        });
    }
    let walks: Vec<(String, WalkReport)> = subjects
        .iter()
        .filter_map(|s| Some((s.name.clone(), read::<WalkReport>(s, "walk.json")?)))
        .collect();
    if !walks.is_empty() {
        let most = walks
            .iter()
            .map(|(_, w)| w.per_cycle.len())
            .max()
            .unwrap_or(0);
        paragraphs.push(
            "Many-cycle walks (`walk.json` of `gait walk`, MuJoCo's soft floor, the plan's feedback gains): CoM \
             RMS drift against the chained plan per cycle (cm), and the walk's outcome."
                .into(),
        );
        let mut header = vec![
            "Subject".to_string(),
            "Cycles".into(),
            "Fell at (s)".into(),
            "Distance (m)".into(),
        ];
        header.extend((1..=most).map(|c| format!("CoM {c}")));
        let rows = walks
            .iter()
            .map(|(n, w)| {
                let mut r = vec![
                    n.clone(),
                    format!("{}/{}", w.completed_cycles, w.cycles),
                    o(w.fall_time, 2),
                    f(w.distance_m, 2),
                ];
                r.extend((0..most).map(|i| {
                    w.per_cycle
                        .get(i)
                        .map_or_else(String::new, |c| f(c.com_rms_cm, 2))
                }));
                r
            })
            .collect();
        tables.push(Table { header, rows });
    }
    let robust: Vec<(String, RobustnessReport)> = subjects
        .iter()
        .filter_map(|s| {
            Some((
                s.name.clone(),
                read::<RobustnessReport>(s, "robustness.json")?,
            ))
        })
        .collect();
    for (name, r) in &robust {
        robustness_tables(name, "robustness.json", r, &mut paragraphs, &mut tables);
    }
    mpc_tables(subjects, &mut paragraphs, &mut tables);
    if tables.is_empty() {
        return None;
    }
    Some(Section {
        title: "Steady walking".into(),
        paragraphs,
        tables,
        figures: Vec::new(),
    })
}

/// One subject's robustness tables: the sweep and the largest push survived per phase and direction.
fn robustness_tables(
    name: &str,
    file: &str,
    r: &RobustnessReport,
    paragraphs: &mut Vec<String>,
    tables: &mut Vec<Table>,
) {
    paragraphs.push(format!(
        "{name}: robustness sweep (`{file}`, {} walks; each case {} cycle{}) and the largest push \
         survived per phase and direction (N·s over 0.1 s on the pelvis in cycle {} of {}, bisection to \
         {:.2} N·s; ≥ means the bisection's upper end was survived).",
        r.cases_run,
        r.settings.cycles,
        if r.settings.cycles == 1 { "" } else { "s" },
        r.settings.push_cycle,
        r.settings.push_cycles,
        r.settings.push_max_ns / f64::powi(2.0, r.settings.bisection_steps as i32)
    ));
    tables.push(Table {
        header: [
            "Case",
            "Survived",
            "Cycles",
            "Worst CoM RMS (cm)",
            "Landing (cm)",
            "Slip (cm)",
            "Left the plan (first joint 10° off)",
        ]
        .map(String::from)
        .to_vec(),
        rows: r
            .sweep
            .iter()
            .map(|c| {
                vec![
                    c.name.clone(),
                    if c.survived {
                        "yes".into()
                    } else {
                        format!("fell at {}", o(c.fall_time, 2))
                    },
                    c.completed_cycles.to_string(),
                    f(c.worst_com_rms_cm, 2),
                    o(c.landing_max_cm, 2),
                    f(c.stance_slip_cm, 2),
                    c.departure
                        .as_ref()
                        .map_or_else(|| "–".into(), |d| d.to_string()),
                ]
            })
            .collect(),
    });
    let mut header = vec!["Phase".to_string()];
    header.extend(DIRECTIONS.iter().map(|(d, _)| d.to_string()));
    let rows = PushPhase::ALL
        .iter()
        .map(|p| {
            let mut row = vec![p.name().to_string()];
            row.extend(DIRECTIONS.iter().map(|(d, _)| {
                r.pushes
                    .iter()
                    .find(|t| t.phase == *p && t.direction == *d)
                    .map_or_else(String::new, |t| t.label(" "))
            }));
            row
        })
        .collect();
    tables.push(Table { header, rows });
}

/// The part of `mpc.json` the report reads: the controller's settings (typed, so that the feedback law reads
/// as one).
#[derive(serde::Deserialize)]
struct MpcJson {
    settings: MpcSettings,
}

/// The MPC tables (`gait walk --mpc`: `walk_mpc.json`, `mpc_timing.json`; `gait robustness --mpc`:
/// `robustness_mpc.json`): the walk with the gains alone and with MPC side by side, the tick times with their
/// histogram, and the largest pushes survived without and with MPC.
fn mpc_tables(subjects: &[SubjectInput], paragraphs: &mut Vec<String>, tables: &mut Vec<Table>) {
    let rows: Vec<Vec<String>> = subjects
        .iter()
        .filter_map(|s| {
            let m = read::<WalkReport>(s, "walk_mpc.json")?;
            let g = read::<WalkReport>(s, "walk.json");
            let t = read::<serde_json::Value>(s, "mpc_timing.json");
            let ms = |i: usize| {
                t.as_ref()
                    .and_then(|t| t["tick_ms"][i].as_f64())
                    .map_or_else(|| "n/a".into(), |x| f(x, 1))
            };
            let controller = read::<MpcJson>(s, "mpc.json")
                .map_or_else(|| "n/a".into(), |m| m.settings.to_string());
            let walked = |w: &WalkReport| {
                format!(
                    "{}/{} ({} cm)",
                    w.completed_cycles,
                    w.cycles,
                    f(w.worst_com_rms_cm, 2)
                )
            };
            Some(vec![
                s.name.clone(),
                g.as_ref().map_or_else(|| "n/a".into(), walked),
                walked(&m),
                controller,
                ms(0),
                ms(1),
                ms(2),
                ms(3),
                t.as_ref()
                    .and_then(|t| t["real_time_factor"].as_f64())
                    .map_or_else(|| "n/a".into(), |x| f(x, 3)),
            ])
        })
        .collect();
    if rows.is_empty() {
        return;
    }
    paragraphs.push(
        "Receding-horizon MPC (`gait walk --mpc`; `walk.json` gains alone, `walk_mpc.json` with MPC): cycles \
         walked (worst per-cycle CoM RMS drift), and the tick's solve time (`mpc_timing.json`, ms; wall \
         time on the machine that ran it, whose load is in that file) with the loop's real-time factor."
            .into(),
    );
    tables.push(Table {
        header: [
            "Subject",
            "Gains: cycles (CoM)",
            "MPC: cycles (CoM)",
            "Controller (`mpc.json`)",
            "Tick median",
            "p90",
            "p99",
            "max",
            "Real-time factor",
        ]
        .map(String::from)
        .to_vec(),
        rows,
    });
    for s in subjects {
        let Some(t) = read::<serde_json::Value>(s, "mpc_timing.json") else {
            continue;
        };
        let (Some(edges), Some(counts)) = (
            t["histogram_edges_ms"].as_array(),
            t["histogram_counts"].as_array(),
        ) else {
            continue;
        };
        paragraphs.push(format!("{}: histogram of the MPC tick times (ms).", s.name));
        tables.push(Table {
            header: ["From (ms)", "To (ms)", "Ticks"].map(String::from).to_vec(),
            rows: counts
                .iter()
                .enumerate()
                .filter(|(_, c)| c.as_u64().unwrap_or(0) > 0)
                .map(|(i, c)| {
                    let e = |j: usize| edges.get(j).and_then(|x| x.as_f64()).unwrap_or(f64::NAN);
                    vec![f(e(i), 1), f(e(i + 1), 1), c.to_string()]
                })
                .collect(),
        });
    }
    for s in subjects {
        let Some(m) = read::<RobustnessReport>(s, "robustness_mpc.json") else {
            continue;
        };
        let g = read::<RobustnessReport>(s, "robustness.json");
        paragraphs.push(format!(
            "{}: largest push survived, gains alone / with MPC (N·s; `robustness.json` / \
             `robustness_mpc.json`), and the sweep with MPC ({}).",
            s.name,
            m.mpc
                .as_ref()
                .map_or_else(|| "its settings not recorded".into(), |c| c.to_string())
        ));
        let cell = |r: &RobustnessReport, p: PushPhase, d: &str| {
            r.pushes
                .iter()
                .find(|t| t.phase == p && t.direction == d)
                .map_or_else(|| "n/a".into(), |t| t.label(" "))
        };
        let mut header = vec!["Phase".to_string()];
        header.extend(DIRECTIONS.iter().map(|(d, _)| d.to_string()));
        tables.push(Table {
            header,
            rows: PushPhase::ALL
                .iter()
                .map(|&p| {
                    let mut row = vec![p.name().to_string()];
                    row.extend(DIRECTIONS.iter().map(|(d, _)| {
                        let gains = g.as_ref().map_or_else(|| "n/a".into(), |g| cell(g, p, d));
                        format!("{gains} / {}", cell(&m, p, d))
                    }));
                    row
                })
                .collect(),
        });
        robustness_tables(
            &format!("{} (MPC)", s.name),
            "robustness_mpc.json",
            &m,
            paragraphs,
            tables,
        );
    }
}
