//! Renders a 60 s run (900 stereo pairs at 15 fps) of a bundled world with the robot
//! turning slowly and reports the time per pair:
//!
//! ```text
//! cargo run --release -p sim --example bench -- [WORLD] [OUT_DIR]
//! ```
//!
//! With OUT_DIR, also writes the first frame's left/right images (PGM) there.

use std::time::Instant;

use sim::{SimConfig, Simulation};

fn main() {
    let mut args = std::env::args().skip(1);
    let name = args.next().unwrap_or_else(|| "room".to_string());
    let out = args.next();
    let world = sim::worlds::load(&name)
        .expect("no such world")
        .expect("bundled world parses");
    let mut s = Simulation::new(&world, SimConfig::default()).expect("valid");
    // Slow turn to the left: left 1, right 2.
    s.apply_byte(
        motor::Command::new(1, 2)
            .unwrap()
            .encode(motor::NibbleOrder::LeftRight),
    );
    let t = Instant::now();
    let mut n = 0;
    while let Some(f) = s.step() {
        if n == 0
            && let Some(dir) = &out
        {
            {
                let w = |p: &str, img: &camera::GrayFrame| {
                    let mut b = format!("P5\n{} {}\n255\n", img.width(), img.height()).into_bytes();
                    b.extend_from_slice(img.data());
                    std::fs::write(format!("{dir}/{name}-{p}.pgm"), b).unwrap();
                };
                w("left", &f.left);
                w("right", &f.right);
                let mut b = format!("P5\n{} {}\n255\n", f.truth.width, f.truth.height).into_bytes();
                b.extend(
                    f.truth
                        .data
                        .iter()
                        .map(|d| (d * 4.0).clamp(0.0, 255.0) as u8),
                );
                std::fs::write(format!("{dir}/{name}-gt.pgm"), b).unwrap();
            }
        }
        n += 1;
    }
    let el = t.elapsed();
    let sum = s.summary();
    if let Some(dir) = &out {
        let rgb = sim::plot::render(
            &world,
            &[("slow turn", &sum), ("second run", &sum)],
            480,
            400,
        )
        .unwrap();
        let mut b = b"P6\n480 400\n255\n".to_vec();
        b.extend_from_slice(&rgb);
        std::fs::write(format!("{dir}/{name}-map.ppm"), b).unwrap();
    }
    println!(
        "{name}: {n} pairs in {:.2} s = {:.2} ms per stereo pair; distance {:.2} m, collisions {}, min clearance {:.3} m",
        el.as_secs_f64(),
        el.as_secs_f64() * 1000.0 / n as f64,
        sum.distance_m,
        sum.collisions,
        sum.min_clearance_m
    );
}
