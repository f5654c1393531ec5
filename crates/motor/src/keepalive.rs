//! Resending the current byte, and stopping on the way out.
//!
//! The original controller holds the last speed until the next byte, forever: a host that
//! crashes mid-turn leaves the robot turning. Ours stops after 500 ms without a byte, which
//! is only safe if a healthy host sends more often than that. [`Keepalive`] owns the sink,
//! resends the current byte from a background thread at least every period (default
//! [`KEEPALIVE_PERIOD`], 100 ms), and sends stop when it is dropped, when a send fails, and
//! when a [`StopHandle`] (for a Ctrl-C handler) asks.
//!
//! The period runs on the wall clock in a background thread ([`Keepalive::start`]), or on the
//! owner's clock ([`Keepalive::manual`]): then there is no thread and [`Keepalive::tick`]
//! resends when the owner's time says a period has passed. A simulation uses the latter, so
//! that what reaches its motors depends on simulated time only, never on how fast the host
//! runs.

use std::sync::{Arc, Condvar, Mutex, MutexGuard, PoisonError};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use crate::protocol::{Command, KEEPALIVE_PERIOD, NibbleOrder, STOP_BYTE};
use crate::sink::{Error, MotorSink};

struct State {
    sink: Box<dyn MotorSink + Send>,
    /// The byte resent every period.
    current: u8,
    /// The keepalive's time: the wall clock, or the owner's.
    clock: Clock,
    /// When the last byte went out, on `clock`.
    last_send: Duration,
    /// The error that stopped the thread, until `set` reports it.
    failed: Option<Error>,
    /// A send has failed: the thread is gone and nothing but stop is attempted.
    dead: bool,
    /// A stop handle fired: only stop may be sent.
    halted: bool,
    /// Drop asked the thread to end.
    shutdown: bool,
}

/// Where a keepalive's time comes from.
#[derive(Debug, Clone, Copy)]
enum Clock {
    /// Time since this instant.
    Wall(Instant),
    /// The time the owner last gave [`Keepalive::tick`].
    Manual(Duration),
}

impl State {
    fn now(&self) -> Duration {
        match self.clock {
            Clock::Wall(origin) => origin.elapsed(),
            Clock::Manual(now) => now,
        }
    }

    /// Sends `byte`; on failure sends stop (best effort: the wire is probably gone) and marks
    /// the keepalive dead.
    fn send(&mut self, byte: u8) -> Result<(), Error> {
        match self.sink.send(byte) {
            Ok(()) => {
                self.last_send = self.now();
                Ok(())
            }
            Err(e) => {
                let _ = self.sink.send(STOP_BYTE);
                self.current = STOP_BYTE;
                self.dead = true;
                Err(e)
            }
        }
    }
}

struct Shared {
    state: Mutex<State>,
    wake: Condvar,
}

impl Shared {
    fn lock(&self) -> MutexGuard<'_, State> {
        // A panic elsewhere must not keep the motors from being stopped.
        self.state.lock().unwrap_or_else(PoisonError::into_inner)
    }
}

/// Owns a sink and keeps the current byte flowing; see the module docs.
///
/// ```
/// use motor::{Command, Keepalive, NibbleOrder, RecordingSink, STOP_BYTE};
///
/// let wire = RecordingSink::new();
/// let keepalive = Keepalive::start(wire.clone()).unwrap();
/// keepalive.set_command(Command::new(7, 7).unwrap(), NibbleOrder::LeftRight).unwrap();
/// drop(keepalive);
/// let bytes = wire.bytes();
/// assert_eq!(bytes[0], STOP_BYTE); // start: a known state
/// assert_eq!(bytes[1], 0x77);
/// assert_eq!(*bytes.last().unwrap(), STOP_BYTE); // drop: stop
/// ```
pub struct Keepalive {
    shared: Arc<Shared>,
    period: Duration,
    thread: Option<JoinHandle<()>>,
}

impl std::fmt::Debug for Keepalive {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Keepalive")
            .field("period", &self.period)
            .field("current", &self.current())
            .finish_non_exhaustive()
    }
}

impl Keepalive {
    /// Takes `sink`, sends stop to put the controller in a known state, and starts resending
    /// every [`KEEPALIVE_PERIOD`].
    pub fn start<S: MotorSink + Send + 'static>(sink: S) -> Result<Keepalive, Error> {
        Self::with_period(sink, KEEPALIVE_PERIOD)
    }

    /// [`start`](Self::start) with another resend period; positive.
    pub fn with_period<S: MotorSink + Send + 'static>(
        sink: S,
        period: Duration,
    ) -> Result<Keepalive, Error> {
        let shared = Self::first_stop(sink, period, Clock::Wall(Instant::now()))?;
        let for_thread = Arc::clone(&shared);
        let thread = std::thread::Builder::new()
            .name("motor-keepalive".into())
            .spawn(move || resend(&for_thread, period))
            .map_err(Error::Output)?;
        Ok(Keepalive {
            shared,
            period,
            thread: Some(thread),
        })
    }

    /// A keepalive on the owner's clock: sends stop (at time zero) and starts no thread;
    /// [`tick`](Self::tick) resends the current byte once `period` has passed since the last
    /// send. Everything else behaves as with [`start`](Self::start).
    ///
    /// ```
    /// use std::time::Duration;
    /// use motor::{Keepalive, RecordingSink};
    ///
    /// let wire = RecordingSink::new();
    /// let k = Keepalive::manual(wire.clone(), Duration::from_millis(100)).unwrap();
    /// k.set(0x77).unwrap();
    /// k.tick(Duration::from_millis(99)).unwrap(); // not due yet
    /// k.tick(Duration::from_millis(100)).unwrap(); // resent
    /// assert_eq!(wire.bytes(), [0x00, 0x77, 0x77]);
    /// ```
    pub fn manual<S: MotorSink + Send + 'static>(
        sink: S,
        period: Duration,
    ) -> Result<Keepalive, Error> {
        let shared = Self::first_stop(sink, period, Clock::Manual(Duration::ZERO))?;
        Ok(Keepalive {
            shared,
            period,
            thread: None,
        })
    }

    fn first_stop<S: MotorSink + Send + 'static>(
        sink: S,
        period: Duration,
        clock: Clock,
    ) -> Result<Arc<Shared>, Error> {
        if period.is_zero() {
            return Err(Error::Period { period });
        }
        let mut state = State {
            sink: Box::new(sink),
            current: STOP_BYTE,
            clock,
            last_send: Duration::ZERO,
            failed: None,
            dead: false,
            halted: false,
            shutdown: false,
        };
        state.send(STOP_BYTE)?;
        Ok(Arc::new(Shared {
            state: Mutex::new(state),
            wake: Condvar::new(),
        }))
    }

    /// Advances a [`manual`](Self::manual) keepalive's clock to `now` (time only moves
    /// forward) and resends the current byte if a period has passed since the last send. A
    /// keepalive on the wall clock ignores it. Fails as [`set`](Self::set) does.
    pub fn tick(&self, now: Duration) -> Result<(), Error> {
        let mut st = self.shared.lock();
        let Clock::Manual(t) = st.clock else {
            return Ok(());
        };
        st.clock = Clock::Manual(t.max(now));
        if st.dead || st.shutdown {
            return Ok(());
        }
        if st.now() >= st.last_send + self.period {
            let byte = st.current;
            st.send(byte)?;
        }
        Ok(())
    }

    /// Sends `byte` now and resends it from then on.
    ///
    /// Fails with the error that stopped the resending if a background send failed (once;
    /// then [`Error::KeepaliveStopped`]), with [`Error::Halted`] after a stop handle fired
    /// (unless `byte` is stop), or with the sink's error, after sending stop.
    pub fn set(&self, byte: u8) -> Result<(), Error> {
        let mut st = self.shared.lock();
        if let Some(e) = st.failed.take() {
            return Err(e);
        }
        if st.dead {
            return Err(Error::KeepaliveStopped);
        }
        if st.halted && byte != STOP_BYTE {
            return Err(Error::Halted { byte });
        }
        st.current = byte;
        let sent = st.send(byte);
        drop(st);
        // Restart the thread's wait from this send.
        self.shared.wake.notify_all();
        sent
    }

    /// [`set`](Self::set) with the byte of `command` in `order`.
    pub fn set_command(&self, command: Command, order: NibbleOrder) -> Result<(), Error> {
        self.set(command.encode(order))
    }

    /// Sends stop now and keeps resending it (the keepalive stays usable).
    pub fn stop(&self) -> Result<(), Error> {
        self.set(STOP_BYTE)
    }

    /// The byte being resent.
    pub fn current(&self) -> u8 {
        self.shared.lock().current
    }

    /// The resend period.
    pub fn period(&self) -> Duration {
        self.period
    }

    /// A handle that can stop the motors from another thread, e.g. a Ctrl-C handler.
    pub fn stop_handle(&self) -> StopHandle {
        StopHandle {
            shared: Arc::clone(&self.shared),
        }
    }

    /// Ends the resending, sends stop and reports whether that worked (dropping does the
    /// same and ignores the result).
    pub fn shutdown(mut self) -> Result<(), Error> {
        self.finish()
    }

    fn finish(&mut self) -> Result<(), Error> {
        if self.shared.lock().shutdown {
            return Ok(());
        }
        self.shared.lock().shutdown = true;
        self.shared.wake.notify_all();
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
        }
        let mut st = self.shared.lock();
        st.current = STOP_BYTE;
        let res = st.sink.send(STOP_BYTE);
        match st.failed.take() {
            Some(e) => Err(e),
            None => res,
        }
    }
}

impl Drop for Keepalive {
    fn drop(&mut self) {
        let _ = self.finish();
    }
}

/// Stops the motors of a [`Keepalive`] from anywhere; cheap to clone.
///
/// After [`stop`](Self::stop) the keepalive resends only stop and refuses other bytes with
/// [`Error::Halted`], so a main loop that has not noticed Ctrl-C yet cannot restart the
/// motors. It takes a lock and writes to the sink, so call it from a handler that runs on an
/// ordinary thread (as the `ctrlc` crate's does), not from a raw signal handler.
#[derive(Clone)]
pub struct StopHandle {
    shared: Arc<Shared>,
}

impl std::fmt::Debug for StopHandle {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("StopHandle").finish_non_exhaustive()
    }
}

impl StopHandle {
    /// Sends stop now, and from now on only stop.
    pub fn stop(&self) -> Result<(), Error> {
        let mut st = self.shared.lock();
        st.halted = true;
        st.current = STOP_BYTE;
        if st.dead {
            // The thread has already sent stop after the failure; try once more anyway.
            return st.sink.send(STOP_BYTE);
        }
        let sent = st.send(STOP_BYTE);
        drop(st);
        self.shared.wake.notify_all();
        sent
    }

    /// [`stop`](Self::stop) for a panic hook: the lock is only tried, for up to `within`, so
    /// that a hook running on a thread that holds it (a panic inside a sink) cannot deadlock.
    /// Returns whether stop was sent.
    pub fn try_stop(&self, within: Duration) -> bool {
        let deadline = Instant::now() + within;
        loop {
            let guard = match self.shared.state.try_lock() {
                Ok(g) => Some(g),
                Err(std::sync::TryLockError::Poisoned(p)) => Some(p.into_inner()),
                Err(std::sync::TryLockError::WouldBlock) => None,
            };
            if let Some(mut st) = guard {
                st.halted = true;
                st.current = STOP_BYTE;
                let sent = st.sink.send(STOP_BYTE).is_ok();
                drop(st);
                self.shared.wake.notify_all();
                return sent;
            }
            if Instant::now() >= deadline {
                return false;
            }
            std::thread::sleep(Duration::from_millis(1));
        }
    }
}

/// The background thread: resend `current` whenever `period` has passed since the last send.
fn resend(shared: &Shared, period: Duration) {
    let mut st = shared.lock();
    loop {
        if st.shutdown || st.dead {
            return;
        }
        let due = st.last_send + period;
        let now = st.now();
        if now >= due {
            let byte = st.current;
            if let Err(e) = st.send(byte) {
                st.failed = Some(e);
                return;
            }
        } else {
            st = shared
                .wake
                .wait_timeout(st, due - now)
                .unwrap_or_else(PoisonError::into_inner)
                .0;
        }
    }
}
