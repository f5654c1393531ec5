//! Matching a frame allocates nothing once the matcher is built: a counting global allocator
//! watches `Matcher::compute` for every cost and mode. Only allocations on the measuring
//! thread count, so the test harness's own threads cannot disturb it.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use stereo::synthetic::{Layer, Scene};
use stereo::{
    Cost, DisparityMap, DisparityRange, MatchParams, Matcher, Mode, PostParams, SegmentParams,
    Speckle, Subpixel, Window,
};

struct Counting;

static ALLOCS: AtomicUsize = AtomicUsize::new(0);

thread_local! {
    static COUNTING: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

fn count() {
    if COUNTING.with(|c| c.get()) {
        ALLOCS.fetch_add(1, Ordering::SeqCst);
    }
}

// SAFETY: forwards to the system allocator unchanged; only counts calls.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: `ptr` came from `System.alloc` with this layout.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new: usize) -> *mut u8 {
        count();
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
    // Window 7 with 16 disparities and every stage, window 1 with 64 (SGM's one-pixel cost
    // rows and its narrow kernels), window 9 with 64 and no stages after the winner (the
    // fused dense kernels).
    let shapes = [(7, 16, true), (1, 64, true), (9, 64, false)];
    for ((cost, mode), (win, nd, stages)) in [Cost::Sad, Cost::Ssd, Cost::Census, Cost::Zncc]
        .into_iter()
        .flat_map(|c| [Mode::Dense, Mode::Grid, Mode::Sgm].map(|m| (c, m)))
        .flat_map(|cm| shapes.map(|s| (cm, s)))
    {
        let local = mode != Mode::Grid;
        let post = if !stages {
            PostParams::default()
        } else {
            PostParams {
                texture_threshold: 2.0,
                widen: if mode == Mode::Dense { 3 } else { 0 },
                uniqueness: 10,
                subpixel: Subpixel::Parabola,
                lr_check: local.then_some(1),
                speckle: local.then_some(Speckle {
                    max_size: 20,
                    max_diff: 1.0,
                }),
                segments: Some(SegmentParams::default()),
                fill_holes: true,
            }
        };
        let params = MatchParams {
            cost,
            mode,
            window: Window::new(win).unwrap(),
            range: DisparityRange::new(0, nd).unwrap(),
            post,
            ..Default::default()
        };
        let mut m = Matcher::new(params, 120, 80).unwrap();
        let mut out = DisparityMap::new(120, 80);
        let (l, r) = (p.left.view(), p.right.view());
        let before = ALLOCS.load(Ordering::SeqCst);
        COUNTING.with(|c| c.set(true));
        for _ in 0..3 {
            m.compute(&l, &r, &mut out).unwrap();
        }
        COUNTING.with(|c| c.set(false));
        let after = ALLOCS.load(Ordering::SeqCst);
        assert_eq!(
            after - before,
            0,
            "{cost:?} {mode:?} {win} {nd} {stages} allocated"
        );
    }
}
