//! Careless and hostile input through the built binary: no panic, no abort, one line on
//! stderr and exit 2, nothing written; a closed stdout ends the program quietly; a simulation
//! is the same on any machine at any load.

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Command, Output, Stdio};

mod common;
use common::{bin, run, sequence, text};

const TSUKUBA: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/data/tsukuba");

fn tsukuba(f: &str) -> String {
    format!("{TSUKUBA}/{f}")
}

/// Exit 2, exactly one line on stderr (`error: ...`) containing `want`, nothing on stdout.
fn refused(o: &Output, want: &str) {
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert_eq!(err.lines().count(), 1, "one line: {err}");
    assert!(
        err.starts_with("error: ") && err.contains(want),
        "{want:?} in {err}"
    );
    assert!(!err.contains("panicked"), "{err}");
}

/// The names in `dir`, sorted.
fn listing(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

#[test]
fn absurd_durations_are_refused_where_they_are_parsed() {
    let dir = tempfile::tempdir().unwrap();
    sequence(&dir.path().join("rec"), 2);
    let o = run(
        &[
            "motor", "--port", "dry-run", "--left", "1", "--right", "1", "--for", "1e20",
        ],
        dir.path(),
    );
    refused(&o, "--for");
    let o = run(
        &[
            "run", "--replay", "rec", "--motor", "dry-run", "--pace", "1e-300",
        ],
        dir.path(),
    );
    refused(&o, "--pace");
}

/// Runs `args`, reads `lines` lines of stdout, closes it and waits.
fn head(args: &[&str], lines: usize, cwd: &Path) -> Output {
    let mut child = bin()
        .args(args)
        .current_dir(cwd)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut out = BufReader::new(child.stdout.take().unwrap());
    for _ in 0..lines {
        let mut l = String::new();
        out.read_line(&mut l).unwrap();
        assert!(!l.is_empty(), "{args:?} ended early");
    }
    drop(out);
    child.wait_with_output().unwrap()
}

#[test]
fn a_closed_stdout_ends_the_program_quietly() {
    let dir = tempfile::tempdir().unwrap();
    sequence(&dir.path().join("rec"), 30);
    let max = ["--max-disp", "16", "--window", "5"];
    let mut decide = vec!["decide", "--replay", "rec"];
    decide.extend(max);
    let mut drive = vec!["run", "--replay", "rec", "--motor", "dry-run", "--quiet"];
    drive.extend(max);
    for (args, lines) in [(decide, 2), (vec!["sim", "--list"], 1), (drive, 2)] {
        let o = head(&args, lines, dir.path());
        let err = text(&o.stderr);
        assert!(o.status.success(), "{args:?}: {o:?}");
        assert!(
            !err.contains("panicked") && !err.contains("error"),
            "{args:?}: {err}"
        );
    }
}

/// A 16000x16000 grey PNG of zeros: 256 MB of pixels in a file of a few hundred KB.
fn big_png(path: &Path) {
    let f = std::io::BufWriter::new(std::fs::File::create(path).unwrap());
    let mut enc = png::Encoder::new(f, 16000, 16000);
    enc.set_color(png::ColorType::Grayscale);
    enc.set_depth(png::BitDepth::Eight);
    let mut w = enc.write_header().unwrap().into_stream_writer().unwrap();
    let row = vec![0u8; 16000];
    for _ in 0..16000 {
        std::io::Write::write_all(&mut w, &row).unwrap();
    }
    w.finish().unwrap();
}

/// `args` under a 4 GiB address-space limit (`ulimit -v`).
fn limited(args: &[&str], cwd: &Path) -> Output {
    let quoted: Vec<String> = args.iter().map(|a| format!("'{a}'")).collect();
    Command::new("sh")
        .arg("-c")
        .arg(format!(
            "ulimit -v 4194304 && exec '{}' {}",
            env!("CARGO_BIN_EXE_stereopilot"),
            quoted.join(" ")
        ))
        .current_dir(cwd)
        .output()
        .unwrap()
}

#[test]
fn plans_over_the_memory_budget_are_refused_not_aborted() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    big_png(&d.join("big.png"));
    assert!(std::fs::metadata(d.join("big.png")).unwrap().len() < 2 << 20);
    let big = ["disparity", "big.png", "big.png", "-o", "d.png"];
    // SGM's volume for 16000x16000 x 64 is 46 GiB: over any budget here.
    let o = run(
        &[&big[..], &["--mode", "sgm", "--max-memory", "8G"]].concat(),
        d,
    );
    refused(&o, "--max-memory");
    assert!(text(&o.stderr).contains("SGM cost volume"), "{o:?}");
    // Under a 4 GiB limit, with the default budget (half the RAM, which may be more than
    // the limit): refused, or out of memory as a clean error, never an abort.
    for extra in [&["--mode", "sgm"][..], &["--cost", "census"]] {
        let o = limited(&[&big[..], extra].concat(), d);
        refused(&o, "");
        let err = text(&o.stderr);
        assert!(
            err.contains("--max-memory") || err.contains("out of memory"),
            "{extra:?}: {err}"
        );
    }
    // A budget too small for the decoded image refuses it from the header.
    let o = run(&[&big[..], &["--max-memory", "100M"]].concat(), d);
    refused(&o, "big.png");
    assert_eq!(listing(d), ["big.png"], "nothing written");
}

#[test]
fn disparity_ranges_that_match_nothing_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let (l, r) = (tsukuba("im0.png"), tsukuba("im1.png"));
    for (min, max) in [("100000000", "100000010"), ("1000", "1010")] {
        let o = run(
            &[
                "disparity",
                &l,
                &r,
                "-o",
                "d.png",
                "--min-disp",
                min,
                "--max-disp",
                max,
            ],
            dir.path(),
        );
        refused(&o, "leaves no column");
    }
    assert!(listing(dir.path()).is_empty());
}

#[test]
fn overflowing_census_windows_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    for c in ["3x2863311531", "641x6700417"] {
        let o = run(
            &["eval", TSUKUBA, "--cost", "census", "--census", c],
            dir.path(),
        );
        refused(&o, &format!("census window {c}"));
    }
}

#[test]
fn nothing_is_written_when_a_later_check_fails() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    sequence(&d.join("seq"), 2);
    let (l, r) = (tsukuba("im0.png"), tsukuba("im1.png"));
    let o = run(
        &[
            "disparity",
            &l,
            &r,
            "-o",
            "d.png",
            "--pfm",
            "/nonexistent/x.pfm",
        ],
        d,
    );
    refused(&o, "/nonexistent");
    let drive = ["run", "--replay", "seq", "--record", "rec"];
    let o = run(&[&drive[..], &["--motor", "/dev/ttyUSB9"]].concat(), d);
    refused(&o, "/dev/ttyUSB9");
    let o = run(
        &[&drive[..], &["--motor", "dry-run", "--baud", "0"]].concat(),
        d,
    );
    refused(&o, "baud");
    // A world whose start is inside a pole, and a range wider than the simulated camera.
    let pole = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/crates/sim/worlds/pole.toml"
    ))
    .unwrap();
    std::fs::write(d.join("inside.toml"), pole.replace("x = -1.5", "x = 0.08")).unwrap();
    let sim = ["sim", "--seconds", "1", "--record", "rec"];
    let o = run(&[&sim[..], &["--world", "inside.toml"]].concat(), d);
    refused(&o, "overlaps an obstacle");
    assert!(!text(&o.stderr).contains("simulating"), "validated first");
    let o = run(&[&sim[..], &["--max-disp", "100000"]].concat(), d);
    refused(&o, "wider than the image");
    // Outputs that cannot be written are found before the simulation runs.
    std::fs::create_dir(d.join("jdir")).unwrap();
    let o = run(
        &["sim", "--seconds", "1", "--plot", "p.png", "--json", "jdir"],
        d,
    );
    refused(&o, "jdir: is a folder");
    let o = run(&["sim", "--seconds", "1", "--plot", "jdir"], d);
    refused(&o, "jdir: is a folder");
    assert_eq!(listing(d), ["inside.toml", "jdir", "seq"]);
    assert!(listing(&d.join("jdir")).is_empty());
}

#[test]
fn outputs_go_through_links_and_never_replace_devices_or_folders() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (l, r) = (tsukuba("im0.png"), tsukuba("im1.png"));
    // A device node of our own where we may make one (root), so that a regression
    // replaces nothing of the system's; else /dev/zero.
    let own = d.join("device");
    let made = Command::new("mknod")
        .args([own.to_str().unwrap(), "c", "1", "5"])
        .status()
        .is_ok_and(|s| s.success());
    let device = if made {
        own.clone()
    } else {
        "/dev/zero".into()
    };
    let o = run(&["disparity", &l, &r, "-o", device.to_str().unwrap()], d);
    refused(&o, "is a device");
    use std::os::unix::fs::FileTypeExt;
    assert!(
        std::fs::metadata(&device)
            .unwrap()
            .file_type()
            .is_char_device()
    );
    if made {
        std::fs::remove_file(&own).unwrap();
    }
    let o = run(
        &["disparity", &l, &r, "-o", "/dev/null", "--pfm", "/dev/null"],
        d,
    );
    assert!(o.status.success(), "{o:?}");
    assert!(
        std::fs::metadata("/dev/null")
            .unwrap()
            .file_type()
            .is_char_device()
    );
    // A link is written through to its target.
    std::fs::write(d.join("target.json"), "old").unwrap();
    std::os::unix::fs::symlink("target.json", d.join("link.json")).unwrap();
    let o = run(
        &["bench", &l, &r, "--repeat", "1", "--json", "link.json"],
        d,
    );
    assert!(o.status.success(), "{o:?}");
    assert!(
        std::fs::symlink_metadata(d.join("link.json"))
            .unwrap()
            .file_type()
            .is_symlink()
    );
    let j = std::fs::read_to_string(d.join("target.json")).unwrap();
    assert!(j.contains("median_ms"), "{j}");
    // `-` is standard output.
    let o = run(&["disparity", &l, &r, "--pfm", "-"], d);
    assert!(o.status.success(), "{o:?}");
    assert!(
        o.stdout.starts_with(b"Pf\n384 288\n"),
        "{:?}",
        &o.stdout[..20]
    );
}

#[test]
fn meaningless_input_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (l, r) = (tsukuba("im0.png"), tsukuba("im1.png"));
    let o = run(
        &["disparity", &l, &r, "--pfm", "m.pfm", "--max-disp", "16"],
        d,
    );
    assert!(o.status.success(), "{o:?}");
    let o = run(
        &[
            "decide",
            "--disparity",
            "m.pfm",
            "--max-disp",
            "16",
            "--window",
            "2",
        ],
        d,
    );
    refused(&o, "--window");
    let o = run(
        &[
            "motor", "--port", "dry-run", "--baud", "0", "--left", "1", "--right", "1",
        ],
        d,
    );
    refused(&o, "baud");
    // A PFM with bytes after its samples.
    let mut pfm = std::fs::read(d.join("m.pfm")).unwrap();
    pfm.extend_from_slice(b"trailing");
    std::fs::write(d.join("long.pfm"), &pfm).unwrap();
    let o = run(
        &["decide", "--disparity", "long.pfm", "--max-disp", "16"],
        d,
    );
    refused(&o, "long.pfm");
    // A scene whose ground truth knows no pixel has nothing to score.
    let scene = d.join("blind");
    std::fs::create_dir(&scene).unwrap();
    for f in ["im0.png", "im1.png", "mask0nocc.png", "calib.txt"] {
        std::fs::copy(tsukuba(f), scene.join(f)).unwrap();
    }
    let mut truth = b"Pf\n384 288\n-1\n".to_vec();
    for _ in 0..384 * 288 {
        truth.extend_from_slice(&f32::INFINITY.to_le_bytes());
    }
    std::fs::write(scene.join("disp0GT.pfm"), truth).unwrap();
    let o = run(&["eval", "blind"], d);
    refused(&o, "nothing to score");
}

#[test]
fn every_usage_error_is_one_line_naming_the_flag() {
    let dir = tempfile::tempdir().unwrap();
    let (l, r) = (tsukuba("im0.png"), tsukuba("im1.png"));
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (
            vec!["disparity", &l, &r, "-o", "x.png", "--window", "-1"],
            "--window",
        ),
        (
            vec!["disparity", &l, &r, "-o", "x.png", "--texture", "-1"],
            "texture",
        ),
        (vec!["decide", &l, &r, "--close", "-1"], "close"),
        (
            vec!["disparity", &l, &r, "-o", "x.png", "--max-dis", "3"],
            "--max-disp",
        ),
        (vec!["disparity", &l], "required"),
        (vec!["run", "--motor"], "--motor"),
        (vec!["frobnicate"], "frobnicate"),
    ];
    for (args, want) in cases {
        let o = run(&args, dir.path());
        refused(&o, want);
    }
    // --help keeps its pages.
    let o = run(&["run", "--help"], dir.path());
    assert!(o.status.success() && text(&o.stdout).lines().count() > 20);
}

/// `sim` with `extra` and the environment `env`, its JSON and its stdout.
fn simulate(d: &Path, name: &str, extra: &[&str], env: &[(&str, &str)]) -> (String, String) {
    let mut cmd = bin();
    cmd.args(["sim", "--seed", "3", "--json", name])
        .args(extra)
        .current_dir(d);
    for (k, v) in env {
        cmd.env(k, v);
    }
    let o = cmd.output().unwrap();
    assert!(o.status.success(), "{o:?}");
    (
        std::fs::read_to_string(d.join(name)).unwrap(),
        text(&o.stdout),
    )
}

#[test]
fn a_simulation_is_the_same_however_slow_the_machine() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let world = ["--world", "blank-wall", "--seconds", "2"];
    let (fast, table) = simulate(d, "fast.json", &world, &[]);
    // 300 ms a frame: longer than the 200 ms stall limit, which a wall-clock timer would
    // have taken for a stalled camera and stopped the robot on.
    let (slow, slow_table) = simulate(
        d,
        "slow.json",
        &world,
        &[("STEREOPILOT_TEST_FAULT", "slow-perception=300")],
    );
    assert_eq!(fast, slow);
    assert_eq!(table, slow_table);
    let j: serde_json::Value = serde_json::from_str(&fast).unwrap();
    assert!(j["distance_m"].as_f64().unwrap() > 0.3, "it drove: {j}");
}

#[test]
fn the_suite_is_the_same_on_one_thread_and_on_all() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let suite = [
        "--suite",
        "--worlds",
        "blank-wall,pole",
        "--policies",
        "default,oracle",
        "--seconds",
        "2",
    ];
    let one = simulate(d, "one.json", &suite, &[("RAYON_NUM_THREADS", "1")]);
    let all = simulate(d, "all.json", &suite, &[]);
    assert_eq!(one, all);
    assert_eq!(one.1.lines().count(), 5, "{}", one.1);
}

#[test]
fn worlds_are_bounded_and_many_objects_stay_cheap() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // A field of small boxes ahead of the robot, `n` of them.
    let world = |n: usize| {
        let mut t = String::from("description = \"boxes\"\n[start]\nx = -40.0\ny = 0.0\n");
        for i in 0..n {
            let (x, y) = ((i % 400) as f64 * 0.2 - 39.0, (i / 400) as f64 * 0.2 - 25.0);
            t.push_str(&format!(
                "[[box]]\ncenter = [{x:.1}, {y:.1}]\nsize = [0.05, 0.05]\nheight = 0.3\n"
            ));
        }
        t
    };
    std::fs::write(d.join("many.toml"), world(100_000)).unwrap();
    std::fs::write(d.join("too-many.toml"), world(100_001)).unwrap();
    let o = run(&["sim", "--world", "too-many.toml", "--seconds", "0.4"], d);
    refused(&o, "more than the limit of 100000");
    // The renderer looks only at the boxes near each ray: three frames, not three hours.
    let o = run(
        &[
            "sim",
            "--world",
            "many.toml",
            "--seconds",
            "0.2",
            "--json",
            "m.json",
        ],
        d,
    );
    assert!(o.status.success(), "{o:?}");
}
