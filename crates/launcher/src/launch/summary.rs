//! The last phase: the recorder's summary printed in millimetres and microseconds.

use super::Error;
use std::path::Path;
use std::time::Duration;

/// Prints the recorder's summary (at `path`) on stdout, with the run's `wall` time; returns it.
pub(super) fn print(path: &Path, wall: Duration) -> Result<serde_json::Value, Error> {
    let text = std::fs::read_to_string(path).map_err(|source| Error::NoSummary {
        path: path.to_path_buf(),
        source,
    })?;
    let s: serde_json::Value = serde_json::from_str(&text)?;
    println!(
        "cablearm: run {} done in {:.1} s",
        s["run"].as_str().unwrap_or("?"),
        wall.as_secs_f64()
    );
    println!(
        "  {:<22} {:>8} {:>6} {:>10} {:>10} {:>10}",
        "stream", "samples", "gaps", "p50 µs", "p99 µs", "max µs"
    );
    if let Some(streams) = s["streams"].as_object() {
        for (topic, v) in streams {
            // A stream with no delivery to time (only history samples, sent before the
            // recorder attached) has no latency: a dash, not a number.
            let us = |k: &str| {
                v["latency_us"][k]
                    .as_f64()
                    .map_or_else(|| "-".to_string(), |x| format!("{x:.1}"))
            };
            println!(
                "  {:<22} {:>8} {:>6} {:>10} {:>10} {:>10}",
                topic,
                v["received"].as_u64().unwrap_or(0),
                v["gaps"].as_u64().unwrap_or(0),
                us("p50"),
                us("p99"),
                us("max")
            );
        }
    }
    if let Some(e) = s["tip_error_max_m"].as_f64() {
        println!(
            "  tip tracking, reconstructed from the measured cables, against the plan: max {:.4} mm, RMS {:.4} mm",
            e * 1e3,
            s["tip_error_rms_m"].as_f64().unwrap_or(f64::NAN) * 1e3
        );
    }
    if let Some(c) = s["clearance_min_m"].as_f64() {
        println!("  least body clearance (reconstructed) {:.3} mm", c * 1e3);
    }
    let behind = &s["behind"];
    if let (Some(n), Some(secs)) = (behind["raises"].as_u64(), behind["raised_s"].as_f64()) {
        let p = behind["priority"].as_i64().unwrap_or(0);
        match n {
            0 => println!("  recorder: in time throughout, at the normal priority"),
            _ => {
                println!("  recorder: late {n} times, under SCHED_FIFO {p} for {secs:.1} s in all")
            }
        }
    }
    println!("  faults: {}", s["faults"]);
    let stop = &s["protective_stop"];
    if let (Some(t), Some(reason)) = (stop["t_s"].as_f64(), stop["reason"].as_str()) {
        let rest = stop["to_rest_s"].as_f64().map_or_else(String::new, |r| {
            format!("; at rest {:.0} ms later", r * 1e3)
        });
        println!("  protective stop at {t:.3} s: {reason}{rest}");
    }
    if let Some(m) = s["mcap"].as_str() {
        println!("  recording: {m}");
    }
    Ok(s)
}

/// The protective stop of a summary in one line: when and why.
pub(super) fn stop_line(summary: &serde_json::Value) -> String {
    let stop = &summary["protective_stop"];
    match (stop["t_s"].as_f64(), stop["reason"].as_str()) {
        (Some(t), Some(reason)) => format!("protective stop at {t:.3} s: {reason}"),
        _ => "protective stop (the recording holds no reason)".into(),
    }
}
