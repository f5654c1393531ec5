//! The one parameter struct, its defaults and its validation.

use core::fmt;
use core::str::FromStr;

use thiserror::Error;

use crate::decider::Decider;

/// The fastest forward speed the motor protocol can carry (`-8..=7`).
pub(crate) const SPEED_MAX: i8 = 7;

/// Which set of rules turns region statistics into a decision.
///
/// Both policies see the same regions and the same close rule; the difference is what they
/// do with them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "lowercase"))]
pub enum Policy {
    /// The original design's rules, with its open cases decided.
    ///
    /// The regions are grouped into a left, a center and a right sector (see
    /// [`DecisionParams::regions`]); a sector is close when any of its regions is close.
    /// "Last" is the direction of the most recent turn, [`DecisionParams::first_turn`] before
    /// the first one; every turn updates it.
    ///
    /// | left | center | right | decision   | why                                              |
    /// |------|--------|-------|------------|--------------------------------------------------|
    /// | -    | -      | -     | forward    | nothing close                                    |
    /// | -    | -      | close | left       | right close: turn left                           |
    /// | -    | close  | -     | last       | open case: no side is blocked, the way is; keep turning as before |
    /// | -    | close  | close | left       | right close, left free: turn left                |
    /// | close| -      | -     | right      | left close: turn right                           |
    /// | close| -      | close | last       | open case: both turn rules fire; treat as all close, do not drive into a gap the rule cannot judge |
    /// | close| close  | -     | right      | left close, right free: turn right               |
    /// | close| close  | close | last       | all close: keep turning the way it last turned   |
    ///
    /// It never stops, never slows down and ignores remembered nearness, like the original.
    Seed,
    /// Ours: the seed's inputs plus per-region nearness.
    ///
    /// * **Blind**: when fewer than [`DecisionParams::blind_share`] of the pixels in the rows
    ///   used are valid, it cannot judge what is ahead: it rotates in place (away from the
    ///   side remembered nearer, else the way it is or was last turning) until it sees
    ///   texture, or stops when [`DecisionParams::turn_when_blind`] is off.
    /// * **Nothing close**: forward, at [`DecisionParams::forward_speed`] while the nearest
    ///   region's robust nearness is at most [`DecisionParams::slow_from`] of the close
    ///   threshold, falling linearly to [`DecisionParams::min_forward_speed`] at the close
    ///   threshold. All regions count, since near the robot its body is wider than the center.
    /// * **Something close, not turning yet**: if exactly one side sector is close, turn away
    ///   from it (like the seed); otherwise (center only, or both sides) turn toward the side
    ///   whose robust nearness is lower by more than [`DecisionParams::turn_margin`], and
    ///   when neither is, the way it last turned.
    /// * **Something close, already turning**: keep turning the same way until nothing is
    ///   close. This commitment is the hysteresis: in a corner the seed flips left/right as
    ///   each wall comes into view, the default rotates on until the way is clear.
    /// * **Memory**: a remembered nearness given to [`Decider::decide_with_memory`] raises a
    ///   region's nearness and can make it close.
    /// * **With the loop's senses** ([`Decider::decide_sensed`]: the obstacle memory and the
    ///   floor's appearance):
    ///   * *Noise is not an obstacle.* A region that only the current map calls close, for
    ///     fewer than [`DecisionParams::confirm_frames`] frames in a row and without the
    ///     memory agreeing, slows the robot to [`DecisionParams::min_forward_speed`] instead
    ///     of turning it: a single-frame phantom in dim, noisy light costs a moment of slow
    ///     driving, not a turn. (The memory confirms what it reports on its own: a cell needs
    ///     obstacle evidence on two frames, or from stereo and appearance on one.)
    ///   * *Blind* means the map is blind and the floor's appearance says nothing either.
    ///     Then it creeps forward at [`DecisionParams::creep_speed`] while the memory knows
    ///     the path free for [`DecisionParams::creep_free_m`]; else it turns toward the
    ///     direction with the most ground known free (else as before); and after a whole
    ///     turn with nothing known free it stops, and says so ([`Reason::BlindStopped`]).
    ///
    /// [`Reason::BlindStopped`]: crate::Reason::BlindStopped
    #[default]
    Default,
}

impl Policy {
    /// `"seed"` or `"default"`, as accepted by [`Policy::from_str`].
    pub const fn as_str(self) -> &'static str {
        match self {
            Policy::Seed => "seed",
            Policy::Default => "default",
        }
    }
}

impl fmt::Display for Policy {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// A policy name other than `seed` or `default`.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
#[error("unknown policy {name:?}: expected \"seed\" or \"default\"")]
pub struct ParsePolicyError {
    /// The name given.
    pub name: String,
}

impl FromStr for Policy {
    type Err = ParsePolicyError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "seed" => Ok(Policy::Seed),
            "default" => Ok(Policy::Default),
            _ => Err(ParsePolicyError { name: s.to_owned() }),
        }
    }
}

/// A direction of rotation in place.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum Turn {
    /// Counter-clockwise seen from above: left wheel back, right wheel forward.
    #[default]
    Left,
    /// Clockwise seen from above: left wheel forward, right wheel back.
    Right,
}

impl Turn {
    /// The other direction.
    pub const fn opposite(self) -> Turn {
        match self {
            Turn::Left => Turn::Right,
            Turn::Right => Turn::Left,
        }
    }
}

/// The band of rows a decision looks at, as fractions of the map's height.
///
/// Fractions rather than row numbers so that one setting fits every resolution. Row `y` is
/// used when `floor(top * h) <= y < ceil(bottom * h)`; at least one row always is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RowBand {
    /// First row used, as a fraction of the height from the top, in `0..1`.
    pub top: f32,
    /// End of the rows used, as a fraction of the height from the top, in `top..=1`.
    pub bottom: f32,
}

impl RowBand {
    /// Every row.
    pub const ALL: RowBand = RowBand {
        top: 0.0,
        bottom: 1.0,
    };

    /// The row indices `start..end` this band selects in a map of `height` rows.
    pub fn rows(&self, height: usize) -> core::ops::Range<usize> {
        let h = height as f32;
        let start = ((self.top * h).floor() as usize).min(height.saturating_sub(1));
        let end = ((self.bottom * h).ceil() as usize).clamp(start + 1, height.max(start + 1));
        start..end
    }
}

impl Default for RowBand {
    /// [`RowBand::ALL`].
    fn default() -> Self {
        RowBand::ALL
    }
}

/// Every setting of a [`Decider`], with its default.
///
/// Build with struct update syntax and validate once:
///
/// ```
/// use avoid::{DecisionParams, RowBand};
/// // Ignore the bottom quarter (the floor) and call 70% of the range close.
/// let decider = DecisionParams {
///     rows: RowBand { top: 0.0, bottom: 0.75 },
///     close_fraction: 0.7,
///     ..Default::default()
/// }
/// .build()
/// .unwrap();
/// # let _ = decider;
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct DecisionParams {
    /// Which rules decide. Default: [`Policy::Default`].
    pub policy: Policy,
    /// Number of regions, equal-width column stripes from left to right; at least 1.
    /// Default: 3.
    ///
    /// The policies group them into three sectors: with an odd count the middle region is the
    /// center and the others are split evenly between left and right; with an even count there
    /// is no center and the halves are left and right (one region: center only).
    pub regions: usize,
    /// The rows looked at, e.g. `RowBand { top: 0.0, bottom: 0.75 }` to ignore the floor.
    /// Default: [`RowBand::ALL`].
    pub rows: RowBand,
    /// A pixel is close when its disparity exceeds this fraction of the maximum disparity;
    /// in `(0, 1)`. Default: 0.8, the original design's 80%.
    pub close_fraction: f32,
    /// A region is close when at least this share of its pixels (valid or not) is close, so
    /// that one noisy window does not stop the robot; in `(0, 1]`. At least one close pixel is
    /// always needed. Default: 0.02 (about two windows of a 320x240 map in 16x16 windows,
    /// split into thirds).
    pub min_close_share: f32,
    /// Speed of both wheels when driving forward at full speed; `1..=7`. Default: 7.
    pub forward_speed: i8,
    /// Wheel speed when rotating in place (one wheel `+v`, the other `-v`); `1..=7`.
    /// Default: 5.
    pub turn_speed: i8,
    /// The turn direction assumed before the first turn. Default: [`Turn::Left`].
    pub first_turn: Turn,
    /// Default policy: forward speed starts to fall when a region's robust nearness exceeds
    /// this fraction of the close threshold; in `[0, 1)`. Relative to the threshold so that
    /// any `close_fraction` keeps it valid. Default: 0.6 (0.48 of the maximum disparity with
    /// the default close fraction).
    pub slow_from: f32,
    /// Default policy: forward speed at the close threshold; `0..=forward_speed`.
    /// Default: 3.
    pub min_forward_speed: i8,
    /// Default policy: how much lower (as a fraction of the maximum disparity) one side's
    /// robust nearness must be to call it the freer side; in `[0, 1]`. Default: 0.05.
    pub turn_margin: f32,
    /// Default policy: the view is blind when fewer than this share of the pixels in the
    /// rows used are valid; in `[0, 1)`, 0 is never blind. Default: 0.05.
    pub blind_share: f32,
    /// Default policy: what to do when blind. `true` (the default): rotate in place, which a
    /// round robot can do without touching anything, until the view has texture again (a
    /// plain wall fills the view: look away from it). `false`: stop and wait.
    pub turn_when_blind: bool,
    /// Default policy with senses: frames in a row a region must be measured close before
    /// it turns the robot, unless the memory confirms it; at least 1 (1: at once).
    /// Default: 3 (0.2 s at 15 fps; the robot meanwhile drives at the minimum speed).
    pub confirm_frames: u32,
    /// Default policy with senses: forward speed when blind but the memory knows the path
    /// free; `1..=7`, and never above `forward_speed`. Default: 2.
    pub creep_speed: i8,
    /// Default policy with senses: how far ahead the path must be known free to creep when
    /// blind, metres; positive. Default: 0.4.
    pub creep_free_m: f32,
}

impl Default for DecisionParams {
    fn default() -> Self {
        Self {
            policy: Policy::Default,
            regions: 3,
            rows: RowBand::ALL,
            close_fraction: 0.8,
            min_close_share: 0.02,
            forward_speed: 7,
            turn_speed: 5,
            first_turn: Turn::Left,
            slow_from: 0.6,
            min_forward_speed: 3,
            turn_margin: 0.05,
            blind_share: 0.05,
            turn_when_blind: true,
            confirm_frames: 3,
            creep_speed: 2,
            creep_free_m: 0.4,
        }
    }
}

impl DecisionParams {
    /// Checks every setting and returns a decider with fresh policy state.
    pub fn build(&self) -> Result<Decider, ConfigError> {
        self.validate()?;
        Ok(Decider::new(self.clone()))
    }

    /// Checks every setting without building.
    pub fn validate(&self) -> Result<(), ConfigError> {
        if self.regions == 0 {
            return Err(ConfigError::NoRegions);
        }
        let RowBand { top, bottom } = self.rows;
        if !(top.is_finite() && bottom.is_finite() && 0.0 <= top && top < bottom && bottom <= 1.0) {
            return Err(ConfigError::Rows { top, bottom });
        }
        let f = self.close_fraction;
        if !(f > 0.0 && f < 1.0) {
            return Err(ConfigError::CloseFraction { value: f });
        }
        let s = self.min_close_share;
        if !(s > 0.0 && s <= 1.0) {
            return Err(ConfigError::MinCloseShare { value: s });
        }
        check_speed("forward_speed", self.forward_speed, 1, SPEED_MAX)?;
        check_speed("turn_speed", self.turn_speed, 1, SPEED_MAX)?;
        check_speed(
            "min_forward_speed",
            self.min_forward_speed,
            0,
            self.forward_speed,
        )?;
        if !(self.slow_from >= 0.0 && self.slow_from < 1.0) {
            return Err(ConfigError::SlowFrom {
                value: self.slow_from,
            });
        }
        if !(self.turn_margin >= 0.0 && self.turn_margin <= 1.0) {
            return Err(ConfigError::TurnMargin {
                value: self.turn_margin,
            });
        }
        if !(self.blind_share >= 0.0 && self.blind_share < 1.0) {
            return Err(ConfigError::BlindShare {
                value: self.blind_share,
            });
        }
        if self.confirm_frames == 0 {
            return Err(ConfigError::ConfirmFrames);
        }
        check_speed("creep_speed", self.creep_speed, 1, SPEED_MAX)?;
        if !(self.creep_free_m.is_finite() && self.creep_free_m > 0.0) {
            return Err(ConfigError::CreepFree {
                value: self.creep_free_m,
            });
        }
        Ok(())
    }
}

fn check_speed(name: &'static str, value: i8, min: i8, max: i8) -> Result<(), ConfigError> {
    if (min..=max).contains(&value) {
        Ok(())
    } else {
        Err(ConfigError::Speed {
            name,
            value,
            min,
            max,
        })
    }
}

/// A [`DecisionParams`] that cannot be built, with the offending values.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ConfigError {
    /// `regions` is 0.
    #[error("at least one region is needed")]
    NoRegions,
    /// The row band is not `0 <= top < bottom <= 1`.
    #[error("row band must satisfy 0 <= top < bottom <= 1, got top {top}, bottom {bottom}")]
    Rows {
        /// Given top.
        top: f32,
        /// Given bottom.
        bottom: f32,
    },
    /// `close_fraction` is outside `(0, 1)`.
    #[error("close fraction must be in (0, 1), got {value}")]
    CloseFraction {
        /// The value given.
        value: f32,
    },
    /// `min_close_share` is outside `(0, 1]`.
    #[error("minimum close share must be in (0, 1], got {value}")]
    MinCloseShare {
        /// The value given.
        value: f32,
    },
    /// A speed setting is outside its range.
    #[error("{name} must be in {min}..={max}, got {value}")]
    Speed {
        /// Which setting.
        name: &'static str,
        /// The value given.
        value: i8,
        /// Smallest allowed.
        min: i8,
        /// Largest allowed.
        max: i8,
    },
    /// `slow_from` is outside `[0, 1)`.
    #[error("slow_from must be in [0, 1), got {value}")]
    SlowFrom {
        /// The value given.
        value: f32,
    },
    /// `turn_margin` is outside `[0, 1]`.
    #[error("turn margin must be in [0, 1], got {value}")]
    TurnMargin {
        /// The value given.
        value: f32,
    },
    /// `blind_share` is outside `[0, 1)`.
    #[error("blind share must be in [0, 1), got {value}")]
    BlindShare {
        /// The value given.
        value: f32,
    },
    /// `confirm_frames` is 0.
    #[error("confirm_frames must be at least 1")]
    ConfirmFrames,
    /// `creep_free_m` is not positive.
    #[error("creep_free_m must be a positive number of metres, got {value}")]
    CreepFree {
        /// The value given.
        value: f32,
    },
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_build() {
        DecisionParams::default().build().unwrap();
    }

    #[test]
    fn bad_settings_are_refused_with_their_values() {
        let d = DecisionParams::default;
        let cases: Vec<(DecisionParams, ConfigError)> = vec![
            (DecisionParams { regions: 0, ..d() }, ConfigError::NoRegions),
            (
                DecisionParams {
                    rows: RowBand {
                        top: 0.5,
                        bottom: 0.5,
                    },
                    ..d()
                },
                ConfigError::Rows {
                    top: 0.5,
                    bottom: 0.5,
                },
            ),
            (
                DecisionParams {
                    rows: RowBand {
                        top: -0.1,
                        bottom: 0.5,
                    },
                    ..d()
                },
                ConfigError::Rows {
                    top: -0.1,
                    bottom: 0.5,
                },
            ),
            (
                DecisionParams {
                    close_fraction: 1.0,
                    ..d()
                },
                ConfigError::CloseFraction { value: 1.0 },
            ),
            (
                DecisionParams {
                    min_close_share: 0.0,
                    ..d()
                },
                ConfigError::MinCloseShare { value: 0.0 },
            ),
            (
                DecisionParams {
                    forward_speed: 8,
                    ..d()
                },
                ConfigError::Speed {
                    name: "forward_speed",
                    value: 8,
                    min: 1,
                    max: 7,
                },
            ),
            (
                DecisionParams {
                    turn_speed: 0,
                    ..d()
                },
                ConfigError::Speed {
                    name: "turn_speed",
                    value: 0,
                    min: 1,
                    max: 7,
                },
            ),
            (
                DecisionParams {
                    forward_speed: 4,
                    min_forward_speed: 5,
                    ..d()
                },
                ConfigError::Speed {
                    name: "min_forward_speed",
                    value: 5,
                    min: 0,
                    max: 4,
                },
            ),
            (
                DecisionParams {
                    slow_from: 1.0,
                    ..d()
                },
                ConfigError::SlowFrom { value: 1.0 },
            ),
            (
                DecisionParams {
                    turn_margin: f32::NAN,
                    ..d()
                },
                ConfigError::TurnMargin { value: f32::NAN },
            ),
            (
                DecisionParams {
                    blind_share: 1.0,
                    ..d()
                },
                ConfigError::BlindShare { value: 1.0 },
            ),
        ];
        for (params, expected) in cases {
            let err = params.build().unwrap_err();
            // NaN != NaN: compare the messages, which carry the values.
            assert_eq!(err.to_string(), expected.to_string(), "{params:?}");
        }
    }

    #[test]
    fn row_band_selects_rows() {
        assert_eq!(RowBand::ALL.rows(10), 0..10);
        let floorless = RowBand {
            top: 0.0,
            bottom: 0.75,
        };
        assert_eq!(floorless.rows(8), 0..6);
        assert_eq!(floorless.rows(10), 0..8);
        // A thin band still selects one row.
        let thin = RowBand {
            top: 0.5,
            bottom: 0.51,
        };
        assert_eq!(thin.rows(3), 1..2);
        assert_eq!(thin.rows(1), 0..1);
    }

    #[test]
    fn policy_names_round_trip() {
        for p in [Policy::Seed, Policy::Default] {
            assert_eq!(p.as_str().parse::<Policy>().unwrap(), p);
        }
        assert_eq!(
            "greedy".parse::<Policy>().unwrap_err().to_string(),
            "unknown policy \"greedy\": expected \"seed\" or \"default\""
        );
    }
}
