//! Exact sampling of a normal distribution restricted to an interval.
//!
//! The paper draws the PEI proposal by rejection sampling inside the bounds. That loops for a
//! very long time once the proposal has shrunk onto a region with little mass inside the box,
//! so the proposal uses this exact sampler instead; the statistical tests of
//! [`crate::proposal`] show that both give the same distribution.
//!
//! A draw standardizes the interval to `[a, b] = [(lower - mean) / sd, (upper - mean) / sd]`
//! and picks one of four plans, chosen so that no subtraction cancels:
//!
//! * **flat**: when `(b - a) * max(|a|, |b|) < 1e-8` the log-density varies by less than
//!   `1e-8` across the interval (`|z1^2 - z2^2| / 2 <= (b - a) max(|a|, |b|)`), so a uniform draw
//!   in the interval is the truncated normal to that relative accuracy;
//! * **one-sided tail** (`a >= 0`, or `b <= 0` by mirror symmetry): inverse distribution
//!   function in the upper-tail form `t = sf^-1(sf(a) - u (sf(a) - sf(b)))`, which keeps full
//!   relative accuracy because `sf` does not cancel in the upper tail;
//! * **far tail** (`a >= 30`, where `sf(a) < 5e-198` and, from `a = 37.5`, `sf` is subnormal or
//!   zero): exact rejection from the exponential density `a exp(-a t)` truncated to `[0, b - a]`
//!   (the tail proposal of Robert 1995, "Simulation of truncated normal variables", with the
//!   rate at the interval's start). The acceptance ratio is `exp(-t^2 / 2)` and the acceptance
//!   probability is at least `exp(-1 / a^2) > 0.998`; after [`MAX_TAIL_ATTEMPTS`] rejections
//!   (probability below `1e-170`) the last exponential draw is returned, so a draw never loops
//!   forever;
//! * **straddling the mean** (`a < 0 < b`): first the side, with probability proportional to
//!   its mass `1/2 - Phi(a)` or `1/2 - sf(b)`, then a one-sided tail draw on that side.

use crate::error::{invalid, Result};
use ibo_core::normal;
use ibo_core::Rng;

/// Below this value of `(b - a) * max(|a|, |b|)` (standardized units) the density is flat to
/// this relative accuracy and the draw is uniform in the interval.
pub const FLAT_DENSITY: f64 = 1e-8;
/// From this standardized distance of the interval's near end from the mean, the tail is drawn
/// by exponential rejection instead of the inverse distribution function.
pub const FAR_TAIL: f64 = 30.0;
/// Rejections after which the far-tail draw returns its last exponential proposal.
pub const MAX_TAIL_ATTEMPTS: usize = 64;

/// Mass `Phi(b) - Phi(a)` of the standard normal in `[a, b]`, computed without cancellation
/// (upper-tail form when `a >= 0`, lower-tail form when `b <= 0`). May underflow to 0 far in a
/// tail; the samplers do not need it there.
pub fn interval_mass(a: f64, b: f64) -> f64 {
    if a >= 0.0 {
        normal::sf(a) - normal::sf(b)
    } else if b <= 0.0 {
        normal::cdf(b) - normal::cdf(a)
    } else {
        (0.5 - normal::cdf(a)) + (0.5 - normal::sf(b))
    }
}

/// A one-sided standardized interval `[a, a + width]` with `a >= 0`; draws the offset `t` from
/// its start.
#[derive(Debug, Clone, Copy)]
struct Tail {
    start: f64,
    width: f64,
    /// `sf(start)`; unused in the far tail.
    sf_start: f64,
    /// `sf(start + width)`; unused in the far tail.
    sf_end: f64,
}

impl Tail {
    fn new(start: f64, width: f64) -> Self {
        debug_assert!(start >= 0.0 && width > 0.0);
        if start >= FAR_TAIL {
            Self { start, width, sf_start: 0.0, sf_end: 0.0 }
        } else {
            Self { start, width, sf_start: normal::sf(start), sf_end: normal::sf(start + width) }
        }
    }

    /// Offset `t` in `[0, width]` of a draw from the standard normal restricted to the interval.
    fn offset(&self, rng: &mut Rng) -> f64 {
        if self.start >= FAR_TAIL {
            return self.far_offset(rng);
        }
        let p = self.sf_start - rng.uniform() * (self.sf_start - self.sf_end);
        // sf(z) = p  <=>  z = -quantile(p); p <= 1/2, where the quantile is accurate.
        (-normal::quantile(p) - self.start).clamp(0.0, self.width)
    }

    /// Exact rejection from the truncated exponential proposal with rate `start`.
    fn far_offset(&self, rng: &mut Rng) -> f64 {
        let rate = self.start;
        // Mass of Exp(rate) in [0, width], 1 - exp(-rate width), without cancellation.
        let mass = -(-rate * self.width).exp_m1();
        let mut t = 0.0;
        for _ in 0..MAX_TAIL_ATTEMPTS {
            t = (-(-rng.uniform() * mass).ln_1p() / rate).clamp(0.0, self.width);
            if rng.uniform() <= (-0.5 * t * t).exp() {
                return t;
            }
        }
        t
    }
}

#[derive(Debug, Clone, Copy)]
enum Plan {
    Flat,
    /// Interval above the mean: `x = lower + sd * t`.
    Above(Tail),
    /// Interval below the mean: `x = upper - sd * t`.
    Below(Tail),
    /// Mean inside: `x = mean - sd * t` with probability `p_below`, else `x = mean + sd * t`.
    Straddle {
        below: Tail,
        above: Tail,
        p_below: f64,
    },
}

/// The normal distribution `N(mean, sd^2)` restricted to `[lower, upper]`, in whatever units
/// the caller uses (the proposal uses unit-cube coordinates).
///
/// ```
/// use ibo_core::Rng;
/// use ibo_interactive::truncated::TruncatedNormal;
/// // Far in the tail: rejection sampling would need about 1e200 tries.
/// let tn = TruncatedNormal::new(-3.0, 0.1, 0.0, 1.0).unwrap();
/// let x = tn.sample(&mut Rng::seed_from_u64(1));
/// assert!((0.0..0.01).contains(&x));
/// ```
#[derive(Debug, Clone, Copy)]
pub struct TruncatedNormal {
    mean: f64,
    sd: f64,
    lower: f64,
    upper: f64,
    plan: Plan,
}

impl TruncatedNormal {
    /// Validates and prepares the distribution: `mean` finite, `sd > 0` finite, finite
    /// `lower < upper`.
    pub fn new(mean: f64, sd: f64, lower: f64, upper: f64) -> Result<Self> {
        if !mean.is_finite() {
            return Err(invalid("mean", format!("{mean} is not finite; give a finite mean")));
        }
        if !(sd.is_finite() && sd > 0.0) {
            return Err(invalid(
                "sd",
                format!("{sd}: the standard deviation must be finite and > 0"),
            ));
        }
        if !(lower.is_finite() && upper.is_finite() && lower < upper) {
            return Err(invalid(
                "bounds",
                format!("[{lower}, {upper}]: give finite bounds with lower < upper"),
            ));
        }
        let a = (lower - mean) / sd;
        let b = (upper - mean) / sd;
        let plan = if !(a.is_finite() && b.is_finite() && a < b)
            || (b - a) * a.abs().max(b.abs()) < FLAT_DENSITY
        {
            // Non-finite a, b only when sd is subnormal; a uniform draw is then as good as any.
            Plan::Flat
        } else if a >= 0.0 {
            Plan::Above(Tail::new(a, b - a))
        } else if b <= 0.0 {
            Plan::Below(Tail::new(-b, b - a))
        } else {
            let mass_below = 0.5 - normal::cdf(a);
            let mass_above = 0.5 - normal::sf(b);
            Plan::Straddle {
                below: Tail::new(0.0, -a),
                above: Tail::new(0.0, b),
                p_below: mass_below / (mass_below + mass_above),
            }
        };
        Ok(Self { mean, sd, lower, upper, plan })
    }

    /// One draw in `[lower, upper]`.
    pub fn sample(&self, rng: &mut Rng) -> f64 {
        let x = match self.plan {
            Plan::Flat => self.lower + (self.upper - self.lower) * rng.uniform(),
            Plan::Above(tail) => self.lower + self.sd * tail.offset(rng),
            Plan::Below(tail) => self.upper - self.sd * tail.offset(rng),
            Plan::Straddle { below, above, p_below } => {
                if rng.uniform() < p_below {
                    self.mean - self.sd * below.offset(rng)
                } else {
                    self.mean + self.sd * above.offset(rng)
                }
            }
        };
        x.clamp(self.lower, self.upper)
    }

    /// Probability that the untruncated normal falls in `[lower, upper]` (the acceptance rate of
    /// rejection sampling). May underflow to 0 far in a tail.
    pub fn mass(&self) -> f64 {
        interval_mass((self.lower - self.mean) / self.sd, (self.upper - self.mean) / self.sd)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Mean and variance of the standard normal restricted to `[a, b]`, from the closed form
    /// (Johnson, Kotz and Balakrishnan, "Continuous Univariate Distributions" vol. 1, 13.10):
    /// with `Z = Phi(b) - Phi(a)`, `E = (phi(a) - phi(b)) / Z` and
    /// `Var = 1 + (a phi(a) - b phi(b)) / Z - E^2`.
    fn standard_moments(a: f64, b: f64) -> (f64, f64) {
        let z = interval_mass(a, b);
        let (pa, pb) = (normal::pdf(a), normal::pdf(b));
        let mean = (pa - pb) / z;
        (mean, 1.0 + (a * pa - b * pb) / z - mean * mean)
    }

    fn draws(tn: &TruncatedNormal, n: usize, seed: u64) -> Vec<f64> {
        let mut rng = Rng::seed_from_u64(seed);
        (0..n).map(|_| tn.sample(&mut rng)).collect()
    }

    fn mean_var(xs: &[f64]) -> (f64, f64) {
        let n = xs.len() as f64;
        let m = xs.iter().sum::<f64>() / n;
        (m, xs.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0))
    }

    /// Every plan (straddle, upper and lower tail by inverse cdf, far tail by exponential
    /// rejection at a = 32 where the closed form is still representable) against the closed
    /// form above: sample mean within 5 standard errors, sample variance within 5 standard
    /// errors `sigma^2 sqrt(2 / n)` (a truncated normal has kurtosis <= 3, so this bounds the
    /// true standard error).
    #[test]
    fn moments_match_closed_form_in_every_plan() {
        let n = 20_000;
        for (i, &(a, b)) in [
            (-1.0, 2.0),
            (-0.2, 0.1),
            (0.5, 3.0),
            (3.0, 5.0),
            (-5.0, -3.0),
            (8.0, 9.0),
            (32.0, 33.0),
        ]
        .iter()
        .enumerate()
        {
            let tn = TruncatedNormal::new(0.0, 1.0, a, b).unwrap();
            let xs = draws(&tn, n, 10 + i as u64);
            assert!(xs.iter().all(|x| (a..=b).contains(x)));
            let (m, v) = mean_var(&xs);
            let (em, ev) = standard_moments(a, b);
            let nf = n as f64;
            assert!((m - em).abs() < 5.0 * (ev / nf).sqrt(), "[{a}, {b}]: mean {m} vs {em}");
            assert!((v - ev).abs() < 5.0 * ev * (2.0 / nf).sqrt(), "[{a}, {b}]: var {v} vs {ev}");
        }
    }

    /// The exponential-rejection algorithm is exact for any start > 0, not only beyond
    /// `FAR_TAIL`; at a = 0.5, where its acceptance step matters (acceptance about 0.56), it must
    /// reproduce the closed-form moments of [0.5, 3.5] (same tolerances as above).
    #[test]
    fn exponential_rejection_is_exact_near_the_mean() {
        let (a, w) = (0.5, 3.0);
        let tail = Tail { start: a, width: w, sf_start: 0.0, sf_end: 0.0 };
        let mut rng = Rng::seed_from_u64(21);
        let n = 20_000;
        let xs: Vec<f64> = (0..n).map(|_| a + tail.far_offset(&mut rng)).collect();
        let (m, v) = mean_var(&xs);
        let (em, ev) = standard_moments(a, a + w);
        let nf = n as f64;
        assert!((m - em).abs() < 5.0 * (ev / nf).sqrt(), "mean {m} vs {em}");
        assert!((v - ev).abs() < 5.0 * ev * (2.0 / nf).sqrt(), "var {v} vs {ev}");
    }

    /// Far beyond underflow (a = 1000): phi and Phi are 0 in double precision, yet the draw is
    /// exact. The offset t = z - a is then close to Exp(a): E[t] = 1/a - 2/a^3 + O(a^-5)
    /// (asymptotic expansion of the Mills ratio), sd(t) ~ 1/a.
    #[test]
    fn far_tail_beyond_underflow() {
        let a = 1000.0;
        let tn = TruncatedNormal::new(0.0, 1.0, a, a + 1.0).unwrap();
        assert!(tn.mass() < f64::MIN_POSITIVE);
        let n = 20_000;
        let xs = draws(&tn, n, 3);
        let mean_scaled = xs.iter().map(|x| (x - a) * a).sum::<f64>() / n as f64;
        assert!((mean_scaled - 1.0).abs() < 5.0 / (n as f64).sqrt(), "{mean_scaled}");
        // Same below the mean, through the mirror plan, and with a user-scale mean and sd.
        let below = TruncatedNormal::new(3.0, 0.001, 0.0, 1.0).unwrap();
        let xs = draws(&below, 1000, 4);
        assert!(xs.iter().all(|&x| (0.999..=1.0).contains(&x)));
    }

    /// An interval of width 1e-12 at z = 2: the flat plan, uniform in the interval (mean at the
    /// midpoint within 5 standard errors width / sqrt(12 n)).
    #[test]
    fn narrow_interval_is_flat() {
        let (a, w) = (2.0, 1e-12);
        let tn = TruncatedNormal::new(0.0, 1.0, a, a + w).unwrap();
        let n = 10_000;
        let xs = draws(&tn, n, 5);
        assert!(xs.iter().all(|&x| (a..=a + w).contains(&x)));
        let m = xs.iter().map(|x| x - a).sum::<f64>() / n as f64;
        assert!((m - w / 2.0).abs() < 5.0 * w / (12.0 * n as f64).sqrt());
    }

    #[test]
    fn rejects_invalid_parameters() {
        assert!(TruncatedNormal::new(f64::NAN, 1.0, 0.0, 1.0).is_err());
        assert!(TruncatedNormal::new(0.0, 0.0, 0.0, 1.0).is_err());
        assert!(TruncatedNormal::new(0.0, f64::INFINITY, 0.0, 1.0).is_err());
        assert!(TruncatedNormal::new(0.0, 1.0, 1.0, 1.0).is_err());
        assert!(TruncatedNormal::new(0.0, 1.0, 0.0, f64::INFINITY).is_err());
    }

    proptest::proptest! {
        /// Whatever the mean and spread, a draw terminates and lies in the bounds.
        #[test]
        fn draws_stay_in_bounds(
            mean in -1e6f64..1e6,
            log_sd in -12f64..6.0,
            seed in 0u64..1000,
        ) {
            let tn = TruncatedNormal::new(mean, 10f64.powf(log_sd), 0.0, 1.0).unwrap();
            let mut rng = Rng::seed_from_u64(seed);
            for _ in 0..20 {
                let x = tn.sample(&mut rng);
                proptest::prop_assert!((0.0..=1.0).contains(&x));
            }
        }
    }
}
