mod common;

use common::*;
use proptest::prelude::*;
use sim::{RobotParams, SimConfig, Simulation};

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, ..ProptestConfig::default() })]

    /// The grid's distance is the minimum over every obstacle, bit for bit, inside
    /// obstacles, between them and far outside the world.
    #[test]
    fn the_grid_distance_is_the_distance_to_every_obstacle(
        objects in objects(15.0, 120),
        points in proptest::collection::vec((-1.5..1.5f64, -1.5..1.5f64), 64),
    ) {
        let w = random_world(&objects);
        let e = w.extent();
        for (x, y) in points {
            let at = |v: f64, lo: f64, hi: f64| (lo + hi) / 2.0 + v * (hi - lo + 1.0) / 2.0;
            let p = [at(x, e.min[0], e.max[0]), at(y, e.min[1], e.max[1])];
            prop_assert_eq!(w.distance(p).to_bits(), w.distance_reference(p).to_bits(), "at {:?}", p);
        }
    }

    /// Whatever the commands, the body never overlaps an obstacle, the path length is at
    /// least the straight-line displacement, and collisions are counted once per contact.
    #[test]
    fn the_robot_never_passes_through(cmds in proptest::collection::vec((-8i32..=7, -8i32..=7, 1usize..20), 1..12)) {
        let world = sim::worlds::load("office").unwrap().unwrap();
        // Physics only: a tiny image keeps this quick.
        let config = SimConfig {
            seconds: 30.0,
            camera: sim::CameraRig { width: 16, height: 12, ..Default::default() },
            ..SimConfig::default()
        };
        let mut s = Simulation::new(&world, config).unwrap();
        for (l, r, frames) in cmds {
            s.apply_byte(byte(l, r));
            for _ in 0..frames {
                if s.step().is_none() { break; }
                let p = s.pose();
                let c = world.distance([p.x, p.y]) - RobotParams::default().body_radius_m;
                prop_assert!(c >= -1e-9, "overlap {c} at {p:?}");
            }
        }
        let sum = s.summary();
        let (a, b) = (sum.path[0], *sum.path.last().unwrap());
        prop_assert!(sum.distance_m + 1e-9 >= (b.x - a.x).hypot(b.y - a.y));
        prop_assert!(sum.min_clearance_m >= 0.0);
        prop_assert_eq!(sum.collisions, sum.collision_points.len());
    }
}
