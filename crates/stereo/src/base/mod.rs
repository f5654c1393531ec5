//! The base layer: what every stage shares (parameters, images, disparity maps, threads).
//! It imports nothing of the pipeline.

pub(crate) mod cpu;
pub(crate) mod disparity;
pub(crate) mod error;
pub(crate) mod image;
pub(crate) mod lanes;
pub(crate) mod par;
pub(crate) mod params;
pub(crate) mod sgm_params;
