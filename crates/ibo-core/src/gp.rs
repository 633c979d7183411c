//! Gaussian-process regression with a zero prior mean (the paper's eqs. 1-4).
//!
//! Inputs are rows of a row-major `n x d` slice in the unit cube; targets are whatever the
//! caller passes (the optimizer passes standardized returns). The training covariance is
//! `K = K_f(X, X) + sigma_y^2 I` (eq. 2's noise term).

use crate::error::{Error, Result};
use crate::kernel::{Hyperparameters, Kernel};
use crate::linalg::Cholesky;
use crate::normal::LN_SQRT_2PI;
use crate::vector;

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
    /// (`m x d`, unit cube): eq. 3 `mu = k_*^T K^-1 y` and eq. 4 `var = k_** - k_*^T K^-1 k_*`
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
            means[i] = column.iter().zip(&self.alpha).map(|(k, a)| k * a).sum();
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
        let mean = k.iter().zip(&self.alpha).map(|(a, b)| a * b).sum();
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
    let mut alpha = targets.to_vec();
    fw.cholesky.solve_in_place(&mut alpha);
    let fit: f64 = targets.iter().zip(&alpha).map(|(y, a)| y * a).sum();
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
