//! What the page and the JSON API show: the episode history and the loop's status. These are
//! read-only views built from committed events; they hold no BO logic.

use crate::store::{Event, LoggedEvent};
use ibo_interactive::{Feedback, FeedbackKind, Query, Source};
use serde::Serialize;

/// One completed episode, as `GET /api/episodes` lists it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EpisodeRow {
    /// 0-based.
    pub episode: usize,
    /// Where the point came from.
    pub source: Source,
    /// The evaluated parameters (length `d`, user units).
    pub x: Vec<f64>,
    /// Its return J(theta) (return units of the task).
    pub y: f64,
    /// Best return after this episode.
    pub best_y: f64,
    /// The DM's answer when the DM was asked in this episode (a skip included).
    pub feedback: Option<Feedback>,
    /// Seed of the rollout's start state.
    pub seed: u64,
    /// Wall time of the rollout, ms.
    pub evaluation_ms: f64,
    /// Commit time, ms since the Unix epoch.
    pub recorded_at_ms: i64,
    /// With several episodes in flight: the episode's number in the order started (0-based;
    /// a query's `episode` is this number). Omitted in a sequential session.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ticket: Option<usize>,
    /// With several episodes in flight and an answer: how many episodes were observed when
    /// the DM answered (the query showed the best of those). Omitted otherwise.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub asked_after: Option<usize>,
}

/// The rows of a log: one per observation, with the answer of its episode attached.
pub fn rows(events: &[LoggedEvent]) -> Vec<EpisodeRow> {
    let mut rows: Vec<EpisodeRow> = Vec::new();
    // Answers by the ticket of their episode, until its observation: with episodes in flight,
    // other observations come in between.
    let mut answers: std::collections::BTreeMap<usize, (Feedback, usize)> = Default::default();
    for logged in events {
        match &logged.event {
            Event::Answer { episode, feedback } => {
                answers.insert(*episode, (feedback.clone(), rows.len()));
            }
            Event::Started { .. } | Event::Abandoned { .. } => {}
            Event::Observation { episode, ticket, x, y, source, seed, evaluation_ms } => {
                let best_y = rows.last().map_or(*y, |r: &EpisodeRow| r.best_y.max(*y));
                let answer = answers.remove(&ticket.unwrap_or(*episode));
                let asked_after = ticket.and(answer.as_ref().map(|a| a.1));
                let feedback = answer.map(|a| a.0);
                if ticket.is_none() {
                    // A sequential log: an answer without its observation is stale.
                    answers.clear();
                }
                rows.push(EpisodeRow {
                    episode: *episode,
                    source: *source,
                    x: x.clone(),
                    y: *y,
                    best_y,
                    feedback,
                    seed: *seed,
                    evaluation_ms: *evaluation_ms,
                    recorded_at_ms: logged.recorded_at_ms,
                    ticket: *ticket,
                    asked_after,
                });
            }
        }
    }
    rows
}

/// The open query as the page shows it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct QueryView {
    /// The episode the answer will run in; send it back with the answer.
    pub episode: usize,
    /// The current best parameters (length `d`, user units).
    pub x_best: Vec<f64>,
    /// Their return.
    pub best_return: f64,
    /// The episode that found `x_best`.
    pub best_episode: Option<usize>,
    /// The kinds of feedback the mode accepts (a skip is always accepted).
    pub allowed: Vec<FeedbackKind>,
}

impl QueryView {
    /// The view of `query`; `rows` finds the episode of `x_best`.
    pub fn new(query: &Query, rows: &[EpisodeRow]) -> Self {
        let best_episode = rows
            .iter()
            .find(|r| {
                r.x.as_slice() == query.x_best() && r.y.to_bits() == query.best_return().to_bits()
            })
            .map(|r| r.episode);
        Self {
            episode: query.episode(),
            x_best: query.x_best().to_vec(),
            best_return: query.best_return(),
            best_episode,
            allowed: query.allowed().to_vec(),
        }
    }
}

/// What the loop is doing.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "phase", rename_all = "snake_case")]
pub enum Phase {
    /// Restoring the session from its file.
    Starting,
    /// Running `episode`: choosing its point (`x` absent) or evaluating `x` from `source`.
    Running {
        /// The episode.
        episode: usize,
        /// Where its point comes from, once chosen.
        source: Option<Source>,
        /// The point, once chosen.
        x: Option<Vec<f64>>,
    },
    /// Waiting for the decision maker's answer to `query`.
    Waiting {
        /// What the DM is shown.
        query: QueryView,
    },
    /// All episodes of the budget are done.
    Finished,
    /// The loop stopped on an error; restart `ibo serve` on the same file to resume.
    Failed {
        /// What failed and what to do.
        message: String,
    },
}

/// The status line of the page: phase, counters and the best episode.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Status {
    /// What the driver is doing.
    #[serde(flatten)]
    pub phase: Phase,
    /// Completed episodes.
    pub completed: usize,
    /// Episode budget.
    pub budget: usize,
    /// Episodes in which the DM's point was evaluated.
    pub interactions: usize,
    /// The best episode so far.
    pub best: Option<BestView>,
    /// Increases with every change.
    pub revision: u64,
    /// Episodes started and not yet observed, oldest first, when several run at once
    /// (omitted when none).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub in_flight: Vec<InFlightView>,
}

/// An episode running beside others.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct InFlightView {
    /// Its number in the order episodes were started (0-based).
    pub episode: usize,
    /// Its point.
    pub x: Vec<f64>,
}

/// The best episode so far.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BestView {
    /// Its episode.
    pub episode: usize,
    /// Its point.
    pub x: Vec<f64>,
    /// Its return.
    pub y: f64,
}

impl Status {
    /// The counters and best episode of `rows`, in `phase`.
    pub fn of(phase: Phase, rows: &[EpisodeRow], budget: usize, revision: u64) -> Self {
        let best = rows
            .iter()
            .fold(None::<&EpisodeRow>, |best, r| match best {
                Some(b) if b.y >= r.y => Some(b),
                _ => Some(r),
            })
            .map(|r| BestView { episode: r.episode, x: r.x.clone(), y: r.y });
        Self {
            phase,
            completed: rows.len(),
            budget,
            interactions: rows.iter().filter(|r| r.source == Source::Dm).count(),
            best,
            revision,
            in_flight: Vec::new(),
        }
    }
}
