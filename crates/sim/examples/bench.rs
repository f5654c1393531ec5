//! Renders a 60 s run (900 stereo pairs at 15 fps) of a bundled world with the robot
//! turning slowly and reports the time per pair, then the time per pair of the renderer's
//! naive reference (every object tested on every ray, as the renderer did before it had a
//! grid) over the first three poses:
//!
//! ```text
//! cargo run --release -p sim --example bench -- [WORLD | boxes:N] [OUT_DIR]
//! ```
//!
//! `boxes:N` is a field of N boxes, one per square metre on a jittered lattice, 0.05 to
//! 1.05 m tall, around a clear start. With OUT_DIR, also writes the first frame's
//! left/right images (PGM) there.

use std::time::Instant;

use sim::rng::SplitMix64;
use sim::{Renderer, SimConfig, Simulation, World};

/// `n` boxes, one per square metre, around a clear 3 x 3 m square at the origin.
fn boxes(n: usize) -> World {
    let mut g = SplitMix64::new(7);
    let side = ((n + 9) as f64).sqrt().ceil() as i64;
    let mut text = format!("description = \"{n} boxes\"\n");
    let mut placed = 0;
    'fill: for i in -side / 2..=side / 2 {
        for j in -side / 2..=side / 2 {
            if placed == n {
                break 'fill;
            }
            if i.abs() <= 1 && j.abs() <= 1 {
                continue;
            }
            let x = i as f64 + 0.5 * g.next_f64() - 0.25;
            let y = j as f64 + 0.5 * g.next_f64() - 0.25;
            text += &format!(
                "[[box]]\ncenter = [{x:.4}, {y:.4}]\nsize = [{:.3}, {:.3}]\nrotation_deg = {:.1}\nheight = {:.3}\n",
                0.1 + 0.3 * g.next_f64(),
                0.1 + 0.3 * g.next_f64(),
                360.0 * g.next_f64(),
                0.05 + g.next_f64()
            );
            placed += 1;
        }
    }
    World::parse(&format!("boxes:{n}"), &text).expect("a valid field")
}

fn main() {
    let mut args = std::env::args().skip(1);
    let name = args.next().unwrap_or_else(|| "room".to_string());
    let out = args.next();
    let world = match name.strip_prefix("boxes:") {
        Some(n) => boxes(n.parse().expect("boxes:N takes a count")),
        None => sim::worlds::load(&name)
            .expect("no such world")
            .expect("bundled world parses"),
    };
    let config = SimConfig::default();
    let mut s = Simulation::new(&world, config).expect("valid");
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
    // Rendering only, on the run's first poses: the grid, then the reference.
    let mut r = Renderer::new(&world, config.camera).expect("valid");
    let poses = &sum.path[..sum.path.len().min(3)];
    let mut time = |reference: bool| {
        let t = Instant::now();
        for (k, pose) in poses.iter().enumerate() {
            if reference {
                r.render_reference(pose, k as u64);
            } else {
                r.render(pose, k as u64);
            }
        }
        t.elapsed().as_secs_f64() * 1000.0 / poses.len() as f64
    };
    let (grid, reference) = (time(false), time(true));
    println!(
        "{name}: first {} poses, rendering only: {grid:.2} ms per stereo pair; the reference (every object on every ray) {reference:.2} ms",
        poses.len()
    );
}
