//! The default policy with the loop's senses (`Decider::decide_sensed`): confirmation before
//! turning, and what it does when the map is blind: creep into ground known free, turn
//! toward the most of it (keeping the turn's direction), stop after a whole turn with
//! nothing known free.

mod common;

use avoid::{Decider, Decision, Outcome, Policy, Reason, Senses, Speeds};
use common::*;

const NOTHING: [f32; 3] = [-1.0; 3];

fn senses(free_ahead_m: f32, freest: (f32, f32), heading_rad: f32) -> Senses<'static> {
    Senses {
        remembered: &NOTHING,
        free_ahead_m,
        freest,
        heading_rad,
        sees_floor: false,
    }
}

fn sensed(d: &mut Decider, data: &[f32], s: &Senses<'_>) -> Outcome {
    let map = avoid::DisparityView::new(data, W, H, MAX).unwrap();
    d.decide_sensed(&map, s).unwrap()
}

fn blind() -> Vec<f32> {
    thirds(INVALID, INVALID, INVALID)
}

#[test]
fn blind_it_creeps_into_ground_known_free() {
    let mut d = decider(Policy::Default);
    let out = sensed(&mut d, &blind(), &senses(0.6, (0.0, 0.6), 0.0));
    assert_eq!(out.decision, Decision::Forward);
    assert_eq!(out.speeds, Speeds { left: 2, right: 2 });
    assert_eq!(out.reason, Reason::BlindCreep);
    // Less than 0.4 m known free ahead: no creeping.
    let out = sensed(&mut d, &blind(), &senses(0.3, (0.0, 0.3), 0.0));
    assert_ne!(out.decision, Decision::Forward);
}

#[test]
fn blind_it_turns_toward_the_freest_ground_and_keeps_that_direction() {
    let mut d = decider(Policy::Default);
    // The most free ground is to the right (negative angle): turn right.
    let out = sensed(&mut d, &blind(), &senses(0.0, (-1.2, 1.5), 0.0));
    assert_eq!(out.decision, Decision::Right);
    assert_eq!(out.reason, Reason::BlindTurn);
    // A noisy frame puts the freest ground on the left: the turn goes on to the right.
    for k in 1..4 {
        let out = sensed(&mut d, &blind(), &senses(0.0, (0.8, 1.5), -0.2 * k as f32));
        assert_eq!(out.decision, Decision::Right, "frame {k}");
    }
    // A clear frame ends the turn; the next blind one chooses afresh.
    let clear = flags(false, false, false);
    assert_eq!(
        sensed(&mut d, &clear, &senses(0.0, (0.0, 0.0), -0.8)).reason,
        Reason::Clear
    );
    let out = sensed(&mut d, &blind(), &senses(0.0, (0.8, 1.5), -0.8));
    assert_eq!(out.decision, Decision::Left);
}

#[test]
fn blind_with_nothing_known_free_it_stops_after_a_whole_turn() {
    let mut d = decider(Policy::Default);
    let mut heading = 0.0f32;
    let mut stopped_at = None;
    for frame in 0..40 {
        let out = sensed(&mut d, &blind(), &senses(0.0, (0.0, 0.0), heading));
        if out.decision == Decision::Stop {
            assert_eq!(out.reason, Reason::BlindStopped);
            assert_eq!(out.speeds, Speeds::STOP);
            assert_eq!(
                out.reason.as_str(),
                "blind: stopped, nothing known free after a full turn"
            );
            stopped_at = Some(frame);
            break;
        }
        assert_eq!(out.reason, Reason::BlindTurn, "frame {frame}");
        // Dead reckoning turns 0.3 rad a frame (in the commanded direction).
        heading += if out.decision == Decision::Left {
            0.3
        } else {
            -0.3
        };
    }
    // 2 pi / 0.3 = 20.9: the 22nd frame has turned a whole turn.
    assert_eq!(stopped_at, Some(21));
    // Ground seen free again starts it moving.
    let out = sensed(&mut d, &blind(), &senses(0.5, (0.0, 0.5), heading));
    assert_eq!(out.reason, Reason::BlindCreep);
}

#[test]
fn an_empty_map_is_not_blindness_when_the_floor_is_seen() {
    // The floor's appearance sees where the floor ends: the policy is not blind and drives
    // on what the memory says.
    let mut d = decider(Policy::Default);
    let s = Senses {
        sees_floor: true,
        ..senses(0.0, (0.0, 0.0), 0.0)
    };
    let out = sensed(&mut d, &blind(), &s);
    assert_eq!(out.decision, Decision::Forward);
    assert_eq!(out.reason, Reason::Clear);
    // With a remembered obstacle on the right it turns left, away from it.
    let remembered = [-1.0, -1.0, NEAR];
    let s = Senses {
        remembered: &remembered,
        ..s
    };
    assert_eq!(sensed(&mut d, &blind(), &s).decision, Decision::Left);
}

#[test]
fn a_measured_obstacle_slows_the_robot_before_it_turns_it() {
    // The center measured close: unconfirmed on the first two frames (slow, straight on),
    // confirmed on the third (a turn). Without senses it turns at once.
    let mut d = decider(Policy::Default);
    let m = flags(false, true, false);
    for frame in 0..2 {
        let out = sensed(&mut d, &m, &senses(0.0, (0.0, 0.0), 0.0));
        assert_eq!(out.reason, Reason::Unconfirmed, "frame {frame}");
        assert_eq!(out.speeds, Speeds { left: 3, right: 3 });
    }
    let out = sensed(&mut d, &m, &senses(0.0, (0.0, 0.0), 0.0));
    assert!(matches!(out.decision, Decision::Left | Decision::Right));
    assert_eq!(out.reason, Reason::Avoiding);
    // A phantom that comes and goes never turns it.
    let mut d = decider(Policy::Default);
    let clear = flags(false, false, false);
    for frame in 0..10 {
        let map = if frame % 2 == 0 { &m } else { &clear };
        let out = sensed(&mut d, map, &senses(0.0, (0.0, 0.0), 0.0));
        assert_eq!(out.decision, Decision::Forward, "frame {frame}");
    }
    let mut plain = decider(Policy::Default);
    assert!(matches!(
        decide(&mut plain, &m).decision,
        Decision::Left | Decision::Right
    ));
}
