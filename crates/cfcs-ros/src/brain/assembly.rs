//! Perception assembly: the six front IR ranges and the camera image become one perception
//! for the learner, paired by stamp (our simulator, lock-step) or by freshness (real robots).
//! Each perception is answered once: a resend of one already answered is counted and ignored.

use std::time::{Duration, Instant};

use cfcs::{Image, Perception, IR_SENSORS};

use crate::convert::{check_image, decode_checked, ir_of_range, Rejected};
use crate::error::choices;
use crate::msg::{self, Range, Time};

choices! {
    /// How ranges and images are paired into a perception.
    pub enum SyncMode {
        /// All six front ranges and the image carry the same stamp (our simulator, lock-step).
        Exact = "exact",
        /// Each image is paired with the latest ranges no older than the staleness limit
        /// (real robots, whose sensors are not stamped together).
        Latest = "latest",
    }
    expected "exact or latest"
}

/// The perception being assembled.
pub struct Assembly {
    perception: Perception,
    sync: SyncMode,
    stale_after: Duration,
    ranges: [Option<(Time, f32, Instant)>; IR_SENSORS],
    image: Option<Time>,
    answered: Option<Time>,
    /// Perceptions seen again after they were answered (lock-step resends).
    pub duplicates: u64,
}

impl Assembly {
    /// Assembles perceptions with images of `width` x `height` (others are rescaled); with
    /// [`SyncMode::Latest`], ranges older than `stale_after` do not pair with an image.
    pub fn new(width: usize, height: usize, sync: SyncMode, stale_after: Duration) -> Self {
        Self {
            perception: Perception::new([0.0; IR_SENSORS], Image::black(width, height))
                .expect("a black image is a valid perception"),
            sync,
            stale_after,
            ranges: [None; IR_SENSORS],
            image: None,
            answered: None,
            duplicates: 0,
        }
    }

    /// The sync mode.
    pub fn sync(&self) -> SyncMode {
        self.sync
    }

    /// The perception completed last.
    pub fn perception(&self) -> &Perception {
        &self.perception
    }

    /// Front IR sensor `i` (0..6; the rear ones are not perceived) reported `r`. Returns the
    /// stamp of the perception it completes.
    pub fn on_range(
        &mut self,
        i: usize,
        r: &Range,
        now: Instant,
    ) -> Result<Option<Time>, Rejected> {
        if i >= IR_SENSORS {
            return Ok(None);
        }
        let x = ir_of_range(r)?;
        self.ranges[i] = Some((r.header.stamp, x, now));
        Ok(if self.sync == SyncMode::Exact {
            self.complete(now)
        } else {
            None
        })
    }

    /// The camera reported `img`. Returns the stamp of the perception it completes.
    pub fn on_image(&mut self, img: &msg::Image, now: Instant) -> Result<Option<Time>, Rejected> {
        let stamp = img.header.stamp;
        // A bad image is refused whatever its stamp; a good one already answered is a resend
        // and must not overwrite the image of the perception being assembled.
        let layout = check_image(img)?;
        if self.answered.is_some_and(|a| stamp <= a) && self.sync == SyncMode::Exact {
            self.duplicates += 1;
            return Ok(None);
        }
        decode_checked(img, layout, self.perception.image_mut());
        self.image = Some(stamp);
        Ok(self.complete(now))
    }

    /// When the image and every front range are there (same stamp, or fresh), makes them the
    /// perception and returns its stamp; it is then answered.
    fn complete(&mut self, now: Instant) -> Option<Time> {
        let stamp = self.image?;
        if self.answered.is_some_and(|a| stamp <= a) {
            return None;
        }
        let mut ir = [0.0f32; IR_SENSORS];
        for (k, slot) in self.ranges.iter().enumerate() {
            let (t, x, at) = (*slot)?;
            match self.sync {
                SyncMode::Exact if t != stamp => return None,
                SyncMode::Latest if now.duration_since(at) > self.stale_after => return None,
                _ => {}
            }
            ir[k] = x;
        }
        self.perception
            .refresh(ir)
            .expect("readings from ir_of_range are in [0, 1]");
        self.answered = Some(stamp);
        self.image = None;
        Some(stamp)
    }
}
