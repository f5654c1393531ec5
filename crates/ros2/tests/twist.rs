//! The Twist conversion against the robot model: the simulator's robot moves at the body
//! velocity the Twist says, for every pair of motor levels, and a Twist gives back the
//! levels it came from.

use avoid::Speeds;
use motor::Command;
use stereopilot_ros2::RobotModel;
use stereopilot_ros2::msg::{Twist, Vector3};

fn all() -> impl Iterator<Item = Speeds> {
    (-8..=7i8).flat_map(|l| (-8..=7i8).map(move |r| Speeds { left: l, right: r }))
}

#[test]
fn cmd_vel_is_the_simulated_robots_body_velocity() {
    let sim = sim::RobotParams::default();
    let model = RobotModel::default();
    for s in all() {
        let t = model.twist(s);
        let cmd = Command::new(s.left.into(), s.right.into()).unwrap();
        let (v, w) = sim.body_velocity(cmd);
        assert!(
            (t.linear.x - v).abs() < 1e-12,
            "{s:?}: {} vs {v}",
            t.linear.x
        );
        assert!(
            (t.angular.z - w).abs() < 1e-12,
            "{s:?}: {} vs {w}",
            t.angular.z
        );
        assert_eq!((t.linear.y, t.linear.z), (0.0, 0.0));
        assert_eq!((t.angular.x, t.angular.y), (0.0, 0.0));
    }
}

#[test]
fn units_are_metres_and_radians_per_second() {
    let m = RobotModel::default();
    let full = m.twist(Speeds { left: 7, right: 7 });
    assert!((full.linear.x - 0.25).abs() < 1e-12);
    assert_eq!(full.angular.z, 0.0);
    // Turning in place left at level 7: each wheel 0.25 m/s, 0.5 m/s apart over 0.15 m.
    let spin = m.twist(Speeds { left: -7, right: 7 });
    assert_eq!(spin.linear.x, 0.0);
    assert!((spin.angular.z - 0.5 / 0.15).abs() < 1e-12);
    let other = RobotModel {
        top_speed_mps: 0.7,
        wheel_base_m: 0.3,
    };
    let t = other.twist(Speeds { left: 0, right: 7 });
    assert!((t.linear.x - 0.35).abs() < 1e-12);
    assert!((t.angular.z - 0.7 / 0.3).abs() < 1e-12);
}

#[test]
fn a_twist_gives_back_its_levels_and_clamps_the_rest() {
    let m = RobotModel::default();
    for s in all() {
        assert_eq!(m.speeds(&m.twist(s)), s);
    }
    let fast = Twist {
        linear: Vector3 {
            x: 10.0,
            ..Default::default()
        },
        angular: Vector3::default(),
    };
    assert_eq!(m.speeds(&fast), Speeds { left: 7, right: 7 });
    let back = Twist {
        linear: Vector3 {
            x: -10.0,
            ..Default::default()
        },
        ..Default::default()
    };
    assert_eq!(
        m.speeds(&back),
        Speeds {
            left: -8,
            right: -8
        }
    );
    let nan = Twist {
        linear: Vector3 {
            x: f64::NAN,
            ..Default::default()
        },
        angular: Vector3 {
            z: f64::INFINITY,
            ..Default::default()
        },
    };
    assert_eq!(m.speeds(&nan), Speeds::STOP);
}
