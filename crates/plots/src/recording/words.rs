//! What the figures of a run say in words: ranges, skipped values, empty panels, topics.

use analysis::decimate::TimeSeries;
use analysis::PlotSink;
use bus::Stream;

/// "N values that are not finite skipped" and "N messages that do not decode skipped", joined.
pub(super) fn skipped_note(values: u64, undecoded: u64) -> String {
    let mut parts = Vec::new();
    if values > 0 {
        parts.push(format!(
            "{values} values skipped (NaN, infinite or beyond ±1e12)"
        ));
    }
    if undecoded > 0 {
        parts.push(format!("{undecoded} messages that do not decode skipped"));
    }
    if parts.is_empty() {
        String::new()
    } else {
        format!(" · {}", parts.join(", "))
    }
}

/// The stream's topic as recorded, or its default name.
pub(super) fn topic(sink: &PlotSink, stream: Stream) -> String {
    sink.stream(stream)
        .topic
        .clone()
        .unwrap_or_else(|| stream.topic().to_string())
}

/// The extremes of a series in words: "min … at …, max … at …".
pub(super) fn range_words(series: &TimeSeries, name: fn(usize) -> String, unit: &str) -> String {
    match series.extremes() {
        Some((lo, hi)) => format!(
            "{} samples, range {:.3}{unit} ({}, {:.3} s) to {:.3}{unit} ({}, {:.3} s)",
            series.samples(),
            lo.value,
            name(lo.channel),
            lo.t_s,
            hi.value,
            name(hi.channel),
            hi.t_s
        ),
        None => empty_note(series.samples(), None),
    }
}

/// How the lines were decimated, after a " · ": nothing without samples.
pub(super) fn decimation_note(series: &TimeSeries) -> String {
    if series.samples() == 0 {
        String::new()
    } else {
        format!(" · lines: min and max of each {:.3} s", series.bucket_s())
    }
}

/// What an empty panel says: no samples (on `topic`), or none of them drawable.
pub(super) fn empty_note(samples: u64, topic: Option<&str>) -> String {
    match (samples, topic) {
        (0, Some(t)) => format!("no samples on {t}"),
        (0, None) => "no samples".to_string(),
        (n, _) => format!("none of {n} samples drawable (NaN, infinite or beyond ±1e12)"),
    }
}
