//! Prints the fitted hyperparameters after a run, to see what the GP believes:
//! `cargo run --release -p ibo-core --example inspect_fit -- ackley 10 -5 10 SEED`
use ibo_core::functions::by_name;
use ibo_core::{Direction, Optimizer, OptimizerConfig, Space};

fn main() {
    let a: Vec<String> = std::env::args().skip(1).collect();
    let f = by_name(&a[0], Some(a[1].parse().unwrap())).unwrap();
    let (lo, hi): (f64, f64) = (a[2].parse().unwrap(), a[3].parse().unwrap());
    let mut config = OptimizerConfig::new(Space::from_bounds(&vec![(lo, hi); f.dim()]).unwrap());
    config.direction = Direction::Minimize;
    config.seed = a[4].parse().unwrap();
    let mut opt = Optimizer::new(config).unwrap();
    for i in 0..100 {
        let x = opt.ask().unwrap();
        opt.tell(&x, f.value(&x)).unwrap();
        if i % 20 == 19 {
            let h = opt.hyperparameters().unwrap();
            let ls: Vec<String> = h.lengthscales.iter().map(|l| format!("{l:.2}")).collect();
            println!(
                "{i}: best {:.3} s2 {:.3} noise {:.2e} l [{}]",
                opt.best().unwrap().y,
                h.signal_variance,
                h.noise_variance,
                ls.join(" ")
            );
        }
    }
}
