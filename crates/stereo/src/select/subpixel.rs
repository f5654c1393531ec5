//! The sub-pixel fit of a winner between its neighbours.

use crate::base::params::Subpixel;

/// The sub-pixel offset (within +-0.5) of a minimum `c1` between neighbours `c0` and `c2`.
#[inline]
pub(crate) fn subpixel_offset(kind: Subpixel, c0: u32, c1: u32, c2: u32) -> f32 {
    let (c0, c1, c2) = (c0 as f64, c1 as f64, c2 as f64);
    let off = match kind {
        Subpixel::None => 0.0,
        Subpixel::Parabola => {
            let denom = c0 + c2 - 2.0 * c1;
            if denom > 0.0 {
                (c0 - c2) / (2.0 * denom)
            } else {
                0.0
            }
        }
        Subpixel::Equiangular => {
            let m = c0.max(c2) - c1;
            if m > 0.0 { (c0 - c2) / (2.0 * m) } else { 0.0 }
        }
    };
    off.clamp(-0.5, 0.5) as f32
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn subpixel_fits_find_the_true_minimum_of_symmetric_curves() {
        // A parabola with its minimum at +0.25: costs at -1, 0, 1 of (x - 0.25)^2 * 16.
        let p = subpixel_offset(Subpixel::Parabola, 25, 1, 9);
        assert!((p - 0.25).abs() < 1e-6, "{p}");
        // A V with its minimum at -0.25: |x + 0.25| * 8 at -1, 0, 1.
        let e = subpixel_offset(Subpixel::Equiangular, 6, 2, 10);
        assert!((e + 0.25).abs() < 1e-6, "{e}");
        assert_eq!(subpixel_offset(Subpixel::Parabola, 5, 5, 5), 0.0);
    }
}
