//! # ibo-core: the Bayesian-optimization core of `ibo`
//!
//! A Gaussian-process surrogate (zero mean on standardized outputs, optionally warped by a
//! fitted Yeo-Johnson transform ([`warp`]), Matern 1/2, 3/2, 5/2 or
//! squared-exponential kernel with one lengthscale per dimension (ARD, partially pooled), one
//! shared, or either chosen by BIC; hyperparameters by maximum marginal likelihood), the acquisition functions EI, log-EI, PI and UCB of Feith and Rueckert's eqs. 5-7,
//! and an ask/tell [`Optimizer`] that never owns the loop.
//!
//! Data flow: [`Space`] (user units) -> unit cube -> [`gp`] -> [`acquisition`] evaluated on
//! candidates from a [`sampler::CandidateSampler`] -> polished -> back to user units.

#![deny(missing_docs)]

pub mod acquisition;
pub mod error;
pub mod external;
pub mod fit;
pub mod functions;
pub mod gp;
pub mod kernel;
pub mod lbfgs;
pub mod linalg;
pub mod normal;
pub mod objective;
pub mod optimizer;
pub mod rng;
pub mod sampler;
pub mod space;
mod vector;
pub mod warp;
pub mod workers;

pub use acquisition::Acquisition;
pub use error::{Error, Result};
pub use fit::Lengthscales;
pub use gp::PriorMean;
pub use kernel::{Hyperparameters, Kernel};
pub use objective::{
    evaluation_seed, Completion, ConcurrentObjective, EvalContext, InOrder, Objective,
    ObjectiveError, Outcome, Threads,
};
pub use optimizer::{
    augmented_ei_factor, Direction, Observation, Optimizer, OptimizerConfig, PendingFantasy,
    Recommendation, DEFAULT_NOISY_ACQUISITION, DEFAULT_UCB_LAMBDA, NOISY_FIT_RATIO,
};
pub use rng::Rng;
pub use space::{Parameter, Space};
pub use warp::OutputWarping;
