//! The AVX2 kernel of the grid's row accumulation ([`grid`](super)), for disparity
//! counts that are whole vectors of 16 (`nd = 16 * NC`, `NC <= 8`), with the cost's own
//! 16-lane kernel ([`PixelCost::cost16_avx2`]). It shares the dense kernels' unaligned loads
//! and stores ([`crate::aggregate::dense::avx2`]).

use std::arch::x86_64::*;

use crate::aggregate::dense::avx2::{load, store};
use crate::cost::PixelCost;

/// The grid's row accumulation ([`grid`](super)) with each block's `NC` vectors of `u16`
/// sums in registers across its columns: `acc[bx][k] += cost(l[x], rev[w - 1 - x + min + k])`.
///
/// # Safety
/// The CPU must support AVX2.
#[target_feature(enable = "avx2")]
pub(crate) unsafe fn grid_accumulate<C: PixelCost, const NC: usize>(
    acc: &mut [u16],
    (n, dmin, w): (usize, usize, usize),
    l: &[C::Px],
    rev: &[C::Px],
) {
    let nd = 16 * NC;
    for (bx, a) in acc.chunks_exact_mut(nd).enumerate() {
        let (x0, x1) = (bx * n, ((bx + 1) * n).min(w));
        if x0 < dmin {
            continue;
        }
        let mut v = [_mm256_setzero_si256(); NC];
        for (j, v) in v.iter_mut().enumerate() {
            *v = load(&a[16 * j..]);
        }
        for (x, &lx) in (x0..).zip(&l[x0..x1]) {
            let base = w - 1 - x + dmin;
            let r = rev[base..base + nd].as_chunks::<16>().0;
            for (v, r) in v.iter_mut().zip(r) {
                // SAFETY: AVX2 is enabled for this function.
                *v = _mm256_add_epi16(*v, unsafe { C::cost16_avx2(lx, r) });
            }
        }
        for (j, &v) in v.iter().enumerate() {
            store(&mut a[16 * j..], v);
        }
    }
}

/// Runs [`grid_accumulate`] for `nd = 16 * NC`; `false` where no register kernel fits.
/// Kept out of line: inlined into its caller, the same instructions ran about 7% slower
/// (medians of 0.247 against 0.230 ms per QVGA grid frame, `stereopilot bench`).
///
/// # Safety
/// The CPU must support AVX2.
#[target_feature(enable = "avx2")]
#[inline(never)]
pub(crate) unsafe fn grid_row<C: PixelCost>(
    acc: &mut [u16],
    (n, nd, dmin, w): (usize, usize, usize, usize),
    l: &[C::Px],
    rev: &[C::Px],
) -> bool {
    if !C::HAS_COST16 || !nd.is_multiple_of(16) {
        return false;
    }
    let shape = (n, dmin, w);
    macro_rules! go {
        ($($nc:literal)*) => {
            match nd / 16 {
                $($nc => unsafe { grid_accumulate::<C, $nc>(acc, shape, l, rev) },)*
                _ => return false,
            }
        };
    }
    go!(1 2 3 4 5 6 7 8);
    true
}
