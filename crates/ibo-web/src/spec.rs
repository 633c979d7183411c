//! What a session is: the task, the episode budget and Algorithm 1's configuration, validated
//! once when built ([`SpecRequest::build`]) and stored as the first record of a session file.

use crate::error::{invalid, Error, Result, Setting};
use ibo_core::{Direction, OptimizerConfig};
use ibo_envs::Task;
use ibo_interactive::{InteractiveOptimizer, MetricConfig, Mode, ProposalConfig, SessionConfig};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The episode seed of episode `episode` (0-based) of a session seeded with `seed`: the start
/// state of its rollout (CartPole's random start) is drawn from it. The run loop passes it to
/// the objective ([`ibo_core::evaluation_seed`]).
pub use ibo_core::evaluation_seed;

/// A validated session: the task name, the number of episodes and the loop's configuration.
/// The search space is the task's parameter bounds, maximized (returns).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SessionSpec {
    /// Task name (`cartpole`, `reacher`, `panda`).
    pub env: String,
    /// Total number of episodes (evaluations) of the session, >= 1.
    pub episodes: usize,
    /// Algorithm 1's configuration (optimizer, mode, metric, proposal).
    pub session: SessionConfig,
}

impl SessionSpec {
    /// The task this session optimizes.
    pub fn task(&self) -> Result<Task> {
        Ok(ibo_envs::task(&self.env)?)
    }

    /// A fresh loop for this spec.
    pub fn new_optimizer(&self) -> Result<InteractiveOptimizer> {
        Ok(InteractiveOptimizer::new(self.session.clone())?)
    }

    /// The session seed (the optimizer's; the metric and the evaluations use streams of it).
    pub fn seed(&self) -> u64 {
        self.session.optimizer.seed
    }
}

/// The paper's episode budget per task (Figs. 2-4: 150 for CartPole, 50 for Reacher and the
/// robot).
pub fn default_episodes(env: &str) -> usize {
    if env.starts_with("cartpole") {
        150
    } else {
        50
    }
}

/// The settings a user asks for; `None` means "the default" for a new session and "as stored"
/// when resuming one.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SpecRequest {
    /// Task name; default `cartpole`.
    pub env: Option<String>,
    /// Default [`Mode::Mixture`].
    pub mode: Option<Mode>,
    /// Default the regular metric at its default period.
    pub metric: Option<MetricConfig>,
    /// Default [`default_episodes`].
    pub episodes: Option<usize>,
    /// Quasi-random initial design points; default 10.
    pub initial_points: Option<usize>,
    /// Acquisition candidates per ask; default the optimizer's (1024).
    pub candidates: Option<usize>,
    /// Default 0.
    pub seed: Option<u64>,
    /// sigma_pref of eq. 9 (unit-cube variance); default the proposal's.
    pub sigma_pref: Option<f64>,
}

impl SpecRequest {
    /// A new session's spec: the given settings, defaults for the rest, all validated (the
    /// error names the [`Setting`]).
    pub fn build(&self) -> Result<SessionSpec> {
        let env = self.env.clone().unwrap_or_else(|| "cartpole".to_string());
        let task = ibo_envs::task(&env).map_err(|e| invalid(Setting::Env, e.to_string()))?;
        let mode = self.mode.unwrap_or(Mode::Mixture);
        if !mode.is_interactive() {
            return Err(invalid(
                Setting::Mode,
                "the baseline never asks the decision maker; use `ibo optimize` for it, or \
                 choose preference, shaping or mixture",
            ));
        }
        let metric = self.metric.clone().unwrap_or_else(MetricConfig::regular);
        metric.build().map_err(|e| invalid(Setting::Metric, e.to_string()))?;
        let episodes = self.episodes.unwrap_or_else(|| default_episodes(&env));
        if episodes == 0 {
            return Err(invalid(Setting::Episodes, "must be at least 1"));
        }
        let mut optimizer = OptimizerConfig::new(task.space().clone());
        optimizer.direction = Direction::Maximize;
        optimizer.initial_points = self.initial_points.unwrap_or(10);
        if episodes <= optimizer.initial_points {
            return Err(invalid(
                Setting::Episodes,
                format!(
                    "{episodes} episodes must exceed the {} initial ones: the decision maker is \
                     asked only after the quasi-random design, so this session would never ask \
                     you anything",
                    optimizer.initial_points
                ),
            ));
        }
        if let Some(candidates) = self.candidates {
            optimizer.candidates = candidates;
        }
        optimizer.seed = self.seed.unwrap_or(0);
        optimizer.validate().map_err(|e| invalid(Setting::Candidates, e.to_string()))?;
        let mut proposal = ProposalConfig::default();
        if let Some(variance) = self.sigma_pref {
            proposal = ProposalConfig::builder()
                .preference_variance(variance)
                .build()
                .map_err(|e| invalid(Setting::SigmaPref, e.to_string()))?;
        }
        let spec = SessionSpec {
            env,
            episodes,
            session: SessionConfig { proposal, ..SessionConfig::new(optimizer, mode, metric) },
        };
        InteractiveOptimizer::new(spec.session.clone())
            .map_err(|e| invalid(Setting::Mode, e.to_string()))?;
        Ok(spec)
    }

    /// When resuming `stored` (from `path`): every setting given must equal the stored one.
    pub fn check_against(&self, stored: &SessionSpec, path: &Path) -> Result<()> {
        let mismatch = |setting: Setting, stored: String, given: String| {
            Err(Error::ConfigMismatch { path: path.to_path_buf(), setting, stored, given })
        };
        let config = &stored.session;
        if let Some(env) = &self.env {
            if *env != stored.env {
                return mismatch(Setting::Env, stored.env.clone(), env.clone());
            }
        }
        if let Some(mode) = self.mode {
            if mode != config.mode {
                return mismatch(Setting::Mode, config.mode.to_string(), mode.to_string());
            }
        }
        if let Some(metric) = &self.metric {
            if *metric != config.metric {
                return mismatch(Setting::Metric, describe(&config.metric), describe(metric));
            }
        }
        if let Some(episodes) = self.episodes {
            if episodes != stored.episodes {
                return mismatch(
                    Setting::Episodes,
                    stored.episodes.to_string(),
                    episodes.to_string(),
                );
            }
        }
        let optimizer = &config.optimizer;
        if let Some(n) = self.initial_points {
            if n != optimizer.initial_points {
                return mismatch(
                    Setting::InitialPoints,
                    optimizer.initial_points.to_string(),
                    n.to_string(),
                );
            }
        }
        if let Some(n) = self.candidates {
            if n != optimizer.candidates {
                return mismatch(
                    Setting::Candidates,
                    optimizer.candidates.to_string(),
                    n.to_string(),
                );
            }
        }
        if let Some(seed) = self.seed {
            if seed != optimizer.seed {
                return mismatch(Setting::Seed, optimizer.seed.to_string(), seed.to_string());
            }
        }
        if let Some(variance) = self.sigma_pref {
            let stored_variance = config.proposal.preference_variance();
            if variance.to_bits() != stored_variance.to_bits() {
                return mismatch(
                    Setting::SigmaPref,
                    stored_variance.to_string(),
                    variance.to_string(),
                );
            }
        }
        Ok(())
    }
}

/// A metric as a person writes it: `regular every 5`, `random epsilon 0.9`,
/// `improvement window 25 threshold 0.1 relative to run`.
fn describe(metric: &MetricConfig) -> String {
    match metric {
        MetricConfig::Random { epsilon } => format!("random epsilon {epsilon}"),
        MetricConfig::Regular { every } => format!("regular every {every}"),
        MetricConfig::Improvement { window, threshold, relative_to } => {
            let base = relative_to.name();
            format!("improvement window {window} threshold {threshold} relative to {base}")
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_the_paper_cartpole_session() {
        let spec = SpecRequest::default().build().unwrap();
        assert_eq!(spec.env, "cartpole");
        assert_eq!(spec.episodes, 150, "paper, Fig. 2: 150 episodes");
        assert_eq!(spec.session.mode, Mode::Mixture);
        assert_eq!(spec.session.optimizer.space.dim(), 15, "paper: 15 CartPole parameters");
        assert_eq!(spec.session.optimizer.direction, Direction::Maximize);
    }

    #[test]
    fn bad_settings_name_their_setting() {
        let cases = [
            (SpecRequest { env: Some("pong".into()), ..Default::default() }, Setting::Env),
            (SpecRequest { mode: Some(Mode::Baseline), ..Default::default() }, Setting::Mode),
            (SpecRequest { episodes: Some(0), ..Default::default() }, Setting::Episodes),
            // No episode after the design: the DM would never be asked.
            (SpecRequest { episodes: Some(10), ..Default::default() }, Setting::Episodes),
            (
                SpecRequest { episodes: Some(11), initial_points: Some(11), ..Default::default() },
                Setting::Episodes,
            ),
            (SpecRequest { candidates: Some(0), ..Default::default() }, Setting::Candidates),
            (SpecRequest { sigma_pref: Some(-1.0), ..Default::default() }, Setting::SigmaPref),
            (
                SpecRequest {
                    metric: Some(MetricConfig::Regular { every: 0 }),
                    ..Default::default()
                },
                Setting::Metric,
            ),
        ];
        for (request, setting) in cases {
            let error = request.build().unwrap_err();
            assert_eq!(error.setting(), Some(setting), "{error}");
            let message = error.to_string();
            assert!(message.contains(&format!("invalid {setting}")), "{message}");
        }
    }

    #[test]
    fn resuming_accepts_equal_and_rejects_different_settings() {
        let stored = SpecRequest::default().build().unwrap();
        let path = Path::new("s.sqlite");
        let same =
            SpecRequest { env: Some("cartpole".into()), episodes: Some(150), ..Default::default() };
        same.check_against(&stored, path).unwrap();
        let other = SpecRequest { env: Some("panda".into()), ..Default::default() };
        let message = other.check_against(&stored, path).unwrap_err().to_string();
        assert!(message.contains("env cartpole, not panda"), "{message}");
    }

    /// Seeds differ across episodes and sessions and are reproducible.
    #[test]
    fn evaluation_seeds_are_streams() {
        assert_eq!(evaluation_seed(3, 7), evaluation_seed(3, 7));
        assert_ne!(evaluation_seed(3, 7), evaluation_seed(3, 8));
        assert_ne!(evaluation_seed(3, 7), evaluation_seed(4, 7));
    }
}
