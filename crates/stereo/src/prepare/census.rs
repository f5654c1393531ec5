//! The census transform: each pixel's code of comparisons with its window, portable and
//! on the lane vectors (AVX2, NEON). Borders replicate the edge pixel.

use crate::base::image::ImageView;
#[cfg(target_arch = "x86_64")]
use crate::base::lanes::avx2::Avx2;
#[cfg(target_arch = "aarch64")]
use crate::base::lanes::neon::Neon;
#[cfg(any(target_arch = "x86_64", target_arch = "aarch64"))]
use crate::base::lanes::{Isa, Lanes};
use crate::base::params::CensusWindow;

/// A census code: `u64`, or `u32` for windows of at most 32 neighbours (half the work).
pub(crate) trait Code: Copy + Default {
    /// The code's bytes (4 or 8): its byte planes in the vector census.
    #[cfg_attr(
        not(any(target_arch = "x86_64", target_arch = "aarch64")),
        allow(dead_code)
    )]
    const BYTES: usize;
    /// The code shifted left by one with `bit` appended.
    fn push(self, bit: bool) -> Self;
    /// 32 codes from their byte planes (plane 0 the lowest byte; `Self::BYTES` of them).
    #[cfg(any(target_arch = "x86_64", target_arch = "aarch64"))]
    fn from_planes<S: Isa>(planes: [S::U8; 8], out: &mut [Self]);
}

impl Code for u64 {
    const BYTES: usize = 8;
    #[inline(always)]
    fn push(self, bit: bool) -> Self {
        (self << 1) | bit as u64
    }
    #[cfg(any(target_arch = "x86_64", target_arch = "aarch64"))]
    #[inline(always)]
    fn from_planes<S: Isa>(planes: [S::U8; 8], out: &mut [u64]) {
        assert!(out.len() >= 32);
        // SAFETY: `out` holds 32 codes.
        unsafe { S::planes_to_u64(planes, out.as_mut_ptr()) }
    }
}

impl Code for u32 {
    const BYTES: usize = 4;
    #[inline(always)]
    fn push(self, bit: bool) -> Self {
        (self << 1) | bit as u32
    }
    #[cfg(any(target_arch = "x86_64", target_arch = "aarch64"))]
    #[inline(always)]
    fn from_planes<S: Isa>(planes: [S::U8; 8], out: &mut [u32]) {
        assert!(out.len() >= 32);
        let [p0, p1, p2, p3, ..] = planes;
        // SAFETY: `out` holds 32 codes.
        unsafe { S::planes_to_u32([p0, p1, p2, p3], out.as_mut_ptr()) }
    }
}

/// The census code of every pixel: one bit per neighbour in the window (row-major, the
/// centre skipped), set when the neighbour is darker than the centre.
///
/// On AVX2 (where `avx2`) or NEON (where `neon`) vectors, 32 pixels at once
/// ([`census_lanes`]); else row by row, where interior columns take straight shifted slices
/// (vectorisable) and only the `rx` columns at each side clamp their neighbours' coordinates.
pub(crate) fn census<T: Code>(
    img: &ImageView,
    win: CensusWindow,
    out: &mut [T],
    (avx2, neon): (bool, bool),
) {
    #[cfg(target_arch = "x86_64")]
    if avx2 {
        // SAFETY: callers pass `avx2` only when the CPU supports AVX2.
        unsafe { census_avx2(img, win, out) };
        return;
    }
    #[cfg(target_arch = "aarch64")]
    if neon {
        return census_lanes::<Neon, T>(img, win, out);
    }
    let _ = (avx2, neon);
    census_rows(img, win, out);
}

/// [`census_lanes`] on AVX2, compiled for AVX2.
///
/// # Safety
///
/// The CPU must support AVX2.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn census_avx2<T: Code>(img: &ImageView, win: CensusWindow, out: &mut [T]) {
    census_lanes::<Avx2, T>(img, win, out)
}

/// The census on `S`'s vectors, in chunks of 32 pixels by [`chunk`]: the interior straight
/// from the rows, the first and last 32 columns from copies of their rows with the edge
/// pixels replicated; [`census_rows`] for images narrower than a chunk.
#[cfg(any(target_arch = "x86_64", target_arch = "aarch64"))]
#[inline(always)]
fn census_lanes<S: Isa, T: Code>(img: &ImageView, win: CensusWindow, out: &mut [T]) {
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
        // SAFETY (all three): every neighbour slice starts at its column offset `dx` of a
        // row of at least `32 + 2 rx` (edge copies) or `w` pixels, and is read at `x - rx ..
        // x - rx + 32`: for the edges `x = rx` (`dx + 32 <= 32 + 2 rx`), for the interior
        // `rx <= x <= w - rx - 32` (`x + dx - rx + 32 <= w`).
        unsafe {
            chunk::<S, T>(&left[..bits], &cl, 0, &mut o[..32]);
            if w >= 32 + 2 * rx {
                let crow = img.row(y);
                let last = w - rx - 32;
                let mut x = rx;
                loop {
                    let c: &[u8; 32] = crow[x..x + 32].try_into().expect("32 pixels");
                    chunk::<S, T>(&inner[..bits], c, x - rx, &mut o[x..x + 32]);
                    if x == last {
                        break;
                    }
                    x = (x + 32).min(last);
                }
            }
            chunk::<S, T>(&right[..bits], &cr, 0, &mut o[w - 32..]);
        }
    }
}

/// `dst[i] = r[clamp(start + i, 0, r.len() - 1)]`, for a non-empty `r`.
#[cfg(any(target_arch = "x86_64", target_arch = "aarch64"))]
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

/// One neighbour's bit pushed into a plane's bytes: `acc + acc + (n < c)`, as `acc + acc +
/// 1 + (n >= c ? -1 : 0)`.
///
/// # Safety
///
/// `n..n + 32` readable.
#[cfg(any(target_arch = "x86_64", target_arch = "aarch64"))]
#[inline(always)]
unsafe fn push<V: Lanes<E = u8>>(acc: V, c: V, one: V, n: *const u8) -> V {
    // SAFETY: the caller's contract.
    let n = unsafe { V::load(n) };
    acc.add(acc).add(one).add(n.ge(c))
}

/// The codes of 32 pixels with centre values `c` into `out` (32 codes of `T`): neighbour `j`
/// (row-major, the centre skipped) of the pixels is `nbr[j][at..at + 32]`. Bit `nbr.len() -
/// 1 - j` is set where that neighbour is darker than the centre. Each neighbour is one byte
/// compare over 32 pixels, its bit pushed into a byte per pixel of the code's byte plane; the
/// planes are then transposed into codes ([`Code::from_planes`]).
///
/// # Safety
///
/// Every `nbr[j]` at least `at + 32` long (`nbr.len() <= 8 * T::BYTES` and `out.len() ==
/// 32` are checked).
#[cfg(any(target_arch = "x86_64", target_arch = "aarch64"))]
#[inline(always)]
unsafe fn chunk<S: Isa, T: Code>(nbr: &[&[u8]], c: &[u8; 32], at: usize, out: &mut [T]) {
    let bits = nbr.len();
    assert!(out.len() == 32 && bits >= 1 && bits <= 8 * T::BYTES);
    // SAFETY: `c` is 32 readable bytes.
    let c = unsafe { S::U8::load(c.as_ptr()) };
    let (zero, one) = (S::U8::splat(0), S::U8::splat(1));
    // Neighbour j is bit `bits - 1 - j`, in plane `(bits - 1 - j) / 8`: the top plane takes
    // the first `bits - 8 top` neighbours, each lower one the next 8.
    let top = (bits - 1) / 8;
    let first = bits - 8 * top;
    let mut planes = [zero; 8];
    let mut acc = zero;
    for r in &nbr[..first] {
        debug_assert!(r.len() >= at + 32);
        // SAFETY: the caller's contract: `r[at..at + 32]` is readable.
        acc = unsafe { push(acc, c, one, r.as_ptr().add(at)) };
    }
    planes[top] = acc;
    for (i, group) in nbr[first..].chunks_exact(8).enumerate() {
        let group: &[&[u8]; 8] = group.try_into().expect("8 neighbours");
        let mut acc = zero;
        for r in group {
            debug_assert!(r.len() >= at + 32);
            // SAFETY: as above.
            acc = unsafe { push(acc, c, one, r.as_ptr().add(at)) };
        }
        planes[top - 1 - i] = acc;
    }
    T::from_planes::<S>(planes, out)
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

    /// The census of every instruction set: the portable rows, the lane kernel on the
    /// portable vectors, and the default one (AVX2 where the CPU has it, NEON on aarch64).
    fn every<T: Code + Clone + PartialEq + std::fmt::Debug>(
        img: &GrayImage,
        win: CensusWindow,
    ) -> Vec<Vec<T>> {
        let n = img.width() * img.height();
        let mut out = vec![vec![T::default(); n]; 3];
        census(&img.view(), win, &mut out[0], (false, false));
        #[cfg(any(target_arch = "x86_64", target_arch = "aarch64"))]
        census_lanes::<crate::base::lanes::scalar::Scalar, T>(&img.view(), win, &mut out[1]);
        #[cfg(not(any(target_arch = "x86_64", target_arch = "aarch64")))]
        census(&img.view(), win, &mut out[1], (false, false));
        let isa = (detect_avx2(), cfg!(target_arch = "aarch64"));
        census(&img.view(), win, &mut out[2], isa);
        out
    }

    /// The vector census (interior, edge copies, overlapping last chunk) equals the portable
    /// one for every window shape and widths around the chunk limits.
    #[test]
    fn census_lanes_equal_portable() {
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
                        let c = every::<u32>(&img, win);
                        assert!(c[1] == c[0] && c[2] == c[0], "{cw}x{ch} {w}x{h}");
                    }
                    let c = every::<u64>(&img, win);
                    assert!(c[1] == c[0] && c[2] == c[0], "{cw}x{ch} {w}x{h} u64");
                }
            }
        }
    }
}
