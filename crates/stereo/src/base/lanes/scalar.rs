//! The portable vectors: arrays the compiler vectorises for the target where it can. They
//! define what every other instruction set computes, lane by lane.

use super::{Bytes, Dwords, Isa, Lanes, Words};
use std::array::from_fn;

/// The portable instruction set.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Scalar;

impl Isa for Scalar {
    type U8 = V<u8, 32>;
    type U16 = V<u16, 16>;
    type U32 = V<u32, 8>;
    type Cost16 = V<u16, 16>;
    #[inline(always)]
    fn add_costs(acc: Self::U16, c: Self::Cost16) -> Self::U16 {
        acc.add(c)
    }
    #[inline(always)]
    fn sub_costs(acc: Self::U16, c: Self::Cost16) -> Self::U16 {
        acc.sub(c)
    }
    #[inline(always)]
    fn widen_costs(c: Self::Cost16) -> Self::U16 {
        c
    }
    #[inline(always)]
    fn delta_costs(a: Self::Cost16, s: Self::Cost16) -> Self::U16 {
        a.sub(s)
    }
    #[inline(always)]
    fn absdiff16(a: u8, b: &[u8; 16]) -> Self::Cost16 {
        V(b.map(|b| a.abs_diff(b) as u16))
    }
    #[inline(always)]
    fn hamming16(a: u64, b: &[u64; 16]) -> Self::Cost16 {
        V(b.map(|b| (a ^ b).count_ones() as u16))
    }
    #[inline(always)]
    fn hamming16_32(a: u32, b: &[u32; 16]) -> Self::Cost16 {
        V(b.map(|b| (a ^ b).count_ones() as u16))
    }
    #[inline(always)]
    unsafe fn planes_to_u32(p: [Self::U8; 4], out: *mut u32) {
        let codes: [u32; 32] = from_fn(|i| u32::from_le_bytes(p.map(|p| p.0[i])));
        // SAFETY: the caller's contract; `write_unaligned` needs no alignment.
        unsafe { out.cast::<[u32; 32]>().write_unaligned(codes) }
    }
    #[inline(always)]
    unsafe fn planes_to_u64(p: [Self::U8; 8], out: *mut u64) {
        let codes: [u64; 32] = from_fn(|i| u64::from_le_bytes(p.map(|p| p.0[i])));
        // SAFETY: the caller's contract; `write_unaligned` needs no alignment.
        unsafe { out.cast::<[u64; 32]>().write_unaligned(codes) }
    }
}

/// `N` lanes of `E`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct V<E, const N: usize>(pub(crate) [E; N]);

impl<E: Copy, const N: usize> V<E, N> {
    #[inline(always)]
    fn map2(self, o: Self, f: impl Fn(E, E) -> E) -> Self {
        V(from_fn(|i| f(self.0[i], o.0[i])))
    }
}

macro_rules! lanes {
    ($e:ty, $n:literal) => {
        impl Lanes for V<$e, $n> {
            type E = $e;
            const N: usize = $n;
            #[inline(always)]
            unsafe fn load(p: *const $e) -> Self {
                // SAFETY: the caller's contract; `read_unaligned` needs no alignment.
                V(unsafe { p.cast::<[$e; $n]>().read_unaligned() })
            }
            #[inline(always)]
            unsafe fn store(self, p: *mut $e) {
                // SAFETY: the caller's contract; `write_unaligned` needs no alignment.
                unsafe { p.cast::<[$e; $n]>().write_unaligned(self.0) }
            }
            #[inline(always)]
            fn splat(v: $e) -> Self {
                V([v; $n])
            }
            #[inline(always)]
            fn iota() -> Self {
                V(from_fn(|i| i as $e))
            }
            #[inline(always)]
            fn add(self, o: Self) -> Self {
                self.map2(o, <$e>::wrapping_add)
            }
            #[inline(always)]
            fn sub(self, o: Self) -> Self {
                self.map2(o, <$e>::wrapping_sub)
            }
            #[inline(always)]
            fn min(self, o: Self) -> Self {
                self.map2(o, Ord::min)
            }
            #[inline(always)]
            fn max(self, o: Self) -> Self {
                self.map2(o, Ord::max)
            }
            #[inline(always)]
            fn ge(self, o: Self) -> Self {
                self.map2(o, |a, b| if a >= b { <$e>::MAX } else { 0 })
            }
            #[inline(always)]
            fn select(mask: Self, yes: Self, no: Self) -> Self {
                V(from_fn(|i| (mask.0[i] & yes.0[i]) | (!mask.0[i] & no.0[i])))
            }
            #[inline(always)]
            fn hmin(self) -> $e {
                self.0.into_iter().fold(<$e>::MAX, Ord::min)
            }
            #[inline(always)]
            fn hmin_splat(self) -> Self {
                Self::splat(self.hmin())
            }
            #[inline(always)]
            fn first_eq(self, m: Self) -> Option<usize> {
                (0..$n).find(|&i| self.0[i] == m.0[i])
            }
        }
    };
}

lanes!(u8, 32);
lanes!(u16, 16);
lanes!(u32, 8);

impl Bytes for V<u8, 32> {
    type Wide = V<u16, 16>;
    #[inline(always)]
    fn adds(self, o: Self) -> Self {
        self.map2(o, u8::saturating_add)
    }
    #[inline(always)]
    fn below(self, lower: Self) -> Self {
        V(from_fn(
            |i| if i == 0 { lower.0[31] } else { self.0[i - 1] },
        ))
    }
    #[inline(always)]
    fn above(self, upper: Self) -> Self {
        V(from_fn(
            |i| if i == 31 { upper.0[0] } else { self.0[i + 1] },
        ))
    }
    #[inline(always)]
    fn widening_add(self, o: Self) -> (V<u16, 16>, V<u16, 16>) {
        let sum = |i: usize| self.0[i] as u16 + o.0[i] as u16;
        (V(from_fn(sum)), V(from_fn(|i| sum(i + 16))))
    }
}

impl Words for V<u16, 16> {
    #[inline(always)]
    unsafe fn load_bytes(p: *const u8) -> Self {
        // SAFETY: the caller's contract; `read_unaligned` needs no alignment.
        let b = unsafe { p.cast::<[u8; 16]>().read_unaligned() };
        V(b.map(u16::from))
    }
    #[inline(always)]
    fn shl<const S: i32>(self) -> Self {
        V(self.0.map(|v| v << S))
    }
    #[inline(always)]
    fn shl_by(self, n: u32) -> Self {
        V(self.0.map(|v| v << n))
    }
    #[inline(always)]
    fn or(self, o: Self) -> Self {
        self.map2(o, |a, b| a | b)
    }
    #[inline(always)]
    fn mulhi(self, o: Self) -> Self {
        self.map2(o, |a, b| ((a as u32 * b as u32) >> 16) as u16)
    }
    #[inline(always)]
    unsafe fn store_bytes(self, p: *mut u8) {
        // SAFETY: the caller's contract; `write_unaligned` needs no alignment.
        unsafe {
            p.cast::<[u8; 16]>()
                .write_unaligned(self.0.map(|v| v as u8))
        }
    }
}

impl Dwords for V<u32, 8> {
    #[inline(always)]
    unsafe fn load_words(p: *const u16) -> Self {
        // SAFETY: the caller's contract; `read_unaligned` needs no alignment.
        let w = unsafe { p.cast::<[u16; 8]>().read_unaligned() };
        V(w.map(u32::from))
    }
}
