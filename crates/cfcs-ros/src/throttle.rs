//! Log lines throttled per reason: every event is counted, one line per reason per period is
//! written. And a plain rate limit, for the simulator's `/clock`.

use std::collections::HashMap;
use std::time::{Duration, Instant};

/// Per-reason counters with log lines throttled to one per `period` per reason (a
/// [`RateLimit`] per reason).
#[derive(Debug)]
pub struct Throttle {
    period: Duration,
    lines: HashMap<&'static str, RateLimit>,
    /// Count per reason since start.
    pub counts: HashMap<&'static str, u64>,
}

impl Throttle {
    /// One log line per reason per `period`.
    pub fn new(period: Duration) -> Self {
        Self {
            period,
            lines: HashMap::new(),
            counts: HashMap::new(),
        }
    }

    /// Counts an event of `reason` at `now`; true when a log line is due (first, or `period`
    /// passed).
    pub fn hit(&mut self, reason: &'static str, now: Instant) -> bool {
        *self.counts.entry(reason).or_default() += 1;
        let period = self.period;
        self.lines
            .entry(reason)
            .or_insert_with(|| RateLimit::every(period))
            .due(now)
    }

    /// Total events of all reasons.
    pub fn total(&self) -> u64 {
        self.counts.values().sum()
    }
}

/// At most one event per period of wall time: the first is always due, then one once the
/// period has passed since the last one let through. A zero period lets every event through.
#[derive(Clone, Debug)]
pub struct RateLimit {
    period: Duration,
    last: Option<Instant>,
}

impl RateLimit {
    /// At most one event per `period`.
    pub fn every(period: Duration) -> Self {
        Self { period, last: None }
    }

    /// At most `rate` events per second; 0 (or anything not positive and finite) for no limit.
    pub fn per_second(rate: f64) -> Self {
        Self::every(if rate > 0.0 && rate.is_finite() {
            Duration::from_secs_f64(1.0 / rate)
        } else {
            Duration::ZERO
        })
    }

    /// Whether an event at `now` is let through (and if so, it counts as the last one).
    pub fn due(&mut self, now: Instant) -> bool {
        let due = match self.last {
            Some(t) => now.saturating_duration_since(t) >= self.period,
            None => true,
        };
        if due {
            self.last = Some(now);
        }
        due
    }

    /// An event at `now` let through whatever the limit (it counts as the last one).
    pub fn force(&mut self, now: Instant) {
        self.last = Some(now);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rate_limit_lets_one_event_through_per_period() {
        let ms = Duration::from_millis;
        let t0 = Instant::now();
        let mut r = RateLimit::per_second(100.0);
        assert!(r.due(t0), "the first is due");
        assert!(!r.due(t0 + ms(9)));
        assert!(r.due(t0 + ms(10)), "once the period passed");
        assert!(
            !r.due(t0 + ms(19)),
            "the period runs from the last one let through"
        );
        r.force(t0 + ms(25));
        assert!(!r.due(t0 + ms(30)), "a forced event counts as the last one");
        assert!(r.due(t0 + ms(35)));
        assert!(!r.due(t0), "a clock going back lets nothing through early");
        for rate in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            let mut every = RateLimit::per_second(rate);
            assert!((0..5).all(|_| every.due(t0)), "{rate}: no limit");
        }
    }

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
