//! Per-region statistics: the close rule and the nearness measures.
//!
//! Owns the split of the map into column stripes and everything counted in them. Knows
//! nothing about policies.

use core::ops::Range;

use crate::map::{DisparityView, is_valid};

/// What one region of one map holds.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
pub struct RegionStats {
    /// The columns of the region, `start..end`.
    pub columns: Range<usize>,
    /// Pixels in the region (columns times rows used).
    pub pixels: usize,
    /// Share of the region's pixels that hold a valid disparity.
    pub valid_share: f32,
    /// Share of the region's pixels (valid or not) that are close, i.e. whose disparity
    /// exceeds the close fraction of the maximum disparity.
    pub close_share: f32,
    /// The largest valid disparity in the region; `None` when no pixel is valid.
    pub nearest: Option<f32>,
    /// Robust nearness: the k-th largest valid disparity, where k is the number of close
    /// pixels that make the region close (`ceil(min_close_share * pixels)`, at least 1);
    /// `None` when fewer than k pixels are valid. Unlike [`nearest`](Self::nearest) it
    /// ignores a few noisy pixels.
    pub near: Option<f32>,
    /// Whether the region is close: at least k of its pixels are close (equivalently, `near`
    /// exceeds the threshold). Remembered nearness is not included here.
    pub close: bool,
}

/// Column stripe `i` of `n` in a map `width` wide: equal widths, remainder spread.
pub(crate) fn columns(i: usize, n: usize, width: usize) -> Range<usize> {
    (i * width / n)..((i + 1) * width / n)
}

/// Number of close pixels that make a region of `pixels` pixels close.
pub(crate) fn needed_close(min_close_share: f32, pixels: usize) -> usize {
    // A hair below the product so that e.g. 0.02 * 100 asks for 2, not 3, despite rounding.
    let k = (f64::from(min_close_share) * pixels as f64 - 1e-6).ceil();
    (k.max(1.0) as usize).min(pixels.max(1))
}

/// Measures `n` regions of `map` over `rows`, appending to `out` (cleared first).
///
/// `scratch` holds one region's valid values while the k-th largest is selected; it grows to
/// the largest region once and is reused.
pub(crate) fn measure(
    map: &DisparityView<'_>,
    n: usize,
    rows: Range<usize>,
    threshold: f32,
    min_close_share: f32,
    scratch: &mut Vec<f32>,
    out: &mut Vec<RegionStats>,
) {
    out.clear();
    let height = rows.len();
    for i in 0..n {
        let cols = columns(i, n, map.width());
        let pixels = cols.len() * height;
        scratch.clear();
        let mut close = 0usize;
        let mut nearest: Option<f32> = None;
        for y in rows.clone() {
            for &d in &map.row(y)[cols.clone()] {
                if is_valid(d) {
                    scratch.push(d);
                    if d > threshold {
                        close += 1;
                    }
                    nearest = Some(nearest.map_or(d, |m: f32| m.max(d)));
                }
            }
        }
        let k = needed_close(min_close_share, pixels);
        let valid = scratch.len();
        let near = (valid >= k).then(|| {
            let idx = valid - k;
            *scratch.select_nth_unstable_by(idx, f32::total_cmp).1
        });
        let share = |count: usize| count as f32 / pixels as f32;
        out.push(RegionStats {
            columns: cols,
            pixels,
            valid_share: share(valid),
            close_share: share(close),
            nearest,
            near,
            close: close >= k,
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stripes_cover_every_column_once() {
        for width in 1..40 {
            for n in 1..=width.min(7) {
                let mut next = 0;
                for i in 0..n {
                    let c = columns(i, n, width);
                    assert_eq!(c.start, next);
                    assert!(!c.is_empty(), "width {width}, {n} regions, region {i}");
                    next = c.end;
                }
                assert_eq!(next, width);
            }
        }
    }

    #[test]
    fn needed_close_counts() {
        assert_eq!(needed_close(0.02, 100), 2);
        assert_eq!(needed_close(0.02, 101), 3);
        assert_eq!(needed_close(0.02, 10), 1);
        assert_eq!(needed_close(1e-9, 10), 1);
        assert_eq!(needed_close(1.0, 10), 10);
        assert_eq!(needed_close(0.5, 3), 2);
    }
}
