//! End-to-end tests of `ibo optimize` in an interactive mode, with the simulated decision
//! maker (the CLI's mock human), and of the rejection of bad interactive settings.

use serde_json::Value;
use std::process::{Command, Output};

fn ibo(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_ibo")).args(args).output().expect("the ibo binary runs")
}

fn json_lines(output: &Output) -> Vec<Value> {
    String::from_utf8_lossy(&output.stdout)
        .lines()
        .map(|line| serde_json::from_str(line).unwrap_or_else(|e| panic!("{e}: {line}")))
        .collect()
}

/// Branin, mixture mode, regular metric every 5, 10 initial points (the default), 25
/// evaluations. Episodes are 0-based in the loop and iterations 1-based on the output: the
/// design is iterations 1-10 (`init`); the metric is first consulted at episode 10 and asks at
/// the multiples of 5, episodes 10, 15, 20 = iterations 11, 16, 21 (`dm`); the rest are `bo`.
#[test]
fn mixture_regular_asks_at_the_expected_episodes() {
    let output = ibo(&[
        "optimize",
        "--function",
        "branin",
        "--mode",
        "mixture",
        "--metric",
        "regular",
        "--every",
        "5",
        "--budget",
        "25",
        "--json",
    ]);
    assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
    let lines = json_lines(&output);
    assert_eq!(lines.len(), 26, "25 evaluations and a summary");
    let mut best = f64::INFINITY;
    for (i, line) in lines[..25].iter().enumerate() {
        let iteration = i + 1;
        assert_eq!(line["iteration"], iteration);
        let expected = match iteration {
            1..=10 => "init",
            11 | 16 | 21 => "dm",
            _ => "bo",
        };
        assert_eq!(line["source"], expected, "iteration {iteration}");
        if expected == "dm" {
            assert_eq!(line["feedback"]["kind"], "mixture", "{line}");
            assert_eq!(line["feedback"]["x_user"], line["x"], "the DM's point is evaluated");
        } else {
            assert!(line.get("feedback").is_none(), "{line}");
        }
        let y = line["y"].as_f64().unwrap();
        best = best.min(y);
        assert!((line["best_y"].as_f64().unwrap() - best).abs() <= 1e-12 * best.abs().max(1.0));
    }
    let summary = &lines[25];
    assert_eq!(summary["summary"], true);
    assert_eq!(summary["mode"], "mixture");
    assert_eq!(summary["interactions"], 3);
    assert!((summary["best_y"].as_f64().unwrap() - best).abs() <= 1e-12 * best.abs().max(1.0));
    assert_eq!(summary["best_x"].as_array().unwrap().len(), 2);
}

/// The human-readable lines mark DM episodes too.
#[test]
fn human_lines_mark_dm_episodes() {
    let output = ibo(&[
        "optimize",
        "--function",
        "branin",
        "--mode",
        "preference",
        "--every",
        "5",
        "--budget",
        "16",
    ]);
    assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
    let text = String::from_utf8_lossy(&output.stdout);
    let dm: Vec<&str> = text.lines().filter(|l| l.contains(" dm ")).collect();
    assert_eq!(dm.len(), 2, "{text}");
    assert!(dm[0].starts_with("[  11/16] dm") && dm[0].ends_with("(preference)"), "{text}");
    assert!(text.contains("2 interactions (preference mode)"), "{text}");
}

/// Each bad setting is rejected with a message naming its flag, before any evaluation
/// (nothing on stdout).
#[test]
fn bad_interactive_settings_are_rejected_before_running() {
    let cases: [(&[&str], &str); 8] = [
        (&["--sigma-pref", "0"], "--sigma-pref"),
        (&["--sigma-pref", "-0.5"], "--sigma-pref"),
        (&["--metric", "random", "--epsilon", "1.5"], "--epsilon"),
        (&["--metric", "random", "--epsilon", "-0.1"], "--epsilon"),
        (&["--every", "0"], "--every"),
        (&["--metric", "improvement", "--window", "0"], "--window"),
        (&["--metric", "improvement", "--relative-to", "mean"], "--relative-to"),
        (&["--mode", "sometimes"], "--mode"),
    ];
    for (extra, flag) in cases {
        let mut args =
            vec!["optimize", "--function", "branin", "--mode", "mixture", "--budget", "3"];
        args.extend_from_slice(extra);
        let output = ibo(&args);
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert!(!output.status.success(), "{extra:?} was accepted");
        assert!(stderr.starts_with("error: ") && stderr.contains(flag), "{extra:?}: {stderr}");
        assert!(output.stdout.is_empty(), "{extra:?} ran before failing");
    }
}

/// An external objective has no known optimum: an interactive mode needs --dm-ref, checked
/// before the command is started (`false` would fail if it were run).
#[test]
fn objective_command_needs_a_dm_reference() {
    let base = ["optimize", "--objective-cmd", "false", "--bounds", "0:1,0:1", "--budget", "12"];
    let output = ibo(&[&base[..], &["--mode", "shaping"]].concat());
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(!output.status.success() && stderr.contains("--dm-ref"), "{stderr}");
    let output = ibo(&[&base[..], &["--mode", "shaping", "--dm-ref", "0.5"]].concat());
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(!output.status.success() && stderr.contains("2 parameters"), "{stderr}");
}

/// `ibo optimize --env cartpole` optimizes the local simulator through the same loop: the
/// DM episodes fall where the metric says, returns are CartPole's (whole numbers of steps,
/// at most 500), and the summary reports the interactions.
#[test]
fn optimize_runs_a_local_environment() {
    let output = ibo(&[
        "optimize",
        "--env",
        "cartpole",
        "--mode",
        "mixture",
        "--budget",
        "60",
        "--every",
        "10",
        "--candidates",
        "128",
        "--json",
    ]);
    assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
    let lines = json_lines(&output);
    assert_eq!(lines.len(), 61);
    for line in &lines[..60] {
        let y = line["y"].as_f64().unwrap();
        assert!((1.0..=500.0).contains(&y) && y.fract().abs() < 1e-12, "{line}");
        assert_eq!(line["x"].as_array().unwrap().len(), 15);
    }
    let dm: Vec<u64> = lines[..60]
        .iter()
        .filter(|l| l["source"] == "dm")
        .map(|l| l["iteration"].as_u64().unwrap())
        .collect();
    assert_eq!(dm, [11, 21, 31, 41, 51], "the regular metric every 10 after 10 initial");
    assert_eq!(lines[60]["interactions"], 5);
    // A task has its own bounds.
    let output = ibo(&["optimize", "--env", "reacher", "--bounds", "0:1", "--budget", "3"]);
    assert!(!output.status.success());
    assert!(String::from_utf8_lossy(&output.stderr).contains("--bounds"));
}

/// The metric's and the simulated decision maker's flags without an interactive mode were
/// ignored: now they are refused, naming them and the modes that use them, before anything
/// runs.
#[test]
fn interactive_settings_without_an_interactive_mode_are_refused() {
    let cases: [(&[&str], &str); 3] = [
        (&["--dm-step", "0.3"], "--dm-step belongs to the interactive modes"),
        (&["--every", "5", "--dm-dims", "1"], "--every, --dm-dims belong to the interactive modes"),
        (
            &["--mode", "baseline", "--metric", "improvement"],
            "--metric belongs to the interactive modes",
        ),
    ];
    for (extra, named) in cases {
        let args = [&["optimize", "--function", "branin", "--budget", "3"][..], extra].concat();
        let output = ibo(&args);
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert!(!output.status.success(), "{extra:?} was accepted");
        assert!(stderr.contains(named), "{extra:?}: {stderr}");
        assert!(stderr.contains("add --mode preference, shaping or mixture"), "{stderr}");
        assert!(output.stdout.is_empty(), "{extra:?} ran before failing");
    }
    let shaping = ibo(&[
        "optimize",
        "--function",
        "branin",
        "--budget",
        "12",
        "--mode",
        "shaping",
        "--every",
        "5",
        "--dm-step",
        "0.3",
        "--json",
    ]);
    assert!(shaping.status.success(), "{}", String::from_utf8_lossy(&shaping.stderr));
}

/// `--kappa` is EI's, log-EI's and PI's margin and `--lambda` UCB's weight: the other one was
/// dropped silently, and is refused now. `auto` (the default) takes both, except `--lambda`
/// where its UCB is off (an interactive mode, `--augmented-ei`).
#[test]
fn the_parameter_of_another_acquisition_is_refused() {
    let base = ["optimize", "--function", "branin", "--budget", "12", "--json"];
    let refused: [(&[&str], &str); 4] = [
        (&["--acquisition", "ei", "--lambda", "3"], "ei takes the margin --kappa"),
        (&["--acquisition", "ucb", "--kappa", "0.1"], "--acquisition ucb takes --lambda"),
        (&["--lambda", "3", "--mode", "mixture"], "an interactive --mode asks by log-EI"),
        (&["--lambda", "3", "--augmented-ei"], "drop --lambda, or drop --augmented-ei"),
    ];
    for (extra, message) in refused {
        let output = ibo(&[&base[..], extra].concat());
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert!(!output.status.success() && stderr.contains(message), "{extra:?}: {stderr}");
        assert!(output.stdout.is_empty(), "{extra:?} ran before failing");
    }
    for extra in [
        &["--acquisition", "ucb", "--lambda", "3"][..],
        &["--kappa", "0.01"],
        &["--lambda", "3", "--kappa", "0.01"],
    ] {
        let output = ibo(&[&base[..], extra].concat());
        assert!(output.status.success(), "{extra:?}: {}", String::from_utf8_lossy(&output.stderr));
    }
    let negative = ibo(&[&base[..], &["--acquisition", "ucb", "--lambda", "-1"]].concat());
    let stderr = String::from_utf8_lossy(&negative.stderr);
    assert!(!negative.status.success() && stderr.contains("--lambda"), "{stderr}");
}
