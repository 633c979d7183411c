//! Benchmark functions for minimization with known global optima.
//!
//! Definitions, default boxes and optima follow Surjanovic, S. & Bingham, D., *Virtual Library of
//! Simulation Experiments: Test Functions and Datasets*, Simon Fraser University,
//! <https://www.sfu.ca/~ssurjano/optimization.html> (cited below as "VLSE"). Where VLSE gives an
//! optimum to 5-6 digits, [`TestFunction::minimum`] and [`TestFunction::minimizers`] return the
//! optimum refined to double precision (Newton's method on the analytic gradient, started at the
//! published minimizer, with `mpmath` at 40 digits), so that regret `f(x) - minimum()` is never
//! negative by more than rounding. Each such refinement is stated on the function and checked by
//! the tests against the published digits.
//!
//! All points are in the function's own ("user") units, inside [`TestFunction::bounds`].
//!
//! ```
//! use ibo_core::functions::by_name;
//! let branin = by_name("Branin", None).unwrap();
//! assert_eq!(branin.dim(), 2);
//! let best = branin.minimizers()[0].clone();
//! assert!((branin.value(&best) - branin.minimum()).abs() < 1e-12);
//! ```

use crate::error::{invalid, Error, Result};
use std::f64::consts::{E, PI};

/// A deterministic function of `dim()` real variables to be minimized, with a known optimum.
pub trait TestFunction: Send + Sync {
    /// Canonical name as listed in [`NAMES`], e.g. `"hartmann6"`.
    fn name(&self) -> &str;
    /// Number of input variables `d`.
    fn dim(&self) -> usize;
    /// The published default search box: `d` pairs `(lower, upper)` in user units.
    fn bounds(&self) -> Vec<(f64, f64)>;
    /// The function value at `x` (length `d`, user units). Lower is better.
    ///
    /// # Panics
    /// If `x.len() != self.dim()`; callers validate points against the space first.
    fn value(&self, x: &[f64]) -> f64;
    /// The known global minimum value.
    fn minimum(&self) -> f64;
    /// Every known global minimizer inside [`bounds`](TestFunction::bounds), each of length `d`.
    fn minimizers(&self) -> Vec<Vec<f64>>;
}

/// Names accepted by [`by_name`] (canonical spelling; matching ignores case and treats `-` as `_`).
pub const NAMES: &[&str] = &[
    "branin",
    "hartmann3",
    "hartmann6",
    "ackley",
    "rosenbrock",
    "levy",
    "sphere",
    "styblinski_tang",
    "rastrigin",
];

/// Looks up a benchmark function by name.
///
/// `name` is matched case-insensitively, with `-` and `_` interchangeable (`"Styblinski-Tang"`
/// finds `styblinski_tang`). `dim`: `None` gives the function's default dimension (2 for the
/// functions defined for any `d`); `Some(d)` chooses `d` for those functions, and for the
/// fixed-dimension ones (branin, hartmann3, hartmann6) must equal their dimension.
///
/// # Errors
/// [`Error::Unknown`] for a name not in [`NAMES`]; [`Error::InvalidConfig`] (`"dim"`) for
/// `d == 0`, for `d` differing from a fixed dimension, and for rosenbrock with `d < 2`.
pub fn by_name(name: &str, dim: Option<usize>) -> Result<Box<dyn TestFunction>> {
    let key = name.trim().to_ascii_lowercase().replace('-', "_");
    if dim == Some(0) {
        return Err(invalid("dim", "the dimension must be at least 1; pass a positive --dim"));
    }
    let fixed = |function: Box<dyn TestFunction>| match dim {
        Some(d) if d != function.dim() => Err(invalid(
            "dim",
            format!(
                "{} is defined only in {} dimensions, not {d}; omit the dimension or pass {}",
                function.name(),
                function.dim(),
                function.dim()
            ),
        )),
        _ => Ok(function),
    };
    let d = dim.unwrap_or(2);
    match key.as_str() {
        "branin" => fixed(Box::new(Branin)),
        "hartmann3" => fixed(Box::new(Hartmann3)),
        "hartmann6" => fixed(Box::new(Hartmann6)),
        "ackley" => Ok(Box::new(Ackley::new(d)?)),
        "rosenbrock" => Ok(Box::new(Rosenbrock::new(d)?)),
        "levy" => Ok(Box::new(Levy::new(d)?)),
        "sphere" => Ok(Box::new(Sphere::new(d)?)),
        "styblinski_tang" => Ok(Box::new(StyblinskiTang::new(d)?)),
        "rastrigin" => Ok(Box::new(Rastrigin::new(d)?)),
        _ => Err(Error::Unknown {
            kind: "function",
            name: name.to_string(),
            allowed: NAMES.join(", "),
        }),
    }
}

fn check_len(function: &dyn TestFunction, x: &[f64]) {
    assert_eq!(
        x.len(),
        function.dim(),
        "{} takes {} coordinates, got {}",
        function.name(),
        function.dim(),
        x.len()
    );
}

/// `dim` if it is at least `min` (1 for most functions, 2 for Rosenbrock's sum of pairs).
fn at_least(name: &str, dim: usize, min: usize) -> Result<usize> {
    if dim >= min.max(1) {
        Ok(dim)
    } else if min <= 1 {
        Err(invalid("dim", "the dimension must be at least 1; pass a positive --dim"))
    } else {
        Err(invalid(
            "dim",
            format!("{name} needs at least {min} dimensions, got {dim}; pass --dim {min} or more"),
        ))
    }
}

// ---------------------------------------------------------------------------------------------
// Branin
// ---------------------------------------------------------------------------------------------

/// Branin (Branin-Hoo) function, 2-D, on `[-5, 10] x [0, 15]` (VLSE, "branin"):
///
/// `f(x) = a (x2 - b x1^2 + c x1 - r)^2 + s (1 - t) cos(x1) + s` with `a = 1`,
/// `b = 5.1 / (4 pi^2)`, `c = 5 / pi`, `r = 6`, `s = 10`, `t = 1 / (8 pi)`.
///
/// Minimum `s t = 5 / (4 pi) = 0.397887...` (VLSE: 0.397887), attained where the square vanishes
/// and `cos(x1) = -1`: exactly at `(-pi, 12.275)`, `(pi, 2.275)` and `(3 pi, 2.475)`
/// (VLSE: `(9.42478, 2.475)`).
#[derive(Debug, Clone, Copy, Default)]
pub struct Branin;

impl TestFunction for Branin {
    fn name(&self) -> &str {
        "branin"
    }
    fn dim(&self) -> usize {
        2
    }
    fn bounds(&self) -> Vec<(f64, f64)> {
        vec![(-5.0, 10.0), (0.0, 15.0)]
    }
    fn value(&self, x: &[f64]) -> f64 {
        check_len(self, x);
        let (b, c, r, s, t) = (5.1 / (4.0 * PI * PI), 5.0 / PI, 6.0, 10.0, 1.0 / (8.0 * PI));
        let square = x[1] - b * x[0] * x[0] + c * x[0] - r;
        square * square + s * (1.0 - t) * x[0].cos() + s
    }
    fn minimum(&self) -> f64 {
        5.0 / (4.0 * PI)
    }
    fn minimizers(&self) -> Vec<Vec<f64>> {
        vec![vec![-PI, 12.275], vec![PI, 2.275], vec![3.0 * PI, 2.475]]
    }
}

// ---------------------------------------------------------------------------------------------
// Hartmann
// ---------------------------------------------------------------------------------------------

/// Weights `alpha` shared by the 3-D and 6-D Hartmann functions (VLSE).
const HARTMANN_ALPHA: [f64; 4] = [1.0, 1.2, 3.0, 3.2];

/// `f(x) = -sum_i alpha_i exp(-sum_j a_ij (x_j - p_ij)^2)`, the common Hartmann form.
fn hartmann<const D: usize>(a: &[[f64; D]; 4], p: &[[f64; D]; 4], x: &[f64]) -> f64 {
    -(0..4)
        .map(|i| {
            let exponent: f64 = (0..D).map(|j| a[i][j] * (x[j] - p[i][j]).powi(2)).sum();
            HARTMANN_ALPHA[i] * (-exponent).exp()
        })
        .sum::<f64>()
}

const HARTMANN3_A: [[f64; 3]; 4] =
    [[3.0, 10.0, 30.0], [0.1, 10.0, 35.0], [3.0, 10.0, 30.0], [0.1, 10.0, 35.0]];
const HARTMANN3_P: [[f64; 3]; 4] = [
    [0.3689, 0.1170, 0.2673],
    [0.4699, 0.4387, 0.7470],
    [0.1091, 0.8732, 0.5547],
    [0.0381, 0.5743, 0.8828],
];

/// Hartmann 3-D function on `[0, 1]^3` (VLSE, "hart3"), with VLSE's `alpha`, `A` and `P`.
///
/// VLSE: minimum -3.86278 at `(0.114614, 0.555649, 0.852547)`. Refined (see the module docs):
/// minimum -3.8627797873326625 at `(0.11458887665506897, 0.55564889461693004,
/// 0.85254698468667744)`; the function is flat along `x1` there, hence the 4th-digit change.
#[derive(Debug, Clone, Copy, Default)]
pub struct Hartmann3;

impl TestFunction for Hartmann3 {
    fn name(&self) -> &str {
        "hartmann3"
    }
    fn dim(&self) -> usize {
        3
    }
    fn bounds(&self) -> Vec<(f64, f64)> {
        vec![(0.0, 1.0); 3]
    }
    fn value(&self, x: &[f64]) -> f64 {
        check_len(self, x);
        hartmann(&HARTMANN3_A, &HARTMANN3_P, x)
    }
    fn minimum(&self) -> f64 {
        -3.8627797873326624
    }
    fn minimizers(&self) -> Vec<Vec<f64>> {
        vec![vec![0.11458887665506896, 0.55564889461693, 0.8525469846866774]]
    }
}

const HARTMANN6_A: [[f64; 6]; 4] = [
    [10.0, 3.0, 17.0, 3.5, 1.7, 8.0],
    [0.05, 10.0, 17.0, 0.1, 8.0, 14.0],
    [3.0, 3.5, 1.7, 10.0, 17.0, 8.0],
    [17.0, 8.0, 0.05, 10.0, 0.1, 14.0],
];
const HARTMANN6_P: [[f64; 6]; 4] = [
    [0.1312, 0.1696, 0.5569, 0.0124, 0.8283, 0.5886],
    [0.2329, 0.4135, 0.8307, 0.3736, 0.1004, 0.9991],
    [0.2348, 0.1451, 0.3522, 0.2883, 0.3047, 0.6650],
    [0.4047, 0.8828, 0.8732, 0.5743, 0.1091, 0.0381],
];

/// Hartmann 6-D function on `[0, 1]^6` (VLSE, "hart6"), with VLSE's `alpha`, `A` and `P`
/// (the unscaled form, not VLSE's rescaled variant).
///
/// VLSE: minimum -3.32237 at `(0.20169, 0.150011, 0.476874, 0.275332, 0.311652, 0.6573)`.
/// Refined (see the module docs): minimum -3.3223680114155148 at `(0.20168951100670542,
/// 0.15001069182345797, 0.47687397422189699, 0.27533243049405607, 0.31165161660011324,
/// 0.65730053406562031)`.
#[derive(Debug, Clone, Copy, Default)]
pub struct Hartmann6;

impl TestFunction for Hartmann6 {
    fn name(&self) -> &str {
        "hartmann6"
    }
    fn dim(&self) -> usize {
        6
    }
    fn bounds(&self) -> Vec<(f64, f64)> {
        vec![(0.0, 1.0); 6]
    }
    fn value(&self, x: &[f64]) -> f64 {
        check_len(self, x);
        hartmann(&HARTMANN6_A, &HARTMANN6_P, x)
    }
    fn minimum(&self) -> f64 {
        -3.3223680114155147
    }
    fn minimizers(&self) -> Vec<Vec<f64>> {
        vec![vec![
            0.20168951100670543,
            0.15001069182345797,
            0.476873974221897,
            0.2753324304940561,
            0.31165161660011326,
            0.6573005340656203,
        ]]
    }
}

// ---------------------------------------------------------------------------------------------
// Functions defined for any dimension
// ---------------------------------------------------------------------------------------------

/// The parts every function defined in any dimension shares: the struct holding `d`, a
/// validating constructor, and the [`TestFunction`] impl on the box `[lo, hi]^d` whose
/// minimizer repeats one coordinate. `value` sees the point `x` and `d` as `f64`.
macro_rules! any_dimension {
    (
        $(#[$doc:meta])*
        $type:ident, $name:literal, min_dim $min_dim:literal, box ($lo:expr, $hi:expr),
        value |$x:ident, $d:ident| $value:expr,
        minimum |$dm:ident| $minimum:expr,
        argmin $argmin:expr
    ) => {
        $(#[$doc])*
        #[derive(Debug, Clone, Copy)]
        pub struct $type {
            dim: usize,
        }

        impl $type {
            #[doc = concat!("In `dim` dimensions; errors if `dim < ", stringify!($min_dim), "`.")]
            pub fn new(dim: usize) -> Result<Self> {
                Ok(Self { dim: at_least($name, dim, $min_dim)? })
            }
        }

        impl TestFunction for $type {
            fn name(&self) -> &str {
                $name
            }
            fn dim(&self) -> usize {
                self.dim
            }
            fn bounds(&self) -> Vec<(f64, f64)> {
                vec![($lo, $hi); self.dim]
            }
            fn value(&self, $x: &[f64]) -> f64 {
                check_len(self, $x);
                let $d = self.dim as f64;
                $value
            }
            fn minimum(&self) -> f64 {
                let $dm = self.dim as f64;
                $minimum
            }
            fn minimizers(&self) -> Vec<Vec<f64>> {
                vec![vec![$argmin; self.dim]]
            }
        }
    };
}

any_dimension! {
    /// Ackley function in `d >= 1` dimensions on `[-32.768, 32.768]^d` (VLSE, "ackley"), with the
    /// recommended `a = 20`, `b = 0.2`, `c = 2 pi`:
    ///
    /// `f(x) = -a exp(-b sqrt(mean(x_i^2))) - exp(mean(cos(c x_i))) + a + e`.
    ///
    /// Minimum 0 at the origin.
    Ackley, "ackley", min_dim 1, box (-32.768, 32.768),
    value |x, d| {
        let (a, b, c) = (20.0, 0.2, 2.0 * PI);
        let mean_square = x.iter().map(|v| v * v).sum::<f64>() / d;
        let mean_cos = x.iter().map(|v| (c * v).cos()).sum::<f64>() / d;
        -a * (-b * mean_square.sqrt()).exp() - mean_cos.exp() + a + E
    },
    minimum |_d| 0.0,
    argmin 0.0
}

any_dimension! {
    /// Rosenbrock function in `d >= 2` dimensions on `[-5, 10]^d` (VLSE, "rosen"):
    ///
    /// `f(x) = sum_{i=1}^{d-1} [100 (x_{i+1} - x_i^2)^2 + (x_i - 1)^2]`.
    ///
    /// Minimum 0 at `(1, ..., 1)`.
    Rosenbrock, "rosenbrock", min_dim 2, box (-5.0, 10.0),
    value |x, _d| {
        x.windows(2).map(|w| 100.0 * (w[1] - w[0] * w[0]).powi(2) + (w[0] - 1.0).powi(2)).sum()
    },
    minimum |_d| 0.0,
    argmin 1.0
}

any_dimension! {
    /// Levy function in `d >= 1` dimensions on `[-10, 10]^d` (VLSE, "levy"): with
    /// `w_i = 1 + (x_i - 1) / 4`,
    ///
    /// `f(x) = sin^2(pi w_1) + sum_{i=1}^{d-1} (w_i - 1)^2 [1 + 10 sin^2(pi w_i + 1)]
    ///         + (w_d - 1)^2 [1 + sin^2(2 pi w_d)]`.
    ///
    /// Minimum 0 at `(1, ..., 1)`.
    Levy, "levy", min_dim 1, box (-10.0, 10.0),
    value |x, _d| {
        let w: Vec<f64> = x.iter().map(|v| 1.0 + (v - 1.0) / 4.0).collect();
        let (last, rest) = w.split_last().expect("at least one coordinate");
        let first = (PI * w[0]).sin().powi(2);
        let middle: f64 = rest
            .iter()
            .map(|wi| (wi - 1.0).powi(2) * (1.0 + 10.0 * (PI * wi + 1.0).sin().powi(2)))
            .sum();
        let tail = (last - 1.0).powi(2) * (1.0 + (2.0 * PI * last).sin().powi(2));
        first + middle + tail
    },
    minimum |_d| 0.0,
    argmin 1.0
}

any_dimension! {
    /// Sphere function `f(x) = sum x_i^2` in `d >= 1` dimensions on `[-5.12, 5.12]^d`
    /// (VLSE, "spheref"). Minimum 0 at the origin.
    Sphere, "sphere", min_dim 1, box (-5.12, 5.12),
    value |x, _d| x.iter().map(|v| v * v).sum(),
    minimum |_d| 0.0,
    argmin 0.0
}

/// Per-coordinate minimizer of the Styblinski-Tang function: the root of
/// `4 x^3 - 32 x + 5 = 0` near -2.9 (VLSE: -2.903534), refined with `mpmath.findroot` at 40 digits.
const STYBLINSKI_TANG_ARGMIN: f64 = -2.903534027771177;
/// `(x^4 - 16 x^2 + 5 x) / 2` at [`STYBLINSKI_TANG_ARGMIN`], from the same `mpmath` computation.
const STYBLINSKI_TANG_MIN_PER_DIM: f64 = -39.16616570377141;

any_dimension! {
    /// Styblinski-Tang function in `d >= 1` dimensions on `[-5, 5]^d` (VLSE, "stybtang"):
    ///
    /// `f(x) = (1/2) sum (x_i^4 - 16 x_i^2 + 5 x_i)`.
    ///
    /// Minimum `-39.166165703771415 d` at `x_i = -2.903534027771177` for all `i`. VLSE prints the
    /// minimum as `-39.16599 d`, but its own formula at its own minimizer (-2.903534) gives
    /// -39.16617 per coordinate, so we return the value of the formula (1.7e-4 per coordinate
    /// lower).
    StyblinskiTang, "styblinski_tang", min_dim 1, box (-5.0, 5.0),
    value |x, _d| 0.5 * x.iter().map(|v| v.powi(4) - 16.0 * v * v + 5.0 * v).sum::<f64>(),
    minimum |d| STYBLINSKI_TANG_MIN_PER_DIM * d,
    argmin STYBLINSKI_TANG_ARGMIN
}

any_dimension! {
    /// Rastrigin function in `d >= 1` dimensions on `[-5.12, 5.12]^d` (VLSE, "rastr"):
    ///
    /// `f(x) = 10 d + sum (x_i^2 - 10 cos(2 pi x_i))`.
    ///
    /// Minimum 0 at the origin.
    Rastrigin, "rastrigin", min_dim 1, box (-5.12, 5.12),
    value |x, d| 10.0 * d + x.iter().map(|v| v * v - 10.0 * (2.0 * PI * v).cos()).sum::<f64>(),
    minimum |_d| 0.0,
    argmin 0.0
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_abs_diff_eq;

    fn function(name: &str, dim: Option<usize>) -> Box<dyn TestFunction> {
        match by_name(name, dim) {
            Ok(f) => f,
            Err(e) => panic!("by_name({name:?}, {dim:?}) failed: {e}"),
        }
    }

    /// Every listed function at its default dimension and at d = 3 and 5 where allowed.
    fn all_functions() -> Vec<Box<dyn TestFunction>> {
        let mut out = Vec::new();
        for name in NAMES {
            out.push(function(name, None));
            if !matches!(*name, "branin" | "hartmann3" | "hartmann6") {
                out.push(function(name, Some(3)));
                out.push(function(name, Some(5)));
            }
        }
        out
    }

    /// The returned minimizers attain the returned minimum (both are exact or refined to double
    /// precision, so the tolerance is rounding only), lie in the box, and have length `dim`.
    #[test]
    fn minimizers_attain_minimum_inside_bounds() {
        for f in all_functions() {
            let bounds = f.bounds();
            assert_eq!(bounds.len(), f.dim(), "{}", f.name());
            for x in f.minimizers() {
                assert_eq!(x.len(), f.dim(), "{}", f.name());
                assert_abs_diff_eq!(f.value(&x), f.minimum(), epsilon = 1e-12);
                for (v, (lo, hi)) in x.iter().zip(&bounds) {
                    assert!(lo <= v && v <= hi, "{}: {v} outside [{lo}, {hi}]", f.name());
                }
            }
        }
    }

    /// No point at distance 1e-4 along any axis from a minimizer is lower: the refined minimizers
    /// are (local) minima, not just points with the right value.
    #[test]
    fn minimizers_are_local_minima() {
        for f in all_functions() {
            for x in f.minimizers() {
                for i in 0..f.dim() {
                    for step in [-1e-4, 1e-4] {
                        let mut y = x.clone();
                        y[i] += step;
                        assert!(f.value(&y) >= f.value(&x), "{} moves down along {i}", f.name());
                    }
                }
            }
        }
    }

    /// The published VLSE optima (5-6 digits) agree with ours to their printed precision.
    #[test]
    fn published_optima() {
        let branin = function("branin", None);
        assert_abs_diff_eq!(branin.minimum(), 0.397887, epsilon = 1e-6);
        assert_abs_diff_eq!(branin.value(&[9.42478, 2.475]), 0.397887, epsilon = 1e-5);

        let hartmann3 = function("hartmann3", None);
        assert_abs_diff_eq!(hartmann3.minimum(), -3.86278, epsilon = 1e-5);
        assert_abs_diff_eq!(
            hartmann3.value(&[0.114614, 0.555649, 0.852547]),
            -3.86278,
            epsilon = 1e-5
        );

        let hartmann6 = function("hartmann6", None);
        assert_abs_diff_eq!(hartmann6.minimum(), -3.32237, epsilon = 1e-5);
        assert_abs_diff_eq!(
            hartmann6.value(&[0.20169, 0.150011, 0.476874, 0.275332, 0.311652, 0.6573]),
            -3.32237,
            epsilon = 1e-5
        );

        // VLSE prints -39.16599 d with minimizer -2.903534; its minimizer gives -39.16617 per
        // coordinate (see `StyblinskiTang`), so check the minimizer and our value here.
        let styblinski_tang = function("styblinski-tang", Some(4));
        assert_abs_diff_eq!(
            styblinski_tang.value(&[-2.903534; 4]),
            4.0 * -39.166166,
            epsilon = 1e-5
        );
        assert_abs_diff_eq!(styblinski_tang.minimum(), 4.0 * -39.16599, epsilon = 4.0 * 2e-4);
    }

    /// Values away from the optimum. Closed forms are derived in the comments; the Hartmann values
    /// are from an independent `mpmath` (40-digit) transcription of the VLSE formula.
    #[test]
    fn values_at_other_points() {
        let cases: &[(&str, Option<usize>, &[f64], f64)] = &[
            // Branin (0, 0): (0 - 6)^2 + 10 (1 - 1/(8 pi)) + 10 = 56 - 5/(4 pi).
            ("branin", None, &[0.0, 0.0], 56.0 - 5.0 / (4.0 * PI)),
            ("hartmann3", None, &[0.5, 0.5, 0.5], -0.6280220150705942),
            ("hartmann3", None, &[0.0, 0.0, 0.0], -0.06797411659013468),
            ("hartmann6", None, &[0.5; 6], -0.5053149917022332),
            ("hartmann6", None, &[0.0; 6], -0.00508911288366444),
            // Ackley (1, 1): mean x^2 = 1, mean cos(2 pi) = 1, so 20 (1 - e^-0.2).
            ("ackley", None, &[1.0, 1.0], 3.625384938440363),
            // Rosenbrock (0, 0): 100 * 0 + 1; (-1, 1): 0 + 4; (0, 0, 0): two terms of 1.
            ("rosenbrock", None, &[0.0, 0.0], 1.0),
            ("rosenbrock", None, &[-1.0, 1.0], 4.0),
            ("rosenbrock", Some(3), &[0.0, 0.0, 0.0], 2.0),
            // Levy (0, 0): w = 3/4, sin^2(3 pi/4) = 1/2,
            // 1/16 (1 + 10 sin^2(3 pi/4 + 1)) + 1/16 (1 + sin^2(3 pi/2)); mpmath: 0.7158445541...
            ("levy", None, &[0.0, 0.0], 0.7158445541169745),
            // Sphere (1, 2, 3) = 1 + 4 + 9.
            ("sphere", Some(3), &[1.0, 2.0, 3.0], 14.0),
            // Styblinski-Tang (1, 1): 2 * (1 - 16 + 5) / 2; (0, 0) = 0.
            ("styblinski_tang", None, &[1.0, 1.0], -10.0),
            ("styblinski_tang", None, &[0.0, 0.0], 0.0),
            // Rastrigin (1, 1): 20 + 2 (1 - 10); (0.5, 0.5): 20 + 2 (0.25 + 10).
            ("rastrigin", None, &[1.0, 1.0], 2.0),
            ("rastrigin", None, &[0.5, 0.5], 40.5),
        ];
        for &(name, dim, x, expected) in cases {
            let f = function(name, dim);
            assert_abs_diff_eq!(f.value(x), expected, epsilon = 1e-12 * expected.abs().max(1.0));
        }
    }

    #[test]
    fn names_are_matched_loosely() {
        assert_eq!(function("Styblinski-Tang", None).name(), "styblinski_tang");
        assert_eq!(function("HARTMANN6", None).name(), "hartmann6");
        assert_eq!(function(" levy ", Some(4)).dim(), 4);
        for name in NAMES {
            let f = function(name, None);
            assert_eq!(f.name(), *name);
            let expected_dim = match *name {
                "hartmann3" => 3,
                "hartmann6" => 6,
                _ => 2,
            };
            assert_eq!(f.dim(), expected_dim, "{name}");
        }
    }

    #[test]
    fn by_name_errors() {
        match by_name("bananas", None) {
            Err(Error::Unknown { kind: "function", name, allowed }) => {
                assert_eq!(name, "bananas");
                assert!(allowed.contains("hartmann6") && allowed.contains("styblinski_tang"));
            }
            other => {
                panic!("expected Error::Unknown, got {:?}", other.map(|f| f.name().to_owned()))
            }
        }
        for (name, dim) in [
            ("branin", 3),
            ("hartmann6", 2),
            ("hartmann3", 0),
            ("ackley", 0),
            ("sphere", 0),
            ("rosenbrock", 1),
        ] {
            match by_name(name, Some(dim)) {
                Err(Error::InvalidConfig { name: "dim", .. }) => {}
                other => panic!(
                    "{name} with dim {dim}: expected InvalidConfig(dim), got {:?}",
                    other.map(|f| f.dim())
                ),
            }
        }
        // Fixed-dimension functions accept their own dimension.
        assert_eq!(function("branin", Some(2)).dim(), 2);
        assert_eq!(function("hartmann6", Some(6)).dim(), 6);
    }

    #[test]
    #[should_panic(expected = "branin takes 2 coordinates, got 3")]
    fn wrong_length_panics_with_message() {
        Branin.value(&[0.0, 0.0, 0.0]);
    }
}
