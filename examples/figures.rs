//! Regenerates the pictures in docs/figures that the CLI cannot draw itself: the original
//! design's figures 2-5 (grid SAD/SSD, 3x3 and 21x21 windows) and their dense counterparts
//! on the bundled Tsukuba scene, and the left image and colour-mapped ground truth of every
//! scene folder given (default: data/tsukuba). `scripts/figures.sh` runs it.
//!
//!     cargo run --release --example figures -- data/tsukuba ../shared/data/middlebury/Teddy

use std::path::{Path, PathBuf};

use stereo::{Cost, DisparityMap, DisparityRange, MatchParams, Matcher, Mode, Window};
use stereopilot_io::{self as sio, Scene};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let out = Path::new("docs/figures");
    std::fs::create_dir_all(out)?;
    let mut dirs: Vec<PathBuf> = std::env::args().skip(1).map(PathBuf::from).collect();
    if dirs.is_empty() {
        dirs.push("data/tsukuba".into());
    }
    for dir in &dirs {
        let scene = Scene::load(dir)?;
        let name = scene.name.to_lowercase();
        let max = scene.calib.ndisp as f32;
        sio::write_png_gray(&out.join(format!("{name}-left.png")), &scene.left)?;
        sio::write_png_rgb(
            &out.join(format!("{name}-truth.png")),
            &sio::colorize(&scene.truth, max),
        )?;
        println!("wrote {name}-left.png, {name}-truth.png");
    }
    let scene = Scene::load(Path::new("data/tsukuba"))?;
    let (w, h) = (scene.left.width(), scene.left.height());
    let range = DisparityRange::new(0, scene.calib.ndisp)?;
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
                sio::write_png_gray(&out.join(&name), &sio::grayscale(&map, range.max() as f32))?;
                println!("wrote {}", out.join(name).display());
            }
        }
    }
    Ok(())
}
