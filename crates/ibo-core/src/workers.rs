//! N copies of an external objective command, evaluating points in parallel.
//!
//! [`CommandWorkers::spawn`] (`ibo optimize --objective-cmd CMD --workers N`) starts `N` copies
//! of the command, each speaking the JSON-lines protocol of [`crate::external`] one request at a
//! time. A request carries `"worker"` (0-based index of the copy) beside `"x"` and
//! `"iteration"`, so that a copy can pick its robot, GPU or simulator instance. Points go to the
//! first idle copy; values come back in the order they finish.
//!
//! A copy that dies (exits, times out, answers garbage) is restarted for its next request, and
//! the point it was evaluating is handed out once more, to whichever copy is free first
//! ([`Outcome::Reissued`]); if that second attempt dies too, the point is abandoned
//! ([`Outcome::Abandoned`]) and the run goes on. A copy that dies [`RETIRE_AFTER`] times in a
//! row without a value, or cannot be restarted, is retired: it takes no more points. When every
//! copy is retired the command is taken to be broken and [`ConcurrentObjective::wait`] fails.
//! A point the command answers `{"error": ...}` for fails the run as in a sequential run
//! ([`Outcome::Failed`]). Values already told are never touched by any of this. Dropping the
//! workers without [`ConcurrentObjective::finish`] (a run that ended with an error) kills every
//! copy's process group.

use crate::external::{kill_group, ExternalError, ExternalObjective};
use crate::objective::{Completion, ConcurrentObjective, EvalContext, ObjectiveError, Outcome};
use serde_json::{Map, Value};
use std::sync::mpsc::{self, Receiver, Sender};
use std::sync::{Arc, Mutex};
use std::thread::{self, JoinHandle};
use std::time::{Duration, Instant};

/// Deaths of one copy in a row, without a value in between, after which it is retired (a
/// command that cannot run dies at every request; a robot that crashes once is restarted).
pub const RETIRE_AFTER: usize = 2;

/// How often a point is handed out before it is abandoned: once, and once more after its
/// worker died.
const ATTEMPTS: usize = 2;

/// A point on its way to a worker.
struct Job {
    x: Vec<f64>,
    context: EvalContext,
    attempt: usize,
}

/// What a worker thread sends back.
struct Done {
    job: Job,
    result: Result<f64, ExternalError>,
    seconds: f64,
    /// The copy died once too often (or cannot be restarted) and takes no more points.
    retired: bool,
}

/// The process groups of the running copies, one slot per worker, for killing them on drop.
type Groups = Arc<Mutex<Vec<Option<u32>>>>;

/// `N` copies of an objective command (see the [module docs](self)).
pub struct CommandWorkers {
    workers: usize,
    jobs: Option<Sender<Job>>,
    done: Receiver<Done>,
    threads: Vec<JoinHandle<Result<(), ExternalError>>>,
    groups: Groups,
    /// Points submitted (or re-issued) that have not come back as a value, a failure or
    /// abandoned.
    outstanding: usize,
    /// Copies not retired.
    alive: usize,
    restarts: usize,
}

impl CommandWorkers {
    /// Starts `workers` (>= 1) copies of `sh -c command`, each with `timeout` per answer (> 0).
    ///
    /// # Errors
    /// [`ExternalError::Start`] for an empty command, a zero timeout or worker count, or a copy
    /// that cannot be started.
    pub fn spawn(command: &str, workers: usize, timeout: Duration) -> Result<Self, ExternalError> {
        if workers == 0 {
            return Err(ExternalError::Start(
                "the number of workers must be at least 1, e.g. --workers 4".into(),
            ));
        }
        // Start every copy now, so that a command that cannot start fails before any ask.
        let mut copies = Vec::with_capacity(workers);
        for _ in 0..workers {
            copies.push(ExternalObjective::spawn(command, timeout)?);
        }
        let groups: Groups = Arc::new(Mutex::new(copies.iter().map(|c| c.group()).collect()));
        let (jobs, queue) = mpsc::channel::<Job>();
        let queue = Arc::new(Mutex::new(queue));
        let (sender, done) = mpsc::channel();
        let mut threads = Vec::with_capacity(workers);
        for (index, copy) in copies.into_iter().enumerate() {
            let worker = Worker {
                index,
                command: command.to_string(),
                timeout,
                copy: Some(copy),
                deaths_in_a_row: 0,
                groups: Arc::clone(&groups),
                queue: Arc::clone(&queue),
                done: sender.clone(),
            };
            let thread = thread::Builder::new()
                .name(format!("objective-worker-{index}"))
                .spawn(move || worker.run())
                .map_err(|error| {
                    ExternalError::Start(format!("could not start a worker thread: {error}"))
                })?;
            threads.push(thread);
        }
        Ok(Self {
            workers,
            jobs: Some(jobs),
            done,
            threads,
            groups,
            outstanding: 0,
            alive: workers,
            restarts: 0,
        })
    }

    /// How many times a copy died (each is restarted for its next request unless retired).
    pub fn restarts(&self) -> usize {
        self.restarts
    }

    fn send(&mut self, job: Job) -> Result<(), ObjectiveError> {
        let jobs = self.jobs.as_ref().ok_or_else(|| {
            ObjectiveError::fatal("the objective's workers were already finished")
        })?;
        jobs.send(job).map_err(|_| ObjectiveError::fatal("every worker thread has ended"))
    }
}

impl ConcurrentObjective for CommandWorkers {
    fn capacity(&self) -> usize {
        self.workers
    }

    fn submit(&mut self, x: &[f64], context: &EvalContext) -> Result<(), ObjectiveError> {
        self.send(Job { x: x.to_vec(), context: *context, attempt: 1 })?;
        self.outstanding += 1;
        Ok(())
    }

    fn wait(&mut self) -> Result<Completion, ObjectiveError> {
        if self.outstanding == 0 {
            return Err(ObjectiveError::fatal("wait() was called with nothing submitted"));
        }
        let Done { job, result, seconds, retired } =
            self.done.recv().map_err(|_| ObjectiveError::fatal("every worker thread has ended"))?;
        if retired {
            self.alive -= 1;
        }
        let outcome = match result {
            Ok(y) => Outcome::Value(y),
            Err(error) if !error.ends_objective() => Outcome::Failed(ObjectiveError::point(error)),
            Err(error) => {
                self.restarts += 1;
                if self.alive == 0 {
                    self.outstanding -= 1;
                    return Err(ObjectiveError::fatal(Broken {
                        workers: self.workers,
                        last: error,
                    }));
                }
                if job.attempt < ATTEMPTS {
                    let again =
                        Job { x: job.x.clone(), context: job.context, attempt: job.attempt + 1 };
                    self.send(again)?;
                    let outcome = Outcome::Reissued(ObjectiveError::fatal(error));
                    return Ok(Completion { x: job.x, context: job.context, outcome, seconds });
                }
                Outcome::Abandoned(ObjectiveError::fatal(error))
            }
        };
        self.outstanding -= 1;
        Ok(Completion { x: job.x, context: job.context, outcome, seconds })
    }

    fn describe(&self) -> String {
        format!("the objective command ({} workers)", self.workers)
    }

    /// Lets every copy finish its request, then closes them (each gets about 2 s to exit) and
    /// checks their exit status.
    fn finish(&mut self) -> Result<(), ObjectiveError> {
        self.jobs = None;
        let mut first = None;
        for thread in self.threads.drain(..) {
            let result = thread
                .join()
                .unwrap_or_else(|_| Err(ExternalError::Io("a worker thread panicked".into())));
            if let (Err(error), None) = (result, &first) {
                first = Some(error);
            }
        }
        match first {
            Some(error) => Err(ObjectiveError::fatal(error)),
            None => Ok(()),
        }
    }
}

impl Drop for CommandWorkers {
    /// Closes the queue and kills every running copy's process group (after `finish` none is
    /// left running); the worker threads then end by themselves.
    fn drop(&mut self) {
        self.jobs = None;
        let groups = match self.groups.lock() {
            Ok(groups) => groups.clone(),
            Err(poisoned) => poisoned.into_inner().clone(),
        };
        for group in groups.into_iter().flatten() {
            kill_group(group);
        }
    }
}

/// Every copy was retired.
#[derive(Debug)]
struct Broken {
    workers: usize,
    last: ExternalError,
}

impl std::fmt::Display for Broken {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "all {} copies of the objective command died {RETIRE_AFTER} times in a row without \
             answering a value, so the command looks broken; the last death: {}",
            self.workers, self.last
        )
    }
}

impl std::error::Error for Broken {}

/// One copy of the command and the thread that feeds it.
struct Worker {
    index: usize,
    command: String,
    timeout: Duration,
    /// `None` after it died, until its next request restarts it.
    copy: Option<ExternalObjective>,
    deaths_in_a_row: usize,
    groups: Groups,
    queue: Arc<Mutex<Receiver<Job>>>,
    done: Sender<Done>,
}

impl Worker {
    /// Takes requests until the queue closes or the copy is retired, then closes its copy.
    fn run(mut self) -> Result<(), ExternalError> {
        loop {
            let job = match self.queue.lock() {
                Ok(queue) => queue.recv(),
                Err(_) => break,
            };
            let Ok(job) = job else { break };
            let started = Instant::now();
            let result = self.evaluate(&job);
            match &result {
                Err(error) if error.ends_objective() => self.deaths_in_a_row += 1,
                _ => self.deaths_in_a_row = 0,
            }
            let retired = self.deaths_in_a_row >= RETIRE_AFTER;
            let done = Done { job, result, seconds: started.elapsed().as_secs_f64(), retired };
            if self.done.send(done).is_err() || retired {
                break;
            }
        }
        let closed = match self.copy.take() {
            Some(copy) => copy.close(),
            None => Ok(()),
        };
        self.register(None);
        closed
    }

    /// Records the running copy's process group (or none).
    fn register(&self, group: Option<u32>) {
        if let Ok(mut groups) = self.groups.lock() {
            groups[self.index] = group;
        }
    }

    fn evaluate(&mut self, job: &Job) -> Result<f64, ExternalError> {
        if self.copy.is_none() {
            let copy = ExternalObjective::spawn(&self.command, self.timeout)?;
            self.register(copy.group());
            self.copy = Some(copy);
        }
        let copy = self.copy.as_mut().expect("started above");
        let mut extra = Map::new();
        extra.insert("iteration".into(), Value::from(job.context.episode + 1));
        extra.insert("worker".into(), Value::from(self.index));
        let result = copy.evaluate(&job.x, &extra);
        if matches!(&result, Err(error) if error.ends_objective()) {
            self.copy = None; // it has been stopped; the next request starts a new copy
            self.register(None);
        }
        result
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn context(episode: usize) -> EvalContext {
        EvalContext { episode, seed: 0 }
    }

    /// A copy that sleeps by its x: the values come back in the order they finish, each with
    /// its own point and context.
    #[test]
    fn values_come_back_as_they_finish() {
        let command = r#"while read -r line; do
            x=$(printf '%s' "$line" | sed 's/.*"x":\[\([^]]*\)\].*/\1/')
            sleep "$x"; printf '{"y": %s}\n' "$x"; done"#;
        let mut workers = CommandWorkers::spawn(command, 3, Duration::from_secs(10)).unwrap();
        for (i, x) in [0.6, 0.3, 0.0].into_iter().enumerate() {
            workers.submit(&[x], &context(i)).unwrap();
        }
        let mut order = Vec::new();
        for _ in 0..3 {
            let done = workers.wait().unwrap();
            let Outcome::Value(y) = done.outcome else { panic!("{:?}", done.outcome) };
            assert!((y - done.x[0]).abs() < 1e-12, "each value belongs to its point");
            order.push(done.context.episode);
        }
        assert_eq!(order, vec![2, 1, 0], "the fastest first");
        workers.finish().unwrap();
    }

    /// A command that dies at every request: its point is re-issued once, and with one worker
    /// its second death in a row retires the only copy: the command is broken.
    #[test]
    fn a_command_that_always_dies_is_broken() {
        let mut workers = CommandWorkers::spawn("exit 3", 1, Duration::from_secs(5)).unwrap();
        workers.submit(&[0.5], &context(0)).unwrap();
        let first = workers.wait().unwrap();
        assert!(matches!(first.outcome, Outcome::Reissued(_)), "{:?}", first.outcome);
        let error = workers.wait().expect_err("two deaths in a row with one worker: broken");
        assert!(error.to_string().contains("looks broken"), "{error}");
        assert!(error.to_string().contains("exit status: 3"), "{error}");
        assert_eq!(workers.restarts(), 2);
    }

    /// A point that kills its copy twice is abandoned; the other point's value comes back and
    /// the workers go on evaluating (a copy that answers in between is not retired).
    #[test]
    fn a_point_that_kills_its_copy_twice_is_abandoned() {
        let command = r#"while read -r line; do
            case "$line" in *'"x":[0.9'*) exit 1;; esac; echo '{"y": 1.5}'; done"#;
        let mut workers = CommandWorkers::spawn(command, 2, Duration::from_secs(5)).unwrap();
        workers.submit(&[0.9], &context(0)).unwrap();
        workers.submit(&[0.1], &context(1)).unwrap();
        let mut outcomes = Vec::new();
        while outcomes.iter().filter(|(_, o): &&(usize, &str)| *o != "reissued").count() < 2 {
            let done = workers.wait().unwrap();
            let kind = match done.outcome {
                Outcome::Value(y) => {
                    assert!((y - 1.5).abs() < 1e-12);
                    "value"
                }
                Outcome::Reissued(_) => "reissued",
                Outcome::Abandoned(_) => "abandoned",
                Outcome::Failed(error) => panic!("{error}"),
            };
            outcomes.push((done.context.episode, kind));
        }
        outcomes.sort();
        assert_eq!(outcomes, vec![(0, "abandoned"), (0, "reissued"), (1, "value")]);
        workers.submit(&[0.2], &context(2)).unwrap();
        assert!(matches!(workers.wait().unwrap().outcome, Outcome::Value(_)));
        assert_eq!(workers.restarts(), 2);
        workers.finish().unwrap();
    }

    /// A copy that dies at every request (worker 2) is retired after its second death; the
    /// others carry on, at most one point is abandoned, and the command is not "broken".
    #[test]
    fn a_copy_that_always_dies_is_retired() {
        let command = r#"while read -r line; do
            case "$line" in *'"worker":2'*) exit 1;; esac; sleep 0.02; echo '{"y": 2.5}'; done"#;
        let mut workers = CommandWorkers::spawn(command, 3, Duration::from_secs(5)).unwrap();
        let (mut values, mut abandoned) = (0, 0);
        // Three at a time, 30 in all: worker 2 takes points until it is retired.
        for round in 0..10 {
            for i in 0..3 {
                workers.submit(&[i as f64 / 10.0], &context(3 * round + i)).unwrap();
            }
            let mut finished = 0;
            while finished < 3 {
                match workers.wait().unwrap().outcome {
                    Outcome::Value(_) => values += 1,
                    Outcome::Abandoned(_) => abandoned += 1,
                    Outcome::Reissued(_) => continue,
                    Outcome::Failed(error) => panic!("{error}"),
                }
                finished += 1;
            }
        }
        assert_eq!(values + abandoned, 30);
        assert!(abandoned <= 1, "{abandoned} abandoned");
        assert_eq!(workers.restarts(), 2, "worker 2 died twice, then took no more points");
        workers.finish().unwrap();
    }

    /// Dropped mid-evaluation (a run that ended with an error), the workers kill their copies'
    /// process groups: nothing is left running.
    #[test]
    fn dropping_the_workers_kills_the_copies() {
        let dir = std::env::temp_dir().join(format!("ibo-workers-drop-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let command =
            format!("echo $$ > {}/pid-$$; while read -r line; do sleep 30; done", dir.display());
        let mut workers = CommandWorkers::spawn(&command, 2, Duration::from_secs(60)).unwrap();
        workers.submit(&[0.1], &context(0)).unwrap();
        workers.submit(&[0.2], &context(1)).unwrap();
        std::thread::sleep(Duration::from_millis(300));
        let pids: Vec<i32> = std::fs::read_dir(&dir)
            .unwrap()
            .map(|e| std::fs::read_to_string(e.unwrap().path()).unwrap().trim().parse().unwrap())
            .collect();
        assert_eq!(pids.len(), 2);
        let alive = |pid: i32| {
            rustix::process::Pid::from_raw(pid)
                .is_some_and(|pid| rustix::process::test_kill_process(pid).is_ok())
        };
        assert!(pids.iter().all(|&pid| alive(pid)));
        drop(workers);
        let deadline = Instant::now() + Duration::from_secs(5);
        while pids.iter().any(|&pid| alive(pid)) && Instant::now() < deadline {
            std::thread::sleep(Duration::from_millis(20));
        }
        assert!(!pids.iter().any(|&pid| alive(pid)), "a copy outlived the workers");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
