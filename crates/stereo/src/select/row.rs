//! A row's selection scratch: each pixel's winning `k`, its texture verdict and widened
//! window radius, and the left-right check's scratch. Owned from construction, one per thread
//! that selects rows.

use crate::base::error::bytes_of;
use crate::base::params::MatchParams;
use crate::post::lr::LrScratch;

/// Per-row scratch of the selection stage.
#[derive(Debug)]
pub(crate) struct RowScratch {
    pub(crate) best_k: Vec<u32>,
    pub(crate) textured: Vec<bool>,
    pub(crate) rx: Vec<usize>,
    pub(crate) lr: LrScratch,
}

impl RowScratch {
    /// The bytes [`RowScratch::new`] allocates.
    pub(crate) fn bytes(width: u64, params: &MatchParams) -> u64 {
        bytes_of::<u32>(width)
            .saturating_add(width)
            .saturating_add(bytes_of::<usize>(width))
            .saturating_add(LrScratch::bytes(width, params))
    }

    /// The scratch for rows of `width` selected with `params` (the left-right check's only
    /// where it is on).
    pub(crate) fn new(width: usize, params: &MatchParams) -> Self {
        Self {
            best_k: vec![0; width],
            textured: vec![true; width],
            rx: vec![0; width],
            lr: LrScratch::new(width, params),
        }
    }
}
