//! The winner of a cost curve: the lanes curves are summed in (`u16` or `u32`) and their
//! first minimum, portable and with AVX2.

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

/// [`argmin`] of a `u16` curve with AVX2: a vertical minimum over whole vectors, the
/// horizontal one with `phminposuw`, then the first equal lane by compare and move-mask.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
pub(crate) fn argmin_u16_avx2(curve: &[u16]) -> Option<(u16, usize)> {
    use std::arch::x86_64::*;
    let (chunks, tail) = curve.as_chunks::<16>();
    if chunks.is_empty() {
        return argmin(curve);
    }
    let load = |c: &[u16; 16]| {
        // SAFETY: `c` is 16 `u16`s, 32 readable bytes; the load is unaligned.
        unsafe { _mm256_loadu_si256(c.as_ptr().cast()) }
    };
    let mut mv = _mm256_set1_epi16(-1);
    for c in chunks {
        mv = _mm256_min_epu16(mv, load(c));
    }
    let half = _mm_min_epu16(
        _mm256_castsi256_si128(mv),
        _mm256_extracti128_si256::<1>(mv),
    );
    let m = tail.iter().fold(
        _mm_extract_epi16::<0>(_mm_minpos_epu16(half)) as u16,
        |a, &t| a.min(t),
    );
    let mb = _mm256_set1_epi16(m as i16);
    for (j, c) in chunks.iter().enumerate() {
        let bits = _mm256_movemask_epi8(_mm256_cmpeq_epi16(load(c), mb)) as u32;
        if bits != 0 {
            return Some((m, j * 16 + bits.trailing_zeros() as usize / 2));
        }
    }
    Some((m, chunks.len() * 16 + tail.iter().position(|&v| v == m)?))
}

/// The first minimum of a `u16` curve, by the AVX2 kernel with `AVX` (only inside AVX2
/// code).
#[inline(always)]
pub(crate) fn argmin_u16<const AVX: bool>(curve: &[u16]) -> Option<(u16, usize)> {
    #[cfg(target_arch = "x86_64")]
    if AVX {
        // SAFETY: `AVX` is set only in AVX2 code, run only on AVX2 CPUs.
        return unsafe { argmin_u16_avx2(curve) };
    }
    argmin(curve)
}
