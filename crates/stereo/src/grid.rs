//! Grid block matching, the original design's speed trick: the image is tiled into
//! window-sized blocks and each block gets one disparity.
//!
//! Each pixel is compared once per disparity, O(width x height x disparities), with no
//! per-pixel aggregation. Blocks at the right and bottom edges may be partial; their cost is
//! summed over the pixels they have. A block whose left column is `x0` searches only
//! `d <= x0` (the right block must stay inside the right image); a block with `x0 < min`
//! is [`INVALID`].

use crate::cost::PixelCost;
use crate::disparity::{DisparityMap, INVALID};
use crate::image::ImageView;
use crate::params::MatchParams;

/// Scratch and the block map, allocated once.
#[derive(Debug)]
pub(crate) struct GridScratch {
    acc: Vec<u32>,
    pub(crate) blocks: DisparityMap,
}

/// Number of blocks along a side of `len` pixels.
pub(crate) fn blocks_along(len: usize, block: usize) -> usize {
    len.div_ceil(block)
}

impl GridScratch {
    pub(crate) fn new(params: &MatchParams, width: usize, height: usize) -> Self {
        let n = params.window.size();
        let (bw, bh) = (blocks_along(width, n), blocks_along(height, n));
        Self {
            acc: vec![0; params.range.count() * bw],
            blocks: DisparityMap::new(bw, bh),
        }
    }
}

pub(crate) fn compute<C: PixelCost>(
    params: &MatchParams,
    s: &mut GridScratch,
    left: &ImageView,
    right: &ImageView,
    out: &mut [f32],
) {
    let (w, h) = (left.width(), left.height());
    let n = params.window.size();
    let dmin = params.range.min() as usize;
    let nd = params.range.count();
    let bw = s.blocks.width();
    for by in 0..s.blocks.height() {
        let (y0, y1) = (by * n, ((by + 1) * n).min(h));
        s.acc.fill(0);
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
        let brow = &mut s.blocks.as_mut_slice()[by * bw..(by + 1) * bw];
        for (bx, b) in brow.iter_mut().enumerate() {
            let x0 = bx * n;
            *b = INVALID;
            if x0 < dmin {
                continue;
            }
            let candidates = (x0 - dmin + 1).min(nd);
            let mut best = (u32::MAX, 0);
            for k in 0..candidates {
                let c = s.acc[k * bw + bx];
                if c < best.0 {
                    best = (c, k);
                }
            }
            *b = (dmin + best.1) as f32;
        }
        for y in y0..y1 {
            let row = &mut out[y * w..(y + 1) * w];
            for (bx, &b) in brow.iter().enumerate() {
                row[bx * n..((bx + 1) * n).min(w)].fill(b);
            }
        }
    }
}
