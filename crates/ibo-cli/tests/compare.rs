//! `ibo compare` end to end on a tiny problem: every condition gets a row.

use std::process::Command;

/// Branin with 6 evaluations (4 initial) over 2 seeds: 11 rows in the paper's order, and the
/// library default last. The metrics' default periods exceed the budget except random, so
/// only the random rows can show interactions.
#[test]
fn prints_one_row_per_condition() {
    let output = Command::new(env!("CARGO_BIN_EXE_ibo"))
        .args([
            "compare",
            "--function",
            "branin",
            "--dim",
            "2",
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
    expected.push("baseline log-EI+polish (default)".into());
    assert_eq!(labels, expected, "{text}");
    assert!(text.contains("t(0.975, 1)"), "{text}");
}
