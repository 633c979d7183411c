//! CartPole, exactly as Gymnasium's `CartPole-v1` computes it.
//!
//! Constants and equations are those of Gymnasium 1.4.0,
//! `gymnasium/envs/classic_control/cartpole.py` (Barto, Sutton and Anderson 1983, with the
//! equations of Florian 2007). The arithmetic is written in the same order as Gymnasium's float64
//! code so that trajectories agree to rounding (checked against a fixture recorded with
//! Gymnasium, `tests/gymnasium_cartpole.rs`).
//!
//! Differences from Gymnasium, all deliberate:
//! - The observation is the float64 simulator state; Gymnasium hands out a float32 copy.
//! - The action is a number, clipped to `[0, 1]` and rounded (`>= 0.5` pushes right, `< 0.5`
//!   pushes left), where Gymnasium takes the integer 0 or 1 and rejects anything else.
//! - Start states are drawn with `ibo_core::Rng`, not numpy's generator.

use serde::{Deserialize, Serialize};
use serde_json::json;

use crate::env::{
    check_action, json_array, ActionSpec, Environment, ObservationSpec, Recordable, TimeStep,
};
use crate::error::EnvError;
use ibo_core::Rng;

/// Gravity, m/s^2 (Gymnasium `CartPoleEnv.gravity`).
pub const GRAVITY: f64 = 9.8;
/// Cart mass, kg.
pub const CART_MASS: f64 = 1.0;
/// Pole mass, kg.
pub const POLE_MASS: f64 = 0.1;
/// Half the pole's length, m (Gymnasium's `length`).
pub const POLE_HALF_LENGTH: f64 = 0.5;
/// Magnitude of the push, N.
pub const FORCE_MAG: f64 = 10.0;
/// Seconds per step (Gymnasium's `tau`).
pub const TAU: f64 = 0.02;
/// The cart position beyond which the episode terminates, m.
pub const X_THRESHOLD: f64 = 2.4;
/// The pole angle beyond which the episode terminates: 12 degrees, computed as Gymnasium does
/// (`12 * 2 * math.pi / 360`), rad.
pub const THETA_THRESHOLD: f64 = 12.0 * 2.0 * std::f64::consts::PI / 360.0;

/// Which explicit integrator advances the state (Gymnasium's `kinematics_integrator`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Integrator {
    /// Explicit Euler: positions advance with the old velocities (Gymnasium's default).
    Euler,
    /// Semi-implicit Euler: velocities first, positions with the new velocities.
    SemiImplicitEuler,
}

/// Configuration of [`CartPole`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CartPoleConfig {
    /// Integrator; Gymnasium's default is `Euler`.
    pub integrator: Integrator,
    /// Time limit in steps (500 for `CartPole-v1`).
    pub max_steps: usize,
    /// Start states are uniform in `[-start_bound, start_bound]^4` (0.05 in Gymnasium).
    pub start_bound: f64,
}

impl Default for CartPoleConfig {
    fn default() -> Self {
        Self { integrator: Integrator::Euler, max_steps: 500, start_bound: 0.05 }
    }
}

impl CartPoleConfig {
    /// Checks the values (positive time limit, non-negative finite start bound).
    pub fn validate(&self) -> Result<(), EnvError> {
        if self.max_steps == 0 {
            return Err(EnvError::InvalidConfig("cartpole max_steps must be at least 1".into()));
        }
        if !(self.start_bound.is_finite() && self.start_bound >= 0.0) {
            return Err(EnvError::InvalidConfig(
                "cartpole start_bound must be a finite number >= 0 (Gymnasium uses 0.05)".into(),
            ));
        }
        Ok(())
    }
}

/// The cart-pole system. State and observation: `[x (m), x_dot (m/s), theta (rad),
/// theta_dot (rad/s)]`, theta = 0 upright, positive clockwise (pole leaning right).
/// Reward +1 for every step, the terminating one included; the episode terminates when
/// `|x| > 2.4` or `|theta| > 12 deg`, and is truncated after `max_steps`.
///
/// Start-state JSON (`reset_to`): `{"state": [x, x_dot, theta, theta_dot]}`.
#[derive(Debug, Clone)]
pub struct CartPole {
    config: CartPoleConfig,
    state: [f64; 4],
    start: [f64; 4],
    applied: [f64; 1],
    steps: usize,
    running: bool,
}

impl CartPole {
    /// A cart-pole with a validated config; call `reset` before stepping.
    pub fn new(config: CartPoleConfig) -> Result<Self, EnvError> {
        config.validate()?;
        Ok(Self {
            config,
            state: [0.0; 4],
            start: [0.0; 4],
            applied: [0.0],
            steps: 0,
            running: false,
        })
    }

    fn begin(&mut self, start: [f64; 4]) -> TimeStep {
        self.state = start;
        self.start = start;
        self.applied = [0.0];
        self.steps = 0;
        self.running = true;
        TimeStep::first()
    }

    /// One Gymnasium step with `push_right` choosing the force's sign; returns `terminated`.
    fn advance(&mut self, push_right: bool) -> bool {
        let total_mass = POLE_MASS + CART_MASS;
        let polemass_length = POLE_MASS * POLE_HALF_LENGTH;
        let [mut x, mut x_dot, mut theta, mut theta_dot] = self.state;
        let force = if push_right { FORCE_MAG } else { -FORCE_MAG };
        let costheta = theta.cos();
        let sintheta = theta.sin();
        let temp = (force + polemass_length * (theta_dot * theta_dot) * sintheta) / total_mass;
        let thetaacc = (GRAVITY * sintheta - costheta * temp)
            / (POLE_HALF_LENGTH * (4.0 / 3.0 - POLE_MASS * (costheta * costheta) / total_mass));
        let xacc = temp - polemass_length * thetaacc * costheta / total_mass;
        match self.config.integrator {
            Integrator::Euler => {
                x += TAU * x_dot;
                x_dot += TAU * xacc;
                theta += TAU * theta_dot;
                theta_dot += TAU * thetaacc;
            }
            Integrator::SemiImplicitEuler => {
                x_dot += TAU * xacc;
                x += TAU * x_dot;
                theta_dot += TAU * thetaacc;
                theta += TAU * theta_dot;
            }
        }
        self.state = [x, x_dot, theta, theta_dot];
        // Gymnasium: x < -2.4 or x > 2.4 or theta < -thr or theta > thr.
        !(-X_THRESHOLD..=X_THRESHOLD).contains(&x)
            || !(-THETA_THRESHOLD..=THETA_THRESHOLD).contains(&theta)
    }
}

impl Environment for CartPole {
    fn name(&self) -> &str {
        "cartpole"
    }

    fn observation_spec(&self) -> ObservationSpec {
        ObservationSpec { names: self.state_names() }
    }

    /// One component, `push` in `[0, 1]`: 0 = push left with 10 N, 1 = push right.
    fn action_spec(&self) -> ActionSpec {
        ActionSpec {
            names: vec!["push (0 left, 1 right)".into()],
            minimum: vec![0.0],
            maximum: vec![1.0],
            discrete: Some(2),
        }
    }

    fn control_period(&self) -> f64 {
        TAU
    }

    fn max_steps(&self) -> usize {
        self.config.max_steps
    }

    fn reset(&mut self, seed: u64) -> TimeStep {
        let mut rng = Rng::seed_from_u64(seed);
        let b = self.config.start_bound;
        let start = std::array::from_fn(|_| rng.uniform_range(-b, b));
        self.begin(start)
    }

    fn step(&mut self, action: &[f64]) -> Result<TimeStep, EnvError> {
        if !self.running {
            return Err(EnvError::EpisodeOver { environment: "cartpole".into() });
        }
        check_action("cartpole", 1, action, self.steps)?;
        let push_right = action[0].clamp(0.0, 1.0) >= 0.5;
        self.applied = [if push_right { 1.0 } else { 0.0 }];
        let terminated = self.advance(push_right);
        self.steps += 1;
        let truncated = self.steps >= self.config.max_steps;
        if terminated || truncated {
            self.running = false;
        }
        Ok(TimeStep::after_action(1.0, terminated, truncated))
    }

    fn observation(&self) -> &[f64] {
        &self.state
    }
}

impl Recordable for CartPole {
    fn state_names(&self) -> Vec<String> {
        vec![
            "cart_position [m]".into(),
            "cart_velocity [m/s]".into(),
            "pole_angle [rad]".into(),
            "pole_angular_velocity [rad/s]".into(),
        ]
    }

    fn reset_to(&mut self, start_state: &serde_json::Value) -> Result<TimeStep, EnvError> {
        let state = json_array::<4>(
            "cartpole",
            start_state,
            "state",
            r#"{"state": [0.0, 0.0, 0.02, 0.0]} (x m, x_dot m/s, theta rad, theta_dot rad/s)"#,
        )?;
        Ok(self.begin(state))
    }

    fn start_state(&self) -> serde_json::Value {
        json!({ "state": self.start })
    }

    fn state(&self) -> &[f64] {
        &self.state
    }

    fn applied_action(&self) -> &[f64] {
        &self.applied
    }

    fn effector_position(&self) -> Option<[f64; 2]> {
        None
    }

    /// `{"x_threshold": 2.4, "theta_threshold": 0.2094.., "pole_half_length": 0.5}` (m, rad).
    fn scene(&self) -> serde_json::Value {
        json!({
            "x_threshold": X_THRESHOLD,
            "theta_threshold": THETA_THRESHOLD,
            "pole_half_length": POLE_HALF_LENGTH,
        })
    }

    fn steps_taken(&self) -> usize {
        self.steps
    }
}
