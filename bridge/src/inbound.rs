//! What comes in from Zenoh, onto this host's bus: one thread with a bus node of its own,
//! fed by the Zenoh subscribers' callbacks through a bounded queue, so Zenoh's threads never
//! wait for the bus and the bus never waits for the network.
//!
//! Each sample is published exactly as it was on the source host ([`bus::Publisher::relay`]):
//! its `seq` and publish time are the source's, so readers here count the source's gaps and
//! measure latency from its publish time. Samples of one stream from different source
//! publishers (every process's statuses) go out through a publisher each, so that each one's
//! `seq` counts alone.

use std::collections::{HashMap, HashSet};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, SyncSender, TrySendError};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use bus::{AnyPublisher, Bus, PerStream, Stream};
use zenoh::Wait;

use crate::link::Link;
use crate::{wire, BridgeError};

/// Samples the queue between Zenoh and the bus holds: 2 s of every stream at 1 kHz.
const QUEUE: usize = 12_000;
/// Relay publishers kept per stream: one per source publisher heard from lately.
const ORIGINS_KEPT: usize = 8;

/// The publisher ids of this process's relays, which its own way out must not send back.
pub type OwnIds = Arc<Mutex<HashSet<u128>>>;

/// Counts of what came in, shared with whoever reports them.
#[derive(Debug, Default)]
pub struct InCounts {
    /// Samples published on the bus.
    pub published: AtomicU64,
    /// Samples refused (not a bridge sample, the wrong stream).
    pub rejected: AtomicU64,
    /// Samples dropped because the queue to the bus was full.
    pub dropped: AtomicU64,
}

/// The way in: the Zenoh subscribers and the thread that publishes what they take.
pub struct Inbound {
    _subscribers: Vec<zenoh::pubsub::Subscriber<()>>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<Result<(), BridgeError>>>,
    /// What came in.
    pub counts: Arc<InCounts>,
}

/// How the way in starts.
pub struct InboundSetup {
    /// The run on this host.
    pub run_id: String,
    /// The thread's bus node name.
    pub node_name: String,
    /// The streams taken in.
    pub streams: Vec<Stream>,
    /// The link to tell of each sample, if someone watches it.
    pub link: Option<Arc<Link>>,
    /// Before the first publish, wait until each stream has this many readers here (a mirror
    /// waits for the tool it serves, so that it misses nothing).
    pub readers: usize,
    /// Filled with the relays' publisher ids.
    pub own: OwnIds,
    /// Called once the source's bridge says the run ended (after everything it sent before).
    pub on_end: Option<Box<dyn FnOnce() + Send>>,
}

/// What the queue carries: a sample of a stream, or the run's end.
enum Msg {
    /// A sample's bytes and when they came in (ns since the Unix epoch, this host's clock).
    Sample(Stream, Vec<u8>, i64),
    End,
}

impl Inbound {
    /// Subscribes to the streams of run `source_run` on `session` and starts the thread.
    pub fn start(
        session: &zenoh::Session,
        source_run: &str,
        setup: InboundSetup,
    ) -> Result<Inbound, BridgeError> {
        let (tx, rx) = std::sync::mpsc::sync_channel::<Msg>(QUEUE);
        let counts = Arc::new(InCounts::default());
        let mut subscribers = Vec::new();
        for &stream in &setup.streams {
            let tx: SyncSender<_> = tx.clone();
            let c = counts.clone();
            let on_sample = move |sample: zenoh::sample::Sample| {
                let arrived = bus::Time::now().as_nanos();
                let bytes = sample.payload().to_bytes().into_owned();
                let msg = Msg::Sample(stream, bytes, arrived);
                if let Err(TrySendError::Full(_)) = tx.try_send(msg) {
                    c.dropped.fetch_add(1, Ordering::Relaxed);
                }
            };
            subscribers.push(subscribe(
                session,
                &wire::stream_key(source_run, stream),
                on_sample,
            )?);
        }
        if setup.on_end.is_some() {
            let tx = tx.clone();
            let on_end = move |_| {
                let _ = tx.send(Msg::End);
            };
            subscribers.push(subscribe(session, &wire::end_key(source_run), on_end)?);
        }
        drop(tx);
        let mut setup = setup;
        let stop = Arc::new(AtomicBool::new(false));
        let thread = {
            let stop = stop.clone();
            let counts = counts.clone();
            std::thread::Builder::new()
                .name("bridge-in".into())
                .spawn(move || publish_loop(&mut setup, &rx, &stop, &counts))
                .map_err(|e| BridgeError::Bus(format!("cannot start the inbound thread: {e}")))?
        };
        Ok(Inbound {
            _subscribers: subscribers,
            stop,
            thread: Some(thread),
            counts,
        })
    }

    /// Stops the thread and returns how it ended.
    pub fn stop(mut self) -> Result<(), BridgeError> {
        self.halt()
    }

    fn halt(&mut self) -> Result<(), BridgeError> {
        self.stop.store(true, Ordering::Relaxed);
        match self.thread.take().map(JoinHandle::join) {
            Some(Ok(r)) => r,
            Some(Err(_)) => Err(BridgeError::Bus("the inbound thread panicked".into())),
            None => Ok(()),
        }
    }

    /// Whether the thread has ended (it ends only on an error or when stopped).
    pub fn ended(&self) -> bool {
        self.thread.as_ref().is_none_or(JoinHandle::is_finished)
    }
}

impl Drop for Inbound {
    fn drop(&mut self) {
        let _ = self.halt();
    }
}

/// A subscriber to `key` that hands each sample to `callback` (on Zenoh's threads).
fn subscribe(
    session: &zenoh::Session,
    key: &str,
    callback: impl Fn(zenoh::sample::Sample) + Send + Sync + 'static,
) -> Result<zenoh::pubsub::Subscriber<()>, BridgeError> {
    session
        .declare_subscriber(key)
        .callback(callback)
        .wait()
        .map_err(|e| BridgeError::Zenoh {
            what: format!("subscriber {key}"),
            why: crate::session::one_line(&*e),
        })
}

/// A relay publisher and when it last sent.
struct Relay {
    publisher: Box<dyn AnyPublisher>,
    used: Instant,
}

fn publish_loop(
    setup: &mut InboundSetup,
    rx: &Receiver<Msg>,
    stop: &AtomicBool,
    counts: &InCounts,
) -> Result<(), BridgeError> {
    let bus = Bus::open(&setup.run_id, &setup.node_name)?;
    if setup.readers > 0 {
        let probes = bus.reader_probes()?;
        while !stop.load(Ordering::Relaxed) && !bus::stop_requested() {
            let have = probes.readers();
            if setup.streams.iter().all(|s| have[*s] >= setup.readers) {
                break;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
    }
    let mut relays: PerStream<HashMap<u64, Relay>> = PerStream::default();
    while !stop.load(Ordering::Relaxed) {
        let (stream, bytes, arrived) = match rx.recv_timeout(Duration::from_millis(50)) {
            Ok(Msg::Sample(stream, bytes, arrived)) => (stream, bytes, arrived),
            Ok(Msg::End) => {
                if let Some(l) = &setup.link {
                    l.source_ended();
                }
                if let Some(f) = setup.on_end.take() {
                    f();
                }
                continue;
            }
            Err(std::sync::mpsc::RecvTimeoutError::Timeout) => continue,
            Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => break,
        };
        let now = Instant::now();
        let (header, sample) = match wire::decode(&bytes, Some(stream)) {
            Ok(d) => d,
            Err(e) => {
                counts.rejected.fetch_add(1, Ordering::Relaxed);
                if let Some(l) = &setup.link {
                    l.rejected();
                }
                tracing::debug!("bridge: refused a sample from the link: {e}");
                continue;
            }
        };
        if let Some(l) = &setup.link {
            l.heard(now, true);
            l.arrived(header.publish_ns, header.sent_ns, arrived);
        }
        let kept = &mut relays[stream];
        if !kept.contains_key(&header.origin) {
            if kept.len() >= ORIGINS_KEPT {
                let oldest = kept.iter().min_by_key(|(_, r)| r.used).map(|(k, _)| *k);
                if let Some(k) = oldest {
                    kept.remove(&k);
                }
            }
            let publisher = bus.publisher_any(stream)?;
            setup
                .own
                .lock()
                .unwrap_or_else(|p| p.into_inner())
                .insert(publisher.id());
            kept.insert(
                header.origin,
                Relay {
                    publisher,
                    used: now,
                },
            );
        }
        if let Some(r) = kept.get_mut(&header.origin) {
            r.used = now;
            r.publisher.relay_any(&sample)?;
            counts.published.fetch_add(1, Ordering::Relaxed);
        }
    }
    Ok(())
}
