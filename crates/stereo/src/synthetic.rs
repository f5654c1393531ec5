//! Synthetic stereo pairs with known disparity, for tests and benchmarks.
//!
//! A scene is a textured background plane plus fronto-parallel rectangles, each at a constant
//! disparity. Textures are fixed to the surfaces (a hash of surface coordinates), so both views
//! see the same surface and the true disparity of every left pixel is known exactly, including
//! which right pixels are occluded.

use crate::disparity::DisparityMap;
use crate::image::GrayImage;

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
