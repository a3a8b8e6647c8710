//! Every tunable of the learner in one serde-(de)serialisable structure.
//!
//! The paper publishes none of its parameters. Every default below is our choice; each is
//! documented with the reason, and `docs/PARAMETERS.md` records the study behind them.

use serde::{Deserialize, Serialize};
use thiserror::Error;

/// How membership degrees are combined into one matching score.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TNorm {
    /// Zadeh's minimum: the score is the worst-matching part. Default, the classic FCS choice.
    Min,
    /// Algebraic product: every part lowers the score.
    Product,
}

impl TNorm {
    /// Combines two degrees in [0, 1].
    #[inline]
    pub fn apply(self, a: f32, b: f32) -> f32 {
        match self {
            TNorm::Min => a.min(b),
            TNorm::Product => a * b,
        }
    }
}

/// How the reward of an episode is shared among the rules activated in it.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum CreditFunction {
    /// The paper's rule: every activated rule gets `sum_t r_t / |E|`, `|E|` the number of
    /// distinct rules activated in the episode.
    Equal,
    /// Classic geometric profit sharing: the rule fired `k` steps before the episode's end gets
    /// `sum_t r_t * ratio^k` per firing. With `ratio <= 1/(L+1)` (L the number of rules that
    /// can compete in a state) it satisfies Miyazaki's rationality theorem.
    Geometric {
        /// Decay per step back from the end of the episode, in (0, 1].
        ratio: f64,
    },
    /// Every activated rule gets the episode's whole return `sum_t r_t` (A(i, E) = |E|). With
    /// [`StrengthUpdate::Averaged`] a strength then estimates the return of the episodes the
    /// rule takes part in, whatever the number of other rules in them; the equal share would
    /// make a rule look better the more rules it fails alongside.
    Return,
}

/// What inference does when no rule matches the perception at all (every score is 0).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum NoMatchPolicy {
    /// Covering, the usual LCS answer: the weakest unprotected rule is replaced by a rule built
    /// around the current perception with a random action, and that rule fires.
    Cover,
    /// The rule with the highest strength fires (lowest index on ties); nothing is created.
    Strongest,
}

/// The action a covering rule starts with.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CoverAction {
    /// A uniformly random action (Wilson's XCS).
    Random,
    /// The action of the default rule, the one [`NoMatchPolicy::Strongest`] would fire: covering
    /// then changes nothing the robot does, it only gives the situation a rule of its own that
    /// profit sharing and the GA can refine (an exception under Holland's default hierarchy).
    Default,
}

/// The strength a covering rule starts with.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CoverStrength {
    /// The mean strength of the rule base.
    Mean,
    /// `rules.initial_strength`, as a random rule or an offspring.
    Initial,
    /// The lowest strength in the rule base: the new rule is the least trusted, so under
    /// [`Selection::Bid`] it fires where nothing better matches, and earns the rest.
    Minimum,
}

/// How action selection ranks the rules that match ("ActionSelectionFromMatchedRules", Fig. 2).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Selection {
    /// The literal reading of section 2.2: the rule with the best matching score fires;
    /// strength only breaks ties. A rule's strength then never decides what the robot does.
    BestMatch,
    /// A Holland-style bid: the rule with the highest `degree * max(strength, floor)` fires
    /// (ties: strength, then the lower index). The matching score still gates (a rule that does
    /// not match cannot fire), but among matched rules the ones profit sharing has reinforced
    /// win, as in Holland's bidding (Induction, the paper's reference 1).
    Bid {
        /// Weight of every rule whose strength is below it, > 0: such rules still fire, ranked
        /// by degree, when nothing better matches.
        floor: f64,
    },
    /// The strongest rule of the match set fires (ties: the higher score, then the lower
    /// index), as in ZCS. The match set is the alpha-cut of the scores relative to the best:
    /// every rule scoring at least `cut` times the best score. `cut = 1` is the literal reading
    /// ([`Selection::BestMatch`]); `cut = 0` admits every rule that matches at all.
    Strongest {
        /// Relative cut in [0, 1].
        cut: f32,
    },
}

impl Selection {
    /// The factor a rule's matching score is multiplied by to rank it, always > 0 (1 but for
    /// [`Selection::Bid`]; [`Selection::Strongest`] ranks by strength inside its match set).
    #[inline]
    pub fn weight(self, strength: f64) -> f64 {
        match self {
            Selection::BestMatch | Selection::Strongest { .. } => 1.0,
            Selection::Bid { floor } => strength.max(floor),
        }
    }
}

/// How profit sharing changes a credited rule's strength.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum StrengthUpdate {
    /// The paper's `Str_i = Str_i + Delta_i`: strengths accumulate without bound.
    Cumulative,
    /// `Str_i = Str_i + rate * (Delta_i - Str_i)`: the strength is a running average of the
    /// rule's shares (Widrow-Hoff, as in ZCS and XCS), so it stays on the scale of one
    /// episode's reward and old credit fades.
    Averaged {
        /// Learning rate in (0, 1].
        rate: f64,
    },
}

/// Shapes of the fuzzy numbers and initialisation of the rule base.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RuleBaseConfig {
    /// Number of rules; fixed for the life of the learner, so rule indices are stable.
    pub rule_count: usize,
    /// Half-width of the IR triangles on the normalised reading in [0, 1].
    pub ir_half_width: f32,
    /// Probability that an IR gene is the don't-care symbol at initialisation and in covering.
    pub dont_care_prob: f64,
    /// Probability that an IR gene that is not don't care starts at 0, "nothing near", at
    /// initialisation (else its location is uniform in [0, 1]). IR readings are 0 except within
    /// 5 cm of a solid, so a uniform location of 0.3 or more can never match open space.
    pub ir_far_prob: f64,
    /// Half-width of the camera pyramid along the image column axis (image width = 1).
    pub pyramid_half_width_u: f32,
    /// Half-width of the camera pyramid along the image row axis (image height = 1).
    pub pyramid_half_width_v: f32,
    /// Half-width of the colour triangle in the L-infinity RGB distance (channels in [0, 1]).
    pub colour_half_width: f32,
    /// Strength of every rule at initialisation and of covering rules.
    pub initial_strength: f64,
}

impl Default for RuleBaseConfig {
    fn default() -> Self {
        Self {
            rule_count: 100,
            ir_half_width: 0.3,
            dont_care_prob: 0.7,
            ir_far_prob: 0.0,
            pyramid_half_width_u: 0.3,
            pyramid_half_width_v: 0.5,
            colour_half_width: 0.35,
            initial_strength: 0.0,
        }
    }
}

/// Matching and action selection.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MatchingConfig {
    /// T-norm combining the seven condition parts (and, inside the pyramid, position and colour).
    pub t_norm: TNorm,
    /// What happens when every rule scores 0.
    pub no_match: NoMatchPolicy,
    /// How matched rules are ranked.
    pub selection: Selection,
    /// The action of a covering rule.
    pub cover_action: CoverAction,
    /// The strength of a covering rule.
    pub cover_strength: CoverStrength,
}

impl Default for MatchingConfig {
    fn default() -> Self {
        Self {
            t_norm: TNorm::Min,
            no_match: NoMatchPolicy::Cover,
            selection: Selection::Strongest { cut: 0.0 },
            cover_action: CoverAction::Random,
            cover_strength: CoverStrength::Initial,
        }
    }
}

/// Profit sharing at the end of each episode.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ProfitSharingConfig {
    /// The credit function A(i, E); the paper's equal share by default.
    pub credit: CreditFunction,
    /// How a credited rule's strength changes.
    pub update: StrengthUpdate,
}

impl Default for ProfitSharingConfig {
    fn default() -> Self {
        Self {
            credit: CreditFunction::Equal,
            update: StrengthUpdate::Averaged { rate: 0.1 },
        }
    }
}

/// The strength an offspring of the rule GA starts with.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum OffspringStrength {
    /// `rules.initial_strength`: a new rule has to earn its strength. Default: with the paper's
    /// cumulative profit sharing, inherited strengths grow without bound and a bad offspring of
    /// strong parents would survive (and act) for dozens of failed episodes.
    Initial,
    /// The mean of its parents' strengths (Goldberg's simple classifier system).
    ParentsMean,
}

/// How the rule GA changes a gene it mutates (each gene with `rule_ga.mutation_prob`). An IR
/// gene first becomes don't care with `rules.dont_care_prob` either way.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Mutation {
    /// A Gaussian step (`rule_ga.mutation_sd` on condition genes, twice that on the wheels),
    /// clamped to the gene's range: a local search around the parents.
    Gaussian,
    /// The gene is drawn anew, uniformly over its range (Michalewicz's uniform mutation; the
    /// real-coded counterpart of a binary GA's bit flip and of XCS's mutation to a random
    /// action). Offspring of a rule base whose colours and actions have converged can still
    /// reach any colour, position and action in one mutation.
    Uniform,
}

/// How the rule GA chooses the rules its offspring replace (never a rule biased by the SLGA).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Deletion {
    /// The weakest unprotected rules, deterministically.
    Weakest,
    /// Roulette over weakness (`max strength - strength`, plus 1 % of the span): weak rules
    /// are likely victims, strong ones possible, so protection by bias matters.
    Roulette,
    /// Tournament: `size` unprotected rules drawn uniformly, the weakest of them replaced. The
    /// size sets the pressure: 1 is uniform deletion, large sizes approach `weakest`; small
    /// ones reach mid-ranked rules, so protection by bias matters.
    Tournament {
        /// Rules per tournament, at least 1.
        size: usize,
    },
}

/// Where the rule GA draws its parents from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Parents {
    /// The whole rule base (a panmictic GA).
    Panmictic,
    /// The rules activated since the last GA run (a niche GA, as in Booker's and Wilson's
    /// classifier systems): offspring resemble rules that match the situations the robot
    /// meets, so the rule base keeps covering them. Panmictic when none fired.
    Niche,
}

/// The genetic search over rules in the classifier module.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RuleGaConfig {
    /// The GA block of Fig. 2 runs every this many decision steps.
    pub interval: u64,
    /// Offspring created (and weakest unprotected rules replaced) per GA run.
    pub offspring: usize,
    /// Probability that two parents are recombined (uniform crossover per gene).
    pub crossover_prob: f64,
    /// Probability that each gene of an offspring is mutated.
    pub mutation_prob: f64,
    /// Standard deviation of a mutation's Gaussian step on a gene (genes live in [0, 1] or
    /// [-1, 1]).
    pub mutation_sd: f32,
    /// How a mutated gene changes.
    pub mutation: Mutation,
    /// Strength of a new offspring.
    pub offspring_strength: OffspringStrength,
    /// Which rules the offspring replace.
    pub deletion: Deletion,
    /// Where parents come from.
    pub parents: Parents,

    /// Ageing: a rule that has never fired this many decision steps after its creation is
    /// replaced (by offspring and by covering) before any other. 0 switches it off.
    pub idle_after: u64,
}

impl Default for RuleGaConfig {
    fn default() -> Self {
        Self {
            interval: 300,
            offspring: 2,
            crossover_prob: 0.8,
            mutation_prob: 0.1,
            mutation_sd: 0.15,
            mutation: Mutation::Uniform,
            offspring_strength: OffspringStrength::Initial,
            deletion: Deletion::Roulette,
            parents: Parents::Niche,
            idle_after: 3000,
        }
    }
}

/// Which activated-rule sequences extraction observes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Observe {
    /// Every decision, as it happens.
    All,
    /// The sequences of episodes that earned a positive total reward, appended when they end:
    /// the "effective" sequences the paper's SLGA searches for. Default: observing failures
    /// too makes the most frequently fired rules, bad ones included, the fittest and biased.
    Rewarded,
}

/// The Symbol-Level GA over sequences of rule indices.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SlgaConfig {
    /// Off gives the plain FCS baseline on the same engine: no extraction, no bias, no SLGA.
    pub enabled: bool,
    /// Individuals in the population.
    pub population: usize,
    /// Chromosome length (rule indices per individual).
    pub length: usize,
    /// gamma in F(j) = gamma * N_m + sum of strengths.
    pub gamma: f64,
    /// Probability of 2-point crossover per pair.
    pub crossover_prob: f64,
    /// Probability of mutating each allele to a random rule index.
    pub mutation_prob: f64,
    /// Length of the observed sequence of activated rules that extraction matches against.
    pub window: usize,
    /// Which sequences are observed.
    pub observe: Observe,
    /// Leave out of the observed sequence the decisions at which no rule matched (the
    /// no-match policy's firings are not activations of a rule by the situation).
    pub observe_matched_only: bool,
    /// Collapse consecutive firings of the same rule into one activation: at 10 decisions per
    /// second the raw sequence is long runs of one rule, so `N_m` would count dwell time.
    pub collapse_repeats: bool,
    /// Number of the fittest individuals whose rules are protected from the rule GA (bias).
    pub bias_individuals: usize,
    /// Extraction, the first of the paper's three interactions: the fitness of an individual
    /// counts its occurrences `N_m` in the observed sequence of activated rules. Off (an
    /// ablation): nothing is observed, and `F(j)` is the sum of its rules' strengths.
    pub extraction: bool,
    /// Regulation: an allele is an index of the rule base, so when the rule GA replaces a rule
    /// the allele names its successor. Off (an ablation): an allele names the rule it was
    /// written for, and is dead once that rule is replaced (see [`crate::slga`]).
    pub regulation: bool,
    /// Bias: the rules of the fittest individuals are protected from the rule GA. Off (an
    /// ablation): nothing is protected, and the classifier module runs exactly as the FCS.
    pub bias: bool,
}

impl Default for SlgaConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            population: 20,
            length: 3,
            gamma: 5.0,
            crossover_prob: 0.8,
            mutation_prob: 0.05,
            window: 300,
            observe: Observe::Rewarded,
            observe_matched_only: true,
            collapse_repeats: true,
            bias_individuals: 3,
            extraction: true,
            regulation: true,
            bias: true,
        }
    }
}

/// The whole learner configuration.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, Default)]
#[serde(default, deny_unknown_fields)]
pub struct CfcsConfig {
    /// Rule base shape and initialisation.
    pub rules: RuleBaseConfig,
    /// Matching and action selection.
    pub matching: MatchingConfig,
    /// Profit sharing.
    pub profit_sharing: ProfitSharingConfig,
    /// Genetic search over rules.
    pub rule_ga: RuleGaConfig,
    /// Symbol-Level GA.
    pub slga: SlgaConfig,
}

/// A configuration value outside its domain.
#[derive(Debug, Error, PartialEq)]
#[error("invalid configuration: {field} = {value}: {reason}")]
pub struct ConfigError {
    /// Dotted path of the offending field.
    pub field: &'static str,
    /// The value, printed.
    pub value: String,
    /// What the domain is.
    pub reason: &'static str,
}

fn check(
    ok: bool,
    field: &'static str,
    value: impl ToString,
    reason: &'static str,
) -> Result<(), ConfigError> {
    if ok {
        Ok(())
    } else {
        Err(ConfigError {
            field,
            value: value.to_string(),
            reason,
        })
    }
}

fn prob(p: f64) -> bool {
    (0.0..=1.0).contains(&p)
}

fn width(w: f32) -> bool {
    w.is_finite() && w > 0.0
}

impl CfcsConfig {
    /// The literal reading of the paper, as this project shipped it before the learning study
    /// of `docs/PARAMETERS.md`: the best-matching rule fires whatever its strength
    /// ([`Selection::BestMatch`]), strengths accumulate ([`StrengthUpdate::Cumulative`]), the
    /// strongest rule fires when nothing matches, a panmictic rule GA replaces the weakest
    /// rules, and extraction observes the raw activation sequence. `configs/paper-literal.toml`
    /// is this configuration (tested).
    pub fn paper_literal() -> Self {
        let mut c = Self::default();
        c.rules.pyramid_half_width_u = 0.2;
        c.rules.pyramid_half_width_v = 0.3;
        c.rules.initial_strength = 10.0;
        c.matching.selection = Selection::BestMatch;
        c.matching.no_match = NoMatchPolicy::Strongest;
        c.matching.cover_action = CoverAction::Random;
        c.matching.cover_strength = CoverStrength::Mean;
        c.profit_sharing.update = StrengthUpdate::Cumulative;
        c.rule_ga.parents = Parents::Panmictic;
        c.rule_ga.deletion = Deletion::Weakest;
        c.rule_ga.idle_after = 0;
        c.rule_ga.mutation = Mutation::Gaussian;
        c.slga.observe_matched_only = false;
        c.slga.collapse_repeats = false;
        c
    }

    /// The plain FCS baseline: the same configuration with the SLGA switched off.
    pub fn fcs(mut self) -> Self {
        self.slga.enabled = false;
        self
    }

    /// Checks every field's domain. The learner refuses a configuration that fails it.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let r = &self.rules;
        check(
            r.rule_count >= 2,
            "rules.rule_count",
            r.rule_count,
            "at least 2",
        )?;
        check(
            width(r.ir_half_width),
            "rules.ir_half_width",
            r.ir_half_width,
            "finite and > 0",
        )?;
        check(
            prob(r.dont_care_prob),
            "rules.dont_care_prob",
            r.dont_care_prob,
            "in [0, 1]",
        )?;
        check(
            prob(r.ir_far_prob),
            "rules.ir_far_prob",
            r.ir_far_prob,
            "in [0, 1]",
        )?;
        check(
            width(r.pyramid_half_width_u),
            "rules.pyramid_half_width_u",
            r.pyramid_half_width_u,
            "finite and > 0",
        )?;
        check(
            width(r.pyramid_half_width_v),
            "rules.pyramid_half_width_v",
            r.pyramid_half_width_v,
            "finite and > 0",
        )?;
        check(
            width(r.colour_half_width),
            "rules.colour_half_width",
            r.colour_half_width,
            "finite and > 0",
        )?;
        check(
            r.initial_strength.is_finite(),
            "rules.initial_strength",
            r.initial_strength,
            "finite",
        )?;
        if let CreditFunction::Geometric { ratio } = self.profit_sharing.credit {
            check(
                ratio > 0.0 && ratio <= 1.0,
                "profit_sharing.credit.ratio",
                ratio,
                "in (0, 1]",
            )?;
        }
        if let StrengthUpdate::Averaged { rate } = self.profit_sharing.update {
            check(
                rate > 0.0 && rate <= 1.0,
                "profit_sharing.update.rate",
                rate,
                "in (0, 1]",
            )?;
        }
        match self.matching.selection {
            Selection::Bid { floor } => check(
                floor.is_finite() && floor > 0.0,
                "matching.selection.floor",
                floor,
                "finite and > 0",
            )?,
            Selection::Strongest { cut } => check(
                (0.0..=1.0).contains(&cut),
                "matching.selection.cut",
                cut,
                "in [0, 1]",
            )?,
            Selection::BestMatch => {}
        }
        let g = &self.rule_ga;
        check(
            g.interval >= 1,
            "rule_ga.interval",
            g.interval,
            "at least 1",
        )?;
        check(
            g.offspring <= r.rule_count,
            "rule_ga.offspring",
            g.offspring,
            "at most rules.rule_count",
        )?;
        check(
            prob(g.crossover_prob),
            "rule_ga.crossover_prob",
            g.crossover_prob,
            "in [0, 1]",
        )?;
        check(
            prob(g.mutation_prob),
            "rule_ga.mutation_prob",
            g.mutation_prob,
            "in [0, 1]",
        )?;
        check(
            g.mutation_sd.is_finite() && g.mutation_sd >= 0.0,
            "rule_ga.mutation_sd",
            g.mutation_sd,
            "finite and >= 0",
        )?;
        if let Deletion::Tournament { size } = g.deletion {
            check(size >= 1, "rule_ga.deletion.size", size, "at least 1")?;
        }
        let s = &self.slga;
        check(
            s.population >= 2,
            "slga.population",
            s.population,
            "at least 2",
        )?;
        check(s.length >= 1, "slga.length", s.length, "at least 1")?;
        check(
            s.gamma.is_finite() && s.gamma >= 0.0,
            "slga.gamma",
            s.gamma,
            "finite and >= 0",
        )?;
        check(
            prob(s.crossover_prob),
            "slga.crossover_prob",
            s.crossover_prob,
            "in [0, 1]",
        )?;
        check(
            prob(s.mutation_prob),
            "slga.mutation_prob",
            s.mutation_prob,
            "in [0, 1]",
        )?;
        check(
            s.window >= s.length,
            "slga.window",
            s.window,
            "at least slga.length",
        )?;
        check(
            s.bias_individuals <= s.population,
            "slga.bias_individuals",
            s.bias_individuals,
            "at most slga.population",
        )?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_round_trip() {
        let c = CfcsConfig::default();
        c.validate().unwrap();
        let json = serde_json::to_string(&c).unwrap();
        let back: CfcsConfig = serde_json::from_str(&json).unwrap();
        assert_eq!(c, back);
    }

    #[test]
    fn partial_file_takes_defaults() {
        let c: CfcsConfig = serde_json::from_str(r#"{"slga": {"gamma": 2.5}}"#).unwrap();
        assert_eq!(c.slga.gamma, 2.5);
        assert_eq!(c.rules, RuleBaseConfig::default());
    }

    #[test]
    fn unknown_field_is_refused() {
        assert!(serde_json::from_str::<CfcsConfig>(r#"{"slga": {"gama": 2.5}}"#).is_err());
    }

    #[test]
    fn bad_values_are_refused_with_field_name() {
        let mut c = CfcsConfig::default();
        c.rule_ga.mutation_prob = 1.5;
        assert_eq!(c.validate().unwrap_err().field, "rule_ga.mutation_prob");
        let mut c = CfcsConfig::default();
        c.rules.ir_half_width = f32::NAN;
        assert_eq!(c.validate().unwrap_err().field, "rules.ir_half_width");
        let mut c = CfcsConfig::default();
        c.profit_sharing.credit = CreditFunction::Geometric { ratio: 0.0 };
        assert!(c.validate().is_err());
    }

    #[test]
    fn fcs_switches_slga_off_only() {
        let c = CfcsConfig::default().fcs();
        assert!(!c.slga.enabled);
        assert_eq!(c.rules, RuleBaseConfig::default());
    }
}
