//! The session driver: one thread that owns the [`InteractiveOptimizer`], the task and the
//! store, and runs Algorithm 1 with the web page as the decision maker.
//!
//! Each episode is `next_step()`; an `Evaluate` step is rolled out, committed and told; a
//! `Query` waits for an [`Command::Answer`] from the HTTP layer. Every observation and every
//! answer is committed to the store before the view shows it and before the answer's HTTP
//! reply is sent. The driver re-implements no step of the algorithm: it only calls the loop's
//! `next_step`, `answer` and `tell` and the task's rollout.

use crate::error::{Error, Result};
use crate::evaluator::SharedEvaluator;
use crate::spec::{evaluation_seed, SessionSpec};
use crate::store::{Event, LoggedEvent, SessionStore};
use crate::view::{rows, EpisodeRow, Phase, QueryView, Status};
use ibo_envs::Task;
use ibo_interactive::{Feedback, InteractiveOptimizer, Source, Step};
use serde::Serialize;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, RecvTimeoutError, TryRecvError};
use std::sync::{Arc, RwLock};
use std::time::{Duration, Instant};
use tokio::sync::{broadcast, oneshot};

/// A rejected command, mapped to an HTTP status by the API layer.
#[derive(Debug, Clone, PartialEq)]
pub enum Rejection {
    /// 409: no query open, or another one than the answer names.
    Conflict(String),
    /// 422: the feedback does not fit the query (length, NaN, bounds, kind).
    Invalid(String),
    /// 503: the loop has stopped on an error.
    Unavailable(String),
}

/// What the driver did with an answer.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AnswerOutcome {
    /// The query's episode.
    pub episode: usize,
    /// True for a skip: the episode runs a BO step instead.
    pub skipped: bool,
    /// The evaluated episode (absent for a skip).
    pub row: Option<EpisodeRow>,
    /// Wall time of the rollout, ms (0 for a skip).
    pub evaluation_ms: f64,
    /// Wall time from receiving the answer to the reply, ms (validation, two commits, the
    /// rollout, `tell`).
    pub server_ms: f64,
}

/// A request from the HTTP layer.
pub enum Command {
    /// Answer the query of `episode` with `feedback`.
    Answer {
        episode: usize,
        feedback: Feedback,
        received: Instant,
        reply: oneshot::Sender<std::result::Result<AnswerOutcome, Rejection>>,
    },
}

/// A server-sent event: its name and JSON data.
#[derive(Debug, Clone)]
pub struct Update {
    pub event: &'static str,
    pub data: Arc<str>,
}

/// The state the HTTP layer reads: status and history, updated only after commits.
pub struct View {
    pub status: Status,
    pub history: Vec<EpisodeRow>,
    /// The committed log, for exports.
    pub events: Vec<LoggedEvent>,
}

/// Everything the driver thread and the HTTP handlers share.
pub struct Shared {
    pub view: RwLock<View>,
    pub updates: broadcast::Sender<Update>,
    pub stop: AtomicBool,
}

impl Shared {
    /// A shared state showing `history` in `phase`.
    pub fn new(events: Vec<LoggedEvent>, budget: usize) -> Self {
        let history = rows(&events);
        let status = Status::of(Phase::Starting, &history, budget, 0);
        let (updates, _) = broadcast::channel(256);
        let view = RwLock::new(View { status, history, events });
        Self { view, updates, stop: AtomicBool::new(false) }
    }

    /// Keeps a committed event for exports.
    fn record(&self, logged: LoggedEvent) {
        self.view.write().expect("view lock").events.push(logged);
    }

    /// The current status.
    pub fn status(&self) -> Status {
        self.view.read().expect("view lock").status.clone()
    }

    /// Sets the phase (and optionally appends a committed row), then tells every listener.
    fn publish(&self, phase: Phase, row: Option<EpisodeRow>) {
        let (status, row) = {
            let mut view = self.view.write().expect("view lock");
            if let Some(row) = &row {
                view.history.push(row.clone());
            }
            let revision = view.status.revision + 1;
            view.status = Status::of(phase, &view.history, view.status.budget, revision);
            (view.status.clone(), row)
        };
        let (event, data) = match row {
            Some(row) => ("episode", serde_json::json!({ "status": status, "row": row })),
            None => ("status", serde_json::json!({ "status": status })),
        };
        // No listener is fine.
        let _ = self.updates.send(Update { event, data: data.to_string().into() });
    }
}

/// The driver thread's state.
pub struct Driver {
    spec: SessionSpec,
    task: Task,
    session: InteractiveOptimizer,
    store: Box<dyn SessionStore>,
    shared: Arc<Shared>,
    commands: Receiver<Command>,
    /// The committed answer of the current episode, shown with its observation.
    last_answer: Option<(usize, Feedback)>,
    /// Where returns come from when not from the task's own simulator.
    evaluator: Option<SharedEvaluator>,
}

impl Driver {
    /// A driver continuing `session` (restored from `store`'s log, whose `events` the view
    /// shows).
    pub fn new(
        session: InteractiveOptimizer,
        store: Box<dyn SessionStore>,
        shared: Arc<Shared>,
        commands: Receiver<Command>,
        evaluator: Option<SharedEvaluator>,
    ) -> Result<Self> {
        let spec = store.spec().clone();
        let task = spec.task()?;
        let last = shared.view.read().expect("view lock").events.last().cloned();
        let last_answer = match last.map(|e| e.event) {
            Some(Event::Answer { episode, feedback }) => Some((episode, feedback)),
            _ => None,
        };
        Ok(Self { spec, task, session, store, shared, commands, last_answer, evaluator })
    }

    fn stopped(&self) -> bool {
        self.shared.stop.load(Ordering::SeqCst)
    }

    /// Runs the session until the budget is spent, then answers commands until the server
    /// stops. A failure is shown on the page and answered with 503.
    pub fn run(mut self) {
        if let Err(error) = self.run_episodes() {
            let message = format!(
                "{error}. The last saved step is kept: restart `ibo serve` on the same file to \
                 resume"
            );
            self.shared.publish(Phase::Failed { message: message.clone() }, None);
            self.refuse_until_stopped(Rejection::Unavailable(message));
            return;
        }
        if self.stopped() {
            return;
        }
        self.shared.publish(Phase::Finished, None);
        let message = format!(
            "the session is finished ({} of {} episodes); start a new one with another --session",
            self.session.episode(),
            self.spec.episodes
        );
        self.refuse_until_stopped(Rejection::Conflict(message));
    }

    fn refuse_until_stopped(&self, rejection: Rejection) {
        while !self.stopped() {
            match self.commands.recv_timeout(Duration::from_millis(100)) {
                Ok(Command::Answer { reply, .. }) => {
                    let _ = reply.send(Err(rejection.clone()));
                }
                Err(RecvTimeoutError::Timeout) => {}
                Err(RecvTimeoutError::Disconnected) => return,
            }
        }
    }

    fn run_episodes(&mut self) -> Result<()> {
        while self.session.episode() < self.spec.episodes && !self.stopped() {
            let episode = self.session.episode();
            if self.session.open_step().is_none() {
                self.shared.publish(Phase::Running { episode, source: None, x: None }, None);
            }
            match self.session.next_step()? {
                Step::Evaluate { x, source } => {
                    self.evaluate(x, source)?;
                    self.refuse_stale_answers();
                }
                Step::Query(query) => {
                    let history = self.shared.view.read().expect("view lock").history.clone();
                    let view = QueryView::new(&query, &history);
                    self.shared.publish(Phase::Waiting { query: view }, None);
                    self.wait_for_answer(episode)?;
                }
            }
        }
        Ok(())
    }

    /// Answers arriving while no query is open are refused with 409.
    fn refuse_stale_answers(&self) {
        loop {
            match self.commands.try_recv() {
                Ok(Command::Answer { reply, episode, .. }) => {
                    let message = format!(
                        "no query is open for episode {episode}: the optimizer is running \
                         episode {}; reload the state and answer the next query",
                        self.session.episode()
                    );
                    let _ = reply.send(Err(Rejection::Conflict(message)));
                }
                Err(TryRecvError::Empty | TryRecvError::Disconnected) => return,
            }
        }
    }

    /// Blocks until a valid answer for the query of `episode` is committed (and, unless it is a
    /// skip, evaluated, committed and told), refusing invalid and stale answers.
    fn wait_for_answer(&mut self, episode: usize) -> Result<()> {
        loop {
            if self.stopped() {
                return Ok(());
            }
            let command = match self.commands.recv_timeout(Duration::from_millis(100)) {
                Ok(command) => command,
                Err(RecvTimeoutError::Timeout) => continue,
                Err(RecvTimeoutError::Disconnected) => {
                    self.shared.stop.store(true, Ordering::SeqCst);
                    return Ok(());
                }
            };
            let Command::Answer { episode: answered, feedback, received, reply } = command;
            if answered != episode {
                let message = format!(
                    "the answer is for episode {answered}, but the open query is episode \
                     {episode}; that query was already answered"
                );
                let _ = reply.send(Err(Rejection::Conflict(message)));
                continue;
            }
            let x_user = match self.session.answer(feedback.clone()) {
                Ok(x_user) => x_user,
                Err(error) => {
                    let _ = reply.send(Err(Rejection::Invalid(error.to_string())));
                    continue;
                }
            };
            let state = serde_json::to_string(&self.session)?;
            let answer = Event::Answer { episode, feedback: feedback.clone() };
            match self.store.append(&answer, &state) {
                Ok(logged) => self.shared.record(logged),
                Err(error) => {
                    let _ = reply.send(Err(Rejection::Unavailable(error.to_string())));
                    return Err(error);
                }
            }
            self.last_answer = Some((episode, feedback));
            let outcome = match x_user {
                None => AnswerOutcome {
                    episode,
                    skipped: true,
                    row: None,
                    evaluation_ms: 0.0,
                    server_ms: received.elapsed().as_secs_f64() * 1e3,
                },
                Some(x) => match self.evaluate(x, Source::Dm) {
                    Ok(row) => AnswerOutcome {
                        episode,
                        skipped: false,
                        evaluation_ms: row.evaluation_ms,
                        row: Some(row),
                        server_ms: received.elapsed().as_secs_f64() * 1e3,
                    },
                    Err(error) => {
                        let _ = reply.send(Err(Rejection::Unavailable(error.to_string())));
                        return Err(error);
                    }
                },
            };
            let _ = reply.send(Ok(outcome));
            return Ok(());
        }
    }

    /// Rolls out `x`, tells the loop, commits the observation and shows it.
    fn evaluate(&mut self, x: Vec<f64>, source: Source) -> Result<EpisodeRow> {
        let episode = self.session.episode();
        let running = Phase::Running { episode, source: Some(source), x: Some(x.clone()) };
        self.shared.publish(running, None);
        let seed = evaluation_seed(self.spec.seed(), episode);
        let start = Instant::now();
        let y = match &self.evaluator {
            Some(evaluator) => evaluator.evaluate(&x, seed).map_err(Error::Evaluation)?,
            None => self.task.episode_return(&x, seed)?,
        };
        let evaluation_ms = start.elapsed().as_secs_f64() * 1e3;
        self.session.tell(&x, y)?;
        let state = serde_json::to_string(&self.session)?;
        let event = Event::Observation { episode, x, y, source, seed, evaluation_ms };
        let logged = self.store.append(&event, &state)?;
        let row = rows(std::slice::from_ref(&logged)).pop().expect("one observation");
        self.shared.record(logged);
        let best_y = {
            let view = self.shared.view.read().expect("view lock");
            view.history.last().map_or(y, |r| r.best_y.max(y))
        };
        let feedback = self.last_answer.take().filter(|(e, _)| *e == episode).map(|(_, f)| f);
        let row = EpisodeRow { best_y, feedback, ..row };
        let next = Phase::Running { episode: episode + 1, source: None, x: None };
        self.shared.publish(next, Some(row.clone()));
        Ok(row)
    }
}
