//! The shipped tasks: reference solutions score what their configs claim, bad input gives the
//! documented errors, traces serialize and replay, and every representation drives Reacher and
//! Panda.

use approx::assert_relative_eq;
use ibo_envs::representation::StateBasisConfig;
use ibo_envs::{
    task, DmpConfig, EnvError, EvaluationMode, ProMpConfig, RepresentationConfig, Task, TaskConfig,
    TimeBasisConfig, Trace, TrajectoryOutput, TASK_NAMES,
};

/// x_ref's score was recorded by `examples/find_reference.rs` (`evaluate(x_ref, seed 0)`).
#[test]
fn reference_solutions_score_what_the_configs_claim() {
    for name in TASK_NAMES {
        let task = task(name).unwrap();
        let rollout = task.evaluate(task.x_ref(), task.reference_seed()).unwrap();
        assert_relative_eq!(rollout.episode_return, task.reference_return(), epsilon = 1e-9);
        let fast = task.episode_return(task.x_ref(), task.reference_seed()).unwrap();
        assert_relative_eq!(fast, rollout.episode_return, epsilon = 1e-9);
    }
}

/// The paper's setups: CartPole 15 parameters balancing all 500 steps; Reacher and Panda reach
/// their targets (the episode ends with the +10).
#[test]
fn reference_solutions_solve_their_tasks() {
    let cartpole = task("cartpole").unwrap();
    assert_eq!(cartpole.dimension(), 15);
    for seed in 0..20 {
        let r = cartpole.evaluate(cartpole.x_ref(), seed).unwrap();
        assert_eq!(r.trace.steps.len(), 500, "seed {seed}");
    }
    for name in ["reacher", "panda"] {
        let t = task(name).unwrap();
        let trace = t.evaluate(t.x_ref(), 0).unwrap().trace;
        assert!(trace.terminated, "{name}");
        assert!(trace.steps.last().unwrap().reward > 0.0, "{name} should end on the goal bonus");
    }
}

#[test]
fn cartpole_task_uses_the_documented_basis() {
    let t = task("cartpole").unwrap();
    match &t.config().representation {
        RepresentationConfig::StateBasis(c) => assert_eq!(c, &StateBasisConfig::cartpole()),
        other => panic!("cartpole should use the state basis, has {other:?}"),
    }
}

#[test]
fn bad_input_gives_clear_errors() {
    let t = task("reacher").unwrap();
    match t.evaluate(&[0.0; 3], 0) {
        Err(EnvError::ParameterCount { expected: 10, got: 3, .. }) => {}
        other => panic!("{other:?}"),
    }
    let mut theta = vec![0.0; 10];
    theta[4] = f64::NAN;
    let err = t.evaluate(&theta, 0).unwrap_err();
    assert!(matches!(err, EnvError::NonFiniteParameter { index: 4, .. }));
    assert!(err.to_string().contains("finite"), "{err}");
    let start = serde_json::json!({"qpos": [0.0, 0.0], "qvel": [0.0, 0.0], "target": [0.1, 0.1]});
    let err = t.replay(&start, &[vec![0.0, 0.0, 0.0]]).unwrap_err();
    assert!(matches!(err, EnvError::ActionDimension { expected: 2, got: 3, .. }));
    let err = t.replay(&start, &[vec![0.0, 0.0], vec![f64::NAN, 0.0]]).unwrap_err();
    assert!(matches!(err, EnvError::NanAction { index: 0, step: 1 }), "{err:?}");
    let err = t.replay(&serde_json::json!({"qpos": [0.0]}), &[]).unwrap_err();
    assert!(err.to_string().contains("qpos"), "{err}");
    let err = task("pendulum").unwrap_err();
    assert!(err.to_string().contains("cartpole, reacher, panda"), "{err}");
}

/// A trace survives JSON, and replaying its start state with its applied actions reproduces it.
#[test]
fn traces_serialize_and_replay() {
    for name in TASK_NAMES {
        let t = task(name).unwrap();
        let trace = t.evaluate(t.x_ref(), 7).unwrap().trace;
        let json = serde_json::to_string(&trace).unwrap();
        let back: Trace = serde_json::from_str(&json).unwrap();
        assert_eq!(back.steps.len(), trace.steps.len());
        let actions: Vec<Vec<f64>> = trace.steps.iter().map(|s| s.action.clone()).collect();
        let replayed = t.replay(&trace.start_state, &actions).unwrap();
        assert_eq!(replayed.steps, trace.steps, "{name}");
        assert_relative_eq!(replayed.episode_return, trace.episode_return);
        let rewards: f64 = trace.steps.iter().map(|s| s.reward).sum();
        assert_relative_eq!(rewards, trace.episode_return, epsilon = 1e-9);
        if !name.starts_with("cartpole") {
            assert!(trace.steps.iter().all(|s| s.effector.is_some()));
        }
    }
}

/// Mean over K episodes: J is the mean of the K returns; the trace is the first episode's.
#[test]
fn mean_of_episodes_mode() {
    let mut config = task("cartpole").unwrap().config().clone();
    config.evaluation = EvaluationMode::MeanOfEpisodes { episodes: 5 };
    let t = Task::new(config.clone()).unwrap();
    let theta = vec![0.1; 15];
    let r = t.evaluate(&theta, 3).unwrap();
    assert_eq!(r.episode_returns.len(), 5);
    assert_relative_eq!(r.episode_return, r.episode_returns.iter().sum::<f64>() / 5.0);
    assert_relative_eq!(r.episode_returns[0], r.trace.episode_return);
    assert_relative_eq!(t.episode_return(&theta, 3).unwrap(), r.episode_return);
    config.evaluation = EvaluationMode::MeanOfEpisodes { episodes: 0 };
    assert!(Task::new(config).is_err());
}

fn with_representation(name: &str, representation: RepresentationConfig, n: usize) -> Task {
    let mut config: TaskConfig = task(name).unwrap().config().clone();
    config.representation = representation;
    config.bounds = (0..n)
        .map(|i| ibo_envs::ParameterBound { name: format!("p{i}"), lower: -100.0, upper: 100.0 })
        .collect();
    config.reference.parameters = vec![0.0; n];
    Task::new(config).unwrap()
}

/// A DMP with zero forcing on Panda drives straight from start to goal, so it enters the
/// exclusion zone on the way: the episode ends with -1 - 100 on that step.
#[test]
fn dmp_drives_panda_and_reacher() {
    let dmp = DmpConfig {
        bases_per_dimension: 4,
        duration: 1.0,
        start: vec![0.3, -0.3],
        goal: vec![0.3, 0.3],
        output: TrajectoryOutput::Velocity,
        alpha_z: 25.0,
        alpha_x: 25.0 / 3.0,
        weight_scale: 1.0,
    };
    let panda = with_representation("panda", RepresentationConfig::Dmp(dmp.clone()), 8);
    assert_eq!(panda.representation().parameter_count(), 8);
    let trace = panda.evaluate(&[0.0; 8], 0).unwrap().trace;
    assert!(trace.terminated);
    assert_relative_eq!(trace.steps.last().unwrap().reward, -101.0);
    // Forcing pushes the x axis out of the zone's way: a different, finite return.
    let detour = panda.evaluate(&[60.0, 60.0, 0.0, -60.0, 0.0, 0.0, 0.0, 0.0], 0).unwrap();
    assert!(detour.episode_return.is_finite());

    let reacher_dmp = DmpConfig {
        start: vec![0.0, 0.0],
        goal: vec![0.0, 0.0],
        output: TrajectoryOutput::Position,
        ..dmp
    };
    let reacher = with_representation("reacher", RepresentationConfig::Dmp(reacher_dmp), 8);
    let r = reacher.evaluate(&[50.0, 20.0, 0.0, -20.0, 30.0, 0.0, 0.0, 0.0], 0).unwrap();
    assert!(r.trace.steps.iter().any(|s| s.action[0].abs() > 0.05));
}

/// A ProMP in velocity mode moves the Panda by y(1) - y(0) per axis: weights rising linearly
/// by 0.3 m in x and staying flat in y move it about 0.3 m in x (the limiter only delays it).
#[test]
fn promp_drives_panda_and_reacher() {
    let promp = ProMpConfig {
        bases_per_dimension: 4,
        width: 0.5,
        duration: 1.0,
        output: TrajectoryOutput::Velocity,
    };
    let mut config = task("panda").unwrap().config().clone();
    if let ibo_envs::EnvironmentConfig::Panda(p) = &mut config.environment {
        p.zone_side = 0.0;
    }
    config.representation = RepresentationConfig::ProMp(promp.clone());
    config.bounds.truncate(8);
    config.reference.parameters = vec![0.0; 8];
    let panda = Task::new(config).unwrap();
    let theta = [0.0, 0.1, 0.2, 0.3, 0.0, 0.0, 0.0, 0.0];
    let trace = panda.evaluate(&theta, 0).unwrap().trace;
    let end = trace.steps.last().unwrap().effector.unwrap();
    let expected_dx = {
        let basis = ibo_envs::representation::PhaseBasis::new(4, 0.5).unwrap();
        let (mut a, mut b) = (vec![0.0; 4], vec![0.0; 4]);
        basis.values(0.0, &mut a);
        basis.values(1.0, &mut b);
        (0..4).map(|i| theta[i] * (b[i] - a[i])).sum::<f64>()
    };
    assert!((end[0] - 0.3 - expected_dx).abs() < 2e-3, "{end:?} vs dx {expected_dx}");
    assert!((end[1] + 0.3).abs() < 1e-9);

    let reacher_promp = ProMpConfig { output: TrajectoryOutput::Position, ..promp };
    let reacher = with_representation("reacher", RepresentationConfig::ProMp(reacher_promp), 8);
    let r = reacher.evaluate(&[0.5; 8], 0).unwrap();
    assert!(r.trace.steps.iter().all(|s| (s.action[0] - 0.5).abs() < 1e-12));
}

#[test]
fn time_basis_parameter_count_follows_config() {
    let tb = TimeBasisConfig { bases_per_dimension: 7, width: 0.5, duration: 1.0 };
    let t = with_representation("panda", RepresentationConfig::TimeBasis(tb), 14);
    assert_eq!(t.representation().parameter_count(), 14);
    assert_eq!(t.representation().parameter_names()[7], "velocity_y w0");
}

/// Tasks can be shared across threads (web server, parallel runs).
#[test]
fn tasks_are_send_and_sync() {
    fn assert_send_sync<T: Send + Sync>() {}
    assert_send_sync::<Task>();
}
