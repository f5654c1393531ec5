//! Per-frame image transforms that feed the costs: the x-Sobel prefilter ([`prefilter`]), the
//! census transform ([`census`]), integral images ([`integral`], for ZNCC statistics and the
//! texture measure), and the reversed rows the cost kernels read ([`rows`]); [`frame`] owns
//! a frame's transformed images and runs them.
//!
//! Borders replicate the edge pixel. Each transform writes into a buffer the matcher owns.

pub(crate) mod census;
pub(crate) mod frame;
pub(crate) mod integral;
pub(crate) mod prefilter;
pub(crate) mod rows;
