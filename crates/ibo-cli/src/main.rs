//! `ibo`: the front door. `main` only parses arguments, runs the command, and prints errors.

mod args;
mod bench;
mod choices;
mod compare;
mod env;
mod experiment;
mod optimize;
mod progress;
mod ros2;
mod serve;
mod signals;

use clap::{Parser, Subcommand};

/// Interactive Bayesian optimization: a GP surrogate with EI/PI/UCB and the paper's
/// Preference Expected Improvement, driven from the terminal or the browser.
#[derive(Parser)]
#[command(name = "ibo", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Optimize a benchmark function, an external objective command or an environment.
    Optimize(Box<optimize::OptimizeArgs>),
    /// Time one ask at several sizes and measure simple regret on benchmark functions.
    Bench(bench::BenchArgs),
    /// Compare baseline EI with every interactive mode x metric over seeds (simulated DM).
    Compare(compare::CompareArgs),
    /// Run one episode of an environment task, or replay an action sequence.
    Env(env::EnvArgs),
    /// ROS2 nodes: `ibo ros2 env` runs an environment for an optimizer over ROS2 topics.
    Ros2(ros2::Ros2Args),
    /// Run an experiment config (many seeded runs of every condition) and write its report.
    Experiment(experiment::ExperimentArgs),
    /// Write the figures and the report of an experiment's results folder.
    Report(experiment::ReportArgs),
    /// Sweep the simulated decision maker's quality: one IBO condition's gain over EI per DM
    /// setting, drawn as one figure.
    ///
    /// The file is an experiment config with the EI baseline, one mode and one metric, plus a
    /// [sweep] table of lists for the DM knobs `step`, `noise_sd`, `error_rate` (rollout DM) and
    /// `dims`. Each knob varies alone around the [decision_maker] values. Settings already
    /// finished in --out are reused and interrupted ones resumed; after changing anything else in
    /// the file, pass another --out. Example: configs/sweep/reacher-near.toml.
    Sweep(experiment::SweepArgs),
    /// Open the web GUI: run a session with you, in the browser, as the decision maker.
    Serve(Box<serve::ServeArgs>),
    /// Print a summary of a session file and export it as CSV or JSON.
    Session(serve::SessionArgs),
}

/// The exit status of a process ended by SIGPIPE (128 + 13), as shells report it: what a
/// reader that closes the pipe early (`ibo env ... --json | head`) expects of a Unix tool.
/// Writes to a closed pipe fail with EPIPE here (Rust ignores SIGPIPE, so that a dead
/// objective command is an error to recover from, not the end of `ibo`).
const BROKEN_PIPE_EXIT: i32 = 141;

/// Whether `error` comes from writing to a closed pipe.
fn broken_pipe(error: &anyhow::Error) -> bool {
    error.chain().any(|cause| {
        cause
            .downcast_ref::<std::io::Error>()
            .is_some_and(|e| e.kind() == std::io::ErrorKind::BrokenPipe)
    })
}

fn main() {
    // `println!` panics when stdout is a closed pipe; that is the reader's choice, not a bug,
    // so it ends the process quietly like a returned broken-pipe error below.
    let default_hook = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        let text = info.payload().downcast_ref::<String>().map_or("", String::as_str);
        if text.starts_with("failed printing to stdout") && text.contains("Broken pipe") {
            std::process::exit(BROKEN_PIPE_EXIT);
        }
        default_hook(info)
    }));
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Optimize(args) => optimize::run(*args),
        Command::Bench(args) => bench::run(args),
        Command::Compare(args) => compare::run(args),
        Command::Env(args) => env::run(args),
        Command::Ros2(args) => ros2::run(args),
        Command::Experiment(args) => experiment::run(args),
        Command::Report(args) => experiment::report(args),
        Command::Sweep(args) => experiment::sweep(args),
        Command::Serve(args) => serve::run(*args),
        Command::Session(args) => serve::run_session(args),
    };
    if let Err(error) = result {
        if broken_pipe(&error) {
            std::process::exit(BROKEN_PIPE_EXIT);
        }
        eprintln!("error: {}", message(&error));
        std::process::exit(1);
    }
}

/// `n` and the noun, singular for 1: "1 run", "3 runs".
pub(crate) fn count(n: usize, one: &str, many: &str) -> String {
    format!("{n} {}", if n == 1 { one } else { many })
}

/// The refusal of flags that would have no effect: "F1, F2 belong to OWNER: INSTEAD drop
/// them" ("belongs" and "it" for one flag). `instead` is an alternative ending in ", or ", or
/// empty.
pub(crate) fn dropped_flags(flags: &[&str], owner: &str, instead: &str) -> anyhow::Error {
    let one = flags.len() == 1;
    anyhow::anyhow!(
        "{} {} to {owner}: {instead}drop {}",
        flags.join(", "),
        if one { "belongs" } else { "belong" },
        if one { "it" } else { "them" }
    )
}

/// The error and its causes, joined by ": ", leaving out a cause that the text before it
/// already says (an error that shows its source would print the OS error twice).
fn message(error: &anyhow::Error) -> String {
    let mut text = error.to_string();
    for cause in error.chain().skip(1) {
        let cause = cause.to_string();
        if !text.contains(&cause) {
            text.push_str(": ");
            text.push_str(&cause);
        }
    }
    text
}
