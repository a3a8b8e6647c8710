//! The collision and ray-casting geometry of a world, on parry2d: four wall slabs outside the
//! arena and the obstacles, each with its colour and height for the camera.

use nalgebra::{Isometry2, Point2, Vector2};
use parry2d::query::{self, Ray, ShapeCastOptions};
use parry2d::shape::{Ball, SharedShape};

use crate::world::{Obstacle, Rgb, WorldSpec};

/// Wall thickness (m); walls lie outside the arena, so the arena is exactly `size`.
const WALL_THICKNESS: f32 = 0.05;
/// Clearance kept between the robot and anything it touches (m): the robot stops a hair
/// before contact, so it is never inside a wall, even after rounding.
pub const SKIN: f32 = 1e-4;

/// One static body.
#[derive(Clone)]
pub struct Solid {
    /// Placement.
    pub iso: Isometry2<f32>,
    /// Shape.
    pub shape: SharedShape,
    /// Colour seen by the camera.
    pub colour: Rgb,
    /// Height seen by the camera (m).
    pub height: f32,
}

/// The static geometry of a world.
#[derive(Clone)]
pub struct Scene {
    /// Walls (south, east, north, west) first, then obstacles.
    pub solids: Vec<Solid>,
    /// Arena size (m).
    pub size: [f32; 2],
}

impl Scene {
    /// Builds the geometry of a world description.
    pub fn new(spec: &WorldSpec) -> Self {
        let [w, h] = spec.size;
        let t = WALL_THICKNESS;
        let colour = |i: usize| spec.wall_colours[if spec.wall_colours.len() == 4 { i } else { 0 }];
        let wall = |i, cx, cy, hx, hy| Solid {
            iso: Isometry2::translation(cx, cy),
            shape: SharedShape::cuboid(hx, hy),
            colour: colour(i),
            height: spec.wall_height,
        };
        let mut solids = vec![
            wall(0, w / 2.0, -t / 2.0, w / 2.0 + t, t / 2.0),
            wall(1, w + t / 2.0, h / 2.0, t / 2.0, h / 2.0 + t),
            wall(2, w / 2.0, h + t / 2.0, w / 2.0 + t, t / 2.0),
            wall(3, -t / 2.0, h / 2.0, t / 2.0, h / 2.0 + t),
        ];
        for o in &spec.obstacles {
            solids.push(match *o {
                Obstacle::Box {
                    centre,
                    half_extents,
                    angle,
                    colour,
                    height,
                } => Solid {
                    iso: Isometry2::new(Vector2::new(centre[0], centre[1]), angle),
                    shape: SharedShape::cuboid(half_extents[0], half_extents[1]),
                    colour,
                    height,
                },
                Obstacle::Cylinder {
                    centre,
                    radius,
                    colour,
                    height,
                } => Solid {
                    iso: Isometry2::translation(centre[0], centre[1]),
                    shape: SharedShape::ball(radius),
                    colour,
                    height,
                },
            });
        }
        Self {
            solids,
            size: spec.size,
        }
    }

    /// The nearest hit of the ray from `origin` along the unit vector `dir` within `max`, as
    /// (distance, solid index).
    #[inline]
    pub fn cast_ray(
        &self,
        origin: Point2<f32>,
        dir: Vector2<f32>,
        max: f32,
    ) -> Option<(f32, usize)> {
        let ray = Ray::new(origin, dir);
        let mut best: Option<(f32, usize)> = None;
        let mut limit = max;
        for (i, s) in self.solids.iter().enumerate() {
            if let Some(toi) = s.shape.cast_ray(&s.iso, &ray, limit, true) {
                best = Some((toi, i));
                limit = toi;
            }
        }
        best
    }

    /// Every solid the ray enters within `max`, as (distance, solid index), unsorted; for the
    /// camera's occlusion of short obstacles in front of taller walls.
    #[inline]
    pub fn cast_ray_all(
        &self,
        origin: Point2<f32>,
        dir: Vector2<f32>,
        max: f32,
        out: &mut Vec<(f32, usize)>,
    ) {
        out.clear();
        let ray = Ray::new(origin, dir);
        for (i, s) in self.solids.iter().enumerate() {
            if let Some(toi) = s.shape.cast_ray(&s.iso, &ray, max, true) {
                out.push((toi, i));
            }
        }
    }

    /// Distance from a disc of `radius` at `p` to the nearest solid (negative inside one).
    pub fn clearance(&self, p: Point2<f32>, radius: f32) -> f32 {
        let ball = Ball::new(radius);
        let pos = Isometry2::translation(p.x, p.y);
        self.solids
            .iter()
            .map(|s| {
                query::distance(&pos, &ball, &s.iso, s.shape.as_ref()).unwrap_or(f32::INFINITY)
            })
            .fold(f32::INFINITY, f32::min)
    }

    /// Moves a disc of `radius` from `from` by `delta`, stopping [`SKIN`] short of the first
    /// contact and sliding along it (up to three contacts per call). Swept with parry2d's shape
    /// casting, so no speed tunnels through a wall. Returns the new centre and whether
    /// anything was touched.
    pub fn move_disc(
        &self,
        from: Point2<f32>,
        delta: Vector2<f32>,
        radius: f32,
    ) -> (Point2<f32>, bool) {
        let ball = Ball::new(radius);
        let zero = Vector2::zeros();
        let opts = ShapeCastOptions {
            max_time_of_impact: 1.0,
            target_distance: 0.0,
            stop_at_penetration: true,
            compute_impact_geometry_on_penetration: true,
        };
        let mut pos = from;
        let mut rem = delta;
        let mut touched = false;
        for _ in 0..3 {
            if rem.norm_squared() < 1e-18 {
                break;
            }
            let start = Isometry2::translation(pos.x, pos.y);
            let mut hit: Option<(f32, Vector2<f32>)> = None;
            for s in &self.solids {
                if let Ok(Some(h)) =
                    query::cast_shapes(&start, &rem, &ball, &s.iso, &zero, s.shape.as_ref(), opts)
                {
                    if hit.is_none_or(|(t, _)| h.time_of_impact < t) {
                        hit = Some((h.time_of_impact, h.normal1.into_inner()));
                    }
                }
            }
            match hit {
                None => {
                    pos += rem;
                    break;
                }
                Some((t, n)) => {
                    touched = true;
                    pos += rem * t - n * SKIN;
                    let left = rem * (1.0 - t);
                    let into = left.dot(&n);
                    rem = if into > 0.0 { left - n * into } else { left };
                }
            }
        }
        // Rounding can never leave the robot inside a solid: fall back to the last safe place.
        // A motion without contact was swept clear, so only a contact needs the check.
        if touched && self.clearance(pos, radius) < 0.0 {
            return (from, true);
        }
        (pos, touched)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scene() -> Scene {
        Scene::new(&WorldSpec::fig4())
    }

    #[test]
    fn rays_hit_walls_at_analytic_distances() {
        let s = scene();
        let (d, i) = s
            .cast_ray(Point2::new(0.3, 0.5), Vector2::new(1.0, 0.0), 10.0)
            .unwrap();
        assert!((d - 0.7).abs() < 1e-5 && i == 1, "{d} {i}");
        let (d, i) = s
            .cast_ray(Point2::new(0.3, 0.5), Vector2::new(0.0, -1.0), 10.0)
            .unwrap();
        assert!((d - 0.5).abs() < 1e-5 && i == 0);
        assert!(s
            .cast_ray(Point2::new(0.3, 0.5), Vector2::new(1.0, 0.0), 0.5)
            .is_none());
    }

    #[test]
    fn a_huge_step_does_not_tunnel() {
        let s = scene();
        let r = 0.0285;
        let (p, touched) = s.move_disc(Point2::new(0.5, 0.5), Vector2::new(5.0, 0.0), r);
        assert!(touched);
        assert!(p.x <= 1.0 - r && p.x > 1.0 - r - 1e-3, "{p}");
        assert!(s.clearance(p, r) >= 0.0);
    }

    #[test]
    fn the_disc_slides_along_a_wall() {
        let s = scene();
        let r = 0.0285;
        let (p, touched) = s.move_disc(Point2::new(0.5, 0.5), Vector2::new(1.0, 0.1), r);
        assert!(touched);
        assert!(p.y > 0.55, "slid along the wall: {p}");
        assert!(s.clearance(p, r) >= 0.0);
    }
}
