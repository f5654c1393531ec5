//! Runs the built `stereopilot` binary the way a user would, in a temporary folder.

use std::path::{Path, PathBuf};
use std::process::Output;

use stereo::GrayImage;
use stereo::synthetic::{Layer, Scene as SynthScene};
use stereopilot_io as sio;

mod common;
use common::run;

fn text(o: &Output) -> String {
    format!(
        "status {:?}\nstdout:\n{}\nstderr:\n{}",
        o.status.code(),
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

/// Asserts a bad-input failure: exit 2, one line on stderr naming `want`.
fn assert_bad_input(o: &Output, want: &str) {
    assert_eq!(o.status.code(), Some(2), "{}", text(o));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains(want),
        "stderr should mention {want:?}\n{}",
        text(o)
    );
    assert!(!err.contains("panicked"), "{}", text(o));
}

fn files_in(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

/// A synthetic pair written as PNGs: background at 4, a box at 12.
fn pair(dir: &Path) -> (PathBuf, PathBuf) {
    let p = SynthScene {
        width: 96,
        height: 64,
        background: 4,
        layers: vec![Layer {
            x0: 40,
            y0: 16,
            x1: 80,
            y1: 48,
            disparity: 12,
        }],
        seed: 3,
    }
    .render();
    let (l, r) = (dir.join("left.png"), dir.join("right.png"));
    sio::write_png_gray(&l, &p.left).unwrap();
    sio::write_png_gray(&r, &p.right).unwrap();
    (l, r)
}

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

#[test]
fn disparity_writes_png_and_pfm_and_one_line() {
    let dir = tempfile::tempdir().unwrap();
    let (l, r) = pair(dir.path());
    let o = run(
        &[
            "disparity",
            l.to_str().unwrap(),
            r.to_str().unwrap(),
            "-o",
            "d.png",
            "--pfm",
            "d.pfm",
            "--max-disp",
            "16",
            "--window",
            "7",
            "--color",
        ],
        dir.path(),
    );
    assert!(o.status.success(), "{}", text(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    assert_eq!(out.lines().count(), 1, "{out}");
    assert!(
        out.starts_with("96x64, disparities 0..16, dense SAD 7x7: "),
        "{out}"
    );
    assert!(out.trim_end().ends_with("ms matching"), "{out}");
    let map = sio::read_pfm_disparity(&dir.path().join("d.pfm")).unwrap();
    assert_eq!(map.get(60, 32), Some(12.0));
    assert_eq!(map.get(20, 32), Some(4.0));
    assert_eq!(map.get(0, 32), None);
    let png = image_size(&dir.path().join("d.png"));
    assert_eq!(png, (96, 64));
}

fn image_size(p: &Path) -> (usize, usize) {
    let bytes = std::fs::read(p).unwrap();
    // PNG IHDR: width and height are big-endian u32 at offsets 16 and 20.
    let be = |o: usize| u32::from_be_bytes(bytes[o..o + 4].try_into().unwrap()) as usize;
    (be(16), be(20))
}

#[test]
fn grid_mode_and_ssd_run() {
    let dir = tempfile::tempdir().unwrap();
    let (l, r) = pair(dir.path());
    let (l, r) = (l.to_str().unwrap(), r.to_str().unwrap());
    let grid_ssd = |extra: &[&str]| {
        let mut args = vec![
            "disparity",
            l,
            r,
            "--pfm",
            "g.pfm",
            "--mode",
            "grid",
            "--cost",
            "ssd",
            "--max-disp",
            "16",
        ];
        args.extend_from_slice(extra);
        run(&args, dir.path())
    };
    assert_bad_input(&grid_ssd(&["--window", "8"]), "even");
    let o = grid_ssd(&[]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(String::from_utf8_lossy(&o.stdout).contains("grid SSD 9x9"));
    let map = sio::read_pfm_disparity(&dir.path().join("g.pfm")).unwrap();
    assert_eq!(map.get(58, 30), Some(12.0));
}

#[test]
fn bad_input_fails_with_one_line_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (l, r) = pair(d);
    let (l, r) = (l.to_str().unwrap(), r.to_str().unwrap());
    sio::write_png_gray(
        &d.join("small.png"),
        &GrayImage::from_vec(50, 64, vec![1; 50 * 64]).unwrap(),
    )
    .unwrap();
    let png = std::fs::read(d.join("left.png")).unwrap();
    std::fs::write(d.join("truncated.png"), &png[..png.len() / 3]).unwrap();
    std::fs::write(d.join("garbage.png"), b"this is not an image at all").unwrap();
    std::fs::write(d.join("pic.gif"), b"GIF89a\x01\x00\x01\x00\x00\x00\x00;").unwrap();
    std::fs::write(d.join("empty.pgm"), b"P5\n0 0\n255\n").unwrap();
    let before = files_in(d);
    let cases: &[(&[&str], &str)] = &[
        (
            &["disparity", l, "small.png", "-o", "x.png"],
            "differ in size",
        ),
        (
            &["disparity", l, "missing.png", "-o", "x.png"],
            "missing.png",
        ),
        (
            &["disparity", "truncated.png", r, "-o", "x.png"],
            "truncated.png",
        ),
        (
            &["disparity", "garbage.png", r, "-o", "x.png"],
            "not an image",
        ),
        (
            &["disparity", "pic.gif", r, "-o", "x.png"],
            "unsupported image format",
        ),
        (
            &["disparity", "empty.pgm", "empty.pgm", "-o", "x.png"],
            "empty.pgm",
        ),
        (
            &["disparity", l, r, "-o", "x.png", "--window", "0"],
            "window size 0",
        ),
        (
            &["disparity", l, r, "-o", "x.png", "--window", "10"],
            "even",
        ),
        (
            &["disparity", l, r, "-o", "x.png", "--window", "65"],
            "1 to 63",
        ),
        (
            &[
                "disparity",
                "small.png",
                "small.png",
                "-o",
                "x.png",
                "--window",
                "63",
                "--max-disp",
                "8",
            ],
            "does not fit",
        ),
        (
            &[
                "disparity",
                l,
                r,
                "-o",
                "x.png",
                "--min-disp",
                "8",
                "--max-disp",
                "8",
            ],
            "empty",
        ),
        (
            &["disparity", l, r, "-o", "x.png", "--max-disp", "97"],
            "wider than the image width 96",
        ),
        (&["disparity", l, r], "required"),
        (&["disparity", l, r, "-o", "x.png", "--cost", "abs"], "abs"),
    ];
    for (args, want) in cases {
        let o = run(args, d);
        assert_bad_input(&o, want);
        let stderr = String::from_utf8_lossy(&o.stderr);
        // Our own errors are one line; clap's usage errors add a usage hint.
        if !stderr.contains("For more information") {
            assert_eq!(stderr.trim_end().lines().count(), 1, "{args:?}: {stderr}");
        }
        assert_eq!(files_in(d), before, "{args:?} left a file behind");
    }
}

fn copy_scene(to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for f in sio::SCENE_FILES {
        std::fs::copy(repo().join("data/tsukuba").join(f), to.join(f)).unwrap();
    }
}

#[test]
fn eval_prints_table_and_writes_json() {
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("Tsukuba");
    copy_scene(&scene);
    let o = run(
        &[
            "eval", "Tsukuba", "Tsukuba", "--json", "r.json", "--window", "9",
        ],
        dir.path(),
    );
    assert!(o.status.success(), "{}", text(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.contains("dense SAD 9x9"), "{out}");
    assert!(
        out.lines()
            .any(|l| l.starts_with("Tsukuba") && l.contains("384x288") && l.contains("0..16")),
        "{out}"
    );
    assert!(out.lines().any(|l| l.starts_with("mean")), "{out}");
    let json: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("r.json")).unwrap()).unwrap();
    let s = &json["scenes"][0];
    assert_eq!(s["name"], "Tsukuba");
    assert_eq!(s["max_disp"], 16);
    let bad2 = s["bad_nonocc"][2].as_f64().unwrap();
    // Plain SAD 9x9 on Tsukuba: a few percent bad, far from random.
    assert!(bad2 > 1.0 && bad2 < 15.0, "bad-2 {bad2}");
    assert_eq!(json["mean"]["bad_nonocc"][2].as_f64().unwrap(), bad2);
}

#[test]
fn eval_refuses_incomplete_or_corrupt_scenes() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    copy_scene(&d.join("good"));
    copy_scene(&d.join("nomask"));
    std::fs::remove_file(d.join("nomask/mask0nocc.png")).unwrap();
    copy_scene(&d.join("badpfm"));
    std::fs::write(d.join("badpfm/disp0GT.pfm"), b"Pf\n384 288\n-1\n\0\0\0\0").unwrap();
    copy_scene(&d.join("badhdr"));
    std::fs::write(d.join("badhdr/disp0GT.pfm"), b"P7\n384 288\n-1\n").unwrap();
    copy_scene(&d.join("nondisp"));
    std::fs::write(d.join("nondisp/calib.txt"), b"width=384\nheight=288\n").unwrap();
    let cases: &[(&[&str], &str)] = &[
        (
            &["eval", "good", "nomask", "--json", "r.json"],
            "no mask0nocc.png",
        ),
        (
            &["eval", "good", "badpfm", "--json", "r.json"],
            "needs 442368",
        ),
        (&["eval", "badhdr", "--json", "r.json"], "magic"),
        (&["eval", "nondisp", "--json", "r.json"], "ndisp"),
        (
            &["eval", "nowhere", "--json", "r.json"],
            "not a scene folder",
        ),
        (
            &["eval", "good", "--max-disp", "400", "--json", "r.json"],
            "wider than the image",
        ),
    ];
    for (args, want) in cases {
        let o = run(args, d);
        assert_bad_input(&o, want);
        assert!(!d.join("r.json").exists(), "{args:?} wrote JSON");
    }
}

#[test]
fn demo_writes_pictures_and_score() {
    let dir = tempfile::tempdir().unwrap();
    let o = run(&["demo", "--out", "out"], dir.path());
    assert!(o.status.success(), "{}", text(&o));
    let files = files_in(&dir.path().join("out"));
    for f in [
        "tsukuba-balanced.png",
        "tsukuba-quality.png",
        "tsukuba-dense-sad9.png",
        "tsukuba-grid-sad9.png",
        "tsukuba-truth.png",
    ] {
        assert!(files.iter().any(|x| x == f), "{f} missing from {files:?}");
    }
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.contains("bad%"), "{out}");
}

#[test]
fn help_on_every_subcommand() {
    let dir = tempfile::tempdir().unwrap();
    for sub in ["disparity", "eval", "demo"] {
        let o = run(&[sub, "--help"], dir.path());
        assert!(o.status.success(), "{}", text(&o));
        assert!(String::from_utf8_lossy(&o.stdout).contains("Usage"));
    }
    let o = run(&[], dir.path());
    assert_eq!(o.status.code(), Some(2));
}

fn bad2(dir: &Path, args: &[&str]) -> f64 {
    let mut all = vec!["eval", "Tsukuba", "--json", "b.json"];
    all.extend_from_slice(args);
    let o = run(&all, dir);
    assert!(o.status.success(), "{}", text(&o));
    let json: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("b.json")).unwrap()).unwrap();
    json["mean"]["bad_nonocc"][2].as_f64().unwrap()
}

#[test]
fn census_presets_shrug_off_brightness_changes_that_break_sad() {
    let dir = tempfile::tempdir().unwrap();
    copy_scene(&dir.path().join("Tsukuba"));
    let d = dir.path();
    for alt in ["gain=0.7", "offset=40", "vignette=0.45"] {
        for preset in ["balanced", "quality"] {
            let (base, changed) = (
                bad2(d, &["--preset", preset]),
                bad2(d, &["--preset", preset, "--alter-right", alt]),
            );
            assert!(
                changed - base < 1.5,
                "{preset} with {alt}: {base:.1} -> {changed:.1}"
            );
        }
        let (base, changed) = (
            bad2(d, &["--cost", "sad"]),
            bad2(d, &["--cost", "sad", "--alter-right", alt]),
        );
        assert!(
            changed - base > 20.0,
            "plain SAD with {alt}: {base:.1} -> {changed:.1}"
        );
    }
}

#[test]
fn presets_and_post_processing_flags_reach_the_matcher() {
    let dir = tempfile::tempdir().unwrap();
    copy_scene(&dir.path().join("Tsukuba"));
    let d = dir.path();
    let plain = bad2(d, &["--cost", "sad"]);
    let balanced = bad2(d, &["--preset", "balanced"]);
    let quality = bad2(d, &["--preset", "quality"]);
    assert!(
        balanced < plain && quality < balanced,
        "sad {plain:.1}, balanced {balanced:.1}, quality {quality:.1}"
    );
    // A flag overrides the preset: without filling, the LR check leaves holes.
    let o = run(
        &[
            "eval", "Tsukuba", "--preset", "balanced", "--fill", "false", "--json", "b.json",
        ],
        d,
    );
    assert!(o.status.success(), "{}", text(&o));
    let json: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d.join("b.json")).unwrap()).unwrap();
    assert!(json["mean"]["density"].as_f64().unwrap() < 99.0, "{json}");
    assert!(json["method"].as_str().unwrap().contains("+lr"), "{json}");
}

#[test]
fn bad_method_flags_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    copy_scene(&dir.path().join("Tsukuba"));
    let cases: &[(&[&str], &str)] = &[
        (&["eval", "Tsukuba", "--census", "8x7"], "census window 8x7"),
        (&["eval", "Tsukuba", "--census", "big"], "expected WxH"),
        (&["eval", "Tsukuba", "--paths", "6"], "4 or 8"),
        (
            &["eval", "Tsukuba", "--alter-right", "foo=1"],
            "expected gain",
        ),
        (&["eval", "Tsukuba", "--widen", "3"], "widen"),
        (
            &["eval", "Tsukuba", "--mode", "grid", "--lr-check", "1"],
            "not available in Grid mode",
        ),
        (
            &[
                "eval",
                "Tsukuba",
                "--prefilter",
                "xsobel",
                "--cost",
                "census",
            ],
            "SAD, SSD and ZNCC only",
        ),
        (
            &[
                "eval", "Tsukuba", "--mode", "sgm", "--p1", "50", "--p2", "10",
            ],
            "p2 must be at least p1",
        ),
        (&["eval", "Tsukuba", "--uniqueness", "100"], "uniqueness"),
        (
            &["eval", "Tsukuba", "--texture=-1"],
            "texture threshold is -1",
        ),
    ];
    for (args, want) in cases {
        assert_bad_input(&run(args, dir.path()), want);
    }
}

#[cfg(not(feature = "gpu"))]
#[test]
fn disparity_on_the_gpu_is_refused_in_one_line_without_the_feature() {
    let dir = tempfile::tempdir().unwrap();
    let (l, r) = pair(dir.path());
    let before = files_in(dir.path());
    let o = run(
        &[
            "disparity",
            l.to_str().unwrap(),
            r.to_str().unwrap(),
            "--pfm",
            "d.pfm",
            "--mode",
            "sgm",
            "--max-disp",
            "16",
            "--device",
            "gpu",
        ],
        dir.path(),
    );
    assert_bad_input(&o, "built without the GPU path (cargo feature gpu)");
    assert_eq!(String::from_utf8_lossy(&o.stderr).lines().count(), 1);
    assert_eq!(files_in(dir.path()), before, "nothing written");
}
