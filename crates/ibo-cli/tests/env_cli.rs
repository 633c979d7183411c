//! `ibo env` end to end: one episode from parameters, the trace as JSON, a replay of actions
//! from a given start state, and its errors.

use std::process::Command;

fn ibo(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_ibo")).args(args).output().unwrap()
}

fn json(out: &std::process::Output) -> serde_json::Value {
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).unwrap()
}

/// The shipped CartPole reference policy balances for all 500 steps (+1 per step), and the
/// trace has one entry per step with state, applied action and reward.
#[test]
fn reference_policy_episode_and_trace() {
    let v = json(&ibo(&["env", "cartpole", "--reference", "--seed", "0", "--json"]));
    assert!((v["return"].as_f64().unwrap() - 500.0).abs() < 1e-12);
    let steps = v["trace"]["steps"].as_array().unwrap();
    assert_eq!(steps.len(), 500);
    for key in ["state", "action", "reward"] {
        assert!(steps[0].get(key).is_some(), "trace step lacks {key}");
    }
    let sum: f64 = steps.iter().map(|s| s["reward"].as_f64().unwrap()).sum();
    assert!((sum - 500.0).abs() < 1e-12);
}

/// Parameters from a file give the same return as --reference with the same values, and the
/// same seed gives the same episode.
#[test]
fn params_file_and_determinism() {
    let reference = json(&ibo(&["env", "reacher", "--reference", "--json"]));
    let dir = std::env::temp_dir().join(format!("ibo-env-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("params.json");
    std::fs::write(&file, reference["parameters"].to_string()).unwrap();
    let from_file = json(&ibo(&["env", "reacher", "--params", file.to_str().unwrap(), "--json"]));
    assert_eq!(reference["return"], from_file["return"]);
    let a = json(&ibo(&["env", "cartpole", "--random", "--seed", "4", "--json"]));
    let b = json(&ibo(&["env", "cartpole", "--random", "--seed", "4", "--json"]));
    assert_eq!(a, b);
}

/// A replay of an action sequence from a given Reacher start state: the trace has one step per
/// action, actions outside [-1, 1] are applied clipped, and fingertip positions are reported.
#[test]
fn replay_actions_from_a_start_state() {
    let dir = std::env::temp_dir().join(format!("ibo-env-replay-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let actions = dir.join("actions.json");
    std::fs::write(&actions, "[[2.0, -3.0], [0.5, 0.5], [0.0, 1.0]]").unwrap();
    let state = dir.join("state.json");
    std::fs::write(&state, r#"{"qpos": [0.3, -0.2], "qvel": [0.0, 0.0], "target": [0.1, 0.1]}"#)
        .unwrap();
    let trace = json(&ibo(&[
        "env",
        "reacher",
        "--actions",
        actions.to_str().unwrap(),
        "--state",
        state.to_str().unwrap(),
        "--json",
    ]));
    let steps = trace["steps"].as_array().unwrap();
    assert_eq!(steps.len(), 3);
    let applied: Vec<f64> =
        steps[0]["action"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
    assert_eq!(applied, vec![1.0, -1.0]);
    assert!(steps[0]["effector"].is_array());
}

/// Unknown tasks, wrong parameter counts and malformed files are errors with a message.
#[test]
fn env_errors() {
    let out = ibo(&["env", "pendulum", "--random"]);
    assert!(!out.status.success());
    let dir = std::env::temp_dir().join(format!("ibo-env-err-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("short.json");
    std::fs::write(&file, "[0.1, 0.2]").unwrap();
    let out = ibo(&["env", "cartpole", "--params", file.to_str().unwrap()]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("15"));
    std::fs::write(&file, "not json").unwrap();
    let out = ibo(&["env", "cartpole", "--params", file.to_str().unwrap()]);
    assert!(String::from_utf8_lossy(&out.stderr).contains("not valid JSON"));
    let out = ibo(&["env", "cartpole"]);
    assert!(String::from_utf8_lossy(&out.stderr).contains("--params"));
}
