//! Fault injection for tests of whatever consumes a [`FrameSource`].
//!
//! [`FaultySource`] wraps any source (usually a [`MemorySource`](crate::replay::MemorySource)
//! or a replay) and, at chosen points, stalls, drops a corrupt frame, loses the device
//! for a number of reopen attempts, ends, or fails for good. The run loop's tests use it
//! to check "stop after 200 ms without a pair, keep trying" and "reopen with backoff
//! while the motors stay stopped" without a camera.
//!
//! Faults are keyed by how many pairs have been delivered when they strike:
//! `.at(3, Fault::Stall(250 ms))` delivers pairs 0, 1, 2, then stalls. Several faults at
//! one point strike one after another, one per call.

use std::collections::VecDeque;
use std::time::{Duration, Instant};

use crate::frame::StereoPair;
use crate::source::{FrameSource, SourceError, SourceInfo, SourceStats};

/// One injected fault.
#[derive(Debug, Clone, PartialEq)]
pub enum Fault {
    /// No pair for this long (real time). Calls with a shorter timeout sleep that timeout
    /// and return [`SourceError::Timeout`]; the pair after the stall is the inner source's
    /// next one.
    Stall(Duration),
    /// One call returns [`SourceError::Corrupt`].
    Corrupt,
    /// The device is lost: calls return [`SourceError::Disconnected`] until `reopen`
    /// has failed `failed_reopens` times (with [`SourceError::Open`]) and then succeeded.
    Disconnect {
        /// Reopen attempts that fail before one succeeds.
        failed_reopens: u32,
    },
    /// The stream ends (`Ok(None)` from then on).
    End,
    /// A fatal error ([`SourceError::Invalid`]) from then on.
    Fatal,
}

/// A [`FrameSource`] wrapper that injects [`Fault`]s; see the module docs.
#[derive(Debug)]
pub struct FaultySource<S> {
    inner: S,
    plan: VecDeque<(u64, Fault)>,
    delivered: u64,
    stall_until: Option<Instant>,
    disconnected: Option<u32>,
    ended: bool,
    failed: bool,
    reopen_attempts: u64,
    stats: SourceStats,
}

impl<S: FrameSource> FaultySource<S> {
    /// Wraps `inner` with no faults planned.
    pub fn new(inner: S) -> Self {
        Self {
            inner,
            plan: VecDeque::new(),
            delivered: 0,
            stall_until: None,
            disconnected: None,
            ended: false,
            failed: false,
            reopen_attempts: 0,
            stats: SourceStats::default(),
        }
    }

    /// Plans `fault` for when `after_pairs` pairs have been delivered.
    pub fn at(mut self, after_pairs: u64, fault: Fault) -> Self {
        let pos = self
            .plan
            .iter()
            .position(|(n, _)| *n > after_pairs)
            .unwrap_or(self.plan.len());
        self.plan.insert(pos, (after_pairs, fault));
        self
    }

    /// Pairs delivered so far.
    pub fn delivered(&self) -> u64 {
        self.delivered
    }

    /// Calls to `reopen` so far, failed or not.
    pub fn reopen_attempts(&self) -> u64 {
        self.reopen_attempts
    }

    /// The wrapped source.
    pub fn inner(&self) -> &S {
        &self.inner
    }

    fn lost(&self) -> SourceError {
        SourceError::Disconnected {
            what: "test camera".into(),
            reason: "injected disconnect".into(),
        }
    }
}

impl<S: FrameSource> FrameSource for FaultySource<S> {
    fn next_pair(&mut self, timeout: Duration) -> Result<Option<StereoPair>, SourceError> {
        if self.failed {
            return Err(SourceError::invalid("test source", "injected fatal error"));
        }
        if self.ended {
            return Ok(None);
        }
        if self.disconnected.is_some() {
            return Err(self.lost());
        }
        if self.stall_until.is_none()
            && let Some((n, _)) = self.plan.front()
            && *n <= self.delivered
        {
            let (_, fault) = self.plan.pop_front().expect("front exists");
            match fault {
                Fault::Stall(d) => self.stall_until = Some(Instant::now() + d),
                Fault::Corrupt => {
                    self.stats.corrupt_frames += 1;
                    return Err(SourceError::Corrupt {
                        what: "test camera".into(),
                        reason: "injected corrupt frame".into(),
                    });
                }
                Fault::Disconnect { failed_reopens } => {
                    self.disconnected = Some(failed_reopens);
                    return Err(self.lost());
                }
                Fault::End => {
                    self.ended = true;
                    return Ok(None);
                }
                Fault::Fatal => {
                    self.failed = true;
                    return Err(SourceError::invalid("test source", "injected fatal error"));
                }
            }
        }
        let mut timeout = timeout;
        if let Some(until) = self.stall_until {
            let now = Instant::now();
            if until > now {
                let left = until - now;
                if left > timeout {
                    std::thread::sleep(timeout);
                    return Err(SourceError::Timeout { waited: timeout });
                }
                std::thread::sleep(left);
                timeout -= left;
            }
            self.stall_until = None;
        }
        let pair = self.inner.next_pair(timeout)?;
        if let Some(p) = &pair {
            self.delivered += 1;
            self.stats.count_pair(p);
        }
        Ok(pair)
    }

    fn info(&self) -> SourceInfo {
        let mut info = self.inner.info();
        info.description = format!("faulty {}", info.description);
        info
    }

    /// Fails while an injected disconnect still has failures to give, then succeeds; a
    /// healthy source reopens as a no-op.
    fn reopen(&mut self) -> Result<(), SourceError> {
        self.reopen_attempts += 1;
        match self.disconnected {
            Some(0) => {
                self.disconnected = None;
                self.stats.reopens += 1;
                Ok(())
            }
            Some(n) => {
                self.disconnected = Some(n - 1);
                Err(SourceError::Open {
                    what: "test camera".into(),
                    reason: "injected: not back yet".into(),
                })
            }
            None => Ok(()),
        }
    }

    fn stats(&self) -> SourceStats {
        self.stats
    }
}
