//! Each post-processing step shown on a case built to need it.

use stereo::synthetic::{Layer, Pair, Scene, slanted_plane};
use stereo::{
    Cost, DisparityMap, DisparityRange, GrayImage, MatchParams, Matcher, Mode, PostParams, Speckle,
    Subpixel, Window,
};

fn run(left: &GrayImage, right: &GrayImage, params: MatchParams) -> DisparityMap {
    let (w, h) = (left.width(), left.height());
    let mut m = Matcher::new(params, w, h).unwrap();
    let mut out = DisparityMap::new(w, h);
    m.compute(&left.view(), &right.view(), &mut out).unwrap();
    out
}

fn params(cost: Cost, win: u32, nd: u32, post: PostParams) -> MatchParams {
    MatchParams {
        cost,
        window: Window::new(win).unwrap(),
        range: DisparityRange::new(0, nd).unwrap(),
        mode: Mode::Dense,
        post,
        ..Default::default()
    }
}

/// Share of the pixels picked by `pick(x, y)` for which `test(d)` holds.
fn share(
    map: &DisparityMap,
    pick: impl Fn(usize, usize) -> bool,
    test: impl Fn(Option<f32>) -> bool,
) -> f64 {
    let (mut n, mut hit) = (0, 0);
    for y in 0..map.height() {
        for x in 0..map.width() {
            if pick(x, y) {
                n += 1;
                hit += test(map.get(x, y)) as usize;
            }
        }
    }
    assert!(n > 0);
    hit as f64 / n as f64
}

#[test]
fn lr_check_invalidates_the_occluded_strip() {
    let p: Pair = Scene {
        width: 140,
        height: 60,
        background: 2,
        layers: vec![Layer {
            x0: 60,
            y0: 0,
            x1: 110,
            y1: 60,
            disparity: 14,
        }],
        seed: 11,
    }
    .render();
    let w = p.left.width();
    let occluded = |x: usize, y: usize| x >= 30 && !p.visible_in_right[y * w + x];
    let seen =
        |x: usize, y: usize| x >= 30 && !(44..=66).contains(&x) && p.visible_in_right[y * w + x];
    let plain = run(
        &p.left,
        &p.right,
        params(Cost::Sad, 7, 20, PostParams::default()),
    );
    let checked = run(
        &p.left,
        &p.right,
        params(
            Cost::Sad,
            7,
            20,
            PostParams {
                lr_check: Some(1),
                ..Default::default()
            },
        ),
    );
    assert!(
        share(&plain, occluded, |d| d.is_some()) > 0.99,
        "without the check occluded pixels get a value"
    );
    let invalid = share(&checked, occluded, |d| d.is_none());
    assert!(
        invalid > 0.8,
        "LR check invalidated only {invalid:.2} of the occluded strip"
    );
    let kept = share(&checked, seen, |d| d.is_some());
    assert!(
        kept > 0.95,
        "LR check removed {:.2} of visible pixels",
        1.0 - kept
    );
}

#[test]
fn uniqueness_rejects_periodic_texture() {
    // Left half: vertical stripes of period 8; right half: unique random texture. Everything
    // at disparity 5. Faint noise on the left view only keeps the best cost above zero, so
    // the periodic candidates d, d + 8, d + 16 tie exactly and above zero.
    let (w, h, d) = (160, 40, 5usize);
    let hash = |x: usize, y: usize, s: u32| {
        ((x as u32).wrapping_mul(2654435761) ^ (y as u32).wrapping_mul(40503) ^ s)
            .wrapping_mul(2246822519)
            >> 24
    };
    let surface = |u: usize, y: usize, s: u32| -> u8 {
        if u < 80 {
            if u % 8 < 4 { 190 } else { 60 }
        } else {
            hash(u, y, 7) as u8
        }
        .saturating_add(if s == 1 { (hash(u, y, s) % 3) as u8 } else { 0 })
    };
    let left: Vec<u8> = (0..w * h).map(|i| surface(i % w, i / w, 1)).collect();
    let right: Vec<u8> = (0..w * h).map(|i| surface(i % w + d, i / w, 2)).collect();
    let (l, r) = (
        GrayImage::from_vec(w, h, left).unwrap(),
        GrayImage::from_vec(w, h, right).unwrap(),
    );
    let periodic = |x: usize, _y: usize| (30..70).contains(&x);
    let random = |x: usize, _y: usize| (100..150).contains(&x);
    let plain = run(&l, &r, params(Cost::Sad, 7, 24, PostParams::default()));
    let unique = run(
        &l,
        &r,
        params(
            Cost::Sad,
            7,
            24,
            PostParams {
                uniqueness: 10,
                ..Default::default()
            },
        ),
    );
    assert!(share(&plain, periodic, |d| d.is_some()) > 0.99);
    let rejected = share(&unique, periodic, |d| d.is_none());
    assert!(
        rejected > 0.9,
        "uniqueness rejected only {rejected:.2} of the stripes"
    );
    let kept = share(&unique, random, |v| v == Some(d as f32));
    assert!(
        kept > 0.9,
        "uniqueness kept only {kept:.2} of the unique texture"
    );
}

#[test]
fn texture_threshold_invalidates_a_flat_patch_and_widening_fills_it() {
    let p = Scene {
        width: 160,
        height: 50,
        background: 6,
        layers: vec![],
        seed: 3,
    }
    .render();
    // Paint the same flat patch on the surface in both views (left x in 60..90).
    let (w, h, d) = (160, 50, 6);
    let (mut l, mut r) = (p.left.clone(), p.right.clone());
    for y in 0..h {
        for x in 60..90 {
            l.as_bytes_mut()[y * w + x] = 128;
            r.as_bytes_mut()[y * w + x - d] = 128;
        }
    }
    let patch = |x: usize, y: usize| (64..86).contains(&x) && (4..h - 4).contains(&y);
    let thr = PostParams {
        texture_threshold: 8.0,
        ..Default::default()
    };
    let cut = run(&l, &r, params(Cost::Sad, 7, 16, thr));
    let invalid = share(&cut, patch, |v| v.is_none());
    assert!(
        invalid > 0.9,
        "texture threshold invalidated only {invalid:.2} of the patch"
    );
    let widened = run(
        &l,
        &r,
        params(Cost::Sad, 7, 16, PostParams { widen: 8, ..thr }),
    );
    let right = share(&widened, patch, |v| v == Some(d as f32));
    assert!(
        right > 0.9,
        "x-widening recovered only {right:.2} of the patch"
    );
}

#[test]
fn speckle_filter_removes_a_planted_speckle() {
    let p = Scene {
        width: 100,
        height: 60,
        background: 3,
        layers: vec![Layer {
            x0: 50,
            y0: 25,
            x1: 55,
            y1: 30,
            disparity: 15,
        }],
        seed: 9,
    }
    .render();
    let speck = |x: usize, y: usize| (51..54).contains(&x) && (26..29).contains(&y);
    let plain = run(
        &p.left,
        &p.right,
        params(Cost::Sad, 3, 20, PostParams::default()),
    );
    assert!(
        share(&plain, speck, |v| v == Some(15.0)) > 0.99,
        "the speckle is there to remove"
    );
    let sp = Speckle {
        max_size: 50,
        max_diff: 1.0,
    };
    let filtered = run(
        &p.left,
        &p.right,
        params(
            Cost::Sad,
            3,
            20,
            PostParams {
                speckle: Some(sp),
                ..Default::default()
            },
        ),
    );
    assert!(share(&filtered, speck, |v| v.is_none()) > 0.99);
    let background = |x: usize, y: usize| x > 25 && !(40..=65).contains(&x) && y > 2 && y < 57;
    assert!(share(&filtered, background, |v| v == Some(3.0)) > 0.95);
}

#[test]
fn subpixel_fit_is_within_a_fifth_of_a_pixel_on_a_slanted_plane() {
    let p = slanted_plane(200, 40, 4.0, 0.03, 5);
    let err = |map: &DisparityMap| {
        let (mut sum, mut n) = (0.0, 0);
        for y in 6..34 {
            for x in 30..190 {
                if let (Some(d), Some(t)) = (map.get(x, y), p.truth.get(x, y)) {
                    sum += (d - t).abs() as f64;
                    n += 1;
                }
            }
        }
        assert!(n > 4000);
        sum / n as f64
    };
    for kind in [Subpixel::Parabola, Subpixel::Equiangular] {
        let whole = err(&run(
            &p.left,
            &p.right,
            params(Cost::Ssd, 9, 16, PostParams::default()),
        ));
        let sub = err(&run(
            &p.left,
            &p.right,
            params(
                Cost::Ssd,
                9,
                16,
                PostParams {
                    subpixel: kind,
                    ..Default::default()
                },
            ),
        ));
        assert!(sub < 0.2, "{kind:?}: mean error {sub:.3} px");
        assert!(
            sub < whole * 0.8,
            "{kind:?}: {sub:.3} px is not better than integer {whole:.3} px"
        );
    }
}
