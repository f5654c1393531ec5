//! Regenerates the pictures in docs/figures from the bundled Tsukuba scene:
//! the original design's figures 2-5 (grid SAD/SSD, 3x3 and 21x21 windows) and their dense
//! counterparts, beside the left image and the ground truth.
//!
//!     cargo run --release --example figures

use std::path::Path;

use stereo::{Cost, DisparityMap, DisparityRange, MatchParams, Matcher, Mode, Window};
use stereopilot_io::{self as sio, Scene};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let scene = Scene::load(Path::new("data/tsukuba"))?;
    let out = Path::new("docs/figures");
    std::fs::create_dir_all(out)?;
    let (w, h) = (scene.left.width(), scene.left.height());
    let range = DisparityRange::new(0, scene.calib.ndisp)?;
    let max = range.max() as f32;
    sio::write_png_gray(&out.join("tsukuba-left.png"), &scene.left)?;
    sio::write_png_rgb(
        &out.join("tsukuba-truth.png"),
        &sio::colorize(&scene.truth, max),
    )?;
    for mode in [Mode::Grid, Mode::Dense] {
        for cost in [Cost::Sad, Cost::Ssd] {
            for win in [3, 21] {
                let params = MatchParams {
                    cost,
                    window: Window::new(win)?,
                    range,
                    mode,
                    ..Default::default()
                };
                let mut m = Matcher::new(params, w, h)?;
                let mut map = DisparityMap::new(w, h);
                m.compute(&scene.left.view(), &scene.right.view(), &mut map)?;
                let name = format!(
                    "tsukuba-{}-{}-{win}.png",
                    if mode == Mode::Grid { "grid" } else { "dense" },
                    if cost == Cost::Sad { "sad" } else { "ssd" }
                );
                sio::write_png_gray(&out.join(&name), &sio::grayscale(&map, max))?;
                println!("wrote {}", out.join(name).display());
            }
        }
    }
    Ok(())
}
