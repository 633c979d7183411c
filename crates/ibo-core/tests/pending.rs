//! Several evaluations in flight (issue 15): pending points, batches, tells in any order,
//! abandoned points, and pending points in the saved state.

use ibo_core::functions::by_name;
use ibo_core::optimizer::PENDING_SEPARATION;
use ibo_core::{Direction, Optimizer, OptimizerConfig, PendingFantasy, Space};

fn branin_optimizer(seed: u64, fantasy: PendingFantasy) -> (Optimizer, impl Fn(&[f64]) -> f64) {
    let f = by_name("branin", None).unwrap();
    let mut config = OptimizerConfig::new(Space::from_bounds(&f.bounds()).unwrap());
    config.direction = Direction::Minimize;
    config.seed = seed;
    config.pending_fantasy = fantasy;
    (Optimizer::new(config).unwrap(), move |x: &[f64]| f.value(x))
}

fn unit_distance(space: &Space, a: &[f64], b: &[f64]) -> f64 {
    let (a, b) = (space.to_unit(a), space.to_unit(b));
    a.iter().zip(&b).map(|(x, y)| (x - y).powi(2)).sum::<f64>().sqrt()
}

#[test]
fn a_batch_is_distinct_and_results_may_arrive_in_any_order() {
    for fantasy in [PendingFantasy::Believer, PendingFantasy::LiarWorst, PendingFantasy::LiarMean] {
        let (mut opt, f) = branin_optimizer(3, fantasy);
        let mut round = 0;
        while opt.observations().len() < 40 {
            let batch = opt.ask_batch(4).unwrap();
            assert_eq!(opt.pending().len(), 4);
            for (i, a) in batch.iter().enumerate() {
                for b in &batch[i + 1..] {
                    let gap = unit_distance(opt.space(), a, b);
                    assert!(
                        gap >= PENDING_SEPARATION,
                        "{fantasy:?} round {round}: two points {gap} apart"
                    );
                }
            }
            // Told last first, then the rest: every tell clears its own pending point.
            let order = [3, 0, 2, 1];
            for &i in &order {
                opt.tell(&batch[i], f(&batch[i])).unwrap();
            }
            assert!(opt.pending().is_empty());
            round += 1;
        }
        let best = opt.best().unwrap().y;
        // Branin's minimum is 0.397887 (Dixon and Szego 1978). 40 evaluations in batches of 4
        // come within 0.05 of it with the default fantasy; the liars explore more and are only
        // held to 0.25 (the best of 40 uniform points is a median 0.78 above it, 200 draws).
        let slack = if fantasy == PendingFantasy::Believer { 0.05 } else { 0.25 };
        assert!(best < 0.397887 + slack, "{fantasy:?}: best {best}");
    }
}

#[test]
fn the_design_is_not_stretched_by_workers_and_pending_points_are_avoided() {
    let (mut opt, f) = branin_optimizer(1, PendingFantasy::Believer);
    let design = opt.ask_batch(8).unwrap();
    assert!(opt.in_initial_design());
    for x in &design[..6] {
        opt.tell(x, f(x)).unwrap();
    }
    // 6 told and 2 pending: 2 more design points fill the 10.
    let more = opt.ask_batch(2).unwrap();
    assert!(!opt.in_initial_design(), "6 told + 4 pending fill a design of 10");
    let bo = opt.ask().unwrap();
    for p in design[6..].iter().chain(&more) {
        assert!(unit_distance(opt.space(), p, &bo) > 1e-6, "asked a pending point again");
    }
    assert_eq!(opt.pending().len(), 5);
}

#[test]
fn abandoned_points_are_forgotten_and_unknown_ones_refused() {
    let (mut opt, f) = branin_optimizer(2, PendingFantasy::Believer);
    for _ in 0..10 {
        let x = opt.ask().unwrap();
        opt.tell(&x, f(&x)).unwrap();
    }
    let a = opt.ask().unwrap();
    let b = opt.ask().unwrap();
    opt.abandon(&a).unwrap();
    assert_eq!(opt.pending(), std::slice::from_ref(&b));
    let err = opt.abandon(&a).unwrap_err().to_string();
    assert!(err.contains("not pending"), "{err}");
    assert_eq!(opt.pending().len(), 1, "a refused abandon changes nothing");
    // A told point that was never asked leaves the pending ones alone.
    opt.tell(&[0.0, 0.0], f(&[0.0, 0.0])).unwrap();
    assert_eq!(opt.pending().len(), 1);
}

#[test]
fn pending_points_survive_a_save_and_the_next_ask_is_the_same() {
    let (mut opt, f) = branin_optimizer(4, PendingFantasy::Believer);
    for _ in 0..12 {
        let x = opt.ask().unwrap();
        opt.tell(&x, f(&x)).unwrap();
    }
    let in_flight = opt.ask_batch(3).unwrap();
    let saved = serde_json::to_string(&opt).unwrap();
    let mut restored: Optimizer = serde_json::from_str(&saved).unwrap();
    assert_eq!(restored.pending(), in_flight.as_slice());
    assert_eq!(restored.ask().unwrap(), opt.ask().unwrap());
    // A state without pending points keeps its old shape (no `pending` key).
    let (fresh, _) = branin_optimizer(4, PendingFantasy::Believer);
    assert!(!serde_json::to_string(&fresh).unwrap().contains("pending\":["));
    // A pending point outside the space is a corrupt state, refused.
    let mut state: serde_json::Value = serde_json::from_str(&saved).unwrap();
    state["pending"][0] = serde_json::json!([100.0, 100.0]);
    assert!(serde_json::from_value::<Optimizer>(state).is_err());
}

#[test]
fn an_empty_batch_changes_nothing_and_an_abandoned_batch_leaves_no_pending_point() {
    let (mut opt, f) = branin_optimizer(5, PendingFantasy::LiarWorst);
    for _ in 0..10 {
        let x = opt.ask().unwrap();
        opt.tell(&x, f(&x)).unwrap();
    }
    let before = serde_json::to_string(&opt).unwrap();
    assert!(opt.ask_batch(0).unwrap().is_empty());
    assert_eq!(serde_json::to_string(&opt).unwrap(), before);
    let batch = opt.ask_batch(2).unwrap();
    for x in &batch {
        opt.abandon(x).unwrap();
    }
    assert!(opt.pending().is_empty());
}

/// A point told as a float32 cast or rounded to 6 decimals of the asked one is that point's
/// result: it is no longer pending and the told x is recorded. One told 1e-4 of the range
/// away (clipped, coarsely rounded) leaves the asked one pending. On Branin's box ([-5, 10] x
/// [0, 15]), at 1e-9 every float32 cast stayed pending.
#[test]
fn a_point_told_as_float32_or_rounded_is_the_asked_one() {
    let (mut opt, f) = branin_optimizer(6, PendingFantasy::Believer);
    let mut differing = 0;
    for round in 0..20 {
        let x = opt.ask().unwrap();
        let told: Vec<f64> = if round % 2 == 0 {
            x.iter().map(|&v| f64::from(v as f32)).collect()
        } else {
            x.iter().map(|&v| (v * 1e6).round() / 1e6).collect()
        };
        differing += usize::from(told != x); // an ask on a bound is a round number
        opt.tell(&told, f(&told)).unwrap();
        assert!(opt.pending().is_empty(), "round {round}: {x:?} told as {told:?} stays pending");
        assert_eq!(opt.observations().last().unwrap().x, told);
    }
    assert!(differing >= 15, "only {differing} of 20 told points differ from the asked ones");
    let x = opt.ask().unwrap();
    let off = [x[0] + 15.0 * 1e-4, x[1]];
    opt.tell(&off, f(&off)).unwrap();
    assert_eq!(opt.pending(), [x]);
}
