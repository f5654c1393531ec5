//! Times the perception stages of issue 13 side by side on the same simulated frames, one
//! thread each: matching with the given flags (`--preset steer` unless told otherwise), the
//! same with the segmentation-guided fill (`--segments`), and the floor detector's
//! classification of the left image. Frames are rendered along a straight drive from the
//! world's start; every frame runs all three stages in turn, so machine noise falls on all
//! of them alike. Prints the medians and what segmentation + floor add to plain matching.
//!
//!     cargo run --release --example stage_cost -- [--world white-room] [--frames 40] [matching flags]

use std::time::Instant;

use avoid::DisparityView;
use avoid::floor::{FloorDetector, FloorParams, GrayView};
use clap::Parser;
use sim::world::Pose;
use sim::{CameraRig, Renderer};
use stereo::{DisparityMap, ImageView, Matcher};

#[path = "../src/method.rs"]
#[allow(dead_code)]
mod method;

#[derive(Parser)]
struct Cli {
    /// A bundled world.
    #[arg(long, default_value = "white-room")]
    world: String,
    /// Frames to time (after one warm-up frame).
    #[arg(long, default_value_t = 40, value_parser = clap::value_parser!(u32).range(1..=10000))]
    frames: u32,
    #[command(flatten)]
    method: method::MethodArgs,
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut cli = Cli::parse();
    // The simulator's default method: other flags override it, as on the command line.
    cli.method.preset.get_or_insert(method::Preset::Steer);
    let world =
        sim::worlds::load(&cli.world).ok_or(format!("no bundled world {}", cli.world))??;
    let rig = CameraRig::default();
    let geometry = rig.geometry();
    let (w, h) = (rig.width, rig.height);
    let mut renderer = Renderer::new(&world, rig)?;
    let mut plain = cli.method.clone();
    plain.segments = Some(false);
    let mut segmented = cli.method.clone();
    segmented.segments = Some(true);
    let (plain, segmented) = (plain.params(64)?, segmented.params(64)?);
    let max = plain.range.max() as f32;
    let mut base = Matcher::new(plain, w, h)?.with_threads(1);
    let mut seg = Matcher::new(segmented, w, h)?.with_threads(1);
    let mut floor = FloorDetector::new(geometry, FloorParams::default(), w, h)?;
    let (mut map, mut seg_map) = (DisparityMap::new(w, h), DisparityMap::new(w, h));
    let (mut t_base, mut t_seg, mut t_floor) = (vec![], vec![], vec![]);
    for k in 0..=cli.frames {
        // A straight drive of 2 cm per frame from the start.
        let s = world.start;
        let d = 0.02 * f64::from(k);
        let pose = Pose {
            x: s.x + d * s.heading.cos(),
            y: s.y + d * s.heading.sin(),
            heading: s.heading,
        };
        let f = renderer.render(&pose, u64::from(k));
        let l = ImageView::new(&f.left, w, h, w)?;
        let r = ImageView::new(&f.right, w, h, w)?;
        let t = Instant::now();
        base.compute(&l, &r, &mut map)?;
        let a = t.elapsed().as_secs_f64() * 1e3;
        let t = Instant::now();
        seg.compute(&l, &r, &mut seg_map)?;
        let b = t.elapsed().as_secs_f64() * 1e3;
        let view = DisparityView::new(seg_map.as_slice(), w, h, max)?;
        let image = GrayView::new(&f.left, w, h, w).ok_or("bad frame")?;
        let t = Instant::now();
        floor.observe(&image, Some(&view));
        floor.advance(0.02, 0.0);
        let c = t.elapsed().as_secs_f64() * 1e3;
        if k > 0 {
            t_base.push(a);
            t_seg.push(b);
            t_floor.push(c);
        }
    }
    let (a, b, c) = (
        median(&mut t_base),
        median(&mut t_seg),
        median(&mut t_floor),
    );
    println!(
        "{} frames of {} at {w}x{h}, one thread, median ms per frame:",
        cli.frames, cli.world
    );
    println!("  matching ({}): {a:.2}", method::describe(&plain));
    println!(
        "  matching + segments: {b:.2} (+{:.0}%)",
        100.0 * (b - a) / a
    );
    println!("  floor classification: {c:.2} (+{:.0}%)", 100.0 * c / a);
    println!(
        "  segments + floor together add {:.0}% to plain matching",
        100.0 * (b - a + c) / a
    );
    Ok(())
}
