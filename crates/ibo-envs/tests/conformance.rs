//! Every environment passes `ibo_envs::conformance::check` (dm_env's EnvironmentTestMixin
//! checks: seeded determinism, specs, clipping, reward/termination consistency), in each of its
//! configurations that change control flow.

use ibo_envs::conformance::check;
use ibo_envs::{
    CartPole, CartPoleConfig, Environment, Integrator, PandaConfig, PandaReach, Reacher,
    ReacherConfig, ReacherStart, Recordable, TASK_NAMES,
};

fn environments() -> Vec<(String, Box<dyn Recordable>)> {
    let mut out: Vec<(String, Box<dyn Recordable>)> = vec![];
    for integrator in [Integrator::Euler, Integrator::SemiImplicitEuler] {
        let config = CartPoleConfig { integrator, ..CartPoleConfig::default() };
        out.push((format!("cartpole {integrator:?}"), Box::new(CartPole::new(config).unwrap())));
    }
    for end_on_reach in [true, false] {
        let config = ReacherConfig { end_on_reach, ..ReacherConfig::default() };
        out.push((
            format!("reacher random end_on_reach={end_on_reach}"),
            Box::new(Reacher::new(config).unwrap()),
        ));
    }
    let fixed = ReacherConfig {
        start: ReacherStart::Fixed { qpos: [0.0, 0.0], target: [0.1, 0.1] },
        ..ReacherConfig::default()
    };
    out.push(("reacher fixed".into(), Box::new(Reacher::new(fixed).unwrap())));
    out.push(("panda".into(), Box::new(PandaReach::new(PandaConfig::default()).unwrap())));
    let noisy = PandaConfig { start_noise: 0.01, ..PandaConfig::default() };
    out.push(("panda noisy start".into(), Box::new(PandaReach::new(noisy).unwrap())));
    for name in TASK_NAMES {
        out.push((format!("task {name}"), ibo_envs::task(name).unwrap().environment().unwrap()));
    }
    out
}

#[test]
fn every_environment_conforms() {
    for (name, mut env) in environments() {
        for seed in [0, 1, 12345] {
            if let Err(message) = check(env.as_mut(), seed) {
                panic!("{name}, seed {seed}: {message}");
            }
        }
    }
}

/// Different seeds give different start states where the start is random.
#[test]
fn seeds_change_random_starts() {
    let mut cartpole = CartPole::new(CartPoleConfig::default()).unwrap();
    cartpole.reset(1);
    let a = cartpole.state().to_vec();
    cartpole.reset(2);
    let b = cartpole.state();
    assert!(a.iter().zip(b).any(|(x, y)| (x - y).abs() > 1e-9));
    for v in &a {
        assert!(v.abs() <= 0.05);
    }
    let mut reacher = Reacher::new(ReacherConfig::default()).unwrap();
    reacher.reset(1);
    let t1 = reacher.target();
    reacher.reset(2);
    let t2 = reacher.target();
    assert!((t1[0] - t2[0]).abs() + (t1[1] - t2[1]).abs() > 1e-6);
    let r = (t1[0] * t1[0] + t1[1] * t1[1]).sqrt();
    assert!((0.05..=0.2).contains(&r), "target radius {r} outside dm_control's [0.05, 0.2]");
    assert!(reacher.state()[1].abs() <= ibo_envs::reacher::WRIST_LIMIT);
}

/// Reacher clips like MuJoCo's ctrlrange: an action of (5, -inf) moves the arm exactly like
/// (1, -1); the energy cost uses the clipped action (0.1 * sqrt(2) per step).
#[test]
fn reacher_clips_out_of_range_actions() {
    let config = ReacherConfig { end_on_reach: false, ..ReacherConfig::default() };
    let mut a = Reacher::new(config.clone()).unwrap();
    let mut b = Reacher::new(config).unwrap();
    a.reset(3);
    b.reset(3);
    for _ in 0..50 {
        let ra = a.step(&[5.0, f64::NEG_INFINITY]).unwrap();
        let rb = b.step(&[1.0, -1.0]).unwrap();
        assert_eq!(a.state(), b.state());
        assert!((ra.reward - rb.reward).abs() < 1e-15);
        if ra.reward < 0.0 {
            assert!((ra.reward - (-1.0 - 0.1 * 2f64.sqrt())).abs() < 1e-12);
        }
    }
}
