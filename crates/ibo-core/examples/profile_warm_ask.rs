//! Steady-state asks at n = 500, d = 15 for profiling (`perf record`):
//! `cargo run --release -p ibo-core --example profile_warm_ask`
use ibo_core::functions::by_name;
use ibo_core::{Direction, Optimizer, OptimizerConfig, Rng, Space};
use std::time::Instant;

fn main() {
    let f = by_name("levy", Some(15)).unwrap();
    let space = Space::from_bounds(&f.bounds()).unwrap();
    let mut config = OptimizerConfig::new(space.clone());
    config.direction = Direction::Minimize;
    config.fit.max_iterations = 3;
    config.fit.restarts = 0;
    let mut opt = Optimizer::new(config).unwrap();
    let mut rng = Rng::seed_from_u64(1);
    let point = |rng: &mut Rng| -> Vec<f64> {
        space.parameters().iter().map(|p| rng.uniform_range(p.lower, p.upper)).collect()
    };
    for _ in 0..470 {
        let x = point(&mut rng);
        opt.tell(&x, f.value(&x)).unwrap();
    }
    // The asked points are not evaluated (random points are told instead): abandon them, so
    // that no point stays pending.
    let asked = opt.ask().unwrap();
    opt.abandon(&asked).unwrap();
    let start = Instant::now();
    for _ in 0..30 {
        let x = point(&mut rng);
        opt.tell(&x, f.value(&x)).unwrap();
        let asked = opt.ask().unwrap();
        opt.abandon(&asked).unwrap();
    }
    println!("{:.1} ms per ask", start.elapsed().as_secs_f64() * 1e3 / 30.0);
}
