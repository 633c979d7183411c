//! The GP's innermost loops (distances, kernel values, the lengthscale gradient's sums),
//! compiled for the widest vectors the CPU has: AVX-512, AVX2, or the x86-64 baseline (SSE2),
//! chosen at run time; other architectures get the portable loop.
//!
//! Every variant is the same Rust code, so it performs the same IEEE operations in the same
//! order: Rust never fuses a multiply and an add on its own, and `sqrt` is correctly rounded in
//! every instruction set. The results are therefore bit for bit the same on every machine,
//! which keeps save -> load -> ask identical when a session moves between computers.
//!
//! The exponential is our own ([`exp_nonpositive`]) rather than the C library's: a call into
//! libm cannot be vectorized, and with it the kernel values took a sixth of a long run's time
//! (`crates/ibo-core/examples/long_run.rs` under `perf`).

use crate::kernel::Kernel;

/// `e^x` for `x <= 0` (every argument the kernels pass), within 2 units in the last place of
/// the correctly rounded value for `-700 <= x <= 0`, and 0 below -700 (where `e^x < 1e-304`:
/// no kernel value that small changes a covariance matrix whose diagonal is at least the
/// noise floor). NaN stays NaN. Branch-free, so that loops over it vectorize.
///
/// Range reduction `x = k ln 2 + r` with `|r| <= ln 2 / 2` (Cody and Waite's two-part `ln 2`,
/// the split of fdlibm's `e_exp.c`), then the Taylor series of `e^r` to degree 13 (remainder
/// below `0.35^14 / 14! < 5e-18`), then `2^k` built in the exponent bits.
#[inline(always)]
pub fn exp_nonpositive(x: f64) -> f64 {
    debug_assert!(x.is_nan() || x <= 0.0, "exp_nonpositive({x}) takes x <= 0");
    // ln 2 = LN2_HI + LN2_LO, the high part with 32 trailing zero bits so that k LN2_HI is
    // exact (the bit patterns of fdlibm's e_exp.c).
    const LN2_HI: f64 = f64::from_bits(0x3fe6_2e42_fee0_0000);
    const LN2_LO: f64 = f64::from_bits(0x3dea_39ef_3579_3c76);
    // 1.5 * 2^52: adding it rounds to an integer that then sits in the low mantissa bits.
    const SHIFT: f64 = 6_755_399_441_055_744.0;
    let xc = x.clamp(-700.0, 0.0);
    let shifted = xc * std::f64::consts::LOG2_E + SHIFT;
    let k = shifted - SHIFT;
    let r = (xc - k * LN2_HI) - k * LN2_LO;
    let mut p = 1.0 / 6_227_020_800.0;
    p = p * r + 1.0 / 479_001_600.0;
    p = p * r + 1.0 / 39_916_800.0;
    p = p * r + 1.0 / 3_628_800.0;
    p = p * r + 1.0 / 362_880.0;
    p = p * r + 1.0 / 40_320.0;
    p = p * r + 1.0 / 5_040.0;
    p = p * r + 1.0 / 720.0;
    p = p * r + 1.0 / 120.0;
    p = p * r + 1.0 / 24.0;
    p = p * r + 1.0 / 6.0;
    p = p * r + 0.5;
    p = p * r + 1.0;
    p = p * r + 1.0;
    // The low 12 bits of `shifted` hold k (k >= -1010 here), so adding the exponent bias and
    // shifting them into the exponent field gives 2^k.
    let two_k = f64::from_bits(shifted.to_bits().wrapping_add(1023) << 52);
    let value = p * two_k;
    if x >= -700.0 {
        value
    } else if x < -700.0 {
        0.0
    } else {
        x
    }
}

/// Generates, from one `#[inline(always)]` body, the function `$name` that runs it compiled
/// for AVX-512 or AVX2 when the CPU has them, and as is otherwise.
macro_rules! vectorized {
    ($(#[$doc:meta])* pub fn $name:ident($($arg:ident: $ty:ty),*) $(-> $ret:ty)? => $body:ident) => {
        $(#[$doc])*
        pub fn $name($($arg: $ty),*) $(-> $ret)? {
            #[cfg(target_arch = "x86_64")]
            {
                #[target_feature(enable = "avx512f")]
                unsafe fn avx512($($arg: $ty),*) $(-> $ret)? {
                    $body($($arg),*)
                }
                #[target_feature(enable = "avx2")]
                unsafe fn avx2($($arg: $ty),*) $(-> $ret)? {
                    $body($($arg),*)
                }
                if std::arch::is_x86_feature_detected!("avx512f") {
                    // SAFETY: the CPU has the instructions the variant was compiled for.
                    return unsafe { avx512($($arg),*) };
                }
                if std::arch::is_x86_feature_detected!("avx2") {
                    // SAFETY: as above.
                    return unsafe { avx2($($arg),*) };
                }
            }
            $body($($arg),*)
        }
    };
}

vectorized! {
    /// `out[j] += sum_t ((point[t] - columns[t][j]) inv_lengthscales[t])^2` for every `j` of
    /// `out` (the columns may be longer): squared scaled distances from `point` to the points
    /// held by coordinate in `columns`, summed over `t` in order, as `kernel::scaled_distance`
    /// does. `out` starts at zero for plain distances.
    pub fn add_squared_distances(
        columns: &[Vec<f64>],
        point: &[f64],
        inv_lengthscales: &[f64],
        out: &mut [f64]
    ) => add_squared_distances_body
}

#[inline(always)]
fn add_squared_distances_body(
    columns: &[Vec<f64>],
    point: &[f64],
    inv_lengthscales: &[f64],
    out: &mut [f64],
) {
    let n = out.len();
    for ((column, &c), &il) in columns.iter().zip(point).zip(inv_lengthscales) {
        for (s, &v) in out.iter_mut().zip(&column[..n]) {
            let u = (c - v) * il;
            *s += u * u;
        }
    }
}

vectorized! {
    /// Turns squared scaled distances into covariances in place:
    /// `values[j] = signal_variance * g(sqrt(values[j]))`.
    pub fn covariances_from_squared(kernel: Kernel, signal_variance: f64, values: &mut [f64])
        => covariances_body
}

#[inline(always)]
fn covariances_body(kernel: Kernel, signal_variance: f64, values: &mut [f64]) {
    // One loop per kernel, so that the kernel's branch is taken outside the loop.
    #[inline(always)]
    fn each(values: &mut [f64], s2: f64, g: impl Fn(f64) -> f64) {
        for v in values.iter_mut() {
            *v = s2 * g(v.sqrt());
        }
    }
    match kernel {
        Kernel::Matern12 => each(values, signal_variance, |r| Kernel::Matern12.correlation(r)),
        Kernel::Matern32 => each(values, signal_variance, |r| Kernel::Matern32.correlation(r)),
        Kernel::Matern52 => each(values, signal_variance, |r| Kernel::Matern52.correlation(r)),
        Kernel::SquaredExponential => {
            each(values, signal_variance, |r| Kernel::SquaredExponential.correlation(r))
        }
    }
}

vectorized! {
    /// Turns squared scaled distances into covariances and kernel derivatives in place:
    /// `values[j] = signal_variance * g(r_j)` and `derivatives[j] = g'(r_j) / r_j`
    /// (see `Kernel::derivative_over_r`) with `r_j = sqrt(values[j])`.
    pub fn covariances_and_derivatives_from_squared(
        kernel: Kernel,
        signal_variance: f64,
        values: &mut [f64],
        derivatives: &mut [f64]
    ) => covariances_and_derivatives_body
}

#[inline(always)]
fn covariances_and_derivatives_body(
    kernel: Kernel,
    signal_variance: f64,
    values: &mut [f64],
    derivatives: &mut [f64],
) {
    #[inline(always)]
    fn each(values: &mut [f64], derivatives: &mut [f64], s2: f64, g: impl Fn(f64) -> (f64, f64)) {
        for (v, d) in values.iter_mut().zip(derivatives.iter_mut()) {
            let (value, derivative) = g(v.sqrt());
            *v = s2 * value;
            *d = derivative;
        }
    }
    let (v, d, s2) = (values, derivatives, signal_variance);
    match kernel {
        Kernel::Matern12 => each(v, d, s2, |r| Kernel::Matern12.correlation_and_derivative(r)),
        Kernel::Matern32 => each(v, d, s2, |r| Kernel::Matern32.correlation_and_derivative(r)),
        Kernel::Matern52 => each(v, d, s2, |r| Kernel::Matern52.correlation_and_derivative(r)),
        Kernel::SquaredExponential => {
            each(v, d, s2, |r| Kernel::SquaredExponential.correlation_and_derivative(r))
        }
    }
}

vectorized! {
    /// `sum_j weights[j] ((x - column[j]) inv_lengthscale)^2` over the `j` of `weights`, in
    /// four interleaved partial sums (so that it vectorizes), added as `(s0 + s1) + (s2 + s3)`.
    pub fn weighted_squared_offsets(
        weights: &[f64],
        column: &[f64],
        x: f64,
        inv_lengthscale: f64
    ) -> f64 => weighted_squared_offsets_body
}

#[inline(always)]
fn weighted_squared_offsets_body(
    weights: &[f64],
    column: &[f64],
    x: f64,
    inv_lengthscale: f64,
) -> f64 {
    let n = weights.len();
    let (weights, column) = (weights, &column[..n]);
    let whole = n - n % 4;
    let mut acc = [0.0; 4];
    for (w4, v4) in weights[..whole].chunks_exact(4).zip(column[..whole].chunks_exact(4)) {
        for l in 0..4 {
            let u = (x - v4[l]) * inv_lengthscale;
            acc[l] += w4[l] * u * u;
        }
    }
    for (w, v) in weights[whole..].iter().zip(&column[whole..]) {
        let u = (x - v) * inv_lengthscale;
        acc[0] += w * u * u;
    }
    (acc[0] + acc[1]) + (acc[2] + acc[3])
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Against the C library's `exp` (glibc's is correctly rounded in all but rare cases): at
    /// most 2 units in the last place over a fine grid of [-700, 0] and at special points; 1 at
    /// 0; `1/e` at -1 (the constant `std::f64::consts::E`); 0 below -700; NaN stays NaN.
    #[test]
    fn exponential_matches_the_c_library() {
        let mut worst = 0.0f64;
        let grid = (0..=700_000).map(|i| -(i as f64) * 1e-3);
        let special = [-0.0, -1e-300, -1e-17, -1e-9, -0.5 * std::f64::consts::LN_2, -1.0];
        for x in grid.chain(special) {
            let (ours, libm) = (exp_nonpositive(x), x.exp());
            worst = worst.max((ours - libm).abs() / libm);
        }
        assert!(worst <= 2.0 * f64::EPSILON, "largest relative error {worst:e}");
        assert_eq!(exp_nonpositive(0.0).to_bits(), 1f64.to_bits());
        assert!((exp_nonpositive(-1.0) - 1.0 / std::f64::consts::E).abs() <= f64::EPSILON);
        assert_eq!(exp_nonpositive(-700.5).to_bits(), 0f64.to_bits());
        assert_eq!(exp_nonpositive(f64::NEG_INFINITY).to_bits(), 0f64.to_bits());
        assert!(exp_nonpositive(f64::NAN).is_nan());
    }

    /// The dispatched loops give bit for bit the portable loop's results (on a machine with
    /// AVX-512 or AVX2 this compares two instruction sets), for lengths that leave every
    /// remainder of the four-way sums.
    #[test]
    fn every_variant_gives_the_portable_results() {
        let mut rng = crate::rng::Rng::seed_from_u64(4);
        for n in [0, 1, 3, 4, 5, 17, 64] {
            let dim = 3;
            let columns: Vec<Vec<f64>> =
                (0..dim).map(|_| (0..n + 2).map(|_| rng.uniform()).collect()).collect();
            let point: Vec<f64> = (0..dim).map(|_| rng.uniform()).collect();
            let inv_l = [2.0, 0.7, 11.0];
            let (mut fast, mut plain) = (vec![0.0; n], vec![0.0; n]);
            add_squared_distances(&columns, &point, &inv_l, &mut fast);
            add_squared_distances_body(&columns, &point, &inv_l, &mut plain);
            assert_eq!(bits(&fast), bits(&plain));
            for kernel in
                [Kernel::Matern12, Kernel::Matern32, Kernel::Matern52, Kernel::SquaredExponential]
            {
                let (mut a, mut b) = (fast.clone(), plain.clone());
                covariances_from_squared(kernel, 1.3, &mut a);
                covariances_body(kernel, 1.3, &mut b);
                assert_eq!(bits(&a), bits(&b));
                let (mut a, mut b) = (fast.clone(), plain.clone());
                let (mut da, mut db) = (vec![0.0; n], vec![0.0; n]);
                covariances_and_derivatives_from_squared(kernel, 1.3, &mut a, &mut da);
                covariances_and_derivatives_body(kernel, 1.3, &mut b, &mut db);
                assert_eq!(bits(&a), bits(&b));
                assert_eq!(bits(&da), bits(&db));
            }
            let weights: Vec<f64> = (0..n).map(|_| rng.normal()).collect();
            let fast = weighted_squared_offsets(&weights, &columns[1], 0.4, 3.0);
            let plain = weighted_squared_offsets_body(&weights, &columns[1], 0.4, 3.0);
            assert_eq!(fast.to_bits(), plain.to_bits());
            let direct: f64 =
                weights.iter().zip(&columns[1]).map(|(w, v)| w * ((0.4 - v) * 3.0).powi(2)).sum();
            assert!((fast - direct).abs() <= 1e-12 * (1.0 + direct.abs()));
        }
    }

    fn bits(v: &[f64]) -> Vec<u64> {
        v.iter().map(|x| x.to_bits()).collect()
    }
}
