//! Dense window costs: for every row, the cost of every pixel at every disparity, summed over
//! a window centred on the pixel.
//!
//! Window costs are aggregated with running (box) sums, so a frame costs
//! O(width x height x disparities) whatever the window size:
//!
//! * `colsum[x][k]` holds the cost at disparity `min + k` summed over the window's rows in
//!   column `x`; moving down one row adds the entering row and subtracts the leaving one.
//! * Along a row the window sum slides the same way over `colsum`, giving `rowcost[x][k]`.
//! * Disparities are the inner, contiguous index, so every update is one straight pass over
//!   `nd` lanes that the compiler vectorises (the right row is read reversed, so that
//!   `R[x - d]` runs forward as `d` grows). The kernels are compiled twice on x86-64, for the
//!   baseline and for AVX2, and chosen at run time; elsewhere (aarch64 NEON) the baseline
//!   vectorises.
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
    pub(crate) nd: usize,
    colsum: Vec<u32>,
    /// The current row's window costs, `[x][k]`, [`UNSEARCHED`] where not searched.
    pub(crate) rowcost: Vec<u32>,
    /// Prefix sums of `colsum` along x, `[x][k]`, built only for rows that widen.
    prefix: Vec<u32>,
    prefix_row: Option<usize>,
    /// Whether this CPU runs the AVX2 builds of the kernels (checked once).
    pub(crate) avx2: bool,
}

impl DenseScratch {
    pub(crate) fn new(width: usize, nd: usize) -> Self {
        let avx2 = crate::prepare::detect_avx2();
        Self {
            avx2,
            width,
            nd,
            colsum: vec![0; nd * width],
            rowcost: vec![0; nd * width],
            prefix: vec![0; nd * (width + 1)],
            prefix_row: None,
        }
    }

    /// The cost at `(x, k)` of the current row summed over columns `x0..=x1` instead of the
    /// window's own (for x-widening): `O(1)` after one prefix pass per row.
    pub(crate) fn columns_cost(&mut self, y: usize, k: usize, x0: usize, x1: usize) -> u32 {
        let (w, nd) = (self.width, self.nd);
        if self.prefix_row != Some(y) {
            self.prefix[..nd].fill(0);
            for x in 0..w {
                let (done, rest) = self.prefix.split_at_mut((x + 1) * nd);
                let (prev, cs) = (&done[x * nd..], &self.colsum[x * nd..(x + 1) * nd]);
                for ((p, &a), &c) in rest[..nd].iter_mut().zip(prev).zip(cs) {
                    // Wrapping: a whole row may exceed u32, a window never does.
                    *p = a.wrapping_add(c);
                }
            }
            self.prefix_row = Some(y);
        }
        self.prefix[(x1 + 1) * nd + k].wrapping_sub(self.prefix[x0 * nd + k])
    }
}

/// A right-image row reversed and padded: `rev[(w - 1 - x + dmin) + k] = R[x - dmin - k]`,
/// with pad values where `x - dmin - k < 0` (their costs are never searched).
#[inline]
fn reversed<T: Copy>(row: &[T], pad: T, out: &mut [T]) {
    let w = row.len();
    for (o, &v) in out[..w].iter_mut().zip(row.iter().rev()) {
        *o = v;
    }
    out[w..].fill(pad);
}

/// A left row and the matching reversed right row.
type RowPair<'a, T> = Option<(&'a [T], &'a [T])>;

/// Moves the column sums down: adds the costs of row `add` and subtracts those of row `sub`.
///
/// Each pixel's `nd` lanes are updated in fixed chunks of 16 so the compiler emits full
/// vectors, with a scalar tail.
#[inline(always)]
fn slide_rows<C: PixelCost>(colsum: &mut [u32], nd: usize, dmin: usize, rows: [RowPair<C::Px>; 2]) {
    const L: usize = 16;
    let w = colsum.len() / nd;
    match rows {
        [Some((la, ra)), None] => {
            for x in 0..w {
                let base = w - 1 - x + dmin;
                let (l, r) = (la[x], &ra[base..base + nd]);
                let (cv, ct) = colsum[x * nd..(x + 1) * nd].as_chunks_mut::<L>();
                let (rv, rt) = r.as_chunks::<L>();
                for (c, r) in cv.iter_mut().zip(rv) {
                    for i in 0..L {
                        c[i] += C::cost(l, r[i]);
                    }
                }
                for (c, &r) in ct.iter_mut().zip(rt) {
                    *c += C::cost(l, r);
                }
            }
        }
        [None, Some((ls, rs))] => {
            for x in 0..w {
                let base = w - 1 - x + dmin;
                let (l, r) = (ls[x], &rs[base..base + nd]);
                for (c, &r) in colsum[x * nd..(x + 1) * nd].iter_mut().zip(r) {
                    *c -= C::cost(l, r);
                }
            }
        }
        [Some((la, ra)), Some((ls, rs))] => {
            for x in 0..w {
                let base = w - 1 - x + dmin;
                let (l, r, l0, r0) = (la[x], &ra[base..base + nd], ls[x], &rs[base..base + nd]);
                let (cv, ct) = colsum[x * nd..(x + 1) * nd].as_chunks_mut::<L>();
                let ((rv, rt), (rv0, rt0)) = (r.as_chunks::<L>(), r0.as_chunks::<L>());
                for ((c, r), r0) in cv.iter_mut().zip(rv).zip(rv0) {
                    for i in 0..L {
                        c[i] = c[i] + C::cost(l, r[i]) - C::cost(l0, r0[i]);
                    }
                }
                for ((c, &rv), &rv0) in ct.iter_mut().zip(rt).zip(rt0) {
                    *c = *c + C::cost(l, rv) - C::cost(l0, rv0);
                }
            }
        }
        [None, None] => {}
    }
}

/// [`slide_rows`] compiled for AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn slide_rows_avx2<C: PixelCost>(
    colsum: &mut [u32],
    nd: usize,
    dmin: usize,
    rows: [RowPair<C::Px>; 2],
) {
    slide_rows::<C>(colsum, nd, dmin, rows)
}

/// [`horizontal`] compiled for AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn horizontal_avx2(s: &mut DenseScratch, rad: usize, dmin: usize) {
    horizontal(s, rad, dmin)
}

/// Row buffers for the kernel: the reversed right rows entering and leaving the window.
#[derive(Debug)]
pub(crate) struct RowBuffers<T> {
    add: Vec<T>,
    sub: Vec<T>,
}

/// The pixel types the dense kernels read, and where a strip keeps their row buffers.
pub(crate) trait StripPx: Copy + Default + Send + Sync {
    /// This type's row buffers, out of a strip's two.
    fn pick<'a>(
        bytes: &'a mut RowBuffers<u8>,
        codes: &'a mut RowBuffers<u64>,
    ) -> &'a mut RowBuffers<Self>;
}

/// One horizontal strip of the image and the scratch its thread owns.
#[derive(Debug)]
pub(crate) struct Strip {
    pub(crate) rows: std::ops::Range<usize>,
    pub(crate) scratch: DenseScratch,
    pub(crate) bytes: RowBuffers<u8>,
    pub(crate) codes: RowBuffers<u64>,
}

impl StripPx for u8 {
    fn pick<'a>(
        bytes: &'a mut RowBuffers<u8>,
        _: &'a mut RowBuffers<u64>,
    ) -> &'a mut RowBuffers<u8> {
        bytes
    }
}

impl StripPx for u64 {
    fn pick<'a>(
        _: &'a mut RowBuffers<u8>,
        codes: &'a mut RowBuffers<u64>,
    ) -> &'a mut RowBuffers<u64> {
        codes
    }
}

impl Strip {
    /// Strips for `threads` threads over `height` rows; only the row buffers of the pixel
    /// type in use (`codes` for census) get their full size.
    pub(crate) fn split(
        width: usize,
        height: usize,
        nd: usize,
        dmin: usize,
        threads: usize,
        census: bool,
    ) -> Vec<Strip> {
        let n = threads.clamp(1, height.max(1));
        let per = height.div_ceil(n);
        let (bw, cw) = if census { (0, width) } else { (width, 0) };
        (0..n)
            .map(|i| Strip {
                rows: (i * per).min(height)..((i + 1) * per).min(height),
                scratch: DenseScratch::new(width, nd),
                bytes: RowBuffers::new(bw, nd, dmin, 0),
                codes: RowBuffers::new(cw, nd, dmin, 0),
            })
            .filter(|s| !s.rows.is_empty())
            .collect()
    }
}

impl<T: Copy> RowBuffers<T> {
    pub(crate) fn new(width: usize, nd: usize, dmin: usize, pad: T) -> Self {
        Self {
            add: vec![pad; width + nd + dmin],
            sub: vec![pad; width + nd + dmin],
        }
    }
}

/// Computes every row's window costs in turn and hands each to `row_done(y, scratch)`.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub(crate) fn for_each_row<C: PixelCost>(
    s: &mut DenseScratch,
    buf: &mut RowBuffers<C::Px>,
    pad: C::Px,
    rad: usize,
    dmin: usize,
    height: usize,
    rows: std::ops::Range<usize>,
    left: &Plane<C::Px>,
    right: &Plane<C::Px>,
    mut row_done: impl FnMut(usize, &mut DenseScratch),
) {
    let (h, nd) = (height, s.nd);
    // colsum[x][k] covers rows y-rad..=y+rad clipped to the image. Before the first row of
    // the strip it holds rows first-rad-1 .. first+rad-1, so that the first step adds row
    // first+rad and removes row first-rad-1 like every other step. Sums are exact integers,
    // so any split into strips gives the same costs.
    s.colsum.fill(0);
    s.prefix_row = None;
    let slide = |s: &mut DenseScratch,
                 buf: &mut RowBuffers<C::Px>,
                 add: Option<usize>,
                 sub: Option<usize>| {
        if let Some(y) = add {
            reversed(right.row(y), pad, &mut buf.add);
        }
        if let Some(y) = sub {
            reversed(right.row(y), pad, &mut buf.sub);
        }
        let rows = [
            add.map(|y| (left.row(y), &buf.add[..])),
            sub.map(|y| (left.row(y), &buf.sub[..])),
        ];
        if s.avx2 {
            // SAFETY: `avx2` is only set when the CPU supports AVX2.
            #[cfg(target_arch = "x86_64")]
            unsafe {
                slide_rows_avx2::<C>(&mut s.colsum, nd, dmin, rows)
            };
        } else {
            slide_rows::<C>(&mut s.colsum, nd, dmin, rows);
        }
    };
    let first = rows.start;
    for y in first.saturating_sub(rad + 1)..(first + rad).min(h) {
        slide(s, buf, Some(y), None);
    }
    for y in rows {
        let add = (y + rad < h).then_some(y + rad);
        let sub = y.checked_sub(rad + 1);
        slide(s, buf, add, sub);
        if s.avx2 {
            // SAFETY: `avx2` is only set when the CPU supports AVX2.
            #[cfg(target_arch = "x86_64")]
            unsafe {
                horizontal_avx2(s, rad, dmin)
            };
        } else {
            horizontal(s, rad, dmin);
        }
        row_done(y, s);
    }
}

/// `rowcost[x] = sum of colsum[x - rad ..= x + rad]` (clipped on the right) for `x >= rad`,
/// then [`UNSEARCHED`] wherever the right window would start left of the image.
#[inline(always)]
fn horizontal(s: &mut DenseScratch, rad: usize, dmin: usize) {
    let (w, nd) = (s.width, s.nd);
    let (cs, rc) = (&s.colsum, &mut s.rowcost);
    rc[..rad.min(w) * nd].fill(UNSEARCHED);
    if rad >= w {
        return;
    }
    let first = &mut rc[rad * nd..(rad + 1) * nd];
    first.fill(0);
    for x in 0..=(2 * rad).min(w - 1) {
        for (a, &c) in first.iter_mut().zip(&cs[x * nd..(x + 1) * nd]) {
            *a += c;
        }
    }
    for x in rad + 1..w {
        let (done, rest) = rc.split_at_mut(x * nd);
        let (prev, cur) = (&done[(x - 1) * nd..], &mut rest[..nd]);
        let gone = &cs[(x - rad - 1) * nd..(x - rad) * nd];
        if x + rad < w {
            let new = &cs[(x + rad) * nd..(x + rad + 1) * nd];
            for (((o, &p), &n), &g) in cur.iter_mut().zip(prev).zip(new).zip(gone) {
                *o = p + n - g;
            }
        } else {
            for ((o, &p), &g) in cur.iter_mut().zip(prev).zip(gone) {
                *o = p - g;
            }
        }
    }
    // Pixel x searches k <= x - rad - dmin only.
    for x in rad..w {
        let searched = (x + 1).saturating_sub(rad + dmin).min(nd);
        rc[x * nd + searched..(x + 1) * nd].fill(UNSEARCHED);
    }
}
