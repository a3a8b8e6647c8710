//! The camera's per-frame kernels: the column rays' directions, the solids each column
//! enters, the floor's lookup, the spans of single-solid columns, the nearest solid, and the
//! renderer dispatched per CPU target.

use super::*;

/// Per column, the ray's angle from the optical axis (positive = left) and its cosine.
pub(super) fn column_angles(params: &CameraParams) -> Vec<(f32, f32)> {
    let half = (params.hfov_deg.to_radians() / 2.0).tan();
    (0..params.width)
        .map(|c| {
            let x = 1.0 - 2.0 * (c as f32 + 0.5) / params.width as f32;
            let a = (x * half).atan();
            (a, a.cos())
        })
        .collect()
}

/// The world direction of each column's ray for a robot heading `theta`: the cosine into
/// `dir_x`, the sine into `dir_y`, of the exact angle `theta + a` of each column's angle `a`,
/// rounded once to `f32`. The heading's sine and cosine are rotated by each column's own
/// (`fan`, in `f64`, taken once when the camera is made) in `f64`, which is exact to some
/// 1e-15, so every direction is within half an `f32` ulp of the true one plus that
/// (`fan_directions_are_the_exact_angles_rounded_once`). Before, each column took `sinf` and
/// `cosf` of `theta + a` rounded to `f32` (an error of up to 1.2e-7 before the sine), one C
/// library call a column, a fifth of the 50x1 step's instructions; the rotation is a few
/// vector instructions a column. Inlined into the renderer: IEEE multiplies and adds give the
/// same bits in every target's version, and so does the heading's `sin_cos`, glibc's `sincos`
/// in each (`sincos_is_sin_and_cos` if LLVM ever calls `sin` and `cos` apart).
#[inline(always)]
pub(super) fn fan_directions(
    (s0, c0): (f64, f64),
    fan: &[(f64, f64)],
    dir_x: &mut [f32],
    dir_y: &mut [f32],
) {
    let w = fan.len();
    let (dir_x, dir_y) = (&mut dir_x[..w], &mut dir_y[..w]);
    for c in 0..w {
        let (sa, ca) = fan[c];
        dir_x[c] = (c0 * ca - s0 * sa) as f32;
        dir_y[c] = (s0 * ca + c0 * sa) as f32;
    }
}

/// What [`solid_columns`] needs of a solid and the camera: the solid's top above the optical
/// axis and the axis above the floor, both times the focal length, the horizon's row, the
/// image's rows and the camera's position.
pub(super) struct SolidLook {
    pub(super) above: f32,
    pub(super) below: f32,
    pub(super) horizon: f32,
    pub(super) h: usize,
    pub(super) origin: [f32; 2],
}

/// The depth, rows and lit, shaded colour a solid would show in each column at time of impact
/// `toi` down the column's ray, whether the ray enters it or not, column `c`'s solid being of
/// colour `colour(c)` (one solid's over all columns, or each column's nearest solid's). A
/// function of its own, every slice a parameter, so that LLVM knows them apart (see
/// [`select_entered`]). Every slice as long as `toi`.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub(super) fn solid_columns(
    look: &SolidLook,
    lit: &impl Fn(f32, f32) -> f32,
    colour: impl Fn(usize) -> [f32; 3],
    toi: &[f32],
    cosines: &[f32],
    dir_x: &[f32],
    dir_y: &[f32],
    z_out: &mut [f32],
    r0_out: &mut [u32],
    r1_out: &mut [u32],
    colour_out: &mut [u32],
) {
    let w = toi.len();
    let (cosines, dir_x, dir_y) = (&cosines[..w], &dir_x[..w], &dir_y[..w]);
    let (z_out, r0_out, r1_out, colour_out) = (
        &mut z_out[..w],
        &mut r0_out[..w],
        &mut r1_out[..w],
        &mut colour_out[..w],
    );
    let SolidLook {
        above,
        below,
        horizon,
        h,
        origin: [x, y],
    } = *look;
    for c in 0..w {
        let d = toi[c];
        let z = (d * cosines[c]).max(1e-4);
        z_out[c] = z;
        r0_out[c] = row_index(horizon - above / z, h);
        r1_out[c] = row_index(horizon + below / z, h);
        let f = lit(x + d * dir_x[c], y + d * dir_y[c]);
        // The colour darkened with distance, a depth cue (full at 0 m, 55 % at 1.5 m and
        // beyond), then lit: `scale` twice, channel by channel, with `byte` for its saturating
        // cast (the same byte wherever the cast does not saturate, which covers every column
        // whose ray enters the solid: both factors lie in (0, 1]).
        let sh = (1.0 - 0.3 * z).clamp(0.55, 1.0);
        let ch = |v: f32| byte(byte(v * sh + 0.5) as f32 * f + 0.5);
        let [cr, cg, cb] = colour(c);
        colour_out[c] = ch(cr) | ch(cg) << 8 | ch(cb) << 16;
    }
}

/// Per column, the floor term `B_c = 2 dir . (cam - L)` of the squared distance to the light
/// of a ground point down its ray, `(ex, ey)` being `cam - L` (see the renderer). A function
/// of its own, every slice a parameter, so that LLVM knows them apart; every slice as long as
/// `b`.
#[inline(always)]
pub(super) fn floor_terms(dir_x: &[f32], dir_y: &[f32], (ex, ey): (f32, f32), b: &mut [f32]) {
    let w = b.len();
    let (dir_x, dir_y) = (&dir_x[..w], &dir_y[..w]);
    for c in 0..w {
        b[c] = 2.0 * (dir_x[c] * ex + dir_y[c] * ey);
    }
}

/// Per column of a floor row at `depth` (m ahead of the camera), the lit-floor table's index
/// of the ground point its ray meets there: its squared distance to the light `A + along (B_c +
/// along)`, `along = depth / cos` (`inv_cos`), scaled by `lut_scale`. A function of its own,
/// every slice a parameter, so that LLVM knows them apart; every slice as long as `index`.
#[inline(always)]
pub(super) fn floor_indices(
    depth: f32,
    inv_cos: &[f32],
    b_terms: &[f32],
    (a_term, lut_scale): (f32, f32),
    index: &mut [u32],
) {
    let w = index.len();
    let (inv_cos, b_terms) = (&inv_cos[..w], &b_terms[..w]);
    for c in 0..w {
        let along = depth * inv_cos[c];
        let d2 = a_term + along * (b_terms[c] + along);
        index[c] = lut_index(d2 * lut_scale + 0.5);
    }
}

/// The single-solid columns' pass, over all columns at once: per column, from how many solids
/// its ray enters (`count`) and the rows, depth and colour of the last of them (`r0`, `r1`,
/// `z`, `colour`), how many spans it shows (`kept`: 1 where it enters one solid, else 0 until
/// the pass over the columns that enter several), the first row of floor it shows (`floor`:
/// below a solid whose span starts at or above the horizon row `split`, which hides the floor
/// down to its bottom, else `split`), and its span in the first layer (`start`, `end`, `z0`,
/// `col`; none, rows 0..0, where it does not enter one solid). Returns the least of the floor
/// rows and `h`, and the rows the first layer's spans cover (None for no span). A function of
/// its own, every slice a parameter, so that LLVM knows them apart; every slice as long as
/// `count`.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub(super) fn single_spans(
    count: &[u32],
    r0: &[u32],
    r1: &[u32],
    z: &[f32],
    colour: &[u32],
    split: u32,
    h: u32,
    kept: &mut [u32],
    floor: &mut [u32],
    start: &mut [i32],
    end: &mut [i32],
    z0: &mut [f32],
    col: &mut [u32],
) -> (u32, Option<(u32, u32)>) {
    let w = count.len();
    let (r0, r1, z, colour) = (&r0[..w], &r1[..w], &z[..w], &colour[..w]);
    let (kept, floor) = (&mut kept[..w], &mut floor[..w]);
    let (start, end, z0, col) = (&mut start[..w], &mut end[..w], &mut z0[..w], &mut col[..w]);
    let (mut floor_start, mut lo, mut hi, mut any) = (h, u32::MAX, 0u32, 0u32);
    for c in 0..w {
        let one = count[c] == 1;
        let m = u32::from(one).wrapping_neg();
        kept[c] = u32::from(one);
        floor[c] = if one & (r0[c] <= split) {
            split.max(r1[c])
        } else {
            split
        };
        floor_start = floor_start.min(floor[c]);
        start[c] = (r0[c] & m) as i32;
        end[c] = (r1[c] & m) as i32;
        z0[c] = z[c];
        col[c] = colour[c] & m;
        lo = lo.min(r0[c] | !m);
        hi = hi.max(r1[c] & m);
        any |= m;
    }
    (floor_start, (any != 0).then_some((lo, hi)))
}

/// One solid's step of the pass that finds each column's single solid: per column, whether
/// its ray enters the solid (time of impact `t` not beyond `max`; a NaN counts as entered),
/// counted into `count`, and the solid's rows, depth and colour where it does, the `from_*`
/// ones elsewhere, into the `to_*` ones. Masks, not selects, and into other buffers than the
/// ones read, so that the loop vectorises into plain stores (see `Layers::paint`); a function
/// of its own, every slice a parameter, so that LLVM knows them apart (no overlap checks at
/// run time). Every slice as long as `t`.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub(super) fn select_entered(
    t: &[f32],
    max: f32,
    (r0, r1, z, colour): (&[u32], &[u32], &[f32], &[u32]),
    count: &mut [u32],
    from_r0: &[u32],
    from_r1: &[u32],
    from_z: &[f32],
    from_colour: &[u32],
    to_r0: &mut [u32],
    to_r1: &mut [u32],
    to_z: &mut [f32],
    to_colour: &mut [u32],
) {
    let w = t.len();
    let (count, r0, r1, z, colour) = (&mut count[..w], &r0[..w], &r1[..w], &z[..w], &colour[..w]);
    let (from_r0, from_r1, from_z, from_colour) = (
        &from_r0[..w],
        &from_r1[..w],
        &from_z[..w],
        &from_colour[..w],
    );
    let (to_r0, to_r1, to_z, to_colour) = (
        &mut to_r0[..w],
        &mut to_r1[..w],
        &mut to_z[..w],
        &mut to_colour[..w],
    );
    for c in 0..w {
        let m = u32::from(t[c] > max).wrapping_sub(1);
        count[c] += m & 1;
        to_r0[c] = (r0[c] & m) | (from_r0[c] & !m);
        to_r1[c] = (r1[c] & m) | (from_r1[c] & !m);
        to_z[c] = f32::from_bits((z[c].to_bits() & m) | (from_z[c].to_bits() & !m));
        to_colour[c] = (colour[c] & m) | (from_colour[c] & !m);
    }
}

/// One solid's step of the pass that finds each column's nearest solid when only that one can
/// show ([`only_the_nearest_shows`]): per column, whether its ray enters the solid (time of
/// impact `t` not beyond `max`; a NaN counts as entered), marked in `count` (1 where any
/// solid is entered), and where it does at a depth not above `from`'s, the solid's depth, time
/// of impact and colour (`colour`, its rgb bytes packed as a pixel), elsewhere `from`'s, into
/// `to`. The depth is the one [`solid_columns`] gives (`cosines`, each column's angle's
/// cosine), and a tie goes to the later solid, as the painter's order of the general path
/// keeps the last of equal depths. Masks into other buffers than the ones read, as in
/// [`select_entered`], every slice a parameter of its own. Every slice as long as `t`.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub(super) fn select_nearest(
    t: &[f32],
    cosines: &[f32],
    max: f32,
    colour: u32,
    count: &mut [u32],
    from_z: &[f32],
    from_toi: &[f32],
    from_colour: &[u32],
    to_z: &mut [f32],
    to_toi: &mut [f32],
    to_colour: &mut [u32],
) {
    let w = t.len();
    let (cosines, count) = (&cosines[..w], &mut count[..w]);
    let (from_z, from_toi, from_colour) = (&from_z[..w], &from_toi[..w], &from_colour[..w]);
    let (to_z, to_toi, to_colour) = (&mut to_z[..w], &mut to_toi[..w], &mut to_colour[..w]);
    for c in 0..w {
        let z = (t[c] * cosines[c]).max(1e-4);
        let entered = u32::from(t[c] > max).wrapping_sub(1);
        count[c] |= entered & 1;
        let m = entered & u32::from(z <= from_z[c]).wrapping_neg();
        to_z[c] = f32::from_bits((z.to_bits() & m) | (from_z[c].to_bits() & !m));
        to_toi[c] = f32::from_bits((t[c].to_bits() & m) | (from_toi[c].to_bits() & !m));
        to_colour[c] = (colour & m) | (from_colour[c] & !m);
    }
}

/// Whether in every column the nearest solid its ray enters hides the others it enters: so
/// when the solids some ray enters in this frame (`seen`) all have one height, at or above the
/// camera's (`cam_h`), as an arena's walls do. A farther solid of that height then spans rows
/// within the nearer one's in any column (its top and bottom edges lie nearer the horizon; the
/// rows are monotone in depth, in `f32` too), so the general path drops it as covered: its
/// colour shows nowhere, and it hides the light nowhere the nearer one does not.
pub(super) fn only_the_nearest_shows(solids: &[Solid], seen: &[bool], cam_h: f32) -> bool {
    let mut heights = solids
        .iter()
        .zip(seen)
        .filter(|&(_, &s)| s)
        .map(|(s, _)| s.height);
    match heights.next() {
        None => true,
        Some(first) => first >= cam_h && heights.all(|h| h == first),
    }
}

/// Per column (per frame), the nearest solid entered so far by [`select_nearest`]: its depth,
/// time of impact and colour (rgb bytes packed as a pixel).
#[derive(Clone, Debug, Default)]
pub(super) struct NearestSoFar {
    pub(super) z: Vec<f32>,
    pub(super) toi: Vec<f32>,
    pub(super) colour: Vec<u32>,
}

/// The two buffers [`select_nearest`] writes in turn.
#[derive(Clone, Debug, Default)]
pub(super) struct Nearest {
    pub(super) best: [NearestSoFar; 2],
}

impl Nearest {
    pub(super) fn resize(&mut self, w: usize) {
        for b in &mut self.best {
            b.z.resize(w, 0.0);
            b.toi.resize(w, 0.0);
            b.colour.resize(w, 0);
        }
    }
}

/// [`Camera::render`], compiled once per target and chosen at run time on the first call (see
/// ARCHITECTURE, "Targets"): the same pixels on every target.
#[multiversion::multiversion(targets("x86_64+avx+avx2"))]
pub(super) fn render_dispatched(
    cam: &mut Camera,
    scene: &Scene,
    world: &WorldSpec,
    pose: &Pose,
    turn: &Turn,
    light: [f32; 2],
    out: &mut [u8],
) {
    multiversion::target::match_target! {
        "x86_64+avx2" => cam.render_frame(scene, world, pose, turn, light, out, |px, row| {
            crate::pixels::pack_row_avx2(px, row)
        }, true),
        _ => cam.render_frame(scene, world, pose, turn, light, out, pack_row, true),
    }
}

/// `floor(x.clamp(0, MAX))` for `MAX` one less than a power of two up to 2^22, in arithmetic
/// that vectorises on any x86-64 (a float-to-int cast saturates, which compiles to scalar
/// code, and SSE2 has no vector floor). Adding 2^23 rounds to the nearest integer and leaves it
/// in the low mantissa bits; one less when that rounded up gives the floor. A NaN gives some
/// value in 0..=MAX.
#[inline(always)]
pub(super) fn clamped_floor<const MAX: u32>(x: f32) -> u32 {
    const TWO_23: f32 = 8_388_608.0;
    const { assert!((MAX + 1).is_power_of_two() && MAX < 1 << 22) };
    let y = x.clamp(0.0, MAX as f32);
    let shifted = y + TWO_23;
    let rounded_up = (shifted - TWO_23 > y) as u32;
    shifted.to_bits().wrapping_sub(rounded_up) & MAX
}

/// `floor(x.clamp(0, FLOOR_LUT - 1))` as a table index (see [`clamped_floor`]).
#[inline(always)]
pub(super) fn lut_index(x: f32) -> u32 {
    clamped_floor::<{ FLOOR_LUT as u32 - 1 }>(x)
}

/// `floor(x.clamp(0, 255))`, the saturating cast to `u8` of any `x` in [0, 256) (see
/// [`clamped_floor`]).
#[inline(always)]
pub(super) fn byte(x: f32) -> u32 {
    clamped_floor::<255>(x)
}

/// The first of `h` rows whose centre is at or below `v`, in 0..=h:
/// `(ceil(v - 0.5).max(0) as usize).min(h)`, with a NaN giving 0 as there, in arithmetic that
/// vectorises on any x86-64 (no saturating cast). `h` is below 2^22.
#[inline(always)]
pub(super) fn row_index(v: f32, h: usize) -> u32 {
    // Adding 1.5 * 2^23 to a value in [-1, 2^22] rounds it to an integer held in the low
    // mantissa bits; one more when that rounded down gives the ceiling.
    const MAGIC: f32 = 12_582_912.0;
    let y = (v - 0.5).clamp(-1.0, h as f32);
    let y = if y.is_nan() { -1.0 } else { y };
    let shifted = y + MAGIC;
    let rounded_down = ((shifted - MAGIC) < y) as i32;
    let ceil = (shifted.to_bits() as i32 - MAGIC.to_bits() as i32) + rounded_down;
    ceil.max(0) as u32
}
