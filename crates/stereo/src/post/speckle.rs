//! The speckle filter: small connected regions of similar disparity removed, in row strips
//! joined across their boundaries.

use crate::base::disparity::{INVALID, is_valid};
use crate::base::par::each;
use crate::base::params::Speckle;

/// Scratch for the speckle filter, sized once: one strip of rows per thread.
///
/// Each strip flood-fills its own rows. A region that touches no other strip is complete
/// and is judged at once, as a one-strip filter would; a region that reaches the strip's
/// boundary with a neighbour is kept as *pending* (its pixels stay listed), and once every
/// strip is done the pending regions are joined across the boundaries (union-find) and
/// judged by their joined size. Connected regions do not depend on where the strips are
/// cut, so the map is the same for any number of strips.
#[derive(Debug)]
pub(crate) struct SpeckleScratch {
    seen: Vec<bool>,
    strips: Vec<SpeckleStrip>,
    /// Rows per strip (the last may have fewer).
    per: usize,
    /// Union-find over the pending regions: strip `k`'s region `i` is `k * cap + i`.
    parent: Vec<u32>,
    size: Vec<u32>,
}

/// A pending region's pixels: `region[start..end]`.
#[derive(Debug, Clone, Copy)]
struct Pending {
    start: u32,
    end: u32,
}

#[derive(Debug)]
struct SpeckleStrip {
    /// The region being filled, after the pixels of the pending ones (never more than the
    /// strip's pixels in all: they are distinct pixels).
    region: Vec<u32>,
    pending: Vec<Pending>,
    /// Per column of the strip's first and last row: the pending region there, or `NONE`.
    top: Vec<u32>,
    bottom: Vec<u32>,
}

const NONE: u32 = u32::MAX;

impl SpeckleScratch {
    pub(crate) fn new(w: usize, h: usize) -> Self {
        let mut s = Self {
            seen: vec![false; w * h],
            strips: Vec::new(),
            per: h.max(1),
            parent: Vec::new(),
            size: Vec::new(),
        };
        s.set_strips(w, h, 1);
        s
    }

    /// Splits the rows into `strips` strips (fewer when there are fewer rows), freeing the
    /// old strips' scratch before the new is made.
    pub(crate) fn set_strips(&mut self, w: usize, h: usize, strips: usize) {
        let per = h.div_ceil(strips.clamp(1, h.max(1))).max(1);
        let count = h.div_ceil(per).max(1);
        // A pending region has a pixel on a boundary row: at most two rows of them.
        let cap = if count > 1 { 2 * w } else { 0 };
        let row = if count > 1 { w } else { 0 };
        self.strips.clear();
        self.parent = Vec::new();
        self.size = Vec::new();
        self.strips = (0..count)
            .map(|k| SpeckleStrip {
                region: Vec::with_capacity(per.min(h - (k * per).min(h)) * w),
                pending: Vec::with_capacity(cap),
                top: vec![NONE; row],
                bottom: vec![NONE; row],
            })
            .collect();
        self.per = per;
        self.parent = Vec::with_capacity(count * cap);
        self.size = Vec::with_capacity(count * cap);
    }

    /// The bytes a scratch of `strips` strips holds (at most: fewer rows make fewer strips).
    pub(crate) fn bytes(w: u64, h: u64, strips: u64) -> u64 {
        let pixels = w.saturating_mul(h);
        let base = pixels.saturating_add(pixels.saturating_mul(4));
        if strips <= 1 {
            return base;
        }
        // Per strip: 2w pending regions (8 bytes) and two rows of 4 bytes; the union-find's
        // two u32s per pending region of every strip.
        let per = w.saturating_mul(2 * 8 + 2 * 4 + 2 * 2 * 4);
        base.saturating_add(per.saturating_mul(strips))
    }
}

/// Invalidates 4-connected regions (neighbours within `max_diff`) of at most `max_size`
/// pixels, the strips of `s` on `pool`'s threads beside each other (see [`SpeckleScratch`]).
pub(crate) fn remove_speckles(
    map: &mut [f32],
    w: usize,
    sp: Speckle,
    s: &mut SpeckleScratch,
    pool: Option<&rayon::ThreadPool>,
) {
    let rows = s.per * w;
    let count = s.strips.len();
    let cap = 2 * w;
    // One strip: its index, its scratch, its rows of the map and of `seen`.
    type Work<'a> = (
        usize,
        ((&'a mut SpeckleStrip, &'a mut [f32]), &'a mut [bool]),
    );
    let strip = |(k, ((st, map), seen)): Work| {
        fill_strip(
            map,
            seen,
            w,
            sp,
            st,
            (k > 0, k + 1 < count),
            (k * cap) as u32,
        );
    };
    let parts = s
        .strips
        .iter_mut()
        .zip(map.chunks_mut(rows))
        .zip(s.seen.chunks_mut(rows))
        .enumerate();
    each(pool.filter(|_| count > 1), parts, strip);
    if count > 1 {
        join_pending(map, w, sp, s);
    }
}

/// One strip's flood fills (`map` and `seen` are the strip's rows). `edges` says whether the
/// first and the last row border another strip; pending regions are numbered from `first`.
fn fill_strip(
    map: &mut [f32],
    seen: &mut [bool],
    w: usize,
    sp: Speckle,
    st: &mut SpeckleStrip,
    (top_edge, bottom_edge): (bool, bool),
    first: u32,
) {
    let h = map.len() / w;
    seen.fill(false);
    st.region.clear();
    st.pending.clear();
    st.top.fill(NONE);
    st.bottom.fill(NONE);
    for start in 0..w * h {
        if seen[start] || !is_valid(map[start]) {
            continue;
        }
        let kept = st.region.len();
        st.region.push(start as u32);
        seen[start] = true;
        let id = first + st.pending.len() as u32;
        let mut pending = false;
        let mut i = kept;
        while i < st.region.len() {
            let p = st.region[i] as usize;
            i += 1;
            let (x, y) = (p % w, p / w);
            if top_edge && y == 0 {
                st.top[x] = id;
                pending = true;
            }
            if bottom_edge && y + 1 == h {
                st.bottom[x] = id;
                pending = true;
            }
            let d = map[p];
            let region = &mut st.region;
            let mut visit = |q: usize| {
                if !seen[q] && is_valid(map[q]) && (map[q] - d).abs() <= sp.max_diff {
                    seen[q] = true;
                    region.push(q as u32);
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
        if pending {
            st.pending.push(Pending {
                start: kept as u32,
                end: st.region.len() as u32,
            });
        } else {
            if st.region.len() - kept <= sp.max_size {
                for &p in &st.region[kept..] {
                    map[p as usize] = INVALID;
                }
            }
            st.region.truncate(kept);
        }
    }
}

/// Joins the strips' pending regions across each boundary and invalidates the joined
/// regions of at most `max_size` pixels.
fn join_pending(map: &mut [f32], w: usize, sp: Speckle, s: &mut SpeckleScratch) {
    fn find(parent: &mut [u32], mut a: u32) -> u32 {
        while parent[a as usize] != a {
            let up = parent[parent[a as usize] as usize];
            parent[a as usize] = up;
            a = up;
        }
        a
    }
    let cap = 2 * w;
    let (parent, size) = (&mut s.parent, &mut s.size);
    parent.clear();
    size.clear();
    for (k, st) in s.strips.iter().enumerate() {
        parent.resize(k * cap, NONE);
        size.resize(k * cap, 0);
        for (i, r) in st.pending.iter().enumerate() {
            parent.push((k * cap + i) as u32);
            size.push(r.end - r.start);
        }
    }
    for k in 1..s.strips.len() {
        let y = k * s.per;
        let (above, below) = (&s.strips[k - 1].bottom, &s.strips[k].top);
        for x in 0..w {
            let (a, b) = (above[x], below[x]);
            if a == NONE || b == NONE {
                continue;
            }
            let (da, db) = (map[(y - 1) * w + x], map[y * w + x]);
            if (da - db).abs() > sp.max_diff {
                continue;
            }
            let (ra, rb) = (find(parent, a), find(parent, b));
            if ra != rb {
                let (keep, gone) = (ra.min(rb), ra.max(rb));
                parent[gone as usize] = keep;
                size[keep as usize] += size[gone as usize];
            }
        }
    }
    for (k, st) in s.strips.iter().enumerate() {
        let offset = k * s.per * w;
        for (i, r) in st.pending.iter().enumerate() {
            let root = find(parent, (k * cap + i) as u32);
            if size[root as usize] as usize <= sp.max_size {
                for &p in &st.region[r.start as usize..r.end as usize] {
                    map[offset + p as usize] = INVALID;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn filtered(map: &[f32], w: usize, h: usize, sp: Speckle, strips: usize) -> Vec<u32> {
        let mut m = map.to_vec();
        let mut s = SpeckleScratch::new(w, h);
        s.set_strips(w, h, strips);
        remove_speckles(&mut m, w, sp, &mut s, None);
        m.iter().map(|d| d.to_bits()).collect()
    }

    #[test]
    fn a_region_cut_into_small_pieces_by_the_strips_is_judged_whole() {
        // A one-pixel-wide snake down column 1 and back up column 3, joined at the bottom:
        // 2 x 12 pixels, each strip's piece of it only 2 x 2 (with 6 strips of 2 rows).
        let (w, h) = (5, 12);
        let mut map = vec![INVALID; w * h];
        for y in 0..h {
            map[y * w + 1] = 7.0;
            map[y * w + 3] = 7.0;
        }
        map[(h - 1) * w + 2] = 7.0;
        let sp = Speckle {
            max_size: 10,
            max_diff: 0.0,
        };
        let whole = filtered(&map, w, h, sp, 1);
        assert_eq!(whole, map.iter().map(|d| d.to_bits()).collect::<Vec<_>>());
        assert_eq!(filtered(&map, w, h, sp, 6), whole);
        let small = Speckle { max_size: 25, ..sp };
        assert!(
            filtered(&map, w, h, small, 6)
                .iter()
                .all(|&b| !is_valid(f32::from_bits(b)))
        );
    }

    proptest! {
        #[test]
        fn strips_remove_the_speckles_one_strip_does(
            (w, h, map) in (1usize..40, 1usize..40).prop_flat_map(|(w, h)| {
                let px = prop_oneof![1 => Just(INVALID), 4 => (0u8..6).prop_map(|v| v as f32 * 0.5)];
                (Just(w), Just(h), proptest::collection::vec(px, w * h))
            }),
            max_size in 0usize..30,
            max_diff in prop_oneof![Just(0.0f32), Just(0.5), Just(1.0)],
            strips in 2usize..7,
        ) {
            let sp = Speckle { max_size, max_diff };
            let want = filtered(&map, w, h, sp, 1);
            prop_assert_eq!(filtered(&map, w, h, sp, strips), want.clone());
            let pool = rayon::ThreadPoolBuilder::new().num_threads(2).build().unwrap();
            let mut m = map.clone();
            let mut s = SpeckleScratch::new(w, h);
            s.set_strips(w, h, strips);
            remove_speckles(&mut m, w, sp, &mut s, Some(&pool));
            prop_assert_eq!(m.iter().map(|d| d.to_bits()).collect::<Vec<_>>(), want);
        }
    }
}
