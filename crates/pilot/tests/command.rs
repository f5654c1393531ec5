//! The command input's rules: modes, expiry, the guard, clamping.

use std::time::{Duration, Instant};

use avoid::{Decision, Outcome, Reason, Speeds};
use pilot::{CommandInput, Mode};

fn outcome(reason: Reason) -> Outcome {
    let (decision, speeds) = match reason {
        Reason::Avoiding => (Decision::Left, Speeds { left: -5, right: 5 }),
        _ => (Decision::Forward, Speeds { left: 7, right: 7 }),
    };
    Outcome {
        decision,
        speeds,
        reason,
        regions: Vec::new(),
    }
}

const S: Speeds = Speeds { left: 5, right: 3 };

#[test]
fn auto_sends_the_deciders_speeds_and_stopped_stops() {
    let c = CommandInput::default();
    let now = Instant::now();
    let clear = outcome(Reason::Clear);
    c.drive_at(S, now);
    let sent = c.resolve(&clear, now);
    assert_eq!((sent.mode, sent.speeds), (Mode::Auto, clear.speeds));
    assert_eq!(sent.label(&clear), "forward");
    c.set_mode(Mode::Stopped);
    let sent = c.resolve(&clear, now);
    assert_eq!((sent.mode, sent.speeds), (Mode::Stopped, Speeds::STOP));
    assert_eq!(sent.label(&clear), "stop");
}

#[test]
fn manual_speeds_hold_until_they_expire() {
    let c = CommandInput::new(Duration::from_millis(300));
    c.set_mode(Mode::Manual);
    let clear = outcome(Reason::Clear);
    let t0 = Instant::now();
    // Manual with nothing given yet: stop.
    let sent = c.resolve(&clear, t0);
    assert!(sent.expired);
    assert_eq!(sent.speeds, Speeds::STOP);
    c.drive_at(S, t0);
    for (ms, speeds, expired) in [(0, S, false), (299, S, false), (300, Speeds::STOP, true)] {
        let sent = c.resolve(&clear, t0 + Duration::from_millis(ms));
        assert_eq!((sent.speeds, sent.expired), (speeds, expired), "{ms} ms");
        assert_eq!(sent.label(&clear), if expired { "stop" } else { "manual" });
    }
    // A new command revives it; leaving manual forgets it.
    let t1 = t0 + Duration::from_secs(1);
    c.drive_at(S, t1);
    assert_eq!(c.resolve(&clear, t1).speeds, S);
    c.set_mode(Mode::Auto);
    c.set_mode(Mode::Manual);
    assert_eq!(c.resolve(&clear, t1).speeds, Speeds::STOP);
}

#[test]
fn the_guard_cuts_forward_speed_near_obstacles_and_says_so() {
    let c = CommandInput::new(Duration::from_secs(1));
    c.set_mode(Mode::Manual);
    let t = Instant::now();
    c.drive_at(S, t);
    assert!(c.guard(), "on by default");
    let sent = c.resolve(&outcome(Reason::Clear), t);
    assert_eq!(sent.speeds, S);
    assert!(sent.guard.on && !sent.guard.cut);
    for reason in [Reason::Avoiding, Reason::Unconfirmed] {
        let sent = c.resolve(&outcome(reason), t);
        // (5, 3): forward part 4 taken off both wheels, a turn in place is left.
        assert_eq!(sent.speeds, Speeds { left: 1, right: -1 }, "{reason:?}");
        assert!(sent.guard.cut);
    }
    // Blind is no reason to cut: manual driving must work in a white room.
    assert_eq!(c.resolve(&outcome(Reason::BlindTurn), t).speeds, S);
    // Reversing and turning in place are never cut.
    for s in [
        Speeds {
            left: -4,
            right: -4,
        },
        Speeds { left: -3, right: 3 },
    ] {
        c.drive_at(s, t);
        let sent = c.resolve(&outcome(Reason::Avoiding), t);
        assert_eq!(sent.speeds, s);
        assert!(!sent.guard.cut);
    }
    // Off, not silently: the report says so.
    c.set_guard(false);
    c.drive_at(S, t);
    let sent = c.resolve(&outcome(Reason::Avoiding), t);
    assert_eq!(sent.speeds, S);
    assert!(!sent.guard.on && !sent.guard.cut);
}

#[test]
fn manual_speeds_are_clamped_to_the_protocol() {
    let c = CommandInput::default();
    c.set_mode(Mode::Manual);
    let t = Instant::now();
    c.drive_at(
        Speeds {
            left: 100,
            right: -100,
        },
        t,
    );
    assert_eq!(
        c.resolve(&outcome(Reason::Clear), t).speeds,
        Speeds { left: 7, right: -8 }
    );
}
