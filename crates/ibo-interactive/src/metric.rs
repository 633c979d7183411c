//! Interaction metrics: at the start of each episode, should the decision maker be asked?
//!
//! The paper's three metrics (Interactive Bayesian Optimization section): random
//! (epsilon-greedy), regular (every N episodes) and improvement (improvement rate over a window
//! below a threshold). [`MetricConfig`] is their validated, serializable configuration and
//! [`Metric`] the built metric, whose state serializes too.
//!
//! # How the loop calls a metric
//!
//! Once at the start of every episode that may be interactive, with `episode` the 0-based index
//! of the episode about to run and `best_history[i]` the best return observed up to and
//! including episode `i` (so normally `best_history.len() == episode`). A "not during the
//! initial design" rule belongs to the loop: it simply does not call the metric before the
//! design is complete. Calls must be made in the same order on replay (the random metric
//! draws one number per call; the improvement metric remembers when it last asked).

use crate::error::{invalid, Error, Result};
use ibo_core::Rng;
use serde::{Deserialize, Serialize};
use std::str::FromStr;

/// Default `epsilon` of the random metric: ask with probability 0.1.
pub const DEFAULT_EPSILON: f64 = 0.9;
/// Default period of the regular metric (paper, Fig. 2b: jumps "every 25 episodes").
pub const DEFAULT_EVERY: usize = 25;
/// Default window of the improvement metric (episodes): the regular metric's period, so that
/// neither metric can ask more than once per 25 episodes and the two differ only in whether a
/// window that still improves is skipped. (With a window of 10 the improvement metric could ask
/// 2.5 times as often as the regular one, and on the calibrated tasks it did: 12 queries per run
/// against 5.)
pub const DEFAULT_WINDOW: usize = DEFAULT_EVERY;
/// Default threshold of the improvement metric ([`RateBase::Run`]): ask when the last window
/// improved at less than a tenth of the run's mean rate.
pub const DEFAULT_THRESHOLD: f64 = 0.1;
/// Floor of the [`RateBase::Best`] scale `max(|best_{t-W}|, MIN_SCALE)`, so that a best
/// return of 0 does not divide by zero.
pub const MIN_SCALE: f64 = 1e-12;

/// What the improvement metric divides the last window's improvement by.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RateBase {
    /// The run's own mean improvement per episode since its first episode. The rate is the
    /// ratio of the window's improvement per episode to it: 1 for a run that improves evenly,
    /// 0 for a window without a new best. It does not depend on the offset, scale or sign of
    /// the returns. The default of every constructor.
    Run,
    /// `|best at the window's start|`: relative improvement per episode. This project's first
    /// definition; it depends on the returns' offset (the same gain counts 14 times more at a
    /// best of -5 than at -70, and a best near 0 makes any gain huge). Kept because sessions
    /// saved before [`RateBase::Run`] existed carry no base and must replay as they ran.
    Best,
}

impl RateBase {
    /// The base of a serialized metric that names none: [`RateBase::Best`], the only one that
    /// existed when such files were written.
    fn unnamed() -> Self {
        Self::Best
    }

    /// `"run"` or `"best"`.
    pub fn name(self) -> &'static str {
        match self {
            Self::Run => "run",
            Self::Best => "best",
        }
    }
}

/// Decides whether to query the decision maker at the start of an episode.
pub trait InteractionMetric {
    /// `episode`: 0-based index of the episode about to run. `best_history`: best-so-far return
    /// after each completed episode (non-decreasing, return units). `rng`: the loop's stream for
    /// the metric. Returns `true` to ask the decision maker in this episode.
    fn should_ask(&mut self, episode: usize, best_history: &[f64], rng: &mut Rng) -> bool;
}

/// Epsilon-greedy: draw `u` uniform in `[0, 1)` and ask when `u > epsilon`, i.e. with
/// probability `1 - epsilon` in every episode.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "RandomRaw")]
pub struct RandomMetric {
    epsilon: f64,
}

#[derive(Deserialize)]
struct RandomRaw {
    epsilon: f64,
}

impl TryFrom<RandomRaw> for RandomMetric {
    type Error = Error;
    fn try_from(raw: RandomRaw) -> Result<Self> {
        Self::new(raw.epsilon)
    }
}

impl RandomMetric {
    /// `epsilon` must lie in `[0, 1]` (1 never asks, 0 asks almost always).
    pub fn new(epsilon: f64) -> Result<Self> {
        if !(0.0..=1.0).contains(&epsilon) {
            return Err(invalid(
                "epsilon",
                format!(
                    "{epsilon} must lie in [0, 1]; the decision maker is asked with \
                         probability 1 - epsilon, e.g. 0.9 asks in one episode in ten"
                ),
            ));
        }
        Ok(Self { epsilon })
    }

    /// Ask when a uniform draw exceeds this.
    pub fn epsilon(&self) -> f64 {
        self.epsilon
    }
}

impl InteractionMetric for RandomMetric {
    fn should_ask(&mut self, _episode: usize, _best_history: &[f64], rng: &mut Rng) -> bool {
        rng.uniform() > self.epsilon
    }
}

/// Asks at episodes `every, 2 every, 3 every, ...` (0-based), i.e. after each block of `every`
/// completed episodes; never at episode 0. Stateless.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "RegularRaw")]
pub struct RegularMetric {
    every: usize,
}

#[derive(Deserialize)]
struct RegularRaw {
    every: usize,
}

impl TryFrom<RegularRaw> for RegularMetric {
    type Error = Error;
    fn try_from(raw: RegularRaw) -> Result<Self> {
        Self::new(raw.every)
    }
}

impl RegularMetric {
    /// `every >= 1` episodes.
    pub fn new(every: usize) -> Result<Self> {
        if every == 0 {
            return Err(invalid("every", "must be at least 1 episode; the paper uses 25"));
        }
        Ok(Self { every })
    }

    /// Episodes between queries.
    pub fn every(&self) -> usize {
        self.every
    }
}

impl InteractionMetric for RegularMetric {
    fn should_ask(&mut self, episode: usize, _best_history: &[f64], _rng: &mut Rng) -> bool {
        episode > 0 && episode.is_multiple_of(self.every)
    }
}

/// Asks when the best return stagnates. With `n = best_history.len()`, `W = window`,
/// `now = best_history[n - 1]`, `then = best_history[n - 1 - W]` and
/// `first = best_history[0]`, the improvement rate over the last `W` completed episodes is
///
/// - [`RateBase::Run`]: `rate = ((now - then) / W) / ((now - first) / (n - 1))`, the window's
///   improvement per episode over the run's mean improvement per episode (0 when the run has
///   not improved since its first episode);
/// - [`RateBase::Best`]: `rate = (now - then) / max(|then|, MIN_SCALE) / W`, the relative
///   improvement per episode.
///
/// The rate is measured on the best return of all episodes so far, the decision maker's
/// included, and the metric asks when `rate < threshold`. It never asks before `W + 1`
/// episodes are complete, nor when the history holds a non-finite value, and after asking at
/// episode `e` it waits until episode `e + W` so that the next judgement covers only episodes
/// after the interaction (otherwise a stagnating run would ask in every episode).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "ImprovementRaw")]
pub struct ImprovementMetric {
    window: usize,
    threshold: f64,
    relative_to: RateBase,
    last_asked: Option<usize>,
}

#[derive(Deserialize)]
struct ImprovementRaw {
    window: usize,
    threshold: f64,
    #[serde(default = "RateBase::unnamed")]
    relative_to: RateBase,
    #[serde(default)]
    last_asked: Option<usize>,
}

impl TryFrom<ImprovementRaw> for ImprovementMetric {
    type Error = Error;
    fn try_from(raw: ImprovementRaw) -> Result<Self> {
        let mut metric = Self::new(raw.window, raw.threshold, raw.relative_to)?;
        metric.last_asked = raw.last_asked;
        Ok(metric)
    }
}

impl ImprovementMetric {
    /// `window >= 1` episodes; `threshold` finite (a ratio to the run's rate, or a relative
    /// improvement per episode, as `relative_to` says).
    pub fn new(window: usize, threshold: f64, relative_to: RateBase) -> Result<Self> {
        if window == 0 {
            return Err(invalid("window", "must be at least 1 episode, e.g. 25"));
        }
        if !threshold.is_finite() {
            let example = match relative_to {
                RateBase::Run => "0.1 (a tenth of the run's mean rate)",
                RateBase::Best => "0.001 (0.1 % per episode)",
            };
            return Err(invalid(
                "threshold",
                format!("{threshold} is not finite; give a rate such as {example}"),
            ));
        }
        Ok(Self { window, threshold, relative_to, last_asked: None })
    }

    /// Episodes the improvement is measured over.
    pub fn window(&self) -> usize {
        self.window
    }

    /// The rate below which it asks.
    pub fn threshold(&self) -> f64 {
        self.threshold
    }

    /// What the window's improvement is divided by.
    pub fn relative_to(&self) -> RateBase {
        self.relative_to
    }

    /// The episode of the last query, if any.
    pub fn last_asked(&self) -> Option<usize> {
        self.last_asked
    }

    /// The improvement rate defined above, or `None` with fewer than `window + 1` entries or a
    /// non-finite entry at either end of the window or at the start.
    pub fn rate(&self, best_history: &[f64]) -> Option<f64> {
        let n = best_history.len();
        if n < self.window + 1 {
            return None;
        }
        let now = best_history[n - 1];
        let then = best_history[n - 1 - self.window];
        if !(now.is_finite() && then.is_finite()) {
            return None;
        }
        let window = self.window as f64;
        Some(match self.relative_to {
            RateBase::Run => {
                let first = best_history[0];
                if !first.is_finite() {
                    return None;
                }
                let overall = (now - first) / (n - 1) as f64;
                if overall > 0.0 {
                    (now - then) / window / overall
                } else {
                    0.0
                }
            }
            RateBase::Best => (now - then) / then.abs().max(MIN_SCALE) / window,
        })
    }
}

impl InteractionMetric for ImprovementMetric {
    fn should_ask(&mut self, episode: usize, best_history: &[f64], _rng: &mut Rng) -> bool {
        if self.last_asked.is_some_and(|last| episode < last + self.window) {
            return false;
        }
        let ask = self.rate(best_history).is_some_and(|rate| rate < self.threshold);
        if ask {
            self.last_asked = Some(episode);
        }
        ask
    }
}

/// Configuration of a metric; serialized with a `kind` tag, e.g.
/// `{"kind":"regular","every":25}`. [`MetricConfig::build`] validates.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum MetricConfig {
    /// Ask when a uniform draw exceeds `epsilon`.
    Random {
        /// In `[0, 1]`.
        epsilon: f64,
    },
    /// Ask every `every` episodes.
    Regular {
        /// Episodes between queries, >= 1.
        every: usize,
    },
    /// Ask when the best value's improvement rate over `window` episodes falls below
    /// `threshold` ([`ImprovementMetric`] defines the rate).
    Improvement {
        /// Episodes, >= 1.
        window: usize,
        /// The rate below which it asks.
        threshold: f64,
        /// What the window's improvement is divided by. A config that names none is read as
        /// [`RateBase::Best`], so that session logs written before [`RateBase::Run`] replay as
        /// they ran; [`MetricConfig::improvement`] and every front end give [`RateBase::Run`].
        #[serde(default = "RateBase::unnamed")]
        relative_to: RateBase,
    },
}

impl Default for MetricConfig {
    /// Regular, every 25 episodes.
    fn default() -> Self {
        Self::Regular { every: DEFAULT_EVERY }
    }
}

impl MetricConfig {
    /// Names accepted by [`FromStr`].
    pub const NAMES: [&'static str; 3] = ["random", "regular", "improvement"];

    /// The random metric with its default `epsilon` 0.9.
    pub fn random() -> Self {
        Self::Random { epsilon: DEFAULT_EPSILON }
    }

    /// The regular metric with its default period 25.
    pub fn regular() -> Self {
        Self::Regular { every: DEFAULT_EVERY }
    }

    /// The improvement metric with its default window 25 and threshold 0.1, relative to the
    /// run's mean rate.
    pub fn improvement() -> Self {
        Self::improvement_with(DEFAULT_WINDOW, DEFAULT_THRESHOLD)
    }

    /// The improvement metric relative to the run's mean rate ([`RateBase::Run`]).
    pub fn improvement_with(window: usize, threshold: f64) -> Self {
        Self::Improvement { window, threshold, relative_to: RateBase::Run }
    }

    /// The first episode (0-based) at which this metric asks after an initial design of
    /// `initial` episodes, where that is known before the run: the regular metric's first
    /// multiple of its period at or after the design. `None` for the random and improvement
    /// metrics, whose asks depend on draws and on the returns.
    pub fn first_query(&self, initial: usize) -> Option<usize> {
        match *self {
            Self::Regular { every } if every > 0 => Some(initial.max(1).div_ceil(every) * every),
            _ => None,
        }
    }

    /// Validates and builds the metric (fresh state).
    pub fn build(&self) -> Result<Metric> {
        Ok(match *self {
            Self::Random { epsilon } => Metric::Random(RandomMetric::new(epsilon)?),
            Self::Regular { every } => Metric::Regular(RegularMetric::new(every)?),
            Self::Improvement { window, threshold, relative_to } => {
                Metric::Improvement(ImprovementMetric::new(window, threshold, relative_to)?)
            }
        })
    }
}

impl FromStr for MetricConfig {
    type Err = Error;
    /// A metric name (case-insensitive) with its default settings.
    fn from_str(text: &str) -> Result<Self> {
        match text.trim().to_ascii_lowercase().as_str() {
            "random" => Ok(Self::random()),
            "regular" => Ok(Self::regular()),
            "improvement" => Ok(Self::improvement()),
            _ => Err(Error::Unknown {
                kind: "interaction metric",
                name: text.to_string(),
                allowed: Self::NAMES.join(", "),
            }),
        }
    }
}

/// A built metric with its state; serialized with a `kind` tag like [`MetricConfig`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Metric {
    /// The random metric.
    Random(RandomMetric),
    /// The regular metric.
    Regular(RegularMetric),
    /// The improvement metric.
    Improvement(ImprovementMetric),
}

impl InteractionMetric for Metric {
    fn should_ask(&mut self, episode: usize, best_history: &[f64], rng: &mut Rng) -> bool {
        match self {
            Self::Random(m) => m.should_ask(episode, best_history, rng),
            Self::Regular(m) => m.should_ask(episode, best_history, rng),
            Self::Improvement(m) => m.should_ask(episode, best_history, rng),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// With epsilon = 0.9 the ask probability is 0.1; over 20 000 episodes the count is within
    /// 5 binomial standard deviations sqrt(n 0.1 0.9) = 42.4 of 2000.
    #[test]
    fn random_asks_with_probability_one_minus_epsilon() {
        let mut metric = MetricConfig::random().build().unwrap();
        let mut rng = Rng::seed_from_u64(11);
        let n = 20_000;
        let asks = (0..n).filter(|&e| metric.should_ask(e, &[], &mut rng)).count();
        assert!((asks as f64 - 2000.0).abs() < 5.0 * 42.43, "{asks}");
        let mut never = RandomMetric::new(1.0).unwrap();
        assert!((0..1000).all(|e| !never.should_ask(e, &[], &mut rng)));
    }

    #[test]
    fn regular_asks_every_n_episodes() {
        let mut metric = MetricConfig::regular().build().unwrap();
        let mut rng = Rng::seed_from_u64(0);
        let asked: Vec<usize> = (0..150).filter(|&e| metric.should_ask(e, &[], &mut rng)).collect();
        assert_eq!(asked, vec![25, 50, 75, 100, 125]);
        // The first ask after a design of d episodes is the first asking episode >= d.
        for (every, design) in [(25, 10), (25, 25), (25, 26), (3, 4), (1, 0), (4, 0)] {
            let config = MetricConfig::Regular { every };
            let mut metric = config.build().unwrap();
            let first = (design..1000).find(|&e| metric.should_ask(e, &[], &mut rng));
            assert_eq!(config.first_query(design), first, "every {every}, design {design}");
        }
        assert_eq!(MetricConfig::random().first_query(10), None);
        assert_eq!(MetricConfig::improvement().first_query(10), None);
    }

    /// History 10, 10, 10.5, ...: with W = 2 the relative rate at n = 3 is
    /// (10.5 - 10) / 10 / 2 = 0.025.
    #[test]
    fn improvement_rate_relative_to_best() {
        let m = ImprovementMetric::new(2, 0.01, RateBase::Best).unwrap();
        assert_eq!(m.rate(&[10.0, 10.0]), None);
        let rate = m.rate(&[10.0, 10.0, 10.5]).unwrap();
        assert!((rate - 0.025).abs() < 1e-15);
        // Negative returns: scale |then|: (-45 - -50) / 50 / 2 = 0.05.
        assert!((m.rate(&[-50.0, -48.0, -45.0]).unwrap() - 0.05).abs() < 1e-15);
        // Zero best return: scale floored at MIN_SCALE.
        assert!(m.rate(&[0.0, 0.0, 0.0]).unwrap().abs() < 1e-300);
        assert_eq!(m.rate(&[f64::NAN, 1.0, 1.0]), None);
    }

    /// History 0, 4, 6, 7 with W = 2: the window gains (7 - 4) / 2 = 1.5 per episode, the run
    /// (7 - 0) / 3 per episode, so the rate is 1.5 / (7 / 3) = 9 / 14.
    #[test]
    fn improvement_rate_relative_to_the_run() {
        let m = ImprovementMetric::new(2, 0.1, RateBase::Run).unwrap();
        assert_eq!(m.rate(&[0.0, 4.0]), None);
        let rate = m.rate(&[0.0, 4.0, 6.0, 7.0]).unwrap();
        assert!((rate - 9.0 / 14.0).abs() < 1e-15, "{rate}");
        // An even climb has rate 1 whatever the offset, scale or sign of the returns, where the
        // relative rate changes with them.
        let even = |offset: f64, scale: f64| -> Vec<f64> {
            (0..8).map(|i| offset + scale * i as f64).collect()
        };
        for (offset, scale) in [(0.0, 1.0), (-1000.0, 1.0), (-5.0, 0.01), (300.0, 50.0)] {
            assert!((m.rate(&even(offset, scale)).unwrap() - 1.0).abs() < 1e-12);
        }
        // Relative to the best the same even climbs give 0.02 / 4.95 / 2 and 100 / 550 / 2.
        let best = ImprovementMetric::new(2, 0.1, RateBase::Best).unwrap();
        let near_zero = best.rate(&even(-5.0, 0.01)).unwrap();
        let far = best.rate(&even(300.0, 50.0)).unwrap();
        assert!((near_zero - 0.02 / 4.95 / 2.0).abs() < 1e-12 && far / near_zero > 40.0);
        // A run that never improved, and a window without a new best, have rate 0.
        assert_eq!(m.rate(&[3.0; 5]), Some(0.0));
        assert_eq!(m.rate(&[0.0, 5.0, 5.0, 5.0]), Some(0.0));
        assert_eq!(m.rate(&[f64::NEG_INFINITY, 1.0, 2.0]), None);
    }

    /// The episodes at which `metric` asks over `episodes` episodes, when episode `e` returns
    /// `best(e)` (a best-so-far curve).
    fn asks_over(metric: &mut Metric, episodes: usize, best: impl Fn(usize) -> f64) -> Vec<usize> {
        let mut rng = Rng::seed_from_u64(0);
        let mut history = Vec::new();
        let mut asked = Vec::new();
        for episode in 0..episodes {
            if metric.should_ask(episode, &history, &mut rng) {
                asked.push(episode);
            }
            history.push(best(episode));
        }
        asked
    }

    /// A run that improves for 15 episodes and then stagnates: with W = 10 the first ask is
    /// at the first episode whose window contains only stagnation, then every W. So with
    /// either base.
    #[test]
    fn improvement_asks_on_stagnation_then_waits_a_window() {
        for (relative_to, threshold) in [(RateBase::Run, 0.1), (RateBase::Best, 0.001)] {
            let mut metric =
                MetricConfig::Improvement { window: 10, threshold, relative_to }.build().unwrap();
            let asked = asks_over(&mut metric, 60, |e| if e < 15 { e as f64 } else { 14.0 });
            // Window [n-11, n-1] flat from n - 11 = 14, i.e. episode n = 25.
            assert_eq!(asked, vec![25, 35, 45, 55], "{relative_to:?}");
        }
    }

    /// A run that keeps improving, but ever more slowly (best sqrt(e)): relative to the run it
    /// asks once the window's rate is below a tenth of the run's; the default window 25 waits.
    #[test]
    fn improvement_relative_to_the_run_asks_when_the_rate_breaks_down() {
        let mut metric = MetricConfig::improvement().build().unwrap();
        let asked = asks_over(&mut metric, 400, |e| (e as f64).sqrt());
        // With n entries the window gains sqrt(n - 1) - sqrt(n - 26) over 25 episodes and
        // the run sqrt(n - 1) over n - 1, so the rate is below 0.1 from the n where
        // 10 (n - 1) (sqrt(n - 1) - sqrt(n - 26)) < 25 sqrt(n - 1): never, since the ratio
        // tends to 1/2. A sqrt curve slows, but never below half the run's mean rate.
        assert!(asked.is_empty(), "{asked:?}");
        // A curve that climbs for 50 episodes and then gains only 0.01 per episode does ask.
        let mut metric = MetricConfig::improvement().build().unwrap();
        let asked = asks_over(&mut metric, 120, |episode| {
            let e = episode as f64;
            if episode < 50 {
                e
            } else {
                49.0 + 0.01 * (e - 49.0)
            }
        });
        // At episode 74 the window (entries 48 to 73) gains 1.24 over 25 episodes and the run
        // 49.24 over 73: a rate of 0.0735 < 0.1 (at episode 73 it is 0.130). The next
        // judgement, 25 episodes later, sees 0.25 gained against 49.49 over 98: 0.0198.
        assert_eq!(asked, vec![74, 99], "{asked:?}");
    }

    #[test]
    fn builders_reject_invalid_settings() {
        for eps in [-0.1, 1.1, f64::NAN] {
            assert!(MetricConfig::Random { epsilon: eps }.build().is_err());
        }
        assert!(MetricConfig::Regular { every: 0 }.build().is_err());
        assert!(MetricConfig::improvement_with(0, 0.1).build().is_err());
        let err = MetricConfig::improvement_with(5, f64::INFINITY).build().unwrap_err();
        assert!(err.to_string().contains("threshold"));
        assert!(serde_json::from_str::<Metric>(r#"{"kind":"regular","every":0}"#).is_err());
    }

    #[test]
    fn parse_and_serde_round_trips() {
        assert_eq!("Improvement".parse::<MetricConfig>().unwrap(), MetricConfig::improvement());
        assert!("greedy".parse::<MetricConfig>().unwrap_err().to_string().contains("regular"));
        let config = MetricConfig::Regular { every: 7 };
        let json = serde_json::to_string(&config).unwrap();
        assert_eq!(json, r#"{"kind":"regular","every":7}"#);
        assert_eq!(serde_json::from_str::<MetricConfig>(&json).unwrap(), config);

        // State survives a round trip: the improvement metric remembers its last query.
        let mut metric = MetricConfig::improvement_with(2, 0.5).build().unwrap();
        let mut rng = Rng::seed_from_u64(0);
        assert!(metric.should_ask(3, &[1.0, 1.0, 1.0], &mut rng));
        let json = serde_json::to_string(&metric).unwrap();
        let mut back: Metric = serde_json::from_str(&json).unwrap();
        assert_eq!(back, metric);
        assert!(!back.should_ask(4, &[1.0; 4], &mut rng));
        assert!(back.should_ask(5, &[1.0; 5], &mut rng));
    }

    /// A metric or config written before `relative_to` existed reads as relative to the best,
    /// so an old session log replays as it ran; new ones name their base.
    #[test]
    fn unnamed_base_reads_as_best_and_new_configs_name_theirs() {
        let old: MetricConfig =
            serde_json::from_str(r#"{"kind":"improvement","window":10,"threshold":0.001}"#)
                .unwrap();
        assert_eq!(
            old,
            MetricConfig::Improvement { window: 10, threshold: 0.001, relative_to: RateBase::Best }
        );
        let state: Metric = serde_json::from_str(
            r#"{"kind":"improvement","window":10,"threshold":0.001,"last_asked":30}"#,
        )
        .unwrap();
        match state {
            Metric::Improvement(m) => {
                assert_eq!((m.relative_to(), m.last_asked()), (RateBase::Best, Some(30)))
            }
            other => panic!("{other:?}"),
        }
        let json = serde_json::to_string(&MetricConfig::improvement()).unwrap();
        assert_eq!(
            json,
            r#"{"kind":"improvement","window":25,"threshold":0.1,"relative_to":"run"}"#
        );
        assert!(serde_json::from_str::<MetricConfig>(
            r#"{"kind":"improvement","window":10,"threshold":0.1,"relative_to":"mean"}"#
        )
        .is_err());
    }
}
