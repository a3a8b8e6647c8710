//! The genetic search over rules in the classifier module ("GeneticSearchOfRulesInClassifier
//! Module" of the paper's Fig. 2): parents drawn by roulette on strength (from the whole rule
//! base or its niche), uniform crossover of genes, uniform or Gaussian mutation, offspring
//! replacing idle rules first, then the weakest or roulette-drawn ones. Rules the SLGA biases
//! are never replaced ("preferentially survived ... such like the elitist selection").

use rand::Rng;
use rand_distr::{Distribution, Normal};

use crate::config::{Deletion, Mutation, OffspringStrength, RuleBaseConfig, RuleGaConfig};
use crate::fuzzy::IrGene;
use crate::rule::{Action, Condition, Rule};
use crate::rule_base::RuleBase;
use crate::slga::roulette;

/// The `n` weakest rules not marked in `protected` (lowest strength, then lowest index).
pub fn weakest_unprotected(rules: &RuleBase, protected: &[bool], n: usize) -> Vec<usize> {
    let mut order: Vec<usize> = (0..rules.len()).filter(|&i| !protected[i]).collect();
    order.sort_by(|&a, &b| {
        rules[a]
            .strength
            .total_cmp(&rules[b].strength)
            .then(a.cmp(&b))
    });
    order.truncate(n);
    order
}

/// Up to `n` distinct unprotected rules drawn by roulette over weakness.
pub fn roulette_unprotected<R: Rng + ?Sized>(
    rules: &RuleBase,
    protected: &[bool],
    n: usize,
    rng: &mut R,
) -> Vec<usize> {
    let mut pool: Vec<usize> = (0..rules.len()).filter(|&i| !protected[i]).collect();
    let mut out = Vec::with_capacity(n);
    while out.len() < n && !pool.is_empty() {
        let weakness: Vec<f64> = pool.iter().map(|&i| -rules[i].strength).collect();
        let k = roulette(&weakness, rng);
        out.push(pool.swap_remove(k));
    }
    out
}

/// Unprotected rules that have never fired although they are at least `age` decision steps old
/// at `step`, oldest first (then lowest index); none when `age` is 0. A rule that never fires
/// is never reinforced or punished, so strength alone would keep it forever.
pub fn idle_unprotected(rules: &RuleBase, protected: &[bool], age: u64, step: u64) -> Vec<usize> {
    if age == 0 {
        return Vec::new();
    }
    let mut idle: Vec<usize> = (0..rules.len())
        .filter(|&i| {
            let st = &rules[i].stats;
            !protected[i] && st.activations == 0 && step.saturating_sub(st.born_at) >= age
        })
        .collect();
    idle.sort_by_key(|&i| (rules[i].stats.born_at, i));
    idle
}

/// The rules the next offspring of the GA replace: up to `cfg.offspring` unprotected rules,
/// idle ones first ([`idle_unprotected`] with `cfg.idle_after`), then as `cfg.deletion` chooses.
/// [`genetic_search`] draws them first, so a caller can see which rules protection saved by
/// calling this on a copy of the RNG with no protection.
pub fn victims<R: Rng + ?Sized>(
    rules: &RuleBase,
    protected: &[bool],
    cfg: &RuleGaConfig,
    step: u64,
    rng: &mut R,
) -> Vec<usize> {
    let mut out = idle_unprotected(rules, protected, cfg.idle_after, step);
    out.truncate(cfg.offspring);
    let rest = cfg.offspring - out.len();
    if rest == 0 {
        return out;
    }
    let mut taken = protected.to_vec();
    for &i in &out {
        taken[i] = true;
    }
    out.extend(match cfg.deletion {
        Deletion::Weakest => weakest_unprotected(rules, &taken, rest),
        Deletion::Roulette => roulette_unprotected(rules, &taken, rest, rng),
        Deletion::Tournament { size } => tournament_unprotected(rules, &taken, rest, size, rng),
    });
    out
}

/// Up to `n` distinct unprotected rules, each the weakest (then lowest index) of `size` drawn
/// uniformly with replacement from those still unprotected.
pub fn tournament_unprotected<R: Rng + ?Sized>(
    rules: &RuleBase,
    protected: &[bool],
    n: usize,
    size: usize,
    rng: &mut R,
) -> Vec<usize> {
    let mut pool: Vec<usize> = (0..rules.len()).filter(|&i| !protected[i]).collect();
    let mut out = Vec::with_capacity(n);
    while out.len() < n && !pool.is_empty() {
        let k = (0..size.max(1))
            .map(|_| rng.random_range(0..pool.len()))
            .min_by(|&a, &b| {
                rules[pool[a]]
                    .strength
                    .total_cmp(&rules[pool[b]].strength)
                    .then(pool[a].cmp(&pool[b]))
            })
            .expect("size >= 1");
        out.push(pool.swap_remove(k));
    }
    out
}

fn perturb<R: Rng + ?Sized>(x: f32, sd: f32, lo: f32, hi: f32, rng: &mut R) -> f32 {
    let step = Normal::new(0.0f32, sd).map_or(0.0, |n| n.sample(rng));
    (x + step).clamp(lo, hi)
}

/// A mutated value of gene `x` in `[lo, hi]`, as `kind` says.
fn mutate<R: Rng + ?Sized>(kind: Mutation, x: f32, sd: f32, lo: f32, hi: f32, rng: &mut R) -> f32 {
    match kind {
        Mutation::Gaussian => perturb(x, sd, lo, hi, rng),
        Mutation::Uniform => rng.random_range(lo..=hi),
    }
}

fn pick<T, R: Rng + ?Sized>(a: T, b: T, rng: &mut R) -> T {
    if rng.random_bool(0.5) {
        a
    } else {
        b
    }
}

/// Uniform crossover over the genes (six IR genes, pyramid position, colour vector, two
/// wheels), then per-gene mutation.
fn offspring<R: Rng + ?Sized>(
    a: &Rule,
    b: &Rule,
    cfg: &RuleGaConfig,
    rb: &RuleBaseConfig,
    rng: &mut R,
) -> (Condition, Action) {
    let (mut cond, mut act) = (a.condition, a.action);
    if rng.random_bool(cfg.crossover_prob) {
        for k in 0..cond.ir.len() {
            cond.ir[k] = pick(a.condition.ir[k], b.condition.ir[k], rng);
        }
        let (pa, pb) = (a.condition.camera, b.condition.camera);
        let pos = pick((pa.u, pa.v), (pb.u, pb.v), rng);
        cond.camera.u = pos.0;
        cond.camera.v = pos.1;
        cond.camera.colour = pick(pa.colour, pb.colour, rng);
        act.left = pick(a.action.left, b.action.left, rng);
        act.right = pick(a.action.right, b.action.right, rng);
    }
    let (pm, sd, kind) = (cfg.mutation_prob, cfg.mutation_sd, cfg.mutation);
    for g in cond.ir.iter_mut() {
        if rng.random_bool(pm) {
            *g = if rng.random_bool(rb.dont_care_prob) {
                IrGene::DontCare
            } else {
                match *g {
                    IrGene::At(c) => IrGene::At(mutate(kind, c, sd, 0.0, 1.0, rng)),
                    IrGene::DontCare => IrGene::At(rng.random_range(0.0..=1.0)),
                }
            };
        }
    }
    let cam = &mut cond.camera;
    for x in [&mut cam.u, &mut cam.v] {
        if rng.random_bool(pm) {
            *x = mutate(kind, *x, sd, 0.0, 1.0, rng);
        }
    }
    for x in cam.colour.iter_mut() {
        if rng.random_bool(pm) {
            *x = mutate(kind, *x, sd, 0.0, 1.0, rng);
        }
    }
    for x in [&mut act.left, &mut act.right] {
        if rng.random_bool(pm) {
            *x = mutate(kind, *x, 2.0 * sd, -1.0, 1.0, rng);
        }
    }
    (cond, act)
}

/// One run of the rule GA. Creates up to `cfg.offspring` rules, each replacing one of the
/// weakest unprotected rules in place; returns the replaced indices. `next_uid` hands out rule
/// ids; `step` is the creation time recorded in the offspring.
/// `pool` is the rules parents may come from (all of them when empty): under a niche GA the
/// rules activated since the last GA run.
#[allow(clippy::too_many_arguments)]
pub fn genetic_search<R: Rng + ?Sized>(
    rules: &mut RuleBase,
    protected: &[bool],
    pool: &[usize],
    cfg: &RuleGaConfig,
    rb: &RuleBaseConfig,
    rng: &mut R,
    next_uid: &mut u64,
    step: u64,
) -> Vec<usize> {
    let victims = victims(rules, protected, cfg, step, rng);
    let all: Vec<usize>;
    let pool = if pool.is_empty() {
        all = (0..rules.len()).collect();
        &all
    } else {
        pool
    };
    let strengths: Vec<f64> = pool.iter().map(|&i| rules[i].strength).collect();
    let children: Vec<Rule> = victims
        .iter()
        .map(|_| {
            let (a, b) = (
                pool[roulette(&strengths, rng)],
                pool[roulette(&strengths, rng)],
            );
            let (cond, act) = offspring(&rules[a], &rules[b], cfg, rb, rng);
            let strength = match cfg.offspring_strength {
                OffspringStrength::Initial => rb.initial_strength,
                OffspringStrength::ParentsMean => 0.5 * (rules[a].strength + rules[b].strength),
            };
            *next_uid += 1;
            Rule::new(cond, act, strength, *next_uid, step)
        })
        .collect();
    for (&v, child) in victims.iter().zip(children) {
        rules.replace(v, child);
    }
    victims
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::CfcsConfig;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn base(rng: &mut ChaCha8Rng, n: usize) -> RuleBase {
        RuleBase::with_strengths(rng, (0..n).map(|i| i as f64))
    }

    #[test]
    fn replaces_weakest_and_spares_protected() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let mut rules = base(&mut rng, 10);
        let mut protected = vec![false; 10];
        protected[0] = true;
        protected[2] = true;
        let mut uid = 100;
        let cfg = RuleGaConfig {
            offspring: 3,
            ..CfcsConfig::paper_literal().rule_ga
        };
        let replaced = genetic_search(
            &mut rules,
            &protected,
            &[],
            &cfg,
            &RuleBaseConfig::default(),
            &mut rng,
            &mut uid,
            7,
        );
        assert_eq!(replaced, vec![1, 3, 4]);
        assert_eq!(rules.len(), 10);
        assert_eq!(rules[0].stats.uid, 0);
        assert_eq!(rules[2].stats.uid, 2);
        assert_eq!(uid, 103);
        for &i in &replaced {
            assert!(rules[i].stats.uid > 100 && rules[i].stats.born_at == 7);
            assert!(rules[i].is_valid());
        }
    }

    #[test]
    fn roulette_deletion_spares_protected_and_prefers_weak() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let rules = base(&mut rng, 10);
        let mut protected = vec![false; 10];
        protected[0] = true;
        let mut hits = [0u32; 10];
        for _ in 0..2000 {
            let v = roulette_unprotected(&rules, &protected, 2, &mut rng);
            assert_eq!(v.len(), 2);
            assert_ne!(v[0], v[1]);
            for i in v {
                hits[i] += 1;
            }
        }
        assert_eq!(hits[0], 0, "protected rule deleted");
        assert!(
            hits[1] > hits[9] * 3,
            "weak rules should be likelier victims: {hits:?}"
        );
        assert!(
            hits[9] > 0,
            "strong rules remain possible victims: {hits:?}"
        );
    }

    #[test]
    fn tournament_deletion_spares_protected_and_scales_with_size() {
        let mut rng = ChaCha8Rng::seed_from_u64(6);
        let rules = base(&mut rng, 10);
        let mut protected = vec![false; 10];
        protected[0] = true;
        let mut weakest_hits = [0u32; 3];
        for (k, size) in [1, 3, 10].into_iter().enumerate() {
            for _ in 0..2000 {
                let v = tournament_unprotected(&rules, &protected, 2, size, &mut rng);
                assert_eq!(v.len(), 2);
                assert_ne!(v[0], v[1]);
                assert!(!v.contains(&0), "protected rule deleted");
                weakest_hits[k] += v.contains(&1) as u32;
            }
        }
        // Uniform (size 1): rule 1 is one of 2 victims among 9 about 22% of the time; bigger
        // tournaments pick the weakest more often.
        assert!((300..600).contains(&weakest_hits[0]), "{weakest_hits:?}");
        assert!(weakest_hits[0] < weakest_hits[1] && weakest_hits[1] < weakest_hits[2]);
    }

    /// Offspring of one parent with itself, every gene mutated, as `kind` says; the spread of
    /// their left wheels and colour reds.
    fn mutated_spread(kind: Mutation) -> (f32, f32) {
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let rb = RuleBaseConfig::default();
        let mut parent = Rule::random(&mut rng, &rb, 0, 0);
        parent.action.left = 0.9;
        parent.condition.camera.colour[0] = 0.9;
        let cfg = RuleGaConfig {
            mutation_prob: 1.0,
            mutation_sd: 0.01,
            mutation: kind,
            ..RuleGaConfig::default()
        };
        let (mut left, mut red) = ((f32::MAX, f32::MIN), (f32::MAX, f32::MIN));
        for _ in 0..200 {
            let (cond, act) = offspring(&parent, &parent, &cfg, &rb, &mut rng);
            left = (left.0.min(act.left), left.1.max(act.left));
            let r = cond.camera.colour[0];
            red = (red.0.min(r), red.1.max(r));
            assert!(Rule::new(cond, act, 0.0, 1, 0).is_valid());
        }
        (left.1 - left.0, red.1 - red.0)
    }

    #[test]
    fn uniform_mutation_reaches_the_whole_range_and_gaussian_stays_near_the_parent() {
        let (left, red) = mutated_spread(Mutation::Gaussian);
        assert!(
            left < 0.2 && red < 0.1,
            "gaussian steps of sd 0.01: {left} {red}"
        );
        let (left, red) = mutated_spread(Mutation::Uniform);
        assert!(
            left > 1.8 && red > 0.9,
            "uniform redraws over [-1, 1] and [0, 1]: {left} {red}"
        );
    }

    #[test]
    fn everything_protected_replaces_nothing() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let mut rules = base(&mut rng, 4);
        let before = rules.clone();
        let mut uid = 4;
        let replaced = genetic_search(
            &mut rules,
            &[true; 4],
            &[],
            &RuleGaConfig::default(),
            &RuleBaseConfig::default(),
            &mut rng,
            &mut uid,
            0,
        );
        assert!(replaced.is_empty());
        assert_eq!(rules, before);
    }
}
