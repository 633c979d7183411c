//! `ibo env`: one episode of an environment task, or a replay of given actions, for looking at
//! a policy and for comparing the simulators with other implementations.

use anyhow::{bail, Context, Result};
use clap::Args;
use ibo_core::Rng;
use ibo_envs::Task;
use serde_json::{json, Value};
use std::path::PathBuf;

#[derive(Args, Debug)]
pub struct EnvArgs {
    /// cartpole | reacher | panda | cartpole-halton | reacher-near | panda-cartesian.
    #[arg(value_parser = crate::choices::Choice::<crate::choices::TaskArg>::new("task"))]
    pub name: crate::choices::TaskArg,
    /// Policy parameters: a JSON file holding an array of numbers (or {"x": [..]}).
    #[arg(long, conflicts_with_all = ["random", "reference", "actions"])]
    pub params: Option<PathBuf>,
    /// Uniformly random parameters inside the task's bounds (drawn from --seed).
    #[arg(long, conflicts_with_all = ["reference", "actions"])]
    pub random: bool,
    /// The task's shipped reference solution x_ref.
    #[arg(long, conflicts_with = "actions")]
    pub reference: bool,
    /// Replay an action sequence instead: a JSON file holding an array of action vectors.
    #[arg(long)]
    pub actions: Option<PathBuf>,
    /// Start state for --actions (JSON; CartPole {"state": [x, x_dot, theta, theta_dot]},
    /// Reacher {"qpos", "qvel", "target"}, Panda {"position", "velocity"}).
    #[arg(long, requires = "actions")]
    pub state: Option<PathBuf>,
    /// Seed of the episode's start state (and of --random).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Print the whole trace as JSON.
    #[arg(long)]
    pub json: bool,
}

fn read_json(path: &PathBuf) -> Result<Value> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    serde_json::from_str(&text).with_context(|| format!("{} is not valid JSON", path.display()))
}

fn numbers(value: &Value, what: &str) -> Result<Vec<f64>> {
    let array =
        value.as_array().with_context(|| format!("{what} must be a JSON array of numbers"))?;
    array
        .iter()
        .enumerate()
        .map(|(i, v)| v.as_f64().with_context(|| format!("{what}[{i}] is not a number: {v}")))
        .collect()
}

fn parameters(args: &EnvArgs, task: &Task) -> Result<Vec<f64>> {
    if let Some(path) = &args.params {
        let value = read_json(path)?;
        let value = value.get("x").cloned().unwrap_or(value);
        return numbers(&value, "the parameters");
    }
    if args.random {
        let mut rng = Rng::seed_from_u64(args.seed);
        return Ok(task
            .space()
            .parameters()
            .iter()
            .map(|p| rng.uniform_range(p.lower, p.upper))
            .collect());
    }
    if args.reference {
        return Ok(task.x_ref().to_vec());
    }
    bail!("give --params FILE, --random, --reference, or --actions FILE")
}

pub fn run(args: EnvArgs) -> Result<()> {
    let task = ibo_envs::TaskName::from(args.name).task();
    if let Some(path) = &args.actions {
        let actions: Vec<Vec<f64>> = match read_json(path)? {
            Value::Array(rows) => rows
                .iter()
                .enumerate()
                .map(|(i, row)| numbers(row, &format!("action {i}")))
                .collect::<Result<_>>()?,
            _ => bail!("{} must hold a JSON array of action vectors", path.display()),
        };
        let state = match &args.state {
            Some(p) => read_json(p)?,
            None => {
                let mut env = task.environment()?;
                env.reset(args.seed);
                env.start_state()
            }
        };
        let trace = task.replay(&state, &actions)?;
        if args.json {
            println!("{}", serde_json::to_string(&trace)?);
        } else {
            println!("return {:.6} over {} steps", trace.episode_return, trace.steps.len());
        }
        return Ok(());
    }
    let theta = parameters(&args, &task)?;
    let rollout = task.evaluate(&theta, args.seed)?;
    if args.json {
        let out = json!({
            "task": task.name(), "seed": args.seed, "parameters": theta,
            "return": rollout.episode_return, "episode_returns": rollout.episode_returns,
            "trace": rollout.trace,
        });
        println!("{out}");
    } else {
        println!(
            "{}: return {:.6} ({} steps{})",
            task.name(),
            rollout.episode_return,
            rollout.trace.steps.len(),
            if rollout.trace.terminated { ", terminated" } else { "" }
        );
    }
    Ok(())
}
