//! Planar reaching with a Franka Emika Panda, simulated: the paper's real-robot task.
//!
//! The end effector moves in a horizontal plane of the robot base frame (x forward, y left, m).
//! Each control step the policy commands a planar Cartesian velocity; the robot follows it the
//! way a Cartesian velocity interface does, within Franka's published Cartesian limits
//! (Franka Control Interface documentation, robot and interface specifications: translational
//! velocity 1.7 m/s, acceleration 13.0 m/s^2, jerk 6500 m/s^3), evaluated at the interface's
//! 1 kHz rate.
//!
//! The limiter is ours (not libfranka's `limitRate`): per 1 ms substep the acceleration heads
//! for `ê min(A, sqrt(2 J |e|), |e| / dt)` where `e` is the velocity error, so that the
//! acceleration can be ramped back to zero within the jerk limit before the error closes; the
//! jerk, acceleration and velocity norms are then clipped to J, A and V. Goal and exclusion zone
//! are checked at every substep, so a fast pass cannot jump over them.
//!
//! A real robot plugs in by implementing [`crate::Environment`] with the same specs.

use serde::{Deserialize, Serialize};
use serde_json::json;

use crate::env::TimeStep;
use crate::env::{check_action, json_array, ActionSpec, Environment, ObservationSpec, Recordable};
use crate::error::EnvError;
use ibo_core::Rng;

/// Franka Panda maximum translational velocity, m/s (Franka Control Interface documentation,
/// robot and interface specifications).
pub const MAX_VELOCITY: f64 = 1.7;
/// Franka Panda maximum translational acceleration, m/s^2 (same source).
pub const MAX_ACCELERATION: f64 = 13.0;
/// Franka Panda maximum translational jerk, m/s^3 (same source).
pub const MAX_JERK: f64 = 6500.0;
/// The interface's servo period, s (1 kHz).
pub const SERVO_PERIOD: f64 = 0.001;

/// Configuration of [`PandaReach`]: geometry in the base frame (m), timing (s), rewards.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PandaConfig {
    /// Start position, m. Default (0.3, -0.3).
    pub start: [f64; 2],
    /// Standard deviation of a Gaussian perturbation of the start position per seeded reset,
    /// m (0 = the same start every episode).
    pub start_noise: f64,
    /// Goal position, m. Default (0.3, 0.3).
    pub goal: [f64; 2],
    /// The goal counts as reached within this distance, m. Default 0.02.
    pub goal_radius: f64,
    /// Centre of the square exclusion zone, m. Default (0.3, 0.0), between start and goal.
    pub zone_centre: [f64; 2],
    /// Side of the exclusion zone, m. Default 0.2.
    pub zone_side: f64,
    /// The reachable rectangle `[x_min, y_min, x_max, y_max]`, m; leaving it ends the episode
    /// like the zone (a real robot would stop with a reflex). Default (0.1, -0.6, 0.8, 0.6).
    pub workspace: [f64; 4],
    /// Policy steps per second. Default 20 Hz.
    pub control_rate: f64,
    /// Time limit, s. Default 5.
    pub horizon: f64,
    /// Reward added on the step that enters the zone or leaves the workspace. Default -100.
    pub collision_penalty: f64,
    /// Reward added on the step that reaches the goal. Default +10.
    pub goal_bonus: f64,
    /// Reward per metre of the final distance to the goal, subtracted on the step that hits the
    /// time limit (the episode neither reached the goal nor crashed), so that a timeout scores
    /// apart from a crash and a near miss above a far one. Default 0 (the paper's reward: every
    /// timeout scores `-horizon * control_rate`). Must be >= 0.
    #[serde(default)]
    pub timeout_distance_cost: f64,
}

impl Default for PandaConfig {
    fn default() -> Self {
        Self {
            start: [0.3, -0.3],
            start_noise: 0.0,
            goal: [0.3, 0.3],
            goal_radius: 0.02,
            zone_centre: [0.3, 0.0],
            zone_side: 0.2,
            workspace: [0.1, -0.6, 0.8, 0.6],
            control_rate: 20.0,
            horizon: 5.0,
            collision_penalty: -100.0,
            goal_bonus: 10.0,
            timeout_distance_cost: 0.0,
        }
    }
}

impl PandaConfig {
    /// Checks the values: finite geometry, a start outside the zone and away from the goal, a
    /// control rate that divides the 1 kHz servo rate.
    pub fn validate(&self) -> Result<(), EnvError> {
        let finite = self
            .start
            .iter()
            .chain(&self.goal)
            .chain(&self.zone_centre)
            .chain(&self.workspace)
            .chain(&[self.start_noise, self.goal_radius, self.zone_side])
            .chain(&[self.control_rate, self.horizon, self.collision_penalty, self.goal_bonus])
            .chain(&[self.timeout_distance_cost])
            .all(|v| v.is_finite());
        let bad = |m: &str| Err(EnvError::InvalidConfig(format!("panda: {m}")));
        if !finite {
            return bad("every number must be finite");
        }
        if self.goal_radius <= 0.0 || self.zone_side < 0.0 || self.start_noise < 0.0 {
            return bad("goal_radius must be > 0, zone_side and start_noise >= 0 (m)");
        }
        if self.timeout_distance_cost < 0.0 {
            return bad("timeout_distance_cost must be >= 0 (reward per metre, subtracted)");
        }
        let substeps = 1.0 / (SERVO_PERIOD * self.control_rate);
        if !(1.0..=1000.0).contains(&substeps) || (substeps - substeps.round()).abs() > 1e-9 {
            return bad("control_rate must divide 1000 Hz (e.g. 10, 20, 25, 50 Hz)");
        }
        if self.horizon * self.control_rate < 1.0 {
            return bad("horizon must last at least one control step");
        }
        if in_square(self.start, self.zone_centre, self.zone_side)
            || !in_workspace(self.start, &self.workspace)
        {
            return bad("start must lie inside the workspace and outside the exclusion zone");
        }
        Ok(())
    }

    fn substeps(&self) -> usize {
        (1.0 / (SERVO_PERIOD * self.control_rate)).round() as usize
    }
}

fn in_square(p: [f64; 2], centre: [f64; 2], side: f64) -> bool {
    (p[0] - centre[0]).abs() < side / 2.0 && (p[1] - centre[1]).abs() < side / 2.0
}

fn in_workspace(p: [f64; 2], w: &[f64; 4]) -> bool {
    p[0] >= w[0] && p[0] <= w[2] && p[1] >= w[1] && p[1] <= w[3]
}

/// Scales `v` so that its Euclidean norm is at most `limit`.
fn clip_norm(v: [f64; 2], limit: f64) -> [f64; 2] {
    let norm = (v[0] * v[0] + v[1] * v[1]).sqrt();
    if norm > limit {
        [v[0] * limit / norm, v[1] * limit / norm]
    } else {
        v
    }
}

/// The simulated planar Panda reach.
///
/// - State: `[x, y (m), vx, vy (m/s), ax, ay (m/s^2)]` of the end effector.
/// - Observation: `[x, y, vx, vy, goal_x - x, goal_y - y]` (m, m/s).
/// - Action: commanded velocity `[vx, vy]` in m/s, each clipped to `[-1.7, 1.7]`; the limiter
///   then caps the norm at 1.7 m/s.
/// - Reward per step: -1; the step that reaches the goal adds `goal_bonus` (+10) and ends the
///   episode; the step that enters the exclusion zone or leaves the workspace adds
///   `collision_penalty` (-100) and ends it. The time limit truncates; that step also adds
///   `-timeout_distance_cost` per metre of the distance left to the goal (0 by default).
///
/// Start-state JSON (`reset_to`): `{"position": [x, y], "velocity": [vx, vy]}` (acceleration
/// starts at zero).
#[derive(Debug, Clone)]
pub struct PandaReach {
    config: PandaConfig,
    substeps: usize,
    max_steps: usize,
    /// `[x, y, vx, vy, ax, ay]`.
    state: [f64; 6],
    start: [f64; 4],
    observation: [f64; 6],
    applied: [f64; 2],
    steps: usize,
    running: bool,
}

/// How a 1 ms substep ended.
enum Event {
    None,
    Goal,
    Collision,
}

impl PandaReach {
    /// A simulated Panda with a validated config; call `reset` before stepping.
    pub fn new(config: PandaConfig) -> Result<Self, EnvError> {
        config.validate()?;
        let substeps = config.substeps();
        let max_steps = (config.horizon * config.control_rate).round() as usize;
        let mut env = Self {
            config,
            substeps,
            max_steps,
            state: [0.0; 6],
            start: [0.0; 4],
            observation: [0.0; 6],
            applied: [0.0; 2],
            steps: 0,
            running: false,
        };
        env.update_observation();
        Ok(env)
    }

    fn begin(&mut self, position: [f64; 2], velocity: [f64; 2]) -> TimeStep {
        self.state = [position[0], position[1], velocity[0], velocity[1], 0.0, 0.0];
        self.start = [position[0], position[1], velocity[0], velocity[1]];
        self.applied = [0.0; 2];
        self.steps = 0;
        self.running = true;
        self.update_observation();
        TimeStep::first()
    }

    fn update_observation(&mut self) {
        let [x, y, vx, vy, _, _] = self.state;
        let g = self.config.goal;
        self.observation = [x, y, vx, vy, g[0] - x, g[1] - y];
    }

    /// One 1 ms servo cycle towards the commanded velocity.
    fn servo(&mut self, command: [f64; 2]) -> Event {
        let dt = SERVO_PERIOD;
        let [x, y, vx, vy, ax, ay] = self.state;
        let error = [command[0] - vx, command[1] - vy];
        let error_norm = (error[0] * error[0] + error[1] * error[1]).sqrt();
        let desired = if error_norm > 0.0 {
            let magnitude =
                MAX_ACCELERATION.min((2.0 * MAX_JERK * error_norm).sqrt()).min(error_norm / dt);
            [error[0] / error_norm * magnitude, error[1] / error_norm * magnitude]
        } else {
            [0.0, 0.0]
        };
        let jerk = clip_norm([(desired[0] - ax) / dt, (desired[1] - ay) / dt], MAX_JERK);
        let acc = clip_norm([ax + jerk[0] * dt, ay + jerk[1] * dt], MAX_ACCELERATION);
        let vel = clip_norm([vx + acc[0] * dt, vy + acc[1] * dt], MAX_VELOCITY);
        let pos = [x + vel[0] * dt, y + vel[1] * dt];
        self.state = [pos[0], pos[1], vel[0], vel[1], acc[0], acc[1]];
        let c = &self.config;
        if in_square(pos, c.zone_centre, c.zone_side) || !in_workspace(pos, &c.workspace) {
            Event::Collision
        } else {
            let (dx, dy) = (pos[0] - c.goal[0], pos[1] - c.goal[1]);
            if dx * dx + dy * dy <= c.goal_radius * c.goal_radius {
                Event::Goal
            } else {
                Event::None
            }
        }
    }
}

impl Environment for PandaReach {
    fn name(&self) -> &str {
        "panda"
    }

    fn observation_spec(&self) -> ObservationSpec {
        ObservationSpec {
            names: vec![
                "x [m]".into(),
                "y [m]".into(),
                "vx [m/s]".into(),
                "vy [m/s]".into(),
                "to_goal_x [m]".into(),
                "to_goal_y [m]".into(),
            ],
        }
    }

    fn action_spec(&self) -> ActionSpec {
        ActionSpec {
            names: vec!["velocity_x [m/s]".into(), "velocity_y [m/s]".into()],
            minimum: vec![-MAX_VELOCITY, -MAX_VELOCITY],
            maximum: vec![MAX_VELOCITY, MAX_VELOCITY],
            discrete: None,
        }
    }

    fn control_period(&self) -> f64 {
        1.0 / self.config.control_rate
    }

    fn max_steps(&self) -> usize {
        self.max_steps
    }

    fn reset(&mut self, seed: u64) -> TimeStep {
        let mut start = self.config.start;
        if self.config.start_noise > 0.0 {
            let mut rng = Rng::seed_from_u64(seed);
            // Redraw until the perturbed start is outside the zone and inside the workspace.
            loop {
                let candidate = [
                    self.config.start[0] + self.config.start_noise * rng.normal(),
                    self.config.start[1] + self.config.start_noise * rng.normal(),
                ];
                let c = &self.config;
                if !in_square(candidate, c.zone_centre, c.zone_side)
                    && in_workspace(candidate, &c.workspace)
                {
                    start = candidate;
                    break;
                }
            }
        }
        self.begin(start, [0.0, 0.0])
    }

    fn step(&mut self, action: &[f64]) -> Result<TimeStep, EnvError> {
        if !self.running {
            return Err(EnvError::EpisodeOver { environment: "panda".into() });
        }
        check_action("panda", 2, action, self.steps)?;
        let command = [
            action[0].clamp(-MAX_VELOCITY, MAX_VELOCITY),
            action[1].clamp(-MAX_VELOCITY, MAX_VELOCITY),
        ];
        self.applied = command;
        let command = clip_norm(command, MAX_VELOCITY);
        let mut reward = -1.0;
        let mut terminated = false;
        for _ in 0..self.substeps {
            match self.servo(command) {
                Event::None => {}
                Event::Goal => {
                    reward += self.config.goal_bonus;
                    terminated = true;
                    break;
                }
                Event::Collision => {
                    reward += self.config.collision_penalty;
                    terminated = true;
                    break;
                }
            }
        }
        self.steps += 1;
        self.update_observation();
        let truncated = self.steps >= self.max_steps;
        if truncated && !terminated {
            let [_, _, _, _, to_goal_x, to_goal_y] = self.observation;
            reward -= self.config.timeout_distance_cost * to_goal_x.hypot(to_goal_y);
        }
        let step = TimeStep::after_action(reward, terminated, truncated);
        if step.is_last() {
            self.running = false;
        }
        Ok(step)
    }

    fn observation(&self) -> &[f64] {
        &self.observation
    }
}

impl Recordable for PandaReach {
    fn state_names(&self) -> Vec<String> {
        vec![
            "x [m]".into(),
            "y [m]".into(),
            "vx [m/s]".into(),
            "vy [m/s]".into(),
            "ax [m/s^2]".into(),
            "ay [m/s^2]".into(),
        ]
    }

    fn reset_to(&mut self, start_state: &serde_json::Value) -> Result<TimeStep, EnvError> {
        let example = r#"{"position": [0.3, -0.3], "velocity": [0.0, 0.0]}"#;
        let position = json_array::<2>("panda", start_state, "position", example)?;
        let velocity = json_array::<2>("panda", start_state, "velocity", example)?;
        Ok(self.begin(position, velocity))
    }

    fn start_state(&self) -> serde_json::Value {
        json!({
            "position": [self.start[0], self.start[1]],
            "velocity": [self.start[2], self.start[3]],
        })
    }

    fn state(&self) -> &[f64] {
        &self.state
    }

    fn applied_action(&self) -> &[f64] {
        &self.applied
    }

    fn effector_position(&self) -> Option<[f64; 2]> {
        Some([self.state[0], self.state[1]])
    }

    /// `{"start", "goal", "goal_radius", "zone_centre", "zone_side", "workspace"}` (m).
    fn scene(&self) -> serde_json::Value {
        let c = &self.config;
        json!({
            "start": c.start,
            "goal": c.goal,
            "goal_radius": c.goal_radius,
            "zone_centre": c.zone_centre,
            "zone_side": c.zone_side,
            "workspace": c.workspace,
        })
    }

    fn steps_taken(&self) -> usize {
        self.steps
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A constant command far above the limits: the velocity norm never exceeds 1.7 m/s, the
    /// acceleration norm 13 m/s^2, and the jerk (finite difference of the acceleration over
    /// 1 ms) 6500 m/s^3; the velocity settles on the command's direction at 1.7 m/s.
    #[test]
    fn limiter_respects_franka_limits() {
        let mut env = PandaReach::new(PandaConfig {
            zone_side: 0.0,
            workspace: [-10.0, -10.0, 10.0, 10.0],
            ..PandaConfig::default()
        })
        .unwrap();
        env.reset(0);
        let command = clip_norm([1.7, 1.7], MAX_VELOCITY);
        let mut previous_acc = [0.0, 0.0];
        for _ in 0..600 {
            env.servo(command);
            let [_, _, vx, vy, ax, ay] = env.state;
            assert!((vx * vx + vy * vy).sqrt() <= MAX_VELOCITY + 1e-12);
            assert!((ax * ax + ay * ay).sqrt() <= MAX_ACCELERATION + 1e-9);
            let jerk = ((ax - previous_acc[0]).hypot(ay - previous_acc[1])) / SERVO_PERIOD;
            assert!(jerk <= MAX_JERK * (1.0 + 1e-9));
            previous_acc = [ax, ay];
        }
        let [_, _, vx, vy, _, _] = env.state;
        assert!((vx - command[0]).abs() < 1e-9 && (vy - command[1]).abs() < 1e-9);
    }

    /// A robot that stands still times out at the start: every step costs 1, and the last one
    /// also the timeout cost per metre of the 0.6 m left to the goal; a negative cost is refused.
    #[test]
    fn timeout_costs_the_distance_left() {
        let config =
            PandaConfig { horizon: 1.0, timeout_distance_cost: 30.0, ..Default::default() };
        let mut env = PandaReach::new(config.clone()).unwrap();
        env.reset(0);
        let mut total = 0.0;
        let mut rewards = Vec::new();
        loop {
            let step = env.step(&[0.0, 0.0]).unwrap();
            total += step.reward;
            rewards.push(step.reward);
            if step.is_last() {
                assert!((step.discount - 1.0).abs() < 1e-12, "truncated, not terminated");
                break;
            }
        }
        assert_eq!(rewards.len(), 20);
        assert!(rewards[..19].iter().all(|r| (r + 1.0).abs() < 1e-12));
        assert!((total - (-20.0 - 30.0 * 0.6)).abs() < 1e-9, "{total}");
        let bad = PandaConfig { timeout_distance_cost: -1.0, ..config };
        assert!(PandaReach::new(bad).unwrap_err().to_string().contains("timeout_distance_cost"));
    }
}
