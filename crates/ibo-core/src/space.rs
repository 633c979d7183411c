//! The search space: one named, bounded parameter per dimension.
//!
//! The user sees and passes points in their own units; the GP works in the unit cube. This
//! module is the only place that converts between the two.

use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};

/// One parameter with its box bounds, in the user's units.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Parameter {
    /// The parameter's name.
    pub name: String,
    /// Lower bound, user units.
    pub lower: f64,
    /// Upper bound, user units (> lower).
    pub upper: f64,
}

impl Parameter {
    /// A parameter (validated when a [`Space`] is built from it).
    pub fn new(name: impl Into<String>, lower: f64, upper: f64) -> Self {
        Self { name: name.into(), lower, upper }
    }

    /// Width of the range, `upper - lower` (> 0 in a validated space).
    pub fn width(&self) -> f64 {
        self.upper - self.lower
    }

    /// How far a told coordinate near `value` may be from the asked one (or outside a bound)
    /// and still be it: `tolerance` times the range, or what a float32 cast moves `value`
    /// (`f32::EPSILON`, twice a cast's largest relative error, times `|value|`), whichever is
    /// larger. The second matters for a range narrow beside its magnitude: float32(100.3) is
    /// 3e-6 above 100.3, 1.5e-5 of the range (100.1, 100.3).
    pub fn margin(&self, value: f64, tolerance: f64) -> f64 {
        (tolerance * self.width()).max(f64::from(f32::EPSILON) * value.abs())
    }

    /// Whether `a` and `b` are one coordinate within [`Parameter::margin`] (false for NaN).
    pub fn same(&self, a: f64, b: f64, tolerance: f64) -> bool {
        (a - b).abs() <= self.margin(a.abs().max(b.abs()), tolerance)
    }
}

/// A validated box: at least one parameter, unique names, finite bounds with lower < upper.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "Vec<Parameter>", into = "Vec<Parameter>")]
pub struct Space {
    parameters: Vec<Parameter>,
}

impl TryFrom<Vec<Parameter>> for Space {
    type Error = Error;
    fn try_from(parameters: Vec<Parameter>) -> Result<Self> {
        Space::new(parameters)
    }
}

impl From<Space> for Vec<Parameter> {
    fn from(space: Space) -> Self {
        space.parameters
    }
}

impl Space {
    /// Validates and builds a space.
    pub fn new(parameters: Vec<Parameter>) -> Result<Self> {
        if parameters.is_empty() {
            return Err(Error::EmptySpace);
        }
        for (i, p) in parameters.iter().enumerate() {
            // The width must be finite too: -1e308:1e308 has none.
            if !(p.lower.is_finite()
                && p.upper.is_finite()
                && p.lower < p.upper
                && p.width().is_finite())
            {
                return Err(Error::InvalidBounds {
                    name: p.name.clone(),
                    lower: p.lower,
                    upper: p.upper,
                });
            }
            if parameters[..i].iter().any(|q| q.name == p.name) {
                return Err(Error::DuplicateName(p.name.clone()));
            }
        }
        Ok(Self { parameters })
    }

    /// A space with parameters named `x0`, `x1`, ... from `(lower, upper)` pairs.
    pub fn from_bounds(bounds: &[(f64, f64)]) -> Result<Self> {
        Self::new(
            bounds
                .iter()
                .enumerate()
                .map(|(i, &(lo, hi))| Parameter::new(format!("x{i}"), lo, hi))
                .collect(),
        )
    }

    /// Parses `"lo:hi,lo:hi,..."` (the CLI's `--bounds`).
    pub fn parse_bounds(text: &str) -> Result<Self> {
        let mut bounds = Vec::new();
        for (i, part) in text.split(',').enumerate() {
            let part = part.trim();
            let (lo, hi) = part.split_once(':').ok_or_else(|| Error::InvalidConfig {
                name: "bounds",
                reason: format!("entry {i} is '{part}', expected lo:hi such as -5:10"),
            })?;
            let parse = |s: &str| {
                s.trim().parse::<f64>().map_err(|_| Error::InvalidConfig {
                    name: "bounds",
                    reason: format!("entry {i}: '{s}' is not a number"),
                })
            };
            bounds.push((parse(lo)?, parse(hi)?));
        }
        Self::from_bounds(&bounds)
    }

    /// Number of parameters `d`.
    pub fn dim(&self) -> usize {
        self.parameters.len()
    }

    /// The parameters, in order.
    pub fn parameters(&self) -> &[Parameter] {
        &self.parameters
    }

    /// Checks dimension, finiteness and bounds of a point in user units.
    pub fn check(&self, x: &[f64]) -> Result<()> {
        self.check_finite(x)?;
        for (index, (&value, p)) in x.iter().zip(&self.parameters).enumerate() {
            if value < p.lower || value > p.upper {
                return Err(Error::OutOfBounds {
                    index,
                    name: p.name.clone(),
                    value,
                    lower: p.lower,
                    upper: p.upper,
                });
            }
        }
        Ok(())
    }

    /// [`Space::check`] with a margin: a coordinate outside its bound by at most
    /// [`Parameter::margin`] (a float32 cast of a point on the bound) is moved onto the bound;
    /// farther out it is the same error as [`Space::check`]'s. Returns the point to use.
    pub fn check_near(&self, x: &[f64], tolerance: f64) -> Result<Vec<f64>> {
        self.check_finite(x)?;
        let mut inside = x.to_vec();
        for (value, p) in inside.iter_mut().zip(&self.parameters) {
            if *value < p.lower && p.same(*value, p.lower, tolerance) {
                *value = p.lower;
            } else if *value > p.upper && p.same(*value, p.upper, tolerance) {
                *value = p.upper;
            }
        }
        self.check(&inside)?;
        Ok(inside)
    }

    /// Checks dimension and finiteness only.
    pub fn check_finite(&self, x: &[f64]) -> Result<()> {
        if x.len() != self.dim() {
            return Err(Error::DimensionMismatch { expected: self.dim(), got: x.len() });
        }
        if let Some((index, &value)) = x.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(Error::NonFinitePoint { index, value });
        }
        Ok(())
    }

    /// User units -> unit cube. `x` must have `dim()` coordinates.
    pub fn to_unit(&self, x: &[f64]) -> Vec<f64> {
        x.iter().zip(&self.parameters).map(|(v, p)| (v - p.lower) / p.width()).collect()
    }

    /// Unit cube -> user units, clamped into the bounds against rounding.
    pub fn from_unit(&self, u: &[f64]) -> Vec<f64> {
        u.iter()
            .zip(&self.parameters)
            .map(|(v, p)| (p.lower + v * p.width()).clamp(p.lower, p.upper))
            .collect()
    }

    /// Clamps a point (user units) into the bounds.
    pub fn clip(&self, x: &[f64]) -> Vec<f64> {
        x.iter().zip(&self.parameters).map(|(v, p)| v.clamp(p.lower, p.upper)).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A float32 cast of a point on a bound (0.3 -> 0.30000001192092896, 6e-8 of the range
    /// 0.2; 100.3 -> 100.30000305, 1.5e-5 of the range 0.2) is moved onto the bound; farther out
    /// is refused, as are NaN and a wrong length; inside points are returned as given.
    #[test]
    fn check_near_absorbs_a_cast_at_the_bound_only() {
        let s = Space::from_bounds(&[(0.1, 0.3), (-5.0, 5.0)]).unwrap();
        let cast = [0.3f32 as f64, -5.0f32 as f64 - 1e-6];
        assert!(cast[0] > 0.3 && s.check(&cast).is_err());
        assert_eq!(s.check_near(&cast, 1e-6).unwrap(), vec![0.3, -5.0]);
        assert_eq!(s.check_near(&[0.2, 1.5], 1e-6).unwrap(), vec![0.2, 1.5]);
        let far = [0.3 + 2e-6 * 0.2, 0.0];
        assert!(matches!(s.check_near(&far, 1e-6), Err(Error::OutOfBounds { index: 0, .. })));
        // A range narrow beside its magnitude: the cast's error is relative to the value.
        let narrow = Space::from_bounds(&[(100.1, 100.3)]).unwrap();
        let cast = [100.3f32 as f64];
        assert!(cast[0] - 100.3 > 1e-6 * 0.2, "the range's tolerance alone would refuse it");
        assert_eq!(narrow.check_near(&cast, 1e-6).unwrap(), vec![100.3]);
        assert_eq!(narrow.check_near(&[100.1f32 as f64], 1e-6).unwrap(), vec![100.1]);
        assert!(narrow.check_near(&[100.3 + 1e-4], 1e-6).is_err());
        assert!(matches!(s.check_near(&[f64::NAN, 0.0], 1e-6), Err(Error::NonFinitePoint { .. })));
        assert!(matches!(s.check_near(&[0.2], 1e-6), Err(Error::DimensionMismatch { .. })));
    }

    #[test]
    fn rejects_bad_bounds() {
        assert!(matches!(Space::from_bounds(&[(1.0, 1.0)]), Err(Error::InvalidBounds { .. })));
        assert!(matches!(Space::from_bounds(&[(2.0, 1.0)]), Err(Error::InvalidBounds { .. })));
        assert!(matches!(Space::from_bounds(&[(f64::NAN, 1.0)]), Err(Error::InvalidBounds { .. })));
        assert!(matches!(
            Space::from_bounds(&[(0.0, f64::INFINITY)]),
            Err(Error::InvalidBounds { .. })
        ));
        assert!(matches!(Space::from_bounds(&[]), Err(Error::EmptySpace)));
        let dup = vec![Parameter::new("a", 0.0, 1.0), Parameter::new("a", 0.0, 2.0)];
        assert!(matches!(Space::new(dup), Err(Error::DuplicateName(_))));
    }

    #[test]
    fn parses_bounds_and_round_trips_units() {
        let s = Space::parse_bounds("-5:10, 0:15").unwrap();
        assert_eq!(s.dim(), 2);
        let x = [2.5, 3.0];
        let u = s.to_unit(&x);
        assert!((u[0] - 0.5).abs() < 1e-15 && (u[1] - 0.2).abs() < 1e-15);
        let back = s.from_unit(&u);
        assert!((back[0] - 2.5).abs() < 1e-12 && (back[1] - 3.0).abs() < 1e-12);
        assert!(Space::parse_bounds("1:2,x").is_err());
        assert!(Space::parse_bounds("1:a").is_err());
    }

    #[test]
    fn checks_points() {
        let s = Space::from_bounds(&[(0.0, 1.0), (0.0, 1.0)]).unwrap();
        assert!(s.check(&[0.0, 1.0]).is_ok());
        assert!(matches!(s.check(&[0.5]), Err(Error::DimensionMismatch { expected: 2, got: 1 })));
        assert!(matches!(s.check(&[0.5, f64::NAN]), Err(Error::NonFinitePoint { index: 1, .. })));
        assert!(matches!(s.check(&[1.5, 0.0]), Err(Error::OutOfBounds { index: 0, .. })));
    }

    #[test]
    fn deserialization_validates() {
        let bad = r#"[{"name":"a","lower":1.0,"upper":0.0}]"#;
        assert!(serde_json::from_str::<Space>(bad).is_err());
        let good = r#"[{"name":"a","lower":0.0,"upper":2.0}]"#;
        assert_eq!(serde_json::from_str::<Space>(good).unwrap().dim(), 1);
    }
}
