//! A frame in dense mode: the rows in strips, one per thread, each strip's window costs slid
//! down its rows ([`crate::aggregate::dense`]) and each row selected as it is complete: by
//! the fused kernel where it applies, else by [`dense_row`] (texture threshold and
//! x-widening, the ZNCC transform, selection and the left-right check).

use crate::aggregate::dense::{self, DenseScratch, Strip, fused_lanes};
use crate::base::disparity::INVALID;
use crate::base::image::Plane;
use crate::base::par::each;
use crate::base::params::{Cost, MatchParams};
use crate::cost::window::Ctx;
use crate::cost::{PixelCost, UNSEARCHED};
use crate::post::lr::lr_check_rows;
use crate::prepare::rows::{PxBuffers, PxKind, StripPx};
use crate::select;
use crate::select::row::RowScratch;

/// The strips of `threads` threads over `width x height` images, each with its scratch and
/// its row scratch, running the AVX2 or NEON kernels where `avx2` or `neon`.
pub(crate) fn strips(
    p: &MatchParams,
    (width, height): (usize, usize),
    threads: usize,
    (avx2, neon): (bool, bool),
) -> Vec<(Strip, RowScratch)> {
    let (nd, dmin) = (p.range.count(), p.range.min() as usize);
    Strip::split(
        width,
        height,
        nd,
        dmin,
        threads,
        PxKind::of(p),
        fused_lanes(p).is_some(),
    )
    .into_iter()
    .map(|mut s| {
        s.scratch.avx2 = avx2;
        s.scratch.neon = neon;
        (s, RowScratch::new(width, p))
    })
    .collect()
}

/// What [`strips`] allocates for one thread, then again for `threads` (the old strips and
/// the new coexist for a moment in [`crate::Matcher::with_threads`]).
pub(crate) fn bytes(p: &MatchParams, (w, h): (u64, u64), threads: usize) -> u64 {
    let (nd, dmin) = (p.range.count() as u64, p.range.min() as u64);
    let strips = 1 + (threads.clamp(1, h.max(1) as usize) as u64);
    DenseScratch::bytes(w, nd, fused_lanes(p).is_some())
        .saturating_add(PxBuffers::bytes(PxKind::of(p), w, nd, dmin))
        .saturating_add(RowScratch::bytes(w, p))
        .saturating_mul(strips)
}

/// Matches a frame's rows into `map`, the strips on `pool`'s threads.
pub(crate) fn run<C: PixelCost>(
    ctx: &Ctx,
    strips: &mut [(Strip, RowScratch)],
    pool: Option<&rayon::ThreadPool>,
    left: Plane<C::Px>,
    right: Plane<C::Px>,
    map: &mut [f32],
) where
    C::Px: StripPx,
{
    let (w, h, p) = (ctx.w, ctx.h, ctx.p);
    let (rad, dmin) = (ctx.rad(), ctx.dmin());
    let fused = fused_lanes(p);
    let strip = |(strip, rs): &mut (Strip, RowScratch), out: &mut [f32]| {
        let Strip {
            rows,
            scratch: s,
            bufs,
        } = strip;
        let (first, range) = (rows.start, rows.clone());
        let buf = C::Px::pick(bufs);
        let pad = C::Px::default();
        let (l, r) = (&left, &right);
        let out_row = |y: usize| (y - first) * w..(y - first + 1) * w;
        match fused {
            Some(narrow) => {
                dense::for_each_row::<C, u16>(s, buf, pad, rad, dmin, h, range, l, r, |y, s| {
                    let row = &mut out[out_row(y)];
                    if narrow {
                        dense::select_row::<u16>(s, rad, dmin, &p.post, row);
                    } else {
                        dense::select_row::<u32>(s, rad, dmin, &p.post, row);
                    }
                })
            }
            None => {
                dense::for_each_row::<C, u32>(s, buf, pad, rad, dmin, h, range, l, r, |y, s| {
                    dense::horizontal_row(s, rad, dmin);
                    let row = &mut out[out_row(y)];
                    if s.avx2 {
                        // SAFETY: `avx2` is only set when the CPU supports AVX2.
                        #[cfg(target_arch = "x86_64")]
                        unsafe {
                            dense_row_avx2(ctx, y, s, rs, row)
                        };
                    } else {
                        dense_row::<false>(ctx, y, s, rs, row);
                    }
                })
            }
        }
    };
    let per = strips[0].0.rows.len();
    each(
        pool,
        strips.iter_mut().zip(map.chunks_mut(per * w)),
        |(s, out)| strip(s, out),
    );
}

/// [`dense_row`] compiled for AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn dense_row_avx2(
    ctx: &Ctx,
    y: usize,
    s: &mut DenseScratch,
    rs: &mut RowScratch,
    row: &mut [f32],
) {
    dense_row::<true>(ctx, y, s, rs, row)
}

/// Texture threshold with x-widening, ZNCC transform, selection and LR check of one row.
#[allow(clippy::needless_range_loop)]
#[inline(always)]
fn dense_row<const AVX: bool>(
    ctx: &Ctx,
    y: usize,
    s: &mut DenseScratch,
    rs: &mut RowScratch,
    row: &mut [f32],
) {
    let (w, p) = (ctx.w, ctx.p);
    let (rad, dmin, nd) = (ctx.rad(), ctx.dmin(), p.range.count());
    let ys = ctx.rows_of(y);
    let first = (dmin + rad).min(w);
    rs.rx.fill(rad);
    rs.textured.fill(true);
    if ctx.prepared.texture.is_some() {
        for x in first..w {
            if ctx.textured(ctx.cols_of(x, rad), ys) {
                continue;
            }
            rs.textured[x] = false;
            let max_rx = (p.window.size() * p.post.widen.max(1) as usize / 2).min(x - dmin);
            let Some(rx) = (rad + 1..=max_rx).find(|&rx| ctx.textured(ctx.cols_of(x, rx), ys))
            else {
                continue;
            };
            rs.textured[x] = true;
            rs.rx[x] = rx;
            let (x0, x1) = ctx.cols_of(x, rx);
            for k in 0..nd {
                let c = if dmin + k + rx > x {
                    UNSEARCHED
                } else {
                    s.columns_cost(y, k, x0, x1 - 1)
                };
                s.rowcost[x * nd + k] = c;
            }
        }
    }
    if p.cost == Cost::Zncc {
        for x in first..w {
            let xs = ctx.cols_of(x, rs.rx[x]);
            ctx.zncc_curve(&mut s.rowcost[x * nd..(x + 1) * nd], dmin, xs, ys);
        }
    }
    for x in 0..w {
        row[x] = INVALID;
        if x < first || !rs.textured[x] {
            continue;
        }
        if let Some((k, pos)) = select::select(&s.rowcost[x * nd..(x + 1) * nd], &p.post) {
            rs.best_k[x] = k as u32;
            row[x] = dmin as f32 + pos;
        }
    }
    if let Some(tol) = p.post.lr_check {
        // Unsearched costs are UNSEARCHED, which never wins: every pixel passes all `nd`.
        let shape = (w, dmin, nd);
        let (lr, best_k) = (&mut rs.lr, &rs.best_k[..]);
        lr_check_rows::<u32, AVX>(shape, tol, &s.rowcost, nd, |_| nd, lr, best_k, row, s.neon);
    }
}
