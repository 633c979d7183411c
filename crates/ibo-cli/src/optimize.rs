//! `ibo optimize`: runs the ask/tell optimizer against a benchmark function or an external
//! command speaking JSON lines, printing one line (or JSON object) per evaluation.

use crate::external::ExternalObjective;
use anyhow::{bail, Context, Result};
use clap::Args;
use ibo_core::functions::{by_name, TestFunction};
use ibo_core::{Acquisition, Direction, Kernel, Optimizer, OptimizerConfig, Space};
use serde_json::json;
use std::io::Write;
use std::time::{Duration, Instant};

#[derive(Args, Debug)]
pub struct OptimizeArgs {
    /// Benchmark function to minimize (branin, hartmann3, hartmann6, ackley, rosenbrock, levy,
    /// sphere, styblinski-tang, rastrigin).
    #[arg(long, conflicts_with = "objective_cmd", required_unless_present = "objective_cmd")]
    pub function: Option<String>,
    /// Dimension for functions defined in any dimension.
    #[arg(long)]
    pub dim: Option<usize>,
    /// External objective: a shell command that reads {"x": [..]} lines on stdin and answers
    /// {"y": value} or {"error": "message"} lines on stdout. Needs --bounds.
    #[arg(long)]
    pub objective_cmd: Option<String>,
    /// Seconds to wait for each answer of the objective command.
    #[arg(long, default_value_t = 60.0)]
    pub objective_timeout: f64,
    /// Box bounds "lo:hi,lo:hi,..." (overrides a benchmark function's default box).
    #[arg(long, allow_hyphen_values = true)]
    pub bounds: Option<String>,
    /// Number of evaluations.
    #[arg(long, default_value_t = 100, allow_negative_numbers = true)]
    pub budget: i64,
    /// Quasi-random initial points before the GP takes over.
    #[arg(long, default_value_t = 10)]
    pub init: usize,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// ei | log-ei | pi | ucb.
    #[arg(long, default_value = "log-ei")]
    pub acquisition: String,
    /// Margin kappa of EI, log-EI and PI (eqs. 5-6).
    #[arg(long, default_value_t = 0.0)]
    pub kappa: f64,
    /// Weight lambda of UCB (eq. 7).
    #[arg(long, default_value_t = 2.0)]
    pub lambda: f64,
    /// matern12 | matern32 | matern52 | se.
    #[arg(long, default_value = "matern32")]
    pub kernel: String,
    /// Candidates per ask.
    #[arg(long, default_value_t = 1024)]
    pub candidates: usize,
    /// Candidates polished by L-BFGS per ask (0: pure sampling, the paper's scheme).
    #[arg(long, default_value_t = 4)]
    pub polish_starts: usize,
    /// L-BFGS iterations per polished candidate.
    #[arg(long, default_value_t = 20)]
    pub polish_iterations: usize,
    /// Maximize (default for external objectives).
    #[arg(long, conflicts_with = "minimize")]
    pub maximize: bool,
    /// Minimize (default for benchmark functions).
    #[arg(long)]
    pub minimize: bool,
    /// One JSON object per evaluation on stdout, then a summary object.
    #[arg(long)]
    pub json: bool,
}

enum Objective {
    Function(Box<dyn TestFunction>),
    External(ExternalObjective),
}

/// Builds the optimizer configuration and the objective from the arguments.
fn setup(args: &OptimizeArgs) -> Result<(OptimizerConfig, Objective)> {
    if args.budget <= 0 {
        bail!("--budget must be a positive number of evaluations, got {}", args.budget);
    }
    let (space, objective, default_direction) = match (&args.function, &args.objective_cmd) {
        (Some(name), _) => {
            let f = by_name(name, args.dim)?;
            let space = match &args.bounds {
                Some(b) => {
                    let s = Space::parse_bounds(b)?;
                    if s.dim() != f.dim() {
                        bail!(
                            "--bounds gives {} ranges but {} has {} dimensions (use --dim to change it)",
                            s.dim(),
                            f.name(),
                            f.dim()
                        );
                    }
                    s
                }
                None => Space::from_bounds(&f.bounds())?,
            };
            (space, Objective::Function(f), Direction::Minimize)
        }
        (None, Some(cmd)) => {
            let bounds = args.bounds.as_ref().context(
                "--objective-cmd needs --bounds \"lo:hi,lo:hi,...\" with one range per parameter",
            )?;
            let space = Space::parse_bounds(bounds)?;
            if !(args.objective_timeout.is_finite() && args.objective_timeout > 0.0) {
                bail!("--objective-timeout must be a positive number of seconds");
            }
            let ext =
                ExternalObjective::spawn(cmd, Duration::from_secs_f64(args.objective_timeout))?;
            (space, Objective::External(ext), Direction::Maximize)
        }
        (None, None) => bail!("give --function NAME or --objective-cmd CMD"),
    };
    let mut config = OptimizerConfig::new(space);
    config.direction = if args.maximize {
        Direction::Maximize
    } else if args.minimize {
        Direction::Minimize
    } else {
        default_direction
    };
    config.kernel = args.kernel.parse::<Kernel>()?;
    config.acquisition = Acquisition::from_name(&args.acquisition, args.kappa, args.lambda)?;
    config.initial_points = args.init;
    config.candidates = args.candidates;
    config.polish_starts = args.polish_starts;
    config.polish_iterations = args.polish_iterations;
    config.seed = args.seed;
    Ok((config, objective))
}

pub fn run(args: OptimizeArgs) -> Result<()> {
    let (config, mut objective) = setup(&args)?;
    let budget = args.budget as usize;
    let mut optimizer = Optimizer::new(config)?;
    let stdout = std::io::stdout();
    let mut out = stdout.lock();
    for iteration in 1..=budget {
        let source = if optimizer.in_initial_design() { "init" } else { "bo" };
        let start = Instant::now();
        let x = optimizer.ask()?;
        let ask_seconds = start.elapsed().as_secs_f64();
        let y = match &mut objective {
            Objective::Function(f) => f.value(&x),
            Objective::External(ext) => {
                let mut extra = serde_json::Map::new();
                extra.insert("iteration".into(), json!(iteration));
                ext.evaluate(&x, &extra)
                    .with_context(|| format!("evaluation {iteration} of the objective command"))?
            }
        };
        optimizer.tell(&x, y)?;
        let best_y = optimizer.best().map(|o| o.y).unwrap_or(y);
        if args.json {
            let line = json!({
                "iteration": iteration, "x": x, "y": y, "best_y": best_y,
                "ask_seconds": ask_seconds, "source": source,
            });
            writeln!(out, "{line}")?;
        } else {
            writeln!(
                out,
                "[{iteration:>4}/{budget}] {source:<4} y = {y:<14.6e} best = {best_y:<14.6e} ask {:.1} ms",
                ask_seconds * 1e3
            )?;
        }
        out.flush()?;
    }
    let best = optimizer.best().context("no evaluations were made")?;
    if args.json {
        writeln!(out, "{}", json!({"summary": true, "best_x": best.x, "best_y": best.y}))?;
    } else {
        let names: Vec<String> = optimizer
            .space()
            .parameters()
            .iter()
            .zip(&best.x)
            .map(|(p, v)| format!("{} = {v:.6}", p.name))
            .collect();
        writeln!(out, "best value {:.6e} at {}", best.y, names.join(", "))?;
    }
    if let Objective::External(ext) = objective {
        ext.close()?;
    }
    Ok(())
}
