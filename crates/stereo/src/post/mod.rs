//! Map-level post-processing: the speckle filter ([`speckle`]), the segmentation-guided
//! plane fill ([`segment`]), scanline hole filling and the confidence they leave ([`holes`]),
//! and the left-right check ([`lr`]), which runs on each row's costs as they are selected.

pub(crate) mod holes;
pub(crate) mod lr;
pub mod segment;
pub(crate) mod speckle;

pub(crate) use holes::{fill_holes, finish_rows};
pub(crate) use speckle::{SpeckleScratch, remove_speckles};
