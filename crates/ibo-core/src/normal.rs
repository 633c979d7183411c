//! The standard normal distribution: density, distribution function and quantile, accurate in
//! the tails (the acquisition functions and the truncated-normal proposal need all three).

use std::f64::consts::{FRAC_1_SQRT_2, PI};

/// `1 / sqrt(2 pi)`.
pub const INV_SQRT_2PI: f64 = 0.398_942_280_401_432_7;
/// `ln(2 pi) / 2`.
pub const LN_SQRT_2PI: f64 = 0.918_938_533_204_672_8;

/// Density `phi(z)`.
pub fn pdf(z: f64) -> f64 {
    INV_SQRT_2PI * (-0.5 * z * z).exp()
}

/// Distribution function `Phi(z) = erfc(-z / sqrt 2) / 2`; relative accuracy is kept far into
/// the lower tail because `erfc` does not cancel there.
pub fn cdf(z: f64) -> f64 {
    0.5 * libm::erfc(-z * FRAC_1_SQRT_2)
}

/// Upper tail `1 - Phi(z)`, accurate for large positive `z`.
pub fn sf(z: f64) -> f64 {
    0.5 * libm::erfc(z * FRAC_1_SQRT_2)
}

/// Scaled complementary error function `erfcx(x) = exp(x^2) erfc(x)` for `x >= 0`.
/// Below 26 it is the product (erfc has not underflowed there); above, the asymptotic series
/// `1/(x sqrt pi) (1 - 1/(2x^2) + 3/(4x^4) - 15/(8x^6) + 105/(16x^8))`, whose next term is below
/// 1e-14 relative at x = 26.
pub fn erfcx(x: f64) -> f64 {
    debug_assert!(x >= 0.0);
    if x < 26.0 {
        (x * x).exp() * libm::erfc(x)
    } else {
        let t = 1.0 / (2.0 * x * x);
        let series = 1.0 - t + 3.0 * t * t - 15.0 * t.powi(3) + 105.0 * t.powi(4);
        series / (x * PI.sqrt())
    }
}

/// Quantile `Phi^-1(p)` for `p` in (0, 1): Acklam's rational approximation (relative error
/// 1.15e-9) refined by one Halley step against [`cdf`]/[`sf`], which brings it to full double
/// precision. Returns -inf at 0 and +inf at 1, NaN outside [0, 1].
pub fn quantile(p: f64) -> f64 {
    if p.is_nan() || !(0.0..=1.0).contains(&p) {
        return f64::NAN;
    }
    if p <= 0.0 {
        return f64::NEG_INFINITY;
    }
    if p >= 1.0 {
        return f64::INFINITY;
    }
    // Coefficients of P. J. Acklam's algorithm (2003).
    const A: [f64; 6] = [
        -3.969_683_028_665_376e1,
        2.209_460_984_245_205e2,
        -2.759_285_104_469_687e2,
        1.383_577_518_672_69e2,
        -3.066_479_806_614_716e1,
        2.506_628_277_459_239,
    ];
    const B: [f64; 5] = [
        -5.447_609_879_822_406e1,
        1.615_858_368_580_409e2,
        -1.556_989_798_598_866e2,
        6.680_131_188_771_972e1,
        -1.328_068_155_288_572e1,
    ];
    const C: [f64; 6] = [
        -7.784_894_002_430_293e-3,
        -3.223_964_580_411_365e-1,
        -2.400_758_277_161_838,
        -2.549_732_539_343_734,
        4.374_664_141_464_968,
        2.938_163_982_698_783,
    ];
    const D: [f64; 4] = [
        7.784_695_709_041_462e-3,
        3.224_671_290_700_398e-1,
        2.445_134_137_142_996,
        3.754_408_661_907_416,
    ];
    const P_LOW: f64 = 0.02425;
    let tail = |q: f64| {
        let r = (-2.0 * q.ln()).sqrt();
        (((((C[0] * r + C[1]) * r + C[2]) * r + C[3]) * r + C[4]) * r + C[5])
            / ((((D[0] * r + D[1]) * r + D[2]) * r + D[3]) * r + 1.0)
    };
    let mut x = if p < P_LOW {
        tail(p)
    } else if p <= 1.0 - P_LOW {
        let q = p - 0.5;
        let r = q * q;
        (((((A[0] * r + A[1]) * r + A[2]) * r + A[3]) * r + A[4]) * r + A[5]) * q
            / (((((B[0] * r + B[1]) * r + B[2]) * r + B[3]) * r + B[4]) * r + 1.0)
    } else {
        -tail(1.0 - p)
    };
    // One Halley step; in the upper half use the upper tail so that 1 - p does not lose digits.
    let e = if x <= 0.0 { cdf(x) - p } else { (1.0 - p) - sf(x) };
    let u = e * (2.0 * PI).sqrt() * (0.5 * x * x).exp();
    if u.is_finite() {
        x -= u / (1.0 + 0.5 * x * u);
    }
    x
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Reference values from the standard normal table (e.g. Abramowitz and Stegun 26.2) and
    /// scipy.stats.norm: Phi(1.96) = 0.9750021048517795, Phi(-5) = 2.866515718791939e-07,
    /// Phi(-30) = 4.906713927148187e-198.
    #[test]
    fn cdf_reference_values() {
        assert!((cdf(0.0) - 0.5).abs() < 1e-16);
        assert!((cdf(1.96) - 0.975_002_104_851_779_5).abs() < 1e-15);
        assert!((cdf(-5.0) / 2.866_515_718_791_939e-7 - 1.0).abs() < 1e-13);
        assert!((cdf(-30.0) / 4.906_713_927_148_187e-198 - 1.0).abs() < 1e-12);
        assert!((sf(5.0) / 2.866_515_718_791_939e-7 - 1.0).abs() < 1e-13);
    }

    /// Phi^-1(0.975) = 1.959963984540054 (tables); the quantile inverts the cdf everywhere.
    #[test]
    fn quantile_inverts_cdf() {
        assert!((quantile(0.975) - 1.959_963_984_540_054).abs() < 1e-14);
        assert!((quantile(0.5)).abs() < 1e-16);
        // Upper-half points only to z = 2.5: above, p = Phi(z) itself has lost the digits of 1 - p.
        for &z in &[-37.0, -20.0, -8.0, -3.0, -1.0, -0.1, 0.3, 1.0, 2.5] {
            let p = cdf(z);
            let back = quantile(p);
            assert!((back - z).abs() < 1e-9 * z.abs().max(1.0), "z={z}, back={back}");
        }
        // Deep upper tail by symmetry: Phi^-1(1 - sf(z)) is -Phi^-1(sf(z)).
        assert!((quantile(sf(6.0)) + 6.0).abs() < 1e-9);
        assert!(quantile(0.0).is_infinite() && quantile(1.0).is_infinite());
        assert!(quantile(1.5).is_nan());
    }

    /// erfcx(x) = exp(x^2) erfc(x); at large x it tends to 1/(x sqrt(pi)); both branches agree at
    /// the switch point.
    #[test]
    fn erfcx_branches_agree() {
        let below = (25.999_f64 * 25.999).exp() * libm::erfc(25.999);
        let above = erfcx(26.0);
        assert!((below / above - 1.0).abs() < 1e-4);
        assert!((erfcx(1e6) * 1e6 * PI.sqrt() - 1.0).abs() < 1e-11);
        assert!((erfcx(0.0) - 1.0).abs() < 1e-16);
    }
}
