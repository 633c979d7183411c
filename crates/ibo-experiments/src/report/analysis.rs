//! The results of an experiment as the report reads them: per condition its finished runs'
//! best-so-far curves and sources, and the table of final returns with tests against EI.

use crate::condition::{Baseline, Condition, MetricName};
use crate::config::Experiment;
use crate::error::Result;
use crate::stats::{mann_whitney_u, summarize, welch_t_test, Summary};
use crate::store::{EpisodeRecord, Store};
use ibo_interactive::{Mode, Source};
use std::collections::BTreeMap;
use std::path::Path;

/// One finished run: best return so far and source per episode.
#[derive(Debug, Clone)]
pub struct RunCurve {
    /// Best-so-far return after each episode.
    pub best: Vec<f64>,
    /// Where each episode's point came from.
    pub sources: Vec<Source>,
}

impl RunCurve {
    /// The final best return.
    pub fn final_best(&self) -> f64 {
        *self.best.last().expect("a finished run has episodes")
    }

    /// Number of DM episodes.
    pub fn interactions(&self) -> usize {
        self.sources.iter().filter(|s| **s == Source::Dm).count()
    }
}

/// How much of a condition's gain came in DM episodes ([`Analysis::staircase`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Staircase {
    /// Share of the total improvement of the best return that happened in DM episodes (NaN
    /// when there was no improvement).
    pub gain_share: f64,
    /// Share of DM episodes among the episodes counted.
    pub episode_share: f64,
}

/// The finished runs of every condition, in the config's order.
#[derive(Debug, Clone)]
pub struct Analysis {
    /// The experiment the results belong to.
    pub experiment: Experiment,
    /// Per condition, its finished runs (ordered by run index).
    pub results: Vec<(Condition, Vec<RunCurve>)>,
    /// Wall time of all invocations of `ibo experiment`, seconds.
    pub wall_seconds: Option<f64>,
    /// Worker threads of the last invocation.
    pub jobs: Option<String>,
}

impl Analysis {
    /// Reads the store in `dir`.
    pub fn load(dir: &Path) -> Result<Self> {
        let store = Store::open_existing(dir)?;
        let experiment = store.experiment()?;
        let mut by_condition: BTreeMap<String, BTreeMap<usize, Vec<EpisodeRecord>>> =
            BTreeMap::new();
        for e in store.episodes_of(&experiment.conditions)? {
            by_condition.entry(e.condition.name()).or_default().entry(e.run).or_default().push(e);
        }
        let results = experiment
            .conditions
            .iter()
            .map(|c| {
                let runs = by_condition
                    .remove(&c.name())
                    .unwrap_or_default()
                    .into_values()
                    .filter(|episodes| !episodes.is_empty())
                    .map(|episodes| RunCurve {
                        best: episodes.iter().map(|e| e.best_so_far).collect(),
                        sources: episodes.into_iter().map(|e| e.source).collect(),
                    })
                    .collect();
                (c.clone(), runs)
            })
            .collect();
        Ok(Self {
            experiment,
            results,
            wall_seconds: store.meta("wall_seconds")?.and_then(|s| s.parse().ok()),
            jobs: store.meta("jobs")?,
        })
    }

    /// The IBO condition of `mode` under `metric`, if the experiment has it.
    pub fn interactive(&self, mode: Mode, metric: MetricName) -> Option<&Condition> {
        self.results
            .iter()
            .map(|(c, _)| c)
            .find(|c| c.mode() == Some(mode) && c.metric() == Some(metric))
    }

    fn runs(&self, condition: &Condition) -> Option<&[RunCurve]> {
        self.results.iter().find(|(c, _)| c == condition).map(|(_, r)| r.as_slice())
    }

    /// Final best returns of a condition (empty if it has no finished run).
    pub fn finals(&self, condition: &Condition) -> Vec<f64> {
        self.runs(condition)
            .map(|r| r.iter().map(RunCurve::final_best).collect())
            .unwrap_or_default()
    }

    /// Mean current-best return of a condition after episode `episode` (1-based).
    pub fn mean_at(&self, condition: &Condition, episode: usize) -> Option<f64> {
        let values: Vec<f64> = self
            .runs(condition)?
            .iter()
            .filter_map(|r| r.best.get(episode.checked_sub(1)?).copied())
            .collect();
        (!values.is_empty()).then(|| crate::stats::mean(&values))
    }

    /// Episodes (1-based) at which the report tabulates the current best: about 1/6, 1/3,
    /// 2/3 of the run and its end.
    pub fn checkpoints(&self) -> Vec<usize> {
        let e = self.experiment.episodes;
        let mut points: Vec<usize> = [e / 6, e / 3, 2 * e / 3, e]
            .into_iter()
            .map(|p| p.max(1))
            .filter(|p| *p > self.experiment.initial_points || *p == e)
            .collect();
        points.dedup();
        points
    }

    /// Share of a condition's total improvement of the best return (after the initial design)
    /// that happened in DM episodes, pooled over runs, and the share of DM episodes among
    /// those episodes. `from` (0-based) restricts both to episodes `>= from`.
    pub fn staircase(&self, condition: &Condition, from: usize) -> Option<Staircase> {
        let runs = self.runs(condition)?;
        let start = from.max(self.experiment.initial_points).max(1);
        let (mut at_dm, mut total, mut dm_episodes, mut episodes) = (0.0, 0.0, 0usize, 0usize);
        for run in runs {
            for e in start..run.best.len() {
                let gain = run.best[e] - run.best[e - 1];
                total += gain;
                episodes += 1;
                if run.sources[e] == Source::Dm {
                    at_dm += gain;
                    dm_episodes += 1;
                }
            }
        }
        if episodes == 0 {
            return None;
        }
        let gain_share = if total > 0.0 { at_dm / total } else { f64::NAN };
        Some(Staircase { gain_share, episode_share: dm_episodes as f64 / episodes as f64 })
    }
}

/// One row of the table of final returns.
#[derive(Debug, Clone)]
pub struct TableRow {
    /// The condition.
    pub condition: Condition,
    /// Summary of the final best returns.
    pub summary: Summary,
    /// Mean DM episodes per run.
    pub interactions: f64,
    /// The comparison with the EI baseline (None for EI itself).
    pub versus_ei: Option<VersusEi>,
}

/// A condition's final returns against the EI baseline's.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VersusEi {
    /// Mean difference (condition - EI).
    pub difference: f64,
    /// Welch's t-test p-value (two-sided).
    pub welch_p: f64,
    /// The Mann-Whitney U test's p-value (two-sided).
    pub mann_whitney_p: f64,
}

/// The table of final returns.
pub fn table(analysis: &Analysis) -> Vec<TableRow> {
    let ei = analysis.finals(&Condition::Baseline(Baseline::Ei));
    analysis
        .results
        .iter()
        .filter(|(_, r)| !r.is_empty())
        .map(|(c, runs)| {
            let finals: Vec<f64> = runs.iter().map(RunCurve::final_best).collect();
            let summary = summarize(&finals).expect("non-empty");
            let interactions =
                runs.iter().map(|r| r.interactions() as f64).sum::<f64>() / runs.len() as f64;
            let versus_ei = if *c == Condition::Baseline(Baseline::Ei) || ei.is_empty() {
                None
            } else {
                let welch = welch_t_test(&finals, &ei).map(|t| t.p_value).unwrap_or(f64::NAN);
                let mwu = mann_whitney_u(&finals, &ei).map(|t| t.p_value).unwrap_or(f64::NAN);
                Some(VersusEi {
                    difference: summary.mean - crate::stats::mean(&ei),
                    welch_p: welch,
                    mann_whitney_p: mwu,
                })
            };
            TableRow { condition: c.clone(), summary, interactions, versus_ei }
        })
        .collect()
}
