//! PNG renderings with plotters: a world seen from above with trajectories drawn in it (the
//! paper's Fig. 7), and a camera image scaled up.
//!
//! Text uses plotters' pure-Rust `ab_glyph` backend with a TrueType font read at run time from
//! the usual system locations (Debian's `fonts-dejavu-core`), so no font library is linked.

use std::path::Path;
use std::sync::OnceLock;

use plotters::prelude::*;
use plotters::style::FontStyle;
use thiserror::Error;

pub use crate::sim::Run;
use crate::world::{Obstacle, WorldSpec};

/// A figure that could not be drawn.
#[derive(Debug, Error)]
pub enum RenderError {
    /// No usable TrueType font.
    #[error(
        "no TrueType font found (tried {0}); install Debian's fonts-dejavu-core or set CFCS_FONT"
    )]
    NoFont(String),
    /// Plotting or encoding failed.
    #[error("drawing {path} failed: {message}")]
    Draw {
        /// Output file.
        path: String,
        /// Cause.
        message: String,
    },
}

const FONT_CANDIDATES: &[&str] = &[
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/truetype/liberation/LiberationSans-Regular.ttf",
];

/// Registers a font as plotters' "sans-serif" once per process; `CFCS_FONT` overrides the
/// search path.
pub fn ensure_font() -> Result<(), RenderError> {
    static DONE: OnceLock<Result<(), String>> = OnceLock::new();
    DONE.get_or_init(|| {
        let env = std::env::var("CFCS_FONT").ok();
        let paths: Vec<&str> = env
            .iter()
            .map(String::as_str)
            .chain(FONT_CANDIDATES.iter().copied())
            .collect();
        for p in &paths {
            if let Ok(bytes) = std::fs::read(p) {
                let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
                if plotters::style::register_font("sans-serif", FontStyle::Normal, bytes).is_ok() {
                    return Ok(());
                }
            }
        }
        Err(paths.join(", "))
    })
    .clone()
    .map_err(RenderError::NoFont)
}

/// Converts any plotters error into a [`RenderError`] for `path`.
pub fn draw_err<E: std::fmt::Display>(path: &Path) -> impl Fn(E) -> RenderError + '_ {
    move |e| RenderError::Draw {
        path: path.display().to_string(),
        message: e.to_string(),
    }
}

/// A panel: a title and the runs drawn in one copy of the world.
#[derive(Clone, Debug)]
pub struct Panel {
    /// Panel title.
    pub title: String,
    /// Runs.
    pub runs: Vec<Run>,
}

const PALETTE: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
    RGBColor(23, 190, 207),
];

/// Draws the world from above once per panel, stacked vertically, with each panel's
/// trajectories (start marked with a circle, light with a star-like cross) into a PNG.
pub fn draw_trajectories(
    path: &Path,
    world: &WorldSpec,
    panels: &[Panel],
) -> Result<(), RenderError> {
    ensure_font()?;
    let err = draw_err(path);
    let side = 520u32;
    let root =
        BitMapBackend::new(path, (side, side * panels.len().max(1) as u32)).into_drawing_area();
    root.fill(&WHITE).map_err(&err)?;
    let areas = root.split_evenly((panels.len().max(1), 1));
    for (area, panel) in areas.iter().zip(panels) {
        let [w, h] = world.size;
        let mut chart = ChartBuilder::on(area)
            .caption(&panel.title, ("sans-serif", 20))
            .margin(10)
            .x_label_area_size(30)
            .y_label_area_size(40)
            .build_cartesian_2d(0f32..w, 0f32..h)
            .map_err(&err)?;
        chart
            .configure_mesh()
            .x_desc("x (m)")
            .y_desc("y (m)")
            .light_line_style(WHITE)
            .draw()
            .map_err(&err)?;
        let wc = world.wall_colours[0];
        chart
            .draw_series(std::iter::once(Rectangle::new(
                [(0.0, 0.0), (w, h)],
                RGBColor(wc[0], wc[1], wc[2]).stroke_width(4),
            )))
            .map_err(&err)?;
        let lr = world.light.region;
        chart
            .draw_series(dashed_rect(lr.min, lr.max))
            .map_err(&err)?;
        let sr = world.start.region;
        chart
            .draw_series(std::iter::once(Rectangle::new(
                [(sr.min[0], sr.min[1]), (sr.max[0], sr.max[1])],
                RGBColor(200, 200, 200).stroke_width(1),
            )))
            .map_err(&err)?;
        for o in &world.obstacles {
            let (outline, colour): (Vec<(f32, f32)>, _) = match *o {
                Obstacle::Box {
                    centre,
                    half_extents,
                    angle,
                    colour,
                    ..
                } => {
                    let (s, c) = angle.sin_cos();
                    let corners = [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)]
                        .iter()
                        .map(|(a, b)| {
                            let (x, y) = (a * half_extents[0], b * half_extents[1]);
                            (centre[0] + c * x - s * y, centre[1] + s * x + c * y)
                        })
                        .collect();
                    (corners, colour)
                }
                Obstacle::Cylinder {
                    centre,
                    radius,
                    colour,
                    ..
                } => {
                    let circle = (0..40)
                        .map(|k| {
                            let a = k as f32 / 40.0 * std::f32::consts::TAU;
                            (centre[0] + radius * a.cos(), centre[1] + radius * a.sin())
                        })
                        .collect();
                    (circle, colour)
                }
            };
            chart
                .draw_series(std::iter::once(Polygon::new(
                    outline,
                    RGBColor(colour[0], colour[1], colour[2]).filled(),
                )))
                .map_err(&err)?;
        }
        for (k, run) in panel.runs.iter().enumerate() {
            let colour = PALETTE[k % PALETTE.len()];
            let style = if run.success {
                colour.stroke_width(2)
            } else {
                colour.mix(0.5).stroke_width(1)
            };
            chart
                .draw_series(LineSeries::new(run.poses.iter().map(|p| (p.x, p.y)), style))
                .map_err(&err)?;
            if let Some(p) = run.poses.first() {
                chart
                    .draw_series(std::iter::once(Circle::new((p.x, p.y), 4, colour.filled())))
                    .map_err(&err)?;
            }
            chart
                .draw_series(std::iter::once(Cross::new(
                    (run.light[0], run.light[1]),
                    7,
                    colour.stroke_width(3),
                )))
                .map_err(&err)?;
        }
    }
    root.present().map_err(&err)?;
    Ok(())
}

fn dashed_rect(min: [f32; 2], max: [f32; 2]) -> Vec<PathElement<(f32, f32)>> {
    let corners = [
        (min[0], min[1]),
        (max[0], min[1]),
        (max[0], max[1]),
        (min[0], max[1]),
        (min[0], min[1]),
    ];
    let mut out = Vec::new();
    for e in corners.windows(2) {
        let (a, b) = (e[0], e[1]);
        let n = 16;
        for i in (0..n).step_by(2) {
            let t0 = i as f32 / n as f32;
            let t1 = (i + 1) as f32 / n as f32;
            let p = |t: f32| (a.0 + (b.0 - a.0) * t, a.1 + (b.1 - a.1) * t);
            out.push(PathElement::new(vec![p(t0), p(t1)], BLACK.stroke_width(1)));
        }
    }
    out
}

/// Writes an rgb8 camera image as a PNG, each pixel drawn as a `scale` x `scale` square.
pub fn save_camera_png(
    path: &Path,
    width: usize,
    height: usize,
    rgb: &[u8],
    scale: u32,
) -> Result<(), RenderError> {
    let err = draw_err(path);
    let root =
        BitMapBackend::new(path, (width as u32 * scale, height as u32 * scale)).into_drawing_area();
    for y in 0..height {
        for x in 0..width {
            let i = (y * width + x) * 3;
            let c = RGBColor(rgb[i], rgb[i + 1], rgb[i + 2]);
            let (x0, y0) = (x as i32 * scale as i32, y as i32 * scale as i32);
            root.draw(&Rectangle::new(
                [(x0, y0), (x0 + scale as i32, y0 + scale as i32)],
                c.filled(),
            ))
            .map_err(&err)?;
        }
    }
    root.present().map_err(&err)?;
    Ok(())
}
