//! The inputs the fuzzers found (kept under `fuzz/regressions/`), replayed on stable the way
//! their fuzz targets read them: each must be refused with a one-line error, not a panic, a
//! stack overflow or a huge allocation.

#[path = "../../../fuzz/regressions/kept.rs"]
mod kept;
use kept::{kept, refused};

use camera::calib::StereoCalibration;
use camera::replay::{FRAMES_CSV, PAIRS_DIR, Recording, SETTINGS_FILE};

#[test]
fn calibration_inputs_are_refused() {
    for (path, bytes) in kept("calib_yaml") {
        let text = String::from_utf8(bytes).unwrap();
        match text.split_once('\0') {
            None => refused(
                &path,
                StereoCalibration::from_opencv_yaml(&text, "calib.yaml"),
            ),
            Some((l, r)) => refused(
                &path,
                StereoCalibration::from_ros_pair(l, "left.yaml", r, "right.yaml"),
            ),
        }
    }
}

#[test]
fn recording_inputs_are_refused() {
    for (path, bytes) in kept("recording") {
        // frames.csv, settings.json and the PNG of every pair, split at NUL bytes.
        let mut parts = bytes.splitn(3, |&b| b == 0);
        let mut part = || parts.next().unwrap_or_default();
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join(FRAMES_CSV), part()).unwrap();
        std::fs::write(dir.path().join(SETTINGS_FILE), part()).unwrap();
        let png = part();
        std::fs::create_dir(dir.path().join(PAIRS_DIR)).unwrap();
        for seq in 0..3 {
            for side in ["left", "right"] {
                let name = format!("{PAIRS_DIR}/{seq:06}-{side}.png");
                std::fs::write(dir.path().join(name), png).unwrap();
            }
        }
        refused(&path, Recording::open(dir.path()));
    }
}
