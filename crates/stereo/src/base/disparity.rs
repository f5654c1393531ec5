//! Disparity maps and the invalid-disparity convention.

/// The value of a pixel that has no disparity (border, occlusion, rejected match).
///
/// Negative so that "is it closer than a threshold" comparisons are false for it by
/// construction: an invalid pixel can never look like a near obstacle. Files use their own
/// convention (MiddEval3 PFM: `inf`); the io crate converts at the boundary.
pub const INVALID: f32 = -1.0;

/// Whether `d` is a real disparity (finite and non-negative); [`INVALID`] and NaN are not.
#[inline]
pub fn is_valid(d: f32) -> bool {
    d >= 0.0 && d.is_finite()
}

/// A row-major `f32` disparity map, one value per pixel, [`INVALID`] where unknown.
#[derive(Debug, Clone, PartialEq)]
pub struct DisparityMap {
    width: usize,
    height: usize,
    data: Vec<f32>,
}

impl DisparityMap {
    /// A `width x height` map, every pixel [`INVALID`].
    pub fn new(width: usize, height: usize) -> Self {
        Self {
            width,
            height,
            data: vec![INVALID; width * height],
        }
    }

    /// Wraps row-major values; `None` unless `data.len() == width * height`.
    pub fn from_vec(width: usize, height: usize, data: Vec<f32>) -> Option<Self> {
        (width.checked_mul(height) == Some(data.len())).then_some(Self {
            width,
            height,
            data,
        })
    }

    /// Width in pixels.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Height in pixels.
    pub fn height(&self) -> usize {
        self.height
    }

    /// The disparity at `(x, y)`, `None` if invalid. Panics if out of bounds.
    pub fn get(&self, x: usize, y: usize) -> Option<f32> {
        assert!(x < self.width && y < self.height);
        let d = self.data[y * self.width + x];
        is_valid(d).then_some(d)
    }

    /// Row `y`.
    pub fn row(&self, y: usize) -> &[f32] {
        &self.data[y * self.width..(y + 1) * self.width]
    }

    /// All values, row-major.
    pub fn as_slice(&self) -> &[f32] {
        &self.data
    }

    /// All values, row-major, mutable.
    pub fn as_mut_slice(&mut self) -> &mut [f32] {
        &mut self.data
    }

    /// Share of valid pixels, 0 to 1.
    pub fn density(&self) -> f64 {
        if self.data.is_empty() {
            return 0.0;
        }
        self.data.iter().filter(|d| is_valid(**d)).count() as f64 / self.data.len() as f64
    }
}

/// How far a pixel's disparity can be trusted, per pixel of the last frame
/// ([`crate::Matcher::confidence`]).
///
/// The steering side can weigh them differently: a plane-filled or hole-filled pixel is an
/// inference, not a measurement.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
#[repr(u8)]
pub enum Confidence {
    /// No disparity ([`crate::INVALID`]).
    #[default]
    Invalid = 0,
    /// Matched, and left valid by every check (texture, uniqueness, left-right, speckles).
    Measured = 1,
    /// Filled by the segmentation stage from a supported plane.
    Filled = 2,
    /// Filled by scanline hole filling ([`crate::PostParams::fill_holes`]).
    HoleFilled = 3,
}
