//! Profit sharing, the classifier module's reinforcement (paper, section 2.2):
//!
//! `Str_i = Str_i + Delta_i`, `Delta_i = A(i, E) * sum_{t in E} r_t / |E|`,
//!
//! with `E` the set of rules activated in the episode. With the paper's credit function
//! every activated rule gets the same share (`A = 1`). The credit function is pluggable
//! ([`CreditFunction`]); the geometric one satisfies Miyazaki's rationality theorem, which the
//! published rule does not.

use serde::{Deserialize, Serialize};

use crate::config::{CreditFunction, StrengthUpdate};
use crate::rule_base::RuleBase;

/// Bound on strengths: profit sharing never leaves a rule's strength outside it, so strengths
/// stay finite whatever the rewards.
pub const STRENGTH_LIMIT: f64 = 1e12;

/// What happened in the current episode: the rule fired at each step and the rewards.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct EpisodeRecord {
    /// Per step, the index and uid of the fired rule.
    pub fired: Vec<(usize, u64)>,
    /// Sum of the rewards received in the episode.
    pub reward: f64,
}

/// What profit sharing did at the end of an episode.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EpisodeReport {
    /// Decision steps in the episode.
    pub steps: usize,
    /// Sum of rewards.
    pub reward: f64,
    /// Number of distinct rules activated, `|E|`.
    pub distinct_rules: usize,
    /// Rules credited (activated and not replaced since), with their Delta.
    pub credited: Vec<(usize, f64)>,
}

impl EpisodeRecord {
    /// Records the rule fired at this step.
    pub fn fire(&mut self, index: usize, uid: u64) {
        self.fired.push((index, uid));
    }

    /// Adds a reward (non-finite rewards are refused by the learner before they get here); the
    /// sum is kept within [`STRENGTH_LIMIT`] so that it stays finite.
    pub fn reward(&mut self, r: f64) {
        self.reward = (self.reward + r).clamp(-STRENGTH_LIMIT, STRENGTH_LIMIT);
    }

    /// Distributes the episode's reward over `rules` and resets the record. A rule replaced by
    /// the GA during the episode (its uid changed) is not credited: its successor did not act.
    pub fn distribute(
        &mut self,
        rules: &mut RuleBase,
        credit: CreditFunction,
        update: StrengthUpdate,
    ) -> EpisodeReport {
        // Unique (index, uid) pairs in order of first activation.
        let mut seen: Vec<(usize, u64)> = Vec::new();
        for &f in &self.fired {
            if !seen.contains(&f) {
                seen.push(f);
            }
        }
        let distinct = seen.len();
        let total = self.reward;
        let steps = self.fired.len();
        let mut credited = Vec::with_capacity(distinct);
        for &(i, uid) in &seen {
            let delta = match credit {
                CreditFunction::Equal => total / distinct as f64,
                CreditFunction::Return => total,
                CreditFunction::Geometric { ratio } => self
                    .fired
                    .iter()
                    .enumerate()
                    .filter(|(_, f)| **f == (i, uid))
                    .map(|(t, _)| total * ratio.powi((steps - 1 - t) as i32))
                    .sum(),
            };
            let rule = rules.get_mut(i);
            if rule.stats.uid != uid {
                continue;
            }
            rule.stats.episodes += 1;
            if delta.is_finite() {
                let next = match update {
                    StrengthUpdate::Cumulative => rule.strength + delta,
                    StrengthUpdate::Averaged { rate } => {
                        rule.strength + rate * (delta - rule.strength)
                    }
                };
                rule.strength = next.clamp(-STRENGTH_LIMIT, STRENGTH_LIMIT);
                credited.push((i, delta));
            }
        }
        let report = EpisodeReport {
            steps,
            reward: total,
            distinct_rules: distinct,
            credited,
        };
        *self = EpisodeRecord::default();
        report
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::RuleBaseConfig;
    use crate::rule::Rule;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn base(n: usize) -> RuleBase {
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let cfg = RuleBaseConfig {
            initial_strength: 10.0,
            ..RuleBaseConfig::default()
        };
        RuleBase::new(
            (0..n)
                .map(|i| Rule::random(&mut rng, &cfg, i as u64, 0))
                .collect(),
        )
    }

    #[test]
    fn equal_share_as_published() {
        let mut rules = base(4);
        let mut ep = EpisodeRecord::default();
        for i in [2, 2, 3, 0, 2] {
            ep.fire(i, i as u64);
        }
        ep.reward(0.0);
        ep.reward(9.0);
        let rep = ep.distribute(
            &mut rules,
            CreditFunction::Equal,
            StrengthUpdate::Cumulative,
        );
        assert_eq!(rep.distinct_rules, 3);
        assert_eq!(rep.steps, 5);
        // 9 / |E| = 3 for each activated rule, however often it fired.
        for i in [0, 2, 3] {
            assert_eq!(rules[i].strength, 13.0);
            assert_eq!(rules[i].stats.episodes, 1);
        }
        assert_eq!(rules[1].strength, 10.0);
        assert!(ep.fired.is_empty() && ep.reward == 0.0);
    }

    #[test]
    fn geometric_favours_late_rules() {
        let mut rules = base(3);
        let mut ep = EpisodeRecord::default();
        for i in [0, 1, 2] {
            ep.fire(i, i as u64);
        }
        ep.reward(8.0);
        ep.distribute(
            &mut rules,
            CreditFunction::Geometric { ratio: 0.5 },
            StrengthUpdate::Cumulative,
        );
        assert_eq!(rules[2].strength, 18.0);
        assert_eq!(rules[1].strength, 14.0);
        assert_eq!(rules[0].strength, 12.0);
    }

    #[test]
    fn return_credit_gives_every_rule_the_whole_return() {
        let mut rules = base(3);
        let mut ep = EpisodeRecord::default();
        for i in [0, 1, 1, 2] {
            ep.fire(i, i as u64);
        }
        ep.reward(-6.0);
        let rep = ep.distribute(
            &mut rules,
            CreditFunction::Return,
            StrengthUpdate::Cumulative,
        );
        assert_eq!(rep.credited, vec![(0, -6.0), (1, -6.0), (2, -6.0)]);
        assert_eq!(rules[1].strength, 4.0);
    }

    #[test]
    fn averaged_update_moves_strength_towards_the_share() {
        let mut rules = base(2);
        let mut ep = EpisodeRecord::default();
        ep.fire(0, 0);
        ep.reward(30.0);
        let avg = StrengthUpdate::Averaged { rate: 0.25 };
        ep.distribute(&mut rules, CreditFunction::Equal, avg);
        // 10 + 0.25 * (30 - 10)
        assert_eq!(rules[0].strength, 15.0);
        for _ in 0..200 {
            ep.fire(0, 0);
            ep.reward(30.0);
            ep.distribute(&mut rules, CreditFunction::Equal, avg);
        }
        assert!(
            (rules[0].strength - 30.0).abs() < 1e-9,
            "bounded by the share"
        );
        assert_eq!(rules[1].strength, 10.0);
    }

    #[test]
    fn replaced_rule_is_not_credited() {
        let mut rules = base(2);
        let mut ep = EpisodeRecord::default();
        ep.fire(0, 0);
        ep.fire(1, 1);
        let mut r = rules[1];
        r.stats.uid = 99;
        rules.replace(1, r);
        ep.reward(4.0);
        let rep = ep.distribute(
            &mut rules,
            CreditFunction::Equal,
            StrengthUpdate::Cumulative,
        );
        assert_eq!(rules[0].strength, 12.0);
        assert_eq!(rules[1].strength, 10.0);
        assert_eq!(rep.credited, vec![(0, 2.0)]);
    }

    #[test]
    fn empty_episode_changes_nothing() {
        let mut rules = base(2);
        let before = rules.clone();
        let mut ep = EpisodeRecord::default();
        ep.reward(5.0);
        let rep = ep.distribute(
            &mut rules,
            CreditFunction::Equal,
            StrengthUpdate::Cumulative,
        );
        assert_eq!(rules, before);
        assert_eq!(rep.distinct_rules, 0);
    }
}
