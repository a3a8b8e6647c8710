//! The camera's tests: exactness against the plain renderer, the golden image, the kernels.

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
