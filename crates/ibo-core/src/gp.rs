//! Gaussian-process regression (the paper's eqs. 1-4) with a zero or an estimated constant
//! prior mean.
//!
//! Inputs are rows of a row-major `n x d` slice in the unit cube; targets are whatever the
//! caller passes (the optimizer passes standardized returns). The training covariance is
//! `K = K_f(X, X) + sigma_y^2 I` (eq. 2's noise term).

use crate::error::{Error, Result};
use crate::kernel::{Hyperparameters, Kernel};
use crate::linalg::Cholesky;
use crate::normal::LN_SQRT_2PI;
use crate::vector;
use serde::{Deserialize, Serialize};
use std::str::FromStr;

/// The GP's prior mean, in the units of the targets.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PriorMean {
    /// Zero, as in the paper's eqs. 3-4 (the targets are standardized, so zero is their mean).
    #[default]
    Zero,
    /// A constant `m` estimated from the data by maximum likelihood at the current
    /// hyperparameters: the generalized least-squares mean `m = 1^T K^-1 y / 1^T K^-1 1`
    /// (Rasmussen and Williams 2006, sec. 2.7, in the limit of a flat prior on `m`). Far from
    /// the data the posterior reverts to `m`, not to the plain average of the targets: points
    /// that cluster (as asks do near a good optimum) count together as about one, so `m` is
    /// nearer the level of the region at large. The marginal likelihood is profiled over `m`;
    /// its gradient with respect to the other hyperparameters is the fixed-`m` one at the
    /// estimate (the envelope theorem: `m` maximizes it).
    Constant,
    /// The GP of [`PriorMean::Constant`], but every other ask of an optimizer is chosen with
    /// the zero mean (the average of the told values) instead: a portfolio of an exploiting
    /// model and an exploring one. The constant mean is usually below the average after the
    /// asks gather near a good region, so its acquisition stays near what it knows; the zero
    /// mean keeps the rest of the space worth a look. Predictions and reports use the constant
    /// mean. Chosen on the peer suite (`tools/peers`, issue 11) against either mean alone; to
    /// a GP on its own this is [`PriorMean::Constant`].
    Alternating,
}

impl PriorMean {
    /// Names accepted by `FromStr`.
    pub const NAMES: &'static str = "alternating, constant, zero";
}

impl FromStr for PriorMean {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        match s {
            "zero" => Ok(Self::Zero),
            "constant" => Ok(Self::Constant),
            "alternating" => Ok(Self::Alternating),
            _ => Err(Error::Unknown {
                kind: "prior mean",
                name: s.to_string(),
                allowed: Self::NAMES.to_string(),
            }),
        }
    }
}

/// `K^-1 (y - m 1)` and `m` for a factored `K`: `m = 0` under [`PriorMean::Zero`], the
/// generalized least-squares mean otherwise (one more solve).
fn centred_alpha(cholesky: &Cholesky, targets: &[f64], prior_mean: PriorMean) -> (Vec<f64>, f64) {
    let mut alpha = targets.to_vec();
    cholesky.solve_in_place(&mut alpha);
    if prior_mean == PriorMean::Zero || targets.is_empty() {
        return (alpha, 0.0);
    }
    let mut ones = vec![1.0; targets.len()];
    cholesky.solve_in_place(&mut ones);
    let denominator: f64 = ones.iter().sum();
    // 1^T K^-1 1 > 0 for a positive definite K; the guard keeps a degenerate factor finite.
    if !(denominator.is_finite() && denominator > 0.0) {
        return (alpha, 0.0);
    }
    let mean = alpha.iter().sum::<f64>() / denominator;
    for (a, o) in alpha.iter_mut().zip(&ones) {
        *a -= mean * o;
    }
    (alpha, mean)
}

/// A GP conditioned on training data, at fixed hyperparameters.
#[derive(Debug, Clone)]
pub struct GaussianProcess {
    kernel: Kernel,
    hyper: Hyperparameters,
    inv_lengthscales: Vec<f64>,
    dim: usize,
    inputs: Vec<f64>,
    /// The training inputs by coordinate (`columns[t][j]` is coordinate `t` of point `j`), so
    /// that the distances from one point to all training points are computed a coordinate at
    /// a time over contiguous memory (vectorized), in the same order of operations as
    /// [`crate::kernel::scaled_distance`].
    columns: Vec<Vec<f64>>,
    targets: Vec<f64>,
    cholesky: Cholesky,
    prior_mean: PriorMean,
    /// The prior mean's value: 0, or the estimate of [`PriorMean::Constant`].
    mean: f64,
    /// `K^-1 (y - mean)`.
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
    let columns = by_coordinate(inputs, dim);
    let mut k = vec![0.0; n * n];
    for i in 0..n {
        let row = &mut k[i * n..i * n + i];
        vector::add_squared_distances(&columns, &inputs[i * dim..(i + 1) * dim], &inv_l, row);
        vector::covariances_from_squared(kernel, hyper.signal_variance, row);
        for j in 0..i {
            k[j * n + i] = k[i * n + j];
        }
        k[i * n + i] = hyper.signal_variance + hyper.noise_variance;
    }
    k
}

/// The rows of `inputs` (`n x dim`, row-major) by coordinate: `columns[t][j]` is coordinate `t`
/// of point `j`.
fn by_coordinate(inputs: &[f64], dim: usize) -> Vec<Vec<f64>> {
    let n = inputs.len() / dim;
    (0..dim).map(|t| (0..n).map(|j| inputs[j * dim + t]).collect()).collect()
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
        let columns = by_coordinate(&inputs, dim);
        let mut gp = Self {
            kernel,
            hyper,
            inv_lengthscales,
            dim,
            inputs,
            columns,
            targets,
            cholesky,
            prior_mean: PriorMean::Zero,
            mean: 0.0,
            alpha: Vec::new(),
        };
        gp.update_alpha();
        Ok(gp)
    }

    /// The same GP with the prior mean `prior_mean`, in `O(n^2)`. The estimate of
    /// [`PriorMean::Constant`] follows the data: [`GaussianProcess::add`] and
    /// [`GaussianProcess::set_targets`] recompute it.
    pub fn with_prior_mean(mut self, prior_mean: PriorMean) -> Self {
        self.prior_mean = prior_mean;
        self.update_alpha();
        self
    }

    /// The prior mean's value (targets' units): what the posterior mean reverts to far from
    /// the data.
    pub fn mean(&self) -> f64 {
        self.mean
    }

    fn update_alpha(&mut self) {
        let (alpha, mean) = centred_alpha(&self.cholesky, &self.targets, self.prior_mean);
        self.alpha = alpha;
        self.mean = mean;
    }

    /// Adds one observation in `O(n^2)`: the Cholesky factor is extended by one row (the
    /// hyperparameters are unchanged, so nothing is refactored).
    pub fn add(&mut self, x: &[f64], y: f64) -> Result<()> {
        assert_eq!(x.len(), self.dim);
        let column = self.covariance_with_training(x);
        let diagonal = self.hyper.signal_variance + self.hyper.noise_variance;
        self.cholesky.extend(&column, diagonal)?;
        self.inputs.extend_from_slice(x);
        for (c, v) in self.columns.iter_mut().zip(x) {
            c.push(*v);
        }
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
    /// in `O(n)` (with `alpha = K^-1 (y - m)`, whatever the prior mean `m`): the targets with
    /// the noise the model sees in them taken out.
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
        let mut out = vec![0.0; self.len()];
        self.covariance_into(x, &mut out);
        out
    }

    /// Squared scaled distances from `x` to every training point into `out` (length `n`):
    /// bit for bit `scaled_distance(x, x_j)^2`, summed over the coordinates in the same order.
    fn squared_distances_into(&self, x: &[f64], out: &mut [f64]) {
        out.fill(0.0);
        vector::add_squared_distances(&self.columns, x, &self.inv_lengthscales, out);
    }

    /// `K_f(x, X)` into `out` (length `n`).
    fn covariance_into(&self, x: &[f64], out: &mut [f64]) {
        self.squared_distances_into(x, out);
        vector::covariances_from_squared(self.kernel, self.hyper.signal_variance, out);
    }

    /// Posterior means and variances of the latent function at the rows of `points`
    /// (`m x d`, unit cube): eq. 3 `mu = m + k_*^T K^-1 (y - m)` and eq. 4 `var = k_** - k_*^T K^-1 k_*`
    /// (the paper prints a `+`; the posterior variance subtracts). Variances are floored at 0.
    pub fn predict(&self, points: &[f64]) -> (Vec<f64>, Vec<f64>) {
        let d = self.dim;
        let m = points.len() / d;
        let n = self.len();
        if n == 0 {
            return (vec![0.0; m], vec![self.hyper.signal_variance; m]);
        }
        let mut means = vec![0.0; m];
        let v = self.cholesky.solve_lower_columns(m, |i, column| {
            self.covariance_into(&points[i * d..(i + 1) * d], column);
            means[i] = self.mean + column.iter().zip(&self.alpha).map(|(k, a)| k * a).sum::<f64>();
        });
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
        self.squared_distances_into(x, &mut k);
        // dk_j/dx_t = s2 g'(r)/r * (x_t - x_jt) / l_t^2: the factor s2 g'(r)/r per point here,
        // the coordinate's part below.
        let mut factor = vec![0.0; n];
        vector::covariances_and_derivatives_from_squared(self.kernel, s2, &mut k, &mut factor);
        for f in &mut factor {
            *f *= s2;
        }
        let mean = self.mean + k.iter().zip(&self.alpha).map(|(a, b)| a * b).sum::<f64>();
        let mut w = k.clone();
        self.cholesky.solve_in_place(&mut w); // K^-1 k
        let variance = (s2 - k.iter().zip(&w).map(|(a, b)| a * b).sum::<f64>()).max(0.0);
        let mut mean_gradient = vec![0.0; d];
        let mut variance_gradient = vec![0.0; d];
        for t in 0..d {
            let il = self.inv_lengthscales[t];
            let (mut gm, mut gv) = (0.0, 0.0);
            for (((&v, &f), &a), &wj) in
                self.columns[t].iter().zip(&factor).zip(&self.alpha).zip(&w)
            {
                let dk = f * (x[t] - v) * il * il;
                gm += a * dk;
                gv -= 2.0 * wj * dk;
            }
            mean_gradient[t] = gm;
            variance_gradient[t] = gv;
        }
        PointPrediction { mean, variance, mean_gradient, variance_gradient }
    }

    /// Log marginal likelihood `-(y - m)^T K^-1 (y - m) / 2 - log det K / 2 - n log(2 pi) / 2`
    /// (profiled over `m` under [`PriorMean::Constant`]).
    pub fn log_marginal_likelihood(&self) -> f64 {
        let fit: f64 = self.targets.iter().zip(&self.alpha).map(|(y, a)| (y - self.mean) * a).sum();
        -0.5 * fit - 0.5 * self.cholesky.log_det() - self.len() as f64 * LN_SQRT_2PI
    }
}

/// Log marginal likelihood and its gradient with respect to the log-hyperparameters
/// `[log l_1.., log s2, log sigma_y^2]`, by `d LML / d theta = tr((a a^T - K^-1) dK/dtheta) / 2`
/// (Rasmussen and Williams 2006, eq. 5.9), with `a = K^-1 (y - m)`. Under
/// [`PriorMean::Constant`] the likelihood is profiled over `m`, and by the envelope theorem its
/// gradient is the fixed-`m` one at the estimate.
pub fn log_marginal_likelihood_with_gradient(
    kernel: Kernel,
    hyper: &Hyperparameters,
    inputs: &[f64],
    targets: &[f64],
    dim: usize,
    prior_mean: PriorMean,
) -> Result<(f64, Vec<f64>)> {
    let (lml, grad, _) =
        marginal_likelihood_terms(kernel, hyper, inputs, targets, dim, prior_mean)?;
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
    prior_mean: PriorMean,
) -> Result<(f64, Vec<f64>, Cholesky)> {
    check_hyper(hyper, dim)?;
    let n = targets.len();
    let s2 = hyper.signal_variance;
    let inv_l: Vec<f64> = hyper.lengthscales.iter().map(|l| 1.0 / l).collect();
    // The inputs by coordinate, so that the distances of point i to the points before it are
    // computed a coordinate at a time over contiguous memory, in scaled_distance's order.
    let columns = by_coordinate(inputs, dim);
    // Lower triangle of K packed row by row, and g'(r)/r of each pair for the gradient, so that
    // the gradient pass needs no second exponential.
    let mut packed = vec![0.0; n * (n + 1) / 2];
    let mut packed_dg = vec![0.0; n * (n + 1) / 2];
    for i in 0..n {
        let row = i * (i + 1) / 2;
        let (k_row, dg_row) = (&mut packed[row..row + i], &mut packed_dg[row..row + i]);
        vector::add_squared_distances(&columns, &inputs[i * dim..(i + 1) * dim], &inv_l, k_row);
        vector::covariances_and_derivatives_from_squared(kernel, s2, k_row, dg_row);
        packed[row + i] = s2 + hyper.noise_variance;
    }
    let fw = Cholesky::factor_with_inverse_packed(&packed, n)?;
    let (alpha, mean) = centred_alpha(&fw.cholesky, targets, prior_mean);
    let fit: f64 = targets.iter().zip(&alpha).map(|(y, a)| (y - mean) * a).sum();
    let lml = -0.5 * fit - 0.5 * fw.cholesky.log_det() - n as f64 * LN_SQRT_2PI;

    let mut grad = vec![0.0; dim + 2];
    let mut trace_w = 0.0;
    let mut signal = 0.0;
    let mut c = vec![0.0; n];
    for i in 0..n {
        let inv_col = fw.inverse.col_as_slice(i);
        let row = i * (i + 1) / 2;
        let wii = alpha[i] * alpha[i] - inv_col[i];
        trace_w += wii;
        signal += wii * s2; // K_f(x_i, x_i) = s2
        for j in 0..i {
            // Off-diagonal pairs count twice (W and dK are symmetric).
            let wij = 2.0 * (alpha[i] * alpha[j] - inv_col[j]);
            signal += wij * packed[row + j];
            c[j] = -wij * s2 * packed_dg[row + j];
        }
        // d/d log l_t of the pairs (i, j < i): sum_j c_j ((x_it - x_jt) / l_t)^2, in four
        // interleaved partial sums so that it vectorizes.
        for (t, (column, &il)) in columns.iter().zip(&inv_l).enumerate() {
            grad[t] += vector::weighted_squared_offsets(&c[..i], column, inputs[i * dim + t], il);
        }
    }
    for g in grad.iter_mut().take(dim) {
        *g *= 0.5;
    }
    grad[dim] = 0.5 * signal;
    grad[dim + 1] = 0.5 * hyper.noise_variance * trace_w;
    Ok((lml, grad, fw.cholesky))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kernel::scaled_distance;
    use crate::rng::Rng;

    fn mean_data(seed: u64, n: usize, dim: usize) -> (Vec<f64>, Vec<f64>, Hyperparameters) {
        let mut rng = Rng::seed_from_u64(seed);
        let inputs: Vec<f64> = (0..n * dim).map(|_| rng.uniform()).collect();
        // Values well away from zero on average, with a structure the kernel can see.
        let targets: Vec<f64> = inputs
            .chunks(dim)
            .map(|u| 1.5 + (5.0 * u[0]).sin() - u[dim - 1] + 0.1 * rng.normal())
            .collect();
        let hyper = Hyperparameters {
            lengthscales: vec![0.3; dim],
            signal_variance: 0.8,
            noise_variance: 1e-3,
        };
        (inputs, targets, hyper)
    }

    /// The constant mean is the maximum-likelihood one: the zero-mean likelihood of `y - m`
    /// has zero derivative in `m` there (`1^T K^-1 (y - m 1) = 0`, the definition of the
    /// generalized least-squares estimate, Rasmussen and Williams 2006, sec. 2.7) and is lower
    /// on either side; the profiled likelihood is its value at the estimate.
    #[test]
    fn the_constant_mean_maximizes_the_likelihood() {
        for kernel in [Kernel::Matern32, Kernel::Matern52] {
            let (x, y, hyper) = mean_data(3, 25, 2);
            let gp = GaussianProcess::new(kernel, hyper.clone(), x.clone(), y.clone(), 2)
                .unwrap()
                .with_prior_mean(PriorMean::Constant);
            let m = gp.mean();
            assert!(m > 0.5, "{kernel}: the targets average about 1.5; m = {m}");
            let lml_at = |c: f64| {
                let shifted: Vec<f64> = y.iter().map(|v| v - c).collect();
                GaussianProcess::new(kernel, hyper.clone(), x.clone(), shifted, 2)
                    .unwrap()
                    .log_marginal_likelihood()
            };
            let profiled = gp.log_marginal_likelihood();
            assert!((profiled - lml_at(m)).abs() < 1e-9, "{kernel}: {profiled} vs {}", lml_at(m));
            for step in [1e-3, 1e-1] {
                assert!(lml_at(m + step) < profiled && lml_at(m - step) < profiled, "{kernel}");
            }
            let h = 1e-5;
            let slope = (lml_at(m + h) - lml_at(m - h)) / (2.0 * h);
            assert!(slope.abs() < 1e-6, "{kernel}: d lml / dm = {slope}");
            // The profiled gradient is the zero-mean gradient of the centred targets.
            let centred: Vec<f64> = y.iter().map(|v| v - m).collect();
            let (_, g_profiled) = log_marginal_likelihood_with_gradient(
                kernel,
                &hyper,
                &x,
                &y,
                2,
                PriorMean::Constant,
            )
            .unwrap();
            let (_, g_fixed) = log_marginal_likelihood_with_gradient(
                kernel,
                &hyper,
                &x,
                &centred,
                2,
                PriorMean::Zero,
            )
            .unwrap();
            for (a, b) in g_profiled.iter().zip(&g_fixed) {
                assert!((a - b).abs() < 1e-9 * (1.0 + b.abs()), "{kernel}: {a} vs {b}");
            }
        }
    }

    /// Far from the data the posterior mean reverts to the estimate; at a constant target the
    /// estimate is that constant and the posterior mean is it everywhere. The zero mean is
    /// the GP as before, bit for bit, and the estimate follows `add` and `set_targets`.
    #[test]
    fn the_constant_mean_is_what_the_posterior_reverts_to() {
        let (x, y, mut hyper) = mean_data(5, 20, 3);
        hyper.lengthscales = vec![0.05; 3];
        let gp = GaussianProcess::new(Kernel::Matern52, hyper.clone(), x.clone(), y.clone(), 3)
            .unwrap()
            .with_prior_mean(PriorMean::Constant);
        let far = [4.0, -3.0, 5.0]; // the GP takes any point; this one is far from the cube
        let k = gp.covariance_with_training(&far);
        assert!(k.iter().all(|v| v.abs() < 1e-6), "the test point is not far: {k:?}");
        let (mean, _) = gp.predict(&far);
        assert!((mean[0] - gp.mean()).abs() < 1e-5, "{} vs {}", mean[0], gp.mean());
        let zero =
            GaussianProcess::new(Kernel::Matern52, hyper.clone(), x.clone(), y.clone(), 3).unwrap();
        let back = gp.clone().with_prior_mean(PriorMean::Zero);
        assert_eq!(back.mean().to_bits(), 0f64.to_bits());
        assert_eq!(back.predict(&far).0[0].to_bits(), zero.predict(&far).0[0].to_bits());
        assert_eq!(back.alpha, zero.alpha);
        // Alternating is the constant mean to a GP.
        let alt = zero.clone().with_prior_mean(PriorMean::Alternating);
        assert_eq!(alt.mean().to_bits(), gp.mean().to_bits());

        let level = vec![-2.5; 20];
        let mut flat = GaussianProcess::new(Kernel::Matern32, hyper.clone(), x.clone(), level, 3)
            .unwrap()
            .with_prior_mean(PriorMean::Constant);
        assert!((flat.mean() + 2.5).abs() < 1e-9, "{}", flat.mean());
        let (m, _) = flat.predict(&[0.1, 0.9, 0.4, 0.3, 0.3, 0.3]);
        assert!(m.iter().all(|v| (v + 2.5).abs() < 1e-9), "{m:?}");
        // New data move the estimate; setting the targets recomputes it.
        flat.add(&[0.9, 0.1, 0.9], 10.0).unwrap();
        assert!(flat.mean() > -2.5 + 1e-3, "{}", flat.mean());
        flat.set_targets(vec![4.0; 21]);
        assert!((flat.mean() - 4.0).abs() < 1e-9, "{}", flat.mean());
        assert_eq!("alternating".parse::<PriorMean>().unwrap(), PriorMean::Alternating);
        for (name, m) in [
            ("zero", PriorMean::Zero),
            ("constant", PriorMean::Constant),
            ("alternating", PriorMean::Alternating),
        ] {
            assert_eq!(name.parse::<PriorMean>().unwrap(), m);
        }
        let err = "linear".parse::<PriorMean>().unwrap_err().to_string();
        assert!(err.contains("alternating, constant, zero"), "{err}");
    }

    /// The coordinate-major distances (kept up to date by `add`) give bit for bit the
    /// covariances of the pairwise formula, and the batch prediction agrees with the one-point
    /// prediction with gradients, which solves with the factor separately.
    #[test]
    fn coordinate_major_covariances_match_the_pairwise_formula() {
        let mut rng = Rng::seed_from_u64(21);
        let dim = 5;
        let hyper = Hyperparameters {
            lengthscales: vec![0.2, 0.5, 1.0, 0.05, 3.0],
            signal_variance: 1.7,
            noise_variance: 1e-6,
        };
        let inputs: Vec<f64> = (0..30 * dim).map(|_| rng.uniform()).collect();
        let targets: Vec<f64> = (0..30).map(|_| rng.normal()).collect();
        for kernel in [Kernel::Matern32, Kernel::Matern52, Kernel::SquaredExponential] {
            let mut gp =
                GaussianProcess::new(kernel, hyper.clone(), inputs.clone(), targets.clone(), dim)
                    .unwrap();
            for _ in 0..7 {
                let x: Vec<f64> = (0..dim).map(|_| rng.uniform()).collect();
                gp.add(&x, rng.normal()).unwrap();
            }
            let inv_l: Vec<f64> = hyper.lengthscales.iter().map(|l| 1.0 / l).collect();
            let points: Vec<f64> = (0..9 * dim).map(|_| rng.uniform()).collect();
            let (means, vars) = gp.predict(&points);
            for (i, p) in points.chunks(dim).enumerate() {
                let k = gp.covariance_with_training(p);
                for (j, xj) in gp.inputs.chunks(dim).enumerate() {
                    let pairwise =
                        hyper.signal_variance * kernel.correlation(scaled_distance(p, xj, &inv_l));
                    assert_eq!(k[j].to_bits(), pairwise.to_bits(), "{kernel} point {i} to {j}");
                }
                let one = gp.predict_with_gradient(p);
                assert!((one.mean - means[i]).abs() < 1e-10, "{kernel}: mean {i}");
                assert!((one.variance - vars[i]).abs() < 1e-10, "{kernel}: variance {i}");
            }
        }
    }
}
