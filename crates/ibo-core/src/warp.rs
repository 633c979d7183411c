//! The map between told values (user units and sign) and the GP's targets: standardization,
//! orientation (larger is better) and, optionally, a Yeo-Johnson power transform fitted to the
//! values by maximum likelihood, which makes skewed returns (a few very bad episodes beside many
//! similar good ones) look Gaussian to the model.
//!
//! Yeo and Johnson (2000), "A new family of power transformations to improve normality or
//! symmetry", Biometrika 87(4), 954-959: the transform `psi(lambda, t)` and the profile
//! log-likelihood of `lambda` used here.

use serde::{Deserialize, Serialize};
use std::str::FromStr;

use crate::error::{Error, Result};

/// A transform of the standardized, maximization-oriented values before the GP sees them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum OutputWarping {
    /// Standardization only (mean 0, standard deviation 1): the paper's model.
    #[default]
    None,
    /// Standardization, then the Yeo-Johnson transform whose `lambda` in `[0, 2]` maximizes the
    /// likelihood of the values under a normal model, then standardization again. Refitted
    /// whenever the values change. `lambda = 1` is the identity; above 1 the bad tail is
    /// compressed (`lambda = 2` takes its logarithm), below 1 the good tail. On `[0, 2]` the
    /// transform maps the reals onto the reals, so every prediction maps back.
    YeoJohnson,
}

impl OutputWarping {
    /// Names accepted by `FromStr`.
    pub const NAMES: &'static str = "none, yeo-johnson";
}

impl FromStr for OutputWarping {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        match s {
            "none" => Ok(Self::None),
            "yeo-johnson" => Ok(Self::YeoJohnson),
            _ => Err(Error::Unknown {
                kind: "output warping",
                name: s.to_string(),
                allowed: Self::NAMES.to_string(),
            }),
        }
    }
}

/// The search interval of `lambda`: where the transform is a bijection of the reals.
const LAMBDA_RANGE: (f64, f64) = (0.0, 2.0);

/// Values fewer than this are only standardized: a power is not identifiable from two points.
const MIN_VALUES_TO_WARP: usize = 3;

/// `psi(lambda, t)` of Yeo and Johnson (2000), eq. (2.1).
pub fn yeo_johnson(lambda: f64, t: f64) -> f64 {
    if t >= 0.0 {
        if lambda.abs() < 1e-12 {
            t.ln_1p()
        } else {
            (lambda * t.ln_1p()).exp_m1() / lambda
        }
    } else {
        let p = 2.0 - lambda;
        if p.abs() < 1e-12 {
            -(-t).ln_1p()
        } else {
            -(p * (-t).ln_1p()).exp_m1() / p
        }
    }
}

/// The inverse of [`yeo_johnson`] in `t`, for `lambda` in `[0, 2]` (where `psi` maps the reals
/// onto the reals).
pub fn yeo_johnson_inverse(lambda: f64, z: f64) -> f64 {
    if z >= 0.0 {
        if lambda.abs() < 1e-12 {
            z.exp_m1()
        } else {
            ((lambda * z).ln_1p() / lambda).exp_m1()
        }
    } else {
        let p = 2.0 - lambda;
        if p.abs() < 1e-12 {
            -(-z).exp_m1()
        } else {
            -((-p * z).ln_1p() / p).exp_m1()
        }
    }
}

/// `d t / d z` of [`yeo_johnson_inverse`] at `z`.
fn yeo_johnson_inverse_slope(lambda: f64, z: f64) -> f64 {
    if z >= 0.0 {
        if lambda.abs() < 1e-12 {
            z.exp()
        } else {
            ((1.0 / lambda - 1.0) * (lambda * z).ln_1p()).exp()
        }
    } else {
        let p = 2.0 - lambda;
        if p.abs() < 1e-12 {
            (-z).exp()
        } else {
            ((1.0 / p - 1.0) * (-p * z).ln_1p()).exp()
        }
    }
}

/// Mean and population variance.
fn moments(values: &[f64]) -> (f64, f64) {
    let n = values.len() as f64;
    let mean = values.iter().sum::<f64>() / n;
    let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n;
    (mean, var)
}

/// `psi(lambda, t)` of every value.
fn transformed(lambda: f64, values: &[f64]) -> Vec<f64> {
    values.iter().map(|&t| yeo_johnson(lambda, t)).collect()
}

/// The sum of `log |d psi / d t| / (lambda - 1)` over the values, which does not depend on
/// `lambda`.
fn log_jacobian(values: &[f64]) -> f64 {
    values.iter().map(|&t| t.signum() * t.abs().ln_1p()).sum()
}

/// [`yeo_johnson_log_likelihood`] with the values' [`log_jacobian`] given.
fn log_likelihood_with(lambda: f64, values: &[f64], jacobian: f64) -> f64 {
    let (_, var) = moments(&transformed(lambda, values));
    -0.5 * values.len() as f64 * var.ln() + (lambda - 1.0) * jacobian
}

/// The profile log-likelihood of `lambda` (Yeo and Johnson 2000, section 3): the normal
/// log-likelihood of the transformed values at their own mean and variance plus the log
/// Jacobian of the transform, constants dropped.
pub fn yeo_johnson_log_likelihood(lambda: f64, values: &[f64]) -> f64 {
    log_likelihood_with(lambda, values, log_jacobian(values))
}

/// The `lambda` in `[0, 2]` that maximizes [`yeo_johnson_log_likelihood`], by golden-section
/// search (to 1e-9). The likelihood is unimodal in `lambda` for the data seen here; where it is
/// not, this finds a local maximum, which is still a valid transform.
pub fn fit_yeo_johnson(values: &[f64]) -> f64 {
    let jacobian = log_jacobian(values);
    let f = |l: f64| log_likelihood_with(l, values, jacobian);
    let ratio = (5f64.sqrt() - 1.0) / 2.0;
    let (mut a, mut b) = LAMBDA_RANGE;
    let mut c = b - ratio * (b - a);
    let mut d = a + ratio * (b - a);
    let (mut fc, mut fd) = (f(c), f(d));
    while b - a > 1e-9 {
        if fc >= fd {
            b = d;
            d = c;
            fd = fc;
            c = b - ratio * (b - a);
            fc = f(c);
        } else {
            a = c;
            c = d;
            fc = fd;
            d = a + ratio * (b - a);
            fd = f(d);
        }
    }
    // The ends are candidates too: the optimum may lie on the boundary.
    let middle = 0.5 * (a + b);
    [LAMBDA_RANGE.0, middle, LAMBDA_RANGE.1]
        .into_iter()
        .map(|l| (l, f(l)))
        .fold((1.0, f64::NEG_INFINITY), |best, (l, v)| if v > best.1 { (l, v) } else { best })
        .0
}

/// How told values become the GP's targets and back: `t = sign (y - offset) / scale`, then,
/// with a warping, `g = (psi(lambda, t) - shift) / spread`; without one, `g = t`.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct OutputMap {
    sign: f64,
    offset: f64,
    scale: f64,
    /// `(lambda, shift, spread)` of the warping, if any.
    warp: Option<(f64, f64, f64)>,
}

impl OutputMap {
    /// The map fitted to `values` (user units) for an objective of orientation `sign` (+1:
    /// maximize).
    pub(crate) fn fit(values: &[f64], sign: f64, warping: OutputWarping) -> Self {
        let (offset, scale) = standardization(values);
        let mut map = Self { sign, offset, scale, warp: None };
        if warping == OutputWarping::YeoJohnson && values.len() >= MIN_VALUES_TO_WARP {
            let standardized: Vec<f64> = values.iter().map(|&y| map.standardize(y)).collect();
            if standardized.iter().any(|t| t.abs() > 1e-12) {
                let lambda = fit_yeo_johnson(&standardized);
                let (shift, var) = moments(&transformed(lambda, &standardized));
                if var > 0.0 && var.is_finite() {
                    map.warp = Some((lambda, shift, var.sqrt()));
                }
            }
        }
        map
    }

    /// The fitted Yeo-Johnson power, if the values are warped.
    pub(crate) fn power(&self) -> Option<f64> {
        self.warp.map(|(lambda, _, _)| lambda)
    }

    fn standardize(&self, y: f64) -> f64 {
        self.sign * (y - self.offset) / self.scale
    }

    /// The GP target of a told value.
    pub(crate) fn target(&self, y: f64) -> f64 {
        let t = self.standardize(y);
        match self.warp {
            None => t,
            Some((lambda, shift, spread)) => (yeo_johnson(lambda, t) - shift) / spread,
        }
    }

    /// The value (user units and sign) of a GP target: with a warping, the posterior mean maps
    /// to the posterior median of the objective.
    pub(crate) fn value(&self, g: f64) -> f64 {
        let t = match self.warp {
            None => g,
            Some((lambda, shift, spread)) => yeo_johnson_inverse(lambda, shift + spread * g),
        };
        self.offset + self.sign * self.scale * t
    }

    /// A standard deviation `sd` of the GP at target `g`, in user units: exact without a
    /// warping, to first order (the slope of the inverse transform at `g`) with one.
    pub(crate) fn spread(&self, g: f64, sd: f64) -> f64 {
        match self.warp {
            None => self.scale * sd,
            Some((lambda, shift, spread)) => {
                self.scale * spread * sd * yeo_johnson_inverse_slope(lambda, shift + spread * g)
            }
        }
    }
}

/// Standardization `(offset, scale)` of values: mean and (population) standard deviation, so
/// that the model sees the same targets whatever the objective's units. Values of any finite
/// magnitude work; a spread below 1e-12 of the values' magnitude counts as none and the
/// scale is that floor (relative to the values, so 1e-13-sized objectives are modelled as well
/// as 1-sized ones; all zeros give scale 1).
fn standardization(values: &[f64]) -> (f64, f64) {
    let n = values.len() as f64;
    let largest = values.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    // Work in units of a power of two near the largest magnitude: dividing by it is exact, so
    // the targets are bit for bit those of the values times any power of two, and neither the
    // sums nor the squares overflow or underflow, from 1e-300 to 1e300.
    // (log2 of the largest floats rounds to 1024, whose power of two overflows: at most 2^1023.)
    let unit = if largest > 0.0 && largest.is_finite() {
        2f64.powi((largest.log2().floor() as i32).min(f64::MAX_EXP - 1))
    } else {
        1.0
    };
    let mean = values.iter().map(|v| v / unit).sum::<f64>() / n;
    let var = values.iter().map(|v| (v / unit - mean).powi(2)).sum::<f64>() / n;
    let (mean, sd) = (mean * unit, var.sqrt() * unit);
    // A spread below the floor is rounding noise: scale by the floor, so that targets stay
    // near 0 (a 1-ulp offset of 1e308 would otherwise become a target of 1e292).
    let floor = 1e-12 * mean.abs();
    let scale = if sd > 0.0 && sd > floor {
        sd
    } else if floor > 0.0 {
        floor
    } else {
        1.0
    };
    (mean, scale)
}

#[cfg(test)]
mod tests {
    use super::*;

    const LAMBDAS: [f64; 9] = [0.0, 1e-13, 1e-6, 0.4, 1.0, 1.6, 2.0 - 1e-6, 2.0 - 1e-13, 2.0];

    /// The inverse undoes the transform over nine decades on both sides, at the interval's ends
    /// and next to the special cases `lambda = 0` and `2`, and its slope is the finite
    /// difference of the inverse.
    #[test]
    fn the_inverse_undoes_the_transform_and_its_slope_is_the_derivative() {
        for lambda in LAMBDAS {
            for t in [-1e4, -37.5, -2.0, -0.3, -1e-9, 0.0, 1e-9, 0.3, 2.0, 37.5, 1e4] {
                let z = yeo_johnson(lambda, t);
                let back = yeo_johnson_inverse(lambda, z);
                assert!(
                    (back - t).abs() <= 1e-12 * (1.0 + t.abs()),
                    "lambda {lambda}: {t} -> {z} -> {back}"
                );
                let h = 1e-6 * (1.0 + z.abs());
                let numeric = (yeo_johnson_inverse(lambda, z + h)
                    - yeo_johnson_inverse(lambda, z - h))
                    / (2.0 * h);
                let slope = yeo_johnson_inverse_slope(lambda, z);
                assert!(
                    (slope - numeric).abs() <= 1e-5 * (1.0 + slope.abs()),
                    "lambda {lambda}, z {z}: {slope} vs {numeric}"
                );
            }
        }
    }

    /// `psi` is increasing in `t` for every `lambda` of the interval, so a warping keeps the
    /// order of the observations (the best observed value stays the best target).
    #[test]
    fn the_transform_keeps_the_order() {
        let ts: Vec<f64> = (-400..=400).map(|i| f64::from(i) / 20.0).collect();
        for lambda in LAMBDAS {
            for w in ts.windows(2) {
                assert!(
                    yeo_johnson(lambda, w[0]) < yeo_johnson(lambda, w[1]),
                    "lambda {lambda} at {w:?}"
                );
            }
        }
    }

    fn skewed_values() -> Vec<f64> {
        // Rosenbrock-like returns of a minimization: most small, a few very large.
        let mut rng = crate::rng::Rng::seed_from_u64(3);
        (0..40).map(|_| (3.0 * rng.normal()).exp()).collect()
    }

    /// Told values map to targets of mean 0 and standard deviation 1, and back to themselves; a
    /// minimization's few huge values (a long bad tail) are compressed, so `lambda > 1`.
    #[test]
    fn a_warped_map_standardizes_and_maps_back() {
        let values = skewed_values();
        let map = OutputMap::fit(&values, -1.0, OutputWarping::YeoJohnson);
        let (lambda, _, _) = map.warp.expect("warped");
        assert!(lambda > 1.0 && lambda <= 2.0, "lambda {lambda}");
        let targets: Vec<f64> = values.iter().map(|&y| map.target(y)).collect();
        let (mean, var) = moments(&targets);
        assert!(mean.abs() < 1e-12 && (var - 1.0).abs() < 1e-12, "mean {mean}, var {var}");
        for (&y, &g) in values.iter().zip(&targets) {
            assert!(
                (map.value(g) - y).abs() <= 1e-9 * (1.0 + y.abs()),
                "{y} -> {g} -> {}",
                map.value(g)
            );
        }
        // Larger is better for the model: the smallest value (best for minimization) is the
        // largest target.
        let best = values.iter().copied().fold(f64::INFINITY, f64::min);
        let top = targets.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        assert_eq!(map.target(best).to_bits(), top.to_bits());
        // The plain map is the standardization alone.
        let plain = OutputMap::fit(&values, -1.0, OutputWarping::None);
        let (offset, scale) = standardization(&values);
        assert!(plain.warp.is_none());
        // Bit for bit the formula the optimizer used before the warping existed.
        assert_eq!(plain.target(values[0]).to_bits(), (-(values[0] - offset) / scale).to_bits());
    }

    /// Too few or constant values are only standardized: there is no power to fit.
    #[test]
    fn few_or_constant_values_are_not_warped() {
        assert!(OutputMap::fit(&[1.0, 5.0], 1.0, OutputWarping::YeoJohnson).warp.is_none());
        let constant = OutputMap::fit(&[2.5; 6], 1.0, OutputWarping::YeoJohnson);
        assert!(constant.warp.is_none());
        assert!(constant.target(2.5).abs() < 1e-12);
        assert!(OutputMap::fit(&[1.0, 5.0, 2.0], 1.0, OutputWarping::YeoJohnson).warp.is_some());
    }

    /// The first-order spread is the slope of the map times the GP's standard deviation: a
    /// small step of the target moves the value by about spread / sd times the step.
    #[test]
    fn the_spread_is_the_slope_of_the_map() {
        let map = OutputMap::fit(&skewed_values(), -1.0, OutputWarping::YeoJohnson);
        for g in [-3.0, -0.5, 0.0, 0.7, 2.5] {
            let h = 1e-6;
            let slope = (map.value(g + h) - map.value(g - h)).abs() / (2.0 * h);
            let spread = map.spread(g, 1.0);
            assert!((spread - slope).abs() <= 1e-5 * slope, "g {g}: {spread} vs {slope}");
        }
    }

    #[test]
    fn names_parse_and_unknown_ones_are_refused() {
        assert_eq!("yeo-johnson".parse::<OutputWarping>().unwrap(), OutputWarping::YeoJohnson);
        assert_eq!("none".parse::<OutputWarping>().unwrap(), OutputWarping::None);
        let err = "box-cox".parse::<OutputWarping>().unwrap_err().to_string();
        assert!(err.contains("yeo-johnson") && err.contains("box-cox"), "{err}");
    }
}
