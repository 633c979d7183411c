//! The run loop: the one place where a step of Algorithm 1 is taken.
//!
//! [`run`] drives an [`InteractiveOptimizer`] for a budget of episodes: it starts each episode
//! (`next_step`), asks the [`DecisionMaker`] when the metric fires, evaluates the point with the
//! [`Objective`] and tells the value. Front ends do not take steps themselves; they add
//! [`Observer`]s (progress output, JSON lines, the experiment store, the web driver) that see
//! each stage and may stop the run (in the style of argmin's `Executor` with observers).
//!
//! Failure keeps what was recorded: an objective error, a non-finite value, a DM answer that
//! the session refuses or an observer error ends the run with a [`RunError`] that keeps its
//! cause; the open step stays open in the session, so a saved session resumes at that step.
//!
//! [`run_concurrent`] is the same loop for a [`ConcurrentObjective`] (several workers): it
//! keeps up to `capacity()` evaluations running, starting each further one with
//! [`InteractiveOptimizer::next_concurrent_step`], and tells the values in the order they come
//! back. [`run`] is `run_concurrent` with one evaluation at a time ([`InOrder`]), so both
//! take the same steps. Evaluations that a restored session holds in flight are submitted
//! again first. A worker that died has its point re-issued or abandoned by the objective
//! ([`Outcome`]); the observers hear of it ([`Observer::lost`]). A stop (observer or DM)
//! starts nothing new but waits for the evaluations running and tells them.
//!
//! ```
//! use ibo_core::{Direction, OptimizerConfig, Space};
//! use ibo_interactive::run::{run, Observer};
//! use ibo_interactive::*;
//! # fn main() -> std::result::Result<(), Box<dyn std::error::Error>> {
//! let space = Space::from_bounds(&[(-5.0, 5.0), (-5.0, 5.0)])?;
//! let mut optimizer = OptimizerConfig::new(space.clone());
//! optimizer.direction = Direction::Minimize;
//! optimizer.initial_points = 4;
//! optimizer.candidates = 64;
//! let config = SessionConfig::new(optimizer, Mode::Mixture, MetricConfig::Regular { every: 5 });
//! let mut session = InteractiveOptimizer::new(config)?;
//! let mut dm = SimulatedDecisionMaker::builder(vec![1.0, 1.0]).build(&space)?;
//! let mut sphere = |x: &[f64]| (x[0] - 1.0).powi(2) + (x[1] - 1.0).powi(2);
//! let summary = run(&mut session, &mut sphere, &mut dm, 8, &mut [])?;
//! assert_eq!(summary.episodes, 8);
//! assert_eq!(session.sources()[5], Source::Dm); // episode 5 asked the DM
//! # Ok(())
//! # }
//! ```

use crate::decision_maker::{DecisionMaker, Query, Reply};
use crate::error::Error;
use crate::feedback::Feedback;
use crate::session::{Episode, InteractiveOptimizer, Source, Step};
use ibo_core::objective::{
    evaluation_seed, ConcurrentObjective, EvalContext, InOrder, Objective, ObjectiveError, Outcome,
};
use std::collections::BTreeMap;
use std::ops::ControlFlow;
use std::time::Instant;

/// An observer's own failure (e.g. the store could not commit), kept as the run's cause.
pub type ObserverError = Box<dyn std::error::Error + Send + Sync + 'static>;

/// Whether the run goes on after an observer has seen a stage.
pub type Flow = ControlFlow<()>;

/// Sees each stage of the run; every method has a default that does nothing and goes on.
/// Returning `Flow::Break(())` stops the run after the stage (the session keeps what it has);
/// an error ends it with [`RunError::Observer`].
pub trait Observer {
    /// An episode is about to start (no step of it is open yet, or one was restored open;
    /// other episodes may be running in a concurrent run). Not called by
    /// [`run_episode`].
    fn starting(&mut self, _session: &InteractiveOptimizer) -> Result<Flow, ObserverError> {
        Ok(Flow::Continue(()))
    }

    /// The DM is about to be shown `query`.
    fn querying(
        &mut self,
        _session: &InteractiveOptimizer,
        _query: &Query,
    ) -> Result<(), ObserverError> {
        Ok(())
    }

    /// The session accepted the DM's `feedback` for `episode` (a skip included); the session's
    /// state now holds it. Called before the point it produced is evaluated, so a store can
    /// make the answer durable first.
    fn answered(
        &mut self,
        _session: &InteractiveOptimizer,
        _episode: usize,
        _feedback: &Feedback,
    ) -> Result<(), ObserverError> {
        Ok(())
    }

    /// `x` from `source` is about to be evaluated.
    fn evaluating(
        &mut self,
        _session: &InteractiveOptimizer,
        _x: &[f64],
        _source: Source,
    ) -> Result<(), ObserverError> {
        Ok(())
    }

    /// The evaluation of `x` was lost (its worker died): `reissued` if it runs again on
    /// another worker, otherwise it has been abandoned in the session.
    fn lost(
        &mut self,
        _session: &InteractiveOptimizer,
        _x: &[f64],
        _error: &ObjectiveError,
        _reissued: bool,
    ) -> Result<(), ObserverError> {
        Ok(())
    }

    /// `episode` was evaluated and told; the session's state includes it.
    fn episode(
        &mut self,
        _session: &InteractiveOptimizer,
        _episode: &Episode,
    ) -> Result<Flow, ObserverError> {
        Ok(Flow::Continue(()))
    }
}

/// Why a run ended early. The session keeps every told episode and its open step.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The objective failed at `x`; `source` is its error.
    #[error("evaluation {} of {objective}", episode + 1)]
    Objective {
        /// 0-based episode index (the message counts from 1).
        episode: usize,
        /// The objective's description.
        objective: String,
        /// The point it was asked for.
        x: Vec<f64>,
        /// What went wrong.
        #[source]
        source: ObjectiveError,
    },
    /// A concurrent objective failed as a whole (its workers cannot run).
    #[error("{objective} failed")]
    Workers {
        /// The objective's description.
        objective: String,
        /// What went wrong.
        #[source]
        source: ObjectiveError,
    },
    /// The objective returned a value that is not a finite number.
    #[error(
        "evaluation {} of {objective} returned {y}, which is not a finite number; return a \
         finite value, or an error for a point that cannot be evaluated",
        episode + 1
    )]
    NonFinite {
        /// 0-based episode index.
        episode: usize,
        /// The objective's description.
        objective: String,
        /// The value.
        y: f64,
    },
    /// The session refused a call (an invalid DM answer, a numerical failure of the ask).
    #[error(transparent)]
    Session(#[from] Error),
    /// An observer failed (e.g. the store could not commit).
    #[error("{stage}")]
    Observer {
        /// The stage it failed at.
        stage: &'static str,
        /// Its error.
        #[source]
        source: ObserverError,
    },
    /// `InteractiveOptimizer::run_episode` was stopped by the decision maker.
    #[error("the decision maker stopped the run with the query still open")]
    Stopped,
}

/// What a [`run`] did.
#[derive(Debug, Clone, PartialEq)]
pub struct RunSummary {
    /// Episodes completed by this call.
    pub episodes: usize,
    /// Whether an observer or the DM stopped the run before the budget.
    pub stopped: bool,
}

fn observed<T>(stage: &'static str, result: Result<T, ObserverError>) -> Result<T, RunError> {
    result.map_err(|source| RunError::Observer { stage, source })
}

/// Runs episodes until the session has completed `budget` (counting episodes completed before,
/// so a resumed session runs only what is left), an observer stops it, or something fails.
pub fn run(
    session: &mut InteractiveOptimizer,
    objective: &mut dyn Objective,
    dm: &mut dyn DecisionMaker,
    budget: usize,
    observers: &mut [&mut dyn Observer],
) -> Result<RunSummary, RunError> {
    let mut one = InOrder::new(objective, 1);
    drive(session, &mut one, dm, budget, observers, Hooks::All, &mut None)
}

/// [`run`] with up to `objective.capacity()` evaluations at once (see the [module docs](self)).
/// `budget` counts told episodes; abandoned ones do not count.
pub fn run_concurrent(
    session: &mut InteractiveOptimizer,
    objective: &mut dyn ConcurrentObjective,
    dm: &mut dyn DecisionMaker,
    budget: usize,
    observers: &mut [&mut dyn Observer],
) -> Result<RunSummary, RunError> {
    drive(session, objective, dm, budget, observers, Hooks::All, &mut None)
}

/// One episode of Algorithm 1. Returns `None` when the DM stopped with the query open.
///
/// 1. `next_step()`: a design point, a BO point, or a query (the metric decided).
/// 2. After a query: the DM's reply, validated by the session (`answer`); a refused answer is
///    given back to the DM ([`DecisionMaker::refused`]), which may answer again. A skip runs
///    this episode's BO step.
/// 3. The objective's value at the point, with the episode's [`EvalContext`], then `tell`.
///
/// Observers' `starting` is not called. A session restored with points in flight has them
/// evaluated too, before its next episode.
pub fn run_episode(
    session: &mut InteractiveOptimizer,
    objective: &mut dyn Objective,
    dm: &mut dyn DecisionMaker,
    observers: &mut [&mut dyn Observer],
) -> Result<Option<Episode>, RunError> {
    let mut one = InOrder::new(objective, 1);
    let mut last = None;
    let budget = session.episode() + 1;
    drive(session, &mut one, dm, budget, observers, Hooks::NoStarting, &mut last)?;
    Ok(last)
}

/// An episode handed to the objective, until its value comes back.
struct Started {
    source: Source,
    feedback: Option<Feedback>,
    ask_seconds: f64,
}

/// Which observer hooks [`drive`] calls.
#[derive(Clone, Copy, PartialEq)]
enum Hooks {
    All,
    /// All but `starting` ([`run_episode`]).
    NoStarting,
}

/// The loop of [`run`] and [`run_concurrent`]; `last` receives the last episode told.
fn drive(
    session: &mut InteractiveOptimizer,
    objective: &mut dyn ConcurrentObjective,
    dm: &mut dyn DecisionMaker,
    budget: usize,
    observers: &mut [&mut dyn Observer],
    hooks: Hooks,
    last: &mut Option<Episode>,
) -> Result<RunSummary, RunError> {
    let capacity = objective.capacity().max(1);
    let run_seed = session.config().optimizer.seed;
    let context =
        |ticket: usize| EvalContext { episode: ticket, seed: evaluation_seed(run_seed, ticket) };
    let mut running: BTreeMap<usize, Started> = BTreeMap::new();
    // What a restored session holds in flight runs again first.
    for flight in session.in_flight().to_vec() {
        for observer in observers.iter_mut() {
            observed("evaluation", observer.evaluating(session, &flight.x, flight.source))?;
        }
        submit(objective, &flight.x, context(flight.ticket))?;
        let started = Started { source: flight.source, feedback: None, ask_seconds: 0.0 };
        running.insert(flight.ticket, started);
    }
    // Whether the open evaluation (if any) is already with the objective: then the next
    // episode starts beside it.
    let mut open_submitted = false;
    let (mut episodes, mut stopping) = (0, false);
    loop {
        while !stopping && running.len() < capacity && session.episode() + running.len() < budget {
            if hooks == Hooks::All {
                for observer in observers.iter_mut() {
                    if observed("observer", observer.starting(session))?.is_break() {
                        stopping = true;
                        break;
                    }
                }
            }
            if stopping {
                break;
            }
            let Some((x, started)) = start(session, dm, observers, open_submitted)? else {
                stopping = true;
                break;
            };
            let ticket = session.ticket();
            submit(objective, &x, context(ticket))?;
            running.insert(ticket, started);
            open_submitted = true;
        }
        if running.is_empty() {
            break;
        }
        let done = objective
            .wait()
            .map_err(|source| RunError::Workers { objective: objective.describe(), source })?;
        let ticket = done.context.episode;
        let y = match done.outcome {
            Outcome::Value(y) => y,
            Outcome::Failed(source) => {
                return Err(RunError::Objective {
                    episode: ticket,
                    objective: objective.describe(),
                    x: done.x,
                    source,
                })
            }
            Outcome::Reissued(error) => {
                for observer in observers.iter_mut() {
                    observed("lost", observer.lost(session, &done.x, &error, true))?;
                }
                continue;
            }
            Outcome::Abandoned(error) => {
                running.remove(&ticket);
                session.abandon_ticket(ticket)?;
                for observer in observers.iter_mut() {
                    observed("lost", observer.lost(session, &done.x, &error, false))?;
                }
                continue;
            }
        };
        if !y.is_finite() {
            return Err(RunError::NonFinite {
                episode: ticket,
                objective: objective.describe(),
                y,
            });
        }
        let Some(started) = running.remove(&ticket) else {
            return Err(RunError::Workers {
                objective: objective.describe(),
                source: ObjectiveError::fatal(format!(
                    "a value came back for episode {} that is not running",
                    ticket + 1
                )),
            });
        };
        session.tell_ticket(ticket, y)?;
        let best_y = session.optimizer().best().map_or(y, |best| best.y);
        let Started { source, feedback, ask_seconds } = started;
        let episode = Episode {
            episode: session.episode() - 1,
            ticket,
            x: done.x,
            y,
            best_y,
            source,
            feedback,
            seed: done.context.seed,
            ask_seconds,
            evaluation_seconds: done.seconds,
        };
        episodes += 1;
        for observer in observers.iter_mut() {
            stopping |= observed("episode", observer.episode(session, &episode))?.is_break();
        }
        *last = Some(episode);
    }
    Ok(RunSummary { episodes, stopped: stopping && session.episode() < budget })
}

fn submit(
    objective: &mut dyn ConcurrentObjective,
    x: &[f64],
    context: EvalContext,
) -> Result<(), RunError> {
    objective.submit(x, &context).map_err(|source| RunError::Objective {
        episode: context.episode,
        objective: objective.describe(),
        x: x.to_vec(),
        source,
    })
}

/// Starts one episode: the next step (beside the open evaluation if `beside`), the DM's
/// answer after a query (a refused answer is given back to the DM, which may answer again; a
/// skip runs this episode's BO step), and the observers' `evaluating`. `None` when the DM
/// stopped with the query open.
fn start(
    session: &mut InteractiveOptimizer,
    dm: &mut dyn DecisionMaker,
    observers: &mut [&mut dyn Observer],
    beside: bool,
) -> Result<Option<(Vec<f64>, Started)>, RunError> {
    let started = Instant::now();
    let step = if beside { session.next_concurrent_step()? } else { session.next_step()? };
    let (x, source, feedback) = match step {
        Step::Evaluate { x, source } => (x, source, None),
        Step::Query(query) => {
            for observer in observers.iter_mut() {
                observed("query", observer.querying(session, &query))?;
            }
            let (feedback, x_user) = loop {
                let feedback = match dm.respond(&query) {
                    Reply::Answer(feedback) => feedback,
                    Reply::Stop => return Ok(None),
                };
                match session.answer(feedback.clone()) {
                    Ok(x_user) => break (feedback, x_user),
                    Err(error) if dm.refused(&query, &error) => continue,
                    Err(error) => return Err(error.into()),
                }
            };
            let ticket = session.ticket();
            for observer in observers.iter_mut() {
                observed("answer", observer.answered(session, ticket, &feedback))?;
            }
            match x_user {
                Some(x) => (x, Source::Dm, Some(feedback)),
                None => match session.next_step()? {
                    Step::Evaluate { x, source } => (x, source, Some(feedback)),
                    Step::Query(_) => unreachable!("a skipped query is followed by its BO step"),
                },
            }
        }
    };
    for observer in observers.iter_mut() {
        observed("evaluation", observer.evaluating(session, &x, source))?;
    }
    let ask_seconds = started.elapsed().as_secs_f64();
    Ok(Some((x, Started { source, feedback, ask_seconds })))
}
