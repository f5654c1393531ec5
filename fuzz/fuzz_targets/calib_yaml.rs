//! Calibration YAML: one OpenCV FileStorage text, or (split at the first NUL byte) a pair
//! of ROS camera_info texts, also read as two OpenCV files to merge; what parses builds
//! rectification maps at a small size and rectifies a pair.
//!
//! Seeds: `crates/camera/tests/fixtures/*.yaml` and the ROS pair joined by a NUL.
#![no_main]

use std::sync::OnceLock;
use std::time::Duration;

use camera::calib::{Rectifier, StereoCalibration};
use camera::{GrayFrame, StereoPair};
use libfuzzer_sys::fuzz_target;
use tempfile::TempDir;

/// Where the two-file case is written for `StereoCalibration::load`.
fn scratch() -> &'static TempDir {
    static DIR: OnceLock<TempDir> = OnceLock::new();
    DIR.get_or_init(|| tempfile::tempdir().expect("temporary folder"))
}

fn check(cal: Result<StereoCalibration, camera::calib::CalibError>) {
    let cal = match cal {
        Ok(c) => c,
        Err(e) => {
            assert!(!e.to_string().contains('\n'), "{e}");
            return;
        }
    };
    // A 4:3 calibration scales to 32x24; a small one of another shape is used as it is.
    let mut sizes = vec![(32, 24)];
    sizes.extend(cal.image_size.filter(|&(w, h)| w * h <= 64 * 64));
    for (w, h) in sizes {
        let Ok(rect) = Rectifier::new(&cal, w, h) else {
            continue;
        };
        let frame = |v: u8| GrayFrame::new(w, h, (0..w * h).map(|i| i as u8 ^ v).collect());
        let pair = StereoPair::new(
            frame(0).unwrap(),
            frame(0x55).unwrap(),
            Duration::ZERO,
            Duration::ZERO,
            0,
        )
        .unwrap();
        let out = rect.rectify(&pair).expect("frames of the map's size");
        assert_eq!((out.width(), out.height()), (w, h));
    }
}

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    match text.split_once('\0') {
        None => check(StereoCalibration::from_opencv_yaml(text, "calib.yaml")),
        Some((left, right)) => {
            check(StereoCalibration::from_ros_pair(
                left,
                "left.yaml",
                right,
                "right.yaml",
            ));
            let dir = scratch().path();
            let (a, b) = (dir.join("a.yaml"), dir.join("b.yaml"));
            std::fs::write(&a, left).unwrap();
            std::fs::write(&b, right).unwrap();
            check(StereoCalibration::load(&[a, b]));
        }
    }
});
