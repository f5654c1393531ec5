//! A uniform grid over the obstacles' footprints, built once per world, so that a ray or a
//! distance query looks at the obstacles near it instead of all of them.
//!
//! Each obstacle is listed in every cell its padded bounding box overlaps. The grid is sized
//! from the obstacle count, never from the extents alone (about two cells per obstacle,
//! coarsened until the cell lists hold at most [`REFS_PER_OBJECT`] entries per obstacle), so
//! its memory is linear in the count whatever the world's size or shapes.
//!
//! The queries must give exactly what testing every obstacle gives (the renderer and the
//! robot are checked bit for bit against that). For [`Grid::distance`] this is plain: a
//! minimum does not depend on the order, and a ring of cells is only left unvisited once a
//! lower bound on the distance to everything beyond it exceeds the best so far.
//!
//! For the renderer's rays it rests on the pads. A ray that has walked its cells up to
//! parameter `t` has tested every obstacle whose padded box it has met, so it knows every
//! hit entering before `t` provided each hit the renderer reports lies inside the hit
//! obstacle's padded box. The renderer intersects in single precision, so a reported hit
//! can lie off the exact footprint: for a ray grazing a circle `|o|` metres from the camera
//! by up to about `sqrt(8 eps) |o|` (6.3e-4 `|o|` was the worst of 20 million random grazing
//! rays), and for a polygon by a few `eps` times the coordinates and distances involved
//! (1.4e-7 times their sum, likewise). The pads, 4e-3 of the largest camera-to-obstacle
//! distance for circles and 1e-5 of the coordinates plus that distance for polygons, hold
//! for cameras in [`Grid::in_safe`]'s box; the renderer tests every obstacle for a camera
//! outside it.

use std::fmt;

use crate::world::{Obstacle, Shape};

/// The grid is coarsened until the cells hold at most this many entries per obstacle.
const REFS_PER_OBJECT: u64 = 8;
/// Target cells per obstacle before coarsening.
const CELLS_PER_OBJECT: f64 = 2.0;

/// A uniform grid of square cells over the obstacles' padded bounding boxes.
#[derive(Clone, PartialEq, Default)]
pub(crate) struct Grid {
    /// Lower-left corner of cell `(0, 0)`.
    min: [f64; 2],
    /// Side of a cell, metres.
    cell: f64,
    /// Cells along x and y; `[0, 0]` in a world without obstacles.
    n: [usize; 2],
    /// Cell `iy * n[0] + ix` lists the obstacles `ids[first[i]..first[i + 1]]`, ascending.
    first: Vec<u32>,
    ids: Vec<u32>,
    /// `[x0, y0, x1, y1]`: cameras inside may cast rays through the grid.
    safe: [f64; 4],
    /// Less than any pad, more than any double-precision rounding in a distance.
    slack: f64,
}

impl fmt::Debug for Grid {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Grid")
            .field("cells", &self.n)
            .field("cell_m", &self.cell)
            .field("entries", &self.ids.len())
            .finish()
    }
}

/// An obstacle's bounding box `[x0, y0, x1, y1]`.
fn bbox(o: &Obstacle) -> [f64; 4] {
    match &o.shape {
        Shape::Circle { center, radius } => [
            center[0] - radius,
            center[1] - radius,
            center[0] + radius,
            center[1] + radius,
        ],
        Shape::Polygon(c) => c.iter().fold(
            [
                f64::INFINITY,
                f64::INFINITY,
                f64::NEG_INFINITY,
                f64::NEG_INFINITY,
            ],
            |b, p| {
                [
                    b[0].min(p[0]),
                    b[1].min(p[1]),
                    b[2].max(p[0]),
                    b[3].max(p[1]),
                ]
            },
        ),
    }
}

impl Grid {
    /// Builds the grid over `obstacles` (whose coordinates the world's parser has bounded).
    pub(crate) fn new(obstacles: &[Obstacle]) -> Grid {
        if obstacles.is_empty() {
            return Grid::default();
        }
        let boxes: Vec<[f64; 4]> = obstacles.iter().map(bbox).collect();
        let all = boxes.iter().fold(boxes[0], |a, b| {
            [
                a[0].min(b[0]),
                a[1].min(b[1]),
                a[2].max(b[2]),
                a[3].max(b[3]),
            ]
        });
        // Rays from cameras up to half the world's size (plus a metre) outside it use the
        // grid; the pads are sized for the farthest such camera.
        let grow = 0.5 * (all[2] - all[0]).max(all[3] - all[1]) + 1.0;
        let safe = [all[0] - grow, all[1] - grow, all[2] + grow, all[3] + grow];
        let diameter = (safe[2] - safe[0]).hypot(safe[3] - safe[1]);
        let magnitude = safe.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        let pad_polygon = 1e-5 * (magnitude + diameter) + 1e-4;
        let pad_circle = pad_polygon + 4e-3 * diameter;
        let padded: Vec<[f64; 4]> = obstacles
            .iter()
            .zip(&boxes)
            .map(|(o, b)| {
                let p = match o.shape {
                    Shape::Circle { .. } => pad_circle,
                    Shape::Polygon(_) => pad_polygon,
                };
                [b[0] - p, b[1] - p, b[2] + p, b[3] + p]
            })
            .collect();
        let lo = [all[0] - pad_circle, all[1] - pad_circle];
        let size = [
            all[2] - all[0] + 2.0 * pad_circle,
            all[3] - all[1] + 2.0 * pad_circle,
        ];
        let count = obstacles.len() as f64;
        let target = CELLS_PER_OBJECT * count;
        // At most `target` cells along either side and about `target` in all (at most
        // `2 target + 2`).
        let mut cell = (size[0] * size[1] / target)
            .sqrt()
            .max(size[0] / target)
            .max(size[1] / target);
        let budget = REFS_PER_OBJECT * obstacles.len() as u64;
        let mut grid = loop {
            let n = [
                ((size[0] / cell).ceil() as usize).max(1),
                ((size[1] / cell).ceil() as usize).max(1),
            ];
            let grid = Grid {
                min: lo,
                cell,
                n,
                first: Vec::new(),
                ids: Vec::new(),
                safe,
                slack: 0.5e-4,
            };
            let refs: u64 = padded
                .iter()
                .map(|b| {
                    let (x0, x1) = grid.span(b[0], b[2], 0);
                    let (y0, y1) = grid.span(b[1], b[3], 1);
                    ((x1 - x0 + 1) * (y1 - y0 + 1)) as u64
                })
                .sum();
            if refs <= budget || n == [1, 1] {
                break grid;
            }
            cell *= 2.0;
        };
        let cells = grid.n[0] * grid.n[1];
        let mut first = vec![0u32; cells + 1];
        for b in &padded {
            grid.for_cells(b, |i| first[i + 1] += 1);
        }
        for i in 0..cells {
            first[i + 1] += first[i];
        }
        let mut fill = first.clone();
        let mut ids = vec![0u32; first[cells] as usize];
        for (k, b) in padded.iter().enumerate() {
            grid.for_cells(b, |i| {
                ids[fill[i] as usize] = k as u32;
                fill[i] += 1;
            });
        }
        grid.first = first;
        grid.ids = ids;
        grid
    }

    /// The first and last cell along `axis` that `[lo, hi]` overlaps (clamped to the grid).
    fn span(&self, lo: f64, hi: f64, axis: usize) -> (usize, usize) {
        (self.index(lo, axis), self.index(hi, axis))
    }

    /// The cell along `axis` holding the coordinate `v` (clamped to the grid).
    fn index(&self, v: f64, axis: usize) -> usize {
        let i = ((v - self.min[axis]) / self.cell).floor().max(0.0) as usize;
        i.min(self.n[axis] - 1)
    }

    fn for_cells(&self, b: &[f64; 4], mut f: impl FnMut(usize)) {
        let (x0, x1) = self.span(b[0], b[2], 0);
        let (y0, y1) = self.span(b[1], b[3], 1);
        for iy in y0..=y1 {
            for ix in x0..=x1 {
                f(iy * self.n[0] + ix);
            }
        }
    }

    /// The obstacles listed in cell `i`.
    pub(crate) fn cell(&self, i: usize) -> &[u32] {
        &self.ids[self.first[i] as usize..self.first[i + 1] as usize]
    }

    /// Heap bytes the grid holds.
    pub(crate) fn heap_bytes(&self) -> u64 {
        4 * (self.first.len() + self.ids.len()) as u64
    }

    /// Whether a camera at `c` may cast rays through the grid (see the module header).
    pub(crate) fn in_safe(&self, c: [f64; 2]) -> bool {
        let s = &self.safe;
        s[0] <= c[0] && c[0] <= s[2] && s[1] <= c[1] && c[1] <= s[3]
    }

    /// The cells a ray from `c` along `d` crosses, nearest first, each with the ray
    /// parameter at which the ray leaves it; nothing if the ray misses the grid. Every
    /// point `c + t d` with `0 <= t <=` a yielded parameter lies in a yielded cell. At most
    /// `n[0] + n[1]` cells.
    pub(crate) fn walk(&self, c: [f64; 2], d: [f64; 2]) -> Walk<'_> {
        let mut walk = Walk {
            grid: self,
            c,
            d,
            i: [0, 0],
            t_end: f64::NEG_INFINITY,
            done: true,
        };
        if self.n[0] == 0 {
            return walk;
        }
        let (mut t0, mut t1) = (0.0f64, f64::INFINITY);
        for k in 0..2 {
            let lo = self.min[k];
            let hi = lo + self.n[k] as f64 * self.cell;
            if d[k] == 0.0 {
                if !(lo <= c[k] && c[k] <= hi) {
                    return walk;
                }
            } else {
                let (a, b) = ((lo - c[k]) / d[k], (hi - c[k]) / d[k]);
                t0 = t0.max(a.min(b));
                t1 = t1.min(a.max(b));
            }
        }
        if t0 > t1 {
            return walk;
        }
        walk.i = [
            self.index(c[0] + t0 * d[0], 0),
            self.index(c[1] + t0 * d[1], 1),
        ];
        walk.t_end = t1;
        walk.done = false;
        walk
    }

    /// Signed distance from `p` to the nearest of `obstacles` (the ones the grid was built
    /// over), exactly as the minimum over all of them; infinity without obstacles.
    pub(crate) fn distance(&self, obstacles: &[Obstacle], p: [f64; 2]) -> f64 {
        if self.n[0] == 0 {
            return f64::INFINITY;
        }
        if !(p[0].is_finite() && p[1].is_finite()) {
            return obstacles
                .iter()
                .fold(f64::INFINITY, |d, o| d.min(o.distance(p)));
        }
        // `q`: the nearest point of the grid to `p`. For any `x` in the grid,
        // |p - x|^2 >= |p - q|^2 + |q - x|^2 (projection onto a convex set).
        let hi = [
            self.min[0] + self.n[0] as f64 * self.cell,
            self.min[1] + self.n[1] as f64 * self.cell,
        ];
        let q = [
            p[0].clamp(self.min[0], hi[0]),
            p[1].clamp(self.min[1], hi[1]),
        ];
        let outside = (p[0] - q[0]).hypot(p[1] - q[1]);
        let (cx, cy) = (self.index(q[0], 0), self.index(q[1], 1));
        let (nx, ny) = (self.n[0], self.n[1]);
        let nearest = |ix: usize, iy: usize| {
            self.cell(iy * nx + ix).iter().fold(f64::INFINITY, |d, &k| {
                d.min(obstacles[k as usize].distance(p))
            })
        };
        let mut best = f64::INFINITY;
        for r in 0.. {
            // Ring `r`: the cells at Chebyshev distance `r` from `(cx, cy)`.
            let (x0, x1) = (cx.saturating_sub(r), (cx + r).min(nx - 1));
            let (y0, y1) = (cy.saturating_sub(r), (cy + r).min(ny - 1));
            for iy in y0..=y1 {
                let edge_row = iy + r == cy || iy == cy + r;
                if edge_row {
                    for ix in x0..=x1 {
                        best = best.min(nearest(ix, iy));
                    }
                } else {
                    if cx >= r {
                        best = best.min(nearest(cx - r, iy));
                    }
                    if cx + r < nx {
                        best = best.min(nearest(cx + r, iy));
                    }
                }
            }
            // Every obstacle not yet seen lies wholly beyond a side of the block of
            // rings 0..=r that is not on the grid's edge.
            let mut side = f64::INFINITY;
            if cx > r {
                side = side.min(q[0] - (self.min[0] + (cx - r) as f64 * self.cell));
            }
            if cx + r + 1 < nx {
                side = side.min(self.min[0] + (cx + r + 1) as f64 * self.cell - q[0]);
            }
            if cy > r {
                side = side.min(q[1] - (self.min[1] + (cy - r) as f64 * self.cell));
            }
            if cy + r + 1 < ny {
                side = side.min(self.min[1] + (cy + r + 1) as f64 * self.cell - q[1]);
            }
            if side == f64::INFINITY || outside.hypot(side) - self.slack > best {
                break;
            }
        }
        best
    }
}

/// The cells one ray crosses: see [`Grid::walk`].
pub(crate) struct Walk<'a> {
    grid: &'a Grid,
    c: [f64; 2],
    d: [f64; 2],
    i: [usize; 2],
    /// Where the ray leaves the grid.
    t_end: f64,
    done: bool,
}

impl Iterator for Walk<'_> {
    /// `(cell index, parameter where the ray leaves the cell)`.
    type Item = (usize, f64);

    fn next(&mut self) -> Option<(usize, f64)> {
        if self.done {
            return None;
        }
        let g = self.grid;
        let i = self.i;
        // Where the ray crosses the cell's far side along each axis.
        let cross = |k: usize| {
            let d = self.d[k];
            if d > 0.0 {
                (g.min[k] + (i[k] + 1) as f64 * g.cell - self.c[k]) / d
            } else if d < 0.0 {
                (g.min[k] + i[k] as f64 * g.cell - self.c[k]) / d
            } else {
                f64::INFINITY
            }
        };
        let (tx, ty) = (cross(0), cross(1));
        let t_exit = tx.min(ty).min(self.t_end);
        let k = if tx <= ty { 0 } else { 1 };
        let step_ok = if self.d[k] > 0.0 {
            i[k] + 1 < g.n[k]
        } else {
            i[k] > 0
        };
        if t_exit >= self.t_end || !step_ok {
            self.done = true;
        } else if self.d[k] > 0.0 {
            self.i[k] += 1;
        } else {
            self.i[k] -= 1;
        }
        Some((i[1] * g.n[0] + i[0], t_exit))
    }
}
