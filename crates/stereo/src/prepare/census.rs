//! The census transform: each pixel's code of comparisons with its window, portable and
//! with AVX2. Borders replicate the edge pixel.

use crate::base::image::ImageView;
use crate::base::params::CensusWindow;

/// A census code: `u64`, or `u32` for windows of at most 32 neighbours (half the work).
pub(crate) trait Code: Copy + Default {
    /// The code's bytes (4 or 8), for the AVX2 census.
    #[cfg(target_arch = "x86_64")]
    const BYTES: usize;
    /// The code shifted left by one with `bit` appended.
    fn push(self, bit: bool) -> Self;
}

impl Code for u64 {
    #[cfg(target_arch = "x86_64")]
    const BYTES: usize = 8;
    #[inline(always)]
    fn push(self, bit: bool) -> Self {
        (self << 1) | bit as u64
    }
}

impl Code for u32 {
    #[cfg(target_arch = "x86_64")]
    const BYTES: usize = 4;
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

/// The census with AVX2, in chunks of 32 pixels by [`census_avx2::chunk`]: the interior
/// straight from the rows, the first and last 32 columns from copies of their rows with the
/// edge pixels replicated; [`census_rows`] for images narrower than a chunk.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn census_avx2<T: Code>(img: &ImageView, win: CensusWindow, out: &mut [T]) {
    const MAXW: usize = 64 + 1;
    let (w, h) = (img.width(), img.height());
    let (ww, wh) = (win.width(), win.height());
    let (rx, ry) = (ww / 2, wh / 2);
    let bits = win.bits() as usize;
    if bits == 0 || bits > 8 * T::BYTES || w < 32 || ww > MAXW || wh > MAXW {
        return census_rows(img, win, out);
    }
    // Edge copies: `32 + 2 rx` pixels each, column `i` holding column `i - rx` of the image
    // (left) or `w - 32 - rx + i` (right), clamped.
    let mut edges = [[[0u8; 32 + 2 * MAXW]; MAXW]; 2];
    // Each neighbour's row and column offset (row-major, the centre skipped): pixel x's
    // neighbour is at x - rx.
    let centre_j = ry * ww + rx;
    let mut nbrs = [(0usize, 0usize); 64];
    for (j, n) in nbrs[..bits].iter_mut().enumerate() {
        let k = j + (j >= centre_j) as usize;
        *n = (k / ww, k % ww);
    }
    for y in 0..h {
        let mut rows: [&[u8]; MAXW] = [&[]; MAXW];
        for (dy, r) in rows[..wh].iter_mut().enumerate() {
            *r = img.row((y + dy).saturating_sub(ry).min(h - 1));
        }
        let rows = &rows[..wh];
        for (dy, r) in rows.iter().enumerate() {
            clamped_copy(&mut edges[0][dy][..32 + 2 * rx], r, -(rx as isize));
            clamped_copy(
                &mut edges[1][dy][..32 + 2 * rx],
                r,
                (w - 32) as isize - rx as isize,
            );
        }
        let o = &mut out[y * w..(y + 1) * w];
        let (mut left, mut right) = ([&[][..]; 64], [&[][..]; 64]);
        let mut inner = [&[][..]; 64];
        for (j, &(dy, dx)) in nbrs[..bits].iter().enumerate() {
            inner[j] = &rows[dy][dx..];
            left[j] = &edges[0][dy][dx..];
            right[j] = &edges[1][dy][dx..];
        }
        // The centre pixels of an edge copy (a plain copy: a closure per pixel is not always
        // inlined into this AVX2 function, and costs a call per pixel when it is not).
        let centre =
            |e: &[u8; 32 + 2 * MAXW]| -> [u8; 32] { e[rx..rx + 32].try_into().expect("32 pixels") };
        let (cl, cr) = (centre(&edges[0][ry]), centre(&edges[1][ry]));
        // SAFETY (all three): AVX2 is enabled here; every neighbour slice starts at its
        // column offset `dx` of a row of at least `32 + 2 rx` (edge copies) or `w` pixels,
        // and is read at `x - rx .. x - rx + 32`: for the edges `x = rx` (`dx + 32 <= 32 +
        // 2 rx`), for the interior `rx <= x <= w - rx - 32` (`x + dx - rx + 32 <= w`).
        unsafe {
            census_avx2::chunk(&left[..bits], &cl, 0, &mut o[..32]);
            if w >= 32 + 2 * rx {
                let crow = img.row(y);
                let last = w - rx - 32;
                let mut x = rx;
                loop {
                    let c: &[u8; 32] = crow[x..x + 32].try_into().expect("32 pixels");
                    census_avx2::chunk(&inner[..bits], c, x - rx, &mut o[x..x + 32]);
                    if x == last {
                        break;
                    }
                    x = (x + 32).min(last);
                }
            }
            census_avx2::chunk(&right[..bits], &cr, 0, &mut o[w - 32..]);
        }
    }
}

/// `dst[i] = r[clamp(start + i, 0, r.len() - 1)]`, for a non-empty `r`.
#[cfg(target_arch = "x86_64")]
fn clamped_copy(dst: &mut [u8], r: &[u8], start: isize) {
    let (w, n) = (r.len() as isize, dst.len() as isize);
    // `start + i < 0` for `i < a`, `> w - 1` for `i >= b`.
    let a = (-start).clamp(0, n) as usize;
    let b = (w - start).clamp(a as isize, n) as usize;
    dst[..a].fill(r[0]);
    let s0 = (start + a as isize) as usize;
    dst[a..b].copy_from_slice(&r[s0..s0 + (b - a)]);
    dst[b..].fill(r[r.len() - 1]);
}

#[cfg(target_arch = "x86_64")]
mod census_avx2 {
    //! 32 census codes at once: each neighbour is one byte compare over 32 pixels, its bit
    //! pushed into a byte per pixel (`acc + acc - mask`) of the code's byte plane; the planes
    //! are then transposed into codes by byte, word and dword unpacks.
    use super::Code;
    use std::arch::x86_64::*;

    /// The codes of 32 pixels with centre values `c` into `out` (32 codes of `T`): neighbour
    /// `j` (row-major, the centre skipped) of the pixels is `nbr[j][at..at + 32]`. Bit
    /// `nbr.len() - 1 - j` is set where that neighbour is darker than the centre.
    ///
    /// # Safety
    ///
    /// AVX2, and every `nbr[j]` at least `at + 32` long (`nbr.len() <= 8 * T::BYTES` and
    /// `out.len() == 32` are checked).
    #[target_feature(enable = "avx2")]
    #[inline]
    pub(super) unsafe fn chunk<T: Code>(nbr: &[&[u8]], c: &[u8; 32], at: usize, out: &mut [T]) {
        let bits = nbr.len();
        assert!(out.len() == 32 && bits >= 1 && bits <= 8 * T::BYTES);
        let bias = _mm256_set1_epi8(i8::MIN);
        // SAFETY: `c` is 32 readable bytes.
        let c = _mm256_xor_si256(unsafe { _mm256_loadu_si256(c.as_ptr().cast()) }, bias);
        // One neighbour's bit pushed into a plane's bytes.
        let push = |acc: __m256i, r: &[u8]| {
            debug_assert!(r.len() >= at + 32);
            // SAFETY: the caller's contract: `r[at..at + 32]` is readable.
            let n = unsafe { _mm256_loadu_si256(r.as_ptr().add(at).cast()) };
            let lt = _mm256_cmpgt_epi8(c, _mm256_xor_si256(n, bias)); // n < c, unsigned
            _mm256_sub_epi8(_mm256_add_epi8(acc, acc), lt)
        };
        // Neighbour j is bit `bits - 1 - j`, in plane `(bits - 1 - j) / 8`: the top plane
        // takes the first `bits - 8 top` neighbours, each lower one the next 8.
        let top = (bits - 1) / 8;
        let first = bits - 8 * top;
        let mut planes = [_mm256_setzero_si256(); 8];
        planes[top] = nbr[..first]
            .iter()
            .fold(_mm256_setzero_si256(), |a, r| push(a, r));
        for (i, group) in nbr[first..].chunks_exact(8).enumerate() {
            let group: &[&[u8]; 8] = group.try_into().expect("8 neighbours");
            let mut acc = _mm256_setzero_si256();
            for r in group {
                acc = push(acc, r);
            }
            planes[top - 1 - i] = acc;
        }
        let [p0, p1, p2, p3, p4, p5, p6, p7] = planes;
        // Within each 128-bit half (pixels 0..16 and 16..32): byte pairs, then quads.
        let (a_lo, a_hi) = (_mm256_unpacklo_epi8(p0, p1), _mm256_unpackhi_epi8(p0, p1));
        let (b_lo, b_hi) = (_mm256_unpacklo_epi8(p2, p3), _mm256_unpackhi_epi8(p2, p3));
        let q = [
            _mm256_unpacklo_epi16(a_lo, b_lo), // pixels 0..4 | 16..20
            _mm256_unpackhi_epi16(a_lo, b_lo), // 4..8 | 20..24
            _mm256_unpacklo_epi16(a_hi, b_hi), // 8..12 | 24..28
            _mm256_unpackhi_epi16(a_hi, b_hi), // 12..16 | 28..32
        ];
        let o = out.as_mut_ptr().cast::<__m256i>();
        // SAFETY: `out` is 32 codes of `T::BYTES` bytes: `4 * T::BYTES` vectors of 32 bytes.
        unsafe {
            if T::BYTES == 4 {
                for i in 0..2 {
                    let (lo, hi) = (q[2 * i], q[2 * i + 1]);
                    _mm256_storeu_si256(o.add(i), _mm256_permute2x128_si256::<0x20>(lo, hi));
                    _mm256_storeu_si256(o.add(i + 2), _mm256_permute2x128_si256::<0x31>(lo, hi));
                }
                return;
            }
            let (c_lo, c_hi) = (_mm256_unpacklo_epi8(p4, p5), _mm256_unpackhi_epi8(p4, p5));
            let (d_lo, d_hi) = (_mm256_unpacklo_epi8(p6, p7), _mm256_unpackhi_epi8(p6, p7));
            let r = [
                _mm256_unpacklo_epi16(c_lo, d_lo),
                _mm256_unpackhi_epi16(c_lo, d_lo),
                _mm256_unpacklo_epi16(c_hi, d_hi),
                _mm256_unpackhi_epi16(c_hi, d_hi),
            ];
            for i in 0..4 {
                // Pixels 4i, 4i + 1 | 16 + 4i, 17 + 4i and the next two of each half.
                let lo = _mm256_unpacklo_epi32(q[i], r[i]);
                let hi = _mm256_unpackhi_epi32(q[i], r[i]);
                _mm256_storeu_si256(o.add(i), _mm256_permute2x128_si256::<0x20>(lo, hi));
                _mm256_storeu_si256(o.add(i + 4), _mm256_permute2x128_si256::<0x31>(lo, hi));
            }
        }
    }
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::base::cpu::detect_avx2;
    use crate::base::image::GrayImage;

    fn image(w: usize, h: usize, seed: u64, levels: u8) -> GrayImage {
        let mut x = seed;
        let data = (0..w * h)
            .map(|_| {
                x = x
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                ((x >> 33) % levels as u64) as u8
            })
            .collect();
        GrayImage::from_vec(w, h, data).unwrap()
    }

    /// The AVX2 census (vector interior, edge copies, overlapping last chunk) equals the
    /// portable one for every window shape and widths around the chunk limits.
    #[test]
    fn census_avx2_equals_portable() {
        if !detect_avx2() {
            return;
        }
        for (cw, ch) in [
            (9, 7),
            (5, 5),
            (3, 3),
            (1, 3),
            (3, 1),
            (7, 9),
            (5, 7),
            (9, 5),
            (11, 5),
        ] {
            let win = CensusWindow::new(cw, ch).unwrap();
            for (w, h) in [
                (31, 5),
                (32, 6),
                (33, 3),
                (40, 9),
                (41, 8),
                (64, 4),
                (97, 7),
            ] {
                for levels in [4, 255] {
                    let img = image(
                        w,
                        h,
                        (w * 131 + h + cw as usize * 7 + levels as usize) as u64,
                        levels,
                    );
                    if win.bits() <= 32 {
                        let (mut a, mut b) = (vec![0u32; w * h], vec![0u32; w * h]);
                        census(&img.view(), win, &mut a, true);
                        census(&img.view(), win, &mut b, false);
                        assert_eq!(a, b, "{cw}x{ch} {w}x{h}");
                    }
                    let (mut a, mut b) = (vec![0u64; w * h], vec![0u64; w * h]);
                    census(&img.view(), win, &mut a, true);
                    census(&img.view(), win, &mut b, false);
                    assert_eq!(a, b, "{cw}x{ch} {w}x{h} u64");
                }
            }
        }
    }
}
