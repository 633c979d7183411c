//! "Evaluate θ": the one interface every source of returns implements.
//!
//! A benchmark function, a task on a local simulator, an external command speaking JSON lines
//! ([`crate::external`]), an environment node over ROS2 topics and a Python callable are all an
//! [`Objective`]: given a point in user units and the [`EvalContext`] of the episode, it returns
//! the value in its own sign, or an [`ObjectiveError`] that keeps its cause. The run loop
//! (`ibo_interactive::run`) is the only caller in the project's front ends.
//!
//! ```
//! use ibo_core::objective::{EvalContext, Objective};
//! let mut sphere = |x: &[f64]| -> f64 { x.iter().map(|v| v * v).sum() };
//! let context = EvalContext { episode: 0, seed: 7 };
//! assert_eq!(sphere.evaluate(&[3.0, 4.0], &context).unwrap(), 25.0);
//! ```

use crate::functions::TestFunction;
use crate::rng::Rng;
use std::fmt;

/// Stream tag mixed into a run's seed for the per-episode evaluation seeds, so that they never
/// share draws with the optimizer or the metric.
pub const EVALUATION_STREAM: u64 = 0x4556_414c; // "EVAL"

/// The evaluation seed of episode `episode` (0-based) in a run seeded with `run_seed` (the
/// optimizer's seed): a stochastic environment draws the episode's start state from it. The
/// experiment runner, the web session and `ibo optimize` all use this one function, so the same
/// run seed gives the same episodes in every front end.
pub fn evaluation_seed(run_seed: u64, episode: usize) -> u64 {
    Rng::stream(run_seed ^ EVALUATION_STREAM, episode as u64).next_u64()
}

/// What an objective knows about the evaluation it is asked for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct EvalContext {
    /// 0-based episode index in the run.
    pub episode: usize,
    /// The episode's seed ([`evaluation_seed`]); a deterministic objective ignores it.
    pub seed: u64,
}

/// Why an evaluation failed: its cause, shown as it is (the error is transparent: its message
/// and its `source()` are the cause's, so an error chain names the cause once), and whether
/// the objective can still evaluate other points.
#[derive(Debug)]
pub struct ObjectiveError {
    cause: Box<dyn std::error::Error + Send + Sync + 'static>,
    fatal: bool,
}

impl ObjectiveError {
    /// An error that ends the objective (it cannot evaluate further points).
    pub fn fatal(cause: impl Into<Box<dyn std::error::Error + Send + Sync + 'static>>) -> Self {
        Self { cause: cause.into(), fatal: true }
    }

    /// An error about this point only: the objective can still evaluate others.
    pub fn point(cause: impl Into<Box<dyn std::error::Error + Send + Sync + 'static>>) -> Self {
        Self { cause: cause.into(), fatal: false }
    }

    /// Whether the objective is unusable after this error.
    pub fn is_fatal(&self) -> bool {
        self.fatal
    }

    /// The cause, to inspect it (`downcast_ref`).
    pub fn cause(&self) -> &(dyn std::error::Error + Send + Sync + 'static) {
        self.cause.as_ref()
    }
}

impl fmt::Display for ObjectiveError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fmt::Display::fmt(&self.cause, f)
    }
}

impl std::error::Error for ObjectiveError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        self.cause.source()
    }
}

/// J(θ): one evaluation of a point. Implemented by benchmark functions (`Box<dyn
/// TestFunction>`), closures `FnMut(&[f64]) -> f64`, tasks, the external command and the ROS2
/// environment.
pub trait Objective {
    /// The value at `x` (length `d`, user units), in the objective's own sign. A non-finite
    /// value is returned as it is; the run loop refuses to record it.
    fn evaluate(&mut self, x: &[f64], context: &EvalContext) -> Result<f64, ObjectiveError>;

    /// A short description for messages and the page, e.g. "the objective command".
    fn describe(&self) -> String {
        "the objective".into()
    }

    /// Ends the objective once the run is over (an external command is asked to exit and its
    /// exit status checked). The default does nothing.
    fn finish(&mut self) -> Result<(), ObjectiveError> {
        Ok(())
    }
}

impl<F: FnMut(&[f64]) -> f64> Objective for F {
    fn evaluate(&mut self, x: &[f64], _context: &EvalContext) -> Result<f64, ObjectiveError> {
        Ok(self(x))
    }
}

/// How an evaluation that a [`ConcurrentObjective`] ran came back.
#[derive(Debug)]
pub enum Outcome {
    /// Its value, in the objective's sign (a non-finite value is refused by the run loop).
    Value(f64),
    /// The evaluation failed for this point (as [`Objective::evaluate`] failing): the run ends,
    /// keeping what was told.
    Failed(ObjectiveError),
    /// Its worker died and the point was handed to another (or a restarted) worker: it is still
    /// being evaluated, and another completion for it follows.
    Reissued(ObjectiveError),
    /// Its evaluation will never report (it was lost twice): the run abandons the point and
    /// goes on.
    Abandoned(ObjectiveError),
}

/// One evaluation that came back from a [`ConcurrentObjective`].
#[derive(Debug)]
pub struct Completion {
    /// The point, as submitted.
    pub x: Vec<f64>,
    /// Its context, as submitted (`episode` is the run's ticket for it).
    pub context: EvalContext,
    /// What came back.
    pub outcome: Outcome,
    /// Seconds the evaluation took (its last attempt).
    pub seconds: f64,
}

/// J(θ) for several points at once: a pool of workers (copies of a command, several robots).
/// Points are submitted and come back in any order; the run loop
/// (`ibo_interactive::run::run_concurrent`) keeps `capacity()` of them running.
pub trait ConcurrentObjective {
    /// How many evaluations run at once (at least 1).
    fn capacity(&self) -> usize;

    /// Starts evaluating `x` (user units) with `context`; returns at once. More than
    /// `capacity()` submissions wait for a free worker.
    ///
    /// # Errors
    /// If the objective can no longer evaluate anything (a fatal error).
    fn submit(&mut self, x: &[f64], context: &EvalContext) -> Result<(), ObjectiveError>;

    /// Waits for the next evaluation to come back, in any order. Only called while at least
    /// one submitted point has not come back as a value, a failure or abandoned.
    ///
    /// # Errors
    /// If the objective as a whole failed (its workers cannot run at all).
    fn wait(&mut self) -> Result<Completion, ObjectiveError>;

    /// A short description for messages, e.g. "the objective command (4 workers)".
    fn describe(&self) -> String;

    /// Ends the objective once the run is over. The default does nothing.
    fn finish(&mut self) -> Result<(), ObjectiveError> {
        Ok(())
    }
}

/// Any [`Objective`] as a [`ConcurrentObjective`] of a given capacity, evaluated on this
/// thread: each submitted point is evaluated, in the order submitted, when a completion is
/// waited for. Capacity 1 is a sequential run; capacity q is what q episodes of equal length on
/// q robots give (they come back in the order started), reproducibly and on one core.
pub struct InOrder<'a> {
    objective: &'a mut dyn Objective,
    capacity: usize,
    queue: std::collections::VecDeque<(Vec<f64>, EvalContext)>,
}

impl<'a> InOrder<'a> {
    /// Wraps `objective` with room for `capacity` (at least 1) evaluations in flight.
    pub fn new(objective: &'a mut dyn Objective, capacity: usize) -> Self {
        Self { objective, capacity: capacity.max(1), queue: std::collections::VecDeque::new() }
    }
}

impl ConcurrentObjective for InOrder<'_> {
    fn capacity(&self) -> usize {
        self.capacity
    }

    fn submit(&mut self, x: &[f64], context: &EvalContext) -> Result<(), ObjectiveError> {
        self.queue.push_back((x.to_vec(), *context));
        Ok(())
    }

    fn wait(&mut self) -> Result<Completion, ObjectiveError> {
        let Some((x, context)) = self.queue.pop_front() else {
            return Err(ObjectiveError::fatal("wait() was called with nothing submitted"));
        };
        let started = std::time::Instant::now();
        let outcome = match self.objective.evaluate(&x, &context) {
            Ok(y) => Outcome::Value(y),
            Err(error) => Outcome::Failed(error),
        };
        Ok(Completion { x, context, outcome, seconds: started.elapsed().as_secs_f64() })
    }

    fn describe(&self) -> String {
        self.objective.describe()
    }

    fn finish(&mut self) -> Result<(), ObjectiveError> {
        self.objective.finish()
    }
}

/// Objectives on threads of this process, one evaluation per thread at a time: a local
/// simulator on several cores, or several slow simulations at once. Points come back in the
/// order they finish.
pub struct Threads {
    jobs: Option<std::sync::mpsc::Sender<(Vec<f64>, EvalContext)>>,
    done: std::sync::mpsc::Receiver<Completion>,
    threads: Vec<std::thread::JoinHandle<()>>,
    description: String,
    submitted: usize,
}

impl Threads {
    /// `objectives.len()` threads (at least one), each evaluating with its own objective.
    pub fn new(objectives: Vec<Box<dyn Objective + Send>>) -> Self {
        assert!(!objectives.is_empty(), "Threads needs at least one objective");
        let description = format!("{} ({} threads)", objectives[0].describe(), objectives.len());
        let (jobs, queue) = std::sync::mpsc::channel::<(Vec<f64>, EvalContext)>();
        let queue = std::sync::Arc::new(std::sync::Mutex::new(queue));
        let (report, done) = std::sync::mpsc::channel();
        let threads = objectives
            .into_iter()
            .map(|mut objective| {
                let (queue, report) = (queue.clone(), report.clone());
                std::thread::spawn(move || loop {
                    let job = queue.lock().map(|q| q.recv());
                    let Ok(Ok((x, context))) = job else { return };
                    let started = std::time::Instant::now();
                    // A panic is this point's failure (the run ends, saying so), not a
                    // completion that never comes.
                    let evaluated = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                        objective.evaluate(&x, &context)
                    }));
                    let outcome = match evaluated {
                        Ok(Ok(y)) => Outcome::Value(y),
                        Ok(Err(error)) => Outcome::Failed(error),
                        Err(_) => Outcome::Failed(ObjectiveError::fatal(format!(
                            "{} panicked while evaluating episode {}",
                            objective.describe(),
                            context.episode + 1
                        ))),
                    };
                    let seconds = started.elapsed().as_secs_f64();
                    if report.send(Completion { x, context, outcome, seconds }).is_err() {
                        return;
                    }
                })
            })
            .collect();
        Self { jobs: Some(jobs), done, threads, description, submitted: 0 }
    }
}

impl ConcurrentObjective for Threads {
    fn capacity(&self) -> usize {
        self.threads.len()
    }

    fn submit(&mut self, x: &[f64], context: &EvalContext) -> Result<(), ObjectiveError> {
        let sent = self.jobs.as_ref().is_some_and(|jobs| jobs.send((x.to_vec(), *context)).is_ok());
        if !sent {
            return Err(ObjectiveError::fatal("the evaluation threads have stopped"));
        }
        self.submitted += 1;
        Ok(())
    }

    fn wait(&mut self) -> Result<Completion, ObjectiveError> {
        if self.submitted == 0 {
            return Err(ObjectiveError::fatal("wait() was called with nothing submitted"));
        }
        let completion =
            self.done.recv().map_err(|_| ObjectiveError::fatal("an evaluation thread panicked"))?;
        self.submitted -= 1;
        Ok(completion)
    }

    fn describe(&self) -> String {
        self.description.clone()
    }
}

/// Dropping stops the threads once their current evaluation ends.
impl Drop for Threads {
    fn drop(&mut self) {
        self.jobs = None;
        for thread in self.threads.drain(..) {
            let _ = thread.join();
        }
    }
}

/// A benchmark function as an objective (minimized by its optimizer's direction).
pub struct FunctionObjective(pub Box<dyn TestFunction>);

impl Objective for FunctionObjective {
    fn evaluate(&mut self, x: &[f64], _context: &EvalContext) -> Result<f64, ObjectiveError> {
        if x.len() != self.0.dim() {
            let error = crate::Error::DimensionMismatch { expected: self.0.dim(), got: x.len() };
            return Err(ObjectiveError::point(error));
        }
        Ok(self.0.value(x))
    }

    fn describe(&self) -> String {
        format!("{}-{}", self.0.name(), self.0.dim())
    }
}

/// The best-so-far curve of `values` in the direction where larger `sign * y` is better
/// (`sign` is +1 to maximize, -1 to minimize): entry `i` is the best of `values[..=i]`, in the
/// values' own sign. The one place the project computes a best-so-far.
pub fn best_so_far(values: impl IntoIterator<Item = f64>, sign: f64) -> Vec<f64> {
    let mut best = f64::NEG_INFINITY;
    values
        .into_iter()
        .map(|y| {
            best = best.max(sign * y);
            sign * best
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Closed form: the running maximum of 1, 3, 2 is 1, 3, 3; the running minimum (sign -1)
    /// of 3, 1, 2 is 3, 1, 1.
    #[test]
    fn best_so_far_in_both_directions() {
        assert_eq!(best_so_far([1.0, 3.0, 2.0], 1.0), vec![1.0, 3.0, 3.0]);
        assert_eq!(best_so_far([3.0, 1.0, 2.0], -1.0), vec![3.0, 1.0, 1.0]);
        assert!(best_so_far([], 1.0).is_empty());
    }

    /// The evaluation seeds of the web session and the experiment runner were one formula
    /// written twice; this pins the values it gave (seed 0, episodes 0 and 1), so resumed
    /// sessions and stored experiments keep their episodes.
    #[test]
    fn evaluation_seed_is_the_stream_of_the_run_seed() {
        let expected = Rng::stream(EVALUATION_STREAM, 1).next_u64();
        assert_eq!(evaluation_seed(0, 1), expected);
        assert_ne!(evaluation_seed(0, 0), evaluation_seed(0, 1));
        assert_ne!(evaluation_seed(1, 0), evaluation_seed(0, 0));
    }

    /// Two threads, two points: the one that takes longer comes back second, and each value
    /// is its own point's (x0 + 10 * x1 for the points 1,0 and 0,1: 1 and 10).
    #[test]
    fn threads_return_in_the_order_evaluations_finish() {
        let make = |delay: u64| -> Box<dyn Objective + Send> {
            Box::new(move |x: &[f64]| {
                let slow = x[1] > 0.5;
                std::thread::sleep(std::time::Duration::from_millis(if slow { delay } else { 0 }));
                x[0] + 10.0 * x[1]
            })
        };
        let mut threads = Threads::new(vec![make(200), make(200)]);
        assert_eq!(threads.capacity(), 2);
        threads.submit(&[0.0, 1.0], &EvalContext { episode: 0, seed: 1 }).unwrap();
        threads.submit(&[1.0, 0.0], &EvalContext { episode: 1, seed: 2 }).unwrap();
        let first = threads.wait().unwrap();
        let second = threads.wait().unwrap();
        assert_eq!(first.context.episode, 1);
        assert_eq!(second.context.episode, 0);
        assert!(matches!(first.outcome, Outcome::Value(y) if y.to_bits() == 1f64.to_bits()));
        assert!(matches!(second.outcome, Outcome::Value(y) if y.to_bits() == 10f64.to_bits()));
        assert!(threads.wait().is_err(), "nothing is running");
        // A panicking evaluation comes back as a failure naming the episode.
        let panics: Box<dyn Objective + Send> = Box::new(|_: &[f64]| -> f64 { panic!("boom") });
        let mut threads = Threads::new(vec![panics]);
        threads.submit(&[0.0], &EvalContext { episode: 4, seed: 0 }).unwrap();
        match threads.wait().unwrap().outcome {
            Outcome::Failed(error) => assert!(error.to_string().contains("episode 5"), "{error}"),
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn function_objective_checks_the_dimension() {
        let mut f = FunctionObjective(crate::functions::by_name("branin", None).unwrap());
        let context = EvalContext { episode: 0, seed: 0 };
        let error = f.evaluate(&[1.0], &context).unwrap_err();
        assert!(!error.is_fatal());
        assert!(error.to_string().contains("2 parameters"), "{error}");
        let y = f.evaluate(&[std::f64::consts::PI, 2.275], &context).unwrap();
        assert!((y - 0.397887).abs() < 1e-6, "Branin's minimum 0.397887 (Surjanovic-Bingham)");
    }
}
