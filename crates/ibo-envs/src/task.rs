//! Tasks: what the optimizer sees. A task is an environment config, a representation, bounds
//! on theta, an evaluation mode and a reference solution.
//!
//! The shipped tasks live as JSON in `crates/ibo-envs/tasks/` (compiled in); their reference
//! solutions were found by `cargo run --release -p ibo-envs --example find_reference -- NAME`.

use serde::{Deserialize, Serialize};

use crate::cartpole::{CartPole, CartPoleConfig};
use crate::env::{self, Recordable, Trace};
use crate::error::EnvError;
use crate::panda::{PandaConfig, PandaReach};
use crate::reacher::{Reacher, ReacherConfig};
use crate::representation::{Representation, RepresentationConfig};
use ibo_core::objective::{EvalContext, Objective, ObjectiveError};
use ibo_core::{Parameter, Rng, Space};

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
    pub fn build(&self) -> Result<Box<dyn Recordable>, EnvError> {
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

/// A validated task. Build with [`task`] or [`Task::new`]. As an [`Objective`], it returns
/// J(theta) for the episode's seed.
pub struct Task {
    config: TaskConfig,
    representation: Box<dyn Representation>,
    space: Space,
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
pub const TASK_NAMES: [&str; 6] =
    ["cartpole", "reacher", "panda", "cartpole-halton", "reacher-near", "panda-cartesian"];

/// A shipped task.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TaskName {
    /// Gymnasium CartPole-v1 with a Gaussian state basis.
    Cartpole,
    /// DeepMind Control's reacher-hard with the paper's reward and a Gaussian time basis.
    Reacher,
    /// The planar Panda reach with an exclusion zone, velocity weights over time.
    Panda,
    /// CartPole with 15 Gaussian RBFs at Halton points of the normalized state (width 2): a
    /// generic basis that knows nothing of the stabilizing direction.
    CartpoleHalton,
    /// Reacher hard with a target the open-loop arm reaches in one swing.
    ReacherNear,
    /// The Panda reach with a Cartesian path (ProMP via positions) and a timeout scored apart
    /// from a crash.
    PandaCartesian,
}

impl TaskName {
    /// Every shipped task, in [`TASK_NAMES`]' order.
    pub const ALL: [TaskName; 6] = [
        TaskName::Cartpole,
        TaskName::Reacher,
        TaskName::Panda,
        TaskName::CartpoleHalton,
        TaskName::ReacherNear,
        TaskName::PandaCartesian,
    ];

    /// Lower-case name, as in [`TASK_NAMES`].
    pub fn name(self) -> &'static str {
        match self {
            Self::Cartpole => "cartpole",
            Self::Reacher => "reacher",
            Self::Panda => "panda",
            Self::CartpoleHalton => "cartpole-halton",
            Self::ReacherNear => "reacher-near",
            Self::PandaCartesian => "panda-cartesian",
        }
    }

    /// The shipped task with its defaults.
    pub fn task(self) -> Task {
        let json = match self {
            Self::Cartpole => include_str!("../tasks/cartpole.json"),
            Self::Reacher => include_str!("../tasks/reacher.json"),
            Self::Panda => include_str!("../tasks/panda.json"),
            Self::CartpoleHalton => include_str!("../tasks/cartpole-halton.json"),
            Self::ReacherNear => include_str!("../tasks/reacher-near.json"),
            Self::PandaCartesian => include_str!("../tasks/panda-cartesian.json"),
        };
        let config: TaskConfig = serde_json::from_str(json).expect("a shipped task parses");
        Task::new(config).expect("a shipped task is valid (tested)")
    }
}

impl std::fmt::Display for TaskName {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for TaskName {
    type Err = EnvError;
    fn from_str(name: &str) -> Result<Self, EnvError> {
        Self::ALL.into_iter().find(|t| t.name() == name).ok_or_else(|| EnvError::UnknownTask {
            name: name.to_string(),
            known: TASK_NAMES.join(", "),
        })
    }
}

/// The shipped task `name` ("cartpole", "reacher", "panda") with its defaults.
pub fn task(name: &str) -> Result<Task, EnvError> {
    Ok(name.parse::<TaskName>()?.task())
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
        let parameters = config
            .bounds
            .iter()
            .map(|b| Parameter::new(b.name.clone(), b.lower, b.upper))
            .collect();
        let space = Space::new(parameters).map_err(|e| {
            EnvError::InvalidConfig(format!(
                "task `{}`: the bounds do not form a search space: {e}",
                config.name
            ))
        })?;
        Ok(Self { config, representation, space })
    }

    /// The search space: one parameter per bound, named as in the config.
    pub fn space(&self) -> &Space {
        &self.space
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
    pub fn environment(&self) -> Result<Box<dyn Recordable>, EnvError> {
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

/// J(theta) for the episode's seed ([`Task::episode_return`]); an error concerns the point.
impl Objective for Task {
    fn evaluate(&mut self, x: &[f64], context: &EvalContext) -> Result<f64, ObjectiveError> {
        self.episode_return(x, context.seed).map_err(ObjectiveError::point)
    }

    fn describe(&self) -> String {
        format!("task `{}`", self.name())
    }
}
