//! Latencies counted in log-spaced bins, for drawing how many samples took how long.
//!
//! The bins are for the eye: a tenth of a decade each, so bars of equal width on a logarithmic
//! axis. The percentiles are not taken from them but from the analysis' own
//! [`Histogram`](crate::histogram::Histogram) of the same latencies (the report's
//! `latency_us`), which is finer.

/// Bins per decade of a [`LatencyBins`].
pub const BINS_PER_DECADE: usize = 10;
/// The bins span 10^LOG_LOW … 10^LOG_HIGH µs (0.1 µs … 100 s).
const LOG_LOW: i32 = -1;
const LOG_HIGH: i32 = 8;
const LATENCY_BINS: usize = (LOG_HIGH - LOG_LOW) as usize * BINS_PER_DECADE;

/// Latencies (µs) counted in log-spaced bins, [`BINS_PER_DECADE`] a decade from 0.1 µs to
/// 100 s, with what falls outside.
#[derive(Debug, Clone)]
pub struct LatencyBins {
    counts: [u64; LATENCY_BINS],
    /// Below the first bin (under 0.1 µs, zero included).
    below: u64,
    /// At or above the last bin's end.
    above: u64,
    /// Negative latencies (a clock step): not binned.
    negative: u64,
}

impl Default for LatencyBins {
    fn default() -> Self {
        LatencyBins {
            counts: [0; LATENCY_BINS],
            below: 0,
            above: 0,
            negative: 0,
        }
    }
}

impl LatencyBins {
    /// The lower edge of bin `i` (µs).
    pub fn edge_us(i: usize) -> f64 {
        10f64.powf(LOG_LOW as f64 + i as f64 / BINS_PER_DECADE as f64)
    }

    /// Counts one latency of `ns` nanoseconds (negative: counted apart).
    pub fn record(&mut self, ns: i128) {
        if ns < 0 {
            self.negative += 1;
            return;
        }
        let ns = u64::try_from(ns).unwrap_or(u64::MAX);
        let us = ns as f64 / 1e3;
        let pos = (us.log10() - LOG_LOW as f64) * BINS_PER_DECADE as f64;
        if pos.is_nan() || pos < 0.0 {
            // log10(0) is −∞: zero and anything below the first edge.
            self.below += 1;
        } else if pos >= LATENCY_BINS as f64 {
            self.above += 1;
        } else {
            let mut i = pos as usize;
            // Rounding at an edge: keep `edge(i) <= us < edge(i + 1)`.
            if i + 1 < LATENCY_BINS && us >= Self::edge_us(i + 1) {
                i += 1;
            } else if i > 0 && us < Self::edge_us(i) {
                i -= 1;
            }
            self.counts[i] += 1;
        }
    }

    /// The non-empty bins: (lower edge µs, upper edge µs, count).
    pub fn bins(&self) -> Vec<(f64, f64, u64)> {
        (0..LATENCY_BINS)
            .filter(|&i| self.counts[i] > 0)
            .map(|i| (Self::edge_us(i), Self::edge_us(i + 1), self.counts[i]))
            .collect()
    }

    /// Latencies counted: binned, outside the bins and negative.
    pub fn len(&self) -> u64 {
        self.counts.iter().sum::<u64>() + self.below + self.above + self.negative
    }

    /// Whether nothing was counted.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Latencies under 0.1 µs (zero included): not in a bin.
    pub fn below(&self) -> u64 {
        self.below
    }

    /// Latencies of 100 s or more: not in a bin.
    pub fn above(&self) -> u64 {
        self.above
    }

    /// Negative latencies (a clock step): not in a bin.
    pub fn negative(&self) -> u64 {
        self.negative
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn latency_bins_are_log_spaced_and_count_everything() {
        let mut l = LatencyBins::default();
        for us in [0.0, 0.05, 1.0, 9.99, 10.0, 100.0, 12_345.0, 1e9] {
            l.record((us * 1e3) as i128);
        }
        l.record(-5);
        assert_eq!(l.len(), 9);
        assert_eq!((l.below, l.above, l.negative), (2, 1, 1));
        let bins = l.bins();
        let total: u64 = bins.iter().map(|b| b.2).sum();
        assert_eq!(total, 5);
        for (a, b, _) in &bins {
            assert!((b / a - 10f64.powf(0.1)).abs() < 1e-9);
        }
        // 10 µs starts a bin; 9.99 µs is in the one before.
        assert!(bins.iter().any(|&(a, _, _)| (a - 10.0).abs() < 1e-9));
        assert!(bins
            .iter()
            .any(|&(a, b, _)| a <= 9.99 && 9.99 < b && b <= 10.0 + 1e-9));
    }
}
