//! `ibo report DIR`: the figures (SVG + PNG per panel, in the paper's layout), the table of
//! final returns with significance tests against the EI baseline, and a markdown report that
//! checks the paper's claims against the numbers.

use crate::condition::{Baseline, Condition, MetricName};
use crate::config::{Experiment, RawConfig};
use crate::error::{io, Error, Result};
use crate::plot::{self, colors, BoxRow, Series};
use crate::stats::{mann_whitney_u, summarize, welch_t_test, Summary};
use crate::store::{csv_field, EpisodeRecord, Store};
use ibo_interactive::Mode;
use std::collections::BTreeMap;
use std::fmt::Write;
use std::path::{Path, PathBuf};

/// PNGs are rendered at this multiple of the SVG size.
pub const PNG_SCALE: f32 = 1.0;
/// The significance level of the report's statements.
pub const ALPHA: f64 = 0.05;

/// One finished run: best return so far and source per episode.
#[derive(Debug, Clone)]
pub struct RunCurve {
    /// Best-so-far return after each episode.
    pub best: Vec<f64>,
    /// `init`, `bo` or `dm` per episode.
    pub sources: Vec<String>,
}

impl RunCurve {
    /// The final best return.
    pub fn final_best(&self) -> f64 {
        *self.best.last().expect("a finished run has episodes")
    }

    /// Number of DM episodes.
    pub fn interactions(&self) -> usize {
        self.sources.iter().filter(|s| *s == "dm").count()
    }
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
        let json = store.meta("config_json")?.ok_or_else(|| Error::NoResults {
            dir: dir.to_path_buf(),
            reason: "the database has no config".into(),
        })?;
        let raw: RawConfig = serde_json::from_str(&json).map_err(|e| Error::NoResults {
            dir: dir.to_path_buf(),
            reason: format!(
                "the stored config does not parse ({e}); was it made by another version?"
            ),
        })?;
        let experiment =
            Experiment::from_raw(raw, &format!("{}/{}", dir.display(), crate::store::DATABASE))?;
        let mut by_condition: BTreeMap<String, BTreeMap<usize, Vec<EpisodeRecord>>> =
            BTreeMap::new();
        for e in store.episodes()? {
            by_condition.entry(e.condition.clone()).or_default().entry(e.run).or_default().push(e);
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

    fn runs(&self, name: &str) -> Option<&[RunCurve]> {
        self.results.iter().find(|(c, _)| c.name() == name).map(|(_, r)| r.as_slice())
    }

    /// Final best returns of a condition (empty if it has no finished run).
    pub fn finals(&self, name: &str) -> Vec<f64> {
        self.runs(name).map(|r| r.iter().map(RunCurve::final_best).collect()).unwrap_or_default()
    }

    /// Mean current-best return of a condition after episode `episode` (1-based).
    pub fn mean_at(&self, name: &str, episode: usize) -> Option<f64> {
        let values: Vec<f64> = self
            .runs(name)?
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
    pub fn staircase(&self, name: &str, from: usize) -> Option<(f64, f64)> {
        let runs = self.runs(name)?;
        let start = from.max(self.experiment.initial_points).max(1);
        let (mut at_dm, mut total, mut dm_episodes, mut episodes) = (0.0, 0.0, 0usize, 0usize);
        for run in runs {
            for e in start..run.best.len() {
                let gain = run.best[e] - run.best[e - 1];
                total += gain;
                episodes += 1;
                if run.sources[e] == "dm" {
                    at_dm += gain;
                    dm_episodes += 1;
                }
            }
        }
        if episodes == 0 {
            return None;
        }
        let share = if total > 0.0 { at_dm / total } else { f64::NAN };
        Some((share, dm_episodes as f64 / episodes as f64))
    }
}

fn color(condition: &Condition) -> &'static str {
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
    }
}

fn curve(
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

/// Title-case environment name.
fn pretty(environment: &str) -> &'static str {
    match environment {
        "cartpole" => "CartPole",
        "reacher" => "Reacher",
        "panda" => "Panda reach",
        _ => "Task",
    }
}

/// Which figure of the paper the environment reproduces.
fn paper_figure(environment: &str) -> &'static str {
    match environment {
        "cartpole" => "Fig. 2",
        "reacher" => "Fig. 3",
        "panda" => "Fig. 4",
        _ => "-",
    }
}

fn fmt(v: f64) -> String {
    if !v.is_finite() {
        return "-".into();
    }
    let s = format!("{v:.2}");
    if s == "-0.00" {
        "0.00".into()
    } else {
        s
    }
}

fn fmt_p(p: f64) -> String {
    if !p.is_finite() {
        "-".into()
    } else if p < 1e-4 {
        format!("{p:.1e}")
    } else {
        format!("{p:.4}")
    }
}

/// The files a report wrote.
#[derive(Debug, Clone)]
pub struct ReportFiles {
    /// `report.md`.
    pub markdown: PathBuf,
    /// Every SVG and PNG.
    pub figures: Vec<PathBuf>,
}

/// Writes the report of the results in `dir` into `out` (created if needed): figures,
/// `final_returns.csv` and `report.md`.
pub fn write_report(dir: &Path, out: &Path) -> Result<ReportFiles> {
    let analysis = Analysis::load(dir)?;
    std::fs::create_dir_all(out).map_err(io(out))?;
    let exp = &analysis.experiment;
    let env = pretty(exp.environment());
    let episodes = exp.episodes;
    let mut figures = Vec::new();
    let mut panels: Vec<(String, String)> = Vec::new(); // (file stem, caption)
    let ei = analysis.results.iter().find(|(c, _)| *c == Condition::Baseline(Baseline::Ei));
    let strong = analysis.results.iter().find(|(c, _)| *c == Condition::Strong);
    let y_label = "current best return";
    let runs_text = format!("{} runs x {episodes} episodes", exp.runs);
    let mut write_panel = |stem: &str, svg: String, caption: String| -> Result<()> {
        let svg_path = out.join(format!("{stem}.svg"));
        std::fs::write(&svg_path, &svg).map_err(io(&svg_path))?;
        let png_path = out.join(format!("{stem}.png"));
        let png = plot::render_png(&svg, PNG_SCALE, &format!("{stem}.png"))?;
        std::fs::write(&png_path, png).map_err(io(&png_path))?;
        figures.push(svg_path);
        figures.push(png_path);
        panels.push((stem.to_string(), caption));
        Ok(())
    };
    let letters = ["a", "b", "c"];
    for (index, mode) in [Mode::Preference, Mode::Shaping, Mode::Mixture].into_iter().enumerate() {
        let of_mode: Vec<&(Condition, Vec<RunCurve>)> =
            analysis.results.iter().filter(|(c, _)| c.mode() == Some(mode)).collect();
        if of_mode.is_empty() {
            continue;
        }
        let mut series = Vec::new();
        if let Some((c, runs)) = ei.filter(|(_, r)| !r.is_empty()) {
            series.push(curve(c, runs, episodes, exp.runs));
        }
        let mut marks = Vec::new();
        for (c, runs) in &of_mode {
            if runs.is_empty() {
                continue;
            }
            series.push(curve(c, runs, episodes, exp.runs));
            if let Condition::Interactive {
                settings: ibo_interactive::MetricConfig::Regular { every },
                ..
            } = c
            {
                marks =
                    (1..).map(|k| k * every).take_while(|e| *e < episodes).map(|e| e + 1).collect();
            }
        }
        if let Some((c, runs)) = strong.filter(|(_, r)| !r.is_empty()) {
            series.push(curve(c, runs, episodes, exp.runs));
        }
        let title = format!("({}) {} - {env}", letters[index], capitalize(mode.name()));
        let subtitle = format!(
            "{runs_text}; simulated DM (dims {}, step {}, noise sd {}); mean current best return with 95 % CI",
            exp.decision_maker.dims, exp.decision_maker.step, exp.decision_maker.noise_sd
        );
        let svg = plot::curve_panel(&title, &subtitle, &series, &marks, y_label);
        write_panel(
            mode.name(),
            svg,
            format!(
                "({}) {}: the EI baseline and one curve per interaction metric",
                letters[index],
                mode.name()
            ),
        )?;
    }
    let baselines: Vec<&(Condition, Vec<RunCurve>)> =
        analysis.results.iter().filter(|(c, r)| c.mode().is_none() && !r.is_empty()).collect();
    if !baselines.is_empty() {
        let series: Vec<Series> =
            baselines.iter().map(|(c, r)| curve(c, r, episodes, exp.runs)).collect();
        let title = format!("Baselines without interaction - {env}");
        let svg = plot::curve_panel(&title, &runs_text, &series, &[], y_label);
        write_panel(
            "baselines",
            svg,
            "the non-interactive baselines (the paper's supplementary pages)".into(),
        )?;
    }
    let rows: Vec<BoxRow> = analysis
        .results
        .iter()
        .filter(|(_, r)| !r.is_empty())
        .map(|(c, runs)| {
            let values: Vec<f64> = runs.iter().map(RunCurve::final_best).collect();
            let s = summarize(&values).expect("non-empty");
            BoxRow {
                label: c.label(),
                color: color(c).into(),
                values,
                mean: s.mean,
                ci_half_width: s.ci_half_width,
            }
        })
        .collect();
    if !rows.is_empty() {
        let title = format!("(d) Final returns - {env}");
        let subtitle = format!(
            "best return after {episodes} episodes; box: quartiles, bar: median, dots: runs, diamond and line: mean with 95 % CI"
        );
        let svg = plot::final_panel(&title, &subtitle, &rows, "final best return");
        write_panel("final-returns", svg, "(d) final returns of every condition".into())?;
    }

    // final_returns.csv
    let csv_path = out.join("final_returns.csv");
    let mut csv = String::from("condition,run,final_best_return,dm_episodes\n");
    for (c, runs) in &analysis.results {
        for (run, r) in runs.iter().enumerate() {
            let _ = writeln!(
                csv,
                "{},{run},{},{}",
                csv_field(&c.name()),
                r.final_best(),
                r.interactions()
            );
        }
    }
    std::fs::write(&csv_path, csv).map_err(io(&csv_path))?;

    let markdown = out.join("report.md");
    let text = markdown_report(&analysis, &panels);
    std::fs::write(&markdown, text).map_err(io(&markdown))?;
    Ok(ReportFiles { markdown, figures })
}

fn capitalize(s: &str) -> String {
    let mut c = s.chars();
    c.next().map(|f| f.to_uppercase().collect::<String>() + c.as_str()).unwrap_or_default()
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
    /// Mean difference to the EI baseline, Welch p and Mann-Whitney p (None for EI itself).
    pub versus_ei: Option<(f64, f64, f64)>,
}

/// The table of final returns.
pub fn table(analysis: &Analysis) -> Vec<TableRow> {
    let ei = analysis.finals("baseline-ei");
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
                Some((summary.mean - crate::stats::mean(&ei), welch, mwu))
            };
            TableRow { condition: c.clone(), summary, interactions, versus_ei }
        })
        .collect()
}

fn markdown_report(analysis: &Analysis, panels: &[(String, String)]) -> String {
    let exp = &analysis.experiment;
    let env = pretty(exp.environment());
    let mut md = String::new();
    let _ = writeln!(
        md,
        "# {env}: {} ({} of the paper)\n",
        exp.name(),
        paper_figure(exp.environment())
    );
    let complete = analysis.results.iter().all(|(_, r)| r.len() == exp.runs);
    let _ = writeln!(
        md,
        "Environment `{}` with the `{}` representation ({} parameters), {} episodes per run, {} \
         runs per condition, master seed {}. Run r of every condition shares its seeds (initial \
         design, environment start states, the DM's hand noise), so the conditions differ only \
         in how they choose points.{}\n",
        exp.environment(),
        exp.representation(),
        exp.task().dimension(),
        exp.episodes,
        exp.runs,
        exp.seed(),
        if complete {
            ""
        } else {
            " **The experiment is not finished: some conditions have fewer runs.**"
        }
    );
    if let Some(w) = analysis.wall_seconds {
        let _ = writeln!(
            md,
            "Wall time: {:.1} s ({}) with {} worker threads.\n",
            w,
            crate::progress::format_duration(w),
            analysis.jobs.as_deref().unwrap_or("?")
        );
    }
    let _ = writeln!(
        md,
        "All paper conditions use the paper's sampling scheme: {} candidates per ask drawn from \
         the PEI proposal (near-uniform until the DM updates it), EI (PI with kappa {}, UCB with \
         lambda {} for those baselines), no gradient polishing, no local candidates, {} \
         quasi-random initial points. The strong baseline is the library's default optimizer \
         (log-EI over quasi-random plus local candidates, 4 starts polished by L-BFGS). The \
         simulated decision maker moves the {} parameters of x_best farthest from the task's \
         reference solution x_ref {} of the way toward it (hand noise sd {} of the range) and \
         prefers the {} closest ones.\n",
        exp.candidates,
        exp.pi_kappa(),
        exp.ucb_lambda(),
        exp.initial_points,
        exp.decision_maker.dims,
        exp.decision_maker.step,
        exp.decision_maker.noise_sd,
        exp.decision_maker.dims
    );
    let _ = writeln!(md, "## Figures\n");
    for (stem, caption) in panels {
        let _ = writeln!(md, "![{caption}]({stem}.png)\n\n*{caption}* ([SVG]({stem}.svg))\n");
    }
    let _ = writeln!(md, "## Final returns\n");
    let _ = writeln!(
        md,
        "Best return after episode {}, over runs. CI: 95 % t-interval of the mean. The tests \
         compare each condition with the EI baseline, two-sided: Welch's t-test and the \
         Mann-Whitney U test (normal approximation with tie and continuity corrections; it \
         suits returns with a ceiling, as CartPole's 500). DM/run: mean number of DM episodes.\n",
        exp.episodes
    );
    let _ = writeln!(
        md,
        "| condition | runs | DM/run | mean | 95 % CI | median | sd | mean - EI | Welch p | MWU p |\n|---|---:|---:|---:|---|---:|---:|---:|---:|---:|"
    );
    let rows = table(analysis);
    for r in &rows {
        let s = &r.summary;
        let (diff, welch, mwu) = r.versus_ei.unwrap_or((f64::NAN, f64::NAN, f64::NAN));
        let _ = writeln!(
            md,
            "| {} | {} | {:.1} | {} | [{}, {}] | {} | {} | {} | {} | {} |",
            r.condition.label(),
            s.n,
            r.interactions,
            fmt(s.mean),
            fmt(s.mean - s.ci_half_width),
            fmt(s.mean + s.ci_half_width),
            fmt(s.median),
            fmt(s.sd),
            fmt(diff),
            fmt_p(welch),
            fmt_p(mwu)
        );
    }
    md.push('\n');
    let checkpoints = analysis.checkpoints();
    let _ = writeln!(md, "## Current best return during the runs\n");
    let _ = writeln!(
        md,
        "Mean current-best return over runs after the given episode (the curves of the \
         figures, read off at a few points).\n"
    );
    let mut head = String::from("| condition |");
    let mut rule = String::from("|---|");
    for c in &checkpoints {
        let _ = write!(head, " episode {c} |");
        rule.push_str("---:|");
    }
    let _ = writeln!(md, "{head}\n{rule}");
    for r in &rows {
        let mut line = format!("| {} |", r.condition.label());
        for &c in &checkpoints {
            let v = analysis.mean_at(&r.condition.name(), c).unwrap_or(f64::NAN);
            let _ = write!(line, " {} |", fmt(v));
        }
        let _ = writeln!(md, "{line}");
    }
    md.push('\n');
    md.push_str(&claims(analysis, &rows));
    md.push_str("\n## Config\n\n```toml\n");
    md.push_str(&toml::to_string(exp.raw()).unwrap_or_default());
    md.push_str(
        "```\n\nFiles: `final_returns.csv` (one row per run); the full episode log is in \
                 `results.sqlite` of the results folder (`episodes.csv` is its CSV export).\n",
    );
    md
}

/// The section that checks the paper's claims.
fn claims(analysis: &Analysis, rows: &[TableRow]) -> String {
    let exp = &analysis.experiment;
    let mut md = String::from("## The paper's claims, checked against these numbers\n\n");
    let _ = writeln!(
        md,
        "The simulated decision maker was not tuned to produce these outcomes: it has the \
         defaults of `ibo-interactive`. \"Significant\" means p < {ALPHA} (Mann-Whitney U), \
         uncorrected for multiple comparisons.\n"
    );
    let ei = rows.iter().find(|r| r.condition == Condition::Baseline(Baseline::Ei));
    let ibo: Vec<&TableRow> = rows.iter().filter(|r| r.condition.mode().is_some()).collect();
    let (Some(ei), false) = (ei, ibo.is_empty()) else {
        md.push_str("No claim to check: the config has no EI baseline or no IBO condition.\n");
        return md;
    };
    let verdict = |ok: bool| if ok { "**Reproduced.**" } else { "**Not reproduced.**" };

    // 1. All IBO conditions end above the EI baseline.
    let above: Vec<&&TableRow> = ibo.iter().filter(|r| r.summary.mean > ei.summary.mean).collect();
    let significant = ibo
        .iter()
        .filter(|r| r.summary.mean > ei.summary.mean && r.versus_ei.is_some_and(|v| v.2 < ALPHA))
        .count();
    let _ = writeln!(
        md,
        "1. *All IBO conditions end above the EI baseline* (paper: \"IBO can outperform the \
         baseline in all experiments\", Fig. 2d; Fig. 3 and 4 say the same for Reacher and the \
         robot). {} {} of {} IBO conditions end with a higher mean than EI ({}), {} of them \
         significantly. Below or equal: {}.\n",
        verdict(above.len() == ibo.len()),
        above.len(),
        ibo.len(),
        fmt(ei.summary.mean),
        significant,
        list(
            ibo.iter()
                .filter(|r| r.summary.mean <= ei.summary.mean)
                .map(|r| { format!("{} ({})", r.condition.label(), fmt(r.summary.mean)) })
        )
    );

    let third = exp.episodes / 3;
    if third > exp.initial_points && third < exp.episodes {
        let ei_then = analysis.mean_at("baseline-ei", third).unwrap_or(f64::NAN);
        let ahead = ibo
            .iter()
            .filter(|r| analysis.mean_at(&r.condition.name(), third).is_some_and(|v| v > ei_then))
            .count();
        let _ = writeln!(
            md,
            "   During the run (the paper: the baseline \"cannot keep up with any of the IBO \
             results beyond 35 episodes\"): after episode {third}, {ahead} of {} IBO conditions \
             have a higher mean current best than EI ({}).\n",
            ibo.len(),
            fmt(ei_then)
        );
    }

    // 2. Mixture conditions end close to each other.
    let mixtures: Vec<&&TableRow> =
        ibo.iter().filter(|r| r.condition.mode() == Some(Mode::Mixture)).collect();
    if mixtures.len() >= 2 {
        let means: Vec<f64> = mixtures.iter().map(|r| r.summary.mean).collect();
        let spread = means.iter().cloned().fold(f64::NEG_INFINITY, f64::max)
            - means.iter().cloned().fold(f64::INFINITY, f64::min);
        let mut min_p: f64 = 1.0;
        let mut max_d: f64 = 0.0; // largest pairwise Cohen's d
        for (i, a) in mixtures.iter().enumerate() {
            for b in &mixtures[i + 1..] {
                let fa = analysis.finals(&a.condition.name());
                let fb = analysis.finals(&b.condition.name());
                if let Ok(t) = mann_whitney_u(&fa, &fb) {
                    min_p = min_p.min(t.p_value);
                }
                let pooled = (0.5 * (a.summary.sd.powi(2) + b.summary.sd.powi(2))).sqrt();
                let diff = (a.summary.mean - b.summary.mean).abs();
                let d = if pooled > 0.0 {
                    diff / pooled
                } else if diff > 0.0 {
                    f64::INFINITY
                } else {
                    0.0
                };
                max_d = max_d.max(d);
            }
        }
        let close = min_p >= ALPHA && max_d < 0.5;
        let gap = means.iter().sum::<f64>() / means.len() as f64 - ei.summary.mean;
        let _ = writeln!(
            md,
            "2. *The mixture conditions end close to each other, whatever the metric* (paper: \
             \"the mixture experiments perform almost identically in both the mean and the \
             variance, independent of the IM\"). Rule: no pair differs significantly and \
             every pairwise Cohen's d is below 0.5. {} Means {} (spread {}, against a mean gain \
             of {} over EI); sds {}; largest pairwise d = {}; smallest pairwise Mann-Whitney \
             p = {}{}.\n",
            verdict(close),
            list(mixtures.iter().map(|r| format!("{} {}", metric_of(r), fmt(r.summary.mean)))),
            fmt(spread),
            fmt(gap),
            list(mixtures.iter().map(|r| fmt(r.summary.sd))),
            fmt(max_d),
            fmt_p(min_p),
            if min_p >= ALPHA {
                " (no pair differs significantly; with this many runs that is weak evidence of \
                 equality)"
            } else {
                ""
            }
        );
    }

    // 3. Shaping with the regular metric is a staircase.
    if let Some((share, dm_share)) = analysis.staircase("shaping-regular", 0) {
        let late = analysis.staircase("shaping-regular", 55);
        let mixture = analysis.staircase("mixture-regular", 0);
        let _ = writeln!(
            md,
            "3. *Shaping alone with the regular metric improves mainly at interaction episodes, \
             a staircase* (paper: \"from the 55th episode on there is no improvement away from \
             the interaction episodes\", Fig. 2b). {} In shaping / regular, {} % of the total \
             gain of the best return after the initial design came in DM episodes, which are \
             {} % of those episodes{}{}.\n",
            verdict(share > 0.5),
            pct(share),
            pct(dm_share),
            match late {
                Some((s, d)) if exp.episodes > 55 => {
                    format!(
                        "; from episode 55 on {} % of the gain in {} % of the episodes",
                        pct(s),
                        pct(d)
                    )
                }
                _ => String::new(),
            },
            match mixture {
                Some((s, _)) => format!(" (mixture / regular, for comparison: {} %)", pct(s)),
                None => String::new(),
            }
        );
    }

    // 4. Preference: least improvement of the mean, least variance.
    let by_mode = |mode: Mode| -> Option<(f64, f64)> {
        let of: Vec<&&TableRow> = ibo.iter().filter(|r| r.condition.mode() == Some(mode)).collect();
        if of.is_empty() {
            return None;
        }
        let n = of.len() as f64;
        Some((
            of.iter().map(|r| r.summary.mean).sum::<f64>() / n,
            of.iter().map(|r| r.summary.sd).sum::<f64>() / n,
        ))
    };
    if let (Some(p), Some(s), Some(m)) =
        (by_mode(Mode::Preference), by_mode(Mode::Shaping), by_mode(Mode::Mixture))
    {
        let lowest_mean = p.0 <= s.0 && p.0 <= m.0;
        let lowest_sd = p.1 <= s.1 && p.1 <= m.1;
        let _ = writeln!(
            md,
            "4. *Preference improves the mean least but reduces the variance most* (Fig. 2a). \
             {} Averaged over the metrics, mean final return / sd: preference {} / {}, shaping \
             {} / {}, mixture {} / {} (least mean: {}; least sd: {}).\n",
            verdict(lowest_mean && lowest_sd),
            fmt(p.0),
            fmt(p.1),
            fmt(s.0),
            fmt(s.1),
            fmt(m.0),
            fmt(m.1),
            if lowest_mean { "yes" } else { "no" },
            if lowest_sd { "yes" } else { "no" }
        );
    }

    // 5. Against a strong optimizer.
    if let Some(strong) = rows.iter().find(|r| r.condition == Condition::Strong) {
        let best =
            ibo.iter().max_by(|a, b| a.summary.mean.total_cmp(&b.summary.mean)).expect("non-empty");
        let beaten = ibo.iter().filter(|r| r.summary.mean > strong.summary.mean).count();
        let _ = writeln!(
            md,
            "5. *Not a claim of the paper: how much does the simulated human add over a good \
             optimizer?* The strong baseline ({}) ends at {} against EI's {}; {} of {} IBO \
             conditions end above it; the best, {}, at {}.\n",
            strong.condition.label(),
            fmt(strong.summary.mean),
            fmt(ei.summary.mean),
            beaten,
            ibo.len(),
            best.condition.label(),
            fmt(best.summary.mean)
        );
    }
    md
}

fn metric_of(r: &TableRow) -> &'static str {
    r.condition.metric().map(|m| m.name()).unwrap_or("-")
}

fn pct(v: f64) -> String {
    if v.is_finite() {
        format!("{:.0}", 100.0 * v)
    } else {
        "-".into()
    }
}

fn list(items: impl Iterator<Item = String>) -> String {
    let v: Vec<String> = items.collect();
    if v.is_empty() {
        "none".into()
    } else {
        v.join(", ")
    }
}
