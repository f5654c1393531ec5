//! `doctor` where no fake webcam is needed: no cameras, the serial port over a socat pty,
//! bad arguments. With the fake webcams: tests/cli_v4l2.rs.

use std::time::Duration;

mod common;
use common::{pty, run, text};

#[test]
fn no_cameras_fail_and_a_pty_port_is_checked_and_probed() {
    let dir = tempfile::tempdir().unwrap();
    let Some(p) = pty() else { return };
    let o = run(
        &[
            "doctor",
            "--left",
            "/nonexistent/video0",
            "--right",
            "/nonexistent/video1",
            "--motor",
            &p.write,
            "--probe-firmware",
        ],
        dir.path(),
    );
    let out = text(&o.stdout);
    assert_eq!(o.status.code(), Some(2), "{out}");
    assert!(
        out.contains("FAIL camera      /nonexistent/video0: "),
        "{out}"
    );
    assert!(out.contains("(is the camera plugged in?"), "{out}");
    assert!(
        out.contains("FAIL cameras     0 capture device(s) found, two needed"),
        "{out}"
    );
    assert!(
        out.contains(&format!("OK   motor       {} opens at 9600 baud", p.write)),
        "{out}"
    );
    assert!(
        out.contains("OK   firmware    sent the stop byte (0x00); the firmware never answers"),
        "{out}"
    );
    assert_eq!(
        p.bytes.recv_timeout(Duration::from_secs(2)).unwrap().1,
        0x00
    );
    assert!(
        text(&o.stderr).contains("doctor: 3 check(s) failed"),
        "{}",
        text(&o.stderr)
    );
    // dry-run has no port to check.
    let o = run(&["doctor", "--motor", "dry-run"], dir.path());
    assert!(
        text(&o.stdout).contains("OK   motor       dry-run"),
        "{o:?}"
    );
}

#[test]
fn bad_arguments_are_one_line_errors() {
    let dir = tempfile::tempdir().unwrap();
    for (args, want) in [
        (vec!["doctor", "--size", "big"], "--size big: expected WxH"),
        (vec!["doctor", "--probe-firmware"], "--motor"),
    ] {
        let o = run(&args, dir.path());
        let err = text(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert_eq!(err.lines().count(), 1, "{err}");
        assert!(err.contains(want), "{args:?}: {err}");
    }
}

#[test]
fn doctor_checks_what_the_config_file_names() {
    let dir = tempfile::tempdir().unwrap();
    let Some(p) = pty() else { return };
    std::fs::write(
        dir.path().join("robot.toml"),
        format!(
            "[camera]\nleft = \"/nonexistent/va\"\nright = \"/nonexistent/vb\"\n\n[motor]\nport = \"{}\"\n",
            p.write
        ),
    )
    .unwrap();
    let o = run(&["doctor", "--config", "robot.toml"], dir.path());
    let out = text(&o.stdout);
    assert!(out.contains("OK   config      robot.toml: valid"), "{out}");
    assert!(out.contains("FAIL camera      /nonexistent/va: "), "{out}");
    assert!(out.contains("FAIL camera      /nonexistent/vb: "), "{out}");
    assert!(
        out.contains(&format!("OK   motor       {} opens at 9600 baud", p.write)),
        "{out}"
    );
    // A flag wins over the file.
    let o = run(
        &["doctor", "--config", "robot.toml", "--motor", "dry-run"],
        dir.path(),
    );
    assert!(
        text(&o.stdout).contains("OK   motor       dry-run"),
        "{o:?}"
    );
    // A bad file is a failed check with its line, and the rest still runs.
    std::fs::write(
        dir.path().join("bad.toml"),
        "[camera]\nleft = \"/dev/video0\"\nspeed = 3\n",
    )
    .unwrap();
    let o = run(&["doctor", "--config", "bad.toml"], dir.path());
    let out = text(&o.stdout);
    assert_eq!(o.status.code(), Some(2), "{out}");
    assert!(out.contains("FAIL config      "), "{out}");
    assert!(out.contains("bad.toml:3"), "{out}");
    assert!(out.contains(" cpu "), "{out}");
}
