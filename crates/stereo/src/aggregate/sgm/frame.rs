//! A frame in SGM mode, fused row by row: each row's window costs (or one-pixel costs)
//! normalised into the cost volume and aggregated along the forward paths on the way down,
//! then the backward paths on the way up completing each row's total, selected at once
//! (winner, uniqueness, sub-pixel, left-right check). With several threads, see
//! [`SgmThreads`].

use crate::aggregate::dense::{self, DenseScratch, Strip};
use crate::aggregate::sgm::rows::{self as sgm_rows, Pass, RowSgm};
use crate::base::disparity::INVALID;
use crate::base::error::{bytes_of, try_zeroed};
use crate::base::image::Plane;
use crate::base::par::{both, each};
use crate::base::params::{ConfigError, Cost, MatchParams, Subpixel};
use crate::cost::PixelCost;
use crate::cost::sgm as sgm_cost;
use crate::cost::window::Ctx;
use crate::post::lr::lr_check_rows;
use crate::prepare::rows::{PxBuffers, PxKind, StripPx, reversed};
use crate::select;
use crate::select::row::RowScratch;

#[derive(Debug)]
pub(crate) struct SgmScratch {
    rows: DenseScratch,
    /// The normalised cost volume, `[y][x][k]` with `k` padded to [`sgm_rows::padded`].
    volume: Vec<u8>,
    /// The forward paths' sum, the same layout.
    aggregated: Vec<u16>,
    /// One row's total aggregate, `[x][k]`, selected from while in cache.
    total: Vec<u16>,
    /// The census cost rows' split codes ([`sgm_cost::row`]).
    nibbles: Vec<u64>,
    aggregator: RowSgm,
    /// The reversed right rows of the one-thread run, of grey values or census codes.
    rev: PxBuffers,
    /// The scratch of the threaded run, with more than one thread ([`SgmThreads`]).
    threads: Option<Box<SgmThreads>>,
}

/// SGM on several threads, bit-identical to one:
///
/// 1. the cost volume in row strips, one per thread, each with its own window sums (with
///    one-pixel costs, cheap beside the aggregation, each pass of step 2 makes its half's);
/// 2. the forward pass over the top half's rows beside the backward pass over the bottom
///    half's, the latter adding its paths to zeros, into the bottom half of `aggregated`;
/// 3. the forward pass over the bottom half, adding the backward sums there, beside the
///    backward pass over the top half, adding the forward sums there: each row's total is
///    then complete and selected at once.
///
/// Integer sums do not depend on their order, so the totals are the one-thread ones; the
/// aggregation runs on two threads (the two passes), the cost volume on all.
#[derive(Debug)]
struct SgmThreads {
    strips: Vec<SgmStrip>,
    /// The backward pass's aggregator (the forward one is [`SgmScratch::aggregator`]).
    back: RowSgm,
    /// A row of zeros: the forward sums of the rows the backward pass runs first.
    zeros: Vec<u16>,
    /// The forward pass's rows in step 3, and the backward pass's totals.
    fwd_row: Vec<u16>,
    back_total: Vec<u16>,
    /// The selection scratch of the backward pass (the forward one is the matcher's).
    back_rows: RowScratch,
}

/// One thread's strip of the cost volume and its scratch.
#[derive(Debug)]
struct SgmStrip {
    strip: Strip,
    nibbles: Vec<u64>,
}

impl SgmScratch {
    /// What [`SgmScratch::new`] and [`SgmScratch::set_threads`] allocate, as parts of a
    /// memory estimate.
    pub(crate) fn bytes(
        p: &MatchParams,
        (w, h): (u64, u64),
        threads: usize,
        parts: &mut Vec<(&'static str, u64)>,
    ) {
        let (nd, dmin) = (p.range.count() as u64, p.range.min() as u64);
        let lanes = sgm_rows::LANES as u64;
        let row = w.saturating_mul(nd.div_ceil(lanes).saturating_mul(lanes));
        let volume = row.saturating_mul(h);
        parts.push((
            "SGM cost volume and aggregate (width x height x disparities x 3 bytes)",
            volume.saturating_add(bytes_of::<u16>(volume)),
        ));
        let paths = RowSgm::bytes(w, nd);
        let nibbles = bytes_of::<u64>(w.saturating_add(nd).saturating_add(dmin).saturating_mul(2));
        let strip = nibbles
            .saturating_add(DenseScratch::bytes(w, nd, false))
            .saturating_add(PxBuffers::bytes(PxKind::of(p), w, nd, dmin));
        parts.push((
            "SGM path state (width x disparities)",
            paths
                .saturating_add(bytes_of::<u16>(row))
                .saturating_add(strip),
        ));
        if threads > 1 {
            // A strip's scratch per thread for the cost volume; the backward pass's path
            // state, three rows of sums and its selection rows.
            let strips = threads.clamp(1, h.max(1) as usize) as u64;
            parts.push((
                "SGM scratch per thread",
                strip
                    .saturating_mul(strips)
                    .saturating_add(paths)
                    .saturating_add(bytes_of::<u16>(row.saturating_mul(3)))
                    .saturating_add(RowScratch::bytes(w, p)),
            ));
        }
    }

    /// The cost volume, its aggregate and the row state for `width x height` images.
    pub(crate) fn new(p: &MatchParams, width: usize, height: usize) -> Result<Self, ConfigError> {
        let (nd, dmin) = (p.range.count(), p.range.min() as usize);
        let cells = (width * height).checked_mul(sgm_rows::padded(nd));
        Ok(Self {
            rows: DenseScratch::new(width, nd, false),
            volume: try_zeroed(cells, "the SGM cost volume")?,
            aggregated: try_zeroed(cells, "the SGM aggregate")?,
            total: vec![0; width * sgm_rows::padded(nd)],
            nibbles: vec![0; 2 * (width + nd + dmin)],
            aggregator: RowSgm::new(width, nd),
            rev: PxBuffers::new(PxKind::of(p), width, nd, dmin),
            threads: None,
        })
    }

    /// The scratch of `threads` threads ([`SgmThreads`]; none for one), running the AVX2
    /// or NEON kernels where `avx2` or `neon`.
    pub(crate) fn set_threads(
        &mut self,
        p: &MatchParams,
        (w, h): (usize, usize),
        threads: usize,
        (avx2, neon): (bool, bool),
    ) {
        let (nd, dmin) = (p.range.count(), p.range.min() as usize);
        self.threads = (threads > 1).then(|| {
            let strips = Strip::split(w, h, nd, dmin, threads, PxKind::of(p), false)
                .into_iter()
                .map(|mut strip| {
                    strip.scratch.avx2 = avx2;
                    strip.scratch.neon = neon;
                    SgmStrip {
                        strip,
                        nibbles: vec![0; 2 * (w + nd + dmin)],
                    }
                })
                .collect();
            let row_len = w * sgm_rows::padded(nd);
            let mut back = RowSgm::new(w, nd);
            if !neon {
                back.use_portable_kernels();
            }
            Box::new(SgmThreads {
                strips,
                back,
                zeros: vec![0; row_len],
                fwd_row: vec![0; row_len],
                back_total: vec![0; row_len],
                back_rows: RowScratch::new(w, p),
            })
        });
    }

    /// Runs the portable kernels even where AVX2 or NEON ones are available.
    pub(crate) fn use_portable_kernels(&mut self) {
        self.rows.avx2 = false;
        self.rows.neon = false;
        self.aggregator.use_portable_kernels();
        if let Some(t) = &mut self.threads {
            t.back.use_portable_kernels();
            for st in &mut t.strips {
                st.strip.scratch.avx2 = false;
                st.strip.scratch.neon = false;
            }
        }
    }
}

/// Matches a frame into `map`: on `pool`'s threads where there are several
/// ([`sgm_threaded`]), else fused row by row on this one.
pub(crate) fn run<C: PixelCost>(
    ctx: &Ctx,
    sgm: &mut SgmScratch,
    rs: &mut RowScratch,
    pool: Option<&rayon::ThreadPool>,
    left: Plane<C::Px>,
    right: Plane<C::Px>,
    map: &mut [f32],
) where
    C::Px: StripPx,
{
    let (w, h, p) = (ctx.w, ctx.h, ctx.p);
    let (rad, dmin, nd) = (ctx.rad(), ctx.dmin(), p.range.count());
    let SgmScratch {
        rows,
        volume,
        aggregated,
        total,
        nibbles,
        aggregator,
        rev,
        threads,
    } = sgm;
    let rev = C::Px::pick(rev);
    let np = sgm_rows::padded(nd);
    let row_len = w * np;
    let avx2 = rows.avx2;
    // A one-pixel SAD or census window: each row's normalised costs straight from
    // the pixels, then the forward paths.
    let unit1 = (rad == 0 && matches!(p.cost, Cost::Sad | Cost::Census))
        .then(|| sgm_cost::Unit::new(ctx.unit()))
        .flatten();
    if let (Some(pool), Some(t)) = (pool, threads.as_deref_mut()) {
        let flags = (rows.avx2, rows.neon);
        let bufs = (&mut volume[..], &mut aggregated[..], &mut map[..]);
        sgm_threaded::<C>(
            ctx, pool, t, flags, unit1, rs, aggregator, bufs, &left, &right,
        );
        return;
    }
    if let Some(unit) = unit1 {
        let buf = rev.one();
        for y in 0..h {
            reversed(right.row(y), C::Px::default(), buf);
            let (c, a) = (
                &mut volume[y * row_len..(y + 1) * row_len],
                &mut aggregated[y * row_len..(y + 1) * row_len],
            );
            let l = left.row(y);
            let shape = (dmin, nd, np);
            if avx2 {
                // SAFETY: `avx2` is only set when the CPU supports AVX2.
                #[cfg(target_arch = "x86_64")]
                unsafe {
                    sgm_forward1_avx2::<C>(ctx, y, l, buf, shape, unit, nibbles, aggregator, c, a)
                };
            } else {
                sgm_forward1::<C>(
                    ctx, y, l, buf, shape, unit, nibbles, aggregator, c, a, false,
                );
            }
        }
    }
    // Forward: each row's costs, normalised into the volume, then the forward paths.
    if unit1.is_none() {
        dense::for_each_row::<C, u32>(
            rows,
            rev,
            C::Px::default(),
            rad,
            dmin,
            h,
            0..h,
            &left,
            &right,
            |y, s| {
                dense::horizontal_row(s, rad, dmin);
                let (c, a) = (
                    &mut volume[y * row_len..(y + 1) * row_len],
                    &mut aggregated[y * row_len..(y + 1) * row_len],
                );
                if s.avx2 {
                    // SAFETY: `avx2` is only set when the CPU supports AVX2.
                    #[cfg(target_arch = "x86_64")]
                    unsafe {
                        sgm_forward_avx2(ctx, y, s, aggregator, c, a)
                    };
                } else {
                    sgm_forward(ctx, y, s, aggregator, c, a);
                }
            },
        );
    }
    // Backward: the other paths complete each row's aggregate, then its selection.
    for y in (0..h).rev() {
        let (c, a) = (
            &volume[y * row_len..(y + 1) * row_len],
            &aggregated[y * row_len..(y + 1) * row_len],
        );
        let row = &mut map[y * w..(y + 1) * w];
        let t = &mut total[..];
        if rows.avx2 {
            // SAFETY: `avx2` is only set when the CPU supports AVX2.
            #[cfg(target_arch = "x86_64")]
            unsafe {
                sgm_backward_avx2(ctx, y, rows, rs, aggregator, c, a, t, row)
            };
        } else {
            sgm_backward::<false>(ctx, y, rows, rs, aggregator, c, a, t, row);
        }
    }
}

/// SGM on the pool's threads (see [`SgmThreads`]); the same map as the one-thread run.
#[allow(clippy::too_many_arguments)]
fn sgm_threaded<C: PixelCost>(
    ctx: &Ctx,
    pool: &rayon::ThreadPool,
    t: &mut SgmThreads,
    (avx2, neon): (bool, bool),
    unit1: Option<sgm_cost::Unit>,
    rs: &mut RowScratch,
    fwd: &mut RowSgm,
    (volume, aggregated, map): (&mut [u8], &mut [u16], &mut [f32]),
    left: &Plane<C::Px>,
    right: &Plane<C::Px>,
) where
    C::Px: StripPx,
{
    let (w, h, p) = (ctx.w, ctx.h, ctx.p);
    let (rad, dmin, nd) = (ctx.rad(), ctx.dmin(), p.range.count());
    let np = sgm_rows::padded(nd);
    let row_len = w * np;
    let per = t.strips[0].strip.rows.len();
    let pad = C::Px::default();
    // One-pixel costs are cheap beside the aggregation: there each pass makes the cost rows
    // of the half it starts with (step 2), while they are in cache.
    let own_costs = unit1.filter(|_| t.strips.len() >= 2);
    // 1. The cost volume, one strip of rows per thread.
    if own_costs.is_none() {
        {
            let parts = t.strips.iter_mut().zip(volume.chunks_mut(per * row_len));
            each(Some(pool), parts, |(st, vol)| {
                let SgmStrip { strip, nibbles } = st;
                let Strip {
                    rows,
                    scratch,
                    bufs,
                } = strip;
                let first = rows.start;
                let buf = C::Px::pick(bufs);
                let at = |y: usize| (y - first) * row_len..(y - first + 1) * row_len;
                match unit1 {
                    Some(unit) => {
                        let one = buf.one();
                        for y in rows.clone() {
                            reversed(right.row(y), pad, one);
                            let (l, c) = (left.row(y), &mut vol[at(y)]);
                            sgm_cost::row::<C>(l, one, dmin, nd, np, unit, c, nibbles, avx2, neon);
                        }
                    }
                    None => dense::for_each_row::<C, u32>(
                        scratch,
                        buf,
                        pad,
                        rad,
                        dmin,
                        h,
                        rows.clone(),
                        left,
                        right,
                        |y, s| {
                            dense::horizontal_row(s, rad, dmin);
                            let c = &mut vol[at(y)];
                            if s.avx2 {
                                // SAFETY: `avx2` is only set when the CPU supports AVX2.
                                #[cfg(target_arch = "x86_64")]
                                unsafe {
                                    sgm_normalise_avx2(ctx, y, s, c)
                                };
                            } else {
                                sgm_normalise(ctx, y, s, c);
                            }
                        },
                    ),
                }
            });
        }
    }
    // 2. The forward pass down the top half beside the backward pass up the bottom half.
    let SgmThreads {
        strips,
        back,
        zeros,
        fwd_row,
        back_total,
        back_rows,
    } = t;
    let m = h / 2;
    let (top, bottom) = aggregated.split_at_mut(m * row_len);
    let (map_top, map_bottom) = map.split_at_mut(m * w);
    let (vtop, vbottom) = volume.split_at_mut(m * row_len);
    let sgm = &p.sgm;
    let cost_row = |st: &mut SgmStrip, y: usize, c: &mut [u8]| {
        if let Some(unit) = own_costs {
            let one = C::Px::pick(&mut st.strip.bufs).one();
            reversed(right.row(y), pad, one);
            let l = left.row(y);
            sgm_cost::row::<C>(l, one, dmin, nd, np, unit, c, &mut st.nibbles, avx2, neon);
        }
    };
    let (s0, s1) = strips.split_at_mut(1);
    let (s0, mut s1) = (&mut s0[0], s1.first_mut());
    {
        both(
            Some(pool),
            || {
                let rows = top
                    .chunks_exact_mut(row_len)
                    .zip(vtop.chunks_exact_mut(row_len));
                for (y, (out, c)) in rows.enumerate() {
                    cost_row(s0, y, c);
                    fwd.row(sgm, Pass::Forward, y == 0, c, &[], out, avx2);
                }
            },
            || {
                let rows = bottom
                    .chunks_exact_mut(row_len)
                    .zip(vbottom.chunks_exact_mut(row_len));
                for (i, (out, c)) in rows.enumerate().rev() {
                    let y = m + i;
                    if let Some(s1) = s1.as_deref_mut() {
                        cost_row(s1, y, c);
                    }
                    let last = y + 1 == h;
                    back.row(sgm, Pass::Backward, last, c, zeros, out, avx2);
                }
            },
        );
    }
    let volume = &*volume;
    let vol = |y: usize| &volume[y * row_len..(y + 1) * row_len];
    // 3. Each pass goes on into the other half, whose rows are then complete.
    let (top, bottom) = (&*top, &*bottom);
    {
        both(
            Some(pool),
            || {
                for (i, row) in map_bottom.chunks_exact_mut(w).enumerate() {
                    let y = m + i;
                    fwd.row(sgm, Pass::Forward, y == 0, vol(y), &[], fwd_row, avx2);
                    let b = &bottom[i * row_len..(i + 1) * row_len];
                    for (t, &b) in fwd_row.iter_mut().zip(b) {
                        *t = t.wrapping_add(b);
                    }
                    select_sgm_row(ctx, y, (avx2, neon), rs, None, fwd_row, row);
                }
            },
            || {
                for (y, row) in map_top.chunks_exact_mut(w).enumerate().rev() {
                    let f = &top[y * row_len..(y + 1) * row_len];
                    back.row(sgm, Pass::Backward, y + 1 == h, vol(y), f, back_total, avx2);
                    let winners = back.winners();
                    select_sgm_row(ctx, y, (avx2, neon), back_rows, winners, back_total, row);
                }
            },
        );
    }
}

/// [`sgm_select`], AVX2 where `avx2`.
#[inline(always)]
fn select_sgm_row(
    ctx: &Ctx,
    y: usize,
    (avx2, neon): (bool, bool),
    rs: &mut RowScratch,
    winners: Option<&[u16]>,
    total: &[u16],
    row: &mut [f32],
) {
    #[cfg(target_arch = "x86_64")]
    if avx2 {
        // SAFETY: `avx2` is only set when the CPU supports AVX2.
        return unsafe { sgm_select_avx2(ctx, y, neon, rs, winners, total, row) };
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = avx2;
    sgm_select::<false>(ctx, y, neon, rs, winners, total, row)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn sgm_normalise_avx2(ctx: &Ctx, y: usize, s: &mut DenseScratch, cost: &mut [u8]) {
    sgm_normalise(ctx, y, s, cost)
}

/// Row `y`'s window costs normalised into its row of the cost volume.
#[inline(always)]
fn sgm_normalise(ctx: &Ctx, y: usize, s: &mut DenseScratch, cost: &mut [u8]) {
    let (w, p) = (ctx.w, ctx.p);
    let (rad, dmin, nd) = (ctx.rad(), ctx.dmin(), p.range.count());
    let np = sgm_rows::padded(nd);
    let unit = ctx.unit();
    let ys = ctx.rows_of(y);
    for x in 0..w {
        let xs = ctx.cols_of(x.max(rad), rad);
        let area = ((xs.1 - xs.0) * (ys.1 - ys.0)) as u64;
        let rc = &mut s.rowcost[x * nd..(x + 1) * nd];
        if p.cost == Cost::Zncc {
            ctx.zncc_curve(rc, dmin, xs, ys);
        }
        sgm_cost::sgm_normalise_pixel(rc, area, unit, &mut cost[x * np..(x + 1) * np]);
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn sgm_forward_avx2(
    ctx: &Ctx,
    y: usize,
    s: &mut DenseScratch,
    agg: &mut RowSgm,
    cost: &mut [u8],
    out: &mut [u16],
) {
    sgm_forward(ctx, y, s, agg, cost, out)
}

/// SGM, forward pass, row `y`: its window costs (ZNCC transformed) normalised into the cost
/// volume's row, then aggregated along the forward paths into `out`.
#[inline(always)]
fn sgm_forward(
    ctx: &Ctx,
    y: usize,
    s: &mut DenseScratch,
    agg: &mut RowSgm,
    cost: &mut [u8],
    out: &mut [u16],
) {
    sgm_normalise(ctx, y, s, cost);
    agg.row(&ctx.p.sgm, Pass::Forward, y == 0, cost, &[], out, s.avx2);
}

/// [`sgm_forward1`] compiled for AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[allow(clippy::too_many_arguments)]
unsafe fn sgm_forward1_avx2<C: PixelCost>(
    ctx: &Ctx,
    y: usize,
    left: &[C::Px],
    rev: &[C::Px],
    shape: (usize, usize, usize),
    unit: sgm_cost::Unit,
    nibbles: &mut [u64],
    agg: &mut RowSgm,
    cost: &mut [u8],
    out: &mut [u16],
) {
    sgm_forward1::<C>(
        ctx, y, left, rev, shape, unit, nibbles, agg, cost, out, true,
    )
}

/// SGM with a one-pixel window, forward pass, row `y`: its normalised costs straight from
/// the pixels ([`sgm_cost::row`]) into the cost volume's row, then the forward paths.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn sgm_forward1<C: PixelCost>(
    ctx: &Ctx,
    y: usize,
    left: &[C::Px],
    rev: &[C::Px],
    (dmin, nd, np): (usize, usize, usize),
    unit: sgm_cost::Unit,
    nibbles: &mut [u64],
    agg: &mut RowSgm,
    cost: &mut [u8],
    out: &mut [u16],
    avx2: bool,
) {
    sgm_cost::row::<C>(
        left,
        rev,
        dmin,
        nd,
        np,
        unit,
        cost,
        nibbles,
        avx2,
        agg.neon(),
    );
    agg.row(&ctx.p.sgm, Pass::Forward, y == 0, cost, &[], out, avx2);
}

/// [`sgm_backward`] compiled for AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[allow(clippy::too_many_arguments)]
unsafe fn sgm_backward_avx2(
    ctx: &Ctx,
    y: usize,
    s: &mut DenseScratch,
    rs: &mut RowScratch,
    agg: &mut RowSgm,
    cost: &[u8],
    fwd: &[u16],
    total: &mut [u16],
    row: &mut [f32],
) {
    sgm_backward::<true>(ctx, y, s, rs, agg, cost, fwd, total, row)
}

/// SGM, backward pass, row `y`: the backward paths added into `total`, which then holds the
/// row's aggregate, and selection (texture threshold, winner, LR check) from it.
///
/// Each pixel selects from the `u16` aggregate cut to the disparities it searches (a
/// prefix), which selects exactly what the curve with [`UNSEARCHED`](crate::cost::UNSEARCHED) entries does; with
/// `AVX` (only inside AVX2 code) by the AVX2 argmin.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn sgm_backward<const AVX: bool>(
    ctx: &Ctx,
    y: usize,
    s: &mut DenseScratch,
    rs: &mut RowScratch,
    agg: &mut RowSgm,
    cost: &[u8],
    fwd: &[u16],
    total: &mut [u16],
    row: &mut [f32],
) {
    let p = ctx.p;
    agg.row(
        &p.sgm,
        Pass::Backward,
        y + 1 == ctx.h,
        cost,
        fwd,
        total,
        s.avx2,
    );
    sgm_select::<AVX>(ctx, y, s.neon, rs, agg.winners(), total, row);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[allow(clippy::too_many_arguments)]
unsafe fn sgm_select_avx2(
    ctx: &Ctx,
    y: usize,
    neon: bool,
    rs: &mut RowScratch,
    winners: Option<&[u16]>,
    total: &[u16],
    row: &mut [f32],
) {
    sgm_select::<true>(ctx, y, neon, rs, winners, total, row)
}

/// Selects row `y`'s disparities from its total aggregate (`[x][np]`), with the kernel's
/// `winners` where it found them.
#[allow(clippy::too_many_arguments, clippy::needless_range_loop)]
#[inline(always)]
fn sgm_select<const AVX: bool>(
    ctx: &Ctx,
    y: usize,
    neon: bool,
    rs: &mut RowScratch,
    winners: Option<&[u16]>,
    total: &[u16],
    row: &mut [f32],
) {
    let (w, p) = (ctx.w, ctx.p);
    let (rad, dmin, nd) = (ctx.rad(), ctx.dmin(), p.range.count());
    let np = sgm_rows::padded(nd);
    let searched = |x: usize| (x + 1).saturating_sub(rad + dmin).min(nd);
    let texture = ctx.prepared.texture.is_some();
    // Where the kernel found the winners and nothing but the winner is selected, the pixels
    // that search all `nd` disparities take it as it is.
    let plain = !texture && p.post.uniqueness == 0 && p.post.subpixel == Subpixel::None;
    let all = (dmin + rad + nd).saturating_sub(1).min(w);
    let general = match winners {
        Some(best) if plain => {
            for x in all..w {
                rs.best_k[x] = best[x] as u32;
                row[x] = (dmin + best[x] as usize) as f32;
            }
            0..all
        }
        _ => 0..w,
    };
    for x in general {
        row[x] = INVALID;
        if x < dmin + rad || (texture && !ctx.textured(ctx.cols_of(x, rad), ctx.rows_of(y))) {
            continue;
        }
        let curve = &total[x * np..x * np + searched(x)];
        let m = match winners {
            // Where all `nd` disparities are searched, the kernel's winner is the curve's.
            Some(best) if curve.len() == nd => {
                let k = best[x] as usize;
                Some((curve[k], k))
            }
            _ => select::argmin_u16::<AVX>(curve, neon),
        };
        if let Some((k, pos)) = select::select_with(curve, &p.post, m) {
            rs.best_k[x] = k as u32;
            row[x] = dmin as f32 + pos;
        }
    }
    if let Some(tol) = p.post.lr_check {
        // The bound checked when the matcher is built, `paths * (63 + p2) <= u16::MAX`, with
        // an even number of paths keeps every total below `u16::MAX`, the lanes' "none".
        let (lr, best_k) = (&mut rs.lr, &rs.best_k[..]);
        let shape = (w, dmin, nd);
        lr_check_rows::<u16, AVX>(shape, tol, total, np, searched, lr, best_k, row, neon);
    }
}
