//! The x86-64 AVX2 kernels of the fused SGM row aggregation ([`super::rows`]):
//! its `start` and `step` in AVX2 intrinsics, one `u16` vector per chunk, the minimum by
//! `phminposuw`.

use crate::aggregate::sgm::chunks::{LANES, Pen, Vert8};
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
    assert!(np.is_multiple_of(LANES) && tail.len() >= np && out.len() >= np && l.len() >= np + 2);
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
                        _mm256_min_epu16(_mm256_add_epi16(below, p1), _mm256_add_epi16(above, p1)),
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
/// `zeros` with minimum 0, which gives `L = C` as [`super::rows`]'s `start` does.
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
/// [`super::rows::RowSgm::narrow_fits`]: `L + p1` saturates (at 255, above every jump, so it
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
        let tails: [__m256i; K] = std::array::from_fn(|j| _mm256_loadu_si256(t.add(j * N).cast()));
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
                let above = _mm256_alignr_epi8::<1>(_mm256_permute2x128_si256::<0x21>(a, upper), a);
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
