//! Frames for the tap without a loop: a pair, a map, an outcome, as the loop hands them.

#![allow(dead_code)]

use std::time::Duration;

use avoid::{Decision, Outcome, Reason, Speeds};
use camera::{GrayFrame, StereoPair};
use pilot::{FrameReport, Sent};
use stereo::DisparityMap;

/// A settings block of its own for each test: the process id keeps two runs of the suite
/// (or two test binaries) on one machine out of each other's topics.
pub fn settings(test: &str, domain: u16) -> stereopilot_ros2::Settings {
    stereopilot_ros2::Settings {
        domain,
        namespace: format!("/{test}_{}", std::process::id()),
        ..Default::default()
    }
}

pub struct Inputs {
    pub pair: StereoPair,
    pub map: DisparityMap,
    pub decider: avoid::Decider,
    pub outcome: Outcome,
}

/// A `w` x `h` map with a ramp of disparities and every seventh pixel invalid.
pub fn inputs(w: usize, h: usize, speeds: Speeds, reason: Reason) -> Inputs {
    let l = GrayFrame::from_fn(w, h, |x, y| (x * 7 + y * 3) as u8).unwrap();
    let r = GrayFrame::from_fn(w, h, |x, y| (x * 5 + y * 11) as u8).unwrap();
    let pair = StereoPair::new(l, r, Duration::from_millis(1234), Duration::ZERO, 5).unwrap();
    let data = (0..w * h)
        .map(|i| {
            if i % 7 == 3 {
                stereo::INVALID
            } else {
                (i % 50) as f32 * 0.25
            }
        })
        .collect();
    Inputs {
        pair,
        map: DisparityMap::from_vec(w, h, data).unwrap(),
        decider: avoid::DecisionParams::default().build().unwrap(),
        outcome: Outcome {
            decision: Decision::Forward,
            speeds,
            reason,
            regions: Vec::new(),
        },
    }
}

impl Inputs {
    pub fn report(&self, sent: Sent) -> FrameReport<'_> {
        FrameReport {
            pair: &self.pair,
            left: self.pair.left(),
            right: self.pair.right(),
            map: &self.map,
            max_disp: 64.0,
            decider: &self.decider,
            outcome: &self.outcome,
            remembered: None,
            memory: None,
            sent,
            byte: 0x77,
            label: "forward",
            match_ms: 1.0,
            latency_ms: 2.0,
            now: Duration::from_millis(1300),
        }
    }
}
