//! `ibo optimize --env ros2` end to end, with the environment in another process that it
//! reaches only over DDS: `ibo ros2 env` (also crashing and restarting mid-session), and a
//! Python robot on Eclipse Cyclone DDS (tools/ros2/cyclone_robot.py), an independent DDS
//! implementation that ROS2 ships. Each test re-executes itself inside a private network
//! namespace of its own (`ibo_ros2::network::run_test_isolated`).
//!
//! Run with `cargo test -p ibo-cli --features ros2 --test ros2` (scripts/ros2-test.sh, which
//! also installs the pinned `cyclonedds` for the interop test).
#![cfg(feature = "ros2")]

use ibo_ros2::network::run_test_isolated;
use serde_json::Value;
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

fn ibo() -> Command {
    Command::new(env!("CARGO_BIN_EXE_ibo"))
}

/// `ibo optimize --env ros2 ...args --json` in the background.
fn optimizer(namespace: &str, args: &[&str]) -> Child {
    ibo()
        .args(["optimize", "--env", "ros2", "--namespace", namespace, "--json"])
        .args(["--candidates", "128", "--seed", "2", "--episode-timeout", "30"])
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

fn environment_node(namespace: &str, args: &[&str]) -> Child {
    ibo()
        .args(["ros2", "env", "--env", "cartpole", "--namespace", namespace])
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// Waits for `child` (killing it after `limit`) and returns its output.
fn finish(mut child: Child, limit: Duration, what: &str) -> Output {
    let start = Instant::now();
    while child.try_wait().unwrap().is_none() {
        if start.elapsed() > limit {
            child.kill().unwrap();
            let output = child.wait_with_output().unwrap();
            panic!(
                "{what} did not finish in {limit:?}\n--- stdout\n{}\n--- stderr\n{}",
                String::from_utf8_lossy(&output.stdout),
                String::from_utf8_lossy(&output.stderr)
            );
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    child.wait_with_output().unwrap()
}

fn json_lines(output: &Output) -> Vec<Value> {
    String::from_utf8_lossy(&output.stdout)
        .lines()
        .map(|line| serde_json::from_str(line).unwrap())
        .collect()
}

fn numbers(value: &Value) -> Vec<f64> {
    value.as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect()
}

/// Every evaluation line of the optimizer: `budget` of them, iterations 1..=budget once
/// each, and `y` is exactly what `expected(x)` computes here (a float64 crosses DDS
/// unchanged), so no return was attributed to another episode's parameters.
fn check_evaluations(lines: &[Value], budget: usize, expected: impl Fn(&[f64]) -> f64) {
    assert_eq!(lines.len(), budget + 1, "{lines:?}");
    for (i, line) in lines[..budget].iter().enumerate() {
        assert_eq!(line["iteration"], i + 1);
        let x = numbers(&line["x"]);
        let y = line["y"].as_f64().unwrap();
        assert_eq!(y.to_bits(), expected(&x).to_bits(), "iteration {}: x {x:?}", i + 1);
    }
    assert_eq!(lines[budget]["summary"], true);
}

fn cartpole_return(x: &[f64]) -> f64 {
    let task = ibo_envs::task("cartpole").unwrap();
    task.evaluate(x, task.reference_seed()).unwrap().episode_return
}

fn stdout_lines_with(output: &Output, needle: &str) -> usize {
    String::from_utf8_lossy(&output.stdout).lines().filter(|l| l.contains(needle)).count()
}

/// Two processes, one session: 8 episodes of CartPole, each run once by the node.
#[test]
fn optimizer_and_environment_node_talk_over_dds() {
    if !run_test_isolated("optimizer_and_environment_node_talk_over_dds") {
        return;
    }
    let optimizer = optimizer("/e2e", &["--ros2-task", "cartpole", "--budget", "8", "--init", "4"]);
    let node = environment_node("/e2e", &["--episodes", "8"]);
    let out = finish(optimizer, Duration::from_secs(120), "ibo optimize");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    check_evaluations(&json_lines(&out), 8, cartpole_return);
    let node_out = finish(node, Duration::from_secs(30), "ibo ros2 env");
    assert!(node_out.status.success(), "{}", String::from_utf8_lossy(&node_out.stderr));
    assert_eq!(stdout_lines_with(&node_out, ": return "), 8);
}

/// The node dies after 3 episodes with the 4th open; a new node starts. The optimizer sends
/// the open episode again when the new node subscribes (the resend interval, 600 s, never
/// fires), the session completes with 9 evaluations, each recorded once and with its own
/// return, and the two nodes ran 3 + 6 episodes.
#[test]
fn a_crashed_environment_node_is_replaced_mid_session() {
    if !run_test_isolated("a_crashed_environment_node_is_replaced_mid_session") {
        return;
    }
    let args = ["--ros2-task", "cartpole", "--budget", "9", "--init", "4"];
    let optimizer = optimizer("/restart", &[&args[..], &["--resend-interval", "600"]].concat());
    let first = environment_node("/restart", &["--crash-after", "3"]);
    let first_out = finish(first, Duration::from_secs(60), "the first ibo ros2 env");
    assert_eq!(first_out.status.code(), Some(3), "{}", String::from_utf8_lossy(&first_out.stderr));
    assert_eq!(stdout_lines_with(&first_out, ": return "), 3);
    let second = environment_node("/restart", &["--episodes", "6"]);
    let out = finish(optimizer, Duration::from_secs(120), "ibo optimize");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    check_evaluations(&json_lines(&out), 9, cartpole_return);
    assert!(stderr.contains("(re)joined; sent episode"), "{stderr}");
    let second_out = finish(second, Duration::from_secs(30), "the second ibo ros2 env");
    assert!(second_out.status.success());
    assert_eq!(stdout_lines_with(&second_out, ": return "), 6);
}

/// Two identified nodes (`--name a`, `--name b`) and `--workers 2`: episodes run on both at
/// once. Node a dies with its 4th episode open (`--crash-after 3`: it takes the parameters and
/// exits without a reply, and its announces stop). After `--node-timeout` (2 s) the optimizer
/// counts a as gone and hands the episode to b, which runs every later one. The session ends
/// with its 12 evaluations, each recorded once with its own return, and a and b ran 3 + 9.
#[test]
fn two_identified_nodes_share_a_session_and_one_dies_mid_episode() {
    if !run_test_isolated("two_identified_nodes_share_a_session_and_one_dies_mid_episode") {
        return;
    }
    let args = ["--ros2-task", "cartpole", "--budget", "12", "--init", "4", "--workers", "2"];
    let optimizer = optimizer("/pair", &[&args[..], &["--node-timeout", "2"]].concat());
    let a = environment_node("/pair", &["--name", "a", "--crash-after", "3"]);
    let b = environment_node("/pair", &["--name", "b", "--episodes", "9"]);
    let a_out = finish(a, Duration::from_secs(60), "ibo ros2 env --name a");
    assert_eq!(a_out.status.code(), Some(3), "{}", String::from_utf8_lossy(&a_out.stderr));
    assert_eq!(stdout_lines_with(&a_out, ": return "), 3);
    let out = finish(optimizer, Duration::from_secs(120), "ibo optimize --workers 2");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    check_evaluations(&json_lines(&out), 12, cartpole_return);
    for needle in [
        "environment node a joined",
        "environment node b joined",
        "environment node a is gone (no announce for 2s) with episode",
        "it is handed out once more",
    ] {
        assert!(stderr.contains(needle), "{needle}: {stderr}");
    }
    assert!(!stderr.contains("abandoned"), "{stderr}");
    let b_out = finish(b, Duration::from_secs(30), "ibo ros2 env --name b");
    assert!(b_out.status.success(), "{}", String::from_utf8_lossy(&b_out.stderr));
    assert_eq!(stdout_lines_with(&b_out, ": return "), 9);
}

/// A node name that cannot be part of a topic name is refused before DDS starts, saying why.
#[test]
fn a_bad_node_name_is_refused() {
    if !run_test_isolated("a_bad_node_name_is_refused") {
        return;
    }
    let out =
        ibo().args(["ros2", "env", "--env", "cartpole", "--name", "robot-1"]).output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(stderr.contains("invalid environment node name \"robot-1\""), "{stderr}");
}

/// The reference objective of tools/ros2/cyclone_robot.py, in the same operation order.
fn robot_objective(x: &[f64]) -> f64 {
    let target = [0.3, -0.2];
    let mut total = 0.0;
    for (i, value) in x.iter().enumerate() {
        let delta = value - target.get(i).copied().unwrap_or(0.0);
        total += delta * delta;
    }
    -total
}

/// The robot is Python on Cyclone DDS, with ROS2's topic and type names; it is the
/// environment and, through NS/dm/query and NS/dm/answer, the decision maker. 12 episodes,
/// the DM asked every 3rd after the initial design.
#[test]
fn a_cyclonedds_robot_completes_a_session() {
    if !run_test_isolated("a_cyclonedds_robot_completes_a_session") {
        return;
    }
    let probe = Command::new("python3").args(["-c", "import cyclonedds"]).output().unwrap();
    assert!(
        probe.status.success(),
        "python3 cannot import cyclonedds: run scripts/ros2-test.sh, which installs \
         cyclonedds==11.0.1\n{}",
        String::from_utf8_lossy(&probe.stderr)
    );
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/../../tools/ros2/cyclone_robot.py");
    let robot = Command::new("python3")
        .args([script, "--namespace", "/interop", "--episodes", "12", "--answer-queries"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let args = ["--bounds", "-1:1,-1:1", "--budget", "12", "--init", "4", "--mode", "mixture"];
    let dm = ["--every", "3", "--dm", "ros2", "--dm-timeout", "30"];
    let optimizer = optimizer("/interop", &[&args[..], &dm[..]].concat());
    let out = finish(optimizer, Duration::from_secs(120), "ibo optimize");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let lines = json_lines(&out);
    check_evaluations(&lines, 12, robot_objective);
    let robot_out = finish(robot, Duration::from_secs(30), "cyclone_robot.py");
    assert!(robot_out.status.success(), "{}", String::from_utf8_lossy(&robot_out.stderr));
    let robot_lines = json_lines(&robot_out);
    let summary = robot_lines.last().unwrap();
    assert_eq!(summary["episodes"], 12);
    let interactions = lines[12]["interactions"].as_u64().unwrap();
    assert!(interactions >= 1);
    assert_eq!(summary["answered"].as_u64().unwrap(), interactions);
    // Each DM episode evaluated the robot's answer exactly.
    let answers: Vec<Vec<f64>> = robot_lines
        .iter()
        .filter(|l| l.get("query_id").is_some())
        .map(|l| numbers(&l["x_user"]))
        .collect();
    let dm_points: Vec<Vec<f64>> =
        lines[..12].iter().filter(|l| l["source"] == "dm").map(|l| numbers(&l["x"])).collect();
    assert_eq!(dm_points, answers);
}

/// In the host's namespace (not re-executed) the CLI refuses to start DDS and says why.
#[test]
fn the_cli_refuses_the_host_network() {
    if std::env::var_os(ibo_ros2::network::ISOLATED_VAR).is_some()
        || ibo_ros2::network::interfaces().unwrap() == ["lo"]
        || std::env::var_os(ibo_ros2::network::NETWORK_VAR).is_some()
    {
        return; // not in the host's namespace, or told to allow it
    }
    let out = ibo()
        .args(["optimize", "--env", "ros2", "--bounds", "0:1", "--budget", "2"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("refusing to start DDS"), "{stderr}");
}

/// `GET path` on `address` over a plain TCP connection; returns the body.
fn http_get(address: &str, path: &str) -> Option<String> {
    use std::io::{Read, Write};
    let mut stream = std::net::TcpStream::connect(address).ok()?;
    stream.set_read_timeout(Some(Duration::from_secs(5))).ok()?;
    write!(stream, "GET {path} HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n\r\n").ok()?;
    let mut response = String::new();
    stream.read_to_string(&mut response).ok()?;
    let (_, body) = response.split_once("\r\n\r\n")?;
    Some(body.to_string())
}

/// Runs `ibo serve --env ros2 --ros2-task cartpole` on `namespace` with `extra` flags for 12
/// episodes until the session is finished, and checks its history: 12 rows, each return
/// exactly what the node's task computes for the logged parameters. Returns the final state.
fn serve_until_finished(namespace: &str, session: &str, extra: &[&str]) -> Value {
    let dir = std::env::temp_dir().join(format!("ibo-serve-ros2-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let session = dir.join(session);
    let mut server = ibo()
        .args(["serve", "--env", "ros2", "--ros2-task", "cartpole", "--namespace", namespace])
        .args(["--episodes", "12", "--candidates", "128", "--port", "0"])
        .args(["--episode-timeout", "30", "--session", session.to_str().unwrap()])
        .args(extra)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // The server prints "open http://127.0.0.1:PORT/".
    let mut stdout = std::io::BufReader::new(server.stdout.take().unwrap());
    let mut address = None;
    for _ in 0..10 {
        let mut line = String::new();
        if std::io::BufRead::read_line(&mut stdout, &mut line).unwrap() == 0 {
            break;
        }
        if let Some(url) = line.trim().strip_prefix("open http://") {
            address = Some(url.trim_end_matches('/').to_string());
            break;
        }
    }
    let address = address.expect("ibo serve printed its URL");
    let start = Instant::now();
    let state = loop {
        assert!(start.elapsed() < Duration::from_secs(120), "the session did not finish");
        if let Some(body) = http_get(&address, "/api/state") {
            let state: Value = serde_json::from_str(&body).unwrap();
            assert_ne!(state["status"]["phase"], "failed", "{state}");
            if state["status"]["phase"] == "finished" {
                break state;
            }
        }
        std::thread::sleep(Duration::from_millis(100));
    };
    server.kill().unwrap();
    server.wait().unwrap();
    let history = state["history"].as_array().unwrap();
    assert_eq!(history.len(), 12);
    for (i, row) in history.iter().enumerate() {
        assert_eq!(row["episode"], i);
        let x = numbers(&row["x"]);
        let y = row["y"].as_f64().unwrap();
        assert_eq!(y.to_bits(), cartpole_return(&x).to_bits(), "episode {i}");
    }
    state
}

/// `ibo serve --env ros2`: the web GUI's session runs its episodes on `ibo ros2 env` in
/// another process. Twelve episodes (10 initial + 2 BO; the regular metric asks first at
/// episode 25), each return exactly what the node's task computes for the logged parameters.
#[test]
fn serve_runs_its_episodes_on_an_environment_node() {
    if !run_test_isolated("serve_runs_its_episodes_on_an_environment_node") {
        return;
    }
    let node = environment_node("/gui", &["--episodes", "12"]);
    serve_until_finished("/gui", "cartpole.sqlite", &[]);
    let node_out = finish(node, Duration::from_secs(30), "ibo ros2 env");
    assert!(node_out.status.success(), "{}", String::from_utf8_lossy(&node_out.stderr));
    assert_eq!(stdout_lines_with(&node_out, ": return "), 12);
}

/// `ibo serve --env ros2 --workers 2` with two named nodes: the twelve episodes are shared
/// between them (each runs six, as each stops after six), every return is the task's, and the
/// session log starts each episode once. The cap makes the split independent of timing: a
/// CartPole episode takes milliseconds, so uncapped, a node discovered a second later than the
/// other ran none of them (CI, stop 25).
#[test]
fn serve_runs_episodes_on_two_named_nodes_at_once() {
    if !run_test_isolated("serve_runs_episodes_on_two_named_nodes_at_once") {
        return;
    }
    let a = environment_node("/gui2", &["--name", "a", "--episodes", "6"]);
    let b = environment_node("/gui2", &["--name", "b", "--episodes", "6"]);
    let state = serve_until_finished("/gui2", "two.sqlite", &["--workers", "2"]);
    assert!(state["history"].as_array().unwrap().iter().all(|r| r["ticket"].is_u64()), "{state}");
    let mut ran = Vec::new();
    for node in [a, b] {
        let out = finish(node, Duration::from_secs(30), "ibo ros2 env --episodes 6");
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        ran.push(stdout_lines_with(&out, ": return "));
    }
    assert_eq!(ran, [6, 6], "episodes run by nodes a and b");
}
