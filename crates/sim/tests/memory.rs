//! `Simulation::memory_estimate` against what a run really allocates, counted by this test
//! binary's allocator (one test only, so that nothing else allocates meanwhile).

mod common;

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Duration;

use camera::FrameSource;
use common::*;
use motor::MotorSink;
use sim::{SimConfig, Simulation};

struct Counting;

static LIVE: AtomicUsize = AtomicUsize::new(0);
static PEAK: AtomicUsize = AtomicUsize::new(0);

// SAFETY: every call is passed to the system allocator unchanged; the counters only watch.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        // SAFETY: the caller upholds `alloc`'s contract, which is `System.alloc`'s.
        let p = unsafe { System.alloc(layout) };
        if !p.is_null() {
            let live = LIVE.fetch_add(layout.size(), Ordering::Relaxed) + layout.size();
            PEAK.fetch_max(live, Ordering::Relaxed);
        }
        p
    }

    unsafe fn dealloc(&self, p: *mut u8, layout: Layout) {
        // SAFETY: as for `alloc`.
        unsafe { System.dealloc(p, layout) };
        LIVE.fetch_sub(layout.size(), Ordering::Relaxed);
    }
}

#[global_allocator]
static ALLOCATOR: Counting = Counting;

/// Runs `config` in `world` through the frame source and motor sink, as the binary does,
/// and returns the peak heap use above what was live before (the world excluded).
fn peak_of_run(world: &sim::World, config: SimConfig) -> usize {
    let before = LIVE.load(Ordering::Relaxed);
    PEAK.store(before, Ordering::Relaxed);
    let (mut source, mut motor, handle) = sim::connect(Simulation::new(world, config).unwrap());
    let mut k = 0;
    while let Some(pair) = source.next_pair(Duration::ZERO).unwrap() {
        drop(pair);
        motor
            .send(if k % 40 < 30 { byte(7, 7) } else { byte(-6, 6) })
            .unwrap();
        k += 1;
    }
    let summary = handle.summary();
    assert_eq!(summary.frames, k);
    PEAK.load(Ordering::Relaxed) - before
}

#[test]
fn the_estimate_bounds_what_a_run_allocates() {
    let office = sim::worlds::load("office").unwrap().unwrap();
    let config = SimConfig {
        seconds: 4.0,
        ..SimConfig::default()
    };
    let estimate = Simulation::memory_estimate(&office, &config).unwrap() as usize;
    let peak = peak_of_run(&office, config);
    assert!(
        peak <= estimate && estimate < 2 * peak,
        "peak {peak}, estimate {estimate}"
    );
    // Many objects, a large camera, a long run.
    let field = (0..3000)
        .map(|k| {
            (
                1 + (k % 3) as u8,
                1.5 + (k % 60) as f64,
                (k / 60) as f64 - 25.0,
                0.3,
                0.4,
                0.1,
                0.8,
            )
        })
        .collect::<Vec<_>>();
    let field = random_world(&field);
    let config = SimConfig {
        seconds: 2.0,
        fps: 30.0,
        camera: sim::CameraRig {
            width: 640,
            height: 480,
            ..Default::default()
        },
        ..SimConfig::default()
    };
    let estimate = Simulation::memory_estimate(&field, &config).unwrap() as usize;
    let peak = peak_of_run(&field, config);
    assert!(
        peak <= estimate && estimate < 2 * peak,
        "peak {peak}, estimate {estimate}"
    );
    // The plan a budget is for: a day at 1000 fps is refused before anything is allocated
    // (its path alone is 86.4 million poses).
    let day = SimConfig {
        seconds: 86_400.0,
        fps: 1000.0,
        ..SimConfig::default()
    };
    let estimate = Simulation::memory_estimate(&office, &day).unwrap();
    assert!(estimate > 2 * 86_400_000 * 24, "{estimate}");
    let bad = SimConfig {
        fps: f64::NAN,
        ..SimConfig::default()
    };
    assert!(Simulation::memory_estimate(&office, &bad).is_err());
}
