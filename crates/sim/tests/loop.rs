mod common;

use std::time::Duration;

use camera::FrameSource;
use common::*;
use motor::MotorSink;
use sim::{SimConfig, Simulation};

type Images = Vec<(Vec<u8>, Vec<u8>)>;

fn run_bytes(seed: u64) -> (Images, sim::Summary) {
    let world = sim::worlds::load("office").unwrap().unwrap();
    let mut s = Simulation::new(
        &world,
        SimConfig {
            seconds: 2.0,
            seed,
            ..SimConfig::default()
        },
    )
    .unwrap();
    let mut frames = Vec::new();
    let mut k = 0;
    while let Some(f) = s.step() {
        s.apply_byte(if k % 10 < 6 { byte(5, 6) } else { byte(-4, 4) });
        frames.push((f.left.into_data(), f.right.into_data()));
        k += 1;
    }
    (frames, s.summary())
}

#[test]
fn same_seed_same_run_different_seed_different_noise() {
    let (fa, sa) = run_bytes(42);
    let (fb, sb) = run_bytes(42);
    assert_eq!(fa, fb);
    assert_eq!(sa, sb);
    let (fc, sc) = run_bytes(43);
    assert_eq!(sa, sc, "the seed only changes the sensor noise");
    assert_ne!(fa[0], fc[0]);
    assert_eq!(fa.len(), 30);
    assert!(sa.distance_m > 0.1);
}

#[test]
fn source_and_sink_drive_the_simulation() {
    let world = sim::worlds::load("corridor").unwrap().unwrap();
    let s = Simulation::new(
        &world,
        SimConfig {
            seconds: 1.0,
            ..SimConfig::default()
        },
    )
    .unwrap();
    let (mut source, mut motor, handle) = sim::connect(s);
    fn is_send<T: Send>(_: &T) {}
    is_send(&motor);
    is_send(&source);
    let info = source.info();
    assert_eq!(
        (info.width, info.height, info.nominal_fps),
        (320, 240, Some(15.0))
    );
    assert!(handle.truth().is_none());
    let first = source
        .next_pair(Duration::from_millis(100))
        .unwrap()
        .unwrap();
    assert_eq!(first.timestamp(), Duration::ZERO);
    assert_eq!(handle.summary().path[0], world.start);
    let truth = handle.truth().unwrap();
    assert_eq!((truth.width, truth.height), (320, 240));
    // The corridor's far end is about 7 m ahead: small disparity at the centre.
    let d = truth.get(160, 100).unwrap();
    assert!(d > 1.0 && d < 4.0, "{d}");
    motor.send(byte(7, 7)).unwrap();
    motor.send(byte(7, 7)).unwrap(); // a keepalive resend changes nothing
    let mut n = 1;
    let mut last = first.timestamp();
    while let Some(p) = source.next_pair(Duration::ZERO).unwrap() {
        assert!(p.timestamp() > last);
        last = p.timestamp();
        n += 1;
    }
    assert_eq!(n, 15);
    assert!(source.next_pair(Duration::ZERO).unwrap().is_none());
    let sum = handle.summary();
    assert_eq!(sum.frames, 15);
    assert!(
        (sum.distance_m - 14.0 / 15.0 * 0.25).abs() < 1e-9,
        "{}",
        sum.distance_m
    );
    assert_eq!(last, Duration::from_secs_f64(14.0 / 15.0));
}
