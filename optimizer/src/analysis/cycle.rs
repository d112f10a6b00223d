//! Cycle normalization: a signal sampled over time, cut between two events (heel strike to the next ipsilateral
//! heel strike) and resampled by linear interpolation to [`CYCLE_POINTS`] = 101 points, 0 % to 100 % of the cycle.
//!
//! Knot `k` of `n` sits at `t_start + (t_end − t_start)·k/(n − 1)`; the last knot is `t_end` exactly. A knot that
//! falls on a sample time returns that sample's value exactly. The events must lie inside the sampled range; an
//! event outside it by at most `1e-9 ×` the sampled span (rounding of event times) is taken as the end sample, a
//! larger gap is an [`AnalysisError::OutOfRange`] (no extrapolation).

use super::{AnalysisError, check_finite, check_same_len};

/// Points of a normalized cycle: 0, 1, …, 100 % (the convention of the derived reference CSVs).
pub const CYCLE_POINTS: usize = 101;

/// The % cycle of each of the [`CYCLE_POINTS`] knots: `[0, 1, …, 100]`.
pub fn cycle_percent() -> Vec<f64> {
    (0..CYCLE_POINTS).map(|k| k as f64).collect()
}

/// Resamples `values(times)` between `t_start` and `t_end` to the [`CYCLE_POINTS`] knots of a cycle.
///
/// `times` must be strictly increasing and finite, `values` finite and as long as `times` (at least 2 samples),
/// `t_start < t_end`, both inside `[times[0], times[last]]`.
pub fn normalize_cycle(
    times: &[f64],
    values: &[f64],
    t_start: f64,
    t_end: f64,
) -> Result<Vec<f64>, AnalysisError> {
    normalize_cycle_to(times, values, t_start, t_end, CYCLE_POINTS)
}

/// As [`normalize_cycle`] with `points` knots (at least 2) instead of 101.
pub fn normalize_cycle_to(
    times: &[f64],
    values: &[f64],
    t_start: f64,
    t_end: f64,
    points: usize,
) -> Result<Vec<f64>, AnalysisError> {
    if points < 2 {
        return Err(AnalysisError::InvalidParameter {
            name: "number of cycle points",
            value: points as f64,
        });
    }
    if !(t_start.is_finite() && t_end.is_finite() && t_end > t_start) {
        return Err(AnalysisError::InvalidParameter {
            name: "cycle duration (t_end - t_start)",
            value: t_end - t_start,
        });
    }
    check_samples(times, values)?;
    let (first, last) = (times[0], times[times.len() - 1]);
    let slack = 1e-9 * (last - first);
    if t_start < first - slack || t_end > last + slack {
        return Err(AnalysisError::OutOfRange {
            start: t_start,
            end: t_end,
            first,
            last,
        });
    }
    let span = t_end - t_start;
    let denom = (points - 1) as f64;
    let out = (0..points)
        .map(|k| {
            let t = if k == points - 1 {
                t_end
            } else {
                t_start + span * (k as f64) / denom
            };
            interpolate(times, values, t.clamp(first, last))
        })
        .collect();
    Ok(out)
}

/// Linear interpolation of `values(times)` at each time of `query` (each inside the sampled range, no
/// extrapolation). Same requirements on `times` and `values` as [`normalize_cycle`].
pub fn resample_linear(
    times: &[f64],
    values: &[f64],
    query: &[f64],
) -> Result<Vec<f64>, AnalysisError> {
    check_samples(times, values)?;
    check_finite("resample query", query)?;
    let (first, last) = (times[0], times[times.len() - 1]);
    if let Some(&q) = query.iter().find(|&&q| q < first || q > last) {
        return Err(AnalysisError::OutOfRange {
            start: q,
            end: q,
            first,
            last,
        });
    }
    Ok(query
        .iter()
        .map(|&t| interpolate(times, values, t))
        .collect())
}

fn check_samples(times: &[f64], values: &[f64]) -> Result<(), AnalysisError> {
    check_same_len("cycle normalization (times, values)", times, values)?;
    if times.len() < 2 {
        return Err(AnalysisError::TooFewValues {
            what: "cycle normalization",
            needed: 2,
            given: times.len(),
        });
    }
    check_finite("cycle normalization times", times)?;
    check_finite("cycle normalization values", values)?;
    if let Some(i) = times.windows(2).position(|w| !(w[1] > w[0])) {
        return Err(AnalysisError::NotIncreasing {
            what: "cycle normalization times",
            index: i + 1,
        });
    }
    Ok(())
}

/// `t` inside `[times[0], times[last]]`; exact at sample times.
fn interpolate(times: &[f64], values: &[f64], t: f64) -> f64 {
    // First index with times[i] > t, so that times[i - 1] <= t < times[i].
    let i = times.partition_point(|&s| s <= t);
    if i == 0 {
        return values[0];
    }
    if i >= times.len() {
        return values[times.len() - 1];
    }
    let (t0, t1) = (times[i - 1], times[i]);
    let w = (t - t0) / (t1 - t0);
    if w == 0.0 {
        values[i - 1]
    } else {
        values[i - 1] + (values[i] - values[i - 1]) * w
    }
}
