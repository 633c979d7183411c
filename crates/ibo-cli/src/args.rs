//! Argument groups that `ibo optimize` and `ibo serve` share: the interaction metric and the
//! proposal, and the ROS2 environment. Values left unset are the defaults (optimize) or, when
//! a session file is resumed, the stored ones (serve). Every value given is checked, with its
//! flag named, and a value of another metric than the chosen one is refused (it would be
//! dropped).

use crate::choices::{Choice, MetricArg, RateBaseArg, TaskArg};
use anyhow::{bail, Context, Result};
use clap::Args;
use ibo_core::Space;
use ibo_interactive::{MetricConfig, ProposalConfig, RateBase};
use std::time::Duration;

/// When to ask the decision maker, and how a preference narrows the proposal.
#[derive(Args, Debug, Clone, Default)]
pub struct MetricArgs {
    /// Interaction metric: random | regular (default) | improvement.
    #[arg(long, value_parser = Choice::<MetricArg>::new("metric"))]
    pub metric: Option<MetricArg>,
    /// Random metric: ask when a uniform draw exceeds epsilon, in [0, 1] (default 0.9).
    #[arg(long, allow_negative_numbers = true)]
    pub epsilon: Option<f64>,
    /// Regular metric: ask every N episodes, N >= 1 (default 25).
    #[arg(long)]
    pub every: Option<usize>,
    /// Improvement metric: window in episodes, >= 1 (default 25).
    #[arg(long)]
    pub window: Option<usize>,
    /// Improvement metric: ask when the window's improvement per episode falls below this
    /// fraction of the run's mean improvement per episode (default 0.1).
    #[arg(long, allow_negative_numbers = true)]
    pub threshold: Option<f64>,
    /// Improvement metric: what the window's rate is divided by: run (the run's mean rate,
    /// default) or best (|best| at the window's start, as sessions saved before `run` existed).
    #[arg(long, value_parser = Choice::<RateBaseArg>::new("relative-to"))]
    pub relative_to: Option<RateBaseArg>,
    /// sigma_pref of eq. 9: variance of a preferred dimension in unit-cube units, > 0
    /// (default 0.01, a standard deviation of a tenth of the range).
    #[arg(long, allow_negative_numbers = true)]
    pub sigma_pref: Option<f64>,
}

impl MetricArgs {
    /// The flags given.
    pub fn given(&self) -> Vec<&'static str> {
        let flags = [
            ("--metric", self.metric.is_some()),
            ("--epsilon", self.epsilon.is_some()),
            ("--every", self.every.is_some()),
            ("--window", self.window.is_some()),
            ("--threshold", self.threshold.is_some()),
            ("--relative-to", self.relative_to.is_some()),
            ("--sigma-pref", self.sigma_pref.is_some()),
        ];
        flags.into_iter().filter(|(_, given)| *given).map(|(flag, _)| flag).collect()
    }

    /// The metric, `None` when no metric flag is given. Checks every given value.
    pub fn metric(&self) -> Result<Option<MetricConfig>> {
        self.metric_over(None)
    }

    /// [`MetricArgs::metric`] over `stored`, a resumed session's metric: without `--metric`
    /// the stored kind is the chosen one, and the values of its kind that are not given are
    /// the stored ones (so that `--window 30` resumes an improvement session whose threshold
    /// was set).
    pub fn metric_over(&self, stored: Option<&MetricConfig>) -> Result<Option<MetricConfig>> {
        let improvement = MetricConfig::improvement();
        let (default_window, default_threshold) = match improvement {
            MetricConfig::Improvement { window, threshold, .. } => (window, threshold),
            _ => unreachable!("the improvement metric's defaults"),
        };
        if let Some(epsilon) = self.epsilon {
            MetricConfig::Random { epsilon }.build().context("--epsilon")?;
        }
        if let Some(every) = self.every {
            MetricConfig::Regular { every }.build().context("--every")?;
        }
        if let Some(window) = self.window {
            MetricConfig::improvement_with(window, default_threshold)
                .build()
                .context("--window")?;
        }
        if let Some(threshold) = self.threshold {
            MetricConfig::improvement_with(default_window, threshold)
                .build()
                .context("--threshold")?;
        }
        let given = self.metric.is_some()
            || self.epsilon.is_some()
            || self.every.is_some()
            || self.window.is_some()
            || self.threshold.is_some()
            || self.relative_to.is_some();
        if !given {
            return Ok(None);
        }
        let stored_kind = stored.map(|m| match m {
            MetricConfig::Random { .. } => MetricArg::Random,
            MetricConfig::Regular { .. } => MetricArg::Regular,
            MetricConfig::Improvement { .. } => MetricArg::Improvement,
        });
        let chosen = self.metric.or(stored_kind).unwrap_or(MetricArg::Regular);
        let (of_another, owner): (Vec<&str>, &str) = {
            let flags = [
                ("--epsilon", self.epsilon.is_some(), MetricArg::Random),
                ("--every", self.every.is_some(), MetricArg::Regular),
                ("--window", self.window.is_some(), MetricArg::Improvement),
                ("--threshold", self.threshold.is_some(), MetricArg::Improvement),
                ("--relative-to", self.relative_to.is_some(), MetricArg::Improvement),
            ];
            let stray: Vec<_> =
                flags.iter().filter(|(_, given, of)| *given && *of != chosen).collect();
            let owner = match stray.first().map(|(_, _, of)| of) {
                Some(MetricArg::Random) => "random",
                Some(MetricArg::Regular) => "regular",
                _ => "improvement",
            };
            (stray.iter().map(|(flag, _, _)| *flag).collect(), owner)
        };
        if !of_another.is_empty() {
            let name = match chosen {
                MetricArg::Random => "random",
                MetricArg::Regular => "regular",
                MetricArg::Improvement => "improvement",
            };
            let whose = match (self.metric, stored_kind) {
                (Some(_), _) => "",
                (None, Some(_)) => " (the stored session's)",
                (None, None) => " (the default)",
            };
            return Err(crate::dropped_flags(
                &of_another,
                &format!("--metric {owner}, and the metric is {name}{whose}"),
                &format!("use --metric {owner}, or "),
            ));
        }
        let base = match stored {
            Some(m) if Some(chosen) == stored_kind => m.clone(),
            _ => chosen.defaults(),
        };
        let metric = match base {
            MetricConfig::Random { epsilon } => {
                MetricConfig::Random { epsilon: self.epsilon.unwrap_or(epsilon) }
            }
            MetricConfig::Regular { every } => {
                MetricConfig::Regular { every: self.every.unwrap_or(every) }
            }
            MetricConfig::Improvement { window, threshold, relative_to } => {
                MetricConfig::Improvement {
                    window: self.window.unwrap_or(window),
                    threshold: self.threshold.unwrap_or(threshold),
                    relative_to: self.relative_to.map_or(relative_to, RateBase::from),
                }
            }
        };
        Ok(Some(metric))
    }

    /// The proposal with `--sigma-pref`, `None` when it is not given.
    pub fn proposal(&self) -> Result<Option<ProposalConfig>> {
        self.sigma_pref
            .map(|variance| {
                ProposalConfig::builder()
                    .preference_variance(variance)
                    .build()
                    .context("--sigma-pref")
            })
            .transpose()
    }
}

/// The environment node over ROS2 topics (`--env ros2`).
#[derive(Args, Debug, Clone)]
pub struct Ros2EnvArgs {
    /// With --env ros2: namespace of the topics.
    #[arg(long, default_value = "/ibo")]
    pub namespace: String,
    /// With --env ros2: seconds to wait for each episode's return.
    #[arg(long, default_value_t = 60.0)]
    pub episode_timeout: f64,
    /// With --env ros2: seconds without a reply after which the parameters are sent again.
    #[arg(long, default_value_t = 5.0)]
    pub resend_interval: f64,
    /// With --env ros2: seconds without an announce after which an identified environment
    /// node (`ibo ros2 env --name`) counts as gone and its episode goes to another node.
    #[arg(long, default_value_t = 5.0)]
    pub node_timeout: f64,
    /// With --env ros2: the remote environment's task (one of `ibo env`'s), which
    /// gives the bounds, the parameter names, the simulated DM's reference and what the page
    /// draws. Otherwise give --bounds (ibo optimize only).
    #[arg(long, value_parser = Choice::<TaskArg>::new("task"))]
    pub ros2_task: Option<TaskArg>,
}

/// `value` seconds as a duration: positive, finite and representable, else an error naming
/// `flag`.
pub fn positive_seconds(value: f64, flag: &str) -> Result<Duration> {
    if !(value.is_finite() && value > 0.0) {
        bail!("{flag} must be a positive number of seconds, got {value}");
    }
    Duration::try_from_secs_f64(value)
        .with_context(|| format!("{flag} {value} is too long a time; give at most a few days"))
}

impl Ros2EnvArgs {
    /// The flags given with a value other than their default (`--namespace` is also the
    /// decision maker's, with `--dm ros2`).
    pub fn given(&self) -> Vec<&'static str> {
        let flags = [
            ("--namespace", self.namespace != "/ibo"),
            ("--episode-timeout", self.episode_timeout.total_cmp(&60.0).is_ne()),
            ("--resend-interval", self.resend_interval.total_cmp(&5.0).is_ne()),
            ("--node-timeout", self.node_timeout.total_cmp(&5.0).is_ne()),
            ("--ros2-task", self.ros2_task.is_some()),
        ];
        flags.into_iter().filter(|(_, given)| *given).map(|(flag, _)| flag).collect()
    }

    /// The search space (from --ros2-task, or `bounds`) and the task's reference point.
    pub fn space(&self, bounds: Option<&str>) -> Result<(Space, Option<Vec<f64>>)> {
        positive_seconds(self.episode_timeout, "--episode-timeout")?;
        positive_seconds(self.resend_interval, "--resend-interval")?;
        positive_seconds(self.node_timeout, "--node-timeout")?;
        match (self.ros2_task, bounds) {
            (Some(_), Some(_)) => bail!("give either --ros2-task or --bounds, not both"),
            (Some(task), None) => {
                let task = ibo_envs::TaskName::from(task).task();
                Ok((task.space().clone(), Some(task.x_ref().to_vec())))
            }
            (None, Some(text)) => Ok((Space::parse_bounds(text)?, None)),
            (None, None) => bail!(
                "--env ros2 needs the remote environment's bounds: --ros2-task NAME \
                 (cartpole, reacher, panda, cartpole-halton, reacher-near, panda-cartesian) or --bounds \"lo:hi,lo:hi,...\""
            ),
        }
    }
}
