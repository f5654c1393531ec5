//! Matching a frame allocates nothing once the matcher is built: a counting global allocator
//! watches `Matcher::compute` for every cost and mode.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use stereo::synthetic::{Layer, Scene};
use stereo::{Cost, DisparityMap, DisparityRange, MatchParams, Matcher, Mode, Window};

struct Counting;

static ALLOCS: AtomicUsize = AtomicUsize::new(0);

// SAFETY: forwards to the system allocator unchanged; only counts calls.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::SeqCst);
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: `ptr` came from `System.alloc` with this layout.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new: usize) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::SeqCst);
        // SAFETY: same contract as the caller's.
        unsafe { System.realloc(ptr, layout, new) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn compute_allocates_nothing() {
    let p = Scene {
        width: 120,
        height: 80,
        background: 2,
        layers: vec![Layer {
            x0: 30,
            y0: 20,
            x1: 90,
            y1: 60,
            disparity: 9,
        }],
        seed: 1,
    }
    .render();
    for cost in [Cost::Sad, Cost::Ssd] {
        for mode in [Mode::Dense, Mode::Grid] {
            let params = MatchParams {
                cost,
                mode,
                window: Window::new(7).unwrap(),
                range: DisparityRange::new(0, 16).unwrap(),
                ..Default::default()
            };
            let mut m = Matcher::new(params, 120, 80).unwrap();
            let mut out = DisparityMap::new(120, 80);
            let (l, r) = (p.left.view(), p.right.view());
            let before = ALLOCS.load(Ordering::SeqCst);
            for _ in 0..3 {
                m.compute(&l, &r, &mut out).unwrap();
            }
            let after = ALLOCS.load(Ordering::SeqCst);
            assert_eq!(after - before, 0, "{cost:?} {mode:?} allocated");
        }
    }
}
