//! The colour camera: a pinhole looking forward from the robot's centre, rendered from the
//! 2-D world one ray per image column (a ray caster: walls and obstacles as vertical extrusions
//! of their height, floor and sky flat), with the light as a glowing disc.
//!
//! The paper gives only the resolution (60 x 80); field of view and mounting are ours: 60
//! degrees horizontally, square pixels, horizontal optical axis at 3 cm above the floor
//! (the height of a Khepera I with a camera turret). Floor and walls are lit by the light
//! ([`Illumination`]), walls also darken with their distance from
//! the camera. Occlusion is exact per column: every
//! solid the column's ray enters is painted far to near over its vertical extent, and the
//! light is depth-tested against them pixel by pixel.

use nalgebra::{Point2, Vector2};
use serde::{Deserialize, Serialize};

use crate::pixels::{pack_row, pixel};
use crate::ray::FanCone;
use crate::robot::{wrap_angle, Pose, Turn};
use crate::scene::{Scene, Solid};
use crate::world::{Illumination, Rgb, WorldSpec};

/// Entries of the lit-floor table.
const FLOOR_LUT: usize = 2048;
/// Squared distance (m^2) covered by the table; farther floor points take its last entry.
const FLOOR_LUT_MAX_D2: f32 = 4.0;

/// Camera parameters.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CameraParams {
    /// Columns.
    pub width: usize,
    /// Rows.
    pub height: usize,
    /// Horizontal field of view (degrees).
    pub hfov_deg: f32,
    /// Height of the optical axis above the floor (m).
    pub mount_height: f32,
}

impl Default for CameraParams {
    fn default() -> Self {
        Self {
            width: 80,
            height: 60,
            hfov_deg: 60.0,
            mount_height: 0.03,
        }
    }
}

impl CameraParams {
    /// Whether a camera can render with these parameters: at least one column, 1 to 2^22 - 1
    /// rows (a span's `u32` rows and `row_index`'s range) and a field of view in (0, 180)
    /// degrees; the reason if not.
    pub fn check(&self) -> Result<(), String> {
        if self.width == 0 || self.height == 0 || self.height >= 1 << 22 {
            return Err(format!(
                "camera of {}x{} pixels: it needs at least one column and 1 to 2^22 - 1 rows",
                self.width, self.height
            ));
        }
        if !(self.hfov_deg > 0.0 && self.hfov_deg < 180.0) {
            return Err(format!(
                "camera field of view {} degrees: it must lie in (0, 180)",
                self.hfov_deg
            ));
        }
        Ok(())
    }
}

/// A camera with its precomputed column rays and scratch buffers.
#[derive(Clone, Debug)]
pub struct Camera {
    params: CameraParams,
    /// Focal length in pixels.
    focal: f32,
    /// Per column, the cosine of the ray's angle from the optical axis ([`column_angles`]),
    /// padded with ones to whole vectors of eight columns, so that the nearest-solid path's
    /// passes run no scalar remainder (the columns past the last compute what no one reads).
    cosines: Vec<f32>,
    /// Per column, the sine and cosine of its angle in `f64`, which [`fan_directions`] rotates
    /// by the heading.
    fan: Vec<(f64, f64)>,
    /// Per column, the ray's direction in the world (per frame), x and y apart for the fan;
    /// padded as `cosines` is (the fan casts the first `width` alone).
    dir_x: Vec<f32>,
    dir_y: Vec<f32>,
    /// Per solid and column, the ray's time of impact (+inf for none; per frame).
    toi: Vec<f32>,
    /// Per image row below the horizon, the ground distance along the optical axis.
    floor_depth: Vec<f32>,
    /// Per column, 1 / cos of its angle: ground distance along the ray per unit of depth.
    inv_cos: Vec<f32>,
    /// Per column, the linear term of the floor's squared distance to the light (per frame).
    b_terms: Vec<f32>,
    /// Scratch: the floor table index of each pixel of one row.
    row_index: Vec<u32>,
    /// Lit floor colour by squared distance to the light, for the world in `floor_key`, each
    /// entry padded to four bytes so that a pixel is one store; a fixed-size table so that a
    /// masked index needs no bounds check.
    floor_lut: Box<[u32; FLOOR_LUT]>,
    /// One image row of sky and a sky pixel, for the world in `floor_key`.
    sky_row: Vec<u8>,
    sky_px: u32,
    floor_key: Option<(Rgb, Rgb, Illumination)>,
    /// Scratch: the visible spans of one column that enters several solids, far first.
    spans: Vec<Span>,
    /// Per column, how many visible spans it shows: its spans in `layers`, which the light's
    /// depth test reads.
    span_count: Vec<u32>,
    /// The frame's spans as layers over the columns.
    layers: Layers,
    /// Scratch: one image row being composed, a pixel per column (see [`pixel`]), and a
    /// second buffer for the layers to paint from one into the other.
    row_px: [Vec<u32>; 2],
    /// Scratch: the solids one column's ray enters, as their entries in `per_solid`.
    order: Vec<u32>,
    /// Scratch, per column: how many solids the ray enters, and what the last of them shows.
    entered: Entered,
    /// Per solid and column, what the solid shows there (per frame).
    per_solid: PerSolid,
    /// Scratch, per column: the nearest solid the ray enters, when only that one shows.
    nearest: Nearest,
    /// Scratch: the light's glow over one row's run, per pixel and per byte, and the light's
    /// colour repeated over a row's bytes.
    glow: GlowScratch,
    /// Per column, the first image row of floor not hidden by a solid standing across the
    /// horizon.
    floor_from: Vec<u32>,
}

impl Camera {
    /// A camera; panics on parameters [`CameraParams::check`] refuses.
    pub fn new(params: CameraParams) -> Self {
        if let Err(e) = params.check() {
            panic!("{e}");
        }
        let half = (params.hfov_deg.to_radians() / 2.0).tan();
        let focal = params.width as f32 / 2.0 / half;
        let columns = column_angles(&params);
        // The column tables' length: whole vectors of eight (see `cosines`).
        let padded = params.width.next_multiple_of(8);
        let horizon = params.height as f32 / 2.0;
        let floor_depth = (0..params.height)
            .map(|y| params.mount_height * focal / (y as f32 + 0.5 - horizon).max(1e-3))
            .collect();
        let inv_cos = columns.iter().map(|&(_, c): &(f32, f32)| 1.0 / c).collect();
        let fan = columns
            .iter()
            .map(|&(a, _)| f64::from(a).sin_cos())
            .collect();
        Self {
            focal,
            fan,
            inv_cos,
            b_terms: vec![0.0; params.width],
            row_index: vec![0; params.width],
            floor_lut: Box::new([0; FLOOR_LUT]),
            sky_px: 0,
            dir_x: vec![0.0; padded],
            dir_y: vec![0.0; padded],
            toi: Vec::new(),
            sky_row: Vec::new(),
            floor_key: None,
            cosines: (columns.iter().map(|&(_, c)| c))
                .chain(std::iter::repeat(1.0))
                .take(padded)
                .collect(),
            floor_depth,
            spans: Vec::new(),
            span_count: vec![0; params.width],
            order: Vec::new(),
            entered: Entered::default(),
            per_solid: PerSolid::default(),
            nearest: Nearest::default(),
            layers: Layers::default(),
            row_px: [vec![0; params.width], vec![0; params.width]],
            glow: GlowScratch::default(),
            floor_from: vec![0; params.width],
            params,
        }
    }

    /// The parameters.
    pub fn params(&self) -> &CameraParams {
        &self.params
    }

    /// Image column (fractional, 0 = left edge) where a point at bearing `b` (rad, positive to
    /// the left) projects, or None when it is behind the camera.
    pub fn column_of_bearing(&self, b: f32) -> Option<f32> {
        let b = wrap_angle(b);
        (b.abs() < std::f32::consts::FRAC_PI_2)
            .then(|| self.params.width as f32 / 2.0 - self.focal * b.tan())
    }

    /// Renders the view of a robot at `pose` into `out` (rgb8, `width * height * 3` bytes).
    pub fn render(
        &mut self,
        scene: &Scene,
        world: &WorldSpec,
        pose: &Pose,
        light: [f32; 2],
        out: &mut [u8],
    ) {
        self.render_turned(scene, world, pose, &Turn::of(pose.theta), light, out);
    }

    /// [`Camera::render`] given the heading's [`Turn`] (`Turn::of(pose.theta)`), which the
    /// simulator takes once a step for the IR sensors, the camera and the motion.
    pub fn render_turned(
        &mut self,
        scene: &Scene,
        world: &WorldSpec,
        pose: &Pose,
        turn: &Turn,
        light: [f32; 2],
        out: &mut [u8],
    ) {
        debug_assert_eq!(
            turn.theta.to_bits(),
            pose.theta.to_bits(),
            "the pose's turn"
        );
        render_dispatched(self, scene, world, pose, turn, light, out);
    }

    /// [`Camera::render`] on the baseline target only: the reference that its
    /// dispatched versions are tested against.
    #[doc(hidden)]
    pub fn render_baseline(
        &mut self,
        scene: &Scene,
        world: &WorldSpec,
        pose: &Pose,
        light: [f32; 2],
        out: &mut [u8],
    ) {
        let turn = Turn::of(pose.theta);
        self.render_frame(scene, world, pose, &turn, light, out, pack_row, true);
    }

    /// The renderer's body, inlined into each target's version of [`render_dispatched`], which
    /// passes its target's row packing; `nearest_allowed` false keeps every frame on the
    /// general path, never on the one that takes each column's nearest solid alone (the
    /// reference the tests hold that path to).
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn render_frame(
        &mut self,
        scene: &Scene,
        world: &WorldSpec,
        pose: &Pose,
        turn: &Turn,
        light: [f32; 2],
        out: &mut [u8],
        pack: impl Fn(&[u32], &mut [u8]),
        nearest_allowed: bool,
    ) {
        let (w, h) = (self.params.width, self.params.height);
        assert_eq!(out.len(), w * h * 3, "image buffer size");
        let horizon = h as f32 / 2.0;
        let cam_h = self.params.mount_height;
        let origin = Point2::new(pose.x, pose.y);
        let max = 2.0 * (scene.size[0] + scene.size[1]);
        let il = world.light.illumination;
        let lit = |px: f32, py: f32| {
            let (ex, ey) = (px - light[0], py - light[1]);
            il.factor(ex * ex + ey * ey)
        };
        // The first row at or below the horizon.
        let split = row_index(horizon, h) as usize;
        fan_directions(turn.f64, &self.fan, &mut self.dir_x, &mut self.dir_y);
        // The leftmost column's ray and the rightmost's bound the fan (its angles fall from
        // left to right, over less than a half-turn).
        let cone = (w > 0).then(|| FanCone {
            right: Vector2::new(self.dir_x[w - 1], self.dir_y[w - 1]),
            left: Vector2::new(self.dir_x[0], self.dir_y[0]),
        });
        scene.cast_fan(
            origin,
            &self.dir_x[..w],
            &self.dir_y[..w],
            cone,
            max,
            &mut self.toi,
            &mut self.entered.solids,
        );
        let solids = scene.solids();
        let n = solids.len();
        // The columns rounded up to whole vectors of eight, for the pass over solids below:
        // the tables it reads run that far past their last solid's last column (no solid's
        // ray enters there), so that the pass has no scalar remainder.
        let w8 = w.next_multiple_of(8);
        self.toi.resize(n * w + (w8 - w), f32::INFINITY);
        self.spans.resize(n, Span::default());
        self.layers.clear(w, n);
        // Per solid, over all columns at once (loops the compiler vectorises): the depth,
        // rows and lit, shaded colour the solid would show in each column, whether the
        // column's ray enters it or not. A solid no column's ray enters (`entered.solids`,
        // from the fan's cast; a NaN counts as entered, as below) is skipped: nothing below
        // reads its entries, and the pass that selects each column's single solid skips it too
        // (it would select nothing).
        let per = &mut self.per_solid;
        per.resize(n * w + (w8 - w));
        let seen = &self.entered.solids;
        // When only each column's nearest solid can show, the columns take it straight from a
        // pass that finds it (below), and no solid's entries are computed.
        let nearest_only = nearest_allowed && only_the_nearest_shows(solids, seen, cam_h);
        let look = |solid: &Solid| SolidLook {
            above: self.focal * (solid.height - cam_h),
            below: self.focal * cam_h,
            horizon,
            h,
            origin: [pose.x, pose.y],
        };
        if !nearest_only {
            for (i, solid) in solids.iter().enumerate() {
                let at = i * w..(i + 1) * w;
                if !seen[i] {
                    continue;
                }
                let colour = solid.colour.map(|v| v as f32);
                solid_columns(
                    &look(solid),
                    &lit,
                    |_| colour,
                    &self.toi[at.clone()],
                    &self.cosines[..w],
                    &self.dir_x[..w],
                    &self.dir_y[..w],
                    &mut per.z[at.clone()],
                    &mut per.r0[at.clone()],
                    &mut per.r1[at.clone()],
                    &mut per.colour[at],
                );
            }
        }
        // Per column, the floor term of the squared distance to the light of a ground point
        // `along` metres down the ray: |cam + along * dir - L|^2 = A + along * (B_c + along).
        let (ex, ey) = (pose.x - light[0], pose.y - light[1]);
        let a_term = ex * ex + ey * ey;
        floor_terms(
            &self.dir_x[..w],
            &self.dir_y[..w],
            (ex, ey),
            &mut self.b_terms[..w],
        );
        let order = &mut self.order;
        order.resize(n, 0);
        let toi = &self.toi[..n * w];
        // Per column, how many solids the ray enters and what the last of them shows there,
        // solid by solid over all columns at once (loops that vectorise): a column whose ray
        // enters one solid, the common case, shows just that solid, as the general path below
        // would find. Its span, floor and first layer are set here for every column, and a
        // column that enters several solids sets its own below.
        let entered = &mut self.entered;
        entered.resize(w8);
        let count = &mut entered.count[..w8];
        let [mut one, mut next] = entered.last.each_mut();
        count.fill(0);
        let toi_padded = &self.toi[..n * w + (w8 - w)];
        if nearest_only {
            // Per column, the nearest solid the ray enters (the last one of the least depth,
            // as the painter's order below keeps it), solid by solid over all columns at once,
            // then what it shows there: the columns' only spans, as if each entered that
            // solid alone (`count` is 1 wherever a ray enters any).
            let nearest = &mut self.nearest;
            nearest.resize(w8);
            let [mut from, mut to] = nearest.best.each_mut();
            from.z.fill(f32::INFINITY);
            for (i, solid) in solids
                .iter()
                .enumerate()
                .filter(|&(i, _)| entered.solids[i])
            {
                let [r, g, b] = solid.colour;
                let colour = u32::from(r) | u32::from(g) << 8 | u32::from(b) << 16;
                // Over whole vectors of columns: the columns past `w` read the next solid's
                // first ones, or the padding, into entries no one reads.
                select_nearest(
                    &toi_padded[i * w..i * w + w8],
                    &self.cosines[..w8],
                    max,
                    colour,
                    &mut count[..w8],
                    &from.z,
                    &from.toi,
                    &from.colour,
                    &mut to.z,
                    &mut to.toi,
                    &mut to.colour,
                );
                std::mem::swap(&mut from, &mut to);
            }
            // Every solid entered has the first one's height, all `look` reads of a solid.
            if let Some(first) = entered.solids.iter().position(|&s| s) {
                let channel = |v: u32, k: u32| ((v >> (8 * k)) & 0xff) as f32;
                // Over whole vectors of columns: the columns past `w` compute from the
                // tables' padding what no one reads.
                let colours = &from.colour[..w8];
                solid_columns(
                    &look(&solids[first]),
                    &lit,
                    |c| [0, 1, 2].map(|k| channel(colours[c], k)),
                    &from.toi[..w8],
                    &self.cosines[..w8],
                    &self.dir_x[..w8],
                    &self.dir_y[..w8],
                    &mut one.z[..w8],
                    &mut one.r0[..w8],
                    &mut one.r1[..w8],
                    &mut one.colour[..w8],
                );
            }
        } else {
            for i in (0..n).filter(|&i| entered.solids[i]) {
                // Columns past `w` read the next solid's first ones, or the padding: results no
                // one reads.
                let at = i * w..i * w + w8;
                let (t, r0, r1, z, colour) = (
                    &toi_padded[at.clone()],
                    &per.r0[at.clone()],
                    &per.r1[at.clone()],
                    &per.z[at.clone()],
                    &per.colour[at],
                );
                let (from, to) = (&*one, &mut *next);
                select_entered(
                    t,
                    max,
                    (r0, r1, z, colour),
                    count,
                    &from.r0,
                    &from.r1,
                    &from.z,
                    &from.colour,
                    &mut to.r0,
                    &mut to.r1,
                    &mut to.z,
                    &mut to.colour,
                );
                std::mem::swap(&mut one, &mut next);
            }
        }
        let count = &count[..w];
        let (one_r0, one_r1, one_z, one_colour) =
            (&one.r0[..w], &one.r1[..w], &one.z[..w], &one.colour[..w]);
        // The columns' single spans: how many each shows, its first row of floor, the first
        // layer; and the first row of floor any column shows, at most (the columns that enter
        // several solids may move theirs down below; a row above a column's floor is covered
        // there, so a lower bound only composes some rows that are painted over).
        let split32 = split as u32;
        let (start, end, z0, col) = self.layers.first_layer();
        let (floor_start, covered) = single_spans(
            count,
            one_r0,
            one_r1,
            one_z,
            one_colour,
            split32,
            h as u32,
            &mut self.span_count[..w],
            &mut self.floor_from[..w],
            start,
            end,
            z0,
            col,
        );
        self.layers.cover_first(covered);
        // A column that enters no solid shows none, one that enters one shows it, and with
        // only the nearest showing, one that enters several shows its nearest (all set above).
        // No column's ray enters several solids when fewer than two solids are entered at all.
        let several = if !nearest_only && entered.solids.iter().filter(|&&s| s).count() >= 2 {
            0..w
        } else {
            0..0
        };
        if !several.is_empty() {
            self.layers.empty_upper();
        }
        for c in several.filter(|&c| count[c] >= 2) {
            // The solids the ray enters, as their entries in `per`, in painter's order: far to
            // near, so that nearer solids cover farther ones (a stable insertion sort; a column
            // enters one to three solids).
            let mut k = 0;
            for at in (c..n * w).step_by(w) {
                if toi[at] > max {
                    continue;
                }
                order[k] = at as u32;
                k += 1;
            }
            let order = &mut order[..k];
            for i in 1..k {
                let mut j = i;
                while j > 0 && per.z[order[j - 1] as usize] < per.z[order[j] as usize] {
                    order.swap(j - 1, j);
                    j -= 1;
                }
            }
            // A solid whose rows a nearer one covers shows nowhere (and hides the light nowhere
            // the nearer one does not): dropped.
            let spans = &mut self.spans[..n];
            let mut kept = 0;
            let mut floor_from = split32;
            for (i, &at) in order.iter().enumerate() {
                let at = at as usize;
                let (r0, r1) = (per.r0[at], per.r1[at]);
                let hidden = order[i + 1..].iter().any(|&near| {
                    let near = near as usize;
                    per.r0[near] <= r0 && r1 <= per.r1[near]
                });
                if hidden {
                    continue;
                }
                spans[kept] = Span {
                    z: per.z[at],
                    rows: (r0, r1),
                    colour: per.colour[at],
                };
                kept += 1;
                // A solid whose span starts at or above the horizon hides the floor down to its
                // bottom; the floor above a lower solid is drawn and then painted over.
                if r0 <= split32 {
                    floor_from = floor_from.max(r1);
                }
            }
            self.span_count[c] = kept as u32;
            self.floor_from[c] = floor_from;
            self.layers.set_column(c, &spans[..kept]);
        }
        // The image row by row: sky or lit floor, then each layer of spans over it (the
        // columns' first visible spans, then their second, ...: the painter's order of each
        // column), each a select per pixel over contiguous columns, then packed to rgb8.
        self.ensure_floor_lut(world);
        let lut_scale = (FLOOR_LUT - 1) as f32 / FLOOR_LUT_MAX_D2;
        let floor_start = floor_start as usize;
        let [mut px, mut spare] = self.row_px.each_mut().map(|v| v.as_mut_slice());
        for (y, row) in out.chunks_exact_mut(w * 3).enumerate() {
            let y32 = y as u32;
            if y < split {
                if !self.layers.any_covers(y32) {
                    row.copy_from_slice(&self.sky_row);
                    continue;
                }
                px.fill(self.sky_px);
            } else if y >= floor_start {
                floor_indices(
                    self.floor_depth[y],
                    &self.inv_cos,
                    &self.b_terms,
                    (a_term, lut_scale),
                    &mut self.row_index,
                );
                let lut = &*self.floor_lut;
                for (p, &i) in px.iter_mut().zip(&self.row_index) {
                    *p = lut[i as usize & (FLOOR_LUT - 1)];
                }
            }
            // Rows between the horizon and `floor_start` are covered in every column by a
            // span: whatever `px` holds there is painted over.
            for l in 0..self.layers.depth {
                if self.layers.covers(l, y32) {
                    self.layers.paint(l, y32, px, spare);
                    std::mem::swap(&mut px, &mut spare);
                }
            }
            pack(px, row);
        }
        let mut glow = std::mem::take(&mut self.glow);
        self.draw_light(world, pose, turn.f32, light, &mut glow, out);
        self.glow = glow;
    }

    /// Column `c`'s visible spans as (depth, first row, one past the last row), far first.
    fn column_spans(&self, c: usize) -> impl Iterator<Item = (f32, i32, i32)> + '_ {
        let (w, l) = (self.layers.width, &self.layers);
        (0..self.span_count[c] as usize)
            .map(move |k| (l.z[k * w + c], l.start[k * w + c], l.end[k * w + c]))
    }

    /// Builds the lit-floor table for `world` unless it is already built for it.
    fn ensure_floor_lut(&mut self, world: &WorldSpec) {
        let key = (
            world.floor_colour,
            world.sky_colour,
            world.light.illumination,
        );
        if self.floor_key == Some(key) {
            return;
        }
        let il = world.light.illumination;
        for (i, entry) in self.floor_lut.iter_mut().enumerate() {
            let d2 = i as f32 * FLOOR_LUT_MAX_D2 / (FLOOR_LUT - 1) as f32;
            *entry = pixel(scale(world.floor_colour, il.factor(d2)));
        }
        self.sky_row = world.sky_colour.repeat(self.params.width);
        self.sky_px = pixel(world.sky_colour);
        self.floor_key = Some(key);
    }

    /// Draws the light's disc and glow, depth-tested against the solids nearer than it.
    /// Inlined into the renderer, so that each target's version has its own.
    #[inline(always)]
    fn draw_light(
        &self,
        world: &WorldSpec,
        pose: &Pose,
        (s, c): (f32, f32),
        light: [f32; 2],
        scratch: &mut GlowScratch,
        out: &mut [u8],
    ) {
        let (w, h) = (self.params.width, self.params.height);
        let (dx, dy) = (light[0] - pose.x, light[1] - pose.y);
        let forward = c * dx + s * dy;
        let lateral = -s * dx + c * dy;
        if forward <= 1e-3 {
            return;
        }
        let cx = w as f32 / 2.0 - self.focal * lateral / forward;
        let cy =
            h as f32 / 2.0 - self.focal * (world.light.height - self.params.mount_height) / forward;
        let r = (self.focal * world.light.radius / forward).max(0.7);
        let glow = 2.5 * r;
        let (x0, x1) = (
            (cx - glow).floor().max(0.0) as usize,
            ((cx + glow).ceil() as isize).clamp(0, w as isize) as usize,
        );
        let (y0, y1) = (
            (cy - glow).floor().max(0.0) as usize,
            ((cy + glow).ceil() as isize).clamp(0, h as isize) as usize,
        );
        let lc = world.light.colour;
        let (r2, glow2) = (r * r, glow * glow);
        if x0 >= x1 || y0 >= y1 {
            return;
        }
        scratch.prepare(w, lc);
        // The squared distance of a pixel centre `px * px + py * py` with `px * px` computed
        // once per column.
        for (p2, x) in scratch.px2[x0..x1].iter_mut().zip(x0..) {
            let px = x as f32 + 0.5 - cx;
            *p2 = px * px;
        }
        let px2 = &scratch.px2[..];
        let d2_at = |x: usize, py2: f32| px2[x] + py2;
        // Per column of the glow's box, whether a solid nearer than the light stands in it.
        let nearer = |x: usize| self.column_spans(x).any(|(z, _, _)| z < forward);
        let any_nearer = (x0..x1).any(nearer);
        let mid = (cx.max(0.0) as usize).clamp(x0, x1 - 1);
        for y in y0..y1 {
            let py = y as f32 + 0.5 - cy;
            let py2 = py * py;
            // The glow's pixels in this row: d2 grows with the distance from `cx`, so they are
            // one run, found from the nearest column outwards.
            if d2_at(mid, py2) >= glow2 {
                continue;
            }
            // Start from the run's analytic ends and settle them with the exact test.
            let half = (glow2 - py * py).max(0.0).sqrt();
            let mut lo = (ceil((cx - half - 0.5).max(0.0)) as usize).clamp(x0, mid);
            while lo > x0 && d2_at(lo - 1, py2) < glow2 {
                lo -= 1;
            }
            while d2_at(lo, py2) >= glow2 {
                lo += 1; // stops at `mid` at the latest
            }
            let mut hi = ((cx + half - 0.5).max(0.0) as usize + 1).clamp(mid + 1, x1);
            while hi < x1 && d2_at(hi, py2) < glow2 {
                hi += 1;
            }
            while d2_at(hi - 1, py2) >= glow2 {
                hi -= 1; // stops at `mid + 1` at the latest
            }
            // Alpha in 1/256 over the run, in a loop the compiler vectorises (the square root
            // and the division dominate): 256 inside the disc (the blend below then gives
            // the light's own colour exactly), 0 where a nearer solid hides the light (the
            // pixel stays exactly as it is; a row hides there exactly when it lies within the
            // solid's rows).
            let alpha = &mut scratch.alpha[..hi - lo];
            for (j, a) in alpha.iter_mut().enumerate() {
                let d2 = d2_at(lo + j, py2);
                let t = 1.0 - (d2.sqrt() - r) / (glow - r);
                // In [0, 204]: t is in [0, 1] outside the disc (and the cast of `byte`
                // is exact below 256; inside the disc the value is not used).
                let blend = byte(0.8 * 256.0 * t * t) as u16;
                *a = if d2 <= r2 { 256 } else { blend };
            }
            if any_nearer {
                for (x, a) in (lo..hi).zip(alpha.iter_mut()) {
                    let y = y as i32;
                    let hidden = self
                        .column_spans(x)
                        .any(|(z, r0, r1)| z < forward && r0 <= y && y < r1);
                    if hidden {
                        *a = 0;
                    }
                }
            }
            // The blend `old + (((l - old) a + 128) >> 8)`, written as
            // `(old (256 - a) + l a + 128) >> 8`, the same integer (256 old is a multiple of
            // 256) and never above 65408: byte by byte in 16-bit lanes, which vectorises.
            let bytes = 3 * alpha.len();
            for (s, &a) in scratch.spread[..bytes]
                .chunks_exact_mut(3)
                .zip(alpha.iter())
            {
                s.fill(a);
            }
            let row = &mut out[(y * w + lo) * 3..(y * w + hi) * 3];
            let spread = &scratch.spread[..bytes];
            for ((v, &a), &l) in row.iter_mut().zip(spread).zip(&scratch.light[..bytes]) {
                *v = ((*v as u16 * (256 - a) + l * a + 128) >> 8) as u8;
            }
        }
    }
}

/// Per column, the ray's angle from the optical axis (positive = left) and its cosine.
fn column_angles(params: &CameraParams) -> Vec<(f32, f32)> {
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
fn fan_directions((s0, c0): (f64, f64), fan: &[(f64, f64)], dir_x: &mut [f32], dir_y: &mut [f32]) {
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
struct SolidLook {
    above: f32,
    below: f32,
    horizon: f32,
    h: usize,
    origin: [f32; 2],
}

/// The depth, rows and lit, shaded colour a solid would show in each column at time of impact
/// `toi` down the column's ray, whether the ray enters it or not, column `c`'s solid being of
/// colour `colour(c)` (one solid's over all columns, or each column's nearest solid's). A
/// function of its own, every slice a parameter, so that LLVM knows them apart (see
/// [`select_entered`]). Every slice as long as `toi`.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn solid_columns(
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
fn floor_terms(dir_x: &[f32], dir_y: &[f32], (ex, ey): (f32, f32), b: &mut [f32]) {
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
fn floor_indices(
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
fn single_spans(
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
fn select_entered(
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
fn select_nearest(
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
fn only_the_nearest_shows(solids: &[Solid], seen: &[bool], cam_h: f32) -> bool {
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
struct NearestSoFar {
    z: Vec<f32>,
    toi: Vec<f32>,
    colour: Vec<u32>,
}

/// The two buffers [`select_nearest`] writes in turn.
#[derive(Clone, Debug, Default)]
struct Nearest {
    best: [NearestSoFar; 2],
}

impl Nearest {
    fn resize(&mut self, w: usize) {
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
fn render_dispatched(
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
fn clamped_floor<const MAX: u32>(x: f32) -> u32 {
    const TWO_23: f32 = 8_388_608.0;
    const { assert!((MAX + 1).is_power_of_two() && MAX < 1 << 22) };
    let y = x.clamp(0.0, MAX as f32);
    let shifted = y + TWO_23;
    let rounded_up = (shifted - TWO_23 > y) as u32;
    shifted.to_bits().wrapping_sub(rounded_up) & MAX
}

/// `floor(x.clamp(0, FLOOR_LUT - 1))` as a table index (see [`clamped_floor`]).
#[inline(always)]
fn lut_index(x: f32) -> u32 {
    clamped_floor::<{ FLOOR_LUT as u32 - 1 }>(x)
}

/// `floor(x.clamp(0, 255))`, the saturating cast to `u8` of any `x` in [0, 256) (see
/// [`clamped_floor`]).
#[inline(always)]
fn byte(x: f32) -> u32 {
    clamped_floor::<255>(x)
}

/// The first of `h` rows whose centre is at or below `v`, in 0..=h:
/// `(ceil(v - 0.5).max(0) as usize).min(h)`, with a NaN giving 0 as there, in arithmetic that
/// vectorises on any x86-64 (no saturating cast). `h` is below 2^22.
#[inline(always)]
fn row_index(v: f32, h: usize) -> u32 {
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

/// Per column (per frame): how many solids the ray enters, and the rows, depth and colour of
/// the last of them (see [`PerSolid`]), in one of two buffers that the solids' pass writes in
/// turn.
#[derive(Clone, Debug, Default)]
struct Entered {
    count: Vec<u32>,
    last: [LastEntered; 2],
    /// Per solid, whether any column's ray enters it.
    solids: Vec<bool>,
}

/// See [`Entered`].
#[derive(Clone, Debug, Default)]
struct LastEntered {
    r0: Vec<u32>,
    r1: Vec<u32>,
    z: Vec<f32>,
    colour: Vec<u32>,
}

impl Entered {
    fn resize(&mut self, w: usize) {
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
struct PerSolid {
    z: Vec<f32>,
    r0: Vec<u32>,
    r1: Vec<u32>,
    colour: Vec<u32>,
}

impl PerSolid {
    /// Room for `len` entries.
    fn resize(&mut self, len: usize) {
        self.z.resize(len, 0.0);
        self.r0.resize(len, 0);
        self.r1.resize(len, 0);
        self.colour.resize(len, 0);
    }
}

/// Scratch for the light's glow: alpha (in 1/256) per pixel and per byte of one row's run, and
/// the light's colour repeated over a row's bytes.
#[derive(Clone, Debug, Default)]
struct GlowScratch {
    /// Per column, the squared distance from the light's centre along the row.
    px2: Vec<f32>,
    alpha: Vec<u16>,
    spread: Vec<u16>,
    light: Vec<u16>,
    light_colour: Option<Rgb>,
}

impl GlowScratch {
    /// Room for a row of `w` pixels of a light of colour `lc`.
    fn prepare(&mut self, w: usize, lc: Rgb) {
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
struct Span {
    /// Perpendicular depth (m).
    z: f32,
    /// The rows whose centres lie between its top and bottom edges, as a half-open range.
    rows: (u32, u32),
    /// Shaded and lit colour, as a pixel (see [`pixel`]).
    colour: u32,
}

/// `x.ceil()` as an integer, saturating at the `i32` range (NaN gives 0), without the libm
/// call that `ceil` compiles to on baseline x86-64.
#[inline(always)]
fn ceil(x: f32) -> i32 {
    let t = x as i32;
    t.saturating_add(((t as f32) < x) as i32)
}

/// The spans of a frame as layers over the columns: layer `l` holds each column's `l`-th
/// visible span (far first) as its rows and colour, an empty range where a column has fewer.
/// Painting the layers in order over a row is each column's painter's order.
#[derive(Clone, Debug, Default)]
struct Layers {
    /// Columns per layer.
    width: usize,
    /// Per layer and column, the span's first row and one past its last (`i32`, so that the
    /// range test is two signed compares, which vectorise on any x86-64).
    start: Vec<i32>,
    end: Vec<i32>,
    /// Per layer and column, the span's colour as a pixel (see [`pixel`]).
    colour: Vec<u32>,
    /// Per layer and column, the span's depth, for the light's depth test.
    z: Vec<f32>,
    /// Per layer, the rows some column's span in it covers.
    rows: Vec<(u32, u32)>,
    /// Layers in use: the most spans a column shows.
    depth: usize,
}

impl Layers {
    /// Layers for a frame of `w` columns and at most `n` spans a column, none in use. Their
    /// entries are left as they were: [`single_spans`] sets the first layer whole, and
    /// [`Layers::empty_upper`] empties the others before [`Layers::set_column`] sets a column's
    /// spans in them (no layer past the first is read otherwise).
    fn clear(&mut self, w: usize, n: usize) {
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
    fn empty_upper(&mut self) {
        let w = self.width;
        self.start[w..].fill(0);
        self.end[w..].fill(0);
    }

    /// Column `c`'s visible spans, far first.
    #[inline(always)]
    fn set_column(&mut self, c: usize, spans: &[Span]) {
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
    fn first_layer(&mut self) -> (&mut [i32], &mut [i32], &mut [f32], &mut [u32]) {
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
    fn cover_first(&mut self, rows: Option<(u32, u32)>) {
        if let Some((lo, hi)) = rows {
            let first = &mut self.rows[0];
            *first = (first.0.min(lo), first.1.max(hi));
            self.depth = self.depth.max(1);
        }
    }

    /// Whether some column's span in layer `l` covers row `y`.
    #[inline(always)]
    fn covers(&self, l: usize, y: u32) -> bool {
        let (r0, r1) = self.rows[l];
        r0 <= y && y < r1
    }

    /// Whether some span covers row `y`.
    fn any_covers(&self, y: u32) -> bool {
        (0..self.depth).any(|l| self.covers(l, y))
    }

    /// Paints layer `l` over row `y`'s pixels `px` into `to`. Into another buffer, so that
    /// each pixel is a plain store: LLVM makes a masked store of a select stored back to where
    /// it was loaded from, and those are slow on AMD's Zen.
    #[inline(always)]
    fn paint(&self, l: usize, y: u32, px: &[u32], to: &mut [u32]) {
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
fn scale(c: Rgb, f: f32) -> Rgb {
    // Round half up; the float-to-int cast saturates at 255.
    c.map(|v| (v as f32 * f + 0.5) as u8)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The sine and cosine of `x` by two separate calls, which LLVM cannot pair into one
    /// `sincosf`.
    fn sin_and_cos_apart(x: f32) -> (f32, f32) {
        (std::hint::black_box(x).sin(), std::hint::black_box(x).cos())
    }

    /// glibc's `sincosf` gives the bits of its `sinf` and `cosf`, for every 251st `f32` bit
    /// pattern (all of them agree: an exhaustive C loop over the 2^32 patterns, in glibc
    /// 2.36's FMA and SSE2 versions alike), NaNs included. So an angle's `sin_cos`, which
    /// LLVM pairs into one `sincosf` in some of the renderer's versions and not in others (the
    /// light's glow), gives the same pixels in all.
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    #[test]
    fn sincosf_is_sinf_and_cosf() {
        extern "C" {
            fn sincosf(x: f32, sin: *mut f32, cos: *mut f32);
        }
        for bits in (0..=u32::MAX).step_by(251) {
            let x = f32::from_bits(bits);
            let (mut s, mut c) = (0.0f32, 0.0f32);
            // SAFETY: glibc's sincosf writes one f32 through each pointer, both valid.
            unsafe { sincosf(x, &mut s, &mut c) };
            let (s0, c0) = sin_and_cos_apart(x);
            assert_eq!(
                (s.to_bits(), c.to_bits()),
                (s0.to_bits(), c0.to_bits()),
                "x = {x:e} ({bits:#010x})"
            );
        }
    }

    /// glibc's `sincos` gives the bits of its `sin` and `cos` for headings (`f32`, as `f64`)
    /// all around and past the wrap, so the fan's one `sin_cos` a frame is the same whether
    /// LLVM pairs it into `sincos` (as both of the renderer's versions do here) or not.
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    #[test]
    fn sincos_is_sin_and_cos() {
        extern "C" {
            fn sincos(x: f64, sin: *mut f64, cos: *mut f64);
        }
        let from = (-4.0f32).to_bits();
        let to = 4.0f32.to_bits();
        // Every 97th f32 in [-4, 4]: negative floats count down from -0's bits.
        let bits = (0x8000_0000..=from).step_by(97).chain((0..=to).step_by(97));
        for b in bits {
            let x = f64::from(f32::from_bits(b));
            let (mut s, mut c) = (0.0f64, 0.0f64);
            // SAFETY: glibc's sincos writes one f64 through each pointer, both valid.
            unsafe { sincos(x, &mut s, &mut c) };
            let (s0, c0) = (std::hint::black_box(x).sin(), std::hint::black_box(x).cos());
            assert_eq!(
                (s.to_bits(), c.to_bits()),
                (s0.to_bits(), c0.to_bits()),
                "x = {x:e}"
            );
        }
    }

    /// The fan's directions are those of the exact angles `theta + a`, rounded once: each
    /// within half an `f32` ulp of the double-precision sine and cosine of the sum (exact in
    /// `f64`), plus 1e-15 for the `f64` arithmetic, for headings all around (the wrap at
    /// +-pi included) and the columns of the default camera and of a 170-degree one.
    #[test]
    fn fan_directions_are_the_exact_angles_rounded_once() {
        use std::f32::consts::PI;
        let half_ulp = |x: f32| {
            let m = x.abs();
            0.5 * (f64::from(f32::from_bits(m.to_bits() + 1)) - f64::from(m))
        };
        let headings = (-20_000..=20_000).map(|k| k as f32 * 1.7e-4).chain([
            PI,
            -PI,
            PI.next_down(),
            (-PI).next_up(),
            0.0,
            -0.0,
        ]);
        let cams = [60.0, 170.0].map(|hfov_deg| {
            Camera::new(CameraParams {
                hfov_deg,
                ..CameraParams::default()
            })
        });
        let mut worst = 0.0f64;
        for theta in headings {
            for cam in &cams {
                let columns = column_angles(&cam.params);
                let w = columns.len();
                let (mut dx, mut dy) = (vec![0.0; w], vec![0.0; w]);
                fan_directions(f64::from(theta).sin_cos(), &cam.fan, &mut dx, &mut dy);
                for (c, &(a, _)) in columns.iter().enumerate() {
                    let (s, co) = (f64::from(theta) + f64::from(a)).sin_cos();
                    for (got, exact) in [(dx[c], co), (dy[c], s)] {
                        let err = (f64::from(got) - exact).abs();
                        assert!(
                            err <= half_ulp(got) + 1e-15,
                            "theta {theta}, column {c}: {got:e} against {exact:e}"
                        );
                        worst = worst.max(err);
                    }
                }
            }
        }
        assert!(worst > 0.0, "the sweep rounded nothing: it tests nothing");
    }

    /// The table index is exactly the saturating cast of the clamped value, ties included.
    #[test]
    fn lut_index_is_the_clamped_floor() {
        let reference = |x: f32| x.clamp(0.0, (FLOOR_LUT - 1) as f32) as u32;
        let mut xs = vec![
            f32::NEG_INFINITY,
            -1e9,
            -1.0,
            -0.0,
            2047.5,
            1e9,
            f32::INFINITY,
        ];
        for i in 0..=2 * FLOOR_LUT {
            let x = i as f32 / 2.0;
            xs.extend([x, x.next_down(), x.next_up()]);
        }
        let mut rnd = crate::testing::uniform(0x1234_5678);
        for _ in 0..100_000 {
            xs.push(rnd() * 2100.0 - 20.0);
        }
        for x in xs {
            assert_eq!(lut_index(x), reference(x), "x = {x}");
        }
        assert!((lut_index(f32::NAN) as usize) < FLOOR_LUT);
    }

    /// `byte` is the saturating cast to `u8` wherever the value lies in [0, 256).
    #[test]
    fn byte_is_the_cast_in_range() {
        let mut xs = vec![0.0, -0.0, 255.0, 255.5, 255.99998];
        for i in 0..=2 * 256 {
            let x = i as f32 / 2.0;
            xs.extend([x, x.next_down(), x.next_up()]);
        }
        let mut rnd = crate::testing::uniform(0x0bad_cafe);
        for _ in 0..100_000 {
            xs.push(rnd() * 256.0);
        }
        for x in xs.into_iter().filter(|x| (0.0..256.0).contains(x)) {
            assert_eq!(byte(x), x as u8 as u32, "x = {x}");
        }
        assert!(byte(f32::NAN) < 256 && byte(-1.0) < 256 && byte(1e9) < 256);
    }

    /// `row_index` is `(ceil(v - 0.5).max(0) as usize).min(h)` for every value, infinities and
    /// NaN included.
    #[test]
    fn row_index_is_row_of() {
        for h in [1usize, 2, 59, 60, 61, 1000] {
            let row_of = |v: f32| (ceil(v - 0.5).max(0) as usize).min(h) as u32;
            let mut vs = vec![f32::NAN, f32::INFINITY, f32::NEG_INFINITY, 3e9, -3e9, 1e-9];
            for i in -800..(4 * h as i32 + 800) {
                let v = i as f32 / 4.0;
                vs.extend([v, v.next_down(), v.next_up()]);
            }
            let mut rnd = crate::testing::uniform(0x5eed_0001 + h as u32);
            for _ in 0..50_000 {
                vs.push((rnd() - 0.3) * 3.0 * h as f32);
                vs.push((rnd() - 0.5) * 1e6);
            }
            for v in vs {
                assert_eq!(row_index(v, h), row_of(v), "v = {v}, h = {h}");
            }
        }
    }

    #[test]
    fn ceil_is_the_saturating_ceiling() {
        let mut xs = vec![
            f32::NAN,
            f32::INFINITY,
            f32::NEG_INFINITY,
            3e9,
            -3e9,
            -0.0,
            0.0,
        ];
        for i in -400..400 {
            let x = i as f32 / 4.0;
            xs.extend([x, x.next_down(), x.next_up()]);
        }
        for x in xs {
            assert_eq!(ceil(x), x.ceil() as i32, "x = {x}");
        }
    }

    /// Renders `world` at each pose with the renderer and with the general path alone (the
    /// baseline renderer with `nearest_allowed` false), and checks that they agree; returns
    /// the last image.
    fn agrees_with_the_general_path(world: &WorldSpec, poses: &[Pose]) -> Vec<u8> {
        let scene = Scene::new(world);
        let mut cam = Camera::new(CameraParams::default());
        let mut general = cam.clone();
        let p = cam.params().clone();
        let (mut img, mut reference) = (
            vec![0; p.width * p.height * 3],
            vec![0; p.width * p.height * 3],
        );
        for light in [[0.5, 0.85], [0.15, 0.2]] {
            for pose in poses {
                cam.render(&scene, world, pose, light, &mut img);
                general.render_frame(
                    &scene,
                    world,
                    pose,
                    &Turn::of(pose.theta),
                    light,
                    &mut reference,
                    pack_row,
                    false,
                );
                assert!(
                    img == reference,
                    "{}: {pose:?}, light {light:?}",
                    world.name
                );
            }
        }
        img
    }

    /// The path that takes each column's nearest solid alone gives the general path's pixels
    /// in an arena of walls, near its corners too (where rays enter two walls); and frames it
    /// must not take stay on the general path: among obstacles of other heights, and among
    /// walls lower than the camera (which shows a farther wall's top above a nearer one's).
    #[test]
    fn the_nearest_solid_alone_is_the_general_path_where_taken() {
        let walls = WorldSpec::fig4();
        let low = WorldSpec::from_toml(
            &crate::world::FIG4.replace("wall_height = 0.1", "wall_height = 0.02"),
        )
        .unwrap();
        let obstacles = WorldSpec::from_toml(crate::world::OBSTACLES).unwrap();
        let seen = vec![true; 4];
        let taken = |w: &WorldSpec| only_the_nearest_shows(Scene::new(w).solids(), &seen, 0.03);
        assert!(taken(&walls) && !taken(&low));
        let poses: Vec<Pose> = (0..=8)
            .flat_map(|i| (0..=8).map(move |j| (i, j)))
            .flat_map(|(i, j)| {
                (0..8).map(move |a| Pose {
                    x: 0.03 + 0.1175 * i as f32,
                    y: 0.03 + 0.1175 * j as f32,
                    theta: a as f32 * 0.785 + 0.01 * i as f32,
                })
            })
            .collect();
        for world in [walls, low, obstacles] {
            agrees_with_the_general_path(&world, &poses);
        }
    }

    /// Two solids of one height at the same place, each column's ray entering both at the same
    /// depth: the later one shows, as the general path's painter's order keeps it.
    #[test]
    fn of_two_solids_at_one_depth_the_later_shows() {
        let obstacles = r#"
[[obstacles]]
kind = "box"
centre = [0.5, 0.5]
half_extents = [0.1, 0.05]
angle = 0.0
colour = [200, 20, 20]
height = 0.1

[[obstacles]]
kind = "box"
centre = [0.5, 0.5]
half_extents = [0.1, 0.05]
angle = 0.0
colour = [20, 20, 200]
height = 0.1
"#;
        let world = WorldSpec::from_toml(&(crate::world::FIG4.to_string() + obstacles)).unwrap();
        let pose = Pose {
            x: 0.5,
            y: 0.2,
            theta: std::f32::consts::FRAC_PI_2,
        };
        let img = agrees_with_the_general_path(&world, &[pose]);
        let p = CameraParams::default();
        let at = ((p.height / 2) * p.width + p.width / 2) * 3;
        let [r, _, b] = [img[at], img[at + 1], img[at + 2]];
        assert!(
            b > 2 * r,
            "the later, blue box shows: {:?}",
            &img[at..at + 3]
        );
    }
}
