//! Calibration files, `stereoRectify` against OpenCV, and the rectification maps.
//!
//! The fixtures were written by OpenCV 4.14 (`cv2.FileStorage`, `cv2.stereoRectify`)
//! from one made-up 320x240 webcam pair; the expected numbers below are what OpenCV
//! printed for the same input.

use std::path::PathBuf;

use camera::GrayFrame;
use camera::calib::remap::rectify_coordinates;
use camera::calib::{
    CalibError, CameraModel, Distortion, Extrinsics, Rectifier, RemapTable, StereoCalibration,
    remap_reference, stereo_rectify,
};
use proptest::prelude::*;

fn fixture(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures")
        .join(name)
}

// cv2.stereoRectify(K1, D1, K2, D2, (320, 240), R, T) with OpenCV 4.14.0.
const CV_R1: [[f64; 3]; 3] = [
    [
        0.9997154820069836,
        -0.021956268373766685,
        -0.009320800107481594,
    ],
    [
        0.02189894845980369,
        0.9997409158261831,
        -0.006207840154174018,
    ],
    [
        0.009454686240132914,
        0.0060019581907945225,
        0.9999372907367624,
    ],
];
const CV_R2: [[f64; 3]; 3] = [
    [
        0.9997731345963229,
        -0.017969778563004177,
        0.011435313631003613,
    ],
    [
        0.017899623246288656,
        0.9998205157855531,
        0.006208035273063887,
    ],
    [
        -0.011544818191887882,
        -0.0060019390789374984,
        0.9999153433667317,
    ],
];
const CV_F: f64 = 260.55;
const CV_CX: f64 = 159.66392135620117;
const CV_CY: f64 = 120.83269882202148;
const CV_P2_TX: f64 = -15.949278339468842;
// cv2.initUndistortRectifyMap(K, D, R_i, P_i, (320, 240), CV_32FC1) at (u, v).
const CV_MAP_LEFT: [(usize, usize, f64, f64); 5] = [
    (0, 0, 23.49378776550293, 19.49839210510254),
    (160, 120, 163.9806365966797, 119.42191314697266),
    (319, 239, 303.6951599121094, 219.46253967285156),
    (37, 201, 52.12745666503906, 196.28955078125),
    (300, 15, 285.9282531738281, 23.712209701538086),
];
const CV_MAP_RIGHT: [(usize, usize, f64, f64); 5] = [
    (0, 0, 13.818931579589844, 17.175907135009766),
    (160, 120, 155.69708251953125, 119.4906005859375),
    (319, 239, 297.27252197265625, 221.11624145507812),
    (37, 201, 42.93844985961914, 196.78695678710938),
    (300, 15, 280.6224060058594, 23.036848068237305),
];

fn close3(a: &[[f64; 3]; 3], b: &[[f64; 3]; 3], tol: f64) {
    for i in 0..3 {
        for j in 0..3 {
            assert!(
                (a[i][j] - b[i][j]).abs() < tol,
                "[{i}][{j}]: {} vs {}",
                a[i][j],
                b[i][j]
            );
        }
    }
}

#[test]
fn reads_an_opencv_filestorage_file() {
    let cal = StereoCalibration::load(&[fixture("opencv_stereo.yaml")]).unwrap();
    assert_eq!(cal.image_size, Some((320, 240)));
    assert_eq!(cal.left.fx(), 260.5);
    assert_eq!(cal.right.cy(), 121.9);
    assert_eq!(cal.left.distortion.k1, -0.28);
    assert_eq!(cal.left.distortion.k3, -0.012);
    assert_eq!(cal.rms, Some(0.21));
    let e = cal.extrinsics.unwrap();
    assert_eq!(e.t, [-0.0612, 0.0011, -0.0007]);
    let r = cal.rectification.unwrap();
    close3(&r.r1, &CV_R1, 1e-15);
    assert_eq!(r.p2[0][3], CV_P2_TX);
    assert!((r.baseline() - 0.061214).abs() < 1e-5, "{}", r.baseline());
    assert_eq!(r.focal_length(), CV_F);
    assert_eq!(r.disparity_offset(), 0.0);
}

#[test]
fn stereo_rectify_matches_opencv() {
    let cal = StereoCalibration::load(&[fixture("opencv_extrinsics_only.yaml")]).unwrap();
    assert!(cal.rectification.is_none());
    let r = stereo_rectify(&cal.left, &cal.right, (320, 240), &cal.extrinsics.unwrap());
    close3(&r.r1, &CV_R1, 1e-12);
    close3(&r.r2, &CV_R2, 1e-12);
    assert!((r.p1[0][0] - CV_F).abs() < 1e-12);
    assert_eq!(r.p1[1][1], r.p1[0][0]);
    // OpenCV averages the corners in single precision, hence the looser tolerance.
    assert!((r.p1[0][2] - CV_CX).abs() < 1e-3, "cx {}", r.p1[0][2]);
    assert!((r.p1[1][2] - CV_CY).abs() < 1e-3, "cy {}", r.p1[1][2]);
    assert_eq!((r.p2[0][2], r.p2[1][2]), (r.p1[0][2], r.p1[1][2]));
    assert!((r.p2[0][3] - CV_P2_TX).abs() < 1e-9, "tx {}", r.p2[0][3]);
    assert_eq!(r.p2[1][3], 0.0);
}

#[test]
fn rectify_maps_match_opencv() {
    let cal = StereoCalibration::load(&[fixture("opencv_stereo.yaml")]).unwrap();
    let rect = cal.rectification.unwrap();
    for (cam, r, p, golden) in [
        (&cal.left, &rect.r1, &rect.p1, &CV_MAP_LEFT),
        (&cal.right, &rect.r2, &rect.p2, &CV_MAP_RIGHT),
    ] {
        let (mx, my) = rectify_coordinates(cam, r, p, 320, 240).unwrap();
        for &(u, v, x, y) in golden {
            let i = v * 320 + u;
            // OpenCV stores the map as f32.
            assert!(
                (mx[i] - x).abs() < 1e-4 && (my[i] - y).abs() < 1e-4,
                "({u}, {v}): ({}, {}) vs ({x}, {y})",
                mx[i],
                my[i]
            );
        }
    }
}

#[test]
fn ros_camera_info_pairs_read_the_same_rectification() {
    let ros =
        StereoCalibration::load(&[fixture("ros_left.yaml"), fixture("ros_right.yaml")]).unwrap();
    let cv = StereoCalibration::load(&[fixture("opencv_stereo.yaml")]).unwrap();
    assert_eq!(ros.image_size, Some((320, 240)));
    assert_eq!(ros.left, cv.left);
    assert_eq!(ros.right, cv.right);
    let (a, b) = (ros.rectification.unwrap(), cv.rectification.unwrap());
    close3(&a.r2, &b.r2, 1e-15);
    assert_eq!(a.p2, b.p2);
}

#[test]
fn split_intrinsics_and_extrinsics_files_merge() {
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string(fixture("opencv_stereo.yaml")).unwrap();
    let cut = text.find("R: !!opencv-matrix").unwrap();
    let intr = dir.path().join("intrinsics.yml");
    let extr = dir.path().join("extrinsics.yml");
    std::fs::write(&intr, &text[..cut]).unwrap();
    std::fs::write(&extr, format!("%YAML:1.0\n---\n{}", &text[cut..])).unwrap();
    let merged = StereoCalibration::load(&[&intr, &extr]).unwrap();
    assert_eq!(
        merged,
        StereoCalibration::load(&[fixture("opencv_stereo.yaml")]).unwrap()
    );
    // The same key in both is refused.
    let err = StereoCalibration::load(&[&intr, &intr]).unwrap_err();
    assert!(err.to_string().contains("is in both"), "{err}");
}

fn opencv_error(edit: impl Fn(String) -> String) -> String {
    let text = std::fs::read_to_string(fixture("opencv_stereo.yaml")).unwrap();
    match StereoCalibration::from_opencv_yaml(&edit(text), "calib.yaml") {
        Ok(_) => panic!("edited calibration was accepted"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn malformed_calibrations_name_the_key() {
    type Edit = Box<dyn Fn(String) -> String>;
    let cases: Vec<(Edit, &str)> = vec![
        (
            Box::new(|t| t.replace("K2:", "K9:")),
            "calib.yaml: missing `K2` or `M2` or `cameraMatrix2`",
        ),
        (
            Box::new(|t| t.replacen("rows: 3", "rows: 2", 1)),
            "`K1` says 2x3 but has 9 values",
        ),
        (
            Box::new(|t| t.replacen("260.5", "abc", 1)),
            "`K1` `abc` is not a number",
        ),
        (
            Box::new(|t| t.replacen("260.5", "-260.5", 1)),
            "`K1` is not a camera matrix",
        ),
        (
            Box::new(|t| {
                t.replacen(
                    "cols: 5\n   dt: d\n   data: [ -0.26",
                    "cols: 7\n   dt: d\n   data: [ 1., 2., -0.26",
                    1,
                )
            }),
            "`D2` has 7 coefficients; expected 4, 5 or 8",
        ),
        (
            Box::new(|t| t.replacen("0.99977151144381238", "1.5", 1)),
            "`R` is not a rotation matrix",
        ),
        (
            Box::new(|t| t.replace("T: !!opencv-matrix", "X: !!opencv-matrix")),
            "missing `T`",
        ),
        (
            Box::new(|t| t.replace("P2: !!opencv-matrix", "X: !!opencv-matrix")),
            "missing `P2`",
        ),
        (
            Box::new(|t| t.replace("image_height: 240", "")),
            "missing `image_height`",
        ),
        (
            Box::new(|t| t.replace("image_width: 320", "image_width: 0")),
            "invalid size 0x240",
        ),
        (
            Box::new(|t| {
                t.replace("data: [ -0.28000000000000003, 0.089999999999999997,\n       0.0011999999999999999, -0.00080000000000000004, -0.012 ]", "data: 5")
            }),
            "`D1` `data` must be a [ ... ] list",
        ),
        (
            Box::new(|t| t.replace("data: [ 260.5", "data: 260.5")),
            "line 10: unexpected indentation",
        ),
        (Box::new(|t| format!("{t}\n  - 1\n")), "line"),
    ];
    for (edit, expected) in cases {
        let err = opencv_error(edit);
        assert!(err.contains(expected), "`{err}` lacks `{expected}`");
    }
    // A plumb-bob D with 4 coefficients is fine.
    let text = std::fs::read_to_string(fixture("opencv_stereo.yaml")).unwrap();
    let four = text
        .replacen(
            "-0.00050000000000000001, 0.001, 0. ]",
            "-0.00050000000000000001, 0.001 ]",
            1,
        )
        .replacen(
            "cols: 5\n   dt: d\n   data: [ -0.26",
            "cols: 4\n   dt: d\n   data: [ -0.26",
            1,
        );
    assert!(StereoCalibration::from_opencv_yaml(&four, "x").is_ok());
}

#[test]
fn a_calibration_nested_50000_deep_is_one_line_of_error() {
    // It used to overflow the stack of `run --calib`.
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("deep.yaml");
    let n = 50_000;
    std::fs::write(
        &path,
        format!("%YAML:1.0\nK1: {}{}\n", "[".repeat(n), "]".repeat(n)),
    )
    .unwrap();
    let e = StereoCalibration::load(&[&path]).unwrap_err().to_string();
    assert_eq!(
        e,
        format!("{}: line 2: nested deeper than 64 levels", path.display())
    );
}

#[test]
fn malformed_ros_files_name_the_file_and_key() {
    let left = std::fs::read_to_string(fixture("ros_left.yaml")).unwrap();
    let right = std::fs::read_to_string(fixture("ros_right.yaml")).unwrap();
    let try_pair = |l: &str, r: &str| {
        StereoCalibration::from_ros_pair(l, "left.yaml", r, "right.yaml")
            .unwrap_err()
            .to_string()
    };
    let e = try_pair(&left.replace("plumb_bob", "equidistant"), &right);
    assert!(
        e.contains("left.yaml: `distortion_model` `equidistant` is not supported"),
        "{e}"
    );
    let e = try_pair(&left, &right.replace("projection_matrix", "projection"));
    assert!(e.contains("right.yaml: missing `projection_matrix`"), "{e}");
    let e = try_pair(
        &left,
        &right.replace("image_width: 320", "image_width: 640"),
    );
    assert!(
        e.contains("left.yaml is for Some((320, 240)) but right.yaml is for Some((640, 240))"),
        "{e}"
    );
    let e = try_pair(&left, &right.replace("cols: 4", "cols: 3"));
    assert!(
        e.contains("`projection_matrix` says 3x3 but has 12 values"),
        "{e}"
    );
    let vertical = right.replace(
        "-15.949278339468842, 0.0, 260.55, 120.83269882202148, 0.0",
        "0.0, 0.0, 260.55, 120.83269882202148, -15.9",
    );
    let e = try_pair(&left, &vertical);
    assert!(e.contains("vertical stereo"), "{e}");
    let e = StereoCalibration::load(&[fixture("nope.yaml")]).unwrap_err();
    assert!(matches!(e, CalibError::Io { .. }), "{e}");
    let e = StereoCalibration::load::<PathBuf>(&[]).unwrap_err();
    assert!(e.to_string().contains("got 0"), "{e}");
}

fn identity_calibration(w: usize, h: usize) -> StereoCalibration {
    let cam = CameraModel::ideal(200.0, (w as f64 - 1.0) / 2.0, (h as f64 - 1.0) / 2.0);
    let p = |tx: f64| {
        [
            [200.0, 0.0, cam.cx(), tx],
            [0.0, 200.0, cam.cy(), 0.0],
            [0.0, 0.0, 1.0, 0.0],
        ]
    };
    let i = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    StereoCalibration {
        image_size: Some((w, h)),
        left: cam,
        right: cam,
        extrinsics: None,
        rectification: Some(camera::calib::Rectification {
            r1: i,
            r2: i,
            p1: p(0.0),
            p2: p(-12.0),
        }),
        rms: None,
    }
}

#[test]
fn an_identity_calibration_is_an_identity_remap() {
    let (w, h) = (31, 17);
    let rect = Rectifier::new(&identity_calibration(w, h), w, h).unwrap();
    let left = GrayFrame::from_fn(w, h, |x, y| (x * 8 + y * 3) as u8).unwrap();
    let right = GrayFrame::from_fn(w, h, |x, y| ((x * 13) ^ (y * 7)) as u8).unwrap();
    let pair = camera::StereoPair::new(
        left.clone(),
        right.clone(),
        std::time::Duration::from_millis(7),
        std::time::Duration::ZERO,
        4,
    )
    .unwrap();
    let out = rect.rectify(&pair).unwrap();
    assert_eq!(out.left(), &left);
    assert_eq!(out.right(), &right);
    assert_eq!((out.timestamp(), out.sequence()), (pair.timestamp(), 4));
    assert_eq!(rect.rectification().baseline(), 12.0 / 200.0);
    // Wrong frame sizes are refused, not read out of bounds.
    let small = camera::StereoPair::new(
        GrayFrame::filled(30, 17, 0).unwrap(),
        GrayFrame::filled(30, 17, 0).unwrap(),
        Default::default(),
        Default::default(),
        0,
    )
    .unwrap();
    assert!(matches!(
        rect.rectify(&small),
        Err(CalibError::FrameSize {
            expected_width: 31,
            width: 30,
            ..
        })
    ));
}

/// The ideal (undistorted) scene: smooth, so bilinear sampling is nearly exact.
fn scene(u: f64, v: f64) -> f64 {
    128.0 + 70.0 * (u / 11.0).sin() * (v / 13.0).cos() + 30.0 * ((u + v) / 23.0).sin()
}

#[test]
fn undistorting_a_synthetically_distorted_image_recovers_the_scene() {
    let (w, h) = (161, 121);
    let cam = CameraModel {
        k: [[150.0, 0.0, 80.3], [0.0, 149.0, 60.6], [0.0, 0.0, 1.0]],
        distortion: Distortion {
            k1: -0.25,
            k2: 0.08,
            p1: 0.001,
            p2: -0.0015,
            k3: -0.01,
            ..Distortion::default()
        },
    };
    // Render what the lens sees: each raw pixel shows the scene at its undistorted point.
    let raw = GrayFrame::from_fn(w, h, |x, y| {
        let (xn, yn) = cam.undistort_pixel(x as f64, y as f64, 50);
        scene(cam.fx() * xn + cam.cx(), cam.fy() * yn + cam.cy()).round() as u8
    })
    .unwrap();
    let i = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    let p = [
        [cam.fx(), 0.0, cam.cx(), 0.0],
        [0.0, cam.fy(), cam.cy(), 0.0],
        [0.0, 0.0, 1.0, 0.0],
    ];
    let table = RemapTable::rectify(&cam, &i, &p, w, h).unwrap();
    let mut out = GrayFrame::filled(w, h, 0).unwrap();
    table.apply(&raw, &mut out).unwrap();
    let (mut worst, mut sum, mut n) = (0.0f64, 0.0, 0);
    for y in 10..h - 10 {
        for x in 10..w - 10 {
            let e = (f64::from(out.get(x, y).unwrap()) - scene(x as f64, y as f64)).abs();
            worst = worst.max(e);
            sum += e;
            n += 1;
        }
    }
    let mean = sum / n as f64;
    assert!(worst <= 4.0 && mean <= 1.0, "worst {worst}, mean {mean}");
    // And the distortion model round-trips points.
    for (x, y) in [(0.0, 0.0), (0.3, -0.2), (-0.5, 0.4)] {
        let (xd, yd) = cam.distortion.distort(x, y);
        let (xu, yu) = cam.distortion.undistort(xd, yd, 50);
        assert!(
            (xu - x).abs() < 1e-9 && (yu - y).abs() < 1e-9,
            "({x}, {y}) -> ({xu}, {yu})"
        );
    }
}

#[test]
fn rectified_views_put_a_point_on_one_row_at_the_right_disparity() {
    let cal = StereoCalibration::load(&[fixture("opencv_extrinsics_only.yaml")]).unwrap();
    let e: Extrinsics = cal.extrinsics.unwrap();
    let rect = Rectifier::new(&cal, 320, 240).unwrap();
    let r = *rect.rectification();
    let (f, cx, cy) = (r.p1[0][0], r.p1[0][2], r.p1[1][2]);
    let (lx, ly) = rectify_coordinates(&cal.left, &r.r1, &r.p1, 320, 240).unwrap();
    let (rx, ry) = rectify_coordinates(&cal.right, &r.r2, &r.p2, 320, 240).unwrap();
    let mul = |m: &[[f64; 3]; 3], v: [f64; 3]| {
        [0, 1, 2].map(|i| m[i][0] * v[0] + m[i][1] * v[1] + m[i][2] * v[2])
    };
    let tr = |m: &[[f64; 3]; 3]| [0, 1, 2].map(|i| [m[0][i], m[1][i], m[2][i]]);
    for (u, v, z) in [(160usize, 120usize, 1.0), (40, 30, 0.5), (290, 210, 2.0)] {
        // The point seen at rectified left pixel (u, v) at depth z.
        let x_rect = [(u as f64 - cx) / f * z, (v as f64 - cy) / f * z, z];
        let x_left = mul(&tr(&r.r1), x_rect);
        // Where the raw left camera sees it must be where the left map reads.
        let (pu, pv) = cal
            .left
            .project_normalized(x_left[0] / x_left[2], x_left[1] / x_left[2]);
        let i = v * 320 + u;
        assert!(
            (lx[i] - pu).abs() < 1e-6 && (ly[i] - pv).abs() < 1e-6,
            "left map at ({u}, {v})"
        );
        // In the rectified right view it is on the same row, shifted by f * B / z.
        let x_right = mul(&e.r, x_left);
        let x_right = [
            x_right[0] + e.t[0],
            x_right[1] + e.t[1],
            x_right[2] + e.t[2],
        ];
        let q = mul(&r.r2, x_right);
        let (ur, vr) = (f * q[0] / q[2] + cx, f * q[1] / q[2] + cy);
        assert!((vr - v as f64).abs() < 1e-9, "row {vr} vs {v}");
        let d = u as f64 - ur;
        assert!((d - f * r.baseline() / z).abs() < 1e-6, "disparity {d}");
        // And the right map reads the raw right pixel of that point (checked where the
        // rectified position happens to be near a pixel: interpolate the map).
        let (u0, frac) = (ur.floor() as usize, ur - ur.floor());
        let j = v * 320 + u0;
        let mx = rx[j] * (1.0 - frac) + rx[j + 1] * frac;
        let my = ry[j] * (1.0 - frac) + ry[j + 1] * frac;
        let (pu, pv) = cal
            .right
            .project_normalized(x_right[0] / x_right[2], x_right[1] / x_right[2]);
        assert!(
            (mx - pu).abs() < 0.05 && (my - pv).abs() < 0.05,
            "right map ({mx}, {my}) vs ({pu}, {pv})"
        );
    }
}

#[test]
fn a_calibration_scales_to_the_same_aspect_ratio_only() {
    let cal = StereoCalibration::load(&[fixture("opencv_stereo.yaml")]).unwrap();
    let half = cal.scaled_to(160, 120).unwrap();
    assert_eq!(half.left.fx(), 130.25);
    assert_eq!(half.left.cx(), (161.2 + 0.5) / 2.0 - 0.5);
    let r = half.rectification.unwrap();
    assert!((r.baseline() - cal.rectification.unwrap().baseline()).abs() < 1e-12);
    assert!(Rectifier::new(&cal, 160, 120).is_ok());
    let err = Rectifier::new(&cal, 320, 200).unwrap_err();
    assert!(
        matches!(
            err,
            CalibError::SizeMismatch {
                calib_width: 320,
                calib_height: 240,
                width: 320,
                height: 200
            }
        ),
        "{err}"
    );
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    /// The fixed-point kernel against the float reference on odd sizes and random maps
    /// that wander off the image: within one grey level everywhere.
    #[test]
    fn fixed_point_remap_is_within_one_level_of_float(
        sw in 1usize..40, sh in 1usize..30, w in 1usize..40, h in 1usize..30,
        seed in any::<u64>(),
    ) {
        let mut s = seed;
        let mut next = move || {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64
        };
        let src = GrayFrame::from_fn(sw, sh, |_, _| (next() * 256.0) as u8).unwrap();
        let n = w * h;
        let mut mx = Vec::with_capacity(n);
        let mut my = Vec::with_capacity(n);
        for _ in 0..n {
            mx.push(next() * (sw as f64 + 4.0) - 2.0);
            my.push(next() * (sh as f64 + 4.0) - 2.0);
        }
        mx[0] = f64::NAN;
        let table = RemapTable::from_float_map(sw, sh, w, h, &mx, &my).unwrap();
        let mut out = GrayFrame::filled(w, h, 77).unwrap();
        table.apply(&src, &mut out).unwrap();
        let reference = remap_reference(&src, w, h, &mx, &my);
        for (i, (a, b)) in out.data().iter().zip(reference.data()).enumerate() {
            prop_assert!(a.abs_diff(*b) <= 1, "pixel {i}: fixed {a} vs float {b} at ({}, {})", mx[i], my[i]);
        }
    }
}

#[test]
fn remap_tables_refuse_wrong_inputs() {
    assert!(RemapTable::from_float_map(4, 4, 2, 2, &[0.0; 3], &[0.0; 4]).is_err());
    assert!(RemapTable::from_float_map(0, 4, 2, 2, &[0.0; 4], &[0.0; 4]).is_err());
    let t = RemapTable::from_float_map(4, 4, 2, 2, &[0.0; 4], &[0.0; 4]).unwrap();
    let mut out = GrayFrame::filled(2, 2, 0).unwrap();
    assert!(
        t.apply(&GrayFrame::filled(5, 4, 0).unwrap(), &mut out)
            .is_err()
    );
    assert!(
        t.apply(
            &GrayFrame::filled(4, 4, 0).unwrap(),
            &mut GrayFrame::filled(3, 2, 0).unwrap()
        )
        .is_err()
    );
}

/// `tools/calibrate.py`'s output (from `tools/test_calibrate.py`'s synthetic 640x480
/// views, true baseline 0.06001) reads, and serves the robot's 320x240 too.
#[test]
fn reads_what_tools_calibrate_py_writes() {
    let cal = StereoCalibration::load(&[fixture("calibrate_py_output.yaml")]).unwrap();
    assert_eq!(cal.image_size, Some((640, 480)));
    let rms = cal.rms.unwrap();
    assert!(rms > 0.0 && rms < 0.5, "{rms}");
    let rect = Rectifier::new(&cal, 640, 480).unwrap();
    let b = rect.rectification().baseline();
    assert!((b - 0.06001).abs() < 0.0012, "{b}");
    let small = Rectifier::new(&cal, 320, 240).unwrap();
    assert!((small.rectification().baseline() - b).abs() < 1e-12);
    assert!(
        (small.rectification().focal_length() * 2.0 - rect.rectification().focal_length()).abs()
            < 1e-9
    );
    // Computing the rectification from R, T alone gives OpenCV's numbers back.
    let computed = stereo_rectify(&cal.left, &cal.right, (640, 480), &cal.extrinsics.unwrap());
    let stored = cal.rectification.unwrap();
    close3(&computed.r1, &stored.r1, 1e-9);
    assert!((computed.p2[0][3] - stored.p2[0][3]).abs() < 1e-6);
    assert!((computed.p1[0][2] - stored.p1[0][2]).abs() < 1e-3);
}
