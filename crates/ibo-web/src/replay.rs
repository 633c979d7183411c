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
use ibo_interactive::{Feedback, InteractiveOptimizer, Source, Step};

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

/// Replays `events` through a fresh loop for `spec` (see the [module docs](self)). With
/// episodes in flight, a [`Event::Started`] point is handed out beside the one started before
/// it (`next_concurrent_step`), and an observation is told by its ticket.
pub fn replay(spec: &SessionSpec, events: &[LoggedEvent]) -> Result<InteractiveOptimizer> {
    let mut session = spec.new_optimizer()?;
    // Whether the open evaluation was logged as started: the next step starts beside it.
    let mut open_started = false;
    for logged in events {
        let diverged = |reason: String| Error::Diverged {
            seq: logged.seq,
            episode: logged.event.episode(),
            reason,
        };
        let next = |session: &mut InteractiveOptimizer, beside: bool| {
            if beside {
                session.next_concurrent_step()
            } else {
                session.next_step()
            }
        };
        match &logged.event {
            Event::Answer { episode, feedback } => {
                match next(&mut session, open_started).map_err(|e| diverged(e.to_string()))? {
                    Step::Query(query) if query.episode() == *episode => {}
                    other => {
                        return Err(diverged(format!(
                            "the log holds an answer, the loop {other:?}"
                        )))
                    }
                }
                open_started = false;
                session.answer(feedback.clone()).map_err(|e| diverged(e.to_string()))?;
            }
            Event::Started { ticket, x, source } => {
                let step = next(&mut session, open_started).map_err(|e| diverged(e.to_string()))?;
                match step {
                    Step::Evaluate { x: expected, source: expected_source }
                        if expected_source == *source
                            && same_bits(&expected, x)
                            && session.ticket() == *ticket => {}
                    other => {
                        return Err(diverged(format!(
                            "the log starts {source} point {x:?} as episode {}, the loop hands \
                             out {other:?} as episode {}",
                            ticket + 1,
                            session.ticket() + 1
                        )))
                    }
                }
                open_started = true;
            }
            Event::Abandoned { ticket } => {
                if open_started && session.ticket() == *ticket {
                    open_started = false;
                }
                session.abandon_ticket(*ticket).map_err(|e| diverged(e.to_string()))?;
            }
            Event::Observation { episode, ticket: Some(ticket), x, y, source, .. } => {
                if session.episode() != *episode {
                    return Err(diverged(format!("the loop is at episode {}", session.episode())));
                }
                let running = session.in_flight().iter().find(|f| f.ticket == *ticket);
                let (expected, expected_source) = match (running, session.open_step()) {
                    (Some(f), _) => (f.x.clone(), f.source),
                    (None, Some(Step::Evaluate { x, source }))
                        if open_started && session.ticket() == *ticket =>
                    {
                        open_started = false;
                        (x, source)
                    }
                    _ => {
                        return Err(diverged(format!(
                            "the log observes episode {}, which the loop has not started",
                            ticket + 1
                        )))
                    }
                };
                if expected_source != *source || !same_bits(&expected, x) {
                    return Err(diverged(format!(
                        "the log observes {source} point {x:?} for episode {}, the loop started \
                         {expected_source} point {expected:?}",
                        ticket + 1
                    )));
                }
                session.tell_ticket(*ticket, *y).map_err(|e| diverged(e.to_string()))?;
            }
            Event::Observation { episode, ticket: None, x, y, source, .. } => {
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

/// The points started and not observed, by ticket, as the log says.
pub fn unobserved(events: &[LoggedEvent]) -> Vec<(usize, Vec<f64>)> {
    let mut started = std::collections::BTreeMap::new();
    for logged in events {
        match &logged.event {
            Event::Started { ticket, x, .. } => {
                started.insert(*ticket, x.clone());
            }
            Event::Observation { ticket: Some(ticket), .. } | Event::Abandoned { ticket } => {
                started.remove(ticket);
            }
            _ => {}
        }
    }
    started.into_iter().collect()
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
            Event::Answer { .. } | Event::Started { .. } | Event::Abandoned { .. } => None,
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
    let concurrent = events.iter().any(|e| matches!(e.event, Event::Started { .. }));
    let (mut skipped, mut interactions) = (Vec::new(), 0usize);
    for logged in events {
        if let Event::Answer { episode, feedback } = &logged.event {
            if *feedback == Feedback::Skip {
                skipped.push(*episode);
            } else if concurrent || *episode < observations.len() {
                interactions += 1;
            }
        }
    }
    // With episodes in flight an answer counts once its point goes in flight (or is told):
    // every answer but the one whose point is still the open step.
    if concurrent && matches!(session.open_step(), Some(Step::Evaluate { source: Source::Dm, .. }))
    {
        interactions = interactions.saturating_sub(1);
    }
    if session.skipped() != skipped.as_slice() || session.proposal().interactions() != interactions
    {
        return Err("the snapshot's interactions differ from the log's".into());
    }
    // The points in flight (and the open one, if it was started) are the log's unobserved ones.
    let mut running: Vec<(usize, Vec<f64>)> =
        session.in_flight().iter().map(|f| (f.ticket, f.x.clone())).collect();
    let unobserved = unobserved(events);
    if let Some(Step::Evaluate { x, .. }) = session.open_step() {
        if unobserved.iter().any(|(t, _)| *t == session.ticket()) {
            running.push((session.ticket(), x));
        }
    }
    running.sort_by_key(|(t, _)| *t);
    let agrees = running.len() == unobserved.len()
        && running.iter().zip(&unobserved).all(|(a, b)| a.0 == b.0 && same_bits(&a.1, &b.1));
    if !agrees {
        return Err("the snapshot's episodes in flight differ from the log's".into());
    }
    Ok(session)
}

fn same_bits(a: &[f64], b: &[f64]) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(a, b)| a.to_bits() == b.to_bits())
}
