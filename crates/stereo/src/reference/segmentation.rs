//! The segmentation stage's references: Felzenszwalb-Huttenlocher segmentation and the
//! segmentation-guided fill ([`crate::segment`]), spelled out.

use crate::base::disparity::{Confidence, DisparityMap, is_valid};
use crate::base::image::ImageView;
use crate::base::params::{DisparityRange, SegmentParams};
use crate::post::segment::{block_mean, fit, is_candidate, pack, seed};

/// Felzenszwalb-Huttenlocher segmentation as [`crate::segment`] defines it, spelled out: each
/// node's block summed pixel by pixel, every edge listed with its weight and sorted,
/// components kept as member lists (the smaller relabelled into the larger), segments
/// numbered by first pixel. Returns the segment of every pixel, row-major.
pub fn segment(left: &ImageView, k: u32, min_size: u32) -> Vec<u32> {
    let (pw, ph) = (left.width(), left.height());
    let (w, h) = (pw.div_ceil(2), ph.div_ceil(2));
    let node_of = |x: usize, y: usize| (y / 2) * w + x / 2;
    let (mut sum, mut count) = (vec![0u32; w * h], vec![0u32; w * h]);
    for y in 0..ph {
        for x in 0..pw {
            sum[node_of(x, y)] += left.get(x, y) as u32;
            count[node_of(x, y)] += 1;
        }
    }
    let grey: Vec<u8> = sum
        .iter()
        .zip(&count)
        .map(|(&s, &c)| block_mean(s, c))
        .collect();
    let mut edges = Vec::new();
    for p in 0..w * h {
        let (x, y) = (p % w, p / w);
        if x + 1 < w {
            edges.push((grey[p].abs_diff(grey[p + 1]), 2 * p, p, p + 1));
        }
        if y + 1 < h {
            edges.push((grey[p].abs_diff(grey[p + w]), 2 * p + 1, p, p + w));
        }
    }
    edges.sort();
    let mut comp: Vec<usize> = (0..w * h).collect();
    let mut members: Vec<Vec<usize>> = (0..w * h).map(|p| vec![p]).collect();
    let mut internal = vec![0u8; w * h];
    // The smaller component's pixels join the larger; returns the union's number.
    let merge = |comp: &mut [usize], members: &mut [Vec<usize>], a: usize, b: usize| {
        let (big, small) = if members[a].len() >= members[b].len() {
            (a, b)
        } else {
            (b, a)
        };
        let moved = std::mem::take(&mut members[small]);
        for &q in &moved {
            comp[q] = big;
        }
        members[big].extend(moved);
        big
    };
    for &(wt, _, p, q) in &edges {
        let (a, b) = (comp[p], comp[q]);
        let close = |c: usize| (wt - internal[c]) as u64 * members[c].len() as u64 <= k as u64;
        if a != b && close(a) && close(b) {
            let r = merge(&mut comp, &mut members, a, b);
            internal[r] = wt;
        }
    }
    for &(_, _, p, q) in &edges {
        let (a, b) = (comp[p], comp[q]);
        if a != b && members[a].len().min(members[b].len()) < min_size as usize {
            merge(&mut comp, &mut members, a, b);
        }
    }
    let mut number = vec![u32::MAX; w * h];
    let mut next = 0;
    let mut labels = vec![0; pw * ph];
    for y in 0..ph {
        for x in 0..pw {
            let c = comp[node_of(x, y)];
            if number[c] == u32::MAX {
                number[c] = next;
                next += 1;
            }
            labels[y * pw + x] = number[c];
        }
    }
    labels
}

/// The segmentation-guided fill as [`crate::segment`] defines it, spelled out: each node's
/// neighbouring segments found by walking from it, samples listed per segment by looking at
/// every pixel, and every invalid pixel of an accepted segment tested. Returns the
/// confidence of every pixel.
pub fn segment_fill(
    p: &SegmentParams,
    range: DisparityRange,
    left: &ImageView,
    map: &mut DisparityMap,
) -> Vec<Confidence> {
    let (w, h) = (map.width(), map.height());
    let labels = segment(left, p.k, p.min_size);
    let segs = labels.iter().max().map_or(0, |&l| l as usize + 1);
    let measured: Vec<bool> = map.as_slice().iter().map(|&d| is_valid(d)).collect();
    // The node grid's labels: a node's segment is that of its first pixel.
    let (hw, hh) = (w.div_ceil(2), h.div_ceil(2));
    let node = |x: i64, y: i64| labels[(2 * y) as usize * w + (2 * x) as usize];
    let reach = p.reach as i64;
    let mut near: Vec<Vec<usize>> = vec![Vec::new(); hw * hh];
    for ny in 0..hh as i64 {
        for nx in 0..hw as i64 {
            let own = node(nx, ny);
            let list = &mut near[ny as usize * hw + nx as usize];
            list.push(own as usize);
            for (dx, dy) in [(-1, 0), (1, 0), (0, -1), (0, 1)] {
                let first_other = (1..=reach)
                    .map(|j| (nx + j * dx, ny + j * dy))
                    .take_while(|&(x, y)| {
                        (0..hw as i64).contains(&x) && (0..hh as i64).contains(&y)
                    })
                    .map(|(x, y)| node(x, y))
                    .find(|&t| t != own);
                if let Some(t) = first_other
                    && !list.contains(&(t as usize))
                {
                    list.push(t as usize);
                }
            }
        }
    }
    let mut samples: Vec<Vec<u32>> = vec![Vec::new(); segs];
    let (mut size, mut valid, mut first) = (vec![0; segs], vec![0; segs], vec![usize::MAX; segs]);
    for q in 0..w * h {
        let s = labels[q] as usize;
        size[s] += 1;
        valid[s] += measured[q] as usize;
        first[s] = first[s].min(q);
    }
    for ny in 0..hh {
        for nx in 0..hw {
            // The node's first measured pixel, row-major in its block.
            let sample = (2 * ny..(2 * ny + 2).min(h))
                .flat_map(|y| (2 * nx..(2 * nx + 2).min(w)).map(move |x| (x, y)))
                .find(|&(x, y)| measured[y * w + x]);
            if let Some((x, y)) = sample {
                for &t in &near[ny * hw + nx] {
                    samples[t].push(pack(x, y));
                }
            }
        }
    }
    let original = map.as_slice().to_vec();
    let mut confidence: Vec<Confidence> = measured
        .iter()
        .map(|&m| {
            if m {
                Confidence::Measured
            } else {
                Confidence::Invalid
            }
        })
        .collect();
    for s in 0..segs {
        if !is_candidate(size[s], valid[s], p) {
            continue;
        }
        let Some(f) = fit(&samples[s], &original, w, seed(first[s]), p) else {
            continue;
        };
        for q in 0..w * h {
            if labels[q] as usize == s
                && !measured[q]
                && let Some(v) = f.value(q % w, q / w, p.margin as usize, range)
            {
                map.as_mut_slice()[q] = v;
                confidence[q] = Confidence::Filled;
            }
        }
    }
    confidence
}
