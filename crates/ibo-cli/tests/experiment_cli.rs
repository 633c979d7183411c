//! `ibo experiment` as a user meets it: a missing config, Ctrl-C in the middle of a run and a
//! rerun into the same folder.

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

fn ibo(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_ibo")).args(args).output().expect("the ibo binary runs")
}

fn stderr(output: &Output) -> String {
    String::from_utf8_lossy(&output.stderr).into_owned()
}

fn fresh_dir(name: &str) -> PathBuf {
    let dir =
        std::env::temp_dir().join(format!("ibo-experiment-cli-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// The shipped quick config with longer runs, so that it is still running when interrupted.
fn long_config(dir: &Path) -> PathBuf {
    let quick =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../configs/quick.toml"))
            .unwrap();
    let text = quick.replace("episodes = 60", "episodes = 150").replace("runs = 6 ", "runs = 25");
    assert_ne!(text, quick, "configs/quick.toml changed: update this test");
    let path = dir.join("long.toml");
    std::fs::write(&path, text).unwrap();
    path
}

/// How many runs the results database at `file` holds as finished; 0 while it does not exist
/// yet or is busy. Opened read-only, so that it never writes into the running experiment.
fn finished_runs(file: &Path) -> i64 {
    use rusqlite::{Connection, OpenFlags};
    if !file.exists() {
        return 0;
    }
    let Ok(connection) = Connection::open_with_flags(file, OpenFlags::SQLITE_OPEN_READ_ONLY) else {
        return 0;
    };
    connection.query_row("SELECT COUNT(*) FROM runs", [], |row| row.get(0)).unwrap_or(0)
}

/// `ibo experiment CONFIG --out OUT --jobs JOBS --quiet` in the background (stderr piped),
/// returned once its first run is stored.
fn experiment_in_background(config: &Path, out: &Path, jobs: usize) -> std::process::Child {
    let child = Command::new(env!("CARGO_BIN_EXE_ibo"))
        .args(["experiment", config.to_str().unwrap(), "--out", out.to_str().unwrap()])
        .args(["--jobs", &jobs.to_string(), "--quiet"])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let started = Instant::now();
    while finished_runs(&out.join("results.sqlite")) == 0 {
        assert!(started.elapsed() < Duration::from_secs(120), "no run finished in 120 s");
        std::thread::sleep(Duration::from_millis(20));
    }
    child
}

/// A config that cannot be read: the OS error once (it was printed twice).
#[test]
fn a_missing_config_names_the_os_error_once() {
    let out = ibo(&["experiment", "/nonexistent/config.toml"]);
    assert_eq!(out.status.code(), Some(1));
    let text = stderr(&out);
    assert!(text.contains("/nonexistent/config.toml"), "{text}");
    assert_eq!(text.matches("os error 2").count(), 1, "{text}");
}

/// Ctrl-C stops the experiment with a hint where the finished runs are and how to go on (it
/// said nothing); a rerun into the same folder without --resume is refused before the start
/// line, with one hint in the CLI's flags.
#[test]
fn an_interrupted_experiment_says_how_to_go_on() {
    let dir = fresh_dir("interrupt");
    let config = long_config(&dir);
    let out = dir.join("out");
    let child = experiment_in_background(&config, &out, 2);
    // Interrupted once a run is stored, so that the rerun has results to refuse (a fixed wait
    // after the database appeared once came before anything was stored, and the rerun then
    // rightly started afresh).
    let status = Command::new("kill").args(["-INT", &child.id().to_string()]).status().unwrap();
    assert!(status.success());
    let output = child.wait_with_output().unwrap();
    let text = stderr(&output);
    assert_eq!(output.status.code(), Some(130), "{text}");
    let hint = format!(
        "ibo experiment stopped: every finished run is stored in {}; rerun the same command \
         with --resume to go on",
        out.display()
    );
    assert!(text.contains(&hint), "{text}");

    let again = ibo(&["experiment", config.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    let text = stderr(&again);
    assert_eq!(again.status.code(), Some(1), "{text}");
    assert!(!text.contains("conditions x"), "the start line came first: {text}");
    assert!(text.contains("pass --resume to continue them, or another --out"), "{text}");
    assert_eq!(text.matches("resume").count(), 1, "{text}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// A second invocation on a folder that a running `ibo experiment` writes is refused before it
/// reads or writes anything, and the first one ends with every episode of every run stored.
/// (Before, `--resume` deleted the rows of the runs in progress as unfinished, the first run
/// then failed on a UNIQUE constraint or finished with runs missing episodes, and the report
/// did not notice.)
#[test]
fn a_second_invocation_on_a_running_folder_is_refused() {
    let dir = fresh_dir("in-use");
    let config = PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../configs/quick.toml"));
    let text = std::fs::read_to_string(&config).unwrap();
    assert!(text.contains("episodes = 60") && text.contains("runs = 6 "), "update this test");
    let out = dir.join("out");
    let first = experiment_in_background(&config, &out, 1);
    let config = config.to_str().unwrap();
    for extra in [&["--resume"][..], &[]] {
        let args = [&["experiment", config, "--out", out.to_str().unwrap()][..], extra].concat();
        let second = ibo(&args);
        let text = stderr(&second);
        assert_eq!(second.status.code(), Some(1), "{extra:?}: {text}");
        let expected =
            if extra.is_empty() { "already holds results" } else { "is in use by another running" };
        assert!(text.contains(expected), "{extra:?}: {text}");
    }
    let output = first.wait_with_output().unwrap();
    let text = stderr(&output);
    assert!(output.status.success(), "{text}");
    // The start line: "ibo experiment quick: 13 conditions x 6 runs x 60 episodes into ...".
    let conditions: i64 = text
        .split(" conditions x 6 runs")
        .next()
        .and_then(|t| t.rsplit(' ').next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("no start line: {text}"));
    let connection = rusqlite::Connection::open_with_flags(
        out.join("results.sqlite"),
        rusqlite::OpenFlags::SQLITE_OPEN_READ_ONLY,
    )
    .unwrap();
    let count = |sql: &str| -> i64 { connection.query_row(sql, [], |row| row.get(0)).unwrap() };
    let runs = count("SELECT COUNT(*) FROM runs");
    assert_eq!(runs, conditions * 6, "every run of every condition finished");
    assert_eq!(count("SELECT COUNT(*) FROM episodes"), runs * 60, "every episode is stored");
    // The lock went with the process: a resume now finds nothing left to run.
    let again = ibo(&["experiment", config, "--out", out.to_str().unwrap(), "--resume", "--quiet"]);
    assert!(again.status.success(), "{}", stderr(&again));
    let _ = std::fs::remove_dir_all(&dir);
}
