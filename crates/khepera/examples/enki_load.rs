//! Steps per second of a full simulator step under Enki's sensor load (8 IR sensors and a
//! 50 x 1 camera, kinematics and collisions), in the Fig. 4 arena, for `tests/bench-enki.sh`:
//! the loop of `benches/sim_step.rs`'s `full_step_enki_load_50x1`, timed by wall clock so that
//! it runs beside Enki's harness on equal terms.
//!
//! `cargo run --release -p khepera --example enki_load -- [seconds] [width height] [seek]`
//!
//! A first argument `@N` runs exactly `N` steps instead (in thousands rounded up), so that
//! instruction counts (`valgrind --tool=callgrind`) compare equal work.
//!
//! With `seek`, the robot steers towards the light as in `benches/sim_step.rs`'s
//! `full_step_60x80_seek` (the same controllers, `benches/common/controllers.rs`), so that the
//! camera sees what it sees in training (the light growing to a large glow) instead of walls.

use std::hint::black_box;
use std::time::{Duration, Instant};

use khepera::{Outcome, Sim, SimParams, WorldSpec};

#[path = "../benches/common/controllers.rs"]
mod controllers;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (seconds, max_steps): (f64, u64) = match args.first() {
        Some(s) if s.starts_with('@') => (f64::INFINITY, s[1..].parse().expect("steps")),
        s => (s.map_or(2.0, |s| s.parse().expect("seconds")), u64::MAX),
    };
    let width: usize = args.get(1).map_or(50, |s| s.parse().expect("width"));
    let height: usize = args.get(2).map_or(1, |s| s.parse().expect("height"));
    let (seek, drive): (bool, controllers::Drive) = match args.get(3).map(String::as_str) {
        None => (false, controllers::wall_follow),
        Some("seek") => (true, controllers::seek),
        Some(other) => panic!("unknown controller {other:?} (only `seek`)"),
    };
    let mut params = SimParams {
        record_trajectory: false,
        ..SimParams::default()
    };
    params.camera.width = width;
    params.camera.height = height;
    let mut sim = Sim::new(WorldSpec::fig4(), params);
    let mut img = vec![0u8; width * height * 3];
    let (mut steps, mut episodes) = (0u64, 0u64);
    let start = Instant::now();
    let budget = Duration::try_from_secs_f64(seconds).unwrap_or(Duration::MAX);
    while start.elapsed() < budget && steps < max_steps {
        for _ in 0..1000 {
            let ir = sim.read_ir();
            sim.render(&mut img);
            let (l, r) = drive(&sim, &ir);
            if sim.step(l, r).outcome != Outcome::Running {
                episodes += 1;
                sim.reset(episodes);
            }
            black_box(&img);
        }
        steps += 1000;
    }
    let elapsed = start.elapsed().as_secs_f64();
    println!(
        "ours {width}x{height}{}: {:.0} steps/s ({steps} steps in {elapsed:.2} s)",
        if seek { " seek" } else { "" },
        steps as f64 / elapsed
    );
}
