//! The aarch64 NEON kernels of the fused SGM row aggregation ([`super::rows`]): the
//! counterparts of its AVX2 `path` and `row4`, each 16-lane chunk as two `uint16x8_t`, the
//! minimum by `vminvq_u16`; and of its narrow AVX2 `row_u8` ([`row_u8`], `u8` lanes, each
//! 32-lane AVX2 vector as two `uint8x16_t`). NEON is part of the aarch64 baseline, so these need no run-time
//! detection; the recurrence and the padding are those of `rows`' portable
//! `start` and `step`, bit for bit.

use crate::aggregate::sgm::chunks::{LANES, Pen, Vert8};
use std::arch::aarch64::*;

/// Two vectors of 8 `u16`: one 16-lane chunk.
#[derive(Clone, Copy)]
struct V2(uint16x8_t, uint16x8_t);

/// Loads 16 `u16` from `p`.
///
/// # Safety
///
/// `p..p + 16` readable.
#[inline]
#[target_feature(enable = "neon")]
unsafe fn load(p: *const u16) -> V2 {
    // SAFETY: the caller's contract; the loads are unaligned.
    unsafe { V2(vld1q_u16(p), vld1q_u16(p.add(8))) }
}

/// Stores 16 `u16` at `p`.
///
/// # Safety
///
/// `p..p + 16` writable.
#[inline]
#[target_feature(enable = "neon")]
unsafe fn store(p: *mut u16, v: V2) {
    // SAFETY: the caller's contract; the stores are unaligned.
    unsafe {
        vst1q_u16(p, v.0);
        vst1q_u16(p.add(8), v.1);
    }
}

/// 16 costs from `p`, widened to `u16`.
///
/// # Safety
///
/// `p..p + 16` readable.
#[inline]
#[target_feature(enable = "neon")]
unsafe fn load_cost(p: *const u8) -> V2 {
    // SAFETY: the caller's contract; the load is unaligned.
    let c = unsafe { vld1q_u8(p) };
    V2(vmovl_u8(vget_low_u8(c)), vmovl_high_u8(c))
}

#[inline]
#[target_feature(enable = "neon")]
fn min2(a: V2, b: V2) -> V2 {
    V2(vminq_u16(a.0, b.0), vminq_u16(a.1, b.1))
}

#[inline]
#[target_feature(enable = "neon")]
fn max2(a: V2, b: V2) -> V2 {
    V2(vmaxq_u16(a.0, b.0), vmaxq_u16(a.1, b.1))
}

#[inline]
#[target_feature(enable = "neon")]
fn add2(a: V2, b: V2) -> V2 {
    V2(vaddq_u16(a.0, b.0), vaddq_u16(a.1, b.1))
}

#[inline]
#[target_feature(enable = "neon")]
fn splat(v: u16) -> V2 {
    V2(vdupq_n_u16(v), vdupq_n_u16(v))
}

/// The minimum of the 16 lanes.
#[inline]
#[target_feature(enable = "neon")]
fn hmin(m: V2) -> u16 {
    vminvq_u16(vminq_u16(m.0, m.1))
}

/// One chunk of a step: `c + min(same, below + p1, above + p1, jump) - pm`, wrapping, from
/// the previous pixel's padded `L` at `pp` (`pp` is lane `o - 1`, the `below` neighbour).
///
/// # Safety
///
/// `pp..pp + LANES + 2` readable.
#[inline]
#[target_feature(enable = "neon")]
unsafe fn step_chunk(pp: *const u16, pm: V2, jump: V2, p1: V2, c: V2) -> V2 {
    // SAFETY: the caller's contract.
    let (below, same, above) = unsafe { (load(pp), load(pp.add(1)), load(pp.add(2))) };
    let best = min2(min2(same, jump), min2(add2(below, p1), add2(above, p1)));
    V2(
        vaddq_u16(c.0, vsubq_u16(best.0, pm.0)),
        vaddq_u16(c.1, vsubq_u16(best.1, pm.1)),
    )
}

/// Writes (`ASSIGN`) or adds `v` to the 16 `u16`s at `o`.
///
/// # Safety
///
/// `o..o + 16` valid for reads and writes.
#[inline]
#[target_feature(enable = "neon")]
unsafe fn emit<const ASSIGN: bool>(o: *mut u16, v: V2) {
    // SAFETY: the caller's contract.
    unsafe {
        let v = if ASSIGN { v } else { add2(load(o), v) };
        store(o, v);
    }
}

/// `rows`' portable `start` (`prev` is `None`) or `step`: one pixel of a path into the
/// padded `l`, written (`ASSIGN`) or added to `out`; returns `min_k l`.
///
/// Slice lengths are checked here (a panic, never an out-of-bounds access): `cost.len()` a
/// multiple of [`LANES`], `tail` and `out` at least that long, `l` and `prev` at least two
/// longer.
#[inline]
#[target_feature(enable = "neon")]
pub(crate) fn path<const ASSIGN: bool>(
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
    let (c, t, lp, op) = (
        cost.as_ptr(),
        tail.as_ptr(),
        l.as_mut_ptr(),
        out.as_mut_ptr(),
    );
    let mut mins = splat(u16::MAX);
    // SAFETY: every access below is at `o..o + LANES` with `o + LANES <= np` into `cost`,
    // `tail` and `out`, and at `o..o + LANES + 2` into `prev` and `l`: inside the lengths
    // asserted above. Unaligned loads and stores throughout.
    unsafe {
        match prev {
            None => {
                for o in (0..np).step_by(LANES) {
                    let v = max2(load_cost(c.add(o)), load(t.add(o)));
                    store(lp.add(o + 1), v);
                    emit::<ASSIGN>(op.add(o), v);
                    mins = min2(mins, v);
                }
            }
            Some((prev, prev_min)) => {
                let pp = prev.as_ptr();
                let p1 = splat(pen.p1);
                let pm = splat(prev_min);
                let jump = splat(prev_min.wrapping_add(pen.p2));
                for o in (0..np).step_by(LANES) {
                    let v = step_chunk(pp.add(o), pm, jump, p1, load_cost(c.add(o)));
                    let v = max2(v, load(t.add(o)));
                    store(lp.add(o + 1), v);
                    emit::<ASSIGN>(op.add(o), v);
                    mins = min2(mins, v);
                }
            }
        }
    }
    hmin(mins)
}

/// The vertical path's row state: the previous row's `[PAD, L.., PAD]` pixels and minima,
/// and the current row's.
pub(crate) struct Vert<'a> {
    pub(crate) l_prev: &'a [u16],
    pub(crate) m_prev: &'a [u16],
    pub(crate) l_cur: &'a mut [u16],
    pub(crate) m_cur: &'a mut [u16],
}

/// A whole row of the 4-path aggregation (the horizontal and the vertical path of the pass),
/// both paths in one loop over each pixel's chunks: the cost read once and their sum written
/// (`FORWARD`) or added to `out` once. A path's first pixel steps from `zeros` with minimum
/// 0, which gives `L = C` as `rows`' `start` does.
///
/// Lengths are checked here: `np` a multiple of [`LANES`], `cost` and `out` `w * np`, `tail`
/// `np`, `zeros`, `line`'s two buffers `np + 2` (zeros all 0), the vertical state
/// `w * (np + 2)` and `w`.
#[allow(clippy::too_many_arguments)]
#[target_feature(enable = "neon")]
pub(crate) fn row4<const FORWARD: bool>(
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
    assert!(zeros[..st].iter().all(|&z| z == 0));
    let p1 = splat(pen.p1);
    let [la, lb] = line;
    let (mut hp, mut hc) = (la.as_mut_ptr(), lb.as_mut_ptr());
    let z = zeros.as_ptr();
    let mut hm = 0u16;
    let (c0, o0, t) = (cost.as_ptr(), out.as_mut_ptr(), tail.as_ptr());
    let (vlp, vlc) = (v.l_prev.as_ptr(), v.l_cur.as_mut_ptr());
    for i in 0..w {
        let x = if FORWARD { i } else { w - 1 - i };
        let hprev = if i == 0 { z } else { hp.cast_const() };
        let hpm = if i == 0 { 0 } else { hm };
        let (vprev, vpm) = if first {
            (z, 0)
        } else {
            // SAFETY: `x < w`, so pixel `x` of the previous row, `x * st..(x + 1) * st`,
            // is inside `l_prev` (asserted above).
            (unsafe { vlp.add(x * st) }, v.m_prev[x])
        };
        let (hpmv, vpmv) = (splat(hpm), splat(vpm));
        let hj = splat(hpm.wrapping_add(pen.p2));
        let vj = splat(vpm.wrapping_add(pen.p2));
        let (mut hms, mut vms) = (splat(u16::MAX), splat(u16::MAX));
        // SAFETY: every pointer below is offset within the lengths asserted above: pixel
        // `x < w` at `x * np + o` (`o + LANES <= np`) in `cost`, `out`; at `o..o + LANES + 2`
        // of pixel `x` (stride `np + 2`) in the vertical state, of the line buffers and of
        // zeros (all `np + 2` long). Unaligned loads and stores throughout.
        unsafe {
            let (cp, op) = (c0.add(x * np), o0.add(x * np));
            let vcur = vlc.add(x * st);
            for o in (0..np).step_by(LANES) {
                let c = load_cost(cp.add(o));
                let tv = load(t.add(o));
                let h = max2(step_chunk(hprev.add(o), hpmv, hj, p1, c), tv);
                let vv = max2(step_chunk(vprev.add(o), vpmv, vj, p1, c), tv);
                store(hc.add(o + 1), h);
                store(vcur.add(o + 1), vv);
                let sum = add2(h, vv);
                let sum = if FORWARD {
                    sum
                } else {
                    add2(load(op.add(o)), sum)
                };
                store(op.add(o), sum);
                hms = min2(hms, h);
                vms = min2(vms, vv);
            }
        }
        hm = hmin(hms);
        v.m_cur[x] = hmin(vms);
        std::mem::swap(&mut hp, &mut hc);
    }
}

/// One step of the recurrence in `u8` lanes: `c + min(same, below + p1, above + p1, jump) -
/// pm`, `L + p1` saturating (see [`row_u8`]), the rest wrapping (and exact).
#[inline]
#[target_feature(enable = "neon")]
fn step8(
    below: uint8x16_t,
    same: uint8x16_t,
    above: uint8x16_t,
    jump: uint8x16_t,
    pm: uint8x16_t,
    p1: uint8x16_t,
    c: uint8x16_t,
) -> uint8x16_t {
    let best = vminq_u8(
        vminq_u8(same, jump),
        vminq_u8(vqaddq_u8(below, p1), vqaddq_u8(above, p1)),
    );
    vaddq_u8(c, vsubq_u8(best, pm))
}

/// the AVX2 `row_u8` (`x86`) in NEON: one pass's paths along the row in `u8` lanes, `K`
/// 32-lane vectors per pixel held as `2 K` `uint8x16_t` (`np = 32 K`): the horizontal and
/// the vertical path, and with `DIAG` the two diagonal ones (whose previous pixel is the
/// previous row's `x -/+ 1`). For the penalties of `RowSgm::narrow_fits`: `L + p1`
/// saturates (`vqaddq_u8`, at 255, above every jump, so it never wins, as the exact value
/// would not), the rest is exact. The horizontal path's state stays in registers: the
/// neighbours `k -/+ 1` by `vextq_u8` across the registers (255 beyond both ends), its
/// minimum by `vminvq_u8`. Pairs of paths are summed in `u16` in disparity order
/// (`vaddl_u8`, `vaddl_high_u8`); the backward pass adds `fwd`. With 4 paths and up to 64
/// disparities (`K <= 2`) the backward pass also writes each pixel's winner to `best`: the
/// minimum (`vminvq_u16`) of the keys `total << 6 | k` (every total is below 1024), the
/// smallest total at its smallest `k`.
///
/// Lengths are checked here (a panic, never an out-of-bounds access), with `np = 32 K`:
/// `cost`, `out` and (backward) `fwd` `w * np` for `w = out.len() / np`, `tail` `np`,
/// `zeros` `np + 2` (all 0), each row state used `w * (np + 2)` and `w`, `best` (winners)
/// `w`.
#[target_feature(enable = "neon")]
pub(crate) fn row_u8<const FORWARD: bool, const K: usize, const DIAG: bool>(
    (tail, zeros, pen, first, best): (&[u8], &[u8], Pen, bool, &mut [u16]),
    rows: [Vert8; 3],
    cost: &[u8],
    fwd: &[u16],
    out: &mut [u16],
) {
    /// Lanes per AVX2 vector of the x86 kernel: two registers here.
    const N: usize = 2 * LANES;
    /// Lanes per register.
    const R: usize = 16;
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
    const IOTA: [u16; 8] = [0, 1, 2, 3, 4, 5, 6, 7];
    // SAFETY: `IOTA` holds 8 `u16`.
    let iota0 = unsafe { vld1q_u16(IOTA.as_ptr()) };
    // The disparities of the 8-lane halves of the (at most 4) registers of a winners' pixel.
    let iota: [uint16x8_t; 8] =
        std::array::from_fn(|i| vaddq_u16(vdupq_n_u16(8 * i as u16), iota0));
    let p1 = vdupq_n_u8(pen.p1 as u8);
    let p2 = vdupq_n_u8(pen.p2 as u8);
    let pad = vdupq_n_u8(u8::MAX);
    // SAFETY: every pointer below is offset within the lengths asserted above: pixel `x < w`
    // at `x * np + o` (`o + 16 <= np`) in `cost`, `out`, `fwd` and `tail`, at `o..o + 18` of
    // pixel `x` or `x -/+ 1 < w` (stride `np + 2`) in the row states and of zeros. Unaligned
    // loads and stores throughout.
    unsafe {
        let t = tail.as_ptr();
        let tails: [[uint8x16_t; 2]; K] =
            std::array::from_fn(|j| [vld1q_u8(t.add(j * N)), vld1q_u8(t.add(j * N + R))]);
        let (c0, o0, z) = (cost.as_ptr(), out.as_mut_ptr(), zeros.as_ptr());
        // The horizontal path enters from a pixel of zeros with minimum 0: `L = C`.
        let mut hprev = [[vdupq_n_u8(0); 2]; K];
        let mut hpm = vdupq_n_u8(0);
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
            let prev: [(*const u8, uint8x16_t, uint8x16_t); 3] = std::array::from_fn(|r| {
                let (p, m) = match from[r].filter(|_| !first && r < used) {
                    Some(q) => (rows[r].l_prev.as_ptr().add(q * st), rows[r].m_prev[q]),
                    None => (z, 0),
                };
                // Minima are at most SGM_MAX_COST, jumps below 255 (`narrow_fits`).
                (
                    p,
                    vdupq_n_u8(m as u8),
                    vdupq_n_u8(m.wrapping_add(pen.p2) as u8),
                )
            });
            let hj = vaddq_u8(hpm, p2);
            let (cp, op) = (c0.add(x * np), o0.add(x * np));
            let mut hms = pad;
            let mut rms = [pad; 3];
            let mut keys = vdupq_n_u16(u16::MAX);
            let mut hcur = [[pad; 2]; K];
            for j in 0..K {
                for s in 0..2 {
                    let q = 2 * j + s;
                    let o = q * R;
                    let c = vld1q_u8(cp.add(o));
                    let a = hprev[j][s];
                    let lower = match (s, j) {
                        (1, _) => hprev[j][0],
                        (_, 0) => pad,
                        _ => hprev[j - 1][1],
                    };
                    let upper = match s {
                        0 => hprev[j][1],
                        _ if j + 1 == K => pad,
                        _ => hprev[j + 1][0],
                    };
                    // Lanes `k - 1` and `k + 1`.
                    let below = vextq_u8::<15>(lower, a);
                    let above = vextq_u8::<1>(a, upper);
                    let h = vmaxq_u8(step8(below, a, above, hj, hpm, p1, c), tails[j][s]);
                    hcur[j][s] = h;
                    let mut l = [pad; 3];
                    for r in 0..used {
                        let (pp, pm, jump) = prev[r];
                        let pp = pp.add(o);
                        let v = step8(
                            vld1q_u8(pp),
                            vld1q_u8(pp.add(1)),
                            vld1q_u8(pp.add(2)),
                            jump,
                            pm,
                            p1,
                            c,
                        );
                        l[r] = vmaxq_u8(v, tails[j][s]);
                        let cur = rows[r].l_cur.as_mut_ptr().add(x * st + o + 1);
                        vst1q_u8(cur, l[r]);
                        rms[r] = vminq_u8(rms[r], l[r]);
                    }
                    let mut lo = vaddl_u8(vget_low_u8(h), vget_low_u8(l[0]));
                    let mut hi = vaddl_high_u8(h, l[0]);
                    if DIAG {
                        lo = vaddq_u16(lo, vaddl_u8(vget_low_u8(l[1]), vget_low_u8(l[2])));
                        hi = vaddq_u16(hi, vaddl_high_u8(l[1], l[2]));
                    }
                    if !FORWARD {
                        let fp = fwd.as_ptr().add(x * np + o);
                        lo = vaddq_u16(lo, vld1q_u16(fp));
                        hi = vaddq_u16(hi, vld1q_u16(fp.add(8)));
                    }
                    vst1q_u16(op.add(o), lo);
                    vst1q_u16(op.add(o + 8), hi);
                    if winners {
                        let key = |t, k| vorrq_u16(vshlq_n_u16::<6>(t), k);
                        let m = vminq_u16(key(lo, iota[2 * q]), key(hi, iota[2 * q + 1]));
                        keys = vminq_u16(keys, m);
                    }
                    hms = vminq_u8(hms, h);
                }
            }
            hprev = hcur;
            if winners {
                best[x] = vminvq_u16(keys) & 63;
            }
            hpm = vdupq_n_u8(vminvq_u8(hms));
            for r in 0..used {
                rows[r].m_cur[x] = vminvq_u8(rms[r]) as u16;
            }
        }
    }
}
