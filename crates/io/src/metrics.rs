//! The Middlebury bad-pixel metrics.
//!
//! Convention (the shared data's README): bad-T is the share of evaluated pixels whose
//! estimate is more than T pixels from the ground truth, an invalid (missing) estimate
//! counting as bad. "nonocc" evaluates pixels whose mask is 255 (non-occluded), "all" those
//! whose mask is at least 128 (occluded too). Pixels without ground truth are never evaluated.
//! The average error is over non-occluded pixels with a valid estimate; density is the share
//! of non-occluded pixels with a valid estimate.

use serde::Serialize;
use stereo::{DisparityMap, GrayImage, is_valid};

/// The bad-pixel thresholds, in pixels: bad-0.5, bad-1, bad-2, bad-4.
pub const THRESHOLDS: [f32; 4] = [0.5, 1.0, 2.0, 4.0];

/// Quality of one disparity map against ground truth. Shares are percentages (0 to 100).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Metrics {
    /// bad-0.5, bad-1, bad-2, bad-4 over non-occluded pixels (mask 255).
    pub bad_nonocc: [f64; 4],
    /// bad-0.5, bad-1, bad-2, bad-4 over all evaluated pixels (mask >= 128).
    pub bad_all: [f64; 4],
    /// Mean absolute error over non-occluded pixels with a valid estimate, in pixels.
    pub avg_err: f64,
    /// Share of non-occluded pixels with a valid estimate.
    pub density: f64,
}

/// Compares `disp` with `gt` where `mask` says. Panics if the three sizes differ (scene
/// loading guarantees they agree).
pub fn evaluate(disp: &DisparityMap, gt: &DisparityMap, mask: &GrayImage) -> Metrics {
    assert_eq!((disp.width(), disp.height()), (gt.width(), gt.height()));
    assert_eq!((mask.width(), mask.height()), (gt.width(), gt.height()));
    let mut bad_n = [0usize; 4];
    let mut bad_a = [0usize; 4];
    let (mut n_nonocc, mut n_all, mut n_valid) = (0usize, 0usize, 0usize);
    let mut err_sum = 0f64;
    for ((&d, &g), &m) in disp
        .as_slice()
        .iter()
        .zip(gt.as_slice())
        .zip(mask.as_bytes())
    {
        if m < 128 || !is_valid(g) {
            continue;
        }
        let nonocc = m == 255;
        n_all += 1;
        n_nonocc += nonocc as usize;
        let err = is_valid(d).then(|| (d - g).abs());
        if let (Some(e), true) = (err, nonocc) {
            n_valid += 1;
            err_sum += e as f64;
        }
        for (i, t) in THRESHOLDS.iter().enumerate() {
            let bad = err.is_none_or(|e| e > *t);
            bad_a[i] += bad as usize;
            bad_n[i] += (bad && nonocc) as usize;
        }
    }
    let pct = |n: usize, of: usize| {
        if of == 0 {
            0.0
        } else {
            100.0 * n as f64 / of as f64
        }
    };
    Metrics {
        bad_nonocc: bad_n.map(|n| pct(n, n_nonocc)),
        bad_all: bad_a.map(|n| pct(n, n_all)),
        avg_err: if n_valid == 0 {
            0.0
        } else {
            err_sum / n_valid as f64
        },
        density: pct(n_valid, n_nonocc),
    }
}

/// The pixels [`evaluate`] scores on non-occluded ground: mask 255 with a known truth. A
/// scene without any cannot be scored (every share would be of nothing).
pub fn scored_pixels(gt: &DisparityMap, mask: &GrayImage) -> usize {
    gt.as_slice()
        .iter()
        .zip(mask.as_bytes())
        .filter(|&(&g, &m)| m == 255 && is_valid(g))
        .count()
}

impl Metrics {
    /// The mean of several metrics (each field averaged over scenes, as Middlebury does).
    pub fn mean(all: &[Metrics]) -> Option<Metrics> {
        if all.is_empty() {
            return None;
        }
        let n = all.len() as f64;
        let mut m = Metrics {
            bad_nonocc: [0.0; 4],
            bad_all: [0.0; 4],
            avg_err: 0.0,
            density: 0.0,
        };
        for x in all {
            for i in 0..4 {
                m.bad_nonocc[i] += x.bad_nonocc[i] / n;
                m.bad_all[i] += x.bad_all[i] / n;
            }
            m.avg_err += x.avg_err / n;
            m.density += x.density / n;
        }
        Some(m)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use stereo::INVALID;

    #[test]
    fn counts_invalid_as_bad_and_respects_masks() {
        // Five pixels: exact, 1.5 off, invalid, occluded 3 off, no ground truth.
        let gt = DisparityMap::from_vec(5, 1, vec![10.0, 10.0, 10.0, 10.0, f32::INFINITY]).unwrap();
        let d = DisparityMap::from_vec(5, 1, vec![10.0, 11.5, INVALID, 13.0, 1.0]).unwrap();
        let mask = GrayImage::from_vec(5, 1, vec![255, 255, 255, 128, 255]).unwrap();
        let m = evaluate(&d, &gt, &mask);
        let third = 100.0 / 3.0;
        assert_eq!(m.bad_nonocc, [2.0 * third, 2.0 * third, third, third]);
        assert_eq!(m.bad_all, [75.0, 75.0, 50.0, 25.0]);
        assert_eq!(m.avg_err, 0.75);
        assert!((m.density - 2.0 * third).abs() < 1e-9);
    }

    #[test]
    fn mean_averages_fields() {
        let a = Metrics {
            bad_nonocc: [10.0; 4],
            bad_all: [20.0; 4],
            avg_err: 1.0,
            density: 90.0,
        };
        let b = Metrics {
            bad_nonocc: [30.0; 4],
            bad_all: [40.0; 4],
            avg_err: 3.0,
            density: 70.0,
        };
        let m = Metrics::mean(&[a, b]).unwrap();
        assert_eq!(
            (m.bad_nonocc[2], m.bad_all[0], m.avg_err, m.density),
            (20.0, 30.0, 2.0, 80.0)
        );
        assert!(Metrics::mean(&[]).is_none());
    }
}
