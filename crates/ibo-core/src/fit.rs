//! Hyperparameter fitting by maximizing the log marginal likelihood (plus an optional
//! dimension-scaled log-normal prior on the lengthscales) with L-BFGS in log space.

use crate::error::{invalid, Result};
use crate::gp::{marginal_likelihood_terms, PriorMean};
use crate::kernel::{Hyperparameters, Kernel};
use crate::lbfgs::{minimize, LbfgsOptions};
use crate::linalg::Cholesky;
use crate::rng::Rng;
use serde::{Deserialize, Serialize};
use std::cell::RefCell;

/// How many lengthscales the kernel has.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Lengthscales {
    /// One lengthscale per dimension (automatic relevance determination). States saved
    /// before this setting existed were fitted so and load as this.
    #[default]
    Ard,
    /// One lengthscale shared by every dimension (the paper's GP).
    Isotropic,
    /// At every full fit both are fitted and the one with the larger Bayesian information
    /// criterion (maximized objective minus `k/2 ln n` for `k` hyperparameters) is kept; warm
    /// fits stay with that choice. With few observations in many dimensions the isotropic
    /// model wins, as ARD has too little data to tell dimensions apart.
    Auto,
}

impl Lengthscales {
    /// Names accepted by `FromStr`.
    pub const NAMES: &'static str = "ard, isotropic, auto";
}

impl std::str::FromStr for Lengthscales {
    type Err = crate::Error;
    fn from_str(s: &str) -> Result<Self> {
        match s {
            "ard" => Ok(Self::Ard),
            "isotropic" | "iso" => Ok(Self::Isotropic),
            "auto" => Ok(Self::Auto),
            _ => Err(crate::Error::Unknown {
                kind: "lengthscales",
                name: s.to_string(),
                allowed: Self::NAMES.to_string(),
            }),
        }
    }
}

impl std::fmt::Display for Lengthscales {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Self::Ard => "ard",
            Self::Isotropic => "isotropic",
            Self::Auto => "auto",
        })
    }
}

/// How hyperparameters are fitted. Bounds are in natural units: lengthscales in unit-cube
/// coordinates, variances in standardized output units.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FitOptions {
    /// Random restarts per fit, in addition to the warm start (or the default start on the
    /// first fit).
    pub restarts: usize,
    /// L-BFGS iterations per start in a full fit.
    pub max_iterations: usize,
    /// L-BFGS iterations of a warm-started fit (from the previous fit's hyperparameters, no
    /// restarts). Between two observations the optimum moves little, so a few steps track it.
    pub warm_iterations: usize,
    /// A full fit (default start, warm start and the random restarts, `max_iterations` each)
    /// is made on the first fit and whenever the number of observations has grown by this
    /// factor since the last full fit; other fits are warm-started.
    pub full_fit_growth: f64,
    /// Bounds of each lengthscale, unit-cube units.
    pub lengthscale_bounds: (f64, f64),
    /// Bounds of the signal variance, standardized output units.
    pub signal_variance_bounds: (f64, f64),
    /// The lower bound is the noise floor: it keeps `K` positive definite with duplicate points
    /// and constant outputs.
    pub noise_variance_bounds: (f64, f64),
    /// Log-normal prior on each lengthscale with location `sqrt2 + ln(d)/2` and scale `sqrt3`
    /// (Hvarfner, Hellsten and Nardi 2024, "Vanilla Bayesian optimization performs great in
    /// high dimensions"). Off (the default) gives plain maximum likelihood: with the signal
    /// variance fitted freely, the prior's long lengthscales made a near-linear model with a
    /// large amplitude that sent asks to the corners (issue 11's peer suite).
    pub lengthscale_prior: bool,
    /// One lengthscale per dimension, one shared, or chosen per full fit.
    #[serde(default)]
    pub lengthscales: Lengthscales,
    /// With ARD lengthscales: the standard deviation of a normal prior on each log lengthscale
    /// around their mean (partial pooling: 0 is off, small values pull ARD toward one shared
    /// lengthscale).
    #[serde(default)]
    pub lengthscale_spread: f64,
    /// The GP's prior mean (see [`PriorMean`]); a constant mean's estimate is profiled out of
    /// the marginal likelihood. The default is [`PriorMean::Alternating`]; states saved before
    /// this setting load with [`PriorMean::Zero`], and behave as before.
    #[serde(default)]
    pub prior_mean: PriorMean,
}

/// The default [`FitOptions::lengthscale_spread`]: ARD lengthscales within a factor of about
/// `e^0.5 = 1.65` of their geometric mean a priori (one standard deviation). Chosen on the peer
/// suite (`tools/peers`, issue 11) against 0.25, 0.75, no pooling and one shared lengthscale.
pub const DEFAULT_LENGTHSCALE_SPREAD: f64 = 0.5;

/// The default [`FitOptions::noise_variance_bounds`], standardized output units. The floor of
/// 1e-10 is scikit-learn's default nugget (`GaussianProcessRegressor(alpha=1e-10)`). Measured
/// on the peer suite (`tools/peers`, issue 11) against 1e-4, 1e-6, 1e-8 and 1e-12: a floor of 1e-6
/// treats every observation as noisy with sd 1e-3 of the outputs' spread, which on a
/// noiseless objective stops the search from resolving the last digits near an optimum (the
/// best stayed the same from 60 to 100 evaluations on Branin and Hartmann-3). Noisy objectives
/// fit their noise far above any of these floors. There is no prior on the noise: Optuna's
/// Gamma(1.1, 30) on the standardized noise variance, measured with `tools/peers/ab.py` over
/// 30 seeds, gave median regrets 1.362 times the default's on the noiseless cells (geometric
/// mean of 54) and 0.981 on the noisy ones (12): where the data can be interpolated the
/// likelihood is flat in the noise, and the prior lifts it off the floor.
pub const DEFAULT_NOISE_VARIANCE_BOUNDS: (f64, f64) = (1e-10, 1.0);

impl Default for FitOptions {
    fn default() -> Self {
        Self {
            restarts: 2,
            max_iterations: 50,
            warm_iterations: 3,
            full_fit_growth: 1.25,
            lengthscale_bounds: (5e-3, 1e3),
            signal_variance_bounds: (1e-2, 1e2),
            noise_variance_bounds: DEFAULT_NOISE_VARIANCE_BOUNDS,
            lengthscale_prior: false,
            lengthscales: Lengthscales::Ard,
            lengthscale_spread: DEFAULT_LENGTHSCALE_SPREAD,
            prior_mean: PriorMean::Alternating,
        }
    }
}

impl FitOptions {
    /// Checks that every bound is a finite, positive, non-empty interval.
    pub fn validate(&self) -> Result<()> {
        for (name, (lo, hi)) in [
            ("lengthscale_bounds", self.lengthscale_bounds),
            ("signal_variance_bounds", self.signal_variance_bounds),
            ("noise_variance_bounds", self.noise_variance_bounds),
        ] {
            if !(lo.is_finite() && hi.is_finite() && lo > 0.0 && lo < hi) {
                return Err(invalid(
                    name,
                    format!("need 0 < lower < upper, finite; got ({lo}, {hi})"),
                ));
            }
        }
        if self.max_iterations == 0 || self.warm_iterations == 0 {
            return Err(invalid(
                "max_iterations",
                "max_iterations and warm_iterations must be at least 1",
            ));
        }
        if !(self.lengthscale_spread.is_finite() && self.lengthscale_spread >= 0.0) {
            return Err(invalid(
                "lengthscale_spread",
                format!("must be a finite number >= 0 (0: off); got {}", self.lengthscale_spread),
            ));
        }
        if !(self.full_fit_growth.is_finite() && self.full_fit_growth >= 1.0) {
            return Err(invalid("full_fit_growth", "must be a finite number >= 1"));
        }
        Ok(())
    }

    fn log_bounds(&self, dim: usize) -> Vec<(f64, f64)> {
        let ln = |(a, b): (f64, f64)| (a.ln(), b.ln());
        let mut b = vec![ln(self.lengthscale_bounds); dim];
        b.push(ln(self.signal_variance_bounds));
        b.push(ln(self.noise_variance_bounds));
        b
    }

    fn prior_location(dim: usize) -> f64 {
        std::f64::consts::SQRT_2 + 0.5 * (dim as f64).ln()
    }

    /// The default first start: prior-median lengthscales, unit signal, small noise.
    pub fn default_start(&self, dim: usize) -> Hyperparameters {
        let l = Self::prior_location(dim)
            .exp()
            .clamp(self.lengthscale_bounds.0, self.lengthscale_bounds.1);
        Hyperparameters {
            lengthscales: vec![l.min(1.0); dim],
            signal_variance: 1.0f64
                .clamp(self.signal_variance_bounds.0, self.signal_variance_bounds.1),
            noise_variance: 1e-3f64
                .clamp(self.noise_variance_bounds.0, self.noise_variance_bounds.1),
        }
    }
}

/// Log prior density (up to a constant) and its gradient in log space, for a parameter vector
/// whose first `count` entries are log lengthscales of a `dim`-dimensional input.
fn log_prior(options: &FitOptions, theta: &[f64], count: usize, dim: usize) -> (f64, Vec<f64>) {
    let mut grad = vec![0.0; theta.len()];
    let mut lp = 0.0;
    if options.lengthscale_spread > 0.0 && count > 1 {
        let mean = theta[..count].iter().sum::<f64>() / count as f64;
        let var = options.lengthscale_spread * options.lengthscale_spread;
        for t in 0..count {
            let u = theta[t] - mean;
            lp -= 0.5 * u * u / var;
            grad[t] = -u / var;
        }
    }
    if !options.lengthscale_prior {
        return (lp, grad);
    }
    let loc = FitOptions::prior_location(dim);
    let var = 3.0;
    for t in 0..count {
        let u = theta[t] - loc;
        lp -= 0.5 * u * u / var;
        grad[t] -= u / var;
    }
    (lp, grad)
}

/// The result of a fit.
#[derive(Debug, Clone)]
pub struct Fit {
    /// The fitted hyperparameters.
    pub hyperparameters: Hyperparameters,
    /// The maximized objective: log marginal likelihood plus the log prior (up to its
    /// constant) at the fitted hyperparameters.
    pub objective: f64,
    /// Total marginal-likelihood evaluations spent.
    pub evaluations: usize,
    /// The Cholesky factor of the training covariance at the fitted hyperparameters.
    pub cholesky: Cholesky,
    /// Hyperparameters fitted: `d + 2` with ARD lengthscales, 3 with one shared.
    pub parameters: usize,
    /// Observations fitted.
    pub observations: usize,
}

impl Fit {
    /// Bayesian information criterion: `objective - parameters / 2 ln(observations)`.
    pub fn bic(&self) -> f64 {
        self.objective - 0.5 * self.parameters as f64 * (self.observations.max(1) as f64).ln()
    }
}

/// Where a fit starts.
#[derive(Debug, Clone, Copy)]
pub enum FitStart<'a> {
    /// The default start, the previous hyperparameters if any, and `options.restarts` random
    /// starts, each for `max_iterations`.
    Full(Option<&'a Hyperparameters>),
    /// Only the previous hyperparameters, for `warm_iterations`.
    Warm(&'a Hyperparameters),
}

/// Maximizes the (penalized) log marginal likelihood of `targets` at `inputs` (`n x dim`,
/// unit cube) from `start`; random restarts draw from `rng`. `options.lengthscales` says
/// whether the lengthscales are one per dimension, one shared, or chosen (see
/// [`Lengthscales::Auto`]); under `Auto`, a warm start keeps the kind of its hyperparameters
/// (all lengthscales bit for bit equal: isotropic).
pub fn fit_hyperparameters(
    kernel: Kernel,
    inputs: &[f64],
    targets: &[f64],
    dim: usize,
    start: FitStart<'_>,
    options: &FitOptions,
    rng: &mut Rng,
) -> Result<Fit> {
    let isotropic_start = |h: &Hyperparameters| {
        h.lengthscales.len() == dim
            && h.lengthscales.windows(2).all(|w| w[0].to_bits() == w[1].to_bits())
    };
    match (options.lengthscales, start) {
        (Lengthscales::Ard, _) => {
            fit_kind(kernel, inputs, targets, dim, start, options, rng, false)
        }
        (Lengthscales::Isotropic, _) => {
            fit_kind(kernel, inputs, targets, dim, start, options, rng, true)
        }
        (Lengthscales::Auto, _) if dim == 1 => {
            fit_kind(kernel, inputs, targets, dim, start, options, rng, false)
        }
        (Lengthscales::Auto, FitStart::Warm(h)) => {
            let iso = isotropic_start(h);
            fit_kind(kernel, inputs, targets, dim, start, options, rng, iso)
        }
        (Lengthscales::Auto, FitStart::Full(_)) => {
            let iso = fit_kind(kernel, inputs, targets, dim, start, options, rng, true);
            let ard = fit_kind(kernel, inputs, targets, dim, start, options, rng, false);
            match (iso, ard) {
                (Ok(i), Ok(a)) => Ok(if i.bic() >= a.bic() { i } else { a }),
                (Ok(f), Err(_)) | (Err(_), Ok(f)) => Ok(f),
                (Err(e), Err(_)) => Err(e),
            }
        }
    }
}

/// [`fit_hyperparameters`] for one kind of lengthscales: `isotropic` optimizes one shared log
/// lengthscale (its gradient is the sum of the per-dimension ones).
#[allow(clippy::too_many_arguments)]
fn fit_kind(
    kernel: Kernel,
    inputs: &[f64],
    targets: &[f64],
    dim: usize,
    start: FitStart<'_>,
    options: &FitOptions,
    rng: &mut Rng,
    isotropic: bool,
) -> Result<Fit> {
    let (warm_start, full) = match start {
        FitStart::Full(h) => (h, true),
        FitStart::Warm(h) => (Some(h), false),
    };
    let n = targets.len().max(1) as f64;
    let count = if isotropic { 1 } else { dim };
    let full_bounds = options.log_bounds(dim);
    let bounds: Vec<(f64, f64)> = full_bounds[dim - count..].to_vec();
    // Full log vector `[log l_1..log l_d, log s2, log sn2]` of a reduced one, and back.
    let expand = |theta: &[f64]| -> Vec<f64> {
        if isotropic {
            let mut v = vec![theta[0]; dim];
            v.extend_from_slice(&theta[1..]);
            v
        } else {
            theta.to_vec()
        }
    };
    let reduce = |full: Vec<f64>| -> Vec<f64> {
        if isotropic {
            let mean = full[..dim].iter().sum::<f64>() / dim as f64;
            let mut v = vec![mean];
            v.extend_from_slice(&full[dim..]);
            v
        } else {
            full
        }
    };
    // The factor at the lowest objective value seen: L-BFGS only accepts decreasing steps, so
    // this is the factor at the point the best start returns.
    let lowest: RefCell<Option<(f64, Vec<f64>, Cholesky)>> = RefCell::new(None);
    let objective = |theta: &[f64]| -> Option<(f64, Vec<f64>)> {
        let hyper = Hyperparameters::from_log(&expand(theta));
        let (lml, full_grad, cholesky) =
            marginal_likelihood_terms(kernel, &hyper, inputs, targets, dim, options.prior_mean)
                .ok()?;
        let mut grad = if isotropic {
            let mut g = vec![full_grad[..dim].iter().sum::<f64>()];
            g.extend_from_slice(&full_grad[dim..]);
            g
        } else {
            full_grad
        };
        let (lp, gp) = log_prior(options, theta, count, dim);
        for (g, p) in grad.iter_mut().zip(&gp) {
            *g = -(*g + p) / n;
        }
        let value = -(lml + lp) / n;
        let mut lowest = lowest.borrow_mut();
        if value.is_finite() && lowest.as_ref().is_none_or(|(v, _, _)| value < *v) {
            *lowest = Some((value, theta.to_vec(), cholesky));
        }
        Some((value, grad))
    };
    let warm = warm_start.filter(|h| h.lengthscales.len() == dim).map(|h| reduce(h.to_log()));
    let full = full || warm.is_none();
    let mut starts: Vec<Vec<f64>> = Vec::new();
    if full {
        starts.push(reduce(options.default_start(dim).to_log()));
    }
    starts.extend(warm);
    let restarts = if full { options.restarts } else { 0 };
    for _ in 0..restarts {
        let loc = FitOptions::prior_location(dim);
        let mut theta: Vec<f64> = (0..count).map(|_| loc + 3f64.sqrt() * rng.normal()).collect();
        theta.push(rng.uniform_range(-1.0, 1.0) * std::f64::consts::LN_10);
        theta.push(rng.uniform_range(-6.0, -1.0) * std::f64::consts::LN_10);
        for (t, (lo, hi)) in theta.iter_mut().zip(&bounds) {
            *t = t.clamp(*lo, *hi);
        }
        starts.push(theta);
    }
    let iterations = if full { options.max_iterations } else { options.warm_iterations };
    // A warm start is near the optimum: a short first step and few evaluations track it.
    let lbfgs = LbfgsOptions {
        max_iterations: iterations,
        max_evaluations: if full { 3 * iterations } else { iterations + 2 },
        gradient_tolerance: 1e-5,
        value_tolerance: 1e-8,
        memory: 8,
        first_step: if full { 1.0 } else { 0.3 },
    };
    let mut best: Option<(f64, Vec<f64>)> = None;
    let mut evaluations = 0;
    for start in &starts {
        let r = minimize(objective, start, &bounds, lbfgs);
        evaluations += r.evaluations;
        if r.value.is_finite() && best.as_ref().is_none_or(|(v, _)| r.value < *v) {
            best = Some((r.value, r.x));
        }
    }
    let (best_value, theta) = best.ok_or_else(|| crate::Error::Numerical {
        stage: "hyperparameter fit",
        detail: "the marginal likelihood could not be evaluated at any start (the covariance \
                 matrix was never positive definite); raise the noise floor"
            .into(),
    })?;
    let hyperparameters = Hyperparameters::from_log(&expand(&theta));
    let cholesky = match lowest.into_inner() {
        Some((_, t, c)) if t == theta => c,
        // Not reached while the minimizer returns its lowest point; refactor to be safe.
        _ => {
            marginal_likelihood_terms(
                kernel,
                &hyperparameters,
                inputs,
                targets,
                dim,
                options.prior_mean,
            )?
            .2
        }
    };
    Ok(Fit {
        hyperparameters,
        objective: -best_value * n,
        evaluations,
        cholesky,
        parameters: count + 2,
        observations: targets.len(),
    })
}
