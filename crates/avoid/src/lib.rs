//! From a disparity map to a steering decision and two motor speeds.
//!
//! This crate is the "decide" stage of the pipeline
//! (frames -> disparity -> **decision** -> motor byte). It is pure: it reads a disparity map
//! that someone else computed and returns what the robot should do. It opens no files, talks
//! to no serial port, spawns no threads and prints nothing, so the same code runs on the robot,
//! in the simulator and in tests built from hand-made maps.
//!
//! # The original rule, and what it leaves open
//!
//! The original design splits the disparity image into a left, a center and a right region
//! and calls a region *close* when a window's disparity exceeds 80% of the maximum disparity.
//! It drives forward when nothing is close, turns left when the right is close, turns right
//! when the left is close and keeps turning the way it last turned when everything is close.
//! That is [`Policy::Seed`], kept exactly, with the cases the text leaves open decided and
//! written down in [`Policy::Seed`]'s truth table.
//!
//! [`Policy::Default`] keeps the same inputs and adds what the original lacked: it turns
//! toward the freer side, slows down as obstacles get nearer, commits to a turn until the way
//! ahead is clear (so it does not flicker left/right in a corner), and stops when it cannot
//! see enough to judge. It also takes an optional per-region *remembered* nearness
//! ([`Decider::decide_with_memory`]), which the obstacle memory in [`memory`] fills
//! ([`Decider::decide_remembering`]): obstacle points of earlier maps on a floor grid moved
//! by dead reckoning, so a textureless wall whose edges were seen stays an obstacle.
//!
//! # Why the API looks like this
//!
//! * **One parameter struct, validated once.** [`DecisionParams`] has public fields with
//!   documented defaults; [`DecisionParams::build`] checks every field and every combination
//!   and returns a [`Decider`] or a [`ConfigError`] carrying the offending values. After that a
//!   frame can only fail on its own size ([`MapError`]).
//! * **A borrowed map.** [`DisparityView`] borrows row-major `f32` data (stride = width), the
//!   layout the stereo crate produces, so no copy is made. A value that is negative or not
//!   finite is *invalid* (the stereo crate writes `-1.0`); invalid pixels never count as close.
//! * **Pixels, not windows.** The original counts close *windows*. A grid-mode map repeats
//!   each window's disparity over the window's pixels, so a share of pixels equals the share
//!   of windows (up to partial windows at the border); counting pixels works for dense maps
//!   too and needs no window size.
//! * **Noise-robust "close".** One noisy window must not stop the robot, so a region is close
//!   only when at least [`DecisionParams::min_close_share`] of its pixels are close. The same
//!   count defines the region's robust nearness [`RegionStats::near`]: the k-th largest valid
//!   disparity, where k is the number of close pixels needed. A region is close exactly when
//!   `near` exceeds the threshold, and the default policy's slow-down and side comparison use
//!   `near`, so one bright speck slows the robot no more than it stops it.
//! * **State in the decider.** Both policies remember something between frames (the seed its
//!   last turn; the default its current turn), so [`Decider::decide`] takes `&mut self`.
//!   [`Decider::reset`] forgets it.
//! * **Speeds, not bytes.** [`Speeds`] are the two signed motor speeds in the motor protocol's
//!   range `-8..=7`; turning is rotating in place (left `-v`, right `+v` turns left), as on the
//!   original robot. Encoding them into a byte is the motor crate's job.
//!
//! # Example
//!
//! ```
//! use avoid::{Decision, DecisionParams, DisparityView, Policy};
//!
//! // 6x2 map, maximum disparity 10: the right third holds a near obstacle (disparity 9).
//! let data = [1.0, 1.0, 1.0, 1.0, 9.0, 9.0, 1.0, 1.0, 1.0, 1.0, 9.0, 9.0];
//! let map = DisparityView::new(&data, 6, 2, 10.0).unwrap();
//! let mut decider = DecisionParams { policy: Policy::Seed, ..Default::default() }.build().unwrap();
//! let out = decider.decide(&map).unwrap();
//! assert_eq!(out.decision, Decision::Left);
//! assert_eq!((out.speeds.left, out.speeds.right), (-5, 5));
//! assert!(out.regions[2].close);
//! ```

#![deny(missing_docs)]
#![forbid(unsafe_code)]

mod decider;
pub mod floor;
mod map;
pub mod memory;
mod params;
mod regions;

pub use decider::{Decider, Decision, Outcome, Reason, Senses, Speeds};
pub use map::{DisparityView, MapError, is_valid};
pub use params::{ConfigError, DecisionParams, ParsePolicyError, Policy, RowBand, Turn};
pub use regions::RegionStats;
