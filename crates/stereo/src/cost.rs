//! Per-pixel matching costs, as a trait so each kernel is compiled once per cost with the
//! cost inlined (no branch on the cost in the inner loops).

use crate::params::Cost;

/// A cost between one left and one right pixel; window costs are sums of it.
pub(crate) trait PixelCost {
    fn cost(a: u8, b: u8) -> u32;
}

pub(crate) struct Sad;
pub(crate) struct Ssd;

impl PixelCost for Sad {
    #[inline(always)]
    fn cost(a: u8, b: u8) -> u32 {
        a.abs_diff(b) as u32
    }
}

impl PixelCost for Ssd {
    #[inline(always)]
    fn cost(a: u8, b: u8) -> u32 {
        let d = a.abs_diff(b) as u32;
        d * d
    }
}

/// The same cost, chosen at run time: for the naive references.
pub(crate) fn pixel_cost(cost: Cost, a: u8, b: u8) -> u32 {
    match cost {
        Cost::Sad => Sad::cost(a, b),
        Cost::Ssd => Ssd::cost(a, b),
    }
}
