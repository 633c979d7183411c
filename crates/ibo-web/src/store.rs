//! Durable sessions: the [`SessionStore`] capability and the records it keeps.
//!
//! A session is its [`SessionSpec`] plus an append-only log of [`Event`]s: every DM answer and
//! every observation, in the order they happened. The log is the truth: the loop's state is
//! rebuilt from it ([`crate::replay`]). A store also keeps a snapshot of the loop's state after
//! the last event, written in the same commit, so that resuming needs no replay of the GP asks;
//! resuming checks the snapshot against the log and falls back to a full replay if they differ.

use crate::error::Result;
use crate::spec::SessionSpec;
use ibo_interactive::{Feedback, Source};
use serde::{Deserialize, Serialize};

/// One entry of the session log.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Event {
    /// The decision maker answered the query of `episode` (0-based) with `feedback` (user
    /// units), including [`Feedback::Skip`].
    Answer {
        /// The query's episode.
        episode: usize,
        /// The answer.
        feedback: Feedback,
    },
    /// An evaluation of `x` from `source` went out while others run (a session with several
    /// episodes in flight; a sequential session logs none): `ticket` numbers the episodes in
    /// the order they started. Its observation names the same ticket. After a restart the
    /// points started and not observed are evaluated again.
    Started {
        /// The episode's number in the order started.
        ticket: usize,
        /// The point.
        x: Vec<f64>,
        /// Where it came from.
        source: Source,
    },
    /// The evaluation of episode `ticket` ([`Event::Started`]) will never report (it was lost
    /// twice); the loop went on without it.
    Abandoned {
        /// The episode's number in the order started.
        ticket: usize,
    },
    /// Episode `episode` evaluated `x` (length `d`, user units) from `source` and observed the
    /// return `y` (return units); the rollout started from `seed`, and took `evaluation_ms`.
    Observation {
        /// The episode (the order observations were made).
        episode: usize,
        /// The ticket of its [`Event::Started`] (absent in a sequential session, whose
        /// tickets are its episodes).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        ticket: Option<usize>,
        /// The point.
        x: Vec<f64>,
        /// The return.
        y: f64,
        /// Where the point came from.
        source: Source,
        /// The evaluation seed.
        seed: u64,
        /// How long the evaluation took.
        evaluation_ms: f64,
    },
}

impl Event {
    /// The episode the event belongs to.
    pub fn episode(&self) -> usize {
        match self {
            Self::Answer { episode, .. } | Self::Observation { episode, .. } => *episode,
            Self::Started { ticket, .. } | Self::Abandoned { ticket } => *ticket,
        }
    }

    /// `answer`, `started` or `observation`, as stored.
    pub fn kind(&self) -> &'static str {
        match self {
            Self::Answer { .. } => "answer",
            Self::Observation { .. } => "observation",
            Self::Started { .. } => "started",
            Self::Abandoned { .. } => "abandoned",
        }
    }
}

/// An event as stored: its 1-based sequence number and when it was committed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LoggedEvent {
    /// 1-based, gapless.
    pub seq: u64,
    /// Milliseconds since the Unix epoch at commit.
    pub recorded_at_ms: i64,
    /// The event.
    pub event: Event,
}

/// The loop's serialized state after event `seq` (see [`ibo_interactive::InteractiveOptimizer`]'s
/// serde form).
#[derive(Debug, Clone, PartialEq)]
pub struct Snapshot {
    /// The event it follows.
    pub seq: u64,
    /// The loop's JSON.
    pub state: String,
}

/// Facts about a store's file, for `ibo session`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StoreInfo {
    /// Storage format version.
    pub format: u32,
    /// The ibo version that created the session.
    pub created_by: String,
    /// Milliseconds since the Unix epoch.
    pub created_at_ms: i64,
}

/// Keeps one session durably. Every method that returns `Ok` after a write has made the write
/// durable (committed and synced to disk); a front end acknowledges or shows nothing before.
pub trait SessionStore: Send {
    /// The session this store holds.
    fn spec(&self) -> &SessionSpec;
    /// Format and provenance.
    fn info(&self) -> &StoreInfo;
    /// The whole log, in order.
    fn events(&self) -> Result<Vec<LoggedEvent>>;
    /// The snapshot after the last event, if one was stored.
    fn snapshot(&self) -> Result<Option<Snapshot>>;
    /// Appends `event` and replaces the snapshot by `state` (the loop's state after the
    /// event) in one durable commit; returns the event's sequence number.
    fn append(&mut self, event: &Event, state: &str) -> Result<LoggedEvent>;
}
