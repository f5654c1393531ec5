//! The borrowed disparity map a decision reads, and the invalid-value convention.

use thiserror::Error;

/// Whether `d` is a real disparity: finite and non-negative.
///
/// The same convention as the stereo crate's `is_valid` (which writes `INVALID = -1.0`);
/// MiddEval3's `inf` is invalid too. Invalid pixels never count as close.
#[inline]
pub fn is_valid(d: f32) -> bool {
    d >= 0.0 && d.is_finite()
}

/// A row-major disparity map borrowed from its owner, with the search range's maximum.
///
/// `data[y * width + x]` is the disparity at column `x`, row `y` (stride = width).
#[derive(Debug, Clone, Copy)]
pub struct DisparityView<'a> {
    data: &'a [f32],
    width: usize,
    height: usize,
    max_disp: f32,
}

impl<'a> DisparityView<'a> {
    /// Wraps `data` as a `width x height` map whose disparities lie in `0..=max_disp`.
    ///
    /// `max_disp` is the upper end of the matcher's search range (the stereo crate's
    /// `DisparityRange::max()`, MiddEval3's `ndisp`): the close threshold is a fraction of it.
    /// Refuses `data.len() != width * height`, an empty map and a `max_disp` that is not a
    /// positive finite number.
    pub fn new(
        data: &'a [f32],
        width: usize,
        height: usize,
        max_disp: f32,
    ) -> Result<Self, MapError> {
        if width == 0 || height == 0 {
            return Err(MapError::Empty { width, height });
        }
        if width.checked_mul(height) != Some(data.len()) {
            return Err(MapError::SizeMismatch {
                width,
                height,
                len: data.len(),
            });
        }
        if !(max_disp.is_finite() && max_disp > 0.0) {
            return Err(MapError::MaxDisparity { max_disp });
        }
        Ok(Self {
            data,
            width,
            height,
            max_disp,
        })
    }

    /// Columns.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Rows.
    pub fn height(&self) -> usize {
        self.height
    }

    /// The search range's maximum disparity.
    pub fn max_disp(&self) -> f32 {
        self.max_disp
    }

    /// The row-major values.
    pub fn data(&self) -> &'a [f32] {
        self.data
    }

    /// Row `y`.
    pub(crate) fn row(&self, y: usize) -> &'a [f32] {
        &self.data[y * self.width..(y + 1) * self.width]
    }
}

/// A disparity map (or the memory given with it) that cannot be decided on.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum MapError {
    /// The data does not hold `width * height` values.
    #[error("disparity map of {width}x{height} needs {} values, got {len}", width.saturating_mul(*height))]
    SizeMismatch {
        /// Columns claimed.
        width: usize,
        /// Rows claimed.
        height: usize,
        /// Values given.
        len: usize,
    },
    /// A map without pixels.
    #[error("disparity map of {width}x{height} is empty")]
    Empty {
        /// Columns claimed.
        width: usize,
        /// Rows claimed.
        height: usize,
    },
    /// The maximum disparity is not a positive finite number.
    #[error("maximum disparity must be a positive finite number, got {max_disp}")]
    MaxDisparity {
        /// The value given.
        max_disp: f32,
    },
    /// Fewer columns than regions.
    #[error("disparity map is {width} columns wide, too narrow for {regions} regions")]
    TooNarrow {
        /// Columns of the map.
        width: usize,
        /// Regions configured.
        regions: usize,
    },
    /// The remembered nearness does not have one value per region.
    #[error("memory has {got} values, expected one per region ({expected})")]
    MemoryLength {
        /// Regions configured.
        expected: usize,
        /// Values given.
        got: usize,
    },
}
