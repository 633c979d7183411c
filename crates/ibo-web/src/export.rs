//! Summaries and exports of a session log (`ibo session FILE`, `GET /api/export`).

use crate::spec::SessionSpec;
use crate::store::{Event, LoggedEvent, StoreInfo};
use crate::view::rows;
use ibo_interactive::{Feedback, Source};
use serde_json::{json, Value};
use std::fmt::Write;

/// A few lines for a human: the task and settings, progress, the best episode, the
/// interactions.
pub fn summary(spec: &SessionSpec, info: &StoreInfo, events: &[LoggedEvent]) -> String {
    let rows = rows(events);
    let config = &spec.session;
    let mut out = String::new();
    let _ =
        writeln!(out, "session      {} ({}, format {})", spec.env, info.created_by, info.format);
    let _ = writeln!(
        out,
        "settings     mode {}, metric {}, seed {}, {} initial points",
        config.mode,
        metric_name(&config.metric),
        spec.seed(),
        config.optimizer.initial_points
    );
    let _ = writeln!(out, "episodes     {} of {} done", rows.len(), spec.episodes);
    let count = |source| rows.iter().filter(|r| r.source == source).count();
    let skips = events
        .iter()
        .filter(|e| matches!(&e.event, Event::Answer { feedback: Feedback::Skip, .. }))
        .count();
    let _ = writeln!(
        out,
        "sources      {} init, {} bo, {} dm; {} skipped {}",
        count(Source::Init),
        count(Source::Bo),
        count(Source::Dm),
        skips,
        if skips == 1 { "query" } else { "queries" }
    );
    match rows.iter().fold(None::<&crate::view::EpisodeRow>, |best, r| match best {
        Some(b) if b.y >= r.y => Some(b),
        _ => Some(r),
    }) {
        Some(best) => {
            let _ = writeln!(
                out,
                "best         return {} at episode {} ({})",
                best.y,
                best.episode + 1,
                best.source
            );
        }
        None => {
            let _ = writeln!(out, "best         (no episode yet)");
        }
    }
    let _ = writeln!(out, "log          {} events", events.len());
    out
}

fn metric_name(metric: &ibo_interactive::MetricConfig) -> String {
    use ibo_interactive::MetricConfig::*;
    match metric {
        Random { epsilon } => format!("random (epsilon {epsilon})"),
        Regular { every } => format!("regular (every {every} episodes)"),
        Improvement { window, threshold, relative_to } => {
            let base = relative_to.name();
            format!("improvement (window {window}, threshold {threshold}, relative to {base})")
        }
    }
}

/// One CSV line per episode: `episode,source,return,best_return,feedback,preferred,` then one
/// column per parameter (named as in the task), then `seed,recorded_at_ms`. `feedback` is the
/// DM's kind (`shaping`, `preference`, `mixture`, `skip`) or empty; `preferred` lists the
/// preferred parameter indices separated by `;`.
pub fn csv(spec: &SessionSpec, events: &[LoggedEvent]) -> String {
    let names: Vec<String> =
        spec.session.optimizer.space.parameters().iter().map(|p| quote(&p.name)).collect();
    let mut out = format!(
        "episode,source,return,best_return,feedback,preferred,{},seed,recorded_at_ms\n",
        names.join(",")
    );
    for row in rows(events) {
        let (kind, preferred) = match &row.feedback {
            None => (String::new(), String::new()),
            Some(feedback) => {
                let kind = feedback.kind().map_or("skip", |k| k.name()).to_string();
                let mask = match feedback {
                    Feedback::Preference { preferred } | Feedback::Mixture { preferred, .. } => {
                        preferred
                            .iter()
                            .enumerate()
                            .filter(|(_, p)| **p)
                            .map(|(i, _)| i.to_string())
                            .collect::<Vec<_>>()
                            .join(";")
                    }
                    _ => String::new(),
                };
                (kind, mask)
            }
        };
        let x: Vec<String> = row.x.iter().map(|v| v.to_string()).collect();
        let _ = writeln!(
            out,
            "{},{},{},{},{},{},{},{},{}",
            row.episode,
            row.source,
            row.y,
            row.best_y,
            kind,
            preferred,
            x.join(","),
            row.seed,
            row.recorded_at_ms
        );
    }
    out
}

fn quote(text: &str) -> String {
    if text.contains([',', '"', '\n']) {
        format!("\"{}\"", text.replace('"', "\"\""))
    } else {
        text.to_string()
    }
}

/// The whole session as one JSON document: `{"spec", "store", "events", "episodes"}`.
pub fn json(spec: &SessionSpec, info: &StoreInfo, events: &[LoggedEvent]) -> Value {
    json!({ "spec": spec, "store": info, "events": events, "episodes": rows(events) })
}
