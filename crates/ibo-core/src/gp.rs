//! Gaussian-process regression with a zero prior mean (the paper's eqs. 1-4).
//!
//! Inputs are rows of a row-major `n x d` slice in the unit cube; targets are whatever the
//! caller passes (the optimizer passes standardized returns). The training covariance is
//! `K = K_f(X, X) + sigma_y^2 I` (eq. 2's noise term).

use crate::error::{Error, Result};
use crate::kernel::{scaled_distance, Hyperparameters, Kernel};
use crate::linalg::Cholesky;
use crate::normal::LN_SQRT_2PI;

/// A GP conditioned on training data, at fixed hyperparameters.
#[derive(Debug, Clone)]
pub struct GaussianProcess {
    kernel: Kernel,
    hyper: Hyperparameters,
    inv_lengthscales: Vec<f64>,
    dim: usize,
    inputs: Vec<f64>,
    targets: Vec<f64>,
    cholesky: Cholesky,
    /// `K^-1 y`.
    alpha: Vec<f64>,
}

/// Posterior mean and variance at one point with their gradients with respect to the point.
#[derive(Debug, Clone)]
pub struct PointPrediction {
    /// Posterior mean.
    pub mean: f64,
    /// Posterior variance (of the latent function).
    pub variance: f64,
    /// Gradient of the mean with respect to the point, length `d`.
    pub mean_gradient: Vec<f64>,
    /// Gradient of the variance with respect to the point, length `d`.
    pub variance_gradient: Vec<f64>,
}

/// Row-major training covariance `K_f(X, X) + noise I`.
pub fn training_covariance(
    kernel: Kernel,
    hyper: &Hyperparameters,
    inputs: &[f64],
    dim: usize,
) -> Vec<f64> {
    let n = inputs.len() / dim;
    let inv_l: Vec<f64> = hyper.lengthscales.iter().map(|l| 1.0 / l).collect();
    let mut k = vec![0.0; n * n];
    for i in 0..n {
        let xi = &inputs[i * dim..(i + 1) * dim];
        for j in 0..i {
            let xj = &inputs[j * dim..(j + 1) * dim];
            let v = hyper.signal_variance * kernel.correlation(scaled_distance(xi, xj, &inv_l));
            k[i * n + j] = v;
            k[j * n + i] = v;
        }
        k[i * n + i] = hyper.signal_variance + hyper.noise_variance;
    }
    k
}

fn check_hyper(hyper: &Hyperparameters, dim: usize) -> Result<()> {
    let ok = hyper.lengthscales.len() == dim
        && hyper.lengthscales.iter().all(|l| l.is_finite() && *l > 0.0)
        && hyper.signal_variance.is_finite()
        && hyper.signal_variance > 0.0
        && hyper.noise_variance.is_finite()
        && hyper.noise_variance > 0.0;
    if ok {
        Ok(())
    } else {
        Err(Error::InvalidConfig {
            name: "hyperparameters",
            reason: format!(
                "need {dim} positive finite lengthscales and positive finite variances, got {hyper:?}"
            ),
        })
    }
}

impl GaussianProcess {
    /// Conditions the GP on `inputs` (`n x d`, row-major) and `targets` (`n`).
    pub fn new(
        kernel: Kernel,
        hyper: Hyperparameters,
        inputs: Vec<f64>,
        targets: Vec<f64>,
        dim: usize,
    ) -> Result<Self> {
        check_hyper(&hyper, dim)?;
        assert_eq!(inputs.len(), targets.len() * dim, "inputs must be n x d");
        let n = targets.len();
        let k = training_covariance(kernel, &hyper, &inputs, dim);
        let cholesky = if n == 0 { Cholesky::factor(&[], 0)? } else { Cholesky::factor(&k, n)? };
        Self::from_factor(kernel, hyper, inputs, targets, dim, cholesky)
    }

    /// Conditions the GP on data whose training covariance at `hyper` has already been
    /// factored (by [`marginal_likelihood_terms`] during a fit). The factor must be that of
    /// exactly these inputs and hyperparameters.
    pub(crate) fn from_factor(
        kernel: Kernel,
        hyper: Hyperparameters,
        inputs: Vec<f64>,
        targets: Vec<f64>,
        dim: usize,
        cholesky: Cholesky,
    ) -> Result<Self> {
        check_hyper(&hyper, dim)?;
        assert_eq!(cholesky.dim(), targets.len(), "factor of a different training set");
        let inv_lengthscales = hyper.lengthscales.iter().map(|l| 1.0 / l).collect();
        let mut gp = Self {
            kernel,
            hyper,
            inv_lengthscales,
            dim,
            inputs,
            targets,
            cholesky,
            alpha: Vec::new(),
        };
        gp.update_alpha();
        Ok(gp)
    }

    fn update_alpha(&mut self) {
        let mut alpha = self.targets.clone();
        self.cholesky.solve_in_place(&mut alpha);
        self.alpha = alpha;
    }

    /// Adds one observation in `O(n^2)`: the Cholesky factor is extended by one row (the
    /// hyperparameters are unchanged, so nothing is refactored).
    pub fn add(&mut self, x: &[f64], y: f64) -> Result<()> {
        assert_eq!(x.len(), self.dim);
        let column = self.covariance_with_training(x);
        let diagonal = self.hyper.signal_variance + self.hyper.noise_variance;
        self.cholesky.extend(&column, diagonal)?;
        self.inputs.extend_from_slice(x);
        self.targets.push(y);
        self.update_alpha();
        Ok(())
    }

    /// Replaces the targets (same inputs) in `O(n^2)`, e.g. after re-standardization.
    pub fn set_targets(&mut self, targets: Vec<f64>) {
        assert_eq!(targets.len(), self.targets.len());
        self.targets = targets;
        self.update_alpha();
    }

    /// Posterior means of the latent function at the training inputs, `y - sigma_n^2 alpha`
    /// in `O(n)`: the targets with the noise the model sees in them taken out.
    pub fn training_means(&self) -> Vec<f64> {
        let noise = self.hyper.noise_variance;
        self.targets.iter().zip(&self.alpha).map(|(y, a)| y - noise * a).collect()
    }

    /// The kernel.
    pub fn kernel(&self) -> Kernel {
        self.kernel
    }

    /// The hyperparameters the GP was conditioned with.
    pub fn hyperparameters(&self) -> &Hyperparameters {
        &self.hyper
    }

    /// The training targets, length `n`.
    pub fn targets(&self) -> &[f64] {
        &self.targets
    }

    /// Number of training points `n`.
    pub fn len(&self) -> usize {
        self.targets.len()
    }

    /// Whether the GP has no training points.
    pub fn is_empty(&self) -> bool {
        self.targets.is_empty()
    }

    /// The Cholesky factor of the training covariance.
    pub fn cholesky(&self) -> &Cholesky {
        &self.cholesky
    }

    /// `K_f(x, X)`, length `n`.
    pub fn covariance_with_training(&self, x: &[f64]) -> Vec<f64> {
        let d = self.dim;
        (0..self.len())
            .map(|j| {
                let xj = &self.inputs[j * d..(j + 1) * d];
                self.hyper.signal_variance
                    * self.kernel.correlation(scaled_distance(x, xj, &self.inv_lengthscales))
            })
            .collect()
    }

    /// Posterior means and variances of the latent function at the rows of `points`
    /// (`m x d`, unit cube): eq. 3 `mu = k_*^T K^-1 y` and eq. 4 `var = k_** - k_*^T K^-1 k_*`
    /// (the paper prints a `+`; the posterior variance subtracts). Variances are floored at 0.
    pub fn predict(&self, points: &[f64]) -> (Vec<f64>, Vec<f64>) {
        let d = self.dim;
        let m = points.len() / d;
        let n = self.len();
        if n == 0 {
            return (vec![0.0; m], vec![self.hyper.signal_variance; m]);
        }
        let mut cross = vec![0.0; m * n];
        for i in 0..m {
            let row = self.covariance_with_training(&points[i * d..(i + 1) * d]);
            cross[i * n..(i + 1) * n].copy_from_slice(&row);
        }
        let means: Vec<f64> = (0..m)
            .map(|i| cross[i * n..(i + 1) * n].iter().zip(&self.alpha).map(|(k, a)| k * a).sum())
            .collect();
        let v = self.cholesky.solve_lower_rows(&cross, m);
        let variances = (0..m)
            .map(|j| {
                let col = v.col_as_slice(j);
                let q: f64 = col.iter().map(|t| t * t).sum();
                (self.hyper.signal_variance - q).max(0.0)
            })
            .collect();
        (means, variances)
    }

    /// Mean, variance and their gradients with respect to `x` (unit cube) at one point, for the
    /// gradient-based polishing of acquisition maxima.
    pub fn predict_with_gradient(&self, x: &[f64]) -> PointPrediction {
        let d = self.dim;
        let n = self.len();
        let s2 = self.hyper.signal_variance;
        let mut k = vec![0.0; n];
        // dk_j/dx = s2 g'(r)/r * (x - x_j) / l^2, stored row-major n x d.
        let mut dk = vec![0.0; n * d];
        for j in 0..n {
            let xj = &self.inputs[j * d..(j + 1) * d];
            let r = scaled_distance(x, xj, &self.inv_lengthscales);
            let (g, dg) = self.kernel.correlation_and_derivative(r);
            k[j] = s2 * g;
            for t in 0..d {
                let il = self.inv_lengthscales[t];
                dk[j * d + t] = s2 * dg * (x[t] - xj[t]) * il * il;
            }
        }
        let mean = k.iter().zip(&self.alpha).map(|(a, b)| a * b).sum();
        let mut mean_gradient = vec![0.0; d];
        for j in 0..n {
            for t in 0..d {
                mean_gradient[t] += self.alpha[j] * dk[j * d + t];
            }
        }
        let mut w = k.clone();
        self.cholesky.solve_in_place(&mut w); // K^-1 k
        let variance = (s2 - k.iter().zip(&w).map(|(a, b)| a * b).sum::<f64>()).max(0.0);
        let mut variance_gradient = vec![0.0; d];
        for j in 0..n {
            for t in 0..d {
                variance_gradient[t] -= 2.0 * w[j] * dk[j * d + t];
            }
        }
        PointPrediction { mean, variance, mean_gradient, variance_gradient }
    }

    /// Log marginal likelihood `-y^T K^-1 y / 2 - log det K / 2 - n log(2 pi) / 2`.
    pub fn log_marginal_likelihood(&self) -> f64 {
        let fit: f64 = self.targets.iter().zip(&self.alpha).map(|(y, a)| y * a).sum();
        -0.5 * fit - 0.5 * self.cholesky.log_det() - self.len() as f64 * LN_SQRT_2PI
    }
}

/// Log marginal likelihood and its gradient with respect to the log-hyperparameters
/// `[log l_1.., log s2, log sigma_y^2]`, by `d LML / d theta = tr((a a^T - K^-1) dK/dtheta) / 2`
/// (Rasmussen and Williams 2006, eq. 5.9).
pub fn log_marginal_likelihood_with_gradient(
    kernel: Kernel,
    hyper: &Hyperparameters,
    inputs: &[f64],
    targets: &[f64],
    dim: usize,
) -> Result<(f64, Vec<f64>)> {
    let (lml, grad, _) = marginal_likelihood_terms(kernel, hyper, inputs, targets, dim)?;
    Ok((lml, grad))
}

/// [`log_marginal_likelihood_with_gradient`] that also hands back the Cholesky factor of the
/// training covariance, so that a fit can condition its final GP without refactoring.
pub(crate) fn marginal_likelihood_terms(
    kernel: Kernel,
    hyper: &Hyperparameters,
    inputs: &[f64],
    targets: &[f64],
    dim: usize,
) -> Result<(f64, Vec<f64>, Cholesky)> {
    check_hyper(hyper, dim)?;
    let n = targets.len();
    let s2 = hyper.signal_variance;
    let inv_l: Vec<f64> = hyper.lengthscales.iter().map(|l| 1.0 / l).collect();
    // Lower triangle of K packed row by row, and g'(r)/r of each pair for the gradient, so that
    // the gradient pass needs no second exponential.
    let mut packed = Vec::with_capacity(n * (n + 1) / 2);
    let mut packed_dg = Vec::with_capacity(n * (n + 1) / 2);
    for i in 0..n {
        let xi = &inputs[i * dim..(i + 1) * dim];
        for j in 0..i {
            let xj = &inputs[j * dim..(j + 1) * dim];
            let (g, dg) = kernel.correlation_and_derivative(scaled_distance(xi, xj, &inv_l));
            packed.push(s2 * g);
            packed_dg.push(dg);
        }
        packed.push(s2 + hyper.noise_variance);
        packed_dg.push(0.0);
    }
    let fw = Cholesky::factor_with_inverse_packed(&packed, n)?;
    let mut alpha = targets.to_vec();
    fw.cholesky.solve_in_place(&mut alpha);
    let fit: f64 = targets.iter().zip(&alpha).map(|(y, a)| y * a).sum();
    let lml = -0.5 * fit - 0.5 * fw.cholesky.log_det() - n as f64 * LN_SQRT_2PI;

    let mut grad = vec![0.0; dim + 2];
    let mut trace_w = 0.0;
    let mut signal = 0.0;
    for i in 0..n {
        let xi = &inputs[i * dim..(i + 1) * dim];
        let inv_col = fw.inverse.col_as_slice(i);
        let row = i * (i + 1) / 2;
        let wii = alpha[i] * alpha[i] - inv_col[i];
        trace_w += wii;
        signal += wii * s2; // K_f(x_i, x_i) = s2
        for j in 0..i {
            let xj = &inputs[j * dim..(j + 1) * dim];
            // Off-diagonal pairs count twice (W and dK are symmetric).
            let wij = 2.0 * (alpha[i] * alpha[j] - inv_col[j]);
            signal += wij * packed[row + j];
            let c = -wij * s2 * packed_dg[row + j];
            for t in 0..dim {
                let s = (xi[t] - xj[t]) * inv_l[t];
                grad[t] += c * s * s;
            }
        }
    }
    for g in grad.iter_mut().take(dim) {
        *g *= 0.5;
    }
    grad[dim] = 0.5 * signal;
    grad[dim + 1] = 0.5 * hyper.noise_variance * trace_w;
    Ok((lml, grad, fw.cholesky))
}
