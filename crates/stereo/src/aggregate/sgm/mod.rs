//! Semi-global path aggregation (Hirschmüller 2008, "Stereo Processing by Semiglobal Matching
//! and Mutual Information", eq. 13): a cost volume in, a smoothed cost volume out.
//!
//! This module owns one stage only. It does not compute costs (census, ZNCC, ... live
//! elsewhere) and does not pick disparities; it takes a `[y][x][k]` volume of `u16` costs and
//! writes the sum over paths `r` of
//!
//! ```text
//! L_r(p, k) = C(p, k) + min(L_r(p-r, k),
//!                           L_r(p-r, k-1) + P1,
//!                           L_r(p-r, k+1) + P1,
//!                           min_i L_r(p-r, i) + P2)
//!                     - min_i L_r(p-r, i)
//! ```
//!
//! with `L_r(p, k) = C(p, k)` where `p - r` leaves the image, and neighbours `k ± 1` outside
//! `0..ndisp` simply absent.
//!
//! Why the API looks like this:
//!
//! * **`u16` all the way.** Subtracting the previous minimum keeps every `L_r <= max_cost + P2`,
//!   so a sum over `paths` paths fits in `u16` when `paths * (max_cost + P2) <= u16::MAX`. That
//!   bound is checked, never assumed, and it lets the inner loops use plain wrapping `u16`
//!   arithmetic: twice the lanes of `u32` and no overflow checks.
//! * **Scratch sized once.** [`Aggregator::new`] allocates per-row state for one image size;
//!   [`Aggregator::aggregate`] allocates nothing and writes into a caller-owned buffer. It does
//!   not hold the `paths` full `L_r` volumes that the textbook form needs: a top-to-bottom pass
//!   handles the paths arriving from the left, top-left, top and top-right, a bottom-to-top
//!   pass those from the other four, and each keeps only the previous row's `L` values.
//! * **Contiguous disparities.** Every inner loop runs over `k` on plain slices, so the compiler
//!   can vectorise it without intrinsics or `unsafe`.
//! * **A reference that defines the result.** [`reference_aggregate`] holds each path's `L_r`
//!   volume explicitly in `u32`; property tests require the fast version to equal it bit for bit.

pub(crate) mod chunks;
pub(crate) mod frame;
pub(crate) mod kernels;
pub(crate) mod rows;

pub use crate::base::sgm_params::{Paths, SgmError, SgmParams};

/// Semi-global aggregation for one image size and disparity count, with all its scratch.
///
/// ```
/// use stereo::sgm::{Aggregator, SgmParams};
/// let (w, h, n) = (4, 3, 5);
/// // A volume whose best disparity is 2 everywhere.
/// let cost: Vec<u16> = (0..w * h * n).map(|i| if i % n == 2 { 0 } else { 40 }).collect();
/// let mut agg = Aggregator::new(w, h, n);
/// let mut out = vec![0; w * h * n];
/// agg.aggregate(&SgmParams::default(), &cost, 63, &mut out)?;
/// let best = (0..n).min_by_key(|&k| out[k]).unwrap(); // the first pixel's WTA
/// assert_eq!((best, out[best]), (2, 0));
/// # Ok::<(), stereo::sgm::SgmError>(())
/// ```
#[derive(Debug, Clone)]
pub struct Aggregator {
    width: usize,
    height: usize,
    ndisp: usize,
    /// `width * height * ndisp`.
    len: usize,
    /// The vertical path's row state.
    vert: RowPath,
    /// The two diagonal paths' row state.
    diag: [RowPath; 2],
    /// The horizontal path's previous and current pixel, swapped at each step.
    line: [Vec<u16>; 2],
    /// The vertical path's new `L` of one pixel, before it replaces the old one in `vert`.
    pixel: Vec<u16>,
}

impl Aggregator {
    /// Scratch for `width` x `height` images with `ndisp` disparities, enough for
    /// [`Paths::Eight`]: see [`Aggregator::scratch_bytes`].
    ///
    /// Zero sizes are allowed; such an aggregator accepts only empty volumes.
    ///
    /// # Panics
    ///
    /// If `width * height * ndisp` overflows `usize`.
    pub fn new(width: usize, height: usize, ndisp: usize) -> Self {
        let len = width
            .checked_mul(height)
            .and_then(|v| v.checked_mul(ndisp))
            .expect("SGM volume width * height * ndisp overflows usize");
        let row = width * ndisp;
        Self {
            width,
            height,
            ndisp,
            len,
            vert: RowPath::new(row, width),
            diag: std::array::from_fn(|_| RowPath::new(row, width)),
            line: std::array::from_fn(|_| vec![0; ndisp]),
            pixel: vec![0; ndisp],
        }
    }

    /// Image width it was built for.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Image height it was built for.
    pub fn height(&self) -> usize {
        self.height
    }

    /// Number of disparities it was built for.
    pub fn ndisp(&self) -> usize {
        self.ndisp
    }

    /// Bytes of scratch it holds: `2 * (3 * width * ndisp + 3 * width + 3 * ndisp)`.
    ///
    /// That is, in `u16`s: the previous row's `L` and per-pixel minimum for each of the three
    /// row-to-row directions of a pass (vertical and two diagonals; the backward pass reuses
    /// the forward pass's rows), two pixels of `L` for the horizontal path, and one pixel of
    /// `L` in flight for the vertical path. It does not depend on the image height.
    /// [`Paths::Four`] uses a third of the row state but the same allocation.
    pub fn scratch_bytes(&self) -> usize {
        let rows = [&self.vert, &self.diag[0], &self.diag[1]];
        let u16s = rows.iter().map(|r| r.l.len() + r.mins.len()).sum::<usize>()
            + self.line.iter().map(Vec::len).sum::<usize>()
            + self.pixel.len();
        u16s * size_of::<u16>()
    }

    /// Aggregates `cost` into `out`: `out[y][x][k]` is the sum over `params.paths` of
    /// `L_r(p, k)` (see the [module docs](crate::aggregate::sgm) for the recurrence).
    ///
    /// `cost` and `out` are `[y][x][k]` volumes, `k = 0..ndisp` contiguous, of length
    /// `width * height * ndisp`. `max_cost` bounds every entry of `cost` (63 for a 9x7 census).
    ///
    /// Refuses, before writing anything to `out`, invalid `params`
    /// ([`SgmParams::validate`]), a `max_cost` too large for the penalties
    /// ([`SgmParams::check_max_cost`]), buffers of the wrong length and a `cost` entry above
    /// `max_cost`. Allocates nothing and never panics.
    pub fn aggregate(
        &mut self,
        params: &SgmParams,
        cost: &[u16],
        max_cost: u16,
        out: &mut [u16],
    ) -> Result<(), SgmError> {
        #[cfg(target_arch = "x86_64")]
        if crate::base::cpu::detect_avx2() {
            // SAFETY: the CPU supports AVX2, checked just above.
            return unsafe { self.aggregate_avx2(params, cost, max_cost, out) };
        }
        self.aggregate_impl(params, cost, max_cost, out)
    }

    /// [`Aggregator::aggregate`] compiled for AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn aggregate_avx2(
        &mut self,
        params: &SgmParams,
        cost: &[u16],
        max_cost: u16,
        out: &mut [u16],
    ) -> Result<(), SgmError> {
        self.aggregate_impl(params, cost, max_cost, out)
    }

    #[inline(always)]
    fn aggregate_impl(
        &mut self,
        params: &SgmParams,
        cost: &[u16],
        max_cost: u16,
        out: &mut [u16],
    ) -> Result<(), SgmError> {
        params.validate()?;
        params.check_max_cost(max_cost)?;
        for (what, got) in [("cost", cost.len()), ("out", out.len())] {
            if got != self.len {
                return Err(SgmError::LengthMismatch {
                    what,
                    got,
                    want: self.len,
                    width: self.width,
                    height: self.height,
                    ndisp: self.ndisp,
                });
            }
        }
        // A max, not a find: one vectorised pass, then the index only on failure.
        if cost.iter().copied().max().is_some_and(|m| m > max_cost) {
            let index = cost.iter().position(|&c| c > max_cost).unwrap_or(0);
            return Err(SgmError::CostAboveMax {
                index,
                value: cost[index],
                max_cost,
            });
        }
        if self.len == 0 {
            return Ok(());
        }
        let pen = Penalties {
            p1: params.p1,
            p2: params.p2,
        };
        let diagonals = params.paths == Paths::Eight;
        let n = self.ndisp;
        let row_len = self.width * n;
        let Self {
            vert,
            diag: [diag_a, diag_b],
            line: [line_a, line_b],
            pixel,
            ..
        } = self;

        // Forward pass, top to bottom: paths from the left (which writes `out`), the top, the
        // top-left (previous pixel at x - 1) and the top-right (x + 1).
        let rows = cost
            .chunks_exact(row_len)
            .zip(out.chunks_exact_mut(row_len));
        for (y, (c_row, o_row)) in rows.enumerate() {
            let first = y == 0;
            horizontal::<true>(c_row, o_row, n, pen, Scan::Ascending, line_a, line_b);
            vert.vertical(first, c_row, o_row, n, pen, pixel);
            if diagonals {
                diag_a.diagonal(first, Diag::FromLeft, c_row, o_row, n, pen);
                diag_b.diagonal(first, Diag::FromRight, c_row, o_row, n, pen);
            }
        }

        // Backward pass, bottom to top, adding: from the right, the bottom, the bottom-right
        // (x + 1) and the bottom-left (x - 1). The row state starts afresh at the bottom row.
        let rows = cost
            .chunks_exact(row_len)
            .zip(out.chunks_exact_mut(row_len));
        for (i, (c_row, o_row)) in rows.rev().enumerate() {
            let first = i == 0;
            horizontal::<false>(c_row, o_row, n, pen, Scan::Descending, line_a, line_b);
            vert.vertical(first, c_row, o_row, n, pen, pixel);
            if diagonals {
                diag_a.diagonal(first, Diag::FromRight, c_row, o_row, n, pen);
                diag_b.diagonal(first, Diag::FromLeft, c_row, o_row, n, pen);
            }
        }
        Ok(())
    }
}

#[derive(Debug, Clone, Copy)]
struct Penalties {
    p1: u16,
    p2: u16,
}

/// Order in which a horizontal path visits a row.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Scan {
    Ascending,
    Descending,
}

/// Where a diagonal path's previous pixel lies in the previous row of the pass.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Diag {
    /// At `x - 1`.
    FromLeft,
    /// At `x + 1`.
    FromRight,
}

/// The horizontal path along one row. `ASSIGN` writes `out` rather than adding to it: the first
/// path of the forward pass, which saves clearing `out`.
#[inline(always)]
fn horizontal<'a, const ASSIGN: bool>(
    c_row: &[u16],
    o_row: &mut [u16],
    n: usize,
    pen: Penalties,
    scan: Scan,
    mut prev: &'a mut [u16],
    mut cur: &'a mut [u16],
) {
    let pixels = c_row.chunks_exact(n).zip(o_row.chunks_exact_mut(n));
    let mut run = |first: bool, (c, o): (&[u16], &mut [u16]), prev_min: u16| -> u16 {
        let m = if first {
            start::<ASSIGN>(c, cur, o)
        } else {
            step::<ASSIGN>(c, prev, prev_min, pen, cur, o)
        };
        std::mem::swap(&mut prev, &mut cur);
        m
    };
    let mut prev_min = 0;
    match scan {
        Scan::Ascending => {
            for (x, px) in pixels.enumerate() {
                prev_min = run(x == 0, px, prev_min);
            }
        }
        Scan::Descending => {
            for (x, px) in pixels.rev().enumerate() {
                prev_min = run(x == 0, px, prev_min);
            }
        }
    }
}

/// One row-to-row path's state: the previous row's `L`, `[x][k]`, updated in place as the
/// pass moves down (or up) a row, and each pixel's `min_k L`.
#[derive(Debug, Clone)]
struct RowPath {
    l: Vec<u16>,
    mins: Vec<u16>,
}

impl RowPath {
    fn new(row: usize, width: usize) -> Self {
        Self {
            l: vec![0; row],
            mins: vec![0; width],
        }
    }

    /// The vertical path: one row, from the same pixel of the previous row of the pass, whose
    /// `L` is in `self.l` and is replaced by this row's.
    #[inline(always)]
    fn vertical(
        &mut self,
        first_row: bool,
        c_row: &[u16],
        o_row: &mut [u16],
        n: usize,
        pen: Penalties,
        pixel: &mut [u16],
    ) {
        let Self { l: l_row, mins } = self;
        let pixels = c_row
            .chunks_exact(n)
            .zip(o_row.chunks_exact_mut(n))
            .zip(l_row.chunks_exact_mut(n).zip(mins.iter_mut()));
        for ((c, o), (l, m)) in pixels {
            if first_row {
                *m = start::<false>(c, l, o);
            } else {
                // `step` reads neighbours k - 1 and k + 1 of the old `L`, so it cannot overwrite
                // it in place: go through one pixel of scratch instead of a second row.
                *m = step::<false>(c, l, *m, pen, pixel, o);
                l.copy_from_slice(pixel);
            }
        }
    }

    /// A diagonal path: one row, from a neighbour of the same pixel in the previous row of the
    /// pass, whose `L` is in `self.l` and is replaced by this row's. Visiting `x` away from that
    /// neighbour (descending for [`Diag::FromLeft`]) means each old value is read before it is
    /// overwritten, so one row suffices.
    #[inline(always)]
    fn diagonal(
        &mut self,
        first_row: bool,
        from: Diag,
        c_row: &[u16],
        o_row: &mut [u16],
        n: usize,
        pen: Penalties,
    ) {
        let Self { l: l_row, mins } = self;
        let width = mins.len();
        let px = |x: usize| x * n..(x + 1) * n;
        if first_row {
            let pixels = c_row
                .chunks_exact(n)
                .zip(o_row.chunks_exact_mut(n))
                .zip(l_row.chunks_exact_mut(n).zip(mins.iter_mut()));
            for ((c, o), (l, m)) in pixels {
                *m = start::<false>(c, l, o);
            }
            return;
        }
        match from {
            Diag::FromLeft => {
                for x in (1..width).rev() {
                    let (before, at) = l_row.split_at_mut(x * n);
                    let prev = &before[px(x - 1)];
                    mins[x] = step::<false>(
                        &c_row[px(x)],
                        prev,
                        mins[x - 1],
                        pen,
                        &mut at[..n],
                        &mut o_row[px(x)],
                    );
                }
                // The path enters the image at the left edge.
                mins[0] = start::<false>(&c_row[px(0)], &mut l_row[px(0)], &mut o_row[px(0)]);
            }
            Diag::FromRight => {
                for x in 0..width - 1 {
                    let (upto, after) = l_row.split_at_mut((x + 1) * n);
                    let prev = &after[..n];
                    mins[x] = step::<false>(
                        &c_row[px(x)],
                        prev,
                        mins[x + 1],
                        pen,
                        &mut upto[px(x)],
                        &mut o_row[px(x)],
                    );
                }
                let last = width - 1;
                mins[last] =
                    start::<false>(&c_row[px(last)], &mut l_row[px(last)], &mut o_row[px(last)]);
            }
        }
    }
}

/// The first pixel of a path: `L = C`. Returns `min_k L`.
#[inline(always)]
fn start<const ASSIGN: bool>(cost: &[u16], l: &mut [u16], out: &mut [u16]) -> u16 {
    let mut new_min = u16::MAX;
    for ((l, o), &c) in l.iter_mut().zip(out.iter_mut()).zip(cost) {
        *l = c;
        *o = if ASSIGN { c } else { o.wrapping_add(c) };
        new_min = new_min.min(c);
    }
    new_min
}

/// One step of the recurrence: `l = L_r(p, .)` from `prev = L_r(p - r, .)` and its minimum,
/// added into (or, with `ASSIGN`, written to) `out`. Returns `min_k l`.
///
/// All slices have `ndisp` entries. The arithmetic cannot wrap under the bound checked by
/// [`SgmParams::check_max_cost`] with at least 4 paths: every `L <= max_cost + p2 <= 16383`,
/// so `L + p1` and `prev_min + p2` stay below 32767, every candidate is `>= prev_min`, and the
/// sum over paths fits by the bound itself. Wrapping operations just spare the checks.
#[inline(always)]
fn step<const ASSIGN: bool>(
    cost: &[u16],
    prev: &[u16],
    prev_min: u16,
    pen: Penalties,
    l: &mut [u16],
    out: &mut [u16],
) -> u16 {
    let n = cost.len();
    let (prev, l, out) = (&prev[..n], &mut l[..n], &mut out[..n]);
    let Penalties { p1, p2 } = pen;
    let jump = prev_min.wrapping_add(p2);
    let mut new_min = u16::MAX;
    let mut emit = |c: u16, best: u16, l: &mut u16, o: &mut u16| {
        let v = c.wrapping_add(best.wrapping_sub(prev_min));
        *l = v;
        *o = if ASSIGN { v } else { o.wrapping_add(v) };
        new_min = new_min.min(v);
    };

    // The two ends have one disparity neighbour (none when n == 1).
    let mut best = prev[0].min(jump);
    if n > 1 {
        best = best.min(prev[1].wrapping_add(p1));
    }
    emit(cost[0], best, &mut l[0], &mut out[0]);
    if n > 1 {
        let k = n - 1;
        let best = prev[k].min(jump).min(prev[k - 1].wrapping_add(p1));
        emit(cost[k], best, &mut l[k], &mut out[k]);
    }
    if n > 2 {
        let inner = (cost[1..n - 1].iter())
            .zip(&prev[..n - 2])
            .zip(&prev[1..n - 1])
            .zip(&prev[2..]);
        let dst = l[1..n - 1].iter_mut().zip(out[1..n - 1].iter_mut());
        for ((((&c, &below), &same), &above), (l, o)) in inner.zip(dst) {
            let best = same
                .min(below.wrapping_add(p1))
                .min(above.wrapping_add(p1))
                .min(jump);
            emit(c, best, l, o);
        }
    }
    new_min
}

/// Naive reference for [`Aggregator::aggregate`]: builds each path's whole `L_r` volume in
/// `u32`, straight from the recurrence, and sums them. Clarity over speed; it allocates.
///
/// `cost` is a `[y][x][k]` volume as for [`Aggregator::aggregate`]; `params` are not validated.
///
/// # Panics
///
/// If `cost.len() != width * height * ndisp`, or if a sum does not fit in `u16` (it cannot
/// when the bound of [`SgmParams::check_max_cost`] holds for the largest cost).
pub fn reference_aggregate(
    params: &SgmParams,
    width: usize,
    height: usize,
    ndisp: usize,
    cost: &[u16],
) -> Vec<u16> {
    assert_eq!(
        cost.len(),
        width * height * ndisp,
        "cost volume length vs {width}x{height}x{ndisp}"
    );
    let (p1, p2) = (u32::from(params.p1), u32::from(params.p2));
    let at = |x: usize, y: usize| (y * width + x) * ndisp;
    let mut total = vec![0u32; cost.len()];
    for &(dx, dy) in params.paths.steps() {
        // Visit every pixel after its predecessor p - r = (x - dx, y - dy).
        let xs: Vec<usize> = if dx < 0 {
            (0..width).rev().collect()
        } else {
            (0..width).collect()
        };
        let ys: Vec<usize> = if dy < 0 {
            (0..height).rev().collect()
        } else {
            (0..height).collect()
        };
        let mut l = vec![0u32; cost.len()];
        for &y in &ys {
            for &x in &xs {
                let p = at(x, y);
                let (qx, qy) = (x.checked_add_signed(-dx), y.checked_add_signed(-dy));
                let q = match (qx, qy) {
                    (Some(qx), Some(qy)) if qx < width && qy < height => Some(at(qx, qy)),
                    _ => None,
                };
                for k in 0..ndisp {
                    let c = u32::from(cost[p + k]);
                    l[p + k] = match q {
                        None => c,
                        Some(q) => {
                            let prev = &l[q..q + ndisp];
                            let prev_min = *prev.iter().min().expect("ndisp > 0 here");
                            let mut best = prev[k].min(prev_min + p2);
                            if k > 0 {
                                best = best.min(prev[k - 1] + p1);
                            }
                            if k + 1 < ndisp {
                                best = best.min(prev[k + 1] + p1);
                            }
                            c + best - prev_min
                        }
                    };
                }
            }
        }
        for (t, v) in total.iter_mut().zip(&l) {
            *t += v;
        }
    }
    total
        .into_iter()
        .map(|v| u16::try_from(v).expect("aggregated cost overflows u16"))
        .collect()
}
