//! The control loop of the paper's Fig. 2, one perception at a time:
//!
//! ```text
//! Perception; Matching; ActionSelectionFromMatchedRules;     -> Learner::decide
//! ReinforcementForClassifierModule;                          -> Learner::reward / end_episode
//! if Count mod GA.Interval = 0 then begin                    -> inside decide, after selection
//!   EvaluateIndividualsInSLGA;                               -> Slga::evaluate   (extraction)
//!   GeneticSearchOfRulesInClassifierModule;                  -> rule_ga          (bias)
//!   EvolutionOfSLGA;                                         -> Slga::evolve     (regulation)
//! end
//! ```
//!
//! With `slga.enabled = false` the same loop runs without the SLGA: the plain FCS baseline.
//! All randomness comes from the learner's own seeded RNG, which is part of its saved state.

use std::collections::VecDeque;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::config::{
    CfcsConfig, ConfigError, CoverAction, CoverStrength, NoMatchPolicy, Observe, Parents,
};
use crate::explain::{Explanation, MatchedRule, Sequence};
use crate::matching::{rank, MatchDegree, Matcher};
use crate::perception::Perception;
use crate::profit_sharing::{EpisodeRecord, EpisodeReport};
use crate::rule::{Action, Rule};
use crate::rule_base::{RuleBase, RuleFile, RuleFileError};
use crate::rule_ga::{genetic_search, idle_unprotected, victims, weakest_unprotected};
use crate::slga::Slga;

/// The RNG of the learner: ChaCha8, seeded, serialisable, identical on every platform.
pub type CfcsRng = ChaCha8Rng;

/// Running counts, part of the saved state.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct Counters {
    /// Decisions taken (the paper's Count).
    pub steps: u64,
    /// Episodes ended.
    pub episodes: u64,
    /// Runs of the GA block.
    pub ga_runs: u64,
    /// Rules created by covering.
    pub covers: u64,
    /// Rules replaced by the rule GA.
    pub replacements: u64,
    /// Rewards refused because they were NaN or infinite.
    pub rejected_rewards: u64,
    /// SLGA alleles repaired by regulation.
    pub regulated_alleles: u64,
    /// Decisions at which no rule matched (the no-match policy decided).
    pub no_match_decisions: u64,
    /// GA runs in which bias changed the rules replaced: the rule GA's victims with the SLGA's
    /// protection differ from those it would have chosen, on the same random draws, without.
    pub bias_changed_ga_runs: u64,
    /// Rules protected by bias, summed over GA runs (divide by `ga_runs` for the mean).
    pub protected_rules: u64,
}

/// The outcome of one decision.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Decision {
    /// Index of the fired rule.
    pub rule: usize,
    /// The wheel command, normalised to [-1, 1].
    pub action: Action,
    /// The fired rule's degrees (all zero when it fired without matching).
    pub degree: MatchDegree,
    /// Whether the fired rule was created by covering at this step.
    pub covered: bool,
    /// Whether the fired rule is protected by the SLGA.
    pub biased: bool,
    /// Whether some rule matched the perception (false when the no-match policy decided).
    pub matched: bool,
}

/// The whole learner state; what [`Learner::save_json`] writes.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
struct State {
    config: CfcsConfig,
    rules: RuleBase,
    slga: Slga,
    rng: CfcsRng,
    /// The SLGA's own stream, split from the seed: the SLGA never shifts the classifier
    /// module's random numbers, so CCS differs from FCS only through what the SLGA does.
    slga_rng: CfcsRng,
    counters: Counters,
    episode: EpisodeRecord,
    observed: VecDeque<usize>,
    /// The episode's activated-rule sequence as extraction will observe it, when it observes
    /// rewarded episodes (filtered as `slga.observe_matched_only` and `slga.collapse_repeats`
    /// say).
    #[serde(default)]
    episode_sequence: Vec<usize>,
    biased: Vec<bool>,
    /// Rules activated since the last GA run (index and uid), first activation order: the
    /// niche GA's parent pool.
    #[serde(default)]
    active: Vec<(usize, u64)>,
    next_uid: u64,
    learning: bool,
}

/// A saved state that cannot be loaded.
#[derive(Debug, Error)]
pub enum StateError {
    /// Not a learner state.
    #[error("learner state is not valid JSON of the expected shape: {0}")]
    Parse(#[from] serde_json::Error),
    /// Its configuration is out of range.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// Its parts disagree (sizes, alleles, invalid genes).
    #[error("learner state is inconsistent: {0}")]
    Inconsistent(&'static str),
}

/// The coevolutionary fuzzy classifier system (or the plain FCS when the SLGA is off).
#[derive(Clone, Debug)]
pub struct Learner {
    s: State,
    matcher: Matcher,
}

impl PartialEq for Learner {
    fn eq(&self, other: &Self) -> bool {
        self.s == other.s
    }
}

impl Learner {
    /// A new learner with a random rule base and SLGA population, all drawn from `rng`.
    pub fn new(config: CfcsConfig, mut rng: CfcsRng) -> Result<Self, ConfigError> {
        config.validate()?;
        let n = config.rules.rule_count;
        let rules = RuleBase::new(
            (0..n)
                .map(|i| Rule::random(&mut rng, &config.rules, i as u64, 0))
                .collect(),
        );
        let mut slga_rng = CfcsRng::from_rng(&mut rng);
        let mut slga = Slga::random(&config.slga, n, &mut slga_rng);
        slga.stamp(&rules);
        let matcher = Matcher::new(&config);
        Ok(Self {
            s: State {
                config,
                rules,
                slga,
                rng,
                slga_rng,
                counters: Counters::default(),
                episode: EpisodeRecord::default(),
                observed: VecDeque::new(),
                episode_sequence: Vec::new(),
                biased: vec![false; n],
                active: Vec::new(),
                next_uid: n as u64,
                learning: true,
            },
            matcher,
        })
    }

    /// A new learner seeded with `seed`.
    pub fn from_seed(config: CfcsConfig, seed: u64) -> Result<Self, ConfigError> {
        Self::new(config, CfcsRng::seed_from_u64(seed))
    }

    /// The configuration.
    pub fn config(&self) -> &CfcsConfig {
        &self.s.config
    }

    /// The rule base.
    pub fn rules(&self) -> &RuleBase {
        &self.s.rules
    }

    /// The SLGA population (present but idle when the SLGA is off).
    pub fn slga(&self) -> &Slga {
        &self.s.slga
    }

    /// Counters.
    pub fn counters(&self) -> &Counters {
        &self.s.counters
    }

    /// Bias mask over the rule base: true for rules the SLGA currently protects.
    pub fn biased(&self) -> &[bool] {
        &self.s.biased
    }

    /// The observed sequence of activated rules that extraction matches against, oldest first.
    pub fn observed(&self) -> Vec<usize> {
        self.s.observed.iter().copied().collect()
    }

    /// Whether learning is on.
    pub fn learning(&self) -> bool {
        self.s.learning
    }

    /// Learning off: the learner only acts (no covering, no GA, no profit sharing, no
    /// extraction); the rule base stays exactly as loaded.
    pub fn set_learning(&mut self, on: bool) {
        self.s.learning = on;
    }

    /// Perception, matching and action selection; then, every GA interval, the GA block.
    pub fn decide(&mut self, p: &Perception) -> Decision {
        self.step(p, false).0
    }

    /// As [`Learner::decide`], with an explanation computed before the GA block can change the
    /// rule base.
    pub fn decide_explained(&mut self, p: &Perception) -> (Decision, Explanation) {
        let (d, e) = self.step(p, true);
        (d, e.expect("explanation requested"))
    }

    fn step(&mut self, p: &Perception, explain: bool) -> (Decision, Option<Explanation>) {
        self.s.counters.steps += 1;
        let hint = self.s.episode.fired.last().map(|&(i, _)| i);
        let (rule, degree, covered, matched) =
            match self.matcher.best_match_hinted(&self.s.rules, p, hint) {
                Some((i, d)) => (i, d, false, true),
                None => {
                    self.s.counters.no_match_decisions += 1;
                    let (i, d, c) = self.no_match(p);
                    (i, d, c, false)
                }
            };
        let decision = Decision {
            rule,
            action: self.s.rules[rule].action,
            degree,
            covered,
            biased: self.s.biased[rule],
            matched,
        };
        let explanation = explain.then(|| self.explanation(p, &decision));
        if self.s.learning {
            let stats = self.s.rules.stats_mut(rule);
            stats.activations += 1;
            let uid = stats.uid;
            self.s.episode.fire(rule, uid);
            if self.s.config.rule_ga.parents == Parents::Niche
                && !self.s.active.contains(&(rule, uid))
            {
                self.s.active.push((rule, uid));
            }
            let slga = &self.s.config.slga;
            if slga.enabled && slga.extraction && (matched || !slga.observe_matched_only) {
                match slga.observe {
                    Observe::All => self.observe(rule),
                    Observe::Rewarded => {
                        let seq = &mut self.s.episode_sequence;
                        if !(slga.collapse_repeats && seq.last() == Some(&rule)) {
                            seq.push(rule);
                        }
                    }
                }
            }
            if self
                .s
                .counters
                .steps
                .is_multiple_of(self.s.config.rule_ga.interval)
            {
                self.ga_block();
            }
        }
        (decision, explanation)
    }

    /// Appends a fired rule to the observed sequence, keeping its window (and collapsing a
    /// repeat of the last rule when `slga.collapse_repeats`).
    fn observe(&mut self, rule: usize) {
        let slga = &self.s.config.slga;
        if slga.collapse_repeats && self.s.observed.back() == Some(&rule) {
            return;
        }
        if self.s.observed.len() == slga.window {
            self.s.observed.pop_front();
        }
        self.s.observed.push_back(rule);
    }

    /// No rule matches: covering (when learning) or the strongest rule.
    fn no_match(&mut self, p: &Perception) -> (usize, MatchDegree, bool) {
        if self.s.learning && self.s.config.matching.no_match == NoMatchPolicy::Cover {
            if let Some((i, d)) = self.cover(p) {
                return (i, d, true);
            }
        }
        (self.strongest(), MatchDegree::default(), false)
    }

    /// Covering: a rule built around the perception replaces an idle or the weakest
    /// unprotected rule. Returns its index and degrees, or `None` when every rule is protected.
    fn cover(&mut self, p: &Perception) -> Option<(usize, MatchDegree)> {
        let (rules, biased) = (&self.s.rules, &self.s.biased);
        let idle = idle_unprotected(
            rules,
            biased,
            self.s.config.rule_ga.idle_after,
            self.s.counters.steps,
        );
        let victim = idle
            .first()
            .copied()
            .or_else(|| weakest_unprotected(rules, biased, 1).first().copied())?;
        self.s.next_uid += 1;
        let m = &self.s.config.matching;
        let action = match m.cover_action {
            CoverAction::Random => None,
            CoverAction::Default => Some(self.s.rules[self.strongest()].action),
        };
        let strength = match m.cover_strength {
            CoverStrength::Mean => self.s.rules.mean_strength(),
            CoverStrength::Initial => self.s.config.rules.initial_strength,
            CoverStrength::Minimum => self.s.rules.min_strength(),
        };
        let rule = Rule::covering(
            &mut self.s.rng,
            &self.s.config.rules,
            p,
            action,
            strength,
            self.s.next_uid,
            self.s.counters.steps,
        );
        self.s.rules.replace(victim, rule);
        self.s.counters.covers += 1;
        Some((victim, self.matcher.degree(&self.s.rules[victim], p)))
    }

    /// The strongest rule (lowest index on ties): the default that fires when nothing matches.
    fn strongest(&self) -> usize {
        *self
            .s
            .rules
            .by_strength()
            .first()
            .expect("rule base is never empty") as usize
    }

    /// The GA block of Fig. 2.
    fn ga_block(&mut self) {
        let s = &mut self.s;
        s.counters.ga_runs += 1;
        let n = s.rules.len();
        let slga = &s.config.slga;
        if slga.enabled {
            s.slga.evaluate(
                s.observed.make_contiguous(),
                &s.rules,
                slga.gamma,
                slga.regulation,
            );
            if slga.bias {
                s.biased = s
                    .slga
                    .biased_rules(slga.bias_individuals, &s.rules, slga.regulation);
            }
        }
        if slga.enabled && slga.bias {
            // What protection changed, seen on a copy of the random stream, so that measuring
            // it shifts nothing.
            let unprotected = vec![false; n];
            let step = s.counters.steps;
            let ga = &s.config.rule_ga;
            let mut without = victims(&s.rules, &unprotected, ga, step, &mut s.rng.clone());
            let mut with = victims(&s.rules, &s.biased, ga, step, &mut s.rng.clone());
            without.sort_unstable();
            with.sort_unstable();
            s.counters.bias_changed_ga_runs += (with != without) as u64;
            s.counters.protected_rules += s.biased.iter().filter(|&&b| b).count() as u64;
        }
        let pool: Vec<usize> = std::mem::take(&mut s.active)
            .into_iter()
            .filter(|&(i, uid)| s.rules[i].stats.uid == uid)
            .map(|(i, _)| i)
            .collect();
        let replaced = genetic_search(
            &mut s.rules,
            &s.biased,
            &pool,
            &s.config.rule_ga,
            &s.config.rules,
            &mut s.rng,
            &mut s.next_uid,
            s.counters.steps,
        );
        s.counters.replacements += replaced.len() as u64;
        if s.config.slga.enabled {
            s.slga.evolve(&s.config.slga, n, &mut s.slga_rng);
            s.counters.regulated_alleles += s.slga.regulate(n) as u64;
            s.slga.stamp(&s.rules);
        }
    }

    /// Adds the reward for the last decision. NaN and infinite rewards are refused (counted)
    /// and the method returns false.
    pub fn reward(&mut self, r: f64) -> bool {
        if !r.is_finite() {
            self.s.counters.rejected_rewards += 1;
            return false;
        }
        if self.s.learning {
            self.s.episode.reward(r);
        }
        true
    }

    /// Ends the episode: profit sharing over the rules activated in it.
    pub fn end_episode(&mut self) -> EpisodeReport {
        self.s.counters.episodes += 1;
        let slga = &self.s.config.slga;
        let sequence = std::mem::take(&mut self.s.episode_sequence);
        if self.s.learning
            && slga.enabled
            && slga.observe == Observe::Rewarded
            && self.s.episode.reward > 0.0
        {
            for i in sequence {
                // The episode's own sequence is already collapsed; across episodes the window
                // keeps a repeat at the seam, as `observe` decides.
                self.observe(i);
            }
        }
        let ps = &self.s.config.profit_sharing;
        self.s
            .episode
            .distribute(&mut self.s.rules, ps.credit, ps.update)
    }

    /// Explanation of a decision against the current rule base.
    fn explanation(&mut self, p: &Perception, d: &Decision) -> Explanation {
        let degrees = self.matcher.all(&self.s.rules, p);
        let selection = self.s.config.matching.selection;
        let matched: Vec<MatchedRule> = rank(&degrees, &self.s.rules, selection)
            .into_iter()
            .map(|index| MatchedRule {
                index,
                degree: degrees[index],
                strength: self.s.rules[index].strength,
                biased: self.s.biased[index],
            })
            .collect();
        let best_sequences = if self.s.config.slga.enabled {
            self.s
                .slga
                .best(self.s.config.slga.bias_individuals)
                .into_iter()
                .map(|j| {
                    let ind = &self.s.slga.population[j];
                    Sequence {
                        genes: ind.genes.clone(),
                        fitness: ind.fitness,
                        matches: ind.matches,
                    }
                })
                .collect()
        } else {
            Vec::new()
        };
        Explanation {
            step: self.s.counters.steps,
            fired: d.rule,
            action: d.action,
            covered: d.covered,
            matched,
            biased: (0..self.s.biased.len())
                .filter(|&i| self.s.biased[i])
                .collect(),
            best_sequences,
        }
    }

    /// The exact state as JSON: configuration, rules, SLGA, RNG, counters, episode in progress.
    /// A learner loaded from it continues bit-identically.
    pub fn save_json(&self) -> String {
        serde_json::to_string(&self.s)
            .expect("learner state always serialises (strengths are finite)")
    }

    /// Loads a state written by [`Learner::save_json`], checking its consistency.
    pub fn load_json(json: &str) -> Result<Self, StateError> {
        let s: State = serde_json::from_str(json)?;
        s.config.validate()?;
        let n = s.config.rules.rule_count;
        if s.rules.len() != n || s.biased.len() != n {
            return Err(StateError::Inconsistent(
                "rule base size differs from rules.rule_count",
            ));
        }
        if !s.rules.rules().iter().all(Rule::is_valid) {
            return Err(StateError::Inconsistent(
                "a rule has a gene outside its domain",
            ));
        }
        if !s.slga.alleles_valid(n) || s.observed.iter().any(|&i| i >= n) {
            return Err(StateError::Inconsistent(
                "an SLGA allele or observed rule is out of range",
            ));
        }
        if s.episode.fired.iter().any(|&(i, _)| i >= n)
            || s.active.iter().any(|&(i, _)| i >= n)
            || s.episode_sequence.iter().any(|&i| i >= n)
        {
            return Err(StateError::Inconsistent(
                "the episode names a rule out of range",
            ));
        }
        let matcher = Matcher::new(&s.config);
        Ok(Self { s, matcher })
    }

    /// Imports a rule file: its rules take indices `0..k` (fresh ids and statistics, the
    /// configured initial strength where the file gives none); the others stay.
    pub fn import_rules(&mut self, file: &RuleFile) -> Result<(), RuleFileError> {
        let capacity = self.s.rules.len();
        if file.rules.len() > capacity {
            return Err(RuleFileError::TooMany {
                got: file.rules.len(),
                capacity,
            });
        }
        for (i, e) in file.rules.iter().enumerate() {
            let strength = e.strength.unwrap_or(self.s.config.rules.initial_strength);
            let rule = Rule::new(
                e.condition(),
                e.action,
                strength,
                self.s.next_uid + 1,
                self.s.counters.steps,
            );
            if !rule.is_valid() {
                return Err(RuleFileError::InvalidRule(i));
            }
            self.s.next_uid += 1;
            self.s.rules.replace(i, rule);
        }
        Ok(())
    }
}
