//! Choosing a disparity from a pixel's cost curve: winner-take-all, uniqueness, sub-pixel
//! fit; and the formulas the fast kernels and the references share, so that both give the
//! same bits (ZNCC from window sums, SGM cost normalisation).

use crate::cost::Lane;
use crate::params::{PostParams, Subpixel};

/// A cost-curve entry that was not searched (the right window would leave the image).
pub(crate) const UNSEARCHED: u32 = u32::MAX;

/// Costs in the SGM volume are normalised to `0..=SGM_MAX_COST`.
pub(crate) const SGM_MAX_COST: u16 = 63;

/// ZNCC costs are `(1 - zncc) * ZNCC_SCALE`, so `0..=2 * ZNCC_SCALE`.
pub(crate) const ZNCC_SCALE: u32 = 1024;

/// The ZNCC cost of a window pair from its `n` pixels' sums: `sl = sum L`, `sll = sum L^2`,
/// `sr`, `srr` likewise, `slr = sum L*R`, for pixel values of at most 255. A flat window
/// (zero variance) has no correlation: cost `ZNCC_SCALE` (zncc 0).
///
/// Up to [`ZNCC_F64_PIXELS`] pixels it computes in `f64`, which gives the bits of the exact
/// integer formula ([`zncc_cost_wide`]): every product and difference there is an integer
/// of at most `2^52` (`sl <= 255 n <= 2^26`, `n sll <= 255^2 n^2 <= 2^52`, likewise `sl sr`
/// and `n slr`), so `f64` holds it exactly, and the rest (`vl * vr`, the square root, the
/// division) is the same `f64` arithmetic in both.
#[inline]
pub(crate) fn zncc_cost(n: u64, sl: u64, sll: u64, sr: u64, srr: u64, slr: u64) -> u32 {
    if n > ZNCC_F64_PIXELS {
        return zncc_cost_wide(n, sl, sll, sr, srr, slr);
    }
    debug_assert!(sl <= 255 * n && sr <= 255 * n && sll <= 65025 * n && srr <= 65025 * n);
    let (n, sl, sll, sr, srr, slr) = (
        n as f64, sl as f64, sll as f64, sr as f64, srr as f64, slr as f64,
    );
    let vl = n * sll - sl * sl;
    let vr = n * srr - sr * sr;
    if vl <= 0.0 || vr <= 0.0 {
        return ZNCC_SCALE;
    }
    let z = (n * slr - sl * sr) / (vl * vr).sqrt();
    round_half_up((1.0 - z.clamp(-1.0, 1.0)) * ZNCC_SCALE as f64)
}

/// `v.round()` for `0 <= v < 2^31`, without the library call `f64::round` is on baseline
/// x86-64: the truncation is exact, and so is the fraction `v - t` (`v` has no bits below
/// its own ulp, which `t`'s subtraction keeps), so comparing it with one half rounds halves
/// up as `round` does.
#[inline(always)]
fn round_half_up(v: f64) -> u32 {
    let t = v as u32;
    t + (v - t as f64 >= 0.5) as u32
}

/// The window size up to which [`zncc_cost`] computes in `f64` (`2^18` pixels).
pub(crate) const ZNCC_F64_PIXELS: u64 = 1 << 18;

/// [`zncc_cost`] in exact integer arithmetic (`i128`) up to the final `f64` steps.
pub(crate) fn zncc_cost_wide(n: u64, sl: u64, sll: u64, sr: u64, srr: u64, slr: u64) -> u32 {
    let (n, sl, sll, sr, srr, slr) = (
        n as i128,
        sl as i128,
        sll as i128,
        sr as i128,
        srr as i128,
        slr as i128,
    );
    let vl = n * sll - sl * sl;
    let vr = n * srr - sr * sr;
    if vl <= 0 || vr <= 0 {
        return ZNCC_SCALE;
    }
    let z = (n * slr - sl * sr) as f64 / ((vl as f64) * (vr as f64)).sqrt();
    ((1.0 - z.clamp(-1.0, 1.0)) * ZNCC_SCALE as f64).round() as u32
}

/// A window cost (summed over `area` pixels) scaled to the SGM range `0..=63`; `unit` is the
/// largest per-pixel cost (0 for ZNCC, whose cost is already a per-window measure).
#[inline]
pub(crate) fn sgm_normalise(cost: u32, area: u64, unit: u64) -> u16 {
    if cost == UNSEARCHED {
        return SGM_MAX_COST;
    }
    let full = sgm_full(area, unit);
    ((cost as u64 * SGM_MAX_COST as u64) / full).min(SGM_MAX_COST as u64) as u16
}

/// The divisor of [`sgm_normalise`]: the largest window cost, `unit * area` (ZNCC: its
/// full scale), at least 1.
#[inline]
fn sgm_full(area: u64, unit: u64) -> u64 {
    if unit == 0 {
        2 * ZNCC_SCALE as u64
    } else {
        unit * area
    }
    .max(1)
}

/// [`sgm_normalise`] for one divisor as a multiply and a shift, with no division per cost:
/// `min(63, floor(c * m / 2^s))` with `m = ceil(63 * 2^s / d)` and `2^s >= d^2`.
///
/// It equals `min(63, floor(63 c / d))` for every `c`: write `m d = 63 * 2^s + e` with
/// `0 <= e < d`; then `c m / 2^s = 63 c / d + c e / (d 2^s)`. For `c <= d` the second term is
/// below `d^2 / (d 2^s) <= 1 / d`, and `63 c / d` is either an integer or at least `1 / d`
/// below the next one, so the floor is unchanged. For `c > d` both sides are at least 63
/// before the `min`. `m < 2^32` (so `c * m` fits in `u64`, and vectorises as a 32 x 32-bit
/// multiply) needs `d <= 2^25`; larger divisors (SSD over windows wider than 31) get `None`
/// and keep the division. `tests::sgm_scale_equals_division` checks it exhaustively for small
/// divisors.
#[derive(Debug, Clone, Copy)]
pub(crate) struct SgmScale {
    m: u32,
    shift: u32,
}

impl SgmScale {
    pub(crate) fn new(area: u64, unit: u64) -> Option<Self> {
        let d = sgm_full(area, unit);
        if d > 1 << 25 {
            return None;
        }
        let log = 64 - (d - 1).leading_zeros(); // ceil(log2 d)
        let shift = 2 * log;
        let m = ((SGM_MAX_COST as u64) << shift).div_ceil(d);
        Some(Self {
            m: u32::try_from(m).ok()?,
            shift,
        })
    }

    /// Whether [`SgmScale::apply_small`] applies: `d <= 4096`, so `shift <= 24` and
    /// `min(c, d) * m <= 63 * 2^shift + d` fits in `u32`.
    #[inline(always)]
    pub(crate) fn small(self) -> bool {
        self.shift <= 24
    }

    /// [`SgmScale::apply`] in `u32` arithmetic, for a [`small`](SgmScale::small) scale:
    /// clamping `c` to `d` first changes nothing (both give 63 from `c = d` on).
    #[inline(always)]
    pub(crate) fn apply_small(self, c: u32, d: u32) -> u8 {
        ((c.min(d) * self.m) >> self.shift).min(SGM_MAX_COST as u32) as u8
    }

    /// The multiplier and the shift: `floor(c * m / 2^shift)` (for the vector kernels).
    #[cfg(any(target_arch = "x86_64", target_arch = "aarch64"))]
    #[inline(always)]
    pub(crate) fn parts(self) -> (u32, u32) {
        (self.m, self.shift)
    }

    /// `sgm_normalise(c, area, unit)` for the `area` and `unit` of [`SgmScale::new`].
    #[inline(always)]
    pub(crate) fn apply(self, c: u32) -> u8 {
        ((c as u64 * self.m as u64) >> self.shift).min(SGM_MAX_COST as u64) as u8
    }
}

/// Normalises one pixel's window costs (`UNSEARCHED` included) into `out`: the costs of
/// [`sgm_normalise`], as `u8`, then zeros for the padding lanes beyond `costs.len()`.
#[inline(always)]
pub(crate) fn sgm_normalise_pixel(costs: &[u32], area: u64, unit: u64, out: &mut [u8]) {
    let (o, pad) = out.split_at_mut(costs.len());
    match SgmScale::new(area, unit) {
        Some(s) if s.small() => {
            let d = sgm_full(area, unit) as u32;
            for (o, &c) in o.iter_mut().zip(costs) {
                *o = s.apply_small(c, d);
            }
        }
        Some(s) => {
            for (o, &c) in o.iter_mut().zip(costs) {
                *o = s.apply(c);
            }
        }
        None => {
            for (o, &c) in o.iter_mut().zip(costs) {
                *o = sgm_normalise(c, area, unit) as u8;
            }
        }
    }
    if !pad.is_empty() {
        pad.fill(0);
    }
}

/// The sub-pixel offset (within +-0.5) of a minimum `c1` between neighbours `c0` and `c2`.
#[inline]
pub(crate) fn subpixel_offset(kind: Subpixel, c0: u32, c1: u32, c2: u32) -> f32 {
    let (c0, c1, c2) = (c0 as f64, c1 as f64, c2 as f64);
    let off = match kind {
        Subpixel::None => 0.0,
        Subpixel::Parabola => {
            let denom = c0 + c2 - 2.0 * c1;
            if denom > 0.0 {
                (c0 - c2) / (2.0 * denom)
            } else {
                0.0
            }
        }
        Subpixel::Equiangular => {
            let m = c0.max(c2) - c1;
            if m > 0.0 { (c0 - c2) / (2.0 * m) } else { 0.0 }
        }
    };
    off.clamp(-0.5, 0.5) as f32
}

/// The smallest value and its first index, in two vectorisable passes: a lane-wise minimum
/// over fixed chunks, then a chunked search for the first lane equal to it.
#[inline(always)]
pub(crate) fn argmin<T: Lane>(curve: &[T]) -> Option<(T, usize)> {
    const L: usize = 16;
    let (chunks, tail) = curve.as_chunks::<L>();
    let mut lanes = [T::MAX; L];
    for c in chunks {
        for i in 0..L {
            lanes[i] = lanes[i].min(c[i]);
        }
    }
    let m = tail.iter().copied().fold(lanes.into_iter().min()?, T::min);
    if curve.is_empty() {
        return None;
    }
    for (j, c) in chunks.iter().enumerate() {
        // A bit mask of the lanes equal to the minimum (compare and move-mask).
        let mut bits = 0u32;
        for (i, &v) in c.iter().enumerate() {
            bits |= ((v == m) as u32) << i;
        }
        if bits != 0 {
            return Some((m, j * L + bits.trailing_zeros() as usize));
        }
    }
    Some((m, chunks.len() * L + tail.iter().position(|&v| v == m)?))
}

/// [`argmin`] of a `u16` curve with AVX2: a vertical minimum over whole vectors, the
/// horizontal one with `phminposuw`, then the first equal lane by compare and move-mask.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline]
pub(crate) fn argmin_u16_avx2(curve: &[u16]) -> Option<(u16, usize)> {
    use std::arch::x86_64::*;
    let (chunks, tail) = curve.as_chunks::<16>();
    if chunks.is_empty() {
        return argmin(curve);
    }
    let load = |c: &[u16; 16]| {
        // SAFETY: `c` is 16 `u16`s, 32 readable bytes; the load is unaligned.
        unsafe { _mm256_loadu_si256(c.as_ptr().cast()) }
    };
    let mut mv = _mm256_set1_epi16(-1);
    for c in chunks {
        mv = _mm256_min_epu16(mv, load(c));
    }
    let half = _mm_min_epu16(
        _mm256_castsi256_si128(mv),
        _mm256_extracti128_si256::<1>(mv),
    );
    let m = tail.iter().fold(
        _mm_extract_epi16::<0>(_mm_minpos_epu16(half)) as u16,
        |a, &t| a.min(t),
    );
    let mb = _mm256_set1_epi16(m as i16);
    for (j, c) in chunks.iter().enumerate() {
        let bits = _mm256_movemask_epi8(_mm256_cmpeq_epi16(load(c), mb)) as u32;
        if bits != 0 {
            return Some((m, j * 16 + bits.trailing_zeros() as usize / 2));
        }
    }
    Some((m, chunks.len() * 16 + tail.iter().position(|&v| v == m)?))
}

/// Selects from a cost curve ([`UNSEARCHED`] where not searched): the winner `k` (ties to
/// the smallest) and its refined position, or `None` when nothing was searched or the
/// uniqueness test fails.
#[inline(always)]
pub(crate) fn select<T: Lane>(curve: &[T], post: &PostParams) -> Option<(usize, f32)> {
    select_with(curve, post, argmin(curve))
}

/// [`select`] given the curve's [`argmin`] (computed by whichever kernel suits the caller).
#[inline(always)]
pub(crate) fn select_with<T: Lane>(
    curve: &[T],
    post: &PostParams,
    min: Option<(T, usize)>,
) -> Option<(usize, f32)> {
    let (c1, k1) = min?;
    let c1 = c1.get();
    if c1 == UNSEARCHED {
        return None;
    }
    if post.uniqueness > 0 {
        let margin = 100 - post.uniqueness as u64;
        let beaten = curve.iter().enumerate().any(|(k, &c)| {
            let c = c.get();
            k.abs_diff(k1) > 1 && c != UNSEARCHED && (c as u64) * margin < (c1 as u64) * 100
        });
        if beaten {
            return None;
        }
    }
    let mut pos = k1 as f32;
    if post.subpixel != Subpixel::None && k1 > 0 && k1 + 1 < curve.len() {
        let (c0, c2) = (curve[k1 - 1].get(), curve[k1 + 1].get());
        if c0 != UNSEARCHED && c2 != UNSEARCHED {
            pos += subpixel_offset(post.subpixel, c0, c1, c2);
        }
    }
    Some((k1, pos))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The sums of a window pair: `n` pixels from `l` and `r`.
    fn sums(l: &[u64], r: &[u64]) -> [u64; 6] {
        let n = l.len() as u64;
        let f = |v: &[u64]| (v.iter().sum::<u64>(), v.iter().map(|a| a * a).sum::<u64>());
        let ((sl, sll), (sr, srr)) = (f(l), f(r));
        [
            n,
            sl,
            sll,
            sr,
            srr,
            l.iter().zip(r).map(|(a, b)| a * b).sum(),
        ]
    }

    #[test]
    fn zncc_in_f64_gives_the_exact_formulas_bits() {
        let mut s = 7u64;
        let mut next = |m: u64| {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (s >> 33) % m
        };
        let check = |l: &[u64], r: &[u64]| {
            let [n, sl, sll, sr, srr, slr] = sums(l, r);
            assert_eq!(
                zncc_cost(n, sl, sll, sr, srr, slr),
                zncc_cost_wide(n, sl, sll, sr, srr, slr),
                "n {n}"
            );
        };
        for _ in 0..3000 {
            let n = 1 + next(4000) as usize;
            // Full-range, low-contrast, near-flat and correlated windows.
            let (span, base) = [(256, 0), (4, next(252)), (2, 254), (256, 0)][next(4) as usize];
            let l: Vec<u64> = (0..n).map(|_| base + next(span)).collect();
            let r: Vec<u64> = if next(2) == 0 {
                l.iter().map(|&a| (a * 3 / 4 + next(8)).min(255)).collect()
            } else {
                (0..n).map(|_| base + next(span)).collect()
            };
            check(&l, &r);
        }
        // The largest windows of the f64 path, at the extremes of the bound.
        let n = ZNCC_F64_PIXELS as usize;
        let ramp: Vec<u64> = (0..n).map(|i| (i % 256) as u64).collect();
        let full: Vec<u64> = (0..n).map(|i| if i % 2 == 0 { 255 } else { 0 }).collect();
        let noise: Vec<u64> = (0..n).map(|_| next(256)).collect();
        for (l, r) in [
            (&ramp, &full),
            (&full, &full),
            (&noise, &ramp),
            (&full, &noise),
        ] {
            check(l, r);
        }
    }

    #[test]
    fn zncc_is_zero_for_identical_and_two_for_inverted_windows() {
        // L = [1, 2, 3], R = L: zncc 1, cost 0. R = [3, 2, 1]: zncc -1, cost 2048.
        assert_eq!(zncc_cost(3, 6, 14, 6, 14, 14), 0);
        assert_eq!(zncc_cost(3, 6, 14, 6, 14, 10), 2048);
        // A brighter, higher-contrast copy (R = 2L + 10) still correlates perfectly.
        let r: [u64; 3] = [12, 14, 16];
        let (sr, srr, slr) = (r.iter().sum(), r.iter().map(|v| v * v).sum(), 12 + 28 + 48);
        assert_eq!(zncc_cost(3, 6, 14, sr, srr, slr), 0);
        assert_eq!(zncc_cost(3, 6, 12, 6, 14, 14), ZNCC_SCALE); // flat left window
    }

    #[test]
    fn subpixel_fits_find_the_true_minimum_of_symmetric_curves() {
        // A parabola with its minimum at +0.25: costs at -1, 0, 1 of (x - 0.25)^2 * 16.
        let p = subpixel_offset(Subpixel::Parabola, 25, 1, 9);
        assert!((p - 0.25).abs() < 1e-6, "{p}");
        // A V with its minimum at -0.25: |x + 0.25| * 8 at -1, 0, 1.
        let e = subpixel_offset(Subpixel::Equiangular, 6, 2, 10);
        assert!((e + 0.25).abs() < 1e-6, "{e}");
        assert_eq!(subpixel_offset(Subpixel::Parabola, 5, 5, 5), 0.0);
    }

    #[test]
    fn sgm_scale_equals_division() {
        // Every divisor up to 4096 with every cost up to it (and beyond), then sampled larger
        // divisors up to the 2^25 limit, their edges and multiples included.
        let check = |area: u64, unit: u64| {
            let d = sgm_full(area, unit);
            let s = SgmScale::new(area, unit).expect("divisor within the limit");
            let cs = (0..=d.min(5000))
                .chain((0..64).flat_map(|j| {
                    let t = j * d / 63;
                    [t.saturating_sub(1), t, t + 1]
                }))
                .chain([d - 1, d, d + 1, 2 * d, u32::MAX as u64 - 1, u32::MAX as u64]);
            for c in cs.filter(|&c| c <= u32::MAX as u64) {
                assert_eq!(
                    s.apply(c as u32) as u16,
                    sgm_normalise(c as u32, area, unit),
                    "c {c} d {d}"
                );
            }
        };
        for d in 1..=4200 {
            check(d, 1);
        }
        let mut x = 12345u64;
        for _ in 0..2000 {
            x = x
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            check(1 + (x >> 20) % (1 << 25), 1);
        }
        for (area, unit) in [
            (1, 0),
            (81, 255),
            (441, 62 * 62),
            (3969, 255),
            (3969, 64),
            (8, 1 << 22),
        ] {
            check(area, unit);
        }
        assert!(SgmScale::new(3969, 255 * 255).is_none());
    }

    #[test]
    fn uniqueness_rejects_a_second_minimum_far_away() {
        let curve = [50u32, 10, 40, 60, 11, 70];
        let post = PostParams {
            uniqueness: 15,
            ..Default::default()
        };
        assert_eq!(select(&curve, &PostParams::default()).unwrap().0, 1);
        assert!(select(&curve, &post).is_none());
        let unique = [50u32, 10, 40, 60, 30, 70];
        assert_eq!(select(&unique, &post).unwrap().0, 1);
        assert!(select(&[UNSEARCHED; 3], &post).is_none());
    }
}
