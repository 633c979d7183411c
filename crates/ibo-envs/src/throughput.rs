//! Environment steps per second, for `ibo bench`.

use std::time::Instant;

use crate::error::EnvError;
use crate::task::task;
use ibo_core::Rng;

/// Steps per second of task `name`'s environment on one thread: `steps` calls of `step` with a
/// fixed table of 256 pseudo-random actions (10% beyond the spec so clipping is exercised),
/// resetting whenever an episode ends; the reset time is included. No allocation per step.
/// Returns 0.0 for an unknown name (use [`throughput_checked`] for the error).
pub fn throughput(name: &str, steps: usize) -> f64 {
    throughput_checked(name, steps).unwrap_or(0.0)
}

/// Like [`throughput`], with an error for an unknown task name or a zero step count.
pub fn throughput_checked(name: &str, steps: usize) -> Result<f64, EnvError> {
    if steps == 0 {
        return Err(EnvError::InvalidConfig("throughput needs steps >= 1".into()));
    }
    let mut env = task(name)?.environment()?;
    let spec = env.action_spec();
    let dim = spec.dimension();
    let mut rng = Rng::seed_from_u64(0x7468_726f);
    let table: Vec<f64> = (0..256)
        .flat_map(|_| {
            spec.minimum
                .iter()
                .zip(&spec.maximum)
                .map(|(lo, hi)| {
                    let pad = 0.1 * (hi - lo);
                    rng.uniform_range(lo - pad, hi + pad)
                })
                .collect::<Vec<_>>()
        })
        .collect();
    let mut episode = 0u64;
    env.reset(episode);
    let start = Instant::now();
    for k in 0..steps {
        let row = (k & 255) * dim;
        let time_step = env.step(&table[row..row + dim])?;
        if time_step.is_last() {
            episode += 1;
            env.reset(episode);
        }
    }
    let seconds = start.elapsed().as_secs_f64();
    Ok(steps as f64 / seconds.max(1e-9))
}
