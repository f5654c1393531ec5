//! The segmentation-guided fill: the fast segmentation and the whole stage equal the naive
//! references bit for bit on odd sizes and padded strides, and the stage keeps its promises
//! (measured pixels untouched, nothing from noise, planes recovered, a depth discontinuity
//! refused, values inside the range).

use proptest::prelude::*;
use stereo::segment::{SegmentFill, SegmentParams, Segmenter};
use stereo::synthetic::{Layer, Scene};
use stereo::{
    CensusWindow, Confidence, Cost, DisparityMap, DisparityRange, GrayImage, ImageView,
    MatchParams, Matcher, Mode, PostParams, Speckle, Subpixel, Window, is_valid, reference,
};

mod common;

/// A well-mixed hash for test pictures.
fn hash(a: usize, b: usize, seed: u32) -> u32 {
    let mut h = (a as u32).wrapping_mul(0x9E37_79B9) ^ (b as u32).wrapping_mul(0x85EB_CA6B) ^ seed;
    h ^= h >> 15;
    h = h.wrapping_mul(0x2C1B_3C6D);
    h ^ (h >> 13)
}

/// A picture of flat blocks (sides `block`) of random levels, with noise of amplitude
/// `noise` on top: segments to find, and ties in the edge weights.
fn blocks(w: usize, h: usize, pad: usize, block: usize, noise: u32, seed: u32) -> Vec<u8> {
    let mut v = vec![0u8; (w + pad) * h];
    for y in 0..h {
        for x in 0..w {
            let level = hash(x / block, y / block, seed) % 200;
            let n = if noise > 0 {
                hash(x, y, seed ^ 1) % (noise + 1)
            } else {
                0
            };
            v[y * (w + pad) + x] = (level + n) as u8;
        }
    }
    v
}

/// A map of planes, one per block of the picture (`d = a x + b y + c`), with some pixels
/// invalid and some off their plane: something to fit, something to refuse.
fn planar_map(
    w: usize,
    h: usize,
    block: usize,
    holes: u32,
    outliers: u32,
    seed: u32,
) -> DisparityMap {
    let mut m = DisparityMap::new(w, h);
    for y in 0..h {
        for x in 0..w {
            let (bx, by) = (x / block, y / block);
            let r = hash(x, y, seed ^ 7) % 100;
            if r < holes {
                continue;
            }
            let c = (hash(bx, by, seed ^ 3) % 20) as f32;
            let a = (hash(bx, by, seed ^ 4) % 5) as f32 / 20.0 - 0.1;
            let b = (hash(bx, by, seed ^ 5) % 5) as f32 / 20.0 - 0.1;
            let mut d = (c + a * x as f32 + b * y as f32).max(0.0);
            if r < holes + outliers {
                d = (hash(x, y, seed ^ 9) % 24) as f32;
            }
            m.as_mut_slice()[y * w + x] = d;
        }
    }
    m
}

fn bits(m: &DisparityMap) -> Vec<u32> {
    m.as_slice().iter().map(|d| d.to_bits()).collect()
}

fn params() -> impl Strategy<Value = SegmentParams> {
    (
        (0u32..600, 1u32..8, 0u32..4),
        (
            prop_oneof![Just(1.0f32), 0.0f32..1.0],
            3u32..12,
            0.3f32..1.0,
        ),
        (0.3f32..2.0, 1u32..24, 0u32..3),
    )
        .prop_map(
            |((k, min_size, reach), (max_measured, min_inliers, min_share), (tol, it, margin))| {
                SegmentParams {
                    k,
                    min_size,
                    reach,
                    max_measured,
                    min_inliers,
                    min_share,
                    tolerance: tol,
                    iterations: it,
                    margin,
                }
            },
        )
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(common::cases(300)))]

    /// The union-find segmentation gives the reference's partition, numbered the same way
    /// (by first pixel), on odd sizes and padded strides.
    #[test]
    fn segmentation_equals_reference(
        w in 1usize..41, h in 1usize..31, pad in 0usize..3, block in 1usize..9,
        noise in 0u32..12, seed in any::<u32>(), k in 0u32..2000, min_size in 1u32..20,
    ) {
        let data = blocks(w, h, pad, block, noise, seed);
        let view = ImageView::new(&data, w, h, w + pad).unwrap();
        let mut s = Segmenter::new(w, h).unwrap();
        let count = s.segment(&view, k, min_size).unwrap();
        let want = reference::segment(&view, k, min_size);
        let got: Vec<u32> = (0..w * h).map(|i| s.label_at(i % w, i / w)).collect();
        prop_assert_eq!(&got, &want);
        prop_assert_eq!(count, *want.iter().max().unwrap() as usize + 1);
        // Again through the same scratch.
        prop_assert_eq!(s.segment(&view, k, min_size).unwrap(), count);
    }

    /// The whole stage equals the reference: the map bit for bit and every confidence.
    #[test]
    fn stage_equals_reference(
        w in 1usize..41, h in 1usize..31, pad in 0usize..3, block in 2usize..12,
        noise in 0u32..6, holes in 0u32..90, outliers in 0u32..30, seed in any::<u32>(),
        p in params(), nd in 1u32..40,
    ) {
        let data = blocks(w, h, pad, block, noise, seed);
        let view = ImageView::new(&data, w, h, w + pad).unwrap();
        let input = planar_map(w, h, block, holes, outliers, seed);
        let range = DisparityRange::new(0, nd).unwrap();
        let mut stage = SegmentFill::new(p, range, w, h).unwrap();
        let mut got = input.clone();
        let mut confidence = vec![Confidence::Invalid; w * h];
        let filled = stage.apply(&view, &mut got, &mut confidence).unwrap();
        let mut want = input.clone();
        let want_conf = reference::segment_fill(&p, range, &view, &mut want);
        prop_assert_eq!(bits(&got), bits(&want));
        prop_assert_eq!(&confidence, &want_conf);
        prop_assert_eq!(filled, confidence.iter().filter(|c| **c == Confidence::Filled).count());
        // The promises, whatever the input: measured pixels keep their bits, filled ones
        // were invalid and hold a value inside the range.
        for (i, (&c, (&before, &after))) in
            confidence.iter().zip(input.as_slice().iter().zip(got.as_slice())).enumerate()
        {
            match c {
                Confidence::Measured => prop_assert_eq!(before.to_bits(), after.to_bits(), "{}", i),
                Confidence::Filled => {
                    prop_assert!(!is_valid(before));
                    prop_assert!(after >= 0.0 && after <= (nd - 1) as f32, "{} {}", i, after);
                }
                Confidence::Invalid => prop_assert!(!is_valid(before) && !is_valid(after)),
                Confidence::HoleFilled => prop_assert!(false, "the stage does not fill holes"),
            }
        }
    }

    /// Pure noise (no plane) fills nothing: valid pixels spread over 48 disparities agree
    /// with no plane for 90% of the samples.
    #[test]
    fn noise_is_not_filled(
        w in 20usize..80, h in 20usize..60, density in 20u32..90, seed in any::<u32>(),
        flat in any::<bool>(),
    ) {
        let img: Vec<u8> = if flat {
            vec![128; w * h]
        } else {
            blocks(w, h, 0, 16, 3, seed)
        };
        let mut map = DisparityMap::new(w, h);
        for (i, d) in map.as_mut_slice().iter_mut().enumerate() {
            if hash(i, 0, seed) % 100 < density {
                *d = (hash(i, 1, seed) % 4800) as f32 / 100.0;
            }
        }
        let range = DisparityRange::new(0, 48).unwrap();
        let mut stage = SegmentFill::new(SegmentParams::default(), range, w, h).unwrap();
        let mut confidence = vec![Confidence::Invalid; w * h];
        let view = ImageView::new(&img, w, h, w).unwrap();
        prop_assert_eq!(stage.apply(&view, &mut map, &mut confidence).unwrap(), 0);
    }
}

/// Textureless rectangles with textured rims on a textured background, each a slanted
/// plane in front of the background's; the map holds
/// the truth (plus a little noise) on the textured pixels only, as a matcher with a texture
/// threshold leaves it. Returns the image, the map and the truth.
fn patches(
    rects: &[(usize, usize, usize, usize, [f32; 3])],
) -> (GrayImage, DisparityMap, DisparityMap) {
    let (w, h) = (160, 120);
    let mut img = vec![0u8; w * h];
    let mut map = DisparityMap::new(w, h);
    let mut truth = DisparityMap::new(w, h);
    for y in 0..h {
        for x in 0..w {
            let i = y * w + x;
            let inside = rects
                .iter()
                .enumerate()
                .find(|(_, r)| x >= r.0 && x < r.1 && y >= r.2 && y < r.3);
            // Background: the plane d = 6 + x / 40, textured with bright 4x4 blocks, which
            // stand apart from the dark flat patches (pure pixel noise would leave FH
            // specks that the smallest-segment pass merges into the patches).
            let (mut t, mut textured) = (6.0 + x as f32 / 40.0, true);
            let texture = |s| (150 + hash(x / 4, y / 4, s) % 106) as u8;
            img[i] = texture(5);
            if let Some((k, r)) = inside {
                t = r.4[0] * x as f32 + r.4[1] * y as f32 + r.4[2];
                // A textured rim wider than the samples' reach (4 pixels), then flat grey.
                let rim = x < r.0 + 6 || x + 6 >= r.1 || y < r.2 + 6 || y + 6 >= r.3;
                textured = rim;
                img[i] = if rim { texture(6) } else { 40 + 30 * k as u8 };
            }
            truth.as_mut_slice()[i] = t;
            if textured {
                let noise = (hash(x, y, 8) % 41) as f32 / 100.0 - 0.2;
                map.as_mut_slice()[i] = t + noise;
            }
        }
    }
    (GrayImage::from_vec(w, h, img).unwrap(), map, truth)
}

#[test]
fn textureless_planes_are_recovered() {
    let rects = [
        (10, 70, 10, 60, [0.05, 0.0, 20.0]),
        (90, 150, 20, 100, [-0.04, 0.03, 30.0]),
        (20, 75, 70, 112, [0.0, -0.05, 25.0]),
    ];
    let (img, mut map, truth) = patches(&rects);
    let (w, h) = (img.width(), img.height());
    let before = map.clone();
    let range = DisparityRange::new(0, 48).unwrap();
    let mut stage = SegmentFill::new(SegmentParams::default(), range, w, h).unwrap();
    let mut confidence = vec![Confidence::Invalid; w * h];
    let filled = stage.apply(&img.view(), &mut map, &mut confidence).unwrap();
    let holes = before.as_slice().iter().filter(|d| !is_valid(**d)).count();
    assert!(
        filled as f64 > 0.9 * holes as f64,
        "filled {filled} of {holes} textureless pixels"
    );
    let mut worst = 0f32;
    for (i, c) in confidence.iter().enumerate() {
        if *c == Confidence::Filled {
            worst = worst.max((map.as_slice()[i] - truth.as_slice()[i]).abs());
        }
    }
    assert!(worst < 0.3, "a filled pixel is {worst} px off its plane");
}

#[test]
fn a_segment_between_two_depths_is_refused() {
    // One flat rectangle whose left half of the rim is at disparity 10 and right half at
    // 30: its samples come from two depths in equal shares, so no plane has 90% of them.
    let (img, mut map, _) = patches(&[(40, 120, 30, 90, [0.0, 0.0, 10.0])]);
    let w = img.width();
    let inside = |c: &[Confidence]| {
        (36..84)
            .flat_map(|y| (46..114).map(move |x| (x, y)))
            .filter(|&(x, y)| c[y * w + x] == Confidence::Filled)
            .count()
    };
    // At one depth the patch is filled: the refusal below is the discontinuity's.
    let range = DisparityRange::new(0, 48).unwrap();
    let mut one = map.clone();
    let mut stage = SegmentFill::new(SegmentParams::default(), range, w, img.height()).unwrap();
    let mut confidence = vec![Confidence::Invalid; w * img.height()];
    stage.apply(&img.view(), &mut one, &mut confidence).unwrap();
    assert!(
        inside(&confidence) > 3000,
        "one depth: {} filled",
        inside(&confidence)
    );
    for y in 30..90 {
        for x in 80..120 {
            if is_valid(map.as_slice()[y * w + x]) {
                map.as_mut_slice()[y * w + x] = 30.0;
            }
        }
    }
    stage.apply(&img.view(), &mut map, &mut confidence).unwrap();
    for y in 36..84 {
        for x in 46..114 {
            assert_eq!(
                confidence[y * w + x],
                Confidence::Invalid,
                "({x}, {y}) was filled across the discontinuity: {}",
                map.as_slice()[y * w + x]
            );
        }
    }
}

#[test]
fn a_plane_outside_the_range_is_not_filled() {
    // The plane's values inside the patch pass 47, the last disparity searched, right of
    // x = 105.
    let (img, mut map, _) = patches(&[(20, 140, 20, 100, [0.4, 0.0, 5.0])]);
    let (w, h) = (img.width(), img.height());
    let range = DisparityRange::new(0, 48).unwrap();
    let mut stage = SegmentFill::new(SegmentParams::default(), range, w, h).unwrap();
    let mut confidence = vec![Confidence::Invalid; w * h];
    stage.apply(&img.view(), &mut map, &mut confidence).unwrap();
    let filled: Vec<usize> = (0..w * h)
        .filter(|&i| confidence[i] == Confidence::Filled)
        .collect();
    assert!(!filled.is_empty(), "the part inside the range is filled");
    for i in filled {
        assert!(
            map.as_slice()[i] <= 47.0,
            "pixel {i}: {}",
            map.as_slice()[i]
        );
    }
    assert_eq!(
        confidence[60 * w + 50],
        Confidence::Filled,
        "0.4 * 50 + 5 = 25"
    );
    assert_eq!(
        confidence[60 * w + 130],
        Confidence::Invalid,
        "0.4 * 130 + 5 = 57"
    );
}

/// Through the matcher: a rendered scene with flat patches painted on a layer and on the
/// background, matched with the steering settings. The stage fills the flat patches, close
/// to the truth, and leaves the rest of the map as it was.
#[test]
fn the_matcher_fills_flat_patches_from_their_borders() {
    let p = Scene {
        width: 200,
        height: 120,
        background: 4,
        layers: vec![Layer {
            x0: 100,
            y0: 20,
            x1: 180,
            y1: 100,
            disparity: 14,
        }],
        seed: 21,
    }
    .render();
    let (w, h) = (200, 120);
    let (mut l, mut r) = (p.left.clone(), p.right.clone());
    // Flat patches fixed to the surfaces: one on the layer, one on the background.
    for (x0, x1, y0, y1, d, level) in [(115, 165, 35, 85, 14, 90u8), (20, 70, 30, 90, 4, 170)] {
        for y in y0..y1 {
            for x in x0..x1 {
                l.as_bytes_mut()[y * w + x] = level;
                r.as_bytes_mut()[y * w + x - d] = level;
            }
        }
    }
    let steer = |segments| MatchParams {
        cost: Cost::Census,
        census: CensusWindow::new(5, 5).unwrap(),
        window: Window::new(9).unwrap(),
        range: DisparityRange::new(0, 32).unwrap(),
        mode: Mode::Dense,
        post: PostParams {
            texture_threshold: 2.0,
            subpixel: Subpixel::Parabola,
            lr_check: Some(1),
            speckle: Some(Speckle {
                max_size: 100,
                max_diff: 1.0,
            }),
            segments,
            ..Default::default()
        },
        ..Default::default()
    };
    let run = |params: MatchParams| {
        let mut m = Matcher::new(params, w, h).unwrap();
        let mut out = DisparityMap::new(w, h);
        m.compute(&l.view(), &r.view(), &mut out).unwrap();
        (out, m.confidence().to_vec())
    };
    let (plain, plain_conf) = run(steer(None));
    let (filled, conf) = run(steer(Some(SegmentParams::default())));
    let patch = |x: usize, y: usize| (125..155).contains(&x) && (45..75).contains(&y);
    let (mut holes, mut recovered) = (0, 0);
    for y in 0..h {
        for x in 0..w {
            let i = y * w + x;
            let (a, b) = (plain.as_slice()[i], filled.as_slice()[i]);
            match conf[i] {
                Confidence::Measured => assert_eq!(a.to_bits(), b.to_bits()),
                Confidence::Filled => {
                    let t = p.truth.as_slice()[i];
                    assert!((b - t).abs() < 1.0, "({x}, {y}) filled {b}, truth {t}");
                }
                _ => {}
            }
            assert_eq!(plain_conf[i] == Confidence::Measured, is_valid(a));
            if patch(x, y) {
                holes += !is_valid(a) as usize;
                recovered += (conf[i] == Confidence::Filled) as usize;
            }
        }
    }
    assert!(
        holes > 800,
        "the patch is invalid without the stage ({holes})"
    );
    assert!(
        recovered as f64 > 0.9 * holes as f64,
        "filled {recovered} of {holes}"
    );
}
