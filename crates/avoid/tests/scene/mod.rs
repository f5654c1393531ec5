//! A tiny renderer of disparity maps for the memory tests: a level camera over a textured
//! floor, looking along +x at fronto-parallel panels.

#![allow(dead_code)]

use avoid::memory::{CameraGeometry, MemoryParams, ObstacleMemory};

pub const W: usize = 80;
pub const H: usize = 60;
/// Maximum disparity: the default close threshold is 0.8 * 24 = 19.2, i.e. closer than
/// f*B / 19.2 = 0.417 m. The floor's nearest row has disparity B*(59-29.5)/h = 14.75.
pub const MAX: f32 = 24.0;
pub const INVALID: f32 = -1.0;

pub fn geometry() -> CameraGeometry {
    CameraGeometry {
        focal_px: 80.0,
        cx: 39.5,
        cy: 29.5,
        baseline_m: 0.1,
        height_m: 0.2,
    }
}

/// f * B.
pub const FB: f32 = 8.0;

/// The default settings, but cells reported from their first frame: most tests look at
/// what one map does (`confirmation_waits_for_a_second_frame` tests the default).
pub fn params() -> MemoryParams {
    MemoryParams {
        confirm_frames: 1,
        ..Default::default()
    }
}

pub fn memory() -> ObstacleMemory {
    ObstacleMemory::new(geometry(), params()).unwrap()
}

pub fn memory_with(params: MemoryParams) -> ObstacleMemory {
    ObstacleMemory::new(geometry(), params).unwrap()
}

/// A vertical fronto-parallel rectangle standing on the floor.
#[derive(Debug, Clone, Copy)]
pub struct Panel {
    /// Distance ahead of the camera, metres.
    pub depth: f32,
    /// Lateral extent, right positive, metres.
    pub from: f32,
    pub to: f32,
    /// Height of its top above the floor.
    pub top: f32,
    /// Whether the matcher finds it (textured, or scan-line filled) or not (textureless).
    pub valid: bool,
}

impl Panel {
    pub fn wall(depth: f32) -> Panel {
        Panel {
            depth,
            from: -10.0,
            to: 10.0,
            top: 3.0,
            valid: true,
        }
    }
}

/// Lateral slope of column `x`: lateral / depth.
pub fn slope(x: usize) -> f32 {
    let g = geometry();
    (x as f32 - g.cx) / g.focal_px
}

/// Both lateral edges of `from..to` at `depth` are inside the view.
pub fn edges_in_view(depth: f32, from: f32, to: f32) -> bool {
    from >= slope(0) * depth && to <= slope(W - 1) * depth
}

/// Renders the nearest surface of each pixel: the panels, and the floor (if `floor`) where
/// nothing nearer hides it. Rows above the horizon with no panel are invalid (sky).
pub fn render(panels: &[Panel], floor: bool) -> Vec<f32> {
    let g = geometry();
    let mut out = vec![INVALID; W * H];
    for y in 0..H {
        for x in 0..W {
            let mut best: Option<(f32, f32)> = None; // (depth, disparity)
            if floor && (y as f32) > g.cy {
                let z = g.focal_px * g.height_m / (y as f32 - g.cy);
                best = Some((z, g.baseline_m * (y as f32 - g.cy) / g.height_m));
            }
            for p in panels {
                if p.depth <= 0.0 {
                    continue;
                }
                let lateral = slope(x) * p.depth;
                let height = g.height_m + (g.cy - y as f32) * p.depth / g.focal_px;
                let hit = lateral >= p.from && lateral <= p.to && (0.0..=p.top).contains(&height);
                if hit && best.is_none_or(|(z, _)| p.depth < z) {
                    let d = if p.valid { FB / p.depth } else { INVALID };
                    best = Some((p.depth, d));
                }
            }
            if let Some((_, d)) = best {
                out[y * W + x] = d;
            }
        }
    }
    out
}
