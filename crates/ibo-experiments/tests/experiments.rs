//! End-to-end tests of the runner, the store and the report on a tiny CartPole experiment.

use ibo_experiments::store::EpisodeRecord;
use ibo_experiments::{run, write_report, Error, Experiment, RunOptions, Store};
use std::path::{Path, PathBuf};

/// A tiny experiment: 3 baselines-ish conditions and 2 IBO conditions, 2 runs of 12 episodes.
const TINY: &str = r#"
name = "tiny"
seed = 7
episodes = 12
runs = 2

[task]
environment = "cartpole"
representation = "state_basis"

[optimizer]
initial_points = 4
candidates = 32

[baselines]
acquisitions = ["ei", "ucb"]
pi_kappa = 0.01
ucb_lambda = 2.0
strong = true

[interaction]
modes = ["shaping", "mixture"]
metrics = ["regular"]
regular = { every = 4 }

[decision_maker]
dims = 2
step = 0.5
noise_sd = 0.02
"#;

fn tiny() -> Experiment {
    Experiment::from_toml(TINY, "tiny.toml").unwrap()
}

fn fresh_dir(name: &str) -> PathBuf {
    let dir =
        std::env::temp_dir().join(format!("ibo-experiments-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

/// Every row without its wall time (the only number that is not reproducible).
fn rows(dir: &Path) -> Vec<EpisodeRecord> {
    let mut rows = Store::open_existing(dir).unwrap().episodes().unwrap();
    for r in &mut rows {
        r.seconds = 0.0;
    }
    rows
}

#[test]
fn tiny_experiment_end_to_end() {
    let experiment = tiny();
    assert_eq!(experiment.conditions.len(), 5);
    let dir = fresh_dir("end-to-end");
    let outcome = run(&experiment, &dir, &RunOptions::new(2)).unwrap();
    assert!(outcome.complete);
    assert_eq!(outcome.runs_finished, 10);
    let rows = rows(&dir);
    assert_eq!(rows.len(), 5 * 2 * 12);
    // Sources: 4 design episodes, then BO, with the DM at episodes 4 and 8 (every 4).
    let shaping: Vec<&str> = rows
        .iter()
        .filter(|r| r.condition.name() == "shaping-regular" && r.run == 0)
        .map(|r| r.source.name())
        .collect();
    let mut expected = vec!["init"; 4];
    expected.extend(["dm", "bo", "bo", "bo", "dm", "bo", "bo", "bo"]);
    assert_eq!(shaping, expected);
    // best_so_far is the running maximum of the returns.
    for run in rows.chunks(12) {
        let mut best = f64::NEG_INFINITY;
        for r in run {
            best = best.max(r.episode_return);
            assert!((r.best_so_far - best).abs() < 1e-12);
            assert_eq!(r.parameters.len(), 15);
        }
    }
    // The report.
    let files = write_report(&dir, &dir).unwrap();
    let report = std::fs::read_to_string(&files.markdown).unwrap();
    for needle in [
        "| baseline EI | 2 |",
        "| mixture / regular IM | 2 | 2.0 |",
        "## The paper's claims",
        "Mann-Whitney",
        "![(b) shaping",
    ] {
        assert!(report.contains(needle), "missing {needle:?} in\n{report}");
    }
    // The whole text as a reader sees it, but for the wall time (the one number that differs
    // between runs) and the results folder's path.
    let stable: String = report
        .lines()
        .filter(|line| !line.starts_with("Wall time:"))
        .map(|line| line.replace(&dir.display().to_string(), "[DIR]"))
        .collect::<Vec<_>>()
        .join("\n");
    insta::assert_snapshot!("tiny_report_md", stable);
    for stem in ["shaping", "mixture", "baselines", "final-returns"] {
        let png = std::fs::read(dir.join(format!("{stem}.png"))).unwrap();
        assert_eq!(&png[1..4], b"PNG", "{stem}");
        assert!(png.len() < 250_000, "{stem}.png is {} bytes", png.len());
        let svg = std::fs::read_to_string(dir.join(format!("{stem}.svg"))).unwrap();
        assert!(
            svg.starts_with("<svg")
                && svg.contains("final best return") == (stem == "final-returns")
        );
    }
    assert!(!dir.join("preference.png").exists(), "no preference condition, no panel");
    let csv = std::fs::read_to_string(dir.join("final_returns.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 10);
    let store = Store::open_existing(&dir).unwrap();
    store.export_csv(&dir.join("episodes.csv"), &["a,b".to_string()]).unwrap();
    let episodes = std::fs::read_to_string(dir.join("episodes.csv")).unwrap();
    assert!(episodes.starts_with("condition,run,episode,source,return,best_so_far,seconds,\"a,b\""));
    assert_eq!(episodes.lines().count(), 1 + 120);
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The same config and seed give the same numbers with 1 and with 2 worker threads.
#[test]
fn numbers_do_not_depend_on_jobs() {
    let experiment = tiny();
    let (one, two) = (fresh_dir("jobs-1"), fresh_dir("jobs-2"));
    run(&experiment, &one, &RunOptions::new(1)).unwrap();
    run(&experiment, &two, &RunOptions::new(2)).unwrap();
    assert_eq!(rows(&one), rows(&two));
    // Another seed gives other numbers.
    let other = Experiment::from_toml(&TINY.replace("seed = 7", "seed = 8"), "other.toml").unwrap();
    let three = fresh_dir("jobs-seed");
    run(&other, &three, &RunOptions::new(2)).unwrap();
    assert_ne!(rows(&one), rows(&three));
    for d in [one, two, three] {
        std::fs::remove_dir_all(d).unwrap();
    }
}

/// `in_flight = 3`: every run still has its 12 episodes, the DM is asked at tickets that are
/// multiples of 4 (episodes come back in the order started, so tickets are episodes), the
/// points differ from the sequential runs after the design, and two runs agree exactly.
#[test]
fn episodes_in_flight_are_reproducible() {
    let config = TINY.replace("candidates = 32", "candidates = 32\nin_flight = 3");
    let experiment = Experiment::from_toml(&config, "in-flight.toml").unwrap();
    assert!(experiment.conditions.iter().all(|c| c.in_flight() == 3));
    let (a, b, sequential) = (fresh_dir("flight-a"), fresh_dir("flight-b"), fresh_dir("flight-1"));
    run(&experiment, &a, &RunOptions::new(2)).unwrap();
    run(&experiment, &b, &RunOptions::new(1)).unwrap();
    run(&tiny(), &sequential, &RunOptions::new(2)).unwrap();
    let (rows_a, rows_1) = (rows(&a), rows(&sequential));
    assert_eq!(rows_a, rows(&b));
    assert_eq!(rows_a.len(), 5 * 2 * 12);
    let shaping: Vec<&str> = rows_a
        .iter()
        .filter(|r| r.condition.name() == "shaping-regular-q3" && r.run == 0)
        .map(|r| r.source.name())
        .collect();
    let mut expected = vec!["init"; 4];
    expected.extend(["dm", "bo", "bo", "bo", "dm", "bo", "bo", "bo"]);
    assert_eq!(shaping, expected);
    let points = |rows: &[EpisodeRecord]| -> Vec<Vec<f64>> {
        rows.iter().map(|r| r.parameters.clone()).collect()
    };
    assert_eq!(points(&rows_a[..4]), points(&rows_1[..4]), "the same design");
    assert_ne!(points(&rows_a), points(&rows_1), "three in flight ask other points than one");
    let zero = TINY.replace("candidates = 32", "candidates = 32\nin_flight = 0");
    let error = Experiment::from_toml(&zero, "zero.toml").unwrap_err().to_string();
    assert!(error.contains("optimizer.in_flight"), "{error}");

    // `in_flight = [1, 3]`: every condition at both, as conditions of their own; each is the
    // run it is alone (the q = 1 rows are the sequential experiment's, the q = 3 rows the
    // experiment above's).
    let both = TINY.replace("candidates = 32", "candidates = 32\nin_flight = [1, 3]");
    let both = Experiment::from_toml(&both, "both.toml").unwrap();
    assert_eq!(both.conditions.len(), 10);
    let names: Vec<String> = both.conditions.iter().take(2).map(|c| c.name()).collect();
    assert_eq!(names, ["baseline-ei", "baseline-ei-q3"]);
    assert_eq!(both.conditions[1].label(), "baseline EI, 3 in flight");
    let mixed = fresh_dir("flight-both");
    run(&both, &mixed, &RunOptions::new(2)).unwrap();
    let rows_both = rows(&mixed);
    let (mut one, mut three): (Vec<_>, Vec<_>) = (Vec::new(), Vec::new());
    for row in rows_both {
        if row.condition.in_flight() == 3 {
            three.push(row);
        } else {
            one.push(row);
        }
    }
    let key = |r: &EpisodeRecord| (r.condition.base().name(), r.run, r.episode);
    let sorted = |mut rows: Vec<EpisodeRecord>| {
        rows.sort_by_key(key);
        rows.into_iter()
            .map(|r| (key(&r), r.parameters, r.episode_return.to_bits()))
            .collect::<Vec<_>>()
    };
    assert_eq!(sorted(one), sorted(rows_1.clone()));
    assert_eq!(sorted(three), sorted(rows_a.clone()));
    // The report lists the q = 3 conditions as rows of their own.
    write_report(&mixed, &mixed).unwrap();
    let report = std::fs::read_to_string(mixed.join("report.md")).unwrap();
    assert!(report.contains("shaping / regular IM, 3 in flight"), "{report}");
    for (bad, why) in [("[1, 1]", "listed twice"), ("[]", "at least one"), ("[1, 0]", "at least 1")]
    {
        let config =
            TINY.replace("candidates = 32", &format!("candidates = 32\nin_flight = {bad}"));
        let error = Experiment::from_toml(&config, "bad.toml").unwrap_err().to_string();
        assert!(error.contains("optimizer.in_flight") && error.contains(why), "{bad}: {error}");
    }
    for d in [a, b, sequential, mixed] {
        std::fs::remove_dir_all(d).unwrap();
    }
}

/// An interrupted experiment resumes without redoing finished runs and without duplicates,
/// and ends with exactly the rows of an uninterrupted one.
#[test]
fn resume_after_an_interruption() {
    let experiment = tiny();
    let dir = fresh_dir("resume");
    let mut options = RunOptions::new(2);
    options.stop_after_episodes = Some(30); // two runs and a half
    let first = run(&experiment, &dir, &options).unwrap();
    assert!(!first.complete);
    let store = Store::open_existing(&dir).unwrap();
    let finished = store.finished_runs().unwrap().len();
    assert!((1..10).contains(&finished), "{finished} runs finished");
    assert!(store.episode_rows().unwrap() > finished * 12, "an unfinished run left rows");
    drop(store);

    // Without --resume the folder is refused.
    let err = run(&experiment, &dir, &RunOptions::new(2)).unwrap_err();
    assert!(matches!(err, Error::AlreadyExists { .. }), "{err}");
    assert!(err.to_string().contains("resume them"), "{err}");

    let mut resume = RunOptions::new(2);
    resume.resume = true;
    let second = run(&experiment, &dir, &resume).unwrap();
    assert!(second.complete);
    assert_eq!(second.runs_skipped, finished);
    assert_eq!(second.runs_finished, 10 - finished);
    assert!(second.rows_discarded > 0);
    let resumed = rows(&dir);
    assert_eq!(resumed.len(), 120, "no duplicate and no missing rows");

    let reference = fresh_dir("resume-reference");
    run(&experiment, &reference, &RunOptions::new(1)).unwrap();
    assert_eq!(resumed, rows(&reference));

    // Resuming a finished experiment does nothing.
    let third = run(&experiment, &dir, &resume).unwrap();
    assert!(third.complete && third.runs_finished == 0 && third.runs_skipped == 10);
    assert_eq!(rows(&dir).len(), 120);
    for d in [dir, reference] {
        std::fs::remove_dir_all(d).unwrap();
    }
}

/// `--resume` refuses the results of another config and names what differs.
#[test]
fn resume_refuses_another_config() {
    let dir = fresh_dir("mismatch");
    let mut options = RunOptions::new(2);
    options.stop_after_episodes = Some(5);
    run(&tiny(), &dir, &options).unwrap();
    let before = Store::open_existing(&dir).unwrap().episode_rows().unwrap();
    let other = Experiment::from_toml(
        &TINY.replace("runs = 2", "runs = 3").replace("step = 0.5", "step = 0.25"),
        "other.toml",
    )
    .unwrap();
    options.resume = true;
    options.stop_after_episodes = None;
    let err = run(&other, &dir, &options).unwrap_err();
    let message = err.to_string();
    assert!(matches!(err, Error::ConfigMismatch { .. }), "{message}");
    assert!(message.contains("runs") && message.contains("decision_maker.step"), "{message}");
    assert!(message.contains("never mixes"), "{message}");
    assert_eq!(Store::open_existing(&dir).unwrap().episode_rows().unwrap(), before);
    // Comments and formatting do not make a different config.
    let reformatted = format!("# a comment\n{}", TINY.replace("runs = 2", "runs   =   2"));
    let same = Experiment::from_toml(&reformatted, "same.toml").unwrap();
    assert!(run(&same, &dir, &options).unwrap().complete);
    std::fs::remove_dir_all(dir).unwrap();
}

/// Bad configs are rejected before anything runs, naming the file, the key and what is
/// allowed.
#[test]
fn bad_configs_are_rejected_with_the_key_and_what_is_allowed() {
    let cases: Vec<(String, Vec<&str>)> = vec![
        (
            TINY.replace("runs = 2", "runs = 2\nepisodez = 3"),
            vec!["unknown field `episodez`", "expected one of"],
        ),
        (
            TINY.replace("noise_sd = 0.02", "noise_sd = 0.02\ncolour = 1"),
            vec!["unknown field `colour`", "`dims`, `step`, `noise_sd`"],
        ),
        (
            TINY.replace("\"cartpole\"", "\"cartpol\""),
            vec!["`task.environment`", "cartpole, reacher, panda"],
        ),
        (
            TINY.replace("\"state_basis\"", "\"dmp\""),
            vec!["`task.representation`", "\"state_basis\""],
        ),
        (
            TINY.replace("[\"shaping\", \"mixture\"]", "[\"shaping\", \"mix\"]"),
            vec!["`interaction.modes[1]`", "preference, shaping, mixture"],
        ),
        (
            TINY.replace("[\"regular\"]", "[\"regularly\"]"),
            vec!["`interaction.metrics[0]`", "random, regular, improvement"],
        ),
        (
            TINY.replace("[\"ei\", \"ucb\"]", "[\"ei\", \"ucb2\"]"),
            vec!["`baselines.acquisitions[1]`", "ei, pi, ucb"],
        ),
        (
            TINY.replace("[\"ei\", \"ucb\"]", "[\"ucb\"]"),
            vec!["`baselines.acquisitions`", "include \"ei\""],
        ),
        (TINY.replace("runs = 2\n", ""), vec!["missing field `runs`"]),
        // Settings of a metric that is not listed are checked too (epsilon = nan used to run
        // every run and then fail to read its own results).
        (
            TINY.replace(
                "regular = { every = 4 }",
                "regular = { every = 4 }\nrandom = { epsilon = nan }",
            ),
            vec!["`interaction.random`", "epsilon"],
        ),
        (TINY.replace("candidates = 32\n", ""), vec!["missing field `candidates`"]),
        (TINY.replace("runs = 2", "runs = 0"), vec!["`runs` = 0", "at least 1"]),
        (TINY.replace("episodes = 12", "episodes = -5"), vec!["`episodes` = -5", "at least 1"]),
        (
            TINY.replace("every = 4", "every = 0"),
            vec!["`interaction.regular.every` = 0", "at least 1"],
        ),
        (
            TINY.replace("regular = { every = 4 }", ""),
            vec!["`interaction.regular` = missing", "regular = { every = 25 }"],
        ),
        (TINY.replace("dims = 2", "dims = 16"), vec!["`decision_maker.dims` = 16", "1..=15"]),
        (TINY.replace("step = 0.5", "step = 1.5"), vec!["`decision_maker.step` = 1.5", "(0, 1]"]),
        (
            TINY.replace("ucb_lambda = 2.0", "ucb_lambda = -1.0"),
            vec!["`baselines.ucb_lambda`", ">= 0"],
        ),
        (TINY.replace("seed = 7", "seed = \"seven\""), vec!["seed = \"seven\"", "expected u64"]),
        // A run of the design alone made every condition the same (all p = 1).
        (
            TINY.replace("episodes = 12", "episodes = 4"),
            vec!["`episodes` = 4", "must exceed optimizer.initial_points = 4"],
        ),
        // The name is the results folder under results/: it may not leave it.
        (
            TINY.replace("name = \"tiny\"", "name = \"../../escaped\""),
            vec!["`name` = \"../../escaped\"", "plain folder name"],
        ),
        (TINY.replace("name = \"tiny\"", "name = \"\""), vec!["`name` = \"\"", "not empty"]),
        // A metric's settings are shown as written, not as a Rust value.
        (
            TINY.replace(
                "regular = { every = 4 }",
                "regular = { every = 4 }\nrandom = { epsilon = 1.5 }",
            ),
            vec!["`interaction.random` = { epsilon = 1.5 }"],
        ),
    ];
    for (text, needles) in cases {
        let err = Experiment::from_toml(&text, "configs/bad.toml").unwrap_err().to_string();
        assert!(err.starts_with("configs/bad.toml: "), "{err}");
        for needle in needles {
            assert!(err.contains(needle), "missing {needle:?} in: {err}");
        }
    }
    let missing = Experiment::from_file(Path::new("/nonexistent/config.toml")).unwrap_err();
    assert!(missing.to_string().contains("/nonexistent/config.toml"), "{missing}");
}

/// The shipped configs parse, and have the sizes the paper's figures have.
#[test]
fn shipped_configs_are_valid() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs");
    let expect = [("cartpole", 150, 25, 13), ("reacher", 50, 25, 13), ("panda", 50, 10, 13)];
    for (name, episodes, runs, conditions) in expect {
        let e = Experiment::from_file(&root.join(format!("{name}.toml"))).unwrap();
        assert_eq!(
            (e.episodes, e.runs, e.conditions.len()),
            (episodes, runs, conditions),
            "{name}"
        );
        assert_eq!(e.name(), name);
    }
    let quick = Experiment::from_file(&root.join("quick.toml")).unwrap();
    assert_eq!(quick.conditions.len(), 13);
    assert_eq!(ibo_experiments::config::representation_kind(&quick.task()), "state_basis");
}

/// A report of a folder without results says what to run.
#[test]
fn report_without_results_says_what_to_run() {
    let dir = fresh_dir("empty");
    let err = write_report(&dir, &dir).unwrap_err().to_string();
    assert!(err.contains("ibo experiment"), "{err}");
}

/// A failing objective ends a run with the runner's error, which keeps the run loop's error
/// (which evaluation, of what) and the objective's cause; the episodes before it were sent.
#[test]
fn a_failing_objective_ends_the_run_with_its_cause() {
    struct Failing;
    impl ibo_core::Objective for Failing {
        fn evaluate(
            &mut self,
            _x: &[f64],
            context: &ibo_core::EvalContext,
        ) -> Result<f64, ibo_core::ObjectiveError> {
            if context.episode == 5 {
                return Err(ibo_core::ObjectiveError::fatal("the simulator crashed"));
            }
            Ok(context.episode as f64)
        }
        fn describe(&self) -> String {
            "the failing objective".into()
        }
    }
    let experiment = tiny();
    let mut sent = Vec::new();
    let condition = &experiment.conditions[0];
    let error =
        ibo_experiments::runner::run_one(&experiment, &mut Failing, condition, 0, &mut |r| {
            sent.push(r.episode);
            true
        })
        .unwrap_err();
    let mut chain = error.to_string();
    let mut source = std::error::Error::source(&error);
    while let Some(cause) = source {
        chain.push_str(": ");
        chain.push_str(&cause.to_string());
        source = cause.source();
    }
    assert_eq!(
        chain,
        "condition baseline-ei, run 0: evaluation 6 of the failing objective: the simulator crashed"
    );
    assert_eq!(sent, [0, 1, 2, 3, 4]);
}

/// A results folder that is a file, or whose `results.sqlite` is an ibo session file, is
/// refused with one clear message and left untouched.
#[test]
fn foreign_results_folders_are_refused_untouched() {
    let dir = fresh_dir("foreign");
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("a-file");
    std::fs::write(&file, b"x").unwrap();
    let error = run(&tiny(), &file, &RunOptions::new(1)).unwrap_err().to_string();
    assert!(error.contains("is a file, not a folder"), "{error}");
    let session = dir.join("session");
    std::fs::create_dir_all(&session).unwrap();
    let database = session.join("results.sqlite");
    {
        let c = rusqlite::Connection::open(&database).unwrap();
        c.pragma_update(None, "application_id", 0x4942_4f31).unwrap();
        c.execute_batch("CREATE TABLE events (x);").unwrap();
    }
    let before = std::fs::read(&database).unwrap();
    let error = run(&tiny(), &session, &RunOptions::new(1)).unwrap_err().to_string();
    assert!(error.contains("is another database"), "{error}");
    assert_eq!(std::fs::read(&database).unwrap(), before);
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig::with_cases(512))]
    /// Fuzzing the config parser: the tiny config with characters replaced anywhere, or any
    /// text, is accepted or refused with a message, never a panic; an accepted config holds
    /// only valid settings (it builds every condition's session).
    #[test]
    fn any_config_text_is_parsed_without_panic(
        edits in proptest::collection::vec((0usize..2000, proptest::char::any()), 0..4),
        text in ".{0,120}",
    ) {
        let mut config: Vec<char> = TINY.chars().collect();
        for (at, c) in edits {
            let at = at % config.len();
            config[at] = c;
        }
        let config: String = config.into_iter().collect();
        for candidate in [config.as_str(), text.as_str()] {
            if let Ok(experiment) = Experiment::from_toml(candidate, "fuzz.toml") {
                let space = experiment.problem().space();
                for condition in &experiment.conditions {
                    let session = ibo_experiments::runner::session_config(&experiment, &space, condition, 1);
                    proptest::prop_assert!(ibo_interactive::InteractiveOptimizer::new(session).is_ok());
                }
            }
        }
    }
}

/// A results folder written before the improvement metric had a base stored it without
/// `relative_to`, and ran it relative to |best|: read back, it says so. A new config stores
/// its base, so such a folder is refused on resume rather than continued with another metric.
#[test]
fn stores_written_before_the_rate_base_read_as_relative_to_best() {
    use ibo_experiments::Condition;
    use ibo_interactive::{MetricConfig, RateBase};
    let text = TINY
        .replace("metrics = [\"regular\"]", "metrics = [\"improvement\"]")
        .replace("regular = { every = 4 }", "improvement = { window = 4, threshold = 0.1 }");
    let experiment = Experiment::from_toml(&text, "tiny.toml").unwrap();
    let dir = fresh_dir("rate-base");
    let mut options = RunOptions::new(2);
    options.stop_after_episodes = Some(3);
    run(&experiment, &dir, &options).unwrap();
    let base_of = |store: &Store| -> Vec<RateBase> {
        let conditions = store.experiment().unwrap().conditions;
        conditions
            .iter()
            .filter_map(|c| match c {
                Condition::Interactive {
                    settings: MetricConfig::Improvement { relative_to, .. },
                    ..
                } => Some(*relative_to),
                _ => None,
            })
            .collect()
    };
    let store = Store::open_existing(&dir).unwrap();
    assert_eq!(base_of(&store), vec![RateBase::Run, RateBase::Run]);
    // Take the base out of the stored config, as an older version wrote it.
    let json = store.meta("config_json").unwrap().unwrap();
    let old = json.replace(",\"relative_to\":\"run\"", "");
    assert_ne!(old, json);
    store.set_meta("config_json", &old).unwrap();
    assert_eq!(base_of(&store), vec![RateBase::Best, RateBase::Best]);
    drop(store);
    options.resume = true;
    options.stop_after_episodes = None;
    let err = run(&experiment, &dir, &options).unwrap_err();
    assert!(err.to_string().contains("interaction.improvement"), "{err}");
    std::fs::remove_dir_all(dir).unwrap();
}

/// The paper's conditions keep the GP they were calibrated with (one lengthscale, Matern 3/2,
/// and the noise floor of that time), whatever the library's defaults become; the strong baseline is
/// the library's default optimizer.
#[test]
fn paper_conditions_keep_their_gp_and_the_strong_baseline_follows_the_library() {
    use ibo_core::fit::{FitOptions, Lengthscales};
    use ibo_experiments::runner::{optimizer_config, PAPER_NOISE_VARIANCE_BOUNDS};
    let e = tiny();
    let space = e.problem().space();
    assert!(e.conditions.contains(&ibo_experiments::Condition::Strong));
    assert!(e.conditions.len() >= 4, "{:?}", e.conditions);
    for condition in &e.conditions {
        let c = optimizer_config(&e, &space, condition, 3);
        if condition.base() == &ibo_experiments::Condition::Strong {
            let library = ibo_core::OptimizerConfig::new(space.clone());
            assert_eq!(c.fit, library.fit);
            assert_eq!(c.kernel_alternatives, library.kernel_alternatives);
            assert_eq!(c.output_warping, library.output_warping);
            assert_eq!(
                (c.acquisition, c.noisy_acquisition),
                (library.acquisition, library.noisy_acquisition)
            );
        } else {
            assert_eq!(c.kernel, ibo_core::Kernel::Matern32, "{condition:?}");
            assert!(c.kernel_alternatives.is_empty());
            assert_eq!(c.fit.lengthscales, Lengthscales::Isotropic);
            assert!(!c.fit.lengthscale_prior);
            assert_eq!(c.fit.noise_variance_bounds, PAPER_NOISE_VARIANCE_BOUNDS);
            assert_eq!((c.polish_starts, c.local_candidates), (0, 0));
            // The paper's GP standardizes the returns and warps nothing.
            assert_eq!(c.output_warping, ibo_core::OutputWarping::None, "{condition:?}");
            assert_eq!(c.fit.prior_mean, ibo_core::PriorMean::Zero, "{condition:?}");
            // The paper's acquisition at every ask, however noisy the returns.
            assert_eq!(c.noisy_acquisition, None, "{condition:?}");
        }
    }
    assert!(ibo_core::OptimizerConfig::new(space.clone()).noisy_acquisition.is_some());
    assert_ne!(FitOptions::default().noise_variance_bounds, PAPER_NOISE_VARIANCE_BOUNDS);
    assert_ne!(
        ibo_core::OptimizerConfig::new(space.clone()).output_warping,
        ibo_core::OutputWarping::None
    );
}
