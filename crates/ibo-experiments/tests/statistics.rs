//! The statistics against scipy (fixture from `tools/reference/experiment_stats_fixture.py`,
//! scipy 1.15.3; the file names its versions).

use ibo_experiments::stats::{mann_whitney_u, summarize, t_cdf, t_quantile, welch_t_test};
use serde_json::Value;

fn fixture() -> Value {
    let text = include_str!("fixtures/stats.json");
    serde_json::from_str(text).unwrap()
}

fn f(v: &Value, key: &str) -> f64 {
    v[key].as_f64().unwrap_or_else(|| panic!("{key} in {v}"))
}

fn floats(v: &Value) -> Vec<f64> {
    v.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect()
}

/// scipy's `t.ppf` is itself accurate to about 1e-10 relative (compare its 12.706204736432
/// with the exact tan(0.475 pi) = 12.706204736175 at df = 1), hence the tolerance.
#[test]
fn t_quantiles_match_scipy() {
    let fx = fixture();
    for case in fx["t_quantiles"].as_array().unwrap() {
        let (p, df, expected) = (f(case, "p"), f(case, "df"), f(case, "value"));
        let got = t_quantile(p, df);
        assert!(
            (got - expected).abs() < 1e-9 * expected.abs(),
            "p {p} df {df}: {got} vs {expected}"
        );
    }
}

#[test]
fn t_cdf_matches_scipy() {
    let fx = fixture();
    for case in fx["t_cdf"].as_array().unwrap() {
        let (t, df, expected) = (f(case, "t"), f(case, "df"), f(case, "value"));
        let got = t_cdf(t, df);
        assert!((got - expected).abs() < 1e-12, "t {t} df {df}: {got} vs {expected}");
    }
}

/// Welch's t-test, Mann-Whitney U (asymptotic, tie and continuity corrections) and the
/// summary against `scipy.stats.ttest_ind(equal_var=False)`, `mannwhitneyu(method=
/// "asymptotic")` and `t.ppf`, including samples with many ties at a ceiling.
#[test]
fn two_sample_tests_match_scipy() {
    let fx = fixture();
    for case in fx["tests"].as_array().unwrap() {
        let (a, b) = (floats(&case["a"]), floats(&case["b"]));
        let welch = welch_t_test(&a, &b).unwrap();
        assert!((welch.statistic - f(case, "welch_t")).abs() < 1e-10, "{case}");
        assert!((welch.p_value - f(case, "welch_p")).abs() < 1e-9, "{} vs {case}", welch.p_value);
        let mwu = mann_whitney_u(&a, &b).unwrap();
        assert!((mwu.statistic - f(case, "mwu_u")).abs() < 1e-9, "{case}");
        assert!((mwu.p_value - f(case, "mwu_p")).abs() < 1e-9, "{} vs {case}", mwu.p_value);
        let s = summarize(&a).unwrap();
        assert!((s.mean - f(case, "mean_a")).abs() < 1e-10);
        assert!((s.sd - f(case, "sd_a")).abs() < 1e-10);
        assert!((s.median - f(case, "median_a")).abs() < 1e-12);
        assert!((s.ci_half_width - f(case, "ci_half_width_a")).abs() < 1e-8);
    }
}
