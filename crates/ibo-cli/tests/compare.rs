//! `ibo compare` end to end on a tiny problem: every condition gets a row.

use std::process::Command;

/// Branin with 6 evaluations (4 initial) over 2 seeds: 11 rows in the paper's order, and the
/// library default last. No `--dim`: a function of fixed dimension has its own. The metrics' default periods exceed the budget except random, so
/// only the random rows can show interactions.
#[test]
fn prints_one_row_per_condition() {
    let output = Command::new(env!("CARGO_BIN_EXE_ibo"))
        .args([
            "compare",
            "--function",
            "branin",
            "--budget",
            "6",
            "--init",
            "4",
            "--seeds",
            "2",
            "--candidates",
            "64",
            "--threads",
            "1",
        ])
        .output()
        .unwrap();
    assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
    let text = String::from_utf8_lossy(&output.stdout);
    let labels: Vec<&str> = text
        .lines()
        .skip_while(|l| !l.starts_with("condition"))
        .skip(1)
        .take_while(|l| !l.starts_with("wall time"))
        .map(|l| l.split("  ").next().unwrap().trim())
        .collect();
    let mut expected = vec!["baseline EI".to_string()];
    for mode in ["preference", "shaping", "mixture"] {
        for metric in ["random", "regular", "improvement"] {
            expected.push(format!("{mode} / {metric}"));
        }
    }
    expected.push("log-EI/UCB+polish (default)".into());
    assert_eq!(labels, expected, "{text}");
    assert!(text.contains("t(0.975, 1)"), "{text}");
}

/// `ibo bench` refuses settings that would leave a table empty, saying which flag: zero seeds
/// panicked, a budget within the initial design printed NaN.
#[test]
fn bench_refuses_empty_tables() {
    for (args, needle) in [
        (&["--seeds", "0"][..], "--repeats and --seeds must each be at least 1"),
        (&["--repeats", "0"][..], "--repeats and --seeds must each be at least 1"),
        (&["--budget", "10"][..], "--budget must exceed the 10 initial points"),
    ] {
        let output = Command::new(env!("CARGO_BIN_EXE_ibo"))
            .args(["bench", "--skip-timing", "--skip-env"])
            .args(args)
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert_eq!(output.status.code(), Some(1), "{args:?}: {stderr}");
        assert!(stderr.contains(needle), "{args:?}: {stderr}");
    }
}
