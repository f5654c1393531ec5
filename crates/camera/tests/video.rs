//! Video files through ffmpeg. With ffmpeg installed, tiny lossless videos are made here
//! from known frames and read back exactly; without it, the clear error is checked.

use std::io::Write;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::Duration;

use camera::video::{VideoInput, VideoOptions, VideoSource, find_program};
use camera::{FrameSource, Pacing, Recovery, SourceError};

const W: usize = 24;
const H: usize = 10;
const FRAMES: usize = 5;

fn frame(n: usize, w: usize, salt: usize) -> Vec<u8> {
    (0..w * H)
        .map(|i| ((i % w) * 9 + (i / w) * 17 + n * 31 + salt) as u8)
        .collect()
}

/// Encodes raw grey frames losslessly (FFV1) into `out`.
fn encode(out: &Path, w: usize, frames: &[Vec<u8>]) {
    let mut child = Command::new("ffmpeg")
        .args([
            "-v", "error", "-y", "-f", "rawvideo", "-pix_fmt", "gray", "-s",
        ])
        .arg(format!("{w}x{H}"))
        .args(["-r", "10", "-i", "-", "-c:v", "ffv1", "-pix_fmt", "gray"])
        .arg(out)
        .stdin(Stdio::piped())
        .spawn()
        .expect("ffmpeg starts");
    let mut stdin = child.stdin.take().unwrap();
    for f in frames {
        stdin.write_all(f).unwrap();
    }
    drop(stdin);
    assert!(
        child.wait().unwrap().success(),
        "ffmpeg encoded the fixture"
    );
}

fn have_ffmpeg() -> bool {
    find_program(Path::new("ffmpeg")).is_some() && find_program(Path::new("ffprobe")).is_some()
}

#[test]
fn two_files_are_paired_frame_by_frame() {
    if !have_ffmpeg() {
        let err = VideoSource::open(
            VideoInput::Pair {
                left: "l.mkv".into(),
                right: "r.mkv".into(),
            },
            &VideoOptions::default(),
        )
        .unwrap_err();
        assert!(matches!(err, SourceError::MissingProgram { .. }), "{err}");
        assert!(err.to_string().contains("apt-get install ffmpeg"), "{err}");
        eprintln!("ffmpeg is not installed: checked the error only");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let (l, r) = (dir.path().join("left.mkv"), dir.path().join("right.mkv"));
    let left: Vec<_> = (0..FRAMES).map(|n| frame(n, W, 0)).collect();
    // The right file is one frame longer: the stream ends with the shorter.
    let right: Vec<_> = (0..FRAMES + 1).map(|n| frame(n, W, 100)).collect();
    encode(&l, W, &left);
    encode(&r, W, &right);
    let opts = VideoOptions {
        pacing: Pacing::Fastest,
        ..VideoOptions::default()
    };
    let mut src = VideoSource::open(VideoInput::Pair { left: l, right: r }, &opts).unwrap();
    let info = src.info();
    assert_eq!(
        (info.width, info.height, info.nominal_fps),
        (W, H, Some(10.0))
    );
    let mut n = 0;
    while let Some(p) = src.next_pair(Duration::from_secs(10)).unwrap() {
        assert_eq!(p.left().data(), &left[n][..], "left frame {n}");
        assert_eq!(p.right().data(), &right[n][..], "right frame {n}");
        assert_eq!(p.sequence(), n as u64);
        assert_eq!(p.timestamp(), Duration::from_millis(100 * n as u64));
        n += 1;
    }
    assert_eq!(n, FRAMES);
    assert!(src.next_pair(Duration::from_secs(1)).unwrap().is_none());
}

#[test]
fn side_by_side_files_are_split_in_halves() {
    if !have_ffmpeg() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("sbs.mkv");
    let frames: Vec<_> = (0..3).map(|n| frame(n, 2 * W, 5)).collect();
    encode(&f, 2 * W, &frames);
    let opts = VideoOptions {
        pacing: Pacing::Fastest,
        ..VideoOptions::default()
    };
    let mut src = VideoSource::open(VideoInput::SideBySide(f), &opts).unwrap();
    let p = src.next_pair(Duration::from_secs(10)).unwrap().unwrap();
    assert_eq!((p.width(), p.height()), (W, H));
    for y in 0..H {
        assert_eq!(
            p.left().row(y).unwrap(),
            &frames[0][y * 2 * W..y * 2 * W + W]
        );
        assert_eq!(
            p.right().row(y).unwrap(),
            &frames[0][y * 2 * W + W..(y + 1) * 2 * W]
        );
    }
}

#[test]
fn bad_video_inputs_are_clear_errors() {
    if !have_ffmpeg() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let opts = VideoOptions::default();
    let missing =
        VideoSource::open(VideoInput::SideBySide(dir.path().join("none.mkv")), &opts).unwrap_err();
    assert!(
        missing.to_string().contains("no such video file"),
        "{missing}"
    );
    let junk = dir.path().join("junk.mkv");
    std::fs::write(&junk, b"this is not a video").unwrap();
    let err = VideoSource::open(VideoInput::SideBySide(junk), &opts).unwrap_err();
    assert_eq!(err.recovery(), Recovery::Fatal, "{err}");
    assert!(err.to_string().contains("junk.mkv"), "{err}");
    let (a, b) = (dir.path().join("a.mkv"), dir.path().join("b.mkv"));
    encode(&a, W, &[frame(0, W, 0)]);
    encode(&b, W + 2, &[frame(0, W + 2, 0)]);
    let err = VideoSource::open(VideoInput::Pair { left: a, right: b }, &opts).unwrap_err();
    assert!(
        err.to_string().contains("both videos must have one size"),
        "{err}"
    );
    let odd = dir.path().join("odd.mkv");
    encode(&odd, 25, &[frame(0, 25, 0)]);
    let err = VideoSource::open(VideoInput::SideBySide(odd), &opts).unwrap_err();
    assert!(err.to_string().contains("even width"), "{err}");
}
