//! The inference engine's matching: the score of every rule against a perception, and the
//! best-matching rule whose action is carried out (paper, section 2.2: "selecting the
//! supported action value of rule with the best matching score").
//!
//! The matching score of a rule is the t-norm of its seven condition degrees: six IR triangles
//! (don't care = 1) and the camera pyramid. Ties on the score go to the stronger rule, then to
//! the lower index, so that selection is deterministic without drawing random numbers. When
//! every score is 0, no rule matches and [`best_match`](Matcher::best_match) returns `None`;
//! the learner then applies its [`NoMatchPolicy`](crate::config::NoMatchPolicy).

use std::cmp::Ordering;
use std::collections::BinaryHeap;

use serde::{Deserialize, Serialize};

use crate::config::{CfcsConfig, Selection, TNorm};
use crate::perception::Perception;
use crate::pyramid::{PyramidScratch, PyramidShape};
use crate::rule::Rule;
use crate::rule_base::RuleBase;

/// How well one rule matches one perception.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MatchDegree {
    /// T-norm of the six IR degrees.
    pub ir: f32,
    /// Degree of the camera pyramid.
    pub camera: f32,
    /// The matching score, `T(ir, camera)`.
    pub total: f32,
}

impl MatchDegree {
    /// The paper's Fig. 8 classification of a fired rule: a "photo rule" when its camera part
    /// decides the matching score (under the min t-norm, the smaller degree binds; a rule whose
    /// IR genes are all don't care is a photo rule), an "IR rule" when its IR part does.
    pub fn is_photo(&self) -> bool {
        self.camera <= self.ir
    }
}

/// The matching machinery: fuzzy shapes and reusable buffers.
#[derive(Clone, Debug)]
pub struct Matcher {
    shape: PyramidShape,
    ir_half_width: f32,
    t_norm: TNorm,
    selection: Selection,
    scratch: PyramidScratch,
    /// Scan order of the bids: (bound on the bid, IR degree, index).
    by_bound: Vec<Candidate>,
}

impl Matcher {
    /// A matcher for a configuration.
    pub fn new(cfg: &CfcsConfig) -> Self {
        Self {
            shape: PyramidShape {
                half_u: cfg.rules.pyramid_half_width_u,
                half_v: cfg.rules.pyramid_half_width_v,
                half_colour: cfg.rules.colour_half_width,
                t_norm: cfg.matching.t_norm,
            },
            ir_half_width: cfg.rules.ir_half_width,
            t_norm: cfg.matching.t_norm,
            selection: cfg.matching.selection,
            scratch: PyramidScratch::default(),
            by_bound: Vec::new(),
        }
    }

    /// T-norm of the six IR degrees of `rule`.
    #[inline]
    pub fn ir_degree(&self, rule: &Rule, p: &Perception) -> f32 {
        rule.condition
            .ir
            .iter()
            .zip(p.ir())
            .fold(1.0, |acc, (g, &x)| {
                self.t_norm.apply(acc, g.membership(x, self.ir_half_width))
            })
    }

    /// The exact degrees of one rule.
    pub fn degree(&mut self, rule: &Rule, p: &Perception) -> MatchDegree {
        let ir = self.ir_degree(rule, p);
        let camera = rule
            .condition
            .camera
            .degree_above(p, &self.shape, 0.0, &mut self.scratch);
        MatchDegree {
            ir,
            camera,
            total: self.t_norm.apply(ir, camera),
        }
    }

    /// The exact degrees of every rule, in index order (for explanations; slower than
    /// [`Matcher::best_match`]).
    pub fn all(&mut self, rules: &RuleBase, p: &Perception) -> Vec<MatchDegree> {
        rules.rules().iter().map(|r| self.degree(r, p)).collect()
    }

    /// The rule that fires and its degrees, or `None` when every score is 0: the highest
    /// score times the rule's selection weight ([`Selection::weight`]; 1 under the paper's
    /// best-match reading), ties to the stronger rule, then the lower index.
    ///
    /// Branch and bound: a rule's score cannot exceed its IR degree, so the camera part is only
    /// computed for rules whose IR degree can still beat the best bid, and then only above
    /// the floor that bid implies. The result equals [`best_of`] over [`Matcher::all`]
    /// (property-tested).
    pub fn best_match(&mut self, rules: &RuleBase, p: &Perception) -> Option<(usize, MatchDegree)> {
        self.best_match_hinted(rules, p, None)
    }

    /// As [`Matcher::best_match`], evaluating rule `hint` first (typically the rule that fired
    /// at the previous step: perceptions change slowly, so it sets a high floor early and prunes
    /// more). The result does not depend on the hint: the tie rule is a total order.
    pub fn best_match_hinted(
        &mut self,
        rules: &RuleBase,
        p: &Perception,
        hint: Option<usize>,
    ) -> Option<(usize, MatchDegree)> {
        best_match_hinted_dispatched(self, rules, p, hint)
    }

    /// The body of [`Matcher::best_match_hinted`], inlined into each target's version
    /// (`best_match_hinted_dispatched`). Called directly, it is the baseline version that the
    /// tests compare the dispatched one with.
    #[inline(always)]
    fn best_match_hinted_frame(
        &mut self,
        rules: &RuleBase,
        p: &Perception,
        hint: Option<usize>,
    ) -> Option<(usize, MatchDegree)> {
        match self.selection {
            Selection::Strongest { cut } => {
                let threshold = if cut > 0.0 {
                    let (_, best) = self.best_bid(rules, p, hint, 1.0)?;
                    if cut >= 1.0 {
                        best.total
                    } else {
                        best.total * cut
                    }
                } else {
                    f32::MIN_POSITIVE
                };
                self.strongest_above(rules, p, threshold)
            }
            _ => self.best_bid(rules, p, hint, 0.0),
        }
    }

    /// The highest bid (score times weight; the weight forced to 1 when `unit` is 1). Inlined
    /// into each target's version of [`Matcher::best_match_hinted`].
    #[inline(always)]
    fn best_bid(
        &mut self,
        rules: &RuleBase,
        p: &Perception,
        hint: Option<usize>,
        unit: f64,
    ) -> Option<(usize, MatchDegree)> {
        // (index, degrees, bid)
        let mut best: Option<(usize, MatchDegree, f64)> = None;
        let hint = hint.filter(|&h| h < rules.len());
        // The hint first, then the other rules by decreasing bound `IR degree * weight`: the
        // bid cannot exceed it, so a strong early match lets the camera's branch and bound
        // prune more and ends the scan at the first rule whose bound is below the best bid. The
        // tie rule is a total order, so the order changes nothing but the work.
        let mut by_bound = std::mem::take(&mut self.by_bound);
        by_bound.clear();
        let literal = unit == 1.0 || self.selection == Selection::BestMatch;
        let selection = self.selection;
        let weight = |rule: &Rule| {
            if literal {
                1.0
            } else {
                selection.weight(rule.strength)
            }
        };
        for (i, rule) in rules.rules().iter().enumerate() {
            let ir = self.ir_degree(rule, p);
            if ir > 0.0 && Some(i) != hint {
                by_bound.push(Candidate {
                    key: ir as f64 * weight(rule),
                    ir,
                    index: i,
                });
            }
        }
        // A heap rather than a sort: the scan usually ends after a few rules.
        let mut by_bound = BinaryHeap::from(by_bound);
        let mut hinted = hint.map(|h| {
            let ir = self.ir_degree(&rules[h], p);
            Candidate {
                key: ir as f64 * weight(&rules[h]),
                ir,
                index: h,
            }
        });
        while let Some(Candidate { key, ir, index: i }) = hinted.take().or_else(|| by_bound.pop()) {
            let rule = &rules[i];
            let best_bid = best.map_or(0.0, |(_, _, b)| b);
            if ir <= 0.0 {
                continue;
            }
            if key < best_bid {
                if Some(i) == hint {
                    continue;
                }
                break;
            }
            let w = weight(rule);
            // The camera degree this rule needs to tie the best bid.
            let needed = if literal {
                best_bid as f32
            } else {
                // A hair below the exact quotient so that rounding never hides a tie.
                (best_bid / w) as f32 * (1.0 - 1e-6)
            };
            let camera = rule.condition.camera.degree_above(
                p,
                &self.shape,
                self.camera_floor(needed, ir),
                &mut self.scratch,
            );
            let total = self.t_norm.apply(ir, camera);
            if total <= 0.0 {
                continue;
            }
            let bid = total as f64 * w;
            if best.is_none_or(|(j, _, b)| beats(bid, rule.strength, i, b, rules[j].strength, j)) {
                best = Some((i, MatchDegree { ir, camera, total }, bid));
            }
        }
        self.by_bound = by_bound.into_vec();
        best.map(|(i, d, _)| (i, d))
    }

    /// The camera degree below which a rule with this IR degree cannot reach the score
    /// `needed` (a hair lower under the product, so that rounding never hides a tie).
    #[inline]
    fn camera_floor(&self, needed: f32, ir: f32) -> f32 {
        match self.t_norm {
            TNorm::Min => needed,
            TNorm::Product => needed / ir * (1.0 - 1e-6),
        }
    }

    /// The strongest rule scoring at least `threshold` (> 0); ties to the higher score, then
    /// the lower index. Rules are visited by decreasing strength ([`RuleBase::by_strength`]),
    /// and the scan ends at the first rule weaker than the one found. Inlined as
    /// [`Matcher::best_bid`] is.
    #[inline(always)]
    fn strongest_above(
        &mut self,
        rules: &RuleBase,
        p: &Perception,
        threshold: f32,
    ) -> Option<(usize, MatchDegree)> {
        let mut best: Option<(usize, MatchDegree)> = None;
        for &i in rules.by_strength() {
            let (i, rule) = (i as usize, &rules[i as usize]);
            if best.is_some_and(|(j, _)| rules[j].strength > rule.strength) {
                break;
            }
            let ir = self.ir_degree(rule, p);
            if !matches!(
                ir.partial_cmp(&threshold),
                Some(Ordering::Greater | Ordering::Equal)
            ) {
                continue; // below the threshold (or NaN, which no reading gives)
            }
            // Among equal strengths only a higher score than the best found can win.
            let needed = best.map_or(threshold, |(_, d)| d.total.max(threshold));
            let camera = rule.condition.camera.degree_above(
                p,
                &self.shape,
                self.camera_floor(needed, ir),
                &mut self.scratch,
            );
            let total = self.t_norm.apply(ir, camera);
            if total >= threshold && total > 0.0 && best.is_none_or(|(_, d)| total > d.total) {
                best = Some((i, MatchDegree { ir, camera, total }));
            }
        }
        best
    }
}

/// A rule waiting to be scored, ordered for the scan: a higher key first, then the lower index.
/// A total order, so the heap yields the rules in the sorted order whatever its layout.
#[derive(Clone, Copy, Debug)]
struct Candidate {
    /// The bound on the bid the scan goes down by.
    key: f64,
    /// The rule's IR degree.
    ir: f32,
    /// The rule's index.
    index: usize,
}

impl Ord for Candidate {
    fn cmp(&self, other: &Self) -> Ordering {
        self.key
            .total_cmp(&other.key)
            .then(other.index.cmp(&self.index))
    }
}

impl PartialOrd for Candidate {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

impl PartialEq for Candidate {
    fn eq(&self, other: &Self) -> bool {
        self.cmp(other) == Ordering::Equal
    }
}

impl Eq for Candidate {}

/// The tie rule as a total order: a higher bid wins, then a higher strength, then the lower
/// index.
#[inline]
fn beats(bid: f64, strength: f64, i: usize, best_bid: f64, best_strength: f64, j: usize) -> bool {
    bid > best_bid
        || (bid == best_bid && (strength > best_strength || (strength == best_strength && i < j)))
}

/// The rule that fires given a full list of degrees, under the selection and its tie rule;
/// the reference [`Matcher::best_match`] is tested against.
pub fn best_of(degrees: &[MatchDegree], rules: &RuleBase, selection: Selection) -> Option<usize> {
    rank(degrees, rules, selection).first().copied()
}

/// Every matching rule (score > 0) in the order action selection prefers them: the first fires.
/// Under [`Selection::Strongest`] the match set comes first, by strength, then score, then
/// index; the other matching rules follow by score. Otherwise by bid, strength, index.
pub fn rank(degrees: &[MatchDegree], rules: &RuleBase, selection: Selection) -> Vec<usize> {
    let mut order: Vec<usize> = (0..degrees.len())
        .filter(|&i| degrees[i].total > 0.0)
        .collect();
    match selection {
        Selection::Strongest { cut } => {
            let best = order
                .iter()
                .map(|&i| degrees[i].total)
                .fold(0.0f32, f32::max);
            let threshold = if cut >= 1.0 { best } else { best * cut };
            let inside = |i: usize| degrees[i].total >= threshold;
            order.sort_by(|&a, &b| {
                inside(b)
                    .cmp(&inside(a))
                    .then_with(|| {
                        if inside(a) && inside(b) {
                            rules[b].strength.total_cmp(&rules[a].strength)
                        } else {
                            std::cmp::Ordering::Equal
                        }
                    })
                    .then(degrees[b].total.total_cmp(&degrees[a].total))
                    .then(a.cmp(&b))
            });
        }
        _ => {
            let bid = |i: usize| degrees[i].total as f64 * selection.weight(rules[i].strength);
            order.sort_by(|&a, &b| {
                bid(b)
                    .total_cmp(&bid(a))
                    .then(rules[b].strength.total_cmp(&rules[a].strength))
                    .then(a.cmp(&b))
            });
        }
    }
    order
}

/// [`Matcher::best_match_hinted`], compiled once per target and chosen at run time on the first
/// call (see ARCHITECTURE, "Targets"): the same results on every target.
#[multiversion::multiversion(targets("x86_64+avx+avx2"))]
fn best_match_hinted_dispatched(
    this: &mut Matcher,
    rules: &RuleBase,
    p: &Perception,
    hint: Option<usize>,
) -> Option<(usize, MatchDegree)> {
    this.best_match_hinted_frame(rules, p, hint)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fuzzy::IrGene;
    use crate::perception::Image;
    use crate::pyramid::Pyramid;
    use crate::rule::{Action, Condition};

    fn rule(ir: [IrGene; 6], colour: [f32; 3], strength: f64) -> Rule {
        Rule::new(
            Condition {
                ir,
                camera: Pyramid {
                    u: 0.5,
                    v: 0.5,
                    colour,
                },
            },
            Action {
                left: 1.0,
                right: 1.0,
            },
            strength,
            0,
            0,
        )
    }

    fn grey_perception(ir: [f32; 6]) -> Perception {
        let img = Image::from_rgb(8, 8, vec![128; 8 * 8 * 3]).unwrap();
        Perception::new(ir, img).unwrap()
    }

    const DC: [IrGene; 6] = [IrGene::DontCare; 6];
    const GREY: [f32; 3] = [128.0 / 255.0; 3];

    /// The matcher chosen for this machine's CPU and the baseline one pick the same rule with
    /// the same degrees, under every selection and t-norm, on random rule bases and images.
    #[test]
    fn dispatched_equals_baseline() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let selections = [
            Selection::BestMatch,
            Selection::Bid { floor: 0.5 },
            Selection::Strongest { cut: 0.0 },
            Selection::Strongest { cut: 0.7 },
            Selection::Strongest { cut: 1.0 },
        ];
        for case in 0..200 {
            let mut cfg = CfcsConfig::default();
            cfg.matching.selection = selections[case % selections.len()];
            cfg.matching.t_norm = if case % 2 == 0 {
                TNorm::Min
            } else {
                TNorm::Product
            };
            let rules = RuleBase::new(
                (0..60)
                    .map(|uid| {
                        let mut r = Rule::random(&mut rng, &cfg.rules, uid, 0);
                        r.strength = rng.random_range(0.0..4.0);
                        r
                    })
                    .collect(),
            );
            // A dark image with a few coloured blocks, as the camera sees walls and the light.
            let (w, h) = (80, 60);
            let mut img = Image::black(w, h);
            for _ in 0..4 {
                let c = [rng.random(), rng.random(), rng.random()];
                let (x0, y0) = (rng.random_range(0..w), rng.random_range(0..h));
                for y in y0..(y0 + rng.random_range(1..20)).min(h) {
                    for x in x0..(x0 + rng.random_range(1..30)).min(w) {
                        img.set_pixel(x, y, c);
                    }
                }
            }
            let ir = std::array::from_fn(|_| rng.random_range(0.0..1.0));
            let p = Perception::new(ir, img).unwrap();
            let hint = rng
                .random_bool(0.5)
                .then(|| rng.random_range(0..rules.len()));
            let (mut a, mut b) = (Matcher::new(&cfg), Matcher::new(&cfg));
            assert_eq!(
                a.best_match_hinted(&rules, &p, hint),
                b.best_match_hinted_frame(&rules, &p, hint),
                "case {case}"
            );
        }
    }

    #[test]
    fn best_rule_wins() {
        let mut m = Matcher::new(&CfcsConfig::paper_literal());
        let mut ir = DC;
        ir[2] = IrGene::At(0.9);
        let rules = RuleBase::new(vec![
            rule(DC, [0.0; 3], 1.0),
            rule(ir, GREY, 1.0),
            rule(DC, GREY, 1.0),
        ]);
        let p = grey_perception([0.0, 0.0, 0.8, 0.0, 0.0, 0.0]);
        let (i, d) = m.best_match(&rules, &p).unwrap();
        // Rule 1's IR degree (1 - 0.1 / 0.3) is below the camera degree every grey rule has
        // (pixel centres of an 8x8 image lie 1/16 off the apex: 1 - 0.0625 / 0.2).
        assert_eq!(i, 2, "{d:?}");
        assert_eq!(d.total, 0.6875);
    }

    #[test]
    fn ties_go_to_strength_then_lower_index() {
        let mut m = Matcher::new(&CfcsConfig::paper_literal());
        let p = grey_perception([0.0; 6]);
        let rules = RuleBase::new(vec![
            rule(DC, GREY, 1.0),
            rule(DC, GREY, 5.0),
            rule(DC, GREY, 5.0),
        ]);
        assert_eq!(m.best_match(&rules, &p).unwrap().0, 1);
        assert_eq!(
            best_of(&m.all(&rules, &p), &rules, Selection::BestMatch),
            Some(1)
        );
    }

    #[test]
    fn nothing_matches_gives_none() {
        let mut m = Matcher::new(&CfcsConfig::default());
        let p = grey_perception([0.0; 6]);
        let mut ir = DC;
        ir[0] = IrGene::At(1.0);
        let rules = RuleBase::new(vec![rule(DC, [1.0, 0.0, 0.0], 1.0), rule(ir, GREY, 1.0)]);
        assert_eq!(m.best_match(&rules, &p), None);
        assert_eq!(
            best_of(&m.all(&rules, &p), &rules, Selection::BestMatch),
            None
        );
    }

    #[test]
    fn photo_or_ir_rule() {
        let d = |ir, camera| MatchDegree {
            ir,
            camera,
            total: ir.min(camera),
        };
        assert!(!d(0.5, 0.7).is_photo(), "the IR part binds");
        assert!(d(0.9, 0.7).is_photo(), "the camera part binds");
        assert!(d(1.0, 1.0).is_photo());
    }
}
