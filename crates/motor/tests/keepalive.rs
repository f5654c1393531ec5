//! The keepalive: resends, stop on drop, on error and from a stop handle.
//!
//! Timing assertions only have lower bounds a loaded machine still meets (at least 5 resends
//! at 100 ms in a second) and upper bounds a busy loop would break; never exact counts.

use std::sync::{Arc, Mutex};
use std::time::Duration;

use motor::{
    Command, Error, KEEPALIVE_PERIOD, Keepalive, MotorSink, NibbleOrder, RecordingSink, STOP_BYTE,
};

const FWD: u8 = 0x77;

#[test]
fn resends_the_current_byte_at_least_every_period() {
    assert_eq!(KEEPALIVE_PERIOD, Duration::from_millis(100));
    let wire = RecordingSink::new();
    let k = Keepalive::start(wire.clone()).unwrap();
    k.set(FWD).unwrap();
    std::thread::sleep(Duration::from_secs(1));
    let bytes = wire.bytes();
    assert_eq!(
        bytes[0], STOP_BYTE,
        "start puts the controller in a known state"
    );
    let fwd = bytes.iter().filter(|&&b| b == FWD).count();
    // The set itself, then the resends.
    let resends = fwd - 1;
    assert!(resends >= 5, "only {resends} resends in 1 s: {bytes:x?}");
    assert!(fwd <= 50, "{fwd} sends in 1 s: busy loop?");
    // Nothing but the current byte after the set.
    assert!(bytes[1..].iter().all(|&b| b == FWD), "{bytes:x?}");
    assert_eq!(k.current(), FWD);
}

#[test]
fn a_new_byte_is_sent_at_once_and_then_resent() {
    let wire = RecordingSink::new();
    let k = Keepalive::with_period(wire.clone(), Duration::from_secs(3600)).unwrap();
    k.set(0x11).unwrap();
    k.set_command(Command::new(-2, 3).unwrap(), NibbleOrder::LeftRight)
        .unwrap();
    // With an hour's period nothing is resent: exactly the three sends so far.
    assert_eq!(wire.bytes(), [STOP_BYTE, 0x11, 0xE3]);
    drop(k);
    assert_eq!(wire.bytes(), [STOP_BYTE, 0x11, 0xE3, STOP_BYTE]);
}

#[test]
fn drop_sends_stop_and_ends_the_resending() {
    let wire = RecordingSink::new();
    let k = Keepalive::with_period(wire.clone(), Duration::from_millis(10)).unwrap();
    k.set(FWD).unwrap();
    std::thread::sleep(Duration::from_millis(50));
    drop(k);
    let at_drop = wire.len();
    assert_eq!(*wire.bytes().last().unwrap(), STOP_BYTE);
    std::thread::sleep(Duration::from_millis(100));
    assert_eq!(wire.len(), at_drop, "bytes sent after drop");
}

#[test]
fn stop_keeps_the_keepalive_usable() {
    let wire = RecordingSink::new();
    let k = Keepalive::with_period(wire.clone(), Duration::from_secs(3600)).unwrap();
    k.set(FWD).unwrap();
    k.stop().unwrap();
    k.set(FWD).unwrap();
    assert_eq!(wire.bytes(), [STOP_BYTE, FWD, STOP_BYTE, FWD]);
    k.shutdown().unwrap();
    assert_eq!(*wire.bytes().last().unwrap(), STOP_BYTE);
}

#[test]
fn stop_handle_halts_from_another_thread() {
    let wire = RecordingSink::new();
    let k = Keepalive::with_period(wire.clone(), Duration::from_millis(20)).unwrap();
    k.set(FWD).unwrap();
    let handle = k.stop_handle();
    let h2 = handle.clone();
    std::thread::spawn(move || h2.stop().unwrap())
        .join()
        .unwrap();
    let at_stop = wire.len();
    assert_eq!(wire.bytes()[at_stop - 1], STOP_BYTE);
    // Halted: other bytes are refused without being written, stop is still allowed...
    let err = k.set(FWD).unwrap_err();
    assert!(matches!(err, Error::Halted { byte: FWD }), "{err}");
    k.stop().unwrap();
    // ...and what is resent is stop.
    std::thread::sleep(Duration::from_millis(200));
    let after: Vec<u8> = wire.bytes()[at_stop..].to_vec();
    assert!(after.len() >= 2, "{after:x?}");
    assert!(after.iter().all(|&b| b == STOP_BYTE), "{after:x?}");
    handle.stop().unwrap();
}

/// Accepts `ok` sends, then fails every one; records every attempt.
struct Flaky {
    ok: usize,
    attempts: Arc<Mutex<Vec<u8>>>,
}

impl MotorSink for Flaky {
    fn send(&mut self, byte: u8) -> Result<(), Error> {
        let mut a = self.attempts.lock().unwrap();
        a.push(byte);
        if a.len() > self.ok {
            Err(Error::Output(std::io::Error::other("unplugged")))
        } else {
            Ok(())
        }
    }
}

#[test]
fn a_failed_resend_sends_stop_and_is_reported() {
    let attempts = Arc::new(Mutex::new(Vec::new()));
    // start's stop and the set go through; the first resend fails.
    let sink = Flaky {
        ok: 2,
        attempts: attempts.clone(),
    };
    let k = Keepalive::with_period(sink, Duration::from_millis(10)).unwrap();
    k.set(FWD).unwrap();
    // Wait (generously) for the background resend to fail.
    for _ in 0..500 {
        if attempts.lock().unwrap().len() >= 4 {
            break;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    assert_eq!(*attempts.lock().unwrap(), [STOP_BYTE, FWD, FWD, STOP_BYTE]);
    // The error surfaces on the next set, nothing else is attempted...
    let err = k.set(FWD).unwrap_err();
    assert!(err.to_string().contains("unplugged"), "{err}");
    assert!(matches!(k.set(FWD), Err(Error::KeepaliveStopped)));
    assert_eq!(attempts.lock().unwrap().len(), 4);
    // ...and dropping tries stop once more.
    drop(k);
    assert_eq!(*attempts.lock().unwrap().last().unwrap(), STOP_BYTE);
}

#[test]
fn a_failed_set_sends_stop_and_returns_the_error() {
    let attempts = Arc::new(Mutex::new(Vec::new()));
    let sink = Flaky {
        ok: 1,
        attempts: attempts.clone(),
    };
    let k = Keepalive::with_period(sink, Duration::from_secs(3600)).unwrap();
    let err = k.set(FWD).unwrap_err();
    assert!(matches!(err, Error::Output(_)), "{err}");
    assert_eq!(*attempts.lock().unwrap(), [STOP_BYTE, FWD, STOP_BYTE]);
    assert!(matches!(k.set(FWD), Err(Error::KeepaliveStopped)));
}

#[test]
fn start_fails_when_the_first_stop_cannot_be_sent() {
    let sink = Flaky {
        ok: 0,
        attempts: Arc::default(),
    };
    assert!(matches!(Keepalive::start(sink), Err(Error::Output(_))));
    assert!(matches!(
        Keepalive::with_period(RecordingSink::new(), Duration::ZERO),
        Err(Error::Period { .. })
    ));
}

#[test]
fn a_manual_keepalive_resends_on_its_owners_clock_only() {
    let ms = Duration::from_millis;
    let wire = RecordingSink::new();
    let k = Keepalive::manual(wire.clone(), ms(100)).unwrap();
    k.set(FWD).unwrap();
    // Wall time passing changes nothing: there is no thread.
    std::thread::sleep(ms(250));
    assert_eq!(wire.bytes(), [STOP_BYTE, FWD]);
    k.tick(ms(99)).unwrap();
    assert_eq!(wire.len(), 2, "not due before a period");
    k.tick(ms(100)).unwrap();
    k.tick(ms(150)).unwrap();
    assert_eq!(wire.bytes(), [STOP_BYTE, FWD, FWD], "once per period");
    // Time never runs backwards: an older tick does not make the next resend early.
    k.tick(ms(10)).unwrap();
    k.tick(ms(199)).unwrap();
    assert_eq!(wire.len(), 3);
    k.set(0x11).unwrap();
    k.tick(ms(250)).unwrap();
    assert_eq!(
        wire.bytes(),
        [STOP_BYTE, FWD, FWD, 0x11],
        "a set restarts the period"
    );
    k.tick(ms(299)).unwrap();
    assert_eq!(wire.len(), 5);
    drop(k);
    assert_eq!(*wire.bytes().last().unwrap(), STOP_BYTE);
}

#[test]
fn try_stop_halts_and_gives_up_on_a_held_lock_instead_of_deadlocking() {
    let wire = RecordingSink::new();
    let k = Keepalive::with_period(wire.clone(), Duration::from_secs(3600)).unwrap();
    k.set(FWD).unwrap();
    let handle = k.stop_handle();
    assert!(handle.try_stop(Duration::from_millis(50)));
    assert_eq!(*wire.bytes().last().unwrap(), STOP_BYTE);
    assert!(matches!(k.set(FWD), Err(Error::Halted { .. })));

    /// A sink whose send asks the stop handle to stop while the keepalive's lock is held,
    /// as a panic hook would if the sink panicked.
    struct Reentrant(Arc<Mutex<Option<motor::StopHandle>>>, Arc<Mutex<Vec<bool>>>);
    impl MotorSink for Reentrant {
        fn send(&mut self, _: u8) -> Result<(), Error> {
            if let Some(h) = self.0.lock().unwrap().as_ref() {
                self.1
                    .lock()
                    .unwrap()
                    .push(h.try_stop(Duration::from_millis(20)));
            }
            Ok(())
        }
    }
    let slot = Arc::new(Mutex::new(None));
    let results = Arc::new(Mutex::new(Vec::new()));
    let k = Keepalive::with_period(
        Reentrant(slot.clone(), results.clone()),
        Duration::from_secs(3600),
    )
    .unwrap();
    *slot.lock().unwrap() = Some(k.stop_handle());
    k.set(FWD).unwrap();
    assert_eq!(*results.lock().unwrap(), [false], "gave up, no deadlock");
    *slot.lock().unwrap() = None;
}
