//! Shared by the property tests.

/// A property test's case count: `full` natively; where `PROPTEST_CASES_PERCENT` is set
/// (`scripts/arm.sh` runs a quarter of the cases under qemu-user, where every case is 10 to
/// 30 times slower), that share of them, at least 8. `PROPTEST_CASES_PERCENT=100 bash
/// scripts/arm.sh` is the full run.
pub fn cases(full: u32) -> u32 {
    match std::env::var("PROPTEST_CASES_PERCENT")
        .ok()
        .and_then(|p| p.parse::<u32>().ok())
    {
        Some(p) => (full.saturating_mul(p) / 100).max(8),
        None => full,
    }
}
