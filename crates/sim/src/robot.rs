//! The robot: a differential drive (two wheels and a caster) with a round body, and its
//! collisions with the world.

use motor::Command;

use crate::world::{Pose, World};

/// Physical constants of the simulated robot.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobotParams {
    /// Distance between the wheels' contact points, metres (default 0.15).
    pub wheel_base_m: f64,
    /// Wheel speed per unit of nibble speed, m/s (default 0.25 / 7: speed 7 is 0.25 m/s,
    /// speed -8 is -0.2857 m/s; the mapping is linear with no dead band).
    pub speed_per_step: f64,
    /// Radius of the round body, metres (default 0.10; the robot is 0.2 m wide).
    pub body_radius_m: f64,
    /// Physics sub-steps per frame (default 8).
    pub substeps: u32,
    /// A contact ends once the body is this far from every obstacle (default 0.01 m); the
    /// next contact after that counts as a new collision.
    pub contact_release_m: f64,
}

impl Default for RobotParams {
    fn default() -> Self {
        Self {
            wheel_base_m: 0.15,
            speed_per_step: 0.25 / 7.0,
            body_radius_m: 0.10,
            substeps: 8,
            contact_release_m: 0.01,
        }
    }
}

impl RobotParams {
    /// Left and right wheel speeds (m/s) for a command.
    pub fn wheel_speeds(&self, cmd: Command) -> (f64, f64) {
        (
            cmd.left.get() as f64 * self.speed_per_step,
            cmd.right.get() as f64 * self.speed_per_step,
        )
    }

    /// Forward speed (m/s) and turn rate (rad/s, counter-clockwise) for a command.
    pub fn body_velocity(&self, cmd: Command) -> (f64, f64) {
        let (l, r) = self.wheel_speeds(cmd);
        ((l + r) / 2.0, (r - l) / self.wheel_base_m)
    }

    pub(crate) fn validate(&self) -> Result<(), String> {
        let pos = |v: f64| v > 0.0 && v.is_finite();
        if !pos(self.wheel_base_m) {
            return Err(format!(
                "robot wheel_base_m must be positive, got {}",
                self.wheel_base_m
            ));
        }
        if !pos(self.speed_per_step) {
            return Err(format!(
                "robot speed_per_step must be positive, got {}",
                self.speed_per_step
            ));
        }
        if !pos(self.body_radius_m) {
            return Err(format!(
                "robot body_radius_m must be positive, got {}",
                self.body_radius_m
            ));
        }
        if self.substeps == 0 || self.substeps > 1000 {
            return Err(format!(
                "robot substeps must be 1..=1000, got {}",
                self.substeps
            ));
        }
        if !(self.contact_release_m >= 0.0 && self.contact_release_m.is_finite()) {
            return Err(format!(
                "robot contact_release_m must be non-negative, got {}",
                self.contact_release_m
            ));
        }
        Ok(())
    }
}

/// Where the robot goes in `dt` seconds at forward speed `v` and turn rate `w` (exact arc).
pub fn integrate(p: &Pose, v: f64, w: f64, dt: f64) -> Pose {
    let th = p.heading;
    if w.abs() < 1e-9 {
        Pose {
            x: p.x + v * th.cos() * dt,
            y: p.y + v * th.sin() * dt,
            heading: th,
        }
    } else {
        let th2 = th + w * dt;
        Pose {
            x: p.x + v / w * (th2.sin() - th.sin()),
            y: p.y - v / w * (th2.cos() - th.cos()),
            heading: wrap_angle(th2),
        }
    }
}

/// An angle in `(-pi, pi]`.
pub fn wrap_angle(a: f64) -> f64 {
    let t = std::f64::consts::TAU;
    let mut r = a % t;
    if r > std::f64::consts::PI {
        r -= t;
    } else if r <= -std::f64::consts::PI {
        r += t;
    }
    r
}

/// One collision: when contact began, where the robot was, and the touching point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Collision {
    /// Simulated time, seconds.
    pub time_s: f64,
    /// The robot's pose when it stopped.
    pub pose: Pose,
    /// The point of the body's edge nearest the obstacle (world x, y).
    pub point: [f64; 2],
}

/// The robot's state and the run's statistics.
#[derive(Debug, Clone)]
pub(crate) struct Robot {
    pub params: RobotParams,
    pub pose: Pose,
    pub in_contact: bool,
    pub collisions: Vec<Collision>,
    pub distance_m: f64,
    pub min_clearance_m: f64,
}

impl Robot {
    pub fn new(params: RobotParams, pose: Pose, world: &World) -> Self {
        let c = clearance(world, &pose, params.body_radius_m);
        Self {
            params,
            pose,
            in_contact: false,
            collisions: Vec::new(),
            distance_m: 0.0,
            min_clearance_m: c,
        }
    }

    /// Advances `dt` seconds under `cmd`, in sub-steps; a sub-step that would make the body
    /// overlap an obstacle is cut short at contact (found by bisection).
    pub fn advance(&mut self, world: &World, cmd: Command, dt: f64, time_s: f64) {
        let (v, w) = self.params.body_velocity(cmd);
        let n = self.params.substeps;
        let h = dt / n as f64;
        let r = self.params.body_radius_m;
        for k in 0..n {
            let next = integrate(&self.pose, v, w, h);
            let c = clearance(world, &next, r);
            let (pose, blocked) = if c >= 0.0 {
                (next, false)
            } else {
                // Largest fraction of the sub-step that keeps the body clear.
                let (mut lo, mut hi) = (0.0f64, 1.0f64);
                for _ in 0..30 {
                    let mid = 0.5 * (lo + hi);
                    if clearance(world, &integrate(&self.pose, v, w, h * mid), r) >= 0.0 {
                        lo = mid;
                    } else {
                        hi = mid;
                    }
                }
                (integrate(&self.pose, v, w, h * lo), true)
            };
            self.distance_m += (pose.x - self.pose.x).hypot(pose.y - self.pose.y);
            self.pose = pose;
            let c = clearance(world, &pose, r);
            self.min_clearance_m = self.min_clearance_m.min(c.max(0.0));
            if blocked {
                if !self.in_contact {
                    self.collisions.push(Collision {
                        time_s: time_s + h * (k + 1) as f64,
                        pose,
                        point: contact_point(world, &pose, r),
                    });
                }
                self.in_contact = true;
            } else if self.in_contact && c > self.params.contact_release_m {
                self.in_contact = false;
            }
        }
    }
}

/// Distance from the body's edge to the nearest obstacle or bound (negative: overlap).
pub fn clearance(world: &World, pose: &Pose, radius: f64) -> f64 {
    world.distance([pose.x, pose.y]) - radius
}

fn contact_point(world: &World, pose: &Pose, r: f64) -> [f64; 2] {
    let e = 1e-4;
    let p = [pose.x, pose.y];
    let gx = world.distance([p[0] + e, p[1]]) - world.distance([p[0] - e, p[1]]);
    let gy = world.distance([p[0], p[1] + e]) - world.distance([p[0], p[1] - e]);
    let n = gx.hypot(gy);
    if n > 0.0 && n.is_finite() {
        // The distance grows away from the obstacle: the contact is the other way.
        [p[0] - r * gx / n, p[1] - r * gy / n]
    } else {
        p
    }
}
