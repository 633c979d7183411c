//! Where an episode's return comes from. By default the driver rolls the policy out in the
//! task's own simulator; a front end can plug in any other [`Objective`], e.g. an environment
//! node over ROS2 topics (`ibo serve --env ros2`), without the web crate knowing about it.

use ibo_core::objective::{
    Completion, ConcurrentObjective, EvalContext, Objective, ObjectiveError,
};
use std::sync::{Arc, Mutex};

/// An [`Objective`] that [`crate::ServeOptions`] can hold and clone: the driver thread locks
/// it for each episode.
#[derive(Clone)]
pub struct SharedObjective(Arc<Mutex<Box<dyn Objective + Send>>>);

impl SharedObjective {
    /// Shares `objective`.
    pub fn new(objective: Box<dyn Objective + Send>) -> Self {
        Self(Arc::new(Mutex::new(objective)))
    }
}

impl Objective for SharedObjective {
    fn evaluate(&mut self, x: &[f64], context: &EvalContext) -> Result<f64, ObjectiveError> {
        match self.0.lock() {
            Ok(mut objective) => objective.evaluate(x, context),
            Err(_) => Err(ObjectiveError::fatal("the objective panicked in an earlier episode")),
        }
    }

    fn describe(&self) -> String {
        self.0.lock().map(|o| o.describe()).unwrap_or_else(|_| "a failed objective".into())
    }
}

impl std::fmt::Debug for SharedObjective {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "SharedObjective({})", self.describe())
    }
}

/// A [`ConcurrentObjective`] that [`crate::ServeOptions`] can hold and clone (several robots
/// over ROS2, say): the driver thread locks it for each call.
#[derive(Clone)]
pub struct SharedConcurrent(Arc<Mutex<Box<dyn ConcurrentObjective + Send>>>);

impl SharedConcurrent {
    /// Shares `objective`.
    pub fn new(objective: Box<dyn ConcurrentObjective + Send>) -> Self {
        Self(Arc::new(Mutex::new(objective)))
    }

    fn locked<T>(
        &self,
        f: impl FnOnce(&mut dyn ConcurrentObjective) -> Result<T, ObjectiveError>,
    ) -> Result<T, ObjectiveError> {
        match self.0.lock() {
            Ok(mut objective) => f(objective.as_mut()),
            Err(_) => Err(ObjectiveError::fatal("the objective panicked in an earlier episode")),
        }
    }
}

impl ConcurrentObjective for SharedConcurrent {
    fn capacity(&self) -> usize {
        self.0.lock().map(|o| o.capacity()).unwrap_or(1)
    }

    fn submit(&mut self, x: &[f64], context: &EvalContext) -> Result<(), ObjectiveError> {
        self.locked(|o| o.submit(x, context))
    }

    fn wait(&mut self) -> Result<Completion, ObjectiveError> {
        self.locked(|o| o.wait())
    }

    fn describe(&self) -> String {
        self.0.lock().map(|o| o.describe()).unwrap_or_else(|_| "a failed objective".into())
    }

    fn finish(&mut self) -> Result<(), ObjectiveError> {
        self.locked(|o| o.finish())
    }
}

impl std::fmt::Debug for SharedConcurrent {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "SharedConcurrent({})", ConcurrentObjective::describe(self))
    }
}
