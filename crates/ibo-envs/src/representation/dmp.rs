//! Discrete dynamic movement primitive (Ijspeert, Nakanishi, Hoffmann, Pastor and Schaal 2013,
//! "Dynamical movement primitives: learning attractor models for motor behaviors", eqs. 1-2).
//!
//! Per output dimension:
//! `tau dz/dt = alpha_z (beta_z (g - y) - z) + f(x)`, `tau dy/dt = z`,
//! `tau dx/dt = -alpha_x x` (so `x(t) = exp(-alpha_x t / tau)`), and
//! `f(x) = x * sum_i psi_i(x) w_i / sum_i psi_i(x)` with
//! `psi_i(x) = exp(-h_i (x - c_i)^2)`.
//! Centres `c_i = exp(-alpha_x i / (n - 1))` are evenly spaced in time over `[0, tau]`; widths
//! `h_i = 1 / (c_{i+1} - c_i)^2` (the last copies its neighbour's) so neighbours overlap at
//! `exp(-1)`. The paper's amplitude factor `(g - y0)` is left out of f: for the Panda task the
//! start and goal share an axis value, which would switch that axis's forcing off. So the
//! weights are in output units (m for Panda positions), scaled by `weight_scale`.
//!
//! The trajectory is integrated once per policy (semi-implicit Euler, 10 substeps per control
//! step) and then played back.

use serde::{Deserialize, Serialize};

use super::{check_theta, per_dimension_names, Representation, TrajectoryOutput};
use crate::env::Policy;
use crate::error::EnvError;

/// Configuration of [`Dmp`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DmpConfig {
    /// Forcing-term bases per output dimension (parameters = this times the dimension).
    pub bases_per_dimension: usize,
    /// tau: the movement's time scale, s.
    pub duration: f64,
    /// y0 per dimension, output units (Panda: the start position, m).
    pub start: Vec<f64>,
    /// g per dimension, output units (Panda: the goal position, m).
    pub goal: Vec<f64>,
    /// What the action is: y or dy/dt.
    pub output: TrajectoryOutput,
    /// alpha_z (25 in Ijspeert et al.); beta_z = alpha_z / 4 (critical damping).
    pub alpha_z: f64,
    /// alpha_x of the canonical system (alpha_z / 3 in Ijspeert et al.).
    pub alpha_x: f64,
    /// Multiplies theta to give the forcing weights w (so theta can live in [-1, 1]).
    pub weight_scale: f64,
}

/// A DMP representation; theta are the forcing weights, `theta[d n + i]`.
#[derive(Debug, Clone)]
pub struct Dmp {
    config: DmpConfig,
    names: Vec<String>,
    centres: Vec<f64>,
    widths: Vec<f64>,
    control_period: f64,
    steps: usize,
}

impl Dmp {
    /// Validates the config for an environment with `action_names`, a control period (s) and
    /// a time limit in steps (the length of the precomputed trajectory).
    pub fn new(
        config: DmpConfig,
        action_names: &[String],
        control_period: f64,
        steps: usize,
    ) -> Result<Self, EnvError> {
        let bad = |m: String| Err(EnvError::InvalidConfig(format!("dmp: {m}")));
        let d = action_names.len();
        if config.start.len() != d || config.goal.len() != d {
            return bad(format!("start and goal need {d} values (the action dimension)"));
        }
        let positive = [config.duration, config.alpha_z, config.alpha_x];
        if positive.iter().any(|v| !(v.is_finite() && *v > 0.0))
            || !config.weight_scale.is_finite()
            || config.start.iter().chain(&config.goal).any(|v| !v.is_finite())
        {
            return bad("duration, alpha_z, alpha_x must be > 0; all values finite".into());
        }
        let n = config.bases_per_dimension;
        if n == 0 {
            return bad("bases_per_dimension must be at least 1".into());
        }
        let centres: Vec<f64> = (0..n)
            .map(|i| {
                if n == 1 {
                    (-0.5 * config.alpha_x).exp()
                } else {
                    (-config.alpha_x * i as f64 / (n - 1) as f64).exp()
                }
            })
            .collect();
        let widths = (0..n)
            .map(|i| {
                if n == 1 {
                    1.0
                } else {
                    let j = i.min(n - 2);
                    1.0 / (centres[j + 1] - centres[j]).powi(2)
                }
            })
            .collect();
        let names = per_dimension_names(action_names, n);
        Ok(Self { config, names, centres, widths, control_period, steps })
    }

    /// The trajectory `(y, dy/dt)` at the start of each control step, `(steps, d)` row-major.
    pub fn trajectory(&self, theta: &[f64]) -> Result<(Vec<f64>, Vec<f64>), EnvError> {
        check_theta("dmp", &self.names, theta)?;
        let c = &self.config;
        let d = c.start.len();
        let n = c.bases_per_dimension;
        let beta_z = c.alpha_z / 4.0;
        let substeps = 10;
        let h = self.control_period / substeps as f64;
        let mut y = c.start.clone();
        let mut z = vec![0.0; d];
        let mut positions = Vec::with_capacity(self.steps * d);
        let mut velocities = Vec::with_capacity(self.steps * d);
        let mut psi = vec![0.0; n];
        for step in 0..self.steps {
            for k in 0..d {
                positions.push(y[k]);
                velocities.push(z[k] / c.duration);
            }
            for sub in 0..substeps {
                let t = (step * substeps + sub) as f64 * h;
                let x = (-c.alpha_x * t / c.duration).exp();
                let mut total = 0.0;
                for ((p, centre), width) in psi.iter_mut().zip(&self.centres).zip(&self.widths) {
                    *p = (-width * (x - centre) * (x - centre)).exp();
                    total += *p;
                }
                for k in 0..d {
                    let weighted: f64 =
                        theta[k * n..(k + 1) * n].iter().zip(&psi).map(|(w, p)| w * p).sum();
                    let forcing = c.weight_scale * x * weighted / total;
                    let dz =
                        (c.alpha_z * (beta_z * (c.goal[k] - y[k]) - z[k]) + forcing) / c.duration;
                    z[k] += h * dz;
                    y[k] += h * z[k] / c.duration;
                }
            }
        }
        Ok((positions, velocities))
    }
}

impl Representation for Dmp {
    fn parameter_count(&self) -> usize {
        self.names.len()
    }

    fn parameter_names(&self) -> Vec<String> {
        self.names.clone()
    }

    fn policy(&self, theta: &[f64]) -> Result<Box<dyn Policy>, EnvError> {
        let (positions, velocities) = self.trajectory(theta)?;
        let table = match self.config.output {
            TrajectoryOutput::Position => positions,
            TrajectoryOutput::Velocity => velocities,
        };
        Ok(Box::new(TablePolicy { table, dimension: self.config.start.len() }))
    }
}

/// Plays back a precomputed `(steps, d)` action table; zeros past its end.
pub(crate) struct TablePolicy {
    pub(crate) table: Vec<f64>,
    pub(crate) dimension: usize,
}

impl Policy for TablePolicy {
    fn act(&mut self, step: usize, _time: f64, _observation: &[f64], action: &mut [f64]) {
        let d = self.dimension;
        match self.table.get(step * d..(step + 1) * d) {
            Some(row) => action.copy_from_slice(row),
            None => action.fill(0.0),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// With zero forcing the DMP is a critically damped spring: it converges to the goal
    /// monotonically (no overshoot) and is within 1 mm of it after 2 tau.
    #[test]
    fn zero_weights_converge_to_goal() {
        let config = DmpConfig {
            bases_per_dimension: 4,
            duration: 1.0,
            start: vec![0.3, -0.3],
            goal: vec![0.3, 0.3],
            output: TrajectoryOutput::Velocity,
            alpha_z: 25.0,
            alpha_x: 25.0 / 3.0,
            weight_scale: 1.0,
        };
        let names = vec!["vx".to_string(), "vy".to_string()];
        let dmp = Dmp::new(config, &names, 0.05, 40).unwrap();
        let (y, _) = dmp.trajectory(&[0.0; 8]).unwrap();
        let last_y = y[2 * 39 + 1];
        assert!((last_y - 0.3).abs() < 1e-3, "{last_y}");
        assert!(y.chunks(2).all(|p| p[1] <= 0.3 + 1e-12 && (p[0] - 0.3).abs() < 1e-15));
    }
}
