//! The camera's scratch buffers, kept across frames so that rendering allocates nothing:
//! per-column entered solids, per-solid looks, the glow's buffers, spans and layers.

use super::*;

/// Per column (per frame): how many solids the ray enters, and the rows, depth and colour of
/// the last of them (see [`PerSolid`]), in one of two buffers that the solids' pass writes in
/// turn.
#[derive(Clone, Debug, Default)]
pub(super) struct Entered {
    pub(super) count: Vec<u32>,
    pub(super) last: [LastEntered; 2],
    /// Per solid, whether any column's ray enters it.
    pub(super) solids: Vec<bool>,
}

/// See [`Entered`].
#[derive(Clone, Debug, Default)]
pub(super) struct LastEntered {
    pub(super) r0: Vec<u32>,
    pub(super) r1: Vec<u32>,
    pub(super) z: Vec<f32>,
    pub(super) colour: Vec<u32>,
}

impl Entered {
    pub(super) fn resize(&mut self, w: usize) {
        self.count.resize(w, 0);
        for l in &mut self.last {
            for v in [&mut l.r0, &mut l.r1, &mut l.colour] {
                v.resize(w, 0);
            }
            l.z.resize(w, 0.0);
        }
    }
}

/// Per solid and column (per frame), what the solid shows in the column if the column's ray
/// enters it: depth, first row and one past its last, and lit, shaded colour as a pixel.
#[derive(Clone, Debug, Default)]
pub(super) struct PerSolid {
    pub(super) z: Vec<f32>,
    pub(super) r0: Vec<u32>,
    pub(super) r1: Vec<u32>,
    pub(super) colour: Vec<u32>,
}

impl PerSolid {
    /// Room for `len` entries.
    pub(super) fn resize(&mut self, len: usize) {
        self.z.resize(len, 0.0);
        self.r0.resize(len, 0);
        self.r1.resize(len, 0);
        self.colour.resize(len, 0);
    }
}

/// Scratch for the light's glow: alpha (in 1/256) per pixel and per byte of one row's run, and
/// the light's colour repeated over a row's bytes.
#[derive(Clone, Debug, Default)]
pub(super) struct GlowScratch {
    /// Per column, the squared distance from the light's centre along the row.
    pub(super) px2: Vec<f32>,
    pub(super) alpha: Vec<u16>,
    pub(super) spread: Vec<u16>,
    pub(super) light: Vec<u16>,
    pub(super) light_colour: Option<Rgb>,
}

impl GlowScratch {
    /// Room for a row of `w` pixels of a light of colour `lc`.
    pub(super) fn prepare(&mut self, w: usize, lc: Rgb) {
        if self.light.len() != 3 * w || self.light_colour != Some(lc) {
            self.px2 = vec![0.0; w];
            self.alpha = vec![0; w];
            self.spread = vec![0; 3 * w];
            self.light = (0..3 * w).map(|i| lc[i % 3] as u16).collect();
            self.light_colour = Some(lc);
        }
    }
}

/// One solid in one image column.
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct Span {
    /// Perpendicular depth (m).
    pub(super) z: f32,
    /// The rows whose centres lie between its top and bottom edges, as a half-open range.
    pub(super) rows: (u32, u32),
    /// Shaded and lit colour, as a pixel (see [`pixel`]).
    pub(super) colour: u32,
}

/// `x.ceil()` as an integer, saturating at the `i32` range (NaN gives 0), without the libm
/// call that `ceil` compiles to on baseline x86-64.
#[inline(always)]
pub(super) fn ceil(x: f32) -> i32 {
    let t = x as i32;
    t.saturating_add(((t as f32) < x) as i32)
}

/// The spans of a frame as layers over the columns: layer `l` holds each column's `l`-th
/// visible span (far first) as its rows and colour, an empty range where a column has fewer.
/// Painting the layers in order over a row is each column's painter's order.
#[derive(Clone, Debug, Default)]
pub(super) struct Layers {
    /// Columns per layer.
    pub(super) width: usize,
    /// Per layer and column, the span's first row and one past its last (`i32`, so that the
    /// range test is two signed compares, which vectorise on any x86-64).
    pub(super) start: Vec<i32>,
    pub(super) end: Vec<i32>,
    /// Per layer and column, the span's colour as a pixel (see [`pixel`]).
    pub(super) colour: Vec<u32>,
    /// Per layer and column, the span's depth, for the light's depth test.
    pub(super) z: Vec<f32>,
    /// Per layer, the rows some column's span in it covers.
    pub(super) rows: Vec<(u32, u32)>,
    /// Layers in use: the most spans a column shows.
    pub(super) depth: usize,
}

impl Layers {
    /// Layers for a frame of `w` columns and at most `n` spans a column, none in use. Their
    /// entries are left as they were: [`single_spans`] sets the first layer whole, and
    /// [`Layers::empty_upper`] empties the others before [`Layers::set_column`] sets a column's
    /// spans in them (no layer past the first is read otherwise).
    pub(super) fn clear(&mut self, w: usize, n: usize) {
        // At least one layer, which `single_spans` sets whole even with no solids.
        let n = n.max(1);
        self.width = w;
        for v in [&mut self.start, &mut self.end] {
            v.resize(n * w, 0);
        }
        self.colour.resize(n * w, 0);
        self.z.resize(n * w, 0.0);
        self.rows.clear();
        self.rows.resize(n, (u32::MAX, 0));
        self.depth = 0;
    }

    /// Empties every layer but the first (no span in any column).
    pub(super) fn empty_upper(&mut self) {
        let w = self.width;
        self.start[w..].fill(0);
        self.end[w..].fill(0);
    }

    /// Column `c`'s visible spans, far first.
    #[inline(always)]
    pub(super) fn set_column(&mut self, c: usize, spans: &[Span]) {
        let w = self.width;
        for (l, span) in spans.iter().enumerate() {
            let (r0, r1) = span.rows;
            self.start[l * w + c] = r0 as i32;
            self.end[l * w + c] = r1 as i32;
            self.colour[l * w + c] = span.colour;
            self.z[l * w + c] = span.z;
            let rows = &mut self.rows[l];
            *rows = (rows.0.min(r0), rows.1.max(r1));
        }
        self.depth = self.depth.max(spans.len());
    }

    /// The first layer's starts, ends, depths and colours, for [`single_spans`] to set whole
    /// (the layers have at least one, see [`Layers::clear`]).
    pub(super) fn first_layer(&mut self) -> (&mut [i32], &mut [i32], &mut [f32], &mut [u32]) {
        let w = self.width;
        (
            &mut self.start[..w],
            &mut self.end[..w],
            &mut self.z[..w],
            &mut self.colour[..w],
        )
    }

    /// Records that the first layer's spans cover `rows` (first, one past the last), when
    /// some column has a span in it.
    pub(super) fn cover_first(&mut self, rows: Option<(u32, u32)>) {
        if let Some((lo, hi)) = rows {
            let first = &mut self.rows[0];
            *first = (first.0.min(lo), first.1.max(hi));
            self.depth = self.depth.max(1);
        }
    }

    /// Whether some column's span in layer `l` covers row `y`.
    #[inline(always)]
    pub(super) fn covers(&self, l: usize, y: u32) -> bool {
        let (r0, r1) = self.rows[l];
        r0 <= y && y < r1
    }

    /// Whether some span covers row `y`.
    pub(super) fn any_covers(&self, y: u32) -> bool {
        (0..self.depth).any(|l| self.covers(l, y))
    }

    /// Paints layer `l` over row `y`'s pixels `px` into `to`. Into another buffer, so that
    /// each pixel is a plain store: LLVM makes a masked store of a select stored back to where
    /// it was loaded from, and those are slow on AMD's Zen.
    #[inline(always)]
    pub(super) fn paint(&self, l: usize, y: u32, px: &[u32], to: &mut [u32]) {
        let w = px.len();
        let to = &mut to[..w];
        let at = l * w;
        let (start, end, colour) = (
            &self.start[at..at + w],
            &self.end[at..at + w],
            &self.colour[at..at + w],
        );
        let y = y as i32;
        // A mask, not a select: LLVM turns `if inside { colour } else { px }` into a load
        // through a selected pointer, which does not vectorise.
        for c in 0..w {
            let mask = (((start[c] <= y) & (y < end[c])) as u32).wrapping_neg();
            to[c] = (colour[c] & mask) | (px[c] & !mask);
        }
    }
}

/// Scales a colour by a brightness factor.
#[inline]
pub(super) fn scale(c: Rgb, f: f32) -> Rgb {
    // Round half up; the float-to-int cast saturates at 255.
    c.map(|v| (v as f32 * f + 0.5) as u8)
}
