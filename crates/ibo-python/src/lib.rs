//! The Python package `ibo` (its native part, `ibo._ibo`), built by maturin from
//! `python/pyproject.toml`. It is a thin layer: every class wraps the Rust type that does the
//! work (`Optimizer`, `InteractiveOptimizer` and the run loop, `Task`), converts arrays at the
//! edge ([`convert`]), and turns errors into Python exceptions ([`errors`]). The pure-Python
//! parts (the web client, the Gymnasium environment, the Optuna sampler) live in
//! `python/ibo/`.

mod convert;
mod errors;
mod feedback;
mod optimizer;
mod session;
mod shared;
mod tasks;

use pyo3::prelude::*;

/// ibo's native module: Bayesian optimization with a human in the loop.
#[pymodule]
#[pyo3(name = "_ibo")]
fn ibo_native(module: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = module.py();
    module.add("IboError", py.get_type::<errors::IboError>())?;
    module.add("__version__", env!("CARGO_PKG_VERSION"))?;
    module.add_class::<optimizer::PyOptimizer>()?;
    module.add_function(wrap_pyfunction!(optimizer::_optimizer_from_state, module)?)?;
    module.add_class::<session::PyInteractiveSession>()?;
    module.add_function(wrap_pyfunction!(session::_session_from_state, module)?)?;
    module.add_function(wrap_pyfunction!(session::_episode_from_json, module)?)?;
    module.add_function(wrap_pyfunction!(feedback::_query_from_json, module)?)?;
    module.add_function(wrap_pyfunction!(feedback::_metric_from_json, module)?)?;
    module.add_function(wrap_pyfunction!(feedback::_simulated_dm_from_json, module)?)?;
    module.add_class::<session::PyEvaluate>()?;
    module.add_class::<session::PyEpisode>()?;
    module.add_class::<feedback::PyQuery>()?;
    module.add_class::<feedback::PyShaping>()?;
    module.add_class::<feedback::PyPreference>()?;
    module.add_class::<feedback::PyMixture>()?;
    module.add_class::<feedback::PySkip>()?;
    module.add_class::<feedback::PyMetric>()?;
    module.add_class::<feedback::PySimulatedDecisionMaker>()?;
    module.add_class::<tasks::PyTask>()?;
    module.add_class::<tasks::PyEnvironment>()?;
    module.add_class::<tasks::PyTestFunction>()?;
    module.add_function(wrap_pyfunction!(tasks::task_names, module)?)?;
    Ok(())
}
