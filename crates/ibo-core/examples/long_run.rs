//! Where the time of a long run goes (issue 11's speed criterion: Rosenbrock-15 on
//! [-5, 10]^15, 500 evaluations, the library's defaults): the asks grouped by what they did
//! (a full hyperparameter fit, a warm refit, or the model reused), with counts and seconds.
//! `cargo run --release -p ibo-core --example long_run -- [budget] [seed]`
//!
//! The initial design is the optimizer's own (the peer harness passes a Sobol design instead),
//! so the figures match the harness's in kind, not to the millisecond.
use ibo_core::functions::by_name;
use ibo_core::{Direction, Optimizer, OptimizerConfig, Space};
use std::time::Instant;

fn main() {
    let args: Vec<u64> = std::env::args().skip(1).map(|a| a.parse().unwrap()).collect();
    let budget = args.first().copied().unwrap_or(500) as usize;
    let seed = args.get(1).copied().unwrap_or(0);
    let f = by_name("rosenbrock", Some(15)).unwrap();
    let space = Space::from_bounds(&vec![(-5.0, 10.0); 15]).unwrap();
    let mut config = OptimizerConfig::new(space);
    config.direction = Direction::Minimize;
    config.seed = seed;
    let mut opt = Optimizer::new(config).unwrap();
    // (kind, count, seconds, largest)
    let mut kinds: Vec<(&str, usize, f64, f64)> = vec![
        ("design", 0, 0.0, 0.0),
        ("full fit", 0, 0.0, 0.0),
        ("warm refit", 0, 0.0, 0.0),
        ("reused", 0, 0.0, 0.0),
    ];
    let started = Instant::now();
    let mut full_fits = Vec::new();
    for _ in 0..budget {
        let n = opt.observations().len();
        let design = opt.in_initial_design();
        let before = opt.hyperparameters().cloned();
        let t = Instant::now();
        let x = opt.ask().unwrap();
        let s = t.elapsed().as_secs_f64();
        let after = opt.hyperparameters().cloned();
        let kind = if design {
            0
        } else if before.is_none() || full_fit_happened(&opt, n) {
            1
        } else if before != after {
            2
        } else {
            3
        };
        if kind == 1 {
            full_fits.push((n, s));
        }
        let k = &mut kinds[kind];
        k.1 += 1;
        k.2 += s;
        k.3 = k.3.max(s);
        let y = f.value(&x);
        opt.tell(&x, y).unwrap();
    }
    let total = started.elapsed().as_secs_f64();
    println!("{budget} evaluations of rosenbrock-15, seed {seed}: {total:.2} s in all");
    for (name, count, secs, largest) in kinds {
        println!(
            "  {name:10} {count:4} asks {secs:7.2} s  mean {:7.1} ms  largest {:7.1} ms",
            if count > 0 { 1e3 * secs / count as f64 } else { 0.0 },
            1e3 * largest
        );
    }
    let fits: Vec<String> =
        full_fits.iter().map(|(n, s)| format!("{n}:{:.0}ms", 1e3 * s)).collect();
    println!("  full fits at n: {}", fits.join(" "));
    println!("  final best {:.4e}", opt.best().unwrap().y);
}

/// Whether the ask at `n` observations made a full fit: the optimizer's state records the
/// observations at the last full fit.
fn full_fit_happened(opt: &Optimizer, n: usize) -> bool {
    let state = serde_json::to_value(opt).unwrap();
    state["full_fit_at"].as_u64() == Some(n as u64)
}
