//! Rust errors as Python exceptions. Bad input (a wrong length, NaN, a value out of bounds, an
//! unknown name, an invalid setting, a corrupt state string) raises `ValueError`; everything
//! else (a numerical failure, a call out of order, a failed run) raises `ibo.IboError`. The
//! message is the Rust error's, cause chain included, so it says what to do.

use pyo3::create_exception;
use pyo3::exceptions::{PyException, PyValueError};
use pyo3::PyErr;

create_exception!(
    ibo,
    IboError,
    PyException,
    "An error of ibo that is not bad input: a numerical failure, a call out of order, a failed \
     run. Bad input raises ValueError (or TypeError for a wrong type)."
);

/// The error's message with its causes, "a: b: c".
pub fn message(error: &(dyn std::error::Error + 'static)) -> String {
    let mut text = error.to_string();
    let mut source = error.source();
    while let Some(cause) = source {
        let cause_text = cause.to_string();
        if !text.contains(&cause_text) {
            text.push_str(": ");
            text.push_str(&cause_text);
        }
        source = cause.source();
    }
    python_names(text)
}

/// The library's messages name its Rust API where a Python user knows other names; these are
/// replaced (the list covers every message that names a Rust item and can reach Python).
fn python_names(text: String) -> String {
    const NAMES: [(&str, &str); 7] = [
        ("next_step() returned Step::Query", "next_step() returned an ibo.Query"),
        ("one value per entry of parameter_bounds()", "one value per parameter (see Task.bounds)"),
        ("see action_spec()", "see Environment.action_names"),
        ("invalid setting 'predict': ", ""),
        ("invalid setting 'lambda'", "invalid setting 'ucb_lambda'"),
        ("invalid setting 'x': ", ""),
        ("invalid setting 'abandon': ", ""),
    ];
    NAMES.iter().fold(text, |text, (rust, python)| text.replace(rust, python))
}

/// `ValueError` with the error's message.
pub fn value_error(error: &(dyn std::error::Error + 'static)) -> PyErr {
    PyValueError::new_err(message(error))
}

/// `ibo.IboError` with the error's message.
pub fn ibo_error(error: &(dyn std::error::Error + 'static)) -> PyErr {
    IboError::new_err(message(error))
}

/// A core error: numerical failures are `IboError`, everything else is bad input.
pub fn core(error: ibo_core::Error) -> PyErr {
    match error {
        ibo_core::Error::Numerical { .. } => ibo_error(&error),
        _ => value_error(&error),
    }
}

/// A session error: out-of-order calls and the DM's rejection limit are `IboError`.
pub fn session(error: ibo_interactive::Error) -> PyErr {
    use ibo_interactive::Error as E;
    match error {
        E::Core(core_error) => core(core_error),
        E::OutOfOrder { .. } | E::RejectionLimit { .. } => ibo_error(&error),
        _ => value_error(&error),
    }
}

/// An environment error: stepping a finished episode is `IboError`, the rest is bad input.
pub fn env(error: ibo_envs::EnvError) -> PyErr {
    match error {
        ibo_envs::EnvError::EpisodeOver { .. } => ibo_error(&error),
        _ => value_error(&error),
    }
}

/// A state string that does not parse.
pub fn state(what: &str, error: serde_json::Error) -> PyErr {
    PyValueError::new_err(format!(
        "this is not a valid {what} state string ({error}); pass the text that state() returned, \
         unchanged"
    ))
}
