//! Equal-width buckets of mission time that merge in pairs as the run grows.

/// Width of a bucket before the first merge (ns); it doubles at each merge.
const FIRST_WIDTH_NS: u64 = 1_000;

/// Cells of equal-width buckets of mission time from t = 0, `stride` cells a bucket, at most
/// `count` buckets: a sample beyond the last bucket merges neighbours in pairs (doubling the
/// width) until it fits, so the memory is `count × stride` cells whatever the duration.
#[derive(Debug, Clone)]
pub(crate) struct Buckets<T> {
    width_ns: u64,
    count: usize,
    stride: usize,
    cells: Vec<T>,
    /// Merges an earlier cell with the next later one.
    merge: fn(T, T) -> T,
}

impl<T: Copy + Default> Buckets<T> {
    /// `count` is rounded up to an even number of at least 2.
    pub(crate) fn new(count: usize, stride: usize, merge: fn(T, T) -> T) -> Self {
        let count = count.max(2).next_multiple_of(2);
        Buckets {
            width_ns: FIRST_WIDTH_NS,
            count,
            stride,
            cells: vec![T::default(); count * stride],
            merge,
        }
    }

    /// The cells of the bucket holding `t_ns`, merging buckets first if it lies beyond them.
    pub(crate) fn at(&mut self, t_ns: u64) -> &mut [T] {
        while t_ns / self.width_ns >= self.count as u64 {
            self.coarsen();
        }
        let i = (t_ns / self.width_ns) as usize * self.stride;
        &mut self.cells[i..i + self.stride]
    }

    /// Merges buckets 2k and 2k+1 into k; the width doubles.
    fn coarsen(&mut self) {
        let (n, s) = (self.count, self.stride);
        for k in 0..n / 2 {
            for c in 0..s {
                let a = self.cells[2 * k * s + c];
                let b = self.cells[(2 * k + 1) * s + c];
                self.cells[k * s + c] = (self.merge)(a, b);
            }
        }
        for cell in &mut self.cells[n / 2 * s..] {
            *cell = T::default();
        }
        // Saturated, every instant falls in bucket 0: the loop in `at` ends.
        self.width_ns = self.width_ns.saturating_mul(2);
    }

    /// Width of a bucket now (ns).
    pub(crate) fn width_ns(&self) -> u64 {
        self.width_ns
    }

    /// Cells per bucket.
    pub(crate) fn stride(&self) -> usize {
        self.stride
    }

    /// The buckets in time order, each its `stride` cells.
    pub(crate) fn buckets(&self) -> std::slice::Chunks<'_, T> {
        self.cells.chunks(self.stride)
    }
}
