//! The decision maker (DM): whoever answers a [`Query`] with [`Feedback`], be it the web GUI,
//! a ROS2 topic or the [`SimulatedDecisionMaker`] used for reproducible experiments.

use crate::error::{invalid, Error, Result};
use crate::feedback::{check_point, Feedback, FeedbackKind, Interaction};
use crate::mode::Mode;
use ibo_core::{Rng, Space};
use serde::{Deserialize, Serialize};

/// Default number of dimensions a simulated DM shapes and prefers (the paper's robot
/// experiment: "a maximum of two dimensions").
pub const DEFAULT_DIMS: usize = 2;
/// Default fraction of the way from `x_best` to `x_ref` a simulated DM moves a dimension.
pub const DEFAULT_STEP: f64 = 0.5;
/// Default standard deviation of a simulated DM's hand noise, as a fraction of each range.
pub const DEFAULT_NOISE_SD: f64 = 0.02;

/// What the DM is shown: the episode, the current best point and its return, the search space,
/// and which kinds of feedback the mode accepts. Serializable (the GUI's JSON).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "QueryRaw")]
pub struct Query {
    episode: usize,
    x_best: Vec<f64>,
    best_return: f64,
    space: Space,
    allowed: Vec<FeedbackKind>,
}

#[derive(Deserialize)]
struct QueryRaw {
    episode: usize,
    x_best: Vec<f64>,
    best_return: f64,
    space: Space,
    allowed: Vec<FeedbackKind>,
}

impl TryFrom<QueryRaw> for Query {
    type Error = Error;
    fn try_from(r: QueryRaw) -> Result<Self> {
        Self::with_allowed(r.episode, r.x_best, r.best_return, r.space, r.allowed)
    }
}

impl Query {
    /// A query at `episode` (0-based) showing `x_best` (length `d`, user units, inside the
    /// bounds) with its finite return `best_return`; the accepted kinds come from `mode`,
    /// which must be interactive (the baseline never queries).
    pub fn new(
        episode: usize,
        x_best: Vec<f64>,
        best_return: f64,
        space: Space,
        mode: Mode,
    ) -> Result<Self> {
        if !mode.is_interactive() {
            return Err(invalid(
                "mode",
                "the baseline never queries the decision maker; do not build a query for it",
            ));
        }
        Self::with_allowed(episode, x_best, best_return, space, mode.allowed_feedback().to_vec())
    }

    /// Like [`Query::new`] with an explicit, non-empty list of accepted kinds.
    pub fn with_allowed(
        episode: usize,
        x_best: Vec<f64>,
        best_return: f64,
        space: Space,
        allowed: Vec<FeedbackKind>,
    ) -> Result<Self> {
        check_point("x_best", &space, &x_best)?;
        if !best_return.is_finite() {
            return Err(invalid(
                "best_return",
                format!("{best_return} is not finite; query only after a finite observation"),
            ));
        }
        if allowed.is_empty() {
            return Err(invalid("allowed", "list at least one kind of feedback the DM may give"));
        }
        Ok(Self { episode, x_best, best_return, space, allowed })
    }

    /// 0-based episode index.
    pub fn episode(&self) -> usize {
        self.episode
    }

    /// The shown point (length `d`, user units).
    pub fn x_best(&self) -> &[f64] {
        &self.x_best
    }

    /// The return observed at `x_best` (return units).
    pub fn best_return(&self) -> f64 {
        self.best_return
    }

    /// The search space.
    pub fn space(&self) -> &Space {
        &self.space
    }

    /// Accepted kinds of feedback (skip is always accepted).
    pub fn allowed(&self) -> &[FeedbackKind] {
        &self.allowed
    }

    /// Whether `kind` is accepted.
    pub fn allows(&self, kind: FeedbackKind) -> bool {
        self.allowed.contains(&kind)
    }

    /// Validates an answer to this query (see [`Feedback::validate`]).
    pub fn validate(&self, feedback: &Feedback) -> Result<Option<Interaction>> {
        feedback.validate(&self.space, &self.x_best, &self.allowed)
    }
}

/// A decision maker's reply to a query.
#[derive(Debug, Clone, PartialEq)]
pub enum Reply {
    /// The answer (a skip included), validated by the session.
    Answer(Feedback),
    /// Stop the run with the query still open (a server shutting down): the saved session
    /// asks the same query again when it resumes.
    Stop,
}

/// Answers queries for the run loop ([`crate::run`]). A front end that cannot answer (timeout,
/// closed window) replies with [`Feedback::Skip`]; the session validates every answer with
/// [`Query::validate`].
pub trait DecisionMaker {
    /// The reply to `query`.
    fn respond(&mut self, query: &Query) -> Reply;

    /// The session refused the last answer for `error` (nothing changed; the query is still
    /// open). Return `true` to be asked the same query again, as a person who fixes a typo
    /// would be; the default, `false`, ends the run with the error, since a program that
    /// answered wrongly would answer the same way again.
    fn refused(&mut self, _query: &Query, _error: &Error) -> bool {
        false
    }
}

/// The decision maker of a run that never queries ([`Mode::Baseline`]): should a query come
/// anyway, it stops the run with the query open rather than invent an answer.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct NoDecisionMaker;

impl DecisionMaker for NoDecisionMaker {
    fn respond(&mut self, _query: &Query) -> Reply {
        Reply::Stop
    }
}

/// A reproducible stand-in for a human who knows a reference point `x_ref` (a benchmark's
/// optimum or an environment's reference policy), in user units.
///
/// Distances are measured per dimension in unit-cube coordinates, `|u_best_i - u_ref_i|`,
/// so that parameters with different ranges compare fairly; ties go to the lower index.
///
/// * **Shaping**: the `dims` dimensions farthest from `x_ref` move the fraction `step` of the
///   way toward it, plus Gaussian hand noise of standard deviation `noise_sd` (fraction of the
///   range; one normal draw per moved dimension, none if `noise_sd` is 0), clipped into the
///   bounds. The other coordinates are exactly `x_best`'s.
/// * **Preference**: `x_user = x_best`; the `dims` dimensions closest to `x_ref` are preferred.
/// * **Mixture**: shaping as above, then the `dims` dimensions of the *shaped* point closest to
///   `x_ref` are preferred (usually the ones it did not need to move).
///
/// The kind is the richest the query allows: mixture, else shaping, else preference. A query
/// over a space of another dimension than `x_ref` is answered with [`Feedback::Skip`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "SimulatedRaw")]
pub struct SimulatedDecisionMaker {
    x_ref: Vec<f64>,
    dims: usize,
    step: f64,
    noise_sd: f64,
    rng: Rng,
}

#[derive(Deserialize)]
struct SimulatedRaw {
    x_ref: Vec<f64>,
    dims: usize,
    step: f64,
    noise_sd: f64,
    rng: Rng,
}

impl TryFrom<SimulatedRaw> for SimulatedDecisionMaker {
    type Error = Error;
    fn try_from(r: SimulatedRaw) -> Result<Self> {
        validate_options(r.x_ref.len(), r.dims, r.step, r.noise_sd)?;
        if let Some((index, &value)) = r.x_ref.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(Error::NonFinite {
                what: "x_ref",
                index,
                name: format!("x{index}"),
                value,
            });
        }
        Ok(Self { x_ref: r.x_ref, dims: r.dims, step: r.step, noise_sd: r.noise_sd, rng: r.rng })
    }
}

fn validate_options(d: usize, dims: usize, step: f64, noise_sd: f64) -> Result<()> {
    if dims == 0 || dims > d {
        return Err(invalid(
            "dims",
            format!("{dims}: the simulated DM must touch between 1 and {d} dimensions (default 2)"),
        ));
    }
    if !(step > 0.0 && step <= 1.0) {
        return Err(invalid(
            "step",
            format!("{step} must lie in (0, 1]: the fraction of the way to x_ref (default 0.5)"),
        ));
    }
    if !(noise_sd.is_finite() && noise_sd >= 0.0) {
        return Err(invalid(
            "noise_sd",
            format!("{noise_sd} must be finite and >= 0: a fraction of the range (default 0.02)"),
        ));
    }
    Ok(())
}

/// Builder of [`SimulatedDecisionMaker`]; every option has its documented default.
#[derive(Debug, Clone, PartialEq)]
pub struct SimulatedDecisionMakerBuilder {
    x_ref: Vec<f64>,
    dims: usize,
    step: f64,
    noise_sd: f64,
    seed: u64,
}

impl SimulatedDecisionMakerBuilder {
    /// How many dimensions to shape and to prefer (default 2).
    pub fn dims(mut self, dims: usize) -> Self {
        self.dims = dims;
        self
    }

    /// Fraction of the way toward `x_ref`, in `(0, 1]` (default 0.5).
    pub fn step(mut self, step: f64) -> Self {
        self.step = step;
        self
    }

    /// Hand-noise standard deviation as a fraction of the range, `>= 0` (default 0.02).
    pub fn noise_sd(mut self, noise_sd: f64) -> Self {
        self.noise_sd = noise_sd;
        self
    }

    /// Seed of the DM's own random stream (default 0).
    pub fn seed(mut self, seed: u64) -> Self {
        self.seed = seed;
        self
    }

    /// Validates `x_ref` against `space` (length, finite, inside the bounds) and the options.
    pub fn build(self, space: &Space) -> Result<SimulatedDecisionMaker> {
        check_point("x_ref", space, &self.x_ref)?;
        validate_options(space.dim(), self.dims, self.step, self.noise_sd)?;
        Ok(SimulatedDecisionMaker {
            x_ref: self.x_ref,
            dims: self.dims,
            step: self.step,
            noise_sd: self.noise_sd,
            rng: Rng::seed_from_u64(self.seed),
        })
    }
}

/// Indices of `values` from the largest (`largest_first`) or the smallest; stable, so ties
/// keep the lower index first. The simulated DMs rank their dimensions with it.
pub fn ranked(values: &[f64], largest_first: bool) -> Vec<usize> {
    let mut order: Vec<usize> = (0..values.len()).collect();
    order.sort_by(|&i, &j| {
        let c = values[i].total_cmp(&values[j]);
        if largest_first {
            c.reverse()
        } else {
            c
        }
    });
    order
}

impl SimulatedDecisionMaker {
    /// A builder for a DM that knows `x_ref` (length `d`, user units).
    pub fn builder(x_ref: Vec<f64>) -> SimulatedDecisionMakerBuilder {
        SimulatedDecisionMakerBuilder {
            x_ref,
            dims: DEFAULT_DIMS,
            step: DEFAULT_STEP,
            noise_sd: DEFAULT_NOISE_SD,
            seed: 0,
        }
    }

    /// The reference point (length `d`, user units).
    pub fn x_ref(&self) -> &[f64] {
        &self.x_ref
    }

    /// Dimensions shaped and preferred per answer.
    pub fn dims(&self) -> usize {
        self.dims
    }

    /// Fraction of the way toward `x_ref`.
    pub fn step(&self) -> f64 {
        self.step
    }

    /// Hand-noise standard deviation, fraction of each range.
    pub fn noise_sd(&self) -> f64 {
        self.noise_sd
    }

    fn distances(&self, space: &Space, x: &[f64]) -> Vec<f64> {
        let u = space.to_unit(x);
        let r = space.to_unit(&self.x_ref);
        u.iter().zip(&r).map(|(a, b)| (a - b).abs()).collect()
    }

    /// The shaped point (user units).
    fn shape(&mut self, space: &Space, x_best: &[f64]) -> Vec<f64> {
        let distance = self.distances(space, x_best);
        let mut x_user = x_best.to_vec();
        let u_ref = space.to_unit(&self.x_ref);
        let u_best = space.to_unit(x_best);
        for &i in ranked(&distance, true).iter().take(self.dims) {
            let noise = if self.noise_sd > 0.0 { self.noise_sd * self.rng.normal() } else { 0.0 };
            let u = (u_best[i] + self.step * (u_ref[i] - u_best[i]) + noise).clamp(0.0, 1.0);
            let p = &space.parameters()[i];
            x_user[i] = (p.lower + u * p.width()).clamp(p.lower, p.upper);
        }
        x_user
    }

    /// The mask preferring the `dims` dimensions of `x` closest to `x_ref`.
    fn closest(&self, space: &Space, x: &[f64]) -> Vec<bool> {
        let mut preferred = vec![false; x.len()];
        for &i in ranked(&self.distances(space, x), false).iter().take(self.dims) {
            preferred[i] = true;
        }
        preferred
    }
}

impl DecisionMaker for SimulatedDecisionMaker {
    fn respond(&mut self, query: &Query) -> Reply {
        Reply::Answer(self.query(query))
    }
}

impl SimulatedDecisionMaker {
    /// The answer to `query` (see the type's docs); a query over a space of another dimension
    /// than `x_ref` is skipped.
    pub fn query(&mut self, query: &Query) -> Feedback {
        let space = query.space();
        if space.dim() != self.x_ref.len() {
            return Feedback::Skip;
        }
        let x_best = query.x_best();
        if query.allows(FeedbackKind::Mixture) {
            let x_user = self.shape(space, x_best);
            let preferred = self.closest(space, &x_user);
            Feedback::Mixture { x_user, preferred }
        } else if query.allows(FeedbackKind::Shaping) {
            Feedback::Shaping { x_user: self.shape(space, x_best) }
        } else if query.allows(FeedbackKind::Preference) {
            Feedback::Preference { preferred: self.closest(space, x_best) }
        } else {
            Feedback::Skip
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn space() -> Space {
        Space::from_bounds(&[(0.0, 10.0), (-1.0, 1.0), (0.0, 1.0), (100.0, 200.0)]).unwrap()
    }

    // x_best vs x_ref, unit-cube distances: |0.1-0.5| = 0.4, |0.5-0.55| = 0.05, |0.0-0.9| = 0.9,
    // |0.5-0.51| = 0.01. Farthest two: 2, 0; closest two: 3, 1.
    const X_BEST: [f64; 4] = [1.0, 0.0, 0.0, 150.0];
    const X_REF: [f64; 4] = [5.0, 0.1, 0.9, 151.0];

    fn query(mode: Mode) -> Query {
        Query::new(3, X_BEST.to_vec(), -2.5, space(), mode).unwrap()
    }

    fn noiseless() -> SimulatedDecisionMaker {
        SimulatedDecisionMaker::builder(X_REF.to_vec()).noise_sd(0.0).build(&space()).unwrap()
    }

    /// Without noise, shaping moves dims 2 and 0 half-way: 0 -> 0.45, 1 -> 3 (user units).
    #[test]
    fn shaping_moves_the_farthest_dimensions_half_way() {
        let mut dm = noiseless();
        let Feedback::Shaping { x_user } = dm.query(&query(Mode::Shaping)) else {
            panic!("shaping mode must give shaping feedback")
        };
        let expected = [3.0, 0.0, 0.45, 150.0];
        for (a, b) in x_user.iter().zip(expected) {
            assert!((a - b).abs() < 1e-12, "{x_user:?}");
        }
    }

    #[test]
    fn preference_marks_the_closest_dimensions() {
        let mut dm = noiseless();
        let fb = dm.query(&query(Mode::Preference));
        assert_eq!(fb, Feedback::Preference { preferred: vec![false, true, false, true] });
    }

    /// After shaping (distances 0.2, 0.05, 0.45, 0.01) the closest two are still 3 and 1.
    #[test]
    fn mixture_shapes_then_prefers_closest_after_shaping() {
        let mut dm = noiseless();
        let q = query(Mode::Mixture);
        let fb = dm.query(&q);
        let Feedback::Mixture { x_user, preferred } = &fb else { panic!("{fb:?}") };
        assert!((x_user[0] - 3.0).abs() < 1e-12 && (x_user[2] - 0.45).abs() < 1e-12);
        assert_eq!(preferred, &vec![false, true, false, true]);
        assert!(q.validate(&fb).unwrap().is_some(), "its answers pass validation");
    }

    /// Hand noise of sd 0.02 ranges: the moved coordinate's mean over many queries is the
    /// noiseless target within 5 standard errors, and answers are always inside the bounds
    /// (step 1 to a reference on the bound tests the clipping).
    #[test]
    fn noise_is_unbiased_and_clipped_into_bounds() {
        let s = space();
        let mut dm = SimulatedDecisionMaker::builder(vec![10.0, 0.0, 1.0, 150.0])
            .dims(1)
            .step(1.0)
            .seed(5)
            .build(&s)
            .unwrap();
        let q = Query::new(0, vec![0.0, 0.0, 0.0, 150.0], 1.0, s.clone(), Mode::Shaping).unwrap();
        let n = 2000;
        let mut sum = 0.0;
        for _ in 0..n {
            let fb = dm.query(&q);
            assert!(q.validate(&fb).is_ok(), "{fb:?}");
            let Feedback::Shaping { x_user } = fb else { panic!() };
            assert!((x_user[1] - 0.0).abs() < 1e-15 && (x_user[3] - 150.0).abs() < 1e-15);
            sum += x_user[0];
        }
        // Target 10 on the upper bound: clipping of N(10, 0.2^2) gives mean 10 - 0.2 phi(0)
        // = 9.92021 (half-normal below the bound, the upper half clipped to 10).
        let expected = 10.0 - 0.2 * ibo_core::normal::pdf(0.0);
        let se = 0.2 * (0.5 - 1.0 / (2.0 * std::f64::consts::PI)).sqrt() / (n as f64).sqrt();
        assert!((sum / n as f64 - expected).abs() < 5.0 * se, "{}", sum / n as f64);
    }

    #[test]
    fn seeded_and_serializable() {
        let s = space();
        let make = || SimulatedDecisionMaker::builder(X_REF.to_vec()).seed(9).build(&s).unwrap();
        let (mut a, mut b) = (make(), make());
        let q = query(Mode::Mixture);
        assert_eq!(a.query(&q), b.query(&q));
        let json = serde_json::to_string(&a).unwrap();
        let mut c: SimulatedDecisionMaker = serde_json::from_str(&json).unwrap();
        assert_eq!(a.query(&q), c.query(&q));
        let bad = json.replace("\"dims\":2", "\"dims\":0");
        assert!(serde_json::from_str::<SimulatedDecisionMaker>(&bad).is_err());
    }

    #[test]
    fn builder_and_query_validation() {
        let s = space();
        let b = || SimulatedDecisionMaker::builder(X_REF.to_vec());
        assert!(b().dims(0).build(&s).is_err());
        assert!(b().dims(5).build(&s).is_err());
        assert!(b().step(0.0).build(&s).is_err());
        assert!(b().step(1.5).build(&s).is_err());
        assert!(b().noise_sd(-0.1).build(&s).is_err());
        assert!(b().noise_sd(f64::NAN).build(&s).is_err());
        assert!(SimulatedDecisionMaker::builder(vec![11.0, 0.0, 0.0, 150.0]).build(&s).is_err());
        assert!(SimulatedDecisionMaker::builder(vec![1.0]).build(&s).is_err());

        assert!(Query::new(0, X_BEST.to_vec(), 1.0, s.clone(), Mode::Baseline).is_err());
        assert!(Query::new(0, X_BEST.to_vec(), f64::NAN, s.clone(), Mode::Shaping).is_err());
        assert!(Query::new(0, vec![1.0; 3], 1.0, s.clone(), Mode::Shaping).is_err());
        let q = query(Mode::Preference);
        let json = serde_json::to_string(&q).unwrap();
        assert_eq!(serde_json::from_str::<Query>(&json).unwrap(), q);
    }

    #[test]
    fn skips_a_query_of_another_dimension() {
        let mut dm = noiseless();
        let other = Space::from_bounds(&[(0.0, 1.0)]).unwrap();
        let q = Query::new(0, vec![0.5], 0.0, other, Mode::Mixture).unwrap();
        assert_eq!(dm.query(&q), Feedback::Skip);
    }
}
