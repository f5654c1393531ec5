//! The loop as a ROS 2 node, over DDS, with no ROS installation: Atostek's `ros2-client`
//! over their RustDDS, pure Rust.
//!
//! This is an adapter crate: it owns the DDS participant, its topics and the thread that
//! publishes, and nothing in it decides anything. [`Ros2Tap`] is a [`pilot::Tap`] that
//! publishes what the loop did, and, given the loop's [`pilot::CommandInput`], a
//! subscription that drives the robot through it as the phone remote does: manual speeds
//! that expire, the guard against close obstacles, one input for every front end.
//!
//! # Topics
//!
//! Names under the namespace ([`Settings::namespace`], default `/stereopilot`); the DDS
//! topic is `rt` followed by the name (`rt/stereopilot/disparity`), the DDS type
//! `<package>::msg::dds_::<Type>_`, as every ROS 2 middleware names them.
//!
//! | topic | type | what |
//! |---|---|---|
//! | `<ns>/disparity` | `sensor_msgs/msg/Image` | the map, `32FC1` (little-endian `f32`), left-image disparities in pixels, **NaN where invalid** ([`stereo::INVALID`] on the loop's side); frame `camera` |
//! | `<ns>/camera_info` | `sensor_msgs/msg/CameraInfo` | the rectified left camera ([`Settings::camera`], or [`Pinhole::guess`] from the map's size), with each map |
//! | `<ns>/cmd_vel` | `geometry_msgs/msg/Twist` | the speeds sent to the motors this frame, as `linear.x` m/s and `angular.z` rad/s ([`RobotModel`]) |
//! | `<ns>/status` | `std_msgs/msg/String` | JSON: health, mode, the decision and its reason, the sent and decided motor levels, the guard, the tap's counters; at most 10 times a second |
//! | `<ns>/cmd_vel_in` (subscribed) | `geometry_msgs/msg/Twist` | drives the robot: switches the command input to manual and gives it the nearest motor levels; they expire after 300 ms like the phone's, and the guard cuts their forward part near obstacles |
//! | `<ns>/mode` (subscribed) | `std_msgs/msg/String` | `auto`, `manual` or `stopped`: hands the robot back to the decider, or stops it |
//!
//! Every message of one frame carries one stamp: the wall clock when the tap started plus
//! the pair's own timestamp.
//!
//! # QoS
//!
//! Publishers are reliable, keep-last 1, volatile: a reliable writer serves both reliable
//! and best-effort readers (`ros2 topic echo`, RViz's sensor-data profile). A frame that
//! cannot be sent within [`PUBLISH_WAIT`] is dropped, never waited for longer. The
//! subscriptions are best effort, keep last 1: the newest command is the only one worth
//! having.
//!
//! # The loop's thread
//!
//! `frame` copies the map and the few numbers of the decision into a buffer the publishing
//! thread handed back (no allocation once running) and hands it over on a queue of
//! [`QUEUE`] frames; when the queue is full the frame is dropped and counted
//! ([`Cost::dropped`]). Serialising and writing a 320x240 map happen on the thread
//! (`ros2-publish`); [`Cost`] keeps both sides' times (`examples/publish_cost.rs` prints
//! them).

#![deny(missing_docs)]

pub mod model;
pub mod msg;
pub mod peer;
mod tap;

pub use model::{Pinhole, RobotModel};
pub use peer::Peer;
pub use tap::{Cost, Ros2Tap, drive};

use std::time::Duration;

/// The namespace when none is given.
pub const DEFAULT_NAMESPACE: &str = "/stereopilot";

/// Frames waiting for the publishing thread; one more is dropped (and counted).
pub const QUEUE: usize = 2;

/// How long a reliable write may wait for room before its message is dropped.
pub const PUBLISH_WAIT: Duration = Duration::from_millis(20);

/// The topics' names under the namespace.
pub mod topic {
    /// The disparity image.
    pub const DISPARITY: &str = "disparity";
    /// The disparity's camera.
    pub const CAMERA_INFO: &str = "camera_info";
    /// The speeds sent.
    pub const CMD_VEL: &str = "cmd_vel";
    /// The status JSON.
    pub const STATUS: &str = "status";
    /// The Twist that drives the robot.
    pub const CMD_VEL_IN: &str = "cmd_vel_in";
    /// The mode (`auto`, `manual`, `stopped`).
    pub const MODE: &str = "mode";
}

/// What the node is and where it publishes.
#[derive(Debug, Clone, PartialEq)]
pub struct Settings {
    /// The DDS domain id, 0..=232 (default 0, as `ROS_DOMAIN_ID`'s default).
    pub domain: u16,
    /// The namespace: `/`, or `/` and names of letters, digits and `_` separated by `/`
    /// (default [`DEFAULT_NAMESPACE`]).
    pub namespace: String,
    /// The robot, for the Twists (default [`RobotModel::default`]).
    pub robot: RobotModel,
    /// The camera of the disparity (default: none, [`Pinhole::guess`] from each map's size).
    pub camera: Option<Pinhole>,
}

impl Default for Settings {
    fn default() -> Self {
        Self {
            domain: 0,
            namespace: DEFAULT_NAMESPACE.into(),
            robot: RobotModel::default(),
            camera: None,
        }
    }
}

/// The largest domain id: DDS's port numbers (7400 + 250 x domain + ...) end at 65535.
pub const MAX_DOMAIN: u16 = 232;

impl Settings {
    /// Refuses a domain out of range, a bad namespace or robot.
    pub fn validate(&self) -> Result<(), Error> {
        if self.domain > MAX_DOMAIN {
            return Err(Error::Domain(self.domain));
        }
        check_namespace(&self.namespace)?;
        self.robot.validate()
    }

    /// The full name of a topic: `<ns>/<name>`.
    pub fn topic(&self, name: &str) -> String {
        format!("{}/{name}", self.namespace.trim_end_matches('/'))
    }
}

fn check_namespace(ns: &str) -> Result<(), Error> {
    let bad = |why: &'static str| Error::Namespace {
        namespace: ns.to_string(),
        why,
    };
    let Some(rest) = ns.strip_prefix('/') else {
        return Err(bad("it must start with /"));
    };
    if rest.is_empty() {
        return Ok(());
    }
    for part in rest.split('/') {
        let mut chars = part.chars();
        match chars.next() {
            None => return Err(bad("empty name between slashes (or a trailing /)")),
            Some(c) if !(c.is_ascii_alphabetic() || c == '_') => {
                return Err(bad("each name must start with a letter or _"));
            }
            Some(_) => {}
        }
        if !chars.all(|c| c.is_ascii_alphanumeric() || c == '_') {
            return Err(bad("names hold letters, digits and _ only"));
        }
        if part.contains("__") {
            return Err(bad("no double underscores"));
        }
    }
    Ok(())
}

/// What can go wrong starting the node.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A domain id DDS cannot use.
    #[error("ROS 2 domain {0}: must be 0..={MAX_DOMAIN}")]
    Domain(u16),
    /// A namespace ROS 2 refuses.
    #[error("ROS 2 namespace {namespace:?}: {why}")]
    Namespace {
        /// The namespace given.
        namespace: String,
        /// What is wrong with it.
        why: &'static str,
    },
    /// A robot model that cannot turn levels into speeds.
    #[error("robot {what} must be positive, got {value}")]
    Robot {
        /// Which number.
        what: &'static str,
        /// Its value.
        value: f64,
    },
    /// The DDS participant, a topic, a writer or a reader could not be made.
    #[error("ROS 2: {what}: {why}")]
    Dds {
        /// What was being made.
        what: String,
        /// The library's error.
        why: String,
    },
    /// The publishing thread could not start.
    #[error("starting the ros2-publish thread: {0}")]
    Thread(std::io::Error),
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn namespaces() {
        for ok in ["/", "/stereopilot", "/robot_1/front", "/_x"] {
            check_namespace(ok).unwrap_or_else(|e| panic!("{ok}: {e}"));
        }
        for bad in [
            "",
            "stereopilot",
            "/a/",
            "//a",
            "/1a",
            "/a-b",
            "/a__b",
            "/a b",
        ] {
            assert!(check_namespace(bad).is_err(), "{bad:?} accepted");
        }
    }

    #[test]
    fn topic_names() {
        let mut s = Settings::default();
        assert_eq!(s.topic(topic::DISPARITY), "/stereopilot/disparity");
        s.namespace = "/".into();
        assert_eq!(s.topic(topic::CMD_VEL), "/cmd_vel");
    }

    #[test]
    fn domain_range() {
        let s = Settings {
            domain: 233,
            ..Settings::default()
        };
        assert!(matches!(s.validate(), Err(Error::Domain(233))));
    }
}
