//! Writes a few camera views and a top-down rendering of a world to PNG files:
//! `cargo run -p khepera --example views -- [WORLD] [OUT_DIR]` (WORLD: fig4, obstacles or a file).

use std::f32::consts::FRAC_PI_2;
use std::path::PathBuf;

use khepera::render::{draw_trajectories, save_camera_png, Panel, Run};
use khepera::{Pose, Sim, SimParams, WorldSpec};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let world = WorldSpec::named_or_file(&args.next().unwrap_or_else(|| "fig4".into()))?;
    let out = PathBuf::from(args.next().unwrap_or_else(|| "views".into()));
    std::fs::create_dir_all(&out)?;
    let mut sim = Sim::new(world.clone(), SimParams::default());
    sim.set_light([0.5, 0.85]);
    let (w, h) = (sim.params().camera.width, sim.params().camera.height);
    let mut img = vec![0u8; w * h * 3];
    let mut runs = Vec::new();
    for (k, (x, y, th)) in [
        (0.5, 0.1, FRAC_PI_2),
        (0.5, 0.55, FRAC_PI_2),
        (0.3, 0.2, 1.2),
        (0.8, 0.2, 0.0),
    ]
    .into_iter()
    .enumerate()
    {
        sim.set_pose(Pose { x, y, theta: th });
        sim.render(&mut img);
        let path = out.join(format!("view{k}.png"));
        save_camera_png(&path, w, h, &img, 4)?;
        println!("{}", path.display());
        runs.push(Run {
            poses: vec![
                Pose { x, y, theta: th },
                Pose {
                    x: x + 0.05 * th.cos(),
                    y: y + 0.05 * th.sin(),
                    theta: th,
                },
            ],
            light: sim.light(),
            success: true,
        });
    }
    let path = out.join("world.png");
    draw_trajectories(
        &path,
        &world,
        &[Panel {
            title: world.name.clone(),
            runs,
        }],
    )?;
    println!("{}", path.display());
    Ok(())
}
