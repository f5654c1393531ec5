//! `Matcher::with_threads` against one thread, bit for bit: dense, grid and SGM (4 and 8
//! paths, the `u8` and the `u16` aggregation kernels, the one-pixel and the windowed cost
//! volume) and every preset of the command line (`src/method.rs`, included as
//! `examples/maps.rs` does), over random sizes, images and 1 to 5 threads, each on two
//! frames on the same scratch and with the portable kernels; the maps, the confidence and
//! (grid) the block map. The one-thread results are themselves held to the naive reference
//! by `fast_vs_reference` and `wide_kernels`.

use proptest::prelude::*;
use stereo::sgm::{Paths, SgmParams};
use stereo::synthetic::Scene;
use stereo::{
    CensusWindow, Cost, DisparityMap, DisparityRange, ImageView, MatchParams, Matcher, Mode,
    PostParams, Prefilter, Speckle, Subpixel, Window,
};

mod common;

#[path = "../../../src/method.rs"]
#[allow(dead_code)]
mod method;

use method::Preset;

const PRESETS: [Preset; 5] = [
    Preset::Fast,
    Preset::Balanced,
    Preset::Quality,
    Preset::Steer,
    Preset::Planes,
];

fn bits(m: &DisparityMap) -> Vec<u32> {
    m.as_slice().iter().map(|d| d.to_bits()).collect()
}

/// One frame's map, confidence and block map.
type Frame = (Vec<u32>, Vec<stereo::Confidence>, Option<Vec<u32>>);

fn frame(m: &mut Matcher, l: &ImageView, r: &ImageView) -> Frame {
    let (w, h) = m.size();
    let mut out = DisparityMap::new(w, h);
    m.compute(l, r, &mut out).unwrap();
    (bits(&out), m.confidence().to_vec(), m.block_map().map(bits))
}

/// `threads` threads give one thread's frame, twice on the same scratch and once more with
/// the portable kernels.
fn check(
    p: MatchParams,
    (w, h): (usize, usize),
    (left, right): (&[u8], &[u8]),
    threads: usize,
) -> Result<(), TestCaseError> {
    let l = ImageView::new(left, w, h, w).unwrap();
    let r = ImageView::new(right, w, h, w).unwrap();
    let want = frame(&mut Matcher::new(p, w, h).unwrap(), &l, &r);
    let mut m = Matcher::new(p, w, h).unwrap().with_threads(threads);
    prop_assert_eq!(m.threads(), threads);
    for _ in 0..2 {
        let got = frame(&mut m, &l, &r);
        prop_assert!(got == want, "{threads} threads differ: {p:?} {w}x{h}");
    }
    m.use_portable_kernels();
    let got = frame(&mut m, &l, &r);
    prop_assert!(
        got == want,
        "{threads} threads differ (portable): {p:?} {w}x{h}"
    );
    Ok(())
}

/// A pair of `w x h` images, the right one the left shifted by `shift` with some noise, so
/// that matches, the left-right check and the speckle filter have something to work on;
/// `smooth` cuts the contrast to 2 bits, so ties are everywhere.
fn pair() -> impl Strategy<Value = ((usize, usize), Vec<u8>, Vec<u8>)> {
    (24usize..110, 1usize..40, 0usize..12, any::<bool>()).prop_flat_map(|(w, h, shift, smooth)| {
        (
            proptest::collection::vec(any::<u8>(), (w + shift) * h),
            proptest::collection::vec(0u8..4, w * h),
        )
            .prop_map(move |(src, noise)| {
                let mask = if smooth { 3 } else { 255 };
                let left = (0..w * h)
                    .map(|i| src[(i / w) * (w + shift) + i % w + shift] & mask)
                    .collect();
                let right = (0..w * h)
                    .map(|i| src[(i / w) * (w + shift) + i % w].wrapping_add(noise[i]) & mask)
                    .collect();
                ((w, h), left, right)
            })
    })
}

fn costs() -> impl Strategy<Value = (Cost, Prefilter, CensusWindow)> {
    prop_oneof![
        Just((Cost::Sad, Prefilter::None, (5, 5))),
        Just((Cost::Sad, Prefilter::XSobel, (5, 5))),
        Just((Cost::Ssd, Prefilter::None, (5, 5))),
        Just((Cost::Zncc, Prefilter::None, (5, 5))),
        Just((Cost::Census, Prefilter::None, (5, 5))),
        Just((Cost::Census, Prefilter::None, (9, 7))),
    ]
    .prop_map(|(c, f, (cw, ch))| (c, f, CensusWindow::new(cw, ch).unwrap()))
}

fn post() -> impl Strategy<Value = PostParams> {
    (any::<[bool; 5]>(), prop_oneof![Just(0u32), Just(10)]).prop_map(|(f, uniqueness)| {
        let [lr, speckle, texture, subpixel, holes] = f;
        PostParams {
            uniqueness,
            texture_threshold: if texture { 2.0 } else { 0.0 },
            subpixel: if subpixel {
                Subpixel::Parabola
            } else {
                Subpixel::None
            },
            lr_check: lr.then_some(1),
            speckle: speckle.then_some(Speckle {
                max_size: 20,
                max_diff: 1.0,
            }),
            fill_holes: holes,
            ..Default::default()
        }
    })
}

/// The parameters of one mode, with random costs, windows, ranges and post-processing.
fn mode_params(mode: Mode) -> impl Strategy<Value = MatchParams> {
    (
        costs(),
        prop_oneof![Just(1u32), Just(3), Just(5), Just(9)],
        0u32..6,
        prop_oneof![Just(8u32), Just(16), Just(32), Just(40), Just(64)],
        post(),
        (
            prop_oneof![Just(Paths::Four), Just(Paths::Eight)],
            prop_oneof![Just(60u16), Just(200)],
        ),
    )
        .prop_map(
            move |((cost, prefilter, census), win, dmin, nd, post, (paths, p2))| {
                MatchParams {
                    mode,
                    cost,
                    prefilter,
                    census,
                    window: Window::new(win).unwrap(),
                    range: DisparityRange::new(dmin, dmin + nd).unwrap(),
                    post: PostParams {
                        // Grid mode has no left-right check.
                        lr_check: post.lr_check.filter(|_| mode != Mode::Grid),
                        ..post
                    },
                    sgm: SgmParams { p1: 6, p2, paths },
                }
            },
        )
}

/// A preset with a random disparity range that fits small images.
fn preset_params() -> impl Strategy<Value = MatchParams> {
    (
        (0..PRESETS.len()).prop_map(|i| PRESETS[i]),
        0u32..4,
        prop_oneof![Just(8u32), Just(16), Just(32), Just(64)],
    )
        .prop_map(|(preset, dmin, nd)| MatchParams {
            range: DisparityRange::new(dmin, dmin + nd).unwrap(),
            ..preset.params()
        })
}

fn sgm_with(paths: Paths) -> impl Strategy<Value = MatchParams> {
    mode_params(Mode::Sgm).prop_map(move |p| MatchParams {
        sgm: SgmParams { paths, ..p.sgm },
        ..p
    })
}

fn run(
    p: MatchParams,
    (size, left, right): ((usize, usize), Vec<u8>, Vec<u8>),
    threads: usize,
) -> Result<(), TestCaseError> {
    prop_assume!(p.validate_for(size.0, size.1).is_ok());
    check(p, size, (&left, &right), threads)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(common::cases(96)))]

    #[test]
    fn grid_is_the_same_on_any_threads(p in mode_params(Mode::Grid), img in pair(), t in 1usize..=5) {
        run(p, img, t)?;
    }

    #[test]
    fn sgm_4_paths_is_the_same_on_any_threads(p in sgm_with(Paths::Four), img in pair(), t in 1usize..=5) {
        run(p, img, t)?;
    }

    #[test]
    fn sgm_8_paths_is_the_same_on_any_threads(p in sgm_with(Paths::Eight), img in pair(), t in 1usize..=5) {
        run(p, img, t)?;
    }

    #[test]
    fn dense_is_the_same_on_any_threads(p in mode_params(Mode::Dense), img in pair(), t in 1usize..=5) {
        run(p, img, t)?;
    }

    #[test]
    fn presets_are_the_same_on_any_threads(p in preset_params(), img in pair(), t in 1usize..=5) {
        run(p, img, t)?;
    }
}

/// Every preset and mode on a rendered scene (120x60, a box in front of a wall), on 2, 3
/// and 4 threads, and a map not one disparity of which is invalid would be a poor test:
/// each must have valid pixels.
#[test]
fn presets_and_modes_on_a_scene() {
    let pair = Scene::drifting_box(3).render();
    let (w, h) = (pair.left.width(), pair.left.height());
    let range = DisparityRange::new(0, 32).unwrap();
    let mut all: Vec<MatchParams> = PRESETS
        .iter()
        .map(|p| MatchParams {
            range,
            ..p.params()
        })
        .collect();
    for (mode, paths) in [
        (Mode::Dense, Paths::Eight),
        (Mode::Grid, Paths::Eight),
        (Mode::Sgm, Paths::Four),
        (Mode::Sgm, Paths::Eight),
    ] {
        all.push(MatchParams {
            mode,
            range,
            cost: if mode == Mode::Sgm {
                Cost::Census
            } else {
                Cost::Sad
            },
            sgm: SgmParams {
                paths,
                ..SgmParams::default()
            },
            ..Default::default()
        });
    }
    let (l, r) = (pair.left.as_bytes(), pair.right.as_bytes());
    for p in all {
        let view = ImageView::new(l, w, h, w).unwrap();
        let mut out = DisparityMap::new(w, h);
        Matcher::new(p, w, h)
            .unwrap()
            .compute(&view, &ImageView::new(r, w, h, w).unwrap(), &mut out)
            .unwrap();
        assert!(
            out.as_slice().iter().any(|d| stereo::is_valid(*d)),
            "no valid pixel: {p:?}"
        );
        for t in [2, 3, 4] {
            check(p, (w, h), (l, r), t).unwrap();
        }
    }
}

/// More threads than rows (and than block rows): the extra threads get no strip.
#[test]
fn more_threads_than_rows() {
    let (w, h) = (64usize, 3usize);
    let img: Vec<u8> = (0..w * h).map(|i| (i * 37 % 251) as u8).collect();
    let shifted: Vec<u8> = (0..w * h)
        .map(|i| img[(i / w) * w + (i % w).saturating_sub(2)])
        .collect();
    for mode in [Mode::Dense, Mode::Grid, Mode::Sgm] {
        let p = MatchParams {
            mode,
            window: Window::new(3).unwrap(),
            range: DisparityRange::new(0, 16).unwrap(),
            ..Default::default()
        };
        check(p, (w, h), (&img, &shifted), 5).unwrap();
    }
}
