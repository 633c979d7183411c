//! # ibo-experiments: the paper's experiments, reproducibly
//!
//! Feith and Rueckert compare interaction strategies over many independent runs (their
//! Figs. 2-4): the current best return per episode with a 95 % confidence band, and the final
//! returns. This crate does the same from a TOML config:
//!
//! - [`config`]: the config file, validated once into an [`Experiment`].
//! - [`runner`]: every condition x run in parallel, with seeds that depend only on the config
//!   (the same numbers for any number of worker threads), each episode recorded as it finishes.
//! - [`store`]: the SQLite results database; `--resume` continues an interrupted experiment.
//! - [`stats`]: summaries, Welch's t-test, the Mann-Whitney U test.
//! - [`plot`]: SVG figures rasterized to PNG.
//! - [`report`]: figures, table and a markdown report that checks the paper's claims.
//!
//! ```no_run
//! use ibo_experiments::{run, write_report, Experiment, RunOptions};
//! # fn main() -> ibo_experiments::Result<()> {
//! let experiment = Experiment::from_file("configs/quick.toml".as_ref())?;
//! let outcome = run(&experiment, "results/quick".as_ref(), &RunOptions::new(2))?;
//! assert!(outcome.complete);
//! write_report("results/quick".as_ref(), "results/quick".as_ref())?;
//! # Ok(())
//! # }
//! ```

#![deny(missing_docs)]

pub mod condition;
pub mod config;
pub mod error;
pub mod plot;
pub mod problem;
pub mod progress;
pub mod report;
pub mod rollout_dm;
pub mod runner;
pub mod stats;
pub mod store;
pub mod sweep;

pub use condition::{Baseline, Condition, MetricName};
pub use config::Experiment;
pub use error::{Error, Result};
pub use report::write_report;
pub use runner::{run, Outcome, RunOptions};
pub use store::Store;
