//! The decider: region statistics in, a decision and two speeds out, with per-policy state.

use core::fmt;

use crate::map::{DisparityView, MapError, is_valid};
use crate::memory::ObstacleMemory;
use crate::params::{DecisionParams, Policy, Turn};
use crate::regions::{RegionStats, measure};

/// What the robot does next.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "lowercase"))]
pub enum Decision {
    /// Both wheels forward.
    Forward,
    /// Rotate in place to the left (left wheel back, right wheel forward).
    Left,
    /// Rotate in place to the right (left wheel forward, right wheel back).
    Right,
    /// Both wheels stopped.
    Stop,
}

impl Decision {
    /// `"forward"`, `"left"`, `"right"` or `"stop"`.
    pub const fn as_str(self) -> &'static str {
        match self {
            Decision::Forward => "forward",
            Decision::Left => "left",
            Decision::Right => "right",
            Decision::Stop => "stop",
        }
    }
}

impl fmt::Display for Decision {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl From<Turn> for Decision {
    fn from(t: Turn) -> Self {
        match t {
            Turn::Left => Decision::Left,
            Turn::Right => Decision::Right,
        }
    }
}

/// Signed wheel speeds in the motor protocol's range `-8..=7`; positive drives forward.
///
/// Every [`Outcome`] a [`Decider`] returns is within that range (the speed settings are
/// validated to `1..=7`, and a turn uses `-v` and `+v`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
pub struct Speeds {
    /// Left wheel.
    pub left: i8,
    /// Right wheel.
    pub right: i8,
}

impl Speeds {
    /// Both wheels stopped.
    pub const STOP: Speeds = Speeds { left: 0, right: 0 };
}

/// Why the default policy decided what it did (the seed policy's is always
/// [`Reason::Rules`]), for the status line and recordings.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "kebab-case"))]
pub enum Reason {
    /// The seed policy's truth table.
    Rules,
    /// Nothing close: forward, slower as things get nearer.
    Clear,
    /// Something only the current map calls close, not confirmed yet: forward slowly.
    Unconfirmed,
    /// Something confirmed close: turning away.
    Avoiding,
    /// Blind, and the path ahead known free: creeping forward.
    BlindCreep,
    /// Blind: turning to look for something (toward the most ground known free).
    BlindTurn,
    /// Blind after a whole turn with nothing known free: stopped.
    BlindStopped,
}

impl Reason {
    /// A few words for the status line, e.g. `"blind: stopped after a full turn"`.
    pub const fn as_str(self) -> &'static str {
        match self {
            Reason::Rules => "rules",
            Reason::Clear => "clear",
            Reason::Unconfirmed => "unconfirmed obstacle: slowing",
            Reason::Avoiding => "avoiding",
            Reason::BlindCreep => "blind: creeping into known floor",
            Reason::BlindTurn => "blind: turning to look",
            Reason::BlindStopped => "blind: stopped, nothing known free after a full turn",
        }
    }
}

/// The result of one decision.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
pub struct Outcome {
    /// What to do.
    pub decision: Decision,
    /// The wheel speeds that do it.
    pub speeds: Speeds,
    /// Why.
    pub reason: Reason,
    /// Statistics of each region, left to right.
    pub regions: Vec<RegionStats>,
}

/// What the loop knows beyond the map, for [`Decider::decide_sensed`]: the obstacle
/// memory's remembered nearness and free ground, and whether the floor's appearance sees.
#[derive(Debug, Clone, Copy)]
pub struct Senses<'a> {
    /// Remembered nearest disparity per region, as for
    /// [`decide_with_memory`](Decider::decide_with_memory).
    pub remembered: &'a [f32],
    /// How far the path straight ahead is known free, metres
    /// ([`ObstacleMemory::free_along`] at angle 0).
    pub free_ahead_m: f32,
    /// The robot-relative direction (radians, counter-clockwise) with the most ground known
    /// free and that distance in metres ([`ObstacleMemory::freest`]).
    pub freest: (f32, f32),
    /// The robot's dead-reckoned heading, radians: a blind turn is counted in it.
    pub heading_rad: f32,
    /// Another sensor (the floor's appearance) sees floor straight ahead on this frame,
    /// over the robot's path ([`FloorDetector::sees_floor_ahead`](crate::floor::FloorDetector::sees_floor_ahead)):
    /// an empty map is then not blindness.
    pub sees_floor: bool,
}

/// One side of the robot's view, gathered from its regions.
#[derive(Debug, Clone, Copy, Default)]
struct Sector {
    /// Any of its regions is close and confirmed (including remembered nearness, for the
    /// default policy).
    close: bool,
    /// Some region is measured close but not confirmed yet.
    unconfirmed: bool,
    /// Largest robust nearness of its regions, as a fraction of the maximum disparity; 0 when
    /// nothing is known.
    nearness: f32,
}

/// What each policy remembers between frames.
#[derive(Debug, Clone)]
enum State {
    Seed {
        last: Turn,
    },
    Default {
        last: Turn,
        /// The turn in progress: kept until a frame has nothing close.
        turning: Option<Turn>,
        /// With senses: per region, frames in a row it was measured close.
        streak: Vec<u32>,
        /// With senses: rotation so far in the current blind turn, radians, and the heading
        /// of the last frame.
        blind_turned: Option<(f32, f32)>,
    },
}

impl State {
    fn fresh(params: &DecisionParams) -> Self {
        match params.policy {
            Policy::Seed => State::Seed {
                last: params.first_turn,
            },
            Policy::Default => State::Default {
                last: params.first_turn,
                turning: None,
                streak: vec![0; params.regions],
                blind_turned: None,
            },
        }
    }
}

/// Turns disparity maps into decisions; built by [`DecisionParams::build`].
#[derive(Debug, Clone)]
pub struct Decider {
    params: DecisionParams,
    state: State,
    scratch: Vec<f32>,
    /// The remembered nearness of [`Decider::decide_remembering`], reused.
    remembered: Vec<f32>,
}

impl Decider {
    pub(crate) fn new(params: DecisionParams) -> Self {
        let state = State::fresh(&params);
        Self {
            params,
            state,
            scratch: Vec::new(),
            remembered: Vec::new(),
        }
    }

    /// The settings it was built with.
    pub fn params(&self) -> &DecisionParams {
        &self.params
    }

    /// Forgets the last turn (back to [`DecisionParams::first_turn`]) and any turn in
    /// progress.
    pub fn reset(&mut self) {
        self.state = State::fresh(&self.params);
    }

    /// The direction of the most recent turn, or [`DecisionParams::first_turn`] before any.
    pub fn last_turn(&self) -> Turn {
        match &self.state {
            State::Seed { last } | State::Default { last, .. } => *last,
        }
    }

    /// Decides on one map.
    ///
    /// Fails only when the map has fewer columns than there are regions.
    pub fn decide(&mut self, map: &DisparityView<'_>) -> Result<Outcome, MapError> {
        self.decide_inner(map, None, None)
    }

    /// Decides on one map with what the loop knows beyond it ([`Senses`]): the default
    /// policy then confirms obstacles before it turns for them and uses the ground known
    /// free when blind (see [`Policy::Default`]). The seed policy ignores the senses.
    ///
    /// Fails like [`decide_with_memory`](Self::decide_with_memory).
    pub fn decide_sensed(
        &mut self,
        map: &DisparityView<'_>,
        senses: &Senses<'_>,
    ) -> Result<Outcome, MapError> {
        if senses.remembered.len() != self.params.regions {
            return Err(MapError::MemoryLength {
                expected: self.params.regions,
                got: senses.remembered.len(),
            });
        }
        self.decide_inner(map, Some(senses.remembered), Some(senses))
    }

    /// Decides on one map plus a remembered nearest disparity per region (left to right, in
    /// the map's disparity units; a negative or non-finite value means nothing remembered).
    ///
    /// This is the hook for an obstacle memory: what the robot saw earlier and can no longer
    /// see (a textureless wall up close, an obstacle that left the view while turning). The
    /// default policy treats a remembered value like a measured robust nearness: it counts
    /// toward slowing down and side comparison and makes the region close when it exceeds
    /// the threshold. The seed policy ignores it. [`Outcome::regions`] reports what was
    /// measured only.
    pub fn decide_with_memory(
        &mut self,
        map: &DisparityView<'_>,
        remembered: &[f32],
    ) -> Result<Outcome, MapError> {
        if remembered.len() != self.params.regions {
            return Err(MapError::MemoryLength {
                expected: self.params.regions,
                got: remembered.len(),
            });
        }
        self.decide_inner(map, Some(remembered), None)
    }

    /// Feeds `map` to `memory` ([`ObstacleMemory::observe`]), then decides on the map plus
    /// the memory's remembered nearness ([`ObstacleMemory::remembered`], one value per
    /// region) with [`decide_with_memory`](Self::decide_with_memory).
    ///
    /// Call [`ObstacleMemory::advance`] with the returned speeds afterwards, for the time
    /// until the next frame. Fails like [`decide`](Self::decide).
    pub fn decide_remembering(
        &mut self,
        map: &DisparityView<'_>,
        memory: &mut ObstacleMemory,
    ) -> Result<Outcome, MapError> {
        memory.observe(map);
        let mut remembered = core::mem::take(&mut self.remembered);
        remembered.clear();
        remembered.resize(self.params.regions, -1.0);
        memory.remembered_for(map, &mut remembered);
        let out = self.decide_with_memory(map, &remembered);
        self.remembered = remembered;
        out
    }

    fn decide_inner(
        &mut self,
        map: &DisparityView<'_>,
        remembered: Option<&[f32]>,
        senses: Option<&Senses<'_>>,
    ) -> Result<Outcome, MapError> {
        let p = &self.params;
        if map.width() < p.regions {
            return Err(MapError::TooNarrow {
                width: map.width(),
                regions: p.regions,
            });
        }
        let max = map.max_disp();
        let threshold = p.close_fraction * max;
        let mut regions = Vec::with_capacity(p.regions);
        measure(
            map,
            p.regions,
            p.rows.rows(map.height()),
            threshold,
            p.min_close_share,
            &mut self.scratch,
            &mut regions,
        );

        let (decision, speeds, reason) = match &mut self.state {
            State::Seed { last } => {
                let [l, c, r] = sectors(&regions, None, None, threshold, max);
                let (d, s) = seed(p, last, l.close, c.close, r.close);
                (d, s, Reason::Rules)
            }
            State::Default {
                last,
                turning,
                streak,
                blind_turned,
            } => {
                let pixels: usize = regions.iter().map(|s| s.pixels).sum();
                let valid: f32 = regions
                    .iter()
                    .map(|s| s.valid_share * s.pixels as f32)
                    .sum();
                let blind = valid < p.blind_share * pixels as f32;
                // A region the map calls close is confirmed after `confirm_frames` in a row
                // (with senses; at once without).
                for (n, r) in streak.iter_mut().zip(&regions) {
                    *n = if r.close { n.saturating_add(1) } else { 0 };
                }
                let need = if senses.is_some() {
                    p.confirm_frames
                } else {
                    1
                };
                let confirmed: Vec<bool> = streak.iter().map(|&n| n >= need).collect();
                let sec = sectors(&regions, remembered, Some(&confirmed), threshold, max);
                match senses {
                    Some(s) if blind && !s.sees_floor => {
                        blind_with_senses(p, last, turning, blind_turned, s, sec)
                    }
                    _ => {
                        *blind_turned = None;
                        default(p, last, turning, blind && senses.is_none(), sec)
                    }
                }
            }
        };
        Ok(Outcome {
            decision,
            speeds,
            reason,
            regions,
        })
    }
}

/// Which regions form the left, center and right sectors (see [`DecisionParams::regions`]).
fn sector_of(i: usize, n: usize) -> usize {
    let half = n / 2;
    if n % 2 == 1 && i == half {
        1
    } else if i < half {
        0
    } else {
        2
    }
}

/// The three sectors; `confirmed[i]` says whether region `i`'s measured closeness counts
/// yet (all of them when `None`).
fn sectors(
    regions: &[RegionStats],
    remembered: Option<&[f32]>,
    confirmed: Option<&[bool]>,
    threshold: f32,
    max: f32,
) -> [Sector; 3] {
    let mut out = [Sector::default(); 3];
    let n = regions.len();
    for (i, r) in regions.iter().enumerate() {
        let memory = remembered.map(|m| m[i]).filter(|&d| is_valid(d));
        let near = match (r.near, memory) {
            (Some(a), Some(b)) => Some(a.max(b)),
            (a, b) => a.or(b),
        };
        let s = &mut out[sector_of(i, n)];
        let remembered_close = memory.is_some_and(|d| d > threshold);
        let measured = r.close && confirmed.is_none_or(|c| c[i]);
        s.close |= measured || remembered_close;
        s.unconfirmed |= r.close && !measured && !remembered_close;
        s.nearness = s.nearness.max(near.map_or(0.0, |d| d / max));
    }
    out
}

fn turn_speeds(turn: Turn, v: i8) -> Speeds {
    match turn {
        Turn::Left => Speeds { left: -v, right: v },
        Turn::Right => Speeds { left: v, right: -v },
    }
}

fn turn(p: &DecisionParams, last: &mut Turn, t: Turn) -> (Decision, Speeds) {
    *last = t;
    (t.into(), turn_speeds(t, p.turn_speed))
}

/// The seed policy's truth table (documented on [`Policy::Seed`]).
fn seed(p: &DecisionParams, last: &mut Turn, l: bool, c: bool, r: bool) -> (Decision, Speeds) {
    match (l, c, r) {
        (false, false, false) => {
            let v = p.forward_speed;
            (Decision::Forward, Speeds { left: v, right: v })
        }
        (false, _, true) => turn(p, last, Turn::Left),
        (true, _, false) => turn(p, last, Turn::Right),
        // Center only, both sides, everything: keep turning the way it last turned.
        _ => {
            let t = *last;
            turn(p, last, t)
        }
    }
}

/// The default policy (documented on [`Policy::Default`]).
fn default(
    p: &DecisionParams,
    last: &mut Turn,
    turning: &mut Option<Turn>,
    blind: bool,
    [l, c, r]: [Sector; 3],
) -> (Decision, Speeds, Reason) {
    if blind {
        if !p.turn_when_blind {
            *turning = None;
            return (Decision::Stop, Speeds::STOP, Reason::BlindStopped);
        }
        let t = turning.unwrap_or_else(|| freer(p, *last, l, r));
        *turning = Some(t);
        let (d, s) = turn(p, last, t);
        return (d, s, Reason::BlindTurn);
    }
    if !(l.close || c.close || r.close) {
        *turning = None;
        if l.unconfirmed || c.unconfirmed || r.unconfirmed {
            let v = p.min_forward_speed;
            return (
                Decision::Forward,
                Speeds { left: v, right: v },
                Reason::Unconfirmed,
            );
        }
        let nearness = l.nearness.max(c.nearness).max(r.nearness);
        let v = forward_speed(p, nearness);
        return (
            Decision::Forward,
            Speeds { left: v, right: v },
            Reason::Clear,
        );
    }
    let t = match *turning {
        Some(t) => t,
        None => match (l.close, r.close) {
            (true, false) => Turn::Right,
            (false, true) => Turn::Left,
            _ => freer(p, *last, l, r),
        },
    };
    *turning = Some(t);
    let (d, s) = turn(p, last, t);
    (d, s, Reason::Avoiding)
}

/// Blind with senses (documented on [`Policy::Default`]): creep into ground known free,
/// else turn toward the most of it, and stop after a whole turn with nothing known free.
fn blind_with_senses(
    p: &DecisionParams,
    last: &mut Turn,
    turning: &mut Option<Turn>,
    blind_turned: &mut Option<(f32, f32)>,
    senses: &Senses<'_>,
    [l, _, r]: [Sector; 3],
) -> (Decision, Speeds, Reason) {
    if senses.free_ahead_m >= p.creep_free_m {
        *turning = None;
        *blind_turned = None;
        let v = p.creep_speed.min(p.forward_speed);
        return (
            Decision::Forward,
            Speeds { left: v, right: v },
            Reason::BlindCreep,
        );
    }
    // The rotation of this blind turn so far, from the dead-reckoned heading.
    let turned = match *blind_turned {
        Some((sum, prev)) => sum + wrap(senses.heading_rad - prev).abs(),
        None => 0.0,
    };
    *blind_turned = Some((turned, senses.heading_rad));
    let (angle, free) = senses.freest;
    let known_free = free >= p.creep_free_m;
    if turned >= core::f32::consts::TAU && !known_free {
        return (Decision::Stop, Speeds::STOP, Reason::BlindStopped);
    }
    // The direction is chosen once, when the turn starts (or kept from the avoidance turn
    // in progress), and kept until a frame is clear: a noisy view must not swing it.
    let t = turning.unwrap_or_else(|| {
        if known_free && angle.abs() > 1e-3 {
            if angle > 0.0 { Turn::Left } else { Turn::Right }
        } else {
            freer(p, *last, l, r)
        }
    });
    *turning = Some(t);
    let (d, s) = turn(p, last, t);
    (d, s, Reason::BlindTurn)
}

/// An angle difference into `(-pi, pi]`.
fn wrap(a: f32) -> f32 {
    use core::f32::consts::{PI, TAU};
    let a = a % TAU;
    if a > PI {
        a - TAU
    } else if a <= -PI {
        a + TAU
    } else {
        a
    }
}

/// The side whose nearness is lower by more than the margin, else `last`.
fn freer(p: &DecisionParams, last: Turn, l: Sector, r: Sector) -> Turn {
    if r.nearness < l.nearness - p.turn_margin {
        Turn::Right
    } else if l.nearness < r.nearness - p.turn_margin {
        Turn::Left
    } else {
        last
    }
}

/// Full speed up to `slow_from`, falling linearly to `min_forward_speed` at the threshold.
fn forward_speed(p: &DecisionParams, nearness: f32) -> i8 {
    let (hi, lo) = (f32::from(p.forward_speed), f32::from(p.min_forward_speed));
    let start = p.slow_from * p.close_fraction;
    let t = ((nearness - start) / (p.close_fraction - start)).clamp(0.0, 1.0);
    (hi - (hi - lo) * t).round() as i8
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sectors_for_each_region_count() {
        let groups = |n: usize| (0..n).map(|i| sector_of(i, n)).collect::<Vec<_>>();
        assert_eq!(groups(1), [1]);
        assert_eq!(groups(2), [0, 2]);
        assert_eq!(groups(3), [0, 1, 2]);
        assert_eq!(groups(4), [0, 0, 2, 2]);
        assert_eq!(groups(5), [0, 0, 1, 2, 2]);
    }

    #[test]
    fn forward_speed_falls_from_slow_from_to_threshold() {
        let p = DecisionParams::default(); // 7 -> 3 between 0.48 and 0.8
        assert_eq!(forward_speed(&p, 0.0), 7);
        assert_eq!(forward_speed(&p, 0.48), 7);
        assert_eq!(forward_speed(&p, 0.5), 7);
        assert_eq!(forward_speed(&p, 0.65), 5);
        assert_eq!(forward_speed(&p, 0.8), 3);
        assert_eq!(forward_speed(&p, 1.0), 3);
    }
}
