//! The PEI proposal distribution `N(mu_prop, Sigma_prop)` restricted to the bounds, and its
//! update from the decision maker's feedback (eqs. 8-13 of Feith and Rueckert).
//!
//! # Units
//!
//! Everything here lives in the **unit cube** `[0, 1]^d`, the GP's coordinates, and the
//! covariance is diagonal and stored as **variances** (not standard deviations) in unit-cube
//! units. For a parameter with bounds `[lower, upper]` and width `w = upper - lower`, a mean
//! `m` in user units is `(m - lower) / w` in the cube and a variance `s^2` in user units is
//! `s^2 / w^2` in the cube; so a preference variance of `0.01` is a standard deviation of
//! `0.1 w`, a tenth of the parameter's range, whatever its units. [`Proposal::mean_in`] and
//! [`Proposal::sd_in`] convert back for display.
//!
//! # Prior
//!
//! The proposal starts at mean `0.5` (the cube's centre) and variance `1e4` (sd 100 ranges) in
//! every dimension: the paper's "normal distribution with a notably large variance", whose
//! restriction to `[0, 1]` has a density that varies by less than `1.25e-5` relative
//! (`exp(0.5^2 / (2 * 1e4)) - 1`), i.e. is uniform for every practical purpose.
//!
//! # Update (eqs. 8-13)
//!
//! With `mu_pref = x_user` (eq. 8, `x_user = x_best + delta` in the cube) and
//! `Sigma_pref = diag(sigma_i)`, `sigma_i = sigma_pref` for preferred and `sigma_0` for other
//! dimensions (eq. 9), the posterior is `Sigma_post = (Sigma_prop^-1 + Sigma_pref^-1)^-1` and
//! `mu_post = Sigma_post (Sigma_prop^-1 mu_prop + Sigma_pref^-1 mu_pref)` (eqs. 12-13), per
//! dimension because all matrices are diagonal. The default `sigma_0` is infinite ("no
//! information"): non-preferred dimensions are then left **exactly** as they were. A finite
//! `sigma_0` can be configured; it moves the non-preferred mean by the fraction
//! `var / (var + sigma_0)` of the way to `x_user` (half-way if `sigma_0` equals the prior
//! variance, harmless only because the prior is so wide).
//!
//! # Sampling
//!
//! The [`CandidateSampler`] implementation draws each coordinate exactly from the normal
//! restricted to `[0, 1]` ([`crate::truncated`]), which never loops however little mass lies
//! inside the bounds. [`Proposal::sample_rejection`] is the paper's rejection sampling, kept for
//! comparison; both give the same distribution (tests below).

use crate::error::{invalid, Error, Result};
use crate::feedback::Interaction;
use crate::truncated::TruncatedNormal;
use ibo_core::sampler::CandidateSampler;
use ibo_core::{Rng, Space};
use serde::{Deserialize, Serialize};

/// Default prior mean in every dimension (unit cube): the centre.
pub const DEFAULT_PRIOR_MEAN: f64 = 0.5;
/// Default prior variance (unit-cube units, sd = 100 ranges): near-uniform inside the bounds.
pub const DEFAULT_PRIOR_VARIANCE: f64 = 1e4;
/// Default `sigma_pref` of eq. 9 (unit-cube variance; sd = 0.1 of the range).
pub const DEFAULT_PREFERENCE_VARIANCE: f64 = 0.01;
/// Default half-width of the polish region in standard deviations (`mu +- 3 sd`).
pub const DEFAULT_POLISH_SD_MULTIPLE: f64 = 3.0;

/// Validated settings of the proposal. Build with [`ProposalConfig::builder`]; the
/// [`Default`] is the documented defaults above with an infinite `sigma_0`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "ProposalConfigBuilder", into = "ProposalConfigBuilder")]
pub struct ProposalConfig {
    prior_mean: f64,
    prior_variance: f64,
    preference_variance: f64,
    non_preferred_variance: Option<f64>,
    polish_sd_multiple: f64,
}

impl Default for ProposalConfig {
    fn default() -> Self {
        ProposalConfigBuilder::default().build().expect("the defaults are valid")
    }
}

impl ProposalConfig {
    /// A builder starting from the defaults.
    pub fn builder() -> ProposalConfigBuilder {
        ProposalConfigBuilder::default()
    }

    /// Prior mean in every dimension (unit cube, in `[0, 1]`).
    pub fn prior_mean(&self) -> f64 {
        self.prior_mean
    }

    /// Prior variance in every dimension (unit-cube units, > 0).
    pub fn prior_variance(&self) -> f64 {
        self.prior_variance
    }

    /// `sigma_pref` of eq. 9: variance of the preference likelihood in preferred dimensions
    /// (unit-cube units, > 0).
    pub fn preference_variance(&self) -> f64 {
        self.preference_variance
    }

    /// `sigma_0` of eq. 9 for non-preferred dimensions (unit-cube units); `None` = infinite,
    /// i.e. no information, so those dimensions are not changed at all.
    pub fn non_preferred_variance(&self) -> Option<f64> {
        self.non_preferred_variance
    }

    /// Half-width of the polish region of a narrowed dimension, in standard deviations.
    pub fn polish_sd_multiple(&self) -> f64 {
        self.polish_sd_multiple
    }
}

/// Builder (and serialized form) of [`ProposalConfig`]; every field has its default.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ProposalConfigBuilder {
    /// Unit cube, in `[0, 1]`.
    pub prior_mean: f64,
    /// Unit-cube variance, finite and > 0.
    pub prior_variance: f64,
    /// `sigma_pref`, unit-cube variance, finite and > 0.
    pub preference_variance: f64,
    /// `sigma_0`, unit-cube variance; `None` (JSON `null`) = infinite. If set: finite and
    /// greater than `preference_variance`.
    pub non_preferred_variance: Option<f64>,
    /// Finite and > 0.
    pub polish_sd_multiple: f64,
}

impl Default for ProposalConfigBuilder {
    fn default() -> Self {
        Self {
            prior_mean: DEFAULT_PRIOR_MEAN,
            prior_variance: DEFAULT_PRIOR_VARIANCE,
            preference_variance: DEFAULT_PREFERENCE_VARIANCE,
            non_preferred_variance: None,
            polish_sd_multiple: DEFAULT_POLISH_SD_MULTIPLE,
        }
    }
}

fn positive(name: &'static str, value: f64, hint: &str) -> Result<()> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(invalid(name, format!("{value} must be a finite number > 0; {hint}")))
    }
}

impl ProposalConfigBuilder {
    /// Prior mean in every dimension (unit cube).
    pub fn prior_mean(mut self, value: f64) -> Self {
        self.prior_mean = value;
        self
    }

    /// Prior variance (unit-cube units).
    pub fn prior_variance(mut self, value: f64) -> Self {
        self.prior_variance = value;
        self
    }

    /// `sigma_pref` (unit-cube variance).
    pub fn preference_variance(mut self, value: f64) -> Self {
        self.preference_variance = value;
        self
    }

    /// `sigma_0` (unit-cube variance); `None` = infinite.
    pub fn non_preferred_variance(mut self, value: Option<f64>) -> Self {
        self.non_preferred_variance = value;
        self
    }

    /// Half-width of the polish region in standard deviations.
    pub fn polish_sd_multiple(mut self, value: f64) -> Self {
        self.polish_sd_multiple = value;
        self
    }

    /// Validates the settings.
    pub fn build(self) -> Result<ProposalConfig> {
        if !(self.prior_mean.is_finite() && (0.0..=1.0).contains(&self.prior_mean)) {
            return Err(invalid(
                "prior_mean",
                format!("{} must lie in the unit cube [0, 1]; 0.5 is the centre", self.prior_mean),
            ));
        }
        positive("prior_variance", self.prior_variance, "1e4 gives near-uniform samples")?;
        positive(
            "preference_variance",
            self.preference_variance,
            "it is a unit-cube variance, 0.01 is a standard deviation of 0.1 of the range",
        )?;
        if let Some(v) = self.non_preferred_variance {
            positive("non_preferred_variance", v, "or leave it unset for 'no information'")?;
            if v <= self.preference_variance {
                return Err(invalid(
                    "non_preferred_variance",
                    format!(
                        "{v} must exceed preference_variance {}: non-preferred dimensions must \
                         stay wider than preferred ones; leave it unset for 'no information'",
                        self.preference_variance
                    ),
                ));
            }
        }
        positive("polish_sd_multiple", self.polish_sd_multiple, "3 is the usual choice")?;
        Ok(ProposalConfig {
            prior_mean: self.prior_mean,
            prior_variance: self.prior_variance,
            preference_variance: self.preference_variance,
            non_preferred_variance: self.non_preferred_variance,
            polish_sd_multiple: self.polish_sd_multiple,
        })
    }
}

impl TryFrom<ProposalConfigBuilder> for ProposalConfig {
    type Error = Error;
    fn try_from(builder: ProposalConfigBuilder) -> Result<Self> {
        builder.build()
    }
}

impl From<ProposalConfig> for ProposalConfigBuilder {
    fn from(c: ProposalConfig) -> Self {
        Self {
            prior_mean: c.prior_mean,
            prior_variance: c.prior_variance,
            preference_variance: c.preference_variance,
            non_preferred_variance: c.non_preferred_variance,
            polish_sd_multiple: c.polish_sd_multiple,
        }
    }
}

/// The proposal distribution: independent normals `N(mean_i, variance_i)` restricted to
/// `[0, 1]`, one per dimension of the unit cube. Serializable; deserialization validates.
///
/// ```
/// use ibo_core::{Rng, sampler::CandidateSampler};
/// use ibo_interactive::{Proposal, ProposalConfig};
/// let mut proposal = Proposal::new(2, ProposalConfig::default()).unwrap();
/// // The DM keeps dimension 0 at 0.8 (unit cube) and leaves dimension 1 free.
/// proposal.update_unit(&[0.8, 0.1], &[true, false]).unwrap();
/// assert!((proposal.mean()[0] - 0.8).abs() < 1e-5 && proposal.variance()[0] < 0.01);
/// assert!((proposal.mean()[1] - 0.5).abs() < 1e-15);
/// let candidates = proposal.sample(100, 2, &mut Rng::seed_from_u64(0)); // (100, 2) row-major
/// assert_eq!(candidates.len(), 200);
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "ProposalState", into = "ProposalState")]
pub struct Proposal {
    config: ProposalConfig,
    prior_variance: Vec<f64>,
    mean: Vec<f64>,
    variance: Vec<f64>,
    interactions: usize,
}

/// Serialized form of [`Proposal`].
#[derive(Debug, Clone, Serialize, Deserialize)]
struct ProposalState {
    config: ProposalConfig,
    prior_variance: Vec<f64>,
    mean: Vec<f64>,
    variance: Vec<f64>,
    interactions: usize,
}

impl TryFrom<ProposalState> for Proposal {
    type Error = Error;
    fn try_from(s: ProposalState) -> Result<Self> {
        let mut proposal = Proposal::with_prior(s.config, s.mean, s.prior_variance)?;
        let d = proposal.dim();
        if s.variance.len() != d {
            return Err(Error::LengthMismatch {
                what: "the stored proposal variance",
                expected: d,
                got: s.variance.len(),
            });
        }
        for &v in &s.variance {
            positive("variance", v, "the stored proposal is corrupt; rebuild it from the log")?;
        }
        proposal.variance = s.variance;
        proposal.interactions = s.interactions;
        Ok(proposal)
    }
}

impl From<Proposal> for ProposalState {
    fn from(p: Proposal) -> Self {
        Self {
            config: p.config,
            prior_variance: p.prior_variance,
            mean: p.mean,
            variance: p.variance,
            interactions: p.interactions,
        }
    }
}

impl Proposal {
    /// The prior proposal in `dim` dimensions: mean `config.prior_mean()` and variance
    /// `config.prior_variance()` everywhere (unit cube).
    pub fn new(dim: usize, config: ProposalConfig) -> Result<Self> {
        if dim == 0 {
            return Err(invalid("dim", "the proposal needs at least one dimension"));
        }
        let (m, v) = (config.prior_mean, config.prior_variance);
        Self::with_prior(config, vec![m; dim], vec![v; dim])
    }

    /// A tailored prior: `mean` (length `d`, unit cube, each in `[0, 1]`) and `variance`
    /// (length `d`, unit-cube variances > 0). The config's prior mean and variance are unused.
    pub fn with_prior(config: ProposalConfig, mean: Vec<f64>, variance: Vec<f64>) -> Result<Self> {
        if mean.is_empty() {
            return Err(invalid("dim", "the proposal needs at least one dimension"));
        }
        if variance.len() != mean.len() {
            return Err(Error::LengthMismatch {
                what: "the prior variance",
                expected: mean.len(),
                got: variance.len(),
            });
        }
        if let Some(m) = mean.iter().find(|m| !(m.is_finite() && (0.0..=1.0).contains(*m))) {
            return Err(invalid("prior mean", format!("{m} must lie in the unit cube [0, 1]")));
        }
        for &v in &variance {
            positive("prior variance", v, "it is a unit-cube variance such as 1e4")?;
        }
        Ok(Self { config, prior_variance: variance.clone(), mean, variance, interactions: 0 })
    }

    /// Number of dimensions `d`.
    pub fn dim(&self) -> usize {
        self.mean.len()
    }

    /// The settings.
    pub fn config(&self) -> &ProposalConfig {
        &self.config
    }

    /// `mu_prop` (length `d`, unit cube).
    pub fn mean(&self) -> &[f64] {
        &self.mean
    }

    /// Diagonal of `Sigma_prop` (length `d`, unit-cube variances).
    pub fn variance(&self) -> &[f64] {
        &self.variance
    }

    /// The prior's variances (length `d`, unit cube), the reference for [`Self::narrowed`].
    pub fn prior_variance(&self) -> &[f64] {
        &self.prior_variance
    }

    /// Number of updates applied so far.
    pub fn interactions(&self) -> usize {
        self.interactions
    }

    /// Mean in user units (length `d`): `lower + mean * width`, clamped into the bounds.
    pub fn mean_in(&self, space: &Space) -> Result<Vec<f64>> {
        self.check_space(space)?;
        Ok(space.from_unit(&self.mean))
    }

    /// Standard deviation in user units (length `d`): `sqrt(variance) * width`.
    pub fn sd_in(&self, space: &Space) -> Result<Vec<f64>> {
        self.check_space(space)?;
        Ok(self
            .variance
            .iter()
            .zip(space.parameters())
            .map(|(v, p)| v.sqrt() * p.width())
            .collect())
    }

    /// Which dimensions have shrunk below their prior variance (length `d`).
    pub fn narrowed(&self) -> Vec<bool> {
        self.variance.iter().zip(&self.prior_variance).map(|(v, v0)| v < v0).collect()
    }

    /// The region the acquisition maximizer must stay in (length `d`, `(lo, hi)` in the unit
    /// cube): `mean +- k sd` clipped to `[0, 1]` (`k = config.polish_sd_multiple()`, default 3)
    /// in [narrowed](Self::narrowed) dimensions, the whole `[0, 1]` elsewhere. With `k = 3`
    /// at least 99.7 % of a narrowed marginal's truncated mass lies in the region: if the
    /// region is interior, the two cut tails hold 0.27 % of the normal and the cube at least
    /// 99.73 %; if it touches one bound, one cut tail holds 0.135 % and the cube, which
    /// contains the mean, at least 50 %.
    pub fn region(&self) -> Vec<(f64, f64)> {
        let k = self.config.polish_sd_multiple;
        self.mean
            .iter()
            .zip(&self.variance)
            .zip(self.narrowed())
            .map(|((&m, &v), narrowed)| {
                if narrowed {
                    let half = k * v.sqrt();
                    ((m - half).clamp(0.0, 1.0), (m + half).clamp(0.0, 1.0))
                } else {
                    (0.0, 1.0)
                }
            })
            .collect()
    }

    /// The update of eqs. 8-13 with `x_user` (length `d`, unit cube, in `[0, 1]`) and the
    /// preference mask (length `d`). On error nothing changes.
    pub fn update_unit(&mut self, x_user: &[f64], preferred: &[bool]) -> Result<()> {
        let d = self.dim();
        if x_user.len() != d {
            return Err(Error::LengthMismatch { what: "x_user", expected: d, got: x_user.len() });
        }
        if preferred.len() != d {
            return Err(Error::LengthMismatch {
                what: "the preference mask",
                expected: d,
                got: preferred.len(),
            });
        }
        for (index, &value) in x_user.iter().enumerate() {
            let name = format!("dimension {index}");
            if !value.is_finite() {
                return Err(Error::NonFinite { what: "x_user (unit cube)", index, name, value });
            }
            if !(0.0..=1.0).contains(&value) {
                return Err(Error::OutOfBounds {
                    what: "x_user (unit cube)",
                    index,
                    name,
                    value,
                    lower: 0.0,
                    upper: 1.0,
                });
            }
        }
        let pref_precision = 1.0 / self.config.preference_variance;
        let other_precision = self.config.non_preferred_variance.map_or(0.0, |v| 1.0 / v);
        for i in 0..d {
            // Diagonal of Sigma_pref^-1 (eq. 9); zero precision = no information.
            let likelihood_precision = if preferred[i] { pref_precision } else { other_precision };
            if likelihood_precision > 0.0 {
                let prior_precision = 1.0 / self.variance[i];
                let posterior_variance = 1.0 / (prior_precision + likelihood_precision); // eq. 12
                self.mean[i] = (posterior_variance
                    * (prior_precision * self.mean[i] + likelihood_precision * x_user[i]))
                    .clamp(0.0, 1.0); // eq. 13; a convex combination, clamped against rounding
                self.variance[i] = posterior_variance;
            }
        }
        self.interactions += 1;
        Ok(())
    }

    /// The update from a validated [`Interaction`] (user units), converted to the unit cube
    /// through `space`. On error nothing changes.
    pub fn update(&mut self, space: &Space, interaction: &Interaction) -> Result<()> {
        self.check_space(space)?;
        let unit: Vec<f64> =
            space.to_unit(interaction.x_user()).into_iter().map(|u| u.clamp(0.0, 1.0)).collect();
        self.update_unit(&unit, interaction.preferred())
    }

    fn check_space(&self, space: &Space) -> Result<()> {
        if space.dim() != self.dim() {
            return Err(Error::LengthMismatch {
                what: "the proposal",
                expected: space.dim(),
                got: self.dim(),
            });
        }
        Ok(())
    }

    fn marginals(&self) -> Vec<TruncatedNormal> {
        self.mean
            .iter()
            .zip(&self.variance)
            .map(|(&m, &v)| {
                TruncatedNormal::new(m, v.sqrt(), 0.0, 1.0)
                    .expect("a validated proposal has finite means and positive variances")
            })
            .collect()
    }

    /// `count` exact draws from the truncated proposal, shape `(count, d)` row-major, unit cube.
    pub fn sample_unit(&self, count: usize, rng: &mut Rng) -> Vec<f64> {
        let marginals = self.marginals();
        let mut out = Vec::with_capacity(count * self.dim());
        for _ in 0..count {
            out.extend(marginals.iter().map(|m| m.sample(rng)));
        }
        out
    }

    /// Probability that an untruncated draw lands inside `[0, 1]^d` (the acceptance rate of
    /// rejection sampling).
    pub fn acceptance_rate(&self) -> f64 {
        self.marginals().iter().map(TruncatedNormal::mass).product()
    }

    /// The paper's rejection sampling: draw whole vectors from `N(mean, diag(variance))` until
    /// one lies in `[0, 1]^d`; `count` of them, shape `(count, d)` row-major. Errors with
    /// [`Error::RejectionLimit`] when `max_attempts` vectors in a row fall outside.
    pub fn sample_rejection(
        &self,
        count: usize,
        rng: &mut Rng,
        max_attempts: usize,
    ) -> Result<Vec<f64>> {
        let d = self.dim();
        let sd: Vec<f64> = self.variance.iter().map(|v| v.sqrt()).collect();
        let mut out = Vec::with_capacity(count * d);
        let mut row = vec![0.0; d];
        for _ in 0..count {
            let mut accepted = false;
            for _ in 0..max_attempts {
                for (x, (m, s)) in row.iter_mut().zip(self.mean.iter().zip(&sd)) {
                    *x = m + s * rng.normal();
                }
                if row.iter().all(|x| (0.0..=1.0).contains(x)) {
                    accepted = true;
                    break;
                }
            }
            if !accepted {
                return Err(Error::RejectionLimit {
                    attempts: max_attempts,
                    acceptance: self.acceptance_rate(),
                });
            }
            out.extend_from_slice(&row);
        }
        Ok(out)
    }
}

impl CandidateSampler for Proposal {
    /// Exact draws (see [`Proposal::sample_unit`]).
    ///
    /// # Panics
    /// If `dim` differs from the proposal's dimension (a wiring bug of the caller).
    fn sample(&self, count: usize, dim: usize, rng: &mut Rng) -> Vec<f64> {
        assert_eq!(dim, self.dim(), "the proposal has {} dimensions, asked for {dim}", self.dim());
        self.sample_unit(count, rng)
    }

    /// [`Proposal::region`].
    ///
    /// # Panics
    /// If `dim` differs from the proposal's dimension.
    fn polish_box(&self, dim: usize) -> Vec<(f64, f64)> {
        assert_eq!(dim, self.dim(), "the proposal has {} dimensions, asked for {dim}", self.dim());
        self.region()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::feedback::{Feedback, FeedbackKind};
    use approx::assert_relative_eq;
    use ibo_core::normal;

    fn config() -> ProposalConfig {
        ProposalConfig::default()
    }

    /// Posterior of eqs. 12-13 in one dimension, written in the equivalent gain form
    /// `k = v / (v + s)`, `mean' = m + k (x - m)`, `var' = v s / (v + s)` (product of two
    /// Gaussians), independently of the precision form of the implementation.
    fn gain_form(m: f64, v: f64, x: f64, s: f64) -> (f64, f64) {
        let k = v / (v + s);
        (m + k * (x - m), v * s / (v + s))
    }

    #[test]
    fn update_matches_closed_form() {
        let mut p = Proposal::new(3, config()).unwrap();
        let x = [0.8, 0.1, 0.3];
        p.update_unit(&x, &[true, false, true]).unwrap();
        let (m, v) = gain_form(0.5, 1e4, 0.8, 0.01);
        assert_relative_eq!(p.mean()[0], m, max_relative = 1e-12);
        assert_relative_eq!(p.variance()[0], v, max_relative = 1e-12);
        // Second interaction on top of the first.
        p.update_unit(&[0.7, 0.9, 0.3], &[true, false, false]).unwrap();
        let (m2, v2) = gain_form(m, v, 0.7, 0.01);
        assert_relative_eq!(p.mean()[0], m2, max_relative = 1e-12);
        assert_relative_eq!(p.variance()[0], v2, max_relative = 1e-12);
        assert_eq!(p.interactions(), 2);
    }

    /// With `sigma_0` infinite the non-preferred dimensions are bit-identical (on purpose) and
    /// the preferred variance after k interactions is `1 / (1/v0 + k/s)` (k precisions add).
    #[test]
    fn preferred_shrinks_strictly_and_others_are_untouched() {
        let mut p = Proposal::new(2, config()).unwrap();
        let mut last = p.variance()[0];
        for k in 1..=6 {
            p.update_unit(&[0.9, 0.05], &[true, false]).unwrap();
            assert!(p.variance()[0] < last, "interaction {k} did not shrink");
            last = p.variance()[0];
            assert_relative_eq!(last, 1.0 / (1e-4 + k as f64 / 0.01), max_relative = 1e-12);
            assert_eq!(p.mean()[1].to_bits(), 0.5f64.to_bits());
            assert_eq!(p.variance()[1].to_bits(), 1e4f64.to_bits());
        }
        assert_eq!(p.narrowed(), vec![true, false]);
    }

    proptest::proptest! {
        /// Invariants of the product of two Gaussians (eqs. 12-13): the posterior variance is
        /// below both the prior's and `sigma_pref`, and the posterior mean lies between the
        /// prior mean and `x_user`, for any prior and `sigma_pref`.
        #[test]
        fn posterior_is_between_prior_and_preference(
            m in 0.0f64..=1.0,
            log_v in -6.0f64..6.0,
            x in 0.0f64..=1.0,
            log_s in -6.0f64..1.0,
        ) {
            let (v, s) = (10f64.powf(log_v), 10f64.powf(log_s));
            let cfg = ProposalConfig::builder().preference_variance(s).build().unwrap();
            let mut p = Proposal::with_prior(cfg, vec![m], vec![v]).unwrap();
            p.update_unit(&[x], &[true]).unwrap();
            let (pm, pv) = (p.mean()[0], p.variance()[0]);
            proptest::prop_assert!(pv < v && pv < s * (1.0 + 1e-12));
            proptest::prop_assert!(pm >= m.min(x) - 1e-12 && pm <= m.max(x) + 1e-12);
            let (gm, gv) = gain_form(m, v, x, s);
            proptest::prop_assert!((pm - gm).abs() < 1e-12 && (pv / gv - 1.0).abs() < 1e-12);
        }
    }

    /// With a finite `sigma_0 = 1e8` the non-preferred mean moves by
    /// `v / (v + sigma_0) |x - m| <= 1e4 / (1e4 + 1e8) * 0.5 < 5e-5` and the variance by
    /// the same relative amount.
    #[test]
    fn finite_sigma_0_barely_moves_non_preferred() {
        let cfg = ProposalConfig::builder().non_preferred_variance(Some(1e8)).build().unwrap();
        let mut p = Proposal::new(1, cfg).unwrap();
        p.update_unit(&[1.0], &[false]).unwrap();
        let (m, v) = gain_form(0.5, 1e4, 1.0, 1e8);
        assert_relative_eq!(p.mean()[0], m, max_relative = 1e-12);
        assert_relative_eq!(p.variance()[0], v, max_relative = 1e-12);
        assert!((p.mean()[0] - 0.5).abs() < 5e-5);
        assert!((p.variance()[0] / 1e4 - 1.0).abs() < 1.01e-4);
    }

    #[test]
    fn config_validation() {
        for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            assert!(ProposalConfig::builder().preference_variance(bad).build().is_err());
            assert!(ProposalConfig::builder().prior_variance(bad).build().is_err());
            assert!(ProposalConfig::builder().polish_sd_multiple(bad).build().is_err());
            assert!(ProposalConfig::builder().non_preferred_variance(Some(bad)).build().is_err());
        }
        assert!(ProposalConfig::builder().non_preferred_variance(Some(0.005)).build().is_err());
        assert!(ProposalConfig::builder().prior_mean(1.5).build().is_err());
        let err = ProposalConfig::builder().preference_variance(-0.1).build().unwrap_err();
        assert!(err.to_string().contains("preference_variance"), "{err}");
        // Deserialization goes through the same checks.
        assert!(serde_json::from_str::<ProposalConfig>(r#"{"preference_variance":0}"#).is_err());
        let c: ProposalConfig = serde_json::from_str("{}").unwrap();
        assert_eq!(c, ProposalConfig::default());
    }

    #[test]
    fn invalid_updates_change_nothing() {
        let mut p = Proposal::new(2, config()).unwrap();
        let before = p.clone();
        assert!(p.update_unit(&[0.5], &[true, true]).is_err());
        assert!(p.update_unit(&[0.5, 0.5], &[true]).is_err());
        assert!(p.update_unit(&[0.5, f64::NAN], &[true, true]).is_err());
        assert!(p.update_unit(&[0.5, 1.2], &[true, true]).is_err());
        let space3 = Space::from_bounds(&[(0.0, 1.0); 3]).unwrap();
        let fb = Feedback::Preference { preferred: vec![true; 3] };
        let i = fb.validate(&space3, &[0.5; 3], &[FeedbackKind::Preference]).unwrap().unwrap();
        assert!(p.update(&space3, &i).is_err());
        assert_eq!(p, before);
    }

    /// Feedback in user units lands in the cube: x = 7.5 in [5, 10] is 0.5; an sd of 0.1 of
    /// the range in the cube is 0.5 user units for width 5.
    #[test]
    fn update_from_interaction_converts_units() {
        let space = Space::from_bounds(&[(5.0, 10.0), (-1.0, 1.0)]).unwrap();
        let cfg = ProposalConfig::builder().prior_mean(0.2).build().unwrap();
        let mut p = Proposal::new(2, cfg).unwrap();
        let fb = Feedback::Mixture { x_user: vec![7.5, 0.0], preferred: vec![true, false] };
        let i = fb.validate(&space, &[6.0, 0.0], &[FeedbackKind::Mixture]).unwrap().unwrap();
        p.update(&space, &i).unwrap();
        let (m, v) = gain_form(0.2, 1e4, 0.5, 0.01);
        assert_relative_eq!(p.mean()[0], m, max_relative = 1e-12);
        assert_relative_eq!(p.mean_in(&space).unwrap()[0], 5.0 + 5.0 * m, max_relative = 1e-12);
        assert_relative_eq!(p.sd_in(&space).unwrap()[0], 5.0 * v.sqrt(), max_relative = 1e-12);
    }

    /// Polish region: mean +- 3 sd clipped in narrowed dimensions, [0, 1] elsewhere.
    #[test]
    fn polish_box_keeps_preferred_dimensions_inside_the_region() {
        let mut p = Proposal::new(3, config()).unwrap();
        assert_eq!(p.polish_box(3), vec![(0.0, 1.0); 3]);
        p.update_unit(&[0.95, 0.4, 0.4], &[true, true, false]).unwrap();
        let region = p.polish_box(3);
        let (m0, s0) = (p.mean()[0], p.variance()[0].sqrt());
        assert_relative_eq!(region[0].0, m0 - 3.0 * s0, max_relative = 1e-12);
        assert!((region[0].1 - 1.0).abs() < 1e-15, "clipped to the cube");
        let (m1, s1) = (p.mean()[1], p.variance()[1].sqrt());
        assert_relative_eq!(region[1].0, m1 - 3.0 * s1, max_relative = 1e-12);
        assert_relative_eq!(region[1].1, m1 + 3.0 * s1, max_relative = 1e-12);
        assert_eq!(region[2], (0.0, 1.0));
    }

    #[test]
    fn serde_round_trip_validates() {
        let mut p = Proposal::new(2, config()).unwrap();
        p.update_unit(&[0.3, 0.6], &[true, false]).unwrap();
        let json = serde_json::to_string(&p).unwrap();
        let back: Proposal = serde_json::from_str(&json).unwrap();
        assert_eq!(back, p);
        let mut value: serde_json::Value = serde_json::from_str(&json).unwrap();
        value["variance"] = serde_json::json!([1.0, -1.0]);
        assert!(serde_json::from_value::<Proposal>(value).is_err());
    }

    #[test]
    fn rejection_gives_up_with_an_error() {
        // 20 dimensions, mean on the upper bound, sd 1: acceptance (Phi(0) - Phi(-1))^20 ~ 4e-10.
        let p = Proposal::with_prior(config(), vec![1.0; 20], vec![1.0; 20]).unwrap();
        let err = p.sample_rejection(1, &mut Rng::seed_from_u64(0), 1000).unwrap_err();
        assert!(matches!(err, Error::RejectionLimit { attempts: 1000, .. }));
        assert!(err.to_string().contains("exact truncated-normal sampler"));
        // The exact sampler still works there.
        let xs = p.sample_unit(10, &mut Rng::seed_from_u64(0));
        assert!(xs.iter().all(|x| (0.0..=1.0).contains(x)));
    }

    /// Closed-form moments of N(m, v) restricted to [0, 1] (see `truncated::tests`).
    fn truncated_moments(m: f64, v: f64) -> (f64, f64) {
        let s = v.sqrt();
        let (a, b) = (-m / s, (1.0 - m) / s);
        let z = normal::cdf(b) - normal::cdf(a);
        let (pa, pb) = (normal::pdf(a), normal::pdf(b));
        let e = (pa - pb) / z;
        (m + s * e, v * (1.0 + (a * pa - b * pb) / z - e * e))
    }

    /// Two-sample Kolmogorov-Smirnov statistic `sup |F1 - F2|`.
    fn ks_statistic(mut x: Vec<f64>, mut y: Vec<f64>) -> f64 {
        x.sort_by(f64::total_cmp);
        y.sort_by(f64::total_cmp);
        let (n, m) = (x.len() as f64, y.len() as f64);
        let (mut i, mut j, mut d) = (0, 0, 0.0f64);
        while i < x.len() && j < y.len() {
            let t = x[i].min(y[j]);
            while i < x.len() && x[i] <= t {
                i += 1;
            }
            while j < y.len() && y[j] <= t {
                j += 1;
            }
            d = d.max((i as f64 / n - j as f64 / m).abs());
        }
        d
    }

    fn column(rows: &[f64], dim: usize, i: usize) -> Vec<f64> {
        rows.chunks(dim).map(|r| r[i]).collect()
    }

    /// The exact sampler and the paper's rejection sampling give the same distribution, per
    /// dimension, by the two-sample Kolmogorov-Smirnov test at level 0.001: with n = m = 4000
    /// the critical value is `c(0.001) sqrt((n + m) / (n m))` with
    /// `c(alpha) = sqrt(-ln(alpha / 2) / 2) = 1.9495`, i.e. `D_crit = 0.0436`. Settings:
    /// the prior (near uniform), a medium one, a narrow one near the upper bound (mean 0.98,
    /// sd 0.01), one centred on the upper bound (sd 0.02) and one on the lower bound; then a
    /// proposal narrowed by three real updates. Also each exact marginal's mean and variance
    /// against the closed form within 5 standard errors.
    #[test]
    fn exact_and_rejection_sampling_agree() {
        let n = 4000;
        let d_crit = 1.9495 * (2.0 / n as f64).sqrt();
        let settled = {
            let mut p = Proposal::new(2, config()).unwrap();
            for _ in 0..3 {
                p.update_unit(&[0.93, 0.2], &[true, false]).unwrap();
            }
            p
        };
        let proposals = [
            Proposal::with_prior(
                config(),
                vec![0.5, 0.3, 0.98, 1.0, 0.0],
                vec![1e4, 0.01, 1e-4, 4e-4, 0.0025],
            )
            .unwrap(),
            settled,
        ];
        for (k, p) in proposals.iter().enumerate() {
            let d = p.dim();
            let exact = p.sample_unit(n, &mut Rng::stream(7, k as u64));
            let rejected = p.sample_rejection(n, &mut Rng::stream(8, k as u64), 10_000).unwrap();
            for i in 0..d {
                let (xe, xr) = (column(&exact, d, i), column(&rejected, d, i));
                assert!(xe.iter().all(|x| (0.0..=1.0).contains(x)));
                let stat = ks_statistic(xe.clone(), xr);
                assert!(stat < d_crit, "proposal {k} dim {i}: KS {stat} >= {d_crit}");
                let (em, ev) = truncated_moments(p.mean()[i], p.variance()[i]);
                let nf = n as f64;
                let m = xe.iter().sum::<f64>() / nf;
                let v = xe.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (nf - 1.0);
                assert!((m - em).abs() < 5.0 * (ev / nf).sqrt(), "{k}/{i}: mean {m} vs {em}");
                assert!((v - ev).abs() < 5.0 * ev * (2.0 / nf).sqrt(), "{k}/{i}: var {v} vs {ev}");
            }
        }
    }

    /// The KS statistic itself: identical samples give 0, disjoint samples give 1.
    #[test]
    fn ks_statistic_extremes() {
        assert!(ks_statistic(vec![0.1, 0.2, 0.3], vec![0.1, 0.2, 0.3]) < 1e-15);
        assert!((ks_statistic(vec![0.1, 0.2], vec![0.5, 0.6]) - 1.0).abs() < 1e-15);
    }

    /// The sampler as the optimizer sees it: row-major `(count, d)`, inside the cube.
    #[test]
    fn candidate_sampler_shape() {
        let p = Proposal::new(3, config()).unwrap();
        let xs = CandidateSampler::sample(&p, 50, 3, &mut Rng::seed_from_u64(1));
        assert_eq!(xs.len(), 150);
        assert!(xs.iter().all(|x| (0.0..=1.0).contains(x)));
    }
}
