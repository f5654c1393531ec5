//! The fast matchers must equal the naive references bit for bit, on random images of odd
//! sizes, with padded strides, for every cost, mode and post-processing step.

use proptest::prelude::*;
use stereo::sgm::{Paths, SgmParams};
use stereo::{
    CensusWindow, Cost, DisparityMap, DisparityRange, ImageView, MatchParams, Matcher, Mode,
    PostParams, Prefilter, SegmentParams, Speckle, Subpixel, Window, reference,
};

mod common;

#[derive(Debug, Clone)]
struct Case {
    width: usize,
    height: usize,
    left_pad: usize,
    right_pad: usize,
    left: Vec<u8>,
    right: Vec<u8>,
    params: MatchParams,
}

fn cost() -> impl Strategy<Value = (Cost, Prefilter, CensusWindow)> {
    (
        prop_oneof![
            Just(Cost::Sad),
            Just(Cost::Ssd),
            Just(Cost::Census),
            Just(Cost::Zncc)
        ],
        any::<bool>(),
        prop_oneof![Just((3, 3)), Just((5, 3)), Just((5, 5)), Just((9, 7))],
    )
        .prop_map(|(c, sobel, (cw, ch))| {
            let pre = if sobel && c != Cost::Census {
                Prefilter::XSobel
            } else {
                Prefilter::None
            };
            (c, pre, CensusWindow::new(cw, ch).unwrap())
        })
}

fn post() -> impl Strategy<Value = PostParams> {
    (
        prop_oneof![Just(0.0f32), 1.0f32..40.0],
        prop_oneof![Just(0u32), 2u32..4],
        prop_oneof![Just(0u32), Just(10), Just(40)],
        prop_oneof![
            Just(Subpixel::None),
            Just(Subpixel::Parabola),
            Just(Subpixel::Equiangular)
        ],
        prop_oneof![Just(None), (0u32..2).prop_map(Some)],
        prop_oneof![
            Just(None),
            (0usize..20, 0.0f32..2.0).prop_map(|(s, d)| Some(Speckle {
                max_size: s,
                max_diff: d
            }))
        ],
        any::<bool>(),
        prop_oneof![Just(None), segments().prop_map(Some)],
    )
        .prop_map(
            |(t, widen, u, subpixel, lr, speckle, fill, segments)| PostParams {
                texture_threshold: t,
                widen: if t > 0.0 { widen } else { 0 },
                uniqueness: u,
                subpixel,
                lr_check: lr,
                speckle,
                segments,
                fill_holes: fill,
            },
        )
}

/// Segment stages loose enough to fill something on these small images.
fn segments() -> impl Strategy<Value = SegmentParams> {
    (
        0u32..400,
        1u32..6,
        0u32..3,
        3u32..8,
        0.3f32..1.0,
        0.5f32..2.0,
    )
        .prop_map(
            |(k, min_size, reach, min_inliers, min_share, tolerance)| SegmentParams {
                k,
                min_size,
                reach,
                min_inliers,
                min_share,
                tolerance,
                ..Default::default()
            },
        )
}

fn case() -> impl Strategy<Value = Case> {
    (
        prop_oneof![Just(1u32), Just(3), Just(5), Just(7)],
        cost(),
        prop_oneof![Just(Mode::Dense), Just(Mode::Grid), Just(Mode::Sgm)],
        post(),
        (1u16..20, 0u16..150, any::<bool>()),
        (0usize..4, 0usize..4, any::<bool>()),
    )
        .prop_flat_map(|(win, cost, mode, post, sgm, pads)| {
            let wmin = win as usize;
            (wmin..33, wmin..19, Just((win, cost, mode, post, sgm, pads)))
        })
        .prop_flat_map(
            |(width, height, (win, cost, mode, post, sgm, (lp, rp, smooth)))| {
                // Low-contrast images make ties likely, which exercises the tie rule.
                let px = if smooth { 0u8..=3 } else { 0u8..=255 };
                (
                    proptest::collection::vec(px.clone(), (width + lp) * height),
                    proptest::collection::vec(px, (width + rp) * height),
                    0u32..5,
                    1u32..=(width.min(12) as u32),
                    Just((width, height, win, cost, mode, post, sgm, lp, rp)),
                )
            },
        )
        .prop_filter_map(
            "parameters must be valid",
            |(
                left,
                right,
                dmin,
                nd,
                (
                    width,
                    height,
                    win,
                    (cost, prefilter, census),
                    mode,
                    post,
                    (p1, extra, eight),
                    lp,
                    rp,
                ),
            )| {
                let params = MatchParams {
                    cost,
                    census,
                    prefilter,
                    mode,
                    window: Window::new(win).ok()?,
                    range: DisparityRange::new(dmin, dmin + nd).ok()?,
                    sgm: SgmParams {
                        p1,
                        p2: p1 + extra,
                        paths: if eight { Paths::Eight } else { Paths::Four },
                    },
                    post,
                };
                params.validate_for(width, height).ok()?;
                Some(Case {
                    width,
                    height,
                    left_pad: lp,
                    right_pad: rp,
                    left,
                    right,
                    params,
                })
            },
        )
}

fn bits(m: &DisparityMap) -> Vec<u32> {
    m.as_slice().iter().map(|d| d.to_bits()).collect()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(common::cases(600)))]

    #[test]
    fn fast_equals_reference(c in case()) {
        let l = ImageView::new(&c.left, c.width, c.height, c.width + c.left_pad).unwrap();
        let r = ImageView::new(&c.right, c.width, c.height, c.width + c.right_pad).unwrap();
        let mut m = Matcher::new(c.params, c.width, c.height).unwrap();
        let mut out = DisparityMap::new(c.width, c.height);
        m.compute(&l, &r, &mut out).unwrap();
        let (want, confidence) = reference::compute_with_confidence(&c.params, &l, &r).unwrap();
        prop_assert_eq!(bits(&out), bits(&want));
        prop_assert_eq!(m.confidence(), &confidence[..]);
        if c.params.mode == Mode::Grid {
            let (blocks, _) = reference::grid(&c.params, &l, &r).unwrap();
            prop_assert_eq!(bits(m.block_map().unwrap()), bits(&blocks));
        } else {
            prop_assert!(m.block_map().is_none());
        }
        // A second frame through the same scratch gives the same answer, and so do the
        // portable kernels where the CPU has AVX2.
        m.compute(&l, &r, &mut out).unwrap();
        prop_assert_eq!(bits(&out), bits(&want));
        m.use_portable_kernels();
        m.compute(&l, &r, &mut out).unwrap();
        prop_assert_eq!(bits(&out), bits(&want));
        // Any number of threads gives the same map.
        let mut threaded = Matcher::new(c.params, c.width, c.height).unwrap().with_threads(3);
        threaded.compute(&l, &r, &mut out).unwrap();
        prop_assert_eq!(bits(&out), bits(&want));
    }
}
