//! Prints environment steps per second for each shipped task (one thread).
//!
//! ```text
//! cargo run --release -p ibo-envs --example throughput [-- STEPS]
//! ```

fn main() {
    let steps = std::env::args().nth(1).and_then(|s| s.parse().ok()).unwrap_or(20_000_000);
    for name in ibo_envs::TASK_NAMES {
        // A Panda step is 50 servo cycles of 1 ms: run fewer of them.
        let steps = if name == "panda" { steps / 50 } else { steps };
        // Warm up once, then measure.
        ibo_envs::throughput(name, steps / 10);
        let per_second = ibo_envs::throughput(name, steps);
        println!("{name:>9}: {:>8.2} M steps/s ({steps} steps)", per_second / 1e6);
    }
}
