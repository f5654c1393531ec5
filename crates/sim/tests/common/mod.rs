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
