//! Tasks: what the optimizer sees. A task is an environment config, a representation, bounds
//! on theta, an evaluation mode and a reference solution.
//!
//! The shipped tasks live as JSON in `crates/ibo-envs/tasks/` (compiled in); their reference
//! solutions were found by `cargo run --release -p ibo-envs --example find_reference -- NAME`.

use serde::{Deserialize, Serialize};

use crate::cartpole::{CartPole, CartPoleConfig};
use crate::env::{self, Environment, Trace};
use crate::error::EnvError;
use crate::panda::{PandaConfig, PandaReach};
use crate::reacher::{Reacher, ReacherConfig};
use crate::representation::{Representation, RepresentationConfig};
use ibo_core::Rng;

/// Serializable choice of environment.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum EnvironmentConfig {
    /// Gymnasium CartPole-v1.
    Cartpole(CartPoleConfig),
    /// dm_control reacher with the paper's reward.
    Reacher(ReacherConfig),
    /// Simulated planar Panda reach.
    Panda(PandaConfig),
}

impl EnvironmentConfig {
    /// A fresh environment (validated).
    pub fn build(&self) -> Result<Box<dyn Environment>, EnvError> {
        Ok(match self {
            Self::Cartpole(c) => Box::new(CartPole::new(c.clone())?),
            Self::Reacher(c) => Box::new(Reacher::new(c.clone())?),
            Self::Panda(c) => Box::new(PandaReach::new(c.clone())?),
        })
    }
}

/// How one evaluation of theta turns episodes into J(theta).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum EvaluationMode {
    /// One episode from `reset(seed)`: J is noisy wherever the start state is random, as on a
    /// real robot.
    SingleEpisode,
    /// The mean return over `episodes` episodes; episode i starts from
    /// `reset(Rng::stream(seed, i).next_u64())`.
    MeanOfEpisodes {
        /// K >= 1.
        episodes: usize,
    },
}

/// Bounds of one parameter.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ParameterBound {
    /// Name (shown in the GUI).
    pub name: String,
    /// Lower bound.
    pub lower: f64,
    /// Upper bound (> lower).
    pub upper: f64,
}

/// A reference solution for a simulated decision maker, and the score the config claims for it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReferenceSolution {
    /// x_ref, one value per parameter, within the bounds.
    pub parameters: Vec<f64>,
    /// J(x_ref) under the task's evaluation mode with `seed`.
    pub score: f64,
    /// The evaluation seed the score was measured with.
    pub seed: u64,
    /// How x_ref was found (the command to rerun).
    pub found_by: String,
}

/// The whole task, as stored in `tasks/NAME.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TaskConfig {
    /// Task name.
    pub name: String,
    /// One paragraph for humans.
    pub description: String,
    /// The environment.
    pub environment: EnvironmentConfig,
    /// The representation model.
    pub representation: RepresentationConfig,
    /// One entry per parameter, in theta's order.
    pub bounds: Vec<ParameterBound>,
    /// Single episode or mean over K.
    pub evaluation: EvaluationMode,
    /// x_ref and its claimed score.
    pub reference: ReferenceSolution,
}

/// The result of evaluating theta: J(theta) and the trace of the (first) episode.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Rollout {
    /// J(theta): the episode's return, or the mean over the K episodes.
    pub episode_return: f64,
    /// The return of each episode that went into J.
    pub episode_returns: Vec<f64>,
    /// The first episode, step by step.
    pub trace: Trace,
}

/// A validated task. Build with [`task`] or [`Task::new`].
pub struct Task {
    config: TaskConfig,
    representation: Box<dyn Representation>,
}

impl std::fmt::Debug for Task {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Task").field("config", &self.config).finish_non_exhaustive()
    }
}

impl Clone for Task {
    fn clone(&self) -> Self {
        Self::new(self.config.clone()).expect("a task's config was validated when it was built")
    }
}

/// Names of the shipped tasks.
pub const TASK_NAMES: [&str; 3] = ["cartpole", "reacher", "panda"];

/// The shipped task `name` ("cartpole", "reacher", "panda") with its defaults.
pub fn task(name: &str) -> Result<Task, EnvError> {
    let json = match name {
        "cartpole" => include_str!("../tasks/cartpole.json"),
        "reacher" => include_str!("../tasks/reacher.json"),
        "panda" => include_str!("../tasks/panda.json"),
        _ => {
            return Err(EnvError::UnknownTask {
                name: name.to_string(),
                known: TASK_NAMES.join(", "),
            })
        }
    };
    let config: TaskConfig = serde_json::from_str(json)
        .map_err(|e| EnvError::InvalidConfig(format!("tasks/{name}.json: {e}")))?;
    Task::new(config)
}

impl Task {
    /// Validates `config` (environment, representation, bounds matching the parameter count
    /// with lower < upper, x_ref inside them) and builds the task.
    pub fn new(config: TaskConfig) -> Result<Self, EnvError> {
        let env = config.environment.build()?;
        let representation = config.representation.build(env.as_ref())?;
        let bad = |m: String| Err(EnvError::InvalidConfig(format!("task `{}`: {m}", config.name)));
        let n = representation.parameter_count();
        if config.bounds.len() != n {
            return bad(format!(
                "{} bounds for {n} parameters: give one bound per parameter ({})",
                config.bounds.len(),
                representation.parameter_names().join(", ")
            ));
        }
        if let Some(b) = config
            .bounds
            .iter()
            .find(|b| !(b.lower.is_finite() && b.upper.is_finite() && b.lower < b.upper))
        {
            return bad(format!("bound `{}` needs finite lower < upper", b.name));
        }
        if let EvaluationMode::MeanOfEpisodes { episodes: 0 } = config.evaluation {
            return bad("mean_of_episodes needs episodes >= 1".into());
        }
        let x_ref = &config.reference.parameters;
        if x_ref.len() != n
            || x_ref.iter().zip(&config.bounds).any(|(x, b)| !(b.lower..=b.upper).contains(x))
        {
            return bad(format!("reference.parameters must hold {n} values inside the bounds"));
        }
        Ok(Self { config, representation })
    }

    /// Task name.
    pub fn name(&self) -> &str {
        &self.config.name
    }

    /// The configuration it was built from.
    pub fn config(&self) -> &TaskConfig {
        &self.config
    }

    /// Number of parameters (the length of theta).
    pub fn dimension(&self) -> usize {
        self.config.bounds.len()
    }

    /// `(name, lower, upper)` per parameter, in theta's order.
    pub fn parameter_bounds(&self) -> Vec<(String, f64, f64)> {
        self.config.bounds.iter().map(|b| (b.name.clone(), b.lower, b.upper)).collect()
    }

    /// The representation model.
    pub fn representation(&self) -> &dyn Representation {
        self.representation.as_ref()
    }

    /// A fresh environment of this task.
    pub fn environment(&self) -> Result<Box<dyn Environment>, EnvError> {
        self.config.environment.build()
    }

    /// x_ref: the reference solution for a simulated decision maker.
    pub fn x_ref(&self) -> &[f64] {
        &self.config.reference.parameters
    }

    /// What the config claims `evaluate(x_ref, reference seed)` returns.
    pub fn reference_return(&self) -> f64 {
        self.config.reference.score
    }

    /// The seed the reference score was measured with.
    pub fn reference_seed(&self) -> u64 {
        self.config.reference.seed
    }

    fn episode_seeds(&self, seed: u64) -> Vec<u64> {
        match self.config.evaluation {
            EvaluationMode::SingleEpisode => vec![seed],
            EvaluationMode::MeanOfEpisodes { episodes } => {
                (0..episodes as u64).map(|i| Rng::stream(seed, i).next_u64()).collect()
            }
        }
    }

    /// J(theta) with the trace of the first episode. Errors on a wrong theta length or a
    /// non-finite entry. theta outside the bounds is evaluated as given (bounds are the
    /// optimizer's search box, not a physical limit).
    pub fn evaluate(&self, theta: &[f64], seed: u64) -> Result<Rollout, EnvError> {
        self.check(theta)?;
        let mut env = self.environment()?;
        let seeds = self.episode_seeds(seed);
        let mut policy = self.representation.policy(theta)?;
        let trace = env::rollout(env.as_mut(), policy.as_mut(), seeds[0])?;
        let mut returns = vec![trace.episode_return];
        for &s in &seeds[1..] {
            let mut policy = self.representation.policy(theta)?;
            returns.push(env::episode_return(env.as_mut(), policy.as_mut(), s)?);
        }
        let episode_return = returns.iter().sum::<f64>() / returns.len() as f64;
        Ok(Rollout { episode_return, episode_returns: returns, trace })
    }

    /// J(theta) only, without recording a trace (for long searches).
    pub fn episode_return(&self, theta: &[f64], seed: u64) -> Result<f64, EnvError> {
        self.check(theta)?;
        let mut env = self.environment()?;
        let seeds = self.episode_seeds(seed);
        let mut total = 0.0;
        for &s in &seeds {
            let mut policy = self.representation.policy(theta)?;
            total += env::episode_return(env.as_mut(), policy.as_mut(), s)?;
        }
        Ok(total / seeds.len() as f64)
    }

    /// Replays `actions` from an explicit start state (JSON as documented by the environment:
    /// `{"state": [x, x_dot, theta, theta_dot]}` for CartPole, `{"qpos", "qvel", "target"}`
    /// for Reacher, `{"position", "velocity"}` for Panda) and returns the trace.
    pub fn replay(
        &self,
        start_state: &serde_json::Value,
        actions: &[Vec<f64>],
    ) -> Result<Trace, EnvError> {
        let mut env = self.environment()?;
        env::replay(env.as_mut(), start_state, actions)
    }

    fn check(&self, theta: &[f64]) -> Result<(), EnvError> {
        if theta.len() != self.dimension() {
            return Err(EnvError::ParameterCount {
                task: self.config.name.clone(),
                expected: self.dimension(),
                got: theta.len(),
            });
        }
        if let Some(index) = theta.iter().position(|v| !v.is_finite()) {
            return Err(EnvError::NonFiniteParameter {
                index,
                name: self.config.bounds[index].name.clone(),
                value: theta[index],
            });
        }
        Ok(())
    }
}
