//! Grid block costs, the original design's speed trick: the image is tiled into window-sized
//! blocks and each block gets one disparity.
//!
//! Each pixel is compared once per disparity, O(width x height x disparities), with no
//! per-pixel aggregation: per block row, costs are summed down the columns (`colacc[k][x]`,
//! one contiguous, vectorised pass per row and disparity), then each block adds its columns. Blocks at the right and bottom edges may be partial; their cost is
//! summed over the pixels they have. A block whose left column is `x0` searches only
//! `d <= x0` (the right block must stay inside the right image); a block with `x0 < min`
//! is invalid.

pub(crate) mod frame;
#[cfg(any(target_arch = "x86_64", target_arch = "aarch64"))]
mod kernels;

use crate::base::disparity::DisparityMap;
use crate::base::image::Plane;
#[cfg(any(target_arch = "x86_64", target_arch = "aarch64"))]
use crate::base::lanes::Isa;
#[cfg(target_arch = "x86_64")]
use crate::base::lanes::avx2::Avx2;
#[cfg(target_arch = "aarch64")]
use crate::base::lanes::neon::Neon;
use crate::cost::PixelCost;
use crate::cost::UNSEARCHED;
use crate::prepare::rows::{PxBuffers, PxKind, StripPx, reversed};
use crate::select::Lane;

/// Scratch and the block map, allocated once.
#[derive(Debug)]
pub(crate) struct GridScratch {
    pub(crate) blocks: DisparityMap,
    /// One worker per thread ([`crate::Matcher::with_threads`]), each running the pieces
    /// of block rows its thread takes; a single one without threads.
    pub(crate) workers: Vec<GridWorker>,
}

/// What one thread of the grid matcher owns: its block row's sums and a block's curve.
#[derive(Debug)]
pub(crate) struct GridWorker {
    /// The current block row's costs, `[bx][k]`, in `u16` lanes where the block's bound fits
    /// ([`crate::cost::fits_u16`]; the other vector is then empty), else `u32`.
    acc16: Vec<u16>,
    acc32: Vec<u32>,
    /// One block's cost curve, [`UNSEARCHED`] where not searched, for selection.
    pub(crate) curve: Vec<u32>,
    /// Its reversed-row buffers.
    rev: PxBuffers,
    avx2: bool,
    /// Whether the NEON kernel runs (aarch64, unless the portable one was asked for).
    neon: bool,
}

/// Number of blocks along a side of `len` pixels.
pub(crate) fn blocks_along(len: usize, block: usize) -> usize {
    len.div_ceil(block)
}

impl GridWorker {
    fn new((n, nd, dmin): (usize, usize, usize), width: usize, narrow: bool, kind: PxKind) -> Self {
        let bw = blocks_along(width, n);
        let (a16, a32) = if narrow { (nd * bw, 0) } else { (0, nd * bw) };
        Self {
            acc16: vec![0; a16],
            acc32: vec![0; a32],
            curve: vec![0; nd],
            rev: PxBuffers::new(kind, width, nd, dmin),
            avx2: crate::base::cpu::detect_avx2(),
            neon: cfg!(target_arch = "aarch64"),
        }
    }
}

impl GridScratch {
    /// Scratch for `n x n` blocks searching `nd` disparities from `dmin`, with `u16` sums
    /// where `narrow`, reading `kind` pixels, and one worker.
    pub(crate) fn new(
        shape: (usize, usize, usize),
        (width, height): (usize, usize),
        narrow: bool,
        kind: PxKind,
    ) -> Self {
        let n = shape.0;
        let (bw, bh) = (blocks_along(width, n), blocks_along(height, n));
        Self {
            blocks: DisparityMap::new(bw, bh),
            workers: vec![GridWorker::new(shape, width, narrow, kind)],
        }
    }

    /// One worker per thread (at most one per block row), each with its own reversed-row
    /// buffers of `kind` pixels.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn set_threads(
        &mut self,
        threads: usize,
        (n, nd, dmin): (usize, usize, usize),
        width: usize,
        narrow: bool,
        kind: PxKind,
        avx2: bool,
    ) {
        let count = threads.clamp(1, self.blocks.height().max(1));
        self.workers = (0..count)
            .map(|_| {
                let mut w = GridWorker::new((n, nd, dmin), width, narrow, kind);
                w.avx2 &= avx2;
                w
            })
            .collect();
    }

    /// Runs the portable kernel even where AVX2 is available (results are identical).
    pub(crate) fn use_portable_kernels(&mut self) {
        for w in &mut self.workers {
            w.avx2 = false;
            w.neon = false;
        }
    }

    /// Block rows per piece of the work: one where several workers run (the threads take
    /// the next as they get to them; a piece costs a lock, nothing more), each piece `per`
    /// block rows from its index times `per`.
    pub(crate) fn rows_per_piece(&self) -> usize {
        if self.workers.len() > 1 {
            1
        } else {
            self.blocks.height().max(1)
        }
    }
}

/// Adds one row's costs into the block row's sums: `acc[bx][k] += cost(L[x], R[x - d])` over
/// the block's columns `x`, from the reversed right row `rev`. Each chunk of 16 disparities
/// stays in registers across the block's columns. Blocks left of `min` are skipped (their
/// lanes are never read), as are lanes past what a block searches.
#[inline(always)]
fn accumulate<C: PixelCost, H: Lane>(
    acc: &mut [H],
    (n, nd, dmin, w): (usize, usize, usize, usize),
    l: &[C::Px],
    rev: &[C::Px],
) {
    const L: usize = 16;
    for (bx, a) in acc.chunks_exact_mut(nd).enumerate() {
        let (x0, x1) = (bx * n, ((bx + 1) * n).min(w));
        if x0 < dmin {
            continue;
        }
        let (av, at) = a.as_chunks_mut::<L>();
        for (j, ac) in av.iter_mut().enumerate() {
            let mut v = *ac;
            for (x, &lx) in (x0..).zip(&l[x0..x1]) {
                let base = w - 1 - x + dmin + j * L;
                let r: &[C::Px; L] = rev[base..base + L].try_into().expect("16 lanes");
                for i in 0..L {
                    v[i] = v[i].wadd(H::of(C::cost(lx, r[i])));
                }
            }
            *ac = v;
        }
        let t0 = av.len() * L;
        for (k, c) in at.iter_mut().enumerate() {
            for (x, &lx) in (x0..).zip(&l[x0..x1]) {
                *c = c.wadd(H::of(C::cost(lx, rev[w - 1 - x + dmin + t0 + k])));
            }
        }
    }
}

/// The block row's update by the register kernel on `S`'s vectors ([`kernels`]) where it
/// fits, else by [`accumulate`].
#[cfg(any(target_arch = "x86_64", target_arch = "aarch64"))]
#[inline(always)]
fn accumulate_on<S: Isa, C: PixelCost, H: Lane>(
    acc: &mut [H],
    shape: (usize, usize, usize, usize),
    l: &[C::Px],
    rev: &[C::Px],
) {
    if let Some(a16) = H::as_u16(acc)
        && kernels::grid_row::<S, C>(a16, shape, l, rev)
    {
        return;
    }
    accumulate::<C, H>(acc, shape, l, rev)
}

/// [`accumulate_on`] AVX2, compiled for AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn accumulate_avx2<C: PixelCost, H: Lane>(
    acc: &mut [H],
    shape: (usize, usize, usize, usize),
    l: &[C::Px],
    rev: &[C::Px],
) {
    accumulate_on::<Avx2, C, H>(acc, shape, l, rev)
}

/// One block row's sums, `acc` zeroed first, from the rows `y0..y1`.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn block_row<C: PixelCost, H: Lane>(
    acc: &mut [H],
    (avx2, neon): (bool, bool),
    shape: (usize, usize, usize, usize),
    (y0, y1): (usize, usize),
    left: &Plane<C::Px>,
    right: &Plane<C::Px>,
    pad: C::Px,
    rev: &mut [C::Px],
) {
    acc.fill(H::default());
    for y in y0..y1 {
        reversed(right.row(y), pad, rev);
        let l = left.row(y);
        if avx2 {
            // SAFETY: `avx2` is only set when the CPU supports AVX2.
            #[cfg(target_arch = "x86_64")]
            unsafe {
                accumulate_avx2::<C, H>(acc, shape, l, rev)
            };
        } else if neon {
            #[cfg(target_arch = "aarch64")]
            accumulate_on::<Neon, C, H>(acc, shape, l, rev);
        } else {
            accumulate::<C, H>(acc, shape, l, rev);
        }
    }
}

/// Computes the cost curve of every block in the block rows `rows` in turn and stores
/// `block_done(by, bx, curve)`, its disparity, in `blocks` (those block rows of the block
/// map, `bw` blocks each).
#[allow(clippy::too_many_arguments)]
pub(crate) fn for_each_block<C: PixelCost>(
    s: &mut GridWorker,
    n: usize,
    dmin: usize,
    (w, h): (usize, usize),
    rows: std::ops::Range<usize>,
    left: &Plane<C::Px>,
    right: &Plane<C::Px>,
    pad: C::Px,
    blocks: &mut [f32],
    block_done: impl Fn(usize, usize, &mut [u32]) -> f32,
) where
    C::Px: StripPx,
{
    let rev = C::Px::pick(&mut s.rev).one();
    let nd = s.curve.len();
    let bw = blocks.len() / rows.len().max(1);
    let shape = (n, nd, dmin, w);
    let narrow = !s.acc16.is_empty();
    let isa = (s.avx2, s.neon);
    let first = rows.start;
    for by in rows {
        let ys = (by * n, ((by + 1) * n).min(h));
        if narrow {
            block_row::<C, u16>(&mut s.acc16, isa, shape, ys, left, right, pad, rev);
        } else {
            block_row::<C, u32>(&mut s.acc32, isa, shape, ys, left, right, pad, rev);
        }
        for bx in 0..bw {
            // A block whose left column is x0 searches k <= x0 - min.
            let searched = (bx * n + 1).saturating_sub(dmin).min(nd);
            let (c, rest) = s.curve.split_at_mut(searched);
            if narrow {
                for (c, &a) in c.iter_mut().zip(&s.acc16[bx * nd..]) {
                    *c = a as u32;
                }
            } else {
                c.copy_from_slice(&s.acc32[bx * nd..bx * nd + searched]);
            }
            rest.fill(UNSEARCHED);
            let d = block_done(by, bx, &mut s.curve);
            blocks[(by - first) * bw + bx] = d;
        }
    }
}
