//! # khepera: the simulated world of the light-seeking task
//!
//! The world of Handa et al. (2001), section 3.1 and Fig. 4, as a pure, deterministic library
//! on parry2d and nalgebra (no ROS): a walled arena described in a TOML file, a light placed
//! at random in a region, a Khepera I robot with differential drive, eight IR sensors and a
//! colour camera. The same seed gives the same episode.
//!
//! | concept | module |
//! |---|---|
//! | world files (arena, obstacles, light and start regions) | [`world`] |
//! | parry2d geometry: ray casts, swept collisions (sampled and bisected) | [`scene`] |
//! | analytic ray kernels for boxes and discs, bit-identical to parry2d's casts | [`ray`] |
//! | body and differential-drive kinematics | [`robot`] |
//! | eight IR sensors, Webots response | [`ir`] |
//! | colour camera (ray caster with occlusion, light blob) | [`camera`] |
//! | image rows as `u32` pixels, packed to rgb8 (portable and AVX2) | `pixels` |
//! | episodes, rewards, ground truth | [`sim`] |
//! | PNG rendering of worlds and trajectories (feature `render`, on by default) | `render` |
//!
//! ```
//! use khepera::{Sim, SimParams, WorldSpec};
//! let mut sim = Sim::new(WorldSpec::fig4(), SimParams::default());
//! sim.reset(42);
//! let ir = sim.read_ir();
//! let mut image = vec![0u8; 80 * 60 * 3];
//! sim.render(&mut image);
//! let r = sim.step(1.0, 1.0);
//! assert_eq!(ir.len(), 8);
//! assert_eq!(r.outcome, khepera::Outcome::Running);
//! ```
#![warn(missing_docs)]

pub mod camera;
pub mod ir;
mod pixels;
pub mod ray;
#[cfg(feature = "render")]
pub mod render;
pub mod robot;
pub mod scene;
pub mod sim;
pub mod world;

pub use ir::{reading_of_range, IrParams, IrReading, IR_COUNT};
pub use robot::Pose;
pub use sim::{EpisodeParams, Outcome, Run, Sim, SimParams, StepResult};
pub use world::WorldSpec;

/// Helpers of the unit tests.
#[cfg(test)]
mod testing {
    /// A xorshift32 stream of uniform numbers in [0, 1] from `seed` (non-zero): cheap,
    /// reproducible test inputs.
    pub fn uniform(seed: u32) -> impl FnMut() -> f32 {
        let mut z = seed;
        move || {
            z ^= z << 13;
            z ^= z >> 17;
            z ^= z << 5;
            z as f32 / u32::MAX as f32
        }
    }
}
