//! The loop in Foxglove: a live view over the Foxglove WebSocket protocol, MCAP
//! recordings, and MCAP replay.
//!
//! This is an adapter crate: it owns the sockets, the files and the SDK's runtime, and
//! nothing in it decides anything. [`FoxgloveTap`] is a [`pilot::Tap`]: it turns each
//! frame's results into messages of Foxglove's well-known schemas and logs them on one
//! [`foxglove::Context`], whose sinks are the WebSocket server (`--foxglove`) and the MCAP
//! writer (`--mcap`). [`McapSource`] is a [`camera::FrameSource`] that plays the left and
//! right images of such a recording back, as `run --replay` plays a folder.
//!
//! # Channels
//!
//! | topic | schema | what |
//! |---|---|---|
//! | `/left`, `/right` | `foxglove.RawImage` (`mono8`) | the pair as the source gave it (raw, not rectified: a replay can use a better calibration) |
//! | `/disparity` | `foxglove.RawImage` (`32FC1`) | the map, left-image disparities in pixels; -1 where invalid |
//! | `/decision` | JSON (`stereopilot.Decision`) | decision, reason, decider and sent speeds, per-region statistics, remembered nearness, timings |
//! | `/motor` | JSON (`stereopilot.Motor`) | the byte sent and its label |
//! | `/status` | JSON (`stereopilot.Status`) | health and the source's counters, at most 10 times a second |
//! | `/tf` | `foxglove.FrameTransform` | sim: `world` to `robot` (true pose) and `world` to `odom` (the start); run with a memory: `odom` to `robot` (dead reckoning) |
//! | `/world` | `foxglove.SceneUpdate` | sim: walls, boxes and cylinders, once a second |
//! | `/memory` | `foxglove.Grid` | the obstacle memory's cells around the robot in `odom`, strength 0..255 |
//!
//! # Time
//!
//! Every message of a frame carries one timestamp, as its MCAP log time and in its header:
//! the wall clock when the tap started plus the pair's own timestamp. The start is kept in
//! the recording's `stereopilot` metadata record ([`TIME_BASE_KEY`]), so a replay gives
//! pairs their recorded timestamps back and paces them as recorded.
//!
//! # What a crash leaves
//!
//! The MCAP file is written under a temporary name ([`partial_path`]) and renamed to the
//! name asked for when the tap finishes (after the summary is written): a file under the
//! asked-for name is always complete; a crash leaves only `NAME.partial`.

#![deny(missing_docs)]

mod replay;
mod scene;
mod tap;

pub use replay::McapSource;
pub use scene::{Solid, scene_of};
pub use tap::{FoxgloveTap, Outputs, TapCost, partial_path};

/// The loopback address and the Foxglove app's usual port: `--foxglove` without a value.
pub const DEFAULT_ADDR: &str = "127.0.0.1:8765";

/// The key of the metadata record `stereopilot` holding the time base (unix nanoseconds
/// of pair timestamp zero, decimal).
pub const TIME_BASE_KEY: &str = "time_base_ns";

/// The metadata record's name.
pub const METADATA_NAME: &str = "stereopilot";

/// Topics of the images a replay reads.
pub const LEFT_TOPIC: &str = "/left";
/// See [`LEFT_TOPIC`].
pub const RIGHT_TOPIC: &str = "/right";

/// What can go wrong starting the outputs.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// `--foxglove` value that is not `ADDR:PORT`.
    #[error("--foxglove {0}: expected ADDR:PORT, e.g. {DEFAULT_ADDR}")]
    BadAddress(String),
    /// The MCAP path is not a new `.mcap` file in an existing folder.
    #[error("--mcap {path}: {why}")]
    BadPath {
        /// The path given.
        path: String,
        /// Why it is refused.
        why: String,
    },
    /// The SDK refused (a port in use, a file that cannot be created).
    #[error("{what}: {source}")]
    Foxglove {
        /// What was being done.
        what: String,
        /// The SDK's error.
        source: foxglove::FoxgloveError,
    },
    /// A file operation failed.
    #[error("{what}: {source}")]
    Io {
        /// What was being done.
        what: String,
        /// The error.
        source: std::io::Error,
    },
}
