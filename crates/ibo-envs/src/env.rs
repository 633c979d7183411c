//! The environment interface (dm_env's shape) and the rollout trace a GUI animates.
//!
//! An [`Environment`] is reset with a seed, stepped with an action, and describes itself by an
//! [`ObservationSpec`] and an [`ActionSpec`]. Stepping returns a small [`TimeStep`] (step type,
//! reward, discount); the observation is read with [`Environment::observation`], a borrowed
//! slice, so that stepping never allocates.

use serde::{Deserialize, Serialize};

use crate::error::EnvError;

/// Where a step sits in its episode (dm_env `StepType`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StepType {
    /// Returned by `reset`: no action taken yet, reward 0.
    First,
    /// An ordinary step inside the episode.
    Mid,
    /// The episode's last step: terminated (discount 0) or truncated at the time limit
    /// (discount 1). Further `step` calls fail with [`EnvError::EpisodeOver`] until `reset`.
    Last,
}

/// What `reset` and `step` return (dm_env `TimeStep` without the observation, which is read
/// through [`Environment::observation`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TimeStep {
    /// First, Mid or Last.
    pub step_type: StepType,
    /// Reward earned by the step (0 for `First`), in the task's reward units.
    pub reward: f64,
    /// 1 while the episode goes on or was truncated by the time limit, 0 on termination.
    pub discount: f64,
}

impl TimeStep {
    /// The time step returned by `reset`.
    pub fn first() -> Self {
        Self { step_type: StepType::First, reward: 0.0, discount: 1.0 }
    }

    /// The time step after an action that earned `reward`: `Last` when the episode
    /// `terminated` (discount 0) or hit its step limit (`truncated`, discount 1), else `Mid`.
    pub fn after_action(reward: f64, terminated: bool, truncated: bool) -> Self {
        Self {
            step_type: if terminated || truncated { StepType::Last } else { StepType::Mid },
            reward,
            discount: if terminated { 0.0 } else { 1.0 },
        }
    }

    /// True for the last step of an episode.
    pub fn is_last(&self) -> bool {
        self.step_type == StepType::Last
    }
}

/// Shape and meaning of the observation: a flat vector of `names.len()` values.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ObservationSpec {
    /// One name per component, with its unit, e.g. `"pole_angle [rad]"`.
    pub names: Vec<String>,
}

impl ObservationSpec {
    /// Number of components.
    pub fn dimension(&self) -> usize {
        self.names.len()
    }
}

/// Shape, bounds and meaning of the action: a flat vector of `names.len()` values in
/// `[minimum, maximum]` per component. Values outside are clipped by the environment (each
/// environment documents how), NaN is an error.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ActionSpec {
    /// One name per component, with its unit.
    pub names: Vec<String>,
    /// Lower bound per component.
    pub minimum: Vec<f64>,
    /// Upper bound per component.
    pub maximum: Vec<f64>,
    /// `Some(n)` when the environment is discrete: it uses the clipped value rounded to one of
    /// `0, 1, .., n-1` (CartPole: 0 = push left, 1 = push right).
    pub discrete: Option<usize>,
}

impl ActionSpec {
    /// Number of components.
    pub fn dimension(&self) -> usize {
        self.names.len()
    }
}

/// A simulated (or, later, real) system in dm_env's shape: specs, reset and step.
///
/// The contract every implementation keeps (checked by [`crate::conformance::check`]):
/// the same seed gives the same episode; observations have `observation_spec().dimension()`
/// components; the applied action lies within `action_spec()`; rewards sum to the return;
/// after a `Last` step, `step` fails until `reset`. What a GUI needs to draw and replay an
/// episode is the second trait, [`Recordable`].
pub trait Environment: Send {
    /// Short name, e.g. `"cartpole"`.
    fn name(&self) -> &str;
    /// Observation layout.
    fn observation_spec(&self) -> ObservationSpec;
    /// Action layout and bounds.
    fn action_spec(&self) -> ActionSpec;
    /// Control period: simulated seconds per `step`.
    fn control_period(&self) -> f64;
    /// Time limit in steps (the episode is truncated after this many).
    fn max_steps(&self) -> usize;
    /// Starts an episode from a start state drawn with `ibo_core::Rng::seed_from_u64(seed)`.
    fn reset(&mut self, seed: u64) -> TimeStep;
    /// Applies `action` (clipped to the spec) for one control period.
    fn step(&mut self, action: &[f64]) -> Result<TimeStep, EnvError>;
    /// The current observation, `observation_spec().dimension()` values.
    fn observation(&self) -> &[f64];
}

/// An environment whose episodes can be recorded as a [`Trace`] (state, applied action,
/// effector, scenery) and replayed from an explicit start state. The defaults suit a system
/// whose state is its observation and that has no effector or scenery to draw.
pub trait Recordable: Environment {
    /// Steps taken in the current episode.
    fn steps_taken(&self) -> usize;
    /// The action applied by the last step, after clipping (zeros before the first step).
    fn applied_action(&self) -> &[f64];
    /// Names (with units) of the components of [`Recordable::state`]; by default the
    /// observation's names.
    fn state_names(&self) -> Vec<String> {
        self.observation_spec().names
    }
    /// The full simulator state, `state_names().len()` values; by default the observation.
    fn state(&self) -> &[f64] {
        self.observation()
    }
    /// Starts an episode from an explicit start state (the JSON format is documented by each
    /// environment and is what [`Recordable::start_state`] returns). By default an error: the
    /// environment cannot be replayed.
    fn reset_to(&mut self, _start_state: &serde_json::Value) -> Result<TimeStep, EnvError> {
        Err(EnvError::InvalidConfig(format!(
            "`{}` cannot start from an explicit state; replay needs an environment that \
             implements Recordable::reset_to",
            self.name()
        )))
    }
    /// The current episode's start state, in `reset_to`'s JSON format (by default null).
    fn start_state(&self) -> serde_json::Value {
        serde_json::Value::Null
    }
    /// Fingertip or end-effector position in the plane, metres, where the system has one (by
    /// default none).
    fn effector_position(&self) -> Option<[f64; 2]> {
        None
    }
    /// Static geometry a GUI needs to draw the episode (targets, zones, link lengths), in
    /// metres; the keys are documented per environment (by default an empty object).
    fn scene(&self) -> serde_json::Value {
        serde_json::json!({})
    }
}

/// One step of a [`Trace`]: the state after the step and what produced it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TraceStep {
    /// The simulator state after the step (see `Trace::state_names`).
    pub state: Vec<f64>,
    /// The action as applied (clipped), see `Trace::action_names`.
    pub action: Vec<f64>,
    /// Reward of the step.
    pub reward: f64,
    /// Fingertip / end-effector position after the step, metres, where there is one.
    pub effector: Option<[f64; 2]>,
    /// Mid or Last.
    pub step_type: StepType,
}

/// A whole episode, ready to be serialized to JSON and animated.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Trace {
    /// Environment name.
    pub environment: String,
    /// Seconds per step.
    pub control_period: f64,
    /// Names of the state components.
    pub state_names: Vec<String>,
    /// Names of the action components.
    pub action_names: Vec<String>,
    /// Start state in the environment's `reset_to` format (replay it with `Task::replay`).
    pub start_state: serde_json::Value,
    /// Static geometry for drawing, see [`Environment::scene`].
    pub scene: serde_json::Value,
    /// The state before the first step.
    pub initial_state: Vec<f64>,
    /// Effector position before the first step.
    pub initial_effector: Option<[f64; 2]>,
    /// One entry per step taken.
    pub steps: Vec<TraceStep>,
    /// Sum of the rewards.
    pub episode_return: f64,
    /// True when the episode terminated (goal, failure) rather than ran to its time limit or
    /// out of actions.
    pub terminated: bool,
}

impl Trace {
    fn begin(env: &dyn Recordable) -> Self {
        let spec = env.action_spec();
        Self {
            environment: env.name().to_string(),
            control_period: env.control_period(),
            state_names: env.state_names(),
            action_names: spec.names,
            start_state: env.start_state(),
            scene: env.scene(),
            initial_state: env.state().to_vec(),
            initial_effector: env.effector_position(),
            steps: Vec::new(),
            episode_return: 0.0,
            terminated: false,
        }
    }

    fn record(&mut self, env: &dyn Recordable, time_step: TimeStep) {
        self.episode_return += time_step.reward;
        if time_step.is_last() && time_step.discount < 0.5 {
            self.terminated = true;
        }
        self.steps.push(TraceStep {
            state: env.state().to_vec(),
            action: env.applied_action().to_vec(),
            reward: time_step.reward,
            effector: env.effector_position(),
            step_type: time_step.step_type,
        });
    }
}

/// Something that acts: maps (step index, time, observation) to an action.
pub trait Policy: Send {
    /// Writes the action for step `step` (0-based; `time = step * control_period` seconds) into
    /// `action` (length = the action spec's dimension), given the current observation.
    fn act(&mut self, step: usize, time: f64, observation: &[f64], action: &mut [f64]);
}

/// Runs one episode of `policy` from `env.reset(seed)` and returns its return (sum of rewards).
/// Allocates only the action buffer, once.
pub fn episode_return<E: Environment + ?Sized>(
    env: &mut E,
    policy: &mut dyn Policy,
    seed: u64,
) -> Result<f64, EnvError> {
    env.reset(seed);
    run(env, policy, |_, _| {})
}

/// Runs one episode of `policy` from `env.reset(seed)` and records its [`Trace`].
pub fn rollout(
    env: &mut dyn Recordable,
    policy: &mut dyn Policy,
    seed: u64,
) -> Result<Trace, EnvError> {
    env.reset(seed);
    let mut trace = Trace::begin(env);
    run(env, policy, |env, time_step| trace.record(env, time_step))?;
    Ok(trace)
}

fn run<E: Environment + ?Sized>(
    env: &mut E,
    policy: &mut dyn Policy,
    mut on_step: impl FnMut(&E, TimeStep),
) -> Result<f64, EnvError> {
    let dt = env.control_period();
    let mut action = vec![0.0; env.action_spec().dimension()];
    let mut total = 0.0;
    for step in 0..env.max_steps() {
        policy.act(step, step as f64 * dt, env.observation(), &mut action);
        let time_step = env.step(&action)?;
        total += time_step.reward;
        on_step(env, time_step);
        if time_step.is_last() {
            break;
        }
    }
    Ok(total)
}

/// Replays a fixed action sequence from an explicit start state and records the [`Trace`].
/// Stops early when the episode ends before the actions do.
pub fn replay(
    env: &mut dyn Recordable,
    start_state: &serde_json::Value,
    actions: &[Vec<f64>],
) -> Result<Trace, EnvError> {
    env.reset_to(start_state)?;
    let mut trace = Trace::begin(env);
    for action in actions {
        let time_step = env.step(action)?;
        trace.record(env, time_step);
        if time_step.is_last() {
            break;
        }
    }
    Ok(trace)
}

/// Checks an action against the spec dimension and for NaN (shared by the environments).
pub(crate) fn check_action(
    environment: &str,
    expected: usize,
    action: &[f64],
    step: usize,
) -> Result<(), EnvError> {
    if action.len() != expected {
        return Err(EnvError::ActionDimension {
            environment: environment.to_string(),
            expected,
            got: action.len(),
        });
    }
    if let Some(index) = action.iter().position(|a| a.is_nan()) {
        return Err(EnvError::NanAction { index, step });
    }
    Ok(())
}

/// Reads a fixed-length array of finite numbers from `value[key]` (start-state parsing).
pub(crate) fn json_array<const N: usize>(
    environment: &str,
    value: &serde_json::Value,
    key: &str,
    example: &str,
) -> Result<[f64; N], EnvError> {
    let invalid = |reason: String| EnvError::InvalidStartState {
        environment: environment.to_string(),
        reason: format!("{reason}; expected e.g. {example}"),
    };
    let entry = value.get(key).ok_or_else(|| invalid(format!("missing key `{key}`")))?;
    let list = entry.as_array().ok_or_else(|| invalid(format!("`{key}` is not an array")))?;
    if list.len() != N {
        return Err(invalid(format!("`{key}` has {} values, needs {N}", list.len())));
    }
    let mut out = [0.0; N];
    for (slot, item) in out.iter_mut().zip(list) {
        *slot = item
            .as_f64()
            .filter(|v| v.is_finite())
            .ok_or_else(|| invalid(format!("`{key}` holds a non-number")))?;
    }
    Ok(out)
}
