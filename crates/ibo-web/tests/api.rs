//! The JSON API against an in-process server on 127.0.0.1: validation that changes nothing,
//! 409 for an answered query, the token, the Host guard, the body limit, resume and the lock.

mod common;

use common::*;
use ibo_web::{ServeOptions, Server, SessionStore, SqliteStore};
use serde_json::{json, Value};
use std::time::Instant;

fn start(name: &str, episodes: usize) -> (Server, std::path::PathBuf) {
    let path = temp_session(name);
    let server = Server::start(ServeOptions::new(path.clone(), small_request(episodes))).unwrap();
    (server, path)
}

fn answer_body(episode: u64, feedback: &ibo_interactive::Feedback) -> String {
    json!({ "episode": episode, "feedback": feedback }).to_string()
}

/// `GET /api/state` with a query open, as the page and other DMs read it (insta snapshot;
/// times and the commit clock are redacted).
#[test]
fn the_state_with_a_query_open() {
    let (server, _) = start("state-snapshot", 8);
    let mut state = wait_for_query(server.address());
    fn redact(value: &mut Value) {
        match value {
            Value::Object(map) => {
                for (key, v) in map.iter_mut() {
                    if key.ends_with("_ms") {
                        *v = json!("[ms]");
                    } else {
                        redact(v);
                    }
                }
            }
            Value::Array(items) => items.iter_mut().for_each(redact),
            _ => {}
        }
    }
    redact(&mut state);
    insta::assert_snapshot!(serde_json::to_string_pretty(&state).unwrap());
    server.shutdown();
}

/// Every malformed or invalid answer gets its 4xx with a message and leaves the state as it
/// was; a valid answer is evaluated once, and the same answer again is refused with 409.
#[test]
fn bad_answers_change_nothing_and_a_query_is_answered_once() {
    let (server, _) = start("validation", 12);
    let address = server.address();
    let state = wait_for_query(address);
    let episode = state["status"]["query"]["episode"].as_u64().unwrap();
    assert_eq!(episode, 3, "3 initial points, then the regular metric asks at episode 3");
    let x = x_best(&state);
    let mut short = x.clone();
    short.pop();
    let mut outside = x.clone();
    outside[4] = 1.5;
    let nan = format!(
        r#"{{"episode": {episode}, "feedback": {{"kind": "shaping", "x_user": [NaN{}]}}}}"#,
        ",0.0".repeat(14)
    );
    let shaping = |x_user: Vec<f64>| ibo_interactive::Feedback::Shaping { x_user };
    let cases: Vec<(String, u16, &str)> = vec![
        (r#"{"episode": 3, "feedback": "#.into(), 400, "not a valid answer"),
        (nan, 400, "not a valid answer"),
        (r#"{"episode": 3}"#.into(), 400, "missing field `feedback`"),
        (answer_body(episode, &shaping(short)), 422, "14 entries but the search space has 15"),
        (answer_body(episode, &shaping(outside)), 422, "outside its bounds [-1, 1]"),
        (answer_body(episode + 1, &shaping(x.clone())), 409, "not open"),
        (
            format!(r#"{{"episode": {episode}, "feedback": {{"kind": "skip"}}, "extra": 1}}"#),
            400,
            "unknown field",
        ),
    ];
    for (body, status, message) in &cases {
        let response = post_json(address, "/api/answer", body);
        assert_eq!(response.status, *status, "{body}: {}", response.body);
        let error = response.json()["error"].as_str().unwrap().to_string();
        assert!(error.contains(message), "{body}: {error}");
        let now = get(address, "/api/state").json();
        assert_eq!(now["history"], state["history"], "history changed after {body}");
        assert_eq!(now["status"]["query"], state["status"]["query"], "query changed after {body}");
    }
    let plain = request(address, "POST", "/api/answer", &[("Content-Type", "text/plain")], b"{}");
    assert_eq!(plain.status, 415, "{}", plain.body);
    let lookalike =
        request(address, "POST", "/api/answer", &[("Content-Type", "application/jsonfoo")], b"{}");
    assert_eq!(lookalike.status, 415, "application/jsonfoo is not JSON: {}", lookalike.body);
    let huge = format!(r#"{{"episode": 3, "pad": "{}"}}"#, "x".repeat(100_000));
    let too_large = post_json(address, "/api/answer", &huge);
    assert_eq!(too_large.status, 413, "{}", too_large.body);
    assert!(too_large.json()["error"].as_str().unwrap().contains("larger than the server accepts"));

    let feedback = scripted_answer(&x);
    let started = Instant::now();
    let ok = post_json(address, "/api/answer", &answer_body(episode, &feedback));
    let roundtrip_ms = started.elapsed().as_secs_f64() * 1e3;
    assert_eq!(ok.status, 200, "{}", ok.body);
    let outcome = ok.json();
    assert_eq!(outcome["row"]["source"], "dm");
    assert_eq!(outcome["row"]["feedback"], serde_json::to_value(&feedback).unwrap());
    let evaluation_ms = outcome["evaluation_ms"].as_f64().unwrap();
    let server_ms = outcome["server_ms"].as_f64().unwrap();
    let build = if cfg!(debug_assertions) { "debug" } else { "release" };
    println!(
        "acknowledge latency ({build} build): round trip {roundtrip_ms:.2} ms, server \
         {server_ms:.2} ms, rollout {evaluation_ms:.2} ms, overhead {:.2} ms",
        roundtrip_ms - evaluation_ms
    );
    let again = post_json(address, "/api/answer", &answer_body(episode, &feedback));
    assert_eq!(again.status, 409, "{}", again.body);
    assert!(again.body.contains("answered already"), "{}", again.body);
    let history = get(address, "/api/episodes").json();
    let dm = history.as_array().unwrap().iter().filter(|r| r["source"] == "dm").count();
    assert_eq!(dm, 1, "the answer was applied exactly once");
    server.shutdown();
}

/// With a token, every request without it is refused with 401, whichever route.
#[test]
fn a_token_is_required_on_every_request() {
    let path = temp_session("token");
    let mut options = ServeOptions::new(path, small_request(6));
    options.token = Some("s3cret-token".into());
    let server = Server::start(options).unwrap();
    assert!(server.url().ends_with("/?token=s3cret-token"), "{}", server.url());
    let address = server.address();
    for route in ["/", "/app.js", "/openapi.json", "/api/state", "/api/events", "/api/episodes/0"] {
        let response = get(address, route);
        assert_eq!(response.status, 401, "{route}: {}", response.body);
        assert!(response.body.contains("access token"), "{}", response.body);
    }
    let wrong =
        request(address, "GET", "/api/state", &[("Authorization", "Bearer s3cret-tokem")], b"");
    assert_eq!(wrong.status, 401);
    let bearer =
        request(address, "GET", "/api/state", &[("Authorization", "Bearer s3cret-token")], b"");
    assert_eq!(bearer.status, 200, "{}", bearer.body);
    let query = get(address, "/?token=s3cret-token");
    assert_eq!(query.status, 200);
    let cookie = query.header("set-cookie").expect("the page sets the token cookie");
    // The cookie's name carries the port: cookies reach every port of a host (RFC 6265 8.5).
    let name = format!("ibo_token_{}", address.port());
    assert!(
        cookie.starts_with(&format!("{name}=s3cret-token;")) && cookie.contains("HttpOnly"),
        "{cookie}"
    );
    let with_cookie =
        request(address, "GET", "/app.js", &[("Cookie", &format!("{name}=s3cret-token"))], b"");
    assert_eq!(with_cookie.status, 200);
    let other_port =
        request(address, "GET", "/app.js", &[("Cookie", "ibo_token_1=s3cret-token")], b"");
    assert_eq!(other_port.status, 401, "another port's cookie is not this server's");
    // The scheme of the Authorization header is case-insensitive (RFC 9110 11.1).
    let lower =
        request(address, "GET", "/api/state", &[("Authorization", "bearer s3cret-token")], b"");
    assert_eq!(lower.status, 200, "{}", lower.body);
    // No page of this server may be framed by another site.
    assert_eq!(query.header("content-security-policy"), Some("frame-ancestors 'none'"));
    assert_eq!(query.header("x-frame-options"), Some("DENY"));
    let post =
        request(address, "POST", "/api/answer", &[("Content-Type", "application/json")], b"{}");
    assert_eq!(post.status, 401);
    // A browser that opens the page without the token gets a page that says what to do, not
    // JSON; scripts still get JSON.
    let navigation = request(address, "GET", "/", &[("Accept", "text/html,*/*;q=0.8")], b"");
    assert_eq!(navigation.status, 401);
    assert_eq!(navigation.header("content-type"), Some("text/html; charset=utf-8"));
    assert!(navigation.body.contains("<h1>This ibo server needs its access token</h1>"));
    assert!(navigation.body.contains("?token="), "{}", navigation.body);
    let script = request(address, "GET", "/api/state", &[("Accept", "application/json")], b"");
    assert!(script.body.starts_with("{\"error\""), "{}", script.body);
    server.shutdown();
}

/// A non-loopback host needs a token; a short token is refused; both before anything binds.
#[test]
fn exposed_hosts_need_a_token() {
    let mut options = ServeOptions::new(temp_session("host"), small_request(6));
    options.host = "0.0.0.0".into();
    let message = Server::start(options.clone()).err().unwrap().to_string();
    assert!(message.contains("give a token"), "{message}");
    options.token = Some("short".into());
    let message = Server::start(options).err().unwrap().to_string();
    assert!(message.contains("at least 8 characters"), "{message}");
}

/// Without a token, a request for another host name (DNS rebinding) is refused.
#[test]
fn a_foreign_host_header_is_refused() {
    let (server, _) = start("host-header", 6);
    let response = request(server.address(), "GET", "/api/state", &[("Host", "evil.example")], b"");
    // Our client sends its own Host first; send a raw request with only the foreign one.
    let _ = response;
    use std::io::{Read, Write};
    let mut stream = std::net::TcpStream::connect(server.address()).unwrap();
    stream
        .write_all(b"GET /api/state HTTP/1.1\r\nHost: evil.example\r\nConnection: close\r\n\r\n")
        .unwrap();
    let mut raw = String::new();
    stream.read_to_string(&mut raw).unwrap();
    assert!(raw.starts_with("HTTP/1.1 421"), "{raw}");
    server.shutdown();
}

/// A second server on a file in use is refused with the lock error, and the first goes on.
#[test]
fn a_file_in_use_is_refused() {
    let (server, path) = start("locked", 6);
    let message =
        Server::start(ServeOptions::new(path.clone(), small_request(6))).err().unwrap().to_string();
    assert!(message.contains("in use by another running `ibo serve`"), "{message}");
    assert_eq!(get(server.address(), "/api/session").status, 200);
    server.shutdown();
}

/// Stop at an open query, restart: the same history and the same query; the full replay of
/// the log reproduces the stored snapshot bit for bit; settings that differ are refused.
#[test]
fn a_restarted_server_resumes_exactly() {
    let (server, path) = start("resume", 12);
    let before = wait_for_query(server.address());
    server.shutdown();
    {
        let store = SqliteStore::open(&path).unwrap();
        let events = store.events().unwrap();
        let replayed = ibo_web::replay(store.spec(), &events).unwrap();
        let snapshot: Value =
            serde_json::from_str(&store.snapshot().unwrap().unwrap().state).unwrap();
        assert_eq!(serde_json::to_value(&replayed).unwrap(), snapshot, "replay == snapshot");
    }
    let mut other = small_request(12);
    other.seed = Some(6);
    let message = Server::start(ServeOptions::new(path.clone(), other)).err().unwrap().to_string();
    assert!(message.contains("seed 5, not 6"), "{message}");
    let server = Server::start(ServeOptions::new(path, ibo_web::SpecRequest::default())).unwrap();
    assert!(matches!(server.restored(), ibo_web::Restored::Snapshot { .. }));
    let after = wait_for_query(server.address());
    assert_eq!(after["history"], before["history"]);
    assert_eq!(after["status"]["query"], before["status"]["query"]);
    server.shutdown();
}

/// The served OpenAPI document lists every route the router has.
#[test]
fn the_openapi_document_lists_every_route() {
    let (server, _) = start("openapi", 6);
    let document = get(server.address(), "/openapi.json").json();
    let paths = document["paths"].as_object().expect("paths");
    for route in [
        "/api/session",
        "/api/state",
        "/api/events",
        "/api/episodes",
        "/api/episodes/{episode}",
        "/api/episodes/{episode}/rollout",
        "/api/answer",
        "/api/export",
    ] {
        assert!(paths.contains_key(route), "{route} is not documented");
    }
    let page = get(server.address(), "/");
    assert_eq!(page.status, 200);
    assert!(page.body.contains("<script src=\"app.js\">"));
    server.shutdown();
}

/// The rollout endpoint re-runs an episode and reproduces its logged return; exports agree.
#[test]
fn rollouts_and_exports_reproduce_the_log() {
    let (server, path) = start("export", 4);
    let address = server.address();
    let state = wait_for_query(address);
    let rollout = get(address, "/api/episodes/1/rollout").json();
    assert_eq!(rollout["return"], rollout["logged_return"]);
    assert_eq!(rollout["trace"]["environment"], "cartpole");
    assert_eq!(get(address, "/api/episodes/99").status, 404);
    assert_eq!(get(address, "/api/episodes/x").status, 400);
    let csv = get(address, "/api/export?format=csv").body;
    let lines: Vec<&str> = csv.lines().collect();
    assert!(lines[0].starts_with("episode,source,return,best_return,feedback,preferred,rbf w0,"));
    assert_eq!(lines.len(), 1 + state["history"].as_array().unwrap().len());
    let x = x_best(&state);
    let ok = post_json(address, "/api/answer", &answer_body(3, &scripted_answer(&x)));
    assert_eq!(ok.status, 200, "{}", ok.body);
    wait_for(address, 120, |s| s["status"]["phase"] == "finished");
    server.shutdown();
    let store = SqliteStore::open(&path).unwrap();
    let events = store.events().unwrap();
    let summary = ibo_web::export::summary(store.spec(), store.info(), &events);
    let expected_lines = [
        "settings     mode mixture, metric regular (every 3 episodes), seed 5, 3 initial points",
        "episodes     4 of 4 done",
        "sources      3 init, 0 bo, 1 dm; 0 skipped queries",
        "log          5 events",
    ];
    for line in expected_lines {
        assert!(summary.contains(line), "{line:?} missing in\n{summary}");
    }
    // The best episode is named as the page names it, counting from 1 (the exports keep the
    // 0-based index of the API).
    let best = store.events().unwrap();
    let rows: Vec<(usize, f64)> = best
        .iter()
        .filter_map(|e| match &e.event {
            ibo_web::Event::Observation { episode, y, .. } => Some((*episode, *y)),
            _ => None,
        })
        .collect();
    let top = rows.iter().fold(rows[0], |b, r| if r.1 > b.1 { *r } else { b });
    assert!(summary.contains(&format!("at episode {} (", top.0 + 1)), "{summary}");
    let csv = ibo_web::export::csv(store.spec(), &events);
    assert!(csv.lines().nth(4).unwrap().starts_with("3,dm,"), "{csv}");
    assert!(csv.lines().nth(4).unwrap().contains(",mixture,2,"), "{csv}");
}

/// An objective that runs the task's simulator for `good` episodes, then fails as a robot
/// whose emergency stop was pressed.
struct FailsAfter {
    task: ibo_envs::Task,
    good: usize,
}

impl ibo_core::Objective for FailsAfter {
    fn evaluate(
        &mut self,
        x: &[f64],
        context: &ibo_core::EvalContext,
    ) -> Result<f64, ibo_core::ObjectiveError> {
        if context.episode >= self.good {
            return Err(ibo_core::ObjectiveError::fatal("the emergency stop is pressed"));
        }
        ibo_core::Objective::evaluate(&mut self.task, x, context)
    }

    fn describe(&self) -> String {
        "the test robot".into()
    }
}

/// A failing objective stops the session with the same message as every front end (which
/// evaluation, of what, why), shows it on the page, keeps every episode before it, and a
/// restart on the same file resumes at the failed episode with the same history.
#[test]
fn a_failing_objective_stops_the_session_and_loses_nothing() {
    let path = temp_session("failing");
    let mut options = ServeOptions::new(path.clone(), small_request(8));
    let objective = FailsAfter { task: ibo_envs::task("cartpole").unwrap(), good: 2 };
    options.objective = Some(ibo_web::SharedObjective::new(Box::new(objective)));
    let server = Server::start(options).unwrap();
    let state = wait_for(server.address(), 60, |s| s["status"]["phase"] == "failed");
    let message = state["status"]["message"].as_str().unwrap();
    assert!(
        message.contains("evaluation 3 of the test robot: the emergency stop is pressed"),
        "{message}"
    );
    assert_eq!(state["history"].as_array().unwrap().len(), 2);
    server.shutdown();
    let server = Server::start(ServeOptions::new(path, small_request(8))).unwrap();
    assert_eq!(server.completed(), 2);
    let resumed = wait_for_query(server.address());
    assert_eq!(
        resumed["history"].as_array().unwrap()[..2],
        state["history"].as_array().unwrap()[..2]
    );
    server.shutdown();
}

/// Right after the 200 for a skip, the state no longer shows the skipped query (it used to in
/// 6 of 10 tries: the reply went out before the state changed).
#[test]
fn after_a_skip_the_state_shows_no_stale_query() {
    let (server, _) = start("skip-state", 20);
    let address = server.address();
    for _ in 0..5 {
        let state = wait_for_query(address);
        let episode = state["status"]["query"]["episode"].as_u64().unwrap();
        let skip = ibo_interactive::Feedback::Skip;
        let response = post_json(address, "/api/answer", &answer_body(episode, &skip));
        assert_eq!(response.status, 200, "{}", response.body);
        let now = get(address, "/api/state").json();
        let shown = now["status"]["query"]["episode"].as_u64();
        assert!(
            now["status"]["phase"] != "waiting" || shown != Some(episode),
            "the skipped query {episode} is still shown: {}",
            now["status"]
        );
    }
    server.shutdown();
}

/// Idle and slow connections are closed: one that sends nothing, one that sends its request
/// head a byte at a time, and a kept-alive one that waits after its first request (9 of 9 such
/// connections were still open after 45 s). The live event stream stays open.
#[test]
fn slow_and_idle_connections_are_closed() {
    use std::io::{Read, Write};
    use std::net::TcpStream;
    use std::time::Duration;
    let (server, _) = start("idle", 6);
    let address = server.address();
    let closed_within = |mut stream: TcpStream, seconds: u64| -> bool {
        stream.set_read_timeout(Some(Duration::from_secs(seconds))).unwrap();
        let mut buffer = [0u8; 4096];
        loop {
            match stream.read(&mut buffer) {
                Ok(0) => return true,
                Ok(_) => continue,
                Err(_) => return false, // timed out: still open
            }
        }
    };
    let idle = TcpStream::connect(address).unwrap();
    let slow = TcpStream::connect(address).unwrap();
    let kept_alive = TcpStream::connect(address).unwrap();
    let events = TcpStream::connect(address).unwrap();
    let host = format!("Host: 127.0.0.1:{}\r\n", address.port());
    (&kept_alive).write_all(format!("GET /api/state HTTP/1.1\r\n{host}\r\n").as_bytes()).unwrap();
    (&events).write_all(format!("GET /api/events HTTP/1.1\r\n{host}\r\n").as_bytes()).unwrap();
    let trickle = std::thread::spawn({
        let slow = slow.try_clone().unwrap();
        move || {
            for byte in
                b"GET /api/state HTTP/1.1\r\nHost: 127.0.0.1\r\nX-Slow: aaaaaaaaaaaaaaaaaaaa"
            {
                if (&slow).write_all(&[*byte]).is_err() {
                    return;
                }
                std::thread::sleep(Duration::from_millis(500));
            }
        }
    });
    let checks = [("idle", idle), ("slow", slow), ("kept alive", kept_alive)];
    let handles: Vec<_> = checks
        .into_iter()
        .map(|(name, stream)| std::thread::spawn(move || (name, closed_within(stream, 25))))
        .collect();
    for handle in handles {
        let (name, closed) = handle.join().unwrap();
        assert!(closed, "the {name} connection is still open after 25 s");
    }
    let _ = trickle.join();
    assert!(!closed_within(events, 12), "the event stream was closed while in use");
    server.shutdown();
}

/// `workers = 3`: the task's own rollouts on three threads. The session runs to its end with
/// queries answered while episodes run; every episode is logged as started once before it is
/// observed, its return is the task's at the episode's own seed (`evaluation_seed(seed,
/// ticket)`), and the log replays to the same observations, bit for bit.
#[test]
fn workers_run_the_local_simulator_on_threads() {
    let path = temp_session("workers");
    let mut options = ServeOptions::new(path.clone(), small_request(12));
    options.workers = 3;
    let server = Server::start(options).unwrap();
    let done = answer_until(server.address(), |s| s["status"]["phase"] == "finished");
    server.shutdown();
    assert_eq!(done["history"].as_array().unwrap().len(), 12);
    assert!(done["status"].get("in_flight").is_none(), "nothing in flight at the end");
    let ParallelLog { spec, events, started, answers, abandoned } = check_parallel_log(&path);
    assert_eq!(abandoned, 0, "nothing is lost on threads");
    assert_eq!(started, 12);
    assert!(answers >= 2, "queries were asked: {answers}");
    let replayed = ibo_web::replay(&spec, &events).unwrap();
    let told: Vec<u64> =
        replayed.optimizer().observations().iter().map(|o| o.y.to_bits()).collect();
    let shown: Vec<u64> = done["history"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r["y"].as_f64().unwrap().to_bits())
        .collect();
    assert_eq!(told, shown);
    // The stored snapshot agrees with the log, in flight and interactions: no replay needed.
    let snapshot = SqliteStore::inspect(&path).unwrap().snapshot().unwrap();
    let (_, how) = ibo_web::restore(&spec, &events, snapshot.as_ref()).unwrap();
    assert!(matches!(how, ibo_web::Restored::Snapshot { .. }), "{how:?}");
}

/// The server stops with a query open and two episodes in flight (`workers = 3`): the values
/// told while stopping are not recorded (the query was opened before them), so the log
/// replays, and the restarted server runs the two again, asks the same query and finishes.
#[test]
fn a_stop_with_a_query_open_and_episodes_in_flight_resumes_the_same_query() {
    let path = temp_session("workers-stop");
    let start = || {
        let mut options = ServeOptions::new(path.clone(), small_request(12));
        options.workers = 3;
        Server::start(options).unwrap()
    };
    let server = start();
    let first = wait_for_query(server.address());
    let shown = first["history"].as_array().unwrap().len();
    assert_eq!(first["status"]["in_flight"].as_array().unwrap().len(), 2, "{first}");
    server.shutdown();
    let store = SqliteStore::inspect(&path).unwrap();
    let events = store.events().unwrap();
    let observed =
        events.iter().filter(|e| matches!(e.event, ibo_web::Event::Observation { .. })).count();
    assert_eq!(observed, shown, "nothing told while stopping was recorded");
    let replayed = ibo_web::replay(store.spec(), &events).unwrap();
    let open = matches!(replayed.open_step(), Some(ibo_interactive::Step::Evaluate { .. }));
    assert_eq!(replayed.in_flight().len() + usize::from(open), 2, "two started, not observed");
    drop(store);
    let server = start();
    assert_eq!(server.restarted_in_flight(), 2, "the two in flight run again first");
    let again = wait_for_query(server.address());
    assert_eq!(again["status"]["query"], first["status"]["query"], "another query");
    assert_eq!(again["history"], first["history"]);
    assert_eq!(again["status"]["in_flight"], first["status"]["in_flight"], "the two run again");
    let done = answer_until(server.address(), |s| s["status"]["phase"] == "finished");
    assert_eq!(done["history"].as_array().unwrap().len(), 12);
    server.shutdown();
}
