//! The matcher's SGM aggregation, one image row at a time, fused with the stages around it.
//!
//! [`super::Aggregator`] is the general, public stage: a whole `u16` volume in, a whole
//! aggregated volume out. The matcher does not need either volume whole. It runs:
//!
//! * a **forward pass**, top to bottom, in step with the window costs: each row's costs are
//!   normalised into a `u8` row of the cost volume and at once aggregated along the paths
//!   arriving from the left, the top (and the two upper diagonals), their sum written to the
//!   `u16` partial aggregate;
//! * a **backward pass**, bottom to top: the paths from the right, the bottom (and the two
//!   lower diagonals) are added into the partial aggregate's row, which is then final, so
//!   the matcher selects that row's disparities while it is still in cache.
//!
//! The recurrence is the one of [`crate::sgm`] (and its reference), bit for bit. What differs
//! is the layout, chosen so that every inner loop runs over whole chunks of 16 `u16` lanes
//! with no scalar ends and no branches:
//!
//! * each pixel's disparities are padded to `np`, a multiple of 16; lanes `k >= ndisp` hold
//!   cost 0 and are forced to [`PAD`] after each step, so they never win a minimum;
//! * each path's per-pixel state `L` is stored as `[PAD, L_0 .. L_{np-1}, PAD]`, so the
//!   neighbours `k - 1` and `k + 1` are plain shifted loads, and the missing neighbours at the
//!   ends cost `PAD + p1`, more than the jump `min L + p2` (the bound checked at
//!   construction keeps every real `L <= 63 + p2 <= 16383`, so `PAD + p1` does not wrap and
//!   exceeds `min + p2 <= 32766`);
//! * row-to-row paths double-buffer their row state, so a step never reads what it wrote.
//!
//! The kernels ([`super::kernels`]), each written once over the lane vectors and bit-exact
//! with the portable path-by-path one:
//!
//! * **narrow** (where vectors are fused: AVX2 on x86-64, NEON on aarch64; see
//!   [`RowSgm::narrow_fits`]): with the default penalties every `L` fits a byte, so the
//!   states run in `u8` lanes, 32 disparities per vector; the horizontal path, a chain from
//!   pixel to pixel, keeps its state in registers; the backward pass finds each pixel's
//!   winner on the way ([`RowSgm::winners`]);
//! * **wide** `u16` kernels for other penalties and shapes: both paths of a 4-path pass in
//!   one sweep, or one path at a time for 8 paths (and everywhere on the portable
//!   vectors, which the compiler vectorises for the target).

pub(crate) use crate::aggregate::sgm::chunks::{LANES, Pen};
use crate::aggregate::sgm::chunks::{Vert, Vert8};
use crate::aggregate::sgm::kernels;
use crate::base::error::bytes_of;
use crate::base::lanes::Isa;
#[cfg(target_arch = "x86_64")]
use crate::base::lanes::avx2::Avx2;
#[cfg(target_arch = "aarch64")]
use crate::base::lanes::neon::Neon;
use crate::base::lanes::scalar::Scalar;
use crate::base::sgm_params::SGM_MAX_COST;
use crate::base::sgm_params::{Paths, SgmParams};

/// The value of padding lanes and of the missing neighbours beyond `0..ndisp`.
const PAD: u16 = 0x7fff;

/// The padding value of the `u8` path states ([`RowSgm`]'s narrow kernel).
const PAD8: u8 = u8::MAX;

/// `ndisp` rounded up to whole chunks.
pub(crate) fn padded(nd: usize) -> usize {
    nd.div_ceil(LANES) * LANES
}

/// The row state of one row-to-row path: two rows of `[PAD, L.., PAD]` pixels and their
/// minima, the previous row's and the one being written.
#[derive(Debug)]
struct RowState {
    l: [Vec<u16>; 2],
    mins: [Vec<u16>; 2],
}

impl RowState {
    fn new(w: usize, np: usize) -> Self {
        Self {
            l: std::array::from_fn(|_| vec![PAD; w * (np + 2)]),
            mins: std::array::from_fn(|_| vec![0; w]),
        }
    }
}

/// Scratch of the fused aggregation, for one image size.
#[derive(Debug)]
pub(crate) struct RowSgm {
    w: usize,
    np: usize,
    /// `0` for lanes `k < ndisp`, [`PAD`] for the padding lanes.
    tail: Vec<u16>,
    /// Vertical, then the two diagonal paths.
    rows: [RowState; 3],
    /// The horizontal path's previous and current pixel.
    line: [Vec<u16>; 2],
    /// Which buffer of each [`RowState`] holds the previous row.
    prev: usize,
    /// A padded pixel of zeros: a path's start is a step from it (`L = C + 0 - 0`), in the
    /// fused 4-path rows.
    zeros: Vec<u16>,
    /// Whether the NEON kernels run (aarch64, unless [`RowSgm::use_portable_kernels`]).
    neon: bool,
    /// The narrow kernel's `u8` states: [`Self::tail`], the row paths' two rows and a pixel
    /// of zeros, padded with [`PAD8`] (the horizontal path's state stays in registers).
    narrow: Narrow,
}

/// The `u8` path states of the narrow kernel (see [`RowSgm::narrow_fits`]).
#[derive(Debug)]
struct Narrow {
    tail: Vec<u8>,
    /// The vertical and the two diagonal paths' rows (the diagonals' only for 8 paths).
    rows: [[Vec<u8>; 2]; 3],
    zeros: Vec<u8>,
    /// The backward pass's winners, `k` per pixel (see [`RowSgm::winners`]).
    best: Vec<u16>,
    /// Whether `best` holds the last row's winners.
    fused: bool,
}

/// Which pass, and with it which paths.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Pass {
    /// Top to bottom: from the left, the top, the top-left and the top-right.
    Forward,
    /// Bottom to top: from the right, the bottom, the bottom-right and the bottom-left.
    Backward,
}

impl RowSgm {
    /// The bytes [`RowSgm::new`] allocates for rows of `w` pixels (what grows with `w`): six
    /// `u16` path states and their minima, six `u8` ones, the winners.
    pub(crate) fn bytes(w: u64, nd: u64) -> u64 {
        // In `u64`: a memory estimate may ask about sizes a 32-bit `usize` cannot hold.
        let state = nd
            .div_ceil(LANES as u64)
            .saturating_mul(LANES as u64)
            .saturating_add(2);
        bytes_of::<u16>(w.saturating_mul(state).saturating_mul(6))
            .saturating_add(bytes_of::<u16>(w.saturating_mul(6)))
            .saturating_add(w.saturating_mul(state).saturating_mul(6))
            .saturating_add(bytes_of::<u16>(w))
    }

    pub(crate) fn new(w: usize, nd: usize) -> Self {
        let np = padded(nd);
        Self {
            w,
            np,
            tail: (0..np).map(|k| if k < nd { 0 } else { PAD }).collect(),
            rows: std::array::from_fn(|_| RowState::new(w, np)),
            line: std::array::from_fn(|_| vec![PAD; np + 2]),
            prev: 0,
            zeros: vec![0; np + 2],
            neon: cfg!(target_arch = "aarch64"),
            narrow: Narrow {
                tail: (0..np).map(|k| if k < nd { 0 } else { PAD8 }).collect(),
                rows: std::array::from_fn(|_| std::array::from_fn(|_| vec![PAD8; w * (np + 2)])),
                best: vec![0; w],
                fused: false,
                zeros: vec![0; np + 2],
            },
        }
    }

    /// Whether the aggregation (4 or 8 paths) may keep its path states in `u8` lanes, 32 per
    /// AVX2 vector instead of 16: every real `L <= SGM_MAX_COST + p2` (module docs), so with
    /// `p2 <= 191` all of them are at most 254 and the padding value 255 still exceeds
    /// every jump `min L + p2 <= 254` (a neighbour's `L + p1` saturating at 255 then never
    /// wins either, as its exact value would not). The same values as the `u16` lanes,
    /// bit for bit; `np` must be one to four whole 32-lane vectors (the horizontal path's
    /// pixel is held in registers).
    fn narrow_fits(&self, params: &SgmParams) -> bool {
        self.np.is_multiple_of(2 * LANES)
            && self.np <= 8 * LANES
            && SGM_MAX_COST + params.p2 < PAD8 as u16
    }

    /// Runs the portable kernels even where NEON ones exist (results are identical).
    pub(crate) fn use_portable_kernels(&mut self) {
        self.neon = false;
    }

    /// Whether the NEON kernels run (for the stages fused with this one).
    pub(crate) fn neon(&self) -> bool {
        self.neon
    }

    /// Aggregates one row of costs (`[x][np]`, `u8`) along the pass's paths into `out`
    /// (`[x][np]`, `u16`): the forward pass writes the paths' sum, the backward pass writes
    /// `fwd` (the forward pass's sum of the row) plus its paths' sum. `first` is the pass's
    /// first row, where the row-to-row paths start.
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn row(
        &mut self,
        params: &SgmParams,
        pass: Pass,
        first: bool,
        cost: &[u8],
        fwd: &[u16],
        out: &mut [u16],
        avx2: bool,
    ) {
        debug_assert!(pass == Pass::Forward || fwd.len() == out.len());
        #[cfg(target_arch = "aarch64")]
        if self.neon {
            return self.row_impl::<Neon, true>(params, pass, first, cost, fwd, out);
        }
        #[cfg(target_arch = "x86_64")]
        if avx2 {
            // SAFETY: `avx2` is only set when the CPU supports AVX2.
            return unsafe { self.row_avx2(params, pass, first, cost, fwd, out) };
        }
        let _ = avx2;
        self.row_impl::<Scalar, false>(params, pass, first, cost, fwd, out)
    }

    /// [`RowSgm::row`] on the AVX2 kernels.
    ///
    /// # Safety
    ///
    /// The CPU must support AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn row_avx2(
        &mut self,
        params: &SgmParams,
        pass: Pass,
        first: bool,
        cost: &[u8],
        fwd: &[u16],
        out: &mut [u16],
    ) {
        self.row_impl::<Avx2, true>(params, pass, first, cost, fwd, out)
    }

    /// After a backward [`RowSgm::row`], each pixel's winner over all `ndisp` disparities (the
    /// smallest `k` of the minimum total), where the kernel found it on the way; `None` where
    /// it did not (the caller selects from the row then).
    pub(crate) fn winners(&self) -> Option<&[u16]> {
        self.narrow.fused.then_some(&self.narrow.best[..])
    }

    /// [`RowSgm::row`] on `S`'s vectors: with `FUSED` the narrow kernel where it fits and
    /// both 4-path paths in one sweep, else path by path.
    #[inline(always)]
    fn row_impl<S: Isa, const FUSED: bool>(
        &mut self,
        params: &SgmParams,
        pass: Pass,
        first: bool,
        cost: &[u8],
        fwd: &[u16],
        out: &mut [u16],
    ) {
        let (w, np) = (self.w, self.np);
        let pen = Pen {
            p1: params.p1,
            p2: params.p2,
        };
        let diagonals = params.paths == Paths::Eight;
        let (cur, prev) = (1 - self.prev, self.prev);
        self.prev = cur;
        self.narrow.fused = false;
        if FUSED && self.narrow_fits(params) {
            let Narrow {
                tail,
                rows,
                zeros,
                best,
                fused,
            } = &mut self.narrow;
            // The winner comes with the backward pass for 4 paths and up to 64 disparities.
            *fused = pass == Pass::Backward && !diagonals && np <= 4 * LANES;
            let mut states = rows.iter_mut().zip(&mut self.rows).map(|(l, m)| {
                let (l_prev, l_cur) = split(l, prev);
                let (m_prev, m_cur) = split(&mut m.mins, prev);
                Vert8 {
                    l_prev,
                    m_prev,
                    l_cur,
                    m_cur,
                }
            });
            let r = std::array::from_fn(|_| states.next().expect("three row paths"));
            let k = (&tail[..], &zeros[..], pen, first, &mut best[..]);
            let fwd = if pass == Pass::Forward { &[][..] } else { fwd };
            let vectors = np / (2 * LANES);
            match (pass == Pass::Forward, diagonals) {
                (true, false) => narrow::<S, true, false>(vectors, k, r, cost, fwd, out),
                (false, false) => narrow::<S, false, false>(vectors, k, r, cost, fwd, out),
                (true, true) => narrow::<S, true, true>(vectors, k, r, cost, fwd, out),
                (false, true) => narrow::<S, false, true>(vectors, k, r, cost, fwd, out),
            }
            return;
        }
        if pass == Pass::Backward {
            out.copy_from_slice(fwd);
        }
        if FUSED && !diagonals {
            let [vert, ..] = &mut self.rows;
            let (l_prev, l_cur) = split(&mut vert.l, prev);
            let (m_prev, m_cur) = split(&mut vert.mins, prev);
            let v = Vert {
                l_prev,
                m_prev,
                l_cur,
                m_cur,
            };
            let (tail, zeros, line) = (&self.tail, &self.zeros, self.line.each_mut());
            S::enter(|| match pass {
                Pass::Forward => {
                    kernels::row4::<S, true>(w, np, pen, first, tail, zeros, line, v, cost, out)
                }
                Pass::Backward => {
                    kernels::row4::<S, false>(w, np, pen, first, tail, zeros, line, v, cost, out)
                }
            });
            return;
        }
        let Self {
            tail,
            rows,
            line: [la, lb],
            ..
        } = self;
        let tail = &tail[..np];
        let (mut hp, mut hc) = (&mut la[..], &mut lb[..]);
        let mut hmin = 0;
        let st = np + 2;
        let [vert, da, db] = rows;
        let (vl_prev, vl_cur) = split(&mut vert.l, prev);
        let (vm_prev, vm_cur) = split(&mut vert.mins, prev);
        let (al_prev, al_cur) = split(&mut da.l, prev);
        let (am_prev, am_cur) = split(&mut da.mins, prev);
        let (bl_prev, bl_cur) = split(&mut db.l, prev);
        let (bm_prev, bm_cur) = split(&mut db.mins, prev);
        let forward = pass == Pass::Forward;
        for i in 0..w {
            let x = if forward { i } else { w - 1 - i };
            let c = &cost[x * np..(x + 1) * np];
            let o = &mut out[x * np..(x + 1) * np];
            // Along the row: the previous pixel of the scan.
            let prev_h = (i > 0).then_some((&*hp, hmin));
            hmin = if forward {
                kernels::path::<S, true>(c, prev_h, pen, tail, hc, o)
            } else {
                kernels::path::<S, false>(c, prev_h, pen, tail, hc, o)
            };
            std::mem::swap(&mut hp, &mut hc);
            // Down (up) the image: the same pixel of the previous row.
            let px = |x: usize| x * st..(x + 1) * st;
            let prev_v = (!first).then(|| (&vl_prev[px(x)], vm_prev[x]));
            vm_cur[x] = kernels::path::<S, false>(c, prev_v, pen, tail, &mut vl_cur[px(x)], o);
            if diagonals {
                // Path a comes from x - 1 forward (top-left) and x + 1 backward (bottom-right);
                // path b the other way round.
                let (from_a, from_b) = if forward {
                    (x.checked_sub(1), (x + 1 < w).then_some(x + 1))
                } else {
                    ((x + 1 < w).then_some(x + 1), x.checked_sub(1))
                };
                for (q, l_prev, m_prev, l_cur, m_cur) in [
                    (from_a, al_prev, am_prev, &mut *al_cur, &mut *am_cur),
                    (from_b, bl_prev, bm_prev, &mut *bl_cur, &mut *bm_cur),
                ] {
                    let prev_d = q.filter(|_| !first).map(|q| (&l_prev[px(q)], m_prev[q]));
                    m_cur[x] =
                        kernels::path::<S, false>(c, prev_d, pen, tail, &mut l_cur[px(x)], o);
                }
            }
        }
    }
}

/// The narrow kernel for `vectors` (1 to 4) 32-lane vectors a pixel, each its own function.
fn narrow<S: Isa, const FORWARD: bool, const DIAG: bool>(
    vectors: usize,
    k: (&[u8], &[u8], Pen, bool, &mut [u16]),
    r: [Vert8; 3],
    cost: &[u8],
    fwd: &[u16],
    out: &mut [u16],
) {
    use kernels::row_u8;
    match vectors {
        1 => S::enter(|| row_u8::<S, FORWARD, 1, DIAG>(k, r, cost, fwd, out)),
        2 => S::enter(|| row_u8::<S, FORWARD, 2, DIAG>(k, r, cost, fwd, out)),
        3 => S::enter(|| row_u8::<S, FORWARD, 3, DIAG>(k, r, cost, fwd, out)),
        _ => S::enter(|| row_u8::<S, FORWARD, 4, DIAG>(k, r, cost, fwd, out)),
    }
}

/// The two buffers of a double-buffered pair: `(previous, current)`.
fn split<T>(pair: &mut [Vec<T>; 2], prev: usize) -> (&[T], &mut [T]) {
    let [a, b] = pair;
    if prev == 0 { (a, b) } else { (b, a) }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// Both passes over a `w` x `h` volume on `S`'s vectors, fused or path by path: each
    /// row's total and (fused backward rows) the winners.
    fn aggregate<S: Isa, const FUSED: bool>(
        params: &SgmParams,
        (w, h, nd): (usize, usize, usize),
        cost: &[u8],
    ) -> (Vec<u16>, Vec<Option<Vec<u16>>>) {
        let np = padded(nd);
        let row = w * np;
        let (mut fwd, mut total) = (vec![0u16; h * row], vec![0u16; h * row]);
        let mut agg = RowSgm::new(w, nd);
        for y in 0..h {
            let (c, o) = (
                &cost[y * row..(y + 1) * row],
                &mut fwd[y * row..(y + 1) * row],
            );
            agg.row_impl::<S, FUSED>(params, Pass::Forward, y == 0, c, &[], o);
        }
        let mut winners = vec![None; h];
        for y in (0..h).rev() {
            let c = &cost[y * row..(y + 1) * row];
            let (f, o) = (
                &fwd[y * row..(y + 1) * row],
                &mut total[y * row..(y + 1) * row],
            );
            agg.row_impl::<S, FUSED>(params, Pass::Backward, y + 1 == h, c, f, o);
            winners[y] = agg.winners().map(<[u16]>::to_vec);
        }
        (total, winners)
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(128))]

        /// The fused kernels (narrow `u8` lanes where the penalties fit, both 4-path paths
        /// in one sweep otherwise) on the portable vectors give what the path-by-path
        /// kernel does, and the winners they find are each pixel's first minimum: so they
        /// are checked on every target, not only where AVX2 or NEON runs them.
        #[test]
        fn the_fused_kernels_aggregate_what_the_path_by_path_one_does(
            w in 1usize..9,
            h in 1usize..6,
            // Often a shape whose winners the narrow kernel finds (up to 64 disparities).
            nd in prop_oneof![1usize..=128, 17usize..=64],
            p1 in 1u16..40,
            extra in prop_oneof![0u16..150, 150u16..400],
            eight in any::<bool>(),
            seed in any::<u64>(),
        ) {
            let params = SgmParams {
                p1,
                p2: p1 + extra,
                paths: if eight { Paths::Eight } else { Paths::Four },
            };
            let np = padded(nd);
            let mut state = seed | 1;
            let cost: Vec<u8> = (0..w * h * np)
                .map(|i| {
                    state ^= state << 13;
                    state ^= state >> 7;
                    state ^= state << 17;
                    if i % np < nd { (state % 64) as u8 } else { 0 }
                })
                .collect();
            let shape = (w, h, nd);
            let (fused, winners) = aggregate::<Scalar, true>(&params, shape, &cost);
            let (plain, none) = aggregate::<Scalar, false>(&params, shape, &cost);
            // The padding lanes differ (`PAD8` sums against `PAD` sums) and are never read.
            let real = |t: &[u16]| -> Vec<u16> {
                t.chunks(np).flat_map(|p| p[..nd].to_vec()).collect()
            };
            prop_assert_eq!(real(&fused), real(&plain));
            prop_assert!(none.iter().all(Option::is_none));
            for (y, best) in winners.iter().enumerate() {
                let Some(best) = best else { continue };
                for x in 0..w {
                    let t = &plain[(y * w + x) * np..][..nd];
                    let first = (0..nd).min_by_key(|&k| (t[k], k)).unwrap();
                    prop_assert_eq!(best[x] as usize, first);
                }
            }
        }
    }
}
