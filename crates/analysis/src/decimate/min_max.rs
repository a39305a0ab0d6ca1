//! The least and the greatest value of a bucket, with their instants.

/// The least and the greatest value seen in a bucket, with their instants (ns).
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct MinMax {
    /// Values seen (0: the other fields mean nothing).
    pub(crate) n: u64,
    /// The least value and when (ns).
    pub(crate) min: f64,
    pub(crate) t_min: u64,
    /// The greatest value and when (ns).
    pub(crate) max: f64,
    pub(crate) t_max: u64,
}

impl MinMax {
    /// Takes value `v` at `t` (ns).
    pub(crate) fn add(&mut self, t: u64, v: f64) {
        if self.n == 0 {
            *self = MinMax {
                n: 1,
                min: v,
                t_min: t,
                max: v,
                t_max: t,
            };
            return;
        }
        self.n += 1;
        // The earlier one stays on a tie (samples come in file order).
        if v < self.min || (v == self.min && t < self.t_min) {
            (self.min, self.t_min) = (v, t);
        }
        if v > self.max || (v == self.max && t < self.t_max) {
            (self.max, self.t_max) = (v, t);
        }
    }

    /// Both buckets as one: `a` the earlier, `b` the later (the earlier extreme stays on a tie).
    pub(crate) fn merge(a: MinMax, b: MinMax) -> MinMax {
        if a.n == 0 {
            return b;
        }
        if b.n == 0 {
            return a;
        }
        let (min, t_min) = if b.min < a.min {
            (b.min, b.t_min)
        } else {
            (a.min, a.t_min)
        };
        let (max, t_max) = if b.max > a.max {
            (b.max, b.t_max)
        } else {
            (a.max, a.t_max)
        };
        MinMax {
            n: a.n.saturating_add(b.n),
            min,
            t_min,
            max,
            t_max,
        }
    }
}
