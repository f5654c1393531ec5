//! The matcher's SGM aggregation, one image row at a time, fused with the stages around it.
//!
//! [`crate::aggregate::sgm::Aggregator`] is the general, public stage: a whole `u16` volume in, a whole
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
//! The recurrence is the one of [`crate::aggregate::sgm`] (and its reference), bit for bit. What differs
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
//! The kernels, each bit-exact with the portable one (`start` / `step` over chunks, which the
//! compiler vectorises):
//!
//! * **narrow** (x86-64 AVX2, aarch64 NEON; see [`RowSgm::narrow_fits`]): with the default
//!   penalties every `L` fits a byte, so the states run in `u8` lanes, 32 disparities per
//!   AVX2 vector; the horizontal path, a chain from pixel to pixel, keeps its state in
//!   registers; the backward pass finds each pixel's winner on the way
//!   ([`RowSgm::winners`]);
//! * **wide** `u16` kernels for other penalties and shapes: x86-64 AVX2 (`x86`) and aarch64
//!   NEON ([`crate::aggregate::sgm::neon`]), both paths of a 4-path pass in one sweep, or one path at a
//!   time for 8 paths.

#[cfg(any(target_arch = "x86_64", target_arch = "aarch64"))]
use crate::aggregate::sgm::chunks::Vert8;
pub(crate) use crate::aggregate::sgm::chunks::{LANES, Pen};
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
    /// vector kernels' fused 4-path rows.
    #[cfg(any(target_arch = "x86_64", target_arch = "aarch64"))]
    zeros: Vec<u16>,
    /// Whether the NEON kernels run (aarch64, unless [`RowSgm::use_portable_kernels`]).
    neon: bool,
    /// The narrow kernel's `u8` states: [`Self::tail`], the row paths' two rows and a pixel
    /// of zeros, padded with [`PAD8`] (the horizontal path's state stays in registers).
    narrow: Narrow,
}

/// The `u8` path states of the narrow kernel (see [`RowSgm::narrow_fits`]; x86-64 and
/// aarch64 only).
#[derive(Debug)]
#[cfg_attr(
    not(any(target_arch = "x86_64", target_arch = "aarch64")),
    allow(dead_code)
)]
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
    pub(crate) fn new(w: usize, nd: usize) -> Self {
        let np = padded(nd);
        Self {
            w,
            np,
            tail: (0..np).map(|k| if k < nd { 0 } else { PAD }).collect(),
            rows: std::array::from_fn(|_| RowState::new(w, np)),
            line: std::array::from_fn(|_| vec![PAD; np + 2]),
            prev: 0,
            #[cfg(any(target_arch = "x86_64", target_arch = "aarch64"))]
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
    #[cfg_attr(
        not(any(target_arch = "x86_64", target_arch = "aarch64")),
        allow(dead_code)
    )]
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
            return self.row_impl::<false, true>(params, pass, first, cost, fwd, out);
        }
        if avx2 {
            self.row_impl::<true, false>(params, pass, first, cost, fwd, out)
        } else {
            self.row_impl::<false, false>(params, pass, first, cost, fwd, out)
        }
    }

    /// After a backward [`RowSgm::row`], each pixel's winner over all `ndisp` disparities (the
    /// smallest `k` of the minimum total), where the kernel found it on the way; `None` where
    /// it did not (the caller selects from the row then).
    pub(crate) fn winners(&self) -> Option<&[u16]> {
        self.narrow.fused.then_some(&self.narrow.best[..])
    }

    /// [`RowSgm::row`], with the kernels' choice resolved at compile time.
    #[inline(always)]
    fn row_impl<const AVX2: bool, const NEON: bool>(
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
        // The narrow kernel: AVX2 on x86-64, NEON on aarch64.
        #[cfg(any(target_arch = "x86_64", target_arch = "aarch64"))]
        let vector = if cfg!(target_arch = "x86_64") {
            AVX2
        } else {
            NEON
        };
        #[cfg(any(target_arch = "x86_64", target_arch = "aarch64"))]
        if vector && self.narrow_fits(params) {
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
            // SAFETY: `AVX2` is only set when the CPU supports AVX2; NEON is part of the
            // aarch64 baseline.
            unsafe {
                #[cfg(target_arch = "aarch64")]
                use crate::aggregate::sgm::neon::row_u8;
                #[cfg(target_arch = "x86_64")]
                use x86::row_u8;
                match (pass == Pass::Forward, np / (2 * LANES), diagonals) {
                    (true, 1, false) => row_u8::<true, 1, false>(k, r, cost, fwd, out),
                    (true, 2, false) => row_u8::<true, 2, false>(k, r, cost, fwd, out),
                    (true, 3, false) => row_u8::<true, 3, false>(k, r, cost, fwd, out),
                    (true, _, false) => row_u8::<true, 4, false>(k, r, cost, fwd, out),
                    (false, 1, false) => row_u8::<false, 1, false>(k, r, cost, fwd, out),
                    (false, 2, false) => row_u8::<false, 2, false>(k, r, cost, fwd, out),
                    (false, 3, false) => row_u8::<false, 3, false>(k, r, cost, fwd, out),
                    (false, _, false) => row_u8::<false, 4, false>(k, r, cost, fwd, out),
                    (true, 1, true) => row_u8::<true, 1, true>(k, r, cost, fwd, out),
                    (true, 2, true) => row_u8::<true, 2, true>(k, r, cost, fwd, out),
                    (true, 3, true) => row_u8::<true, 3, true>(k, r, cost, fwd, out),
                    (true, _, true) => row_u8::<true, 4, true>(k, r, cost, fwd, out),
                    (false, 1, true) => row_u8::<false, 1, true>(k, r, cost, fwd, out),
                    (false, 2, true) => row_u8::<false, 2, true>(k, r, cost, fwd, out),
                    (false, 3, true) => row_u8::<false, 3, true>(k, r, cost, fwd, out),
                    (false, _, true) => row_u8::<false, 4, true>(k, r, cost, fwd, out),
                }
            }
            return;
        }
        if pass == Pass::Backward {
            out.copy_from_slice(fwd);
        }
        #[cfg(target_arch = "x86_64")]
        if AVX2 && !diagonals {
            let [vert, ..] = &mut self.rows;
            let (vl_prev, vl_cur) = split(&mut vert.l, prev);
            let (vm_prev, vm_cur) = split(&mut vert.mins, prev);
            let [la, lb] = &mut self.line;
            let v = x86::Vert {
                l_prev: vl_prev,
                m_prev: vm_prev,
                l_cur: vl_cur,
                m_cur: vm_cur,
            };
            // SAFETY: `AVX2` is only set when the CPU supports AVX2.
            unsafe {
                match pass {
                    Pass::Forward => x86::row4::<true>(
                        w,
                        np,
                        pen,
                        first,
                        &self.tail,
                        &self.zeros,
                        [la, lb],
                        v,
                        cost,
                        out,
                    ),
                    Pass::Backward => x86::row4::<false>(
                        w,
                        np,
                        pen,
                        first,
                        &self.tail,
                        &self.zeros,
                        [la, lb],
                        v,
                        cost,
                        out,
                    ),
                }
            }
            return;
        }
        #[cfg(target_arch = "aarch64")]
        if NEON && !diagonals {
            use crate::aggregate::sgm::neon as sgm_neon;
            let [vert, ..] = &mut self.rows;
            let (vl_prev, vl_cur) = split(&mut vert.l, prev);
            let (vm_prev, vm_cur) = split(&mut vert.mins, prev);
            let [la, lb] = &mut self.line;
            let v = sgm_neon::Vert {
                l_prev: vl_prev,
                m_prev: vm_prev,
                l_cur: vl_cur,
                m_cur: vm_cur,
            };
            let (tail, zeros) = (&self.tail, &self.zeros);
            // SAFETY: NEON is part of the aarch64 baseline.
            unsafe {
                match pass {
                    Pass::Forward => sgm_neon::row4::<true>(
                        w,
                        np,
                        pen,
                        first,
                        tail,
                        zeros,
                        [la, lb],
                        v,
                        cost,
                        out,
                    ),
                    Pass::Backward => sgm_neon::row4::<false>(
                        w,
                        np,
                        pen,
                        first,
                        tail,
                        zeros,
                        [la, lb],
                        v,
                        cost,
                        out,
                    ),
                }
            }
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
                path::<true, AVX2, NEON>(c, prev_h, pen, tail, hc, o)
            } else {
                path::<false, AVX2, NEON>(c, prev_h, pen, tail, hc, o)
            };
            std::mem::swap(&mut hp, &mut hc);
            // Down (up) the image: the same pixel of the previous row.
            let px = |x: usize| x * st..(x + 1) * st;
            let prev_v = (!first).then(|| (&vl_prev[px(x)], vm_prev[x]));
            vm_cur[x] = path::<false, AVX2, NEON>(c, prev_v, pen, tail, &mut vl_cur[px(x)], o);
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
                        path::<false, AVX2, NEON>(c, prev_d, pen, tail, &mut l_cur[px(x)], o);
                }
            }
        }
    }
}

/// The two buffers of a double-buffered pair: `(previous, current)`.
fn split<T>(pair: &mut [Vec<T>; 2], prev: usize) -> (&[T], &mut [T]) {
    let [a, b] = pair;
    if prev == 0 { (a, b) } else { (b, a) }
}

/// One pixel of a path: [`start`] where the path enters the image (`prev` is `None`), else
/// [`step`] from the previous pixel's padded `L` and its minimum; the AVX2 kernels with
/// `AVX2` (only ever set when the CPU has it), the NEON ones with `NEON` (aarch64 only).
#[inline(always)]
fn path<const ASSIGN: bool, const AVX2: bool, const NEON: bool>(
    cost: &[u8],
    prev: Option<(&[u16], u16)>,
    pen: Pen,
    tail: &[u16],
    l: &mut [u16],
    out: &mut [u16],
) -> u16 {
    #[cfg(target_arch = "x86_64")]
    if AVX2 {
        // SAFETY: `AVX2` is only set when the CPU supports AVX2.
        return unsafe { x86::path::<ASSIGN>(cost, prev, pen, tail, l, out) };
    }
    #[cfg(target_arch = "aarch64")]
    if NEON {
        // SAFETY: NEON is part of the aarch64 baseline.
        return unsafe {
            crate::aggregate::sgm::neon::path::<ASSIGN>(cost, prev, pen, tail, l, out)
        };
    }
    match prev {
        None => start::<ASSIGN>(cost, tail, l, out),
        Some((prev, prev_min)) => step::<ASSIGN>(cost, prev, prev_min, pen, tail, l, out),
    }
}

#[cfg(target_arch = "x86_64")]
mod x86 {
    //! [`super::start`] and [`super::step`] in AVX2 intrinsics: one `u16` vector per chunk,
    //! the minimum by `phminposuw`.
    use super::{LANES, Pen, Vert8};
    use std::arch::x86_64::*;

    /// # Safety
    ///
    /// The CPU must support AVX2. Slice lengths are checked here (a panic, never an
    /// out-of-bounds access): `cost.len()` a multiple of [`LANES`], `tail` and `out` at least
    /// that long, `l` and `prev` at least two longer.
    #[target_feature(enable = "avx2")]
    #[inline]
    pub(super) unsafe fn path<const ASSIGN: bool>(
        cost: &[u8],
        prev: Option<(&[u16], u16)>,
        pen: Pen,
        tail: &[u16],
        l: &mut [u16],
        out: &mut [u16],
    ) -> u16 {
        let np = cost.len();
        assert!(
            np.is_multiple_of(LANES) && tail.len() >= np && out.len() >= np && l.len() >= np + 2
        );
        if let Some((p, _)) = prev {
            assert!(p.len() >= np + 2);
        }
        // SAFETY: every access below is at `o..o + LANES` with `o + LANES <= np` into `cost`,
        // `tail` and `out`, and at `o..o + LANES + 2` into `prev` and `l`: inside the lengths
        // asserted above. Unaligned loads and stores throughout.
        unsafe {
            let (c, t, lp, op) = (
                cost.as_ptr(),
                tail.as_ptr(),
                l.as_mut_ptr(),
                out.as_mut_ptr(),
            );
            let mut mins = _mm256_set1_epi16(-1);
            match prev {
                None => {
                    for o in (0..np).step_by(LANES) {
                        let cv = _mm256_cvtepu8_epi16(_mm_loadu_si128(c.add(o).cast()));
                        let v = _mm256_max_epu16(cv, _mm256_loadu_si256(t.add(o).cast()));
                        _mm256_storeu_si256(lp.add(o + 1).cast(), v);
                        emit::<ASSIGN>(op.add(o), v);
                        mins = _mm256_min_epu16(mins, v);
                    }
                }
                Some((prev, prev_min)) => {
                    let pp = prev.as_ptr();
                    let p1 = _mm256_set1_epi16(pen.p1 as i16);
                    let pm = _mm256_set1_epi16(prev_min as i16);
                    let jump = _mm256_set1_epi16(prev_min.wrapping_add(pen.p2) as i16);
                    for o in (0..np).step_by(LANES) {
                        let below = _mm256_loadu_si256(pp.add(o).cast());
                        let same = _mm256_loadu_si256(pp.add(o + 1).cast());
                        let above = _mm256_loadu_si256(pp.add(o + 2).cast());
                        let best = _mm256_min_epu16(
                            _mm256_min_epu16(same, jump),
                            _mm256_min_epu16(
                                _mm256_add_epi16(below, p1),
                                _mm256_add_epi16(above, p1),
                            ),
                        );
                        let cv = _mm256_cvtepu8_epi16(_mm_loadu_si128(c.add(o).cast()));
                        let v = _mm256_add_epi16(cv, _mm256_sub_epi16(best, pm));
                        let v = _mm256_max_epu16(v, _mm256_loadu_si256(t.add(o).cast()));
                        _mm256_storeu_si256(lp.add(o + 1).cast(), v);
                        emit::<ASSIGN>(op.add(o), v);
                        mins = _mm256_min_epu16(mins, v);
                    }
                }
            }
            let m = _mm_min_epu16(
                _mm256_castsi256_si128(mins),
                _mm256_extracti128_si256(mins, 1),
            );
            _mm_extract_epi16(_mm_minpos_epu16(m), 0) as u16
        }
    }

    /// The vertical path's row state: the previous row's `[PAD, L.., PAD]` pixels and
    /// minima, and the current row's.
    pub(super) struct Vert<'a> {
        pub(super) l_prev: &'a [u16],
        pub(super) m_prev: &'a [u16],
        pub(super) l_cur: &'a mut [u16],
        pub(super) m_cur: &'a mut [u16],
    }

    /// A whole row of the 4-path aggregation (the horizontal and the vertical path of the
    /// pass), both paths in one loop over each pixel's chunks: the cost read once and their
    /// sum written (`FORWARD`) or added to `out` once. A path's first pixel steps from
    /// `zeros` with minimum 0, which gives `L = C` as [`super::start`] does.
    ///
    /// # Safety
    ///
    /// The CPU must support AVX2. Lengths are checked here: `np` a multiple of [`LANES`],
    /// `cost` and `out` `w * np`, `tail` `np`, `zeros`, `line`'s two buffers `np + 2` (zeros
    /// all 0), the vertical state `w * (np + 2)` and `w`.
    #[target_feature(enable = "avx2")]
    #[allow(clippy::too_many_arguments)]
    pub(super) unsafe fn row4<const FORWARD: bool>(
        w: usize,
        np: usize,
        pen: Pen,
        first: bool,
        tail: &[u16],
        zeros: &[u16],
        line: [&mut Vec<u16>; 2],
        v: Vert,
        cost: &[u8],
        out: &mut [u16],
    ) {
        let st = np + 2;
        assert!(np.is_multiple_of(LANES) && np > 0 && tail.len() >= np && zeros.len() >= st);
        assert!(cost.len() >= w * np && out.len() >= w * np);
        assert!(line[0].len() >= st && line[1].len() >= st);
        assert!(v.l_prev.len() >= w * st && v.l_cur.len() >= w * st);
        assert!(v.m_prev.len() >= w && v.m_cur.len() >= w);
        debug_assert!(zeros[..st].iter().all(|&z| z == 0));
        let step = |pp: *const u16, pm: __m256i, jump: __m256i, p1: __m256i, c: __m256i| {
            // SAFETY: `pp..pp + LANES + 2` is inside a padded pixel (the callers' bounds).
            unsafe {
                let below = _mm256_loadu_si256(pp.cast());
                let same = _mm256_loadu_si256(pp.add(1).cast());
                let above = _mm256_loadu_si256(pp.add(2).cast());
                let best = _mm256_min_epu16(
                    _mm256_min_epu16(same, jump),
                    _mm256_min_epu16(_mm256_add_epi16(below, p1), _mm256_add_epi16(above, p1)),
                );
                _mm256_add_epi16(c, _mm256_sub_epi16(best, pm))
            }
        };
        let hmin_of = |m: __m256i| {
            let m = _mm_min_epu16(_mm256_castsi256_si128(m), _mm256_extracti128_si256(m, 1));
            _mm_extract_epi16(_mm_minpos_epu16(m), 0) as u16
        };
        let p1 = _mm256_set1_epi16(pen.p1 as i16);
        let [la, lb] = line;
        let (mut hp, mut hc) = (la.as_mut_ptr(), lb.as_mut_ptr());
        let z = zeros.as_ptr();
        let mut hmin = 0u16;
        // SAFETY: every pointer below is offset within the lengths asserted above: pixel `x <
        // w` at `x * np + o` (`o + LANES <= np`) in `cost`, `out`, at `o..o + LANES + 2` of
        // pixel `x` (stride `np + 2`) in the vertical state, of the line buffers and zeros.
        unsafe {
            let (c0, o0, t) = (cost.as_ptr(), out.as_mut_ptr(), tail.as_ptr());
            let (vlp, vlc) = (v.l_prev.as_ptr(), v.l_cur.as_mut_ptr());
            for i in 0..w {
                let x = if FORWARD { i } else { w - 1 - i };
                let (hprev, hm) = if i == 0 {
                    (z, 0)
                } else {
                    (hp.cast_const(), hmin)
                };
                let (vprev, vm) = if first {
                    (z, 0)
                } else {
                    (vlp.add(x * st), v.m_prev[x])
                };
                let (hpm, vpm) = (_mm256_set1_epi16(hm as i16), _mm256_set1_epi16(vm as i16));
                let hj = _mm256_set1_epi16(hm.wrapping_add(pen.p2) as i16);
                let vj = _mm256_set1_epi16(vm.wrapping_add(pen.p2) as i16);
                let (cp, op) = (c0.add(x * np), o0.add(x * np));
                let vcur = vlc.add(x * st);
                let (mut hms, mut vms) = (_mm256_set1_epi16(-1), _mm256_set1_epi16(-1));
                for o in (0..np).step_by(LANES) {
                    let c = _mm256_cvtepu8_epi16(_mm_loadu_si128(cp.add(o).cast()));
                    let tv = _mm256_loadu_si256(t.add(o).cast());
                    let h = _mm256_max_epu16(step(hprev.add(o), hpm, hj, p1, c), tv);
                    let vv = _mm256_max_epu16(step(vprev.add(o), vpm, vj, p1, c), tv);
                    _mm256_storeu_si256(hc.add(o + 1).cast(), h);
                    _mm256_storeu_si256(vcur.add(o + 1).cast(), vv);
                    let sum = _mm256_add_epi16(h, vv);
                    let sum = if FORWARD {
                        sum
                    } else {
                        _mm256_add_epi16(_mm256_loadu_si256(op.add(o).cast()), sum)
                    };
                    _mm256_storeu_si256(op.add(o).cast(), sum);
                    hms = _mm256_min_epu16(hms, h);
                    vms = _mm256_min_epu16(vms, vv);
                }
                hmin = hmin_of(hms);
                v.m_cur[x] = hmin_of(vms);
                std::mem::swap(&mut hp, &mut hc);
            }
        }
    }

    /// One pass's paths along the row in `u8` lanes (32 disparities per vector, `K` vectors
    /// per pixel): the horizontal and the vertical path, and with `DIAG` the two diagonal
    /// ones (whose previous pixel is the previous row's `x -/+ 1`). For the penalties of
    /// [`super::RowSgm::narrow_fits`]: `L + p1` saturates (at 255, above every jump, so it
    /// never wins, as the exact value would not), the rest is exact. The horizontal path is
    /// a chain from pixel to pixel, so its state stays in registers: the neighbours `k -/+
    /// 1` by `vpalignr` across the vectors (no store then misaligned reload, which would
    /// stall the chain), its minimum by `phminposuw` and broadcast back without leaving the
    /// vector unit. Pairs of paths are summed in `u16` in disparity order: bytes
    /// interleaved by `vpunpck{l,h}bw`, pairs added by `vpmaddubsw`, the 128-bit halves put
    /// back in order; the backward pass adds `fwd`. With 4 paths and up to 64 disparities
    /// (`K <= 2`) the backward pass also writes each pixel's winner to `best`: the minimum
    /// of the keys `total << 6 | k` (every total, padding lanes' `4 x 255` included, is
    /// below 1024, so a key fits 16 bits) is the smallest total at its smallest `k`.
    ///
    /// # Safety
    ///
    /// The CPU must support AVX2. Lengths are checked here, with `np = 32 K`: `cost`, `out`
    /// and (backward) `fwd` `w * np` for `w = out.len() / np`, `tail` `np`, `zeros` `np + 2`
    /// (all 0), each row state used `w * (np + 2)` and `w`.
    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn row_u8<const FORWARD: bool, const K: usize, const DIAG: bool>(
        (tail, zeros, pen, first, best): (&[u8], &[u8], Pen, bool, &mut [u16]),
        rows: [Vert8; 3],
        cost: &[u8],
        fwd: &[u16],
        out: &mut [u16],
    ) {
        const N: usize = 2 * LANES;
        let np = K * N;
        let st = np + 2;
        let w = out.len() / np;
        let used = if DIAG { 3 } else { 1 };
        assert!(K > 0 && tail.len() >= np && zeros.len() >= st);
        assert!(cost.len() >= w * np && (FORWARD || fwd.len() >= w * np));
        for r in &rows[..used] {
            assert!(r.l_prev.len() >= w * st && r.l_cur.len() >= w * st);
            assert!(r.m_prev.len() >= w && r.m_cur.len() >= w);
        }
        debug_assert!(zeros[..st].iter().all(|&z| z == 0));
        let winners = !FORWARD && !DIAG && K <= 2;
        assert!(!winners || best.len() >= w);
        let iota: [__m256i; 4] = std::array::from_fn(|j| {
            let k0 = (j * LANES) as i16;
            _mm256_add_epi16(
                _mm256_set1_epi16(k0),
                _mm256_setr_epi16(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15),
            )
        });
        let p1 = _mm256_set1_epi8(pen.p1 as i8);
        let p2 = _mm256_set1_epi8(pen.p2 as i8);
        let pad = _mm256_set1_epi8(-1);
        let ones = _mm256_set1_epi8(1);
        // The minimum of a pixel's lanes, in the low byte of a 128-bit vector.
        let min_of = |m: __m256i| {
            let m = _mm_min_epu8(_mm256_castsi256_si128(m), _mm256_extracti128_si256(m, 1));
            let m = _mm_min_epu8(m, _mm_srli_epi16(m, 8));
            _mm_minpos_epu16(_mm_and_si128(m, _mm_set1_epi16(0xff)))
        };
        // `min(same, below + p1, above + p1, jump) - pm + c`, the step of the recurrence.
        let step = |below: __m256i, same: __m256i, above: __m256i, jump, pm, c| {
            let best = _mm256_min_epu8(
                _mm256_min_epu8(same, jump),
                _mm256_min_epu8(_mm256_adds_epu8(below, p1), _mm256_adds_epu8(above, p1)),
            );
            _mm256_add_epi8(c, _mm256_sub_epi8(best, pm))
        };
        // The sum of two `u8` vectors as two `u16` vectors, in disparity order.
        let widen = |a: __m256i, b: __m256i| {
            let lo = _mm256_maddubs_epi16(_mm256_unpacklo_epi8(a, b), ones);
            let hi = _mm256_maddubs_epi16(_mm256_unpackhi_epi8(a, b), ones);
            (
                _mm256_permute2x128_si256::<0x20>(lo, hi),
                _mm256_permute2x128_si256::<0x31>(lo, hi),
            )
        };
        // SAFETY: every pointer below is offset within the lengths asserted above: pixel `x <
        // w` at `x * np + o` (`o + N <= np`) in `cost`, `out`, `fwd` and `tail`, at `o..o +
        // N + 2` of pixel `x` or `x -/+ 1 < w` (stride `np + 2`) in the row states and of
        // zeros.
        unsafe {
            let t = tail.as_ptr();
            let tails: [__m256i; K] =
                std::array::from_fn(|j| _mm256_loadu_si256(t.add(j * N).cast()));
            let (c0, o0, z) = (cost.as_ptr(), out.as_mut_ptr(), zeros.as_ptr());
            // The horizontal path enters from a pixel of zeros with minimum 0: `L = C`.
            let mut hprev = [_mm256_setzero_si256(); K];
            let mut hpm = _mm256_setzero_si256();
            for i in 0..w {
                let x = if FORWARD { i } else { w - 1 - i };
                // Each row path's previous pixel: the same `x` (vertical), `x - 1` and `x + 1`
                // forward, `x + 1` and `x - 1` backward (diagonals); zeros where it enters.
                let (before, after) = (x.checked_sub(1), (x + 1 < w).then_some(x + 1));
                let from = if FORWARD {
                    [Some(x), before, after]
                } else {
                    [Some(x), after, before]
                };
                let prev: [(*const u8, __m256i, __m256i); 3] = std::array::from_fn(|r| {
                    let (p, m) = match from[r].filter(|_| !first && r < used) {
                        Some(q) => (rows[r].l_prev.as_ptr().add(q * st), rows[r].m_prev[q]),
                        None => (z, 0),
                    };
                    // Minima are at most SGM_MAX_COST, jumps below 255 (`narrow_fits`).
                    let pm = _mm256_set1_epi8(m as i8);
                    (p, pm, _mm256_set1_epi8(m.wrapping_add(pen.p2) as i8))
                });
                let hj = _mm256_add_epi8(hpm, p2);
                let (cp, op) = (c0.add(x * np), o0.add(x * np));
                let mut hms = pad;
                let mut rms = [pad; 3];
                let mut keys = _mm256_set1_epi16(-1);
                let mut hcur = [pad; K];
                for j in 0..K {
                    let o = j * N;
                    let c = _mm256_loadu_si256(cp.add(o).cast());
                    let a = hprev[j];
                    let lower = if j == 0 { pad } else { hprev[j - 1] };
                    let upper = if j + 1 == K { pad } else { hprev[j + 1] };
                    let below =
                        _mm256_alignr_epi8::<15>(a, _mm256_permute2x128_si256::<0x03>(a, lower));
                    let above =
                        _mm256_alignr_epi8::<1>(_mm256_permute2x128_si256::<0x21>(a, upper), a);
                    let h = _mm256_max_epu8(step(below, a, above, hj, hpm, c), tails[j]);
                    hcur[j] = h;
                    let mut l = [pad; 3];
                    for r in 0..used {
                        let (pp, pm, jump) = prev[r];
                        let pp = pp.add(o);
                        let v = step(
                            _mm256_loadu_si256(pp.cast()),
                            _mm256_loadu_si256(pp.add(1).cast()),
                            _mm256_loadu_si256(pp.add(2).cast()),
                            jump,
                            pm,
                            c,
                        );
                        l[r] = _mm256_max_epu8(v, tails[j]);
                        let cur = rows[r].l_cur.as_mut_ptr().add(x * st + o + 1);
                        _mm256_storeu_si256(cur.cast(), l[r]);
                        rms[r] = _mm256_min_epu8(rms[r], l[r]);
                    }
                    let (mut lo, mut hi) = widen(h, l[0]);
                    if DIAG {
                        let (dlo, dhi) = widen(l[1], l[2]);
                        (lo, hi) = (_mm256_add_epi16(lo, dlo), _mm256_add_epi16(hi, dhi));
                    }
                    if !FORWARD {
                        let fp = fwd.as_ptr().add(x * np + o);
                        lo = _mm256_add_epi16(lo, _mm256_loadu_si256(fp.cast()));
                        hi = _mm256_add_epi16(hi, _mm256_loadu_si256(fp.add(LANES).cast()));
                    }
                    _mm256_storeu_si256(op.add(o).cast(), lo);
                    _mm256_storeu_si256(op.add(o + LANES).cast(), hi);
                    if winners {
                        let key = |t, k| _mm256_or_si256(_mm256_slli_epi16(t, 6), k);
                        let m = _mm256_min_epu16(key(lo, iota[2 * j]), key(hi, iota[2 * j + 1]));
                        keys = _mm256_min_epu16(keys, m);
                    }
                    hms = _mm256_min_epu8(hms, h);
                }
                hprev = hcur;
                if winners {
                    let m = _mm_min_epu16(
                        _mm256_castsi256_si128(keys),
                        _mm256_extracti128_si256(keys, 1),
                    );
                    best[x] = _mm_extract_epi16(_mm_minpos_epu16(m), 0) as u16 & 63;
                }
                hpm = _mm256_broadcastb_epi8(min_of(hms));
                for r in 0..used {
                    rows[r].m_cur[x] = _mm_extract_epi16(min_of(rms[r]), 0) as u16;
                }
            }
        }
    }

    /// Writes (`ASSIGN`) or adds `v` to the 16 `u16`s at `o`.
    ///
    /// # Safety
    ///
    /// AVX2, and `o..o + 16` valid for reads and writes.
    #[target_feature(enable = "avx2")]
    #[inline]
    unsafe fn emit<const ASSIGN: bool>(o: *mut u16, v: __m256i) {
        // SAFETY: the caller's contract.
        unsafe {
            let v = if ASSIGN {
                v
            } else {
                _mm256_add_epi16(_mm256_loadu_si256(o.cast()), v)
            };
            _mm256_storeu_si256(o.cast(), v);
        }
    }
}

/// `LANES` entries of `s` from `at`, as an array (one bounds check per chunk).
#[inline(always)]
fn chunk<T: Copy>(s: &[T], at: usize) -> &[T; LANES] {
    s[at..at + LANES].try_into().expect("LANES entries")
}

#[inline(always)]
fn chunk_mut<T>(s: &mut [T], at: usize) -> &mut [T; LANES] {
    (&mut s[at..at + LANES]).try_into().expect("LANES entries")
}

/// The first pixel of a path: `L = C`. `l` is a padded `[PAD, L.., PAD]` pixel (only its
/// inner lanes are written). Returns `min_k L`.
#[inline(always)]
fn start<const ASSIGN: bool>(cost: &[u8], tail: &[u16], l: &mut [u16], out: &mut [u16]) -> u16 {
    let mut mins = [u16::MAX; LANES];
    for o0 in (0..cost.len()).step_by(LANES) {
        let (c, t) = (chunk(cost, o0), chunk(tail, o0));
        let mut v = [0u16; LANES];
        for j in 0..LANES {
            v[j] = (c[j] as u16).max(t[j]);
            mins[j] = mins[j].min(v[j]);
        }
        *chunk_mut(l, o0 + 1) = v;
        let o = chunk_mut(out, o0);
        for j in 0..LANES {
            o[j] = if ASSIGN {
                v[j]
            } else {
                o[j].wrapping_add(v[j])
            };
        }
    }
    lane_min(mins)
}

/// One step of the recurrence from the previous pixel of the path, `prev` (padded, with its
/// minimum `prev_min`), into `l` (padded), added to (with `ASSIGN`, written to) `out`.
/// Returns `min_k l`. Wrapping arithmetic only spares checks: see the module docs' bound.
#[inline(always)]
fn step<const ASSIGN: bool>(
    cost: &[u8],
    prev: &[u16],
    prev_min: u16,
    pen: Pen,
    tail: &[u16],
    l: &mut [u16],
    out: &mut [u16],
) -> u16 {
    let Pen { p1, p2 } = pen;
    let jump = prev_min.wrapping_add(p2);
    let mut mins = [u16::MAX; LANES];
    for o0 in (0..cost.len()).step_by(LANES) {
        let (c, t) = (chunk(cost, o0), chunk(tail, o0));
        let (b, s, a) = (chunk(prev, o0), chunk(prev, o0 + 1), chunk(prev, o0 + 2));
        let mut v = [0u16; LANES];
        for j in 0..LANES {
            let best = s[j]
                .min(b[j].wrapping_add(p1))
                .min(a[j].wrapping_add(p1))
                .min(jump);
            v[j] = (c[j] as u16)
                .wrapping_add(best.wrapping_sub(prev_min))
                .max(t[j]);
            mins[j] = mins[j].min(v[j]);
        }
        *chunk_mut(l, o0 + 1) = v;
        let o = chunk_mut(out, o0);
        for j in 0..LANES {
            o[j] = if ASSIGN {
                v[j]
            } else {
                o[j].wrapping_add(v[j])
            };
        }
    }
    lane_min(mins)
}

#[inline(always)]
fn lane_min(m: [u16; LANES]) -> u16 {
    m.into_iter().fold(u16::MAX, u16::min)
}
