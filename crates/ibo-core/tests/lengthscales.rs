//! The model choices of issue 11: lengthscales one per dimension (ARD) with partial pooling,
//! one shared (the paper's GP), or chosen by BIC; the kernel chosen by marginal likelihood; and
//! the noise-aware incumbent of EI.

use ibo_core::fit::{fit_hyperparameters, FitOptions, FitStart, Lengthscales};
use ibo_core::gp::{log_marginal_likelihood_with_gradient, GaussianProcess};
use ibo_core::{Hyperparameters, Kernel, Optimizer, OptimizerConfig, Rng, Space};

/// `n` uniform points in `[0, 1]^dim` and `f` at each.
fn data(seed: u64, n: usize, dim: usize, f: impl Fn(&[f64]) -> f64) -> (Vec<f64>, Vec<f64>) {
    let mut rng = Rng::seed_from_u64(seed);
    let x: Vec<f64> = (0..n * dim).map(|_| rng.uniform()).collect();
    let y = x.chunks(dim).map(&f).collect();
    (x, y)
}

fn fit(options: &FitOptions, x: &[f64], y: &[f64], dim: usize) -> Hyperparameters {
    let mut rng = Rng::seed_from_u64(7);
    fit_hyperparameters(Kernel::Matern32, x, y, dim, FitStart::Full(None), options, &mut rng)
        .unwrap()
        .hyperparameters
}

fn plain(kind: Lengthscales, spread: f64) -> FitOptions {
    FitOptions {
        lengthscales: kind,
        lengthscale_spread: spread,
        lengthscale_prior: false,
        ..FitOptions::default()
    }
}

/// Whether every lengthscale is the same number, bit for bit (the isotropic parametrization).
fn shared(h: &Hyperparameters) -> bool {
    h.lengthscales.iter().all(|l| l.to_bits() == h.lengthscales[0].to_bits())
}

fn ratio(h: &Hyperparameters) -> f64 {
    let max = h.lengthscales.iter().copied().fold(0.0, f64::max);
    let min = h.lengthscales.iter().copied().fold(f64::INFINITY, f64::min);
    max / min
}

#[test]
fn an_isotropic_fit_is_a_stationary_point_of_the_ard_likelihood_on_the_diagonal() {
    let dim = 3;
    let (x, y) = data(1, 25, dim, |u| (4.0 * u[0]).sin() + (2.0 * u[1]).cos() + u[2]);
    let options = plain(Lengthscales::Isotropic, 0.0);
    let h = fit(&options, &x, &y, dim);
    assert!(shared(&h), "{h:?}");
    // With one shared log lengthscale t, d lml / dt is the sum of the per-dimension
    // derivatives of the ARD likelihood (chain rule); at the fitted optimum it vanishes, as do
    // the variance derivatives (unless at a bound: the noise floor).
    let (_, grad) = log_marginal_likelihood_with_gradient(
        Kernel::Matern32,
        &h,
        &x,
        &y,
        dim,
        options.prior_mean,
    )
    .unwrap();
    let shared: f64 = grad[..dim].iter().sum();
    assert!(shared.abs() < 1e-2, "d lml / d log l = {shared} at {h:?}");
    assert!(grad[dim].abs() < 1e-2, "d lml / d log s2 = {} at {h:?}", grad[dim]);
    // The per-dimension derivatives do not vanish: an ARD fit would move them apart.
    assert!(grad[..dim].iter().any(|g| g.abs() > 0.1), "{grad:?}");
}

#[test]
fn pooling_pulls_ard_lengthscales_toward_each_other() {
    // Only the first of 4 dimensions matters: plain ARD sends the others far out.
    let dim = 4;
    let (x, y) = data(2, 30, dim, |u| (5.0 * u[0]).sin());
    let free = ratio(&fit(&plain(Lengthscales::Ard, 0.0), &x, &y, dim));
    let pooled = ratio(&fit(&plain(Lengthscales::Ard, 0.5), &x, &y, dim));
    let tight = ratio(&fit(&plain(Lengthscales::Ard, 1e-3), &x, &y, dim));
    assert!(free > 10.0, "plain ARD: ratio {free}");
    assert!(pooled < free && pooled > 1.5, "pooled {pooled}, free {free}");
    assert!(tight < 1.01, "a spread of 1e-3 is nearly one lengthscale: ratio {tight}");
}

#[test]
fn auto_picks_isotropic_with_little_data_and_ard_with_an_irrelevant_dimension() {
    let auto = plain(Lengthscales::Auto, 0.0);
    // 12 points of a symmetric function in 8 dimensions: 7 extra lengthscales are not worth
    // their BIC penalty of 7/2 ln 12.
    let (x, y) = data(3, 12, 8, |u| u.iter().map(|v| (2.0 * v).sin()).sum());
    let h = fit(&auto, &x, &y, 8);
    assert!(shared(&h), "{h:?}");
    // 40 points where the second of 2 dimensions does nothing and the first varies fast.
    let (x, y) = data(4, 40, 2, |u| (8.0 * u[0]).sin());
    let h = fit(&auto, &x, &y, 2);
    assert!(h.lengthscales[1] > 5.0 * h.lengthscales[0], "{h:?}");
}

#[test]
fn training_means_are_the_posterior_means_at_the_inputs() {
    // Reference: eq. 3 of the paper, mu(x) = k(x, X) (K + s_n^2 I)^-1 y, evaluated by
    // `predict` at the training inputs; `training_means` computes it as y - s_n^2 alpha.
    let dim = 2;
    let (x, y) = data(5, 15, dim, |u| u[0] - 2.0 * u[1] * u[1]);
    let hyper =
        Hyperparameters { lengthscales: vec![0.3, 0.5], signal_variance: 1.3, noise_variance: 0.1 };
    let gp = GaussianProcess::new(Kernel::Matern32, hyper, x.clone(), y.clone(), dim).unwrap();
    let (means, _) = gp.predict(&x);
    for (a, b) in gp.training_means().iter().zip(&means) {
        assert!((a - b).abs() < 1e-10, "{a} vs {b}");
    }
    // With noise the means are smoothed: not the targets.
    assert!(gp.training_means().iter().zip(&y).any(|(m, t)| (m - t).abs() > 1e-3));
}

#[test]
fn every_kind_optimizes_and_states_without_the_new_settings_load_as_before() {
    let space = Space::from_bounds(&[(0.0, 1.0), (0.0, 1.0), (0.0, 1.0)]).unwrap();
    for kind in [Lengthscales::Ard, Lengthscales::Isotropic, Lengthscales::Auto] {
        let mut config = OptimizerConfig::new(space.clone());
        config.fit.lengthscales = kind;
        let mut opt = Optimizer::new(config).unwrap();
        for _ in 0..16 {
            let x = opt.ask().unwrap();
            opt.tell(&x, -(x[0] - 0.3).powi(2) - (x[1] - 0.6).powi(2)).unwrap();
        }
        let best = opt.best().unwrap().y;
        assert!(best > -0.02, "{kind}: best {best}");
        if kind == Lengthscales::Isotropic {
            let h = opt.hyperparameters().unwrap();
            assert!(shared(h), "{h:?}");
        }
    }
    // A state written before `lengthscales` and `lengthscale_spread` existed: plain ARD.
    let opt = Optimizer::new(OptimizerConfig::new(space)).unwrap();
    let mut state: serde_json::Value = serde_json::to_value(&opt).unwrap();
    let fit = state["config"]["fit"].as_object_mut().unwrap();
    fit.remove("lengthscales");
    fit.remove("lengthscale_spread");
    let old: Optimizer = serde_json::from_value(state).unwrap();
    assert_eq!(old.config().fit.lengthscales, Lengthscales::Ard);
    assert!(old.config().fit.lengthscale_spread.to_bits() == 0f64.to_bits());
}

#[test]
fn bad_settings_are_refused_with_their_name() {
    for spread in [-0.1, f64::NAN, f64::INFINITY] {
        let options = FitOptions { lengthscale_spread: spread, ..FitOptions::default() };
        let err = options.validate().unwrap_err().to_string();
        assert!(err.contains("lengthscale_spread"), "{err}");
    }
    let err = "diagonal".parse::<Lengthscales>().unwrap_err().to_string();
    assert!(err.contains("ard, isotropic, auto"), "{err}");
}

/// The kernel an optimizer with the default alternatives picks after `n` tells of `f`, and
/// whether it is the one with the higher maximized fit objective on the same data.
fn chosen_kernel(f: impl Fn(&[f64]) -> f64, n: usize) -> (Kernel, bool) {
    let space = Space::from_bounds(&[(0.0, 1.0), (0.0, 1.0)]).unwrap();
    let config = OptimizerConfig::new(space);
    assert_eq!(config.kernel_alternatives, vec![Kernel::Matern52]);
    let options = config.fit.clone();
    let mut opt = Optimizer::new(config).unwrap();
    let (x, y) = data(9, n, 2, &f);
    for (p, v) in x.chunks(2).zip(&y) {
        opt.tell(p, *v).unwrap();
    }
    opt.ask().unwrap();
    // The optimizer standardizes the values; so does this reference fit.
    let mean = y.iter().sum::<f64>() / n as f64;
    let sd = (y.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n as f64).sqrt();
    let z: Vec<f64> = y.iter().map(|v| (v - mean) / sd).collect();
    let objective = |k| {
        let mut rng = Rng::seed_from_u64(0);
        fit_hyperparameters(k, &x, &z, 2, FitStart::Full(None), &options, &mut rng)
            .unwrap()
            .objective
    };
    let better = if objective(Kernel::Matern52) > objective(Kernel::Matern32) {
        Kernel::Matern52
    } else {
        Kernel::Matern32
    };
    (opt.kernel(), opt.kernel() == better)
}

#[test]
fn the_kernel_with_the_higher_marginal_likelihood_is_used() {
    // A smooth function favours the smoother kernel, a kinked one the rougher.
    let (smooth, consistent) = chosen_kernel(|u| (3.0 * u[0]).sin() + (2.0 * u[1]).cos(), 30);
    assert_eq!(smooth, Kernel::Matern52);
    assert!(consistent);
    let (kinked, consistent) = chosen_kernel(|u| (u[0] - 0.5).abs() + (u[1] - 0.3).abs(), 30);
    assert_eq!(kinked, Kernel::Matern32);
    assert!(consistent);
}

#[test]
fn a_fixed_kernel_is_used_alone_and_a_state_naming_an_unknown_choice_is_refused() {
    let space = Space::from_bounds(&[(0.0, 1.0), (0.0, 1.0)]).unwrap();
    let mut config = OptimizerConfig::new(space);
    config.kernel_alternatives.clear();
    let mut opt = Optimizer::new(config).unwrap();
    for _ in 0..14 {
        let x = opt.ask().unwrap();
        opt.tell(&x, (3.0 * x[0]).sin()).unwrap();
    }
    assert_eq!(opt.kernel(), Kernel::Matern32);
    let mut state: serde_json::Value = serde_json::to_value(&opt).unwrap();
    state["fitted_kernel"] = serde_json::json!("matern52");
    let err = serde_json::from_value::<Optimizer>(state).unwrap_err().to_string();
    assert!(err.contains("fitted kernel"), "{err}");
}
