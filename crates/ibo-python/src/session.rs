//! `ibo.InteractiveSession`: Algorithm 1 (PEI) step by step, and the library's one run loop
//! with a Python callable (or a shipped task) as the objective.

use crate::convert::{self, array1};
use crate::errors::{self, IboError};
use crate::feedback::{from_feedback, to_feedback, to_metric, PyQuery, PySimulatedDecisionMaker};
use crate::optimizer::PyOptimizer;
use crate::shared::{Held, Shared, Wait};
use crate::tasks::PyTask;
use ibo_core::objective::{EvalContext, Objective, ObjectiveError};
use ibo_core::OptimizerConfig;
use ibo_interactive::run::{Flow, Observer, ObserverError};
use ibo_interactive::{
    DecisionMaker, Episode, Feedback, InteractiveOptimizer, Mode, ProposalConfig, Query, Reply,
    RunError, SessionConfig, Step,
};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

/// "Evaluate `x`": the open step of an episode, `x` from `source` (`"init"`, `"bo"` or `"dm"`).
#[pyclass(module = "ibo._ibo", name = "Evaluate", frozen)]
pub struct PyEvaluate {
    x: Vec<f64>,
    source: &'static str,
}

#[pymethods]
impl PyEvaluate {
    #[new]
    fn new(x: &Bound<'_, PyAny>, source: &str) -> PyResult<Self> {
        let source = source.parse::<ibo_interactive::Source>().map_err(errors::session)?;
        Ok(Self { x: convert::point(x, "x")?, source: source.name() })
    }

    fn __reduce__<'py>(
        &self,
        py: Python<'py>,
    ) -> (Bound<'py, pyo3::types::PyType>, (Vec<f64>, &'static str)) {
        (py.get_type::<Self>(), (self.x.clone(), self.source))
    }

    /// The point, a numpy array of shape `(d,)`.
    #[getter]
    fn x<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        array1(py, &self.x)
    }

    /// `"init"` (initial design), `"bo"` (acquisition) or `"dm"` (the decision maker's point).
    #[getter]
    fn source(&self) -> &'static str {
        self.source
    }

    fn __repr__(&self) -> String {
        format!("Evaluate(x={:?}, source={:?})", self.x, self.source)
    }
}

/// One completed episode of a run.
#[pyclass(module = "ibo._ibo", name = "Episode", frozen)]
pub struct PyEpisode {
    inner: Episode,
}

#[pymethods]
impl PyEpisode {
    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<(Bound<'py, PyAny>, (String,))> {
        let function = py.import("ibo._ibo")?.getattr("_episode_from_json")?;
        Ok((function, (serde_json::to_string(&self.inner).expect("an episode serializes"),)))
    }

    /// The episode as a dict of plain values (for a DataFrame or JSON).
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let text = serde_json::to_string(&self.inner).expect("an episode serializes");
        py.import("json")?.call_method1("loads", (text,))
    }

    /// 0-based index.
    #[getter]
    fn episode(&self) -> usize {
        self.inner.episode
    }

    /// Its place in the order episodes were started (= `episode` unless several ran at once).
    #[getter]
    fn ticket(&self) -> usize {
        self.inner.ticket
    }

    /// The evaluated point, a numpy array of shape `(d,)`.
    #[getter]
    fn x<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        array1(py, &self.inner.x)
    }

    /// Its value.
    #[getter]
    fn y(&self) -> f64 {
        self.inner.y
    }

    /// The best value so far, this episode included.
    #[getter]
    fn best_y(&self) -> f64 {
        self.inner.best_y
    }

    /// `"init"`, `"bo"` or `"dm"`.
    #[getter]
    fn source(&self) -> &'static str {
        self.inner.source.name()
    }

    /// The DM's answer in this episode (a `Skip` included), or `None` if it was not asked.
    #[getter]
    fn feedback(&self, py: Python<'_>) -> PyResult<Option<Py<PyAny>>> {
        self.inner.feedback.as_ref().map(|f| from_feedback(py, f)).transpose()
    }

    /// The evaluation seed the objective was given.
    #[getter]
    fn seed(&self) -> u64 {
        self.inner.seed
    }

    /// Seconds from the episode's start to its evaluation (ask, and the DM if asked).
    #[getter]
    fn ask_seconds(&self) -> f64 {
        self.inner.ask_seconds
    }

    /// Seconds the objective took.
    #[getter]
    fn evaluation_seconds(&self) -> f64 {
        self.inner.evaluation_seconds
    }

    fn __repr__(&self) -> String {
        format!(
            "Episode(episode={}, source={:?}, y={}, best_y={})",
            self.inner.episode,
            self.inner.source.name(),
            self.inner.y,
            self.inner.best_y
        )
    }
}

fn step_object(py: Python<'_>, step: Step) -> PyResult<Py<PyAny>> {
    Ok(match step {
        Step::Evaluate { x, source } => {
            Py::new(py, PyEvaluate { x, source: source.name() })?.into_any()
        }
        Step::Query(query) => Py::new(py, PyQuery { inner: query })?.into_any(),
    })
}

/// Interactive Bayesian optimization with Preference Expected Improvement (Algorithm 1).
///
/// Give `bounds` (pairs, as for `Optimizer`, or a Task; with optional `names`, `direction`,
/// default `"maximize"`, and `seed`) for the library's default optimizer, or a fresh
/// `Optimizer` whose settings (names, direction and seed included) to use; in the interactive
/// modes its acquisition is used at every ask (PEI), so `acquisition="auto"`'s UCB for noisy
/// fits (and its `ucb_lambda`) applies in the baseline mode only. `mode` is
/// `"mixture"` (default), `"shaping"`, `"preference"` or `"baseline"` (never asks); `metric`
/// says when the DM is asked (`Metric.regular(25)` by default), never during the initial design
/// (the first `initial_points` episodes, 10 by default); `sigma_pref` is the variance of
/// a preferred dimension in unit-cube units (eq. 9).
///
/// Step by step: `next_step()` returns `Evaluate` (evaluate `.x`, then `tell(y)`) or `Query`
/// (show it to the DM, then `answer(feedback)`, then `next_step()` again). Or let `run()` drive
/// the loop with a Python callable and a decision maker.
///
/// A session may be used from several threads (one thread per robot or worker): each call
/// waits, without holding the GIL, for the one in progress. During `run()` the session is in
/// use; its objective, DM and callback cannot read it (`IboError` says so).
#[pyclass(module = "ibo._ibo", name = "InteractiveSession", frozen)]
pub struct PyInteractiveSession {
    inner: Shared<InteractiveOptimizer>,
}

impl PyInteractiveSession {
    fn of(inner: InteractiveOptimizer) -> Self {
        Self { inner: Shared::new(inner) }
    }

    /// The session, once no other thread uses it; an error inside this session's own `run()`.
    fn lock(&self, py: Python<'_>) -> PyResult<Held<'_, InteractiveOptimizer>> {
        self.inner.lock(py).map_err(|wait| match wait {
            Wait::Reentered => IboError::new_err(
                "the session is running run(): its objective, DM and callback get the point, \
                 the query and the episode, and cannot read the session itself; for a \
                 durable copy pass run(..., checkpoint=path)",
            ),
            Wait::Interrupted(error) => error,
        })
    }
}

#[pymethods]
impl PyInteractiveSession {
    #[new]
    #[pyo3(signature = (
        bounds, *, names=None, direction=None, seed=None, mode="mixture", metric=None,
        sigma_pref=None
    ))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        bounds: &Bound<'_, PyAny>,
        names: Option<Vec<String>>,
        direction: Option<&str>,
        seed: Option<u64>,
        mode: &str,
        metric: Option<&Bound<'_, PyAny>>,
        sigma_pref: Option<f64>,
    ) -> PyResult<Self> {
        let optimizer = match bounds.cast::<PyOptimizer>() {
            Ok(optimizer) => {
                let optimizer = optimizer.get().lock(bounds.py())?;
                if names.is_some() || direction.is_some() || seed.is_some() {
                    return Err(PyValueError::new_err(
                        "names, direction and seed come from the Optimizer you passed: give \
                         them to ibo.Optimizer(...) instead",
                    ));
                }
                if !optimizer.observations().is_empty() {
                    return Err(PyValueError::new_err(
                        "pass a fresh Optimizer (its settings are used, its observations would \
                         be lost), or bounds",
                    ));
                }
                optimizer.config().clone()
            }
            Err(_) => {
                let mut config = OptimizerConfig::new(convert::space_of(bounds, names)?);
                config.direction = crate::optimizer::direction(direction.unwrap_or("maximize"))?;
                config.seed = seed.unwrap_or(0);
                config
            }
        };
        let mode = mode.parse::<Mode>().map_err(errors::session)?;
        if mode.is_interactive()
            && optimizer
                .noisy_acquisition
                .is_some_and(|noisy| noisy != ibo_core::DEFAULT_NOISY_ACQUISITION)
        {
            return Err(PyValueError::new_err(format!(
                "the Optimizer's ucb_lambda weighs acquisition=\"auto\"'s UCB for noisy fits, \
                 which the {mode} mode never uses (PEI asks by log-EI at every ask); drop \
                 ucb_lambda, or use mode=\"baseline\""
            )));
        }
        let metric = match metric {
            Some(metric) => to_metric(metric)?,
            None => Default::default(),
        };
        let mut config = SessionConfig::new(optimizer, mode, metric);
        if let Some(variance) = sigma_pref {
            config.proposal = ProposalConfig::builder()
                .preference_variance(variance)
                .build()
                .map_err(errors::session)?;
        }
        Ok(Self::of(InteractiveOptimizer::new(config).map_err(errors::session)?))
    }

    /// Starts the episode, or returns its open step again: `Evaluate` or `Query`.
    fn next_step(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        let mut held = self.lock(py)?;
        let inner: &mut InteractiveOptimizer = &mut held;
        let step = py.detach(|| inner.next_step()).map_err(errors::session)?;
        drop(held);
        step_object(py, step)
    }

    /// `next_step()` for several evaluations at once (several robots or workers): an open
    /// evaluation is set in flight first (tell its value later with `tell(y, x=...)`; later
    /// asks keep away from it), then the next step starts. An open query is returned again.
    fn next_concurrent_step(&self, py: Python<'_>) -> PyResult<Py<PyAny>> {
        let mut held = self.lock(py)?;
        let inner: &mut InteractiveOptimizer = &mut held;
        let step = py.detach(|| inner.next_concurrent_step()).map_err(errors::session)?;
        drop(held);
        step_object(py, step)
    }

    /// Gives up the evaluation of `x` (the open point or one in flight) that will never report,
    /// e.g. its worker died. Raises `IboError` (nothing changes) if `x` is neither.
    fn abandon(&self, py: Python<'_>, x: &Bound<'_, PyAny>) -> PyResult<()> {
        let x = convert::point(x, "x")?;
        self.lock(py)?.abandon(&x).map_err(errors::session)
    }

    /// The points in flight (set going by `next_concurrent_step()`, not yet told or
    /// abandoned), oldest first, as a list of `Evaluate` steps; the open step is not among them.
    #[getter]
    fn in_flight(&self, py: Python<'_>) -> PyResult<Vec<Py<PyAny>>> {
        let in_flight: Vec<Step> = self
            .lock(py)?
            .in_flight()
            .iter()
            .map(|f| Step::Evaluate { x: f.x.clone(), source: f.source })
            .collect();
        in_flight.into_iter().map(|step| step_object(py, step)).collect()
    }

    /// The open step (what `next_step()` would return again), or `None`.
    #[getter]
    fn open_step(&self, py: Python<'_>) -> PyResult<Option<Py<PyAny>>> {
        let step = self.lock(py)?.open_step();
        step.map(|s| step_object(py, s)).transpose()
    }

    /// Answers the open query with `Shaping`, `Preference`, `Mixture` or `Skip`. Returns the
    /// point to evaluate (a numpy array; then `tell(y)`), or `None` after a `Skip` (then
    /// `next_step()` gives this episode's BO point). An answer that does not fit (wrong length,
    /// out of bounds, a kind the mode does not accept) raises `ValueError` and changes nothing.
    fn answer<'py>(
        &self,
        py: Python<'py>,
        feedback: &Bound<'py, PyAny>,
    ) -> PyResult<Option<Bound<'py, PyAny>>> {
        let feedback = to_feedback(feedback)?;
        let x = self.lock(py)?.answer(feedback).map_err(errors::session)?;
        x.map(|x| array1(py, &x)).transpose()
    }

    /// Records the value `y` of the open point, or of the point `x` if given (the open one or
    /// one in flight). On an error nothing changes.
    #[pyo3(signature = (y, x=None))]
    fn tell(
        &self,
        py: Python<'_>,
        y: &Bound<'_, PyAny>,
        x: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<()> {
        let y = convert::number(y, "y")?;
        let x = match x {
            Some(x) => Some(convert::point(x, "x")?),
            None => None,
        };
        let mut inner = self.lock(py)?;
        let x = match x {
            Some(x) => x,
            None => match inner.open_step() {
                Some(Step::Evaluate { x, .. }) => x,
                _ => Vec::new(),
            },
        };
        inner.tell(&x, y).map_err(errors::session)
    }

    /// Runs episodes until the session has completed `budget` in all (a resumed session runs
    /// what is left), and returns the `Episode`s of this call.
    ///
    /// `objective` is a callable `f(x) -> float` (`x` a numpy array) or an `ibo.tasks.Task`
    /// (evaluated in Rust with each episode's seed). `dm` answers queries: a
    /// `SimulatedDecisionMaker` or a callable `dm(query) -> feedback`; the `"baseline"` mode
    /// needs none. `callback(episode)` sees each completed episode; returning `False` stops.
    ///
    /// An exception raised by the objective, the DM or the callback ends the run and is raised
    /// again with its traceback; every episode told before it stays in the session, and the
    /// open step stays open.
    ///
    /// While `run()` runs, the session is in use: the objective, the DM and the callback cannot
    /// read it (they get the point, the query and the episode). For a run that survives a crash,
    /// pass `checkpoint=path`: the session's `state()` is written there (to a temporary file,
    /// flushed to disk, then renamed over `path`) before the run starts, after every answer of
    /// the DM and after every told episode, before the callback sees it. After a crash,
    /// `InteractiveSession.from_state(open(path).read())` resumes at the last of them.
    #[pyo3(signature = (objective, dm=None, *, budget, callback=None, checkpoint=None))]
    fn run(
        &self,
        py: Python<'_>,
        objective: &Bound<'_, PyAny>,
        dm: Option<&Bound<'_, PyAny>>,
        budget: usize,
        callback: Option<Py<PyAny>>,
        checkpoint: Option<std::path::PathBuf>,
    ) -> PyResult<Vec<PyEpisode>> {
        let mut objective = if let Ok(task) = objective.cast::<PyTask>() {
            RunObjective::Task(Box::new(task.get().inner.clone()))
        } else if objective.is_callable() {
            RunObjective::Callable(CallableObjective {
                function: objective.clone().unbind(),
                error: None,
            })
        } else {
            return Err(pyo3::exceptions::PyTypeError::new_err(
                "objective must be a callable f(x) -> float or an ibo.tasks.Task",
            ));
        };
        let mut held = self.lock(py)?;
        let mut simulated_origin: Option<PyRefMut<'_, PySimulatedDecisionMaker>> = None;
        let mut dm = match dm {
            None if held.mode().is_interactive() => {
                return Err(PyValueError::new_err(format!(
                    "the {} mode asks a decision maker: pass dm= (an ibo.SimulatedDecisionMaker \
                     or a callable dm(query) -> feedback)",
                    held.mode()
                )))
            }
            None => RunDecisionMaker::None(ibo_interactive::decision_maker::NoDecisionMaker),
            Some(dm) => {
                if let Ok(simulated) = dm.cast::<PySimulatedDecisionMaker>() {
                    let borrowed = simulated.try_borrow_mut().map_err(|_| {
                        IboError::new_err(
                            "this SimulatedDecisionMaker is answering for another run right now \
                             (in another thread, or the run whose callback this is): give each \
                             run at the same time a decision maker of its own, e.g. with its own \
                             seed=",
                        )
                    })?;
                    borrowed.check_dim(held.optimizer().space().dim())?;
                    let inner = borrowed.inner.clone();
                    simulated_origin = Some(borrowed);
                    RunDecisionMaker::Simulated(inner)
                } else if dm.is_callable() {
                    RunDecisionMaker::Callable(CallableDecisionMaker {
                        function: dm.clone().unbind(),
                        error: None,
                    })
                } else {
                    return Err(pyo3::exceptions::PyTypeError::new_err(
                        "dm must be an ibo.SimulatedDecisionMaker or a callable dm(query) -> \
                         feedback",
                    ));
                }
            }
        };
        let mut checkpoint = checkpoint.map(|path| Checkpoint { path });
        if let Some(checkpoint) = &checkpoint {
            let session: &InteractiveOptimizer = &held;
            py.detach(|| checkpoint.write(session)).map_err(IboError::new_err)?;
        }
        let mut watcher = Watcher { callback, episodes: Vec::new(), error: None };
        let session: &mut InteractiveOptimizer = &mut held;
        let result = py.detach(|| {
            let mut observers: Vec<&mut dyn Observer> = Vec::new();
            if let Some(checkpoint) = checkpoint.as_mut() {
                observers.push(checkpoint);
            }
            observers.push(&mut watcher);
            ibo_interactive::run(session, &mut objective, &mut dm, budget, &mut observers)
        });
        // The simulated DM's random stream advanced in the run: keep it, as a Rust run would.
        let mut dm_error = None;
        match dm {
            RunDecisionMaker::Simulated(state) => {
                if let Some(mut origin) = simulated_origin {
                    origin.inner = state;
                }
            }
            RunDecisionMaker::Callable(callable) => dm_error = callable.error,
            RunDecisionMaker::None(_) => {}
        }
        let objective_error = match objective {
            RunObjective::Callable(callable) => callable.error,
            RunObjective::Task(_) => None,
        };
        let stashed = watcher.error.take().or(objective_error).or(dm_error);
        let episodes = std::mem::take(&mut watcher.episodes);
        match (result, stashed) {
            (Ok(_), None) => Ok(episodes),
            (Ok(_), Some(python_error)) => Err(python_error),
            (Err(error), Some(python_error)) => {
                let note = format!(
                    "ibo: {}; the session keeps the {} episodes told before it",
                    errors::message(&error),
                    held.episode()
                );
                add_note(py, &python_error, &note);
                Err(python_error)
            }
            (Err(error), None) => Err(run_error(error)),
        }
    }

    /// 0-based index of the current (or next) episode = completed episodes.
    #[getter]
    fn episode(&self, py: Python<'_>) -> PyResult<usize> {
        Ok(self.lock(py)?.episode())
    }

    /// `"baseline"`, `"preference"`, `"shaping"` or `"mixture"`.
    #[getter]
    fn mode(&self, py: Python<'_>) -> PyResult<&'static str> {
        Ok(self.lock(py)?.mode().name())
    }

    /// Where each episode's point came from: `"init"`, `"bo"` or `"dm"`.
    #[getter]
    fn sources(&self, py: Python<'_>) -> PyResult<Vec<&'static str>> {
        Ok(self.lock(py)?.sources().iter().map(|s| s.name()).collect())
    }

    /// Episodes in which the DM was asked and skipped.
    #[getter]
    fn skipped(&self, py: Python<'_>) -> PyResult<Vec<usize>> {
        Ok(self.lock(py)?.skipped().to_vec())
    }

    /// Number of answered queries (episodes whose point came from the DM).
    #[getter]
    fn interactions(&self, py: Python<'_>) -> PyResult<usize> {
        Ok(self.lock(py)?.proposal().interactions())
    }

    /// The told points, a numpy array of shape `(n, d)`.
    #[getter(X)]
    fn points<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let (rows, dim) = crate::optimizer::told_points(self.lock(py)?.optimizer());
        convert::array2(py, &rows, dim)
    }

    /// The told values, a numpy array of shape `(n,)`.
    #[getter]
    fn y<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let values = crate::optimizer::told_values(self.lock(py)?.optimizer());
        array1(py, &values)
    }

    /// The best observation `(x, y)`, or `None`.
    #[getter]
    fn best<'py>(&self, py: Python<'py>) -> PyResult<Option<(Bound<'py, PyAny>, f64)>> {
        let found = crate::optimizer::best_of(self.lock(py)?.optimizer());
        crate::optimizer::best_object(py, found)
    }

    /// `[(lower, upper), ...]`.
    #[getter]
    fn bounds(&self, py: Python<'_>) -> PyResult<Vec<(f64, f64)>> {
        Ok(convert::bounds(self.lock(py)?.optimizer().space()))
    }

    /// The parameters' names.
    #[getter]
    fn names(&self, py: Python<'_>) -> PyResult<Vec<String>> {
        Ok(convert::names(self.lock(py)?.optimizer().space()))
    }

    /// The PEI proposal's mean and variance per dimension (unit-cube units), two numpy arrays.
    #[getter]
    fn proposal<'py>(&self, py: Python<'py>) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>)> {
        let (mean, variance) = {
            let inner = self.lock(py)?;
            (inner.proposal().mean().to_vec(), inner.proposal().variance().to_vec())
        };
        Ok((array1(py, &mean)?, array1(py, &variance)?))
    }

    /// A copy of the BO optimizer inside the session (observations, best, predict).
    #[getter]
    fn optimizer(&self, py: Python<'_>) -> PyResult<PyOptimizer> {
        Ok(PyOptimizer::new_from(self.lock(py)?.optimizer().clone()))
    }

    /// The whole state as a JSON string, the same form as Rust's
    /// `serde_json::to_string(&InteractiveOptimizer)`: `from_state` resumes at the same step.
    fn state(&self, py: Python<'_>) -> PyResult<String> {
        Ok(serde_json::to_string(&*self.lock(py)?).expect("a session serializes"))
    }

    /// The session saved by `state()` (in Python or Rust); anything else raises `ValueError`.
    #[staticmethod]
    fn from_state(state: &str) -> PyResult<Self> {
        session_from_state(state)
    }

    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<(Bound<'py, PyAny>, (String,))> {
        let function = py.import("ibo._ibo")?.getattr("_session_from_state")?;
        Ok((function, (self.state(py)?,)))
    }

    fn __repr__(&self, py: Python<'_>) -> PyResult<String> {
        let inner = self.lock(py)?;
        Ok(format!(
            "InteractiveSession(mode={:?}, dim={}, episode={})",
            inner.mode().name(),
            inner.optimizer().space().dim(),
            inner.episode()
        ))
    }
}

fn session_from_state(state: &str) -> PyResult<PyInteractiveSession> {
    let inner: InteractiveOptimizer =
        serde_json::from_str(state).map_err(|e| errors::state("InteractiveSession", e))?;
    Ok(PyInteractiveSession::of(inner))
}

/// Unpickles an `InteractiveSession` (the target of its `__reduce__`).
#[pyfunction]
pub fn _session_from_state(state: &str) -> PyResult<PyInteractiveSession> {
    session_from_state(state)
}

/// The objective of a run: a shipped task, evaluated in Rust, or a Python callable.
enum RunObjective {
    Task(Box<ibo_envs::Task>),
    Callable(CallableObjective),
}

impl Objective for RunObjective {
    fn evaluate(&mut self, x: &[f64], context: &EvalContext) -> Result<f64, ObjectiveError> {
        match self {
            Self::Task(task) => Objective::evaluate(task.as_mut(), x, context),
            Self::Callable(callable) => callable.evaluate(x, context),
        }
    }

    fn describe(&self) -> String {
        match self {
            Self::Task(task) => task.describe(),
            Self::Callable(callable) => callable.describe(),
        }
    }
}

/// The decision maker of a run.
enum RunDecisionMaker {
    None(ibo_interactive::decision_maker::NoDecisionMaker),
    Simulated(ibo_interactive::SimulatedDecisionMaker),
    Callable(CallableDecisionMaker),
}

impl DecisionMaker for RunDecisionMaker {
    fn respond(&mut self, query: &Query) -> Reply {
        match self {
            Self::None(dm) => dm.respond(query),
            Self::Simulated(dm) => dm.respond(query),
            Self::Callable(dm) => dm.respond(query),
        }
    }
}

/// Unpickles an `Episode`.
#[pyfunction]
pub fn _episode_from_json(text: &str) -> PyResult<PyEpisode> {
    let inner: Episode = serde_json::from_str(text).map_err(|e| errors::state("Episode", e))?;
    Ok(PyEpisode { inner })
}

/// A run error without a Python cause.
fn run_error(error: RunError) -> PyErr {
    match error {
        RunError::Session(e) => errors::session(e),
        RunError::NonFinite { .. } => errors::value_error(&error),
        other => IboError::new_err(errors::message(&other)),
    }
}

/// Adds a note to a Python exception (Python 3.11 and newer; a no-op before).
fn add_note(py: Python<'_>, error: &PyErr, note: &str) {
    let value = error.value(py);
    if value.hasattr("add_note").unwrap_or(false) {
        let _ = value.call_method1("add_note", (note,));
    }
}

/// A Python callable `f(x) -> float` as the objective. Its exception is kept for the caller
/// and the run ends.
struct CallableObjective {
    function: Py<PyAny>,
    error: Option<PyErr>,
}

impl Objective for CallableObjective {
    fn evaluate(&mut self, x: &[f64], _context: &EvalContext) -> Result<f64, ObjectiveError> {
        Python::attach(|py| {
            let result =
                array1(py, x).and_then(|x| self.function.bind(py).call1((x,))).and_then(|value| {
                    // A bool or a one-element array is refused, as by tell.
                    convert::number(&value, "the return").map_err(|_| {
                        pyo3::exceptions::PyTypeError::new_err(format!(
                            "the objective returned {} of type {}; return a float (the return of \
                         the episode, or the value to minimize)",
                            value.repr().map(|r| r.to_string()).unwrap_or_default(),
                            value.get_type().name().map(|n| n.to_string()).unwrap_or_default()
                        ))
                    })
                });
            result.map_err(|error| {
                let message = error.to_string();
                self.error = Some(error);
                ObjectiveError::fatal(message)
            })
        })
    }

    fn describe(&self) -> String {
        Python::attach(|py| {
            let function = self.function.bind(py);
            function
                .getattr("__qualname__")
                .and_then(|n| n.extract::<String>())
                .map(|n| format!("the Python objective {n}"))
                .unwrap_or_else(|_| "the Python objective".to_string())
        })
    }
}

/// A Python callable `dm(query) -> feedback`. An exception stops the run (the query stays
/// open) and is raised again.
struct CallableDecisionMaker {
    function: Py<PyAny>,
    error: Option<PyErr>,
}

impl DecisionMaker for CallableDecisionMaker {
    fn respond(&mut self, query: &Query) -> Reply {
        Python::attach(|py| {
            let result = Py::new(py, PyQuery { inner: query.clone() })
                .and_then(|q| self.function.bind(py).call1((q,)))
                .and_then(|answer| to_feedback(&answer));
            match result {
                Ok(feedback) => Reply::Answer(feedback),
                Err(error) => {
                    self.error = Some(error);
                    Reply::Stop
                }
            }
        })
    }
}

/// `run(checkpoint=path)`: the session's state, durable in `path` after every answer and
/// every told episode.
struct Checkpoint {
    path: std::path::PathBuf,
}

impl Checkpoint {
    /// Writes the state to a temporary file beside `path`, syncs it, renames it over `path` and
    /// syncs the folder, so `path` always holds a whole state.
    fn write(&self, session: &InteractiveOptimizer) -> Result<(), String> {
        use std::io::Write;
        let text = serde_json::to_string(session).expect("a session serializes");
        let folder = match self.path.parent() {
            Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
            _ => std::path::PathBuf::from("."),
        };
        let name = self.path.file_name().ok_or_else(|| {
            format!("checkpoint={} names no file; pass a file path", self.path.display())
        })?;
        // Unique per write, so two sessions of one process checkpointing beside each other
        // never share a temporary file.
        static WRITES: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
        let write = WRITES.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let temporary = folder.join(format!(
            ".{}.writing-{}-{write}",
            name.to_string_lossy(),
            std::process::id()
        ));
        let written = std::fs::File::create(&temporary)
            .and_then(|mut file| {
                file.write_all(text.as_bytes())?;
                file.sync_all()
            })
            .and_then(|()| std::fs::rename(&temporary, &self.path))
            .and_then(|()| sync_folder(&folder));
        written.map_err(|error| {
            let _ = std::fs::remove_file(&temporary);
            format!(
                "cannot write the checkpoint {}: {error}; the session keeps every episode, \
                 save it with state()",
                self.path.display()
            )
        })
    }
}

/// Makes a rename in `folder` durable (POSIX: fsync of the directory; elsewhere the rename is
/// as durable as the file system makes it).
fn sync_folder(folder: &std::path::Path) -> std::io::Result<()> {
    #[cfg(unix)]
    {
        std::fs::File::open(folder)?.sync_all()
    }
    #[cfg(not(unix))]
    {
        let _ = folder;
        Ok(())
    }
}

impl Observer for Checkpoint {
    fn answered(
        &mut self,
        session: &InteractiveOptimizer,
        _episode: usize,
        _feedback: &Feedback,
    ) -> Result<(), ObserverError> {
        self.write(session).map_err(Into::into)
    }

    fn episode(
        &mut self,
        session: &InteractiveOptimizer,
        _episode: &Episode,
    ) -> Result<Flow, ObserverError> {
        self.write(session)?;
        Ok(Flow::Continue(()))
    }
}

/// The run's own observer: collects the episodes, calls the Python callback, and lets Ctrl-C
/// stop the run between episodes.
struct Watcher {
    callback: Option<Py<PyAny>>,
    episodes: Vec<PyEpisode>,
    error: Option<PyErr>,
}

impl Observer for Watcher {
    fn episode(
        &mut self,
        _session: &InteractiveOptimizer,
        episode: &Episode,
    ) -> Result<Flow, ObserverError> {
        self.episodes.push(PyEpisode { inner: episode.clone() });
        Python::attach(|py| {
            let outcome = py.check_signals().and_then(|()| match &self.callback {
                None => Ok(Flow::Continue(())),
                Some(callback) => {
                    let object = Py::new(py, PyEpisode { inner: episode.clone() })?;
                    let answer = callback.bind(py).call1((object,))?;
                    // Only an explicit False stops; None (no return) goes on.
                    let stop = answer.is_instance_of::<pyo3::types::PyBool>()
                        && !answer.extract::<bool>()?;
                    Ok(if stop { Flow::Break(()) } else { Flow::Continue(()) })
                }
            });
            outcome.map_err(|error| {
                let message = error.to_string();
                self.error = Some(error);
                message.into()
            })
        })
    }
}
