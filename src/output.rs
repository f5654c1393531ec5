//! Helpers shared by the subcommands that match image files and write pictures.

use std::path::Path;
use std::time::Instant;

use anyhow::{Result, bail};
use stereo::{DisparityMap, MatchParams, Matcher};
use stereopilot_io as sio;

/// Reads a left/right pair of image files, checks that their sizes agree and matches them.
/// Returns the map and the milliseconds spent matching (not reading).
pub fn match_files(
    left: &Path,
    right: &Path,
    params: MatchParams,
    threads: u32,
) -> Result<(DisparityMap, f64)> {
    let l = sio::read_gray(left)?;
    let r = sio::read_gray(right)?;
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
    let mut matcher = Matcher::new(params, w, h)?.with_threads(threads as usize);
    let mut map = DisparityMap::new(w, h);
    let t = Instant::now();
    matcher
        .compute(&l.view(), &r.view(), &mut map)
        .map_err(|e| crate::Internal(e.to_string()))?;
    Ok((map, t.elapsed().as_secs_f64() * 1e3))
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

/// Refuses an output file whose folder does not exist, before any work starts.
pub fn check_output_dir(p: &Path) -> Result<()> {
    if let Some(parent) = p.parent()
        && !parent.as_os_str().is_empty()
        && !parent.is_dir()
    {
        bail!(
            "{}: folder {} does not exist",
            p.display(),
            parent.display()
        );
    }
    Ok(())
}
