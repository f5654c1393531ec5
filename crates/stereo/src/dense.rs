//! Dense window costs: for every row, the cost of every pixel at every disparity, summed over
//! a window centred on the pixel.
//!
//! Window costs are aggregated with running (box) sums, so a frame costs
//! O(width x height x disparities) whatever the window size:
//!
//! * `colsum[k][x]` holds the cost at disparity `min + k` summed over the window's rows in
//!   column `x`; moving down one row adds the entering row and subtracts the leaving one.
//! * Along a row the window sum slides the same way over `colsum`, giving `rowcost[k][x]`.
//! * Disparities are the outer loop and x the inner one, so every inner loop walks memory
//!   contiguously.
//!
//! The dense and SGM modes both start here; [`crate::matcher`] turns each row's costs into
//! disparities (or into the SGM volume).
//!
//! Borders (documented behaviour, shared with the reference in [`crate::reference`]):
//!
//! * Windows are clipped to the image: a pixel near the top, bottom or right edge is matched
//!   over the part of its window inside the image. Every candidate disparity of a pixel is
//!   compared over the same pixels, so the winner-take-all stays fair.
//! * Near the left edge the search range is clamped: pixel `x` searches only disparities
//!   `d <= x - radius`, so that the right window stays inside the right image. A pixel where
//!   not even `min` fits (`x < min + radius`) is invalid: the right camera never saw it.

use crate::cost::PixelCost;
use crate::prepare::Plane;
use crate::select::UNSEARCHED;

/// Scratch for one image size, allocated once when the matcher is built.
#[derive(Debug)]
pub(crate) struct DenseScratch {
    pub(crate) width: usize,
    colsum: Vec<u32>,
    /// The current row's window costs, `[k][x]`, [`UNSEARCHED`] where not searched.
    pub(crate) rowcost: Vec<u32>,
    /// Prefix sums of `colsum` along x, `[k][x + 1]`, built only for rows that widen.
    prefix: Vec<u32>,
    prefix_row: Option<usize>,
}

impl DenseScratch {
    pub(crate) fn new(width: usize, nd: usize) -> Self {
        Self {
            width,
            colsum: vec![0; nd * width],
            rowcost: vec![0; nd * width],
            prefix: vec![0; nd * (width + 1)],
            prefix_row: None,
        }
    }

    /// The cost at `(x, k)` of the current row summed over columns `x0..=x1` instead of the
    /// window's own (for x-widening): `O(1)` after one prefix pass per row.
    pub(crate) fn columns_cost(&mut self, y: usize, k: usize, x0: usize, x1: usize) -> u32 {
        let w = self.width;
        if self.prefix_row != Some(y) {
            for (cs, p) in self
                .colsum
                .chunks_exact(w)
                .zip(self.prefix.chunks_exact_mut(w + 1))
            {
                p[0] = 0;
                for x in 0..w {
                    // Wrapping: a whole row may exceed u32, a window never does.
                    p[x + 1] = p[x].wrapping_add(cs[x]);
                }
            }
            self.prefix_row = Some(y);
        }
        let p = &self.prefix[k * (w + 1)..(k + 1) * (w + 1)];
        p[x1 + 1].wrapping_sub(p[x0])
    }
}

/// Moves the column sums down: adds the costs of row `add` and subtracts those of row `sub`.
#[inline]
fn slide_rows<C: PixelCost>(
    colsum: &mut [u32],
    width: usize,
    dmin: usize,
    left: &Plane<C::Px>,
    right: &Plane<C::Px>,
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

/// Computes every row's window costs in turn and hands each to `row_done(y, scratch)`.
pub(crate) fn for_each_row<C: PixelCost>(
    s: &mut DenseScratch,
    rad: usize,
    dmin: usize,
    height: usize,
    left: &Plane<C::Px>,
    right: &Plane<C::Px>,
    mut row_done: impl FnMut(usize, &mut DenseScratch),
) {
    let (w, h) = (s.width, height);
    // colsum[k][x] covers rows y-rad..=y+rad clipped to the image; start with the rows above
    // y = 0's lower half window.
    s.colsum.fill(0);
    s.prefix_row = None;
    for y in 0..rad.min(h) {
        slide_rows::<C>(&mut s.colsum, w, dmin, left, right, Some(y), None);
    }
    for y in 0..h {
        let add = (y + rad < h).then_some(y + rad);
        let sub = y.checked_sub(rad + 1);
        slide_rows::<C>(&mut s.colsum, w, dmin, left, right, add, sub);
        for (k, (cs, rc)) in s
            .colsum
            .chunks_exact(w)
            .zip(s.rowcost.chunks_exact_mut(w))
            .enumerate()
        {
            // First centre whose right window starts inside the image: x - rad - d >= 0.
            let x_lo = (dmin + k + rad).min(w);
            rc[..x_lo].fill(UNSEARCHED);
            if x_lo >= w {
                continue;
            }
            let mut sum: u32 = cs[x_lo - rad..=(x_lo + rad).min(w - 1)].iter().sum();
            rc[x_lo] = sum;
            // Interior: the window gains column x + rad and loses x - rad - 1.
            let x_mid = (x_lo + 1).max(w - rad);
            for x in x_lo + 1..x_mid {
                sum = sum + cs[x + rad] - cs[x - rad - 1];
                rc[x] = sum;
            }
            // Right border: the clipped window only loses columns.
            for x in x_mid..w {
                sum -= cs[x - rad - 1];
                rc[x] = sum;
            }
        }
        row_done(y, s);
    }
}
