//! The kernels for whole vectors of disparities (16, 32, 48, 64: the AVX2 register kernels)
//! and for windows whose sums need `u32` lanes (17, 21) against the naive reference, bit for
//! bit, with the portable kernels and with threads; and the matcher's SGM kernels: the `u16`
//! row kernels and the narrow `u8` ones (`p2 <= 191`, one to four vectors of 32
//! disparities), on both sides of their conditions. `fast_vs_reference` covers small images,
//! where the disparity count stays below 16.

use proptest::prelude::*;
use stereo::sgm::{Paths, SgmParams};
use stereo::{
    CensusWindow, Cost, DisparityMap, DisparityRange, ImageView, MatchParams, Matcher, Mode,
    PostParams, Prefilter, Subpixel, Window, reference,
};

mod common;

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

impl Case {
    /// A case of valid `params` for `w x h` images; `smooth` cuts the contrast to 2 bits, so
    /// ties are everywhere and the tie rule is exercised.
    fn new(
        (w, h): (usize, usize),
        (mut left, mut right): (Vec<u8>, Vec<u8>),
        smooth: bool,
        params: MatchParams,
    ) -> Option<Self> {
        if smooth {
            left.iter_mut().for_each(|v| *v &= 3);
            right.iter_mut().for_each(|v| *v &= 3);
        }
        params.validate_for(w, h).ok()?;
        Some(Case {
            width: w,
            height: h,
            left,
            right,
            params,
        })
    }

    /// The matcher's map against the reference's, bit for bit: a first and a second frame
    /// on the same scratch, the portable kernels, and (dense mode) 3 threads.
    fn check(&self) -> Result<(), TestCaseError> {
        let (w, h) = (self.width, self.height);
        let l = ImageView::new(&self.left, w, h, w).unwrap();
        let r = ImageView::new(&self.right, w, h, w).unwrap();
        let want = bits(&reference::compute(&self.params, &l, &r).unwrap());
        let mut out = DisparityMap::new(w, h);
        let mut m = Matcher::new(self.params, w, h).unwrap();
        for _ in 0..2 {
            m.compute(&l, &r, &mut out).unwrap();
            prop_assert_eq!(&bits(&out), &want);
        }
        m.use_portable_kernels();
        m.compute(&l, &r, &mut out).unwrap();
        prop_assert_eq!(&bits(&out), &want);
        if self.params.mode == Mode::Dense {
            let mut t = Matcher::new(self.params, w, h).unwrap().with_threads(3);
            t.compute(&l, &r, &mut out).unwrap();
            prop_assert_eq!(&bits(&out), &want);
        }
        Ok(())
    }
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
            |(left, right, smooth, (w, h, cost, mode, win, nd, dmin, post))| {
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
                Case::new((w, h), (left, right), smooth, params)
            },
        )
}

fn sgm_case() -> impl Strategy<Value = Case> {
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
        .prop_flat_map(|(cost, win, nd, dmin, paths, pen, post)| {
            let (w, h) = (nd as usize + dmin as usize + 10, 9);
            (
                proptest::collection::vec(0u8..=255, w * h),
                proptest::collection::vec(0u8..=255, w * h),
                any::<bool>(),
                Just((w, h, cost, win, nd, dmin, paths, pen, post)),
            )
        })
        .prop_filter_map(
            "valid parameters",
            |(left, right, smooth, (w, h, cost, win, nd, dmin, paths, (p1, extra), post))| {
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
                Case::new((w, h), (left, right), smooth, params)
            },
        )
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(common::cases(48)))]

    #[test]
    fn vector_kernels_equal_reference(c in case()) {
        c.check()?;
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(common::cases(96)))]

    #[test]
    fn sgm_kernels_equal_reference(c in sgm_case()) {
        c.check()?;
    }
}
