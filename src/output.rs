//! Shared output helpers for subcommands.

use std::path::Path;

use anyhow::Result;
use stereo::{DisparityMap, MatchParams};
use stereopilot_io as sio;

/// Writes the grey or colour-mapped picture of a disparity map, scaled to the search range.
pub fn write_picture(
    path: &Path,
    map: &DisparityMap,
    params: &MatchParams,
    color: bool,
) -> Result<()> {
    let max = params.range.max() as f32;
    if color {
        sio::write_png_rgb(path, &sio::colorize(map, max))?;
    } else {
        sio::write_png_gray(path, &sio::grayscale(map, max))?;
    }
    Ok(())
}
