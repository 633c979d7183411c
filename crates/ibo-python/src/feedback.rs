//! The decision maker's side: the query it is shown, the four kinds of feedback as classes,
//! the interaction metrics and the simulated decision maker.

use crate::convert::{self, array1, point};
use crate::errors;
use ibo_interactive::{
    Feedback, FeedbackKind, MetricConfig, Query, RateBase, SimulatedDecisionMaker,
};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// Shaping (eq. 8): the DM moves the shown point to `x_user` (length `d`, your units, inside
/// the bounds).
#[pyclass(module = "ibo._ibo", name = "Shaping", frozen)]
pub struct PyShaping {
    x_user: Vec<f64>,
}

#[pymethods]
impl PyShaping {
    #[new]
    fn new(x_user: &Bound<'_, PyAny>) -> PyResult<Self> {
        Ok(Self { x_user: point(x_user, "x_user")? })
    }

    fn __eq__(&self, other: &Bound<'_, PyAny>) -> bool {
        same(Feedback::Shaping { x_user: self.x_user.clone() }, other)
    }

    fn __reduce__<'py>(&self, py: Python<'py>) -> (Bound<'py, pyo3::types::PyType>, (Vec<f64>,)) {
        (py.get_type::<Self>(), (self.x_user.clone(),))
    }

    /// The DM's point, a numpy array of shape `(d,)`.
    #[getter]
    fn x_user<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        array1(py, &self.x_user)
    }

    /// `"shaping"`.
    #[getter]
    fn kind(&self) -> &'static str {
        "shaping"
    }

    fn __repr__(&self) -> String {
        format!("Shaping(x_user={:?})", self.x_user)
    }
}

/// Preference (eq. 9): the DM marks the parameters of the shown point whose values look right
/// (`preferred`, one bool per parameter); the point itself is evaluated again.
#[pyclass(module = "ibo._ibo", name = "Preference", frozen)]
pub struct PyPreference {
    preferred: Vec<bool>,
}

#[pymethods]
impl PyPreference {
    #[new]
    fn new(preferred: &Bound<'_, PyAny>) -> PyResult<Self> {
        Ok(Self { preferred: convert::flags(preferred, "preferred")? })
    }

    fn __eq__(&self, other: &Bound<'_, PyAny>) -> bool {
        same(Feedback::Preference { preferred: self.preferred.clone() }, other)
    }

    fn __reduce__<'py>(&self, py: Python<'py>) -> (Bound<'py, pyo3::types::PyType>, (Vec<bool>,)) {
        (py.get_type::<Self>(), (self.preferred.clone(),))
    }

    /// One flag per parameter.
    #[getter]
    fn preferred(&self) -> Vec<bool> {
        self.preferred.clone()
    }

    /// `"preference"`.
    #[getter]
    fn kind(&self) -> &'static str {
        "preference"
    }

    fn __repr__(&self) -> String {
        format!("Preference(preferred={})", bools(&self.preferred))
    }
}

/// Both (eqs. 8 + 9): a moved point `x_user` and the preferred parameters.
#[pyclass(module = "ibo._ibo", name = "Mixture", frozen)]
pub struct PyMixture {
    x_user: Vec<f64>,
    preferred: Vec<bool>,
}

#[pymethods]
impl PyMixture {
    #[new]
    fn new(x_user: &Bound<'_, PyAny>, preferred: &Bound<'_, PyAny>) -> PyResult<Self> {
        let x_user = point(x_user, "x_user")?;
        let preferred = convert::flags(preferred, "preferred")?;
        if x_user.len() != preferred.len() {
            return Err(PyValueError::new_err(format!(
                "x_user has {} values but preferred {} flags; give one of each per parameter",
                x_user.len(),
                preferred.len()
            )));
        }
        Ok(Self { x_user, preferred })
    }

    fn __eq__(&self, other: &Bound<'_, PyAny>) -> bool {
        same(
            Feedback::Mixture { x_user: self.x_user.clone(), preferred: self.preferred.clone() },
            other,
        )
    }

    #[allow(clippy::type_complexity)]
    fn __reduce__<'py>(
        &self,
        py: Python<'py>,
    ) -> (Bound<'py, pyo3::types::PyType>, (Vec<f64>, Vec<bool>)) {
        (py.get_type::<Self>(), (self.x_user.clone(), self.preferred.clone()))
    }

    /// The DM's point, a numpy array of shape `(d,)`.
    #[getter]
    fn x_user<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        array1(py, &self.x_user)
    }

    /// One flag per parameter.
    #[getter]
    fn preferred(&self) -> Vec<bool> {
        self.preferred.clone()
    }

    /// `"mixture"`.
    #[getter]
    fn kind(&self) -> &'static str {
        "mixture"
    }

    fn __repr__(&self) -> String {
        format!("Mixture(x_user={:?}, preferred={})", self.x_user, bools(&self.preferred))
    }
}

/// `[True, False, ...]`, as Python writes a list of bools.
fn bools(flags: &[bool]) -> String {
    let names: Vec<&str> = flags.iter().map(|&f| if f { "True" } else { "False" }).collect();
    format!("[{}]", names.join(", "))
}

/// No answer: the optimizer runs an ordinary BO step in this episode.
#[pyclass(module = "ibo._ibo", name = "Skip", frozen)]
pub struct PySkip;

#[pymethods]
impl PySkip {
    #[new]
    fn new() -> Self {
        Self
    }

    fn __eq__(&self, other: &Bound<'_, PyAny>) -> bool {
        same(Feedback::Skip, other)
    }

    fn __reduce__<'py>(&self, py: Python<'py>) -> (Bound<'py, pyo3::types::PyType>, ()) {
        (py.get_type::<Self>(), ())
    }

    /// `"skip"`.
    #[getter]
    fn kind(&self) -> &'static str {
        "skip"
    }

    fn __repr__(&self) -> &'static str {
        "Skip()"
    }
}

/// Whether `other` is the same feedback (any of the classes, or a dict of the web API's form).
fn same(feedback: Feedback, other: &Bound<'_, PyAny>) -> bool {
    to_feedback(other).is_ok_and(|o| o == feedback)
}

/// Feedback from one of the four classes, or from a dict in the web API's form
/// (`{"kind": "mixture", "x_user": [...], "preferred": [...]}`).
pub fn to_feedback(object: &Bound<'_, PyAny>) -> PyResult<Feedback> {
    if let Ok(f) = object.cast::<PyShaping>() {
        return Ok(Feedback::Shaping { x_user: f.get().x_user.clone() });
    }
    if let Ok(f) = object.cast::<PyPreference>() {
        return Ok(Feedback::Preference { preferred: f.get().preferred.clone() });
    }
    if let Ok(f) = object.cast::<PyMixture>() {
        let f = f.get();
        return Ok(Feedback::Mixture { x_user: f.x_user.clone(), preferred: f.preferred.clone() });
    }
    if object.cast::<PySkip>().is_ok() {
        return Ok(Feedback::Skip);
    }
    if object.is_instance_of::<PyDict>() {
        let text: String =
            object.py().import("json")?.call_method1("dumps", (object,))?.extract()?;
        return serde_json::from_str(&text).map_err(|e| {
            PyValueError::new_err(format!(
                "this dict is not feedback ({e}); give {{\"kind\": \"mixture\", \"x_user\": [...], \
                 \"preferred\": [...]}}, \"shaping\" with x_user, \"preference\" with preferred, \
                 or \"skip\""
            ))
        });
    }
    Err(PyTypeError::new_err(format!(
        "feedback must be ibo.Shaping, ibo.Preference, ibo.Mixture or ibo.Skip (or a dict of the \
         web API's form), not {}",
        object.get_type().name()?
    )))
}

/// The Python object of `feedback`.
pub fn from_feedback(py: Python<'_>, feedback: &Feedback) -> PyResult<Py<PyAny>> {
    Ok(match feedback {
        Feedback::Shaping { x_user } => {
            Py::new(py, PyShaping { x_user: x_user.clone() })?.into_any()
        }
        Feedback::Preference { preferred } => {
            Py::new(py, PyPreference { preferred: preferred.clone() })?.into_any()
        }
        Feedback::Mixture { x_user, preferred } => {
            Py::new(py, PyMixture { x_user: x_user.clone(), preferred: preferred.clone() })?
                .into_any()
        }
        Feedback::Skip => Py::new(py, PySkip)?.into_any(),
    })
}

/// What the decision maker is shown: the episode, the best point so far with its return, the
/// bounds and the kinds of feedback the mode accepts (skip is always accepted).
#[pyclass(module = "ibo._ibo", name = "Query", frozen)]
pub struct PyQuery {
    pub(crate) inner: Query,
}

#[pymethods]
impl PyQuery {
    /// A query as the web server or another front end shows it: `episode` (0-based), `x_best`
    /// inside `bounds` (pairs, or anything with `.bounds` such as a Task), its `best_return`,
    /// and the kinds of feedback accepted (`allowed`, default all three).
    #[new]
    #[pyo3(signature = (episode, x_best, best_return, bounds, allowed=None, names=None))]
    fn new(
        episode: usize,
        x_best: &Bound<'_, PyAny>,
        best_return: f64,
        bounds: &Bound<'_, PyAny>,
        allowed: Option<Vec<String>>,
        names: Option<Vec<String>>,
    ) -> PyResult<Self> {
        let space = convert::space_of(bounds, names)?;
        let allowed = match allowed {
            None => vec![FeedbackKind::Mixture, FeedbackKind::Shaping, FeedbackKind::Preference],
            Some(names) => names
                .iter()
                .map(|n| {
                    serde_json::from_value::<FeedbackKind>(serde_json::Value::String(n.clone()))
                        .map_err(|_| {
                            PyValueError::new_err(format!(
                                "unknown feedback kind '{n}'; choose from mixture, shaping, \
                                 preference"
                            ))
                        })
                })
                .collect::<PyResult<_>>()?,
        };
        let inner =
            Query::with_allowed(episode, point(x_best, "x_best")?, best_return, space, allowed)
                .map_err(errors::session)?;
        Ok(Self { inner })
    }

    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<(Bound<'py, PyAny>, (String,))> {
        let function = py.import("ibo._ibo")?.getattr("_query_from_json")?;
        Ok((function, (serde_json::to_string(&self.inner).expect("a query serializes"),)))
    }

    /// 0-based episode index.
    #[getter]
    fn episode(&self) -> usize {
        self.inner.episode()
    }

    /// The shown point, a numpy array of shape `(d,)`.
    #[getter]
    fn x_best<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        array1(py, self.inner.x_best())
    }

    /// The return observed at `x_best`.
    #[getter]
    fn best_return(&self) -> f64 {
        self.inner.best_return()
    }

    /// The accepted kinds: some of `"shaping"`, `"preference"`, `"mixture"`.
    #[getter]
    fn allowed(&self) -> Vec<&'static str> {
        self.inner.allowed().iter().map(|k| k.name()).collect()
    }

    /// `[(lower, upper), ...]`.
    #[getter]
    fn bounds(&self) -> Vec<(f64, f64)> {
        convert::bounds(self.inner.space())
    }

    /// The parameters' names.
    #[getter]
    fn names(&self) -> Vec<String> {
        convert::names(self.inner.space())
    }

    fn __repr__(&self) -> String {
        format!(
            "Query(episode={}, best_return={}, allowed={:?})",
            self.inner.episode(),
            self.inner.best_return(),
            self.allowed()
        )
    }
}

/// Unpickles a `Query`.
#[pyfunction]
pub fn _query_from_json(text: &str) -> PyResult<PyQuery> {
    let inner: Query = serde_json::from_str(text).map_err(|e| errors::state("Query", e))?;
    Ok(PyQuery { inner })
}

/// When the decision maker is asked, once the initial design is complete (never during it).
/// Build with `Metric.regular(every)`,
/// `Metric.random(epsilon)` or `Metric.improvement(window, threshold, relative_to)`.
#[pyclass(module = "ibo._ibo", name = "Metric", frozen)]
#[derive(Clone)]
pub struct PyMetric {
    pub(crate) inner: MetricConfig,
}

#[pymethods]
impl PyMetric {
    /// Ask every `every` episodes (default 25).
    #[staticmethod]
    #[pyo3(signature = (every=25))]
    fn regular(every: usize) -> PyResult<Self> {
        checked(MetricConfig::Regular { every })
    }

    /// Ask in an episode when a uniform draw exceeds `epsilon` (default 0.9).
    #[staticmethod]
    #[pyo3(signature = (epsilon=0.9))]
    fn random(epsilon: f64) -> PyResult<Self> {
        checked(MetricConfig::Random { epsilon })
    }

    /// Ask when the best value's improvement per episode over the last `window` episodes
    /// falls below `threshold` times the run's mean improvement per episode (defaults 25 and
    /// 0.1). `relative_to="best"` divides by |best at the window's start| instead, this
    /// project's earlier definition (then a threshold such as 0.001 per episode).
    #[staticmethod]
    #[pyo3(signature = (window=25, threshold=0.1, relative_to="run"))]
    fn improvement(window: usize, threshold: f64, relative_to: &str) -> PyResult<Self> {
        let relative_to = match relative_to {
            "run" => RateBase::Run,
            "best" => RateBase::Best,
            other => {
                return Err(PyValueError::new_err(format!(
                    "relative_to={other:?} is not a base of the improvement rate; give \"run\" \
                     (the run's mean rate, the default) or \"best\" (|best at the window's start|)"
                )))
            }
        };
        checked(MetricConfig::Improvement { window, threshold, relative_to })
    }

    /// `"regular"`, `"random"` or `"improvement"`.
    #[getter]
    fn kind(&self) -> &'static str {
        match self.inner {
            MetricConfig::Regular { .. } => "regular",
            MetricConfig::Random { .. } => "random",
            MetricConfig::Improvement { .. } => "improvement",
        }
    }

    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<(Bound<'py, PyAny>, (String,))> {
        let function = py.import("ibo._ibo")?.getattr("_metric_from_json")?;
        Ok((function, (serde_json::to_string(&self.inner).expect("a metric serializes"),)))
    }

    fn __repr__(&self) -> String {
        match self.inner {
            MetricConfig::Regular { every } => format!("Metric.regular(every={every})"),
            MetricConfig::Random { epsilon } => format!("Metric.random(epsilon={epsilon})"),
            MetricConfig::Improvement { window, threshold, relative_to } => {
                let base = relative_to.name();
                format!(
                    "Metric.improvement(window={window}, threshold={threshold}, \
                     relative_to={base:?})"
                )
            }
        }
    }
}

/// Unpickles a `Metric`.
#[pyfunction]
pub fn _metric_from_json(text: &str) -> PyResult<PyMetric> {
    let inner: MetricConfig = serde_json::from_str(text).map_err(|e| errors::state("Metric", e))?;
    checked(inner)
}

fn checked(inner: MetricConfig) -> PyResult<PyMetric> {
    inner.build().map_err(errors::session)?;
    Ok(PyMetric { inner })
}

/// A metric from a `Metric` or a name (`"regular"`, `"random"`, `"improvement"`, with the
/// defaults).
pub fn to_metric(object: &Bound<'_, PyAny>) -> PyResult<MetricConfig> {
    if let Ok(metric) = object.cast::<PyMetric>() {
        return Ok(metric.get().inner.clone());
    }
    if let Ok(name) = object.extract::<String>() {
        return name.parse::<MetricConfig>().map_err(errors::session);
    }
    Err(PyTypeError::new_err(
        "metric must be an ibo.Metric or one of \"regular\", \"random\", \"improvement\"",
    ))
}

/// A reproducible stand-in for a person who knows a good point `x_ref` (your units): it moves
/// the `dims` parameters of the shown point that are farthest from `x_ref` the fraction `step`
/// of the way toward it, with hand noise of `noise_sd` (a fraction of each range), and prefers
/// the `dims` parameters closest to it. `bounds` is the search space (pairs, or anything with
/// `.bounds`, such as an Optimizer or a Task).
#[pyclass(module = "ibo._ibo", name = "SimulatedDecisionMaker")]
pub struct PySimulatedDecisionMaker {
    pub(crate) inner: SimulatedDecisionMaker,
}

#[pymethods]
impl PySimulatedDecisionMaker {
    #[new]
    #[pyo3(signature = (x_ref, bounds, *, dims=2, step=0.5, noise_sd=0.02, seed=0))]
    fn new(
        x_ref: &Bound<'_, PyAny>,
        bounds: &Bound<'_, PyAny>,
        dims: usize,
        step: f64,
        noise_sd: f64,
        seed: u64,
    ) -> PyResult<Self> {
        let x_ref = point(x_ref, "x_ref")?;
        let space = convert::space_of(bounds, None)?;
        let inner = SimulatedDecisionMaker::builder(x_ref)
            .dims(dims)
            .step(step)
            .noise_sd(noise_sd)
            .seed(seed)
            .build(&space)
            .map_err(errors::session)?;
        Ok(Self { inner })
    }

    /// The answer to `query`: Mixture, Shaping or Preference, the richest the query allows.
    /// Raises `ValueError` for a query over another number of parameters than `x_ref` has.
    fn query(&mut self, py: Python<'_>, query: &PyQuery) -> PyResult<Py<PyAny>> {
        self.check_dim(query.inner.space().dim())?;
        from_feedback(py, &self.inner.query(&query.inner))
    }

    fn __call__(&mut self, py: Python<'_>, query: &PyQuery) -> PyResult<Py<PyAny>> {
        self.query(py, query)
    }

    /// The reference point, a numpy array.
    #[getter]
    fn x_ref<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        array1(py, self.inner.x_ref())
    }

    /// Pickles with its settings and the position in its noise stream: the copy answers the
    /// next query as the original would.
    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<(Bound<'py, PyAny>, (String,))> {
        let function = py.import("ibo._ibo")?.getattr("_simulated_dm_from_json")?;
        let state = serde_json::to_string(&self.inner).expect("a simulated DM serializes");
        Ok((function, (state,)))
    }
}

impl PySimulatedDecisionMaker {
    /// `ValueError` unless the reference point has `dim` coordinates: a decision maker built
    /// for another task would skip every query and turn the run into a baseline unnoticed.
    pub(crate) fn check_dim(&self, dim: usize) -> PyResult<()> {
        let known = self.inner.x_ref().len();
        if known == dim {
            return Ok(());
        }
        Err(PyValueError::new_err(format!(
            "this SimulatedDecisionMaker knows a reference point of {known} parameters, but the \
             session has {dim}: build it with the session's bounds and a reference point of \
             {dim} values, SimulatedDecisionMaker(x_ref, session)"
        )))
    }
}

/// Unpickles a `SimulatedDecisionMaker`.
#[pyfunction]
pub fn _simulated_dm_from_json(text: &str) -> PyResult<PySimulatedDecisionMaker> {
    let inner: SimulatedDecisionMaker =
        serde_json::from_str(text).map_err(|e| errors::state("SimulatedDecisionMaker", e))?;
    Ok(PySimulatedDecisionMaker { inner })
}
