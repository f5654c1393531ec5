//! The aarch64 NEON column-sum update of the fused dense path, for disparity counts that
//! are whole chunks of 16: the `u16` column sums with the cost's 16-lane kernel
//! ([`PixelCost::cost16_neon`], bytes, widened by `vaddw_u8` / `vsubw_u8`), whose census
//! popcount (`vcnt`) is per instruction set. Other shapes run the portable kernels, which
//! give the same bits. NEON is part of the aarch64 baseline: no run-time detection.

use std::arch::aarch64::*;

use crate::cost::PixelCost;
use crate::prepare::rows::RowPair;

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
#[inline]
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
