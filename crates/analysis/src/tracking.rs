//! The tip's tracking error against the plan at the same mission time: every
//! `/arm/joint_estimate` is paired with the `/arm/joint_target` of the same `stamp_ns`, and the
//! distance of the estimated tip (`tip`) to the planned one (`tip_target`) is summed up for the
//! whole mission and per mission segment (the target's `segment`).
//!
//! Pairing works in bounded memory whatever the order of the two streams in the file: the
//! [`PAIR_WINDOW`] latest targets are kept by stamp, and so are the latest estimates still
//! waiting for their target (a late planner records its target after the estimate of the same
//! tick). An estimate whose target never comes within the window is counted as unmatched.

use std::collections::hash_map::Entry;
use std::collections::{HashMap, VecDeque};
use std::hash::{BuildHasherDefault, Hasher};

use crate::histogram::Histogram;

/// Targets kept for pairing, and estimates kept waiting for their target (each).
pub(crate) const PAIR_WINDOW: usize = 4096;
/// Mission segments with figures of their own (segments 0 … 63); pairs of later segments count
/// for the whole mission only.
pub(crate) const MAX_SEGMENTS: usize = 64;
/// The histograms count tracking errors in units of this many mm (1 nm).
const HISTOGRAM_UNIT_MM: f64 = 1e-6;

/// Hashes a stamp (ns) for the window's table, which picks a slot from the low bits of the hash
/// and tells the keys of a group of slots apart by its top 7 bits. The low bits are the stamp in
/// units of 2²⁰ ns (1.05 ms), so that neighbouring ticks sit in neighbouring slots and a pass
/// over the mission walks the table in order instead of all over it; the top bits are those of
/// the stamp times an odd constant. Any hash is correct; this one is fast.
#[derive(Debug, Default, Clone, Copy)]
struct StampHasher(u64);

impl Hasher for StampHasher {
    fn finish(&self) -> u64 {
        self.0
    }

    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.write_u64(self.0.rotate_left(8) ^ u64::from(b));
        }
    }

    #[inline]
    fn write_u64(&mut self, stamp: u64) {
        const TOP: u64 = 0x7f << 57;
        let mixed = stamp.wrapping_mul(0x9e37_79b9_7f4a_7c15);
        self.0 = ((stamp >> 20) & !TOP) | (mixed & TOP);
    }
}

/// A map from stamps to values that keeps the latest `capacity` insertions: inserting into a
/// full window drops the oldest entry. All its memory is taken when it is made; nothing is
/// allocated per insertion.
#[derive(Debug)]
pub(crate) struct Window<V> {
    /// Stamp → (insertion number, value).
    map: HashMap<u64, (u64, V), BuildHasherDefault<StampHasher>>,
    /// (stamp, insertion number), oldest first; an entry no longer in `map` under the same
    /// number was taken or replaced since.
    order: VecDeque<(u64, u64)>,
    inserted: u64,
    capacity: usize,
}

impl<V> Window<V> {
    pub(crate) fn new(capacity: usize) -> Self {
        let capacity = capacity.max(1);
        Window {
            // Twice the entries ever held, so that the table's deleted slots are reclaimed in
            // place instead of growing it.
            map: HashMap::with_capacity_and_hasher(2 * capacity, BuildHasherDefault::default()),
            order: VecDeque::with_capacity(capacity),
            inserted: 0,
            capacity,
        }
    }

    pub(crate) fn get(&self, stamp: u64) -> Option<&V> {
        self.map.get(&stamp).map(|(_, v)| v)
    }

    pub(crate) fn take(&mut self, stamp: u64) -> Option<V> {
        if self.map.is_empty() {
            return None;
        }
        self.map.remove(&stamp).map(|(_, v)| v)
    }

    /// Keeps `value` under `stamp`; how many values were dropped for it (the oldest one when
    /// the window is full, one of the same stamp).
    pub(crate) fn insert(&mut self, stamp: u64, value: V) -> u64 {
        let mut dropped = 0;
        if self.order.len() >= self.capacity {
            if let Some((old, n)) = self.order.pop_front() {
                if let Entry::Occupied(e) = self.map.entry(old) {
                    if e.get().0 == n {
                        e.remove();
                        dropped += 1;
                    }
                }
            }
        }
        self.inserted += 1;
        if self.map.insert(stamp, (self.inserted, value)).is_some() {
            dropped += 1;
        }
        self.order.push_back((stamp, self.inserted));
        dropped
    }

    pub(crate) fn len(&self) -> usize {
        self.map.len()
    }
}

/// Errors of one part of the mission (mm): the largest, the sum of squares, a histogram.
#[derive(Debug)]
pub(crate) struct ErrorAcc {
    /// (error mm, publish time ns) of the first largest.
    pub(crate) max: Option<(f64, u64)>,
    pub(crate) sum_sq: f64,
    pub(crate) n: u64,
    histogram: Histogram,
}

impl ErrorAcc {
    fn new() -> Self {
        ErrorAcc {
            max: None,
            sum_sq: 0.0,
            n: 0,
            histogram: Histogram::new(),
        }
    }

    fn take(&mut self, mm: f64, t: u64) {
        if self.max.is_none_or(|(m, _)| mm > m) {
            self.max = Some((mm, t));
        }
        self.sum_sq += mm * mm;
        self.n += 1;
        // Saturates for an absurd error; the largest is kept exactly above.
        self.histogram
            .record((mm / HISTOGRAM_UNIT_MM).round() as u64);
    }

    pub(crate) fn rms(&self) -> f64 {
        (self.sum_sq / self.n as f64).sqrt()
    }

    /// The 99th percentile (mm), from the histogram (within 0.4 %, 1 nm below 256 nm), never
    /// above the exact largest.
    pub(crate) fn p99(&self) -> Option<f64> {
        let p = self.histogram.quantile(0.99)? as f64 * HISTOGRAM_UNIT_MM;
        Some(self.max.map_or(p, |(m, _)| p.min(m)))
    }
}

/// What is kept of a target until its estimate comes.
#[derive(Debug, Clone, Copy)]
struct Planned {
    tip: [f64; 3],
    segment: u32,
}

/// What is kept of an estimate until its target comes.
#[derive(Debug, Clone, Copy)]
struct Measured {
    tip: [f64; 3],
    t: u64,
}

/// Pairs estimates with targets and sums up the errors (see the module docs).
#[derive(Debug)]
pub(crate) struct Tracking {
    targets: Window<Planned>,
    waiting: Window<Measured>,
    /// The whole mission.
    pub(crate) all: ErrorAcc,
    /// Slot per segment index, made when its first pair comes.
    pub(crate) segments: Vec<Option<ErrorAcc>>,
    /// Estimates dropped from the window without a target.
    unmatched: u64,
    /// Pairs with a non-finite tip or target.
    pub(crate) non_finite: u64,
}

impl Tracking {
    pub(crate) fn new() -> Self {
        Tracking {
            targets: Window::new(PAIR_WINDOW),
            waiting: Window::new(PAIR_WINDOW),
            all: ErrorAcc::new(),
            segments: Vec::new(),
            unmatched: 0,
            non_finite: 0,
        }
    }

    /// A target: planned tip (m) at mission time `stamp` (ns), in mission segment `segment`.
    pub(crate) fn target(&mut self, stamp: u64, tip: [f64; 3], segment: u32) {
        let planned = Planned { tip, segment };
        if let Some(m) = self.waiting.take(stamp) {
            self.pair(planned, m);
        }
        self.targets.insert(stamp, planned);
    }

    /// An estimate: estimated tip (m) at mission time `stamp` (ns), published at `t` (ns).
    pub(crate) fn estimate(&mut self, stamp: u64, tip: [f64; 3], t: u64) {
        let measured = Measured { tip, t };
        match self.targets.get(stamp) {
            Some(&planned) => self.pair(planned, measured),
            None => self.unmatched += self.waiting.insert(stamp, measured),
        }
    }

    fn pair(&mut self, planned: Planned, measured: Measured) {
        let d: f64 = (0..3)
            .map(|i| (measured.tip[i] - planned.tip[i]).powi(2))
            .sum();
        let mm = d.sqrt() * 1e3;
        if !mm.is_finite() {
            self.non_finite += 1;
            return;
        }
        self.all.take(mm, measured.t);
        let s = planned.segment as usize;
        if s < MAX_SEGMENTS {
            if self.segments.len() <= s {
                self.segments.resize_with(s + 1, || None);
            }
            self.segments[s]
                .get_or_insert_with(ErrorAcc::new)
                .take(mm, measured.t);
        }
    }

    /// Estimates without a target of their stamp: dropped from the window, or still waiting.
    pub(crate) fn unmatched(&self) -> u64 {
        self.unmatched + self.waiting.len() as u64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_window_keeps_the_latest_insertions() {
        let mut w = Window::new(3);
        for k in 0..3u64 {
            assert_eq!(w.insert(k * 1_000_000, k), 0);
        }
        assert_eq!(w.insert(3_000_000, 3), 1, "the oldest goes");
        assert_eq!(w.get(0), None);
        assert_eq!(w.get(1_000_000), Some(&1));
        // A value taken out leaves a stale place in the order, which is not counted as dropped.
        assert_eq!(w.take(1_000_000), Some(1));
        assert_eq!(w.insert(4_000_000, 4), 0);
        assert_eq!(w.len(), 3);
        // The same stamp again replaces its value.
        assert_eq!(w.insert(4_000_000, 5), 2, "the oldest and the replaced one");
        assert_eq!(w.get(4_000_000), Some(&5));
        assert_eq!(w.len(), 2);
    }

    #[test]
    fn a_window_does_not_grow_its_table() {
        let mut w = Window::new(PAIR_WINDOW);
        let buckets = w.map.capacity();
        for k in 0..20 * PAIR_WINDOW as u64 {
            w.insert(k * 1_000_000, k);
            if k % 3 == 0 {
                w.take(k * 1_000_000);
            }
        }
        assert_eq!(w.map.capacity(), buckets);
        assert!(w.len() <= PAIR_WINDOW);
    }

    #[test]
    fn estimates_pair_with_the_target_of_their_stamp_in_either_order() {
        let mut t = Tracking::new();
        let at = |k: u64| k * 1_000_000;
        // Target 0 before its estimate; estimates 1 and 2 before theirs; 3 never gets one.
        t.target(at(0), [1.0, 0.0, 0.0], 0);
        t.estimate(at(0), [1.0, 0.003, 0.004], at(0));
        t.estimate(at(1), [1.0, 0.0, 0.001], at(1));
        t.estimate(at(2), [1.0, 0.0, 0.0], at(2));
        t.estimate(at(3), [0.0, 0.0, 0.0], at(3));
        t.target(at(2), [1.0, 0.0, 0.002], 1);
        t.target(at(1), [1.0, 0.0, 0.0], 1);
        assert_eq!(t.all.n, 3);
        assert_eq!(t.all.max, Some((5.0, at(0))));
        assert_eq!(t.unmatched(), 1);
        let seg1 = t.segments[1].as_ref().unwrap();
        assert_eq!((seg1.n, seg1.max), (2, Some((2.0, at(2)))));
        assert!((seg1.rms() - (2.5f64).sqrt()).abs() < 1e-12);
        assert!((t.all.rms() - (30.0f64 / 3.0).sqrt()).abs() < 1e-12);
    }
}
