//! Synthetic pairs with known piecewise-constant disparity are recovered exactly away from
//! borders, discontinuities and occlusions, by both modes and both costs.

use stereo::synthetic::{Layer, Pair, Scene};
use stereo::{Cost, DisparityMap, DisparityRange, MatchParams, Matcher, Mode, Window};

fn scene() -> Pair {
    Scene {
        width: 161,
        height: 97,
        background: 3,
        layers: vec![
            Layer {
                x0: 40,
                y0: 20,
                x1: 100,
                y1: 70,
                disparity: 11,
            },
            Layer {
                x0: 110,
                y0: 10,
                x1: 150,
                y1: 90,
                disparity: 17,
            },
        ],
        seed: 7,
    }
    .render()
}

fn run(p: &Pair, params: MatchParams) -> (DisparityMap, Option<DisparityMap>) {
    let (w, h) = (p.left.width(), p.left.height());
    let mut m = Matcher::new(params, w, h).unwrap();
    let mut out = DisparityMap::new(w, h);
    m.compute(&p.left.view(), &p.right.view(), &mut out)
        .unwrap();
    (out, m.block_map().cloned())
}

/// Whether every pixel of the rectangle shows the same surface, visible in the right image.
fn clean(p: &Pair, x0: usize, y0: usize, x1: usize, y1: usize) -> bool {
    let w = p.left.width();
    let s = p.surface[y0 * w + x0];
    (y0..y1).all(|y| (x0..x1).all(|x| p.surface[y * w + x] == s && p.visible_in_right[y * w + x]))
}

fn params(cost: Cost, mode: Mode, win: u32) -> MatchParams {
    MatchParams {
        cost,
        mode,
        window: Window::new(win).unwrap(),
        range: DisparityRange::new(0, 24).unwrap(),
        ..Default::default()
    }
}

#[test]
fn dense_recovers_exact_disparity_in_clean_windows() {
    let p = scene();
    let (w, h) = (p.left.width(), p.left.height());
    for cost in [Cost::Sad, Cost::Ssd] {
        for win in [5, 9] {
            let (out, _) = run(&p, params(cost, Mode::Dense, win));
            let r = (win / 2) as usize;
            let mut checked = 0;
            for y in r..h - r {
                // Far enough from the left edge that the whole range is searched.
                for x in (r + 24)..w - r {
                    if clean(&p, x - r, y - r, x + r + 1, y + r + 1) {
                        assert_eq!(
                            out.get(x, y),
                            p.truth.get(x, y),
                            "{cost:?} {win} at ({x},{y})"
                        );
                        checked += 1;
                    }
                }
            }
            assert!(checked > 5000, "only {checked} pixels checked");
        }
    }
}

#[test]
fn grid_recovers_exact_disparity_in_clean_blocks() {
    let p = scene();
    let (w, h) = (p.left.width(), p.left.height());
    for cost in [Cost::Sad, Cost::Ssd] {
        for n in [5usize, 9] {
            let (full, blocks) = run(&p, params(cost, Mode::Grid, n as u32));
            let blocks = blocks.unwrap();
            assert_eq!(
                (blocks.width(), blocks.height()),
                (w.div_ceil(n), h.div_ceil(n))
            );
            let mut checked = 0;
            for by in 0..h / n {
                for bx in 24usize.div_ceil(n)..w / n {
                    let (x0, y0) = (bx * n, by * n);
                    if clean(&p, x0, y0, x0 + n, y0 + n) {
                        let want = p.truth.get(x0, y0);
                        assert_eq!(blocks.get(bx, by), want, "{cost:?} {n} block ({bx},{by})");
                        // Every pixel of the full-size map takes its block's value.
                        assert!((y0..y0 + n).all(|y| (x0..x0 + n).all(|x| full.get(x, y) == want)));
                        checked += 1;
                    }
                }
            }
            assert!(checked > 60, "only {checked} blocks checked");
        }
    }
}

#[test]
fn only_the_left_edge_is_invalid_and_its_search_is_clamped() {
    let p = scene();
    let (w, h) = (p.left.width(), p.left.height());
    let (out, _) = run(&p, params(Cost::Sad, Mode::Dense, 9));
    for y in 0..h {
        for x in 0..w {
            // Only the left edge, which the right camera cannot see, is invalid; other
            // borders are matched with clipped windows.
            let border = x < 4;
            assert_eq!(out.get(x, y).is_none(), border, "({x},{y})");
            if let Some(d) = out.get(x, y) {
                assert!(d as usize <= x - 4, "clamped search at ({x},{y}) gave {d}");
            }
        }
    }
}

#[test]
fn size_mismatch_is_an_error_not_a_panic() {
    let p = scene();
    let mut m = Matcher::new(params(Cost::Sad, Mode::Dense, 9), 160, 97).unwrap();
    let mut out = DisparityMap::new(160, 97);
    let err = m
        .compute(&p.left.view(), &p.right.view(), &mut out)
        .unwrap_err();
    assert!(err.to_string().contains("161x97"), "{err}");
}
