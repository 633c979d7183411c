//! The experiment modes of the paper: the baseline and its three interactive variants.

use crate::error::{Error, Result};
use crate::feedback::FeedbackKind;
use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// Which kind of interaction an experiment uses (paper, Results: a) preference, b) shaping,
/// c) mixture; the baseline never asks). Serialized and parsed as the lower-case name.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Mode {
    /// Plain BO: the decision maker is never queried.
    Baseline,
    /// The decision maker only marks preferred dimensions of `x_best` (eq. 9).
    Preference,
    /// The decision maker only moves `x_best` (eq. 8).
    Shaping,
    /// The decision maker may move `x_best` and mark preferred dimensions (eqs. 8 + 9).
    Mixture,
}

impl Mode {
    /// All modes, in the paper's order.
    pub const ALL: [Mode; 4] = [Mode::Baseline, Mode::Preference, Mode::Shaping, Mode::Mixture];

    /// Lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            Self::Baseline => "baseline",
            Self::Preference => "preference",
            Self::Shaping => "shaping",
            Self::Mixture => "mixture",
        }
    }

    /// Whether the loop ever queries the decision maker.
    pub fn is_interactive(self) -> bool {
        self != Self::Baseline
    }

    /// The kinds of [`crate::Feedback`] this mode accepts (skip is always accepted). Mixture
    /// accepts all three, since a mixture with no preferred dimension is shaping and one with
    /// `x_user = x_best` is preference.
    pub fn allowed_feedback(self) -> &'static [FeedbackKind] {
        match self {
            Self::Baseline => &[],
            Self::Preference => &[FeedbackKind::Preference],
            Self::Shaping => &[FeedbackKind::Shaping],
            Self::Mixture => {
                &[FeedbackKind::Mixture, FeedbackKind::Shaping, FeedbackKind::Preference]
            }
        }
    }
}

impl fmt::Display for Mode {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Mode {
    type Err = Error;
    /// Case-insensitive name, surrounding blanks ignored.
    fn from_str(text: &str) -> Result<Self> {
        let wanted = text.trim();
        Self::ALL.into_iter().find(|m| m.name().eq_ignore_ascii_case(wanted)).ok_or_else(|| {
            Error::Unknown {
                kind: "mode",
                name: text.to_string(),
                allowed: Self::ALL.map(Mode::name).join(", "),
            }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_displays_and_serializes() {
        for mode in Mode::ALL {
            assert_eq!(mode.to_string().parse::<Mode>().unwrap(), mode);
            let json = serde_json::to_string(&mode).unwrap();
            assert_eq!(json, format!("\"{}\"", mode.name()));
            assert_eq!(serde_json::from_str::<Mode>(&json).unwrap(), mode);
        }
        assert_eq!(" Mixture ".parse::<Mode>().unwrap(), Mode::Mixture);
        let err = "pref".parse::<Mode>().unwrap_err().to_string();
        assert!(err.contains("baseline, preference, shaping, mixture"), "{err}");
    }

    #[test]
    fn allowed_feedback_per_mode() {
        assert!(Mode::Baseline.allowed_feedback().is_empty() && !Mode::Baseline.is_interactive());
        assert_eq!(Mode::Preference.allowed_feedback(), &[FeedbackKind::Preference]);
        assert_eq!(Mode::Shaping.allowed_feedback(), &[FeedbackKind::Shaping]);
        assert_eq!(Mode::Mixture.allowed_feedback().len(), 3);
    }
}
