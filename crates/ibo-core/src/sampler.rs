//! Candidate samplers: where the acquisition maximizer looks for the next point.
//!
//! A sampler draws candidates in the unit cube `[0, 1]^d`. The default is a randomly shifted
//! Kronecker (R_d) low-discrepancy sequence; [`Uniform`] gives plain uniform draws. The PEI
//! proposal distribution of the interactive crate is another [`CandidateSampler`].

use crate::rng::Rng;
use serde::{Deserialize, Serialize};

/// Draws candidate points for acquisition maximization.
pub trait CandidateSampler {
    /// Draws `count` candidates in the unit cube of dimension `dim`, as rows of length `dim`
    /// concatenated into one vector of length `count * dim`.
    fn sample(&self, count: usize, dim: usize, rng: &mut Rng) -> Vec<f64>;

    /// The box (per dimension `(lo, hi)` in the unit cube) that local polishing of a candidate
    /// must stay inside. The default is the whole cube; the PEI proposal narrows it in the
    /// preferred dimensions.
    fn polish_box(&self, dim: usize) -> Vec<(f64, f64)> {
        vec![(0.0, 1.0); dim]
    }

    /// A point (unit cube, length `shift.len()`) to evaluate while the model has nothing to
    /// go on, every told value being equal: one draw of the sampler. [`Kronecker`] continues
    /// the optimizer's quasi-random design instead (point `index` of the sequence shifted by
    /// `shift`), which covers the cube evenly.
    fn explore(&self, index: usize, shift: &[f64], rng: &mut Rng) -> Vec<f64> {
        let _ = index;
        self.sample(1, shift.len(), rng)
    }
}

/// Independent uniform draws in the unit cube.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Uniform;

impl CandidateSampler for Uniform {
    fn sample(&self, count: usize, dim: usize, rng: &mut Rng) -> Vec<f64> {
        (0..count * dim).map(|_| rng.uniform()).collect()
    }
}

/// The R_d Kronecker sequence (Roberts 2018, "The unreasonable effectiveness of quasirandom
/// sequences"): point n is `frac(shift + n * alpha)` with `alpha_i = phi_d^-i`, where `phi_d` is
/// the positive root of `x^(d+1) = x + 1`. Each call draws a fresh random shift (a
/// Cranley-Patterson rotation), so successive batches differ but each is evenly spread.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Kronecker;

/// The generalized golden ratio `phi_d`: the positive root of `x^(d+1) = x + 1`.
pub fn generalized_golden_ratio(dim: usize) -> f64 {
    // Fixed-point iteration x <- (1 + x)^(1/(d+1)) converges monotonically from 2.
    let mut x: f64 = 2.0;
    for _ in 0..64 {
        x = (1.0 + x).powf(1.0 / (dim as f64 + 1.0));
    }
    x
}

/// `count` points of the R_d sequence starting at index `start`, shifted by `shift`
/// (length `dim`), concatenated row by row.
pub fn kronecker_points(start: usize, count: usize, shift: &[f64]) -> Vec<f64> {
    let dim = shift.len();
    let phi = generalized_golden_ratio(dim);
    let alpha: Vec<f64> = (1..=dim).map(|i| phi.powi(-(i as i32)).fract()).collect();
    let mut out = Vec::with_capacity(count * dim);
    for n in start..start + count {
        for (a, s) in alpha.iter().zip(shift) {
            out.push((s + (n as f64 + 1.0) * a).fract());
        }
    }
    out
}

impl CandidateSampler for Kronecker {
    fn sample(&self, count: usize, dim: usize, rng: &mut Rng) -> Vec<f64> {
        let shift: Vec<f64> = (0..dim).map(|_| rng.uniform()).collect();
        kronecker_points(0, count, &shift)
    }

    fn explore(&self, index: usize, shift: &[f64], _rng: &mut Rng) -> Vec<f64> {
        kronecker_points(index, 1, shift)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// phi_1 is the golden ratio (1 + sqrt 5) / 2 and phi_2 the plastic number 1.324717957...
    #[test]
    fn golden_ratios() {
        assert!((generalized_golden_ratio(1) - (1.0 + 5f64.sqrt()) / 2.0).abs() < 1e-12);
        assert!((generalized_golden_ratio(2) - 1.324_717_957_244_746).abs() < 1e-12);
    }

    /// A low-discrepancy set puts close to count/k^d points in every cell of a k^d grid;
    /// uniform random draws deviate by about sqrt(count/k^d).
    #[test]
    fn kronecker_fills_cells_evenly() {
        let mut rng = Rng::seed_from_u64(1);
        let pts = Kronecker.sample(1024, 2, &mut rng);
        let mut cells = [0usize; 16];
        for p in pts.chunks(2) {
            assert!(p.iter().all(|v| (0.0..1.0).contains(v)));
            let cx = (p[0] * 4.0) as usize;
            let cy = (p[1] * 4.0) as usize;
            cells[cx * 4 + cy] += 1;
        }
        for c in cells {
            assert!((c as i64 - 64).abs() <= 6, "cell count {c} far from 64");
        }
    }

    #[test]
    fn uniform_in_cube() {
        let mut rng = Rng::seed_from_u64(2);
        let pts = Uniform.sample(100, 3, &mut rng);
        assert_eq!(pts.len(), 300);
        assert!(pts.iter().all(|v| (0.0..1.0).contains(v)));
    }
}
