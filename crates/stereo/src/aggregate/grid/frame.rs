//! A frame in grid mode: pieces of block rows shared out on the threads as they get to them,
//! each block's curve ZNCC-transformed, texture-checked and selected ([`grid_block`]), and
//! each block's disparity copied over its pixels.

use crate::aggregate::grid::{GridScratch, GridWorker, for_each_block};
use crate::base::disparity::INVALID;
use crate::base::error::bytes_of;
use crate::base::image::Plane;
use crate::base::par::share;
use crate::base::params::{Cost, MatchParams};
use crate::cost::window::Ctx;
use crate::cost::{PixelCost, fits_u16, pixel_max};
use crate::prepare::rows::{PxBuffers, PxKind, StripPx};
use crate::select;

/// What a grid matcher allocates, as parts of a memory estimate: a worker (its block row's
/// sums, a block's curve, its reversed rows) and the block map; with threads, a worker per
/// thread made beside the first.
pub(crate) fn bytes(
    p: &MatchParams,
    (w, h): (u64, u64),
    threads: usize,
    parts: &mut Vec<(&'static str, u64)>,
) {
    let (n, nd) = (p.window.size() as u64, p.range.count() as u64);
    let (bw, bh) = (w.div_ceil(n), h.div_ceil(n));
    let lane = if fits_u16(pixel_max(p), n * n) { 2 } else { 4 };
    let worker = nd
        .saturating_mul(bw)
        .saturating_mul(lane)
        .saturating_add(bytes_of::<u32>(nd))
        .saturating_add(PxBuffers::bytes(PxKind::of(p), w, nd, p.range.min() as u64));
    let map = bytes_of::<f32>(bw.saturating_mul(bh));
    parts.push(("grid block costs", worker.saturating_add(map)));
    if threads > 1 {
        let workers = threads.clamp(1, bh.max(1) as usize) as u64;
        parts.push((
            "grid block costs per thread",
            worker.saturating_mul(workers),
        ));
    }
}

/// The grid mode: its pieces of block rows shared out on the pool's threads.
pub(crate) fn run<C: PixelCost>(
    ctx: &Ctx,
    s: &mut GridScratch,
    pool: Option<&rayon::ThreadPool>,
    left: Plane<C::Px>,
    right: Plane<C::Px>,
    map: &mut [f32],
) where
    C::Px: StripPx,
{
    let (w, h, p) = (ctx.w, ctx.h, ctx.p);
    let dmin = ctx.dmin();
    let n = p.window.size();
    let pad = C::Px::default();
    let bw = s.blocks.width();
    let per = s.rows_per_piece();
    let (blocks, workers) = (s.blocks.as_mut_slice(), &mut s.workers);
    // One piece, a run of block rows: their blocks, then each block's disparity over
    // its pixels (one row per block row, then copies).
    let work = |i: usize, wk: &mut GridWorker, blocks: &mut [f32], out: &mut [f32]| {
        let rows = i * per..i * per + blocks.len() / bw;
        for_each_block::<C>(
            wk,
            n,
            dmin,
            (w, h),
            rows,
            &left,
            &right,
            pad,
            blocks,
            |by, bx, c| grid_block(ctx, by, bx, c),
        );
        for (rows, b) in out.chunks_mut(n * w).zip(blocks.chunks(bw)) {
            let (first, rest) = rows.split_at_mut(w);
            for (o, &d) in first.chunks_mut(n).zip(b) {
                o.fill(d);
            }
            for r in rest.chunks_mut(w) {
                r.copy_from_slice(first);
            }
        }
    };
    let pieces = blocks
        .chunks_mut(per * bw)
        .zip(map.chunks_mut(per * n * w))
        .enumerate();
    match pool {
        Some(pool) if workers.len() > 1 => {
            share(Some(pool), workers, pieces, |wk, (i, (b, out))| {
                work(i, wk, b, out)
            });
        }
        _ => {
            for (i, (b, out)) in pieces {
                work(i, &mut workers[0], b, out);
            }
        }
    }
}

/// ZNCC transform, texture threshold and selection of one block from its cost curve.
fn grid_block(ctx: &Ctx, by: usize, bx: usize, curve: &mut [u32]) -> f32 {
    let (w, h, p) = (ctx.w, ctx.h, ctx.p);
    let (n, dmin) = (p.window.size(), ctx.dmin());
    let ys = (by * n, ((by + 1) * n).min(h));
    let xs = (bx * n, ((bx + 1) * n).min(w));
    if p.cost == Cost::Zncc {
        ctx.zncc_curve(curve, dmin, xs, ys);
    }
    if ctx.textured(xs, ys) {
        select::select(curve, &p.post).map_or(INVALID, |(_, pos)| dmin as f32 + pos)
    } else {
        INVALID
    }
}
