//! The winner of a cost curve: the lanes curves are summed in (`u16` or `u32`) and their
//! first minimum, portable and on the lanes (AVX2, NEON).

#[cfg(target_arch = "x86_64")]
use crate::base::lanes::avx2::Avx2;
#[cfg(target_arch = "aarch64")]
use crate::base::lanes::neon::Neon;
#[cfg(any(target_arch = "x86_64", target_arch = "aarch64"))]
use crate::base::lanes::{Isa, Lanes};

/// An accumulator lane of the window-cost kernels: `u16` where the window's largest cost
/// fits (16 lanes per AVX2 operation), else `u32`. Sums wrap, so that an exact result is
/// exact whatever the order of the additions and subtractions that lead to it: a running
/// sum only needs its final value to fit.
pub(crate) trait Lane:
    Copy + Ord + Default + Send + Sync + std::fmt::Debug + 'static
{
    /// The largest value (an argmin's starting point).
    const MAX: Self;
    /// `c` truncated to the lane (exact where the caller's bound holds).
    fn of(c: u32) -> Self;
    /// A column-sum lane widened.
    fn of16(c: u16) -> Self;
    /// The value as `u32`.
    fn get(self) -> u32;
    fn wadd(self, o: Self) -> Self;
    fn wsub(self, o: Self) -> Self;
    /// The slice as `u16` lanes, if these are.
    #[cfg(any(target_arch = "x86_64", target_arch = "aarch64"))]
    fn as_u16(s: &mut [Self]) -> Option<&mut [u16]>;
    /// [`argmin`] with AVX2 where this lane has a kernel for it.
    ///
    /// # Safety
    /// The CPU must support AVX2.
    #[cfg(target_arch = "x86_64")]
    unsafe fn argmin_avx2(curve: &[Self]) -> Option<(Self, usize)> {
        argmin(curve)
    }
}

impl Lane for u16 {
    const MAX: Self = u16::MAX;
    #[cfg(any(target_arch = "x86_64", target_arch = "aarch64"))]
    fn as_u16(s: &mut [Self]) -> Option<&mut [u16]> {
        Some(s)
    }
    #[inline(always)]
    fn of(c: u32) -> Self {
        c as u16
    }
    #[inline(always)]
    fn of16(c: u16) -> Self {
        c
    }
    #[inline(always)]
    fn get(self) -> u32 {
        self as u32
    }
    #[inline(always)]
    fn wadd(self, o: Self) -> Self {
        self.wrapping_add(o)
    }
    #[inline(always)]
    fn wsub(self, o: Self) -> Self {
        self.wrapping_sub(o)
    }
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    #[inline]
    unsafe fn argmin_avx2(curve: &[u16]) -> Option<(u16, usize)> {
        argmin_u16_avx2(curve)
    }
}

impl Lane for u32 {
    const MAX: Self = u32::MAX;
    #[cfg(any(target_arch = "x86_64", target_arch = "aarch64"))]
    fn as_u16(_: &mut [Self]) -> Option<&mut [u16]> {
        None
    }
    #[inline(always)]
    fn of(c: u32) -> Self {
        c
    }
    #[inline(always)]
    fn of16(c: u16) -> Self {
        c as u32
    }
    #[inline(always)]
    fn get(self) -> u32 {
        self
    }
    #[inline(always)]
    fn wadd(self, o: Self) -> Self {
        self.wrapping_add(o)
    }
    #[inline(always)]
    fn wsub(self, o: Self) -> Self {
        self.wrapping_sub(o)
    }
}

/// The smallest value and its first index, in two vectorisable passes: a lane-wise minimum
/// over fixed chunks, then a chunked search for the first lane equal to it.
#[inline(always)]
pub(crate) fn argmin<T: Lane>(curve: &[T]) -> Option<(T, usize)> {
    const L: usize = 16;
    let (chunks, tail) = curve.as_chunks::<L>();
    let mut lanes = [T::MAX; L];
    for c in chunks {
        for i in 0..L {
            lanes[i] = lanes[i].min(c[i]);
        }
    }
    let m = tail.iter().copied().fold(lanes.into_iter().min()?, T::min);
    if curve.is_empty() {
        return None;
    }
    for (j, c) in chunks.iter().enumerate() {
        // A bit mask of the lanes equal to the minimum (compare and move-mask).
        let mut bits = 0u32;
        for (i, &v) in c.iter().enumerate() {
            bits |= ((v == m) as u32) << i;
        }
        if bits != 0 {
            return Some((m, j * L + bits.trailing_zeros() as usize));
        }
    }
    Some((m, chunks.len() * L + tail.iter().position(|&v| v == m)?))
}

/// [`argmin`] of a `u16` curve on `V`'s lanes: a vertical minimum over whole vectors, the
/// horizontal one ([`Lanes::hmin`]: `phminposuw` on AVX2, `vminvq` on NEON), then the first
/// equal lane ([`Lanes::first_eq`]).
#[cfg(any(target_arch = "x86_64", target_arch = "aarch64"))]
#[inline(always)]
fn argmin_lanes<V: Lanes<E = u16>>(curve: &[u16]) -> Option<(u16, usize)> {
    const L: usize = 16;
    assert_eq!(V::N, L);
    let (chunks, tail) = curve.as_chunks::<L>();
    if chunks.is_empty() {
        return argmin(curve);
    }
    let mut mv = V::splat(u16::MAX);
    for c in chunks {
        // SAFETY: `c` is `N` lanes.
        mv = mv.min(unsafe { V::load(c.as_ptr()) });
    }
    let m = tail.iter().fold(mv.hmin(), |a, &t| a.min(t));
    let mb = V::splat(m);
    for (j, c) in chunks.iter().enumerate() {
        // SAFETY: `c` is `N` lanes.
        if let Some(i) = unsafe { V::load(c.as_ptr()) }.first_eq(mb) {
            return Some((m, j * L + i));
        }
    }
    Some((m, chunks.len() * L + tail.iter().position(|&v| v == m)?))
}

/// [`argmin_lanes`] on AVX2, compiled for AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
pub(crate) fn argmin_u16_avx2(curve: &[u16]) -> Option<(u16, usize)> {
    argmin_lanes::<<Avx2 as Isa>::U16>(curve)
}

/// The first minimum of a `u16` curve: by the AVX2 kernel with `AVX` (only inside AVX2
/// code), by the NEON one with `neon` (aarch64 only), else the portable one.
#[inline(always)]
pub(crate) fn argmin_u16<const AVX: bool>(curve: &[u16], neon: bool) -> Option<(u16, usize)> {
    #[cfg(target_arch = "x86_64")]
    if AVX {
        // SAFETY: `AVX` is set only in AVX2 code, run only on AVX2 CPUs.
        return unsafe { argmin_u16_avx2(curve) };
    }
    #[cfg(target_arch = "aarch64")]
    if neon {
        return argmin_lanes::<<Neon as Isa>::U16>(curve);
    }
    let _ = neon;
    argmin(curve)
}
