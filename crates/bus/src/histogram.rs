//! Percentiles over any number of values in fixed memory: a log-linear histogram of
//! non-negative integers (here latencies in ns), the one both the live monitor and the offline
//! analysis report percentiles from.
//!
//! Values below 256 have a bucket each (exact). Above, every power of two is split into 128
//! equal buckets, so a bucket is at most 1/128 of its lower bound wide; a percentile is
//! reported as the middle of its bucket, within 0.4 % of the exact value. The smallest and the
//! largest value are kept exactly, and percentiles are clamped to them.

/// Sub-buckets per power of two, as a power of two.
const SUB_BITS: u32 = 7;
/// Sub-buckets per power of two.
const SUB: u64 = 1 << SUB_BITS;
/// Values below this have a bucket each.
const EXACT: u64 = 2 * SUB;
/// Buckets for every `u64`: the exact ones, then 128 for each power of two from 2⁸ to 2⁶³.
const BUCKETS: usize = EXACT as usize + (64 - SUB_BITS as usize - 1) * SUB as usize;

/// A histogram of `u64` values (see the module docs). About 58 KiB whatever the count.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Histogram {
    counts: Box<[u64]>,
    n: u64,
    min: u64,
    max: u64,
}

impl Default for Histogram {
    fn default() -> Self {
        Self::new()
    }
}

/// The bucket of `v`.
fn index(v: u64) -> usize {
    if v < EXACT {
        return v as usize;
    }
    let top = 63 - v.leading_zeros(); // >= SUB_BITS + 1
    let shift = top - SUB_BITS;
    let sub = (v >> shift) - SUB;
    (EXACT + u64::from(top - SUB_BITS - 1) * SUB + sub) as usize
}

/// The smallest value and the width of bucket `i`.
fn bucket(i: usize) -> (u64, u64) {
    let i = i as u64;
    if i < EXACT {
        return (i, 1);
    }
    let k = (i - EXACT) / SUB;
    let sub = (i - EXACT) % SUB;
    let shift = k + 1;
    ((SUB + sub) << shift, 1 << shift)
}

impl Histogram {
    /// An empty histogram.
    pub fn new() -> Self {
        Histogram {
            counts: vec![0; BUCKETS].into_boxed_slice(),
            n: 0,
            min: u64::MAX,
            max: 0,
        }
    }

    /// Counts one value.
    pub fn record(&mut self, v: u64) {
        self.counts[index(v)] += 1;
        self.n += 1;
        self.min = self.min.min(v);
        self.max = self.max.max(v);
    }

    /// Values counted.
    pub fn len(&self) -> u64 {
        self.n
    }

    /// Whether nothing was counted.
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// The largest value counted (exact), `None` when empty.
    pub fn max(&self) -> Option<u64> {
        (self.n > 0).then_some(self.max)
    }

    /// The `p` quantile (`p` in 0..=1, e.g. 0.99): the value of rank ⌈p·n⌉ (at least 1) in
    /// ascending order, to the middle of its bucket; `None` when empty.
    pub fn quantile(&self, p: f64) -> Option<u64> {
        if self.n == 0 {
            return None;
        }
        let p = if p.is_nan() { 0.0 } else { p.clamp(0.0, 1.0) };
        let rank = ((p * self.n as f64).ceil() as u64).clamp(1, self.n);
        let mut seen = 0;
        for (i, &c) in self.counts.iter().enumerate() {
            seen += c;
            if seen >= rank {
                let (low, width) = bucket(i);
                let mid = low.saturating_add(width / 2);
                return Some(mid.clamp(self.min, self.max));
            }
        }
        Some(self.max)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn buckets_tile_the_whole_range() {
        assert_eq!(index(0), 0);
        assert_eq!(index(255), 255);
        assert_eq!(index(256), 256);
        assert_eq!(index(u64::MAX), BUCKETS - 1);
        let mut next = 0u64;
        for i in 0..BUCKETS {
            let (low, width) = bucket(i);
            assert_eq!(low, next, "bucket {i}");
            assert_eq!(index(low), i);
            assert_eq!(index(low + (width - 1)), i);
            assert!(width == 1 || width * SUB <= low, "bucket {i} too wide");
            next = low.wrapping_add(width);
        }
        assert_eq!(next, 0, "the last bucket ends at 2^64");
    }

    #[test]
    fn quantiles_are_within_half_a_bucket_of_the_exact_ones() {
        // A skewed, deterministic set: most values near 20 µs, a tail to 5 ms.
        let mut values = Vec::new();
        let mut x = 0x2545_f491_4f6c_dd1du64;
        for _ in 0..100_000 {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            let u = (x >> 11) as f64 / (1u64 << 53) as f64;
            values.push((20_000.0 / (1.0 - u).max(0.004)) as u64);
        }
        let mut h = Histogram::new();
        for &v in &values {
            h.record(v);
        }
        values.sort_unstable();
        for p in [0.0, 0.5, 0.9, 0.99, 0.999, 1.0] {
            let rank = ((p * values.len() as f64).ceil() as usize).clamp(1, values.len());
            let exact = values[rank - 1] as f64;
            let got = h.quantile(p).unwrap() as f64;
            assert!(
                (got - exact).abs() <= exact / 256.0 + 1.0,
                "p{p}: {got} vs {exact}"
            );
        }
        assert_eq!(h.max(), Some(*values.last().unwrap()));
        assert_eq!(h.len(), 100_000);
        assert_eq!(Histogram::new().quantile(0.5), None);
    }
}
