//! # ibo-envs: environments and representation models of `ibo`
//!
//! The environment and representation rooms of the paper's Fig. 1 (Feith and Rueckert,
//! "Interactive Bayesian Optimization with Preference Expected Improvement"):
//!
//! ```text
//! theta --Representation--> Policy --(acts in)--> Environment --> return J(theta) + Trace
//! ```
//!
//! - [`Environment`] in dm_env's shape (reset with a seed, step with an action, specs, reward,
//!   termination), implemented by [`CartPole`] (Gymnasium CartPole-v1), [`Reacher`]
//!   (dm_control reacher-hard as MuJoCo steps it) and [`PandaReach`] (the paper's Franka
//!   Panda reach, simulated). [`conformance::check`] is the contract they all pass.
//! - [`Representation`]: theta to [`Policy`]; [`TimeBasis`], [`StateBasis`], [`Dmp`], [`ProMp`].
//! - [`Task`]: what the optimizer sees; [`task()`] gives the shipped "cartpole", "reacher" and
//!   "panda" tasks with bounds and a reference solution.
//!
//! ```
//! let task = ibo_envs::task("cartpole").unwrap();
//! let rollout = task.evaluate(task.x_ref(), task.reference_seed()).unwrap();
//! assert!((rollout.episode_return - task.reference_return()).abs() < 1e-9);
//! assert_eq!(rollout.trace.steps.len(), 500);
//! ```

#![deny(missing_docs)]

pub mod cartpole;
pub mod conformance;
pub mod env;
pub mod error;
pub mod panda;
pub mod reacher;
pub mod representation;
pub mod task;
mod throughput;

pub use cartpole::{CartPole, CartPoleConfig, Integrator};
pub use env::{
    ActionSpec, Environment, ObservationSpec, Policy, Recordable, StepType, TimeStep, Trace,
    TraceStep,
};
pub use error::EnvError;
pub use panda::{PandaConfig, PandaReach};
pub use reacher::{Reacher, ReacherConfig, ReacherStart};
pub use representation::{
    Dmp, DmpConfig, ProMp, ProMpConfig, Representation, RepresentationConfig, StateBasis,
    StateBasisConfig, TimeBasis, TimeBasisConfig, TrajectoryOutput,
};
pub use task::{
    task, EnvironmentConfig, EvaluationMode, ParameterBound, ReferenceSolution, Rollout, Task,
    TaskConfig, TaskName, TASK_NAMES,
};
pub use throughput::{throughput, throughput_checked};
