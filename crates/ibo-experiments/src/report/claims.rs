//! The markdown report: settings, the table of final returns, the current best at
//! checkpoints, and a check of each of the paper's claims against the numbers.

use super::analysis::{table, Analysis, Staircase, TableRow};
use super::{fmt, fmt_p, paper_figure, pretty, ALPHA};
use crate::condition::{Baseline, Condition, MetricName};
use crate::stats::mann_whitney_u;
use ibo_interactive::Mode;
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
        .filter(|r| {
            r.summary.mean > ei.summary.mean
                && r.versus_ei.is_some_and(|v| v.mann_whitney_p < ALPHA)
        })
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
        let ei_then =
            analysis.mean_at(&Condition::Baseline(Baseline::Ei), third).unwrap_or(f64::NAN);
        let ahead = ibo
            .iter()
            .filter(|r| analysis.mean_at(&r.condition, third).is_some_and(|v| v > ei_then))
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
                let fa = analysis.finals(&a.condition);
                let fb = analysis.finals(&b.condition);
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
    let shaping_regular = analysis.interactive(Mode::Shaping, MetricName::Regular);
    let mixture_regular = analysis.interactive(Mode::Mixture, MetricName::Regular);
    if let Some(Staircase { gain_share: share, episode_share: dm_share }) =
        shaping_regular.and_then(|c| analysis.staircase(c, 0))
    {
        let late = shaping_regular.and_then(|c| analysis.staircase(c, 55));
        let mixture = mixture_regular.and_then(|c| analysis.staircase(c, 0));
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
                Some(late) if exp.episodes > 55 => {
                    format!(
                        "; from episode 55 on {} % of the gain in {} % of the episodes",
                        pct(late.gain_share),
                        pct(late.episode_share)
                    )
                }
                _ => String::new(),
            },
            match mixture {
                Some(m) => {
                    format!(" (mixture / regular, for comparison: {} %)", pct(m.gain_share))
                }
                None => String::new(),
            }
        );
    }

    // 4. Preference: least improvement of the mean, least variance.
    /// Mean over a mode's metrics of the final return's mean and sd.
    struct ModeSummary {
        mean: f64,
        sd: f64,
    }
    let by_mode = |mode: Mode| -> Option<ModeSummary> {
        let of: Vec<&&TableRow> = ibo.iter().filter(|r| r.condition.mode() == Some(mode)).collect();
        if of.is_empty() {
            return None;
        }
        let n = of.len() as f64;
        Some(ModeSummary {
            mean: of.iter().map(|r| r.summary.mean).sum::<f64>() / n,
            sd: of.iter().map(|r| r.summary.sd).sum::<f64>() / n,
        })
    };
    if let (Some(p), Some(s), Some(m)) =
        (by_mode(Mode::Preference), by_mode(Mode::Shaping), by_mode(Mode::Mixture))
    {
        let lowest_mean = p.mean <= s.mean && p.mean <= m.mean;
        let lowest_sd = p.sd <= s.sd && p.sd <= m.sd;
        let _ = writeln!(
            md,
            "4. *Preference improves the mean least but reduces the variance most* (Fig. 2a). \
             {} Averaged over the metrics, mean final return / sd: preference {} / {}, shaping \
             {} / {}, mixture {} / {} (least mean: {}; least sd: {}).\n",
            verdict(lowest_mean && lowest_sd),
            fmt(p.mean),
            fmt(p.sd),
            fmt(s.mean),
            fmt(s.sd),
            fmt(m.mean),
            fmt(m.sd),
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
