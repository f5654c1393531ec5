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
//!
//! * Windows are clipped to the image: a pixel near the top, bottom or right edge is matched
//!   over the part of its window inside the image. Every candidate disparity of a pixel is
//!   compared over the same pixels, so the winner-take-all stays fair.
//! * Near the left edge the search range is clamped: pixel `x` searches only disparities
//!   `d <= x - radius`, so that the right window stays inside the right image. A pixel where
//!   not even `min` fits (`x < min + radius`) is [`INVALID`]: the right camera never saw it.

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

/// Moves the column sums down: adds the costs of row `add` and subtracts those of row `sub`.
#[inline]
fn slide_rows<C: PixelCost>(
    colsum: &mut [u32],
    width: usize,
    dmin: usize,
    left: &ImageView,
    right: &ImageView,
    add: Option<usize>,
    sub: Option<usize>,
) {
    for (k, cs) in colsum.chunks_exact_mut(width).enumerate() {
        let d = dmin + k;
        if d >= width {
            break;
        }
        let cs = &mut cs[d..];
        let row = |y: usize| (&left.row(y)[d..], &right.row(y)[..width - d]);
        match (add.map(row), sub.map(row)) {
            (Some((la, ra)), None) => {
                for ((c, &l), &r) in cs.iter_mut().zip(la).zip(ra) {
                    *c += C::cost(l, r);
                }
            }
            (None, Some((ls, rs))) => {
                for ((c, &l), &r) in cs.iter_mut().zip(ls).zip(rs) {
                    *c -= C::cost(l, r);
                }
            }
            (Some((la, ra)), Some((ls, rs))) => {
                for ((((c, &l), &r), &l0), &r0) in cs.iter_mut().zip(la).zip(ra).zip(ls).zip(rs) {
                    *c = *c + C::cost(l, r) - C::cost(l0, r0);
                }
            }
            (None, None) => {}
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
    let dmin = params.range.min() as usize;
    out.fill(INVALID);

    // colsum[k][x] covers rows y-rad..=y+rad clipped to the image; start with the rows above
    // y = 0's lower half window.
    s.colsum.fill(0);
    for y in 0..rad.min(h) {
        slide_rows::<C>(&mut s.colsum, w, dmin, left, right, Some(y), None);
    }
    for y in 0..h {
        let add = (y + rad < h).then_some(y + rad);
        let sub = y.checked_sub(rad + 1);
        slide_rows::<C>(&mut s.colsum, w, dmin, left, right, add, sub);
        s.best_cost.fill(u32::MAX);
        for (k, cs) in s.colsum.chunks_exact(w).enumerate() {
            // First centre whose right window starts inside the image: x - rad - d >= 0.
            let x_lo = dmin + k + rad;
            if x_lo >= w {
                break;
            }
            let k = k as u32;
            let mut sum: u32 = cs[x_lo - rad..=(x_lo + rad).min(w - 1)].iter().sum();
            let mut take = |x: usize, sum: u32| {
                // Strict `<` with k ascending: ties go to the smallest disparity.
                if sum < s.best_cost[x] {
                    s.best_cost[x] = sum;
                    s.best_k[x] = k;
                }
            };
            take(x_lo, sum);
            // Interior: the window gains column x + rad and loses x - rad - 1.
            let x_mid = (x_lo + 1).max(w - rad);
            for x in x_lo + 1..x_mid {
                sum = sum + cs[x + rad] - cs[x - rad - 1];
                take(x, sum);
            }
            // Right border: the clipped window only loses columns.
            for x in x_mid..w {
                sum -= cs[x - rad - 1];
                take(x, sum);
            }
        }
        let first = (dmin + rad).min(w);
        let row = &mut out[y * w + first..(y + 1) * w];
        for (d, &k) in row.iter_mut().zip(&s.best_k[first..]) {
            *d = (dmin as u32 + k) as f32;
        }
    }
}
