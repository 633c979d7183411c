//! The decision maker's answer to a query, and its validation.
//!
//! A [`Feedback`] arrives from a GUI, a ROS2 topic or a simulated decision maker in **user
//! units** (the units of the [`Space`]). [`Feedback::validate`] checks it against the search
//! space and the `x_best` that was shown, and returns a validated [`Interaction`] that the loop
//! evaluates, tells to the optimizer and passes to
//! [`Proposal::update`](crate::Proposal::update). Validation never changes anything; an invalid
//! answer is an error that names the coordinate and what to send instead.
//!
//! **Out-of-bounds values are rejected, not clipped**: a GUI that lets a slider leave the
//! bounds has a bug the user should see, and silently moving the user's point would make the
//! evaluated policy differ from the one they chose.

use crate::error::{Error, Result};
use ibo_core::Space;
use serde::{Deserialize, Serialize};
use std::fmt;

/// The kinds of feedback of the paper's experiments a), b), c).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FeedbackKind {
    /// The decision maker moves `x_best` to `x_user` (eq. 8); no preferences.
    Shaping,
    /// The decision maker marks preferred dimensions of `x_best` (eq. 9); `x_user = x_best`.
    Preference,
    /// Both: a moved point and preferred dimensions (eqs. 8 + 9).
    Mixture,
}

impl FeedbackKind {
    /// Lower-case name, as in the serialized form.
    pub fn name(self) -> &'static str {
        match self {
            Self::Shaping => "shaping",
            Self::Preference => "preference",
            Self::Mixture => "mixture",
        }
    }
}

impl fmt::Display for FeedbackKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// The decision maker's answer, in user units. Serialized with a `kind` tag, e.g.
/// `{"kind":"mixture","x_user":[0.1,2.0],"preferred":[true,false]}` or `{"kind":"skip"}`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Feedback {
    /// A new point `x_user = x_best + delta` (length `d`, user units), eq. 8. No dimension is
    /// preferred, so the proposal only changes if a finite non-preferred variance is configured.
    Shaping {
        /// The DM's point.
        x_user: Vec<f64>,
    },
    /// Preferred dimensions (length `d`, `true` = keep this value, search near it), eq. 9;
    /// the point is `x_user = x_best`.
    Preference {
        /// One flag per parameter.
        preferred: Vec<bool>,
    },
    /// A new point (length `d`, user units) and preferred dimensions (length `d`).
    Mixture {
        /// The DM's point.
        x_user: Vec<f64>,
        /// One flag per parameter.
        preferred: Vec<bool>,
    },
    /// No answer (the decision maker declined or timed out): the loop runs a normal BO episode.
    Skip,
}

impl Feedback {
    /// The kind, or `None` for [`Feedback::Skip`].
    pub fn kind(&self) -> Option<FeedbackKind> {
        match self {
            Self::Shaping { .. } => Some(FeedbackKind::Shaping),
            Self::Preference { .. } => Some(FeedbackKind::Preference),
            Self::Mixture { .. } => Some(FeedbackKind::Mixture),
            Self::Skip => None,
        }
    }

    /// Checks the answer against the search space, the shown `x_best` (length `d`, user units)
    /// and the kinds the mode allows ([`crate::Mode::allowed_feedback`]), and resolves it into
    /// an [`Interaction`]. `Ok(None)` for [`Feedback::Skip`], which is always allowed.
    ///
    /// Errors: `x_best` or `x_user` with the wrong length, a non-finite or out-of-bounds
    /// coordinate (named, with its bounds), a mask of the wrong length, a kind not allowed.
    ///
    /// ```
    /// use ibo_core::Space;
    /// use ibo_interactive::{Feedback, FeedbackKind};
    /// let space = Space::from_bounds(&[(0.0, 10.0), (-1.0, 1.0)]).unwrap();
    /// let fb = Feedback::Preference { preferred: vec![true, false] };
    /// let interaction = fb.validate(&space, &[3.0, 0.5], &[FeedbackKind::Preference]).unwrap().unwrap();
    /// assert_eq!(interaction.x_user(), &[3.0, 0.5]);
    /// let bad = Feedback::Shaping { x_user: vec![11.0, 0.0] };
    /// assert!(bad.validate(&space, &[3.0, 0.5], &[FeedbackKind::Shaping]).is_err());
    /// ```
    pub fn validate(
        &self,
        space: &Space,
        x_best: &[f64],
        allowed: &[FeedbackKind],
    ) -> Result<Option<Interaction>> {
        check_point("x_best", space, x_best)?;
        let Some(kind) = self.kind() else {
            return Ok(None);
        };
        if !allowed.contains(&kind) {
            let names: Vec<&str> = allowed.iter().map(|k| k.name()).collect();
            let allowed =
                if names.is_empty() { "nothing (skip only)".to_string() } else { names.join(", ") };
            return Err(Error::FeedbackNotAllowed { kind, allowed });
        }
        let d = space.dim();
        let (x_user, preferred) = match self {
            Self::Shaping { x_user } => (x_user.clone(), vec![false; d]),
            Self::Preference { preferred } => (x_best.to_vec(), preferred.clone()),
            Self::Mixture { x_user, preferred } => (x_user.clone(), preferred.clone()),
            Self::Skip => unreachable!("skip returned above"),
        };
        check_point("x_user", space, &x_user)?;
        if preferred.len() != d {
            return Err(Error::LengthMismatch {
                what: "the preference mask",
                expected: d,
                got: preferred.len(),
            });
        }
        Ok(Some(Interaction { kind, x_user, preferred }))
    }
}

/// A validated interaction: the point to evaluate and the preference mask of eq. 9.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Interaction {
    kind: FeedbackKind,
    x_user: Vec<f64>,
    preferred: Vec<bool>,
}

impl Interaction {
    /// Which kind of feedback produced it.
    pub fn kind(&self) -> FeedbackKind {
        self.kind
    }

    /// The point to evaluate and tell, `x_user` (length `d`, user units, inside the bounds);
    /// equal to `x_best` for preference feedback.
    pub fn x_user(&self) -> &[f64] {
        &self.x_user
    }

    /// The preference mask `u_p` (length `d`); all `false` for shaping feedback.
    pub fn preferred(&self) -> &[bool] {
        &self.preferred
    }
}

/// Checks length, finiteness and bounds of a point in user units ([`Space::check`]), naming
/// `what` in the error.
pub(crate) fn check_point(what: &'static str, space: &Space, x: &[f64]) -> Result<()> {
    use ibo_core::Error as Core;
    space.check(x).map_err(|error| match error {
        Core::DimensionMismatch { expected, got } => Error::LengthMismatch { what, expected, got },
        Core::NonFinitePoint { index, value } => {
            let name = space.parameters()[index].name.clone();
            Error::NonFinite { what, index, name, value }
        }
        Core::OutOfBounds { index, name, value, lower, upper } => {
            Error::OutOfBounds { what, index, name, value, lower, upper }
        }
        other => Error::Core(other),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const ALL: [FeedbackKind; 3] =
        [FeedbackKind::Shaping, FeedbackKind::Preference, FeedbackKind::Mixture];

    fn space() -> Space {
        Space::from_bounds(&[(0.0, 10.0), (-1.0, 1.0), (5.0, 6.0)]).unwrap()
    }

    const X_BEST: [f64; 3] = [2.0, 0.0, 5.5];

    #[test]
    fn resolves_each_kind() {
        let s = space();
        let shaping = Feedback::Shaping { x_user: vec![3.0, 0.5, 6.0] };
        let i = shaping.validate(&s, &X_BEST, &ALL).unwrap().unwrap();
        assert_eq!(i.kind(), FeedbackKind::Shaping);
        assert_eq!(i.x_user(), &[3.0, 0.5, 6.0]);
        assert_eq!(i.preferred(), &[false, false, false]);

        let pref = Feedback::Preference { preferred: vec![false, true, false] };
        let i = pref.validate(&s, &X_BEST, &ALL).unwrap().unwrap();
        assert_eq!(i.x_user(), &X_BEST);
        assert_eq!(i.preferred(), &[false, true, false]);

        let mix = Feedback::Mixture { x_user: vec![0.0, 1.0, 5.0], preferred: vec![true; 3] };
        let i = mix.validate(&s, &X_BEST, &ALL).unwrap().unwrap();
        assert_eq!(i.x_user(), &[0.0, 1.0, 5.0], "bounds themselves are inside");
        assert_eq!(i.preferred(), &[true; 3]);

        assert_eq!(Feedback::Skip.validate(&s, &X_BEST, &[]).unwrap(), None);
    }

    #[test]
    fn rejects_malformed_answers_with_named_coordinates() {
        let s = space();
        let short = Feedback::Shaping { x_user: vec![1.0, 0.0] };
        assert!(matches!(
            short.validate(&s, &X_BEST, &ALL),
            Err(Error::LengthMismatch { what: "x_user", expected: 3, got: 2 })
        ));
        let nan = Feedback::Mixture { x_user: vec![1.0, f64::NAN, 5.0], preferred: vec![false; 3] };
        assert!(matches!(
            nan.validate(&s, &X_BEST, &ALL),
            Err(Error::NonFinite { what: "x_user", index: 1, .. })
        ));
        let mask = Feedback::Preference { preferred: vec![true; 4] };
        assert!(matches!(
            mask.validate(&s, &X_BEST, &ALL),
            Err(Error::LengthMismatch { what: "the preference mask", expected: 3, got: 4 })
        ));
        let bad_best = Feedback::Skip.validate(&s, &[2.0, 0.0], &ALL);
        assert!(matches!(bad_best, Err(Error::LengthMismatch { what: "x_best", .. })));
    }

    /// Out of bounds is rejected (not clipped) and the message names the coordinate, its
    /// parameter and its bounds.
    #[test]
    fn rejects_out_of_bounds_naming_coordinate_and_bounds() {
        let s = space();
        let fb = Feedback::Shaping { x_user: vec![2.0, 0.0, 6.5] };
        let err = fb.validate(&s, &X_BEST, &ALL).unwrap_err();
        assert!(matches!(err, Error::OutOfBounds { index: 2, .. }));
        let message = err.to_string();
        assert!(message.contains("coordinate 2 ('x2') = 6.5"), "{message}");
        assert!(message.contains("[5, 6]"), "{message}");
    }

    #[test]
    fn rejects_kinds_the_mode_does_not_allow() {
        let s = space();
        let fb = Feedback::Shaping { x_user: X_BEST.to_vec() };
        let err = fb.validate(&s, &X_BEST, &[FeedbackKind::Preference]).unwrap_err();
        assert!(matches!(err, Error::FeedbackNotAllowed { kind: FeedbackKind::Shaping, .. }));
        assert!(err.to_string().contains("send one of: preference"));
    }

    #[test]
    fn serde_form_is_tagged() {
        let fb =
            Feedback::Mixture { x_user: vec![1.0, 0.0, 5.0], preferred: vec![true, false, false] };
        let json = serde_json::to_string(&fb).unwrap();
        assert_eq!(
            json,
            r#"{"kind":"mixture","x_user":[1.0,0.0,5.0],"preferred":[true,false,false]}"#
        );
        assert_eq!(serde_json::from_str::<Feedback>(&json).unwrap(), fb);
        assert_eq!(serde_json::from_str::<Feedback>(r#"{"kind":"skip"}"#).unwrap(), Feedback::Skip);
    }
}
