//! # ibo-interactive: the human side of Interactive Bayesian Optimization
//!
//! The components of Feith and Rueckert's Algorithm 1 that involve the decision maker (DM):
//!
//! * [`InteractionMetric`] ([`metric`]): at the start of each episode, ask the DM or not
//!   (random, regular, improvement).
//! * [`Query`] and [`DecisionMaker`] ([`decision_maker`]): what the DM is shown and who
//!   answers; [`SimulatedDecisionMaker`] answers reproducibly from a known reference point.
//! * [`Feedback`] ([`feedback`]): the DM's answer in user units, validated into an
//!   [`Interaction`] (the point `x_user` to evaluate and the preference mask `u_p`).
//! * [`Proposal`] ([`proposal`]): the PEI proposal distribution in the unit cube, updated from
//!   an interaction by eqs. 8-13 and sampled exactly inside the bounds ([`truncated`]); it is a
//!   [`ibo_core::sampler::CandidateSampler`], so the optimizer draws its acquisition candidates
//!   from it.
//! * [`Mode`]: which kinds of feedback an experiment uses.
//! * [`InteractiveOptimizer`] ([`session`]): Algorithm 1 itself, an ask/tell state machine
//!   (`next_step` -> [`Step`], `answer`, `tell`).
//! * [`run()`] ([`run`](mod@run)): the one loop that drives it with an objective, a decision
//!   maker and observers; every front end calls it.
//!
//! One interactive episode, as the loop runs it:
//!
//! ```
//! use ibo_core::{Rng, Space};
//! use ibo_interactive::*;
//! # fn main() -> Result<()> {
//! let space = Space::from_bounds(&[(-5.0, 5.0), (0.0, 1.0)])?;
//! let mut proposal = Proposal::new(space.dim(), ProposalConfig::default())?;
//! let mut metric = MetricConfig::Regular { every: 5 }.build()?;
//! let mut dm = SimulatedDecisionMaker::builder(vec![1.0, 0.2]).seed(3).build(&space)?;
//! let mut rng = Rng::seed_from_u64(0);
//! let (episode, best_history) = (5, vec![0.1, 0.4, 0.4, 0.7, 0.7]);
//! if metric.should_ask(episode, &best_history, &mut rng) {
//!     let query = Query::new(episode, vec![-2.0, 0.9], 0.7, space.clone(), Mode::Mixture)?;
//!     if let Some(interaction) = query.validate(&dm.query(&query))? {
//!         // evaluate interaction.x_user(), tell the optimizer, then:
//!         proposal.update(&space, &interaction)?;
//!     }
//! }
//! assert_eq!(proposal.interactions(), 1);
//! # Ok(())
//! # }
//! ```

#![deny(missing_docs)]

pub mod decision_maker;
pub mod error;
pub mod feedback;
pub mod metric;
pub mod mode;
pub mod proposal;
pub mod run;
pub mod session;
pub mod truncated;

pub use decision_maker::{DecisionMaker, Query, Reply, SimulatedDecisionMaker};
pub use error::{Error, Result};
pub use feedback::{Feedback, FeedbackKind, Interaction};
pub use metric::{InteractionMetric, Metric, MetricConfig, RateBase};
pub use mode::Mode;
pub use proposal::{Proposal, ProposalConfig};
pub use run::{run, Observer, RunError, RunSummary};
pub use session::{
    CandidateSource, Episode, InFlight, InteractiveOptimizer, SessionConfig, Source, Step,
};
