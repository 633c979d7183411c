//! The one error type of the core crate. Every message names the problem and what to do.

/// Errors of the Bayesian-optimization core. No operation that returns an error changes the
/// optimizer's recorded state.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Error {
    #[error("the search space needs at least one parameter")]
    EmptySpace,
    #[error(
        "parameter '{name}': bounds must be finite with lower < upper, got [{lower}, {upper}]; \
         give each parameter a finite range such as 0:1"
    )]
    InvalidBounds { name: String, lower: f64, upper: f64 },
    #[error("parameter name '{0}' appears twice; give every parameter its own name")]
    DuplicateName(String),
    #[error("the point has {got} coordinates but the search space has {expected} parameters")]
    DimensionMismatch { expected: usize, got: usize },
    #[error("coordinate {index} is {value}, which is not a finite number")]
    NonFinitePoint { index: usize, value: f64 },
    #[error(
        "coordinate {index} ('{name}') = {value} lies outside its bounds [{lower}, {upper}]; \
         clip it into the bounds or widen the bounds"
    )]
    OutOfBounds { index: usize, name: String, value: f64, lower: f64, upper: f64 },
    #[error(
        "the observed value {0} is not a finite number; report a finite value \
         (retry a failed evaluation rather than telling it)"
    )]
    NonFiniteValue(f64),
    #[error("invalid setting '{name}': {reason}")]
    InvalidConfig { name: &'static str, reason: String },
    #[error("numerical failure in {stage}: {detail}")]
    Numerical { stage: &'static str, detail: String },
    #[error("unknown {kind} '{name}'; choose one of: {allowed}")]
    Unknown { kind: &'static str, name: String, allowed: String },
}

/// Result alias of the core crate.
pub type Result<T> = std::result::Result<T, Error>;

/// Shorthand for an [`Error::InvalidConfig`].
pub(crate) fn invalid(name: &'static str, reason: impl Into<String>) -> Error {
    Error::InvalidConfig { name, reason: reason.into() }
}
