//! `decide` and `motor` through the built binary.

use std::io::{BufRead, BufReader, Read};
use std::process::{Command, Output, Stdio};
use std::time::Duration;

use stereo::synthetic::{Layer, Scene};
use stereo::{DisparityMap, INVALID};
use stereopilot_io as sio;

mod common;
use common::run;

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// A 90x60 map: far (2) everywhere, near (15 of 16) in the given thirds.
fn map_with_near(thirds: [bool; 3]) -> DisparityMap {
    let mut m = DisparityMap::new(90, 60);
    for y in 0..60 {
        for x in 0..90 {
            m.as_mut_slice()[y * 90 + x] = if thirds[x / 30] { 15.0 } else { 2.0 };
        }
    }
    m
}

#[test]
fn decide_from_disparity_files_follows_the_seed_rules() {
    let dir = tempfile::tempdir().unwrap();
    let cases = [
        ([false, false, false], "forward"),
        ([true, false, false], "right"),
        ([false, false, true], "left"),
    ];
    for (thirds, want) in cases {
        sio::write_pfm(&dir.path().join("d.pfm"), &map_with_near(thirds)).unwrap();
        let o = run(
            &[
                "decide",
                "--disparity",
                "d.pfm",
                "--max-disp",
                "16",
                "--policy",
                "seed",
                "--json",
            ],
            dir.path(),
        );
        assert!(o.status.success(), "{o:?}");
        let j: serde_json::Value = serde_json::from_str(&stdout(&o)).unwrap();
        assert_eq!(j["decision"], want, "{thirds:?}: {j}");
        assert_eq!(j["regions"].as_array().unwrap().len(), 3);
        let byte =
            u8::from_str_radix(j["byte"].as_str().unwrap().trim_start_matches("0x"), 16).unwrap();
        let (l, r) = (j["left"].as_i64().unwrap(), j["right"].as_i64().unwrap());
        // Upper nibble left, lower right, two's complement.
        assert_eq!(((byte >> 4) as i8) << 4 >> 4, l as i8);
        assert_eq!(((byte << 4) as i8) >> 4, r as i8);
    }
}

#[test]
fn decide_matches_a_pair_and_turns_away_from_a_near_box() {
    let dir = tempfile::tempdir().unwrap();
    // A near box on the left third of the view.
    let p = Scene {
        width: 120,
        height: 60,
        background: 2,
        layers: vec![Layer {
            x0: 20,
            y0: 0,
            x1: 40,
            y1: 60,
            disparity: 14,
        }],
        seed: 5,
    }
    .render();
    sio::write_png_gray(&dir.path().join("l.png"), &p.left).unwrap();
    sio::write_png_gray(&dir.path().join("r.png"), &p.right).unwrap();
    let o = run(
        &[
            "decide",
            "l.png",
            "r.png",
            "--max-disp",
            "16",
            "--window",
            "5",
        ],
        dir.path(),
    );
    assert!(o.status.success(), "{o:?}");
    let out = stdout(&o);
    assert!(out.starts_with("decision: right"), "{out}");
    assert!(out.contains("byte 0x"), "{out}");
}

#[test]
fn decide_refuses_bad_disparity_files() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("bad.pfm"), b"Pf\n10 10\n-1\n\0\0").unwrap();
    sio::write_png_gray(
        &d.join("img.png"),
        &stereo::GrayImage::from_vec(4, 4, vec![0; 16]).unwrap(),
    )
    .unwrap();
    let tiny = DisparityMap::from_vec(2, 1, vec![INVALID, 1.0]).unwrap();
    sio::write_pfm(&d.join("tiny.pfm"), &tiny).unwrap();
    for (file, want) in [
        ("bad.pfm", "needs 400"),
        ("img.png", "magic"),
        ("tiny.pfm", ""),
    ] {
        let o = run(&["decide", "--disparity", file, "--max-disp", "16"], d);
        assert_eq!(o.status.code(), Some(2), "{file}: {o:?}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(
            err.contains(want) && !err.contains("panicked"),
            "{file}: {err}"
        );
        assert!(o.stdout.is_empty());
    }
    let o = run(&["decide", "--disparity", "bad.pfm"], d);
    assert_eq!(o.status.code(), Some(2));
}

#[test]
fn motor_dry_run_prints_the_byte_and_refuses_bad_speeds() {
    let dir = tempfile::tempdir().unwrap();
    let o = run(
        &["motor", "--port", "dry-run", "--left", "-7", "--right", "7"],
        dir.path(),
    );
    assert!(o.status.success(), "{o:?}");
    assert_eq!(stdout(&o).trim(), "0x97 left -7 right +7");
    let o = run(
        &[
            "motor",
            "--port",
            "dry-run",
            "--left",
            "7",
            "--right",
            "-1",
            "--order",
            "right-left",
        ],
        dir.path(),
    );
    assert_eq!(stdout(&o).trim(), "0xf7 left +7 right -1");
    for (l, r) in [("8", "0"), ("0", "-9")] {
        let o = run(
            &["motor", "--port", "dry-run", "--left", l, "--right", r],
            dir.path(),
        );
        assert_eq!(o.status.code(), Some(2));
        assert!(o.stdout.is_empty(), "a refused command printed a byte");
        assert!(String::from_utf8_lossy(&o.stderr).contains("outside -8..=7"));
    }
    // --for holds the speed (resending) and ends with stop.
    let o = run(
        &[
            "motor", "--port", "dry-run", "--left", "3", "--right", "3", "--for", "0.3",
        ],
        dir.path(),
    );
    let lines: Vec<String> = stdout(&o).lines().map(String::from).collect();
    assert!(
        lines.iter().filter(|l| l.starts_with("0x33")).count() >= 2,
        "{lines:?}"
    );
    assert_eq!(lines.last().unwrap(), "0x00 left +0 right +0");
}

#[test]
fn motor_writes_to_a_serial_port() {
    let spawned = Command::new("socat")
        .args(["-d", "-d", "pty,raw,echo=0", "pty,raw,echo=0"])
        .stderr(Stdio::piped())
        .spawn();
    let Ok(mut socat) = spawned else {
        eprintln!("SKIPPED: socat is not installed (scripts/install-deps.sh installs it)");
        return;
    };
    let mut lines = BufReader::new(socat.stderr.take().unwrap()).lines();
    let mut ptys = Vec::new();
    while ptys.len() < 2 {
        let line = lines.next().expect("socat reports its ptys").unwrap();
        if let Some((_, p)) = line.split_once("PTY is ") {
            ptys.push(p.trim().to_string());
        }
    }
    let mut reader = std::fs::File::open(&ptys[1]).unwrap();
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let mut b = [0u8; 1];
        while reader.read_exact(&mut b).is_ok() {
            if tx.send(b[0]).is_err() {
                break;
            }
        }
    });
    let dir = tempfile::tempdir().unwrap();
    let o = run(
        &[
            "motor", "--port", &ptys[0], "--left", "2", "--right", "-3", "--baud", "19200",
        ],
        dir.path(),
    );
    assert!(o.status.success(), "{o:?}");
    let got = rx
        .recv_timeout(Duration::from_secs(5))
        .expect("a byte arrives");
    assert_eq!(got, 0x2d);
    let _ = socat.kill();
}

#[test]
fn cameras_lists_devices_or_says_there_are_none() {
    let dir = tempfile::tempdir().unwrap();
    let o = run(&["cameras"], dir.path());
    assert!(o.status.success(), "{o:?}");
    let out = stdout(&o);
    assert!(
        out.contains("no video devices found (looked for /dev/video*)")
            || out.contains("/dev/video"),
        "{out}"
    );
}
