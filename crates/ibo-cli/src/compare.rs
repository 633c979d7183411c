//! `ibo compare`: baseline EI against every interactive mode x metric of the paper, with the
//! simulated decision maker at its defaults, over several seeds, printed as one table.
//!
//! All conditions but the last use the paper's sampling scheme, so that only the interaction
//! differs: EI (`kappa = 0`) maximized over candidates drawn from the PEI proposal (the prior
//! proposal, near-uniform, for the baseline), no gradient polishing. The last row is the
//! library's default optimizer (log-EI over Kronecker candidates, polished by L-BFGS), for
//! reference. Seed `s` seeds the optimizer, the metric's stream and the DM's hand noise.

use anyhow::{bail, Context, Result};
use clap::Args;
use ibo_core::functions::{by_name, TestFunction};
use ibo_core::{Acquisition, Direction, Optimizer, OptimizerConfig, Space};
use ibo_interactive::decision_maker::{DEFAULT_DIMS, DEFAULT_NOISE_SD, DEFAULT_STEP};
use ibo_interactive::{
    InteractiveOptimizer, MetricConfig, Mode, SessionConfig, SimulatedDecisionMaker,
};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::Instant;

#[derive(Args, Debug)]
pub struct CompareArgs {
    /// Benchmark function (minimized).
    #[arg(long, default_value = "rosenbrock")]
    pub function: String,
    /// Dimension for functions defined in any dimension.
    #[arg(long, default_value_t = 15)]
    pub dim: usize,
    /// Box bounds "lo:hi,lo:hi,..." (default: the function's published box).
    #[arg(long, allow_hyphen_values = true)]
    pub bounds: Option<String>,
    /// Evaluations per run.
    #[arg(long, default_value_t = 150)]
    pub budget: usize,
    /// Runs per condition, seeds 0..N.
    #[arg(long, default_value_t = 10)]
    pub seeds: u64,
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

/// One row of the table.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Condition {
    /// The session in baseline mode: EI on proposal candidates, never asks.
    BaselineEi,
    Interactive(Mode, Metric),
    /// `Optimizer::ask` with the library defaults.
    LibraryDefault,
}

/// The three metrics at their defaults.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Metric {
    Random,
    Regular,
    Improvement,
}

impl Metric {
    fn config(self) -> MetricConfig {
        match self {
            Metric::Random => MetricConfig::random(),
            Metric::Regular => MetricConfig::regular(),
            Metric::Improvement => MetricConfig::improvement(),
        }
    }

    fn name(self) -> &'static str {
        match self {
            Metric::Random => "random",
            Metric::Regular => "regular",
            Metric::Improvement => "improvement",
        }
    }
}

impl Condition {
    fn all() -> Vec<Condition> {
        let mut all = vec![Condition::BaselineEi];
        for mode in [Mode::Preference, Mode::Shaping, Mode::Mixture] {
            for metric in [Metric::Random, Metric::Regular, Metric::Improvement] {
                all.push(Condition::Interactive(mode, metric));
            }
        }
        all.push(Condition::LibraryDefault);
        all
    }

    fn label(self) -> String {
        match self {
            Condition::BaselineEi => "baseline EI".into(),
            Condition::Interactive(mode, metric) => format!("{mode} / {}", metric.name()),
            Condition::LibraryDefault => "baseline log-EI+polish (default)".into(),
        }
    }
}

/// Summary statistics of one condition's final best values.
#[derive(Debug, Clone, PartialEq)]
pub struct Summary {
    pub mean: f64,
    pub median: f64,
    /// Sample standard deviation (divisor `n - 1`; 0 for one run).
    pub sd: f64,
    /// Half-width of the 95 % confidence interval of the mean, `t(0.975, n-1) sd / sqrt(n)`
    /// (infinite for one run).
    pub ci_half_width: f64,
}

/// Two-sided 95 % Student-t quantiles `t(0.975, df)` for `df = 1..=30` (standard tables,
/// e.g. NIST/SEMATECH e-Handbook of Statistical Methods, section 1.3.6.7.2, 3 decimals).
const T_975: [f64; 30] = [
    12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160,
    2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056,
    2.052, 2.048, 2.045, 2.042,
];

/// `t(0.975, df)`: the table for `df <= 30`, beyond it the Cornish-Fisher expansion of
/// Abramowitz and Stegun 26.7.5 (four terms; error below 1e-4 for `df > 30`).
pub fn t_quantile_975(df: usize) -> f64 {
    assert!(df >= 1, "the t distribution needs at least one degree of freedom");
    if df <= T_975.len() {
        T_975[df - 1]
    } else {
        cornish_fisher_975(df)
    }
}

/// Abramowitz and Stegun 26.7.5 for `t(0.975, df)`, four correction terms.
fn cornish_fisher_975(df: usize) -> f64 {
    let x = ibo_core::normal::quantile(0.975);
    let n = df as f64;
    let g1 = (x.powi(3) + x) / 4.0;
    let g2 = (5.0 * x.powi(5) + 16.0 * x.powi(3) + 3.0 * x) / 96.0;
    let g3 = (3.0 * x.powi(7) + 19.0 * x.powi(5) + 17.0 * x.powi(3) - 15.0 * x) / 384.0;
    let g4 = (79.0 * x.powi(9) + 776.0 * x.powi(7) + 1482.0 * x.powi(5)
        - 1920.0 * x.powi(3)
        - 945.0 * x)
        / 92160.0;
    x + g1 / n + g2 / n.powi(2) + g3 / n.powi(3) + g4 / n.powi(4)
}

/// Mean, median, sample sd and t-based 95 % CI half-width of `values` (non-empty).
pub fn summarize(values: &[f64]) -> Summary {
    assert!(!values.is_empty(), "summarize needs at least one value");
    let n = values.len();
    let mean = values.iter().sum::<f64>() / n as f64;
    let mut sorted = values.to_vec();
    sorted.sort_by(f64::total_cmp);
    let median = if n % 2 == 1 { sorted[n / 2] } else { 0.5 * (sorted[n / 2 - 1] + sorted[n / 2]) };
    if n == 1 {
        return Summary { mean, median, sd: 0.0, ci_half_width: f64::INFINITY };
    }
    let sd = (values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt();
    let ci_half_width = t_quantile_975(n - 1) * sd / (n as f64).sqrt();
    Summary { mean, median, sd, ci_half_width }
}

/// The optimizer settings of every condition but the library default: EI, candidates only
/// from the (PEI) proposal, no polishing: the paper's sampling scheme.
fn paper_config(space: &Space, args: &CompareArgs, seed: u64) -> OptimizerConfig {
    let mut config = OptimizerConfig::new(space.clone());
    config.direction = Direction::Minimize;
    config.acquisition = Acquisition::Ei { kappa: 0.0 };
    config.polish_starts = 0;
    config.local_candidates = 0;
    config.initial_points = args.init;
    config.candidates = args.candidates;
    config.seed = seed;
    config
}

/// One run's final best value and number of interactions.
type RunResult = Result<(f64, usize)>;

/// One run: the final best value and the number of interactions.
fn run_one(
    condition: Condition,
    function: &dyn TestFunction,
    space: &Space,
    args: &CompareArgs,
    seed: u64,
) -> RunResult {
    let evaluate = |x: &[f64]| function.value(x);
    let (mode, metric) = match condition {
        Condition::LibraryDefault => {
            let mut config = OptimizerConfig::new(space.clone());
            config.direction = Direction::Minimize;
            config.initial_points = args.init;
            config.candidates = args.candidates;
            config.seed = seed;
            let mut optimizer = Optimizer::new(config)?;
            for _ in 0..args.budget {
                let x = optimizer.ask()?;
                optimizer.tell(&x, evaluate(&x))?;
            }
            let best = optimizer.best().context("no evaluations")?.y;
            return Ok((best, 0));
        }
        Condition::BaselineEi => (Mode::Baseline, MetricConfig::regular()),
        Condition::Interactive(mode, metric) => (mode, metric.config()),
    };
    let config = SessionConfig::new(paper_config(space, args, seed), mode, metric);
    let mut session = InteractiveOptimizer::new(config)?;
    let mut dm = SimulatedDecisionMaker::builder(function.minimizers()[0].clone())
        .seed(seed)
        .build(space)
        .context("the simulated DM's reference (the function's minimizer) must lie in --bounds")?;
    for _ in 0..args.budget {
        session.run_episode(evaluate, &mut dm)?;
    }
    let best = session.optimizer().best().context("no evaluations")?.y;
    Ok((best, session.proposal().interactions()))
}

pub fn run(args: CompareArgs) -> Result<()> {
    if args.seeds == 0 || args.budget == 0 || args.threads == 0 {
        bail!("--seeds, --budget and --threads must each be at least 1");
    }
    let function = by_name(&args.function, Some(args.dim))?;
    let space = match &args.bounds {
        Some(b) => Space::parse_bounds(b)?,
        None => Space::from_bounds(&function.bounds())?,
    };
    if space.dim() != function.dim() {
        bail!("--bounds gives {} ranges but the function has {}", space.dim(), function.dim());
    }
    let conditions = Condition::all();
    let seeds = args.seeds as usize;
    let jobs = conditions.len() * seeds;
    let results: Mutex<Vec<Option<RunResult>>> = Mutex::new((0..jobs).map(|_| None).collect());
    let next_job = AtomicUsize::new(0);
    let start = Instant::now();
    std::thread::scope(|scope| {
        for _ in 0..args.threads.min(jobs) {
            scope.spawn(|| loop {
                let job = next_job.fetch_add(1, Ordering::Relaxed);
                if job >= jobs {
                    break;
                }
                let (condition, seed) = (conditions[job / seeds], (job % seeds) as u64);
                let result = run_one(condition, function.as_ref(), &space, &args, seed);
                results.lock().expect("no worker panics while holding the lock")[job] =
                    Some(result);
            });
        }
    });
    let wall = start.elapsed().as_secs_f64();
    let results = results.into_inner().expect("the workers are done");
    let mut rows = Vec::new();
    for (c, condition) in conditions.iter().enumerate() {
        let mut values = Vec::with_capacity(seeds);
        let mut interactions = 0;
        for (seed, result) in results[c * seeds..(c + 1) * seeds].iter().enumerate() {
            let (value, asked) = result
                .as_ref()
                .expect("every job ran")
                .as_ref()
                .map_err(|e| anyhow::anyhow!("{}, seed {seed}: {e:#}", condition.label()))?;
            values.push(*value);
            interactions += asked;
        }
        rows.push((condition.label(), interactions as f64 / seeds as f64, summarize(&values)));
    }
    let range = describe_space(&space);
    println!(
        "ibo compare: {}-{} on {range}, {} evaluations ({} initial), seeds 0..{}, simulated DM \
         defaults (dims {DEFAULT_DIMS}, step {DEFAULT_STEP}, noise {DEFAULT_NOISE_SD})",
        function.name(),
        function.dim(),
        args.budget,
        args.init,
        args.seeds
    );
    println!(
        "final best value f(x_best), lower is better (minimum {}); sd across seeds; 95% CI of \
         the mean = mean +- t(0.975, {}) sd / sqrt({seeds}){}",
        function.minimum(),
        seeds.saturating_sub(1),
        if seeds > 1 {
            format!(", t = {:.3}", t_quantile_975(seeds - 1))
        } else {
            " (one seed: no interval)".to_string()
        }
    );
    println!(
        "all rows but the last: EI (kappa 0) on {} candidates from the PEI proposal, no \
         polishing; metrics at defaults (random eps 0.9, regular every 25, improvement window \
         10 threshold 1e-3)",
        args.candidates
    );
    print!("{}", format_table(&rows));
    println!("wall time {wall:.1} s on {} threads", args.threads.min(jobs));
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

/// The table: one row per condition (label, mean interactions per run, summary).
fn format_table(rows: &[(String, f64, Summary)]) -> String {
    let mut out = format!(
        "{:<34} {:>6} {:>11} {:>11} {:>25} {:>11}\n",
        "condition", "asks", "mean", "median", "95% CI of mean", "sd"
    );
    for (label, asks, s) in rows {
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

    /// Values 1..=4: mean 2.5, median 2.5, sd = sqrt(5/3) = 1.290994, and the CI half-width
    /// t(0.975, 3) sd / 2 = 3.182 * 1.290994 / 2 = 2.054 (t from the table).
    #[test]
    fn summary_matches_closed_form() {
        let s = summarize(&[4.0, 1.0, 3.0, 2.0]);
        assert!((s.mean - 2.5).abs() < 1e-15 && (s.median - 2.5).abs() < 1e-15);
        assert!((s.sd - (5.0f64 / 3.0).sqrt()).abs() < 1e-15);
        assert!((s.ci_half_width - 3.182 * (5.0f64 / 3.0).sqrt() / 2.0).abs() < 1e-12);
        let odd = summarize(&[5.0, 1.0, 3.0]);
        assert!((odd.median - 3.0).abs() < 1e-15);
        assert!(summarize(&[1.0]).ci_half_width.is_infinite());
    }

    /// The expansion agrees with the table where they meet (t(0.975, 30) = 2.042 in the
    /// table, 2.04227 by the expansion), gives the table's t(0.975, 31) = 2.040 within 5e-4,
    /// and tends to the normal quantile 1.959964; t(0.975, 9) = 2.262 (the 10-seed CI).
    #[test]
    fn t_quantiles() {
        assert!((t_quantile_975(9) - 2.262).abs() < 1e-12);
        assert!((cornish_fisher_975(30) - 2.042).abs() < 5e-4, "{}", cornish_fisher_975(30));
        assert!((t_quantile_975(31) - 2.040).abs() < 5e-4, "{}", t_quantile_975(31));
        assert!(t_quantile_975(31) < 2.042 && t_quantile_975(31) > t_quantile_975(1000));
        assert!((t_quantile_975(100_000) - 1.959964).abs() < 1e-4);
    }

    #[test]
    fn every_mode_and_metric_is_compared() {
        let all = Condition::all();
        assert_eq!(all.len(), 11);
        assert_eq!(all[0], Condition::BaselineEi);
        assert_eq!(all[10], Condition::LibraryDefault);
        assert_eq!(all[9].label(), "mixture / improvement");
    }
}
