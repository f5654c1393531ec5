//! Obstacle memory: what the camera saw, kept on a floor grid moved by dead reckoning.
//!
//! A plain wall up close has no texture, so the matcher finds nothing valid on it (or
//! garbage) and the region rule never calls it close. The memory keeps the obstacle points of
//! earlier maps, seen when the wall was far enough for its edges (or its whole extent) to
//! match, and hands the decider a remembered nearness per region
//! ([`Decider::decide_with_memory`](crate::Decider::decide_with_memory)).
//!
//! # Model
//!
//! * **Points.** Every [`MemoryParams::step`]-th pixel of every `step`-th row with a valid,
//!   positive disparity is projected with the [`CameraGeometry`] (a rectified, level camera
//!   at the robot's turning centre). Points nearer than [`MemoryParams::max_range_m`] whose
//!   height above the floor lies in `min_height_m..=max_height_m` are obstacle points; lower
//!   ones are floor, higher ones are above the robot.
//! * **Evidence.** A cell becomes (or stays) an obstacle when one map puts at least
//!   [`MemoryParams::min_points`] obstacle points into it, so one wrong match makes no
//!   phantom. Such a cell gets a life of [`MemoryParams::fade_s`] seconds and remembers the
//!   highest point seen in it.
//! * **Fading.** [`ObstacleMemory::advance`] spends the elapsed time from every cell's life; a
//!   cell not re-seen for `fade_s` is forgotten.
//! * **Floor ends.** A level camera sees the floor on every row below the horizon, nearer
//!   toward the bottom. Where, in a column, the floor's disparities give way to invalid
//!   pixels and nothing above it in the column is seen beyond that point, something
//!   stands there even if it
//!   shows no disparity of its own: a plain wall hides the floor behind it. That column
//!   gives one obstacle point at the floor's end ([`MemoryParams::floor_boundary`]).
//! * **The floor's appearance** ([`crate::floor`], a second sensor,
//!   [`ObstacleMemory::observe_with_floor`]) ends the floor in a column by what it looks
//!   like, even with no disparity at all: the floor before that end is free, the end is an
//!   obstacle. Where it sees the floor go on past a stereo floor end, that end is no
//!   obstacle (a faint grain that stops matching in dim light); where both end the floor in
//!   the same cell, the cell is confirmed at once.
//! * **Free-space clearing.** When a map sees valid points *farther* than a remembered cell
//!   (by [`MemoryParams::clear_margin_m`]) through the cell's columns, on rows whose rays pass
//!   the cell's range at or below its top, on more than half of those columns, the cell
//!   is *seen through*: during the next `advance` it fades
//!   [`MemoryParams::clear_speedup`] times faster. Cells outside the current view, and
//!   columns where the map is invalid or nearer, give no such evidence: those cells only fade
//!   with time. So wrong memories and odometry drift clear up where the camera can check
//!   them, and a textureless wall (invalid) stays.
//! * **Grid and motion.** The grid is square, [`MemoryParams::extent_m`] a side, in cells of
//!   [`MemoryParams::cell_m`], and fixed in an *odometry frame*: the frame the robot started
//!   in, integrated from the **commanded** [`Speeds`] by [`MotionModel`] (never a measured
//!   pose, there is none). The memory tracks its estimated [`Pose`] in that frame. Whenever
//!   the robot enters another cell the grid is scrolled by whole cells to stay centred on
//!   it, so stored cells are never resampled or blurred by rotation; cells that scroll off
//!   the far side are dropped.
//!
//! # Loop
//!
//! Per frame: [`observe`](ObstacleMemory::observe) the map (or
//! [`observe_with_floor`](ObstacleMemory::observe_with_floor) it with the floor detector's
//! view), read
//! [`remembered`](ObstacleMemory::remembered), decide with
//! [`Decider::decide_with_memory`](crate::Decider::decide_with_memory) (or do all three with
//! [`Decider::decide_remembering`](crate::Decider::decide_remembering)), send the speeds, then
//! [`advance`](ObstacleMemory::advance) by the commanded speeds for the time until the next
//! frame.
//!
//! ```
//! use avoid::memory::{CameraGeometry, MemoryParams, ObstacleMemory};
//! use avoid::{DecisionParams, DisparityView};
//!
//! let geometry = CameraGeometry { focal_px: 80.0, cx: 39.5, cy: 29.5, baseline_m: 0.1, height_m: 0.2 };
//! let mut memory = ObstacleMemory::new(geometry, MemoryParams::default()).unwrap();
//! let mut decider = DecisionParams::default().build().unwrap();
//! // A wall 1 m ahead filling an 80x60 map: disparity f*B/Z = 8.
//! let data = vec![8.0; 80 * 60];
//! let map = DisparityView::new(&data, 80, 60, 24.0).unwrap();
//! // Seen on two frames in a row: a cell is reported from its second (`confirm_frames`).
//! memory.observe(&map);
//! let out = decider.decide_remembering(&map, &mut memory).unwrap();
//! memory.advance(out.speeds, 0.1);
//! let mut near = [0.0; 3];
//! memory.remembered(80, 24.0, &mut near);
//! // Forward at 7 (0.25 m/s) for 0.1 s: the cells (1.0..1.05 m, centre 1.025 m) are now
//! // 1.0 m ahead.
//! assert_eq!(out.speeds.left, 7);
//! assert!((near[1] - 8.0 / 1.0).abs() < 1e-3);
//! ```

use core::f32::consts::PI;

use thiserror::Error;

use crate::decider::Speeds;
use crate::floor::FloorEnd;
use crate::map::{DisparityView, is_valid};

/// A rectified, level stereo camera above a flat floor, at the robot's turning centre,
/// looking straight ahead.
///
/// Pixel `(x, y)` (column, row, row 0 at the top) with disparity `d` is the point at depth
/// `Z = focal_px * baseline_m / d`, lateral offset `X = (x - cx) * Z / focal_px` (right
/// positive) and height above the floor `height_m + (cy - y) * Z / focal_px`. So a floor
/// point at depth `Z` shows at row `cy + focal_px * height_m / Z`, with disparity
/// `baseline_m * (y - cy) / height_m`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraGeometry {
    /// Focal length in pixels of the map (scale it when the map is downsampled); positive.
    pub focal_px: f32,
    /// Column of the optical centre, in pixels; finite.
    pub cx: f32,
    /// Row of the optical centre, in pixels; finite.
    pub cy: f32,
    /// Distance between the two cameras in metres; positive.
    pub baseline_m: f32,
    /// Height of the optical centre above the floor in metres; positive.
    pub height_m: f32,
}

impl CameraGeometry {
    /// Checks that the lengths are positive and finite and the centre finite.
    pub fn validate(&self) -> Result<(), MemoryConfigError> {
        positive("focal_px", self.focal_px)?;
        finite("cx", self.cx)?;
        finite("cy", self.cy)?;
        positive("baseline_m", self.baseline_m)?;
        positive("height_m", self.height_m)
    }

    /// `focal_px * baseline_m`: disparity times depth.
    pub fn focal_baseline(&self) -> f32 {
        self.focal_px * self.baseline_m
    }

    /// The disparity of a point at depth `z_m` (infinite at 0).
    pub fn disparity_at(&self, z_m: f32) -> f32 {
        self.focal_baseline() / z_m
    }

    /// The point seen at pixel `(x, y)` with disparity `d`; `None` when `d` is invalid or 0.
    pub fn project(&self, x: f32, y: f32, d: f32) -> Option<CameraPoint> {
        if !(is_valid(d) && d > 0.0) {
            return None;
        }
        let depth_m = self.focal_baseline() / d;
        Some(CameraPoint {
            lateral_m: (x - self.cx) * depth_m / self.focal_px,
            depth_m,
            height_m: self.height_m + (self.cy - y) * depth_m / self.focal_px,
        })
    }
}

/// A point in front of the camera.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraPoint {
    /// Sideways offset in metres, right positive.
    pub lateral_m: f32,
    /// Distance ahead in metres.
    pub depth_m: f32,
    /// Height above the floor in metres.
    pub height_m: f32,
}

/// How far and how much the robot moved in one step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Motion {
    /// Distance travelled by the robot's centre along its arc, metres; negative backwards.
    pub distance_m: f32,
    /// Change of heading in radians, counter-clockwise (a left turn) positive.
    pub rotation_rad: f32,
}

/// Differential-drive kinematics of the commanded wheel speeds.
///
/// Wheel speed in m/s is `speed * metres_per_second_per_step` for a [`Speeds`] value in
/// `-8..=7`; the robot moves at the mean of the two wheels and turns at their difference over
/// the wheel base. Left `-v`, right `+v` turns in place counter-clockwise (left).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotionModel {
    /// Wheel speed for one speed step, m/s; positive. Default: `0.25 / 7` (0.25 m/s at the
    /// top speed 7).
    pub metres_per_second_per_step: f32,
    /// Distance between the wheels' contact points, metres; positive. Default: 0.15.
    pub wheel_base_m: f32,
}

impl Default for MotionModel {
    fn default() -> Self {
        Self {
            metres_per_second_per_step: 0.25 / 7.0,
            wheel_base_m: 0.15,
        }
    }
}

impl MotionModel {
    /// Checks both fields are positive and finite.
    pub fn validate(&self) -> Result<(), MemoryConfigError> {
        positive(
            "motion.metres_per_second_per_step",
            self.metres_per_second_per_step,
        )?;
        positive("motion.wheel_base_m", self.wheel_base_m)
    }

    /// The motion of holding `speeds` for `dt_s` seconds.
    pub fn motion(&self, speeds: Speeds, dt_s: f32) -> Motion {
        let vl = f32::from(speeds.left) * self.metres_per_second_per_step;
        let vr = f32::from(speeds.right) * self.metres_per_second_per_step;
        Motion {
            distance_m: 0.5 * (vl + vr) * dt_s,
            rotation_rad: (vr - vl) / self.wheel_base_m * dt_s,
        }
    }
}

/// The robot's estimated pose in the odometry frame: `x` is the initial forward direction,
/// `y` the initial left, heading counter-clockwise from `x`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Pose {
    /// Metres along the initial forward direction.
    pub x_m: f32,
    /// Metres along the initial left direction.
    pub y_m: f32,
    /// Heading in radians, counter-clockwise, in `(-pi, pi]`.
    pub heading_rad: f32,
}

impl Pose {
    /// The pose after `m`, integrated exactly along the arc of constant speeds.
    pub fn moved(self, m: Motion) -> Pose {
        let half = 0.5 * m.rotation_rad;
        let chord = if half.abs() < 1e-6 {
            m.distance_m
        } else {
            m.distance_m * half.sin() / half
        };
        let dir = self.heading_rad + half;
        Pose {
            x_m: self.x_m + chord * dir.cos(),
            y_m: self.y_m + chord * dir.sin(),
            heading_rad: wrap_angle(self.heading_rad + m.rotation_rad),
        }
    }

    /// Odometry-frame point `(x, y)` as `(forward, left)` metres from the robot.
    pub fn to_robot(&self, x_m: f32, y_m: f32) -> (f32, f32) {
        let (s, c) = self.heading_rad.sin_cos();
        let (dx, dy) = (x_m - self.x_m, y_m - self.y_m);
        (dx * c + dy * s, -dx * s + dy * c)
    }

    /// Robot-relative `(forward, left)` as an odometry-frame point `(x, y)`.
    pub fn to_odometry(&self, forward_m: f32, left_m: f32) -> (f32, f32) {
        let (s, c) = self.heading_rad.sin_cos();
        (
            self.x_m + forward_m * c - left_m * s,
            self.y_m + forward_m * s + left_m * c,
        )
    }
}

fn wrap_angle(a: f32) -> f32 {
    let mut a = a % (2.0 * PI);
    if a > PI {
        a -= 2.0 * PI;
    } else if a <= -PI {
        a += 2.0 * PI;
    }
    a
}

/// Every setting of an [`ObstacleMemory`], with its default.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MemoryParams {
    /// Side of a grid cell, metres; positive. Default: 0.05.
    pub cell_m: f32,
    /// Side of the square grid around the robot, metres; positive, and `extent_m / cell_m`
    /// (rounded) must be `2..=1024` cells. Default: 6.0 (3 m each way, the default range).
    pub extent_m: f32,
    /// Points lower than this above the floor are floor, metres; finite. Default: 0.03.
    pub min_height_m: f32,
    /// Points higher than this are ignored (above the robot), metres; above
    /// `min_height_m` and positive. Default: 1.0.
    pub max_height_m: f32,
    /// Points farther than this are ignored (stereo depth too noisy), metres; positive.
    /// Default: 3.0.
    pub max_range_m: f32,
    /// Every `step`-th column of every `step`-th row is projected; at least 1. Default: 2.
    pub step: usize,
    /// Obstacle points one map must put into a cell to make it an obstacle; at least 1.
    /// Default: 3.
    pub min_points: u16,
    /// Near the robot, where a cell covers many pixels of the map, the points needed are at
    /// least this share of the sampled pixels a cell-sized square face covers at the cell's
    /// distance, so that a noisy frame's clustered wrong matches make no cell; in `[0, 1]`
    /// (0: [`min_points`](Self::min_points) everywhere). Default: 0.05 (about 28 points
    /// at 0.3 m for the simulator's camera, `min_points` beyond 1 m).
    pub min_point_share: f32,
    /// Frames in a row on which a cell must get that evidence before it is reported
    /// ([`remembered`](ObstacleMemory::remembered)), so that a single frame's phantom in dim,
    /// noisy light turns nothing: a cell not confirmed yet that a frame does not see again
    /// is forgotten (noise puts its wrong matches somewhere else on every frame). Stereo
    /// and appearance agreeing on one frame confirm it at once. `1..=255`. Default: 2.
    pub confirm_frames: u8,
    /// Seconds a cell is remembered after it was last seen; positive. Default: 4.0.
    pub fade_s: f32,
    /// How many times faster a cell fades while the current map sees through it; at least
    /// 1 (1 turns clearing off). Default: 8.0 (gone in 0.5 s instead of 4 s).
    pub clear_speedup: f32,
    /// How much farther than a cell's far edge a point must be to see through it, metres;
    /// at least 0. Default: 0.15.
    pub clear_margin_m: f32,
    /// Cells outside the field of view, not behind the robot, at most this far ahead and
    /// inside the robot's path ([`MemoryParams::corridor_m`]) count for the outermost
    /// region on their side, metres; at least 0 (0: off). Default: 0.35.
    pub near_zone_m: f32,
    /// Half the width of the robot's path, metres: a near-zone cell farther to the side than
    /// this is beside the body, not in the way (a round robot also turns in place without
    /// touching it); at least 0. Default: 0.13 (a 0.10 m body radius and 3 cm to spare).
    pub corridor_m: f32,
    /// Remembered disparities are clipped to this multiple of the map's maximum disparity,
    /// so a cell at the camera cannot dominate the side comparison with an unbounded value;
    /// at least 1. Default: 1.5.
    pub disparity_clip: f32,
    /// Infer an obstacle where the floor ends: see [module docs](self). Default: true.
    pub floor_boundary: bool,
    /// A pixel is floor when its disparity is within this share (or at least 1 px) of the
    /// floor's disparity on its row; in `(0, 1)`. Default: 0.15.
    pub floor_tolerance: f32,
    /// Dead reckoning of the commanded speeds. Default: [`MotionModel::default`].
    pub motion: MotionModel,
}

impl Default for MemoryParams {
    fn default() -> Self {
        Self {
            cell_m: 0.05,
            extent_m: 6.0,
            min_height_m: 0.03,
            max_height_m: 1.0,
            max_range_m: 3.0,
            step: 2,
            min_points: 3,
            min_point_share: 0.05,
            confirm_frames: 2,
            fade_s: 4.0,
            clear_speedup: 8.0,
            clear_margin_m: 0.15,
            near_zone_m: 0.35,
            corridor_m: 0.13,
            disparity_clip: 1.5,
            floor_boundary: true,
            floor_tolerance: 0.15,
            motion: MotionModel::default(),
        }
    }
}

/// Largest grid side, in cells.
const MAX_SIDE: f32 = 1024.0;

impl MemoryParams {
    /// Checks every setting.
    pub fn validate(&self) -> Result<(), MemoryConfigError> {
        positive("cell_m", self.cell_m)?;
        positive("extent_m", self.extent_m)?;
        let side = (self.extent_m / self.cell_m).round();
        if !(2.0..=MAX_SIDE).contains(&side) {
            return Err(MemoryConfigError::GridSize {
                extent_m: self.extent_m,
                cell_m: self.cell_m,
                side,
            });
        }
        finite("min_height_m", self.min_height_m)?;
        positive("max_height_m", self.max_height_m)?;
        if self.min_height_m >= self.max_height_m {
            return Err(MemoryConfigError::HeightBand {
                min: self.min_height_m,
                max: self.max_height_m,
            });
        }
        positive("max_range_m", self.max_range_m)?;
        if self.step == 0 {
            return Err(MemoryConfigError::Zero { name: "step" });
        }
        if self.min_points == 0 {
            return Err(MemoryConfigError::Zero { name: "min_points" });
        }
        if !(0.0..=1.0).contains(&self.min_point_share) {
            return Err(MemoryConfigError::Value {
                name: "min_point_share",
                value: self.min_point_share,
                expected: "in [0, 1]",
            });
        }
        if self.confirm_frames == 0 {
            return Err(MemoryConfigError::Zero {
                name: "confirm_frames",
            });
        }
        positive("fade_s", self.fade_s)?;
        at_least("clear_speedup", self.clear_speedup, 1.0)?;
        at_least("clear_margin_m", self.clear_margin_m, 0.0)?;
        at_least("near_zone_m", self.near_zone_m, 0.0)?;
        at_least("corridor_m", self.corridor_m, 0.0)?;
        at_least("disparity_clip", self.disparity_clip, 1.0)?;
        if !(self.floor_tolerance > 0.0 && self.floor_tolerance < 1.0) {
            return Err(MemoryConfigError::Value {
                name: "floor_tolerance",
                value: self.floor_tolerance,
                expected: "in (0, 1)",
            });
        }
        self.motion.validate()
    }

    fn side(&self) -> usize {
        (self.extent_m / self.cell_m).round() as usize
    }
}

fn finite(name: &'static str, value: f32) -> Result<(), MemoryConfigError> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(MemoryConfigError::Value {
            name,
            value,
            expected: "finite",
        })
    }
}

fn positive(name: &'static str, value: f32) -> Result<(), MemoryConfigError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(MemoryConfigError::Value {
            name,
            value,
            expected: "positive and finite",
        })
    }
}

fn at_least(name: &'static str, value: f32, min: f32) -> Result<(), MemoryConfigError> {
    if value.is_finite() && value >= min {
        Ok(())
    } else {
        Err(MemoryConfigError::Value {
            name,
            value,
            expected: if min == 0.0 {
                "finite and at least 0"
            } else {
                "finite and at least 1"
            },
        })
    }
}

/// A [`CameraGeometry`] or [`MemoryParams`] that cannot be used, with the offending values.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum MemoryConfigError {
    /// A number outside its range.
    #[error("{name} must be {expected}, got {value}")]
    Value {
        /// Which setting.
        name: &'static str,
        /// The value given.
        value: f32,
        /// What it must be.
        expected: &'static str,
    },
    /// A count that is 0.
    #[error("{name} must be at least 1")]
    Zero {
        /// Which setting.
        name: &'static str,
    },
    /// `min_height_m >= max_height_m`.
    #[error("obstacle height band must satisfy min < max, got {min}..{max}")]
    HeightBand {
        /// Given minimum.
        min: f32,
        /// Given maximum.
        max: f32,
    },
    /// The grid would have fewer than 2 or more than 1024 cells a side.
    #[error("a {extent_m} m grid of {cell_m} m cells has {side} cells a side, 2..=1024 allowed")]
    GridSize {
        /// Given extent.
        extent_m: f32,
        /// Given cell size.
        cell_m: f32,
        /// Cells a side it would have.
        side: f32,
    },
}

/// One remembered obstacle cell, for plotting and debugging.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MemoryCell {
    /// Centre, odometry frame, metres (see [`Pose`]; [`Pose::to_robot`] makes it relative).
    pub x_m: f32,
    /// Centre, odometry frame, metres.
    pub y_m: f32,
    /// Remaining life as a share of [`MemoryParams::fade_s`], in `(0, 1]`.
    pub strength: f32,
    /// Height of the highest point seen in it, metres above the floor.
    pub top_m: f32,
}

#[derive(Debug, Clone, Copy)]
struct Cell {
    /// Seconds left; 0 is empty.
    life: f32,
    /// Seconds left of the last time it was seen free (floor), 0 when not known free.
    free: f32,
    /// The current map's stereo sees floor in it: the floor's appearance cannot make it an
    /// obstacle this frame.
    floor_seen: bool,
    /// Frames (up to 255) on which it got obstacle evidence while alive; it counts for the
    /// decider from the second on (or at once when stereo and appearance agree).
    frames: u8,
    /// The current frame's stereo map put enough obstacle points in it.
    stereo_now: bool,
    /// Highest point seen while alive.
    top: f32,
    /// Points of the current map.
    hits: u16,
    /// Columns of the current stereo map whose floor ends in it.
    columns: u16,
    /// Columns of the current frame whose floor ends in it by appearance.
    looks: u16,
    /// Highest point of the current map.
    frame_top: f32,
    /// The current map sees through it: the next `advance` fades it faster.
    seen_through: bool,
}

impl Cell {
    const EMPTY: Cell = Cell {
        life: 0.0,
        free: 0.0,
        floor_seen: false,
        frames: 0,
        stereo_now: false,
        columns: 0,
        looks: 0,
        top: 0.0,
        hits: 0,
        frame_top: 0.0,
        seen_through: false,
    };
}

/// Remembered obstacle cells on a floor grid, moved by dead reckoning (see the
/// [module docs](self)).
#[derive(Debug, Clone)]
pub struct ObstacleMemory {
    geometry: CameraGeometry,
    params: MemoryParams,
    side: usize,
    /// Odometry-frame cell index of grid cell `[0, 0]`.
    origin: (i32, i32),
    pose: Pose,
    /// `cells[i * side + j]` is odometry cell `(origin.0 + i, origin.1 + j)`.
    cells: Vec<Cell>,
    /// Same size as `cells`: the target of a scroll.
    spare: Vec<Cell>,
    /// Per sampled column, per sampled row: the smallest valid disparity on that row or
    /// below (the farthest point), `INFINITY` when none.
    farthest_below: Vec<f32>,
}

impl ObstacleMemory {
    /// An empty memory at pose zero. Allocates the grid (and nothing later but the first
    /// map's column table).
    pub fn new(geometry: CameraGeometry, params: MemoryParams) -> Result<Self, MemoryConfigError> {
        geometry.validate()?;
        params.validate()?;
        let side = params.side();
        let mut memory = Self {
            geometry,
            params,
            side,
            origin: (0, 0),
            pose: Pose::default(),
            cells: vec![Cell::EMPTY; side * side],
            spare: vec![Cell::EMPTY; side * side],
            farthest_below: Vec::new(),
        };
        memory.origin = memory.wanted_origin();
        Ok(memory)
    }

    /// The camera it projects with.
    pub fn geometry(&self) -> &CameraGeometry {
        &self.geometry
    }

    /// The settings it was built with.
    pub fn params(&self) -> &MemoryParams {
        &self.params
    }

    /// The estimated pose, from the commanded speeds given to [`advance`](Self::advance).
    pub fn pose(&self) -> Pose {
        self.pose
    }

    /// Forgets every cell (the pose is kept).
    pub fn clear(&mut self) {
        self.cells.fill(Cell::EMPTY);
    }

    /// The remembered cells the decider is told about: seen on `confirm_frames` frames in a
    /// row, or by stereo and appearance on one.
    fn confirmed_cells(&self) -> impl Iterator<Item = MemoryCell> + '_ {
        let need = self.params.confirm_frames;
        self.cells_where(move |c| c.frames >= need)
    }

    /// The remembered cells, in no particular order.
    pub fn cells(&self) -> impl Iterator<Item = MemoryCell> + '_ {
        self.cells_where(|_| true)
    }

    fn cells_where<F: Fn(&Cell) -> bool + 'static>(
        &self,
        keep: F,
    ) -> impl Iterator<Item = MemoryCell> + '_ {
        let side = self.side;
        let cell = self.params.cell_m;
        let fade = self.params.fade_s;
        let (ox, oy) = self.origin;
        self.cells
            .iter()
            .enumerate()
            .filter(move |(_, c)| c.life > 0.0 && keep(c))
            .map(move |(k, c)| MemoryCell {
                x_m: ((ox + (k / side) as i32) as f32 + 0.5) * cell,
                y_m: ((oy + (k % side) as i32) as f32 + 0.5) * cell,
                strength: (c.life / fade).min(1.0),
                top_m: c.top,
            })
    }

    /// Adds the evidence of one map: refreshes the cells it puts enough obstacle points in
    /// and marks the cells it sees through (see the [module docs](self)).
    ///
    /// The map's columns and rows must be those the [`CameraGeometry`] describes.
    pub fn observe(&mut self, map: &DisparityView<'_>) {
        self.observe_stereo(map, None);
    }

    /// [`observe`](Self::observe) the map and add the floor detector's view of the same
    /// frame (see [`crate::floor`]; `step` is the detector's column step), both sensors
    /// fused:
    ///
    /// * along every sampled column the floor the appearance saw is free, from the nearest
    ///   row in view out to where it ends, and where it ends there is an obstacle. Like a
    ///   stereo floor end, a column counts half of [`MemoryParams::min_points`], so two
    ///   neighbouring columns make a cell and one stray column does not; a cell whose floor
    ///   this frame's stereo saw is not made an obstacle by appearance (a rug), and a cell
    ///   both sensors call an obstacle is confirmed at once;
    /// * a stereo floor end ([`MemoryParams::floor_boundary`]: the floor's disparities give
    ///   way to invalid pixels) in a column where the appearance sees the floor go on past
    ///   it ([`FloorEnd::Open`], or an end [`APPEARANCE_PAST_M`] farther) is no obstacle: in
    ///   dim light a faint floor grain stops matching a little ahead of the robot, with
    ///   nothing standing there.
    pub fn observe_with_floor(&mut self, map: &DisparityView<'_>, floor: &[FloorEnd], step: usize) {
        self.observe_stereo(map, Some((floor, step)));
        self.observe_floor(floor, step, map.height());
    }

    fn observe_stereo(&mut self, map: &DisparityView<'_>, floor: Option<(&[FloorEnd], usize)>) {
        let g = self.geometry;
        let p = self.params;
        let step = p.step;
        let fb = g.focal_baseline();
        let (w, h) = (map.width(), map.height());
        let data = map.data();
        for c in &mut self.cells {
            c.hits = 0;
            c.columns = 0;
            c.looks = 0;
            c.frame_top = 0.0;
            c.seen_through = false;
            c.floor_seen = false;
            c.stereo_now = false;
        }

        // Obstacle points.
        for y in (0..h).step_by(step) {
            let row = &data[y * w..(y + 1) * w];
            let up = (g.cy - y as f32) / g.focal_px;
            for x in (0..w).step_by(step) {
                let d = row[x];
                if !(is_valid(d) && d > 0.0) {
                    continue;
                }
                let z = fb / d;
                if z > p.max_range_m {
                    continue;
                }
                let height = g.height_m + up * z;
                let lateral = (x as f32 - g.cx) * z / g.focal_px;
                if height < p.min_height_m {
                    // On the floor plane (within its tolerance): free floor, seen in stereo.
                    let fd = g.baseline_m * (y as f32 - g.cy) / g.height_m;
                    if fd > 0.0 && (d - fd).abs() <= (p.floor_tolerance * fd).max(1.0) {
                        let (ox, oy) = self.pose.to_odometry(z, -lateral);
                        if let Some(k) = self.index(ox, oy) {
                            self.cells[k].floor_seen = true;
                        }
                    }
                    continue;
                }
                if height > p.max_height_m {
                    continue;
                }
                let (ox, oy) = self.pose.to_odometry(z, -lateral);
                if let Some(k) = self.index(ox, oy) {
                    let c = &mut self.cells[k];
                    c.hits = c.hits.saturating_add(1);
                    c.frame_top = c.frame_top.max(height);
                }
            }
        }

        if p.floor_boundary {
            self.floor_ends(map, floor);
        }

        // Farthest valid point at or below each sampled row, per sampled column.
        let (ws, hs) = (w.div_ceil(step), h.div_ceil(step));
        self.farthest_below.clear();
        self.farthest_below.resize(ws * hs, f32::INFINITY);
        for ci in 0..ws {
            let x = ci * step;
            let column = &mut self.farthest_below[ci * hs..(ci + 1) * hs];
            let mut far = f32::INFINITY;
            for ri in (0..hs).rev() {
                let d = data[ri * step * w + x];
                if is_valid(d) {
                    far = far.min(d);
                }
                column[ri] = far;
            }
        }

        let view = View {
            g,
            fb,
            width: w,
            step,
            ws,
            hs,
            table: &self.farthest_below,
            pose: self.pose,
            margin: p.clear_margin_m,
            half: 0.5 * p.cell_m,
        };
        let (ox, oy) = self.origin;
        let (side, pose) = (self.side, self.pose);
        let needed = |k: usize| {
            let x = ((ox + (k / side) as i32) as f32 + 0.5) * p.cell_m;
            let y = ((oy + (k % side) as i32) as f32 + 0.5) * p.cell_m;
            needed_points(&g, &p, pose.to_robot(x, y).0)
        };
        for (k, c) in self.cells.iter_mut().enumerate() {
            let obstacle = (c.hits > 0 && c.hits >= needed(k)) || c.columns >= MIN_COLUMNS;
            if c.floor_seen && !obstacle {
                c.free = p.fade_s;
            }
            if obstacle {
                c.top = if c.life > 0.0 {
                    c.top.max(c.frame_top)
                } else {
                    c.frame_top
                };
                c.frames = if c.life > 0.0 {
                    c.frames.saturating_add(1)
                } else {
                    1
                };
                c.life = p.fade_s;
                c.free = 0.0;
                c.stereo_now = true;
            } else if c.life > 0.0 {
                let x = ((ox + (k / self.side) as i32) as f32 + 0.5) * p.cell_m;
                let y = ((oy + (k % self.side) as i32) as f32 + 0.5) * p.cell_m;
                c.seen_through = view.sees_through(x, y, c.top);
            }
        }
    }

    /// Where the floor ends: per sampled column, the highest pixel below the horizon whose
    /// disparity is the floor's on its row. When the pixel above it is invalid and nothing
    /// above it in the column is seen *beyond* it, something stands there: a
    /// textureless wall shows no disparity of its own but hides the floor behind it. Each
    /// such column counts half of [`MemoryParams::min_points`] at that floor distance
    /// (within the range): two neighbouring columns make a cell. Not where the floor's
    /// appearance (`floor`: the detector's ends and column step) sees the floor go on past
    /// the end.
    fn floor_ends(&mut self, map: &DisparityView<'_>, floor: Option<(&[FloorEnd], usize)>) {
        let g = self.geometry;
        let p = self.params;
        let (w, h) = (map.width(), map.height());
        let data = map.data();
        let fb = g.focal_baseline();
        // Rows strictly below the horizon; the floor's disparity on row y is B (y - cy) / h.
        let first = (g.cy.floor() as isize + 1).max(0) as usize;
        if first >= h {
            return;
        }
        let floor_d = |y: usize| g.baseline_m * (y as f32 - g.cy) / g.height_m;
        let tol = |fd: f32| (p.floor_tolerance * fd).max(1.0);
        for x in (0..w).step_by(p.step) {
            // The highest floor pixel, scanning up from the bottom.
            let mut top_floor = None;
            for y in (first..h).rev() {
                let d = data[y * w + x];
                if is_valid(d) && (d - floor_d(y)).abs() <= tol(floor_d(y)) {
                    top_floor = Some(y);
                }
            }
            let Some(yf) = top_floor else { continue };
            // Only where the floor gives way to nothing valid: a surface with disparities of
            // its own is already projected point by point.
            if yf == first || is_valid(data[(yf - 1) * w + x]) {
                continue;
            }
            let fd = floor_d(yf);
            // Anything farther than the floor's end above it (the whole column: a plain
            // floor patch shows the farther room above the horizon) means the view goes on
            // past it: no obstacle there.
            let beyond = (0..yf).any(|y| {
                let d = data[y * w + x];
                is_valid(d) && d < fd - tol(fd)
            });
            if beyond {
                continue;
            }
            let z = fb / fd;
            if z > p.max_range_m {
                continue;
            }
            let seen_past = floor.is_some_and(|(ends, fstep)| {
                let ci = (x + fstep / 2) / fstep.max(1);
                match ends.get(ci) {
                    Some(FloorEnd::Open) => true,
                    Some(FloorEnd::At(za)) => *za > z + APPEARANCE_PAST_M,
                    _ => false,
                }
            });
            if seen_past {
                continue;
            }
            let lateral = (x as f32 - g.cx) * z / g.focal_px;
            let (ox, oy) = self.pose.to_odometry(z, -lateral);
            if let Some(k) = self.index(ox, oy) {
                let c = &mut self.cells[k];
                // A column stands for a whole floor edge: two neighbouring columns make a
                // cell ([`MIN_COLUMNS`]), one stray column does not.
                c.columns = c.columns.saturating_add(1);
                // Its height is unknown; at least the camera's, as it hides the floor.
                c.frame_top = c.frame_top.max(g.height_m);
            }
        }
    }

    /// The floor detector's half of [`observe_with_floor`](Self::observe_with_floor), after
    /// the stereo half: `height` is the image's.
    fn observe_floor(&mut self, ends: &[FloorEnd], step: usize, height: usize) {
        let g = self.geometry;
        let p = self.params;
        let half = 0.5 * p.cell_m;
        let near = self.nearest_floor_m(height);
        for (ci, end) in ends.iter().enumerate() {
            let (reach, wall) = match *end {
                FloorEnd::Unknown => continue,
                FloorEnd::Open => (p.max_range_m, None),
                FloorEnd::At(z) => (z.min(p.max_range_m), (z <= p.max_range_m).then_some(z)),
            };
            let slope = (ci as f32 * step as f32 - g.cx) / g.focal_px;
            // Free up to a cell short of the end: the end's own cell holds the obstacle.
            let mut z = near;
            while z < reach - p.cell_m {
                let (ox, oy) = self.pose.to_odometry(z, -slope * z);
                // Free where nothing is remembered: appearance alone clears no obstacle (a
                // surface that looks like the floor is no proof of floor), only stereo
                // seeing past it does.
                if let Some(k) = self.index(ox, oy)
                    && self.cells[k].columns == 0
                    && self.cells[k].looks == 0
                    && self.cells[k].life <= 0.0
                {
                    self.cells[k].free = p.fade_s;
                }
                z += half;
            }
            if let Some(z) = wall {
                let (ox, oy) = self.pose.to_odometry(z, -slope * z);
                // Stereo floor in the cell overrules the appearance (a rug), unless stereo
                // sees an obstacle there too (the foot of a wall matches the floor plane).
                if let Some(k) = self.index(ox, oy)
                    && (!self.cells[k].floor_seen || self.cells[k].stereo_now)
                {
                    let c = &mut self.cells[k];
                    c.looks = c.looks.saturating_add(1);
                    if c.looks == MIN_COLUMNS || (c.stereo_now && c.looks == 1) {
                        // New appearance evidence this frame (counted once per frame).
                        if c.stereo_now || c.hits > 0 {
                            // Stereo and appearance agree on it: confirmed at once.
                            c.frames = c.frames.max(p.confirm_frames);
                        } else {
                            c.frames = if c.life > 0.0 {
                                c.frames.saturating_add(1)
                            } else {
                                1
                            };
                        }
                        c.top = c.top.max(g.height_m);
                        c.life = p.fade_s;
                        c.free = 0.0;
                        c.seen_through = false;
                    }
                }
            }
        }
    }

    /// The nearest floor a `height`-row image shows, metres ahead: its bottom row's (about
    /// 0.23 m for the simulator's camera); the camera's height if the bottom row is at or
    /// above the horizon.
    pub fn nearest_floor_m(&self, height: usize) -> f32 {
        let g = &self.geometry;
        let below = height as f32 - 1.0 - g.cy;
        if below > 0.0 {
            g.focal_px * g.height_m / below
        } else {
            g.height_m
        }
    }

    /// How far the ground is known free along the robot-relative direction `angle_rad`
    /// (0 ahead, counter-clockwise positive), over the robot's width
    /// ([`MemoryParams::corridor_m`] each side): the distance up to the first cell that is
    /// an obstacle or was never seen free, at most `max_m`. Cells nearer than `from_m` (the
    /// ground below the camera's view, which it drove over or was put down on) count as free
    /// unless they hold an obstacle.
    pub fn free_along(&self, angle_rad: f32, from_m: f32, max_m: f32) -> f32 {
        let p = &self.params;
        let (s, c) = angle_rad.sin_cos();
        let half = 0.5 * p.cell_m;
        let mut d = 0.0f32;
        while d <= max_m {
            for lat in [-p.corridor_m, 0.0, p.corridor_m] {
                let (forward, left) = (d * c - lat * s, d * s + lat * c);
                let (ox, oy) = self.pose.to_odometry(forward, left);
                let Some(k) = self.index(ox, oy) else {
                    return d;
                };
                let cell = &self.cells[k];
                if cell.life > 0.0 || (d >= from_m && cell.free <= 0.0) {
                    return d;
                }
            }
            d += half;
        }
        max_m
    }

    /// The direction (robot-relative, radians, counter-clockwise from ahead) of the most
    /// ground known free, of `n` equally spaced ones, with that free distance
    /// ([`free_along`](Self::free_along)); ties go to the direction nearest ahead.
    pub fn freest(&self, n: usize, from_m: f32, max_m: f32) -> (f32, f32) {
        let mut best = (0.0f32, -1.0f32);
        for i in 0..n.max(1) {
            // 0, +1, -1, +2, -2, ... steps: nearest ahead first.
            let k = (i as i64 + 1) / 2 * if i % 2 == 1 { 1 } else { -1 };
            let a = k as f32 * 2.0 * PI / n.max(1) as f32;
            let free = self.free_along(a, from_m, max_m);
            if free > best.1 {
                best = (wrap_angle(a), free);
            }
        }
        best
    }

    /// Dead reckoning: the robot held `speeds` (the commanded ones) for `dt_s` seconds.
    ///
    /// Updates the pose by [`MotionModel`], scrolls the grid when the robot entered another
    /// cell and spends `dt_s` of every cell's life (`clear_speedup` times that for cells the
    /// last map saw through). A negative or non-finite `dt_s` counts as 0.
    pub fn advance(&mut self, speeds: Speeds, dt_s: f32) {
        let dt = if dt_s.is_finite() && dt_s > 0.0 {
            dt_s
        } else {
            0.0
        };
        self.pose = self.pose.moved(self.params.motion.motion(speeds, dt));
        self.scroll();
        let fast = self.params.clear_speedup;
        let need = self.params.confirm_frames;
        for c in &mut self.cells {
            // Confirmation needs frames in a row: a cell not confirmed yet that this frame did
            // not see again was a phantom (noise puts its wrong matches somewhere else on
            // every frame), and is forgotten.
            if c.life > 0.0 && c.frames < need && !c.stereo_now && c.looks < MIN_COLUMNS {
                c.life = 0.0;
                c.top = 0.0;
                c.frames = 0;
            }
            if c.life > 0.0 {
                c.life -= if c.seen_through { dt * fast } else { dt };
                if c.life <= 0.0 {
                    c.life = 0.0;
                    c.top = 0.0;
                    c.frames = 0;
                }
            }
            c.free = (c.free - dt).max(0.0);
            c.seen_through = false;
        }
    }

    /// Writes the remembered nearness of `out.len()` regions of a map `width` columns wide
    /// with maximum disparity `max_disp`, ready for
    /// [`Decider::decide_with_memory`](crate::Decider::decide_with_memory).
    ///
    /// Region `i` covers the same column stripe as the decider's region `i`. Its value is
    /// the largest disparity (`f*B/Z`, `Z` the depth of the cell's centre) of a remembered
    /// cell ahead whose centre projects into its columns, whether or not the map still
    /// sees it (too close, too low, textureless). Cells outside the field of view, not behind
    /// the robot, at most [`MemoryParams::near_zone_m`] ahead and at most
    /// [`MemoryParams::corridor_m`] to the side (in the robot's path) count for the
    /// outermost region on their side with `f*B/distance`. Values are clipped to
    /// `disparity_clip * max_disp`; `-1.0` means nothing remembered.
    pub fn remembered(&self, width: usize, max_disp: f32, out: &mut [f32]) {
        out.fill(-1.0);
        let n = out.len();
        if n == 0 || width == 0 {
            return;
        }
        let g = &self.geometry;
        let fb = g.focal_baseline();
        let clip = self.params.disparity_clip * max_disp;
        let (near, corridor) = (self.params.near_zone_m, self.params.corridor_m);
        for cell in self.confirmed_cells() {
            let (forward, left) = self.pose.to_robot(cell.x_m, cell.y_m);
            let lateral = -left;
            let u = if forward > 0.0 {
                g.cx + g.focal_px * lateral / forward
            } else {
                f32::NAN
            };
            let (region, d) = if u >= -0.5 && u < width as f32 - 0.5 {
                let column = (u.round().max(0.0) as usize).min(width - 1);
                (region_of(column, n, width), fb / forward)
            } else if (0.0..=near).contains(&forward) && lateral.abs() <= corridor {
                let region = if lateral < 0.0 { 0 } else { n - 1 };
                (region, fb / (forward * forward + left * left).sqrt())
            } else {
                continue;
            };
            let d = d.min(clip);
            if d > out[region] {
                out[region] = d;
            }
        }
    }

    /// [`remembered`](Self::remembered) into a new vector of `regions` values.
    pub fn remembered_vec(&self, regions: usize, width: usize, max_disp: f32) -> Vec<f32> {
        let mut out = vec![-1.0; regions];
        self.remembered(width, max_disp, &mut out);
        out
    }

    /// [`remembered`](Self::remembered) for `map`'s width and maximum disparity.
    pub fn remembered_for(&self, map: &DisparityView<'_>, out: &mut [f32]) {
        self.remembered(map.width(), map.max_disp(), out);
    }

    fn cell_coord(&self, v: f32) -> i32 {
        (v / self.params.cell_m).floor() as i32
    }

    fn index(&self, x: f32, y: f32) -> Option<usize> {
        let i = self.cell_coord(x).checked_sub(self.origin.0)?;
        let j = self.cell_coord(y).checked_sub(self.origin.1)?;
        let side = self.side as i32;
        ((0..side).contains(&i) && (0..side).contains(&j))
            .then(|| i as usize * self.side + j as usize)
    }

    fn wanted_origin(&self) -> (i32, i32) {
        let half = (self.side / 2) as i32;
        (
            self.cell_coord(self.pose.x_m) - half,
            self.cell_coord(self.pose.y_m) - half,
        )
    }

    /// Keeps the grid centred on the robot by whole cells.
    fn scroll(&mut self) {
        let want = self.wanted_origin();
        if want == self.origin {
            return;
        }
        let (di, dj) = (
            i64::from(want.0) - i64::from(self.origin.0),
            i64::from(want.1) - i64::from(self.origin.1),
        );
        let side = self.side as i64;
        for i in 0..side {
            for j in 0..side {
                let (si, sj) = (i + di, j + dj);
                self.spare[(i * side + j) as usize] =
                    if (0..side).contains(&si) && (0..side).contains(&sj) {
                        self.cells[(si * side + sj) as usize]
                    } else {
                        Cell::EMPTY
                    };
            }
        }
        core::mem::swap(&mut self.cells, &mut self.spare);
        self.origin = want;
    }
}

/// Columns whose floor ends in a cell on one frame that make it an obstacle.
const MIN_COLUMNS: u16 = 2;

/// How much farther than a stereo floor end the floor's appearance must see the floor go on
/// to overrule it ([`ObstacleMemory::observe_with_floor`]), metres: two cells.
pub const APPEARANCE_PAST_M: f32 = 0.1;

/// Stereo points one map must put into a cell `forward_m` ahead to make it an obstacle:
/// [`MemoryParams::min_points`], or near the robot, where a cell's face covers many pixels,
/// [`MemoryParams::min_point_share`] of the sampled pixels a cell-sized square face covers
/// there (a noisy frame's stray matches cluster where cells are large on the image).
fn needed_points(g: &CameraGeometry, p: &MemoryParams, forward_m: f32) -> u16 {
    let side_px = g.focal_px * p.cell_m / forward_m.max(1e-3) / p.step as f32;
    let share = p.min_point_share * side_px * side_px;
    (share.min(f32::from(u16::MAX)) as u16).max(p.min_points)
}

/// The region (of `n` equal stripes of `width` columns, as in the decider) holding `column`.
pub(crate) fn region_of(column: usize, n: usize, width: usize) -> usize {
    // Largest i with floor(i * width / n) <= column.
    (((column + 1) * n - 1) / width).min(n - 1)
}

/// What one map can say about free space.
struct View<'a> {
    g: CameraGeometry,
    fb: f32,
    width: usize,
    step: usize,
    ws: usize,
    hs: usize,
    table: &'a [f32],
    pose: Pose,
    margin: f32,
    half: f32,
}

impl View<'_> {
    /// Whether the map sees valid points beyond the cell centred at odometry `(x, y)` with
    /// obstacle top `top`, on more than half of the sampled columns the cell covers.
    fn sees_through(&self, x: f32, y: f32, top: f32) -> bool {
        let g = &self.g;
        let (forward, left) = self.pose.to_robot(x, y);
        if forward <= 0.0 {
            return false;
        }
        let u_centre = g.cx - g.focal_px * left / forward;
        if !(u_centre >= -0.5 && u_centre < self.width as f32 - 0.5) {
            return false; // outside the view: only time fades it
        }
        let (mut u_min, mut u_max, mut far) = (f32::INFINITY, f32::NEG_INFINITY, forward);
        for (dx, dy) in [(-1.0, -1.0), (-1.0, 1.0), (1.0, -1.0), (1.0, 1.0)] {
            let (a, b) = self.pose.to_robot(x + dx * self.half, y + dy * self.half);
            if a <= 1e-3 {
                return false; // straddles the camera
            }
            let u = g.cx - g.focal_px * b / a;
            u_min = u_min.min(u);
            u_max = u_max.max(u);
            far = far.max(a);
        }
        // Rows whose ray passes the cell's depth at or below its top.
        let y0 = g.cy - (top - g.height_m) * g.focal_px / forward;
        let ri = (y0.max(0.0) / self.step as f32).ceil();
        if ri >= self.hs as f32 {
            return false;
        }
        let ri = ri as usize;
        let s = self.step as f32;
        let last = self.ws - 1;
        let c0 = ((u_min.max(0.0) / s).ceil() as usize).min(last);
        let c1 = ((u_max.max(0.0) / s).floor() as usize).min(last);
        let (c0, c1) = if c0 > c1 {
            let c = ((u_centre.max(0.0) / s).round() as usize).min(last);
            (c, c)
        } else {
            (c0, c1)
        };
        let beyond = self.fb / (far + self.margin);
        let through = (c0..=c1)
            .filter(|&ci| self.table[ci * self.hs + ri] < beyond)
            .count();
        2 * through > c1 - c0 + 1
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::regions::columns;

    #[test]
    fn region_of_matches_the_stripes() {
        for width in 1..50 {
            for n in 1..=width.min(7) {
                for i in 0..n {
                    for c in columns(i, n, width) {
                        assert_eq!(region_of(c, n, width), i, "width {width}, n {n}, col {c}");
                    }
                }
            }
        }
    }

    #[test]
    fn pose_round_trips_and_integrates_arcs() {
        let p = Pose {
            x_m: 1.0,
            y_m: -2.0,
            heading_rad: 0.7,
        };
        let (x, y) = p.to_odometry(0.3, -0.4);
        let (f, l) = p.to_robot(x, y);
        assert!((f - 0.3).abs() < 1e-5 && (l + 0.4).abs() < 1e-5);
        // A quarter circle of radius 1 to the left ends at (1, 1) facing +y.
        let q = Pose::default().moved(Motion {
            distance_m: PI / 2.0,
            rotation_rad: PI / 2.0,
        });
        assert!((q.x_m - 1.0).abs() < 1e-5 && (q.y_m - 1.0).abs() < 1e-5);
        assert!((q.heading_rad - PI / 2.0).abs() < 1e-5);
        assert!((wrap_angle(3.0 * PI / 2.0) + PI / 2.0).abs() < 1e-5);
    }

    #[test]
    fn scrolling_keeps_cells_in_place() {
        let g = CameraGeometry {
            focal_px: 80.0,
            cx: 39.5,
            cy: 29.5,
            baseline_m: 0.1,
            height_m: 0.2,
        };
        let mut m = ObstacleMemory::new(g, MemoryParams::default()).unwrap();
        let k = m.index(1.01, 0.26).unwrap();
        m.cells[k].life = 1.0;
        m.pose = Pose {
            x_m: 0.52,
            y_m: -0.33,
            heading_rad: 0.0,
        };
        m.scroll();
        assert_ne!(m.origin, (-60, -60));
        let cells: Vec<_> = m.cells().collect();
        assert_eq!(cells.len(), 1);
        assert!((cells[0].x_m - 1.025).abs() < 1e-5 && (cells[0].y_m - 0.275).abs() < 1e-5);
        assert_eq!(m.index(1.01, 0.26), m.index(cells[0].x_m, cells[0].y_m));
    }
}
