//! Acquisition functions as pure functions of a posterior (mean, standard deviation) and the
//! incumbent. All are for MAXIMIZATION, exactly as Feith and Rueckert write them (eqs. 5-7):
//! with `v = mu - f(x*) - kappa` and `z = v / sigma`,
//! EI = `v Phi(z) + sigma phi(z)`, PI = `Phi(z)`, UCB = `mu + lambda sigma`.
//! log-EI is `log(EI)` computed without forming EI, so it stays finite and accurate far in the
//! tail where EI underflows.

use crate::error::{Error, Result};
use crate::normal::{cdf, erfcx, pdf, LN_SQRT_2PI};
use serde::{Deserialize, Serialize};

/// Standard deviations below this are treated as this (a deterministic prediction).
pub const MIN_STD: f64 = 1e-12;

/// Which acquisition function, with its parameter.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum Acquisition {
    /// Expected improvement with margin `kappa >= 0` (eq. 5).
    Ei {
        /// Margin over the incumbent, standardized units.
        kappa: f64,
    },
    /// Logarithm of expected improvement (same maximizer as EI, well-behaved numerically).
    LogEi {
        /// Margin over the incumbent, standardized units.
        kappa: f64,
    },
    /// Probability of improvement with margin `kappa` (eq. 6).
    Pi {
        /// Margin over the incumbent, standardized units.
        kappa: f64,
    },
    /// Upper confidence bound with weight `lambda >= 0` (eq. 7).
    Ucb {
        /// Weight of the posterior standard deviation.
        lambda: f64,
    },
}

impl Default for Acquisition {
    fn default() -> Self {
        Acquisition::LogEi { kappa: 0.0 }
    }
}

impl Acquisition {
    /// Names accepted by [`Acquisition::from_name`].
    pub const NAMES: &'static str = "ei, log-ei, pi, ucb";

    /// Builds from a name and the two parameters (kappa for EI/log-EI/PI, lambda for UCB).
    pub fn from_name(name: &str, kappa: f64, lambda: f64) -> Result<Self> {
        let a = match name.to_ascii_lowercase().replace('_', "-").as_str() {
            "ei" => Acquisition::Ei { kappa },
            "log-ei" | "logei" => Acquisition::LogEi { kappa },
            "pi" => Acquisition::Pi { kappa },
            "ucb" => Acquisition::Ucb { lambda },
            _ => {
                return Err(Error::Unknown {
                    kind: "acquisition function",
                    name: name.into(),
                    allowed: Self::NAMES.into(),
                })
            }
        };
        a.validate()?;
        Ok(a)
    }

    /// Checks the parameter: finite and non-negative.
    pub fn validate(&self) -> Result<()> {
        let (name, v) = match *self {
            Acquisition::Ei { kappa }
            | Acquisition::LogEi { kappa }
            | Acquisition::Pi { kappa } => ("kappa", kappa),
            Acquisition::Ucb { lambda } => ("lambda", lambda),
        };
        if v.is_finite() && v >= 0.0 {
            Ok(())
        } else {
            Err(crate::error::invalid(name, format!("must be a finite number >= 0, got {v}")))
        }
    }

    /// Value at a posterior `(mean, std)` given the incumbent `best`.
    pub fn value(&self, mean: f64, std: f64, best: f64) -> f64 {
        match *self {
            Acquisition::Ei { kappa } => expected_improvement(mean, std, best, kappa),
            Acquisition::LogEi { kappa } => log_expected_improvement(mean, std, best, kappa),
            Acquisition::Pi { kappa } => probability_of_improvement(mean, std, best, kappa),
            Acquisition::Ucb { lambda } => upper_confidence_bound(mean, std, lambda),
        }
    }

    /// Value and partial derivatives `(d/d mean, d/d std)`.
    pub fn value_and_gradient(&self, mean: f64, std: f64, best: f64) -> (f64, f64, f64) {
        let s = std.max(MIN_STD);
        match *self {
            Acquisition::Ei { kappa } => {
                let z = (mean - best - kappa) / s;
                let (phi, cap_phi) = (pdf(z), cdf(z));
                (s * (phi + z * cap_phi), cap_phi, phi)
            }
            Acquisition::LogEi { kappa } => {
                let z = (mean - best - kappa) / s;
                let (log_h, dlog_h) = log_h_and_derivative(z);
                (s.ln() + log_h, dlog_h / s, 1.0 / s - z * dlog_h / s)
            }
            Acquisition::Pi { kappa } => {
                let z = (mean - best - kappa) / s;
                let phi = pdf(z);
                (cdf(z), phi / s, -z * phi / s)
            }
            Acquisition::Ucb { lambda } => (mean + lambda * s, 1.0, lambda),
        }
    }

    /// The acquisition that is maximized by gradient polishing: EI is polished through its
    /// logarithm (same maximizer, no vanishing gradients far from the incumbent).
    pub fn for_polishing(&self) -> Acquisition {
        match *self {
            Acquisition::Ei { kappa } => Acquisition::LogEi { kappa },
            other => other,
        }
    }
}

/// Expected improvement `v Phi(z) + sigma phi(z)` (eq. 5), `v = mean - best - kappa`.
pub fn expected_improvement(mean: f64, std: f64, best: f64, kappa: f64) -> f64 {
    let s = std.max(MIN_STD);
    let z = (mean - best - kappa) / s;
    (s * (pdf(z) + z * cdf(z))).max(0.0)
}

/// Probability of improvement `Phi(z)` (eq. 6).
pub fn probability_of_improvement(mean: f64, std: f64, best: f64, kappa: f64) -> f64 {
    cdf((mean - best - kappa) / std.max(MIN_STD))
}

/// Upper confidence bound `mean + lambda std` (eq. 7).
pub fn upper_confidence_bound(mean: f64, std: f64, lambda: f64) -> f64 {
    mean + lambda * std
}

/// `log EI = log sigma + log h(z)`, `h(z) = phi(z) + z Phi(z)`.
pub fn log_expected_improvement(mean: f64, std: f64, best: f64, kappa: f64) -> f64 {
    let s = std.max(MIN_STD);
    s.ln() + log_h_and_derivative((mean - best - kappa) / s).0
}

/// `(log h(z), d log h / dz)` with `h(z) = phi(z) + z Phi(z)` and `h' = Phi`.
///
/// For `z > -1` directly. Below, with `t = -z` and Mills' ratio `R(t) = Phi(-t)/phi(t) =
/// sqrt(pi/2) erfcx(t/sqrt2)`, `h = phi(z) (1 - t R(t))`; the bracket is formed
/// directly for `t <= 10`, beyond by its asymptotic series `t^-2 sum_k (-1)^k (2k+1)!! t^-2k`.
pub fn log_h_and_derivative(z: f64) -> (f64, f64) {
    if z > -1.0 {
        let cap_phi = cdf(z);
        let h = pdf(z) + z * cap_phi;
        return (h.ln(), cap_phi / h);
    }
    let t = -z;
    let mills = mills_ratio(t);
    let bracket = if t <= SERIES_FROM { 1.0 - t * mills } else { bracket_series(t) };
    let log_h = -0.5 * z * z - LN_SQRT_2PI + bracket.ln();
    (log_h, mills / bracket)
}

/// Beyond this `t` the bracket `1 - t R(t)` is summed from its series: below, forming it
/// directly loses at most `t^2` times erfcx's ~1e-15 relative error (~1e-13 at t = 10).
const SERIES_FROM: f64 = 10.0;

/// Mills' ratio `R(t) = Phi(-t) / phi(t) = sqrt(pi/2) erfcx(t / sqrt 2)` for `t >= 0`.
fn mills_ratio(t: f64) -> f64 {
    (std::f64::consts::PI / 2.0).sqrt() * erfcx(t * std::f64::consts::FRAC_1_SQRT_2)
}

/// Asymptotic series `1 - t R(t) = u sum_k (-1)^k (2k+1)!! u^k`, `u = t^-2`, summed until the
/// terms fall below 1e-17 of the sum (at `t >= 10` the smallest term is ~1e-21, so the
/// truncation error is negligible).
fn bracket_series(t: f64) -> f64 {
    let u = 1.0 / (t * t);
    let (mut sum, mut term) = (1.0, 1.0);
    for k in 1..80 {
        term *= -((2 * k + 1) as f64) * u;
        sum += term;
        if term.abs() < 1e-17 * sum.abs() {
            break;
        }
    }
    u * sum
}

#[cfg(test)]
mod tests {
    use super::*;

    /// EI at mean -0.5, variance 1, incumbent 0 is 0.19780 (BoTorch's analytic acquisition
    /// tests; closed form phi(-0.5) - 0.5 Phi(-0.5) = 0.3520653 - 0.1542687).
    #[test]
    fn ei_reference_value() {
        let ei = expected_improvement(-0.5, 1.0, 0.0, 0.0);
        assert!((ei - 0.19780).abs() < 1e-5, "{ei}");
        assert!((log_expected_improvement(-0.5, 1.0, 0.0, 0.0) - ei.ln()).abs() < 1e-14);
    }

    /// Zero std: EI = max(v, 0), PI = 1 when v > 0.
    #[test]
    fn deterministic_limits() {
        assert!((expected_improvement(2.0, 0.0, 1.0, 0.0) - 1.0).abs() < 1e-12);
        assert!(expected_improvement(0.0, 0.0, 1.0, 0.0).abs() < 1e-300);
        assert!((probability_of_improvement(2.0, 0.0, 1.0, 0.0) - 1.0).abs() < 1e-15);
    }

    /// log-EI's branches agree where they switch: at z = -1 the direct form and the Mills-ratio
    /// form, at t = 10 the direct bracket and its asymptotic series.
    #[test]
    fn log_ei_branches_agree_at_switches() {
        let z: f64 = -1.0;
        let direct = (pdf(z) + z * cdf(z)).ln();
        let mills_form = -0.5 * z * z - LN_SQRT_2PI + (1.0 - mills_ratio(1.0)).ln();
        assert!((direct - mills_form).abs() < 1e-14, "{direct} vs {mills_form}");
        let t = SERIES_FROM;
        let direct = 1.0 - t * mills_ratio(t);
        assert!((direct / bracket_series(t) - 1.0).abs() < 1e-12);
    }

    #[test]
    fn names() {
        assert!(matches!(
            Acquisition::from_name("log-ei", 0.0, 0.0),
            Ok(Acquisition::LogEi { .. })
        ));
        assert!(Acquisition::from_name("ucb", 0.0, -1.0).is_err());
        assert!(Acquisition::from_name("thompson", 0.0, 0.0).is_err());
    }
}
