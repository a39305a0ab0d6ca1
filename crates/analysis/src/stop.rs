//! The protective stop and what the arm did after it, and the drive faults a simulation
//! injected.
//!
//! The stop is the first `/arm/status` whose state is [`ProcessState::ProtectiveStop`] and
//! whose fault is not [`fault::ARM_HELD`]; its stamp is the mission time of the measurement that
//! crossed the limit. Everything "after the stop" is a sample whose `stamp_ns` is at or after
//! that one, whatever its place in the file: the latest [`LOOKBACK`] estimates and cable states
//! are kept (fixed arrays, no allocation), so those recorded before the status still count.
//! The tip and the cables "at the stop" are those of the first such estimate and cable state:
//! the ones of the stop's own tick when it was recorded.

use bus::{drive_mode, fault, injected, Process, ProcessState, Status, CABLES};

/// Estimates and cable states remembered in case the stop's status is recorded after them.
pub(crate) const LOOKBACK: usize = 1024;

/// A fixed ring of the latest `LOOKBACK` values.
#[derive(Debug)]
struct Ring<T: Copy> {
    slots: Box<[Option<T>]>,
    next: usize,
}

impl<T: Copy> Ring<T> {
    fn new() -> Self {
        Ring {
            slots: vec![None; LOOKBACK].into_boxed_slice(),
            next: 0,
        }
    }

    fn push(&mut self, v: T) {
        self.slots[self.next] = Some(v);
        self.next = (self.next + 1) % self.slots.len();
    }

    /// Oldest first.
    fn iter(&self) -> impl Iterator<Item = T> + '_ {
        let (recent, old) = self.slots.split_at(self.next);
        old.iter().chain(recent).flatten().copied()
    }
}

/// An estimate as far as the stop needs it.
#[derive(Debug, Clone, Copy)]
pub(crate) struct TipSample {
    /// The sample's `stamp_ns`.
    pub(crate) stamp: u64,
    /// The message's publish time (ns).
    pub(crate) t: u64,
    /// Estimated tip (m).
    pub(crate) tip: [f64; 3],
    /// Least body clearance (m).
    pub(crate) clearance: f64,
}

/// A cable state as far as the stop needs it.
#[derive(Debug, Clone, Copy)]
pub(crate) struct CableSample {
    pub(crate) stamp: u64,
    pub(crate) t: u64,
    /// Measured cable changes (m).
    pub(crate) dl: [f64; CABLES],
    /// [`drive_mode`] code.
    pub(crate) mode: u32,
}

/// The status that reported the stop.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Stopped {
    pub(crate) stamp: u64,
    pub(crate) t: u64,
    pub(crate) process: u32,
    pub(crate) fault: u32,
    pub(crate) detail: u32,
    pub(crate) value: f64,
}

/// Follows the run for a protective stop and the arm after it.
#[derive(Debug)]
pub(crate) struct StopWatch {
    tips: Ring<TipSample>,
    cables: Ring<CableSample>,
    /// The stop and the figures after it.
    pub(crate) after: After,
}

/// The stop, and what the arm did after it.
#[derive(Debug, Default)]
pub(crate) struct After {
    pub(crate) stop: Option<Stopped>,
    /// The `value` of the first [`fault::ARM_HELD`] status: the time from the stop to rest (s).
    pub(crate) rest_s: Option<f64>,
    /// Stamp of the first cable state held at rest after the stop.
    pub(crate) held_stamp: Option<u64>,
    /// Tip at the stop (m).
    pub(crate) tip_ref: Option<[f64; 3]>,
    /// Largest distance of the tip from `tip_ref` (mm) and when (publish time ns).
    pub(crate) tip_max: Option<(f64, u64)>,
    /// Distance of the last estimate after the stop from `tip_ref` (mm) and when.
    pub(crate) tip_last: Option<(f64, u64)>,
    /// Cables at the stop (m).
    dl_ref: Option<[f64; CABLES]>,
    /// Largest |dl − dl at the stop| (mm), its cable, when.
    pub(crate) travel_max: Option<(f64, usize, u64)>,
    /// Least clearance after the stop (mm) and when.
    pub(crate) clearance_min: Option<(f64, u64)>,
    /// Latest stamp of any sample after the stop (ns).
    pub(crate) last_stamp: Option<u64>,
}

impl StopWatch {
    pub(crate) fn new() -> Self {
        StopWatch {
            tips: Ring::new(),
            cables: Ring::new(),
            after: After::default(),
        }
    }

    pub(crate) fn status(&mut self, s: &Status, t: u64) {
        if s.state != ProcessState::ProtectiveStop.code() {
            return;
        }
        let a = &mut self.after;
        if s.fault == fault::ARM_HELD {
            if a.rest_s.is_none() && s.value.is_finite() {
                a.rest_s = Some(s.value);
            }
            return;
        }
        if a.stop.is_some() {
            return;
        }
        a.stop = Some(Stopped {
            stamp: s.stamp_ns,
            t,
            process: s.process,
            fault: s.fault,
            detail: s.detail,
            value: s.value,
        });
        // What was recorded before the status but measured at or after the stop.
        for e in self.tips.iter() {
            a.tip(e);
        }
        for c in self.cables.iter() {
            a.cables(&c);
        }
    }

    pub(crate) fn estimate(&mut self, e: TipSample) {
        if self.after.stop.is_none() {
            self.tips.push(e);
        } else {
            self.after.tip(e);
        }
    }

    pub(crate) fn cable_state(&mut self, c: &CableSample) {
        if self.after.stop.is_none() {
            self.cables.push(*c);
        } else {
            self.after.cables(c);
        }
    }

    /// The name of the process that reported the stop.
    pub(crate) fn process_name(code: u32) -> String {
        Process::from_code(code).map_or_else(|| format!("process {code}"), |p| p.name().into())
    }
}

impl After {
    fn counts(&mut self, stamp: u64) -> bool {
        if self.stop.is_none_or(|s| stamp < s.stamp) {
            return false;
        }
        self.last_stamp = Some(self.last_stamp.map_or(stamp, |l| l.max(stamp)));
        true
    }

    fn tip(&mut self, e: TipSample) {
        if !self.counts(e.stamp) {
            return;
        }
        let c = e.clearance * 1e3;
        if c.is_finite() && self.clearance_min.is_none_or(|(m, _)| c < m) {
            self.clearance_min = Some((c, e.t));
        }
        if e.tip.iter().any(|x| !x.is_finite()) {
            return;
        }
        let r = *self.tip_ref.get_or_insert(e.tip);
        let d = (0..3)
            .map(|i| (e.tip[i] - r[i]).powi(2))
            .sum::<f64>()
            .sqrt()
            * 1e3;
        if self.tip_max.is_none_or(|(m, _)| d > m) {
            self.tip_max = Some((d, e.t));
        }
        self.tip_last = Some((d, e.t));
    }

    fn cables(&mut self, c: &CableSample) {
        if !self.counts(c.stamp) {
            return;
        }
        if c.mode == drive_mode::HELD && self.held_stamp.is_none_or(|h| c.stamp < h) {
            self.held_stamp = Some(c.stamp);
        }
        if c.dl.iter().any(|x| !x.is_finite()) {
            return;
        }
        let r = *self.dl_ref.get_or_insert(c.dl);
        for (i, (&dl, &at)) in c.dl.iter().zip(&r).enumerate() {
            let d = (dl - at).abs() * 1e3;
            if self.travel_max.is_none_or(|(m, _, _)| d > m) {
                self.travel_max = Some((d, i, c.t));
            }
        }
    }
}

/// Injected drive faults by kind and cable, from `/arm/cable_state` `injected` and
/// `injected_cables` (simulation truth).
///
/// The two bit sets say which kinds and which cables, not which kind acts on which cable. At
/// the first cable state where a kind or a cable is new, every new kind is paired with every
/// new cable; a new kind alone with every cable marked so far, a new cable alone with every
/// kind marked so far. Each pair is listed once, at the mission time it first appears; a kind
/// without any cable marked is listed on its own.
#[derive(Debug)]
pub(crate) struct Injected {
    kinds: u32,
    cables: u32,
    /// Publish time (ns) each (kind bit, cable) pair first appeared.
    pub(crate) first: [[Option<u64>; CABLES]; 32],
    /// Publish time (ns) each kind bit first appeared.
    pub(crate) kind_first: [Option<u64>; 32],
}

/// Bits of `injected_cables` that name a cable.
const CABLE_BITS: u32 = (1 << CABLES) - 1;

impl Injected {
    pub(crate) fn new() -> Self {
        Injected {
            kinds: 0,
            cables: 0,
            first: [[None; CABLES]; 32],
            kind_first: [None; 32],
        }
    }

    pub(crate) fn take(&mut self, kinds: u32, cables: u32, t: u64) {
        let cables = cables & CABLE_BITS;
        let (new_kinds, new_cables) = (kinds & !self.kinds, cables & !self.cables);
        if new_kinds == 0 && new_cables == 0 {
            return;
        }
        let (ks, cs) = match (new_kinds, new_cables) {
            (0, c) => (kinds, c),
            (k, 0) => (k, cables),
            (k, c) => (k, c),
        };
        for k in bits(ks) {
            self.kind_first[k].get_or_insert(t);
            for c in bits(cs) {
                self.first[k][c].get_or_insert(t);
            }
        }
        self.kinds |= kinds;
        self.cables |= cables;
    }

    /// The name of a kind bit: `bus::injected`'s, or `bit N`.
    pub(crate) fn kind_name(bit: usize) -> String {
        injected::ALL
            .iter()
            .find(|(b, _)| *b == 1 << bit)
            .map_or_else(|| format!("bit {bit}"), |(_, n)| (*n).to_string())
    }
}

/// The positions of the bits set in `x`, lowest first.
fn bits(x: u32) -> impl Iterator<Item = usize> {
    (0..32).filter(move |i| x & (1 << i) != 0)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn status(stamp: u64, state: ProcessState, fault: u32, value: f64) -> Status {
        let mut s: Status = bytemuck::Zeroable::zeroed();
        s.stamp_ns = stamp;
        s.process = Process::Decoupler.code();
        s.state = state.code();
        s.fault = fault;
        s.detail = 14;
        s.value = value;
        s
    }

    fn tip(stamp: u64, x: f64, clearance: f64) -> TipSample {
        TipSample {
            stamp,
            t: stamp,
            tip: [x, 0.5, 0.7],
            clearance,
        }
    }

    fn cables(stamp: u64, dl14: f64, mode: u32) -> CableSample {
        let mut dl = [0.01; CABLES];
        dl[13] = dl14;
        CableSample {
            stamp,
            t: stamp,
            dl,
            mode,
        }
    }

    #[test]
    fn samples_recorded_before_the_stop_s_status_count_after_it() {
        let ms = 1_000_000;
        let mut w = StopWatch::new();
        // Before the stop: none of this counts, however large.
        w.estimate(tip(10 * ms, 1.0, 0.001));
        w.cable_state(&cables(10 * ms, 0.5, drive_mode::HELD));
        // The stop's tick and the next one, recorded before the status.
        w.estimate(tip(20 * ms, 1.2, 0.030));
        w.cable_state(&cables(20 * ms, 0.020, drive_mode::TRACKING));
        w.estimate(tip(21 * ms, 1.2003, 0.029));
        w.cable_state(&cables(21 * ms, 0.0204, drive_mode::STOPPING));
        // A status that is not a stop changes nothing.
        w.status(
            &status(30 * ms, ProcessState::Running, fault::NONE, 0.0),
            30 * ms,
        );
        w.status(
            &status(
                20 * ms,
                ProcessState::ProtectiveStop,
                fault::CABLE_STUCK,
                5e-5,
            ),
            22 * ms,
        );
        w.estimate(tip(22 * ms, 1.2001, 0.031));
        w.cable_state(&cables(22 * ms, 0.0203, drive_mode::HELD));
        w.cable_state(&cables(23 * ms, 0.0203, drive_mode::HELD));
        w.status(
            &status(
                23 * ms,
                ProcessState::ProtectiveStop,
                fault::ARM_HELD,
                0.002,
            ),
            23 * ms,
        );
        // A second stop status changes nothing.
        w.status(
            &status(
                25 * ms,
                ProcessState::ProtectiveStop,
                fault::CLEARANCE,
                1e-3,
            ),
            25 * ms,
        );

        let w = &w.after;
        let s = w.stop.unwrap();
        assert_eq!(
            (s.stamp, s.t, s.fault, s.detail),
            (20 * ms, 22 * ms, fault::CABLE_STUCK, 14)
        );
        assert_eq!(w.rest_s, Some(0.002));
        assert_eq!(w.held_stamp, Some(22 * ms));
        assert_eq!(w.tip_ref, Some([1.2, 0.5, 0.7]));
        let (max, at) = w.tip_max.unwrap();
        assert!((max - 0.3).abs() < 1e-9 && at == 21 * ms, "{max} at {at}");
        let (end, at) = w.tip_last.unwrap();
        assert!((end - 0.1).abs() < 1e-9 && at == 22 * ms, "{end} at {at}");
        let (travel, cable, at) = w.travel_max.unwrap();
        assert!((travel - 0.4).abs() < 1e-9, "{travel}");
        assert_eq!((cable, at), (13, 21 * ms));
        assert_eq!(w.clearance_min, Some((29.0, 21 * ms)));
        assert_eq!(w.last_stamp, Some(23 * ms));
    }

    #[test]
    fn no_stop_status_means_no_stop() {
        let mut w = StopWatch::new();
        for k in 0..3 * LOOKBACK as u64 {
            w.estimate(tip(k, 1.0, 0.01));
            w.cable_state(&cables(k, 0.0, drive_mode::HELD));
        }
        w.status(&status(5, ProcessState::Fault, fault::WATCHDOG, 0.1), 5);
        let a = &w.after;
        assert!(a.stop.is_none() && a.held_stamp.is_none() && a.tip_max.is_none());
    }

    #[test]
    fn injected_kinds_go_with_the_cables_that_appear_with_them() {
        use injected::{SLIPPED, SLOW, STUCK};
        let mut i = Injected::new();
        i.take(0, 0, 1);
        i.take(STUCK, 1 << 13, 20); // DeltaL14 stuck
        i.take(STUCK, 1 << 13, 21);
        i.take(STUCK | SLOW, 1 << 13 | 1 << 2, 30); // DeltaL3 slow
        i.take(STUCK | SLOW | SLIPPED, 1 << 13 | 1 << 2, 40); // a slip on a cable marked already
        i.take(STUCK | SLOW | SLIPPED, 1 << 13 | 1 << 2 | 1 << 29, 50); // a new cable alone
        let list: Vec<(usize, usize, u64)> = (0..32)
            .flat_map(|k| (0..CABLES).map(move |c| (k, c)))
            .filter_map(|(k, c)| i.first[k][c].map(|t| (k, c, t)))
            .collect();
        assert_eq!(
            list,
            [
                (0, 13, 20),
                (0, 29, 50),
                (1, 2, 40),
                (1, 13, 40),
                (1, 29, 50),
                (2, 2, 30),
                (2, 29, 50)
            ]
        );
        assert_eq!(Injected::kind_name(0), "stuck");
        assert_eq!(Injected::kind_name(2), "slow");
        assert_eq!(Injected::kind_name(9), "bit 9");
    }
}
