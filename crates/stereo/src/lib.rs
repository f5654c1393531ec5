//! Pure stereo matching for stereopilot: two rectified grey images in, a disparity map out.
//!
//! This crate does no I/O and prints nothing; files, cameras and the command line live
//! elsewhere. It spawns no threads unless asked: [`Matcher::with_threads`] gives a matcher
//! its own thread pool, which every mode then splits its frame across, with results
//! identical to one thread. Its shape follows from running on a small robot:
//!
//! * **Validated once, run many times.** [`MatchParams`] holds every setting with a documented
//!   default; its types cannot hold nonsense ([`Window`] is odd, [`DisparityRange`] is
//!   non-empty). [`Matcher::new`] checks them against an image size and allocates all scratch
//!   memory; [`Matcher::compute`] then checks only image sizes and allocates nothing, so a
//!   frame loop has predictable latency.
//! * **Borrowed, strided input.** [`ImageView`] reads camera buffers in place, padded rows and
//!   all, and is validated when built.
//! * **Both matchers of the original design.** [`Mode::Dense`] gives every pixel the
//!   disparity of a window centred on it, with running sums so the window size does not
//!   change the cost; [`Mode::Grid`] gives each window-sized block one disparity, the
//!   original robot's speed trick.
//! * **Plain surfaces filled only where the evidence holds.** [`segment`] segments the left
//!   image (Felzenszwalb-Huttenlocher on the grey values, at half resolution: one counting
//!   sort and one union-find pass, and segments that follow the image, so a plain wall is
//!   one segment however large) and fills a sparsely measured segment from a plane fitted
//!   robustly to the valid disparities in and around it, only where the fit is supported;
//!   [`Matcher::confidence`] says which pixels were measured and which inferred.
//! * **A reference for every kernel.** [`reference`] holds naive implementations that define
//!   the results; property tests check the fast kernels against them bit for bit.
//!
//! Disparities are `f32` left-image disparities in pixels; [`INVALID`] marks pixels with none.
#![deny(missing_docs)]

mod cost;
mod dense;
#[cfg(target_arch = "x86_64")]
mod dense_avx2;
#[cfg(target_arch = "aarch64")]
mod dense_neon;
mod disparity;
mod grid;
mod image;
mod matcher;
mod params;
mod post;
mod prepare;
pub mod reference;
pub mod segment;
mod select;
pub mod sgm;
mod sgm_cost;
#[cfg(target_arch = "aarch64")]
mod sgm_neon;
mod sgm_rows;
pub mod synthetic;

pub use disparity::{DisparityMap, INVALID, is_valid};
pub use image::{GrayImage, ImageError, ImageView, luma601};
pub use matcher::{MatchError, Matcher, MemoryEstimate};
pub use params::{
    CensusWindow, ConfigError, Cost, DisparityRange, MatchParams, Mode, PostParams, Prefilter,
    Speckle, Subpixel, Window,
};
pub use segment::{Confidence, SegmentParams};
