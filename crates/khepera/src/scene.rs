//! The collision and ray-casting geometry of a world, on parry2d: four wall slabs outside the
//! arena and the obstacles, each with its colour and height for the camera.

use nalgebra::{Isometry2, Point2, Vector2};
use parry2d::bounding_volume::Aabb;
use parry2d::query;
use parry2d::shape::{Ball, SharedShape};

use crate::ray::{FanCone, FanHeading, Primitive};
use crate::world::{Obstacle, Rgb, WorldSpec};

/// Wall thickness (m); walls lie outside the arena, so the arena is exactly `size`.
const WALL_THICKNESS: f32 = 0.05;
/// Clearance kept between the robot and anything it touches (m): the robot stops a hair
/// before contact, so it is never inside a wall, even after rounding.
pub const SKIN: f32 = 1e-4;

/// How much farther than a query's reach a solid's bounding box must be for the query to skip
/// it (m): far above the rounding of distances in an arena of metres (about 1e-7 m), far below
/// [`SKIN`]'s scale of the queries.
const REACH_MARGIN: f32 = 1e-5;

/// Squared distance from `p` to the box `b` (0 inside).
#[inline]
fn box_gap2(b: &Aabb, p: Point2<f32>) -> f32 {
    let gx = (b.mins.x - p.x).max(p.x - b.maxs.x).max(0.0);
    let gy = (b.mins.y - p.y).max(p.y - b.maxs.y).max(0.0);
    gx * gx + gy * gy
}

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
    solids: Vec<Solid>,
    /// Whether queries skip the solids out of their reach (always, except in the test that
    /// compares the two).
    skip_out_of_reach: bool,
    /// Arena size (m).
    pub size: [f32; 2],
    /// The smallest extent of any solid (m): the sweep's samples are spaced finer than this.
    pub thinnest: f32,
    /// Per solid, its axis-aligned bounding box.
    aabbs: Vec<Aabb>,
    /// Per solid, its shape as the analytic ray kernels read it.
    prims: Vec<Primitive>,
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
        let prims = solids
            .iter()
            .map(|s| Primitive::of(&s.shape, &s.iso).expect("boxes and discs only"))
            .collect();
        Self {
            solids,
            skip_out_of_reach: true,
            size: spec.size,
            thinnest,
            aabbs,
            prims,
        }
    }

    /// The nearest hit of the ray from `origin` along the unit vector `dir` within `max`, as
    /// (distance, solid index); of solids hit at the same distance, the last. Only the solids
    /// within `max` of `origin` are asked (see `Scene::may_reach`): a hit within `max` lies
    /// in the solid, so its bounding box is that near (an IR sensor's 5 cm reach few of
    /// them).
    #[inline]
    pub fn cast_ray(
        &self,
        origin: Point2<f32>,
        dir: Vector2<f32>,
        max: f32,
    ) -> Option<(f32, usize)> {
        let mut best: Option<(f32, usize)> = None;
        let mut limit = max;
        for i in 0..self.prims.len() {
            self.cast_ray_at(i, origin, dir, max, &mut best, &mut limit);
        }
        best
    }

    /// [`Scene::cast_ray`] for each of `rays` (origin, unit direction), whose origins all lie
    /// within `spread` of `centre` (the IR sensors around the robot's centre): the same hits,
    /// with the solids none of the rays can reach within `max` found once for all. A solid
    /// whose bounding box is farther than `spread + max` from the centre is farther than `max`
    /// from every origin, so [`Scene::cast_ray`] would not ask it for any of them.
    pub fn cast_rays<const N: usize>(
        &self,
        centre: Point2<f32>,
        spread: f32,
        rays: [(Point2<f32>, Vector2<f32>); N],
        max: f32,
    ) -> [Option<(f32, usize)>; N] {
        if self.prims.len() > 64 {
            return rays.map(|(o, d)| self.cast_ray(o, d, max));
        }
        let near = (self.aabbs.iter().enumerate()).fold(0u64, |m, (i, b)| {
            m | u64::from(self.may_reach(b, centre, spread, max)) << i
        });
        // Each near solid asked for all the rays at once, in lanes. A ray whose origin is out
        // of the solid's reach, which `cast_ray` would not ask it, finds no hit within `max`
        // there either. As in `cast_ray`, a hit not beyond the nearest so far replaces it (of
        // solids hit at one distance, the last), and a primitive's time of impact within that
        // limit is its time of impact within `max` that is not beyond the limit.
        let ox = rays.map(|(o, _)| o.x);
        let oy = rays.map(|(o, _)| o.y);
        let dx = rays.map(|(_, d)| d.x);
        let dy = rays.map(|(_, d)| d.y);
        let mut limit = [max; N];
        let mut solid = [usize::MAX; N];
        let mut left = near;
        while left != 0 {
            let i = left.trailing_zeros() as usize;
            left &= left - 1;
            let t = self.prims[i].cast_lanes((&ox, &oy), (&dx, &dy), max);
            for k in 0..N {
                let nearer = t[k] <= limit[k];
                limit[k] = if nearer { t[k] } else { limit[k] };
                solid[k] = if nearer { i } else { solid[k] };
            }
        }
        std::array::from_fn(|k| (solid[k] != usize::MAX).then_some((limit[k], solid[k])))
    }

    /// [`Scene::cast_ray`]'s step for solid `i`: asks it when it may be within `max` of
    /// `origin`, and takes its hit within `limit` as the nearest so far.
    #[inline(always)]
    fn cast_ray_at(
        &self,
        i: usize,
        origin: Point2<f32>,
        dir: Vector2<f32>,
        max: f32,
        best: &mut Option<(f32, usize)>,
        limit: &mut f32,
    ) {
        if !self.may_reach(&self.aabbs[i], origin, 0.0, max) {
            return;
        }
        if let Some(toi) = self.prims[i].cast(origin, dir, *limit) {
            *best = Some((toi, i));
            *limit = toi;
        }
    }

    /// A fan of rays from one `origin`, the ray `k` along `(dx[k], dy[k])`: the time of impact
    /// on solid `i` of ray `k` into `out[i * n + k]` (+inf beyond `max` or for no hit), with
    /// `n = dx.len()`: every solid each ray enters, computed solid by solid over all rays at
    /// once (the camera's columns); and into `entered[i]` whether any ray enters solid `i` (a
    /// time of impact not beyond `max`, or a NaN). Inlined, so that the camera's version for
    /// each target has its own (the kernels vectorise across rays).
    ///
    /// `cone`, when given, is the fan's edge rays ([`FanCone`]): a box beyond one of them is
    /// skipped as missed by every ray. `out` is grown to `n` entries a solid if it is shorter,
    /// and entries past those are left as they are (the camera's padding).
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    pub fn cast_fan(
        &self,
        origin: Point2<f32>,
        dx: &[f32],
        dy: &[f32],
        cone: Option<FanCone>,
        max: f32,
        out: &mut Vec<f32>,
        entered: &mut Vec<bool>,
    ) {
        let n = dx.len();
        assert_eq!(dy.len(), n, "one y per x");
        if out.len() < n * self.prims.len() {
            out.resize(n * self.prims.len(), f32::INFINITY);
        }
        entered.resize(self.prims.len(), false);
        let heading = FanHeading::of(dx, dy);
        for ((p, out), e) in self
            .prims
            .iter()
            .zip(out[..n * self.prims.len()].chunks_exact_mut(n.max(1)))
            .zip(entered.iter_mut())
        {
            *e = p.cast_fan(origin, dx, dy, heading, cone, max, out);
        }
    }

    /// The solids: walls (south, east, north, west) first, then obstacles.
    pub fn solids(&self) -> &[Solid] {
        &self.solids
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
            for (s, b) in self.solids.iter().zip(&self.aabbs) {
                // Each solid against where the disc is now (an earlier push may have moved it).
                if !self.may_reach(b, p, radius, SKIN) {
                    continue;
                }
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
        // Far from every solid's bounding box, no sample of the sweep can be blocked, and the
        // sweep would move the whole way: do so without it (the same sum, the same result).
        let length2 = delta.norm_squared();
        if length2 >= 1e-18 && self.box_clearance(from, radius) > length2.sqrt() + SKIN {
            return (from + delta, false);
        }
        self.sweep(from, delta, radius)
    }

    /// [`Scene::move_disc`]'s sampled and bisected sweep.
    fn sweep(&self, from: Point2<f32>, delta: Vector2<f32>, radius: f32) -> (Point2<f32>, bool) {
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

    /// A lower bound of the distance from a disc at `p` to every solid: to their bounding
    /// boxes.
    fn box_clearance(&self, p: Point2<f32>, radius: f32) -> f32 {
        let d2 = self
            .aabbs
            .iter()
            .map(|b| box_gap2(b, p))
            .fold(f32::INFINITY, f32::min);
        d2.sqrt() - radius
    }

    /// Whether a disc of `radius` at `p` may be within `reach` of the solid whose bounding box
    /// is `b`: whether the box is. A solid it is not within reach of is farther than `reach`
    /// by more than any rounding of parry2d's distance, so that a query of it could not
    /// change the caller's result.
    fn may_reach(&self, b: &Aabb, p: Point2<f32>, radius: f32, reach: f32) -> bool {
        let limit = radius + reach + REACH_MARGIN;
        // Written so that a NaN position asks the solid, as the queries did without this.
        !(self.skip_out_of_reach && box_gap2(b, p) > limit * limit)
    }

    /// The solids a disc of `radius` at `p` may be within `reach` of (see
    /// [`Scene::may_reach`]).
    fn within<'a>(
        &'a self,
        p: Point2<f32>,
        radius: f32,
        reach: f32,
    ) -> impl Iterator<Item = &'a Solid> + 'a {
        self.solids
            .iter()
            .zip(&self.aabbs)
            .filter(move |(_, b)| self.may_reach(b, p, radius, reach))
            .map(|(s, _)| s)
    }

    /// Whether a disc at `p` is closer than half a [`SKIN`] to any solid.
    fn blocked(&self, p: Point2<f32>, radius: f32) -> bool {
        let ball = Ball::new(radius);
        let pos = Isometry2::translation(p.x, p.y);
        self.within(p, radius, 0.5 * SKIN).any(|s| {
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
            .within(at, radius, SKIN)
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

    /// The rays cast together with their solids found once give each ray's own
    /// [`Scene::cast_ray`] hit, to the bit, near walls, corners and obstacles, for origins
    /// spread up to the bound given (and a NaN centre).
    #[test]
    fn rays_cast_together_hit_what_each_hits() {
        let mut rnd = crate::testing::uniform(0x51ed_270b);
        for world in [
            WorldSpec::fig4(),
            WorldSpec::from_toml(crate::world::OBSTACLES).unwrap(),
        ] {
            let s = Scene::new(&world);
            let mut hits = 0;
            for k in 0..20_000 {
                let centre = if k == 0 {
                    Point2::new(f32::NAN, 0.5)
                } else {
                    Point2::new(1.1 * rnd() - 0.05, 1.1 * rnd() - 0.05)
                };
                let rays: [_; 8] = std::array::from_fn(|_| {
                    let (a, r, b) = (6.3 * rnd(), 0.03 * rnd(), 6.3 * rnd());
                    let o = centre + Vector2::new(a.cos(), a.sin()) * r;
                    (o, Vector2::new(b.cos(), b.sin()))
                });
                let max = [0.05, 0.3][k % 2];
                let together = s.cast_rays(centre, 0.03, rays, max);
                for ((o, d), got) in rays.into_iter().zip(together) {
                    let want = s.cast_ray(o, d, max);
                    assert_eq!(
                        got.map(|(t, i)| (t.to_bits(), i)),
                        want.map(|(t, i)| (t.to_bits(), i))
                    );
                    hits += usize::from(want.is_some());
                }
            }
            assert!(hits > 10_000, "too few hits: {hits}");
        }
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

    /// The body radius the motion tests use (a Khepera I's).
    const R: f32 = 0.0285;

    /// Scenes of both built-in worlds.
    fn both_worlds() -> [Scene; 2] {
        [
            WorldSpec::fig4(),
            WorldSpec::from_toml(crate::world::OBSTACLES).unwrap(),
        ]
        .map(|w| Scene::new(&w))
    }

    /// Each built-in world's scene and a copy of it whose queries ask every solid.
    fn filtered_and_every() -> [(Scene, Scene); 2] {
        both_worlds().map(|s| {
            let mut every = s.clone();
            every.skip_out_of_reach = false;
            (s, every)
        })
    }

    /// 20,000 draws of a start anywhere in the arena and a motion of up to `scale` / 2 along
    /// each axis, from `seed`, keeping the starts clear of every solid.
    fn free_motions(
        s: &Scene,
        seed: u32,
        scale: f32,
    ) -> impl Iterator<Item = (Point2<f32>, Vector2<f32>)> + '_ {
        let mut rnd = crate::testing::uniform(seed);
        (0..20_000).filter_map(move |_| {
            let from = Point2::new(rnd(), rnd());
            if s.clearance(from, R) < 0.0 {
                return None;
            }
            Some((from, Vector2::new(rnd() - 0.5, rnd() - 0.5) * scale))
        })
    }

    /// Where the free-motion shortcut applies, the sweep gives the very same result.
    #[test]
    fn the_shortcut_moves_as_the_sweep() {
        let mut taken = 0;
        for s in both_worlds() {
            for (from, delta) in free_motions(&s, 0x2545_f491, 0.08) {
                let fast = s.move_disc(from, delta, R);
                if s.box_clearance(from, R) > delta.norm() + SKIN {
                    taken += 1;
                    assert_eq!(fast, s.sweep(from, delta, R), "{from} {delta}");
                }
            }
        }
        assert!(taken > 10_000, "{taken}");
    }

    /// Casting rays at only the solids within reach gives the same hits as casting at every
    /// solid, for the IR sensors' reach and longer ones.
    #[test]
    fn skipping_solids_out_of_reach_changes_no_ray() {
        let mut hits = 0;
        for (s, every) in filtered_and_every() {
            for (from, d) in free_motions(&s, 0x68e3_1da4, 2.0) {
                let Some(dir) = d.try_normalize(0.0) else {
                    continue;
                };
                for max in [0.05, 0.2, 3.0] {
                    let hit = s.cast_ray(from, dir, max);
                    assert_eq!(hit, every.cast_ray(from, dir, max), "{from} {dir} {max}");
                    hits += usize::from(hit.is_some());
                }
            }
        }
        assert!(hits > 20_000, "{hits}");
    }

    /// The sweep asking only the solids within reach moves the disc exactly as asking every
    /// solid does, for motions that touch walls, corners and obstacles.
    #[test]
    fn skipping_solids_out_of_reach_changes_no_motion() {
        let mut touched = 0;
        for (s, every) in filtered_and_every() {
            for (from, delta) in free_motions(&s, 0x1b87_3593, 0.2) {
                let moved = s.sweep(from, delta, R);
                assert_eq!(moved, every.sweep(from, delta, R), "{from} {delta}");
                touched += moved.1 as usize;
            }
        }
        assert!(touched > 3_000, "{touched}");
    }
}
