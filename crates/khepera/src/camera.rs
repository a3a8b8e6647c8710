//! The colour camera: a pinhole looking forward from the robot's centre, rendered from the
//! 2-D world one ray per image column (a ray caster: walls and obstacles as vertical extrusions
//! of their height, floor and sky flat), with the light as a glowing disc.
//!
//! The paper gives only the resolution (60 x 80); field of view and mounting are ours: 60
//! degrees horizontally, square pixels, horizontal optical axis at 3 cm above the floor
//! (the height of a Khepera I with a camera turret). Floor and walls are lit by the light
//! ([`Illumination`](crate::world::Illumination)), walls also darken with their distance from
//! the camera. Occlusion is exact per column: every
//! solid the column's ray enters is painted far to near over its vertical extent, and the
//! light is depth-tested against them pixel by pixel.

use nalgebra::{Point2, Vector2};
use serde::{Deserialize, Serialize};

use crate::robot::{wrap_angle, Pose};
use crate::scene::Scene;
use crate::world::{Rgb, WorldSpec};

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

/// A camera with its precomputed column rays and scratch buffers.
#[derive(Clone, Debug)]
pub struct Camera {
    params: CameraParams,
    /// Focal length in pixels.
    focal: f32,
    /// Per column, the ray's angle from the optical axis (positive = left) and its cosine.
    columns: Vec<(f32, f32)>,
    /// Per image row below the horizon, the ground distance along the optical axis.
    floor_depth: Vec<f32>,
    hits: Vec<(f32, usize)>,
    /// Per column, the solids entered as (perpendicular depth, top, bottom, shaded colour),
    /// far first; kept for the light's depth test.
    spans: Vec<Vec<(f32, f32, f32, Rgb)>>,
}

impl Camera {
    /// A camera; panics on a zero-sized image or a field of view outside (0, 180).
    pub fn new(params: CameraParams) -> Self {
        assert!(params.width > 0 && params.height > 0, "camera needs pixels");
        assert!(
            params.hfov_deg > 0.0 && params.hfov_deg < 180.0,
            "field of view in (0, 180)"
        );
        let half = (params.hfov_deg.to_radians() / 2.0).tan();
        let focal = params.width as f32 / 2.0 / half;
        let columns = (0..params.width)
            .map(|c| {
                let x = 1.0 - 2.0 * (c as f32 + 0.5) / params.width as f32;
                let a = (x * half).atan();
                (a, a.cos())
            })
            .collect();
        let horizon = params.height as f32 / 2.0;
        let floor_depth = (0..params.height)
            .map(|y| params.mount_height * focal / (y as f32 + 0.5 - horizon).max(1e-3))
            .collect();
        Self {
            focal,
            columns,
            floor_depth,
            hits: Vec::new(),
            spans: vec![Vec::new(); params.width],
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
        let (w, h) = (self.params.width, self.params.height);
        assert_eq!(out.len(), w * h * 3, "image buffer size");
        let horizon = h as f32 / 2.0;
        let cam_h = self.params.mount_height;
        let origin = Point2::new(pose.x, pose.y);
        let max = 2.0 * (scene.size[0] + scene.size[1]);
        let il = world.light.illumination;
        for c in 0..w {
            let (a, cos_a) = self.columns[c];
            let th = pose.theta + a;
            scene.cast_ray_all(
                origin,
                Vector2::new(th.cos(), th.sin()),
                max,
                &mut self.hits,
            );
            let spans = &mut self.spans[c];
            spans.clear();
            let (dxr, dyr) = (th.cos(), th.sin());
            let lit = |px: f32, py: f32| {
                let (ex, ey) = (px - light[0], py - light[1]);
                il.factor(ex * ex + ey * ey)
            };
            for &(d, i) in &self.hits {
                let z = (d * cos_a).max(1e-4);
                let s = &scene.solids[i];
                let top = horizon - self.focal * (s.height - cam_h) / z;
                let bottom = horizon + self.focal * cam_h / z;
                let f = lit(pose.x + d * dxr, pose.y + d * dyr);
                spans.push((z, top, bottom, scale(shade(s.colour, z), f)));
            }
            // Painter's order: far to near, so nearer solids cover farther ones.
            spans.sort_unstable_by(|x, y| y.0.total_cmp(&x.0));
            let row_of = |v: f32| ((v - 0.5).ceil().max(0.0) as usize).min(h);
            let split = row_of(horizon);
            // Sky and floor only where the farthest solid (a wall, in a closed arena) leaves
            // them visible; every row is then written once or a few times, never per solid.
            let (far_top, far_bottom) = spans
                .first()
                .map_or((split, split), |s| (row_of(s.1), row_of(s.2)));
            let mut put = |y: usize, colour: &Rgb| {
                out[(y * w + c) * 3..(y * w + c) * 3 + 3].copy_from_slice(colour);
            };
            // A floor pixel at row y sees the ground at distance cam_h * f / (y - horizon) along
            // the optical axis, i.e. that over cos(a) along this column's ray.
            let inv_cos = 1.0 / cos_a;
            let floor_depth = &self.floor_depth;
            let floor = |y: usize| {
                let along = floor_depth[y] * inv_cos;
                scale(
                    world.floor_colour,
                    lit(pose.x + along * dxr, pose.y + along * dyr),
                )
            };
            for y in 0..far_top.min(split) {
                put(y, &world.sky_colour);
            }
            for y in far_top.min(split)..far_top {
                put(y, &floor(y));
            }
            for y in far_bottom..h {
                put(
                    y,
                    &if y < split {
                        world.sky_colour
                    } else {
                        floor(y)
                    },
                );
            }
            for &(_, top, bottom, colour) in spans.iter() {
                for y in row_of(top)..row_of(bottom) {
                    put(y, &colour);
                }
            }
        }
        self.draw_light(world, pose, light, out);
    }

    fn draw_light(&self, world: &WorldSpec, pose: &Pose, light: [f32; 2], out: &mut [u8]) {
        let (w, h) = (self.params.width, self.params.height);
        let (dx, dy) = (light[0] - pose.x, light[1] - pose.y);
        let (s, c) = pose.theta.sin_cos();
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
        let lc = world.light.colour.map(f32::from);
        for x in x0..x1 {
            let spans = &self.spans[x];
            for y in y0..y1 {
                let (px, py) = (x as f32 + 0.5 - cx, y as f32 + 0.5 - cy);
                let dist = (px * px + py * py).sqrt();
                if dist >= glow {
                    continue;
                }
                let yc = y as f32 + 0.5;
                if spans
                    .iter()
                    .any(|&(z, top, bottom, _)| z < forward && yc >= top && yc < bottom)
                {
                    continue; // a nearer solid hides the light here
                }
                let alpha = if dist <= r {
                    1.0
                } else {
                    0.8 * (1.0 - (dist - r) / (glow - r)).powi(2)
                };
                let i = (y * w + x) * 3;
                for k in 0..3 {
                    let old = out[i + k] as f32;
                    out[i + k] = (old + alpha * (lc[k] - old) + 0.5) as u8;
                }
            }
        }
    }
}

/// Scales a colour by a brightness factor.
#[inline]
fn scale(c: Rgb, f: f32) -> Rgb {
    // Round half up; the float-to-int cast saturates at 255.
    c.map(|v| (v as f32 * f + 0.5) as u8)
}

/// Darkens a colour with distance, a depth cue: full colour at 0 m, 55 % at 1.5 m and beyond.
fn shade(c: Rgb, z: f32) -> Rgb {
    scale(c, (1.0 - 0.3 * z).clamp(0.55, 1.0))
}
