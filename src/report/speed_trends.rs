//! Speed trends of a study with a speed axis (`gait optimize --speed`, docs/speed.md): per target speed, the
//! mean ± SD over converged cases of cadence, stride, stance %, peak knee flexion, knee and hip ROM and peak
//! vertical GRF; a comparison with published trends of normal adult walking against speed (sign and range);
//! and a figure of each against speed.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

use anyhow::{Context, Result};
use plotters::prelude::*;
use serde_json::{Value, json};

/// One case's figures for the trends (read from its `summary.json` and `trajectory.csv`).
#[derive(Clone, Debug, PartialEq)]
pub struct CaseTrend {
    /// The speed asked for (`summary.json`: `target_speed`, m/s).
    pub target: f64,
    /// The figures, in the order of [`QUANTITIES`].
    pub values: [f64; 7],
}

/// The quantities: key, label, unit.
pub const QUANTITIES: [(&str, &str, &str); 7] = [
    ("cadence", "cadence", "steps/min"),
    ("stride", "stride length", "m"),
    ("stance", "stance", "% of cycle"),
    ("peak_knee_flexion", "peak knee flexion", "deg"),
    ("knee_rom", "knee ROM", "deg"),
    ("hip_rom", "hip flexion ROM", "deg"),
    ("peak_vgrf", "peak vertical GRF of a foot", "BW"),
];

/// Published trends of normal adult walking between about 0.9 and 1.7 m/s: the sign of the change with speed
/// and an approximate range of the means over that span, with the sources (docs/speed.md). The ranges are
/// our reading of these works, rounded outward; they are a plausibility band, not a regression.
pub const PUBLISHED: [(i8, f64, f64, &str); 7] = [
    (
        1,
        90.0,
        140.0,
        "Grieve 1968; Kirtley et al. 1985; Fukuchi et al. 2019 (cadence rises)",
    ),
    (
        1,
        1.0,
        1.7,
        "Grieve 1968; Kirtley et al. 1985; Fukuchi et al. 2019 (stride rises)",
    ),
    (
        -1,
        56.0,
        66.0,
        "Hebenstreit et al. 2015; Fukuchi et al. 2019 (stance shortens)",
    ),
    (
        1,
        55.0,
        70.0,
        "Fukuchi et al. 2018 (PeerJ 6:e4640); Fukuchi et al. 2019 (swing peak knee flexion rises slightly)",
    ),
    (
        1,
        50.0,
        70.0,
        "Fukuchi et al. 2018; Fukuchi et al. 2019 (knee ROM rises)",
    ),
    (
        1,
        35.0,
        55.0,
        "Fukuchi et al. 2018; Fukuchi et al. 2019 (hip ROM rises)",
    ),
    (
        1,
        1.0,
        1.5,
        "Keller et al. 1996 (Clin. Biomech. 11:253-259); Fukuchi et al. 2019 (peak vertical GRF rises)",
    ),
];

/// The trend figures of a completed case's outputs `out` (its `summary.json` read as `summary`), or `None`
/// when the case was solved at the pattern's own speed.
pub fn case_trend(out: &Path, summary: &Value) -> Result<Option<CaseTrend>> {
    let Some(target) = summary.get("target_speed").and_then(Value::as_f64) else {
        return Ok(None);
    };
    let g = &summary["gait"];
    let num = |v: &Value| v.as_f64().unwrap_or(f64::NAN);
    let stance = (num(&g["stance_percent"]["left"]) + num(&g["stance_percent"]["right"])) / 2.0;
    let rom = |j: &str| {
        (num(&g["rom_deg"][format!("{j}_l")]) + num(&g["rom_deg"][format!("{j}_r")])) / 2.0
    };
    let file = out.join("trajectory.csv");
    let text = std::fs::read_to_string(&file)
        .with_context(|| format!("{}: cannot read", file.display()))?;
    Ok(Some(CaseTrend {
        target,
        values: [
            num(&g["cadence"]),
            num(&g["stride_length"]),
            stance,
            peak_knee_flexion(&text, &file.display().to_string())?,
            rom("knee_angle"),
            rom("hip_flexion"),
            foot_peak(g),
        ],
    }))
}

/// The larger of the two feet's peak vertical GRF (BW): published peaks are a single foot's, on one force plate.
/// A summary written before the per-foot figure existed gives NaN, which the table shows as such (solve again).
fn foot_peak(g: &Value) -> f64 {
    let foot = &g["peak_foot_vertical_grf_bw"];
    match (foot["left"].as_f64(), foot["right"].as_f64()) {
        (Some(l), Some(r)) => l.max(r),
        _ => f64::NAN,
    }
}

/// The largest knee flexion of either knee (deg; flexion is a negative `knee_angle`) in a trajectory CSV.
fn peak_knee_flexion(text: &str, file: &str) -> Result<f64> {
    let mut lines = text.lines();
    let head: Vec<&str> = lines.next().unwrap_or_default().split(',').collect();
    let cols: Vec<usize> = ["knee_angle_r", "knee_angle_l"]
        .iter()
        .map(|n| {
            head.iter()
                .position(|h| h == n)
                .with_context(|| format!("{file}: no column {n}"))
        })
        .collect::<Result<_>>()?;
    let mut peak = f64::NEG_INFINITY;
    for (i, l) in lines.enumerate() {
        let f: Vec<&str> = l.split(',').collect();
        for &c in &cols {
            let x: f64 = f
                .get(c)
                .and_then(|s| s.parse().ok())
                .with_context(|| format!("{file}: row {}: bad knee angle", i + 2))?;
            peak = peak.max(-x.to_degrees());
        }
    }
    Ok(peak)
}

/// Mean and SD of each quantity per target speed (key: mm/s, for a stable order).
struct BySpeed {
    speeds: Vec<f64>,
    n: Vec<usize>,
    mean: Vec<[f64; 7]>,
    sd: Vec<[f64; 7]>,
}

fn stats(cases: &[CaseTrend]) -> BySpeed {
    let mut by: BTreeMap<i64, Vec<&CaseTrend>> = BTreeMap::new();
    for c in cases {
        by.entry((c.target * 1000.0).round() as i64)
            .or_default()
            .push(c);
    }
    let mut out = BySpeed {
        speeds: Vec::new(),
        n: Vec::new(),
        mean: Vec::new(),
        sd: Vec::new(),
    };
    for (k, v) in by {
        let n = v.len() as f64;
        let mean: [f64; 7] =
            std::array::from_fn(|q| v.iter().map(|c| c.values[q]).sum::<f64>() / n);
        let sd: [f64; 7] = std::array::from_fn(|q| {
            if v.len() > 1 {
                (v.iter()
                    .map(|c| (c.values[q] - mean[q]).powi(2))
                    .sum::<f64>()
                    / (n - 1.0))
                    .sqrt()
            } else {
                0.0
            }
        });
        out.speeds.push(k as f64 / 1000.0);
        out.n.push(v.len());
        out.mean.push(mean);
        out.sd.push(sd);
    }
    out
}

/// Least-squares slope of `y` against `x` (0 with fewer than two distinct x).
fn slope(x: &[f64], y: &[f64]) -> f64 {
    let n = x.len() as f64;
    let (mx, my) = (x.iter().sum::<f64>() / n, y.iter().sum::<f64>() / n);
    let sxx: f64 = x.iter().map(|a| (a - mx).powi(2)).sum();
    if sxx <= 0.0 {
        return 0.0;
    }
    x.iter()
        .zip(y)
        .map(|(a, b)| (a - mx) * (b - my))
        .sum::<f64>()
        / sxx
}

/// The comparison of each quantity with its published trend: (slope per m/s, sign agrees, all means in range).
fn comparison(st: &BySpeed) -> Vec<(f64, bool, bool)> {
    (0..7)
        .map(|q| {
            let y: Vec<f64> = st.mean.iter().map(|m| m[q]).collect();
            let b = slope(&st.speeds, &y);
            let (sign, lo, hi, _) = PUBLISHED[q];
            let agrees = st.speeds.len() > 1 && (b * f64::from(sign)) > 0.0;
            let in_range = y.iter().all(|v| (lo..=hi).contains(v));
            (b, agrees, in_range)
        })
        .collect()
}

/// `report.json`'s `speed_trends` (converged cases with a target speed), or `None` without any.
pub fn json(cases: &[CaseTrend]) -> Option<Value> {
    if cases.is_empty() {
        return None;
    }
    let st = stats(cases);
    let cmp = comparison(&st);
    let rows: Vec<Value> = st
        .speeds
        .iter()
        .zip(&st.n)
        .zip(st.mean.iter().zip(&st.sd))
        .map(|((v, n), (mean, sd))| {
            let mut o = serde_json::Map::new();
            o.insert("speed_m_s".into(), json!(v));
            o.insert("cases".into(), json!(n));
            for ((key, ..), (m, d)) in QUANTITIES.iter().zip(mean.iter().zip(sd)) {
                o.insert((*key).into(), json!({"mean": m, "sd": d}));
            }
            Value::Object(o)
        })
        .collect();
    let compare: Vec<Value> = QUANTITIES
        .iter()
        .zip(PUBLISHED)
        .zip(&cmp)
        .map(|(((key, _, unit), (sign, lo, hi, src)), (b, agrees, in_range))| {
            json!({"quantity": key, "unit": unit, "published_sign": sign, "published_range": [lo, hi],
                   "source": src, "slope_per_m_s": b, "sign_agrees": agrees, "within_range": in_range})
        })
        .collect();
    Some(json!({"by_speed": rows, "comparison": compare}))
}

/// The report section (markdown), or an empty string without cases.
pub fn markdown(cases: &[CaseTrend]) -> String {
    let mut s = String::new();
    if cases.is_empty() {
        return s;
    }
    let st = stats(cases);
    let _ = writeln!(
        s,
        "\n## Trends against walking speed\n\nConverged cases with a target speed (`--speed`), mean ± SD per \
         speed. The pattern's stride and phase durations follow a published relation (docs/speed.md), so \
         cadence, stride and stance are inputs more than outcomes; knee and hip figures and the GRF are the \
         solver's.\n"
    );
    let mut head = String::from("| speed m/s | cases |");
    let mut rule = String::from("|---|---:|");
    for (_, label, unit) in QUANTITIES {
        let _ = write!(head, " {label} ({unit}) |");
        rule.push_str("---|");
    }
    let _ = writeln!(s, "{head}\n{rule}");
    for (((v, n), mean), sd) in st.speeds.iter().zip(&st.n).zip(&st.mean).zip(&st.sd) {
        let mut line = format!("| {v:.2} | {n} |");
        for ((key, ..), (m, d)) in QUANTITIES.iter().zip(mean.iter().zip(sd)) {
            let p = if *key == "stride" || *key == "peak_vgrf" {
                2
            } else {
                1
            };
            let _ = write!(line, " {m:.p$} ± {d:.p$} |");
        }
        let _ = writeln!(s, "{line}");
    }
    let _ = writeln!(
        s,
        "\n### Against published trends of normal walking\n\nSign of the change with speed and an approximate \
         range of published means over about 0.9–1.7 m/s (our reading of the sources, rounded outward: a \
         plausibility band, not a regression). Slope: least squares over the speeds' means.\n\n\
         | quantity | published trend | published range | ours: slope per m/s | sign | in range | sources |\n\
         |---|---|---|---|---|---|---|"
    );
    for (((_, label, unit), (sign, lo, hi, src)), (b, agrees, in_range)) in
        QUANTITIES.iter().zip(PUBLISHED).zip(comparison(&st))
    {
        let _ = writeln!(
            s,
            "| {label} ({unit}) | {} | {lo}–{hi} | {b:+.3} | {} | {} | {src} |",
            if sign > 0 { "rises" } else { "falls" },
            if agrees { "agrees" } else { "**differs**" },
            if in_range { "yes" } else { "**no**" },
        );
    }
    let _ = writeln!(s, "\n![Trends against speed](figures/speed_trends.svg)");
    s
}

/// The figure: each quantity against the target speed, one point per case, with the published range shaded.
pub fn figure(cases: &[CaseTrend]) -> Result<Option<String>> {
    if cases.is_empty() {
        return Ok(None);
    }
    let pe = |e: &dyn std::fmt::Debug| anyhow::anyhow!("drawing failed: {e:?}");
    let mut s = String::new();
    {
        let root = SVGBackend::with_string(&mut s, (1500, 800)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| pe(&e))?;
        let (xlo, xhi) = cases
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |a, c| {
                (a.0.min(c.target), a.1.max(c.target))
            });
        let xr = (xlo - 0.1)..(xhi + 0.1);
        for (q, area) in root.split_evenly((2, 4)).iter().enumerate().take(7) {
            let (_, label, unit) = QUANTITIES[q];
            let (_, lo, hi, _) = PUBLISHED[q];
            let (ylo, yhi) = cases.iter().fold((lo, hi), |a, c| {
                (a.0.min(c.values[q]), a.1.max(c.values[q]))
            });
            let pad = 0.05 * (yhi - ylo).max(1e-9);
            let mut chart = ChartBuilder::on(area)
                .caption(format!("{label} vs speed"), (super::plots::FAMILY, 15))
                .margin(8)
                .x_label_area_size(35)
                .y_label_area_size(50)
                .build_cartesian_2d(xr.clone(), (ylo - pad)..(yhi + pad))
                .map_err(|e| pe(&e))?;
            chart
                .configure_mesh()
                .x_desc("speed (m/s)")
                .y_desc(unit)
                .label_style((super::plots::FAMILY, 11))
                .draw()
                .map_err(|e| pe(&e))?;
            chart
                .draw_series(std::iter::once(Rectangle::new(
                    [(xr.start, lo), (xr.end, hi)],
                    RGBColor(200, 200, 200).mix(0.4).filled(),
                )))
                .map_err(|e| pe(&e))?;
            chart
                .draw_series(cases.iter().map(|c| {
                    Circle::new((c.target, c.values[q]), 3, RGBColor(31, 119, 180).filled())
                }))
                .map_err(|e| pe(&e))?;
        }
        root.present().map_err(|e| pe(&e))?;
    }
    Ok(Some(s))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn case(v: f64, k: f64) -> CaseTrend {
        CaseTrend {
            target: v,
            values: [
                100.0 * v,
                v,
                66.0 - 5.0 * v,
                60.0 + k,
                55.0,
                40.0,
                1.0 + 0.1 * v,
            ],
        }
    }

    #[test]
    fn trends_are_grouped_by_speed_and_compared_by_sign_and_range() {
        let cases = [
            case(0.9, 0.0),
            case(0.9, 2.0),
            case(1.3, 1.0),
            case(1.7, 0.0),
        ];
        let st = stats(&cases);
        assert_eq!(st.speeds, [0.9, 1.3, 1.7]);
        assert_eq!(st.n, [2, 1, 1]);
        assert!((st.mean[0][3] - 61.0).abs() < 1e-12);
        assert!((st.sd[0][3] - 2f64.sqrt()).abs() < 1e-12);
        let cmp = comparison(&st);
        // Cadence rises (slope 100 per m/s).
        assert!((cmp[0].0 - 100.0).abs() < 1e-9 && cmp[0].1);
        // Stance falls: agrees.
        assert!(cmp[2].1 && cmp[2].0 < 0.0);
        // Knee ROM flat: the published rise is not met.
        assert!(!cmp[4].1);
        let md = markdown(&cases);
        assert!(md.contains("| 0.90 | 2 |"), "{md}");
        assert!(md.contains("**differs**"), "{md}");
        assert!(json(&cases).is_some() && json(&[]).is_none() && markdown(&[]).is_empty());
    }

    #[test]
    fn the_grf_trend_reads_one_foot_not_both() {
        let g = json!({"peak_vertical_grf_bw": 1.9,
                       "peak_foot_vertical_grf_bw": {"left": 1.1, "right": 1.2}});
        assert_eq!(foot_peak(&g), 1.2);
        assert!(foot_peak(&json!({"peak_vertical_grf_bw": 1.9})).is_nan());
    }

    #[test]
    fn peak_knee_flexion_is_the_most_negative_knee_angle() {
        let csv = "time,knee_angle_r,knee_angle_l\n0,-0.1,-1.0\n0.01,0.05,-0.5\n";
        let p = peak_knee_flexion(csv, "t.csv").unwrap();
        assert!((p - 1.0f64.to_degrees()).abs() < 1e-9);
        assert!(peak_knee_flexion("time,knee\n0,1\n", "t.csv").is_err());
    }
}
