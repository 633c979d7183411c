//! `ibo optimize`: runs the ask/tell optimizer against a benchmark function or an external
//! command speaking JSON lines, printing one line (or JSON object) per evaluation.
//!
//! `--mode baseline` (the default) runs the plain optimizer. The interactive modes run
//! Algorithm 1 through [`InteractiveOptimizer`] with a [`SimulatedDecisionMaker`] whose
//! reference point is the function's known minimizer (or `--dm-ref`); every line says where
//! its point came from: `init`, `bo` or `dm`.

use crate::args::{positive_seconds, MetricArgs, Ros2EnvArgs};
use crate::choices::{
    AcquisitionArg, Choice, DmArg, EnvArg, KernelArg, LengthscalesArg, ModeArg, OutputWarpingArg,
    PriorMeanArg,
};
use crate::progress::Progress;
use anyhow::{bail, Context, Result};
use clap::{Args, ValueEnum};
use ibo_core::external::ExternalObjective;
use ibo_core::functions::by_name;
use ibo_core::objective::FunctionObjective;
use ibo_core::workers::CommandWorkers;
use ibo_core::ConcurrentObjective;
use ibo_core::{Acquisition, Direction, Objective, OptimizerConfig, Space};
use ibo_interactive::decision_maker::{
    NoDecisionMaker, DEFAULT_DIMS, DEFAULT_NOISE_SD, DEFAULT_STEP,
};
use ibo_interactive::run::{Flow, Observer, ObserverError};
use ibo_interactive::{
    DecisionMaker, Episode, Feedback, InteractiveOptimizer, MetricConfig, Mode, SessionConfig,
    SimulatedDecisionMaker,
};
use serde_json::json;
use std::io::Write;

#[derive(Args, Debug)]
pub struct OptimizeArgs {
    /// Benchmark function to minimize (branin, hartmann3, hartmann6, ackley, rosenbrock, levy,
    /// sphere, styblinski-tang, rastrigin).
    #[arg(
        long,
        conflicts_with_all = ["objective_cmd", "env"],
        required_unless_present_any = ["objective_cmd", "env"]
    )]
    pub function: Option<String>,
    /// Dimension for functions defined in any dimension.
    #[arg(long)]
    pub dim: Option<usize>,
    /// External objective: a shell command that reads {"x": [..]} lines on stdin and answers
    /// {"y": value} or {"error": "message"} lines on stdout. Needs --bounds.
    #[arg(long, conflicts_with = "env")]
    pub objective_cmd: Option<String>,
    /// Seconds to wait for each answer of the objective command.
    #[arg(long, default_value_t = DEFAULT_OBJECTIVE_TIMEOUT, allow_negative_numbers = true)]
    pub objective_timeout: f64,
    /// Evaluations at once: copies of the objective command, or episodes on several ROS2
    /// environment nodes (`ibo ros2 env --name`). Each request to a command then carries
    /// "worker" (0-based copy index); values are told as they come back, in any order. A
    /// copy (or node) that dies is restarted (or replaced) and its point handed out once
    /// more, then abandoned.
    #[arg(long, default_value_t = 1)]
    pub workers: usize,
    /// Environment: a shipped task on the local simulator (cartpole, reacher, panda,
    /// cartpole-halton, reacher-near, panda-cartesian; its return is maximized), or `ros2`: each episode on an environment node over ROS2 topics
    /// (`ibo ros2 env`, or a robot; needs --ros2-task or --bounds).
    #[arg(long, value_parser = Choice::<EnvArg>::new("environment"))]
    pub env: Option<EnvArg>,
    /// Box bounds "lo:hi,lo:hi,..." (overrides a benchmark function's default box).
    #[arg(long, allow_hyphen_values = true)]
    pub bounds: Option<String>,
    /// Number of evaluations.
    #[arg(long, default_value_t = 100, allow_negative_numbers = true)]
    pub budget: i64,
    /// Quasi-random initial points before the GP takes over.
    #[arg(long, default_value_t = 10)]
    pub init: usize,
    /// Seed of the optimizer, the metric's stream and the episodes' start states.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Acquisition function: auto is log-EI, and UCB (weight --lambda) at the asks whose fit
    /// reads the returns as noisy; a named one is used at every ask. The interactive modes and
    /// --augmented-ei keep log-EI at every ask.
    #[arg(long, default_value = "auto", value_parser = Choice::<AcquisitionArg>::new("acquisition function"))]
    pub acquisition: AcquisitionArg,
    /// Margin kappa of EI, log-EI and PI (eqs. 5-6; auto's log-EI), >= 0 (default 0).
    #[arg(long, allow_negative_numbers = true)]
    pub kappa: Option<f64>,
    /// Weight lambda of UCB (eq. 7; auto's UCB at noisy fits), >= 0 (default 2).
    #[arg(long, allow_negative_numbers = true)]
    pub lambda: Option<f64>,
    /// Kernel of the GP.
    #[arg(long, default_value = "auto", value_parser = Choice::<KernelArg>::new("kernel"))]
    pub kernel: KernelArg,
    /// GP lengthscales: one per parameter (ard), one shared (isotropic, the paper's), or
    /// chosen by BIC (auto).
    #[arg(long, default_value = "ard", value_parser = Choice::<LengthscalesArg>::new("lengthscales"))]
    pub lengthscales: LengthscalesArg,
    /// Transform of the returns before the GP sees them: a fitted Yeo-Johnson power
    /// transform (yeo-johnson), or standardization only (none, the paper's GP).
    #[arg(long, default_value = "yeo-johnson", value_parser = Choice::<OutputWarpingArg>::new("output-warping"))]
    pub output_warping: OutputWarpingArg,
    /// The GP's prior mean: a constant fitted by marginal likelihood with every other ask made
    /// under the zero mean (alternating), the constant alone (constant), or zero on the
    /// standardized returns (zero, the paper's GP).
    #[arg(long, default_value = "alternating", value_parser = Choice::<PriorMeanArg>::new("prior-mean"))]
    pub prior_mean: PriorMeanArg,
    /// For noisy returns: weight EI and log-EI by what one more sample at a point would tell
    /// given the fitted noise (augmented EI, Huang et al. 2006), so that asks stop crowding the
    /// best point; plain EI while the fitted noise is at its floor. With --acquisition auto it
    /// replaces auto's UCB: log-EI at every ask.
    #[arg(long)]
    pub augmented_ei: bool,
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
    /// Maximize (default for external objectives and environments).
    #[arg(long, conflicts_with = "minimize")]
    pub maximize: bool,
    /// Minimize (default for benchmark functions).
    #[arg(long)]
    pub minimize: bool,
    /// One JSON object per evaluation on stdout, then a summary object.
    #[arg(long)]
    pub json: bool,
    /// baseline (plain BO, never asks) | preference | shaping | mixture.
    #[arg(long, default_value = "baseline", value_parser = Choice::<ModeArg>::new("mode"))]
    pub mode: ModeArg,
    #[command(flatten)]
    pub metric: MetricArgs,
    #[command(flatten)]
    pub dm: DmArgs,
    #[command(flatten)]
    pub ros2: Ros2EnvArgs,
}

/// Whom the ROS2 environment's flags belong to, in their refusals (optimize and serve).
pub const ROS2_ENV: &str = "--env ros2 (episodes on environment nodes over ROS2)";

/// Seconds `--objective-timeout` waits for an answer by default.
const DEFAULT_OBJECTIVE_TIMEOUT: f64 = 60.0;

/// Seconds `--dm ros2` waits for an answer by default.
const DEFAULT_DM_TIMEOUT: f64 = 300.0;

/// The decision maker of the interactive modes: simulated (its reference point and habits) or
/// over ROS2.
#[derive(Args, Debug, Clone)]
pub struct DmArgs {
    /// Decision maker of the interactive modes: `simulated` (default) or `ros2`, which
    /// publishes each query on NS/dm/query and waits for the answer on NS/dm/answer.
    #[arg(long, default_value = "simulated", value_parser = Choice::<DmArg>::new("decision maker"))]
    pub dm: DmArg,
    /// Seconds to wait for a ROS2 decision maker's answer before skipping the query.
    #[arg(long, default_value_t = DEFAULT_DM_TIMEOUT)]
    pub dm_timeout: f64,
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
    /// function's known minimizer or the task's reference solution; required for
    /// --objective-cmd in an interactive mode.
    #[arg(long, allow_hyphen_values = true)]
    pub dm_ref: Option<String>,
}

impl DmArgs {
    /// The flags given with a value other than their default.
    fn given(&self) -> Vec<&'static str> {
        let flags = [
            ("--dm", self.dm != DmArg::Simulated),
            ("--dm-timeout", self.dm_timeout.total_cmp(&DEFAULT_DM_TIMEOUT).is_ne()),
            ("--dm-dims", self.dm_dims != DEFAULT_DIMS),
            ("--dm-step", self.dm_step.total_cmp(&DEFAULT_STEP).is_ne()),
            ("--dm-noise", self.dm_noise.total_cmp(&DEFAULT_NOISE_SD).is_ne()),
            ("--dm-seed", self.dm_seed != 0),
            ("--dm-ref", self.dm_ref.is_some()),
        ];
        flags.into_iter().filter(|(_, given)| *given).map(|(flag, _)| flag).collect()
    }

    /// The simulated DM with reference `x_ref` (user units), or `--dm-ref` if given.
    fn simulated(&self, space: &Space, x_ref: Option<Vec<f64>>) -> Result<SimulatedDecisionMaker> {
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

/// The acquisition with its parameter, and the one for noisy fits. `--kappa` with UCB and
/// `--lambda` with EI, log-EI or PI are refused: the value would be dropped silently.
fn acquisition(args: &OptimizeArgs) -> Result<(Acquisition, Option<Acquisition>)> {
    let choice = args.acquisition;
    if !choice.takes_kappa() && args.kappa.is_some() {
        bail!("--kappa is the margin of EI, log-EI and PI; --acquisition ucb takes --lambda");
    }
    if choice == AcquisitionArg::Auto && args.lambda.is_some() {
        let off = if Mode::from(args.mode).is_interactive() {
            Some((
                "an interactive --mode asks by log-EI (PEI) at every ask",
                "drop --lambda, or choose --acquisition ucb",
            ))
        } else if args.augmented_ei {
            Some((
                "--augmented-ei asks by augmented log-EI at every ask",
                "drop --lambda, or drop --augmented-ei",
            ))
        } else {
            None
        };
        if let Some((off, instead)) = off {
            bail!("--lambda weighs auto's UCB, which is off here: {off}; {instead}");
        }
    }
    if !choice.takes_lambda() && args.lambda.is_some() {
        bail!(
            "--lambda is the weight of UCB (--acquisition ucb, or auto's noisy asks); {} takes \
             the margin --kappa instead",
            choice.to_possible_value().map(|v| v.get_name().to_string()).unwrap_or_default()
        );
    }
    let kappa = args.kappa.unwrap_or(0.0);
    let lambda = args.lambda.unwrap_or(ibo_core::DEFAULT_UCB_LAMBDA);
    let built = choice.build(kappa, lambda);
    let bad_kappa = (Acquisition::LogEi { kappa }).validate().is_err();
    let flag = if bad_kappa { "--kappa" } else { "--lambda" };
    built.context(flag)
}

/// A setting's error in the CLI's words: a setting that `ibo optimize` has a flag for is named
/// by its flag.
fn with_flag(error: ibo_core::Error) -> anyhow::Error {
    if let ibo_core::Error::InvalidConfig { name, reason } = &error {
        let long = name.replace('_', "-");
        let command = <OptimizeArgs as Args>::augment_args(clap::Command::new("optimize"));
        if command.get_arguments().any(|a| a.get_long() == Some(long.as_str())) {
            return anyhow::anyhow!("--{long}: {reason}");
        }
    }
    error.into()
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

/// Everything `run` needs, validated before anything runs.
struct Setup {
    session: SessionConfig,
    objective: Evaluator,
    dm: Box<dyn DecisionMaker>,
}

/// One evaluation at a time, or several (`--workers`).
enum Evaluator {
    One(Box<dyn Objective>),
    Many(Box<dyn ConcurrentObjective>),
}

/// The problem the flags name: its space, default direction and reference point, and how to
/// build its objective once every setting is checked.
enum Problem {
    Function(Box<dyn ibo_core::functions::TestFunction>),
    Command(String),
    Task(Box<ibo_envs::Task>),
    Ros2,
}

/// Builds the session configuration, the objective and the decision maker from the
/// arguments. Every setting is checked before the objective command is started.
fn setup(args: &OptimizeArgs) -> Result<Setup> {
    if args.budget <= 0 {
        bail!("--budget must be a positive number of evaluations, got {}", args.budget);
    }
    if args.workers == 0 {
        bail!("--workers must be at least 1 (evaluations at once)");
    }
    if args.workers > 1 && args.objective_cmd.is_none() && args.env != Some(EnvArg::Ros2) {
        bail!(
            "--workers runs several evaluations at once: it needs --objective-cmd (copies of \
             the command) or --env ros2 (several environment nodes); a benchmark function or \
             a local task runs one evaluation at a time"
        );
    }
    let mode = Mode::from(args.mode);
    if !mode.is_interactive() {
        let given = [args.metric.given(), args.dm.given()].concat();
        if !given.is_empty() {
            return Err(crate::dropped_flags(
                &given,
                &format!(
                    "the interactive modes (the decision maker, when it is asked and how its \
                     answers move the proposal), and --mode {} never asks one",
                    mode.name()
                ),
                "add --mode preference, shaping or mixture, or ",
            ));
        }
    }
    if args.objective_cmd.is_none()
        && args.objective_timeout.total_cmp(&DEFAULT_OBJECTIVE_TIMEOUT).is_ne()
    {
        return Err(crate::dropped_flags(
            &["--objective-timeout"],
            "--objective-cmd (how long to wait for each answer)",
            "",
        ));
    }
    let ros2_dm = mode.is_interactive() && args.dm.dm == DmArg::Ros2;
    let ros2: Vec<&str> = args
        .ros2
        .given()
        .into_iter()
        .filter(|f| args.env != Some(EnvArg::Ros2) && !(ros2_dm && *f == "--namespace"))
        .collect();
    if !ros2.is_empty() {
        let also = if ros2 == ["--namespace"] { " and to --dm ros2" } else { "" };
        return Err(crate::dropped_flags(&ros2, &format!("{ROS2_ENV}{also}"), ""));
    }
    let metric = args.metric.metric()?.unwrap_or_else(MetricConfig::regular);
    let proposal = args.metric.proposal()?.unwrap_or_default();
    if mode.is_interactive() && args.budget as usize <= args.init {
        bail!(
            "--budget {} must exceed --init {}: --mode {} asks the decision maker only after \
             the quasi-random design, so this run would never ask",
            args.budget,
            args.init,
            mode.name()
        );
    }
    // Flags of a kind of answer that the mode does not give.
    let dm_given = args.dm.given();
    let unused: Vec<&str> = match mode {
        Mode::Preference => {
            dm_given.iter().copied().filter(|f| matches!(*f, "--dm-step" | "--dm-noise")).collect()
        }
        Mode::Shaping if args.metric.sigma_pref.is_some() => vec!["--sigma-pref"],
        _ => Vec::new(),
    };
    if !unused.is_empty() {
        let (of, what) = match mode {
            Mode::Preference => ("shaping and mixture", "the preference mode moves no value"),
            _ => ("preference and mixture", "the shaping mode has no preferences"),
        };
        return Err(crate::dropped_flags(&unused, &format!("--mode {of}, and {what}"), ""));
    }
    if mode.is_interactive() {
        let given = args.dm.given();
        let (ignored, by): (Vec<&str>, &str) = match args.dm.dm {
            DmArg::Ros2 => (
                given.into_iter().filter(|f| !matches!(*f, "--dm" | "--dm-timeout")).collect(),
                "the simulated decision maker, and --dm ros2 asks a person over ROS2",
            ),
            DmArg::Simulated => (
                given.into_iter().filter(|f| *f == "--dm-timeout").collect(),
                "--dm ros2 (how long it waits for a person's answer), and the simulated \
                 decision maker answers at once",
            ),
        };
        if !ignored.is_empty() {
            return Err(crate::dropped_flags(&ignored, by, ""));
        }
    }
    if let Some(first) = metric.first_query(args.init).filter(|_| mode.is_interactive()) {
        if first >= args.budget as usize {
            // Evaluations as the output counts them, from 1.
            eprintln!(
                "note: the regular metric asks first at evaluation {}, and the run has {}: the \
                 decision maker will not be asked; give --budget {} or more, or a smaller --every",
                first + 1,
                args.budget,
                first + 1
            );
        }
    }
    let (problem, space, x_ref) = match (&args.function, &args.objective_cmd, args.env) {
        (Some(name), _, _) => {
            let f = by_name(name, args.dim)?;
            let space = match &args.bounds {
                Some(b) => {
                    let s = Space::parse_bounds(b)?;
                    if s.dim() != f.dim() {
                        bail!(
                            "--bounds gives {} but {} has {} dimensions (use --dim to change it)",
                            crate::count(s.dim(), "range", "ranges"),
                            f.name(),
                            f.dim()
                        );
                    }
                    s
                }
                None => Space::from_bounds(&f.bounds())?,
            };
            let x_ref = f.minimizers()[0].clone();
            (Problem::Function(f), space, Some(x_ref))
        }
        (None, Some(command), _) => {
            let bounds = args.bounds.as_ref().context(
                "--objective-cmd needs --bounds \"lo:hi,lo:hi,...\" with one range per parameter",
            )?;
            positive_seconds(args.objective_timeout, "--objective-timeout")?;
            (Problem::Command(command.clone()), Space::parse_bounds(bounds)?, None)
        }
        (None, None, Some(EnvArg::Ros2)) => {
            let (space, x_ref) = args.ros2.space(args.bounds.as_deref())?;
            (Problem::Ros2, space, x_ref)
        }
        (None, None, Some(env)) => {
            if args.bounds.is_some() {
                bail!(
                    "--bounds does not go with --env {}: a task's bounds are its own",
                    env.task().expect("not ros2").name()
                );
            }
            let task = env.task().expect("not ros2").task();
            let (space, x_ref) = (task.space().clone(), task.x_ref().to_vec());
            (Problem::Task(Box::new(task)), space, Some(x_ref))
        }
        (None, None, None) => bail!("give --function NAME, --objective-cmd CMD or --env ENV"),
    };
    let default_direction = match problem {
        Problem::Function(_) => Direction::Minimize,
        _ => Direction::Maximize,
    };
    let dm: Box<dyn DecisionMaker> = match (mode.is_interactive(), args.dm.dm) {
        (false, _) => Box::new(NoDecisionMaker),
        (true, DmArg::Ros2) => {
            crate::ros2::decision_maker(&args.ros2.namespace, args.dm.dm_timeout)?
        }
        (true, DmArg::Simulated) => Box::new(args.dm.simulated(&space, x_ref)?),
    };
    let mut config = OptimizerConfig::new(space);
    config.direction = if args.maximize {
        Direction::Maximize
    } else if args.minimize {
        Direction::Minimize
    } else {
        default_direction
    };
    args.kernel.apply(&mut config);
    config.fit.lengthscales = args.lengthscales.into();
    config.output_warping = args.output_warping.into();
    config.fit.prior_mean = args.prior_mean.into();
    config.augmented_ei = args.augmented_ei;
    if config.augmented_ei {
        // Augmented log-EI at every ask: the config says so (see noisy_acquisition).
        config.noisy_acquisition = None;
    }
    (config.acquisition, config.noisy_acquisition) = acquisition(args)?;
    config.initial_points = args.init;
    config.candidates = args.candidates;
    config.polish_starts = args.polish_starts;
    config.local_candidates = args.local_candidates;
    config.polish_iterations = args.polish_iterations;
    config.seed = args.seed;
    config.validate().map_err(with_flag)?;
    let session = if mode.is_interactive() {
        SessionConfig { proposal, ..SessionConfig::new(config, mode, metric) }
    } else {
        SessionConfig::library_default(config)
    };
    let dimension = session.optimizer.space.dim();
    let objective = match problem {
        Problem::Function(f) => Evaluator::One(Box::new(FunctionObjective(f))),
        Problem::Command(command) => {
            let timeout = positive_seconds(args.objective_timeout, "--objective-timeout")?;
            crate::signals::end_objective_commands_on_signals();
            if args.workers > 1 {
                let workers = CommandWorkers::spawn(&command, args.workers, timeout)
                    .context("--objective-cmd")?;
                Evaluator::Many(Box::new(workers))
            } else {
                let one = ExternalObjective::spawn(&command, timeout).context("--objective-cmd")?;
                Evaluator::One(Box::new(one))
            }
        }
        Problem::Task(task) => Evaluator::One(task),
        Problem::Ros2 => {
            let pool: Box<dyn ConcurrentObjective> =
                crate::ros2::pool(&args.ros2, dimension, args.workers)?;
            Evaluator::Many(pool)
        }
    };
    Ok(Setup { session, objective, dm })
}

/// Prints one line (or JSON object) per episode, and draws the progress bar.
struct Printer<'a> {
    out: &'a mut dyn Write,
    json: bool,
    budget: usize,
    progress: Progress,
}

impl Observer for Printer<'_> {
    fn episode(
        &mut self,
        _session: &InteractiveOptimizer,
        episode: &Episode,
    ) -> std::result::Result<Flow, ObserverError> {
        let Episode { x, y, best_y, source, ask_seconds, .. } = episode;
        let iteration = episode.episode + 1;
        let line = if self.json {
            let mut object = json!({
                "iteration": iteration, "x": x, "y": y, "best_y": best_y,
                "ask_seconds": ask_seconds, "source": source.name(),
            });
            if episode.ticket != episode.episode {
                // Told out of the order started: the request's "iteration" was this.
                object["started"] = json!(episode.ticket + 1);
            }
            if let Some(feedback) = &episode.feedback {
                object["feedback"] = serde_json::to_value(feedback)?;
            }
            object.to_string()
        } else {
            let kind = episode
                .feedback
                .as_ref()
                .and_then(Feedback::kind)
                .map(|k| format!(" ({k})"))
                .unwrap_or_default();
            format!(
                "[{iteration:>4}/{}] {:<4} y = {y:<14.6e} best = {best_y:<14.6e} ask {:.1} ms{kind}",
                self.budget,
                source.name(),
                ask_seconds * 1e3
            )
        };
        let out = &mut self.out;
        self.progress.suspend(|| -> std::io::Result<()> {
            writeln!(out, "{line}")?;
            out.flush()
        })?;
        self.progress.step(|| format!("best {best_y:.6e}"));
        Ok(Flow::Continue(()))
    }

    fn lost(
        &mut self,
        _session: &InteractiveOptimizer,
        x: &[f64],
        error: &ibo_core::ObjectiveError,
        reissued: bool,
    ) -> std::result::Result<(), ObserverError> {
        let what = if reissued { "handed out once more" } else { "abandoned (it was lost twice)" };
        self.progress
            .suspend(|| eprintln!("ibo: the evaluation of {x:?} was lost ({error}); it is {what}"));
        Ok(())
    }
}

pub fn run(args: OptimizeArgs) -> Result<()> {
    let Setup { session, mut objective, mut dm } = setup(&args)?;
    let budget = args.budget as usize;
    let mode = session.mode;
    let mut session = InteractiveOptimizer::new(session)?;
    let stdout = std::io::stdout();
    let mut out = stdout.lock();
    let mut printer = Printer {
        out: &mut out,
        json: args.json,
        budget,
        progress: Progress::new(budget as u64, "evaluations"),
    };
    let result = match &mut objective {
        Evaluator::One(one) => ibo_interactive::run(
            &mut session,
            one.as_mut(),
            dm.as_mut(),
            budget,
            &mut [&mut printer],
        ),
        Evaluator::Many(many) => ibo_interactive::run::run_concurrent(
            &mut session,
            many.as_mut(),
            dm.as_mut(),
            budget,
            &mut [&mut printer],
        ),
    };
    let progress = printer.progress;
    progress.finish();
    result?;
    let interactions = session.proposal().interactions();
    let optimizer = session.optimizer();
    let best = optimizer.best().context("no evaluations were made")?;
    if args.json {
        let mut summary = json!({
            "summary": true, "best_x": best.x, "best_y": best.y,
            "mode": mode.name(), "interactions": interactions,
        });
        if session.abandoned() > 0 {
            summary["abandoned"] = json!(session.abandoned());
        }
        // What made the run, so that it can be repeated and its model read: every setting
        // (as the library's OptimizerConfig), and the kernel, hyperparameters and warping of
        // the last fit.
        summary["optimizer"] = serde_json::to_value(optimizer.config())?;
        summary["model"] = json!({
            "kernel": optimizer.kernel(),
            "hyperparameters": optimizer.hyperparameters(),
            "output_warping_power": optimizer.output_warping_power(),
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
        if mode.is_interactive() {
            writeln!(
                out,
                "{} ({} mode)",
                crate::count(interactions, "interaction", "interactions"),
                mode
            )?;
        }
    }
    match &mut objective {
        Evaluator::One(one) => one.finish()?,
        Evaluator::Many(many) => many.finish()?,
    }
    Ok(())
}
