//! One decision step (matching + selection) with 100 and 400 rules on a 60x80 RGB image, and
//! the naive full-scan matching as a baseline in the same run. Throughput is in steps/s.

use std::hint::black_box;

use cfcs::matching::Matcher;
use cfcs::pyramid::PyramidShape;
use cfcs::{CfcsConfig, Image, Learner, Perception, Rule, RuleBase};
use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// A view like the simulator's: dark wall above the horizon, grey floor below, a yellow light.
fn arena_view() -> Perception {
    let (w, h) = (80, 60);
    let mut img = Image::black(w, h);
    for y in 0..h {
        for x in 0..w {
            let c = if y < 22 {
                [40, 40, 60]
            } else if y < 30 {
                [150, 150, 150]
            } else {
                [90, 80, 70]
            };
            img.set_pixel(x, y, c);
        }
    }
    for y in 24..32 {
        for x in 50..56 {
            img.set_pixel(x, y, [255, 240, 120]);
        }
    }
    Perception::new([0.0, 0.0, 0.1, 0.0, 0.0, 0.0], img).unwrap()
}

fn rules(cfg: &CfcsConfig, n: usize) -> RuleBase {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    RuleBase::new(
        (0..n)
            .map(|i| Rule::random(&mut rng, &cfg.rules, i as u64, 0))
            .collect(),
    )
}

fn bench(c: &mut Criterion) {
    let cfg = CfcsConfig::default();
    let p = arena_view();
    let lit = CfcsConfig::paper_literal();
    let shape = PyramidShape {
        half_u: lit.rules.pyramid_half_width_u,
        half_v: lit.rules.pyramid_half_width_v,
        half_colour: lit.rules.colour_half_width,
        t_norm: lit.matching.t_norm,
    };
    let mut g = c.benchmark_group("decision_step");
    g.throughput(Throughput::Elements(1));
    for n in [100usize, 400] {
        let rb = rules(&cfg, n);
        // The literal best match (what the naive scan computes) and the default selection, the
        // strongest rule of the match set, on the same rules.
        let mut literal = Matcher::new(&CfcsConfig::paper_literal());
        g.bench_with_input(BenchmarkId::new("best_match", n), &n, |b, _| {
            b.iter(|| black_box(literal.best_match(&rb, black_box(&p))))
        });
        let mut m = Matcher::new(&cfg);
        g.bench_with_input(BenchmarkId::new("strongest_of_match_set", n), &n, |b, _| {
            b.iter(|| black_box(m.best_match(&rb, black_box(&p))))
        });
        g.bench_with_input(BenchmarkId::new("naive_full_scan", n), &n, |b, _| {
            b.iter(|| {
                let mut best = (0usize, 0.0f32);
                for (i, r) in rb.rules().iter().enumerate() {
                    let ir = m.ir_degree(r, &p);
                    let d = lit
                        .matching
                        .t_norm
                        .apply(ir, r.condition.camera.degree_naive(&p, &shape));
                    if d > best.1 {
                        best = (i, d);
                    }
                }
                black_box(best)
            })
        });
        let mut c2 = cfg.clone();
        c2.rules.rule_count = n;
        let mut learner = Learner::from_seed(c2, 3).unwrap();
        g.bench_with_input(BenchmarkId::new("learner_decide_with_ga", n), &n, |b, _| {
            b.iter(|| black_box(learner.decide(black_box(&p))))
        });
    }
    g.bench_function("perception_new_60x80", |b| {
        let img = p.image().clone();
        b.iter(|| black_box(Perception::new([0.0; 6], img.clone()).unwrap()))
    });
    g.bench_function("perception_refresh_60x80", |b| {
        let mut q = p.clone();
        b.iter(|| {
            q.refresh(black_box([0.0; 6])).unwrap();
            black_box(q.summary().tiles_x)
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
