//! The Rust side of the Python package's state round trip (python/tests/test_optimizer.py):
//! reads an optimizer's state (JSON, as `Optimizer` serializes it and `ibo.Optimizer.state()`
//! returns it) on stdin, asks once, and prints `{"x": [...], "state": "..."}` with the state
//! after the ask.
//!
//! `time K` asks K times, each from a fresh copy of the state read, and prints
//! `{"seconds": [...]}`, the wall time of each ask alone (the Rust side of
//! tools/peers/ask_time.py, which times `ibo.Optimizer.ask` from the same state).
//!
//! `new D SEED N` instead prints the state of a fresh optimizer over `[-5, 10] x [0, 15]^(D-1)`
//! after N ask/tell rounds on Branin (D = 2) or the sphere (D > 2), minimized.
//!
//! `cargo run -p ibo-core --example optimizer_state -- new 2 7 12 | cargo run -p ibo-core --example optimizer_state`
use ibo_core::{Direction, Optimizer, OptimizerConfig, Space};
use std::io::Read;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.first().map(String::as_str) == Some("new") {
        let number = |i: usize| args[i].parse::<u64>().expect("new D SEED N: integers");
        let (dim, seed, rounds) = (number(1) as usize, number(2), number(3));
        let mut bounds = vec![(-5.0, 10.0)];
        bounds.extend(std::iter::repeat_n((0.0, 15.0), dim - 1));
        let mut config = OptimizerConfig::new(Space::from_bounds(&bounds).expect("valid bounds"));
        config.direction = Direction::Minimize;
        config.seed = seed;
        let branin = ibo_core::functions::by_name("branin", None).expect("branin exists");
        let mut optimizer = Optimizer::new(config).expect("valid config");
        for _ in 0..rounds {
            let x = optimizer.ask().expect("ask");
            let y = if dim == 2 { branin.value(&x) } else { x.iter().map(|v| v * v).sum() };
            optimizer.tell(&x, y).expect("tell");
        }
        println!("{}", serde_json::to_string(&optimizer).expect("serializes"));
        return;
    }
    let mut text = String::new();
    std::io::stdin().read_to_string(&mut text).expect("a state on stdin");
    let mut optimizer: Optimizer = serde_json::from_str(&text).expect("a valid optimizer state");
    if args.first().map(String::as_str) == Some("time") {
        let repetitions: usize = args[1].parse().expect("time K: an integer");
        let seconds: Vec<f64> = (0..repetitions)
            .map(|_| {
                let mut copy = optimizer.clone();
                let start = std::time::Instant::now();
                copy.ask().expect("ask");
                start.elapsed().as_secs_f64()
            })
            .collect();
        println!("{}", serde_json::json!({ "seconds": seconds }));
        return;
    }
    let x = optimizer.ask().expect("ask");
    let state = serde_json::to_string(&optimizer).expect("serializes");
    println!("{}", serde_json::json!({ "x": x, "state": state }));
}
