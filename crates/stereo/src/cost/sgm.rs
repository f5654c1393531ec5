//! The SGM mode's costs: window costs normalised to the SGM range ([`sgm_normalise`],
//! [`SgmScale`], [`sgm_normalise_pixel`], shared with the reference), and the cost volume's
//! rows for a one-pixel window (SAD or census): each pixel's costs straight from the pixels,
//! normalised to `u8` in the same pass, with no column or window sums. It writes exactly
//! what the general path (window sums, then [`sgm_normalise_pixel`]) writes for a window
//! of one pixel: `area = 1`, so a cost `c` becomes `min(63, floor(63 c / d))` with `d` the
//! largest pixel cost, [`SGM_MAX_COST`] where the disparity is not searched, and 0 in the
//! padding lanes.

#[cfg(target_arch = "x86_64")]
use crate::base::lanes::avx2::Avx2;
#[cfg(target_arch = "aarch64")]
use crate::base::lanes::neon::Neon;
#[cfg(any(target_arch = "x86_64", target_arch = "aarch64"))]
use crate::base::lanes::{Isa, Lanes, Words};
use crate::base::sgm_params::SGM_MAX_COST;
use crate::cost::pixel::{PixelCost, UNSEARCHED};
use crate::cost::zncc::ZNCC_SCALE;

/// The normalisation of one-pixel costs, for largest costs `d <= 256`.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Unit {
    scale: SgmScale,
    d: u32,
}

impl Unit {
    /// For costs of at most `unit` (`None` beyond 256, or below 2: the general path then
    /// runs; `2..=256` keeps the scale's shift in `2..=16`).
    pub(crate) fn new(unit: u64) -> Option<Self> {
        if !(2..=256).contains(&unit) {
            return None;
        }
        let scale = SgmScale::new(1, unit).filter(|s| s.small())?;
        Some(Self {
            scale,
            d: unit as u32,
        })
    }

    #[inline(always)]
    fn apply(self, c: u32) -> u8 {
        self.scale.apply_small(c, self.d)
    }
}

/// One row of the cost volume, `[x][np]`: `left` the row's pixels, `rev` the right row
/// reversed as [`crate::prepare::rows::reversed`] writes it (`rev[w - 1 - x + dmin + k] = R[x - dmin
/// - k]`), `nd` disparities from `dmin`, padded to `np`. `nibbles` is scratch of at least
/// `2 * rev.len()` codes for the census kernel.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub(crate) fn row<C: PixelCost>(
    left: &[C::Px],
    rev: &[C::Px],
    dmin: usize,
    nd: usize,
    np: usize,
    unit: Unit,
    out: &mut [u8],
    nibbles: &mut [u64],
    avx2: bool,
    neon: bool,
) {
    #[cfg(target_arch = "aarch64")]
    if neon && C::HAS_COST16 {
        return Neon::enter(|| row_lanes::<Neon, C>(left, rev, (dmin, nd, np), unit, out));
    }
    let _ = neon;
    #[cfg(target_arch = "x86_64")]
    if avx2 && C::HAS_COST16 {
        if let (Some(l), Some(r), true) = (
            C::as_codes(left),
            C::as_codes(rev),
            unit.scale.parts().0 <= i16::MAX as u32,
        ) {
            // SAFETY: `avx2` is only set when the CPU supports AVX2.
            return unsafe { row_codes_avx2(l, r, dmin, nd, np, unit, out, nibbles) };
        }
        // SAFETY: `avx2` is only set when the CPU supports AVX2.
        return unsafe { row_avx2::<C>(left, rev, (dmin, nd, np), unit, out) };
    }
    let _ = (avx2, nibbles);
    let w = left.len();
    for (x, (&l, o)) in left.iter().zip(out.chunks_exact_mut(np)).enumerate() {
        let base = w - 1 - x + dmin;
        let searched = (x + 1).saturating_sub(dmin).min(nd);
        pixel::<C>(l, &rev[base..base + nd], searched, unit, o);
    }
}

/// One pixel's `np` costs from its `nd` right pixels, the first `searched` of them searched.
#[inline(always)]
fn pixel<C: PixelCost>(l: C::Px, r: &[C::Px], searched: usize, unit: Unit, o: &mut [u8]) {
    let (o, pad) = o.split_at_mut(r.len());
    let (os, ou) = o.split_at_mut(searched);
    for (o, &r) in os.iter_mut().zip(r) {
        *o = unit.apply(C::cost(l, r));
    }
    ou.fill(SGM_MAX_COST as u8);
    pad.fill(0);
}

/// [`row`] with the cost's 16-lane kernel on `S`'s vectors ([`PixelCost::cost16`]): whole
/// chunks of 16 disparities (the scalar [`pixel`] for a last partial chunk), normalised by a
/// high multiply: `floor(c m / 2^s)` is `mulhi(c << (16 - s), m)` with `s <= 16` and
/// `m < 2^16` for `d <= 256`, exactly [`SgmScale::apply_small`]'s value.
///
/// For a cost with `C::HAS_COST16` (asserted).
#[cfg(any(target_arch = "x86_64", target_arch = "aarch64"))]
#[inline(always)]
fn row_lanes<S: Isa, C: PixelCost>(
    left: &[C::Px],
    rev: &[C::Px],
    (dmin, nd, np): (usize, usize, usize),
    unit: Unit,
    out: &mut [u8],
) {
    let w = left.len();
    let full = nd / 16 * 16;
    let (m, shift) = unit.scale.parts();
    assert!(C::HAS_COST16 && shift <= 16 && m <= u16::MAX as u32);
    assert!(np >= nd && out.len() >= w * np);
    let pre = 16 - shift;
    let mv = S::U16::splat(m as u16);
    let dv = S::U16::splat(unit.d as u16);
    let top = S::U16::splat(SGM_MAX_COST);
    let iota = S::U16::iota();
    for (x, (&l, o)) in left.iter().zip(out.chunks_exact_mut(np)).enumerate() {
        let base = w - 1 - x + dmin;
        let r = &rev[base..base + nd];
        let searched = (x + 1).saturating_sub(dmin).min(nd);
        // Lanes at or past `searched` are unsearched: cost 63.
        let cut = S::U16::splat(searched as u16);
        for o0 in (0..full).step_by(16) {
            let rc: &[C::Px; 16] = r[o0..o0 + 16].try_into().expect("16 pixels");
            let c = S::widen_costs(C::cost16::<S>(l, rc)).min(dv);
            let v = c.shl_by(pre).mulhi(mv).min(top);
            let v = if o0 + 16 > searched {
                let k = iota.add(S::U16::splat(o0 as u16));
                S::U16::select(k.ge(cut), top, v)
            } else {
                v
            };
            let dst: &mut [u8; 16] = (&mut o[o0..o0 + 16]).try_into().expect("16 bytes");
            // SAFETY: `dst` is 16 writable bytes.
            unsafe { v.store_bytes(dst.as_mut_ptr()) };
        }
        if full < np {
            let ot = &mut o[full..];
            pixel::<C>(l, &r[full..], searched.saturating_sub(full), unit, ot);
        }
    }
}

/// [`row_lanes`] on AVX2, a function of its own compiled for AVX2. (Not [`Isa::enter`]:
/// a closure this large is not inlined into the entry, and its intrinsics would stay calls.)
///
/// # Safety
///
/// The CPU must support AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline(never)]
unsafe fn row_avx2<C: PixelCost>(
    left: &[C::Px],
    rev: &[C::Px],
    shape: (usize, usize, usize),
    unit: Unit,
    out: &mut [u8],
) {
    row_lanes::<Avx2, C>(left, rev, shape, unit, out)
}

/// [`row`] for 64-bit census codes ([`crate::cost::Hamming`]): the right codes' nibbles
/// are split once per row (`lo = r & 0x0f..`, `hi = (r >> 4) & 0x0f..`), so each pixel's
/// popcount is `xor`, `vpshufb` and `vpsadbw` on them. The counts are normalised in 32-bit
/// lanes, `floor(c m / 2^shift)` by `vpmaddwd` (`m <= i16::MAX`, `c <= 64`), with no
/// `min(c, d)`: for `c >= d` both give at least 63, clamped to 63. The split codes go to
/// `nibbles` (`lo` then `hi`, at least `2 * rev.len()`).
///
/// # Safety
///
/// The CPU must support AVX2 (`m <= i16::MAX` is asserted; [`row`] checks it first).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[allow(clippy::too_many_arguments)]
unsafe fn row_codes_avx2(
    left: &[u64],
    rev: &[u64],
    dmin: usize,
    nd: usize,
    np: usize,
    unit: Unit,
    out: &mut [u8],
    nibbles: &mut [u64],
) {
    use crate::cost::Hamming;
    use std::arch::x86_64::*;
    let w = left.len();
    let full = nd / 16 * 16;
    let (m, shift) = unit.scale.parts();
    assert!(m <= i16::MAX as u32 && np >= nd && out.len() >= w * np);
    assert!(w == 0 || rev.len() >= w - 1 + dmin + nd);
    // `m` in each 32-bit lane's low half: `vpmaddwd` multiplies a lane's count by it.
    let mv = _mm256_set1_epi32(m as i32);
    let sv = _mm_cvtsi32_si128(shift as i32);
    let top = _mm256_set1_epi16(SGM_MAX_COST as i16);
    let iota = _mm256_setr_epi16(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15);
    let mut t = [0i8; 16];
    for (n, t) in t.iter_mut().enumerate() {
        *t = (n as u32).count_ones() as i8;
    }
    // SAFETY: `t` is 16 readable bytes; the load is unaligned.
    let t = unsafe { _mm_loadu_si128(t.as_ptr().cast()) };
    let lut = _mm256_broadcastsi128_si256(t);
    const LOW: u64 = 0x0f0f_0f0f_0f0f_0f0f;
    let (lo, hi) = nibbles[..2 * rev.len()].split_at_mut(rev.len());
    for ((l, h), &r) in lo.iter_mut().zip(hi.iter_mut()).zip(rev) {
        (*l, *h) = (r & LOW, (r >> 4) & LOW);
    }
    let (lo, hi) = (&*lo, &*hi);
    // 16 normalised costs of `l` against 16 split codes, raised to the `mask`'s lanes.
    let chunk = |l: u64, rl: &[u64; 16], rh: &[u64; 16], mask: Option<__m256i>| {
        let al = _mm256_set1_epi64x((l & LOW) as i64);
        let ah = _mm256_set1_epi64x(((l >> 4) & LOW) as i64);
        let count = |i: usize| {
            // SAFETY: `i <= 12`, so `rl[i..]` and `rh[i..]` hold 4 codes, 32 readable bytes
            // each; the loads are unaligned.
            let (xl, xh) = unsafe {
                (
                    _mm256_loadu_si256(rl[i..i + 4].as_ptr().cast()),
                    _mm256_loadu_si256(rh[i..i + 4].as_ptr().cast()),
                )
            };
            let cl = _mm256_shuffle_epi8(lut, _mm256_xor_si256(al, xl));
            let ch = _mm256_shuffle_epi8(lut, _mm256_xor_si256(ah, xh));
            _mm256_sad_epu8(_mm256_add_epi8(cl, ch), _mm256_setzero_si256())
        };
        // 32-bit lanes `c` (the counts, at most 64), scaled to `c m >> shift`.
        let scale = |p: __m256i| _mm256_srl_epi32(_mm256_madd_epi16(p, mv), sv);
        let p01 = scale(_mm256_packus_epi32(count(0), count(4)));
        let p23 = scale(_mm256_packus_epi32(count(8), count(12)));
        let p = _mm256_packus_epi32(p01, p23);
        let v = _mm256_permutevar8x32_epi32(p, _mm256_setr_epi32(0, 4, 1, 5, 2, 6, 3, 7));
        let v = _mm256_min_epu16(v, top);
        let v = match mask {
            Some(m) => _mm256_max_epu16(v, m),
            None => v,
        };
        let b = _mm256_permute4x64_epi64::<0b00_00_10_00>(_mm256_packus_epi16(v, v));
        _mm256_castsi256_si128(b)
    };
    // Pixels from `x1` on search all `nd` disparities: no masks, no tail's unsearched part.
    let x1 = (dmin + nd).saturating_sub(1).min(w);
    let rows = left.iter().zip(out.chunks_exact_mut(np)).enumerate();
    for (x, (&l, o)) in rows {
        let base = w - 1 - x + dmin;
        let (rl, rh) = (&lo[base..base + full], &hi[base..base + full]);
        let (rl, rh) = (rl.as_chunks::<16>().0, rh.as_chunks::<16>().0);
        let (oc, ot) = o.split_at_mut(full);
        let oc = oc.as_chunks_mut::<16>().0;
        if x >= x1 {
            for ((rl, rh), dst) in rl.iter().zip(rh).zip(oc) {
                let b = chunk(l, rl, rh, None);
                // SAFETY: `dst` is 16 writable bytes; the store is unaligned.
                unsafe { _mm_storeu_si128(dst.as_mut_ptr().cast(), b) };
            }
            if full < np {
                pixel::<Hamming>(l, &rev[base + full..base + nd], nd - full, unit, ot);
            }
            continue;
        }
        let searched = (x + 1).saturating_sub(dmin).min(nd);
        // Lanes at or past `searched` are unsearched: cost 63.
        let cut = _mm256_set1_epi16(searched as i16 - 1);
        for (o0, ((rl, rh), dst)) in rl.iter().zip(rh).zip(oc).enumerate() {
            let o0 = o0 * 16;
            let k = _mm256_add_epi16(iota, _mm256_set1_epi16(o0 as i16));
            let mask = _mm256_and_si256(_mm256_cmpgt_epi16(k, cut), top);
            let b = chunk(l, rl, rh, Some(mask));
            // SAFETY: `dst` is 16 writable bytes; the store is unaligned.
            unsafe { _mm_storeu_si128(dst.as_mut_ptr().cast(), b) };
        }
        if full < np {
            let r = &rev[base + full..base + nd];
            pixel::<Hamming>(l, r, searched.saturating_sub(full), unit, ot);
        }
    }
}

/// A window cost (summed over `area` pixels) scaled to the SGM range `0..=63`; `unit` is the
/// largest per-pixel cost (0 for ZNCC, whose cost is already a per-window measure).
#[inline]
pub(crate) fn sgm_normalise(cost: u32, area: u64, unit: u64) -> u16 {
    if cost == UNSEARCHED {
        return SGM_MAX_COST;
    }
    let full = sgm_full(area, unit);
    ((cost as u64 * SGM_MAX_COST as u64) / full).min(SGM_MAX_COST as u64) as u16
}

/// The divisor of [`sgm_normalise`]: the largest window cost, `unit * area` (ZNCC: its
/// full scale), at least 1.
#[inline]
fn sgm_full(area: u64, unit: u64) -> u64 {
    if unit == 0 {
        2 * ZNCC_SCALE as u64
    } else {
        unit * area
    }
    .max(1)
}

/// [`sgm_normalise`] for one divisor as a multiply and a shift, with no division per cost:
/// `min(63, floor(c * m / 2^s))` with `m = ceil(63 * 2^s / d)` and `2^s >= d^2`.
///
/// It equals `min(63, floor(63 c / d))` for every `c`: write `m d = 63 * 2^s + e` with
/// `0 <= e < d`; then `c m / 2^s = 63 c / d + c e / (d 2^s)`. For `c <= d` the second term is
/// below `d^2 / (d 2^s) <= 1 / d`, and `63 c / d` is either an integer or at least `1 / d`
/// below the next one, so the floor is unchanged. For `c > d` both sides are at least 63
/// before the `min`. `m < 2^32` (so `c * m` fits in `u64`, and vectorises as a 32 x 32-bit
/// multiply) needs `d <= 2^25`; larger divisors (SSD over windows wider than 31) get `None`
/// and keep the division. `tests::sgm_scale_equals_division` checks it exhaustively for small
/// divisors.
#[derive(Debug, Clone, Copy)]
pub(crate) struct SgmScale {
    m: u32,
    shift: u32,
}

impl SgmScale {
    pub(crate) fn new(area: u64, unit: u64) -> Option<Self> {
        let d = sgm_full(area, unit);
        if d > 1 << 25 {
            return None;
        }
        let log = 64 - (d - 1).leading_zeros(); // ceil(log2 d)
        let shift = 2 * log;
        let m = ((SGM_MAX_COST as u64) << shift).div_ceil(d);
        Some(Self {
            m: u32::try_from(m).ok()?,
            shift,
        })
    }

    /// Whether [`SgmScale::apply_small`] applies: `d <= 4096`, so `shift <= 24` and
    /// `min(c, d) * m <= 63 * 2^shift + d` fits in `u32`.
    #[inline(always)]
    pub(crate) fn small(self) -> bool {
        self.shift <= 24
    }

    /// [`SgmScale::apply`] in `u32` arithmetic, for a [`small`](SgmScale::small) scale:
    /// clamping `c` to `d` first changes nothing (both give 63 from `c = d` on).
    #[inline(always)]
    pub(crate) fn apply_small(self, c: u32, d: u32) -> u8 {
        ((c.min(d) * self.m) >> self.shift).min(SGM_MAX_COST as u32) as u8
    }

    /// The multiplier and the shift: `floor(c * m / 2^shift)` (for the vector kernels).
    #[cfg(any(target_arch = "x86_64", target_arch = "aarch64"))]
    #[inline(always)]
    pub(crate) fn parts(self) -> (u32, u32) {
        (self.m, self.shift)
    }

    /// `sgm_normalise(c, area, unit)` for the `area` and `unit` of [`SgmScale::new`].
    #[inline(always)]
    pub(crate) fn apply(self, c: u32) -> u8 {
        ((c as u64 * self.m as u64) >> self.shift).min(SGM_MAX_COST as u64) as u8
    }
}

/// Normalises one pixel's window costs (`UNSEARCHED` included) into `out`: the costs of
/// [`sgm_normalise`], as `u8`, then zeros for the padding lanes beyond `costs.len()`.
#[inline(always)]
pub(crate) fn sgm_normalise_pixel(costs: &[u32], area: u64, unit: u64, out: &mut [u8]) {
    let (o, pad) = out.split_at_mut(costs.len());
    match SgmScale::new(area, unit) {
        Some(s) if s.small() => {
            let d = sgm_full(area, unit) as u32;
            for (o, &c) in o.iter_mut().zip(costs) {
                *o = s.apply_small(c, d);
            }
        }
        Some(s) => {
            for (o, &c) in o.iter_mut().zip(costs) {
                *o = s.apply(c);
            }
        }
        None => {
            for (o, &c) in o.iter_mut().zip(costs) {
                *o = sgm_normalise(c, area, unit) as u8;
            }
        }
    }
    if !pad.is_empty() {
        pad.fill(0);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cost::pixel::{Hamming, Hamming32, Sad};
    use crate::prepare::rows::reversed;

    fn check<C: PixelCost>(unit: u64, px: impl Fn(u64) -> C::Px)
    where
        C::Px: Default,
    {
        let (avx2, neon) = (
            crate::base::cpu::detect_avx2(),
            cfg!(target_arch = "aarch64"),
        );
        if !avx2 && !neon {
            return;
        }
        let mut s = 99u64;
        let mut next = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            s >> 11
        };
        for (nd, dmin) in [
            (16usize, 0usize),
            (20, 5),
            (32, 3),
            (48, 0),
            (64, 10),
            (5, 0),
            (128, 7),
            (33, 1),
        ] {
            let w = 90;
            let np = nd.div_ceil(16) * 16;
            let l: Vec<C::Px> = (0..w).map(|_| px(next())).collect();
            let r: Vec<C::Px> = (0..w).map(|_| px(next())).collect();
            let mut rev = vec![C::Px::default(); w + nd + dmin];
            reversed(&r, C::Px::default(), &mut rev);
            let unit = Unit::new(unit).unwrap();
            let (mut a, mut b) = (vec![7u8; w * np], vec![9u8; w * np]);
            let mut nib = vec![0; 2 * rev.len()];
            row::<C>(&l, &rev, dmin, nd, np, unit, &mut a, &mut nib, avx2, neon);
            row::<C>(&l, &rev, dmin, nd, np, unit, &mut b, &mut nib, false, false);
            assert_eq!(a, b, "nd {nd} dmin {dmin}");
        }
    }

    #[test]
    fn vector_rows_equal_portable() {
        check::<Hamming>(62, |v| v & ((1 << 62) - 1));
        check::<Hamming>(64, |v| v.wrapping_mul(0x9e3779b97f4a7c15));
        // Costs above the unit (clamped to 63), and the largest multipliers.
        check::<Hamming>(24, |v| v.wrapping_mul(0x9e3779b97f4a7c15));
        check::<Hamming>(2, |v| v & 0x8000_0000_0000_0101);
        check::<Hamming>(129, |v| v.wrapping_mul(0x9e3779b97f4a7c15));
        check::<Hamming>(256, |v| v);
        check::<Hamming32>(24, |v| (v & 0xff_ffff) as u32);
        check::<Sad>(255, |v| v as u8);
        check::<Sad>(62, |v| (v % 63) as u8);
    }

    #[test]
    fn sgm_scale_equals_division() {
        // Every divisor up to 4096 with every cost up to it (and beyond), then sampled larger
        // divisors up to the 2^25 limit, their edges and multiples included.
        let check = |area: u64, unit: u64| {
            let d = sgm_full(area, unit);
            let s = SgmScale::new(area, unit).expect("divisor within the limit");
            let cs = (0..=d.min(5000))
                .chain((0..64).flat_map(|j| {
                    let t = j * d / 63;
                    [t.saturating_sub(1), t, t + 1]
                }))
                .chain([d - 1, d, d + 1, 2 * d, u32::MAX as u64 - 1, u32::MAX as u64]);
            for c in cs.filter(|&c| c <= u32::MAX as u64) {
                assert_eq!(
                    s.apply(c as u32) as u16,
                    sgm_normalise(c as u32, area, unit),
                    "c {c} d {d}"
                );
            }
        };
        for d in 1..=4200 {
            check(d, 1);
        }
        let mut x = 12345u64;
        for _ in 0..2000 {
            x = x
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            check(1 + (x >> 20) % (1 << 25), 1);
        }
        for (area, unit) in [
            (1, 0),
            (81, 255),
            (441, 62 * 62),
            (3969, 255),
            (3969, 64),
            (8, 1 << 22),
        ] {
            check(area, unit);
        }
        assert!(SgmScale::new(3969, 255 * 255).is_none());
    }
}
