//! `cablearm analyze` and `cablearm recover` on recordings of real lockstep runs: the ranges,
//! the tracking against the plan at the same mission time (whole and per segment), a
//! protective stop with what the arm did after it and the injected fault behind it equal a
//! direct computation over the recorded samples; a killed writer's file is analysed with a
//! warning and recovered into a valid file, damaged or foreign input is refused on one line,
//! and a channel of an unknown schema is listed and skipped.

mod common;

use bus::{CableCommand, CableState, JointEstimate, JointTarget, Status};
use common::{cablearm, refused};
use serde_json::Value;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

fn temp_dir(tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("cablearm-analyze-{}-{tag}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Records the short mission into `dir/run.mcap`; its path and bytes.
fn record(dir: &Path, tag: &str) -> (PathBuf, Vec<u8>) {
    let path = common::record_short(dir, &format!("analyze-{tag}"));
    let bytes = std::fs::read(&path).unwrap();
    (path, bytes)
}

fn stdout(out: &std::process::Output) -> String {
    String::from_utf8_lossy(&out.stdout).into_owned()
}

fn stderr(out: &std::process::Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// Runs `analyze --json` and parses its one object; the stderr too.
fn analyze_json(path: &Path) -> (Value, String) {
    let out = cablearm(&["analyze", "--json", path.to_str().unwrap()]);
    assert!(out.status.success(), "analyze failed: {}", stderr(&out));
    let v = serde_json::from_slice(&out.stdout).expect("stdout is one JSON object");
    (v, stderr(&out))
}

/// The least and greatest value over every sample of a stream: (value, 1-based index, t_s),
/// the first in file order and the lowest index on a tie.
#[derive(Debug)]
struct Direct {
    min: (f64, usize, f64),
    max: (f64, usize, f64),
}

impl Direct {
    fn new() -> Self {
        Direct {
            min: (f64::INFINITY, 0, 0.0),
            max: (f64::NEG_INFINITY, 0, 0.0),
        }
    }

    fn take(&mut self, values: impl Iterator<Item = f64>, publish_time_ns: u64) {
        let t = publish_time_ns as f64 / 1e9;
        for (i, v) in values.enumerate() {
            if v < self.min.0 {
                self.min = (v, i + 1, t);
            }
            if v > self.max.0 {
                self.max = (v, i + 1, t);
            }
        }
    }
}

/// The joint (°) and cable (mm) ranges computed straight from the decoded samples.
fn direct_ranges(bytes: &[u8]) -> (Direct, Direct) {
    let (mut joints, mut cables) = (Direct::new(), Direct::new());
    for m in mcap::MessageStream::new(bytes).unwrap() {
        let m = m.unwrap();
        match m.channel.topic.as_str() {
            "/arm/joint_target" => {
                let t: JointTarget = bus::decode(&m.data).unwrap();
                joints.take(
                    t.q.iter().map(|q| q * 180.0 / std::f64::consts::PI),
                    m.publish_time,
                );
            }
            "/arm/cable_command" => {
                let c: CableCommand = bus::decode(&m.data).unwrap();
                cables.take(c.dl.iter().map(|d| d * 1000.0), m.publish_time);
            }
            _ => {}
        }
    }
    (joints, cables)
}

fn assert_extreme(v: &Value, key: &str, prefix: &str, want: (f64, usize, f64), what: &str) {
    let value = v["value"].as_f64().unwrap();
    assert!(
        (value - want.0).abs() <= 1e-9 * want.0.abs().max(1.0),
        "{what}: {value} vs {}",
        want.0
    );
    assert_eq!(
        v[key].as_str().unwrap(),
        format!("{prefix}{}", want.1),
        "{what}"
    );
    let t = v["t_s"].as_f64().unwrap();
    assert!((t - want.2).abs() < 1e-9, "{what}: t {t} vs {}", want.2);
}

#[test]
fn the_ranges_are_those_of_the_recorded_samples() {
    let dir = temp_dir("ranges");
    let (path, bytes) = record(&dir, "ranges");
    let (joints, cables) = direct_ranges(&bytes);
    // A real motion: the extremes are not all at the start.
    assert!(
        joints.max.0 - joints.min.0 > 1.0 && cables.max.2 > 0.0,
        "{joints:?} {cables:?}"
    );

    let (v, err) = analyze_json(&path);
    assert!(err.is_empty(), "stderr: {err}");
    assert_eq!(v["complete"], true);
    let j = &v["joint_range_deg"];
    assert_extreme(&j["min"], "joint", "Theta", joints.min, "joint min");
    assert_extreme(&j["max"], "joint", "Theta", joints.max, "joint max");
    let c = &v["cable_range_mm"];
    assert_extreme(&c["min"], "cable", "DeltaL", cables.min, "cable min");
    assert_extreme(&c["max"], "cable", "DeltaL", cables.max, "cable max");
    // Every tick of every stream, no gaps, the recorder's counts agree.
    let streams = v["streams"].as_array().unwrap();
    assert_eq!(streams.len(), bus::Stream::COUNT);
    for s in streams.iter().take(4) {
        assert_eq!(s["messages"], 2001, "{}", s["topic"]);
        assert_eq!(s["gaps"]["from_seq"], 0, "{}", s["topic"]);
        assert_eq!(s["gaps"]["recorder"], 0, "{}", s["topic"]);
        assert_eq!(s["gaps"]["recorder_received"], 2001, "{}", s["topic"]);
    }
    assert_eq!(v["decoupler_latency_us"]["matched"], 2001);
    // The last target is at 2 s; statuses of the stop may come a tick later.
    assert!(v["summary"]["mission_end_s"].as_f64().unwrap() >= 2.0);

    // The text form: the summary first, then the same extremes in the paper's terms.
    let out = cablearm(&["analyze", path.to_str().unwrap()]);
    assert!(
        out.status.success() && out.stderr.is_empty(),
        "{}",
        stderr(&out)
    );
    let text = stdout(&out);
    let summary_at = text.find("channels:").expect("the summary");
    let paper_at = text
        .find("in the paper's terms")
        .expect("the run in the paper's terms");
    assert!(summary_at < paper_at, "{text}");
    for (what, d, unit, name, decimals) in [
        ("min", &joints.min, "°", "Theta", 3),
        ("max", &joints.max, "°", "Theta", 3),
        ("min", &cables.min, " mm", "DeltaL", 4),
        ("max", &cables.max, " mm", "DeltaL", 4),
    ] {
        let want = format!(
            "{what} {:.decimals$}{unit} at {name}{}, {:.3} s",
            d.0, d.1, d.2
        );
        assert!(text.contains(&want), "{want:?} not in\n{text}");
    }
    for topic in [
        "/arm/joint_target",
        "/arm/cable_command",
        "/arm/joint_estimate",
    ] {
        assert!(text.contains(topic), "{topic}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The chunks of a complete file: (start offset, length, messages in it).
fn chunks(bytes: &[u8]) -> Vec<(u64, u64, usize)> {
    let summary = mcap::Summary::read(bytes).unwrap().expect("a summary");
    summary
        .chunk_indexes
        .iter()
        .map(|idx| {
            let n = summary.stream_chunk(bytes, idx).unwrap().count();
            (idx.chunk_start_offset, idx.chunk_length, n)
        })
        .collect()
}

#[test]
fn a_killed_writers_file_is_analysed_with_a_warning_and_recovered() {
    let dir = temp_dir("killed");
    let (_, bytes) = record(&dir, "killed");
    let list = chunks(&bytes);
    assert!(list.len() >= 3, "{} chunks", list.len());
    // What a recorder killed while writing a chunk leaves: the file up to the middle of it.
    let k = list.len() / 2;
    let (start, len, _) = list[k];
    let cut_at = (start + len / 2) as usize;
    let saved: usize = list[..k].iter().map(|c| c.2).sum();
    assert!(saved > 0);
    let cut = dir.join("cut.mcap");
    std::fs::write(&cut, &bytes[..cut_at]).unwrap();

    let (v, err) = analyze_json(&cut);
    assert_eq!(v["complete"], false);
    assert_eq!(v["summary"]["messages"], saved);
    assert_eq!(v["incomplete"]["cut"]["record"], "chunk");
    assert!(v["joint_range_deg"]["max"]["joint"].is_string());
    let lines: Vec<&str> = err.lines().collect();
    assert_eq!(lines.len(), 1, "stderr: {err}");
    assert!(
        lines[0].starts_with(&format!("warning: {}: incomplete: ", cut.display()))
            && lines[0].contains("was its writer killed?"),
        "{err}"
    );
    // The text form says so on stderr too, and still analyses.
    let out = cablearm(&["analyze", cut.to_str().unwrap()]);
    assert!(out.status.success());
    assert_eq!(stderr(&out).lines().count(), 1, "{}", stderr(&out));
    assert!(stdout(&out).contains("in the paper's terms"));

    // Recovery: a file a strict reader accepts, holding every message of the whole chunks.
    let fixed = dir.join("fixed.mcap");
    let out = cablearm(&["recover", cut.to_str().unwrap(), fixed.to_str().unwrap()]);
    assert!(out.status.success(), "recover failed: {}", stderr(&out));
    assert!(out.stderr.is_empty(), "{}", stderr(&out));
    let said = stdout(&out);
    assert!(
        said.starts_with(&format!("recovered {saved} messages ")),
        "{said}"
    );
    assert!(
        said.contains("lost: the input ends inside a chunk record")
            && said.contains(&format!("of its {len} were there")),
        "{said}"
    );
    let out_bytes = std::fs::read(&fixed).unwrap();
    let summary = mcap::Summary::read(&out_bytes)
        .expect("the recovered file has a valid summary")
        .expect("and it is there");
    assert_eq!(summary.stats.unwrap().message_count, saved as u64);
    let original: Vec<_> = mcap::MessageStream::new(&bytes)
        .unwrap()
        .take(saved)
        .map(|m| m.unwrap())
        .collect();
    let recovered: Vec<_> = mcap::MessageStream::new(&out_bytes)
        .unwrap()
        .map(|m| m.expect("every message reads strictly"))
        .collect();
    assert_eq!(recovered.len(), saved);
    for (a, b) in original.iter().zip(&recovered) {
        assert_eq!(
            (
                &a.channel.topic,
                a.sequence,
                a.log_time,
                a.publish_time,
                &a.data
            ),
            (
                &b.channel.topic,
                b.sequence,
                b.log_time,
                b.publish_time,
                &b.data
            )
        );
    }
    // It analyses as complete, without warnings.
    let (v, err) = analyze_json(&fixed);
    assert!(err.is_empty(), "{err}");
    assert_eq!(v["complete"], true);
    assert_eq!(v["summary"]["messages"], saved);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn foreign_truncated_and_corrupt_input_is_refused_on_one_line() {
    let dir = temp_dir("refused");
    let (_, bytes) = record(&dir, "refused");
    let list = chunks(&bytes);
    let text = dir.join("notes.mcap");
    std::fs::write(&text, "these are notes, not a recording\n").unwrap();
    let header = dir.join("header.mcap");
    std::fs::write(&header, &bytes[..20]).unwrap();
    let flipped = dir.join("flipped.mcap");
    let (start, len, _) = list[1];
    let mut b = bytes.clone();
    b[(start + len / 2) as usize] ^= 0x04;
    std::fs::write(&flipped, &b).unwrap();
    let missing = dir.join("missing.mcap");
    let corrupt_at = format!("corrupt at byte {start}: ");
    let cases: [(&Path, &str); 4] = [
        (
            &text,
            "not an MCAP file: it does not start with the MCAP magic",
        ),
        (
            &header,
            "truncated: the file ends after 20 bytes, inside its header record",
        ),
        (&flipped, &corrupt_at),
        (&missing, "cannot read"),
    ];
    let out = dir.join("out.mcap");
    for (input, why) in cases {
        let name = input.to_str().unwrap();
        refused(&["analyze", name], &[name, why]);
        refused(&["analyze", "--json", name], &[name, why]);
        refused(&["recover", name, out.to_str().unwrap()], &[name, why]);
        // Nothing is left where the output would have gone.
        let left: Vec<_> = std::fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .filter(|n| n.contains("out.mcap"))
            .collect();
        assert!(left.is_empty(), "{name}: left {left:?}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_channel_of_an_unknown_schema_is_listed_and_skipped() {
    let dir = temp_dir("unknown");
    let (path, bytes) = record(&dir, "unknown");
    // The same recording with two more channels: an image schema and no schema at all.
    let mixed = dir.join("mixed.mcap");
    {
        let mut w = mcap::WriteOptions::new()
            .create(std::io::BufWriter::new(
                std::fs::File::create(&mixed).unwrap(),
            ))
            .unwrap();
        let image = w
            .add_schema_with_id(100, "sensor_msgs/msg/Image", "ros2msg", b"uint32 height\n")
            .unwrap();
        w.add_channel_with_id(100, image, "/camera/image", "cdr", &BTreeMap::new())
            .unwrap();
        w.add_channel_with_id(
            101,
            0,
            "/debug/raw",
            "application/octet-stream",
            &BTreeMap::new(),
        )
        .unwrap();
        for (i, m) in mcap::MessageStream::new(&bytes).unwrap().enumerate() {
            let m = m.unwrap();
            w.write(&m).unwrap();
            if i % 1000 == 0 {
                for (ch, data) in [(100u16, &[0u8, 1, 0, 0, 7, 0, 0, 0][..]), (101, b"raw")] {
                    let header = mcap::records::MessageHeader {
                        channel_id: ch,
                        sequence: i as u32,
                        log_time: m.log_time,
                        publish_time: m.publish_time,
                    };
                    w.write_to_known_channel(&header, data).unwrap();
                }
            }
        }
        w.finish().unwrap();
    }
    let total = mcap::MessageStream::new(&bytes).unwrap().count();
    let extra = total.div_ceil(1000);
    let (plain, _) = analyze_json(&path);
    let (v, err) = analyze_json(&mixed);
    assert!(err.is_empty(), "{err}");
    let unknown: Vec<(String, String, u64)> = v["unknown_channels"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| {
            (
                c["topic"].as_str().unwrap().to_string(),
                c["schema"].as_str().unwrap().to_string(),
                c["messages"].as_u64().unwrap(),
            )
        })
        .collect();
    assert_eq!(
        unknown,
        [
            (
                "/camera/image".into(),
                "sensor_msgs/msg/Image".into(),
                extra as u64
            ),
            ("/debug/raw".into(), String::new(), extra as u64)
        ]
    );
    assert_eq!(v["summary"]["messages"], total + 2 * extra);
    // Skipped: the run's figures are those of the recording without them.
    for key in [
        "joint_range_deg",
        "cable_range_mm",
        "tracking_error_mm",
        "min_clearance_mm",
    ] {
        assert_eq!(v[key], plain[key], "{key}");
    }
    assert_eq!(v["streams"].as_array().unwrap().len(), bus::Stream::COUNT);
    let out = cablearm(&["analyze", mixed.to_str().unwrap()]);
    let text = stdout(&out);
    let line = text
        .lines()
        .find(|l| l.contains("/camera/image"))
        .expect("the channel is listed");
    assert!(
        line.contains("sensor_msgs/msg/Image") && line.contains("skipped"),
        "{line}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Every sample of a recording, decoded here, each with its publish time (ns), in file order.
#[derive(Default)]
struct Samples {
    targets: Vec<(u64, JointTarget)>,
    states: Vec<(u64, CableState)>,
    estimates: Vec<(u64, JointEstimate)>,
    statuses: Vec<(u64, Status)>,
    segments: Vec<String>,
}

fn samples(bytes: &[u8]) -> Samples {
    let mut out = Samples::default();
    for m in mcap::MessageStream::new(bytes).unwrap() {
        let m = m.unwrap();
        let t = m.publish_time;
        match m.channel.topic.as_str() {
            "/arm/joint_target" => out.targets.push((t, bus::decode(&m.data).unwrap())),
            "/arm/cable_state" => out.states.push((t, bus::decode(&m.data).unwrap())),
            "/arm/joint_estimate" => out.estimates.push((t, bus::decode(&m.data).unwrap())),
            "/arm/status" => out.statuses.push((t, bus::decode(&m.data).unwrap())),
            _ => {}
        }
    }
    let summary = mcap::Summary::read(bytes).unwrap().expect("a summary");
    for idx in &summary.metadata_indexes {
        let meta = mcap::read::metadata(bytes, idx).unwrap();
        if meta.name == "run" {
            out.segments = serde_json::from_str(&meta.metadata["segments"]).unwrap();
        }
    }
    out
}

fn secs(ns: u64) -> f64 {
    ns as f64 / 1e9
}

/// Each estimate against the target of the same stamp: (|tip − tip_target| mm, t_s, segment);
/// and how many estimates have no such target.
fn direct_tracking(s: &Samples) -> (Vec<(f64, f64, u32)>, u64) {
    let targets: BTreeMap<u64, &JointTarget> =
        s.targets.iter().map(|(_, t)| (t.stamp_ns, t)).collect();
    let mut errors = Vec::new();
    let mut unmatched = 0;
    for (t, e) in &s.estimates {
        match targets.get(&e.stamp_ns) {
            Some(p) => {
                let d = (0..3)
                    .map(|i| (e.tip[i] - p.tip_target[i]).powi(2))
                    .sum::<f64>();
                errors.push((d.sqrt() * 1e3, secs(*t), p.segment));
            }
            None => unmatched += 1,
        }
    }
    (errors, unmatched)
}

fn close(a: f64, b: f64, what: &str) {
    assert!(
        (a - b).abs() <= 1e-9 * b.abs().max(1e-3),
        "{what}: {a} vs {b}"
    );
}

/// A tracking figure of the JSON (`max`, `rms`, `p99`, `samples`) against the direct errors.
fn assert_tracking(v: &Value, errors: &[(f64, f64, u32)], what: &str) {
    let max = errors.iter().fold(
        (f64::MIN, 0.0),
        |a, e| if e.0 > a.0 { (e.0, e.1) } else { a },
    );
    close(v["max"]["value"].as_f64().unwrap(), max.0, what);
    close(v["max"]["t_s"].as_f64().unwrap(), max.1, what);
    let rms = (errors.iter().map(|e| e.0 * e.0).sum::<f64>() / errors.len() as f64).sqrt();
    close(v["rms"].as_f64().unwrap(), rms, what);
    let mut sorted: Vec<f64> = errors.iter().map(|e| e.0).collect();
    sorted.sort_by(f64::total_cmp);
    let p99 = sorted[(0.99 * sorted.len() as f64).ceil() as usize - 1];
    let got = v["p99"].as_f64().unwrap();
    assert!(
        (got - p99).abs() <= p99 / 256.0 + 1e-6,
        "{what}: p99 {got} vs {p99}"
    );
    assert_eq!(v["samples"], errors.len() as u64, "{what}");
}

/// The JSON's tracking, whole and per segment, against the direct pairing of the samples.
fn assert_tracking_of(v: &Value, s: &Samples) -> (Vec<(f64, f64, u32)>, u64) {
    let (errors, unmatched) = direct_tracking(s);
    assert!(!errors.is_empty());
    let t = &v["tracking_error_mm"];
    assert_tracking(t, &errors, "mission");
    assert_eq!(t["unmatched"], unmatched);
    let by_segment = v["tracking_by_segment"].as_array().unwrap();
    let present: std::collections::BTreeSet<u32> = errors.iter().map(|e| e.2).collect();
    assert_eq!(by_segment.len(), present.len());
    for (seg, index) in by_segment.iter().zip(present) {
        assert_eq!(seg["segment"], index);
        assert_eq!(seg["name"], s.segments[index as usize].as_str());
        let part: Vec<_> = errors.iter().copied().filter(|e| e.2 == index).collect();
        assert_tracking(seg, &part, &s.segments[index as usize]);
    }
    let cable_error = s.estimates.iter().fold((f64::MIN, 0), |a, (t, e)| {
        if e.cable_error * 1e3 > a.0 {
            (e.cable_error * 1e3, *t)
        } else {
            a
        }
    });
    let ce = &v["max_cable_error_mm"];
    close(ce["value"].as_f64().unwrap(), cable_error.0, "cable error");
    close(
        ce["t_s"].as_f64().unwrap(),
        secs(cable_error.1),
        "cable error t",
    );
    (errors, unmatched)
}

#[test]
fn tracking_is_against_the_plan_at_the_same_mission_time() {
    let dir = temp_dir("tracking");
    let (path, bytes) = record(&dir, "tracking");
    let s = samples(&bytes);
    let (v, _) = analyze_json(&path);
    let (errors, unmatched) = assert_tracking_of(&v, &s);
    assert_eq!((errors.len(), unmatched), (2001, 0));
    // The tip follows its plan to within a fraction of a millimetre.
    let max = v["tracking_error_mm"]["max"]["value"].as_f64().unwrap();
    assert!(max > 0.0 && max < 0.5, "{max} mm");
    assert!(v["protective_stop"].is_null());
    assert_eq!(v["injected_faults"].as_array().unwrap().len(), 0);

    let out = cablearm(&["analyze", path.to_str().unwrap()]);
    let text = stdout(&out);
    let t = &v["tracking_error_mm"];
    let f = |x: &Value| x.as_f64().unwrap();
    for line in [
        format!(
            "  tip tracking     max {:.4} mm at {:.3} s, RMS {:.4} mm, p99 {:.4} mm (2001 \
             estimates against the target of their mission time)\n",
            f(&t["max"]["value"]),
            f(&t["max"]["t_s"]),
            f(&t["rms"]),
            f(&t["p99"])
        ),
        format!(
            "    {:<14} max {:.4} mm",
            s.segments[0],
            f(&t["max"]["value"])
        ),
        format!(
            "  cable error      max {:.4} mm at {:.3} s",
            f(&v["max_cable_error_mm"]["value"]),
            f(&v["max_cable_error_mm"]["t_s"])
        ),
        "  protective stop  none\n".into(),
    ] {
        assert!(text.contains(&line), "{line:?} not in\n{text}");
    }
    assert!(!text.contains("injected faults"), "{text}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_protective_stop_is_reported_with_its_cause_and_what_the_arm_did_after_it() {
    let dir = temp_dir("stop");
    // The short mission, with DeltaL14's axis stuck from 1 s on: the decoupler stops the arm.
    let (path, out) = common::record_lockstep(
        &dir,
        "stop",
        &format!(
            "{}\n[[plant.faults]]\nkind = \"stick\"\ncable = 14\nat_s = 1\n",
            common::SHORT
        ),
    );
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(3), "{err}");
    assert!(
        err.lines()
            .last()
            .is_some_and(|l| l.starts_with("error: protective stop at ")),
        "{err}"
    );
    let bytes = std::fs::read(&path).unwrap();
    let s = samples(&bytes);

    // The stop's status and the `arm held` one, as recorded.
    let stop_state = bus::ProcessState::ProtectiveStop.code();
    let (stop_t, stop) = *s
        .statuses
        .iter()
        .find(|(_, st)| st.state == stop_state && st.fault != bus::fault::ARM_HELD)
        .expect("the recording holds the stop");
    let held = s
        .statuses
        .iter()
        .find(|(_, st)| st.state == stop_state && st.fault == bus::fault::ARM_HELD)
        .expect("and the arm held afterwards")
        .1;

    let (v, _) = analyze_json(&path);
    let p = &v["protective_stop"];
    close(p["t_s"].as_f64().unwrap(), secs(stop_t), "stop t");
    assert!(secs(stop_t) > 1.0, "after the fault was injected");
    assert_eq!(p["process"], "decoupler");
    assert_eq!(p["fault"], bus::fault::name(stop.fault));
    assert_eq!(p["code"], stop.fault);
    assert_eq!(p["detail"], stop.detail);
    assert_eq!(
        p["reason"],
        bus::fault::describe(stop.fault, stop.detail, stop.value)
    );
    close(p["rest_s"].as_f64().unwrap(), held.value, "rest");

    // After the stop: what was measured at or after its mission time.
    let after_e: Vec<_> = s
        .estimates
        .iter()
        .filter(|(_, e)| e.stamp_ns >= stop.stamp_ns)
        .collect();
    let after_s: Vec<_> = s
        .states
        .iter()
        .filter(|(_, c)| c.stamp_ns >= stop.stamp_ns)
        .collect();
    assert!(after_e.len() > 1 && after_s.len() > 1);
    let held_at = after_s
        .iter()
        .find(|(_, c)| c.mode == bus::drive_mode::HELD)
        .expect("the drives report being held")
        .1
        .stamp_ns;
    close(
        p["held_after_s"].as_f64().unwrap(),
        secs(held_at - stop.stamp_ns),
        "held after",
    );
    let last = after_e
        .iter()
        .map(|(_, e)| e.stamp_ns)
        .chain(after_s.iter().map(|(_, c)| c.stamp_ns))
        .max()
        .unwrap();
    close(
        p["recorded_after_s"].as_f64().unwrap(),
        secs(last - stop.stamp_ns),
        "recorded after",
    );
    let at_stop = after_e[0].1.tip;
    let got: Vec<f64> = p["tip_at_stop_mm"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    for (g, w) in got.iter().zip(at_stop) {
        close(*g, w * 1e3, "tip at the stop");
    }
    let dist = |tip: [f64; 3]| {
        (0..3)
            .map(|i| (tip[i] - at_stop[i]).powi(2))
            .sum::<f64>()
            .sqrt()
            * 1e3
    };
    let moved = after_e.iter().fold((f64::MIN, 0), |a, (t, e)| {
        let d = dist(e.tip);
        if d > a.0 {
            (d, *t)
        } else {
            a
        }
    });
    close(
        p["tip_max_move_mm"]["value"].as_f64().unwrap(),
        moved.0,
        "tip moved",
    );
    close(
        p["tip_max_move_mm"]["t_s"].as_f64().unwrap(),
        secs(moved.1),
        "tip moved t",
    );
    let (end_t, end) = after_e.last().unwrap();
    close(
        p["tip_end_move_mm"]["value"].as_f64().unwrap(),
        dist(end.tip),
        "tip end",
    );
    close(
        p["tip_end_move_mm"]["t_s"].as_f64().unwrap(),
        secs(*end_t),
        "tip end t",
    );
    let dl0 = after_s[0].1.dl;
    let mut travel = (f64::MIN, 0, 0);
    for (t, c) in &after_s {
        for (i, (dl, at)) in c.dl.iter().zip(&dl0).enumerate() {
            let d = (dl - at).abs() * 1e3;
            if d > travel.0 {
                travel = (d, i + 1, *t);
            }
        }
    }
    let ct = &p["cable_travel_mm"];
    close(ct["value"].as_f64().unwrap(), travel.0, "cable travel");
    assert_eq!(ct["cable"], format!("DeltaL{}", travel.1));
    close(
        ct["t_s"].as_f64().unwrap(),
        secs(travel.2),
        "cable travel t",
    );
    let least = after_e.iter().fold((f64::MAX, 0), |a, (t, e)| {
        if e.clearance * 1e3 < a.0 {
            (e.clearance * 1e3, *t)
        } else {
            a
        }
    });
    close(
        p["min_clearance_mm"]["value"].as_f64().unwrap(),
        least.0,
        "clearance after",
    );
    close(
        p["min_clearance_mm"]["t_s"].as_f64().unwrap(),
        secs(least.1),
        "clearance after t",
    );

    // The injected fault behind it, from the drives' simulation truth.
    let (stuck_t, _) = s
        .states
        .iter()
        .find(|(_, c)| c.injected & bus::injected::STUCK != 0 && c.injected_cables & 1 << 13 != 0)
        .expect("the stuck axis is marked");
    let injected = v["injected_faults"].as_array().unwrap();
    assert_eq!(injected.len(), 1, "{injected:?}");
    assert_eq!(injected[0]["kind"], "stuck");
    assert_eq!(injected[0]["cable"], "DeltaL14");
    close(
        injected[0]["t_s"].as_f64().unwrap(),
        secs(*stuck_t),
        "stuck from",
    );
    assert!(secs(*stuck_t) >= 1.0 && *stuck_t <= stop_t);

    // The tracking still pairs what it can: the estimates after the plan ended have no target.
    let (_, unmatched) = assert_tracking_of(&v, &s);
    assert!(unmatched > 0);

    let out = cablearm(&["analyze", path.to_str().unwrap()]);
    assert!(out.status.success(), "{}", stderr(&out));
    let text = stdout(&out);
    let f = |x: &Value| x.as_f64().unwrap();
    for line in [
        format!(
            "  protective stop  at {:.3} s by the decoupler: {} ({}); {:.3} s recorded after it\n",
            secs(stop_t),
            bus::fault::name(stop.fault),
            bus::fault::describe(stop.fault, stop.detail, stop.value),
            f(&p["recorded_after_s"])
        ),
        format!(
            "    at rest        {:.3} s after it (arm held), the drives held {:.3} s after it\n",
            held.value,
            f(&p["held_after_s"])
        ),
        format!(
            "    tip            at most {:.4} mm from where it stopped (at {:.3} s), ended {:.4} \
             mm from it (at {:.3} s)\n",
            moved.0,
            secs(moved.1),
            dist(end.tip),
            secs(*end_t)
        ),
        format!(
            "    cables         travelled at most {:.4} mm (DeltaL{} at {:.3} s)\n",
            travel.0,
            travel.1,
            secs(travel.2)
        ),
        format!(
            "    clearance      least {:.3} mm after the stop (at {:.3} s)\n",
            least.0,
            secs(least.1)
        ),
        format!(
            "  injected faults  DeltaL14 stuck from {:.3} s (simulation truth)\n",
            secs(*stuck_t)
        ),
    ] {
        assert!(text.contains(&line), "{line:?} not in\n{text}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
