//! The rule base: a fixed number of rules with stable indices, and its human-readable JSON
//! form for export, import and hand-written rules.

use std::ops::Index;
use std::sync::OnceLock;

use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::fuzzy::IrGene;
use crate::perception::IR_SENSORS;
use crate::pyramid::Pyramid;
use crate::rule::{Action, Condition, Rule, RuleStats};

/// A fixed-size population of rules. Rules are replaced in place, so an index stays valid for
/// the life of the learner (the SLGA's alleles rely on it).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RuleBase {
    rules: Vec<Rule>,
    /// Derived from the strengths, for the matching's scan by strength; not part of the state.
    #[serde(skip)]
    by_strength: StrengthOrder,
}

/// Rule indices by decreasing strength, ties to the lower index: built on first use and
/// dropped by every change that may touch a strength. Equal rule bases are equal whether
/// or not theirs is built.
#[derive(Clone, Debug, Default)]
struct StrengthOrder(OnceLock<Vec<u32>>);

impl PartialEq for StrengthOrder {
    fn eq(&self, _: &Self) -> bool {
        true
    }
}

/// A rule file that cannot be used.
#[derive(Debug, Error)]
pub enum RuleFileError {
    /// Not JSON of the expected shape.
    #[error("rule file is not valid: {0}")]
    Parse(#[from] serde_json::Error),
    /// Unknown format tag.
    #[error("rule file format {0:?} is not {FORMAT:?}")]
    Format(String),
    /// A gene outside its domain or a non-finite strength.
    #[error("rule {0} has a gene outside its domain or a non-finite strength")]
    InvalidRule(usize),
    /// More rules than the rule base holds.
    #[error("rule file has {got} rules, the rule base holds {capacity}")]
    TooMany {
        /// Rules in the file.
        got: usize,
        /// Rule base size.
        capacity: usize,
    },
}

/// Format tag of rule files.
pub const FORMAT: &str = "cfcs-rules/1";

/// One rule as written in a rule file: genes and strength; statistics are optional.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RuleEntry {
    /// IR genes, sensors ds0..ds5: a number in [0, 1] or "#" for don't care.
    pub ir: [IrGene; IR_SENSORS],
    /// Camera pyramid genes.
    pub camera: Pyramid,
    /// Wheel genes.
    pub action: Action,
    /// Strength; the configured initial strength when absent.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub strength: Option<f64>,
    /// Times fired (export only; ignored on import).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub activations: Option<u64>,
}

impl RuleEntry {
    /// The condition part.
    pub fn condition(&self) -> Condition {
        Condition {
            ir: self.ir,
            camera: self.camera,
        }
    }
}

/// A rule file: `{"format": "cfcs-rules/1", "rules": [...]}`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RuleFile {
    /// Always [`FORMAT`].
    pub format: String,
    /// The rules, index order.
    pub rules: Vec<RuleEntry>,
}

impl RuleFile {
    /// Parses and checks a rule file.
    pub fn from_json(s: &str) -> Result<Self, RuleFileError> {
        let f: RuleFile = serde_json::from_str(s)?;
        if f.format != FORMAT {
            return Err(RuleFileError::Format(f.format));
        }
        for (i, e) in f.rules.iter().enumerate() {
            let probe = Rule::new(e.condition(), e.action, e.strength.unwrap_or(0.0), 0, 0);
            if !probe.is_valid() {
                return Err(RuleFileError::InvalidRule(i));
            }
        }
        Ok(f)
    }

    /// Pretty JSON.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).expect("rule files always serialise")
    }
}

impl RuleBase {
    /// Wraps rules; the count is fixed from here on.
    pub fn new(rules: Vec<Rule>) -> Self {
        Self {
            rules,
            by_strength: StrengthOrder::default(),
        }
    }

    /// Number of rules.
    pub fn len(&self) -> usize {
        self.rules.len()
    }

    /// Whether there are no rules (never true in a learner).
    pub fn is_empty(&self) -> bool {
        self.rules.is_empty()
    }

    /// All rules in index order.
    pub fn rules(&self) -> &[Rule] {
        &self.rules
    }

    /// Mutable access to one rule (strength, statistics).
    pub fn get_mut(&mut self, i: usize) -> &mut Rule {
        self.by_strength = StrengthOrder::default();
        &mut self.rules[i]
    }

    /// Mutable access to one rule's statistics only, which leaves the strength order built
    /// (the learner counts a firing at every step).
    pub fn stats_mut(&mut self, i: usize) -> &mut RuleStats {
        &mut self.rules[i].stats
    }

    /// Replaces rule `i` in place.
    pub fn replace(&mut self, i: usize, rule: Rule) {
        self.by_strength = StrengthOrder::default();
        self.rules[i] = rule;
    }

    /// Every rule index by decreasing strength (`f64::total_cmp`), ties to the lower index:
    /// the order in which [`Selection::Strongest`](crate::config::Selection::Strongest)
    /// visits the rules. Sorted once after each change of the rule base, so that a decision
    /// step reads it without sorting: strengths change at episode ends, not within one.
    pub fn by_strength(&self) -> &[u32] {
        self.by_strength.0.get_or_init(|| {
            let mut order: Vec<u32> = (0..self.rules.len() as u32).collect();
            order.sort_by(|&a, &b| {
                let (a, b) = (a as usize, b as usize);
                self.rules[b]
                    .strength
                    .total_cmp(&self.rules[a].strength)
                    .then(a.cmp(&b))
            });
            order
        })
    }

    /// Mean strength (0 for an empty base).
    pub fn mean_strength(&self) -> f64 {
        if self.rules.is_empty() {
            return 0.0;
        }
        self.rules.iter().map(|r| r.strength).sum::<f64>() / self.rules.len() as f64
    }

    /// Lowest strength (0 for an empty base).
    pub fn min_strength(&self) -> f64 {
        self.rules
            .iter()
            .map(|r| r.strength)
            .reduce(f64::min)
            .unwrap_or(0.0)
    }

    /// The human-readable export.
    pub fn to_file(&self) -> RuleFile {
        RuleFile {
            format: FORMAT.to_string(),
            rules: self
                .rules
                .iter()
                .map(|r| RuleEntry {
                    ir: r.condition.ir,
                    camera: r.condition.camera,
                    action: r.action,
                    strength: Some(r.strength),
                    activations: Some(r.stats.activations),
                })
                .collect(),
        }
    }
}

#[cfg(test)]
impl RuleBase {
    /// For tests: random rules (the default rule base configuration, ids in index order) with
    /// the given strengths, drawn from `rng`.
    pub(crate) fn with_strengths<R: rand::Rng>(
        rng: &mut R,
        strengths: impl IntoIterator<Item = f64>,
    ) -> Self {
        let cfg = crate::config::RuleBaseConfig::default();
        Self::new(
            strengths
                .into_iter()
                .enumerate()
                .map(|(i, s)| {
                    let mut r = Rule::random(rng, &cfg, i as u64, 0);
                    r.strength = s;
                    r
                })
                .collect(),
        )
    }
}

impl Index<usize> for RuleBase {
    type Output = Rule;
    fn index(&self, i: usize) -> &Rule {
        &self.rules[i]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const HAND_WRITTEN: &str = r##"{
        "format": "cfcs-rules/1",
        "rules": [
            {"ir": ["#", "#", "#", "#", "#", "#"],
             "camera": {"u": 0.5, "v": 0.5, "colour": [1.0, 1.0, 0.6]},
             "action": {"left": 1.0, "right": 1.0}},
            {"ir": [0.0, 0.2, 0.9, 0.9, 0.2, 0.0],
             "camera": {"u": 0.5, "v": 0.5, "colour": [0.3, 0.3, 0.3]},
             "action": {"left": -1.0, "right": 1.0}, "strength": 3.5}
        ]
    }"##;

    /// The strength order follows every change that may touch a strength, survives a
    /// change of statistics only, and is no part of equality or of the serialised state.
    #[test]
    fn strength_order_follows_the_strengths() {
        use rand::SeedableRng;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let mut rules = RuleBase::with_strengths(&mut rng, [1.0, 3.0, -0.0, 3.0, 0.0, 2.0]);
        let unbuilt = rules.clone();
        assert_eq!(rules.by_strength(), [1, 3, 5, 0, 4, 2]);
        assert_eq!(rules, unbuilt, "a built order is no part of equality");
        rules.stats_mut(2).activations += 1;
        assert_eq!(rules.by_strength(), [1, 3, 5, 0, 4, 2]);
        rules.get_mut(2).strength = 5.0;
        assert_eq!(rules.by_strength(), [2, 1, 3, 5, 0, 4]);
        let mut weak = rules[1];
        weak.strength = -1.0;
        rules.replace(1, weak);
        assert_eq!(rules.by_strength(), [2, 3, 5, 0, 4, 1]);
        let json = serde_json::to_string(&rules).unwrap();
        assert!(!json.contains("by_strength"), "{json}");
        let back: RuleBase = serde_json::from_str(&json).unwrap();
        assert_eq!(back.by_strength(), [2, 3, 5, 0, 4, 1]);
    }

    #[test]
    fn hand_written_file_parses() {
        let f = RuleFile::from_json(HAND_WRITTEN).unwrap();
        assert_eq!(f.rules.len(), 2);
        assert_eq!(f.rules[1].strength, Some(3.5));
        assert_eq!(f.rules[0].ir[0], crate::fuzzy::IrGene::DontCare);
    }

    #[test]
    fn bad_files_are_refused() {
        assert!(matches!(
            RuleFile::from_json(&HAND_WRITTEN.replace("cfcs-rules/1", "x")),
            Err(RuleFileError::Format(_))
        ));
        assert!(matches!(
            RuleFile::from_json(&HAND_WRITTEN.replace("\"left\": -1.0", "\"left\": -3.0")),
            Err(RuleFileError::InvalidRule(1))
        ));
        assert!(matches!(
            RuleFile::from_json("{"),
            Err(RuleFileError::Parse(_))
        ));
    }
}
