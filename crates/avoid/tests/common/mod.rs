//! Constructed disparity maps for the policy tests.

#![allow(dead_code)]

use avoid::{Decider, DecisionParams, DisparityView, Outcome, Policy};

/// Map size used by most tests: 30 columns (three regions of 10), 10 rows.
pub const W: usize = 30;
pub const H: usize = 10;
/// Maximum disparity: the default close threshold is 0.8 * 64 = 51.2.
pub const MAX: f32 = 64.0;
/// A disparity well past the threshold.
pub const NEAR: f32 = 60.0;
/// A disparity well below it.
pub const FAR: f32 = 10.0;
/// The stereo crate's invalid marker.
pub const INVALID: f32 = -1.0;

/// A map whose left, center and right thirds hold one value each.
pub fn thirds(l: f32, c: f32, r: f32) -> Vec<f32> {
    let mut v = Vec::with_capacity(W * H);
    for _ in 0..H {
        for x in 0..W {
            v.push(match x / 10 {
                0 => l,
                1 => c,
                _ => r,
            });
        }
    }
    v
}

/// `thirds` with `NEAR` where the flag is set and `FAR` elsewhere.
pub fn flags(l: bool, c: bool, r: bool) -> Vec<f32> {
    let v = |b: bool| if b { NEAR } else { FAR };
    thirds(v(l), v(c), v(r))
}

pub fn decider(policy: Policy) -> Decider {
    DecisionParams {
        policy,
        ..Default::default()
    }
    .build()
    .unwrap()
}

pub fn decide(d: &mut Decider, data: &[f32]) -> Outcome {
    let map = DisparityView::new(data, W, H, MAX).unwrap();
    d.decide(&map).unwrap()
}
