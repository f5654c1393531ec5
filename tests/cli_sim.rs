//! `sim` through the built binary: bundled worlds, determinism, recordings `run` replays,
//! plots, and world-file errors.

use std::path::Path;

mod common;
use common::{run, text};

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

#[test]
fn lists_the_bundled_worlds() {
    let dir = tempfile::tempdir().unwrap();
    let o = run(&["sim", "--list"], dir.path());
    assert!(o.status.success(), "{o:?}");
    let out = text(&o.stdout);
    // Every bundled world (crates/sim/tests/worlds.rs pins the list).
    for w in sim::worlds::names() {
        assert!(out.lines().any(|l| l.starts_with(w)), "{w} missing: {out}");
    }
}

#[test]
fn a_simulation_is_deterministic_records_and_plots() {
    let dir = tempfile::tempdir().unwrap();
    let args = |json: &'static str| {
        vec![
            "sim",
            "--world",
            "blank-wall",
            "--seconds",
            "3",
            "--seed",
            "7",
            "--json",
            json,
        ]
    };
    let mut first = args("a.json");
    first.extend([
        "--record",
        "rec",
        "--plot",
        "path.png",
        "--preview",
        "p.png",
    ]);
    let o = run(&first, dir.path());
    assert!(o.status.success(), "{o:?}");
    let out = text(&o.stdout);
    assert!(
        out.contains("blank-wall") && out.contains("default"),
        "{out}"
    );
    let o = run(&args("b.json"), dir.path());
    assert!(o.status.success(), "{o:?}");
    let (a, b) = (
        json(&dir.path().join("a.json")),
        json(&dir.path().join("b.json")),
    );
    // Recording, plotting and previewing change nothing in the run.
    assert_eq!(a, b);
    assert_eq!(a["frames"], 45);
    assert!(a["distance_m"].as_f64().unwrap() > 0.3, "it drives: {a}");

    // The recording is run's format: 45 pairs with decisions and bytes; run replays it.
    let csv = std::fs::read_to_string(dir.path().join("rec/frames.csv")).unwrap();
    assert_eq!(csv.lines().count(), 46);
    assert!(csv.lines().next().unwrap().contains("remembered"));
    let o = run(
        &[
            "run",
            "--left",
            "replay:rec",
            "--motor",
            "dry-run",
            "--pace",
            "fastest",
            "--quiet",
        ],
        dir.path(),
    );
    assert!(o.status.success(), "{o:?}");
    assert!(text(&o.stderr).contains("finished: 45 pairs"), "{o:?}");

    let plot = stereopilot_io::read_gray(&dir.path().join("path.png")).unwrap();
    assert_eq!((plot.width(), plot.height()), (800, 800));
    let preview = stereopilot_io::read_gray(&dir.path().join("p.png")).unwrap();
    assert_eq!(preview.width(), 3 * 320 + 8);
}

/// Matching is bit-identical on any number of threads, so a simulation is too: the default
/// (all cores), one and three threads, with the default preset (dense) and SGM.
#[test]
fn a_simulation_is_the_same_on_any_threads() {
    let dir = tempfile::tempdir().unwrap();
    for preset in ["steer", "quality", "fast"] {
        let mut runs = Vec::new();
        for threads in [None, Some("1"), Some("3")] {
            let out = format!("{preset}-{}.json", threads.unwrap_or("all"));
            let mut args = vec![
                "sim",
                "--world",
                "kitchen",
                "--seconds",
                "2",
                "--preset",
                preset,
                "--json",
                &out,
            ];
            if let Some(t) = threads {
                args.extend(["--threads", t]);
            }
            let o = run(&args, dir.path());
            assert!(o.status.success(), "{o:?}");
            runs.push(json(&dir.path().join(&out)));
        }
        assert_eq!(
            runs[0], runs[1],
            "{preset}: all cores and one thread differ"
        );
        assert_eq!(runs[1], runs[2], "{preset}: one and three threads differ");
        assert!(
            runs[0]["distance_m"].as_f64().unwrap() > 0.0,
            "{preset}: it drives"
        );
    }
}

#[test]
fn the_oracle_drives_on_ground_truth() {
    let dir = tempfile::tempdir().unwrap();
    let o = run(
        &[
            "sim",
            "--world",
            "pole",
            "--seconds",
            "4",
            "--policy",
            "oracle",
            "--json",
            "o.json",
        ],
        dir.path(),
    );
    assert!(o.status.success(), "{o:?}");
    let j = json(&dir.path().join("o.json"));
    assert_eq!(j["policy"], "oracle");
    assert!(
        text(&o.stderr).contains("matching: none"),
        "the oracle matches nothing: {o:?}"
    );
    assert_eq!(j["collisions"], 0);
}

#[test]
fn bad_worlds_and_settings_are_refused_in_one_line() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("bad.toml"),
        "description = \"x\"\n[[cylinder]]\ncenter = [1.0, 1.0]\nradius = -0.1\nheight = 1.0\n",
    )
    .unwrap();
    std::fs::write(
        dir.path().join("broken.toml"),
        "description = \"x\"\n[[wall]\n",
    )
    .unwrap();
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (
            vec!["--world", "bad.toml"],
            "bad.toml:4: cylinder radius must be positive",
        ),
        (vec!["--world", "broken.toml"], "broken.toml:2"),
        (
            vec!["--world", "atlantis"],
            "no bundled world or file `atlantis`",
        ),
        (vec!["--seconds", "0"], "--seconds"),
        (vec!["--plot", "no/such/dir/p.png"], "does not exist"),
        (
            vec!["--suite", "--worlds", "atlantis"],
            "no bundled world `atlantis`",
        ),
        (vec!["--remote", "phone"], "expected ADDR:PORT"),
        (
            vec!["--remote", "127.0.0.1:0", "--remote-token", "abc"],
            "at least 8 letters or digits",
        ),
    ];
    for (extra, needle) in cases {
        let mut args = vec!["sim"];
        args.extend(extra.iter().copied());
        let o = run(&args, dir.path());
        let err = text(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {o:?}");
        assert_eq!(err.trim().lines().count(), 1, "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: {err}");
    }
    assert!(!dir.path().join("no").exists());
}

/// With the cargo feature `gpu` and an adapter (Mesa's lavapipe will do): the steer preset
/// without its speckle filter drives the same path on the GPU as on the CPU, as the maps are
/// bit-identical. `cargo test --features gpu --test cli_sim`; skipped without an adapter
/// unless `STEREOPILOT_GPU_REQUIRED=1`.
#[cfg(feature = "gpu")]
#[test]
fn a_simulation_on_the_gpu_drives_the_cpus_path() {
    let dir = tempfile::tempdir().unwrap();
    let mut runs = Vec::new();
    for device in ["cpu", "gpu"] {
        let out = format!("{device}.json");
        let o = run(
            &[
                "sim",
                "--world",
                "kitchen",
                "--seconds",
                "2",
                "--preset",
                "steer",
                "--speckle-size",
                "0",
                "--device",
                device,
                "--json",
                &out,
            ],
            dir.path(),
        );
        let err = text(&o.stderr);
        let required = std::env::var_os("STEREOPILOT_GPU_REQUIRED").is_some_and(|v| v != "0");
        if device == "gpu" && err.contains("no GPU adapter found") && !required {
            eprintln!("skipped: {err}");
            return;
        }
        assert!(o.status.success(), "{device}: {o:?}");
        runs.push(json(&dir.path().join(&out)));
    }
    assert_eq!(runs[0], runs[1], "the GPU drove another path");
    assert!(runs[0]["distance_m"].as_f64().unwrap() > 0.0, "it drives");
}
