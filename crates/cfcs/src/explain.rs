//! Per-decision explanations: which rules matched with what degree, which fired, which the
//! SLGA protects. They feed `/cfcs/rules` diagnostics and the paper's Figs. 8 and 9.

use serde::{Deserialize, Serialize};

use crate::matching::MatchDegree;
use crate::rule::Action;

/// One matched rule in an explanation.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MatchedRule {
    /// Rule index.
    pub index: usize,
    /// Its degrees.
    pub degree: MatchDegree,
    /// Its strength at decision time.
    pub strength: f64,
    /// Whether the SLGA protects it.
    pub biased: bool,
}

/// An SLGA individual as shown in an explanation.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Sequence {
    /// Rule indices.
    pub genes: Vec<usize>,
    /// Last evaluated fitness F(j).
    pub fitness: f64,
    /// Last N_m.
    pub matches: u32,
}

/// Why the learner did what it did at one step.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Explanation {
    /// Decision step (1-based count of decisions).
    pub step: u64,
    /// The fired rule's index.
    pub fired: usize,
    /// The action carried out.
    pub action: Action,
    /// Whether the fired rule was created by covering at this step.
    pub covered: bool,
    /// Every rule with a matching score above 0, in the order action selection prefers them
    /// ([`rank`](crate::matching::rank)): the first fired, unless nothing matched.
    pub matched: Vec<MatchedRule>,
    /// Indices of the rules the SLGA protects (bias).
    pub biased: Vec<usize>,
    /// The fittest SLGA individuals (those that bias), best first; empty for the plain FCS.
    pub best_sequences: Vec<Sequence>,
}
