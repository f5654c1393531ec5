//! Naive reference matchers: the definition the fast kernels are tested against.
//!
//! Written for clarity, not speed: every window cost is summed from scratch, the whole cost
//! volume is built before anything is selected, and each transform (prefilter, census) is
//! evaluated per pixel where it is used. Border rules are the ones documented in
//! [`crate::aggregate::dense`] and [`crate::aggregate::grid`]; ties go to the smallest
//! disparity. Only a few one-line formulas are shared with the fast code ([`crate::cost`]'s
//! ZNCC and SGM normalisation, [`crate::select`]'s sub-pixel fit, the segmentation's
//! rounding), so that both round the same way, and the segment stage's plane fit
//! ([`crate::segment`]'s RANSAC and least squares), which is
//! plain code already: what the reference spells out there is which samples it is given.

use crate::aggregate::grid::blocks_along;
use crate::base::disparity::Confidence;
use crate::base::disparity::{DisparityMap, INVALID, is_valid};
use crate::base::image::ImageView;
use crate::base::params::{
    ConfigError, Cost, MatchParams, Mode, PostParams, Prefilter, Speckle, Subpixel,
};
use crate::base::sgm_params::SGM_MAX_COST;
use crate::cost::UNSEARCHED;
use crate::cost::sgm::sgm_normalise;
use crate::cost::zncc::zncc_cost;
use crate::select::subpixel_offset;

mod segmentation;

pub use segmentation::{segment, segment_fill};

fn at(img: &ImageView, x: i64, y: i64) -> u8 {
    let x = x.clamp(0, img.width() as i64 - 1) as usize;
    let y = y.clamp(0, img.height() as i64 - 1) as usize;
    img.get(x, y)
}

fn sobel_at(img: &ImageView, x: usize, y: usize) -> u8 {
    let (x, y) = (x as i64, y as i64);
    let mut s = 0i32;
    for (dy, wgt) in [(-1, 1), (0, 2), (1, 1)] {
        s += wgt * (at(img, x + 1, y + dy) as i32 - at(img, x - 1, y + dy) as i32);
    }
    (s.clamp(-31, 31) + 31) as u8
}

fn census_at(img: &ImageView, p: &MatchParams, x: usize, y: usize) -> u64 {
    let (cw, ch) = (p.census.width() as i64, p.census.height() as i64);
    let c = img.get(x, y);
    let mut code = 0u64;
    for dy in -(ch / 2)..=ch / 2 {
        for dx in -(cw / 2)..=cw / 2 {
            if (dx, dy) != (0, 0) {
                code = (code << 1) | (at(img, x as i64 + dx, y as i64 + dy) < c) as u64;
            }
        }
    }
    code
}

/// The per-pixel cost between left `(xl, y)` and right `(xr, y)`.
fn pixel(p: &MatchParams, l: &ImageView, r: &ImageView, xl: usize, xr: usize, y: usize) -> u32 {
    let (a, b) = match p.prefilter {
        Prefilter::XSobel => (sobel_at(l, xl, y), sobel_at(r, xr, y)),
        Prefilter::None => (l.get(xl, y), r.get(xr, y)),
    };
    match p.cost {
        Cost::Sad => a.abs_diff(b) as u32,
        Cost::Ssd => (a.abs_diff(b) as u32).pow(2),
        Cost::Census => (census_at(l, p, xl, y) ^ census_at(r, p, xr, y)).count_ones(),
        Cost::Zncc => a as u32 * b as u32,
    }
}

/// The cost of the window `x0..x1 x y0..y1` (half-open) at disparity `d`.
fn window_cost(
    p: &MatchParams,
    l: &ImageView,
    r: &ImageView,
    d: usize,
    (x0, x1): (usize, usize),
    (y0, y1): (usize, usize),
) -> u32 {
    let mut sum = 0u32;
    let (mut sl, mut sll, mut sr, mut srr) = (0u64, 0u64, 0u64, 0u64);
    for y in y0..y1 {
        for x in x0..x1 {
            sum += pixel(p, l, r, x, x - d, y);
            let (a, b) = match p.prefilter {
                Prefilter::XSobel => (sobel_at(l, x, y) as u64, sobel_at(r, x - d, y) as u64),
                Prefilter::None => (l.get(x, y) as u64, r.get(x - d, y) as u64),
            };
            (sl, sll, sr, srr) = (sl + a, sll + a * a, sr + b, srr + b * b);
        }
    }
    if p.cost == Cost::Zncc {
        let n = ((x1 - x0) * (y1 - y0)) as u64;
        zncc_cost(n, sl, sll, sr, srr, sum as u64)
    } else {
        sum
    }
}

fn textured(
    p: &MatchParams,
    l: &ImageView,
    (x0, x1): (usize, usize),
    (y0, y1): (usize, usize),
) -> bool {
    if p.post.texture_threshold <= 0.0 {
        return true;
    }
    let mut g = 0u64;
    for y in y0..y1 {
        for x in x0..x1 {
            g += at(l, x as i64 + 1, y as i64).abs_diff(at(l, x as i64 - 1, y as i64)) as u64;
        }
    }
    g as f64 >= p.post.texture_threshold as f64 * ((x1 - x0) * (y1 - y0)) as f64
}

/// Winner-take-all with the uniqueness test and the sub-pixel fit, spelled out.
fn choose(curve: &[u32], post: &PostParams) -> Option<(usize, f32)> {
    let searched: Vec<(usize, u32)> = curve
        .iter()
        .copied()
        .enumerate()
        .filter(|&(_, c)| c != UNSEARCHED)
        .collect();
    let &(k1, c1) = searched.iter().min_by_key(|&&(k, c)| (c, k))?;
    if post.uniqueness > 0 {
        let rival = searched.iter().any(|&(k, c)| {
            k.abs_diff(k1) > 1 && (c as u64) * (100 - post.uniqueness as u64) < c1 as u64 * 100
        });
        if rival {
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

/// Dense and SGM matching, one disparity per pixel.
pub fn dense(
    params: &MatchParams,
    left: &ImageView,
    right: &ImageView,
) -> Result<DisparityMap, ConfigError> {
    dense_with_confidence(params, left, right).map(|(map, _)| map)
}

fn dense_with_confidence(
    params: &MatchParams,
    left: &ImageView,
    right: &ImageView,
) -> Result<(DisparityMap, Vec<Confidence>), ConfigError> {
    let (w, h) = (left.width(), left.height());
    params.validate_for(w, h)?;
    let p = params;
    let r = p.window.radius();
    let (dmin, nd) = (p.range.min() as usize, p.range.count());
    let rows = |y: usize| (y.saturating_sub(r), (y + r).min(h - 1) + 1);
    let cols = |x: usize, rx: usize| (x - rx, (x + rx).min(w - 1) + 1);
    // The cost volume, and which pixels have enough texture.
    let mut volume = vec![UNSEARCHED; w * h * nd];
    let mut ok = vec![false; w * h];
    for y in 0..h {
        for x in dmin + r..w {
            let mut rx = r;
            ok[y * w + x] = textured(p, left, cols(x, r), rows(y));
            if !ok[y * w + x] && p.post.widen > 1 {
                let max_rx = (p.window.size() * p.post.widen as usize / 2).min(x - dmin);
                if let Some(wide) =
                    (r + 1..=max_rx).find(|&rx| textured(p, left, cols(x, rx), rows(y)))
                {
                    rx = wide;
                    ok[y * w + x] = true;
                }
            }
            for k in 0..nd {
                if dmin + k + rx <= x {
                    volume[(y * w + x) * nd + k] =
                        window_cost(p, left, right, dmin + k, cols(x, rx), rows(y));
                }
            }
        }
    }
    if p.mode == Mode::Sgm {
        let unit = match (p.cost, p.prefilter) {
            (Cost::Sad, Prefilter::XSobel) => 62,
            (Cost::Sad, Prefilter::None) => 255,
            (Cost::Ssd, Prefilter::XSobel) => 62 * 62,
            (Cost::Ssd, Prefilter::None) => 255 * 255,
            (Cost::Census, _) => p.census.bits() as u64,
            (Cost::Zncc, _) => 0,
        };
        let mut norm = vec![SGM_MAX_COST; w * h * nd];
        for y in 0..h {
            for x in dmin + r..w {
                let ((x0, x1), (y0, y1)) = (cols(x, r), rows(y));
                for k in 0..nd {
                    let c = volume[(y * w + x) * nd + k];
                    norm[(y * w + x) * nd + k] =
                        sgm_normalise(c, ((x1 - x0) * (y1 - y0)) as u64, unit);
                }
            }
        }
        let agg = crate::aggregate::sgm::reference_aggregate(&p.sgm, w, h, nd, &norm);
        for (i, v) in volume.iter_mut().enumerate() {
            if *v != UNSEARCHED {
                *v = agg[i] as u32;
            }
        }
    }
    let mut out = DisparityMap::new(w, h);
    let mut winner = vec![usize::MAX; w * h];
    for y in 0..h {
        for x in 0..w {
            if !ok[y * w + x] {
                continue;
            }
            if let Some((k, pos)) = choose(&volume[(y * w + x) * nd..(y * w + x + 1) * nd], &p.post)
            {
                winner[y * w + x] = k;
                out.as_mut_slice()[y * w + x] = dmin as f32 + pos;
            }
        }
    }
    if let Some(tol) = p.post.lr_check {
        for y in 0..h {
            for x in 0..w {
                let k = winner[y * w + x];
                if !is_valid(out.as_slice()[y * w + x]) {
                    continue;
                }
                let xr = x - dmin - k;
                // The right pixel's own winner over the left pixels that see it.
                let rk = (0..nd)
                    .filter(|kk| xr + dmin + kk < w)
                    .map(|kk| (volume[(y * w + xr + dmin + kk) * nd + kk], kk))
                    .filter(|&(c, _)| c != UNSEARCHED)
                    .min();
                if rk.is_none_or(|(_, kk)| kk.abs_diff(k) > tol as usize) {
                    out.as_mut_slice()[y * w + x] = INVALID;
                }
            }
        }
    }
    if let Some(sp) = p.post.speckle {
        remove_speckles(out.as_mut_slice(), w, h, sp);
    }
    let confidence = finish(p, left, &mut out);
    Ok((out, confidence))
}

/// The map-level stages after the speckle filter: the segment fill, hole filling, and the
/// confidence they leave.
fn finish(p: &MatchParams, left: &ImageView, map: &mut DisparityMap) -> Vec<Confidence> {
    let mut confidence = match &p.post.segments {
        Some(sp) => segment_fill(sp, p.range, left, map),
        None => map
            .as_slice()
            .iter()
            .map(|&d| {
                if is_valid(d) {
                    Confidence::Measured
                } else {
                    Confidence::Invalid
                }
            })
            .collect(),
    };
    if p.post.fill_holes {
        let (before, w) = (map.clone(), map.width());
        crate::post::fill_holes(map.as_mut_slice(), w);
        for ((c, &old), &new) in confidence
            .iter_mut()
            .zip(before.as_slice())
            .zip(map.as_slice())
        {
            if !is_valid(old) && is_valid(new) {
                *c = Confidence::HoleFilled;
            }
        }
    }
    confidence
}

/// Speckle removal by union-find over all qualifying neighbour pairs.
fn remove_speckles(map: &mut [f32], w: usize, h: usize, sp: Speckle) {
    fn find(parent: &mut [usize], mut i: usize) -> usize {
        while parent[i] != i {
            parent[i] = parent[parent[i]];
            i = parent[i];
        }
        i
    }
    let mut parent: Vec<usize> = (0..w * h).collect();
    let joined = |a: f32, b: f32| is_valid(a) && is_valid(b) && (a - b).abs() <= sp.max_diff;
    for y in 0..h {
        for x in 0..w {
            let i = y * w + x;
            for j in [(x + 1 < w).then(|| i + 1), (y + 1 < h).then(|| i + w)]
                .into_iter()
                .flatten()
            {
                if joined(map[i], map[j]) {
                    let (a, b) = (find(&mut parent, i), find(&mut parent, j));
                    parent[a] = b;
                }
            }
        }
    }
    let mut size = vec![0usize; w * h];
    for i in 0..w * h {
        let root = find(&mut parent, i);
        size[root] += 1;
    }
    for (i, d) in map.iter_mut().enumerate() {
        let root = find(&mut parent, i);
        if is_valid(*d) && size[root] <= sp.max_size {
            *d = INVALID;
        }
    }
}

/// Grid matching: returns `(block map, full-size map)`.
pub fn grid(
    params: &MatchParams,
    left: &ImageView,
    right: &ImageView,
) -> Result<(DisparityMap, DisparityMap), ConfigError> {
    grid_with_confidence(params, left, right).map(|(blocks, full, _)| (blocks, full))
}

fn grid_with_confidence(
    params: &MatchParams,
    left: &ImageView,
    right: &ImageView,
) -> Result<(DisparityMap, DisparityMap, Vec<Confidence>), ConfigError> {
    let (w, h) = (left.width(), left.height());
    params.validate_for(w, h)?;
    let p = params;
    let n = p.window.size();
    let (dmin, nd) = (p.range.min() as usize, p.range.count());
    let (bw, bh) = (blocks_along(w, n), blocks_along(h, n));
    let mut blocks = DisparityMap::new(bw, bh);
    let mut full = DisparityMap::new(w, h);
    for by in 0..bh {
        for bx in 0..bw {
            let xs = (bx * n, ((bx + 1) * n).min(w));
            let ys = (by * n, ((by + 1) * n).min(h));
            let curve: Vec<u32> = (0..nd)
                .map(|k| {
                    if dmin + k <= xs.0 {
                        window_cost(p, left, right, dmin + k, xs, ys)
                    } else {
                        UNSEARCHED
                    }
                })
                .collect();
            let v = if textured(p, left, xs, ys) {
                choose(&curve, &p.post).map_or(INVALID, |(_, pos)| dmin as f32 + pos)
            } else {
                INVALID
            };
            blocks.as_mut_slice()[by * bw + bx] = v;
            for y in ys.0..ys.1 {
                for x in xs.0..xs.1 {
                    full.as_mut_slice()[y * w + x] = v;
                }
            }
        }
    }
    let confidence = finish(p, left, &mut full);
    Ok((blocks, full, confidence))
}

/// The reference for `params.mode`; returns the full-size map.
pub fn compute(
    params: &MatchParams,
    left: &ImageView,
    right: &ImageView,
) -> Result<DisparityMap, ConfigError> {
    compute_with_confidence(params, left, right).map(|(map, _)| map)
}

/// The reference for `params.mode`: the full-size map and each pixel's confidence, as
/// [`crate::Matcher::confidence`] gives them.
pub fn compute_with_confidence(
    params: &MatchParams,
    left: &ImageView,
    right: &ImageView,
) -> Result<(DisparityMap, Vec<Confidence>), ConfigError> {
    match params.mode {
        Mode::Dense | Mode::Sgm => dense_with_confidence(params, left, right),
        Mode::Grid => grid_with_confidence(params, left, right).map(|(_, full, c)| (full, c)),
    }
}
