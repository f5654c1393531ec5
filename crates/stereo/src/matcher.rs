//! The matcher: built once for an image size, then run on every frame without allocating.

use thiserror::Error;

use crate::cost::{Sad, Ssd};
use crate::dense::{self, DenseScratch};
use crate::disparity::DisparityMap;
use crate::grid::{self, GridScratch};
use crate::image::ImageView;
use crate::params::{ConfigError, Cost, MatchParams, Mode};

/// Why a frame could not be matched.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum MatchError {
    /// An image or the output does not have the size the matcher was built for.
    #[error("{what} is {got_w}x{got_h}, but the matcher was built for {want_w}x{want_h}")]
    SizeMismatch {
        /// Which buffer: "left image", "right image" or "output".
        what: &'static str,
        /// Its width.
        got_w: usize,
        /// Its height.
        got_h: usize,
        /// Expected width.
        want_w: usize,
        /// Expected height.
        want_h: usize,
    },
}

#[derive(Debug)]
enum Engine {
    Dense(DenseScratch),
    Grid(GridScratch),
}

/// A block matcher for one image size and one set of parameters.
///
/// ```
/// use stereo::{DisparityMap, DisparityRange, GrayImage, MatchParams, Matcher, Window};
/// let img = GrayImage::from_vec(64, 16, (0..1024).map(|i| (i * 37 % 251) as u8).collect()).unwrap();
/// let params = MatchParams {
///     window: Window::new(5)?,
///     range: DisparityRange::new(0, 16)?,
///     ..MatchParams::default()
/// };
/// let mut matcher = Matcher::new(params, 64, 16)?;
/// let mut out = DisparityMap::new(64, 16);
/// matcher.compute(&img.view(), &img.view(), &mut out)?;
/// assert_eq!(out.get(32, 8), Some(0.0)); // identical views: zero disparity
/// assert_eq!(out.get(0, 8), None); // the window leaves the image: invalid
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
#[derive(Debug)]
pub struct Matcher {
    params: MatchParams,
    width: usize,
    height: usize,
    engine: Engine,
}

impl Matcher {
    /// Validates `params` for `width x height` images and allocates all scratch memory.
    pub fn new(params: MatchParams, width: usize, height: usize) -> Result<Self, ConfigError> {
        params.validate_for(width, height)?;
        let engine = match params.mode {
            Mode::Dense => Engine::Dense(DenseScratch::new(&params, width)),
            Mode::Grid => Engine::Grid(GridScratch::new(&params, width, height)),
        };
        Ok(Self {
            params,
            width,
            height,
            engine,
        })
    }

    /// The parameters this matcher was built with.
    pub fn params(&self) -> &MatchParams {
        &self.params
    }

    /// The image size this matcher was built for, `(width, height)`.
    pub fn size(&self) -> (usize, usize) {
        (self.width, self.height)
    }

    /// Matches a rectified pair into `out` (left-image disparities). Checks only sizes.
    pub fn compute(
        &mut self,
        left: &ImageView,
        right: &ImageView,
        out: &mut DisparityMap,
    ) -> Result<(), MatchError> {
        self.check("left image", left.width(), left.height())?;
        self.check("right image", right.width(), right.height())?;
        self.check("output", out.width(), out.height())?;
        let p = &self.params;
        let out = out.as_mut_slice();
        match (&mut self.engine, p.cost) {
            (Engine::Dense(s), Cost::Sad) => dense::compute::<Sad>(p, s, left, right, out),
            (Engine::Dense(s), Cost::Ssd) => dense::compute::<Ssd>(p, s, left, right, out),
            (Engine::Grid(s), Cost::Sad) => grid::compute::<Sad>(p, s, left, right, out),
            (Engine::Grid(s), Cost::Ssd) => grid::compute::<Ssd>(p, s, left, right, out),
        }
        Ok(())
    }

    /// In grid mode, the block map of the last [`compute`](Self::compute): one disparity per
    /// `window x window` block, `ceil(width / window) x ceil(height / window)` blocks.
    /// `None` in dense mode.
    pub fn block_map(&self) -> Option<&DisparityMap> {
        match &self.engine {
            Engine::Grid(s) => Some(&s.blocks),
            Engine::Dense(_) => None,
        }
    }

    fn check(&self, what: &'static str, w: usize, h: usize) -> Result<(), MatchError> {
        if (w, h) == (self.width, self.height) {
            Ok(())
        } else {
            Err(MatchError::SizeMismatch {
                what,
                got_w: w,
                got_h: h,
                want_w: self.width,
                want_h: self.height,
            })
        }
    }
}
