#![allow(dead_code)]

use sim::{SimConfig, Simulation, World};

/// A single fronto-parallel noise wall whose face is `depth` metres in front of the
/// cameras (robot at the origin heading +x), plus `extra` TOML.
pub fn wall_world(depth: f64, extra: &str) -> World {
    let rig = sim::CameraRig::default();
    let face = rig.forward_m + depth;
    let text = format!(
        r#"
description = "test wall"
{extra}
[floor]
kind = "noise"
scale = 0.05

[[wall]]
from = [{x}, -20]
to = [{x}, 20]
thickness = 0.2
height = 3
texture = {{ kind = "noise", scale = 0.05, contrast = 0.7 }}
"#,
        x = face + 0.1
    );
    World::parse("test-wall.toml", &text).unwrap()
}

pub fn empty_world(extra: &str) -> World {
    World::parse("empty.toml", &format!("description = \"empty\"\n{extra}")).unwrap()
}

pub fn sim(world: &World, seconds: f64) -> Simulation {
    Simulation::new(
        world,
        SimConfig {
            seconds,
            ..SimConfig::default()
        },
    )
    .unwrap()
}

pub fn byte(l: i32, r: i32) -> u8 {
    motor::Command::new(l, r)
        .unwrap()
        .encode(motor::NibbleOrder::LeftRight)
}

/// One object of a random world: `(kind, x, y, a, b, angle, height)`, the last four in
/// `0..1`, scaled by [`random_world`].
pub type RawObject = (u8, f64, f64, f64, f64, f64, f64);

/// Random objects for [`random_world`]: anywhere in a `span`-metre square around the
/// origin, up to `n` of them.
pub fn objects(span: f64, n: usize) -> impl proptest::strategy::Strategy<Value = Vec<RawObject>> {
    proptest::collection::vec(
        (
            0u8..5,
            -span..span,
            -span..span,
            0.0..1.0f64,
            0.0..1.0f64,
            0.0..1.0f64,
            0.0..1.0f64,
        ),
        0..n,
    )
}

/// A world of walls, boxes and cylinders, some lower than the cameras, some on a 0.25 m
/// lattice (faces that coincide: ties), some in exact duplicate.
pub fn random_world(objects: &[RawObject]) -> World {
    let mut text = String::from("description = \"random\"\n[start]\nx = 0\ny = 0\n");
    for &(kind, x, y, a, b, angle, height) in objects {
        // Lower than the 0.10 m cameras about a third of the time.
        let height = if height < 0.35 {
            0.005 + 0.3 * height
        } else {
            3.0 * height
        };
        match kind {
            0 => {
                text += &format!(
                    "[[wall]]\nfrom = [{x}, {y}]\nto = [{}, {}]\nthickness = {}\nheight = {height}\n",
                    x + 8.0 * a - 4.0 + 1e-3,
                    y + 8.0 * b - 4.0,
                    0.01 + 0.3 * angle
                )
            }
            1 => {
                text += &format!(
                    "[[box]]\ncenter = [{x}, {y}]\nsize = [{}, {}]\nrotation_deg = {}\nheight = {height}\n",
                    0.02 + 2.0 * a,
                    0.02 + 2.0 * b,
                    360.0 * angle
                )
            }
            2 => {
                text += &format!(
                    "[[cylinder]]\ncenter = [{x}, {y}]\nradius = {}\nheight = {height}\n",
                    0.005 + 0.8 * a * a
                )
            }
            _ => {
                let (x, y) = ((x * 4.0).round() / 4.0, (y * 4.0).round() / 4.0);
                let side = 0.25 * (1.0 + (3.0 * a).floor());
                for k in [0.0, 0.0, 1.0] {
                    text += &format!(
                        "[[box]]\ncenter = [{}, {y}]\nsize = [{side}, {side}]\nheight = {height}\n",
                        x + k * side
                    );
                }
            }
        }
    }
    World::parse("random.toml", &text).unwrap()
}
