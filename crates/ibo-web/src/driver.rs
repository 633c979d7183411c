//! The session driver: one thread that owns the [`InteractiveOptimizer`], the task and the
//! store, and runs Algorithm 1 through the one run loop ([`ibo_interactive::run()`]) with the
//! web page as the decision maker.
//!
//! The driver takes no step of the algorithm itself. It gives the run loop a decision maker
//! ([`WebDecisionMaker`]) that waits for an [`Command::Answer`] from the HTTP layer, and an
//! observer ([`Recorder`]) that commits every answer and every observation to the store before
//! the view shows it and before the answer's HTTP reply is sent.

use crate::error::Result;
use crate::objective::{SharedConcurrent, SharedObjective};
use crate::spec::SessionSpec;
use crate::store::{Event, LoggedEvent, SessionStore};
use crate::view::{rows, EpisodeRow, InFlightView, Phase, QueryView, Status};
use ibo_core::objective::{ConcurrentObjective, InOrder, Objective, Threads};
use ibo_envs::Task;
use ibo_interactive::run::{Flow, Observer, ObserverError};
use ibo_interactive::{
    DecisionMaker, Episode, Feedback, InteractiveOptimizer, Query, Reply, Source, Step,
};
use serde::Serialize;
use std::cell::RefCell;
use std::rc::Rc;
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
        /// The query's episode.
        episode: usize,
        /// The answer.
        feedback: Feedback,
        /// When the HTTP layer received it.
        received: Instant,
        /// Where the outcome goes once the episode is committed.
        reply: oneshot::Sender<std::result::Result<AnswerOutcome, Rejection>>,
    },
}

/// A server-sent event: its name and JSON data.
#[derive(Debug, Clone)]
pub struct Update {
    /// The event's name (`status`, `episode`).
    pub event: &'static str,
    /// Its JSON.
    pub data: Arc<str>,
}

/// The state the HTTP layer reads: status and history, updated only after commits.
pub struct View {
    /// The status line.
    pub status: Status,
    /// Episodes started and not yet observed (with several in flight), by ticket.
    pub in_flight: std::collections::BTreeMap<usize, InFlightView>,
    /// One row per committed episode.
    pub history: Vec<EpisodeRow>,
    /// The committed log, for exports.
    pub events: Vec<LoggedEvent>,
}

/// Everything the driver thread and the HTTP handlers share.
pub struct Shared {
    /// What the page shows.
    pub view: RwLock<View>,
    /// The server-sent events.
    pub updates: broadcast::Sender<Update>,
    /// Set when the server stops.
    pub stop: AtomicBool,
}

impl Shared {
    /// A shared state showing `history` in `phase`.
    pub fn new(events: Vec<LoggedEvent>, budget: usize) -> Self {
        let history = rows(&events);
        let in_flight: std::collections::BTreeMap<usize, InFlightView> =
            crate::replay::unobserved(&events)
                .into_iter()
                .map(|(ticket, x)| (ticket, InFlightView { episode: ticket, x }))
                .collect();
        let mut status = Status::of(Phase::Starting, &history, budget, 0);
        status.in_flight = in_flight.values().cloned().collect();
        let (updates, _) = broadcast::channel(256);
        let view = RwLock::new(View { status, in_flight, history, events });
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
            view.status.in_flight = view.in_flight.values().cloned().collect();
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

/// An answer's HTTP reply, held until the episode it produced is committed.
struct PendingReply {
    episode: usize,
    received: Instant,
    reply: oneshot::Sender<std::result::Result<AnswerOutcome, Rejection>>,
}

/// What the decision maker and the recorder share on the driver thread.
struct Link {
    shared: Arc<Shared>,
    store: Box<dyn SessionStore>,
    commands: Receiver<Command>,
    pending: Option<PendingReply>,
    /// The committed answers by ticket, each shown with its observation, with the number of
    /// episodes observed when it was given.
    answers: std::collections::BTreeMap<usize, (Feedback, usize)>,
    /// Several episodes in flight (or a log that had them): every start is logged
    /// ([`Event::Started`]) and an answer is acknowledged once committed, not once its
    /// episode is.
    concurrent: bool,
    /// The tickets logged as started.
    started: std::collections::BTreeSet<usize>,
    /// Points of a restored session still to be submitted again (already logged).
    resubmitting: usize,
}

impl Link {
    fn stopped(&self) -> bool {
        self.shared.stop.load(Ordering::SeqCst)
    }

    /// Answers the held reply with `result`, if one is held.
    fn reply(&mut self, result: std::result::Result<AnswerOutcome, Rejection>) {
        if let Some(pending) = self.pending.take() {
            let _ = pending.reply.send(result);
        }
    }

    /// Answers arriving while no query is open are refused with 409.
    fn refuse_stale_answers(&self, running: usize) {
        loop {
            match self.commands.try_recv() {
                Ok(Command::Answer { reply, episode, .. }) => {
                    let message = format!(
                        "no query is open for episode {episode} (it was answered already, or is \
                         not asked yet): the optimizer is running episode {running}; reload \
                         the state and answer the next query"
                    );
                    let _ = reply.send(Err(Rejection::Conflict(message)));
                }
                Err(TryRecvError::Empty | TryRecvError::Disconnected) => return,
            }
        }
    }

    /// Commits `event` with the session's state and keeps it for exports.
    fn commit(&mut self, event: &Event, session: &InteractiveOptimizer) -> Result<LoggedEvent> {
        let state = serde_json::to_string(session)?;
        let logged = self.store.append(event, &state)?;
        self.shared.record(logged.clone());
        Ok(logged)
    }
}

/// The page as the run loop's decision maker: waits for the answer to the open query,
/// refusing answers to other episodes (409) and, through [`DecisionMaker::refused`], answers
/// the session refuses (422); stops with the query open when the server stops.
struct WebDecisionMaker(Rc<RefCell<Link>>);

impl DecisionMaker for WebDecisionMaker {
    fn respond(&mut self, query: &Query) -> Reply {
        let episode = query.episode();
        loop {
            let link = self.0.borrow();
            if link.stopped() {
                return Reply::Stop;
            }
            let command = match link.commands.recv_timeout(Duration::from_millis(100)) {
                Ok(command) => command,
                Err(RecvTimeoutError::Timeout) => continue,
                Err(RecvTimeoutError::Disconnected) => {
                    link.shared.stop.store(true, Ordering::SeqCst);
                    return Reply::Stop;
                }
            };
            drop(link);
            let Command::Answer { episode: answered, feedback, received, reply } = command;
            if answered != episode {
                let message = format!(
                    "the answer is for episode {answered}, but the open query is episode \
                     {episode}; that query was already answered"
                );
                let _ = reply.send(Err(Rejection::Conflict(message)));
                continue;
            }
            self.0.borrow_mut().pending = Some(PendingReply { episode, received, reply });
            return Reply::Answer(feedback);
        }
    }

    fn refused(&mut self, _query: &Query, error: &ibo_interactive::Error) -> bool {
        self.0.borrow_mut().reply(Err(Rejection::Invalid(error.to_string())));
        true
    }
}

/// The run loop's observer on the web side: commits answers and observations, then shows them.
struct Recorder(Rc<RefCell<Link>>);

impl Observer for Recorder {
    /// An abandoned episode is logged as such (the loop gave up its ticket), so a replay
    /// gives it up too; a re-issued one stays in flight.
    fn lost(
        &mut self,
        session: &InteractiveOptimizer,
        _x: &[f64],
        _error: &ibo_core::ObjectiveError,
        reissued: bool,
    ) -> std::result::Result<(), ObserverError> {
        if reissued {
            return Ok(());
        }
        let mut link = self.0.borrow_mut();
        let open = match session.open_step() {
            Some(Step::Evaluate { .. }) => Some(session.ticket()),
            _ => None,
        };
        let live: std::collections::BTreeSet<usize> =
            session.in_flight().iter().map(|f| f.ticket).chain(open).collect();
        let gone: Vec<usize> = {
            let view = link.shared.view.read().expect("view lock");
            view.in_flight.keys().copied().filter(|t| !live.contains(t)).collect()
        };
        for ticket in gone {
            link.commit(&Event::Abandoned { ticket }, session).map_err(Box::new)?;
            link.shared.view.write().expect("view lock").in_flight.remove(&ticket);
        }
        let phase = link.shared.status().phase;
        link.shared.publish(phase, None);
        Ok(())
    }

    fn starting(
        &mut self,
        session: &InteractiveOptimizer,
    ) -> std::result::Result<Flow, ObserverError> {
        let link = self.0.borrow();
        if link.stopped() {
            return Ok(Flow::Break(()));
        }
        if session.open_step().is_none() {
            let phase = Phase::Running { episode: session.episode(), source: None, x: None };
            link.shared.publish(phase, None);
        }
        Ok(Flow::Continue(()))
    }

    fn querying(
        &mut self,
        _session: &InteractiveOptimizer,
        query: &Query,
    ) -> std::result::Result<(), ObserverError> {
        let link = self.0.borrow();
        let history = link.shared.view.read().expect("view lock").history.clone();
        link.shared.publish(Phase::Waiting { query: QueryView::new(query, &history) }, None);
        Ok(())
    }

    fn answered(
        &mut self,
        session: &InteractiveOptimizer,
        episode: usize,
        feedback: &Feedback,
    ) -> std::result::Result<(), ObserverError> {
        let mut link = self.0.borrow_mut();
        let answer = Event::Answer { episode, feedback: feedback.clone() };
        if let Err(error) = link.commit(&answer, session) {
            link.reply(Err(Rejection::Unavailable(error.to_string())));
            return Err(Box::new(error));
        }
        let observed = link.shared.view.read().expect("view lock").history.len();
        link.answers.insert(episode, (feedback.clone(), observed));
        if *feedback == Feedback::Skip || link.concurrent {
            // The page reads the state right after the reply: it must no longer show the query.
            // With episodes in flight the answer's episode runs beside others: its row follows
            // on the event stream.
            link.shared.publish(Phase::Running { episode, source: None, x: None }, None);
            let server_ms =
                link.pending.as_ref().map_or(0.0, |p| p.received.elapsed().as_secs_f64() * 1e3);
            let skipped = *feedback == Feedback::Skip;
            let outcome =
                AnswerOutcome { episode, skipped, row: None, evaluation_ms: 0.0, server_ms };
            link.reply(Ok(outcome));
        }
        Ok(())
    }

    fn evaluating(
        &mut self,
        session: &InteractiveOptimizer,
        x: &[f64],
        source: Source,
    ) -> std::result::Result<(), ObserverError> {
        let mut link = self.0.borrow_mut();
        // The run loop first submits the points a restored session holds in flight (logged
        // when they started), then starts the open step, whose ticket is `session.ticket()`.
        if link.resubmitting > 0 {
            link.resubmitting -= 1;
        } else if link.concurrent {
            let ticket = session.ticket();
            if !link.started.contains(&ticket) {
                let event = Event::Started { ticket, x: x.to_vec(), source };
                link.commit(&event, session).map_err(Box::new)?;
                link.started.insert(ticket);
            }
            let view = InFlightView { episode: ticket, x: x.to_vec() };
            link.shared.view.write().expect("view lock").in_flight.insert(ticket, view);
        }
        let running = Phase::Running {
            episode: session.episode(),
            source: Some(source),
            x: Some(x.to_vec()),
        };
        link.shared.publish(running, None);
        Ok(())
    }

    fn episode(
        &mut self,
        session: &InteractiveOptimizer,
        episode: &Episode,
    ) -> std::result::Result<Flow, ObserverError> {
        let mut link = self.0.borrow_mut();
        if link.concurrent && matches!(session.open_step(), Some(Step::Query(_))) {
            // The server stops with a query open while episodes were in flight: the query was
            // opened before these values were told, which the log cannot say. They are not
            // recorded; their starts are, so a restart runs them again.
            return Ok(Flow::Break(()));
        }
        let evaluation_ms = episode.evaluation_seconds * 1e3;
        let event = Event::Observation {
            episode: episode.episode,
            ticket: link.concurrent.then_some(episode.ticket),
            x: episode.x.clone(),
            y: episode.y,
            source: episode.source,
            seed: episode.seed,
            evaluation_ms,
        };
        let logged = match link.commit(&event, session) {
            Ok(logged) => logged,
            Err(error) => {
                link.reply(Err(Rejection::Unavailable(error.to_string())));
                return Err(Box::new(error));
            }
        };
        let row = rows(std::slice::from_ref(&logged)).pop().expect("one observation");
        let best_y = {
            let view = link.shared.view.read().expect("view lock");
            view.history.last().map_or(episode.y, |r| r.best_y.max(episode.y))
        };
        let answer = link.answers.remove(&episode.ticket);
        if !link.concurrent {
            link.answers.clear();
        }
        let asked_after = if link.concurrent { answer.as_ref().map(|a| a.1) } else { None };
        let feedback = answer.map(|a| a.0);
        link.shared.view.write().expect("view lock").in_flight.remove(&episode.ticket);
        let row = EpisodeRow { best_y, feedback, asked_after, ..row };
        let next = Phase::Running { episode: episode.episode + 1, source: None, x: None };
        link.shared.publish(next, Some(row.clone()));
        if link.pending.as_ref().is_some_and(|p| p.episode == episode.ticket) {
            let server_ms =
                link.pending.as_ref().map_or(0.0, |p| p.received.elapsed().as_secs_f64() * 1e3);
            let outcome = AnswerOutcome {
                episode: episode.episode,
                skipped: false,
                evaluation_ms: row.evaluation_ms,
                row: Some(row),
                server_ms,
            };
            link.reply(Ok(outcome));
        }
        link.refuse_stale_answers(session.episode());
        Ok(if link.stopped() { Flow::Break(()) } else { Flow::Continue(()) })
    }
}

/// The driver thread's state.
pub struct Driver {
    spec: SessionSpec,
    task: Task,
    session: InteractiveOptimizer,
    link: Link,
    /// Where returns come from when not from the task's own simulator.
    objective: Option<SharedObjective>,
    /// Or several at once.
    concurrent: Option<SharedConcurrent>,
    /// Rollouts of the task's own simulator at once, on threads (with neither objective).
    workers: usize,
}

impl Driver {
    /// A driver continuing `session` (restored from `store`'s log, whose `events` the view
    /// shows).
    pub fn new(
        session: InteractiveOptimizer,
        store: Box<dyn SessionStore>,
        shared: Arc<Shared>,
        commands: Receiver<Command>,
        objective: Option<SharedObjective>,
        concurrent: Option<SharedConcurrent>,
        workers: usize,
    ) -> Result<Self> {
        let spec = store.spec().clone();
        let task = spec.task()?;
        let (mut answers, mut started) = (Default::default(), std::collections::BTreeSet::new());
        {
            let view = shared.view.read().expect("view lock");
            let tell_apart = view.events.iter().any(|e| matches!(e.event, Event::Started { .. }));
            let mut observed = 0;
            for logged in &view.events {
                match &logged.event {
                    Event::Answer { episode, feedback } => {
                        if !tell_apart {
                            answers = std::collections::BTreeMap::new();
                        }
                        answers.insert(*episode, (feedback.clone(), observed));
                    }
                    Event::Started { ticket, .. } => {
                        started.insert(*ticket);
                    }
                    Event::Abandoned { .. } => {}
                    Event::Observation { episode, ticket, .. } => {
                        observed += 1;
                        answers.remove(&ticket.unwrap_or(*episode));
                        if !tell_apart {
                            answers.clear();
                        }
                    }
                }
            }
        }
        let capacity = concurrent.as_ref().map_or(workers.max(1), |c| c.capacity());
        let concurrent_log = capacity > 1 || !started.is_empty();
        let link = Link {
            shared,
            store,
            commands,
            pending: None,
            answers,
            concurrent: concurrent_log,
            started,
            resubmitting: 0,
        };
        Ok(Self { spec, task, session, link, objective, concurrent, workers })
    }

    /// Runs the session until the budget is spent, then answers commands until the server
    /// stops. A failure is shown on the page and answered with 503.
    pub fn run(self) {
        let Self { spec, mut task, mut session, link, mut objective, mut concurrent, workers } =
            self;
        let link = Rc::new(RefCell::new(Link { resubmitting: session.in_flight().len(), ..link }));
        let mut dm = WebDecisionMaker(link.clone());
        let mut recorder = Recorder(link.clone());
        let mut threads = None;
        let mut in_order = None;
        let evaluations: &mut dyn ConcurrentObjective = match (&mut concurrent, &mut objective) {
            (Some(concurrent), _) => concurrent,
            (None, Some(objective)) => in_order.insert(InOrder::new(objective, 1)),
            (None, None) if workers > 1 => {
                let copies = (0..workers)
                    .map(|_| Box::new(task.clone()) as Box<dyn Objective + Send>)
                    .collect();
                threads.insert(Threads::new(copies))
            }
            (None, None) => in_order.insert(InOrder::new(&mut task, 1)),
        };
        let result = ibo_interactive::run::run_concurrent(
            &mut session,
            evaluations,
            &mut dm,
            spec.episodes,
            &mut [&mut recorder],
        );
        if let Err(error) = result {
            let message = format!(
                "{}. The last saved step is kept: restart `ibo serve` on the same file to \
                 resume",
                chain(&error)
            );
            let mut link = link.borrow_mut();
            link.reply(Err(Rejection::Unavailable(message.clone())));
            link.shared.publish(Phase::Failed { message: message.clone() }, None);
            link.refuse_until_stopped(Rejection::Unavailable(message));
            return;
        }
        let link = link.borrow();
        if link.stopped() {
            return;
        }
        link.shared.publish(Phase::Finished, None);
        let message = format!(
            "the session is finished ({} of {} episodes); start a new one in another session \
             file",
            session.episode(),
            spec.episodes
        );
        link.refuse_until_stopped(Rejection::Conflict(message));
    }
}

impl Link {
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
}

/// An error and its causes, joined by ": ".
pub fn chain(error: &dyn std::error::Error) -> String {
    let mut text = error.to_string();
    let mut source = error.source();
    while let Some(cause) = source {
        text.push_str(": ");
        text.push_str(&cause.to_string());
        source = cause.source();
    }
    text
}
