//! The topics end to end inside one process: two or more DDS participants, talking only over
//! DDS on `lo`. Every test re-executes itself in a private network namespace of its own
//! ([`run_test_isolated`]), so it never touches the host network and tests never hear each
//! other.

use ibo_core::Space;
use ibo_interactive::{Feedback, Mode, Query};
use ibo_ros2::network::run_test_isolated;
use ibo_ros2::node::{take_all, write};
use ibo_ros2::remote_env::{PARAMETERS_LABEL, RETURN_LABEL};
use ibo_ros2::{
    DmEvent, EnvironmentNode, EnvironmentNodeConfig, Error, Event, Float64MultiArray, Node,
    RemoteDecisionMaker, RemoteEnvironment, RemoteEnvironmentConfig, Served, StringMessage,
};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread;
use std::time::{Duration, Instant};

const NS: &str = "/ibo_test";

fn config(dimension: usize) -> RemoteEnvironmentConfig {
    let mut config = RemoteEnvironmentConfig::new(dimension);
    config.namespace = NS.to_string();
    config.episode_timeout = Duration::from_secs(20);
    config
}

/// Runs `node` until `stop`, collecting what it served.
fn serve_in_background(
    mut node: EnvironmentNode,
    stop: Arc<AtomicBool>,
) -> thread::JoinHandle<Vec<Served>> {
    thread::spawn(move || {
        let mut served = Vec::new();
        while !stop.load(Ordering::SeqCst) {
            served.extend(node.poll_wait(Duration::from_millis(50)).unwrap());
        }
        served
    })
}

/// The returns over DDS equal `Task::evaluate` bit for bit: the CDR round trip of a
/// `float64` is exact, and the node uses the task's reference seed.
#[test]
fn environment_node_answers_with_the_tasks_return() {
    if !run_test_isolated("environment_node_answers_with_the_tasks_return") {
        return;
    }
    let task = ibo_envs::task("cartpole").unwrap();
    let node_config = EnvironmentNodeConfig { namespace: NS.into(), ..Default::default() };
    let node = EnvironmentNode::new(task.clone(), &node_config).unwrap();
    let stop = Arc::new(AtomicBool::new(false));
    let handle = serve_in_background(node, stop.clone());
    let mut remote = RemoteEnvironment::connect(config(task.dimension())).unwrap();
    let mut thetas = vec![task.x_ref().to_vec()];
    thetas.push(task.parameter_bounds().iter().map(|(_, lo, hi)| 0.3 * lo + 0.7 * hi).collect());
    for theta in &thetas {
        let expected = task.evaluate(theta, task.reference_seed()).unwrap().episode_return;
        let got = remote.evaluate(theta).unwrap();
        assert_eq!(got.to_bits(), expected.to_bits(), "theta {theta:?}");
    }
    stop.store(true, Ordering::SeqCst);
    let served = handle.join().unwrap();
    let ran = served.iter().filter(|s| matches!(s, Served::Ran { .. })).count();
    assert_eq!(ran, 2, "{served:?}");
}

/// A robot that sends, for every episode, a reply for an id never used, the right reply, and
/// the right reply again. Each evaluation returns its own value (2 * sum(theta)), and the
/// strays are counted as ignored, never returned.
#[test]
fn late_duplicated_and_foreign_replies_are_never_attributed() {
    if !run_test_isolated("late_duplicated_and_foreign_replies_are_never_attributed") {
        return;
    }
    let stop = Arc::new(AtomicBool::new(false));
    let robot_stop = stop.clone();
    let robot = thread::spawn(move || {
        let node = Node::new(NS).unwrap();
        let topics = node.topics().clone();
        let mut parameters = node.array_reader(&topics.parameters).unwrap();
        let returns = node.array_writer(&topics.episode_return).unwrap();
        while !robot_stop.load(Ordering::SeqCst) {
            for message in take_all(&mut parameters) {
                let framed = message.unframe(&topics.parameters.ros).unwrap();
                let value = 2.0 * framed.values.iter().sum::<f64>();
                for (episode, y) in [(framed.episode + 1000, -1e9), (framed.episode, value)] {
                    let reply = Float64MultiArray::framed(episode, &[y], RETURN_LABEL);
                    write(&returns, reply, &topics.episode_return).unwrap();
                }
                let again = Float64MultiArray::framed(framed.episode, &[value], RETURN_LABEL);
                write(&returns, again, &topics.episode_return).unwrap();
            }
            thread::sleep(Duration::from_millis(2));
        }
    });
    let mut remote = RemoteEnvironment::connect(config(2)).unwrap();
    assert!(remote.wait_for_subscriber(Duration::from_secs(10)));
    for k in 0..5 {
        let theta = [k as f64, 0.25];
        assert_eq!(remote.evaluate(&theta).unwrap().to_bits(), (2.0 * (k as f64 + 0.25)).to_bits());
        // Let the duplicate of this episode arrive before the next one starts.
        thread::sleep(Duration::from_millis(50));
    }
    stop.store(true, Ordering::SeqCst);
    robot.join().unwrap();
    // The foreign reply of the first episode may come before the right one (ignored) or
    // after it (read together with the next episode's replies): at least 4 strays of 5
    // episodes plus duplicates are dropped either way.
    assert!(remote.ignored_replies() >= 8, "ignored {}", remote.ignored_replies());
    let events = remote.drain_events();
    assert!(events.iter().any(|e| matches!(e, Event::Ignored { .. })));
}

/// An environment node that dies with an episode open, and a new one: the optimizer sends
/// the open episode again when the new node's subscription matches (the resend interval is
/// far longer than the test), and the value it returns comes from the new node.
#[test]
fn a_restarted_environment_node_gets_the_open_episode_again() {
    if !run_test_isolated("a_restarted_environment_node_gets_the_open_episode_again") {
        return;
    }
    let task = ibo_envs::task("cartpole").unwrap();
    let theta = task.x_ref().to_vec();
    let expected = task.evaluate(&theta, task.reference_seed()).unwrap().episode_return;
    let crashed = Arc::new(AtomicBool::new(false));
    let crash_flag = crashed.clone();
    let node_task = task.clone();
    let nodes = thread::spawn(move || {
        // The first node hears the parameters and "crashes" (drops its participant).
        let first = Node::new(NS).unwrap();
        let mut parameters = first.array_reader(&first.topics().parameters).unwrap();
        let start = Instant::now();
        while take_all(&mut parameters).is_empty() {
            assert!(start.elapsed() < Duration::from_secs(10), "no parameters arrived");
            thread::sleep(Duration::from_millis(2));
        }
        drop(parameters);
        drop(first);
        crash_flag.store(true, Ordering::SeqCst);
        thread::sleep(Duration::from_millis(300));
        let config = EnvironmentNodeConfig { namespace: NS.into(), ..Default::default() };
        let mut second = EnvironmentNode::new(node_task, &config).unwrap();
        let served = second.poll_wait(Duration::from_secs(10)).unwrap();
        // Keep the node alive until its reply has surely been read.
        thread::sleep(Duration::from_millis(500));
        served
    });
    let mut remote_config = config(task.dimension());
    remote_config.resend_interval = Duration::from_secs(600);
    let mut remote = RemoteEnvironment::connect(remote_config).unwrap();
    let got = remote.evaluate(&theta).unwrap();
    assert!(crashed.load(Ordering::SeqCst));
    assert_eq!(got.to_bits(), expected.to_bits());
    let served = nodes.join().unwrap();
    assert!(matches!(served[..], [Served::Ran { .. }]), "{served:?}");
    let events = remote.drain_events();
    assert!(
        events.iter().any(|e| matches!(e, Event::Resent { new_subscriber: true, .. })),
        "{events:?}"
    );
}

/// Nobody listens: the wait ends at the timeout with a message that names the topics, the
/// subscriber count and the command that starts a node.
#[test]
fn no_environment_node_times_out_with_a_clear_message() {
    if !run_test_isolated("no_environment_node_times_out_with_a_clear_message") {
        return;
    }
    let mut remote_config = config(1);
    remote_config.episode_timeout = Duration::from_millis(500);
    let mut remote = RemoteEnvironment::connect(remote_config).unwrap();
    let start = Instant::now();
    let error = remote.evaluate(&[0.5]).unwrap_err();
    assert!(start.elapsed() >= Duration::from_millis(500));
    assert!(matches!(error, Error::NoReturn { subscribers: 0, .. }));
    let text = error.to_string();
    for part in ["/ibo_test/episode/return", "0 environment node(s)", "ibo ros2 env", "timeout"] {
        assert!(text.contains(part), "{part:?} missing from: {text}");
    }
}

/// The task rejects a theta of the wrong length: the node reports it on the error topic and
/// the optimizer's call fails with the node's message.
#[test]
fn environment_errors_reach_the_optimizer() {
    if !run_test_isolated("environment_errors_reach_the_optimizer") {
        return;
    }
    let task = ibo_envs::task("cartpole").unwrap();
    let node_config = EnvironmentNodeConfig { namespace: NS.into(), ..Default::default() };
    let node = EnvironmentNode::new(task.clone(), &node_config).unwrap();
    let stop = Arc::new(AtomicBool::new(false));
    let handle = serve_in_background(node, stop.clone());
    let mut remote = RemoteEnvironment::connect(config(task.dimension() + 1)).unwrap();
    let error = remote.evaluate(&vec![0.0; task.dimension() + 1]).unwrap_err();
    assert!(matches!(error, Error::Environment { .. }), "{error}");
    stop.store(true, Ordering::SeqCst);
    handle.join().unwrap();
}

/// A DM tool on the topics: its first answer has a coordinate out of bounds (rejected, the
/// query is published again), its second is valid and is what `ask` returns. A second query
/// that nobody answers is skipped after the timeout.
#[test]
fn a_remote_decision_maker_answers_over_topics() {
    if !run_test_isolated("a_remote_decision_maker_answers_over_topics") {
        return;
    }
    let space = Space::from_bounds(&[(0.0, 1.0), (-2.0, 2.0)]).unwrap();
    let query = Query::new(4, vec![0.5, 1.0], -3.0, space, Mode::Mixture).unwrap();
    let tool = thread::spawn(|| {
        let node = Node::new(NS).unwrap();
        let topics = node.topics().clone();
        let mut queries = node.string_reader(&topics.query).unwrap();
        let answers = node.string_writer(&topics.answer).unwrap();
        let mut seen = Vec::new();
        let start = Instant::now();
        while seen.len() < 2 && start.elapsed() < Duration::from_secs(15) {
            for message in take_all(&mut queries) {
                let value: serde_json::Value = serde_json::from_str(&message.data).unwrap();
                let id = value["query_id"].as_u64().unwrap();
                let x = if seen.is_empty() { 7.0 } else { 0.75 };
                let answer = serde_json::json!({
                    "query_id": id, "kind": "mixture", "x_user": [x, 1.0],
                    "preferred": [true, false],
                });
                write(&answers, StringMessage { data: answer.to_string() }, &topics.answer)
                    .unwrap();
                seen.push(value);
            }
            thread::sleep(Duration::from_millis(2));
        }
        seen
    });
    let mut dm = RemoteDecisionMaker::connect(NS, Duration::from_secs(15)).unwrap();
    let feedback = dm.ask(&query).unwrap();
    assert_eq!(
        feedback,
        Feedback::Mixture { x_user: vec![0.75, 1.0], preferred: vec![true, false] }
    );
    let seen = tool.join().unwrap();
    assert_eq!(seen[0]["episode"], 4);
    assert_eq!(seen[0]["x_best"], serde_json::json!([0.5, 1.0]));
    let events = dm.drain_events();
    assert!(matches!(&events[..], [DmEvent::Rejected { query_id: 0, .. }]), "{events:?}");

    let mut quick = RemoteDecisionMaker::connect(NS, Duration::from_millis(300)).unwrap();
    assert_eq!(quick.ask(&query).unwrap(), Feedback::Skip);
    assert!(matches!(quick.drain_events()[..], [DmEvent::TimedOut { query_id: 0 }]));
}

/// In the host's namespace (this test is not re-executed) no participant starts: the guard
/// fails first and says how to get a private namespace.
#[test]
fn the_host_network_is_refused() {
    assert!(
        std::env::var_os(ibo_ros2::network::NETWORK_VAR).is_none(),
        "unset IBO_ROS2_NETWORK to run the tests"
    );
    if std::env::var_os(ibo_ros2::network::ISOLATED_VAR).is_some() {
        return; // inside a namespace made for another test
    }
    if ibo_ros2::network::interfaces().unwrap() == ["lo"] {
        return; // the whole run is already in a private namespace
    }
    let error = RemoteEnvironment::connect(config(1)).err().expect("the guard refuses");
    assert!(matches!(error, Error::HostNetwork { .. }));
    assert!(error.to_string().contains("unshare -n"), "{error}");
    let error = Node::new(NS).err().expect("the guard refuses");
    assert!(error.to_string().contains("IBO_ROS2_NETWORK=host"));
}

/// The labels of the documented layout.
#[test]
fn labels_name_the_fields() {
    assert_eq!(PARAMETERS_LABEL, "episode,theta");
    assert_eq!(RETURN_LABEL, "episode,return");
}
