//! Scanline hole filling, and each pixel's confidence from the map after the filters.

use crate::base::disparity::{Confidence, INVALID, is_valid};
use crate::base::par::each;

/// Fills each run of invalid pixels on a row with the farther (smaller) of the valid
/// disparities at its two ends, or the one end there is. Rows with no valid pixel stay.
pub(crate) fn fill_holes(map: &mut [f32], w: usize) {
    for row in map.chunks_exact_mut(w) {
        let mut x = 0;
        while x < w {
            if is_valid(row[x]) {
                x += 1;
                continue;
            }
            let start = x;
            while x < w && !is_valid(row[x]) {
                x += 1;
            }
            let before = start.checked_sub(1).map(|i| row[i]);
            let after = (x < w).then(|| row[x]);
            let fill = match (before, after) {
                (Some(a), Some(b)) => a.min(b),
                (Some(a), None) | (None, Some(a)) => a,
                (None, None) => INVALID,
            };
            row[start..x].fill(fill);
        }
    }
}

/// The per-row stages after the speckle filter and the segment fill, in row strips on
/// `pool`: each pixel's confidence from the map alone where `mark` (measured where valid,
/// else invalid: the confidence without the segment fill, which sets its own), then with
/// `fill` the holes filled ([`fill_holes`]) and marked [`Confidence::HoleFilled`].
pub(crate) fn finish_rows(
    map: &mut [f32],
    conf: &mut [Confidence],
    w: usize,
    mark: bool,
    fill: bool,
    pool: Option<&rayon::ThreadPool>,
) {
    let rows = |(map, conf): (&mut [f32], &mut [Confidence])| {
        if mark {
            for (c, &d) in conf.iter_mut().zip(&*map) {
                *c = if is_valid(d) {
                    Confidence::Measured
                } else {
                    Confidence::Invalid
                };
            }
        }
        if fill {
            fill_holes(map, w);
            for (c, &d) in conf.iter_mut().zip(&*map) {
                if *c == Confidence::Invalid && is_valid(d) {
                    *c = Confidence::HoleFilled;
                }
            }
        }
    };
    let h = map.len() / w.max(1);
    // Four runs of rows per thread, taken as the threads get to them.
    let pieces = pool.map_or(1, |p| 4 * p.current_num_threads());
    let per = h.div_ceil(pieces).max(1) * w;
    each(pool, map.chunks_mut(per).zip(conf.chunks_mut(per)), rows);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fill_takes_the_farther_neighbour() {
        let mut row = vec![INVALID, 5.0, INVALID, INVALID, 9.0, INVALID];
        fill_holes(&mut row, 6);
        assert_eq!(row, [5.0, 5.0, 5.0, 5.0, 9.0, 9.0]);
        let mut empty = vec![INVALID; 3];
        fill_holes(&mut empty, 3);
        assert_eq!(empty, [INVALID; 3]);
    }
}
