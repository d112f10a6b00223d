//! The analysis statistics against SciPy: `tests/data/scipy_stats.json`, written once by
//! `tools/scipy_reference.py` (SciPy's shapiro, ttest_1samp, ttest_ind with equal_var True/False, TOST from
//! scipy.stats.t, pearsonr, numpy.interp). `cargo test -p gait-optimizer --test analysis_scipy -- --nocapture`
//! prints the worst absolute difference per quantity.

use std::collections::BTreeMap;
use std::path::PathBuf;

use gait_optimizer::analysis::{
    AnalysisError, Variance, mean_sd, normalize_cycle, pearson, rmse, shapiro_wilk,
    t_test_one_sample, t_test_two_sample, tost_one_sample, tost_two_sample,
};
use serde_json::Value;

/// t, df, W and the statistics computed by the same formulas: the agreement asked for.
const TOL_T: f64 = 1e-10;
/// p values from the t distribution (statrs' regularized incomplete beta vs cephes').
const TOL_P: f64 = 1e-10;
/// Shapiro–Wilk p (Royston's approximation; the same algorithm in both, so far tighter in practice).
const TOL_SW_P: f64 = 1e-6;
/// Shapiro–Wilk W.
const TOL_SW_W: f64 = 1e-10;

fn data() -> Value {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/scipy_stats.json");
    let text = std::fs::read_to_string(&path).expect("tests/data/scipy_stats.json");
    serde_json::from_str(&text).expect("valid JSON")
}

fn samples(d: &Value) -> BTreeMap<String, Vec<f64>> {
    d["samples"]
        .as_object()
        .expect("samples")
        .iter()
        .map(|(k, v)| (k.clone(), floats(v)))
        .collect()
}

fn floats(v: &Value) -> Vec<f64> {
    v.as_array()
        .expect("array")
        .iter()
        .map(|x| x.as_f64().expect("number"))
        .collect()
}

fn num(v: &Value, key: &str) -> f64 {
    v[key]
        .as_f64()
        .unwrap_or_else(|| panic!("number `{key}` in {v}"))
}

fn text<'a>(v: &'a Value, key: &str) -> &'a str {
    v[key].as_str().expect("string")
}

/// Worst |Δ| per quantity, printed at the end of each test.
#[derive(Default)]
struct Worst(BTreeMap<&'static str, (f64, String)>);

impl Worst {
    fn check(&mut self, what: &'static str, case: &str, got: f64, want: f64, tol: f64) {
        let d = if got == want { 0.0 } else { (got - want).abs() };
        assert!(
            d <= tol,
            "{what} {case}: rust {got:e} vs scipy {want:e} (|Δ| = {d:e} > {tol:e})"
        );
        let e = self.0.entry(what).or_insert((0.0, String::new()));
        if d > e.0 || e.1.is_empty() {
            *e = (d, case.to_string());
        }
    }

    fn print(&self, title: &str) {
        println!("{title}: worst |Δ| vs SciPy");
        for (what, (d, case)) in &self.0 {
            println!("  {what:<24} {d:.3e}  ({case})");
        }
    }
}

#[test]
fn describe_matches_numpy() {
    let d = data();
    let s = samples(&d);
    let mut w = Worst::default();
    for c in d["describe"].as_array().expect("describe") {
        let name = text(c, "sample");
        let m = mean_sd(&s[name]).expect("mean_sd");
        w.check(
            "mean",
            name,
            m.mean,
            num(c, "mean"),
            1e-12 * m.mean.abs().max(1.0),
        );
        match (m.sd, c["sd"].as_f64()) {
            (Some(a), Some(b)) => w.check("sd (n-1)", name, a, b, 1e-12 * b.max(1.0)),
            (None, None) => {}
            (a, b) => panic!("{name}: sd {a:?} vs {b:?}"),
        }
    }
    w.print("mean, SD");
}

#[test]
fn shapiro_wilk_matches_scipy() {
    let d = data();
    let s = samples(&d);
    let mut w = Worst::default();
    let cases = d["shapiro"].as_array().expect("shapiro");
    assert!(cases.len() >= 10);
    for c in cases {
        let name = text(c, "sample");
        let r = shapiro_wilk(&s[name]).expect("shapiro_wilk");
        assert_eq!(r.n, s[name].len());
        w.check("Shapiro-Wilk W", name, r.w, num(c, "w"), TOL_SW_W);
        w.check("Shapiro-Wilk p", name, r.p, num(c, "p"), TOL_SW_P);
    }
    w.print("Shapiro-Wilk");
}

#[test]
fn one_sample_t_test_matches_scipy() {
    let d = data();
    let s = samples(&d);
    let mut w = Worst::default();
    for c in d["ttest_1samp"].as_array().expect("ttest_1samp") {
        let name = text(c, "sample");
        let mu = num(c, "popmean");
        let case = format!("{name} vs {mu}");
        let r = t_test_one_sample(&s[name], mu).expect("t-test");
        w.check(
            "t",
            &case,
            r.t,
            num(c, "t"),
            TOL_T * num(c, "t").abs().max(1.0),
        );
        w.check("df", &case, r.df, num(c, "df"), 0.0);
        w.check("p", &case, r.p, num(c, "p"), TOL_P);
    }
    w.print("one-sample t-test");
}

#[test]
fn two_sample_t_tests_match_scipy() {
    let d = data();
    let s = samples(&d);
    let mut w = Worst::default();
    let mut seen = [false; 2];
    for c in d["ttest_ind"].as_array().expect("ttest_ind") {
        let (a, b) = (text(c, "a"), text(c, "b"));
        let equal_var = c["equal_var"].as_bool().expect("equal_var");
        seen[usize::from(equal_var)] = true;
        let variance = if equal_var {
            Variance::Pooled
        } else {
            Variance::Welch
        };
        let case = format!("{a} vs {b} {variance:?}");
        let r = t_test_two_sample(&s[a], &s[b], variance).expect("t-test");
        let (what_t, what_p, what_df) = if equal_var {
            ("t (Student)", "p (Student)", "df (Student)")
        } else {
            ("t (Welch)", "p (Welch)", "df (Welch)")
        };
        w.check(
            what_t,
            &case,
            r.t,
            num(c, "t"),
            TOL_T * num(c, "t").abs().max(1.0),
        );
        w.check(what_df, &case, r.df, num(c, "df"), TOL_T * num(c, "df"));
        w.check(what_p, &case, r.p, num(c, "p"), TOL_P);
    }
    assert!(seen[0] && seen[1], "both Student and Welch cases");
    w.print("two-sample t-tests");
}

fn check_tost(w: &mut Worst, case: &str, r: &gait_optimizer::analysis::Tost, c: &Value) {
    for (what, got, key) in [
        ("TOST difference", r.difference, "difference"),
        ("TOST se", r.standard_error, "se"),
        ("TOST df", r.df, "df"),
        ("TOST t_lower", r.t_lower, "t_lower"),
        ("TOST t_upper", r.t_upper, "t_upper"),
    ] {
        let want = num(c, key);
        w.check(what, case, got, want, TOL_T * want.abs().max(1.0));
    }
    w.check("TOST p_lower", case, r.p_lower, num(c, "p_lower"), TOL_P);
    w.check("TOST p_upper", case, r.p_upper, num(c, "p_upper"), TOL_P);
    w.check("TOST p", case, r.p, num(c, "p"), TOL_P);
    // The confidence interval needs the t quantile (statrs' inverse incomplete beta vs cephes).
    w.check("TOST ci_low", case, r.ci_low, num(c, "ci_low"), 1e-8);
    w.check("TOST ci_high", case, r.ci_high, num(c, "ci_high"), 1e-8);
    assert_eq!(
        r.equivalent,
        c["equivalent"].as_bool().expect("equivalent"),
        "{case} verdict"
    );
    assert_eq!(
        r.equivalent,
        r.ci_low > -r.margin && r.ci_high < r.margin,
        "{case}: TOST verdict = CI inside the margin"
    );
}

#[test]
fn tost_matches_scipy() {
    let d = data();
    let s = samples(&d);
    let mut w = Worst::default();
    let mut verdicts = [0usize; 2];
    for c in d["tost_1samp"].as_array().expect("tost_1samp") {
        let name = text(c, "sample");
        let (mu, margin, alpha) = (num(c, "reference"), num(c, "margin"), num(c, "alpha"));
        let case = format!("{name} vs {mu} ±{margin}");
        let r = tost_one_sample(&s[name], mu, margin, alpha).expect("tost");
        check_tost(&mut w, &case, &r, c);
        verdicts[usize::from(r.equivalent)] += 1;
    }
    for c in d["tost_ind"].as_array().expect("tost_ind") {
        let (a, b) = (text(c, "a"), text(c, "b"));
        let variance = if c["equal_var"].as_bool().expect("equal_var") {
            Variance::Pooled
        } else {
            Variance::Welch
        };
        let (margin, alpha) = (num(c, "margin"), num(c, "alpha"));
        let case = format!("{a} vs {b} {variance:?} ±{margin}");
        let r = tost_two_sample(&s[a], &s[b], variance, margin, alpha).expect("tost");
        check_tost(&mut w, &case, &r, c);
        verdicts[usize::from(r.equivalent)] += 1;
    }
    assert!(
        verdicts[0] > 0 && verdicts[1] > 0,
        "cases of both verdicts: {verdicts:?}"
    );
    w.print("TOST");
}

#[test]
fn pearson_and_rmse_match_scipy() {
    let d = data();
    let mut w = Worst::default();
    for (i, c) in d["pearson"].as_array().expect("pearson").iter().enumerate() {
        let (x, y) = (floats(&c["x"]), floats(&c["y"]));
        let case = format!("curve pair {i}");
        w.check(
            "Pearson r",
            &case,
            pearson(&x, &y).expect("r"),
            num(c, "r"),
            1e-12,
        );
        w.check(
            "RMSE",
            &case,
            rmse(&x, &y).expect("rmse"),
            num(c, "rmse"),
            1e-12,
        );
    }
    w.print("curve agreement");
}

#[test]
fn cycle_normalization_matches_numpy_interp() {
    let d = data();
    let mut w = Worst::default();
    let interp = &d["interp"];
    let (times, values) = (floats(&interp["times"]), floats(&interp["values"]));
    for c in interp["cases"].as_array().expect("cases") {
        let (t0, t1) = (num(c, "t_start"), num(c, "t_end"));
        let case = format!("[{t0}, {t1}]");
        let got = normalize_cycle(&times, &values, t0, t1).expect("normalize");
        let want = floats(&c["knots"]);
        assert_eq!(got.len(), want.len());
        for (g, e) in got.iter().zip(&want) {
            w.check("normalized knot", &case, *g, *e, 1e-10);
        }
    }
    w.print("cycle normalization");
}

#[test]
fn edge_cases_are_errors_not_panics() {
    // Shapiro–Wilk needs n ≥ 3 and a non-zero range.
    assert!(matches!(
        shapiro_wilk(&[1.0, 2.0]),
        Err(AnalysisError::TooFewValues {
            needed: 3,
            given: 2,
            ..
        })
    ));
    assert!(matches!(
        shapiro_wilk(&[]),
        Err(AnalysisError::TooFewValues { given: 0, .. })
    ));
    assert!(matches!(
        shapiro_wilk(&[4.0; 9]),
        Err(AnalysisError::ZeroRange { .. })
    ));
    assert!(matches!(
        shapiro_wilk(&[1.0, f64::NAN, 3.0, 4.0]),
        Err(AnalysisError::NonFinite { index: 1, .. })
    ));
    assert!(matches!(
        shapiro_wilk(&vec![1.0; 5001]),
        Err(AnalysisError::TooManyValues { max: 5000, .. })
    ));
    // Zero variance: Δ ≠ 0 → t = ±∞, p = 0 (SciPy's answer); Δ = 0 → 0/0 is an error (SciPy: NaN).
    let r = t_test_one_sample(&[2.0, 2.0, 2.0], 1.0).expect("defined");
    assert_eq!(r.t, f64::INFINITY);
    assert_eq!(r.p, 0.0);
    let r = t_test_one_sample(&[2.0, 2.0, 2.0], 3.0).expect("defined");
    assert_eq!(r.t, f64::NEG_INFINITY);
    assert_eq!(r.p, 0.0);
    assert!(matches!(
        t_test_one_sample(&[2.0, 2.0, 2.0], 2.0),
        Err(AnalysisError::ZeroVariance { .. })
    ));
    assert!(matches!(
        t_test_two_sample(&[1.0, 1.0], &[1.0, 1.0], Variance::Welch),
        Err(AnalysisError::ZeroVariance { .. })
    ));
    let r = t_test_two_sample(&[1.0, 1.0], &[3.0, 3.0], Variance::Welch).expect("defined");
    assert_eq!((r.t, r.p, r.df), (f64::NEG_INFINITY, 0.0, 2.0));
    // One group constant is fine (Welch df = n − 1 of the other group).
    let r = t_test_two_sample(&[1.0, 2.0, 4.0], &[0.0, 0.0], Variance::Welch).expect("defined");
    assert!((r.df - 2.0).abs() < 1e-12 && r.p > 0.0 && r.p < 1.0);
    // TOST with zero variance: a mean strictly inside the margin is equivalent with p = 0.
    let r = tost_one_sample(&[24.0; 9], 23.0, 5.0, 0.05).expect("defined");
    assert!(r.equivalent && r.p == 0.0);
    let r = tost_one_sample(&[24.0; 9], 10.0, 5.0, 0.05).expect("defined");
    assert!(!r.equivalent && r.p == 1.0);
    assert!(matches!(
        tost_one_sample(&[24.0; 9], 19.0, 5.0, 0.05),
        Err(AnalysisError::ZeroVariance { .. })
    ));
    // Sizes and parameters.
    assert!(matches!(
        t_test_one_sample(&[1.0], 0.0),
        Err(AnalysisError::TooFewValues { needed: 2, .. })
    ));
    assert!(matches!(
        t_test_two_sample(&[1.0, 2.0], &[1.0], Variance::Welch),
        Err(AnalysisError::TooFewValues { needed: 2, .. })
    ));
    assert!(matches!(
        t_test_two_sample(&[1.0], &[1.0], Variance::Pooled),
        Err(AnalysisError::TooFewValues { needed: 3, .. })
    ));
    assert!(t_test_two_sample(&[1.0, 2.0], &[1.0], Variance::Pooled).is_ok());
    assert!(matches!(
        tost_one_sample(&[1.0, 2.0], 0.0, 0.0, 0.05),
        Err(AnalysisError::InvalidParameter { .. })
    ));
    assert!(matches!(
        tost_one_sample(&[1.0, 2.0], 0.0, 1.0, 0.7),
        Err(AnalysisError::InvalidParameter { .. })
    ));
    assert!(matches!(
        t_test_one_sample(&[1.0, 2.0], f64::NAN),
        Err(AnalysisError::InvalidParameter { .. })
    ));
    assert!(matches!(
        t_test_one_sample(&[1.0, f64::INFINITY], 0.0),
        Err(AnalysisError::NonFinite { index: 1, .. })
    ));
}
