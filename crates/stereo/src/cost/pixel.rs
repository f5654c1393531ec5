//! Per-pixel matching costs, as a trait so each kernel is compiled once per cost with the
//! cost inlined (no branch on the cost in the inner loops). Window costs are sums of these.

use crate::base::params::{Cost, MatchParams, Prefilter};

/// A cost-curve entry that was not searched (the right window would leave the image).
pub(crate) const UNSEARCHED: u32 = u32::MAX;

/// A cost between one left and one right "pixel" (a grey value, a census code, ...).
pub(crate) trait PixelCost {
    type Px: Copy;
    fn cost(a: Self::Px, b: Self::Px) -> u32;
    /// Whether [`PixelCost::cost16_avx2`] has a kernel for this cost.
    #[cfg(target_arch = "x86_64")]
    const HAS_COST16: bool = false;
    /// The 16 costs `cost(a, b[i])` as the `u16` lanes of an AVX2 vector, for costs of at
    /// most `u16::MAX` (only called where [`PixelCost::HAS_COST16`]).
    ///
    /// # Safety
    /// The CPU must support AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    #[inline]
    unsafe fn cost16_avx2(a: Self::Px, b: &[Self::Px; 16]) -> std::arch::x86_64::__m256i {
        let _ = (a, b);
        std::arch::x86_64::_mm256_setzero_si256()
    }
    /// The pixels as 64-bit codes where the cost is [`Hamming`] (for its row kernel).
    #[cfg(target_arch = "x86_64")]
    #[inline(always)]
    fn as_codes(px: &[Self::Px]) -> Option<&[u64]> {
        let _ = px;
        None
    }
    /// Whether [`PixelCost::cost16_neon`] has a kernel for this cost.
    #[cfg(target_arch = "aarch64")]
    const HAS_COST16_NEON: bool = false;
    /// The 16 costs `cost(a, b[i])` as the bytes of a NEON vector, for costs of at most
    /// 255 (only called where [`PixelCost::HAS_COST16_NEON`]).
    ///
    /// # Safety
    /// The CPU must support NEON (every aarch64 CPU does).
    #[cfg(target_arch = "aarch64")]
    #[target_feature(enable = "neon")]
    #[inline]
    unsafe fn cost16_neon(a: Self::Px, b: &[Self::Px; 16]) -> std::arch::aarch64::uint8x16_t {
        let _ = (a, b);
        std::arch::aarch64::vdupq_n_u8(0)
    }
    /// `cost(a, b[i]) - cost(a0, b0[i])` for 32 lanes as two vectors of 16 `u16` lanes
    /// (wrapping), where [`PixelCost::HAS_COST16`].
    ///
    /// # Safety
    /// The CPU must support AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    #[inline]
    unsafe fn delta32_avx2(
        a: Self::Px,
        b: &[Self::Px; 32],
        a0: Self::Px,
        b0: &[Self::Px; 32],
    ) -> [std::arch::x86_64::__m256i; 2] {
        use std::arch::x86_64::*;
        let (b, b0) = (b.as_chunks::<16>().0, b0.as_chunks::<16>().0);
        // SAFETY: AVX2 is enabled for this function.
        let d = |i: usize| unsafe {
            _mm256_sub_epi16(Self::cost16_avx2(a, &b[i]), Self::cost16_avx2(a0, &b0[i]))
        };
        [d(0), d(1)]
    }
}

pub(crate) struct Sad;
pub(crate) struct Ssd;
/// Hamming distance between census codes.
pub(crate) struct Hamming;
/// The product `a * b`: its window sum is ZNCC's cross term.
pub(crate) struct Product;

impl PixelCost for Sad {
    type Px = u8;
    #[inline(always)]
    fn cost(a: u8, b: u8) -> u32 {
        // max - min rather than abs_diff: the form that vectorises (vpmaxub/vpminub).
        (a.max(b) - a.min(b)) as u32
    }
    #[cfg(target_arch = "x86_64")]
    const HAS_COST16: bool = true;
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    #[inline]
    unsafe fn cost16_avx2(a: u8, b: &[u8; 16]) -> std::arch::x86_64::__m256i {
        use std::arch::x86_64::*;
        let av = _mm_set1_epi8(a as i8);
        // SAFETY: `b` is 16 readable bytes; the load is unaligned.
        let bv = unsafe { _mm_loadu_si128(b.as_ptr().cast()) };
        _mm256_cvtepu8_epi16(_mm_sub_epi8(_mm_max_epu8(av, bv), _mm_min_epu8(av, bv)))
    }
    #[cfg(target_arch = "aarch64")]
    const HAS_COST16_NEON: bool = true;
    #[cfg(target_arch = "aarch64")]
    #[target_feature(enable = "neon")]
    #[inline]
    unsafe fn cost16_neon(a: u8, b: &[u8; 16]) -> std::arch::aarch64::uint8x16_t {
        Sad::cost16(a, b)
    }
    /// Both rows' 32 absolute differences as bytes, interleaved pairwise and subtracted by
    /// `vpmaddubsw` with weights `(1, -1)`: two `u16` vectors of deltas in two instructions.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    #[inline]
    unsafe fn delta32_avx2(
        a: u8,
        b: &[u8; 32],
        a0: u8,
        b0: &[u8; 32],
    ) -> [std::arch::x86_64::__m256i; 2] {
        use std::arch::x86_64::*;
        let absdiff = |a: u8, b: &[u8; 32]| {
            let av = _mm256_set1_epi8(a as i8);
            // SAFETY: `b` is 32 readable bytes; the load is unaligned.
            let bv = unsafe { _mm256_loadu_si256(b.as_ptr().cast()) };
            let d = _mm256_sub_epi8(_mm256_max_epu8(av, bv), _mm256_min_epu8(av, bv));
            // Quadwords 0, 2, 1, 3: the unpacks below then give lanes 0..16 and 16..32.
            _mm256_permute4x64_epi64::<0b11_01_10_00>(d)
        };
        let (d, d0) = (absdiff(a, b), absdiff(a0, b0));
        let w = _mm256_set1_epi16(0xff01u16 as i16); // bytes 1, -1
        [
            _mm256_maddubs_epi16(_mm256_unpacklo_epi8(d, d0), w),
            _mm256_maddubs_epi16(_mm256_unpackhi_epi8(d, d0), w),
        ]
    }
}

#[cfg(target_arch = "aarch64")]
impl Sad {
    /// [`PixelCost::cost16_neon`]: `vabdq_u8`.
    #[target_feature(enable = "neon")]
    #[inline]
    fn cost16(a: u8, b: &[u8; 16]) -> std::arch::aarch64::uint8x16_t {
        use std::arch::aarch64::*;
        // SAFETY: `b` is 16 readable bytes; the load is unaligned.
        let bv = unsafe { vld1q_u8(b.as_ptr()) };
        vabdq_u8(vdupq_n_u8(a), bv)
    }
}

impl PixelCost for Ssd {
    type Px = u8;
    #[inline(always)]
    fn cost(a: u8, b: u8) -> u32 {
        let d = (a.max(b) - a.min(b)) as u32;
        d * d
    }
}

impl PixelCost for Hamming {
    type Px = u64;
    #[cfg(target_arch = "x86_64")]
    #[inline(always)]
    fn as_codes(px: &[u64]) -> Option<&[u64]> {
        Some(px)
    }
    #[inline(always)]
    fn cost(a: u64, b: u64) -> u32 {
        (a ^ b).count_ones()
    }
    #[cfg(target_arch = "aarch64")]
    const HAS_COST16_NEON: bool = true;
    #[cfg(target_arch = "aarch64")]
    #[target_feature(enable = "neon")]
    #[inline]
    unsafe fn cost16_neon(a: u64, b: &[u64; 16]) -> std::arch::aarch64::uint8x16_t {
        Hamming::cost16(a, b)
    }
    #[cfg(target_arch = "x86_64")]
    const HAS_COST16: bool = true;
    /// Vector popcount over 64-bit codes: a nibble lookup (`vpshufb`) counts each byte,
    /// `vpsadbw` adds a code's eight bytes into its 64-bit lane, and three `vpackusdw` with
    /// one `vpermd` put the 16 counts in order.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    #[inline]
    unsafe fn cost16_avx2(a: u64, b: &[u64; 16]) -> std::arch::x86_64::__m256i {
        use std::arch::x86_64::*;
        let av = _mm256_set1_epi64x(a as i64);
        let count = |i: usize| {
            // SAFETY: `i <= 12`, so `b[i..i + 4]` are 4 codes, 32 readable bytes.
            let x = _mm256_xor_si256(av, unsafe { _mm256_loadu_si256(b[i..].as_ptr().cast()) });
            // SAFETY: AVX2, by this function's contract.
            _mm256_sad_epu8(unsafe { byte_counts_avx2(x) }, _mm256_setzero_si256())
        };
        // Counts c0..c15: the packs give 32-bit pairs (c0 c1)(c4 c5)(c8 c9)(c12 c13) in the
        // low half and (c2 c3)(c6 c7)(c10 c11)(c14 c15) in the high one.
        let p01 = _mm256_packus_epi32(count(0), count(4));
        let p23 = _mm256_packus_epi32(count(8), count(12));
        let p = _mm256_packus_epi32(p01, p23);
        _mm256_permutevar8x32_epi32(p, _mm256_setr_epi32(0, 4, 1, 5, 2, 6, 3, 7))
    }
}

/// Each byte's popcount: a nibble lookup (`vpshufb`) for the low and the high four bits.
///
/// # Safety
///
/// The CPU must support AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
unsafe fn byte_counts_avx2(x: std::arch::x86_64::__m256i) -> std::arch::x86_64::__m256i {
    use std::arch::x86_64::*;
    let lut = _mm256_setr_epi8(
        0, 1, 1, 2, 1, 2, 2, 3, 1, 2, 2, 3, 2, 3, 3, 4, 0, 1, 1, 2, 1, 2, 2, 3, 1, 2, 2, 3, 2, 3,
        3, 4,
    );
    let low = _mm256_set1_epi8(0x0f);
    let lo = _mm256_shuffle_epi8(lut, _mm256_and_si256(x, low));
    let hi = _mm256_shuffle_epi8(lut, _mm256_and_si256(_mm256_srli_epi16::<4>(x), low));
    _mm256_add_epi8(lo, hi)
}

/// 16 census counts from the `vcntq_u8` byte counts in `c[..n]` (the codes in order, `16 /
/// n` of them per vector, `n` a power of two): pairwise byte additions (`vpaddq_u8`) until
/// each code's count is one byte, the 16 counts in order. Counts of at most 64 fit.
#[cfg(target_arch = "aarch64")]
#[target_feature(enable = "neon")]
#[inline]
fn fold_counts(
    mut c: [std::arch::aarch64::uint8x16_t; 8],
    mut n: usize,
) -> std::arch::aarch64::uint8x16_t {
    use std::arch::aarch64::*;
    while n > 1 {
        for i in 0..n / 2 {
            c[i] = vpaddq_u8(c[2 * i], c[2 * i + 1]);
        }
        n /= 2;
    }
    c[0]
}

#[cfg(target_arch = "aarch64")]
impl Hamming {
    /// [`PixelCost::cost16_neon`]: `vcntq_u8` of the XORed codes, 8 vectors of 2 codes.
    #[target_feature(enable = "neon")]
    #[inline]
    fn cost16(a: u64, b: &[u64; 16]) -> std::arch::aarch64::uint8x16_t {
        use std::arch::aarch64::*;
        let av = vdupq_n_u64(a);
        let mut c = [vdupq_n_u8(0); 8];
        for (i, c) in c.iter_mut().enumerate() {
            // SAFETY: `2 * i + 2 <= 16`: two codes, 16 readable bytes; the load is unaligned.
            let x = veorq_u64(av, unsafe { vld1q_u64(b[2 * i..].as_ptr()) });
            *c = vcntq_u8(vreinterpretq_u8_u64(x));
        }
        fold_counts(c, 8)
    }
}

#[cfg(target_arch = "aarch64")]
impl Hamming32 {
    /// [`PixelCost::cost16_neon`]: `vcntq_u8` of the XORed codes, 4 vectors of 4 codes.
    #[target_feature(enable = "neon")]
    #[inline]
    fn cost16(a: u32, b: &[u32; 16]) -> std::arch::aarch64::uint8x16_t {
        use std::arch::aarch64::*;
        let av = vdupq_n_u32(a);
        let mut c = [vdupq_n_u8(0); 8];
        for (i, c) in c.iter_mut().take(4).enumerate() {
            // SAFETY: `4 * i + 4 <= 16`: four codes, 16 readable bytes; the load is unaligned.
            let x = veorq_u32(av, unsafe { vld1q_u32(b[4 * i..].as_ptr()) });
            *c = vcntq_u8(vreinterpretq_u8_u32(x));
        }
        fold_counts(c, 4)
    }
}

impl PixelCost for Product {
    type Px = u8;
    #[inline(always)]
    fn cost(a: u8, b: u8) -> u32 {
        a as u32 * b as u32
    }
}

/// Hamming distance between census codes of at most 32 bits (windows up to 5x5, 3x9...):
/// half the work of [`Hamming`] per lane.
pub(crate) struct Hamming32;

impl PixelCost for Hamming32 {
    type Px = u32;
    #[inline(always)]
    fn cost(a: u32, b: u32) -> u32 {
        (a ^ b).count_ones()
    }
    #[cfg(target_arch = "aarch64")]
    const HAS_COST16_NEON: bool = true;
    #[cfg(target_arch = "aarch64")]
    #[target_feature(enable = "neon")]
    #[inline]
    unsafe fn cost16_neon(a: u32, b: &[u32; 16]) -> std::arch::aarch64::uint8x16_t {
        Hamming32::cost16(a, b)
    }
    #[cfg(target_arch = "x86_64")]
    const HAS_COST16: bool = true;
    /// Vector popcount: a nibble lookup (`vpshufb`) counts each byte, `vpmaddubsw` and
    /// `vpmaddwd` add a code's four bytes, `vpackusdw` and `vpermq` put the 16 counts in order.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    #[inline]
    unsafe fn cost16_avx2(a: u32, b: &[u32; 16]) -> std::arch::x86_64::__m256i {
        use std::arch::x86_64::*;
        let av = _mm256_set1_epi32(a as i32);
        let count = |p: *const u32| {
            // SAFETY: `p` points at 8 of `b`'s 16 codes, 32 readable bytes.
            let x = _mm256_xor_si256(av, unsafe { _mm256_loadu_si256(p.cast()) });
            // SAFETY: AVX2, by this function's contract.
            let bytes = unsafe { byte_counts_avx2(x) };
            let pairs = _mm256_maddubs_epi16(bytes, _mm256_set1_epi8(1));
            _mm256_madd_epi16(pairs, _mm256_set1_epi16(1))
        };
        let (x0, x1) = (count(b.as_ptr()), count(b[8..].as_ptr()));
        _mm256_permute4x64_epi64::<0b11_01_10_00>(_mm256_packus_epi32(x0, x1))
    }
}

/// Whether window sums of `area` pixels, each costing at most `pixel_max`, fit a `u16` lane.
pub(crate) fn fits_u16(pixel_max: u64, area: u64) -> bool {
    pixel_max * area <= u16::MAX as u64
}

/// The largest per-pixel cost for these parameters: the bound that picks `u16` or `u32`
/// lanes.
pub(crate) fn pixel_max(p: &MatchParams) -> u64 {
    let v: u64 = if p.prefilter == Prefilter::XSobel {
        62
    } else {
        255
    };
    match p.cost {
        Cost::Sad => v,
        Cost::Ssd | Cost::Zncc => v * v,
        Cost::Census => p.census.bits() as u64,
    }
}
