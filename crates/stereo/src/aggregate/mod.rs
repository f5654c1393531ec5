//! Aggregation: window costs summed into per-pixel cost curves. Dense box sums
//! ([`dense`]), one curve per block ([`grid`]), and semi-global paths ([`sgm`]).

pub(crate) mod dense;
pub(crate) mod grid;
pub mod sgm;
