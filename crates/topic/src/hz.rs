//! `cablearm topic hz STREAM`: once a second, a stream's rate, the jitter of its period, the
//! samples lost and how late they reached this reader, over a window of the latest samples, as
//! `ros2 topic hz` prints them.
//!
//! The periods are taken between the publish times of consecutive samples as they arrive, so
//! rate and jitter are the publisher's timing, not this reader's wake-ups; the latency (receipt
//! less publish time, both on this host's wall clock) is where this reader's own delay shows.
//! Samples published before it attached (the one a late reader is handed on connecting) count
//! for the periods but not for the latency.

use std::collections::VecDeque;
use std::ops::ControlFlow;

use bus::Stream;
use serde::Serialize;

use crate::attach::{ending, observe, Attach, Event};
use crate::{out_line, parse_stream, TopicError};

/// The `topic hz` command line.
#[derive(Debug, Clone, clap::Args)]
pub struct HzArgs {
    /// The stream: its topic (`/arm/cable_state`) or short name (`cable_state`).
    #[arg(value_name = "STREAM")]
    pub stream: String,
    /// The run, waiting for it, and for how long.
    #[command(flatten)]
    pub attach: Attach,
    /// How many of the latest samples each report covers.
    #[arg(long, value_name = "N", default_value_t = 1000,
          value_parser = clap::value_parser!(u64).range(2..=1_000_000))]
    pub window: u64,
    /// Print one JSON object per report instead of text.
    #[arg(long)]
    pub json: bool,
}

/// Smallest, largest, mean and standard deviation (population) of a set of values.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Spread {
    /// Smallest.
    pub min: f64,
    /// Largest.
    pub max: f64,
    /// Mean.
    pub mean: f64,
    /// Standard deviation, over the values themselves (not a sample's estimate).
    pub std_dev: f64,
}

impl Spread {
    fn of(values: &[f64]) -> Option<Spread> {
        if values.is_empty() {
            return None;
        }
        let n = values.len() as f64;
        let mean = values.iter().sum::<f64>() / n;
        let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n;
        Some(Spread {
            min: values.iter().copied().fold(f64::INFINITY, f64::min),
            max: values.iter().copied().fold(f64::NEG_INFINITY, f64::max),
            mean,
            std_dev: var.sqrt(),
        })
    }
}

/// Latency percentiles (µs), nearest rank.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Percentiles {
    /// Median (µs).
    pub p50: f64,
    /// 99th percentile (µs).
    pub p99: f64,
    /// Largest (µs).
    pub max: f64,
}

impl Percentiles {
    fn of(mut values: Vec<f64>) -> Option<Percentiles> {
        if values.is_empty() {
            return None;
        }
        values.sort_by(f64::total_cmp);
        let rank =
            |p: f64| values[((p * values.len() as f64).ceil() as usize).clamp(1, values.len()) - 1];
        Some(Percentiles {
            p50: rank(0.5),
            p99: rank(0.99),
            max: values[values.len() - 1],
        })
    }
}

/// One report of `topic hz` (its JSON line).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct HzReport {
    /// Always `"hz"`.
    pub kind: &'static str,
    /// The stream's topic.
    pub topic: &'static str,
    /// Seconds since attaching.
    pub elapsed_s: f64,
    /// Samples received since attaching.
    pub received: u64,
    /// Samples lost since attaching (gaps in `seq`).
    pub gaps: u64,
    /// Samples the report covers (the latest, up to `--window`).
    pub window: usize,
    /// The `seq` of the window's first and last sample (`null` when it is empty).
    pub seqs: Option<[u64; 2]>,
    /// Samples received since the report before.
    pub new: u64,
    /// Samples per second over the window, from its publish times (`null` below two samples).
    pub rate_hz: Option<f64>,
    /// The periods between consecutive samples' publish times in the window (ms).
    pub period_ms: Option<Spread>,
    /// Receipt less publish time over the window's samples published after attaching (µs).
    pub latency_us: Option<Percentiles>,
}

/// The latest samples: `seq`, publish time (ns) and, for those published after attaching,
/// latency (ns).
#[derive(Debug, Clone)]
pub struct Window {
    cap: usize,
    samples: VecDeque<(u64, i64, Option<i64>)>,
}

impl Window {
    /// A window of the latest `cap` samples (at least 2).
    pub fn new(cap: usize) -> Window {
        let cap = cap.max(2);
        Window {
            cap,
            samples: VecDeque::with_capacity(cap),
        }
    }

    /// Sample `seq`, published at `publish_ns` and, if it was published after attaching,
    /// taken `latency_ns` later.
    pub fn push(&mut self, seq: u64, publish_ns: i64, latency_ns: Option<i64>) {
        if self.samples.len() == self.cap {
            self.samples.pop_front();
        }
        self.samples.push_back((seq, publish_ns, latency_ns));
    }

    /// The `seq` of its first and last sample.
    pub fn seqs(&self) -> Option<[u64; 2]> {
        Some([self.samples.front()?.0, self.samples.back()?.0])
    }

    /// How many samples it holds.
    pub fn len(&self) -> usize {
        self.samples.len()
    }

    /// Whether it holds none.
    pub fn is_empty(&self) -> bool {
        self.samples.is_empty()
    }

    /// Rate (Hz), periods (ms) and latency (µs) over the window.
    pub fn figures(&self) -> (Option<f64>, Option<Spread>, Option<Percentiles>) {
        let times: Vec<i64> = self.samples.iter().map(|s| s.1).collect();
        let periods: Vec<f64> = times
            .windows(2)
            .map(|w| (w[1] - w[0]) as f64 * 1e-6)
            .collect();
        let span_s = match (times.first(), times.last()) {
            (Some(a), Some(b)) if b > a => Some((b - a) as f64 * 1e-9),
            _ => None,
        };
        let rate = span_s.map(|s| periods.len() as f64 / s);
        let latency = self
            .samples
            .iter()
            .filter_map(|s| s.2)
            .map(|ns| ns as f64 * 1e-3)
            .collect();
        (rate, Spread::of(&periods), Percentiles::of(latency))
    }
}

/// The report as text, as `ros2 topic hz` prints it, with the gaps and the latency.
pub fn text(r: &HzReport) -> String {
    let Some(rate) = r.rate_hz.filter(|_| r.new > 0) else {
        return format!(
            "{}: no new samples (received {}, lost {})",
            r.topic, r.received, r.gaps
        );
    };
    let mut s = format!("{}: average rate {rate:.3} Hz\n", r.topic);
    if let Some(p) = r.period_ms {
        s.push_str(&format!(
            "\tmin {:.3} ms  max {:.3} ms  std dev {:.4} ms  window {}\n",
            p.min, p.max, p.std_dev, r.window
        ));
    }
    match r.latency_us {
        Some(l) => s.push_str(&format!(
            "\tlatency p50 {:.1} µs  p99 {:.1} µs  max {:.1} µs",
            l.p50, l.p99, l.max
        )),
        None => s.push_str("\tlatency: none published since attaching"),
    }
    s.push_str(&format!("  lost {} (received {})", r.gaps, r.received));
    s
}

/// Runs `topic hz` until its end (see the crate docs); the ending on standard error.
pub fn run(args: &HzArgs) -> Result<(), TopicError> {
    let stream: Stream = parse_stream(&args.stream)?;
    let mut window = Window::new(args.window as usize);
    let stdout = std::io::stdout();
    let mut out = stdout.lock();
    let mut attached_ns = 0i64;
    let start = std::time::Instant::now();
    let mut reported = 0u64;
    let observed = observe(&args.attach, stream, "topic-hz", |event| match event {
        Event::Attached(run, at) => {
            eprintln!("topic hz {stream}: attached to run {run}");
            attached_ns = at.as_nanos();
            Ok(ControlFlow::Continue(()))
        }
        Event::Sample(sample, at) => {
            let published = sample.publish_time().as_nanos();
            let latency = (published >= attached_ns).then(|| at.as_nanos() - published);
            window.push(sample.seq(), published, latency);
            Ok(ControlFlow::Continue(()))
        }
        Event::Second { received, gaps } => {
            let (rate_hz, period_ms, latency_us) = window.figures();
            let report = HzReport {
                kind: "hz",
                topic: stream.topic(),
                elapsed_s: start.elapsed().as_secs_f64(),
                received,
                gaps,
                window: window.len(),
                seqs: window.seqs(),
                new: received - reported,
                rate_hz,
                period_ms,
                latency_us,
            };
            reported = received;
            let line = match args.json {
                true => serde_json::to_string(&report).expect("a report serialises"),
                false => text(&report),
            };
            Ok(match out_line(&mut out, &line)? {
                true => ControlFlow::Continue(()),
                false => ControlFlow::Break(()),
            })
        }
    })?;
    eprintln!("{}", ending("hz", stream, &observed));
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_window_keeps_the_latest_and_measures_their_periods() {
        let mut w = Window::new(4);
        assert_eq!(w.figures(), (None, None, None));
        // Periods of 1.0, 1.2, 0.8 and 1.0 ms; the first sample falls out of the window.
        for (seq, t) in [
            (0, 0),
            (1, 1_000_000),
            (2, 2_200_000),
            (3, 3_000_000),
            (4, 4_000_000),
        ] {
            w.push(seq, t, (seq > 0).then_some(1_000 * seq as i64));
        }
        assert_eq!(w.len(), 4);
        assert_eq!(w.seqs(), Some([1, 4]));
        let (rate, period, latency) = w.figures();
        assert!((rate.unwrap() - 1000.0).abs() < 1e-9, "{rate:?}");
        let p = period.unwrap();
        assert!(
            (p.min - 0.8).abs() < 1e-12 && (p.max - 1.2).abs() < 1e-12,
            "{p:?}"
        );
        assert!((p.mean - 1.0).abs() < 1e-12, "{p:?}");
        assert!((p.std_dev - (0.08f64 / 3.0).sqrt()).abs() < 1e-12, "{p:?}");
        let l = latency.unwrap();
        assert_eq!((l.p50, l.p99, l.max), (2.0, 4.0, 4.0));
    }

    #[test]
    fn only_samples_published_after_attaching_have_a_latency() {
        let mut w = Window::new(10);
        w.push(9, 5_000_000, None);
        w.push(10, 6_000_000, Some(30_000));
        let (rate, _, latency) = w.figures();
        assert!((rate.unwrap() - 1000.0).abs() < 1e-9);
        assert_eq!(latency.unwrap().max, 30.0);
        let r = HzReport {
            kind: "hz",
            topic: "/arm/cable_state",
            elapsed_s: 1.0,
            received: 2,
            gaps: 0,
            window: 2,
            seqs: w.seqs(),
            new: 2,
            rate_hz: rate,
            period_ms: w.figures().1,
            latency_us: latency,
        };
        let t = text(&r);
        assert!(
            t.starts_with("/arm/cable_state: average rate 1000.000 Hz\n"),
            "{t}"
        );
        assert!(t.contains("p50 30.0 µs"), "{t}");
        assert!(text(&HzReport { new: 0, ..r }).contains("no new samples"));
    }
}
