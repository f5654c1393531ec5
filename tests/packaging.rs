//! The packaging (packaging/): the example config the package installs is the binary's, and
//! the systemd unit passes `systemd-analyze verify`.

use std::path::Path;
use std::process::Command;

mod common;
use common::{run, text};

#[test]
fn the_packaged_config_is_the_example() {
    let dir = tempfile::tempdir().unwrap();
    let o = run(&["config", "example"], dir.path());
    assert!(o.status.success(), "{o:?}");
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let packaged = std::fs::read_to_string(root.join("packaging/robot.toml")).unwrap();
    assert!(
        text(&o.stdout) == packaged,
        "packaging/robot.toml differs from `stereopilot config example`: regenerate it with \
         `stereopilot config example > packaging/robot.toml`"
    );
    // And it is a valid file as it stands.
    let o = run(
        &[
            "config",
            "check",
            root.join("packaging/robot.toml").to_str().unwrap(),
        ],
        dir.path(),
    );
    assert!(o.status.success(), "{o:?}");
}

#[test]
fn the_systemd_unit_verifies() {
    if Command::new("systemd-analyze")
        .arg("--version")
        .output()
        .is_err()
    {
        eprintln!(
            "SKIPPED: systemd-analyze is not installed (scripts/install-deps.sh installs systemd)"
        );
        return;
    }
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let unit = std::fs::read_to_string(root.join("packaging/stereopilot.service")).unwrap();
    assert!(
        unit.contains(
            "\nExecStart=/usr/bin/stereopilot run --config /etc/stereopilot/robot.toml\n"
        ),
        "{unit}"
    );
    for line in [
        "Restart=on-failure",
        "KillSignal=SIGTERM",
        "User=stereopilot",
        "SupplementaryGroups=dialout video",
    ] {
        assert!(unit.contains(&format!("\n{line}\n")), "{line} missing");
    }
    // verify insists that the binary exists: the built one stands in for /usr/bin's.
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("stereopilot.service");
    std::fs::write(
        &path,
        unit.replace("/usr/bin/stereopilot", env!("CARGO_BIN_EXE_stereopilot")),
    )
    .unwrap();
    let o = Command::new("systemd-analyze")
        .arg("verify")
        .arg(&path)
        .output()
        .unwrap();
    let said = format!("{}{}", text(&o.stdout), text(&o.stderr));
    // Warnings (an unknown key, a bad value) exit 0 too: any output about the unit fails.
    let about_unit: Vec<&str> = said
        .lines()
        .filter(|l| l.contains("stereopilot.service"))
        .collect();
    assert!(o.status.success() && about_unit.is_empty(), "{said}");
}
