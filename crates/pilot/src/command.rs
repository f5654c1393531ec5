//! The command input: the one way to steer the loop besides the decider (the phone remote,
//! later others). It owns the rules no front end may forget:
//!
//! * **Expiry.** Manual speeds hold for [`CommandInput::expiry`] (300 ms) after they were
//!   given; then the robot stops until new ones come. The robot does not trust the sender
//!   to say stop: a lost connection, a locked phone or a crashed page all end in silence.
//! * **The guard.** In manual mode the decider still runs on every frame; while it is
//!   turning away from something close ([`Reason::Avoiding`]) or slowing for something not
//!   confirmed yet ([`Reason::Unconfirmed`]), the manual speeds lose their forward part
//!   (turning in place and reversing stay allowed). It can be turned off, never silently:
//!   [`Sent::guard`] says whether it is on and whether it cut.
//! * **Stopped** sends stop whatever the decider says.

use std::sync::{Arc, Mutex, PoisonError};
use std::time::{Duration, Instant};

use avoid::{Outcome, Reason, Speeds};

/// Who drives.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Mode {
    /// The decider.
    #[default]
    Auto,
    /// The manual speeds, while fresh; stop otherwise.
    Manual,
    /// Nobody: stop.
    Stopped,
}

impl Mode {
    pub const fn as_str(self) -> &'static str {
        match self {
            Mode::Auto => "auto",
            Mode::Manual => "manual",
            Mode::Stopped => "stopped",
        }
    }
}

/// What the loop sent on one frame, and why.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Sent {
    /// The wheel speeds sent.
    pub speeds: Speeds,
    /// The mode in force.
    pub mode: Mode,
    /// The guard: on (manual mode only), and whether it cut the forward speed this frame.
    pub guard: Guard,
    /// Manual mode with no fresh command: stopped by expiry.
    pub expired: bool,
}

/// The guard's state on one frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Guard {
    pub on: bool,
    pub cut: bool,
}

impl Sent {
    /// The decider's speeds, no command input.
    pub fn auto(outcome: &Outcome) -> Self {
        Self {
            speeds: outcome.speeds,
            mode: Mode::Auto,
            guard: Guard::default(),
            expired: false,
        }
    }

    /// The byte's label: the decision in auto mode, else `manual` or `stop`.
    pub fn label(&self, outcome: &Outcome) -> &'static str {
        match self.mode {
            Mode::Auto => outcome.decision.as_str(),
            Mode::Manual if !self.expired && self.speeds != Speeds::STOP => "manual",
            _ => "stop",
        }
    }
}

#[derive(Debug)]
struct Inner {
    mode: Mode,
    manual: Option<(Speeds, Instant)>,
    guard: bool,
}

/// The shared command input: clone it for every front end; the loop reads it once a frame.
#[derive(Debug, Clone)]
pub struct CommandInput {
    inner: Arc<Mutex<Inner>>,
    expiry: Duration,
}

impl Default for CommandInput {
    fn default() -> Self {
        Self::new(Duration::from_millis(300))
    }
}

impl CommandInput {
    /// Auto mode, the guard on; manual speeds expire `expiry` after they were given.
    pub fn new(expiry: Duration) -> Self {
        Self {
            inner: Arc::new(Mutex::new(Inner {
                mode: Mode::Auto,
                manual: None,
                guard: true,
            })),
            expiry,
        }
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, Inner> {
        self.inner.lock().unwrap_or_else(PoisonError::into_inner)
    }

    /// How long manual speeds hold.
    pub fn expiry(&self) -> Duration {
        self.expiry
    }

    /// Switches mode; leaving or entering manual forgets the last manual speeds.
    pub fn set_mode(&self, mode: Mode) {
        let mut i = self.lock();
        if i.mode != mode {
            i.manual = None;
        }
        i.mode = mode;
    }

    pub fn mode(&self) -> Mode {
        self.lock().mode
    }

    /// Manual speeds, given now (they count in manual mode only). Out-of-range speeds are
    /// clamped to the protocol's -8..=7.
    pub fn drive(&self, speeds: Speeds) {
        self.drive_at(speeds, Instant::now());
    }

    /// [`drive`](Self::drive) with the time it was given (for tests).
    pub fn drive_at(&self, speeds: Speeds, at: Instant) {
        let clamp = |v: i8| v.clamp(-8, 7);
        let s = Speeds {
            left: clamp(speeds.left),
            right: clamp(speeds.right),
        };
        self.lock().manual = Some((s, at));
    }

    /// Turns the guard on or off.
    pub fn set_guard(&self, on: bool) {
        self.lock().guard = on;
    }

    pub fn guard(&self) -> bool {
        self.lock().guard
    }

    /// What to send for this frame, given the decider's `outcome`, at `now`.
    pub fn resolve(&self, outcome: &Outcome, now: Instant) -> Sent {
        let i = self.lock();
        match i.mode {
            Mode::Auto => Sent::auto(outcome),
            Mode::Stopped => Sent {
                speeds: Speeds::STOP,
                mode: Mode::Stopped,
                guard: Guard::default(),
                expired: false,
            },
            Mode::Manual => {
                let fresh = i
                    .manual
                    .filter(|&(_, at)| now.saturating_duration_since(at) < self.expiry);
                let mut guard = Guard {
                    on: i.guard,
                    cut: false,
                };
                let speeds = match fresh {
                    None => Speeds::STOP,
                    Some((s, _)) if i.guard && guard_trips(outcome) => {
                        let cut = without_forward(s);
                        guard.cut = cut != s;
                        cut
                    }
                    Some((s, _)) => s,
                };
                Sent {
                    speeds,
                    mode: Mode::Manual,
                    guard,
                    expired: fresh.is_none(),
                }
            }
        }
    }
}

/// The decider sees something close ahead: turning away from it, or slowing for it.
fn guard_trips(outcome: &Outcome) -> bool {
    matches!(outcome.reason, Reason::Avoiding | Reason::Unconfirmed)
}

/// `s` without its forward part: the mean of the two wheels, where positive, is taken off
/// both (so a forward curve becomes a turn in place; reversing is kept).
fn without_forward(s: Speeds) -> Speeds {
    let (l, r) = (i16::from(s.left), i16::from(s.right));
    let forward = (l + r).max(0) / 2;
    let c = |v: i16| (v - forward).clamp(-8, 7) as i8;
    Speeds {
        left: c(l),
        right: c(r),
    }
}
