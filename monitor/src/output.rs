//! Where the monitor's reports go, and what they say: the JSON lines, the terminal view, the
//! summary.

use std::collections::BTreeMap;
use std::io::Write;
use std::path::PathBuf;

use bus::{PerStream, Stream};
use serde::Serialize;

use crate::screen::Screen;
use crate::stats::{Counts, Stats};
use crate::view::{StreamView, ViewModel};
use crate::{Faults, Latency, Limits, ProtectiveStop, StreamLine, Tracking};

/// Why the monitor stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum EndReason {
    /// SIGINT or SIGTERM.
    Signal,
    /// The run it attached to through the registry is no longer active.
    RunEnded,
    /// `q`, `Esc` or Ctrl-C in the terminal view.
    Quit,
}

impl EndReason {
    /// `signal`, `run_ended` or `quit`.
    pub fn name(self) -> &'static str {
        match self {
            EndReason::Signal => "signal",
            EndReason::RunEnded => "run_ended",
            EndReason::Quit => "quit",
        }
    }
}

/// One stream in a [`MonitorSummary`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StreamSummary {
    /// Samples received.
    pub received: u64,
    /// Samples lost (sequence gaps).
    pub gaps: u64,
    /// Latency over the whole run (`None` if nothing arrived).
    pub latency_us: Option<Latency>,
}

/// What a monitor run saw, returned by [`run`] (and printed as its last line).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MonitorSummary {
    /// The run attached to.
    pub run: String,
    /// Why the monitor stopped.
    pub ended: EndReason,
    /// Seconds attached.
    pub duration_s: f64,
    /// Per stream, by topic.
    pub streams: BTreeMap<String, StreamSummary>,
    /// Largest tip error against the plan at the same mission time (m), `None` without joint
    /// estimates.
    pub tip_error_max_m: Option<f64>,
    /// RMS of the tip errors (m), `None` without joint estimates.
    pub tip_error_rms_m: Option<f64>,
    /// Least clearance (m), `None` without joint estimates.
    pub clearance_min_m: Option<f64>,
    /// Faults seen.
    pub faults: Faults,
    /// The protective stop the supervisor reported, if one ended the run.
    pub protective_stop: Option<ProtectiveStop>,
    /// Acknowledgements published (0 without `ack`).
    pub acks: u64,
    /// The MCAP file written, if recording.
    pub mcap: Option<PathBuf>,
    /// With `--when-late` (where permitted): how often and how long the reading thread ran
    /// raised because samples reached it late.
    pub behind: Option<Behind>,
    /// The link to a remote run's host at the end (`None` for a run on this host).
    pub link: Option<LinkLine>,
}

/// How a reader raised only while late spent the run ([`realtime::RaiseWhenLate`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Behind {
    /// Its `SCHED_FIFO` priority while raised.
    pub priority: i32,
    /// How many times it was raised.
    pub raises: u64,
    /// Seconds it ran raised, in all.
    pub raised_s: f64,
}

/// One `"stats"` line of the JSON output, printed once a second.
///
/// ```json
/// {"kind":"stats","run":"r1","elapsed_s":3.0,
///  "streams":{"/arm/joint_estimate":{"received":3000,"rate_hz":1000.0,"gaps":0,
///             "latency_us":{"p50":41.0,"p99":97.5,"max":130.2},
///             "latency_run_us":{"p50":40.8,"p99":99.0,"max":410.7}}, …},
///  "tracking":{"tip_error_last_m":0.0012,"tip_error_max_m":0.0031,
///              "clearance_last_m":0.052,"clearance_min_m":0.031},
///  "faults":{"status":{"decoupler: watchdog":1},"cable":{"slack":4}},
///  "acks":3000,"recording":"run.mcap"}
/// ```
#[derive(Debug, Clone, Serialize)]
pub struct StatsLine {
    /// Always `"stats"`.
    pub kind: &'static str,
    /// The run attached to.
    pub run: String,
    /// Seconds since the monitor attached.
    pub elapsed_s: f64,
    /// Every stream, by topic: counts since attaching, the rate and latency since the previous
    /// line, and the latency over the whole run.
    pub streams: BTreeMap<String, StreamLine>,
    /// Tip error and clearance, latest and worst.
    pub tracking: Tracking,
    /// Samples that carried each fault, since attaching.
    pub faults: Faults,
    /// The protective stop, once the supervisor reported one (`null` before).
    pub protective_stop: Option<ProtectiveStop>,
    /// Acknowledgements published so far (0 without `--ack`).
    pub acks: u64,
    /// The MCAP file being written (`null` when not recording).
    pub recording: Option<PathBuf>,
    /// The link to a remote run's host (`null` for a run on this host).
    pub link: Option<LinkLine>,
}

/// The link to a remote run's host, in a [`StatsLine`] and the [`MonitorSummary`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LinkLine {
    /// The endpoint connected to.
    pub endpoint: String,
    /// Whether the run's host was heard from lately.
    pub up: bool,
    /// Outages so far.
    pub outages: u64,
    /// How long the current outage has lasted (s; 0 while up).
    pub down_s: f64,
    /// The longest outage (s).
    pub longest_outage_s: f64,
    /// The run host's clock minus this one's (µs), taken out of every latency; `null` before
    /// it is measured (the latencies are then those of this clock).
    pub clock_offset_us: Option<f64>,
    /// How far the offset can be off (µs): half the round trip it was measured over.
    pub clock_uncertainty_us: Option<f64>,
    /// Samples that came over the link.
    pub received: u64,
    /// Samples from the link refused.
    pub rejected: u64,
    /// The run ended at its host (its bridge said so).
    pub source_ended: bool,
    /// Across the link: from each sample's publish on the run host's bus to its arrival here,
    /// over the whole run (µs), the clock offset taken out.
    pub link_latency_us: Option<Latency>,
    /// The network's part of it: from the source's bridge putting each sample to its arrival
    /// here, p50 and p99 (µs).
    pub wire_latency_us: Option<[f64; 2]>,
}

impl From<bus::link::LinkStatus> for LinkLine {
    fn from(l: bus::link::LinkStatus) -> LinkLine {
        LinkLine {
            endpoint: l.endpoint,
            up: l.up,
            outages: l.outages,
            down_s: l.down_s,
            longest_outage_s: l.longest_outage_s,
            clock_offset_us: l.clock_offset_ns.map(|n| n as f64 * 1e-3),
            clock_uncertainty_us: l.clock_uncertainty_ns.map(|n| n as f64 * 1e-3),
            received: l.received,
            rejected: l.rejected,
            source_ended: l.source_ended,
            link_latency_us: (l.received > 0).then(|| Latency {
                p50: l.latency_ns[0] as f64 * 1e-3,
                p99: l.latency_ns[1] as f64 * 1e-3,
                max: l.latency_max_ns as f64 * 1e-3,
            }),
            wire_latency_us: (l.received > 0).then(|| l.wire_latency_ns.map(|n| n as f64 * 1e-3)),
        }
    }
}

/// What the terminal view shows of `stats`: the counts of each stream as they are now, its
/// rate and latency from `window` (the latest report), the latest joints and cables. The run,
/// elapsed time and recording are left empty for the caller.
pub(crate) fn view_model(
    stats: &Stats,
    counts: &PerStream<Counts>,
    window: &BTreeMap<String, StreamLine>,
    limits: Limits,
) -> ViewModel {
    ViewModel {
        run: String::new(),
        elapsed_s: 0.0,
        recording: None,
        streams: Stream::ALL
            .into_iter()
            .map(|s| {
                let c = counts[s];
                let w = window.get(s.topic());
                StreamView {
                    topic: s.topic().into(),
                    received: c.received,
                    gaps: c.gaps,
                    rate_hz: w.map(|w| w.rate_hz),
                    latency_us: w.and_then(|w| w.latency_us),
                }
            })
            .collect(),
        tracking: stats.tracking(),
        faults: stats.faults().clone(),
        stop: stats.protective_stop().cloned(),
        joints: stats.joints().copied(),
        cables: stats.cables().copied(),
        limits,
    }
}

/// Where reports go: JSON lines on stdout, or the full-screen terminal view (and plain text
/// once it is closed). A stdout nobody reads any more is given up on (once, with a note on
/// stderr), and so is a view that cannot be drawn; monitoring and recording go on.
pub(crate) struct Output {
    json: bool,
    broken: bool,
    screen: Option<Screen>,
}

impl Output {
    /// JSON lines if `json`, else the terminal view (JSON lines if it cannot be opened).
    pub(crate) fn new(json: bool) -> Output {
        let screen = match json {
            true => None,
            false => match Screen::enter() {
                Ok(s) => Some(s),
                Err(e) => {
                    eprintln!("monitor: cannot open the terminal view ({e}); printing JSON lines");
                    None
                }
            },
        };
        Output {
            json: screen.is_none(),
            broken: false,
            screen,
        }
    }

    pub(crate) fn has_screen(&self) -> bool {
        self.screen.is_some()
    }

    /// Closes the view, if open, putting the terminal back.
    pub(crate) fn leave_screen(&mut self) {
        self.screen = None;
    }

    fn give_up_screen(&mut self, e: &std::io::Error) {
        self.leave_screen();
        eprintln!("monitor: stopped the terminal view: {e}");
    }

    /// Whether a key asked to quit since the last call.
    pub(crate) fn quit_requested(&mut self) -> bool {
        let Some(screen) = &mut self.screen else {
            return false;
        };
        match screen.quit_requested() {
            Ok(quit) => quit,
            Err(e) => {
                self.give_up_screen(&e);
                false
            }
        }
    }

    pub(crate) fn draw(&mut self, vm: &ViewModel) {
        if let Some(screen) = &mut self.screen {
            if let Err(e) = screen.draw(vm) {
                self.give_up_screen(&e);
            }
        }
    }

    fn line(&mut self, text: &str) {
        if self.broken {
            return;
        }
        let mut out = std::io::stdout().lock();
        if let Err(e) = writeln!(out, "{text}").and_then(|()| out.flush()) {
            self.broken = true;
            eprintln!("monitor: stopped printing statistics: {e}");
        }
    }

    fn json(&mut self, value: &impl Serialize) {
        match serde_json::to_string(value) {
            Ok(text) => self.line(&text),
            Err(e) => eprintln!("monitor: cannot print statistics: {e}"),
        }
    }

    /// The `"attached"` line (JSON only: the view shows the same in its header).
    pub(crate) fn attached(
        &mut self,
        run: &str,
        node: &str,
        recording: Option<&PathBuf>,
        ack: bool,
    ) {
        if self.json {
            self.json(&serde_json::json!({
                "kind": "attached", "run": run, "node": node, "recording": recording, "ack": ack,
            }));
        }
    }

    /// A `"stats"` line (JSON only: the view draws from the same statistics).
    pub(crate) fn stats(&mut self, s: &StatsLine) {
        if self.json {
            self.json(s);
        }
    }

    pub(crate) fn summary(&mut self, s: &MonitorSummary) {
        if self.json {
            #[derive(Serialize)]
            struct Line<'a> {
                kind: &'static str,
                #[serde(flatten)]
                summary: &'a MonitorSummary,
            }
            return self.json(&Line {
                kind: "summary",
                summary: s,
            });
        }
        let received: u64 = s.streams.values().map(|t| t.received).sum();
        let gaps: u64 = s.streams.values().map(|t| t.gaps).sum();
        let rec = s
            .mcap
            .as_ref()
            .map_or(String::new(), |p| format!(", recorded to {}", p.display()));
        self.line(&format!(
            "monitor: run {} ({}): {received} samples, {gaps} lost, {} faults{rec}",
            s.run,
            s.ended.name(),
            s.faults.total()
        ));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use bus::{CableState, JointEstimate};

    #[test]
    fn the_view_shows_the_counts_now_and_the_rates_of_the_last_report() {
        use bytemuck::Zeroable;
        let mut stats = Stats::new();
        let sent = bus::Time::from_nanos(1_000_000_000);
        stats.arrived(Stream::CableState, sent, 1_000_020_000);
        let mut counts = PerStream::<Counts>::default();
        counts[Stream::CableState] = Counts {
            received: 1,
            gaps: 0,
        };
        let window = stats.take_window(&counts, 0.5);
        let mut e = JointEstimate::zeroed();
        e.q[4] = 0.5;
        e.tip_error = 0.002;
        stats.estimate(&e);
        let mut cs = CableState::zeroed();
        cs.dl[7] = -0.01;
        stats.cable_state(&cs);
        // Arrived since the report: counted, not yet in a rate.
        counts[Stream::CableState] = Counts {
            received: 5,
            gaps: 2,
        };
        let limits = Limits {
            joint_rad: 0.6,
            cable_m: 0.05,
        };
        let vm = view_model(&stats, &counts, &window, limits);
        let topics: Vec<&str> = vm.streams.iter().map(|s| s.topic.as_str()).collect();
        let pipeline: Vec<&str> = Stream::ALL.iter().map(|s| s.topic()).collect();
        assert_eq!(topics, pipeline);
        let cs_row = &vm.streams[Stream::CableState.index()];
        assert_eq!((cs_row.received, cs_row.gaps), (5, 2));
        assert_eq!(cs_row.rate_hz, Some(2.0));
        assert_eq!(cs_row.latency_us.unwrap().max, 20.0);
        assert!(vm.streams[Stream::Status.index()].latency_us.is_none());
        assert_eq!(vm.joints.unwrap()[4], 0.5);
        assert_eq!(vm.cables.unwrap()[7], -0.01);
        assert_eq!(vm.tracking.tip_error_last_m, Some(0.002));
        assert_eq!(vm.limits, limits);
        // Before the first report there is no rate.
        let vm = view_model(&stats, &counts, &BTreeMap::new(), limits);
        assert!(vm.streams.iter().all(|s| s.rate_hz.is_none()));
    }
}
