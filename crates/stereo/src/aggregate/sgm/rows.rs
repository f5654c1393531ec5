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
//! The kernels, each bit-exact with the portable one (`start` / `step` over chunks, which the
//! compiler vectorises):
//!
//! * **narrow** (x86-64 AVX2, aarch64 NEON; see [`RowSgm::narrow_fits`]): with the default
//!   penalties every `L` fits a byte, so the states run in `u8` lanes, 32 disparities per
//!   AVX2 vector; the horizontal path, a chain from pixel to pixel, keeps its state in
//!   registers; the backward pass finds each pixel's winner on the way
//!   ([`RowSgm::winners`]);
//! * **wide** `u16` kernels for other penalties and shapes: x86-64 AVX2 (`x86`) and aarch64
//!   NEON ([`super::neon`]), both paths of a 4-path pass in one sweep, or one path at a
//!   time for 8 paths.

#[cfg(any(target_arch = "x86_64", target_arch = "aarch64"))]
use crate::aggregate::sgm::chunks::Vert8;
pub(crate) use crate::aggregate::sgm::chunks::{LANES, Pen};
#[cfg(target_arch = "x86_64")]
use crate::aggregate::sgm::x86;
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
