//! The DM-quality sweep and the rollout decision maker's config, end to end on tiny runs.

use ibo_experiments::report::Analysis;
use ibo_experiments::sweep::Sweep;
use ibo_experiments::{Baseline, Condition, Error, Experiment, RunOptions, Store};
use std::path::PathBuf;

/// A tiny sweep: reacher-near, 3 runs of 12 episodes, mixture / regular, two knobs.
const TINY: &str = r#"
name = "tiny-sweep"
seed = 3
episodes = 12
runs = 3

[task]
environment = "reacher-near"
representation = "time_basis"

[optimizer]
initial_points = 4
candidates = 32

[baselines]
acquisitions = ["ei"]
pi_kappa = 0.01
ucb_lambda = 2.0
strong = false

[interaction]
modes = ["mixture"]
metrics = ["regular"]
regular = { every = 3 }

[decision_maker]
kind = "rollout"
dims = 2
step = 0.5
noise_sd = 0.02
error_rate = 0.1

[sweep]
step = [0.25, 0.5]
error_rate = [0.0, 0.1, 0.5]
"#;

fn fresh_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("ibo-sweep-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// The sweep runs each distinct DM setting once (the base setting appears in both knobs),
/// reports the paired gain over EI that the stores hold, and draws the figure.
#[test]
fn a_tiny_sweep_reports_the_paired_gains() {
    let dir = fresh_dir("tiny");
    let file = dir.join("sweep.toml");
    std::fs::write(&file, TINY).unwrap();
    let sweep = Sweep::from_file(&file).unwrap();
    let out = dir.join("out");
    let results = sweep.run(&out, 2, false).unwrap();
    let settings = std::fs::read_dir(out.join("runs")).unwrap().count();
    assert_eq!(settings, 5, "EI, step 0.25, the base, error 0 and error 0.5");
    assert_eq!(results.len(), 2);
    let (_, error_points) = &results[1];
    assert_eq!(error_points.len(), 3);
    // The base setting's point is the same in both knobs (one store).
    let (a, b) = (&results[0].1[1], &error_points[1]);
    assert_eq!((a.value, b.value), (0.5, 0.1));
    assert_eq!((a.gain, a.half_width, a.ei_mean), (b.gain, b.half_width, b.ei_mean));
    // The gain is the mean paired difference of final best returns, read back from the store.
    // EI ran once, in its own store; the settings' stores hold the IBO condition alone.
    let base = out.join("runs").join("rollout-step0.5-noise0.02-error0.1-dims2");
    let analysis = Analysis::load(&base).unwrap();
    assert!(analysis.finals(&Condition::Baseline(Baseline::Ei)).is_empty());
    // Each store says which conditions it ran, so its own report does not miss the other.
    let ran = |dir: PathBuf| Store::open_existing(&dir).unwrap().experiment().unwrap().conditions;
    assert_eq!(ran(base.clone()), vec![sweep.condition.clone()]);
    assert_eq!(ran(out.join("runs").join("ei")), vec![Condition::Baseline(Baseline::Ei)]);
    let ei_store = Analysis::load(&out.join("runs").join("ei")).unwrap();
    assert!(ei_store.finals(&sweep.condition).is_empty());
    let ei = ei_store.finals(&Condition::Baseline(Baseline::Ei));
    assert_eq!(ei.len(), 3);
    let ibo = analysis.finals(&sweep.condition);
    // The same base config run as one experiment, both conditions in one store, gives the
    // same runs: EI and the IBO condition do not depend on each other.
    let base_toml = TINY.split("[sweep]").next().unwrap();
    let full = Experiment::from_toml(base_toml, "sweep.toml").unwrap();
    let full_dir = dir.join("full");
    ibo_experiments::run(&full, &full_dir, &RunOptions::new(2)).unwrap();
    let full = Analysis::load(&full_dir).unwrap();
    assert_eq!(full.finals(&Condition::Baseline(Baseline::Ei)), ei);
    assert_eq!(full.finals(&sweep.condition), ibo);
    let gain: f64 = ibo.iter().zip(&ei).map(|(a, b)| a - b).sum::<f64>() / ei.len() as f64;
    assert!((error_points[1].gain - gain).abs() < 1e-9, "{} vs {gain}", error_points[1].gain);
    assert!(error_points.iter().all(|p| p.half_width.is_finite() && p.runs == 3));
    let report = sweep.write(&out, &results).unwrap();
    let text = std::fs::read_to_string(report).unwrap();
    assert!(text.contains("| error_rate | gain over EI |"), "{text}");
    assert!(std::fs::metadata(out.join("dm-quality.png")).unwrap().len() > 1000);
    assert!(std::fs::read_to_string(out.join("dm-quality.svg")).unwrap().contains("<polyline"));
    // A second call finds every setting finished and changes nothing.
    let again = sweep.run(&out, 2, false).unwrap();
    assert_eq!(again, results);
}

/// Bad sweep files are refused with the key to fix.
#[test]
fn bad_sweep_files_are_refused() {
    let dir = fresh_dir("bad");
    let cases = [
        (
            TINY.replace("[sweep]\nstep = [0.25, 0.5]\nerror_rate = [0.0, 0.1, 0.5]\n", ""),
            "[sweep]",
        ),
        (TINY.replace("step = [0.25, 0.5]", "speed = [1]"), "sweep.speed"),
        (TINY.replace("step = [0.25, 0.5]", "step = []"), "sweep.step"),
        (
            TINY.replace("modes = [\"mixture\"]", "modes = [\"mixture\", \"shaping\"]"),
            "one IBO condition",
        ),
        (TINY.replace("error_rate = [0.0, 0.1, 0.5]", "error_rate = [2.0]"), "sweep.error_rate"),
        (TINY.replace("step = [0.25, 0.5]", "dims = [1.5]"), "whole numbers"),
        (TINY.replace("step = [0.25, 0.5]", "step = [0.25, 0.25]"), "listed twice"),
        (TINY.replace("step = [0.25, 0.5]", "dims = [20]"), "sweep.dims"),
        // Baselines other than EI were dropped silently.
        (
            TINY.replace("acquisitions = [\"ei\"]", "acquisitions = [\"ei\", \"pi\"]"),
            "EI baseline alone",
        ),
        (TINY.replace("strong = false", "strong = true"), "strong = false"),
    ];
    for (i, (text, needle)) in cases.iter().enumerate() {
        let file = dir.join(format!("bad{i}.toml"));
        std::fs::write(&file, text).unwrap();
        let error = Sweep::from_file(&file).unwrap_err().to_string();
        assert!(error.contains(needle), "case {i}: {error}");
    }
}

/// The DM settings of an experiment: the rollout DM needs a task it reads, an error rate needs
/// the rollout DM, and an old config without `kind` is the oracle with the same fingerprint.
#[test]
fn decision_maker_kinds_are_checked() {
    let experiment = TINY.split("[sweep]").next().unwrap().to_string();
    let ok = Experiment::from_toml(&experiment, "x.toml").unwrap();
    assert!(ok.decision_maker.error_rate > 0.0);
    // `panda` has a time basis of velocities, which the rollout DM does not read.
    let panda = experiment.replace("reacher-near", "panda");
    let error = Experiment::from_toml(&panda, "x.toml").unwrap_err();
    assert!(
        matches!(&error, Error::ConfigValue { key, .. } if key == "decision_maker.kind"),
        "{error}"
    );
    let oracle = experiment.replace("kind = \"rollout\"\n", "");
    let error = Experiment::from_toml(&oracle, "x.toml").unwrap_err();
    assert!(error.to_string().contains("rollout"), "{error}");
    let plain = oracle.replace("error_rate = 0.1\n", "");
    let a = Experiment::from_toml(&plain, "x.toml").unwrap();
    let b =
        Experiment::from_toml(&plain.replace("dims = 2", "kind = \"oracle\"\ndims = 2"), "x.toml")
            .unwrap();
    assert_eq!(a.fingerprint(), b.fingerprint(), "the default kind is not written");
}
