//! The one error type of `ibo-envs`.

use thiserror::Error;

/// Everything that can go wrong when building or running an environment, a representation or a
/// task. Each message says what to do about it.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum EnvError {
    /// `task(name)` or a config named a task that does not exist.
    #[error("unknown task `{name}`: use one of {known}")]
    UnknownTask {
        /// The name that was asked for.
        name: String,
        /// The task names that exist, comma separated.
        known: String,
    },
    /// A parameter vector of the wrong length.
    #[error("theta has {got} values but task `{task}` has {expected} parameters: pass one value per entry of parameter_bounds()")]
    ParameterCount {
        /// The task (or representation) that was evaluated.
        task: String,
        /// The number of parameters it expects.
        expected: usize,
        /// The number that was passed.
        got: usize,
    },
    /// A parameter that is NaN or infinite.
    #[error("theta[{index}] ({name}) is {value}: every parameter must be a finite number")]
    NonFiniteParameter {
        /// Position in theta.
        index: usize,
        /// The parameter's name.
        name: String,
        /// The offending value.
        value: f64,
    },
    /// An action of the wrong dimension.
    #[error("action has {got} components but `{environment}` takes {expected}: see action_spec()")]
    ActionDimension {
        /// The environment.
        environment: String,
        /// The dimension of its action spec.
        expected: usize,
        /// The dimension that was passed.
        got: usize,
    },
    /// An action component that is NaN (infinities are clipped like any out-of-range value).
    #[error("action[{index}] is NaN at step {step}: actions must be numbers (values outside the spec are clipped)")]
    NanAction {
        /// Component index.
        index: usize,
        /// The step of the episode (0-based).
        step: usize,
    },
    /// `step` was called before `reset` or after the episode ended.
    #[error("`{environment}` has no running episode (it ended, or reset was never called): call reset(seed) first")]
    EpisodeOver {
        /// The environment.
        environment: String,
    },
    /// A replay start state that does not fit the environment.
    #[error("invalid start state for `{environment}`: {reason}")]
    InvalidStartState {
        /// The environment.
        environment: String,
        /// What is wrong and what the JSON should look like.
        reason: String,
    },
    /// An environment, representation or task configuration that does not validate.
    #[error("invalid configuration: {0}")]
    InvalidConfig(String),
}
