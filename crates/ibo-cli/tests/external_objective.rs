//! `ibo optimize --objective-cmd` end to end with the README's Python example
//! (examples/objective.py), and the CLI's errors for bad arguments.

use std::process::Command;

fn ibo() -> Command {
    Command::new(env!("CARGO_BIN_EXE_ibo"))
}

fn example() -> String {
    format!("python3 {}/../../examples/objective.py", env!("CARGO_MANIFEST_DIR"))
}

/// The example's maximum is 0 at (0.3, -0.2); 20 evaluations get within 1e-2, and the JSON
/// lines carry every field the README documents.
#[test]
fn readme_example_objective_is_optimized() {
    let out = ibo()
        .args(["optimize", "--objective-cmd", &example(), "--bounds", "-1:1,-1:1"])
        .args(["--budget", "20", "--init", "6", "--seed", "1", "--json"])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let lines: Vec<serde_json::Value> = String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 21);
    for (i, line) in lines[..20].iter().enumerate() {
        assert_eq!(line["iteration"].as_u64().unwrap() as usize, i + 1);
        for field in ["x", "y", "best_y", "ask_seconds", "source"] {
            assert!(line.get(field).is_some(), "missing {field} in {line}");
        }
        let expected = if i < 6 { "init" } else { "bo" };
        assert_eq!(line["source"], expected);
    }
    let summary = &lines[20];
    assert_eq!(summary["summary"], true);
    let best = summary["best_y"].as_f64().unwrap();
    assert!(best > -1e-2 && best <= 0.0, "best {best}");
    let x = summary["best_x"].as_array().unwrap();
    assert!((x[0].as_f64().unwrap() - 0.3).abs() < 0.1);
    // The summary carries every setting of the run, as the library reads them back, and the
    // last fit's model.
    let config: ibo_core::OptimizerConfig =
        serde_json::from_value(summary["optimizer"].clone()).expect("the settings read back");
    let space = ibo_core::Space::parse_bounds("-1:1,-1:1").unwrap();
    let mut expected = ibo_core::OptimizerConfig::new(space);
    expected.direction = ibo_core::Direction::Maximize;
    expected.initial_points = 6;
    expected.seed = 1;
    assert_eq!(config, expected);
    let model = &summary["model"];
    assert!(["matern32", "matern52"].contains(&model["kernel"].as_str().unwrap()), "{model}");
    let lengthscales = model["hyperparameters"]["lengthscales"].as_array().unwrap();
    assert_eq!(lengthscales.len(), 2, "{model}");
    assert!(model["hyperparameters"]["noise_variance"].as_f64().unwrap() > 0.0, "{model}");
    let power = model["output_warping_power"].as_f64().unwrap();
    assert!((0.0..=2.0).contains(&power), "{model}");
}

fn fails_with(args: &[&str], needle: &str) {
    let out = ibo().args(args).output().unwrap();
    assert!(!out.status.success(), "{args:?} should fail");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains(needle), "{args:?}: stderr was {stderr}");
}

/// Bad arguments are errors on stderr with a non-zero exit, before anything runs.
#[test]
fn bad_arguments_are_refused() {
    fails_with(&["optimize", "--function", "branin", "--budget", "0"], "--budget");
    fails_with(&["optimize", "--function", "branin", "--budget", "-3"], "--budget");
    fails_with(&["optimize", "--function", "nosuch"], "unknown function");
    fails_with(&["optimize", "--function", "branin", "--bounds", "1:0,0:1"], "lower < upper");
    fails_with(&["optimize", "--function", "branin", "--bounds", "0:1"], "--bounds gives 1");
    fails_with(&["optimize", "--objective-cmd", "true"], "--bounds");
    fails_with(&["optimize", "--function", "branin", "--kernel", "cosine"], "unknown kernel");
    fails_with(&["optimize", "--function", "branin", "--acquisition", "ts"], "unknown acquisition");
    fails_with(&["optimize", "--function", "branin", "--prior-mean", "linear"], "--prior-mean");
    fails_with(
        &["optimize", "--function", "branin", "--acquisition", "ucb", "--augmented-ei"],
        "EI and log-EI only",
    );
}

/// Each prior mean runs, and the paper's (zero) asks other points than the default once the
/// GP takes over: the flag reaches the optimizer.
#[test]
fn the_prior_mean_flag_reaches_the_optimizer() {
    let points = |mean: &str| -> Vec<serde_json::Value> {
        let out = ibo()
            .args(["optimize", "--function", "branin", "--budget", "14", "--init", "6"])
            .args(["--seed", "2", "--json", "--prior-mean", mean])
            .output()
            .unwrap();
        assert!(out.status.success(), "{mean}: {}", String::from_utf8_lossy(&out.stderr));
        String::from_utf8(out.stdout)
            .unwrap()
            .lines()
            .map(|l| serde_json::from_str::<serde_json::Value>(l).unwrap())
            .filter_map(|v| v.get("x").cloned())
            .collect()
    };
    let (zero, default) = (points("zero"), points("alternating"));
    let constant = points("constant");
    assert_eq!(zero.len(), 14);
    assert_eq!(zero[..6], default[..6], "the design does not depend on the mean");
    assert_ne!(zero, default);
    assert_ne!(zero, constant);
}

/// An objective that dies after its first answer stops the run with a clear message.
#[test]
fn objective_that_exits_is_reported() {
    let cmd = "python3 -c \"import sys,json; sys.stdin.readline(); print(json.dumps({'y': 1.0}), flush=True)\"";
    let out = ibo()
        .args(["optimize", "--objective-cmd", cmd, "--bounds", "0:1", "--budget", "5"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("evaluation 2"), "{stderr}");
}

/// Every way an objective command can fail ends the run with the same kind of message: which
/// evaluation, of what, and the cause; the evaluations before it were all printed (nothing
/// recorded is lost). Each command answers 2 points well, then fails on the third.
#[test]
fn every_failing_objective_ends_the_run_with_its_cause() {
    let good = "import sys, json\nfor i, line in enumerate(sys.stdin):\n    if i == 2:\n        FAIL\n    print(json.dumps({'y': 1.0}), flush=True)\n";
    let cases = [
        ("sys.exit(3)", "ended (exit status: 3)"),
        ("print('not json', flush=True)", "not a valid answer"),
        ("print('{\"y\": NaN}', flush=True)", "not a finite number"),
        ("import time; time.sleep(30)", "did not answer within 1 s"),
    ];
    let dir = std::env::temp_dir().join(format!("ibo-failing-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for (index, (fail, cause)) in cases.iter().enumerate() {
        let script = dir.join(format!("objective{index}.py"));
        std::fs::write(&script, good.replace("FAIL", fail)).unwrap();
        let command = format!("python3 '{}'", script.display());
        let out = ibo()
            .args(["optimize", "--objective-cmd", &command, "--bounds", "0:1,0:1"])
            .args(["--budget", "5", "--objective-timeout", "1", "--json"])
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{fail}: {stderr}");
        assert!(
            stderr.contains("error: evaluation 3 of the objective command: ")
                && stderr.matches(cause).count() == 1,
            "{fail}: {stderr}"
        );
        let printed = String::from_utf8_lossy(&out.stdout).lines().count();
        assert_eq!(printed, 2, "{fail}: both evaluations before the failure were printed");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// SIGTERM (and Ctrl-C's SIGINT, handled alike) to `ibo optimize` ends the objective
/// command's whole process group with it: the command runs in a group of its own, which a
/// terminal's signal does not reach, and a background process it started outlived ibo. ibo
/// exits with 128 + 15, and the lines it printed before stay.
#[cfg(unix)]
#[test]
fn a_terminated_run_ends_the_objective_commands_processes() {
    use std::io::{BufRead, BufReader};
    use std::process::Stdio;
    let dir = std::env::temp_dir().join(format!("ibo-cli-sigterm-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let pid_file = dir.join("background.pid");
    let command = format!(
        "sleep 300 & echo $! >> {}; while read line; do sleep 0.2; echo '{{\"y\": 1.5}}'; done",
        pid_file.display()
    );
    for workers in ["1", "2"] {
        let _ = std::fs::remove_file(&pid_file);
        let mut run = ibo()
            .args(["optimize", "--objective-cmd", &command, "--bounds", "0:1,0:1"])
            .args(["--budget", "50", "--workers", workers, "--json"])
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        let mut lines = BufReader::new(run.stdout.take().unwrap()).lines();
        let first = lines.next().expect("a first evaluation").unwrap();
        assert!(first.contains("\"y\":1.5"), "{first}");
        // Every copy of the command has started its background process.
        let copies: usize = workers.parse().unwrap();
        let mut pids: Vec<i32> = Vec::new();
        for _ in 0..250 {
            pids = std::fs::read_to_string(&pid_file)
                .unwrap_or_default()
                .lines()
                .filter_map(|l| l.trim().parse().ok())
                .collect();
            if pids.len() == copies {
                break;
            }
            std::thread::sleep(std::time::Duration::from_millis(20));
        }
        assert_eq!(pids.len(), copies, "workers {workers}: background pids {pids:?}");
        let status = Command::new("kill").args(["-TERM", &run.id().to_string()]).status();
        assert!(status.unwrap().success());
        let exit = run.wait().unwrap();
        assert_eq!(exit.code(), Some(143), "workers {workers}: {exit:?}");
        for pid in pids {
            let gone = (0..100).any(|_| {
                let alive = std::fs::read_to_string(format!("/proc/{pid}/stat"))
                    .is_ok_and(|stat| !stat.contains(") Z "));
                if alive {
                    std::thread::sleep(std::time::Duration::from_millis(20));
                }
                !alive
            });
            assert!(gone, "workers {workers}: the command's background process {pid} outlived ibo");
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}
