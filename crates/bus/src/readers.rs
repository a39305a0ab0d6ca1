//! Readers and reader counts of any stream, for code that handles every stream alike: the
//! monitor and recorder ([`crate::Bus::observe_all`]) and the launcher's wait for readers
//! ([`crate::Bus::reader_probes`]).

use crate::{Listens, PerStream, Publisher, Sample, Subscriber};

/// A reader of any stream, its samples handed out as [`crate::Decoded`]
/// ([`crate::Bus::observe_all`]).
pub trait AnyReader: Listens {
    /// The oldest unread sample, if any.
    fn try_recv_any(&self) -> Option<crate::Decoded>;
    /// The oldest unread sample with the id of its publisher, if any (a receive error is
    /// counted as [`AnyReader::try_recv_any`] counts it).
    fn try_recv_with_origin(&self) -> Option<(crate::Decoded, u128)>;
    /// Samples received so far.
    fn received(&self) -> u64;
    /// Samples lost so far (gaps in `seq`).
    fn gaps(&self) -> u64;
}

impl<T: Sample> AnyReader for Subscriber<T>
where
    crate::Decoded: From<T>,
{
    fn try_recv_any(&self) -> Option<crate::Decoded> {
        self.try_recv().map(crate::Decoded::from)
    }
    fn try_recv_with_origin(&self) -> Option<(crate::Decoded, u128)> {
        match self.recv_with_origin() {
            Ok(s) => s.map(|(v, id)| (crate::Decoded::from(v), id)),
            Err(_) => {
                self.count_error();
                None
            }
        }
    }
    fn received(&self) -> u64 {
        Subscriber::received(self)
    }
    fn gaps(&self) -> u64 {
        Subscriber::gaps(self)
    }
}

/// A publisher whose readers can be counted, whatever its sample type.
pub trait CountsReaders {
    /// How many readers its stream has now.
    fn readers(&self) -> usize;
}

impl<T: Sample> CountsReaders for Publisher<T> {
    fn readers(&self) -> usize {
        self.subscribers()
    }
}

/// A publisher of any stream, handed samples as [`crate::Decoded`]
/// ([`crate::Bus::publisher_any`]).
pub trait AnyPublisher: CountsReaders {
    /// Sends a copy of `sample` with this publisher's `seq` and `publish_time` (the rest as it
    /// is); an error if it is another stream's.
    fn send_any(&mut self, sample: &crate::Decoded) -> Result<u64, crate::BusError>;
    /// Sends `sample` exactly as it is ([`Publisher::relay`]); an error if it is another
    /// stream's.
    fn relay_any(&mut self, sample: &crate::Decoded) -> Result<u64, crate::BusError>;
    /// This publisher's id ([`Publisher::id`]).
    fn id(&self) -> u128;
}

/// One idle publisher per stream ([`crate::Bus::reader_probes`]), to count readers.
pub struct ReaderProbes(pub(crate) PerStream<Box<dyn CountsReaders>>);

impl ReaderProbes {
    /// How many readers each stream has now.
    pub fn readers(&self) -> PerStream<usize> {
        PerStream::from_fn(|s| self.0[s].readers())
    }
}
