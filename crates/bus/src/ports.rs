//! The typed ports of a stream: a [`Publisher`] and a [`Subscriber`].

use core::cell::Cell;
use core::marker::PhantomData;
use std::sync::Arc;

use iceoryx2::identifiers::UniquePublisherId;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::ipc;

use crate::error::Cause;
use crate::run_files::Tidy;
use crate::samples::{Sample, Stream, Time};
use crate::BusError;

fn io_err(op: &'static str, stream: Stream, e: impl Into<Cause>) -> BusError {
    BusError::Io {
        op,
        stream,
        source: e.into(),
    }
}

/// Publishes `T` on its stream: numbers the samples, stamps the wall clock, sends and wakes the
/// subscribers' listeners.
///
/// Samples live in the publisher's shared memory: a subscriber that has not received (called
/// `try_recv`) since this publisher appeared loses its samples when the publisher is dropped.
/// A process that sends a last sample before exiting should give its readers time to take it.
pub struct Publisher<T: Sample> {
    service: iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, T, ()>,
    port: iceoryx2::port::publisher::Publisher<ipc::Service, T, ()>,
    notifier: Notifier<ipc::Service>,
    observer_notifier: Notifier<ipc::Service>,
    stream: Stream,
    next_seq: u64,
    /// Last: the run is tidied once the port is gone.
    _tidy: Arc<Tidy>,
}

impl<T: Sample> core::fmt::Debug for Publisher<T> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Publisher")
            .field("stream", &self.stream)
            .field("next_seq", &self.next_seq)
            .finish()
    }
}

impl<T: Sample> Publisher<T> {
    /// A publisher on `stream` from its ports: `notifier` wakes the control path's readers,
    /// `observer_notifier` the observers.
    pub(crate) fn new(
        service: iceoryx2::service::port_factory::publish_subscribe::PortFactory<
            ipc::Service,
            T,
            (),
        >,
        port: iceoryx2::port::publisher::Publisher<ipc::Service, T, ()>,
        notifier: Notifier<ipc::Service>,
        observer_notifier: Notifier<ipc::Service>,
        stream: Stream,
        tidy: Arc<Tidy>,
    ) -> Publisher<T> {
        Publisher {
            service,
            port,
            notifier,
            observer_notifier,
            stream,
            next_seq: 0,
            _tidy: tidy,
        }
    }

    /// Lets `fill` write a zeroed sample (everything but `seq` and `publish_time`, which are
    /// set afterwards), stamps it, copies it into a loaned slot of shared memory, sends it and
    /// notifies the listeners. Returns the sample's `seq` (0, 1, 2, … on this publisher).
    pub fn publish(&mut self, fill: impl FnOnce(&mut T)) -> Result<u64, BusError> {
        let seq = self.next_seq;
        // Filled on the stack, whose lines are this core's, and written to shared memory once:
        // the slot's lines were last read by the subscribers, on other cores.
        let mut value = T::zeroed();
        fill(&mut value);
        value.set_header(seq, Time::now());
        self.put(value)?;
        self.next_seq += 1;
        self.wake()?;
        Ok(seq)
    }

    /// Copies `value` into a loaned slot of shared memory and sends it.
    fn put(&mut self, value: T) -> Result<(), BusError> {
        let stream = self.stream;
        let sample = self
            .port
            .loan_uninit()
            .map_err(|e| io_err("loan", stream, e))?
            .write_payload(value);
        sample.send().map_err(|e| io_err("send", stream, e))?;
        Ok(())
    }

    /// Wakes the control path's readers, then the observers.
    fn wake(&self) -> Result<(), BusError> {
        let stream = self.stream;
        self.notifier
            .notify()
            .map_err(|e| io_err("notify", stream, e))?;
        self.observer_notifier
            .notify()
            .map_err(|e| io_err("notify", stream, e))?;
        Ok(())
    }

    /// How many subscribers the stream has now (of every process of the run), so a process can
    /// wait for its readers before it starts sending.
    pub fn subscribers(&self) -> usize {
        use iceoryx2::service::port_factory::PortFactory as _;
        self.service.dynamic_config().number_of_subscribers()
    }

    /// Sends a copy of `sample` with `seq` and `publish_time` set, then notifies; returns the seq.
    pub fn send(&mut self, sample: &T) -> Result<u64, BusError> {
        self.publish(|s| *s = *sample)
    }

    /// Sends `sample` exactly as it is, its `seq` and `publish_time` included, then notifies:
    /// for a bridge that republishes another host's samples, so that readers count that
    /// host's gaps and latency. Returns the sample's `seq`.
    pub fn relay(&mut self, sample: &T) -> Result<u64, BusError> {
        self.put(*sample)?;
        self.wake()?;
        Ok(sample.seq())
    }

    /// This publisher's id on the bus, as [`Subscriber::recv_with_origin`] gives it.
    pub fn id(&self) -> u128 {
        self.port.id().value()
    }

    /// The `seq` the next sample will get (= samples sent so far).
    pub fn next_seq(&self) -> u64 {
        self.next_seq
    }

    /// The stream published on.
    pub fn stream(&self) -> Stream {
        self.stream
    }

    /// Connects subscribers that appeared since the last send and delivers them the history
    /// (the latest sample). Sending does this too; a publisher that sends rarely should call it
    /// periodically so late subscribers are served.
    pub fn update_connections(&self) -> Result<(), BusError> {
        self.port
            .update_connections()
            .map_err(|e| io_err("update connections", self.stream, e))
    }
}

/// Publishers whose last seq a subscriber remembers, for gap counting.
const TRACKED: usize = 8;

/// Receives `T` from its stream by copy, counting samples and the gaps in their `seq`.
///
/// Gaps are counted per publisher: after the first sample seen from a publisher, every `seq`
/// skipped is one lost sample (a full buffer overwrote it). A `seq` that goes back (a restarted
/// publisher) starts over without counting.
pub struct Subscriber<T: Sample> {
    port: iceoryx2::port::subscriber::Subscriber<ipc::Service, T, ()>,
    listener: Listener<ipc::Service>,
    stream: Stream,
    last: Cell<[Option<(UniquePublisherId, u64)>; TRACKED]>,
    next_slot: Cell<usize>,
    received: Cell<u64>,
    gaps: Cell<u64>,
    errors: Cell<u64>,
    _t: PhantomData<T>,
    /// Last: the run is tidied once the port is gone.
    _tidy: Arc<Tidy>,
}

impl<T: Sample> core::fmt::Debug for Subscriber<T> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Subscriber")
            .field("stream", &self.stream)
            .field("received", &self.received.get())
            .field("gaps", &self.gaps.get())
            .finish()
    }
}

impl<T: Sample> Subscriber<T> {
    /// A subscriber on `stream` from its port and the listener a publish wakes.
    pub(crate) fn new(
        port: iceoryx2::port::subscriber::Subscriber<ipc::Service, T, ()>,
        listener: Listener<ipc::Service>,
        stream: Stream,
        tidy: Arc<Tidy>,
    ) -> Subscriber<T> {
        Subscriber {
            port,
            listener,
            stream,
            last: Cell::new([None; TRACKED]),
            next_slot: Cell::new(0),
            received: Cell::new(0),
            gaps: Cell::new(0),
            errors: Cell::new(0),
            _t: PhantomData,
            _tidy: tidy,
        }
    }

    /// The oldest unread sample, copied out, or `None` if there is none. A receive error is
    /// counted in [`Subscriber::errors`] and reads as `None`; use [`Subscriber::recv`] to see it.
    pub fn try_recv(&self) -> Option<T> {
        match self.recv() {
            Ok(s) => s,
            Err(_) => {
                self.errors.set(self.errors.get() + 1);
                None
            }
        }
    }

    /// Whether samples are waiting to be read (an error reads as none).
    pub fn has_unread(&self) -> bool {
        self.port.has_samples().unwrap_or(false)
    }

    /// The oldest unread sample, copied out, `Ok(None)` if there is none.
    pub fn recv(&self) -> Result<Option<T>, BusError> {
        Ok(self.recv_with_origin()?.map(|(value, _)| value))
    }

    /// Like [`Subscriber::recv`], with the id of the publisher that sent the sample
    /// ([`Publisher::id`]).
    pub fn recv_with_origin(&self) -> Result<Option<(T, u128)>, BusError> {
        let Some(sample) = self
            .port
            .receive()
            .map_err(|e| io_err("receive", self.stream, e))?
        else {
            return Ok(None);
        };
        let value = *sample.payload();
        self.count(sample.origin(), value.seq());
        Ok(Some((value, sample.origin().value())))
    }

    /// Reads everything unread and returns the newest sample, if any.
    pub fn latest(&self) -> Option<T> {
        let mut last = None;
        while let Some(s) = self.try_recv() {
            last = Some(s);
        }
        last
    }

    fn count(&self, origin: UniquePublisherId, seq: u64) {
        self.received.set(self.received.get() + 1);
        let mut last = self.last.get();
        if let Some(entry) = last.iter_mut().flatten().find(|(id, _)| *id == origin) {
            if seq > entry.1 {
                self.gaps.set(self.gaps.get() + (seq - entry.1 - 1));
            }
            entry.1 = seq;
        } else {
            let slot = self.next_slot.get();
            last[slot] = Some((origin, seq));
            self.next_slot.set((slot + 1) % TRACKED);
        }
        self.last.set(last);
    }

    /// Counts a receive error the caller swallowed (as [`Subscriber::try_recv`] does).
    pub(crate) fn count_error(&self) {
        self.errors.set(self.errors.get() + 1);
    }

    /// Samples received so far.
    pub fn received(&self) -> u64 {
        self.received.get()
    }

    /// Samples lost so far (skipped `seq`s after the first sample of each publisher).
    pub fn gaps(&self) -> u64 {
        self.gaps.get()
    }

    /// Receive errors swallowed by [`Subscriber::try_recv`] so far.
    pub fn errors(&self) -> u64 {
        self.errors.get()
    }

    /// The stream subscribed to.
    pub fn stream(&self) -> Stream {
        self.stream
    }

    /// The buffer size (samples).
    pub fn buffer_size(&self) -> usize {
        self.port.buffer_size()
    }

    /// The listener of the stream's event service, woken by every publish: attach it to an
    /// iceoryx2 `WaitSet` (or use [`crate::Waiter`]). After it fires, consume its notifications
    /// ([`Subscriber::clear_wakeups`]) or the WaitSet fires again at once.
    pub fn listener(&self) -> &Listener<ipc::Service> {
        &self.listener
    }

    /// Consumes the pending notifications of the listener without blocking; returns how many.
    pub fn clear_wakeups(&self) -> u64 {
        self.listener.try_wait(|_| {}).unwrap_or(0)
    }
}
