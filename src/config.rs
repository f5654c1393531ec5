//! `run --config FILE`: the run's settings from a TOML file, under the command line.
//!
//! Every `run` flag has one key, in a table ([`KEYS`]). The file is read before clap parses
//! the command for real: each value is checked for its TOML type and then against its flag's
//! own clap parser (so a range, an enum or a size is refused exactly as on the command line),
//! and an error names the file and the line, as the simulator's world files do. The values
//! whose flags the command line does not give are then put in front of the command line's
//! arguments as `--flag=value`, and clap parses the merged list: requirements, conflicts
//! and defaults stay clap's, and `cmd_run` never knows where a value came from. A flag on
//! the command line wins over its key (and over the keys of the flags it conflicts with, so
//! `--replay DIR` replaces the file's cameras).
//!
//! This module owns the key table, the example file and the merged settings that a
//! recording keeps; it must not hold what a flag means (that stays in the flag's struct).

use std::ffi::OsString;
use std::path::{Path, PathBuf};

use clap::parser::ValueSource;
use toml::Spanned;
use toml::de::{DeTable, DeValue};

/// The TOML type of a key and how its value becomes arguments.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// A string: `--flag=VALUE`.
    Text,
    /// An integer: `--flag=N`.
    Integer,
    /// An integer or a float: `--flag=X`.
    Number,
    /// `true` or `false`: `--flag=BOOL`.
    Bool,
    /// A switch flag (no value): `true` gives `--flag`, `false` nothing.
    Switch,
    /// An array of strings: one `--flag VALUE...` (or one `--flag=VALUE` each, for flags
    /// that take one value an occurrence).
    List,
}

/// What the example file shows for a key.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Example {
    /// The flag's default, from clap.
    Default,
    /// A value the robot must set (the flag is required): shown uncommented.
    Set(&'static str),
    /// A commented-out illustration for a flag without a default.
    Commented(&'static str),
}

/// One config key: `[table] name`, the clap id of its `run` flag, its type and example.
#[derive(Debug)]
pub struct Key {
    pub table: &'static str,
    pub name: &'static str,
    pub arg: &'static str,
    pub kind: Kind,
    pub example: Example,
}

const fn key(
    table: &'static str,
    name: &'static str,
    arg: &'static str,
    kind: Kind,
    example: Example,
) -> Key {
    Key {
        table,
        name,
        arg,
        kind,
        example,
    }
}

use Example::{Commented as C, Default as D, Set as S};
use Kind::*;

/// The tables, in the order of the example file, with the line that heads each.
#[rustfmt::skip]
pub const TABLES: [(&str, &str); 8] = [
    (
        "camera",
        "The cameras (or a video, or a recording) and how they are captured.",
    ),
    (
        "motor",
        "Where the motor bytes go, and when the motors stop by themselves.",
    ),
    (
        "matching",
        "The matching method: a preset, then overrides; each unset key keeps the preset's value (or the library default shown).",
    ),
    ("decision", "The steering decision."),
    (
        "memory",
        "The obstacle memory (on with camera_height, which needs camera.calib) and the robot's geometry.",
    ),
    (
        "output",
        "Recording, the preview picture, the status line and Foxglove (live view and MCAP recording).",
    ),
    ("remote", "The phone remote (off unless address is set)."),
    (
        "ros2",
        "The ROS 2 node over DDS (off unless enabled): disparity, camera_info, cmd_vel and status out, a Twist on cmd_vel_in drives.",
    ),
];

/// Every `run` flag's key. A key's name is its flag's name with `_` for `-`, except
/// `motor.port` (`--motor`), `remote.address` (`--remote`), `remote.token`
/// (`--remote-token`), `remote.http` (`--remote-http`), `ros2.enabled` (`--ros2`),
/// `ros2.domain` (`--ros2-domain`) and `ros2.namespace` (`--ros2-namespace`).
#[rustfmt::skip]
pub const KEYS: &[Key] = &[
    key("camera", "left", "left", Text, S("\"/dev/video0\"")),
    key("camera", "right", "right", Text, S("\"/dev/video2\"")),
    key("camera", "replay", "replay", Text, C("\"/var/lib/stereopilot/run1\"")),
    key("camera", "size", "size", Text, D),
    key("camera", "fps", "fps", Number, D),
    key("camera", "format", "format", Text, D),
    key("camera", "max_skew", "max_skew", Integer, D),
    key("camera", "control", "control", List, C("[\"both:white_balance_automatic=0\", \"left:brightness=120\"]")),
    key("camera", "calib", "calib", List, C("[\"/etc/stereopilot/stereo.yml\"]")),
    key("camera", "pace", "pace", Text, D),
    key("motor", "port", "motor", Text, S("\"/dev/ttyUSB0\"")),
    key("motor", "baud", "baud", Integer, D),
    key("motor", "order", "order", Text, D),
    key("motor", "stall_ms", "stall_ms", Integer, D),
    key("matching", "preset", "preset", Text, C("\"steer\"")),
    key("matching", "cost", "cost", Text, C("\"census\"")),
    key("matching", "census", "census", Text, C("\"5x5\"")),
    key("matching", "prefilter", "prefilter", Text, C("\"none\"")),
    key("matching", "window", "window", Integer, C("9")),
    key("matching", "min_disp", "min_disp", Integer, C("0")),
    key("matching", "max_disp", "max_disp", Integer, C("64")),
    key("matching", "mode", "mode", Text, C("\"dense\"")),
    key("matching", "texture", "texture", Number, C("2.0")),
    key("matching", "widen", "widen", Integer, C("4")),
    key("matching", "uniqueness", "uniqueness", Integer, C("10")),
    key("matching", "subpixel", "subpixel", Text, C("\"parabola\"")),
    key("matching", "lr_check", "lr_check", Integer, C("1")),
    key("matching", "speckle_size", "speckle_size", Integer, C("100")),
    key("matching", "speckle_range", "speckle_range", Number, C("1.0")),
    key("matching", "fill", "fill", Bool, C("false")),
    key("matching", "segments", "segments", Bool, C("true")),
    key("matching", "seg_k", "seg_k", Integer, C("200")),
    key("matching", "seg_min_size", "seg_min_size", Integer, C("30")),
    key("matching", "seg_reach", "seg_reach", Integer, C("2")),
    key("matching", "seg_max_measured", "seg_max_measured", Number, C("1.0")),
    key("matching", "seg_min_inliers", "seg_min_inliers", Integer, C("40")),
    key("matching", "seg_share", "seg_share", Number, C("0.9")),
    key("matching", "seg_tolerance", "seg_tolerance", Number, C("1.0")),
    key("matching", "p1", "p1", Integer, C("10")),
    key("matching", "p2", "p2", Integer, C("120")),
    key("matching", "paths", "paths", Integer, C("8")),
    key("matching", "threads", "threads", Integer, C("4")),
    key("matching", "device", "device", Text, D),
    key("matching", "max_memory", "max_memory", Text, C("\"512M\"")),
    key("decision", "policy", "policy", Text, D),
    key("decision", "close", "close", Number, D),
    key("decision", "rows", "rows", Text, D),
    key("decision", "when_blind", "when_blind", Text, D),
    key("memory", "camera_height", "camera_height", Number, C("0.10")),
    key("memory", "top_speed", "top_speed", Number, D),
    key("memory", "wheel_base", "wheel_base", Number, D),
    key("output", "record", "record", Text, C("\"/var/lib/stereopilot/run1\"")),
    key("output", "preview", "preview", Text, C("\"/run/stereopilot/preview.png\"")),
    key("output", "quiet", "quiet", Switch, D),
    key("output", "foxglove", "foxglove", Text, C("\"127.0.0.1:8765\"")),
    key("output", "mcap", "mcap", Text, C("\"/var/lib/stereopilot/run1.mcap\"")),
    key("remote", "address", "remote", Text, C("\"0.0.0.0:8443\"")),
    key("remote", "token", "remote_token", Text, C("\"changeme1234\"")),
    key("remote", "http", "remote_http", Switch, D),
    key("ros2", "enabled", "ros2", Switch, D),
    key("ros2", "domain", "ros2_domain", Integer, D),
    key("ros2", "namespace", "ros2_namespace", Text, D),
];

/// A bad config file: `file:line: problem`, or a file that cannot be read.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct ConfigError(pub String);

/// The command line after merging a config file.
#[derive(Debug, Default)]
pub struct Expanded {
    /// The arguments for clap: the file's values, then the command line's.
    pub argv: Vec<OsString>,
    /// The file, when `run --config` was given.
    pub file: Option<PathBuf>,
    /// The keys whose values came from the file, with their lines (the rest are the command
    /// line's or defaults).
    pub from_file: Vec<(&'static Key, usize)>,
}

/// A key's value in the file: the argument values it stands for and its line.
struct Entry {
    key: &'static Key,
    values: Vec<String>,
    line: usize,
}

fn line_of(text: &str, offset: usize) -> usize {
    let offset = offset.min(text.len());
    text.as_bytes()[..offset]
        .iter()
        .filter(|&&b| b == b'\n')
        .count()
        + 1
}

fn kind_name(v: &DeValue<'_>) -> &'static str {
    match v {
        DeValue::String(_) => "a string",
        DeValue::Integer(_) => "an integer",
        DeValue::Float(_) => "a float",
        DeValue::Boolean(_) => "a boolean",
        DeValue::Datetime(_) => "a date",
        DeValue::Array(_) => "an array",
        DeValue::Table(_) => "a table",
    }
}

fn integer(v: &DeValue<'_>) -> Option<String> {
    let i = v.as_integer()?;
    i128::from_str_radix(&i.as_str().replace('_', ""), i.radix())
        .ok()
        .map(|n| n.to_string())
}

fn float(v: &DeValue<'_>) -> Option<String> {
    let f = v.as_float()?;
    let x: f64 = f.as_str().replace('_', "").parse().ok()?;
    x.is_finite().then(|| x.to_string())
}

/// The argument values of one key, or what its TOML type should have been.
fn values_of(key: &Key, v: &DeValue<'_>) -> Result<Vec<String>, String> {
    let got = || kind_name(v);
    let one = |s: Option<String>, want: &str| {
        s.map(|s| vec![s])
            .ok_or_else(|| format!("expected {want}, got {}", got()))
    };
    match key.kind {
        Text => one(v.as_str().map(str::to_string), "a string"),
        Integer => one(integer(v), "an integer"),
        Number => one(integer(v).or_else(|| float(v)), "a finite number"),
        Bool => one(v.as_bool().map(|b| b.to_string()), "true or false"),
        Switch => match v.as_bool() {
            Some(true) => Ok(vec!["true".into()]),
            Some(false) => Ok(vec![]),
            None => Err(format!("expected true or false, got {}", got())),
        },
        List => {
            let want = || format!("expected an array of strings, got {}", got());
            let a = v.as_array().ok_or_else(want)?;
            a.iter()
                .map(|e| e.get_ref().as_str().map(str::to_string).ok_or_else(want))
                .collect()
        }
    }
}

/// Parses a config file's text into its keys' values; every error is `name:line: problem`.
fn entries(name: &str, text: &str) -> Result<Vec<Entry>, ConfigError> {
    let at = |offset: usize, msg: String| {
        ConfigError(format!("{name}:{}: {msg}", line_of(text, offset)))
    };
    let doc: Spanned<DeTable<'_>> = DeTable::parse(text).map_err(|e| {
        let offset = e.span().map_or(0, |s| s.start);
        at(offset, e.message().trim().replace('\n', "; "))
    })?;
    let tables: Vec<&str> = TABLES.iter().map(|t| t.0).collect();
    let mut out = Vec::new();
    for (tname, tvalue) in doc.get_ref() {
        let tn: &str = tname.get_ref();
        let Some(table) = tvalue.get_ref().as_table() else {
            let msg = match KEYS.iter().find(|k| k.name == tn) {
                Some(k) => format!("`{tn}` belongs in a table: [{}] {tn}", k.table),
                None => format!(
                    "unknown key `{tn}`; keys go in the tables {}",
                    tables.join(", ")
                ),
            };
            return Err(at(tname.span().start, msg));
        };
        if !tables.contains(&tn) {
            return Err(at(
                tname.span().start,
                format!(
                    "unknown table [{tn}]; expected one of {}",
                    tables.join(", ")
                ),
            ));
        }
        for (kname, value) in table {
            let kn: &str = kname.get_ref();
            let Some(key) = KEYS.iter().find(|k| k.table == tn && k.name == kn) else {
                let hint = match KEYS.iter().find(|k| k.name == kn) {
                    Some(k) => format!("it belongs in [{}]", k.table),
                    None => {
                        let names: Vec<&str> = KEYS
                            .iter()
                            .filter(|k| k.table == tn)
                            .map(|k| k.name)
                            .collect();
                        format!("expected one of {}", names.join(", "))
                    }
                };
                return Err(at(
                    kname.span().start,
                    format!("unknown key `{kn}` in [{tn}]; {hint}"),
                ));
            };
            let values = values_of(key, value.get_ref())
                .map_err(|m| at(value.span().start, format!("{tn}.{kn}: {m}")))?;
            out.push(Entry {
                key,
                values,
                line: line_of(text, value.span().start),
            });
        }
    }
    Ok(out)
}

/// The arguments that stand for a key's values.
fn tokens(arg: &clap::Arg, key: &Key, values: &[String]) -> Vec<String> {
    let long = format!("--{}", arg.get_long().unwrap_or(key.arg));
    match key.kind {
        Switch => values.iter().map(|_| long.clone()).collect(),
        List if arg.get_num_args().is_some_and(|n| n.max_values() > 1) => {
            if values.is_empty() {
                vec![]
            } else {
                std::iter::once(long)
                    .chain(values.iter().cloned())
                    .collect()
            }
        }
        _ => values.iter().map(|v| format!("{long}={v}")).collect(),
    }
}

/// Checks a key's values with its flag's own parser (alone: requirements and conflicts are
/// for the merged command line), as one line.
fn check_values(arg: &clap::Arg, tokens: &[String]) -> Result<(), String> {
    let mut probe = clap::Arg::new(arg.get_id().clone())
        .value_parser(arg.get_value_parser().clone())
        .action(arg.get_action().clone())
        .allow_negative_numbers(arg.get_action().takes_values());
    if let Some(long) = arg.get_long() {
        probe = probe.long(long.to_string());
    }
    if let Some(n) = arg.get_num_args() {
        probe = probe.num_args(n);
    }
    if let Some(names) = arg.get_value_names() {
        probe = probe.value_names(names.to_vec());
    }
    clap::Command::new("config")
        .no_binary_name(true)
        .disable_help_flag(true)
        .arg(probe)
        .try_get_matches_from(tokens)
        .map(|_| ())
        .map_err(|e| {
            let line = crate::usage_error(&e);
            let line = line.strip_suffix(" (see --help)").unwrap_or(&line);
            line.strip_prefix("error: ").unwrap_or(line).to_string()
        })
}

/// The `run` subcommand of `cmd`, built (so its arguments carry their final settings).
fn run_command(cmd: &clap::Command) -> clap::Command {
    let mut cmd = cmd.clone();
    cmd.build();
    cmd.find_subcommand("run")
        .expect("the CLI has a run subcommand")
        .clone()
}

/// `run --config FILE ...` into the merged argument list; anything else unchanged.
pub fn expand(cmd: &clap::Command, argv: Vec<OsString>) -> Result<Expanded, ConfigError> {
    let unchanged = |argv| Expanded {
        argv,
        ..Default::default()
    };
    // Which flags the command line gives: a first parse that ignores what is missing (the
    // file may hold it). A command line clap refuses outright is left for the real parse.
    let Ok(first) = cmd.clone().ignore_errors(true).try_get_matches_from(&argv) else {
        return Ok(unchanged(argv));
    };
    let Some(("run", given)) = first.subcommand() else {
        return Ok(unchanged(argv));
    };
    let Some(file) = given.get_one::<PathBuf>("config").cloned() else {
        return Ok(unchanged(argv));
    };
    let text = std::fs::read_to_string(&file)
        .map_err(|e| ConfigError(format!("reading the config file {}: {e}", file.display())))?;
    let run = run_command(cmd);
    let on_command_line = |id: &str| {
        given.try_get_raw(id).is_ok_and(|v| v.is_some())
            && given.value_source(id) == Some(ValueSource::CommandLine)
    };
    let mut injected = Vec::new();
    let mut from_file = Vec::new();
    for e in entries(&file.display().to_string(), &text)? {
        let arg = run
            .get_arguments()
            .find(|a| a.get_id() == e.key.arg)
            .expect("every key names a run flag (tested)");
        let t = tokens(arg, e.key, &e.values);
        if !t.is_empty() {
            check_values(arg, &t).map_err(|m| {
                ConfigError(format!(
                    "{}:{}: {}.{}: {m}",
                    file.display(),
                    e.line,
                    e.key.table,
                    e.key.name
                ))
            })?;
        }
        // Given on the command line, or in conflict (either way round) with a flag that is.
        let overridden = on_command_line(e.key.arg)
            || run.get_arguments().any(|c| {
                on_command_line(c.get_id().as_str())
                    && (run.get_arg_conflicts_with(arg).contains(&c)
                        || run.get_arg_conflicts_with(c).contains(&arg))
            });
        if overridden || t.is_empty() {
            continue;
        }
        injected.extend(t.into_iter().map(OsString::from));
        from_file.push((e.key, e.line));
    }
    // `stereopilot run` has no global flags before it: the file's values go right after it.
    let mut merged = argv;
    let at = 1
        + merged
            .iter()
            .skip(1)
            .position(|a| a == "run")
            .expect("the first parse found run")
        + 1;
    merged.splice(at..at, injected);
    Ok(Expanded {
        argv: merged,
        file: Some(file),
        from_file,
    })
}

impl Expanded {
    /// Where an error came from: the first flag it names whose value the file gave, as
    /// ` (FILE:LINE: table.key)`, or nothing.
    pub fn locate(&self, message: &str) -> String {
        let Some(file) = &self.file else {
            return String::new();
        };
        let named = message
            .split(|c: char| !(c.is_ascii_alphanumeric() || c == '-'))
            .filter_map(|w| w.strip_prefix("--"));
        for flag in named {
            let id = flag.replace('-', "_");
            if let Some((k, line)) = self.from_file.iter().find(|(k, _)| k.arg == id) {
                return format!(" ({}:{line}: {}.{})", file.display(), k.table, k.name);
            }
        }
        String::new()
    }

    /// [`locate`](Self::locate) for clap's refusals of the merged command line: where no
    /// flag is the file's, a note that its flags include the file's keys.
    pub fn locate_usage(&self, message: &str) -> String {
        match (self.locate(message), &self.file) {
            (at, Some(file)) if at.is_empty() => {
                format!(" (flags include the keys of {})", file.display())
            }
            (at, _) => at,
        }
    }
}

/// A key's value in force, as JSON of its TOML type (`null` where it has none).
fn value_json(m: &clap::ArgMatches, key: &Key) -> serde_json::Value {
    use serde_json::Value;
    let raw: Vec<String> = match m.try_get_raw(key.arg) {
        Ok(Some(v)) => v.map(|s| s.to_string_lossy().into_owned()).collect(),
        _ => return Value::Null,
    };
    let first = || raw.first().cloned().unwrap_or_default();
    match key.kind {
        List => raw.into_iter().map(Value::String).collect(),
        Switch | Bool => Value::Bool(first() == "true"),
        Integer => first()
            .parse::<i64>()
            .map_or(Value::String(first()), Value::from),
        Number => first()
            .parse::<f64>()
            .map_or(Value::String(first()), Value::from),
        Text => Value::String(first()),
    }
}

/// The settings in force for a `run`, as the config file's tables (every key, `null` where
/// unset), with where each value came from: what `settings.json` records and `config check`
/// prints.
pub fn settings(m: &clap::ArgMatches, expanded: &Expanded) -> serde_json::Value {
    let mut tables = serde_json::Map::new();
    let mut origin = serde_json::Map::new();
    for k in KEYS {
        let t = tables
            .entry(k.table)
            .or_insert_with(|| serde_json::Value::Object(Default::default()));
        t[k.name] = value_json(m, k);
        let no = format!("no_{}", k.arg);
        let negated = k.kind == Switch
            && m.ids().any(|id| id == no.as_str())
            && m.value_source(&no) == Some(ValueSource::CommandLine);
        let from = if expanded.from_file.iter().any(|f| std::ptr::eq(f.0, k)) {
            Some("file")
        } else if negated {
            Some("command line")
        } else {
            match m.value_source(k.arg) {
                Some(ValueSource::CommandLine) => Some("command line"),
                Some(ValueSource::DefaultValue) => Some("default"),
                _ => None,
            }
        };
        if let Some(from) = from {
            origin.insert(format!("{}.{}", k.table, k.name), from.into());
        }
    }
    serde_json::json!({
        "config": expanded.file.as_ref().map(|p| p.display().to_string()),
        "settings": tables,
        "origin": origin,
    })
}

fn wrap(text: &str, width: usize) -> Vec<String> {
    let mut lines = Vec::new();
    for para in text.split('\n') {
        let mut line = String::new();
        for word in para.split_whitespace() {
            if !line.is_empty() && line.len() + 1 + word.len() > width {
                lines.push(std::mem::take(&mut line));
            }
            if !line.is_empty() {
                line.push(' ');
            }
            line.push_str(word);
        }
        lines.push(line);
    }
    lines
}

fn toml_string(s: &str) -> String {
    let mut out = String::from("\"");
    for c in s.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            c if c.is_control() => out.push_str(&format!("\\u{:04X}", c as u32)),
            c => out.push(c),
        }
    }
    out.push('"');
    out
}

/// The commented example file: every key, with its flag's help and its default (keys without
/// one commented out with an illustration).
pub fn example(cmd: &clap::Command) -> String {
    let run = run_command(cmd);
    let mut s = String::new();
    s.push_str(
        "# stereopilot run --config FILE: every `run` flag as a key (`stereopilot config example`\n\
         # prints this file). A flag given on the command line wins over its key. A key's name is\n\
         # its flag's with `_` for `-` (motor.port is --motor; remote.address, .token and .http\n\
         # are --remote, --remote-token and --remote-http; ros2.enabled, .domain and .namespace\n\
         # are --ros2, --ros2-domain and --ros2-namespace). Commented keys have no default.\n",
    );
    for (table, about) in &TABLES {
        s.push('\n');
        for l in wrap(about, 88) {
            s.push_str(&format!("# {l}\n"));
        }
        s.push_str(&format!("[{table}]\n"));
        for k in KEYS.iter().filter(|k| k.table == *table) {
            let arg = run
                .get_arguments()
                .find(|a| a.get_id() == k.arg)
                .expect("every key names a run flag (tested)");
            let help = arg.get_help().map(|h| h.to_string()).unwrap_or_default();
            let long = arg.get_long().unwrap_or(k.arg);
            let choices: Vec<String> = arg
                .get_possible_values()
                .iter()
                .filter(|v| !v.is_hide_set())
                .map(|v| v.get_name().to_string())
                .collect();
            let choices = match (k.kind, choices.is_empty()) {
                (Text, false) => format!("; one of {}", choices.join(", ")),
                _ => String::new(),
            };
            s.push('\n');
            for l in wrap(&format!("{help} (--{long}{choices})"), 88) {
                s.push_str(&format!("# {l}\n").replace("# \n", "#\n"));
            }
            let default = || {
                let d: Vec<String> = arg
                    .get_default_values()
                    .iter()
                    .map(|v| v.to_string_lossy().into_owned())
                    .collect();
                match k.kind {
                    Text => toml_string(d.first().map_or("", String::as_str)),
                    List => format!(
                        "[{}]",
                        d.iter()
                            .map(|v| toml_string(v))
                            .collect::<Vec<_>>()
                            .join(", ")
                    ),
                    _ => d.first().cloned().unwrap_or_else(|| "false".into()),
                }
            };
            match k.example {
                Example::Default => s.push_str(&format!("{} = {}\n", k.name, default())),
                Example::Set(v) => s.push_str(&format!("{} = {v}\n", k.name)),
                Example::Commented(v) => s.push_str(&format!("# {} = {v}\n", k.name)),
            }
        }
    }
    s
}

/// Reads and merges a config file as `run --config FILE` would: the run's arguments and
/// settings, after the checks `run` makes before it opens anything.
pub fn load_run(
    cmd: &clap::Command,
    file: &Path,
) -> anyhow::Result<(Box<crate::cmd_run::Args>, serde_json::Value)> {
    let argv: Vec<OsString> = [
        "stereopilot".into(),
        "run".into(),
        "--config".into(),
        file.into(),
    ]
    .into();
    let expanded = expand(cmd, argv)?;
    let m = cmd
        .clone()
        .try_get_matches_from(&expanded.argv)
        .map_err(|e| {
            let line = crate::usage_error(&e);
            ConfigError(format!("{line}{}", expanded.locate_usage(&line)))
        })?;
    let (_, run) = m.subcommand().expect("run");
    // What `run` refuses before it opens anything, as it would.
    let refused = |e: anyhow::Error| {
        let line = crate::one_line(&e);
        ConfigError(format!("{line}{}", expanded.locate(&line)))
    };
    use clap::FromArgMatches;
    let cli = crate::Cli::from_arg_matches(&m).map_err(|e| refused(e.into()))?;
    let crate::Command::Run(a) = cli.command else {
        unreachable!("the expanded arguments are a run")
    };
    let params = a.method.params(64).map_err(refused)?;
    a.device.check().map_err(refused)?;
    a.device.check_params(&params).map_err(refused)?;
    a.decision.params().build().map_err(|e| refused(e.into()))?;
    Ok((a, settings(run, &expanded)))
}

/// Reads and merges a config file as `run --config FILE` would, for `config check`.
pub fn check(cmd: &clap::Command, file: &Path) -> anyhow::Result<serde_json::Value> {
    load_run(cmd, file).map(|(_, settings)| settings)
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::ArgAction;

    /// The `run` flags that have no key: `--config` itself and clap's `--help` and
    /// `--version`.
    const NOT_KEYS: [&str; 3] = ["config", "help", "version"];

    #[test]
    fn every_run_flag_has_a_key_in_the_example() {
        let cmd = crate::command();
        let run = run_command(&cmd);
        let example = example(&cmd);
        for arg in run.get_arguments() {
            let id = arg.get_id().as_str();
            if NOT_KEYS.contains(&id) || arg.get_long().is_none() {
                continue;
            }
            // `--no-X` turns a switch's key off from the command line.
            if let Some(of) = id.strip_prefix("no_") {
                let key = KEYS.iter().find(|k| k.arg == of);
                assert!(
                    key.is_some_and(|k| k.kind == Switch),
                    "--{id} negates no switch key"
                );
                assert!(
                    run.get_arguments()
                        .find(|a| a.get_id() == of)
                        .is_some_and(|a| run.get_arg_conflicts_with(arg).contains(&a)),
                    "--{id} conflicts with --{of}"
                );
                continue;
            }
            let key = KEYS
                .iter()
                .find(|k| k.arg == id)
                .unwrap_or_else(|| panic!("--{} has no config key (add it to KEYS)", id));
            // In its table's section of the example, set or commented out.
            let section = example
                .split(&format!("\n[{}]\n", key.table))
                .nth(1)
                .unwrap_or_else(|| panic!("no [{}] in the example", key.table));
            let section = section.split("\n[").next().unwrap();
            assert!(
                section.contains(&format!("\n{} = ", key.name))
                    || section.contains(&format!("\n# {} = ", key.name)),
                "{}.{} is not in the example",
                key.table,
                key.name
            );
            // The kind matches how clap takes the flag.
            let switch = matches!(arg.get_action(), ArgAction::SetTrue);
            let list = matches!(arg.get_action(), ArgAction::Append);
            assert_eq!(key.kind == Switch, switch, "--{id}: kind {:?}", key.kind);
            assert_eq!(key.kind == List, list, "--{id}: kind {:?}", key.kind);
        }
        for k in KEYS {
            assert!(
                run.get_arguments().any(|a| a.get_id() == k.arg),
                "{}.{} names no run flag ({})",
                k.table,
                k.name,
                k.arg
            );
            assert_eq!(
                KEYS.iter()
                    .filter(|o| o.table == k.table && o.name == k.name)
                    .count(),
                1,
                "{}.{} twice",
                k.table,
                k.name
            );
        }
    }

    fn parse(argv: &[&str]) -> crate::Cli {
        use clap::FromArgMatches;
        let cmd = crate::command();
        let expanded = expand(&cmd, argv.iter().map(OsString::from).collect()).unwrap();
        let m = cmd.try_get_matches_from(&expanded.argv).unwrap();
        crate::Cli::from_arg_matches(&m).unwrap()
    }

    fn run_args(cli: crate::Cli) -> crate::cmd_run::Args {
        match cli.command {
            crate::Command::Run(a) => *a,
            other => panic!("not run: {other:?}"),
        }
    }

    #[test]
    fn the_example_parses_back_to_the_defaults() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("robot.toml");
        std::fs::write(&path, example(&crate::command())).unwrap();
        let mut from_file = run_args(parse(&[
            "stereopilot",
            "run",
            "--config",
            path.to_str().unwrap(),
        ]));
        assert_eq!(from_file.config.as_deref(), Some(path.as_path()));
        from_file.config = None;
        let flags = run_args(parse(&[
            "stereopilot",
            "run",
            "--left",
            "/dev/video0",
            "--right",
            "/dev/video2",
            "--motor",
            "/dev/ttyUSB0",
        ]));
        assert_eq!(format!("{from_file:?}"), format!("{flags:?}"));
    }

    #[test]
    fn every_commented_example_value_is_valid() {
        // Uncommented, every illustration passes its flag's parser (requirements and
        // conflicts aside: replay and left cannot both be set).
        let example = example(&crate::command());
        let mut text = String::new();
        for line in example.lines() {
            let bare = line.strip_prefix("# ").filter(|l| {
                l.split_once(" = ")
                    .is_some_and(|(k, _)| KEYS.iter().any(|key| key.name == k))
            });
            text.push_str(bare.unwrap_or(line));
            text.push('\n');
        }
        let entries = entries("x.toml", &text).unwrap();
        assert_eq!(entries.len(), KEYS.len());
        let run = run_command(&crate::command());
        for e in entries {
            let arg = run
                .get_arguments()
                .find(|a| a.get_id() == e.key.arg)
                .unwrap();
            let t = tokens(arg, e.key, &e.values);
            check_values(arg, &t).unwrap_or_else(|m| panic!("{}: {m}", e.key.name));
        }
    }

    #[test]
    fn the_command_line_wins_over_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("robot.toml");
        std::fs::write(
            &path,
            "[camera]\nleft = \"/dev/video4\"\nright = \"/dev/video6\"\ncontrol = [\"left:gain=3\"]\n\
             [motor]\nport = \"dry-run\"\nbaud = 19200\n[matching]\nwindow = 7\ncalib_typo_free = 1\n",
        )
        .unwrap();
        let p = path.to_str().unwrap();
        let cmd = crate::command();
        let argv = |v: &[&str]| v.iter().map(OsString::from).collect::<Vec<_>>();
        let e = expand(&cmd, argv(&["sp", "run", "--config", p])).unwrap_err();
        assert!(e.0.ends_with(":10: unknown key `calib_typo_free` in [matching]; expected one of preset, cost, census, prefilter, window, min_disp, max_disp, mode, texture, widen, uniqueness, subpixel, lr_check, speckle_size, speckle_range, fill, segments, seg_k, seg_min_size, seg_reach, seg_max_measured, seg_min_inliers, seg_share, seg_tolerance, p1, p2, paths, threads, device, max_memory"), "{e}");
        std::fs::write(
            &path,
            "[camera]\nleft = \"/dev/video4\"\nright = \"/dev/video6\"\ncontrol = [\"left:gain=3\"]\n\
             [motor]\nport = \"dry-run\"\nbaud = 19200\n[matching]\nwindow = 7\n",
        )
        .unwrap();
        let a = run_args(parse(&[
            "sp",
            "run",
            "--window",
            "5",
            "--config",
            p,
            "--control",
            "right:gain=1",
            "--baud",
            "9600",
        ]));
        assert_eq!(a.left.as_deref(), Some("/dev/video4"));
        assert_eq!(a.motor, "dry-run");
        assert_eq!(a.baud, 9600);
        assert_eq!(a.method.window, Some(5));
        assert_eq!(a.control, ["right:gain=1"]);
        // --replay conflicts with the file's cameras, and replaces them.
        let a = run_args(parse(&["sp", "run", "--config", p, "--replay", "rec"]));
        assert_eq!((a.left, a.right), (None, None));
        assert_eq!(a.replay.as_deref(), Some(Path::new("rec")));
        assert_eq!(a.method.window, Some(7));
    }

    #[test]
    fn bad_values_name_the_line_and_the_key() {
        let cases = [
            (
                "[motor]\nbaud = \"fast\"\n",
                ":2: motor.baud: expected an integer, got a string",
            ),
            (
                "[motor]\n\nstall_ms = 1\n",
                ":3: motor.stall_ms: invalid value '1' for '--stall-ms",
            ),
            (
                "[matching]\npreset = \"best\"\n",
                ":2: matching.preset: invalid value 'best'",
            ),
            (
                "[camera]\nfps = \"30\"\n",
                ":2: camera.fps: expected a finite number, got a string",
            ),
            (
                "[camera]\ncontrol = \"gain=1\"\n",
                ":2: camera.control: expected an array of strings",
            ),
            (
                "[camera]\ncalib = [\"a\", \"b\", \"c\"]\n",
                ":2: camera.calib: unexpected argument 'c'",
            ),
            (
                "[output]\nquiet = 1\n",
                ":2: output.quiet: expected true or false, got an integer",
            ),
            (
                "[camra]\nfps = 1\n",
                ":1: unknown table [camra]; expected one of camera,",
            ),
            (
                "baud = 9600\n",
                ":1: `baud` belongs in a table: [motor] baud",
            ),
            (
                "[camera]\nbaud = 9600\n",
                ":2: unknown key `baud` in [camera]; it belongs in [motor]",
            ),
            ("[camera]\nfps = 1\nfps = 2\n", ":3: duplicate key"),
            ("[camera\n", ":1: "),
            (
                "[decision]\nrows = \"1..0\"\n",
                ":2: decision.rows: invalid value '1..0'",
            ),
        ];
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("r.toml");
        let cmd = crate::command();
        for (text, want) in cases {
            std::fs::write(&path, text).unwrap();
            let argv = ["sp", "run", "--config", path.to_str().unwrap()];
            let e = expand(&cmd, argv.iter().map(OsString::from).collect()).unwrap_err();
            let want = format!("{}{want}", path.display());
            assert!(e.0.starts_with(&want), "{text:?}: {e} (want {want})");
            assert!(!e.0.contains('\n'), "{e}");
        }
    }
}
