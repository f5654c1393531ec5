//! Matching parameters: types that carry their invariants, and the one parameter struct.
//!
//! Everything here is validated once, when a [`crate::Matcher`] is built; a matcher never
//! re-checks its parameters per frame.

use thiserror::Error;

/// Why a set of parameters was refused.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum ConfigError {
    /// Windows are centred on a pixel, so their side must be odd.
    #[error("window size {0} is even; it must be odd (1, 3, 5, ... 63)")]
    EvenWindow(u32),
    /// Window size outside 1..=63.
    #[error("window size {0} is out of range; it must be odd, from 1 to 63")]
    WindowOutOfRange(u32),
    /// `min >= max`.
    #[error("disparity range {min}..{max} is empty; the maximum must be greater than the minimum")]
    EmptyRange {
        /// Smallest disparity searched.
        min: u32,
        /// One past the largest disparity searched.
        max: u32,
    },
    /// `max - min` is wider than the image.
    #[error("disparity range {min}..{max} ({} disparities) is wider than the image width {width}", max - min)]
    RangeWiderThanImage {
        /// Smallest disparity searched.
        min: u32,
        /// One past the largest disparity searched.
        max: u32,
        /// Image width.
        width: usize,
    },
    /// The window does not fit in the image.
    #[error("window {window}x{window} does not fit in a {width}x{height} image")]
    WindowLargerThanImage {
        /// Window side.
        window: u32,
        /// Image width.
        width: usize,
        /// Image height.
        height: usize,
    },
    /// Zero width or height.
    #[error("empty image size {width}x{height}")]
    EmptyImage {
        /// Image width.
        width: usize,
        /// Image height.
        height: usize,
    },
}

/// An odd window side from 1 to 63: a window that cannot be even.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Window(u8);

impl Window {
    /// Largest supported side.
    pub const MAX: u32 = 63;

    /// Validates an odd side in `1..=63`.
    pub const fn new(side: u32) -> Result<Self, ConfigError> {
        if side == 0 || side > Self::MAX {
            Err(ConfigError::WindowOutOfRange(side))
        } else if side % 2 == 0 {
            Err(ConfigError::EvenWindow(side))
        } else {
            Ok(Self(side as u8))
        }
    }

    /// Side length in pixels.
    pub const fn size(self) -> usize {
        self.0 as usize
    }

    /// Pixels on each side of the centre: `(size - 1) / 2`.
    pub const fn radius(self) -> usize {
        (self.0 as usize - 1) / 2
    }
}

impl Default for Window {
    /// 9x9.
    fn default() -> Self {
        Self(9)
    }
}

/// The disparities searched: `min, min + 1, ..., max - 1` (half-open, like `min..max`).
///
/// `max - min` is the number of disparities, OpenCV's `numDisparities` and MiddEval3's
/// `ndisp` when `min` is 0.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct DisparityRange {
    min: u32,
    max: u32,
}

impl DisparityRange {
    /// Validates `min < max`. (Non-negative by type; the width check happens when a matcher
    /// is built for an image size.)
    pub const fn new(min: u32, max: u32) -> Result<Self, ConfigError> {
        if min >= max {
            Err(ConfigError::EmptyRange { min, max })
        } else {
            Ok(Self { min, max })
        }
    }

    /// Smallest disparity searched.
    pub const fn min(self) -> u32 {
        self.min
    }

    /// One past the largest disparity searched.
    pub const fn max(self) -> u32 {
        self.max
    }

    /// Number of disparities searched, `max - min`.
    pub const fn count(self) -> usize {
        (self.max - self.min) as usize
    }
}

impl Default for DisparityRange {
    /// `0..64`.
    fn default() -> Self {
        Self { min: 0, max: 64 }
    }
}

/// The matching cost between a left and a right window.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum Cost {
    /// Sum of absolute differences (the original design's choice).
    #[default]
    Sad,
    /// Sum of squared differences.
    Ssd,
}

/// How disparities are assigned.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum Mode {
    /// One disparity per pixel, from a window centred on it.
    #[default]
    Dense,
    /// The original design's speed trick: the image is tiled into window-sized blocks and each
    /// block gets one disparity.
    Grid,
}

/// Everything a [`crate::Matcher`] needs to know, with documented defaults.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct MatchParams {
    /// Matching cost. Default: [`Cost::Sad`].
    pub cost: Cost,
    /// Window (dense) or block (grid) side. Default: 9.
    pub window: Window,
    /// Disparities searched. Default: `0..64`.
    pub range: DisparityRange,
    /// Dense or grid. Default: [`Mode::Dense`].
    pub mode: Mode,
}

impl MatchParams {
    /// Checks that these parameters can match `width x height` images.
    pub fn validate_for(&self, width: usize, height: usize) -> Result<(), ConfigError> {
        if width == 0 || height == 0 {
            return Err(ConfigError::EmptyImage { width, height });
        }
        if self.range.count() > width {
            return Err(ConfigError::RangeWiderThanImage {
                min: self.range.min,
                max: self.range.max,
                width,
            });
        }
        if self.window.size() > width || self.window.size() > height {
            return Err(ConfigError::WindowLargerThanImage {
                window: self.window.size() as u32,
                width,
                height,
            });
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn window_must_be_odd_and_in_range() {
        assert_eq!(Window::new(0), Err(ConfigError::WindowOutOfRange(0)));
        assert_eq!(Window::new(8), Err(ConfigError::EvenWindow(8)));
        assert_eq!(Window::new(65), Err(ConfigError::WindowOutOfRange(65)));
        assert_eq!(Window::new(64), Err(ConfigError::WindowOutOfRange(64)));
        assert_eq!(Window::new(63).unwrap().radius(), 31);
        assert_eq!(Window::new(1).unwrap().radius(), 0);
    }

    #[test]
    fn range_must_be_non_empty_and_fit() {
        assert_eq!(
            DisparityRange::new(5, 5),
            Err(ConfigError::EmptyRange { min: 5, max: 5 })
        );
        let p = MatchParams {
            range: DisparityRange::new(0, 100).unwrap(),
            ..Default::default()
        };
        assert!(matches!(
            p.validate_for(99, 50),
            Err(ConfigError::RangeWiderThanImage { width: 99, .. })
        ));
        assert!(p.validate_for(100, 50).is_ok());
        let msg = p.validate_for(99, 50).unwrap_err().to_string();
        assert!(msg.contains("100 disparities"), "{msg}");
    }

    #[test]
    fn window_must_fit_image() {
        let p = MatchParams {
            window: Window::new(21).unwrap(),
            range: DisparityRange::new(0, 4).unwrap(),
            ..Default::default()
        };
        assert!(p.validate_for(30, 20).is_err());
        assert!(p.validate_for(30, 21).is_ok());
        assert!(p.validate_for(0, 21).is_err());
    }
}
