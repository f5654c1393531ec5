//! The default policy's additions over the seed: the freer side, slowing down, commitment
//! (hysteresis), blindness and the memory hook.

mod common;

use avoid::{Decision, DecisionParams, DisparityView, Policy, Speeds, Turn};
use common::*;

#[test]
fn same_as_seed_where_the_seed_is_clear() {
    // One side close: turn away from it, at the turn speed.
    let mut d = decider(Policy::Default);
    let out = decide(&mut d, &flags(true, false, false));
    assert_eq!(out.decision, Decision::Right);
    assert_eq!(out.speeds, Speeds { left: 5, right: -5 });
    let mut d = decider(Policy::Default);
    let out = decide(&mut d, &flags(false, true, true));
    assert_eq!(out.decision, Decision::Left);
    assert_eq!(out.speeds, Speeds { left: -5, right: 5 });
}

#[test]
fn center_close_turns_toward_the_freer_side() {
    // Left has something at 0.75 of the range (not close), right at 0.2: right is freer.
    let m = thirds(48.0, NEAR, 13.0);
    let mut d = decider(Policy::Default);
    assert_eq!(decide(&mut d, &m).decision, Decision::Right);
    // The seed turns its last way (first_turn: Left) whatever the sides hold.
    let mut s = decider(Policy::Seed);
    assert_eq!(decide(&mut s, &m).decision, Decision::Left);
    // Mirrored.
    let mut d = DecisionParams {
        first_turn: Turn::Right,
        ..Default::default()
    }
    .build()
    .unwrap();
    assert_eq!(
        decide(&mut d, &thirds(13.0, NEAR, 48.0)).decision,
        Decision::Left
    );
}

#[test]
fn both_sides_close_turns_toward_the_less_near_one() {
    // Both sides close (56 and 62 > 51.2): the right's 56 is further away.
    let mut d = decider(Policy::Default);
    assert_eq!(
        decide(&mut d, &thirds(62.0, FAR, 56.0)).decision,
        Decision::Right
    );
    let mut d = decider(Policy::Default);
    assert_eq!(
        decide(&mut d, &thirds(56.0, FAR, 62.0)).decision,
        Decision::Left
    );
}

#[test]
fn sides_within_the_margin_keep_the_last_turn() {
    // 40 vs 42 of 64: 0.03 apart, under the 0.05 margin.
    for first in [Turn::Left, Turn::Right] {
        let mut d = DecisionParams {
            first_turn: first,
            ..Default::default()
        }
        .build()
        .unwrap();
        assert_eq!(
            decide(&mut d, &thirds(42.0, NEAR, 40.0)).decision,
            first.into()
        );
    }
    // With no margin the 0.03 decides.
    let mut d = DecisionParams {
        turn_margin: 0.0,
        ..Default::default()
    }
    .build()
    .unwrap();
    assert_eq!(
        decide(&mut d, &thirds(42.0, NEAR, 40.0)).decision,
        Decision::Right
    );
}

#[test]
fn a_turn_continues_until_the_way_is_clear() {
    // A corner: the walls come into view alternately as the robot rotates. The seed flips
    // every frame (see tests/seed.rs); the default keeps rotating the way it started.
    let mut d = decider(Policy::Default);
    let frames = [
        flags(true, false, false),
        flags(false, false, true),
        flags(true, true, false),
        flags(false, true, true),
        flags(true, true, true),
    ];
    for m in &frames {
        assert_eq!(decide(&mut d, m).decision, Decision::Right);
    }
    // Clear: forward ends the turn...
    assert_eq!(
        decide(&mut d, &flags(false, false, false)).decision,
        Decision::Forward
    );
    // ...and the next obstacle starts a new one, chosen afresh.
    assert_eq!(
        decide(&mut d, &flags(false, false, true)).decision,
        Decision::Left
    );
    // Reset forgets a turn in progress.
    d.reset();
    assert_eq!(
        decide(&mut d, &flags(true, false, false)).decision,
        Decision::Right
    );
}

#[test]
fn slows_down_as_obstacles_get_nearer() {
    // Nothing close; the center's disparity grows from far to just below the threshold.
    let mut d = decider(Policy::Default);
    let mut previous = i8::MAX;
    let mut seen = Vec::new();
    for c in (0..=51).step_by(3) {
        let out = decide(&mut d, &thirds(FAR, c as f32, FAR));
        assert_eq!(out.decision, Decision::Forward, "center {c}");
        assert_eq!(out.speeds.left, out.speeds.right);
        assert!(out.speeds.left <= previous, "speed rose at {c}");
        previous = out.speeds.left;
        seen.push(out.speeds.left);
    }
    assert_eq!(seen.first(), Some(&7)); // full speed when far
    assert_eq!(seen.last(), Some(&3)); // min_forward_speed at the threshold
    assert!(seen.contains(&5)); // and in between
    // The seed never slows down.
    let mut s = decider(Policy::Seed);
    assert_eq!(
        decide(&mut s, &thirds(FAR, 51.0, FAR)).speeds,
        Speeds { left: 7, right: 7 }
    );
}

#[test]
fn sides_count_for_slowing_down() {
    let mut d = decider(Policy::Default);
    assert_eq!(
        decide(&mut d, &thirds(50.0, FAR, FAR)).speeds,
        Speeds { left: 3, right: 3 }
    );
}

#[test]
fn a_noisy_speck_does_not_slow_the_robot() {
    let mut m = flags(false, false, false);
    m[3 * W + 14] = 50.0; // one pixel; two are needed to count
    let mut d = decider(Policy::Default);
    let out = decide(&mut d, &m);
    assert_eq!(out.speeds, Speeds { left: 7, right: 7 });
    assert_eq!(out.regions[1].nearest, Some(50.0));
    assert_eq!(out.regions[1].near, Some(FAR));
    m[4 * W + 14] = 50.0;
    let out = decide(&mut d, &m);
    assert_eq!(out.regions[1].near, Some(50.0));
    assert!(out.speeds.left < 7);
}

#[test]
fn blind_turns_in_place_or_stops() {
    // Nothing valid (a textureless wall up close): the seed drives on, the default rotates
    // in place (the way it last turned) until it sees texture.
    let m = thirds(INVALID, INVALID, INVALID);
    let mut d = decider(Policy::Default);
    let out = decide(&mut d, &m);
    assert_eq!(out.decision, Decision::Left);
    assert_eq!(out.speeds, Speeds { left: -5, right: 5 });
    // A remembered obstacle on the left turns it right instead, and it keeps that turn.
    let map = DisparityView::new(&m, W, H, MAX).unwrap();
    let mut d2 = decider(Policy::Default);
    let out = d2.decide_with_memory(&map, &[40.0, -1.0, -1.0]).unwrap();
    assert_eq!(out.decision, Decision::Right);
    assert_eq!(decide(&mut d2, &m).decision, Decision::Right);
    // With turn_when_blind off it stops.
    let mut d = DecisionParams {
        turn_when_blind: false,
        ..Default::default()
    }
    .build()
    .unwrap();
    let out = decide(&mut d, &m);
    assert_eq!(out.decision, Decision::Stop);
    assert_eq!(out.speeds, Speeds::STOP);
    assert_eq!(
        decide(&mut decider(Policy::Seed), &m).decision,
        Decision::Forward
    );

    // 4% valid is still blind at the 5% default, 6% is not.
    let mut m = vec![INVALID; W * H];
    for p in m.iter_mut().take(12) {
        *p = FAR;
    }
    assert_eq!(decide(&mut d, &m).decision, Decision::Stop);
    for p in m.iter_mut().take(18) {
        *p = FAR;
    }
    assert_eq!(decide(&mut d, &m).decision, Decision::Forward);

    // blind_share 0 is never blind.
    let mut d = DecisionParams {
        blind_share: 0.0,
        ..Default::default()
    }
    .build()
    .unwrap();
    assert_eq!(
        decide(&mut d, &thirds(INVALID, INVALID, INVALID)).decision,
        Decision::Forward
    );
}

#[test]
fn memory_can_make_a_region_close_and_slow_the_robot() {
    let m = flags(false, false, false);
    let map = DisparityView::new(&m, W, H, MAX).unwrap();
    let mut d = decider(Policy::Default);
    // Nothing remembered (negative / non-finite): the same as `decide`.
    let out = d
        .decide_with_memory(&map, &[INVALID, f32::NAN, f32::INFINITY])
        .unwrap();
    assert_eq!(out.decision, Decision::Forward);
    assert_eq!(out.speeds, Speeds { left: 7, right: 7 });
    // A remembered obstacle on the right, close: turn left.
    let out = d
        .decide_with_memory(&map, &[INVALID, INVALID, NEAR])
        .unwrap();
    assert_eq!(out.decision, Decision::Left);
    // Stats report what was measured only.
    assert!(!out.regions[2].close);
    // Remembered but not close: slower forward.
    let mut d = decider(Policy::Default);
    let out = d
        .decide_with_memory(&map, &[INVALID, 50.0, INVALID])
        .unwrap();
    assert_eq!(out.decision, Decision::Forward);
    assert_eq!(out.speeds, Speeds { left: 3, right: 3 });
    // And it counts in the side comparison: center close, memory makes the left nearer.
    let m = thirds(13.0, NEAR, 13.0);
    let map = DisparityView::new(&m, W, H, MAX).unwrap();
    let mut d = DecisionParams {
        first_turn: Turn::Left,
        ..Default::default()
    }
    .build()
    .unwrap();
    let out = d
        .decide_with_memory(&map, &[45.0, INVALID, INVALID])
        .unwrap();
    assert_eq!(out.decision, Decision::Right);
}
