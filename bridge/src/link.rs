//! The far side's view of a link: when the source host was last heard from, the outages, and
//! the clock offset measured by round trips (the probe with the shortest round trip wins, as
//! NTP's clock filter does: its delay is the most symmetric).

use std::collections::VecDeque;
use std::sync::Mutex;
use std::time::{Duration, Instant};

use bus::link::{LinkSource, LinkStatus};

/// Silence longer than this is an outage: the source's bridge beats every 100 ms even when
/// its run sends nothing.
pub const SILENCE: Duration = Duration::from_millis(500);

/// How many of the latest clock probes the offset is chosen from.
const PROBES_KEPT: usize = 16;

/// The latest clock probes, and the offset they give.
#[derive(Debug, Clone, Default)]
pub struct ClockFilter {
    /// (offset, round trip) of each probe kept, ns.
    probes: VecDeque<(i64, i64)>,
}

impl ClockFilter {
    /// One probe: asked at local `t0`, answered with the source's clock `t1`, the answer in at
    /// local `t2` (ns since the Unix epoch). The source's clock is taken to have read `t1` half
    /// way through the round trip. A probe whose answer came before it was asked (a clock step
    /// here) is dropped.
    pub fn add(&mut self, t0: i64, t1: i64, t2: i64) {
        let rtt = t2 - t0;
        if rtt < 0 {
            return;
        }
        let offset = t1 - (t0 + rtt / 2);
        if self.probes.len() == PROBES_KEPT {
            self.probes.pop_front();
        }
        self.probes.push_back((offset, rtt));
    }

    /// The source's clock minus this one (ns) and its uncertainty, half the round trip (ns):
    /// from the kept probe with the shortest round trip.
    pub fn estimate(&self) -> Option<(i64, i64)> {
        self.probes
            .iter()
            .min_by_key(|(_, rtt)| *rtt)
            .map(|(offset, rtt)| (*offset, rtt / 2))
    }
}

#[derive(Debug)]
struct State {
    last_heard: Option<Instant>,
    /// While down: when the silence began (the last time heard).
    down_since: Option<Instant>,
    outages: u64,
    longest: Duration,
    received: u64,
    rejected: u64,
    /// The source's bridge said the run ended: silence from then on is no outage.
    ended: bool,
    clock: ClockFilter,
    /// From each sample's publish at the source to its arrival here (ns), the clock offset
    /// taken out.
    latency: bus::histogram::Histogram,
    /// From the bridge's put to the arrival here (ns): the network's part of it.
    wire: bus::histogram::Histogram,
}

/// A link's state, shared by the threads that hear from it and whoever reports it.
#[derive(Debug)]
pub struct Link {
    endpoint: String,
    state: Mutex<State>,
}

impl Link {
    /// A link to `endpoint`, heard from never yet (down until the first sample).
    pub fn new(endpoint: &str) -> Link {
        Link {
            endpoint: endpoint.to_string(),
            state: Mutex::new(State {
                last_heard: None,
                down_since: None,
                outages: 0,
                longest: Duration::ZERO,
                received: 0,
                rejected: 0,
                ended: false,
                clock: ClockFilter::default(),
                latency: bus::histogram::Histogram::new(),
                wire: bus::histogram::Histogram::new(),
            }),
        }
    }

    fn with<R>(&self, f: impl FnOnce(&mut State) -> R) -> R {
        let mut s = self.state.lock().unwrap_or_else(|p| p.into_inner());
        f(&mut s)
    }

    /// Something came from the source at `now` (a sample when `sample`, else an answer).
    pub fn heard(&self, now: Instant, sample: bool) {
        self.with(|s| {
            if let Some(since) = s.down_since.take() {
                s.longest = s.longest.max(now.duration_since(since));
            }
            s.last_heard = Some(now);
            s.received += u64::from(sample);
        });
    }

    /// A sample published at the source at `publish_ns` and put by its bridge at `sent_ns`
    /// (that host's clock) came in at `arrived_ns` (this one's).
    pub fn arrived(&self, publish_ns: i64, sent_ns: i64, arrived_ns: i64) {
        self.with(|s| {
            let offset = s.clock.estimate().map_or(0, |e| e.0);
            let here = |t: i64| u64::try_from(arrived_ns - (t - offset)).unwrap_or(0);
            s.latency.record(here(publish_ns));
            s.wire.record(here(sent_ns));
        });
    }

    /// The source's bridge said the run ended.
    pub fn source_ended(&self) {
        self.with(|s| s.ended = true);
    }

    /// A sample from the link that was refused.
    pub fn rejected(&self) {
        self.with(|s| s.rejected += 1);
    }

    /// One clock probe ([`ClockFilter::add`]).
    pub fn clock_probe(&self, t0: i64, t1: i64, t2: i64) {
        self.with(|s| s.clock.add(t0, t1, t2));
    }

    /// Checks for silence at `now`: an outage begins once nothing was heard for [`SILENCE`]
    /// since something was. Returns whether the link is up.
    pub fn check(&self, now: Instant) -> bool {
        self.with(|s| {
            let Some(last) = s.last_heard else {
                return false;
            };
            let silent = now.duration_since(last);
            if silent > SILENCE && s.down_since.is_none() && !s.ended {
                s.down_since = Some(last);
                s.outages += 1;
            }
            if let Some(since) = s.down_since {
                s.longest = s.longest.max(now.duration_since(since));
            }
            s.down_since.is_none()
        })
    }

    /// The status at `now`.
    pub fn status_at(&self, now: Instant) -> LinkStatus {
        let up = self.check(now);
        self.with(|s| {
            let estimate = s.clock.estimate();
            LinkStatus {
                endpoint: self.endpoint.clone(),
                up,
                outages: s.outages,
                down_s: s
                    .down_since
                    .map_or(0.0, |d| now.duration_since(d).as_secs_f64()),
                longest_outage_s: s.longest.as_secs_f64(),
                clock_offset_ns: estimate.map(|e| e.0),
                clock_uncertainty_ns: estimate.map(|e| e.1),
                received: s.received,
                rejected: s.rejected,
                source_ended: s.ended,
                latency_ns: [0.5, 0.99].map(|p| s.latency.quantile(p).unwrap_or(0)),
                latency_max_ns: s.latency.max().unwrap_or(0),
                wire_latency_ns: [0.5, 0.99].map(|p| s.wire.quantile(p).unwrap_or(0)),
            }
        })
    }
}

impl LinkSource for Link {
    fn link_status(&self) -> LinkStatus {
        self.status_at(Instant::now())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_offset_is_the_shortest_round_trip_s() {
        let mut f = ClockFilter::default();
        assert_eq!(f.estimate(), None);
        // The source's clock is 5 ms ahead; the answer is read half way through the trip.
        f.add(1_000, 1_000 + 5_000_000 + 400, 1_800);
        f.add(2_000, 2_000 + 5_000_000 + 50, 2_100);
        // A slow, lopsided probe does not win.
        f.add(3_000, 3_000 + 5_000_000 + 90_000, 3_000 + 100_000);
        assert_eq!(f.estimate(), Some((5_000_000, 50)));
        // One answered before it was asked is dropped.
        f.add(10_000, 0, 9_000);
        assert_eq!(f.estimate(), Some((5_000_000, 50)));
        // Only the latest probes count.
        for k in 0..PROBES_KEPT as i64 {
            f.add(k * 10_000, k * 10_000 - 7 + 500, k * 10_000 + 1_000);
        }
        assert_eq!(f.estimate(), Some((-7, 500)));
    }

    #[test]
    fn silence_beyond_the_limit_is_one_outage_until_heard_again() {
        let l = Link::new("tcp/10.0.0.1:7447");
        let t = Instant::now();
        assert!(!l.check(t), "down before anything came");
        assert_eq!(l.status_at(t).outages, 0);
        l.heard(t, true);
        assert!(l.check(t + SILENCE / 2));
        assert!(!l.check(t + SILENCE * 2));
        assert!(!l.check(t + SILENCE * 3));
        let s = l.status_at(t + SILENCE * 4);
        assert_eq!((s.up, s.outages), (false, 1));
        assert!((s.down_s - (SILENCE * 4).as_secs_f64()).abs() < 1e-9);
        l.heard(t + SILENCE * 6, false);
        let s = l.status_at(t + SILENCE * 6);
        assert_eq!((s.up, s.outages, s.received), (true, 1, 1));
        assert_eq!(s.down_s, 0.0);
        assert!((s.longest_outage_s - (SILENCE * 6).as_secs_f64()).abs() < 1e-9);
        assert_eq!(s.endpoint, "tcp/10.0.0.1:7447");
        // Once the run ended at the source, silence is no outage.
        l.source_ended();
        let s = l.status_at(t + SILENCE * 20);
        assert_eq!((s.up, s.outages, s.source_ended), (true, 1, true));
    }
}
