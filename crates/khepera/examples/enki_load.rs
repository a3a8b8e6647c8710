//! Steps per second of a full simulator step under Enki's sensor load (8 IR sensors and a
//! 50 x 1 camera, kinematics and collisions), in the Fig. 4 arena, for `tests/bench-enki.sh`:
//! the loop of `benches/sim_step.rs`'s `full_step_enki_load_50x1`, timed by wall clock so that
//! it runs beside Enki's harness on equal terms.
//!
//! `cargo run --release -p khepera --example enki_load -- [seconds] [width height]`

use std::hint::black_box;
use std::time::{Duration, Instant};

use khepera::{Outcome, Sim, SimParams, WorldSpec};

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let seconds: f64 = args.first().map_or(2.0, |s| s.parse().expect("seconds"));
    let width: usize = args.get(1).map_or(50, |s| s.parse().expect("width"));
    let height: usize = args.get(2).map_or(1, |s| s.parse().expect("height"));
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
    let budget = Duration::from_secs_f64(seconds);
    while start.elapsed() < budget {
        for _ in 0..1000 {
            let ir = sim.read_ir();
            sim.render(&mut img);
            let turn = if ir[2].raw > 300.0 { -1.0 } else { 0.6 };
            if sim.step(1.0, turn).outcome != Outcome::Running {
                episodes += 1;
                sim.reset(episodes);
            }
            black_box(&img);
        }
        steps += 1000;
    }
    let elapsed = start.elapsed().as_secs_f64();
    println!(
        "ours {width}x{height}: {:.0} steps/s ({steps} steps in {elapsed:.2} s)",
        steps as f64 / elapsed
    );
}
