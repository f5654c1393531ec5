//! A recording folder: `frames.csv`, `settings.json` and one PNG (split at the first two
//! NUL bytes), written as every pair of sequences 0 to 2; opened, checked and two pairs
//! played without waiting, at the pacing the settings text names if it is one (`fastest`,
//! `7.5`), else at the recorded pace.
//!
//! Seeds: `frames.csv` and `settings.json` of a `stereopilot sim --record` run, with a
//! Tsukuba mask as the PNG.
#![no_main]

use std::sync::OnceLock;
use std::time::Duration;

use camera::replay::{FRAMES_CSV, PAIRS_DIR, Recording, SETTINGS_FILE};
use camera::{FrameSource, Pacing};
use libfuzzer_sys::fuzz_target;
use tempfile::TempDir;

fn folder() -> &'static TempDir {
    static DIR: OnceLock<TempDir> = OnceLock::new();
    DIR.get_or_init(|| {
        let dir = tempfile::tempdir().expect("temporary folder");
        std::fs::create_dir(dir.path().join(PAIRS_DIR)).unwrap();
        dir
    })
}

fuzz_target!(|data: &[u8]| {
    let mut parts = data.splitn(3, |&b| b == 0);
    let csv = parts.next().unwrap_or_default();
    let settings = parts.next().unwrap_or_default();
    let png = parts.next().unwrap_or_default();
    let dir = folder().path();
    std::fs::write(dir.join(FRAMES_CSV), csv).unwrap();
    std::fs::write(dir.join(SETTINGS_FILE), settings).unwrap();
    for seq in 0..3 {
        for side in ["left", "right"] {
            std::fs::write(dir.join(format!("{PAIRS_DIR}/{seq:06}-{side}.png")), png).unwrap();
        }
    }
    let recording = match Recording::open(dir) {
        Ok(r) => r,
        Err(e) => {
            assert!(!e.to_string().contains('\n'), "{e}");
            return;
        }
    };
    assert!(!recording.rows().is_empty());
    let size = recording.size();
    let pacing = std::str::from_utf8(settings)
        .ok()
        .and_then(|s| s.parse::<Pacing>().ok())
        .unwrap_or(Pacing::Recorded);
    let mut source = recording.into_source(pacing);
    for _ in 0..2 {
        match source.next_pair(Duration::ZERO) {
            Ok(Some(pair)) => assert_eq!((pair.width(), pair.height()), size),
            Ok(None) => break,
            Err(e) => assert!(!e.to_string().contains('\n'), "{e}"),
        }
    }
});
