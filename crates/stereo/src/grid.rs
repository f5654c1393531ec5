//! Grid block costs, the original design's speed trick: the image is tiled into window-sized
//! blocks and each block gets one disparity.
//!
//! Each pixel is compared once per disparity, O(width x height x disparities), with no
//! per-pixel aggregation: per block row, costs are summed down the columns (`colacc[k][x]`,
//! one contiguous, vectorised pass per row and disparity), then each block adds its columns. Blocks at the right and bottom edges may be partial; their cost is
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
    /// Column sums of the current block row, `[k][x]`.
    colacc: Vec<u32>,
    avx2: bool,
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
            colacc: vec![0; nd * width],
            avx2: crate::prepare::detect_avx2(),
        }
    }
}

impl GridScratch {
    /// Runs the portable kernel even where AVX2 is available (results are identical).
    pub(crate) fn use_portable_kernels(&mut self) {
        self.avx2 = false;
    }
}

/// Sums the costs of rows `y0..y1` down each column into `colacc[k][x]` (for `x >= d`).
#[inline(always)]
fn column_sums<C: PixelCost>(
    colacc: &mut [u32],
    w: usize,
    dmin: usize,
    (y0, y1): (usize, usize),
    left: &Plane<C::Px>,
    right: &Plane<C::Px>,
) {
    colacc.fill(0);
    for y in y0..y1 {
        let (lr, rr) = (left.row(y), right.row(y));
        for (k, ca) in colacc.chunks_exact_mut(w).enumerate() {
            let d = dmin + k;
            if d >= w {
                break;
            }
            for ((c, &l), &r) in ca[d..].iter_mut().zip(&lr[d..]).zip(&rr[..w - d]) {
                *c += C::cost(l, r);
            }
        }
    }
}

/// [`column_sums`] compiled for AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn column_sums_avx2<C: PixelCost>(
    colacc: &mut [u32],
    w: usize,
    dmin: usize,
    ys: (usize, usize),
    left: &Plane<C::Px>,
    right: &Plane<C::Px>,
) {
    column_sums::<C>(colacc, w, dmin, ys, left, right)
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
        let ys = (by * n, ((by + 1) * n).min(h));
        if s.avx2 {
            // SAFETY: `avx2` is only set when the CPU supports AVX2.
            #[cfg(target_arch = "x86_64")]
            unsafe {
                column_sums_avx2::<C>(&mut s.colacc, w, dmin, ys, left, right)
            };
        } else {
            column_sums::<C>(&mut s.colacc, w, dmin, ys, left, right);
        }
        for (k, (acc, ca)) in s
            .acc
            .chunks_exact_mut(bw)
            .zip(s.colacc.chunks_exact(w))
            .enumerate()
        {
            // Blocks whose left column x0 satisfies x0 >= d are searched.
            let first = (dmin + k).div_ceil(n).min(bw);
            acc[..first].fill(UNSEARCHED);
            for (a, cols) in acc[first..]
                .iter_mut()
                .zip(ca[(first * n).min(w)..].chunks(n))
            {
                *a = cols.iter().sum();
            }
        }
        row_done(by, s);
    }
}
