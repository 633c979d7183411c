//! The figures of a report: one panel per IBO mode in the paper's layout, the baselines, and
//! the final returns, as SVG with a PNG beside each.

use super::analysis::RunCurve;
use crate::condition::{Baseline, Condition, MetricName};
use crate::plot::{colors, Series};
use crate::stats::summarize;

pub(crate) fn color(condition: &Condition) -> &'static str {
    match condition {
        Condition::Baseline(Baseline::Ei) => colors::BASELINE,
        Condition::Baseline(Baseline::Pi) => colors::PI,
        Condition::Baseline(Baseline::Ucb) => colors::UCB,
        Condition::Strong => colors::STRONG,
        Condition::Interactive { metric, .. } => match metric {
            MetricName::Random => colors::RANDOM,
            MetricName::Regular => colors::REGULAR,
            MetricName::Improvement => colors::IMPROVEMENT,
        },
        Condition::InFlight { of, .. } => color(of),
    }
}

pub(crate) fn curve(
    condition: &Condition,
    runs: &[RunCurve],
    episodes: usize,
    runs_expected: usize,
) -> Series {
    let mut mean = Vec::with_capacity(episodes);
    let (mut low, mut high) = (Vec::new(), Vec::new());
    for e in 0..episodes {
        let values: Vec<f64> = runs.iter().filter_map(|r| r.best.get(e).copied()).collect();
        match summarize(&values) {
            Ok(s) => {
                // The t-interval, clipped to the range the runs span (a mean cannot leave it).
                let min = values.iter().copied().fold(f64::INFINITY, f64::min);
                let max = values.iter().copied().fold(f64::NEG_INFINITY, f64::max);
                mean.push(s.mean);
                low.push((s.mean - s.ci_half_width).max(min));
                high.push((s.mean + s.ci_half_width).min(max));
            }
            Err(_) => break,
        }
    }
    Series {
        label: if runs.len() == runs_expected {
            condition.label()
        } else {
            format!("{} (n = {})", condition.label(), runs.len())
        },
        color: color(condition).into(),
        dashed: *condition == Condition::Strong,
        mean,
        low,
        high,
    }
}
