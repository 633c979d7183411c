//! `ibo bench`: the performance figures of the issue tracker's targets, printed, never asserted.
//!
//! 1. Time of one `ask()` (hyperparameter refit warm-started from the previous fit, plus
//!    acquisition maximization, default settings) at n random observations in d dimensions,
//!    median and p90 over repeated asks, on one thread.
//! 2. Final simple regret after 100 evaluations (10 quasi-random + 90 BO) on benchmark
//!    functions over several seeds.

use crate::progress::Progress;
use anyhow::Result;
use clap::Args;
use ibo_core::functions::by_name;
use ibo_core::objective::FunctionObjective;
use ibo_core::{Direction, Optimizer, OptimizerConfig, Rng, Space};
use ibo_interactive::decision_maker::NoDecisionMaker;
use ibo_interactive::{InteractiveOptimizer, SessionConfig};
use std::time::Instant;

#[derive(Args, Debug)]
pub struct BenchArgs {
    /// Timed asks per (n, d) cell.
    #[arg(long, default_value_t = 10)]
    pub repeats: usize,
    /// Seeds per regret benchmark.
    #[arg(long, default_value_t = 10)]
    pub seeds: u64,
    /// Evaluations per regret run.
    #[arg(long, default_value_t = 100)]
    pub budget: usize,
    /// Only the ask-time table.
    #[arg(long)]
    pub skip_regret: bool,
    /// Only the regret table.
    #[arg(long)]
    pub skip_timing: bool,
    /// Skip the environment throughput table.
    #[arg(long)]
    pub skip_env: bool,
}

/// The quasi-random initial design of the regret table's runs.
const BENCH_INITIAL_POINTS: usize = 10;

fn quantile(sorted: &[f64], q: f64) -> f64 {
    let pos = q * (sorted.len() - 1) as f64;
    let lo = pos.floor() as usize;
    let hi = pos.ceil() as usize;
    sorted[lo] + (pos - lo as f64) * (sorted[hi] - sorted[lo])
}

/// Median and p90 seconds of `repeats` asks at `n` observations in `d` dimensions: the
/// optimizer is fed `n - repeats` random observations of Levy-d, asked once (the cold fit,
/// not timed), then each timed ask follows one more told observation, as in a running loop.
fn time_asks(n: usize, d: usize, repeats: usize) -> Result<(f64, f64)> {
    let f = by_name("levy", Some(d))?;
    let space = Space::from_bounds(&f.bounds())?;
    let mut config = OptimizerConfig::new(space.clone());
    config.direction = Direction::Minimize;
    let mut opt = Optimizer::new(config)?;
    let mut rng = Rng::seed_from_u64((n * 1000 + d) as u64);
    let random_point = |rng: &mut Rng| -> Vec<f64> {
        space.parameters().iter().map(|p| rng.uniform_range(p.lower, p.upper)).collect()
    };
    for _ in 0..n - repeats {
        let x = random_point(&mut rng);
        opt.tell(&x, f.value(&x))?;
    }
    // The asked points are not evaluated (random points are told instead): each is abandoned,
    // so that no point stays pending and every ask is that of a sequential loop.
    let asked = opt.ask()?;
    opt.abandon(&asked)?;
    let mut times = Vec::with_capacity(repeats);
    for _ in 0..repeats {
        let x = random_point(&mut rng);
        opt.tell(&x, f.value(&x))?;
        let start = Instant::now();
        let asked = opt.ask()?;
        times.push(start.elapsed().as_secs_f64());
        opt.abandon(&asked)?;
    }
    times.sort_by(f64::total_cmp);
    Ok((quantile(&times, 0.5), quantile(&times, 0.9)))
}

/// Simple regret `f(best) - f*` after `budget` evaluations for one seed.
fn regret(
    name: &str,
    dim: Option<usize>,
    bounds: Option<(f64, f64)>,
    budget: usize,
    seed: u64,
) -> Result<f64> {
    let f = by_name(name, dim)?;
    let space = match bounds {
        Some((lo, hi)) => Space::from_bounds(&vec![(lo, hi); f.dim()])?,
        None => Space::from_bounds(&f.bounds())?,
    };
    let mut config = OptimizerConfig::new(space);
    config.direction = Direction::Minimize;
    config.initial_points = BENCH_INITIAL_POINTS;
    config.seed = seed;
    let minimum = f.minimum();
    let mut session = InteractiveOptimizer::new(SessionConfig::library_default(config))?;
    let mut objective = FunctionObjective(f);
    ibo_interactive::run(&mut session, &mut objective, &mut NoDecisionMaker, budget, &mut [])?;
    Ok(session.optimizer().best().map(|o| o.y).unwrap_or(f64::INFINITY) - minimum)
}

/// Peer figures measured on this 2-core machine (shared/notes/reacher-physics.md and the issue
/// tracker): Gymnasium CartPole-v1 106-161 thousand steps/s, dm_control reacher `env.step`
/// 14-22 thousand, MuJoCo's C loop `mj_step(m, d, n)` 313-401 thousand.
fn environment_throughput() -> Result<()> {
    println!();
    println!("Environment throughput (steps per second, one thread, pseudo-random actions):");
    println!("{:<10} {:>14}   peer on this machine", "task", "steps/s");
    let peers = [
        ("cartpole", "Gymnasium CartPole-v1: 106-161 thousand"),
        ("reacher", "dm_control 14-22 thousand; MuJoCo C loop 313-401 thousand"),
        ("panda", "(simulated here; 50 servo cycles of 1 ms per step)"),
    ];
    for (name, peer) in peers {
        let steps = if name == "panda" { 200_000 } else { 5_000_000 };
        let rate = ibo_envs::throughput_checked(name, steps)?;
        println!("{name:<10} {:>14.3e}   {peer}", rate);
    }
    Ok(())
}

pub fn run(args: BenchArgs) -> Result<()> {
    if args.repeats == 0 || args.seeds == 0 {
        anyhow::bail!("--repeats and --seeds must each be at least 1");
    }
    if !args.skip_regret && args.budget <= BENCH_INITIAL_POINTS {
        anyhow::bail!(
            "--budget must exceed the {BENCH_INITIAL_POINTS} initial points of the regret table \
             (got {}); or pass --skip-regret",
            args.budget
        );
    }
    println!("ibo bench (one thread; release build recommended: cargo run --release -p ibo-cli -- bench)");
    if !args.skip_env {
        environment_throughput()?;
    }
    if !args.skip_timing {
        println!();
        println!("One ask (warm-started refit + acquisition maximization, defaults), Levy-d data:");
        println!("{:>6} {:>4} {:>12} {:>12}", "n", "d", "median ms", "p90 ms");
        for &n in &[50usize, 100, 200, 500] {
            for &d in &[2usize, 6, 15] {
                let (median, p90) = time_asks(n, d, args.repeats.max(1))?;
                println!("{n:>6} {d:>4} {:>12.2} {:>12.2}", median * 1e3, p90 * 1e3);
            }
        }
    }
    if !args.skip_regret {
        println!();
        println!(
            "Simple regret after {} evaluations ({BENCH_INITIAL_POINTS} initial + {} BO), {}:",
            args.budget,
            args.budget - BENCH_INITIAL_POINTS,
            crate::count(args.seeds as usize, "seed", "seeds")
        );
        println!(
            "{:<28} {:>12} {:>12} {:>12} {:>10}",
            "function", "median", "mean", "worst", "seconds"
        );
        // (label, function, dimension, box per coordinate)
        type Case<'a> = (&'a str, &'a str, Option<usize>, Option<(f64, f64)>);
        let cases: [Case; 4] = [
            ("branin", "branin", None, None),
            ("hartmann6", "hartmann6", None, None),
            ("ackley-10 on [-5,10]^10", "ackley", Some(10), Some((-5.0, 10.0))),
            ("rosenbrock-15 on [-5,10]^15", "rosenbrock", Some(15), Some((-5.0, 10.0))),
        ];
        let progress = Progress::new(cases.len() as u64 * args.seeds, "runs");
        for (label, name, dim, bounds) in cases {
            let start = Instant::now();
            let mut regrets = Vec::new();
            for seed in 0..args.seeds {
                regrets.push(regret(name, dim, bounds, args.budget, seed)?);
                progress.step(|| label.to_string());
            }
            regrets.sort_by(f64::total_cmp);
            let mean = regrets.iter().sum::<f64>() / regrets.len() as f64;
            progress.suspend(|| {
                println!(
                    "{label:<28} {:>12.3e} {:>12.3e} {:>12.3e} {:>10.1}",
                    quantile(&regrets, 0.5),
                    mean,
                    regrets[regrets.len() - 1],
                    start.elapsed().as_secs_f64()
                )
            });
        }
        progress.finish();
    }
    Ok(())
}
