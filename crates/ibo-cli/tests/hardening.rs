//! Bad input at the command line gets a clear error that names the flag, and loses nothing
//! already recorded: exports never replace a session or another database, absurd durations
//! and NaN settings are refused before anything runs, and the web library's settings are
//! named by their flags.

use std::path::PathBuf;
use std::process::{Command, Output};

fn ibo(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_ibo")).args(args).output().expect("the ibo binary runs")
}

fn stderr(output: &Output) -> String {
    String::from_utf8_lossy(&output.stderr).to_string()
}

fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("ibo-cli-hardening-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// A session file with two episodes, written through the library.
fn session(dir: &std::path::Path) -> PathBuf {
    use ibo_web::SessionStore;
    let path = dir.join("s.sqlite");
    let spec = ibo_web::SpecRequest::default().build().unwrap();
    let mut store = ibo_web::SqliteStore::create(&path, &spec).unwrap();
    for episode in 0..2 {
        let event = ibo_web::Event::Observation {
            ticket: None,
            episode,
            x: vec![0.1; 15],
            y: 10.0,
            source: ibo_interactive::Source::Init,
            seed: 1,
            evaluation_ms: 0.1,
        };
        store.append(&event, "{}").unwrap();
    }
    path
}

/// `ibo session s.sqlite --csv s.sqlite` (and the JSON export, and an export onto another
/// database) is refused, and the session stays readable with both episodes.
#[test]
fn exports_never_replace_a_session_or_a_database() {
    let dir = temp_dir("exports");
    let path = session(&dir);
    let file = path.to_str().unwrap();
    let before = std::fs::read(&path).unwrap();
    for flag in ["--csv", "--json"] {
        let out = ibo(&["session", file, flag, file]);
        assert!(!out.status.success(), "{flag} onto the session was accepted");
        assert!(stderr(&out).contains("is the session file"), "{}", stderr(&out));
        assert_eq!(std::fs::read(&path).unwrap(), before);
    }
    let other = dir.join("other.sqlite");
    std::fs::copy(&path, &other).unwrap();
    let out = ibo(&["session", file, "--csv", other.to_str().unwrap()]);
    assert!(stderr(&out).contains("is an SQLite database"), "{}", stderr(&out));
    let csv = dir.join("out.csv");
    let out = ibo(&["session", file, "--csv", csv.to_str().unwrap()]);
    assert!(out.status.success(), "{}", stderr(&out));
    assert_eq!(std::fs::read_to_string(&csv).unwrap().lines().count(), 3, "header + 2 episodes");
}

/// Durations too long for the clock and NaN metric settings are errors naming the flag (no
/// panic, exit status 1), before any objective or server starts.
#[test]
fn absurd_values_are_refused_with_their_flag() {
    let cases: [(&[&str], &str); 4] = [
        (
            &[
                "optimize",
                "--objective-cmd",
                "cat",
                "--bounds",
                "0:1",
                "--objective-timeout",
                "1.9e19",
            ],
            "--objective-timeout",
        ),
        (&["serve", "--port", "0", "--epsilon", "nan"], "--epsilon"),
        (&["serve", "--port", "0", "--session", "/nonexistent-dir/x.sqlite"], "--session"),
        (&["optimize", "--function", "branin", "--threshold", "nan"], "--threshold"),
    ];
    for (args, flag) in cases {
        let out = ibo(args);
        assert_eq!(out.status.code(), Some(1), "{args:?}: {}", stderr(&out));
        assert!(stderr(&out).contains(flag), "{args:?}: {}", stderr(&out));
    }
}

/// The web library names settings; the CLI names their flags: a resumed session with another
/// seed is refused with the flag to drop.
#[test]
fn settings_are_named_by_their_flags() {
    let dir = temp_dir("flags");
    let path = session(&dir);
    let out = ibo(&["serve", "--port", "0", "--session", path.to_str().unwrap(), "--seed", "3"]);
    assert!(!out.status.success());
    let message = stderr(&out);
    assert!(message.contains("seed 0, not 3") && message.contains("[--seed]"), "{message}");
    // The metric is written as a person writes it (no Rust debug text), and the flags that set
    // it are named, --every among them.
    let out = ibo(&["serve", "--port", "0", "--session", path.to_str().unwrap(), "--every", "5"]);
    let message = stderr(&out);
    assert!(message.contains("metric regular every 25, not regular every 5"), "{message}");
    assert!(message.contains("--every") && !message.contains("Regular {"), "{message}");
    let out = ibo(&[
        "serve",
        "--port",
        "0",
        "--episodes",
        "0",
        "--session",
        dir.join("n.sqlite").to_str().unwrap(),
    ]);
    assert!(
        stderr(&out).contains("invalid episodes") && stderr(&out).contains("[--episodes]"),
        "{}",
        stderr(&out)
    );
}

/// `ibo serve` runs interactive sessions only: its `--help` lists the three interactive modes
/// (it listed baseline, which the page refuses), and `--mode baseline` is refused by the
/// parser with the modes to choose from.
#[test]
fn serve_offers_the_interactive_modes_only() {
    let help = ibo(&["serve", "--help"]);
    let text = String::from_utf8_lossy(&help.stdout);
    let mode = text.split("--mode <MODE>").nth(1).expect("serve --help describes --mode");
    let mode = mode.split("\n      --").next().unwrap();
    assert!(mode.contains("preference") && mode.contains("mixture"), "{mode}");
    assert!(!mode.contains("baseline"), "{mode}");
    let out = ibo(&["serve", "--port", "0", "--mode", "baseline"]);
    assert!(!out.status.success());
    assert!(
        stderr(&out)
            .contains("unknown mode 'baseline'; choose one of: preference, shaping, mixture"),
        "{}",
        stderr(&out)
    );
}

/// The results database of `ibo experiment` given where a session file goes (`ibo session`,
/// `ibo serve --session`) is refused with the command that reads it, and stays as it was.
#[test]
fn an_experiment_database_is_not_taken_for_a_session() {
    let dir = temp_dir("results");
    let store = ibo_experiments::Store::open(&dir).unwrap();
    store.set_meta("note", "made by the test").unwrap();
    drop(store);
    let file = dir.join(ibo_experiments::store::DATABASE);
    let before = std::fs::read(&file).unwrap();
    let path = file.to_str().unwrap();
    for args in [vec!["session", path], vec!["serve", "--session", path, "--port", "0"]] {
        let out = ibo(&args);
        let text = stderr(&out);
        assert_eq!(out.status.code(), Some(1), "{args:?}: {text}");
        assert!(text.contains("is the results database of `ibo experiment`"), "{args:?}: {text}");
        assert!(text.contains(&format!("ibo report {}", dir.display())), "{args:?}: {text}");
        assert!(text.contains("left untouched"), "{args:?}: {text}");
        assert_eq!(std::fs::read(&file).unwrap(), before, "{args:?} changed the file");
    }
    let store = ibo_experiments::Store::open_existing(&dir).unwrap();
    assert_eq!(store.meta("note").unwrap().as_deref(), Some("made by the test"));
}

/// A decision-maker flag that the chosen decision maker would ignore is refused by name before
/// anything runs: the simulated DM's habits with `--dm ros2`, the ROS2 timeout without it.
#[test]
fn decision_maker_flags_of_the_other_kind_are_refused() {
    let base = ["optimize", "--function", "branin", "--budget", "12", "--mode", "mixture"];
    let cases: [(&[&str], &str); 3] = [
        (
            &["--dm", "ros2", "--dm-step", "0.3"],
            "--dm-step belongs to the simulated decision maker",
        ),
        (
            &["--dm", "ros2", "--dm-seed", "4", "--dm-ref", "1,2"],
            "--dm-seed, --dm-ref belong to the simulated decision maker",
        ),
        (&["--dm-timeout", "10"], "--dm-timeout belongs to --dm ros2"),
    ];
    for (extra, message) in cases {
        let args: Vec<&str> = base.iter().chain(extra).copied().collect();
        let out = ibo(&args);
        let text = stderr(&out);
        assert_eq!(out.status.code(), Some(1), "{extra:?}: {text}");
        assert!(text.contains(message), "{extra:?}: {text}");
        assert!(String::from_utf8_lossy(&out.stdout).is_empty(), "{extra:?} ran");
    }
    let fine = ibo(&[&base[..], &["--dm-step", "0.3", "--dm-seed", "4"]].concat());
    assert!(fine.status.success(), "{}", stderr(&fine));
}

/// A flag of another metric than the chosen one, an objective command's timeout without one,
/// and the ROS2 environment's flags without `--env ros2` would be dropped: each is refused by
/// name before anything runs or is stored (serve kept a session file's metric without the
/// `--epsilon` it was given).
#[test]
fn flags_that_would_be_dropped_are_refused() {
    let dir = temp_dir("dropped");
    let session = dir.join("n.sqlite");
    let session = session.to_str().unwrap();
    let branin = ["optimize", "--function", "branin", "--budget", "3"];
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (
            [&branin[..], &["--mode", "mixture", "--metric", "regular", "--epsilon", "0.5"]].concat(),
            "--epsilon belongs to --metric random, and the metric is regular: use --metric random",
        ),
        (
            [&branin[..], &["--mode", "mixture", "--window", "3", "--threshold", "0.5"]].concat(),
            "--window, --threshold belong to --metric improvement, and the metric is regular (the default)",
        ),
        (
            [&branin[..], &["--mode", "mixture", "--metric", "random", "--every", "4"]].concat(),
            "--every belongs to --metric regular, and the metric is random",
        ),
        (
            [&branin[..], &["--objective-timeout", "5"]].concat(),
            "--objective-timeout belongs to --objective-cmd",
        ),
        (
            [&branin[..], &["--episode-timeout", "3", "--namespace", "/x"]].concat(),
            "--namespace, --episode-timeout belong to --env ros2",
        ),
        (
            [&branin[..], &["--mode", "shaping", "--dm", "ros2", "--node-timeout", "2"]].concat(),
            "--node-timeout belongs to --env ros2",
        ),
        (
            vec!["serve", "--epsilon", "0.5", "--session", session, "--port", "0"],
            "--epsilon belongs to --metric random",
        ),
        (
            vec!["serve", "--resend-interval", "2", "--session", session, "--port", "0"],
            "--resend-interval belongs to --env ros2",
        ),
        // A kind of answer the mode does not give.
        (
            vec![
                "optimize", "--function", "branin", "--budget", "14", "--mode", "preference",
                "--dm-step", "0.3", "--dm-noise", "0",
            ],
            "--dm-step, --dm-noise belong to --mode shaping and mixture",
        ),
        (
            vec![
                "optimize", "--function", "branin", "--budget", "14", "--mode", "shaping",
                "--sigma-pref", "0.02",
            ],
            "--sigma-pref belongs to --mode preference and mixture",
        ),
        (
            vec!["serve", "--mode", "shaping", "--sigma-pref", "0.02", "--session", session],
            "--sigma-pref belongs to --mode preference and mixture",
        ),
    ];
    for (args, message) in cases {
        let out = ibo(&args);
        let text = stderr(&out);
        assert_eq!(out.status.code(), Some(1), "{args:?}: {text}");
        assert!(text.contains(message), "{args:?}: {text}");
        assert!(!text.contains("note:"), "{args:?}: a note before the refusal: {text}");
        assert!(String::from_utf8_lossy(&out.stdout).is_empty(), "{args:?} ran");
    }
    assert!(!std::path::Path::new(session).exists(), "a refused serve made its session file");
    let fine = ibo(&[
        "optimize",
        "--function",
        "branin",
        "--budget",
        "14",
        "--mode",
        "mixture",
        "--metric",
        "random",
        "--epsilon",
        "0.5",
    ]);
    assert!(fine.status.success(), "{}", stderr(&fine));
}

/// A reader that closes the pipe early (`ibo ... | head`) ends `ibo` quietly with the status
/// of a process ended by SIGPIPE, 141, as Unix tools do: `ibo env` panicked ("failed printing
/// to stdout") and `ibo optimize` printed "error: episode: Broken pipe".
#[test]
fn a_closed_output_pipe_ends_quietly() {
    let runs: [&[&str]; 2] = [
        &["env", "reacher", "--random", "--json"],
        &["optimize", "--function", "branin", "--budget", "100", "--json"],
    ];
    for args in runs {
        let mut child = Command::new(env!("CARGO_BIN_EXE_ibo"))
            .args(args)
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        // The read end is closed at once: the first or second write fails, long before the
        // run could have written all it has to say into the pipe's buffer.
        drop(child.stdout.take());
        let out = child.wait_with_output().unwrap();
        let text = stderr(&out);
        assert_eq!(out.status.code(), Some(141), "{args:?}: {text}");
        assert!(text.is_empty(), "{args:?}: {text}");
    }
}

/// A budget that ends within the quasi-random design is refused where nothing could differ or
/// nobody would be asked: compare (its rows were all equal), serve (a session that never asks)
/// and the interactive modes of optimize; a baseline run of the design alone stays allowed.
#[test]
fn a_budget_within_the_initial_design_is_refused_where_it_shows_nothing() {
    let dir = temp_dir("budget");
    let session = dir.join("s.sqlite");
    let cases: [(&[&str], &str); 3] = [
        (
            &["compare", "--function", "branin", "--budget", "5", "--seeds", "2"],
            "--budget 5 must exceed --init 10",
        ),
        (
            &["serve", "--episodes", "5", "--session", session.to_str().unwrap(), "--port", "0"],
            "5 episodes must exceed the 10 initial ones",
        ),
        (
            &[
                "optimize",
                "--function",
                "branin",
                "--mode",
                "shaping",
                "--init",
                "20",
                "--budget",
                "5",
            ],
            "--budget 5 must exceed --init 20: --mode shaping asks the decision maker only after",
        ),
    ];
    for (args, message) in cases {
        let out = ibo(args);
        let text = stderr(&out);
        assert_eq!(out.status.code(), Some(1), "{args:?}: {text}");
        assert!(text.contains(message), "{args:?}: {text}");
    }
    assert!(!session.exists(), "a refused serve made its session file");
    for (args, _) in &cases {
        assert!(!stderr(&ibo(args)).contains("note:"), "{args:?}: a note before the refusal");
    }
    let design = ibo(&["optimize", "--function", "branin", "--init", "20", "--budget", "5"]);
    assert!(design.status.success(), "{}", stderr(&design));
    // The regular metric's first ask known in advance: a run that ends before it says so.
    let late = ibo(&["optimize", "--function", "branin", "--mode", "mixture", "--budget", "25"]);
    assert!(late.status.success(), "{}", stderr(&late));
    assert!(stderr(&late).contains("note: the regular metric asks first at evaluation 26"));
    let asked = ibo(&["optimize", "--function", "branin", "--mode", "mixture", "--budget", "26"]);
    assert!(!stderr(&asked).contains("note:"), "{}", stderr(&asked));
    assert!(String::from_utf8_lossy(&asked.stdout).contains("1 interaction (mixture mode)"));
}

/// A resumed session's metric is the base of the metric flags: without `--metric` its kind is
/// the chosen one and its unset values are the stored ones. `--window 30` resumes an
/// improvement session stored with threshold 0.2 (it was read as the regular metric, and with
/// `--metric improvement` as threshold 0.1: a mismatch either way); a flag of another kind
/// names the stored kind.
#[test]
fn a_resumed_sessions_metric_is_the_base_of_its_flags() {
    let dir = temp_dir("resume-metric");
    let path = dir.join("s.sqlite");
    let request = ibo_web::SpecRequest {
        metric: Some(ibo_interactive::MetricConfig::improvement_with(30, 0.2)),
        ..Default::default()
    };
    let store = ibo_web::SqliteStore::create(&path, &request.build().unwrap()).unwrap();
    drop(store);
    let file = path.to_str().unwrap();
    // The metric passes the resume check; the seed, checked after it, does not (so no server
    // starts).
    for metric in [&["--window", "30"][..], &["--metric", "improvement", "--window", "30"]] {
        let args =
            [&["serve", "--port", "0", "--session", file, "--seed", "3"][..], metric].concat();
        let out = ibo(&args);
        let text = stderr(&out);
        assert!(text.contains("seed 0, not 3"), "{metric:?}: {text}");
    }
    let out = ibo(&["serve", "--port", "0", "--session", file, "--window", "10", "--seed", "3"]);
    assert!(stderr(&out).contains("[--metric"), "{}", stderr(&out));
    let out = ibo(&["serve", "--port", "0", "--session", file, "--every", "5"]);
    let text = stderr(&out);
    assert!(text.contains("the metric is improvement (the stored session's)"), "{text}");
}

/// `ibo report` on a sweep's folder says where the sweep's report is (it said to run `ibo
/// experiment` into it).
#[test]
fn report_on_a_sweep_folder_points_to_its_report() {
    let dir = temp_dir("sweep-report");
    std::fs::create_dir_all(dir.join("runs").join("ei")).unwrap();
    let out = ibo(&["report", dir.to_str().unwrap()]);
    let text = stderr(&out);
    assert_eq!(out.status.code(), Some(1), "{text}");
    assert!(text.contains("is the folder of an `ibo sweep`: its report is"), "{text}");
    assert!(text.contains("/runs/NAME"), "{text}");
}
