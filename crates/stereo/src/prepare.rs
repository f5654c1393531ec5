//! Per-frame image transforms that feed the costs: the x-Sobel prefilter, the census
//! transform and integral images (for ZNCC statistics and the texture measure).
//!
//! Borders replicate the edge pixel. Each transform writes into a buffer the matcher owns.

use crate::image::ImageView;
use crate::params::CensusWindow;

/// Whether this CPU runs the AVX2 builds of the kernels (x86-64 only; elsewhere the one
/// portable build is already vectorised for the target).
pub(crate) fn detect_avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    return std::is_x86_feature_detected!("avx2");
    #[cfg(not(target_arch = "x86_64"))]
    false
}

/// A borrowed plane of any pixel type: the input of the window-cost kernels.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Plane<'a, T> {
    data: &'a [T],
    width: usize,
    stride: usize,
}

impl<'a, T> Plane<'a, T> {
    /// A plane over a buffer whose rows are `stride` apart (validated by the caller).
    pub(crate) fn new(data: &'a [T], width: usize, stride: usize) -> Self {
        Self {
            data,
            width,
            stride,
        }
    }

    #[inline]
    pub(crate) fn row(&self, y: usize) -> &'a [T] {
        &self.data[y * self.stride..y * self.stride + self.width]
    }
}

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

/// A census code: `u64`, or `u32` for windows of at most 32 neighbours (half the work).
pub(crate) trait Code: Copy + Default {
    /// The code shifted left by one with `bit` appended.
    fn push(self, bit: bool) -> Self;
}

impl Code for u64 {
    #[inline(always)]
    fn push(self, bit: bool) -> Self {
        (self << 1) | bit as u64
    }
}

impl Code for u32 {
    #[inline(always)]
    fn push(self, bit: bool) -> Self {
        (self << 1) | bit as u32
    }
}

/// The census code of every pixel: one bit per neighbour in the window (row-major, the
/// centre skipped), set when the neighbour is darker than the centre.
///
/// Interior columns take straight shifted slices (vectorisable); only the `rx` columns at
/// each side clamp their neighbours' coordinates.
pub(crate) fn census<T: Code>(img: &ImageView, win: CensusWindow, out: &mut [T], avx2: bool) {
    #[cfg(target_arch = "x86_64")]
    if avx2 {
        // SAFETY: callers pass `avx2` only when the CPU supports AVX2.
        unsafe { census_avx2(img, win, out) };
        return;
    }
    let _ = avx2;
    census_rows(img, win, out);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn census_avx2<T: Code>(img: &ImageView, win: CensusWindow, out: &mut [T]) {
    census_rows(img, win, out)
}

#[inline(always)]
fn census_rows<T: Code>(img: &ImageView, win: CensusWindow, out: &mut [T]) {
    let (w, h) = (img.width(), img.height());
    let (rx, ry) = (win.width() / 2, win.height() / 2);
    let inner = (rx.min(w), w.saturating_sub(rx).max(rx.min(w)));
    for y in 0..h {
        let o = &mut out[y * w..(y + 1) * w];
        o.fill(T::default());
        let crow = img.row(y);
        for dy in 0..win.height() {
            let nrow = img.row((y + dy).saturating_sub(ry).min(h - 1));
            for dx in 0..win.width() {
                if dy == ry && dx == rx {
                    continue;
                }
                let (a, b) = inner;
                if a < b {
                    for ((code, &c), &n) in o[a..b]
                        .iter_mut()
                        .zip(&crow[a..b])
                        .zip(&nrow[a + dx - rx..b + dx - rx])
                    {
                        *code = code.push(n < c);
                    }
                }
                for x in (0..a).chain(b..w) {
                    let xx = (x + dx).saturating_sub(rx).min(w - 1);
                    o[x] = o[x].push(nrow[xx] < crow[x]);
                }
            }
        }
    }
}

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
