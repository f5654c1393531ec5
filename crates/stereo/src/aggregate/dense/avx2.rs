//! The AVX2 column-sum update of the fused dense path, for disparity counts that are whole
//! vectors of 16: with the cost's own 16-lane kernel ([`PixelCost::cost16_avx2`]), whose
//! census popcount (`vpshufb`) and SAD pairs are per instruction set. Other shapes, and
//! other CPUs, run the portable kernels in [`dense`](super), which give the same bits.

use std::arch::x86_64::*;

use crate::cost::PixelCost;
use crate::prepare::rows::RowPair;

#[target_feature(enable = "avx2")]
#[inline]
pub(crate) fn load(p: &[u16]) -> __m256i {
    assert!(p.len() >= 16);
    // SAFETY: `p` holds at least 16 `u16`s, 32 readable bytes; the load is unaligned.
    unsafe { _mm256_loadu_si256(p.as_ptr().cast()) }
}

#[target_feature(enable = "avx2")]
#[inline]
pub(crate) fn store(p: &mut [u16], v: __m256i) {
    assert!(p.len() >= 16);
    // SAFETY: `p` holds at least 16 `u16`s, 32 writable bytes; the store is unaligned.
    unsafe { _mm256_storeu_si256(p.as_mut_ptr().cast(), v) }
}

/// `colsum[x][k] += cost(la[x], ra[..]) - cost(ls[x], rs[..])` in `u16` lanes (wrapping),
/// either row optional, for `nd` a multiple of 16 and a cost with
/// [`PixelCost::HAS_COST16`].
///
/// # Safety
/// The CPU must support AVX2.
#[target_feature(enable = "avx2")]
#[inline]
pub(crate) unsafe fn slide_u16<C: PixelCost>(
    colsum: &mut [u16],
    nd: usize,
    dmin: usize,
    add: RowPair<C::Px>,
    sub: RowPair<C::Px>,
) {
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
        match (at(x, base, nd, add), at(x, base, nd, sub)) {
            (Some((l, r)), Some((l0, r0))) => {
                let pairs = nd / 32;
                let (r2, r02) = (r.as_flattened(), r0.as_flattened());
                let (r2, r02) = (r2.as_chunks::<32>().0, r02.as_chunks::<32>().0);
                for ((c, r), r0) in cs.chunks_exact_mut(32).zip(r2).zip(r02) {
                    // SAFETY: AVX2 is enabled for this function.
                    let [d0, d1] = unsafe { C::delta32_avx2(l, r, l0, r0) };
                    let (c0, c1) = c.split_at_mut(16);
                    store(c0, _mm256_add_epi16(load(c0), d0));
                    store(c1, _mm256_add_epi16(load(c1), d1));
                }
                let (cs, r, r0) = (&mut cs[32 * pairs..], &r[2 * pairs..], &r0[2 * pairs..]);
                for ((c, r), r0) in cs.chunks_exact_mut(16).zip(r).zip(r0) {
                    // SAFETY: AVX2 is enabled for this function.
                    let (a, s) = unsafe { (C::cost16_avx2(l, r), C::cost16_avx2(l0, r0)) };
                    store(c, _mm256_sub_epi16(_mm256_add_epi16(load(c), a), s));
                }
            }
            (Some((l, r)), None) => {
                for (c, r) in cs.chunks_exact_mut(16).zip(r) {
                    // SAFETY: AVX2 is enabled for this function.
                    let a = unsafe { C::cost16_avx2(l, r) };
                    store(c, _mm256_add_epi16(load(c), a));
                }
            }
            (None, Some((l0, r0))) => {
                for (c, r0) in cs.chunks_exact_mut(16).zip(r0) {
                    // SAFETY: AVX2 is enabled for this function.
                    let s = unsafe { C::cost16_avx2(l0, r0) };
                    store(c, _mm256_sub_epi16(load(c), s));
                }
            }
            (None, None) => {}
        }
    }
}
