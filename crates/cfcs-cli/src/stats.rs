//! The statistics of the comparison. The seeds are paired (seed `s` gives both arms the same
//! initial rule base and the same episodes) and the time to criterion is censored (a run that
//! never meets it within the cap). So the primary tests are paired: Wilcoxon signed-rank on the
//! censored criterion interval, the sign test, McNemar on reached / not reached; censoring is
//! handled by Kaplan-Meier curves and the log-rank test; effect sizes carry percentile
//! bootstrap intervals over the pairs. The unpaired Mann-Whitney U stays as a secondary line.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use statrs::distribution::{ChiSquared, ContinuousCDF, Normal};
use statrs::statistics::{Data, OrderStatistics};

/// Median, quartiles and extremes of a sample.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Spread {
    /// Median.
    pub median: f64,
    /// First quartile.
    pub q1: f64,
    /// Third quartile.
    pub q3: f64,
    /// Minimum.
    pub min: f64,
    /// Maximum.
    pub max: f64,
}

/// The spread of `xs` (None when empty).
pub fn spread(xs: &[f64]) -> Option<Spread> {
    if xs.is_empty() {
        return None;
    }
    let mut d = Data::new(xs.to_vec());
    Some(Spread {
        median: d.median(),
        q1: d.lower_quartile(),
        q3: d.upper_quartile(),
        min: xs.iter().copied().fold(f64::INFINITY, f64::min),
        max: xs.iter().copied().fold(f64::NEG_INFINITY, f64::max),
    })
}

/// A two-sided Mann-Whitney U test of sample `a` against sample `b`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MannWhitney {
    /// U of `a`: pairs (x in a, y in b) with x < y, ties counting one half.
    pub u: f64,
    /// Standardised U (normal approximation with tie and continuity corrections).
    pub z: f64,
    /// Two-sided p-value.
    pub p_value: f64,
    /// Probability that a value of `a` is below one of `b` (ties one half): the
    /// common-language effect size, U / (n_a n_b).
    pub prob_a_below_b: f64,
    /// Rank-biserial correlation, 2 * prob_a_below_b - 1, in [-1, 1]; positive when `a` tends
    /// to be smaller.
    pub rank_biserial: f64,
    /// Sample sizes.
    pub n_a: usize,
    /// Sample sizes.
    pub n_b: usize,
}

/// Mann-Whitney U of `a` against `b` (None when a sample is empty).
pub fn mann_whitney(a: &[f64], b: &[f64]) -> Option<MannWhitney> {
    let (na, nb) = (a.len(), b.len());
    if na == 0 || nb == 0 {
        return None;
    }
    let mut u = 0.0;
    for &x in a {
        for &y in b {
            u += if x < y {
                1.0
            } else if x == y {
                0.5
            } else {
                0.0
            };
        }
    }
    // Tie correction of the variance over the pooled sample.
    let mut pooled: Vec<f64> = a.iter().chain(b).copied().collect();
    pooled.sort_by(f64::total_cmp);
    let n = (na + nb) as f64;
    let mut ties = 0.0;
    let mut i = 0;
    while i < pooled.len() {
        let j = pooled[i..].iter().take_while(|&&v| v == pooled[i]).count();
        let t = j as f64;
        ties += t * t * t - t;
        i += j;
    }
    let (fa, fb) = (na as f64, nb as f64);
    let mean = fa * fb / 2.0;
    let var = fa * fb / 12.0 * ((n + 1.0) - ties / (n * (n - 1.0)).max(1.0));
    let (z, p) = if var > 0.0 {
        let d = (u - mean).abs() - 0.5;
        let z = d.max(0.0) / var.sqrt() * (u - mean).signum();
        let normal = Normal::new(0.0, 1.0).expect("standard normal");
        (z, (2.0 * (1.0 - normal.cdf(z.abs()))).min(1.0))
    } else {
        (0.0, 1.0)
    };
    let prob = u / (fa * fb);
    Some(MannWhitney {
        u,
        z,
        p_value: p,
        prob_a_below_b: prob,
        rank_biserial: 2.0 * prob - 1.0,
        n_a: na,
        n_b: nb,
    })
}

/// Two-sided exact binomial test of `k` successes in `n` trials with p = 1/2: the probability
/// of an outcome at most as likely as `k`. 1 when `n` is 0.
pub fn binomial_two_sided(k: u64, n: u64) -> f64 {
    if n == 0 {
        return 1.0;
    }
    let ln_choose =
        |n: u64, k: u64| -> f64 { (1..=k).map(|i| ((n - k + i) as f64 / i as f64).ln()).sum() };
    let pmf = |i: u64| (ln_choose(n, i) - n as f64 * std::f64::consts::LN_2).exp();
    let observed = pmf(k);
    let p: f64 = (0..=n)
        .map(pmf)
        .filter(|&q| q <= observed * (1.0 + 1e-9))
        .sum();
    p.min(1.0)
}

/// The Wilcoxon signed-rank test of paired differences.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Wilcoxon {
    /// Pairs with a non-zero difference (zero differences are dropped, Wilcoxon's method).
    pub n: usize,
    /// Pairs with a zero difference.
    pub zeros: usize,
    /// Sum of the (mid)ranks of the positive differences.
    pub w_plus: f64,
    /// Exact two-sided p-value of the permutation distribution of `w_plus` given the ranks
    /// (ties included), 1 when no difference is non-zero.
    pub p_value: f64,
    /// Matched-pairs rank-biserial correlation, `(W+ - W-) / (W+ + W-)`, in [-1, 1].
    pub rank_biserial: f64,
}

/// The non-zero differences of `d` and their doubled midranks of `|d|` (integers), in the
/// order of `d`; the number of zero differences dropped.
fn signed_ranks(d: &[f64]) -> (Vec<f64>, Vec<u64>, usize) {
    let nonzero: Vec<f64> = d.iter().copied().filter(|x| *x != 0.0).collect();
    let zeros = d.len() - nonzero.len();
    let n = nonzero.len();
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&a, &b| nonzero[a].abs().total_cmp(&nonzero[b].abs()));
    let mut rank2 = vec![0u64; n];
    let mut i = 0;
    while i < n {
        let v = nonzero[order[i]].abs();
        let j = i + order[i..]
            .iter()
            .take_while(|&&k| nonzero[k].abs() == v)
            .count();
        // Ranks i+1..=j, mean (i + 1 + j) / 2, doubled.
        for &k in &order[i..j] {
            rank2[k] = (i + 1 + j) as u64;
        }
        i = j;
    }
    (nonzero, rank2, zeros)
}

/// The matched-pairs rank-biserial correlation of the differences `d`, `(W+ - W-) / (W+ + W-)`
/// (0 when no difference is non-zero): [`Wilcoxon::rank_biserial`] without the p-value's cost,
/// for resampling.
pub fn rank_biserial(d: &[f64]) -> f64 {
    let (nonzero, rank2, _) = signed_ranks(d);
    let total2: u64 = rank2.iter().sum();
    if total2 == 0 {
        return 0.0;
    }
    let w2_plus: u64 = (0..nonzero.len())
        .filter(|&k| nonzero[k] > 0.0)
        .map(|k| rank2[k])
        .sum();
    (2.0 * w2_plus as f64 - total2 as f64) / total2 as f64
}

/// The two-sided p-value of the Wilcoxon signed-rank test of `d` by the normal approximation
/// with the tie correction (zero differences dropped; 1 when none is left): for resampling
/// large samples, where the exact distribution of [`wilcoxon`] is costly and the
/// approximation good.
pub fn wilcoxon_normal_p(d: &[f64]) -> f64 {
    let (nonzero, rank2, _) = signed_ranks(d);
    // In doubled ranks: E[2W+] = sum(r2) / 2, Var[2W+] = sum(r2^2) / 4.
    let total2: f64 = rank2.iter().map(|&r| r as f64).sum();
    let var: f64 = rank2.iter().map(|&r| (r as f64).powi(2)).sum::<f64>() / 4.0;
    if var <= 0.0 {
        return 1.0;
    }
    let w2_plus: f64 = (0..nonzero.len())
        .filter(|&k| nonzero[k] > 0.0)
        .map(|k| rank2[k] as f64)
        .sum();
    let z = (w2_plus - total2 / 2.0) / var.sqrt();
    let normal = Normal::standard();
    (2.0 * (1.0 - normal.cdf(z.abs()))).min(1.0)
}

/// Wilcoxon signed-rank test of the differences `d`.
pub fn wilcoxon(d: &[f64]) -> Wilcoxon {
    let (nonzero, rank2, zeros) = signed_ranks(d);
    let n = nonzero.len();
    if n == 0 {
        return Wilcoxon {
            n,
            zeros,
            w_plus: 0.0,
            p_value: 1.0,
            rank_biserial: 0.0,
        };
    }
    let total2: u64 = rank2.iter().sum();
    let w2_plus: u64 = (0..n).filter(|&k| nonzero[k] > 0.0).map(|k| rank2[k]).sum();
    // Permutation distribution of the doubled W+: every sign pattern equally likely.
    let mut ways = vec![0f64; total2 as usize + 1];
    ways[0] = 1.0;
    for &r in &rank2 {
        for s in (r as usize..ways.len()).rev() {
            ways[s] += ways[s - r as usize];
        }
    }
    let all: f64 = ways.iter().sum();
    // Two-sided: outcomes at least as far from the centre as the observed one.
    let dev = (2 * w2_plus as i64 - total2 as i64).abs();
    let p: f64 = ways
        .iter()
        .enumerate()
        .filter(|&(s, _)| (2 * s as i64 - total2 as i64).abs() >= dev)
        .map(|(_, w)| w)
        .sum::<f64>()
        / all;
    let w_plus = w2_plus as f64 / 2.0;
    let w_minus = (total2 - w2_plus) as f64 / 2.0;
    Wilcoxon {
        n,
        zeros,
        w_plus,
        p_value: p.min(1.0),
        rank_biserial: (w_plus - w_minus) / (w_plus + w_minus),
    }
}

/// One step of a Kaplan-Meier curve.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct KmStep {
    /// Time (interval).
    pub time: f64,
    /// Estimated probability of not having had the event by this time.
    pub survival: f64,
    /// Runs still at risk just before this time.
    pub at_risk: usize,
    /// Events at this time.
    pub events: usize,
}

/// Kaplan-Meier estimate from `(time, event)` pairs (event false = censored at `time`): one step
/// per distinct event time, in order.
pub fn kaplan_meier(obs: &[(f64, bool)]) -> Vec<KmStep> {
    let mut times: Vec<f64> = obs.iter().filter(|o| o.1).map(|o| o.0).collect();
    times.sort_by(f64::total_cmp);
    times.dedup();
    let mut survival = 1.0;
    times
        .into_iter()
        .map(|t| {
            let at_risk = obs.iter().filter(|o| o.0 >= t).count();
            let events = obs.iter().filter(|o| o.1 && o.0 == t).count();
            survival *= 1.0 - events as f64 / at_risk as f64;
            KmStep {
                time: t,
                survival,
                at_risk,
                events,
            }
        })
        .collect()
}

/// The log-rank test of two samples of `(time, event)` pairs.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LogRank {
    /// Chi-square statistic, one degree of freedom.
    pub chi2: f64,
    /// p-value.
    pub p_value: f64,
    /// Observed events in the first sample.
    pub observed_a: usize,
    /// Expected events in the first sample under the null.
    pub expected_a: f64,
}

/// Log-rank (Mantel-Cox) test of `a` against `b`.
pub fn log_rank(a: &[(f64, bool)], b: &[(f64, bool)]) -> LogRank {
    let mut times: Vec<f64> = a.iter().chain(b).filter(|o| o.1).map(|o| o.0).collect();
    times.sort_by(f64::total_cmp);
    times.dedup();
    let (mut o_a, mut e_a, mut var) = (0usize, 0.0, 0.0);
    for t in times {
        let risk = |s: &[(f64, bool)]| s.iter().filter(|o| o.0 >= t).count() as f64;
        let ev = |s: &[(f64, bool)]| s.iter().filter(|o| o.1 && o.0 == t).count();
        let (na, nb) = (risk(a), risk(b));
        let (da, db) = (ev(a), ev(b));
        let (n, d) = (na + nb, (da + db) as f64);
        o_a += da;
        e_a += d * na / n;
        if n > 1.0 {
            var += d * (na / n) * (nb / n) * (n - d) / (n - 1.0);
        }
    }
    let chi2 = if var > 0.0 {
        (o_a as f64 - e_a).powi(2) / var
    } else {
        0.0
    };
    let p = if var > 0.0 {
        1.0 - ChiSquared::new(1.0).expect("one dof").cdf(chi2)
    } else {
        1.0
    };
    LogRank {
        chi2,
        p_value: p,
        observed_a: o_a,
        expected_a: e_a,
    }
}

/// An estimate with its percentile bootstrap 95% interval.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Estimate {
    /// The statistic on the sample.
    pub value: f64,
    /// 2.5th percentile of the bootstrap distribution.
    pub low: f64,
    /// 97.5th percentile of the bootstrap distribution.
    pub high: f64,
}

/// Resamples drawn by [`bootstrap`].
pub const BOOTSTRAP_RESAMPLES: usize = 10_000;

/// `stat` on `items` with a percentile bootstrap 95% interval over [`BOOTSTRAP_RESAMPLES`]
/// resamples with replacement, drawn from a fixed seed so that the summary is deterministic.
pub fn bootstrap<T: Clone>(items: &[T], stat: impl Fn(&[T]) -> f64) -> Option<Estimate> {
    if items.is_empty() {
        return None;
    }
    let mut rng = ChaCha8Rng::seed_from_u64(0x5EED);
    let mut sample = items.to_vec();
    let mut values: Vec<f64> = (0..BOOTSTRAP_RESAMPLES)
        .map(|_| {
            for s in sample.iter_mut() {
                *s = items[rng.random_range(0..items.len())].clone();
            }
            stat(&sample)
        })
        .collect();
    values.sort_by(f64::total_cmp);
    let at = |q: f64| values[((q * (values.len() - 1) as f64).round()) as usize];
    Some(Estimate {
        value: stat(items),
        low: at(0.025),
        high: at(0.975),
    })
}

/// The median of `xs` (0 when empty).
pub fn median(xs: &[f64]) -> f64 {
    spread(xs).map_or(0.0, |s| s.median)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spread_of_a_small_sample() {
        let s = spread(&[1.0, 2.0, 3.0, 4.0, 5.0]).unwrap();
        assert_eq!((s.median, s.min, s.max), (3.0, 1.0, 5.0));
        assert!(spread(&[]).is_none());
    }

    #[test]
    fn separated_samples_are_significant() {
        let a: Vec<f64> = (0..10).map(f64::from).collect();
        let b: Vec<f64> = (20..30).map(f64::from).collect();
        let t = mann_whitney(&a, &b).unwrap();
        assert_eq!(t.u, 100.0);
        assert_eq!(t.rank_biserial, 1.0);
        // Normal approximation for U = 100, n = 10 + 10: z = (50 - 0.5) / sqrt(175) = 3.742.
        assert!((t.z - 3.7418).abs() < 1e-3, "{}", t.z);
        assert!(t.p_value < 0.001);
    }

    #[test]
    fn identical_samples_are_not() {
        let a = [5.0; 8];
        let t = mann_whitney(&a, &a).unwrap();
        assert_eq!(t.u, 32.0);
        assert_eq!(t.p_value, 1.0);
        assert_eq!(t.rank_biserial, 0.0);
    }

    #[test]
    fn known_value_with_ties() {
        // a = [1, 2, 2, 3], b = [2, 3, 4, 5]: U_a = 1*4 + (0.5 + 3) * 2 + (0.5 + 2) = 13.5.
        let t = mann_whitney(&[1.0, 2.0, 2.0, 3.0], &[2.0, 3.0, 4.0, 5.0]).unwrap();
        assert_eq!(t.u, 13.5);
        // mean 8, tie-corrected variance 16/12 * (9 - 30/56) = 11.2857, z = (5.5 - 0.5) / 3.3594.
        assert!((t.z - 1.4884).abs() < 1e-3, "{}", t.z);
        assert!((t.p_value - 0.1367).abs() < 1e-3, "{}", t.p_value);
    }

    #[test]
    fn binomial_known_values() {
        // 0 of 5: 2 / 32; 1 of 10: 2 * 11 / 1024.
        assert!((binomial_two_sided(0, 5) - 0.0625).abs() < 1e-12);
        assert!((binomial_two_sided(1, 10) - 22.0 / 1024.0).abs() < 1e-12);
        assert_eq!(binomial_two_sided(5, 10), 1.0);
        assert_eq!(binomial_two_sided(0, 0), 1.0);
    }

    #[test]
    fn wilcoxon_known_values() {
        // All 6 differences positive and distinct: W+ = 21, p = 2 / 64.
        let w = wilcoxon(&[1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 0.0]);
        assert_eq!((w.n, w.zeros, w.w_plus), (6, 1, 21.0));
        assert!((w.p_value - 2.0 / 64.0).abs() < 1e-12);
        assert_eq!(w.rank_biserial, 1.0);
        // d = [1, -2, 3, 4, -5, 6, 7, 8]: W+ = 1+3+4+6+7+8 = 29 of 36; 19 of the 256 sign
        // patterns have W+ <= 7, so the exact two-sided p-value is 38 / 256.
        let w = wilcoxon(&[1.0, -2.0, 3.0, 4.0, -5.0, 6.0, 7.0, 8.0]);
        assert_eq!(w.w_plus, 29.0);
        assert!((w.p_value - 38.0 / 256.0).abs() < 1e-12, "{}", w.p_value);
        // Ties: |d| = [1, 1, 2], midranks 1.5, 1.5, 3.
        let w = wilcoxon(&[1.0, -1.0, 2.0]);
        assert_eq!(w.w_plus, 4.5);
        assert_eq!(wilcoxon(&[0.0, 0.0]).p_value, 1.0);
    }

    #[test]
    fn kaplan_meier_and_log_rank() {
        // Events at 2, 3 (two), censored at 3 and 5.
        let obs = [
            (2.0, true),
            (3.0, true),
            (3.0, true),
            (3.0, false),
            (5.0, false),
        ];
        let km = kaplan_meier(&obs);
        assert_eq!(km.len(), 2);
        assert!((km[0].survival - 0.8).abs() < 1e-12);
        // 0.8 * (1 - 2/4)
        assert!((km[1].survival - 0.4).abs() < 1e-12);
        assert_eq!(km[1].at_risk, 4);
        let same = log_rank(&obs, &obs);
        assert!(same.chi2.abs() < 1e-12 && (same.p_value - 1.0).abs() < 1e-12);
        // Early events against late ones: a clear difference.
        let a: Vec<(f64, bool)> = (1..=10).map(|t| (t as f64, true)).collect();
        let b: Vec<(f64, bool)> = (11..=20).map(|t| (t as f64, true)).collect();
        let lr = log_rank(&a, &b);
        assert!(lr.p_value < 0.001, "{lr:?}");
        assert_eq!(lr.observed_a, 10);
    }

    #[test]
    fn bootstrap_is_deterministic_and_brackets_the_value() {
        let xs: Vec<f64> = (0..30).map(|i| (i % 7) as f64).collect();
        let mean = |s: &[f64]| s.iter().sum::<f64>() / s.len() as f64;
        let a = bootstrap(&xs, mean).unwrap();
        assert_eq!(Some(a), bootstrap(&xs, mean));
        assert!(a.low <= a.value && a.value <= a.high && a.low < a.high);
        assert!(bootstrap(&[] as &[f64], mean).is_none());
    }
}
