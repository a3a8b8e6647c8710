//! Triangular fuzzy numbers of fixed shape, and the IR gene with its don't-care symbol
//! (paper, section 3.1: "a triangle fuzzy number whose shape is fixed ... single variable X_i
//! ... might be don't care symbol").
//!
//! Membership of a symmetric triangle with location `c` and half-width `w`:
//! `mu(x) = max(0, 1 - |x - c| / w)`. It is 1 at the location, falls linearly and is 0 from
//! `w` away on. The don't-care symbol has membership 1 everywhere.

use serde::{Deserialize, Deserializer, Serialize, Serializer};

/// Membership of `x` in the symmetric triangle at `centre` with half-width `half_width`.
#[inline]
pub fn triangle(x: f32, centre: f32, half_width: f32) -> f32 {
    (1.0 - (x - centre).abs() / half_width).max(0.0)
}

/// The condition gene of one IR sensor: the location of its triangle, or don't care.
///
/// In JSON a location is a number in [0, 1] and don't care is the string `"#"`, the LCS
/// convention, so that rule files are easy to write by hand.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum IrGene {
    /// Matches every reading with degree 1.
    DontCare,
    /// A triangle centred here (normalised reading in [0, 1]).
    At(f32),
}

impl IrGene {
    /// Membership of the normalised reading `x`.
    #[inline]
    pub fn membership(self, x: f32, half_width: f32) -> f32 {
        match self {
            IrGene::DontCare => 1.0,
            IrGene::At(c) => triangle(x, c, half_width),
        }
    }

    /// The location, if any.
    pub fn location(self) -> Option<f32> {
        match self {
            IrGene::DontCare => None,
            IrGene::At(c) => Some(c),
        }
    }
}

impl Serialize for IrGene {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            IrGene::DontCare => s.serialize_str("#"),
            IrGene::At(c) => s.serialize_f32(*c),
        }
    }
}

impl<'de> Deserialize<'de> for IrGene {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        #[derive(Deserialize)]
        #[serde(untagged)]
        enum Repr {
            Num(f32),
            Sym(String),
        }
        match Repr::deserialize(d)? {
            Repr::Num(c) if c.is_finite() && (0.0..=1.0).contains(&c) => Ok(IrGene::At(c)),
            Repr::Num(c) => Err(serde::de::Error::custom(format!(
                "IR gene {c} is outside [0, 1]"
            ))),
            Repr::Sym(s) if s == "#" => Ok(IrGene::DontCare),
            Repr::Sym(s) => Err(serde::de::Error::custom(format!(
                "IR gene must be a number in [0, 1] or \"#\", got {s:?}"
            ))),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn triangle_shape() {
        assert_eq!(triangle(0.5, 0.5, 0.2), 1.0);
        assert!((triangle(0.6, 0.5, 0.2) - 0.5).abs() < 1e-6);
        assert_eq!(triangle(0.8, 0.5, 0.2), 0.0);
        assert_eq!(triangle(0.0, 0.5, 0.2), 0.0);
    }

    #[test]
    fn dont_care_matches_everything() {
        for x in [0.0, 0.3, 1.0] {
            assert_eq!(IrGene::DontCare.membership(x, 0.1), 1.0);
        }
    }

    #[test]
    fn gene_json() {
        let genes = vec![IrGene::At(0.25), IrGene::DontCare];
        let s = serde_json::to_string(&genes).unwrap();
        assert_eq!(s, r##"[0.25,"#"]"##);
        assert_eq!(serde_json::from_str::<Vec<IrGene>>(&s).unwrap(), genes);
        assert!(serde_json::from_str::<IrGene>("1.5").is_err());
        assert!(serde_json::from_str::<IrGene>(r#""x""#).is_err());
    }
}
