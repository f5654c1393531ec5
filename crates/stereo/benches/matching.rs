//! Matching throughput in pixel-disparities per second, swept over image size (QVGA, VGA),
//! disparity count (32, 64, 128), window (5, 9, 21), mode and cost, one thread.
//!
//!     cargo bench -p stereo                      # everything (a few minutes)
//!     cargo bench -p stereo -- 'dense/sad/320x240/64'

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use stereo::synthetic::{Layer, Scene};
use stereo::{Cost, DisparityMap, DisparityRange, MatchParams, Matcher, Mode, Window};

fn bench(c: &mut Criterion) {
    for (w, h) in [(320usize, 240usize), (640, 480)] {
        let pair = Scene {
            width: w,
            height: h,
            background: 4,
            layers: vec![Layer {
                x0: w / 4,
                y0: h / 4,
                x1: w / 2,
                y1: 3 * h / 4,
                disparity: 20,
            }],
            seed: 1,
        }
        .render();
        for (mode, mname) in [
            (Mode::Dense, "dense"),
            (Mode::Grid, "grid"),
            (Mode::Sgm, "sgm"),
        ] {
            for (cost, cname) in [
                (Cost::Sad, "sad"),
                (Cost::Ssd, "ssd"),
                (Cost::Census, "census"),
                (Cost::Zncc, "zncc"),
            ] {
                let mut group = c.benchmark_group(format!("{mname}/{cname}/{w}x{h}"));
                group.sample_size(10);
                for nd in [32u32, 64, 128] {
                    for win in [5u32, 9, 21] {
                        let params = MatchParams {
                            cost,
                            mode,
                            window: Window::new(if mode == Mode::Sgm { 1 } else { win }).unwrap(),
                            range: DisparityRange::new(0, nd).unwrap(),
                            ..Default::default()
                        };
                        if mode == Mode::Sgm && win != 5 {
                            continue; // SGM runs pixel-wise costs; one window is enough
                        }
                        let mut m = Matcher::new(params, w, h).unwrap();
                        let mut out = DisparityMap::new(w, h);
                        group.throughput(Throughput::Elements((w * h) as u64 * nd as u64));
                        group.bench_function(BenchmarkId::new(format!("{nd}"), win), |b| {
                            b.iter(|| {
                                m.compute(&pair.left.view(), &pair.right.view(), &mut out)
                                    .unwrap()
                            })
                        });
                    }
                }
                group.finish();
            }
        }
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
