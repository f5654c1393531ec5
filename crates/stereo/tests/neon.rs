//! The default kernels (NEON on aarch64, AVX2 on x86-64 CPUs that have it) against the
//! portable ones ([`Matcher::use_portable_kernels`]), bit for bit, on random images: SGM with
//! 4 and 8 paths (SAD and census, one-pixel and 5x5 windows, 16 to 128 disparities, several
//! penalties), dense SAD and census windows and grid blocks (SAD and census); the smaller
//! cases also against the naive reference.
//!
//! Only where a vector kernel exists: elsewhere (32-bit ARM) the default kernels are the
//! portable ones, and `fast_vs_reference` and `wide_kernels` hold them to the reference.
#![cfg(any(target_arch = "x86_64", target_arch = "aarch64"))]

use stereo::sgm::{Paths, SgmParams};
use stereo::{
    CensusWindow, Cost, DisparityMap, DisparityRange, ImageView, MatchParams, Matcher, Mode,
    PostParams, Subpixel, Window, reference,
};

fn bits(m: &DisparityMap) -> Vec<u32> {
    m.as_slice().iter().map(|d| d.to_bits()).collect()
}

/// A small deterministic generator (no seed plumbing).
fn lcg(seed: u64) -> impl FnMut() -> u64 {
    let mut s = seed;
    move || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        s >> 33
    }
}

/// A right image and the left image it shifts into (with noise, and low contrast where
/// `mask` is 3: ties everywhere).
fn pair(w: usize, h: usize, shift: usize, mask: u8, seed: u64) -> (Vec<u8>, Vec<u8>) {
    let mut next = lcg(seed);
    let right: Vec<u8> = (0..w * h).map(|_| next() as u8 & mask).collect();
    let left = (0..w * h)
        .map(|i| {
            let (x, y) = (i % w, i / w);
            let s = (shift + (y / 4) % 3).min(x);
            right[y * w + x - s].wrapping_add((next() % 3) as u8) & mask
        })
        .collect();
    (left, right)
}

/// Default against portable kernels (and against the reference when `with_reference`).
fn check(params: MatchParams, w: usize, h: usize, seed: u64, with_reference: bool) {
    params.validate_for(w, h).expect("valid parameters");
    for mask in [0xff, 3] {
        let shift = params.range.min() as usize + params.range.count() / 3;
        let (left, right) = pair(w, h, shift, mask, seed);
        let l = ImageView::new(&left, w, h, w).unwrap();
        let r = ImageView::new(&right, w, h, w).unwrap();
        let mut m = Matcher::new(params, w, h).unwrap();
        let (mut fast, mut portable) = (DisparityMap::new(w, h), DisparityMap::new(w, h));
        m.compute(&l, &r, &mut fast).unwrap();
        m.use_portable_kernels();
        m.compute(&l, &r, &mut portable).unwrap();
        assert_eq!(
            bits(&fast),
            bits(&portable),
            "{params:?} {w}x{h} mask {mask}"
        );
        if with_reference {
            let want = reference::compute(&params, &l, &r).unwrap();
            assert_eq!(
                bits(&fast),
                bits(&want),
                "reference: {params:?} {w}x{h} mask {mask}"
            );
        }
    }
}

const DISPARITIES: [(u32, u32); 7] = [
    (0, 16),
    (3, 16),
    (0, 32),
    (5, 48),
    (0, 64),
    (2, 20),
    (0, 128),
];

#[test]
fn sgm_default_kernels_equal_portable() {
    let pens = [(1u16, 2u16), (10, 120), (7, 7), (40, 900)];
    let mut seed = 1;
    for (cost, census) in [
        (Cost::Sad, CensusWindow::default()),
        (Cost::Census, CensusWindow::default()),
        (Cost::Census, CensusWindow::new(5, 5).unwrap()),
    ] {
        for win in [1, 5] {
            for paths in [Paths::Four, Paths::Eight] {
                for (i, &(dmin, nd)) in DISPARITIES.iter().enumerate() {
                    let (p1, p2) = pens[(i + win as usize) % pens.len()];
                    let params = MatchParams {
                        cost,
                        census,
                        mode: Mode::Sgm,
                        window: Window::new(win).unwrap(),
                        range: DisparityRange::new(dmin, dmin + nd).unwrap(),
                        sgm: SgmParams { p1, p2, paths },
                        post: PostParams {
                            lr_check: (i % 2 == 0).then_some(1),
                            subpixel: if i % 3 == 0 {
                                Subpixel::Parabola
                            } else {
                                Subpixel::None
                            },
                            ..Default::default()
                        },
                        ..Default::default()
                    };
                    let (w, h) = (dmin as usize + nd as usize + 37, 11);
                    seed += 1;
                    check(params, w, h, seed, nd <= 32);
                }
            }
        }
    }
}

#[test]
fn dense_census_default_kernels_equal_portable() {
    let mut seed = 200;
    for (census, win) in [
        (CensusWindow::default(), 5),
        (CensusWindow::new(5, 5).unwrap(), 3),
        (CensusWindow::new(5, 5).unwrap(), 9),
    ] {
        for (i, &(dmin, nd)) in DISPARITIES.iter().enumerate() {
            let params = MatchParams {
                cost: Cost::Census,
                census,
                mode: Mode::Dense,
                window: Window::new(win).unwrap(),
                range: DisparityRange::new(dmin, dmin + nd).unwrap(),
                post: PostParams {
                    uniqueness: if i % 2 == 0 { 0 } else { 10 },
                    subpixel: if i % 3 == 1 {
                        Subpixel::Parabola
                    } else {
                        Subpixel::None
                    },
                    ..Default::default()
                },
                ..Default::default()
            };
            let (w, h) = (
                dmin as usize + nd as usize + win as usize + 30,
                win as usize + 9,
            );
            seed += 1;
            check(params, w, h, seed, nd <= 32 && win <= 5);
        }
    }
}

#[test]
fn dense_sad_default_kernels_equal_portable() {
    let mut seed = 100;
    for win in [1, 3, 5, 9, 17] {
        for (i, &(dmin, nd)) in DISPARITIES.iter().enumerate() {
            let params = MatchParams {
                cost: Cost::Sad,
                mode: Mode::Dense,
                window: Window::new(win).unwrap(),
                range: DisparityRange::new(dmin, dmin + nd).unwrap(),
                post: PostParams {
                    uniqueness: if i % 2 == 0 { 0 } else { 10 },
                    lr_check: (i % 3 == 0).then_some(1),
                    ..Default::default()
                },
                ..Default::default()
            };
            let (w, h) = (
                dmin as usize + nd as usize + win as usize + 30,
                win as usize + 9,
            );
            seed += 1;
            check(params, w, h, seed, nd <= 32 && win <= 5);
        }
    }
}

#[test]
fn grid_default_kernels_equal_portable() {
    let mut seed = 300;
    for (cost, census, win) in [
        (Cost::Sad, CensusWindow::default(), 5),
        (Cost::Sad, CensusWindow::default(), 9),
        (Cost::Census, CensusWindow::new(5, 5).unwrap(), 9),
        (Cost::Census, CensusWindow::default(), 7),
    ] {
        for &(dmin, nd) in DISPARITIES.iter() {
            let params = MatchParams {
                cost,
                census,
                mode: Mode::Grid,
                window: Window::new(win).unwrap(),
                range: DisparityRange::new(dmin, dmin + nd).unwrap(),
                ..Default::default()
            };
            let (w, h) = (
                dmin as usize + nd as usize + 3 * win as usize + 7,
                2 * win as usize + 5,
            );
            seed += 1;
            check(params, w, h, seed, nd <= 32);
        }
    }
}
