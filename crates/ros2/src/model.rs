//! The robot's geometry (wheel speeds to a body velocity and back) and the camera's pinhole
//! model: what turns the loop's signed 4-bit motor levels into m/s and rad/s, and a
//! disparity map's size into a `CameraInfo`.

use avoid::Speeds;

use crate::Error;
use crate::msg::{CameraInfo, Header, RegionOfInterest, Twist, Vector3};

/// A differential drive: motor level `n` (-8..=7) moves its wheel at `n * speed_per_step`
/// m/s, the body moves at the wheels' mean and turns at their difference over the wheel
/// base (counter-clockwise positive, as ROS's `angular.z`). The same model as the obstacle
/// memory's dead reckoning ([`avoid::memory::MotionModel`]) and the simulator's robot
/// (`sim::RobotParams::body_velocity`, whose defaults are these).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobotModel {
    /// Wheel speed at motor level 7, m/s (default 0.25, as `--top-speed`).
    pub top_speed_mps: f64,
    /// Distance between the wheels' contact points, metres (default 0.15, as
    /// `--wheel-base`).
    pub wheel_base_m: f64,
}

impl Default for RobotModel {
    fn default() -> Self {
        Self {
            top_speed_mps: 0.25,
            wheel_base_m: 0.15,
        }
    }
}

impl RobotModel {
    /// Refuses a zero, negative or non-finite speed or wheel base.
    pub fn validate(&self) -> Result<(), Error> {
        for (what, v) in [
            ("top speed", self.top_speed_mps),
            ("wheel base", self.wheel_base_m),
        ] {
            if !(v > 0.0 && v.is_finite()) {
                return Err(Error::Robot { what, value: v });
            }
        }
        Ok(())
    }

    /// m/s of one motor level.
    pub fn speed_per_step(&self) -> f64 {
        self.top_speed_mps / 7.0
    }

    /// The body velocity of `speeds`: `linear.x` m/s, `angular.z` rad/s.
    pub fn twist(&self, speeds: Speeds) -> Twist {
        let k = self.speed_per_step();
        let (l, r) = (f64::from(speeds.left) * k, f64::from(speeds.right) * k);
        Twist {
            linear: Vector3 {
                x: (l + r) / 2.0,
                ..Vector3::default()
            },
            angular: Vector3 {
                z: (r - l) / self.wheel_base_m,
                ..Vector3::default()
            },
        }
    }

    /// The motor levels nearest to `twist` (`linear.x`, `angular.z`; the other components
    /// are ignored), each clamped to -8..=7; a non-finite component counts as 0. A twist
    /// faster than the robot keeps its direction of turn only as far as the clamp allows.
    pub fn speeds(&self, twist: &Twist) -> Speeds {
        let finite = |v: f64| if v.is_finite() { v } else { 0.0 };
        let (v, w) = (finite(twist.linear.x), finite(twist.angular.z));
        let half = w * self.wheel_base_m / 2.0;
        let k = self.speed_per_step();
        let level = |mps: f64| (mps / k).round().clamp(-8.0, 7.0) as i8;
        Speeds {
            left: level(v - half),
            right: level(v + half),
        }
    }
}

/// A pinhole camera for the disparity's `CameraInfo`: the rectified left camera.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pinhole {
    /// Focal length, pixels.
    pub focal_px: f64,
    /// Principal point, pixels.
    pub cx: f64,
    /// Principal point, pixels.
    pub cy: f64,
    /// Distance between the cameras, metres (what turns disparity into depth:
    /// `z = focal_px * baseline_m / d`).
    pub baseline_m: f64,
}

impl Pinhole {
    /// A plausible camera when none is known: a 60-degree horizontal field of view (the
    /// simulator's and a typical webcam's), the centre of the image, a 6 cm baseline.
    pub fn guess(width: usize, height: usize) -> Self {
        Self::from_fov(width, height, 60.0, 0.06)
    }

    /// A camera of `hfov_deg` horizontal field of view, principal point at the image's
    /// centre.
    pub fn from_fov(width: usize, height: usize, hfov_deg: f64, baseline_m: f64) -> Self {
        let focal_px = width as f64 / 2.0 / (hfov_deg.to_radians() / 2.0).tan();
        Self {
            focal_px,
            cx: (width as f64 - 1.0) / 2.0,
            cy: (height as f64 - 1.0) / 2.0,
            baseline_m,
        }
    }

    /// The `CameraInfo` of a `width` x `height` image from this camera.
    pub fn camera_info(&self, width: u32, height: u32, header: Header) -> CameraInfo {
        let (f, cx, cy) = (self.focal_px, self.cx, self.cy);
        CameraInfo {
            header,
            height,
            width,
            distortion_model: "plumb_bob".into(),
            d: vec![0.0; 5],
            k: [f, 0.0, cx, 0.0, f, cy, 0.0, 0.0, 1.0],
            r: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
            p: [f, 0.0, cx, 0.0, 0.0, f, cy, 0.0, 0.0, 0.0, 1.0, 0.0],
            binning_x: 0,
            binning_y: 0,
            roi: RegionOfInterest::default(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn guess_of_320_is_60_degrees() {
        let p = Pinhole::guess(320, 240);
        assert!((p.focal_px - 277.128).abs() < 1e-3, "{}", p.focal_px);
        assert_eq!((p.cx, p.cy), (159.5, 119.5));
    }
}
