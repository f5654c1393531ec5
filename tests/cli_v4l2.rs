//! The V4L2 capture path end to end, through the real ioctls, against two fake UVC webcams
//! (a preloaded library, `tests/fake-v4l2`): `cameras` lists them, `run` drives from them
//! (YUYV and MJPEG, with dropped, corrupt and vanishing frames) and its decisions are those
//! of `decide --replay` on the frames it recorded. `scripts/arm.sh` runs these against the
//! armv7 build under qemu-arm (`STEREOPILOT_FAKE_TARGET`).

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Child, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use stereopilot_io as sio;

mod common;
use common::fake::{self, Format, Target};
use common::text;

const METHOD: [&str; 4] = ["--max-disp", "16", "--window", "5"];
/// The drifting-box scene's size.
const SIZE: &str = "120x60";

#[test]
fn cameras_lists_the_fake_webcams_through_the_real_ioctls() {
    let dir = tempfile::tempdir().unwrap();
    let t = Target::from_env();
    let lib = t.build_fake(dir.path());
    let (spec, nodes, _) = fake::cameras(dir.path(), 2, Format::Yuyv, ["", ""]);
    let other = dir.path().join("not-a-camera");
    std::fs::write(&other, b"").unwrap();
    let args: Vec<String> = nodes
        .iter()
        .chain([&other])
        .map(|p| p.display().to_string())
        .collect();
    let mut a = vec!["cameras"];
    a.extend(args.iter().map(String::as_str));
    let o = t.command(&lib, &spec, &a).output().unwrap();
    assert!(o.status.success(), "{o:?}");
    let out = text(&o.stdout);
    for want in [
        "video0: Fake Webcam (uvcvideo, usb-fake.1-1)",
        "video1: Fake Webcam (uvcvideo, usb-fake.2-1)",
        "YUYV (YUYV 4:2:2)",
        "120x60 @ 30, 15 fps",
        "640x480 @ 30, 15 fps",
        "brightness",
        "int 0..=255 step 1 default 128 = 128",
        "menu [1: Manual Mode, 3: Aperture Priority Mode] default 3 = 3",
        "not-a-camera: cannot open: ",
        "(not a V4L2 device)",
    ] {
        assert!(out.contains(want), "{want:?} missing from:\n{out}");
    }
    let (spec, nodes, _) = fake::cameras(dir.path(), 2, Format::Mjpeg, ["", ""]);
    let node = nodes[0].display().to_string();
    let o = t
        .command(&lib, &spec, &["cameras", &node])
        .output()
        .unwrap();
    let out = text(&o.stdout);
    assert!(out.contains("MJPG (Motion-JPEG)"), "{out}");
    assert!(out.contains("1 capture device(s) found"), "{out}");
}

/// A running `run` with its stdout (one line per byte) and stderr lines as they come.
struct Running {
    child: Child,
    lines: mpsc::Receiver<(bool, String)>,
    out: Vec<String>,
    err: Vec<String>,
}

impl Running {
    fn start(
        t: &Target,
        lib: &Path,
        spec: &str,
        nodes: &[std::path::PathBuf; 2],
        dir: &Path,
        extra: &[&str],
    ) -> Running {
        let (l, r) = (
            nodes[0].display().to_string(),
            nodes[1].display().to_string(),
        );
        let mut args = vec![
            "run", "--left", &l, "--right", &r, "--motor", "dry-run", "--size", SIZE, "--fps", "15",
        ];
        args.extend(METHOD);
        args.extend(extra);
        let mut child = t
            .command(lib, spec, &args)
            .current_dir(dir)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let (tx, lines) = mpsc::channel();
        for (is_err, stream) in [
            (
                false,
                Box::new(child.stdout.take().unwrap()) as Box<dyn std::io::Read + Send>,
            ),
            (true, Box::new(child.stderr.take().unwrap())),
        ] {
            let tx = tx.clone();
            std::thread::spawn(move || {
                for line in BufReader::new(stream).lines().map_while(Result::ok) {
                    if tx.send((is_err, line)).is_err() {
                        return;
                    }
                }
            });
        }
        Running {
            child,
            lines,
            out: Vec::new(),
            err: Vec::new(),
        }
    }

    /// Waits (up to a minute: qemu is slow) for a stderr line containing `what`.
    fn wait_for(&mut self, what: &str) {
        let until = Instant::now() + Duration::from_secs(60);
        while Instant::now() < until {
            match self.lines.recv_timeout(Duration::from_millis(100)) {
                Ok((false, l)) => self.out.push(l),
                Ok((true, l)) => {
                    let found = l.contains(what);
                    self.err.push(l);
                    if found {
                        return;
                    }
                }
                Err(mpsc::RecvTimeoutError::Timeout) => {}
                Err(mpsc::RecvTimeoutError::Disconnected) => break,
            }
        }
        let _ = self.child.kill();
        panic!("no {what:?} on stderr:\n{}", self.err.join("\n"));
    }

    /// Ctrl-C; waits for the exit, which must be a clean one.
    fn interrupt(mut self) -> Running {
        // SAFETY: a plain kill(2) of our own child.
        unsafe { libc_kill(self.child.id() as i32, 2) };
        let status = self.child.wait().unwrap();
        while let Ok((is_err, l)) = self.lines.recv_timeout(Duration::from_secs(2)) {
            if is_err {
                self.err.push(l)
            } else {
                self.out.push(l)
            }
        }
        assert!(status.success(), "{status:?}:\n{}", self.err.join("\n"));
        self
    }

    fn stderr(&self) -> String {
        self.err.join("\n")
    }
}

unsafe extern "C" {
    #[link_name = "kill"]
    fn libc_kill(pid: i32, sig: i32) -> i32;
}

/// The recording's bytes per pair, and `decide --replay` on it.
fn recorded_and_decided(t: &Target, dir: &Path) -> (Vec<u8>, Vec<u8>) {
    let csv = std::fs::read_to_string(dir.join("rec/frames.csv")).unwrap();
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let col = header.iter().position(|&c| c == "byte").unwrap();
    let byte = |s: &str| u8::from_str_radix(s.trim().trim_start_matches("0x"), 16).unwrap();
    let recorded: Vec<u8> = csv
        .lines()
        .skip(1)
        .map(|l| byte(l.split(',').nth(col).unwrap()))
        .collect();
    let mut args = vec!["decide", "--replay", "rec"];
    args.extend(METHOD);
    let o = t.plain(&args).current_dir(dir).output().unwrap();
    assert!(o.status.success(), "{o:?}");
    let decided = text(&o.stdout)
        .lines()
        .map(|l| byte(l.split_whitespace().nth(1).unwrap()))
        .collect();
    (recorded, decided)
}

fn recorded_lefts(dir: &Path) -> Vec<Vec<u8>> {
    let mut files: Vec<_> = std::fs::read_dir(dir.join("rec/pairs"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.to_string_lossy().ends_with("-left.png"))
        .collect();
    files.sort();
    files
        .iter()
        .map(|p| sio::read_gray(p).unwrap().as_bytes().to_vec())
        .collect()
}

#[test]
fn run_drives_from_two_yuyv_webcams_as_decide_says() {
    let dir = tempfile::tempdir().unwrap();
    let t = Target::from_env();
    let lib = t.build_fake(dir.path());
    let n = 12;
    let (spec, nodes, lefts) = fake::cameras(dir.path(), n, Format::Yuyv, ["", ""]);
    let mut r = Running::start(&t, &lib, &spec, &nodes, dir.path(), &["--record", "rec"]);
    // The streams end; the loop then stalls: every frame was seen.
    r.wait_for("no new pair for 200 ms");
    let r = r.interrupt();
    let err = r.stderr();
    assert!(err.contains("YUYV 120x60 @ 15 fps"), "{err}");
    assert!(
        err.contains(&format!("interrupted by SIGINT: {n} pairs")),
        "{err}"
    );
    let (recorded, decided) = recorded_and_decided(&t, dir.path());
    assert_eq!(recorded.len(), n);
    assert_eq!(recorded, decided);
    // Every frame as the camera sent it (YUYV's Y is the grey), in order, and paired with
    // its own right frame (decide on the recording agrees).
    assert_eq!(recorded_lefts(dir.path()), lefts);
    let mut d = recorded.clone();
    d.dedup();
    assert!(d.len() >= 3, "the decisions change: {recorded:02x?}");
    // The dry run printed the decided bytes, the stop first and last.
    let bytes: Vec<u8> = r
        .out
        .iter()
        .map(|l| {
            u8::from_str_radix(
                l.split_whitespace()
                    .next()
                    .unwrap()
                    .trim_start_matches("0x"),
                16,
            )
            .unwrap()
        })
        .collect();
    assert_eq!(bytes.first(), Some(&0));
    assert_eq!(bytes.last(), Some(&0));
    for b in &recorded {
        assert!(bytes.contains(b), "{b:#04x} was sent: {bytes:02x?}");
    }
}

#[test]
fn mjpeg_with_a_corrupt_and_a_dropped_frame_goes_on() {
    let dir = tempfile::tempdir().unwrap();
    let t = Target::from_env();
    let lib = t.build_fake(dir.path());
    let n = 12;
    let (spec, nodes, lefts) =
        fake::cameras(dir.path(), n, Format::Mjpeg, [",corrupt@3", ",drop@6"]);
    let mut r = Running::start(
        &t,
        &lib,
        &spec,
        &nodes,
        dir.path(),
        &["--record", "rec", "--format", "mjpeg"],
    );
    r.wait_for("no new pair for 200 ms");
    let r = r.interrupt();
    let err = r.stderr();
    assert!(err.contains("MJPG 120x60 @ 15 fps"), "{err}");
    assert!(
        err.contains("dropped a corrupt frame from left camera"),
        "{err}"
    );
    let (recorded, decided) = recorded_and_decided(&t, dir.path());
    // Pair 3 lost its left frame, pair 6 its right one.
    assert_eq!(recorded.len(), n - 2, "{err}");
    assert_eq!(recorded, decided);
    let got = recorded_lefts(dir.path());
    let want: Vec<&Vec<u8>> = lefts
        .iter()
        .enumerate()
        .filter(|&(i, _)| i != 3 && i != 6)
        .map(|(_, l)| l)
        .collect();
    for (g, w) in got.iter().zip(want) {
        // JPEG at quality 95: close, not exact.
        let err: f64 = g
            .iter()
            .zip(w)
            .map(|(&a, &b)| (a as f64 - b as f64).abs())
            .sum::<f64>()
            / g.len() as f64;
        assert!(err < 3.0, "mean error {err}");
    }
}

#[test]
fn a_vanishing_camera_stops_the_motors_and_is_looked_for() {
    let dir = tempfile::tempdir().unwrap();
    let t = Target::from_env();
    let lib = t.build_fake(dir.path());
    let (spec, nodes, _) = fake::cameras(dir.path(), 30, Format::Yuyv, ["", ",vanish@5"]);
    let mut r = Running::start(&t, &lib, &spec, &nodes, dir.path(), &[]);
    r.wait_for("motors stopped, reopening");
    let r = r.interrupt();
    let err = r.stderr();
    assert!(err.contains("right camera"), "{err}");
    assert!(err.contains("interrupted by SIGINT"), "{err}");
    assert!(
        err.contains("camera reopens 0"),
        "it is gone for good: {err}"
    );
    // The stop went out when the camera went, not only at the end.
    let stops = r.out.iter().filter(|l| l.starts_with("0x00")).count();
    assert!(stops >= 2, "{:?}", r.out);
}

#[test]
fn doctor_checks_the_fake_webcams_the_port_and_the_calibration() {
    let dir = tempfile::tempdir().unwrap();
    let t = Target::from_env();
    let lib = t.build_fake(dir.path());
    let (spec, nodes, _) = fake::cameras(dir.path(), 200, Format::Yuyv, ["", ""]);
    let (l, r) = (
        nodes[0].display().to_string(),
        nodes[1].display().to_string(),
    );
    let doctor = |extra: &[&str], env: &[(&str, &str)]| {
        let mut args = vec![
            "doctor", "--left", &l, "--right", &r, "--size", SIZE, "--fps", "15",
        ];
        args.extend(extra);
        let mut c = t.command(&lib, &spec, &args);
        c.current_dir(dir.path());
        for (k, v) in env {
            c.env(k, v);
        }
        let o = c.output().unwrap();
        (o.status.code(), text(&o.stdout), text(&o.stderr))
    };
    let (code, out, err) = doctor(&[], &[]);
    assert_eq!(code, Some(0), "{out}{err}");
    // AVX2 or NEON here; under qemu-arm a warning (no ARM /proc/cpuinfo to read).
    assert!(
        out.contains("OK   cpu  ") || out.contains("WARN cpu  "),
        "{out}"
    );
    for want in [
        "OK   camera      ",
        "Fake Webcam on usb-fake.1-1 (YUYV), offers 120x60",
        "OK   streaming   5 pairs in",
        "OK   disk        ",
        "doctor: nothing failed (",
    ] {
        assert!(out.contains(want), "{want:?} missing from:\n{out}");
    }
    // Both on one USB controller: a warning, with what to do.
    let (code, out, _) = doctor(&[], &[("FAKE_V4L2_ONE_BUS", "1")]);
    assert_eq!(code, Some(0), "{out}");
    assert!(out.contains("WARN streaming"), "{out}");
    assert!(out.contains("--format mjpeg or another port"), "{out}");
    // A size the cameras do not offer, a missing port, a calibration of another shape.
    let calib = dir.path().join("calib.yaml");
    std::fs::write(
        &calib,
        std::fs::read_to_string(
            Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("crates/camera/tests/fixtures/opencv_stereo.yaml"),
        )
        .unwrap(),
    )
    .unwrap();
    let (code, out, err) = doctor(
        &["--motor", "/nonexistent/ttyUSB9", "--calib", "calib.yaml"],
        &[],
    );
    assert_ne!(code, Some(0), "{out}");
    assert!(err.contains("doctor: 2 check(s) failed"), "{err}");
    assert!(
        out.contains("FAIL motor       /nonexistent/ttyUSB9 does not exist"),
        "{out}"
    );
    assert!(out.contains("FAIL calibration calib.yaml: "), "{out}");
    assert!(out.contains("calibrate at the size you drive at"), "{out}");
}
