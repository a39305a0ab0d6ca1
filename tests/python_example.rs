//! The README's Python example (`examples/python/read_run.py`, the standard `mcap` and
//! `mcap-ros2-support` packages) reads a recorded run to the same values as a direct decoding
//! of the same file here. Skipped, with a note, where Python or those packages are missing.

mod common;

use bus::{JointEstimate, JointTarget, Stream};
use common::SHORT;
use std::process::Command;

fn python_with_mcap() -> bool {
    Command::new("python3")
        .args(["-c", "import mcap.reader, mcap_ros2.decoder"])
        .output()
        .is_ok_and(|o| o.status.success())
}

#[test]
fn the_python_example_reads_a_run_as_cablearm_does() {
    if !python_with_mcap() {
        eprintln!("skipped: python3 with mcap and mcap-ros2-support is not installed");
        return;
    }
    let dir = std::env::temp_dir().join(format!("cablearm-python-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let scenario = dir.join("short.toml");
    std::fs::write(&scenario, SHORT).unwrap();
    let record = dir.join("run.mcap");
    let out = Command::new(env!("CARGO_BIN_EXE_cablearm"))
        .args(["launch", "--lockstep", "--scenario"])
        .arg(&scenario)
        .arg("--record")
        .arg(&record)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );

    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/examples/python/read_run.py");
    let py = Command::new("python3")
        .arg(script)
        .arg(&record)
        .output()
        .unwrap();
    assert!(
        py.status.success(),
        "{}",
        String::from_utf8_lossy(&py.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&py.stdout).unwrap();

    // The same, decoded here: extremes in file order, the first of equals kept.
    let bytes = std::fs::read(&record).unwrap();
    let (mut low, mut high) = ((f64::INFINITY, 0, 0.0), (f64::NEG_INFINITY, 0, 0.0));
    let mut worst = (f64::NEG_INFINITY, 0.0);
    let (mut targets, mut estimates) = (0, 0);
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        let t = m.publish_time as f64 * 1e-9;
        if m.channel.topic == Stream::JointTarget.topic() {
            targets += 1;
            let s: JointTarget = bus::decode(&m.data).unwrap();
            for (i, q) in s.q.iter().enumerate() {
                let deg = q.to_degrees();
                if deg < low.0 {
                    low = (deg, i + 1, t);
                }
                if deg > high.0 {
                    high = (deg, i + 1, t);
                }
            }
        } else if m.channel.topic == Stream::JointEstimate.topic() {
            estimates += 1;
            let s: JointEstimate = bus::decode(&m.data).unwrap();
            if s.tip_error * 1e3 > worst.0 {
                worst = (s.tip_error * 1e3, t);
            }
        }
    }
    assert_eq!(v["messages"]["/arm/joint_target"], targets);
    assert_eq!(v["messages"]["/arm/joint_estimate"], estimates);
    assert!(
        targets == 2001 && estimates == 2001,
        "{targets} {estimates}"
    );
    for (key, (deg, joint, t)) in [("min", low), ("max", high)] {
        let e = &v["joint_range_deg"][key];
        assert!(
            (e["value"].as_f64().unwrap() - deg).abs() < 1e-9,
            "{key}: {e}"
        );
        assert_eq!(e["joint"], format!("Theta{joint}"), "{key}");
        assert!((e["t_s"].as_f64().unwrap() - t).abs() < 1e-9, "{key}: {e}");
    }
    let e = &v["tip_error_max_mm"];
    assert!((e["value"].as_f64().unwrap() - worst.0).abs() < 1e-9, "{e}");
    assert!((e["t_s"].as_f64().unwrap() - worst.1).abs() < 1e-9, "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}
