//! Draws what the floor detector sees on one frame of a recording (`sim --record` or `run
//! --record`): the left image with the blocks around the sampled pixels that look like the learned floor
//! tinted green, those that do not red, and where the floor ends in each column in yellow. The
//! frames before it are replayed through the detector with the motion of their recorded
//! bytes, as the loop does. Made for the simulator's camera (320x240, 60 degrees, 6 cm
//! baseline, 10 cm high).
//!
//!     cargo run --release --example floor_view -- REC_DIR FRAME OUT.png

use std::path::PathBuf;

use avoid::floor::{FloorDetector, FloorEnd, FloorParams, GrayView};
use avoid::memory::MotionModel;
use avoid::{DisparityView, Speeds};
use camera::FrameSource;
use motor::{Command, NibbleOrder};
use stereo::{DisparityMap, ImageView, Matcher};
use stereopilot_io as sio;

#[path = "../src/method.rs"]
#[allow(dead_code)]
mod method;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [dir, frame, out] = args.as_slice() else {
        return Err("usage: floor_view REC_DIR FRAME OUT.png".into());
    };
    let frame: u64 = frame.parse()?;
    let geometry = sim::CameraRig::default().geometry();
    let mut detector = FloorDetector::new(geometry, FloorParams::default(), 320, 240)?;
    // The simulator's default method.
    let steer = method::Preset::Steer.params();
    let mut matcher = Matcher::new(steer, 320, 240)?;
    let mut map = DisparityMap::new(320, 240);
    let recording = camera::replay::Recording::open(PathBuf::from(dir))?;
    let bytes: Vec<Option<u8>> = recording.rows().iter().map(|r| r.byte).collect();
    let mut source = recording.into_source(camera::Pacing::Fastest);
    let motion = MotionModel::default();
    let mut last: Option<(std::time::Duration, Speeds)> = None;
    while let Some(pair) = source.next_pair(std::time::Duration::from_secs(5))? {
        if let Some((t, speeds)) = last {
            let dt = pair.timestamp().saturating_sub(t).as_secs_f32();
            let m = motion.motion(speeds, dt);
            detector.advance(m.distance_m, m.rotation_rad);
        }
        let l = pair.left();
        let r = pair.right();
        let lv = ImageView::new(l.data(), 320, 240, l.stride())?;
        let rv = ImageView::new(r.data(), 320, 240, r.stride())?;
        matcher.compute(&lv, &rv, &mut map)?;
        let dmap = DisparityView::new(map.as_slice(), 320, 240, 64.0)?;
        let image = GrayView::new(l.data(), 320, 240, l.stride()).ok_or("bad frame")?;
        detector.observe(&image, Some(&dmap));
        let seq = pair.sequence();
        let byte = bytes.get(seq as usize).copied().flatten().unwrap_or(0);
        let c = Command::decode(byte, NibbleOrder::LeftRight);
        let speeds = Speeds {
            left: c.left.get(),
            right: c.right.get(),
        };
        last = Some((pair.timestamp(), speeds));
        if seq < frame {
            continue;
        }
        let mut pic =
            sio::RgbImage::from_gray(&stereo::GrayImage::from_vec(320, 240, l.data().to_vec())?);
        let step = detector.params().step;
        for y in (0..240).step_by(step) {
            for x in (0..320).step_by(step) {
                let colour = match detector.looks_like_floor(x, y) {
                    Some(true) => [40u8, 220, 40],
                    Some(false) => [230, 40, 40],
                    None => continue,
                };
                // The sample's 4x4 block, half the colour and half the image.
                for yy in y..(y + step).min(240) {
                    for xx in x..(x + step).min(320) {
                        let i = (yy * 320 + xx) * 3;
                        for (c, v) in pic.data[i..i + 3].iter_mut().zip(colour) {
                            *c = ((u16::from(*c) + u16::from(v)) / 2) as u8;
                        }
                    }
                }
            }
        }
        for (ci, end) in detector.ends().iter().enumerate() {
            if let FloorEnd::At(z) = end {
                let y = (geometry.cy + geometry.focal_px * geometry.height_m / z).round() as usize;
                for yy in y.saturating_sub(1)..(y + 2).min(240) {
                    for xx in ci * step..(ci * step + step).min(320) {
                        let i = (yy * 320 + xx) * 3;
                        pic.data[i..i + 3].copy_from_slice(&[250, 230, 0]);
                    }
                }
            }
        }
        sio::write_png_rgb(std::path::Path::new(out), &pic)?;
        println!(
            "frame {seq}: {} columns end, learned {}",
            detector
                .ends()
                .iter()
                .filter(|e| matches!(e, FloorEnd::At(_)))
                .count(),
            detector.learned()
        );
        return Ok(());
    }
    Err(format!("the recording has no frame {frame}").into())
}
