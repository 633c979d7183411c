//! DeepMind Control's two-link planar `reacher` (hard), as MuJoCo simulates it, with the paper's
//! reward.
//!
//! Model facts from dm_control 1.0.52 `suite/reacher.xml` and `suite/reacher.py`, and the way
//! MuJoCo 4.0.1 steps it (Euler integrator with implicit joint damping; the wrist's +-160 degree
//! limit as a soft constraint with the default `solref`/`solimp`), collected in
//! `shared/notes/reacher-physics.md` and checked against our own MuJoCo fixture
//! (`tests/mujoco_reacher.rs`, joint angles to 1e-9 rad).
//!
//! Mass properties are computed here from the geometry (capsules and a sphere of radius 0.01 m at
//! MuJoCo's default density 1000 kg/m^3), not typed in.

use std::f64::consts::PI;

use serde::{Deserialize, Serialize};
use serde_json::json;

use crate::env::TimeStep;
use crate::env::{check_action, json_array, ActionSpec, Environment, ObservationSpec, Recordable};
use crate::error::EnvError;
use ibo_core::Rng;

/// Physics step and control period, s (reacher.xml `timestep="0.02"`).
pub const TIMESTEP: f64 = 0.02;
/// Joint damping, N m s/rad, both joints (reacher.xml default joint `damping="0.01"`).
pub const DAMPING: f64 = 0.01;
/// Motor gear: torque = GEAR * clip(u, -1, 1), N m (reacher.xml default motor `gear=".05"`).
pub const GEAR: f64 = 0.05;
/// Wrist range, rad: +-160 degrees (reacher.xml `range="-160 160"`).
pub const WRIST_LIMIT: f64 = 160.0 * PI / 180.0;
/// Upper-arm length (shoulder to wrist), m.
pub const ARM_LENGTH: f64 = 0.12;
/// Wrist to finger centre, m.
pub const HAND_LENGTH: f64 = 0.12;
/// Finger sphere radius, m.
pub const FINGER_RADIUS: f64 = 0.01;
/// Target radius of the `hard` task, m (reacher.py `_SMALL_TARGET`).
pub const HARD_TARGET_RADIUS: f64 = 0.015;

const DENSITY: f64 = 1000.0;
const GEOM_RADIUS: f64 = 0.01;
const HAND_CAPSULE_LENGTH: f64 = 0.10;

/// Mass, centre and inertia about the centre (perpendicular axis) of a capsule of length
/// `length` between its cap centres and radius `r`, at density 1000 (MuJoCo's capsule
/// formula: cylinder plus two hemispheres).
fn capsule(length: f64, r: f64) -> (f64, f64, f64) {
    let cylinder = DENSITY * PI * r * r * length;
    let sphere = DENSITY * 4.0 / 3.0 * PI * r * r * r;
    let inertia = cylinder * (3.0 * r * r + length * length) / 12.0
        + sphere * (2.0 * r * r / 5.0 + length * length / 4.0 + 3.0 * r * length / 8.0);
    (cylinder + sphere, length / 2.0, inertia)
}

/// The planar two-link model's constant mass properties (all SI units).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmModel {
    /// Link 1 inertia about the shoulder, kg m^2.
    pub i1: f64,
    /// Link 2 (hand + finger) mass, kg.
    pub m2: f64,
    /// Link 2 centre of mass distance from the wrist, m.
    pub c2: f64,
    /// Link 2 inertia about the wrist, kg m^2.
    pub i2: f64,
    /// `I1 + I2 + m2 l1^2`: the constant part of M11, kg m^2.
    pub m11_constant: f64,
    /// `m2 l1 c2`: the coupling coefficient, kg m^2.
    pub coupling: f64,
    /// `diag(M^-1)` at q = 0 (MuJoCo's `dof_invweight0`), 1/(kg m^2).
    pub invweight0: [f64; 2],
}

impl ArmModel {
    /// Mass properties from reacher.xml's geometry.
    pub fn reacher() -> Self {
        let (arm_mass, arm_centre, arm_inertia) = capsule(ARM_LENGTH, GEOM_RADIUS);
        let i1 = arm_inertia + arm_mass * arm_centre * arm_centre;
        let (hand_mass, hand_centre, hand_inertia) = capsule(HAND_CAPSULE_LENGTH, GEOM_RADIUS);
        let finger_mass = DENSITY * 4.0 / 3.0 * PI * FINGER_RADIUS.powi(3);
        let finger_inertia = 0.4 * finger_mass * FINGER_RADIUS * FINGER_RADIUS;
        let m2 = hand_mass + finger_mass;
        let c2 = (hand_mass * hand_centre + finger_mass * HAND_LENGTH) / m2;
        let i2 = hand_inertia
            + hand_mass * hand_centre * hand_centre
            + finger_inertia
            + finger_mass * HAND_LENGTH * HAND_LENGTH;
        let m11_constant = i1 + i2 + m2 * ARM_LENGTH * ARM_LENGTH;
        let coupling = m2 * ARM_LENGTH * c2;
        // M at q2 = 0 and the diagonal of its inverse.
        let (a, b, d) = (m11_constant + 2.0 * coupling, i2 + coupling, i2);
        let det = a * d - b * b;
        Self { i1, m2, c2, i2, m11_constant, coupling, invweight0: [d / det, a / det] }
    }

    /// The joint-space mass matrix `[M11, M12, M22]` at wrist angle with cosine `cos_q2`.
    pub fn mass_matrix(&self, cos_q2: f64) -> [f64; 3] {
        let h = self.coupling * cos_q2;
        [self.m11_constant + 2.0 * h, self.i2 + h, self.i2]
    }
}

/// MuJoCo's impedance `d(|r|)` for the default `solimp = (0.9, 0.95, 0.001, 0.5, 2)`.
fn impedance(violation: f64) -> f64 {
    const D0: f64 = 0.9;
    const DMAX: f64 = 0.95;
    const WIDTH: f64 = 0.001;
    const MID: f64 = 0.5;
    let x = violation.abs() / WIDTH;
    if x >= 1.0 {
        return DMAX;
    }
    // power 2: y = x^2 / mid below the midpoint, 1 - (1 - x)^2 / (1 - mid) above.
    let y = if x <= MID { x * x / MID } else { 1.0 - (1.0 - x) * (1.0 - x) / (1.0 - MID) };
    D0 + y * (DMAX - D0)
}

/// How episodes start.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum ReacherStart {
    /// dm_control's distribution: shoulder ~ U(-pi, pi), wrist ~ U(-160 deg, 160 deg), target
    /// angle a ~ U(0, 2 pi) and radius r ~ U(0.05, 0.20) m at (r sin a, r cos a); zero
    /// velocities. Drawn in that order from `ibo_core::Rng` (not numpy's stream).
    Random,
    /// The same start every episode (an open-loop policy can only reach a known target).
    Fixed {
        /// `[shoulder, wrist]`, rad.
        qpos: [f64; 2],
        /// Target centre `[x, y]`, m.
        target: [f64; 2],
    },
}

/// Configuration of [`Reacher`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReacherConfig {
    /// Start distribution.
    pub start: ReacherStart,
    /// Target radius, m (0.015 for `hard`, 0.05 for `easy`).
    pub target_radius: f64,
    /// Time limit in steps of 0.02 s (1000 = dm_control's 20 s).
    pub max_steps: usize,
    /// If true (default) the episode ends with the +10 on the first step that reaches the
    /// target; if false it runs to the time limit and every step inside the target earns +10.
    pub end_on_reach: bool,
    /// Energy cost per step, multiplied by the Euclidean norm of the clipped action (0.1).
    pub energy_cost: f64,
}

impl Default for ReacherConfig {
    fn default() -> Self {
        Self {
            start: ReacherStart::Random,
            target_radius: HARD_TARGET_RADIUS,
            max_steps: 1000,
            end_on_reach: true,
            energy_cost: 0.1,
        }
    }
}

impl ReacherConfig {
    /// Checks the values.
    pub fn validate(&self) -> Result<(), EnvError> {
        if self.max_steps == 0 {
            return Err(EnvError::InvalidConfig("reacher max_steps must be at least 1".into()));
        }
        if !(self.target_radius.is_finite() && self.target_radius > 0.0) {
            return Err(EnvError::InvalidConfig(
                "reacher target_radius must be > 0 m (hard: 0.015)".into(),
            ));
        }
        if !(self.energy_cost.is_finite() && self.energy_cost >= 0.0) {
            return Err(EnvError::InvalidConfig("reacher energy_cost must be >= 0".into()));
        }
        if let ReacherStart::Fixed { qpos, target } = &self.start {
            if !qpos.iter().chain(target).all(|v| v.is_finite()) || qpos[1].abs() > WRIST_LIMIT {
                return Err(EnvError::InvalidConfig(
                    "reacher fixed start needs finite qpos with |wrist| <= 160 deg and a finite target"
                        .into(),
                ));
            }
        }
        Ok(())
    }
}

/// The reacher arm.
///
/// - State: `[shoulder (rad), wrist (rad), shoulder velocity (rad/s), wrist velocity (rad/s)]`.
/// - Observation (dm_control's order): `[shoulder, wrist, target_x - finger_x,
///   target_y - finger_y, shoulder velocity, wrist velocity]` (rad, m, rad/s).
/// - Action: two motor commands in `[-1, 1]`, clipped like MuJoCo's `ctrlrange` (infinities
///   included); torque = 0.05 N m per unit.
/// - Reward per step: `-1 - energy_cost * |a|_2` with `a` the clipped action, plus 10 when the
///   finger centre is within `target_radius + 0.01` m of the target centre after the step.
///
/// Start-state JSON (`reset_to`): `{"qpos": [shoulder, wrist], "qvel": [shoulder_vel,
/// wrist_vel], "target": [x, y]}`.
#[derive(Debug, Clone)]
pub struct Reacher {
    config: ReacherConfig,
    model: ArmModel,
    /// `[q1, q2, qd1, qd2]`.
    state: [f64; 4],
    start: [f64; 4],
    target: [f64; 2],
    observation: [f64; 6],
    finger: [f64; 2],
    applied: [f64; 2],
    steps: usize,
    running: bool,
}

impl Reacher {
    /// A reacher with a validated config; call `reset` before stepping.
    pub fn new(config: ReacherConfig) -> Result<Self, EnvError> {
        config.validate()?;
        let mut env = Self {
            config,
            model: ArmModel::reacher(),
            state: [0.0; 4],
            start: [0.0; 4],
            target: [0.0; 2],
            observation: [0.0; 6],
            finger: [0.0; 2],
            applied: [0.0; 2],
            steps: 0,
            running: false,
        };
        env.update_outputs();
        Ok(env)
    }

    /// The target centre, m.
    pub fn target(&self) -> [f64; 2] {
        self.target
    }

    /// Fingertip (finger centre) position for joint angles `q1`, `q2`, m.
    pub fn fingertip(q1: f64, q2: f64) -> [f64; 2] {
        let (s1, c1) = q1.sin_cos();
        let (s12, c12) = (q1 + q2).sin_cos();
        [ARM_LENGTH * c1 + HAND_LENGTH * c12, ARM_LENGTH * s1 + HAND_LENGTH * s12]
    }

    fn begin(&mut self, state: [f64; 4], target: [f64; 2]) -> TimeStep {
        self.state = state;
        self.start = state;
        self.target = target;
        self.applied = [0.0; 2];
        self.steps = 0;
        self.running = true;
        self.update_outputs();
        TimeStep::first()
    }

    fn update_outputs(&mut self) {
        let [q1, q2, qd1, qd2] = self.state;
        self.finger = Self::fingertip(q1, q2);
        self.observation =
            [q1, q2, self.target[0] - self.finger[0], self.target[1] - self.finger[1], qd1, qd2];
    }

    /// One MuJoCo Euler step with joint torques `torque` (N m).
    fn advance(&mut self, torque: [f64; 2]) {
        let m = &self.model;
        let [q1, q2, qd1, qd2] = self.state;
        let (s2, c2) = q2.sin_cos();
        let [m11, m12, m22] = m.mass_matrix(c2);
        let h = m.coupling * s2;
        let bias = [-h * (2.0 * qd1 * qd2 + qd2 * qd2), h * qd1 * qd1];
        let smooth = [torque[0] - DAMPING * qd1 - bias[0], torque[1] - DAMPING * qd2 - bias[1]];
        let det = m11 * m22 - m12 * m12;
        let mut force = smooth;

        // Wrist limit: one soft constraint row while violated.
        let (violation, jacobian) = if q2 < -WRIST_LIMIT {
            (q2 + WRIST_LIMIT, 1.0)
        } else if q2 > WRIST_LIMIT {
            (WRIST_LIMIT - q2, -1.0)
        } else {
            (0.0, 0.0)
        };
        if violation < 0.0 {
            // Unconstrained wrist acceleration (M^-1 smooth)[1].
            let qacc2 = (m11 * smooth[1] - m12 * smooth[0]) / det;
            let minv22 = m11 / det;
            let d = impedance(violation);
            // solref (0.02, 1) with the time constant floored at 2 * timestep; dmax = 0.95.
            let time_constant = f64::max(0.02, 2.0 * TIMESTEP);
            let dmax = 0.95;
            let stiffness = 1.0 / (dmax * dmax * time_constant * time_constant);
            let damping = 2.0 / (dmax * time_constant);
            let aref = -damping * jacobian * qd2 - stiffness * d * violation;
            let regularizer = (1.0 - d) / d * m.invweight0[1];
            let jar = jacobian * qacc2 - aref;
            if jar < 0.0 {
                let f = -jar / (minv22 + regularizer);
                force[1] += jacobian * f;
            }
        }

        // Implicit damping: (M + dt diag(b)) qacc = force.
        let a11 = m11 + TIMESTEP * DAMPING;
        let a22 = m22 + TIMESTEP * DAMPING;
        let det_damped = a11 * a22 - m12 * m12;
        let qdd1 = (a22 * force[0] - m12 * force[1]) / det_damped;
        let qdd2 = (a11 * force[1] - m12 * force[0]) / det_damped;
        let qd1 = qd1 + TIMESTEP * qdd1;
        let qd2 = qd2 + TIMESTEP * qdd2;
        self.state = [q1 + TIMESTEP * qd1, q2 + TIMESTEP * qd2, qd1, qd2];
    }
}

impl Environment for Reacher {
    fn name(&self) -> &str {
        "reacher"
    }

    fn observation_spec(&self) -> ObservationSpec {
        ObservationSpec {
            names: vec![
                "shoulder [rad]".into(),
                "wrist [rad]".into(),
                "to_target_x [m]".into(),
                "to_target_y [m]".into(),
                "shoulder_velocity [rad/s]".into(),
                "wrist_velocity [rad/s]".into(),
            ],
        }
    }

    fn action_spec(&self) -> ActionSpec {
        ActionSpec {
            names: vec!["shoulder_motor [0.05 N m]".into(), "wrist_motor [0.05 N m]".into()],
            minimum: vec![-1.0, -1.0],
            maximum: vec![1.0, 1.0],
            discrete: None,
        }
    }

    fn control_period(&self) -> f64 {
        TIMESTEP
    }

    fn max_steps(&self) -> usize {
        self.config.max_steps
    }

    fn reset(&mut self, seed: u64) -> TimeStep {
        match self.config.start.clone() {
            ReacherStart::Fixed { qpos, target } => {
                self.begin([qpos[0], qpos[1], 0.0, 0.0], target)
            }
            ReacherStart::Random => {
                let mut rng = Rng::seed_from_u64(seed);
                let shoulder = rng.uniform_range(-PI, PI);
                let wrist = rng.uniform_range(-WRIST_LIMIT, WRIST_LIMIT);
                let angle = rng.uniform_range(0.0, 2.0 * PI);
                let radius = rng.uniform_range(0.05, 0.20);
                let target = [radius * angle.sin(), radius * angle.cos()];
                self.begin([shoulder, wrist, 0.0, 0.0], target)
            }
        }
    }

    fn step(&mut self, action: &[f64]) -> Result<TimeStep, EnvError> {
        if !self.running {
            return Err(EnvError::EpisodeOver { environment: "reacher".into() });
        }
        check_action("reacher", 2, action, self.steps)?;
        let u = [action[0].clamp(-1.0, 1.0), action[1].clamp(-1.0, 1.0)];
        self.applied = u;
        self.advance([GEAR * u[0], GEAR * u[1]]);
        self.steps += 1;
        self.update_outputs();
        let dx = self.target[0] - self.finger[0];
        let dy = self.target[1] - self.finger[1];
        let reach = self.config.target_radius + FINGER_RADIUS;
        let reached = dx * dx + dy * dy <= reach * reach;
        let mut reward = -1.0 - self.config.energy_cost * (u[0] * u[0] + u[1] * u[1]).sqrt();
        if reached {
            reward += 10.0;
        }
        let terminated = reached && self.config.end_on_reach;
        let step = TimeStep::after_action(reward, terminated, self.steps >= self.config.max_steps);
        if step.is_last() {
            self.running = false;
        }
        Ok(step)
    }

    fn observation(&self) -> &[f64] {
        &self.observation
    }
}

impl Recordable for Reacher {
    fn state_names(&self) -> Vec<String> {
        vec![
            "shoulder [rad]".into(),
            "wrist [rad]".into(),
            "shoulder_velocity [rad/s]".into(),
            "wrist_velocity [rad/s]".into(),
        ]
    }

    fn reset_to(&mut self, start_state: &serde_json::Value) -> Result<TimeStep, EnvError> {
        let example = r#"{"qpos": [0.0, 0.5], "qvel": [0.0, 0.0], "target": [0.1, 0.05]}"#;
        let qpos = json_array::<2>("reacher", start_state, "qpos", example)?;
        let qvel = json_array::<2>("reacher", start_state, "qvel", example)?;
        let target = json_array::<2>("reacher", start_state, "target", example)?;
        Ok(self.begin([qpos[0], qpos[1], qvel[0], qvel[1]], target))
    }

    fn start_state(&self) -> serde_json::Value {
        json!({
            "qpos": [self.start[0], self.start[1]],
            "qvel": [self.start[2], self.start[3]],
            "target": self.target,
        })
    }

    fn state(&self) -> &[f64] {
        &self.state
    }

    fn applied_action(&self) -> &[f64] {
        &self.applied
    }

    fn effector_position(&self) -> Option<[f64; 2]> {
        Some(self.finger)
    }

    /// `{"target": [x, y], "target_radius", "finger_radius", "arm_length", "hand_length",
    /// "wrist_limit"}` (m, rad).
    fn scene(&self) -> serde_json::Value {
        json!({
            "target": self.target,
            "target_radius": self.config.target_radius,
            "finger_radius": FINGER_RADIUS,
            "arm_length": ARM_LENGTH,
            "hand_length": HAND_LENGTH,
            "wrist_limit": WRIST_LIMIT,
        })
    }

    fn steps_taken(&self) -> usize {
        self.steps
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    /// Mass properties computed from the geometry agree with the values in
    /// shared/notes/reacher-physics.md (read there from MuJoCo 4.0.1's compiled model).
    #[test]
    fn mass_properties_match_mujoco_model() {
        let m = ArmModel::reacher();
        assert_relative_eq!(m.i1, 2.14110011e-4, max_relative = 1e-8);
        assert_relative_eq!(m.m2, 0.0397935069, max_relative = 1e-8);
        assert_relative_eq!(m.c2, 0.0573684211, max_relative = 1e-8);
        assert_relative_eq!(m.i2, 1.88673583e-4, max_relative = 1e-8);
        assert_relative_eq!(m.coupling, 2.73946879e-4, max_relative = 1e-8);
        assert_relative_eq!(m.m11_constant, 9.75810094e-4, max_relative = 1e-8);
        assert_relative_eq!(m.invweight0[0], 2568.2114, max_relative = 1e-7);
        assert_relative_eq!(m.invweight0[1], 20740.5487, max_relative = 1e-7);
    }

    /// solimp (0.9, 0.95, 0.001, 0.5, 2): d = 0.9 at zero violation, 0.925 at the midpoint
    /// 0.0005, 0.95 from the width 0.001 on.
    #[test]
    fn impedance_endpoints() {
        assert_relative_eq!(impedance(0.0), 0.9);
        assert_relative_eq!(impedance(-0.0005), 0.925, epsilon = 1e-15);
        assert_relative_eq!(impedance(-0.001), 0.95);
        assert_relative_eq!(impedance(-0.3), 0.95);
    }
}
