//! Per-stream statistics: counts, rates, latency percentiles, tracking and faults.

use std::collections::BTreeMap;

use bus::histogram::Histogram;
use bus::{
    cable_fault, fault, CableState, JointEstimate, PerStream, Process, ProcessState, Status,
    Stream, Time, ANGLES, CABLES,
};
use serde::Serialize;

/// Latency percentiles (µs).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Latency {
    /// Median (µs).
    pub p50: f64,
    /// 99th percentile (µs).
    pub p99: f64,
    /// Largest (µs).
    pub max: f64,
}

/// Fault counts: how many samples carried each fault.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Faults {
    /// `/arm/status` samples with a fault, by `"<process>: <fault name>"` (e.g.
    /// `"decoupler: watchdog"`).
    pub status: BTreeMap<String, u64>,
    /// `/arm/cable_state` samples with each drive fault bit set, by bit name (e.g. `"slack"`).
    pub cable: BTreeMap<String, u64>,
}

impl Faults {
    /// All the counts added up.
    pub fn total(&self) -> u64 {
        self.status.values().chain(self.cable.values()).sum()
    }
}

/// Percentiles (µs) of a whole run's latencies, from the shared histogram (ns).
fn run_latency(h: &Histogram) -> Option<Latency> {
    let us = |ns: Option<u64>| ns.map_or(0.0, |v| v as f64 / 1e3);
    (!h.is_empty()).then(|| Latency {
        p50: us(h.quantile(0.50)),
        p99: us(h.quantile(0.99)),
        max: us(h.max()),
    })
}

/// Index (0-based) of the nearest-rank `q` quantile among `n` sorted values (`n` > 0).
fn rank(q: f64, n: usize) -> usize {
    ((q * n as f64).ceil() as usize).clamp(1, n) - 1
}

/// Percentiles of the (unsorted) latencies `ns`, or `None` if empty.
fn window_latency(ns: &mut [u64]) -> Option<Latency> {
    if ns.is_empty() {
        return None;
    }
    ns.sort_unstable();
    let at = |q| ns[rank(q, ns.len())] as f64 / 1e3;
    Some(Latency {
        p50: at(0.50),
        p99: at(0.99),
        max: ns[ns.len() - 1] as f64 / 1e3,
    })
}

/// What one stream has seen.
#[derive(Debug, Clone)]
struct StreamStats {
    /// Latencies since the last report (ns).
    window: Vec<u64>,
    run: Histogram,
}

/// Everything the monitor counts, fed one sample at a time.
#[derive(Debug, Clone)]
pub(crate) struct Stats {
    streams: PerStream<StreamStats>,
    tip_error_last: Option<f64>,
    tip_error_max: Option<f64>,
    clearance_last: Option<f64>,
    clearance_min: Option<f64>,
    /// Latest estimated joint angles (rad).
    q_last: Option<[f64; ANGLES]>,
    /// Latest measured cable changes (m).
    dl_last: Option<[f64; CABLES]>,
    faults: Faults,
    /// Sum of the squared tip errors (m²) and their count, for the RMS.
    tip_error_sq: f64,
    estimates: u64,
    stop: Option<ProtectiveStop>,
}

/// A protective stop, as the supervisor reported it on `/arm/status`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ProtectiveStop {
    /// Mission time of the measurement that crossed the limit (s).
    pub t_s: f64,
    /// The fault's name (e.g. `cable stuck`).
    pub fault: String,
    /// What happened, in the paper's units (e.g. `DeltaL14 stuck, 0.052 mm off its plan`).
    pub reason: String,
    /// From the stop until the arm was at rest (s), once the supervisor reported it held.
    pub to_rest_s: Option<f64>,
}

/// Per-stream counts the subscribers keep.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub(crate) struct Counts {
    pub received: u64,
    pub gaps: u64,
}

/// One stream in a statistics line.
#[derive(Debug, Clone, Serialize)]
pub struct StreamLine {
    /// Samples received since the monitor attached.
    pub received: u64,
    /// Samples received per second since the previous line (Hz).
    pub rate_hz: f64,
    /// Samples lost (sequence gaps) since the monitor attached.
    pub gaps: u64,
    /// Latency since the previous line (`null` if nothing arrived).
    pub latency_us: Option<Latency>,
    /// Latency over the whole run (`null` if nothing arrived yet).
    pub latency_run_us: Option<Latency>,
}

/// Tracking of the tip and the clearance, from `/arm/joint_estimate` (`null` before the first).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct Tracking {
    /// Latest distance from the estimated tip to its target (m).
    pub tip_error_last_m: Option<f64>,
    /// Largest tip error so far (m).
    pub tip_error_max_m: Option<f64>,
    /// Latest clearance to the obstacles (m).
    pub clearance_last_m: Option<f64>,
    /// Least clearance so far (m).
    pub clearance_min_m: Option<f64>,
}

impl Stats {
    pub(crate) fn new() -> Stats {
        let stream = StreamStats {
            window: Vec::new(),
            run: Histogram::new(),
        };
        Stats {
            streams: PerStream::from_fn(|_| stream.clone()),
            tip_error_last: None,
            tip_error_max: None,
            clearance_last: None,
            clearance_min: None,
            q_last: None,
            dl_last: None,
            faults: Faults::default(),
            tip_error_sq: 0.0,
            estimates: 0,
            stop: None,
        }
    }

    /// A sample of `stream` sent at `sent` arrived at wall time `received_ns` (ns since the
    /// epoch). A sample stamped later than it arrived (a clock step) counts as 0 latency.
    pub(crate) fn arrived(&mut self, stream: Stream, sent: Time, received_ns: u64) {
        let latency = (received_ns as i64).saturating_sub(sent.as_nanos()).max(0) as u64;
        let s = &mut self.streams[stream];
        s.window.push(latency);
        s.run.record(latency);
    }

    pub(crate) fn estimate(&mut self, e: &JointEstimate) {
        self.q_last = Some(e.q);
        self.tip_error_last = Some(e.tip_error);
        self.tip_error_max = Some(
            self.tip_error_max
                .map_or(e.tip_error, |m| m.max(e.tip_error)),
        );
        self.clearance_last = Some(e.clearance);
        self.clearance_min = Some(
            self.clearance_min
                .map_or(e.clearance, |m| m.min(e.clearance)),
        );
        if e.tip_error.is_finite() {
            self.tip_error_sq += e.tip_error * e.tip_error;
            self.estimates += 1;
        }
    }

    /// The RMS of the tip errors so far (m), `None` before the first estimate.
    pub(crate) fn tip_error_rms(&self) -> Option<f64> {
        (self.estimates > 0).then(|| (self.tip_error_sq / self.estimates as f64).sqrt())
    }

    /// The protective stop, once the supervisor reported one.
    pub(crate) fn protective_stop(&self) -> Option<&ProtectiveStop> {
        self.stop.as_ref()
    }

    pub(crate) fn status(&mut self, s: &Status) {
        if s.state == ProcessState::ProtectiveStop.code() {
            match (&mut self.stop, s.fault) {
                (Some(stop), fault::ARM_HELD) => stop.to_rest_s = Some(s.value),
                (None, f) if f != fault::NONE && f != fault::ARM_HELD => {
                    self.stop = Some(ProtectiveStop {
                        t_s: s.stamp_ns as f64 * 1e-9,
                        fault: fault::name(f).into(),
                        reason: fault::describe(f, s.detail, s.value),
                        to_rest_s: None,
                    })
                }
                _ => {}
            }
        }
        if s.fault != fault::NONE {
            let process = Process::from_code(s.process)
                .map_or_else(|| format!("process {}", s.process), |p| p.name().into());
            let name = match fault::name(s.fault) {
                "unknown" => format!("fault {}", s.fault),
                n => n.into(),
            };
            *self
                .faults
                .status
                .entry(format!("{process}: {name}"))
                .or_insert(0) += 1;
        }
    }

    pub(crate) fn cable_state(&mut self, s: &CableState) {
        self.dl_last = Some(s.dl);
        for name in cable_fault::names(s.faults) {
            *self.faults.cable.entry(name.into_owned()).or_insert(0) += 1;
        }
    }

    pub(crate) fn tracking(&self) -> Tracking {
        Tracking {
            tip_error_last_m: self.tip_error_last,
            tip_error_max_m: self.tip_error_max,
            clearance_last_m: self.clearance_last,
            clearance_min_m: self.clearance_min,
        }
    }

    /// The latest estimated joint angles α1, ψ1, …, α10, ψ10 (rad), `None` before the first
    /// `/arm/joint_estimate`.
    pub(crate) fn joints(&self) -> Option<&[f64; ANGLES]> {
        self.q_last.as_ref()
    }

    /// The latest measured cable changes ΔL1…ΔL30 (m), `None` before the first
    /// `/arm/cable_state`.
    pub(crate) fn cables(&self) -> Option<&[f64; CABLES]> {
        self.dl_last.as_ref()
    }

    pub(crate) fn faults(&self) -> &Faults {
        &self.faults
    }

    /// Latency over the whole run of `stream`.
    pub(crate) fn run_latency(&self, stream: Stream) -> Option<Latency> {
        run_latency(&self.streams[stream].run)
    }

    /// The line of each stream for a report covering `period_s` seconds, and starts a new window.
    pub(crate) fn take_window(
        &mut self,
        counts: &PerStream<Counts>,
        period_s: f64,
    ) -> BTreeMap<String, StreamLine> {
        Stream::ALL
            .into_iter()
            .map(|stream| {
                let s = &mut self.streams[stream];
                let n = s.window.len();
                let line = StreamLine {
                    received: counts[stream].received,
                    rate_hz: if period_s > 0.0 {
                        n as f64 / period_s
                    } else {
                        0.0
                    },
                    gaps: counts[stream].gaps,
                    latency_us: window_latency(&mut s.window),
                    latency_run_us: run_latency(&s.run),
                };
                s.window.clear();
                (stream.topic().to_string(), line)
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use bytemuck::Zeroable;

    #[test]
    fn percentiles_of_a_known_set() {
        let mut h = Histogram::new();
        let mut w: Vec<u64> = (1..=100).rev().map(|v| v * 1000).collect();
        for &v in &w {
            h.record(v);
        }
        let run = run_latency(&h).unwrap();
        let window = window_latency(&mut w).unwrap();
        assert_eq!(
            window,
            Latency {
                p50: 50.0,
                p99: 99.0,
                max: 100.0
            }
        );
        assert!((run.p50 - 50.0).abs() < 50.0 / 128.0, "{run:?}");
        assert!((run.p99 - 99.0).abs() < 99.0 / 128.0, "{run:?}");
        assert_eq!(run.max, 100.0);
        assert!(window_latency(&mut []).is_none());
        assert!(run_latency(&Histogram::new()).is_none());
        let mut one = Histogram::new();
        one.record(7_000);
        assert_eq!(run_latency(&one).unwrap().p99, 7.0);
    }

    #[test]
    fn a_protective_stop_is_kept_with_its_reason_and_the_time_to_rest() {
        let mut st = Stats::new();
        let report = |state: ProcessState, fault: u32, detail: u32, value: f64, t: u64| Status {
            process: Process::Decoupler.code(),
            state: state.code(),
            fault,
            detail,
            value,
            stamp_ns: t,
            ..Zeroable::zeroed()
        };
        st.status(&report(ProcessState::Running, fault::NONE, 0, 0.0, 1));
        assert_eq!(st.protective_stop(), None);
        st.status(&report(
            ProcessState::ProtectiveStop,
            fault::CABLE_STUCK,
            14,
            51e-6,
            25_035_000_000,
        ));
        // A later fault of the same stop does not replace the first.
        st.status(&report(
            ProcessState::ProtectiveStop,
            fault::TRACKING,
            0,
            2e-3,
            25_040_000_000,
        ));
        st.status(&report(
            ProcessState::ProtectiveStop,
            fault::ARM_HELD,
            0,
            0.017,
            25_072_000_000,
        ));
        assert_eq!(
            st.protective_stop(),
            Some(&ProtectiveStop {
                t_s: 25.035,
                fault: "cable stuck".into(),
                reason: "DeltaL14 stuck, 0.051 mm off its plan".into(),
                to_rest_s: Some(0.017),
            })
        );
    }

    #[test]
    fn faults_and_tracking_are_counted() {
        let mut st = Stats::new();
        let mut status = Status::zeroed();
        status.process = Process::Decoupler.code();
        st.status(&status);
        status.fault = fault::WATCHDOG;
        st.status(&status);
        st.status(&status);
        status.process = 99;
        status.fault = 77;
        st.status(&status);
        let mut cs = CableState::zeroed();
        assert!(st.cables().is_none());
        cs.dl[29] = -0.05;
        cs.faults = cable_fault::SLACK | cable_fault::STROKE_LIMIT | 1 << 30;
        st.cable_state(&cs);
        cs.faults = cable_fault::SLACK;
        cs.dl[0] = 0.02;
        st.cable_state(&cs);
        let dl = st.cables().unwrap();
        assert_eq!((dl[0], dl[29]), (0.02, -0.05), "the latest cables are kept");
        let f = st.faults();
        assert_eq!(f.status["decoupler: watchdog"], 2);
        assert_eq!(f.status["process 99: fault 77"], 1);
        assert_eq!(f.cable["slack"], 2);
        assert_eq!(f.cable["stroke limit"], 1);
        assert_eq!(f.cable["bit 30"], 1);
        assert_eq!(f.total(), 7);

        let mut e = JointEstimate::zeroed();
        assert!(st.joints().is_none());
        for (err, clr) in [(0.002, 0.05), (0.004, 0.01), (0.001, 0.03)] {
            e.tip_error = err;
            e.clearance = clr;
            e.q[19] = clr;
            st.estimate(&e);
        }
        assert_eq!(st.joints().unwrap()[19], 0.03, "the latest joints are kept");
        let t = st.tracking();
        assert_eq!(t.tip_error_max_m, Some(0.004));
        assert_eq!(t.tip_error_last_m, Some(0.001));
        assert_eq!(t.clearance_min_m, Some(0.01));
        assert_eq!(t.clearance_last_m, Some(0.03));
    }

    #[test]
    fn windows_restart_and_runs_accumulate() {
        let mut st = Stats::new();
        let sent = Time::from_nanos(1_000_000_000);
        st.arrived(Stream::Status, sent, 1_000_050_000);
        st.arrived(Stream::Status, sent, 1_000_010_000);
        // Stamped after arrival: 0.
        st.arrived(Stream::Status, sent, 999_000_000);
        let counts = PerStream::from_fn(|_| Counts {
            received: 3,
            gaps: 1,
        });
        let lines = st.take_window(&counts, 2.0);
        let s = &lines["/arm/status"];
        assert_eq!((s.received, s.gaps, s.rate_hz), (3, 1, 1.5));
        assert_eq!(s.latency_us.unwrap().max, 50.0);
        assert_eq!(s.latency_us.unwrap().p50, 10.0);
        assert!(lines["/arm/joint_target"].latency_us.is_none());
        let again = st.take_window(&counts, 1.0);
        assert!(again["/arm/status"].latency_us.is_none());
        assert_eq!(again["/arm/status"].rate_hz, 0.0);
        assert_eq!(again["/arm/status"].latency_run_us.unwrap().max, 50.0);
        assert_eq!(st.run_latency(Stream::Status).unwrap().max, 50.0);
    }
}
