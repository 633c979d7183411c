//! CartPole against Gymnasium CartPole-v1.
//!
//! Expected values: `tests/fixtures/cartpole_gymnasium.json`, recorded with gymnasium 1.4.0 and
//! numpy 2.4.6 by `tools/reference/envs/cartpole_fixture.py` (both integrators; cases that
//! terminate and one that runs to the 500-step limit).

use ibo_envs::{CartPole, CartPoleConfig, Environment, Integrator, Recordable, StepType};
use serde_json::{json, Value};

fn fixture() -> Value {
    serde_json::from_str(include_str!("fixtures/cartpole_gymnasium.json")).unwrap()
}

fn floats(v: &Value) -> Vec<f64> {
    v.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect()
}

#[test]
fn matches_gymnasium_to_1e_12() {
    let fixture = fixture();
    let cases = fixture["cases"].as_array().unwrap();
    assert_eq!(cases.len(), 8);
    let (mut terminated_cases, mut truncated_cases) = (0, 0);
    for case in cases {
        let integrator = match case["integrator"].as_str().unwrap() {
            "euler" => Integrator::Euler,
            "semi-implicit euler" => Integrator::SemiImplicitEuler,
            other => panic!("unknown integrator {other}"),
        };
        let name = format!("{} / {}", case["integrator"], case["name"]);
        let mut env =
            CartPole::new(CartPoleConfig { integrator, ..CartPoleConfig::default() }).unwrap();
        env.reset_to(&json!({ "state": case["start_state"] })).unwrap();
        let actions = case["actions"].as_array().unwrap();
        let states = case["states"].as_array().unwrap();
        let rewards = floats(&case["rewards"]);
        assert_eq!(actions.len(), states.len());
        let mut last = None;
        for (k, (action, expected)) in actions.iter().zip(states).enumerate() {
            let ts = env.step(&[action.as_f64().unwrap()]).unwrap();
            for (got, want) in env.state().iter().zip(floats(expected)) {
                assert!((got - want).abs() <= 1e-12, "{name} step {k}: {got} vs {want}");
            }
            assert!((ts.reward - rewards[k]).abs() < 1e-15);
            last = Some(ts);
        }
        let last = last.unwrap();
        assert_eq!(
            last.step_type,
            StepType::Last,
            "{name}: the episode should end where Gymnasium's did"
        );
        let terminated = case["terminated"].as_bool().unwrap();
        let truncated = case["truncated"].as_bool().unwrap();
        assert_eq!(last.discount < 0.5, terminated, "{name}");
        terminated_cases += usize::from(terminated);
        truncated_cases += usize::from(truncated);
        if truncated {
            assert_eq!(env.steps_taken(), 500);
        }
    }
    assert_eq!((terminated_cases, truncated_cases), (6, 2));
}
