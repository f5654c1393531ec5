//! The floor detector on drawn frames of the simulator's camera (320x240, 60 degrees, 6 cm
//! baseline, 10 cm above the floor): a grained floor, plain walls standing on it, odd
//! patches lying on it, and the learning rules.

use avoid::DisparityView;
use avoid::floor::{FloorDetector, FloorEnd, FloorParams, GrayView};
use avoid::memory::CameraGeometry;
use proptest::prelude::*;

const W: usize = 320;
const H: usize = 240;

fn geometry() -> CameraGeometry {
    CameraGeometry {
        focal_px: 160.0 / 30f32.to_radians().tan(),
        cx: 159.5,
        cy: 119.5,
        baseline_m: 0.06,
        height_m: 0.1,
    }
}

/// The image row of the floor point `z_m` ahead.
fn foot_row(z_m: f32) -> usize {
    let g = geometry();
    (g.cy + g.focal_px * g.height_m / z_m) as usize
}

/// A floor grain: 6x6 px blobs of 120 +- 20, the same for the same pixel.
fn grain(x: usize, y: usize) -> u8 {
    let (bx, by) = ((x / 6) as u32, (y / 6) as u32);
    let h = bx.wrapping_mul(0x9E37_79B9) ^ by.wrapping_mul(0x85EB_CA6B);
    let h = (h ^ (h >> 15)).wrapping_mul(0x2C1B_3C6D);
    100 + (h >> 24) as u8 % 41
}

/// What stands on the floor, or lies on it.
enum Thing {
    /// A plain wall of grey `level` over columns `x0..x1`, its foot `z_m` ahead, up to the
    /// top of the image.
    Wall {
        x0: usize,
        x1: usize,
        z_m: f32,
        level: u8,
    },
    /// The same, with the floor's own grain: a surface that looks exactly like the floor.
    FloorLikeWall { x0: usize, x1: usize, z_m: f32 },
    /// A wall that looks like the floor in patches: a plain grey 230 skirting board 8 px
    /// high, above it 12x12 px blocks, two thirds of them (by a hash) with the floor's
    /// grain, the rest plain grey 230.
    PatchyWall { x0: usize, x1: usize, z_m: f32 },
    /// A dark rectangle lying on the floor, rows `y0..y1`.
    Patch {
        x0: usize,
        x1: usize,
        y0: usize,
        y1: usize,
    },
}

/// A frame: the grained floor below the horizon, a dark plain background above it, then
/// the things.
fn frame(things: &[Thing]) -> Vec<u8> {
    let mut img = vec![0u8; W * H];
    for y in 0..H {
        for x in 0..W {
            img[y * W + x] = if y as f32 > geometry().cy {
                grain(x, y)
            } else {
                40
            };
        }
    }
    for t in things {
        match *t {
            Thing::Wall { x0, x1, z_m, level } => {
                for y in 0..=foot_row(z_m) {
                    img[y * W + x0..y * W + x1].fill(level);
                }
            }
            Thing::FloorLikeWall { x0, x1, z_m } => {
                for y in 0..=foot_row(z_m) {
                    for x in x0..x1 {
                        img[y * W + x] = grain(x, y + 200);
                    }
                }
            }
            Thing::PatchyWall { x0, x1, z_m } => {
                let foot = foot_row(z_m);
                for y in 0..=foot {
                    for x in x0..x1 {
                        let block = grain(x / 12 * 6, y / 12 * 6 + 600);
                        let floor_like = y + 8 <= foot && !block.is_multiple_of(3);
                        img[y * W + x] = if floor_like { grain(x, y + 200) } else { 230 };
                    }
                }
            }
            Thing::Patch { x0, x1, y0, y1 } => {
                for y in y0..y1 {
                    img[y * W + x0..y * W + x1].fill(30);
                }
            }
        }
    }
    img
}

fn detector(params: FloorParams) -> FloorDetector {
    FloorDetector::new(geometry(), params, W, H).unwrap()
}

fn observe(d: &mut FloorDetector, img: &[u8]) -> Vec<FloorEnd> {
    d.observe(&GrayView::new(img, W, H, W).unwrap(), None)
        .to_vec()
}

/// The sampled columns whose image column lies in `x0..x1`, away from its edges.
fn columns(d: &FloorDetector, x0: usize, x1: usize) -> impl Iterator<Item = usize> {
    let step = d.params().step;
    (0..W.div_ceil(step)).filter(move |&c| c * step >= x0 + 4 && c * step + 4 < x1)
}

#[test]
fn a_plain_wall_ends_the_floor_at_its_foot() {
    // A clear first frame teaches the floor (the robot was put down facing a clear patch);
    // then plain walls 0.8 m and 1.6 m ahead, bright and dark.
    let mut d = detector(FloorParams::default());
    assert!(
        observe(&mut d, &frame(&[]))
            .iter()
            .all(|e| *e == FloorEnd::Open)
    );
    assert!(d.learned());
    let img = frame(&[
        Thing::Wall {
            x0: 20,
            x1: 120,
            z_m: 0.8,
            level: 230,
        },
        Thing::Wall {
            x0: 200,
            x1: 300,
            z_m: 1.6,
            level: 60,
        },
    ]);
    let ends = observe(&mut d, &img);
    for (range, z) in [((20, 120), 0.8f32), ((200, 300), 1.6)] {
        for c in columns(&d, range.0, range.1) {
            match ends[c] {
                FloorEnd::At(at) => assert!(
                    (at - z).abs() < 0.12 * z,
                    "column {c}: the wall at {z} m seen at {at} m"
                ),
                e => panic!("column {c}: the wall at {z} m missed: {e:?}"),
            }
        }
    }
    // Between the walls the floor runs to the far limit.
    for c in columns(&d, 130, 190) {
        assert_eq!(ends[c], FloorEnd::Open, "column {c}");
    }
    assert_eq!(d.looks_like_floor(160, 200), Some(true));
    assert_eq!(d.looks_like_floor(60, 40), Some(false));
    assert_eq!(d.looks_like_floor(61, 40), None, "off the sampling grid");
}

#[test]
fn a_wall_that_looks_like_the_floor_says_nothing() {
    // Floor-like up to the horizon and above it: not "open floor" but unknown.
    let mut d = detector(FloorParams::default());
    observe(&mut d, &frame(&[]));
    let ends = observe(
        &mut d,
        &frame(&[Thing::FloorLikeWall {
            x0: 100,
            x1: 220,
            z_m: 1.0,
        }]),
    );
    for c in columns(&d, 100, 220) {
        assert_eq!(ends[c], FloorEnd::Unknown, "column {c}");
    }
}

#[test]
fn a_wall_that_looks_like_the_floor_in_patches_still_ends_it() {
    // Two thirds of its surface match the floor (a white wall lit as brightly as the floor,
    // in dim light and noise): fewer odd rows above its foot than a plain wall has, but
    // as few as above the horizon. Its foot is found, or the column says nothing; hardly
    // ever floor to the far limit.
    let mut d = detector(FloorParams::default());
    observe(&mut d, &frame(&[]));
    let ends = observe(
        &mut d,
        &frame(&[Thing::PatchyWall {
            x0: 60,
            x1: 260,
            z_m: 0.8,
        }]),
    );
    let (mut found, mut open, mut n) = (0, 0, 0);
    for c in columns(&d, 60, 260) {
        n += 1;
        match ends[c] {
            FloorEnd::At(z) => {
                assert!((z - 0.8).abs() < 0.12 * 0.8, "column {c}: at {z} m");
                found += 1;
            }
            FloorEnd::Unknown => {}
            FloorEnd::Open => open += 1,
        }
    }
    assert!(2 * found >= n, "the foot found in {found} of {n} columns");
    assert!(8 * open <= n, "{open} of {n} columns called open floor");
}

#[test]
fn an_odd_patch_lying_on_the_floor_ends_nothing() {
    // A dark mat 0.4 to 0.5 m ahead with floor beyond it: floor above it again.
    let mut d = detector(FloorParams::default());
    observe(&mut d, &frame(&[]));
    let (y0, y1) = (foot_row(0.5), foot_row(0.4));
    let ends = observe(
        &mut d,
        &frame(&[Thing::Patch {
            x0: 40,
            x1: 140,
            y0,
            y1,
        }]),
    );
    for c in columns(&d, 40, 140) {
        assert_eq!(ends[c], FloorEnd::Open, "column {c}");
    }
}

#[test]
fn an_edge_with_stereo_floor_beyond_it_ends_nothing() {
    // A bright plain area 0.6 m ahead and beyond, up to the top of the image: by
    // appearance a wall. Where the stereo map sees floor disparities beyond its edge (a
    // tile of another shade, textured at its seams), it is floor; where the map sees
    // nothing there, it stands.
    let mut d = detector(FloorParams::default());
    observe(&mut d, &frame(&[]));
    let img = frame(&[Thing::Wall {
        x0: 40,
        x1: 280,
        z_m: 0.6,
        level: 230,
    }]);
    let g = geometry();
    let mut map = vec![f32::NAN; W * H];
    for y in foot_row(1.5)..foot_row(1.0) {
        for x in 40..160 {
            map[y * W + x] = g.baseline_m * (y as f32 - g.cy) / g.height_m;
        }
    }
    let view = DisparityView::new(&map, W, H, 128.0).unwrap();
    let ends = d
        .observe(&GrayView::new(&img, W, H, W).unwrap(), Some(&view))
        .to_vec();
    for c in columns(&d, 40, 160) {
        assert!(
            !matches!(ends[c], FloorEnd::At(_)),
            "column {c}: {:?}",
            ends[c]
        );
    }
    for c in columns(&d, 160, 280) {
        assert!(
            matches!(ends[c], FloorEnd::At(z) if (z - 0.6).abs() < 0.08),
            "column {c}: {:?}",
            ends[c]
        );
    }
}

#[test]
fn only_floor_driven_over_is_learned() {
    let params = FloorParams {
        assume_start_floor: false,
        ..Default::default()
    };
    let clear = frame(&[]);
    // Not assumed: nothing is known until the robot drove across the reference area.
    let mut d = detector(params);
    assert!(
        observe(&mut d, &clear)
            .iter()
            .all(|e| *e == FloorEnd::Unknown)
    );
    d.advance(0.3, 0.0);
    assert!(
        !d.learned(),
        "0.3 m is short of the area's far edge (0.45 m)"
    );
    d.advance(0.2, 0.0);
    assert!(d.learned());
    assert!(observe(&mut d, &clear).iter().all(|e| *e == FloorEnd::Open));

    // Turning away from the patch before reaching it forgets it.
    let mut d = detector(params);
    observe(&mut d, &clear);
    d.advance(0.1, 0.2);
    d.advance(0.1, 0.2);
    d.advance(0.5, 0.0);
    assert!(!d.learned());

    // A reference area the stereo map sees something standing in is not taken, even on
    // the first frame.
    let mut d = detector(FloorParams::default());
    let g = geometry();
    let mut map = vec![f32::NAN; W * H];
    for y in foot_row(0.45)..=foot_row(0.2).min(H - 1) {
        for x in 140..180 {
            map[y * W + x] = g.focal_baseline() / 0.15; // 15 cm ahead: nearer than the floor
        }
    }
    let view = DisparityView::new(&map, W, H, 128.0).unwrap();
    d.observe(&GrayView::new(&clear, W, H, W).unwrap(), Some(&view));
    assert!(!d.learned());
    // The same area with the floor's own disparities is.
    for y in 0..H {
        for x in 0..W {
            map[y * W + x] = if y as f32 > g.cy {
                g.baseline_m * (y as f32 - g.cy) / g.height_m
            } else {
                f32::NAN
            };
        }
    }
    let view = DisparityView::new(&map, W, H, 128.0).unwrap();
    d.observe(&GrayView::new(&clear, W, H, W).unwrap(), Some(&view));
    assert!(d.learned());
}

#[test]
fn frames_of_another_size_and_bad_settings_are_refused() {
    let mut d = detector(FloorParams::default());
    observe(&mut d, &frame(&[]));
    let small = vec![100u8; 160 * 120];
    let ends = d.observe(&GrayView::new(&small, 160, 120, 160).unwrap(), None);
    assert!(ends.iter().all(|e| *e == FloorEnd::Unknown));
    assert!(GrayView::new(&small, 160, 121, 160).is_none(), "too short");
    assert!(
        GrayView::new(&small, 160, 120, 100).is_none(),
        "stride < width"
    );

    let bad = |p: FloorParams| FloorDetector::new(geometry(), p, W, H).unwrap_err().name;
    let d = FloorParams::default;
    assert_eq!(
        bad(FloorParams {
            reference_m: (0.5, 0.2),
            ..d()
        }),
        "reference_m"
    );
    assert_eq!(bad(FloorParams { step: 0, ..d() }), "step");
    assert_eq!(
        bad(FloorParams {
            intensity_bins: 65,
            ..d()
        }),
        "intensity_bins"
    );
    assert_eq!(
        bad(FloorParams {
            texture_bins: 0,
            ..d()
        }),
        "texture_bins"
    );
    assert_eq!(
        bad(FloorParams {
            learning_rate: 0.0,
            ..d()
        }),
        "learning_rate"
    );
    assert_eq!(
        bad(FloorParams {
            min_share: 1.0,
            ..d()
        }),
        "min_share"
    );
    assert_eq!(bad(FloorParams { run: 0, ..d() }), "run");
    assert_eq!(
        bad(FloorParams {
            max_range_m: f32::NAN,
            ..d()
        }),
        "max_range_m"
    );
    let flat = CameraGeometry {
        height_m: 0.0,
        ..geometry()
    };
    assert_eq!(
        FloorDetector::new(flat, d(), W, H).unwrap_err().name,
        "geometry"
    );
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// Any frame of any size, any motion: no panic, one end per sampled column, and every
    /// end a finite distance within the far limit.
    #[test]
    fn any_frame_gives_sane_ends(
        w in 1usize..80,
        h in 1usize..80,
        step in 1usize..6,
        seed in any::<u64>(),
        moves in proptest::collection::vec((-1.0f32..1.0, -1.0f32..1.0), 0..4),
    ) {
        let g = CameraGeometry {
            focal_px: w as f32,
            cx: w as f32 / 2.0,
            cy: h as f32 / 2.0,
            baseline_m: 0.06,
            height_m: 0.1,
        };
        let params = FloorParams { step, ..Default::default() };
        let mut d = FloorDetector::new(g, params, w, h).unwrap();
        let mut s = seed;
        for (forward, turn) in moves.iter().copied().chain([(0.0, 0.0)]) {
            let img: Vec<u8> = (0..w * h)
                .map(|_| {
                    s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                    (s >> 56) as u8
                })
                .collect();
            let ends = d.observe(&GrayView::new(&img, w, h, w).unwrap(), None).to_vec();
            prop_assert_eq!(ends.len(), w.div_ceil(step));
            for e in ends {
                if let FloorEnd::At(z) = e {
                    prop_assert!(z.is_finite() && z > 0.0 && z <= params.max_range_m, "{}", z);
                }
            }
            d.advance(forward, turn);
        }
    }
}

#[test]
fn floor_ahead_is_seen_only_over_the_whole_path() {
    let mut d = detector(FloorParams {
        assume_start_floor: false,
        ..Default::default()
    });
    observe(&mut d, &frame(&[]));
    assert!(!d.sees_floor_ahead(0.13, 0.5), "nothing learned yet");
    let mut d = detector(FloorParams::default());
    observe(&mut d, &frame(&[]));
    assert!(d.sees_floor_ahead(0.13, 0.5), "open floor");
    let wall = |z_m, x0, x1| {
        frame(&[Thing::Wall {
            x0,
            x1,
            z_m,
            level: 230,
        }])
    };
    observe(&mut d, &wall(0.8, 120, 200));
    assert!(
        d.sees_floor_ahead(0.13, 0.5),
        "floor up to a wall 0.8 m ahead"
    );
    assert!(!d.sees_floor_ahead(0.13, 1.0), "not 1 m of it");
    // A wall too near to tell (Unknown) in part of the path: no floor seen ahead. Beside
    // the path it does not matter.
    observe(&mut d, &wall(0.3, 150, 175));
    assert!(!d.sees_floor_ahead(0.13, 0.5));
    observe(&mut d, &wall(0.3, 0, 60));
    assert!(d.sees_floor_ahead(0.13, 0.5));
}
