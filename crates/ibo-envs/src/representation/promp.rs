//! Probabilistic movement primitive, mean trajectory (Paraschos, Daniel, Peters and Neumann
//! 2013, "Probabilistic Movement Primitives").
//!
//! A ProMP models `y(s) = Phi(s)^T w` with normalized Gaussian bases over the phase
//! `s = t / T` and a Gaussian over w. The optimizer searches the weights, so the policy is the
//! trajectory of one weight vector: `y_d(s) = sum_i theta[d n + i] phi_i(s)` (the distribution's
//! mean when theta is its mean). With `Velocity` output the action is
//! `dy/dt = (1 / T) sum_i theta[d n + i] dphi_i/ds`, zero after T, and the weights are via
//! positions relative to `y(0)`: the movement's displacement is `y(1) - y(0)`. With `Position`
//! output the action is `y(min(s, 1))`: the trajectory holds its final value after T.

use serde::{Deserialize, Serialize};

use super::{check_theta, per_dimension_names, PhaseBasis, Representation, TrajectoryOutput};
use crate::env::Policy;
use crate::error::EnvError;

/// Configuration of [`ProMp`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProMpConfig {
    /// Bases per output dimension (parameters = this times the dimension).
    pub bases_per_dimension: usize,
    /// Gaussian sigma relative to the centre spacing (see [`PhaseBasis`]).
    pub width: f64,
    /// T: the movement's duration, s.
    pub duration: f64,
    /// What the action is: y or dy/dt.
    pub output: TrajectoryOutput,
}

/// A ProMP representation; theta are the basis weights, `theta[d n + i]`, in output units.
#[derive(Debug, Clone)]
pub struct ProMp {
    config: ProMpConfig,
    basis: PhaseBasis,
    names: Vec<String>,
    dimension: usize,
}

impl ProMp {
    /// Validates the config for an environment whose action components are `action_names`.
    pub fn new(config: ProMpConfig, action_names: &[String]) -> Result<Self, EnvError> {
        if !(config.duration.is_finite() && config.duration > 0.0) {
            return Err(EnvError::InvalidConfig("promp duration must be > 0 s".into()));
        }
        let basis = PhaseBasis::new(config.bases_per_dimension, config.width)?;
        let names = per_dimension_names(action_names, config.bases_per_dimension);
        Ok(Self { config, basis, names, dimension: action_names.len() })
    }
}

impl Representation for ProMp {
    fn parameter_count(&self) -> usize {
        self.names.len()
    }

    fn parameter_names(&self) -> Vec<String> {
        self.names.clone()
    }

    fn policy(&self, theta: &[f64]) -> Result<Box<dyn Policy>, EnvError> {
        check_theta("promp", &self.names, theta)?;
        let n = self.basis.len();
        Ok(Box::new(ProMpPolicy {
            basis: self.basis.clone(),
            weights: theta.to_vec(),
            config: self.config.clone(),
            dimension: self.dimension,
            phi: vec![0.0; n],
            scratch: vec![0.0; n],
        }))
    }
}

struct ProMpPolicy {
    basis: PhaseBasis,
    weights: Vec<f64>,
    config: ProMpConfig,
    dimension: usize,
    phi: Vec<f64>,
    scratch: Vec<f64>,
}

impl Policy for ProMpPolicy {
    fn act(&mut self, _step: usize, time: f64, _observation: &[f64], action: &mut [f64]) {
        let s = time / self.config.duration;
        let scale = match self.config.output {
            TrajectoryOutput::Position => {
                self.basis.values(s.min(1.0), &mut self.phi);
                1.0
            }
            TrajectoryOutput::Velocity => {
                if s >= 1.0 {
                    action.fill(0.0);
                    return;
                }
                self.basis.derivatives(s, &mut self.phi, &mut self.scratch);
                1.0 / self.config.duration
            }
        };
        let n = self.phi.len();
        for (d, a) in action.iter_mut().enumerate().take(self.dimension) {
            let sum: f64 =
                self.weights[d * n..(d + 1) * n].iter().zip(&self.phi).map(|(w, p)| w * p).sum();
            *a = scale * sum;
        }
    }
}
