//! The NEON vectors: each the width of one AVX2 register, held as two 128-bit registers.
//! NEON is part of the aarch64 baseline, so they need no run-time detection.

use super::{Bytes, Dwords, Isa, Lanes, Words};
use std::arch::aarch64::*;

/// NEON (aarch64).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Neon;

impl Isa for Neon {
    type U8 = U8x32;
    type U16 = U16x16;
    type U32 = U32x8;
    type Cost16 = Costs16;
    #[inline(always)]
    fn add_costs(acc: U16x16, c: Costs16) -> U16x16 {
        // SAFETY: NEON is part of the aarch64 baseline, as in every method below.
        unsafe { U16x16(vaddw_u8(acc.0, vget_low_u8(c.0)), vaddw_high_u8(acc.1, c.0)) }
    }
    #[inline(always)]
    fn sub_costs(acc: U16x16, c: Costs16) -> U16x16 {
        unsafe { U16x16(vsubw_u8(acc.0, vget_low_u8(c.0)), vsubw_high_u8(acc.1, c.0)) }
    }
    #[inline(always)]
    fn widen_costs(c: Costs16) -> U16x16 {
        unsafe { U16x16(vmovl_u8(vget_low_u8(c.0)), vmovl_high_u8(c.0)) }
    }
    #[inline(always)]
    fn delta_costs(a: Costs16, s: Costs16) -> U16x16 {
        unsafe {
            U16x16(
                vsubl_u8(vget_low_u8(a.0), vget_low_u8(s.0)),
                vsubl_high_u8(a.0, s.0),
            )
        }
    }
    #[inline(always)]
    fn absdiff16(a: u8, b: &[u8; 16]) -> Costs16 {
        // SAFETY: `b` is 16 readable bytes; the load is unaligned.
        unsafe { Costs16(vabdq_u8(vdupq_n_u8(a), vld1q_u8(b.as_ptr()))) }
    }
    /// `vcntq_u8` of the XORed codes, 8 vectors of 2 codes, folded.
    #[inline(always)]
    fn hamming16(a: u64, b: &[u64; 16]) -> Costs16 {
        unsafe {
            let av = vdupq_n_u64(a);
            let mut c = [vdupq_n_u8(0); 8];
            for (i, c) in c.iter_mut().enumerate() {
                // SAFETY: `2 * i + 2 <= 16`: two codes, 16 readable bytes; unaligned.
                let x = veorq_u64(av, vld1q_u64(b[2 * i..].as_ptr()));
                *c = vcntq_u8(vreinterpretq_u8_u64(x));
            }
            Costs16(fold_counts(c, 8))
        }
    }
    /// `vcntq_u8` of the XORed codes, 4 vectors of 4 codes, folded.
    #[inline(always)]
    fn hamming16_32(a: u32, b: &[u32; 16]) -> Costs16 {
        unsafe {
            let av = vdupq_n_u32(a);
            let mut c = [vdupq_n_u8(0); 8];
            for (i, c) in c.iter_mut().take(4).enumerate() {
                // SAFETY: `4 * i + 4 <= 16`: four codes, 16 readable bytes; unaligned.
                let x = veorq_u32(av, vld1q_u32(b[4 * i..].as_ptr()));
                *c = vcntq_u8(vreinterpretq_u8_u32(x));
            }
            Costs16(fold_counts(c, 4))
        }
    }
    /// `vst4q_u8`: each half's four planes interleaved byte by byte.
    #[inline(always)]
    unsafe fn planes_to_u32(p: [U8x32; 4], out: *mut u32) {
        // SAFETY: the caller's contract (32 writable codes, 128 bytes); unaligned.
        unsafe {
            vst4q_u8(out.cast(), uint8x16x4_t(p[0].0, p[1].0, p[2].0, p[3].0));
            vst4q_u8(
                out.add(16).cast(),
                uint8x16x4_t(p[0].1, p[1].1, p[2].1, p[3].1),
            );
        }
    }
    /// Plane pairs zipped into `u16` lanes (`vzip1q_u8`, `vzip2q_u8`), then `vst4q_u16`
    /// interleaves the four pairs word by word.
    #[inline(always)]
    unsafe fn planes_to_u64(p: [U8x32; 8], out: *mut u64) {
        // SAFETY: the caller's contract (32 writable codes, 256 bytes); unaligned.
        unsafe {
            let halves = [
                [
                    p[0].0, p[1].0, p[2].0, p[3].0, p[4].0, p[5].0, p[6].0, p[7].0,
                ],
                [
                    p[0].1, p[1].1, p[2].1, p[3].1, p[4].1, p[5].1, p[6].1, p[7].1,
                ],
            ];
            for (h, q) in halves.iter().enumerate() {
                let pair = |a: uint8x16_t, b: uint8x16_t, hi: bool| {
                    vreinterpretq_u16_u8(if hi { vzip2q_u8(a, b) } else { vzip1q_u8(a, b) })
                };
                for (k, hi) in [false, true].into_iter().enumerate() {
                    let words = uint16x8x4_t(
                        pair(q[0], q[1], hi),
                        pair(q[2], q[3], hi),
                        pair(q[4], q[5], hi),
                        pair(q[6], q[7], hi),
                    );
                    vst4q_u16(out.add(16 * h + 8 * k).cast(), words);
                }
            }
        }
    }
}

/// 16 per-pixel costs as bytes.
#[derive(Clone, Copy)]
pub(crate) struct Costs16(pub(crate) uint8x16_t);

/// 16 census counts from the `vcntq_u8` byte counts in `c[..n]` (the codes in order, `16 /
/// n` of them per vector, `n` a power of two): pairwise byte additions (`vpaddq_u8`) until
/// each code's count is one byte, the 16 counts in order. Counts of at most 64 fit.
#[inline(always)]
fn fold_counts(mut c: [uint8x16_t; 8], mut n: usize) -> uint8x16_t {
    while n > 1 {
        for i in 0..n / 2 {
            // SAFETY: NEON is part of the aarch64 baseline.
            c[i] = unsafe { vpaddq_u8(c[2 * i], c[2 * i + 1]) };
        }
        n /= 2;
    }
    c[0]
}

#[derive(Clone, Copy)]
pub(crate) struct U8x32(uint8x16_t, uint8x16_t);
#[derive(Clone, Copy)]
pub(crate) struct U16x16(uint16x8_t, uint16x8_t);
#[derive(Clone, Copy)]
pub(crate) struct U32x8(uint32x4_t, uint32x4_t);

/// A byte compare's 16 lanes as a 64-bit mask, 4 bits a lane (`vshrn` by 4).
///
/// # Safety
///
/// None beyond NEON, part of the aarch64 baseline.
#[inline(always)]
unsafe fn bits_u8(v: uint8x16_t) -> u64 {
    // SAFETY: NEON is part of the aarch64 baseline.
    unsafe {
        vget_lane_u64::<0>(vreinterpret_u64_u8(vshrn_n_u16::<4>(vreinterpretq_u16_u8(
            v,
        ))))
    }
}

/// A `u16` compare's 8 lanes as a 64-bit mask, 8 bits a lane.
///
/// # Safety
///
/// None beyond NEON, part of the aarch64 baseline.
#[inline(always)]
unsafe fn bits_u16(v: uint16x8_t) -> u64 {
    // SAFETY: NEON is part of the aarch64 baseline.
    unsafe { vget_lane_u64::<0>(vreinterpret_u64_u8(vmovn_u16(v))) }
}

/// A `u32` compare's 4 lanes as a 64-bit mask, 16 bits a lane.
///
/// # Safety
///
/// None beyond NEON, part of the aarch64 baseline.
#[inline(always)]
unsafe fn bits_u32(v: uint32x4_t) -> u64 {
    // SAFETY: NEON is part of the aarch64 baseline.
    unsafe { vget_lane_u64::<0>(vreinterpret_u64_u16(vmovn_u32(v))) }
}

/// What the three vectors share, each operation on both registers.
macro_rules! lanes {
    ($t:ident, $e:ty, $n:literal, $half:literal, $ld:ident, $st:ident, $dup:ident,
     $add:ident, $sub:ident, $min:ident, $max:ident, $ge:ident, $bsl:ident, $minv:ident,
     $eq:ident, $bits:ident) => {
        impl Lanes for $t {
            type E = $e;
            const N: usize = $n;
            #[inline(always)]
            unsafe fn load(p: *const $e) -> Self {
                // SAFETY: the caller's contract (`N` readable lanes); unaligned.
                unsafe { $t($ld(p), $ld(p.add($half))) }
            }
            #[inline(always)]
            unsafe fn store(self, p: *mut $e) {
                // SAFETY: the caller's contract (`N` writable lanes); unaligned.
                unsafe {
                    $st(p, self.0);
                    $st(p.add($half), self.1);
                }
            }
            #[inline(always)]
            fn splat(v: $e) -> Self {
                // SAFETY: NEON is part of the aarch64 baseline, as in every method below.
                unsafe { $t($dup(v), $dup(v)) }
            }
            #[inline(always)]
            fn iota() -> Self {
                let lanes: [$e; $n] = std::array::from_fn(|i| i as $e);
                // SAFETY: `lanes` holds `N` lanes.
                unsafe { Self::load(lanes.as_ptr()) }
            }
            #[inline(always)]
            fn add(self, o: Self) -> Self {
                unsafe { $t($add(self.0, o.0), $add(self.1, o.1)) }
            }
            #[inline(always)]
            fn sub(self, o: Self) -> Self {
                unsafe { $t($sub(self.0, o.0), $sub(self.1, o.1)) }
            }
            #[inline(always)]
            fn min(self, o: Self) -> Self {
                unsafe { $t($min(self.0, o.0), $min(self.1, o.1)) }
            }
            #[inline(always)]
            fn max(self, o: Self) -> Self {
                unsafe { $t($max(self.0, o.0), $max(self.1, o.1)) }
            }
            #[inline(always)]
            fn ge(self, o: Self) -> Self {
                unsafe { $t($ge(self.0, o.0), $ge(self.1, o.1)) }
            }
            #[inline(always)]
            fn select(mask: Self, yes: Self, no: Self) -> Self {
                unsafe { $t($bsl(mask.0, yes.0, no.0), $bsl(mask.1, yes.1, no.1)) }
            }
            #[inline(always)]
            fn hmin(self) -> $e {
                unsafe { $minv($min(self.0, self.1)) }
            }
            #[inline(always)]
            fn hmin_splat(self) -> Self {
                Self::splat(self.hmin())
            }
            #[inline(always)]
            fn first_eq(self, m: Self) -> Option<usize> {
                // Each register's compare as a 64-bit mask, `128 / N` bits a lane.
                let per = 128 / $n;
                let (a, b) = unsafe { ($bits($eq(self.0, m.0)), $bits($eq(self.1, m.1))) };
                if a != 0 {
                    Some(a.trailing_zeros() as usize / per)
                } else if b != 0 {
                    Some($n / 2 + b.trailing_zeros() as usize / per)
                } else {
                    None
                }
            }
        }
    };
}

lanes!(
    U8x32, u8, 32, 16, vld1q_u8, vst1q_u8, vdupq_n_u8, vaddq_u8, vsubq_u8, vminq_u8, vmaxq_u8,
    vcgeq_u8, vbslq_u8, vminvq_u8, vceqq_u8, bits_u8
);
lanes!(
    U16x16,
    u16,
    16,
    8,
    vld1q_u16,
    vst1q_u16,
    vdupq_n_u16,
    vaddq_u16,
    vsubq_u16,
    vminq_u16,
    vmaxq_u16,
    vcgeq_u16,
    vbslq_u16,
    vminvq_u16,
    vceqq_u16,
    bits_u16
);
lanes!(
    U32x8,
    u32,
    8,
    4,
    vld1q_u32,
    vst1q_u32,
    vdupq_n_u32,
    vaddq_u32,
    vsubq_u32,
    vminq_u32,
    vmaxq_u32,
    vcgeq_u32,
    vbslq_u32,
    vminvq_u32,
    vceqq_u32,
    bits_u32
);

impl Bytes for U8x32 {
    type Wide = U16x16;
    #[inline(always)]
    fn adds(self, o: Self) -> Self {
        // SAFETY: NEON is part of the aarch64 baseline, as below.
        unsafe { U8x32(vqaddq_u8(self.0, o.0), vqaddq_u8(self.1, o.1)) }
    }
    #[inline(always)]
    fn below(self, lower: Self) -> Self {
        unsafe {
            U8x32(
                vextq_u8::<15>(lower.1, self.0),
                vextq_u8::<15>(self.0, self.1),
            )
        }
    }
    #[inline(always)]
    fn above(self, upper: Self) -> Self {
        unsafe {
            U8x32(
                vextq_u8::<1>(self.0, self.1),
                vextq_u8::<1>(self.1, upper.0),
            )
        }
    }
    #[inline(always)]
    fn widening_add(self, o: Self) -> (U16x16, U16x16) {
        unsafe {
            let half = |a: uint8x16_t, b: uint8x16_t| {
                U16x16(
                    vaddl_u8(vget_low_u8(a), vget_low_u8(b)),
                    vaddl_high_u8(a, b),
                )
            };
            (half(self.0, o.0), half(self.1, o.1))
        }
    }
}

impl Words for U16x16 {
    #[inline(always)]
    unsafe fn load_bytes(p: *const u8) -> Self {
        // SAFETY: the caller's contract (16 readable bytes); unaligned.
        let c = unsafe { vld1q_u8(p) };
        // SAFETY: NEON is part of the aarch64 baseline, as below.
        unsafe { U16x16(vmovl_u8(vget_low_u8(c)), vmovl_high_u8(c)) }
    }
    #[inline(always)]
    fn shl<const S: i32>(self) -> Self {
        unsafe { U16x16(vshlq_n_u16::<S>(self.0), vshlq_n_u16::<S>(self.1)) }
    }
    #[inline(always)]
    fn shl_by(self, n: u32) -> Self {
        unsafe {
            let s = vdupq_n_s16(n as i16);
            U16x16(vshlq_u16(self.0, s), vshlq_u16(self.1, s))
        }
    }
    #[inline(always)]
    fn or(self, o: Self) -> Self {
        unsafe { U16x16(vorrq_u16(self.0, o.0), vorrq_u16(self.1, o.1)) }
    }
    /// `vmull` of each half, the products' high halves taken by `vuzp2`.
    #[inline(always)]
    fn mulhi(self, o: Self) -> Self {
        unsafe {
            let hi = |a: uint16x8_t, b: uint16x8_t| {
                let lo = vreinterpretq_u16_u32(vmull_u16(vget_low_u16(a), vget_low_u16(b)));
                vuzp2q_u16(lo, vreinterpretq_u16_u32(vmull_high_u16(a, b)))
            };
            U16x16(hi(self.0, o.0), hi(self.1, o.1))
        }
    }
    #[inline(always)]
    unsafe fn store_bytes(self, p: *mut u8) {
        // SAFETY: the caller's contract (16 writable bytes); unaligned.
        unsafe { vst1q_u8(p, vcombine_u8(vmovn_u16(self.0), vmovn_u16(self.1))) }
    }
}

impl Dwords for U32x8 {
    #[inline(always)]
    unsafe fn load_words(p: *const u16) -> Self {
        // SAFETY: the caller's contract (8 readable `u16`); unaligned.
        let v = unsafe { vld1q_u16(p) };
        // SAFETY: NEON is part of the aarch64 baseline.
        unsafe { U32x8(vmovl_u16(vget_low_u16(v)), vmovl_high_u16(v)) }
    }
}
