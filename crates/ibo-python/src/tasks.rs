//! `ibo.tasks`: the shipped tasks (a policy representation over an environment, bounds and a
//! reference solution), their environments stepped directly (for `ibo.gym`), and the
//! benchmark functions of the core.

use crate::convert::{array1, array2, point};
use crate::errors;
use ibo_core::functions::TestFunction;
use ibo_envs::{Recordable, StepType, Task, TaskName, TASK_NAMES};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::sync::Mutex;

/// The names of the shipped tasks.
#[pyfunction]
pub fn task_names() -> Vec<&'static str> {
    TASK_NAMES.to_vec()
}

/// A shipped task by name (`"cartpole"`, `"reacher"`, `"panda"`): the parameters θ of a policy
/// and the return `J(θ)` of its episode(s).
#[pyclass(module = "ibo._ibo", name = "Task", frozen)]
pub struct PyTask {
    pub(crate) inner: Task,
}

#[pymethods]
impl PyTask {
    #[new]
    fn new(name: &str) -> PyResult<Self> {
        let name = name.parse::<TaskName>().map_err(errors::env)?;
        Ok(Self { inner: name.task() })
    }

    /// The task's name.
    #[getter]
    fn name(&self) -> String {
        self.inner.name().to_string()
    }

    fn __reduce__<'py>(&self, py: Python<'py>) -> (Bound<'py, pyo3::types::PyType>, (String,)) {
        (py.get_type::<Self>(), (self.inner.name().to_string(),))
    }

    /// One paragraph: the environment, the reward and the representation.
    #[getter]
    fn description(&self) -> String {
        self.inner.config().description.clone()
    }

    /// Number of parameters.
    #[getter]
    fn dim(&self) -> usize {
        self.inner.dimension()
    }

    /// `[(lower, upper), ...]`, one pair per parameter (pass it to `Optimizer`).
    #[getter]
    fn bounds(&self) -> Vec<(f64, f64)> {
        self.inner.parameter_bounds().into_iter().map(|(_, lo, hi)| (lo, hi)).collect()
    }

    /// The parameters' names.
    #[getter]
    fn names(&self) -> Vec<String> {
        self.inner.parameter_bounds().into_iter().map(|(name, _, _)| name).collect()
    }

    /// The reference solution a simulated decision maker steers toward, a numpy array.
    #[getter]
    fn x_ref<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        array1(py, self.inner.x_ref())
    }

    /// `J(x_ref)` with `reference_seed`, as the task's file records it.
    #[getter]
    fn reference_return(&self) -> f64 {
        self.inner.reference_return()
    }

    /// The seed `reference_return` was measured with.
    #[getter]
    fn reference_seed(&self) -> u64 {
        self.inner.reference_seed()
    }

    /// `J(theta)` for the start state(s) drawn from `seed`. The GIL is released.
    #[pyo3(signature = (theta, seed=0))]
    fn evaluate(&self, py: Python<'_>, theta: &Bound<'_, PyAny>, seed: u64) -> PyResult<f64> {
        let theta = point(theta, "theta")?;
        let task = &self.inner;
        py.detach(|| task.episode_return(&theta, seed)).map_err(errors::env)
    }

    /// The first episode of `J(theta)` step by step, as a dict of numpy arrays: `states`
    /// `(T + 1, s)` (the start state first), `actions` `(T, a)` (as applied, after clipping),
    /// `rewards` `(T,)`, `effector` `(T + 1, 2)` where the task has one (else `None`), and
    /// `return` (`J`, the mean over the episodes where the task averages), `episode_returns`,
    /// `terminated`, `state_names`, `action_names`, `dt` (seconds per step).
    #[pyo3(signature = (theta, seed=0))]
    fn rollout<'py>(
        &self,
        py: Python<'py>,
        theta: &Bound<'py, PyAny>,
        seed: u64,
    ) -> PyResult<Bound<'py, PyDict>> {
        let theta = point(theta, "theta")?;
        let task = &self.inner;
        let rollout = py.detach(|| task.evaluate(&theta, seed)).map_err(errors::env)?;
        let trace = &rollout.trace;
        let mut states = vec![trace.initial_state.clone()];
        states.extend(trace.steps.iter().map(|s| s.state.clone()));
        let actions: Vec<Vec<f64>> = trace.steps.iter().map(|s| s.action.clone()).collect();
        let rewards: Vec<f64> = trace.steps.iter().map(|s| s.reward).collect();
        let dict = PyDict::new(py);
        dict.set_item("states", array2(py, &states, trace.state_names.len())?)?;
        dict.set_item("actions", array2(py, &actions, trace.action_names.len())?)?;
        dict.set_item("rewards", array1(py, &rewards)?)?;
        let effector: Option<Vec<Vec<f64>>> = std::iter::once(trace.initial_effector)
            .chain(trace.steps.iter().map(|s| s.effector))
            .map(|e| e.map(|p| p.to_vec()))
            .collect();
        match effector {
            Some(points) => dict.set_item("effector", array2(py, &points, 2)?)?,
            None => dict.set_item("effector", py.None())?,
        }
        dict.set_item("return", rollout.episode_return)?;
        dict.set_item("episode_returns", array1(py, &rollout.episode_returns)?)?;
        dict.set_item("terminated", trace.terminated)?;
        dict.set_item("state_names", trace.state_names.clone())?;
        dict.set_item("action_names", trace.action_names.clone())?;
        dict.set_item("dt", trace.control_period)?;
        Ok(dict)
    }

    /// A fresh environment of this task, stepped by actions directly (see `ibo.gym`).
    fn environment(&self) -> PyResult<PyEnvironment> {
        Ok(PyEnvironment { inner: Mutex::new(self.inner.environment().map_err(errors::env)?) })
    }

    fn __repr__(&self) -> String {
        format!("Task({:?}, dim={})", self.inner.name(), self.inner.dimension())
    }
}

/// An environment in dm_env's shape: `reset(seed)`, then `step(action)` until the episode
/// ends. Observations and actions are numpy arrays.
#[pyclass(module = "ibo._ibo", name = "Environment")]
pub struct PyEnvironment {
    // A Python object may be shared between threads; the simulator is stepped by one at a time.
    inner: Mutex<Box<dyn Recordable>>,
}

impl PyEnvironment {
    fn env(&self) -> std::sync::MutexGuard<'_, Box<dyn Recordable>> {
        // A panic cannot happen while the lock is held (no user code runs under it); should it,
        // the simulator's state is still a valid state to reset.
        self.inner.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
    }
}

#[pymethods]
impl PyEnvironment {
    /// Starts an episode from the start state drawn from `seed`; returns the observation.
    fn reset<'py>(&self, py: Python<'py>, seed: u64) -> PyResult<Bound<'py, PyAny>> {
        let mut env = self.env();
        env.reset(seed);
        array1(py, env.observation())
    }

    /// Applies `action` (clipped to the bounds; NaN raises) for one control period. Returns
    /// `(observation, reward, terminated, truncated)`: `terminated` when the episode ended on
    /// its own (goal reached, pole fallen), `truncated` at the time limit.
    fn step<'py>(
        &self,
        py: Python<'py>,
        action: &Bound<'py, PyAny>,
    ) -> PyResult<(Bound<'py, PyAny>, f64, bool, bool)> {
        let action = point(action, "action")?;
        let mut env = self.env();
        let time_step = env.step(&action).map_err(errors::env)?;
        let last = time_step.step_type == StepType::Last;
        let terminated = last && time_step.discount < 0.5;
        let truncated = last && !terminated;
        Ok((array1(py, env.observation())?, time_step.reward, terminated, truncated))
    }

    /// The environment's name.
    #[getter]
    fn name(&self) -> String {
        self.env().name().to_string()
    }

    /// One name (with unit) per observation component.
    #[getter]
    fn observation_names(&self) -> Vec<String> {
        self.env().observation_spec().names
    }

    /// One name (with unit) per action component.
    #[getter]
    fn action_names(&self) -> Vec<String> {
        self.env().action_spec().names
    }

    /// Lower bound per action component.
    #[getter]
    fn action_minimum(&self) -> Vec<f64> {
        self.env().action_spec().minimum
    }

    /// Upper bound per action component.
    #[getter]
    fn action_maximum(&self) -> Vec<f64> {
        self.env().action_spec().maximum
    }

    /// `n` when the action is one of `0, 1, .., n-1` (CartPole: 2), else `None`.
    #[getter]
    fn discrete(&self) -> Option<usize> {
        self.env().action_spec().discrete
    }

    /// Seconds per step.
    #[getter]
    fn dt(&self) -> f64 {
        self.env().control_period()
    }

    /// The time limit in steps.
    #[getter]
    fn max_steps(&self) -> usize {
        self.env().max_steps()
    }
}

/// A benchmark function of the core by name (`"branin"`, `"hartmann6"`, `"ackley"`, ...;
/// `dim` for those defined in any dimension), to minimize.
#[pyclass(module = "ibo._ibo", name = "TestFunction", frozen)]
pub struct PyTestFunction {
    inner: Box<dyn TestFunction>,
}

#[pymethods]
impl PyTestFunction {
    #[new]
    #[pyo3(signature = (name, dim=None))]
    fn new(name: &str, dim: Option<usize>) -> PyResult<Self> {
        Ok(Self { inner: ibo_core::functions::by_name(name, dim).map_err(errors::core)? })
    }

    /// The value at `x` (length `dim`).
    fn __call__(&self, x: &Bound<'_, PyAny>) -> PyResult<f64> {
        let x = point(x, "x")?;
        if x.len() != self.inner.dim() {
            return Err(errors::core(ibo_core::Error::DimensionMismatch {
                expected: self.inner.dim(),
                got: x.len(),
            }));
        }
        Ok(self.inner.value(&x))
    }

    /// Its name.
    #[getter]
    fn name(&self) -> String {
        self.inner.name().to_string()
    }

    /// Its dimension.
    #[getter]
    fn dim(&self) -> usize {
        self.inner.dim()
    }

    /// The usual search box, `[(lower, upper), ...]`.
    #[getter]
    fn bounds(&self) -> Vec<(f64, f64)> {
        self.inner.bounds()
    }

    /// The global minimum.
    #[getter]
    fn minimum(&self) -> f64 {
        self.inner.minimum()
    }

    /// The known minimizers, a numpy array of shape `(k, dim)`.
    #[getter]
    fn minimizers<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        array2(py, &self.inner.minimizers(), self.inner.dim())
    }

    fn __repr__(&self) -> String {
        format!("TestFunction({:?}, dim={})", self.inner.name(), self.inner.dim())
    }

    /// Pickles as its name and dimension (a process pool or Ray ships it to its workers).
    fn __reduce__<'py>(
        &self,
        py: Python<'py>,
    ) -> (Bound<'py, pyo3::types::PyType>, (String, usize)) {
        (py.get_type::<Self>(), (self.inner.name().to_string(), self.inner.dim()))
    }
}
