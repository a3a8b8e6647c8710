//! How many paired seeds a study needs: the power of its paired test (Wilcoxon signed-rank,
//! two-sided) for the registered effect, by simulation from observed paired differences.
//!
//! The observed differences are centred on zero and shifted by the effect, so that the
//! simulated studies have the observed spread and shape but exactly the effect of interest
//! (a location shift); each simulated study draws `n` of them with replacement and runs the
//! test. The power at `n` is the share of simulated studies that reject at `alpha`; the pairs
//! needed are the smallest `n` whose power reaches the target. The same random numbers serve
//! every `n` (common random numbers), so the power grows smoothly with `n`, and the result is
//! deterministic.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::stats::{wilcoxon, wilcoxon_normal_p};

/// Simulated studies per sample size.
pub const SIMULATIONS: usize = 2000;

/// The largest study the search considers.
pub const MAX_PAIRS: usize = 5000;

/// Up to this many pairs a simulated study takes the exact p-value, above it the normal
/// approximation (indistinguishable there, and far cheaper).
const EXACT_UP_TO: usize = 50;

/// The power analysis of a paired study.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Power {
    /// The smallest number of pairs whose power reaches `target`; `None` when even
    /// [`MAX_PAIRS`] do not, or when there were no differences to simulate from.
    pub pairs_needed: Option<usize>,
    /// The effect it was computed for (a shift of the mean paired difference).
    pub effect: f64,
    /// Two-sided significance level.
    pub alpha: f64,
    /// The power wanted.
    pub target: f64,
    /// Standard deviation of the paired differences the simulation resampled.
    pub sd_difference: f64,
    /// How many pairs those differences came from.
    pub from_pairs: usize,
    /// How it was computed.
    pub method: String,
}

/// The share of [`SIMULATIONS`] studies of `n` pairs drawn from `pool` in which the test
/// rejects at `alpha`.
pub fn power_at(pool: &[f64], n: usize, alpha: f64) -> f64 {
    if pool.is_empty() || n == 0 {
        return 0.0;
    }
    let mut rng = ChaCha8Rng::seed_from_u64(0x9E57_0F90);
    let mut sample = vec![0.0; n];
    let mut rejected = 0usize;
    for _ in 0..SIMULATIONS {
        for x in sample.iter_mut() {
            *x = pool[rng.random_range(0..pool.len())];
        }
        let p = if n <= EXACT_UP_TO {
            wilcoxon(&sample).p_value
        } else {
            wilcoxon_normal_p(&sample)
        };
        rejected += (p < alpha) as usize;
    }
    rejected as f64 / SIMULATIONS as f64
}

/// The pairs a study needs for power `target` at `alpha` against the shift `effect`, from the
/// paired differences `diffs` of an earlier study.
pub fn pairs_needed(diffs: &[f64], effect: f64, alpha: f64, target: f64) -> Power {
    pairs_needed_within(diffs, effect, alpha, target, MAX_PAIRS)
}

/// [`pairs_needed`] searching sizes up to `max` only.
fn pairs_needed_within(diffs: &[f64], effect: f64, alpha: f64, target: f64, max: usize) -> Power {
    let n = diffs.len();
    let mean = diffs.iter().sum::<f64>() / n.max(1) as f64;
    let sd = if n > 1 {
        (diffs.iter().map(|d| (d - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt()
    } else {
        0.0
    };
    let pool: Vec<f64> = diffs.iter().map(|d| d - mean + effect).collect();
    let enough = |k: usize| power_at(&pool, k, alpha) >= target;
    let needed = if pool.is_empty() {
        None
    } else {
        // Doubling to a size that is enough, then bisection below it.
        let (mut lo, mut hi) = (1usize, 2usize);
        while hi <= max && !enough(hi) {
            lo = hi;
            hi *= 2;
        }
        if hi > max {
            hi = max;
            if !enough(hi) {
                lo = max;
            }
        }
        if lo == max {
            None
        } else {
            // Invariant: lo is not enough (or 1), hi is.
            while hi - lo > 1 {
                let mid = lo + (hi - lo) / 2;
                if enough(mid) {
                    hi = mid;
                } else {
                    lo = mid;
                }
            }
            Some(hi)
        }
    };
    Power {
        pairs_needed: needed,
        effect,
        alpha,
        target,
        sd_difference: sd,
        from_pairs: n,
        method: format!(
            "simulation: the {n} paired differences centred on zero and shifted by the effect, \
             {SIMULATIONS} studies of each size drawn with replacement, two-sided Wilcoxon \
             signed-rank (exact up to {EXACT_UP_TO} pairs, normal approximation above); the \
             smallest size whose share of rejections at alpha reaches the target"
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Normal differences with sd 1 and a shift of 0.5: the t-test needs about 34 pairs for
    /// 80 % power at 5 %, the Wilcoxon test (ARE 0.955) about 36.
    #[test]
    fn a_normal_shift_needs_what_the_textbook_says() {
        // Normal quantiles at evenly spaced probabilities: a sample of exactly normal shape.
        let normal = statrs::distribution::Normal::standard();
        use statrs::distribution::ContinuousCDF;
        let diffs: Vec<f64> = (0..400)
            .map(|i| normal.inverse_cdf((i as f64 + 0.5) / 400.0))
            .collect();
        let p = pairs_needed(&diffs, 0.5, 0.05, 0.8);
        let n = p.pairs_needed.unwrap();
        assert!((32..=40).contains(&n), "{n}");
        assert!((p.sd_difference - 1.0).abs() < 0.02);
        // More power wants more pairs; a larger effect fewer.
        assert!(pairs_needed(&diffs, 0.5, 0.05, 0.9).pairs_needed.unwrap() > n);
        assert!(pairs_needed(&diffs, 1.0, 0.05, 0.8).pairs_needed.unwrap() < n);
    }

    #[test]
    fn power_grows_with_the_pairs_and_holds_the_level_under_the_null() {
        let diffs: Vec<f64> = (0..60).map(|i| ((i * 37) % 23) as f64 - 11.0).collect();
        let mean = diffs.iter().sum::<f64>() / 60.0;
        let null: Vec<f64> = diffs.iter().map(|d| d - mean).collect();
        let level = power_at(&null, 80, 0.05);
        assert!(level < 0.08, "{level}");
        let shifted: Vec<f64> = null.iter().map(|d| d + 3.0).collect();
        assert!(power_at(&shifted, 20, 0.05) < power_at(&shifted, 80, 0.05));
    }

    #[test]
    fn nothing_to_simulate_from_gives_no_answer() {
        assert_eq!(pairs_needed(&[], 1.0, 0.05, 0.8).pairs_needed, None);
        // Differences far wider than the effect need more than the search allows.
        let wide: Vec<f64> = (0..50).map(|i| (i as f64 - 24.5) * 1e5).collect();
        assert_eq!(
            pairs_needed_within(&wide, 1.0, 0.05, 0.8, 64).pairs_needed,
            None
        );
    }
}
