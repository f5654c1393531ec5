//! The x-Sobel prefilter.

use crate::base::image::ImageView;

/// Horizontal Sobel, clipped to `-31..=31` and offset by 31 (OpenCV StereoBM's `xsobel`
/// prefilter with `preFilterCap = 31`).
pub(crate) fn xsobel(img: &ImageView, out: &mut [u8]) {
    let (w, h) = (img.width(), img.height());
    for y in 0..h {
        let rows = [
            img.row(y.saturating_sub(1)),
            img.row(y),
            img.row((y + 1).min(h - 1)),
        ];
        let o = &mut out[y * w..(y + 1) * w];
        for (x, v) in o.iter_mut().enumerate() {
            let (xl, xr) = (x.saturating_sub(1), (x + 1).min(w - 1));
            let g = |r: &[u8]| r[xr] as i32 - r[xl] as i32;
            let s = g(rows[0]) + 2 * g(rows[1]) + g(rows[2]);
            *v = (s.clamp(-31, 31) + 31) as u8;
        }
    }
}
