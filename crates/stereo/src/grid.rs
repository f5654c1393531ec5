//! Grid block costs, the original design's speed trick: the image is tiled into window-sized
//! blocks and each block gets one disparity.
//!
//! Each pixel is compared once per disparity, O(width x height x disparities), with no
//! per-pixel aggregation. Blocks at the right and bottom edges may be partial; their cost is
//! summed over the pixels they have. A block whose left column is `x0` searches only
//! `d <= x0` (the right block must stay inside the right image); a block with `x0 < min`
//! is invalid.

use crate::cost::PixelCost;
use crate::disparity::DisparityMap;
use crate::prepare::Plane;
use crate::select::UNSEARCHED;

/// Scratch and the block map, allocated once.
#[derive(Debug)]
pub(crate) struct GridScratch {
    /// The current block row's costs, `[k][bx]`, [`UNSEARCHED`] where not searched.
    pub(crate) acc: Vec<u32>,
    pub(crate) blocks: DisparityMap,
    /// One block's cost curve, gathered for selection.
    pub(crate) curve: Vec<u32>,
}

/// Number of blocks along a side of `len` pixels.
pub(crate) fn blocks_along(len: usize, block: usize) -> usize {
    len.div_ceil(block)
}

impl GridScratch {
    pub(crate) fn new(n: usize, nd: usize, width: usize, height: usize) -> Self {
        let (bw, bh) = (blocks_along(width, n), blocks_along(height, n));
        Self {
            acc: vec![0; nd * bw],
            blocks: DisparityMap::new(bw, bh),
            curve: vec![0; nd],
        }
    }
}

/// Computes every block row's costs in turn and hands each to `row_done(by, scratch)`.
pub(crate) fn for_each_block_row<C: PixelCost>(
    s: &mut GridScratch,
    n: usize,
    dmin: usize,
    (w, h): (usize, usize),
    left: &Plane<C::Px>,
    right: &Plane<C::Px>,
    mut row_done: impl FnMut(usize, &mut GridScratch),
) {
    let bw = s.blocks.width();
    for by in 0..s.blocks.height() {
        let (y0, y1) = (by * n, ((by + 1) * n).min(h));
        for (k, acc) in s.acc.chunks_exact_mut(bw).enumerate() {
            let first = (dmin + k).div_ceil(n).min(bw);
            acc[..first].fill(UNSEARCHED);
            acc[first..].fill(0);
        }
        for y in y0..y1 {
            let (lr, rr) = (left.row(y), right.row(y));
            for (k, acc) in s.acc.chunks_exact_mut(bw).enumerate() {
                let d = dmin + k;
                // First block whose left column x0 satisfies x0 >= d.
                for (bx, a) in acc.iter_mut().enumerate().skip(d.div_ceil(n)) {
                    let (x0, x1) = (bx * n, ((bx + 1) * n).min(w));
                    let sum: u32 = lr[x0..x1]
                        .iter()
                        .zip(&rr[x0 - d..x1 - d])
                        .map(|(&l, &r)| C::cost(l, r))
                        .sum();
                    *a += sum;
                }
            }
        }
        row_done(by, s);
    }
}
