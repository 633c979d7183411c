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

/// Ctrl-C in a sweep says where its runs are and how to go on, as `ibo experiment` does (it
/// stopped with exit 130 and nothing on stderr); a second sweep into the running one's folder
/// is refused.
#[test]
fn an_interrupted_sweep_says_how_to_go_on() {
    use std::process::Stdio;
    use std::time::{Duration, Instant};
    let dir = std::env::temp_dir().join(format!("ibo-sweep-cli-int-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("sweep.toml");
    // Long enough to be running when interrupted.
    let text =
        tiny_sweep().replace("episodes = 12", "episodes = 150").replace("runs = 2", "runs = 25");
    std::fs::write(&file, text).unwrap();
    let out = dir.join("out");
    let child = Command::new(env!("CARGO_BIN_EXE_ibo"))
        .args(["sweep", file.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let started = Instant::now();
    while !out.join("runs").exists() {
        assert!(started.elapsed() < Duration::from_secs(60), "the sweep did not start in 60 s");
        std::thread::sleep(Duration::from_millis(20));
    }
    std::thread::sleep(Duration::from_millis(300));
    // A second sweep into the same folder meanwhile is refused at once: the whole sweep, its
    // report included, is one writer.
    let second = ibo(&["sweep", file.to_str().unwrap(), "--out", out.to_str().unwrap(), "--quiet"]);
    let second_text = String::from_utf8_lossy(&second.stderr);
    assert_eq!(second.status.code(), Some(1), "{second_text}");
    assert!(second_text.contains("is in use by another running"), "{second_text}");
    let status = Command::new("kill").args(["-INT", &child.id().to_string()]).status().unwrap();
    assert!(status.success());
    let output = child.wait_with_output().unwrap();
    let text = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(130), "{text}");
    let hint = format!("ibo sweep stopped: every finished run is stored in {}", out.display());
    assert!(text.contains(&hint), "{text}");
    assert!(text.contains("rerun the same command to go on"), "{text}");
    let _ = std::fs::remove_dir_all(&dir);
}
