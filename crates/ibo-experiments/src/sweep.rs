//! The decision-maker quality sweep: how the final gain of one IBO condition over the EI
//! baseline depends on the simulated DM.
//!
//! A sweep file is an experiment config with one IBO condition (one mode, one metric) and the
//! EI baseline. Its `[decision_maker]` table is the base DM. A `[sweep]` table lists values of
//! the knobs to vary, one knob at a time, with the others at the base values:
//!
//! ```toml
//! [sweep]
//! step = [0.1, 0.25, 0.5, 1.0]
//! noise_sd = [0.0, 0.02, 0.05, 0.1]
//! error_rate = [0.0, 0.1, 0.25, 0.5]
//! dims = [1, 2, 5, 10]
//! ```
//!
//! Every DM setting is an experiment of its own, in `OUT/runs/SETTING`, that runs the IBO
//! condition alone. Settings that coincide (the base value in each knob's list) run once. EI
//! runs once, in `OUT/runs/ei`: it does not depend on the DM. Run r of every setting uses the
//! same seeds, and so does EI's run r. So the gain of run r is the paired difference of the
//! condition's final best return and EI's. The figure shows the mean paired gain with its 95 %
//! t-interval, per knob.

use crate::config::{DmKind, RawConfig};
use crate::error::{Error, Result};
use crate::plot::{self, SweepPanel};
use crate::report::Analysis;
use crate::runner::{run, RunOptions};
use crate::stats::{mean, t_quantile, variance};
use crate::{Baseline, Condition, Experiment};
use std::fmt::Write;
use std::path::{Path, PathBuf};

/// A DM knob of the sweep.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Knob {
    /// `decision_maker.step`.
    Step,
    /// `decision_maker.noise_sd`.
    NoiseSd,
    /// `decision_maker.error_rate` (rollout DM).
    ErrorRate,
    /// `decision_maker.dims`.
    Dims,
}

impl Knob {
    const ALL: [Knob; 4] = [Knob::Step, Knob::NoiseSd, Knob::ErrorRate, Knob::Dims];

    fn key(self) -> &'static str {
        match self {
            Self::Step => "step",
            Self::NoiseSd => "noise_sd",
            Self::ErrorRate => "error_rate",
            Self::Dims => "dims",
        }
    }

    fn label(self, kind: DmKind) -> &'static str {
        match (self, kind) {
            (Self::Step, DmKind::Oracle) => "step (fraction of the way to x_ref)",
            (Self::Step, DmKind::Rollout) => "step (fraction of the edit applied)",
            (Self::NoiseSd, _) => "hand noise sd (fraction of the range)",
            (Self::ErrorRate, _) => "error rate (share of wrong answers)",
            (Self::Dims, _) => "parameters moved and preferred per answer",
        }
    }

    fn better(self) -> &'static str {
        match self {
            Self::Step => "better DM: larger",
            Self::NoiseSd | Self::ErrorRate => "better DM: smaller",
            Self::Dims => "more of the DM's say per answer: larger",
        }
    }

    fn set(self, raw: &mut RawConfig, value: f64) {
        let dm = &mut raw.decision_maker;
        match self {
            Self::Step => dm.step = value,
            Self::NoiseSd => dm.noise_sd = value,
            Self::ErrorRate => dm.error_rate = value,
            Self::Dims => dm.dims = value as i64,
        }
    }
}

/// A parsed sweep file.
#[derive(Debug, Clone)]
pub struct Sweep {
    /// The base experiment.
    pub base: RawConfig,
    /// The knobs and their values, in the file's order of [`Knob::ALL`].
    pub knobs: Vec<(Knob, Vec<f64>)>,
    /// The IBO condition whose gain is measured.
    pub condition: Condition,
    file: String,
    /// The sweep file as written, shown in the report.
    text: String,
}

/// One DM setting's result.
#[derive(Debug, Clone, PartialEq)]
pub struct Point {
    /// The knob's value.
    pub value: f64,
    /// Mean paired gain over EI (final best return).
    pub gain: f64,
    /// Half-width of its 95 % t-interval.
    pub half_width: f64,
    /// The condition's mean final best return.
    pub condition_mean: f64,
    /// EI's mean final best return.
    pub ei_mean: f64,
    /// Mean DM episodes per run.
    pub interactions: f64,
    /// Runs.
    pub runs: usize,
}

impl Sweep {
    /// Reads a sweep file (see the module docs).
    pub fn from_file(path: &Path) -> Result<Self> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path)
            .map_err(|source| Error::ReadConfig { file: path.to_path_buf(), source })?;
        let syntax = |message: String| Error::ConfigSyntax { file: file.clone(), message };
        let mut table: toml::Table = toml::from_str(&text).map_err(|e| syntax(e.to_string()))?;
        let sweep = table
            .remove("sweep")
            .ok_or_else(|| syntax("a sweep file needs a [sweep] table of knob lists".into()))?;
        let sweep = sweep.as_table().ok_or_else(|| syntax("[sweep] must be a table".into()))?;
        let bad = |key: &str, value: String, allowed: &str| Error::ConfigValue {
            file: file.clone(),
            key: key.to_string(),
            value,
            allowed: allowed.to_string(),
        };
        for key in sweep.keys() {
            if !Knob::ALL.iter().any(|k| k.key() == key) {
                return Err(bad(
                    &format!("sweep.{key}"),
                    "(unknown)".into(),
                    "the knobs are step, noise_sd, error_rate and dims",
                ));
            }
        }
        let mut knobs = Vec::new();
        for knob in Knob::ALL {
            let Some(list) = sweep.get(knob.key()) else { continue };
            let key = format!("sweep.{}", knob.key());
            let values: Option<Vec<f64>> = list.as_array().map(|a| {
                a.iter().filter_map(|v| v.as_float().or(v.as_integer().map(|i| i as f64))).collect()
            });
            let values = match values {
                Some(v) if !v.is_empty() && v.len() == list.as_array().map_or(0, Vec::len) => v,
                _ => {
                    return Err(bad(&key, list.to_string(), "must be a non-empty list of numbers"))
                }
            };
            if knob == Knob::Dims && values.iter().any(|v| v.fract() != 0.0) {
                return Err(bad(&key, list.to_string(), "must list whole numbers of parameters"));
            }
            if let Some(twice) =
                values.iter().enumerate().find(|(i, v)| values[..*i].contains(v)).map(|(_, v)| v)
            {
                return Err(bad(&key, twice.to_string(), "is listed twice; list each value once"));
            }
            knobs.push((knob, values));
        }
        if knobs.is_empty() {
            return Err(bad("sweep", "{}".into(), "list at least one knob"));
        }
        let base: RawConfig =
            table.try_into().map_err(|e: toml::de::Error| syntax(e.to_string()))?;
        let experiment = Experiment::from_raw(base.clone(), &file)?;
        crate::config::check_new(&base, &file)?;
        let ibo: Vec<&Condition> =
            experiment.conditions.iter().filter(|c| c.mode().is_some()).collect();
        let [condition] = ibo.as_slice() else {
            return Err(bad(
                "interaction",
                format!("{} IBO conditions", ibo.len()),
                "a sweep measures one IBO condition: list one mode and one metric",
            ));
        };
        // EI is the only baseline a sweep runs (the gain is over EI): other baselines listed
        // would be dropped silently.
        let b = &base.baselines;
        if b.acquisitions.iter().any(|a| a != "ei") || b.strong {
            return Err(bad(
                "baselines",
                format!("acquisitions = {:?}, strong = {}", b.acquisitions, b.strong),
                "a sweep runs the EI baseline alone, which every gain is measured against: \
                 write acquisitions = [\"ei\"] and strong = false",
            ));
        }
        let sweep = Self { condition: (*condition).clone(), base, knobs, file, text };
        // Every setting must be a valid config.
        for (knob, values) in &sweep.knobs {
            for value in values {
                Experiment::from_raw(sweep.raw(*knob, *value), &sweep.file).map_err(
                    |e| match e {
                        // The value came from the [sweep] list: name it there.
                        Error::ConfigValue { file, key, value, allowed } => Error::ConfigValue {
                            file,
                            key: format!("sweep.{} (as {key})", knob.key()),
                            value,
                            allowed,
                        },
                        other => other,
                    },
                )?;
            }
        }
        Ok(sweep)
    }

    fn raw(&self, knob: Knob, value: f64) -> RawConfig {
        let mut raw = self.base.clone();
        knob.set(&mut raw, value);
        raw
    }

    /// The folder name of a DM setting: the same for coinciding settings.
    fn setting_name(raw: &RawConfig) -> String {
        let dm = &raw.decision_maker;
        format!(
            "{}-step{}-noise{}-error{}-dims{}",
            match dm.kind {
                DmKind::Oracle => "oracle",
                DmKind::Rollout => "rollout",
            },
            dm.step,
            dm.noise_sd,
            dm.error_rate,
            dm.dims
        )
    }

    /// Runs EI once into `out/runs/ei` and every setting's IBO condition into
    /// `out/runs/SETTING` (finished runs are kept, interrupted ones resumed), and returns the
    /// points per knob. EI does not depend on the DM and its run r has the seeds of every
    /// setting's run r, so one set of EI runs pairs with all settings.
    pub fn run(&self, out: &Path, jobs: usize, progress: bool) -> Result<Vec<(Knob, Vec<Point>)>> {
        let ei = Condition::Baseline(Baseline::Ei);
        let ei_dir = out.join("runs").join("ei");
        if progress {
            eprintln!("sweep: the EI baseline, once: {}", ei_dir.display());
        }
        // EI's store keeps the base config without the interaction: editing the metric settings
        // does not invalidate it. Editing anything EI shares with the settings, or the base DM,
        // does; the error then says to remove runs/ei.
        let mut ei_raw = self.base.clone();
        ei_raw.interaction.modes.clear();
        ei_raw.interaction.metrics.clear();
        ei_raw.interaction.random = None;
        ei_raw.interaction.regular = None;
        ei_raw.interaction.improvement = None;
        self.run_one(&ei_raw, &ei, &ei_dir, jobs, progress).map_err(|e| match e {
            Error::ConfigMismatch { dir, differences } => Error::ConfigMismatch {
                dir,
                differences: format!(
                    "{differences}; it holds the EI runs of an earlier base config, remove it \
                     to run EI again"
                ),
            },
            other => other,
        })?;
        let ei_finals = Analysis::load(&ei_dir)?.finals(&ei);
        let mut results = Vec::new();
        for (knob, values) in &self.knobs {
            let mut points = Vec::new();
            for &value in values {
                let raw = self.raw(*knob, value);
                let dir = out.join("runs").join(Self::setting_name(&raw));
                if progress {
                    eprintln!("sweep {} = {value}: {}", knob.key(), dir.display());
                }
                self.run_one(&raw, &self.condition, &dir, jobs, progress)?;
                points.push(self.point(&dir, value, &ei_finals)?);
            }
            results.push((*knob, points));
        }
        Ok(results)
    }

    /// Runs `condition` alone of the experiment `raw` into `dir`. The store keeps the whole
    /// config, so `ibo experiment --resume` on `dir` would add the other condition.
    fn run_one(
        &self,
        raw: &RawConfig,
        condition: &Condition,
        dir: &Path,
        jobs: usize,
        progress: bool,
    ) -> Result<()> {
        let mut experiment = Experiment::from_raw(raw.clone(), &self.file)?;
        experiment.conditions.retain(|c| c == condition);
        let mut options = RunOptions::new(jobs);
        options.resume = true;
        options.progress = progress;
        options.config_file = self.file.clone();
        options.config_text = toml::to_string(raw).unwrap_or_default();
        run(&experiment, dir, &options)?;
        Ok(())
    }

    fn point(&self, dir: &Path, value: f64, ei: &[f64]) -> Result<Point> {
        let analysis = Analysis::load(dir)?;
        let ibo = analysis.finals(&self.condition);
        let gains: Vec<f64> = ibo.iter().zip(ei).map(|(a, b)| a - b).collect();
        let n = gains.len();
        let half_width = if n >= 2 {
            t_quantile(0.975, (n - 1) as f64) * (variance(&gains) / n as f64).sqrt()
        } else {
            f64::NAN
        };
        let interactions = crate::report::table(&analysis)
            .into_iter()
            .find(|row| row.condition == self.condition)
            .map_or(f64::NAN, |row| row.interactions);
        Ok(Point {
            value,
            gain: mean(&gains),
            half_width,
            condition_mean: mean(&ibo),
            ei_mean: mean(ei),
            interactions,
            runs: n,
        })
    }

    /// Writes `out/dm-quality.svg`, `.png` and `out/report.md`; returns the report's path.
    pub fn write(&self, out: &Path, results: &[(Knob, Vec<Point>)]) -> Result<PathBuf> {
        let experiment = Experiment::from_raw(self.base.clone(), &self.file)?;
        let kind = self.base.decision_maker.kind;
        let io = |path: &Path| {
            let path = path.to_path_buf();
            move |source| Error::Io { path: path.clone(), source }
        };
        std::fs::create_dir_all(out).map_err(io(out))?;
        let panels: Vec<SweepPanel> = results
            .iter()
            .map(|(knob, points)| SweepPanel {
                knob: knob.label(kind).to_string(),
                better: knob.better().to_string(),
                settings: points.iter().map(|p| format!("{}", p.value)).collect(),
                mean: points.iter().map(|p| p.gain).collect(),
                low: points.iter().map(|p| p.gain - p.half_width).collect(),
                high: points.iter().map(|p| p.gain + p.half_width).collect(),
            })
            .collect();
        let dm = &self.base.decision_maker;
        let title = format!(
            "Gain of {} over EI against the DM - {}",
            self.condition.label(),
            experiment.environment()
        );
        let subtitle = format!(
            "{} DM, base: step {}, noise sd {}, error rate {}, dims {}; {} runs, {} episodes; \
             mean paired gain in final best return, 95 % CI",
            match kind {
                DmKind::Oracle => "oracle",
                DmKind::Rollout => "rollout",
            },
            dm.step,
            dm.noise_sd,
            dm.error_rate,
            dm.dims,
            experiment.runs,
            experiment.episodes
        );
        let svg = plot::sweep_figure(&title, &subtitle, &panels, "gain over EI");
        let svg_path = out.join("dm-quality.svg");
        std::fs::write(&svg_path, &svg).map_err(io(&svg_path))?;
        let png_path = out.join("dm-quality.png");
        let png = plot::render_png(&svg, crate::report::PNG_SCALE, "dm-quality.png")?;
        std::fs::write(&png_path, png).map_err(io(&png_path))?;

        let mut md = String::new();
        let _ = writeln!(md, "# {title}\n\n{subtitle}.\n\n![DM-quality sweep](dm-quality.png)\n");
        let _ = writeln!(
            md,
            "{} Each knob varies alone; the others stay at the base values. The gain of run r \
             is the final best return of {} minus EI's in run r (they share seeds), and the \
             interval is the 95 % t-interval of the mean gain. An interval that excludes 0 is \
             a gain (or loss) at p < 0.05, uncorrected for the number of settings.\n",
            crate::report::claims::dm_description(&experiment),
            self.condition.label()
        );
        for (knob, points) in results {
            let _ = writeln!(
                md,
                "## {}\n\n| {} | gain over EI | 95 % CI | {} mean | EI mean | DM/run | runs |\n|---:|---:|---|---:|---:|---:|---:|",
                knob.label(kind),
                knob.key(),
                self.condition.label()
            );
            for p in points {
                let _ = writeln!(
                    md,
                    "| {} | {:.2} | [{:.2}, {:.2}] | {:.2} | {:.2} | {:.1} | {} |",
                    p.value,
                    p.gain,
                    p.gain - p.half_width,
                    p.gain + p.half_width,
                    p.condition_mean,
                    p.ei_mean,
                    p.interactions,
                    p.runs
                );
            }
            md.push('\n');
        }
        let _ = writeln!(
            md,
            "## Sweep file\n\n```toml\n{}\n```\n\nRun: `ibo sweep {} --out DIR --jobs 2`.",
            self.text.trim_end(),
            self.file
        );
        let path = out.join("report.md");
        std::fs::write(&path, md).map_err(io(&path))?;
        Ok(path)
    }
}
