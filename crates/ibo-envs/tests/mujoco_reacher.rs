//! Reacher against MuJoCo.
//!
//! Expected values: `tests/fixtures/reacher_mujoco.json`, recorded with mujoco 4.0.1 and
//! dm_control 1.0.52 (`suite.load("reacher", "hard")`) by
//! `tools/reference/envs/reacher_fixture.py`: explicit qpos/qvel/target, action sequences that
//! hold the wrist on its limit and that leave the control range.

use ibo_envs::{Environment, Reacher, ReacherConfig, Recordable};
use serde_json::{json, Value};

fn floats(v: &Value) -> Vec<f64> {
    v.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect()
}

#[test]
fn matches_mujoco_joint_angles_to_1e_9() {
    let fixture: Value =
        serde_json::from_str(include_str!("fixtures/reacher_mujoco.json")).unwrap();
    let cases = fixture["cases"].as_array().unwrap();
    assert_eq!(cases.len(), 5);
    let mut steps_on_limit = 0;
    let mut worst: f64 = 0.0;
    for case in cases {
        let name = case["name"].as_str().unwrap();
        // Run to the time limit with dm_control's per-step in-target flag: no early end.
        let mut env =
            Reacher::new(ReacherConfig { end_on_reach: false, ..ReacherConfig::default() })
                .unwrap();
        env.reset_to(&json!({
            "qpos": case["start_qpos"],
            "qvel": case["start_qvel"],
            "target": case["target"],
        }))
        .unwrap();
        let qpos = case["qpos"].as_array().unwrap();
        let qvel = case["qvel"].as_array().unwrap();
        let finger = case["finger"].as_array().unwrap();
        let reached = case["reached"].as_array().unwrap();
        for (k, action) in case["actions"].as_array().unwrap().iter().enumerate() {
            let ts = env.step(&floats(action)).unwrap();
            let state = env.state();
            for (j, want) in floats(&qpos[k]).into_iter().enumerate() {
                let error = (state[j] - want).abs();
                worst = worst.max(error);
                assert!(error <= 1e-9, "{name} step {k} joint {j}: {} vs {want}", state[j]);
            }
            for (j, want) in floats(&qvel[k]).into_iter().enumerate() {
                assert!((state[2 + j] - want).abs() <= 1e-7, "{name} step {k} velocity {j}");
            }
            let tip = env.effector_position().unwrap();
            for (j, want) in floats(&finger[k]).into_iter().enumerate() {
                assert!((tip[j] - want).abs() <= 1e-9, "{name} step {k} finger {j}");
            }
            // +10 exactly when dm_control's reward says the target is reached.
            let in_target = ts.reward > 0.0;
            assert_eq!(in_target, reached[k].as_bool().unwrap(), "{name} step {k}");
        }
        steps_on_limit += case["steps_beyond_wrist_limit"].as_u64().unwrap();
    }
    assert!(steps_on_limit > 500, "the fixture must exercise the wrist limit");
    eprintln!("largest joint-angle error: {worst:e} rad");
}
