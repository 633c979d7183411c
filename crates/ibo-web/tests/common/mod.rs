//! Shared helpers of the integration tests: a tiny HTTP/1.1 client over `std::net::TcpStream`
//! (one request per connection, `Connection: close`) and polling of the session state.
#![allow(dead_code)]

use serde_json::Value;
use std::io::{Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::path::PathBuf;
use std::time::{Duration, Instant};

/// A response: status, lower-cased headers and body.
pub struct Response {
    pub status: u16,
    pub headers: Vec<(String, String)>,
    pub body: String,
}

impl Response {
    pub fn json(&self) -> Value {
        serde_json::from_str(&self.body).unwrap_or_else(|e| panic!("{e}: {}", self.body))
    }

    pub fn header(&self, name: &str) -> Option<&str> {
        self.headers.iter().find(|(k, _)| k == name).map(|(_, v)| v.as_str())
    }
}

/// Sends one request and reads the whole response.
pub fn request(
    address: SocketAddr,
    method: &str,
    path: &str,
    headers: &[(&str, &str)],
    body: &[u8],
) -> Response {
    let mut stream = TcpStream::connect(address).expect("connect to the test server");
    stream.set_read_timeout(Some(Duration::from_secs(60))).unwrap();
    let mut head = format!(
        "{method} {path} HTTP/1.1\r\nHost: 127.0.0.1:{}\r\nConnection: close\r\nContent-Length: {}\r\n",
        address.port(),
        body.len()
    );
    for (name, value) in headers {
        head.push_str(&format!("{name}: {value}\r\n"));
    }
    head.push_str("\r\n");
    stream.write_all(head.as_bytes()).unwrap();
    // A server may answer (413) before reading a large body and close; ignore that error.
    let _ = stream.write_all(body);
    let mut raw = Vec::new();
    let _ = stream.read_to_end(&mut raw);
    parse(&raw)
}

fn parse(raw: &[u8]) -> Response {
    let split = raw.windows(4).position(|w| w == b"\r\n\r\n").expect("a complete response head");
    let head = String::from_utf8_lossy(&raw[..split]);
    let mut lines = head.lines();
    let status = lines.next().unwrap().split(' ').nth(1).unwrap().parse().unwrap();
    let headers: Vec<(String, String)> = lines
        .filter_map(|l| l.split_once(':'))
        .map(|(k, v)| (k.trim().to_ascii_lowercase(), v.trim().to_string()))
        .collect();
    let mut body = raw[split + 4..].to_vec();
    if headers.iter().any(|(k, v)| k == "transfer-encoding" && v.contains("chunked")) {
        body = dechunk(&body);
    }
    Response { status, headers, body: String::from_utf8_lossy(&body).into_owned() }
}

fn dechunk(mut data: &[u8]) -> Vec<u8> {
    let mut out = Vec::new();
    loop {
        let Some(end) = data.windows(2).position(|w| w == b"\r\n") else { return out };
        let size =
            usize::from_str_radix(String::from_utf8_lossy(&data[..end]).trim(), 16).unwrap_or(0);
        if size == 0 {
            return out;
        }
        out.extend_from_slice(&data[end + 2..end + 2 + size]);
        data = &data[end + 2 + size + 2..];
    }
}

pub fn get(address: SocketAddr, path: &str) -> Response {
    request(address, "GET", path, &[], b"")
}

pub fn post_json(address: SocketAddr, path: &str, body: &str) -> Response {
    request(address, "POST", path, &[("Content-Type", "application/json")], body.as_bytes())
}

/// Polls `GET /api/state` until `done(state)` holds; panics after `seconds`.
pub fn wait_for(address: SocketAddr, seconds: u64, done: impl Fn(&Value) -> bool) -> Value {
    let deadline = Instant::now() + Duration::from_secs(seconds);
    loop {
        let state = get(address, "/api/state").json();
        if done(&state) {
            return state;
        }
        assert!(Instant::now() < deadline, "timed out waiting; last state {state}");
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Waits until a query is open and returns the state.
pub fn wait_for_query(address: SocketAddr) -> Value {
    wait_for(address, 120, |s| s["status"]["phase"] == "waiting")
}

/// A fresh folder for one test's session file.
pub fn temp_session(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("ibo-web-it-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir.join("session.sqlite")
}

/// The small, fast session of the tests: CartPole, 3 initial points, a query every 3
/// episodes, 64 candidates.
pub fn small_request(episodes: usize) -> ibo_web::SpecRequest {
    ibo_web::SpecRequest {
        env: Some("cartpole".into()),
        metric: Some(ibo_interactive::MetricConfig::Regular { every: 3 }),
        episodes: Some(episodes),
        initial_points: Some(3),
        candidates: Some(64),
        seed: Some(5),
        ..Default::default()
    }
}

/// The scripted answer of the tests to a query showing `x_best` (bounds [-1, 1]): move two
/// parameters by 0.3, prefer parameter 2.
pub fn scripted_answer(x_best: &[f64]) -> ibo_interactive::Feedback {
    let mut x_user = x_best.to_vec();
    x_user[0] = (x_user[0] + 0.3).min(1.0);
    x_user[1] = (x_user[1] - 0.3).max(-1.0);
    let mut preferred = vec![false; x_best.len()];
    preferred[2] = true;
    ibo_interactive::Feedback::Mixture { x_user, preferred }
}

/// `x_best` of a state's open query.
pub fn x_best(state: &Value) -> Vec<f64> {
    serde_json::from_value(state["status"]["query"]["x_best"].clone()).unwrap()
}

/// Answers every query until `done(state)` holds (180 s at most) and returns that state.
pub fn answer_until(address: SocketAddr, done: impl Fn(&Value) -> bool) -> Value {
    let deadline = Instant::now() + Duration::from_secs(180);
    loop {
        let state = get(address, "/api/state").json();
        if done(&state) {
            return state;
        }
        if state["status"]["phase"] == "waiting" {
            let response = post_json(
                address,
                "/api/answer",
                &serde_json::json!({ "episode": state["status"]["query"]["episode"],
                         "feedback": scripted_answer(&x_best(&state)) })
                .to_string(),
            );
            // 409: the query moved on between the two requests.
            assert!(matches!(response.status, 200 | 409), "{}", response.body);
        }
        assert!(Instant::now() < deadline, "timed out; last state {state}");
        std::thread::sleep(Duration::from_millis(20));
    }
}

pub fn points(values: &[Value]) -> Vec<Vec<u64>> {
    let mut points: Vec<Vec<u64>> = values
        .iter()
        .map(|v| v["x"].as_array().unwrap().iter().map(|c| c.as_f64().unwrap().to_bits()).collect())
        .collect();
    points.sort();
    points
}

/// What [`check_parallel_log`] counted.
pub struct ParallelLog {
    pub spec: ibo_web::SessionSpec,
    pub events: Vec<ibo_web::LoggedEvent>,
    pub started: usize,
    pub answers: usize,
    pub abandoned: usize,
}

/// Reads the log of a session with episodes in flight and checks it: every ticket starts
/// once, every observation names a ticket that started with the same point, its seed is
/// `evaluation_seed(seed, ticket)` and its return the task's at that seed, bit for bit.
pub fn check_parallel_log(path: &std::path::Path) -> ParallelLog {
    use ibo_web::{Event, SessionStore};
    let store = ibo_web::SqliteStore::inspect(path).unwrap();
    let spec = store.spec().clone();
    let task = spec.task().unwrap();
    let events = store.events().unwrap();
    let mut started = std::collections::BTreeMap::new();
    let (mut answers, mut abandoned) = (0, 0);
    for logged in &events {
        match &logged.event {
            Event::Started { ticket, x, .. } => {
                assert!(started.insert(*ticket, x.clone()).is_none(), "ticket {ticket} twice");
            }
            Event::Observation { ticket, x, y, seed, .. } => {
                let ticket = ticket.expect("a session with episodes in flight names the ticket");
                assert_eq!(started.get(&ticket), Some(x), "observed before it started");
                assert_eq!(*seed, ibo_web::evaluation_seed(spec.seed(), ticket));
                let expected = task.episode_return(x, *seed).unwrap();
                assert_eq!(y.to_bits(), expected.to_bits(), "ticket {ticket}");
            }
            Event::Answer { .. } => answers += 1,
            Event::Abandoned { .. } => abandoned += 1,
        }
    }
    ParallelLog { spec, events, started: started.len(), answers, abandoned }
}
