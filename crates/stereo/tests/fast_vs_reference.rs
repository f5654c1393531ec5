//! The fast matchers must equal the naive references bit for bit, on random images of odd
//! sizes, with padded strides, for every cost and mode.

use proptest::prelude::*;
use stereo::{
    Cost, DisparityMap, DisparityRange, ImageView, MatchParams, Matcher, Mode, Window, reference,
};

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

fn case() -> impl Strategy<Value = Case> {
    (
        prop_oneof![Just(1u32), Just(3), Just(5), Just(7), Just(9)],
        prop_oneof![Just(Cost::Sad), Just(Cost::Ssd)],
        prop_oneof![Just(Mode::Dense), Just(Mode::Grid)],
        0usize..4,
        0usize..4,
        any::<bool>(),
    )
        .prop_flat_map(|(win, cost, mode, left_pad, right_pad, smooth)| {
            let wmin = win as usize;
            (
                wmin..41,
                wmin..23,
                Just((win, cost, mode, left_pad, right_pad, smooth)),
            )
        })
        .prop_flat_map(|(width, height, (win, cost, mode, lp, rp, smooth))| {
            let ls = (width + lp) * height;
            let rs = (width + rp) * height;
            // Low-contrast images make ties likely, which exercises the tie rule.
            let px = if smooth { 0u8..=3 } else { 0u8..=255 };
            (
                proptest::collection::vec(px.clone(), ls),
                proptest::collection::vec(px, rs),
                0u32..6,
                1u32..=(width.min(18) as u32),
                Just((width, height, win, cost, mode, lp, rp)),
            )
        })
        .prop_filter_map(
            "range must fit",
            |(left, right, dmin, nd, (width, height, win, cost, mode, lp, rp))| {
                let params = MatchParams {
                    cost,
                    mode,
                    window: Window::new(win).ok()?,
                    range: DisparityRange::new(dmin, dmin + nd).ok()?,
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
    #![proptest_config(ProptestConfig::with_cases(400))]

    #[test]
    fn fast_equals_reference(c in case()) {
        let l = ImageView::new(&c.left, c.width, c.height, c.width + c.left_pad).unwrap();
        let r = ImageView::new(&c.right, c.width, c.height, c.width + c.right_pad).unwrap();
        let mut m = Matcher::new(c.params, c.width, c.height).unwrap();
        let mut out = DisparityMap::new(c.width, c.height);
        m.compute(&l, &r, &mut out).unwrap();
        let want = reference::compute(&c.params, &l, &r).unwrap();
        prop_assert_eq!(bits(&out), bits(&want));
        if c.params.mode == Mode::Grid {
            let (blocks, _) = reference::grid(&c.params, &l, &r).unwrap();
            prop_assert_eq!(bits(m.block_map().unwrap()), bits(&blocks));
        } else {
            prop_assert!(m.block_map().is_none());
        }
        // A second frame through the same scratch gives the same answer.
        m.compute(&l, &r, &mut out).unwrap();
        prop_assert_eq!(bits(&out), bits(&want));
    }
}
