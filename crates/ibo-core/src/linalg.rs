//! The one place that names the linear-algebra backend (faer). Everything else in the crate
//! works with plain row-major slices and the [`Cholesky`] type below.
//!
//! Matrices passed in are row-major `n x n` slices; the factor is kept column-major inside.

use crate::error::{Error, Result};
use faer::linalg::solvers::{DenseSolveCore, Llt};
use faer::{Mat, Par, Side};

/// Lower Cholesky factor `L` of a symmetric positive-definite matrix `A = L L^T`.
#[derive(Debug, Clone)]
pub struct Cholesky {
    factor: Mat<f64>,
}

/// `A^-1` and `L` of one factorization, for the marginal-likelihood gradient.
pub struct FactorWithInverse {
    /// The Cholesky factor `L`.
    pub cholesky: Cholesky,
    /// `A^-1`, column-major `n x n` (symmetric, so also row-major).
    pub inverse: Mat<f64>,
}

fn to_mat(a: &[f64], n: usize) -> Mat<f64> {
    assert_eq!(a.len(), n * n, "matrix must be n x n");
    Mat::from_fn(n, n, |i, j| a[i * n + j])
}

fn llt(a: &Mat<f64>, stage: &'static str) -> Result<Llt<f64>> {
    Llt::new(a.as_ref(), Side::Lower).map_err(|e| Error::Numerical {
        stage,
        detail: format!(
            "Cholesky factorization failed ({e:?}): the matrix is not positive definite"
        ),
    })
}

impl Cholesky {
    /// Factors the row-major `n x n` matrix `a` (only its lower triangle is read).
    pub fn factor(a: &[f64], n: usize) -> Result<Self> {
        let m = to_mat(a, n);
        let l = llt(&m, "Cholesky factorization")?;
        Ok(Self { factor: l.L().to_owned() })
    }

    /// Factors `a` and also returns its inverse (for gradients that need `tr(A^-1 dA)`).
    pub fn factor_with_inverse(a: &[f64], n: usize) -> Result<FactorWithInverse> {
        let m = to_mat(a, n);
        let l = llt(&m, "Cholesky factorization")?;
        let inverse = l.inverse();
        Ok(FactorWithInverse { cholesky: Self { factor: l.L().to_owned() }, inverse })
    }

    /// Factors and inverts the symmetric matrix given by its lower triangle packed row by row
    /// (`packed[i (i + 1) / 2 + j]` is `A[i][j]` for `j <= i`).
    pub fn factor_with_inverse_packed(packed: &[f64], n: usize) -> Result<FactorWithInverse> {
        assert_eq!(packed.len(), n * (n + 1) / 2, "packed lower triangle of an n x n matrix");
        let m = Mat::from_fn(n, n, |i, j| {
            let (r, c) = if i >= j { (i, j) } else { (j, i) };
            packed[r * (r + 1) / 2 + c]
        });
        let l = llt(&m, "Cholesky factorization")?;
        let inverse = l.inverse();
        Ok(FactorWithInverse { cholesky: Self { factor: l.L().to_owned() }, inverse })
    }

    /// Dimension `n`.
    pub fn dim(&self) -> usize {
        self.factor.nrows()
    }

    /// Entry `L[i][j]`.
    pub fn at(&self, i: usize, j: usize) -> f64 {
        self.factor[(i, j)]
    }

    /// `log det A = 2 sum log L_ii`.
    pub fn log_det(&self) -> f64 {
        2.0 * (0..self.dim()).map(|i| self.factor[(i, i)].ln()).sum::<f64>()
    }

    /// Solves `L z = b` in place (forward substitution).
    pub fn solve_lower_in_place(&self, b: &mut [f64]) {
        let n = self.dim();
        assert_eq!(b.len(), n);
        for i in 0..n {
            let col_i = self.factor.col_as_slice(i);
            let bi = b[i] / col_i[i];
            b[i] = bi;
            for k in i + 1..n {
                b[k] -= col_i[k] * bi;
            }
        }
    }

    /// Solves `L^T z = b` in place (back substitution).
    pub fn solve_upper_in_place(&self, b: &mut [f64]) {
        let n = self.dim();
        assert_eq!(b.len(), n);
        for i in (0..n).rev() {
            let col_i = self.factor.col_as_slice(i);
            let mut s = b[i];
            for k in i + 1..n {
                s -= col_i[k] * b[k];
            }
            b[i] = s / col_i[i];
        }
    }

    /// Solves `A z = b` in place: `L y = b`, then `L^T z = y`, by faer's blocked triangular
    /// solves (a few times faster than the loops above at n in the hundreds).
    pub fn solve_in_place(&self, b: &mut [f64]) {
        let n = self.dim();
        assert_eq!(b.len(), n);
        let mut z = faer::MatMut::from_column_major_slice_mut(b, n, 1);
        faer::linalg::triangular_solve::solve_lower_triangular_in_place(
            self.factor.as_ref(),
            z.as_mut(),
            Par::Seq,
        );
        faer::linalg::triangular_solve::solve_upper_triangular_in_place(
            self.factor.transpose(),
            z,
            Par::Seq,
        );
    }

    /// Solves `L Z = B` for `m` right-hand sides given as the rows of the row-major `m x n`
    /// matrix `rows`; returns `Z` column-major as `n x m` (column `j` is the solution for row `j`).
    pub fn solve_lower_rows(&self, rows: &[f64], m: usize) -> Mat<f64> {
        let n = self.dim();
        assert_eq!(rows.len(), n * m);
        let mut z = Mat::from_fn(n, m, |i, j| rows[j * n + i]);
        faer::linalg::triangular_solve::solve_lower_triangular_in_place(
            self.factor.as_ref(),
            z.as_mut(),
            Par::Seq,
        );
        z
    }

    /// Solves `L Z = B` for `m` right-hand sides that `fill(j, column)` writes, column `j` of
    /// `B` (length `n`, zeroed) at a time; returns `Z` column-major as `n x m`. Equal to
    /// [`Cholesky::solve_lower_rows`] of the same columns, without the row-major copy.
    pub fn solve_lower_columns(
        &self,
        m: usize,
        mut fill: impl FnMut(usize, &mut [f64]),
    ) -> Mat<f64> {
        let n = self.dim();
        let mut z = Mat::zeros(n, m);
        for j in 0..m {
            fill(j, z.col_as_slice_mut(j));
        }
        faer::linalg::triangular_solve::solve_lower_triangular_in_place(
            self.factor.as_ref(),
            z.as_mut(),
            Par::Seq,
        );
        z
    }

    /// Extends the factor of `A` to the factor of `[[A, c], [c^T, d]]` in `O(n^2)`, without
    /// refactoring: the new row is `l = L^-1 c` and the new diagonal `sqrt(d - l^T l)`.
    pub fn extend(&mut self, column: &[f64], diagonal: f64) -> Result<()> {
        let n = self.dim();
        assert_eq!(column.len(), n);
        let mut l = column.to_vec();
        self.solve_lower_in_place(&mut l);
        let schur = diagonal - l.iter().map(|v| v * v).sum::<f64>();
        if !(schur > 0.0 && schur.is_finite()) {
            return Err(Error::Numerical {
                stage: "Cholesky update",
                detail: format!("the new pivot {schur:e} is not positive"),
            });
        }
        self.factor.resize_with(n + 1, n + 1, |_, _| 0.0);
        for (j, v) in l.iter().enumerate() {
            self.factor[(n, j)] = *v;
        }
        self.factor[(n, n)] = schur.sqrt();
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;

    fn random_spd(n: usize, rng: &mut Rng, ridge: f64) -> Vec<f64> {
        let b: Vec<f64> = (0..n * n).map(|_| rng.normal()).collect();
        let mut a = vec![0.0; n * n];
        for i in 0..n {
            for j in 0..n {
                a[i * n + j] = (0..n).map(|k| b[i * n + k] * b[j * n + k]).sum::<f64>();
            }
            a[i * n + i] += ridge;
        }
        a
    }

    /// Invariants: L L^T reproduces A, A solve(b) reproduces b, A A^-1 = I.
    #[test]
    fn factor_invariants() {
        let mut rng = Rng::seed_from_u64(11);
        for n in [1, 2, 7, 40] {
            let a = random_spd(n, &mut rng, 0.5);
            let fw = Cholesky::factor_with_inverse(&a, n).unwrap();
            let c = &fw.cholesky;
            for i in 0..n {
                for j in 0..n {
                    let llt: f64 = (0..n).map(|k| c.at(i, k) * c.at(j, k)).sum();
                    assert!((llt - a[i * n + j]).abs() < 1e-9 * (1.0 + a[i * n + j].abs()));
                    let ai: f64 = (0..n).map(|k| a[i * n + k] * fw.inverse[(k, j)]).sum();
                    let id = if i == j { 1.0 } else { 0.0 };
                    assert!((ai - id).abs() < 1e-8, "A A^-1 [{i}][{j}] = {ai}");
                }
            }
            let b: Vec<f64> = (0..n).map(|_| rng.normal()).collect();
            let mut z = b.clone();
            c.solve_in_place(&mut z);
            for i in 0..n {
                let az: f64 = (0..n).map(|k| a[i * n + k] * z[k]).sum();
                assert!((az - b[i]).abs() < 1e-8);
            }
        }
    }

    /// log det of diag(1, 2, 3) is ln 6.
    #[test]
    fn log_det_of_diagonal() {
        let a = [1.0, 0.0, 0.0, 0.0, 2.0, 0.0, 0.0, 0.0, 3.0];
        let c = Cholesky::factor(&a, 3).unwrap();
        assert!((c.log_det() - 6f64.ln()).abs() < 1e-14);
    }

    /// Extending a factor one row at a time gives the factor of the whole matrix.
    #[test]
    fn extend_matches_full_factor() {
        let mut rng = Rng::seed_from_u64(5);
        let n = 12;
        let a = random_spd(n, &mut rng, 1.0);
        let full = Cholesky::factor(&a, n).unwrap();
        let mut inc = Cholesky::factor(&[a[0]], 1).unwrap();
        for k in 1..n {
            let col: Vec<f64> = (0..k).map(|j| a[k * n + j]).collect();
            inc.extend(&col, a[k * n + k]).unwrap();
        }
        for i in 0..n {
            for j in 0..=i {
                assert!((inc.at(i, j) - full.at(i, j)).abs() < 1e-10);
            }
        }
    }

    /// Near-singular cases: a matrix of all ones (rank 1) is refused with a numerical error,
    /// and the same matrix plus a 1e-6 ridge (the GP's noise floor) factors fine.
    #[test]
    fn near_singular() {
        let n = 30;
        let ones = vec![1.0; n * n];
        assert!(matches!(Cholesky::factor(&ones, n), Err(Error::Numerical { .. })));
        let mut ridged = ones.clone();
        for i in 0..n {
            ridged[i * n + i] += 1e-6;
        }
        let c = Cholesky::factor(&ridged, n).unwrap();
        assert!(c.log_det().is_finite());
        // Extending with a duplicate of an existing row needs the ridge too.
        let mut c1 = Cholesky::factor(&[1.0 + 1e-6], 1).unwrap();
        assert!(c1.extend(&[1.0], 1.0 + 1e-6).is_ok());
        let mut c2 = Cholesky::factor(&[1.0], 1).unwrap();
        assert!(matches!(c2.extend(&[1.0], 1.0), Err(Error::Numerical { .. })));
    }

    #[test]
    fn solve_lower_rows_matches_vector_solve() {
        let mut rng = Rng::seed_from_u64(9);
        let n = 9;
        let a = random_spd(n, &mut rng, 1.0);
        let c = Cholesky::factor(&a, n).unwrap();
        let m = 4;
        let rows: Vec<f64> = (0..n * m).map(|_| rng.normal()).collect();
        let z = c.solve_lower_rows(&rows, m);
        for j in 0..m {
            let mut b = rows[j * n..(j + 1) * n].to_vec();
            c.solve_lower_in_place(&mut b);
            for i in 0..n {
                assert!((z[(i, j)] - b[i]).abs() < 1e-12);
            }
        }
    }
}
