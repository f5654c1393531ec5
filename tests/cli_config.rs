//! `run --config FILE` and `stereopilot config` through the built binary: the merged settings a
//! recording keeps, the command line over the file, the refusals with file:line.

mod common;
use common::{run, sequence, text};

/// A refusal: exit 2, one line on stderr that starts with `want`, no panic.
fn refused(o: &std::process::Output, want: &str) {
    let err = text(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{o:?}");
    assert_eq!(err.lines().count(), 1, "one line: {err}");
    assert!(err.starts_with(want), "want {want:?}, got {err}");
    assert!(!err.contains("panicked"), "{err}");
}

const ROBOT: &str = r#"# a replay robot
[camera]
replay = "seq"
pace = "fastest"

[motor]
port = "dry-run"
baud = 19200

[matching]
max_disp = 16
window = 5

[output]
record = "rec"
quiet = true
"#;

#[test]
fn a_run_from_a_config_file_records_the_merged_settings() {
    let dir = tempfile::tempdir().unwrap();
    sequence(&dir.path().join("seq"), 6);
    std::fs::write(dir.path().join("robot.toml"), ROBOT).unwrap();
    let o = run(
        &["run", "--config", "robot.toml", "--window", "7"],
        dir.path(),
    );
    assert!(o.status.success(), "{o:?}");
    let err = text(&o.stderr);
    assert!(err.contains("finished: 6 pairs"), "{err}");
    // port = "dry-run": one line a byte on stdout.
    assert!(text(&o.stdout).lines().count() >= 6, "{o:?}");
    let s: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.path().join("rec/settings.json")).unwrap(),
    )
    .unwrap();
    let extra = &s["extra"];
    assert_eq!(extra["config"], "robot.toml");
    let set = &extra["settings"];
    assert_eq!(set["camera"]["replay"], "seq");
    assert_eq!(set["camera"]["left"], serde_json::Value::Null);
    assert_eq!(set["motor"]["port"], "dry-run");
    assert_eq!(set["motor"]["baud"], 19200);
    assert_eq!(set["motor"]["stall_ms"], 200);
    assert_eq!(set["matching"]["max_disp"], 16);
    assert_eq!(set["matching"]["window"], 7);
    assert_eq!(set["output"]["quiet"], true);
    assert_eq!(set["decision"]["close"], 0.8);
    let origin = &extra["origin"];
    assert_eq!(origin["motor.baud"], "file");
    assert_eq!(origin["matching.window"], "command line");
    assert_eq!(origin["motor.stall_ms"], "default");
    // The method line the recording names is the merged one (window 7 from the command line).
    assert!(
        s["method"].as_str().unwrap().contains("7x7"),
        "{}",
        s["method"]
    );
    assert_eq!(s["max_disp"], 16);
}

#[test]
fn a_switch_the_file_turns_on_the_command_line_turns_off() {
    let dir = tempfile::tempdir().unwrap();
    sequence(&dir.path().join("seq"), 3);
    std::fs::write(dir.path().join("robot.toml"), ROBOT).unwrap();
    let o = run(&["run", "--config", "robot.toml", "--no-quiet"], dir.path());
    assert!(o.status.success(), "{o:?}");
    let s: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.path().join("rec/settings.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(s["extra"]["settings"]["output"]["quiet"], false);
    assert_eq!(s["extra"]["origin"]["output.quiet"], "command line");
    // Both on the command line is a contradiction clap refuses.
    let o = run(
        &["run", "--config", "robot.toml", "--quiet", "--no-quiet"],
        dir.path(),
    );
    assert_eq!(o.status.code(), Some(2), "{o:?}");
    assert!(text(&o.stderr).contains("cannot be used with"), "{o:?}");
}

#[test]
fn bad_config_files_are_refused_with_file_and_line_before_anything_is_written() {
    let dir = tempfile::tempdir().unwrap();
    sequence(&dir.path().join("seq"), 2);
    let cases = [
        (
            ROBOT.replace("baud = 19200", "baud = 19200\nbuad = 9600"),
            "error: robot.toml:9: unknown key `buad` in [motor]; expected one of port, baud, order, stall_ms",
        ),
        (
            ROBOT.replace("baud = 19200", "baud = \"fast\""),
            "error: robot.toml:8: motor.baud: expected an integer, got a string",
        ),
        (
            ROBOT.replace("window = 5", "window = 5.5"),
            "error: robot.toml:12: matching.window: expected an integer, got a float",
        ),
        (
            ROBOT.replace("[output]", "[outputs]"),
            "error: robot.toml:14: unknown table [outputs]",
        ),
        (
            ROBOT.replace("window = 5", "mode = \"fastest\""),
            "error: robot.toml:12: matching.mode: invalid value 'fastest' for '--mode <MODE>'",
        ),
        (
            ROBOT.replace("[matching]", "[matching"),
            "error: robot.toml:10: ",
        ),
    ];
    for (file, want) in cases {
        std::fs::write(dir.path().join("robot.toml"), &file).unwrap();
        let o = run(&["run", "--config", "robot.toml"], dir.path());
        refused(&o, want);
        assert!(!dir.path().join("rec").exists(), "{want}: rec was created");
        // config check says the same.
        let o = run(&["config", "check", "robot.toml"], dir.path());
        refused(&o, want);
    }
    // A file that is not there; a file whose settings clap refuses (two keys whose flags
    // conflict) names the flags and the line of the first the file gave.
    let o = run(&["run", "--config", "nope.toml"], dir.path());
    refused(&o, "error: reading the config file nope.toml: ");
    std::fs::write(
        dir.path().join("robot.toml"),
        ROBOT.replace("[camera]", "[camera]\nleft = \"/dev/video0\""),
    )
    .unwrap();
    let o = run(&["run", "--config", "robot.toml"], dir.path());
    refused(
        &o,
        "error: the argument '--left <SRC>' cannot be used with '--replay <DIR|FILE.mcap>' (see --help) (robot.toml:3: camera.left)",
    );
    // Where no flag named is the file's, the error says the flags include its keys.
    std::fs::write(
        dir.path().join("robot.toml"),
        format!("{ROBOT}[remote]\ntoken = \"abcdefghij\"\n"),
    )
    .unwrap();
    let o = run(&["run", "--config", "robot.toml"], dir.path());
    refused(
        &o,
        "error: the following required arguments were not provided: --remote",
    );
    assert!(
        text(&o.stderr).ends_with("(flags include the keys of robot.toml)\n"),
        "{o:?}"
    );
    assert!(!dir.path().join("rec").exists());
    // A value its flag's parser takes but the run refuses names the flag and the key's line.
    std::fs::write(
        dir.path().join("robot.toml"),
        ROBOT.replace("window = 5", "paths = 5"),
    )
    .unwrap();
    for args in [
        &["run", "--config", "robot.toml"][..],
        &["config", "check", "robot.toml"][..],
    ] {
        let o = run(args, dir.path());
        refused(
            &o,
            "error: --paths 5: SGM aggregates 4 or 8 paths (robot.toml:12: matching.paths)",
        );
    }
    assert!(!dir.path().join("rec").exists());
}

#[test]
fn config_check_prints_the_merged_settings() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("robot.toml"), ROBOT).unwrap();
    let o = run(&["config", "check", "robot.toml"], dir.path());
    assert!(o.status.success(), "{o:?}");
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["settings"]["motor"]["baud"], 19200);
    assert_eq!(v["origin"]["motor.baud"], "file");
    assert_eq!(v["origin"]["motor.order"], "default");
    // check does not run: nothing recorded.
    assert!(!dir.path().join("rec").exists());
}
