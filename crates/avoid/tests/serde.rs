//! The JSON shape the binary's `--json` prints for the parts this crate owns. Built only with
//! the `serde` feature (`required-features` in Cargo.toml).

mod common;

use avoid::Policy;
use common::*;

#[test]
fn outcome_serializes_with_lowercase_decision_and_region_stats() {
    let mut d = decider(Policy::Seed);
    let out = decide(&mut d, &flags(false, false, true));
    let v = serde_json::to_value(&out).unwrap();
    assert_eq!(v["decision"], "left");
    assert_eq!(v["speeds"]["left"], -5);
    assert_eq!(v["speeds"]["right"], 5);
    let r = &v["regions"][2];
    assert_eq!(r["columns"]["start"], 20);
    assert_eq!(r["columns"]["end"], 30);
    assert_eq!(r["close"], true);
    assert_eq!(r["close_share"], 1.0);
    assert_eq!(r["nearest"], 60.0);
    assert_eq!(v["regions"][0]["close"], false);
    assert_eq!(serde_json::to_value(Policy::Default).unwrap(), "default");
}
