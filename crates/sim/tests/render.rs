mod common;

use common::*;
use proptest::prelude::*;
use sim::rng::SplitMix64;
use sim::{CameraRig, Pose, Rendered, Renderer};
use stereo::{DisparityMap, DisparityRange, ImageView, MatchParams, Matcher};

#[test]
fn camera_defaults() {
    let r = CameraRig::default();
    assert!((r.focal_px() - 277.128).abs() < 1e-3, "{}", r.focal_px());
    assert_eq!(r.cx(), 159.5);
    assert_eq!(r.cy(), 119.5);
    assert!((r.disparity_at(r.fb() / 10.0) - 10.0).abs() < 1e-9);
}

/// A fronto-parallel wall at a depth giving exactly 10 px of disparity: the truth is
/// f B / Z everywhere on it, and the right view is the left one shifted by 10 px.
#[test]
fn wall_at_known_depth_gives_analytic_disparity_and_same_texture() {
    let rig = CameraRig::default();
    let depth = rig.fb() / 10.0;
    let world = wall_world(depth, "[cameras]\nnoise_sigma = 0\n");
    let mut r = Renderer::new(&world, rig).unwrap();
    let out = r.render(&Pose::default(), 1);
    let (w, _h) = (out.width, out.height);
    // Rows 60..110 are on the wall (it is 3 m tall; the horizon is row 119.5).
    let mut diff = [0.0f64; 3];
    let mut n = 0;
    for y in 60..110 {
        for x in 20..w - 20 {
            let gt = out.disparity[y * w + x];
            assert!((gt - 10.0).abs() < 1e-3, "gt {gt} at ({x}, {y})");
            let l = out.left[y * w + x] as f64;
            for (k, d) in [9usize, 10, 11].iter().enumerate() {
                diff[k] += (l - out.right[y * w + x - d] as f64).abs();
            }
            n += 1;
        }
    }
    let mean: Vec<f64> = diff.iter().map(|d| d / n as f64).collect();
    assert!(mean[1] < 0.6, "shift 10 differs by {} on average", mean[1]);
    assert!(
        mean[0] > 4.0 * mean[1].max(0.5) && mean[2] > 4.0 * mean[1].max(0.5),
        "{mean:?}"
    );
    // The floor's truth grows towards the bottom; the background above the wall is 0.
    assert!(out.disparity[(h(&out) - 1) * w + w / 2] > 60.0);
}

fn h(r: &sim::Rendered) -> usize {
    r.height
}

#[test]
fn right_gain_and_offset_are_applied() {
    let rig = CameraRig::default();
    let depth = rig.fb() / 10.0;
    let world = wall_world(
        depth,
        "[cameras]\nnoise_sigma = 0\nright_gain = 0.7\nright_offset = 25\n",
    );
    let out = Renderer::new(&world, rig)
        .unwrap()
        .render(&Pose::default(), 1);
    let w = out.width;
    let mut worst = 0.0f64;
    for y in 60..110 {
        for x in 20..w - 20 {
            let l = out.left[y * w + x] as f64;
            let r = out.right[y * w + x - 10] as f64;
            worst = worst.max((0.7 * l + 25.0 - r).abs());
        }
    }
    assert!(worst <= 1.5, "worst {worst}");
}

#[test]
fn sensor_noise_has_the_configured_sigma() {
    let rig = CameraRig::default();
    let world = wall_world(1.0, "[cameras]\nnoise_sigma = 4\n");
    let clean = wall_world(1.0, "[cameras]\nnoise_sigma = 0\n");
    let a = Renderer::new(&world, rig)
        .unwrap()
        .render(&Pose::default(), 5);
    let b = Renderer::new(&clean, rig)
        .unwrap()
        .render(&Pose::default(), 5);
    let n = a.left.len() as f64;
    let var: f64 = a
        .left
        .iter()
        .zip(&b.left)
        .map(|(&x, &y)| (x as f64 - y as f64).powi(2))
        .sum::<f64>()
        / n;
    assert!((var.sqrt() - 4.0).abs() < 0.4, "sigma {}", var.sqrt());
}

fn balanced(max: u32) -> MatchParams {
    MatchParams {
        range: DisparityRange::new(0, max).unwrap(),
        ..stereo::method::Preset::Balanced.params()
    }
}

/// Bad-2 of the balanced matcher against the renderer's truth, over pixels with truth
/// (not the background), in range, away from the left `max` columns and the borders.
fn bad2(world: &sim::World, pose: Pose, max: u32) -> f64 {
    let rig = CameraRig::default();
    let out = Renderer::new(world, rig).unwrap().render(&pose, 9);
    let (w, h) = (out.width, out.height);
    let left = ImageView::new(&out.left, w, h, w).unwrap();
    let right = ImageView::new(&out.right, w, h, w).unwrap();
    let mut m = Matcher::new(balanced(max), w, h).unwrap();
    let mut disp = DisparityMap::new(w, h);
    m.compute(&left, &right, &mut disp).unwrap();
    let (mut bad, mut n) = (0usize, 0usize);
    let border = 6;
    for y in border..h - border {
        for x in max as usize..w - border {
            let gt = out.disparity[y * w + x];
            if gt <= 0.0 || gt >= max as f32 - 1.0 {
                continue;
            }
            n += 1;
            let d = disp.get(x, y).unwrap();
            if !stereo::is_valid(d) || (d - gt).abs() > 2.0 {
                bad += 1;
            }
        }
    }
    if std::env::var("SIM_DEBUG").is_ok() {
        for band in 0..12 {
            let (mut b2, mut n2, mut inv) = (0, 0, 0);
            for y in (band * 20).max(border)..((band + 1) * 20).min(h - border) {
                for x in max as usize..w - border {
                    let gt = out.disparity[y * w + x];
                    if gt <= 0.0 || gt >= max as f32 - 1.0 {
                        continue;
                    }
                    n2 += 1;
                    let d = disp.get(x, y).unwrap();
                    if !stereo::is_valid(d) {
                        inv += 1;
                    }
                    if !stereo::is_valid(d) || (d - gt).abs() > 2.0 {
                        b2 += 1;
                    }
                }
            }
            eprintln!(
                "rows {}..{}: n {n2} bad {b2} invalid {inv}",
                band * 20,
                band * 20 + 20
            );
        }
    }
    assert!(n > 10_000, "only {n} pixels with truth");
    if std::env::var("SIM_DEBUG").is_ok() {
        eprintln!(
            "bad-2 {:.2}% over {n} pixels",
            100.0 * bad as f64 / n as f64
        );
    }
    bad as f64 / n as f64
}

#[test]
fn matcher_agrees_with_truth_on_a_textured_scene() {
    let world = sim::worlds::load("room").unwrap().unwrap();
    let b = bad2(&world, world.start, 80);
    assert!(b < 0.05, "bad-2 {:.2}%", b * 100.0);
    // A closer, oblique view of the textured box and walls.
    let b = bad2(
        &world,
        Pose {
            x: 0.8,
            y: -0.5,
            heading: 0.9,
        },
        80,
    );
    assert!(b < 0.05, "bad-2 {:.2}%", b * 100.0);
}

#[test]
fn bundled_worlds_show_what_they_are_for() {
    let rig = CameraRig::default();
    let view = |name: &str| {
        let w = sim::worlds::load(name).unwrap().unwrap();
        Renderer::new(&w, rig).unwrap().render(&w.start, 3)
    };
    // blank-wall: the middle of the view is one grey level plus sensor noise.
    let b = view("blank-wall");
    let px: Vec<f64> = (60..100)
        .flat_map(|y| (140..180).map(move |x| (x, y)))
        .map(|(x, y)| b.left[y * b.width + x] as f64)
        .collect();
    let mean = px.iter().sum::<f64>() / px.len() as f64;
    let sd = (px.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / px.len() as f64).sqrt();
    assert!(sd < 2.5, "blank wall sd {sd}");
    // pole: a few columns in the middle are much nearer than the wall behind (the left
    // camera is 3 cm left of the pole's line: it appears f * 0.03 / 1.49 = 5.6 px right of
    // the centre).
    let p = view("pole");
    let row = 80 * p.width;
    let near: Vec<usize> = (0..p.width)
        .filter(|&x| p.disparity[row + x] > 9.0)
        .collect();
    assert!(!near.is_empty() && near.len() <= 5, "{near:?}");
    assert!(near.iter().all(|&x| (162..=169).contains(&x)), "{near:?}");
    // mismatch: the right image is 0.7 x left + 25 (compare the image means, which the
    // small shift between the views hardly changes).
    let m = view("mismatch");
    let avg = |v: &[u8]| v.iter().map(|&x| x as f64).sum::<f64>() / v.len() as f64;
    let (l, r) = (avg(&m.left), avg(&m.right));
    assert!(
        (r - (0.7 * l + 25.0)).abs() < 2.0,
        "left mean {l}, right mean {r}"
    );
}

/// The same images and the same truth, bit for bit.
fn same(a: &Rendered, b: &Rendered) -> bool {
    a.left == b.left
        && a.right == b.right
        && a.disparity
            .iter()
            .map(|d| d.to_bits())
            .eq(b.disparity.iter().map(|d| d.to_bits()))
}

#[test]
fn the_grid_renders_every_bundled_world_as_testing_every_object_does() {
    for name in sim::worlds::names() {
        let w = sim::worlds::load(name).unwrap().unwrap();
        let e = w.extent();
        let mut r = Renderer::new(&w, CameraRig::default()).unwrap();
        let mut g = SplitMix64::new(7);
        for k in 0..6 {
            let mut u = |lo: f64, hi: f64| lo + (hi - lo) * g.next_f64();
            let pose = if k == 0 {
                w.start
            } else {
                Pose {
                    x: u(e.min[0], e.max[0]),
                    y: u(e.min[1], e.max[1]),
                    heading: u(-4.0, 4.0),
                }
            };
            assert!(
                same(&r.render(&pose, k), &r.render_reference(&pose, k)),
                "{name} at {pose}"
            );
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    /// On random worlds, camera pairs (odd sizes, cameras above everything) and poses
    /// (some far outside the world, where every object is tested anyway), the grid gives
    /// the same frames.
    #[test]
    fn the_grid_renders_random_worlds_as_testing_every_object_does(
        objects in objects(12.0, 60),
        size in (8usize..60, 8usize..45),
        hfov_deg in 20.0..150.0f64,
        height_m in prop_oneof![0.02..0.5f64, 1.0..4.0f64],
        poses in proptest::collection::vec((-1.5..1.5f64, -1.5..1.5f64, -4.0..4.0f64), 1..4),
    ) {
        let w = random_world(&objects);
        let e = w.extent();
        let rig = CameraRig { width: size.0, height: size.1, hfov_deg, height_m, ..CameraRig::default() };
        let mut r = Renderer::new(&w, rig).unwrap();
        for (k, &(x, y, heading)) in poses.iter().enumerate() {
            // -1..1 spans the world; beyond that, up to half its size again outside it.
            let at = |v: f64, lo: f64, hi: f64| (lo + hi) / 2.0 + v * (hi - lo + 1.0) / 2.0;
            let pose = Pose { x: at(x, e.min[0], e.max[0]), y: at(y, e.min[1], e.max[1]), heading };
            prop_assert!(same(&r.render(&pose, k as u64), &r.render_reference(&pose, k as u64)), "at {pose}");
        }
    }
}
