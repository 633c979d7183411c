//! Good CartPole policies exist within the bounds of the 15-parameter Gaussian-basis policy:
//! plain random search (theta uniform in the bounds, one seeded episode each) finds a policy
//! that balances for all 500 steps within 1000 episodes.

use ibo_core::Rng;

#[test]
fn random_search_finds_a_500_step_balancer_within_1000_episodes() {
    let task = ibo_envs::task("cartpole").unwrap();
    let bounds = task.parameter_bounds();
    let mut rng = Rng::seed_from_u64(1);
    let mut balancers = 0;
    let mut first = None;
    for episode in 0..1000u64 {
        let theta: Vec<f64> =
            bounds.iter().map(|(_, lo, hi)| rng.uniform_range(*lo, *hi)).collect();
        let rollout = task.evaluate(&theta, episode).unwrap();
        if rollout.episode_return >= 500.0 {
            assert_eq!(rollout.trace.steps.len(), 500);
            assert!(!rollout.trace.terminated);
            balancers += 1;
            first.get_or_insert(episode);
        }
    }
    eprintln!(
        "{balancers} of 1000 random policies balanced for 500 steps; first at episode {first:?}"
    );
    assert!(first.is_some(), "no 500-step balancer in 1000 random episodes");
}
