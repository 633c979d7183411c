//! `ibo compare`: baseline EI against every interactive mode x metric of the paper, with the
//! simulated decision maker at its defaults, over several runs of a benchmark function,
//! printed as one table. A thin front end of `ibo-experiments`: the conditions, their
//! optimizer settings, the seeds, the thread pool and the statistics are the experiment
//! runner's ([`Experiment::benchmark`], [`execute`]); nothing is stored.
//!
//! All conditions but the last use the paper's sampling scheme, so that only the interaction
//! differs: EI (`kappa = 0`) maximized over candidates drawn from the PEI proposal (the prior
//! proposal, near-uniform, for the baseline), no gradient polishing. The last row is the
//! library's default optimizer (log-EI, UCB at the asks whose fit reads the values as noisy,
//! over Kronecker candidates, polished by L-BFGS), for
//! reference. Run `r` uses the runner's seeds for `(--seed, r)`.

use crate::progress::Progress;
use anyhow::{bail, Result};
use clap::Args;
use ibo_core::Space;
use ibo_experiments::problem::Problem;
use ibo_experiments::runner::{execute, Event};
use ibo_experiments::stats::{summarize, t_quantile, Summary};
use ibo_experiments::{Condition, Experiment};
use ibo_interactive::decision_maker::{DEFAULT_DIMS, DEFAULT_NOISE_SD, DEFAULT_STEP};
use ibo_interactive::run::Flow;
use ibo_interactive::Source;
use std::collections::HashMap;
use std::time::Instant;

/// `--dim` of a function defined in any dimension, unless given.
const DEFAULT_DIM: usize = 15;

#[derive(Args, Debug)]
pub struct CompareArgs {
    /// Benchmark function (minimized).
    #[arg(long, default_value = "rosenbrock")]
    pub function: String,
    /// Dimension for functions defined in any dimension (default 15); a function of one
    /// dimension (branin, hartmann3, hartmann6) has its own.
    #[arg(long)]
    pub dim: Option<usize>,
    /// Box bounds "lo:hi,lo:hi,..." (default: the function's published box).
    #[arg(long, allow_hyphen_values = true)]
    pub bounds: Option<String>,
    /// Evaluations per run.
    #[arg(long, default_value_t = 150)]
    pub budget: usize,
    /// Runs per condition.
    #[arg(long, default_value_t = 10)]
    pub seeds: usize,
    /// Master seed: run r of every condition derives its seeds from (seed, r).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Quasi-random initial points per run.
    #[arg(long, default_value_t = 10)]
    pub init: usize,
    /// Acquisition candidates per ask.
    #[arg(long, default_value_t = 1024)]
    pub candidates: usize,
    /// Worker threads (runs are independent; each is single-threaded).
    #[arg(long, default_value_t = 2)]
    pub threads: usize,
}

/// The table's label of a condition (the paper's rows, then the library default).
fn label(condition: &Condition) -> String {
    match condition {
        Condition::Baseline(b) => format!("baseline {}", b.name().to_uppercase()),
        Condition::Interactive { mode, metric, .. } => format!("{mode} / {}", metric.name()),
        Condition::Strong => "log-EI/UCB+polish (default)".into(),
        Condition::InFlight { q, of } => format!("{}, {q} in flight", label(of)),
    }
}

/// One row of the table: label, mean interactions per run, summary of the final values.
pub struct Row {
    label: String,
    asks: f64,
    summary: Summary,
}

pub fn run(args: CompareArgs) -> Result<()> {
    if args.seeds == 0 || args.budget == 0 || args.threads == 0 {
        bail!("--seeds, --budget and --threads must each be at least 1");
    }
    if args.budget <= args.init {
        bail!(
            "--budget {} must exceed --init {}: the first {} evaluations of every run are the \
             quasi-random design, the same in every condition, so no row could differ",
            args.budget,
            args.init,
            args.init
        );
    }
    let space = args.bounds.as_deref().map(Space::parse_bounds).transpose()?;
    let dim = args.dim.unwrap_or_else(|| {
        match ibo_core::functions::by_name(&args.function, Some(DEFAULT_DIM)) {
            Ok(_) => DEFAULT_DIM,
            // A function of fixed dimension (or an unknown name, reported below).
            Err(_) => {
                ibo_core::functions::by_name(&args.function, None).map_or(DEFAULT_DIM, |f| f.dim())
            }
        }
    });
    let problem = match Problem::function(&args.function, dim, space) {
        Err(ibo_core::Error::DimensionMismatch { expected, got }) => {
            bail!("--bounds gives {got} ranges but the function has {expected}")
        }
        other => other?,
    };
    let experiment = Experiment::benchmark(
        problem.clone(),
        args.seed,
        args.budget,
        args.seeds,
        args.init,
        args.candidates,
    );
    let jobs: Vec<(Condition, usize)> = experiment
        .conditions
        .iter()
        .flat_map(|c| (0..args.seeds).map(move |r| (c.clone(), r)))
        .collect();
    // Final best value and DM episodes per (condition, run).
    let mut finals: HashMap<(String, usize), f64> = HashMap::new();
    let mut asks: HashMap<(String, usize), usize> = HashMap::new();
    let progress = Progress::new(jobs.len() as u64, "runs");
    let start = Instant::now();
    execute(&experiment, &jobs, args.threads, &mut |event| {
        match event {
            Event::Episode(record) => {
                let key = (record.condition.name(), record.run);
                finals.insert(key.clone(), record.best_so_far);
                if record.source == Source::Dm {
                    *asks.entry(key).or_default() += 1;
                }
            }
            Event::Finished { condition, .. } => {
                progress.step(|| label(&condition));
            }
            Event::Tick => {}
        }
        Ok(Flow::Continue(()))
    })?;
    progress.finish();
    let wall = start.elapsed().as_secs_f64();
    let mut order: Vec<&Condition> =
        experiment.conditions.iter().filter(|c| **c != Condition::Strong).collect();
    order.extend(experiment.conditions.iter().filter(|c| **c == Condition::Strong));
    let mut rows = Vec::new();
    for condition in order {
        let name = condition.name();
        let values: Vec<f64> =
            (0..args.seeds).filter_map(|r| finals.get(&(name.clone(), r)).copied()).collect();
        let asked: usize = (0..args.seeds).filter_map(|r| asks.get(&(name.clone(), r))).sum();
        rows.push(Row {
            label: label(condition),
            asks: asked as f64 / args.seeds as f64,
            summary: summarize(&values)?,
        });
    }
    let Problem::Function { space, .. } = &problem else { unreachable!("a function") };
    println!(
        "ibo compare: {} on {}, {} evaluations ({} initial), {} (seed {}), simulated DM \
         defaults (dims {DEFAULT_DIMS}, step {DEFAULT_STEP}, noise {DEFAULT_NOISE_SD})",
        problem.label(),
        describe_space(space),
        args.budget,
        args.init,
        crate::count(args.seeds, "run", "runs"),
        args.seed
    );
    let df = args.seeds.saturating_sub(1);
    println!(
        "final best value f(x_best), lower is better (minimum {}); sd across runs; 95% CI of \
         the mean = mean +- t(0.975, {df}) sd / sqrt({}){}",
        problem.minimum().unwrap_or(f64::NAN),
        args.seeds,
        if df > 0 {
            format!(", t = {:.3}", t_quantile(0.975, df as f64))
        } else {
            " (one run: no interval)".to_string()
        }
    );
    println!(
        "all rows but the last: EI (kappa 0) on {} candidates from the PEI proposal, no \
         polishing; metrics at defaults (random eps 0.9, regular every 25, improvement window \
         25 threshold 0.1 of the run's mean rate)",
        args.candidates
    );
    print!("{}", format_table(&rows));
    println!("wall time {wall:.1} s on {} threads", args.threads.min(jobs.len()));
    Ok(())
}

/// "[lo, hi]^d" when all ranges agree, else the ranges listed.
fn describe_space(space: &Space) -> String {
    let p = space.parameters();
    let same = p.iter().all(|q| {
        (q.lower - p[0].lower).abs() <= f64::EPSILON * p[0].lower.abs().max(1.0)
            && (q.upper - p[0].upper).abs() <= f64::EPSILON * p[0].upper.abs().max(1.0)
    });
    if same {
        format!("[{}, {}]^{}", p[0].lower, p[0].upper, p.len())
    } else {
        let ranges: Vec<String> = p.iter().map(|q| format!("[{}, {}]", q.lower, q.upper)).collect();
        ranges.join(" x ")
    }
}

/// The table: one row per condition.
pub fn format_table(rows: &[Row]) -> String {
    let mut out = format!(
        "{:<34} {:>6} {:>11} {:>11} {:>25} {:>11}\n",
        "condition", "asks", "mean", "median", "95% CI of mean", "sd"
    );
    for Row { label, asks, summary: s } in rows {
        let ci = format!("[{:.4e}, {:.4e}]", s.mean - s.ci_half_width, s.mean + s.ci_half_width);
        out.push_str(&format!(
            "{label:<34} {asks:>6.1} {:>11.4e} {:>11.4e} {ci:>25} {:>11.4e}\n",
            s.mean, s.median, s.sd
        ));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The table of two rows, as a person reads it (insta snapshot). Values 1..=4: mean 2.5,
    /// median 2.5, sd sqrt(5/3) = 1.290994, CI half-width t(0.975, 3) sd / 2 = 2.0542 (t =
    /// 3.182446 from scipy.stats.t.ppf(0.975, 3)).
    #[test]
    fn table_snapshot() {
        let rows = vec![
            Row {
                label: "baseline EI".into(),
                asks: 0.0,
                summary: summarize(&[4.0, 1.0, 3.0, 2.0]).unwrap(),
            },
            Row {
                label: "mixture / regular".into(),
                asks: 5.0,
                summary: summarize(&[0.5, 0.25]).unwrap(),
            },
        ];
        insta::assert_snapshot!(format_table(&rows));
    }
}
