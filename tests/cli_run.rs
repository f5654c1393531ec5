//! `run` through the built binary: replays in, bytes out (dry run and a real pty), the
//! recording it writes, and its refusals.

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::Duration;

use stereo::synthetic::Scene;
use stereopilot_io as sio;

mod common;
use common::{pty, run, sequence, text};

const METHOD: [&str; 4] = ["--max-disp", "16", "--window", "5"];

/// `decide --replay`: the byte of each pair, in order.
fn decide_bytes(dir: &Path, replay: &str) -> Vec<u8> {
    let mut args = vec!["decide", "--replay", replay];
    args.extend(METHOD);
    let o = run(&args, dir);
    assert!(o.status.success(), "{o:?}");
    text(&o.stdout)
        .lines()
        .map(|l| {
            let hex = l.split_whitespace().nth(1).unwrap();
            u8::from_str_radix(hex.trim_start_matches("0x"), 16).unwrap()
        })
        .collect()
}

fn dedup(v: &[u8]) -> Vec<u8> {
    let mut v = v.to_vec();
    v.dedup();
    v
}

/// The bytes between the keepalive's first stop and the final stop.
fn body(sent: &[u8]) -> Vec<u8> {
    let mut d = dedup(sent);
    assert_eq!(d.first(), Some(&0), "starts with stop: {sent:02x?}");
    assert_eq!(d.last(), Some(&0), "ends with stop: {sent:02x?}");
    d.remove(0);
    d.pop();
    d
}

#[test]
fn dry_run_prints_each_byte_with_its_decision_and_records_the_run() {
    let dir = tempfile::tempdir().unwrap();
    sequence(&dir.path().join("seq"), 10);
    let want = decide_bytes(dir.path(), "seq");
    assert!(
        dedup(&want).len() >= 3,
        "decisions should change: {want:02x?}"
    );
    let mut args = vec![
        "run",
        "--replay",
        "seq",
        "--motor",
        "dry-run",
        "--pace",
        "fastest",
        "--record",
        "rec",
        "--preview",
        "preview.png",
    ];
    args.extend(METHOD);
    let o = run(&args, dir.path());
    assert!(o.status.success(), "{o:?}");
    let out = text(&o.stdout);
    let mut sent = Vec::new();
    for line in out.lines() {
        // e.g. `0x2d right    left +2 right -3`
        let mut w = line.split_whitespace();
        let hex = w.next().unwrap();
        let decision = w.next().unwrap();
        assert!(
            ["forward", "left", "right", "stop", "stalled"].contains(&decision),
            "{line}"
        );
        let b = u8::from_str_radix(hex.trim_start_matches("0x"), 16).unwrap();
        let c = motor::Command::decode(b, motor::NibbleOrder::LeftRight);
        assert!(line.ends_with(&c.to_string()), "{line}");
        sent.push(b);
    }
    let mut want_body = dedup(&want);
    while want_body.last() == Some(&0) {
        want_body.pop();
    }
    assert_eq!(body(&sent), want_body);
    let err = text(&o.stderr);
    assert!(err.contains("finished: 10 pairs"), "{err}");
    // The recording: one row per pair with the byte sent, and settings.
    let csv = std::fs::read_to_string(dir.path().join("rec/frames.csv")).unwrap();
    let rows: Vec<&str> = csv.lines().skip(1).collect();
    assert_eq!(rows.len(), 10);
    for (row, b) in rows.iter().zip(&want) {
        assert!(row.contains(&format!(",0x{b:02x},")), "{row}");
    }
    let settings = std::fs::read_to_string(dir.path().join("rec/settings.json")).unwrap();
    assert!(settings.contains("\"method\""), "{settings}");
    // Replaying the recording decides the same.
    assert_eq!(decide_bytes(dir.path(), "rec"), want);
    let preview = sio::read_gray(&dir.path().join("preview.png")).unwrap();
    assert_eq!(preview.width(), 3 * 120 + 2 * 4);
}

#[test]
fn a_replay_through_a_pty_sends_the_bytes_decide_gives() {
    let Some(pty) = pty() else { return };
    let dir = tempfile::tempdir().unwrap();
    sequence(&dir.path().join("seq"), 12);
    let want = decide_bytes(dir.path(), "seq");
    let mut args = vec![
        "run", "--replay", "seq", "--motor", &pty.write, "--pace", "fastest", "--quiet",
    ];
    args.extend(METHOD);
    let o = run(&args, dir.path());
    assert!(o.status.success(), "{o:?}");
    std::thread::sleep(Duration::from_millis(300));
    let sent: Vec<u8> = pty.bytes.try_iter().map(|(_, b)| b).collect();
    let mut want_body = dedup(&want);
    while want_body.last() == Some(&0) {
        want_body.pop();
    }
    assert_eq!(body(&sent), want_body, "sent {sent:02x?}");
}

#[test]
fn a_pty_that_closes_is_reported_once_and_the_run_finishes() {
    let Some(mut pty) = pty() else { return };
    let dir = tempfile::tempdir().unwrap();
    sequence(&dir.path().join("seq"), 30);
    let mut args = vec![
        "run", "--replay", "seq", "--motor", &pty.write, "--pace", "10", "--quiet",
    ];
    args.extend(METHOD);
    let child = Command::new(env!("CARGO_BIN_EXE_stereopilot"))
        .args(&args)
        .current_dir(dir.path())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // Let a few bytes through, then pull the plug.
    pty.bytes.recv_timeout(Duration::from_secs(10)).unwrap();
    std::thread::sleep(Duration::from_millis(800));
    pty.socat.kill().unwrap();
    let o = child.wait_with_output().unwrap();
    let err = text(&o.stderr);
    assert!(o.status.success(), "{o:?}");
    assert_eq!(err.matches("motor port failed").count(), 1, "{err}");
    assert!(err.contains("finished: 30 pairs"), "{err}");
}

#[test]
fn bad_run_arguments_are_refused_in_one_line() {
    let dir = tempfile::tempdir().unwrap();
    sequence(&dir.path().join("seq"), 2);
    std::fs::create_dir_all(dir.path().join("full")).unwrap();
    std::fs::write(dir.path().join("full/x"), "x").unwrap();
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (
            vec!["--replay", "missing", "--motor", "dry-run"],
            "neither a recording",
        ),
        (
            vec!["--left", "/dev/video0", "--motor", "dry-run"],
            "--right",
        ),
        (
            vec![
                "--left",
                "video:a.mp4",
                "--right",
                "/dev/video0",
                "--motor",
                "dry-run",
            ],
            "both be cameras or both be video",
        ),
        (
            vec!["--replay", "seq", "--motor", "/dev/no-such-tty"],
            "cannot open serial port",
        ),
        (
            vec!["--replay", "seq", "--motor", "dry-run", "--record", "full"],
            "not empty",
        ),
        (
            vec!["--replay", "seq", "--motor", "dry-run", "--pace", "zero"],
            "pacing",
        ),
        (
            vec![
                "--replay", "seq", "--motor", "dry-run", "--calib", "nope.yml",
            ],
            "nope.yml",
        ),
        (
            vec![
                "--replay",
                "seq",
                "--motor",
                "dry-run",
                "--preview",
                "no/dir/p.png",
            ],
            "does not exist",
        ),
        (
            vec!["--replay", "seq", "--motor", "dry-run", "--max-disp", "200"],
            "",
        ),
    ];
    for (extra, needle) in cases {
        let mut args = vec!["run"];
        args.extend(extra.iter().copied());
        let o = run(&args, dir.path());
        let err = text(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {o:?}");
        // clap adds its "For more information, try '--help'." hint to usage errors.
        let lines: Vec<&str> = err
            .lines()
            .filter(|l| !l.trim().is_empty() && !l.starts_with("For more information"))
            .collect();
        assert_eq!(lines.len(), 1, "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: {err}");
        assert!(text(&o.stdout).is_empty(), "nothing sent: {args:?}: {o:?}");
    }
    assert!(!dir.path().join("full/pairs").exists());
}

#[test]
fn run_rectifies_with_a_calibration_scaled_to_the_frames() {
    let dir = tempfile::tempdir().unwrap();
    let seq = dir.path().join("seq");
    std::fs::create_dir_all(seq.join("left")).unwrap();
    std::fs::create_dir_all(seq.join("right")).unwrap();
    // 160x120: the fixture's 640x480 calibration scales to it.
    for i in 0..3 {
        let p = Scene {
            width: 160,
            height: 120,
            background: 3,
            layers: vec![],
            seed: i,
        }
        .render();
        sio::write_png_gray(&seq.join(format!("left/{i}.png")), &p.left).unwrap();
        sio::write_png_gray(&seq.join(format!("right/{i}.png")), &p.right).unwrap();
    }
    let calib = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/crates/camera/tests/fixtures/calibrate_py_output.yaml"
    );
    let mut args = vec![
        "run", "--replay", "seq", "--motor", "dry-run", "--pace", "fastest",
    ];
    args.extend(["--calib", calib, "--preview", "p.png"]);
    args.extend(METHOD);
    let o = run(&args, dir.path());
    assert!(o.status.success(), "{o:?}");
    assert!(text(&o.stderr).contains("finished: 3 pairs"), "{o:?}");
    // With the obstacle memory (camera model from the calibration).
    let mut args = vec![
        "run", "--replay", "seq", "--motor", "dry-run", "--pace", "fastest",
    ];
    args.extend([
        "--calib",
        calib,
        "--camera-height",
        "0.1",
        "--record",
        "mem",
    ]);
    args.extend(METHOD);
    let o = run(&args, dir.path());
    assert!(o.status.success(), "{o:?}");
    let csv = std::fs::read_to_string(dir.path().join("mem/frames.csv")).unwrap();
    assert_eq!(csv.lines().count(), 4, "{csv}");
    // Every row has the memory column: one value (or `-`) per region.
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let memory = header
        .iter()
        .position(|c| *c == "remembered")
        .expect("memory column");
    for row in csv.lines().skip(1) {
        let cell = row.split(',').nth(memory).unwrap();
        assert_eq!(cell.split(' ').count(), 3, "{row}");
    }
    let o = run(
        &[
            "run",
            "--replay",
            "seq",
            "--motor",
            "dry-run",
            "--camera-height",
            "0.1",
        ],
        dir.path(),
    );
    assert_eq!(o.status.code(), Some(2), "{o:?}");
    // The preview shows the rectified views: the lens model bends the border in.
    let p = sio::read_gray(&dir.path().join("p.png")).unwrap();
    assert_eq!(p.width(), 3 * 160 + 8);

    // A calibration of another aspect ratio is refused before anything is sent.
    sequence(&dir.path().join("wide"), 2);
    let mut args = vec![
        "run", "--replay", "wide", "--motor", "dry-run", "--calib", calib,
    ];
    args.extend(METHOD);
    let o = run(&args, dir.path());
    assert_eq!(o.status.code(), Some(2), "{o:?}");
    assert!(text(&o.stdout).is_empty());
    assert!(text(&o.stderr).contains("640"), "{o:?}");
}

#[test]
fn the_status_line_says_why_the_robot_does_what_it_does() {
    // Plain grey frames: nothing to match, so the policy is blind and turns to look; the
    // once-a-second status line says so, not just "left".
    let dir = tempfile::tempdir().unwrap();
    let seq = dir.path().join("plain");
    std::fs::create_dir_all(seq.join("left")).unwrap();
    std::fs::create_dir_all(seq.join("right")).unwrap();
    let grey = stereo::GrayImage::from_vec(120, 60, vec![128; 120 * 60]).unwrap();
    for i in 0..8 {
        sio::write_png_gray(&seq.join(format!("left/{i}.png")), &grey).unwrap();
        sio::write_png_gray(&seq.join(format!("right/{i}.png")), &grey).unwrap();
    }
    let mut args = vec![
        "run", "--replay", "plain", "--motor", "dry-run", "--pace", "4",
    ];
    args.extend(["--texture", "2"]);
    args.extend(METHOD);
    let o = run(&args, dir.path());
    assert!(o.status.success(), "{o:?}");
    let err = text(&o.stderr);
    let status: Vec<&str> = err.lines().filter(|l| l.contains(" fps | ")).collect();
    assert!(!status.is_empty(), "no status line: {err}");
    for line in status {
        assert!(line.contains("(blind: turning to look)"), "{line}");
    }
}

/// `--device gpu` on `run` and `sim`: refused in one line (exit 2) before anything runs,
/// without the cargo feature, and with it for settings the GPU does not match (the steer
/// preset's speckle filter, ZNCC).
#[test]
fn run_and_sim_refuse_the_gpu_in_one_line_where_it_cannot_match() {
    let dir = tempfile::tempdir().unwrap();
    sequence(&dir.path().join("seq"), 2);
    let run_args = |extra: &[&'static str]| {
        let mut v = vec![
            "run", "--replay", "seq", "--motor", "dry-run", "--device", "gpu",
        ];
        v.extend(extra);
        v
    };
    let sim_args = |extra: &[&'static str]| {
        let mut v = vec!["sim", "--seconds", "1", "--device", "gpu"];
        v.extend(extra);
        v
    };
    let cases: Vec<(Vec<&str>, &str)> = if cfg!(feature = "gpu") {
        vec![
            (
                run_args(&["--preset", "fast", "--cost", "zncc"]),
                "the grid mode on ZNCC",
            ),
            (run_args(&["--preset", "steer"]), "the speckle filter"),
            (sim_args(&[]), "the speckle filter"),
            (
                sim_args(&["--preset", "quality", "--speckle-size", "0"]),
                "hole filling",
            ),
        ]
    } else {
        let off = "built without the GPU path (cargo feature gpu)";
        vec![(run_args(&[]), off), (sim_args(&[]), off)]
    };
    for (args, needle) in cases {
        let o = run(&args, dir.path());
        let err = text(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {o:?}");
        assert_eq!(err.lines().count(), 1, "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: {err}");
        assert!(text(&o.stdout).is_empty(), "nothing sent: {args:?}: {o:?}");
    }
}
