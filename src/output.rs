//! Helpers shared by the subcommands that match image files and write pictures.

use std::path::Path;
use std::time::Instant;

use anyhow::{Result, bail};
use stereo::{DisparityMap, GrayImage, MatchParams};
use stereopilot_io as sio;

use crate::budget::{self, Budget};
use crate::device::{AnyMatcher, Device};

/// Reads an image file as grey, refusing one whose decoding would exceed the budget.
pub fn read_image(path: &Path, budget: Budget) -> Result<GrayImage> {
    Ok(sio::read_gray_limited(path, budget.bytes())?)
}

/// Reads a left/right pair of image files, checks that their sizes agree and that matching
/// them fits the memory budget, and matches them. Returns the map and the milliseconds spent
/// matching (not reading).
pub fn match_files(
    left: &Path,
    right: &Path,
    params: MatchParams,
    threads: u32,
    budget: Budget,
) -> Result<(DisparityMap, f64)> {
    let (map, ms, _) = match_files_on(Device::Cpu, left, right, params, threads, budget)?;
    Ok((map, ms))
}

/// [`match_files`] on the CPU or the GPU (the same checks first; on the GPU, the memory
/// budget is checked as for the CPU, which needs more of this machine's memory), and on the
/// GPU the adapter it ran on.
pub fn match_files_on(
    device: Device,
    left: &Path,
    right: &Path,
    params: MatchParams,
    threads: u32,
    budget: Budget,
) -> Result<(DisparityMap, f64, Option<String>)> {
    let l = read_image(left, budget)?;
    let r = read_image(right, budget)?;
    let (w, h) = (l.width(), l.height());
    if (r.width(), r.height()) != (w, h) {
        bail!(
            "left and right images differ in size: {} is {w}x{h}, {} is {}x{}",
            left.display(),
            right.display(),
            r.width(),
            r.height()
        );
    }
    params.validate_for(w, h)?;
    budget::check_matching(budget, &params, w, h, threads as usize, 0)?;
    let mut matcher = AnyMatcher::new(device, params, w, h, threads)?;
    let mut map = DisparityMap::new(w, h);
    let t = Instant::now();
    matcher.compute(&l.view(), &r.view(), &mut map)?;
    let ms = t.elapsed().as_secs_f64() * 1e3;
    Ok((map, ms, (device == Device::Gpu).then(|| matcher.runs_on())))
}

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

/// Refuses an output path that cannot be written (a missing folder, a folder, a device),
/// before any work starts; see [`stereopilot_io::check_output`].
pub fn check_output(p: &Path) -> Result<()> {
    sio::check_output(p)?;
    Ok(())
}
