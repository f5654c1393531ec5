//! The memory budget: every plan's memory is computed from its parameters before anything
//! is allocated, and a plan over `--max-memory` is refused (exit 2) with the size it asked for
//! and what to change, instead of an abort in the allocator.

use anyhow::{Result, bail};

/// `--max-memory`, shared by every command that reads images or matches.
#[derive(Debug, Clone, Default, clap::Args)]
pub struct BudgetArgs {
    /// Refuse a plan (images, matcher, simulation) needing more memory than this, e.g. 4G or
    /// 512M [default: half of this machine's RAM].
    #[arg(long, value_name = "SIZE", value_parser = parse_size)]
    pub max_memory: Option<u64>,
}

impl BudgetArgs {
    /// The budget in force.
    pub fn budget(&self) -> Budget {
        Budget(self.max_memory.unwrap_or_else(default_budget))
    }
}

/// A number of bytes that plans must stay within.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Budget(pub u64);

impl Budget {
    /// The budget in bytes.
    pub fn bytes(self) -> u64 {
        self.0
    }

    /// Refuses `needed` bytes for `what` (e.g. "matching 640x480 with dense SAD, 64
    /// disparities") when over the budget, naming the largest part and the flags to change.
    pub fn check(self, what: &str, needed: u64, largest: (&str, u64), hint: &str) -> Result<()> {
        if needed <= self.0 {
            return Ok(());
        }
        bail!(
            "{what} needs {} (largest part: {} {}), over the memory budget of {} (--max-memory); {hint}",
            human(needed),
            largest.0,
            human(largest.1),
            human(self.0),
        )
    }
}

/// Half of the machine's RAM (`MemTotal` in /proc/meminfo), or 2 GiB where that cannot be
/// read.
fn default_budget() -> u64 {
    std::fs::read_to_string("/proc/meminfo")
        .ok()
        .and_then(|m| {
            let line = m.lines().find(|l| l.starts_with("MemTotal:"))?;
            let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
            Some(kib.saturating_mul(1024) / 2)
        })
        .unwrap_or(2 << 30)
}

/// `4G`, `512M`, `1.5GiB`, `100000` (bytes): binary units, case-insensitive.
pub fn parse_size(s: &str) -> Result<u64, String> {
    let t = s.trim().to_ascii_lowercase();
    let split = t
        .find(|c: char| !(c.is_ascii_digit() || c == '.'))
        .unwrap_or(t.len());
    let (num, unit) = t.split_at(split);
    let scale: u64 = match unit.trim() {
        "" | "b" => 1,
        "k" | "kb" | "kib" => 1 << 10,
        "m" | "mb" | "mib" => 1 << 20,
        "g" | "gb" | "gib" => 1 << 30,
        "t" | "tb" | "tib" => 1 << 40,
        _ => return Err("expected a size such as 4G, 512M or 1048576".into()),
    };
    match num.parse::<f64>() {
        Ok(v) if v.is_finite() && v >= 1.0 && v * (scale as f64) < u64::MAX as f64 => {
            Ok((v * scale as f64) as u64)
        }
        _ => Err("expected a size such as 4G, 512M or 1048576, at least 1 byte".into()),
    }
}

/// Bytes for people: `32.8 GiB`, `512.0 MiB`, `900 bytes`.
pub fn human(bytes: u64) -> String {
    const UNITS: [&str; 4] = ["KiB", "MiB", "GiB", "TiB"];
    if bytes < 1024 {
        return format!("{bytes} bytes");
    }
    let mut v = bytes as f64 / 1024.0;
    let mut unit = 0;
    while v >= 1024.0 && unit < UNITS.len() - 1 {
        v /= 1024.0;
        unit += 1;
    }
    format!("{v:.1} {}", UNITS[unit])
}

/// Checks the matcher (and the decoded pair it reads) for a `width x height` image against
/// the budget.
pub fn check_matching(
    budget: Budget,
    params: &stereo::MatchParams,
    width: usize,
    height: usize,
    threads: usize,
    extra: u64,
) -> Result<()> {
    let e = stereo::Matcher::memory_estimate(params, width, height, threads);
    let images = (width as u64)
        .saturating_mul(height as u64)
        .saturating_mul(2);
    let hint = match params.mode {
        stereo::Mode::Sgm => "lower --max-disp, scale the images down or use --mode dense",
        _ => "lower --max-disp or scale the images down",
    };
    budget.check(
        &format!(
            "matching {width}x{height} with {}, {} disparities",
            crate::method::describe(params),
            params.range.count()
        ),
        e.total().saturating_add(images).saturating_add(extra),
        e.largest(),
        hint,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_parse_in_binary_units() {
        assert_eq!(parse_size("4G"), Ok(4 << 30));
        assert_eq!(parse_size("512m"), Ok(512 << 20));
        assert_eq!(parse_size("1.5GiB"), Ok(3 << 29));
        assert_eq!(parse_size("1048576"), Ok(1 << 20));
        for bad in [
            "",
            "G",
            "-1G",
            "0",
            "1e400",
            "4 parsecs",
            "nan",
            "99999999999T",
        ] {
            assert!(parse_size(bad).is_err(), "{bad}");
        }
        assert_eq!(human(32 * (1 << 30) + (1 << 29)), "32.5 GiB");
        assert_eq!(human(900), "900 bytes");
    }

    #[test]
    fn a_plan_over_the_budget_names_its_size_and_the_flag() {
        let b = Budget(1 << 30);
        assert!(b.check("x", 1 << 30, ("p", 1), "h").is_ok());
        let e = b
            .check("matching", (2 << 30) + 1, ("volume", 2 << 30), "lower it")
            .unwrap_err()
            .to_string();
        assert!(e.contains("needs 2.0 GiB"), "{e}");
        assert!(e.contains("--max-memory") && e.contains("lower it"), "{e}");
    }
}
