//! Where the time of one ask goes: marginal-likelihood evaluations, a fit, and batch
//! prediction. `cargo run --release -p ibo-core --example profile_ask -- 500 15`
use ibo_core::fit::{fit_hyperparameters, FitOptions, FitStart};
use ibo_core::gp::{log_marginal_likelihood_with_gradient, GaussianProcess, PriorMean};
use ibo_core::{Kernel, Rng};
use std::time::Instant;

fn main() {
    let args: Vec<usize> = std::env::args().skip(1).map(|a| a.parse().unwrap()).collect();
    let (n, d) = (args.first().copied().unwrap_or(500), args.get(1).copied().unwrap_or(15));
    let mut rng = Rng::seed_from_u64(1);
    let x: Vec<f64> = (0..n * d).map(|_| rng.uniform()).collect();
    let y: Vec<f64> =
        (0..n).map(|i| (0..d).map(|t| (3.0 * x[i * d + t]).sin()).sum::<f64>()).collect();
    let opts = FitOptions::default();
    let h = opts.default_start(d);
    let t = Instant::now();
    let reps = 10;
    for _ in 0..reps {
        log_marginal_likelihood_with_gradient(Kernel::Matern32, &h, &x, &y, d, PriorMean::Zero)
            .unwrap();
    }
    println!("lml+grad: {:.2} ms", t.elapsed().as_secs_f64() * 1e3 / reps as f64);
    let k = ibo_core::gp::training_covariance(Kernel::Matern32, &h, &x, d);
    let t = Instant::now();
    for _ in 0..reps {
        let _ = ibo_core::gp::training_covariance(Kernel::Matern32, &h, &x, d);
    }
    println!("kernel matrix: {:.2} ms", t.elapsed().as_secs_f64() * 1e3 / reps as f64);
    let t = Instant::now();
    for _ in 0..reps {
        ibo_core::linalg::Cholesky::factor(&k, n).unwrap();
    }
    println!("cholesky: {:.2} ms", t.elapsed().as_secs_f64() * 1e3 / reps as f64);
    let t = Instant::now();
    for _ in 0..reps {
        ibo_core::linalg::Cholesky::factor_with_inverse(&k, n).unwrap();
    }
    println!("cholesky+inverse: {:.2} ms", t.elapsed().as_secs_f64() * 1e3 / reps as f64);
    let t = Instant::now();
    let fit =
        fit_hyperparameters(Kernel::Matern32, &x, &y, d, FitStart::Full(None), &opts, &mut rng)
            .unwrap();
    println!(
        "cold fit (restarts {}): {:.1} ms, {} evaluations",
        opts.restarts,
        t.elapsed().as_secs_f64() * 1e3,
        fit.evaluations
    );
    let t = Instant::now();
    let fit2 = fit_hyperparameters(
        Kernel::Matern32,
        &x,
        &y,
        d,
        FitStart::Warm(&fit.hyperparameters),
        &opts,
        &mut rng,
    )
    .unwrap();
    println!(
        "warm fit: {:.1} ms, {} evaluations",
        t.elapsed().as_secs_f64() * 1e3,
        fit2.evaluations
    );
    let gp = GaussianProcess::new(
        Kernel::Matern32,
        fit.hyperparameters.clone(),
        x.clone(),
        y.clone(),
        d,
    )
    .unwrap();
    let cands: Vec<f64> = (0..1024 * d).map(|_| rng.uniform()).collect();
    let t = Instant::now();
    let _ = gp.predict(&cands);
    println!("predict 1024: {:.2} ms", t.elapsed().as_secs_f64() * 1e3);
    let t = Instant::now();
    for i in 0..100 {
        let _ = gp.predict_with_gradient(&cands[i * d..(i + 1) * d]);
    }
    println!("predict_with_gradient: {:.3} ms each", t.elapsed().as_secs_f64() * 1e3 / 100.0);
}
