//! Analytic gradients against central finite differences (property tests over random data and
//! hyperparameters): the log marginal likelihood, the posterior mean and variance in the inputs,
//! and the acquisition functions in (mean, std).

use ibo_core::acquisition::Acquisition;
use ibo_core::gp::{log_marginal_likelihood_with_gradient, GaussianProcess};
use ibo_core::{Hyperparameters, Kernel, PriorMean, Rng};
use proptest::prelude::*;

const KERNELS: [Kernel; 4] =
    [Kernel::Matern12, Kernel::Matern32, Kernel::Matern52, Kernel::SquaredExponential];

fn data(seed: u64, n: usize, dim: usize) -> (Vec<f64>, Vec<f64>) {
    let mut rng = Rng::seed_from_u64(seed);
    let x: Vec<f64> = (0..n * dim).map(|_| rng.uniform()).collect();
    let y: Vec<f64> = (0..n).map(|i| (3.0 * x[i * dim]).sin() + 0.1 * rng.normal()).collect();
    (x, y)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    #[test]
    fn lml_gradient_matches_finite_differences(
        seed in 0u64..1000, kernel in 0usize..4, dim in 1usize..4, n in 3usize..15,
        log_l in prop::collection::vec(-1.5f64..1.0, 3), log_s2 in -1.0f64..1.0, log_noise in -6.0f64..-1.0,
        constant in any::<bool>(),
    ) {
        // With the constant prior mean the likelihood is profiled over the mean, and the
        // analytic gradient (the fixed-mean one at the estimate) must still be the derivative.
        let kernel = KERNELS[kernel];
        let prior_mean = if constant { PriorMean::Constant } else { PriorMean::Zero };
        let (x, y) = data(seed, n, dim);
        let mut theta: Vec<f64> = log_l[..dim].to_vec();
        theta.push(log_s2);
        theta.push(log_noise);
        let eval = |t: &[f64]| {
            log_marginal_likelihood_with_gradient(kernel, &Hyperparameters::from_log(t), &x, &y, dim, prior_mean).unwrap()
        };
        let (_, grad) = eval(&theta);
        for p in 0..theta.len() {
            let h = 1e-5;
            let mut up = theta.clone();
            up[p] += h;
            let mut down = theta.clone();
            down[p] -= h;
            let fd = (eval(&up).0 - eval(&down).0) / (2.0 * h);
            prop_assert!((fd - grad[p]).abs() < 1e-5 * (1.0 + fd.abs()), "{kernel} param {p}: fd {fd} analytic {}", grad[p]);
        }
    }

    #[test]
    fn posterior_gradients_match_finite_differences(
        seed in 0u64..1000, kernel in 1usize..4, dim in 1usize..4, n in 2usize..12,
        point in prop::collection::vec(0.05f64..0.95, 3), constant in any::<bool>(),
    ) {
        // Matern 1/2 is not differentiable at the training points; the others are smooth.
        let kernel = KERNELS[kernel];
        let (x, y) = data(seed, n, dim);
        let hyper = Hyperparameters { lengthscales: vec![0.4; dim], signal_variance: 1.3, noise_variance: 1e-3 };
        let prior_mean = if constant { PriorMean::Constant } else { PriorMean::Zero };
        let gp = GaussianProcess::new(kernel, hyper, x, y, dim).unwrap().with_prior_mean(prior_mean);
        let u = &point[..dim];
        let p = gp.predict_with_gradient(u);
        let (m0, v0) = gp.predict(u);
        prop_assert!((m0[0] - p.mean).abs() < 1e-10 && (v0[0] - p.variance).abs() < 1e-10);
        for t in 0..dim {
            let h = 1e-6;
            let mut up = u.to_vec();
            up[t] += h;
            let mut down = u.to_vec();
            down[t] -= h;
            let (mu, vu) = gp.predict(&up);
            let (md, vd) = gp.predict(&down);
            let fd_m = (mu[0] - md[0]) / (2.0 * h);
            let fd_v = (vu[0] - vd[0]) / (2.0 * h);
            prop_assert!((fd_m - p.mean_gradient[t]).abs() < 1e-5 * (1.0 + fd_m.abs()));
            prop_assert!((fd_v - p.variance_gradient[t]).abs() < 1e-5 * (1.0 + fd_v.abs()));
        }
    }

    #[test]
    fn acquisition_gradients_match_finite_differences(
        mean in -3.0f64..3.0, std in 0.05f64..3.0, best in -2.0f64..2.0, which in 0usize..4,
    ) {
        let acq = [
            Acquisition::Ei { kappa: 0.01 },
            Acquisition::LogEi { kappa: 0.0 },
            Acquisition::Pi { kappa: 0.0 },
            Acquisition::Ucb { lambda: 2.0 },
        ][which];
        let (v, dm, ds) = acq.value_and_gradient(mean, std, best);
        prop_assert!((v - acq.value(mean, std, best)).abs() < 1e-12 * (1.0 + v.abs()));
        let h = 1e-6;
        let fd_m = (acq.value(mean + h, std, best) - acq.value(mean - h, std, best)) / (2.0 * h);
        let fd_s = (acq.value(mean, std + h, best) - acq.value(mean, std - h, best)) / (2.0 * h);
        prop_assert!((fd_m - dm).abs() < 1e-5 * (1.0 + fd_m.abs()), "{acq:?} d/dmean fd {fd_m} an {dm}");
        prop_assert!((fd_s - ds).abs() < 1e-5 * (1.0 + fd_s.abs()), "{acq:?} d/dstd fd {fd_s} an {ds}");
    }
}

/// log-EI's gradient far in the tail (z = -30 and -200), against a finite difference of log-EI.
#[test]
fn log_ei_gradient_in_the_tail() {
    let acq = Acquisition::LogEi { kappa: 0.0 };
    for &mean in &[-30.0, -200.0] {
        let (_, dm, _) = acq.value_and_gradient(mean, 1.0, 0.0);
        let h = 1e-5;
        let fd = (acq.value(mean + h, 1.0, 0.0) - acq.value(mean - h, 1.0, 0.0)) / (2.0 * h);
        assert!((fd - dm).abs() < 1e-5 * fd.abs(), "mean {mean}: fd {fd} an {dm}");
    }
}
