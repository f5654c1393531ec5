mod common;

use common::*;
use motor::{Command, NibbleOrder};
use sim::{RobotParams, SimConfig, Simulation};

fn run(sim: &mut Simulation, frames: usize) {
    for _ in 0..frames {
        sim.step().unwrap();
    }
}

#[test]
fn nibble_speeds_map_linearly() {
    let p = RobotParams::default();
    let (l, r) = p.wheel_speeds(Command::new(7, -8).unwrap());
    assert!((l - 0.25).abs() < 1e-12);
    assert!((r + 0.25 * 8.0 / 7.0).abs() < 1e-12);
    let (v, w) = p.body_velocity(Command::new(-7, 7).unwrap());
    assert_eq!(v, 0.0);
    assert!((w - 0.5 / 0.15).abs() < 1e-12);
}

#[test]
fn straight_line_speed_and_distance() {
    let world = empty_world("");
    let mut s = sim(&world, 10.0);
    run(&mut s, 1); // the first frame comes before any motion
    assert_eq!(s.pose(), world.start);
    s.apply_byte(byte(7, 7));
    run(&mut s, 30); // 2 s
    let p = s.pose();
    assert!((p.x - 0.5).abs() < 1e-9, "{p:?}");
    assert!(p.y.abs() < 1e-9 && p.heading.abs() < 1e-12);
    let sum = s.summary();
    assert!((sum.distance_m - 0.5).abs() < 1e-9);
    assert_eq!(sum.frames, 31);
    assert!((sum.seconds - 2.0).abs() < 1e-12);
    assert_eq!(sum.collisions, 0);
    // Half speed backwards for 1.5 s.
    s.apply_byte(byte(-4, -4));
    run(&mut s, 15);
    let v = 4.0 * 0.25 / 7.0;
    assert!((s.pose().x - (0.5 - 1.0 * v)).abs() < 1e-9);
    assert!((s.summary().distance_m - (0.5 + v)).abs() < 1e-9);
}

#[test]
fn turns_in_place_at_the_expected_rate() {
    let world = empty_world("");
    let mut s = sim(&world, 10.0);
    run(&mut s, 1);
    s.apply_byte(byte(-3, 3));
    run(&mut s, 3); // 0.2 s
    let rate = 2.0 * 3.0 * 0.25 / 7.0 / 0.15;
    let p = s.pose();
    assert!((p.heading - rate * 0.2).abs() < 1e-9, "{p:?}");
    assert!(p.x.abs() < 1e-12 && p.y.abs() < 1e-12);
    assert!(s.summary().distance_m < 1e-12);
    // Right wheel faster: an arc to the left (counter-clockwise), y grows.
    s.apply_byte(byte(3, 6));
    run(&mut s, 5);
    assert!(s.pose().heading > rate * 0.2);
}

#[test]
fn nibble_order_is_respected() {
    let world = empty_world("");
    let byte_rl = Command::new(2, 6).unwrap().encode(NibbleOrder::RightLeft);
    let mut a = Simulation::new(
        &world,
        SimConfig {
            order: NibbleOrder::RightLeft,
            ..SimConfig::default()
        },
    )
    .unwrap();
    let mut b = sim(&world, 60.0);
    a.apply_byte(byte_rl);
    b.apply_byte(byte(2, 6));
    assert_eq!(a.command(), Command::new(2, 6).unwrap());
    run(&mut a, 10);
    run(&mut b, 10);
    assert_eq!(a.pose(), b.pose());
    assert!(a.pose().heading > 0.0, "left 2, right 6 turns left");
    // Read with the other order, the same byte swaps the wheels.
    let mut c = sim(&world, 60.0);
    c.apply_byte(byte_rl);
    assert_eq!(c.command(), Command::new(6, 2).unwrap());
}

/// A wall whose face is at x = 0.95: the robot (radius 0.1) must stop with its centre at
/// x = 0.85, touching it.
fn wall_ahead() -> sim::World {
    sim::World::parse(
        "wall.toml",
        "[[wall]]\nfrom = [1.0, -3]\nto = [1.0, 3]\nthickness = 0.1\nheight = 1\n",
    )
    .unwrap()
}

#[test]
fn driving_into_a_wall_stops_at_contact_and_counts_one_collision() {
    let world = wall_ahead();
    let mut s = sim(&world, 20.0);
    run(&mut s, 1);
    s.apply_byte(byte(7, 7));
    run(&mut s, 15 * 6); // 1.5 m of commanded travel, 0.85 m possible
    let p = s.pose();
    assert!((p.x - 0.85).abs() < 1e-4, "{p:?}");
    let sum = s.summary();
    assert_eq!(sum.collisions, 1, "{:?}", sum.collision_points);
    assert!(sum.min_clearance_m < 1e-4 && sum.min_clearance_m >= 0.0);
    assert!((sum.distance_m - 0.85).abs() < 1e-4);
    let c = sum.collision_points[0];
    assert!(
        (c.point[0] - 0.95).abs() < 1e-3 && c.point[1].abs() < 1e-3,
        "{c:?}"
    );
    assert!((c.time_s - 0.85 / 0.25).abs() < 0.02, "{}", c.time_s);
    // Turning in place against the wall is fine and counts nothing new.
    s.apply_byte(byte(-7, 7));
    run(&mut s, 5);
    assert_eq!(s.summary().collisions, 1);
    // Back off, come back: a second collision.
    s.apply_byte(byte(0, 0));
    let heading = s.pose().heading;
    s.apply_byte(byte(-7, -7));
    run(&mut s, 15);
    assert!(s.pose().x < 0.8);
    s.apply_byte(byte(7, 7));
    run(&mut s, 30);
    assert_eq!(s.summary().collisions, 2);
    assert_eq!(s.pose().heading, heading);
}

#[test]
fn arena_bounds_stop_the_robot() {
    let world = empty_world("[bounds]\nmin = [-1, -1]\nmax = [1, 1]\n");
    let mut s = sim(&world, 20.0);
    s.apply_byte(byte(7, 7));
    run(&mut s, 100);
    assert!((s.pose().x - 0.9).abs() < 1e-4);
    assert_eq!(s.summary().collisions, 1);
}

#[test]
fn start_inside_an_obstacle_is_refused() {
    let world = sim::World::parse(
        "w.toml",
        "[[cylinder]]\ncenter = [0.05, 0]\nradius = 0.2\nheight = 1\n",
    )
    .unwrap();
    let e = Simulation::new(&world, SimConfig::default()).unwrap_err();
    assert!(e.to_string().contains("overlaps"), "{e}");
}
