//! The preview picture, the original design's test view: left, right and the colour-mapped
//! disparity side by side, with the region boundaries, the rows used, close regions and the
//! decision drawn on it.

use avoid::{Decision, DecisionParams, Outcome};
use camera::GrayFrame;
use stereo::DisparityMap;
use stereopilot_io::{RgbImage, colorize, side_by_side};

const WHITE: [u8; 3] = [255, 255, 255];
const RED: [u8; 3] = [230, 30, 30];
const BAR: [u8; 3] = [20, 20, 20];

pub fn rgb(f: &GrayFrame) -> RgbImage {
    let mut img = RgbImage::new(f.width(), f.height());
    for y in 0..f.height() {
        let row = f.row(y).expect("row inside the frame");
        for (x, &v) in row.iter().enumerate() {
            img.put(x as i64, y as i64, [v, v, v]);
        }
    }
    img
}

/// Composes the preview of one decision.
pub fn compose(
    left: &GrayFrame,
    right: &GrayFrame,
    map: &DisparityMap,
    max_disp: f32,
    params: &DecisionParams,
    outcome: &Outcome,
) -> RgbImage {
    let disp = disparity_panel(map, max_disp, params, outcome);
    let panels = side_by_side(&[&rgb(left), &rgb(right), &disp], 4);
    with_decision(&panels, outcome, true)
}

/// `panels` with a bar below: the decision and the wheel speeds, and (with `close`) which
/// regions are close.
pub fn with_decision(panels: &RgbImage, outcome: &Outcome, close: bool) -> RgbImage {
    let bar_h = 22;
    let mut out = RgbImage::new(panels.width, panels.height + bar_h);
    out.data[..panels.data.len()].copy_from_slice(&panels.data);
    out.fill_rect(
        0,
        panels.height as i64,
        out.width as i64,
        out.height as i64,
        BAR,
    );
    let colour = match outcome.decision {
        Decision::Forward => [60, 220, 90],
        Decision::Stop => RED,
        Decision::Left | Decision::Right => [250, 200, 40],
    };
    let label = format!(
        "{}  L{:+} R{:+}",
        outcome.decision.as_str(),
        outcome.speeds.left,
        outcome.speeds.right
    );
    out.text(6, panels.height as i64 + 4, &label, 2, colour);
    let names: Vec<&str> = ["L", "C", "R"]
        .iter()
        .zip(&outcome.regions)
        .filter(|(_, r)| r.close)
        .map(|(n, _)| *n)
        .collect();
    if close && outcome.regions.len() == 3 && !names.is_empty() {
        let t = format!("close: {}", names.join(" "));
        let w = stereopilot_io::draw::text_width(&t, 2);
        out.text(
            out.width as i64 - w - 6,
            panels.height as i64 + 4,
            &t,
            2,
            RED,
        );
    }
    out
}

/// The colour-mapped disparity with the region boundaries, the rows used and the close
/// regions drawn on it.
pub fn disparity_panel(
    map: &DisparityMap,
    max_disp: f32,
    params: &DecisionParams,
    outcome: &Outcome,
) -> RgbImage {
    let mut disp = colorize(map, max_disp);
    let h = map.height() as i64;
    let rows = params.rows.rows(map.height());
    for r in &outcome.regions {
        let (x0, x1) = (r.columns.start as i64, r.columns.end as i64);
        if r.close {
            disp.outline_rect(x0, rows.start as i64, x1, rows.end as i64, 2, RED);
        }
        if x0 > 0 {
            disp.fill_rect(x0, 0, x0 + 1, h, WHITE);
        }
    }
    for y in [rows.start as i64, rows.end as i64 - 1] {
        if y > 0 && y < h - 1 {
            for x in (0..map.width() as i64).step_by(4) {
                disp.fill_rect(x, y, x + 2, y + 1, WHITE);
            }
        }
    }
    disp
}

/// The preview as a loop tap on a thread of its own: the picture is rewritten at most once a
/// second of the loop's clock, and writing it never delays a motor byte.
pub fn tap(path: std::path::PathBuf) -> anyhow::Result<pilot::Detached> {
    pilot::Detached::spawn("preview", std::time::Duration::from_secs(1), move |f| {
        let pic = compose(&f.left, &f.right, &f.map, f.max_disp, &f.params, &f.outcome);
        Ok(stereopilot_io::write_png_rgb(&path, &pic)?)
    })
}
