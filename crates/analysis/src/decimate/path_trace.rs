//! A point in space over mission time: each bucket's earliest point, and the last one.

use super::buckets::Buckets;
use super::drawable;

/// Buckets of a [`PathTrace`]: a path has at most one more point.
pub const PATH_BUCKETS: usize = 4096;

/// A point in space over mission time, decimated to the earliest point of each of at most
/// [`PATH_BUCKETS`] buckets, and the last point ([`crate::decimate`]).
#[derive(Debug, Clone)]
pub struct PathTrace {
    buckets: Buckets<Option<(u64, [f64; 3])>>,
    last: Option<(u64, [f64; 3])>,
    skipped: u64,
}

impl PathTrace {
    /// An empty path in at most `buckets` buckets.
    pub fn new(buckets: usize) -> Self {
        PathTrace {
            buckets: Buckets::new(buckets, 1, |a, b| a.or(b)),
            last: None,
            skipped: 0,
        }
    }

    /// Takes the point `p` at `t_ns` (ns of mission time); one with a coordinate that is NaN,
    /// infinite or beyond ±[`MAX_MAGNITUDE`](super::MAX_MAGNITUDE) is skipped and counted.
    pub fn push(&mut self, t_ns: u64, p: [f64; 3]) {
        if !p.iter().all(|&v| drawable(v)) {
            self.skipped += 1;
            return;
        }
        let cell = &mut self.buckets.at(t_ns)[0];
        if cell.is_none_or(|(t, _)| t_ns < t) {
            *cell = Some((t_ns, p));
        }
        if self.last.is_none_or(|(t, _)| t_ns >= t) {
            self.last = Some((t_ns, p));
        }
    }

    /// Points skipped for a coordinate that is NaN, infinite or beyond
    /// ±[`MAX_MAGNITUDE`](super::MAX_MAGNITUDE).
    pub fn skipped(&self) -> u64 {
        self.skipped
    }

    /// The path in time order: each bucket's earliest point, then the last point.
    pub fn points(&self) -> Vec<[f64; 3]> {
        let mut out: Vec<(u64, [f64; 3])> = self.buckets.buckets().filter_map(|c| c[0]).collect();
        if let Some(last) = self.last {
            if out.last().is_none_or(|&(t, _)| t < last.0) {
                out.push(last);
            }
        }
        out.into_iter().map(|(_, p)| p).collect()
    }
}
