//! Top-down maps of runs, drawn into memory with plotters' bitmap backend.
//!
//! Obstacles are filled grey (darker for taller), the arena bounds outlined, each run's path
//! in its own colour with its start marked by a ring and its collisions by an X, and a
//! legend (a colour swatch and the label per run) in the top-left corner. Labels are drawn
//! with a built-in 5x7 pixel font, so no system fonts are needed.

use plotters::prelude::*;

use crate::sim::Summary;
use crate::world::{Shape, World};

/// Why a map could not be drawn.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum PlotError {
    /// Width or height is zero or too large.
    #[error("plot size {width}x{height} must be 16..=8192 on each side")]
    Size {
        /// Width asked for.
        width: u32,
        /// Height asked for.
        height: u32,
    },
    /// The backend failed.
    #[error("drawing failed: {0}")]
    Draw(String),
}

/// Path colours, in run order (then repeating).
pub const COLOURS: [(u8, u8, u8); 8] = [
    (31, 119, 180),
    (214, 39, 40),
    (44, 160, 44),
    (255, 127, 14),
    (148, 103, 189),
    (23, 190, 207),
    (140, 86, 75),
    (227, 119, 194),
];

struct Map {
    min: [f64; 2],
    scale: f64,
    ox: f64,
    oy: f64,
    h: f64,
}

impl Map {
    fn px(&self, p: [f64; 2]) -> (i32, i32) {
        (
            (self.ox + (p[0] - self.min[0]) * self.scale).round() as i32,
            (self.h - self.oy - (p[1] - self.min[1]) * self.scale).round() as i32,
        )
    }
}

fn draw_err<E: std::fmt::Debug>(e: E) -> PlotError {
    PlotError::Draw(format!("{e:?}"))
}

/// Draws `world` from above with every run's path; returns `width * height * 3` bytes of
/// RGB8, row-major.
pub fn render(
    world: &World,
    runs: &[(&str, &Summary)],
    width: u32,
    height: u32,
) -> Result<Vec<u8>, PlotError> {
    if !(16..=8192).contains(&width) || !(16..=8192).contains(&height) {
        return Err(PlotError::Size { width, height });
    }
    let mut buf = vec![255u8; width as usize * height as usize * 3];
    let mut ext = world.extent();
    for (_, s) in runs {
        for p in &s.path {
            ext.min[0] = ext.min[0].min(p.x);
            ext.min[1] = ext.min[1].min(p.y);
            ext.max[0] = ext.max[0].max(p.x);
            ext.max[1] = ext.max[1].max(p.y);
        }
    }
    let margin = 10.0;
    let (wf, hf) = (width as f64, height as f64);
    let span = [
        (ext.max[0] - ext.min[0]).max(0.1),
        (ext.max[1] - ext.min[1]).max(0.1),
    ];
    let scale = ((wf - 2.0 * margin) / span[0])
        .min((hf - 2.0 * margin) / span[1])
        .max(1e-6);
    let map = Map {
        min: ext.min,
        scale,
        ox: (wf - span[0] * scale) / 2.0,
        oy: (hf - span[1] * scale) / 2.0,
        h: hf,
    };
    {
        let root = BitMapBackend::with_buffer(&mut buf, (width, height)).into_drawing_area();
        root.fill(&WHITE).map_err(draw_err)?;
        if let Some(b) = world.bounds {
            let pts = [
                [b.min[0], b.min[1]],
                [b.max[0], b.min[1]],
                [b.max[0], b.max[1]],
                [b.min[0], b.max[1]],
                [b.min[0], b.min[1]],
            ];
            root.draw(&PathElement::new(
                pts.iter().map(|&p| map.px(p)).collect::<Vec<_>>(),
                RGBColor(120, 120, 120).stroke_width(1),
            ))
            .map_err(draw_err)?;
        }
        for o in world.obstacles() {
            // Taller is darker: 0.1 m light grey, 1.5 m and more dark grey.
            let g = (200.0 - 100.0 * (o.height / 1.5).min(1.0)) as u8;
            let fill = RGBColor(g, g, g).filled();
            match &o.shape {
                Shape::Polygon(c) => {
                    let pts: Vec<_> = c.iter().map(|&p| map.px(p)).collect();
                    root.draw(&Polygon::new(pts.clone(), fill))
                        .map_err(draw_err)?;
                    let mut closed = pts;
                    closed.push(closed[0]);
                    root.draw(&PathElement::new(
                        closed,
                        RGBColor(60, 60, 60).stroke_width(1),
                    ))
                    .map_err(draw_err)?;
                }
                Shape::Circle { center, radius } => {
                    let r = ((radius * scale).round() as i32).max(1);
                    root.draw(&Circle::new(map.px(*center), r, fill))
                        .map_err(draw_err)?;
                }
            }
        }
        for (i, (_, s)) in runs.iter().enumerate() {
            let (r, g, b) = COLOURS[i % COLOURS.len()];
            let colour = RGBColor(r, g, b);
            let pts: Vec<_> = s.path.iter().map(|p| map.px([p.x, p.y])).collect();
            if pts.len() > 1 {
                root.draw(&PathElement::new(pts.clone(), colour.stroke_width(2)))
                    .map_err(draw_err)?;
            }
            if let Some(&p0) = pts.first() {
                root.draw(&Circle::new(p0, 5, colour.stroke_width(2)))
                    .map_err(draw_err)?;
            }
            for c in &s.collision_points {
                let (x, y) = map.px(c.point);
                let style = colour.stroke_width(2);
                root.draw(&PathElement::new(
                    vec![(x - 5, y - 5), (x + 5, y + 5)],
                    style,
                ))
                .map_err(draw_err)?;
                root.draw(&PathElement::new(
                    vec![(x - 5, y + 5), (x + 5, y - 5)],
                    style,
                ))
                .map_err(draw_err)?;
            }
        }
        root.present().map_err(draw_err)?;
    }
    // Legend: swatch and label per run, in the top-left corner.
    for (i, (label, _)) in runs.iter().enumerate() {
        let colour = COLOURS[i % COLOURS.len()];
        let y0 = 4 + 12 * i as i32;
        let text_w = 6 * label.chars().count() as i32;
        fill_rect(
            &mut buf,
            width,
            height,
            2,
            y0 - 2,
            20 + text_w,
            11,
            (255, 255, 255),
        );
        fill_rect(
            &mut buf,
            width,
            height,
            4,
            y0 + 2,
            12,
            3,
            (colour.0, colour.1, colour.2),
        );
        font::draw_text(&mut buf, width, height, 20, y0, label, (0, 0, 0));
    }
    Ok(buf)
}

#[allow(clippy::too_many_arguments)]
fn fill_rect(buf: &mut [u8], w: u32, h: u32, x0: i32, y0: i32, rw: i32, rh: i32, c: (u8, u8, u8)) {
    for y in y0.max(0)..(y0 + rh).min(h as i32) {
        for x in x0.max(0)..(x0 + rw).min(w as i32) {
            let i = (y as usize * w as usize + x as usize) * 3;
            buf[i] = c.0;
            buf[i + 1] = c.1;
            buf[i + 2] = c.2;
        }
    }
}

mod font {
    //! A 5x7 pixel font for legends: digits, letters (lower case drawn as upper case) and a
    //! little punctuation; anything else is drawn as a box.

    /// Seven rows of five bits (bit 4 the leftmost pixel) per glyph.
    fn glyph(c: char) -> [u8; 7] {
        match c.to_ascii_uppercase() {
            ' ' => [0; 7],
            '0' => [14, 17, 19, 21, 25, 17, 14],
            '1' => [4, 12, 4, 4, 4, 4, 14],
            '2' => [14, 17, 1, 2, 4, 8, 31],
            '3' => [31, 2, 4, 2, 1, 17, 14],
            '4' => [2, 6, 10, 18, 31, 2, 2],
            '5' => [31, 16, 30, 1, 1, 17, 14],
            '6' => [6, 8, 16, 30, 17, 17, 14],
            '7' => [31, 1, 2, 4, 8, 8, 8],
            '8' => [14, 17, 17, 14, 17, 17, 14],
            '9' => [14, 17, 17, 15, 1, 2, 12],
            'A' => [14, 17, 17, 31, 17, 17, 17],
            'B' => [30, 17, 17, 30, 17, 17, 30],
            'C' => [14, 17, 16, 16, 16, 17, 14],
            'D' => [28, 18, 17, 17, 17, 18, 28],
            'E' => [31, 16, 16, 30, 16, 16, 31],
            'F' => [31, 16, 16, 30, 16, 16, 16],
            'G' => [14, 17, 16, 23, 17, 17, 15],
            'H' => [17, 17, 17, 31, 17, 17, 17],
            'I' => [14, 4, 4, 4, 4, 4, 14],
            'J' => [7, 2, 2, 2, 2, 18, 12],
            'K' => [17, 18, 20, 24, 20, 18, 17],
            'L' => [16, 16, 16, 16, 16, 16, 31],
            'M' => [17, 27, 21, 21, 17, 17, 17],
            'N' => [17, 17, 25, 21, 19, 17, 17],
            'O' => [14, 17, 17, 17, 17, 17, 14],
            'P' => [30, 17, 17, 30, 16, 16, 16],
            'Q' => [14, 17, 17, 17, 21, 18, 13],
            'R' => [30, 17, 17, 30, 20, 18, 17],
            'S' => [15, 16, 16, 14, 1, 1, 30],
            'T' => [31, 4, 4, 4, 4, 4, 4],
            'U' => [17, 17, 17, 17, 17, 17, 14],
            'V' => [17, 17, 17, 17, 17, 10, 4],
            'W' => [17, 17, 17, 21, 21, 21, 10],
            'X' => [17, 17, 10, 4, 10, 17, 17],
            'Y' => [17, 17, 17, 10, 4, 4, 4],
            'Z' => [31, 1, 2, 4, 8, 16, 31],
            '-' => [0, 0, 0, 31, 0, 0, 0],
            '_' => [0, 0, 0, 0, 0, 0, 31],
            '.' => [0, 0, 0, 0, 0, 12, 12],
            ',' => [0, 0, 0, 0, 12, 4, 8],
            ':' => [0, 12, 12, 0, 12, 12, 0],
            '/' => [1, 1, 2, 4, 8, 16, 16],
            '(' => [2, 4, 8, 8, 8, 4, 2],
            ')' => [8, 4, 2, 2, 2, 4, 8],
            '=' => [0, 0, 31, 0, 31, 0, 0],
            '+' => [0, 4, 4, 31, 4, 4, 0],
            '%' => [24, 25, 2, 4, 8, 19, 3],
            '#' => [10, 10, 31, 10, 31, 10, 10],
            _ => [31, 17, 17, 17, 17, 17, 31],
        }
    }

    /// Draws `text` with its top-left corner at `(x, y)`, 6 pixels per character.
    pub fn draw_text(buf: &mut [u8], w: u32, h: u32, x: i32, y: i32, text: &str, c: (u8, u8, u8)) {
        for (k, ch) in text.chars().enumerate() {
            let g = glyph(ch);
            for (row, bits) in g.iter().enumerate() {
                for col in 0..5 {
                    if bits & (16 >> col) != 0 {
                        let (px, py) = (x + 6 * k as i32 + col, y + row as i32);
                        if px >= 0 && py >= 0 && (px as u32) < w && (py as u32) < h {
                            let i = (py as usize * w as usize + px as usize) * 3;
                            buf[i] = c.0;
                            buf[i + 1] = c.1;
                            buf[i + 2] = c.2;
                        }
                    }
                }
            }
        }
    }
}
