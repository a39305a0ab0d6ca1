//! [`PerStream`]: one value per [`Stream`], indexed by the stream, in place of arrays sized by
//! hand.

use core::ops::{Index, IndexMut};

use crate::Stream;

/// One `T` per stream, in [`Stream::ALL`]'s order, indexed by [`Stream`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct PerStream<T>([T; Stream::COUNT]);

impl<T> PerStream<T> {
    /// The values in [`Stream::ALL`]'s order.
    pub const fn new(values: [T; Stream::COUNT]) -> PerStream<T> {
        PerStream(values)
    }

    /// A value per stream, `f` called for each in [`Stream::ALL`]'s order.
    pub fn from_fn(mut f: impl FnMut(Stream) -> T) -> PerStream<T> {
        PerStream(core::array::from_fn(|i| f(Stream::ALL[i])))
    }

    /// Each stream with its value, in [`Stream::ALL`]'s order.
    pub fn iter(&self) -> impl Iterator<Item = (Stream, &T)> {
        Stream::ALL.into_iter().zip(self.0.iter())
    }

    /// Each stream with its value, mutable, in [`Stream::ALL`]'s order.
    pub fn iter_mut(&mut self) -> impl Iterator<Item = (Stream, &mut T)> {
        Stream::ALL.into_iter().zip(self.0.iter_mut())
    }

    /// The values, in [`Stream::ALL`]'s order.
    pub fn values(&self) -> &[T] {
        &self.0
    }

    /// A new table of `f` of each stream and its value.
    pub fn map<U>(self, mut f: impl FnMut(Stream, T) -> U) -> PerStream<U> {
        let mut streams = Stream::ALL.into_iter();
        PerStream(
            self.0
                .map(|v| f(streams.next().expect("one per stream"), v)),
        )
    }
}

impl<T> IntoIterator for PerStream<T> {
    type Item = T;
    type IntoIter = core::array::IntoIter<T, { Stream::COUNT }>;
    /// The values, in [`Stream::ALL`]'s order.
    fn into_iter(self) -> Self::IntoIter {
        self.0.into_iter()
    }
}

impl<T: Default> Default for PerStream<T> {
    fn default() -> Self {
        PerStream::from_fn(|_| T::default())
    }
}

impl<T> Index<Stream> for PerStream<T> {
    type Output = T;
    fn index(&self, s: Stream) -> &T {
        &self.0[s.index()]
    }
}

impl<T> IndexMut<Stream> for PerStream<T> {
    fn index_mut(&mut self, s: Stream) -> &mut T {
        &mut self.0[s.index()]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_slot_per_stream_indexed_by_the_stream() {
        let mut t = PerStream::from_fn(|s| s.topic().len());
        assert_eq!(t[Stream::Status], "/arm/status".len());
        t[Stream::JointTarget] = 0;
        let seen: Vec<(Stream, usize)> = t.iter().map(|(s, v)| (s, *v)).collect();
        assert_eq!(seen.len(), Stream::COUNT);
        assert_eq!(seen[0], (Stream::JointTarget, 0));
        assert_eq!(
            t.map(|s, v| (s, v))[Stream::CableState].0,
            Stream::CableState
        );
        assert_eq!(PerStream::<u8>::default().values(), &[0; Stream::COUNT]);
    }
}
