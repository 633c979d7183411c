//! Stationary covariance functions with one lengthscale per dimension (ARD).
//!
//! `k(x, x') = s2 * g(r)` with `r = sqrt(sum_i ((x_i - x'_i) / l_i)^2)`; the noise term of the
//! paper's eq. 2 (`sigma_y^2 delta_pq`) is added by the GP on the training diagonal.
//! The closed forms of the Matern family at half-integer nu are those of Rasmussen and
//! Williams, "Gaussian Processes for Machine Learning" (2006), eq. 4.17.

use crate::error::{Error, Result};
use crate::vector::exp_nonpositive;
use serde::{Deserialize, Serialize};
use std::str::FromStr;

const SQRT3: f64 = 1.732_050_807_568_877_2;
const SQRT5: f64 = 2.236_067_977_499_79;

/// The correlation profile `g(r)` of a stationary kernel.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Kernel {
    /// Matern nu = 1/2: `exp(-r)`.
    Matern12,
    /// Matern nu = 3/2 (the paper's choice): `(1 + sqrt3 r) exp(-sqrt3 r)`.
    #[default]
    Matern32,
    /// Matern nu = 5/2: `(1 + sqrt5 r + 5 r^2 / 3) exp(-sqrt5 r)`.
    Matern52,
    /// Squared exponential: `exp(-r^2 / 2)`.
    #[serde(rename = "se")]
    SquaredExponential,
}

impl Kernel {
    /// Names accepted by `FromStr`.
    pub const NAMES: &'static str = "matern12, matern32, matern52, se";

    /// Correlation `g(r)` at scaled distance `r >= 0`; `g(0) = 1`.
    #[inline]
    pub fn correlation(self, r: f64) -> f64 {
        match self {
            Kernel::Matern12 => exp_nonpositive(-r),
            Kernel::Matern32 => (1.0 + SQRT3 * r) * exp_nonpositive(-SQRT3 * r),
            Kernel::Matern52 => (1.0 + SQRT5 * r + 5.0 / 3.0 * r * r) * exp_nonpositive(-SQRT5 * r),
            Kernel::SquaredExponential => exp_nonpositive(-0.5 * r * r),
        }
    }

    /// `g'(r) / r`, the factor shared by all derivatives with respect to inputs and
    /// lengthscales (`dr/dz` always carries a `1/r`). Finite at `r = 0` for every kernel but
    /// Matern 1/2, where it is singular; there we return 0, which is the correct limit of every
    /// product it appears in (`(x_i - x'_i)^2 / r -> 0`), and the kernel is not differentiable
    /// in the inputs at coincident points anyway.
    #[inline]
    pub fn derivative_over_r(self, r: f64) -> f64 {
        match self {
            Kernel::Matern12 => {
                if r > 0.0 {
                    -exp_nonpositive(-r) / r
                } else {
                    0.0
                }
            }
            Kernel::Matern32 => -3.0 * exp_nonpositive(-SQRT3 * r),
            Kernel::Matern52 => -5.0 / 3.0 * (1.0 + SQRT5 * r) * exp_nonpositive(-SQRT5 * r),
            Kernel::SquaredExponential => -exp_nonpositive(-0.5 * r * r),
        }
    }

    /// Both [`Kernel::correlation`] and [`Kernel::derivative_over_r`], sharing the exponential.
    #[inline]
    pub fn correlation_and_derivative(self, r: f64) -> (f64, f64) {
        match self {
            Kernel::Matern12 => {
                let e = exp_nonpositive(-r);
                (e, if r > 0.0 { -e / r } else { 0.0 })
            }
            Kernel::Matern32 => {
                let e = exp_nonpositive(-SQRT3 * r);
                ((1.0 + SQRT3 * r) * e, -3.0 * e)
            }
            Kernel::Matern52 => {
                let e = exp_nonpositive(-SQRT5 * r);
                ((1.0 + SQRT5 * r + 5.0 / 3.0 * r * r) * e, -5.0 / 3.0 * (1.0 + SQRT5 * r) * e)
            }
            Kernel::SquaredExponential => {
                let e = exp_nonpositive(-0.5 * r * r);
                (e, -e)
            }
        }
    }
}

impl FromStr for Kernel {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        match s.to_ascii_lowercase().replace(['-', '_', '.', '/'], "").as_str() {
            "matern12" | "matern05" | "exponential" => Ok(Kernel::Matern12),
            "matern32" | "matern15" | "matern" => Ok(Kernel::Matern32),
            "matern52" | "matern25" => Ok(Kernel::Matern52),
            "se" | "rbf" | "squaredexponential" | "sqexp" => Ok(Kernel::SquaredExponential),
            _ => Err(Error::Unknown {
                kind: "kernel",
                name: s.to_string(),
                allowed: Kernel::NAMES.to_string(),
            }),
        }
    }
}

impl std::fmt::Display for Kernel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Kernel::Matern12 => "matern12",
            Kernel::Matern32 => "matern32",
            Kernel::Matern52 => "matern52",
            Kernel::SquaredExponential => "se",
        })
    }
}

/// Hyperparameters in natural units: lengthscales in unit-cube coordinates, variances in
/// standardized output units.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Hyperparameters {
    /// One lengthscale per input dimension, `> 0`.
    pub lengthscales: Vec<f64>,
    /// Signal variance `s2 > 0`.
    pub signal_variance: f64,
    /// Noise variance `sigma_y^2 > 0` added to the training diagonal.
    pub noise_variance: f64,
}

impl Hyperparameters {
    /// Log-space vector `[log l_1, .., log l_d, log s2, log sigma_y^2]`.
    pub fn to_log(&self) -> Vec<f64> {
        let mut v: Vec<f64> = self.lengthscales.iter().map(|l| l.ln()).collect();
        v.push(self.signal_variance.ln());
        v.push(self.noise_variance.ln());
        v
    }

    /// Inverse of [`Hyperparameters::to_log`].
    pub fn from_log(theta: &[f64]) -> Self {
        let d = theta.len() - 2;
        Self {
            lengthscales: theta[..d].iter().map(|t| t.exp()).collect(),
            signal_variance: theta[d].exp(),
            noise_variance: theta[d + 1].exp(),
        }
    }
}

/// Kernel matrix `K(A, B)` (row-major `m x n`, without noise) between the rows of `a`
/// (`m x d`) and `b` (`n x d`), both in the unit cube.
pub fn cross_covariance(
    kernel: Kernel,
    hyper: &Hyperparameters,
    a: &[f64],
    b: &[f64],
    d: usize,
) -> Vec<f64> {
    let inv_l: Vec<f64> = hyper.lengthscales.iter().map(|l| 1.0 / l).collect();
    let m = a.len() / d;
    let n = b.len() / d;
    let mut out = vec![0.0; m * n];
    for i in 0..m {
        let ai = &a[i * d..(i + 1) * d];
        for j in 0..n {
            let bj = &b[j * d..(j + 1) * d];
            out[i * n + j] =
                hyper.signal_variance * kernel.correlation(scaled_distance(ai, bj, &inv_l));
        }
    }
    out
}

/// `r = sqrt(sum ((a_i - b_i) / l_i)^2)` given the inverse lengthscales.
#[inline]
pub fn scaled_distance(a: &[f64], b: &[f64], inv_lengthscales: &[f64]) -> f64 {
    let mut s = 0.0;
    for ((x, y), il) in a.iter().zip(b).zip(inv_lengthscales) {
        let t = (x - y) * il;
        s += t * t;
    }
    s.sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// g(0) = 1 for all, and the closed forms at r = 1: Matern 1/2 e^-1, Matern 3/2
    /// (1 + sqrt3) e^-sqrt3, Matern 5/2 (1 + sqrt5 + 5/3) e^-sqrt5, SE e^-1/2.
    #[test]
    fn closed_forms() {
        for k in [Kernel::Matern12, Kernel::Matern32, Kernel::Matern52, Kernel::SquaredExponential]
        {
            assert!((k.correlation(0.0) - 1.0).abs() < 1e-15);
        }
        let e = std::f64::consts::E;
        assert!((Kernel::Matern12.correlation(1.0) - 1.0 / e).abs() < 1e-15);
        assert!((Kernel::Matern32.correlation(1.0) - (1.0 + SQRT3) * (-SQRT3).exp()).abs() < 1e-15);
        assert!(
            (Kernel::Matern52.correlation(1.0) - (1.0 + SQRT5 + 5.0 / 3.0) * (-SQRT5).exp()).abs()
                < 1e-15
        );
        assert!((Kernel::SquaredExponential.correlation(1.0) - (-0.5f64).exp()).abs() < 1e-15);
    }

    /// derivative_over_r * r matches a central finite difference of g.
    #[test]
    fn derivative_matches_finite_difference() {
        for k in [Kernel::Matern12, Kernel::Matern32, Kernel::Matern52, Kernel::SquaredExponential]
        {
            for &r in &[0.05, 0.3, 1.0, 2.5] {
                let h = 1e-6;
                let fd = (k.correlation(r + h) - k.correlation(r - h)) / (2.0 * h);
                let an = k.derivative_over_r(r) * r;
                assert!((fd - an).abs() < 1e-8, "{k}: r={r} fd={fd} an={an}");
                let (g, dg) = k.correlation_and_derivative(r);
                assert!((g - k.correlation(r)).abs() < 1e-15);
                assert!((dg - k.derivative_over_r(r)).abs() < 1e-15);
            }
        }
    }

    #[test]
    fn parses_names() {
        assert_eq!("matern32".parse::<Kernel>().unwrap(), Kernel::Matern32);
        assert_eq!("Matern-5/2".parse::<Kernel>().unwrap(), Kernel::Matern52);
        assert_eq!("rbf".parse::<Kernel>().unwrap(), Kernel::SquaredExponential);
        assert!("cosine".parse::<Kernel>().is_err());
    }

    #[test]
    fn log_round_trip() {
        let h = Hyperparameters {
            lengthscales: vec![0.3, 2.0],
            signal_variance: 1.5,
            noise_variance: 1e-4,
        };
        let back = Hyperparameters::from_log(&h.to_log());
        for (a, b) in h.lengthscales.iter().zip(&back.lengthscales) {
            assert!((a - b).abs() < 1e-14);
        }
        assert!((back.noise_variance - 1e-4).abs() < 1e-18);
    }
}
