//! The command line's matching flags: the input, split at whitespace, is an argument list
//! for the binary's `MethodArgs` (plus `--pair WxH`, the size of the pair to match, at most
//! 48x32). Whatever clap and `MethodArgs::params` accept must either be refused by
//! `Matcher::new` or match a pair, without panicking and without allocating absurdly.
//!
//! Seeds: `fuzz/seeds/method/*`, the presets and flag combinations of README.md.
#![no_main]

// The binary's own file, unchanged; some of it (`threads`) is for the binary only.
#[allow(dead_code)]
#[path = "../../src/method.rs"]
mod method;

use clap::Parser;
use libfuzzer_sys::fuzz_target;
use stereo::{DisparityMap, GrayImage, Matcher};

#[derive(Parser)]
#[command(no_binary_name = true)]
struct Cli {
    #[command(flatten)]
    method: method::MethodArgs,
    /// The pair's size, see `pair_size`.
    #[arg(long, value_name = "WxH")]
    pair: Option<String>,
}

/// `WxH` with the sides clamped to `1..=48` and `1..=32`; 16x12 if unreadable.
fn pair_size(s: Option<&str>) -> (usize, usize) {
    let parsed = s
        .and_then(|s| s.split_once('x'))
        .and_then(|(a, b)| Some((a.parse::<u64>().ok()?, b.parse::<u64>().ok()?)));
    match parsed {
        Some((w, h)) => (w.clamp(1, 48) as usize, h.clamp(1, 32) as usize),
        None => (16, 12),
    }
}

/// A textured left image and the right one shifted by 3 pixels, from a seed.
fn pair(w: usize, h: usize, seed: u64) -> (GrayImage, GrayImage) {
    let mut x = seed | 1;
    let noise: Vec<u8> = (0..(w + 3) * h)
        .map(|_| {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            (x >> 56) as u8
        })
        .collect();
    let crop = |dx: usize| -> Vec<u8> {
        (0..h)
            .flat_map(|y| noise[y * (w + 3) + dx..y * (w + 3) + dx + w].iter().copied())
            .collect()
    };
    (
        GrayImage::from_vec(w, h, crop(0)).unwrap(),
        GrayImage::from_vec(w, h, crop(3)).unwrap(),
    )
}

fuzz_target!(|data: &[u8]| {
    let text = String::from_utf8_lossy(data);
    let Ok(cli) = Cli::try_parse_from(text.split_ascii_whitespace()) else {
        return;
    };
    let Ok(params) = cli.method.params(64) else {
        return;
    };
    let _ = method::describe(&params);
    let (w, h) = pair_size(cli.pair.as_deref());
    let Ok(mut matcher) = Matcher::new(params, w, h) else {
        return;
    };
    let seed = data.iter().fold(0xcbf2_9ce4_8422_2325u64, |a, &b| {
        (a ^ u64::from(b)).wrapping_mul(0x100_0000_01b3)
    });
    let (left, right) = pair(w, h, seed);
    let mut out = DisparityMap::new(w, h);
    matcher
        .compute(&left.view(), &right.view(), &mut out)
        .expect("images of the matcher's size");
});
