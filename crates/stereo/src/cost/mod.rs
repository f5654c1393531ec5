//! Matching costs: per-pixel costs ([`pixel`]: SAD, SSD, census Hamming, products for
//! ZNCC), ZNCC from window sums ([`zncc`]), and the SGM mode's costs ([`sgm`]: window costs
//! normalised to the SGM range, and the one-pixel cost rows), and what a window's cost needs
//! of the frame ([`window`]: its rows and columns, the texture measure, the ZNCC transform).

pub(crate) mod pixel;
pub(crate) mod sgm;
pub(crate) mod window;
pub(crate) mod zncc;

pub(crate) use pixel::{
    Hamming, Hamming32, PixelCost, Product, Sad, Ssd, UNSEARCHED, fits_u16, pixel_max,
};
