//! The AVX2 vectors: one 256-bit register each. See the module docs of [`super`] for when
//! they may be used: every method here runs AVX2 instructions.

use super::{Bytes, Dwords, Isa, Lanes, Words};
use std::arch::x86_64::*;

/// AVX2 (x86-64, detected at run time).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Avx2;

impl Isa for Avx2 {
    type U8 = U8x32;
    type U16 = U16x16;
    type U32 = U32x8;
    type Cost16 = U16x16;
    #[inline(always)]
    fn add_costs(acc: U16x16, c: U16x16) -> U16x16 {
        acc.add(c)
    }
    #[inline(always)]
    fn sub_costs(acc: U16x16, c: U16x16) -> U16x16 {
        acc.sub(c)
    }
    #[inline(always)]
    fn widen_costs(c: U16x16) -> U16x16 {
        c
    }
    #[inline(always)]
    fn delta_costs(a: U16x16, s: U16x16) -> U16x16 {
        a.sub(s)
    }
    /// In bytes (`vpmaxub`, `vpminub`, `vpsubb`), then widened.
    #[inline(always)]
    fn absdiff16(a: u8, b: &[u8; 16]) -> U16x16 {
        // SAFETY: AVX2 (module docs); `b` is 16 readable bytes, the load unaligned.
        unsafe {
            let av = _mm_set1_epi8(a as i8);
            let bv = _mm_loadu_si128(b.as_ptr().cast());
            U16x16(_mm256_cvtepu8_epi16(_mm_sub_epi8(
                _mm_max_epu8(av, bv),
                _mm_min_epu8(av, bv),
            )))
        }
    }
    /// A nibble lookup (`vpshufb`) counts each byte, `vpsadbw` adds a code's eight bytes
    /// into its 64-bit lane, and three `vpackusdw` with one `vpermd` put the 16 counts in
    /// order.
    #[inline(always)]
    fn hamming16(a: u64, b: &[u64; 16]) -> U16x16 {
        // SAFETY: AVX2 (module docs).
        unsafe {
            let av = _mm256_set1_epi64x(a as i64);
            let (c0, c4) = (count4_u64(av, &b[..4]), count4_u64(av, &b[4..8]));
            let (c8, c12) = (count4_u64(av, &b[8..12]), count4_u64(av, &b[12..]));
            // Counts c0..c15: the packs give 32-bit pairs (c0 c1)(c4 c5)(c8 c9)(c12 c13) in
            // the low half and (c2 c3)(c6 c7)(c10 c11)(c14 c15) in the high one.
            let p01 = _mm256_packus_epi32(c0, c4);
            let p23 = _mm256_packus_epi32(c8, c12);
            let p = _mm256_packus_epi32(p01, p23);
            U16x16(_mm256_permutevar8x32_epi32(
                p,
                _mm256_setr_epi32(0, 4, 1, 5, 2, 6, 3, 7),
            ))
        }
    }
    /// A nibble lookup (`vpshufb`) counts each byte, `vpmaddubsw` and `vpmaddwd` add a
    /// code's four bytes, `vpackusdw` and `vpermq` put the 16 counts in order.
    #[inline(always)]
    fn hamming16_32(a: u32, b: &[u32; 16]) -> U16x16 {
        // SAFETY: AVX2 (module docs).
        unsafe {
            let av = _mm256_set1_epi32(a as i32);
            let (x0, x1) = (count8_u32(av, &b[..8]), count8_u32(av, &b[8..]));
            U16x16(_mm256_permute4x64_epi64::<0b11_01_10_00>(
                _mm256_packus_epi32(x0, x1),
            ))
        }
    }
    /// Within each 128-bit half (pixels 0..16 and 16..32) byte pairs, then quads, by
    /// unpacks; the halves put in order by `vperm2i128` as they are stored.
    #[inline(always)]
    unsafe fn planes_to_u32(p: [U8x32; 4], out: *mut u32) {
        let o = out.cast::<__m256i>();
        // SAFETY: the caller's contract (AVX2, 32 writable codes: 4 vectors); unaligned.
        unsafe {
            let q = quads(p[0].0, p[1].0, p[2].0, p[3].0);
            for i in 0..2 {
                let (lo, hi) = (q[2 * i], q[2 * i + 1]);
                _mm256_storeu_si256(o.add(i), _mm256_permute2x128_si256::<0x20>(lo, hi));
                _mm256_storeu_si256(o.add(i + 2), _mm256_permute2x128_si256::<0x31>(lo, hi));
            }
        }
    }
    /// Quads of the low and the high four planes, then their dwords interleaved.
    #[inline(always)]
    unsafe fn planes_to_u64(p: [U8x32; 8], out: *mut u64) {
        let o = out.cast::<__m256i>();
        // SAFETY: the caller's contract (AVX2, 32 writable codes: 8 vectors); unaligned.
        unsafe {
            let q = quads(p[0].0, p[1].0, p[2].0, p[3].0);
            let r = quads(p[4].0, p[5].0, p[6].0, p[7].0);
            for i in 0..4 {
                // Pixels 4i, 4i + 1 | 16 + 4i, 17 + 4i and the next two of each half.
                let lo = _mm256_unpacklo_epi32(q[i], r[i]);
                let hi = _mm256_unpackhi_epi32(q[i], r[i]);
                _mm256_storeu_si256(o.add(i), _mm256_permute2x128_si256::<0x20>(lo, hi));
                _mm256_storeu_si256(o.add(i + 4), _mm256_permute2x128_si256::<0x31>(lo, hi));
            }
        }
    }
    /// Both rows' 32 absolute differences as bytes, interleaved pairwise and subtracted by
    /// `vpmaddubsw` with weights `(1, -1)`: two `u16` vectors of deltas in two instructions.
    #[inline(always)]
    fn absdiff_delta32(a: u8, b: &[u8; 32], a0: u8, b0: &[u8; 32]) -> [U16x16; 2] {
        // SAFETY: AVX2 (module docs).
        unsafe {
            let (d, d0) = (absdiff32(a, b), absdiff32(a0, b0));
            let w = _mm256_set1_epi16(0xff01u16 as i16); // bytes 1, -1
            [
                U16x16(_mm256_maddubs_epi16(_mm256_unpacklo_epi8(d, d0), w)),
                U16x16(_mm256_maddubs_epi16(_mm256_unpackhi_epi8(d, d0), w)),
            ]
        }
    }
    #[inline(always)]
    fn enter<R>(f: impl FnOnce() -> R) -> R {
        /// # Safety
        ///
        /// The CPU must support AVX2.
        #[inline(never)]
        #[target_feature(enable = "avx2")]
        unsafe fn kernel<R>(f: impl FnOnce() -> R) -> R {
            f()
        }
        // SAFETY: AVX2 values, and so this instruction set's kernels, exist only where the
        // CPU has AVX2 (module docs).
        unsafe { kernel(f) }
    }
}

#[derive(Clone, Copy)]
pub(crate) struct U8x32(__m256i);
#[derive(Clone, Copy)]
pub(crate) struct U16x16(pub(crate) __m256i);
#[derive(Clone, Copy)]
pub(crate) struct U32x8(__m256i);

/// What the three vectors share; `$cmp_max` gives `ge` as "`max(a, b) == a`" (AVX2 has no
/// unsigned compare).
macro_rules! lanes {
    ($t:ident, $e:ty, $n:literal, $set1:ident, $add:ident, $sub:ident, $min:ident,
     $max:ident, $eq:ident, $mask:expr, $per_lane:literal) => {
        impl Lanes for $t {
            type E = $e;
            const N: usize = $n;
            #[inline(always)]
            unsafe fn load(p: *const $e) -> Self {
                // SAFETY: the caller's contract (AVX2, `N` readable lanes); unaligned.
                $t(unsafe { _mm256_loadu_si256(p.cast()) })
            }
            #[inline(always)]
            unsafe fn store(self, p: *mut $e) {
                // SAFETY: the caller's contract (AVX2, `N` writable lanes); unaligned.
                unsafe { _mm256_storeu_si256(p.cast(), self.0) }
            }
            #[inline(always)]
            fn splat(v: $e) -> Self {
                // SAFETY: AVX2 (module docs), as in every method below.
                $t(unsafe { $set1(v as _) })
            }
            #[inline(always)]
            fn iota() -> Self {
                let lanes: [$e; $n] = std::array::from_fn(|i| i as $e);
                // SAFETY: `lanes` holds `N` lanes.
                unsafe { Self::load(lanes.as_ptr()) }
            }
            #[inline(always)]
            fn add(self, o: Self) -> Self {
                $t(unsafe { $add(self.0, o.0) })
            }
            #[inline(always)]
            fn sub(self, o: Self) -> Self {
                $t(unsafe { $sub(self.0, o.0) })
            }
            #[inline(always)]
            fn min(self, o: Self) -> Self {
                $t(unsafe { $min(self.0, o.0) })
            }
            #[inline(always)]
            fn max(self, o: Self) -> Self {
                $t(unsafe { $max(self.0, o.0) })
            }
            #[inline(always)]
            fn ge(self, o: Self) -> Self {
                $t(unsafe { $eq($max(self.0, o.0), self.0) })
            }
            #[inline(always)]
            fn select(mask: Self, yes: Self, no: Self) -> Self {
                $t(unsafe { _mm256_blendv_epi8(no.0, yes.0, mask.0) })
            }
            #[inline(always)]
            fn hmin(self) -> $e {
                self.reduce_min()
            }
            #[inline(always)]
            fn hmin_splat(self) -> Self {
                self.splat_min()
            }
            #[inline(always)]
            fn first_eq(self, m: Self) -> Option<usize> {
                // One mask bit per byte (`u8`, `u16`) or per `u32` lane.
                let bits = unsafe { $mask($eq(self.0, m.0)) } as u32;
                (bits != 0).then(|| bits.trailing_zeros() as usize / $per_lane)
            }
        }
    };
}

lanes!(
    U8x32,
    u8,
    32,
    _mm256_set1_epi8,
    _mm256_add_epi8,
    _mm256_sub_epi8,
    _mm256_min_epu8,
    _mm256_max_epu8,
    _mm256_cmpeq_epi8,
    _mm256_movemask_epi8,
    1
);
lanes!(
    U16x16,
    u16,
    16,
    _mm256_set1_epi16,
    _mm256_add_epi16,
    _mm256_sub_epi16,
    _mm256_min_epu16,
    _mm256_max_epu16,
    _mm256_cmpeq_epi16,
    _mm256_movemask_epi8,
    2
);
lanes!(
    U32x8,
    u32,
    8,
    _mm256_set1_epi32,
    _mm256_add_epi32,
    _mm256_sub_epi32,
    _mm256_min_epu32,
    _mm256_max_epu32,
    _mm256_cmpeq_epi32,
    movemask_u32,
    1
);

/// The two 128-bit halves' minimum, in `u16` lanes.
#[inline(always)]
fn halves_u16(v: __m256i) -> __m128i {
    // SAFETY: AVX2 (module docs).
    unsafe { _mm_min_epu16(_mm256_castsi256_si128(v), _mm256_extracti128_si256(v, 1)) }
}

/// The minimum of 32 bytes in the low `u16` lane of a 128-bit vector: the halves, then
/// byte pairs folded into words, then `phminposuw`.
#[inline(always)]
fn min_u8(v: __m256i) -> __m128i {
    // SAFETY: AVX2 (module docs).
    unsafe {
        let m = _mm_min_epu8(_mm256_castsi256_si128(v), _mm256_extracti128_si256(v, 1));
        let m = _mm_min_epu8(m, _mm_srli_epi16(m, 8));
        _mm_minpos_epu16(_mm_and_si128(m, _mm_set1_epi16(0xff)))
    }
}

impl U8x32 {
    #[inline(always)]
    fn splat_min(self) -> Self {
        // SAFETY: AVX2 (module docs).
        U8x32(unsafe { _mm256_broadcastb_epi8(min_u8(self.0)) })
    }
    #[inline(always)]
    fn reduce_min(self) -> u8 {
        // SAFETY: AVX2 (module docs).
        unsafe { _mm_extract_epi16(min_u8(self.0), 0) as u8 }
    }
}

impl U16x16 {
    #[inline(always)]
    fn splat_min(self) -> Self {
        // SAFETY: AVX2 (module docs).
        U16x16(unsafe { _mm256_broadcastw_epi16(_mm_minpos_epu16(halves_u16(self.0))) })
    }
    #[inline(always)]
    fn reduce_min(self) -> u16 {
        // SAFETY: AVX2 (module docs).
        unsafe { _mm_extract_epi16(_mm_minpos_epu16(halves_u16(self.0)), 0) as u16 }
    }
}

/// One mask bit per `u32` lane.
///
/// # Safety
///
/// AVX2 (module docs).
#[inline(always)]
unsafe fn movemask_u32(v: __m256i) -> i32 {
    // SAFETY: the caller's contract.
    unsafe { _mm256_movemask_ps(_mm256_castsi256_ps(v)) }
}

impl U32x8 {
    /// The minimum in every lane: the halves swapped, then pairs, then neighbours.
    #[inline(always)]
    fn splat_min(self) -> Self {
        // SAFETY: AVX2 (module docs).
        unsafe {
            let m = _mm256_min_epu32(self.0, _mm256_permute2x128_si256::<1>(self.0, self.0));
            let m = _mm256_min_epu32(m, _mm256_shuffle_epi32::<0b01_00_11_10>(m));
            U32x8(_mm256_min_epu32(
                m,
                _mm256_shuffle_epi32::<0b10_11_00_01>(m),
            ))
        }
    }
    #[inline(always)]
    fn reduce_min(self) -> u32 {
        // SAFETY: AVX2 (module docs).
        unsafe { _mm256_cvtsi256_si32(self.splat_min().0) as u32 }
    }
}

impl Dwords for U32x8 {
    #[inline(always)]
    unsafe fn load_words(p: *const u16) -> Self {
        // SAFETY: the caller's contract (AVX2, 8 readable `u16`); unaligned.
        U32x8(unsafe { _mm256_cvtepu16_epi32(_mm_loadu_si128(p.cast())) })
    }
}

impl Bytes for U8x32 {
    type Wide = U16x16;
    #[inline(always)]
    fn adds(self, o: Self) -> Self {
        // SAFETY: AVX2 (module docs), as below.
        U8x32(unsafe { _mm256_adds_epu8(self.0, o.0) })
    }
    #[inline(always)]
    fn below(self, lower: Self) -> Self {
        // `[lower.high, self.low]`, then each byte from 15 bytes up that pair.
        U8x32(unsafe {
            _mm256_alignr_epi8::<15>(self.0, _mm256_permute2x128_si256::<0x03>(self.0, lower.0))
        })
    }
    #[inline(always)]
    fn above(self, upper: Self) -> Self {
        // `[self.high, upper.low]`, then each byte from 1 byte down that pair.
        U8x32(unsafe {
            _mm256_alignr_epi8::<1>(_mm256_permute2x128_si256::<0x21>(self.0, upper.0), self.0)
        })
    }
    #[inline(always)]
    fn widening_add(self, o: Self) -> (U16x16, U16x16) {
        // Bytes interleaved in each half, pairs summed, the halves put back in lane order.
        unsafe {
            let ones = _mm256_set1_epi8(1);
            let lo = _mm256_maddubs_epi16(_mm256_unpacklo_epi8(self.0, o.0), ones);
            let hi = _mm256_maddubs_epi16(_mm256_unpackhi_epi8(self.0, o.0), ones);
            (
                U16x16(_mm256_permute2x128_si256::<0x20>(lo, hi)),
                U16x16(_mm256_permute2x128_si256::<0x31>(lo, hi)),
            )
        }
    }
}

impl Words for U16x16 {
    #[inline(always)]
    unsafe fn load_bytes(p: *const u8) -> Self {
        // SAFETY: the caller's contract (AVX2, 16 readable bytes); unaligned.
        U16x16(unsafe { _mm256_cvtepu8_epi16(_mm_loadu_si128(p.cast())) })
    }
    #[inline(always)]
    fn shl<const S: i32>(self) -> Self {
        // SAFETY: AVX2 (module docs), as below.
        U16x16(unsafe { _mm256_slli_epi16::<S>(self.0) })
    }
    #[inline(always)]
    fn shl_by(self, n: u32) -> Self {
        U16x16(unsafe { _mm256_sll_epi16(self.0, _mm_cvtsi32_si128(n as i32)) })
    }
    #[inline(always)]
    fn or(self, o: Self) -> Self {
        U16x16(unsafe { _mm256_or_si256(self.0, o.0) })
    }
    #[inline(always)]
    fn mulhi(self, o: Self) -> Self {
        U16x16(unsafe { _mm256_mulhi_epu16(self.0, o.0) })
    }
    #[inline(always)]
    unsafe fn store_bytes(self, p: *mut u8) {
        // Bytes 0..8 and 8..16 of the pack's two halves, brought together.
        // SAFETY: the caller's contract (AVX2, 16 writable bytes); unaligned.
        unsafe {
            let b = _mm256_permute4x64_epi64::<0b00_00_10_00>(_mm256_packus_epi16(self.0, self.0));
            _mm_storeu_si128(p.cast(), _mm256_castsi256_si128(b))
        }
    }
}

/// Each byte's popcount: a nibble lookup (`vpshufb`) for the low and the high four bits.
#[inline(always)]
fn byte_counts(x: __m256i) -> __m256i {
    // SAFETY: AVX2 (module docs).
    unsafe {
        let lut = _mm256_setr_epi8(
            0, 1, 1, 2, 1, 2, 2, 3, 1, 2, 2, 3, 2, 3, 3, 4, 0, 1, 1, 2, 1, 2, 2, 3, 1, 2, 2, 3, 2,
            3, 3, 4,
        );
        let low = _mm256_set1_epi8(0x0f);
        let lo = _mm256_shuffle_epi8(lut, _mm256_and_si256(x, low));
        let hi = _mm256_shuffle_epi8(lut, _mm256_and_si256(_mm256_srli_epi16::<4>(x), low));
        _mm256_add_epi8(lo, hi)
    }
}

// The helpers below are functions, not closures: a closure inside an `#[inline(always)]`
// method is compiled without AVX2, and its intrinsics would then be calls.

/// The popcounts of `a ^ b[i]` for 4 64-bit codes, each in its 64-bit lane (`vpsadbw`).
#[inline(always)]
fn count4_u64(av: __m256i, b: &[u64]) -> __m256i {
    assert!(b.len() >= 4);
    // SAFETY: AVX2 (module docs); `b` holds 4 codes, 32 readable bytes, the load unaligned.
    unsafe {
        let x = _mm256_xor_si256(av, _mm256_loadu_si256(b.as_ptr().cast()));
        _mm256_sad_epu8(byte_counts(x), _mm256_setzero_si256())
    }
}

/// The popcounts of `a ^ b[i]` for 8 codes of 32 bits, each in its 32-bit lane.
#[inline(always)]
fn count8_u32(av: __m256i, b: &[u32]) -> __m256i {
    assert!(b.len() >= 8);
    // SAFETY: AVX2 (module docs); `b` holds 8 codes, 32 readable bytes, the load unaligned.
    unsafe {
        let x = _mm256_xor_si256(av, _mm256_loadu_si256(b.as_ptr().cast()));
        let pairs = _mm256_maddubs_epi16(byte_counts(x), _mm256_set1_epi8(1));
        _mm256_madd_epi16(pairs, _mm256_set1_epi16(1))
    }
}

/// `|a - b[i]|` for 32 bytes, quadwords reordered 0, 2, 1, 3 (so that the byte unpacks of
/// [`Isa::absdiff_delta32`] give lanes 0..16 and 16..32).
#[inline(always)]
fn absdiff32(a: u8, b: &[u8; 32]) -> __m256i {
    // SAFETY: AVX2 (module docs); `b` is 32 readable bytes, the load unaligned.
    unsafe {
        let av = _mm256_set1_epi8(a as i8);
        let bv = _mm256_loadu_si256(b.as_ptr().cast());
        let d = _mm256_sub_epi8(_mm256_max_epu8(av, bv), _mm256_min_epu8(av, bv));
        _mm256_permute4x64_epi64::<0b11_01_10_00>(d)
    }
}

/// Four byte planes as 32-bit quads, within each 128-bit half: pixels 0..4 | 16..20, 4..8 |
/// 20..24, 8..12 | 24..28, 12..16 | 28..32.
#[inline(always)]
fn quads(p0: __m256i, p1: __m256i, p2: __m256i, p3: __m256i) -> [__m256i; 4] {
    // SAFETY: AVX2 (module docs).
    unsafe {
        let (a_lo, a_hi) = (_mm256_unpacklo_epi8(p0, p1), _mm256_unpackhi_epi8(p0, p1));
        let (b_lo, b_hi) = (_mm256_unpacklo_epi8(p2, p3), _mm256_unpackhi_epi8(p2, p3));
        [
            _mm256_unpacklo_epi16(a_lo, b_lo),
            _mm256_unpackhi_epi16(a_lo, b_lo),
            _mm256_unpacklo_epi16(a_hi, b_hi),
            _mm256_unpackhi_epi16(a_hi, b_hi),
        ]
    }
}
