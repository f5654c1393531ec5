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
//!
//! The source is laid out as the pipeline, and imports point one way, down it (checked by
//! `scripts/stereo-imports.py` in the test command): `base` (parameters, images, maps,
//! threads, CPU detection: imports nothing of the pipeline), `prepare` (prefilter, census,
//! integral images, reversed rows), `cost` (per-pixel costs, ZNCC, SGM costs), `select` (the
//! winner, uniqueness, sub-pixel), `aggregate` (dense box sums, grid blocks, SGM paths, with
//! their AVX2 and NEON kernels as children), `post` (speckles, the segment fill, holes), and
//! `matcher`, which composes them; [`reference`] stands beside them. `docs/architecture.md`
//! draws the tree.
#![deny(missing_docs)]

mod aggregate;
mod base;
mod cost;
mod matcher;
pub mod method;
mod post;
mod prepare;
pub mod reference;
mod select;
pub mod synthetic;

pub use aggregate::sgm;
pub use post::segment;

pub use base::disparity::{DisparityMap, INVALID, is_valid};
pub use base::error::MatchError;
pub use base::image::{GrayImage, ImageError, ImageView, luma601};
pub use base::params::{
    CensusWindow, ConfigError, Cost, DisparityRange, MatchParams, Mode, PostParams, Prefilter,
    Speckle, Subpixel, Window,
};
pub use matcher::{Matcher, MemoryEstimate};
pub use segment::{Confidence, SegmentParams};

/// Which vector unit the matching kernels use on this CPU, and whether that is the fast
/// path: AVX2 where the CPU has it (x86-64 picks at run time), NEON on AArch64, on 32-bit
/// ARM the portable kernels as the compiler vectorised them, else portable code.
pub fn vector_unit() -> (bool, String) {
    #[cfg(target_arch = "x86_64")]
    {
        if base::cpu::detect_avx2() {
            (true, "x86-64 with AVX2: the AVX2 kernels run".into())
        } else {
            (
                false,
                "x86-64 without AVX2: the portable (SSE2) kernels run, about half as fast".into(),
            )
        }
    }
    #[cfg(target_arch = "aarch64")]
    {
        (true, "AArch64: the NEON kernels run".into())
    }
    // `target_feature = "neon"` is unstable on 32-bit ARM, so stable Rust cannot see it
    // here even where the build enables it (.cargo/config.toml does for armv7).
    #[cfg(target_arch = "arm")]
    {
        (
            true,
            "32-bit ARM: the portable kernels, vectorised by the compiler for the build's target features (NEON in the project's armv7 build)".into(),
        )
    }
    #[cfg(not(any(target_arch = "x86_64", target_arch = "aarch64", target_arch = "arm")))]
    {
        (
            false,
            "no vector kernels for this CPU: portable code".into(),
        )
    }
}
