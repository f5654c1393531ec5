//! The left-right check: a pixel whose match disagrees with the right image's own winner
//! becomes invalid. It runs on each row's cost curves as they are selected (dense rows and
//! SGM totals), in one pass, with its scratch owned from construction.

use crate::base::disparity::{INVALID, is_valid};
use crate::base::error::bytes_of;
#[cfg(target_arch = "x86_64")]
use crate::base::lanes::avx2::Avx2;
#[cfg(target_arch = "aarch64")]
use crate::base::lanes::neon::Neon;
use crate::base::lanes::scalar::Scalar;
use crate::base::lanes::{Isa, Lanes};
use crate::base::params::{MatchParams, Mode};
use crate::cost::UNSEARCHED;

/// The check's scratch for one row: the right pixels' running minima and their `k`, indexed
/// `w - 1 - xr` ([`lr_check_rows`]), `u16` for SGM's totals, `u32` for dense costs; and each
/// right pixel's winning `k`.
#[derive(Debug)]
pub(crate) struct LrScratch {
    right_k: Vec<u32>,
    right_min: Vec<u16>,
    right_arg: Vec<u16>,
    right_min32: Vec<u32>,
    right_arg32: Vec<u32>,
}

impl LrScratch {
    /// The bytes [`LrScratch::new`] allocates.
    pub(crate) fn bytes(width: u64, params: &MatchParams) -> u64 {
        let right_k = bytes_of::<u32>(width);
        if params.post.lr_check.is_none() {
            return right_k;
        }
        let n = width
            .saturating_add(params.range.count() as u64)
            .saturating_add(params.range.min() as u64);
        let lane = if params.mode == Mode::Sgm { 2 } else { 4 };
        right_k.saturating_add(n.saturating_mul(2 * lane))
    }

    /// The scratch of `params`' check for rows of `width` (none without the check).
    pub(crate) fn new(width: usize, params: &MatchParams) -> Self {
        let mut s = Self {
            right_k: vec![0; width],
            right_min: Vec::new(),
            right_arg: Vec::new(),
            right_min32: Vec::new(),
            right_arg32: Vec::new(),
        };
        if params.post.lr_check.is_some() {
            let n = width + params.range.count() + params.range.min() as usize;
            if params.mode == Mode::Sgm {
                (s.right_min, s.right_arg) = (vec![0; n], vec![0; n]);
            } else {
                (s.right_min32, s.right_arg32) = (vec![0; n], vec![0; n]);
            }
        }
        s
    }
}

/// The lanes [`lr_check_rows`] runs on: `u16` SGM totals, `u32` dense costs; each with its
/// scratch and its vectors.
pub(crate) trait LrLane: Copy + PartialOrd + Into<u32> {
    /// Above every cost ([`UNSEARCHED`] for `u32`): a right pixel's start, and "no `k`".
    const NONE: Self;
    /// The vectors of this lane type in `S`.
    type V<S: Isa>: Lanes<E = Self>;
    fn from_k(k: usize) -> Self;
    fn scratch(lr: &mut LrScratch) -> (&mut [Self], &mut [Self], &mut [u32]);
}

impl LrLane for u16 {
    const NONE: Self = u16::MAX;
    type V<S: Isa> = S::U16;
    fn from_k(k: usize) -> Self {
        k as u16
    }
    fn scratch(lr: &mut LrScratch) -> (&mut [u16], &mut [u16], &mut [u32]) {
        (&mut lr.right_min, &mut lr.right_arg, &mut lr.right_k)
    }
}

impl LrLane for u32 {
    const NONE: Self = UNSEARCHED;
    type V<S: Isa> = S::U32;
    fn from_k(k: usize) -> Self {
        k as u32
    }
    fn scratch(lr: &mut LrScratch) -> (&mut [u32], &mut [u32], &mut [u32]) {
        (&mut lr.right_min32, &mut lr.right_arg32, &mut lr.right_k)
    }
}

/// The left-right check of one row (`w` pixels searching `nd` disparities from `dmin`): a pixel whose match disagrees with the right image's
/// own winner becomes invalid, the right pixel `xr` taking the best `k` over the left pixels
/// `xr + dmin + k` that see it (ties to the smallest `k`, as [`crate::reference`] does).
/// From a row of costs (`[x][stride]`, [`LrLane::NONE`] or above where not searched), in
/// one pass: pixel `x`'s costs at `k = 0, 1, ..` belong to the right pixels
/// `xr = x - dmin - k`, so with the right pixels' minima stored reversed (`j = w - 1 - xr`)
/// they update the contiguous `j0 + k`. Taking a cost only where it is strictly lower, in
/// increasing `x` (increasing `k` for each `xr`), keeps the smallest `k` of a tie. On AVX2
/// vectors with `AVX` (only inside AVX2 code), on NEON ones with `neon` (aarch64 only,
/// unless the portable kernels were asked for).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub(crate) fn lr_check_rows<T: LrLane, const AVX: bool>(
    (w, dmin, nd): (usize, usize, usize),
    tol: u32,
    costs: &[T],
    stride: usize,
    searched: impl Fn(usize) -> usize,
    lr: &mut LrScratch,
    best_k: &[u32],
    row: &mut [f32],
    neon: bool,
) {
    #[cfg(not(target_arch = "aarch64"))]
    let _ = neon;
    let (mins, args, right_k) = T::scratch(lr);
    let (mins, args) = (&mut mins[..w + dmin + nd], &mut args[..w + dmin + nd]);
    mins.fill(T::NONE);
    args.fill(T::NONE);
    for x in 0..w {
        let n = searched(x);
        let j0 = w - 1 - x + dmin;
        let t = &costs[x * stride..x * stride + n];
        let (m, a) = (&mut mins[j0..j0 + n], &mut args[j0..j0 + n]);
        #[cfg(target_arch = "x86_64")]
        if AVX {
            // `AVX` is set only in AVX2 code, run only on AVX2 CPUs.
            right_minima_lanes::<T::V<Avx2>>(t, m, a);
            continue;
        }
        #[cfg(target_arch = "aarch64")]
        if neon {
            right_minima_lanes::<T::V<Neon>>(t, m, a);
            continue;
        }
        right_minima_lanes::<T::V<Scalar>>(t, m, a);
    }
    for (xr, rk) in right_k.iter_mut().enumerate() {
        let a = args[w - 1 - xr];
        *rk = if a == T::NONE { u32::MAX } else { a.into() };
    }
    invalidate_mismatches(dmin, tol, best_k, right_k, row);
}

/// One pixel's costs `t` into the right pixels' minima `m` and their `k` (`a`): where
/// `t[i] < m[i]`, `m[i] = t[i]` and `a[i] = k0 + i`.
#[inline(always)]
fn right_minima<T: LrLane>(t: &[T], m: &mut [T], a: &mut [T], k0: usize) {
    for (k, ((m, a), &c)) in m.iter_mut().zip(a.iter_mut()).zip(t).enumerate() {
        if c < *m {
            (*m, *a) = (c, T::from_k(k0 + k));
        }
    }
}

/// [`right_minima`] `V::N` lanes at a time (`c < m` as not `c >= m`), the scalar one for
/// the last partial chunk.
#[inline(always)]
fn right_minima_lanes<V: Lanes>(t: &[V::E], m: &mut [V::E], a: &mut [V::E])
where
    V::E: LrLane,
{
    let n = t.len().min(m.len()).min(a.len());
    let full = n / V::N * V::N;
    let iota = V::iota();
    let (tp, mp, ap) = (t.as_ptr(), m.as_mut_ptr(), a.as_mut_ptr());
    for k in (0..full).step_by(V::N) {
        // SAFETY: `k + N <= n`, inside all three slices.
        unsafe {
            let c = V::load(tp.add(k));
            let old = V::load(mp.add(k));
            let kv = iota.add(V::splat(V::E::from_k(k)));
            let av = V::select(c.ge(old), V::load(ap.add(k)), kv);
            c.min(old).store(mp.add(k));
            av.store(ap.add(k));
        }
    }
    right_minima(&t[full..n], &mut m[full..n], &mut a[full..n], full);
}

/// The left-right check's verdict: a valid pixel whose right pixel picked a `k` more than
/// `tol` away (or none) becomes invalid.
fn invalidate_mismatches(dmin: usize, tol: u32, best_k: &[u32], right_k: &[u32], row: &mut [f32]) {
    for (x, (d, &k)) in row.iter_mut().zip(best_k).enumerate() {
        if !is_valid(*d) {
            continue;
        }
        let rk = right_k[x - dmin - k as usize];
        if rk == u32::MAX || rk.abs_diff(k) > tol {
            *d = INVALID;
        }
    }
}
