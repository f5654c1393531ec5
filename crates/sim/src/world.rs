//! Worlds: what stands on the floor, how it looks, where the robot starts. Parsed from TOML
//! (see `WORLDS.md`); every error names the file and the line.
//!
//! A parsed world is bounded: at most [`World::MAX_OBJECTS`] obstacles, every coordinate and
//! length within [`World::MAX_COORDINATE_M`], so that what is built from it (the obstacle
//! grid, the renderer's tables) has a size known from the object count alone.

use std::fmt;

use serde::Deserialize;
use toml::Spanned;

use crate::grid::Grid;
use crate::texture::{Orientation, Texture};

/// A position and heading on the floor plane: metres, radians counter-clockwise from +x.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Pose {
    /// World x, metres.
    pub x: f64,
    /// World y, metres.
    pub y: f64,
    /// Heading, radians, counter-clockwise from +x.
    pub heading: f64,
}

/// A straight wall: a `thickness`-wide slab centred on the segment `from`-`to`.
#[derive(Debug, Clone, PartialEq)]
pub struct Wall {
    /// One end of the centre line.
    pub from: [f64; 2],
    /// The other end.
    pub to: [f64; 2],
    /// Metres.
    pub thickness: f64,
    /// Metres.
    pub height: f64,
    /// Surface texture.
    pub texture: Texture,
}

/// A box (rectangular prism) standing on the floor.
#[derive(Debug, Clone, PartialEq)]
pub struct BoxObject {
    /// Centre of the footprint.
    pub center: [f64; 2],
    /// Footprint size along its own x and y before rotation, metres.
    pub size: [f64; 2],
    /// Counter-clockwise rotation, degrees.
    pub rotation_deg: f64,
    /// Metres.
    pub height: f64,
    /// Surface texture (sides and top).
    pub texture: Texture,
}

/// A vertical cylinder standing on the floor (a pole, a table leg, a bin).
#[derive(Debug, Clone, PartialEq)]
pub struct Cylinder {
    /// Centre of the footprint.
    pub center: [f64; 2],
    /// Metres.
    pub radius: f64,
    /// Metres.
    pub height: f64,
    /// Surface texture.
    pub texture: Texture,
}

/// Ambient light plus one directional light (Lambertian shading).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Light {
    /// Ambient factor (a surface facing away from the light gets `ambient * grey`).
    pub ambient: f64,
    /// Directional factor (a surface facing the light gets `(ambient + directional) * grey`).
    pub directional: f64,
    /// Direction *towards* the light, degrees counter-clockwise from +x.
    pub azimuth_deg: f64,
    /// Elevation of the light above the horizon, degrees (0..=90).
    pub elevation_deg: f64,
}

impl Default for Light {
    fn default() -> Self {
        Self {
            ambient: 0.45,
            directional: 0.55,
            azimuth_deg: 30.0,
            elevation_deg: 45.0,
        }
    }
}

/// Per-camera exposure differences and sensor noise.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraSettings {
    /// The right camera's grey levels are `right_gain * v + right_offset` (left: `v`).
    pub right_gain: f64,
    /// See `right_gain`.
    pub right_offset: f64,
    /// Standard deviation of the sensor noise added to both images, grey levels.
    pub noise_sigma: f64,
}

impl Default for CameraSettings {
    fn default() -> Self {
        Self {
            right_gain: 1.0,
            right_offset: 0.0,
            noise_sigma: 1.5,
        }
    }
}

/// An axis-aligned rectangle the robot's body must stay inside.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bounds {
    /// Lower-left corner.
    pub min: [f64; 2],
    /// Upper-right corner.
    pub max: [f64; 2],
}

/// The footprint of one obstacle, as the renderer and the collision check see it.
#[derive(Debug, Clone, PartialEq)]
pub enum Shape {
    /// A convex polygon, corners counter-clockwise.
    Polygon(Vec<[f64; 2]>),
    /// A circle.
    Circle {
        /// Centre.
        center: [f64; 2],
        /// Radius.
        radius: f64,
    },
}

/// A vertical prism standing on the floor: a footprint, a height, a texture.
#[derive(Debug, Clone, PartialEq)]
pub struct Obstacle {
    /// The footprint.
    pub shape: Shape,
    /// Metres above the floor.
    pub height: f64,
    /// Texture of its faces.
    pub texture: Texture,
}

impl Obstacle {
    /// Signed distance from `p` to the footprint's outline: negative inside.
    pub fn distance(&self, p: [f64; 2]) -> f64 {
        match &self.shape {
            Shape::Circle { center, radius } => {
                ((p[0] - center[0]).hypot(p[1] - center[1])) - radius
            }
            Shape::Polygon(c) => {
                let mut best = f64::INFINITY;
                let mut inside = true;
                for i in 0..c.len() {
                    let a = c[i];
                    let b = c[(i + 1) % c.len()];
                    let (ex, ey) = (b[0] - a[0], b[1] - a[1]);
                    let (px, py) = (p[0] - a[0], p[1] - a[1]);
                    // Counter-clockwise: inside is to the left of every edge.
                    if ex * py - ey * px < 0.0 {
                        inside = false;
                    }
                    let len2 = ex * ex + ey * ey;
                    let t = ((px * ex + py * ey) / len2).clamp(0.0, 1.0);
                    let d = (px - t * ex).hypot(py - t * ey);
                    best = best.min(d);
                }
                if inside { -best } else { best }
            }
        }
    }
}

/// A parsed, validated world.
#[derive(Debug, Clone, PartialEq)]
pub struct World {
    /// The name given to [`World::parse`].
    pub name: String,
    /// One line saying what the world is for.
    pub description: String,
    /// Walls.
    pub walls: Vec<Wall>,
    /// Boxes.
    pub boxes: Vec<BoxObject>,
    /// Cylinders.
    pub cylinders: Vec<Cylinder>,
    /// Floor texture, in world `(x, y)`.
    pub floor: Texture,
    /// What rays that hit nothing see (at infinity): a texture in (azimuth, elevation).
    pub background: Texture,
    /// Lighting.
    pub light: Light,
    /// Where the robot starts.
    pub start: Pose,
    /// Camera mismatch and noise.
    pub cameras: CameraSettings,
    /// Arena bounds, if any.
    pub bounds: Option<Bounds>,
    obstacles: Vec<Obstacle>,
    grid: Grid,
}

/// An error in a world file: `file:line: problem`.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{file}:{line}: {message}")]
pub struct WorldError {
    /// The name the world was parsed under (usually its path).
    pub file: String,
    /// 1-based line.
    pub line: usize,
    /// What is wrong.
    pub message: String,
}

impl World {
    /// The most obstacles (walls, boxes and cylinders together) a world may have. A frame of
    /// a world this full renders in tens of milliseconds (the renderer looks only at the
    /// obstacles near each ray), and the world with its grid takes tens of megabytes.
    pub const MAX_OBJECTS: usize = 100_000;

    /// The largest magnitude of any coordinate (centres, wall ends, bounds, the start) and
    /// any length (sizes, radii, thicknesses, heights), metres: 10 km, far beyond any room,
    /// and small enough that the renderer's single-precision arithmetic keeps millimetres.
    pub const MAX_COORDINATE_M: f64 = 10_000.0;

    /// Parses and validates a world; `name_for_errors` (a path or a bundled name) starts
    /// every error message.
    pub fn parse(name_for_errors: &str, text: &str) -> Result<World, WorldError> {
        let err_at = |offset: usize, message: String| WorldError {
            file: name_for_errors.to_string(),
            line: line_of(text, offset),
            message,
        };
        let raw: RawWorld = toml::from_str(text).map_err(|e| {
            let offset = e.span().map_or(0, |s| s.start);
            err_at(offset, e.message().trim().replace('\n', "; "))
        })?;
        let v = Validator {
            text,
            name: name_for_errors,
        };
        v.world(raw)
    }

    /// Every obstacle (walls and boxes as polygons, cylinders as circles).
    pub fn obstacles(&self) -> &[Obstacle] {
        &self.obstacles
    }

    /// The smallest axis-aligned rectangle holding every obstacle, the bounds and the start.
    pub fn extent(&self) -> Bounds {
        let mut min = [self.start.x, self.start.y];
        let mut max = min;
        let mut add = |p: [f64; 2]| {
            for k in 0..2 {
                min[k] = min[k].min(p[k]);
                max[k] = max[k].max(p[k]);
            }
        };
        for o in &self.obstacles {
            match &o.shape {
                Shape::Polygon(c) => c.iter().for_each(|&p| add(p)),
                Shape::Circle { center, radius } => {
                    add([center[0] - radius, center[1] - radius]);
                    add([center[0] + radius, center[1] + radius]);
                }
            }
        }
        if let Some(b) = self.bounds {
            add(b.min);
            add(b.max);
        }
        Bounds { min, max }
    }

    /// Signed distance from `p` to the nearest obstacle surface or bound (negative inside
    /// an obstacle or outside the bounds); infinity in an empty unbounded world.
    ///
    /// Looks only at the obstacles in grid cells near `p`; the result is the same, bit for
    /// bit, as [`World::distance_reference`]'s.
    pub fn distance(&self, p: [f64; 2]) -> f64 {
        self.with_bounds(self.grid.distance(&self.obstacles, p), p)
    }

    /// The naive reference for [`World::distance`]: the same value from every obstacle.
    pub fn distance_reference(&self, p: [f64; 2]) -> f64 {
        let mut d = f64::INFINITY;
        for o in &self.obstacles {
            d = d.min(o.distance(p));
        }
        self.with_bounds(d, p)
    }

    /// The grid over the obstacles' footprints.
    pub(crate) fn grid(&self) -> &Grid {
        &self.grid
    }

    /// Heap bytes a copy of this world holds (its name, description, objects and grid).
    pub(crate) fn heap_bytes(&self) -> u64 {
        use std::mem::size_of;
        let corners: usize = self
            .obstacles
            .iter()
            .map(|o| match &o.shape {
                Shape::Polygon(c) => c.len() * size_of::<[f64; 2]>(),
                Shape::Circle { .. } => 0,
            })
            .sum();
        (self.name.len()
            + self.description.len()
            + self.walls.len() * size_of::<Wall>()
            + self.boxes.len() * size_of::<BoxObject>()
            + self.cylinders.len() * size_of::<Cylinder>()
            + self.obstacles.len() * size_of::<Obstacle>()
            + corners) as u64
            + self.grid.heap_bytes()
    }

    fn with_bounds(&self, mut d: f64, p: [f64; 2]) -> f64 {
        if let Some(b) = self.bounds {
            d = d
                .min(p[0] - b.min[0])
                .min(b.max[0] - p[0])
                .min(p[1] - b.min[1])
                .min(b.max[1] - p[1]);
        }
        d
    }
}

fn default_noise(scale: f32, seed: u64) -> Texture {
    Texture::Noise {
        scale,
        contrast: 0.5,
        mean: 128.0,
        seed,
    }
}

fn line_of(text: &str, offset: usize) -> usize {
    let offset = offset.min(text.len());
    text.as_bytes()[..offset]
        .iter()
        .filter(|&&b| b == b'\n')
        .count()
        + 1
}

/// Rectangle corners, counter-clockwise, centred on `c`, half sizes `h`, rotated by `a`.
fn rectangle(c: [f64; 2], h: [f64; 2], a: f64) -> Vec<[f64; 2]> {
    let (s, co) = a.sin_cos();
    [[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]]
        .iter()
        .map(|k| {
            let (lx, ly) = (k[0] * h[0], k[1] * h[1]);
            [c[0] + co * lx - s * ly, c[1] + s * lx + co * ly]
        })
        .collect()
}

// ---- raw TOML shapes -------------------------------------------------------------------

type SF = Spanned<f64>;
type SP = Spanned<[f64; 2]>;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawWorld {
    #[serde(default)]
    description: String,
    start: Option<Spanned<RawStart>>,
    floor: Option<Spanned<RawTexture>>,
    background: Option<Spanned<RawTexture>>,
    light: Option<RawLight>,
    cameras: Option<RawCameras>,
    bounds: Option<Spanned<RawBounds>>,
    #[serde(default)]
    wall: Vec<Spanned<RawWall>>,
    #[serde(default, rename = "box")]
    boxes: Vec<Spanned<RawBox>>,
    #[serde(default)]
    cylinder: Vec<Spanned<RawCylinder>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawStart {
    x: SF,
    y: SF,
    #[serde(default)]
    heading_deg: Option<SF>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawTexture {
    kind: Spanned<String>,
    scale: Option<SF>,
    contrast: Option<SF>,
    mean: Option<SF>,
    seed: Option<u64>,
    period: Option<SF>,
    orientation: Option<Spanned<String>>,
    levels: Option<SP>,
    size: Option<SF>,
    level: Option<SF>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawLight {
    ambient: Option<SF>,
    directional: Option<SF>,
    azimuth_deg: Option<SF>,
    elevation_deg: Option<SF>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawCameras {
    right_gain: Option<SF>,
    right_offset: Option<SF>,
    noise_sigma: Option<SF>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawBounds {
    min: SP,
    max: SP,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawWall {
    from: SP,
    to: SP,
    thickness: Option<SF>,
    height: Option<SF>,
    texture: Option<Spanned<RawTexture>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawBox {
    center: SP,
    size: SP,
    rotation_deg: Option<SF>,
    height: SF,
    texture: Option<Spanned<RawTexture>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawCylinder {
    center: SP,
    radius: SF,
    height: SF,
    texture: Option<Spanned<RawTexture>>,
}

struct Validator<'a> {
    text: &'a str,
    name: &'a str,
}

const DEFAULT_WALL_THICKNESS: f64 = 0.1;
const DEFAULT_WALL_HEIGHT: f64 = 1.0;

impl Validator<'_> {
    fn err<T>(&self, offset: usize, message: impl Into<String>) -> Result<T, WorldError> {
        Err(WorldError {
            file: self.name.to_string(),
            line: line_of(self.text, offset),
            message: message.into(),
        })
    }

    fn finite(&self, what: &str, v: &SF) -> Result<f64, WorldError> {
        let x = *v.get_ref();
        if x.is_finite() {
            Ok(x)
        } else {
            self.err(
                v.span().start,
                format!("{what} must be a finite number, got {x}"),
            )
        }
    }

    fn positive(&self, what: &str, v: &SF) -> Result<f64, WorldError> {
        let x = self.finite(what, v)?;
        if x > 0.0 {
            Ok(x)
        } else {
            self.err(v.span().start, format!("{what} must be positive, got {x}"))
        }
    }

    fn range(&self, what: &str, v: &SF, lo: f64, hi: f64) -> Result<f64, WorldError> {
        let x = self.finite(what, v)?;
        if (lo..=hi).contains(&x) {
            Ok(x)
        } else {
            self.err(
                v.span().start,
                format!("{what} must be between {lo} and {hi}, got {x}"),
            )
        }
    }

    /// A positive length of at most [`World::MAX_COORDINATE_M`].
    fn length(&self, what: &str, v: &SF) -> Result<f64, WorldError> {
        let x = self.positive(what, v)?;
        if x <= World::MAX_COORDINATE_M {
            Ok(x)
        } else {
            self.err(
                v.span().start,
                format!(
                    "{what} must be at most {} m, got {x}",
                    World::MAX_COORDINATE_M
                ),
            )
        }
    }

    /// A coordinate within [`World::MAX_COORDINATE_M`] of the origin.
    fn coordinate(&self, what: &str, v: &SF) -> Result<f64, WorldError> {
        let x = self.finite(what, v)?;
        if x.abs() <= World::MAX_COORDINATE_M {
            Ok(x)
        } else {
            self.err(
                v.span().start,
                format!(
                    "{what} must be within {} m of the origin, got {x}",
                    World::MAX_COORDINATE_M
                ),
            )
        }
    }

    fn point(&self, what: &str, v: &SP) -> Result<[f64; 2], WorldError> {
        let p = *v.get_ref();
        if !p.iter().all(|c| c.is_finite()) {
            self.err(v.span().start, format!("{what} must be finite, got {p:?}"))
        } else if !p.iter().all(|c| c.abs() <= World::MAX_COORDINATE_M) {
            self.err(
                v.span().start,
                format!(
                    "{what} must be within {} m of the origin on each axis, got {p:?}",
                    World::MAX_COORDINATE_M
                ),
            )
        } else {
            Ok(p)
        }
    }

    fn opt(
        &self,
        v: &Option<SF>,
        default: f64,
        f: impl FnOnce(&SF) -> Result<f64, WorldError>,
    ) -> Result<f64, WorldError> {
        match v {
            Some(s) => f(s),
            None => Ok(default),
        }
    }

    fn texture(
        &self,
        what: &str,
        raw: Option<&Spanned<RawTexture>>,
        default: Texture,
        default_seed: u64,
    ) -> Result<Texture, WorldError> {
        let Some(raw) = raw else {
            return Ok(default);
        };
        let at = raw.span().start;
        let t = raw.get_ref();
        let need = |v: &Option<SF>, field: &str| -> Result<SF, WorldError> {
            match v {
                Some(s) => Ok(s.clone()),
                None => self.err(
                    at,
                    format!("{what}: a {} texture needs `{field}`", t.kind.get_ref()),
                ),
            }
        };
        let grey = |v: &SF, field: &str| self.range(&format!("{what} {field}"), v, 0.0, 255.0);
        let levels = |v: &Option<SP>| -> Result<[f32; 2], WorldError> {
            match v {
                None => Ok([50.0, 200.0]),
                Some(s) => {
                    let l = *s.get_ref();
                    for x in l {
                        if !(0.0..=255.0).contains(&x) {
                            return self.err(
                                s.span().start,
                                format!("{what} levels must be grey levels 0..=255, got {x}"),
                            );
                        }
                    }
                    Ok([l[0] as f32, l[1] as f32])
                }
            }
        };
        match t.kind.get_ref().as_str() {
            "noise" => {
                let scale = self.positive(&format!("{what} noise scale"), &need(&t.scale, "scale")?)?;
                let contrast = self.opt(&t.contrast, 0.5, |v| {
                    self.range(&format!("{what} contrast"), v, 0.0, 1.0)
                })?;
                let mean = self.opt(&t.mean, 128.0, |v| grey(v, "mean"))?;
                Ok(Texture::Noise {
                    scale: scale as f32,
                    contrast: contrast as f32,
                    mean: mean as f32,
                    seed: t.seed.unwrap_or(default_seed),
                })
            }
            "stripes" => {
                let period =
                    self.positive(&format!("{what} stripe period"), &need(&t.period, "period")?)?;
                let orientation = match &t.orientation {
                    None => Orientation::Vertical,
                    Some(o) => match o.get_ref().as_str() {
                        "vertical" => Orientation::Vertical,
                        "horizontal" => Orientation::Horizontal,
                        other => {
                            return self.err(
                                o.span().start,
                                format!(
                                    "{what} stripe orientation must be \"vertical\" or \"horizontal\", got {other:?}"
                                ),
                            );
                        }
                    },
                };
                Ok(Texture::Stripes {
                    period: period as f32,
                    orientation,
                    levels: levels(&t.levels)?,
                })
            }
            "checker" => {
                let size = self.positive(&format!("{what} checker size"), &need(&t.size, "size")?)?;
                Ok(Texture::Checker {
                    size: size as f32,
                    levels: levels(&t.levels)?,
                })
            }
            "plain" => {
                let level = self.opt(&t.level, 128.0, |v| grey(v, "level"))?;
                Ok(Texture::Plain {
                    level: level as f32,
                })
            }
            other => self.err(
                t.kind.span().start,
                format!(
                    "{what}: unknown texture kind {other:?} (expected noise, stripes, checker or plain)"
                ),
            ),
        }
    }

    fn world(&self, raw: RawWorld) -> Result<World, WorldError> {
        let count = raw.wall.len() + raw.boxes.len() + raw.cylinder.len();
        if count > World::MAX_OBJECTS {
            // Point at the first object past the limit (walls, then boxes, then cylinders).
            let at = raw
                .wall
                .iter()
                .map(|w| w.span().start)
                .chain(raw.boxes.iter().map(|b| b.span().start))
                .chain(raw.cylinder.iter().map(|c| c.span().start))
                .nth(World::MAX_OBJECTS)
                .unwrap_or(0);
            return self.err(
                at,
                format!(
                    "{count} objects (walls, boxes and cylinders) are more than the limit of {}",
                    World::MAX_OBJECTS
                ),
            );
        }
        let floor = self.texture(
            "floor",
            raw.floor.as_ref(),
            Texture::Noise {
                scale: 0.08,
                contrast: 0.4,
                mean: 110.0,
                seed: 1,
            },
            1,
        )?;
        let background = self.texture(
            "background",
            raw.background.as_ref(),
            Texture::Plain { level: 170.0 },
            2,
        )?;
        let light = match &raw.light {
            None => Light::default(),
            Some(l) => {
                let d = Light::default();
                Light {
                    ambient: self.opt(&l.ambient, d.ambient, |v| {
                        self.range("light ambient", v, 0.0, 2.0)
                    })?,
                    directional: self.opt(&l.directional, d.directional, |v| {
                        self.range("light directional", v, 0.0, 2.0)
                    })?,
                    azimuth_deg: self.opt(&l.azimuth_deg, d.azimuth_deg, |v| {
                        self.finite("light azimuth_deg", v)
                    })?,
                    elevation_deg: self.opt(&l.elevation_deg, d.elevation_deg, |v| {
                        self.range("light elevation_deg", v, 0.0, 90.0)
                    })?,
                }
            }
        };
        let cameras = match &raw.cameras {
            None => CameraSettings::default(),
            Some(c) => {
                let d = CameraSettings::default();
                CameraSettings {
                    right_gain: self.opt(&c.right_gain, d.right_gain, |v| {
                        self.positive("cameras right_gain", v)
                    })?,
                    right_offset: self.opt(&c.right_offset, d.right_offset, |v| {
                        self.range("cameras right_offset", v, -255.0, 255.0)
                    })?,
                    noise_sigma: self.opt(&c.noise_sigma, d.noise_sigma, |v| {
                        self.range("cameras noise_sigma", v, 0.0, 100.0)
                    })?,
                }
            }
        };
        let bounds = match &raw.bounds {
            None => None,
            Some(b) => {
                let r = b.get_ref();
                let min = self.point("bounds min", &r.min)?;
                let max = self.point("bounds max", &r.max)?;
                if !(min[0] < max[0] && min[1] < max[1]) {
                    return self.err(
                        r.min.span().start,
                        format!("bounds min {min:?} must be below and left of max {max:?}"),
                    );
                }
                Some(Bounds { min, max })
            }
        };
        let start = match &raw.start {
            None => Pose::default(),
            Some(s) => {
                let r = s.get_ref();
                let x = self.coordinate("start x", &r.x)?;
                let y = self.coordinate("start y", &r.y)?;
                let h = self.opt(&r.heading_deg, 0.0, |v| self.finite("start heading_deg", v))?;
                if let Some(b) = bounds
                    && !(b.min[0] < x && x < b.max[0] && b.min[1] < y && y < b.max[1])
                {
                    return self.err(
                        s.span().start,
                        format!("start ({x}, {y}) is outside the bounds"),
                    );
                }
                Pose {
                    x,
                    y,
                    heading: h.to_radians(),
                }
            }
        };

        let mut obstacles = Vec::new();
        let mut walls = Vec::new();
        for (i, w) in raw.wall.iter().enumerate() {
            let r = w.get_ref();
            let from = self.point("wall from", &r.from)?;
            let to = self.point("wall to", &r.to)?;
            let thickness = self.opt(&r.thickness, DEFAULT_WALL_THICKNESS, |v| {
                self.length("wall thickness", v)
            })?;
            let height = self.opt(&r.height, DEFAULT_WALL_HEIGHT, |v| {
                self.length("wall height", v)
            })?;
            let len = (to[0] - from[0]).hypot(to[1] - from[1]);
            if len < 1e-6 {
                return self.err(r.to.span().start, "wall from and to must differ");
            }
            let texture = self.texture(
                "wall",
                r.texture.as_ref(),
                default_noise(0.1, 1000 + i as u64),
                1000 + i as u64,
            )?;
            let c = [(from[0] + to[0]) / 2.0, (from[1] + to[1]) / 2.0];
            let a = (to[1] - from[1]).atan2(to[0] - from[0]);
            obstacles.push(Obstacle {
                shape: Shape::Polygon(rectangle(c, [len / 2.0, thickness / 2.0], a)),
                height,
                texture,
            });
            walls.push(Wall {
                from,
                to,
                thickness,
                height,
                texture,
            });
        }
        let mut boxes = Vec::new();
        for (i, b) in raw.boxes.iter().enumerate() {
            let r = b.get_ref();
            let center = self.point("box center", &r.center)?;
            let size = *r.size.get_ref();
            if !(size[0] > 0.0 && size[1] > 0.0 && size.iter().all(|s| s.is_finite())) {
                return self.err(
                    r.size.span().start,
                    format!("box size must be positive, got {size:?}"),
                );
            }
            if !size.iter().all(|&s| s <= World::MAX_COORDINATE_M) {
                return self.err(
                    r.size.span().start,
                    format!(
                        "box size must be at most {} m, got {size:?}",
                        World::MAX_COORDINATE_M
                    ),
                );
            }
            let rotation_deg =
                self.opt(&r.rotation_deg, 0.0, |v| self.finite("box rotation_deg", v))?;
            let height = self.length("box height", &r.height)?;
            let texture = self.texture(
                "box",
                r.texture.as_ref(),
                default_noise(0.1, 2000 + i as u64),
                2000 + i as u64,
            )?;
            obstacles.push(Obstacle {
                shape: Shape::Polygon(rectangle(
                    center,
                    [size[0] / 2.0, size[1] / 2.0],
                    rotation_deg.to_radians(),
                )),
                height,
                texture,
            });
            boxes.push(BoxObject {
                center,
                size,
                rotation_deg,
                height,
                texture,
            });
        }
        let mut cylinders = Vec::new();
        for (i, c) in raw.cylinder.iter().enumerate() {
            let r = c.get_ref();
            let center = self.point("cylinder center", &r.center)?;
            let radius = self.length("cylinder radius", &r.radius)?;
            let height = self.length("cylinder height", &r.height)?;
            let texture = self.texture(
                "cylinder",
                r.texture.as_ref(),
                default_noise(0.03, 3000 + i as u64),
                3000 + i as u64,
            )?;
            obstacles.push(Obstacle {
                shape: Shape::Circle { center, radius },
                height,
                texture,
            });
            cylinders.push(Cylinder {
                center,
                radius,
                height,
                texture,
            });
        }
        Ok(World {
            grid: Grid::new(&obstacles),
            name: self.name.to_string(),
            description: raw.description,
            walls,
            boxes,
            cylinders,
            floor,
            background,
            light,
            start,
            cameras,
            bounds,
            obstacles,
        })
    }
}

impl fmt::Display for Pose {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "({:.3}, {:.3}) heading {:.1} deg",
            self.x,
            self.y,
            self.heading.to_degrees()
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spans_give_lines() {
        let text =
            "description = \"x\"\n\n[[cylinder]]\ncenter = [1, 2]\nradius = -0.1\nheight = 1\n";
        let e = World::parse("worlds/foo.toml", text).unwrap_err();
        assert_eq!(
            e.to_string(),
            "worlds/foo.toml:5: cylinder radius must be positive, got -0.1"
        );
    }

    #[test]
    fn polygon_distance() {
        let o = Obstacle {
            shape: Shape::Polygon(rectangle([0.0, 0.0], [1.0, 0.5], 0.0)),
            height: 1.0,
            texture: Texture::Plain { level: 1.0 },
        };
        assert!((o.distance([2.0, 0.0]) - 1.0).abs() < 1e-12);
        assert!((o.distance([0.0, 0.0]) + 0.5).abs() < 1e-12);
        assert!((o.distance([0.0, 1.5]) - 1.0).abs() < 1e-12);
    }
}
