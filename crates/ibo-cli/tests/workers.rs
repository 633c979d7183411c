//! `ibo optimize --objective-cmd CMD --workers N` end to end: values told in the order they
//! come back, each with its own point; a copy killed mid-evaluation is restarted and its point
//! handed out again, losing no value already printed.

use serde_json::Value;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// A fresh directory under the target dir, removed on drop.
struct Dir(PathBuf);

impl Dir {
    fn new(name: &str) -> Self {
        let path = std::env::temp_dir().join(format!("ibo-workers-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&path);
        std::fs::create_dir_all(&path).unwrap();
        Self(path)
    }
}

impl Drop for Dir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// A Python objective: f(x) = (x0 - 0.3)^2 + (x1 - 0.7)^2, after sleeping 0.05 + 0.3 x0 s (so
/// that values come back out of order); it writes its pid to DIR/pid-PID once and logs
/// "worker iteration" per request to DIR/log-PID.
fn script(dir: &Path) -> PathBuf {
    let path = dir.join("objective.py");
    std::fs::write(
        &path,
        r#"import json, os, sys, time
d = sys.argv[1]
pid = os.getpid()
open(os.path.join(d, f"pid-{pid}"), "w").close()
log = open(os.path.join(d, f"log-{pid}"), "a")
for line in sys.stdin:
    request = json.loads(line)
    x = request["x"]
    print(request["worker"], request["iteration"], file=log, flush=True)
    time.sleep(0.05 + 0.3 * x[0])
    print(json.dumps({"y": (x[0] - 0.3) ** 2 + (x[1] - 0.7) ** 2}), flush=True)
"#,
    )
    .unwrap();
    path
}

fn f(x: &[f64]) -> f64 {
    (x[0] - 0.3).powi(2) + (x[1] - 0.7).powi(2)
}

fn command(dir: &Path) -> Command {
    let mut command = Command::new(env!("CARGO_BIN_EXE_ibo"));
    let objective = format!("python3 {} {}", script(dir).display(), dir.display());
    command.args(["optimize", "--objective-cmd", &objective, "--bounds", "0:1,0:1"]);
    command.args(["--minimize", "--json", "--init", "6", "--seed", "3"]);
    command
}

fn parse(stdout: &str) -> Vec<Value> {
    stdout.lines().map(|l| serde_json::from_str(l).unwrap()).collect()
}

fn point(line: &Value) -> Vec<f64> {
    line["x"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect()
}

/// Three copies: 18 values, each that of its own point, some told out of the order started,
/// the requests spread over the copies, and no two points alike.
#[test]
fn values_are_told_as_they_come_back() {
    let dir = Dir::new("order");
    let out = command(&dir.0).args(["--budget", "18", "--workers", "3"]).output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    let lines = parse(&String::from_utf8(out.stdout).unwrap());
    assert_eq!(lines.len(), 19, "18 evaluations and the summary");
    let mut started = Vec::new();
    for (i, line) in lines[..18].iter().enumerate() {
        assert_eq!(line["iteration"].as_u64().unwrap() as usize, i + 1);
        let x = point(line);
        assert!((line["y"].as_f64().unwrap() - f(&x)).abs() < 1e-12, "line {i}: {line}");
        started.push(line.get("started").and_then(Value::as_u64).unwrap_or(i as u64 + 1));
    }
    assert!(started.iter().enumerate().any(|(i, s)| *s != i as u64 + 1), "all in order");
    started.sort_unstable();
    assert_eq!(started, (1..=18).collect::<Vec<u64>>(), "each started episode told once");
    for (i, a) in lines[..18].iter().enumerate() {
        for b in &lines[i + 1..18] {
            assert_ne!(point(a), point(b), "two points alike");
        }
    }
    let mut workers = std::collections::BTreeSet::new();
    for entry in std::fs::read_dir(&dir.0).unwrap() {
        let path = entry.unwrap().path();
        if path.file_name().unwrap().to_string_lossy().starts_with("log-") {
            for line in std::fs::read_to_string(&path).unwrap().lines() {
                workers.insert(line.split(' ').next().unwrap().to_string());
            }
        }
    }
    assert_eq!(workers.len(), 3, "requests went to copies {workers:?}");
    assert_eq!(lines[18]["summary"], true);
}

fn pids(dir: &Path) -> Vec<i32> {
    std::fs::read_dir(dir)
        .unwrap()
        .filter_map(|e| {
            let name = e.unwrap().file_name().to_string_lossy().to_string();
            name.strip_prefix("pid-").and_then(|p| p.parse().ok())
        })
        .collect()
}

/// A copy killed (SIGKILL) while it evaluates: the run still tells 14 values, every one that
/// of its own point, and says on stderr that the point was handed out again; a fourth copy was
/// started in its place.
#[test]
fn a_killed_copy_is_restarted_and_its_point_handed_out_again() {
    let dir = Dir::new("kill");
    let mut child = command(&dir.0)
        .args(["--budget", "14", "--workers", "3"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut reader = BufReader::new(child.stdout.take().unwrap());
    let mut lines = Vec::new();
    // After two values, kill a copy that is busy (each evaluation takes 50-350 ms).
    for _ in 0..2 {
        let mut line = String::new();
        reader.read_line(&mut line).unwrap();
        lines.push(line);
    }
    let deadline = Instant::now() + Duration::from_secs(10);
    let victim = loop {
        let found = pids(&dir.0);
        if found.len() == 3 {
            break found[0];
        }
        assert!(Instant::now() < deadline, "three copies did not start: {found:?}");
        std::thread::sleep(Duration::from_millis(20));
    };
    let status = Command::new("kill").args(["-KILL", &victim.to_string()]).status().unwrap();
    assert!(status.success());
    for line in reader.lines() {
        lines.push(line.unwrap() + "\n");
    }
    let mut stderr = String::new();
    std::io::Read::read_to_string(&mut child.stderr.take().unwrap(), &mut stderr).unwrap();
    assert!(child.wait().unwrap().success(), "{stderr}");
    let parsed = parse(&lines.concat());
    assert_eq!(parsed.len(), 15, "14 evaluations and the summary: {stderr}");
    for line in &parsed[..14] {
        assert!((line["y"].as_f64().unwrap() - f(&point(line))).abs() < 1e-12, "{line}");
    }
    assert!(stderr.contains("was lost"), "{stderr}");
    assert!(stderr.contains("handed out once more"), "{stderr}");
    assert!(pids(&dir.0).len() >= 4, "a copy was started in place of the killed one");
    assert!(parsed[14].get("abandoned").is_none(), "nothing abandoned: {}", parsed[14]);
}

/// --workers needs --objective-cmd (or --env ros2), and at least one evaluation at once.
#[test]
fn workers_are_checked() {
    let run = |args: &[&str]| Command::new(env!("CARGO_BIN_EXE_ibo")).args(args).output().unwrap();
    let out = run(&["optimize", "--function", "branin", "--workers", "2"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--objective-cmd"));
    let out = run(&["optimize", "--objective-cmd", "true", "--bounds", "0:1", "--workers", "0"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("at least 1"));
}
