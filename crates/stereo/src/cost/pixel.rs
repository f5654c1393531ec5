//! Per-pixel matching costs, as a trait so each kernel is compiled once per cost with the
//! cost inlined (no branch on the cost in the inner loops). Window costs are sums of these.

use crate::base::lanes::Isa;
use crate::base::params::{Cost, MatchParams, Prefilter};

/// A cost-curve entry that was not searched (the right window would leave the image).
pub(crate) const UNSEARCHED: u32 = u32::MAX;

/// A cost between one left and one right "pixel" (a grey value, a census code, ...).
pub(crate) trait PixelCost {
    type Px: Copy;
    fn cost(a: Self::Px, b: Self::Px) -> u32;
    /// Whether [`PixelCost::cost16`] has a kernel for this cost (costs of at most 255).
    const HAS_COST16: bool = false;
    /// The 16 costs `cost(a, b[i])` on the vectors of `S` (only called where
    /// [`PixelCost::HAS_COST16`]).
    #[inline(always)]
    fn cost16<S: Isa>(a: Self::Px, b: &[Self::Px; 16]) -> S::Cost16 {
        let _ = (a, b);
        unreachable!("cost16 runs only where HAS_COST16")
    }
    /// `cost(a, b[i]) - cost(a0, b0[i])` for 32 lanes as two vectors of 16 `u16` lanes
    /// (wrapping), where [`PixelCost::HAS_COST16`].
    #[inline(always)]
    fn delta32<S: Isa>(
        a: Self::Px,
        b: &[Self::Px; 32],
        a0: Self::Px,
        b0: &[Self::Px; 32],
    ) -> [S::U16; 2] {
        let (b, b0) = (b.as_chunks::<16>().0, b0.as_chunks::<16>().0);
        [
            S::delta_costs(Self::cost16::<S>(a, &b[0]), Self::cost16::<S>(a0, &b0[0])),
            S::delta_costs(Self::cost16::<S>(a, &b[1]), Self::cost16::<S>(a0, &b0[1])),
        ]
    }
    /// The pixels as 64-bit codes where the cost is [`Hamming`] (for its row kernel).
    #[cfg(target_arch = "x86_64")]
    #[inline(always)]
    fn as_codes(px: &[Self::Px]) -> Option<&[u64]> {
        let _ = px;
        None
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
    const HAS_COST16: bool = true;
    #[inline(always)]
    fn cost16<S: Isa>(a: u8, b: &[u8; 16]) -> S::Cost16 {
        S::absdiff16(a, b)
    }
    #[inline(always)]
    fn delta32<S: Isa>(a: u8, b: &[u8; 32], a0: u8, b0: &[u8; 32]) -> [S::U16; 2] {
        S::absdiff_delta32(a, b, a0, b0)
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
    const HAS_COST16: bool = true;
    #[inline(always)]
    fn cost16<S: Isa>(a: u64, b: &[u64; 16]) -> S::Cost16 {
        S::hamming16(a, b)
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
    const HAS_COST16: bool = true;
    #[inline(always)]
    fn cost16<S: Isa>(a: u32, b: &[u32; 16]) -> S::Cost16 {
        S::hamming16_32(a, b)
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
