//! The camera's pyramid fuzzy number with its colour vector (paper, section 3.1: "a pyramid
//! fuzzy number ... appended color vector which indicates what color causes the pyramid fuzzy
//! number to activate well ... five variables").
//!
//! Genes: image position `(u, v)` (column and row, both in [0, 1], (0, 0) top-left) and colour
//! `(r, g, b)` in [0, 1]. For a pixel with centre `(x, y)` and colour `c`:
//!
//! * position membership, a square pyramid of fixed half-widths `wu`, `wv`:
//!   `p(x, y) = max(0, 1 - max(|x - u| / wu, |y - v| / wv))`;
//! * colour membership, a triangle in the L-infinity RGB distance with half-width `wc`:
//!   `s(c) = max(0, 1 - max_k |c_k - g_k| / wc)`.
//!
//! The degree of the rule's camera part is the possibility that this colour appears around
//! this position: `D = max over pixels of T(p, s)`, `T` the configured t-norm (sup-t
//! composition). It is 1 when the exact colour sits at the exact position and falls as the
//! nearest good-enough colour moves away or the colour drifts.
//!
//! Computing `D` naively costs a scan of the pyramid's support for every rule. We compute it
//! exactly by branch and bound over the 8x8 tiles of [`ImageSummary`](crate::perception::ImageSummary): a tile's best possible
//! value is `T(p at its nearest pixel centre, s at its colour box's nearest point)`; tiles are
//! visited best bound first and the search stops when no remaining bound beats the best value
//! found (or the caller's floor). Before any tile, the colour box of the whole support (the
//! union of its tiles' boxes) bounds them all, and ends most calls below the floor.

use serde::{Deserialize, Serialize};

use crate::config::TNorm;
use crate::perception::{Perception, SUMMARY_PAD, TILE};

const _: () = assert!(
    SUMMARY_PAD + 1 >= LANES,
    "a lane group may start at the last tile"
);

/// The camera condition: pyramid position and colour.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Pyramid {
    /// Column position of the apex, in [0, 1] (0 = left edge).
    pub u: f32,
    /// Row position of the apex, in [0, 1] (0 = top edge).
    pub v: f32,
    /// Colour vector, channels in [0, 1].
    pub colour: [f32; 3],
}

/// The fixed shape shared by all pyramids of a rule base.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PyramidShape {
    /// Half-width along columns (image width = 1).
    pub half_u: f32,
    /// Half-width along rows (image height = 1).
    pub half_v: f32,
    /// Colour half-width, channels in [0, 1].
    pub half_colour: f32,
    /// Combination of position and colour membership.
    pub t_norm: TNorm,
}

/// Reusable buffers of the tile search, so that matching allocates nothing per step.
#[derive(Clone, Debug, Default)]
pub struct PyramidScratch {
    candidates: Vec<(f32, u32)>,
    /// Per tile column of the support, the scaled column distance bound.
    tile_dx: Vec<f32>,
    /// Normalised pixel centres of every column and every row, for the image size in
    /// `centres_for`: the divisions of [`Prepared::dx`] and [`Prepared::dy`], done once.
    column_centres: Vec<f32>,
    row_centres: Vec<f32>,
    centres_for: (usize, usize),
}

impl PyramidScratch {
    /// Fills the pixel centre tables for a `w` x `h` image unless they are for that size.
    fn ensure_centres(&mut self, w: usize, h: usize) {
        if self.centres_for != (w, h) {
            self.column_centres = (0..w).map(|x| centre(x, w as f32)).collect();
            self.row_centres = (0..h).map(|y| centre(y, h as f32)).collect();
            self.centres_for = (w, h);
        }
    }
}

/// Normalised centre of pixel `i` of `n`.
#[inline]
fn centre(i: usize, n: f32) -> f32 {
    (i as f32 + 0.5) / n
}

/// A pixel index range `[lo, hi]` that holds every pixel whose centre lies strictly inside
/// `centre +- half` on an axis of `n` pixels, or `None` when there is none: that range
/// widened by one pixel each way, because the membership is computed as
/// `1 - |c - centre| / half`, whose rounding can leave a pixel the range's own arithmetic puts
/// just outside with a membership of some 1e-7 (the pixels the widening adds have
/// memberships of at most that, or none, and the search gives them their exact value).
#[inline]
fn support(centre: f32, half: f32, n: usize) -> Option<(usize, usize)> {
    let nf = n as f32;
    let lo = ((centre - half) * nf - 0.5).ceil() - 1.0;
    let hi = ((centre + half) * nf - 0.5).floor() + 1.0;
    let (lo, hi) = (lo.max(0.0), hi.min(nf - 1.0));
    (lo <= hi).then_some((lo as usize, hi as usize))
}

/// Tiles bounded together: one AVX vector of `f32` (two SSE vectors on older CPUs); the
/// support of the default pyramid spans six or seven tiles across.
const LANES: usize = 8;

/// The larger of two values, as one `maxss`/`maxps` (no NaN handling: none reach it).
#[inline(always)]
fn fmax(a: f32, b: f32) -> f32 {
    if a > b {
        a
    } else {
        b
    }
}

/// The smaller of two values, as one `minss`/`minps` (no NaN handling: none reach it).
#[inline(always)]
fn fmin(a: f32, b: f32) -> f32 {
    if a < b {
        a
    } else {
        b
    }
}

/// The t-norm of `a` and `b`, product or minimum, as a select between both results rather
/// than a branch, so that lane loops stay branch-free; equal to `TNorm::apply` on every value
/// they see (no NaN).
#[inline(always)]
fn t_norm(product: bool, a: f32, b: f32) -> f32 {
    let (by_product, by_min) = (a * b, fmin(a, b));
    if product {
        by_product
    } else {
        by_min
    }
}

/// Distance from `x` to the interval `[a, b]`.
#[inline]
fn to_interval(x: f32, a: f32, b: f32) -> f32 {
    if x < a {
        a - x
    } else if x > b {
        x - b
    } else {
        0.0
    }
}

/// The genes and shape in the form the per-pixel arithmetic uses; shared by the naive and the
/// branch-and-bound paths so that both compute bit-identical values.
struct Prepared {
    u: f32,
    v: f32,
    g255: [f32; 3],
    inv_u: f32,
    inv_v: f32,
    inv_cw: f32,
}

impl Prepared {
    #[inline]
    fn new(p: &Pyramid, shape: &PyramidShape) -> Self {
        Self {
            u: p.u,
            v: p.v,
            g255: p.colour.map(|c| c * 255.0),
            inv_u: 1.0 / shape.half_u,
            inv_v: 1.0 / shape.half_v,
            inv_cw: 1.0 / (shape.half_colour * 255.0),
        }
    }

    /// Scaled row distance of the normalised row centre `cy`.
    #[inline]
    fn dy(&self, cy: f32) -> f32 {
        (cy - self.v).abs() * self.inv_v
    }

    /// Scaled column distance of the normalised column centre `cx`.
    #[inline]
    fn dx(&self, cx: f32) -> f32 {
        (cx - self.u).abs() * self.inv_u
    }

    /// Colour membership of an rgb8 pixel.
    #[inline]
    fn colour(&self, px: &[u8]) -> f32 {
        self.colour_of([px[0], px[1], px[2]].map(f32::from))
    }

    /// Colour membership of a pixel whose channels are given as floats in 0..=255.
    #[inline(always)]
    fn colour_of(&self, c: [f32; 3]) -> f32 {
        let dc = fmax(
            fmax((c[0] - self.g255[0]).abs(), (c[1] - self.g255[1]).abs()),
            (c[2] - self.g255[2]).abs(),
        );
        1.0 - dc * self.inv_cw
    }
}

impl Pyramid {
    /// Position membership of the pixel centre `(x, y)` (normalised coordinates).
    #[inline]
    pub fn position_membership(&self, x: f32, y: f32, shape: &PyramidShape) -> f32 {
        // The same arithmetic as matching, so that both give bit-identical values.
        let pr = Prepared::new(self, shape);
        (1.0 - pr.dx(x).max(pr.dy(y))).max(0.0)
    }

    /// Colour membership of an rgb8 pixel.
    #[inline]
    pub fn colour_membership(&self, px: [u8; 3], shape: &PyramidShape) -> f32 {
        Prepared::new(self, shape).colour(&px).max(0.0)
    }

    /// The degree by a plain scan of every pixel: the definition, kept as the test oracle and as
    /// the baseline of the benchmark.
    pub fn degree_naive(&self, p: &Perception, shape: &PyramidShape) -> f32 {
        let img = p.image();
        let (w, h) = (img.width(), img.height());
        let pr = Prepared::new(self, shape);
        let mut best = 0.0f32;
        for y in 0..h {
            let dy = pr.dy(centre(y, h as f32));
            for x in 0..w {
                let pos = (1.0 - pr.dx(centre(x, w as f32)).max(dy)).max(0.0);
                let col = pr.colour(&img.pixel(x, y)).max(0.0);
                best = best.max(shape.t_norm.apply(pos, col));
            }
        }
        best
    }

    /// The exact degree `D` if `D >= floor`; otherwise some value below `floor`. With
    /// `floor = 0` it is always exact.
    pub fn degree_above(
        &self,
        p: &Perception,
        shape: &PyramidShape,
        floor: f32,
        scratch: &mut PyramidScratch,
    ) -> f32 {
        degree_above_dispatched(self, p, shape, floor, scratch)
    }

    /// The body of [`Pyramid::degree_above`], inlined into each target's version
    /// (`degree_above_dispatched`). Called directly, it is the baseline version that the
    /// tests compare the dispatched one with.
    ///
    /// `planar` spreads a row of a tile's pixels into channel lanes: [`planar_by_pixels`] or,
    /// on AVX2, [`planar_avx2`].
    #[inline(always)]
    fn degree_above_frame(
        &self,
        p: &Perception,
        shape: &PyramidShape,
        floor: f32,
        scratch: &mut PyramidScratch,
        planar: impl Fn(&[u8], usize, usize, &mut [[f32; TILE]; 3]),
    ) -> f32 {
        let img = p.image();
        let sum = p.summary();
        let (w, h) = (img.width(), img.height());
        let (Some((x_lo, x_hi)), Some((y_lo, y_hi))) = (
            support(self.u, shape.half_u, w),
            support(self.v, shape.half_v, h),
        ) else {
            return 0.0;
        };
        scratch.ensure_centres(w, h);
        let pr = Prepared::new(self, shape);
        let product = shape.t_norm == TNorm::Product;
        let (tx_lo, tx_hi) = (x_lo / TILE, x_hi / TILE);

        let [gr, gg, gb] = pr.g255;
        // A candidate's bound reaches the floor and is not the -1 flag.
        let keep = floor.max(0.0);
        // The colour box of the whole support, the element-wise minimum of its tiles' boxes,
        // bounds every tile's colour membership (a tile's bound is at most its colour
        // membership): when even it cannot reach `keep`, no tile is a candidate. Most rules'
        // colours are nowhere in their support, so most calls end here.
        let (ty_lo, ty_hi) = (y_lo / TILE, y_hi / TILE);
        let ([lr, lg, lb], [hr, hg, hb]) = sum.union_box(tx_lo..=tx_hi, ty_lo..=ty_hi);
        let dc = fmax(
            fmax(fmax(lr - gr, gr - hr), fmax(lg - gg, gg - hg)),
            fmax(fmax(lb - gb, gb - hb), 0.0),
        );
        let col_bound = 1.0 - dc * pr.inv_cw;
        if !(col_bound > 0.0 && col_bound >= keep) {
            return 0.0; // what the search below returns when no tile is a candidate
        }

        // Bounds of every tile of the support, a row of tiles at a time with straight-line
        // arithmetic over the channel arrays (vectorised), keeping those that reach `floor`.
        let PyramidScratch {
            candidates,
            tile_dx,
            column_centres: cx,
            row_centres: cy,
            ..
        } = scratch;
        candidates.clear();
        tile_dx.clear();
        tile_dx.extend((tx_lo..=tx_hi).map(|tx| {
            let (c0, c1) = ((tx * TILE).max(x_lo), (tx * TILE + TILE - 1).min(x_hi));
            to_interval(self.u, cx[c0], cx[c1]) * pr.inv_u
        }));
        // Lanes of eight tiles (one AVX vector); a lane past the support has an infinite
        // distance.
        let groups = tile_dx.len().div_ceil(LANES);
        tile_dx.resize(groups * LANES, f32::INFINITY);
        let lane = |v: &[f32], at: usize| -> [f32; LANES] {
            v[at..at + LANES]
                .try_into()
                .expect("summary rows are padded")
        };
        for ty in ty_lo..=ty_hi {
            let (r0, r1) = ((ty * TILE).max(y_lo), (ty * TILE + TILE - 1).min(y_hi));
            let dy = to_interval(self.v, cy[r0], cy[r1]) * pr.inv_v;
            if 1.0 - dy < floor {
                continue; // every bound of the row is at most 1 - dy
            }
            for g in 0..groups {
                let at = ty * sum.stride + tx_lo + g * LANES;
                let (lr, lg, lb) = (
                    lane(&sum.lo[0], at),
                    lane(&sum.lo[1], at),
                    lane(&sum.lo[2], at),
                );
                let (hr, hg, hb) = (
                    lane(&sum.hi[0], at),
                    lane(&sum.hi[1], at),
                    lane(&sum.hi[2], at),
                );
                let dx = lane(tile_dx, g * LANES);
                // Each step over the eight lanes at once, so that the compiler vectorises across
                // tiles (one closure per lane vectorised across the three channels instead),
                // and the t-norm and the flag as selects rather than branches per lane.
                let mut pos_bound = [0.0f32; LANES];
                let mut col_bound = [0.0f32; LANES];
                let mut bounds = [0.0f32; LANES];
                for l in 0..LANES {
                    pos_bound[l] = 1.0 - fmax(dx[l], dy);
                }
                for l in 0..LANES {
                    let dc = fmax(
                        fmax(fmax(lr[l] - gr, gr - hr[l]), fmax(lg[l] - gg, gg - hg[l])),
                        fmax(fmax(lb[l] - gb, gb - hb[l]), 0.0),
                    );
                    col_bound[l] = 1.0 - dc * pr.inv_cw;
                }
                for l in 0..LANES {
                    let (p, c) = (pos_bound[l], col_bound[l]);
                    let bound = t_norm(product, p, c);
                    // Flag a tile that cannot hold a positive value as -1.
                    bounds[l] = if (p > 0.0) & (c > 0.0) { bound } else { -1.0 };
                }
                // Most groups hold no candidate: one test of all eight lanes first.
                if bounds.iter().all(|&b| b < keep) {
                    continue;
                }
                for (l, &bound) in bounds.iter().enumerate() {
                    if bound >= keep {
                        let tx = tx_lo + g * LANES + l;
                        candidates.push((bound, (ty * sum.tiles_x + tx) as u32));
                    }
                }
            }
        }
        // The best-bound tile first, to raise the running best early; then the others in
        // order, each skipped when its bound cannot beat the running best. Exact, and cheaper
        // than sorting the candidates.
        let Some(first) =
            (0..candidates.len()).max_by(|&a, &b| candidates[a].0.total_cmp(&candidates[b].0))
        else {
            return 0.0;
        };
        candidates.swap(0, first);

        let rgb = img.rgb();
        let mut best = -1.0f32;
        for &(bound, tile) in candidates.iter() {
            if bound <= best {
                continue;
            }
            let (tx, ty) = (tile as usize % sum.tiles_x, tile as usize / sum.tiles_x);
            let (c0, c1) = ((tx * TILE).max(x_lo), (tx * TILE + TILE - 1).min(x_hi));
            let (r0, r1) = ((ty * TILE).max(y_lo), (ty * TILE + TILE - 1).min(y_hi));
            // The tile's columns as a full lane of TILE; a lane past them has an infinite
            // distance, so a position membership of minus infinity.
            let mut dxs = [f32::INFINITY; TILE];
            for (d, &c) in dxs.iter_mut().zip(&cx[c0..=c1]) {
                *d = pr.dx(c);
            }
            // The tile's maximum per lane, folded into the best once the tile is done.
            let mut tile_best = [best; TILE];
            for (&cy, y) in cy[r0..=r1].iter().zip(r0..) {
                let dy = pr.dy(cy);
                if 1.0 - dy <= best || 1.0 - dy < floor {
                    continue;
                }
                // Every pixel of the row at once, without branches: the skips of a pixel-by-
                // pixel scan only save work, they never change the maximum.
                let mut ch = [[0.0f32; TILE]; 3];
                planar(rgb, (y * w + c0) * 3, c1 + 1 - c0, &mut ch);
                // Lane-wise steps and selects, as for the tile bounds.
                for i in 0..TILE {
                    let pos = 1.0 - fmax(dxs[i], dy);
                    let col = pr.colour_of([ch[0][i], ch[1][i], ch[2][i]]);
                    let v = t_norm(product, pos, col);
                    tile_best[i] = fmax(tile_best[i], if col > 0.0 { v } else { -1.0 });
                }
            }
            best = tile_best.iter().fold(best, |a, &v| fmax(a, v));
        }
        best.max(0.0)
    }
}

/// [`Pyramid::degree_above`], compiled once per target and chosen at run time on the first
/// call (see ARCHITECTURE, "Targets"): the same results on every target.
#[multiversion::multiversion(targets("x86_64+avx+avx2"))]
fn degree_above_dispatched(
    this: &Pyramid,
    p: &Perception,
    shape: &PyramidShape,
    floor: f32,
    scratch: &mut PyramidScratch,
) -> f32 {
    multiversion::target::match_target! {
        "x86_64+avx2" => this.degree_above_frame(p, shape, floor, scratch, |rgb, at, n, ch| {
            planar_avx2(rgb, at, n, ch)
        }),
        _ => this.degree_above_frame(p, shape, floor, scratch, planar_by_pixels),
    }
}

/// The `n` (at most [`TILE`]) rgb8 pixels from byte `at` of `rgb` as channel lanes, `ch[k][i]`
/// channel `k` of pixel `i` as a float; the lanes past `n` are left as they are.
#[inline(always)]
fn planar_by_pixels(rgb: &[u8], at: usize, n: usize, ch: &mut [[f32; TILE]; 3]) {
    for (i, px) in rgb[at..at + 3 * n].chunks_exact(3).enumerate() {
        for k in 0..3 {
            ch[k][i] = f32::from(px[k]);
        }
    }
}

/// [`planar_by_pixels`] with AVX2: the eight pixels from `at` spread by two byte shuffles and
/// converted eight at a time. The lanes past `n` then hold the pixels that follow in the
/// image, which the matching gives an infinite distance (their values never count); near the
/// buffer's end it is [`planar_by_pixels`].
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
fn planar_avx2(rgb: &[u8], at: usize, n: usize, ch: &mut [[f32; TILE]; 3]) {
    use std::arch::x86_64::{
        __m128i, __m256i, _mm256_cvtepi32_ps, _mm256_set_m128i, _mm256_shuffle_epi8,
    };
    let Some(bytes) = rgb.get(at..at + 3 * TILE) else {
        return planar_by_pixels(rgb, at, n, ch);
    };
    // The low lane holds bytes 0-15 (pixels 0-3 at 3i + k), the high lane bytes 8-23 (pixels
    // 4-7 at 3i + k - 8); each shuffle puts one channel's byte in the low byte of each of the
    // eight 32-bit lanes and zeroes the rest (index -1).
    let lo: __m128i = bytemuck::cast(<[u8; 16]>::try_from(&bytes[..16]).expect("16 bytes"));
    let hi: __m128i = bytemuck::cast(<[u8; 16]>::try_from(&bytes[8..]).expect("16 bytes"));
    let v = _mm256_set_m128i(hi, lo);
    for (k, lane) in ch.iter_mut().enumerate() {
        let mut index = [-1i8; 32];
        for i in 0..4 {
            index[4 * i] = (3 * i + k) as i8;
            index[16 + 4 * i] = (3 * i + 4 + k) as i8;
        }
        let words = _mm256_shuffle_epi8(v, bytemuck::cast::<[i8; 32], __m256i>(index));
        *lane = bytemuck::cast(_mm256_cvtepi32_ps(words));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::perception::Image;

    fn shape(t_norm: TNorm) -> PyramidShape {
        PyramidShape {
            half_u: 0.2,
            half_v: 0.3,
            half_colour: 0.3,
            t_norm,
        }
    }

    fn perception_with_blob(x: usize, y: usize, c: [u8; 3]) -> Perception {
        let mut img = Image::black(80, 60);
        for yy in y.saturating_sub(2)..(y + 3).min(60) {
            for xx in x.saturating_sub(2)..(x + 3).min(80) {
                img.set_pixel(xx, yy, c);
            }
        }
        Perception::new([0.0; 6], img).unwrap()
    }

    #[test]
    fn exact_colour_at_apex_gives_one() {
        let p = perception_with_blob(40, 30, [255, 255, 0]);
        let pyr = Pyramid {
            u: 40.5 / 80.0,
            v: 30.5 / 60.0,
            colour: [1.0, 1.0, 0.0],
        };
        let mut s = PyramidScratch::default();
        assert_eq!(pyr.degree_above(&p, &shape(TNorm::Min), 0.0, &mut s), 1.0);
    }

    #[test]
    fn degree_falls_with_distance_and_colour() {
        let p = perception_with_blob(40, 30, [255, 255, 0]);
        let mut s = PyramidScratch::default();
        let near = Pyramid {
            u: 0.5,
            v: 0.5,
            colour: [1.0, 1.0, 0.0],
        };
        let far = Pyramid {
            u: 0.62,
            v: 0.5,
            colour: [1.0, 1.0, 0.0],
        };
        let off = Pyramid {
            u: 0.5,
            v: 0.5,
            colour: [1.0, 0.8, 0.0],
        };
        let sh = shape(TNorm::Min);
        let (dn, df, doff) = (
            near.degree_above(&p, &sh, 0.0, &mut s),
            far.degree_above(&p, &sh, 0.0, &mut s),
            off.degree_above(&p, &sh, 0.0, &mut s),
        );
        assert!(dn > df && df > 0.0, "{dn} {df}");
        assert!(dn > doff && doff > 0.0, "{dn} {doff}");
    }

    #[test]
    fn matches_naive_scan_on_blobs() {
        let mut s = PyramidScratch::default();
        for t in [TNorm::Min, TNorm::Product] {
            let sh = shape(t);
            let p = perception_with_blob(10, 50, [30, 200, 90]);
            for i in 0..50 {
                let f = i as f32 / 49.0;
                let pyr = Pyramid {
                    u: f,
                    v: 1.0 - f,
                    colour: [0.1 + 0.01 * i as f32, 0.8, 0.35],
                };
                assert_eq!(
                    pyr.degree_above(&p, &sh, 0.0, &mut s),
                    pyr.degree_naive(&p, &sh)
                );
            }
        }
    }

    /// The degree chosen for this machine's CPU equals the baseline one, bit for bit, for
    /// every floor (the value below a floor is unspecified, but the same on every target).
    #[test]
    fn dispatched_equals_baseline() {
        let (mut a, mut b) = (PyramidScratch::default(), PyramidScratch::default());
        for t in [TNorm::Min, TNorm::Product] {
            let sh = shape(t);
            for k in 0..40 {
                let p = perception_with_blob(7 * k % 80, 11 * k % 60, [30, (5 * k) as u8, 90]);
                for i in 0..50 {
                    let f = i as f32 / 49.0;
                    let pyr = Pyramid {
                        u: (f + 0.37 * k as f32) % 1.0,
                        v: 1.0 - f,
                        colour: [0.1 + 0.01 * i as f32, 0.02 * k as f32 % 1.0, 0.35],
                    };
                    for floor in [0.0, 0.2, 0.5, 0.9] {
                        assert_eq!(
                            pyr.degree_above(&p, &sh, floor, &mut a).to_bits(),
                            pyr.degree_above_frame(&p, &sh, floor, &mut b, planar_by_pixels)
                                .to_bits(),
                            "{t:?} blob {k} pyramid {i} floor {floor}"
                        );
                    }
                }
            }
        }
    }

    /// On camera-like images (a dark background and a few coloured blocks: most pyramids'
    /// colours are nowhere in their support), the degree is exact above every floor and below
    /// the floor otherwise, as the plain scan says. It found the support's edge pixels with a
    /// membership of about 1e-7 dropped (case 182, product t-norm). The cases from 300 on are
    /// of sizes whose last tile of a row is partial, which the AVX2 pixel loads pass over.
    #[test]
    fn exact_above_the_floor_on_block_images() {
        let mut z = 0x2545_F491u32;
        let mut next = move || {
            z ^= z << 13;
            z ^= z >> 17;
            z ^= z << 5;
            z
        };
        let mut s = PyramidScratch::default();
        for case in 0..400 {
            let (w, h) = if case < 300 {
                (80, 60)
            } else {
                [(21, 13), (37, 9), (13, 30), (82, 61)][case % 4]
            };
            let mut img = Image::black(w, h);
            let mut colours = vec![[0u8; 3]];
            for _ in 0..1 + case % 4 {
                let c = [next() as u8, next() as u8, next() as u8];
                let (x0, y0) = (next() as usize % w, next() as usize % h);
                for y in y0..(y0 + 1 + next() as usize % 20).min(h) {
                    for x in x0..(x0 + 1 + next() as usize % 30).min(w) {
                        img.set_pixel(x, y, c);
                    }
                }
                colours.push(c);
            }
            let p = Perception::new([0.0; 6], img).unwrap();
            for t in [TNorm::Min, TNorm::Product] {
                let sh = shape(t);
                for _ in 0..20 {
                    // A colour near one of the image's, or anywhere.
                    let near = colours[next() as usize % colours.len()];
                    let colour: [f32; 3] = if next() % 2 == 0 {
                        near.map(|c| (c as f32 + (next() % 120) as f32 - 60.0).clamp(0.0, 255.0))
                    } else {
                        [0; 3].map(|_: u8| (next() % 256) as f32)
                    };
                    let pyr = Pyramid {
                        u: (next() % 1001) as f32 / 1000.0,
                        v: (next() % 1001) as f32 / 1000.0,
                        colour: colour.map(|c| c / 255.0),
                    };
                    let exact = pyr.degree_naive(&p, &sh);
                    let (f1, f2) = (
                        (next() % 501) as f32 / 1000.0,
                        (next() % 1001) as f32 / 1000.0,
                    );
                    for floor in [0.0, f1, f2] {
                        let d = pyr.degree_above(&p, &sh, floor, &mut s);
                        if exact >= floor {
                            assert_eq!(d, exact, "case {case} {t:?} floor {floor} {pyr:?}");
                        } else {
                            assert!(d < floor, "case {case} {t:?} floor {floor} {pyr:?}");
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn position_membership_agrees_with_matching() {
        // A one-pixel blob: the degree is the position membership of that pixel's centre.
        let mut img = Image::black(80, 60);
        img.set_pixel(47, 33, [255, 255, 0]);
        let p = Perception::new([0.0; 6], img).unwrap();
        let sh = shape(TNorm::Min);
        let pyr = Pyramid {
            u: 0.55,
            v: 0.5,
            colour: [1.0, 1.0, 0.0],
        };
        let mut s = PyramidScratch::default();
        let pos = pyr.position_membership(47.5 / 80.0, 33.5 / 60.0, &sh);
        assert!(pos > 0.0);
        assert_eq!(pyr.degree_above(&p, &sh, 0.0, &mut s), pos);
    }

    #[test]
    fn floor_keeps_values_at_or_above_it_exact() {
        let p = perception_with_blob(40, 30, [255, 255, 0]);
        let sh = shape(TNorm::Min);
        let pyr = Pyramid {
            u: 0.55,
            v: 0.5,
            colour: [1.0, 1.0, 0.1],
        };
        let mut s = PyramidScratch::default();
        let exact = pyr.degree_naive(&p, &sh);
        assert_eq!(pyr.degree_above(&p, &sh, exact, &mut s), exact);
        assert!(pyr.degree_above(&p, &sh, exact + 0.01, &mut s) < exact + 0.01);
    }
}
