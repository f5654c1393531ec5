//! Taps: what watches the loop. Each gets every frame's results after the frame's byte was
//! sent, so nothing a tap does delays that byte; a tap that is slow itself should hand the
//! frame to a thread of its own and drop frames while that thread is busy.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Condvar, Mutex, PoisonError};
use std::time::Duration;

use anyhow::{Context, Result};
use avoid::{Decider, DecisionParams, Outcome};
use camera::replay::{Annotation, Recorder};
use camera::{GrayFrame, SourceStats, StereoPair};
use stereo::DisparityMap;

use crate::Sent;

/// One frame's results.
pub struct FrameReport<'a> {
    /// The pair as it came from the source.
    pub pair: &'a StereoPair,
    /// The images the map was computed from (rectified when rectification is on).
    pub left: &'a GrayFrame,
    pub right: &'a GrayFrame,
    /// The disparity map (left-image disparities).
    pub map: &'a DisparityMap,
    /// One past the largest disparity the map can hold.
    pub max_disp: f32,
    /// The decider (its regions and thresholds, for pictures).
    pub decider: &'a Decider,
    /// What the decider said.
    pub outcome: &'a Outcome,
    /// The obstacle memory's remembered nearness per region (`None` without a memory;
    /// negative: nothing remembered).
    pub remembered: Option<&'a [f32]>,
    /// The obstacle memory itself (its cells and estimated pose), `None` without one.
    pub memory: Option<&'a avoid::memory::ObstacleMemory>,
    /// What was sent: the decider's speeds, or the command input's.
    pub sent: Sent,
    /// The byte sent.
    pub byte: u8,
    /// The byte's label (`forward`, `left`, `right`, `stop`, `manual`).
    pub label: &'a str,
    /// Matching time of this frame.
    pub match_ms: f64,
    /// Capture (or delivery) to the byte written.
    pub latency_ms: f64,
    /// The loop's clock ([`crate::Clock`]) when the byte was sent.
    pub now: Duration,
}

/// The loop's health between frames.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Health {
    /// Pairs are coming.
    Running,
    /// No pair for longer than the stall limit: the motors are stopped.
    Stalled,
    /// The cameras failed and are being reopened: the motors are stopped.
    CameraLost,
}

impl Health {
    pub fn as_str(self) -> &'static str {
        match self {
            Health::Running => "running",
            Health::Stalled => "stalled",
            Health::CameraLost => "camera lost",
        }
    }
}

/// The loop's state at one turn, frame or not (at least every 100 ms of the loop's clock).
#[derive(Debug, Clone, Copy)]
pub struct Tick {
    /// The loop's clock ([`crate::Clock`]).
    pub now: Duration,
    pub health: Health,
    /// The source's counters.
    pub source: SourceStats,
}

/// Something that watches every frame.
pub trait Tap {
    /// One frame; an error ends the loop (after the stop byte).
    fn frame(&mut self, frame: &FrameReport<'_>) -> Result<()>;
    /// One turn of the loop, with or without a frame (stalls and lost cameras are seen
    /// here); an error ends the loop.
    fn tick(&mut self, _tick: &Tick) -> Result<()> {
        Ok(())
    }
    /// The loop ended: flush what is kept.
    fn finish(&mut self) -> Result<()> {
        Ok(())
    }
}

/// The extra columns `run` and `sim` recordings carry after the fixed ones: matching
/// milliseconds, each region's robust nearness as measured, and what the obstacle memory
/// remembered per region (empty without a memory), and why the policy decided as it did;
/// `-` for nothing.
pub const RECORD_COLUMNS: [&str; 4] = ["match_ms", "nearness", "remembered", "reason"];

/// Records every pair with its decision ([`RECORD_COLUMNS`]), in `run --replay`'s format.
pub struct RecordTap {
    recorder: Option<Recorder>,
}

impl RecordTap {
    pub fn new(recorder: Recorder) -> Self {
        Self {
            recorder: Some(recorder),
        }
    }
}

fn numbers(values: impl Iterator<Item = Option<f32>>) -> String {
    let v: Vec<String> = values
        .map(|d| d.map_or("-".into(), |d| format!("{d:.1}")))
        .collect();
    v.join(" ")
}

impl Tap for RecordTap {
    fn frame(&mut self, f: &FrameReport<'_>) -> Result<()> {
        let Some(rec) = self.recorder.as_mut() else {
            return Ok(());
        };
        let ms = format!("{:.3}", f.match_ms);
        let near = numbers(f.outcome.regions.iter().map(|r| r.near));
        let remembered = f.remembered.map_or(String::new(), |m| {
            numbers(m.iter().map(|&d| avoid::is_valid(d).then_some(d)))
        });
        let extra = [
            ms.as_str(),
            near.as_str(),
            remembered.as_str(),
            f.outcome.reason.as_str(),
        ];
        rec.record(
            f.pair,
            &Annotation {
                decision: Some(f.label),
                byte: Some(f.byte),
                extra: &extra,
            },
        )
        .context("recording")
    }

    fn finish(&mut self) -> Result<()> {
        match self.recorder.take() {
            Some(r) => r.finish().map(|_| ()).context("finishing the recording"),
            None => Ok(()),
        }
    }
}

/// The status line: once per `every` of the loop's clock, frames per second, mean matching
/// time and latency, what was sent and why (or the stall / lost camera), the pair skew and
/// the source's dropped and corrupt frames, written to `out` (stderr for `run`).
pub struct StatusLine {
    every: Duration,
    out: Box<dyn FnMut(&str)>,
    start: Option<Duration>,
    pairs: u64,
    match_ms: f64,
    latency_ms: f64,
    last: String,
}

impl StatusLine {
    pub fn new(every: Duration, out: impl FnMut(&str) + 'static) -> Self {
        Self {
            every,
            out: Box::new(out),
            start: None,
            pairs: 0,
            match_ms: 0.0,
            latency_ms: 0.0,
            last: "stop".into(),
        }
    }
}

impl Tap for StatusLine {
    fn frame(&mut self, f: &FrameReport<'_>) -> Result<()> {
        self.pairs += 1;
        self.match_ms += f.match_ms;
        self.latency_ms += f.latency_ms;
        self.last.clear();
        self.last.push_str(f.label);
        self.last.push_str(" (");
        self.last.push_str(f.outcome.reason.as_str());
        self.last.push(')');
        Ok(())
    }

    fn tick(&mut self, t: &Tick) -> Result<()> {
        let start = *self.start.get_or_insert(t.now);
        let span = t.now.saturating_sub(start);
        if span < self.every {
            return Ok(());
        }
        let n = self.pairs.max(1) as f64;
        let state = match t.health {
            Health::Running => self.last.as_str(),
            other => other.as_str(),
        };
        let line = format!(
            "{:5.1} fps | match {:6.2} ms | latency {:6.2} ms | {state} | skew {} ms | dropped {} corrupt {}",
            self.pairs as f64 / span.as_secs_f64().max(1e-9),
            self.match_ms / n,
            self.latency_ms / n,
            t.source
                .last_skew
                .map_or("-".into(), |s| format!("{:.1}", s.as_secs_f64() * 1e3)),
            t.source.dropped_frames,
            t.source.corrupt_frames,
        );
        (self.out)(&line);
        self.start = Some(t.now);
        self.pairs = 0;
        self.match_ms = 0.0;
        self.latency_ms = 0.0;
        Ok(())
    }
}

/// An owned copy of one frame's results, for a tap that works on a thread of its own
/// ([`Detached`]).
#[derive(Debug, Clone)]
pub struct Snapshot {
    /// The pair's sequence number.
    pub sequence: u64,
    /// The images the map was computed from.
    pub left: GrayFrame,
    pub right: GrayFrame,
    pub map: DisparityMap,
    pub max_disp: f32,
    /// The decider's settings (its regions and rows, for pictures).
    pub params: DecisionParams,
    pub outcome: Outcome,
    pub remembered: Option<Vec<f32>>,
    pub sent: Sent,
    pub byte: u8,
    pub label: String,
    pub match_ms: f64,
    pub latency_ms: f64,
    pub now: Duration,
}

impl Snapshot {
    pub fn of(f: &FrameReport<'_>) -> Self {
        Self {
            sequence: f.pair.sequence(),
            left: f.left.clone(),
            right: f.right.clone(),
            map: f.map.clone(),
            max_disp: f.max_disp,
            params: f.decider.params().clone(),
            outcome: f.outcome.clone(),
            remembered: f.remembered.map(<[f32]>::to_vec),
            sent: f.sent,
            byte: f.byte,
            label: f.label.to_string(),
            match_ms: f.match_ms,
            latency_ms: f.latency_ms,
            now: f.now,
        }
    }
}

struct Slot {
    next: Option<Snapshot>,
    done: bool,
    error: Option<anyhow::Error>,
}

/// A tap on a thread of its own, so that a slow one never delays the loop: the loop copies
/// a frame ([`Snapshot`]) into a one-frame slot, at most once per `every` of the loop's
/// clock, and goes on; the thread works on the newest frame it finds. A frame still waiting
/// when the next one comes is replaced (counted in [`dropped`](Self::dropped)). An error of
/// the worker ends its thread and is returned by [`Tap::finish`]; the loop goes on.
pub struct Detached {
    shared: Arc<(Mutex<Slot>, Condvar)>,
    pub(crate) dropped: Arc<AtomicU64>,
    every: Duration,
    last: Option<Duration>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl Detached {
    /// Starts the thread `name`, calling `work` on frames at most once per `every`.
    pub fn spawn(
        name: &str,
        every: Duration,
        mut work: impl FnMut(Snapshot) -> Result<()> + Send + 'static,
    ) -> Result<Self> {
        let shared = Arc::new((
            Mutex::new(Slot {
                next: None,
                done: false,
                error: None,
            }),
            Condvar::new(),
        ));
        let theirs = shared.clone();
        let thread = std::thread::Builder::new()
            .name(name.to_string())
            .spawn(move || {
                let (slot, ready) = &*theirs;
                loop {
                    let snapshot = {
                        let mut s = slot.lock().unwrap_or_else(PoisonError::into_inner);
                        while s.next.is_none() && !s.done {
                            s = ready.wait(s).unwrap_or_else(PoisonError::into_inner);
                        }
                        match s.next.take() {
                            Some(f) => f,
                            None => return,
                        }
                    };
                    if let Err(e) = work(snapshot) {
                        let mut s = slot.lock().unwrap_or_else(PoisonError::into_inner);
                        s.error = Some(e);
                        s.done = true;
                        return;
                    }
                }
            })
            .with_context(|| format!("starting the {name} thread"))?;
        Ok(Self {
            shared,
            dropped: Arc::new(AtomicU64::new(0)),
            every,
            last: None,
            thread: Some(thread),
        })
    }

    /// Frames replaced before the thread took them.
    pub fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }
}

impl Tap for Detached {
    fn frame(&mut self, f: &FrameReport<'_>) -> Result<()> {
        if self
            .last
            .is_some_and(|t| f.now.saturating_sub(t) < self.every)
        {
            return Ok(());
        }
        self.last = Some(f.now);
        let (slot, ready) = &*self.shared;
        let mut s = slot.lock().unwrap_or_else(PoisonError::into_inner);
        if s.done {
            return Ok(());
        }
        if s.next.replace(Snapshot::of(f)).is_some() {
            self.dropped.fetch_add(1, Ordering::Relaxed);
        }
        ready.notify_one();
        Ok(())
    }

    /// Lets the thread finish the frame it has (a waiting one is still handed over) and
    /// returns its error, if any.
    fn finish(&mut self) -> Result<()> {
        let (slot, ready) = &*self.shared;
        slot.lock().unwrap_or_else(PoisonError::into_inner).done = true;
        ready.notify_one();
        if let Some(t) = self.thread.take() {
            t.join()
                .map_err(|_| anyhow::anyhow!("a detached tap's thread panicked"))?;
        }
        match slot
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .error
            .take()
        {
            Some(e) => Err(e),
            None => Ok(()),
        }
    }
}

impl Drop for Detached {
    fn drop(&mut self) {
        if self.thread.is_some() {
            let _ = self.finish();
        }
    }
}
