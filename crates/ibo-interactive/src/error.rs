//! The one error type of the interactive crate. Every message names the problem and what to do.
//!
//! No operation that returns an error changes the state of the object it was called on
//! (a rejected [`crate::Feedback`] leaves the proposal as it was).

use crate::feedback::FeedbackKind;

/// Errors of the interactive components.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Error {
    /// An error of the core crate (search space, points).
    #[error(transparent)]
    Core(#[from] ibo_core::Error),
    /// A configuration value is outside its valid range.
    #[error("invalid setting '{name}': {reason}")]
    InvalidConfig {
        /// The setting.
        name: &'static str,
        /// Why, and what to give instead.
        reason: String,
    },
    /// A vector (point, mask, mean) has the wrong number of entries.
    #[error(
        "{what} has {got} entries but the search space has {expected} parameters; \
         send exactly one entry per parameter, in the order of the search space"
    )]
    LengthMismatch {
        /// Which vector.
        what: &'static str,
        /// Parameters of the space.
        expected: usize,
        /// Entries given.
        got: usize,
    },
    /// A coordinate is NaN or infinite.
    #[error(
        "{what}: coordinate {index} ('{name}') is {value}, which is not a finite number; \
         send a finite value for every parameter"
    )]
    NonFinite {
        /// Which vector.
        what: &'static str,
        /// The coordinate.
        index: usize,
        /// The parameter's name.
        name: String,
        /// Its value.
        value: f64,
    },
    /// A coordinate lies outside the search-space bounds. Feedback is rejected, not clipped.
    #[error(
        "{what}: coordinate {index} ('{name}') = {value} lies outside its bounds \
         [{lower}, {upper}]; move it inside the bounds (feedback is never clipped silently)"
    )]
    OutOfBounds {
        /// Which vector.
        what: &'static str,
        /// The coordinate.
        index: usize,
        /// The parameter's name.
        name: String,
        /// Its value.
        value: f64,
        /// The lower bound.
        lower: f64,
        /// The upper bound.
        upper: f64,
    },
    /// The decision maker sent a kind of feedback the current mode does not use.
    #[error("{kind} feedback is not accepted in this mode; send one of: {allowed}, or skip")]
    FeedbackNotAllowed {
        /// The kind sent.
        kind: FeedbackKind,
        /// The kinds the mode accepts.
        allowed: String,
    },
    /// Plain rejection sampling gave up.
    #[error(
        "rejection sampling drew {attempts} points without one inside the bounds (the \
         proposal puts probability {acceptance:e} inside them); use the exact truncated-normal \
         sampler (`Proposal::sample_unit` or the `CandidateSampler` impl) or raise the cap"
    )]
    RejectionLimit {
        /// Points drawn.
        attempts: usize,
        /// The probability the proposal puts inside the bounds.
        acceptance: f64,
    },
    /// A call of the session's ask/answer/tell protocol came out of order (telling twice,
    /// answering when no query is open). Nothing changed.
    #[error("{call}() out of order: {reason}")]
    OutOfOrder {
        /// The call that came out of order (`tell`, `answer`).
        call: &'static str,
        /// What is open instead and what to call.
        reason: String,
    },
    /// A name (mode, metric) that is not known.
    #[error("unknown {kind} '{name}'; choose one of: {allowed}")]
    Unknown {
        /// What was named.
        kind: &'static str,
        /// The name given.
        name: String,
        /// The names that exist.
        allowed: String,
    },
}

/// Result alias of the interactive crate.
pub type Result<T> = std::result::Result<T, Error>;

/// Shorthand for an [`Error::InvalidConfig`].
pub(crate) fn invalid(name: &'static str, reason: impl Into<String>) -> Error {
    Error::InvalidConfig { name, reason: reason.into() }
}
