//! The GPU map equals the CPU map bit for bit, in the SGM, dense and grid modes: on the
//! bundled Tsukuba scene, on the shared scenes, and on random sizes, disparity ranges,
//! strides, modes, costs and settings (proptest).
//!
//! Without any wgpu adapter these tests skip with a message, unless
//! `STEREOPILOT_GPU_REQUIRED=1` (scripts/test.sh, where Mesa's lavapipe is installed) makes
//! that a failure.

use std::path::Path;

use proptest::prelude::*;
use stereo::sgm::{Paths, SgmParams};
use stereo::{
    CensusWindow, Cost, DisparityMap, DisparityRange, ImageView, MatchParams, Matcher, Mode,
    PostParams, Prefilter, Subpixel, Window,
};
use stereopilot_gpu::{GpuError, GpuMatcher, adapter_required};

/// The GPU matcher, or `None` (with a message) where no adapter exists and none is required.
fn gpu(params: MatchParams, w: usize, h: usize) -> Option<GpuMatcher> {
    match GpuMatcher::new(params, w, h) {
        Ok(m) => Some(m),
        Err(GpuError::NoAdapter(e)) if !adapter_required() => {
            eprintln!("skipped: no GPU adapter ({e}); install mesa-vulkan-drivers for lavapipe");
            None
        }
        Err(e) => panic!("GPU matcher: {e}"),
    }
}

/// Both maps for one pair; `None` when skipped.
fn both(
    params: MatchParams,
    left: &ImageView,
    right: &ImageView,
) -> Option<(DisparityMap, DisparityMap)> {
    let (w, h) = (left.width(), left.height());
    let mut g = gpu(params, w, h)?;
    eprintln!("adapter: {:?}", g.adapter());
    let mut cpu = Matcher::new(params, w, h).expect("CPU matcher");
    let (mut a, mut b) = (DisparityMap::new(w, h), DisparityMap::new(w, h));
    cpu.compute(left, right, &mut a).expect("CPU match");
    g.compute(left, right, &mut b).expect("GPU match");
    // The grid's block maps too (which the full maps repeat block by block).
    match (cpu.block_map(), g.block_map()) {
        (Some(c), Some(gb)) => {
            assert_eq!((c.width(), c.height()), (gb.width(), gb.height()));
            if let Some(d) = first_difference(c, gb) {
                panic!("block maps: {d}");
            }
        }
        (None, None) => {}
        (c, gb) => panic!("block maps: cpu {:?}, gpu {:?}", c.is_some(), gb.is_some()),
    }
    Some((a, b))
}

/// The first differing pixel, with both values, or `None` when equal bit for bit.
fn first_difference(cpu: &DisparityMap, gpu: &DisparityMap) -> Option<String> {
    let w = cpu.width();
    cpu.as_slice()
        .iter()
        .zip(gpu.as_slice())
        .position(|(a, b)| a.to_bits() != b.to_bits())
        .map(|i| {
            let n = cpu
                .as_slice()
                .iter()
                .zip(gpu.as_slice())
                .filter(|(a, b)| a.to_bits() != b.to_bits())
                .count();
            format!(
                "{n} pixels differ; first at ({}, {}): cpu {} gpu {}",
                i % w,
                i / w,
                cpu.as_slice()[i],
                gpu.as_slice()[i]
            )
        })
}

fn sgm(census: (u32, u32), window: u32, range: (u32, u32), sgm: SgmParams) -> MatchParams {
    MatchParams {
        mode: Mode::Sgm,
        cost: Cost::Census,
        census: CensusWindow::new(census.0, census.1).unwrap(),
        window: Window::new(window).unwrap(),
        range: DisparityRange::new(range.0, range.1).unwrap(),
        sgm,
        ..MatchParams::default()
    }
}

/// The grid mode with `cost` over `block x block` blocks.
fn grid(
    cost: Cost,
    census: (u32, u32),
    prefilter: Prefilter,
    block: u32,
    range: (u32, u32),
) -> MatchParams {
    MatchParams {
        mode: Mode::Grid,
        ..dense(cost, census, prefilter, block, range)
    }
}

/// The dense mode with `cost` (census with its window, or SAD or SSD with a prefilter).
fn dense(
    cost: Cost,
    census: (u32, u32),
    prefilter: Prefilter,
    window: u32,
    range: (u32, u32),
) -> MatchParams {
    MatchParams {
        mode: Mode::Dense,
        cost,
        prefilter,
        census: CensusWindow::new(census.0, census.1).unwrap(),
        window: Window::new(window).unwrap(),
        range: DisparityRange::new(range.0, range.1).unwrap(),
        ..MatchParams::default()
    }
}

fn tsukuba() -> (stereo::GrayImage, stereo::GrayImage) {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/tsukuba");
    let read = |f: &str| stereopilot_io::read_gray(&dir.join(f)).expect("bundled Tsukuba");
    (read("im0.png"), read("im1.png"))
}

#[test]
fn tsukuba_quality_without_map_filters_is_bit_identical() {
    // The quality preset's matching (census 5x5, window 1, P1 6, P2 60, 8 paths, LR check 1,
    // parabola), less its speckle filter and hole filling, which run on the CPU only.
    let (l, r) = tsukuba();
    let mut p = sgm(
        (5, 5),
        1,
        (0, 16),
        SgmParams {
            p1: 6,
            p2: 60,
            paths: Paths::Eight,
        },
    );
    p.post.lr_check = Some(1);
    p.post.subpixel = Subpixel::Parabola;
    let Some((cpu, gpu)) = both(p, &l.view(), &r.view()) else {
        return;
    };
    assert!(cpu.density() > 0.5, "a real map: density {}", cpu.density());
    if let Some(d) = first_difference(&cpu, &gpu) {
        panic!("Tsukuba quality: {d}");
    }
}

#[test]
fn tsukuba_sgm_defaults_four_paths_every_rule_is_bit_identical() {
    // The SGM defaults' census 9x7 and window 9, 4 paths, a range not from 0, and every rule
    // the select stage has: texture, uniqueness, equiangular fit, a strict LR check.
    let (l, r) = tsukuba();
    let mut p = sgm(
        (9, 7),
        9,
        (2, 18),
        SgmParams {
            paths: Paths::Four,
            ..SgmParams::default()
        },
    );
    p.post = PostParams {
        texture_threshold: 2.5,
        uniqueness: 5,
        subpixel: Subpixel::Equiangular,
        lr_check: Some(0),
        ..PostParams::default()
    };
    let Some((cpu, gpu)) = both(p, &l.view(), &r.view()) else {
        return;
    };
    assert!(cpu.density() > 0.2, "a real map: density {}", cpu.density());
    if let Some(d) = first_difference(&cpu, &gpu) {
        panic!("Tsukuba defaults: {d}");
    }
}

#[test]
fn tsukuba_dense_census_every_rule_is_bit_identical() {
    // Dense census 9x7 over a 7x7 window, from disparity 1, with every rule of the select
    // stage: texture, uniqueness, parabola, the LR check.
    let (l, r) = tsukuba();
    let mut p = dense(Cost::Census, (9, 7), Prefilter::None, 7, (1, 17));
    p.post = PostParams {
        texture_threshold: 2.0,
        uniqueness: 8,
        subpixel: Subpixel::Parabola,
        lr_check: Some(1),
        ..PostParams::default()
    };
    let Some((cpu, gpu)) = both(p, &l.view(), &r.view()) else {
        return;
    };
    assert!(cpu.density() > 0.3, "a real map: density {}", cpu.density());
    if let Some(d) = first_difference(&cpu, &gpu) {
        panic!("Tsukuba dense census: {d}");
    }
}

#[test]
fn tsukuba_dense_sad_raw_and_x_sobel_are_bit_identical() {
    // SAD on grey values (a wide window, equiangular, strict LR) and on the x-Sobel prefilter
    // (OpenCV BM's 9x9 window, parabola, uniqueness), both sub-pixel.
    let (l, r) = tsukuba();
    let mut raw = dense(Cost::Sad, (9, 7), Prefilter::None, 15, (0, 16));
    raw.post = PostParams {
        subpixel: Subpixel::Equiangular,
        lr_check: Some(0),
        ..PostParams::default()
    };
    let mut sobel = dense(Cost::Sad, (9, 7), Prefilter::XSobel, 9, (0, 16));
    sobel.post = PostParams {
        uniqueness: 15,
        subpixel: Subpixel::Parabola,
        texture_threshold: 1.0,
        ..PostParams::default()
    };
    for (name, p) in [("raw", raw), ("x-Sobel", sobel)] {
        let Some((cpu, gpu)) = both(p, &l.view(), &r.view()) else {
            return;
        };
        assert!(
            cpu.density() > 0.3,
            "{name}: a real map: density {}",
            cpu.density()
        );
        if let Some(d) = first_difference(&cpu, &gpu) {
            panic!("Tsukuba dense SAD {name}: {d}");
        }
    }
}

#[test]
fn tsukuba_dense_ssd_raw_and_x_sobel_are_bit_identical() {
    // SSD on grey values over the widest window (its sums pass 2^32 when multiplied by the
    // uniqueness rule's 100: the select stage compares them in 64 bits) with every rule, and
    // on the x-Sobel prefilter, parabola, strict LR.
    let (l, r) = tsukuba();
    let mut raw = dense(Cost::Ssd, (9, 7), Prefilter::None, 63, (0, 16));
    raw.post = PostParams {
        texture_threshold: 1.5,
        uniqueness: 3,
        subpixel: Subpixel::Equiangular,
        lr_check: Some(1),
        ..PostParams::default()
    };
    let mut small = dense(Cost::Ssd, (9, 7), Prefilter::None, 7, (1, 17));
    small.post = PostParams {
        uniqueness: 10,
        subpixel: Subpixel::Parabola,
        ..PostParams::default()
    };
    let mut sobel = dense(Cost::Ssd, (9, 7), Prefilter::XSobel, 9, (0, 16));
    sobel.post = PostParams {
        subpixel: Subpixel::Parabola,
        lr_check: Some(0),
        ..PostParams::default()
    };
    for (name, p) in [("raw 63x63", raw), ("raw 7x7", small), ("x-Sobel", sobel)] {
        let Some((cpu, gpu)) = both(p, &l.view(), &r.view()) else {
            return;
        };
        assert!(
            cpu.density() > 0.2,
            "{name}: a real map: density {}",
            cpu.density()
        );
        if let Some(d) = first_difference(&cpu, &gpu) {
            panic!("Tsukuba dense SSD {name}: {d}");
        }
    }
}

#[test]
fn ssd_sums_whose_uniqueness_products_pass_2_32_are_bit_identical() {
    // Black-and-white noise, the right image the left shifted by 5 with a third of its
    // pixels flipped: over 63x63 windows every SSD sum is tens of millions, so the
    // uniqueness rule's `cost x (100 - margin)` and `best x 100` pass 2^32 (the CPU's are
    // u64; the shader's are 64-bit products of u32 halves). Dense, and grid over 63x63 and
    // 21x21 blocks.
    let (w, h) = (112, 70);
    let bw = |s: u64| -> Vec<u8> { image(w, h, 0, 2, s).into_iter().map(|v| v * 255).collect() };
    let left = bw(7);
    let flips = image(w, h, 0, 3, 11);
    let right: Vec<u8> = (0..w * h)
        .map(|i| {
            let (x, y) = (i % w, i / w);
            let v = left[y * w + (x + 5).min(w - 1)];
            if flips[i] == 0 { 255 - v } else { v }
        })
        .collect();
    let l = ImageView::new(&left, w, h, w).unwrap();
    let r = ImageView::new(&right, w, h, w).unwrap();
    for uniqueness in [1, 3, 10, 25] {
        for (mode, side) in [(Mode::Dense, 63), (Mode::Grid, 63), (Mode::Grid, 21)] {
            let mut p = dense(Cost::Ssd, (9, 7), Prefilter::None, side, (0, 16));
            p.mode = mode;
            p.post = PostParams {
                uniqueness,
                subpixel: Subpixel::Parabola,
                ..PostParams::default()
            };
            let Some((cpu, gpu)) = both(p, &l, &r) else {
                return;
            };
            if let Some(d) = first_difference(&cpu, &gpu) {
                panic!("{mode:?} {side}, uniqueness {uniqueness}: {d}");
            }
        }
    }
}

#[test]
fn tsukuba_grid_census_sad_and_ssd_are_bit_identical() {
    // The fast preset (grid census 5x5 over 9x9 blocks), then every rule the grid has
    // (texture, uniqueness, both fits) on census, SAD, x-Sobel SAD and SSD, with blocks that
    // do not divide the image (384x288: 7 leaves partial blocks on both edges) and a range
    // not from 0.
    let (l, r) = tsukuba();
    let fast = stereo::method::Preset::Fast.params();
    let fast = MatchParams {
        range: DisparityRange::new(0, 16).unwrap(),
        ..fast
    };
    let rules = |mut p: MatchParams, subpixel| {
        p.post = PostParams {
            texture_threshold: 1.0,
            uniqueness: 5,
            subpixel,
            ..PostParams::default()
        };
        p
    };
    let cases = [
        ("fast", fast),
        (
            "census",
            rules(
                grid(Cost::Census, (7, 5), Prefilter::None, 7, (1, 17)),
                Subpixel::Parabola,
            ),
        ),
        (
            "SAD",
            rules(
                grid(Cost::Sad, (9, 7), Prefilter::None, 9, (0, 16)),
                Subpixel::Equiangular,
            ),
        ),
        (
            "x-Sobel SAD",
            rules(
                grid(Cost::Sad, (9, 7), Prefilter::XSobel, 5, (2, 18)),
                Subpixel::Parabola,
            ),
        ),
        (
            "SSD 63",
            rules(
                grid(Cost::Ssd, (9, 7), Prefilter::None, 63, (0, 16)),
                Subpixel::Parabola,
            ),
        ),
        (
            "SSD 7",
            rules(
                grid(Cost::Ssd, (9, 7), Prefilter::None, 7, (0, 16)),
                Subpixel::Equiangular,
            ),
        ),
    ];
    for (name, p) in cases {
        let Some((cpu, gpu)) = both(p, &l.view(), &r.view()) else {
            return;
        };
        assert!(
            cpu.density() > 0.2,
            "{name}: a real map: density {}",
            cpu.density()
        );
        if let Some(d) = first_difference(&cpu, &gpu) {
            panic!("Tsukuba grid {name}: {d}");
        }
    }
}

#[test]
fn bad_frames_are_errors_not_panics() {
    // Every size is checked: images and output of another size than the matcher's.
    let p = grid(Cost::Sad, (9, 7), Prefilter::None, 5, (0, 8));
    let Some(mut g) = gpu(p, 32, 16) else {
        return;
    };
    let pair = stereo::synthetic::slanted_plane(32, 16, 3.0, 0.0, 1);
    let other = stereo::synthetic::slanted_plane(30, 16, 3.0, 0.0, 1);
    let mut map = DisparityMap::new(32, 16);
    let (l, r) = (pair.left.view(), pair.right.view());
    assert!(matches!(
        g.compute(&other.left.view(), &r, &mut map),
        Err(GpuError::SizeMismatch { .. })
    ));
    assert!(matches!(
        g.compute(&l, &other.right.view(), &mut map),
        Err(GpuError::SizeMismatch { .. })
    ));
    assert!(matches!(
        g.compute(&l, &r, &mut DisparityMap::new(32, 15)),
        Err(GpuError::SizeMismatch { .. })
    ));
    g.compute(&l, &r, &mut map).expect("the right sizes match");
    // Parameters invalid for the size are the CPU's refusal.
    assert!(matches!(GpuMatcher::new(p, 4, 4), Err(GpuError::Config(_))));
}

/// The shared Middlebury scenes (`STEREOPILOT_SCENES`, default `../shared/data/middlebury`
/// beside the repository), each at its own `ndisp`.
#[test]
fn shared_scenes_are_bit_identical() {
    let root = std::env::var_os("STEREOPILOT_SCENES")
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|| {
            Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/middlebury")
        });
    let Ok(dirs) = std::fs::read_dir(&root) else {
        eprintln!("skipped: no shared scenes at {}", root.display());
        return;
    };
    let mut dirs: Vec<_> = dirs.flatten().map(|d| d.path()).collect();
    dirs.retain(|d| d.join("calib.txt").is_file());
    dirs.sort();
    assert!(!dirs.is_empty(), "no scene in {}", root.display());
    for (i, dir) in dirs.into_iter().enumerate() {
        let calib = std::fs::read_to_string(dir.join("calib.txt")).unwrap();
        let ndisp: u32 = calib
            .lines()
            .find_map(|l| l.strip_prefix("ndisp="))
            .and_then(|v| v.trim().parse().ok())
            .expect("ndisp in calib.txt");
        let read = |f: &str| stereopilot_io::read_gray(&dir.join(f)).expect("scene image");
        let (l, r) = (read("im0.png"), read("im1.png"));
        let mut p = sgm((5, 5), 1, (0, ndisp), SgmParams::default());
        p.post = PostParams {
            uniqueness: 10,
            subpixel: Subpixel::Parabola,
            lr_check: Some(1),
            ..PostParams::default()
        };
        let Some((cpu, gpu)) = both(p, &l.view(), &r.view()) else {
            return;
        };
        if let Some(d) = first_difference(&cpu, &gpu) {
            panic!("{}: {d}", dir.display());
        }
        // The dense and grid modes on every third scene (lavapipe is slow), in turn dense
        // census over a 5x5 window, dense x-Sobel SAD over 9x9, dense SSD over 7x7, grid
        // census over 9x9 blocks (the fast preset's) and grid SAD over 7x7.
        if i % 3 != 0 {
            continue;
        }
        let mut p = match (i / 3) % 5 {
            0 => dense(Cost::Census, (7, 5), Prefilter::None, 5, (0, ndisp)),
            1 => dense(Cost::Sad, (9, 7), Prefilter::XSobel, 9, (0, ndisp)),
            2 => dense(Cost::Ssd, (9, 7), Prefilter::None, 7, (0, ndisp)),
            3 => grid(Cost::Census, (5, 5), Prefilter::None, 9, (0, ndisp)),
            _ => grid(Cost::Sad, (9, 7), Prefilter::None, 7, (0, ndisp)),
        };
        p.post = PostParams {
            uniqueness: 10,
            subpixel: Subpixel::Parabola,
            // (The grid has no left-right check.)
            lr_check: (p.mode == Mode::Dense).then_some(1),
            ..PostParams::default()
        };
        let Some((cpu, gpu)) = both(p, &l.view(), &r.view()) else {
            return;
        };
        if let Some(d) = first_difference(&cpu, &gpu) {
            panic!("{} {:?} {:?}: {d}", dir.display(), p.mode, p.cost);
        }
    }
}

#[test]
fn unsupported_settings_are_refused_by_name() {
    let mut p = sgm((5, 5), 1, (0, 8), SgmParams::default());
    p.post.fill_holes = true;
    match GpuMatcher::new(p, 32, 16) {
        Err(GpuError::Unsupported { what }) => assert!(what.contains("hole"), "{what}"),
        other => panic!("expected a refusal, got {other:?}"),
    }
    for (mode, cost, what) in [
        (Mode::Grid, Cost::Zncc, "grid"),
        (Mode::Dense, Cost::Zncc, "dense"),
        (Mode::Sgm, Cost::Sad, "SGM"),
        (Mode::Sgm, Cost::Ssd, "SGM"),
    ] {
        let p = MatchParams {
            mode,
            cost,
            range: DisparityRange::new(0, 8).unwrap(),
            ..MatchParams::default()
        };
        match GpuMatcher::new(p, 32, 16) {
            Err(GpuError::Unsupported { what: said }) => assert!(said.contains(what), "{said}"),
            other => panic!("{mode:?} {cost:?}: expected a refusal, got {other:?}"),
        }
    }
}

/// An image with few grey levels (ties everywhere) or full range, in a padded buffer.
fn image(w: usize, h: usize, pad: usize, levels: u32, seed: u64) -> Vec<u8> {
    let mut s = seed | 1;
    (0..h * (w + pad))
        .map(|_| {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s % levels as u64) as u8
        })
        .collect()
}

proptest! {
    // Few cases: lavapipe compiles every pipeline per matcher.
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]

    #[test]
    fn random_sizes_and_settings_are_bit_identical(
        w in 8usize..72,
        h in 4usize..40,
        nd in 1u32..80,
        dmin in 0u32..6,
        census in (0u32..4, 0u32..3),
        // SGM on census; dense or grid on census, SAD or SSD, raw or x-Sobel.
        mode in 0u8..3,
        cost in 0u8..3,
        sobel in any::<bool>(),
        window in 0u32..6,
        eight in any::<bool>(),
        p1 in 1u16..20,
        p2_extra in 0u16..120,
        uniqueness in prop_oneof![Just(0u32), 1u32..30],
        subpixel in 0u8..3,
        lr in prop_oneof![Just(None), (0u32..3).prop_map(Some)],
        texture in prop_oneof![Just(0.0f32), 0.5f32..6.0],
        levels in prop_oneof![Just(4u32), Just(256u32)],
        pad in 0usize..5,
        shift in 0usize..8,
        seed in any::<u64>(),
    ) {
        // SGM keeps its narrower windows (its cost sums each window from scratch).
        let window = 2 * if mode == 0 { window % 4 } else { window } + 1;
        let nd = nd.min(w as u32 - 1).max(1);
        let dmin = dmin.min((w - 1 - window as usize / 2).saturating_sub(1) as u32);
        prop_assume!(window as usize <= w && window as usize <= h);
        let mut p = sgm(
            (2 * census.0 + 1, 2 * census.1 + 1),
            window,
            (dmin, dmin + nd),
            SgmParams {
                p1,
                p2: p1 + p2_extra,
                paths: if eight { Paths::Eight } else { Paths::Four },
            },
        );
        if mode > 0 {
            p.mode = if mode == 1 { Mode::Dense } else { Mode::Grid };
            p.cost = [Cost::Census, Cost::Sad, Cost::Ssd][cost as usize];
            p.prefilter = if sobel && cost > 0 { Prefilter::XSobel } else { Prefilter::None };
        }
        p.post = PostParams {
            texture_threshold: texture,
            uniqueness,
            subpixel: [Subpixel::None, Subpixel::Parabola, Subpixel::Equiangular][subpixel as usize],
            // (The grid has no left-right check.)
            lr_check: if p.mode == Mode::Grid { None } else { lr },
            ..PostParams::default()
        };
        prop_assume!(p.validate_for(w, h).is_ok());
        let stride = w + pad;
        let lbuf = image(w, h, pad, levels, seed);
        // The right image: the left shifted by `shift` with some noise, so matches exist.
        let noise = image(w, h, pad, 3, seed ^ 0x5555);
        let rbuf: Vec<u8> = (0..h * stride)
            .map(|i| {
                let (x, y) = (i % stride, i / stride);
                let src = y * stride + (x + shift).min(w - 1);
                lbuf[src].saturating_add(noise[i] / 2)
            })
            .collect();
        let l = ImageView::new(&lbuf, w, h, stride).unwrap();
        let r = ImageView::new(&rbuf, w, h, stride).unwrap();
        if let Some((cpu, gpu)) = both(p, &l, &r) {
            prop_assert!(
                first_difference(&cpu, &gpu).is_none(),
                "{w}x{h} pad {pad} {p:?}: {}",
                first_difference(&cpu, &gpu).unwrap_or_default()
            );
        }
    }
}
