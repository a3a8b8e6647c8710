//! The statistics of the comparison: medians and quartiles, and a two-sided Mann-Whitney U test
//! with its effect size.

use serde::{Deserialize, Serialize};
use statrs::distribution::{ContinuousCDF, Normal};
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
        assert!(t.p_value > 0.05 && t.p_value < 0.5, "{}", t.p_value);
    }
}
