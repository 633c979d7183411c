//! A conformance check every [`Environment`] must pass (after dm_env's
//! `EnvironmentTestMixin`). A real robot's implementation can run it too, on a short episode.

use crate::env::{Recordable, StepType};
use crate::error::EnvError;
use ibo_core::Rng;

/// Random actions spanning 1.5 times the spec's range (so that some are out of spec), plus the
/// infinities once each, drawn from `Rng::seed_from_u64(seed)`.
fn action_sequence(env: &dyn Recordable, seed: u64, steps: usize) -> Vec<Vec<f64>> {
    let spec = env.action_spec();
    let mut rng = Rng::seed_from_u64(seed);
    (0..steps)
        .map(|k| {
            spec.minimum
                .iter()
                .zip(&spec.maximum)
                .map(|(lo, hi)| match k {
                    3 => f64::INFINITY,
                    4 => f64::NEG_INFINITY,
                    _ => {
                        let half = 0.75 * (hi - lo);
                        rng.uniform_range(0.5 * (lo + hi) - half, 0.5 * (lo + hi) + half)
                    }
                })
                .collect()
        })
        .collect()
}

/// What the environment must apply for `action`: clipped to the spec, and rounded when discrete.
fn expected_applied(env: &dyn Recordable, action: &[f64]) -> Vec<f64> {
    let spec = env.action_spec();
    action
        .iter()
        .zip(spec.minimum.iter().zip(&spec.maximum))
        .map(|(a, (lo, hi))| {
            let clipped = a.clamp(*lo, *hi);
            match spec.discrete {
                Some(_) => (clipped - lo).round() + lo,
                None => clipped,
            }
        })
        .collect()
}

#[derive(Debug, PartialEq)]
struct Episode {
    observations: Vec<Vec<f64>>,
    rewards: Vec<f64>,
    step_types: Vec<StepType>,
}

fn run(env: &mut dyn Recordable, actions: &[Vec<f64>]) -> Result<Episode, String> {
    let obs_dim = env.observation_spec().dimension();
    let state_dim = env.state_names().len();
    let mut episode = Episode {
        observations: vec![env.observation().to_vec()],
        rewards: vec![],
        step_types: vec![],
    };
    for (k, action) in actions.iter().enumerate() {
        let ts = env.step(action).map_err(|e| format!("step {k}: {e}"))?;
        if env.observation().len() != obs_dim || env.state().len() != state_dim {
            return Err(format!("step {k}: observation/state length differs from the spec"));
        }
        if env.observation().iter().chain(env.state()).any(|v| !v.is_finite()) {
            return Err(format!("step {k}: non-finite observation or state"));
        }
        let expected = expected_applied(env, action);
        if env.applied_action() != expected.as_slice() {
            return Err(format!(
                "step {k}: action {action:?} applied as {:?}, expected the clipped {expected:?}",
                env.applied_action()
            ));
        }
        if ts.step_type == StepType::First {
            return Err(format!("step {k}: step returned First"));
        }
        if ts.discount < 0.5 && ts.step_type != StepType::Last {
            return Err(format!("step {k}: discount 0 on a step that is not Last"));
        }
        if env.steps_taken() != k + 1 {
            return Err(format!("step {k}: steps_taken() is {}", env.steps_taken()));
        }
        episode.observations.push(env.observation().to_vec());
        episode.rewards.push(ts.reward);
        episode.step_types.push(ts.step_type);
        if ts.is_last() {
            return Ok(episode);
        }
    }
    Ok(episode)
}

/// Runs the checks on `env` with episodes seeded by `seed`; `Err` says which one failed.
///
/// 1. `reset(seed)` twice with the same actions gives bit-identical observations and rewards,
///    and `reset_to(start_state())` replays the same episode.
/// 2. Observations and states have the spec's length and are finite; `reset` returns `First`.
/// 3. Every applied action equals the action clipped to the spec (rounded when discrete),
///    including infinite and out-of-spec actions.
/// 4. The episode ends with `Last` within `max_steps()`; discount 0 only on `Last`; rewards
///    sum to the trace's return; `step` after `Last` fails with `EpisodeOver`.
/// 5. A wrong-length action and a NaN action fail with their errors and change nothing.
pub fn check(env: &mut dyn Recordable, seed: u64) -> Result<(), String> {
    let max_steps = env.max_steps();
    let actions = action_sequence(env, seed, max_steps + 1);

    let first = env.reset(seed);
    if first.step_type != StepType::First {
        return Err("reset did not return First".into());
    }
    if env.observation().len() != env.observation_spec().dimension() {
        return Err("observation length differs from observation_spec".into());
    }
    if env.applied_action().len() != env.action_spec().dimension() {
        return Err("applied_action length differs from action_spec".into());
    }
    let start = env.start_state();
    let a = run(env, &actions)?;

    // 4. termination and no steps after Last.
    if a.step_types.last() != Some(&StepType::Last) || a.rewards.len() > max_steps {
        return Err(format!("episode did not end with Last within {max_steps} steps"));
    }
    match env.step(&actions[0]) {
        Err(EnvError::EpisodeOver { .. }) => {}
        other => return Err(format!("step after Last returned {other:?}, not EpisodeOver")),
    }

    // 1. determinism, seeded and from the recorded start state.
    env.reset(seed);
    let b = run(env, &actions)?;
    if !bit_equal(&a, &b) {
        return Err("same seed and actions gave a different episode".into());
    }
    env.reset_to(&start).map_err(|e| format!("reset_to(start_state()): {e}"))?;
    let c = run(env, &actions)?;
    if !bit_equal(&a, &c) {
        return Err("reset_to(start_state()) did not replay the seeded episode".into());
    }

    // Rewards sum to the replay trace's return.
    let trace = crate::env::replay(env, &start, &actions).map_err(|e| e.to_string())?;
    let sum: f64 = a.rewards.iter().sum();
    if (trace.episode_return - sum).abs() > 1e-9 * (1.0 + sum.abs())
        || trace.steps.len() != a.rewards.len()
    {
        return Err("trace return or length differs from the stepped episode".into());
    }

    // 5. bad actions.
    env.reset(seed);
    let dim = env.action_spec().dimension();
    let before = env.state().to_vec();
    match env.step(&vec![0.0; dim + 1]) {
        Err(EnvError::ActionDimension { .. }) => {}
        other => return Err(format!("wrong-length action returned {other:?}")),
    }
    match env.step(&vec![f64::NAN; dim]) {
        Err(EnvError::NanAction { .. }) => {}
        other => return Err(format!("NaN action returned {other:?}")),
    }
    if env.state() != before.as_slice() || env.steps_taken() != 0 {
        return Err("a rejected action changed the state".into());
    }
    Ok(())
}

fn bit_equal(a: &Episode, b: &Episode) -> bool {
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    a.step_types == b.step_types
        && bits(&a.rewards) == bits(&b.rewards)
        && a.observations.len() == b.observations.len()
        && a.observations.iter().zip(&b.observations).all(|(x, y)| bits(x) == bits(y))
}
