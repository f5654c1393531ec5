//! AVX2 kernels of the fused dense path ([`super::select_row`]), for disparity counts
//! that are whole vectors of 16 (`nd = 16 * NC`, `NC <= 8`): the column-sum update with the
//! cost's own 16-lane kernel ([`PixelCost::cost16_avx2`]), and the row pass with each
//! pixel's running window sums held in registers. Other shapes, and other CPUs, run the
//! portable kernels in [`dense`](super), which give the same bits.

use std::arch::x86_64::*;

use crate::base::disparity::INVALID;
use crate::base::params::PostParams;
use crate::cost::PixelCost;
use crate::prepare::rows::RowPair;
use crate::select::{argmin, select_with};

/// Largest whole-vector count with a register kernel (128 disparities).
pub(crate) const MAX_CHUNKS: usize = 8;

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

/// The smallest `u16` lane of `v` broadcast to all lanes.
#[target_feature(enable = "avx2")]
#[inline]
fn hmin_u16<const NC: usize>(v: &[__m256i; NC]) -> __m256i {
    let mut m = v[0];
    for &x in &v[1..] {
        m = _mm256_min_epu16(m, x);
    }
    let half = _mm_min_epu16(_mm256_castsi256_si128(m), _mm256_extracti128_si256::<1>(m));
    _mm256_broadcastw_epi16(_mm_minpos_epu16(half))
}

/// The smallest `u32` lane of `v` broadcast to all lanes.
#[target_feature(enable = "avx2")]
#[inline]
fn hmin_u32<const NV: usize>(v: &[__m256i; NV]) -> __m256i {
    let mut m = v[0];
    for &x in &v[1..] {
        m = _mm256_min_epu32(m, x);
    }
    m = _mm256_min_epu32(m, _mm256_permute2x128_si256::<1>(m, m));
    m = _mm256_min_epu32(m, _mm256_shuffle_epi32::<0b01_00_11_10>(m));
    _mm256_min_epu32(m, _mm256_shuffle_epi32::<0b10_11_00_01>(m))
}

/// The fused row pass ([`super::select_row`]) with `u16` window sums in registers.
///
/// # Safety
/// The CPU must support AVX2.
#[target_feature(enable = "avx2")]
pub(crate) unsafe fn select_row_u16<const NC: usize>(
    cs: &[u16],
    w: usize,
    (rad, dmin): (usize, usize),
    post: &PostParams,
    row: &mut [f32],
) {
    let nd = 16 * NC;
    let first = (dmin + rad).min(w);
    row[..first].fill(INVALID);
    if rad >= w {
        return;
    }
    let mut cur = [_mm256_setzero_si256(); NC];
    for x in 0..=(2 * rad).min(w - 1) {
        for (j, c) in cur.iter_mut().enumerate() {
            *c = _mm256_add_epi16(*c, load(&cs[x * nd + 16 * j..]));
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
                    let v = _mm256_add_epi16(*c, load(&n[16 * j..]));
                    *c = _mm256_sub_epi16(v, load(&g[16 * j..]));
                }
            } else {
                for (j, c) in cur.iter_mut().enumerate() {
                    *c = _mm256_sub_epi16(*c, load(&g[16 * j..]));
                }
            }
        }
        if x < first {
            continue;
        }
        // Pixel x searches k <= x - rad - dmin only.
        let searched = (x + 1 - rad - dmin).min(nd);
        if plain && searched == nd {
            // Winner-take-all alone: the first lane equal to the minimum.
            let mb = hmin_u16(&cur);
            for (j, &c) in cur.iter().enumerate() {
                let bits = _mm256_movemask_epi8(_mm256_cmpeq_epi16(c, mb)) as u32;
                if bits != 0 {
                    row[x] = (dmin + 16 * j + bits.trailing_zeros() as usize / 2) as f32;
                    break;
                }
            }
            continue;
        }
        for (j, &c) in cur.iter().enumerate() {
            store(&mut buf[16 * j..], c);
        }
        let curve = &buf[..searched];
        let m = if searched == nd {
            let mb = hmin_u16(&cur);
            let mut k = 0;
            for (j, &c) in cur.iter().enumerate() {
                let bits = _mm256_movemask_epi8(_mm256_cmpeq_epi16(c, mb)) as u32;
                if bits != 0 {
                    k = 16 * j + bits.trailing_zeros() as usize / 2;
                    break;
                }
            }
            Some((buf[k], k))
        } else {
            argmin(curve)
        };
        row[x] = select_with(curve, post, m).map_or(INVALID, |(_, pos)| dmin as f32 + pos);
    }
}

/// [`select_row_u16`] with `u32` window sums (over `u16` column sums), for windows whose
/// bound does not fit `u16`: `NV = 2 * NC` vectors of 8 lanes.
///
/// # Safety
/// The CPU must support AVX2.
#[target_feature(enable = "avx2")]
pub(crate) unsafe fn select_row_u32<const NV: usize>(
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
    let wide = |p: &[u16]| {
        assert!(p.len() >= 8);
        // SAFETY: `p` holds at least 8 `u16`s, 16 readable bytes; the load is unaligned.
        _mm256_cvtepu16_epi32(unsafe { _mm_loadu_si128(p.as_ptr().cast()) })
    };
    let mut cur = [_mm256_setzero_si256(); NV];
    for x in 0..=(2 * rad).min(w - 1) {
        for (j, c) in cur.iter_mut().enumerate() {
            *c = _mm256_add_epi32(*c, wide(&cs[x * nd + 8 * j..]));
        }
    }
    let mut buf = [0u32; 16 * MAX_CHUNKS];
    let plain = post.uniqueness == 0 && post.subpixel == crate::base::params::Subpixel::None;
    for x in rad..w {
        if x > rad {
            let g = &cs[(x - rad - 1) * nd..(x - rad) * nd];
            if x + rad < w {
                let n = &cs[(x + rad) * nd..(x + rad + 1) * nd];
                for (j, c) in cur.iter_mut().enumerate() {
                    let v = _mm256_add_epi32(*c, wide(&n[8 * j..]));
                    *c = _mm256_sub_epi32(v, wide(&g[8 * j..]));
                }
            } else {
                for (j, c) in cur.iter_mut().enumerate() {
                    *c = _mm256_sub_epi32(*c, wide(&g[8 * j..]));
                }
            }
        }
        if x < first {
            continue;
        }
        let searched = (x + 1 - rad - dmin).min(nd);
        if plain && searched == nd {
            let mb = hmin_u32(&cur);
            for (j, &c) in cur.iter().enumerate() {
                let bits = _mm256_movemask_ps(_mm256_castsi256_ps(_mm256_cmpeq_epi32(c, mb)));
                if bits != 0 {
                    row[x] = (dmin + 8 * j + bits.trailing_zeros() as usize) as f32;
                    break;
                }
            }
            continue;
        }
        for (j, &c) in cur.iter().enumerate() {
            let b = &mut buf[8 * j..8 * j + 8];
            // SAFETY: `b` is 8 `u32`s, 32 writable bytes; the store is unaligned.
            unsafe { _mm256_storeu_si256(b.as_mut_ptr().cast(), c) };
        }
        let curve = &buf[..searched];
        let m = if searched == nd {
            let mb = hmin_u32(&cur);
            let mut k = 0;
            for (j, &c) in cur.iter().enumerate() {
                let bits = _mm256_movemask_ps(_mm256_castsi256_ps(_mm256_cmpeq_epi32(c, mb)));
                if bits != 0 {
                    k = 8 * j + bits.trailing_zeros() as usize;
                    break;
                }
            }
            Some((buf[k], k))
        } else {
            argmin(curve)
        };
        row[x] = select_with(curve, post, m).map_or(INVALID, |(_, pos)| dmin as f32 + pos);
    }
}

/// Runs [`select_row_u16`] (`narrow`) or [`select_row_u32`] for `nd = 16 * NC`; `false`
/// where no register kernel fits `nd`.
///
/// # Safety
/// The CPU must support AVX2.
#[target_feature(enable = "avx2")]
pub(crate) unsafe fn select_row(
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
                $($nc if narrow => unsafe { select_row_u16::<$nc>(cs, w, rd, post, row) },
                  $nc => unsafe { select_row_u32::<{ 2 * $nc }>(cs, w, rd, post, row) },)*
                _ => return false,
            }
        };
    }
    if !nd.is_multiple_of(16) {
        return false;
    }
    go!(1 2 3 4 5 6 7 8);
    true
}
