//! Cycle normalization round trips, ROM / peaks / mean ± SD, curve agreement, the report's ROM comparison and
//! the mass-normalized kinetics helpers.

use std::f64::consts::PI;

use gait_optimizer::analysis::{
    ALPHA, AnalysisError, CYCLE_POINTS, Joint, ROM_EQUIVALENCE_MARGIN_DEG, STANDARD_GRAVITY, Side,
    compare_rom, curve_agreement, cycle_percent, force_in_body_weights, forces_in_body_weights,
    mean_sd, mean_sd_curves, normalize_cycle, normalize_cycle_to, paper_rom, pearson,
    range_of_motion, resample_linear, rmse, summarize_curve, summarize_group, t_test_one_sample,
    torque_per_kg, torques_per_kg, tost_one_sample,
};

fn sampled(f: impl Fn(f64) -> f64, t0: f64, h: f64, n: usize) -> (Vec<f64>, Vec<f64>) {
    let t: Vec<f64> = (0..n).map(|i| t0 + h * i as f64).collect();
    let v = t.iter().map(|&t| f(t)).collect();
    (t, v)
}

#[test]
fn knots_are_0_to_100_percent() {
    let p = cycle_percent();
    assert_eq!(p.len(), CYCLE_POINTS);
    assert_eq!((p[0], p[50], p[100]), (0.0, 50.0, 100.0));
}

#[test]
fn analytic_curve_is_resampled_within_the_interpolation_bound() {
    // f(t) = 10 sin(2πt) + 3t², 200 Hz; events off the sample grid.
    let f = |t: f64| 10.0 * (2.0 * PI * t).sin() + 3.0 * t * t;
    let h = 0.005;
    let (t, v) = sampled(f, 0.0, h, 401);
    let (t0, t1) = (0.2373, 1.2511);
    let c = normalize_cycle(&t, &v, t0, t1).expect("normalize");
    assert_eq!(c.len(), CYCLE_POINTS);
    // Linear interpolation error ≤ h²/8 · max|f''|, max|f''| ≤ 10·(2π)² + 6.
    let bound = h * h / 8.0 * (10.0 * 4.0 * PI * PI + 6.0);
    for (k, &ck) in c.iter().enumerate() {
        let tk = t0 + (t1 - t0) * k as f64 / 100.0;
        assert!((ck - f(tk)).abs() <= bound, "knot {k}: {ck} vs {}", f(tk));
    }
    // A linear signal is reproduced exactly (to rounding).
    let g = |t: f64| 4.0 - 2.5 * t;
    let (t, v) = sampled(g, 0.0, h, 401);
    let c = normalize_cycle(&t, &v, t0, t1).expect("normalize");
    for (k, &ck) in c.iter().enumerate() {
        let tk = t0 + (t1 - t0) * k as f64 / 100.0;
        assert!((ck - g(tk)).abs() < 1e-12);
    }
    // Other knot counts.
    let c = normalize_cycle_to(&t, &v, t0, t1, 11).expect("11 knots");
    assert_eq!(c.len(), 11);
    assert!((c[10] - g(t1)).abs() < 1e-12);
}

#[test]
fn one_period_keeps_the_sampled_values_at_the_knots() {
    let period = 1.02;
    let f = |t: f64| 30.0 * (2.0 * PI * t / period).sin() + 5.0 * (4.0 * PI * t / period).cos();
    for per_period in [100usize, 200] {
        let h = period / per_period as f64;
        let (t, v) = sampled(f, 0.0, h, 3 * per_period + 1);
        let start = 37;
        let (t0, t1) = (t[start], t[start + per_period]);
        let c = normalize_cycle(&t, &v, t0, t1).expect("normalize");
        let step = per_period / 100;
        for (k, &ck) in c.iter().enumerate() {
            assert!(
                (ck - v[start + k * step]).abs() < 1e-12,
                "{per_period}/period, knot {k}: {ck} vs {}",
                v[start + k * step]
            );
        }
        assert!((c[0] - c[100]).abs() < 1e-12, "periodic: p0 = p100");
        // The next period gives the same curve.
        let c2 = normalize_cycle(&t, &v, t[start + per_period], t[start + 2 * per_period])
            .expect("next period");
        for (a, b) in c.iter().zip(&c2) {
            assert!((a - b).abs() < 1e-10);
        }
    }
}

#[test]
fn normalization_rejects_bad_input() {
    let t = [0.0, 0.1, 0.2, 0.3];
    let v = [1.0, 2.0, 3.0, 4.0];
    assert!(normalize_cycle(&t, &v, 0.0, 0.3).is_ok());
    // Event times rounded just past the samples are accepted; a real gap is not.
    assert!(normalize_cycle(&t, &v, -1e-12, 0.3 + 1e-12).is_ok());
    assert!(matches!(
        normalize_cycle(&t, &v, 0.0, 0.31),
        Err(AnalysisError::OutOfRange { .. })
    ));
    assert!(matches!(
        normalize_cycle(&t, &v, 0.2, 0.1),
        Err(AnalysisError::InvalidParameter { .. })
    ));
    assert!(matches!(
        normalize_cycle(&t, &v[..3], 0.0, 0.2),
        Err(AnalysisError::LengthMismatch { .. })
    ));
    assert!(matches!(
        normalize_cycle(&[0.0, 0.2, 0.1, 0.3], &v, 0.0, 0.3),
        Err(AnalysisError::NotIncreasing { index: 2, .. })
    ));
    assert!(matches!(
        normalize_cycle(&[0.0, 0.1, 0.1, 0.3], &v, 0.0, 0.3),
        Err(AnalysisError::NotIncreasing { index: 2, .. })
    ));
    assert!(matches!(
        normalize_cycle(&t, &[1.0, f64::NAN, 3.0, 4.0], 0.0, 0.3),
        Err(AnalysisError::NonFinite { index: 1, .. })
    ));
    assert!(matches!(
        normalize_cycle(&[0.0], &[1.0], 0.0, 0.0),
        Err(AnalysisError::InvalidParameter { .. })
    ));
    assert!(matches!(
        normalize_cycle(&[0.0], &[1.0], 0.0, 1.0),
        Err(AnalysisError::TooFewValues { .. })
    ));
    assert!(matches!(
        normalize_cycle_to(&t, &v, 0.0, 0.3, 1),
        Err(AnalysisError::InvalidParameter { .. })
    ));
    assert_eq!(
        resample_linear(&t, &v, &[0.05, 0.3]).expect("resample"),
        [1.5, 4.0]
    );
    assert!(matches!(
        resample_linear(&t, &v, &[0.4]),
        Err(AnalysisError::OutOfRange { .. })
    ));
}

#[test]
fn rom_and_peaks_of_a_known_curve() {
    // cos over one cycle: max 1 at 0 %, min −1 at 50 %.
    let c: Vec<f64> = (0..CYCLE_POINTS)
        .map(|k| (2.0 * PI * k as f64 / 100.0).cos())
        .collect();
    let s = summarize_curve(&c).expect("summary");
    assert_eq!((s.max.value, s.max.percent), (1.0, 0.0));
    assert!((s.min.value + 1.0).abs() < 1e-15 && s.min.percent == 50.0);
    assert!((s.rom - 2.0).abs() < 1e-15);
    assert_eq!(range_of_motion(&c).expect("rom"), s.rom);
    // Knee-like: negative = flexion, the peak flexion is the minimum.
    let knee: Vec<f64> = (0..CYCLE_POINTS)
        .map(|k| -60.0 * (-((k as f64 - 72.0) / 10.0).powi(2)).exp())
        .collect();
    let s = summarize_curve(&knee).expect("summary");
    assert_eq!((s.min.value, s.min.percent), (-60.0, 72.0));
    assert!(matches!(
        summarize_curve(&[1.0]),
        Err(AnalysisError::TooFewValues { .. })
    ));
    assert!(matches!(
        range_of_motion(&[]),
        Err(AnalysisError::TooFewValues { .. })
    ));
}

#[test]
fn mean_and_sample_sd() {
    let m = mean_sd(&[1.0, 2.0, 3.0, 4.0]).expect("mean_sd");
    assert_eq!((m.mean, m.n), (2.5, 4));
    assert!((m.sd.expect("sd") - (5.0f64 / 3.0).sqrt()).abs() < 1e-15);
    // Large offsets do not cancel (two-pass).
    let m = mean_sd(&[1e9 + 1.0, 1e9 + 2.0, 1e9 + 3.0]).expect("mean_sd");
    assert!((m.sd.expect("sd") - 1.0).abs() < 1e-9);
    let m = mean_sd(&[7.0]).expect("one value");
    assert_eq!((m.mean, m.sd), (7.0, None));
    assert!(matches!(
        mean_sd(&[]),
        Err(AnalysisError::TooFewValues { .. })
    ));

    let curves = vec![vec![0.0, 1.0, 2.0], vec![2.0, 3.0, 6.0]];
    let b = mean_sd_curves(&curves).expect("band");
    assert_eq!(b.mean, [1.0, 2.0, 4.0]);
    let sd = b.sd.expect("sd");
    assert!((sd[0] - 2f64.sqrt()).abs() < 1e-15 && (sd[2] - 8f64.sqrt()).abs() < 1e-15);
    assert_eq!(mean_sd_curves(&curves[..1]).expect("one").sd, None);
    assert!(matches!(
        mean_sd_curves(&[vec![1.0, 2.0], vec![1.0]]),
        Err(AnalysisError::LengthMismatch { .. })
    ));
    assert!(matches!(
        mean_sd_curves::<Vec<f64>>(&[]),
        Err(AnalysisError::TooFewValues { .. })
    ));
}

#[test]
fn group_summary_of_shifted_cycles() {
    // Nine subjects: the same shape, amplitudes 50..58 and peaks shifted by 0..8 %.
    let curves: Vec<Vec<f64>> = (0..9)
        .map(|s| {
            (0..CYCLE_POINTS)
                .map(|k| {
                    let a = 50.0 + s as f64;
                    a * (-((k as f64 - 60.0 - s as f64) / 8.0).powi(2)).exp()
                })
                .collect()
        })
        .collect();
    let g = summarize_group(&curves).expect("group");
    assert_eq!(g.curves.len(), 9);
    assert_eq!(g.band.n, 9);
    assert!((g.max_value.mean - 54.0).abs() < 1e-12);
    assert!((g.max_percent.mean - 64.0).abs() < 1e-12);
    let sd = (7.5f64).sqrt(); // SD of 0..8 with n − 1
    assert!((g.max_percent.sd.expect("sd") - sd).abs() < 1e-12);
    assert!((g.max_value.sd.expect("sd") - sd).abs() < 1e-12);
    assert!((g.rom.mean - 54.0).abs() < 1e-9, "min ≈ 0 at 0 %");
}

#[test]
fn curve_agreement_cases() {
    let x: Vec<f64> = (0..CYCLE_POINTS).map(|k| (k as f64 / 10.0).sin()).collect();
    let a = curve_agreement(&x, &x).expect("same");
    assert_eq!((a.rmse, a.bias), (0.0, 0.0));
    assert!((a.pearson - 1.0).abs() < 1e-15);
    let shifted: Vec<f64> = x.iter().map(|v| v + 3.0).collect();
    let a = curve_agreement(&shifted, &x).expect("shifted");
    assert!((a.rmse - 3.0).abs() < 1e-12 && (a.bias - 3.0).abs() < 1e-12);
    assert!((a.pearson - 1.0).abs() < 1e-12, "an offset keeps r = 1");
    let neg: Vec<f64> = x.iter().map(|v| -2.0 * v + 1.0).collect();
    assert!((pearson(&neg, &x).expect("r") + 1.0).abs() < 1e-12);
    assert!(matches!(
        pearson(&[1.0; 5], &x[..5]),
        Err(AnalysisError::ZeroVariance { .. })
    ));
    assert!(matches!(
        rmse(&x, &x[..10]),
        Err(AnalysisError::LengthMismatch { .. })
    ));
    assert!(matches!(
        rmse(&[], &[]),
        Err(AnalysisError::TooFewValues { .. })
    ));
}

#[test]
fn rom_comparison_is_the_one_sample_test_and_tost() {
    let sim = [57.2, 61.8, 55.4, 63.1, 58.9, 60.2, 56.7, 62.5, 59.3];
    let reference = paper_rom(Joint::HipFlexion, Side::Right).reference_deg;
    let c = compare_rom(&sim, reference, ROM_EQUIVALENCE_MARGIN_DEG, ALPHA).expect("compare");
    assert_eq!(c.t_test, t_test_one_sample(&sim, reference).expect("t"));
    assert_eq!(
        c.tost,
        tost_one_sample(&sim, reference, ROM_EQUIVALENCE_MARGIN_DEG, ALPHA).expect("tost")
    );
    assert_eq!(c.simulated.n, 9);
    assert!(c.normality.expect("n = 9").normal_at(ALPHA));
    // Mean 59.46 vs 54: clearly different, and not within ±5°.
    assert!(c.significantly_different() && !c.equivalent());
    // Against 59 it is not different and is equivalent: "not different" and "identical" are distinct claims.
    let c = compare_rom(&sim, 59.0, ROM_EQUIVALENCE_MARGIN_DEG, ALPHA).expect("compare");
    assert!(!c.significantly_different() && c.equivalent());
    // Two simulated subjects: no Shapiro–Wilk, the tests still run.
    let c = compare_rom(&sim[..2], 59.0, ROM_EQUIVALENCE_MARGIN_DEG, ALPHA).expect("n = 2");
    assert!(c.normality.is_none());
}

#[test]
fn kinetics_per_kg_and_body_weight() {
    assert_eq!(torque_per_kg(75.0, 75.0).expect("1"), 1.0);
    assert_eq!(
        torques_per_kg(&[-150.0, 0.0, 300.0], 75.0).expect("curve"),
        [-2.0, 0.0, 4.0]
    );
    let bw = force_in_body_weights(75.0 * STANDARD_GRAVITY, 75.0, STANDARD_GRAVITY).expect("1 BW");
    assert!((bw - 1.0).abs() < 1e-15);
    let f = forces_in_body_weights(&[0.0, 820.0], 72.6, 9.81).expect("curve");
    assert!((f[1] - 820.0 / (72.6 * 9.81)).abs() < 1e-15);
    for mass in [0.0, -70.0, f64::NAN, f64::INFINITY] {
        assert!(matches!(
            torque_per_kg(10.0, mass),
            Err(AnalysisError::InvalidParameter { .. })
        ));
        assert!(matches!(
            force_in_body_weights(10.0, mass, STANDARD_GRAVITY),
            Err(AnalysisError::InvalidParameter { .. })
        ));
    }
    assert!(matches!(
        force_in_body_weights(10.0, 70.0, 0.0),
        Err(AnalysisError::InvalidParameter { .. })
    ));
    assert!(matches!(
        torques_per_kg(&[1.0, f64::NAN], 70.0),
        Err(AnalysisError::NonFinite { index: 1, .. })
    ));
}
