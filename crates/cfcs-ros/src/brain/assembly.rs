//! Perception assembly: the six front IR ranges and the camera image become one perception
//! for the learner, paired by stamp (our simulator, lock-step) or by freshness (real robots).
//! Each perception is answered once: a resend of one already answered is counted and ignored.

use std::time::{Duration, Instant};

use cfcs::{Image, Perception, IR_SENSORS};

use crate::convert::{check_image, decode_checked, ir_of_range, Rejected};
use crate::msg::{self, Range, Time};
use crate::profile::SyncMode;

/// Bounds on what an input may carry (parameters of the brain).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Limits {
    /// Longest `frame_id` accepted, in bytes.
    pub max_frame_id: usize,
    /// Largest image `data` accepted, in bytes.
    pub max_image_bytes: usize,
    /// With [`SyncMode::Latest`]: how far a stamp may lead the local clock (a real robot's
    /// clock and ours agree to well within this); `None`: no such check.
    pub max_stamp_lead: Option<Duration>,
}

impl Default for Limits {
    fn default() -> Self {
        Self {
            max_frame_id: 256,
            max_image_bytes: 8 << 20,
            max_stamp_lead: None,
        }
    }
}

/// The perception being assembled.
///
/// Stamps: a stamp older than the perception answered last is a new time base (a restarted
/// simulator, a world reset, a clock that went back): counted, and assembly goes on from it. A
/// zero stamp is "unstamped" (a driver that does not stamp): counted, paired as it comes and
/// never taken for a resend; with [`SyncMode::Exact`], refused once a stamped perception was
/// answered (until the time base goes back), as another publisher's. With
/// [`SyncMode::Latest`], a stamp far ahead of the local clock is refused, so that one absurd
/// stamp neither decides nor moves the time base.
pub struct Assembly {
    perception: Perception,
    sync: SyncMode,
    stale_after: Duration,
    limits: Limits,
    /// [`SyncMode::Latest`]: each front sensor's latest reading and when it came.
    ranges: [Option<(f32, Instant)>; IR_SENSORS],
    /// [`SyncMode::Exact`]: the front readings of the last few stamps, so that a range with a
    /// foreign stamp (another publisher, a stale resend) never evicts the step's own.
    by_stamp: std::collections::VecDeque<(Time, [Option<f32>; IR_SENSORS])>,
    /// [`SyncMode::Exact`]: the decoded images of the last few stamps not answered yet, so
    /// that an image with a foreign stamp (another publisher, an unstamped one) never evicts
    /// the step's own; with spare buffers, so that none is allocated per step.
    images_by_stamp: std::collections::VecDeque<(Time, Image)>,
    spare_images: Vec<Image>,
    /// [`SyncMode::Latest`]: the stamp of the image decoded into the perception.
    image: Option<Time>,
    answered: Option<Time>,
    /// Perceptions seen again after they were answered (lock-step resends).
    pub duplicates: u64,
    /// Inputs stamped before the perception answered last: new time bases.
    pub jumps_back: u64,
    /// Inputs with a zero stamp.
    pub unstamped: u64,
}

const ZERO: Time = Time { sec: 0, nanosec: 0 };

/// How many stamps' images [`SyncMode::Exact`] keeps while their ranges are awaited.
const PENDING_IMAGES: usize = 4;

impl Assembly {
    /// Assembles perceptions with images of `width` x `height` (others are rescaled); with
    /// [`SyncMode::Latest`], ranges older than `stale_after` do not pair with an image.
    pub fn new(width: usize, height: usize, sync: SyncMode, stale_after: Duration) -> Self {
        Self::with_limits(width, height, sync, stale_after, Limits::default())
    }

    /// [`Assembly::new`] with bounds on the inputs.
    pub fn with_limits(
        width: usize,
        height: usize,
        sync: SyncMode,
        stale_after: Duration,
        limits: Limits,
    ) -> Self {
        Self {
            perception: Perception::new([0.0; IR_SENSORS], Image::black(width, height))
                .expect("a black image is a valid perception"),
            sync,
            stale_after,
            limits,
            ranges: [None; IR_SENSORS],
            by_stamp: std::collections::VecDeque::new(),
            images_by_stamp: std::collections::VecDeque::new(),
            spare_images: Vec::new(),
            image: None,
            answered: None,
            duplicates: 0,
            jumps_back: 0,
            unstamped: 0,
        }
    }

    /// Checks the header against the limits and the stamp against the local `clock` (ROS
    /// time now, zero when unknown); a stamp before the last answered one starts a new time
    /// base. Returns whether the time base was reset.
    fn admit(&mut self, header: &msg::Header, clock: Time, image: bool) -> Result<bool, Rejected> {
        if header.frame_id.len() > self.limits.max_frame_id {
            return Err(Rejected::TooLarge {
                field: "frame_id",
                len: header.frame_id.len(),
                max: self.limits.max_frame_id,
            });
        }
        let stamp = header.stamp;
        if stamp == ZERO {
            // Paired by stamp, a stamped source's step is never unstamped (our simulator's
            // clock never reads zero): a zero stamp among stamped ones is another publisher's,
            // and pairing it would decide on it, and step a lock-step world with it.
            if self.sync == SyncMode::Exact && self.answered.is_some_and(|a| a != ZERO) {
                return Err(Rejected::UnstampedAmongStamped);
            }
            self.unstamped += 1;
            return Ok(false);
        }
        if let (SyncMode::Latest, Some(lead), true) =
            (self.sync, self.limits.max_stamp_lead, clock != ZERO)
        {
            let ahead = stamp.as_nanos() as f64 * 1e-9 - clock.as_nanos() as f64 * 1e-9;
            if ahead > lead.as_secs_f64() {
                return Err(Rejected::StampAhead(ahead));
            }
        }
        // Only the camera moves the time base: a stray range with an old stamp pairs with
        // nothing and is forgotten.
        if image && self.answered.is_some_and(|a| a != ZERO && stamp < a) {
            self.jumps_back += 1;
            self.answered = None;
            self.image = None;
            let old = self.images_by_stamp.drain(..).map(|(_, i)| i);
            self.spare_images.extend(old);
            return Ok(true);
        }
        Ok(false)
    }

    /// The stamp of the perception answered last (`None` before the first, and after the time
    /// base went back until the next).
    pub fn answered(&self) -> Option<Time> {
        self.answered
    }

    /// Whether an input stamped `stamp` belongs to the perception answered last, sent again
    /// ([`SyncMode::Exact`]; a zero stamp is never a resend): the resend test of
    /// [`Assembly::on_image`], for the perception answered last alone.
    pub fn answered_again(&self, stamp: Time) -> bool {
        self.sync == SyncMode::Exact && stamp != ZERO && self.answered == Some(stamp)
    }

    /// Whether a range can complete a perception now: always with [`SyncMode::Latest`];
    /// with [`SyncMode::Exact`] only while an image awaits its ranges. Until then, ranges
    /// may wait in their readers: each completes nothing before its image is here.
    pub fn awaits_ranges(&self) -> bool {
        self.sync == SyncMode::Latest || !self.images_by_stamp.is_empty()
    }

    /// The sync mode.
    pub fn sync(&self) -> SyncMode {
        self.sync
    }

    /// The perception completed last.
    pub fn perception(&self) -> &Perception {
        &self.perception
    }

    /// IR sensor `i` (0..8) reported `r` at ROS time `clock`. Every sensor is checked; the
    /// six front ones (0..6) are perceived. Returns the stamp of the perception it completes
    /// and whether the time base went back.
    pub fn on_range(
        &mut self,
        i: usize,
        r: &Range,
        now: Instant,
        clock: Time,
    ) -> Result<(Option<Time>, bool), Rejected> {
        let x = ir_of_range(r)?;
        let jumped = self.admit(&r.header, clock, false)?;
        if i >= IR_SENSORS {
            return Ok((None, jumped));
        }
        let stamp = r.header.stamp;
        match self.sync {
            SyncMode::Exact => {
                match self.by_stamp.iter_mut().find(|(t, _)| *t == stamp) {
                    Some((_, slots)) => slots[i] = Some(x),
                    None => {
                        let mut slots = [None; IR_SENSORS];
                        slots[i] = Some(x);
                        self.by_stamp.push_back((stamp, slots));
                        if self.by_stamp.len() > 8 {
                            self.by_stamp.pop_front();
                        }
                    }
                }
                Ok((self.complete_exact(stamp), jumped))
            }
            SyncMode::Latest => {
                self.ranges[i] = Some((x, now));
                Ok((None, jumped))
            }
        }
    }

    /// The camera reported `img` at ROS time `clock`. Returns the stamp of the perception it
    /// completes and whether the time base went back.
    pub fn on_image(
        &mut self,
        img: &msg::Image,
        now: Instant,
        clock: Time,
    ) -> Result<(Option<Time>, bool), Rejected> {
        // A bad image is refused whatever its stamp; a good one already answered is a resend
        // and must not overwrite the image of the perception being assembled.
        if img.data.len() > self.limits.max_image_bytes {
            return Err(Rejected::TooLarge {
                field: "image data",
                len: img.data.len(),
                max: self.limits.max_image_bytes,
            });
        }
        let layout = check_image(img)?;
        let jumped = self.admit(&img.header, clock, true)?;
        let stamp = img.header.stamp;
        if stamp != ZERO
            && self.answered.is_some_and(|a| stamp <= a)
            && self.sync == SyncMode::Exact
        {
            self.duplicates += 1;
            return Ok((None, jumped));
        }
        match self.sync {
            SyncMode::Exact => {
                let k = match self.images_by_stamp.iter().position(|(t, _)| *t == stamp) {
                    Some(k) => k,
                    None => {
                        let buf = if self.images_by_stamp.len() >= PENDING_IMAGES {
                            self.images_by_stamp.pop_front().map(|(_, i)| i)
                        } else {
                            self.spare_images.pop()
                        };
                        let buf = buf.unwrap_or_else(|| {
                            let i = self.perception.image();
                            Image::black(i.width(), i.height())
                        });
                        self.images_by_stamp.push_back((stamp, buf));
                        self.images_by_stamp.len() - 1
                    }
                };
                decode_checked(img, layout, &mut self.images_by_stamp[k].1);
                Ok((self.complete_exact(stamp), jumped))
            }
            SyncMode::Latest => {
                decode_checked(img, layout, self.perception.image_mut());
                self.image = Some(stamp);
                Ok((self.complete_latest(now), jumped))
            }
        }
    }

    /// [`SyncMode::Exact`]: when the image and every front range of `stamp` are there, makes
    /// them the perception and returns the stamp; it is then answered.
    fn complete_exact(&mut self, stamp: Time) -> Option<Time> {
        if stamp != ZERO && self.answered.is_some_and(|a| stamp <= a) {
            return None;
        }
        let k = self.images_by_stamp.iter().position(|(t, _)| *t == stamp)?;
        let (_, slots) = self.by_stamp.iter().find(|(t, _)| *t == stamp)?;
        let mut ir = [0.0f32; IR_SENSORS];
        for (i, x) in slots.iter().enumerate() {
            ir[i] = (*x)?;
        }
        let (_, mut img) = self.images_by_stamp.remove(k).expect("found above");
        std::mem::swap(self.perception.image_mut(), &mut img);
        self.spare_images.push(img);
        // Images of earlier stamps will never be perceived: their buffers go back.
        let earlier = |(t, _): &(Time, Image)| *t != ZERO && *t < stamp;
        while let Some(k) = self.images_by_stamp.iter().position(earlier) {
            let (_, i) = self.images_by_stamp.remove(k).expect("found above");
            self.spare_images.push(i);
        }
        self.decided(stamp, ir)
    }

    /// [`SyncMode::Latest`]: when the image and every front range are there and fresh, makes
    /// them the perception and returns the image's stamp; it is then answered.
    fn complete_latest(&mut self, now: Instant) -> Option<Time> {
        let stamp = self.image?;
        if stamp != ZERO && self.answered.is_some_and(|a| stamp <= a) {
            return None;
        }
        let mut ir = [0.0f32; IR_SENSORS];
        for (k, slot) in self.ranges.iter().enumerate() {
            let (x, at) = (*slot)?;
            if now.duration_since(at) > self.stale_after {
                return None;
            }
            ir[k] = x;
        }
        self.image = None;
        self.decided(stamp, ir)
    }

    /// The perception's image is in place: refreshes it with `ir` and marks `stamp` answered.
    fn decided(&mut self, stamp: Time, ir: [f32; IR_SENSORS]) -> Option<Time> {
        self.perception
            .refresh(ir)
            .expect("readings from ir_of_range are in [0, 1]");
        self.answered = Some(stamp);
        Some(stamp)
    }
}
