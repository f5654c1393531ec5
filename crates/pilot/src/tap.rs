//! Taps: what watches the loop. Each gets every frame's results after the frame's byte was
//! sent, so nothing a tap does delays that byte; a tap that is slow itself should hand the
//! frame to a thread of its own and drop frames while that thread is busy.

use std::time::Duration;

use anyhow::{Context, Result};
use avoid::{Decider, Outcome};
use camera::replay::{Annotation, Recorder};
use camera::{GrayFrame, StereoPair};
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

/// Something that watches every frame.
pub trait Tap {
    /// One frame; an error ends the loop (after the stop byte).
    fn frame(&mut self, frame: &FrameReport<'_>) -> Result<()>;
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
