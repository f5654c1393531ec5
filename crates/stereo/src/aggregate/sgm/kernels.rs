//! The kernels of the fused SGM row aggregation ([`super::rows`]), written once over the
//! lane vectors of [`crate::base::lanes`] and instantiated for the portable vectors, AVX2
//! and NEON: one pixel of one path in 16-lane `u16` chunks ([`path`]), a whole row of the
//! 4-path aggregation in `u16` lanes ([`row4`]), and the narrow kernel in `u8` lanes, 32
//! disparities per vector ([`row_u8`]). The recurrence and the padding are those of the
//! module docs of `rows`, bit for bit; the instruction set changes only the speed.
//!
//! Each kernel is `#[inline(always)]`: it is compiled into its caller, which for AVX2 is a
//! `#[target_feature(enable = "avx2")]` function entered after detection (see the safety
//! contract of [`crate::base::lanes`]).

use crate::aggregate::sgm::chunks::{LANES, Pen, Vert, Vert8};
use crate::base::lanes::{Bytes, Isa, Lanes, Words};

/// `min(same, below + p1, above + p1, jump) - pm + c` in `u16` lanes, wrapping, from the
/// previous pixel's padded `L` at `pp` (`pp` is lane `o - 1`, the `below` neighbour).
///
/// # Safety
///
/// `pp..pp + LANES + 2` readable.
#[inline(always)]
unsafe fn step16<V: Words>(pp: *const u16, pm: V, jump: V, p1: V, c: V) -> V {
    // SAFETY: the caller's contract.
    let (below, same, above) = unsafe { (V::load(pp), V::load(pp.add(1)), V::load(pp.add(2))) };
    let best = same.min(jump).min(below.add(p1).min(above.add(p1)));
    c.add(best.sub(pm))
}

/// Writes (`ASSIGN`) or adds `v` to the 16 `u16`s at `o`.
///
/// # Safety
///
/// `o..o + 16` valid for reads and writes.
#[inline(always)]
unsafe fn emit<V: Words, const ASSIGN: bool>(o: *mut u16, v: V) {
    // SAFETY: the caller's contract.
    unsafe {
        let v = if ASSIGN { v } else { V::load(o).add(v) };
        v.store(o);
    }
}

/// One pixel of a path: where it enters the image (`prev` is `None`) `L = C`, else a step of
/// the recurrence from the previous pixel's padded `L` and its minimum; into the padded `l`
/// (`[PAD, L.., PAD]`, only its inner lanes written), written (`ASSIGN`) or added to `out`.
/// Returns `min_k L`.
///
/// Slice lengths are checked here (a panic, never an out-of-bounds access): `cost.len()` a
/// multiple of [`LANES`], `tail` and `out` at least that long, `l` and `prev` at least two
/// longer.
#[inline(always)]
pub(crate) fn path<S: Isa, const ASSIGN: bool>(
    cost: &[u8],
    prev: Option<(&[u16], u16)>,
    pen: Pen,
    tail: &[u16],
    l: &mut [u16],
    out: &mut [u16],
) -> u16 {
    type V<S> = <S as Isa>::U16;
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
    let mut mins = V::<S>::splat(u16::MAX);
    // SAFETY: every access below is at `o..o + LANES` with `o + LANES <= np` into `cost`,
    // `tail` and `out`, and at `o..o + LANES + 2` into `prev` and `l`: inside the lengths
    // asserted above.
    unsafe {
        match prev {
            None => {
                for o in (0..np).step_by(LANES) {
                    let v = V::<S>::load_bytes(c.add(o)).max(V::<S>::load(t.add(o)));
                    v.store(lp.add(o + 1));
                    emit::<_, ASSIGN>(op.add(o), v);
                    mins = mins.min(v);
                }
            }
            Some((prev, prev_min)) => {
                let pp = prev.as_ptr();
                let p1 = V::<S>::splat(pen.p1);
                let pm = V::<S>::splat(prev_min);
                let jump = V::<S>::splat(prev_min.wrapping_add(pen.p2));
                for o in (0..np).step_by(LANES) {
                    let v = step16(pp.add(o), pm, jump, p1, V::<S>::load_bytes(c.add(o)));
                    let v = v.max(V::<S>::load(t.add(o)));
                    v.store(lp.add(o + 1));
                    emit::<_, ASSIGN>(op.add(o), v);
                    mins = mins.min(v);
                }
            }
        }
    }
    mins.hmin()
}

/// A whole row of the 4-path aggregation (the horizontal and the vertical path of the
/// pass), both paths in one loop over each pixel's chunks: the cost read once and their
/// sum written (`FORWARD`) or added to `out` once. A path's first pixel steps from `zeros`
/// with minimum 0, which gives `L = C` as [`path`]'s start does.
///
/// Lengths are checked here: `np` a multiple of [`LANES`], `cost` and `out` `w * np`,
/// `tail` `np`, `zeros`, `line`'s two buffers `np + 2` (zeros all 0), the vertical state
/// `w * (np + 2)` and `w`.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub(crate) fn row4<S: Isa, const FORWARD: bool>(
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
    type V<S> = <S as Isa>::U16;
    let st = np + 2;
    assert!(np.is_multiple_of(LANES) && np > 0 && tail.len() >= np && zeros.len() >= st);
    assert!(cost.len() >= w * np && out.len() >= w * np);
    assert!(line[0].len() >= st && line[1].len() >= st);
    assert!(v.l_prev.len() >= w * st && v.l_cur.len() >= w * st);
    assert!(v.m_prev.len() >= w && v.m_cur.len() >= w);
    debug_assert!(zeros[..st].iter().all(|&z| z == 0));
    let p1 = V::<S>::splat(pen.p1);
    let [la, lb] = line;
    let (mut hp, mut hc) = (la.as_mut_ptr(), lb.as_mut_ptr());
    let z = zeros.as_ptr();
    let mut hmin = 0u16;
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
            // SAFETY: `x < w`, so pixel `x` of the previous row, `x * st..(x + 1) * st`,
            // is inside `l_prev` (asserted above).
            (unsafe { vlp.add(x * st) }, v.m_prev[x])
        };
        let (hpm, vpm) = (V::<S>::splat(hm), V::<S>::splat(vm));
        let hj = V::<S>::splat(hm.wrapping_add(pen.p2));
        let vj = V::<S>::splat(vm.wrapping_add(pen.p2));
        let (mut hms, mut vms) = (V::<S>::splat(u16::MAX), V::<S>::splat(u16::MAX));
        // SAFETY: every pointer below is offset within the lengths asserted above: pixel
        // `x < w` at `x * np + o` (`o + LANES <= np`) in `cost`, `out`, at `o..o + LANES +
        // 2` of pixel `x` (stride `np + 2`) in the vertical state, of the line buffers and
        // of zeros.
        unsafe {
            let (cp, op) = (c0.add(x * np), o0.add(x * np));
            let vcur = vlc.add(x * st);
            for o in (0..np).step_by(LANES) {
                let c = V::<S>::load_bytes(cp.add(o));
                let tv = V::<S>::load(t.add(o));
                let h = step16(hprev.add(o), hpm, hj, p1, c).max(tv);
                let vv = step16(vprev.add(o), vpm, vj, p1, c).max(tv);
                h.store(hc.add(o + 1));
                vv.store(vcur.add(o + 1));
                emit::<_, FORWARD>(op.add(o), h.add(vv));
                hms = hms.min(h);
                vms = vms.min(vv);
            }
        }
        hmin = hms.hmin();
        v.m_cur[x] = vms.hmin();
        std::mem::swap(&mut hp, &mut hc);
    }
}

/// One pass's paths along the row in `u8` lanes (32 disparities per vector, `K` vectors
/// per pixel): the horizontal and the vertical path, and with `DIAG` the two diagonal
/// ones (whose previous pixel is the previous row's `x -/+ 1`). For the penalties of
/// `RowSgm::narrow_fits`: `L + p1` saturates (at 255, above every jump, so it never wins,
/// as the exact value would not), the rest is exact. The horizontal path is a chain from
/// pixel to pixel, so its state stays in registers: the neighbours `k -/+ 1` shifted in
/// across the vectors ([`Bytes::below`], [`Bytes::above`]; no store then misaligned
/// reload, which would stall the chain), its minimum broadcast back without leaving the
/// vector unit ([`Bytes::hmin_splat`]). Pairs of paths are summed in `u16` in disparity
/// order ([`Bytes::widening_add`]); the backward pass adds `fwd`. With 4 paths and up to 64
/// disparities (`K <= 2`) the backward pass also writes each pixel's winner to `best`: the
/// minimum of the keys `total << 6 | k` (every total, padding lanes' `4 x 255` included,
/// is below 1024, so a key fits 16 bits) is the smallest total at its smallest `k`.
///
/// Lengths are checked here (a panic, never an out-of-bounds access), with `np = 32 K`:
/// `cost`, `out` and (backward) `fwd` `w * np` for `w = out.len() / np`, `tail` `np`,
/// `zeros` `np + 2` (all 0), each row state used `w * (np + 2)` and `w`, `best` (winners)
/// `w`.
#[inline(always)]
pub(crate) fn row_u8<S: Isa, const FORWARD: bool, const K: usize, const DIAG: bool>(
    (tail, zeros, pen, first, best): (&[u8], &[u8], Pen, bool, &mut [u16]),
    rows: [Vert8; 3],
    cost: &[u8],
    fwd: &[u16],
    out: &mut [u16],
) {
    type B<S> = <S as Isa>::U8;
    type W<S> = <S as Isa>::U16;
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
    // The disparities of the (at most 4) 16-lane halves of a winners' pixel.
    let iota: [W<S>; 4] =
        std::array::from_fn(|j| W::<S>::iota().add(W::<S>::splat((j * LANES) as u16)));
    let p1 = B::<S>::splat(pen.p1 as u8);
    let p2 = B::<S>::splat(pen.p2 as u8);
    let pad = B::<S>::splat(u8::MAX);
    // `min(same, below + p1, above + p1, jump) - pm + c`, the step of the recurrence.
    let step = |below: B<S>, same: B<S>, above: B<S>, jump: B<S>, pm: B<S>, c: B<S>| {
        let best = same.min(jump).min(below.adds(p1).min(above.adds(p1)));
        c.add(best.sub(pm))
    };
    // SAFETY: every pointer below is offset within the lengths asserted above: pixel `x <
    // w` at `x * np + o` (`o + N <= np`) in `cost`, `out`, `fwd` and `tail`, at `o..o +
    // N + 2` of pixel `x` or `x -/+ 1 < w` (stride `np + 2`) in the row states and of
    // zeros.
    unsafe {
        let t = tail.as_ptr();
        let tails: [B<S>; K] = std::array::from_fn(|j| B::<S>::load(t.add(j * N)));
        let (c0, o0, z) = (cost.as_ptr(), out.as_mut_ptr(), zeros.as_ptr());
        // The horizontal path enters from a pixel of zeros with minimum 0: `L = C`.
        let mut hprev = [B::<S>::splat(0); K];
        let mut hpm = B::<S>::splat(0);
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
            let prev: [(*const u8, B<S>, B<S>); 3] = std::array::from_fn(|r| {
                let (p, m) = match from[r].filter(|_| !first && r < used) {
                    Some(q) => (rows[r].l_prev.as_ptr().add(q * st), rows[r].m_prev[q]),
                    None => (z, 0),
                };
                // Minima are at most SGM_MAX_COST, jumps below 255 (`narrow_fits`).
                let pm = B::<S>::splat(m as u8);
                (p, pm, B::<S>::splat(m.wrapping_add(pen.p2) as u8))
            });
            let hj = hpm.add(p2);
            let (cp, op) = (c0.add(x * np), o0.add(x * np));
            let mut hms = pad;
            let mut rms = [pad; 3];
            let mut keys = W::<S>::splat(u16::MAX);
            let mut hcur = [pad; K];
            for j in 0..K {
                let o = j * N;
                let c = B::<S>::load(cp.add(o));
                let a = hprev[j];
                let lower = if j == 0 { pad } else { hprev[j - 1] };
                let upper = if j + 1 == K { pad } else { hprev[j + 1] };
                let h = step(a.below(lower), a, a.above(upper), hj, hpm, c).max(tails[j]);
                hcur[j] = h;
                let mut l = [pad; 3];
                for r in 0..used {
                    let (pp, pm, jump) = prev[r];
                    let pp = pp.add(o);
                    let v = step(
                        B::<S>::load(pp),
                        B::<S>::load(pp.add(1)),
                        B::<S>::load(pp.add(2)),
                        jump,
                        pm,
                        c,
                    );
                    l[r] = v.max(tails[j]);
                    l[r].store(rows[r].l_cur.as_mut_ptr().add(x * st + o + 1));
                    rms[r] = rms[r].min(l[r]);
                }
                let (mut lo, mut hi) = h.widening_add(l[0]);
                if DIAG {
                    let (dlo, dhi) = l[1].widening_add(l[2]);
                    (lo, hi) = (lo.add(dlo), hi.add(dhi));
                }
                if !FORWARD {
                    let fp = fwd.as_ptr().add(x * np + o);
                    lo = lo.add(W::<S>::load(fp));
                    hi = hi.add(W::<S>::load(fp.add(LANES)));
                }
                lo.store(op.add(o));
                hi.store(op.add(o + LANES));
                if winners {
                    let key = |t: W<S>, k: W<S>| t.shl::<6>().or(k);
                    keys = keys.min(key(lo, iota[2 * j]).min(key(hi, iota[2 * j + 1])));
                }
                hms = hms.min(h);
            }
            hprev = hcur;
            if winners {
                best[x] = keys.hmin() & 63;
            }
            hpm = hms.hmin_splat();
            for r in 0..used {
                rows[r].m_cur[x] = rms[r].hmin() as u16;
            }
        }
    }
}
