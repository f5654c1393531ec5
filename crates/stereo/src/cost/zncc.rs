//! ZNCC from window sums: the formula the fast kernels and the reference share, so that both
//! give the same bits.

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
}
