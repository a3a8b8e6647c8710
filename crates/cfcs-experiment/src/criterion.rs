//! The paper's terminal criterion over the successes per interval.

use crate::config::CriterionConfig;

/// The 1-based interval at which the criterion first holds: the last of the first `run`
/// successive intervals each with more than `successes` successes; `None` if it never holds.
pub fn criterion_interval(successes: &[u32], c: &CriterionConfig) -> Option<u32> {
    let mut streak = 0;
    for (i, &s) in successes.iter().enumerate() {
        streak = if s > c.successes { streak + 1 } else { 0 };
        if streak >= c.run {
            return Some(i as u32 + 1);
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    const PAPER: CriterionConfig = CriterionConfig {
        successes: 60,
        run: 5,
    };

    #[test]
    fn five_successive_intervals_above_sixty() {
        assert_eq!(criterion_interval(&[61, 70, 80, 90, 99], &PAPER), Some(5));
        assert_eq!(
            criterion_interval(&[10, 61, 70, 80, 90, 99, 100], &PAPER),
            Some(6)
        );
    }

    #[test]
    fn sixty_is_not_more_than_sixty() {
        assert_eq!(
            criterion_interval(&[61, 61, 60, 61, 61, 61, 61], &PAPER),
            None
        );
        assert_eq!(
            criterion_interval(&[61, 61, 60, 61, 61, 61, 61, 61], &PAPER),
            Some(8)
        );
    }

    #[test]
    fn a_dip_restarts_the_count() {
        assert_eq!(
            criterion_interval(&[90, 90, 90, 90, 10, 90, 90, 90, 90, 90], &PAPER),
            Some(10)
        );
        assert_eq!(criterion_interval(&[], &PAPER), None);
        assert_eq!(criterion_interval(&[100; 4], &PAPER), None);
    }
}
