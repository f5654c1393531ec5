//! Choosing a disparity from a pixel's cost curve: winner-take-all, uniqueness, sub-pixel
//! fit; and the formulas the fast kernels and the references share, so that both give the
//! same bits (ZNCC from window sums, SGM cost normalisation).

use crate::params::{PostParams, Subpixel};

/// A cost-curve entry that was not searched (the right window would leave the image).
pub(crate) const UNSEARCHED: u32 = u32::MAX;

/// Costs in the SGM volume are normalised to `0..=SGM_MAX_COST`.
pub(crate) const SGM_MAX_COST: u16 = 63;

/// ZNCC costs are `(1 - zncc) * ZNCC_SCALE`, so `0..=2 * ZNCC_SCALE`.
pub(crate) const ZNCC_SCALE: u32 = 1024;

/// The ZNCC cost of a window pair from its `n` pixels' sums: `sl = sum L`, `sll = sum L^2`,
/// `sr`, `srr` likewise, `slr = sum L*R`. A flat window (zero variance) has no correlation:
/// cost `ZNCC_SCALE` (zncc 0).
#[inline]
pub(crate) fn zncc_cost(n: u64, sl: u64, sll: u64, sr: u64, srr: u64, slr: u64) -> u32 {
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
    let full = if unit == 0 {
        2 * ZNCC_SCALE as u64
    } else {
        unit * area
    };
    ((cost as u64 * SGM_MAX_COST as u64) / full.max(1)).min(SGM_MAX_COST as u64) as u16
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
fn argmin(curve: &[u32]) -> Option<(u32, usize)> {
    const L: usize = 16;
    let (chunks, tail) = curve.as_chunks::<L>();
    let mut lanes = [u32::MAX; L];
    for c in chunks {
        for i in 0..L {
            lanes[i] = lanes[i].min(c[i]);
        }
    }
    let m = tail
        .iter()
        .copied()
        .fold(lanes.into_iter().min()?, u32::min);
    if curve.is_empty() {
        return None;
    }
    for (j, c) in chunks.iter().enumerate() {
        if c.contains(&m) {
            return Some((m, j * L + c.iter().position(|&v| v == m)?));
        }
    }
    Some((m, chunks.len() * L + tail.iter().position(|&v| v == m)?))
}

/// Selects from a cost curve ([`UNSEARCHED`] where not searched): the winner `k` (ties to
/// the smallest) and its refined position, or `None` when nothing was searched or the
/// uniqueness test fails.
#[inline(always)]
pub(crate) fn select(curve: &[u32], post: &PostParams) -> Option<(usize, f32)> {
    let (c1, k1) = argmin(curve)?;
    if c1 == UNSEARCHED {
        return None;
    }
    if post.uniqueness > 0 {
        let margin = 100 - post.uniqueness as u64;
        let beaten = curve.iter().enumerate().any(|(k, &c)| {
            k.abs_diff(k1) > 1 && c != UNSEARCHED && (c as u64) * margin < (c1 as u64) * 100
        });
        if beaten {
            return None;
        }
    }
    let mut pos = k1 as f32;
    if post.subpixel != Subpixel::None && k1 > 0 && k1 + 1 < curve.len() {
        let (c0, c2) = (curve[k1 - 1], curve[k1 + 1]);
        if c0 != UNSEARCHED && c2 != UNSEARCHED {
            pos += subpixel_offset(post.subpixel, c0, c1, c2);
        }
    }
    Some((k1, pos))
}

#[cfg(test)]
mod tests {
    use super::*;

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
