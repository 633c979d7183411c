//! `ibo experiment` and `ibo report`: thin front ends of `ibo-experiments`.

use anyhow::{bail, Result};
use clap::Args;
use ibo_experiments::{run as run_experiment, write_report, Experiment, RunOptions};
use std::path::PathBuf;

#[derive(Args, Debug)]
pub struct ExperimentArgs {
    /// The experiment config (TOML), e.g. configs/cartpole.toml.
    pub config: PathBuf,
    /// Results folder (default: results/NAME with NAME the config's `name`).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Worker threads; runs are independent and the numbers do not depend on this.
    #[arg(long, default_value_t = 2)]
    pub jobs: usize,
    /// Continue an interrupted experiment in --out (finished runs are kept, unfinished ones
    /// rerun from their start).
    #[arg(long)]
    pub resume: bool,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

#[derive(Args, Debug)]
pub struct ReportArgs {
    /// A results folder written by `ibo experiment`.
    pub dir: PathBuf,
    /// Where to write the report and figures (default: DIR).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Also export every episode as DIR/episodes.csv.
    #[arg(long)]
    pub csv: bool,
}

#[derive(Args, Debug)]
pub struct SweepArgs {
    /// The sweep file: an experiment config with one IBO condition and a [sweep] table, e.g.
    /// configs/sweep/reacher-near.toml.
    pub config: PathBuf,
    /// Output folder: the figure, the report, and the results under runs/ (EI's in runs/ei).
    #[arg(long)]
    pub out: PathBuf,
    /// Worker threads.
    #[arg(long, default_value_t = 2)]
    pub jobs: usize,
    /// No progress bars.
    #[arg(long)]
    pub quiet: bool,
}

/// The runner's error in the CLI's words: the options it names get their flags.
fn with_flags(error: ibo_experiments::Error) -> anyhow::Error {
    use ibo_experiments::Error;
    match &error {
        Error::AlreadyExists { dir } => anyhow::anyhow!(
            "{} already holds results: pass --resume to continue them, or another --out to \
             start afresh",
            dir.display()
        ),
        Error::ConfigMismatch { dir, differences } => anyhow::anyhow!(
            "{} holds results of a different config (differences: {differences}); resuming \
             never mixes configs: pass --resume with the config that made them, or another \
             --out",
            dir.display()
        ),
        _ => error.into(),
    }
}

pub fn run(args: ExperimentArgs) -> Result<()> {
    if args.jobs == 0 {
        bail!("--jobs must be at least 1");
    }
    let experiment = Experiment::from_file(&args.config)?;
    let text = std::fs::read_to_string(&args.config)?;
    let out = args.out.unwrap_or_else(|| PathBuf::from("results").join(experiment.name()));
    let mut options = RunOptions::new(args.jobs);
    options.resume = args.resume;
    options.progress = !args.quiet;
    options.config_file = args.config.display().to_string();
    options.config_text = text;
    let stored = || -> ibo_experiments::Result<bool> {
        ibo_experiments::Store::open_existing(&out)?.has_results()
    };
    if !args.resume && out.join(ibo_experiments::store::DATABASE).exists() && stored()? {
        // Refused before the start line, which would say it runs.
        return Err(with_flags(ibo_experiments::Error::AlreadyExists { dir: out }));
    }
    crate::signals::hint_on_signals(format!(
        "\nibo experiment stopped: every finished run is stored in {}; rerun the same command \
         with --resume to go on\n",
        out.display()
    ));
    if out.join(ibo_experiments::store::DATABASE).exists() {
        // Refused before the start line too: another invocation writes this folder (the run
        // takes the lock again for itself).
        drop(ibo_experiments::Store::open(&out)?.lock().map_err(with_flags)?);
    }
    eprintln!(
        "ibo experiment {}: {} x {} x {} into {}",
        experiment.name(),
        crate::count(experiment.conditions.len(), "condition", "conditions"),
        crate::count(experiment.runs, "run", "runs"),
        crate::count(experiment.episodes, "episode", "episodes"),
        out.display()
    );
    let outcome = run_experiment(&experiment, &out, &options).map_err(with_flags)?;
    if outcome.runs_skipped > 0 || outcome.rows_discarded > 0 {
        let discarded = if outcome.rows_discarded > 0 {
            format!(
                "; {} of unfinished runs discarded, and those runs ran again",
                crate::count(outcome.rows_discarded, "episode row", "episode rows")
            )
        } else {
            String::new()
        };
        eprintln!(
            "resumed: {} already finished{discarded}",
            crate::count(outcome.runs_skipped, "run was", "runs were")
        );
    }
    eprintln!(
        "{} finished in {:.1} s",
        crate::count(outcome.runs_finished, "run", "runs"),
        outcome.wall_seconds
    );
    if !outcome.complete {
        bail!("the experiment stopped before every run finished; rerun with --resume");
    }
    let store = ibo_experiments::Store::open(&out)?;
    let names: Vec<String> = store
        .meta("parameter_names")?
        .and_then(|s| serde_json::from_str(&s).ok())
        .unwrap_or_default();
    store.export_csv(&out.join("episodes.csv"), &names)?;
    let files = write_report(&out, &out)?;
    println!("{}", files.markdown.display());
    Ok(())
}

pub fn report(args: ReportArgs) -> Result<()> {
    let out = args.out.clone().unwrap_or_else(|| args.dir.clone());
    let dir = &args.dir;
    if !dir.join(ibo_experiments::store::DATABASE).exists() && dir.join("runs").is_dir() {
        bail!(
            "{} is the folder of an `ibo sweep`: its report is {}/report.md, which the sweep \
             writes (rerun the sweep to remake it); `ibo report {}/runs/NAME` reports one of its \
             runs",
            dir.display(),
            dir.display(),
            dir.display()
        );
    }
    if args.csv {
        let store = ibo_experiments::Store::open_existing(&args.dir)?;
        let names: Vec<String> = store
            .meta("parameter_names")?
            .and_then(|s| serde_json::from_str(&s).ok())
            .unwrap_or_default();
        store.export_csv(&args.dir.join("episodes.csv"), &names)?;
    }
    let files = write_report(&args.dir, &out)?;
    println!("{}", files.markdown.display());
    Ok(())
}

pub fn sweep(args: SweepArgs) -> Result<()> {
    if args.jobs == 0 {
        bail!("--jobs must be at least 1");
    }
    let sweep = ibo_experiments::sweep::Sweep::from_file(&args.config)?;
    // The whole sweep, its report included, is one writer of OUT (each setting's run also
    // locks its own folder).
    let lock = ibo_experiments::store::lock_folder(&args.out)?;
    if let Some(warning) = lock.warning() {
        eprintln!("warning: {warning}");
    }
    crate::signals::hint_on_signals(format!(
        "\nibo sweep stopped: every finished run is stored in {}; rerun the same command to go \
         on (finished settings and runs are kept)\n",
        args.out.display()
    ));
    let results = sweep.run(&args.out, args.jobs, !args.quiet)?;
    let report = sweep.write(&args.out, &results)?;
    println!("{}", report.display());
    Ok(())
}
