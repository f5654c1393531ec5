//! Camera controls by name: `--control left:brightness=120`.
//!
//! V4L2 identifies controls by number and names them in prose ("White Balance,
//! Automatic"); people type the short keys that `v4l2-ctl` prints
//! (`white_balance_automatic`) or the words on the original robot's cameras ("auto white
//! balance", "gain"). This module is pure: it parses settings and resolves them against
//! a list of [`ControlInfo`] (read from a device by the `v4l2` module, or written out in
//! a test), so every rule is tested without a camera.
//!
//! # Setting syntax
//!
//! `[left:|right:|both:]NAME=VALUE`; without a prefix the setting applies to both
//! cameras. `NAME` is matched, after [`control_key`] normalisation, first against the
//! device's own keys, then against the aliases in [`ALIASES`]. `VALUE` is an integer, a
//! boolean (`on`/`off`, `true`/`false`, `yes`/`no`, `1`/`0`) for boolean controls, or a
//! menu entry's index or name for menu controls. Settings are applied in the order given,
//! so put `auto_exposure=1` (manual mode on UVC cameras) before `exposure=...`.

use std::fmt;
use std::str::FromStr;

/// Which cameras a setting is for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Target {
    /// Only the left camera.
    Left,
    /// Only the right camera.
    Right,
    /// Both cameras (also what no prefix means).
    Both,
}

impl Target {
    /// Whether a setting with this target applies to `side`.
    pub fn includes(self, side: crate::Side) -> bool {
        matches!(
            (self, side),
            (Target::Both, _)
                | (Target::Left, crate::Side::Left)
                | (Target::Right, crate::Side::Right)
        )
    }
}

/// One parsed `--control` argument.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ControlSetting {
    /// Cameras it applies to.
    pub target: Target,
    /// The control name as typed.
    pub name: String,
    /// The value as typed; interpreted once the control's type is known.
    pub value: String,
}

impl FromStr for ControlSetting {
    type Err = ControlError;

    fn from_str(input: &str) -> Result<Self, ControlError> {
        let syntax = |reason: &str| ControlError::Syntax {
            input: input.to_string(),
            reason: reason.to_string(),
        };
        let s = input.trim();
        let (target, rest) = match s.split_once(':') {
            Some((prefix, rest)) => {
                let target = match prefix.trim().to_ascii_lowercase().as_str() {
                    "left" | "l" => Target::Left,
                    "right" | "r" => Target::Right,
                    "both" | "all" => Target::Both,
                    _ => return Err(syntax("the prefix must be `left:`, `right:` or `both:`")),
                };
                (target, rest)
            }
            None => (Target::Both, s),
        };
        let (name, value) = rest
            .split_once('=')
            .ok_or_else(|| syntax("expected NAME=VALUE"))?;
        let (name, value) = (name.trim(), value.trim());
        if name.is_empty() {
            return Err(syntax("the control name is empty"));
        }
        if value.is_empty() {
            return Err(syntax("the value is empty"));
        }
        Ok(ControlSetting {
            target,
            name: name.to_string(),
            value: value.to_string(),
        })
    }
}

impl fmt::Display for ControlSetting {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let prefix = match self.target {
            Target::Left => "left:",
            Target::Right => "right:",
            Target::Both => "both:",
        };
        write!(f, "{prefix}{}={}", self.name, self.value)
    }
}

/// The kind of value a control takes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ControlKind {
    /// An integer in `min..=max`.
    Integer,
    /// On or off.
    Boolean,
    /// One of a list of named entries: `(index, name)`.
    Menu(Vec<(i32, String)>),
    /// An action without a value; cannot be set here.
    Button,
    /// Any other V4L2 type (64-bit, string, compound), listed but not settable here.
    Other(u32),
}

/// A control as a device describes it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ControlInfo {
    /// The V4L2 control id (`V4L2_CID_*`).
    pub id: u32,
    /// The driver's name for it, e.g. `White Balance, Automatic`.
    pub name: String,
    /// Value type.
    pub kind: ControlKind,
    /// Smallest value.
    pub min: i32,
    /// Largest value.
    pub max: i32,
    /// Step between values.
    pub step: i32,
    /// Driver default.
    pub default: i32,
    /// The current value, when it could be read.
    pub current: Option<i32>,
    /// The driver marks it read-only.
    pub read_only: bool,
}

impl ControlInfo {
    /// The short key, as `v4l2-ctl` prints it.
    pub fn key(&self) -> String {
        control_key(&self.name)
    }
}

/// V4L2 control ids this crate knows by name (from `linux/v4l2-controls.h`).
pub mod cid {
    /// `V4L2_CID_BRIGHTNESS`
    pub const BRIGHTNESS: u32 = 0x0098_0900;
    /// `V4L2_CID_CONTRAST`
    pub const CONTRAST: u32 = 0x0098_0901;
    /// `V4L2_CID_SATURATION`
    pub const SATURATION: u32 = 0x0098_0902;
    /// `V4L2_CID_HUE`
    pub const HUE: u32 = 0x0098_0903;
    /// `V4L2_CID_AUTO_WHITE_BALANCE`
    pub const AUTO_WHITE_BALANCE: u32 = 0x0098_090c;
    /// `V4L2_CID_GAMMA`
    pub const GAMMA: u32 = 0x0098_0910;
    /// `V4L2_CID_EXPOSURE` (the older, driver-unit exposure)
    pub const EXPOSURE: u32 = 0x0098_0911;
    /// `V4L2_CID_AUTOGAIN`
    pub const AUTOGAIN: u32 = 0x0098_0912;
    /// `V4L2_CID_GAIN`
    pub const GAIN: u32 = 0x0098_0913;
    /// `V4L2_CID_POWER_LINE_FREQUENCY`
    pub const POWER_LINE_FREQUENCY: u32 = 0x0098_0918;
    /// `V4L2_CID_WHITE_BALANCE_TEMPERATURE`
    pub const WHITE_BALANCE_TEMPERATURE: u32 = 0x0098_091a;
    /// `V4L2_CID_SHARPNESS`
    pub const SHARPNESS: u32 = 0x0098_091b;
    /// `V4L2_CID_BACKLIGHT_COMPENSATION`
    pub const BACKLIGHT_COMPENSATION: u32 = 0x0098_091c;
    /// `V4L2_CID_EXPOSURE_AUTO` (a menu: 1 = manual on UVC cameras)
    pub const EXPOSURE_AUTO: u32 = 0x009a_0901;
    /// `V4L2_CID_EXPOSURE_ABSOLUTE` (units of 100 µs)
    pub const EXPOSURE_ABSOLUTE: u32 = 0x009a_0902;
}

/// Names accepted besides the device's own keys, each with the control ids it may mean,
/// tried in order. These cover the controls of the original robot's cameras (brightness,
/// contrast, gain, auto white balance) and exposure.
pub const ALIASES: &[(&str, &[u32])] = &[
    ("brightness", &[cid::BRIGHTNESS]),
    ("contrast", &[cid::CONTRAST]),
    ("saturation", &[cid::SATURATION]),
    ("hue", &[cid::HUE]),
    ("gain", &[cid::GAIN]),
    ("gamma", &[cid::GAMMA]),
    ("sharpness", &[cid::SHARPNESS]),
    ("auto_white_balance", &[cid::AUTO_WHITE_BALANCE]),
    ("white_balance_automatic", &[cid::AUTO_WHITE_BALANCE]),
    ("white_balance_temperature_auto", &[cid::AUTO_WHITE_BALANCE]),
    ("awb", &[cid::AUTO_WHITE_BALANCE]),
    (
        "white_balance_temperature",
        &[cid::WHITE_BALANCE_TEMPERATURE],
    ),
    ("auto_gain", &[cid::AUTOGAIN]),
    ("gain_automatic", &[cid::AUTOGAIN]),
    ("exposure", &[cid::EXPOSURE_ABSOLUTE, cid::EXPOSURE]),
    ("exposure_time_absolute", &[cid::EXPOSURE_ABSOLUTE]),
    ("exposure_absolute", &[cid::EXPOSURE_ABSOLUTE]),
    ("auto_exposure", &[cid::EXPOSURE_AUTO]),
    ("exposure_auto", &[cid::EXPOSURE_AUTO]),
    ("power_line_frequency", &[cid::POWER_LINE_FREQUENCY]),
    ("backlight_compensation", &[cid::BACKLIGHT_COMPENSATION]),
];

/// Errors in parsing or applying a control setting.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum ControlError {
    /// The `--control` text is malformed.
    #[error("bad control setting `{input}`: {reason} (expected [left:|right:|both:]NAME=VALUE)")]
    Syntax {
        /// The text.
        input: String,
        /// What is wrong.
        reason: String,
    },
    /// The device has no such control.
    #[error("{device} has no control `{name}`; it has: {}", available.join(", "))]
    Unknown {
        /// The device.
        device: String,
        /// The name asked for.
        name: String,
        /// The keys it does have.
        available: Vec<String>,
    },
    /// The value does not fit the control's type.
    #[error("{device}: `{value}` is not a valid value for {name}: {reason}")]
    BadValue {
        /// The device.
        device: String,
        /// The control key.
        name: String,
        /// The value given.
        value: String,
        /// Why.
        reason: String,
    },
    /// The value is outside the control's range.
    #[error("{device}: {name}={value} is outside {min}..={max}")]
    OutOfRange {
        /// The device.
        device: String,
        /// The control key.
        name: String,
        /// The value given.
        value: i64,
        /// Smallest allowed.
        min: i32,
        /// Largest allowed.
        max: i32,
    },
    /// The control cannot be written.
    #[error("{device}: control {name} is read-only or has no value to set")]
    NotSettable {
        /// The device.
        device: String,
        /// The control key.
        name: String,
    },
}

/// The `v4l2-ctl` key for a driver's control name: lower case, every run of
/// non-alphanumeric characters turned into one `_`, no leading or trailing `_`
/// (`"White Balance, Automatic"` -> `white_balance_automatic`).
pub fn control_key(name: &str) -> String {
    let mut key = String::with_capacity(name.len());
    let mut pending_sep = false;
    for c in name.chars() {
        if c.is_ascii_alphanumeric() {
            if pending_sep && !key.is_empty() {
                key.push('_');
            }
            pending_sep = false;
            key.push(c.to_ascii_lowercase());
        } else {
            pending_sep = true;
        }
    }
    key
}

/// Finds the control a name means on a device with these controls.
pub fn find_control<'a>(
    device: &str,
    name: &str,
    controls: &'a [ControlInfo],
) -> Result<&'a ControlInfo, ControlError> {
    let key = control_key(name);
    if let Some(c) = controls.iter().find(|c| c.key() == key) {
        return Ok(c);
    }
    if let Some((_, ids)) = ALIASES.iter().find(|(alias, _)| *alias == key) {
        for id in *ids {
            if let Some(c) = controls.iter().find(|c| c.id == *id) {
                return Ok(c);
            }
        }
    }
    Err(ControlError::Unknown {
        device: device.to_string(),
        name: name.to_string(),
        available: controls.iter().map(ControlInfo::key).collect(),
    })
}

/// Resolves a setting to `(control id, raw value)` for a device with these controls,
/// checking the value against the control's type and range.
pub fn resolve(
    device: &str,
    setting: &ControlSetting,
    controls: &[ControlInfo],
) -> Result<(u32, i32), ControlError> {
    let control = find_control(device, &setting.name, controls)?;
    let name = control.key();
    let bad = |reason: &str| ControlError::BadValue {
        device: device.to_string(),
        name: name.clone(),
        value: setting.value.clone(),
        reason: reason.to_string(),
    };
    if control.read_only {
        return Err(ControlError::NotSettable {
            device: device.to_string(),
            name,
        });
    }
    let text = setting.value.trim();
    let value: i64 = match &control.kind {
        ControlKind::Button | ControlKind::Other(_) => {
            return Err(ControlError::NotSettable {
                device: device.to_string(),
                name,
            });
        }
        ControlKind::Boolean => match text.to_ascii_lowercase().as_str() {
            "1" | "on" | "true" | "yes" => 1,
            "0" | "off" | "false" | "no" => 0,
            _ => return Err(bad("expected on/off, true/false, yes/no or 1/0")),
        },
        ControlKind::Integer => parse_int(text).ok_or_else(|| bad("expected an integer"))?,
        ControlKind::Menu(entries) => match parse_int(text) {
            Some(v) => {
                if !entries.is_empty() && !entries.iter().any(|(i, _)| i64::from(*i) == v) {
                    let list: Vec<String> =
                        entries.iter().map(|(i, n)| format!("{i} ({n})")).collect();
                    return Err(bad(&format!("menu entries are {}", list.join(", "))));
                }
                v
            }
            None => {
                let want = control_key(text);
                match entries.iter().find(|(_, n)| control_key(n) == want) {
                    Some((i, _)) => i64::from(*i),
                    None => {
                        let list: Vec<String> =
                            entries.iter().map(|(i, n)| format!("{i} ({n})")).collect();
                        return Err(bad(&format!("menu entries are {}", list.join(", "))));
                    }
                }
            }
        },
    };
    if value < i64::from(control.min) || value > i64::from(control.max) {
        return Err(ControlError::OutOfRange {
            device: device.to_string(),
            name,
            value,
            min: control.min,
            max: control.max,
        });
    }
    Ok((control.id, value as i32))
}

fn parse_int(text: &str) -> Option<i64> {
    let (neg, digits) = match text.strip_prefix('-') {
        Some(rest) => (true, rest),
        None => (false, text.strip_prefix('+').unwrap_or(text)),
    };
    let v = match digits
        .strip_prefix("0x")
        .or_else(|| digits.strip_prefix("0X"))
    {
        Some(hex) => i64::from_str_radix(hex, 16).ok()?,
        None => digits.parse::<i64>().ok()?,
    };
    Some(if neg { -v } else { v })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn int(id: u32, name: &str, min: i32, max: i32) -> ControlInfo {
        ControlInfo {
            id,
            name: name.into(),
            kind: ControlKind::Integer,
            min,
            max,
            step: 1,
            default: min,
            current: Some(min),
            read_only: false,
        }
    }

    /// Controls as a UVC webcam (a Logitech C270 on a 6.x kernel) reports them.
    fn webcam() -> Vec<ControlInfo> {
        vec![
            int(cid::BRIGHTNESS, "Brightness", 0, 255),
            int(cid::CONTRAST, "Contrast", 0, 255),
            ControlInfo {
                kind: ControlKind::Boolean,
                ..int(cid::AUTO_WHITE_BALANCE, "White Balance, Automatic", 0, 1)
            },
            int(cid::GAIN, "Gain", 0, 255),
            ControlInfo {
                kind: ControlKind::Menu(vec![
                    (1, "Manual Mode".into()),
                    (3, "Aperture Priority Mode".into()),
                ]),
                ..int(cid::EXPOSURE_AUTO, "Auto Exposure", 0, 3)
            },
            int(cid::EXPOSURE_ABSOLUTE, "Exposure Time, Absolute", 1, 10000),
            ControlInfo {
                read_only: true,
                ..int(0x009a_0903, "Exposure, Dynamic Framerate", 0, 1)
            },
        ]
    }

    fn set(s: &str) -> ControlSetting {
        s.parse().unwrap()
    }

    #[test]
    fn parses_targets_and_values() {
        assert_eq!(
            set("left:brightness=120"),
            ControlSetting {
                target: Target::Left,
                name: "brightness".into(),
                value: "120".into()
            }
        );
        assert_eq!(set("right: gain = 7").target, Target::Right);
        assert_eq!(set("gain=7").target, Target::Both);
        assert_eq!(set("both:gain=7").to_string(), "both:gain=7");
        for bad in ["middle:gain=1", "left:gain", "left:=3", "left:gain=", "=1"] {
            let err = bad.parse::<ControlSetting>().unwrap_err();
            assert!(matches!(err, ControlError::Syntax { .. }), "{bad}: {err}");
        }
    }

    #[test]
    fn keys_follow_v4l2_ctl() {
        assert_eq!(
            control_key("White Balance, Automatic"),
            "white_balance_automatic"
        );
        assert_eq!(
            control_key("Exposure Time, Absolute"),
            "exposure_time_absolute"
        );
        assert_eq!(control_key("  Gain  "), "gain");
        assert_eq!(control_key("Power Line Frequency"), "power_line_frequency");
    }

    #[test]
    fn resolves_device_keys_and_aliases() {
        let c = webcam();
        assert_eq!(
            resolve("cam", &set("brightness=120"), &c),
            Ok((cid::BRIGHTNESS, 120))
        );
        assert_eq!(
            resolve("cam", &set("Brightness=0x10"), &c),
            Ok((cid::BRIGHTNESS, 16))
        );
        assert_eq!(
            resolve("cam", &set("auto white balance=off"), &c),
            Ok((cid::AUTO_WHITE_BALANCE, 0))
        );
        assert_eq!(
            resolve("cam", &set("white_balance_temperature_auto=on"), &c),
            Ok((cid::AUTO_WHITE_BALANCE, 1))
        );
        assert_eq!(
            resolve("cam", &set("exposure=300"), &c),
            Ok((cid::EXPOSURE_ABSOLUTE, 300))
        );
        assert_eq!(
            resolve("cam", &set("auto_exposure=manual mode"), &c),
            Ok((cid::EXPOSURE_AUTO, 1))
        );
        assert_eq!(
            resolve("cam", &set("exposure_auto=3"), &c),
            Ok((cid::EXPOSURE_AUTO, 3))
        );
    }

    #[test]
    fn exposure_alias_falls_back_to_the_old_control() {
        let c = vec![int(cid::EXPOSURE, "Exposure", 0, 511)];
        assert_eq!(
            resolve("cam", &set("exposure=20"), &c),
            Ok((cid::EXPOSURE, 20))
        );
    }

    #[test]
    fn refuses_bad_values_with_the_numbers() {
        let c = webcam();
        let err = resolve("/dev/video0", &set("brightness=300"), &c).unwrap_err();
        assert_eq!(
            err,
            ControlError::OutOfRange {
                device: "/dev/video0".into(),
                name: "brightness".into(),
                value: 300,
                min: 0,
                max: 255
            }
        );
        assert!(err.to_string().contains("0..=255"), "{err}");
        assert!(matches!(
            resolve("cam", &set("brightness=bright"), &c),
            Err(ControlError::BadValue { .. })
        ));
        assert!(matches!(
            resolve("cam", &set("awb=maybe"), &c),
            Err(ControlError::BadValue { .. })
        ));
        let menu = resolve("cam", &set("auto_exposure=2"), &c).unwrap_err();
        assert!(menu.to_string().contains("1 (Manual Mode)"), "{menu}");
        assert!(matches!(
            resolve("cam", &set("exposure_dynamic_framerate=1"), &c),
            Err(ControlError::NotSettable { .. })
        ));
    }

    #[test]
    fn unknown_controls_list_what_exists() {
        let err = resolve("cam", &set("zoom=2"), &webcam()).unwrap_err();
        let text = err.to_string();
        assert!(text.contains("no control `zoom`"), "{text}");
        assert!(text.contains("white_balance_automatic"), "{text}");
    }

    #[test]
    fn targets_select_sides() {
        use crate::Side;
        assert!(Target::Both.includes(Side::Left) && Target::Both.includes(Side::Right));
        assert!(Target::Left.includes(Side::Left) && !Target::Left.includes(Side::Right));
        assert!(!Target::Right.includes(Side::Left));
    }
}
