//! Analytic ray casts against the few primitives an arena is made of (boxes and discs), for the
//! IR sensors and the camera's fan of column rays.
//!
//! parry2d stays the geometry of record (shapes, collisions, distances); these kernels answer
//! the one question the sensors ask, the first time of impact of a solid ray, without its
//! dynamic dispatch, and for a fan of rays from one origin with the per-origin work done once
//! and the per-ray work in loops the compiler vectorises. Each kernel repeats parry2d 0.25's
//! arithmetic operation for operation (the ray taken into the shape's frame by the isometry's
//! inverse, the slab test of `Aabb::cast_local_ray`, `ray_toi_with_ball`), so the times of
//! impact are bit-identical to parry2d's; `tests::kernels_match_parry_bit_for_bit` checks it.

use nalgebra::{Isometry2, Point2, Vector2};
use parry2d::shape::SharedShape;

/// A solid's shape in the form the kernels read.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Primitive {
    /// A box aligned with the axes (an identity rotation): its placement and half extents.
    Aabb {
        /// Centre.
        centre: Vector2<f32>,
        /// Half extents.
        half: Vector2<f32>,
    },
    /// A rotated box: placement, rotation as the unit complex (re, im), half extents.
    Obb {
        /// Centre.
        centre: Vector2<f32>,
        /// Rotation as a unit complex number.
        rot: (f32, f32),
        /// Half extents.
        half: Vector2<f32>,
    },
    /// A disc (parry2d's ball); its rotation does not matter.
    Disc {
        /// Centre.
        centre: Vector2<f32>,
        /// Rotation as a unit complex number (kept: the local origin goes through it).
        rot: (f32, f32),
        /// Radius.
        radius: f32,
    },
}

impl Primitive {
    /// The primitive of a parry2d shape at `iso`, or None for shapes the kernels do not know.
    pub fn of(shape: &SharedShape, iso: &Isometry2<f32>) -> Option<Self> {
        let centre = iso.translation.vector;
        let rot = (iso.rotation.re, iso.rotation.im);
        if let Some(c) = shape.as_cuboid() {
            let half = c.half_extents;
            Some(if rot == (1.0, 0.0) {
                Primitive::Aabb { centre, half }
            } else {
                Primitive::Obb { centre, rot, half }
            })
        } else {
            shape.as_ball().map(|b| Primitive::Disc {
                centre,
                rot,
                radius: b.radius,
            })
        }
    }

    /// The time of impact of the solid ray from `origin` along `dir` within `max`, as parry2d's
    /// `cast_ray(iso, ray, max, true)` gives it (0 from inside).
    #[inline]
    pub fn cast(&self, origin: Point2<f32>, dir: Vector2<f32>, max: f32) -> Option<f32> {
        let t = self.from(origin).toi(dir, max);
        (t <= max).then_some(t)
    }

    /// The times of impact of a fan of rays from one `origin`, the ray `k` along
    /// `(dx[k], dy[k])`, within `max`, into `out[k]` (+inf for no hit); and whether any ray
    /// enters the primitive (a time of impact not beyond `max`, or a NaN), found in the same
    /// loop. `heading` is the fan's ([`FanHeading::of`]): a box that lies beyond a side of the
    /// origin that no ray of the fan heads towards is missed by every ray without a test (as
    /// the slab test finds: the times of impact on that axis are all negative, or the ray is
    /// parallel to it outside the slab). Inlined as
    /// [`Scene::cast_fan`](crate::scene::Scene::cast_fan) is.
    ///
    /// With a `cone` (the fan's edge rays, [`FanCone`]), a box that lies beyond one of its
    /// edges is missed by every ray without a test too.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    pub fn cast_fan(
        &self,
        origin: Point2<f32>,
        dx: &[f32],
        dy: &[f32],
        heading: FanHeading,
        cone: Option<FanCone>,
        max: f32,
        out: &mut [f32],
    ) -> bool {
        let n = out.len();
        let (dx, dy) = (&dx[..n], &dy[..n]);
        let from = self.from(origin);
        if let FromOrigin::Aabb { o, half } = from {
            let away = (0..2).any(|i| {
                (o[i] > half[i] && heading.plus[i]) || (o[i] < -half[i] && heading.minus[i])
            });
            if away || cone.is_some_and(|c| c.passes_box(o, half)) {
                out.fill(f32::INFINITY);
                return false;
            }
        }
        let mut all_beyond = true;
        for k in 0..n {
            let t = from.toi(Vector2::new(dx[k], dy[k]), max);
            out[k] = t;
            all_beyond &= t > max;
        }
        !all_beyond
    }

    /// The times of impact of `N` rays, ray `k` from `(ox[k], oy[k])` along `(dx[k], dy[k])`,
    /// within `max` (+inf for no hit): [`Primitive::cast`]'s for each, all `N` in one loop of
    /// lanes (the IR sensors' eight rays, each from its own sensor).
    #[inline(always)]
    pub fn cast_lanes<const N: usize>(
        &self,
        (ox, oy): (&[f32; N], &[f32; N]),
        (dx, dy): (&[f32; N], &[f32; N]),
        max: f32,
    ) -> [f32; N] {
        // A loop over the lanes (which vectorises, where `array::from_fn` does not).
        let mut t = [f32::INFINITY; N];
        for (k, t) in t.iter_mut().enumerate() {
            let origin = Point2::new(ox[k], oy[k]);
            *t = self.from(origin).toi(Vector2::new(dx[k], dy[k]), max);
        }
        t
    }

    /// The primitive as seen from `origin`: what its kernel needs once per origin.
    #[inline(always)]
    fn from(&self, origin: Point2<f32>) -> FromOrigin {
        match *self {
            Primitive::Aabb { centre, half } => FromOrigin::Aabb {
                o: local(origin.coords - centre, IDENTITY),
                half,
            },
            Primitive::Obb { centre, rot, half } => FromOrigin::Obb {
                o: local(origin.coords - centre, rot),
                rot,
                half,
            },
            Primitive::Disc {
                centre,
                rot,
                radius,
            } => {
                let o = local(origin.coords - centre, rot);
                FromOrigin::Disc {
                    o,
                    rot,
                    c: o.x * o.x + o.y * o.y - radius * radius,
                }
            }
        }
    }
}

/// Which way a fan's rays head, for [`Primitive::cast_fan`]: per axis (x, y), whether every
/// ray's direction is at or above zero there, and whether every one is at or below (a NaN is
/// neither, so its ray is tested).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FanHeading {
    /// Per axis, whether no direction is below zero: every ray heads towards plus or along
    /// the axis.
    pub plus: [bool; 2],
    /// Per axis, whether no direction is above zero: every ray heads towards minus or along
    /// the axis.
    pub minus: [bool; 2],
}

impl FanHeading {
    /// Which way the fan of directions `(dx[k], dy[k])` heads: counts in one loop, which
    /// vectorises.
    #[inline(always)]
    pub fn of(dx: &[f32], dy: &[f32]) -> Self {
        let n = dx.len();
        let dy = &dy[..n];
        if u32::try_from(n).is_err() {
            // Counts of `u32` (which vectorise eight to a vector) would overflow: no heading.
            return Self {
                plus: [false; 2],
                minus: [false; 2],
            };
        }
        let (mut plus, mut minus) = ([0u32; 2], [0u32; 2]);
        for k in 0..n {
            plus[0] += u32::from(dx[k] >= 0.0);
            plus[1] += u32::from(dy[k] >= 0.0);
            minus[0] += u32::from(dx[k] <= 0.0);
            minus[1] += u32::from(dy[k] <= 0.0);
        }
        Self {
            plus: plus.map(|c| c as usize == n),
            minus: minus.map(|c| c as usize == n),
        }
    }
}

/// A fan's edge rays, for [`Primitive::cast_fan`]: the caller's promise that every ray of the
/// fan heads counter-clockwise from `right` and clockwise from `left` (to within the rounding
/// of its directions), less than a half-turn from `right` to `left`, as the camera's columns do
/// (its leftmost and rightmost columns' rays).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FanCone {
    /// The fan's most clockwise ray.
    pub right: Vector2<f32>,
    /// The fan's most counter-clockwise ray.
    pub left: Vector2<f32>,
}

/// How far beyond a fan's edge ray a box must lie for [`FanCone::passes_box`] to say that no
/// ray of the fan meets it: this fraction of the box's corners' distance from the origin
/// (as `|x| + |y|`, at least the Euclidean distance) plus [`CONE_MARGIN_ABS`]. A box that far
/// beyond the edge misses every ray of the fan by at least some 1e-3 rad and 1e-5 m, and the
/// slab test's rounding (a few `f32` ulps of metre-scale values, about 1e-7 m) cannot make such
/// a ray hit it; the directions' own rounding (about 6e-8 rad) is smaller still.
pub const CONE_MARGIN: f32 = 1e-3;
/// See [`CONE_MARGIN`] (m).
pub const CONE_MARGIN_ABS: f32 = 1e-5;

impl FanCone {
    /// Whether the box `[-half, half]` lies, seen from `o` (the origin in the box's frame,
    /// which is the world's turned by nothing), beyond the cone's right or left edge by the
    /// margin: every corner `p - o` clockwise of `right` (`cross(right, p - o) < 0`) or
    /// counter-clockwise of `left` (`cross(left, p - o) > 0`). Over the four corners the cross
    /// product with `e` is `k +- s`, `k = e.y o.x - e.x o.y`, `s = |e.x| half.y + |e.y| half.x`,
    /// and `|o.x| + half.x + |o.y| + half.y` bounds every corner's distance. False for a NaN.
    #[inline(always)]
    pub fn passes_box(&self, o: Vector2<f32>, half: Vector2<f32>) -> bool {
        let reach = o.x.abs() + half.x + o.y.abs() + half.y;
        let margin = CONE_MARGIN * reach + CONE_MARGIN_ABS;
        let k = |e: Vector2<f32>| e.y * o.x - e.x * o.y;
        let s = |e: Vector2<f32>| e.x.abs() * half.y + e.y.abs() * half.x;
        let (r, l) = (self.right, self.left);
        (k(r) + s(r) < -margin) | (k(l) - s(l) > margin)
    }
}

/// A primitive seen from one origin: the origin in its frame (and, for a disc,
/// `|o|^2 - r^2`).
#[derive(Clone, Copy)]
enum FromOrigin {
    Aabb {
        o: Vector2<f32>,
        half: Vector2<f32>,
    },
    Obb {
        o: Vector2<f32>,
        rot: (f32, f32),
        half: Vector2<f32>,
    },
    Disc {
        o: Vector2<f32>,
        rot: (f32, f32),
        c: f32,
    },
}

impl FromOrigin {
    /// The time of impact of the ray along the world direction `d` (+inf for no hit or beyond
    /// `max`).
    #[inline(always)]
    fn toi(&self, d: Vector2<f32>, max: f32) -> f32 {
        match *self {
            FromOrigin::Aabb { o, half } => slab(o, half, d, max),
            FromOrigin::Obb { o, rot, half } => slab(o, half, local(d, rot), max),
            FromOrigin::Disc { o, rot, c } => disc(o, c, local(d, rot), max),
        }
    }
}

const IDENTITY: (f32, f32) = (1.0, 0.0);

/// A vector rotated by the inverse of the unit complex `(re, im)`, as nalgebra computes it
/// (the conjugate times the vector).
#[inline(always)]
fn local(v: Vector2<f32>, (re, im): (f32, f32)) -> Vector2<f32> {
    let i = -im;
    Vector2::new(re * v.x - i * v.y, i * v.x + re * v.y)
}

/// parry2d's `Aabb::cast_local_ray` (solid) for the box `[-half, half]` and the local ray
/// `o + t d`, in branch-free form: +inf for no hit, else the time of impact, which exceeds
/// `max` only when it is +inf.
#[inline(always)]
fn slab(o: Vector2<f32>, half: Vector2<f32>, d: Vector2<f32>, max: f32) -> f32 {
    let mut tmin: f32 = 0.0;
    let mut tmax: f32 = max;
    let mut miss = false;
    for i in 0..2 {
        let (lo, hi) = (-half[i], half[i]);
        // parry2d skips an axis the ray is parallel to (after checking the origin lies within
        // its slab); the infinite bounds below leave tmin and tmax as they are, in selects
        // rather than branches so that a fan's loop vectorises.
        let parallel = d[i] == 0.0;
        let denom = 1.0 / d[i];
        let near = (lo - o[i]) * denom;
        let far = (hi - o[i]) * denom;
        let (near, far) = if near > far { (far, near) } else { (near, far) };
        let near = if parallel { f32::NEG_INFINITY } else { near };
        let far = if parallel { f32::INFINITY } else { far };
        miss |= parallel & ((o[i] < lo) | (o[i] > hi));
        // As `f32::max` and `f32::min` here: neither bound is ever NaN, and a NaN candidate
        // (a zero numerator over a subnormal direction) leaves the bound as it is.
        tmin = if near > tmin { near } else { tmin };
        tmax = if far < tmax { far } else { tmax };
    }
    if miss | (tmin > tmax) {
        f32::INFINITY
    } else {
        tmin
    }
}

/// parry2d's `ray_toi_with_ball` (solid) for the ball at the origin, the local ray `o + t d`
/// and `c = |o|^2 - r^2`: +inf for no hit or a hit beyond `max`.
#[inline(always)]
fn disc(o: Vector2<f32>, c: f32, d: Vector2<f32>, max: f32) -> f32 {
    let a = d.x * d.x + d.y * d.y;
    let b = o.x * d.x + o.y * d.y;
    let t = if a == 0.0 {
        if c > 0.0 {
            f32::INFINITY
        } else {
            0.0
        }
    } else if c > 0.0 && b > 0.0 {
        f32::INFINITY
    } else {
        let delta = b * b - a * c;
        if delta < 0.0 {
            f32::INFINITY
        } else {
            let t = (-b - delta.sqrt()) / a;
            if t <= 0.0 {
                0.0
            } else {
                t
            }
        }
    };
    if t <= max {
        t
    } else {
        f32::INFINITY
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use parry2d::query::Ray;

    /// Every kernel gives parry2d's time of impact to the bit, for single rays and fans, from
    /// inside, outside, on the edges and along the axes.
    #[test]
    fn kernels_match_parry_bit_for_bit() {
        let shapes = [
            (
                SharedShape::cuboid(0.55, 0.025),
                Isometry2::translation(0.5, -0.025),
            ),
            (
                SharedShape::cuboid(0.025, 0.55),
                Isometry2::translation(1.025, 0.5),
            ),
            (
                SharedShape::cuboid(0.1, 0.04),
                Isometry2::new(Vector2::new(0.3, 0.6), 0.7),
            ),
            (
                SharedShape::cuboid(0.1, 0.04),
                Isometry2::new(Vector2::new(0.3, 0.6), -2.0),
            ),
            (SharedShape::ball(0.06), Isometry2::translation(0.7, 0.4)),
            (
                SharedShape::ball(0.06),
                Isometry2::new(Vector2::new(0.2, 0.3), 1.0),
            ),
        ];
        let mut rnd = crate::testing::uniform(0x9e37_79b9);
        let (mut checked, mut culled) = (0, 0);
        for (shape, iso) in &shapes {
            let p = Primitive::of(shape, iso).unwrap();
            let t = iso.translation.vector;
            for j in 0..4200 {
                let mut origin = Point2::new(1.2 * rnd() - 0.1, 1.2 * rnd() - 0.1);
                if let (true, Some(c)) = (j >= 4000, shape.as_cuboid()) {
                    // On a face or a corner of the box, exactly.
                    let h = c.half_extents;
                    let side = |v: f32| {
                        if v < 0.4 {
                            -1.0
                        } else if v < 0.8 {
                            1.0
                        } else {
                            0.0
                        }
                    };
                    origin = Point2::new(t.x + side(rnd()) * h.x, t.y + side(rnd()) * h.y);
                }
                let n = 64;
                let mut dx = Vec::with_capacity(n);
                let mut dy = Vec::with_capacity(n);
                // Every other origin casts a narrow fan, as the camera does (up to 1.5 rad
                // wide, sometimes along an axis exactly), so that boxes no ray heads towards
                // are met too.
                let (from, width) = (rnd() * std::f32::consts::TAU, 1.5 * rnd());
                let axis = (rnd() * 8.0) as usize;
                for k in 0..n {
                    let a = rnd() * std::f32::consts::TAU;
                    let (s, c) = match (j % 2, k) {
                        (0, 0) => (0.0, 1.0),
                        (0, 1) => (1.0, 0.0),
                        (0, 2) => (0.0, -1.0),
                        (0, 3) => (-1.0, -0.0),
                        (0, _) => a.sin_cos(),
                        _ if axis < 4 && k % 2 == 0 => {
                            [(0.0, 1.0), (-0.0, -1.0), (1.0, 0.0), (-1.0, 0.0)][axis]
                        }
                        _ => (from + width * k as f32 / n as f32).sin_cos(),
                    };
                    dx.push(c);
                    dy.push(s);
                }
                // A narrow fan in angular order has its edge rays as a cone.
                let cone = (j % 2 == 1 && axis >= 4).then(|| FanCone {
                    right: Vector2::new(dx[0], dy[0]),
                    left: Vector2::new(dx[n - 1], dy[n - 1]),
                });
                if let (Some(c), FromOrigin::Aabb { o, half }) = (cone, p.from(origin)) {
                    culled += usize::from(c.passes_box(o, half));
                }
                for max in [0.05f32, 4.0] {
                    let mut fan = vec![0.0; n];
                    let heading = FanHeading::of(&dx, &dy);
                    let entered = p.cast_fan(origin, &dx, &dy, heading, cone, max, &mut fan);
                    assert_eq!(entered, !fan.iter().all(|&t| t > max), "entered");
                    for k in 0..n {
                        let dir = Vector2::new(dx[k], dy[k]);
                        let want = shape.cast_ray(iso, &Ray::new(origin, dir), max, true);
                        let one = p.cast(origin, dir, max);
                        assert_eq!(
                            one.map(f32::to_bits),
                            want.map(f32::to_bits),
                            "{p:?} {origin} {dir} {max}"
                        );
                        let fan_hit = (fan[k] <= max).then_some(fan[k]);
                        assert_eq!(fan_hit.map(f32::to_bits), want.map(f32::to_bits));
                        checked += usize::from(want.is_some());
                    }
                }
            }
        }
        assert!(checked > 100_000, "too few hits checked: {checked}");
        assert!(culled > 500, "too few boxes passed by a cone: {culled}");
    }

    /// Fans whose edge ray grazes a corner of a box, from either side and by angles down to
    /// nothing, each ray cast as parry2d casts it: the cone skips the box only where every ray
    /// misses it, and it does skip it when the fan passes it by clearly.
    #[test]
    fn fans_grazing_a_corner_hit_what_parry_hits() {
        let (shape, iso) = (
            SharedShape::cuboid(0.025, 0.55),
            Isometry2::translation(1.025, 0.5),
        );
        let p = Primitive::of(&shape, &iso).unwrap();
        let h = shape.as_cuboid().unwrap().half_extents;
        let mut rnd = crate::testing::uniform(0x51_7cc1);
        let (mut culled, mut hits) = (0, 0);
        for _ in 0..3000 {
            let origin = Point2::new(0.02 + 0.96 * rnd(), 0.02 + 0.96 * rnd());
            let corner = iso.translation.vector
                + Vector2::new(h.x * (2.0 * (rnd() < 0.5) as u8 as f32 - 1.0), h.y)
                    .component_mul(&Vector2::new(1.0, 2.0 * (rnd() < 0.5) as u8 as f32 - 1.0));
            let to = corner - origin.coords;
            let at = to.y.atan2(to.x);
            for delta in [
                -1e-2f32, -2e-3, -1e-3, -2e-4, -1e-6, 0.0, 1e-6, 2e-4, 1e-3, 2e-3, 1e-2,
            ] {
                let n = 16;
                let width = 0.3 * rnd();
                // The corner on the fan's right edge (the fan turning away from it
                // counter-clockwise) or on its left edge, `delta` outside the fan.
                let right_edge = rnd() < 0.5;
                let from = if right_edge {
                    at - delta
                } else {
                    at + delta - width
                };
                let (dx, dy): (Vec<f32>, Vec<f32>) = (0..n)
                    .map(|k| (from + width * k as f32 / (n - 1) as f32).sin_cos())
                    .map(|(s, c)| (c, s))
                    .unzip();
                let cone = FanCone {
                    right: Vector2::new(dx[0], dy[0]),
                    left: Vector2::new(dx[n - 1], dy[n - 1]),
                };
                if let FromOrigin::Aabb { o, half } = p.from(origin) {
                    culled += usize::from(cone.passes_box(o, half));
                }
                let mut fan = vec![0.0; n];
                let heading = FanHeading::of(&dx, &dy);
                let entered = p.cast_fan(origin, &dx, &dy, heading, Some(cone), 4.0, &mut fan);
                assert_eq!(entered, !fan.iter().all(|&t| t > 4.0), "entered");
                for k in 0..n {
                    let dir = Vector2::new(dx[k], dy[k]);
                    let want = shape.cast_ray(&iso, &Ray::new(origin, dir), 4.0, true);
                    let got = (fan[k] <= 4.0).then_some(fan[k]);
                    assert_eq!(
                        got.map(f32::to_bits),
                        want.map(f32::to_bits),
                        "{origin} {dir} delta {delta}"
                    );
                    hits += usize::from(want.is_some());
                }
            }
        }
        assert!(
            culled > 1000 && hits > 50_000,
            "culled {culled}, hits {hits}"
        );
    }
}
