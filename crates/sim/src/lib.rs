//! A closed-loop simulator for stereopilot: a world of vertical prisms on a floor, a
//! rendered stereo camera pair on a two-wheeled robot that turns in place, and the
//! project's [`camera::FrameSource`] / [`motor::MotorSink`] traits in front of it.
//!
//! * [`World::parse`] reads a TOML world (see `WORLDS.md`); [`worlds`] has bundled ones.
//!   A world is bounded ([`World::MAX_OBJECTS`], [`World::MAX_COORDINATE_M`]) and carries a
//!   grid over its footprints, so that rays and distance queries look only at what is
//!   near them.
//! * [`Renderer`] casts rays column by column into two rectified pinhole views and the
//!   left view's true disparity.
//! * [`Simulation`] steps the robot ([`RobotParams`]) and renders a frame per step,
//!   counting collisions; [`connect`] splits it into [`SimSource`], [`SimMotor`] and
//!   [`SimHandle`]. [`Simulation::memory_estimate`] says what a run will allocate before
//!   anything is.
//! * [`plot::render`] draws runs on a top-down map.
//!
//! The crate is pure: no file I/O, no threads, no printing. Everything is deterministic
//! for a given seed.

mod grid;
pub mod plot;
pub mod render;
pub mod rng;
pub mod robot;
pub mod sim;
pub mod source;
pub mod texture;
pub mod world;
pub mod worlds;

pub use render::{CameraRig, Rendered, Renderer};
pub use robot::{Collision, RobotParams};
pub use sim::{GroundTruth, SimConfig, SimError, SimFrame, Simulation, Summary};
pub use source::{SimHandle, SimMotor, SimSource, connect};
pub use texture::{Orientation, Texture};
pub use world::{
    Bounds, BoxObject, CameraSettings, Cylinder, Light, Obstacle, Pose, Shape, Wall, World,
    WorldError,
};
