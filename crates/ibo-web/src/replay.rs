//! Rebuilding the loop's state from a session log.
//!
//! [`replay`] feeds the log through a fresh [`InteractiveOptimizer`]: for an answer it calls
//! `next_step()` (which must return the query of that episode) and `answer()`; for an
//! observation `next_step()` (which must hand out exactly the logged point from the logged
//! source) and `tell()`. The loop is deterministic, so this reproduces the state the server had
//! after its last commit, including the next point it would hand out.
//!
//! [`restore`] is what a resuming server calls: it takes the stored snapshot when it agrees
//! with the log (same observations bit for bit, same sources, same skips, same number of
//! interactions) and replays the log otherwise. The log is the truth.

use crate::error::{Error, Result};
use crate::spec::SessionSpec;
use crate::store::{Event, LoggedEvent, Snapshot};
use ibo_interactive::{Feedback, InteractiveOptimizer, Step};

/// How [`restore`] rebuilt the state.
#[derive(Debug, Clone, PartialEq)]
pub enum Restored {
    /// A new session: nothing to restore.
    Fresh,
    /// From the snapshot after event `seq`, checked against the log.
    Snapshot {
        /// The event the snapshot follows.
        seq: u64,
    },
    /// By replaying all events; `reason` says why the snapshot was not used.
    Replayed {
        /// Events replayed.
        events: usize,
        /// Why the snapshot was not used.
        reason: String,
    },
}

/// Replays `events` through a fresh loop for `spec` (see the [module docs](self)).
pub fn replay(spec: &SessionSpec, events: &[LoggedEvent]) -> Result<InteractiveOptimizer> {
    let mut session = spec.new_optimizer()?;
    for logged in events {
        let diverged = |reason: String| Error::Diverged {
            seq: logged.seq,
            episode: logged.event.episode(),
            reason,
        };
        match &logged.event {
            Event::Answer { episode, feedback } => {
                match session.next_step().map_err(|e| diverged(e.to_string()))? {
                    Step::Query(query) if query.episode() == *episode => {}
                    other => {
                        return Err(diverged(format!(
                            "the log holds an answer, the loop {other:?}"
                        )))
                    }
                }
                session.answer(feedback.clone()).map_err(|e| diverged(e.to_string()))?;
            }
            Event::Observation { episode, x, y, source, .. } => {
                if session.episode() != *episode {
                    return Err(diverged(format!("the loop is at episode {}", session.episode())));
                }
                match session.next_step().map_err(|e| diverged(e.to_string()))? {
                    Step::Evaluate { x: expected, source: expected_source }
                        if expected_source == *source && same_bits(&expected, x) => {}
                    other => {
                        return Err(diverged(format!(
                            "the log holds {source} point {x:?}, the loop hands out {other:?}"
                        )))
                    }
                }
                session.tell(x, *y).map_err(|e| diverged(e.to_string()))?;
            }
        }
    }
    Ok(session)
}

/// The state after the last event: the snapshot if it agrees with the log, else a replay.
pub fn restore(
    spec: &SessionSpec,
    events: &[LoggedEvent],
    snapshot: Option<&Snapshot>,
) -> Result<(InteractiveOptimizer, Restored)> {
    if events.is_empty() {
        return Ok((spec.new_optimizer()?, Restored::Fresh));
    }
    let reason = match snapshot {
        None => "no snapshot is stored".to_string(),
        Some(snapshot) => match from_snapshot(spec, events, snapshot) {
            Ok(session) => return Ok((session, Restored::Snapshot { seq: snapshot.seq })),
            Err(reason) => reason,
        },
    };
    let session = replay(spec, events)?;
    Ok((session, Restored::Replayed { events: events.len(), reason }))
}

/// The snapshot's state, or why it does not agree with the log.
fn from_snapshot(
    spec: &SessionSpec,
    events: &[LoggedEvent],
    snapshot: &Snapshot,
) -> std::result::Result<InteractiveOptimizer, String> {
    let last = events.last().map(|e| e.seq).unwrap_or(0);
    if snapshot.seq != last {
        return Err(format!("the snapshot is of event {}, the log ends at {last}", snapshot.seq));
    }
    let session: InteractiveOptimizer = serde_json::from_str(&snapshot.state)
        .map_err(|e| format!("the snapshot cannot be read by this build: {e}"))?;
    if session.config() != &spec.session {
        return Err("the snapshot's settings differ from the session's".into());
    }
    let observations: Vec<_> = events
        .iter()
        .filter_map(|e| match &e.event {
            Event::Observation { x, y, source, .. } => Some((x, *y, *source)),
            Event::Answer { .. } => None,
        })
        .collect();
    let stored = session.optimizer().observations();
    let agrees = stored.len() == observations.len()
        && stored.iter().zip(session.sources()).zip(&observations).all(
            |((o, s), (x, y, source))| {
                same_bits(&o.x, x) && o.y.to_bits() == y.to_bits() && s == source
            },
        );
    if !agrees {
        return Err("the snapshot's observations differ from the log's".into());
    }
    let (mut skipped, mut interactions) = (Vec::new(), 0);
    for logged in events {
        if let Event::Answer { episode, feedback } = &logged.event {
            if *feedback == Feedback::Skip {
                skipped.push(*episode);
            } else if *episode < observations.len() {
                interactions += 1;
            }
        }
    }
    if session.skipped() != skipped.as_slice() || session.proposal().interactions() != interactions
    {
        return Err("the snapshot's interactions differ from the log's".into());
    }
    Ok(session)
}

fn same_bits(a: &[f64], b: &[f64]) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(a, b)| a.to_bits() == b.to_bits())
}
