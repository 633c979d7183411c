//! A small limited-memory BFGS minimizer for box-constrained problems: projected L-BFGS with a
//! backtracking Armijo line search along the projected path (in the spirit of Byrd, Lu, Nocedal
//! and Zhu's L-BFGS-B, without its Cauchy-point subproblem). Used for the marginal likelihood
//! (in log space) and for polishing acquisition maxima (in the unit cube).

/// Stopping rules and memory size.
#[derive(Debug, Clone, Copy)]
pub struct LbfgsOptions {
    /// Maximum number of iterations (each costs one or more function evaluations).
    pub max_iterations: usize,
    /// Maximum number of function evaluations in total.
    pub max_evaluations: usize,
    /// Stop when the largest projected-gradient component is below this.
    pub gradient_tolerance: f64,
    /// Stop when an iteration improves `f` by less than `value_tolerance * (1 + |f|)`.
    pub value_tolerance: f64,
    /// Number of correction pairs kept.
    pub memory: usize,
    /// Length of the first step along the steepest-descent direction (before any curvature is
    /// known), capped at a tenth of the widest bound. Small for warm starts that are already
    /// close to the optimum.
    pub first_step: f64,
}

impl Default for LbfgsOptions {
    fn default() -> Self {
        Self {
            max_iterations: 100,
            max_evaluations: 200,
            gradient_tolerance: 1e-6,
            value_tolerance: 1e-9,
            memory: 8,
            first_step: 1.0,
        }
    }
}

/// Result of a minimization.
#[derive(Debug, Clone)]
pub struct LbfgsResult {
    /// The best point found.
    pub x: Vec<f64>,
    /// The objective's value there.
    pub value: f64,
    /// Iterations taken.
    pub iterations: usize,
    /// Objective evaluations made.
    pub evaluations: usize,
}

fn project(x: &mut [f64], bounds: &[(f64, f64)]) {
    for (v, (lo, hi)) in x.iter_mut().zip(bounds) {
        *v = v.clamp(*lo, *hi);
    }
}

/// Largest component of the projected gradient (zero for components at an active bound whose
/// gradient points outward).
fn projected_gradient_norm(x: &[f64], g: &[f64], bounds: &[(f64, f64)]) -> f64 {
    x.iter()
        .zip(g)
        .zip(bounds)
        .map(
            |((xi, gi), (lo, hi))| {
                if (*xi <= *lo && *gi > 0.0) || (*xi >= *hi && *gi < 0.0) {
                    0.0
                } else {
                    gi.abs()
                }
            },
        )
        .fold(0.0, f64::max)
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Minimizes `f` over the box `bounds` from `x0` (projected into the box first).
/// `f` returns the value and the gradient; a non-finite value is treated as "too far" by the
/// line search. Returns the best point seen.
pub fn minimize<F>(
    mut f: F,
    x0: &[f64],
    bounds: &[(f64, f64)],
    options: LbfgsOptions,
) -> LbfgsResult
where
    F: FnMut(&[f64]) -> Option<(f64, Vec<f64>)>,
{
    let n = x0.len();
    let mut x = x0.to_vec();
    project(&mut x, bounds);
    let mut evaluations = 1;
    let Some((mut fx, mut g)) =
        f(&x).filter(|(v, g)| v.is_finite() && g.iter().all(|t| t.is_finite()))
    else {
        return LbfgsResult { x, value: f64::INFINITY, iterations: 0, evaluations };
    };
    let mut s_hist: Vec<Vec<f64>> = Vec::new();
    let mut y_hist: Vec<Vec<f64>> = Vec::new();
    let mut iterations = 0;
    while iterations < options.max_iterations && evaluations < options.max_evaluations {
        if projected_gradient_norm(&x, &g, bounds) < options.gradient_tolerance {
            break;
        }
        iterations += 1;
        // Free variables: not pinned at a bound by the gradient.
        let free: Vec<bool> = (0..n)
            .map(|i| !((x[i] <= bounds[i].0 && g[i] > 0.0) || (x[i] >= bounds[i].1 && g[i] < 0.0)))
            .collect();
        // Two-loop recursion on the free subspace.
        let mut q: Vec<f64> = (0..n).map(|i| if free[i] { g[i] } else { 0.0 }).collect();
        let k = s_hist.len();
        let mut alphas = vec![0.0; k];
        for idx in (0..k).rev() {
            let rho = 1.0 / dot(&y_hist[idx], &s_hist[idx]);
            alphas[idx] = rho * dot(&s_hist[idx], &q);
            for i in 0..n {
                q[i] -= alphas[idx] * y_hist[idx][i];
            }
        }
        let gamma = if k > 0 {
            dot(&s_hist[k - 1], &y_hist[k - 1]) / dot(&y_hist[k - 1], &y_hist[k - 1])
        } else {
            // First step: move at most a unit (or a tenth of the box) along -g.
            let gnorm = dot(&g, &g).sqrt().max(1e-300);
            let widest = bounds.iter().map(|(lo, hi)| hi - lo).fold(0.0, f64::max).min(1e3);
            (0.1 * widest).min(options.first_step) / gnorm
        };
        for v in q.iter_mut() {
            *v *= gamma;
        }
        for idx in 0..k {
            let rho = 1.0 / dot(&y_hist[idx], &s_hist[idx]);
            let beta = rho * dot(&y_hist[idx], &q);
            for i in 0..n {
                q[i] += (alphas[idx] - beta) * s_hist[idx][i];
            }
        }
        let mut direction: Vec<f64> = (0..n).map(|i| if free[i] { -q[i] } else { 0.0 }).collect();
        if dot(&direction, &g) >= 0.0 {
            // Not a descent direction: restart from steepest descent.
            s_hist.clear();
            y_hist.clear();
            let gnorm = dot(&g, &g).sqrt().max(1e-300);
            direction = (0..n).map(|i| if free[i] { -g[i] / gnorm } else { 0.0 }).collect();
        }
        // Backtracking along the projected path.
        let mut step = 1.0;
        let mut accepted = None;
        for _ in 0..30 {
            if evaluations >= options.max_evaluations {
                break;
            }
            let mut trial: Vec<f64> = (0..n).map(|i| x[i] + step * direction[i]).collect();
            project(&mut trial, bounds);
            let moved: Vec<f64> = (0..n).map(|i| trial[i] - x[i]).collect();
            let decrease = dot(&g, &moved);
            if decrease >= 0.0 && dot(&moved, &moved) == 0.0 {
                break;
            }
            evaluations += 1;
            if let Some((ft, gt)) = f(&trial) {
                if ft.is_finite() && gt.iter().all(|t| t.is_finite()) && ft <= fx + 1e-4 * decrease
                {
                    accepted = Some((trial, ft, gt, moved));
                    break;
                }
            }
            step *= 0.5;
        }
        let Some((x_new, f_new, g_new, s)) = accepted else { break };
        let y: Vec<f64> = (0..n).map(|i| g_new[i] - g[i]).collect();
        let sy = dot(&s, &y);
        if sy > 1e-10 * dot(&s, &s).sqrt() * dot(&y, &y).sqrt() {
            if s_hist.len() == options.memory {
                s_hist.remove(0);
                y_hist.remove(0);
            }
            s_hist.push(s);
            y_hist.push(y);
        }
        let improvement = fx - f_new;
        x = x_new;
        fx = f_new;
        g = g_new;
        if improvement < options.value_tolerance * (1.0 + fx.abs()) {
            break;
        }
    }
    LbfgsResult { x, value: fx, iterations, evaluations }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The 2-D Rosenbrock function has its minimum 0 at (1, 1).
    #[test]
    fn minimizes_rosenbrock() {
        let f = |x: &[f64]| {
            let (a, b) = (x[0], x[1]);
            let v = (1.0 - a).powi(2) + 100.0 * (b - a * a).powi(2);
            let g = vec![-2.0 * (1.0 - a) - 400.0 * a * (b - a * a), 200.0 * (b - a * a)];
            Some((v, g))
        };
        let opts =
            LbfgsOptions { max_iterations: 500, max_evaluations: 2000, ..Default::default() };
        let r = minimize(f, &[-1.2, 1.0], &[(-5.0, 5.0), (-5.0, 5.0)], opts);
        assert!(r.value < 1e-8, "value {}", r.value);
        assert!((r.x[0] - 1.0).abs() < 1e-3 && (r.x[1] - 1.0).abs() < 1e-3);
    }

    /// A quadratic whose unconstrained minimum (3, -3) lies outside the box [0,1]^2: the
    /// constrained minimum is the corner (1, 0).
    #[test]
    fn respects_bounds() {
        let f = |x: &[f64]| {
            let v = (x[0] - 3.0).powi(2) + (x[1] + 3.0).powi(2);
            Some((v, vec![2.0 * (x[0] - 3.0), 2.0 * (x[1] + 3.0)]))
        };
        let r = minimize(f, &[0.5, 0.5], &[(0.0, 1.0), (0.0, 1.0)], LbfgsOptions::default());
        assert!((r.x[0] - 1.0).abs() < 1e-12 && r.x[1].abs() < 1e-12);
        assert!((r.value - 13.0).abs() < 1e-9);
    }
}
