//! The run in the paper's terms, checked against a direct computation over the samples the
//! fixture wrote (not read back from the file): ranges with their names and times, tracking,
//! clearance, latency percentiles, the decoupler hop, gaps, faults and unknown channels.

mod common;

use std::collections::HashMap;

use analysis::report::{Report, TimedValue};
use analysis::{analyze, analyze_bytes};
use bus::{JointTarget, Stream};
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

/// The tracking errors straight from the samples: each estimate against the target of its
/// stamp, |tip − tip_target| (mm), with the estimate's time (s) and the target's segment; and
/// the estimates without a target.
fn direct_errors(w: &common::Written) -> (Vec<(f64, f64, u32)>, usize) {
    let targets: HashMap<u64, &JointTarget> =
        w.targets.iter().map(|(_, t)| (t.stamp_ns, t)).collect();
    let mut errors = Vec::new();
    let mut unmatched = 0;
    for (stamp, e) in &w.estimates {
        match targets.get(&e.stamp_ns) {
            Some(t) => {
                let d: f64 = (0..3).map(|i| (e.tip[i] - t.tip_target[i]).powi(2)).sum();
                errors.push((d.sqrt() * 1e3, *stamp as f64 / 1e9, t.segment));
            }
            None => unmatched += 1,
        }
    }
    (errors, unmatched)
}

/// The largest (value, t), the RMS and the exact p99 (rank ⌈0.99 n⌉) of some errors.
fn figures(errors: &[(f64, f64, u32)]) -> ((f64, f64), f64, f64) {
    let max = errors.iter().fold(
        (f64::MIN, 0.0),
        |a, e| if e.0 > a.0 { (e.0, e.1) } else { a },
    );
    let rms = (errors.iter().map(|e| e.0 * e.0).sum::<f64>() / errors.len() as f64).sqrt();
    let mut sorted: Vec<f64> = errors.iter().map(|e| e.0).collect();
    sorted.sort_by(f64::total_cmp);
    let rank = ((0.99 * sorted.len() as f64).ceil() as usize).max(1);
    (max, rms, sorted[rank - 1])
}

/// `got` against the direct figures: max and its time exactly, RMS to rounding, p99 within the
/// histogram's resolution (0.4 %, 1 nm).
fn assert_figures(what: &str, got: (&TimedValue, f64, f64, u64), errors: &[(f64, f64, u32)]) {
    let ((max, t), rms, p99) = figures(errors);
    assert_eq!((got.0.value, got.0.t_s), (max, t), "{what}: max");
    assert!(
        (got.1 - rms).abs() <= 1e-12 * rms,
        "{what}: RMS {} vs {rms}",
        got.1
    );
    assert!(
        (got.2 - p99).abs() <= p99 / 256.0 + 1e-6,
        "{what}: p99 {} vs {p99}",
        got.2
    );
    assert_eq!(got.3, errors.len() as u64, "{what}: samples");
}

#[test]
fn tracking_is_against_the_target_of_the_same_mission_time_whole_and_per_segment() {
    let (w, r) = report(&Spec::default());
    let (errors, unmatched) = direct_errors(&w);
    assert_eq!((errors.len(), unmatched), (400, 0));
    let t = r.tracking_error_mm.as_ref().unwrap();
    assert_figures("mission", (&t.max, t.rms, t.p99, t.samples), &errors);
    assert_eq!(t.unmatched, 0);
    // Not the recorded tip_error, which the fixture makes differ from the tips' distance.
    let recorded = w.estimates.iter().map(|(_, e)| e.tip_error * 1e3);
    assert!(recorded.fold(f64::MIN, f64::max) != t.max.value);

    // Four segments of 100 ticks; the metadata names three of them.
    let names: Vec<&str> = r
        .tracking_by_segment
        .iter()
        .map(|s| s.name.as_str())
        .collect();
    assert_eq!(names, ["first", "second", "third", "segment 3"]);
    for (i, s) in r.tracking_by_segment.iter().enumerate() {
        assert_eq!(s.segment, i as u32);
        let part: Vec<_> = errors
            .iter()
            .copied()
            .filter(|e| e.2 == s.segment)
            .collect();
        assert_eq!(part.len(), 100);
        assert_figures(&s.name, (&s.max, s.rms, s.p99, s.samples), &part);
    }
    // The fixture's error grows with the segment, so each segment's figures are its own.
    let maxima: Vec<f64> = r.tracking_by_segment.iter().map(|s| s.max.value).collect();
    assert!(maxima.windows(2).all(|w| w[0] < w[1]), "{maxima:?}");

    let ce = r.max_cable_error_mm.as_ref().unwrap();
    let (i, e) = w
        .estimates
        .iter()
        .enumerate()
        .fold((0, f64::MIN), |a, (i, (_, e))| {
            if e.cable_error * 1e3 > a.1 {
                (i, e.cable_error * 1e3)
            } else {
                a
            }
        });
    assert_eq!((ce.value, ce.t_s), (e, w.estimates[i].0 as f64 / 1e9));

    let text = analysis::text::render(&r, "run.mcap");
    let line = format!(
        "  tip tracking     max {:.4} mm at {:.3} s, RMS {:.4} mm, p99 {:.4} mm (400 estimates \
         against the target of their mission time)",
        t.max.value, t.max.t_s, t.rms, t.p99
    );
    assert!(text.contains(&line), "{line:?} not in\n{text}");
    let s = &r.tracking_by_segment[3];
    let line = format!(
        "    segment 3      max {:.4} mm at {:.3} s, RMS {:.4} mm, p99 {:.4} mm (100 estimates)",
        s.max.value, s.max.t_s, s.rms, s.p99
    );
    assert!(text.contains(&line), "{line:?} not in\n{text}");
    assert!(text.contains(&format!(
        "  cable error      max {:.4} mm at {:.3} s",
        ce.value, ce.t_s
    )));
}

#[test]
fn late_targets_still_pair_and_missing_ones_leave_their_estimates_unmatched() {
    let spec = Spec {
        targets_late: 7,
        skip_targets: vec![10, 11, 300],
        ..Spec::default()
    };
    let (w, r) = report(&spec);
    // The fixture did write estimates before their targets.
    let first_target = w.targets[0].1.stamp_ns;
    assert_eq!(first_target, 0);
    let (errors, unmatched) = direct_errors(&w);
    assert_eq!((errors.len(), unmatched), (397, 3));
    let t = r.tracking_error_mm.as_ref().unwrap();
    assert_figures("mission", (&t.max, t.rms, t.p99, t.samples), &errors);
    assert_eq!(t.unmatched, 3);
    // The same figures as in file order where each target comes first, but for the three.
    let (_, in_order) = report(&Spec {
        skip_targets: vec![10, 11, 300],
        ..Spec::default()
    });
    assert_eq!(r.tracking_by_segment, in_order.tracking_by_segment);
    assert_eq!(r.tracking_error_mm, in_order.tracking_error_mm);
    let text = analysis::text::render(&r, "run.mcap");
    assert!(
        text.contains("(397 estimates against the target of their mission time; 3 without one)"),
        "{text}"
    );
}

#[test]
fn an_estimate_waits_for_its_target_for_4096_estimates() {
    // Targets 4200 ticks late: each estimate is dropped from the window before its target
    // comes, but for those of the last 4096 estimates, whose targets come after the last tick.
    let spec = Spec {
        ticks: 4500,
        targets_late: 4200,
        metadata: false,
        chunk_size: 1 << 20,
        ..Spec::default()
    };
    let (_, r) = report(&spec);
    let t = r.tracking_error_mm.as_ref().unwrap();
    assert_eq!((t.samples, t.unmatched), (4096, 4500 - 4096));
    // Only segments with pairs are listed; without the run metadata they are numbered.
    let listed: Vec<(u32, &str, u64)> = r
        .tracking_by_segment
        .iter()
        .take(2)
        .map(|s| (s.segment, s.name.as_str(), s.samples))
        .collect();
    assert_eq!(listed, [(4, "segment 4", 96), (5, "segment 5", 100)]);
    assert_eq!(r.tracking_by_segment.len(), 45 - 4);
}

#[test]
fn the_clearance_is_that_of_the_estimates() {
    let (w, r) = report(&Spec::default());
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
    // Every stream the file has samples of (the written run has no recorder reports).
    for s in r.streams.iter().filter(|s| s.messages > 0) {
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
    assert!(r.summary.channels.iter().filter(|c| c.known).count() == Stream::COUNT);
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
        let want = stats
            .channel_message_counts
            .get(&c.id)
            .copied()
            .unwrap_or(0);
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
        "tracking_by_segment",
        "max_cable_error_mm",
        "protective_stop",
        "injected_faults",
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
    let t = &v["tracking_error_mm"];
    for key in ["rms", "p99"] {
        assert!(t[key].is_f64(), "{key}");
    }
    assert!(t["max"]["value"].is_f64() && t["max"]["t_s"].is_f64());
    assert!(t["samples"].is_u64() && t["unmatched"].is_u64());
    let s = &v["tracking_by_segment"][0];
    assert_eq!(s["name"], "first");
    assert_eq!(s["segment"], 0);
    assert!(s["max"]["t_s"].is_f64() && s["rms"].is_f64() && s["p99"].is_f64());
    assert_eq!(s["samples"], 100);
    assert!(v["protective_stop"].is_null());
    assert_eq!(v["injected_faults"][0]["kind"], "stuck");
    assert_eq!(v["injected_faults"][0]["cable"], "DeltaL14");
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

#[test]
fn a_protective_stop_is_reported_with_what_the_arm_did_after_it() {
    let at = 320;
    let (w, r) = report(&Spec {
        stop_at: Some(at),
        ..Spec::default()
    });
    assert!(r.warnings.is_empty(), "{:?}", r.warnings);
    let p = r.protective_stop.as_ref().expect("the stop");
    let stop_ns = at * common::TICK_NS;
    assert_eq!(p.t_s, stop_ns as f64 / 1e9);
    assert_eq!(
        (
            p.process.as_str(),
            p.fault.as_str(),
            p.code,
            p.detail,
            p.value
        ),
        (
            "decoupler",
            "cable stuck",
            bus::fault::CABLE_STUCK,
            14,
            5.2e-5
        )
    );
    assert_eq!(p.reason, "DeltaL14 stuck, 0.052 mm off its plan");
    assert_eq!(p.rest_s, Some(common::REST_S));
    assert_eq!(
        p.held_after_s,
        Some((common::HELD_AFTER * common::TICK_NS) as f64 / 1e9)
    );
    assert_eq!(
        p.recorded_after_s,
        ((399 - at) * common::TICK_NS) as f64 / 1e9
    );

    // Straight from the samples measured at or after the stop (the status was written three
    // ticks after it, so the first of them came before it in the file).
    let t_s = |stamp: u64| stamp as f64 / 1e9;
    let after: Vec<_> = w
        .estimates
        .iter()
        .filter(|(_, e)| e.stamp_ns >= stop_ns)
        .collect();
    let at_stop = after[0].1.tip;
    assert_eq!(p.tip_at_stop_mm, Some(at_stop.map(|x| x * 1e3)));
    let dist = |tip: [f64; 3]| {
        (0..3)
            .map(|i| (tip[i] - at_stop[i]).powi(2))
            .sum::<f64>()
            .sqrt()
            * 1e3
    };
    let (max, when) = after.iter().fold((f64::MIN, 0), |a, (stamp, e)| {
        let d = dist(e.tip);
        if d > a.0 {
            (d, *stamp)
        } else {
            a
        }
    });
    let moved = p.tip_max_move_mm.as_ref().unwrap();
    assert_eq!((moved.value, moved.t_s), (max, t_s(when)));
    let (last_stamp, last) = after.last().unwrap();
    let end = p.tip_end_move_mm.as_ref().unwrap();
    assert_eq!((end.value, end.t_s), (dist(last.tip), t_s(*last_stamp)));
    let least = after.iter().fold((f64::MAX, 0), |a, (stamp, e)| {
        if e.clearance * 1e3 < a.0 {
            (e.clearance * 1e3, *stamp)
        } else {
            a
        }
    });
    let c = p.min_clearance_mm.as_ref().unwrap();
    assert_eq!((c.value, c.t_s), (least.0, t_s(least.1)));

    let states: Vec<_> = w
        .states
        .iter()
        .filter(|(_, s)| s.stamp_ns >= stop_ns)
        .collect();
    let dl0 = states[0].1.dl;
    let mut travel = (f64::MIN, 0, 0);
    for (stamp, s) in &states {
        for (i, (dl, at)) in s.dl.iter().zip(&dl0).enumerate() {
            let d = (dl - at).abs() * 1e3;
            if d > travel.0 {
                travel = (d, i, *stamp);
            }
        }
    }
    let ct = p.cable_travel_mm.as_ref().unwrap();
    assert_eq!(
        (ct.value, ct.cable.as_str(), ct.t_s),
        (
            travel.0,
            format!("DeltaL{}", travel.1 + 1).as_str(),
            t_s(travel.2)
        )
    );
    assert!(
        travel.0 > 0.1,
        "the cables did move after the stop: {travel:?}"
    );

    let text = analysis::text::render(&r, "run.mcap");
    for line in [
        "  protective stop  at 0.320 s by the decoupler: cable stuck (DeltaL14 stuck, 0.052 mm \
             off its plan); 0.079 s recorded after it"
        .to_string(),
        "    at rest        0.008 s after it (arm held), the drives held 0.008 s after it".into(),
        format!(
            "    tip            at most {:.4} mm from where it stopped (at {:.3} s), ended {:.4} mm \
             from it (at {:.3} s)",
            moved.value, moved.t_s, end.value, end.t_s
        ),
        format!(
            "    cables         travelled at most {:.4} mm ({} at {:.3} s)",
            ct.value, ct.cable, ct.t_s
        ),
        format!(
            "    clearance      least {:.3} mm after the stop (at {:.3} s)",
            c.value, c.t_s
        ),
    ] {
        assert!(text.contains(&line), "{line:?} not in\n{text}");
    }

    // Without a stop there is none, and the text says so.
    let (_, plain) = report(&Spec::default());
    assert!(plain.protective_stop.is_none());
    assert!(analysis::text::render(&plain, "run.mcap").contains("  protective stop  none\n"));
}

#[test]
fn injected_faults_are_listed_by_kind_and_cable_from_when_they_appear() {
    let (_, r) = report(&Spec::default());
    let list: Vec<(&str, Option<&str>, f64)> = r
        .injected_faults
        .iter()
        .map(|f| (f.kind.as_str(), f.cable.as_deref(), f.t_s))
        .collect();
    assert_eq!(
        list,
        [
            ("stuck", Some("DeltaL14"), common::STUCK_AT as f64 / 1e3),
            ("slow", Some("DeltaL3"), common::SLOW_AT as f64 / 1e3)
        ]
    );
    let text = analysis::text::render(&r, "run.mcap");
    assert!(
        text.contains(
            "  injected faults  DeltaL14 stuck from 0.250 s (simulation truth)\n                   \
             DeltaL3 slow from 0.300 s\n"
        ),
        "{text}"
    );
}
