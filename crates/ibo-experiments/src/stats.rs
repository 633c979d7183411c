//! Statistics of the report: summaries with t-based 95 % confidence intervals, Welch's t-test
//! and the Mann-Whitney U test.
//!
//! The Student-t distribution is computed exactly (to ~1e-12) through the regularized
//! incomplete beta function, `P(|T| > t) = I_{df/(df+t^2)}(df/2, 1/2)`, evaluated by its
//! continued fraction (modified Lentz), so CIs and p-values need no tables and work for the
//! non-integer degrees of freedom of Welch's test. The tests check it against closed forms
//! (df = 1 is Cauchy, df = 2 has `F(t) = 1/2 + t / (2 sqrt(2 + t^2))`) and against scipy
//! (`tools/reference/experiment_stats_fixture.py`).

use crate::error::{Error, Result};
use ibo_core::normal;

/// Mean, spread and 95 % confidence interval of a sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Summary {
    /// Sample size.
    pub n: usize,
    /// Arithmetic mean.
    pub mean: f64,
    /// Sample standard deviation (divisor `n - 1`; 0 for `n = 1`).
    pub sd: f64,
    /// Median (mean of the two middle values for even `n`).
    pub median: f64,
    /// Half-width of the 95 % CI of the mean, `t(0.975, n - 1) sd / sqrt(n)`; infinite for
    /// `n = 1`.
    pub ci_half_width: f64,
}

/// Mean of a non-empty sample.
pub fn mean(values: &[f64]) -> f64 {
    values.iter().sum::<f64>() / values.len() as f64
}

/// Sample variance (divisor `n - 1`), 0 for one value.
pub fn variance(values: &[f64]) -> f64 {
    if values.len() < 2 {
        return 0.0;
    }
    let m = mean(values);
    values.iter().map(|v| (v - m).powi(2)).sum::<f64>() / (values.len() - 1) as f64
}

/// The `q`-quantile (`0 <= q <= 1`) with linear interpolation between order statistics
/// (Hyndman and Fan type 7, numpy's default).
pub fn quantile(values: &[f64], q: f64) -> f64 {
    let mut sorted = values.to_vec();
    sorted.sort_by(f64::total_cmp);
    let h = (sorted.len() - 1) as f64 * q.clamp(0.0, 1.0);
    let (lo, hi) = (h.floor() as usize, h.ceil() as usize);
    sorted[lo] + (h - lo as f64) * (sorted[hi] - sorted[lo])
}

/// Summary of a non-empty sample.
pub fn summarize(values: &[f64]) -> Result<Summary> {
    if values.is_empty() {
        return Err(Error::Statistics("a summary needs at least one value".into()));
    }
    let n = values.len();
    let sd = variance(values).sqrt();
    let ci_half_width = if n < 2 {
        f64::INFINITY
    } else {
        t_quantile(0.975, (n - 1) as f64) * sd / (n as f64).sqrt()
    };
    Ok(Summary { n, mean: mean(values), sd, median: quantile(values, 0.5), ci_half_width })
}

/// `ln Gamma(x)` for `x > 0`.
fn ln_gamma(x: f64) -> f64 {
    libm::lgamma(x)
}

/// Continued fraction of the incomplete beta function (modified Lentz), valid for
/// `x < (a + 1) / (a + b + 2)`.
fn beta_continued_fraction(a: f64, b: f64, x: f64) -> f64 {
    const TINY: f64 = 1e-300;
    let mut c = 1.0;
    let mut d = 1.0 - (a + b) * x / (a + 1.0);
    if d.abs() < TINY {
        d = TINY;
    }
    d = 1.0 / d;
    let mut result = d;
    for m in 1..=1000 {
        let m = m as f64;
        // Even step: d_{2m} = m (b - m) x / ((a + 2m - 1)(a + 2m)).
        let even = m * (b - m) * x / ((a + 2.0 * m - 1.0) * (a + 2.0 * m));
        d = 1.0 + even * d;
        d = if d.abs() < TINY { 1.0 / TINY } else { 1.0 / d };
        c = 1.0 + even / c;
        if c.abs() < TINY {
            c = TINY;
        }
        result *= d * c;
        // Odd step: d_{2m+1} = -(a + m)(a + b + m) x / ((a + 2m)(a + 2m + 1)).
        let odd = -(a + m) * (a + b + m) * x / ((a + 2.0 * m) * (a + 2.0 * m + 1.0));
        d = 1.0 + odd * d;
        d = if d.abs() < TINY { 1.0 / TINY } else { 1.0 / d };
        c = 1.0 + odd / c;
        if c.abs() < TINY {
            c = TINY;
        }
        let step = d * c;
        result *= step;
        if (step - 1.0).abs() < 1e-15 {
            break;
        }
    }
    result
}

/// The regularized incomplete beta function `I_x(a, b)` for `a, b > 0`, `0 <= x <= 1`.
pub fn incomplete_beta(a: f64, b: f64, x: f64) -> f64 {
    if x <= 0.0 {
        return 0.0;
    }
    if x >= 1.0 {
        return 1.0;
    }
    let log_front = ln_gamma(a + b) - ln_gamma(a) - ln_gamma(b) + a * x.ln() + b * (-x).ln_1p();
    if x < (a + 1.0) / (a + b + 2.0) {
        log_front.exp() * beta_continued_fraction(a, b, x) / a
    } else {
        1.0 - log_front.exp() * beta_continued_fraction(b, a, 1.0 - x) / b
    }
}

/// Two-sided tail `P(|T| >= |t|)` of Student's t with `df > 0` degrees of freedom.
pub fn t_two_sided(t: f64, df: f64) -> f64 {
    if t.is_nan() {
        return f64::NAN;
    }
    if t.is_infinite() {
        return 0.0;
    }
    incomplete_beta(0.5 * df, 0.5, df / (df + t * t))
}

/// The CDF of Student's t with `df > 0` degrees of freedom.
pub fn t_cdf(t: f64, df: f64) -> f64 {
    let tail = 0.5 * t_two_sided(t, df);
    if t > 0.0 {
        1.0 - tail
    } else {
        tail
    }
}

/// The `p`-quantile of Student's t (`0 < p < 1`, `df > 0`), by bisection on [`t_cdf`] to
/// machine precision.
pub fn t_quantile(p: f64, df: f64) -> f64 {
    if p < 0.5 {
        return -t_quantile(1.0 - p, df);
    }
    let mut hi = 1.0;
    while t_cdf(hi, df) < p && hi < 1e12 {
        hi *= 2.0;
    }
    let mut lo = 0.0;
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if t_cdf(mid, df) < p {
            lo = mid;
        } else {
            hi = mid;
        }
        if hi - lo <= 1e-14 * hi {
            break;
        }
    }
    0.5 * (lo + hi)
}

/// The result of a two-sample test.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TestResult {
    /// The statistic: Welch's t, or U of the first sample for Mann-Whitney.
    pub statistic: f64,
    /// Two-sided p-value (1 when the samples cannot be told apart, e.g. all values equal).
    pub p_value: f64,
}

/// Welch's unequal-variance t-test of `a` against `b` (each at least 2 values), two-sided:
/// `t = (mean_a - mean_b) / sqrt(s_a^2/n_a + s_b^2/n_b)` with the Welch-Satterthwaite degrees
/// of freedom. Equal constant samples give `t = 0, p = 1`.
pub fn welch_t_test(a: &[f64], b: &[f64]) -> Result<TestResult> {
    if a.len() < 2 || b.len() < 2 {
        return Err(Error::Statistics("Welch's t-test needs at least 2 values per sample".into()));
    }
    let (va, vb) = (variance(a) / a.len() as f64, variance(b) / b.len() as f64);
    let difference = mean(a) - mean(b);
    let se2 = va + vb;
    if se2 <= 0.0 {
        let p_value = if difference.abs() > 0.0 { 0.0 } else { 1.0 };
        let statistic =
            if difference.abs() > 0.0 { difference.signum() * f64::INFINITY } else { 0.0 };
        return Ok(TestResult { statistic, p_value });
    }
    let t = difference / se2.sqrt();
    let df = se2 * se2 / (va * va / (a.len() - 1) as f64 + vb * vb / (b.len() - 1) as f64);
    Ok(TestResult { statistic: t, p_value: t_two_sided(t, df) })
}

/// Equivalence by two one-sided tests (TOST, Schuirmann 1987) on Welch's t: the hypothesis
/// that `|mean_a - mean_b| >= margin` is rejected when both one-sided tests reject it. The
/// returned p is the larger of the two one-sided p-values; `p < alpha` means "equivalent within
/// `margin`". Each sample needs at least 2 values and `margin` must be > 0. Two constant samples
/// give p = 0 when their difference is inside the margin and 1 otherwise.
pub fn tost_welch(a: &[f64], b: &[f64], margin: f64) -> Result<f64> {
    if a.len() < 2 || b.len() < 2 {
        return Err(Error::Statistics(
            "an equivalence test needs at least 2 values per sample".into(),
        ));
    }
    if !(margin.is_finite() && margin > 0.0) {
        return Err(Error::Statistics(format!("the equivalence margin must be > 0, not {margin}")));
    }
    let (va, vb) = (variance(a) / a.len() as f64, variance(b) / b.len() as f64);
    let difference = mean(a) - mean(b);
    let se2 = va + vb;
    if se2 <= 0.0 {
        return Ok(if difference.abs() < margin { 0.0 } else { 1.0 });
    }
    let se = se2.sqrt();
    let df = se2 * se2 / (va * va / (a.len() - 1) as f64 + vb * vb / (b.len() - 1) as f64);
    let above_lower = 1.0 - t_cdf((difference + margin) / se, df);
    let below_upper = t_cdf((difference - margin) / se, df);
    Ok(above_lower.max(below_upper))
}

/// Mann-Whitney U test of `a` against `b`, two-sided, normal approximation with the tie
/// correction of the variance and a continuity correction of 1/2 (scipy's
/// `mannwhitneyu(a, b, method="asymptotic", use_continuity=True)`). `statistic` is
/// `U_a = R_a - n_a (n_a + 1) / 2` with `R_a` the sum of `a`'s mid-ranks in the pooled sample.
pub fn mann_whitney_u(a: &[f64], b: &[f64]) -> Result<TestResult> {
    if a.is_empty() || b.is_empty() {
        return Err(Error::Statistics(
            "the Mann-Whitney U test needs values in both samples".into(),
        ));
    }
    let (n1, n2) = (a.len() as f64, b.len() as f64);
    let mut pooled: Vec<(f64, bool)> =
        a.iter().map(|&v| (v, true)).chain(b.iter().map(|&v| (v, false))).collect();
    pooled.sort_by(|x, y| x.0.total_cmp(&y.0));
    let n = pooled.len();
    let mut rank_sum_a = 0.0;
    let mut tie_term = 0.0; // sum of (t^3 - t) over tie groups
    let mut i = 0;
    while i < n {
        let mut j = i;
        while j + 1 < n && pooled[j + 1].0.total_cmp(&pooled[i].0).is_eq() {
            j += 1;
        }
        let mid_rank = (i + j) as f64 / 2.0 + 1.0;
        let t = (j - i + 1) as f64;
        tie_term += t * t * t - t;
        rank_sum_a += pooled[i..=j].iter().filter(|(_, first)| *first).count() as f64 * mid_rank;
        i = j + 1;
    }
    let u = rank_sum_a - n1 * (n1 + 1.0) / 2.0;
    let total = n1 + n2;
    let variance = n1 * n2 / 12.0 * ((total + 1.0) - tie_term / (total * (total - 1.0)));
    if variance <= 0.0 {
        return Ok(TestResult { statistic: u, p_value: 1.0 });
    }
    let centred = u - n1 * n2 / 2.0;
    let z = ((centred.abs() - 0.5).max(0.0)) / variance.sqrt();
    Ok(TestResult { statistic: u, p_value: (2.0 * normal::sf(z)).min(1.0) })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// df = 1 is the Cauchy distribution, `F(t) = 1/2 + atan(t) / pi`; df = 2 has
    /// `F(t) = 1/2 + t / (2 sqrt(2 + t^2))`, so `t(0.975, 2) = 4.302652729911275`
    /// (solve `t / (2 sqrt(2 + t^2)) = 0.475`: `t^2 = 2 * 0.95^2 / (1 - 0.95^2)`).
    #[test]
    fn t_distribution_matches_closed_forms() {
        for t in [-30.0, -2.0, -0.3, 0.0, 0.7, 1.0, 5.0, 100.0] {
            let cauchy = 0.5 + f64::atan(t) / std::f64::consts::PI;
            assert!((t_cdf(t, 1.0) - cauchy).abs() < 1e-13, "t = {t}");
            let two = 0.5 + t / (2.0 * (2.0 + t * t).sqrt());
            assert!((t_cdf(t, 2.0) - two).abs() < 1e-13, "t = {t}");
        }
        let expected = (2.0 * 0.95f64.powi(2) / (1.0 - 0.95f64.powi(2))).sqrt();
        assert!((t_quantile(0.975, 2.0) - expected).abs() < 1e-10);
        // tan(pi (0.975 - 1/2)) = 12.706204736174698 for df = 1.
        let cauchy = (std::f64::consts::PI * 0.475).tan();
        assert!((t_quantile(0.975, 1.0) - cauchy).abs() < 1e-9);
        assert!((t_quantile(0.025, 1.0) + cauchy).abs() < 1e-9);
    }

    /// `I_x(1, 1) = x`, `I_x(a, 1) = x^a`, `I_x(1, b) = 1 - (1 - x)^b`.
    #[test]
    fn incomplete_beta_closed_forms() {
        for x in [0.0, 0.01, 0.3, 0.5, 0.77, 0.999, 1.0] {
            assert!((incomplete_beta(1.0, 1.0, x) - x).abs() < 1e-14);
            assert!((incomplete_beta(3.5, 1.0, x) - x.powf(3.5)).abs() < 1e-13);
            assert!((incomplete_beta(1.0, 2.5, x) - (1.0 - (1.0 - x).powf(2.5))).abs() < 1e-13);
        }
    }

    /// Values 1..=4: mean 2.5, median 2.5, sd sqrt(5/3), CI half-width t(0.975, 3) sd / 2
    /// with t(0.975, 3) = 3.182446305284263 (scipy.stats.t.ppf; 3.182 in printed tables).
    #[test]
    fn summary_of_one_to_four() {
        let s = summarize(&[4.0, 1.0, 3.0, 2.0]).unwrap();
        assert!((s.mean - 2.5).abs() < 1e-15 && (s.median - 2.5).abs() < 1e-15);
        assert!((s.sd - (5.0f64 / 3.0).sqrt()).abs() < 1e-15);
        let expected = 3.182446305284263 * (5.0f64 / 3.0).sqrt() / 2.0;
        assert!((s.ci_half_width - expected).abs() < 1e-9);
        assert!(summarize(&[1.0]).unwrap().ci_half_width.is_infinite());
        assert!(summarize(&[]).is_err());
        assert!((quantile(&[1.0, 2.0, 3.0, 4.0], 0.25) - 1.75).abs() < 1e-15);
    }

    /// Identical samples cannot be told apart; all-equal samples give p = 1 in both tests.
    #[test]
    fn degenerate_samples() {
        let a = [500.0; 5];
        assert!((welch_t_test(&a, &a).unwrap().p_value - 1.0).abs() < 1e-15);
        assert!((mann_whitney_u(&a, &a).unwrap().p_value - 1.0).abs() < 1e-15);
        assert!(welch_t_test(&[1.0], &a).is_err());
        let b = [400.0; 5];
        assert!(welch_t_test(&a, &b).unwrap().p_value < 1e-300);
    }

    /// U counts the pairs (a_i, b_j) with a_i > b_j (ties count 1/2): a = [1, 2], b = [2, 3]
    /// gives pairs (1,2) 0, (1,3) 0, (2,2) 1/2, (2,3) 0, so U = 0.5.
    #[test]
    fn u_counts_pairs() {
        let r = mann_whitney_u(&[1.0, 2.0], &[2.0, 3.0]).unwrap();
        assert!((r.statistic - 0.5).abs() < 1e-15);
    }

    /// TOST on Welch's t against scipy 1.x: `max(ttest_ind(a + d, b, equal_var=False,
    /// alternative="greater").pvalue, ttest_ind(a - d, b, equal_var=False,
    /// alternative="less").pvalue)` with d = 1.5 gives 0.07247156995928203 for these samples
    /// (the upper test decides; the lower one gives 0.009652837875392856).
    #[test]
    fn tost_matches_scipy() {
        let a: Vec<f64> =
            [10.0, 12.0, 9.0, 11.0, 13.0, 10.0, 12.0].iter().map(|v| v + 0.4).collect();
        let b = [11.0, 10.0, 12.0, 9.0, 10.0, 11.0, 13.0, 12.0];
        let p = tost_welch(&a, &b, 1.5).unwrap();
        assert!((p - 0.07247156995928203).abs() < 1e-10, "{p}");
        let swapped = tost_welch(&b, &a, 1.5).unwrap();
        assert!((swapped - p).abs() < 1e-12, "symmetric in the samples");
        assert!(tost_welch(&a, &b, 5.0).unwrap() < 0.01, "a wide margin: equivalent");
        assert!(tost_welch(&a, &b, 0.0).is_err());
        assert!(tost_welch(&a[..1], &b, 1.0).is_err());
        assert!(tost_welch(&[1.0, 1.0], &[1.5, 1.5], 1.0).unwrap() < 1e-12);
        assert!((tost_welch(&[1.0, 1.0], &[3.0, 3.0], 1.0).unwrap() - 1.0).abs() < 1e-12);
    }
}
