//! The Symbol-Level Genetic Algorithm (paper, section 2.3): a simple GA (roulette wheel
//! selection, 2-point crossover, mutation) over fixed-length sequences of rule indices, the
//! strategic knowledge of the agent.
//!
//! Its three interactions with the classifier module live here, and each can be switched off
//! for the ablation study (`slga.extraction`, `slga.regulation`, `slga.bias`):
//! * **extraction** ([`Slga::evaluate`]): `F(j) = gamma * N_m + sum_i str_i`, where `N_m`
//!   counts the occurrences of the chromosome as a contiguous run (overlaps counted) in the
//!   observed sequence of activated rules and the sum runs over the chromosome's alleles.
//!   Without extraction nothing is observed: `N_m = 0`, and the fitness is the strength sum;
//! * **bias** ([`Slga::biased_rules`]): the rules named by the fittest individuals, which the
//!   rule GA must not replace. Without bias nothing is protected, and the classifier module
//!   runs exactly as the plain FCS;
//! * **regulation**: alleles are indices of the rule base, so the rule set regulates what they
//!   mean. Rules are replaced in place, and an allele keeps naming whatever rule holds its
//!   index: when the rule GA replaces a rule, the SLGA's knowledge follows to its successor.
//!   Without regulation an allele names the rule it was written for (its uid, stamped by
//!   [`Slga::stamp`]); once that rule is replaced the allele is dead: it matches nothing in
//!   extraction, adds no strength and protects nothing, until crossover or mutation
//!   overwrites it. [`Slga::regulate`] also repairs any allele that is out of range (after an
//!   import or a load).

use rand::Rng;
use serde::{Deserialize, Serialize};

use crate::config::SlgaConfig;
use crate::rule_base::RuleBase;

/// One SLGA individual: a sequence of rule indices and its last evaluation.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Individual {
    /// Rule indices, each below the rule base size.
    pub genes: Vec<usize>,
    /// F(j) at the last evaluation.
    pub fitness: f64,
    /// N_m at the last evaluation.
    pub matches: u32,
    /// Per allele, the uid of the rule it was written for ([`UNSTAMPED`] until
    /// [`Slga::stamp`] sees it); only the SLGA without regulation reads them.
    #[serde(default)]
    pub uids: Vec<u64>,
}

/// The uid of an allele not stamped yet: it counts as naming the rule its index holds.
pub const UNSTAMPED: u64 = u64::MAX;

impl Individual {
    /// Whether allele `k` still names the rule it was written for (always, under regulation).
    fn alive(&self, k: usize, rules: &RuleBase, regulation: bool) -> bool {
        regulation
            || self
                .uids
                .get(k)
                .is_none_or(|&u| u == UNSTAMPED || rules[self.genes[k]].stats.uid == u)
    }
}

/// The SLGA population.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Slga {
    /// Individuals, index order.
    pub population: Vec<Individual>,
}

/// `N_m`: occurrences of `genes` as a contiguous run in `observed`, overlaps counted.
pub fn count_matches(genes: &[usize], observed: &[usize]) -> u32 {
    if genes.is_empty() || observed.len() < genes.len() {
        return 0;
    }
    observed
        .windows(genes.len())
        .filter(|w| *w == genes)
        .count() as u32
}

/// Roulette-wheel selection over `weights` (shifted so the smallest counts as a small positive
/// weight; uniform when all are equal).
pub fn roulette<R: Rng + ?Sized>(weights: &[f64], rng: &mut R) -> usize {
    let min = weights.iter().copied().fold(f64::INFINITY, f64::min);
    let max = weights.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let span = max - min;
    if !span.is_finite() || span <= 0.0 {
        return rng.random_range(0..weights.len());
    }
    // The weakest keeps 1 % of the span, so every individual can be drawn.
    let shift = min - 0.01 * span;
    let total: f64 = weights.iter().map(|w| w - shift).sum();
    let mut x = rng.random_range(0.0..total);
    for (i, w) in weights.iter().enumerate() {
        x -= w - shift;
        if x < 0.0 {
            return i;
        }
    }
    weights.len() - 1
}

impl Slga {
    /// A population of random chromosomes over `rule_count` rules.
    pub fn random<R: Rng + ?Sized>(cfg: &SlgaConfig, rule_count: usize, rng: &mut R) -> Self {
        let population = (0..cfg.population)
            .map(|_| Individual {
                genes: (0..cfg.length)
                    .map(|_| rng.random_range(0..rule_count))
                    .collect(),
                fitness: 0.0,
                matches: 0,
                uids: vec![UNSTAMPED; cfg.length],
            })
            .collect();
        Self { population }
    }

    /// Stamps every allele written since the last stamp with the uid of the rule its index
    /// holds now: what the allele was written for.
    pub fn stamp(&mut self, rules: &RuleBase) {
        for ind in &mut self.population {
            ind.uids.resize(ind.genes.len(), UNSTAMPED);
            for (u, &g) in ind.uids.iter_mut().zip(&ind.genes) {
                if *u == UNSTAMPED && g < rules.len() {
                    *u = rules[g].stats.uid;
                }
            }
        }
    }

    /// Extraction: evaluates every individual against the observed activated-rule sequence
    /// (empty without extraction). Without `regulation`, a dead allele adds no strength and an
    /// individual with one matches nothing.
    pub fn evaluate(&mut self, observed: &[usize], rules: &RuleBase, gamma: f64, regulation: bool) {
        for ind in &mut self.population {
            let alive: Vec<bool> = (0..ind.genes.len())
                .map(|k| ind.alive(k, rules, regulation))
                .collect();
            ind.matches = if alive.iter().all(|&a| a) {
                count_matches(&ind.genes, observed)
            } else {
                0
            };
            let strength: f64 = ind
                .genes
                .iter()
                .zip(&alive)
                .filter(|(_, &a)| a)
                .map(|(&g, _)| rules[g].strength)
                .sum();
            ind.fitness = gamma * ind.matches as f64 + strength;
        }
    }

    /// Indices of the `k` fittest individuals (ties: lower index first).
    pub fn best(&self, k: usize) -> Vec<usize> {
        let mut order: Vec<usize> = (0..self.population.len()).collect();
        order.sort_by(|&a, &b| {
            self.population[b]
                .fitness
                .total_cmp(&self.population[a].fitness)
                .then(a.cmp(&b))
        });
        order.truncate(k);
        order
    }

    /// Bias: a mask over the rule base, true for every rule named by one of the `k` fittest
    /// individuals (by a live allele, without `regulation`).
    pub fn biased_rules(&self, k: usize, rules: &RuleBase, regulation: bool) -> Vec<bool> {
        let mut mask = vec![false; rules.len()];
        for j in self.best(k) {
            let ind = &self.population[j];
            for (a, &g) in ind.genes.iter().enumerate() {
                if ind.alive(a, rules, regulation) {
                    mask[g] = true;
                }
            }
        }
        mask
    }

    /// One generation: roulette selection on fitness, 2-point crossover, per-allele mutation
    /// to a uniformly random rule index.
    pub fn evolve<R: Rng + ?Sized>(&mut self, cfg: &SlgaConfig, rule_count: usize, rng: &mut R) {
        let weights: Vec<f64> = self.population.iter().map(|i| i.fitness).collect();
        let n = self.population.len();
        let mut next = Vec::with_capacity(n);
        while next.len() < n {
            let mut a = self.population[roulette(&weights, rng)].clone();
            let mut b = self.population[roulette(&weights, rng)].clone();
            let len = a.genes.len();
            if len >= 2 && rng.random_bool(cfg.crossover_prob) {
                // Two distinct cut points in 0..=len; the segment between them is swapped.
                let mut c1 = rng.random_range(0..=len);
                let mut c2 = rng.random_range(0..len);
                if c2 >= c1 {
                    c2 += 1;
                }
                if c1 > c2 {
                    std::mem::swap(&mut c1, &mut c2);
                }
                a.uids.resize(len, UNSTAMPED);
                b.uids.resize(len, UNSTAMPED);
                for k in c1..c2 {
                    std::mem::swap(&mut a.genes[k], &mut b.genes[k]);
                    std::mem::swap(&mut a.uids[k], &mut b.uids[k]);
                }
            }
            for child in [&mut a, &mut b] {
                child.uids.resize(child.genes.len(), UNSTAMPED);
                for (g, u) in child.genes.iter_mut().zip(child.uids.iter_mut()) {
                    if rng.random_bool(cfg.mutation_prob) {
                        *g = rng.random_range(0..rule_count);
                        *u = UNSTAMPED;
                    }
                }
                child.fitness = 0.0;
                child.matches = 0;
            }
            next.push(a);
            if next.len() < n {
                next.push(b);
            }
        }
        self.population = next;
    }

    /// Regulation: maps any allele outside `0..rule_count` back into it (modulo); returns how
    /// many were repaired.
    pub fn regulate(&mut self, rule_count: usize) -> usize {
        let mut repaired = 0;
        for ind in &mut self.population {
            ind.uids.resize(ind.genes.len(), UNSTAMPED);
            for (g, u) in ind.genes.iter_mut().zip(ind.uids.iter_mut()) {
                if *g >= rule_count {
                    *g %= rule_count;
                    *u = UNSTAMPED;
                    repaired += 1;
                }
            }
        }
        repaired
    }

    /// Whether every allele is a valid index into a rule base of `rule_count` rules.
    pub fn alleles_valid(&self, rule_count: usize) -> bool {
        self.population
            .iter()
            .all(|i| i.genes.iter().all(|&g| g < rule_count))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    /// Regulation: once rule 2 is replaced, an allele naming index 2 names the successor; without
    /// regulation it is dead (no strength, no matches, no protection) until it is rewritten.
    #[test]
    fn without_regulation_an_allele_dies_with_its_rule() {
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let mut rules = RuleBase::with_strengths(&mut rng, [5.0, 15.0, 10.0, 20.0]);
        let mut slga = Slga {
            population: vec![Individual {
                genes: vec![2, 3],
                fitness: 0.0,
                matches: 0,
                uids: Vec::new(),
            }],
        };
        slga.stamp(&rules);
        slga.evaluate(&[2, 3], &rules, 5.0, false);
        assert_eq!(
            (slga.population[0].matches, slga.population[0].fitness),
            (1, 35.0)
        );
        rules.stats_mut(2).uid = 1000;
        for regulation in [true, false] {
            slga.evaluate(&[2, 3], &rules, 5.0, regulation);
            let ind = &slga.population[0];
            let mask = slga.biased_rules(1, &rules, regulation);
            if regulation {
                assert_eq!((ind.matches, ind.fitness), (1, 35.0));
                assert_eq!(mask, vec![false, false, true, true]);
            } else {
                assert_eq!((ind.matches, ind.fitness), (0, 20.0));
                assert_eq!(mask, vec![false, false, false, true]);
            }
        }
        // Rewritten and stamped again, the allele lives.
        slga.population[0].uids[0] = UNSTAMPED;
        slga.stamp(&rules);
        slga.evaluate(&[2, 3], &rules, 5.0, false);
        assert_eq!(slga.population[0].fitness, 35.0);
    }

    /// The paper's Fig. 3: strengths {0: 5, 1: 15, 2: 10, 3: 20}, observed 2 2 3 0 1 2 2 3,
    /// gamma = 5: "0 1 2" scores 35, "2 2 3" scores 50.
    #[test]
    fn paper_fig3_example() {
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let rules = RuleBase::with_strengths(&mut rng, [5.0, 15.0, 10.0, 20.0]);
        let mut slga = Slga {
            population: vec![
                Individual {
                    genes: vec![0, 1, 2],
                    fitness: 0.0,
                    matches: 0,
                    uids: Vec::new(),
                },
                Individual {
                    genes: vec![2, 2, 3],
                    fitness: 0.0,
                    matches: 0,
                    uids: Vec::new(),
                },
            ],
        };
        slga.evaluate(&[2, 2, 3, 0, 1, 2, 2, 3], &rules, 5.0, true);
        assert_eq!(slga.population[0].matches, 1);
        assert_eq!(slga.population[0].fitness, 35.0);
        assert_eq!(slga.population[1].matches, 2);
        assert_eq!(slga.population[1].fitness, 50.0);
        assert_eq!(slga.best(1), vec![1]);
        assert_eq!(
            slga.biased_rules(1, &rules, true),
            vec![false, false, true, true]
        );
        assert_eq!(slga.biased_rules(2, &rules, true), vec![true; 4]);
    }

    #[test]
    fn matches_count_overlaps() {
        assert_eq!(count_matches(&[1, 1], &[1, 1, 1]), 2);
        assert_eq!(count_matches(&[1, 2, 3], &[1, 2]), 0);
        assert_eq!(count_matches(&[], &[1, 2]), 0);
    }

    #[test]
    fn roulette_prefers_fitter_and_handles_flat() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let w = [1.0, 1.0, 100.0];
        let hits = (0..1000).filter(|_| roulette(&w, &mut rng) == 2).count();
        assert!(hits > 900, "{hits}");
        let flat = [-4.0; 5];
        let mut seen = [0; 5];
        for _ in 0..500 {
            seen[roulette(&flat, &mut rng)] += 1;
        }
        assert!(seen.iter().all(|&s| s > 50), "{seen:?}");
    }

    #[test]
    fn evolution_keeps_size_length_and_valid_alleles() {
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let cfg = SlgaConfig {
            mutation_prob: 0.5,
            ..SlgaConfig::default()
        };
        let mut slga = Slga::random(&cfg, 7, &mut rng);
        for i in 0..50 {
            for (j, ind) in slga.population.iter_mut().enumerate() {
                ind.fitness = ((i * j) % 11) as f64;
            }
            slga.evolve(&cfg, 7, &mut rng);
            assert_eq!(slga.population.len(), cfg.population);
            assert!(slga.population.iter().all(|i| i.genes.len() == cfg.length));
            assert!(slga.alleles_valid(7));
        }
    }

    #[test]
    fn regulation_repairs_out_of_range_alleles() {
        let mut slga = Slga {
            population: vec![Individual {
                genes: vec![0, 9, 12],
                fitness: 0.0,
                matches: 0,
                uids: vec![UNSTAMPED; 3],
            }],
        };
        assert_eq!(slga.regulate(10), 1);
        assert_eq!(slga.population[0].genes, vec![0, 9, 2]);
        assert!(slga.alleles_valid(10));
    }
}
