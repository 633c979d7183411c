//! The ask/tell optimizer. It never owns the loop: callers ask for a point, evaluate it however
//! they like (a benchmark function, a simulator, a robot, a human's edit), and tell the result.
//!
//! Points are in the user's units; values are in the objective's own sign, and the
//! [`Direction`] says whether larger or smaller is better. Internally the GP sees the unit cube
//! and standardized targets oriented so that larger is better, warped if the configuration says
//! so ([`OutputWarping`]).

use crate::acquisition::{Acquisition, MIN_STD};
use crate::error::{invalid, Error, Result};
use crate::fit::{fit_hyperparameters, FitOptions, FitStart};
use crate::gp::{GaussianProcess, PriorMean};
use crate::kernel::{Hyperparameters, Kernel};
use crate::lbfgs::{minimize, LbfgsOptions};
use crate::rng::Rng;
use crate::sampler::{kronecker_points, CandidateSampler, Kronecker};
use crate::space::Space;
use crate::warp::{OutputMap, OutputWarping};
use serde::{Deserialize, Serialize};
use std::str::FromStr;

/// Whether larger or smaller values are better.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Direction {
    /// Returns `J(theta)` of environments and external objectives (the paper's convention).
    #[default]
    Maximize,
    /// Benchmark functions, as they are published.
    Minimize,
}

impl Direction {
    /// `+1` for maximize, `-1` for minimize.
    pub fn sign(self) -> f64 {
        match self {
            Direction::Maximize => 1.0,
            Direction::Minimize => -1.0,
        }
    }

    /// Whether `a` is strictly better than `b`.
    pub fn better(self, a: f64, b: f64) -> bool {
        self.sign() * a > self.sign() * b
    }
}

impl FromStr for Direction {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        match s {
            "maximize" | "max" => Ok(Direction::Maximize),
            "minimize" | "min" => Ok(Direction::Minimize),
            _ => Err(Error::Unknown {
                kind: "direction",
                name: s.into(),
                allowed: "maximize, minimize".into(),
            }),
        }
    }
}

/// Everything that configures an [`Optimizer`]. Build with [`OptimizerConfig::new`], adjust the
/// public fields, and [`Optimizer::new`] validates it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct OptimizerConfig {
    /// The search space (user units).
    pub space: Space,
    /// Maximize or minimize the objective.
    pub direction: Direction,
    /// The GP's kernel.
    pub kernel: Kernel,
    /// Other kernels tried at every full hyperparameter fit besides `kernel`: the one with the
    /// highest BIC of its fit (maximized log marginal likelihood plus log priors, minus
    /// `k/2 ln n` for its `k` hyperparameters; with `Lengthscales::Auto` one kernel's fit may
    /// be isotropic and another's ARD) is used until the next full fit. Empty: `kernel`
    /// only (states saved before this setting load so).
    #[serde(default)]
    pub kernel_alternatives: Vec<Kernel>,
    /// The acquisition function. Setting it leaves `noisy_acquisition` as it is: set that to
    /// `None` too for this acquisition at every ask.
    pub acquisition: Acquisition,
    /// The acquisition used instead of `acquisition` at an ask whose fit gives the noise more
    /// than [`NOISY_FIT_RATIO`] of the signal variance (a noisy objective, or one the model
    /// reads as noisy). EI's improvement is measured against an incumbent, and on noisy
    /// values the incumbent and the improvement over it are themselves estimates; UCB needs
    /// no incumbent (Srinivas, Krause, Kakade and Seeger 2010 bound its regret with noisy
    /// observations). The default is UCB with `lambda = 2`. On the peer suite, log-EI at
    /// every ask had 1.156 times the median regret of this default (geometric mean over the 12
    /// noisy cells, 30 seeds: `tools/peers/ab.py --kwargs '{"acquisition": "log-ei"}'`),
    /// 2.17 / 1.96 / 1.22 on Hartmann-6 with 5 % noise, and 0.972 over the 54 noiseless cells,
    /// where one cell decides that figure: on Shekel-10 at 100 evaluations 16 of 30 seeds
    /// against 15 find the best basin, and the median falls on either side (0.07); without it
    /// 1.021. `None`: `acquisition` at every ask, as in states saved before this setting, an
    /// explicitly chosen acquisition in the front ends, the paper's conditions and an
    /// interactive session's PEI (eq. 13 is EI over the proposal's candidates;
    /// `SessionConfig::new` clears this). With `augmented_ei`, which is itself a treatment of
    /// noise, `acquisition` is used at every ask too (the front ends then set this to `None`).
    #[serde(default)]
    pub noisy_acquisition: Option<Acquisition>,
    /// Quasi-random design points before the GP takes over (observations told without asking
    /// count toward it).
    pub initial_points: usize,
    /// Candidates drawn per ask from the candidate sampler.
    pub candidates: usize,
    /// Extra candidates per ask drawn around the best observations so far (Gaussian
    /// perturbations in the unit cube with standard deviations 0.1, 0.05 and 0.025 in turn,
    /// clipped to the polishing box). 0 keeps the candidates purely from the sampler, as the
    /// paper's scheme does.
    pub local_candidates: usize,
    /// How many of the best candidates are polished by gradient ascent (0: pure sampling, the
    /// paper's scheme).
    pub polish_starts: usize,
    /// L-BFGS iterations per polished candidate (0 also disables polishing).
    pub polish_iterations: usize,
    /// Hyperparameters are refitted when at least this many observations arrived since the last
    /// fit; in between, new observations extend the Cholesky factor in `O(n^2)`.
    pub refit_interval: usize,
    /// ... or when they grew by at least this fraction of the observations at the last fit,
    /// if that is more: at n = 400 and 0.02, every 8 observations. A warm refit costs
    /// `O(n^3)`, the incremental update `O(n^2)`, and at large n one observation moves the
    /// hyperparameters little. States saved before this setting load with 0 (every
    /// `refit_interval`).
    #[serde(default)]
    pub refit_growth: f64,
    /// How hyperparameters are fitted.
    pub fit: FitOptions,
    /// What an ask assumes about points asked and not yet told (several evaluations in
    /// flight): see [`PendingFantasy`].
    #[serde(default)]
    pub pending_fantasy: PendingFantasy,
    /// A transform of the standardized values before the GP sees them (see [`OutputWarping`]).
    /// States saved before this setting load with none.
    #[serde(default)]
    pub output_warping: OutputWarping,
    /// EI and log-EI times the augmented-EI factor `1 - s_n / sqrt(s^2 + s_n^2)` (Huang, Allen,
    /// Notz and Zeng 2006, "Global optimization of stochastic black-box systems via sequential
    /// kriging meta-models", J. Global Optim. 34), with `s` the posterior standard
    /// deviation at the candidate and `s_n^2` the fitted noise variance above the noise floor:
    /// a point where one more noisy sample would tell little is worth less. A fit at the
    /// floor (a noiseless objective) leaves EI as it is; PI and UCB are never changed. Off by
    /// default (and in states saved before this setting); see [`augmented_ei_factor`].
    #[serde(default)]
    pub augmented_ei: bool,
    /// Seed of the design shift and the candidates.
    pub seed: u64,
}

/// The value a pending point (asked, not yet told) is given in the model that chooses the next
/// ask, so that asks in flight are spread out. Hyperparameters are always fitted on told
/// observations only.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PendingFantasy {
    /// The posterior mean at the point ("kriging believer", Ginsbourger, Le Riche and Carraro
    /// 2010): its variance collapses, its neighbourhood keeps its promise.
    #[default]
    Believer,
    /// The worst observed value ("constant liar", same source): the neighbourhood of a pending
    /// point looks bad, which spreads a batch the most.
    LiarWorst,
    /// The mean observed value (constant liar with the mean).
    LiarMean,
}

impl PendingFantasy {
    /// Names accepted by `FromStr`.
    pub const NAMES: &'static str = "believer, liar-worst, liar-mean";
}

impl FromStr for PendingFantasy {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        match s {
            "believer" | "kriging-believer" => Ok(Self::Believer),
            "liar-worst" => Ok(Self::LiarWorst),
            "liar-mean" => Ok(Self::LiarMean),
            _ => Err(Error::Unknown {
                kind: "pending fantasy",
                name: s.to_string(),
                allowed: Self::NAMES.to_string(),
            }),
        }
    }
}

impl OptimizerConfig {
    /// Defaults: maximize, Matern 3/2 or 5/2 (whichever fits better), log-EI with UCB at the
    /// asks whose fit reads the values as noisy, 10 initial points, 1024 candidates plus 256
    /// around the best observations, 4 polished for 20 iterations, refit at every ask up to 100
    /// observations and then every 2 % of growth, pending points as believed, values warped by
    /// a fitted Yeo-Johnson transform, seed 0.
    pub fn new(space: Space) -> Self {
        Self {
            space,
            direction: Direction::Maximize,
            kernel: Kernel::Matern32,
            kernel_alternatives: vec![Kernel::Matern52],
            acquisition: Acquisition::default(),
            noisy_acquisition: Some(DEFAULT_NOISY_ACQUISITION),
            initial_points: 10,
            candidates: 1024,
            local_candidates: 256,
            polish_starts: 4,
            polish_iterations: 20,
            refit_interval: 1,
            refit_growth: DEFAULT_REFIT_GROWTH,
            fit: FitOptions::default(),
            pending_fantasy: PendingFantasy::default(),
            output_warping: OutputWarping::YeoJohnson,
            augmented_ei: false,
            seed: 0,
        }
    }

    /// Checks every setting; [`Optimizer::new`] calls it.
    pub fn validate(&self) -> Result<()> {
        self.acquisition.validate()?;
        if let Some(noisy) = &self.noisy_acquisition {
            noisy.validate().map_err(|e| invalid("noisy_acquisition", e.to_string()))?;
        }
        if self.augmented_ei
            && matches!(self.acquisition, Acquisition::Pi { .. } | Acquisition::Ucb { .. })
        {
            return Err(invalid(
                "augmented_ei",
                "weights EI and log-EI only: choose the acquisition ei or log-ei, or leave it off",
            ));
        }
        self.fit.validate()?;
        if self.candidates == 0 {
            return Err(invalid("candidates", "must be at least 1"));
        }
        if self.refit_interval == 0 {
            return Err(invalid("refit_interval", "must be at least 1"));
        }
        if !(self.refit_growth.is_finite() && (0.0..1.0).contains(&self.refit_growth)) {
            return Err(invalid(
                "refit_growth",
                format!("must be in [0, 1) (0: every refit_interval); got {}", self.refit_growth),
            ));
        }
        Ok(())
    }
}

/// One recorded evaluation, in user units and the objective's sign.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Observation {
    /// The point (length `d`, user units).
    pub x: Vec<f64>,
    /// Its value, in the objective's sign.
    pub y: f64,
}

/// What [`Optimizer::recommend`] reports: a told point, the model's estimate of the objective
/// there and the value that was told for it (user units and the objective's sign).
#[derive(Debug, Clone, PartialEq)]
pub struct Recommendation {
    /// The point (length `d`, user units).
    pub x: Vec<f64>,
    /// The GP's posterior mean at `x`, mapped back to user units: with an [`OutputWarping`]
    /// this is the objective's posterior median there.
    pub mean: f64,
    /// The value told for `x`.
    pub observed: f64,
}

#[derive(Debug, Clone)]
struct Model {
    gp: GaussianProcess,
    /// Observations included.
    n: usize,
    /// Told values to targets and back.
    map: OutputMap,
}

/// The ask/tell Bayesian optimizer. Its whole state serializes (serde), RNG included; the GP
/// itself is derived state, rebuilt on load exactly as it was built live, so that
/// save -> load -> ask returns the identical point.
///
/// A deserialized state is checked ([`OptimizerState`]'s rules): a state string that was
/// edited or damaged into an inconsistent one is an error, never a later panic.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(try_from = "OptimizerState")]
pub struct Optimizer {
    config: OptimizerConfig,
    observations: Vec<Observation>,
    rng: Rng,
    design_shift: Vec<f64>,
    design_asked: usize,
    hyperparameters: Option<Hyperparameters>,
    /// Observations when the hyperparameters were last fitted.
    fitted_at: usize,
    /// Observations in the last full factorization; later ones were added incrementally.
    factored_at: usize,
    /// Observations at the last full (restarted) hyperparameter fit.
    full_fit_at: usize,
    /// The kernel of the last fit when the kernel is chosen per fit.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    fitted_kernel: Option<Kernel>,
    /// Points asked and not yet told or abandoned (user units), oldest first.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pending: Vec<Vec<f64>>,
    #[serde(skip)]
    model: Option<Model>,
}

/// The serialized form of [`Optimizer`], checked on the way in: valid settings, every
/// observation inside the space with a finite value, a design shift in `[0, 1)` per parameter,
/// fit counters no larger than the observations, and hyperparameters of the space's dimension
/// with positive finite values.
#[derive(Deserialize)]
struct OptimizerState {
    config: OptimizerConfig,
    observations: Vec<Observation>,
    rng: Rng,
    design_shift: Vec<f64>,
    design_asked: usize,
    hyperparameters: Option<Hyperparameters>,
    fitted_at: usize,
    factored_at: usize,
    full_fit_at: usize,
    #[serde(default)]
    fitted_kernel: Option<Kernel>,
    #[serde(default)]
    pending: Vec<Vec<f64>>,
}

impl TryFrom<OptimizerState> for Optimizer {
    type Error = Error;
    fn try_from(s: OptimizerState) -> Result<Self> {
        s.config.validate()?;
        let space = &s.config.space;
        let dim = space.dim();
        for o in &s.observations {
            space.check(&o.x)?;
            if !o.y.is_finite() {
                return Err(Error::NonFiniteValue(o.y));
            }
        }
        for x in &s.pending {
            space.check(x)?;
        }
        let corrupt = |what: &str| {
            invalid(
                "state",
                format!("{what}; the saved optimizer is corrupt, restore an intact copy"),
            )
        };
        if s.design_shift.len() != dim || !s.design_shift.iter().all(|u| (0.0..1.0).contains(u)) {
            return Err(corrupt("the design shift needs one value in [0, 1) per parameter"));
        }
        if s.fitted_kernel.is_some_and(|k| !s.config.kernel_alternatives.contains(&k)) {
            return Err(corrupt("the fitted kernel is not among the kernel alternatives"));
        }
        let n = s.observations.len();
        if s.fitted_at > n || s.factored_at > n || s.full_fit_at > n {
            return Err(corrupt("a fit counter exceeds the number of observations"));
        }
        if let Some(h) = &s.hyperparameters {
            let positive = |v: f64| v.is_finite() && v > 0.0;
            if h.lengthscales.len() != dim
                || !h.lengthscales.iter().all(|&l| positive(l))
                || !positive(h.signal_variance)
                || !positive(h.noise_variance)
            {
                return Err(corrupt(
                    "the hyperparameters need one positive lengthscale per parameter and \
                     positive variances",
                ));
            }
        }
        Ok(Self {
            config: s.config,
            observations: s.observations,
            rng: s.rng,
            design_shift: s.design_shift,
            design_asked: s.design_asked,
            hyperparameters: s.hyperparameters,
            fitted_at: s.fitted_at,
            factored_at: s.factored_at,
            full_fit_at: s.full_fit_at,
            fitted_kernel: s.fitted_kernel,
            pending: s.pending,
            model: None,
        })
    }
}

impl Optimizer {
    /// A fresh optimizer with no observations.
    pub fn new(config: OptimizerConfig) -> Result<Self> {
        config.validate()?;
        let mut rng = Rng::seed_from_u64(config.seed);
        let design_shift = (0..config.space.dim()).map(|_| rng.uniform()).collect();
        Ok(Self {
            config,
            observations: Vec::new(),
            rng,
            design_shift,
            design_asked: 0,
            hyperparameters: None,
            fitted_at: 0,
            factored_at: 0,
            full_fit_at: 0,
            fitted_kernel: None,
            pending: Vec::new(),
            model: None,
        })
    }

    /// The configuration it was built with.
    pub fn config(&self) -> &OptimizerConfig {
        &self.config
    }

    /// Observations after the last fit that make the next ask refit the hyperparameters.
    fn refit_after(&self) -> usize {
        let growth = (self.config.refit_growth * self.fitted_at as f64).floor() as usize;
        self.config.refit_interval.max(growth)
    }

    /// The kernel of the current model: the configured one, or the one the last fit chose.
    pub fn kernel(&self) -> Kernel {
        self.fitted_kernel.unwrap_or(self.config.kernel)
    }

    /// The search space.
    pub fn space(&self) -> &Space {
        &self.config.space
    }

    /// Every observation, in the order told.
    pub fn observations(&self) -> &[Observation] {
        &self.observations
    }

    /// The best observation so far in the configured direction (the first of equals).
    pub fn best(&self) -> Option<&Observation> {
        let dir = self.config.direction;
        self.observations.iter().fold(None, |best: Option<&Observation>, o| match best {
            Some(b) if !dir.better(o.y, b.y) => Some(b),
            _ => Some(o),
        })
    }

    /// The told point whose posterior mean is best, with that mean (see
    /// [`Recommendation::mean`]): a report for noisy values, where the best observation is
    /// often a lucky draw and its neighbours' values say so. Where the fitted noise is at its
    /// floor the posterior mean at a told point is its value, and this is [`Optimizer::best`].
    /// On a rough noiseless objective the fit may take part of the roughness for noise, and then
    /// [`Optimizer::best`] is the better report. On the peer suite (`tools/peers`, 10 seeds,
    /// with the default output warping) this point's median regret at 30 / 60 / 100 evaluations
    /// was 1.15 / 1.02 / 0.98 times the best observation's on Branin with 2 % noise and 1.14 /
    /// 0.92 / 0.81 on Hartmann-6 with 5 %, but 1.0 / 3.7 / 24 times on noiseless Branin and 1.0
    /// / 1.4 / 4.3 on six-hump camel. Before the first fit (in the initial design, or while
    /// every told value is equal), or if the model cannot be rebuilt, it is the best
    /// observation with its value.
    /// `None` before the first tell.
    pub fn recommend(&mut self) -> Option<Recommendation> {
        let best = self.best()?.clone();
        let fallback = Recommendation { x: best.x.clone(), mean: best.y, observed: best.y };
        if self.hyperparameters.is_none() {
            return Some(fallback);
        }
        let n = self.observations.len();
        let Ok(model) = self.current_model() else {
            return Some(fallback);
        };
        let means = model.gp.training_means();
        // Standardized means are oriented so that larger is better; the first of equals wins.
        let i = (0..n).fold(0, |b, i| if means[i] > means[b] { i } else { b });
        let mean = model.map.value(means[i]);
        self.model = Some(model);
        let o = &self.observations[i];
        Some(Recommendation { x: o.x.clone(), mean, observed: o.y })
    }

    /// The model's prior mean in the user's units: the level its posterior mean reverts to far
    /// from the data. With [`PriorMean::Constant`] and [`PriorMean::Alternating`] it is the
    /// fitted constant, with [`PriorMean::Zero`] the zero of the standardized (and warped)
    /// values, about the average of the told values. Under `Alternating` every other ask is
    /// chosen as if it were the latter. `None` before the first fit (in the initial design, or
    /// while every told value is equal) or if the model cannot be rebuilt.
    pub fn prior_mean_value(&mut self) -> Option<f64> {
        self.hyperparameters.as_ref()?;
        let model = self.current_model().ok()?;
        let value = model.map.value(model.gp.mean());
        self.model = Some(model);
        Some(value)
    }

    /// The hyperparameters of the last fit (standardized units), if any.
    pub fn hyperparameters(&self) -> Option<&Hyperparameters> {
        self.hyperparameters.as_ref()
    }

    /// The acquisition that an ask at the last fit's hyperparameters maximizes:
    /// [`OptimizerConfig::noisy_acquisition`] if the fit reads the values as noisy, else
    /// [`OptimizerConfig::acquisition`] (also before the first fit). The next ask refits, so
    /// it may choose the other one.
    pub fn current_acquisition(&self) -> Acquisition {
        match &self.hyperparameters {
            Some(h) => self.acquisition_at(h),
            None => self.config.acquisition,
        }
    }

    /// The acquisition for a model with hyperparameters `h` (see
    /// [`OptimizerConfig::noisy_acquisition`]).
    fn acquisition_at(&self, h: &Hyperparameters) -> Acquisition {
        match self.config.noisy_acquisition {
            Some(noisy)
                if !self.config.augmented_ei
                    && h.noise_variance > NOISY_FIT_RATIO * h.signal_variance =>
            {
                noisy
            }
            _ => self.config.acquisition,
        }
    }

    /// The Yeo-Johnson power that the told values are warped with now (refitted at every tell,
    /// see [`OutputWarping`]), in `[0, 2]`: 1 is the identity, above 1 the bad values are
    /// compressed, below 1 the good ones. `None` without a warping, before 3 values are told,
    /// or while all told values are equal.
    pub fn output_warping_power(&self) -> Option<f64> {
        let ys: Vec<f64> = self.observations.iter().map(|o| o.y).collect();
        OutputMap::fit(&ys, self.config.direction.sign(), self.config.output_warping).power()
    }

    /// Whether the next ask comes from the initial design rather than the GP.
    /// With points pending, the design ends once told and pending points together fill it
    /// (and at least two are told, or all of a smaller design), so that q workers do not
    /// stretch it by q - 1 points.
    pub fn in_initial_design(&self) -> bool {
        let n = self.observations.len();
        let k = self.config.initial_points.max(1);
        n < k && (n + self.pending.len() < k || n < k.min(2))
    }

    /// Whether at least two values are told and all of them are equal: the model then has
    /// nothing to go on, and [`Optimizer::ask_with`] explores (see
    /// [`CandidateSampler::explore`]).
    pub fn all_values_equal(&self) -> bool {
        match self.observations.split_first() {
            // Exactly equal (0.0 and -0.0 too): any difference is something to model.
            #[allow(clippy::float_cmp)]
            Some((first, rest)) if !rest.is_empty() => rest.iter().all(|o| o.y == first.y),
            _ => false,
        }
    }

    /// The next point to evaluate (user units), from the default quasi-random candidates.
    pub fn ask(&mut self) -> Result<Vec<f64>> {
        self.ask_with(&Kronecker)
    }

    /// The next point to evaluate (user units), maximizing the acquisition over candidates from
    /// `sampler` (e.g. the PEI proposal distribution), polished inside `sampler.polish_box`.
    /// While every told value is equal ([`Optimizer::all_values_equal`]) it is
    /// [`CandidateSampler::explore`]'s point instead.
    pub fn ask_with(&mut self, sampler: &dyn CandidateSampler) -> Result<Vec<f64>> {
        if self.in_initial_design() {
            let u = kronecker_points(self.design_asked, 1, &self.design_shift);
            self.design_asked += 1;
            let x = self.config.space.from_unit(&u);
            self.pending.push(x.clone());
            return Ok(x);
        }
        if self.all_values_equal() {
            // A GP fitted to equal values is flat and certain everywhere: its acquisition
            // sends every ask into a corner of the box. With nothing to go on, explore evenly
            // until a value differs (a robot that fails everywhere but in a small region).
            let mut rng = self.rng.clone();
            let u = sampler.explore(self.design_asked, &self.design_shift, &mut rng);
            // A sampler's draw may repeat a told point or come within PENDING_SEPARATION of a
            // pending one (the design's continuation does not): then the first of its
            // candidates that does neither.
            let dim = self.config.space.dim();
            let candidates = sampler.sample(EXPLORE_FALLBACKS, dim, &mut rng);
            let order: Vec<usize> = (0..EXPLORE_FALLBACKS).collect();
            let u = self.unobserved(u, &candidates, &order, dim, &[]);
            self.rng = rng;
            self.design_asked += 1;
            let x = self.config.space.from_unit(&u);
            self.pending.push(x.clone());
            return Ok(x);
        }
        let n = self.observations.len();
        let refit_due = self.hyperparameters.is_none() || n - self.fitted_at >= self.refit_after();
        // Between refits the current model is reused. If it cannot be rebuilt (a told point
        // that the factor could not take), refit now rather than fail at every ask until the
        // next refit is due.
        let reused = match self.model.take() {
            Some(m) if m.n == n && !refit_due => Some(m),
            _ if !refit_due => self.rebuild_model().ok(),
            _ => None,
        };
        // Work on copies so that a numerical failure leaves the state exactly as it was.
        let mut rng = self.rng.clone();
        let mut full_fit_at = self.full_fit_at;
        let mut fitted_kernel = self.fitted_kernel;
        let (model, hyper, fitted) = if let Some(model) = reused {
            let hyper = model.gp.hyperparameters().clone();
            (model, hyper, false)
        } else {
            let (inputs, targets, map) = self.training_data(n);
            let full = self.hyperparameters.is_none()
                || n as f64 >= self.config.fit.full_fit_growth * self.full_fit_at as f64;
            let start = match (&self.hyperparameters, full) {
                (Some(h), false) => FitStart::Warm(h),
                (h, _) => FitStart::Full(h.as_ref()),
            };
            let dim = self.config.space.dim();
            let kernels: Vec<Kernel> = if full {
                let mut k = vec![self.config.kernel];
                for a in &self.config.kernel_alternatives {
                    if !k.contains(a) {
                        k.push(*a);
                    }
                }
                k
            } else {
                vec![self.kernel()]
            };
            // A kernel whose fit fails numerically is passed over; the ask fails only if all do.
            // The alternatives start from the default start and the first kernel's optimum,
            // without random restarts: kernels of one family have similar optima.
            let mut chosen: Option<(Kernel, crate::fit::Fit)> = None;
            let mut failure = None;
            let alternative_options = FitOptions { restarts: 0, ..self.config.fit.clone() };
            for k in kernels {
                let first = chosen.as_ref().map(|(_, c)| c.hyperparameters.clone());
                let (start, options) = match (full, &first) {
                    (true, Some(h)) => (FitStart::Full(Some(h)), &alternative_options),
                    _ => (start, &self.config.fit),
                };
                match fit_hyperparameters(k, &inputs, &targets, dim, start, options, &mut rng) {
                    Ok(fit) => {
                        if chosen.as_ref().is_none_or(|(_, c)| fit.bic() > c.bic()) {
                            chosen = Some((k, fit));
                        }
                    }
                    Err(e) => failure = Some(e),
                }
            }
            let Some((kernel, fit)) = chosen else {
                return Err(failure.expect("at least one kernel was fitted"));
            };
            fitted_kernel = Some(kernel);
            if full {
                full_fit_at = n;
            }
            let gp = GaussianProcess::from_factor(
                kernel,
                fit.hyperparameters.clone(),
                inputs,
                targets,
                self.config.space.dim(),
                fit.cholesky,
            )?
            .with_prior_mean(self.config.fit.prior_mean);
            (Model { gp, n, map }, fit.hyperparameters, true)
        };
        // PriorMean::Alternating: every other ask (counting the pending ones, so that a batch
        // alternates too) is chosen with the zero mean, at the same hyperparameters.
        let explore = self.config.fit.prior_mean == PriorMean::Alternating
            && (n + self.pending.len()) % 2 == 1;
        let unit = if self.pending.is_empty() && !explore {
            self.maximize_acquisition(&model, sampler, &mut rng)
        } else {
            let mut chooser =
                if self.pending.is_empty() { model.clone() } else { self.with_fantasies(&model) };
            if explore {
                chooser.gp = chooser.gp.with_prior_mean(PriorMean::Zero);
            }
            self.maximize_acquisition(&chooser, sampler, &mut rng)
        };
        // Commit.
        self.rng = rng;
        if fitted {
            self.hyperparameters = Some(hyper);
            self.fitted_at = n;
            self.factored_at = n;
            self.full_fit_at = full_fit_at;
            self.fitted_kernel = fitted_kernel.filter(|k| *k != self.config.kernel);
        }
        self.model = Some(model);
        let x = self.config.space.from_unit(&unit);
        self.pending.push(x.clone());
        Ok(x)
    }

    /// `q` points to evaluate at once (several workers): each ask counts the ones before it
    /// as pending, so the points are distinct. On an error nothing changes.
    pub fn ask_batch(&mut self, q: usize) -> Result<Vec<Vec<f64>>> {
        self.ask_batch_with(q, &Kronecker)
    }

    /// [`Optimizer::ask_batch`] with candidates from `sampler`.
    pub fn ask_batch_with(
        &mut self,
        q: usize,
        sampler: &dyn CandidateSampler,
    ) -> Result<Vec<Vec<f64>>> {
        let saved = self.clone();
        let mut points = Vec::with_capacity(q.min(1024));
        for _ in 0..q {
            match self.ask_with(sampler) {
                Ok(x) => points.push(x),
                Err(e) => {
                    *self = saved;
                    return Err(e);
                }
            }
        }
        Ok(points)
    }

    /// Points asked and not yet told or abandoned, oldest first (user units).
    pub fn pending(&self) -> &[Vec<f64>] {
        &self.pending
    }

    /// Whether `x` is pending (within [`PENDING_TOLERANCE`] of an asked point in the unit cube,
    /// in every coordinate).
    pub fn is_pending(&self, x: &[f64]) -> bool {
        self.pending_index(x).is_some()
    }

    /// Counts `x` (user units, inside the bounds) as pending although this optimizer did not
    /// ask it, e.g. a decision maker's point that is being evaluated alongside asked ones:
    /// later asks keep away from it until it is told or abandoned. On error nothing changes.
    pub fn add_pending(&mut self, x: &[f64]) -> Result<()> {
        self.config.space.check(x)?;
        self.pending.push(x.to_vec());
        Ok(())
    }

    /// Gives up a pending point (its evaluation failed or will never report): later asks no
    /// longer count it. Errors if `x` is not pending; nothing changes then.
    pub fn abandon(&mut self, x: &[f64]) -> Result<()> {
        self.config.space.check_finite(x)?;
        match self.pending_index(x) {
            Some(i) => {
                self.pending.remove(i);
                Ok(())
            }
            None => Err(invalid(
                "abandon",
                "the point is not pending (it was never asked, or was told or abandoned \
                 already)",
            )),
        }
    }

    /// The oldest pending point that is `x` to within [`PENDING_TOLERANCE`] (see there).
    fn pending_index(&self, x: &[f64]) -> Option<usize> {
        if x.len() != self.config.space.dim() {
            return None;
        }
        let parameters = self.config.space.parameters();
        self.pending.iter().position(|p| {
            p.iter()
                .zip(x)
                .zip(parameters)
                .all(|((a, b), parameter)| parameter.same(*a, *b, PENDING_TOLERANCE))
        })
    }

    /// `model` plus every pending point with its fantasy value (standardized, maximization
    /// oriented), for choosing the next ask. `O(n^2)` per pending point.
    fn with_fantasies(&self, model: &Model) -> Model {
        let mut fantasized = model.clone();
        let targets = model.gp.targets();
        let worst = targets.iter().copied().fold(f64::INFINITY, f64::min);
        let mean = targets.iter().sum::<f64>() / targets.len().max(1) as f64;
        for x in &self.pending {
            let u = self.config.space.to_unit(x);
            let value = match self.config.pending_fantasy {
                PendingFantasy::Believer => fantasized.gp.predict(&u).0[0],
                PendingFantasy::LiarWorst => worst,
                PendingFantasy::LiarMean => mean,
            };
            // A pending point the factor cannot take (numerically on top of a told one) adds
            // nothing that the told point does not already say.
            let _ = fantasized.gp.add(&u, value);
        }
        fantasized
    }

    /// Records an observation. `x` may be any point inside the bounds (asked or not); `y` must
    /// be finite. If `x` is a pending point (within [`PENDING_TOLERANCE`] of the unit cube in
    /// every coordinate of an asked one: a float32 cast or a rounding to 6 decimals is
    /// absorbed), it is no longer pending, and `x` as told is recorded; a point told farther
    /// from the asked one (clipped, rounded coarsely) leaves that one pending:
    /// [`Optimizer::abandon`] it. A coordinate outside its bound by at most
    /// [`PENDING_TOLERANCE`] of its range (a float32 cast of an asked point on the bound) is
    /// recorded on the bound. On error nothing changes.
    pub fn tell(&mut self, x: &[f64], y: f64) -> Result<()> {
        let x = &self.config.space.check_near(x, PENDING_TOLERANCE)?;
        if !y.is_finite() {
            return Err(Error::NonFiniteValue(y));
        }
        if let Some(i) = self.pending_index(x) {
            self.pending.remove(i);
        }
        self.observations.push(Observation { x: x.to_vec(), y });
        let n = self.observations.len();
        // Keep the GP current in O(n^2) when the hyperparameters stay as they are.
        if let Some(mut model) = self.model.take() {
            if model.n + 1 == n {
                let u = self.config.space.to_unit(x);
                if model.gp.add(&u, 0.0).is_ok() {
                    let (_, targets, map) = self.training_data(n);
                    model.gp.set_targets(targets);
                    model.n = n;
                    model.map = map;
                    self.model = Some(model);
                }
            }
        }
        Ok(())
    }

    /// Posterior mean and standard deviation of the objective (user units and sign) at each
    /// point of `points` (user units). Needs at least one observation. Uses the last fit's
    /// hyperparameters (an ask after the initial design fits them, unless every told value is
    /// equal); before the first fit, the default ones.
    /// With an [`OutputWarping`] the GP's mean maps back to the objective's posterior median,
    /// and its standard deviation to first order (times the slope of the inverse transform).
    pub fn predict(&mut self, points: &[Vec<f64>]) -> Result<Vec<(f64, f64)>> {
        for p in points {
            self.config.space.check_finite(p)?;
        }
        if self.observations.is_empty() {
            return Err(invalid("predict", "there are no observations yet; tell at least one"));
        }
        let model = self.current_model()?;
        let flat: Vec<f64> = points.iter().flat_map(|p| self.config.space.to_unit(p)).collect();
        let (means, vars) = model.gp.predict(&flat);
        let out = means
            .iter()
            .zip(&vars)
            .map(|(m, v)| (model.map.value(*m), model.map.spread(*m, v.sqrt())))
            .collect();
        self.model = Some(model);
        Ok(out)
    }

    /// Unit-cube inputs and standardized (warped, if so configured), maximization-oriented
    /// targets of the first `n` observations, with the map that made the targets.
    fn training_data(&self, n: usize) -> (Vec<f64>, Vec<f64>, OutputMap) {
        let obs = &self.observations[..n];
        let ys: Vec<f64> = obs.iter().map(|o| o.y).collect();
        let map = OutputMap::fit(&ys, self.config.direction.sign(), self.config.output_warping);
        let inputs = obs.iter().flat_map(|o| self.config.space.to_unit(&o.x)).collect();
        let targets = ys.iter().map(|&y| map.target(y)).collect();
        (inputs, targets, map)
    }

    /// The model of all told observations, taken out of `self.model` (put it back after use):
    /// the live one if it is current, else rebuilt.
    fn current_model(&mut self) -> Result<Model> {
        match self.model.take() {
            Some(m) if m.n == self.observations.len() => Ok(m),
            _ => self.rebuild_model(),
        }
    }

    /// Rebuilds the GP exactly as the live path built it: a full factorization of the first
    /// `factored_at` observations, then one incremental extension per later observation.
    fn rebuild_model(&self) -> Result<Model> {
        let n = self.observations.len();
        let dim = self.config.space.dim();
        let hyper =
            self.hyperparameters.clone().unwrap_or_else(|| self.config.fit.default_start(dim));
        let base = self.factored_at.min(n).max(1);
        let (inputs, _, _) = self.training_data(base);
        let mut gp = GaussianProcess::new(self.kernel(), hyper, inputs, vec![0.0; base], dim)?
            .with_prior_mean(self.config.fit.prior_mean);
        for o in &self.observations[base..n] {
            gp.add(&self.config.space.to_unit(&o.x), 0.0)?;
        }
        let (_, targets, map) = self.training_data(n);
        gp.set_targets(targets);
        Ok(Model { gp, n, map })
    }

    fn maximize_acquisition(
        &self,
        model: &Model,
        sampler: &dyn CandidateSampler,
        rng: &mut Rng,
    ) -> Vec<f64> {
        let dim = self.config.space.dim();
        let acquisition = self.acquisition_at(model.gp.hyperparameters()).for_polishing();
        // The incumbent f(x*) of eqs. 5-6: the best posterior mean at an observed point. With
        // noiseless observations that is the best observed (standardized) value; with noise it
        // is not one lucky draw.
        let best = model.gp.training_means().into_iter().fold(f64::NEG_INFINITY, f64::max);
        // EI is polished (and scored) as log-EI.
        let noise_sd = match acquisition {
            Acquisition::LogEi { .. } if self.config.augmented_ei => {
                let floor = self.config.fit.noise_variance_bounds.0;
                (model.gp.hyperparameters().noise_variance - floor).max(0.0).sqrt()
            }
            _ => 0.0,
        };
        let polish_box = sampler.polish_box(dim);
        let mut candidates = sampler.sample(self.config.candidates, dim, rng);
        if self.config.local_candidates > 0 {
            let mut ranked: Vec<usize> = (0..model.n).collect();
            let dir = self.config.direction;
            ranked.sort_by(|&a, &b| {
                let (ya, yb) = (self.observations[a].y, self.observations[b].y);
                (dir.sign() * yb).total_cmp(&(dir.sign() * ya))
            });
            ranked.truncate(5);
            let centres: Vec<Vec<f64>> = ranked
                .iter()
                .map(|&i| self.config.space.to_unit(&self.observations[i].x))
                .collect();
            for k in 0..self.config.local_candidates {
                let centre = &centres[k % centres.len()];
                let sd = 0.1 / f64::powi(2.0, (k % 3) as i32);
                for (t, c) in centre.iter().enumerate() {
                    let (lo, hi) = polish_box[t];
                    candidates.push((c + sd * rng.normal()).clamp(lo, hi));
                }
            }
        }
        let count = candidates.len() / dim;
        let (means, vars) = model.gp.predict(&candidates);
        let scores: Vec<f64> = means
            .iter()
            .zip(&vars)
            .map(|(m, v)| {
                let std = v.sqrt();
                let s = acquisition.value(*m, std, best) + augmented_ei_factor(noise_sd, std).0;
                if s.is_nan() {
                    f64::NEG_INFINITY
                } else {
                    s
                }
            })
            .collect();
        let mut order: Vec<usize> = (0..count).collect();
        order.sort_by(|&a, &b| scores[b].total_cmp(&scores[a]));
        let mut best_point = candidates[order[0] * dim..(order[0] + 1) * dim].to_vec();
        let mut best_score = scores[order[0]];
        if self.config.polish_starts == 0 || self.config.polish_iterations == 0 {
            return self.unobserved(best_point, &candidates, &order, dim, &[]);
        }
        let mut polished = Vec::new();
        let options = LbfgsOptions {
            max_iterations: self.config.polish_iterations,
            max_evaluations: 2 * self.config.polish_iterations + 1,
            gradient_tolerance: 1e-9,
            value_tolerance: 1e-12,
            memory: 6,
            first_step: 0.05,
        };
        for &idx in order.iter().take(self.config.polish_starts) {
            let start = &candidates[idx * dim..(idx + 1) * dim];
            let objective = |u: &[f64]| {
                let p = model.gp.predict_with_gradient(u);
                let var = p.variance;
                let (s, ds_dvar) = if var > MIN_STD * MIN_STD {
                    let s = var.sqrt();
                    (s, 0.5 / s)
                } else {
                    (MIN_STD, 0.0)
                };
                let (value, d_mean, d_std) = acquisition.value_and_gradient(p.mean, s, best);
                let (log_factor, d_log_factor) = augmented_ei_factor(noise_sd, s);
                let (value, d_std) = (value + log_factor, d_std + d_log_factor);
                let grad = (0..dim)
                    .map(|t| {
                        -(d_mean * p.mean_gradient[t] + d_std * ds_dvar * p.variance_gradient[t])
                    })
                    .collect();
                Some((-value, grad))
            };
            let r = minimize(objective, start, &polish_box, options);
            if -r.value > best_score {
                best_score = -r.value;
                best_point = r.x.clone();
            }
            polished.push((-r.value, r.x));
        }
        polished.sort_by(|a, b| b.0.total_cmp(&a.0));
        let polished: Vec<Vec<f64>> = polished.into_iter().map(|(_, x)| x).collect();
        self.unobserved(best_point, &candidates, &order, dim, &polished)
    }

    /// `best` unless it repeats an observation (within [`DUPLICATE_TOLERANCE`] of the unit
    /// cube in every coordinate), as it does on a flat or very noisy objective where every
    /// polished start runs into the same corner, or comes within [`PENDING_SEPARATION`] of a
    /// pending point: then the best-scoring point that is new, first among the `polished` ones,
    /// then among the candidates in score `order`.
    fn unobserved(
        &self,
        best: Vec<f64>,
        candidates: &[f64],
        order: &[usize],
        dim: usize,
        polished: &[Vec<f64>],
    ) -> Vec<f64> {
        let observed: Vec<Vec<f64>> =
            self.observations.iter().map(|o| self.config.space.to_unit(&o.x)).collect();
        let pending: Vec<Vec<f64>> =
            self.pending.iter().map(|x| self.config.space.to_unit(x)).collect();
        let new = |u: &[f64]| {
            !observed
                .iter()
                .any(|o| o.iter().zip(u).all(|(a, b)| (a - b).abs() <= DUPLICATE_TOLERANCE))
                && !pending.iter().any(|p| {
                    p.iter().zip(u).map(|(a, b)| (a - b).powi(2)).sum::<f64>().sqrt()
                        < PENDING_SEPARATION
                })
        };
        if new(&best) {
            return best;
        }
        polished
            .iter()
            .map(Vec::as_slice)
            .chain(order.iter().map(|&i| &candidates[i * dim..(i + 1) * dim]))
            .find(|u| new(u))
            .map(<[f64]>::to_vec)
            .unwrap_or(best)
    }
}

/// The logarithm of the augmented-EI factor `1 - noise_sd / sqrt(std^2 + noise_sd^2)` (see
/// [`OptimizerConfig::augmented_ei`]) and its derivative in `std`; `(0, 0)` without noise.
pub fn augmented_ei_factor(noise_sd: f64, std: f64) -> (f64, f64) {
    if noise_sd <= 0.0 {
        return (0.0, 0.0);
    }
    let total = (std * std + noise_sd * noise_sd).sqrt();
    let r = noise_sd / total;
    if r >= 1.0 {
        // std is below rounding of noise_sd: a repeat of a told point is worth nothing.
        return (f64::NEG_INFINITY, 0.0);
    }
    ((-r).ln_1p(), noise_sd * std / (total * total * total) / (1.0 - r))
}

/// The default [`OptimizerConfig::refit_growth`]: on the peer suite's budgets (n <= 100) it
/// refits at every ask but every other one from n = 100; it makes the 500-evaluation run of
/// Rosenbrock-15 cheaper (tools/peers/long_run.py).
pub const DEFAULT_REFIT_GROWTH: f64 = 0.02;

/// The smallest distance (Euclidean, unit cube) between a new ask and a pending point. With
/// the believer fantasy, the acquisition near a pending point can stay the highest up to
/// rounding, and a batch would evaluate one point twice; a little farther, a point tells
/// little that the pending one will not. Chosen by `tools/peers/batch.py` (q = 4, 10 seeds,
/// 60 evaluations; docs/results/workers.md) among 1e-3, 0.02, 0.05 and 0.1: 0.02 gave the
/// smallest geometric mean of the regret ratios to sequential on both schedules.
pub const PENDING_SEPARATION: f64 = 0.02;

/// Candidates drawn for an exploring ask (all told values equal) whose point repeats a told
/// one or comes too close to a pending one.
const EXPLORE_FALLBACKS: usize = 64;

/// A told point closer than this to a pending one in every unit-cube coordinate (a fraction of
/// each parameter's range), or than a float32 cast moves it ([`crate::Parameter::margin`]), is
/// that pending point's result. It absorbs a point cast to float32 (an error of at most 6e-8 of
/// its magnitude, whatever the range) or rounded to 6 decimals in a range of at least 0.5; at
/// 1e-9, such a point stayed pending and every later ask kept away from the best region.
pub const PENDING_TOLERANCE: f64 = 1e-6;

/// The fitted noise variance, as a fraction of the fitted signal variance, above which an ask
/// uses [`OptimizerConfig::noisy_acquisition`]. After 60 evaluations of the peer suite
/// (`tools/peers`, 5 seeds), the fits of the noiseless functions lie below 1e-3 except on
/// Ackley-10 (up to 1) and Zakharov-20 (1.1e-3), and those of the noisy variants (1 to 5 % of
/// the range) between 1.7e-3 and 0.8. 0.01 is a first guess between the two, not tuned: in a
/// script that switched by the previous ask's fit (30 seeds, default against log-EI at every
/// ask), 0.003, 0.01 and 0.03 gave geometric means of the median-regret ratios of 0.82, 0.79
/// and 0.80 over the noisy cells and 0.99 over the noiseless ones each.
pub const NOISY_FIT_RATIO: f64 = 0.01;

/// The weight of UCB where none is given: the default of the front ends' `lambda` and of
/// [`OptimizerConfig::noisy_acquisition`].
pub const DEFAULT_UCB_LAMBDA: f64 = 2.0;

/// The default [`OptimizerConfig::noisy_acquisition`]: UCB with [`DEFAULT_UCB_LAMBDA`].
pub const DEFAULT_NOISY_ACQUISITION: Acquisition = Acquisition::Ucb { lambda: DEFAULT_UCB_LAMBDA };

/// Two points closer than this in every unit-cube coordinate are the same observation.
pub const DUPLICATE_TOLERANCE: f64 = 1e-9;
