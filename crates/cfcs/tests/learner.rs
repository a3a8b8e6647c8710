//! Learner-level tests: the Fig. 2 loop, determinism, exact save/load, import/export, learning
//! off, and property tests of the invariants.

use cfcs::config::{RuleBaseConfig, Selection};
use cfcs::matching::{best_of, Matcher};
use cfcs::pyramid::{Pyramid, PyramidScratch, PyramidShape};
use cfcs::rule_base::RuleFile;
use cfcs::{CfcsConfig, Image, Learner, Perception, Rule, RuleBase, TNorm};
use proptest::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A perception with a random background, a few random blobs and random IR readings.
fn random_perception(rng: &mut ChaCha8Rng) -> Perception {
    let (w, h) = (80, 60);
    let bg: [u8; 3] = rng.random();
    let mut img = Image::from_rgb(w, h, bg.repeat(w * h)).unwrap();
    for _ in 0..rng.random_range(0..4) {
        let c: [u8; 3] = rng.random();
        let (x0, y0) = (rng.random_range(0..w), rng.random_range(0..h));
        for y in y0..(y0 + rng.random_range(1..15)).min(h) {
            for x in x0..(x0 + rng.random_range(1..15)).min(w) {
                img.set_pixel(x, y, c);
            }
        }
    }
    let ir = std::array::from_fn(|_| {
        if rng.random_bool(0.7) {
            0.0
        } else {
            rng.random()
        }
    });
    Perception::new(ir, img).unwrap()
}

/// Runs `episodes` episodes of `steps` decisions with rewards drawn from the learner's own
/// stream of perceptions (a deterministic toy world).
fn run(learner: &mut Learner, world: &mut ChaCha8Rng, episodes: usize, steps: usize) -> Vec<usize> {
    let mut fired = Vec::new();
    for _ in 0..episodes {
        for _ in 0..steps {
            let p = random_perception(world);
            let d = learner.decide(&p);
            fired.push(d.rule);
            // Reward "turn left when something is on the left".
            let r = if d.action.right > d.action.left && p.ir()[0] > 0.0 {
                1.0
            } else {
                0.0
            };
            learner.reward(r);
        }
        learner.end_episode();
    }
    fired
}

fn small_config() -> CfcsConfig {
    let mut c = CfcsConfig::default();
    c.rules.rule_count = 30;
    c.rule_ga.interval = 7;
    c.slga.window = 40;
    c
}

#[test]
fn same_seed_same_run_different_seed_different_run() {
    let mut a = Learner::from_seed(small_config(), 1).unwrap();
    let mut b = Learner::from_seed(small_config(), 1).unwrap();
    let mut c = Learner::from_seed(small_config(), 2).unwrap();
    let fa = run(&mut a, &mut ChaCha8Rng::seed_from_u64(9), 5, 40);
    let fb = run(&mut b, &mut ChaCha8Rng::seed_from_u64(9), 5, 40);
    let fc = run(&mut c, &mut ChaCha8Rng::seed_from_u64(9), 5, 40);
    assert_eq!(fa, fb);
    assert_eq!(a.save_json(), b.save_json());
    assert_ne!(fa, fc);
}

#[test]
fn save_and_load_mid_episode_continues_bit_identically() {
    let mut world_a = ChaCha8Rng::seed_from_u64(4);
    let mut a = Learner::from_seed(small_config(), 3).unwrap();
    run(&mut a, &mut world_a, 3, 50);
    // Stop in the middle of an episode, between a decision and its reward.
    let p = random_perception(&mut world_a);
    a.decide(&p);
    let saved = a.save_json();
    let mut world_b = world_a.clone();
    let mut b = Learner::load_json(&saved).unwrap();
    assert_eq!(a, b);
    a.reward(0.5);
    b.reward(0.5);
    a.end_episode();
    b.end_episode();
    let fa = run(&mut a, &mut world_a, 4, 50);
    let fb = run(&mut b, &mut world_b, 4, 50);
    assert_eq!(fa, fb);
    assert_eq!(a.save_json(), b.save_json());
    assert!(a.counters().ga_runs > 0 && a.counters().replacements > 0);
}

#[test]
fn inconsistent_state_is_refused() {
    let a = Learner::from_seed(small_config(), 3).unwrap();
    let json = a.save_json();
    let bad = json.replacen("\"rule_count\":30", "\"rule_count\":31", 1);
    assert!(Learner::load_json(&bad).is_err());
    assert!(Learner::load_json("{}").is_err());
    assert!(Learner::load_json(&json[..json.len() / 2]).is_err());
}

#[test]
fn fcs_baseline_never_uses_the_slga() {
    let mut l = Learner::from_seed(small_config().fcs(), 5).unwrap();
    let before = l.slga().clone();
    run(&mut l, &mut ChaCha8Rng::seed_from_u64(1), 5, 40);
    assert_eq!(l.slga(), &before);
    assert!(l.biased().iter().all(|b| !b));
    assert!(l.counters().ga_runs > 0);
}

#[test]
fn ccs_protects_rules_named_by_best_individuals() {
    let mut l = Learner::from_seed(small_config(), 5).unwrap();
    let mut world = ChaCha8Rng::seed_from_u64(1);
    run(&mut l, &mut world, 3, 40);
    let protected: Vec<(usize, u64)> = (0..l.rules().len())
        .filter(|&i| l.biased()[i])
        .map(|i| (i, l.rules()[i].stats.uid))
        .collect();
    assert!(!protected.is_empty());
    // Until the next GA block re-evaluates, the biased rules must survive everything: run
    // exactly up to (not including) the next GA step's re-evaluation, through covering too.
    let to_next = 7 - (l.counters().steps % 7) - 1;
    for _ in 0..to_next {
        l.decide(&random_perception(&mut world));
    }
    let p = random_perception(&mut world);
    l.decide(&p); // this step runs the GA block, whose rule GA respects the fresh bias
    for &(i, uid) in &protected {
        if l.biased()[i] {
            assert_eq!(l.rules()[i].stats.uid, uid, "biased rule {i} was replaced");
        }
    }
}

#[test]
fn explanation_agrees_with_decision() {
    for selection in [Selection::BestMatch, Selection::Strongest { cut: 0.0 }] {
        let mut c = small_config();
        c.matching.selection = selection;
        let mut l = Learner::from_seed(c, 8).unwrap();
        let mut world = ChaCha8Rng::seed_from_u64(2);
        run(&mut l, &mut world, 2, 30);
        for _ in 0..20 {
            let p = random_perception(&mut world);
            let before = l.rules().clone();
            let (d, e) = l.decide_explained(&p);
            assert_eq!(e.fired, d.rule);
            assert_eq!(e.action, d.action);
            assert_eq!(d.matched || d.covered, !e.matched.is_empty());
            if d.matched || d.covered {
                // A covering rule is made to match the perception it was made for.
                assert_eq!(e.matched[0].index, d.rule);
                assert_eq!(e.matched[0].degree, d.degree);
            } else {
                // Nothing matched: the strongest rule fired and the explanation lists no match.
                let max = before
                    .rules()
                    .iter()
                    .map(|r| r.strength)
                    .fold(f64::MIN, f64::max);
                assert_eq!(before[d.rule].strength, max);
            }
            if d.covered {
                continue;
            }
            // The order is the selection's, on the rule base the decision saw.
            let mut m = Matcher::new(l.config());
            let degrees: Vec<_> = before.rules().iter().map(|r| m.degree(r, &p)).collect();
            assert_eq!(
                e.matched.iter().map(|m| m.index).collect::<Vec<_>>(),
                cfcs::matching::rank(&degrees, &before, selection)
            );
            assert_eq!(e.best_sequences.len(), l.config().slga.bias_individuals);
        }
    }
}

#[test]
fn covering_fires_a_rule_that_matches() {
    let mut c = small_config();
    c.matching.no_match = cfcs::NoMatchPolicy::Cover;
    c.rules.dont_care_prob = 0.0;
    c.rules.colour_half_width = 0.01;
    let mut l = Learner::from_seed(c, 1).unwrap();
    // A uniform image in a colour no random rule is likely to be within 0.01 of.
    let p = Perception::new(
        [0.3; 6],
        Image::from_rgb(80, 60, [7, 250, 3].repeat(4800)).unwrap(),
    )
    .unwrap();
    let d = l.decide(&p);
    assert!(d.covered);
    assert!(d.degree.total > 0.0);
    assert_eq!(l.counters().covers, 1);
    // The covering rule now matches, so the same perception needs no new cover.
    let d2 = l.decide(&p);
    assert!(!d2.covered);
    assert_eq!(d2.rule, d.rule);
}

#[test]
fn learning_off_leaves_the_rule_base_alone() {
    let mut l = Learner::from_seed(small_config(), 2).unwrap();
    l.set_learning(false);
    let rules = l.rules().clone();
    run(&mut l, &mut ChaCha8Rng::seed_from_u64(3), 3, 40);
    assert_eq!(l.rules(), &rules);
    assert_eq!(l.counters().ga_runs, 0);
}

#[test]
fn export_import_round_trip_and_hand_written_rules() {
    let mut a = Learner::from_seed(small_config(), 2).unwrap();
    run(&mut a, &mut ChaCha8Rng::seed_from_u64(3), 2, 40);
    let file = RuleFile::from_json(&a.rules().to_file().to_json()).unwrap();
    let mut b = Learner::from_seed(small_config(), 99).unwrap();
    b.import_rules(&file).unwrap();
    for (ra, rb) in a.rules().rules().iter().zip(b.rules().rules()) {
        assert_eq!(ra.condition, rb.condition);
        assert_eq!(ra.action, rb.action);
        assert_eq!(ra.strength, rb.strength);
    }
    let hand = RuleFile::from_json(
        r##"{"format": "cfcs-rules/1", "rules": [{"ir": ["#","#","#","#","#","#"],
        "camera": {"u": 0.5, "v": 0.5, "colour": [1.0, 1.0, 0.5]}, "action": {"left": 1.0, "right": 1.0}}]}"##,
    )
    .unwrap();
    b.import_rules(&hand).unwrap();
    assert_eq!(b.rules()[0].strength, b.config().rules.initial_strength);
    assert_eq!(b.rules()[0].action.left, 1.0);
    let mut tiny = Learner::from_seed(
        {
            let mut c = small_config();
            c.rules.rule_count = 2;
            c
        },
        1,
    )
    .unwrap();
    assert!(tiny.import_rules(&file).is_err());
}

/// The activations extraction sees of these decisions: matched firings only, consecutive
/// repeats collapsed (the defaults), or all of them (the literal preset).
fn extracted(decisions: &[cfcs::Decision], filtered: bool) -> Vec<usize> {
    let mut out: Vec<usize> = Vec::new();
    for d in decisions {
        if filtered && (!d.matched || out.last() == Some(&d.rule)) {
            continue;
        }
        out.push(d.rule);
    }
    out
}

#[test]
fn extraction_observes_rewarded_episodes_only_by_default() {
    for (config, filtered) in [
        (small_config(), true),
        (
            CfcsConfig {
                rules: small_config().rules,
                rule_ga: small_config().rule_ga,
                slga: small_config().slga,
                ..CfcsConfig::paper_literal()
            },
            false,
        ),
    ] {
        let mut c = config;
        c.slga.collapse_repeats = filtered;
        c.slga.observe_matched_only = filtered;
        let mut l = Learner::from_seed(c.clone(), 2).unwrap();
        let mut world = ChaCha8Rng::seed_from_u64(0);
        let mut decisions = Vec::new();
        for _ in 0..5 {
            decisions.push(l.decide(&random_perception(&mut world)));
        }
        l.reward(-1.0);
        l.end_episode();
        assert!(l.observed().is_empty(), "a failed episode is not observed");
        // Repeats: the same perception several times in a row mostly fires the same rule.
        let p = random_perception(&mut world);
        for k in 0..8 {
            let q = if k % 3 == 0 {
                random_perception(&mut world)
            } else {
                p.clone()
            };
            decisions.push(l.decide(&q));
        }
        l.reward(3.0);
        l.end_episode();
        let expected = extracted(&decisions[5..], filtered);
        assert_eq!(l.observed(), expected);
        if filtered {
            assert!(expected.windows(2).all(|w| w[0] != w[1]));
        } else {
            assert_eq!(expected.len(), 8);
        }
        c.slga.observe = cfcs::config::Observe::All;
        let mut all = Learner::from_seed(c, 2).unwrap();
        let mut seen = Vec::new();
        for _ in 0..5 {
            seen.push(all.decide(&random_perception(&mut world)));
        }
        assert_eq!(all.observed(), extracted(&seen, filtered));
    }
}

#[test]
fn without_bias_ccs_is_exactly_fcs() {
    // The SLGA has its own random stream and acts on the classifier module only through bias:
    // with no biased individuals, CCS and FCS take identical decisions.
    let mut c = small_config();
    c.slga.bias_individuals = 0;
    let mut ccs = Learner::from_seed(c.clone(), 11).unwrap();
    let mut fcs = Learner::from_seed(c.fcs(), 11).unwrap();
    let fa = run(&mut ccs, &mut ChaCha8Rng::seed_from_u64(5), 6, 40);
    let fb = run(&mut fcs, &mut ChaCha8Rng::seed_from_u64(5), 6, 40);
    assert_eq!(fa, fb);
    assert_eq!(ccs.rules(), fcs.rules());
    assert!(ccs.counters().ga_runs > 10);
}

#[test]
fn non_finite_rewards_are_refused() {
    let mut l = Learner::from_seed(small_config(), 2).unwrap();
    let p = random_perception(&mut ChaCha8Rng::seed_from_u64(0));
    l.decide(&p);
    assert!(!l.reward(f64::NAN));
    assert!(!l.reward(f64::INFINITY));
    assert!(l.reward(1.0));
    let rep = l.end_episode();
    assert_eq!(rep.reward, 1.0);
    assert_eq!(l.counters().rejected_rewards, 2);
}

fn shape(t: TNorm) -> PyramidShape {
    let c = RuleBaseConfig::default();
    PyramidShape {
        half_u: c.pyramid_half_width_u,
        half_v: c.pyramid_half_width_v,
        half_colour: c.colour_half_width,
        t_norm: t,
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn memberships_are_in_unit_interval(seed in any::<u64>(), x in -2.0f32..3.0, c in 0.0f32..=1.0, w in 0.01f32..2.0) {
        let m = cfcs::fuzzy::triangle(x, c, w);
        prop_assert!((0.0..=1.0).contains(&m));
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let p = random_perception(&mut rng);
        let pyr = Pyramid { u: rng.random(), v: rng.random(), colour: rng.random() };
        let mut s = PyramidScratch::default();
        for t in [TNorm::Min, TNorm::Product] {
            let d = pyr.degree_above(&p, &shape(t), 0.0, &mut s);
            prop_assert!((0.0..=1.0).contains(&d));
            let exact = pyr.degree_naive(&p, &shape(t));
            prop_assert_eq!(d, exact);
            // Above a floor: exact when the degree reaches it, below it otherwise.
            let floor: f32 = rng.random();
            let above = pyr.degree_above(&p, &shape(t), floor, &mut s);
            if exact >= floor {
                prop_assert_eq!(above, exact);
            } else {
                prop_assert!(above < floor);
            }
        }
    }

    #[test]
    fn best_match_is_the_argmax_of_all_scores(seed in any::<u64>(), product in any::<bool>(), kind in 0..5u8) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut cfg = CfcsConfig::default();
        cfg.matching.t_norm = if product { TNorm::Product } else { TNorm::Min };
        cfg.matching.selection = match kind {
            0 => Selection::BestMatch,
            1 => Selection::Bid { floor: 0.5 },
            2 => Selection::Strongest { cut: 0.0 },
            3 => Selection::Strongest { cut: 0.6 },
            _ => Selection::Strongest { cut: 1.0 },
        };
        let bid = kind > 0;
        cfg.rules.dont_care_prob = 0.8;
        let mut rules = RuleBase::new((0..60).map(|i| {
            let mut r = Rule::random(&mut rng, &cfg.rules, i, 0);
            // Many strength ties, some below the floor.
            r.strength = rng.random_range(-1..3) as f64 * if bid { 1.5 } else { 1.0 };
            r
        }).collect());
        let mut m = Matcher::new(&cfg);
        for _ in 0..5 {
            let p = random_perception(&mut rng);
            let fast = m.best_match(&rules, &p).map(|(i, _)| i);
            let all = m.all(&rules, &p);
            prop_assert_eq!(fast, best_of(&all, &rules, cfg.matching.selection));
            if kind == 4 {
                // The literal reading and a cut of 1 are the same selection.
                let mut lc = cfg.clone();
                lc.matching.selection = Selection::BestMatch;
                let literal = Matcher::new(&lc).best_match(&rules, &p).map(|(i, _)| i);
                prop_assert_eq!(fast, literal);
            }
            let hint = rng.random_range(0..70); // sometimes out of range: ignored
            prop_assert_eq!(m.best_match_hinted(&rules, &p, Some(hint)).map(|(i, _)| i), fast);
            prop_assert!(all.iter().all(|d| (0.0..=1.0).contains(&d.total)));
            // Strengths change between decisions (as at an episode's end): the scan by
            // strength follows them.
            for _ in 0..10 {
                let i = rng.random_range(0..rules.len());
                rules.get_mut(i).strength = rng.random_range(-1..4) as f64;
            }
            if rng.random_bool(0.5) {
                let mut r = Rule::random(&mut rng, &cfg.rules, 99, 0);
                r.strength = 3.0;
                rules.replace(rng.random_range(0..rules.len()), r);
            }
        }
    }

    #[test]
    fn invariants_hold_under_hostile_rewards(seed in any::<u64>(), slga in any::<bool>(), rewards in proptest::collection::vec(prop_oneof![
        -1e300f64..1e300, Just(f64::NAN), Just(f64::INFINITY), Just(f64::MAX), Just(-f64::MAX), Just(0.0)], 1..40)) {
        let mut cfg = small_config();
        cfg.slga.enabled = slga;
        let mut l = Learner::from_seed(cfg, seed).unwrap();
        let mut world = ChaCha8Rng::seed_from_u64(seed ^ 1);
        for (k, r) in rewards.iter().enumerate() {
            for _ in 0..5 {
                l.decide(&random_perception(&mut world));
                l.reward(*r);
            }
            if k % 3 == 2 {
                l.end_episode();
            }
        }
        l.end_episode();
        prop_assert_eq!(l.rules().len(), 30);
        prop_assert!(l.rules().rules().iter().all(|r| r.strength.is_finite() && r.is_valid()));
        prop_assert!(l.slga().alleles_valid(30));
        prop_assert_eq!(l.slga().population.len(), l.config().slga.population);
        // The state always saves and reloads (no NaN anywhere).
        let back = Learner::load_json(&l.save_json()).unwrap();
        prop_assert_eq!(&back, &l);
    }
}

/// A learner whose rule `k` is the weakest by far and whose SLGA names only rule `k` (every
/// individual is `k k k`), or no rule at all when `bias` is false (no biased individuals). Its
/// rule GA runs at the next decision and deletes the weakest rules; when `unmatchable`, no rule
/// can match a perception with IR readings at 0 (every rule wants an IR reading of 1).
fn rigged(k: usize, bias: bool, unmatchable: bool) -> Learner {
    let mut c = small_config();
    c.rule_ga.interval = 1;
    c.rule_ga.deletion = cfcs::config::Deletion::Weakest;
    c.rule_ga.idle_after = 0;
    if !bias {
        c.slga.bias_individuals = 0;
    }
    let l = Learner::from_seed(c, 4).unwrap();
    let mut v: serde_json::Value = serde_json::from_str(&l.save_json()).unwrap();
    for (i, r) in v["rules"]["rules"]
        .as_array_mut()
        .unwrap()
        .iter_mut()
        .enumerate()
    {
        r["strength"] = serde_json::json!(if i == k { -1000.0 } else { 5.0 + i as f64 });
        if unmatchable {
            r["condition"]["ir"] = serde_json::json!([1.0, 1.0, 1.0, 1.0, 1.0, 1.0]);
        }
    }
    for ind in v["slga"]["population"].as_array_mut().unwrap() {
        ind["genes"] = serde_json::json!([k, k, k]);
    }
    // Covering reads the bias of the last GA block; set it as that block would have.
    v["biased"][k] = serde_json::json!(bias);
    Learner::load_json(&v.to_string()).unwrap()
}

#[test]
fn bias_saves_the_weakest_rule_from_the_rule_ga() {
    let k = 3;
    let p = random_perception(&mut ChaCha8Rng::seed_from_u64(9));
    for bias in [true, false] {
        let mut l = rigged(k, bias, false);
        let uid = l.rules()[k].stats.uid;
        let before = l.counters().replacements;
        l.decide(&p); // step 1: the GA block runs (interval 1)
        assert_eq!(l.counters().ga_runs, 1);
        assert_eq!(l.counters().replacements, before + 2);
        assert_eq!(
            l.biased()[k],
            bias,
            "the SLGA names rule {k} only when biasing"
        );
        let survived = l.rules()[k].stats.uid == uid;
        assert_eq!(
            survived, bias,
            "the weakest rule survives the GA exactly when the SLGA protects it"
        );
        // Protection changed the victims, and the learner counted it.
        assert_eq!(l.counters().bias_changed_ga_runs, bias as u64);
    }
}

#[test]
fn bias_saves_the_weakest_rule_from_covering() {
    let k = 5;
    // IR readings 0: no rule (all want 1) matches, so the learner covers.
    let img = Image::from_rgb(80, 60, [90, 90, 90].repeat(4800)).unwrap();
    let p = Perception::new([0.0; 6], img).unwrap();
    for bias in [true, false] {
        let mut c = rigged(k, bias, true).config().clone();
        c.rule_ga.interval = 1000; // no GA block at this step: covering alone
        let mut v: serde_json::Value =
            serde_json::from_str(&rigged(k, bias, true).save_json()).unwrap();
        v["config"] = serde_json::to_value(&c).unwrap();
        let mut l = Learner::load_json(&v.to_string()).unwrap();
        let uid = l.rules()[k].stats.uid;
        let d = l.decide(&p);
        assert!(d.covered && !d.matched);
        assert_eq!(l.counters().covers, 1);
        assert_eq!(
            l.rules()[k].stats.uid == uid,
            bias,
            "covering replaces the weakest rule unless the SLGA protects it"
        );
        assert_eq!(d.rule == k, !bias);
    }
}
