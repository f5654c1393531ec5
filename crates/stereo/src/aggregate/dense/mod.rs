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
//!   baseline and for AVX2, and chosen at run time; the fused path's `u16` column sums and
//!   its row pass have register kernels ([`kernels`], written once over the lanes, for AVX2
//!   and NEON), and the rest of the baseline vectorises.
//!
//! The dense and SGM modes both start here; [`frame`] turns each row's costs into
//! disparities, [`crate::aggregate::sgm`]'s frame into the SGM volume.
//!
//! Borders (documented behaviour, shared with the reference in [`crate::reference`]):
//!
//! * Windows are clipped to the image: a pixel near the top, bottom or right edge is matched
//!   over the part of its window inside the image. Every candidate disparity of a pixel is
//!   compared over the same pixels, so the winner-take-all stays fair.
//! * Near the left edge the search range is clamped: pixel `x` searches only disparities
//!   `d <= x - radius`, so that the right window stays inside the right image. A pixel where
//!   not even `min` fits (`x < min + radius`) is invalid: the right camera never saw it.

pub(crate) mod frame;
// Where no vector instruction set runs them (armv7), only the tests call the register kernels.
#[cfg_attr(
    not(any(target_arch = "x86_64", target_arch = "aarch64")),
    allow(dead_code)
)]
pub(crate) mod kernels;

use crate::base::disparity::INVALID;
use crate::base::error::bytes_of;
use crate::base::image::Plane;
#[cfg(target_arch = "x86_64")]
use crate::base::lanes::avx2::Avx2;
#[cfg(target_arch = "aarch64")]
use crate::base::lanes::neon::Neon;
use crate::base::params::{Cost, MatchParams, Mode, PostParams};
use crate::cost::{PixelCost, UNSEARCHED, fits_u16, pixel_max};
use crate::prepare::rows::{PxBuffers, PxKind, RowBuffers, RowPair, reversed};
use crate::select::Lane;

/// The dense lanes of the fused kernel ([`select_row`]), where it applies: SAD or
/// census with no stage that needs a whole cost row (texture threshold and widening, ZNCC,
/// the left-right check). Its column sums are `u16`, which needs `pixel_max * window <=
/// 65535` (at most `255 * 63`); its row sums are `u16` where the whole window's bound fits
/// too (`Some(true)`), else `u32` (`Some(false)`).
pub(crate) fn fused_lanes(p: &MatchParams) -> Option<bool> {
    let n = p.window.size() as u64;
    let usable = p.mode == Mode::Dense
        && matches!(p.cost, Cost::Sad | Cost::Census)
        && p.post.lr_check.is_none()
        && p.post.texture_threshold == 0.0
        && fits_u16(pixel_max(p), n);
    usable.then(|| fits_u16(pixel_max(p), n * n))
}

/// Scratch for one image size, allocated once when the matcher is built.
#[derive(Debug)]
pub(crate) struct DenseScratch {
    pub(crate) width: usize,
    pub(crate) nd: usize,
    colsum: Vec<u32>,
    /// `u16` column sums `[x][k]`, for the fused kernel ([`select_row`]).
    colsum16: Vec<u16>,
    /// The fused kernel's running window sums of one pixel, in `u16` or `u32` lanes.
    cur16: Vec<u16>,
    cur32: Vec<u32>,
    /// The current row's window costs, `[x][k]`, [`UNSEARCHED`] where not searched.
    pub(crate) rowcost: Vec<u32>,
    /// Prefix sums of `colsum` along x, `[x][k]`, built only for rows that widen.
    prefix: Vec<u32>,
    prefix_row: Option<usize>,
    /// Whether this CPU runs the AVX2 builds of the kernels (checked once).
    pub(crate) avx2: bool,
    /// Whether the NEON kernels run (aarch64, unless the matcher asks for the portable ones).
    pub(crate) neon: bool,
}

impl DenseScratch {
    /// The bytes [`DenseScratch::new`] allocates.
    pub(crate) fn bytes(width: u64, nd: u64, fused: bool) -> u64 {
        let small = bytes_of::<u16>(nd).saturating_add(bytes_of::<u32>(nd));
        let cells = nd.saturating_mul(width);
        if fused {
            bytes_of::<u16>(cells).saturating_add(small)
        } else {
            bytes_of::<u32>(cells.saturating_mul(2))
                .saturating_add(bytes_of::<u32>(nd.saturating_mul(width.saturating_add(1))))
                .saturating_add(small)
        }
    }

    /// Scratch for the `u32` kernels ([`for_each_row`] with [`horizontal_row`]) or, with
    /// `fused`, for the `u16` column sums of [`select_row`] (no cost row is kept).
    pub(crate) fn new(width: usize, nd: usize, fused: bool) -> Self {
        let avx2 = crate::base::cpu::detect_avx2();
        let (wide, narrow) = if fused {
            (0, nd * width)
        } else {
            (nd * width, 0)
        };
        Self {
            avx2,
            neon: cfg!(target_arch = "aarch64"),
            width,
            nd,
            colsum: vec![0; wide],
            colsum16: vec![0; narrow],
            cur16: vec![0; nd],
            cur32: vec![0; nd],
            rowcost: vec![0; wide],
            prefix: vec![0; if fused { 0 } else { nd * (width + 1) }],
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

/// The lane type of the column sums, and where the scratch keeps them.
pub(crate) trait ColLane: Lane {
    fn colsum(s: &mut DenseScratch) -> &mut [Self];
}

impl ColLane for u32 {
    fn colsum(s: &mut DenseScratch) -> &mut [u32] {
        &mut s.colsum
    }
}

impl ColLane for u16 {
    fn colsum(s: &mut DenseScratch) -> &mut [u16] {
        &mut s.colsum16
    }
}

/// Moves the column sums down: adds the costs of row `add` and subtracts those of row `sub`;
/// with `SET` (and no `sub`), replaces them with row `add`'s costs.
///
/// Each pixel's `nd` lanes are updated in fixed chunks of 16 so the compiler emits full
/// vectors, with a scalar tail. Sums wrap ([`Lane`]): a column's final sum is exact.
#[inline(always)]
fn slide_rows<C: PixelCost, A: Lane, const SET: bool>(
    colsum: &mut [A],
    nd: usize,
    dmin: usize,
    rows: [RowPair<C::Px>; 2],
) {
    const L: usize = 16;
    let w = colsum.len() / nd;
    let cost = |l, r| A::of(C::cost(l, r));
    if let (true, [Some((la, ra)), None]) = (SET, rows) {
        for x in 0..w {
            let base = w - 1 - x + dmin;
            let (l, r) = (la[x], &ra[base..base + nd]);
            let (cv, ct) = colsum[x * nd..(x + 1) * nd].as_chunks_mut::<L>();
            let (rv, rt) = r.as_chunks::<L>();
            for (c, r) in cv.iter_mut().zip(rv) {
                for i in 0..L {
                    c[i] = cost(l, r[i]);
                }
            }
            for (c, &r) in ct.iter_mut().zip(rt) {
                *c = cost(l, r);
            }
        }
        return;
    }
    match rows {
        [Some((la, ra)), None] => {
            for x in 0..w {
                let base = w - 1 - x + dmin;
                let (l, r) = (la[x], &ra[base..base + nd]);
                let (cv, ct) = colsum[x * nd..(x + 1) * nd].as_chunks_mut::<L>();
                let (rv, rt) = r.as_chunks::<L>();
                for (c, r) in cv.iter_mut().zip(rv) {
                    for i in 0..L {
                        c[i] = c[i].wadd(cost(l, r[i]));
                    }
                }
                for (c, &r) in ct.iter_mut().zip(rt) {
                    *c = c.wadd(cost(l, r));
                }
            }
        }
        [None, Some((ls, rs))] => {
            for x in 0..w {
                let base = w - 1 - x + dmin;
                let (l, r) = (ls[x], &rs[base..base + nd]);
                for (c, &r) in colsum[x * nd..(x + 1) * nd].iter_mut().zip(r) {
                    *c = c.wsub(cost(l, r));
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
                        c[i] = c[i].wadd(cost(l, r[i])).wsub(cost(l0, r0[i]));
                    }
                }
                for ((c, &rv), &rv0) in ct.iter_mut().zip(rt).zip(rt0) {
                    *c = c.wadd(cost(l, rv)).wsub(cost(l0, rv0));
                }
            }
        }
        [None, None] => {}
    }
}

/// [`slide_rows`] compiled for AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn slide_rows_avx2<C: PixelCost, A: Lane, const SET: bool>(
    colsum: &mut [A],
    nd: usize,
    dmin: usize,
    rows: [RowPair<C::Px>; 2],
) {
    if let (true, true, [add, sub]) = (C::HAS_COST16, nd.is_multiple_of(16), rows)
        && let Some(cs) = A::as_u16(colsum)
    {
        // This function runs only on AVX2 CPUs, compiled for AVX2.
        return kernels::slide_u16::<Avx2, C, SET>(cs, nd, dmin, add, sub);
    }
    slide_rows::<C, A, SET>(colsum, nd, dmin, rows)
}

/// [`horizontal`] compiled for AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn horizontal_avx2(s: &mut DenseScratch, rad: usize, dmin: usize) {
    horizontal(s, rad, dmin)
}

/// One horizontal strip of the image and the scratch its thread owns.
#[derive(Debug)]
pub(crate) struct Strip {
    pub(crate) rows: std::ops::Range<usize>,
    pub(crate) scratch: DenseScratch,
    pub(crate) bufs: PxBuffers,
}

impl Strip {
    /// Strips for `threads` threads over `height` rows, with scratch for the fused kernel
    /// or the `u32` one.
    pub(crate) fn split(
        width: usize,
        height: usize,
        nd: usize,
        dmin: usize,
        threads: usize,
        px: PxKind,
        fused: bool,
    ) -> Vec<Strip> {
        let n = threads.clamp(1, height.max(1));
        let per = height.div_ceil(n);
        (0..n)
            .map(|i| Strip {
                rows: (i * per).min(height)..((i + 1) * per).min(height),
                scratch: DenseScratch::new(width, nd, fused),
                bufs: PxBuffers::new(px, width, nd, dmin),
            })
            .filter(|s| !s.rows.is_empty())
            .collect()
    }
}

/// Slides the column sums (`u32` or `u16` lanes) down the strip `rows` and hands each row's
/// to `row_done(y, scratch)`: the `u32` path then runs [`horizontal_row`], the fused one
/// [`select_row`].
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub(crate) fn for_each_row<C: PixelCost, A: ColLane>(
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
    A::colsum(s).fill(A::default());
    s.prefix_row = None;
    let slide = |s: &mut DenseScratch,
                 buf: &mut RowBuffers<C::Px>,
                 add: Option<usize>,
                 sub: Option<usize>,
                 set: bool| {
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
        let (avx2, neon) = (s.avx2, s.neon);
        let colsum = A::colsum(s);
        #[cfg(target_arch = "aarch64")]
        if neon
            && C::HAS_COST16
            && nd.is_multiple_of(16)
            && let Some(cs) = A::as_u16(colsum)
        {
            let [add, sub] = rows;
            if set {
                kernels::slide_u16::<Neon, C, true>(cs, nd, dmin, add, sub)
            } else {
                kernels::slide_u16::<Neon, C, false>(cs, nd, dmin, add, sub)
            }
            return;
        }
        let _ = neon;
        if avx2 {
            // SAFETY: `avx2` is only set when the CPU supports AVX2.
            #[cfg(target_arch = "x86_64")]
            unsafe {
                if set {
                    slide_rows_avx2::<C, A, true>(colsum, nd, dmin, rows)
                } else {
                    slide_rows_avx2::<C, A, false>(colsum, nd, dmin, rows)
                }
            };
        } else if set {
            slide_rows::<C, A, true>(colsum, nd, dmin, rows);
        } else {
            slide_rows::<C, A, false>(colsum, nd, dmin, rows);
        }
    };
    let first = rows.start;
    // A one-row window (radius 0) instead sets the column sums to each row's costs: no
    // warm-up and no row to subtract.
    let direct = rad == 0;
    if !direct {
        for y in first.saturating_sub(rad + 1)..(first + rad).min(h) {
            slide(s, buf, Some(y), None, false);
        }
    }
    for y in rows {
        let add = (y + rad < h).then_some(y + rad);
        let sub = y.checked_sub(rad + 1).filter(|_| !direct);
        slide(s, buf, add, sub, direct);
        row_done(y, s);
    }
}

/// [`horizontal`] for the current row, AVX2 where the CPU has it: `rowcost` from the `u32`
/// column sums.
pub(crate) fn horizontal_row(s: &mut DenseScratch, rad: usize, dmin: usize) {
    if s.avx2 {
        // SAFETY: `avx2` is only set when the CPU supports AVX2.
        #[cfg(target_arch = "x86_64")]
        unsafe {
            horizontal_avx2(s, rad, dmin)
        };
    } else {
        horizontal(s, rad, dmin);
    }
}

/// The fused kernel's second half, for one row: the window sums slide along the row over the
/// `u16` column sums in `H` lanes (`u16` where [`crate::cost::fits_u16`] proves the window's
/// bound, else `u32`), and each pixel selects from its own sums at once, so no cost row is
/// written. A pixel's curve is cut to the disparities it searches (a prefix), which selects
/// exactly what the `UNSEARCHED`-marked row does. Writes the row's disparities.
pub(crate) fn select_row<H: Lane>(
    s: &mut DenseScratch,
    rad: usize,
    dmin: usize,
    post: &PostParams,
    row: &mut [f32],
) where
    DenseScratch: CurLane<H>,
{
    #[cfg(any(target_arch = "x86_64", target_arch = "aarch64"))]
    let (narrow, shape) = (size_of::<H>() == 2, (s.width, s.nd));
    #[cfg(target_arch = "aarch64")]
    if s.neon {
        let cs = &s.colsum16;
        if kernels::select_row::<Neon>(cs, shape, (rad, dmin), post, narrow, row) {
            return;
        }
    }
    if s.avx2 {
        // SAFETY: `avx2` is only set when the CPU supports AVX2.
        #[cfg(target_arch = "x86_64")]
        unsafe {
            if !select_registers_avx2(&s.colsum16, shape, (rad, dmin), post, narrow, row) {
                select_row_avx2::<H>(s, rad, dmin, post, row)
            }
        };
    } else {
        select_row_kernel::<H, false>(s, rad, dmin, post, row);
    }
}

/// Where the scratch keeps the fused kernel's running sums of lane type `H`.
pub(crate) trait CurLane<H> {
    fn parts(&mut self) -> (&[u16], &mut [H]);
}

impl CurLane<u16> for DenseScratch {
    fn parts(&mut self) -> (&[u16], &mut [u16]) {
        (&self.colsum16, &mut self.cur16)
    }
}

impl CurLane<u32> for DenseScratch {
    fn parts(&mut self) -> (&[u16], &mut [u32]) {
        (&self.colsum16, &mut self.cur32)
    }
}

/// [`kernels::select_row`] on the AVX2 vectors.
///
/// # Safety
///
/// The CPU must support AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn select_registers_avx2(
    cs: &[u16],
    shape: (usize, usize),
    rd: (usize, usize),
    post: &PostParams,
    narrow: bool,
    row: &mut [f32],
) -> bool {
    kernels::select_row::<Avx2>(cs, shape, rd, post, narrow, row)
}

/// [`select_row_kernel`] compiled for AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn select_row_avx2<H: Lane>(
    s: &mut DenseScratch,
    rad: usize,
    dmin: usize,
    post: &PostParams,
    row: &mut [f32],
) where
    DenseScratch: CurLane<H>,
{
    select_row_kernel::<H, true>(s, rad, dmin, post, row)
}

/// The curve's minimum and first index: with `AVX` (only inside AVX2 code) the lane's AVX2
/// kernel, else the portable one.
#[inline(always)]
fn argmin<H: Lane, const AVX: bool>(curve: &[H]) -> Option<(H, usize)> {
    #[cfg(target_arch = "x86_64")]
    if AVX {
        // SAFETY: `AVX` is true only in `select_row_avx2`, which runs only on AVX2 CPUs.
        return unsafe { H::argmin_avx2(curve) };
    }
    crate::select::argmin(curve)
}

#[inline(always)]
fn select_row_kernel<H: Lane, const AVX: bool>(
    s: &mut DenseScratch,
    rad: usize,
    dmin: usize,
    post: &PostParams,
    row: &mut [f32],
) where
    DenseScratch: CurLane<H>,
{
    const L: usize = 16;
    let (w, nd) = (s.width, s.nd);
    let (cs, cur) = s.parts();
    let first = (dmin + rad).min(w);
    row[..first].fill(INVALID);
    if rad >= w {
        return;
    }
    cur.fill(H::default());
    for x in 0..=(2 * rad).min(w - 1) {
        for (a, &c) in cur.iter_mut().zip(&cs[x * nd..(x + 1) * nd]) {
            *a = a.wadd(H::of16(c));
        }
    }
    for x in rad..w {
        if x > rad {
            let gone = &cs[(x - rad - 1) * nd..(x - rad) * nd];
            let (cv, ct) = cur.as_chunks_mut::<L>();
            let (gv, gt) = gone.as_chunks::<L>();
            if x + rad < w {
                let new = &cs[(x + rad) * nd..(x + rad + 1) * nd];
                let (nv, nt) = new.as_chunks::<L>();
                for ((c, n), g) in cv.iter_mut().zip(nv).zip(gv) {
                    // Whole chunks through locals: the compiler cannot see that `cur` and
                    // `cs` never overlap.
                    let (mut v, n, g) = (*c, *n, *g);
                    for i in 0..L {
                        v[i] = v[i].wadd(H::of16(n[i])).wsub(H::of16(g[i]));
                    }
                    *c = v;
                }
                for ((c, &n), &g) in ct.iter_mut().zip(nt).zip(gt) {
                    *c = c.wadd(H::of16(n)).wsub(H::of16(g));
                }
            } else {
                for (c, g) in cv.iter_mut().zip(gv) {
                    let (mut v, g) = (*c, *g);
                    for i in 0..L {
                        v[i] = v[i].wsub(H::of16(g[i]));
                    }
                    *c = v;
                }
                for (c, &g) in ct.iter_mut().zip(gt) {
                    *c = c.wsub(H::of16(g));
                }
            }
        }
        if x >= first {
            // Pixel x searches k <= x - rad - dmin only.
            let curve = &cur[..(x + 1 - rad - dmin).min(nd)];
            let m = argmin::<H, AVX>(curve);
            row[x] = crate::select::select_with(curve, post, m)
                .map_or(INVALID, |(_, pos)| dmin as f32 + pos);
        }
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
