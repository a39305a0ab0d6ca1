//! The run in the paper's terms, checked against a direct computation over the samples the
//! fixture wrote (not read back from the file): ranges with their names and times, tracking,
//! clearance, latency percentiles, the decoupler hop, gaps, faults and unknown channels.

mod common;

use analysis::report::Report;
use analysis::{analyze, analyze_bytes};
use common::{write, Spec};

fn report(spec: &Spec) -> (common::Written, Report) {
    let w = write(spec);
    let r = analyze_bytes(&w.bytes).expect("a valid file analyses");
    (w, r)
}

/// (value, index, t_s) of the least and greatest `f(values)` over samples, first in file order
/// and lowest index on a tie.
fn direct<T>(
    samples: &[(u64, T)],
    values: impl Fn(&T) -> Vec<f64>,
) -> ((f64, usize, f64), (f64, usize, f64)) {
    let mut lo = (f64::INFINITY, 0, 0.0);
    let mut hi = (f64::NEG_INFINITY, 0, 0.0);
    for (stamp, s) in samples {
        for (i, v) in values(s).into_iter().enumerate() {
            if v < lo.0 {
                lo = (v, i, *stamp as f64 / 1e9);
            }
            if v > hi.0 {
                hi = (v, i, *stamp as f64 / 1e9);
            }
        }
    }
    (lo, hi)
}

#[test]
fn joint_and_cable_ranges_name_the_extreme_and_its_time() {
    let (w, r) = report(&Spec::default());
    assert!(r.complete && r.warnings.is_empty(), "{:?}", r.warnings);
    let (lo, hi) = direct(&w.targets, |t| t.q.iter().map(|q| q.to_degrees()).collect());
    let jr = r.joint_range_deg.as_ref().unwrap();
    assert_eq!(
        (jr.min.value, jr.min.joint.as_str(), jr.min.t_s),
        (lo.0, format!("Theta{}", lo.1 + 1).as_str(), lo.2)
    );
    assert_eq!(
        (jr.max.value, jr.max.joint.as_str(), jr.max.t_s),
        (hi.0, format!("Theta{}", hi.1 + 1).as_str(), hi.2)
    );
    let (lo, hi) = direct(&w.commands, |c| c.dl.iter().map(|d| d * 1e3).collect());
    let cr = r.cable_range_mm.as_ref().unwrap();
    assert_eq!(
        (cr.min.value, cr.min.cable.as_str(), cr.min.t_s),
        (lo.0, format!("DeltaL{}", lo.1 + 1).as_str(), lo.2)
    );
    assert_eq!(
        (cr.max.value, cr.max.cable.as_str(), cr.max.t_s),
        (hi.0, format!("DeltaL{}", hi.1 + 1).as_str(), hi.2)
    );
    // Not a degenerate case: the extremes are at different joints and times.
    assert_ne!(jr.min.joint, jr.max.joint);
    assert_ne!(cr.min.t_s, cr.max.t_s);
}

#[test]
fn tracking_and_clearance_are_those_of_the_estimates() {
    let (w, r) = report(&Spec::default());
    let t = r.tracking_error_mm.as_ref().unwrap();
    let errors: Vec<f64> = w.estimates.iter().map(|(_, e)| e.tip_error * 1e3).collect();
    let (i_max, max) =
        errors
            .iter()
            .enumerate()
            .fold((0, f64::MIN), |a, (i, &e)| if e > a.1 { (i, e) } else { a });
    assert_eq!(t.max.value, max);
    assert_eq!(t.max.t_s, w.estimates[i_max].0 as f64 / 1e9);
    let rms = (errors.iter().map(|e| e * e).sum::<f64>() / errors.len() as f64).sqrt();
    assert!((t.rms - rms).abs() <= 1e-12 * rms, "{} vs {rms}", t.rms);
    assert_eq!(t.samples, w.estimates.len() as u64);

    let c = r.min_clearance_mm.as_ref().unwrap();
    let (i_min, _) = w
        .estimates
        .iter()
        .enumerate()
        .fold((0, f64::MAX), |a, (i, (_, e))| {
            if e.clearance * 1e3 < a.1 {
                (i, e.clearance * 1e3)
            } else {
                a
            }
        });
    let (stamp, e) = &w.estimates[i_min];
    assert_eq!(c.value, e.clearance * 1e3);
    assert_eq!(c.t_s, *stamp as f64 / 1e9);
    assert_eq!(c.tip_mm, e.tip.map(|x| x * 1e3));
}

#[test]
fn latency_percentiles_match_the_exact_ones_within_the_histogram_resolution() {
    let (w, r) = report(&Spec::default());
    for s in &r.streams {
        let mut exact = w.latency_ns[s.topic.as_str()].clone();
        exact.sort_unstable();
        let l = s.latency_us.as_ref().unwrap();
        assert_eq!(l.samples, exact.len() as u64, "{}", s.topic);
        for (p, got) in [(0.5, l.p50), (0.99, l.p99)] {
            let rank = ((p * exact.len() as f64).ceil() as usize).max(1);
            let want = exact[rank - 1] as f64 / 1e3;
            assert!(
                (got - want).abs() <= want / 256.0 + 1e-3,
                "{} p{p}: {got} µs vs {want} µs",
                s.topic
            );
        }
        assert_eq!(l.max, *exact.last().unwrap() as f64 / 1e3, "{}", s.topic);
        assert_eq!(l.negative, 0);
    }
    // Every command was published 50 µs after its target.
    let hop = r.decoupler_latency_us.as_ref().unwrap();
    assert_eq!((hop.matched, hop.unmatched), (400, 0));
    let l = hop.latency_us.as_ref().unwrap();
    assert_eq!((l.p50, l.p99, l.max), (50.0, 50.0, 50.0));
}

#[test]
fn the_hop_is_matched_whatever_the_order_and_unmatched_commands_are_counted() {
    let spec = Spec {
        commands_first: true,
        skip_targets: vec![10, 11, 300],
        ..Spec::default()
    };
    let (_, r) = report(&spec);
    let hop = r.decoupler_latency_us.as_ref().unwrap();
    assert_eq!((hop.matched, hop.unmatched), (397, 3));
    assert_eq!(hop.latency_us.as_ref().unwrap().max, 50.0);
}

#[test]
fn gaps_come_from_seq_per_publisher_and_from_the_recorders_metadata() {
    let spec = Spec {
        skip_targets: vec![10, 11, 300],
        ..Spec::default()
    };
    let (w, r) = report(&spec);
    let by_topic = |t: &str| r.streams.iter().find(|s| s.topic == t).unwrap();
    let targets = by_topic("/arm/joint_target");
    assert_eq!(targets.messages, 397);
    assert_eq!(targets.gaps.from_seq, 3);
    assert_eq!(targets.gaps.recorder, Some(7));
    assert_eq!(targets.gaps.recorder_received, Some(397));
    // Two publishers on /arm/status, each with its own seq: no gaps.
    let status = by_topic("/arm/status");
    assert_eq!(status.messages, w.statuses.len() as u64);
    assert_eq!((status.gaps.from_seq, status.gaps.out_of_order), (0, 0));
    assert_eq!(r.recording_ended.as_deref(), Some("run_ended"));
    assert_eq!(r.run.as_ref().unwrap()["run_id"], "r-test");
    for s in &r.streams {
        if s.topic != "/arm/joint_target" {
            assert_eq!(s.gaps.from_seq, 0, "{}", s.topic);
        }
    }
}

#[test]
fn faults_are_named_and_counted_per_stream() {
    let (_, r) = report(&Spec::default());
    let by_topic = |t: &str| r.streams.iter().find(|s| s.topic == t).unwrap();
    let drives: Vec<_> = by_topic("/arm/cable_state")
        .faults
        .iter()
        .map(|f| (f.process.clone(), f.fault.as_str(), f.count, f.first_t_s))
        .collect();
    assert_eq!(
        drives,
        [(None, "slack", 3, 0.1), (None, "speed limit", 1, 0.101)]
    );
    let status: Vec<_> = by_topic("/arm/status")
        .faults
        .iter()
        .map(|f| (f.process.as_deref(), f.fault.as_str(), f.count, f.first_t_s))
        .collect();
    assert_eq!(
        status,
        [(Some("decoupler"), "target beyond joint limit", 1, 0.2)]
    );
    for topic in ["/arm/joint_target", "/arm/cable_command"] {
        assert!(by_topic(topic).faults.is_empty());
    }
}

#[test]
fn unknown_channels_are_listed_and_skipped() {
    let spec = Spec {
        unknown_channels: true,
        ..Spec::default()
    };
    let (w, r) = report(&spec);
    let (_, plain) = report(&Spec::default());
    let unknown: Vec<_> = r
        .unknown_channels
        .iter()
        .map(|c| (c.topic.as_str(), c.schema.as_str(), c.messages))
        .collect();
    assert_eq!(
        unknown,
        [
            ("/camera/image", "sensor_msgs/msg/Image", 4),
            ("/debug/raw", "", 4)
        ]
    );
    assert_eq!(r.summary.messages, w.messages);
    assert_eq!(w.unknown_messages, 8);
    assert!(r.summary.channels.iter().filter(|c| c.known).count() == 5);
    // The run's figures are those of the file without the extra channels.
    assert_eq!(r.joint_range_deg, plain.joint_range_deg);
    assert_eq!(r.cable_range_mm, plain.cable_range_mm);
    assert_eq!(r.tracking_error_mm, plain.tracking_error_mm);
    assert!(r.warnings.is_empty(), "{:?}", r.warnings);
}

#[test]
fn undecodable_payloads_are_counted_and_warned_about() {
    let spec = Spec {
        bad_payloads: true,
        ..Spec::default()
    };
    let (_, r) = report(&spec);
    let targets = r
        .streams
        .iter()
        .find(|s| s.schema == "cablearm/msg/JointTarget")
        .unwrap();
    assert_eq!(targets.decode_errors, 4);
    assert_eq!(targets.messages, 404);
    assert!(
        r.warnings
            .iter()
            .any(|w| w.contains("4 messages") && w.contains("not cablearm/msg/JointTarget")),
        "{:?}",
        r.warnings
    );
}

#[test]
fn the_summary_is_that_of_mcap_info() {
    let spec = Spec {
        attachment: true,
        ..Spec::default()
    };
    let (w, r) = report(&spec);
    let s = &r.summary;
    assert_eq!(s.bytes, w.bytes.len() as u64);
    assert_eq!(s.messages, w.messages);
    assert!(s.library.starts_with("mcap-rust/"));
    assert_eq!(s.attachments, 1);
    assert_eq!(s.metadata, ["run", "recording"]);
    assert_eq!(s.mission_start_s, Some(0.0));
    assert_eq!(s.mission_end_s, Some(0.399));
    let summary = mcap::Summary::read(&w.bytes).unwrap().unwrap();
    let stats = summary.stats.unwrap();
    assert_eq!(s.start_ns, Some(stats.message_start_time));
    assert_eq!(s.end_ns, Some(stats.message_end_time));
    let duration = (stats.message_end_time - stats.message_start_time) as f64 / 1e9;
    assert_eq!(s.duration_s, duration);
    assert_eq!(s.chunks.len(), 1);
    assert_eq!(s.chunks[0].compression, "zstd");
    assert_eq!(s.chunks[0].chunks, summary.chunk_indexes.len() as u64);
    for c in &s.channels {
        let want = stats.channel_message_counts[&c.id];
        assert_eq!(c.messages, want, "{}", c.topic);
        assert_eq!(c.rate_hz, Some(want as f64 / duration));
    }
    let text = analysis::text::render(&r, "run.mcap");
    for needle in [
        "/arm/joint_target",
        "cablearm/msg/JointTarget [ros2msg/cdr]",
        "zstd:",
        "in the paper's terms",
        &r.joint_range_deg.as_ref().unwrap().max.joint,
        "DeltaL",
        "decoupler hop",
    ] {
        assert!(text.contains(needle), "{needle:?} missing from\n{text}");
    }
}

#[test]
fn the_json_form_uses_the_documented_names() {
    let (_, r) = report(&Spec::default());
    let v = serde_json::to_value(&r).unwrap();
    for key in [
        "complete",
        "warnings",
        "summary",
        "unknown_channels",
        "joint_range_deg",
        "cable_range_mm",
        "tracking_error_mm",
        "min_clearance_mm",
        "streams",
        "decoupler_latency_us",
    ] {
        assert!(v.get(key).is_some(), "{key}");
    }
    for side in ["min", "max"] {
        let j = &v["joint_range_deg"][side];
        assert!(j["value"].is_f64() && j["t_s"].is_f64());
        assert!(j["joint"].as_str().unwrap().starts_with("Theta"));
        let c = &v["cable_range_mm"][side];
        assert!(c["cable"].as_str().unwrap().starts_with("DeltaL"));
    }
    let back: Report = serde_json::from_value(v).unwrap();
    assert_eq!(back.joint_range_deg, r.joint_range_deg);
}

#[test]
fn a_file_is_read_through_a_reader_in_pieces() {
    // A source that hands out at most 7 bytes a call gives the same report.
    struct Trickle<'a>(&'a [u8]);
    impl std::io::Read for Trickle<'_> {
        fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
            let n = buf.len().min(7).min(self.0.len());
            buf[..n].copy_from_slice(&self.0[..n]);
            self.0 = &self.0[n..];
            Ok(n)
        }
    }
    let w = write(&Spec::default());
    let whole = analyze_bytes(&w.bytes).unwrap();
    let trickled = analyze(Trickle(&w.bytes)).unwrap();
    assert_eq!(whole, trickled);
}
