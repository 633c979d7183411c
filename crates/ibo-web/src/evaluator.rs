//! Where an episode's return comes from. By default the driver rolls the policy out in the
//! task's own simulator; a front end can plug in another source, e.g. an environment node over
//! ROS2 topics (`ibo serve --env ros2`), without the web crate knowing about it.

/// Runs one episode of the policy with parameters `x` (user units) and returns J(x).
pub trait Evaluator: Send {
    /// `seed` is the episode's seed from the session log; a remote environment may ignore it.
    /// An error stops the session; the last saved step is kept, so a restart resumes it.
    fn evaluate(&mut self, x: &[f64], seed: u64) -> Result<f64, String>;

    /// A short description for the page and the log, e.g. "ROS2 node on /ibo".
    fn describe(&self) -> String;
}

/// An [`Evaluator`] that [`crate::ServeOptions`] can hold and clone: the driver thread locks it
/// for each episode.
#[derive(Clone)]
pub struct SharedEvaluator(std::sync::Arc<std::sync::Mutex<Box<dyn Evaluator>>>);

impl SharedEvaluator {
    pub fn new(evaluator: Box<dyn Evaluator>) -> Self {
        Self(std::sync::Arc::new(std::sync::Mutex::new(evaluator)))
    }

    /// Runs [`Evaluator::evaluate`] under the lock.
    pub fn evaluate(&self, x: &[f64], seed: u64) -> Result<f64, String> {
        self.0.lock().map_err(|_| "the evaluator panicked earlier".to_string())?.evaluate(x, seed)
    }

    pub fn describe(&self) -> String {
        self.0.lock().map(|e| e.describe()).unwrap_or_else(|_| "a failed evaluator".into())
    }
}

impl std::fmt::Debug for SharedEvaluator {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "SharedEvaluator({})", self.describe())
    }
}
