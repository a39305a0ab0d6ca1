//! Decimation: series over mission time (the message's publish time, the sample's `stamp_ns`)
//! kept in memory bounded whatever the size of the file, for figures a person reads at a glance.
//!
//! - [`TimeSeries`]: at most [`SERIES_BUCKETS`] buckets of equal width starting at t = 0, each
//!   holding the least and the greatest value of every channel with their instants; when a
//!   sample falls beyond the last bucket, neighbours merge in pairs and the width doubles. A
//!   line through each bucket's extremes in time order has at most 2 × [`SERIES_BUCKETS`]
//!   points and keeps every peak exactly.
//! - [`PathTrace`]: the earliest point of each of at most [`PATH_BUCKETS`] buckets, and the last
//!   point, for a path in space.
//!
//! Values that are not finite or lie beyond ±[`MAX_MAGNITUDE`] are skipped and counted.

mod buckets;
mod min_max;
mod path_trace;
mod time_series;

pub use path_trace::{PathTrace, PATH_BUCKETS};
pub use time_series::{Extreme, TimeSeries, SERIES_BUCKETS};

/// Values beyond ± this (in the plot's unit) are skipped like NaN: no axis can hold them.
pub const MAX_MAGNITUDE: f64 = 1e12;

/// Whether `v` can be drawn: finite and within ±[`MAX_MAGNITUDE`].
fn drawable(v: f64) -> bool {
    v.is_finite() && v.abs() <= MAX_MAGNITUDE
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::BTreeMap;

    /// A deterministic wiggle with one spike: the spike must survive decimation.
    fn wiggle(i: u64) -> f64 {
        ((i as f64) * 0.37).sin() * 10.0
    }

    #[test]
    fn a_series_has_bounded_points_whatever_its_length() {
        let mut s = TimeSeries::new(2, 64);
        // 1 kHz for 1000 s: a million samples.
        for i in 0..1_000_000u64 {
            s.push(i * 1_000_000, &[wiggle(i), -wiggle(i)]);
        }
        for ch in 0..2 {
            let p = s.points(ch);
            assert!(p.len() <= 128, "{} points", p.len());
            // Between half and all of the buckets hold data after the last merge.
            assert!(p.len() >= 64, "{} points", p.len());
            assert!(
                p.windows(2).all(|w| w[0].0 <= w[1].0),
                "points in time order"
            );
        }
        assert_eq!(s.samples(), 1_000_000);
        assert!(s.bucket_s() >= 1000.0 / 64.0 && s.bucket_s() <= 2.0 * 1000.0 / 64.0);
    }

    #[test]
    fn decimation_keeps_the_least_and_the_greatest_value_and_their_instants() {
        let mut s = TimeSeries::new(3, 16);
        let n = 100_000u64;
        for i in 0..n {
            let t = i * 1_000_000;
            let spike = match i {
                31_337 => 500.0,
                77_001 => -400.0,
                _ => 0.0,
            };
            s.push(t, &[wiggle(i) + spike, 1.0, f64::NAN]);
        }
        let p = s.points(0);
        assert!(p.len() <= 32);
        let max = p
            .iter()
            .copied()
            .fold((0.0, f64::MIN), |a, b| if b.1 > a.1 { b } else { a });
        let min = p
            .iter()
            .copied()
            .fold((0.0, f64::MAX), |a, b| if b.1 < a.1 { b } else { a });
        assert_eq!(max, (31.337, wiggle(31_337) + 500.0));
        assert_eq!(min, (77.001, wiggle(77_001) - 400.0));
        // Per bucket, exactly the bucket's extremes: compare with a direct pass.
        let width = (s.bucket_s() * 1e9) as u64;
        let mut direct: BTreeMap<u64, (f64, f64)> = BTreeMap::new();
        for i in 0..n {
            let t = i * 1_000_000;
            let v = s_value(i);
            let e = direct.entry(t / width).or_insert((v, v));
            e.0 = e.0.min(v);
            e.1 = e.1.max(v);
        }
        for (k, (lo, hi)) in direct {
            let in_bucket: Vec<f64> = p
                .iter()
                .filter(|(t, _)| ((t * 1e9).round() as u64) / width == k)
                .map(|x| x.1)
                .collect();
            assert!(
                in_bucket.contains(&lo) && in_bucket.contains(&hi),
                "bucket {k}"
            );
        }
        // A constant channel: one point per bucket; the NaN channel: nothing, all counted.
        assert!(s.points(1).len() <= 16);
        assert!(s.points(1).iter().all(|p| p.1 == 1.0));
        assert!(s.points(2).is_empty());
        assert_eq!(s.skipped(), n);
        let (lo, hi) = s.extremes().unwrap();
        assert_eq!((lo.channel, lo.t_s), (0, 77.001));
        assert_eq!((hi.channel, hi.t_s), (0, 31.337));

        fn s_value(i: u64) -> f64 {
            wiggle(i)
                + match i {
                    31_337 => 500.0,
                    77_001 => -400.0,
                    _ => 0.0,
                }
        }
    }

    #[test]
    fn empty_and_odd_input_gives_no_points_and_no_panic() {
        let s = TimeSeries::new(20, SERIES_BUCKETS);
        assert!(s.points(0).is_empty() && s.points(99).is_empty());
        assert!(s.extremes().is_none());
        let mut s = TimeSeries::new(1, 4);
        s.push(u64::MAX, &[1.0]);
        s.push(0, &[f64::INFINITY]);
        s.push(0, &[]);
        assert_eq!(s.points(0).len(), 1);
        assert_eq!(s.skipped(), 1);
        let mut p = PathTrace::new(4);
        p.push(5, [f64::NAN, 0.0, 0.0]);
        assert!(p.points().is_empty());
        assert_eq!(p.skipped(), 1);
    }

    #[test]
    fn a_path_keeps_each_buckets_first_point_and_the_last() {
        let mut p = PathTrace::new(8);
        for i in 0..10_000u64 {
            p.push(i * 1_000_000, [i as f64, 0.0, 0.0]);
        }
        let pts = p.points();
        assert!(pts.len() <= 9, "{}", pts.len());
        assert_eq!(pts[0], [0.0, 0.0, 0.0]);
        assert_eq!(*pts.last().unwrap(), [9999.0, 0.0, 0.0]);
        assert!(pts.windows(2).all(|w| w[0][0] < w[1][0]));
    }
}
