//! Representation models: a parameter vector theta becomes a [`Policy`].
//!
//! - [`TimeBasis`]: open-loop action `u_d(t) = sum_i w_di phi_i(t / T)` over normalized Gaussian
//!   bases in time (the paper's "Gaussian basis"; Reacher, Panda).
//! - [`StateBasis`]: a Gaussian RBF network over the normalized observation (the paper's
//!   15-parameter CartPole policy: push right when the weighted sum is positive).
//! - [`Dmp`]: a discrete dynamic movement primitive (Ijspeert et al. 2013).
//! - [`ProMp`]: the mean trajectory of a probabilistic movement primitive (Paraschos et al.
//!   2013): weights over a normalized phase basis.
//!
//! Parameter layout for the per-dimension models: `theta[d * n + i]` is basis `i` of action
//! dimension `d` (n bases per dimension).

mod basis;
mod dmp;
mod promp;
mod state_basis;
mod time_basis;

use serde::{Deserialize, Serialize};

pub use basis::PhaseBasis;
pub use dmp::{Dmp, DmpConfig};
pub use promp::{ProMp, ProMpConfig};
pub use state_basis::{StateBasis, StateBasisConfig, StateBasisOutput};
pub use time_basis::{TimeBasis, TimeBasisConfig};

use crate::env::{Environment, Policy};
use crate::error::EnvError;

/// Maps a parameter vector to a policy. The number of parameters follows from the config.
pub trait Representation: Send + Sync {
    /// Length of theta.
    fn parameter_count(&self) -> usize;
    /// One name per parameter, e.g. `"wrist_motor w3"`.
    fn parameter_names(&self) -> Vec<String>;
    /// The policy for `theta` (checked: length and finiteness).
    fn policy(&self, theta: &[f64]) -> Result<Box<dyn Policy>, EnvError>;
}

/// How a trajectory-generating representation (DMP, ProMP) drives the environment.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TrajectoryOutput {
    /// The action is the trajectory's value y(t) (e.g. Reacher motor commands).
    Position,
    /// The action is the trajectory's velocity dy/dt (e.g. Panda Cartesian velocity commands
    /// along a position trajectory), in output units per second.
    Velocity,
}

/// Serializable choice of representation, built against an environment's specs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum RepresentationConfig {
    /// See [`TimeBasisConfig`].
    TimeBasis(TimeBasisConfig),
    /// See [`StateBasisConfig`].
    StateBasis(StateBasisConfig),
    /// See [`DmpConfig`].
    Dmp(DmpConfig),
    /// See [`ProMpConfig`].
    ProMp(ProMpConfig),
}

impl RepresentationConfig {
    /// Validates the config against `env`'s specs and builds the representation.
    pub fn build(&self, env: &dyn Environment) -> Result<Box<dyn Representation>, EnvError> {
        let spec = env.action_spec();
        Ok(match self {
            Self::TimeBasis(c) => Box::new(TimeBasis::new(c.clone(), &spec.names)?),
            Self::StateBasis(c) => Box::new(StateBasis::new(
                c.clone(),
                env.observation_spec().dimension(),
                spec.dimension(),
            )?),
            Self::Dmp(c) => {
                Box::new(Dmp::new(c.clone(), &spec.names, env.control_period(), env.max_steps())?)
            }
            Self::ProMp(c) => Box::new(ProMp::new(c.clone(), &spec.names)?),
        })
    }
}

/// Checks theta's length and that every entry is finite.
pub(crate) fn check_theta(owner: &str, names: &[String], theta: &[f64]) -> Result<(), EnvError> {
    if theta.len() != names.len() {
        return Err(EnvError::ParameterCount {
            task: owner.to_string(),
            expected: names.len(),
            got: theta.len(),
        });
    }
    if let Some(index) = theta.iter().position(|v| !v.is_finite()) {
        return Err(EnvError::NonFiniteParameter {
            index,
            name: names[index].clone(),
            value: theta[index],
        });
    }
    Ok(())
}

/// Names `"<action name> w<i>"` for `n` bases per action dimension.
pub(crate) fn per_dimension_names(action_names: &[String], n: usize) -> Vec<String> {
    action_names
        .iter()
        .flat_map(|a| {
            let short = a.split(' ').next().unwrap_or(a).to_string();
            (0..n).map(move |i| format!("{short} w{i}"))
        })
        .collect()
}
