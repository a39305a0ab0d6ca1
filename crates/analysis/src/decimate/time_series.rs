//! Several channels over mission time, each bucket keeping every channel's extremes.

use super::buckets::Buckets;
use super::drawable;
use super::min_max::MinMax;

/// Buckets of a [`TimeSeries`]: a line has at most twice as many points.
pub const SERIES_BUCKETS: usize = 1024;

/// An extreme of a [`TimeSeries`]: the value, its channel (0-based) and when (s).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Extreme {
    /// The value (the series' unit).
    pub value: f64,
    /// Its channel, 0-based.
    pub channel: usize,
    /// When (s of mission time).
    pub t_s: f64,
}

/// Several channels sampled together over mission time, decimated to at most
/// [`SERIES_BUCKETS`] buckets that keep each channel's least and greatest value
/// ([`crate::decimate`]).
#[derive(Debug, Clone)]
pub struct TimeSeries {
    buckets: Buckets<MinMax>,
    samples: u64,
    skipped: u64,
}

impl TimeSeries {
    /// An empty series of `channels` channels in at most `buckets` buckets.
    pub fn new(channels: usize, buckets: usize) -> Self {
        TimeSeries {
            buckets: Buckets::new(buckets, channels.max(1), MinMax::merge),
            samples: 0,
            skipped: 0,
        }
    }

    /// Takes one sample at `t_ns` (ns of mission time): one value per channel, extra values
    /// ignored; a value that is NaN, infinite or beyond
    /// ±[`MAX_MAGNITUDE`](super::MAX_MAGNITUDE) is skipped and counted.
    pub fn push(&mut self, t_ns: u64, values: &[f64]) {
        self.samples += 1;
        let cells = self.buckets.at(t_ns);
        for (cell, &v) in cells.iter_mut().zip(values) {
            if drawable(v) {
                cell.add(t_ns, v);
            } else {
                self.skipped += 1;
            }
        }
    }

    /// Samples taken.
    pub fn samples(&self) -> u64 {
        self.samples
    }

    /// Values skipped for being NaN, infinite or beyond
    /// ±[`MAX_MAGNITUDE`](super::MAX_MAGNITUDE).
    pub fn skipped(&self) -> u64 {
        self.skipped
    }

    /// Width of a bucket now (s).
    pub fn bucket_s(&self) -> f64 {
        self.buckets.width_ns() as f64 / 1e9
    }

    /// The line of `channel`: per bucket its least and greatest value at their instants, in
    /// time order, as (s of mission time, value); at most 2 × the bucket count points.
    pub fn points(&self, channel: usize) -> Vec<(f64, f64)> {
        let mut out = Vec::new();
        if channel >= self.buckets.stride() {
            return out;
        }
        for cells in self.buckets.buckets() {
            let c = cells[channel];
            if c.n == 0 {
                continue;
            }
            let lo = (c.t_min as f64 / 1e9, c.min);
            let hi = (c.t_max as f64 / 1e9, c.max);
            if c.t_min == c.t_max {
                out.push(lo);
                if c.max != c.min {
                    out.push(hi);
                }
            } else if c.t_min < c.t_max {
                out.extend([lo, hi]);
            } else {
                out.extend([hi, lo]);
            }
        }
        out
    }

    /// The least and the greatest value over every channel (the first in time, the lowest
    /// channel on a tie); `None` without a finite value.
    pub fn extremes(&self) -> Option<(Extreme, Extreme)> {
        let mut lo: Option<(f64, u64, usize)> = None;
        let mut hi: Option<(f64, u64, usize)> = None;
        for cells in self.buckets.buckets() {
            for (ch, c) in cells.iter().enumerate() {
                if c.n == 0 {
                    continue;
                }
                if lo.is_none_or(|(v, t, _)| c.min < v || (c.min == v && c.t_min < t)) {
                    lo = Some((c.min, c.t_min, ch));
                }
                if hi.is_none_or(|(v, t, _)| c.max > v || (c.max == v && c.t_max < t)) {
                    hi = Some((c.max, c.t_max, ch));
                }
            }
        }
        let ex = |(value, t, channel): (f64, u64, usize)| Extreme {
            value,
            channel,
            t_s: t as f64 / 1e9,
        };
        Some((ex(lo?), ex(hi?)))
    }
}
