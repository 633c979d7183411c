//! Open-loop Gaussian basis over time.

use serde::{Deserialize, Serialize};

use super::{check_theta, per_dimension_names, PhaseBasis, Representation};
use crate::env::Policy;
use crate::error::EnvError;

/// Configuration of [`TimeBasis`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TimeBasisConfig {
    /// Bases per action dimension (parameters = this times the action dimension).
    pub bases_per_dimension: usize,
    /// Gaussian sigma relative to the centre spacing (see [`PhaseBasis`]); 0.5 by default.
    pub width: f64,
    /// T: the movement's duration, s. Phase s = t / T; after T the action is 0.
    pub duration: f64,
}

/// `u_d(t) = sum_i theta[d n + i] phi_i(t / T)` for `t < T`, 0 afterwards, with the normalized
/// Gaussian bases of [`PhaseBasis`]; the weights are in action units (the bases sum to 1, so a
/// weight is roughly the action near its centre's time `c_i T`).
#[derive(Debug, Clone)]
pub struct TimeBasis {
    config: TimeBasisConfig,
    basis: PhaseBasis,
    names: Vec<String>,
    dimension: usize,
}

impl TimeBasis {
    /// Validates the config for an environment whose action components are `action_names`.
    pub fn new(config: TimeBasisConfig, action_names: &[String]) -> Result<Self, EnvError> {
        if !(config.duration.is_finite() && config.duration > 0.0) {
            return Err(EnvError::InvalidConfig("time_basis duration must be > 0 s".into()));
        }
        let basis = PhaseBasis::new(config.bases_per_dimension, config.width)?;
        let names = per_dimension_names(action_names, config.bases_per_dimension);
        Ok(Self { config, basis, names, dimension: action_names.len() })
    }

    /// The phase basis.
    pub fn basis(&self) -> &PhaseBasis {
        &self.basis
    }
}

impl Representation for TimeBasis {
    fn parameter_count(&self) -> usize {
        self.names.len()
    }

    fn parameter_names(&self) -> Vec<String> {
        self.names.clone()
    }

    fn policy(&self, theta: &[f64]) -> Result<Box<dyn Policy>, EnvError> {
        check_theta("time_basis", &self.names, theta)?;
        Ok(Box::new(TimeBasisPolicy {
            basis: self.basis.clone(),
            weights: theta.to_vec(),
            duration: self.config.duration,
            dimension: self.dimension,
            phi: vec![0.0; self.basis.len()],
        }))
    }
}

struct TimeBasisPolicy {
    basis: PhaseBasis,
    weights: Vec<f64>,
    duration: f64,
    dimension: usize,
    phi: Vec<f64>,
}

impl Policy for TimeBasisPolicy {
    fn act(&mut self, _step: usize, time: f64, _observation: &[f64], action: &mut [f64]) {
        if time >= self.duration {
            action.fill(0.0);
            return;
        }
        self.basis.values(time / self.duration, &mut self.phi);
        let n = self.phi.len();
        for (d, a) in action.iter_mut().enumerate().take(self.dimension) {
            *a = self.weights[d * n..(d + 1) * n].iter().zip(&self.phi).map(|(w, p)| w * p).sum();
        }
    }
}
