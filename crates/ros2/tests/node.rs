//! Two of our own nodes in one process: what the tap publishes arrives whole at a peer, and
//! a peer's Twist drives the command input with its expiry and guard.

mod common;

use std::time::{Duration, Instant};

use avoid::{Reason, Speeds};
use pilot::{CommandInput, Mode, Sent, Tap, Tick};
use stereopilot_ros2::msg::{Twist, Vector3};
use stereopilot_ros2::peer::wait_for;
use stereopilot_ros2::{Peer, RobotModel, Ros2Tap};

/// Discovery and matching take a moment: repeat `send` until `got` has something.
fn until<T>(mut send: impl FnMut(), mut got: impl FnMut() -> Option<T>, what: &str) -> T {
    let end = Instant::now() + Duration::from_secs(20);
    while Instant::now() < end {
        send();
        if let Some(v) = got() {
            return v;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    panic!("nothing on {what} within 20 s");
}

#[test]
fn the_disparity_arrives_as_published_with_nan_where_invalid() {
    let s = common::settings("roundtrip", 41);
    let mut tap = Ros2Tap::start(&s, None).unwrap();
    let peer = Peer::join(&s).unwrap();
    let speeds = Speeds { left: 7, right: 3 };
    let input = common::inputs(37, 23, speeds, Reason::Clear);
    let sent = Sent::auto(&input.outcome);
    let image = until(
        || tap.frame(&input.report(sent)).unwrap(),
        || wait_for(&peer.disparity, Duration::from_millis(1)),
        "disparity",
    );
    assert_eq!((image.width, image.height), (37, 23));
    assert_eq!(image.encoding, "32FC1");
    assert_eq!(image.is_bigendian, 0);
    assert_eq!(image.step, 37 * 4);
    assert_eq!(image.data.len(), 37 * 23 * 4);
    assert_eq!(image.header.frame_id, "camera");
    let got: Vec<f32> = image
        .data
        .chunks_exact(4)
        .map(|b| f32::from_le_bytes(b.try_into().unwrap()))
        .collect();
    for (i, (&want, &have)) in input.map.as_slice().iter().zip(&got).enumerate() {
        if stereo::is_valid(want) {
            assert_eq!(want.to_bits(), have.to_bits(), "pixel {i}");
        } else {
            assert!(have.is_nan(), "pixel {i}: invalid must be NaN, got {have}");
        }
    }
    let info = until(
        || tap.frame(&input.report(sent)).unwrap(),
        || wait_for(&peer.camera_info, Duration::from_millis(1)),
        "camera_info",
    );
    assert_eq!((info.width, info.height), (37, 23));
    assert_eq!(info.k[8], 1.0);
    assert!(info.k[0] > 0.0 && info.k[0] == info.k[4]);
    let twist = until(
        || tap.frame(&input.report(sent)).unwrap(),
        || wait_for(&peer.cmd_vel, Duration::from_millis(1)),
        "cmd_vel",
    );
    assert_eq!(twist, RobotModel::default().twist(speeds));
    let mut now = Duration::ZERO;
    let status = until(
        || {
            now += Duration::from_millis(200);
            tap.tick(&Tick {
                now,
                health: pilot::Health::Running,
                source: Default::default(),
            })
            .unwrap()
        },
        || wait_for(&peer.status, Duration::from_millis(1)),
        "status",
    );
    let v: serde_json::Value = serde_json::from_str(&status.data).unwrap();
    assert_eq!(v["mode"], "auto");
    assert_eq!(v["health"], "running");
    assert_eq!(
        (v["left"].as_i64(), v["right"].as_i64()),
        (Some(7), Some(3))
    );
    tap.finish().unwrap();
    let c = *tap.meter().lock().unwrap();
    assert!(c.frames >= 3 && c.published >= 1, "{c:?}");
}

fn twist(v: f64, w: f64) -> Twist {
    Twist {
        linear: Vector3 {
            x: v,
            ..Default::default()
        },
        angular: Vector3 {
            z: w,
            ..Default::default()
        },
    }
}

#[test]
fn a_twist_drives_through_the_command_input_with_expiry_and_guard() {
    let s = common::settings("cmdin", 42);
    // A long expiry, so that a loaded machine's delays cannot expire what the test reads
    // as fresh; expiry itself is checked by resolving later than it.
    let command = CommandInput::new(Duration::from_secs(5));
    let mut tap = Ros2Tap::start(&s, Some(command.clone())).unwrap();
    let peer = Peer::join(&s).unwrap();
    let robot = RobotModel::default();
    let forward = twist(0.25, 0.0);
    until(
        || {
            peer.send_twist(forward);
        },
        || (command.mode() == Mode::Manual).then_some(()),
        "cmd_vel_in",
    );
    let clear = common::inputs(8, 6, Speeds { left: 5, right: 5 }, Reason::Clear);
    let now = Instant::now();
    let sent = command.resolve(&clear.outcome, now);
    assert_eq!(sent.speeds, robot.speeds(&forward));
    assert_eq!(sent.speeds, Speeds { left: 7, right: 7 });
    assert_eq!(sent.mode, Mode::Manual);
    assert!(!sent.expired);
    // Silence: the speeds expire, the robot stops.
    let later = command.resolve(&clear.outcome, now + Duration::from_secs(6));
    assert_eq!(later.speeds, Speeds::STOP);
    assert!(later.expired);
    // Close obstacle: the guard takes the forward part away.
    let close = common::inputs(8, 6, Speeds { left: -3, right: 3 }, Reason::Avoiding);
    let guarded = command.resolve(&close.outcome, now);
    assert!(guarded.guard.on && guarded.guard.cut, "{guarded:?}");
    assert_eq!(guarded.speeds, Speeds::STOP);
    // The tap's status says who drives.
    let mut t = Duration::ZERO;
    let status = until(
        || {
            tap.frame(&close.report(guarded)).unwrap();
            t += Duration::from_millis(200);
            tap.tick(&Tick {
                now: t,
                health: pilot::Health::Running,
                source: Default::default(),
            })
            .unwrap();
        },
        || wait_for(&peer.status, Duration::from_millis(1)),
        "status",
    );
    let v: serde_json::Value = serde_json::from_str(&status.data).unwrap();
    assert_eq!(v["mode"], "manual");
    assert_eq!(v["guard_cut"], true);
    assert!(v["twists_in"].as_u64().unwrap() >= 1);
    // A turn in place is not cut.
    let turn = twist(0.0, 2.0);
    until(
        || {
            peer.send_twist(turn);
        },
        || {
            let s = command.resolve(&close.outcome, Instant::now());
            (s.speeds != Speeds::STOP).then_some(s)
        },
        "cmd_vel_in (turn)",
    );
    let s = command.resolve(&close.outcome, Instant::now());
    assert_eq!(s.speeds, robot.speeds(&turn));
    assert!(s.speeds.left < 0 && s.speeds.right > 0);
    assert!(!s.guard.cut);
    // The mode topic hands the robot back to the decider.
    until(
        || {
            peer.send_mode("auto");
        },
        || (command.mode() == Mode::Auto).then_some(()),
        "mode",
    );
    tap.finish().unwrap();
}

#[test]
fn a_bad_namespace_or_domain_is_refused_before_joining() {
    let mut s = common::settings("bad", 43);
    s.namespace = "no-slash".into();
    assert!(matches!(
        Ros2Tap::start(&s, None),
        Err(stereopilot_ros2::Error::Namespace { .. })
    ));
    s.namespace = "/ok".into();
    s.domain = 300;
    assert!(matches!(
        Ros2Tap::start(&s, None),
        Err(stereopilot_ros2::Error::Domain(300))
    ));
}
