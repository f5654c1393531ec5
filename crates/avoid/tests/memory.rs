//! The obstacle memory: projection, dead reckoning, fading, clearing, evidence, settings.

mod scene;

use std::f32::consts::PI;

use avoid::memory::{CameraGeometry, MemoryConfigError, MemoryParams, MotionModel, ObstacleMemory};
use avoid::{DisparityView, Speeds};
use scene::*;

fn view(data: &[f32]) -> DisparityView<'_> {
    DisparityView::new(data, W, H, MAX).unwrap()
}

fn remembered(m: &ObstacleMemory) -> Vec<f32> {
    m.remembered_vec(3, W, MAX)
}

/// Robot-relative (forward, left) of every remembered cell.
fn cells_ahead(m: &ObstacleMemory) -> Vec<(f32, f32)> {
    let pose = m.pose();
    m.cells().map(|c| pose.to_robot(c.x_m, c.y_m)).collect()
}

const FULL: Speeds = Speeds { left: 7, right: 7 };
const LEFT_TURN: Speeds = Speeds { left: -5, right: 5 };

/// Seconds at `LEFT_TURN` for a quarter turn.
fn quarter_turn_s() -> f32 {
    let m = MotionModel::default();
    let omega = 2.0 * 5.0 * m.metres_per_second_per_step / m.wheel_base_m;
    (PI / 2.0) / omega
}

#[test]
fn a_wall_at_one_metre_fills_cells_one_metre_ahead_across_the_view() {
    let data = render(&[Panel::wall(1.0)], true);
    let mut m = memory();
    m.observe(&view(&data));
    let cells = cells_ahead(&m);
    assert!(cells.len() >= 18, "{} cells", cells.len());
    for &(f, _) in &cells {
        assert!((1.0..=1.05).contains(&f), "cell at {f} m");
    }
    // The view at 1 m spans laterally from slope(0) to slope(W-1), about +-0.49 m.
    let lefts: Vec<f32> = cells.iter().map(|c| c.1).collect();
    let (lo, hi) = lefts
        .iter()
        .fold((f32::MAX, f32::MIN), |(a, b), &l| (a.min(l), b.max(l)));
    assert!(lo < -0.4 && lo > -0.55, "rightmost cell at {lo}");
    assert!(hi > 0.4 && hi < 0.55, "leftmost cell at {hi}");
    // Every 5 cm of the span has a cell.
    let mut l = -0.45;
    while l < 0.45 {
        assert!(
            lefts.iter().any(|&c| (c - l).abs() <= 0.025 + 1e-4),
            "gap at {l}"
        );
        l += 0.05;
    }
    // The highest point seen: the top row, 0.2 + 29.5 / 80 above the floor.
    for c in m.cells() {
        assert!((c.top_m - (0.2 + 29.5 / 80.0)).abs() < 0.01, "{c:?}");
        assert_eq!(c.strength, 1.0);
    }
    // Remembered: the center sees the wall at 1 m (cell centres 1.025 m).
    let r = remembered(&m);
    for v in r {
        assert!((FB / v - 1.025).abs() < 1e-3, "{v}");
    }
}

#[test]
fn the_floor_makes_no_obstacle() {
    // Rows below the horizon: d = B * (y - cy) / h; above: invalid (nothing there).
    let data = render(&[], true);
    let g = geometry();
    assert_eq!(data[59 * W], g.baseline_m * (59.0 - g.cy) / g.height_m);
    let mut m = memory();
    m.observe(&view(&data));
    assert_eq!(m.cells().count(), 0);
    assert_eq!(remembered(&m), [-1.0; 3]);

    // A low box on the floor is seen, the floor around it is not.
    let boxed = Panel {
        depth: 1.5,
        from: 0.1,
        to: 0.3,
        top: 0.15,
        valid: true,
    };
    let data = render(&[boxed], true);
    let mut m = memory();
    m.observe(&view(&data));
    let cells = cells_ahead(&m);
    assert!(!cells.is_empty());
    for (f, l) in cells {
        assert!((1.5..=1.55).contains(&f), "forward {f}");
        assert!((-0.35..=-0.05).contains(&l), "left {l}"); // right of the robot
    }
}

#[test]
fn the_floor_stays_floor_with_the_height_band_off() {
    // The same floor map with the floor band lowered below the floor: now it makes cells,
    // so the previous test's emptiness is the band's doing.
    let data = render(&[], true);
    let mut m = memory_with(MemoryParams {
        min_height_m: -0.01,
        ..params()
    });
    m.observe(&view(&data));
    assert!(m.cells().count() > 0);
}

#[test]
fn driving_forward_brings_the_wall_nearer() {
    let data = render(&[Panel::wall(1.0)], true);
    let mut m = memory();
    m.observe(&view(&data));
    // 7/7 is 0.25 m/s: 2 s is 0.5 m, in 20 steps.
    for _ in 0..20 {
        m.advance(FULL, 0.1);
    }
    let pose = m.pose();
    assert!(
        (pose.x_m - 0.5).abs() < 1e-4 && pose.y_m.abs() < 1e-5,
        "{pose:?}"
    );
    let r = remembered(&m);
    let z = FB / r[1];
    assert!((z - 0.525).abs() < 1e-3, "center at {z} m");
    // The wall at 0.5 m is wider than the view: the sides see it too (farther off-axis
    // cells are outside the view now and beyond the near zone).
    assert!(r[0] > 0.0 && r[2] > 0.0);

    // One long step is the same as many short ones.
    let mut one = memory();
    one.observe(&view(&data));
    one.advance(FULL, 2.0);
    assert!((one.pose().x_m - 0.5).abs() < 1e-4);
    for (a, b) in remembered(&one).iter().zip(&r) {
        assert!((a - b).abs() < 1e-3, "{a} vs {b}");
    }

    // Slower commands move it less: 3/7 of the way.
    let mut slow = memory();
    slow.observe(&view(&data));
    slow.advance(Speeds { left: 3, right: 3 }, 1.0);
    assert!((slow.pose().x_m - 0.25 * 3.0 / 7.0).abs() < 1e-4);
    // Reversing moves it away again, and stopping not at all.
    slow.advance(
        Speeds {
            left: -3,
            right: -3,
        },
        1.0,
    );
    slow.advance(Speeds::STOP, 1.0);
    assert!(slow.pose().x_m.abs() < 1e-4);
    assert!(
        (FB / remembered(&slow)[1] - 1.025).abs() < 1e-3,
        "{:?} {:?}",
        slow.pose(),
        remembered(&slow)
    );
}

#[test]
fn the_memory_moves_by_the_commands_not_by_the_world() {
    // The robot is stuck against something and does not move, but it was commanded 7/7:
    // the memory believes the command (there is no other pose to believe).
    let data = render(&[Panel::wall(1.0)], true);
    let mut m = memory();
    m.observe(&view(&data));
    m.advance(FULL, 1.0);
    assert!((FB / remembered(&m)[1] - 0.775).abs() < 1e-3);
    // Seeing the wall again at its true 1 m puts fresh cells there; the old ones in view
    // have the true wall 0.25 m behind them, so the map sees through them and they fade
    // fast. Those now outside the view (beside it) only fade with time.
    m.observe(&view(&data));
    m.advance(Speeds::STOP, 0.6);
    let cells = cells_ahead(&m);
    let in_view = |&(f, l): &(f32, f32)| (-l / f).abs() < slope(W - 1);
    assert!(
        cells.iter().filter(|c| in_view(c)).all(|&(f, _)| f > 0.95),
        "{cells:?}"
    );
    assert!(cells.iter().any(|&(f, _)| f < 0.8), "{cells:?}");
}

#[test]
fn kinematics_of_the_commanded_speeds() {
    let m = MotionModel::default();
    let f = m.motion(FULL, 1.0);
    assert!((f.distance_m - 0.25).abs() < 1e-6 && f.rotation_rad == 0.0);
    let t = m.motion(LEFT_TURN, 1.0);
    assert_eq!(t.distance_m, 0.0);
    assert!(t.rotation_rad > 0.0, "a left turn is counter-clockwise");
    let arc = m.motion(Speeds { left: 7, right: 3 }, 1.0);
    assert!(arc.rotation_rad < 0.0 && arc.distance_m > 0.0);
}

#[test]
fn turning_left_takes_the_wall_out_of_the_way_and_the_near_zone_covers_the_path() {
    let data = render(&[Panel::wall(1.0)], true);
    let mut m = memory();
    m.observe(&view(&data));
    m.advance(FULL, 3.0); // 0.75 m: the wall 0.275 m ahead
    let before = remembered(&m);
    assert!(before[1] > 0.8 * MAX, "{before:?}");
    // Turn 90 degrees left in steps; the remembered wall leaves the center.
    let steps = 10;
    for _ in 0..steps {
        m.advance(LEFT_TURN, quarter_turn_s() / steps as f32);
    }
    assert!((m.pose().heading_rad - PI / 2.0).abs() < 1e-3);
    assert!((m.pose().x_m - 0.75).abs() < 1e-4);
    // The wall now runs along the right side, 0.275 m away: beside the body, not in its
    // path, so nothing is remembered ahead (driving on passes it).
    assert_eq!(remembered(&m), [-1.0; 3]);
    assert!(m.cells().count() > 0, "still stored, just not ahead");
    // From 0.5 m away, after the same turn, turning back brings it back to the center.
    let mut m = memory();
    m.observe(&view(&data));
    m.advance(FULL, 2.0);
    m.advance(LEFT_TURN, quarter_turn_s());
    assert_eq!(remembered(&m), [-1.0; 3]);
    m.advance(Speeds { left: 5, right: -5 }, quarter_turn_s());
    assert!((FB / remembered(&m)[1] - 0.525).abs() < 1e-2);

    // A post in the path, right of the centre line (0.06..0.12 m), and one beside it
    // (0.2..0.3 m). 0.125 m short of them both are out of view; the near zone counts the
    // one in the path for the right region, not the one beside it.
    let post = |from, to| Panel {
        depth: 1.0,
        from,
        to,
        top: 3.0,
        valid: true,
    };
    for (from, to, corridor, counted) in [
        (0.06, 0.12, 0.13, true),
        (0.06, 0.12, 0.0, false),
        (0.2, 0.3, 0.13, false),
    ] {
        let data = render(&[post(from, to)], true);
        let mut m = memory_with(MemoryParams {
            corridor_m: corridor,
            ..params()
        });
        m.observe(&view(&data));
        assert!(m.cells().count() > 0);
        m.advance(FULL, 3.6); // 0.9 m driven
        let r = remembered(&m);
        assert_eq!(r[0], -1.0, "{r:?}");
        assert_eq!(r[1], -1.0, "{r:?}");
        assert_eq!(
            r[2] > 0.0,
            counted,
            "{from}..{to}, corridor {corridor}: {r:?}"
        );
    }
}

#[test]
fn remembered_is_clipped() {
    let data = render(&[Panel::wall(1.0)], true);
    let mut m = memory();
    m.observe(&view(&data));
    m.advance(FULL, 3.85); // 0.9625 m: the wall's cells 6.25 cm ahead, f*B/Z = 128
    let r = remembered(&m);
    let top = r.iter().copied().fold(f32::MIN, f32::max);
    assert_eq!(top, 1.5 * MAX, "{r:?}");
}

#[test]
fn cells_fade_unless_seen_again() {
    let data = render(&[Panel::wall(1.0)], true);
    let mut m = memory();
    m.observe(&view(&data));
    for _ in 0..39 {
        m.advance(Speeds::STOP, 0.1);
    }
    let s: Vec<f32> = m.cells().map(|c| c.strength).collect();
    assert!(
        !s.is_empty() && s.iter().all(|&v| v > 0.0 && v < 0.05),
        "{s:?}"
    );
    m.advance(Speeds::STOP, 0.11);
    assert_eq!(m.cells().count(), 0);
    assert_eq!(remembered(&m), [-1.0; 3]);

    // Seen again every frame: never forgotten.
    let mut m = memory();
    for _ in 0..60 {
        m.observe(&view(&data));
        m.advance(Speeds::STOP, 0.1);
    }
    assert!(m.cells().count() >= 18);

    // clear() forgets at once.
    m.clear();
    assert_eq!(m.cells().count(), 0);
}

/// A map with a small blob of wrong disparity 8 (1 m) at the centre, 6x6 pixels, over
/// `background`.
fn with_blob(mut background: Vec<f32>, size: usize) -> Vec<f32> {
    for y in 26..26 + size {
        for x in 36..36 + size {
            background[y * W + x] = FB / 1.0;
        }
    }
    background
}

#[test]
fn free_space_clearing_removes_a_phantom_the_map_sees_through() {
    let behind = Panel::wall(2.5);
    let phantom = with_blob(render(&[behind], true), 6);
    let clean = render(&[behind], true);
    let run = |params: MemoryParams, later: &[f32], seconds: f32| {
        let mut m = memory_with(params);
        m.observe(&view(&phantom));
        let near = m.cells().filter(|c| (c.x_m - 1.0).abs() < 0.1).count();
        assert!(near > 0, "the blob makes a phantom");
        let frames = (seconds / 0.1).round() as usize;
        for _ in 0..frames {
            m.advance(Speeds::STOP, 0.1);
            m.observe(&view(later));
        }
        m.cells().filter(|c| (c.x_m - 1.0).abs() < 0.1).count()
    };
    // (Cells reported from their first frame: a phantom the default would not confirm
    // is forgotten at once, `confirmation_needs_frames_in_a_row`.)
    // Seen through (the wall at 2.5 m behind it): gone within 0.6 s.
    assert_eq!(run(params(), &clean, 0.6), 0);
    // Without clearing it lasts its 4 s.
    let no_clearing = MemoryParams {
        clear_speedup: 1.0,
        ..params()
    };
    assert!(run(no_clearing, &clean, 2.0) > 0);
    // Where the map is invalid (a textureless view), nothing is seen through: it only fades
    // with time. (With the floor in view it would be: floor points beyond the phantom
    // whose rays pass through it show the space is free.)
    let blank = vec![INVALID; W * H];
    assert!(run(params(), &blank, 2.0) > 0);
    let blank_wall_on_floor = render(
        &[Panel {
            valid: false,
            ..behind
        }],
        true,
    );
    assert_eq!(run(params(), &blank_wall_on_floor, 0.6), 0);
    // Where the map sees something *nearer* in those columns, nothing is seen through either.
    let nearer = render(&[Panel::wall(0.6)], true);
    assert!(run(params(), &nearer, 2.0) > 0);
}

#[test]
fn cells_outside_the_view_are_not_cleared() {
    // Remember a wall 1 m ahead, turn 90 degrees: it is beside the robot, out of view.
    // Looking at open space (a far wall) then does not clear it.
    let data = render(&[Panel::wall(1.0)], true);
    let open = render(&[Panel::wall(2.5)], true);
    let mut m = memory();
    m.observe(&view(&data));
    m.advance(LEFT_TURN, quarter_turn_s());
    let n = m.cells().count();
    for _ in 0..20 {
        m.observe(&view(&open));
        m.advance(Speeds::STOP, 0.1);
    }
    // Only the far wall ahead is new; the old wall is all still there.
    let old = m
        .cells()
        .filter(|c| (c.x_m - 1.025).abs() < 1e-3 && c.y_m.abs() < 0.6)
        .count();
    assert_eq!(old, n);
}

#[test]
fn one_wrong_pixel_makes_no_phantom() {
    let floor = render(&[], true);
    // A sampled pixel (even row and column) and a whole 2x2 block (one sampled pixel).
    for size in [1, 2] {
        let data = with_blob(floor.clone(), size);
        let mut m = memory();
        for _ in 0..10 {
            m.observe(&view(&data));
            m.advance(Speeds::STOP, 0.1);
        }
        assert_eq!(m.cells().count(), 0, "blob of {size}");
        assert_eq!(remembered(&m), [-1.0; 3]);
    }
    // With a one-point threshold it would have been one.
    let mut m = memory_with(MemoryParams {
        min_points: 1,
        ..params()
    });
    m.observe(&view(&with_blob(floor.clone(), 1)));
    assert_eq!(m.cells().count(), 1);
    // And a real (if small) object of 6x6 pixels is one.
    let mut m = memory();
    m.observe(&view(&with_blob(floor, 6)));
    assert!(m.cells().count() > 0);
}

#[test]
fn bad_settings_are_refused() {
    let g = geometry;
    let p = MemoryParams::default;
    let geometries = [
        CameraGeometry {
            focal_px: 0.0,
            ..g()
        },
        CameraGeometry {
            baseline_m: -0.1,
            ..g()
        },
        CameraGeometry {
            height_m: f32::NAN,
            ..g()
        },
        CameraGeometry {
            cx: f32::INFINITY,
            ..g()
        },
    ];
    for geo in geometries {
        let err = ObstacleMemory::new(geo, p()).unwrap_err();
        assert!(matches!(err, MemoryConfigError::Value { .. }), "{err}");
    }
    let cases = [
        (
            MemoryParams { cell_m: 0.0, ..p() },
            "cell_m must be positive and finite, got 0",
        ),
        (
            MemoryParams {
                cell_m: 0.001,
                ..p()
            },
            "a 6 m grid of 0.001 m cells has 6000 cells a side, 2..=1024 allowed",
        ),
        (
            MemoryParams {
                extent_m: f32::NAN,
                ..p()
            },
            "extent_m must be positive and finite, got NaN",
        ),
        (
            MemoryParams {
                min_height_m: 1.0,
                max_height_m: 0.5,
                ..p()
            },
            "obstacle height band must satisfy min < max, got 1..0.5",
        ),
        (
            MemoryParams {
                max_range_m: -1.0,
                ..p()
            },
            "max_range_m must be positive and finite, got -1",
        ),
        (MemoryParams { step: 0, ..p() }, "step must be at least 1"),
        (
            MemoryParams {
                min_points: 0,
                ..p()
            },
            "min_points must be at least 1",
        ),
        (
            MemoryParams { fade_s: 0.0, ..p() },
            "fade_s must be positive and finite, got 0",
        ),
        (
            MemoryParams {
                clear_speedup: 0.5,
                ..p()
            },
            "clear_speedup must be finite and at least 1, got 0.5",
        ),
        (
            MemoryParams {
                clear_margin_m: -0.1,
                ..p()
            },
            "clear_margin_m must be finite and at least 0, got -0.1",
        ),
        (
            MemoryParams {
                near_zone_m: f32::INFINITY,
                ..p()
            },
            "near_zone_m must be finite and at least 0, got inf",
        ),
        (
            MemoryParams {
                disparity_clip: 0.9,
                ..p()
            },
            "disparity_clip must be finite and at least 1, got 0.9",
        ),
        (
            MemoryParams {
                motion: MotionModel {
                    wheel_base_m: 0.0,
                    ..Default::default()
                },
                ..p()
            },
            "motion.wheel_base_m must be positive and finite, got 0",
        ),
        (
            MemoryParams {
                motion: MotionModel {
                    metres_per_second_per_step: -1.0,
                    ..Default::default()
                },
                ..p()
            },
            "motion.metres_per_second_per_step must be positive and finite, got -1",
        ),
    ];
    for (params, message) in cases {
        assert_eq!(params.validate().unwrap_err().to_string(), message);
        assert!(ObstacleMemory::new(g(), params).is_err());
    }
    MemoryParams::default().validate().unwrap();
}

#[test]
fn bad_time_steps_do_nothing() {
    let data = render(&[Panel::wall(1.0)], true);
    let mut m = memory();
    m.observe(&view(&data));
    let before = remembered(&m);
    for dt in [f32::NAN, -1.0, f32::INFINITY] {
        m.advance(FULL, dt);
    }
    assert_eq!(m.pose().x_m, 0.0);
    assert_eq!(remembered(&m), before);
}

#[test]
fn where_the_floor_ends_below_a_textureless_wall_something_stands() {
    // A plain wall at 1.2 m: no disparity of its own, but it hides the floor behind it.
    let plain = Panel {
        valid: false,
        ..Panel::wall(1.2)
    };
    let data = render(&[plain], true);
    let mut m = memory();
    m.observe(&view(&data));
    let cells = cells_ahead(&m);
    assert!(!cells.is_empty(), "the floor's end makes obstacle cells");
    for (forward, _) in &cells {
        assert!((1.05..=1.35).contains(forward), "cell at {forward} m");
    }
    let lefts: Vec<f32> = cells.iter().map(|&(_, l)| l).collect();
    let span = lefts.iter().cloned().fold(f32::MIN, f32::max)
        - lefts.iter().cloned().fold(f32::MAX, f32::min);
    assert!(span > 0.8, "across the view: {span} m");
    // The center region remembers it at about f*B / 1.2 m.
    let r = remembered(&m);
    assert!((r[1] - FB / 1.2).abs() < 1.0, "{r:?}");

    // Off: the same map leaves nothing.
    let mut off = memory_with(MemoryParams {
        floor_boundary: false,
        ..params()
    });
    off.observe(&view(&data));
    assert_eq!(off.cells().count(), 0);
}

#[test]
fn open_floor_and_a_floor_seen_beyond_a_gap_infer_nothing() {
    // Floor to the horizon: it ends beyond the range.
    let mut m = memory();
    m.observe(&view(&render(&[], true)));
    assert_eq!(m.cells().count(), 0);

    // A floor with an invalid band (a plain rug) and more floor beyond it: the floor does
    // not end at the rug.
    let mut data = render(&[Panel::wall(2.5)], true);
    let g = geometry();
    for y in 0..H {
        let z = g.focal_px * g.height_m / (y as f32 - g.cy);
        if (y as f32) > g.cy && (0.9..1.3).contains(&z) {
            for x in 0..W {
                data[y * W + x] = INVALID;
            }
        }
    }
    let mut m = memory();
    m.observe(&view(&data));
    for (forward, _) in cells_ahead(&m) {
        assert!(
            forward > 2.3,
            "only the wall at 2.5 m, got a cell at {forward} m"
        );
    }
}

#[test]
fn a_stereo_floor_end_the_floors_appearance_sees_past_is_no_obstacle() {
    use avoid::floor::FloorEnd::{At, Open, Unknown};
    // Dim light: the floor's faint grain matches up to 0.6 m and not beyond; nothing
    // stands there. Stereo alone reads a plain wall where the floor gives way to nothing.
    let mut faded = render(&[], true);
    let g = geometry();
    for y in 0..H {
        let z = g.focal_px * g.height_m / (y as f32 - g.cy);
        if (y as f32) <= g.cy || z > 0.6 {
            faded[y * W..(y + 1) * W].fill(INVALID);
        }
    }
    let nearest = |m: &ObstacleMemory| {
        cells_ahead(m)
            .iter()
            .map(|&(forward, _)| forward)
            .fold(f32::INFINITY, f32::min)
    };
    let mut m = memory();
    m.observe(&view(&faded));
    assert!(
        (0.5..0.75).contains(&nearest(&m)),
        "stereo alone: {}",
        nearest(&m)
    );
    // The appearance sees the floor run on (to its range, or to a wall at 1.5 m): nothing.
    for past in [Open, At(1.5)] {
        let mut m = memory();
        m.observe_with_floor(&view(&faded), &ends(0, 0, 0.0, past), 1);
        let cells: Vec<_> = cells_ahead(&m).into_iter().filter(|c| c.0 < 1.4).collect();
        assert!(cells.is_empty(), "{past:?}: {cells:?}");
    }
    // It cannot tell (a wall that looks like the floor), or it ends the floor there too:
    // the end stands, and both sensors agreeing confirm it at once.
    for (there, confirmed) in [(Unknown, false), (At(0.58), true)] {
        let mut m = memory_with(MemoryParams::default());
        m.observe_with_floor(&view(&faded), &ends(0, 0, 0.0, there), 1);
        assert!((0.5..0.75).contains(&nearest(&m)), "{there:?}");
        assert_eq!(remembered(&m)[1] > 0.0, confirmed, "{there:?}");
    }
}

#[test]
fn confirmation_waits_for_a_second_frame() {
    // The default: a cell is stored from the first frame but reported from the second, so
    // a single frame's phantom turns nothing.
    let data = render(&[Panel::wall(1.0)], true);
    let mut m = memory_with(MemoryParams::default());
    m.observe(&view(&data));
    assert!(m.cells().count() > 0, "stored");
    assert_eq!(remembered(&m), [-1.0; 3], "not reported yet");
    m.advance(Speeds::STOP, 0.1);
    m.observe(&view(&data));
    assert!((FB / remembered(&m)[1] - 1.025).abs() < 1e-3);
    // Faded and seen again: one frame is not enough again.
    for _ in 0..50 {
        m.advance(Speeds::STOP, 0.1);
    }
    assert_eq!(m.cells().count(), 0);
    m.observe(&view(&data));
    assert_eq!(remembered(&m), [-1.0; 3]);
}

/// Floor ends for the 80-column map sampled at every column: `At(z)` on columns
/// `from..to`, `rest` elsewhere.
fn ends(
    from: usize,
    to: usize,
    z: f32,
    rest: avoid::floor::FloorEnd,
) -> Vec<avoid::floor::FloorEnd> {
    (0..W)
        .map(|c| {
            if (from..to).contains(&c) {
                avoid::floor::FloorEnd::At(z)
            } else {
                rest
            }
        })
        .collect()
}

#[test]
fn where_the_floor_ends_by_appearance_is_an_obstacle_and_before_it_is_free() {
    use avoid::floor::FloorEnd::{Open, Unknown};
    let nothing = vec![INVALID; W * H];
    // A plain wall 1 m ahead from just left of the middle to the right edge of the view,
    // open floor left of it.
    let mut m = memory();
    m.observe_with_floor(&view(&nothing), &ends(36, 80, 1.0, Open), 1);
    let r = remembered(&m);
    assert!((FB / r[1] - 1.025).abs() < 0.03, "{r:?}");
    let near = m.nearest_floor_m(H);
    let ahead = m.free_along(0.0, near, 3.0);
    assert!(
        (0.9..1.0).contains(&ahead),
        "free ahead up to the wall: {ahead}"
    );
    // The most free ground is left of the wall (of 32 directions 11.25 degrees apart;
    // the view spans +-26.6 degrees, and the robot's corridor must fit in it).
    let (angle, free) = m.freest(32, near, 3.0);
    assert!(
        (angle - 11.25f32.to_radians()).abs() < 1e-4,
        "{angle} {free}"
    );
    assert!(free > 2.0, "{free}");

    // One column is not enough to make a cell (a single odd column is noise).
    let mut m = memory();
    m.observe_with_floor(&view(&nothing), &ends(40, 41, 1.0, Open), 1);
    assert_eq!(m.cells().count(), 0);

    // Unknown columns say nothing: no cell, and no ground known free.
    let mut m = memory();
    m.observe_with_floor(&view(&nothing), &ends(0, 0, 1.0, Unknown), 1);
    assert_eq!(m.cells().count(), 0);
    assert!(m.free_along(0.0, near, 3.0) <= near + 0.05);
}

#[test]
fn stereo_floor_overrules_appearance_a_rug_is_no_wall() {
    // The stereo map sees floor disparities all the way (a textured rug lies there); the
    // appearance says the floor ends at 1 m (the rug looks unlike the floor): no obstacle.
    let floor = render(&[], true);
    let mut m = memory();
    m.observe_with_floor(
        &view(&floor),
        &ends(0, W, 0.6, avoid::floor::FloorEnd::Open),
        1,
    );
    assert_eq!(m.cells().count(), 0);
    assert_eq!(remembered(&m), [-1.0; 3]);
}

#[test]
fn stereo_and_appearance_agreeing_confirm_at_once() {
    // The default settings (confirmation on): a textured wall at 1 m that the appearance
    // also ends the floor at is reported from its first frame; either alone waits.
    let wall = render(&[Panel::wall(1.0)], true);
    // (In the same cell as the stereo points, 1.0 to 1.05 m.)
    let at_wall = ends(0, W, 1.02, avoid::floor::FloorEnd::Open);
    let mut m = memory_with(MemoryParams::default());
    m.observe(&view(&wall));
    assert_eq!(remembered(&m), [-1.0; 3], "stereo alone waits");
    let mut m = memory_with(MemoryParams::default());
    m.observe_with_floor(&view(&vec![INVALID; W * H]), &at_wall, 1);
    assert_eq!(remembered(&m), [-1.0; 3], "appearance alone waits");
    let mut m = memory_with(MemoryParams::default());
    m.observe_with_floor(&view(&wall), &at_wall, 1);
    assert!(remembered(&m)[1] > 0.0, "both: confirmed at once");
}

#[test]
fn confirmation_needs_frames_in_a_row() {
    // Seen, not seen, seen: a phantom that noise put in the same cell twice is not
    // confirmed; seen twice in a row it is.
    let wall = render(&[Panel::wall(1.0)], true);
    let floor = render(&[], true);
    let mut m = memory_with(MemoryParams::default());
    for (k, map) in [&wall, &floor, &wall].into_iter().enumerate() {
        m.observe(&view(map));
        assert_eq!(remembered(&m), [-1.0; 3], "frame {k}");
        m.advance(Speeds::STOP, 0.1);
    }
    m.observe(&view(&wall));
    assert!(remembered(&m)[1] > 0.0);
}
