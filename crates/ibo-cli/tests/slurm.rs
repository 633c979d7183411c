//! The scale-out recipe on Slurm: `ibo optimize --objective-cmd "srun ..." --workers 3` on the
//! one-node cluster of tools/slurm/one-node-cluster.sh. Ignored by `cargo test`: it needs that
//! cluster, which scripts/slurm-test.sh starts in a private network namespace and then runs
//! this test with `--ignored` and SLURM_CONF set.

use serde_json::Value;
use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};

/// Each copy is one Slurm job (`srun` outside an allocation): the evaluations run in three
/// jobs at once; a job cancelled mid-run (`scancel`, as a preemption would) is a copy that died:
/// its point is handed to a new job and the run still tells all 12 values, each its own.
#[test]
#[ignore = "needs the one-node Slurm cluster that scripts/slurm-test.sh starts"]
fn workers_run_as_slurm_jobs() {
    let conf = std::env::var("SLURM_CONF").expect("scripts/slurm-test.sh sets SLURM_CONF");
    assert!(std::path::Path::new(&conf).exists(), "{conf}");
    let dir = std::env::temp_dir().join(format!("ibo-slurm-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let script = dir.join("objective.py");
    std::fs::write(
        &script,
        r#"import json, os, sys, time
log = open(os.path.join(sys.argv[1], "jobs"), "a")
for line in sys.stdin:
    x = json.loads(line)["x"]
    print(os.environ["SLURM_JOB_ID"], file=log, flush=True)
    time.sleep(0.3)
    print(json.dumps({"y": (x[0] - 0.3) ** 2 + (x[1] - 0.7) ** 2}), flush=True)
"#,
    )
    .unwrap();
    let command =
        format!("srun --ntasks=1 --unbuffered python3 {} {}", script.display(), dir.display());
    let mut child = Command::new(env!("CARGO_BIN_EXE_ibo"))
        .args(["optimize", "--objective-cmd", &command, "--bounds", "0:1,0:1", "--minimize"])
        .args(["--workers", "3", "--budget", "12", "--init", "6", "--json"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut reader = BufReader::new(child.stdout.take().unwrap());
    let mut lines = Vec::new();
    for _ in 0..3 {
        let mut line = String::new();
        reader.read_line(&mut line).unwrap();
        lines.push(line);
    }
    let jobs = std::fs::read_to_string(dir.join("jobs")).unwrap();
    let victim = jobs.lines().last().unwrap().to_string();
    assert!(Command::new("scancel").arg(&victim).status().unwrap().success());
    for line in reader.lines() {
        lines.push(line.unwrap() + "\n");
    }
    let mut stderr = String::new();
    std::io::Read::read_to_string(&mut child.stderr.take().unwrap(), &mut stderr).unwrap();
    assert!(child.wait().unwrap().success(), "{stderr}");
    let parsed: Vec<Value> = lines.iter().map(|l| serde_json::from_str(l).unwrap()).collect();
    assert_eq!(parsed.len(), 13, "12 evaluations and the summary; stderr: {stderr}");
    for line in &parsed[..12] {
        let x: Vec<f64> =
            line["x"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
        let y = (x[0] - 0.3).powi(2) + (x[1] - 0.7).powi(2);
        assert!((line["y"].as_f64().unwrap() - y).abs() < 1e-12, "{line}");
    }
    assert!(stderr.contains("was lost"), "the cancelled job was noticed: {stderr}");
    let jobs = std::fs::read_to_string(dir.join("jobs")).unwrap();
    let distinct: std::collections::BTreeSet<&str> = jobs.lines().collect();
    assert!(distinct.len() >= 4, "three jobs and one in place of the cancelled: {distinct:?}");
    std::fs::remove_dir_all(&dir).unwrap();
}
