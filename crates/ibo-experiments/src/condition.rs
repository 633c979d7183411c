//! The conditions an experiment compares: baselines without interaction, the strong baseline,
//! and the IBO modes under each interaction metric.

use ibo_interactive::{MetricConfig, Mode};

/// A non-interactive baseline on the paper's sampling scheme.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Baseline {
    /// Expected improvement (eq. 5), kappa 0.
    Ei,
    /// Probability of improvement (eq. 6).
    Pi,
    /// Upper confidence bound (eq. 7).
    Ucb,
}

impl Baseline {
    /// Names accepted in `baselines.acquisitions`.
    pub const NAMES: [&'static str; 3] = ["ei", "pi", "ucb"];

    /// Parses a name (exact, lower case).
    pub fn parse(name: &str) -> Option<Self> {
        match name {
            "ei" => Some(Self::Ei),
            "pi" => Some(Self::Pi),
            "ucb" => Some(Self::Ucb),
            _ => None,
        }
    }

    /// Lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            Self::Ei => "ei",
            Self::Pi => "pi",
            Self::Ucb => "ucb",
        }
    }
}

/// An interaction metric's name (its settings live in the config).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum MetricName {
    /// Epsilon-greedy.
    Random,
    /// Every N episodes.
    Regular,
    /// When the improvement rate stalls.
    Improvement,
}

impl MetricName {
    /// Names accepted in `interaction.metrics`, in the paper's order.
    pub const NAMES: [&'static str; 3] = ["random", "regular", "improvement"];

    /// Parses a name (exact, lower case).
    pub fn parse(name: &str) -> Option<Self> {
        match name {
            "random" => Some(Self::Random),
            "regular" => Some(Self::Regular),
            "improvement" => Some(Self::Improvement),
            _ => None,
        }
    }

    /// Lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            Self::Random => "random",
            Self::Regular => "regular",
            Self::Improvement => "improvement",
        }
    }
}

/// One condition of an experiment.
#[derive(Debug, Clone, PartialEq)]
pub enum Condition {
    /// A baseline without interaction, with the paper's sampling scheme.
    Baseline(Baseline),
    /// The library's default optimizer: log-EI (UCB at the asks whose fit reads the returns as
    /// noisy) over quasi-random and local candidates, polished by L-BFGS. Not in the paper;
    /// shows what a good optimizer alone reaches.
    Strong,
    /// IBO: a mode under a metric, with the simulated decision maker.
    Interactive {
        /// Preference, shaping or mixture.
        mode: Mode,
        /// Which metric.
        metric: MetricName,
        /// Its validated settings.
        settings: MetricConfig,
    },
    /// `of` with `q` (at least 2) episodes in flight: the same condition on q robots. Each ask
    /// counts the q - 1 episodes still running as pending; they come back in the order started.
    InFlight {
        /// Episodes at once.
        q: usize,
        /// The condition run so.
        of: Box<Condition>,
    },
}

impl Condition {
    /// The stable name stored in the database: `baseline-ei`, `strong-log-ei`,
    /// `mixture-regular`, ...
    pub fn name(&self) -> String {
        match self {
            Self::Baseline(b) => format!("baseline-{}", b.name()),
            Self::Strong => "strong-log-ei".into(),
            Self::Interactive { mode, metric, .. } => format!("{mode}-{}", metric.name()),
            Self::InFlight { q, of } => format!("{}-q{q}", of.name()),
        }
    }

    /// A label for figures and tables.
    pub fn label(&self) -> String {
        match self {
            Self::Baseline(b) => format!("baseline {}", b.name().to_uppercase()),
            Self::Strong => "log-EI/UCB + polishing (library default)".into(),
            Self::Interactive { mode, metric, .. } => format!("{mode} / {} IM", metric.name()),
            Self::InFlight { q, of } => format!("{}, {q} in flight", of.label()),
        }
    }

    /// The condition without episodes in flight (itself, unless [`Condition::InFlight`]).
    pub fn base(&self) -> &Condition {
        match self {
            Self::InFlight { of, .. } => of.base(),
            other => other,
        }
    }

    /// Episodes running at once (1: the paper's loop).
    pub fn in_flight(&self) -> usize {
        match self {
            Self::InFlight { q, .. } => *q,
            _ => 1,
        }
    }

    /// The IBO mode, if interactive with one episode at a time (the paper's panels show
    /// those; a condition with episodes in flight is a row of its own).
    pub fn mode(&self) -> Option<Mode> {
        match self {
            Self::Interactive { mode, .. } => Some(*mode),
            _ => None,
        }
    }

    /// The metric, if interactive with one episode at a time.
    pub fn metric(&self) -> Option<MetricName> {
        match self {
            Self::Interactive { metric, .. } => Some(*metric),
            _ => None,
        }
    }
}
