//! Properties over random maps and settings: speeds stay in the protocol's range and match
//! the decision, and the close rule and the robust nearness agree.

use avoid::{Decision, DecisionParams, DisparityView, Policy, RowBand, is_valid};
use proptest::prelude::*;

fn value() -> impl Strategy<Value = f32> {
    prop_oneof![
        8 => 0.0f32..70.0,
        1 => Just(-1.0f32),
        1 => Just(f32::NAN),
        1 => Just(f32::INFINITY),
    ]
}

fn params() -> impl Strategy<Value = DecisionParams> {
    (
        prop_oneof![Just(Policy::Seed), Just(Policy::Default)],
        1usize..6,
        0.05f32..0.95,
        0.001f32..0.5,
        1i8..=7,
        1i8..=7,
        0.0f32..0.45,
        0.0f32..0.5,
    )
        .prop_flat_map(|(policy, regions, close, share, fwd, turn, top, blind)| {
            (0..=fwd).prop_map(move |min_fwd| DecisionParams {
                policy,
                regions,
                rows: RowBand {
                    top,
                    bottom: top + 0.5,
                },
                close_fraction: close,
                min_close_share: share,
                forward_speed: fwd,
                turn_speed: turn,
                slow_from: 0.5,
                min_forward_speed: min_fwd,
                blind_share: blind,
                ..Default::default()
            })
        })
}

proptest! {
    #[test]
    fn outcomes_are_consistent(
        p in params(),
        (w, h, data) in (6usize..23, 1usize..9).prop_flat_map(|(w, h)| {
            (Just(w), Just(h), prop::collection::vec(value(), w * h))
        }),
        max in 8.0f32..64.0,
        frames in 1usize..4,
    ) {
        let mut d = p.build().unwrap();
        let map = DisparityView::new(&data, w, h, max).unwrap();
        let threshold = p.close_fraction * max;
        for _ in 0..frames {
            let out = d.decide(&map).unwrap();
            let s = out.speeds;
            prop_assert!((-8..=7).contains(&s.left) && (-8..=7).contains(&s.right));
            match out.decision {
                Decision::Forward => {
                    prop_assert_eq!(s.left, s.right);
                    prop_assert!(s.left >= p.min_forward_speed && s.left <= p.forward_speed);
                }
                Decision::Left => prop_assert!(s.left == -p.turn_speed && s.right == p.turn_speed),
                Decision::Right => prop_assert!(s.left == p.turn_speed && s.right == -p.turn_speed),
                Decision::Stop => {
                    prop_assert_eq!(p.policy, Policy::Default);
                    prop_assert_eq!((s.left, s.right), (0, 0));
                }
            }
            prop_assert_eq!(out.regions.len(), p.regions);
            let mut next_col = 0;
            for r in &out.regions {
                prop_assert_eq!(r.columns.start, next_col);
                next_col = r.columns.end;
                // The close rule and the robust nearness are the same statistic.
                prop_assert_eq!(r.close, r.near.is_some_and(|n| n > threshold));
                prop_assert!(r.near.is_none_or(|n| is_valid(n) && Some(n) <= r.nearest));
                prop_assert!(r.close_share <= r.valid_share);
            }
            prop_assert_eq!(next_col, w);
            // Nothing close anywhere means forward, unless blind (turn or stop).
            let pixels: usize = out.regions.iter().map(|r| r.pixels).sum();
            let valid: f32 = out.regions.iter().map(|r| r.valid_share * r.pixels as f32).sum();
            let blind = p.policy == Policy::Default && valid < p.blind_share * pixels as f32;
            if out.regions.iter().all(|r| !r.close) && !blind {
                prop_assert_eq!(out.decision, Decision::Forward);
            }
        }
    }
}
