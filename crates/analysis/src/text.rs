//! The human form of a [`Report`]: a summary like `mcap info`, then the run in the paper's
//! terms (ranges with the joint or cable and the time of each extreme, tracking against the
//! plan for the mission and per segment, cable error, clearance, per-stream latency, gaps and
//! faults, the protective stop and what the arm did after it, injected faults), in mm and s.

use std::fmt::Write;

use bus::recording_info::RunInfo;

use crate::read::ChunkStats;
use crate::report::{ChannelSummary, FileSummary, ProtectiveStop, Report};

/// A size in bytes, in the largest binary unit below it.
fn size(bytes: u64) -> String {
    const UNITS: [&str; 5] = ["B", "KiB", "MiB", "GiB", "TiB"];
    let mut v = bytes as f64;
    let mut unit = 0;
    while v >= 1024.0 && unit + 1 < UNITS.len() {
        v /= 1024.0;
        unit += 1;
    }
    if unit == 0 {
        format!("{bytes} B")
    } else {
        format!("{v:.2} {}", UNITS[unit])
    }
}

/// Seconds since the epoch from nanoseconds, exactly.
fn epoch(ns: u64) -> String {
    format!("{}.{:09} s", ns / 1_000_000_000, ns % 1_000_000_000)
}

/// p50, p99 and max with one decimal, or `-` each without a latency.
fn latency_cells(l: Option<&crate::report::Latency>) -> (String, String, String) {
    l.map_or_else(
        || ("-".into(), "-".into(), "-".into()),
        |l| {
            (
                format!("{:.1}", l.p50),
                format!("{:.1}", l.p99),
                format!("{:.1}", l.max),
            )
        },
    )
}

fn opt(v: Option<u64>) -> String {
    v.map_or_else(|| "-".into(), |v| v.to_string())
}

/// Renders `report` of the file called `name` as text, one item a line.
pub fn render(report: &Report, name: &str) -> String {
    let mut o = String::new();
    summary_lines(&mut o, &report.summary, name);
    o.push('\n');
    range_lines(&mut o, report);
    tracking_lines(&mut o, report);
    stream_table(&mut o, report);
    fault_lines(&mut o, report);
    match &report.protective_stop {
        Some(p) => stop_lines(&mut o, p),
        None => o.push_str("  protective stop  none\n"),
    }
    injected_lines(&mut o, report);
    if let Some(ended) = &report.recording_ended {
        let _ = writeln!(o, "  recorder ended   {ended}");
    }
    if !report.complete {
        o.push_str("  (incomplete file: figures cover what was readable)\n");
    }
    o
}

// `write!` to a String cannot fail: the section writers below ignore its result.

/// The summary like `mcap info`: the file, its times, its chunks, channels and records.
fn summary_lines(o: &mut String, s: &FileSummary, name: &str) {
    let _ = writeln!(o, "file:        {name} ({})", size(s.bytes));
    let _ = writeln!(o, "library:     {}", s.library);
    let _ = writeln!(o, "profile:     {}", s.profile);
    let _ = writeln!(o, "messages:    {}", s.messages);
    let _ = write!(o, "duration:    {:.3} s (log time)", s.duration_s);
    if let (Some(a), Some(b)) = (s.mission_start_s, s.mission_end_s) {
        let _ = write!(o, "; mission time {a:.3} s … {b:.3} s");
    }
    o.push('\n');
    if let (Some(a), Some(b)) = (s.start_ns, s.end_ns) {
        let _ = writeln!(o, "start:       {}", epoch(a));
        let _ = writeln!(o, "end:         {}", epoch(b));
    }
    compression_lines(o, &s.chunks);
    channel_lines(o, &s.channels);
    let _ = writeln!(o, "attachments: {}", s.attachments);
    let _ = write!(o, "metadata:    {}", s.metadata_records);
    if !s.metadata.is_empty() {
        let _ = write!(o, " ({})", s.metadata.join(", "));
    }
    o.push('\n');
}

/// The chunks by compression, their sizes and ratio; nothing without chunks.
fn compression_lines(o: &mut String, chunks: &[ChunkStats]) {
    if chunks.is_empty() {
        return;
    }
    let _ = writeln!(o, "compression:");
    for c in chunks {
        let ratio = if c.uncompressed_bytes > 0 {
            100.0 * c.compressed_bytes as f64 / c.uncompressed_bytes as f64
        } else {
            100.0
        };
        let kind = if c.compression.is_empty() {
            "none"
        } else {
            &c.compression
        };
        let _ = writeln!(
            o,
            "    {kind}: {} chunks, {} → {} ({ratio:.1} %)",
            c.chunks,
            size(c.uncompressed_bytes),
            size(c.compressed_bytes)
        );
    }
}

/// One line per channel: id, topic, messages, rate, schema, and whether it was skipped.
fn channel_lines(o: &mut String, channels: &[ChannelSummary]) {
    let _ = writeln!(o, "channels:");
    let width = channels.iter().map(|c| c.topic.len()).max().unwrap_or(0);
    for c in channels {
        let rate = c
            .rate_hz
            .map_or_else(String::new, |r| format!(" ({r:.1} Hz)"));
        let schema = if c.schema.is_empty() {
            "no schema".to_string()
        } else {
            format!(
                "{} [{}/{}]",
                c.schema, c.schema_encoding, c.message_encoding
            )
        };
        let skipped = if c.known {
            ""
        } else {
            "  (not a cablearm stream: skipped)"
        };
        let _ = writeln!(
            o,
            "    ({}) {:<width$} {:>8} msgs{rate} : {schema}{skipped}",
            c.id, c.topic, c.messages
        );
    }
}

/// The heading of the run in the paper's terms, then the joint-angle and cable-change ranges.
fn range_lines(o: &mut String, report: &Report) {
    let run = report
        .run
        .as_ref()
        .and_then(|r| RunInfo::from_metadata(r).run_id)
        .map_or_else(|| "the run".to_string(), |id| format!("run {id}"));
    let _ = writeln!(o, "{run} in the paper's terms");
    match &report.joint_range_deg {
        Some(r) => {
            let _ = writeln!(
                o,
                "  joint angles     [{:.3}°, {:.3}°]: min {:.3}° at {}, {:.3} s; max {:.3}° at \
                 {}, {:.3} s",
                r.min.value,
                r.max.value,
                r.min.value,
                r.min.joint,
                r.min.t_s,
                r.max.value,
                r.max.joint,
                r.max.t_s
            );
        }
        None => o.push_str("  joint angles     no joint targets\n"),
    }
    match &report.cable_range_mm {
        Some(r) => {
            let _ = writeln!(
                o,
                "  cable changes    [{:.4} mm, {:.4} mm]: min {:.4} mm at {}, {:.3} s; max \
                 {:.4} mm at {}, {:.3} s",
                r.min.value,
                r.max.value,
                r.min.value,
                r.min.cable,
                r.min.t_s,
                r.max.value,
                r.max.cable,
                r.max.t_s
            );
        }
        None => o.push_str("  cable changes    no cable commands\n"),
    }
}

/// The tip's tracking error, for the mission and per segment; the cable error; the clearance.
fn tracking_lines(o: &mut String, report: &Report) {
    match &report.tracking_error_mm {
        Some(t) => {
            let unmatched = if t.unmatched > 0 {
                format!("; {} without one", t.unmatched)
            } else {
                String::new()
            };
            let _ = writeln!(
                o,
                "  tip tracking     max {:.4} mm at {:.3} s, RMS {:.4} mm, p99 {:.4} mm ({} \
                 estimates against the target of their mission time{unmatched})",
                t.max.value, t.max.t_s, t.rms, t.p99, t.samples
            );
        }
        None => o.push_str("  tip tracking     no estimate with a target of its mission time\n"),
    }
    let width = report
        .tracking_by_segment
        .iter()
        .map(|s| s.name.chars().count())
        .chain([14])
        .max()
        .unwrap_or(14);
    for s in &report.tracking_by_segment {
        let _ = writeln!(
            o,
            "    {:<width$} max {:.4} mm at {:.3} s, RMS {:.4} mm, p99 {:.4} mm ({} estimates)",
            s.name, s.max.value, s.max.t_s, s.rms, s.p99, s.samples
        );
    }
    if let Some(c) = &report.max_cable_error_mm {
        let _ = writeln!(
            o,
            "  cable error      max {:.4} mm at {:.3} s (a measured cable against its plan)",
            c.value, c.t_s
        );
    }
    if let Some(c) = &report.min_clearance_mm {
        let _ = writeln!(
            o,
            "  least clearance  {:.3} mm at {:.3} s, tip at ({:.1}, {:.1}, {:.1}) mm",
            c.value, c.t_s, c.tip_mm[0], c.tip_mm[1], c.tip_mm[2]
        );
    }
}

/// The per-stream table (samples, gaps, the recorder's gaps, latency) and the decoupler hop's
/// row; nothing without streams.
fn stream_table(o: &mut String, report: &Report) {
    if report.streams.is_empty() && report.decoupler_latency_us.is_none() {
        return;
    }
    let width = report
        .streams
        .iter()
        .map(|s| s.topic.len())
        .chain([13])
        .max()
        .unwrap_or(0);
    let _ = writeln!(
        o,
        "  {:<width$} {:>9} {:>6} {:>9} {:>10} {:>10} {:>10}",
        "stream", "samples", "gaps", "rec.gaps", "p50 µs", "p99 µs", "max µs"
    );
    for st in &report.streams {
        let (p50, p99, max) = latency_cells(st.latency_us.as_ref());
        let _ = writeln!(
            o,
            "  {:<width$} {:>9} {:>6} {:>9} {p50:>10} {p99:>10} {max:>10}",
            st.topic,
            st.messages,
            st.gaps.from_seq,
            opt(st.gaps.recorder)
        );
    }
    if let Some(h) = &report.decoupler_latency_us {
        let (p50, p99, max) = latency_cells(h.latency_us.as_ref());
        let _ = writeln!(
            o,
            "  {:<width$} {:>9} {:>6} {:>9} {p50:>10} {p99:>10} {max:>10}",
            "decoupler hop", h.matched, "-", "-"
        );
        if h.unmatched > 0 {
            let _ = writeln!(o, "    ({} commands without their target)", h.unmatched);
        }
    }
}

/// Every fault by stream and process, with its count and first time; `none` without any.
fn fault_lines(o: &mut String, report: &Report) {
    let faults: Vec<String> = report
        .streams
        .iter()
        .flat_map(|st| {
            st.faults.iter().map(move |f| {
                let who = f
                    .process
                    .as_ref()
                    .map_or_else(|| "drives".to_string(), Clone::clone);
                format!(
                    "{}: {who}: {} ×{} (first at {:.3} s)",
                    st.topic, f.fault, f.count, f.first_t_s
                )
            })
        })
        .collect();
    if faults.is_empty() {
        o.push_str("  faults           none\n");
    } else {
        for (i, f) in faults.iter().enumerate() {
            let label = if i == 0 { "faults" } else { "" };
            let _ = writeln!(o, "  {label:<16} {f}");
        }
    }
}

/// The faults a simulation injected, with the cable and the time of each.
fn injected_lines(o: &mut String, report: &Report) {
    for (i, f) in report.injected_faults.iter().enumerate() {
        let label = if i == 0 { "injected faults" } else { "" };
        let what = f
            .cable
            .as_ref()
            .map_or_else(|| f.kind.clone(), |c| format!("{c} {}", f.kind));
        let truth = if i == 0 { " (simulation truth)" } else { "" };
        let _ = writeln!(o, "  {label:<16} {what} from {:.3} s{truth}", f.t_s);
    }
}

/// The protective stop: when and why, the time to rest, and what the arm did after it.
fn stop_lines(o: &mut String, p: &ProtectiveStop) {
    let _ = writeln!(
        o,
        "  protective stop  at {:.3} s by the {}: {} ({}); {:.3} s recorded after it",
        p.t_s, p.process, p.fault, p.reason, p.recorded_after_s
    );
    let rest = p.rest_s.map_or_else(
        || "no arm held status".to_string(),
        |v| format!("{v:.3} s after it (arm held)"),
    );
    let held = p.held_after_s.map_or_else(
        || "the drives never said held".to_string(),
        |v| format!("the drives held {v:.3} s after it"),
    );
    let _ = writeln!(o, "    at rest        {rest}, {held}");
    match (&p.tip_max_move_mm, &p.tip_end_move_mm) {
        (Some(max), Some(end)) => {
            let _ = writeln!(
                o,
                "    tip            at most {:.4} mm from where it stopped (at {:.3} s), ended \
                 {:.4} mm from it (at {:.3} s)",
                max.value, max.t_s, end.value, end.t_s
            );
        }
        _ => o.push_str("    tip            no estimate after the stop\n"),
    }
    match &p.cable_travel_mm {
        Some(c) => {
            let _ = writeln!(
                o,
                "    cables         travelled at most {:.4} mm ({} at {:.3} s)",
                c.value, c.cable, c.t_s
            );
        }
        None => o.push_str("    cables         no cable state after the stop\n"),
    }
    if let Some(c) = &p.min_clearance_mm {
        let _ = writeln!(
            o,
            "    clearance      least {:.3} mm after the stop (at {:.3} s)",
            c.value, c.t_s
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_stop_without_anything_after_it_says_so() {
        let p = ProtectiveStop {
            t_s: 1.5,
            process: "decoupler".into(),
            fault: "clearance".into(),
            code: bus::fault::CLEARANCE,
            detail: 7,
            value: 0.0048,
            reason: bus::fault::describe(bus::fault::CLEARANCE, 7, 0.0048),
            rest_s: None,
            held_after_s: None,
            recorded_after_s: 0.0,
            tip_at_stop_mm: None,
            tip_max_move_mm: None,
            tip_end_move_mm: None,
            cable_travel_mm: None,
            min_clearance_mm: None,
        };
        let mut o = String::new();
        stop_lines(&mut o, &p);
        assert_eq!(
            o,
            "  protective stop  at 1.500 s by the decoupler: clearance (the measured body is \
             4.800 mm from the tank (link 7)); 0.000 s recorded after it\n    at rest        no \
             arm held status, the drives never said held\n    tip            no estimate after \
             the stop\n    cables         no cable state after the stop\n"
        );
    }

    #[test]
    fn sizes_and_times_read_well() {
        assert_eq!(size(512), "512 B");
        assert_eq!(size(3 * 1024 * 1024 / 2), "1.50 MiB");
        assert_eq!(epoch(1_700_000_000_000_000_001), "1700000000.000000001 s");
    }
}
