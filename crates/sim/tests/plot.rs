mod common;

use common::*;

#[test]
fn map_shows_obstacles_paths_and_collisions() {
    let world = sim::worlds::load("dead-end").unwrap().unwrap();
    let mut s = sim(&world, 10.0);
    s.apply_byte(byte(7, 7));
    while s.step().is_some() {}
    let sum = s.summary();
    assert_eq!(sum.collisions, 1);
    let (w, h) = (400u32, 300u32);
    let rgb = sim::plot::render(&world, &[("straight on", &sum)], w, h).unwrap();
    assert_eq!(rgb.len(), (w * h * 3) as usize);
    let count = |c: (u8, u8, u8)| rgb.chunks(3).filter(|p| (p[0], p[1], p[2]) == c).count();
    let c0 = sim::plot::COLOURS[0];
    assert!(count((c0.0, c0.1, c0.2)) > 50, "path drawn");
    assert!(
        count((255, 255, 255)) > (w * h / 3) as usize,
        "background white"
    );
    assert!(count((0, 0, 0)) > 20, "legend text drawn");
    assert!(sim::plot::render(&world, &[], 0, 10).is_err());
}
