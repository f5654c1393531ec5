//! The seed policy: every row of its truth table, with either previous turn, on constructed
//! maps; plus the close rule's edges (invalid pixels, noise, rows, region counts).

mod common;

use avoid::{Decision, DecisionParams, DisparityView, MapError, Policy, RowBand, Speeds, Turn};
use common::*;

/// What each row must give, written from the documented table, not from the code.
/// `None` in the decision column means "the way it last turned".
const TABLE: [((bool, bool, bool), Option<Decision>); 8] = [
    ((false, false, false), Some(Decision::Forward)),
    ((false, false, true), Some(Decision::Left)),
    ((false, true, false), None),
    ((false, true, true), Some(Decision::Left)),
    ((true, false, false), Some(Decision::Right)),
    ((true, false, true), None),
    ((true, true, false), Some(Decision::Right)),
    ((true, true, true), None),
];

fn speeds_for(d: Decision) -> Speeds {
    // Defaults: forward 7, turn 5; a turn rotates in place.
    match d {
        Decision::Forward => Speeds { left: 7, right: 7 },
        Decision::Left => Speeds { left: -5, right: 5 },
        Decision::Right => Speeds { left: 5, right: -5 },
        Decision::Stop => Speeds::STOP,
    }
}

#[test]
fn every_row_with_either_previous_turn() {
    for previous in [Turn::Left, Turn::Right] {
        for ((l, c, r), expected) in TABLE {
            let mut d = decider(Policy::Seed);
            // Make the previous turn `previous`: the left close turns right, the right close left.
            let prime = match previous {
                Turn::Left => flags(false, false, true),
                Turn::Right => flags(true, false, false),
            };
            assert_eq!(decide(&mut d, &prime).decision, previous.into());
            assert_eq!(d.last_turn(), previous);

            let out = decide(&mut d, &flags(l, c, r));
            let want = expected.unwrap_or(previous.into());
            assert_eq!(
                out.decision, want,
                "row l={l} c={c} r={r}, previous {previous:?}"
            );
            assert_eq!(out.speeds, speeds_for(want));
            let closes: Vec<bool> = out.regions.iter().map(|s| s.close).collect();
            assert_eq!(closes, [l, c, r]);
            // A turn becomes the new "last"; forward leaves it alone.
            let last = match want {
                Decision::Left => Turn::Left,
                Decision::Right => Turn::Right,
                _ => previous,
            };
            assert_eq!(d.last_turn(), last);
        }
    }
}

#[test]
fn before_any_turn_last_is_first_turn() {
    for first in [Turn::Left, Turn::Right] {
        let mut d = DecisionParams {
            policy: Policy::Seed,
            first_turn: first,
            ..Default::default()
        }
        .build()
        .unwrap();
        assert_eq!(
            decide(&mut d, &flags(true, true, true)).decision,
            first.into()
        );
    }
}

#[test]
fn all_close_keeps_turning_the_way_it_last_turned() {
    let mut d = decider(Policy::Seed);
    assert_eq!(
        decide(&mut d, &flags(true, false, false)).decision,
        Decision::Right
    );
    // Forward in between does not forget the last turn.
    assert_eq!(
        decide(&mut d, &flags(false, false, false)).decision,
        Decision::Forward
    );
    for _ in 0..3 {
        assert_eq!(
            decide(&mut d, &flags(true, true, true)).decision,
            Decision::Right
        );
    }
    d.reset();
    assert_eq!(
        decide(&mut d, &flags(true, true, true)).decision,
        Decision::Left
    );
}

#[test]
fn seed_flickers_between_sides() {
    // The behaviour the default policy's hysteresis exists to fix.
    let mut d = decider(Policy::Seed);
    let got: Vec<Decision> = (0..4)
        .map(|i| {
            let m = if i % 2 == 0 {
                flags(true, false, false)
            } else {
                flags(false, false, true)
            };
            decide(&mut d, &m).decision
        })
        .collect();
    assert_eq!(
        got,
        [
            Decision::Right,
            Decision::Left,
            Decision::Right,
            Decision::Left
        ]
    );
}

#[test]
fn invalid_pixels_never_count_as_close() {
    // -1 (stereo's INVALID), NaN and both infinities: MiddEval3 writes +inf for unknown, and
    // +inf is numerically above any threshold.
    for bad in [INVALID, f32::NAN, f32::INFINITY, f32::NEG_INFINITY, -100.0] {
        let mut d = decider(Policy::Seed);
        let out = decide(&mut d, &thirds(bad, bad, bad));
        assert_eq!(out.decision, Decision::Forward, "{bad}");
        for s in &out.regions {
            assert!(!s.close);
            assert_eq!(s.close_share, 0.0);
            assert_eq!(s.valid_share, 0.0);
            assert_eq!(s.nearest, None);
            assert_eq!(s.near, None);
        }
    }
}

#[test]
fn one_noisy_window_does_not_turn_the_robot() {
    // Region of 10x10 = 100 pixels, default min share 0.02: two close pixels are needed.
    let mut m = flags(false, false, false);
    m[5 * W + 15] = 63.0; // one pixel in the center
    let mut d = decider(Policy::Seed);
    let out = decide(&mut d, &m);
    assert_eq!(out.decision, Decision::Forward);
    assert_eq!(out.regions[1].nearest, Some(63.0));
    assert_eq!(out.regions[1].close_share, 0.01);
    assert!(!out.regions[1].close);

    m[6 * W + 15] = 63.0; // a second one: now 2% of the region
    let out = decide(&mut d, &m);
    assert!(out.regions[1].close);
    assert_eq!(out.decision, Decision::Left); // center only: last turn, first_turn Left
}

#[test]
fn min_close_share_is_configurable() {
    // "Any window", as in the original text: a share below one pixel.
    let mut m = flags(false, false, false);
    m[5 * W + 25] = 63.0;
    let mut d = DecisionParams {
        policy: Policy::Seed,
        min_close_share: 1e-6,
        ..Default::default()
    }
    .build()
    .unwrap();
    assert_eq!(decide(&mut d, &m).decision, Decision::Left);
    // Half the region must be close.
    let mut d = DecisionParams {
        policy: Policy::Seed,
        min_close_share: 0.5,
        ..Default::default()
    }
    .build()
    .unwrap();
    let mut m = flags(false, false, false);
    for y in 0..4 {
        for x in 20..30 {
            m[y * W + x] = NEAR;
        }
    }
    assert_eq!(decide(&mut d, &m).decision, Decision::Forward); // 40%
    for x in 20..30 {
        m[4 * W + x] = NEAR;
    }
    assert_eq!(decide(&mut d, &m).decision, Decision::Left); // 50%
}

#[test]
fn threshold_is_strictly_above_the_fraction_of_the_maximum() {
    // 0.8 * 64 = 51.2: 51 is not close, 52 is.
    let mut d = decider(Policy::Seed);
    assert_eq!(
        decide(&mut d, &thirds(51.0, FAR, FAR)).decision,
        Decision::Forward
    );
    assert_eq!(
        decide(&mut d, &thirds(52.0, FAR, FAR)).decision,
        Decision::Right
    );
    // And with another fraction.
    let mut d = DecisionParams {
        policy: Policy::Seed,
        close_fraction: 0.5,
        ..Default::default()
    }
    .build()
    .unwrap();
    assert_eq!(
        decide(&mut d, &thirds(33.0, FAR, FAR)).decision,
        Decision::Right
    );
    assert_eq!(
        decide(&mut d, &thirds(32.0, FAR, FAR)).decision,
        Decision::Forward
    );
}

#[test]
fn rows_outside_the_band_are_ignored() {
    // An obstacle only in the bottom three rows (the floor, say) of the right third.
    let mut m = flags(false, false, false);
    for y in 7..H {
        for x in 20..30 {
            m[y * W + x] = NEAR;
        }
    }
    let mut all = decider(Policy::Seed);
    assert_eq!(decide(&mut all, &m).decision, Decision::Left);
    let mut floorless = DecisionParams {
        policy: Policy::Seed,
        rows: RowBand {
            top: 0.0,
            bottom: 0.7,
        },
        ..Default::default()
    }
    .build()
    .unwrap();
    let out = decide(&mut floorless, &m);
    assert_eq!(out.decision, Decision::Forward);
    assert_eq!(out.regions[2].pixels, 70);
}

#[test]
fn region_count_is_configurable() {
    // Five regions of 6 columns: 0,1 left, 2 center, 3,4 right.
    let mut d = DecisionParams {
        policy: Policy::Seed,
        regions: 5,
        ..Default::default()
    }
    .build()
    .unwrap();
    let with = |cols: std::ops::Range<usize>| {
        let mut m = vec![FAR; W * H];
        for y in 0..H {
            for x in cols.clone() {
                m[y * W + x] = NEAR;
            }
        }
        m
    };
    let out = decide(&mut d, &with(6..12)); // region 1: left sector
    assert_eq!(out.regions.len(), 5);
    assert_eq!(out.regions[1].columns, 6..12);
    assert_eq!(out.decision, Decision::Right);
    assert_eq!(decide(&mut d, &with(24..30)).decision, Decision::Left); // region 4
    assert_eq!(decide(&mut d, &with(12..18)).decision, Decision::Left); // center: last
    assert_eq!(decide(&mut d, &with(0..0)).decision, Decision::Forward);
}

#[test]
fn grid_map_shares_equal_window_shares() {
    // A grid-mode map: 5x5 windows, each value repeated over its 25 pixels. The right third
    // (columns 20..30, rows 0..10) holds 2 x 2 = 4 windows; one near window is a quarter of
    // its windows and a quarter of its pixels.
    let mut m = vec![FAR; W * H];
    for y in 0..5 {
        for x in 20..25 {
            m[y * W + x] = NEAR;
        }
    }
    let mut d = decider(Policy::Seed);
    let out = decide(&mut d, &m);
    assert_eq!(out.regions[2].close_share, 0.25);
    assert_eq!(out.decision, Decision::Left);
}

#[test]
fn seed_ignores_memory_and_never_stops() {
    let mut d = decider(Policy::Seed);
    let m = thirds(INVALID, INVALID, INVALID);
    let map = DisparityView::new(&m, W, H, MAX).unwrap();
    let out = d.decide_with_memory(&map, &[NEAR, NEAR, NEAR]).unwrap();
    assert_eq!(out.decision, Decision::Forward);
}

#[test]
fn bad_maps_are_refused() {
    let m = vec![FAR; W * H];
    assert_eq!(
        DisparityView::new(&m, W, H + 1, MAX).unwrap_err(),
        MapError::SizeMismatch {
            width: W,
            height: H + 1,
            len: W * H
        }
    );
    assert_eq!(
        DisparityView::new(&m, W, H + 1, MAX)
            .unwrap_err()
            .to_string(),
        "disparity map of 30x11 needs 330 values, got 300"
    );
    assert_eq!(
        DisparityView::new(&[], 0, 5, MAX).unwrap_err(),
        MapError::Empty {
            width: 0,
            height: 5
        }
    );
    for bad in [0.0, -3.0, f32::NAN, f32::INFINITY] {
        assert!(matches!(
            DisparityView::new(&m, W, H, bad),
            Err(MapError::MaxDisparity { .. })
        ));
    }
    let narrow = [FAR, FAR];
    let map = DisparityView::new(&narrow, 2, 1, MAX).unwrap();
    assert_eq!(
        decider(Policy::Seed).decide(&map).unwrap_err(),
        MapError::TooNarrow {
            width: 2,
            regions: 3
        }
    );
    let map = DisparityView::new(&m, W, H, MAX).unwrap();
    assert_eq!(
        decider(Policy::Default)
            .decide_with_memory(&map, &[1.0])
            .unwrap_err(),
        MapError::MemoryLength {
            expected: 3,
            got: 1
        }
    );
}
