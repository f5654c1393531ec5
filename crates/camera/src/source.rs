//! The [`FrameSource`] trait and what it can say back: a pair, the end, or an error that
//! tells the run loop what to do next.

use std::fmt;
use std::path::PathBuf;
use std::str::FromStr;
use std::time::{Duration, Instant};

use crate::frame::StereoPair;

/// What the caller should do after a [`SourceError`].
///
/// The run loop needs exactly three reactions, so every error maps to one of them and the
/// loop never matches on variants it does not care about.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Recovery {
    /// Nothing is broken; no pair came (yet). Call [`FrameSource::next_pair`] again. The
    /// loop decides from its own clock whether it is time to stop the motors.
    Retry,
    /// The device went away. Stop the motors, then call [`FrameSource::reopen`] with a
    /// backoff until it returns `Ok`.
    Reopen,
    /// The source cannot go on (bad configuration, unreadable recording, unsupported
    /// operation). Stop the motors and end the run.
    Fatal,
}

/// Everything a source can fail with.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SourceError {
    /// No complete pair arrived within the timeout. [`Recovery::Retry`].
    #[error("no new stereo pair within {waited:?}")]
    Timeout {
        /// How long the call waited.
        waited: Duration,
    },
    /// One frame could not be decoded (a corrupt MJPEG frame, a short buffer). The
    /// frame is dropped; the source goes on. [`Recovery::Retry`].
    #[error("dropped a corrupt frame from {what}: {reason}")]
    Corrupt {
        /// Which camera or file.
        what: String,
        /// What was wrong.
        reason: String,
    },
    /// A device disappeared (unplugged, driver reset). [`Recovery::Reopen`].
    #[error("{what} disconnected: {reason}")]
    Disconnected {
        /// Which camera.
        what: String,
        /// The error the device gave.
        reason: String,
    },
    /// A device could not be opened or configured. From a constructor this means the
    /// configuration or the hardware is wrong; from [`FrameSource::reopen`] it means "not
    /// back yet", hence [`Recovery::Reopen`].
    #[error("cannot open {what}: {reason}")]
    Open {
        /// Which device or file.
        what: String,
        /// Why not, with a hint where one is known.
        reason: String,
    },
    /// A file could not be read or written. [`Recovery::Fatal`].
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The error.
        #[source]
        source: std::io::Error,
    },
    /// A file or stream has the wrong content (mismatched pairs, bad CSV, wrong sizes).
    /// [`Recovery::Fatal`].
    #[error("{what}: {reason}")]
    Invalid {
        /// The file or stream.
        what: String,
        /// What is wrong with it.
        reason: String,
    },
    /// A required program (ffmpeg) is not installed. [`Recovery::Fatal`].
    #[error("{program} not found on PATH: {hint}")]
    MissingProgram {
        /// The program looked for.
        program: String,
        /// How to get it.
        hint: String,
    },
    /// The operation makes no sense for this source (reopening a replay). [`Recovery::Fatal`].
    #[error("{0}")]
    Unsupported(String),
}

impl SourceError {
    /// The reaction this error asks for.
    pub fn recovery(&self) -> Recovery {
        match self {
            SourceError::Timeout { .. } | SourceError::Corrupt { .. } => Recovery::Retry,
            SourceError::Disconnected { .. } | SourceError::Open { .. } => Recovery::Reopen,
            SourceError::Io { .. }
            | SourceError::Invalid { .. }
            | SourceError::MissingProgram { .. }
            | SourceError::Unsupported(_) => Recovery::Fatal,
        }
    }

    pub(crate) fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        SourceError::Io {
            path: path.into(),
            source,
        }
    }

    pub(crate) fn invalid(what: impl fmt::Display, reason: impl fmt::Display) -> Self {
        SourceError::Invalid {
            what: what.to_string(),
            reason: reason.to_string(),
        }
    }
}

/// A description of a source for the status line and the recording's settings.
#[derive(Debug, Clone, PartialEq)]
pub struct SourceInfo {
    /// One line, e.g. `v4l2 /dev/video0 + /dev/video2, YUYV 320x240 @ 30 fps`.
    pub description: String,
    /// Frame width every pair has.
    pub width: usize,
    /// Frame height every pair has.
    pub height: usize,
    /// The rate the source promises, if it knows one.
    pub nominal_fps: Option<f64>,
    /// Further lines: what each camera negotiated, which controls were set, ...
    pub details: Vec<String>,
}

/// Counters a source keeps, for the status line.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SourceStats {
    /// Pairs delivered.
    pub pairs: u64,
    /// Frames thrown away because no partner came within the maximum skew, or because
    /// a newer frame of the same camera made them stale, and frames a camera driver
    /// skipped (gaps in its sequence numbers: nobody dequeued in time).
    pub dropped_frames: u64,
    /// Frames that could not be decoded.
    pub corrupt_frames: u64,
    /// Skew of the last delivered pair.
    pub last_skew: Option<Duration>,
    /// Largest skew delivered so far.
    pub max_skew: Duration,
    /// How many times the source was reopened successfully.
    pub reopens: u64,
}

impl SourceStats {
    pub(crate) fn count_pair(&mut self, pair: &StereoPair) {
        self.pairs += 1;
        self.last_skew = Some(pair.skew());
        self.max_skew = self.max_skew.max(pair.skew());
    }
}

/// A stream of timestamped stereo pairs.
///
/// # The contract
///
/// [`next_pair`](FrameSource::next_pair) waits at most `timeout` (plus the time to decode
/// one frame) and returns:
///
/// * `Ok(Some(pair))`: a new pair. Pairs come in timestamp order.
/// * `Ok(None)`: the stream has ended for good (a replay or video ran out). Live cameras
///   never end; they fail or time out.
/// * `Err(e)` with [`e.recovery()`](SourceError::recovery) telling what to do:
///   [`Recovery::Retry`] for a timeout or a dropped corrupt frame, [`Recovery::Reopen`] for
///   a lost device, [`Recovery::Fatal`] for the rest.
///
/// Why a timeout argument and a distinct timeout error instead of blocking: the run loop
/// must send the stop byte when no pair has come for 200 ms and then *keep trying*. With
/// `next_pair(remaining_until_deadline)` it wakes up on time without a second thread, and
/// because a timeout is not an end, a stall never looks like a finished replay.
///
/// After [`Recovery::Reopen`], every further `next_pair` returns the same kind of error
/// until [`reopen`](FrameSource::reopen) succeeds; `reopen` returning an error with
/// [`Recovery::Reopen`] means "not back yet, try later". Timestamps keep increasing across
/// a reopen and sequence numbers keep counting, so a recording stays monotonic.
pub trait FrameSource {
    /// Waits up to `timeout` for the next pair. See the trait docs for the outcomes.
    fn next_pair(&mut self, timeout: Duration) -> Result<Option<StereoPair>, SourceError>;

    /// What this source is and what it negotiated.
    fn info(&self) -> SourceInfo;

    /// Tries to bring a lost source back. Sources that cannot lose a device return
    /// [`SourceError::Unsupported`].
    fn reopen(&mut self) -> Result<(), SourceError> {
        Err(SourceError::Unsupported(format!(
            "{} cannot be reopened",
            self.info().description
        )))
    }

    /// Counters for the status line.
    fn stats(&self) -> SourceStats {
        SourceStats::default()
    }

    /// When `pair` (one this source delivered) was captured, on this machine's monotonic
    /// clock, for the end-to-end latency. `None` where the source cannot say (replays,
    /// simulations): the loop then measures from delivery.
    fn captured_at(&self, pair: &StereoPair) -> Option<Instant> {
        let _ = pair;
        None
    }
}

impl<S: FrameSource + ?Sized> FrameSource for Box<S> {
    fn next_pair(&mut self, timeout: Duration) -> Result<Option<StereoPair>, SourceError> {
        (**self).next_pair(timeout)
    }
    fn info(&self) -> SourceInfo {
        (**self).info()
    }
    fn reopen(&mut self) -> Result<(), SourceError> {
        (**self).reopen()
    }
    fn stats(&self) -> SourceStats {
        (**self).stats()
    }
    fn captured_at(&self, pair: &StereoPair) -> Option<Instant> {
        (**self).captured_at(pair)
    }
}

/// How fast a replay or video hands out pairs.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum Pacing {
    /// With the recorded gaps between pairs (or the video's frame rate). The default.
    #[default]
    Recorded,
    /// At a fixed rate, whatever was recorded.
    Fps(f64),
    /// As fast as the consumer asks.
    Fastest,
}

impl FromStr for Pacing {
    type Err = String;

    /// `recorded`, `fastest` (or `fast`), or a frame rate such as `15` or `7.5`, from
    /// [`Pacing::MIN_FPS`] to [`Pacing::MAX_FPS`].
    fn from_str(s: &str) -> Result<Self, String> {
        match s.trim() {
            "recorded" => Ok(Pacing::Recorded),
            "fastest" | "fast" => Ok(Pacing::Fastest),
            other => match other.parse::<f64>() {
                Ok(fps) if (Pacing::MIN_FPS..=Pacing::MAX_FPS).contains(&fps) => {
                    Ok(Pacing::Fps(fps))
                }
                _ => Err(format!(
                    "pacing must be `recorded`, `fastest` or a frame rate from {} to {}, got `{s}`",
                    Pacing::MIN_FPS,
                    Pacing::MAX_FPS
                )),
            },
        }
    }
}

impl Pacing {
    /// The slowest fixed rate: one pair every 100 s.
    pub const MIN_FPS: f64 = 0.01;
    /// The fastest fixed rate.
    pub const MAX_FPS: f64 = 1000.0;
}

/// Spaces deliveries for [`Pacing`].
///
/// Each pair is due one recorded gap (or one frame period) after the *previous delivery*,
/// not after the start: a consumer that falls behind gets the next pair at once but never
/// a burst, and replays never drop pairs, so a replay is deterministic.
#[derive(Debug, Clone)]
pub struct Pacer {
    pacing: Pacing,
    last: Option<(Instant, Duration)>,
}

impl Pacer {
    /// A pacer that has handed out nothing yet (the first pair is due at once).
    pub fn new(pacing: Pacing) -> Self {
        Self { pacing, last: None }
    }

    /// Sleeps until the pair stamped `timestamp` is due, or for `timeout` if that comes
    /// first. Returns `false` when it timed out (the pair is not due yet).
    pub fn wait(&mut self, timestamp: Duration, timeout: Duration) -> bool {
        let due = match (self.pacing, self.last) {
            (Pacing::Fastest, _) | (_, None) => None,
            // A gap too large for the clock (a corrupt recording) is delivered at once.
            (Pacing::Recorded, Some((at, ts))) => at.checked_add(timestamp.saturating_sub(ts)),
            (Pacing::Fps(fps), Some((at, _))) => Duration::try_from_secs_f64(1.0 / fps)
                .ok()
                .and_then(|gap| at.checked_add(gap)),
        };
        if let Some(due) = due {
            let now = Instant::now();
            if due > now {
                let need = due - now;
                if need > timeout {
                    std::thread::sleep(timeout);
                    return false;
                }
                std::thread::sleep(need);
            }
        }
        true
    }

    /// Records that the pair stamped `timestamp` was handed out now.
    pub fn delivered(&mut self, timestamp: Duration) {
        self.last = Some((Instant::now(), timestamp));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_error_maps_to_a_recovery() {
        let t = SourceError::Timeout {
            waited: Duration::from_millis(5),
        };
        assert_eq!(t.recovery(), Recovery::Retry);
        let c = SourceError::Corrupt {
            what: "left".into(),
            reason: "x".into(),
        };
        assert_eq!(c.recovery(), Recovery::Retry);
        let d = SourceError::Disconnected {
            what: "left".into(),
            reason: "x".into(),
        };
        assert_eq!(d.recovery(), Recovery::Reopen);
        let o = SourceError::Open {
            what: "/dev/video0".into(),
            reason: "x".into(),
        };
        assert_eq!(o.recovery(), Recovery::Reopen);
        assert_eq!(
            SourceError::Unsupported("x".into()).recovery(),
            Recovery::Fatal
        );
        assert_eq!(SourceError::invalid("a", "b").recovery(), Recovery::Fatal);
    }

    #[test]
    fn pacing_parses() {
        assert_eq!("recorded".parse::<Pacing>(), Ok(Pacing::Recorded));
        assert_eq!("fast".parse::<Pacing>(), Ok(Pacing::Fastest));
        assert_eq!("7.5".parse::<Pacing>(), Ok(Pacing::Fps(7.5)));
        assert!("0".parse::<Pacing>().is_err());
        assert!("-3".parse::<Pacing>().is_err());
        assert!("nan".parse::<Pacing>().is_err());
        assert!(
            "1e-300".parse::<Pacing>().is_err(),
            "a gap no clock can hold"
        );
        assert!("1e300".parse::<Pacing>().is_err());
        assert_eq!("0.01".parse::<Pacing>(), Ok(Pacing::Fps(0.01)));
        assert!("soon".parse::<Pacing>().is_err());
    }

    #[test]
    fn pacer_waits_at_least_the_recorded_gap_and_honours_timeout() {
        let mut p = Pacer::new(Pacing::Recorded);
        assert!(p.wait(Duration::from_millis(0), Duration::ZERO));
        p.delivered(Duration::from_millis(0));
        // Due in 40 ms but we only give it 1 ms: it must report "not yet".
        let start = Instant::now();
        assert!(!p.wait(Duration::from_millis(40), Duration::from_millis(1)));
        assert!(p.wait(Duration::from_millis(40), Duration::from_secs(5)));
        // Lower bounds only: sleeping never returns early.
        assert!(start.elapsed() >= Duration::from_millis(40));
    }

    #[test]
    fn fastest_pacer_never_sleeps_into_a_timeout() {
        let mut p = Pacer::new(Pacing::Fastest);
        p.delivered(Duration::ZERO);
        assert!(p.wait(Duration::from_secs(1000), Duration::ZERO));
    }
}
