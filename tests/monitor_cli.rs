//! The monitor's command line: input it cannot use is refused with one line and exit code 2,
//! before it attaches to anything.

mod common;

use common::refused;

#[test]
fn a_bad_scenario_or_meta_file_is_refused_with_exit_code_2() {
    refused(
        &["monitor", "--scenario", "/nonexistent/mission.toml"],
        &["/nonexistent/mission.toml"],
    );
    let dir = std::env::temp_dir().join(format!("cablearm-monitor-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bad = dir.join("bad.toml");
    std::fs::write(&bad, "[limits]\nmax_angle_deg = \"wide\"\n").unwrap();
    refused(
        &["monitor", "--scenario", bad.to_str().unwrap()],
        &["bad.toml", "line 2"],
    );
    refused(
        &["monitor", "--meta-file", "scenario=/nonexistent/s.toml"],
        &["--meta-file", "/nonexistent/s.toml"],
    );
    std::fs::remove_dir_all(&dir).unwrap();
}
