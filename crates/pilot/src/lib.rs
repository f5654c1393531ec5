//! The loop shared by `run` and `sim`: pairs in, one motor byte per pair out.
//!
//! It knows a [`FrameSource`], a [`Perception`] (matching, or the simulator's ground truth),
//! a [`Decider`], optionally an obstacle [`Memory`], and [`Motors`] (a keepalive over a sink
//! that can be reopened). Nothing in it knows whether the pairs come from cameras, a
//! recording or the simulator.
//!
//! What watches the loop is a [`Tap`] (the recorder, [`RecordTap`]; the binary's preview):
//! each gets every frame's results ([`FrameReport`]) *after* that frame's byte was sent.
//! What steers it besides the decider goes through the [`CommandInput`] (mode auto, manual
//! or stopped; manual speeds that expire; the guard), which owns expiry and the guard so
//! that no front end can forget them.
//!
//! Safety rules, in order of precedence:
//! * no new pair for [`Options::stall`] (200 ms on the wall clock): stop byte, keep trying;
//! * a lost camera: stop byte, reopen with backoff while the motors stay stopped;
//! * a motor port error: reopen it with backoff (the firmware's own failsafe stops the
//!   motors meanwhile); a decision is only ever sent on a fresh pair;
//! * the end of a replay, a fatal source error and a signal: stop byte, then return (a
//!   signal handler and the panic hook stop the motors themselves first, see [`Stopper`]).
//!
//! Each fault is logged once when it starts and once when it ends, never per frame.
//!
//! [`simulate`] closes the loop through the simulator, for the binary's `sim` and Python.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, PoisonError};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, anyhow};
use avoid::floor::{FloorDetector, GrayView};
use avoid::memory::ObstacleMemory;
use avoid::{Decider, DisparityView, Senses, Speeds};
use camera::{FrameSource, GrayFrame, Recovery, StereoPair};
use motor::{Command, Keepalive, MotorSink, NibbleOrder, STOP_BYTE, StopHandle};
use stereo::DisparityMap;

mod command;
pub mod simulate;
mod tap;

pub use command::{CommandInput, Mode, Sent};
pub use tap::{
    Detached, FrameReport, Health, RECORD_COLUMNS, RecordTap, Snapshot, StatusLine, Tap, Tick,
};

/// An error that is stereopilot's fault, not the input's (the binary exits with 1).
#[derive(Debug, thiserror::Error)]
#[error("internal error: {0}")]
pub struct Internal(pub String);

/// Standard output was closed by its reader (`| head`): the program ends quietly.
#[derive(Debug, thiserror::Error)]
#[error("standard output closed")]
pub struct StdoutClosed;

/// The error and its causes on one line, skipping causes whose text the line already holds
/// (many errors print their source themselves).
pub fn one_line(e: &anyhow::Error) -> String {
    let mut line = String::new();
    for cause in e.chain() {
        let text = cause.to_string();
        if line.contains(&text) {
            continue;
        }
        if !line.is_empty() {
            line.push_str(": ");
        }
        line.push_str(&text);
    }
    line.replace('\n', " ")
}

/// What turns a pair into the disparity map the decision looks at.
pub trait Perception {
    /// Computes the map for `pair` (left-image disparities); returns the milliseconds spent.
    fn perceive(&mut self, pair: &StereoPair) -> Result<f64>;
    /// The map of the last pair perceived.
    fn map(&self) -> &DisparityMap;
    /// One past the largest disparity the maps can hold.
    fn max_disp(&self) -> f32;
    /// The images the last map was computed from (rectified, if rectification is on).
    fn images<'a>(&'a self, pair: &'a StereoPair) -> (&'a GrayFrame, &'a GrayFrame);
}

/// An obstacle memory as the loop uses it: fed every map, the left image it came from and
/// the commanded motion since the previous one, it answers what the decider needs beyond
/// the map ([`Senses`]).
pub trait Memory {
    /// `speeds` were commanded for the `dt_s` seconds before this map.
    fn update(
        &mut self,
        map: &DisparityView<'_>,
        left: &GrayFrame,
        speeds: Speeds,
        dt_s: f32,
    ) -> Senses<'_>;

    /// The obstacle memory's grid, for taps that draw it (`None`: not a grid memory).
    fn grid(&self) -> Option<&ObstacleMemory> {
        None
    }
}

/// The decision carried by the byte being sent, for sinks that print it (dry run).
#[derive(Debug, Clone)]
pub struct Label {
    text: Arc<Mutex<String>>,
    order: NibbleOrder,
}

impl Label {
    pub fn new(order: NibbleOrder) -> Self {
        Self {
            text: Arc::new(Mutex::new("stop".into())),
            order,
        }
    }

    fn set(&self, label: &str) {
        let mut l = self.text.lock().unwrap_or_else(PoisonError::into_inner);
        l.clear();
        l.push_str(label);
    }

    fn get(&self) -> String {
        self.text
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .clone()
    }
}

/// The obstacle memory behind the loop's [`Memory`] hook, with the floor's appearance as a
/// second sensor: dead reckoning with the commanded speeds, then the new map and the floor
/// detector's view of the left image, then what it remembers and knows free.
pub struct Remembering {
    memory: ObstacleMemory,
    floor: Option<FloorDetector>,
    out: Vec<f32>,
}

/// How far the decider looks for ground known free: ahead (to creep) and around (to turn).
const FREE_AHEAD_M: f32 = 1.0;
const FREE_AROUND_M: f32 = 1.5;
/// An empty map is not blindness when the floor's appearance sees floor this far ahead, at
/// least, over the robot's path: a plain wall it sees end the floor 0.3 m ahead or more is
/// remembered and avoided like any obstacle, not turned from blind.
const SEES_FLOOR_M: f32 = 0.3;
/// Directions tried for the most ground known free: every 30 degrees.
const FREE_DIRECTIONS: usize = 12;

impl Remembering {
    /// A memory deciding for `regions` regions, with the floor detector if given.
    pub fn new(memory: ObstacleMemory, floor: Option<FloorDetector>, regions: usize) -> Self {
        Self {
            memory,
            floor,
            out: vec![-1.0; regions],
        }
    }
}

impl Memory for Remembering {
    fn update(
        &mut self,
        map: &DisparityView<'_>,
        left: &GrayFrame,
        speeds: Speeds,
        dt_s: f32,
    ) -> Senses<'_> {
        self.memory.advance(speeds, dt_s);
        let sees_floor = match &mut self.floor {
            Some(f) => {
                let m = self.memory.params().motion.motion(speeds, dt_s.max(0.0));
                f.advance(m.distance_m, m.rotation_rad);
                let image = GrayView::new(left.data(), left.width(), left.height(), left.stride())
                    .expect("a GrayFrame is always a valid image");
                let step = f.params().step;
                let ends = f.observe(&image, Some(map));
                self.memory.observe_with_floor(map, ends, step);
                f.sees_floor_ahead(self.memory.params().corridor_m, SEES_FLOOR_M)
            }
            None => {
                self.memory.observe(map);
                false
            }
        };
        self.memory.remembered_for(map, &mut self.out);
        let near = self.memory.nearest_floor_m(map.height());
        Senses {
            remembered: &self.out,
            free_ahead_m: self.memory.free_along(0.0, near, FREE_AHEAD_M),
            freest: self.memory.freest(FREE_DIRECTIONS, near, FREE_AROUND_M),
            heading_rad: self.memory.pose().heading_rad,
            sees_floor,
        }
    }

    fn grid(&self) -> Option<&ObstacleMemory> {
        Some(&self.memory)
    }
}

/// A sink factory: opens (or reopens) the motor port.
pub type OpenSink = Box<dyn FnMut() -> Result<Box<dyn MotorSink + Send>, motor::Error>>;

/// Which clock the loop's timers run on: the stall timer, the keepalive's resends, the
/// status line, the preview and the reopen backoffs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Clock {
    /// The wall clock (`run`: cameras, videos, replays).
    #[default]
    Wall,
    /// The pairs' own timestamps (`sim`): time passes only as the source delivers pairs, so
    /// a run does the same on any machine at any load, however long a frame takes to render
    /// and match. Such a source cannot stall (its pairs are its clock: it must deliver them
    /// at least every [`Options::stall`] of its own time), the keepalive resends on this
    /// clock (no thread), and a lost source is retried at once (waiting would never end).
    Source,
}

/// The loop's time on its [`Clock`].
struct Timers {
    clock: Clock,
    origin: Instant,
    /// The latest pair timestamp seen.
    source: Duration,
}

impl Timers {
    fn new(clock: Clock) -> Self {
        Self {
            clock,
            origin: Instant::now(),
            source: Duration::ZERO,
        }
    }

    fn now(&self) -> Duration {
        match self.clock {
            Clock::Wall => self.origin.elapsed(),
            Clock::Source => self.source,
        }
    }

    fn saw(&mut self, timestamp: Duration) {
        self.source = self.source.max(timestamp);
    }
}

/// Stops the motors from another thread (a signal handler) or from a panic hook, whichever
/// port is open by then; cheap to clone.
#[derive(Clone, Default)]
pub struct Stopper {
    slot: Arc<Mutex<Option<StopHandle>>>,
    /// The dry-run label to show on the stop byte.
    label: Option<Label>,
}

impl Stopper {
    /// Points the stopper at `handle` (`None`: nothing to stop).
    pub fn set(&self, handle: Option<StopHandle>) {
        *self.slot.lock().unwrap_or_else(PoisonError::into_inner) = handle;
    }

    /// Sends stop now; from then on the keepalive refuses every other byte.
    pub fn stop(&self) {
        if let Some(l) = &self.label {
            l.set("stop");
        }
        if let Some(h) = self
            .slot
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .as_ref()
        {
            let _ = h.stop();
        }
    }

    /// [`stop`](Self::stop) for a panic hook: locks are only tried, for up to `within` in
    /// all, so that a panic on a thread holding one cannot deadlock. Whether stop was sent.
    pub fn try_stop(&self, within: Duration) -> bool {
        let deadline = Instant::now() + within;
        if let Some(l) = &self.label
            && let Ok(mut text) = l.text.try_lock()
        {
            text.clear();
            text.push_str("stop");
        }
        loop {
            match self.slot.try_lock() {
                Ok(slot) => {
                    return slot.as_ref().is_some_and(|h| {
                        h.try_stop(deadline.saturating_duration_since(Instant::now()))
                    });
                }
                Err(std::sync::TryLockError::Poisoned(p)) => {
                    return p.into_inner().as_ref().is_some_and(|h| {
                        h.try_stop(deadline.saturating_duration_since(Instant::now()))
                    });
                }
                Err(std::sync::TryLockError::WouldBlock) if Instant::now() < deadline => {
                    std::thread::sleep(Duration::from_millis(1));
                }
                Err(std::sync::TryLockError::WouldBlock) => return false,
            }
        }
    }
}

/// The motors: a [`Keepalive`] over a sink that is reopened with backoff when it fails.
pub struct Motors {
    open: OpenSink,
    clock: Clock,
    keepalive: Option<Keepalive>,
    /// On the loop's clock.
    retry_at: Duration,
    backoff: Duration,
    label: Label,
    stopper: Stopper,
    reopens: u64,
    /// The dry-run output was closed by its reader (`| head`): the run is over.
    closed: bool,
}

const BACKOFF_MIN: Duration = Duration::from_millis(100);
const BACKOFF_MAX: Duration = Duration::from_secs(2);

impl Motors {
    /// Opens the sink once (an error here is a configuration error) and starts the
    /// keepalive, which sends stop first; its resends run on `clock` (see [`Clock`]).
    pub fn open(mut open: OpenSink, label: Label, clock: Clock) -> Result<Self> {
        let keepalive = start_keepalive(open()?, clock)?;
        let stopper = Stopper {
            label: Some(label.clone()),
            ..Stopper::default()
        };
        stopper.set(Some(keepalive.stop_handle()));
        Ok(Self {
            open,
            clock,
            keepalive: Some(keepalive),
            retry_at: Duration::ZERO,
            backoff: BACKOFF_MIN,
            label,
            stopper,
            reopens: 0,
            closed: false,
        })
    }

    /// What a signal handler or a panic hook calls to stop the motors at once.
    pub fn stopper(&self) -> Stopper {
        self.stopper.clone()
    }

    /// Sends `byte` (labelled for display) at `now` on the loop's clock. Port errors are
    /// logged and lead to a reopen; they do not end the run.
    fn send(&mut self, byte: u8, label: &str, now: Duration, log: &mut dyn FnMut(&str)) {
        self.label.set(label);
        if self.closed {
            return;
        }
        if self.keepalive.is_none() {
            if now < self.retry_at {
                return;
            }
            match (self.open)()
                .map_err(anyhow::Error::from)
                .and_then(|s| start_keepalive(s, self.clock))
            {
                Ok(k) => {
                    self.stopper.set(Some(k.stop_handle()));
                    self.keepalive = Some(k);
                    self.backoff = BACKOFF_MIN;
                    self.reopens += 1;
                    log("motor port reopened");
                }
                Err(_) => {
                    self.retry_at = now + self.backoff;
                    self.backoff = (self.backoff * 2).min(BACKOFF_MAX);
                    return;
                }
            }
        }
        let k = self.keepalive.as_ref().expect("opened above");
        match k.tick(now).and_then(|()| k.set(byte)) {
            Ok(()) => {}
            // A signal got there first; the loop is about to end.
            Err(motor::Error::Halted { .. }) => {}
            Err(e) => self.failed(e, now, log),
        }
    }

    /// Lets a keepalive on the loop's clock resend when a period has passed by `now`.
    fn tick(&mut self, now: Duration, log: &mut dyn FnMut(&str)) {
        if let Some(k) = &self.keepalive
            && let Err(e) = k.tick(now)
        {
            self.failed(e, now, log);
        }
    }

    fn failed(&mut self, e: motor::Error, now: Duration, log: &mut dyn FnMut(&str)) {
        if let motor::Error::Output(io) = &e
            && io.kind() == std::io::ErrorKind::BrokenPipe
        {
            self.closed = true;
            return;
        }
        log(&format!(
            "motor port failed: {}; reopening (the firmware failsafe stops the motors)",
            one_line(&anyhow!(e))
        ));
        self.keepalive = None;
        self.stopper.set(None);
        self.retry_at = now + self.backoff;
    }

    /// Sends the stop byte.
    fn stop(&mut self, why: &str, now: Duration, log: &mut dyn FnMut(&str)) {
        self.send(STOP_BYTE, why, now, log);
    }

    /// How often the port was reopened.
    pub fn reopens(&self) -> u64 {
        self.reopens
    }

    /// Stops the keepalive; it sends a final stop byte.
    pub fn shutdown(mut self) -> Result<()> {
        self.stopper.set(None);
        self.label.set("stop");
        match self.keepalive.take() {
            Some(k) => k.shutdown().context("sending the final stop byte"),
            None => Ok(()),
        }
    }
}

fn start_keepalive(sink: Box<dyn MotorSink + Send>, clock: Clock) -> Result<Keepalive> {
    Ok(match clock {
        Clock::Wall => Keepalive::start(sink)?,
        Clock::Source => Keepalive::manual(sink, motor::KEEPALIVE_PERIOD)?,
    })
}

/// A dry-run sink: one line per byte on stdout, the byte in hex, the decision it carries
/// and the speeds.
pub struct EchoSink<W> {
    out: W,
    label: Label,
}

impl<W: std::io::Write> EchoSink<W> {
    pub fn new(out: W, label: Label) -> Self {
        Self { out, label }
    }
}

impl<W: std::io::Write> MotorSink for EchoSink<W> {
    fn send(&mut self, byte: u8) -> Result<(), motor::Error> {
        let c = Command::decode(byte, self.label.order);
        let label = self.label.get();
        writeln!(self.out, "{byte:#04x} {label:<8} {c}").map_err(motor::Error::Output)?;
        self.out.flush().map_err(motor::Error::Output)
    }
}

/// What the loop does besides deciding.
pub struct Options {
    /// Stop the motors when no pair came for this long (200 ms).
    pub stall: Duration,
    /// What watches every frame (recorder, preview, ...), in this order; finished when the
    /// loop ends.
    pub taps: Vec<Box<dyn Tap>>,
    /// What may override the decider's speeds (`None`: the decider drives).
    pub command: Option<CommandInput>,
    /// Motor byte nibble order.
    pub order: NibbleOrder,
    /// The clock of every timer above (and of the motors' keepalive: open them on the same).
    pub clock: Clock,
    /// Set by a signal handler.
    pub interrupted: Arc<AtomicBool>,
}

impl Options {
    pub fn new(order: NibbleOrder) -> Self {
        Self {
            stall: Duration::from_millis(200),
            taps: Vec::new(),
            command: None,
            order,
            clock: Clock::Wall,
            interrupted: Arc::new(AtomicBool::new(false)),
        }
    }
}

/// How the loop ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum End {
    /// The source ran out (a replay or a simulation).
    Finished,
    /// A signal (Ctrl-C, SIGTERM, SIGHUP, SIGQUIT).
    Interrupted,
}

/// Figures of one run.
#[derive(Debug, Clone, Default)]
pub struct Summary {
    pub pairs: u64,
    pub match_ms: Vec<f64>,
    /// Per pair: time from delivery to the byte written, minus matching.
    pub overhead_ms: Vec<f64>,
    /// Per pair: capture (or delivery) to the byte written.
    pub latency_ms: Vec<f64>,
    pub stalls: u64,
    pub source_reopens: u64,
    pub motor_reopens: u64,
    pub corrupt: u64,
    /// Bytes sent per label: forward, left, right, stop (the decider's, in auto mode; an
    /// expired or stopped manual command) and manual.
    pub sent: [u64; 5],
    pub seconds: f64,
}

fn median(v: &[f64]) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    s[s.len() / 2]
}

impl Summary {
    pub fn median_match_ms(&self) -> f64 {
        median(&self.match_ms)
    }
    pub fn median_overhead_ms(&self) -> f64 {
        median(&self.overhead_ms)
    }
    pub fn median_latency_ms(&self) -> f64 {
        median(&self.latency_ms)
    }

    /// The closing line printed after a run.
    pub fn line(&self) -> String {
        format!(
            "{} pairs in {:.1} s; median matching {:.2} ms, loop overhead {:.2} ms, latency {:.2} ms; \
             forward/left/right/stop/manual {}/{}/{}/{}/{}; stalls {}, camera reopens {}, motor reopens {}, corrupt frames {}",
            self.pairs,
            self.seconds,
            self.median_match_ms(),
            self.median_overhead_ms(),
            self.median_latency_ms(),
            self.sent[0],
            self.sent[1],
            self.sent[2],
            self.sent[3],
            self.sent[4],
            self.stalls,
            self.source_reopens,
            self.motor_reopens,
            self.corrupt
        )
    }
}

/// The labels [`Summary::sent`] counts, in its order.
const LABELS: [&str; 5] = ["forward", "left", "right", "stop", "manual"];

/// The loop. Returns how it ended and its figures; errors are fatal source or
/// configuration errors (the motors are stopped before returning either way).
#[allow(clippy::too_many_arguments)]
pub fn run_loop(
    source: &mut dyn FrameSource,
    perception: &mut dyn Perception,
    decider: &mut Decider,
    mut memory: Option<&mut dyn Memory>,
    motors: &mut Motors,
    opts: &mut Options,
    log: &mut dyn FnMut(&str),
) -> Result<(End, Summary)> {
    let started = Instant::now();
    let mut clock = Timers::new(opts.clock);
    let mut summary = Summary::default();
    let mut last_pair_at = clock.now();
    let mut stalled = false;
    let mut lost: Option<(Duration, Duration, u64)> = None; // next try, backoff, attempts
    let mut corrupt_logged = false;
    let mut last_motion: Option<(Duration, Speeds)> = None;
    let mut remembered: Vec<f32> = Vec::new();
    let tick = Duration::from_millis(100);

    let result = loop {
        if opts.interrupted.load(Ordering::SeqCst) {
            break Ok(End::Interrupted);
        }
        motors.tick(clock.now(), log);
        let turn = Tick {
            now: clock.now(),
            health: if lost.is_some() {
                Health::CameraLost
            } else if stalled {
                Health::Stalled
            } else {
                Health::Running
            },
            source: source.stats(),
        };
        if let Err(e) = opts.taps.iter_mut().try_for_each(|t| t.tick(&turn)) {
            break Err(e);
        }

        if let Some((next_try, backoff, attempts)) = lost.as_mut() {
            let now = clock.now();
            if opts.clock == Clock::Wall && now < *next_try {
                std::thread::sleep((*next_try - now).min(tick));
                continue;
            }
            *attempts += 1;
            match source.reopen() {
                Ok(()) => {
                    log(&format!("camera back after {} reopen attempt(s)", attempts));
                    summary.source_reopens += 1;
                    lost = None;
                    last_pair_at = clock.now();
                }
                Err(e) if e.recovery() == Recovery::Reopen => {
                    *next_try = clock.now() + *backoff;
                    *backoff = (*backoff * 2).min(BACKOFF_MAX);
                }
                Err(e) => break Err(anyhow!(e).context("reopening the cameras")),
            }
            continue;
        }

        let wait = if stalled {
            tick
        } else {
            opts.stall
                .saturating_sub(clock.now().saturating_sub(last_pair_at))
                .clamp(Duration::from_millis(1), tick)
        };
        match source.next_pair(wait) {
            Ok(Some(pair)) => {
                let received = Instant::now();
                clock.saw(pair.timestamp());
                if stalled {
                    log(&format!(
                        "pairs again after {:.0} ms",
                        clock.now().saturating_sub(last_pair_at).as_secs_f64() * 1e3
                    ));
                    stalled = false;
                }
                last_pair_at = clock.now();
                corrupt_logged = false;
                let captured = source.captured_at(&pair).unwrap_or(received);
                let max_disp = perception.max_disp();
                let match_ms = match perception.perceive(&pair) {
                    Ok(m) => m,
                    Err(e) => break Err(e),
                };
                let map = perception.map();
                let view = DisparityView::new(map.as_slice(), map.width(), map.height(), max_disp)?;
                remembered.clear();
                let outcome = match memory.as_deref_mut() {
                    Some(m) => {
                        let (speeds, dt) = match last_motion {
                            Some((t, s)) => (s, pair.timestamp().saturating_sub(t).as_secs_f32()),
                            None => (Speeds::STOP, 0.0),
                        };
                        let (left, _) = perception.images(&pair);
                        let senses = m.update(&view, left, speeds, dt);
                        remembered.extend_from_slice(senses.remembered);
                        decider.decide_sensed(&view, &senses)?
                    }
                    None => decider.decide(&view)?,
                };
                let sent = match &opts.command {
                    Some(c) => c.resolve(&outcome, Instant::now()),
                    None => Sent::auto(&outcome),
                };
                let byte = Command::new(sent.speeds.left.into(), sent.speeds.right.into())
                    .map_err(|e| Internal(format!("invalid wheel speeds {:?}: {e}", sent.speeds)))?
                    .encode(opts.order);
                let label = sent.label(&outcome);
                motors.send(byte, label, clock.now(), log);
                if motors.closed {
                    break Err(StdoutClosed.into());
                }
                let written = Instant::now();
                last_motion = Some((pair.timestamp(), sent.speeds));
                let total_ms = (written - received).as_secs_f64() * 1e3;
                let latency_ms = written.saturating_duration_since(captured).as_secs_f64() * 1e3;
                summary.pairs += 1;
                summary.match_ms.push(match_ms);
                summary.overhead_ms.push((total_ms - match_ms).max(0.0));
                summary.latency_ms.push(latency_ms);
                if let Some(i) = LABELS.iter().position(|&l| l == label) {
                    summary.sent[i] += 1;
                }

                let (left, right) = perception.images(&pair);
                let report = FrameReport {
                    pair: &pair,
                    left,
                    right,
                    map,
                    max_disp,
                    decider,
                    outcome: &outcome,
                    remembered: memory.is_some().then_some(remembered.as_slice()),
                    memory: memory.as_deref().and_then(|m| m.grid()),
                    sent,
                    byte,
                    label,
                    match_ms,
                    latency_ms,
                    now: clock.now(),
                };
                if let Err(e) = opts.taps.iter_mut().try_for_each(|t| t.frame(&report)) {
                    break Err(e);
                }
            }
            Ok(None) => break Ok(End::Finished),
            Err(e) => match e.recovery() {
                Recovery::Retry => {
                    if matches!(e, camera::SourceError::Corrupt { .. }) {
                        summary.corrupt += 1;
                        if !corrupt_logged {
                            log(&format!("{e} (counted in the status line from now on)"));
                            corrupt_logged = true;
                        }
                    }
                }
                Recovery::Reopen => {
                    motors.stop("lost", clock.now(), log);
                    log(&format!("{e}; motors stopped, reopening"));
                    lost = Some((clock.now(), BACKOFF_MIN, 0));
                    continue;
                }
                Recovery::Fatal => break Err(anyhow!(e)),
            },
        }
        if opts.clock == Clock::Wall
            && !stalled
            && clock.now().saturating_sub(last_pair_at) >= opts.stall
        {
            motors.stop("stalled", clock.now(), log);
            stalled = true;
            summary.stalls += 1;
            log(&format!(
                "no new pair for {} ms: motors stopped, still trying",
                opts.stall.as_millis()
            ));
        }
    };
    motors.stop("stop", clock.now(), log);
    let finished = opts.taps.iter_mut().try_for_each(|t| t.finish());
    let result = result.and_then(|end| finished.map(|()| end));
    summary.motor_reopens = motors.reopens();
    summary.seconds = started.elapsed().as_secs_f64();
    result.map(|end| (end, summary))
}

#[cfg(test)]
mod tests {
    use super::*;
    use camera::replay::MemorySource;
    use camera::testing::{Fault, FaultySource};
    use stereo::synthetic::Scene;
    use stereo::{ImageView, MatchParams, Matcher};

    /// Perception by plain matching, for the loop's tests.
    struct Plain {
        params: MatchParams,
        matcher: Option<Matcher>,
        map: DisparityMap,
    }

    impl Plain {
        fn new(params: MatchParams) -> Self {
            Self {
                params,
                matcher: None,
                map: DisparityMap::new(0, 0),
            }
        }
    }

    impl Perception for Plain {
        fn perceive(&mut self, pair: &StereoPair) -> Result<f64> {
            let (w, h) = (pair.width(), pair.height());
            let matcher = match &mut self.matcher {
                Some(m) => m,
                None => {
                    self.map = DisparityMap::new(w, h);
                    self.matcher.insert(Matcher::new(self.params, w, h)?)
                }
            };
            fn view(f: &GrayFrame) -> ImageView<'_> {
                ImageView::new(f.data(), f.width(), f.height(), f.stride()).unwrap()
            }
            matcher.compute(&view(pair.left()), &view(pair.right()), &mut self.map)?;
            Ok(0.0)
        }
        fn map(&self) -> &DisparityMap {
            &self.map
        }
        fn max_disp(&self) -> f32 {
            self.params.range.max() as f32
        }
        fn images<'a>(&'a self, pair: &'a StereoPair) -> (&'a GrayFrame, &'a GrayFrame) {
            (pair.left(), pair.right())
        }
    }

    /// Pairs of a box that drifts across the view and comes nearer: forward, turns, stops.
    fn pairs(n: usize) -> Vec<StereoPair> {
        (0..n)
            .map(|i| {
                let p = Scene::drifting_box(i).render();
                let f = |g: &stereo::GrayImage| {
                    GrayFrame::new(g.width(), g.height(), g.as_bytes().to_vec()).unwrap()
                };
                StereoPair::new(
                    f(&p.left),
                    f(&p.right),
                    Duration::from_millis(i as u64 * 33),
                    Duration::ZERO,
                    i as u64,
                )
                .unwrap()
            })
            .collect()
    }

    fn params() -> MatchParams {
        MatchParams {
            window: stereo::Window::new(5).unwrap(),
            range: stereo::DisparityRange::new(0, 16).unwrap(),
            ..Default::default()
        }
    }

    /// A sink that keeps every byte with the time it arrived, and can be told to fail.
    #[derive(Clone, Default)]
    struct Timed {
        bytes: Arc<Mutex<Vec<(Instant, u8)>>>,
        fail_after: Option<usize>,
    }

    impl MotorSink for Timed {
        fn send(&mut self, byte: u8) -> Result<(), motor::Error> {
            let mut b = self.bytes.lock().unwrap();
            if self.fail_after.is_some_and(|n| b.len() >= n) {
                return Err(motor::Error::Output(std::io::Error::other("unplugged")));
            }
            b.push((Instant::now(), byte));
            Ok(())
        }
    }

    impl Timed {
        fn bytes(&self) -> Vec<u8> {
            self.bytes.lock().unwrap().iter().map(|&(_, b)| b).collect()
        }
    }

    fn motors(sink: Timed) -> Motors {
        let mut first = Some(sink.clone());
        Motors::open(
            Box::new(move || {
                // The first open may fail later; reopening gives a healthy sink on the same log.
                let s = first.take().unwrap_or_else(|| Timed {
                    bytes: sink.bytes.clone(),
                    fail_after: None,
                });
                Ok(Box::new(s) as Box<dyn MotorSink + Send>)
            }),
            Label::new(NibbleOrder::LeftRight),
            Clock::Wall,
        )
        .unwrap()
    }

    /// What `decide` says on each pair in turn, with one decider (the policies keep state).
    fn expected(pairs: &[StereoPair]) -> Vec<u8> {
        let mut decider = avoid::DecisionParams::default().build().unwrap();
        let mut m = Plain::new(params());
        pairs
            .iter()
            .map(|p| {
                m.perceive(p).unwrap();
                let map = m.map();
                let v =
                    DisparityView::new(map.as_slice(), map.width(), map.height(), 16.0).unwrap();
                let o = decider.decide(&v).unwrap();
                Command::new(o.speeds.left.into(), o.speeds.right.into())
                    .unwrap()
                    .encode(NibbleOrder::LeftRight)
            })
            .collect()
    }

    fn run(source: &mut dyn FrameSource, sink: &Timed) -> (Result<(End, Summary)>, Vec<String>) {
        run_with(source, sink, Options::new(NibbleOrder::LeftRight))
    }

    fn run_with(
        source: &mut dyn FrameSource,
        sink: &Timed,
        mut opts: Options,
    ) -> (Result<(End, Summary)>, Vec<String>) {
        let mut m = motors(sink.clone());
        let mut decider = avoid::DecisionParams::default().build().unwrap();
        let mut perception = Plain::new(params());
        let mut lines = Vec::new();
        let r = run_loop(
            source,
            &mut perception,
            &mut decider,
            None,
            &mut m,
            &mut opts,
            &mut |l: &str| lines.push(l.to_string()),
        );
        m.shutdown().unwrap();
        (r, lines)
    }

    /// Consecutive repeats removed: the keepalive may resend a byte while matching runs.
    fn runs(v: &[u8]) -> Vec<u8> {
        let mut out: Vec<u8> = v.to_vec();
        out.dedup();
        out
    }

    /// Keeps what every frame reported: the byte, the label, the sent mode.
    #[derive(Clone, Default)]
    struct Seen(Arc<Mutex<Vec<(u8, String, Mode)>>>, Arc<AtomicBool>);

    impl Tap for Seen {
        fn frame(&mut self, f: &FrameReport<'_>) -> Result<()> {
            self.0
                .lock()
                .unwrap()
                .push((f.byte, f.label.to_string(), f.sent.mode));
            Ok(())
        }
        fn finish(&mut self) -> Result<()> {
            self.1.store(true, Ordering::SeqCst);
            Ok(())
        }
    }

    #[test]
    fn taps_see_every_frame_as_sent_and_are_finished() {
        let ps = pairs(12);
        let want = expected(&ps);
        let seen = Seen::default();
        let mut opts = Options::new(NibbleOrder::LeftRight);
        opts.taps.push(Box::new(seen.clone()));
        let (r, _) = run_with(&mut MemorySource::new(ps), &Timed::default(), opts);
        r.unwrap();
        let got = seen.0.lock().unwrap().clone();
        assert_eq!(got.iter().map(|g| g.0).collect::<Vec<_>>(), want);
        assert!(got.iter().all(|g| g.2 == Mode::Auto));
        assert!(seen.1.load(Ordering::SeqCst), "finished");
    }

    #[test]
    fn a_slow_detached_tap_drops_frames_and_never_holds_the_loop() {
        // A worker that takes 200 ms a frame, on 12 pairs the loop handles in a few ms each:
        // the loop does not wait for it, and it ends on the newest frame.
        let ps = pairs(12);
        let want = expected(&ps);
        let seen = Arc::new(Mutex::new(Vec::new()));
        let theirs = seen.clone();
        let tap = Detached::spawn("slow", Duration::ZERO, move |f| {
            std::thread::sleep(Duration::from_millis(200));
            theirs.lock().unwrap().push(f.sequence);
            Ok(())
        })
        .unwrap();
        let dropped = tap.dropped.clone();
        let mut opts = Options::new(NibbleOrder::LeftRight);
        opts.taps.push(Box::new(tap));
        let sink = Timed::default();
        let (r, _) = run_with(&mut MemorySource::new(ps), &sink, opts);
        r.unwrap();
        let seen = seen.lock().unwrap().clone();
        assert!(seen.len() < 12, "frames dropped: {seen:?}");
        assert_eq!(seen.len() as u64 + dropped.load(Ordering::Relaxed), 12);
        assert_eq!(
            seen.last(),
            Some(&11),
            "the newest frame is the last worked on"
        );
        // Every byte was sent as without the tap.
        let got = sink.bytes();
        let mut body = runs(&got[1..]);
        while body.last() == Some(&STOP_BYTE) && runs(&want).last() != Some(&STOP_BYTE) {
            body.pop();
        }
        assert_eq!(body, runs(&want));

        // A worker's error ends the worker, not the loop; the run reports it at the end.
        let tap =
            Detached::spawn("failing", Duration::ZERO, |_| anyhow::bail!("disk full")).unwrap();
        let mut opts = Options::new(NibbleOrder::LeftRight);
        opts.taps.push(Box::new(tap));
        let sink = Timed::default();
        let (r, _) = run_with(&mut MemorySource::new(pairs(12)), &sink, opts);
        assert!(r.unwrap_err().to_string().contains("disk full"));
        assert_eq!(*sink.bytes().last().unwrap(), STOP_BYTE);
        assert!(sink.bytes().len() > 2, "the loop went on");
    }

    #[test]
    fn manual_speeds_drive_until_they_expire_and_stopped_stops() {
        let forward = Command::new(4, 3).unwrap().encode(NibbleOrder::LeftRight);
        let manual = |guard: bool| {
            // Fresh for the whole run.
            let c = CommandInput::new(Duration::from_secs(3600));
            c.set_mode(Mode::Manual);
            c.set_guard(guard);
            c.drive(Speeds { left: 4, right: 3 });
            let seen = Seen::default();
            let mut opts = Options::new(NibbleOrder::LeftRight);
            opts.command = Some(c);
            opts.taps.push(Box::new(seen.clone()));
            let sink = Timed::default();
            let (r, _) = run_with(&mut MemorySource::new(pairs(6)), &sink, opts);
            r.unwrap();
            let got: Vec<(u8, String)> = seen
                .0
                .lock()
                .unwrap()
                .iter()
                .map(|g| (g.0, g.1.clone()))
                .collect();
            (got, sink.bytes())
        };
        // The guard off: every frame sends them, labelled manual.
        let (got, bytes) = manual(false);
        assert_eq!(got.len(), 6);
        assert!(
            got.iter().all(|g| *g == (forward, "manual".into())),
            "{got:?}"
        );
        assert_eq!(runs(&bytes), [STOP_BYTE, forward, STOP_BYTE]);
        // The guard on: where the decider turns away from the box, the forward part (3) is
        // cut, leaving a turn in place (1, 0).
        let turn = Command::new(1, 0).unwrap().encode(NibbleOrder::LeftRight);
        let (got, _) = manual(true);
        assert!(got.iter().any(|g| g.0 == turn), "{got:?}");
        assert!(got.iter().all(|g| g.0 == forward || g.0 == turn), "{got:?}");

        // Given long ago: expired, every frame stops.
        let c = CommandInput::new(Duration::from_millis(300));
        c.set_mode(Mode::Manual);
        c.drive_at(
            Speeds { left: 4, right: 3 },
            Instant::now() - Duration::from_secs(1),
        );
        let mut opts = Options::new(NibbleOrder::LeftRight);
        opts.command = Some(c);
        let sink = Timed::default();
        let (r, _) = run_with(&mut MemorySource::new(pairs(6)), &sink, opts);
        let (_, summary) = r.unwrap();
        assert_eq!(runs(&sink.bytes()), [STOP_BYTE]);
        assert_eq!(
            summary.sent,
            [0, 0, 0, 6, 0],
            "expired: counted as stop bytes"
        );

        // Stopped: stop whatever the decider says (it would drive forward first).
        let c = CommandInput::default();
        c.set_mode(Mode::Stopped);
        let mut opts = Options::new(NibbleOrder::LeftRight);
        opts.command = Some(c);
        let sink = Timed::default();
        let (r, _) = run_with(&mut MemorySource::new(pairs(6)), &sink, opts);
        r.unwrap();
        assert_eq!(runs(&sink.bytes()), [STOP_BYTE]);
    }

    #[test]
    fn a_replay_sends_what_decide_says_then_stops() {
        let ps = pairs(12);
        let want = expected(&ps);
        assert!(
            runs(&want).len() >= 3,
            "the sequence should change decisions: {want:02x?}"
        );
        let sink = Timed::default();
        let (r, lines) = run(&mut MemorySource::new(ps), &sink);
        let (end, summary) = r.unwrap();
        assert_eq!(end, End::Finished);
        assert_eq!(summary.pairs, 12);
        assert!(lines.is_empty(), "{lines:?}");
        let got = sink.bytes();
        assert_eq!(got[0], STOP_BYTE, "the keepalive starts with stop");
        assert_eq!(*got.last().unwrap(), STOP_BYTE, "the run ends with stop");
        let mut body = runs(&got[1..]);
        while body.last() == Some(&STOP_BYTE) && runs(&want).last() != Some(&STOP_BYTE) {
            body.pop();
        }
        assert_eq!(body, runs(&want));
    }

    #[test]
    fn a_stall_stops_the_motors_in_time_and_the_run_goes_on() {
        // Only a far box: every decision is forward, so every stop byte is the loop's.
        let ps: Vec<StereoPair> = pairs(6)
            .into_iter()
            .map(|p| {
                let (l, _, ts, skew, seq) = p.into_parts();
                StereoPair::new(l.clone(), l, ts, skew, seq).unwrap()
            })
            .collect();
        assert!(expected(&ps).iter().all(|&b| b == 0x77));
        let mut src = FaultySource::new(MemorySource::new(ps))
            .at(3, Fault::Stall(Duration::from_millis(700)));
        let sink = Timed::default();
        let (r, lines) = run(&mut src, &sink);
        let (_, summary) = r.unwrap();
        assert_eq!(summary.pairs, 6, "every pair after the stall is still used");
        assert_eq!(summary.stalls, 1);
        assert_eq!(
            lines.len(),
            2,
            "one line when the stall starts, one when it ends: {lines:?}"
        );
        assert!(lines[0].contains("no new pair for 200 ms"), "{lines:?}");
        let log = sink.bytes.lock().unwrap().clone();
        let bytes: Vec<u8> = log.iter().map(|&(_, b)| b).collect();
        assert_eq!(runs(&bytes), [0x00, 0x77, 0x00, 0x77, 0x00], "{bytes:02x?}");
        // Pairs 0..=2 come at once; the stall starts after pair 2's byte.
        let first = log.iter().position(|&(_, b)| b == 0x77).unwrap();
        let stop = first
            + log[first..]
                .iter()
                .position(|&(_, b)| b == STOP_BYTE)
                .unwrap();
        let delay = log[stop].0 - log[first].0;
        assert!(
            delay >= Duration::from_millis(150),
            "not before the stall: {delay:?}"
        );
        assert!(
            delay < Duration::from_millis(600),
            "stop well inside the stall: {delay:?}"
        );
    }

    #[test]
    fn a_lost_camera_stops_then_reopens_and_goes_on() {
        let ps = pairs(6);
        let mut src =
            FaultySource::new(MemorySource::new(ps)).at(2, Fault::Disconnect { failed_reopens: 2 });
        let sink = Timed::default();
        let (r, lines) = run(&mut src, &sink);
        let (end, summary) = r.unwrap();
        assert_eq!(end, End::Finished);
        assert_eq!(summary.pairs, 6);
        assert_eq!(summary.source_reopens, 1);
        assert_eq!(src.reopen_attempts(), 3);
        assert!(lines[0].contains("motors stopped, reopening"), "{lines:?}");
        assert!(
            lines.iter().any(|l| l.contains("camera back after 3")),
            "{lines:?}"
        );
        // No line per failed attempt.
        assert!(lines.len() <= 3, "{lines:?}");
        assert!(sink.bytes().contains(&STOP_BYTE));
    }

    /// Keeps the health of every turn, repeats removed.
    #[derive(Clone, Default)]
    struct Healths(Arc<Mutex<Vec<Health>>>);

    impl Tap for Healths {
        fn frame(&mut self, _: &FrameReport<'_>) -> Result<()> {
            Ok(())
        }
        fn tick(&mut self, t: &Tick) -> Result<()> {
            let mut v = self.0.lock().unwrap();
            if v.last() != Some(&t.health) {
                v.push(t.health);
            }
            Ok(())
        }
    }

    #[test]
    fn taps_see_stalls_and_lost_cameras_between_frames() {
        let status = Arc::new(Mutex::new(Vec::<String>::new()));
        let healths = Healths::default();
        let mut opts = Options::new(NibbleOrder::LeftRight);
        opts.taps.push(Box::new(healths.clone()));
        let theirs = status.clone();
        opts.taps.push(Box::new(StatusLine::new(
            Duration::from_millis(50),
            move |l: &str| theirs.lock().unwrap().push(l.to_string()),
        )));
        let mut src = FaultySource::new(MemorySource::new(pairs(6)))
            .at(3, Fault::Stall(Duration::from_millis(700)));
        let (r, _) = run_with(&mut src, &Timed::default(), opts);
        r.unwrap();
        use Health::*;
        assert_eq!(*healths.0.lock().unwrap(), [Running, Stalled, Running]);
        let status = status.lock().unwrap().clone();
        assert!(
            status.iter().any(|l| l.contains("| stalled |")),
            "{status:?}"
        );
        assert!(
            status.iter().all(|l| l.contains(" fps | match ")),
            "{status:?}"
        );

        let healths = Healths::default();
        let mut opts = Options::new(NibbleOrder::LeftRight);
        opts.taps.push(Box::new(healths.clone()));
        let mut src = FaultySource::new(MemorySource::new(pairs(6)))
            .at(2, Fault::Disconnect { failed_reopens: 2 });
        let (r, _) = run_with(&mut src, &Timed::default(), opts);
        r.unwrap();
        assert_eq!(*healths.0.lock().unwrap(), [Running, CameraLost, Running]);
    }

    #[test]
    fn the_summary_counts_what_was_sent() {
        let seen = Seen::default();
        let mut opts = Options::new(NibbleOrder::LeftRight);
        opts.taps.push(Box::new(seen.clone()));
        let (r, _) = run_with(&mut MemorySource::new(pairs(12)), &Timed::default(), opts);
        let (_, summary) = r.unwrap();
        let seen = seen.0.lock().unwrap().clone();
        let counts = LABELS.map(|l| seen.iter().filter(|s| s.1 == l).count() as u64);
        assert_eq!(summary.sent, counts);
        assert_eq!(summary.sent.iter().sum::<u64>(), 12);
        assert!(summary.sent[1] + summary.sent[2] > 0, "{counts:?}");
    }

    #[test]
    fn corrupt_frames_are_logged_once_and_skipped() {
        let ps = pairs(5);
        let mut src = FaultySource::new(MemorySource::new(ps))
            .at(1, Fault::Corrupt)
            .at(1, Fault::Corrupt)
            .at(3, Fault::Corrupt);
        let sink = Timed::default();
        let (r, lines) = run(&mut src, &sink);
        let (_, summary) = r.unwrap();
        assert_eq!(summary.pairs, 5);
        assert_eq!(summary.corrupt, 3);
        assert_eq!(lines.len(), 2, "once per burst: {lines:?}");
    }

    #[test]
    fn a_fatal_source_error_stops_and_fails() {
        let ps = pairs(4);
        let mut src = FaultySource::new(MemorySource::new(ps)).at(2, Fault::Fatal);
        let sink = Timed::default();
        let (r, _) = run(&mut src, &sink);
        assert!(r.is_err());
        assert_eq!(*sink.bytes().last().unwrap(), STOP_BYTE);
    }

    #[test]
    fn a_failing_motor_port_is_reopened() {
        let ps = pairs(8);
        let sink = Timed {
            fail_after: Some(3),
            ..Default::default()
        };
        let mut src = camera::replay::MemorySource::with_pacing(ps, camera::Pacing::Fps(20.0));
        let (r, lines) = run(&mut src, &sink);
        let (_, summary) = r.unwrap();
        assert_eq!(summary.pairs, 8);
        assert_eq!(summary.motor_reopens, 1, "{lines:?}");
        assert!(lines[0].contains("motor port failed"), "{lines:?}");
        assert!(lines[1].contains("reopened"), "{lines:?}");
        assert_eq!(*sink.bytes().last().unwrap(), STOP_BYTE);
    }

    #[test]
    fn ctrl_c_ends_the_run_with_stop() {
        let ps = pairs(40);
        let mut src = camera::replay::MemorySource::with_pacing(ps, camera::Pacing::Fps(50.0));
        let sink = Timed::default();
        let mut m = motors(sink.clone());
        let stopper = m.stopper();
        let mut opts = Options::new(NibbleOrder::LeftRight);
        let flag = opts.interrupted.clone();
        let t = std::thread::spawn(move || {
            std::thread::sleep(Duration::from_millis(150));
            stopper.stop();
            flag.store(true, Ordering::SeqCst);
        });
        let mut decider = avoid::DecisionParams::default().build().unwrap();
        let (end, summary) = run_loop(
            &mut src,
            &mut Plain::new(params()),
            &mut decider,
            None,
            &mut m,
            &mut opts,
            &mut |_| {},
        )
        .unwrap();
        t.join().unwrap();
        m.shutdown().unwrap();
        assert_eq!(end, End::Interrupted);
        assert!(summary.pairs < 40);
        assert_eq!(*sink.bytes().last().unwrap(), STOP_BYTE);
    }
}
