//! Semi-global aggregation: the fast two-pass [`Aggregator`] must equal the naive
//! [`reference_aggregate`] bit for bit on random volumes of odd sizes, refuse bad input without
//! writing, and actually smooth.

use proptest::prelude::*;
use stereo::sgm::{Aggregator, Paths, SgmError, SgmParams, reference_aggregate};

mod common;

#[derive(Debug, Clone)]
struct Case {
    width: usize,
    height: usize,
    ndisp: usize,
    params: SgmParams,
    max_cost: u16,
    cost: Vec<u16>,
}

/// Largest `max_cost` the bound allows for these penalties.
fn limit(params: &SgmParams) -> u16 {
    (u16::MAX as usize / params.paths.count() - params.p2 as usize) as u16
}

/// One in five dimensions is 1: single rows, columns and disparities are the edge cases.
fn dim(max: usize) -> impl Strategy<Value = usize> {
    prop_oneof![1 => Just(1usize), 4 => 1..max]
}

fn case() -> impl Strategy<Value = Case> {
    (
        dim(30),
        dim(20),
        dim(20),
        prop_oneof![Just(Paths::Four), Just(Paths::Eight)],
        // Small penalties make ties and P1/P2 crossovers likely; large ones test the bound.
        prop_oneof![1u16..=12, 1u16..=300],
        prop_oneof![0u16..=12, 0u16..=300, 0u16..=7000],
    )
        .prop_flat_map(|(width, height, ndisp, paths, p1, extra)| {
            let params = SgmParams {
                p1,
                p2: p1 + extra,
                paths,
            };
            let lim = limit(&params);
            (
                // Tiny ranges give ties; the limit itself gives sums that hit u16::MAX.
                prop_oneof![0u16..=3, 0u16..=63, Just(lim)].prop_map(move |m| m.min(lim)),
                any::<bool>(),
                Just((width, height, ndisp, params)),
            )
        })
        .prop_flat_map(|(max_cost, extremes, (width, height, ndisp, params))| {
            let value = if extremes {
                prop_oneof![Just(0), Just(max_cost)].boxed()
            } else {
                (0..=max_cost).boxed()
            };
            (
                proptest::collection::vec(value, width * height * ndisp),
                Just((width, height, ndisp, params, max_cost)),
            )
        })
        .prop_map(|(cost, (width, height, ndisp, params, max_cost))| Case {
            width,
            height,
            ndisp,
            params,
            max_cost,
            cost,
        })
}

/// A small deterministic generator, so the non-proptest tests need no seed plumbing.
fn lcg(seed: u64) -> impl FnMut() -> u64 {
    let mut s = seed;
    move || {
        s = s
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        s >> 33
    }
}

fn wta(volume: &[u16], ndisp: usize, pixel: usize) -> usize {
    let px = &volume[pixel * ndisp..(pixel + 1) * ndisp];
    (0..ndisp).min_by_key(|&k| px[k]).unwrap()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(common::cases(200)))]

    #[test]
    fn fast_equals_reference(c in case()) {
        let want = reference_aggregate(&c.params, c.width, c.height, c.ndisp, &c.cost);
        let mut agg = Aggregator::new(c.width, c.height, c.ndisp);
        // Garbage in `out` must not leak into the result.
        let mut out = vec![0xABCD; c.cost.len()];
        agg.aggregate(&c.params, &c.cost, c.max_cost, &mut out).unwrap();
        prop_assert_eq!(&out, &want, "{}x{}x{} {:?} max_cost {}",
            c.width, c.height, c.ndisp, c.params, c.max_cost);

        // Reuse: dirty the scratch with the other path set and reversed costs, then repeat.
        let paths = match c.params.paths {
            Paths::Four => Paths::Eight,
            Paths::Eight => Paths::Four,
        };
        let other = SgmParams { paths, p1: 1, p2: 1 };
        let reversed: Vec<u16> = c.cost.iter().rev().map(|&v| v.min(60)).collect();
        let mut scratch_out = vec![0; c.cost.len()];
        agg.aggregate(&other, &reversed, 60, &mut scratch_out).unwrap();
        agg.aggregate(&c.params, &c.cost, c.max_cost, &mut out).unwrap();
        prop_assert_eq!(&out, &want, "second call on a reused aggregator");
    }
}

#[test]
fn all_tiny_sizes_match_reference() {
    let mut next = lcg(7);
    for width in 1..=4 {
        for height in 1..=4 {
            for ndisp in 1..=4 {
                for paths in [Paths::Four, Paths::Eight] {
                    let params = SgmParams {
                        p1: 3,
                        p2: 11,
                        paths,
                    };
                    let cost: Vec<u16> = (0..width * height * ndisp)
                        .map(|_| (next() % 16) as u16)
                        .collect();
                    let want = reference_aggregate(&params, width, height, ndisp, &cost);
                    let mut out = vec![0; cost.len()];
                    Aggregator::new(width, height, ndisp)
                        .aggregate(&params, &cost, 15, &mut out)
                        .unwrap();
                    assert_eq!(out, want, "{width}x{height}x{ndisp} {paths:?}");
                }
            }
        }
    }
}

#[test]
fn single_pixel_sums_the_cost_once_per_path() {
    // Every path starts and ends at the one pixel: L_r = C for each.
    let cost = [5u16, 0, 9];
    for (paths, n) in [(Paths::Four, 4), (Paths::Eight, 8)] {
        let params = SgmParams {
            paths,
            ..SgmParams::default()
        };
        let mut out = [0; 3];
        Aggregator::new(1, 1, 3)
            .aggregate(&params, &cost, 9, &mut out)
            .unwrap();
        assert_eq!(out, [5 * n, 0, 9 * n]);
    }
}

#[test]
fn empty_volumes_are_accepted() {
    for (w, h, n) in [(0, 3, 4), (3, 0, 4), (3, 4, 0)] {
        let mut agg = Aggregator::new(w, h, n);
        assert_eq!(
            agg.aggregate(&SgmParams::default(), &[], 63, &mut []),
            Ok(())
        );
    }
}

#[test]
fn scratch_formula_holds() {
    for (w, h, n) in [(320, 240, 64), (1, 1, 1), (31, 7, 13)] {
        let agg = Aggregator::new(w, h, n);
        assert_eq!(agg.scratch_bytes(), 2 * (3 * w * n + 3 * w + 3 * n));
    }
}

#[test]
fn bad_input_is_refused_and_writes_nothing() {
    let (w, h, n) = (5, 4, 3);
    let len = w * h * n;
    let cost = vec![7u16; len];
    let params = SgmParams::default();
    let mut agg = Aggregator::new(w, h, n);
    let untouched = vec![0x5555u16; len];
    let mut out = untouched.clone();

    let short = agg.aggregate(&params, &cost[1..], 63, &mut out);
    assert_eq!(
        short,
        Err(SgmError::LengthMismatch {
            what: "cost",
            got: len - 1,
            want: len,
            width: w,
            height: h,
            ndisp: n,
        })
    );
    let mut long_out = vec![0x5555u16; len + 1];
    assert!(matches!(
        agg.aggregate(&params, &cost, 63, &mut long_out),
        Err(SgmError::LengthMismatch { what: "out", got, .. }) if got == len + 1
    ));
    assert!(long_out.iter().all(|&v| v == 0x5555));

    let swapped = SgmParams {
        p1: 20,
        p2: 10,
        ..params
    };
    assert_eq!(
        agg.aggregate(&swapped, &cost, 63, &mut out),
        Err(SgmError::P1AboveP2 { p1: 20, p2: 10 })
    );
    let zero = SgmParams { p1: 0, ..params };
    assert_eq!(
        agg.aggregate(&zero, &cost, 63, &mut out),
        Err(SgmError::ZeroP1)
    );

    // 8 * (8072 + 120) = 65536: one too many. Four paths have room for it.
    assert_eq!(
        agg.aggregate(&params, &cost, 8072, &mut out),
        Err(SgmError::SumOverflow {
            paths: 8,
            max_cost: 8072,
            p2: 120,
        })
    );
    let four = SgmParams {
        paths: Paths::Four,
        ..params
    };
    let mut four_out = vec![0; len];
    assert_eq!(agg.aggregate(&four, &cost, 8072, &mut four_out), Ok(()));

    // A cost above the stated bound would break the no-overflow argument.
    let mut hot = cost.clone();
    hot[17] = 64;
    assert_eq!(
        agg.aggregate(&params, &hot, 63, &mut out),
        Err(SgmError::CostAboveMax {
            index: 17,
            value: 64,
            max_cost: 63,
        })
    );

    assert_eq!(out, untouched, "a refused call wrote to out");
}

/// A fronto-parallel scene (true disparity 5 everywhere, a clear census minimum) with one
/// full-height column of weak texture: its costs are random but low-contrast (20..=22), so its
/// raw winner-takes-all disparity is noise. Aggregation must pull that column onto its
/// neighbours' disparity.
///
/// The contrast must stay small against P1: every path adds the pixel's own cost once, so a
/// single pixel's data term counts `paths` times, while the clean neighbours add about P1 per
/// path and the two vertical paths run along the noisy column itself. With the default
/// penalties, full-range noise (0..=63) in such a column is left mostly unfixed, as it should be.
#[test]
fn smoothness_fixes_an_ambiguous_column() {
    let (w, h, n, col, truth) = (15, 11, 16, 7, 5);
    for paths in [Paths::Four, Paths::Eight] {
        for seed in 0..20 {
            let mut next = lcg(seed);
            let mut cost = vec![0u16; w * h * n];
            for y in 0..h {
                for x in 0..w {
                    let px = &mut cost[(y * w + x) * n..][..n];
                    for (k, c) in px.iter_mut().enumerate() {
                        *c = if x == col {
                            20 + (next() % 3) as u16
                        } else if k == truth {
                            2
                        } else {
                            40
                        };
                    }
                    if x == col && wta(&cost, n, y * w + x) == truth {
                        // Keep the raw answer wrong, so the test shows a change.
                        cost[(y * w + x) * n + truth] = 22;
                        cost[(y * w + x) * n + (truth + 3) % n] = 20;
                    }
                }
            }
            let raw_wrong = (0..h).filter(|&y| wta(&cost, n, y * w + col) != truth);
            assert_eq!(raw_wrong.count(), h, "seed {seed}: raw WTA must miss");

            let params = SgmParams {
                paths,
                ..SgmParams::default()
            };
            let mut out = vec![0; cost.len()];
            Aggregator::new(w, h, n)
                .aggregate(&params, &cost, 63, &mut out)
                .unwrap();
            for y in 0..h {
                assert_eq!(
                    wta(&out, n, y * w + col),
                    truth,
                    "{paths:?} seed {seed}: row {y} of the ambiguous column"
                );
                // The clean neighbours stay put.
                assert_eq!(wta(&out, n, y * w + col - 1), truth);
            }
        }
    }
}
