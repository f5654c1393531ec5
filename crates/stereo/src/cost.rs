//! Per-pixel matching costs, as a trait so each kernel is compiled once per cost with the
//! cost inlined (no branch on the cost in the inner loops). Window costs are sums of these.

/// A cost between one left and one right "pixel" (a grey value, a census code, ...).
pub(crate) trait PixelCost {
    type Px: Copy;
    fn cost(a: Self::Px, b: Self::Px) -> u32;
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
    #[inline(always)]
    fn cost(a: u64, b: u64) -> u32 {
        (a ^ b).count_ones()
    }
}

impl PixelCost for Product {
    type Px = u8;
    #[inline(always)]
    fn cost(a: u8, b: u8) -> u32 {
        a as u32 * b as u32
    }
}
