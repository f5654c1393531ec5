//! The kernels for whole vectors of disparities (16, 32, 48, 64: the AVX2 register kernels)
//! and for windows whose sums need `u32` lanes (17, 21) against the naive reference, bit for
//! bit, with the portable kernels and with threads. `fast_vs_reference` covers small images,
//! where the disparity count stays below 16.

use proptest::prelude::*;
use stereo::{
    CensusWindow, Cost, DisparityMap, DisparityRange, ImageView, MatchParams, Matcher, Mode,
    PostParams, Prefilter, Subpixel, Window, reference,
};

fn bits(m: &DisparityMap) -> Vec<u32> {
    m.as_slice().iter().map(|d| d.to_bits()).collect()
}

#[derive(Debug, Clone)]
struct Case {
    width: usize,
    height: usize,
    left: Vec<u8>,
    right: Vec<u8>,
    params: MatchParams,
}

fn case() -> impl Strategy<Value = Case> {
    (
        prop_oneof![
            Just((Cost::Sad, Prefilter::None, (5, 5))),
            Just((Cost::Sad, Prefilter::XSobel, (5, 5))),
            Just((Cost::Census, Prefilter::None, (5, 5))),
            Just((Cost::Census, Prefilter::None, (9, 7))),
            Just((Cost::Ssd, Prefilter::None, (5, 5))),
        ],
        prop_oneof![Just(Mode::Dense), Just(Mode::Grid)],
        prop_oneof![Just(1u32), Just(3), Just(9), Just(17), Just(21)],
        prop_oneof![Just(16u32), Just(32), Just(48), Just(64), Just(20)],
        prop_oneof![Just(0u32), Just(5)],
        (
            prop_oneof![Just(0u32), Just(10)],
            prop_oneof![Just(Subpixel::None), Just(Subpixel::Parabola)],
            any::<bool>(),
            any::<bool>(),
        ),
    )
        .prop_flat_map(|(cost, mode, win, nd, dmin, post)| {
            // Large windows only for SAD and SSD, with fewer disparities: the reference is slow.
            let big = win > 9;
            let nd = if big || cost.0 == Cost::Census {
                nd.min(32)
            } else {
                nd
            };
            let (w, h) = if big {
                (nd as usize + 24, 22)
            } else {
                (nd as usize + 12, 14)
            };
            (
                proptest::collection::vec(0u8..=255, w * h),
                proptest::collection::vec(0u8..=255, w * h),
                any::<bool>(),
                Just((w, h, cost, mode, win, nd, dmin, post)),
            )
        })
        .prop_filter_map(
            "valid parameters",
            |(mut left, mut right, smooth, (w, h, cost, mode, win, nd, dmin, post))| {
                if smooth {
                    // Low contrast: ties everywhere, which exercises the tie rule.
                    left.iter_mut().for_each(|v| *v &= 3);
                    right.iter_mut().for_each(|v| *v &= 3);
                }
                let (uniqueness, subpixel, smooth_post, lr) = post;
                let params = MatchParams {
                    cost: cost.0,
                    prefilter: cost.1,
                    census: CensusWindow::new(cost.2.0, cost.2.1).ok()?,
                    mode,
                    window: Window::new(win).ok()?,
                    range: DisparityRange::new(dmin, dmin + nd).ok()?,
                    post: PostParams {
                        uniqueness,
                        subpixel,
                        fill_holes: smooth_post,
                        lr_check: (lr && mode == Mode::Dense).then_some(1),
                        ..Default::default()
                    },
                    ..Default::default()
                };
                params.validate_for(w, h).ok()?;
                Some(Case {
                    width: w,
                    height: h,
                    left,
                    right,
                    params,
                })
            },
        )
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    #[test]
    fn vector_kernels_equal_reference(c in case()) {
        let l = ImageView::new(&c.left, c.width, c.height, c.width).unwrap();
        let r = ImageView::new(&c.right, c.width, c.height, c.width).unwrap();
        let want = reference::compute(&c.params, &l, &r).unwrap();
        let mut out = DisparityMap::new(c.width, c.height);
        let mut m = Matcher::new(c.params, c.width, c.height).unwrap();
        m.compute(&l, &r, &mut out).unwrap();
        prop_assert_eq!(bits(&out), bits(&want));
        m.use_portable_kernels();
        m.compute(&l, &r, &mut out).unwrap();
        prop_assert_eq!(bits(&out), bits(&want));
        if c.params.mode == Mode::Dense {
            let mut t = Matcher::new(c.params, c.width, c.height).unwrap().with_threads(3);
            t.compute(&l, &r, &mut out).unwrap();
            prop_assert_eq!(bits(&out), bits(&want));
        }
    }
}
