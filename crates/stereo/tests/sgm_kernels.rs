//! The matcher's SGM kernels for whole vectors of disparities against the naive reference,
//! bit for bit: the `u16` row kernels and the narrow `u8` ones (4 paths, `p2 <= 191`, one to
//! four vectors of 32 disparities), on both sides of their conditions, with and without a
//! window and with the portable kernels. `fast_vs_reference` covers small images, where the
//! disparity count stays below 16.

use proptest::prelude::*;
use stereo::sgm::{Paths, SgmParams};
use stereo::{
    CensusWindow, Cost, DisparityMap, DisparityRange, ImageView, MatchParams, Matcher, Mode,
    PostParams, Subpixel, Window, reference,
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
            Just((Cost::Census, (9, 7))),
            Just((Cost::Census, (5, 5))),
            Just((Cost::Sad, (5, 5)))
        ],
        prop_oneof![Just(1u32), Just(3)],
        // 32, 64, 96 and 128 run the narrow kernel with 1..4 vectors (up to 64 with the
        // winner found on the way, 64 the common case); 16, 48 and 160 the `u16` one.
        prop_oneof![
            1 => Just(16u32),
            2 => Just(32),
            1 => Just(48),
            4 => Just(64),
            1 => Just(96),
            2 => Just(128),
            1 => Just(160)
        ],
        prop_oneof![Just(0u32), Just(5)],
        prop_oneof![3 => Just(Paths::Four), 1 => Just(Paths::Eight)],
        // Penalties on both sides of the narrow kernel's `p2 <= 191`, and at it.
        (
            1u16..40,
            prop_oneof![0u16..20, 100u16..140, Just(191), 192u16..300],
        ),
        (any::<bool>(), any::<bool>()),
    )
        .prop_flat_map(|(cost, win, nd, dmin, paths, (p1, extra), post)| {
            let (w, h) = (nd as usize + dmin as usize + 10, 9);
            (
                proptest::collection::vec(0u8..=255, w * h),
                proptest::collection::vec(0u8..=255, w * h),
                any::<bool>(),
                Just((w, h, cost, win, nd, dmin, paths, (p1, extra), post)),
            )
        })
        .prop_filter_map(
            "valid parameters",
            |(
                mut left,
                mut right,
                smooth,
                (w, h, cost, win, nd, dmin, paths, (p1, extra), post),
            )| {
                if smooth {
                    // Low contrast: ties everywhere, which exercises the tie rule.
                    left.iter_mut().for_each(|v| *v &= 3);
                    right.iter_mut().for_each(|v| *v &= 3);
                }
                let p2 = if extra >= 100 {
                    extra.max(p1)
                } else {
                    p1 + extra
                };
                let params = MatchParams {
                    cost: cost.0,
                    census: CensusWindow::new(cost.1.0, cost.1.1).ok()?,
                    mode: Mode::Sgm,
                    window: Window::new(win).ok()?,
                    range: DisparityRange::new(dmin, dmin + nd).ok()?,
                    sgm: SgmParams { p1, p2, paths },
                    post: PostParams {
                        subpixel: if post.0 {
                            Subpixel::Parabola
                        } else {
                            Subpixel::None
                        },
                        lr_check: post.1.then_some(1),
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
    #![proptest_config(ProptestConfig::with_cases(96))]

    #[test]
    fn sgm_kernels_equal_reference(c in case()) {
        let l = ImageView::new(&c.left, c.width, c.height, c.width).unwrap();
        let r = ImageView::new(&c.right, c.width, c.height, c.width).unwrap();
        let want = reference::compute(&c.params, &l, &r).unwrap();
        let mut out = DisparityMap::new(c.width, c.height);
        let mut m = Matcher::new(c.params, c.width, c.height).unwrap();
        m.compute(&l, &r, &mut out).unwrap();
        prop_assert_eq!(bits(&out), bits(&want));
        // A second frame on the same scratch, then the portable kernels.
        m.compute(&l, &r, &mut out).unwrap();
        prop_assert_eq!(bits(&out), bits(&want));
        m.use_portable_kernels();
        m.compute(&l, &r, &mut out).unwrap();
        prop_assert_eq!(bits(&out), bits(&want));
    }
}
