//! aarch64 NEON kernels of the fused dense path ([`super::select_row`]), the
//! counterparts of [`dense`](super)'s AVX2 ones for disparity counts that are whole chunks of
//! 16 (`nd = 16 * NC`, `NC <= 8`): the `u16` column-sum update with the cost's 16-lane
//! kernel ([`PixelCost::cost16_neon`], bytes, widened by `vaddw_u8` / `vsubw_u8`), and the
//! row pass with each pixel's running window sums held in registers, the first minimum
//! found by `vminvq` and a lane compare. Other shapes run the portable kernels, which give
//! the same bits. NEON is part of the aarch64 baseline: no run-time detection.

use std::arch::aarch64::*;

use crate::base::disparity::INVALID;
use crate::base::params::PostParams;
use crate::cost::PixelCost;
use crate::prepare::rows::RowPair;
use crate::select::{argmin, select_with};

/// Largest whole-chunk count with a register kernel (128 disparities).
const MAX_CHUNKS: usize = 8;

#[target_feature(enable = "neon")]
#[inline]
fn load(p: &[u16]) -> uint16x8_t {
    assert!(p.len() >= 8);
    // SAFETY: `p` holds at least 8 `u16`s, 16 readable bytes; the load is unaligned.
    unsafe { vld1q_u16(p.as_ptr()) }
}

#[target_feature(enable = "neon")]
#[inline]
fn store(p: &mut [u16], v: uint16x8_t) {
    assert!(p.len() >= 8);
    // SAFETY: `p` holds at least 8 `u16`s, 16 writable bytes; the store is unaligned.
    unsafe { vst1q_u16(p.as_mut_ptr(), v) }
}

/// `colsum[x][k] += cost(la[x], ra[..]) - cost(ls[x], rs[..])` in `u16` lanes (wrapping),
/// either row optional; with `SET` (and no `sub`), `colsum[x][k] = cost(la[x], ra[..])`.
/// For `nd` a multiple of 16 and a cost with [`PixelCost::HAS_COST16_NEON`] (asserted).
#[target_feature(enable = "neon")]
pub(crate) fn slide_u16<C: PixelCost, const SET: bool>(
    colsum: &mut [u16],
    nd: usize,
    dmin: usize,
    add: RowPair<C::Px>,
    sub: RowPair<C::Px>,
) {
    assert!(C::HAS_COST16_NEON && nd > 0 && nd.is_multiple_of(16));
    let w = colsum.len() / nd;
    fn at<'a, T: Copy>(
        x: usize,
        base: usize,
        nd: usize,
        rows: Option<(&'a [T], &'a [T])>,
    ) -> Option<(T, &'a [[T; 16]])> {
        rows.map(|(l, r)| (l[x], r[base..base + nd].as_chunks::<16>().0))
    }
    for (x, cs) in colsum.chunks_exact_mut(nd).enumerate() {
        let base = w - 1 - x + dmin;
        let chunks = cs.as_chunks_mut::<16>().0;
        match (at(x, base, nd, add), at(x, base, nd, sub)) {
            (Some((l, r)), None) if SET => {
                for (c, r) in chunks.iter_mut().zip(r) {
                    // SAFETY: NEON is enabled for this function.
                    let a = unsafe { C::cost16_neon(l, r) };
                    let (c0, c1) = c.split_at_mut(8);
                    store(c0, vmovl_u8(vget_low_u8(a)));
                    store(c1, vmovl_high_u8(a));
                }
            }
            (Some((l, r)), Some((l0, r0))) => {
                for ((c, r), r0) in chunks.iter_mut().zip(r).zip(r0) {
                    // SAFETY: NEON is enabled for this function.
                    let (a, s) = unsafe { (C::cost16_neon(l, r), C::cost16_neon(l0, r0)) };
                    let (c0, c1) = c.split_at_mut(8);
                    store(
                        c0,
                        vsubw_u8(vaddw_u8(load(c0), vget_low_u8(a)), vget_low_u8(s)),
                    );
                    store(c1, vsubw_high_u8(vaddw_high_u8(load(c1), a), s));
                }
            }
            (Some((l, r)), None) => {
                for (c, r) in chunks.iter_mut().zip(r) {
                    // SAFETY: NEON is enabled for this function.
                    let a = unsafe { C::cost16_neon(l, r) };
                    let (c0, c1) = c.split_at_mut(8);
                    store(c0, vaddw_u8(load(c0), vget_low_u8(a)));
                    store(c1, vaddw_high_u8(load(c1), a));
                }
            }
            (None, Some((l0, r0))) => {
                for (c, r0) in chunks.iter_mut().zip(r0) {
                    // SAFETY: NEON is enabled for this function.
                    let s = unsafe { C::cost16_neon(l0, r0) };
                    let (c0, c1) = c.split_at_mut(8);
                    store(c0, vsubw_u8(load(c0), vget_low_u8(s)));
                    store(c1, vsubw_high_u8(load(c1), s));
                }
            }
            (None, None) => {}
        }
    }
}

/// The first lane of `v` (8 lanes per vector) equal to `m`, if any.
#[target_feature(enable = "neon")]
#[inline]
fn first_eq_u16<const NV: usize>(v: &[uint16x8_t; NV], m: u16) -> Option<usize> {
    let mb = vdupq_n_u16(m);
    for (j, &c) in v.iter().enumerate() {
        // Each lane's compare narrowed to one byte: 8 bits per lane.
        let bits = vget_lane_u64::<0>(vreinterpret_u64_u8(vmovn_u16(vceqq_u16(c, mb))));
        if bits != 0 {
            return Some(8 * j + bits.trailing_zeros() as usize / 8);
        }
    }
    None
}

/// The first lane of `v` (4 lanes per vector) equal to `m`, if any.
#[target_feature(enable = "neon")]
#[inline]
fn first_eq_u32<const NV: usize>(v: &[uint32x4_t; NV], m: u32) -> Option<usize> {
    let mb = vdupq_n_u32(m);
    for (j, &c) in v.iter().enumerate() {
        // Each lane's compare narrowed to 16 bits.
        let bits = vget_lane_u64::<0>(vreinterpret_u64_u16(vmovn_u32(vceqq_u32(c, mb))));
        if bits != 0 {
            return Some(4 * j + bits.trailing_zeros() as usize / 16);
        }
    }
    None
}

/// The fused row pass ([`super::select_row`]) with `u16` window sums in registers:
/// `NV = 2 * NC` vectors of 8 lanes, `nd = 8 * NV`.
#[target_feature(enable = "neon")]
fn select_row_u16<const NV: usize>(
    cs: &[u16],
    w: usize,
    (rad, dmin): (usize, usize),
    post: &PostParams,
    row: &mut [f32],
) {
    let nd = 8 * NV;
    let first = (dmin + rad).min(w);
    row[..first].fill(INVALID);
    if rad >= w {
        return;
    }
    let mut cur = [vdupq_n_u16(0); NV];
    for x in 0..=(2 * rad).min(w - 1) {
        for (j, c) in cur.iter_mut().enumerate() {
            *c = vaddq_u16(*c, load(&cs[x * nd + 8 * j..]));
        }
    }
    let mut buf = [0u16; 16 * MAX_CHUNKS];
    let plain = post.uniqueness == 0 && post.subpixel == crate::base::params::Subpixel::None;
    for x in rad..w {
        if x > rad {
            let g = &cs[(x - rad - 1) * nd..(x - rad) * nd];
            if x + rad < w {
                let n = &cs[(x + rad) * nd..(x + rad + 1) * nd];
                for (j, c) in cur.iter_mut().enumerate() {
                    let v = vaddq_u16(*c, load(&n[8 * j..]));
                    *c = vsubq_u16(v, load(&g[8 * j..]));
                }
            } else {
                for (j, c) in cur.iter_mut().enumerate() {
                    *c = vsubq_u16(*c, load(&g[8 * j..]));
                }
            }
        }
        if x < first {
            continue;
        }
        // Pixel x searches k <= x - rad - dmin only.
        let searched = (x + 1 - rad - dmin).min(nd);
        let full_min = || {
            let mut m = cur[0];
            for &c in &cur[1..] {
                m = vminq_u16(m, c);
            }
            let m = vminvq_u16(m);
            (m, first_eq_u16(&cur, m).expect("the minimum is a lane"))
        };
        if plain && searched == nd {
            // Winner-take-all alone: the first lane equal to the minimum.
            row[x] = (dmin + full_min().1) as f32;
            continue;
        }
        for (j, &c) in cur.iter().enumerate() {
            store(&mut buf[8 * j..], c);
        }
        let curve = &buf[..searched];
        let m = if searched == nd {
            Some(full_min())
        } else {
            argmin(curve)
        };
        row[x] = select_with(curve, post, m).map_or(INVALID, |(_, pos)| dmin as f32 + pos);
    }
}

/// [`select_row_u16`] with `u32` window sums (over `u16` column sums), for windows whose
/// bound does not fit `u16`: `NV = 4 * NC` vectors of 4 lanes, `nd = 4 * NV`.
#[target_feature(enable = "neon")]
fn select_row_u32<const NV: usize>(
    cs: &[u16],
    w: usize,
    (rad, dmin): (usize, usize),
    post: &PostParams,
    row: &mut [f32],
) {
    let nd = 4 * NV;
    let first = (dmin + rad).min(w);
    row[..first].fill(INVALID);
    if rad >= w {
        return;
    }
    let mut cur = [vdupq_n_u32(0); NV];
    // `u16` column sums, 8 at a time, added to (`ADD`) or subtracted from the `u32` sums.
    #[target_feature(enable = "neon")]
    #[inline]
    fn update<const NV: usize, const ADD: bool>(cur: &mut [uint32x4_t; NV], p: &[u16]) {
        for (j, c) in cur.as_chunks_mut::<2>().0.iter_mut().enumerate() {
            let v = load(&p[8 * j..]);
            let (lo, hi) = (vmovl_u16(vget_low_u16(v)), vmovl_high_u16(v));
            if ADD {
                c[0] = vaddq_u32(c[0], lo);
                c[1] = vaddq_u32(c[1], hi);
            } else {
                c[0] = vsubq_u32(c[0], lo);
                c[1] = vsubq_u32(c[1], hi);
            }
        }
    }
    for x in 0..=(2 * rad).min(w - 1) {
        update::<NV, true>(&mut cur, &cs[x * nd..]);
    }
    let mut buf = [0u32; 16 * MAX_CHUNKS];
    let plain = post.uniqueness == 0 && post.subpixel == crate::base::params::Subpixel::None;
    for x in rad..w {
        if x > rad {
            if x + rad < w {
                update::<NV, true>(&mut cur, &cs[(x + rad) * nd..(x + rad + 1) * nd]);
            }
            update::<NV, false>(&mut cur, &cs[(x - rad - 1) * nd..(x - rad) * nd]);
        }
        if x < first {
            continue;
        }
        let searched = (x + 1 - rad - dmin).min(nd);
        let full_min = || {
            let mut m = cur[0];
            for &c in &cur[1..] {
                m = vminq_u32(m, c);
            }
            let m = vminvq_u32(m);
            (m, first_eq_u32(&cur, m).expect("the minimum is a lane"))
        };
        if plain && searched == nd {
            row[x] = (dmin + full_min().1) as f32;
            continue;
        }
        for (j, &c) in cur.iter().enumerate() {
            let b = &mut buf[4 * j..4 * j + 4];
            // SAFETY: `b` is 4 `u32`s, 16 writable bytes; the store is unaligned.
            unsafe { vst1q_u32(b.as_mut_ptr(), c) };
        }
        let curve = &buf[..searched];
        let m = if searched == nd {
            Some(full_min())
        } else {
            argmin(curve)
        };
        row[x] = select_with(curve, post, m).map_or(INVALID, |(_, pos)| dmin as f32 + pos);
    }
}

/// Runs [`select_row_u16`] (`narrow`) or [`select_row_u32`] for `nd = 16 * NC`; `false`
/// where no register kernel fits `nd`.
#[target_feature(enable = "neon")]
pub(crate) fn select_row(
    cs: &[u16],
    (w, nd): (usize, usize),
    rd: (usize, usize),
    post: &PostParams,
    narrow: bool,
    row: &mut [f32],
) -> bool {
    macro_rules! go {
        ($($nc:literal)*) => {
            match nd / 16 {
                $($nc if narrow => select_row_u16::<{ 2 * $nc }>(cs, w, rd, post, row),
                  $nc => select_row_u32::<{ 4 * $nc }>(cs, w, rd, post, row),)*
                _ => return false,
            }
        };
    }
    if !nd.is_multiple_of(16) {
        return false;
    }
    // The match arms: 1 ..= MAX_CHUNKS.
    const _: () = assert!(MAX_CHUNKS == 8);
    go!(1 2 3 4 5 6 7 8);
    true
}
