//! Segmentation-guided disparity: textureless regions filled from planes fitted to what was
//! measured around them, only where the fit is supported.
//!
//! A window matcher cannot match a plain white wall: every disparity costs the same, so the
//! texture threshold and the left-right check leave it invalid, and scanline hole filling
//! paints it with whatever its row's neighbours hold (long streaks, some of them near). The
//! wall's *edges* are usually measured, though, and the wall is one surface of one grey level.
//! This stage uses both facts, in three steps:
//!
//! 1. **Segment** the left image ([`Segmenter`]): Felzenszwalb and Huttenlocher's graph-based
//!    segmentation ("Efficient graph-based image segmentation", IJCV 59, 2004) on the grey
//!    values. It was chosen over superpixels (SLIC and its kin) because its cost is one
//!    sort and one union-find pass, with no iterations, and because its segments follow the
//!    image: a plain wall becomes one large segment however big it is, where superpixels
//!    would cut it into equal tiles, each with no measured border of its own. With integer
//!    edge weights (grey differences, 0 to 255) the sort is a counting sort, and the whole
//!    segmentation is integer arithmetic, so it is exact on every machine.
//! 2. **Fit** a plane `d = a x + b y + c` to each segment with invalid pixels
//!    ([`SegmentParams`] says which), from the valid disparities inside it and just outside its
//!    border: RANSAC with a fixed seed per segment (its first pixel), then a least-squares
//!    refit on the inliers.
//! 3. **Fill** the segment's invalid pixels from the plane only where the fit is supported:
//!    enough inliers, a high inlier share (a segment whose border samples come from two depths
//!    has a low share and is refused rather than averaged), only inside the inliers' bounding
//!    box (no extrapolation past the evidence) and only with values inside the searched
//!    range. Anything else stays invalid.
//!
//! Measured pixels are never changed; every pixel's [`Confidence`] says what it is.
//!
//! The exact definitions (shared with [`crate::reference`], which implements them naively):
//!
//! * **Half resolution**: the image is segmented as `ceil(w / 2) x ceil(h / 2)` nodes, each
//!   the rounded mean of a 2x2 block of pixels (of the 2 or 1 there are at an odd border),
//!   and every pixel takes its node's segment. A quarter of the nodes and edges makes the
//!   union-find four times cheaper and lets it stay in cache; segment borders are placed to
//!   2 pixels, well inside the 9x9 window's own blur of depth edges, and the box mean is the
//!   small smoothing FH asks for.
//! * **Graph**: 4-connected; edge `2 p` joins node `p` (row-major) to its right neighbour,
//!   edge `2 p + 1` to the one below; its weight is the absolute difference of their grey
//!   values. Edges are taken by weight, ties by edge number.
//! * **Merging**: components start as single nodes with internal difference `Int = 0`. An edge of
//!   weight `w` between components `A` and `B` merges them when `(w - Int(A)) |A| <= k` and
//!   `(w - Int(B)) |B| <= k` (FH's `w <= Int + k / |C|`, in integers); the union gets `Int =
//!   w`; sizes count nodes. A second pass over the edges in the same order merges any two
//!   components of which one has fewer than `min_size` nodes. Segments are numbered by their
//!   first pixel.
//! * **Neighbours**: a node's neighbouring segments are, in each of the four directions, the
//!   segment of the first node with a segment other than its own, if that node is at most
//!   `reach` nodes away.
//! * **Samples**: a node's sample is the first valid pixel of its block (row-major), if it
//!   has one: one per node is plenty for a plane, and a quarter of the work. The samples of
//!   segment `S` are those of the nodes that belong to `S` or have `S` among their
//!   neighbours, in node order.
//! * **Candidates**: segments with an invalid pixel and fewer than `max_measured` of their
//!   pixels valid. Others are left as they are.
//! * **Fit**: up to `iterations` RANSAC draws of three samples (uniform, SplitMix64 seeded
//!   with the segment's first pixel), each plane scored by its inliers (within `tolerance`)
//!   among at most [`SCORE_SAMPLES`] evenly spaced samples, the first best winning and a
//!   perfect score ending the draws; then a least-squares refit, on at most
//!   [`JUDGE_SAMPLES`] evenly spaced samples, of those within `tolerance` of the winner. It
//!   is accepted with at least `min_inliers` inliers among those samples, at least
//!   `min_share` of them, not all on one line.
//! * **Fill**: an invalid pixel of an accepted segment takes the plane's value (as `f32`)
//!   if it lies inside the box of the inliers (widened by `margin`) and the value inside the
//!   searched range, `min ..= max - 1`.

use std::sync::atomic::{AtomicUsize, Ordering};

pub use crate::base::disparity::Confidence;
use crate::base::disparity::{DisparityMap, is_valid};
use crate::base::error::{MatchError, try_zeroed};
use crate::base::image::ImageView;
use crate::base::par::each;
use crate::base::params::{ConfigError, DisparityRange};
pub use crate::base::params::{JUDGE_SAMPLES, SCORE_SAMPLES, SegmentParams};

/// A plane `d = a x + b y + c` in pixel coordinates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Plane {
    a: f64,
    b: f64,
    c: f64,
}

impl Plane {
    /// Through three samples `(x, y, d)`, or `None` if their positions are collinear. The
    /// positions are integers, so the determinant is exact.
    fn through(p: (f64, f64, f64), q: (f64, f64, f64), r: (f64, f64, f64)) -> Option<Self> {
        let (ux, uy, ud) = (q.0 - p.0, q.1 - p.1, q.2 - p.2);
        let (vx, vy, vd) = (r.0 - p.0, r.1 - p.1, r.2 - p.2);
        let det = ux * vy - vx * uy;
        if det == 0.0 {
            return None;
        }
        let a = (ud * vy - vd * uy) / det;
        let b = (ux * vd - vx * ud) / det;
        Some(Self {
            a,
            b,
            c: p.2 - a * p.0 - b * p.1,
        })
    }

    fn at(&self, x: f64, y: f64) -> f64 {
        self.a * x + self.b * y + self.c
    }

    fn fits(&self, (x, y, d): (f64, f64, f64), tol: f64) -> bool {
        (self.at(x, y) - d).abs() <= tol
    }
}

/// Least-squares sums over `(x, y, d)` samples.
#[derive(Debug, Default)]
struct Sums {
    n: f64,
    x: f64,
    y: f64,
    d: f64,
    xx: f64,
    xy: f64,
    yy: f64,
    xd: f64,
    yd: f64,
}

impl Sums {
    fn add(&mut self, (x, y, d): (f64, f64, f64)) {
        self.n += 1.0;
        (self.x, self.y, self.d) = (self.x + x, self.y + y, self.d + d);
        (self.xx, self.xy, self.yy) = (self.xx + x * x, self.xy + x * y, self.yy + y * y);
        (self.xd, self.yd) = (self.xd + x * d, self.yd + y * d);
    }

    /// The least-squares plane (centred on the samples' mean), or `None` when the samples'
    /// positions are (nearly) collinear and the slope across them is undetermined.
    fn plane(&self) -> Option<Plane> {
        let (mx, my, md) = (self.x / self.n, self.y / self.n, self.d / self.n);
        let sxx = self.xx - self.x * mx;
        let sxy = self.xy - self.x * my;
        let syy = self.yy - self.y * my;
        let sxd = self.xd - self.x * md;
        let syd = self.yd - self.y * md;
        let det = sxx * syy - sxy * sxy;
        if !(sxx > 0.0 && syy > 0.0 && det > 1e-9 * sxx * syy) {
            return None;
        }
        let a = (sxd * syy - syd * sxy) / det;
        let b = (syd * sxx - sxd * sxy) / det;
        Some(Plane {
            a,
            b,
            c: md - a * mx - b * my,
        })
    }
}

/// SplitMix64: a tiny, well-mixed generator, so each segment's draws are fixed by its seed.
struct SplitMix(u64);

impl SplitMix {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
}

/// An accepted plane and the bounding box of its inliers (inclusive).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Fit {
    pub(crate) plane: Plane,
    pub(crate) x0: usize,
    pub(crate) x1: usize,
    pub(crate) y0: usize,
    pub(crate) y1: usize,
}

impl Fit {
    /// The disparity the fit gives `(x, y)`, if `(x, y)` lies inside the inliers' box widened
    /// by `margin` and the value inside `range` (`min ..= max - 1`).
    pub(crate) fn value(
        &self,
        x: usize,
        y: usize,
        margin: usize,
        range: DisparityRange,
    ) -> Option<f32> {
        let inside = x + margin >= self.x0
            && x <= self.x1 + margin
            && y + margin >= self.y0
            && y <= self.y1 + margin;
        let v = self.plane.at(x as f64, y as f64) as f32;
        (inside && v >= range.min() as f32 && v <= (range.max() - 1) as f32).then_some(v)
    }
}

/// The seed of a segment's draws: its first pixel (row-major), so the draws do not depend
/// on how segments are numbered.
pub(crate) fn seed(first_pixel: usize) -> u64 {
    first_pixel as u64 ^ 0x5E6_0000_0000
}

/// A sample's position packed into a `u32`, `y` in the high half: row-major order is
/// numeric order, and unpacking takes no division.
pub(crate) fn pack(x: usize, y: usize) -> u32 {
    ((y as u32) << 16) | x as u32
}

/// The largest side the packing allows.
pub(crate) const MAX_SIDE: usize = 1 << 16;

/// The supported plane of one segment, from its samples (positions [`pack`]ed, in
/// increasing order, their disparities in `map`, `w` wide), or `None` where the support is
/// too weak:
///
/// 1. `iterations` RANSAC draws of three samples (uniform, from [`SplitMix`] seeded with
///    `seed`); each non-collinear triple's plane is scored by its inliers (within
///    `tolerance`) among at most [`SCORE_SAMPLES`] evenly spaced samples; the first best wins
///    (and a perfect score ends the draws).
/// 2. The judged samples: at most [`JUDGE_SAMPLES`], evenly spaced (sample `t n / m` for
///    `t < m`). A least-squares refit on those within `tolerance` of the winner.
/// 3. Accepted if the refitted plane has at least `min_inliers` inliers among the judged
///    samples, at least `min_share` of them, not all on one line; the fill is bounded by
///    their box.
///
/// Shared by the stage and [`crate::reference`]: both feed it the same samples in the same
/// order, so both round the same way.
pub(crate) fn fit(
    samples: &[u32],
    map: &[f32],
    w: usize,
    seed: u64,
    p: &SegmentParams,
) -> Option<Fit> {
    let n = samples.len();
    if n < p.min_inliers as usize {
        return None;
    }
    let pt = |i: usize| {
        let (x, y) = ((samples[i] & 0xFFFF) as usize, (samples[i] >> 16) as usize);
        (x as f64, y as f64, map[y * w + x] as f64)
    };
    let tol = p.tolerance as f64;
    let m = n.min(SCORE_SAMPLES);
    let mut rng = SplitMix(seed);
    let mut best: Option<(usize, Plane)> = None;
    for _ in 0..p.iterations {
        let (i, j, k) = (rng.below(n), rng.below(n), rng.below(n));
        let Some(plane) = Plane::through(pt(i), pt(j), pt(k)) else {
            continue;
        };
        let score = (0..m).filter(|&t| plane.fits(pt(t * n / m), tol)).count();
        if best.is_none_or(|(s, _)| score > s) {
            best = Some((score, plane));
            if score == m {
                // A perfect score cannot be beaten, and ties keep the first.
                break;
            }
        }
    }
    let (_, guess) = best?;
    let judged = n.min(JUDGE_SAMPLES);
    let mut sums = Sums::default();
    for t in 0..judged {
        let q = pt(t * n / judged);
        if guess.fits(q, tol) {
            sums.add(q);
        }
    }
    let plane = sums.plane()?;
    let (mut count, mut x0, mut x1, mut y0, mut y1) = (0usize, f64::MAX, 0.0, f64::MAX, 0.0);
    for t in 0..judged {
        let q = pt(t * n / judged);
        if plane.fits(q, tol) {
            count += 1;
            (x0, x1, y0, y1) = (
                x0.min(q.0),
                f64::max(x1, q.0),
                y0.min(q.1),
                f64::max(y1, q.1),
            );
        }
    }
    let supported =
        count >= p.min_inliers as usize && count as f64 >= p.min_share as f64 * judged as f64;
    supported.then_some(Fit {
        plane,
        x0: x0 as usize,
        x1: x1 as usize,
        y0: y0 as usize,
        y1: y1 as usize,
    })
}

/// Whether a segment of `size` pixels, `valid` of them measured, is filled at all.
pub(crate) fn is_candidate(size: usize, valid: usize, p: &SegmentParams) -> bool {
    valid < size && (valid as f64) < p.max_measured as f64 * size as f64
}

/// The grey value of a half-resolution node: the rounded mean of the `count` (1, 2 or 4)
/// pixels of its 2x2 block, shared so that both implementations round the same way.
pub(crate) fn block_mean(sum: u32, count: u32) -> u8 {
    ((sum + count / 2) / count) as u8
}

/// Felzenszwalb-Huttenlocher segmentation of grey images of one size, at half resolution,
/// scratch allocated once (see [`crate::segment`] for the exact definition).
///
/// ```
/// use stereo::{GrayImage, segment::Segmenter};
/// // Two flat halves, 10 and 200: two segments.
/// let img = GrayImage::from_vec(8, 4, (0..32).map(|i| if i % 8 < 4 { 10 } else { 200 }).collect())?;
/// let mut s = Segmenter::new(8, 4)?;
/// assert_eq!(s.segment(&img.view(), 300, 1)?, 2);
/// assert_eq!(s.node_size(), (4, 2));
/// assert_eq!(&s.labels()[..4], &[0, 0, 1, 1]);
/// assert_eq!(s.label_at(5, 3), 1);
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
#[derive(Debug)]
pub struct Segmenter {
    width: usize,
    height: usize,
    /// The half-resolution image, `ceil(width / 2) x ceil(height / 2)`.
    half_w: usize,
    half_h: usize,
    half: Vec<u8>,
    /// Edge numbers sorted by weight, and where each weight's run starts (257 entries).
    edges: Vec<u32>,
    starts: Vec<u32>,
    /// Union-find over the nodes: a root holds minus its component's size, any other node
    /// its parent (one array, so the hot loop touches less memory).
    parent: Vec<i32>,
    /// FH's internal difference of each root's component.
    internal: Vec<u8>,
    /// Per root: its segment number (`u32::MAX`: not numbered yet); per node: its segment.
    numbered: Vec<u32>,
    node_label: Vec<u32>,
    count: usize,
}

/// The root of `i`, halving the path on the way (every other node points to its grandparent).
fn find(parent: &mut [i32], mut i: u32) -> u32 {
    loop {
        let p = parent[i as usize];
        if p < 0 {
            return i;
        }
        let g = parent[p as usize];
        if g < 0 {
            return p as u32;
        }
        parent[i as usize] = g;
        i = g as u32;
    }
}

/// Pixels in the component of root `r`.
fn size_of(parent: &[i32], r: u32) -> u64 {
    (-parent[r as usize]) as u64
}

/// Joins two roots, the smaller under the larger; returns the new root.
fn union(parent: &mut [i32], a: u32, b: u32) -> u32 {
    let (big, small) = if parent[a as usize] <= parent[b as usize] {
        (a, b)
    } else {
        (b, a)
    };
    parent[big as usize] += parent[small as usize];
    parent[small as usize] = big as i32;
    big
}

impl Segmenter {
    /// Scratch for `width x height` images: about 22 bytes a node, 6 a pixel.
    pub fn new(width: usize, height: usize) -> Result<Self, ConfigError> {
        if width == 0 || height == 0 {
            return Err(ConfigError::EmptyImage { width, height });
        }
        let (half_w, half_h) = (width.div_ceil(2), height.div_ceil(2));
        // Node and edge numbers are `u32`, sizes `i32`.
        if width
            .checked_mul(height)
            .is_none_or(|n| n > i32::MAX as usize)
        {
            return Err(ConfigError::OutOfMemory {
                what: "the segmentation (more than 2^31 pixels)",
                bytes: u64::MAX,
            });
        }
        let nodes = Some(half_w * half_h);
        let edges = Some(2 * half_w * half_h - half_w - half_h);
        let what = "the segmentation";
        Ok(Self {
            width,
            height,
            half_w,
            half_h,
            half: try_zeroed(nodes, what)?,
            edges: try_zeroed(edges, what)?,
            starts: vec![0; 257],
            parent: try_zeroed(nodes, what)?,
            internal: try_zeroed(nodes, what)?,
            numbered: try_zeroed(nodes, what)?,
            node_label: try_zeroed(nodes, what)?,
            count: 0,
        })
    }

    /// Bytes [`Segmenter::new`] allocates for `width x height` images.
    pub(crate) fn bytes(width: u64, height: u64) -> u64 {
        let nodes = width.div_ceil(2).saturating_mul(height.div_ceil(2));
        // Per node: half 1, edges 8, parent 4, internal 1, numbered and its label 8.
        nodes.saturating_mul(22).saturating_add(257 * 4)
    }

    /// Segments `img` with scale `k` and smallest segment `min_size` (in half-resolution
    /// nodes, 2x2 pixels each); returns the number of segments. Checks only the size.
    pub fn segment(&mut self, img: &ImageView, k: u32, min_size: u32) -> Result<usize, MatchError> {
        let (w, h) = (self.width, self.height);
        if (img.width(), img.height()) != (w, h) {
            return Err(MatchError::SizeMismatch {
                what: "left image",
                got_w: img.width(),
                got_h: img.height(),
                want_w: w,
                want_h: h,
            });
        }
        self.halve(img);
        self.sort_edges();
        let hw = self.half_w as u32;
        let Self {
            edges,
            starts,
            parent,
            internal,
            ..
        } = self;
        parent.fill(-1);
        internal.fill(0);
        let ends = |e: u32| {
            let p = e >> 1;
            (p, if e & 1 == 0 { p + 1 } else { p + hw })
        };
        let k = k as u64;
        for weight in 0..256usize {
            for &e in &edges[starts[weight] as usize..starts[weight + 1] as usize] {
                let (a, b) = ends(e);
                // Inside a region already merged the two nodes often share a parent: no
                // need to climb to the root to see that.
                let (pa, pb) = (parent[a as usize], parent[b as usize]);
                if pa == pb && pa >= 0 {
                    continue;
                }
                let (a, b) = (find(parent, a), find(parent, b));
                if a == b {
                    continue;
                }
                // Weights come in increasing order, so `weight >= Int` of both components.
                let wt = weight as u64;
                let close = |r: u32| (wt - internal[r as usize] as u64) * size_of(parent, r) <= k;
                if close(a) && close(b) {
                    let r = union(parent, a, b);
                    internal[r as usize] = weight as u8;
                }
            }
        }
        let min_size = min_size as u64;
        // Every node straight under its root, so the second pass's finds are one step.
        for i in 0..parent.len() {
            let r = find(parent, i as u32);
            if r != i as u32 {
                parent[i] = r as i32;
            }
        }
        for &e in edges.iter() {
            let (a, b) = ends(e);
            let (a, b) = (find(parent, a), find(parent, b));
            if a != b && size_of(parent, a).min(size_of(parent, b)) < min_size {
                union(parent, a, b);
            }
        }
        self.number();
        Ok(self.count)
    }

    /// The segment of every node (2x2 block of pixels) of the last
    /// [`segment`](Self::segment), row-major over [`node_size`](Self::node_size), numbered
    /// `0..count` in order of each segment's first pixel. A pixel `(x, y)` belongs to node
    /// `(x / 2, y / 2)`.
    pub fn labels(&self) -> &[u32] {
        &self.node_label
    }

    /// The node grid, `(ceil(width / 2), ceil(height / 2))`.
    pub fn node_size(&self) -> (usize, usize) {
        (self.half_w, self.half_h)
    }

    /// The segment of pixel `(x, y)` after the last [`segment`](Self::segment).
    pub fn label_at(&self, x: usize, y: usize) -> u32 {
        self.node_label[(y / 2) * self.half_w + x / 2]
    }

    /// The number of segments of the last [`segment`](Self::segment).
    pub fn count(&self) -> usize {
        self.count
    }

    /// Numbers the components in node order, which is also the order of their first
    /// pixels (node `(bx, by)`'s first pixel is `(2 bx, 2 by)`).
    fn number(&mut self) {
        self.numbered.fill(u32::MAX);
        let mut count = 0u32;
        for node in 0..self.node_label.len() {
            let r = find(&mut self.parent, node as u32) as usize;
            if self.numbered[r] == u32::MAX {
                self.numbered[r] = count;
                count += 1;
            }
            self.node_label[node] = self.numbered[r];
        }
        self.count = count as usize;
    }

    /// The half-resolution image: each node the rounded mean of its 2x2 block (fewer pixels
    /// where a side is odd). The box filter is also FH's smoothing.
    fn halve(&mut self, img: &ImageView) {
        let (w, h, hw) = (self.width, self.height, self.half_w);
        for by in 0..self.half_h {
            let r0 = img.row(2 * by);
            let r1 = (2 * by + 1 < h).then(|| img.row(2 * by + 1));
            let out = &mut self.half[by * hw..(by + 1) * hw];
            for (bx, o) in out.iter_mut().enumerate() {
                let (x0, x1) = (2 * bx, (2 * bx + 1).min(w - 1));
                let wide = (x1 > x0) as u32 + 1;
                let mut sum = r0[x0] as u32 + if x1 > x0 { r0[x1] as u32 } else { 0 };
                let mut count = wide;
                if let Some(r1) = r1 {
                    sum += r1[x0] as u32 + if x1 > x0 { r1[x1] as u32 } else { 0 };
                    count += wide;
                }
                *o = block_mean(sum, count);
            }
        }
    }

    /// Counting sort of the edges by weight, stable in edge number.
    fn sort_edges(&mut self) {
        let (w, h, s) = (self.half_w, self.half_h, &self.half);
        let mut hist = [0u32; 257];
        for y in 0..h {
            for x in 0..w {
                let p = y * w + x;
                if x + 1 < w {
                    hist[s[p].abs_diff(s[p + 1]) as usize + 1] += 1;
                }
                if y + 1 < h {
                    hist[s[p].abs_diff(s[p + w]) as usize + 1] += 1;
                }
            }
        }
        for i in 1..257 {
            hist[i] += hist[i - 1];
        }
        self.starts.copy_from_slice(&hist);
        for y in 0..h {
            for x in 0..w {
                let p = y * w + x;
                if x + 1 < w {
                    let b = &mut hist[s[p].abs_diff(s[p + 1]) as usize];
                    self.edges[*b as usize] = 2 * p as u32;
                    *b += 1;
                }
                if y + 1 < h {
                    let b = &mut hist[s[p].abs_diff(s[p + w]) as usize];
                    self.edges[*b as usize] = 2 * p as u32 + 1;
                    *b += 1;
                }
            }
        }
    }
}

/// The whole stage for maps of one size: segmentation, fit and fill, scratch allocated once.
///
/// [`crate::Matcher`] runs it after the speckle filter when [`crate::PostParams::segments`]
/// is set; it is public so that a map from elsewhere can be filled too.
///
/// ```
/// use stereo::{Confidence, DisparityMap, DisparityRange, GrayImage};
/// use stereo::segment::{SegmentFill, SegmentParams};
/// // A flat 40x30 image (one segment) whose border ring is measured on the plane
/// // d = 10 + x / 8; the inside is invalid and gets filled from the plane.
/// let (w, h) = (40, 30);
/// let img = GrayImage::from_vec(w, h, vec![128; w * h])?;
/// let mut map = DisparityMap::new(w, h);
/// for y in 0..h {
///     for x in 0..w {
///         if x < 2 || x >= w - 2 || y < 2 || y >= h - 2 {
///             map.as_mut_slice()[y * w + x] = 10.0 + x as f32 / 8.0;
///         }
///     }
/// }
/// let params = SegmentParams::default();
/// let mut stage = SegmentFill::new(params, DisparityRange::new(0, 32)?, w, h)?;
/// let mut confidence = vec![Confidence::Invalid; w * h];
/// let filled = stage.apply(&img.view(), &mut map, &mut confidence)?;
/// assert_eq!(filled, (w - 4) * (h - 4));
/// assert!((map.get(20, 15).unwrap() - 12.5).abs() < 1e-4);
/// assert_eq!(confidence[15 * w + 20], Confidence::Filled);
/// assert_eq!(confidence[0], Confidence::Measured);
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
#[derive(Debug)]
pub struct SegmentFill {
    params: SegmentParams,
    range: DisparityRange,
    segmenter: Segmenter,
    /// Per node: its neighbouring segments ([`NONE`] where there is none), each once, its
    /// sample ([`pack`]ed, or [`NONE`]) and its valid pixels.
    near: Vec<[u32; 4]>,
    node_sample: Vec<u32>,
    node_valid: Vec<u8>,
    /// Per segment: pixels, valid pixels (then where its samples start in `samples`),
    /// samples (then the write cursor), first pixel, and its accepted fit.
    seg_size: Vec<u32>,
    seg_valid: Vec<u32>,
    seg_count: Vec<u32>,
    seg_start: Vec<u32>,
    seg_fit: Vec<Option<Fit>>,
    /// The candidates' samples, grouped by segment, in node order within each: a node's
    /// sample belongs to at most five segments (its own and four neighbours).
    samples: Vec<u32>,
}

/// No segment: a missing neighbour.
const NONE: u32 = u32::MAX;

impl SegmentFill {
    /// Validates `params` and allocates the scratch for `width x height` maps of disparities
    /// in `range`.
    pub fn new(
        params: SegmentParams,
        range: DisparityRange,
        width: usize,
        height: usize,
    ) -> Result<Self, ConfigError> {
        params.validate()?;
        if width > MAX_SIDE || height > MAX_SIDE {
            return Err(ConfigError::BadPost {
                what: "image size for the segment stage",
                value: format!("{width}x{height}"),
                expected: "at most 65536 pixels a side",
            });
        }
        let segmenter = Segmenter::new(width, height)?;
        let nodes = width.div_ceil(2) * height.div_ceil(2);
        let segs = Some(Self::max_segments(nodes, &params) + 1);
        let what = "the segment fill";
        Ok(Self {
            params,
            range,
            segmenter,
            near: try_zeroed(Some(nodes), what)?,
            node_sample: try_zeroed(Some(nodes), what)?,
            node_valid: try_zeroed(Some(nodes), what)?,
            seg_size: try_zeroed(segs, what)?,
            seg_valid: try_zeroed(segs, what)?,
            seg_count: try_zeroed(segs, what)?,
            seg_start: try_zeroed(segs, what)?,
            seg_fit: try_zeroed(segs, what)?,
            samples: try_zeroed(nodes.checked_mul(5), what)?,
        })
    }

    /// Every segment but a whole image smaller than `min_size` has at least `min_size`
    /// nodes (the second merging pass leaves no smaller one with a neighbour), so this many
    /// segments at most.
    fn max_segments(nodes: usize, p: &SegmentParams) -> usize {
        (nodes / p.min_size as usize).max(1)
    }

    /// Bytes [`SegmentFill::new`] allocates for `width x height` maps.
    pub(crate) fn bytes(width: u64, height: u64, p: &SegmentParams) -> u64 {
        let nodes = width.div_ceil(2).saturating_mul(height.div_ceil(2));
        let segs = (nodes / p.min_size.max(1) as u64).max(1) + 1;
        let per_seg = 16 + std::mem::size_of::<Option<Fit>>() as u64;
        // Per node: neighbours 16, sample 4, valid pixels 1, five sample slots 20.
        Segmenter::bytes(width, height)
            .saturating_add(nodes.saturating_mul(41))
            .saturating_add(segs.saturating_mul(per_seg))
    }

    /// The parameters.
    pub fn params(&self) -> &SegmentParams {
        &self.params
    }

    /// The segmentation of the last frame.
    pub fn segmenter(&self) -> &Segmenter {
        &self.segmenter
    }

    /// Fills `map` (left-image disparities, as the earlier stages left them) guided by the
    /// segments of `left`, and sets every pixel's `confidence`: [`Confidence::Measured`]
    /// where `map` was valid, [`Confidence::Filled`] where this stage filled it,
    /// [`Confidence::Invalid`] elsewhere. Returns the number of pixels filled. Checks only
    /// sizes; allocates nothing.
    pub fn apply(
        &mut self,
        left: &ImageView,
        map: &mut DisparityMap,
        confidence: &mut [Confidence],
    ) -> Result<usize, MatchError> {
        let (w, h) = (self.segmenter.width, self.segmenter.height);
        let mismatch = |what, got_w, got_h| MatchError::SizeMismatch {
            what,
            got_w,
            got_h,
            want_w: w,
            want_h: h,
        };
        if (map.width(), map.height()) != (w, h) {
            return Err(mismatch("output", map.width(), map.height()));
        }
        if confidence.len() != w * h {
            return Err(mismatch("confidence", confidence.len(), 1));
        }
        self.segment(left)?;
        Ok(self.fill(map.as_mut_slice(), confidence, None))
    }

    /// The half of [`SegmentFill::apply`] that needs only the left image: segments it and
    /// finds each node's neighbouring segments. [`crate::Matcher`] runs it beside the
    /// matching, then [`SegmentFill::fill`].
    pub(crate) fn segment(&mut self, left: &ImageView) -> Result<(), MatchError> {
        self.segmenter
            .segment(left, self.params.k, self.params.min_size)?;
        self.find_neighbours();
        Ok(())
    }

    /// Each node's neighbouring segments: the first other segment in each direction within
    /// `reach` nodes, each once.
    fn find_neighbours(&mut self) {
        let (hw, hh) = (self.segmenter.half_w, self.segmenter.half_h);
        let labels = &self.segmenter.node_label;
        let reach = self.params.reach as usize;
        for (i, near) in self.near.iter_mut().enumerate() {
            let (x, y) = (i % hw, i / hw);
            let own = labels[i];
            *near = [NONE; 4];
            let walks = [
                (x.min(reach), -1isize),
                ((hw - 1 - x).min(reach), 1),
                (y.min(reach), -(hw as isize)),
                ((hh - 1 - y).min(reach), hw as isize),
            ];
            for (slot, (len, step)) in walks.into_iter().enumerate() {
                let mut o = i as isize;
                for _ in 0..len {
                    o += step;
                    let t = labels[o as usize];
                    if t != own {
                        if !near[..slot].contains(&t) {
                            near[slot] = t;
                        }
                        break;
                    }
                }
            }
        }
    }

    /// The other half of [`SegmentFill::apply`], after its size checks, on the segments of
    /// the last [`SegmentFill::segment`]; `map` and `confidence` are of the matcher's size.
    pub(crate) fn fill(
        &mut self,
        map: &mut [f32],
        conf: &mut [Confidence],
        pool: Option<&rayon::ThreadPool>,
    ) -> usize {
        let (w, h) = (self.segmenter.width, self.segmenter.height);
        let (hw, hh) = (self.segmenter.half_w, self.segmenter.half_h);
        let p = self.params;
        let segs = self.segmenter.count;
        let node_label = &self.segmenter.node_label;
        let size = &mut self.seg_size[..segs];
        let valid = &mut self.seg_valid[..segs];
        let first = &mut self.seg_start[..segs];
        // Node by node, in runs of node rows on the pool's threads: the confidence of its
        // pixels, its valid pixels and its sample (its first valid pixel).
        let per = hh
            .div_ceil(pool.map_or(1, |p| 4 * p.current_num_threads()))
            .max(1);
        let nodes = |by: usize, conf: &mut [Confidence], samples: &mut [u32], valids: &mut [u8]| {
            let y0 = 2 * by;
            for (bx, (sample, nv)) in samples.iter_mut().zip(valids.iter_mut()).enumerate() {
                *sample = NONE;
                *nv = 0;
                for y in y0..(y0 + 2).min(h) {
                    for x in 2 * bx..(2 * bx + 2).min(w) {
                        let ok = is_valid(map[y * w + x]);
                        conf[(y - y0) * w + x] = if ok {
                            Confidence::Measured
                        } else {
                            Confidence::Invalid
                        };
                        *nv += ok as u8;
                        if ok && *sample == NONE {
                            *sample = pack(x, y);
                        }
                    }
                }
            }
        };
        let runs = conf
            .chunks_mut(2 * w * per)
            .zip(self.node_sample.chunks_mut(hw * per))
            .zip(self.node_valid.chunks_mut(hw * per))
            .enumerate();
        each(pool, runs, |(i, ((conf, samples), valids))| {
            let rows = conf
                .chunks_mut(2 * w)
                .zip(samples.chunks_mut(hw).zip(valids.chunks_mut(hw)));
            for (k, (conf, (sample, valid))) in rows.enumerate() {
                nodes(i * per + k, conf, sample, valid);
            }
        });
        // Then each segment's counts and first pixel (that of its first node).
        size.fill(0);
        valid.fill(0);
        let mut next = 0;
        for by in 0..hh {
            let ny = (2 * by + 2).min(h) - 2 * by;
            for bx in 0..hw {
                let node = by * hw + bx;
                let l = node_label[node] as usize;
                size[l] += (ny * ((2 * bx + 2).min(w) - 2 * bx)) as u32;
                valid[l] += self.node_valid[node] as u32;
                if l == next {
                    first[l] = (2 * by * w + 2 * bx) as u32;
                    next += 1;
                }
            }
        }
        // A candidate's sample count starts at 0, anyone else's at `NONE`, so the counting
        // below skips them.
        let count = &mut self.seg_count[..segs];
        let mut any = false;
        for ((c, &n), &v) in count.iter_mut().zip(size.iter()).zip(valid.iter()) {
            let cand = is_candidate(n as usize, v as usize, &p);
            *c = if cand { 0 } else { NONE };
            any |= cand;
        }
        if !any {
            return 0;
        }
        // `valid` is free now: it becomes each candidate's run start in `samples`.
        let start = valid;
        let near = &self.near;
        let sampled = || {
            self.node_sample
                .iter()
                .zip(near.iter().zip(node_label))
                .filter(|(s, _)| **s != NONE)
                .map(|(&s, (n, &l))| (s, [l, n[0], n[1], n[2], n[3]]))
        };
        for (_, of) in sampled() {
            for t in of {
                if t != NONE && count[t as usize] != NONE {
                    count[t as usize] += 1;
                }
            }
        }
        // Each candidate's run; `count` becomes the write cursor.
        let mut total = 0u32;
        for (st, c) in start.iter_mut().zip(count.iter_mut()) {
            *st = total;
            if *c != NONE {
                total += *c;
                *c = *st;
            }
        }
        for (s, of) in sampled() {
            for t in of {
                if t != NONE && count[t as usize] != NONE {
                    self.samples[count[t as usize] as usize] = s;
                    count[t as usize] += 1;
                }
            }
        }
        // The fits: after the scatter each candidate's cursor is its run's end.
        // The fits and the fill, segment by segment and row by row: on the pool's threads
        // where there is one (each fit reads only its own samples, each row is its own).
        let fits = &mut self.seg_fit[..segs];
        let samples = &self.samples;
        let one_fit = |(l, f): (usize, &mut Option<Fit>)| {
            *f = None;
            if count[l] != NONE {
                let run = &samples[start[l] as usize..count[l] as usize];
                *f = fit(run, map, w, seed(first[l] as usize), &p);
            }
        };
        let margin = p.margin as usize;
        let range = self.range;
        let row = |(y, (map, conf)): (usize, (&mut [f32], &mut [Confidence])),
                   fits: &[Option<Fit>]| {
            let nodes = &node_label[(y / 2) * hw..(y / 2 + 1) * hw];
            let mut filled = 0;
            for x in 0..w {
                if conf[x] != Confidence::Invalid {
                    continue;
                }
                let Some(f) = fits[nodes[x / 2] as usize] else {
                    continue;
                };
                if let Some(v) = f.value(x, y, margin, range) {
                    map[x] = v;
                    conf[x] = Confidence::Filled;
                    filled += 1;
                }
            }
            filled
        };
        // Small runs of segments (a fit's cost follows its samples, which vary widely) and
        // of rows, taken as the threads get to them.
        let pieces = pool.map_or(1, |p| 16 * p.current_num_threads());
        let k = segs.div_ceil(pieces).max(1);
        each(pool, fits.chunks_mut(k).enumerate(), |(i, fits)| {
            for (j, f) in fits.iter_mut().enumerate() {
                one_fit((i * k + j, f));
            }
        });
        let fits = &*fits;
        let per = h.div_ceil(pieces).max(8) * w;
        let filled = AtomicUsize::new(0);
        let runs = map.chunks_mut(per).zip(conf.chunks_mut(per)).enumerate();
        each(pool, runs, |(i, (map, conf))| {
            let rows = map.chunks_mut(w).zip(conf.chunks_mut(w)).enumerate();
            let n: usize = rows.map(|(k, r)| row((i * per / w + k, r), fits)).sum();
            filled.fetch_add(n, Ordering::Relaxed);
        });
        filled.into_inner()
    }
}
