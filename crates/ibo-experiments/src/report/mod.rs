//! `ibo report DIR`: the figures (SVG + PNG per panel, in the paper's layout), the table of
//! final returns with significance tests against the EI baseline, and a markdown report that
//! checks the paper's claims against the numbers. Three rooms: [`analysis`] (the numbers),
//! [`figures`] (the panels) and [`claims`] (the markdown).

pub mod analysis;
pub mod claims;
pub mod figures;

pub use analysis::{table, Analysis, RunCurve, Staircase, TableRow, VersusEi};

use crate::condition::{Baseline, Condition};
use crate::error::{io, Result};
use crate::plot::{self, BoxRow, Series};
use crate::stats::summarize;
use crate::store::csv_field;
use claims::markdown_report;
use figures::{color, curve};
use ibo_interactive::Mode;
use std::fmt::Write;
use std::path::{Path, PathBuf};

/// PNGs are rendered at this multiple of the SVG size.
pub const PNG_SCALE: f32 = 1.0;
/// The significance level of the report's statements.
pub const ALPHA: f64 = 0.05;

/// Title-case environment name.
fn pretty(environment: &str) -> &'static str {
    match environment {
        "cartpole" => "CartPole",
        "cartpole-halton" => "CartPole (Halton RBF basis)",
        "reacher-near" => "Reacher (near target)",
        "reacher" => "Reacher",
        "panda" => "Panda reach",
        "panda-cartesian" => "Panda reach (Cartesian path)",
        _ => "Task",
    }
}

/// Which figure of the paper the environment reproduces.
fn paper_figure(environment: &str) -> &'static str {
    match environment {
        "cartpole" | "cartpole-halton" => "Fig. 2",
        "reacher" | "reacher-near" => "Fig. 3",
        "panda" | "panda-cartesian" => "Fig. 4",
        _ => "-",
    }
}

/// The regime a task was calibrated to from baseline runs only, and the commit that fixed the
/// calibration before any IBO run on the task (issue 12); `None` for the original tasks.
fn calibration(environment: &str) -> Option<&'static str> {
    match environment {
        "cartpole-halton" => Some(
            "EI's mean current best at episode 150 at most 70 % of the best known return (500)",
        ),
        "reacher-near" => Some("EI reaches the target in most runs within 50 episodes"),
        "panda-cartesian" => Some("EI reaches the goal in some runs but not all"),
        _ => None,
    }
}

/// The commit of the calibration in [`calibration`].
const CALIBRATION_COMMIT: &str = "bbc39d5";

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
            "{runs_text}; simulated {} DM (dims {}, step {}, noise sd {}{}); mean current best return with 95 % CI",
            match exp.decision_maker.kind {
                crate::config::DmKind::Oracle => "oracle",
                crate::config::DmKind::Rollout => "rollout",
            },
            exp.decision_maker.dims,
            exp.decision_maker.step,
            exp.decision_maker.noise_sd,
            if exp.decision_maker.error_rate > 0.0 {
                format!(", wrong {}", exp.decision_maker.error_rate)
            } else {
                String::new()
            }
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
    let baselines: Vec<&(Condition, Vec<RunCurve>)> = analysis
        .results
        .iter()
        .filter(|(c, r)| c.mode().is_none() && c.in_flight() == 1 && !r.is_empty())
        .collect();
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
