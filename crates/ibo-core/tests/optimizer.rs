//! The ask/tell optimizer end to end on benchmark functions, its persistence, and bad input.

use ibo_core::functions::by_name;
use ibo_core::{Direction, Error, Optimizer, OptimizerConfig, PriorMean, Space};

fn config(function: &str, seed: u64) -> OptimizerConfig {
    let f = by_name(function, None).unwrap();
    let mut c = OptimizerConfig::new(Space::from_bounds(&f.bounds()).unwrap());
    c.direction = Direction::Minimize;
    c.seed = seed;
    c.initial_points = 5;
    c
}

fn run(opt: &mut Optimizer, function: &str, evaluations: usize) {
    let f = by_name(function, None).unwrap();
    for _ in 0..evaluations {
        let x = opt.ask().unwrap();
        opt.tell(&x, f.value(&x)).unwrap();
    }
}

/// Branin's minimum is 0.397887 (Surjanovic and Bingham); after 30 evaluations the median
/// regret over five seeds is below 0.05 (random search needs thousands of evaluations for that).
#[test]
fn finds_branin_minimum() {
    let mut regrets: Vec<f64> = (0..5)
        .map(|seed| {
            let mut opt = Optimizer::new(config("branin", seed)).unwrap();
            run(&mut opt, "branin", 30);
            opt.best().unwrap().y - 0.397_887
        })
        .collect();
    regrets.sort_by(f64::total_cmp);
    assert!(regrets[2] < 0.05, "regrets {regrets:?}");
}

/// On a noiseless objective the search resolves an optimum to many digits: Branin's minimum
/// is 5/(4 pi) = 0.397887357729738 (`Function::minimum`, derived in its doc), and after 80
/// evaluations the median regret over three seeds is below 1e-6. With the
/// old noise floor of 1e-6 (sd 1e-3 of the standardized outputs) the best stopped improving near
/// 1e-5 (issue 11's peer suite: a median of 4e-5 at 60 and at 100 evaluations).
#[test]
fn resolves_branin_minimum_to_many_digits() {
    let minimum = by_name("branin", None).unwrap().minimum();
    let mut regrets: Vec<f64> = (0..3)
        .map(|seed| {
            let mut opt = Optimizer::new(config("branin", seed)).unwrap();
            run(&mut opt, "branin", 80);
            opt.best().unwrap().y - minimum
        })
        .collect();
    regrets.sort_by(f64::total_cmp);
    assert!(regrets[0] >= -1e-12, "below the minimum: {regrets:?}");
    assert!(regrets[1] < 1e-6, "regrets {regrets:?}");
}

/// save -> load -> ask returns the identical point, in the initial design, right after a
/// refit, and between refits (where the GP was extended incrementally).
#[test]
fn save_load_ask_is_identical() {
    for (evaluations, refit_interval) in [(2, 1), (12, 1), (13, 4), (14, 4)] {
        let mut c = config("hartmann3", 7);
        c.refit_interval = refit_interval;
        let mut opt = Optimizer::new(c).unwrap();
        run(&mut opt, "hartmann3", evaluations);
        let json = serde_json::to_string(&opt).unwrap();
        let mut restored: Optimizer = serde_json::from_str(&json).unwrap();
        let a = opt.ask().unwrap();
        let b = restored.ask().unwrap();
        assert_eq!(a, b, "after {evaluations} evaluations (refit every {refit_interval})");
        // And they stay in step.
        let f = by_name("hartmann3", None).unwrap();
        opt.tell(&a, f.value(&a)).unwrap();
        restored.tell(&b, f.value(&b)).unwrap();
        assert_eq!(opt.ask().unwrap(), restored.ask().unwrap());
    }
}

/// A saved state that was edited into an inconsistent one is refused when it is read, with a
/// message naming what is wrong, instead of failing (or panicking) at a later ask: each case
/// changes one field of a valid state.
#[test]
fn inconsistent_states_are_refused_on_load() {
    let mut opt = Optimizer::new(config("hartmann3", 7)).unwrap();
    run(&mut opt, "hartmann3", 8);
    let valid: serde_json::Value = serde_json::to_value(&opt).unwrap();
    assert!(serde_json::from_value::<Optimizer>(valid.clone()).is_ok());
    type Edit<'a> = &'a dyn Fn(&mut serde_json::Value);
    let cases: [(&str, Edit, &str); 7] = [
        ("short design shift", &|s| s["design_shift"] = serde_json::json!([0.5]), "design shift"),
        (
            "shift outside [0, 1)",
            &|s| s["design_shift"][0] = serde_json::json!(1.5),
            "design shift",
        ),
        ("fit counter ahead", &|s| s["fitted_at"] = serde_json::json!(99), "fit counter"),
        (
            "point out of bounds",
            &|s| s["observations"][0]["x"][0] = serde_json::json!(7.0),
            "outside",
        ),
        (
            "point too short",
            &|s| s["observations"][0]["x"] = serde_json::json!([0.5]),
            "coordinates",
        ),
        (
            "lengthscales of another dimension",
            &|s| s["hyperparameters"]["lengthscales"] = serde_json::json!([0.3]),
            "hyperparameters",
        ),
        ("no candidates", &|s| s["config"]["candidates"] = serde_json::json!(0), "candidates"),
    ];
    for (what, edit, expected) in cases {
        let mut state = valid.clone();
        edit(&mut state);
        let error = serde_json::from_value::<Optimizer>(state).expect_err(what).to_string();
        assert!(error.contains(expected), "{what}: {error}");
    }
}

/// Between refits, a told observation extends the Cholesky factor instead of refactoring; the
/// prediction equals the one of a model factored from scratch.
#[test]
fn incremental_update_matches_full_factorization() {
    let mut c = config("hartmann3", 3);
    c.refit_interval = 100;
    let mut live = Optimizer::new(c).unwrap();
    run(&mut live, "hartmann3", 8); // fits once at 5 observations, then extends
    let json = serde_json::to_string(&live).unwrap();
    let mut restored: Optimizer = serde_json::from_str(&json).unwrap();
    let probe = vec![vec![0.2, 0.4, 0.6], vec![0.9, 0.1, 0.5]];
    let a = live.predict(&probe).unwrap();
    let b = restored.predict(&probe).unwrap();
    for (p, q) in a.iter().zip(&b) {
        assert!((p.0 - q.0).abs() < 1e-12 && (p.1 - q.1).abs() < 1e-12);
    }
}

/// Each bad input is refused with its own error and changes nothing.
#[test]
fn bad_input_changes_nothing() {
    let mut opt = Optimizer::new(config("branin", 2)).unwrap();
    run(&mut opt, "branin", 6);
    let before = serde_json::to_string(&opt).unwrap();
    assert!(matches!(opt.tell(&[1.0, 2.0], f64::NAN), Err(Error::NonFiniteValue(_))));
    assert!(matches!(opt.tell(&[1.0, 2.0], f64::INFINITY), Err(Error::NonFiniteValue(_))));
    assert!(matches!(opt.tell(&[1.0], 3.0), Err(Error::DimensionMismatch { expected: 2, got: 1 })));
    assert!(matches!(opt.tell(&[11.0, 2.0], 3.0), Err(Error::OutOfBounds { index: 0, .. })));
    assert!(matches!(opt.tell(&[1.0, f64::NAN], 3.0), Err(Error::NonFinitePoint { index: 1, .. })));
    assert_eq!(serde_json::to_string(&opt).unwrap(), before);
    let mut c = config("branin", 2);
    c.candidates = 0;
    assert!(matches!(Optimizer::new(c), Err(Error::InvalidConfig { name: "candidates", .. })));
}

/// Duplicate points and all-equal values are valid: the noise floor keeps the factorization
/// positive definite and asks keep returning points inside the bounds.
#[test]
fn duplicates_and_constant_values_work() {
    let mut opt = Optimizer::new(config("branin", 4)).unwrap();
    for _ in 0..8 {
        opt.tell(&[1.0, 2.0], 5.0).unwrap();
    }
    opt.tell(&[3.0, 4.0], 5.0).unwrap();
    for _ in 0..3 {
        let x = opt.ask().unwrap();
        assert!(opt.space().check(&x).is_ok());
        opt.tell(&x, 5.0).unwrap();
    }
    let p = opt.predict(&[vec![1.0, 2.0]]).unwrap();
    assert!((p[0].0 - 5.0).abs() < 1e-6);
}

/// Points told without asking (prior data, a human's edit) count: the best is tracked in the
/// configured direction, and maximization flips the preference.
#[test]
fn tell_without_ask_and_direction() {
    let space = Space::from_bounds(&[(0.0, 1.0)]).unwrap();
    let mut max = Optimizer::new(OptimizerConfig::new(space.clone())).unwrap();
    let mut c = OptimizerConfig::new(space);
    c.direction = Direction::Minimize;
    let mut min = Optimizer::new(c).unwrap();
    for (x, y) in [(0.1, 1.0), (0.5, 3.0), (0.9, -2.0)] {
        max.tell(&[x], y).unwrap();
        min.tell(&[x], y).unwrap();
    }
    assert!((max.best().unwrap().y - 3.0).abs() < 1e-15);
    assert!((min.best().unwrap().y + 2.0).abs() < 1e-15);
}

/// The points asked of `scale * sum((x - 0.3)^2) + offset` on [0, 1]^2 over 25 evaluations,
/// and the best point. With `along`, each ask is abandoned and `along`'s point is told in its
/// place, so that every ask is made from the points from which `along`'s run made its own.
fn scaled_run(scale: f64, offset: f64, along: Option<&[Vec<f64>]>) -> (Vec<Vec<f64>>, Vec<f64>) {
    let mut c = OptimizerConfig::new(Space::from_bounds(&[(0.0, 1.0), (0.0, 1.0)]).unwrap());
    c.direction = Direction::Minimize;
    c.initial_points = 5;
    c.seed = 3;
    let mut opt = Optimizer::new(c).unwrap();
    let mut points = Vec::new();
    for i in 0..25 {
        let mut x = opt.ask().unwrap();
        points.push(x.clone());
        if let Some(along) = along {
            opt.abandon(&x).unwrap();
            x = along[i].clone();
        }
        let y = scale * x.iter().map(|v| (v - 0.3) * (v - 0.3)).sum::<f64>() + offset;
        opt.tell(&x, y).unwrap();
    }
    (points, opt.best().unwrap().x.clone())
}

/// Results do not depend on the objective's units. Scaling by a power of two is exact in
/// floating point, so from 2^-996 (1.5e-300) to 2^996 (6.7e299) every asked point is the
/// same bit for bit. With any other scale and an offset, each of the 25 asks, made from the
/// unscaled run's points, is the unscaled run's ask to within 1e-4 of the box, and the run
/// left to itself ends as close to the optimum (0.3, 0.3). It used to stay at an initial point
/// for 1e-13 and 1e160, whose standardization hit an absolute floor or overflowed.
///
/// The 1e-4 is rounding: a change of 1e-16 in the standardized targets moves the polished
/// maximum of EI, which is flat near an optimum the GP interpolates. With the noise floor at
/// 1e-10 (issue 11) that moved an ask by 3.7e-5 at most over these 18 runs when this was
/// written; with the floor at 1e-6 by 8.4e-7, and the bound was 1e-5. Each ask is compared from
/// the same points because a run left to itself compounds the moves (5.6e-4 over 25 asks).
#[test]
fn results_do_not_depend_on_the_units_of_y() {
    let (reference, best) = scaled_run(1.0, 0.0, None);
    for k in [-996, -300, -40, 40, 300, 996] {
        let (points, _) = scaled_run(2f64.powi(k), 0.0, None);
        assert_eq!(points, reference, "scale 2^{k}");
    }
    let distance = |x: &[f64]| ((x[0] - 0.3).powi(2) + (x[1] - 0.3).powi(2)).sqrt();
    assert!(distance(&best) < 0.02, "the unscaled run ends {} away", distance(&best));
    for scale in [1e-300, 1e-13, 1e-11, 7.3, 1e160, 1e300] {
        for offset in [0.0, -3.0 * scale, 1e3 * scale] {
            let (points, _) = scaled_run(scale, offset, Some(&reference));
            let deviation = points
                .iter()
                .zip(&reference)
                .flat_map(|(p, q)| p.iter().zip(q).map(|(a, b)| (a - b).abs()))
                .fold(0.0f64, f64::max);
            assert!(
                deviation < 1e-4,
                "scale {scale:e}, offset {offset:e}: an asked point moved by {deviation:e}"
            );
            let (_, best) = scaled_run(scale, offset, None);
            assert!(
                distance(&best) < 0.02,
                "scale {scale:e}, offset {offset:e}: the best point is {} from the optimum",
                distance(&best)
            );
        }
    }
}

/// Constant values, and values near the largest float, are modelled (the GP sees zeros, or
/// values in units of the largest magnitude) instead of aborting the ask.
#[test]
fn constant_and_huge_values_do_not_abort() {
    for value in [5.0, 0.0, -1e308, 1.7e308] {
        let mut c = OptimizerConfig::new(Space::from_bounds(&[(0.0, 1.0), (0.0, 1.0)]).unwrap());
        c.initial_points = 3;
        let mut opt = Optimizer::new(c).unwrap();
        for _ in 0..8 {
            let x = opt.ask().unwrap_or_else(|e| panic!("y = {value:e}: {e}"));
            opt.tell(&x, value).unwrap();
        }
    }
    let wide = Space::from_bounds(&[(-1e308, 1e308)]);
    assert!(wide.unwrap_err().to_string().contains("finite width"));
    // One penalty of the largest float among ordinary values (log2 of it rounds to 1024, and
    // the standardization's unit 2^1024 overflowed: every target was NaN and every later ask
    // failed).
    let mut c = OptimizerConfig::new(Space::from_bounds(&[(0.0, 1.0), (0.0, 1.0)]).unwrap());
    c.direction = Direction::Minimize;
    let mut opt = Optimizer::new(c).unwrap();
    for i in 0..12 {
        let x = [((i * 7) % 12) as f64 / 12.0, ((i * 5) % 12) as f64 / 12.0];
        opt.tell(&x, if i == 5 { f64::MAX } else { x[0] + x[1] }).unwrap();
    }
    for _ in 0..3 {
        let x = opt.ask().unwrap();
        opt.tell(&x, x[0] + x[1]).unwrap();
    }
    assert!(opt.predict(&[vec![0.5, 0.5]]).unwrap()[0].0.is_finite());
}

/// On a flat objective no ask repeats an observation (46 of 60 asks used to re-evaluate the
/// same 4 corners): the design's points and every later one are distinct.
#[test]
fn a_flat_objective_gets_no_repeated_asks() {
    let mut c = OptimizerConfig::new(Space::from_bounds(&[(0.0, 1.0), (0.0, 1.0)]).unwrap());
    c.initial_points = 5;
    let mut opt = Optimizer::new(c).unwrap();
    let mut asked: Vec<Vec<f64>> = Vec::new();
    for _ in 0..40 {
        let x = opt.ask().unwrap();
        let repeated = asked.iter().any(|a| a.iter().zip(&x).all(|(p, q)| (p - q).abs() <= 1e-9));
        assert!(!repeated, "ask {} repeats {x:?}", asked.len());
        opt.tell(&x, 7.0).unwrap();
        asked.push(x);
    }
}

/// While every told value is equal the asks continue the quasi-random design: evenly spread,
/// not in the corners (a GP fitted to equal values is flat and certain, and its acquisition
/// sent 20 of 20 asks within 0.03 of a corner), so a robot that fails everywhere but in a
/// disc of radius 0.1 has it found: in 6 of 6 seeds within 60 evaluations (before: 3 of 6).
#[test]
fn equal_values_are_explored_evenly_until_one_differs() {
    let space = Space::from_bounds(&[(0.0, 1.0), (0.0, 1.0)]).unwrap();
    let mut opt = Optimizer::new(OptimizerConfig::new(space.clone())).unwrap();
    for _ in 0..30 {
        let x = opt.ask().unwrap();
        opt.tell(&x, -100.0).unwrap();
    }
    assert!(opt.all_values_equal());
    let near_an_edge = opt.observations()[10..]
        .iter()
        .filter(|o| o.x.iter().any(|&v| v.min(1.0 - v) < 0.03))
        .count();
    assert!(near_an_edge <= 4, "{near_an_edge} of 20 asks within 0.03 of an edge");
    // The design's sequence goes on: every 2 of the 30 points are apart (R_2 spacing).
    let xs: Vec<&Vec<f64>> = opt.observations().iter().map(|o| &o.x).collect();
    for (i, a) in xs.iter().enumerate() {
        for b in &xs[i + 1..] {
            let d = a.iter().zip(b.iter()).map(|(p, q)| (p - q).powi(2)).sum::<f64>().sqrt();
            assert!(d > 0.05, "{a:?} and {b:?} are {d} apart");
        }
    }
    let disc = |x: &[f64]| {
        if (x[0] - 0.7).powi(2) + (x[1] - 0.35).powi(2) < 0.01 {
            1.0
        } else {
            -100.0
        }
    };
    for seed in 0..6 {
        let mut c = OptimizerConfig::new(space.clone());
        c.seed = seed;
        let mut opt = Optimizer::new(c).unwrap();
        let mut found = false;
        for _ in 0..60 {
            let x = opt.ask().unwrap();
            opt.tell(&x, disc(&x)).unwrap();
            found |= disc(&x) > 0.0;
        }
        assert!(found, "seed {seed}: the disc was not found in 60 evaluations");
        assert!(!opt.all_values_equal());
    }
}

/// Maximizing `s * x0` on [-1, 1]^2 sends no BO ask to the worst edge x0 = -1, at any scale
/// (9 of 20 asks went there for extreme scales, whose standardization failed).
#[test]
fn a_linear_objective_is_climbed_at_any_scale() {
    for scale in [1e-300, 1e-13, 1.0, 1e160, 1e300] {
        let mut c = OptimizerConfig::new(Space::from_bounds(&[(-1.0, 1.0), (-1.0, 1.0)]).unwrap());
        c.initial_points = 10;
        let mut opt = Optimizer::new(c).unwrap();
        let mut worst = 0;
        for i in 0..20 {
            let x = opt.ask().unwrap();
            if i >= 10 && x[0] < -0.99 {
                worst += 1;
            }
            opt.tell(&x, scale * x[0]).unwrap();
        }
        assert_eq!(worst, 0, "scale {scale:e}: {worst} BO asks at the worst edge");
        assert!(opt.best().unwrap().x[0] > 0.99, "scale {scale:e}");
    }
}

/// `refit_growth`: at 200 observations and 0.02 the hyperparameters are refitted after 4 new
/// observations, not before; 0 refits at every ask; out-of-range values are refused.
///
/// A refit is seen by its hyperparameters changing, so the targets are not warped here: with
/// Branin's values warped (lambda 2, a sharp optimum of the Matern 5/2 likelihood) the warm
/// refit's few evaluations find no decrease from its start and return it unchanged.
#[test]
fn hyperparameters_are_refitted_as_the_data_grows() {
    let f = by_name("branin", None).unwrap();
    let mut rng = ibo_core::Rng::seed_from_u64(3);
    let point =
        |rng: &mut ibo_core::Rng| vec![rng.uniform_range(-5.0, 10.0), rng.uniform_range(0.0, 15.0)];
    for (growth, stale_asks) in [(0.02, 3), (0.0, 0)] {
        let mut c = config("branin", 1);
        c.refit_growth = growth;
        c.output_warping = ibo_core::OutputWarping::None;
        let mut opt = Optimizer::new(c).unwrap();
        for _ in 0..200 {
            let x = point(&mut rng);
            opt.tell(&x, f.value(&x)).unwrap();
        }
        opt.ask().unwrap();
        let fitted = opt.hyperparameters().unwrap().clone();
        for i in 1..=4 {
            let x = point(&mut rng);
            opt.tell(&x, f.value(&x)).unwrap();
            opt.ask().unwrap();
            let same = opt.hyperparameters().unwrap() == &fitted;
            assert_eq!(same, i <= stale_asks, "growth {growth}, {i} new observations");
        }
    }
    for bad in [-0.1, 1.0, f64::NAN] {
        let mut c = config("branin", 1);
        c.refit_growth = bad;
        let err = Optimizer::new(c).unwrap_err().to_string();
        assert!(err.contains("refit_growth"), "{err}");
    }
}

/// `recommend` on noisy values: y = -(x - 0.3)^2 + noise (sd 0.05, seeded) at 40 points of
/// [0, 1], plus one lucky draw at x = 0.9 (true value -0.36, told 0.2, above every other told
/// value). The best observation is the lucky draw; the recommendation is a point near the true
/// maximum at 0.3, with a posterior mean below the lucky draw's value. With noiseless values it
/// is the best observation, and before the first fit it is the best observation with its value.
#[test]
fn recommend_is_not_fooled_by_a_lucky_draw() {
    let truth = |x: f64| -(x - 0.3) * (x - 0.3);
    let mut unit = OptimizerConfig::new(Space::from_bounds(&[(0.0, 1.0)]).unwrap());
    unit.initial_points = 5;
    let mut opt = Optimizer::new(unit.clone()).unwrap();
    let mut rng = ibo_core::Rng::seed_from_u64(8);
    for i in 0..40 {
        let x = (i as f64 + 0.5) / 40.0;
        opt.tell(&[x], truth(x) + 0.05 * rng.normal()).unwrap();
    }
    opt.tell(&[0.9], 0.2).unwrap();
    assert!(opt.recommend().is_some());
    let asked = opt.ask().unwrap(); // fits the GP
    opt.abandon(&asked).unwrap();
    assert_eq!(opt.best().unwrap().x, vec![0.9]);
    let r = opt.recommend().unwrap();
    assert!((r.x[0] - 0.3).abs() < 0.1, "recommended {r:?}");
    assert!(r.mean < 0.2 && r.mean > -0.05, "posterior mean {}", r.mean);
    assert_ne!(r.x, vec![0.9]);

    // Noiseless Branin after 30 evaluations: the best observation.
    let mut opt = Optimizer::new(config("branin", 3)).unwrap();
    run(&mut opt, "branin", 30);
    let (best, r) = (opt.best().unwrap().clone(), opt.recommend().unwrap());
    assert_eq!(r.x, best.x);
    assert!((r.mean - best.y).abs() < 1e-6 * (1.0 + best.y.abs()), "{} vs {}", r.mean, best.y);

    // In the initial design there is no model yet.
    let mut opt = Optimizer::new(unit).unwrap();
    opt.tell(&[0.2], 1.0).unwrap();
    opt.tell(&[0.7], 3.0).unwrap();
    let r = opt.recommend().unwrap();
    assert_eq!(
        (r.x, r.mean.to_bits(), r.observed.to_bits()),
        (vec![0.7], 3f64.to_bits(), 3f64.to_bits())
    );
    assert!(Optimizer::new(OptimizerConfig::new(Space::from_bounds(&[(0.0, 1.0)]).unwrap()))
        .unwrap()
        .recommend()
        .is_none());
}

/// With the output warping (the default), the model's predictions map back to the objective's
/// units: at the told points of a skewed objective (Rosenbrock-4, values from about 1 to 1e5)
/// the posterior median is the told value to within 1e-3 of the values' spread, and a
/// minimization's best observed point has the lowest prediction of all told points.
#[test]
fn a_warped_model_predicts_the_told_values() {
    let mut opt = Optimizer::new(config("rosenbrock", 2)).unwrap();
    run(&mut opt, "rosenbrock", 30);
    assert_eq!(opt.config().output_warping, ibo_core::OutputWarping::YeoJohnson);
    let xs: Vec<Vec<f64>> = opt.observations().iter().map(|o| o.x.clone()).collect();
    let ys: Vec<f64> = opt.observations().iter().map(|o| o.y).collect();
    let spread = ys.iter().copied().fold(f64::NEG_INFINITY, f64::max)
        - ys.iter().copied().fold(f64::INFINITY, f64::min);
    assert!(spread > 1e3, "spread {spread}");
    let predicted = opt.predict(&xs).unwrap();
    for ((mean, sd), y) in predicted.iter().zip(&ys) {
        assert!((mean - y).abs() <= 1e-3 * spread, "predicted {mean}, told {y}");
        assert!(sd.is_finite() && *sd >= 0.0, "sd {sd}");
    }
    let best = opt.best().unwrap().y;
    let lowest = predicted.iter().map(|p| p.0).fold(f64::INFINITY, f64::min);
    assert!((lowest - best).abs() <= 1e-3 * spread, "lowest prediction {lowest}, best {best}");
}

/// The reported warping power is the maximum-likelihood power of the told values, standardized
/// and oriented so that larger is better (recomputed here from the definition); Rosenbrock's
/// few huge values are a long tail of bad ones, which a power above 1 compresses. No power is
/// reported before 3 values or without a warping.
#[test]
fn the_warping_power_is_that_of_the_told_values() {
    let mut opt = Optimizer::new(config("rosenbrock", 2)).unwrap();
    run(&mut opt, "rosenbrock", 2);
    assert_eq!(opt.output_warping_power(), None);
    run(&mut opt, "rosenbrock", 20);
    let ys: Vec<f64> = opt.observations().iter().map(|o| o.y).collect();
    let n = ys.len() as f64;
    let mean = ys.iter().sum::<f64>() / n;
    let sd = (ys.iter().map(|y| (y - mean).powi(2)).sum::<f64>() / n).sqrt();
    // Minimization: larger is better after the sign flip.
    let standardized: Vec<f64> = ys.iter().map(|y| -(y - mean) / sd).collect();
    let expected = ibo_core::warp::fit_yeo_johnson(&standardized);
    let power = opt.output_warping_power().expect("20 distinct values are warped");
    assert!((power - expected).abs() < 1e-6, "reported {power}, from the definition {expected}");
    assert!(power > 1.0 && power <= 2.0, "power {power}");
    let mut plain = config("rosenbrock", 2);
    plain.output_warping = ibo_core::OutputWarping::None;
    let mut plain = Optimizer::new(plain).unwrap();
    run(&mut plain, "rosenbrock", 20);
    assert_eq!(plain.output_warping_power(), None);
}

/// A state saved before the output warping existed (no `output_warping` field) loads with
/// none, so a resumed run goes on with the model it started with; a saved warping survives.
#[test]
fn states_keep_their_output_warping() {
    let mut opt = Optimizer::new(config("branin", 4)).unwrap();
    run(&mut opt, "branin", 12);
    let saved = serde_json::to_value(&opt).unwrap();
    assert_eq!(saved["config"]["output_warping"], "yeo-johnson");
    let again: Optimizer = serde_json::from_value(saved.clone()).unwrap();
    assert_eq!(again.config().output_warping, ibo_core::OutputWarping::YeoJohnson);
    let mut old = saved;
    old["config"].as_object_mut().unwrap().remove("output_warping");
    let old: Optimizer = serde_json::from_value(old).unwrap();
    assert_eq!(old.config().output_warping, ibo_core::OutputWarping::None);
}

/// The alternating prior mean asks as the constant mean does at an even count of told and
/// pending points and as the zero mean does (same hyperparameters) at an odd one; in a batch
/// the pending points count, so a batch of two has one ask of each. States saved before the
/// setting load with the zero mean; a saved mean survives.
#[test]
fn the_alternating_mean_takes_turns_and_states_keep_their_mean() {
    let with = |mean: PriorMean| {
        let mut c = config("hartmann6", 7);
        c.fit.prior_mean = mean;
        c
    };
    assert_eq!(
        OptimizerConfig::new(with(PriorMean::Zero).space).fit.prior_mean,
        PriorMean::Alternating
    );
    let mut alternating = Optimizer::new(with(PriorMean::Alternating)).unwrap();
    run(&mut alternating, "hartmann6", 14);
    let f = by_name("hartmann6", None).unwrap();
    for n in [14, 15] {
        // The same history under each mean: replayed from the alternating run's observations.
        let replay = |mean: PriorMean| {
            let mut state = serde_json::to_value(&alternating).unwrap();
            state["config"]["fit"]["prior_mean"] = serde_json::to_value(mean).unwrap();
            let opt: Optimizer = serde_json::from_value(state).unwrap();
            opt
        };
        let (mut a, mut c) = (replay(PriorMean::Alternating), replay(PriorMean::Constant));
        let (xa, xc) = (a.ask().unwrap(), c.ask().unwrap());
        if n % 2 == 0 {
            assert_eq!(xa, xc, "n = {n}: the constant mean's ask");
        } else {
            assert_ne!(xa, xc, "n = {n}: the zero mean's ask, not the constant one's");
        }
        let x = alternating.ask().unwrap();
        alternating.tell(&x, f.value(&x)).unwrap();
    }
    // A batch of two at an even count: the first point is the constant mean's.
    let mut c = {
        let mut state = serde_json::to_value(&alternating).unwrap();
        state["config"]["fit"]["prior_mean"] = serde_json::to_value(PriorMean::Constant).unwrap();
        serde_json::from_value::<Optimizer>(state).unwrap()
    };
    assert_eq!(alternating.observations().len() % 2, 0);
    let batch = alternating.ask_batch(2).unwrap();
    let pair = c.ask_batch(2).unwrap();
    assert_eq!(batch[0], pair[0]);
    assert_ne!(batch[1], pair[1]);

    let saved = serde_json::to_value(&alternating).unwrap();
    assert_eq!(saved["config"]["fit"]["prior_mean"], "alternating");
    let mut old = saved;
    old["config"]["fit"].as_object_mut().unwrap().remove("prior_mean");
    let old: Optimizer = serde_json::from_value(old).unwrap();
    assert_eq!(old.config().fit.prior_mean, PriorMean::Zero);
}

/// `prior_mean_value` is what the predictions revert to far from the data, in the user's
/// units: under the zero mean without a warping it is the average of the told values
/// (standardization's zero), under the fitted constant the prediction at a point far outside
/// the box; none in the initial design.
#[test]
fn the_prior_mean_value_is_what_predictions_revert_to() {
    for mean in [PriorMean::Zero, PriorMean::Constant, PriorMean::Alternating] {
        for warping in [ibo_core::OutputWarping::None, ibo_core::OutputWarping::YeoJohnson] {
            let mut c = config("hartmann6", 3);
            c.fit.prior_mean = mean;
            c.output_warping = warping;
            let mut opt = Optimizer::new(c).unwrap();
            run(&mut opt, "hartmann6", 5);
            assert_eq!(opt.prior_mean_value(), None, "{mean:?}: in the initial design");
            run(&mut opt, "hartmann6", 15);
            let value = opt.prior_mean_value().unwrap();
            let far = opt.predict(&[vec![40.0; 6]]).unwrap()[0].0;
            assert!(
                (value - far).abs() < 1e-6 * (1.0 + far.abs()),
                "{mean:?} {warping:?}: {value} vs {far}"
            );
            let ys: Vec<f64> = opt.observations().iter().map(|o| o.y).collect();
            let average = ys.iter().sum::<f64>() / ys.len() as f64;
            if mean == PriorMean::Zero && warping == ibo_core::OutputWarping::None {
                assert!((value - average).abs() < 1e-9, "{value} vs the average {average}");
            }
            if mean != PriorMean::Zero {
                assert!(
                    (value - average).abs() > 1e-6,
                    "{mean:?}: the constant is fitted, not the average"
                );
            }
        }
    }
}

/// The augmented-EI factor `1 - s_n / sqrt(s^2 + s_n^2)` of Huang, Allen, Notz and Zeng (2006,
/// J. Global Optim. 34), as a logarithm: at `s = s_n = 0.5` it is `1 - 1/sqrt(2) = 0.2928932`,
/// at `s = 3, s_n = 4` it is `1 - 4/5 = 0.2` (both by hand); without noise it is 1; the
/// derivative in `s` agrees with central differences.
#[test]
fn augmented_ei_factor_matches_its_formula_and_derivative() {
    use ibo_core::augmented_ei_factor;
    let (log_f, _) = augmented_ei_factor(0.5, 0.5);
    assert!((log_f.exp() - (1.0 - 0.5f64.sqrt())).abs() < 1e-14, "{}", log_f.exp());
    assert!((augmented_ei_factor(4.0, 3.0).0.exp() - 0.2).abs() < 1e-14);
    assert_eq!(augmented_ei_factor(0.0, 0.3), (0.0, 0.0));
    let at_a_told_point = augmented_ei_factor(0.1, 0.0).0;
    assert!(at_a_told_point.is_infinite() && at_a_told_point < 0.0);
    for (noise, s) in [(0.5, 0.5), (0.01, 0.2), (0.3, 0.02), (1e-3, 1e-3)] {
        let h = 1e-6 * s;
        let numeric =
            (augmented_ei_factor(noise, s + h).0 - augmented_ei_factor(noise, s - h).0) / (2.0 * h);
        let analytic = augmented_ei_factor(noise, s).1;
        assert!(
            (numeric - analytic).abs() <= 1e-6 * analytic.abs().max(1.0),
            "noise {noise}, s {s}: {analytic} against {numeric}"
        );
    }
}

/// On a noisy objective plain log-EI keeps sampling next to its best point (each sample there
/// looks as promising as the last: the incumbent is a posterior mean with the same noise), and
/// augmented EI spreads its asks (4 seeds, 30 asks each).
#[test]
fn augmented_ei_spreads_asks_under_noise() {
    let space = Space::from_bounds(&[(0.0, 1.0), (0.0, 1.0)]).unwrap();
    let f = |x: &[f64]| -((x[0] - 0.3).powi(2) + (x[1] - 0.6).powi(2));
    let crowded = |augmented: bool, seed: u64| {
        let mut c = OptimizerConfig::new(space.clone());
        c.augmented_ei = augmented;
        c.noisy_acquisition = None; // plain log-EI at every ask, against augmented
        c.seed = seed;
        let mut opt = Optimizer::new(c).unwrap();
        let mut noise = ibo_core::Rng::seed_from_u64(seed + 100);
        for _ in 0..40 {
            let x = opt.ask().unwrap();
            opt.tell(&x, f(&x) + 0.05 * noise.normal()).unwrap();
        }
        // Asks within 0.01 of an earlier point.
        let xs: Vec<&Vec<f64>> = opt.observations().iter().map(|o| &o.x).collect();
        (10..xs.len())
            .filter(|&i| {
                xs[..i].iter().any(|p| {
                    p.iter().zip(xs[i]).map(|(a, b)| (a - b).powi(2)).sum::<f64>().sqrt() < 0.01
                })
            })
            .count()
    };
    let plain: usize = (0..4).map(|seed| crowded(false, seed)).sum();
    let augmented: usize = (0..4).map(|seed| crowded(true, seed)).sum();
    // Measured: 26 against 47 of 120 asks.
    assert!(augmented * 3 <= plain * 2, "asks next to earlier ones: {augmented} against {plain}");
}

/// `noisy_acquisition` (UCB by default) replaces log-EI exactly at the asks whose fit gives
/// the noise more than `NOISY_FIT_RATIO` of the signal variance: on the same told values and
/// seed, the default asks what a UCB-only optimizer asks when the values are noisy and what a
/// log-EI-only one asks when they are not. States saved before the setting, an explicit
/// `None` and `augmented_ei` keep log-EI.
#[test]
fn noisy_fits_ask_by_ucb_and_noiseless_ones_by_log_ei() {
    use ibo_core::{Acquisition, NOISY_FIT_RATIO};
    let space = Space::from_bounds(&[(0.0, 1.0), (0.0, 1.0)]).unwrap();
    let f = |x: &[f64]| -((x[0] - 0.3).powi(2) + (x[1] - 0.6).powi(2));
    let told = |sd: f64| {
        let mut noise = ibo_core::Rng::seed_from_u64(5);
        let mut points = ibo_core::Rng::seed_from_u64(6);
        (0..30)
            .map(|_| {
                let x = vec![points.uniform(), points.uniform()];
                let y = f(&x) + sd * noise.normal();
                (x, y)
            })
            .collect::<Vec<_>>()
    };
    let ask = |config: OptimizerConfig, data: &[(Vec<f64>, f64)]| {
        let mut opt = Optimizer::new(config).unwrap();
        for (x, y) in data {
            opt.tell(x, *y).unwrap();
        }
        let x = opt.ask().unwrap();
        let h = opt.hyperparameters().unwrap().clone();
        (x, h.noise_variance / h.signal_variance, opt.current_acquisition())
    };
    let default = OptimizerConfig::new(space.clone());
    let ucb = Acquisition::Ucb { lambda: 2.0 };
    assert_eq!(default.noisy_acquisition, Some(ucb));
    let only = |acquisition: Acquisition| {
        let mut c = default.clone();
        (c.acquisition, c.noisy_acquisition) = (acquisition, None);
        c
    };
    let log_ei = default.acquisition;

    let noisy = told(0.05);
    let (x, ratio, used) = ask(default.clone(), &noisy);
    assert!(ratio > NOISY_FIT_RATIO, "noise / signal variance {ratio}");
    assert_eq!(used, ucb);
    assert_eq!(x, ask(only(ucb), &noisy).0);
    assert_ne!(x, ask(only(log_ei), &noisy).0);
    let mut augmented = default.clone();
    augmented.augmented_ei = true;
    assert_eq!(ask(augmented, &noisy).2, log_ei);

    let clean = told(0.0);
    let (x, ratio, used) = ask(default.clone(), &clean);
    assert!(ratio < NOISY_FIT_RATIO, "noise / signal variance {ratio}");
    assert_eq!(used, log_ei);
    assert_eq!(x, ask(only(log_ei), &clean).0);

    // A state saved before the setting asks by log-EI on the noisy values.
    let mut opt = Optimizer::new(default.clone()).unwrap();
    for (x, y) in &noisy {
        opt.tell(x, *y).unwrap();
    }
    let mut saved = serde_json::to_value(&opt).unwrap();
    saved["config"].as_object_mut().unwrap().remove("noisy_acquisition");
    let mut old: Optimizer = serde_json::from_value(saved).unwrap();
    assert_eq!(old.config().noisy_acquisition, None);
    assert_eq!(old.ask().unwrap(), ask(only(log_ei), &noisy).0);

    let mut bad = default;
    bad.noisy_acquisition = Some(Acquisition::Ucb { lambda: -1.0 });
    let err = Optimizer::new(bad).unwrap_err().to_string();
    assert!(err.contains("noisy_acquisition"), "{err}");
}
