//! World descriptions, read from TOML files: the arena and its walls, obstacles (boxes and
//! cylinders) with colours, the region the light is placed in, and the start region.
//!
//! Coordinates are metres, origin at the arena's lower-left corner, x to the right, y up;
//! headings are radians counter-clockwise from +x.

use serde::{Deserialize, Serialize};
use thiserror::Error;

/// An rgb8 colour.
pub type Rgb = [u8; 3];

/// An axis-aligned rectangle.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Rect {
    /// Lower-left corner.
    pub min: [f32; 2],
    /// Upper-right corner.
    pub max: [f32; 2],
}

impl Rect {
    /// Whether `p` lies inside (borders included).
    pub fn contains(&self, p: [f32; 2]) -> bool {
        (0..2).all(|k| p[k] >= self.min[k] && p[k] <= self.max[k])
    }
}

/// The light source: where it may be placed and how it looks.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LightSpec {
    /// The light is placed uniformly at random in this region at each reset (the paper's
    /// dashed area).
    pub region: Rect,
    /// Colour of the bulb as the camera sees it.
    pub colour: Rgb,
    /// Visual radius of the bulb (m); the light does not collide.
    pub radius: f32,
    /// Height of the bulb's centre above the floor (m).
    pub height: f32,
    /// How the light illuminates floor and walls, as a Webots point light does.
    #[serde(default)]
    pub illumination: Illumination,
}

/// Brightness of a floor or wall point at distance `d` from the light:
/// `ambient + (1 - ambient) / (1 + (d / range)^2)` times its colour. It makes the image depend
/// on where the light is, as in a lit Webots scene.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Illumination {
    /// Brightness far from the light, in [0, 1] (1 = no illumination effect).
    pub ambient: f32,
    /// Distance (m) at which the light's contribution halves.
    pub range: f32,
}

impl Default for Illumination {
    fn default() -> Self {
        Self {
            ambient: 0.45,
            range: 0.35,
        }
    }
}

impl Illumination {
    /// Brightness factor at squared distance `d2` (m^2) from the light.
    #[inline]
    pub fn factor(&self, d2: f32) -> f32 {
        self.ambient + (1.0 - self.ambient) / (1.0 + d2 / (self.range * self.range))
    }
}

/// Where the robot starts.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StartSpec {
    /// The robot's centre is drawn uniformly in this region (resampled if it would overlap an
    /// obstacle).
    pub region: Rect,
    /// The heading is drawn uniformly in `[heading[0], heading[1]]` (radians).
    pub heading: [f32; 2],
}

/// A static obstacle.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Obstacle {
    /// A box.
    Box {
        /// Centre (m).
        centre: [f32; 2],
        /// Half extents along its own axes (m).
        half_extents: [f32; 2],
        /// Rotation (radians).
        #[serde(default)]
        angle: f32,
        /// Colour.
        colour: Rgb,
        /// Height (m), for the camera.
        height: f32,
    },
    /// A cylinder.
    Cylinder {
        /// Centre (m).
        centre: [f32; 2],
        /// Radius (m).
        radius: f32,
        /// Colour.
        colour: Rgb,
        /// Height (m), for the camera.
        height: f32,
    },
}

/// A whole world file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WorldSpec {
    /// Human-readable name.
    pub name: String,
    /// Arena width and depth (m); walls enclose it.
    pub size: [f32; 2],
    /// Wall height (m).
    pub wall_height: f32,
    /// Wall colour; one per wall (south, east, north, west) or one for all.
    pub wall_colours: Vec<Rgb>,
    /// Floor colour.
    pub floor_colour: Rgb,
    /// Colour above the walls.
    pub sky_colour: Rgb,
    /// The light.
    pub light: LightSpec,
    /// The start region.
    pub start: StartSpec,
    /// Obstacles.
    #[serde(default)]
    pub obstacles: Vec<Obstacle>,
}

/// A world file that cannot be used.
#[derive(Debug, Error)]
pub enum WorldError {
    /// Not TOML of the expected shape.
    #[error("world file is not valid: {0}")]
    Parse(#[from] toml::de::Error),
    /// Reading the file failed.
    #[error("cannot read world file {path}: {source}")]
    Io {
        /// The path.
        path: String,
        /// The cause.
        source: std::io::Error,
    },
    /// A value outside its domain.
    #[error("world file: {0}")]
    Invalid(String),
}

/// The paper's Fig. 4 world (shipped as `worlds/fig4.toml`).
pub const FIG4: &str = include_str!("../worlds/fig4.toml");
/// The Fig. 4 world with obstacles, the paper's future work (`worlds/obstacles.toml`).
pub const OBSTACLES: &str = include_str!("../worlds/obstacles.toml");

impl WorldSpec {
    /// Parses and validates a world description.
    pub fn from_toml(s: &str) -> Result<Self, WorldError> {
        let w: WorldSpec = toml::from_str(s)?;
        w.validate()?;
        Ok(w)
    }

    /// Reads a world file.
    pub fn from_file(path: &std::path::Path) -> Result<Self, WorldError> {
        let s = std::fs::read_to_string(path).map_err(|source| WorldError::Io {
            path: path.display().to_string(),
            source,
        })?;
        Self::from_toml(&s)
    }

    /// A shipped world by name (`fig4`, `obstacles`), or a file path.
    pub fn named_or_file(name: &str) -> Result<Self, WorldError> {
        match name {
            "fig4" => Self::from_toml(FIG4),
            "obstacles" => Self::from_toml(OBSTACLES),
            path => Self::from_file(std::path::Path::new(path)),
        }
    }

    /// The paper's world.
    pub fn fig4() -> Self {
        Self::from_toml(FIG4).expect("shipped world is valid")
    }

    fn validate(&self) -> Result<(), WorldError> {
        let bad = |m: &str| Err(WorldError::Invalid(m.to_string()));
        let pos = |x: f32| x.is_finite() && x > 0.0;
        if !self.size.iter().all(|&s| pos(s)) || !pos(self.wall_height) {
            return bad("size and wall_height must be positive");
        }
        if self.wall_colours.len() != 1 && self.wall_colours.len() != 4 {
            return bad("wall_colours needs 1 or 4 colours");
        }
        let arena = Rect {
            min: [0.0, 0.0],
            max: self.size,
        };
        for (name, r) in [
            ("light.region", &self.light.region),
            ("start.region", &self.start.region),
        ] {
            let ok = (0..2).all(|k| r.min[k] <= r.max[k]);
            if !ok || !arena.contains(r.min) || !arena.contains(r.max) {
                return Err(WorldError::Invalid(format!(
                    "{name} must be a rectangle inside the arena"
                )));
            }
        }
        if !pos(self.light.radius) || !pos(self.light.height) {
            return bad("light.radius and light.height must be positive");
        }
        let il = self.light.illumination;
        if !(0.0..=1.0).contains(&il.ambient) || !pos(il.range) {
            return bad("light.illumination: ambient in [0, 1], range positive");
        }
        let [lo, hi] = self.start.heading;
        if !(lo.is_finite() && hi.is_finite() && lo <= hi) {
            return bad("start.heading must be [low, high]");
        }
        for o in &self.obstacles {
            let ok = match o {
                Obstacle::Box {
                    half_extents,
                    height,
                    angle,
                    ..
                } => half_extents.iter().all(|&h| pos(h)) && pos(*height) && angle.is_finite(),
                Obstacle::Cylinder { radius, height, .. } => pos(*radius) && pos(*height),
            };
            if !ok {
                return bad("obstacle sizes must be positive");
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shipped_worlds_parse() {
        let w = WorldSpec::fig4();
        assert_eq!(w.size, [1.0, 1.0]);
        assert!(w.obstacles.is_empty());
        let o = WorldSpec::from_toml(OBSTACLES).unwrap();
        assert!(!o.obstacles.is_empty());
    }

    #[test]
    fn invalid_worlds_are_refused() {
        assert!(WorldSpec::from_toml("name = 1").is_err());
        let bad = FIG4.replace("size = [1.0, 1.0]", "size = [-1.0, 1.0]");
        assert!(matches!(
            WorldSpec::from_toml(&bad),
            Err(WorldError::Invalid(_))
        ));
    }
}
