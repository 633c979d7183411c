//! Normalized Gaussian bases over a phase in [0, 1].

use crate::error::EnvError;

/// `n` normalized Gaussian bases over the phase `s` in [0, 1]:
/// `b_i(s) = exp(-(s - c_i)^2 / (2 sigma^2))`, `phi_i = b_i / sum_j b_j`, with centres
/// `c_i = i / (n - 1)` spread evenly over [0, 1] (a single basis sits at 0.5) and
/// `sigma = width * (centre spacing)` (spacing 1 when n = 1). The phi_i sum to 1 at every s.
#[derive(Debug, Clone, PartialEq)]
pub struct PhaseBasis {
    centres: Vec<f64>,
    sigma: f64,
}

impl PhaseBasis {
    /// `n >= 1` bases with `width > 0` (sigma relative to the centre spacing).
    pub fn new(n: usize, width: f64) -> Result<Self, EnvError> {
        if n == 0 {
            return Err(EnvError::InvalidConfig("a basis needs at least 1 function".into()));
        }
        if !(width.is_finite() && width > 0.0) {
            return Err(EnvError::InvalidConfig(format!(
                "basis width must be > 0 (relative to the centre spacing), got {width}"
            )));
        }
        let (centres, spacing) = if n == 1 {
            (vec![0.5], 1.0)
        } else {
            ((0..n).map(|i| i as f64 / (n - 1) as f64).collect(), 1.0 / (n - 1) as f64)
        };
        Ok(Self { centres, sigma: width * spacing })
    }

    /// Number of bases.
    pub fn len(&self) -> usize {
        self.centres.len()
    }

    /// Always false: a basis has at least one function.
    pub fn is_empty(&self) -> bool {
        self.centres.is_empty()
    }

    /// Centres in phase units.
    pub fn centres(&self) -> &[f64] {
        &self.centres
    }

    /// Standard deviation of each Gaussian, phase units.
    pub fn sigma(&self) -> f64 {
        self.sigma
    }

    /// Writes `phi_i(s)` into `values` (length n).
    pub fn values(&self, s: f64, values: &mut [f64]) {
        let mut total = 0.0;
        for (v, c) in values.iter_mut().zip(&self.centres) {
            let z = (s - c) / self.sigma;
            *v = (-0.5 * z * z).exp();
            total += *v;
        }
        for v in values.iter_mut() {
            *v /= total;
        }
    }

    /// Writes `d phi_i / ds` at `s` into `derivatives` (length n), using `scratch` (length n).
    pub fn derivatives(&self, s: f64, derivatives: &mut [f64], scratch: &mut [f64]) {
        let (mut total, mut total_derivative) = (0.0, 0.0);
        for ((b, db), c) in scratch.iter_mut().zip(derivatives.iter_mut()).zip(&self.centres) {
            let z = (s - c) / self.sigma;
            *b = (-0.5 * z * z).exp();
            *db = -z / self.sigma * *b;
            total += *b;
            total_derivative += *db;
        }
        for (db, b) in derivatives.iter_mut().zip(scratch.iter()) {
            *db = (*db * total - *b * total_derivative) / (total * total);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    /// Partition of unity, and the analytic derivative against a central difference (h = 1e-6).
    #[test]
    fn normalized_and_derivative_matches_finite_difference() {
        let basis = PhaseBasis::new(5, 0.5).unwrap();
        let (mut v, mut d, mut scratch) = (vec![0.0; 5], vec![0.0; 5], vec![0.0; 5]);
        let (mut vp, mut vm) = (vec![0.0; 5], vec![0.0; 5]);
        for k in 0..=20 {
            let s = k as f64 / 20.0;
            basis.values(s, &mut v);
            assert_relative_eq!(v.iter().sum::<f64>(), 1.0, epsilon = 1e-12);
            basis.derivatives(s, &mut d, &mut scratch);
            basis.values(s + 1e-6, &mut vp);
            basis.values(s - 1e-6, &mut vm);
            for i in 0..5 {
                assert_relative_eq!(d[i], (vp[i] - vm[i]) / 2e-6, epsilon = 1e-6);
            }
        }
    }
}
