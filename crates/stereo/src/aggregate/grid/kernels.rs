//! The register kernel of the grid's row accumulation ([`grid`](super)), written once over
//! the lane vectors of [`crate::base::lanes`] and run on AVX2 and NEON, for disparity counts
//! that are whole vectors of 16 (`nd = 16 * NC`, `NC <= 8`), with the cost's own 16-lane
//! kernel ([`PixelCost::cost16`]). Other shapes run the portable [`super`] kernel, which
//! gives the same bits.

use crate::base::lanes::{Isa, Lanes};
use crate::cost::PixelCost;

/// The grid's row accumulation with each block's `NC` vectors of `u16` sums in registers
/// across its columns: `acc[bx][k] += cost(l[x], rev[w - 1 - x + min + k])`.
#[inline(always)]
fn accumulate<S: Isa, C: PixelCost, const NC: usize>(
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
        let a: &mut [[u16; 16]; NC] = a.as_chunks_mut::<16>().0.try_into().expect("NC vectors");
        let mut v = [S::U16::splat(0); NC];
        for (v, a) in v.iter_mut().zip(a.iter()) {
            // SAFETY: each chunk holds 16 lanes.
            *v = unsafe { S::U16::load(a.as_ptr()) };
        }
        for (x, &lx) in (x0..).zip(&l[x0..x1]) {
            let base = w - 1 - x + dmin;
            let r = rev[base..base + nd].as_chunks::<16>().0;
            for (v, r) in v.iter_mut().zip(r) {
                *v = S::add_costs(*v, C::cost16::<S>(lx, r));
            }
        }
        for (a, v) in a.iter_mut().zip(v) {
            // SAFETY: each chunk holds 16 lanes.
            unsafe { v.store(a.as_mut_ptr()) };
        }
    }
}

/// Runs [`accumulate`] for `nd = 16 * NC` on `S`'s vectors; `false` where no register
/// kernel fits. Entered as a function of its own ([`Isa::enter`]): inlined into its caller,
/// the same AVX2 instructions ran about 7% slower (medians of 0.247 against 0.230 ms per
/// QVGA grid frame, `stereopilot bench`).
#[inline(always)]
pub(crate) fn grid_row<S: Isa, C: PixelCost>(
    acc: &mut [u16],
    (n, nd, dmin, w): (usize, usize, usize, usize),
    l: &[C::Px],
    rev: &[C::Px],
) -> bool {
    if !C::HAS_COST16 || !nd.is_multiple_of(16) {
        return false;
    }
    let shape = (n, dmin, w);
    // One kernel per chunk count, each entered on its own: a closure holding all eight
    // would be too large to inline into the entry, and its intrinsics would stay calls.
    macro_rules! go {
        ($($nc:literal)*) => {
            match nd / 16 {
                $($nc => S::enter(|| accumulate::<S, C, $nc>(acc, shape, l, rev)),)*
                _ => return false,
            }
        };
    }
    go!(1 2 3 4 5 6 7 8);
    true
}
