//! Files and datasets for stereopilot: images, PFM disparity files, MiddEval3 scenes, the
//! bad-pixel metrics, and disparity pictures.
//!
//! Everything that touches the file system for the stereo pipeline lives here, so the
//! matching crate stays pure. Each reader comes in two forms, `decode_*` over bytes (used for
//! scenes embedded in the binary and in tests) and `read_*` over a path (errors name the
//! path). Writers never leave a partial file: they encode to memory, write a temporary file
//! beside the target and rename it into place.
#![deny(missing_docs)]

mod atomic;
pub mod draw;
mod error;
mod image_file;
mod metrics;
mod pfm;
mod picture;
mod scene;

pub use atomic::{Destination, check_output, write_atomic};
pub use error::IoError;
pub use image_file::{
    DEFAULT_IMAGE_BUDGET, decode_gray, decode_gray_limited, read_gray, read_gray_limited,
    write_png_gray, write_png_rgb,
};
pub use metrics::{Metrics, THRESHOLDS, evaluate, scored_pixels};
pub use pfm::{Pfm, decode_pfm, encode_pfm, read_pfm, read_pfm_disparity, write_pfm};
pub use picture::{RgbImage, colorize, grayscale, side_by_side};
pub use scene::{Calib, SCENE_FILES, Scene};
