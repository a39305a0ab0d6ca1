//! The iceoryx2 plumbing: one [`Bus`] (node) per process, typed [`Publisher`]s and
//! [`Subscriber`]s per stream.

use core::time::Duration;
use std::collections::HashMap;
use std::sync::Arc;

use iceoryx2::identifiers::UniqueNodeId;
use iceoryx2::node::NodeWaitFailure;
use iceoryx2::prelude::{ipc, CallbackProgression, Node, NodeName};
use iceoryx2::service::service_name::ServiceName;

use crate::access::ensure_own_dir;
use crate::error::{context, Cause};
use crate::run_files::{bus_root, create_node, refused, run_config, run_prefix, Tidy};
use crate::samples::{Sample, Stream};
use crate::wait::{latch_stop, stop_latched};
use crate::{BusError, Publisher, Subscriber};

/// Samples a late subscriber gets on connecting: the latest one.
pub const HISTORY: usize = 1;
/// Subscriber slots per stream: 8 for the process set and 8 more for monitors that attach later.
pub const MAX_SUBSCRIBERS: usize = 16;
/// Publisher slots per stream: every process and every announcing monitor publishes
/// [`Stream::Status`], the launcher probes each stream, and a killed publisher holds its slot
/// until it is cleaned up.
pub const MAX_PUBLISHERS: usize = 16;
/// Nodes (processes, or buses in one process) that may open a stream at once.
pub const MAX_NODES: usize = 32;
/// Largest subscriber buffer a stream offers (samples): at 1 kHz, 128 ms of a stalled reader
/// or of a late writer catching up. The control path and the monitors ask for this.
pub const MAX_BUFFER: usize = 128;
/// The largest event id of a stream's event services: every publish notifies with id 0, and
/// a listener's every wait clears each id up to this one (one atomic swap in shared memory
/// apiece: iceoryx2's default of 255 costs a reader about 0.6 µs a wake-up for nothing,
/// `cargo bench -p bus --bench listener`).
pub const EVENT_ID_MAX: usize = 0;
/// Buffer of a [`Bus::subscriber`] (samples); when full the oldest sample is overwritten.
pub const DEFAULT_BUFFER: usize = 4;

/// One process's connection to the bus of a run: an iceoryx2 node with the run's prefix.
///
/// Ports ([`Publisher`], [`Subscriber`]) keep what they need alive and may outlive the `Bus`.
/// Once the last of them is dropped, the last node of a run also removes the run's last
/// leftover files (its node counter and lock file).
pub struct Bus {
    // Dropped in this order: the node, then (with the last port) the tidy-up.
    node: Node<ipc::Service>,
    tidy: Arc<Tidy>,
    run_id: String,
    cleaned: u64,
}

/// Which of a stream's two wake-up groups a reader is in.
#[derive(Debug, Clone, Copy)]
pub(crate) enum Readers {
    Control,
    Observers,
}

impl core::fmt::Debug for Bus {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Bus")
            .field("run_id", &self.run_id)
            .field("node", &self.node.name().as_str())
            .finish()
    }
}

impl Bus {
    /// Removes what dead nodes of this run left (a child killed with SIGKILL), so a run that
    /// ends leaves nothing behind; how many were removed.
    pub fn cleanup_dead_nodes(&self) -> u64 {
        self.node.try_cleanup_dead_nodes().cleanups
    }

    /// Opens the bus of run `run_id` as node `node_name` (e.g. the process name).
    ///
    /// The node's config has `global.prefix` = [`run_prefix`]`(run_id)` and its root path on
    /// tmpfs ([`bus_root`]); no iceoryx2 config file is read. The run is this user's: a bus root
    /// or a node counter of the run that belongs to another user is refused
    /// ([`BusError::ForeignFile`]), and the node counter, which iceoryx2 creates writable by
    /// everyone, is made private (0600). Resources left by dead nodes of the same run (a
    /// `kill -9`ed process) are removed first ([`Bus::cleaned_dead_nodes`]); those of other,
    /// finished runs only by [`crate::sweep_dead_runs`].
    /// It also installs iceoryx2's signal capture, so from here on SIGINT and SIGTERM no longer
    /// kill the process but end waits: see [`crate::stop_requested`]. (iceoryx2 captures the
    /// other non-fatal signals too: SIGQUIT, SIGTSTP, SIGUSR1, SIGABRT, SIGCONT, … are then only
    /// recorded, not acted on.)
    pub fn open(run_id: &str, node_name: &str) -> Result<Bus, BusError> {
        // iceoryx2 prints its own warnings to stderr, over a terminal view too, and warns of
        // passing states (a reader that meets a writer still setting up retries by itself):
        // errors only, unless `IOX2_LOG_LEVEL` asks for more.
        static LOG_LEVEL: std::sync::Once = std::sync::Once::new();
        LOG_LEVEL.call_once(|| {
            iceoryx2::prelude::set_log_level_from_env_or(iceoryx2::prelude::LogLevel::Error)
        });
        // A run id names files and shared-memory segments: a safe character set only.
        // The reason only: the error names the id itself.
        if let Err(reason) = crate::runs::parse_run_id(run_id) {
            return Err(BusError::InvalidName {
                what: "run id",
                value: run_id.into(),
                source: reason.into(),
            });
        }
        let name = NodeName::new(node_name).map_err(|e| BusError::InvalidName {
            what: "node name",
            value: node_name.into(),
            source: e.into(),
        })?;
        let root = bus_root();
        ensure_own_dir(&root).map_err(|r| refused(run_id, &root, r))?;
        let prefix = run_prefix(run_id);
        let config = run_config(&prefix).map_err(|source| BusError::InvalidName {
            what: "run id",
            value: run_id.into(),
            source,
        })?;
        let node = create_node(run_id, &prefix, &config, Some(&name))?;
        let cleaned = node.try_cleanup_dead_nodes().cleanups;
        // The first signal query installs iceoryx2's SIGINT/SIGTERM capture (and consumes
        // nothing that matters: no signal can have been captured before it).
        if let Err(NodeWaitFailure::TerminationRequest) = node.wait(Duration::ZERO) {
            latch_stop();
        }
        Ok(Bus {
            node,
            tidy: Arc::new(Tidy { prefix, config }),
            run_id: run_id.into(),
            cleaned,
        })
    }

    /// The run id this bus was opened with.
    pub fn run_id(&self) -> &str {
        &self.run_id
    }

    /// The node name this bus was opened with.
    pub fn node_name(&self) -> &str {
        self.node.name().as_str()
    }

    /// How many dead nodes of this run were cleaned up by the sweep at open.
    pub fn cleaned_dead_nodes(&self) -> u64 {
        self.cleaned
    }

    /// The iceoryx2 node, for what this crate does not wrap.
    pub fn node(&self) -> &Node<ipc::Service> {
        &self.node
    }

    /// Sleeps for `d` unless SIGINT/SIGTERM arrives; returns false once a stop was requested
    /// (then at once, on every later call too).
    pub fn sleep(&self, d: Duration) -> bool {
        if stop_latched() {
            return false;
        }
        match self.node.wait(d) {
            Ok(()) => true,
            // Woken by some signal: was it a termination request?
            Err(NodeWaitFailure::Interrupt) => match self.node.wait(Duration::ZERO) {
                Err(NodeWaitFailure::TerminationRequest) => {
                    latch_stop();
                    false
                }
                _ => true,
            },
            Err(NodeWaitFailure::TerminationRequest) => {
                latch_stop();
                false
            }
        }
    }

    /// Whether SIGINT/SIGTERM has been received (checked now, and latched once seen).
    pub fn stop_requested(&self) -> bool {
        !self.sleep(Duration::ZERO)
    }

    /// A publisher of `T` on `stream` (which must be `T::STREAM`): opens or creates the stream's
    /// pub/sub and event services.
    pub fn publisher<T: Sample>(&self, stream: Stream) -> Result<Publisher<T>, BusError> {
        let (pubsub, event) = self.services::<T>(stream)?;
        let port = pubsub
            .publisher_builder()
            .create()
            .map_err(|e| port_err("publisher", stream, e))?;
        let notifier = event
            .notifier_builder()
            .create()
            .map_err(|e| port_err("notifier", stream, e))?;
        let observer_notifier = self
            .event_service(stream, Readers::Observers)?
            .notifier_builder()
            .create()
            .map_err(|e| port_err("notifier", stream, e))?;
        Ok(Publisher::new(
            pubsub,
            port,
            notifier,
            observer_notifier,
            stream,
            self.tidy.clone(),
        ))
    }

    /// A subscriber of `T` on `stream` with a buffer of [`DEFAULT_BUFFER`] samples.
    pub fn subscriber<T: Sample>(&self, stream: Stream) -> Result<Subscriber<T>, BusError> {
        self.subscriber_with_buffer(stream, DEFAULT_BUFFER)
    }

    /// A subscriber of `T` on `stream` with a buffer of `buffer` samples (1..=[`MAX_BUFFER`]),
    /// for the control path: a publish wakes these readers before any observer. When the
    /// buffer is full the oldest unread sample is overwritten (counted by
    /// [`Subscriber::gaps`]); the publisher never blocks.
    pub fn subscriber_with_buffer<T: Sample>(
        &self,
        stream: Stream,
        buffer: usize,
    ) -> Result<Subscriber<T>, BusError> {
        self.reader(stream, buffer, Readers::Control)
    }

    /// Like [`Bus::subscriber_with_buffer`], for a reader that only watches (monitors, the
    /// recorder, the launcher's progress): a publish wakes it after every control-path reader,
    /// whenever either subscribed, so attaching one never delays the control path's wake-up.
    pub fn observer_with_buffer<T: Sample>(
        &self,
        stream: Stream,
        buffer: usize,
    ) -> Result<Subscriber<T>, BusError> {
        self.reader(stream, buffer, Readers::Observers)
    }

    fn reader<T: Sample>(
        &self,
        stream: Stream,
        buffer: usize,
        readers: Readers,
    ) -> Result<Subscriber<T>, BusError> {
        let (pubsub, control) = self.services::<T>(stream)?;
        let event = match readers {
            Readers::Control => control,
            Readers::Observers => self.event_service(stream, readers)?,
        };
        let port = pubsub
            .subscriber_builder()
            .buffer_size(buffer.clamp(1, MAX_BUFFER))
            .create()
            .map_err(|e| port_err("subscriber", stream, e))?;
        let listener = event
            .listener_builder()
            .create()
            .map_err(|e| port_err("listener", stream, e))?;
        Ok(Subscriber::new(port, listener, stream, self.tidy.clone()))
    }

    #[allow(clippy::type_complexity)]
    fn services<T: Sample>(
        &self,
        stream: Stream,
    ) -> Result<
        (
            iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, T, ()>,
            iceoryx2::service::port_factory::event::PortFactory<ipc::Service>,
        ),
        BusError,
    > {
        if T::STREAM != stream {
            return Err(BusError::WrongStream {
                type_name: core::any::type_name::<T>(),
                expected: T::STREAM,
                asked: stream,
            });
        }
        let name = ServiceName::new(stream.topic()).map_err(|e| BusError::Service {
            stream,
            source: e.into(),
        })?;
        let pubsub = self
            .node
            .service_builder(&name)
            .publish_subscribe::<T>()
            .history_size(HISTORY)
            .subscriber_max_buffer_size(MAX_BUFFER)
            .max_subscribers(MAX_SUBSCRIBERS)
            .max_publishers(MAX_PUBLISHERS)
            .max_nodes(MAX_NODES)
            .enable_safe_overflow(true)
            .open_or_create()
            .map_err(|e| BusError::Service {
                stream,
                source: e.into(),
            })?;
        Ok((pubsub, self.event_service(stream, Readers::Control)?))
    }

    /// The event service (notifiers and listeners) of `stream`'s control-path readers, or of
    /// its observers.
    fn event_service(
        &self,
        stream: Stream,
        readers: Readers,
    ) -> Result<iceoryx2::service::port_factory::event::PortFactory<ipc::Service>, BusError> {
        let name = match readers {
            Readers::Control => stream.topic().to_string(),
            Readers::Observers => format!("{}/observers", stream.topic()),
        };
        let name = ServiceName::new(&name).map_err(|e| BusError::Service {
            stream,
            source: e.into(),
        })?;
        self.node
            .service_builder(&name)
            .event()
            .event_id_max_value(EVENT_ID_MAX)
            .max_listeners(MAX_SUBSCRIBERS)
            .max_notifiers(MAX_PUBLISHERS)
            .max_nodes(MAX_NODES)
            .open_or_create()
            .map_err(|e| BusError::Service {
                stream,
                source: context("event service", e),
            })
    }

    /// The node names of `stream`'s readers in the order a publish wakes them: the control
    /// path's, then the observers', each group in the order it subscribed (a slot freed by a
    /// reader that left is taken by the next one). `?` stands for a node whose details cannot
    /// be read.
    pub fn wake_order(&self, stream: Stream) -> Result<Vec<String>, BusError> {
        let ports = self.ports(stream)?;
        Ok(ports.control.into_iter().chain(ports.observers).collect())
    }

    /// Who is on `stream` now, by node name: its publishers, its control-path readers and
    /// its observers, each in the order a publish reaches them.
    pub fn ports(&self, stream: Stream) -> Result<StreamPorts, BusError> {
        use iceoryx2::service::port_factory::PortFactory as _;
        let mut listeners = [Vec::new(), Vec::new()];
        for (ids, readers) in listeners
            .iter_mut()
            .zip([Readers::Control, Readers::Observers])
        {
            self.event_service(stream, readers)?
                .dynamic_config()
                .list_listeners(|l| {
                    ids.push(l.node_id);
                    CallbackProgression::Continue
                });
        }
        let publishers = self.publisher_nodes(stream)?;
        // The nodes are listed after their ports: a port's node exists before the port does,
        // so a reader that subscribed meanwhile is named, not taken for one of unreadable
        // details.
        let names = self.node_names(stream)?;
        let name = |id: &UniqueNodeId| names.get(id).cloned().unwrap_or_else(|| "?".into());
        let [control, observers] = listeners.map(|ids| ids.iter().map(name).collect());
        let publishers = publishers.iter().map(name).collect();
        Ok(StreamPorts {
            publishers,
            control,
            observers,
        })
    }

    /// The names of this run's live nodes, by id.
    fn node_names(&self, stream: Stream) -> Result<HashMap<UniqueNodeId, String>, BusError> {
        use iceoryx2::node::{NodeState, NodeView};
        let mut names = HashMap::new();
        let listed = Node::<ipc::Service>::list(self.node.config(), |state| {
            if let NodeState::Alive(view) = &state {
                if let Some(d) = view.details() {
                    names.insert(*view.id(), d.name().as_str().to_string());
                }
            }
            CallbackProgression::Continue
        });
        listed.map_err(|e| BusError::Service {
            stream,
            source: context("cannot list the nodes", e),
        })?;
        Ok(names)
    }

    /// The nodes of the publishers of `stream`, whose samples are `T`.
    pub(crate) fn publisher_nodes_of<T: Sample>(
        &self,
        stream: Stream,
    ) -> Result<Vec<UniqueNodeId>, BusError> {
        use iceoryx2::service::port_factory::PortFactory as _;
        let (pubsub, _) = self.services::<T>(stream)?;
        let mut ids = Vec::new();
        pubsub.dynamic_config().list_publishers(|p| {
            ids.push(p.node_id);
            CallbackProgression::Continue
        });
        Ok(ids)
    }
}

/// Who is on one stream ([`Bus::ports`]): node names, each list in the order a publish
/// reaches them.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct StreamPorts {
    /// The nodes that publish on it.
    pub publishers: Vec<String>,
    /// The control path's readers, woken first.
    pub control: Vec<String>,
    /// The observers (monitors, the recorder, tools), woken after the control path.
    pub observers: Vec<String>,
}

fn port_err(port: &'static str, stream: Stream, e: impl Into<Cause>) -> BusError {
    BusError::Port {
        port,
        stream,
        source: e.into(),
    }
}
