//! Conversions at the edge: numpy arrays out, sequences in, bounds into a `Space`.
//!
//! Arrays are made by numpy itself (`numpy.asarray` of a list), so the package needs no numpy C
//! API and stays within the stable ABI; at the sizes of BO (tens of coordinates) the copy is
//! negligible beside an ask.

use ibo_core::{Parameter, Space};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyList;

/// A float64 numpy array of shape `(len,)`.
pub fn array1<'py>(py: Python<'py>, values: &[f64]) -> PyResult<Bound<'py, PyAny>> {
    let numpy = py.import("numpy")?;
    let list = PyList::new(py, values)?;
    numpy.call_method1("asarray", (list, numpy.getattr("float64")?))
}

/// A float64 numpy array of shape `(rows.len(), width)`; `width` gives the shape of an empty
/// array.
pub fn array2<'py>(
    py: Python<'py>,
    rows: &[Vec<f64>],
    width: usize,
) -> PyResult<Bound<'py, PyAny>> {
    let numpy = py.import("numpy")?;
    let list = PyList::new(py, rows.iter().map(|row| PyList::new(py, row).expect("floats")))?;
    let array = numpy.call_method1("asarray", (list, numpy.getattr("float64")?))?;
    array.call_method1("reshape", (rows.len(), width))
}

/// A point from any sequence of numbers (a list, a tuple, a 1-d numpy array). A string, a
/// nested sequence or a non-number raises `TypeError`; the length and the values are checked
/// by the callee, which names the coordinate.
pub fn point(object: &Bound<'_, PyAny>, what: &str) -> PyResult<Vec<f64>> {
    if object.is_instance_of::<pyo3::types::PyString>() {
        return Err(pyo3::exceptions::PyTypeError::new_err(format!(
            "{what} must be a sequence of numbers, not a string"
        )));
    }
    let numpy = object.py().import("numpy")?;
    if object.is_instance(&numpy.getattr("ndarray")?)? {
        let ndim: usize = object.getattr("ndim")?.extract()?;
        if ndim != 1 {
            return Err(PyValueError::new_err(format!(
                "{what} must be one-dimensional, got an array with {ndim} dimensions"
            )));
        }
        return object.call_method0("tolist")?.extract().map_err(|_| {
            pyo3::exceptions::PyTypeError::new_err(format!("{what} must hold numbers"))
        });
    }
    object.extract::<Vec<f64>>().map_err(|_| {
        pyo3::exceptions::PyTypeError::new_err(format!(
            "{what} must be a sequence of numbers (a list, a tuple or a 1-d numpy array)"
        ))
    })
}

/// A number (a float, an int, a numpy scalar or 0-d array); anything else raises `TypeError`
/// that names it and says what to pass (a one-element array is the common slip).
pub fn number(object: &Bound<'_, PyAny>, what: &str) -> PyResult<f64> {
    let numpy = object.py().import("numpy")?;
    // Older numpy converts a one-element array to a float with only a DeprecationWarning.
    let array = object.is_instance(&numpy.getattr("ndarray")?)?
        && object.getattr("ndim")?.extract::<usize>()? > 0;
    // True is an int to Python, and a slip for a value (a success flag passed as the return).
    let flag = object.is_instance_of::<pyo3::types::PyBool>()
        || object.is_instance(&numpy.getattr("bool_")?)?;
    let value = if array || flag { None } else { object.extract::<f64>().ok() };
    value.ok_or_else(|| {
        pyo3::exceptions::PyTypeError::new_err(format!(
            "{what} must be a number, got {} of type {}; pass a float (for a one-element array \
             a, float(a[0]))",
            object.repr().map(|r| r.to_string()).unwrap_or_default(),
            object.get_type().name().map(|n| n.to_string()).unwrap_or_default()
        ))
    })
}

/// A search space from `bounds`, a sequence of `(lower, upper)` pairs, and optional names
/// (default `x0, x1, ...`).
pub fn space(bounds: &Bound<'_, PyAny>, names: Option<Vec<String>>) -> PyResult<Space> {
    let numpy = bounds.py().import("numpy")?;
    let bounds = if bounds.is_instance(&numpy.getattr("ndarray")?)? {
        bounds.call_method0("tolist")?
    } else {
        bounds.clone()
    };
    let wrong = || {
        pyo3::exceptions::PyTypeError::new_err(
            "bounds must be a sequence of (lower, upper) pairs of numbers, e.g. [(0, 1), (-5, 5)]",
        )
    };
    if bounds.is_instance_of::<pyo3::types::PyString>() {
        return Err(wrong());
    }
    // Pairs as tuples, lists or rows of an array.
    let rows: Vec<Vec<f64>> = bounds.extract().map_err(|_| wrong())?;
    let pairs: Vec<(f64, f64)> = rows
        .into_iter()
        .map(|row| match row[..] {
            [lower, upper] => Ok((lower, upper)),
            _ => Err(wrong()),
        })
        .collect::<PyResult<_>>()?;
    let names = match names {
        Some(names) if names.len() != pairs.len() => {
            return Err(PyValueError::new_err(format!(
                "names has {} entries but bounds has {}; give one name per parameter",
                names.len(),
                pairs.len()
            )))
        }
        Some(names) => names,
        None => (0..pairs.len()).map(|i| format!("x{i}")).collect(),
    };
    let parameters = pairs
        .iter()
        .zip(names)
        .map(|(&(lower, upper), name)| Parameter::new(name, lower, upper))
        .collect();
    Space::new(parameters).map_err(crate::errors::core)
}

/// A space from `bounds` as `space` reads it, or from an object with `.bounds` and `.names`
/// (an `ibo.Task`), whose names are used unless `names` is given.
pub fn space_of(bounds: &Bound<'_, PyAny>, names: Option<Vec<String>>) -> PyResult<Space> {
    if bounds.hasattr("bounds")? && !bounds.is_instance_of::<PyList>() {
        let names = match names {
            Some(names) => Some(names),
            None if bounds.hasattr("names")? => Some(bounds.getattr("names")?.extract()?),
            None => None,
        };
        return space(&bounds.getattr("bounds")?, names);
    }
    space(bounds, names)
}

/// Flags from a sequence of bools, or of 0/1 (`[1, 0, 1]` as people write masks).
pub fn flags(object: &Bound<'_, PyAny>, what: &str) -> PyResult<Vec<bool>> {
    let items: Vec<Bound<'_, PyAny>> = object.extract().map_err(|_| {
        pyo3::exceptions::PyTypeError::new_err(format!("{what} must be a sequence of True/False"))
    })?;
    items
        .iter()
        .map(|item| {
            if let Ok(flag) = item.extract::<bool>() {
                return Ok(flag);
            }
            match item.extract::<i64>() {
                Ok(0) => Ok(false),
                Ok(1) => Ok(true),
                _ => Err(pyo3::exceptions::PyTypeError::new_err(format!(
                    "{what} must hold True/False (or 1/0), not {}",
                    item.repr().map(|r| r.to_string()).unwrap_or_default()
                ))),
            }
        })
        .collect()
}

/// `[(lower, upper), ...]` of a space.
pub fn bounds(space: &Space) -> Vec<(f64, f64)> {
    space.parameters().iter().map(|p| (p.lower, p.upper)).collect()
}

/// The parameters' names.
pub fn names(space: &Space) -> Vec<String> {
    space.parameters().iter().map(|p| p.name.clone()).collect()
}
