//! Vectors of disparity lanes, one kernel source for every instruction set (the idea of
//! OpenCV's universal intrinsics and Google Highway, cut to what the matcher uses).
//!
//! A kernel is written once, generic over an [`Isa`], and instantiated for the portable
//! [`scalar::Scalar`], for AVX2 ([`avx2::Avx2`], x86-64, chosen at run time) and for NEON
//! ([`neon::Neon`], part of the aarch64 baseline). Every instruction set offers the same
//! logical widths, those of one AVX2 register: 32 `u8`, 16 `u16` and 8 `u32` lanes. NEON
//! holds each as two 128-bit registers and the portable one as an array, so a kernel's
//! chunks, padding and results do not depend on the instruction set, only its speed does.
//!
//! The operations are the handful the kernels need: load, store, broadcast, wrapping and
//! saturating arithmetic, minimum and maximum, a lane compare and select, the lanes'
//! indices, the horizontal minimum and the first lane equal to it, and for bytes the
//! neighbour shifts across vectors and the widening sum; and the per-pixel costs of 16
//! disparities (SAD, census popcount) that the column and block sums add. These have no
//! portable instruction and are written per instruction set here, and only here:
//!
//! | operation | AVX2 | NEON |
//! |---|---|---|
//! | horizontal minimum ([`Lanes::hmin`], [`Lanes::hmin_splat`]) | `vphminposuw` (bytes first folded to words; `u32` by shuffles) | `vminvq` |
//! | first equal lane ([`Lanes::first_eq`]) | `vpmovmskb` / `vmovmskps` + `tzcnt` | `vmovn` / `vshrn` to a 64-bit mask + `ctz` |
//! | neighbour shifts ([`Bytes::below`], [`Bytes::above`]) | `vpalignr` + `vperm2i128` | `vext` |
//! | widening sum in lane order ([`Bytes::widening_add`]) | `vpunpck*bw` + `vpmaddubsw` + `vperm2i128` | `vaddl` |
//! | census popcount ([`Isa::hamming16`], [`Isa::hamming16_32`]) | nibble lookup `vpshufb`, bytes summed by `vpsadbw` / `vpmaddubsw`, packed in order | `vcnt`, pairwise `vpadd` |
//! | byte planes to codes ([`Isa::planes_to_u32`], [`Isa::planes_to_u64`]: the census transform's transpose) | `vpunpck*` (bytes, words, dwords) + `vperm2i128` | `vst4q_u8`, `vzip` + `vst4q_u16` |
//! | a row's entering minus leaving SAD ([`Isa::absdiff_delta32`]) | bytes interleaved, `vpmaddubsw` by `(1, -1)` | (the portable form: `vabd`, `vsubl`) |
//!
//! The per-pixel costs of 16 disparities ([`Isa::Cost16`]) are `u16` lanes on AVX2 and
//! bytes on NEON, where widening is free in the add (`vaddw`): the one choice of width made
//! per instruction set.
//!
//! # Safety
//!
//! The AVX2 vectors execute AVX2 instructions. They are only made and used inside kernels
//! that run on a CPU with AVX2: each kernel is `#[inline(always)]`, and its `Avx2`
//! instantiation runs only where [`crate::base::cpu::detect_avx2`] said yes, entered through
//! [`Isa::enter`] or a `#[target_feature(enable = "avx2")]` function (either compiles it for
//! AVX2, which also lets the intrinsics inline).
//! Loads and stores take raw pointers; their callers guarantee the `N` lanes are in bounds.

pub(crate) mod scalar;

#[cfg(target_arch = "x86_64")]
pub(crate) mod avx2;
#[cfg(target_arch = "aarch64")]
pub(crate) mod neon;

/// `N` lanes of `E`, with wrapping arithmetic.
pub(crate) trait Lanes: Copy {
    type E: Copy;
    /// Lanes per vector.
    const N: usize;
    /// # Safety
    ///
    /// `p..p + N` readable (no alignment needed).
    unsafe fn load(p: *const Self::E) -> Self;
    /// # Safety
    ///
    /// `p..p + N` writable (no alignment needed).
    unsafe fn store(self, p: *mut Self::E);
    fn splat(v: Self::E) -> Self;
    /// Lane `i` holds `i`.
    fn iota() -> Self;
    fn add(self, o: Self) -> Self;
    fn sub(self, o: Self) -> Self;
    fn min(self, o: Self) -> Self;
    fn max(self, o: Self) -> Self;
    /// All bits set in the lanes where `self >= o`, none elsewhere.
    fn ge(self, o: Self) -> Self;
    /// `yes` in the lanes set in `mask` (a compare's result), `no` elsewhere.
    fn select(mask: Self, yes: Self, no: Self) -> Self;
    /// The smallest lane.
    fn hmin(self) -> Self::E;
    /// The smallest lane in every lane (without leaving the vector unit where it can).
    fn hmin_splat(self) -> Self;
    /// The first lane equal to `m`'s, if any.
    #[cfg_attr(
        not(any(target_arch = "x86_64", target_arch = "aarch64")),
        allow(dead_code)
    )]
    fn first_eq(self, m: Self) -> Option<usize>;
}

/// 32 `u8` lanes.
pub(crate) trait Bytes: Lanes<E = u8> {
    /// The 16-lane `u16` vector of the same instruction set.
    type Wide: Words;
    /// Saturating addition.
    fn adds(self, o: Self) -> Self;
    /// Each lane's lower neighbour: `[lower[N - 1], self[0], .., self[N - 2]]`.
    fn below(self, lower: Self) -> Self;
    /// Each lane's upper neighbour: `[self[1], .., self[N - 1], upper[0]]`.
    fn above(self, upper: Self) -> Self;
    /// `self + o` in `u16`: lanes `0..16` and `16..32`.
    fn widening_add(self, o: Self) -> (Self::Wide, Self::Wide);
}

/// 16 `u16` lanes.
pub(crate) trait Words: Lanes<E = u16> {
    /// 16 bytes from `p`, widened.
    ///
    /// # Safety
    ///
    /// `p..p + 16` readable.
    unsafe fn load_bytes(p: *const u8) -> Self;
    fn shl<const S: i32>(self) -> Self;
    /// Each lane shifted left by `n` (below 16) bits.
    #[cfg_attr(
        not(any(target_arch = "x86_64", target_arch = "aarch64")),
        allow(dead_code)
    )]
    fn shl_by(self, n: u32) -> Self;
    fn or(self, o: Self) -> Self;
    /// The high half of each lane's product: `(self * o) >> 16`.
    #[cfg_attr(
        not(any(target_arch = "x86_64", target_arch = "aarch64")),
        allow(dead_code)
    )]
    fn mulhi(self, o: Self) -> Self;
    /// The lanes (each at most 255) narrowed to 16 bytes at `p`.
    ///
    /// # Safety
    ///
    /// `p..p + 16` writable.
    #[cfg_attr(
        not(any(target_arch = "x86_64", target_arch = "aarch64")),
        allow(dead_code)
    )]
    unsafe fn store_bytes(self, p: *mut u8);
}

/// 8 `u32` lanes.
pub(crate) trait Dwords: Lanes<E = u32> {
    /// 8 `u16` from `p`, widened.
    ///
    /// # Safety
    ///
    /// `p..p + 8` readable.
    #[cfg_attr(
        not(any(target_arch = "x86_64", target_arch = "aarch64")),
        allow(dead_code)
    )]
    unsafe fn load_words(p: *const u16) -> Self;
}

/// An instruction set: its vectors of each lane type, and the per-pixel costs of 16
/// disparities that the column and block sums add.
pub(crate) trait Isa: Copy {
    type U8: Bytes<Wide = Self::U16>;
    type U16: Words;
    type U32: Dwords;
    /// 16 per-pixel costs (each at most 255), in the form this instruction set makes and
    /// adds them cheapest: `u16` lanes on AVX2 and the portable build (widened as they are
    /// made), bytes on NEON (widened as they are added, `vaddw`).
    type Cost16: Copy;
    /// `acc + c`, lane by lane (wrapping).
    fn add_costs(acc: Self::U16, c: Self::Cost16) -> Self::U16;
    /// `acc - c`, lane by lane (wrapping).
    fn sub_costs(acc: Self::U16, c: Self::Cost16) -> Self::U16;
    /// `c` in `u16` lanes.
    fn widen_costs(c: Self::Cost16) -> Self::U16;
    /// `a - s` in `u16` lanes (wrapping).
    fn delta_costs(a: Self::Cost16, s: Self::Cost16) -> Self::U16;
    /// `|a - b[i]|`.
    fn absdiff16(a: u8, b: &[u8; 16]) -> Self::Cost16;
    /// `popcount(a ^ b[i])` of 64-bit codes.
    fn hamming16(a: u64, b: &[u64; 16]) -> Self::Cost16;
    /// `popcount(a ^ b[i])` of codes of at most 32 bits.
    fn hamming16_32(a: u32, b: &[u32; 16]) -> Self::Cost16;
    /// Four byte planes of 32 pixels (plane 0 the lowest byte) stored as 32 `u32` codes.
    ///
    /// # Safety
    ///
    /// `out..out + 32` writable.
    #[cfg_attr(
        not(any(target_arch = "x86_64", target_arch = "aarch64")),
        allow(dead_code)
    )]
    unsafe fn planes_to_u32(p: [Self::U8; 4], out: *mut u32);
    /// Eight byte planes of 32 pixels (plane 0 the lowest byte) stored as 32 `u64` codes.
    ///
    /// # Safety
    ///
    /// `out..out + 32` writable.
    #[cfg_attr(
        not(any(target_arch = "x86_64", target_arch = "aarch64")),
        allow(dead_code)
    )]
    unsafe fn planes_to_u64(p: [Self::U8; 8], out: *mut u64);
    /// `|a - b[i]| - |a0 - b0[i]|` for 32 lanes, as two vectors of 16 `u16` lanes
    /// (wrapping): the column sums' update where a row enters and one leaves.
    #[inline(always)]
    fn absdiff_delta32(a: u8, b: &[u8; 32], a0: u8, b0: &[u8; 32]) -> [Self::U16; 2] {
        let (b, b0) = (b.as_chunks::<16>().0, b0.as_chunks::<16>().0);
        [
            Self::delta_costs(Self::absdiff16(a, &b[0]), Self::absdiff16(a0, &b0[0])),
            Self::delta_costs(Self::absdiff16(a, &b[1]), Self::absdiff16(a0, &b0[1])),
        ]
    }
    /// Runs `f`, a kernel on this instruction set's vectors, as a function of its own
    /// compiled for the instruction set (never inlined: a kernel stays one function, as it
    /// would be written by hand, and the compiler's inlining inside it is not starved by the
    /// size of a caller that dispatches many kernels). Instruction sets the whole build
    /// targets (the portable one, NEON) need no more than the function; AVX2 adds its target
    /// feature.
    #[inline(always)]
    fn enter<R>(f: impl FnOnce() -> R) -> R {
        #[inline(never)]
        fn kernel<R>(f: impl FnOnce() -> R) -> R {
            f()
        }
        kernel(f)
    }
}

#[cfg(test)]
mod tests;
