//! `ibo.Optimizer`: the ask/tell optimizer of `ibo_core`.

use crate::convert::{self, array1, array2, number, point};
use crate::errors;
use crate::shared::{Held, Shared, Wait};
use ibo_core::{
    Acquisition, Direction, Kernel, Optimizer, OptimizerConfig, Space, DEFAULT_UCB_LAMBDA,
};
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// `"maximize"`/`"max"` or `"minimize"`/`"min"`, in any case.
pub fn direction(text: &str) -> PyResult<Direction> {
    text.trim().to_ascii_lowercase().parse::<Direction>().map_err(errors::core)
}

/// The acquisition `name` with its parameter, and the one for noisy fits
/// (`OptimizerConfig::noisy_acquisition`): `"auto"` is log-EI with UCB for noisy fits, a named
/// acquisition is used at every ask. A parameter that would be dropped silently (`ucb_lambda`
/// with EI, log-EI or PI, `kappa` with UCB) is refused. The defaults are a margin of 0 and a
/// UCB weight of 2.
fn acquisition_of(
    name: &str,
    kappa: Option<f64>,
    ucb_lambda: Option<f64>,
) -> PyResult<(Acquisition, Option<Acquisition>)> {
    let (margin, weight) = (kappa.unwrap_or(0.0), ucb_lambda.unwrap_or(DEFAULT_UCB_LAMBDA));
    if name.trim().eq_ignore_ascii_case("auto") {
        let acquisition = Acquisition::LogEi { kappa: margin };
        acquisition.validate().map_err(errors::core)?;
        let noisy = Acquisition::Ucb { lambda: weight };
        noisy.validate().map_err(errors::core)?;
        return Ok((acquisition, Some(noisy)));
    }
    let acquisition = Acquisition::from_name(name, margin, weight).map_err(|e| match e {
        ibo_core::Error::Unknown { kind, name, allowed } => {
            errors::core(ibo_core::Error::Unknown {
                kind,
                name,
                allowed: format!("auto, {allowed}"),
            })
        }
        other => errors::core(other),
    })?;
    let ucb = matches!(acquisition, Acquisition::Ucb { .. });
    if ucb && kappa.is_some() {
        return Err(pyo3::exceptions::PyValueError::new_err(
            "kappa is the margin of EI, log-EI and PI; UCB's parameter is ucb_lambda (drop \
             kappa, or choose another acquisition)",
        ));
    }
    if !ucb && ucb_lambda.is_some() {
        return Err(pyo3::exceptions::PyValueError::new_err(format!(
            "ucb_lambda is the weight of acquisition=\"ucb\"; {name:?} uses the margin kappa \
             instead (drop ucb_lambda, or pass acquisition=\"ucb\" or \"auto\")"
        )));
    }
    Ok((acquisition, None))
}

/// The optimizer settings that `Optimizer` and `InteractiveSession` share, read from keyword
/// arguments with the library's defaults.
#[allow(clippy::too_many_arguments)]
pub fn config(
    space: Space,
    direction: &str,
    kernel: &str,
    acquisition: &str,
    kappa: Option<f64>,
    ucb_lambda: Option<f64>,
    initial_points: usize,
    candidates: usize,
    local_candidates: usize,
    polish_starts: usize,
    polish_iterations: usize,
    lengthscale_prior: bool,
    lengthscales: &str,
    lengthscale_spread: f64,
    pending_fantasy: &str,
    output_warping: &str,
    prior_mean: &str,
    augmented_ei: bool,
    seed: u64,
) -> PyResult<OptimizerConfig> {
    let mut config = OptimizerConfig::new(space);
    config.direction = crate::optimizer::direction(direction)?;
    if kernel != "auto" {
        config.kernel = kernel.parse::<Kernel>().map_err(|_| {
            errors::core(ibo_core::Error::Unknown {
                kind: "kernel",
                name: kernel.to_string(),
                allowed: format!("auto, {}", Kernel::NAMES),
            })
        })?;
        config.kernel_alternatives.clear();
    }
    (config.acquisition, config.noisy_acquisition) =
        acquisition_of(acquisition, kappa, ucb_lambda)?;
    config.initial_points = initial_points;
    config.candidates = candidates;
    config.local_candidates = local_candidates;
    config.polish_starts = polish_starts;
    config.polish_iterations = polish_iterations;
    config.fit.lengthscale_prior = lengthscale_prior;
    config.fit.lengthscales = lengthscales.parse().map_err(errors::core)?;
    config.fit.lengthscale_spread = lengthscale_spread;
    config.pending_fantasy = pending_fantasy.parse().map_err(errors::core)?;
    config.output_warping = output_warping.parse().map_err(errors::core)?;
    config.fit.prior_mean = prior_mean.parse().map_err(errors::core)?;
    if augmented_ei && config.noisy_acquisition.is_some() && ucb_lambda.is_some() {
        return Err(pyo3::exceptions::PyValueError::new_err(
            "ucb_lambda weighs acquisition=\"auto\"'s UCB, which augmented_ei=True turns off \
             (augmented log-EI at every ask); drop ucb_lambda, or drop augmented_ei",
        ));
    }
    config.augmented_ei = augmented_ei;
    if augmented_ei {
        // Augmented log-EI at every ask: the config says so (see noisy_acquisition).
        config.noisy_acquisition = None;
    }
    config.seed = seed;
    config.validate().map_err(errors::core)?;
    Ok(config)
}

/// Bayesian optimization by ask and tell over a box.
///
/// `bounds` is a sequence of `(lower, upper)` pairs, one per parameter, in your units; `names`
/// names the parameters (default `x0, x1, ...`). `direction` is `"maximize"` (the default, as
/// for returns of a policy) or `"minimize"`. The GP's `kernel` is `"auto"` (the default:
/// Matern 3/2 or 5/2, whichever has the higher marginal likelihood at each full fit) or one of
/// `"matern12"`, `"matern32"`, `"matern52"` and `"se"`; its `lengthscales` are one per parameter
/// (`"ard"`, the default, pulled toward their geometric mean by a normal prior on their logs
/// with standard deviation `lengthscale_spread`, 0 for none), one shared (`"isotropic"`, the
/// paper's GP) or chosen by BIC at every full fit (`"auto"`), fitted by marginal likelihood
/// (with the Hvarfner et al. 2024 lengthscale prior if `lengthscale_prior=True`). Points asked
/// and not yet told are pending; the next ask gives them the value `pending_fantasy` says
/// (`"believer"`, the default, `"liar-worst"` or `"liar-mean"`). The model sees the told values
/// standardized and, with `output_warping="yeo-johnson"` (the default), through the Yeo-Johnson
/// power transform that makes them look most Gaussian (`"none"`: standardized only, the paper's
/// model); `predict` maps back to your units. The GP's `prior_mean`, what its predictions
/// revert to far from the data, is `"alternating"` (the default: a constant fitted by marginal
/// likelihood, with every other ask chosen under the zero mean instead), `"constant"`, or
/// `"zero"` (the paper's: zero on the standardized returns, about their average). With a fitted
/// constant, `predict` and `recommend` use it; `prior_mean_value` gives the mean in your units.
/// The `acquisition` is `"auto"` (the default: log-EI, and UCB at an ask whose fit gives the
/// noise more than 1 % of the signal variance, where an incumbent to improve on is itself
/// uncertain), `"log-ei"`, `"ei"`, `"pi"` or `"ucb"` (used at every ask), with margin `kappa`
/// (EI, log-EI, PI, auto's log-EI; default 0) or weight `ucb_lambda` (UCB, auto's UCB; default
/// 2); a parameter that would be dropped is refused. With `augmented_ei=True`, for
/// noisy returns, EI and log-EI are weighted by how much one more sample at a point would
/// tell given the fitted noise (Huang et al. 2006's augmented EI), so the asks stop crowding
/// the best point; with the noise fitted at its floor it is plain EI. It replaces `"auto"`'s
/// UCB: log-EI, augmented, at every ask (so `ucb_lambda` is refused with it). The first
/// `initial_points` asks are a quasi-random design (with points pending, until told and pending
/// points fill it). Everything is seeded by `seed`: the same
/// seed and the same told values give the same points, in Python as in Rust.
///
/// One `Optimizer` may be used from several threads (a thread pool that tells results while
/// the main thread asks, Optuna's `n_jobs`): each call waits, without holding the GIL, until
/// the one running in another thread has finished.
#[pyclass(module = "ibo._ibo", name = "Optimizer", frozen)]
pub struct PyOptimizer {
    inner: Shared<Optimizer>,
}

impl PyOptimizer {
    pub(crate) fn new_from(inner: Optimizer) -> Self {
        Self { inner: Shared::new(inner) }
    }

    /// The optimizer, once no other thread holds it (see [`Shared`]). No call holds it while
    /// it runs Python code, so re-entry can only come from a finalizer run by the garbage
    /// collector during such a call: an error, not a wait for itself.
    /// Hands the points of an ask over to the caller as `array`, with the lock released (a
    /// signal handler may use this optimizer). Python's signal handlers run last: a Ctrl-C that
    /// arrived while the GIL was released raises its `KeyboardInterrupt` here or while the
    /// array was built. Then the caller never sees the points, and they are given up instead
    /// of staying pending for the rest of the run.
    fn handed_over<'py>(
        &self,
        py: Python<'py>,
        array: PyResult<Bound<'py, PyAny>>,
        asked: &[Vec<f64>],
    ) -> PyResult<Bound<'py, PyAny>> {
        array.and_then(|array| py.check_signals().map(|()| array)).inspect_err(|_| {
            if let Ok(mut inner) = self.lock(py) {
                for x in asked {
                    // Pending a moment ago; told or abandoned since only by a signal handler.
                    let _ = inner.abandon(x);
                }
            }
        })
    }

    pub(crate) fn lock(&self, py: Python<'_>) -> PyResult<Held<'_, Optimizer>> {
        self.inner.lock(py).map_err(|wait| match wait {
            Wait::Reentered => errors::IboError::new_err(
                "this Optimizer is in use by a call further up this thread (a finalizer or \
                 callback ran during it); use it after that call returns",
            ),
            Wait::Interrupted(error) => error,
        })
    }
}

#[pymethods]
impl PyOptimizer {
    #[new]
    #[pyo3(signature = (
        bounds, *, names=None, direction="maximize", kernel="auto", acquisition="auto",
        kappa=None, ucb_lambda=None, initial_points=10, candidates=1024, local_candidates=256,
        polish_starts=4, polish_iterations=20, lengthscale_prior=false, lengthscales="ard",
        lengthscale_spread=0.5, pending_fantasy="believer", output_warping="yeo-johnson",
        prior_mean="alternating", augmented_ei=false, seed=0
    ))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        bounds: &Bound<'_, PyAny>,
        names: Option<Vec<String>>,
        direction: &str,
        kernel: &str,
        acquisition: &str,
        kappa: Option<f64>,
        ucb_lambda: Option<f64>,
        initial_points: usize,
        candidates: usize,
        local_candidates: usize,
        polish_starts: usize,
        polish_iterations: usize,
        lengthscale_prior: bool,
        lengthscales: &str,
        lengthscale_spread: f64,
        pending_fantasy: &str,
        output_warping: &str,
        prior_mean: &str,
        augmented_ei: bool,
        seed: u64,
    ) -> PyResult<Self> {
        let space = convert::space(bounds, names)?;
        let config = config(
            space,
            direction,
            kernel,
            acquisition,
            kappa,
            ucb_lambda,
            initial_points,
            candidates,
            local_candidates,
            polish_starts,
            polish_iterations,
            lengthscale_prior,
            lengthscales,
            lengthscale_spread,
            pending_fantasy,
            output_warping,
            prior_mean,
            augmented_ei,
            seed,
        )?;
        Ok(Self::new_from(Optimizer::new(config).map_err(errors::core)?))
    }

    /// The next point to evaluate, a numpy array of shape `(d,)` in your units. The GIL is
    /// released while the model is fitted and the acquisition maximized. On an error nothing
    /// changes; a Ctrl-C during the ask raises `KeyboardInterrupt` and leaves no point pending.
    fn ask<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let x = {
            let mut guard = self.lock(py)?;
            let inner: &mut Optimizer = &mut guard;
            py.detach(|| inner.ask()).map_err(errors::core)?
        };
        self.handed_over(py, array1(py, &x), std::slice::from_ref(&x))
    }

    /// `q` points to evaluate at once (several workers), a numpy array of shape `(q, d)`.
    /// Every asked point stays pending until it is told or abandoned, and later asks account
    /// for pending points (see `pending_fantasy`), so the points are distinct. On an error
    /// nothing changes; a Ctrl-C during the ask raises `KeyboardInterrupt` and leaves none of
    /// the `q` points pending.
    fn ask_batch<'py>(&self, py: Python<'py>, q: usize) -> PyResult<Bound<'py, PyAny>> {
        let (points, dim) = {
            let mut guard = self.lock(py)?;
            let inner: &mut Optimizer = &mut guard;
            let points = py.detach(|| inner.ask_batch(q)).map_err(errors::core)?;
            (points, guard.space().dim())
        };
        self.handed_over(py, array2(py, &points, dim), &points)
    }

    /// Records that `x` (length `d`, inside the bounds) has the finite value `y`. Any point
    /// can be told, asked or not, in any order; an asked point told as asked (to within 1e-6
    /// of the range in every coordinate, which absorbs a float32 cast or a rounding to 6
    /// decimals) is no longer pending. A point told farther from the asked one (clipped,
    /// rounded coarsely) leaves that one pending: `abandon` it. On an error nothing changes.
    fn tell(&self, py: Python<'_>, x: &Bound<'_, PyAny>, y: &Bound<'_, PyAny>) -> PyResult<()> {
        let x = point(x, "x")?;
        let y = number(y, "y")?;
        self.lock(py)?.tell(&x, y).map_err(errors::core)
    }

    /// Gives up the pending point `x` (its evaluation failed): later asks no longer count it.
    /// Raises `ValueError` if `x` is not pending.
    fn abandon(&self, py: Python<'_>, x: &Bound<'_, PyAny>) -> PyResult<()> {
        let x = point(x, "x")?;
        self.lock(py)?.abandon(&x).map_err(errors::core)
    }

    /// The points asked and not yet told or abandoned, oldest first: shape `(k, d)`.
    #[getter]
    fn pending<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let (rows, dim) = {
            let inner = self.lock(py)?;
            (inner.pending().to_vec(), inner.space().dim())
        };
        array2(py, &rows, dim)
    }

    /// The best observation as `(x, y)` (numpy array, float) in the optimizer's direction, or
    /// `None` before the first tell.
    #[getter]
    fn best<'py>(&self, py: Python<'py>) -> PyResult<Option<(Bound<'py, PyAny>, f64)>> {
        let found = best_of(&*self.lock(py)?);
        best_object(py, found)
    }

    /// The told point whose posterior mean is best, as `(x, mean)` (numpy array, float; your
    /// units and sign; with an output warping `mean` is the posterior median, as in `predict`):
    /// a report for noisy returns, where `best` is often a lucky draw. On a noiseless objective
    /// report `best`: the fit may take part of its roughness for noise (on noiseless Branin this
    /// point's median regret was 3.7 times `best`'s after 60 evaluations; on Hartmann-6 with 5 %
    /// noise 0.92 times). Before the first fit (in the initial design, or while every told value
    /// is equal) it is `best`. `None` before the first tell.
    fn recommend<'py>(&self, py: Python<'py>) -> PyResult<Option<(Bound<'py, PyAny>, f64)>> {
        let mut guard = self.lock(py)?;
        let inner: &mut Optimizer = &mut guard;
        let recommendation = py.detach(|| inner.recommend());
        drop(guard);
        recommendation.map(|r| Ok((array1(py, &r.x)?, r.mean))).transpose()
    }

    /// The told points, a numpy array of shape `(n, d)`.
    #[getter(X)]
    fn points<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let (rows, dim) = told_points(&*self.lock(py)?);
        array2(py, &rows, dim)
    }

    /// The told values, a numpy array of shape `(n,)`.
    #[getter]
    fn y<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let values = told_values(&*self.lock(py)?);
        array1(py, &values)
    }

    /// Number of told observations.
    fn __len__(&self, py: Python<'_>) -> PyResult<usize> {
        Ok(self.lock(py)?.observations().len())
    }

    /// Number of parameters `d`.
    #[getter]
    fn dim(&self, py: Python<'_>) -> PyResult<usize> {
        Ok(self.lock(py)?.space().dim())
    }

    /// `[(lower, upper), ...]`, one pair per parameter.
    #[getter]
    fn bounds(&self, py: Python<'_>) -> PyResult<Vec<(f64, f64)>> {
        Ok(convert::bounds(self.lock(py)?.space()))
    }

    /// The parameters' names.
    #[getter]
    fn names(&self, py: Python<'_>) -> PyResult<Vec<String>> {
        Ok(convert::names(self.lock(py)?.space()))
    }

    /// `"maximize"` or `"minimize"`.
    #[getter]
    fn direction(&self, py: Python<'_>) -> PyResult<&'static str> {
        Ok(match self.lock(py)?.config().direction {
            Direction::Maximize => "maximize",
            Direction::Minimize => "minimize",
        })
    }

    /// Whether the next ask is still a point of the initial design. (While every told value
    /// is equal, later asks continue the design's sequence, but the design is over.)
    #[getter]
    fn in_initial_design(&self, py: Python<'_>) -> PyResult<bool> {
        Ok(self.lock(py)?.in_initial_design())
    }

    /// The Yeo-Johnson power (a float in `[0, 2]`) that the told values are warped with now,
    /// refitted at every tell: 1 is the identity, above 1 the bad values are compressed, below 1
    /// the good ones. `None` with `output_warping="none"`, before 3 values are told, or while
    /// all told values are equal.
    #[getter]
    fn output_warping_power(&self, py: Python<'_>) -> PyResult<Option<f64>> {
        Ok(self.lock(py)?.output_warping_power())
    }

    /// The model's prior mean in your units: the level its predictions revert to far from the
    /// data. With `prior_mean="constant"` or `"alternating"` it is the fitted constant, with
    /// `"zero"` about the average of the told values (the zero of the standardized, warped
    /// values). `None` before the first fit (in the initial design, or while every told value
    /// is equal).
    #[getter]
    fn prior_mean_value(&self, py: Python<'_>) -> PyResult<Option<f64>> {
        let mut guard = self.lock(py)?;
        let inner: &mut Optimizer = &mut guard;
        Ok(py.detach(|| inner.prior_mean_value()))
    }

    /// The fitted hyperparameters as a dict (`lengthscales` in unit-cube units, one per
    /// parameter; `signal_variance` and `noise_variance` in standardized units), or `None`
    /// before the first fit.
    #[getter]
    fn hyperparameters<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        let Some(h) = self.lock(py)?.hyperparameters().cloned() else { return Ok(None) };
        let dict = PyDict::new(py);
        dict.set_item("lengthscales", array1(py, &h.lengthscales)?)?;
        dict.set_item("signal_variance", h.signal_variance)?;
        dict.set_item("noise_variance", h.noise_variance)?;
        Ok(Some(dict))
    }

    /// The acquisition that the last fit chooses, as in `config`: `config["noisy_acquisition"]`
    /// if the fit gives the noise more than 1 % of the signal variance, else
    /// `config["acquisition"]` (also before the first fit). Read right after an ask, it is the
    /// one that ask maximized; the next ask refits and may choose the other.
    #[getter]
    fn current_acquisition<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let acquisition = self.lock(py)?.current_acquisition();
        let text = serde_json::to_string(&acquisition).expect("an acquisition serializes");
        py.import("json")?.call_method1("loads", (text,))
    }

    /// The posterior mean and standard deviation of the objective (your units and sign) at
    /// `points`, an array-like of shape `(m, d)`: two numpy arrays of shape `(m,)`. Needs at
    /// least one observation. With an output warping the mean is the posterior median and the
    /// standard deviation that of the model mapped back to first order.
    fn predict<'py>(
        &self,
        py: Python<'py>,
        points: &Bound<'py, PyAny>,
    ) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>)> {
        let rows: Vec<Vec<f64>> = match points.extract::<Vec<Bound<'py, PyAny>>>() {
            Ok(rows) if rows.first().is_some_and(|r| r.extract::<f64>().is_ok()) => {
                return Err(pyo3::exceptions::PyTypeError::new_err(
                    "points must be a sequence of points, shape (m, d), and this is one point: \
                     pass [x] (or x.reshape(1, -1)) to predict at x",
                ))
            }
            Ok(rows) => {
                rows.iter().map(|r| point(r, "each row of points")).collect::<PyResult<_>>()?
            }
            Err(_) => {
                return Err(pyo3::exceptions::PyTypeError::new_err(
                    "points must be a sequence of points, shape (m, d)",
                ))
            }
        };
        let mut guard = self.lock(py)?;
        let inner: &mut Optimizer = &mut guard;
        let out = py.detach(|| inner.predict(&rows)).map_err(errors::core)?;
        drop(guard);
        let means: Vec<f64> = out.iter().map(|p| p.0).collect();
        let sds: Vec<f64> = out.iter().map(|p| p.1).collect();
        Ok((array1(py, &means)?, array1(py, &sds)?))
    }

    /// The settings as a dict (the Rust `OptimizerConfig`'s JSON form).
    #[getter]
    fn config<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let text = serde_json::to_string(self.lock(py)?.config()).expect("a config serializes");
        py.import("json")?.call_method1("loads", (text,))
    }

    /// The whole state as a JSON string (settings, observations, random state, fitted
    /// hyperparameters): `Optimizer.from_state(opt.state())` asks the same next point, in
    /// Python as in Rust (`serde_json::from_str::<ibo_core::Optimizer>`).
    fn state(&self, py: Python<'_>) -> PyResult<String> {
        Ok(serde_json::to_string(&*self.lock(py)?).expect("an optimizer serializes"))
    }

    /// The optimizer saved by `state()` (in Python or Rust). A string that is not such a
    /// state raises `ValueError`.
    #[staticmethod]
    fn from_state(state: &str) -> PyResult<Self> {
        from_state(state)
    }

    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<(Bound<'py, PyAny>, (String,))> {
        let function = py.import("ibo._ibo")?.getattr("_optimizer_from_state")?;
        Ok((function, (self.state(py)?,)))
    }

    fn __copy__(&self, py: Python<'_>) -> PyResult<Self> {
        Ok(Self::new_from(self.lock(py)?.clone()))
    }

    fn __deepcopy__(&self, py: Python<'_>, _memo: &Bound<'_, PyAny>) -> PyResult<Self> {
        self.__copy__(py)
    }

    fn __repr__(&self, py: Python<'_>) -> PyResult<String> {
        let direction = self.direction(py)?;
        let inner = self.lock(py)?;
        Ok(format!(
            "Optimizer(dim={}, direction={:?}, observations={}, seed={})",
            inner.space().dim(),
            direction,
            inner.observations().len(),
            inner.config().seed
        ))
    }
}

// Copies out of a locked optimizer, so that numpy (which may run the garbage collector and
// with it a finalizer) runs after the lock is released.

/// The told points of `optimizer` and their dimension (also the session's `X`).
pub fn told_points(optimizer: &Optimizer) -> (Vec<Vec<f64>>, usize) {
    let rows = optimizer.observations().iter().map(|o| o.x.clone()).collect();
    (rows, optimizer.space().dim())
}

/// The told values of `optimizer`.
pub fn told_values(optimizer: &Optimizer) -> Vec<f64> {
    optimizer.observations().iter().map(|o| o.y).collect()
}

/// The best observation of `optimizer` as `(x, y)`, or `None`.
pub fn best_of(optimizer: &Optimizer) -> Option<(Vec<f64>, f64)> {
    optimizer.best().map(|o| (o.x.clone(), o.y))
}

/// [`best_of`]'s observation as `(numpy array, float)`.
pub fn best_object(
    py: Python<'_>,
    best: Option<(Vec<f64>, f64)>,
) -> PyResult<Option<(Bound<'_, PyAny>, f64)>> {
    best.map(|(x, y)| Ok((array1(py, &x)?, y))).transpose()
}

fn from_state(state: &str) -> PyResult<PyOptimizer> {
    let inner: Optimizer =
        serde_json::from_str(state).map_err(|e| errors::state("Optimizer", e))?;
    inner.config().validate().map_err(errors::core)?;
    Ok(PyOptimizer::new_from(inner))
}

/// Unpickles an `Optimizer` (the target of its `__reduce__`).
#[pyfunction]
pub fn _optimizer_from_state(state: &str) -> PyResult<PyOptimizer> {
    from_state(state)
}
