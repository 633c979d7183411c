//! `ibo optimize`: runs the ask/tell optimizer against a benchmark function or an external
//! command speaking JSON lines, printing one line (or JSON object) per evaluation.
//!
//! `--mode baseline` (the default) runs the plain optimizer. The interactive modes run
//! Algorithm 1 through [`InteractiveOptimizer`] with a [`SimulatedDecisionMaker`] whose
//! reference point is the function's known minimizer (or `--dm-ref`); every line says where
//! its point came from: `init`, `bo` or `dm`.

use crate::external::ExternalObjective;
use anyhow::{bail, Context, Result};
use clap::Args;
use ibo_core::functions::{by_name, TestFunction};
use ibo_core::{Acquisition, Direction, Kernel, Optimizer, OptimizerConfig, Space};
use ibo_interactive::decision_maker::{DEFAULT_DIMS, DEFAULT_NOISE_SD, DEFAULT_STEP};
use ibo_interactive::metric::{DEFAULT_EPSILON, DEFAULT_EVERY, DEFAULT_THRESHOLD, DEFAULT_WINDOW};
use ibo_interactive::proposal::DEFAULT_PREFERENCE_VARIANCE;
use ibo_interactive::{
    DecisionMaker, Feedback, InteractiveOptimizer, MetricConfig, Mode, ProposalConfig,
    SessionConfig, SimulatedDecisionMaker, Source,
};
use serde_json::json;
use std::io::Write;
use std::time::{Duration, Instant};

#[derive(Args, Debug)]
pub struct OptimizeArgs {
    /// Benchmark function to minimize (branin, hartmann3, hartmann6, ackley, rosenbrock, levy,
    /// sphere, styblinski-tang, rastrigin).
    #[arg(
        long,
        conflicts_with = "objective_cmd",
        required_unless_present_any = ["objective_cmd", "env"]
    )]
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
    /// Extra candidates per ask around the best observations (0: candidates only from the
    /// sampler, the paper's scheme).
    #[arg(long, default_value_t = 256)]
    pub local_candidates: usize,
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
    #[command(flatten)]
    pub interactive: InteractiveArgs,
    #[command(flatten)]
    pub remote: crate::ros2::RemoteArgs,
}

/// The interactive settings of Algorithm 1 and the simulated decision maker (shared by
/// `ibo optimize` and `ibo compare`).
#[derive(Args, Debug, Clone)]
pub struct InteractiveArgs {
    /// baseline (plain BO, never asks) | preference | shaping | mixture.
    #[arg(long, default_value = "baseline")]
    pub mode: String,
    /// Interaction metric: random | regular | improvement.
    #[arg(long, default_value = "regular")]
    pub metric: String,
    /// Random metric: ask when a uniform draw exceeds epsilon, in [0, 1].
    #[arg(long, default_value_t = DEFAULT_EPSILON, allow_negative_numbers = true)]
    pub epsilon: f64,
    /// Regular metric: ask every N episodes (N >= 1).
    #[arg(long, default_value_t = DEFAULT_EVERY)]
    pub every: usize,
    /// Improvement metric: window in episodes (>= 1).
    #[arg(long, default_value_t = DEFAULT_WINDOW)]
    pub window: usize,
    /// Improvement metric: ask when the relative improvement per episode falls below this.
    #[arg(long, default_value_t = DEFAULT_THRESHOLD, allow_negative_numbers = true)]
    pub threshold: f64,
    /// Simulated DM: number of dimensions it shapes and prefers.
    #[arg(long, default_value_t = DEFAULT_DIMS)]
    pub dm_dims: usize,
    /// Simulated DM: fraction of the way toward its reference point, in (0, 1].
    #[arg(long, default_value_t = DEFAULT_STEP, allow_negative_numbers = true)]
    pub dm_step: f64,
    /// Simulated DM: hand-noise standard deviation as a fraction of each range (>= 0).
    #[arg(long, default_value_t = DEFAULT_NOISE_SD, allow_negative_numbers = true)]
    pub dm_noise: f64,
    /// Simulated DM: seed of its own random stream.
    #[arg(long, default_value_t = 0)]
    pub dm_seed: u64,
    /// Simulated DM: reference point "v1,v2,..." (user units). Default: the benchmark
    /// function's known minimizer; required for --objective-cmd in an interactive mode.
    #[arg(long, allow_hyphen_values = true)]
    pub dm_ref: Option<String>,
    /// sigma_pref of eq. 9: variance of a preferred dimension, in unit-cube units (> 0;
    /// 0.01 is a standard deviation of a tenth of the range).
    #[arg(long, default_value_t = DEFAULT_PREFERENCE_VARIANCE, allow_negative_numbers = true)]
    pub sigma_pref: f64,
}

/// The validated interactive settings.
#[derive(Debug, Clone)]
pub struct Interactive {
    pub mode: Mode,
    pub metric: MetricConfig,
    pub proposal: ProposalConfig,
}

impl InteractiveArgs {
    /// Validates every metric option (not only the chosen metric's: a bad value is a mistake
    /// either way) and `--sigma-pref`, naming the flag in the error.
    pub fn validate(&self) -> Result<Interactive> {
        let mode: Mode = self.mode.parse().context("--mode")?;
        MetricConfig::Random { epsilon: self.epsilon }.build().context("--epsilon")?;
        MetricConfig::Regular { every: self.every }.build().context("--every")?;
        MetricConfig::Improvement { window: self.window, threshold: self.threshold }
            .build()
            .context("--window / --threshold")?;
        let metric = match self.metric.parse::<MetricConfig>().context("--metric")? {
            MetricConfig::Random { .. } => MetricConfig::Random { epsilon: self.epsilon },
            MetricConfig::Regular { .. } => MetricConfig::Regular { every: self.every },
            MetricConfig::Improvement { .. } => {
                MetricConfig::Improvement { window: self.window, threshold: self.threshold }
            }
        };
        let proposal = ProposalConfig::builder()
            .preference_variance(self.sigma_pref)
            .build()
            .context("--sigma-pref")?;
        Ok(Interactive { mode, metric, proposal })
    }

    /// The simulated DM with reference `x_ref` (user units), or `--dm-ref` if given.
    pub fn decision_maker(
        &self,
        space: &Space,
        x_ref: Option<Vec<f64>>,
    ) -> Result<SimulatedDecisionMaker> {
        let x_ref = match (&self.dm_ref, x_ref) {
            (Some(text), _) => parse_point(text).context("--dm-ref")?,
            (None, Some(x)) => x,
            (None, None) => bail!(
                "an interactive --mode with --objective-cmd needs the simulated decision maker's \
                 reference point: pass --dm-ref \"v1,v2,...\" with one value per parameter"
            ),
        };
        SimulatedDecisionMaker::builder(x_ref)
            .dims(self.dm_dims)
            .step(self.dm_step)
            .noise_sd(self.dm_noise)
            .seed(self.dm_seed)
            .build(space)
            .context("simulated decision maker (--dm-ref, --dm-dims, --dm-step, --dm-noise)")
    }
}

/// Parses "v1,v2,..." into numbers.
fn parse_point(text: &str) -> Result<Vec<f64>> {
    text.split(',')
        .map(|v| {
            v.trim().parse::<f64>().with_context(|| {
                format!("'{}' is not a number; write the point as \"v1,v2,...\"", v.trim())
            })
        })
        .collect()
}

enum Objective {
    Function(Box<dyn TestFunction>),
    External(ExternalObjective),
    /// `--env ros2`: an environment node over ROS2 topics.
    Remote(crate::ros2::RemoteObjective),
}

/// Everything `run` needs, validated before anything runs.
struct Setup {
    config: OptimizerConfig,
    objective: Objective,
    interactive: Interactive,
    /// The DM (simulated, or over ROS2 with `--dm ros2`), in an interactive mode.
    dm: Option<Box<dyn DecisionMaker>>,
}

/// Builds the optimizer configuration, the interactive settings and the objective from the
/// arguments. Every setting is checked before the objective command is started.
fn setup(args: &OptimizeArgs) -> Result<Setup> {
    if args.budget <= 0 {
        bail!("--budget must be a positive number of evaluations, got {}", args.budget);
    }
    let interactive = args.interactive.validate()?;
    let mut remote_ref = None;
    let (space, function, default_direction) = match (&args.function, &args.objective_cmd) {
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
            (space, Some(f), Direction::Minimize)
        }
        (None, Some(_)) => {
            let bounds = args.bounds.as_ref().context(
                "--objective-cmd needs --bounds \"lo:hi,lo:hi,...\" with one range per parameter",
            )?;
            let space = Space::parse_bounds(bounds)?;
            if !(args.objective_timeout.is_finite() && args.objective_timeout > 0.0) {
                bail!("--objective-timeout must be a positive number of seconds");
            }
            (space, None, Direction::Maximize)
        }
        (None, None) if args.remote.is_set() => {
            let (space, x_ref) = args.remote.space(args.bounds.as_deref())?;
            remote_ref = x_ref;
            (space, None, Direction::Maximize)
        }
        (None, None) => bail!("give --function NAME or --objective-cmd CMD"),
    };
    let dm = if !interactive.mode.is_interactive() {
        None
    } else if args.remote.remote_dm()? {
        Some(args.remote.decision_maker()?)
    } else {
        let x_ref = function.as_ref().map(|f| f.minimizers()[0].clone()).or(remote_ref);
        let dm: Box<dyn DecisionMaker> = Box::new(args.interactive.decision_maker(&space, x_ref)?);
        Some(dm)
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
    config.local_candidates = args.local_candidates;
    config.polish_iterations = args.polish_iterations;
    config.seed = args.seed;
    config.validate()?;
    let objective = match (function, &args.objective_cmd) {
        (Some(f), _) => Objective::Function(f),
        (None, Some(cmd)) => Objective::External(ExternalObjective::spawn(
            cmd,
            Duration::from_secs_f64(args.objective_timeout),
        )?),
        (None, None) if args.remote.is_set() => {
            Objective::Remote(args.remote.connect(config.space.dim())?)
        }
        (None, None) => unreachable!("checked above"),
    };
    Ok(Setup { config, objective, interactive, dm })
}

impl Objective {
    fn evaluate(&mut self, x: &[f64], iteration: usize) -> Result<f64> {
        match self {
            Objective::Function(f) => Ok(f.value(x)),
            Objective::External(ext) => {
                let mut extra = serde_json::Map::new();
                extra.insert("iteration".into(), json!(iteration));
                ext.evaluate(x, &extra)
                    .with_context(|| format!("evaluation {iteration} of the objective command"))
            }
            Objective::Remote(remote) => remote
                .evaluate(x)
                .with_context(|| format!("evaluation {iteration} on the ROS2 environment")),
        }
    }
}

/// One evaluation as printed.
struct Line<'a> {
    iteration: usize,
    budget: usize,
    x: &'a [f64],
    y: f64,
    best_y: f64,
    ask_seconds: f64,
    source: Source,
    feedback: Option<&'a Feedback>,
}

fn print_line(out: &mut impl Write, json_lines: bool, line: &Line) -> Result<()> {
    let Line { iteration, budget, x, y, best_y, ask_seconds, source, feedback } = *line;
    if json_lines {
        let mut object = json!({
            "iteration": iteration, "x": x, "y": y, "best_y": best_y,
            "ask_seconds": ask_seconds, "source": source.name(),
        });
        if let Some(feedback) = feedback {
            object["feedback"] = serde_json::to_value(feedback)?;
        }
        writeln!(out, "{object}")?;
    } else {
        let kind = feedback.and_then(Feedback::kind).map(|k| format!(" ({k})")).unwrap_or_default();
        writeln!(
            out,
            "[{iteration:>4}/{budget}] {:<4} y = {y:<14.6e} best = {best_y:<14.6e} ask {:.1} ms{kind}",
            source.name(),
            ask_seconds * 1e3
        )?;
    }
    out.flush()?;
    Ok(())
}

pub fn run(args: OptimizeArgs) -> Result<()> {
    let Setup { config, mut objective, interactive, dm } = setup(&args)?;
    let budget = args.budget as usize;
    let stdout = std::io::stdout();
    let mut out = stdout.lock();
    let (optimizer, interactions) = match dm {
        None => (run_baseline(config, &mut objective, budget, args.json, &mut out)?, 0),
        Some(mut dm) => {
            let session_config = SessionConfig {
                optimizer: config,
                mode: interactive.mode,
                metric: interactive.metric,
                proposal: interactive.proposal,
            };
            let session = run_interactive(
                session_config,
                &mut objective,
                dm.as_mut(),
                budget,
                args.json,
                &mut out,
            )?;
            let interactions = session.proposal().interactions();
            (session.optimizer().clone(), interactions)
        }
    };
    let best = optimizer.best().context("no evaluations were made")?;
    if args.json {
        let summary = json!({
            "summary": true, "best_x": best.x, "best_y": best.y,
            "mode": interactive.mode.name(), "interactions": interactions,
        });
        writeln!(out, "{summary}")?;
    } else {
        let names: Vec<String> = optimizer
            .space()
            .parameters()
            .iter()
            .zip(&best.x)
            .map(|(p, v)| format!("{} = {v:.6}", p.name))
            .collect();
        writeln!(out, "best value {:.6e} at {}", best.y, names.join(", "))?;
        if interactive.mode.is_interactive() {
            writeln!(out, "{} interactions ({} mode)", interactions, interactive.mode)?;
        }
    }
    if let Objective::External(ext) = objective {
        ext.close()?;
    }
    Ok(())
}

/// The plain optimizer: `ask()` (default quasi-random candidates), evaluate, `tell`.
fn run_baseline(
    config: OptimizerConfig,
    objective: &mut Objective,
    budget: usize,
    json_lines: bool,
    out: &mut impl Write,
) -> Result<Optimizer> {
    let mut optimizer = Optimizer::new(config)?;
    for iteration in 1..=budget {
        let source = if optimizer.in_initial_design() { Source::Init } else { Source::Bo };
        let start = Instant::now();
        let x = optimizer.ask()?;
        let ask_seconds = start.elapsed().as_secs_f64();
        let y = objective.evaluate(&x, iteration)?;
        optimizer.tell(&x, y)?;
        let best_y = optimizer.best().map(|o| o.y).unwrap_or(y);
        let line =
            Line { iteration, budget, x: &x, y, best_y, ask_seconds, source, feedback: None };
        print_line(out, json_lines, &line)?;
    }
    Ok(optimizer)
}

/// Algorithm 1 with the simulated DM, one [`InteractiveOptimizer::run_episode`] per
/// evaluation. A failed evaluation of the objective command is told as NaN, which the loop
/// rejects with the point still open; the command's error is then returned.
fn run_interactive(
    config: SessionConfig,
    objective: &mut Objective,
    dm: &mut dyn DecisionMaker,
    budget: usize,
    json_lines: bool,
    out: &mut impl Write,
) -> Result<InteractiveOptimizer> {
    let mut session = InteractiveOptimizer::new(config)?;
    for iteration in 1..=budget {
        let start = Instant::now();
        let mut ask_seconds = 0.0;
        let mut failure = None;
        let evaluate = |x: &[f64]| {
            ask_seconds = start.elapsed().as_secs_f64();
            objective.evaluate(x, iteration).unwrap_or_else(|error| {
                failure = Some(error);
                f64::NAN
            })
        };
        let result = session.run_episode(evaluate, dm);
        if let Some(error) = failure {
            return Err(error);
        }
        let episode = result?;
        let best_y = session.optimizer().best().map(|o| o.y).unwrap_or(episode.y);
        let line = Line {
            iteration,
            budget,
            x: &episode.x,
            y: episode.y,
            best_y,
            ask_seconds,
            source: episode.source,
            feedback: episode.feedback.as_ref(),
        };
        print_line(out, json_lines, &line)?;
    }
    Ok(session)
}
