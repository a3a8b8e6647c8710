//! What a run records: one row per episode and per interval (the CSVs), and the activation
//! counts behind Figs. 8 and 9.

use cfcs::{ActionKind, Decision};
use serde::{Deserialize, Serialize};

/// One episode's record.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EpisodeRow {
    /// Episode number, 1-based.
    pub episode: u64,
    /// Interval number, 1-based.
    pub interval: u32,
    /// Reached the light.
    pub success: bool,
    /// Decision steps.
    pub steps: u32,
    /// Sum of rewards.
    pub reward: f64,
    /// Steps in contact with a wall or obstacle.
    pub collisions: u32,
    /// Distinct rules activated.
    pub distinct_rules: usize,
    /// Decisions whose fired rule was biased by the SLGA.
    pub biased_decisions: u32,
    /// Decisions that created a rule by covering.
    pub covered_decisions: u32,
}

/// One interval's record.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct IntervalRow {
    /// Interval number, 1-based.
    pub interval: u32,
    /// Successful episodes in it.
    pub successes: u32,
    /// Mean steps per episode.
    pub mean_steps: f64,
    /// Mean steps of the successful episodes (0 when none).
    pub mean_success_steps: f64,
    /// Rules replaced by the rule GA so far.
    pub replacements: u64,
    /// Rules created by covering so far.
    pub covers: u64,
    /// Mean rule strength at the interval's end.
    pub mean_strength: f64,
}

impl IntervalRow {
    /// The row of interval `interval` from its episodes' rows (`interval_episodes` of them in a
    /// complete interval, the mean's divisor) and the learner's counters at its end
    /// (replacements, covers, mean strength): the one aggregation of the in-process loop and of
    /// `cfcs run-files`.
    pub fn of_episodes(
        interval: u32,
        episodes: &[EpisodeRow],
        interval_episodes: u32,
        (replacements, covers, mean_strength): (u64, u64, f64),
    ) -> Self {
        let successes = episodes.iter().filter(|e| e.success).count() as u32;
        let steps_sum: u64 = episodes.iter().map(|e| e.steps as u64).sum();
        let success_steps: u64 = episodes
            .iter()
            .filter(|e| e.success)
            .map(|e| e.steps as u64)
            .sum();
        Self {
            interval,
            successes,
            mean_steps: steps_sum as f64 / interval_episodes as f64,
            mean_success_steps: if successes > 0 {
                success_steps as f64 / successes as f64
            } else {
                0.0
            },
            replacements,
            covers,
            mean_strength,
        }
    }
}

/// Number of view-angle bins in Figs. 8 and 9 (10 degrees each over [-180, 180)).
pub const ANGLE_BINS: usize = 36;

/// Counts of fired rules by view angle to the light and action kind.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Activations {
    /// All fired rules: `[action kind][angle bin]`.
    pub all: Vec<Vec<u64>>,
    /// Fired rules that matched and are photo rules (camera degree >= IR degree).
    pub photo: Vec<Vec<u64>>,
    /// Fired rules that matched and are IR rules.
    pub ir: Vec<Vec<u64>>,
    /// Firings with no rule matching (the no-match policy's choice): neither photo nor IR.
    #[serde(default)]
    pub no_match: Vec<Vec<u64>>,
    /// Fired photo rules biased by the SLGA.
    pub biased_photo: Vec<Vec<u64>>,
    /// Fired IR rules biased by the SLGA.
    pub biased_ir: Vec<Vec<u64>>,
}

impl Activations {
    /// No activation counted yet.
    pub(crate) fn new() -> Self {
        let z = || vec![vec![0u64; ANGLE_BINS]; ActionKind::ALL.len()];
        Self {
            all: z(),
            photo: z(),
            ir: z(),
            no_match: z(),
            biased_photo: z(),
            biased_ir: z(),
        }
    }

    /// The bin of a bearing in radians.
    pub fn bin(bearing: f32) -> usize {
        let deg = bearing.to_degrees().clamp(-180.0, 179.999);
        (((deg + 180.0) / 10.0) as usize).min(ANGLE_BINS - 1)
    }

    /// Counts one decision taken at `bearing` to the light.
    pub(crate) fn record(&mut self, bearing: f32, d: &Decision) {
        let (k, b) = (d.action.kind().index(), Self::bin(bearing));
        self.all[k][b] += 1;
        if !d.matched {
            self.no_match[k][b] += 1;
            return;
        }
        let photo = d.degree.is_photo();
        if photo {
            self.photo[k][b] += 1;
        } else {
            self.ir[k][b] += 1;
        }
        if d.biased {
            if photo {
                self.biased_photo[k][b] += 1;
            } else {
                self.biased_ir[k][b] += 1;
            }
        }
    }

    /// Share of all firings at which no rule matched.
    pub fn no_match_share(&self) -> f64 {
        let sum = |v: &Vec<Vec<u64>>| v.iter().flatten().sum::<u64>() as f64;
        sum(&self.no_match) / sum(&self.all).max(1.0)
    }

    /// Adds another set of counts (an empty `Default` set takes the other's shape).
    pub fn merge(&mut self, o: &Activations) {
        if self.all.is_empty() {
            *self = o.clone();
            return;
        }
        for (mine, theirs) in [
            (&mut self.all, &o.all),
            (&mut self.photo, &o.photo),
            (&mut self.ir, &o.ir),
            (&mut self.no_match, &o.no_match),
            (&mut self.biased_photo, &o.biased_photo),
            (&mut self.biased_ir, &o.biased_ir),
        ] {
            for (a, b) in mine.iter_mut().zip(theirs) {
                for (x, y) in a.iter_mut().zip(b) {
                    *x += y;
                }
            }
        }
    }
}
