//! Runs every condition x run of an [`Experiment`] in parallel and records each episode in the
//! [`Store`] as it finishes.
//!
//! # Seeds
//!
//! Run `r` of *every* condition uses the same seeds (common random numbers, so that conditions
//! differ only in how they choose points): `run_seed = Rng::stream(seed, r).next_u64()` seeds
//! the optimizer (its design shift, candidates and the metric's stream); the simulated DM's
//! hand noise uses `Rng::stream(run_seed, DM_STREAM)`; episode `e` is evaluated with the
//! environment seed `evaluation_seed(run_seed, e)`. Nothing depends on which thread runs a
//! run or in which order, so the numbers are the same for any `--jobs`.
//!
//! # Driving the optimizers
//!
//! Every condition runs through the one run loop ([`ibo_interactive::run()`]) with the
//! problem's objective and an observer that forwards each episode to the store. The paper's
//! conditions (the baselines in [`Mode::Baseline`], which never consults the metric) take EI,
//! PI or UCB maximized over candidates drawn from the PEI proposal, no polishing and no local
//! candidates. The strong baseline is the same loop with the optimizer's own candidates
//! ([`SessionConfig::library_default`]: log-EI, UCB at the asks whose fit reads the returns as
//! noisy, over quasi-random plus local candidates, polished by L-BFGS).

use crate::condition::{Baseline, Condition};
use crate::config::DmKind;
use crate::config::Experiment;
use crate::error::{Error, Result};
use crate::problem::Problem;
use crate::progress::Progress;
use crate::rollout_dm::{RolloutDecisionMaker, RolloutSettings};
use crate::store::{EpisodeRecord, Store};
use ibo_core::{Acquisition, Objective, OptimizerConfig, Rng, Space};
use ibo_interactive::decision_maker::NoDecisionMaker;
use ibo_interactive::run::{Flow, Observer, ObserverError};
use ibo_interactive::{
    DecisionMaker, Episode, InteractiveOptimizer, MetricConfig, Mode, SessionConfig,
    SimulatedDecisionMaker,
};
use std::path::Path;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::mpsc;
use std::time::{Duration, Instant};

/// Stream index of the simulated DM's hand noise.
pub const DM_STREAM: u64 = 0x444d; // "DM"

/// The seed of run `run` (0-based) under the master seed.
pub fn run_seed(master: u64, run: usize) -> u64 {
    Rng::stream(master, run as u64).next_u64()
}

/// The environment seed of episode `episode` (0-based) in the run with `run_seed`
/// ([`ibo_core::evaluation_seed`], which the run loop passes to the objective).
pub use ibo_core::evaluation_seed;

/// How to run an experiment.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// Worker threads, >= 1 (each run is single-threaded).
    pub jobs: usize,
    /// Continue the results in the folder instead of refusing to touch them.
    pub resume: bool,
    /// Draw the progress bar on stderr.
    pub progress: bool,
    /// Stop as an interruption would once this many episode rows were written in this call
    /// (nothing more is written; unfinished runs stay unfinished). For tests and trial runs.
    pub stop_after_episodes: Option<usize>,
    /// The config file's path and text, stored with the results for the report.
    pub config_file: String,
    /// The config file as written.
    pub config_text: String,
}

impl RunOptions {
    /// `jobs` workers, no resume, no progress bar, no stop.
    pub fn new(jobs: usize) -> Self {
        Self {
            jobs,
            resume: false,
            progress: false,
            stop_after_episodes: None,
            config_file: String::new(),
            config_text: String::new(),
        }
    }
}

/// What a call to [`run`] did.
#[derive(Debug, Clone, PartialEq)]
pub struct Outcome {
    /// Whether every run of every condition is now finished.
    pub complete: bool,
    /// Runs finished by this call.
    pub runs_finished: usize,
    /// Runs that were already finished (resumed).
    pub runs_skipped: usize,
    /// Episode rows of unfinished runs discarded before resuming.
    pub rows_discarded: usize,
    /// Wall time of this call.
    pub wall_seconds: f64,
}

/// What the worker threads report to [`execute`]'s sink.
#[derive(Debug)]
pub enum Event {
    /// An episode finished.
    Episode(EpisodeRecord),
    /// A run finished: its condition, index, seed and wall time.
    Finished {
        /// The condition.
        condition: Condition,
        /// The 0-based run index.
        run: usize,
        /// The run's seed ([`run_seed`]).
        seed: u64,
        /// Wall time of the run, seconds.
        seconds: f64,
    },
    /// No event for 200 ms (a chance to redraw progress).
    Tick,
}

enum Message {
    Event(Event),
    Failed(Error),
}

/// Runs the experiment into `dir` (created if needed). Refuses a folder with results unless
/// `options.resume`, and refuses to resume results of another config.
pub fn run(experiment: &Experiment, dir: &Path, options: &RunOptions) -> Result<Outcome> {
    let start = Instant::now();
    let store = Store::open(dir)?;
    // Before anything is read or written: another invocation may be running on this folder.
    let lock = store.lock()?;
    if let Some(warning) = lock.warning() {
        eprintln!("warning: {warning}");
    }
    let fingerprint = experiment.fingerprint();
    let existing = store.has_results()?;
    if existing {
        if !options.resume {
            return Err(Error::AlreadyExists { dir: dir.to_path_buf() });
        }
        let stored = store.meta("config_json")?.unwrap_or_default();
        if stored != fingerprint {
            let differences = crate::config::fingerprint_differences(&stored, &fingerprint);
            return Err(Error::ConfigMismatch {
                dir: dir.to_path_buf(),
                differences: differences.join(", "),
            });
        }
    } else {
        store.set_meta("config_json", &fingerprint)?;
        store.set_meta("config_toml", &options.config_text)?;
        store.set_meta("config_file", &options.config_file)?;
        let space = experiment.problem().space();
        let names: Vec<String> = space.parameters().iter().map(|p| p.name.clone()).collect();
        store.set_meta("parameter_names", &serde_json::to_string(&names).expect("strings"))?;
    }
    if existing && store.meta(crate::store::CONDITIONS_RUN)?.is_none() {
        // Written before stores named their conditions: it ran every one of its config.
        store.add_conditions_run(&store.experiment()?.conditions)?;
    }
    store.add_conditions_run(&experiment.conditions)?;
    let rows_discarded = store.discard_unfinished()?;
    let finished = store.finished_runs()?;
    let mut jobs = Vec::new();
    let mut runs_skipped = 0;
    for condition in &experiment.conditions {
        for run in 0..experiment.runs {
            if finished.contains(&(condition.name(), run)) {
                runs_skipped += 1;
            } else {
                jobs.push((condition.clone(), run));
            }
        }
    }
    let total_runs = experiment.conditions.len() * experiment.runs;
    let workers = options.jobs.max(1).min(jobs.len().max(1));
    if !jobs.is_empty() {
        // A resume with nothing left to run keeps the threads of the runs' invocations.
        store.set_meta("jobs", &workers.to_string())?;
    }
    // The wall time of earlier invocations; this one's is added after every finished run, so
    // an invocation that is killed counts up to its last finished run.
    let before: f64 = store.meta("wall_seconds")?.and_then(|s| s.parse().ok()).unwrap_or(0.0);
    let mut progress =
        Progress::new(total_runs, runs_skipped, jobs.len() * experiment.episodes, options.progress);
    let mut runs_finished = 0;
    let mut written = 0;
    let result = execute(experiment, &jobs, workers, &mut |event| {
        match event {
            Event::Episode(record) => {
                store.insert_episode(&record)?;
                written += 1;
                progress.episode_done();
                if options.stop_after_episodes.is_some_and(|n| written >= n) {
                    return Ok(Flow::Break(()));
                }
            }
            Event::Finished { condition, run, seed, seconds } => {
                store.finish_run(&condition, run, seed, seconds)?;
                let elapsed = start.elapsed().as_secs_f64();
                store.set_meta("wall_seconds", &format!("{:.3}", before + elapsed))?;
                runs_finished += 1;
                progress.run_done();
            }
            Event::Tick => {}
        }
        progress.draw(false);
        Ok(Flow::Continue(()))
    });
    progress.draw(true);
    progress.finish();
    let wall_seconds = start.elapsed().as_secs_f64();
    if !jobs.is_empty() {
        store.set_meta("wall_seconds", &format!("{:.3}", before + wall_seconds))?;
    }
    result?;
    let complete = runs_skipped + runs_finished == total_runs;
    Ok(Outcome { complete, runs_finished, runs_skipped, rows_discarded, wall_seconds })
}

/// Runs `jobs` (condition, run) on `workers` threads and hands every event to `sink` on the
/// calling thread, in the order they arrive. `sink` returning `Flow::Break` stops the workers
/// as an interruption would (runs under way are not finished; nothing more reaches `sink`);
/// an error from `sink` or from a run stops them and is returned.
pub fn execute(
    experiment: &Experiment,
    jobs: &[(Condition, usize)],
    workers: usize,
    sink: &mut dyn FnMut(Event) -> Result<Flow>,
) -> Result<()> {
    let stop = AtomicBool::new(false);
    let next = AtomicUsize::new(0);
    let (sender, receiver) = mpsc::channel::<Message>();
    let mut failure = None;
    std::thread::scope(|scope| -> Result<()> {
        for _ in 0..workers.max(1).min(jobs.len().max(1)) {
            let sender = sender.clone();
            let (stop, next) = (&stop, &next);
            scope.spawn(move || {
                let mut objective = experiment.problem().objective();
                loop {
                    if stop.load(Ordering::Relaxed) {
                        break;
                    }
                    let index = next.fetch_add(1, Ordering::Relaxed);
                    let Some((condition, run)) = jobs.get(index) else { break };
                    let started = Instant::now();
                    let mut send = |record: EpisodeRecord| -> bool {
                        !stop.load(Ordering::Relaxed)
                            && sender.send(Message::Event(Event::Episode(record))).is_ok()
                    };
                    match run_one(experiment, objective.as_mut(), condition, *run, &mut send) {
                        Ok(Some(seed)) => {
                            let seconds = started.elapsed().as_secs_f64();
                            let condition = condition.clone();
                            let event = Event::Finished { condition, run: *run, seed, seconds };
                            if sender.send(Message::Event(event)).is_err() {
                                break;
                            }
                        }
                        Ok(None) => break, // stopped
                        Err(e) => {
                            let _ = sender.send(Message::Failed(e));
                            break;
                        }
                    }
                }
            });
        }
        drop(sender);
        let mut done = false;
        loop {
            let event = match receiver.recv_timeout(Duration::from_millis(200)) {
                Ok(Message::Event(event)) => event,
                Ok(Message::Failed(e)) => {
                    stop.store(true, Ordering::Relaxed);
                    failure.get_or_insert(e);
                    continue;
                }
                Err(mpsc::RecvTimeoutError::Timeout) => Event::Tick,
                Err(mpsc::RecvTimeoutError::Disconnected) => break,
            };
            if done || failure.is_some() {
                continue;
            }
            match sink(event) {
                Ok(Flow::Continue(())) => {}
                Ok(Flow::Break(())) => {
                    done = true;
                    stop.store(true, Ordering::Relaxed);
                }
                Err(e) => {
                    stop.store(true, Ordering::Relaxed);
                    failure.get_or_insert(e);
                }
            }
        }
        Ok(())
    })?;
    match failure {
        Some(e) => Err(e),
        None => Ok(()),
    }
}

/// The optimizer settings of a paper condition (or the strong baseline's) for one run.
pub fn optimizer_config(
    experiment: &Experiment,
    space: &Space,
    condition: &Condition,
    seed: u64,
) -> OptimizerConfig {
    let mut config = OptimizerConfig::new(space.clone());
    config.direction = experiment.problem().direction();
    config.initial_points = experiment.initial_points;
    config.candidates = experiment.candidates;
    config.seed = seed;
    let condition = condition.base();
    if *condition == Condition::Strong {
        return config; // the library defaults: log-EI/UCB, local candidates, polishing
    }
    config.acquisition = match condition {
        Condition::Baseline(Baseline::Pi) => Acquisition::Pi { kappa: experiment.pi_kappa() },
        Condition::Baseline(Baseline::Ucb) => Acquisition::Ucb { lambda: experiment.ucb_lambda() },
        _ => Acquisition::Ei { kappa: 0.0 },
    };
    // The paper's acquisition at every ask, noisy returns or not.
    config.noisy_acquisition = None;
    config.polish_starts = 0;
    config.local_candidates = 0;
    // The paper's GP: one lengthscale, Matern 3/2, plain marginal likelihood.
    config.kernel = ibo_core::Kernel::Matern32;
    config.kernel_alternatives.clear();
    config.fit.lengthscales = ibo_core::fit::Lengthscales::Isotropic;
    config.fit.lengthscale_prior = false;
    config.output_warping = ibo_core::OutputWarping::None;
    // The paper's eqs. 3-4: a zero prior mean on the standardized returns.
    config.fit.prior_mean = ibo_core::PriorMean::Zero;
    // The noise floor these conditions were calibrated and run with (docs/results/calibration),
    // from before the library's default moved (issue 11); the paper names none.
    config.fit.noise_variance_bounds = PAPER_NOISE_VARIANCE_BOUNDS;
    config
}

/// The noise variance bounds of the paper's conditions (standardized output units).
pub const PAPER_NOISE_VARIANCE_BOUNDS: (f64, f64) = (1e-6, 1.0);

/// The session configuration of `condition` for the run seeded with `seed`.
pub fn session_config(
    experiment: &Experiment,
    space: &Space,
    condition: &Condition,
    seed: u64,
) -> SessionConfig {
    let optimizer = optimizer_config(experiment, space, condition, seed);
    match condition.base() {
        Condition::Strong => SessionConfig::library_default(optimizer),
        Condition::Interactive { mode, settings, .. } => {
            SessionConfig::new(optimizer, *mode, settings.clone())
        }
        Condition::Baseline(_) => {
            SessionConfig::new(optimizer, Mode::Baseline, MetricConfig::regular())
        }
        Condition::InFlight { .. } => unreachable!("base() is never InFlight"),
    }
}

/// Forwards each finished episode of one run as an [`EpisodeRecord`].
struct Forward<'a> {
    condition: &'a Condition,
    in_flight: usize,
    run: usize,
    started: Instant,
    send: &'a mut dyn FnMut(EpisodeRecord) -> bool,
}

impl Observer for Forward<'_> {
    fn starting(&mut self, _: &InteractiveOptimizer) -> std::result::Result<Flow, ObserverError> {
        self.started = Instant::now();
        Ok(Flow::Continue(()))
    }

    fn episode(
        &mut self,
        _: &InteractiveOptimizer,
        episode: &Episode,
    ) -> std::result::Result<Flow, ObserverError> {
        let record = EpisodeRecord {
            condition: self.condition.clone(),
            run: self.run,
            episode: episode.episode,
            source: episode.source,
            parameters: episode.x.clone(),
            episode_return: episode.y,
            best_so_far: episode.best_y,
            // With episodes in flight, the last start is not this episode's.
            seconds: if self.in_flight > 1 {
                episode.ask_seconds + episode.evaluation_seconds
            } else {
                self.started.elapsed().as_secs_f64()
            },
        };
        Ok(if (self.send)(record) { Flow::Continue(()) } else { Flow::Break(()) })
    }
}

/// One run of one condition on `objective`. `send` receives each finished episode and returns
/// whether to go on. Returns the run's seed, or `None` if `send` asked to stop.
pub fn run_one(
    experiment: &Experiment,
    objective: &mut dyn Objective,
    condition: &Condition,
    run: usize,
    send: &mut dyn FnMut(EpisodeRecord) -> bool,
) -> Result<Option<u64>> {
    let fail = |source: ibo_interactive::RunError| Error::Run {
        condition: condition.name(),
        run,
        source: Box::new(source),
    };
    let problem = experiment.problem();
    let space = problem.space();
    let seed = run_seed(experiment.seed(), run);
    let config = session_config(experiment, &space, condition, seed);
    let mut session = InteractiveOptimizer::new(config).map_err(|e| fail(e.into()))?;
    let settings = experiment.decision_maker;
    let dm_seed = Rng::stream(seed, DM_STREAM).next_u64();
    let mut dm: Box<dyn DecisionMaker> = if condition.base().mode().is_none() {
        Box::new(NoDecisionMaker)
    } else if let (DmKind::Rollout, Problem::Task(task)) = (settings.kind, &problem) {
        let rollout = RolloutSettings {
            dims: settings.dims,
            step: settings.step,
            noise_sd: settings.noise_sd,
            error_rate: settings.error_rate,
        };
        Box::new(
            RolloutDecisionMaker::new(task.task(), rollout, dm_seed)
                .expect("the config checked that the rollout DM reads this task"),
        )
    } else {
        let dm = SimulatedDecisionMaker::builder(problem.x_ref())
            .dims(settings.dims)
            .step(settings.step)
            .noise_sd(settings.noise_sd)
            .seed(dm_seed)
            .build(&space)
            .map_err(|e| fail(e.into()))?;
        Box::new(dm)
    };
    let mut forward =
        Forward { condition, in_flight: condition.in_flight(), run, started: Instant::now(), send };
    // q episodes at once come back in the order started (InOrder), so runs stay reproducible.
    let mut in_order = ibo_core::InOrder::new(objective, condition.in_flight());
    let summary = ibo_interactive::run::run_concurrent(
        &mut session,
        &mut in_order,
        dm.as_mut(),
        experiment.episodes,
        &mut [&mut forward],
    )
    .map_err(fail)?;
    Ok(if summary.stopped { None } else { Some(seed) })
}
