//! The closed loop: a world, a robot carrying the camera pair, a command, a clock.

use std::time::Duration;

use camera::GrayFrame;
use motor::{Command, NibbleOrder};

use crate::render::{CameraRig, Renderer};
use crate::rng::mix64;
use crate::robot::{Collision, Robot, RobotParams};
use crate::world::{Pose, World};

/// How a simulation runs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimConfig {
    /// Frames per simulated second (default 15).
    pub fps: f64,
    /// Simulated seconds (default 60): `round(seconds * fps)` frames.
    pub seconds: f64,
    /// Seeds the sensor noise (default 0).
    pub seed: u64,
    /// The camera pair.
    pub camera: CameraRig,
    /// The robot.
    pub robot: RobotParams,
    /// How motor bytes are read.
    pub order: NibbleOrder,
}

impl Default for SimConfig {
    fn default() -> Self {
        Self {
            fps: 15.0,
            seconds: 60.0,
            seed: 0,
            camera: CameraRig::default(),
            robot: RobotParams::default(),
            order: NibbleOrder::default(),
        }
    }
}

/// Why a simulation cannot start.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum SimError {
    /// A configuration value is out of range.
    #[error("invalid simulation setting: {0}")]
    Config(String),
    /// The robot's body overlaps an obstacle (or leaves the bounds) at the start pose.
    #[error(
        "{world}: the robot (radius {radius} m) at the start {pose} overlaps an obstacle (clearance {clearance:.3} m)"
    )]
    StartBlocked {
        /// World name.
        world: String,
        /// The start pose.
        pose: Pose,
        /// Body radius.
        radius: f64,
        /// Clearance there (negative).
        clearance: f64,
    },
    /// An allocation failed (see [`Simulation::memory_estimate`] to refuse a plan first).
    #[error("cannot allocate {bytes} bytes for the {what}")]
    OutOfMemory {
        /// What the memory was for.
        what: &'static str,
        /// How much was asked for.
        bytes: u64,
    },
}

/// The left view's true disparity, pixels, row-major; `0.0` for the background.
#[derive(Debug, Clone, PartialEq)]
pub struct GroundTruth {
    /// Width, pixels.
    pub width: usize,
    /// Height, pixels.
    pub height: usize,
    /// `f * B / Z` per left pixel centre; `0.0` where the ray meets nothing.
    pub data: Vec<f32>,
}

impl GroundTruth {
    /// The disparity at `(x, y)`, or `None` outside.
    pub fn get(&self, x: usize, y: usize) -> Option<f32> {
        (x < self.width && y < self.height).then(|| self.data[y * self.width + x])
    }
}

/// One simulated frame.
#[derive(Debug, Clone)]
pub struct SimFrame {
    /// 0 for the first frame.
    pub index: u64,
    /// Simulated time of the frame, `index / fps`.
    pub time: Duration,
    /// The robot's pose when the frame was taken.
    pub pose: Pose,
    /// The command in force during the interval that led to this frame.
    pub command: Command,
    /// Left image.
    pub left: GrayFrame,
    /// Right image.
    pub right: GrayFrame,
    /// The left image's true disparity.
    pub truth: GroundTruth,
}

/// What a run did.
#[derive(Debug, Clone, PartialEq)]
pub struct Summary {
    /// World name.
    pub world: String,
    /// Simulated seconds so far (time of the last frame).
    pub seconds: f64,
    /// Frames rendered.
    pub frames: u64,
    /// Collision events (a new one each time contact begins).
    pub collisions: usize,
    /// Each collision.
    pub collision_points: Vec<Collision>,
    /// Path length of the body centre, metres.
    pub distance_m: f64,
    /// Smallest distance from the body's edge to an obstacle over the run, metres.
    pub min_clearance_m: f64,
    /// The pose at every frame.
    pub path: Vec<Pose>,
}

/// A deterministic closed-loop simulation: the same world, config and byte sequence
/// (relative to the frames) give the same frames and summary.
#[derive(Debug, Clone)]
pub struct Simulation {
    world: World,
    config: SimConfig,
    renderer: Renderer,
    robot: Robot,
    command: Command,
    index: u64,
    total: u64,
    path: Vec<Pose>,
    pub(crate) last_truth: Option<GroundTruth>,
}

/// Checks `config`; returns the frame count, `round(seconds * fps)` (at least 1).
fn validate(config: &SimConfig) -> Result<u64, SimError> {
    if !(config.fps > 0.0 && config.fps.is_finite() && config.fps <= 1000.0) {
        return Err(SimError::Config(format!(
            "fps must be in (0, 1000], got {}",
            config.fps
        )));
    }
    if !(config.seconds > 0.0 && config.seconds.is_finite() && config.seconds <= 86_400.0) {
        return Err(SimError::Config(format!(
            "seconds must be in (0, 86400], got {}",
            config.seconds
        )));
    }
    config.camera.validate().map_err(SimError::Config)?;
    config.robot.validate().map_err(SimError::Config)?;
    Ok(((config.seconds * config.fps).round() as u64).max(1))
}

/// The most collisions a run of `frames` frames can count. Each needs a blocked physics
/// sub-step; and after the first, the body must have got `contact_release_m` clear of
/// everything and come back, `2 * contact_release_m` of travel at no more than the fastest
/// wheel speed (nibble -8).
fn max_collisions(config: &SimConfig, frames: u64) -> u64 {
    let r = &config.robot;
    let substeps = frames.saturating_mul(r.substeps as u64);
    if r.contact_release_m > 0.0 {
        let travel = (frames - 1) as f64 / config.fps * 8.0 * r.speed_per_step;
        let by_travel = 1.0 + (travel / (2.0 * r.contact_release_m)).floor();
        substeps.min(by_travel as u64)
    } else {
        substeps
    }
}

impl Simulation {
    /// Heap bytes, at most, that [`Simulation::new`] for `world` and `config` and then a
    /// whole run take (not counting `world` itself, nor allocator overhead), after
    /// checking `config` as `new` does: the simulation's copy of the world and its obstacle
    /// grid, the renderer's objects, grid copy and buffers, the shared texture table, two
    /// frames (the one being rendered, and the one before it, whose truth a
    /// [`crate::SimSource`] keeps), the path of `round(seconds * fps)` poses and the most
    /// collisions the run can count, with one [`Simulation::summary`]'s copy of both.
    ///
    /// It takes time linear in the object count and allocates nothing, so a caller can
    /// refuse a plan over a memory budget before building anything.
    pub fn memory_estimate(world: &World, config: &SimConfig) -> Result<u64, SimError> {
        use std::mem::size_of;
        let frames = validate(config)?;
        let rig = &config.camera;
        let pixels = (rig.width * rig.height) as u64;
        let frame = pixels * (2 * size_of::<u8>() + size_of::<f32>()) as u64;
        // A vector grown by pushing holds at most twice its length (and at least 4).
        let collisions = max_collisions(config, frames)
            .saturating_mul(3)
            .saturating_add(4);
        let bytes = size_of::<Simulation>() as u64
            + world.heap_bytes()
            + Renderer::heap_bytes(world, rig)
            + crate::texture::TABLE_BYTES
            + 2 * frame;
        Ok(bytes
            .saturating_add(frames.saturating_mul(2 * size_of::<Pose>() as u64))
            .saturating_add(collisions.saturating_mul(size_of::<Collision>() as u64)))
    }

    /// Checks the configuration and the start pose. The allocations whose size comes from
    /// `config` or the object count (the path, the renderer's objects and buffers) fail
    /// with [`SimError::OutOfMemory`] rather than abort; the simulation's copy of `world` is
    /// no larger than `world`.
    pub fn new(world: &World, config: SimConfig) -> Result<Self, SimError> {
        let total = validate(&config)?;
        let robot = Robot::new(config.robot, world.start, world);
        if robot.min_clearance_m < 0.0 {
            return Err(SimError::StartBlocked {
                world: world.name.clone(),
                pose: world.start,
                radius: config.robot.body_radius_m,
                clearance: robot.min_clearance_m,
            });
        }
        let mut path = Vec::new();
        path.try_reserve_exact(total as usize)
            .map_err(|_| SimError::OutOfMemory {
                what: "path",
                bytes: total.saturating_mul(std::mem::size_of::<Pose>() as u64),
            })?;
        Ok(Self {
            renderer: Renderer::new(world, config.camera)?,
            world: world.clone(),
            config,
            robot,
            command: Command::STOP,
            index: 0,
            total,
            path,
            last_truth: None,
        })
    }

    /// The camera pair.
    pub fn rig(&self) -> &CameraRig {
        &self.config.camera
    }

    /// The configuration.
    pub fn config(&self) -> &SimConfig {
        &self.config
    }

    /// The world.
    pub fn world(&self) -> &World {
        &self.world
    }

    /// The robot's pose now.
    pub fn pose(&self) -> Pose {
        self.robot.pose
    }

    /// The command now in force.
    pub fn command(&self) -> Command {
        self.command
    }

    /// Frames the run will have, `round(seconds * fps)`.
    pub fn total_frames(&self) -> u64 {
        self.total
    }

    /// Sets the command (decoded with the configured nibble order) until the next byte.
    pub fn apply_byte(&mut self, byte: u8) {
        self.command = Command::decode(byte, self.config.order);
    }

    /// The next frame: the first is taken at the start pose with no motion; each later one
    /// after `1 / fps` seconds of motion under the current command. `None` once
    /// `total_frames` have been delivered (the robot does not move after that).
    pub fn step(&mut self) -> Option<SimFrame> {
        if self.index >= self.total {
            return None;
        }
        let command = self.command;
        if self.index > 0 {
            let dt = 1.0 / self.config.fps;
            let t = (self.index - 1) as f64 * dt;
            self.robot.advance(&self.world, command, dt, t);
        }
        let pose = self.robot.pose;
        let r = self.renderer.render(
            &pose,
            mix64(self.config.seed ^ mix64(self.index.wrapping_add(1))),
        );
        let (w, h) = (r.width, r.height);
        let frame = SimFrame {
            index: self.index,
            time: Duration::from_secs_f64(self.index as f64 / self.config.fps),
            pose,
            command,
            left: GrayFrame::new(w, h, r.left).expect("renderer makes whole frames"),
            right: GrayFrame::new(w, h, r.right).expect("renderer makes whole frames"),
            truth: GroundTruth {
                width: w,
                height: h,
                data: r.disparity,
            },
        };
        self.path.push(pose);
        self.index += 1;
        Some(frame)
    }

    /// The true disparity of the last frame a [`crate::SimSource`] delivered.
    pub fn last_truth(&self) -> Option<&GroundTruth> {
        self.last_truth.as_ref()
    }

    /// What the run did so far.
    pub fn summary(&self) -> Summary {
        Summary {
            world: self.world.name.clone(),
            seconds: self.index.saturating_sub(1) as f64 / self.config.fps,
            frames: self.index,
            collisions: self.robot.collisions.len(),
            collision_points: self.robot.collisions.clone(),
            distance_m: self.robot.distance_m,
            min_clearance_m: self.robot.min_clearance_m,
            path: self.path.clone(),
        }
    }
}
