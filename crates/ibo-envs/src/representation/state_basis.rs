//! Gaussian basis over the state: an RBF network policy (the paper's CartPole policy).
//!
//! The paper says only "Gaussian basis" and 15 dimensions for CartPole. An open-loop basis over
//! time cannot balance a pole from random starts, so we read it as 15 weights of fixed Gaussian
//! bases over the normalized 4-D state, the action being "push right" when the weighted sum is
//! positive.

use serde::{Deserialize, Serialize};

use super::{check_theta, Representation};
use crate::env::Policy;
use crate::error::EnvError;

/// How the weighted sum `g(o) = sum_i w_i exp(-|z - c_i|^2 / (2 sigma^2))` becomes an action.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum StateBasisOutput {
    /// One action component: `above` when g > 0, else `below` (CartPole: 1 = push right, 0).
    Threshold {
        /// Action when g > 0.
        above: f64,
        /// Action when g <= 0.
        below: f64,
    },
}

/// Configuration of [`StateBasis`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StateBasisConfig {
    /// Basis centres in normalized units (one per parameter), each of the observation's
    /// dimension.
    pub centres: Vec<Vec<f64>>,
    /// Normalization: z_j = observation_j / scales_j (observation units per normalized unit).
    pub scales: Vec<f64>,
    /// Gaussian sigma in normalized units.
    pub width: f64,
    /// Output mapping.
    pub output: StateBasisOutput,
}

impl StateBasisConfig {
    /// The paper's 15-parameter CartPole policy as we define it.
    ///
    /// Normalization: x by 2.4 m (the termination bound), x_dot by 2 m/s, theta by 12 degrees
    /// (the termination bound), theta_dot by 2 rad/s. Centres (normalized): the origin, +-1
    /// along each of the four axes, and +-1 (unit distance) along three diagonals: the pole's
    /// (theta, theta_dot), the cart's (x, x_dot), and all four together, which is the direction
    /// of a linear balancing controller's gain. Sigma 1. A weight is then the vote of its
    /// region of state space for pushing right (positive) or left (negative); antisymmetric
    /// weight pairs on opposite centres give a linear balancing rule near the origin.
    pub fn cartpole() -> Self {
        let h = 1.0 / 2f64.sqrt();
        let mut centres = vec![vec![0.0; 4]];
        for axis in 0..4 {
            for sign in [1.0, -1.0] {
                let mut c = vec![0.0; 4];
                c[axis] = sign;
                centres.push(c);
            }
        }
        for sign in [1.0, -1.0] {
            centres.push(vec![0.0, 0.0, sign * h, sign * h]);
        }
        for sign in [1.0, -1.0] {
            centres.push(vec![sign * h, sign * h, 0.0, 0.0]);
        }
        for sign in [1.0, -1.0] {
            centres.push(vec![sign * 0.5; 4]);
        }
        Self {
            centres,
            scales: vec![2.4, 2.0, 12.0 * 2.0 * std::f64::consts::PI / 360.0, 2.0],
            width: 1.0,
            output: StateBasisOutput::Threshold { above: 1.0, below: 0.0 },
        }
    }

    /// The value of each basis at `observation`, `exp(-|z - c_i|^2 / (2 sigma^2))` with
    /// `z_j = observation_j / scales_j`: the factors of the weights in the policy's sum.
    pub fn activations(&self, observation: &[f64]) -> Vec<f64> {
        let k = 0.5 / (self.width * self.width);
        self.centres
            .iter()
            .map(|centre| {
                let r2: f64 = observation
                    .iter()
                    .zip(&self.scales)
                    .zip(centre)
                    .map(|((o, s), c)| (o / s - c).powi(2))
                    .sum();
                (-r2 * k).exp()
            })
            .collect()
    }
}

/// An RBF network over the normalized observation; theta = one weight per centre.
#[derive(Debug, Clone)]
pub struct StateBasis {
    config: StateBasisConfig,
    names: Vec<String>,
}

impl StateBasis {
    /// Validates the config against the observation and action dimensions.
    pub fn new(
        config: StateBasisConfig,
        observation_dimension: usize,
        action_dimension: usize,
    ) -> Result<Self, EnvError> {
        let bad = |m: String| Err(EnvError::InvalidConfig(format!("state_basis: {m}")));
        if config.centres.is_empty() {
            return bad("needs at least one centre".into());
        }
        if config.scales.len() != observation_dimension
            || config.centres.iter().any(|c| c.len() != observation_dimension)
        {
            return bad(format!(
                "scales and every centre need {observation_dimension} values (the observation's dimension)"
            ));
        }
        if config.scales.iter().any(|s| !(s.is_finite() && *s > 0.0))
            || !(config.width.is_finite() && config.width > 0.0)
            || config.centres.iter().flatten().any(|c| !c.is_finite())
        {
            return bad("scales and width must be > 0, centres finite".into());
        }
        if action_dimension != 1 {
            return bad(format!(
                "the threshold output drives 1 action component, the environment has {action_dimension}"
            ));
        }
        let names = (0..config.centres.len()).map(|i| format!("rbf w{i}")).collect();
        Ok(Self { config, names })
    }
}

impl Representation for StateBasis {
    fn parameter_count(&self) -> usize {
        self.names.len()
    }

    fn parameter_names(&self) -> Vec<String> {
        self.names.clone()
    }

    fn policy(&self, theta: &[f64]) -> Result<Box<dyn Policy>, EnvError> {
        check_theta("state_basis", &self.names, theta)?;
        let inverse_scales = self.config.scales.iter().map(|s| 1.0 / s).collect();
        Ok(Box::new(StateBasisPolicy {
            centres: self.config.centres.concat(),
            inverse_scales,
            weights: theta.to_vec(),
            inverse_two_sigma_squared: 0.5 / (self.config.width * self.config.width),
            output: self.config.output,
        }))
    }
}

struct StateBasisPolicy {
    /// Flattened `(n, d)` centres.
    centres: Vec<f64>,
    inverse_scales: Vec<f64>,
    weights: Vec<f64>,
    inverse_two_sigma_squared: f64,
    output: StateBasisOutput,
}

impl Policy for StateBasisPolicy {
    fn act(&mut self, _step: usize, _time: f64, observation: &[f64], action: &mut [f64]) {
        let d = self.inverse_scales.len();
        let mut total = 0.0;
        for (centre, w) in self.centres.chunks_exact(d).zip(&self.weights) {
            let mut r2 = 0.0;
            for ((o, s), c) in observation.iter().zip(&self.inverse_scales).zip(centre) {
                let z = o * s - c;
                r2 += z * z;
            }
            total += w * (-r2 * self.inverse_two_sigma_squared).exp();
        }
        match self.output {
            StateBasisOutput::Threshold { above, below } => {
                action[0] = if total > 0.0 { above } else { below };
            }
        }
    }
}
