//! Map-level post-processing: the speckle filter, scanline hole filling and the confidence
//! they leave.

use crate::disparity::{INVALID, is_valid};
use crate::params::Speckle;
use crate::segment::Confidence;

/// Scratch for the speckle filter, sized once.
#[derive(Debug)]
pub(crate) struct SpeckleScratch {
    seen: Vec<bool>,
    region: Vec<u32>,
}

impl SpeckleScratch {
    pub(crate) fn new(pixels: usize) -> Self {
        Self {
            seen: vec![false; pixels],
            region: Vec::with_capacity(pixels),
        }
    }
}

/// Invalidates 4-connected regions (neighbours within `max_diff`) of at most `max_size`
/// pixels. A flood fill per region; the region list never grows past its capacity.
pub(crate) fn remove_speckles(
    map: &mut [f32],
    w: usize,
    h: usize,
    sp: Speckle,
    s: &mut SpeckleScratch,
) {
    s.seen.fill(false);
    for start in 0..w * h {
        if s.seen[start] || !is_valid(map[start]) {
            continue;
        }
        s.region.clear();
        s.region.push(start as u32);
        s.seen[start] = true;
        let mut i = 0;
        while i < s.region.len() {
            let p = s.region[i] as usize;
            i += 1;
            let (x, y) = (p % w, p / w);
            let d = map[p];
            let mut visit = |q: usize| {
                if !s.seen[q] && is_valid(map[q]) && (map[q] - d).abs() <= sp.max_diff {
                    s.seen[q] = true;
                    s.region.push(q as u32);
                }
            };
            if x > 0 {
                visit(p - 1);
            }
            if x + 1 < w {
                visit(p + 1);
            }
            if y > 0 {
                visit(p - w);
            }
            if y + 1 < h {
                visit(p + w);
            }
        }
        if s.region.len() <= sp.max_size {
            for &p in &s.region {
                map[p as usize] = INVALID;
            }
        }
    }
}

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

/// Each pixel's confidence from the map alone: measured where valid, else invalid (the
/// confidence without the segmentation stage, which sets its own).
pub(crate) fn mark_measured(map: &[f32], conf: &mut [Confidence]) {
    for (c, &d) in conf.iter_mut().zip(map) {
        *c = if is_valid(d) {
            Confidence::Measured
        } else {
            Confidence::Invalid
        };
    }
}

/// After [`fill_holes`]: the invalid pixels that now hold a disparity were hole-filled.
pub(crate) fn mark_hole_filled(map: &[f32], conf: &mut [Confidence]) {
    for (c, &d) in conf.iter_mut().zip(map) {
        if *c == Confidence::Invalid && is_valid(d) {
            *c = Confidence::HoleFilled;
        }
    }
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
