//! `kill -9` in the middle of a session: every acknowledged observation and answer survives,
//! and the resumed session continues with the same next point. The server runs in a child
//! process: this test binary re-executes itself with `IBO_CRASH_CHILD_SESSION` set, which
//! makes `child_server` start a server and print its address; the parent kills it with
//! SIGKILL (`Child::kill`) at chosen moments and restarts it on the same file.
//!
//! Expected values: an uninterrupted run of the same session with the same scripted answers,
//! driven in-process through `InteractiveOptimizer` (the loop is deterministic, and the rollout
//! seeds are `evaluation_seed(seed, episode)`), must equal the crashed run bit for bit.

mod common;

use common::*;
use ibo_interactive::{InteractiveOptimizer, Step};
use serde_json::{json, Value};
use std::io::{BufRead, BufReader};
use std::net::SocketAddr;
use std::process::{Child, Command, Stdio};

const EPISODES: usize = 10;
const CHILD_ENV: &str = "IBO_CRASH_CHILD_SESSION";

/// Set in the child: three episodes at once, each taking `SLOW_MS` (the task's rollout
/// after a sleep), on the session of [`parallel_request`].
const PARALLEL_ENV: &str = "IBO_CRASH_CHILD_PARALLEL";
const SLOW_MS: u64 = 700;
const PARALLEL_EPISODES: usize = 12;

/// Cartpole, 6 design points, a query every 4 episodes.
fn parallel_request() -> ibo_web::SpecRequest {
    ibo_web::SpecRequest {
        episodes: Some(PARALLEL_EPISODES),
        initial_points: Some(6),
        metric: Some(ibo_interactive::MetricConfig::Regular { every: 4 }),
        ..small_request(PARALLEL_EPISODES)
    }
}

/// The task's rollout, `SLOW_MS` late: a robot episode.
struct Slow(ibo_envs::Task);

impl ibo_core::Objective for Slow {
    fn evaluate(
        &mut self,
        x: &[f64],
        context: &ibo_core::EvalContext,
    ) -> Result<f64, ibo_core::ObjectiveError> {
        std::thread::sleep(std::time::Duration::from_millis(SLOW_MS));
        ibo_core::Objective::evaluate(&mut self.0, x, context)
    }
}

/// In the child: serve the session file named by the environment until killed.
#[test]
fn child_server() {
    let Ok(path) = std::env::var(CHILD_ENV) else { return };
    let parallel = std::env::var(PARALLEL_ENV).is_ok();
    let request = if parallel { parallel_request() } else { small_request(EPISODES) };
    let mut options = ibo_web::ServeOptions::new(path.into(), request.clone());
    if parallel {
        let task = request.build().unwrap().task().unwrap();
        let copies: Vec<Box<dyn ibo_core::Objective + Send>> =
            (0..3).map(|_| Box::new(Slow(task.clone())) as _).collect();
        let threads = ibo_core::Threads::new(copies);
        options.concurrent = Some(ibo_web::SharedConcurrent::new(Box::new(threads)));
    }
    let server = ibo_web::Server::start(options).expect("the child server starts");
    println!("LISTENING {}", server.address());
    server.wait();
}

struct Running {
    child: Child,
    address: SocketAddr,
}

fn spawn(path: &std::path::Path) -> Running {
    spawn_with(path, false)
}

fn spawn_with(path: &std::path::Path, parallel: bool) -> Running {
    let mut command = Command::new(std::env::current_exe().unwrap());
    if parallel {
        command.env(PARALLEL_ENV, "1");
    }
    let mut child = command
        .args(["--exact", "child_server", "--nocapture", "--test-threads", "1"])
        .env(CHILD_ENV, path)
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit())
        .spawn()
        .unwrap();
    let stdout = child.stdout.take().unwrap();
    let mut lines = BufReader::new(stdout).lines();
    let address = loop {
        let line = lines.next().expect("the child prints its address").unwrap();
        // libtest prints "test child_server ... " before the test's own output.
        if let Some((_, address)) = line.split_once("LISTENING ") {
            break address.trim().parse().unwrap();
        }
    };
    Running { child, address }
}

/// A child is never left running, also when an assertion fails.
impl Drop for Running {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn kill_9(mut running: Running) {
    running.child.kill().unwrap(); // SIGKILL on Unix
    running.child.wait().unwrap();
}

/// The uninterrupted run: the same loop, the same rollouts, the same scripted answers.
fn reference() -> Vec<(Vec<f64>, f64, String)> {
    let spec = small_request(EPISODES).build().unwrap();
    let task = spec.task().unwrap();
    let mut session = InteractiveOptimizer::new(spec.session.clone()).unwrap();
    let mut rows = Vec::new();
    while session.episode() < EPISODES {
        let episode = session.episode();
        let (x, source) = match session.next_step().unwrap() {
            Step::Evaluate { x, source } => (x, source),
            Step::Query(query) => {
                let x = session.answer(scripted_answer(query.x_best())).unwrap().unwrap();
                (x, ibo_interactive::Source::Dm)
            }
        };
        let y = task.episode_return(&x, ibo_web::evaluation_seed(spec.seed(), episode)).unwrap();
        session.tell(&x, y).unwrap();
        rows.push((x, y, source.name().to_string()));
    }
    rows
}

fn history(state: &Value) -> Vec<Value> {
    state["history"].as_array().unwrap().clone()
}

fn answer(address: SocketAddr, state: &Value) -> Value {
    let episode = state["status"]["query"]["episode"].clone();
    let body = json!({ "episode": episode, "feedback": scripted_answer(&x_best(state)) });
    let response = post_json(address, "/api/answer", &body.to_string());
    assert_eq!(response.status, 200, "{}", response.body);
    response.json()["row"].clone()
}

/// Everything shown before the crash is there after it, unchanged.
fn assert_kept(before: &[Value], after: &Value) {
    let after = history(after);
    assert!(
        after.len() >= before.len(),
        "lost episodes: {} before, {} after",
        before.len(),
        after.len()
    );
    assert_eq!(&after[..before.len()], before, "a shown episode changed across the crash");
}

#[test]
fn kill_9_loses_nothing_acknowledged_and_keeps_the_next_point() {
    if std::env::var(CHILD_ENV).is_ok() {
        return;
    }
    let path = temp_session("crash");
    let mut acknowledged = Vec::new();

    // 1. Answer the first query, then kill while the optimizer runs the next episodes.
    let server = spawn(&path);
    let state = wait_for_query(server.address);
    acknowledged.push(answer(server.address, &state));
    let shown = wait_for(server.address, 120, |s| s["history"].as_array().unwrap().len() >= 5);
    kill_9(server);

    // 2. Restart: all shown episodes are there; wait for the second query and kill while it is
    //    open; the restarted server asks the very same query.
    let server = spawn(&path);
    let open = wait_for_query(server.address);
    assert_kept(&history(&shown), &open);
    kill_9(server);
    let server = spawn(&path);
    let reopened = wait_for_query(server.address);
    assert_eq!(reopened["status"]["query"], open["status"]["query"], "the next point changed");
    assert_eq!(reopened["history"], open["history"]);

    // 3. Answer it and kill right after the acknowledgement.
    acknowledged.push(answer(server.address, &reopened));
    kill_9(server);

    // 4. Restart, answer the last query and let the session finish.
    let server = spawn(&path);
    let last = wait_for_query(server.address);
    acknowledged.push(answer(server.address, &last));
    let done = wait_for(server.address, 180, |s| s["status"]["phase"] == "finished");
    kill_9(server);
    let rows = history(&done);
    for row in &acknowledged {
        let episode = row["episode"].as_u64().unwrap() as usize;
        assert_eq!(&rows[episode], row, "acknowledged episode {episode} changed or was lost");
    }
    let expected = reference();
    assert_eq!(rows.len(), expected.len());
    for (row, (x, y, source)) in rows.iter().zip(&expected) {
        let got: Vec<f64> = serde_json::from_value(row["x"].clone()).unwrap();
        let same = got.iter().zip(x).all(|(a, b)| a.to_bits() == b.to_bits());
        assert!(same, "episode {}: x differs from the uninterrupted run", row["episode"]);
        assert_eq!(row["y"].as_f64().unwrap().to_bits(), y.to_bits(), "episode {}", row["episode"]);
        assert_eq!(row["source"], source.as_str());
    }
    let sources: Vec<&str> = rows.iter().map(|r| r["source"].as_str().unwrap()).collect();
    assert_eq!(sources, ["init", "init", "init", "dm", "bo", "bo", "dm", "bo", "bo", "dm"]);
}

/// `kill -9` with three episodes in flight (three threads, each episode 0.7 s): on restart
/// every observation shown before is there unchanged, the three points in flight are
/// evaluated again (re-issued, not abandoned: the next three observations are exactly those
/// points), the log holds a start for every episode, and each return is the task's at the
/// episode's own seed, `evaluation_seed(seed, ticket)`.
#[test]
fn kill_9_with_three_episodes_in_flight_loses_nothing_and_reissues_them() {
    if std::env::var(CHILD_ENV).is_ok() {
        return;
    }
    let path = temp_session("crash-parallel");
    let server = spawn_with(&path, true);
    let before = answer_until(server.address, |s| {
        s["history"].as_array().unwrap().len() >= 2
            && s["status"]["in_flight"].as_array().is_some_and(|f| f.len() == 3)
    });
    kill_9(server);
    let shown = history(&before);
    let in_flight = before["status"]["in_flight"].as_array().unwrap().clone();

    let server = spawn_with(&path, true);
    let restarted = get(server.address, "/api/state").json();
    assert_kept(&shown, &restarted);
    let done = answer_until(server.address, |s| s["status"]["phase"] == "finished");
    kill_9(server);
    assert_kept(&shown, &done);
    let rows = history(&done);
    assert_eq!(rows.len(), PARALLEL_EPISODES);
    // The three in flight at the kill come back next (the threads are free at the restart,
    // and they were submitted first), in any order.
    let next = &rows[shown.len()..shown.len() + 3];
    assert_eq!(points(next), points(&in_flight), "the points in flight were not re-issued");

    let ParallelLog { spec, events, started, .. } = check_parallel_log(&path);
    assert_eq!(started, PARALLEL_EPISODES, "every episode was started once");
    // The resumed log replays to the same state, in flight and all.
    let replayed = ibo_web::replay(&spec, &events).unwrap();
    assert_eq!(replayed.optimizer().observations().len(), PARALLEL_EPISODES);
}

/// The ways a `-wal` file is found damaged after a crash.
#[derive(Debug, Clone, Copy)]
enum Damage {
    /// One byte of the WAL header flipped.
    HeaderByte,
    /// One byte inside the first frame flipped.
    FrameByte,
    /// The WAL cut in half.
    Truncated,
    /// The WAL deleted.
    Deleted,
}

fn damage(wal: &std::path::Path, kind: Damage) {
    let Ok(mut bytes) = std::fs::read(wal) else { return };
    match kind {
        Damage::HeaderByte if !bytes.is_empty() => {
            let at = 5.min(bytes.len() - 1);
            bytes[at] ^= 0xff
        }
        Damage::FrameByte if bytes.len() > 100 => bytes[100] ^= 0xff,
        Damage::Truncated => bytes.truncate(bytes.len() / 2),
        Damage::Deleted => {
            std::fs::remove_file(wal).unwrap();
            return;
        }
        _ => {}
    }
    std::fs::write(wal, bytes).unwrap();
}

/// Kill -9 at 20 pseudo-random moments (seeded), each followed by one kind of damage to the
/// `-wal` file (a flipped header byte, a flipped frame byte, a cut, a deletion, in turn): every
/// episode acknowledged before the kill (shown in a state read before it) is there after the
/// restart, unchanged, or the restart refuses the file naming its intact events. Nothing is
/// resumed short silently.
#[test]
fn kill_9_and_a_damaged_wal_lose_nothing_acknowledged() {
    if std::env::var(CHILD_ENV).is_ok() {
        return;
    }
    let path = temp_session("wal-damage");
    let wal = path.with_file_name("session.sqlite-wal");
    let kinds = [Damage::HeaderByte, Damage::FrameByte, Damage::Truncated, Damage::Deleted];
    let mut random: u64 = 0x9e37_79b9_7f4a_7c15;
    let mut acknowledged: Vec<Value> = Vec::new();
    for round in 0..20 {
        let server = spawn(&path);
        let state = get(server.address, "/api/state").json();
        assert_kept(&acknowledged, &state);
        if state["status"]["phase"] == "waiting" {
            answer(server.address, &state);
        }
        random =
            random.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
        std::thread::sleep(std::time::Duration::from_millis((random >> 33) % 40));
        acknowledged = history(&get(server.address, "/api/state").json());
        kill_9(server);
        damage(&wal, kinds[round % kinds.len()]);
        match ibo_web::SqliteStore::open(&path) {
            Ok(store) => {
                use ibo_web::SessionStore;
                let events = store.events().unwrap();
                let observations = events
                    .iter()
                    .filter(|e| matches!(e.event, ibo_web::store::Event::Observation { .. }))
                    .count();
                assert!(observations >= acknowledged.len(), "round {round}: resumed short");
            }
            Err(error) => {
                let message = error.to_string();
                assert!(message.contains("are intact"), "round {round}: {message}");
                panic!("round {round}: an acknowledged event was damaged: {message}");
            }
        }
    }
    assert!(!acknowledged.is_empty());
}
