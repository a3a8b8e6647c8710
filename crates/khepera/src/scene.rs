//! The collision and ray-casting geometry of a world, on parry2d: four wall slabs outside the
//! arena and the obstacles, each with its colour and height for the camera.

use nalgebra::{Isometry2, Point2, Vector2};
use parry2d::bounding_volume::Aabb;
use parry2d::query::{self, Ray};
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
    /// The smallest extent of any solid (m): the sweep's samples are spaced finer than this.
    pub thinnest: f32,
    /// Per solid, its axis-aligned bounding box.
    aabbs: Vec<Aabb>,
}

/// The directions in which a ray from one origin can hit one solid, from
/// [`Scene::wedges_from`]: every direction when the origin is in or next to the solid's
/// bounding box, else the wedge the box subtends, widened by [`WEDGE_MARGIN`].
#[derive(Clone, Copy, Debug)]
pub struct Wedge {
    solid: usize,
    /// Unit vectors along the clockwise and the counter-clockwise edge, or None for all.
    edges: Option<(Vector2<f32>, Vector2<f32>)>,
}

impl Wedge {
    /// Whether a ray along `dir` can hit the solid.
    #[inline]
    fn admits(&self, dir: &Vector2<f32>) -> bool {
        self.edges
            .is_none_or(|(cw, ccw)| cw.perp(dir) >= 0.0 && dir.perp(&ccw) >= 0.0)
    }
}

/// Angle (rad) by which each wedge is widened on both sides, and distance (m) within which an
/// origin counts as next to a box: far above the rounding of the wedge's own arithmetic, so
/// that culling never drops a hit.
pub const WEDGE_MARGIN: f32 = 1e-3;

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
        // Each obstacle as a solid, and the smallest extent of any solid (the sweep's spacing).
        let mut thinnest = WALL_THICKNESS;
        for o in &spec.obstacles {
            let (solid, extent) = match *o {
                Obstacle::Box {
                    centre,
                    half_extents,
                    angle,
                    colour,
                    height,
                } => (
                    Solid {
                        iso: Isometry2::new(Vector2::new(centre[0], centre[1]), angle),
                        shape: SharedShape::cuboid(half_extents[0], half_extents[1]),
                        colour,
                        height,
                    },
                    2.0 * half_extents[0].min(half_extents[1]),
                ),
                Obstacle::Cylinder {
                    centre,
                    radius,
                    colour,
                    height,
                } => (
                    Solid {
                        iso: Isometry2::translation(centre[0], centre[1]),
                        shape: SharedShape::ball(radius),
                        colour,
                        height,
                    },
                    2.0 * radius,
                ),
            };
            solids.push(solid);
            thinnest = thinnest.min(extent);
        }
        let aabbs = solids
            .iter()
            .map(|s| s.shape.compute_aabb(&s.iso))
            .collect();
        Self {
            solids,
            size: spec.size,
            thinnest,
            aabbs,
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
        self.cast_ray_through(0..self.solids.len(), origin, dir, max, out);
    }

    /// The hits of the ray on the given solids, in their order.
    #[inline]
    fn cast_ray_through(
        &self,
        solids: impl Iterator<Item = usize>,
        origin: Point2<f32>,
        dir: Vector2<f32>,
        max: f32,
        out: &mut Vec<(f32, usize)>,
    ) {
        out.clear();
        let ray = Ray::new(origin, dir);
        for i in solids {
            let s = &self.solids[i];
            if let Some(toi) = s.shape.cast_ray(&s.iso, &ray, max, true) {
                out.push((toi, i));
            }
        }
    }

    /// The wedge of directions in which each solid can be hit from `origin`, for casting many
    /// rays from one point with [`Scene::cast_ray_all_in`] (the camera's columns).
    pub fn wedges_from(&self, origin: Point2<f32>, out: &mut Vec<Wedge>) {
        out.clear();
        for (solid, aabb) in self.aabbs.iter().enumerate() {
            let near = (0..2).all(|k| {
                origin[k] > aabb.mins[k] - WEDGE_MARGIN && origin[k] < aabb.maxs[k] + WEDGE_MARGIN
            });
            let edges = (!near).then(|| {
                // The box's corners by angle from the direction to its centre, which lies
                // inside the wedge: the extreme two bound it.
                let m = aabb.center() - origin;
                let (mut lo, mut hi) = ((f32::INFINITY, m), (f32::NEG_INFINITY, m));
                for corner in aabb.vertices() {
                    let v = corner - origin;
                    let a = m.perp(&v).atan2(m.dot(&v));
                    if a < lo.0 {
                        lo = (a, v);
                    }
                    if a > hi.0 {
                        hi = (a, v);
                    }
                }
                (hi.0 - lo.0 < 3.0).then(|| {
                    // Each edge as a unit vector turned outwards by the margin.
                    let (sin, cos) = WEDGE_MARGIN.sin_cos();
                    let turn = |v: Vector2<f32>, sin: f32| {
                        let u = v.normalize();
                        Vector2::new(cos * u.x - sin * u.y, sin * u.x + cos * u.y)
                    };
                    (turn(lo.1, -sin), turn(hi.1, sin))
                })
            });
            out.push(Wedge {
                solid,
                edges: edges.flatten(),
            });
        }
    }

    /// As [`Scene::cast_ray_all`] from the origin the `wedges` were computed for, skipping the
    /// solids the ray cannot hit: the same hits in the same order.
    #[inline]
    pub fn cast_ray_all_in(
        &self,
        wedges: &[Wedge],
        origin: Point2<f32>,
        dir: Vector2<f32>,
        max: f32,
        out: &mut Vec<(f32, usize)>,
    ) {
        let solids = wedges.iter().filter(|w| w.admits(&dir)).map(|w| w.solid);
        self.cast_ray_through(solids, origin, dir, max, out);
    }

    /// Signed distance from a disc of `radius` at `p` to the nearest solid: negative by the
    /// penetration depth when they overlap (parry's `distance` is 0 for any overlap, so
    /// overlaps are measured with a contact query).
    pub fn clearance(&self, p: Point2<f32>, radius: f32) -> f32 {
        let ball = Ball::new(radius);
        let pos = Isometry2::translation(p.x, p.y);
        self.solids
            .iter()
            .map(
                |s| match query::contact(&pos, &ball, &s.iso, s.shape.as_ref(), 0.0) {
                    Ok(Some(c)) => c.dist,
                    _ => query::distance(&pos, &ball, &s.iso, s.shape.as_ref())
                        .unwrap_or(f32::INFINITY),
                },
            )
            .fold(f32::INFINITY, f32::min)
    }

    /// Pushes a disc at `p` out of every solid it is closer to than [`SKIN`], along the contact
    /// normals (a few rounds, for corners).
    fn push_out(&self, mut p: Point2<f32>, radius: f32) -> Point2<f32> {
        let ball = Ball::new(radius);
        for _ in 0..4 {
            let mut moved = false;
            for s in &self.solids {
                let pos = Isometry2::translation(p.x, p.y);
                if let Ok(Some(c)) = query::contact(&pos, &ball, &s.iso, s.shape.as_ref(), SKIN) {
                    if c.dist < SKIN {
                        p -= c.normal1.into_inner() * (SKIN - c.dist);
                        moved = true;
                    }
                }
            }
            if !moved {
                break;
            }
        }
        p
    }

    /// Moves a disc of `radius` from `from` by `delta`, stopping about [`SKIN`] short of the
    /// first contact and sliding along it (up to three contacts per call). Returns the new
    /// centre and whether anything was touched.
    ///
    /// The sweep samples the path with parry2d distance queries spaced at most half of the
    /// smaller of the body radius and the thinnest solid, so no solid fits between two samples,
    /// then bisects to the first contact. (parry2d 0.25's linear shape cast missed an
    /// axis-aligned cuboid here, cf. dimforge/parry#317 and #429; the regression is tested.)
    pub fn move_disc(
        &self,
        from: Point2<f32>,
        delta: Vector2<f32>,
        radius: f32,
    ) -> (Point2<f32>, bool) {
        let mut pos = from;
        let mut rem = delta;
        let mut touched = false;
        for _ in 0..3 {
            if rem.norm_squared() < 1e-18 {
                break;
            }
            match self.first_contact(pos, rem, radius) {
                None => {
                    pos += rem;
                    break;
                }
                Some((t, n)) => {
                    touched = true;
                    pos += rem * t;
                    let left = rem * (1.0 - t);
                    let into = left.dot(&n);
                    rem = if into > 0.0 { left - n * into } else { left };
                }
            }
        }
        // Keep SKIN from what was touched, and never end inside a solid: if an overlap
        // remained, fall back to the last safe place.
        if touched {
            pos = self.push_out(pos, radius);
            if self.clearance(pos, radius) < 0.0 {
                return (from, true);
            }
        }
        (pos, touched)
    }

    /// Whether a disc at `p` is closer than half a [`SKIN`] to any solid.
    fn blocked(&self, p: Point2<f32>, radius: f32) -> bool {
        let ball = Ball::new(radius);
        let pos = Isometry2::translation(p.x, p.y);
        self.solids.iter().any(|s| {
            query::distance(&pos, &ball, &s.iso, s.shape.as_ref()).map_or(true, |d| d < 0.5 * SKIN)
        })
    }

    /// The last free fraction `t` of the motion `pos -> pos + rem` and the contact normal
    /// (pointing from the disc into the solid) just after it, or None if the way is free.
    fn first_contact(
        &self,
        pos: Point2<f32>,
        rem: Vector2<f32>,
        radius: f32,
    ) -> Option<(f32, Vector2<f32>)> {
        let spacing = 0.5 * radius.min(self.thinnest);
        let n = ((rem.norm() / spacing).ceil() as usize).max(1);
        let k = (1..=n).find(|&k| self.blocked(pos + rem * (k as f32 / n as f32), radius))?;
        let (mut lo, mut hi) = ((k - 1) as f32 / n as f32, k as f32 / n as f32);
        if self.blocked(pos + rem * lo, radius) {
            hi = lo;
            lo = 0.0;
        }
        for _ in 0..24 {
            let mid = 0.5 * (lo + hi);
            if self.blocked(pos + rem * mid, radius) {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        let at = pos + rem * hi;
        let ball = Ball::new(radius);
        let iso = Isometry2::translation(at.x, at.y);
        let normal = self
            .solids
            .iter()
            .filter_map(|s| {
                query::contact(&iso, &ball, &s.iso, s.shape.as_ref(), SKIN)
                    .ok()
                    .flatten()
            })
            .min_by(|a, b| a.dist.total_cmp(&b.dist))
            .map_or_else(|| -rem.normalize(), |c| c.normal1.into_inner());
        Some((lo, normal))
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

    /// parry2d 0.25.3's `cast_shapes` returns no hit for this motion into an axis-aligned box
    /// (found by the property test); the sweep must stop before the box.
    #[test]
    fn stops_at_the_box_the_shape_cast_missed() {
        let s = Scene::new(&WorldSpec::from_toml(crate::world::OBSTACLES).unwrap());
        let r = 0.0285;
        let from = Point2::new(0.323_628_66, 0.508_367_2);
        let delta = Vector2::new(0.351_959_5 - 0.323_628_66, 0.488_752_48 - 0.508_367_2);
        let (p, touched) = s.move_disc(from, delta, r);
        assert!(touched);
        assert!(s.clearance(p, r) >= 0.0, "{p}");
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

    /// From the arena's centre each wall subtends a quarter turn (plus the wall thickness at
    /// the corners), so the wedges admit well under half of the (ray, wall) pairs.
    #[test]
    fn wedges_cull_from_the_centre() {
        let scene = Scene::new(&WorldSpec::fig4());
        let mut wedges = Vec::new();
        scene.wedges_from(Point2::new(0.5, 0.5), &mut wedges);
        let admitted: usize = (0..360)
            .map(|k| {
                let a = (k as f32).to_radians();
                let dir = Vector2::new(a.cos(), a.sin());
                wedges.iter().filter(|w| w.admits(&dir)).count()
            })
            .sum();
        assert!((360..4 * 360 / 2).contains(&admitted), "{admitted}");
    }
}
