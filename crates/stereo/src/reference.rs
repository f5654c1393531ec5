//! Naive reference matchers: the definition the fast kernels are tested against.
//!
//! Written for clarity, not speed: every window cost is summed from scratch, so these cost
//! O(width x height x disparities x window^2). Border rules are the ones documented in
//! [`crate::dense`] and [`crate::grid`]; ties go to the smallest disparity.

use crate::cost::pixel_cost;
use crate::disparity::{DisparityMap, INVALID};
use crate::grid::blocks_along;
use crate::image::ImageView;
use crate::params::{ConfigError, MatchParams, Mode};

/// Dense matching, one disparity per pixel.
pub fn dense(
    params: &MatchParams,
    left: &ImageView,
    right: &ImageView,
) -> Result<DisparityMap, ConfigError> {
    let (w, h) = (left.width(), left.height());
    params.validate_for(w, h)?;
    let r = params.window.radius();
    let (dmin, dmax) = (params.range.min() as usize, params.range.max() as usize);
    let mut out = DisparityMap::new(w, h);
    for y in 0..h {
        for x in r..w {
            let mut best: Option<(u32, usize)> = None;
            // Clamped search: the right window x-d-r.. must start inside the image.
            for d in (dmin..dmax).take_while(|&d| d + r <= x) {
                let mut c = 0;
                // The window, clipped to the image.
                for yy in y.saturating_sub(r)..=(y + r).min(h - 1) {
                    for xx in x - r..=(x + r).min(w - 1) {
                        c += pixel_cost(params.cost, left.get(xx, yy), right.get(xx - d, yy));
                    }
                }
                if best.is_none_or(|(bc, _)| c < bc) {
                    best = Some((c, d));
                }
            }
            out.as_mut_slice()[y * w + x] = best.map_or(INVALID, |(_, d)| d as f32);
        }
    }
    Ok(out)
}

/// Grid matching: returns `(block map, full-size map)`.
pub fn grid(
    params: &MatchParams,
    left: &ImageView,
    right: &ImageView,
) -> Result<(DisparityMap, DisparityMap), ConfigError> {
    let (w, h) = (left.width(), left.height());
    params.validate_for(w, h)?;
    let n = params.window.size();
    let (dmin, dmax) = (params.range.min() as usize, params.range.max() as usize);
    let (bw, bh) = (blocks_along(w, n), blocks_along(h, n));
    let mut blocks = DisparityMap::new(bw, bh);
    let mut full = DisparityMap::new(w, h);
    for by in 0..bh {
        for bx in 0..bw {
            let (x0, y0) = (bx * n, by * n);
            let mut best: Option<(u32, usize)> = None;
            for d in (dmin..dmax).take_while(|&d| d <= x0) {
                let mut c = 0;
                for y in y0..(y0 + n).min(h) {
                    for x in x0..(x0 + n).min(w) {
                        c += pixel_cost(params.cost, left.get(x, y), right.get(x - d, y));
                    }
                }
                if best.is_none_or(|(bc, _)| c < bc) {
                    best = Some((c, d));
                }
            }
            let v = best.map_or(INVALID, |(_, d)| d as f32);
            blocks.as_mut_slice()[by * bw + bx] = v;
            for y in y0..(y0 + n).min(h) {
                for x in x0..(x0 + n).min(w) {
                    full.as_mut_slice()[y * w + x] = v;
                }
            }
        }
    }
    Ok((blocks, full))
}

/// Either reference, chosen by `params.mode`; returns the full-size map.
pub fn compute(
    params: &MatchParams,
    left: &ImageView,
    right: &ImageView,
) -> Result<DisparityMap, ConfigError> {
    match params.mode {
        Mode::Dense => dense(params, left, right),
        Mode::Grid => grid(params, left, right).map(|(_, full)| full),
    }
}
