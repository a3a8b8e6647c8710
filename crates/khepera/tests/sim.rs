//! Simulator tests: kinematics, sensors against analytic values, camera geometry and
//! occlusion, collisions, determinism, and the arena invariant.

use std::f32::consts::{FRAC_PI_2, PI};

use khepera::ir::IR_POSES;
use khepera::world::{WorldSpec, OBSTACLES};
use khepera::{Outcome, Pose, Sim, SimParams};
use nalgebra::Point2;
use proptest::prelude::*;

fn quiet() -> SimParams {
    let mut p = SimParams::default();
    p.ir.noise = 0.0;
    p
}

fn sim_at(pose: Pose) -> Sim {
    let mut s = Sim::new(WorldSpec::fig4(), quiet());
    s.reset(1);
    s.set_pose(pose);
    s.set_light([0.5, 0.85]);
    s
}

#[test]
fn straight_driving() {
    let mut s = sim_at(Pose {
        x: 0.2,
        y: 0.5,
        theta: 0.0,
    });
    for _ in 0..10 {
        s.step(1.0, 1.0);
    }
    let p = s.pose();
    // 10 steps of 0.1 s at 0.15 m/s.
    assert!(
        (p.x - 0.35).abs() < 1e-4 && (p.y - 0.5).abs() < 1e-5,
        "{p:?}"
    );
}

#[test]
fn turning_in_place() {
    let mut s = sim_at(Pose {
        x: 0.5,
        y: 0.5,
        theta: 0.0,
    });
    s.step(-0.5, 0.5);
    let p = s.pose();
    let w = 2.0 * 0.5 * 0.15 / 0.052;
    assert!((p.x - 0.5).abs() < 1e-6 && (p.y - 0.5).abs() < 1e-6);
    assert!((p.theta - w * 0.1).abs() < 1e-5, "{p:?}");
}

#[test]
fn arc_radius_against_kinematics() {
    let (l, r) = (0.5f32, 1.0f32);
    let mut s = sim_at(Pose {
        x: 0.5,
        y: 0.3,
        theta: 0.0,
    });
    let (vl, vr) = (l * 0.15, r * 0.15);
    let radius = 0.052 / 2.0 * (vr + vl) / (vr - vl);
    let mut max_dev = 0.0f32;
    for _ in 0..20 {
        s.step(l, r);
        let p = s.pose();
        // The centre of the arc is at (0.5, 0.3 + R).
        let d = ((p.x - 0.5).powi(2) + (p.y - 0.3 - radius).powi(2)).sqrt();
        max_dev = max_dev.max((d - radius).abs());
    }
    assert!(max_dev < 1e-4, "deviation {max_dev} from R = {radius}");
}

#[test]
fn ir_matches_analytic_distance() {
    let params = quiet().ir;
    for gap in [0.005f32, 0.02, 0.04] {
        // Facing the east wall (x = 1): ds2 and ds3 sit 0.027 m ahead of the centre.
        let mut s = sim_at(Pose {
            x: 1.0 - 0.027 - gap,
            y: 0.5,
            theta: 0.0,
        });
        let ir = s.read_ir();
        for i in [2, 3] {
            let d = ir[i].distance.expect("wall in range");
            assert!((d - gap).abs() < 1e-5, "ds{i}: {d} vs {gap}");
            let expect = 1023.0 * (1.0 - gap / 0.05);
            assert!(
                (ir[i].raw - expect).abs() < 0.05,
                "ds{i}: {} vs {expect}",
                ir[i].raw
            );
        }
        // The rear sensors see nothing.
        assert_eq!(ir[6].distance, None);
        assert_eq!(ir[6].raw, 0.0);
    }
    // The 45-degree sensor: distance along its ray to the wall.
    let mut s = sim_at(Pose {
        x: 0.95,
        y: 0.5,
        theta: 0.0,
    });
    let (sx, _, deg) = IR_POSES[1];
    let expect = (1.0 - 0.95 - sx) / deg.to_radians().cos();
    let d = s.read_ir()[1].distance.unwrap();
    assert!((d - expect).abs() < 1e-4, "{d} vs {expect}");
    assert_eq!(params.response(None), 0.0);
}

/// Column centroid of the light's core colour in the image, if visible.
fn light_column(s: &mut Sim) -> Option<f32> {
    let cam = s.params().camera.clone();
    let mut img = vec![0u8; cam.width * cam.height * 3];
    s.render(&mut img);
    let lc = s.world().light.colour;
    let (mut sum, mut n) = (0.0, 0);
    for y in 0..cam.height {
        for x in 0..cam.width {
            let i = (y * cam.width + x) * 3;
            if img[i..i + 3] == lc {
                sum += x as f32 + 0.5;
                n += 1;
            }
        }
    }
    (n > 0).then(|| sum / n as f32)
}

#[test]
fn light_centred_when_faced_and_sideways_when_turned() {
    let light = [0.5, 0.85];
    let mut s = sim_at(Pose {
        x: 0.5,
        y: 0.2,
        theta: FRAC_PI_2,
    });
    s.set_light(light);
    let c = light_column(&mut s).expect("light visible");
    assert!((c - 40.0).abs() < 0.6, "centred: {c}");
    // Turn left by 20 degrees: the light moves to the right half of the image.
    s.set_pose(Pose {
        x: 0.5,
        y: 0.2,
        theta: FRAC_PI_2 + 20f32.to_radians(),
    });
    let right = light_column(&mut s).expect("visible");
    let expect = s.camera().column_of_bearing(-20f32.to_radians()).unwrap();
    assert!(
        right > 45.0 && (right - expect).abs() < 1.0,
        "{right} vs {expect}"
    );
    s.set_pose(Pose {
        x: 0.5,
        y: 0.2,
        theta: FRAC_PI_2 - 20f32.to_radians(),
    });
    assert!(light_column(&mut s).unwrap() < 35.0);
    // Behind the robot: not visible.
    s.set_pose(Pose {
        x: 0.5,
        y: 0.2,
        theta: -FRAC_PI_2,
    });
    assert_eq!(light_column(&mut s), None);
}

#[test]
fn light_grows_as_the_robot_approaches() {
    let count = |s: &mut Sim| {
        let mut img = vec![0u8; 80 * 60 * 3];
        s.render(&mut img);
        let lc = s.world().light.colour;
        img.chunks_exact(3).filter(|p| *p == lc).count()
    };
    let mut far = sim_at(Pose {
        x: 0.5,
        y: 0.1,
        theta: FRAC_PI_2,
    });
    let mut near = sim_at(Pose {
        x: 0.5,
        y: 0.6,
        theta: FRAC_PI_2,
    });
    assert!(count(&mut near) > 4 * count(&mut far).max(1));
}

#[test]
fn obstacles_occlude_the_light_and_show_their_colour() {
    let world = WorldSpec::from_toml(OBSTACLES).unwrap();
    let mut s = Sim::new(world, quiet());
    // The red cylinder at (0.2, 0.6) lies between (0.2, 0.3) and a light at (0.2, 0.85).
    s.set_light([0.2, 0.85]);
    s.set_pose(Pose {
        x: 0.2,
        y: 0.3,
        theta: FRAC_PI_2,
    });
    assert_eq!(light_column(&mut s), None, "the cylinder hides the light");
    let mut img = vec![0u8; 80 * 60 * 3];
    s.render(&mut img);
    let centre = &img[(32 * 80 + 40) * 3..(32 * 80 + 40) * 3 + 3];
    assert!(
        centre[0] > 100 && centre[1] < 60,
        "red obstacle in view: {centre:?}"
    );
    // A light off to the right has a clear line of sight past the cylinder and the box.
    s.set_light([0.45, 0.85]);
    s.set_pose(Pose {
        x: 0.2,
        y: 0.3,
        theta: 0.55f32.atan2(0.25),
    });
    let c = light_column(&mut s).expect("visible past the obstacles");
    assert!((c - 40.0).abs() < 1.0, "{c}");
}

#[test]
fn no_tunnelling_at_extreme_speed() {
    let mut p = quiet();
    p.robot.max_wheel_speed = 50.0; // 5 m per step
    let mut s = Sim::new(WorldSpec::fig4(), p);
    s.reset(3);
    s.set_pose(Pose {
        x: 0.5,
        y: 0.5,
        theta: 0.3,
    });
    for k in 0..200 {
        let r = s.step(1.0, if k % 7 == 0 { -1.0 } else { 1.0 });
        let q = s.pose();
        assert!(
            q.x > 0.028 && q.x < 0.972 && q.y > 0.028 && q.y < 0.972,
            "{q:?}"
        );
        if r.outcome != Outcome::Running {
            s.reset(k);
        }
    }
    assert!(s.collisions() > 0 || s.steps() < 200);
}

#[test]
fn same_seed_same_episode() {
    let run = |seed| {
        let mut s = Sim::new(WorldSpec::fig4(), SimParams::default());
        s.reset(seed);
        let mut log = Vec::new();
        let mut img = vec![0u8; 80 * 60 * 3];
        for k in 0..100 {
            let ir = s.read_ir();
            s.render(&mut img);
            let r = s.step((k as f32 * 0.1).sin(), 0.8);
            log.push((
                ir.map(|i| i.raw.to_bits()),
                img.iter().map(|&b| b as u64).sum::<u64>(),
                r.reward.to_bits(),
                s.pose(),
            ));
        }
        (s.light(), log)
    };
    assert_eq!(run(5), run(5));
    assert_ne!(run(5).0, run(6).0);
}

#[test]
fn reaching_the_light_succeeds_with_the_reward() {
    let mut s = sim_at(Pose {
        x: 0.5,
        y: 0.6,
        theta: FRAC_PI_2,
    });
    let mut last = None;
    for _ in 0..100 {
        let r = s.step(1.0, 1.0);
        if r.outcome != Outcome::Running {
            last = Some(r);
            break;
        }
    }
    let r = last.expect("episode ended");
    assert_eq!(r.outcome, Outcome::Success);
    assert_eq!(r.reward, 100.0);
    assert!(s.distance_to_light() <= 0.08);
    // Further steps do nothing.
    let p = s.pose();
    assert_eq!(s.step(1.0, 1.0).reward, 0.0);
    assert_eq!(s.pose(), p);
}

#[test]
fn timeout_and_bad_commands() {
    let mut p = quiet();
    p.episode.max_steps = 5;
    let mut s = Sim::new(WorldSpec::fig4(), p);
    s.reset(0);
    let r = s.step(f32::NAN, f32::INFINITY);
    assert_eq!(r.sanitised_commands, 2);
    for _ in 0..4 {
        s.step(0.0, 0.0);
    }
    assert_eq!(s.outcome(), Outcome::Timeout);
    assert!(s.pose().x.is_finite());
}

#[test]
fn bearing_sign_convention() {
    let s = sim_at(Pose {
        x: 0.5,
        y: 0.5,
        theta: 0.0,
    });
    // Light at (0.5, 0.85) is 90 degrees to the left.
    assert!((s.bearing_to_light() - FRAC_PI_2).abs() < 1e-5);
    let s = sim_at(Pose {
        x: 0.5,
        y: 0.5,
        theta: PI,
    });
    assert!((s.bearing_to_light() + FRAC_PI_2).abs() < 1e-5);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    #[test]
    fn the_robot_never_leaves_the_arena_nor_enters_an_obstacle(
        seed in any::<u64>(),
        obstacles in any::<bool>(),
        commands in proptest::collection::vec((-1.5f32..1.5, -1.5f32..1.5), 1..300),
        speed in 0.05f32..3.0,
    ) {
        let world = if obstacles { WorldSpec::from_toml(OBSTACLES).unwrap() } else { WorldSpec::fig4() };
        let mut p = SimParams::default();
        p.robot.max_wheel_speed = speed;
        p.episode.max_steps = 10_000;
        p.episode.success_radius = 0.0;
        let mut s = Sim::new(world, p);
        s.reset(seed);
        let r = s.params().robot.body_radius;
        for (l, rr) in commands {
            let before = s.pose();
            let res = s.step(l, rr);
            let q = s.pose();
            prop_assert!(q.x >= r && q.x <= 1.0 - r && q.y >= r && q.y <= 1.0 - r, "{:?}", q);
            let c = s.scene().clearance(Point2::new(q.x, q.y), r);
            prop_assert!(c >= 0.0, "clearance {} at {:?} from {:?} ({:?}), clearance before {}", c, q, before, res, s.scene().clearance(Point2::new(before.x, before.y), r));
        }
    }

    /// The camera's fan of rays hits what parry2d's own ray casts hit, to the bit, from
    /// anywhere (inside solids, against their faces, outside the arena).
    #[test]
    fn the_fan_hits_what_parry_hits(
        obstacles in any::<bool>(),
        x in -0.2f32..1.2,
        y in -0.2f32..1.2,
        theta in -4.0f32..4.0,
    ) {
        use parry2d::query::Ray;
        let world = if obstacles { WorldSpec::from_toml(OBSTACLES).unwrap() } else { WorldSpec::fig4() };
        let scene = Sim::new(world, quiet()).scene().clone();
        let o = Point2::new(x, y);
        let n = 720;
        let (dx, dy): (Vec<f32>, Vec<f32>) = (0..n)
            .map(|k| (theta + k as f32 * std::f32::consts::TAU / n as f32).sin_cos())
            .map(|(s, c)| (c, s))
            .unzip();
        let (mut fan, mut entered) = (Vec::new(), Vec::new());
        scene.cast_fan(o, &dx, &dy, None, 4.0, &mut fan, &mut entered);
        for (i, solid) in scene.solids().iter().enumerate() {
            prop_assert_eq!(entered[i], fan[i * n..(i + 1) * n].iter().any(|&t| t <= 4.0), "solid {} entered", i);
            for k in 0..n {
                let ray = Ray::new(o, nalgebra::Vector2::new(dx[k], dy[k]));
                let want = solid.shape.cast_ray(&solid.iso, &ray, 4.0, true);
                let got = fan[i * n + k];
                prop_assert_eq!((got <= 4.0).then_some(got.to_bits()), want.map(f32::to_bits), "solid {} ray {}", i, k);
            }
        }
    }
}

/// The case the property test found on a fresh machine: the shape cast left the robot 22 um
/// inside the east wall.
#[test]
fn regression_no_overlap_after_sliding_along_a_wall() {
    let mut p = SimParams::default();
    p.robot.max_wheel_speed = 3.0;
    p.episode.max_steps = 10_000;
    p.episode.success_radius = 0.0;
    let mut s = Sim::new(WorldSpec::fig4(), p);
    s.reset(15263513403227008170);
    let r = s.params().robot.body_radius;
    for k in 0..400 {
        let t = k as f32 * 0.37;
        s.step(0.66 + 0.3 * t.sin(), 0.86 - 0.3 * (1.3 * t).cos());
        let q = s.pose();
        assert!(
            q.x >= r && q.x <= 1.0 - r && q.y >= r && q.y <= 1.0 - r,
            "step {k}: {q:?}"
        );
        assert!(s.scene().clearance(Point2::new(q.x, q.y), r) >= 0.0);
    }
}

/// Renders the view of `s` into `img` with the renderer chosen for this machine's CPU and
/// into `reference` with `baseline`'s baseline one, checks that they agree, and folds the
/// image into the FNV-1a `hash`.
fn hash_view(
    s: &mut Sim,
    baseline: &mut khepera::camera::Camera,
    img: &mut [u8],
    reference: &mut [u8],
    hash: &mut u64,
) {
    s.render(img);
    baseline.render_baseline(s.scene(), s.world(), &s.pose(), s.light(), reference);
    let (w, h) = (s.params().camera.width, s.params().camera.height);
    assert!(
        img == reference,
        "{w}x{h}: dispatched and baseline renderers differ"
    );
    for &b in img.iter() {
        *hash = (*hash ^ b as u64).wrapping_mul(0x100_0000_01b3);
    }
}

/// FNV-1a over the images of a grid of poses and lights in both built-in worlds. The renderer's
/// optimisations must leave every pixel as it was: this hash was taken from the plain renderer
/// (before the vectorised floor and the skipped hidden pixels); change it only together with a
/// deliberate change of what the camera sees. The renderer chosen for this machine's CPU and
/// the baseline one give the same pixels.
#[test]
fn camera_images_are_pixel_stable() {
    let mut hash = 0xcbf2_9ce4_8422_2325u64;
    for world in [WorldSpec::fig4(), WorldSpec::from_toml(OBSTACLES).unwrap()] {
        let mut s = Sim::new(world, quiet());
        s.reset(1);
        let cam = s.params().camera.clone();
        let mut img = vec![0u8; cam.width * cam.height * 3];
        let mut baseline = s.camera().clone();
        let mut reference = img.clone();
        for (k, light) in [[0.5, 0.85], [0.15, 0.2], [0.9, 0.6]]
            .into_iter()
            .enumerate()
        {
            s.set_light(light);
            for i in 0..7 {
                for j in 0..7 {
                    for a in 0..8 {
                        s.set_pose(Pose {
                            x: 0.04 + 0.153 * i as f32,
                            y: 0.04 + 0.153 * j as f32,
                            theta: a as f32 * 0.785 + 0.1 * k as f32,
                        });
                        hash_view(&mut s, &mut baseline, &mut img, &mut reference, &mut hash);
                    }
                }
            }
        }
    }
    assert_eq!(hash, GOLDEN, "images changed: {hash:#x}");
}

/// Taken again when the fan's directions became the exact angles rounded once
/// (`camera::fan_directions`): 3 pixels of the 11,289,600 hashed changed, by one unit of one
/// channel each. Before it, 0xb587_8065_2b82_6941.
const GOLDEN: u64 = 0xb438_056a_eb52_c278;

/// The same for cameras of other sizes, in both built-in worlds over a coarser grid, the
/// baseline renderer included: Enki's 50x1 line camera and widths that are not a multiple of
/// eight (the renderer's vector passes over columns pad or end in a remainder). Hashes taken
/// at 8542b58, before the pass over the solids that finds each column's single solid; 37x23's
/// again when the fan's directions became the exact angles rounded once (2 of its 510,600
/// pixels changed, by one unit of one channel; before, 0x075b_7c28_3dfc_03ea).
#[test]
fn camera_images_of_other_sizes_are_pixel_stable() {
    let mut changed = Vec::new();
    for ((width, height), golden) in [
        ((50, 1), 0xcb18_eea5_cdcb_65d5u64),
        ((37, 23), 0x2f70_db60_aa91_e332),
        ((8, 6), 0x0d60_81b3_2eb3_8ab0),
        ((129, 3), 0xe14a_a8fd_0363_8aaa),
    ] {
        let mut hash = 0xcbf2_9ce4_8422_2325u64;
        for world in [WorldSpec::fig4(), WorldSpec::from_toml(OBSTACLES).unwrap()] {
            let mut p = quiet();
            p.camera.width = width;
            p.camera.height = height;
            let mut s = Sim::new(world, p);
            s.reset(1);
            let mut img = vec![0u8; width * height * 3];
            let mut baseline = s.camera().clone();
            let mut reference = img.clone();
            for light in [[0.5, 0.85], [0.15, 0.2]] {
                s.set_light(light);
                for i in 0..5 {
                    for j in 0..5 {
                        for a in 0..6 {
                            s.set_pose(Pose {
                                x: 0.05 + 0.21 * i as f32,
                                y: 0.05 + 0.21 * j as f32,
                                theta: a as f32 * 1.047 + 0.2,
                            });
                            hash_view(&mut s, &mut baseline, &mut img, &mut reference, &mut hash);
                        }
                    }
                }
            }
        }
        if hash != golden {
            changed.push(format!("{width}x{height}: {hash:#x}"));
        }
    }
    assert!(changed.is_empty(), "images changed: {}", changed.join(", "));
}
