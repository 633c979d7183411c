//! The one error type of the core crate. Every message names the problem and what to do.

/// Errors of the Bayesian-optimization core. No operation that returns an error changes the
/// optimizer's recorded state.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Error {
    /// A search space without parameters.
    #[error("the search space needs at least one parameter")]
    EmptySpace,
    #[error(
        "parameter '{name}': bounds must be finite with lower < upper and a finite width, got \
         [{lower}, {upper}]; \
         give each parameter a finite range such as 0:1"
    )]
    /// A parameter's bounds are not finite with lower < upper.
    InvalidBounds {
        /// The parameter.
        name: String,
        /// Its lower bound.
        lower: f64,
        /// Its upper bound.
        upper: f64,
    },
    #[error("parameter name '{0}' appears twice; give every parameter its own name")]
    /// Two parameters share a name.
    DuplicateName(String),
    #[error("the point has {got} coordinates but the search space has {expected} parameters")]
    /// A point of the wrong length.
    DimensionMismatch {
        /// Parameters of the space.
        expected: usize,
        /// Coordinates given.
        got: usize,
    },
    #[error("coordinate {index} is {value}, which is not a finite number")]
    /// A coordinate is NaN or infinite.
    NonFinitePoint {
        /// The coordinate.
        index: usize,
        /// Its value.
        value: f64,
    },
    #[error(
        "coordinate {index} ('{name}') = {value} lies outside its bounds [{lower}, {upper}]; \
         clip it into the bounds or widen the bounds"
    )]
    /// A coordinate lies outside its bounds.
    OutOfBounds {
        /// The coordinate.
        index: usize,
        /// The parameter's name.
        name: String,
        /// The value.
        value: f64,
        /// The lower bound.
        lower: f64,
        /// The upper bound.
        upper: f64,
    },
    #[error(
        "the observed value {0} is not a finite number; report a finite value \
         (retry a failed evaluation rather than telling it)"
    )]
    /// An observed value is NaN or infinite.
    NonFiniteValue(f64),
    #[error("invalid setting '{name}': {reason}")]
    /// A setting is outside its valid range.
    InvalidConfig {
        /// The setting.
        name: &'static str,
        /// Why, and what to give instead.
        reason: String,
    },
    #[error("numerical failure in {stage}: {detail}")]
    /// A numerical step failed (e.g. a Cholesky factorization).
    Numerical {
        /// Where it failed.
        stage: &'static str,
        /// What happened.
        detail: String,
    },
    #[error("unknown {kind} '{name}'; choose one of: {allowed}")]
    /// A name (kernel, acquisition, function) that is not known.
    Unknown {
        /// What was named.
        kind: &'static str,
        /// The name given.
        name: String,
        /// The names that exist.
        allowed: String,
    },
}

/// Result alias of the core crate.
pub type Result<T> = std::result::Result<T, Error>;

/// Shorthand for an [`Error::InvalidConfig`].
pub(crate) fn invalid(name: &'static str, reason: impl Into<String>) -> Error {
    Error::InvalidConfig { name, reason: reason.into() }
}
