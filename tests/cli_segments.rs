//! The segmentation-guided fill from the command line: `--segments` and its `--seg-*` flags
//! reach the matcher, show in the method's name, and bad values are refused with the value.

use std::path::Path;
use std::process::Output;

use stereo::GrayImage;
use stereopilot_io as sio;

mod common;
use common::{run, text};

fn context(o: &Output) -> String {
    format!(
        "status {:?}\nstdout:\n{}\nstderr:\n{}",
        o.status.code(),
        text(&o.stdout),
        text(&o.stderr)
    )
}

/// A 128x96 pair: a textured background at disparity 4 and, in front of it at 12, a plain
/// grey box with a textured rim (the inside of which no window can match).
fn pair(dir: &Path) -> (String, String) {
    let (w, h) = (128usize, 96usize);
    // Bright 3x3 blocks of well-mixed levels.
    let tex = |u: usize, y: usize, s: u32| {
        let mut v = ((u / 3) as u32).wrapping_mul(0x9E37_79B9)
            ^ ((y / 3) as u32).wrapping_mul(0x85EB_CA6B)
            ^ s;
        v ^= v >> 15;
        v = v.wrapping_mul(0x2C1B_3C6D);
        (150 + (v ^ (v >> 13)) % 100) as u8
    };
    let in_box = |x: usize, y: usize| (40..100).contains(&x) && (20..76).contains(&y);
    let flat = |x: usize, y: usize| (48..92).contains(&x) && (28..68).contains(&y);
    let surface = |x: usize, y: usize| -> u8 {
        if flat(x, y) {
            60
        } else if in_box(x, y) {
            tex(x, y, 1)
        } else {
            tex(x, y, 0)
        }
    };
    let mut left = vec![0u8; w * h];
    let mut right = vec![0u8; w * h];
    for y in 0..h {
        for x in 0..w {
            left[y * w + x] = surface(x, y);
            // The right pixel shows the box where the box, shifted by 12, covers it.
            let on_box = x + 12 < w && in_box(x + 12, y);
            right[y * w + x] = if on_box {
                surface(x + 12, y)
            } else {
                surface((x + 4).min(w - 1), y)
            };
        }
    }
    let (l, r) = (dir.join("l.png"), dir.join("r.png"));
    sio::write_png_gray(&l, &GrayImage::from_vec(w, h, left).unwrap()).unwrap();
    sio::write_png_gray(&r, &GrayImage::from_vec(w, h, right).unwrap()).unwrap();
    (
        l.to_string_lossy().into_owned(),
        r.to_string_lossy().into_owned(),
    )
}

#[test]
fn segments_fill_the_plain_box_and_name_themselves() {
    let dir = tempfile::tempdir().unwrap();
    let (l, r) = pair(dir.path());
    let args = |extra: &[&str]| {
        let mut a = vec!["disparity", &l, &r, "--pfm", "d.pfm", "--max-disp", "32"];
        a.extend_from_slice(extra);
        a.iter().map(|s| s.to_string()).collect::<Vec<_>>()
    };
    let go = |extra: &[&str]| {
        let a = args(extra);
        let a: Vec<&str> = a.iter().map(|s| s.as_str()).collect();
        let o = run(&a, dir.path());
        assert_eq!(o.status.code(), Some(0), "{}", context(&o));
        let map = sio::read_pfm_disparity(&dir.path().join("d.pfm")).unwrap();
        (text(&o.stdout), map)
    };
    let (plain_line, plain) = go(&["--preset", "steer"]);
    let (line, filled) = go(&["--preset", "steer", "--segments"]);
    assert!(!plain_line.contains("+segments"), "{plain_line}");
    assert!(line.contains(" +segments"), "{line}");
    let inside = |m: &stereo::DisparityMap| {
        (34..62)
            .flat_map(|y| (54..86).map(move |x| (x, y)))
            .filter(|&(x, y)| m.get(x, y).is_some_and(|d| (d - 12.0).abs() < 1.0))
            .count()
    };
    let n = 28 * 32;
    assert!(
        inside(&plain) < n / 4,
        "the plain box matched without the stage: {}",
        inside(&plain)
    );
    assert!(
        inside(&filled) > n * 9 / 10,
        "filled {} of {n} at the box's disparity",
        inside(&filled)
    );
    // A stage turned off again, or looser flags, still parse.
    let (line, _) = go(&[
        "--preset",
        "steer",
        "--segments",
        "--seg-k",
        "300",
        "--seg-share",
        "0.8",
    ]);
    assert!(line.contains("+segments"), "{line}");
    let (line, _) = go(&["--preset", "steer", "--segments", "false"]);
    assert!(!line.contains("+segments"), "{line}");
    // The planes preset is steer with the stage; `--segments false` takes it off again.
    // The line names the method, then the time.
    let method = |l: &str| l.split(": ").next().unwrap_or_default().to_string();
    let (line, planes) = go(&["--preset", "planes"]);
    assert_eq!(
        method(&line),
        method(&go(&["--preset", "steer", "--segments"]).0)
    );
    let bits =
        |m: &stereo::DisparityMap| m.as_slice().iter().map(|d| d.to_bits()).collect::<Vec<_>>();
    assert!(
        bits(&planes) == bits(&filled),
        "planes differs from steer --segments"
    );
    let (line, _) = go(&["--preset", "planes", "--segments", "false"]);
    assert_eq!(method(&line), method(&plain_line));
}

#[test]
fn segment_flags_are_checked() {
    let dir = tempfile::tempdir().unwrap();
    let (l, r) = pair(dir.path());
    for (extra, want) in [
        (
            &["--seg-k", "100"][..],
            "--seg-k sets the segmentation-guided fill, which is off",
        ),
        (
            &["--segments", "--seg-share", "1.5"][..],
            "segment inlier share is 1.5",
        ),
        (
            &["--segments", "--seg-reach", "40"][..],
            "segment reach is 40",
        ),
        (
            &["--segments", "--seg-min-inliers", "2"][..],
            "segment min inliers is 2",
        ),
        (
            &["--segments", "--seg-tolerance", "0"][..],
            "segment tolerance is 0",
        ),
    ] {
        let mut a = vec!["disparity", &l, &r, "--pfm", "d.pfm"];
        a.extend_from_slice(extra);
        let o = run(&a, dir.path());
        assert_eq!(o.status.code(), Some(2), "{extra:?}\n{}", context(&o));
        let err = text(&o.stderr);
        assert!(
            err.contains(want),
            "{extra:?}: want {want:?}\n{}",
            context(&o)
        );
        assert_eq!(err.lines().count(), 1, "{}", context(&o));
        assert!(
            !dir.path().join("d.pfm").exists(),
            "nothing written on exit 2"
        );
    }
}
