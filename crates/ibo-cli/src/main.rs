//! `ibo`: the front door. `main` only parses arguments, runs the command, and prints errors.

mod bench;
mod compare;
mod env;
mod external;
mod optimize;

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
    /// Optimize a benchmark function or an external objective command.
    Optimize(Box<optimize::OptimizeArgs>),
    /// Time one ask at several sizes and measure simple regret on benchmark functions.
    Bench(bench::BenchArgs),
    /// Compare baseline EI with every interactive mode x metric over seeds (simulated DM).
    Compare(compare::CompareArgs),
    /// Run one episode of an environment task, or replay an action sequence.
    Env(env::EnvArgs),
}

fn main() {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Optimize(args) => optimize::run(*args),
        Command::Bench(args) => bench::run(args),
        Command::Compare(args) => compare::run(args),
        Command::Env(args) => env::run(args),
    };
    if let Err(error) = result {
        eprintln!("error: {error:#}");
        std::process::exit(1);
    }
}
