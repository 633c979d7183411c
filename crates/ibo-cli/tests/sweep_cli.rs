//! `ibo sweep` end to end on a tiny sweep file: the figure and the report, and a bad file
//! refused with the key to fix and nothing written.

use std::process::Command;

fn ibo(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_ibo")).args(args).output().unwrap()
}

/// The shipped sweep of CartPole, cut down to 2 runs of 12 episodes and two settings.
fn tiny_sweep() -> String {
    let shipped = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../configs/sweep/cartpole-halton.toml"
    ))
    .unwrap();
    let body = shipped.split("[sweep]").next().unwrap();
    let body = body
        .replace("episodes = 150", "episodes = 12")
        .replace("runs = 25", "runs = 2")
        .replace("initial_points = 10", "initial_points = 4")
        .replace("candidates = 1024", "candidates = 32")
        .replace("every = 25", "every = 4");
    format!("{body}[sweep]\nnoise_sd = [0.0, 0.1]\n")
}

#[test]
fn a_tiny_sweep_writes_its_figure_and_report() {
    let dir = std::env::temp_dir().join(format!("ibo-sweep-cli-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("sweep.toml");
    std::fs::write(&file, tiny_sweep()).unwrap();
    let out = dir.join("out");
    let run = ibo(&[
        "sweep",
        file.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--jobs",
        "2",
        "--quiet",
    ]);
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let report = String::from_utf8_lossy(&run.stdout).trim().to_string();
    assert!(report.ends_with("report.md"), "{report}");
    let text = std::fs::read_to_string(&report).unwrap();
    assert!(text.contains("| noise_sd | gain over EI |"), "{text}");
    // The report shows the sweep file as written, [sweep] table included, so the sweep can be
    // redone from it (the table was missing).
    let shown = text.split("```toml\n").nth(1).unwrap().split("\n```").next().unwrap();
    assert_eq!(shown, tiny_sweep().trim_end());
    assert!(out.join("dm-quality.png").exists() && out.join("dm-quality.svg").exists());
    // The two settings' stores and EI's, which runs once.
    assert_eq!(std::fs::read_dir(out.join("runs")).unwrap().count(), 3);

    // A knob that does not exist: exit 1, the key named, nothing written.
    let bad = dir.join("bad.toml");
    std::fs::write(&bad, tiny_sweep().replace("noise_sd = [0.0, 0.1]", "speed = [1.0]")).unwrap();
    let bad_out = dir.join("bad-out");
    let refused = ibo(&["sweep", bad.to_str().unwrap(), "--out", bad_out.to_str().unwrap()]);
    assert!(!refused.status.success());
    let stderr = String::from_utf8_lossy(&refused.stderr);
    assert!(stderr.contains("sweep.speed"), "{stderr}");
    assert!(!bad_out.exists(), "a refused file writes nothing");
    let _ = std::fs::remove_dir_all(&dir);
}
