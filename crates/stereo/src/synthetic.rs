//! Synthetic stereo pairs with known disparity, for tests and benchmarks.
//!
//! A scene is a textured background plane plus fronto-parallel rectangles, each at a constant
//! disparity. Textures are fixed to the surfaces (a hash of surface coordinates), so both views
//! see the same surface and the true disparity of every left pixel is known exactly, including
//! which right pixels are occluded.

use crate::base::disparity::DisparityMap;
use crate::base::image::GrayImage;

/// A fronto-parallel rectangle at a constant disparity, in left-image coordinates.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Layer {
    /// Left column (inclusive).
    pub x0: usize,
    /// Top row (inclusive).
    pub y0: usize,
    /// Right column (exclusive).
    pub x1: usize,
    /// Bottom row (exclusive).
    pub y1: usize,
    /// Disparity in pixels.
    pub disparity: u32,
}

/// A background plane and layers in front of it (nearer = larger disparity wins).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Scene {
    /// Image width.
    pub width: usize,
    /// Image height.
    pub height: usize,
    /// Disparity of the background plane.
    pub background: u32,
    /// Rectangles in front of the background.
    pub layers: Vec<Layer>,
    /// Texture seed.
    pub seed: u32,
}

/// A rendered pair with its ground truth.
#[derive(Debug, Clone)]
pub struct Pair {
    /// Left image.
    pub left: GrayImage,
    /// Right image.
    pub right: GrayImage,
    /// True disparity of every left pixel.
    pub truth: DisparityMap,
    /// Per left pixel: the surface it shows (0 = background, i + 1 = layer i).
    pub surface: Vec<u16>,
    /// Per left pixel: whether the matching right pixel shows the same surface.
    pub visible_in_right: Vec<bool>,
}

/// A well-mixed hash: texture that is unique at every pixel.
fn noise(u: i64, y: usize, surface: u16, seed: u32) -> u8 {
    let mut h = (u as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
        ^ (y as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F)
        ^ (surface as u64).wrapping_mul(0x1656_67B1_9E37_79F9)
        ^ seed as u64;
    h ^= h >> 31;
    h = h.wrapping_mul(0xBF58_476D_1CE4_E5B9);
    h ^= h >> 29;
    (h >> 24) as u8
}

impl Scene {
    /// Frame `i` of a 120x60 sequence for the loop's tests: a box 30 px wide that drifts
    /// across the view and changes its disparity (4 to 15) from frame to frame, so that the
    /// decisions change along the way.
    pub fn drifting_box(i: usize) -> Self {
        let x0 = (10 + i * 7) % 90;
        Scene {
            width: 120,
            height: 60,
            background: 2,
            layers: vec![Layer {
                x0,
                y0: 5,
                x1: x0 + 30,
                y1: 55,
                disparity: 4 + (i as u32 * 3) % 12,
            }],
            seed: i as u32,
        }
    }

    /// The frontmost surface at left-image column `u` on row `y`, and its disparity.
    fn surface_at(&self, u: i64, y: usize) -> (u16, u32) {
        let mut best = (0u16, self.background);
        for (i, l) in self.layers.iter().enumerate() {
            let inside = u >= l.x0 as i64 && u < l.x1 as i64 && y >= l.y0 && y < l.y1;
            if inside && l.disparity >= best.1 {
                best = ((i + 1) as u16, l.disparity);
            }
        }
        best
    }

    /// Renders the pair.
    pub fn render(&self) -> Pair {
        let (w, h) = (self.width, self.height);
        let mut left = vec![0u8; w * h];
        let mut right = vec![0u8; w * h];
        let mut truth = vec![0f32; w * h];
        let mut surface = vec![0u16; w * h];
        let mut visible = vec![false; w * h];
        for y in 0..h {
            for x in 0..w {
                let (s, d) = self.surface_at(x as i64, y);
                left[y * w + x] = noise(x as i64, y, s, self.seed);
                truth[y * w + x] = d as f32;
                surface[y * w + x] = s;
            }
            for xr in 0..w {
                let (s, d) = self.right_surface(xr, y);
                right[y * w + xr] = noise(xr as i64 + d as i64, y, s, self.seed);
            }
            for x in 0..w {
                let d = truth[y * w + x] as i64;
                let xr = x as i64 - d;
                if xr >= 0 {
                    let (s, _) = self.right_surface(xr as usize, y);
                    visible[y * w + x] = s == surface[y * w + x];
                }
            }
        }
        Pair {
            left: GrayImage::from_vec(w, h, left).expect("sized above"),
            right: GrayImage::from_vec(w, h, right).expect("sized above"),
            truth: DisparityMap::from_vec(w, h, truth).expect("sized above"),
            surface,
            visible_in_right: visible,
        }
    }

    fn surface_at_layer(&self, s: u16, u: i64, y: usize) -> bool {
        let l = &self.layers[s as usize - 1];
        u >= l.x0 as i64 && u < l.x1 as i64 && y >= l.y0 && y < l.y1
    }

    /// The surface the right pixel `xr` sees: of all surfaces whose left-image position
    /// `xr + d` lies on them, the nearest.
    fn right_surface(&self, xr: usize, y: usize) -> (u16, u32) {
        let mut best = (0u16, self.background);
        for (i, l) in self.layers.iter().enumerate() {
            let s = (i + 1) as u16;
            if self.surface_at_layer(s, xr as i64 + l.disparity as i64, y) && l.disparity >= best.1
            {
                best = (s, l.disparity);
            }
        }
        best
    }
}

/// A camera difference applied to one image: what auto-exposure does to a stereo pair.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Alteration {
    /// Multiply every pixel (e.g. 0.7), rounded and clamped.
    Gain(f32),
    /// Add to every pixel (e.g. +40), clamped.
    Offset(f32),
    /// Radial darkening: a pixel at distance `r` from the centre is multiplied by
    /// `1 - strength * (r / r_corner)^2`, so the corners keep `1 - strength`.
    Vignette(f32),
}

impl Alteration {
    /// Parses `gain=0.7`, `offset=40` or `vignette=0.45`.
    pub fn parse(s: &str) -> Option<Self> {
        let (k, v) = s.split_once('=')?;
        let v: f32 = v.trim().parse().ok().filter(|v: &f32| v.is_finite())?;
        match k.trim() {
            "gain" if v >= 0.0 => Some(Self::Gain(v)),
            "offset" => Some(Self::Offset(v)),
            "vignette" if (0.0..=1.0).contains(&v) => Some(Self::Vignette(v)),
            _ => None,
        }
    }

    /// A changed copy of `img`.
    pub fn apply(self, img: &GrayImage) -> GrayImage {
        let (w, h) = (img.width(), img.height());
        let (cx, cy) = ((w as f32 - 1.0) / 2.0, (h as f32 - 1.0) / 2.0);
        let corner2 = (cx * cx + cy * cy).max(1.0);
        let data = img
            .as_bytes()
            .iter()
            .enumerate()
            .map(|(i, &v)| {
                let v = v as f32;
                let out = match self {
                    Self::Gain(g) => v * g,
                    Self::Offset(o) => v + o,
                    Self::Vignette(s) => {
                        let (x, y) = ((i % w) as f32 - cx, (i / w) as f32 - cy);
                        v * (1.0 - s * (x * x + y * y) / corner2)
                    }
                };
                out.round().clamp(0.0, 255.0) as u8
            })
            .collect();
        GrayImage::from_vec(w, h, data).expect("same size")
    }
}

/// Smooth texture for sub-pixel tests: hash noise at integer columns, linearly interpolated.
fn smooth(u: f64, y: usize, seed: u32) -> f64 {
    let (u0, t) = (u.floor(), u - u.floor());
    let a = noise(u0 as i64, y, 0, seed) as f64;
    let b = noise(u0 as i64 + 1, y, 0, seed) as f64;
    a + (b - a) * t
}

/// A slanted plane filling the view: true disparity `d(x) = d0 + slope * x` at left column
/// `x` (all rows), textured smoothly so a sub-pixel fit has something to fit. Returns the
/// pair and its (non-integer) truth.
pub fn slanted_plane(width: usize, height: usize, d0: f64, slope: f64, seed: u32) -> Pair {
    // Texture is fixed to the surface: left column x shows surface point x; the right pixel
    // xr shows the point x with x - d(x) = xr, i.e. x = (xr + d0) / (1 - slope).
    let mut left = vec![0u8; width * height];
    let mut right = vec![0u8; width * height];
    let mut truth = vec![0f32; width * height];
    for y in 0..height {
        for x in 0..width {
            let i = y * width + x;
            left[i] = smooth(x as f64 / 2.0, y, seed).round() as u8;
            right[i] = smooth((x as f64 + d0) / (1.0 - slope) / 2.0, y, seed).round() as u8;
            truth[i] = (d0 + slope * x as f64) as f32;
        }
    }
    Pair {
        left: GrayImage::from_vec(width, height, left).expect("sized"),
        right: GrayImage::from_vec(width, height, right).expect("sized"),
        truth: DisparityMap::from_vec(width, height, truth).expect("sized"),
        surface: vec![0; width * height],
        visible_in_right: vec![true; width * height],
    }
}
