//! Log lines throttled per reason: every event is counted, one line per reason per period is
//! written.

use std::collections::HashMap;
use std::time::{Duration, Instant};

/// Per-reason counters with log lines throttled to one per `period` per reason.
#[derive(Debug)]
pub struct Throttle {
    period: Duration,
    last: HashMap<&'static str, Instant>,
    /// Count per reason since start.
    pub counts: HashMap<&'static str, u64>,
}

impl Throttle {
    /// One log line per reason per `period`.
    pub fn new(period: Duration) -> Self {
        Self {
            period,
            last: HashMap::new(),
            counts: HashMap::new(),
        }
    }

    /// Counts an event of `reason` at `now`; true when a log line is due (first, or `period`
    /// passed).
    pub fn hit(&mut self, reason: &'static str, now: Instant) -> bool {
        *self.counts.entry(reason).or_default() += 1;
        match self.last.get(reason) {
            Some(t) if now.duration_since(*t) < self.period => false,
            _ => {
                self.last.insert(reason, now);
                true
            }
        }
    }

    /// Total events of all reasons.
    pub fn total(&self) -> u64 {
        self.counts.values().sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn throttle_counts_every_hit_logs_first() {
        let mut t = Throttle::new(Duration::from_secs(60));
        let now = Instant::now();
        assert!(t.hit("nan", now));
        assert!(!t.hit("nan", now));
        assert!(t.hit("size", now));
        assert!(
            t.hit("nan", now + Duration::from_secs(61)),
            "a new line once the period passed"
        );
        assert_eq!(t.total(), 4);
        assert_eq!(t.counts["nan"], 3);
    }
}
