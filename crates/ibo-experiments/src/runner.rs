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
//! The paper's conditions run through [`InteractiveOptimizer::run_episode`] (Algorithm 1;
//! the baselines in [`Mode::Baseline`], which never consults the metric): EI, PI or UCB
//! maximized over candidates drawn from the PEI proposal, no polishing and no local
//! candidates. The strong baseline drives [`Optimizer::ask`]/[`Optimizer::tell`] with the
//! library's defaults (log-EI over quasi-random plus local candidates, polished by L-BFGS).

use crate::condition::{Baseline, Condition};
use crate::config::Experiment;
use crate::error::{Error, Result};
use crate::progress::Progress;
use crate::store::{EpisodeRecord, Store};
use ibo_core::{Acquisition, Optimizer, OptimizerConfig, Parameter, Rng, Space};
use ibo_interactive::{
    InteractiveOptimizer, MetricConfig, Mode, SessionConfig, SimulatedDecisionMaker,
};
use std::path::Path;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::mpsc;
use std::time::{Duration, Instant};

/// Stream index of the simulated DM's hand noise.
pub const DM_STREAM: u64 = 0x444d; // "DM"
/// Tag mixed into the run seed for the environment's per-episode seeds.
pub const EVALUATION_TAG: u64 = 0x4556_414c; // "EVAL"

/// The seed of run `run` (0-based) under the master seed.
pub fn run_seed(master: u64, run: usize) -> u64 {
    Rng::stream(master, run as u64).next_u64()
}

/// The environment seed of episode `episode` (0-based) in the run with `run_seed`.
pub fn evaluation_seed(run_seed: u64, episode: usize) -> u64 {
    Rng::stream(run_seed ^ EVALUATION_TAG, episode as u64).next_u64()
}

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

enum Message {
    Episode(EpisodeRecord),
    Finished { condition: String, run: usize, seed: u64, seconds: f64 },
    Failed(Error),
}

/// Runs the experiment into `dir` (created if needed). Refuses a folder with results unless
/// `options.resume`, and refuses to resume results of another config.
pub fn run(experiment: &Experiment, dir: &Path, options: &RunOptions) -> Result<Outcome> {
    let start = Instant::now();
    let store = Store::open(dir)?;
    let fingerprint = experiment.fingerprint();
    if store.has_results()? {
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
        let task = experiment.task();
        let names: Vec<String> = task.parameter_bounds().into_iter().map(|(n, _, _)| n).collect();
        store.set_meta("parameter_names", &serde_json::to_string(&names).expect("strings"))?;
    }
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
    store.set_meta("jobs", &workers.to_string())?;
    let mut progress =
        Progress::new(total_runs, runs_skipped, jobs.len() * experiment.episodes, options.progress);
    let stop = AtomicBool::new(false);
    let next = AtomicUsize::new(0);
    let (sender, receiver) = mpsc::channel::<Message>();
    let mut runs_finished = 0;
    let mut written = 0;
    let mut failure = None;
    let mut interrupted = false;
    std::thread::scope(|scope| -> Result<()> {
        for _ in 0..workers {
            let sender = sender.clone();
            let (jobs, stop, next) = (&jobs, &stop, &next);
            scope.spawn(move || {
                let task = experiment.task();
                loop {
                    if stop.load(Ordering::Relaxed) {
                        break;
                    }
                    let index = next.fetch_add(1, Ordering::Relaxed);
                    let Some((condition, run)) = jobs.get(index) else { break };
                    let started = Instant::now();
                    let mut send = |record: EpisodeRecord| -> bool {
                        !stop.load(Ordering::Relaxed)
                            && sender.send(Message::Episode(record)).is_ok()
                    };
                    match run_one(experiment, &task, condition, *run, &mut send) {
                        Ok(Some(seed)) => {
                            let seconds = started.elapsed().as_secs_f64();
                            let name = condition.name();
                            let message =
                                Message::Finished { condition: name, run: *run, seed, seconds };
                            if sender.send(message).is_err() {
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
        loop {
            match receiver.recv_timeout(Duration::from_millis(200)) {
                Ok(Message::Episode(record)) => {
                    if interrupted || failure.is_some() {
                        continue;
                    }
                    store.insert_episode(&record)?;
                    written += 1;
                    progress.episode_done();
                    if options.stop_after_episodes.is_some_and(|n| written >= n) {
                        interrupted = true;
                        stop.store(true, Ordering::Relaxed);
                    }
                }
                Ok(Message::Finished { condition, run, seed, seconds }) => {
                    if interrupted || failure.is_some() {
                        continue;
                    }
                    store.finish_run(&condition, run, seed, seconds)?;
                    runs_finished += 1;
                    progress.run_done();
                }
                Ok(Message::Failed(e)) => {
                    stop.store(true, Ordering::Relaxed);
                    failure.get_or_insert(e);
                }
                Err(mpsc::RecvTimeoutError::Timeout) => {}
                Err(mpsc::RecvTimeoutError::Disconnected) => break,
            }
            progress.draw(false);
        }
        Ok(())
    })
    .inspect_err(|_| stop.store(true, Ordering::Relaxed))?;
    progress.draw(true);
    progress.finish();
    let wall_seconds = start.elapsed().as_secs_f64();
    let before: f64 = store.meta("wall_seconds")?.and_then(|s| s.parse().ok()).unwrap_or(0.0);
    store.set_meta("wall_seconds", &format!("{:.3}", before + wall_seconds))?;
    if let Some(e) = failure {
        return Err(e);
    }
    let complete = runs_skipped + runs_finished == total_runs;
    Ok(Outcome { complete, runs_finished, runs_skipped, rows_discarded, wall_seconds })
}

/// The task's search space with its parameter names.
pub fn task_space(task: &ibo_envs::Task) -> Result<Space> {
    let parameters = task
        .parameter_bounds()
        .into_iter()
        .map(|(name, lower, upper)| Parameter::new(name, lower, upper))
        .collect();
    Space::new(parameters).map_err(|e| Error::Run {
        condition: "-".into(),
        run: 0,
        message: format!("the task's bounds do not form a search space: {e}"),
    })
}

/// The optimizer settings of a paper condition (or the strong baseline's) for one run.
pub fn optimizer_config(
    experiment: &Experiment,
    space: &Space,
    condition: &Condition,
    seed: u64,
) -> OptimizerConfig {
    let mut config = OptimizerConfig::new(space.clone());
    config.initial_points = experiment.initial_points;
    config.candidates = experiment.candidates;
    config.seed = seed;
    if *condition == Condition::Strong {
        return config; // the library defaults: log-EI, local candidates, polishing
    }
    config.acquisition = match condition {
        Condition::Baseline(Baseline::Pi) => Acquisition::Pi { kappa: experiment.pi_kappa() },
        Condition::Baseline(Baseline::Ucb) => Acquisition::Ucb { lambda: experiment.ucb_lambda() },
        _ => Acquisition::Ei { kappa: 0.0 },
    };
    config.polish_starts = 0;
    config.local_candidates = 0;
    config
}

/// One run of one condition. `send` receives each finished episode and returns whether to go
/// on. Returns the run's seed, or `None` if `send` asked to stop.
pub fn run_one(
    experiment: &Experiment,
    task: &ibo_envs::Task,
    condition: &Condition,
    run: usize,
    send: &mut dyn FnMut(EpisodeRecord) -> bool,
) -> Result<Option<u64>> {
    let name = condition.name();
    let fail = |message: String| Error::Run { condition: name.clone(), run, message };
    let space = task_space(task)?;
    let seed = run_seed(experiment.seed(), run);
    let mut best = f64::NEG_INFINITY;
    if *condition == Condition::Strong {
        let config = optimizer_config(experiment, &space, condition, seed);
        let mut optimizer = Optimizer::new(config).map_err(|e| fail(e.to_string()))?;
        for episode in 0..experiment.episodes {
            let started = Instant::now();
            let source = if optimizer.in_initial_design() { "init" } else { "bo" };
            let x = optimizer.ask().map_err(|e| fail(e.to_string()))?;
            let y = task
                .episode_return(&x, evaluation_seed(seed, episode))
                .map_err(|e| fail(e.to_string()))?;
            optimizer.tell(&x, y).map_err(|e| fail(e.to_string()))?;
            best = best.max(y);
            let record = EpisodeRecord {
                condition: name.clone(),
                run,
                episode,
                source: source.into(),
                parameters: x,
                episode_return: y,
                best_so_far: best,
                seconds: started.elapsed().as_secs_f64(),
            };
            if !send(record) {
                return Ok(None);
            }
        }
        return Ok(Some(seed));
    }
    let (mode, metric) = match condition {
        Condition::Interactive { mode, settings, .. } => (*mode, settings.clone()),
        _ => (Mode::Baseline, MetricConfig::regular()),
    };
    let config =
        SessionConfig::new(optimizer_config(experiment, &space, condition, seed), mode, metric);
    let mut session = InteractiveOptimizer::new(config).map_err(|e| fail(e.to_string()))?;
    let dm_settings = experiment.decision_maker;
    let mut dm = SimulatedDecisionMaker::builder(task.x_ref().to_vec())
        .dims(dm_settings.dims)
        .step(dm_settings.step)
        .noise_sd(dm_settings.noise_sd)
        .seed(Rng::stream(seed, DM_STREAM).next_u64())
        .build(&space)
        .map_err(|e| fail(format!("the simulated decision maker: {e}")))?;
    for episode in 0..experiment.episodes {
        let started = Instant::now();
        let mut env_error = None;
        let evaluate = |x: &[f64]| match task.episode_return(x, evaluation_seed(seed, episode)) {
            Ok(y) => y,
            Err(e) => {
                env_error = Some(e.to_string());
                f64::NAN // makes tell() fail; the environment's error is reported instead
            }
        };
        let result = session.run_episode(evaluate, &mut dm);
        if let Some(e) = env_error {
            return Err(fail(e));
        }
        let done = result.map_err(|e| fail(e.to_string()))?;
        best = best.max(done.y);
        let record = EpisodeRecord {
            condition: name.clone(),
            run,
            episode,
            source: done.source.name().into(),
            parameters: done.x,
            episode_return: done.y,
            best_so_far: best,
            seconds: started.elapsed().as_secs_f64(),
        };
        if !send(record) {
            return Ok(None);
        }
    }
    Ok(Some(seed))
}
