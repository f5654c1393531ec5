//! Dense block matching: one disparity per pixel from a window centred on it.
//!
//! Window costs are aggregated with running (box) sums, so a frame costs
//! O(width x height x disparities) whatever the window size:
//!
//! * `colsum[k][x]` holds the cost at disparity `min + k` summed over the window's rows in
//!   column `x`; moving down one row adds the entering row and subtracts the leaving one.
//! * Along a row the window sum slides the same way over `colsum`.
//! * Disparities are the outer loop and x the inner one, so every inner loop walks memory
//!   contiguously.
//!
//! Borders (documented behaviour, shared with the reference in [`crate::reference`]):
//! pixels whose window leaves the left image are [`INVALID`]. Near the left edge the search
//! range is clamped: pixel `x` searches only disparities `d <= x - radius`, so that the right
//! window stays inside the right image; if not even `min` fits, the pixel is [`INVALID`].

use crate::cost::PixelCost;
use crate::disparity::INVALID;
use crate::image::ImageView;
use crate::params::MatchParams;

/// Scratch for one image size, allocated once when the matcher is built.
#[derive(Debug)]
pub(crate) struct DenseScratch {
    colsum: Vec<u32>,
    best_cost: Vec<u32>,
    best_k: Vec<u32>,
}

impl DenseScratch {
    pub(crate) fn new(params: &MatchParams, width: usize) -> Self {
        Self {
            colsum: vec![0; params.range.count() * width],
            best_cost: vec![0; width],
            best_k: vec![0; width],
        }
    }
}

/// Moves the column sums down: adds the costs of row `add` and, if given, subtracts those of
/// row `sub`.
#[inline]
fn slide_rows<C: PixelCost>(
    colsum: &mut [u32],
    width: usize,
    dmin: usize,
    left: &ImageView,
    right: &ImageView,
    add: usize,
    sub: Option<usize>,
) {
    let (la, ra) = (left.row(add), right.row(add));
    for (k, cs) in colsum.chunks_exact_mut(width).enumerate() {
        let d = dmin + k;
        if d >= width {
            break;
        }
        let cs = &mut cs[d..];
        let (la, ra) = (&la[d..], &ra[..width - d]);
        match sub {
            None => {
                for ((c, &l), &r) in cs.iter_mut().zip(la).zip(ra) {
                    *c += C::cost(l, r);
                }
            }
            Some(sub) => {
                let (ls, rs) = (&left.row(sub)[d..], &right.row(sub)[..width - d]);
                for ((((c, &l), &r), &l0), &r0) in cs.iter_mut().zip(la).zip(ra).zip(ls).zip(rs) {
                    *c = *c + C::cost(l, r) - C::cost(l0, r0);
                }
            }
        }
    }
}

pub(crate) fn compute<C: PixelCost>(
    params: &MatchParams,
    s: &mut DenseScratch,
    left: &ImageView,
    right: &ImageView,
    out: &mut [f32],
) {
    let (w, h) = (left.width(), left.height());
    let rad = params.window.radius();
    let win = params.window.size();
    let dmin = params.range.min() as usize;
    out.fill(INVALID);

    s.colsum.fill(0);
    for y in 0..win {
        slide_rows::<C>(&mut s.colsum, w, dmin, left, right, y, None);
    }
    for y in rad..h - rad {
        if y > rad {
            slide_rows::<C>(&mut s.colsum, w, dmin, left, right, y + rad, Some(y - rad - 1));
        }
        s.best_cost.fill(u32::MAX);
        for (k, cs) in s.colsum.chunks_exact(w).enumerate() {
            // First centre whose right window starts inside the image: x - rad - d >= 0.
            let x_lo = dmin + k + rad;
            if x_lo + rad >= w {
                break;
            }
            let mut sum: u32 = cs[x_lo - rad..=x_lo + rad].iter().sum();
            let k = k as u32;
            for x in x_lo..w - rad {
                if x > x_lo {
                    sum = sum + cs[x + rad] - cs[x - rad - 1];
                }
                // Strict `<` with k ascending: ties go to the smallest disparity.
                if sum < s.best_cost[x] {
                    s.best_cost[x] = sum;
                    s.best_k[x] = k;
                }
            }
        }
        let row = &mut out[y * w..(y + 1) * w];
        for x in (dmin + rad).min(w - rad)..w - rad {
            row[x] = (dmin as u32 + s.best_k[x]) as f32;
        }
    }
}
