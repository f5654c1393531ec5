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
    /// The smallest disparity leaves no column of the image that can be matched.
    #[error(
        "disparity range starts at {min}, which leaves no column of a {width}-pixel-wide image to match (the leftmost min + window radius columns cannot be)"
    )]
    NoMatchableColumn {
        /// Smallest disparity searched.
        min: u32,
        /// Image width.
        width: usize,
    },
    /// A buffer could not be allocated.
    #[error("out of memory: {what} needs {bytes} bytes")]
    OutOfMemory {
        /// Which buffer.
        what: &'static str,
        /// Its size.
        bytes: u64,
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
    /// A census window whose code does not fit in 64 bits, or with an even side.
    #[error(
        "census window {width}x{height} is invalid: sides must be odd and width x height - 1 at most 64 bits"
    )]
    BadCensusWindow {
        /// Census window width.
        width: u32,
        /// Census window height.
        height: u32,
    },
    /// The x-Sobel prefilter serves SAD, SSD and ZNCC, not census.
    #[error("the x-Sobel prefilter applies to SAD, SSD and ZNCC only, not {0:?}")]
    PrefilterNeedsSadSsd(Cost),
    /// An option that the chosen mode does not support.
    #[error("{option} is not available in {mode:?} mode")]
    NotInMode {
        /// The option.
        option: &'static str,
        /// The mode.
        mode: Mode,
    },
    /// A post-processing value out of range.
    #[error("{what} is {value}, expected {expected}")]
    BadPost {
        /// Which setting.
        what: &'static str,
        /// The value given.
        value: String,
        /// What is allowed.
        expected: &'static str,
    },
    /// SGM penalties that cannot work.
    #[error(transparent)]
    Sgm(#[from] crate::base::sgm_params::SgmError),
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
        } else if side.is_multiple_of(2) {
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
    /// Census transform, compared by Hamming distance, summed over the window: robust to
    /// brightness differences between the cameras.
    Census,
    /// Zero-mean normalised cross-correlation over the window (the original design's
    /// "variance normalised correlation"), as the cost `1 - zncc` in units of 1/1024.
    Zncc,
}

/// A census window: odd sides, at most 64 neighbours (default 9x7, 62 bits).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct CensusWindow {
    width: u8,
    height: u8,
}

impl CensusWindow {
    /// Validates odd sides with `width * height - 1 <= 64`.
    pub const fn new(width: u32, height: u32) -> Result<Self, ConfigError> {
        // Checked: `3 x 2863311531` wraps to 65 in u32 arithmetic.
        let fits = match width.checked_mul(height) {
            Some(n) => n <= 65,
            None => false,
        };
        if !fits || width.is_multiple_of(2) || height.is_multiple_of(2) {
            Err(ConfigError::BadCensusWindow { width, height })
        } else {
            // Both sides are at most 65 here, so the casts are exact.
            Ok(Self {
                width: width as u8,
                height: height as u8,
            })
        }
    }

    /// Width.
    pub const fn width(self) -> usize {
        self.width as usize
    }

    /// Height.
    pub const fn height(self) -> usize {
        self.height as usize
    }

    /// Bits in a code: neighbours excluding the centre.
    pub const fn bits(self) -> u32 {
        (self.width as u32) * (self.height as u32) - 1
    }
}

impl Default for CensusWindow {
    /// 9x7.
    fn default() -> Self {
        Self {
            width: 9,
            height: 7,
        }
    }
}

/// An image prefilter applied before SAD or SSD.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum Prefilter {
    /// Raw grey values.
    #[default]
    None,
    /// Horizontal Sobel response clipped to +-31 and offset by 31, as OpenCV's StereoBM does:
    /// removes brightness offsets and emphasises vertical edges. Under ZNCC it also cancels
    /// slow gain changes across the image (a vignette), which become offsets in the gradient.
    XSobel,
}

/// Sub-pixel refinement of the winning disparity.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum Subpixel {
    /// Integer disparities.
    #[default]
    None,
    /// Parabola through the costs at `d - 1, d, d + 1`.
    Parabola,
    /// Equiangular (V-shaped) fit through the same three costs.
    Equiangular,
}

/// The speckle filter: connected regions (4-neighbours whose disparities differ by at most
/// `max_diff`) of at most `max_size` pixels are invalidated.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Speckle {
    /// Largest region size removed, in pixels.
    pub max_size: usize,
    /// Largest disparity step within a region, in pixels.
    pub max_diff: f32,
}

/// Post-processing, applied in this order:
///
/// 1. texture threshold (with optional x-widening),
/// 2. winner-take-all with uniqueness,
/// 3. sub-pixel fit,
/// 4. left-right check,
/// 5. speckle filter,
/// 6. segmentation-guided plane fill ([`crate::segment`]), which sees what 1 to 5 left valid,
/// 7. hole filling.
///
/// Every step is off by default.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PostParams {
    /// A pixel whose window has a mean absolute horizontal gradient below this many grey
    /// levels is textureless: invalid, unless widening finds detail. `0` (default) is off.
    pub texture_threshold: f32,
    /// The original design's remedy for textureless windows: widen the window along x, one
    /// column each side at a time, up to `widen` times its width, until its mean gradient
    /// reaches the threshold (the search range shrinks to keep the wider right window inside
    /// the image). `0` or `1` (default) is off. Dense mode only; needs a texture threshold.
    pub widen: u32,
    /// Uniqueness margin in percent: the best cost must be lower than every cost outside
    /// `best +- 1` by this margin, else the pixel is invalid (repeated texture). `0`
    /// (default) is off.
    pub uniqueness: u32,
    /// Sub-pixel fit. Default: none.
    pub subpixel: Subpixel,
    /// Left-right consistency: the right image's winner for the matched pixel must agree
    /// within this many pixels, else the pixel is invalid (occlusions). `None` (default) is
    /// off. Dense and SGM modes.
    pub lr_check: Option<u32>,
    /// Speckle removal. `None` (default) is off. Dense and SGM modes.
    pub speckle: Option<Speckle>,
    /// Segmentation-guided fill: sparsely measured segments of the left image get the
    /// disparities of a plane fitted to the valid pixels in and around them, where the fit is
    /// supported ([`crate::segment`]). `None` (default) is off. Every mode.
    pub segments: Option<SegmentParams>,
    /// Fill invalid pixels from the farther (smaller) of the nearest valid neighbours on the
    /// scanline, for a dense map. Default: off.
    pub fill_holes: bool,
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
    /// Semi-global matching: a cost volume (the cost summed over the window, normalised to
    /// 0..63) aggregated along 4 or 8 paths with penalties P1 and P2, then the same selection
    /// and post-processing as dense.
    Sgm,
}

/// Everything a [`crate::Matcher`] needs to know, with documented defaults.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MatchParams {
    /// Matching cost. Default: [`Cost::Sad`].
    pub cost: Cost,
    /// Census window, for [`Cost::Census`]. Default: 9x7.
    pub census: CensusWindow,
    /// Prefilter for SAD, SSD and ZNCC. Default: none.
    pub prefilter: Prefilter,
    /// Window (dense) or block (grid) side. Default: 9.
    pub window: Window,
    /// Disparities searched. Default: `0..64`.
    pub range: DisparityRange,
    /// Dense, grid or SGM. Default: [`Mode::Dense`].
    pub mode: Mode,
    /// SGM penalties and paths, for [`Mode::Sgm`]. Default: see [`crate::sgm::SgmParams`].
    pub sgm: crate::base::sgm_params::SgmParams,
    /// Post-processing. Default: none.
    pub post: PostParams,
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
        if self.prefilter != Prefilter::None && self.cost == Cost::Census {
            return Err(ConfigError::PrefilterNeedsSadSsd(self.cost));
        }
        let p = &self.post;
        let bad = |what, value: f64, expected| {
            Err(ConfigError::BadPost {
                what,
                value: value.to_string(),
                expected,
            })
        };
        if !(p.texture_threshold >= 0.0 && p.texture_threshold.is_finite()) {
            return bad(
                "texture threshold",
                p.texture_threshold as f64,
                "a number >= 0",
            );
        }
        if p.widen > 1 && p.texture_threshold == 0.0 {
            return bad(
                "widen",
                p.widen as f64,
                "0 or 1 without a texture threshold",
            );
        }
        if p.widen > 8 {
            return bad("widen", p.widen as f64, "at most 8 (times the window)");
        }
        if p.uniqueness >= 100 {
            return bad("uniqueness", p.uniqueness as f64, "a percentage below 100");
        }
        if let Some(s) = p.speckle
            && !(s.max_diff >= 0.0 && s.max_diff.is_finite())
        {
            return bad("speckle range", s.max_diff as f64, "a number >= 0");
        }
        if let Some(s) = &p.segments {
            s.validate()?;
        }
        let not_in = |option| {
            Err(ConfigError::NotInMode {
                option,
                mode: self.mode,
            })
        };
        match self.mode {
            Mode::Grid if p.widen > 1 => return not_in("x-widening"),
            Mode::Grid if p.lr_check.is_some() => return not_in("the left-right check"),
            Mode::Grid if p.speckle.is_some() => return not_in("the speckle filter"),
            Mode::Sgm if p.widen > 1 => return not_in("x-widening"),
            Mode::Sgm => {
                self.sgm.validate()?;
                self.sgm
                    .check_max_cost(crate::base::sgm_params::SGM_MAX_COST)?;
            }
            _ => {}
        }
        if self.window.size() > width || self.window.size() > height {
            return Err(ConfigError::WindowLargerThanImage {
                window: self.window.size() as u32,
                width,
                height,
            });
        }
        // The first column that can be matched: dense and SGM need `x - radius >= min`, a
        // grid block its left column `x0 >= min` (and block starts are multiples of the side).
        let min = self.range.min as usize;
        let n = self.window.size();
        let matchable = match self.mode {
            Mode::Grid => (width - 1) / n * n >= min,
            _ => min + self.window.radius() < width,
        };
        if !matchable {
            return Err(ConfigError::NoMatchableColumn {
                min: self.range.min,
                width,
            });
        }
        Ok(())
    }
}

/// Scored samples per RANSAC hypothesis: hypotheses are ranked on at most this many samples,
/// evenly spaced in the segment's sample list, so a large segment costs no more per draw
/// than a small one.
pub const SCORE_SAMPLES: usize = 32;

/// Judged samples per segment: the winning hypothesis is refitted and judged (inliers,
/// their share and extent) on at most this many samples, evenly spaced. A few hundred
/// samples pin a plane down as well as thousands, and a big segment then costs no more
/// than a middling one.
pub const JUDGE_SAMPLES: usize = 512;

/// The segmentation-guided fill's settings, each with its default (see [`crate::segment`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SegmentParams {
    /// FH's scale `k`: larger merges more (bigger segments). Default 200: at 320x240 a plain
    /// wall stays one segment while an edge of a few grey levels between two large regions
    /// stays an edge (on the shared Middlebury scenes 100 and 400 fill less or worse).
    pub k: u32,
    /// Segments smaller than this many half-resolution nodes (2x2 pixels each) are merged
    /// into a neighbour. Default 30 (120 pixels): a segment must be large enough to hold a
    /// plane's worth of samples.
    pub min_size: u32,
    /// Samples are taken from valid pixels up to this many half-resolution nodes (2 pixels
    /// each) outside a segment's border (left, right, above, below), as well as inside it.
    /// Default 2. `0`: inside only.
    pub reach: u32,
    /// A segment is a candidate only when fewer than this share of its pixels are valid.
    /// Default 1: every segment with an invalid pixel, since the support tests below
    /// decide better than the share measured does (on the shared Middlebury scenes 0.5
    /// fills a third fewer pixels, no more accurately). Lower it to leave well-measured
    /// segments' holes (occlusions, mostly) to later stages.
    pub max_measured: f32,
    /// Fewest inliers a plane needs (node samples, one per 2x2 block). Default 20.
    pub min_inliers: u32,
    /// Smallest share of the samples that must be inliers: a segment whose samples come
    /// from two depths (a depth discontinuity) has a low share and is refused. Default 0.9
    /// (0.8 fills 2% more of the pixels, but one in six of those is more than 2 px off).
    pub min_share: f32,
    /// A sample within this many pixels of the plane is an inlier. Default 1.
    pub tolerance: f32,
    /// RANSAC draws (triples of samples) per segment. Default 16: with the 0.9 share a plane
    /// needs to be accepted, a draw is all inliers with probability 0.73 or more, so 16
    /// draws all miss with probability below `1e-9`.
    pub iterations: u32,
    /// Pixels filled may lie this many pixels outside the inliers' bounding box (never
    /// outside the segment). Default 0: no extrapolation past the evidence.
    pub margin: u32,
}

impl Default for SegmentParams {
    fn default() -> Self {
        Self {
            k: 200,
            min_size: 30,
            reach: 2,
            max_measured: 1.0,
            min_inliers: 20,
            min_share: 0.9,
            tolerance: 1.0,
            iterations: 16,
            margin: 0,
        }
    }
}

impl SegmentParams {
    /// Largest [`reach`](Self::reach): samples come from near the border, not across the image.
    pub const MAX_REACH: u32 = 16;
    /// Largest [`iterations`](Self::iterations).
    pub const MAX_ITERATIONS: u32 = 4096;

    /// Checks every value, naming the first one out of range.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let bad = |what, value: f64, expected| {
            Err(ConfigError::BadPost {
                what,
                value: value.to_string(),
                expected,
            })
        };
        if self.min_size == 0 {
            return bad("segment min size", 0.0, "at least 1 pixel");
        }
        if self.reach > Self::MAX_REACH {
            return bad("segment reach", self.reach as f64, "at most 16 nodes");
        }
        if !(0.0..=1.0).contains(&self.max_measured) {
            return bad(
                "segment max measured share",
                self.max_measured as f64,
                "a share from 0 to 1",
            );
        }
        if self.min_inliers < 3 {
            return bad(
                "segment min inliers",
                self.min_inliers as f64,
                "at least 3 (a plane)",
            );
        }
        if !(self.min_share > 0.0 && self.min_share <= 1.0) {
            return bad(
                "segment inlier share",
                self.min_share as f64,
                "a share above 0, at most 1",
            );
        }
        if !(self.tolerance > 0.0 && self.tolerance.is_finite()) {
            return bad(
                "segment tolerance",
                self.tolerance as f64,
                "a number of pixels > 0",
            );
        }
        if self.iterations == 0 || self.iterations > Self::MAX_ITERATIONS {
            return bad(
                "segment iterations",
                self.iterations as f64,
                "1 to 4096 draws",
            );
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

    proptest::proptest! {
        /// Whatever a constructor accepts describes itself exactly as given: no value is
        /// wrapped or truncated on the way in (`3x2863311531` once became census 3x171).
        #[test]
        fn accepted_parameters_are_exactly_what_was_given(
            a in proptest::prop_oneof![0u32..80, proptest::num::u32::ANY],
            b in proptest::prop_oneof![0u32..80, proptest::num::u32::ANY],
        ) {
            if let Ok(c) = CensusWindow::new(a, b) {
                proptest::prop_assert_eq!((c.width() as u64, c.height() as u64), (a as u64, b as u64));
                proptest::prop_assert_eq!(c.bits() as u64, a as u64 * b as u64 - 1);
                proptest::prop_assert!(c.bits() <= 64);
            }
            if let Ok(w) = Window::new(a) {
                proptest::prop_assert_eq!(w.size() as u64, a as u64);
            }
            if let Ok(r) = DisparityRange::new(a, b) {
                proptest::prop_assert_eq!((r.min(), r.max(), r.count() as u64), (a, b, (b - a) as u64));
            }
        }
    }

    #[test]
    fn overflowing_census_windows_are_refused() {
        for (w, h) in [
            (3, 2_863_311_531),
            (641, 6_700_417),
            (u32::MAX, u32::MAX),
            (67, 1),
        ] {
            assert!(CensusWindow::new(w, h).is_err(), "{w}x{h}");
        }
        assert!(CensusWindow::new(1, 65).is_ok());
    }

    #[test]
    fn a_range_must_leave_a_column_to_match() {
        let at = |min: u32, mode: Mode| MatchParams {
            window: Window::new(9).unwrap(),
            range: DisparityRange::new(min, min + 10).unwrap(),
            mode,
            ..Default::default()
        };
        // Dense: x - 4 >= min for some x < 384.
        assert!(at(379, Mode::Dense).validate_for(384, 20).is_ok());
        let e = at(380, Mode::Dense).validate_for(384, 20).unwrap_err();
        assert_eq!(
            e,
            ConfigError::NoMatchableColumn {
                min: 380,
                width: 384
            }
        );
        assert!(at(1000, Mode::Sgm).validate_for(384, 20).is_err());
        assert!(at(100_000_000, Mode::Dense).validate_for(384, 20).is_err());
        // Grid: the last block starts at 378.
        assert!(at(378, Mode::Grid).validate_for(384, 20).is_ok());
        assert!(at(379, Mode::Grid).validate_for(384, 20).is_err());
    }
}
