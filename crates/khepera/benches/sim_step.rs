//! One full simulator step (kinematics + collisions + 8 IR + camera) under a wall-following
//! and a light-seeking controller, the camera and the IR
//! alone, Enki's sensor load (8 IR + a 50 x 1 camera), and the ray-cast rate against the same
//! scene through parry2d and through our kernels, all in one run so that ratios are meaningful. Throughput in
//! steps/s (rays/s for the bare rays).

use std::f32::consts::TAU;
use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use khepera::{Outcome, Sim, SimParams, WorldSpec};
use nalgebra::{Point2, Vector2};
use parry2d::query::Ray;

#[path = "common/controllers.rs"]
mod controllers;

/// One full step (IR, camera, motion) driven by `drive`, resetting with the next seed when the
/// episode ends.
fn step_with(sim: &mut Sim, img: &mut [u8], k: &mut u64, drive: controllers::Drive) {
    let ir = sim.read_ir();
    sim.render(img);
    let (l, r) = drive(sim, &ir);
    if sim.step(l, r).outcome != Outcome::Running {
        *k += 1;
        sim.reset(*k);
    }
}

/// A full step under the wall-following controller.
fn full_step(sim: &mut Sim, img: &mut [u8], k: &mut u64) {
    step_with(sim, img, k, controllers::wall_follow);
}

/// A full step under the light-seeking controller, whose frames look like training's.
fn seek_step(sim: &mut Sim, img: &mut [u8], k: &mut u64) {
    step_with(sim, img, k, controllers::seek);
}

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("sim");
    g.throughput(Throughput::Elements(1));
    for (name, world) in [
        ("fig4", WorldSpec::fig4()),
        ("obstacles", WorldSpec::named_or_file("obstacles").unwrap()),
    ] {
        let params = SimParams {
            record_trajectory: false,
            ..SimParams::default()
        };
        let mut sim = Sim::new(world.clone(), params.clone());
        let mut img = vec![0u8; 80 * 60 * 3];
        let mut k = 0;
        g.bench_function(format!("full_step_60x80/{name}"), |b| {
            b.iter(|| full_step(&mut sim, &mut img, &mut k))
        });
        let mut seek = sim.clone();
        g.bench_function(format!("full_step_60x80_seek/{name}"), |b| {
            b.iter(|| seek_step(&mut seek, &mut img, &mut k))
        });
        // The camera alone at a fixed pose: 0.55 m from the light, facing it.
        let mut cam_sim = sim.clone();
        cam_sim.set_light([0.5, 0.75]);
        cam_sim.set_pose(khepera::Pose {
            x: 0.5,
            y: 0.2,
            theta: std::f32::consts::FRAC_PI_2,
        });
        g.bench_function(format!("camera_60x80/{name}"), |b| {
            b.iter(|| cam_sim.render(black_box(&mut img)))
        });
        // The camera over poses spread through the arena, as in training (near walls too).
        let poses: Vec<khepera::Pose> = (0..97u32)
            .map(|k| khepera::Pose {
                x: 0.03 + 0.94 * ((k * 37 % 97) as f32 / 96.0),
                y: 0.03 + 0.94 * ((k * 61 % 97) as f32 / 96.0),
                theta: k as f32 * 2.4,
            })
            .collect();
        let mut next = 0;
        g.bench_function(format!("camera_60x80_spread/{name}"), |b| {
            b.iter(|| {
                next = (next + 1) % poses.len();
                cam_sim.set_pose(poses[next]);
                cam_sim.render(black_box(&mut img))
            })
        });
        g.bench_function(format!("ir_8/{name}"), |b| {
            b.iter(|| black_box(sim.read_ir()))
        });
        g.bench_function(format!("motion/{name}"), |b| {
            b.iter(|| {
                if sim.step(1.0, 0.7).outcome != Outcome::Running {
                    k += 1;
                    sim.reset(k);
                }
            })
        });
        let mut enki = params.clone();
        enki.camera.width = 50;
        enki.camera.height = 1;
        let mut sim1d = Sim::new(world, enki);
        let mut img1d = vec![0u8; 50 * 3];
        g.bench_function(format!("full_step_enki_load_50x1/{name}"), |b| {
            b.iter(|| full_step(&mut sim1d, &mut img1d, &mut k))
        });
    }
    // One ray against the fig4 scene (nearest hit over all solids): through parry2d's own ray
    // casts, and through the analytic kernels the sensors use.
    let sim = Sim::new(WorldSpec::fig4(), SimParams::default());
    let scene = sim.scene().clone();
    let mut a = 0.0f32;
    g.bench_function("bare_ray_fig4", |b| {
        b.iter(|| {
            a = (a + 0.618) % TAU;
            let ray = Ray::new(Point2::new(0.4, 0.3), Vector2::new(a.cos(), a.sin()));
            let mut limit = 3.0;
            let mut best = None;
            for (i, s) in scene.solids().iter().enumerate() {
                if let Some(t) = s.shape.cast_ray(&s.iso, &ray, limit, true) {
                    best = Some((t, i));
                    limit = t;
                }
            }
            black_box(best)
        })
    });
    g.bench_function("kernel_ray_fig4", |b| {
        b.iter(|| {
            a = (a + 0.618) % TAU;
            black_box(scene.cast_ray(Point2::new(0.4, 0.3), Vector2::new(a.cos(), a.sin()), 3.0))
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
