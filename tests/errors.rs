//! An error with a cause prints as one line: the error and its causes joined by `: `, which is
//! how the message read when the cause was spelt into it.

use std::process::Command;

/// A process given a run id the bus refuses names the id and why, once each, on one line, exit
/// code 1.
#[test]
fn a_refused_run_id_prints_the_error_and_its_cause_on_one_line() {
    let why = bus::runs::parse_run_id("a b").unwrap_err();
    let out = Command::new(env!("CARGO_BIN_EXE_cablearm"))
        .args(["decoupler", "--run", "a b", "--lockstep"])
        .output()
        .expect("cablearm runs");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert_eq!(
        stderr.trim_end(),
        format!("error: invalid run id \"a b\": {why}")
    );
    assert_eq!(stderr.matches("invalid run id").count(), 1, "{stderr}");
}
