//! The experiment config: a TOML file, read once and validated into an [`Experiment`] that the
//! rest of the crate trusts.
//!
//! Every key is required (but for the optional ones marked below) and unknown keys are errors,
//! so that a config states everything a result depends on. The format (see `configs/quick.toml` for a complete, commented file):
//!
//! ```toml
//! name = "quick"            # the report's label and results folder (results/NAME)
//! seed = 1                  # run r of every condition uses seeds derived from (seed, r)
//! episodes = 40             # episodes per run, > optimizer.initial_points
//! runs = 4                  # independent runs per condition, >= 1
//!
//! [task]
//! environment = "cartpole"          # cartpole | reacher | panda, or a calibrated task:
//!                                   # cartpole-halton | reacher-near | panda-cartesian
//! representation = "state_basis"    # must be the task's shipped representation
//!
//! [optimizer]                       # shared by every condition
//! initial_points = 10               # quasi-random design points, >= 1
//! candidates = 512                  # acquisition candidates per ask, >= 1
//! # in_flight = 4                   # optional: episodes at once (q robots), default 1;
//! #                                 # a list ([1, 4]) runs every condition at each
//!
//! [baselines]                       # non-interactive conditions
//! acquisitions = ["ei", "pi", "ucb"]  # each on the paper's sampling scheme
//! pi_kappa = 0.01                   # PI margin, standardized units, >= 0
//! ucb_lambda = 2.0                  # UCB weight, >= 0
//! strong = true                     # add the library default (log-EI/UCB, polishing)
//!
//! [interaction]                     # IBO conditions: every mode x every metric
//! modes = ["preference", "shaping", "mixture"]
//! metrics = ["random", "regular", "improvement"]
//! random = { epsilon = 0.9 }        # settings of each listed metric
//! regular = { every = 25 }
//! improvement = { window = 25, threshold = 0.1 }  # relative_to = "run" (default) or "best"
//!
//! [decision_maker]                  # the simulated DM
//! # kind = "oracle"                 # optional: "oracle" (knows the task's x_ref, default) or
//! #                                 # "rollout" (edits what it sees in x_best's rollout)
//! dims = 2
//! step = 0.5
//! noise_sd = 0.02
//! # error_rate = 0.1                # optional, rollout only: share of wrong answers
//! ```

use crate::condition::{Baseline, Condition, MetricName};
use crate::error::{Error, Result};
use crate::problem::Problem;
use ibo_interactive::{MetricConfig, Mode, RateBase};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The file as written, before validation. Serialized (as JSON) into the results database to
/// recognize the config on `--resume`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawConfig {
    /// A label for the report.
    pub name: String,
    /// Master seed of the experiment.
    pub seed: u64,
    /// Episodes per run.
    pub episodes: i64,
    /// Runs per condition.
    pub runs: i64,
    /// The environment and representation.
    pub task: RawTask,
    /// Settings shared by all conditions.
    pub optimizer: RawOptimizer,
    /// Non-interactive conditions.
    pub baselines: RawBaselines,
    /// Interactive conditions.
    pub interaction: RawInteraction,
    /// The simulated decision maker.
    pub decision_maker: RawDecisionMaker,
}

/// `[task]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawTask {
    /// A shipped task: `cartpole`, `reacher`, `panda`.
    pub environment: String,
    /// The representation kind of that task (`state_basis`, `time_basis`, ...).
    pub representation: String,
}

/// `[optimizer]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawOptimizer {
    /// Quasi-random design points at the start of each run.
    pub initial_points: i64,
    /// Acquisition candidates per ask.
    pub candidates: i64,
    /// Episodes running at once (the paper's loop: 1, the default), or a list: every
    /// condition is then run at each listed q, as conditions of their own
    /// ([`Condition::InFlight`]). With q > 1 each ask counts the q - 1 episodes still running
    /// as pending; the episodes come back in the order they started, as q episodes of equal
    /// length on q robots would. Omitted when 1, so configs stored before it existed are
    /// recognized on `--resume`.
    #[serde(default, skip_serializing_if = "InFlightSetting::is_default")]
    pub in_flight: InFlightSetting,
}

/// `optimizer.in_flight`: one q for every condition, or a list of them.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum InFlightSetting {
    /// Every condition at this q.
    One(i64),
    /// Every condition at each q.
    Each(Vec<i64>),
}

impl Default for InFlightSetting {
    fn default() -> Self {
        Self::One(1)
    }
}

impl InFlightSetting {
    fn is_default(&self) -> bool {
        *self == Self::One(1)
    }

    fn values(&self) -> Vec<i64> {
        match self {
            Self::One(q) => vec![*q],
            Self::Each(qs) => qs.clone(),
        }
    }
}

/// `[baselines]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawBaselines {
    /// `ei`, `pi`, `ucb`.
    pub acquisitions: Vec<String>,
    /// PI's margin kappa (standardized units).
    pub pi_kappa: f64,
    /// UCB's weight lambda.
    pub ucb_lambda: f64,
    /// Whether to add the library's default optimizer as a strong baseline.
    pub strong: bool,
}

/// `[interaction]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawInteraction {
    /// `preference`, `shaping`, `mixture`.
    pub modes: Vec<String>,
    /// `random`, `regular`, `improvement`.
    pub metrics: Vec<String>,
    /// Settings of the random metric (required when listed).
    pub random: Option<RawRandom>,
    /// Settings of the regular metric (required when listed).
    pub regular: Option<RawRegular>,
    /// Settings of the improvement metric (required when listed).
    pub improvement: Option<RawImprovement>,
}

/// `[interaction.random]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawRandom {
    /// Ask when a uniform draw exceeds epsilon.
    pub epsilon: f64,
}

/// `[interaction.regular]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawRegular {
    /// Ask every this many episodes.
    pub every: i64,
}

/// `[interaction.improvement]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawImprovement {
    /// Episodes over which the improvement rate is measured.
    pub window: i64,
    /// Ask when the rate falls below this ([`ibo_interactive::metric::ImprovementMetric`]).
    pub threshold: f64,
    /// What the window's improvement is divided by: `run` (the run's mean improvement per
    /// episode, the default) or `best` (|best at the window's start|). Always stored, so a
    /// results database written before the base existed (the `best` definition) is refused
    /// rather than resumed with another metric.
    #[serde(default = "run_base")]
    pub relative_to: RateBase,
}

fn run_base() -> RateBase {
    RateBase::Run
}

/// `[decision_maker]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawDecisionMaker {
    /// Optional: `oracle` (default; moves toward the task's reference solution) or `rollout`
    /// (looks at the rollout of x_best and edits what it sees, [`crate::rollout_dm`]).
    #[serde(default, skip_serializing_if = "DmKind::is_oracle")]
    pub kind: DmKind,
    /// Dimensions shaped and preferred per interaction.
    pub dims: i64,
    /// Fraction of the way toward x_ref (oracle) or of the edit read off the rollout.
    pub step: f64,
    /// Hand noise, fraction of each range.
    pub noise_sd: f64,
    /// Optional, rollout DM only: probability that an answer is wrong (default 0).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub error_rate: f64,
}

fn is_zero(v: &f64) -> bool {
    *v == 0.0
}

/// Which simulated decision maker answers the queries.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DmKind {
    /// `ibo_interactive::SimulatedDecisionMaker`: moves toward the reference solution.
    #[default]
    Oracle,
    /// [`crate::rollout_dm::RolloutDecisionMaker`]: edits what it sees in the rollout.
    Rollout,
}

impl DmKind {
    fn is_oracle(&self) -> bool {
        *self == Self::Oracle
    }
}

/// The simulated decision maker's validated settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DecisionMakerSettings {
    /// Which DM.
    pub kind: DmKind,
    /// Dimensions shaped and preferred per interaction, `1..=d`.
    pub dims: usize,
    /// Fraction of the way toward x_ref (or of the rollout DM's edit), in `(0, 1]`.
    pub step: f64,
    /// Hand-noise sd as a fraction of each parameter's range, `>= 0`.
    pub noise_sd: f64,
    /// Probability of a wrong answer (rollout DM), in `[0, 1]`.
    pub error_rate: f64,
}

/// A validated experiment: the trusted form of a config file.
#[derive(Debug, Clone)]
pub struct Experiment {
    raw: RawConfig,
    /// Episodes per run (>= 1).
    pub episodes: usize,
    /// Runs per condition (>= 1).
    pub runs: usize,
    /// Design points per run (>= 1).
    pub initial_points: usize,
    /// Candidates per ask (>= 1).
    pub candidates: usize,
    /// Every condition, baselines first, in the report's order.
    pub conditions: Vec<Condition>,
    /// The simulated DM.
    pub decision_maker: DecisionMakerSettings,
    /// What the runs optimize.
    pub problem: Problem,
}

/// Allowed environments (the shipped tasks).
pub const ENVIRONMENTS: [&str; 6] = ibo_envs::TASK_NAMES;

/// The checks of a config that is about to run, beyond [`Experiment::from_raw`]'s, which
/// also reads the configs stored with results made before these checks existed (so that
/// their reports can still be written).
pub(crate) fn check_new(raw: &RawConfig, file: &str) -> Result<()> {
    let bad = |key: &str, value: String, allowed: String| Error::ConfigValue {
        file: file.to_string(),
        key: key.to_string(),
        value,
        allowed,
    };
    let (episodes, initial_points) = (raw.episodes, raw.optimizer.initial_points);
    if episodes <= initial_points {
        return Err(bad(
            "episodes",
            episodes.to_string(),
            format!(
                "must exceed optimizer.initial_points = {initial_points}: the first \
                 {initial_points} episodes of every run are the quasi-random design, the \
                 same in every condition, so no condition could differ"
            ),
        ));
    }
    let name = raw.name.trim();
    if name.is_empty() || name == "." || name == ".." || name.contains(['/', '\\']) {
        return Err(bad(
            "name",
            format!("{:?}", raw.name),
            "must be a plain folder name (no '/', not empty, not '.' or '..'): the results \
             go to results/NAME unless --out is given"
                .into(),
        ));
    }
    Ok(())
}

/// A metric's settings as they are written in the config (`{ epsilon = 1.5 }`).
fn as_toml(settings: &MetricConfig) -> String {
    match settings {
        MetricConfig::Random { epsilon } => format!("{{ epsilon = {epsilon} }}"),
        MetricConfig::Regular { every } => format!("{{ every = {every} }}"),
        MetricConfig::Improvement { window, threshold, relative_to } => format!(
            "{{ window = {window}, threshold = {threshold}, relative_to = \"{}\" }}",
            relative_to.name()
        ),
    }
}

impl Experiment {
    /// Reads and validates `path`. Errors name the file, the key and what is allowed.
    pub fn from_file(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path)
            .map_err(|source| Error::ReadConfig { file: path.to_path_buf(), source })?;
        Self::from_toml(&text, &path.display().to_string())
    }

    /// Parses and validates TOML text; `file` names it in errors.
    pub fn from_toml(text: &str, file: &str) -> Result<Self> {
        let raw: RawConfig = toml::from_str(text).map_err(|e| Error::ConfigSyntax {
            file: file.to_string(),
            message: e.to_string().trim_end().to_string(),
        })?;
        let experiment = Self::from_raw(raw, file)?;
        check_new(&experiment.raw, file)?;
        Ok(experiment)
    }

    /// Validates a parsed config.
    pub fn from_raw(raw: RawConfig, file: &str) -> Result<Self> {
        let bad = |key: &str, value: String, allowed: String| Error::ConfigValue {
            file: file.to_string(),
            key: key.to_string(),
            value,
            allowed,
        };
        let count = |key: &str, value: i64, what: &str| -> Result<usize> {
            if value < 1 {
                return Err(bad(key, value.to_string(), format!("must be at least 1 ({what})")));
            }
            Ok(value as usize)
        };
        let episodes = count("episodes", raw.episodes, "episodes per run")?;
        let runs = count("runs", raw.runs, "independent runs per condition")?;
        let initial_points =
            count("optimizer.initial_points", raw.optimizer.initial_points, "design points")?;
        let candidates =
            count("optimizer.candidates", raw.optimizer.candidates, "candidates per ask")?;
        let mut in_flight: Vec<usize> = Vec::new();
        let listed = raw.optimizer.in_flight.values();
        if listed.is_empty() {
            return Err(bad(
                "optimizer.in_flight",
                "[]".into(),
                "list at least one number of episodes at once (1 is the paper's loop)".into(),
            ));
        }
        for (i, q) in listed.into_iter().enumerate() {
            let key = match raw.optimizer.in_flight {
                InFlightSetting::One(_) => "optimizer.in_flight".to_string(),
                InFlightSetting::Each(_) => format!("optimizer.in_flight[{i}]"),
            };
            let q = count(&key, q, "episodes running at once")?;
            if in_flight.contains(&q) {
                return Err(bad(&key, q.to_string(), "listed twice; list each q once".into()));
            }
            in_flight.push(q);
        }

        // The task and its representation.
        let task = ibo_envs::task(&raw.task.environment).map_err(|_| {
            bad(
                "task.environment",
                format!("{:?}", raw.task.environment),
                format!("unknown environment; allowed: {}", ENVIRONMENTS.join(", ")),
            )
        })?;
        let shipped = representation_kind(&task);
        if raw.task.representation != shipped {
            return Err(bad(
                "task.representation",
                format!("{:?}", raw.task.representation),
                format!(
                    "the {} task ships with the representation \"{shipped}\" (its bounds and \
                     reference solution belong to it); write \"{shipped}\"",
                    task.name()
                ),
            ));
        }
        let dimension = task.dimension();

        // Baselines.
        let mut conditions = Vec::new();
        let b = &raw.baselines;
        for (i, name) in b.acquisitions.iter().enumerate() {
            let baseline = Baseline::parse(name).ok_or_else(|| {
                bad(
                    &format!("baselines.acquisitions[{i}]"),
                    format!("{name:?}"),
                    format!("unknown baseline; allowed: {}", Baseline::NAMES.join(", ")),
                )
            })?;
            let condition = Condition::Baseline(baseline);
            if conditions.contains(&condition) {
                return Err(bad(
                    &format!("baselines.acquisitions[{i}]"),
                    format!("{name:?}"),
                    "listed twice; list each baseline once".into(),
                ));
            }
            conditions.push(condition);
        }
        if !(b.pi_kappa.is_finite() && b.pi_kappa >= 0.0) {
            return Err(bad(
                "baselines.pi_kappa",
                b.pi_kappa.to_string(),
                "must be a finite number >= 0".into(),
            ));
        }
        if !(b.ucb_lambda.is_finite() && b.ucb_lambda >= 0.0) {
            return Err(bad(
                "baselines.ucb_lambda",
                b.ucb_lambda.to_string(),
                "must be a finite number >= 0".into(),
            ));
        }
        if b.strong {
            conditions.push(Condition::Strong);
        }

        // Interactive conditions: every mode x every metric.
        let it = &raw.interaction;
        let mut modes = Vec::new();
        for (i, name) in it.modes.iter().enumerate() {
            let mode = match name.parse::<Mode>() {
                Ok(m) if m.is_interactive() && !modes.contains(&m) => m,
                Ok(m) if modes.contains(&m) => {
                    return Err(bad(
                        &format!("interaction.modes[{i}]"),
                        format!("{name:?}"),
                        "listed twice; list each mode once".into(),
                    ))
                }
                _ => {
                    return Err(bad(
                        &format!("interaction.modes[{i}]"),
                        format!("{name:?}"),
                        "unknown mode; allowed: preference, shaping, mixture (the baseline is \
                         listed under [baselines])"
                            .into(),
                    ))
                }
            };
            modes.push(mode);
        }
        let mut metrics = Vec::new();
        for (i, name) in it.metrics.iter().enumerate() {
            let metric = MetricName::parse(name).ok_or_else(|| {
                bad(
                    &format!("interaction.metrics[{i}]"),
                    format!("{name:?}"),
                    format!("unknown metric; allowed: {}", MetricName::NAMES.join(", ")),
                )
            })?;
            if metrics.iter().any(|(m, _)| *m == metric) {
                return Err(bad(
                    &format!("interaction.metrics[{i}]"),
                    format!("{name:?}"),
                    "listed twice; list each metric once".into(),
                ));
            }
            let missing = |table: &str, example: &str| {
                bad(
                    &format!("interaction.{table}"),
                    "missing".into(),
                    format!("the metric is listed, so give its settings, e.g. {example}"),
                )
            };
            let settings = match metric {
                MetricName::Random => MetricConfig::Random {
                    epsilon: it
                        .random
                        .as_ref()
                        .ok_or_else(|| missing("random", "random = { epsilon = 0.9 }"))?
                        .epsilon,
                },
                MetricName::Regular => {
                    let every = it
                        .regular
                        .as_ref()
                        .ok_or_else(|| missing("regular", "regular = { every = 25 }"))?
                        .every;
                    MetricConfig::Regular {
                        every: count("interaction.regular.every", every, "episodes")?,
                    }
                }
                MetricName::Improvement => {
                    let s = it.improvement.as_ref().ok_or_else(|| {
                        missing("improvement", "improvement = { window = 25, threshold = 0.1 }")
                    })?;
                    MetricConfig::Improvement {
                        window: count("interaction.improvement.window", s.window, "episodes")?,
                        threshold: s.threshold,
                        relative_to: s.relative_to,
                    }
                }
            };
            if let Err(e) = settings.build() {
                return Err(bad(
                    &format!("interaction.{}", metric.name()),
                    as_toml(&settings),
                    e.to_string(),
                ));
            }
            metrics.push((metric, settings));
        }
        // Settings given for a metric that is not listed are checked too: a bad value is a
        // mistake either way, and the results database stores the whole config.
        let unused = [
            it.random.as_ref().map(|r| ("random", MetricConfig::Random { epsilon: r.epsilon })),
            it.improvement.as_ref().filter(|r| r.window >= 1).map(|r| {
                let settings = MetricConfig::Improvement {
                    window: r.window as usize,
                    threshold: r.threshold,
                    relative_to: r.relative_to,
                };
                ("improvement", settings)
            }),
        ];
        for (table, settings) in unused.into_iter().flatten() {
            if let Err(e) = settings.build() {
                return Err(bad(
                    &format!("interaction.{table}"),
                    as_toml(&settings),
                    e.to_string(),
                ));
            }
        }
        if let Some(regular) = &it.regular {
            count("interaction.regular.every", regular.every, "episodes")?;
        }
        if let Some(improvement) = &it.improvement {
            count("interaction.improvement.window", improvement.window, "episodes")?;
        }
        if modes.is_empty() != metrics.is_empty() {
            let key = if modes.is_empty() { "interaction.modes" } else { "interaction.metrics" };
            return Err(bad(
                key,
                "[]".into(),
                "IBO conditions are every mode x every metric: list at least one of each, or \
                 leave both lists empty for baselines only"
                    .into(),
            ));
        }
        for &mode in &modes {
            for (metric, settings) in &metrics {
                conditions.push(Condition::Interactive {
                    mode,
                    metric: *metric,
                    settings: settings.clone(),
                });
            }
        }
        if conditions.is_empty() {
            return Err(bad(
                "baselines.acquisitions",
                "[]".into(),
                "the config has no condition: list a baseline or IBO modes and metrics".into(),
            ));
        }
        if !modes.is_empty() && !conditions.contains(&Condition::Baseline(Baseline::Ei)) {
            return Err(bad(
                "baselines.acquisitions",
                format!("{:?}", b.acquisitions),
                "the report tests every IBO condition against the EI baseline: include \"ei\""
                    .into(),
            ));
        }

        // Every condition at each q: q = 1 is the condition itself.
        let conditions: Vec<Condition> = conditions
            .into_iter()
            .flat_map(|condition| {
                in_flight.iter().map(move |&q| match q {
                    1 => condition.clone(),
                    q => Condition::InFlight { q, of: Box::new(condition.clone()) },
                })
            })
            .collect();

        // The simulated decision maker.
        let dm = &raw.decision_maker;
        if dm.dims < 1 || dm.dims as usize > dimension {
            return Err(bad(
                "decision_maker.dims",
                dm.dims.to_string(),
                format!("must lie in 1..={dimension} (the task has {dimension} parameters)"),
            ));
        }
        if !(dm.step > 0.0 && dm.step <= 1.0) {
            return Err(bad(
                "decision_maker.step",
                dm.step.to_string(),
                "must lie in (0, 1]: the fraction of the way from x_best to x_ref (oracle) or of \
                 the edit read off the rollout (rollout DM)"
                    .into(),
            ));
        }
        if !(dm.noise_sd.is_finite() && dm.noise_sd >= 0.0) {
            return Err(bad(
                "decision_maker.noise_sd",
                dm.noise_sd.to_string(),
                "must be finite and >= 0: a fraction of each parameter's range".into(),
            ));
        }
        if !(0.0..=1.0).contains(&dm.error_rate) {
            return Err(bad(
                "decision_maker.error_rate",
                dm.error_rate.to_string(),
                "must lie in [0, 1]: the probability that an answer is wrong".into(),
            ));
        }
        match dm.kind {
            DmKind::Oracle if dm.error_rate > 0.0 => {
                return Err(bad(
                    "decision_maker.error_rate",
                    dm.error_rate.to_string(),
                    "needs decision_maker.kind = \"rollout\": the oracle never answers wrong"
                        .into(),
                ))
            }
            DmKind::Rollout if !crate::rollout_dm::supports(&task) => {
                return Err(bad(
                    "decision_maker.kind",
                    "\"rollout\"".into(),
                    format!(
                        "the rollout DM reads CartPole state-basis, Reacher time-basis and Panda \
                         ProMP tasks, not `{}`; use \"oracle\"",
                        task.name()
                    ),
                ))
            }
            _ => {}
        }
        let decision_maker = DecisionMakerSettings {
            kind: dm.kind,
            dims: dm.dims as usize,
            step: dm.step,
            noise_sd: dm.noise_sd,
            error_rate: dm.error_rate,
        };
        let problem = Problem::Task(task.name().parse().expect("a shipped task's name"));
        Ok(Self {
            raw,
            episodes,
            runs,
            initial_points,
            candidates,
            conditions,
            decision_maker,
            problem,
        })
    }

    /// The comparison of `ibo compare` on a benchmark function: baseline EI, every IBO mode
    /// under every metric at the metrics' and the simulated DM's defaults, and the library's
    /// default optimizer. Not stored, so it has no config file; `raw()` describes it.
    pub fn benchmark(
        problem: Problem,
        seed: u64,
        episodes: usize,
        runs: usize,
        initial_points: usize,
        candidates: usize,
    ) -> Self {
        use ibo_interactive::decision_maker::{DEFAULT_DIMS, DEFAULT_NOISE_SD, DEFAULT_STEP};
        let metrics = [
            (MetricName::Random, MetricConfig::random()),
            (MetricName::Regular, MetricConfig::regular()),
            (MetricName::Improvement, MetricConfig::improvement()),
        ];
        let mut conditions = vec![Condition::Baseline(Baseline::Ei)];
        for mode in [Mode::Preference, Mode::Shaping, Mode::Mixture] {
            for (metric, settings) in &metrics {
                conditions.push(Condition::Interactive {
                    mode,
                    metric: *metric,
                    settings: settings.clone(),
                });
            }
        }
        conditions.push(Condition::Strong);
        let decision_maker = DecisionMakerSettings {
            kind: DmKind::Oracle,
            dims: DEFAULT_DIMS,
            step: DEFAULT_STEP,
            noise_sd: DEFAULT_NOISE_SD,
            error_rate: 0.0,
        };
        let raw = RawConfig {
            name: format!("compare {}", problem.label()),
            seed,
            episodes: episodes as i64,
            runs: runs as i64,
            task: RawTask { environment: problem.label(), representation: "function".into() },
            optimizer: RawOptimizer {
                initial_points: initial_points as i64,
                candidates: candidates as i64,
                in_flight: InFlightSetting::default(),
            },
            baselines: RawBaselines {
                acquisitions: vec!["ei".into()],
                pi_kappa: 0.0,
                ucb_lambda: 0.0,
                strong: true,
            },
            interaction: RawInteraction {
                modes: vec!["preference".into(), "shaping".into(), "mixture".into()],
                metrics: metrics.iter().map(|(m, _)| m.name().to_string()).collect(),
                random: None,
                regular: None,
                improvement: None,
            },
            decision_maker: RawDecisionMaker {
                kind: DmKind::Oracle,
                dims: DEFAULT_DIMS as i64,
                step: DEFAULT_STEP,
                noise_sd: DEFAULT_NOISE_SD,
                error_rate: 0.0,
            },
        };
        Self {
            raw,
            episodes,
            runs,
            initial_points,
            candidates,
            conditions,
            decision_maker,
            problem,
        }
    }

    /// The config as written.
    pub fn raw(&self) -> &RawConfig {
        &self.raw
    }

    /// The label.
    pub fn name(&self) -> &str {
        &self.raw.name
    }

    /// The master seed.
    pub fn seed(&self) -> u64 {
        self.raw.seed
    }

    /// The task's name (`cartpole`, ...).
    pub fn environment(&self) -> &str {
        &self.raw.task.environment
    }

    /// The representation's kind.
    pub fn representation(&self) -> &str {
        &self.raw.task.representation
    }

    /// What the runs optimize.
    pub fn problem(&self) -> &Problem {
        &self.problem
    }

    /// A fresh copy of the task.
    ///
    /// # Panics
    /// For a benchmark experiment ([`Experiment::benchmark`]), which has no task.
    pub fn task(&self) -> ibo_envs::Task {
        match &self.problem {
            Problem::Task(task) => task.task(),
            Problem::Function { .. } => panic!("a benchmark experiment has no task"),
        }
    }

    /// PI's kappa.
    pub fn pi_kappa(&self) -> f64 {
        self.raw.baselines.pi_kappa
    }

    /// UCB's lambda.
    pub fn ucb_lambda(&self) -> f64 {
        self.raw.baselines.ucb_lambda
    }

    /// The canonical form stored with the results: JSON of the parsed config, so comments,
    /// whitespace and key order do not matter, every value does.
    pub fn fingerprint(&self) -> String {
        serde_json::to_string(&self.raw).expect("the config serializes")
    }

    /// Total episodes of the whole experiment.
    pub fn total_episodes(&self) -> usize {
        self.conditions.len() * self.runs * self.episodes
    }
}

/// The `kind` tag of a task's representation (`state_basis`, `time_basis`, `dmp`, ...).
pub fn representation_kind(task: &ibo_envs::Task) -> String {
    serde_json::to_value(&task.config().representation)
        .ok()
        .and_then(|v| v.get("kind").and_then(|k| k.as_str()).map(str::to_string))
        .unwrap_or_default()
}

/// The top-level keys (dotted one level into tables) whose values differ between two stored
/// fingerprints; empty if they agree.
pub fn fingerprint_differences(stored: &str, current: &str) -> Vec<String> {
    let parse = |s: &str| serde_json::from_str::<serde_json::Value>(s).unwrap_or_default();
    let (a, b) = (parse(stored), parse(current));
    let mut keys = Vec::new();
    let empty = serde_json::Map::new();
    let (ma, mb) = (a.as_object().unwrap_or(&empty), b.as_object().unwrap_or(&empty));
    let mut names: Vec<&String> = ma.keys().chain(mb.keys()).collect();
    names.sort();
    names.dedup();
    for name in names {
        match (ma.get(name), mb.get(name)) {
            (Some(serde_json::Value::Object(x)), Some(serde_json::Value::Object(y))) => {
                let mut inner: Vec<&String> = x.keys().chain(y.keys()).collect();
                inner.sort();
                inner.dedup();
                for k in inner {
                    if x.get(k) != y.get(k) {
                        keys.push(format!("{name}.{k}"));
                    }
                }
            }
            (x, y) if x != y => keys.push(name.clone()),
            _ => {}
        }
    }
    if keys.is_empty() && a != b {
        keys.push("(whole config)".into());
    }
    keys
}
