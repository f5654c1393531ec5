//! Map-level post-processing: the speckle filter ([`speckle`]), the segmentation-guided
//! plane fill ([`segment`]), scanline hole filling and the confidence they leave ([`holes`]).
//! The left-right check runs with the selection, in [`crate::matcher`].

pub(crate) mod holes;
pub mod segment;
pub(crate) mod speckle;

pub(crate) use holes::{fill_holes, finish_rows};
pub(crate) use speckle::{SpeckleScratch, remove_speckles};
