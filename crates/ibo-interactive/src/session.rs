//! The interactive loop of Algorithm 1 as an ask/tell state machine that never owns the loop.
//!
//! An [`InteractiveOptimizer`] owns the BO [`Optimizer`], the PEI [`Proposal`], the interaction
//! [`Metric`] with its random stream, the [`Mode`] and the log of episode [`Source`]s. The run
//! loop ([`crate::run`], which every front end calls) drives one episode with three calls:
//!
//! 1. [`InteractiveOptimizer::next_step`] starts the episode. During the optimizer's initial
//!    design it returns the next design point ([`Source::Init`]; the metric is not consulted).
//!    After it, in an interactive mode, the metric decides: if it fires, the step is a
//!    [`Step::Query`] showing `x_best = argmax_y D` ([`Optimizer::best`], so in the
//!    optimizer's [`ibo_core::Direction`]); otherwise the step is
//!    [`Step::Evaluate`] with a BO point ([`Source::Bo`]) maximizing the acquisition over
//!    candidates drawn from the proposal (PEI, `optimizer.ask_with(&proposal)`). The baseline
//!    mode never consults the metric.
//! 2. After a query, [`InteractiveOptimizer::answer`] takes the DM's [`Feedback`], validates it
//!    against the query and returns `x_user` to evaluate ([`Source::Dm`]). An invalid answer is
//!    an error and changes nothing: the query stays open and can be answered again.
//!    [`Feedback::Skip`] returns `Ok(None)`: the episode falls back to a BO step, which the
//!    following `next_step()` returns (without consulting the metric again); the episode is
//!    logged as [`Source::Bo`] and listed in [`InteractiveOptimizer::skipped`].
//! 3. [`InteractiveOptimizer::tell`] records the value of the point handed out (update_GP) and,
//!    after a DM episode, updates the proposal with eqs. 12-13 (update_proposal), in the order
//!    of Algorithm 1.
//!
//! Calls out of order (telling twice, answering when no query is open, telling another point
//! than the one handed out) are errors that change nothing. `next_step()` while a step is open
//! returns that same step again, so a front end that lost a reply can simply ask again.
//!
//! Several evaluations at once (several robots, workers of a command):
//! [`InteractiveOptimizer::next_concurrent_step`] sets an open evaluation *in flight*
//! ([`InteractiveOptimizer::in_flight`]) and starts the next step, whose ask counts every point
//! in flight as pending ([`Optimizer::pending`]). `tell` takes the values of the open point and
//! of the points in flight in any order; [`InteractiveOptimizer::abandon`] gives up one that
//! will never report. Episodes are numbered by *ticket*, in the order they are started
//! ([`InteractiveOptimizer::ticket`]): the metric is consulted and the evaluation seed drawn
//! per ticket, so a sequential run (where ticket = episode) is unchanged. A DM's answer whose
//! point goes in flight updates the proposal at once, so every later ask uses it. Only one
//! query is open at a time.
//!
//! The whole state serializes (serde); a loop restored from JSON continues with the identical
//! next step, also with a query or an evaluation open.
//!
//! ```
//! use ibo_core::{Direction, OptimizerConfig, Space};
//! use ibo_interactive::*;
//! # fn main() -> std::result::Result<(), Box<dyn std::error::Error>> {
//! let space = Space::from_bounds(&[(-5.0, 5.0), (-5.0, 5.0)])?;
//! let mut optimizer = OptimizerConfig::new(space.clone());
//! optimizer.direction = Direction::Minimize;
//! optimizer.initial_points = 4;
//! optimizer.candidates = 64;
//! let config = SessionConfig::new(optimizer, Mode::Mixture, MetricConfig::Regular { every: 5 });
//! let mut session = InteractiveOptimizer::new(config)?;
//! let mut dm = SimulatedDecisionMaker::builder(vec![1.0, 1.0]).build(&space)?;
//! let sphere = |x: &[f64]| (x[0] - 1.0).powi(2) + (x[1] - 1.0).powi(2);
//! for _ in 0..6 {
//!     session.run_episode(sphere, &mut dm)?;
//! }
//! assert_eq!(session.sources()[5], Source::Dm); // episode 5 asked the DM
//! assert_eq!(session.proposal().interactions(), 1);
//! # Ok(())
//! # }
//! ```

use crate::decision_maker::{DecisionMaker, Query};
use crate::error::{invalid, Error, Result};
use crate::feedback::Feedback;
use crate::metric::{InteractionMetric, Metric, MetricConfig};
use crate::mode::Mode;
use crate::proposal::{Proposal, ProposalConfig};
use crate::run::RunError;
use ibo_core::{Objective, Optimizer, OptimizerConfig, Rng};
use serde::{Deserialize, Serialize};
use std::fmt;

/// Stream index of the metric's random numbers, mixed with the optimizer's seed
/// ([`Rng::stream`]), so that the metric never shares draws with the optimizer.
pub const METRIC_STREAM: u64 = 0x4d45_5452_4943; // "METRIC"

/// A told point may differ from the handed-out one by this fraction of each parameter's range:
/// the optimizer's [`ibo_core::optimizer::PENDING_TOLERANCE`] (JSON round trips are exact; it
/// absorbs a front end's unit conversions, float32 casts and roundings to 6 decimals). The
/// handed-out point is recorded.
pub const POINT_TOLERANCE: f64 = ibo_core::optimizer::PENDING_TOLERANCE;

/// Where an episode's point came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Source {
    /// The optimizer's quasi-random initial design.
    Init,
    /// A BO step: the acquisition maximized over candidates from the proposal.
    Bo,
    /// The decision maker's `x_user` (eq. 8).
    Dm,
}

impl Source {
    /// Lower-case name, as serialized: `init`, `bo`, `dm`.
    pub fn name(self) -> &'static str {
        match self {
            Self::Init => "init",
            Self::Bo => "bo",
            Self::Dm => "dm",
        }
    }
}

impl std::str::FromStr for Source {
    type Err = Error;
    fn from_str(name: &str) -> Result<Self> {
        [Self::Init, Self::Bo, Self::Dm].into_iter().find(|s| s.name() == name).ok_or_else(|| {
            Error::Unknown { kind: "source", name: name.into(), allowed: "init, bo, dm".into() }
        })
    }
}

impl fmt::Display for Source {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// What the front end must do next.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Step {
    /// Evaluate `x` (length `d`, user units) and [`InteractiveOptimizer::tell`] its value.
    Evaluate {
        /// The point.
        x: Vec<f64>,
        /// Where it came from.
        source: Source,
    },
    /// Show the query to the decision maker and [`InteractiveOptimizer::answer`] with the
    /// feedback.
    Query(Query),
}

/// One completed episode, as the run loop reports it ([`crate::run`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(from = "EpisodeState")]
pub struct Episode {
    /// 0-based episode index: its place among the told episodes.
    pub episode: usize,
    /// Its ticket ([`InteractiveOptimizer::ticket`]): its place in the order episodes were
    /// started. Equal to `episode` in a sequential run (and read as `episode` from episodes
    /// stored before tickets existed).
    pub ticket: usize,
    /// The evaluated point (length `d`, user units).
    pub x: Vec<f64>,
    /// Its value, in the objective's sign.
    pub y: f64,
    /// The best value so far, this episode included, in the optimizer's direction.
    pub best_y: f64,
    /// Where the point came from.
    pub source: Source,
    /// The DM's answer, if the DM was asked in this episode (including a skip).
    pub feedback: Option<Feedback>,
    /// The evaluation seed the objective was given ([`ibo_core::evaluation_seed`]).
    pub seed: u64,
    /// Seconds from the start of the episode until the evaluation began (the ask, and the
    /// DM's answer if asked).
    pub ask_seconds: f64,
    /// Seconds the objective took.
    pub evaluation_seconds: f64,
}

/// Serialized form of [`Episode`] as read: `ticket` may be missing.
#[derive(Deserialize)]
struct EpisodeState {
    episode: usize,
    #[serde(default)]
    ticket: Option<usize>,
    x: Vec<f64>,
    y: f64,
    best_y: f64,
    source: Source,
    feedback: Option<Feedback>,
    seed: u64,
    ask_seconds: f64,
    evaluation_seconds: f64,
}

impl From<EpisodeState> for Episode {
    fn from(s: EpisodeState) -> Self {
        Self {
            episode: s.episode,
            ticket: s.ticket.unwrap_or(s.episode),
            x: s.x,
            y: s.y,
            best_y: s.best_y,
            source: s.source,
            feedback: s.feedback,
            seed: s.seed,
            ask_seconds: s.ask_seconds,
            evaluation_seconds: s.evaluation_seconds,
        }
    }
}

/// Where the acquisition's candidates come from after the initial design.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CandidateSource {
    /// The PEI proposal distribution ([`Optimizer::ask_with`] the proposal): the paper's
    /// scheme, and the only source the interactive modes accept.
    #[default]
    Proposal,
    /// The optimizer's own default candidates ([`Optimizer::ask`]: quasi-random points plus
    /// local candidates, as configured). Only in [`Mode::Baseline`]: the library's default
    /// optimizer run through the same loop.
    Optimizer,
}

impl CandidateSource {
    fn is_proposal(&self) -> bool {
        *self == Self::Proposal
    }
}

/// Everything that configures an [`InteractiveOptimizer`]; [`InteractiveOptimizer::new`]
/// validates it (optimizer settings, metric settings, dimensions).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SessionConfig {
    /// The BO optimizer's settings.
    pub optimizer: OptimizerConfig,
    /// Which kinds of feedback the DM gives (the baseline never asks).
    pub mode: Mode,
    /// Unused (never consulted) in [`Mode::Baseline`], but still validated.
    pub metric: MetricConfig,
    /// The PEI proposal's prior and `sigma_pref` (validated when built).
    pub proposal: ProposalConfig,
    /// Where BO candidates come from (default: the proposal). Omitted from the serialized form
    /// when it is the default, so that session files written before it existed read the same.
    #[serde(default, skip_serializing_if = "CandidateSource::is_proposal")]
    pub candidates: CandidateSource,
}

impl SessionConfig {
    /// `optimizer`, `mode` and `metric` with the default proposal ([`ProposalConfig::default`])
    /// and candidates from it. In an interactive mode the optimizer's `noisy_acquisition` is
    /// cleared: PEI stays EI (or the acquisition configured) at every ask.
    pub fn new(mut optimizer: OptimizerConfig, mode: Mode, metric: MetricConfig) -> Self {
        if mode.is_interactive() {
            // PEI is EI over the proposal's candidates (eq. 13), whatever the noise.
            optimizer.noisy_acquisition = None;
        }
        Self {
            optimizer,
            mode,
            metric,
            proposal: ProposalConfig::default(),
            candidates: CandidateSource::Proposal,
        }
    }

    /// The library's default optimizer as a session: [`Mode::Baseline`] with the optimizer's
    /// own candidates ([`CandidateSource::Optimizer`]); the metric is never consulted.
    pub fn library_default(optimizer: OptimizerConfig) -> Self {
        Self {
            candidates: CandidateSource::Optimizer,
            ..Self::new(optimizer, Mode::Baseline, MetricConfig::regular())
        }
    }
}

/// An evaluation set in flight by [`InteractiveOptimizer::next_concurrent_step`]: handed out,
/// not yet told or abandoned.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct InFlight {
    /// The episode's ticket: its number in the order episodes were started.
    pub ticket: usize,
    /// The point (length `d`, user units).
    pub x: Vec<f64>,
    /// Where it came from.
    pub source: Source,
}

/// The DM's validated answer, kept until the point it produced is told.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct Answer {
    query: Query,
    feedback: Feedback,
}

/// The open step of the current episode.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "state", rename_all = "snake_case")]
enum Pending {
    /// No step open: `next_step()` starts a new episode.
    Idle,
    /// Waiting for the DM's answer.
    Query { query: Query },
    /// The DM skipped: `next_step()` gives this episode's BO point.
    Skipped,
    /// Waiting for the value of `x`.
    Evaluate { x: Vec<f64>, source: Source, answer: Option<Answer> },
}

/// The interactive Bayesian optimizer of Algorithm 1 (see the [module docs](self)).
/// Serializable; deserialization checks that the parts fit together.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(try_from = "SessionState", into = "SessionState")]
pub struct InteractiveOptimizer {
    config: SessionConfig,
    optimizer: Optimizer,
    proposal: Proposal,
    metric: Metric,
    metric_rng: Rng,
    sources: Vec<Source>,
    skipped: Vec<usize>,
    pending: Pending,
    in_flight: Vec<InFlight>,
    abandoned: usize,
}

fn is_zero(n: &usize) -> bool {
    *n == 0
}

/// Serialized form of [`InteractiveOptimizer`]. The fields of concurrent runs are omitted when
/// empty, so that a sequential session writes what it wrote before they existed.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct SessionState {
    config: SessionConfig,
    optimizer: Optimizer,
    proposal: Proposal,
    metric: Metric,
    metric_rng: Rng,
    sources: Vec<Source>,
    skipped: Vec<usize>,
    pending: Pending,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    in_flight: Vec<InFlight>,
    #[serde(default, skip_serializing_if = "is_zero")]
    abandoned: usize,
}

impl From<InteractiveOptimizer> for SessionState {
    fn from(s: InteractiveOptimizer) -> Self {
        Self {
            config: s.config,
            optimizer: s.optimizer,
            proposal: s.proposal,
            metric: s.metric,
            metric_rng: s.metric_rng,
            sources: s.sources,
            skipped: s.skipped,
            pending: s.pending,
            in_flight: s.in_flight,
            abandoned: s.abandoned,
        }
    }
}

impl TryFrom<SessionState> for InteractiveOptimizer {
    type Error = Error;
    fn try_from(s: SessionState) -> Result<Self> {
        let space = s.optimizer.space();
        if s.proposal.dim() != space.dim() {
            return Err(Error::LengthMismatch {
                what: "the stored proposal",
                expected: space.dim(),
                got: s.proposal.dim(),
            });
        }
        if s.sources.len() != s.optimizer.observations().len() {
            return Err(invalid(
                "sources",
                format!(
                    "the stored log has {} episodes but the optimizer {} observations; the \
                     saved session is corrupt, restore an intact copy",
                    s.sources.len(),
                    s.optimizer.observations().len()
                ),
            ));
        }
        if let Pending::Evaluate { x, .. } = &s.pending {
            space.check(x)?;
        }
        let issued = s.sources.len() + s.in_flight.len() + s.abandoned;
        for (i, flight) in s.in_flight.iter().enumerate() {
            space.check(&flight.x)?;
            let repeated = s.in_flight[..i].iter().any(|f| f.ticket == flight.ticket);
            if flight.ticket >= issued || repeated {
                return Err(invalid(
                    "in_flight",
                    format!(
                        "ticket {} is repeated or was never issued ({issued} episodes were \
                         started); the saved session is corrupt, restore an intact copy",
                        flight.ticket
                    ),
                ));
            }
        }
        // (An open point is not checked: sessions saved before the optimizer kept pending
        // points have none; `dispatch` counts it when it goes in flight.)
        for x in s.in_flight.iter().map(|f| &f.x) {
            if !s.optimizer.is_pending(x) {
                return Err(invalid(
                    "in_flight",
                    "a point in flight is not pending in the optimizer; the saved session is \
                     corrupt, restore an intact copy",
                ));
            }
        }
        Ok(Self {
            config: s.config,
            optimizer: s.optimizer,
            proposal: s.proposal,
            metric: s.metric,
            metric_rng: s.metric_rng,
            sources: s.sources,
            skipped: s.skipped,
            pending: s.pending,
            in_flight: s.in_flight,
            abandoned: s.abandoned,
        })
    }
}

/// Whether `a` is `b` within [`POINT_TOLERANCE`] of each parameter's range (or a float32
/// cast's rounding, [`ibo_core::Parameter::margin`]).
fn close_to(space: &ibo_core::Space, a: &[f64], b: &[f64]) -> bool {
    a.len() == b.len()
        && a.iter()
            .zip(b)
            .zip(space.parameters())
            .all(|((a, b), p)| p.same(*a, *b, POINT_TOLERANCE))
}

/// An out-of-order call: names what was called and what to call instead.
fn out_of_order(call: &'static str, reason: impl Into<String>) -> Error {
    Error::OutOfOrder { call, reason: reason.into() }
}

impl InteractiveOptimizer {
    /// A fresh loop: a new optimizer, the prior proposal, the built metric and its stream
    /// `Rng::stream(seed, METRIC_STREAM)`. Errors on any invalid setting.
    pub fn new(config: SessionConfig) -> Result<Self> {
        if config.mode.is_interactive() && config.candidates != CandidateSource::Proposal {
            return Err(invalid(
                "candidates",
                format!(
                    "the {} mode draws its candidates from the PEI proposal; the optimizer's own \
                     candidates are for the baseline mode only",
                    config.mode
                ),
            ));
        }
        if config.mode.is_interactive() && config.optimizer.noisy_acquisition.is_some() {
            return Err(invalid(
                "noisy_acquisition",
                format!(
                    "the {} mode asks by the optimizer's acquisition at every ask (PEI); the \
                     noisy-fit acquisition is for the baseline mode only (SessionConfig::new \
                     clears it)",
                    config.mode
                ),
            ));
        }
        let metric = config.metric.build()?;
        let optimizer = Optimizer::new(config.optimizer.clone())?;
        let proposal = Proposal::new(optimizer.space().dim(), config.proposal.clone())?;
        let metric_rng = Rng::stream(config.optimizer.seed, METRIC_STREAM);
        Ok(Self {
            config,
            optimizer,
            proposal,
            metric,
            metric_rng,
            sources: Vec::new(),
            skipped: Vec::new(),
            pending: Pending::Idle,
            in_flight: Vec::new(),
            abandoned: 0,
        })
    }

    /// The configuration it was built with.
    pub fn config(&self) -> &SessionConfig {
        &self.config
    }

    /// The IBO mode.
    pub fn mode(&self) -> Mode {
        self.config.mode
    }

    /// The BO optimizer (observations, best point, predictions).
    pub fn optimizer(&self) -> &Optimizer {
        &self.optimizer
    }

    /// The current PEI proposal distribution.
    pub fn proposal(&self) -> &Proposal {
        &self.proposal
    }

    /// The interaction metric with its state.
    pub fn metric(&self) -> &Metric {
        &self.metric
    }

    /// 0-based index of the current (or next) episode = number of completed episodes.
    pub fn episode(&self) -> usize {
        self.sources.len()
    }

    /// Where each completed episode's point came from, one entry per observation.
    pub fn sources(&self) -> &[Source] {
        &self.sources
    }

    /// Episodes (tickets) in which the DM was asked and skipped (they ran a BO step).
    pub fn skipped(&self) -> &[usize] {
        &self.skipped
    }

    /// The ticket of the open step, or of the next one to start: episodes are numbered in the
    /// order they are started, told, in flight and abandoned ones together. In a sequential
    /// run it equals [`episode`](Self::episode).
    pub fn ticket(&self) -> usize {
        self.sources.len() + self.in_flight.len() + self.abandoned
    }

    /// Evaluations in flight ([`next_concurrent_step`](Self::next_concurrent_step)), oldest
    /// first; the open step is not among them.
    pub fn in_flight(&self) -> &[InFlight] {
        &self.in_flight
    }

    /// Episodes started and abandoned ([`abandon`](Self::abandon)).
    pub fn abandoned(&self) -> usize {
        self.abandoned
    }

    /// The open step, if any (what `next_step()` would return again).
    pub fn open_step(&self) -> Option<Step> {
        match &self.pending {
            Pending::Idle | Pending::Skipped => None,
            Pending::Query { query } => Some(Step::Query(query.clone())),
            Pending::Evaluate { x, source, .. } => {
                Some(Step::Evaluate { x: x.clone(), source: *source })
            }
        }
    }

    /// Best-so-far value after each completed episode, oriented so that larger is better
    /// (`direction.sign() * best_y`), as the metrics expect.
    fn best_history(&self) -> Vec<f64> {
        let sign = self.optimizer.config().direction.sign();
        let values = self.optimizer.observations().iter().map(|o| sign * o.y);
        ibo_core::objective::best_so_far(values, 1.0)
    }

    /// Starts the episode (or returns the open step again). See the [module docs](self).
    /// On error nothing changes.
    pub fn next_step(&mut self) -> Result<Step> {
        match &self.pending {
            Pending::Query { query } => return Ok(Step::Query(query.clone())),
            Pending::Evaluate { x, source, .. } => {
                return Ok(Step::Evaluate { x: x.clone(), source: *source })
            }
            Pending::Skipped => return self.bo_step(),
            Pending::Idle => {}
        }
        if self.optimizer.in_initial_design() {
            let x = self.optimizer.ask_with(&self.proposal)?;
            self.pending = Pending::Evaluate { x: x.clone(), source: Source::Init, answer: None };
            return Ok(Step::Evaluate { x, source: Source::Init });
        }
        if !self.config.mode.is_interactive() {
            return self.bo_step();
        }
        // Consult the metric on copies, committed only once the step is built.
        let mut metric = self.metric.clone();
        let mut rng = self.metric_rng.clone();
        let episode = self.ticket();
        if metric.should_ask(episode, &self.best_history(), &mut rng) {
            let best = self.optimizer.best().expect("the initial design is complete");
            let query = Query::new(
                episode,
                best.x.clone(),
                best.y,
                self.optimizer.space().clone(),
                self.config.mode,
            )?;
            self.metric = metric;
            self.metric_rng = rng;
            self.pending = Pending::Query { query: query.clone() };
            return Ok(Step::Query(query));
        }
        let step = self.bo_step()?;
        self.metric = metric;
        self.metric_rng = rng;
        Ok(step)
    }

    /// [`next_step`](Self::next_step) for several evaluations at once: an open evaluation is
    /// first set in flight (its value is still told with `tell`, and later asks count it as
    /// pending; a DM's point updates the proposal now), then the next step starts. An open
    /// query is returned again, as by `next_step`. On error the open evaluation may have been
    /// set in flight; nothing else changes.
    pub fn next_concurrent_step(&mut self) -> Result<Step> {
        self.dispatch()?;
        self.next_step()
    }

    /// Sets an open evaluation in flight (does nothing otherwise). On error nothing changes.
    fn dispatch(&mut self) -> Result<()> {
        let Pending::Evaluate { x, source, answer } = &self.pending else {
            return Ok(());
        };
        let mut proposal = None;
        if let Some(answer) = answer {
            let interaction =
                answer.query.validate(&answer.feedback)?.expect("skips are never stored");
            let mut updated = self.proposal.clone();
            updated.update(self.optimizer.space(), &interaction)?;
            proposal = Some(updated);
        }
        let flight = InFlight { ticket: self.ticket(), x: x.clone(), source: *source };
        if !self.optimizer.is_pending(&flight.x) {
            // An open point saved before the optimizer kept pending points.
            self.optimizer.add_pending(&flight.x)?;
        }
        if let Some(proposal) = proposal {
            self.proposal = proposal; // update_proposal (eqs. 12-13) for every later ask
        }
        self.in_flight.push(flight);
        self.pending = Pending::Idle;
        Ok(())
    }

    /// Index of the evaluation in flight at `x` (within [`POINT_TOLERANCE`] of each range).
    fn in_flight_index(&self, x: &[f64]) -> Option<usize> {
        let space = self.optimizer.space();
        self.in_flight.iter().position(|flight| close_to(space, x, &flight.x))
    }

    /// The ticket of the evaluation at `x` (within [`POINT_TOLERANCE`] of each range): the
    /// open point first, then the oldest in flight.
    fn ticket_of(&self, x: &[f64]) -> Option<usize> {
        let front = matches!(&self.pending,
            Pending::Evaluate { x: open, .. } if close_to(self.optimizer.space(), x, open));
        if front {
            return Some(self.ticket());
        }
        self.in_flight_index(x).map(|index| self.in_flight[index].ticket)
    }

    /// Gives up the evaluation of `x` (user units: the open point or one in flight) that will
    /// never report, e.g. because its worker died: [`abandon_ticket`](Self::abandon_ticket)
    /// of its ticket (the open point's if `x` is both).
    pub fn abandon(&mut self, x: &[f64]) -> Result<()> {
        let dim = self.optimizer.space().dim();
        if x.len() != dim {
            return Err(Error::LengthMismatch {
                what: "the abandoned x",
                expected: dim,
                got: x.len(),
            });
        }
        match self.ticket_of(x) {
            Some(ticket) => self.abandon_ticket(ticket),
            None => Err(out_of_order(
                "abandon",
                "the point is neither the open evaluation nor in flight (it was told or \
                 abandoned already, or never handed out)",
            )),
        }
    }

    /// Gives up the evaluation with `ticket` (the open one or one in flight): it adds no
    /// observation, later asks no longer count it, and its ticket is not reused. A DM answer
    /// that produced it has updated the proposal (a DM interaction is kept once given).
    /// Errors if no such evaluation is open or in flight; nothing changes then.
    pub fn abandon_ticket(&mut self, ticket: usize) -> Result<()> {
        let open = matches!(self.pending, Pending::Evaluate { .. }) && ticket == self.ticket();
        if !open && !self.in_flight.iter().any(|f| f.ticket == ticket) {
            return Err(out_of_order(
                "abandon",
                format!(
                    "episode {ticket} (ticket) is neither the open evaluation nor in flight (it \
                     was told or abandoned already, or never handed out)"
                ),
            ));
        }
        if open {
            self.dispatch()?;
        }
        let index = self.in_flight.iter().position(|f| f.ticket == ticket).expect("checked");
        self.optimizer.abandon(&self.in_flight[index].x)?;
        self.in_flight.remove(index);
        self.abandoned += 1;
        Ok(())
    }

    /// Records `y` for the evaluation with `ticket`: the open one or one in flight. A front end
    /// that keeps track of its evaluations by ticket (a pool of workers, where two points may
    /// coincide) calls this; [`tell`](Self::tell) matches by point. Errors (nothing changes): no
    /// such evaluation, a non-finite value.
    pub fn tell_ticket(&mut self, ticket: usize, y: f64) -> Result<()> {
        if let Some(index) = self.in_flight.iter().position(|f| f.ticket == ticket) {
            if !y.is_finite() {
                return Err(ibo_core::Error::NonFiniteValue(y).into());
            }
            let InFlight { x, source, .. } = self.in_flight[index].clone();
            self.optimizer.tell(&x, y)?; // update_GP
            self.sources.push(source);
            self.in_flight.remove(index);
            return Ok(());
        }
        match &self.pending {
            Pending::Evaluate { x, .. } if ticket == self.ticket() => {
                let x = x.clone();
                self.tell_open(&x, y)
            }
            _ => Err(out_of_order(
                "tell",
                format!(
                    "episode {ticket} (ticket) is neither the open evaluation nor in flight: \
                     each point is told exactly once"
                ),
            )),
        }
    }

    /// A BO step: the acquisition over candidates from the proposal (PEI) or, for the library
    /// default, the optimizer's own. Leaves the state unchanged on error.
    fn bo_step(&mut self) -> Result<Step> {
        let x = match self.config.candidates {
            CandidateSource::Proposal => self.optimizer.ask_with(&self.proposal)?,
            CandidateSource::Optimizer => self.optimizer.ask()?,
        };
        self.pending = Pending::Evaluate { x: x.clone(), source: Source::Bo, answer: None };
        Ok(Step::Evaluate { x, source: Source::Bo })
    }

    /// Answers the open query. `Ok(Some(x_user))`: evaluate `x_user` (length `d`, user units)
    /// and tell its value. `Ok(None)` for [`Feedback::Skip`]: call `next_step()` for this
    /// episode's BO point. Errors (nothing changes, the query stays open): no query open, or
    /// feedback of a kind the mode does not accept, of the wrong length, non-finite or out of
    /// bounds (see [`Feedback::validate`]).
    pub fn answer(&mut self, feedback: Feedback) -> Result<Option<Vec<f64>>> {
        let Pending::Query { query } = &self.pending else {
            return Err(out_of_order(
                "answer",
                "no query is open: answer only after next_step() returned Step::Query, and \
                 only once",
            ));
        };
        match query.validate(&feedback)? {
            None => {
                self.skipped.push(self.ticket());
                self.pending = Pending::Skipped;
                Ok(None)
            }
            Some(interaction) => {
                let x = interaction.x_user().to_vec();
                // Handed out like an asked point, it is pending until told or abandoned.
                self.optimizer.add_pending(&x)?;
                let answer = Answer { query: query.clone(), feedback };
                self.pending =
                    Pending::Evaluate { x: x.clone(), source: Source::Dm, answer: Some(answer) };
                Ok(Some(x))
            }
        }
    }

    /// Records the value `y` (finite, objective's sign) of the open point `x` (user units, the
    /// point handed out within [`POINT_TOLERANCE`] of each range; the handed-out point is
    /// recorded), then, after a DM episode, updates the proposal (eqs. 12-13). `x` may also be
    /// a point in flight (the open point first if both; [`tell_ticket`](Self::tell_ticket)
    /// tells by ticket). Errors (nothing changes): no point open (e.g. told twice), another
    /// point, a non-finite value.
    pub fn tell(&mut self, x: &[f64], y: f64) -> Result<()> {
        let front = matches!(&self.pending,
            Pending::Evaluate { x: open, .. } if close_to(self.optimizer.space(), x, open));
        if !front {
            if let Some(index) = self.in_flight_index(x) {
                return self.tell_ticket(self.in_flight[index].ticket, y);
            }
        }
        self.tell_open(x, y)
    }

    /// [`tell`](Self::tell) for the open point.
    fn tell_open(&mut self, x: &[f64], y: f64) -> Result<()> {
        let Pending::Evaluate { x: expected, source, answer } = &self.pending else {
            let reason = if self.in_flight.is_empty() {
                "no point is waiting for a value: call next_step() (and answer() after a query) \
                 first; each point is told exactly once"
                    .to_string()
            } else {
                format!(
                    "x is none of the {} points in flight and no other point is open; tell the \
                     value of exactly a point that was handed out, once",
                    self.in_flight.len()
                )
            };
            return Err(out_of_order("tell", reason));
        };
        let space = self.optimizer.space();
        if x.len() != expected.len() {
            return Err(Error::LengthMismatch {
                what: "the told x",
                expected: expected.len(),
                got: x.len(),
            });
        }
        for (index, ((a, b), p)) in x.iter().zip(expected).zip(space.parameters()).enumerate() {
            let close = p.same(*a, *b, POINT_TOLERANCE); // false for NaN
            if !close {
                return Err(invalid(
                    "x",
                    format!(
                        "coordinate {index} ('{}') = {a} differs from the open point's {b}; \
                         tell the value of exactly the point next_step()/answer() handed out",
                        p.name
                    ),
                ));
            }
        }
        if !y.is_finite() {
            return Err(ibo_core::Error::NonFiniteValue(y).into());
        }
        let mut proposal = self.proposal.clone();
        if let Some(answer) = answer {
            let interaction =
                answer.query.validate(&answer.feedback)?.expect("skips are never stored");
            proposal.update(space, &interaction)?;
        }
        let (x, source) = (expected.clone(), *source);
        self.optimizer.tell(&x, y)?; // update_GP
        self.proposal = proposal; // update_proposal (eqs. 12-13), after the GP as in Alg. 1
        self.sources.push(source);
        self.pending = Pending::Idle;
        Ok(())
    }

    /// One whole episode through the run loop ([`crate::run::run_episode`]) without
    /// observers: `next_step()`, the DM's answer if asked, the objective's value, `tell`. An
    /// error leaves the open step open (see [`crate::run`]).
    pub fn run_episode(
        &mut self,
        mut objective: impl Objective,
        dm: &mut dyn DecisionMaker,
    ) -> std::result::Result<Episode, RunError> {
        match crate::run::run_episode(self, &mut objective, dm, &mut [])? {
            Some(episode) => Ok(episode),
            None => Err(RunError::Stopped),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::feedback::FeedbackKind;
    use ibo_core::{Acquisition, Direction, Space};

    fn space() -> Space {
        Space::from_bounds(&[(-5.0, 10.0), (0.0, 15.0), (-2.0, 2.0)]).unwrap()
    }

    /// A shifted sphere, minimized at `X_REF`.
    const X_REF: [f64; 3] = [1.0, 2.0, 0.5];
    fn objective(x: &[f64]) -> f64 {
        x.iter().zip(X_REF).map(|(a, b)| (a - b).powi(2)).sum()
    }

    fn config(mode: Mode, metric: MetricConfig) -> SessionConfig {
        let mut optimizer = OptimizerConfig::new(space());
        optimizer.direction = Direction::Minimize;
        optimizer.acquisition = Acquisition::Ei { kappa: 0.0 };
        optimizer.initial_points = 4;
        optimizer.candidates = 128;
        optimizer.polish_starts = 0;
        optimizer.seed = 7;
        SessionConfig::new(optimizer, mode, metric)
    }

    /// PEI is EI over the proposal's candidates (eq. 13): an interactive session's config
    /// drops the library's noisy-fit UCB; the baseline mode keeps the optimizer as configured.
    #[test]
    fn interactive_modes_ask_by_their_own_acquisition_whatever_the_noise() {
        assert!(OptimizerConfig::new(space()).noisy_acquisition.is_some());
        for mode in [Mode::Preference, Mode::Shaping, Mode::Mixture] {
            let c =
                SessionConfig::new(OptimizerConfig::new(space()), mode, MetricConfig::regular());
            assert_eq!(c.optimizer.noisy_acquisition, None, "{mode}");
            let session = InteractiveOptimizer::new(c.clone()).unwrap();
            assert_eq!(session.optimizer().config().noisy_acquisition, None, "{mode}");
            // A config built by hand with the switch is refused, not run as something else.
            let mut by_hand = c;
            by_hand.optimizer.noisy_acquisition = OptimizerConfig::new(space()).noisy_acquisition;
            let err = InteractiveOptimizer::new(by_hand).unwrap_err().to_string();
            assert!(err.contains("noisy_acquisition") && err.contains("baseline"), "{err}");
        }
        let baseline = InteractiveOptimizer::new(SessionConfig::library_default(
            OptimizerConfig::new(space()),
        ))
        .unwrap();
        assert!(baseline.optimizer().config().noisy_acquisition.is_some());
    }

    fn dm() -> SimulatedDecisionMaker {
        SimulatedDecisionMaker::builder(X_REF.to_vec()).seed(1).build(&space()).unwrap()
    }

    use crate::decision_maker::SimulatedDecisionMaker;

    fn run(session: &mut InteractiveOptimizer, episodes: usize) {
        let mut dm = dm();
        for _ in 0..episodes {
            session.run_episode(objective, &mut dm).unwrap();
        }
    }

    fn restored(session: &InteractiveOptimizer) -> InteractiveOptimizer {
        serde_json::from_str(&serde_json::to_string(session).unwrap()).unwrap()
    }

    /// Regular metric every 3, 4 initial points: episodes 0-3 are the design, the metric asks
    /// at episodes 6 and 9 (multiples of 3 after the design), the rest are BO.
    #[test]
    fn sources_follow_the_metric_after_the_design() {
        let mut session =
            InteractiveOptimizer::new(config(Mode::Mixture, MetricConfig::Regular { every: 3 }))
                .unwrap();
        run(&mut session, 11);
        use Source::*;
        assert_eq!(session.sources(), &[Init, Init, Init, Init, Bo, Bo, Dm, Bo, Bo, Dm, Bo]);
        assert_eq!(session.proposal().interactions(), 2);
        assert_eq!(session.optimizer().observations().len(), 11);
    }

    /// The baseline never asks, whatever the metric (random with epsilon 0 would ask always).
    #[test]
    fn baseline_never_asks() {
        let mut session = InteractiveOptimizer::new(config(
            Mode::Baseline,
            MetricConfig::Random { epsilon: 0.0 },
        ))
        .unwrap();
        run(&mut session, 8);
        assert!(session.sources().iter().all(|s| *s != Source::Dm));
        assert_eq!(session.proposal().interactions(), 0);
    }

    /// The query shows `optimizer.best()` in the optimizer's direction (minimize here).
    #[test]
    fn query_shows_the_best_observation_in_the_direction() {
        let mut session =
            InteractiveOptimizer::new(config(Mode::Preference, MetricConfig::Regular { every: 5 }))
                .unwrap();
        run(&mut session, 5);
        let Step::Query(query) = session.next_step().unwrap() else { panic!("episode 5 asks") };
        let best = session.optimizer().best().unwrap();
        let min = session.optimizer().observations().iter().map(|o| o.y).fold(f64::MAX, f64::min);
        assert_eq!(query.x_best(), best.x.as_slice());
        assert!((query.best_return() - min).abs() < 1e-300);
        assert_eq!(query.allowed(), &[FeedbackKind::Preference]);
    }

    /// Save -> load -> next gives the identical point mid-BO, right after an interaction, and
    /// with a query or a DM point open; the restored loop then runs identically.
    #[test]
    fn restored_loop_continues_identically() {
        let mut session =
            InteractiveOptimizer::new(config(Mode::Mixture, MetricConfig::Regular { every: 3 }))
                .unwrap();
        run(&mut session, 5); // mid-BO
        let mut copy = restored(&session);
        assert_eq!(copy.next_step().unwrap(), session.next_step().unwrap());
        let (mut a, mut b) = (session.clone(), copy);
        let mut dm = dm();
        let mut dm_copy = dm.clone();
        a.run_episode(objective, &mut dm).unwrap(); // finishes episode 5 (BO)
        b.run_episode(objective, &mut dm_copy).unwrap();

        // Episode 6 asks: restore with the query open, then with the DM's point open.
        let Step::Query(query) = a.next_step().unwrap() else { panic!("episode 6 asks") };
        let mut with_query = restored(&a);
        assert_eq!(with_query.next_step().unwrap(), Step::Query(query.clone()));
        let feedback = dm.query(&query);
        let x_user = a.answer(feedback.clone()).unwrap().unwrap();
        let mut with_point = restored(&a);
        assert_eq!(with_query.answer(feedback).unwrap().unwrap(), x_user);
        assert_eq!(
            with_point.next_step().unwrap(),
            Step::Evaluate { x: x_user.clone(), source: Source::Dm }
        );
        let y = objective(&x_user);
        for s in [&mut a, &mut with_query, &mut with_point] {
            s.tell(&x_user, y).unwrap();
        }
        // Right after the interaction: the proposal is updated and the next BO point agrees.
        let mut after = restored(&a);
        let expected = a.next_step().unwrap();
        assert_eq!(after.next_step().unwrap(), expected);
        assert_eq!(with_query.next_step().unwrap(), expected);
        assert_eq!(with_point.next_step().unwrap(), expected);
        assert_eq!(after.proposal(), a.proposal());
        assert_eq!(a.proposal().interactions(), 1);
    }

    /// Bad answers are rejected with the named problem and change nothing; the query can then
    /// be answered correctly.
    #[test]
    fn bad_answers_and_duplicate_calls_change_nothing() {
        let mut session =
            InteractiveOptimizer::new(config(Mode::Mixture, MetricConfig::Regular { every: 5 }))
                .unwrap();
        // Out of order before anything is open.
        let err = session.tell(&[0.0, 0.0, 0.0], 1.0).unwrap_err().to_string();
        assert!(err.contains("next_step()"), "{err}");
        assert!(session.answer(Feedback::Skip).unwrap_err().to_string().contains("no query"));
        run(&mut session, 5);
        let Step::Query(query) = session.next_step().unwrap() else { panic!("episode 5 asks") };
        let before = serde_json::to_string(&session).unwrap();
        let x = query.x_best().to_vec();
        let bad = [
            Feedback::Shaping { x_user: vec![1.0, 2.0] },
            Feedback::Shaping { x_user: vec![1.0, f64::NAN, 0.0] },
            Feedback::Shaping { x_user: vec![11.0, 2.0, 0.0] },
            Feedback::Mixture { x_user: x.clone(), preferred: vec![true; 2] },
            Feedback::Preference { preferred: vec![true, false, true, false] },
        ];
        let expected =
            ["3 parameters", "not a finite number", "outside its bounds", "mask", "mask"];
        for (feedback, message) in bad.into_iter().zip(expected) {
            let err = session.answer(feedback).unwrap_err().to_string();
            assert!(err.contains(message), "{err}");
            assert_eq!(serde_json::to_string(&session).unwrap(), before, "state changed");
        }
        // Telling while the query is open is out of order.
        assert!(session.tell(&x, 1.0).is_err());
        // A valid answer, then bad tells: another point, NaN, a duplicate tell.
        let x_user = session
            .answer(Feedback::Mixture { x_user: x.clone(), preferred: vec![true, false, false] })
            .unwrap()
            .unwrap();
        assert!(session.answer(Feedback::Skip).is_err(), "answered twice");
        let before = serde_json::to_string(&session).unwrap();
        let mut other = x_user.clone();
        other[0] += if other[0] > 0.0 { -1.0 } else { 1.0 };
        assert!(session.tell(&other, 1.0).unwrap_err().to_string().contains("differs"));
        assert!(session.tell(&x_user, f64::NAN).unwrap_err().to_string().contains("not a finite"));
        assert!(session.tell(&x_user[..2], 1.0).is_err());
        assert_eq!(serde_json::to_string(&session).unwrap(), before, "state changed");
        session.tell(&x_user, objective(&x_user)).unwrap();
        assert!(session.tell(&x_user, 1.0).is_err(), "told twice");
        assert_eq!(session.sources().len(), 6);
        assert_eq!(session.proposal().interactions(), 1);
    }

    /// A skipped query falls back to a BO step: logged as `bo`, listed as skipped, the
    /// proposal unchanged; the metric is not consulted again in that episode.
    #[test]
    fn skip_falls_back_to_a_bo_step() {
        let mut session =
            InteractiveOptimizer::new(config(Mode::Shaping, MetricConfig::Regular { every: 5 }))
                .unwrap();
        run(&mut session, 5);
        assert!(matches!(session.next_step().unwrap(), Step::Query(_)));
        assert_eq!(session.answer(Feedback::Skip).unwrap(), None);
        let Step::Evaluate { x, source } = session.next_step().unwrap() else { panic!() };
        assert_eq!(source, Source::Bo);
        session.tell(&x, objective(&x)).unwrap();
        assert_eq!(session.sources()[5], Source::Bo);
        assert_eq!(session.skipped(), &[5]);
        assert_eq!(session.proposal().interactions(), 0);
    }

    #[test]
    fn invalid_settings_are_rejected_when_built() {
        let cases = [
            MetricConfig::Random { epsilon: 1.5 },
            MetricConfig::Regular { every: 0 },
            MetricConfig::improvement_with(0, 0.01),
        ];
        for metric in cases {
            assert!(InteractiveOptimizer::new(config(Mode::Mixture, metric)).is_err());
        }
        let mut c = config(Mode::Mixture, MetricConfig::regular());
        c.optimizer.candidates = 0;
        assert!(InteractiveOptimizer::new(c).is_err());
    }
}
