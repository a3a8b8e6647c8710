//! The controllers that drive the simulator's benchmarks, included by path in
//! `benches/sim_step.rs` and in the `enki_load` example, so that both time the same steps.

use khepera::{IrReading, Sim};

/// A controller: the wheel commands (left, right) for the IR readings of `sim`'s robot.
pub type Drive = fn(&Sim, &[IrReading]) -> (f32, f32);

/// Forward, turning away when the front IR sensor reads high (`tests/bench-enki.sh`'s Enki
/// harness drives its robot the same way).
pub fn wall_follow(_sim: &Sim, ir: &[IrReading]) -> (f32, f32) {
    (1.0, if ir[2].raw > 300.0 { -1.0 } else { 0.6 })
}

/// Seeking the light as a trained learner does (steering towards the light's bearing, with a
/// wobble, turning on the spot when blocked), so that the camera sees what it sees in
/// training: walls up close at the start, the light growing to a large glow at the end.
pub fn seek(sim: &Sim, ir: &[IrReading]) -> (f32, f32) {
    let wobble = 0.4 * ((sim.steps() as f32) * 0.7).sin();
    let b = (sim.bearing_to_light() + wobble).clamp(-1.0, 1.0);
    let blocked = ir[2].raw.max(ir[3].raw) > 500.0;
    let (l, r) = if blocked {
        (-0.5, 0.5)
    } else {
        (1.0 - b, 1.0 + b)
    };
    (l.min(1.0), r.min(1.0))
}
