//! `cablearm` with no arguments (what `cargo run --release` runs): the mission on the defaults.

use std::process::Command;

#[test]
fn no_arguments_plans_the_mission_and_reports_it() {
    let out = Command::new(env!("CARGO_BIN_EXE_cablearm"))
        .output()
        .expect("the cablearm binary runs");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "exit {:?}: {}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.contains("80001 ticks"), "{stdout}");
    // The clearance it reports is the checked one: at least 5 mm.
    let line = stdout
        .lines()
        .find(|l| l.contains("least body clearance"))
        .expect("a clearance line");
    let mm: f64 = line
        .split_whitespace()
        .nth(3)
        .and_then(|v| v.parse().ok())
        .expect("a number of mm");
    assert!(mm >= 5.0, "{line}");
}
