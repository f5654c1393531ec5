//! The register kernels of the fused dense row pass ([`super::select_row`]), written once over
//! the lane vectors of [`crate::base::lanes`] and instantiated for AVX2 and NEON (and, in the
//! tests, the portable vectors), for disparity counts that are whole chunks of 16
//! (`nd = 16 * NC`, `NC <= MAX_CHUNKS`): each pixel's running window sums slide along the row
//! over the `u16` column sums in registers, `u16` where the window's bound fits and `u32`
//! where it does not (one kernel, [`select_row_in`], for both), and the pixel selects from
//! them at once. Other shapes run the portable [`super::select_row`] kernel,
//! which gives the same bits.
//!
//! The column sums' update that feeds it ([`slide_u16`]) is here too, over the same lanes,
//! with the cost's own 16-lane kernel ([`PixelCost::cost16`]).

use crate::base::disparity::INVALID;
use crate::base::lanes::{Dwords, Isa, Lanes};
use crate::base::params::{PostParams, Subpixel};
use crate::cost::PixelCost;
use crate::prepare::rows::RowPair;
use crate::select::{Lane, argmin, select_with};

/// Largest whole-chunk count with a register kernel (128 disparities).
pub(crate) const MAX_CHUNKS: usize = 8;

/// The first lane of `cur` holding its minimum.
#[inline(always)]
fn first_min<V: Lanes>(cur: &[V]) -> usize {
    let m = cur[1..].iter().fold(cur[0], |m, &c| m.min(c)).hmin_splat();
    for (j, c) in cur.iter().enumerate() {
        if let Some(i) = c.first_eq(m) {
            return V::N * j + i;
        }
    }
    unreachable!("the minimum is a lane")
}

/// `V::N` lanes of `p` (at least that long: a panic otherwise).
#[inline(always)]
fn load<V: Lanes>(p: &[V::E]) -> V {
    assert!(p.len() >= V::N);
    // SAFETY: `p` holds at least `N` lanes.
    unsafe { V::load(p.as_ptr()) }
}

/// `V::N` `u16` column sums of `p`, widened to `V`'s `u32` lanes.
#[inline(always)]
fn load_words<V: Dwords>(p: &[u16]) -> V {
    assert!(p.len() >= V::N);
    // SAFETY: `p` holds at least `N` `u16`s.
    unsafe { V::load_words(p.as_ptr()) }
}

/// The row pass with each pixel's window sums in `NV` vectors of `V`, `nd = V::N * NV`:
/// `u16` lanes where the window's bound fits, else `u32` lanes over the `u16` column sums.
/// `load` reads `V::N` column sums into a vector.
#[inline(always)]
fn select_row_in<V: Lanes, const NV: usize>(
    cs: &[u16],
    w: usize,
    (rad, dmin): (usize, usize),
    post: &PostParams,
    row: &mut [f32],
    load: impl Fn(&[u16]) -> V,
) where
    V::E: Lane,
{
    let n = V::N;
    let nd = n * NV;
    let first = (dmin + rad).min(w);
    row[..first].fill(INVALID);
    if rad >= w {
        return;
    }
    let mut cur = [V::splat(V::E::default()); NV];
    for x in 0..=(2 * rad).min(w - 1) {
        for (j, c) in cur.iter_mut().enumerate() {
            *c = c.add(load(&cs[x * nd + n * j..]));
        }
    }
    let mut buf = [V::E::default(); 16 * MAX_CHUNKS];
    let plain = post.uniqueness == 0 && post.subpixel == Subpixel::None;
    for x in rad..w {
        if x > rad {
            let g = &cs[(x - rad - 1) * nd..(x - rad) * nd];
            if x + rad < w {
                let a = &cs[(x + rad) * nd..(x + rad + 1) * nd];
                for (j, c) in cur.iter_mut().enumerate() {
                    *c = c.add(load(&a[n * j..])).sub(load(&g[n * j..]));
                }
            } else {
                for (j, c) in cur.iter_mut().enumerate() {
                    *c = c.sub(load(&g[n * j..]));
                }
            }
        }
        if x < first {
            continue;
        }
        // Pixel x searches k <= x - rad - dmin only.
        let searched = (x + 1 - rad - dmin).min(nd);
        if plain && searched == nd {
            // Winner-take-all alone: the first lane equal to the minimum.
            row[x] = (dmin + first_min(&cur)) as f32;
            continue;
        }
        for (j, &c) in cur.iter().enumerate() {
            let b = &mut buf[n * j..n * j + n];
            // SAFETY: `b` holds `N` lanes.
            unsafe { c.store(b.as_mut_ptr()) };
        }
        let curve = &buf[..searched];
        let m = if searched == nd {
            let k = first_min(&cur);
            Some((buf[k], k))
        } else {
            argmin(curve)
        };
        row[x] = select_with(curve, post, m).map_or(INVALID, |(_, pos)| dmin as f32 + pos);
    }
}

/// Runs [`select_row_in`] on `S`'s vectors for `nd = 16 * NC`, in `u16` lanes (`narrow`)
/// or `u32`; `false` where no register kernel fits `nd`.
#[inline(always)]
pub(crate) fn select_row<S: Isa>(
    cs: &[u16],
    (w, nd): (usize, usize),
    rd: (usize, usize),
    post: &PostParams,
    narrow: bool,
    row: &mut [f32],
) -> bool {
    macro_rules! go {
        ($($nc:literal)*) => {
            match nd / 16 {
                $($nc if narrow => S::enter(|| {
                    select_row_in::<S::U16, $nc>(cs, w, rd, post, row, load::<S::U16>)
                }),
                  $nc => S::enter(|| {
                    select_row_in::<S::U32, { 2 * $nc }>(cs, w, rd, post, row, load_words::<S::U32>)
                }),)*
                _ => return false,
            }
        };
    }
    if !nd.is_multiple_of(16) {
        return false;
    }
    // The match arms: 1 ..= MAX_CHUNKS.
    const _: () = assert!(MAX_CHUNKS == 8);
    go!(1 2 3 4 5 6 7 8);
    true
}

/// `V::N` lanes into `p` (at least that long: a panic otherwise).
#[inline(always)]
fn store<V: Lanes>(p: &mut [V::E], v: V) {
    assert!(p.len() >= V::N);
    // SAFETY: `p` holds at least `N` lanes.
    unsafe { v.store(p.as_mut_ptr()) }
}

/// `colsum[x][k] += cost(la[x], ra[..]) - cost(ls[x], rs[..])` in `u16` lanes (wrapping),
/// either row optional; with `SET` (and no `sub`), `colsum[x][k] = cost(la[x], ra[..])`.
/// For `nd` a multiple of 16 and a cost with [`PixelCost::HAS_COST16`] (asserted): where
/// a row enters and one leaves, pairs of vectors take the cost's `delta32` (on AVX2, SAD's
/// two rows subtracted by one `vpmaddubsw`).
#[inline(always)]
pub(crate) fn slide_u16<S: Isa, C: PixelCost, const SET: bool>(
    colsum: &mut [u16],
    nd: usize,
    dmin: usize,
    add: RowPair<C::Px>,
    sub: RowPair<C::Px>,
) {
    assert!(C::HAS_COST16 && nd > 0 && nd.is_multiple_of(16));
    let w = colsum.len() / nd;
    fn at<'a, T: Copy>(
        x: usize,
        base: usize,
        nd: usize,
        rows: RowPair<'a, T>,
    ) -> Option<(T, &'a [[T; 16]])> {
        rows.map(|(l, r)| (l[x], r[base..base + nd].as_chunks::<16>().0))
    }
    for (x, cs) in colsum.chunks_exact_mut(nd).enumerate() {
        let base = w - 1 - x + dmin;
        match (at(x, base, nd, add), at(x, base, nd, sub)) {
            (Some((l, r)), None) if SET => {
                for (c, r) in cs.chunks_exact_mut(16).zip(r) {
                    store(c, S::widen_costs(C::cost16::<S>(l, r)));
                }
            }
            (Some((l, r)), Some((l0, r0))) => {
                let pairs = nd / 32;
                let (r2, r02) = (r.as_flattened(), r0.as_flattened());
                let (r2, r02) = (r2.as_chunks::<32>().0, r02.as_chunks::<32>().0);
                for ((c, r), r0) in cs.chunks_exact_mut(32).zip(r2).zip(r02) {
                    let [d0, d1] = C::delta32::<S>(l, r, l0, r0);
                    let (c0, c1) = c.split_at_mut(16);
                    store(c0, load::<S::U16>(c0).add(d0));
                    store(c1, load::<S::U16>(c1).add(d1));
                }
                let (cs, r, r0) = (&mut cs[32 * pairs..], &r[2 * pairs..], &r0[2 * pairs..]);
                for ((c, r), r0) in cs.chunks_exact_mut(16).zip(r).zip(r0) {
                    let v = S::add_costs(load(c), C::cost16::<S>(l, r));
                    store(c, S::sub_costs(v, C::cost16::<S>(l0, r0)));
                }
            }
            (Some((l, r)), None) => {
                for (c, r) in cs.chunks_exact_mut(16).zip(r) {
                    store(c, S::add_costs(load(c), C::cost16::<S>(l, r)));
                }
            }
            (None, Some((l0, r0))) => {
                for (c, r0) in cs.chunks_exact_mut(16).zip(r0) {
                    store(c, S::sub_costs(load(c), C::cost16::<S>(l0, r0)));
                }
            }
            (None, None) => {}
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::base::lanes::scalar::Scalar;
    use proptest::prelude::*;

    /// Each pixel's window sums over the clipped window (wrapping in `u16` where `narrow`),
    /// cut to the disparities it searches, and selected: what the kernels compute.
    fn naive(
        cs: &[u16],
        (w, nd): (usize, usize),
        (rad, dmin): (usize, usize),
        post: &PostParams,
        narrow: bool,
    ) -> Vec<f32> {
        let first = (dmin + rad).min(w);
        (0..w)
            .map(|x| {
                if x < first {
                    return INVALID;
                }
                let xs = x.saturating_sub(rad)..(x + rad + 1).min(w);
                let searched = (x + 1 - rad - dmin).min(nd);
                let sum = |k: usize| xs.clone().map(move |c| cs[c * nd + k] as u32);
                let pick = |p: Option<(usize, f32)>| p.map_or(INVALID, |(_, d)| dmin as f32 + d);
                if narrow {
                    let curve: Vec<u16> = (0..searched)
                        .map(|k| sum(k).fold(0u16, |a, v| a.wrapping_add(v as u16)))
                        .collect();
                    pick(select_with(&curve, post, argmin(&curve)))
                } else {
                    let curve: Vec<u32> = (0..searched).map(|k| sum(k).sum()).collect();
                    pick(select_with(&curve, post, argmin(&curve)))
                }
            })
            .collect()
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(96))]

        /// The register kernels, on the portable vectors (so on every target), select what
        /// the window sums select, and on other instruction sets the same bits (the
        /// matcher's property tests).
        #[test]
        fn the_register_kernels_select_what_the_window_sums_do(
            w in 1usize..40,
            chunks in 1usize..=MAX_CHUNKS,
            rad in 0usize..5,
            dmin in 0usize..4,
            narrow in any::<bool>(),
            small in any::<bool>(),
            uniqueness in prop_oneof![Just(0u32), 1u32..30],
            subpixel in prop_oneof![Just(Subpixel::None), Just(Subpixel::Parabola)],
            seed in any::<u64>(),
        ) {
            let nd = 16 * chunks;
            let mut state = seed | 1;
            // Small costs make ties, large ones wrap the narrow sums.
            let cs: Vec<u16> = (0..w * nd)
                .map(|_| {
                    state ^= state << 13;
                    state ^= state >> 7;
                    state ^= state << 17;
                    if small { (state % 4) as u16 } else { state as u16 }
                })
                .collect();
            let post = PostParams { uniqueness, subpixel, ..PostParams::default() };
            let mut row = vec![0.0; w];
            let ran = select_row::<Scalar>(&cs, (w, nd), (rad, dmin), &post, narrow, &mut row);
            prop_assert!(ran);
            let want = naive(&cs, (w, nd), (rad, dmin), &post, narrow);
            prop_assert_eq!(row.iter().map(|d| d.to_bits()).collect::<Vec<_>>(),
                want.iter().map(|d| d.to_bits()).collect::<Vec<_>>());
        }
    }

    #[test]
    fn only_whole_chunks_up_to_the_largest_have_a_register_kernel() {
        let post = PostParams::default();
        let mut row = vec![0.0; 4];
        for nd in [8, 24, 16 * MAX_CHUNKS + 16] {
            let cs = vec![0; 4 * nd];
            assert!(!select_row::<Scalar>(
                &cs,
                (4, nd),
                (1, 0),
                &post,
                true,
                &mut row
            ));
        }
    }
}
