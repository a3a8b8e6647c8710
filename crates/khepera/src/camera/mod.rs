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

mod kernels;
mod scratch;
#[cfg(test)]
mod tests;

use kernels::*;
use scratch::*;
