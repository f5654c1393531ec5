//! A world TOML: parsed and validated, then a small simulation: the first frame at the
//! start pose and one more after a step forward.
//!
//! Seeds: `crates/sim/worlds/*.toml`.
#![no_main]

use libfuzzer_sys::fuzz_target;
use sim::{CameraRig, SimConfig, Simulation, World};

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let world = match World::parse("fuzz.toml", text) {
        Ok(w) => w,
        Err(e) => {
            assert!(!e.to_string().contains('\n'), "{e}");
            return;
        }
    };
    // The bundled rig's geometry at a tenth of its pixels keeps an input well under 100 ms.
    let config = SimConfig {
        seconds: 1.0,
        camera: CameraRig {
            width: 32,
            height: 24,
            ..CameraRig::default()
        },
        ..SimConfig::default()
    };
    let mut sim = match Simulation::new(&world, config) {
        Ok(s) => s,
        Err(e) => {
            assert!(!e.to_string().contains('\n'), "{e}");
            return;
        }
    };
    let first = sim.step().expect("a one-second run has frames");
    assert_eq!(first.truth.data.len(), 32 * 24);
    sim.apply_byte(0x77);
    let second = sim.step().expect("a one-second run has two frames");
    assert_eq!((second.left.width(), second.left.height()), (32, 24));
    let summary = sim.summary();
    assert_eq!(summary.frames, 2);
});
