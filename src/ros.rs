//! `--ros2`: the ROS 2 node's flags and start-up, shared by `run` and `sim`. Without the
//! cargo feature `ros2` the flags stay (so a config file or a script means the same on
//! every build) and `--ros2` is refused.

use anyhow::Result;
use pilot::CommandInput;

/// The ROS 2 flags.
#[derive(Debug, Clone, Default, clap::Args)]
pub struct Ros2Args {
    /// Be a ROS 2 node (DDS, no ROS installation needed): publish the disparity, its
    /// camera_info, the sent speeds as a Twist on cmd_vel and a JSON status; a Twist on
    /// cmd_vel_in drives the robot (manual, 300 ms expiry, the close-obstacle guard), a
    /// string on mode (auto, manual, stopped) hands it back.
    #[arg(long)]
    pub ros2: bool,
    /// No ROS 2 node, where the config file says `enabled = true` in [ros2].
    #[arg(long, conflicts_with = "ros2")]
    pub no_ros2: bool,
    /// The DDS domain id, 0..=232 (as ROS_DOMAIN_ID).
    #[arg(long, value_name = "N", default_value_t = 0, value_parser = clap::value_parser!(u16).range(0..=232))]
    pub ros2_domain: u16,
    /// The node's namespace; the topics are NS/disparity, NS/cmd_vel, ...
    #[arg(long, value_name = "NS", default_value = "/stereopilot")]
    pub ros2_namespace: String,
}

/// What the robot and camera are, for the Twists and the camera_info.
#[cfg_attr(not(feature = "ros2"), allow(dead_code))]
pub struct Robot {
    /// Wheel speed at motor level 7, m/s.
    pub top_speed_mps: f64,
    /// Distance between the wheels, metres.
    pub wheel_base_m: f64,
    /// Focal length (pixels), principal point and baseline (metres), when known.
    pub camera: Option<(f64, f64, f64, f64)>,
}

#[cfg(feature = "ros2")]
mod on {
    use std::sync::{Arc, Mutex};

    use super::*;
    use stereopilot_ros2::{Cost, Pinhole, RobotModel, Ros2Tap, Settings};

    /// A started node.
    pub struct Started(Ros2Tap);

    /// What the node costs, read at the end.
    pub struct Meter(Arc<Mutex<Cost>>);

    impl Ros2Args {
        fn settings(&self, robot: &Robot) -> Settings {
            Settings {
                domain: self.ros2_domain,
                namespace: self.ros2_namespace.clone(),
                robot: RobotModel {
                    top_speed_mps: robot.top_speed_mps,
                    wheel_base_m: robot.wheel_base_m,
                },
                camera: robot.camera.map(|(focal_px, cx, cy, baseline_m)| Pinhole {
                    focal_px,
                    cx,
                    cy,
                    baseline_m,
                }),
            }
        }

        /// Refuses a bad namespace or robot before anything starts.
        pub fn check(&self, robot: &Robot) -> Result<()> {
            if self.ros2 {
                self.settings(robot).validate()?;
            }
            Ok(())
        }

        /// Joins the domain if asked for; Twists drive through `command`.
        pub fn start(
            &self,
            robot: &Robot,
            command: &CommandInput,
            note: &dyn Fn(&str),
        ) -> Result<Option<Started>> {
            if !self.ros2 {
                return Ok(None);
            }
            let s = self.settings(robot);
            let tap = Ros2Tap::start(&s, Some(command.clone()))?;
            note(&format!(
                "ros2: node {}/stereopilot in domain {}: {} (sensor_msgs/Image 32FC1, NaN invalid), {}, {} (Twist), {} (JSON); drive with a Twist on {}",
                s.namespace.trim_end_matches('/'),
                s.domain,
                s.topic("disparity"),
                s.topic("camera_info"),
                s.topic("cmd_vel"),
                s.topic("status"),
                s.topic("cmd_vel_in"),
            ));
            Ok(Some(Started(tap)))
        }
    }

    impl Started {
        pub fn meter(&self) -> Meter {
            Meter(self.0.meter())
        }

        pub fn tap(self) -> Box<dyn pilot::Tap> {
            Box::new(self.0)
        }
    }

    impl Meter {
        /// The closing line on what the node cost.
        pub fn line(&self) -> String {
            let c = *self
                .0
                .lock()
                .unwrap_or_else(std::sync::PoisonError::into_inner);
            format!(
                "ros2: {} frames ({} dropped), {:.3} ms per frame on the loop's thread (slowest {:.3} ms), {:.2} ms publishing each on its own; {} twists in",
                c.frames,
                c.dropped,
                c.loop_ms(),
                c.loop_max_s * 1e3,
                c.publish_ms(),
                c.twists_in
            )
        }
    }
}

#[cfg(not(feature = "ros2"))]
mod on {
    use std::convert::Infallible;

    use super::*;

    const OFF: &str = "this stereopilot was built without ROS 2 (cargo feature ros2)";

    /// Never made: this build has no node.
    pub struct Started(Infallible);

    /// Never made either.
    pub struct Meter(Infallible);

    impl Ros2Args {
        pub fn check(&self, _robot: &Robot) -> Result<()> {
            if self.ros2 {
                anyhow::bail!(OFF);
            }
            Ok(())
        }

        pub fn start(
            &self,
            robot: &Robot,
            _command: &CommandInput,
            _note: &dyn Fn(&str),
        ) -> Result<Option<Started>> {
            self.check(robot)?;
            Ok(None)
        }
    }

    impl Started {
        pub fn meter(&self) -> Meter {
            match self.0 {}
        }

        pub fn tap(self) -> Box<dyn pilot::Tap> {
            match self.0 {}
        }
    }

    impl Meter {
        pub fn line(&self) -> String {
            match self.0 {}
        }
    }
}
