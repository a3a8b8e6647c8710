//! What the learner perceives in one step: the six front IR readings and an RGB image.
//!
//! Readings are normalised: an IR value is in [0, 1] (raw / 1023 on a Khepera), image
//! coordinates are in [0, 1] on both axes, colour channels in [0, 1]. Rules are therefore
//! independent of sensor scale and image resolution.

use thiserror::Error;

/// Number of IR sensors the condition part reads (the Khepera's six front sensors).
pub const IR_SENSORS: usize = 6;

/// Edge of the square pixel tiles of [`ImageSummary`].
pub const TILE: usize = 8;

/// Tiles of padding after each row of [`ImageSummary`], so that the matching can read a
/// fixed-width group of tiles from any tile of a row.
pub const SUMMARY_PAD: usize = 7;

/// An 8-bit RGB image, row-major, (0, 0) top-left, three bytes per pixel (ROS `rgb8`).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Image {
    width: usize,
    height: usize,
    rgb: Vec<u8>,
}

/// Why a perception was refused.
#[derive(Debug, Error, PartialEq)]
pub enum PerceptionError {
    /// The pixel buffer does not hold width * height * 3 bytes.
    #[error("image buffer has {got} bytes, {width}x{height} rgb8 needs {expected}")]
    BadImageSize {
        /// Columns.
        width: usize,
        /// Rows.
        height: usize,
        /// Bytes required.
        expected: usize,
        /// Bytes given.
        got: usize,
    },
    /// An image with no pixels.
    #[error("image has no pixels ({width}x{height})")]
    EmptyImage {
        /// Columns.
        width: usize,
        /// Rows.
        height: usize,
    },
    /// An IR reading that is NaN or infinite.
    #[error("IR reading {index} is not finite ({value})")]
    NonFiniteIr {
        /// Sensor index.
        index: usize,
        /// The value.
        value: f32,
    },
}

impl Image {
    /// Wraps an rgb8 buffer, checking its size.
    pub fn from_rgb(width: usize, height: usize, rgb: Vec<u8>) -> Result<Self, PerceptionError> {
        if width == 0 || height == 0 {
            return Err(PerceptionError::EmptyImage { width, height });
        }
        let expected = width * height * 3;
        if rgb.len() != expected {
            return Err(PerceptionError::BadImageSize {
                width,
                height,
                expected,
                got: rgb.len(),
            });
        }
        Ok(Self { width, height, rgb })
    }

    /// A black image.
    pub fn black(width: usize, height: usize) -> Self {
        assert!(width > 0 && height > 0, "image must have pixels");
        Self {
            width,
            height,
            rgb: vec![0; width * height * 3],
        }
    }

    /// Columns.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Rows.
    pub fn height(&self) -> usize {
        self.height
    }

    /// The rgb8 bytes.
    pub fn rgb(&self) -> &[u8] {
        &self.rgb
    }

    /// The rgb8 bytes, for renderers that draw in place.
    pub fn rgb_mut(&mut self) -> &mut [u8] {
        &mut self.rgb
    }

    /// The pixel at column `x`, row `y`.
    pub fn pixel(&self, x: usize, y: usize) -> [u8; 3] {
        let i = (y * self.width + x) * 3;
        [self.rgb[i], self.rgb[i + 1], self.rgb[i + 2]]
    }

    /// Sets the pixel at column `x`, row `y`.
    pub fn set_pixel(&mut self, x: usize, y: usize, c: [u8; 3]) {
        let i = (y * self.width + x) * 3;
        self.rgb[i..i + 3].copy_from_slice(&c);
    }
}

/// Per-tile colour bounding boxes of an image, computed once per perception and shared by all
/// rules: they let the pyramid matching skip every tile that cannot beat the best degree found
/// so far, which keeps it exact without a full image scan per rule.
///
/// Stored channel by channel (structure of arrays), each row of tiles followed by
/// [`SUMMARY_PAD`] padding entries, so that the matching bounds a row of tiles with vector
/// arithmetic.
#[derive(Clone, Debug)]
pub struct ImageSummary {
    /// Tiles along x.
    pub tiles_x: usize,
    /// Tiles along y.
    pub tiles_y: usize,
    /// Entries per row of tiles in `lo` and `hi`: `tiles_x + SUMMARY_PAD`.
    pub stride: usize,
    /// Per channel, the minimum of tile `(tx, ty)` at `ty * stride + tx`, as a 0..=255 value.
    pub lo: [Vec<f32>; 3],
    /// Per channel, the maximum of tile `(tx, ty)` at `ty * stride + tx`, as a 0..=255 value.
    pub hi: [Vec<f32>; 3],
    /// The same boxes tile by tile, tile `(tx, ty)` at `ty * tiles_x + tx`: the three minima,
    /// the three maxima negated, then two zeros, so that the box of a union of tiles is their
    /// element-wise minimum (one vector instruction a tile).
    pub boxes: Vec<[f32; 8]>,
    /// Rows of the reduction: minimum and maximum accumulators and their ping-pong partners.
    scratch: [Vec<u8>; 4],
}

impl PartialEq for ImageSummary {
    /// Equal boxes (the scratch rows do not count).
    fn eq(&self, o: &Self) -> bool {
        (
            self.tiles_x,
            self.tiles_y,
            self.stride,
            &self.lo,
            &self.hi,
            &self.boxes,
        ) == (o.tiles_x, o.tiles_y, o.stride, &o.lo, &o.hi, &o.boxes)
    }
}

impl ImageSummary {
    /// Summarises `image` in tiles of [`TILE`] pixels.
    pub fn of(image: &Image) -> Self {
        let mut s = Self {
            tiles_x: 0,
            tiles_y: 0,
            stride: 0,
            lo: Default::default(),
            hi: Default::default(),
            boxes: Vec::new(),
            scratch: Default::default(),
        };
        s.update(image);
        s
    }

    /// Recomputes the summary of `image` in place, reusing the buffers.
    pub fn update(&mut self, image: &Image) {
        update_dispatched(self, image)
    }

    /// The body of [`ImageSummary::update`], inlined into each target's version
    /// (`update_dispatched`). Called directly, it is the baseline version that the
    /// tests compare the dispatched one with.
    ///
    /// `tiles` finds the extremes of a band's `full` whole tiles from its rows reduced to one
    /// (the minima and maxima, padded to `folded` + [`CHUNK`] bytes; they and the other two
    /// scratch rows are its to overwrite): [`tiles_by_folds`] or, on AVX2, [`tiles_avx2`].
    #[inline(always)]
    fn update_frame(
        &mut self,
        image: &Image,
        tiles: impl Fn(&mut [Vec<u8>; 4], usize, usize, BandTiles<'_>),
    ) {
        let (tiles_x, stride) = self.lay_out(image);
        // Element-wise min/max of whole rows over each band of TILE rows, then the tile stage
        // within each tile.
        let row_bytes = image.width * 3;
        let full = image.width / TILE;
        // The scratch rows are padded, so that the halving by folds runs over whole chunks:
        // the padding and the bytes near a row's end come out mixed with it, but no tile reads
        // them (a full tile's first pixel reads at most its own 24 bytes; the partial tile is
        // read before).
        let folded = row_bytes.next_multiple_of(CHUNK);
        for row in &mut self.scratch {
            row.resize(folded + CHUNK, 0);
        }
        // Chunks of a row's bytes are reduced over the band's rows in registers; a row that is
        // not a whole number of chunks ends with a chunk that overlaps the one before (min and
        // max do not mind), and a row shorter than a chunk is reduced row by row.
        let starts = (0..row_bytes / CHUNK).map(|j| j * CHUNK).chain(
            (!row_bytes.is_multiple_of(CHUNK) && row_bytes > CHUNK).then(|| row_bytes - CHUNK),
        );
        for (ty, band) in image.rgb.chunks(row_bytes * TILE).enumerate() {
            let [acc_lo, acc_hi, _, _] = &mut self.scratch;
            if row_bytes < CHUNK {
                acc_lo[..row_bytes].copy_from_slice(&band[..row_bytes]);
                acc_hi[..row_bytes].copy_from_slice(&band[..row_bytes]);
                for row in band.chunks_exact(row_bytes).skip(1) {
                    for ((l, h), &b) in acc_lo.iter_mut().zip(acc_hi.iter_mut()).zip(row) {
                        *l = (*l).min(b);
                        *h = (*h).max(b);
                    }
                }
            }
            // A whole band's rows as a fixed number of slices of one length, so that the loop
            // over them unrolls and needs no bounds check; a partial band as its rows.
            let whole = band
                .get(..row_bytes * TILE)
                .map(|b| std::array::from_fn::<_, TILE, _>(|r| &b[r * row_bytes..][..row_bytes]));
            let acc = (&mut acc_lo[..], &mut acc_hi[..]);
            match whole {
                Some(rows) => reduce_chunks(starts.clone(), row_bytes, acc, || rows.into_iter()),
                None => reduce_chunks(starts.clone(), row_bytes, acc, || {
                    band.chunks_exact(row_bytes)
                }),
            }
            let at = ty * stride;
            // Padding: an empty box (the matching reads it only in lanes it masks out).
            for k in 0..3 {
                self.lo[k][at + tiles_x..at + stride].fill(255.0);
                self.hi[k][at + tiles_x..at + stride].fill(0.0);
            }
            let [l0, l1, l2] = self.lo.each_mut().map(|d| &mut d[at..at + tiles_x]);
            let [h0, h1, h2] = self.hi.each_mut().map(|d| &mut d[at..at + tiles_x]);
            let mut out = BandTiles {
                lo: [l0, l1, l2],
                hi: [h0, h1, h2],
                boxes: &mut self.boxes[ty * tiles_x..(ty + 1) * tiles_x],
            };
            // A partial last tile, before the halving mixes its pixels into the others.
            if full < tiles_x {
                let tail = full * TILE * 3..row_bytes;
                let (l, h) = (&acc_lo[tail.clone()], &acc_hi[tail]);
                let lo = [0, 1, 2].map(|k| l.iter().skip(k).step_by(3).fold(255, |a, &b| a.min(b)));
                let hi = [0, 1, 2].map(|k| h.iter().skip(k).step_by(3).fold(0, |a, &b| a.max(b)));
                out.set(full, lo, hi);
            }
            tiles(&mut self.scratch, folded, full, out);
        }
    }

    /// Sizes the summary for `image`: its tiles across and its row stride.
    #[inline(always)]
    fn lay_out(&mut self, image: &Image) -> (usize, usize) {
        let tiles_x = image.width.div_ceil(TILE);
        let tiles_y = image.height.div_ceil(TILE);
        let stride = tiles_x + SUMMARY_PAD;
        let n = stride * tiles_y;
        self.tiles_x = tiles_x;
        self.tiles_y = tiles_y;
        self.stride = stride;
        for k in 0..3 {
            self.lo[k].resize(n, 0.0);
            self.hi[k].resize(n, 0.0);
        }
        self.boxes.resize(tiles_x * tiles_y, [0.0; 8]);
        (tiles_x, stride)
    }

    /// The colour box of the tiles `tx` x `ty` together, channel-wise minimum and maximum:
    /// the element-wise minimum of their [`ImageSummary::boxes`], one vector instruction a
    /// tile.
    #[inline(always)]
    pub fn union_box(
        &self,
        tx: std::ops::RangeInclusive<usize>,
        ty: std::ops::RangeInclusive<usize>,
    ) -> ([f32; 3], [f32; 3]) {
        let mut union = [f32::INFINITY; 8];
        for y in *ty.start()..*ty.end() + 1 {
            let row = &self.boxes[y * self.tiles_x..(y + 1) * self.tiles_x];
            for b in &row[tx.clone()] {
                for (u, &v) in union.iter_mut().zip(b) {
                    *u = if *u < v { *u } else { v };
                }
            }
        }
        let [l0, l1, l2, h0, h1, h2, _, _] = union;
        ([l0, l1, l2], [-h0, -h1, -h2])
    }

    /// The colour box of tile `t` (row-major index over `tiles_x` tiles per row):
    /// channel-wise minimum and maximum.
    pub fn tile_box(&self, t: usize) -> ([f32; 3], [f32; 3]) {
        let t = t / self.tiles_x * self.stride + t % self.tiles_x;
        (
            [self.lo[0][t], self.lo[1][t], self.lo[2][t]],
            [self.hi[0][t], self.hi[1][t], self.hi[2][t]],
        )
    }
}

/// Each chunk of a band from `starts` reduced over the band's rows (`rows()`, at least one,
/// each `row_bytes` long) in registers, element-wise minima into `acc.0` and maxima into
/// `acc.1` at the chunk's place.
#[inline(always)]
fn reduce_chunks<'a, I: Iterator<Item = &'a [u8]>>(
    starts: impl Iterator<Item = usize>,
    row_bytes: usize,
    acc: (&mut [u8], &mut [u8]),
    rows: impl Fn() -> I,
) {
    for at in starts {
        // Checked once here, so that the rows' loop has no bounds check.
        assert!(at + CHUNK <= row_bytes, "a chunk lies within its row");
        let chunk =
            |row: &[u8]| -> [u8; CHUNK] { row[at..at + CHUNK].try_into().expect("a chunk") };
        let mut rows = rows();
        let first = chunk(rows.next().expect("a band has a row"));
        let (mut lo, mut hi) = (first, first);
        for row in rows {
            let b = chunk(row);
            for i in 0..CHUNK {
                lo[i] = lo[i].min(b[i]);
                hi[i] = hi[i].max(b[i]);
            }
        }
        acc.0[at..at + CHUNK].copy_from_slice(&lo);
        acc.1[at..at + CHUNK].copy_from_slice(&hi);
    }
}

/// Where [`ImageSummary::update`] writes a band's tiles: their entries in the channel arrays
/// and their boxes, in the one layout [`ImageSummary::union_box`] reads.
struct BandTiles<'a> {
    lo: [&'a mut [f32]; 3],
    hi: [&'a mut [f32]; 3],
    boxes: &'a mut [[f32; 8]],
}

impl BandTiles<'_> {
    /// Tile `t`'s minima and maxima.
    #[inline(always)]
    fn set(&mut self, t: usize, lo: [u8; 3], hi: [u8; 3]) {
        let [a0, a1, a2] = lo.map(f32::from);
        let [b0, b1, b2] = hi.map(f32::from);
        self.set_floats(t, [a0, a1, a2, 0.0, b0, b1, b2, 0.0]);
    }

    /// Tile `t`'s minima and maxima as floats, `[lo r, g, b, _, hi r, g, b, _]` (the form an
    /// AVX2 conversion gives; the two unused lanes may hold anything finite).
    #[inline(always)]
    fn set_floats(&mut self, t: usize, v: [f32; 8]) {
        let [a0, a1, a2, _, b0, b1, b2, _] = v;
        let [l0, l1, l2] = &mut self.lo;
        let [h0, h1, h2] = &mut self.hi;
        (l0[t], l1[t], l2[t], h0[t], h1[t], h2[t]) = (a0, a1, a2, b0, b1, b2);
        self.boxes[t] = [a0, a1, a2, -b0, -b1, -b2, 0.0, 0.0];
    }
}

/// The tile stage by halving whole rows: pixel `i` folds in pixel `i + 1`, then `i + 2`,
/// then `i + 4`, so that the first pixel of each tile holds the extremes of all eight. Every
/// pass is one loop over a row of bytes, which the compiler vectorises.
#[inline(always)]
fn tiles_by_folds(scratch: &mut [Vec<u8>; 4], folded: usize, full: usize, mut out: BandTiles<'_>) {
    let [acc_lo, acc_hi, tmp_lo, tmp_hi] = scratch;
    fold(acc_lo, tmp_lo, 3, folded, u8::min);
    fold(acc_hi, tmp_hi, 3, folded, u8::max);
    fold(tmp_lo, acc_lo, 6, folded, u8::min);
    fold(tmp_hi, acc_hi, 6, folded, u8::max);
    fold(acc_lo, tmp_lo, 12, folded, u8::min);
    fold(acc_hi, tmp_hi, 12, folded, u8::max);
    // Each full tile's extremes sit in its first pixel: read tile by tile, the six values at
    // once (a chunk per tile, not a strided iterator per channel).
    for (t, (lo, hi)) in tmp_lo
        .chunks_exact(TILE * 3)
        .zip(tmp_hi.chunks_exact(TILE * 3))
        .take(full)
        .enumerate()
    {
        out.set(t, [lo[0], lo[1], lo[2]], [hi[0], hi[1], hi[2]]);
    }
}

/// The tile stage with AVX2, the same extremes: each tile's 24 bytes as the 16 from its start
/// and the 16 from its ninth byte, halved in registers by byte shifts (pixels 0-3 with 4-7,
/// then 0-1 with 2-3, then 0 with 1). Reachable only from code compiled for AVX2
/// (`update_dispatched`).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
fn tiles_avx2(scratch: &mut [Vec<u8>; 4], _folded: usize, full: usize, mut out: BandTiles<'_>) {
    use std::arch::x86_64::{
        __m128i, _mm256_cvtepi32_ps, _mm256_cvtepu8_epi32, _mm_max_epu8, _mm_min_epu8,
        _mm_srli_si128, _mm_unpacklo_epi32,
    };
    let [acc_lo, acc_hi, _, _] = scratch;
    let load = |bytes: &[u8], at: usize| -> __m128i {
        bytemuck::cast(<[u8; 16]>::try_from(&bytes[at..at + 16]).expect("16 bytes"))
    };
    for t in 0..full {
        let o = t * TILE * 3;
        // Pixels 0-3 are bytes 0-11 of the first load, pixels 4-7 bytes 4-15 of the second.
        let (la, lb) = (load(acc_lo, o), load(acc_lo, o + 8));
        let lo = _mm_min_epu8(la, _mm_srli_si128::<4>(lb));
        let lo = _mm_min_epu8(lo, _mm_srli_si128::<6>(lo));
        let lo = _mm_min_epu8(lo, _mm_srli_si128::<3>(lo));
        let (ha, hb) = (load(acc_hi, o), load(acc_hi, o + 8));
        let hi = _mm_max_epu8(ha, _mm_srli_si128::<4>(hb));
        let hi = _mm_max_epu8(hi, _mm_srli_si128::<6>(hi));
        let hi = _mm_max_epu8(hi, _mm_srli_si128::<3>(hi));
        // Bytes 0-2 of each are the tile's extremes: both as eight floats at once.
        let both = _mm256_cvtepi32_ps(_mm256_cvtepu8_epi32(_mm_unpacklo_epi32(lo, hi)));
        out.set_floats(t, bytemuck::cast(both));
    }
}

/// Bytes of a row reduced together over a band of rows: two SSE vectors.
const CHUNK: usize = 32;

/// `dst[i] = op(src[i], src[i + step])` for `i` in `0..n` (`src` holds `n + step` bytes at
/// least). A vectorised loop; with `n` a whole number of chunks its scalar remainder is empty.
#[inline(always)]
fn fold(src: &[u8], dst: &mut [u8], step: usize, n: usize, op: fn(u8, u8) -> u8) {
    for ((d, &a), &b) in dst[..n].iter_mut().zip(&src[..n]).zip(&src[step..step + n]) {
        *d = op(a, b);
    }
}

/// One step's input to the learner: six IR readings in [0, 1] and a camera image.
#[derive(Clone, Debug, PartialEq)]
pub struct Perception {
    ir: [f32; IR_SENSORS],
    image: Image,
    summary: ImageSummary,
}

impl Perception {
    /// Builds a perception. IR readings are clamped into [0, 1]; NaN or infinite ones are refused
    /// (REP 117 interpretation belongs to the caller that knows the sensor).
    pub fn new(ir: [f32; IR_SENSORS], image: Image) -> Result<Self, PerceptionError> {
        let ir = sanitise_ir(ir)?;
        let summary = ImageSummary::of(&image);
        Ok(Self { ir, image, summary })
    }

    /// Replaces the readings and the image in place, reusing the buffers (the hot loop of an
    /// in-process experiment renders straight into [`Perception::image_mut`] then calls this).
    pub fn refresh(&mut self, ir: [f32; IR_SENSORS]) -> Result<(), PerceptionError> {
        self.ir = sanitise_ir(ir)?;
        self.summary.update(&self.image);
        Ok(())
    }

    /// The image, to draw into before [`Perception::refresh`].
    pub fn image_mut(&mut self) -> &mut Image {
        &mut self.image
    }

    /// Normalised IR readings.
    pub fn ir(&self) -> &[f32; IR_SENSORS] {
        &self.ir
    }

    /// The camera image.
    pub fn image(&self) -> &Image {
        &self.image
    }

    /// The tile summary of the image.
    pub fn summary(&self) -> &ImageSummary {
        &self.summary
    }
}

fn sanitise_ir(ir: [f32; IR_SENSORS]) -> Result<[f32; IR_SENSORS], PerceptionError> {
    let mut out = ir;
    for (index, v) in out.iter_mut().enumerate() {
        if !v.is_finite() {
            return Err(PerceptionError::NonFiniteIr { index, value: *v });
        }
        *v = v.clamp(0.0, 1.0);
    }
    Ok(out)
}

/// [`ImageSummary::update`], compiled once per target and chosen at run time on the first call (see
/// ARCHITECTURE, "Targets"): the same results on every target.
#[multiversion::multiversion(targets("x86_64+avx+avx2"))]
fn update_dispatched(this: &mut ImageSummary, image: &Image) {
    multiversion::target::match_target! {
        "x86_64+avx2" => this.update_frame(image, |s, f, n, out| tiles_avx2(s, f, n, out)),
        _ => this.update_frame(image, tiles_by_folds),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn image_size_is_checked() {
        assert!(Image::from_rgb(80, 60, vec![0; 80 * 60 * 3]).is_ok());
        assert!(matches!(
            Image::from_rgb(80, 60, vec![0; 10]),
            Err(PerceptionError::BadImageSize { .. })
        ));
        assert!(matches!(
            Image::from_rgb(0, 60, vec![]),
            Err(PerceptionError::EmptyImage { .. })
        ));
    }

    #[test]
    fn ir_is_clamped_and_nan_refused() {
        let p = Perception::new([-1.0, 0.5, 2.0, 0.0, 1.0, 0.3], Image::black(4, 4)).unwrap();
        assert_eq!(p.ir(), &[0.0, 0.5, 1.0, 0.0, 1.0, 0.3]);
        assert!(Perception::new([f32::NAN, 0.0, 0.0, 0.0, 0.0, 0.0], Image::black(4, 4)).is_err());
        assert!(
            Perception::new([0.0, f32::INFINITY, 0.0, 0.0, 0.0, 0.0], Image::black(4, 4)).is_err()
        );
    }

    /// The summary equals a plain per-tile scan, for odd sizes and partial tiles too.
    #[test]
    fn summary_equals_a_plain_scan() {
        let mut z = 0x9E37_79B9u32;
        let mut next = || {
            z ^= z << 13;
            z ^= z >> 17;
            z ^= z << 5;
            z
        };
        let mut refreshed = Perception::new([0.0; 6], Image::black(1, 1)).unwrap();
        for _ in 0..200 {
            let (w, h) = (1 + next() as usize % 90, 1 + next() as usize % 27);
            let rgb: Vec<u8> = (0..w * h * 3).map(|_| next() as u8).collect();
            let img = Image::from_rgb(w, h, rgb).unwrap();
            let s = ImageSummary::of(&img);
            // The summary chosen for this machine's CPU equals the baseline one.
            let mut baseline = ImageSummary::of(&Image::black(1, 1));
            baseline.update_frame(&img, tiles_by_folds);
            assert_eq!(
                baseline, s,
                "{w}x{h}: dispatched and baseline summaries differ"
            );
            for ty in 0..s.tiles_y {
                for tx in 0..s.tiles_x {
                    let (mut lo, mut hi) = ([255.0f32; 3], [0.0f32; 3]);
                    for y in ty * TILE..((ty + 1) * TILE).min(h) {
                        for x in tx * TILE..((tx + 1) * TILE).min(w) {
                            let p = img.pixel(x, y);
                            for k in 0..3 {
                                lo[k] = lo[k].min(p[k] as f32);
                                hi[k] = hi[k].max(p[k] as f32);
                            }
                        }
                    }
                    assert_eq!(
                        s.tile_box(ty * s.tiles_x + tx),
                        (lo, hi),
                        "{w}x{h} tile {tx},{ty}"
                    );
                    assert_eq!(
                        s.boxes[ty * s.tiles_x + tx],
                        [lo[0], lo[1], lo[2], -hi[0], -hi[1], -hi[2], 0.0, 0.0],
                        "{w}x{h} tile {tx},{ty} bytes"
                    );
                }
            }
            // Refreshing a perception in place gives the same summary as a fresh one.
            *refreshed.image_mut() = img.clone();
            refreshed.refresh([0.0; 6]).unwrap();
            assert_eq!(refreshed.summary(), &s);
        }
    }

    #[test]
    fn union_box_is_the_union_of_its_tiles() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        for (w, h) in [(80, 60), (20, 10), (8, 8), (17, 33)] {
            let rgb = (0..w * h * 3).map(|_| rng.random::<u8>()).collect();
            let s = ImageSummary::of(&Image::from_rgb(w, h, rgb).unwrap());
            for x0 in 0..s.tiles_x {
                for x1 in x0..s.tiles_x {
                    for y0 in 0..s.tiles_y {
                        for y1 in y0..s.tiles_y {
                            let (mut lo, mut hi) = ([f32::INFINITY; 3], [f32::NEG_INFINITY; 3]);
                            for ty in y0..=y1 {
                                for tx in x0..=x1 {
                                    let (l, u) = s.tile_box(ty * s.tiles_x + tx);
                                    for k in 0..3 {
                                        lo[k] = lo[k].min(l[k]);
                                        hi[k] = hi[k].max(u[k]);
                                    }
                                }
                            }
                            assert_eq!(
                                s.union_box(x0..=x1, y0..=y1),
                                (lo, hi),
                                "{w}x{h} tiles {x0}..={x1} x {y0}..={y1}"
                            );
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn summary_boxes_bound_their_pixels() {
        let mut img = Image::black(20, 10);
        img.set_pixel(3, 2, [200, 10, 30]);
        img.set_pixel(17, 9, [5, 250, 7]);
        let s = ImageSummary::of(&img);
        assert_eq!((s.tiles_x, s.tiles_y), (3, 2));
        assert_eq!(s.tile_box(0), ([0.0; 3], [200.0, 10.0, 30.0]));
        assert_eq!(s.tile_box(5), ([0.0; 3], [5.0, 250.0, 7.0]));
        assert_eq!(s.tile_box(1), ([0.0; 3], [0.0; 3]));
    }
}
