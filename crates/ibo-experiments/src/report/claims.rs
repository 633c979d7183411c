//! The markdown report: settings, the table of final returns, the current best at
//! checkpoints, and a check of each of the paper's claims against the numbers.

use super::analysis::{table, Analysis, TableRow};
use super::{fmt, fmt_p, paper_figure, pretty, ALPHA};
use crate::condition::{Baseline, Condition, MetricName};
use crate::stats::{mann_whitney_u, t_quantile, tost_welch};
use ibo_interactive::{MetricConfig, Mode, RateBase};
use std::fmt::Write;

pub(crate) fn markdown_report(analysis: &Analysis, panels: &[(String, String)]) -> String {
    let exp = &analysis.experiment;
    let env = pretty(exp.environment());
    let mut md = String::new();
    let _ = writeln!(
        md,
        "# {env}: {} ({} of the paper)\n",
        exp.name(),
        paper_figure(exp.environment())
    );
    if let Some(regime) = super::calibration(exp.environment()) {
        let _ = writeln!(
            md,
            "The task was calibrated from EI-baseline runs alone, to this regime: {regime}. The \
             calibration (`docs/results/calibration/README.md` in the repository) was committed \
             in {} before any IBO condition ran on the task.\n",
            super::CALIBRATION_COMMIT
        );
    }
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
        let jobs = analysis.jobs.as_deref().unwrap_or("?");
        let _ = writeln!(
            md,
            "Wall time: {:.1} s{} with {jobs} worker thread{}, summed over the invocations that \
             ran the runs (an interrupted one counts up to its last finished run).\n",
            w,
            if w >= 60.0 {
                format!(" ({})", crate::progress::format_duration(w))
            } else {
                String::new()
            },
            if jobs == "1" { "" } else { "s" }
        );
    }
    let _ = writeln!(
        md,
        "All paper conditions use the paper's sampling scheme: {} candidates per ask drawn from \
         the PEI proposal (near-uniform until the DM updates it), EI (PI with kappa {}, UCB with \
         lambda {} for those baselines), no gradient polishing, no local candidates, {} \
         quasi-random initial points. The strong baseline is the library's default optimizer \
         (log-EI, and UCB at the asks whose fit reads the returns as noisy, over quasi-random \
         plus local candidates, 4 starts polished by L-BFGS). {}\n",
        exp.candidates,
        exp.pi_kappa(),
        exp.ucb_lambda(),
        exp.initial_points,
        dm_description(exp)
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
         suits returns with a ceiling{}). DM/run: mean number of DM episodes.\n",
        exp.episodes,
        if exp.environment().starts_with("cartpole") {
            ", as CartPole's 500"
        } else {
            " or a floor"
        }
    );
    let _ = writeln!(
        md,
        "| condition | runs | DM/run | mean | 95 % CI | median | sd | mean - EI | Welch p | MWU p |\n|---|---:|---:|---:|---|---:|---:|---:|---:|---:|"
    );
    let rows = table(analysis);
    for r in &rows {
        let s = &r.summary;
        let (diff, welch, mwu) = r.versus_ei.map_or((f64::NAN, f64::NAN, f64::NAN), |v| {
            (v.difference, v.welch_p, v.mann_whitney_p)
        });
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
            let v = analysis.mean_at(&r.condition, c).unwrap_or(f64::NAN);
            let _ = write!(line, " {} |", fmt(v));
        }
        let _ = writeln!(md, "{line}");
    }
    md.push('\n');
    md.push_str(&claims(analysis, &rows));
    md.push_str(&equal_interactions(analysis));
    md.push_str(&deviations(analysis));
    md.push_str("\n## Config\n\n```toml\n");
    md.push_str(&toml::to_string(exp.raw()).unwrap_or_default());
    md.push_str(
        "```\n\nFiles: `final_returns.csv` (one row per run); the full episode log is in \
                 `results.sqlite` of the results folder (`episodes.csv` is its CSV export).\n",
    );
    md
}

/// A claim's verdict.
enum Verdict {
    Holds,
    DoesNotHold,
    Inconclusive(String),
}

impl Verdict {
    fn show(&self) -> String {
        match self {
            Self::Holds => "**Holds.**".into(),
            Self::DoesNotHold => "**Does not hold.**".into(),
            Self::Inconclusive(why) => format!("**Inconclusive:** {why}."),
        }
    }
}

/// Which conditions end on a bound or a plateau: half of their runs or more end within 0.1 %
/// of the range of all final returns from one value. That value is the ceiling when it is the
/// largest final return of any run, the floor when it is the smallest, and a plateau
/// otherwise (the shipped `panda`'s flat -100 of timeouts). When every run ends at the same
/// value, every condition is at the ceiling.
struct Bounds {
    /// The largest final return of any run.
    top: f64,
    ceiling: Vec<Condition>,
    floor: Vec<Condition>,
    plateau: Vec<(Condition, f64)>,
}

impl Bounds {
    fn of(analysis: &Analysis) -> Self {
        let all: Vec<f64> = analysis
            .results
            .iter()
            .flat_map(|(_, runs)| runs.iter().map(|r| r.final_best()))
            .collect();
        let top = all.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        let bottom = all.iter().cloned().fold(f64::INFINITY, f64::min);
        let tolerance = 0.001 * (top - bottom);
        let (mut ceiling, mut floor, mut plateau) = (Vec::new(), Vec::new(), Vec::new());
        for (condition, runs) in &analysis.results {
            if runs.is_empty() {
                continue;
            }
            let finals: Vec<f64> = runs.iter().map(|r| r.final_best()).collect();
            let near = |v: f64| finals.iter().filter(|f| (*f - v).abs() <= tolerance).count();
            // The value most runs end near (the first one, on ties).
            let (value, count) = finals
                .iter()
                .map(|v| (*v, near(*v)))
                .fold((f64::NAN, 0), |best, c| if c.1 > best.1 { c } else { best });
            if 2 * count < finals.len() {
                continue;
            }
            if 2 * near(top) >= finals.len() {
                ceiling.push(condition.clone());
            } else if 2 * near(bottom) >= finals.len() {
                floor.push(condition.clone());
            } else {
                plateau.push((condition.clone(), value));
            }
        }
        Self { top, ceiling, floor, plateau }
    }

    /// Whether `condition` is at a bound or a plateau.
    fn holds(&self, condition: &Condition) -> bool {
        self.ceiling.contains(condition)
            || self.floor.contains(condition)
            || self.plateau.iter().any(|(c, _)| c == condition)
    }

    /// Why a claim about `conditions` cannot be judged, if one of them is at a bound or a
    /// plateau.
    fn problem(&self, conditions: &[&Condition]) -> Option<String> {
        let at = |list: &[Condition]| -> Vec<String> {
            conditions.iter().filter(|c| list.contains(c)).map(|c| c.label()).collect()
        };
        let (ceiling, floor) = (at(&self.ceiling), at(&self.floor));
        let plateau: Vec<String> = self
            .plateau
            .iter()
            .filter(|(c, _)| conditions.contains(&c))
            .map(|(c, v)| format!("{} ({})", c.label(), fmt(*v)))
            .collect();
        if !ceiling.is_empty() {
            Some(format!(
                "at the ceiling (half the runs or more end at the best final return of the \
                 experiment): {}",
                ceiling.join(", ")
            ))
        } else if !floor.is_empty() {
            Some(format!(
                "at the floor (half the runs or more end at the worst final return of the \
                 experiment): {}",
                floor.join(", ")
            ))
        } else if !plateau.is_empty() {
            Some(format!(
                "on a plateau (half the runs or more end at the same return): {}",
                plateau.join(", ")
            ))
        } else {
            None
        }
    }
}

/// Draws of [`alike_resolution`]'s simulation: its chance is within about 0.7 % of the exact
/// one, well inside the tenths the report states.
const ALIKE_DRAWS: usize = 4000;

/// How the equivalence test at a margin of EI's sd resolves with `runs` runs per condition:
/// the difference of two means, in sd, below which they are found alike when both samples'
/// sds come out as the true one, `1 - t(1 - ALPHA, 2 runs - 2) sqrt(2 / runs)`, and the
/// chance that two conditions with equal means and spread are found alike. The chance is
/// simulated with the report's own test (normal returns, [`ALIKE_DRAWS`] seeded draws), since
/// the margin and the standard errors are estimates: with 6 runs the bound is negative, yet a
/// sample of small spread is found alike now and then.
fn alike_resolution(runs: usize) -> (f64, f64) {
    if runs < 2 {
        return (0.0, 0.0);
    }
    let n = runs as f64;
    let bound = 1.0 - t_quantile(1.0 - ALPHA, 2.0 * n - 2.0) * (2.0 / n).sqrt();
    let mut rng = ibo_core::Rng::seed_from_u64(runs as u64);
    let mut alike = 0;
    for _ in 0..ALIKE_DRAWS {
        let ei: Vec<f64> = (0..runs).map(|_| rng.normal()).collect();
        let other: Vec<f64> = (0..runs).map(|_| rng.normal()).collect();
        let margin = crate::stats::variance(&ei).sqrt();
        if margin > 0.0 && tost_welch(&other, &ei, margin).is_ok_and(|p| p < ALPHA) {
            alike += 1;
        }
    }
    (bound, alike as f64 / ALIKE_DRAWS as f64)
}

/// The report's sentence on [`alike_resolution`].
fn alike_sentence(runs: usize) -> String {
    let (bound, chance) = alike_resolution(runs);
    const TENTHS: [&str; 11] = [
        "almost never",
        "about once in ten times",
        "about twice in ten times",
        "about three times in ten",
        "about four times in ten",
        "about five times in ten",
        "about six times in ten",
        "about seven times in ten",
        "about eight times in ten",
        "about nine times in ten",
        "nearly always",
    ];
    let found = if chance == 0.0 {
        "can never be found alike".to_string()
    } else {
        format!("are found alike {}", TENTHS[((chance * 10.0).round() as usize).min(10)])
    };
    let why = if chance == 0.0 {
        "a margin of one sd is finer than so few runs resolve".to_string()
    } else if bound > 0.0 {
        format!("the difference must stay below about {bound:.2} sd")
    } else {
        "so few runs resolve a margin of one sd only when a sample's spread comes out small"
            .to_string()
    };
    format!("With {runs} runs per condition, two equal conditions {found} ({why}).")
}

/// The section that checks the paper's claims.
fn claims(analysis: &Analysis, rows: &[TableRow]) -> String {
    let exp = &analysis.experiment;
    let mut md = String::from("## The paper's claims, checked against these numbers\n\n");
    let ei = rows.iter().find(|r| r.condition == Condition::Baseline(Baseline::Ei));
    let ibo: Vec<&TableRow> = rows.iter().filter(|r| r.condition.mode().is_some()).collect();
    let (Some(ei), false) = (ei, ibo.is_empty()) else {
        let configured = exp.conditions.contains(&Condition::Baseline(Baseline::Ei))
            && exp.conditions.iter().any(|c| c.mode().is_some());
        md.push_str(if configured {
            "No claim to check yet: the EI baseline or every IBO condition has no finished run. \
             Finish the experiment with `--resume`.\n"
        } else {
            "No claim to check: the config has no EI baseline or no IBO condition.\n"
        });
        return md;
    };
    let ei_finals = analysis.finals(&ei.condition);
    let margin = ei.summary.sd;
    let _ = writeln!(
        md,
        "Each claim is judged by a rule: it **holds**, **does not hold**, or is \
         **inconclusive**. It is inconclusive when a bound or a plateau decides it, and when \
         the tests can say neither way. A condition is at a bound or on a plateau when half its \
         runs or more end within 0.1 % of the range of all final returns from one value: the \
         ceiling, the floor, or a plateau between them. \"Higher\" and \"lower\" are the \
         Mann-Whitney U test at p < {ALPHA}, uncorrected for multiple comparisons, in the \
         direction of its statistic: a condition is higher when a run of it beats a run of the \
         other in more than half of the pairs. \"Alike\" is an equivalence test on the means: \
         two one-sided Welch t-tests (TOST) at p < {ALPHA}. Its margin delta is the sd of EI's \
         final returns (delta = {}), so a difference smaller than the baseline's run-to-run \
         spread counts as alike. {} {}\n",
        fmt(margin),
        alike_sentence(exp.runs),
        match exp.decision_maker.kind {
            crate::config::DmKind::Oracle => {
                "The simulated decision maker has the defaults of `ibo-interactive` and was \
                 not tuned to produce these outcomes."
            }
            crate::config::DmKind::Rollout => {
                "The rollout decision maker's rules were set by its unit checks on random \
                 points, not on these outcomes."
            }
        }
    );
    let bounds = Bounds::of(analysis);
    let alike =
        |a: &[f64], b: &[f64]| margin > 0.0 && tost_welch(a, b, margin).is_ok_and(|p| p < ALPHA);
    let mwu = |a: &[f64], b: &[f64]| mann_whitney_u(a, b).map(|t| t.p_value).unwrap_or(1.0);
    let mut number = 0;
    let mut item = |md: &mut String, text: String| {
        number += 1;
        let _ = writeln!(md, "{number}. {text}\n");
    };

    // IBO conditions end above the EI baseline.
    let above_ei = |conditions: &[&TableRow]| -> (Verdict, String) {
        let mut higher = Vec::new();
        let mut lower = Vec::new();
        let mut same = Vec::new();
        let mut open = Vec::new();
        for r in conditions {
            let finals = analysis.finals(&r.condition);
            let label = format!(
                "{} ({}, median {})",
                r.condition.label(),
                fmt(r.summary.mean),
                fmt(r.summary.median)
            );
            if mwu(&finals, &ei_finals) < ALPHA {
                if tends_higher(&finals, &ei_finals) {
                    higher.push(label);
                } else {
                    lower.push(label);
                }
            } else if alike(&finals, &ei_finals) {
                same.push(label);
            } else {
                open.push(label);
            }
        }
        // A condition that is lower refutes the claim, and one higher than EI at the floor
        // is still higher (the test handles ties). EI at a bound or on a plateau leaves the
        // remaining verdicts to the bound: "alike" and "neither" are then inconclusive.
        let verdict = if !lower.is_empty() {
            Verdict::DoesNotHold
        } else if open.is_empty() && same.is_empty() {
            Verdict::Holds
        } else if let Some(problem) = bounds.problem(&[&ei.condition]) {
            Verdict::Inconclusive(problem)
        } else if !same.is_empty() {
            Verdict::DoesNotHold
        } else {
            Verdict::Inconclusive(format!(
                "{} of {} conditions are neither higher than EI nor alike",
                open.len(),
                conditions.len()
            ))
        };
        let detail = format!(
            "EI ends at {} (median {}). Higher: {}. Lower: {}. Alike: {}. Neither: {}.",
            fmt(ei.summary.mean),
            fmt(ei.summary.median),
            list(higher.into_iter()),
            list(lower.into_iter()),
            list(same.into_iter()),
            list(open.into_iter())
        );
        (verdict, detail)
    };
    let (verdict, detail) = above_ei(&ibo);
    item(
        &mut md,
        format!(
            "*Every IBO condition ends above the EI baseline* (paper: \"IBO can outperform the \
             baseline in all experiments\", Fig. 2d; Figs. 3 and 4 say the same for Reacher and \
             the robot). Rule: every IBO condition is higher than EI. {} {detail}",
            verdict.show()
        ),
    );

    // The baseline falls behind after 35 episodes (CartPole).
    let environment = exp.environment();
    if environment.starts_with("cartpole") {
        let from = 35;
        let mut checkpoints: Vec<usize> =
            analysis.checkpoints().into_iter().filter(|&c| c >= from).collect();
        if exp.episodes > from && !checkpoints.contains(&from) {
            checkpoints.insert(0, from);
        }
        // EI's mean at the best final return of the experiment: no IBO mean can be above it.
        let top = bounds.top;
        let mut behind_open = 0;
        let mut behind_at_ceiling = 0;
        let at: Vec<String> = checkpoints
            .iter()
            .map(|&c| {
                let ei_then = analysis.mean_at(&ei.condition, c).unwrap_or(f64::NAN);
                let ahead = ibo
                    .iter()
                    .filter(|r| analysis.mean_at(&r.condition, c).is_some_and(|v| v > ei_then))
                    .count();
                if ahead < ibo.len() {
                    if ei_then >= top - 1e-9 * top.abs().max(1.0) {
                        behind_at_ceiling += 1;
                    } else {
                        behind_open += 1;
                    }
                }
                format!("episode {c}: {ahead} of {} ahead of EI's {}", ibo.len(), fmt(ei_then))
            })
            .collect();
        let verdict = if exp.episodes <= from {
            Verdict::Inconclusive(format!("the runs are {} episodes long", exp.episodes))
        } else if behind_open > 0 {
            Verdict::DoesNotHold
        } else if behind_at_ceiling > 0 {
            Verdict::Inconclusive(
                "EI's mean is at the ceiling where a condition is not ahead".into(),
            )
        } else {
            Verdict::Holds
        };
        item(
            &mut md,
            format!(
                "*The baseline cannot keep up with any IBO condition beyond 35 episodes* (paper, \
                 Fig. 2). Rule: at episode {from} and every checkpoint after it, every IBO \
                 condition's mean current best is above EI's (means, no test). {}{}",
                verdict.show(),
                if at.is_empty() { String::new() } else { format!(" {}.", at.join(", ")) }
            ),
        );
    }

    // Mixture conditions end alike.
    let mixtures: Vec<&&TableRow> =
        ibo.iter().filter(|r| r.condition.mode() == Some(Mode::Mixture)).collect();
    if mixtures.len() >= 2 {
        let (mut different, mut equivalent, mut pairs) = (0, 0, 0);
        let mut smallest_p: f64 = 1.0;
        for (i, a) in mixtures.iter().enumerate() {
            for b in &mixtures[i + 1..] {
                let (fa, fb) = (analysis.finals(&a.condition), analysis.finals(&b.condition));
                pairs += 1;
                let p = mwu(&fa, &fb);
                smallest_p = smallest_p.min(p);
                if p < ALPHA {
                    different += 1;
                } else if alike(&fa, &fb) {
                    equivalent += 1;
                }
            }
        }
        // Two mixtures at the same bound would look alike because of the bound.
        let compared: Vec<&Condition> = mixtures.iter().map(|r| &r.condition).collect();
        let at_bound = compared.iter().filter(|c| bounds.holds(c)).count();
        let verdict = if different > 0 {
            Verdict::DoesNotHold
        } else if at_bound >= 2 {
            Verdict::Inconclusive(bounds.problem(&compared).unwrap_or_default())
        } else if equivalent == pairs {
            Verdict::Holds
        } else {
            Verdict::Inconclusive(format!(
                "{} of {pairs} pairs neither differ nor are shown alike within delta",
                pairs - equivalent
            ))
        };
        item(
            &mut md,
            format!(
                "*The mixture conditions end alike, whatever the metric* (paper: \"the mixture \
                 experiments perform almost identically in both the mean and the variance, \
                 independent of the IM\", Fig. 2d). Rule: every pair is alike (TOST on the means; \
                 the variances are shown, not tested). {} Means \
                 {}; sds {}; {different} of {pairs} pairs differ, {equivalent} are alike; \
                 smallest pairwise Mann-Whitney p = {}.",
                verdict.show(),
                list(mixtures.iter().map(|r| format!("{} {}", metric_of(r), fmt(r.summary.mean)))),
                list(mixtures.iter().map(|r| fmt(r.summary.sd))),
                fmt_p(smallest_p)
            ),
        );
    }

    // Shaping with the regular metric is a staircase from episode 55 on.
    if let Some(shaping) = analysis.interactive(Mode::Shaping, MetricName::Regular) {
        const FROM: usize = 55;
        let late = analysis.staircase(shaping, FROM);
        // A ceiling removes later gains in every episode alike, so the share of the gain that
        // comes in DM episodes is still judged; no gain at all is inconclusive.
        let verdict = match late {
            _ if exp.episodes <= FROM => {
                Verdict::Inconclusive(format!("the runs are {} episodes long", exp.episodes))
            }
            Some(l) if l.episode_share == 0.0 => {
                Verdict::Inconclusive("no DM episode from episode 55 on".into())
            }
            Some(l) if !l.gain_share.is_finite() => {
                Verdict::Inconclusive("the best return does not improve from episode 55 on".into())
            }
            Some(l) if l.gain_share >= 0.8 => Verdict::Holds,
            Some(_) => Verdict::DoesNotHold,
            None => Verdict::Inconclusive("no episodes from 55 on".into()),
        };
        let numbers = match late {
            Some(l) => format!(
                "From episode 55 on, {} % of shaping / regular's gain of the best return came in \
                 DM episodes, which are {} % of those episodes",
                pct(l.gain_share),
                pct(l.episode_share)
            ),
            None => "No episode from 55 on".into(),
        };
        let whole = analysis
            .staircase(shaping, 0)
            .map(|w| format!("; over the whole run, {} % of the gain", pct(w.gain_share)))
            .unwrap_or_default();
        item(
            &mut md,
            format!(
                "*Shaping alone with the regular metric improves only at interaction episodes \
                 from the 55th episode on, a staircase* (paper, Fig. 2b). Rule: at least 80 % of \
                 the gain from episode 55 on comes in DM episodes. {} {numbers}{whole}.",
                verdict.show()
            ),
        );
    }

    // Preference: least improvement of the mean, least variance.
    let by_mode = |mode: Mode| -> Option<(f64, f64, Vec<&Condition>)> {
        let of: Vec<&&TableRow> = ibo.iter().filter(|r| r.condition.mode() == Some(mode)).collect();
        if of.is_empty() {
            return None;
        }
        let n = of.len() as f64;
        Some((
            of.iter().map(|r| r.summary.mean).sum::<f64>() / n,
            of.iter().map(|r| r.summary.sd).sum::<f64>() / n,
            of.iter().map(|r| &r.condition).collect(),
        ))
    };
    if let (Some(p), Some(s), Some(m)) =
        (by_mode(Mode::Preference), by_mode(Mode::Shaping), by_mode(Mode::Mixture))
    {
        let lowest_sd = p.1 <= s.1 && p.1 <= m.1;
        let pooled = |conditions: &[&Condition]| -> Vec<f64> {
            conditions.iter().flat_map(|c| analysis.finals(c)).collect()
        };
        let (fp, fs, fm) = (pooled(&p.2), pooled(&s.2), pooled(&m.2));
        let lower = |other: &[f64]| mwu(&fp, other) < ALPHA && !tends_higher(&fp, other);
        let higher = |other: &[f64]| mwu(&fp, other) < ALPHA && tends_higher(&fp, other);
        let all: Vec<&Condition> = p.2.iter().chain(&s.2).chain(&m.2).cloned().collect();
        let verdict = if higher(&fs) || higher(&fm) || !lowest_sd {
            Verdict::DoesNotHold
        } else if let Some(problem) = bounds.problem(&all) {
            Verdict::Inconclusive(problem)
        } else if lower(&fs) && lower(&fm) {
            Verdict::Holds
        } else {
            Verdict::Inconclusive(
                "preference's final returns are not lower than both other modes' (Mann-Whitney)"
                    .into(),
            )
        };
        item(
            &mut md,
            format!(
                "*Preference improves the mean least but reduces the variance most* (Fig. 2a). \
                 Rule: the final returns of preference (its metrics pooled) are lower than \
                 shaping's and mixture's (Mann-Whitney), and its sd, averaged over the metrics, \
                 is the lowest of the three modes (a point estimate). {} Mean / sd: preference \
                 {} / {}, shaping {} / {}, mixture {} / {}; Mann-Whitney p of preference against \
                 shaping {}, against mixture {}.",
                verdict.show(),
                fmt(p.0),
                fmt(p.1),
                fmt(s.0),
                fmt(s.1),
                fmt(m.0),
                fmt(m.1),
                fmt_p(mwu(&fp, &fs)),
                fmt_p(mwu(&fp, &fm))
            ),
        );
    }

    // The reaching tasks: the share of runs that reach the target.
    let max_steps = exp.task().environment().map(|e| e.max_steps()).unwrap_or(0);
    let reaching = environment.starts_with("reacher") || environment.starts_with("panda");
    if reaching && max_steps > 0 {
        // A run reached the target when its best return beats a timeout's, -max_steps.
        let threshold = -(max_steps as f64);
        let reached = |c: &Condition| {
            let finals = analysis.finals(c);
            (finals.iter().filter(|v| **v > threshold).count(), finals.len())
        };
        let (ei_hit, ei_n) = reached(&ei.condition);
        if environment.starts_with("reacher") {
            let verdict =
                if ei_hit * 5 >= ei_n * 4 { Verdict::Holds } else { Verdict::DoesNotHold };
            item(
                &mut md,
                format!(
                    "*The baseline has no great difficulty in finding the solution* (paper, \
                     Reacher). Rule: at least 80 % of EI's runs reach the target (a best return \
                     above {threshold}, the score of a timeout). {} {ei_hit} of {ei_n} EI runs \
                     reach it.",
                    verdict.show()
                ),
            );
            let improved: Vec<&&TableRow> = ibo
                .iter()
                .filter(|r| r.summary.mean > ei.summary.mean && r.summary.sd < ei.summary.sd)
                .collect();
            let (verdict, detail) = above_ei(&ibo);
            // Both parts must hold; a failed point check refutes the claim whatever the test.
            let verdict = match verdict {
                _ if improved.len() < ibo.len() => Verdict::DoesNotHold,
                other => other,
            };
            item(
                &mut md,
                format!(
                    "*All variants improve the performance and reduce the variance* (paper, Fig. \
                     3). Rule: every IBO condition is higher than EI and has a smaller sd. {} {} \
                     of {} IBO conditions have both a higher mean and a smaller sd than EI (sd \
                     {}). {detail}",
                    verdict.show(),
                    improved.len(),
                    ibo.len(),
                    fmt(ei.summary.sd)
                ),
            );
        }
        if environment.starts_with("panda") {
            let shown = [
                (Mode::Preference, MetricName::Improvement),
                (Mode::Shaping, MetricName::Random),
                (Mode::Mixture, MetricName::Regular),
            ];
            let fig4: Vec<&TableRow> = ibo
                .iter()
                .filter(|r| {
                    shown.iter().any(|(m, k)| {
                        r.condition.mode() == Some(*m) && r.condition.metric() == Some(*k)
                    })
                })
                .cloned()
                .collect();
            if !fig4.is_empty() {
                let (verdict, detail) = above_ei(&fig4);
                // Conditions of the figure that the config does not list (not those that have
                // no finished run yet: the report of an unfinished experiment says so above).
                let missing: Vec<String> = shown
                    .iter()
                    .filter(|(m, k)| {
                        !exp.conditions
                            .iter()
                            .any(|c| c.mode() == Some(*m) && c.metric() == Some(*k))
                    })
                    .map(|(m, k)| format!("{} / {}", m.name(), k.name()))
                    .collect();
                let missing = match missing.len() {
                    0 => String::new(),
                    1 => format!(" This config has no {}: it is not judged.", missing[0]),
                    _ => format!(
                        " This config has no {}: they are not judged.",
                        missing.join(" and no ")
                    ),
                };
                item(
                    &mut md,
                    format!(
                        "*The robot's three IBO conditions end above the baseline* (paper, Fig. \
                         4: preference / improvement, shaping / random, mixture / regular). \
                         Rule: each is higher than EI. {} {detail}{missing}",
                        verdict.show()
                    ),
                );
            }
        }
        let rates: Vec<String> = rows
            .iter()
            .map(|r| {
                let (hit, n) = reached(&r.condition);
                format!("{} {hit}/{n}", r.condition.label())
            })
            .collect();
        let _ = writeln!(
            md,
            "Runs that reach the target (best return above {threshold}): {}.\n",
            list(rates.into_iter())
        );
    }

    // Against a strong optimizer.
    if let Some(strong) = rows.iter().find(|r| r.condition == Condition::Strong) {
        let best =
            ibo.iter().max_by(|a, b| a.summary.mean.total_cmp(&b.summary.mean)).expect("non-empty");
        let beaten = ibo.iter().filter(|r| r.summary.mean > strong.summary.mean).count();
        let _ = writeln!(
            md,
            "Not a claim of the paper: how much does the simulated human add over a good \
             optimizer? The strong baseline ({}) ends at {} against EI's {}; {} of {} IBO \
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

/// Where this experiment departs from the paper's setup, as far as the paper describes it.
fn deviations(analysis: &Analysis) -> String {
    let exp = &analysis.experiment;
    let environment = exp.environment();
    let mut md = String::from("## Deviations from the paper\n\n");
    let mut line = |text: String| {
        let _ = writeln!(md, "- {text}");
    };
    line(format!(
        "Task `{environment}`: {} The paper's own environments, rewards and hyperparameters \
         are on its supplementary pages, which this report does not use.",
        exp.task().config().description
    ));
    if environment.starts_with("panda") {
        line(
            "The robot is simulated (a planar Cartesian velocity interface within Franka's \
             published limits), not the real Franka Emika Panda of the paper."
                .into(),
        );
    }
    line(
        "Model of the paper's conditions: a GP with one lengthscale, Matern 3/2 and plain \
         marginal likelihood, as the paper describes. The strong baseline uses the library's \
         default model instead and is not a condition of the paper."
            .into(),
    );
    line(format!(
        "The paper does not say how it maximizes PEI. Here it is the best of {} candidates \
         drawn from the proposal per ask, with no local search.",
        exp.candidates
    ));
    line(format!("The decision maker is simulated, not a person. {}", dm_description(exp)));
    let improvement = exp.conditions.iter().find_map(|c| match c.base() {
        Condition::Interactive { settings: s @ MetricConfig::Improvement { .. }, .. } => {
            Some(s.clone())
        }
        _ => None,
    });
    if let Some(MetricConfig::Improvement { window, threshold, relative_to }) = improvement {
        let base = match relative_to {
            RateBase::Run => format!(
                "divided by the run's mean improvement per episode since its first episode; it \
                 asks when that ratio is below {threshold}"
            ),
            RateBase::Best => format!(
                "divided by the absolute best at the window's start; it asks when that \
                 relative rate is below {threshold} per episode"
            ),
        };
        line(format!(
            "The paper's improvement metric gives no formula. Here the rate is measured on the \
             best return so far (all episodes, the decision maker's included): its improvement \
             per episode over the last {window} completed episodes, {base}. After a query it \
             waits {window} episodes, so that the next judgement sees only episodes after the \
             answer."
        ));
    }
    let paper_runs = if environment.starts_with("panda") { 10 } else { 25 };
    if exp.runs != paper_runs {
        line(format!("{} runs per condition, where the paper has {paper_runs}.", exp.runs));
    }
    md.push('\n');
    md
}

/// What the simulated decision maker of `exp` does, in a sentence or two.
pub(crate) fn dm_description(exp: &crate::Experiment) -> String {
    let dm = &exp.decision_maker;
    match dm.kind {
        crate::config::DmKind::Oracle => format!(
            "The simulated decision maker is the oracle: it knows the task's reference solution \
             x_ref, moves the {} parameters of x_best farthest from it {} of the way toward it \
             (hand noise sd {} of the range) and prefers the {} closest ones. It never looks at \
             a rollout.",
            dm.dims, dm.step, dm.noise_sd, dm.dims
        ),
        crate::config::DmKind::Rollout => format!(
            "The simulated decision maker looks at the rollout of x_best and edits what it sees \
             (`ibo_experiments::rollout_dm`): it moves the {} parameters with the largest edits \
             {} of the way (hand noise sd {} of the range), prefers the {} it would change \
             least, and answers wrong (the edit reversed) with probability {}. It does not know \
             a reference solution.",
            dm.dims, dm.step, dm.noise_sd, dm.dims, dm.error_rate
        ),
    }
}

/// Whether a run of `a` beats a run of `b` in more than half of the pairs (ties count half):
/// the direction of the Mann-Whitney U statistic.
fn tends_higher(a: &[f64], b: &[f64]) -> bool {
    mann_whitney_u(a, b).is_ok_and(|t| t.statistic > 0.5 * (a.len() * b.len()) as f64)
}

/// The metrics of each mode compared at an equal number of interactions: the best return
/// right after each run's K-th DM episode, with K the smallest number of DM episodes any run
/// of the mode's conditions had.
fn equal_interactions(analysis: &Analysis) -> String {
    let mut md = String::from(
        "## The metrics at equal numbers of interactions\n\n\
         The metrics ask different numbers of times (DM/run above). So within each mode, every \
         metric is also read at the same number of interactions K. K is the fewest DM episodes \
         of any run of that mode. The value read is the mean (median) best return right after \
         each run's K-th DM episode, and the episode at which that happened.\n\n\
         | mode | K | metric | best after the K-th interaction | at episode (mean) |\n\
         |---|---:|---|---:|---:|\n",
    );
    let mut any = false;
    for mode in [Mode::Preference, Mode::Shaping, Mode::Mixture] {
        let conditions: Vec<(&Condition, &Vec<super::analysis::RunCurve>)> = analysis
            .results
            .iter()
            .filter(|(c, runs)| c.mode() == Some(mode) && c.in_flight() == 1 && !runs.is_empty())
            .map(|(c, runs)| (c, runs))
            .collect();
        let Some(k) =
            conditions.iter().flat_map(|(_, runs)| runs.iter().map(|r| r.interactions())).min()
        else {
            continue;
        };
        if k == 0 || conditions.len() < 2 {
            continue;
        }
        any = true;
        for (condition, runs) in conditions {
            let mut best = Vec::new();
            let mut episodes = Vec::new();
            for run in runs {
                let at = run
                    .sources
                    .iter()
                    .enumerate()
                    .filter(|(_, s)| **s == ibo_interactive::Source::Dm)
                    .nth(k - 1)
                    .map(|(e, _)| e)
                    .expect("every run has at least K DM episodes");
                best.push(run.best[at]);
                episodes.push((at + 1) as f64);
            }
            let _ = writeln!(
                md,
                "| {} | {k} | {} | {} ({}) | {:.1} |",
                mode,
                condition.metric().map(|m| m.name()).unwrap_or("-"),
                fmt(crate::stats::mean(&best)),
                fmt(crate::stats::quantile(&best, 0.5)),
                crate::stats::mean(&episodes)
            );
        }
    }
    if !any {
        return String::new();
    }
    md.push('\n');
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::report::analysis::RunCurve;
    use ibo_interactive::{MetricConfig, Source};

    /// 60 episodes, 25 runs: EI and the three modes under the regular metric.
    const CONFIG: &str = r#"
name = "claims"
seed = 1
episodes = 60
runs = 25
[task]
environment = "cartpole-halton"
representation = "state_basis"
[optimizer]
initial_points = 5
candidates = 16
[baselines]
acquisitions = ["ei"]
pi_kappa = 0.01
ucb_lambda = 2.0
strong = false
[interaction]
modes = ["preference", "shaping", "mixture"]
metrics = ["regular"]
regular = { every = 10 }
[decision_maker]
dims = 2
step = 0.5
noise_sd = 0.02
"#;

    /// A run whose best return rises linearly from 10 to `last`; DM episodes every 10, and
    /// with `staircase` all of the gain from episode 55 on comes at the DM episode 59.
    fn run(last: f64, staircase: bool) -> RunCurve {
        let n = 60;
        let mut sources = vec![Source::Bo; n];
        for (e, s) in sources.iter_mut().enumerate() {
            if e < 5 {
                *s = Source::Init;
            } else if e % 10 == 9 {
                *s = Source::Dm;
            }
        }
        let best = (0..n)
            .map(|e| {
                if staircase && e >= 55 {
                    if e >= 59 {
                        last
                    } else {
                        10.0 + (last - 10.0) * 54.0 / 59.0
                    }
                } else {
                    10.0 + (last - 10.0) * e as f64 / 59.0
                }
            })
            .collect();
        RunCurve { best, sources }
    }

    /// 25 runs with final returns `centre + spread * k`, k = -2..2, five times each.
    fn runs(centre: f64, spread: f64, staircase: bool) -> Vec<RunCurve> {
        (0..25).map(|i| run(centre + spread * ((i % 5) as f64 - 2.0), staircase)).collect()
    }

    fn analysis(ei: Vec<RunCurve>, modes: [Vec<RunCurve>; 3]) -> Analysis {
        let experiment = crate::Experiment::from_toml(CONFIG, "claims.toml").unwrap();
        let mut results = vec![(Condition::Baseline(Baseline::Ei), ei)];
        for (mode, curves) in
            [Mode::Preference, Mode::Shaping, Mode::Mixture].into_iter().zip(modes)
        {
            let condition = Condition::Interactive {
                mode,
                metric: MetricName::Regular,
                settings: MetricConfig::Regular { every: 10 },
            };
            results.push((condition, curves));
        }
        Analysis { experiment, results, wall_seconds: None, jobs: None }
    }

    fn verdicts(analysis: &Analysis) -> Vec<String> {
        claims(analysis, &table(analysis))
            .lines()
            .filter(|l| l.chars().next().is_some_and(|c| c.is_ascii_digit()))
            .map(|l| {
                let start = l.find("**").expect("a verdict");
                let end = l[start + 2..].find("**").expect("closed") + start + 2;
                l[start + 2..end].to_string()
            })
            .collect()
    }

    /// IBO far above EI: "every IBO condition above EI" holds; the baseline falls behind from
    /// 35 on; a staircase from 55 holds; preference is lowest in mean but not in sd.
    #[test]
    fn clear_gains_hold() {
        let a = analysis(
            runs(100.0, 10.0, false),
            [runs(200.0, 1.0, false), runs(250.0, 10.0, true), runs(300.0, 10.0, false)],
        );
        let v = verdicts(&a);
        assert_eq!(v[0], "Holds.", "{v:?}");
        assert_eq!(v[1], "Holds.", "{v:?}");
        assert_eq!(v[2], "Holds.", "the staircase: {v:?}");
        assert_eq!(v[3], "Holds.", "preference lowest mean and sd: {v:?}");
    }

    /// Everything at the same ceiling: the comparisons of final returns are inconclusive, not
    /// "not reproduced".
    #[test]
    fn a_shared_ceiling_is_inconclusive() {
        let a = analysis(
            runs(500.0, 0.0, false),
            [runs(500.0, 0.0, false), runs(500.0, 0.0, false), runs(500.0, 0.0, false)],
        );
        let v = verdicts(&a);
        // Above EI, and preference's spread: decided by the ceiling. The curves on the way
        // there are equal, so "ahead of EI from episode 35" does not hold.
        assert!(v[0].starts_with("Inconclusive"), "{v:?}");
        assert_eq!(v[1], "Does not hold.", "{v:?}");
        assert!(v[3].starts_with("Inconclusive"), "{v:?}");
    }

    /// IBO conditions that match EI within the margin are alike: the claim does not hold.
    #[test]
    fn equivalence_is_tested_not_assumed() {
        let a = analysis(
            runs(100.0, 10.0, false),
            [runs(100.0, 1.0, false), runs(100.5, 1.0, false), runs(99.5, 1.0, false)],
        );
        let text = claims(&a, &table(&a));
        let first = text.lines().find(|l| l.starts_with("1.")).unwrap();
        assert!(
            first.contains("**Does not hold.**") && first.contains("Alike: preference"),
            "{first}"
        );
    }

    /// A condition below EI refutes "every IBO condition above EI" even when EI sits at the
    /// ceiling; one that only ties it there leaves the claim inconclusive.
    #[test]
    fn lower_refutes_at_the_ceiling() {
        let lower = analysis(
            runs(500.0, 0.0, false),
            [runs(400.0, 10.0, false), runs(500.0, 0.0, false), runs(500.0, 0.0, false)],
        );
        assert_eq!(verdicts(&lower)[0], "Does not hold.");
        let tie = analysis(
            runs(500.0, 0.0, false),
            [runs(500.0, 0.0, false), runs(500.0, 0.0, false), runs(500.0, 0.0, false)],
        );
        assert!(verdicts(&tie)[0].starts_with("Inconclusive"));
    }

    /// Half the runs on one value between the best and the worst is a plateau (the shipped
    /// Panda's flat -100): conditions on it are not told apart.
    #[test]
    fn a_plateau_is_inconclusive() {
        let flat = |crash: f64| -> Vec<RunCurve> {
            (0..25).map(|i| run(if i % 3 == 0 { crash } else { -100.0 }, false)).collect()
        };
        let mut best = flat(-120.0);
        best[0] = run(-50.0, false);
        let a = analysis(flat(-130.0), [flat(-125.0), best, flat(-120.0)]);
        let v = verdicts(&a);
        assert!(v[0].starts_with("Inconclusive"), "{v:?}");
        let text = claims(&a, &table(&a));
        assert!(text.contains("on a plateau"), "{text}");
    }

    /// The resolution of "alike" follows the runs of the config. At 25 runs the bound is
    /// 1 - t(0.95, 48) sqrt(2/25) = 1 - 1.6772 * 0.28284 = 0.5256 sd (t(0.95, 48) = 1.6772
    /// from a t table; scipy.stats.t.ppf(0.95, 48) gives 1.67722), the sentence every 25-run
    /// report carries. The chances are checked against a reviewer's independent Monte Carlo
    /// of the same TOST (20 000 draws, Python): 0.8 % at 5 runs, 6.3 % at 6, 35.5 % at 10,
    /// 91 % at 25. At 3 and 4 runs no sample can be found alike: that needs
    /// t(0.95, n - 1) < sqrt(n) even when the second sample has no spread (2.92 > 1.73, 2.35 > 2).
    #[test]
    fn the_resolution_of_alike_follows_the_runs() {
        let (bound, chance) = alike_resolution(25);
        assert!((bound - 0.5256).abs() < 1e-3, "{bound}");
        assert!((0.88..0.94).contains(&chance), "{chance}");
        assert_eq!(
            alike_sentence(25),
            "With 25 runs per condition, two equal conditions are found alike about nine times \
             in ten (the difference must stay below about 0.53 sd)."
        );
        for (runs, low, high) in [(5, 0.0, 0.03), (6, 0.03, 0.10), (10, 0.31, 0.40)] {
            let (_, chance) = alike_resolution(runs);
            assert!((low..high).contains(&chance), "{runs} runs: {chance}");
        }
        for runs in [3, 4] {
            assert!(alike_resolution(runs).1 <= 0.0, "{runs} runs");
            assert!(alike_sentence(runs).contains("can never be found alike"), "{runs}");
        }
        assert!(alike_sentence(6).contains("only when a sample's spread comes out small"));
    }

    /// Until the EI baseline and an IBO condition have finished runs, the claims section says
    /// so, instead of claiming the config has neither.
    #[test]
    fn an_unfinished_experiment_has_no_claims_yet() {
        let mut a = analysis(runs(100.0, 5.0, false), [runs(100.0, 5.0, false), vec![], vec![]]);
        a.results.truncate(1); // only EI has finished runs
        let text = claims(&a, &table(&a));
        assert!(text.contains("No claim to check yet"), "{text}");
        a.experiment.conditions.retain(|c| c.mode().is_none()); // a baselines-only config
        let text = claims(&a, &table(&a));
        assert!(text.contains("the config has no EI baseline or no IBO condition"), "{text}");
    }
}
