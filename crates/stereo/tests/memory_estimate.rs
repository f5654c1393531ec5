//! `Matcher::memory_estimate` against what the matcher really allocates: a counting global
//! allocator tracks the live bytes of the measuring thread while a matcher is built, given its
//! threads and run once, and the peak must be within the estimate, which must not be loose by
//! more than a small margin (so a plan refused over budget really would have needed it).

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use proptest::prelude::*;
use stereo::sgm::{Paths, SgmParams};
use stereo::{
    CensusWindow, Cost, DisparityMap, DisparityRange, MatchParams, Matcher, Mode, PostParams,
    Prefilter, SegmentParams, Speckle, Subpixel, Window,
};

mod common;

struct Counting;

thread_local! {
    static ON: Cell<bool> = const { Cell::new(false) };
    static LIVE: Cell<i64> = const { Cell::new(0) };
    static PEAK: Cell<i64> = const { Cell::new(0) };
}

fn track(delta: i64) {
    // `try_with`: the allocator also runs while thread-locals are torn down.
    let _ = ON.try_with(|on| {
        if on.get() {
            LIVE.with(|l| {
                let v = l.get() + delta;
                l.set(v);
                PEAK.with(|p| p.set(p.get().max(v)));
            });
        }
    });
}

// SAFETY: forwards to the system allocator unchanged; only counts bytes.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        track(layout.size() as i64);
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        track(layout.size() as i64);
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        track(-(layout.size() as i64));
        // SAFETY: `ptr` came from `System.alloc` with this layout.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new: usize) -> *mut u8 {
        track(new as i64 - layout.size() as i64);
        // SAFETY: same contract as the caller's.
        unsafe { System.realloc(ptr, layout, new) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// The peak live bytes of building, threading and running one matcher on this thread.
fn measured_peak(p: MatchParams, w: usize, h: usize, threads: usize) -> i64 {
    let img: Vec<u8> = (0..w * h).map(|i| (i * 37 % 251) as u8).collect();
    let view = stereo::ImageView::new(&img, w, h, w).unwrap();
    LIVE.with(|l| l.set(0));
    PEAK.with(|l| l.set(0));
    ON.with(|o| o.set(true));
    let mut m = Matcher::new(p, w, h).unwrap().with_threads(threads);
    let mut out = DisparityMap::new(w, h);
    m.compute(&view, &view, &mut out).unwrap();
    ON.with(|o| o.set(false));
    drop(m);
    PEAK.with(|p| p.get())
}

/// Bytes the estimate does not model: small vectors, the thread pool's bookkeeping.
const SLACK: i64 = 64 * 1024;

fn check(p: MatchParams, w: usize, h: usize, threads: usize) -> Result<(), TestCaseError> {
    let est = Matcher::memory_estimate(&p, w, h, threads).total() as i64;
    let peak = measured_peak(p, w, h, threads);
    prop_assert!(
        peak <= est + SLACK,
        "allocated {peak} bytes, estimated {est}: {p:?} {w}x{h}"
    );
    prop_assert!(
        est <= 2 * peak + SLACK,
        "estimated {est} bytes, allocated only {peak}: {p:?} {w}x{h}"
    );
    Ok(())
}

fn params() -> impl Strategy<Value = (MatchParams, usize, usize)> {
    (
        prop_oneof![Just(Mode::Dense), Just(Mode::Grid), Just(Mode::Sgm)],
        prop_oneof![
            Just(Cost::Sad),
            Just(Cost::Ssd),
            Just(Cost::Census),
            Just(Cost::Zncc)
        ],
        prop_oneof![Just((5, 5)), Just((9, 7))],
        (0usize..3).prop_map(|i| [1, 5, 9][i]),
        0u32..12,
        prop_oneof![Just(16u32), Just(32), Just(48)],
        any::<[bool; 6]>(),
        (64usize..200, 24usize..90),
    )
        .prop_map(|(mode, cost, (cw, ch), window, min, nd, flags, (w, h))| {
            let [xsobel, lr, speckle, texture, subpixel, segments] = flags;
            let local = mode != Mode::Grid;
            let p = MatchParams {
                mode,
                cost,
                census: CensusWindow::new(cw, ch).unwrap(),
                prefilter: if xsobel && cost != Cost::Census {
                    Prefilter::XSobel
                } else {
                    Prefilter::None
                },
                window: Window::new(window).unwrap(),
                range: DisparityRange::new(min, min + nd).unwrap(),
                post: PostParams {
                    texture_threshold: if texture { 2.0 } else { 0.0 },
                    subpixel: if subpixel {
                        Subpixel::Parabola
                    } else {
                        Subpixel::None
                    },
                    lr_check: (lr && local).then_some(1),
                    speckle: (speckle && local).then_some(Speckle {
                        max_size: 50,
                        max_diff: 1.0,
                    }),
                    segments: segments.then(SegmentParams::default),
                    ..Default::default()
                },
                sgm: SgmParams {
                    p1: 6,
                    p2: 60,
                    paths: Paths::Eight,
                },
            };
            (p, w, h)
        })
        .prop_filter("valid for its size", |(p, w, h)| {
            p.validate_for(*w, *h).is_ok()
        })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(
        common::cases(64)
    ))]

    #[test]
    fn the_estimate_bounds_what_is_allocated((p, w, h) in params(), threads in 1usize..6) {
        check(p, w, h, threads)?;
    }
}

#[test]
fn qvga_presets_are_estimated_closely() {
    let census = MatchParams {
        cost: Cost::Census,
        census: CensusWindow::new(5, 5).unwrap(),
        ..Default::default()
    };
    let sgm = MatchParams {
        mode: Mode::Sgm,
        window: Window::new(1).unwrap(),
        ..census
    };
    let steer = MatchParams {
        post: PostParams {
            texture_threshold: 2.0,
            lr_check: Some(1),
            segments: Some(SegmentParams::default()),
            ..Default::default()
        },
        ..census
    };
    for p in [MatchParams::default(), census, sgm, steer] {
        check(p, 320, 240, 1).unwrap();
    }
    // SGM at QVGA, 64 disparities: the README's 9.8 MB of volume and aggregate, and more.
    let e = Matcher::memory_estimate(&sgm, 320, 240, 1);
    assert_eq!(e.largest().1, 320 * 240 * 64 * 3);
}

#[test]
fn absurd_sizes_saturate_instead_of_overflowing() {
    let p = MatchParams {
        mode: Mode::Sgm,
        range: DisparityRange::new(0, u32::MAX).unwrap(),
        ..Default::default()
    };
    let e = Matcher::memory_estimate(&p, usize::MAX, usize::MAX, 256);
    assert_eq!(e.total(), u64::MAX);
    // 16000x16000 with SGM and 64 disparities: about 49 GB, named by its largest part.
    let p = MatchParams {
        mode: Mode::Sgm,
        ..Default::default()
    };
    let e = Matcher::memory_estimate(&p, 16000, 16000, 1);
    assert!(e.total() > 49_000_000_000, "{e:?}");
    assert!(e.largest().0.contains("SGM cost volume"), "{e:?}");
}
