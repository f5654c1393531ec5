//! Integral images (for ZNCC statistics and the texture measure) and the gradient the
//! texture measure sums.

use crate::base::image::ImageView;

/// Sums over rectangles in O(1): `(w + 1) x (h + 1)` running sums of a per-pixel value.
#[derive(Debug)]
pub(crate) struct Integral {
    w: usize,
    data: Vec<u64>,
}

impl Integral {
    pub(crate) fn new(width: usize, height: usize) -> Self {
        Self {
            w: width,
            data: vec![0; (width + 1) * (height + 1)],
        }
    }

    /// Fills from `f(x, y)` for a `w x h` image.
    pub(crate) fn build(&mut self, h: usize, f: impl Fn(usize, usize) -> u64) {
        let s = self.w + 1;
        for y in 0..h {
            let mut acc = 0u64;
            for x in 0..self.w {
                acc += f(x, y);
                self.data[(y + 1) * s + x + 1] = self.data[y * s + x + 1] + acc;
            }
        }
    }

    /// Sum over columns `x0..x1` and rows `y0..y1` (half-open).
    #[inline]
    pub(crate) fn sum(&self, x0: usize, x1: usize, y0: usize, y1: usize) -> u64 {
        let s = self.w + 1;
        self.data[y1 * s + x1] + self.data[y0 * s + x0]
            - self.data[y0 * s + x1]
            - self.data[y1 * s + x0]
    }
}

/// The texture measure's per-pixel value: `|I(x + 1) - I(x - 1)|`, edges replicated.
#[inline]
pub(crate) fn xgrad(img: &ImageView, x: usize, y: usize) -> u64 {
    let r = img.row(y);
    let (xl, xr) = (x.saturating_sub(1), (x + 1).min(img.width() - 1));
    r[xr].abs_diff(r[xl]) as u64
}
