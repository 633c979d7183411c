//! Finds a task's reference solution x_ref by the cross-entropy method and, with `--write`,
//! stores it in `crates/ibo-envs/tasks/NAME.json`.
//!
//! ```text
//! cargo run --release -p ibo-envs --example find_reference -- cartpole --write
//! ```
//!
//! Candidates are scored by the mean return over `ROBUSTNESS_SEEDS` evaluation seeds (one for
//! deterministic tasks), so that x_ref does well from any start, not just one. The claimed score
//! is then `evaluate(x_ref, seed 0)` under the task's own evaluation mode.

use ibo_core::Rng;
use ibo_envs::{task, Task};

const POPULATION: usize = 64;
const ELITES: usize = 8;
const ITERATIONS: usize = 60;

fn robustness_seeds(task: &Task) -> u64 {
    if task.name().starts_with("cartpole") {
        20
    } else {
        1
    }
}

/// The search's objective: the return, plus (for the sparse reaching tasks) a shaping term of
/// -1000 per metre of the closest approach to the target when it was not reached. The shaping
/// only guides this offline search; the claimed score is the task's own return.
fn score(task: &Task, theta: &[f64], seeds: u64) -> f64 {
    let mut total = 0.0;
    for seed in 0..seeds {
        let rollout = task.evaluate(theta, seed).expect("theta is valid");
        total += rollout.episode_return;
        let trace = &rollout.trace;
        let target = trace.scene.get("target").or_else(|| trace.scene.get("goal"));
        if let Some(target) = target.and_then(|t| t.as_array()) {
            let (tx, ty) = (target[0].as_f64().unwrap_or(0.0), target[1].as_f64().unwrap_or(0.0));
            let reached = trace.terminated && trace.steps.last().is_some_and(|s| s.reward > 0.0);
            if !reached {
                let closest = trace
                    .steps
                    .iter()
                    .filter_map(|s| s.effector)
                    .map(|[x, y]| (x - tx).hypot(y - ty))
                    .fold(f64::INFINITY, f64::min);
                total -= 1000.0 * closest;
            }
        }
    }
    total / seeds as f64
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let Some(name) = args.first() else {
        eprintln!("usage: find_reference NAME [--write]   (NAME: cartpole, reacher, panda)");
        std::process::exit(2);
    };
    let write = args.iter().any(|a| a == "--write");
    let task = match task(name) {
        Ok(t) => t,
        Err(e) => {
            eprintln!("{e}");
            std::process::exit(2);
        }
    };
    let bounds = task.parameter_bounds();
    let d = bounds.len();
    let seeds = robustness_seeds(&task);
    let mut rng = Rng::seed_from_u64(2024);
    let mut mean: Vec<f64> = bounds.iter().map(|(_, lo, hi)| 0.5 * (lo + hi)).collect();
    let mut std: Vec<f64> = bounds.iter().map(|(_, lo, hi)| 0.25 * (hi - lo)).collect();
    let mut best = (f64::NEG_INFINITY, mean.clone());
    for iteration in 0..ITERATIONS {
        let mut scored: Vec<(f64, Vec<f64>)> = (0..POPULATION)
            .map(|_| {
                let theta: Vec<f64> = (0..d)
                    .map(|i| (mean[i] + std[i] * rng.normal()).clamp(bounds[i].1, bounds[i].2))
                    .collect();
                (score(&task, &theta, seeds), theta)
            })
            .collect();
        scored.sort_by(|a, b| b.0.total_cmp(&a.0));
        if scored[0].0 > best.0 {
            best = scored[0].clone();
        }
        for i in 0..d {
            let values: Vec<f64> = scored[..ELITES].iter().map(|(_, t)| t[i]).collect();
            mean[i] = values.iter().sum::<f64>() / ELITES as f64;
            let var = values.iter().map(|v| (v - mean[i]).powi(2)).sum::<f64>() / ELITES as f64;
            // A floor on the spread keeps the search from collapsing early.
            std[i] = var.sqrt().max(0.01 * (bounds[i].2 - bounds[i].1));
        }
        eprintln!(
            "iteration {iteration:2}: best {:.3}, elite mean {:.3}",
            best.0,
            scored[ELITES - 1].0
        );
    }
    // Round to 4 decimals so the JSON stays readable; rescore after rounding.
    let x_ref: Vec<f64> = best.1.iter().map(|v| (v * 1e4).round() / 1e4).collect();
    let claimed = task.evaluate(&x_ref, 0).expect("x_ref is valid").episode_return;
    let robust =
        (0..100).map(|s| task.episode_return(&x_ref, s).expect("valid")).sum::<f64>() / 100.0;
    println!("x_ref = {x_ref:?}");
    println!("score (evaluate with seed 0) = {claimed}");
    println!("mean over 100 seeds = {robust}");
    if write {
        let path = format!("{}/tasks/{name}.json", env!("CARGO_MANIFEST_DIR"));
        let mut config = task.config().clone();
        config.reference.parameters = x_ref;
        config.reference.score = claimed;
        config.reference.seed = 0;
        let json = serde_json::to_string_pretty(&config).expect("config serializes");
        std::fs::write(&path, json + "\n").expect("task file is writable");
        println!("wrote {path}");
    }
}
